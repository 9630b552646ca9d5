//! Orchestration: validation, up-front checks, timing (given durations or
//! the allocation with its stretches and time modes), the equality-only
//! seed, the sequential convex loop ([`super::scp::Scp`]) when the seed
//! violates a limit or a clearance, and routing ([`super::route`]) when a
//! "start, goal, obstacles" request is blocked.
//!
//! With allocated durations, an infeasible QP at 32 pieces per segment
//! stretches the durations by 1.5x (up to 5 times) instead of retrying at
//! 64 pieces; the last stretch, given durations and anchored windows keep
//! the retry. The loop itself, its stop rules and its heading-rate rows are
//! described in [`super::scp`].

use std::time::Instant;

use nalgebra::Vector3;

use super::alloc::allocate;
use super::answer::{describe, make_plan, plan_violations};
use super::equality::{EqSolve, solve_form};
use super::geometry::Body;
use super::problem::{Form, Interior};
use super::qp::{DENSE_MAX, WorkTally};
use super::scp::{MAX_PIECES, REFINE_PIECES, Scp};
use super::types::{
    ConstraintKind, FASTEST_TOLERANCE, Plan, PlanError, PlanOutcome, PlanRequest, TimeAllocation,
    Violation, Waypoint,
};
use super::validate::validate;
use crate::budget::Budget;
use crate::error::InvalidInput;

type V3 = Vector3<f64>;

/// Plans a trajectory. Bad input is an error; everything else is an outcome.
///
/// ```
/// use fwav::planner::{plan, PlanRequest};
/// use nalgebra::Vector3;
/// let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0));
/// req.durations = vec![2.0];
/// let p = plan(&req).unwrap();
/// let ok = p.ok().expect("unconstrained problems are always certified");
/// // 1-D rest-to-rest, degree 7: snap energy 100800 D^2 / T^7
/// assert!((ok.report.snap_energy - 100800.0 / 128.0).abs() < 1e-6 * 787.5);
/// ```
pub fn plan(req: &PlanRequest) -> Result<PlanOutcome, InvalidInput> {
    match plan_budgeted(req, &Budget::unlimited()) {
        Ok(o) => Ok(o),
        Err(PlanError::Invalid(e)) => Err(e),
        Err(PlanError::Interrupted(i)) => {
            unreachable!("an unlimited budget never interrupts ({i})")
        }
    }
}

/// [`plan`] under a work [`Budget`]: the same answer as [`plan`] (bit for
/// bit) while the budget lasts; [`PlanError::Interrupted`] once its deadline
/// passes or it is cancelled. The budget is checked at every sequential
/// convex iteration, every working-set round of each QP, every few steps of
/// the dual active-set solver, between the separating-plane searches of
/// each (obstacle, segment) and inside clarabel (its `time_limit` is set
/// from [`Budget::remaining`]), so an interrupted plan stops at its next
/// check and frees its memory as it returns. How soon that is grows with the
/// plan: under a millisecond to tens of milliseconds on smaller plans,
/// 57-198 ms on the largest the server accepts (release build;
/// BENCHMARKS.md, "Bounded work").
///
/// ```
/// use std::time::Instant;
/// use fwav::budget::{Budget, Interrupted};
/// use fwav::planner::{plan, plan_budgeted, PlanError, PlanRequest};
/// use nalgebra::Vector3;
/// let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0));
/// req.durations = vec![2.0];
/// let a = plan_budgeted(&req, &Budget::unlimited()).unwrap();
/// let b = plan(&req).unwrap();
/// assert_eq!(a.ok().unwrap().trajectory, b.ok().unwrap().trajectory);
/// let expired = Budget::unlimited().with_deadline(Instant::now());
/// assert_eq!(
///     plan_budgeted(&req, &expired),
///     Err(PlanError::Interrupted(Interrupted::DeadlineExceeded))
/// );
/// ```
pub fn plan_budgeted(req: &PlanRequest, budget: &Budget) -> Result<PlanOutcome, PlanError> {
    let t_start = Instant::now();
    budget.check()?;
    validate(req)?;
    let work = WorkTally::default();
    let mut out = plan_validated(req, budget, &work)?;
    let el = t_start.elapsed().as_secs_f64();
    let best = match &mut out {
        PlanOutcome::Ok(p) => Some(p),
        PlanOutcome::Infeasible { best, .. }
        | PlanOutcome::NotConverged { best, .. }
        | PlanOutcome::SolverFailure { best, .. } => best.as_mut(),
    };
    if let Some(p) = best {
        p.report.solve_time_s = el;
        p.report.work = work.read();
    }
    Ok(out)
}

fn infeasible(reason: String, violations: Vec<Violation>) -> PlanOutcome {
    PlanOutcome::Infeasible {
        reason,
        violations,
        best: None,
    }
}

fn fmt_v(v: &V3) -> String {
    format!("({:.4}, {:.4}, {:.4})", v.x, v.y, v.z)
}

/// Up-front checks that no timing can fix: boundary states outside the
/// limits, points inside inflated obstacles.
fn upfront(req: &PlanRequest, bodies: &[(Body, String)]) -> Option<PlanOutcome> {
    let l = &req.limits;
    let margin = req.options.safety_margin;
    for (name, b, time) in [("start", &req.start, 0.0), ("goal", &req.goal, f64::NAN)] {
        if let Some(v) = b.velocity {
            let h = v.xy().norm();
            if let Some(vh) = l.max_horizontal_speed
                && h > vh
            {
                return Some(infeasible(
                    format!(
                        "{name} velocity has horizontal speed {h} m/s above the limit {vh} m/s; no timing can meet it"
                    ),
                    vec![Violation {
                        kind: ConstraintKind::HorizontalSpeed,
                        obstacle_index: None,
                        time,
                        segment: 0,
                        excess: h - vh,
                    }],
                ));
            }
            if let Some(vv) = l.max_vertical_speed
                && v.z.abs() > vv
            {
                return Some(infeasible(
                    format!(
                        "{name} velocity has vertical speed {} m/s above the limit {vv} m/s; no timing can meet it",
                        v.z.abs()
                    ),
                    vec![Violation {
                        kind: ConstraintKind::VerticalSpeed,
                        obstacle_index: None,
                        time,
                        segment: 0,
                        excess: v.z.abs() - vv,
                    }],
                ));
            }
            if let (Some(a), Some(psi)) = (b.acceleration, l.max_heading_rate)
                && h > l.heading_rate_min_speed
            {
                let rate = ((v.x * a.y - v.y * a.x) / (h * h)).abs();
                if rate > psi {
                    return Some(infeasible(
                        format!(
                            "{name} velocity and acceleration give a heading rate {rate} rad/s above the limit {psi} rad/s"
                        ),
                        vec![Violation {
                            kind: ConstraintKind::HeadingRate,
                            obstacle_index: None,
                            time,
                            segment: 0,
                            excess: rate - psi,
                        }],
                    ));
                }
            }
        }
        if let (Some(a), Some(am)) = (b.acceleration, l.max_acceleration)
            && a.norm() > am
        {
            return Some(infeasible(
                format!(
                    "{name} acceleration {} m/s^2 is above the limit {am} m/s^2",
                    a.norm()
                ),
                vec![Violation {
                    kind: ConstraintKind::Acceleration,
                    obstacle_index: None,
                    time,
                    segment: 0,
                    excess: a.norm() - am,
                }],
            ));
        }
    }
    let mut points: Vec<(String, V3, f64)> = vec![("start".into(), req.start.position, 0.0)];
    for (i, w) in req.waypoints.iter().enumerate() {
        points.push((
            format!("waypoints[{i}]"),
            w.position,
            w.time.unwrap_or(f64::NAN),
        ));
    }
    points.push(("goal".into(), req.goal.position, f64::NAN));
    for (what, p, time) in points {
        for (oi, (body, name)) in bodies.iter().enumerate() {
            let d = body.signed_distance(&p).0;
            if d < margin {
                return Some(infeasible(
                    format!(
                        "{what} at {} is inside obstacle {oi} ('{name}') inflated by the safety margin {margin} m (signed distance {d:.6} m)",
                        fmt_v(&p)
                    ),
                    vec![Violation {
                        kind: ConstraintKind::Obstacle,
                        obstacle_index: Some(oi),
                        time,
                        segment: 0,
                        excess: margin - d,
                    }],
                ));
            }
        }
    }
    None
}

/// Joints and interior waypoints for given durations: untimed waypoints
/// take the next joint in order, a waypoint timed at a joint's time takes
/// that joint, one timed inside a segment is an interior waypoint; every
/// interior joint left without a waypoint is free ([`Form::free_joint`]).
fn layout_given(req: &PlanRequest) -> Result<(Vec<V3>, Vec<Interior>), InvalidInput> {
    let m = req.durations.len();
    let mut joint_times = Vec::with_capacity(m + 1);
    let mut t = 0.0;
    joint_times.push(0.0);
    for d in &req.durations {
        t += d;
        joint_times.push(t);
    }
    let total = t;
    let mut joints = vec![req.start.position];
    let mut interior = Vec::new();
    let mut next = 1usize; // next interior joint index
    for (i, w) in req.waypoints.iter().enumerate() {
        let tol = 1e-9 * total.max(1.0);
        match w.time {
            None => {
                if next >= m {
                    return Err(InvalidInput::new(
                        "segment_durations_s",
                        format!(
                            "{m} durations give {} interior joints, but waypoint {i} would be joint {next}",
                            m - 1
                        ),
                    ));
                }
                joints.push(w.position);
                next += 1;
            }
            Some(tw) => {
                // joint next - 1 has a position (the start or a waypoint)
                let last = next - 1;
                if tw < joint_times[last] {
                    return Err(InvalidInput::new(
                        format!("waypoints[{i}].time_s"),
                        format!(
                            "{tw} s is before joint {last} at {} s, which an earlier waypoint already takes",
                            joint_times[last]
                        ),
                    ));
                }
                if let Some(j) = (next..m).find(|&j| (tw - joint_times[j]).abs() <= tol) {
                    // joints next..j are passed without a waypoint: free
                    joints.resize(j, Form::free_joint());
                    joints.push(w.position);
                    next = j + 1;
                } else {
                    let seg = (last..m)
                        .rev()
                        .find(|&j| joint_times[j] <= tw)
                        .expect("tw >= the time of joint `last`");
                    let s = (tw - joint_times[seg]) / req.durations[seg];
                    if s <= 1e-9 {
                        // (seg == last: a free joint's time would match above)
                        return Err(InvalidInput::new(
                            format!("waypoints[{i}].time_s"),
                            format!(
                                "{tw} s coincides with joint {seg}, which already has a position"
                            ),
                        ));
                    }
                    joints.resize(seg + 1, Form::free_joint());
                    next = seg + 1;
                    interior.push(Interior {
                        segment: seg,
                        s,
                        position: w.position,
                        waypoint: i,
                    });
                }
            }
        }
    }
    joints.resize(m, Form::free_joint());
    joints.push(req.goal.position);
    Ok((joints, interior))
}

/// Largest `segments x obstacles` the constrained path accepts.
pub const MAX_SEGMENT_OBSTACLE_PAIRS: usize = 200_000;

fn plan_validated(
    req: &PlanRequest,
    budget: &Budget,
    work: &WorkTally,
) -> Result<PlanOutcome, PlanError> {
    let segments = if req.durations.is_empty() {
        req.waypoints.len() + 1
    } else {
        req.durations.len()
    };
    if segments * req.obstacles.len() > MAX_SEGMENT_OBSTACLE_PAIRS {
        return Err(PlanError::Invalid(InvalidInput::new(
            "obstacles",
            format!(
                "{segments} segments x {} obstacles exceeds the {MAX_SEGMENT_OBSTACLE_PAIRS} segment-obstacle pairs this planner accepts",
                req.obstacles.len()
            ),
        )));
    }
    let bodies: Vec<(Body, String)> = req
        .obstacles
        .iter()
        .map(|o| (Body::new(o.shape.clone()), o.name.clone()))
        .collect();
    if let Some(o) = upfront(req, &bodies) {
        return Ok(o);
    }
    let out = plan_laid_out(req, &bodies, budget, work)?;
    if routable(req, &out) {
        return routed(req, &bodies, out, budget, work);
    }
    Ok(out)
}

/// Whether a blocked straight problem is handed to the route front end:
/// a "start, goal, obstacles" request (no waypoints, allocated durations)
/// whose answer is not OK and names an obstacle.
fn routable(req: &PlanRequest, out: &PlanOutcome) -> bool {
    req.waypoints.is_empty()
        && req.durations.is_empty()
        && !req.obstacles.is_empty()
        && violations_of(out)
            .iter()
            .any(|v| v.kind == ConstraintKind::Obstacle)
}

/// Extra clearance asked of the first route, m: a route that keeps a
/// little more than the margin leaves the optimiser room between the
/// corners. Without one, a route at the margin itself decides.
const ROUTE_CUSHIONS: [f64; 2] = [0.1, 0.0];

/// A blocked straight problem (`straight` is its answer): a route with
/// clearance ([`super::route`], the margin plus a cushion, then the margin
/// alone) around the obstacles, whose corners become the request's
/// waypoints with allocated durations. The answer is that plan when it is
/// OK; INFEASIBLE naming the clearance when no route exists; otherwise the
/// routed plan's answer with the route named in its reason. Input the
/// route search refuses (start or goal within the cushion) leaves the
/// straight answer.
fn routed(
    req: &PlanRequest,
    bodies: &[(Body, String)],
    straight: PlanOutcome,
    budget: &Budget,
    work: &WorkTally,
) -> Result<PlanOutcome, PlanError> {
    use super::route::{RouteOutcome, RouteQuery, find_route};
    let shapes: Vec<Body> = bodies.iter().map(|(b, _)| b.clone()).collect();
    let margin = req.options.safety_margin;
    let mut last = None;
    let mut routed_any = false;
    for cushion in ROUTE_CUSHIONS {
        let query = RouteQuery::new(
            req.start.position,
            req.goal.position,
            &shapes,
            margin + cushion,
        );
        let points = match find_route(&query, Some(budget)) {
            Ok(RouteOutcome::Route { points }) => points,
            Ok(RouteOutcome::NoRoute { reason }) => {
                // (a route found with the cushion keeps its answer: a
                // route with more clearance is one with less)
                if !routed_any {
                    last = Some(PlanOutcome::Infeasible {
                        reason,
                        violations: violations_of(&straight).to_vec(),
                        best: None,
                    });
                }
                continue;
            }
            Err(PlanError::Interrupted(i)) => return Err(i.into()),
            Err(PlanError::Invalid(_)) => continue,
        };
        routed_any = true;
        let mut r = req.clone();
        r.waypoints = points[1..points.len() - 1]
            .iter()
            .map(|p| Waypoint {
                position: *p,
                time: None,
            })
            .collect();
        tracing::debug!(
            corners = r.waypoints.len(),
            cushion,
            "planner: routed around the obstacles"
        );
        let pairs = (r.waypoints.len() + 1) * r.obstacles.len();
        if pairs > MAX_SEGMENT_OBSTACLE_PAIRS {
            last = Some(infeasible(
                format!(
                    "the route around the obstacles has {} corners: {pairs} segment-obstacle pairs exceed the {MAX_SEGMENT_OBSTACLE_PAIRS} this planner accepts",
                    r.waypoints.len()
                ),
                violations_of(&straight).to_vec(),
            ));
            continue;
        }
        if let Some(o) = upfront(&r, bodies) {
            last = Some(o);
            continue;
        }
        let out = plan_laid_out(&r, bodies, budget, work)?;
        if matches!(out, PlanOutcome::Ok(_)) {
            return Ok(out);
        }
        last = Some(with_route_named(out, r.waypoints.len(), margin + cushion));
    }
    Ok(last.unwrap_or(straight))
}

/// The violations of an INFEASIBLE or NOT_CONVERGED answer (none for others).
fn violations_of(out: &PlanOutcome) -> &[Violation] {
    match out {
        PlanOutcome::Infeasible { violations, .. }
        | PlanOutcome::NotConverged { violations, .. } => violations,
        _ => &[],
    }
}

/// `out` (a routed plan that is not OK) with its reason prefixed by the
/// route it followed.
fn with_route_named(mut out: PlanOutcome, corners: usize, clearance: f64) -> PlanOutcome {
    let prefix = format!(
        "the straight problem is blocked; routed around the obstacles with clearance {clearance} m via {corners} corner(s), the plan through them still fails: "
    );
    match &mut out {
        PlanOutcome::Infeasible { reason, .. }
        | PlanOutcome::NotConverged { reason, .. }
        | PlanOutcome::SolverFailure { reason, .. } => reason.insert_str(0, &prefix),
        PlanOutcome::Ok(_) => {}
    }
    out
}

/// Plans `req` (validated, up-front checks done) with its waypoints as
/// given: given durations, or the allocation with its stretches and time
/// modes.
fn plan_laid_out(
    req: &PlanRequest,
    bodies: &[(Body, String)],
    budget: &Budget,
    work: &WorkTally,
) -> Result<PlanOutcome, PlanError> {
    let o = &req.options;
    let base = |durations: Vec<f64>, joints: Vec<V3>, interior: Vec<Interior>| Form {
        n: o.degree,
        k: o.continuity,
        durations,
        joints,
        start: req.start.derivatives(),
        goal: req.goal.derivatives(),
        interior,
        mu_p: o.snap_weight,
        mu_v: o.velocity_weight,
    };
    if !req.durations.is_empty() {
        let (joints, interior) = layout_given(req)?;
        let form = base(req.durations.clone(), joints, interior);
        if form.has_free_joints() && form.nv_axis() > DENSE_MAX {
            return Err(PlanError::Invalid(InvalidInput::new(
                "segment_durations_s",
                format!(
                    "free joints (interior joints without a waypoint) are solved by the dense KKT solve, up to {DENSE_MAX} coefficients per axis; {} segments of degree {} have {}: give the joints waypoints or use fewer segments",
                    form.m(),
                    form.n,
                    form.nv_axis()
                ),
            )));
        }
        return solve_fixed(&form, req, bodies, MAX_PIECES, budget, work);
    }
    // Allocation: every waypoint is a joint; timed ones anchor the times.
    let mut joints = vec![req.start.position];
    let mut anchors = vec![Some(0.0)];
    for w in &req.waypoints {
        joints.push(w.position);
        anchors.push(w.time);
    }
    joints.push(req.goal.position);
    anchors.push(match o.time_allocation {
        TimeAllocation::TotalDuration(t) => Some(t),
        _ => None,
    });
    let trapezoidal = allocate(&joints, &anchors, &req.limits);
    let mut durations = trapezoidal.clone();
    let refine_weight = match o.time_allocation {
        TimeAllocation::Refined { time_weight }
        | TimeAllocation::TimeRegularised { time_weight } => Some(time_weight),
        _ => None,
    };
    if let Some(time_weight) = refine_weight {
        // (anchored joint times are kept: see `alloc::refine`)
        durations = super::alloc::refine(
            &base(durations.clone(), joints.clone(), Vec::new()),
            time_weight,
            &anchors,
        );
    }
    let anchored = anchors[1..].iter().any(Option::is_some);
    // One certified attempt at `durations` with up to `max_pieces` pieces.
    let solve_at = |durations: &[f64], max_pieces: usize| {
        budget.check()?;
        let form = base(durations.to_vec(), joints.clone(), Vec::new());
        solve_fixed(&form, req, bodies, max_pieces, budget, work)
    };
    let first = stretched(durations.clone(), anchored, &solve_at)?;
    match o.time_allocation {
        TimeAllocation::Fastest => match first {
            PlanOutcome::Ok(p) => Ok(PlanOutcome::Ok(fastest(p, &solve_at)?.0)),
            other => Ok(other),
        },
        TimeAllocation::TimeRegularised { time_weight } => {
            time_regularised(first, &[&durations, &trapezoidal], time_weight, &solve_at)
        }
        _ => Ok(first),
    }
}

/// One certified attempt at the given durations with up to the given
/// pieces per segment (see `plan_validated`).
type SolveAt<'a> = dyn Fn(&[f64], usize) -> Result<PlanOutcome, PlanError> + 'a;

/// Solves with allocated `durations`: the first, then up to 5 stretches of
/// every duration by 1.5x while the answer is infeasible on a limit, not
/// converged or a solver failure. Anchored windows are never stretched;
/// only the last attempt keeps the 64-piece retry (see REFINE_PIECES).
fn stretched(
    mut durations: Vec<f64>,
    anchored: bool,
    solve_at: &SolveAt,
) -> Result<PlanOutcome, PlanError> {
    let mut out = None;
    const ATTEMPTS: usize = 6;
    for attempt in 0..ATTEMPTS {
        let max_pieces = if !anchored && attempt + 1 < ATTEMPTS {
            REFINE_PIECES
        } else {
            MAX_PIECES
        };
        let res = solve_at(&durations, max_pieces)?;
        let retry = matches!(&res, PlanOutcome::Infeasible { violations, .. }
            if violations.iter().any(|v| matches!(v.kind, ConstraintKind::HorizontalSpeed | ConstraintKind::VerticalSpeed | ConstraintKind::Acceleration | ConstraintKind::HeadingRate)))
            || matches!(
                res,
                PlanOutcome::NotConverged { .. } | PlanOutcome::SolverFailure { .. }
            );
        out = Some(res);
        // Anchored windows cannot be stretched.
        if !retry || anchored {
            break;
        }
        for d in &mut durations {
            *d *= 1.5;
        }
    }
    Ok(out.expect("loop runs at least once"))
}

/// The certified plan at `base` durations scaled by `scale`, if any.
fn certified_at(base: &[f64], scale: f64, solve_at: &SolveAt) -> Result<Option<Plan>, PlanError> {
    let d: Vec<f64> = base.iter().map(|t| t * scale).collect();
    Ok(match solve_at(&d, MAX_PIECES)? {
        PlanOutcome::Ok(p) => Some(p),
        _ => None,
    })
}

/// [`TimeAllocation::Fastest`]: from a certified plan (`best`), halve the uniform
/// scale of its durations while a certified plan exists (at most 8 times),
/// then bisect (geometric mean) between the last certified scale and the
/// first refused one until they are within [`FASTEST_TOLERANCE`]. The
/// answer is the certified plan at the smallest certified scale, with that
/// scale relative to `best`'s durations.
fn fastest(mut best: Plan, solve_at: &SolveAt) -> Result<(Plan, f64), PlanError> {
    let base = best.report.durations.clone();
    let mut hi = 1.0;
    let mut lo = None;
    let mut scale = 1.0;
    for _ in 0..8 {
        scale *= 0.5;
        match certified_at(&base, scale, solve_at)? {
            Some(p) => {
                hi = scale;
                best = p;
            }
            None => {
                lo = Some(scale);
                break;
            }
        }
    }
    if let Some(mut lo) = lo {
        while hi / lo > 1.0 + FASTEST_TOLERANCE {
            let mid = (lo * hi).sqrt();
            match certified_at(&base, mid, solve_at)? {
                Some(p) => {
                    hi = mid;
                    best = p;
                }
                None => lo = mid,
            }
        }
    }
    Ok((best, hi))
}

/// Golden-section steps of [`TimeAllocation::TimeRegularised`]'s scale
/// search (the bracket shrinks to 0.618^12 ~ 0.3% of its width).
const REGULARISED_STEPS: usize = 12;

/// [`TimeAllocation::TimeRegularised`]: `first` is the plan at the
/// refined durations `shapes[0]` (or their stretches). When it is
/// certified without iterating (no limit or clearance binds at the optimum
/// without limits) it is the answer. Otherwise, for each shape (the
/// refined durations, whose ratios are optimal without limits, and the
/// trapezoidal ones, whose ratios follow the limits), the fastest certified
/// scale `s_f` is found ([`fastest`]) and a golden-section search over the
/// scale in `[s_f, 2 s_f]` minimises `cost + time_weight * total duration`
/// over certified plans (a scale without a certified plan counts as
/// infinitely costly). The answer is the lowest-cost certified plan seen.
fn time_regularised(
    first: PlanOutcome,
    shapes: &[&[f64]],
    time_weight: f64,
    solve_at: &SolveAt,
) -> Result<PlanOutcome, PlanError> {
    let j = |p: &Plan| p.report.cost + time_weight * p.report.total_duration;
    let PlanOutcome::Ok(p1) = first else {
        return Ok(first);
    };
    if p1.report.iterations == 0 && p1.report.durations == shapes[0] {
        return Ok(PlanOutcome::Ok(p1));
    }
    let mut best = p1.clone();
    for shape in shapes {
        scale_search(shape, &j, &mut best, solve_at)?;
    }
    Ok(PlanOutcome::Ok(best))
}

/// One shape of [`time_regularised`]: its fastest certified scale (from
/// the first certified one of the shape and its stretches by 1.5x, up to
/// 5; a shape without one is skipped), then the golden-section search;
/// `best` keeps the lowest `j` seen.
fn scale_search(
    shape: &[f64],
    j: &dyn Fn(&Plan) -> f64,
    best: &mut Plan,
    solve_at: &SolveAt,
) -> Result<(), PlanError> {
    let mut start = None;
    let mut stretch = 1.0;
    for _ in 0..6 {
        if let Some(p) = certified_at(shape, stretch, solve_at)? {
            start = Some(p);
            break;
        }
        stretch *= 1.5;
    }
    let Some(start) = start else {
        return Ok(());
    };
    let (fast, _) = fastest(start, solve_at)?;
    let s_f = fast.report.total_duration / shape.iter().sum::<f64>();
    if j(&fast) < j(best) {
        *best = fast;
    }
    let eval = |scale: f64, best: &mut Plan| -> Result<f64, PlanError> {
        Ok(match certified_at(shape, scale, solve_at)? {
            Some(p) => {
                let v = j(&p);
                if v < j(best) {
                    *best = p;
                }
                v
            }
            None => f64::INFINITY,
        })
    };
    const G: f64 = 0.618_033_988_749_894_9;
    let (mut lo, mut hi) = (s_f, 2.0 * s_f);
    let mut c = hi - G * (hi - lo);
    let mut e = lo + G * (hi - lo);
    let (mut fc, mut fe) = (eval(c, best)?, eval(e, best)?);
    for _ in 0..REGULARISED_STEPS {
        if fc <= fe {
            hi = e;
            e = c;
            fe = fc;
            c = hi - G * (hi - lo);
            fc = eval(c, best)?;
        } else {
            lo = c;
            c = e;
            fc = fe;
            e = lo + G * (hi - lo);
            fe = eval(e, best)?;
        }
    }
    Ok(())
}

/// The sequential convex loop for fixed durations; an infeasible QP doubles
/// the pieces per segment up to `max_pieces` before it is the answer.
fn solve_fixed(
    form: &Form,
    req: &PlanRequest,
    bodies: &[(Body, String)],
    max_pieces: usize,
    budget: &Budget,
    work: &WorkTally,
) -> Result<PlanOutcome, PlanError> {
    budget.check()?;
    let seed = match solve_form(form) {
        EqSolve::Solved(a) => a,
        EqSolve::Inconsistent(r) => {
            return Ok(infeasible(
                format!(
                    "the boundary, waypoint and continuity conditions contradict each other for degree {} with C{} joints over {} segment(s) ({} coefficients per axis; least-squares residual {r:.3e} m): lower the fixed boundary derivatives, the continuity order, or raise the degree",
                    form.n,
                    form.k,
                    form.m(),
                    form.nv_axis()
                ),
                vec![Violation {
                    kind: ConstraintKind::Equality,
                    obstacle_index: None,
                    time: 0.0,
                    segment: 0,
                    excess: if r.is_finite() { r } else { 0.0 },
                }],
            ));
        }
        EqSolve::NotUnique => {
            return Err(PlanError::Invalid(InvalidInput::new(
                "options.velocity_weight",
                "the minimum-snap problem has no unique solution (free boundary derivatives leave a zero-snap direction); fix more boundary derivatives or set velocity_weight > 0",
            )));
        }
        EqSolve::Failed(s) => {
            return Ok(PlanOutcome::SolverFailure {
                reason: format!("equality-only solve failed: {s}"),
                best: None,
            });
        }
    };
    budget.check()?;
    let Some(seed_plan) = make_plan(form, &seed, req, bodies, 0) else {
        return Ok(PlanOutcome::SolverFailure {
            reason: "the solution has non-finite coefficients".into(),
            best: None,
        });
    };
    let v0 = plan_violations(form, &seed_plan, req);
    if v0.is_empty() {
        return Ok(PlanOutcome::Ok(seed_plan));
    }
    if form.equality_rows().len() >= form.nv_axis() {
        let reason = describe(&v0, req);
        return Ok(PlanOutcome::Infeasible {
            reason: format!(
                "the boundary, waypoint and continuity conditions leave no freedom (degree {}, C{}, {} coefficients per axis, as many conditions): the only trajectory violates: {reason}; free some boundary derivatives, raise the degree or add segments",
                form.n,
                form.k,
                form.nv_axis()
            ),
            violations: v0,
            best: Some(seed_plan),
        });
    }
    Scp::new(
        form, req, bodies, max_pieces, budget, work, seed, &seed_plan, v0,
    )
    .run()
}
