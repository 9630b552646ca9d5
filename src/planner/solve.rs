//! Orchestration: timing, the equality-only solve, the sequential convex
//! loop and the certificate.
//!
//! The sequential convex loop ([`Strategy::FAST`], used by [`plan`]): with
//! hull constraints it starts at 32 pieces per segment (64 after an
//! infeasible QP); each iteration builds one separating plane per (piece,
//! obstacle) at the nearest point of the reference piece (best of 33
//! samples refined by golden-section search, so planes move continuously
//! with the reference), solves the working-set QP ([`super::qp`]) over
//! the free variables only (the equality rows are eliminated by a null-space
//! basis computed once per form, [`super::qp::NullSpace`]) and certifies
//! the answer exactly. A certified iterate becomes the next
//! reference undamped (a fixed-point iteration; after 10 such steps, or
//! while violations remain, the reference is damped by 0.5). It stops,
//! converged, when a certified iterate changes the cost by at most 1e-7
//! (relative) with a step of at most 1e-3 x the problem size, or when no
//! plane binds and no heading row is in (the answer is then the optimum of
//! the obstacle-free hull restriction and collision-free, hence optimal),
//! or when 3 certified iterations in a row have not lowered the best
//! certified cost by more than 1e-7 (relative). The answer is the
//! lowest-cost certified iterate: a fixed point can cost more than an
//! earlier iterate whose planes did not reproduce themselves, and both keep
//! every limit and clearance. Every accepted iterate is certified for all
//! t; OK is only ever given with the exact certificate. With allocated
//! durations, an infeasible QP at 32 pieces per segment stretches the
//! durations by 1.5x (up to 5 times) instead of retrying at 64 pieces; the
//! last stretch, given durations and anchored windows keep the retry.
//!
//! The heading-rate limit (non-convex) enters as rows linearised at the
//! reference, at 15 sample times per segment plus the time of each
//! violation, with L1-penalised slacks and a proximal term: the quotient
//! `psi_dot` itself well above the threshold speed, its product form
//! `|x' y'' - y' x''| <= psi (x'^2 + y'^2)` near it (`heading_rows`), where
//! the quotient's `1/v^2` linearises badly; samples below the threshold
//! speed get no row.

use std::time::Instant;

use nalgebra::Vector3;

use super::alloc::allocate;
use super::basis::derivative_row;
use super::certify::{certify, violations};
use super::equality::{EqSolve, solve_form};
use super::geometry::Body;
use super::problem::{Form, Interior};
use super::qp::{HeadingRow, NullSpace, Plane, QpCache, QpResult, QpSpec, solve_qp};
use super::types::{
    ConstraintKind, Plan, PlanError, PlanOutcome, PlanReport, PlanRequest, TimeAllocation,
    Violation,
};
use super::validate::validate;
use crate::budget::Budget;
use crate::error::InvalidInput;
use crate::trajectory::poly;

type V3 = Vector3<f64>;

/// Internal shrink of the limits so the certificate holds despite solver
/// tolerances (relative). The QP's own tolerances sit well inside it (the
/// dual active-set solver meets cones to 1e-9 of their limit, clarabel's
/// working-set solves stop at 1e-8); OK is still decided only by the
/// exact certificate.
const LIMIT_BUFFER: f64 = 1e-6;
/// Internal growth of the safety margin around obstacles, metres (the
/// clearance counterpart of [`LIMIT_BUFFER`]).
const MARGIN_BUFFER: f64 = 1e-6;
/// Pieces per segment limit for the hull constraints. With given
/// durations an infeasible QP is retried at up to this many pieces
/// (the hull restriction is less conservative on shorter pieces).
const MAX_PIECES: usize = 64;
/// Pieces per segment up to which a certified stationary iterate is refined.
/// With [`Strategy::direct_pieces`] the loop starts here when there are
/// hull constraints (not 8 -> 16 -> 32: each restart cost iterations);
/// with [`Strategy::stretch_first`] and allocated durations, an infeasible
/// QP at this count stretches the durations instead of retrying at
/// [`MAX_PIECES`].
const REFINE_PIECES: usize = 32;
/// Undamped steps from certified iterates before the loop damps by 0.5.
const FULL_STEPS: usize = 10;
/// With [`Strategy::stall_stop`]: certified iterations (at one piece count)
/// without the best certified cost dropping by more than [`STALL_TOL`]
/// (relative) after which the loop stops with that best iterate.
const STALL_ITERATIONS: usize = 3;
/// Relative cost drop that counts as progress for [`STALL_ITERATIONS`].
const STALL_TOL: f64 = 1e-7;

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
    plan_with(req, Strategy::FAST)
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
    plan_with_budget(req, Strategy::FAST, budget)
}

/// [`plan`] with an explicit sequential-convex [`Strategy`] (for benchmarks
/// and comparisons; [`plan`] uses [`Strategy::FAST`]).
pub fn plan_with(req: &PlanRequest, strategy: Strategy) -> Result<PlanOutcome, InvalidInput> {
    match plan_with_budget(req, strategy, &Budget::unlimited()) {
        Ok(o) => Ok(o),
        Err(PlanError::Invalid(e)) => Err(e),
        Err(PlanError::Interrupted(i)) => {
            unreachable!("an unlimited budget never interrupts ({i})")
        }
    }
}

/// [`plan_with`] under a work [`Budget`] (see [`plan_budgeted`]).
pub fn plan_with_budget(
    req: &PlanRequest,
    strategy: Strategy,
    budget: &Budget,
) -> Result<PlanOutcome, PlanError> {
    let t_start = Instant::now();
    budget.check()?;
    validate(req)?;
    let mut out = plan_validated(req, strategy, budget)?;
    let el = t_start.elapsed().as_secs_f64();
    match &mut out {
        PlanOutcome::Ok(p) => p.report.solve_time_s = el,
        PlanOutcome::Infeasible { best, .. }
        | PlanOutcome::NotConverged { best, .. }
        | PlanOutcome::SolverFailure { best, .. } => {
            if let Some(p) = best {
                p.report.solve_time_s = el;
            }
        }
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

/// Joints and interior waypoints for given durations.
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
                if next < m && (tw - joint_times[next]).abs() <= tol {
                    joints.push(w.position);
                    next += 1;
                } else if tw < joint_times[next] {
                    let seg = next - 1;
                    let s = (tw - joint_times[seg]) / req.durations[seg];
                    if s <= 1e-9 {
                        return Err(InvalidInput::new(
                            format!("waypoints[{i}].time_s"),
                            format!(
                                "{tw} s coincides with joint {seg}, which already has a position"
                            ),
                        ));
                    }
                    interior.push(Interior {
                        segment: seg,
                        s,
                        position: w.position,
                        waypoint: i,
                    });
                } else {
                    return Err(InvalidInput::new(
                        format!("waypoints[{i}].time_s"),
                        format!(
                            "{tw} s is past joint {next} at {} s, which has no waypoint",
                            joint_times[next]
                        ),
                    ));
                }
            }
        }
    }
    if next != m {
        return Err(InvalidInput::new(
            "segment_durations_s",
            format!(
                "{m} durations need {} joint waypoints (untimed, or timed at a joint), got {}",
                m - 1,
                next - 1
            ),
        ));
    }
    joints.push(req.goal.position);
    Ok((joints, interior))
}

/// Largest `segments x obstacles` the constrained path accepts.
pub const MAX_SEGMENT_OBSTACLE_PAIRS: usize = 200_000;

fn plan_validated(
    req: &PlanRequest,
    strategy: Strategy,
    budget: &Budget,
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
        return solve_fixed(&form, req, &bodies, strategy, MAX_PIECES, budget);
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
    let mut durations = allocate(&joints, &anchors, &req.limits);
    if let TimeAllocation::Refined { time_weight } = o.time_allocation {
        // (anchored joint times are kept: see `alloc::refine`)
        durations = super::alloc::refine(
            &base(durations.clone(), joints.clone(), Vec::new()),
            time_weight,
            &anchors,
        );
    }
    let mut out = None;
    let anchored = anchors[1..].iter().any(Option::is_some);
    // Solves with allocated durations: the first, then up to 5 stretches of
    // every duration by 1.5x while the answer is infeasible on a limit, not
    // converged or a solver failure. Anchored windows are never stretched;
    // with `stretch_first` only the last attempt keeps the 64-piece retry.
    const ATTEMPTS: usize = 6;
    for attempt in 0..ATTEMPTS {
        budget.check()?;
        let form = base(durations.clone(), joints.clone(), Vec::new());
        let max_pieces = if strategy.stretch_first && !anchored && attempt + 1 < ATTEMPTS {
            REFINE_PIECES
        } else {
            MAX_PIECES
        };
        let res = solve_fixed(&form, req, &bodies, strategy, max_pieces, budget)?;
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

fn make_plan(
    form: &Form,
    a: &[f64],
    req: &PlanRequest,
    bodies: &[(Body, String)],
    iterations: usize,
) -> Option<Plan> {
    let trajectory = form.trajectory(a)?;
    let (cost, snap_energy) = form.cost(a);
    let certificate = certify(form, a, &req.limits, bodies, req.options.safety_margin);
    Some(Plan {
        report: PlanReport {
            cost,
            snap_energy,
            solve_time_s: 0.0,
            iterations,
            certificate,
            durations: form.durations.clone(),
            total_duration: trajectory.duration(),
        },
        trajectory,
    })
}

fn segment_at(form: &Form, time: f64) -> usize {
    let starts = form.starts();
    starts.partition_point(|&s| s <= time).saturating_sub(1)
}

fn plan_violations(form: &Form, p: &Plan, req: &PlanRequest) -> Vec<Violation> {
    let mut v = violations(
        &p.report.certificate,
        &req.limits,
        req.options.safety_margin,
    );
    for x in &mut v {
        if x.kind == ConstraintKind::Obstacle {
            x.segment = segment_at(form, x.time);
        }
    }
    v
}

fn describe(v: &[Violation], req: &PlanRequest) -> String {
    v.iter()
        .map(|x| {
            let what = match x.obstacle_index {
                Some(i) => format!("obstacle {i} ('{}')", req.obstacles[i].name),
                None => x.kind.name().to_string(),
            };
            format!(
                "{what} exceeded by {:.6} at t = {:.4} s (segment {})",
                x.excess, x.time, x.segment
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Choices of the sequential convex loop (all on in [`plan`]; the bench
/// compares with the earlier fixed schedule through [`plan_with`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Strategy {
    /// Working-set generation of hull constraints and planes.
    pub lazy: bool,
    /// Start at the refined piece count when hull constraints exist
    /// (instead of 8 -> 16 -> 32 after each convergence).
    pub direct_pieces: bool,
    /// The fixed-point loop: undamped steps from certified iterates (up to
    /// `FULL_STEPS`), golden-section plane normals, the "no binding plane"
    /// optimality test and the converged iterate as the answer (instead of
    /// sampled normals, damping 0.5 always and the best iterate seen).
    pub full_step: bool,
    /// Eliminate the equality rows from every QP (a particular solution
    /// plus an orthonormal null-space basis, from one SVD per form; see
    /// [`super::qp::NullSpace`]) instead of passing them to clarabel; the
    /// reduced QPs are solved without clarabel's iterative refinement.
    pub nullspace: bool,
    /// Stop once the lowest certified cost has not dropped by more than
    /// 1e-7 (relative) over 3 certified iterations, and answer with the
    /// lowest-cost certified iterate (also when the loop converges): every
    /// certified iterate keeps all limits and clearances for all t, and a
    /// stationary iterate can cost more than an earlier one whose planes did
    /// not reproduce themselves (case (b): 10.8223 at iteration 3, against
    /// 10.8360 at the fixed point, iteration 10).
    pub stall_stop: bool,
    /// With allocated durations that may still be stretched by 1.5x, an
    /// infeasible QP at 32 pieces per segment stretches the durations at
    /// once instead of retrying at 64 pieces (the retry is kept for given
    /// durations, anchored windows and the last stretch).
    pub stretch_first: bool,
    /// Solve each working-set QP of the null-space path with the dense
    /// dual active-set solver ([`super::dual`]; tangent cuts for the
    /// cones), falling back to clarabel when it reports infeasibility or
    /// fails, instead of always calling clarabel.
    pub dual_active_set: bool,
    /// Pieces farther from an obstacle than twice their own length get
    /// their separating plane from 9 samples instead of 33 samples and a
    /// golden-section search (any admissible normal is a valid plane; a
    /// plane that far from the reference does not bind).
    pub coarse_far_planes: bool,
    /// Keep the hull candidate blocks (speed and acceleration cones, their
    /// rows mapped to the QP variables) and the control-point matrices
    /// across the QPs of one loop ([`super::qp::QpCache`]) instead of
    /// rebuilding them for every QP.
    pub qp_cache: bool,
    /// Stop as soon as a certified iterate costs more (by over 1e-7
    /// relative) than the certified iterate just before it, when that one
    /// is the lowest so far, and answer with it. From a certified iterate
    /// whose pieces' hulls clear the obstacles, the next QP contains that
    /// iterate, so its cost cannot rise; a rise means the planes no longer
    /// reproduce the iterate and the loop drifts (case (b): 10.8223 at
    /// iteration 3, then 10.8268, 10.8309, 10.8354), which the stall rule
    /// only notices 3 iterations later.
    pub stop_on_rise: bool,
    /// With [`Strategy::coarse_far_planes`], a near piece's golden-section
    /// search brackets the best of the 9 coarse samples (a quarter of the
    /// piece, 28 steps) instead of the best of 33 further samples (1/16 of
    /// it, 25 steps): the same final bracket, 39 distance evaluations
    /// instead of 69.
    pub coarse_bracket: bool,
}

impl Strategy {
    /// The default strategy of [`plan`].
    pub const FAST: Strategy = Strategy {
        lazy: true,
        direct_pieces: true,
        full_step: true,
        nullspace: true,
        stall_stop: true,
        stretch_first: true,
        dual_active_set: true,
        coarse_far_planes: true,
        qp_cache: true,
        stop_on_rise: true,
        coarse_bracket: true,
    };
    /// [`Strategy::FAST`] of the sixth speed round (the loop stops only by
    /// the stall rule; every near piece's plane from 33 samples and a
    /// golden-section search), kept for benchmarks.
    pub const ROUND6: Strategy = Strategy {
        stop_on_rise: false,
        coarse_bracket: false,
        ..Strategy::FAST
    };
    /// [`Strategy::FAST`] of the fourth speed round (every QP through
    /// clarabel), kept for benchmarks.
    pub const ROUND4: Strategy = Strategy {
        dual_active_set: false,
        coarse_far_planes: false,
        qp_cache: false,
        ..Strategy::ROUND6
    };
    /// [`Strategy::FAST`] of the second speed round (the loop runs to the
    /// fixed point and answers with it; a 64-piece retry before each
    /// stretch), kept for benchmarks.
    pub const ROUND2: Strategy = Strategy {
        lazy: true,
        direct_pieces: true,
        full_step: true,
        nullspace: true,
        stall_stop: false,
        stretch_first: false,
        dual_active_set: false,
        coarse_far_planes: false,
        qp_cache: false,
        stop_on_rise: false,
        coarse_bracket: false,
    };
    /// [`Strategy::FAST`] of the first speed round (equality rows in the
    /// QP, clarabel's iterative refinement on), kept for benchmarks.
    pub const ROUND1: Strategy = Strategy {
        lazy: true,
        direct_pieces: true,
        full_step: true,
        nullspace: false,
        stall_stop: false,
        stretch_first: false,
        dual_active_set: false,
        coarse_far_planes: false,
        qp_cache: false,
        stop_on_rise: false,
        coarse_bracket: false,
    };
    /// The earlier fixed schedule (every constraint in every QP, 8 pieces
    /// doubling, damping 0.5), kept for benchmarks.
    pub const BASELINE: Strategy = Strategy {
        lazy: false,
        direct_pieces: false,
        full_step: false,
        nullspace: false,
        stall_stop: false,
        stretch_first: false,
        dual_active_set: false,
        coarse_far_planes: false,
        qp_cache: false,
        stop_on_rise: false,
        coarse_bracket: false,
    };
}

/// The sequential convex loop for fixed durations; an infeasible QP doubles
/// the pieces per segment up to `max_pieces` before it is the answer.
fn solve_fixed(
    form: &Form,
    req: &PlanRequest,
    bodies: &[(Body, String)],
    strategy: Strategy,
    max_pieces: usize,
    budget: &Budget,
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
    let l = &req.limits;
    let margin = req.options.safety_margin + MARGIN_BUFFER;
    let shrink = 1.0 - LIMIT_BUFFER;
    let hull = !bodies.is_empty()
        || l.max_horizontal_speed.is_some()
        || l.max_vertical_speed.is_some()
        || l.max_acceleration.is_some();
    let mut pieces = if strategy.direct_pieces && hull {
        REFINE_PIECES
    } else if bodies.is_empty() {
        4
    } else {
        8
    };
    let scale = {
        let mut lo = form.joints[0];
        let mut hi = lo;
        for j in &form.joints {
            lo = lo.inf(j);
            hi = hi.sup(j);
        }
        (hi - lo).norm().max(1e-3)
    };
    let j0 = seed_plan.report.cost.max(1e-12);
    let plane_penalty = 1e3 * j0 / scale;
    let heading_penalty = l.max_heading_rate.map_or(0.0, |p| 1e3 * j0 / p);
    let mut reference = seed.clone();
    let mut best: Option<Plan> = None;
    let mut last: Option<Plan> = None;
    let mut last_cost = f64::INFINITY;
    let mut heading_samples: Vec<(usize, f64)> = Vec::new();
    let mut stuck = false;
    let max_it = req.options.max_iterations;
    let mut it = 0;
    let mut last_violations = v0;
    let mut full_steps = 0usize;
    // Certified iterations at this piece count since the best cost dropped.
    let mut stall = 0usize;
    // The previous iteration was certified and set the lowest cost.
    let mut last_was_best = false;
    let nullspace = if strategy.nullspace {
        NullSpace::new(form)
    } else {
        None
    };
    let qp_cache = QpCache::default();
    while it < max_it {
        budget.check()?;
        it += 1;
        let was_best = std::mem::replace(&mut last_was_best, false);
        let planes = build_planes(form, &reference, pieces, bodies, margin, &strategy, budget)?;
        if l.max_heading_rate.is_some() {
            for v in &last_violations {
                if v.kind == ConstraintKind::HeadingRate {
                    let s = (v.time - form.starts()[v.segment]) / form.durations[v.segment];
                    if !heading_samples
                        .iter()
                        .any(|&(g, t)| g == v.segment && (t - s).abs() < 1e-3)
                    {
                        heading_samples.push((v.segment, s.clamp(0.0, 1.0)));
                    }
                }
            }
            if heading_samples.len() < 8 * form.m()
                && last_violations
                    .iter()
                    .any(|v| v.kind == ConstraintKind::HeadingRate)
            {
                for seg in 0..form.m() {
                    for q in 1..16 {
                        let s = q as f64 / 16.0;
                        if !heading_samples
                            .iter()
                            .any(|&(g, t)| g == seg && (t - s).abs() < 1e-9)
                        {
                            heading_samples.push((seg, s));
                        }
                    }
                }
            }
        }
        let heading = l.max_heading_rate.map_or(Vec::new(), |psi| {
            heading_rows(
                form,
                &reference,
                &heading_samples,
                psi * shrink * 0.98,
                l.heading_rate_min_speed,
            )
        });
        let spec = QpSpec {
            form,
            pieces,
            vh: l.max_horizontal_speed.map(|v| v * shrink),
            vv: l.max_vertical_speed.map(|v| v * shrink),
            amax: l.max_acceleration.map(|v| v * shrink),
            planes,
            plane_penalty,
            heading,
            heading_penalty,
            proximal: if heading_samples.is_empty() {
                None
            } else {
                Some((1e-3 * j0 / (scale * scale), &reference))
            },
            reference: Some(&reference),
            lazy: strategy.lazy,
            nullspace: nullspace.as_ref(),
            dual: strategy.dual_active_set,
            cache: strategy.qp_cache.then_some(&qp_cache),
            budget: Some(budget),
        };
        let qp = solve_qp(&spec);
        tracing::debug!(
            iteration = it,
            pieces,
            planes = spec.planes.len(),
            heading_rows = spec.heading.len(),
            result = match &qp {
                QpResult::Solved {
                    plane_slack,
                    heading_slack,
                    by_dual,
                    ..
                } => format!(
                    "solved ({}), slack {plane_slack:.3e} m / {heading_slack:.3e} rad/s",
                    if *by_dual {
                        "dual active set"
                    } else {
                        "clarabel"
                    }
                ),
                QpResult::Infeasible(_) => "infeasible".to_string(),
                QpResult::Failed(s) => s.clone(),
                QpResult::Interrupted(i) => i.to_string(),
            },
            "planner SCP step"
        );
        match qp {
            QpResult::Interrupted(i) => return Err(i.into()),
            QpResult::Infeasible(tags) => {
                if pieces < max_pieces {
                    pieces *= 2;
                    continue;
                }
                let mut vs: Vec<Violation> = Vec::new();
                let mut kinds: Vec<(ConstraintKind, f64, usize, Option<usize>, f64)> = Vec::new();
                let mut tags = tags;
                tags.sort_by(|a, b| b.1.total_cmp(&a.1));
                for (t, w) in tags.iter().take(200) {
                    if !kinds.iter().any(|k| k.0 == t.kind && k.3 == t.obstacle) {
                        kinds.push((t.kind, t.time, t.segment, t.obstacle, *w));
                    }
                }
                for k in &kinds {
                    vs.push(Violation {
                        kind: k.0,
                        obstacle_index: k.3,
                        time: k.1,
                        segment: k.2,
                        excess: 0.0,
                    });
                }
                let names = kinds
                    .iter()
                    .map(|k| {
                        format!(
                            "{} (binding around t = {:.4} s, segment {})",
                            k.0.name(),
                            k.1,
                            k.2
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(", ");
                let reason = format!(
                    "no trajectory of degree {} with these durations meets the {}; infeasibility certificate (convex-hull restriction with {} pieces per segment) involves: {}",
                    form.n,
                    if kinds.iter().any(|k| k.0 == ConstraintKind::Equality) {
                        "equalities and limits"
                    } else {
                        "limits together with the boundary, waypoint and continuity equalities"
                    },
                    pieces,
                    if names.is_empty() {
                        "the equalities".to_string()
                    } else {
                        names
                    }
                );
                return Ok(PlanOutcome::Infeasible {
                    reason,
                    violations: vs,
                    best: best.or(last),
                });
            }
            QpResult::Failed(s) => {
                return Ok(match best {
                    Some(b) => PlanOutcome::Ok(b),
                    None => PlanOutcome::SolverFailure {
                        reason: s,
                        best: last,
                    },
                });
            }
            QpResult::Solved {
                a, binding_planes, ..
            } => {
                budget.check()?;
                let Some(p) = make_plan(form, &a, req, bodies, it) else {
                    return Ok(PlanOutcome::SolverFailure {
                        reason: "non-finite iterate".into(),
                        best,
                    });
                };
                let vs = plan_violations(form, &p, req);
                let step = a
                    .iter()
                    .zip(&reference)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0_f64, f64::max);
                let cost = p.report.cost;
                tracing::debug!(
                    iteration = it,
                    cost,
                    certified = vs.is_empty(),
                    step_m = step,
                    "planner SCP iterate"
                );
                let converged = (cost - last_cost).abs() <= 1e-7 * cost.abs().max(1e-12)
                    && (!strategy.full_step || step <= 1e-3 * scale);
                // No plane shapes the optimum and no heading linearisation
                // or proximal term is in: the QP answer is the global optimum
                // of the obstacle-free hull restriction, so a certified one
                // is stationary (optimal) for the obstacle problem too.
                let planes_free =
                    strategy.full_step && binding_planes == 0 && heading_samples.is_empty();
                if vs.is_empty() {
                    let rose = strategy.stop_on_rise
                        && was_best
                        && best
                            .as_ref()
                            .is_some_and(|b| cost > b.report.cost * (1.0 + STALL_TOL));
                    if best
                        .as_ref()
                        .is_none_or(|b| cost < b.report.cost * (1.0 - STALL_TOL))
                    {
                        stall = 0;
                    } else {
                        stall += 1;
                    }
                    if best.as_ref().is_none_or(|b| cost < b.report.cost) {
                        best = Some(p.clone());
                        last_was_best = true;
                    }
                    let stalled = strategy.stall_stop && stall >= STALL_ITERATIONS;
                    if converged || planes_free || step <= 1e-9 * scale || stalled || rose {
                        // Certified and stationary: subdivide to shrink the
                        // hull conservatism while iterations remain.
                        if bodies.is_empty()
                            && !(l.max_horizontal_speed.is_some()
                                || l.max_vertical_speed.is_some()
                                || l.max_acceleration.is_some())
                            || pieces >= REFINE_PIECES
                        {
                            if strategy.full_step && !strategy.stall_stop {
                                // The answer is the stationary iterate (an
                                // earlier one may have had a lower cost from
                                // planes that do not reproduce themselves).
                                best = Some(p);
                            }
                            break;
                        }
                        pieces *= 2;
                        stall = 0;
                        last_was_best = false;
                        last_cost = f64::INFINITY;
                        last_violations = vs;
                        reference = a;
                        continue;
                    }
                } else if step <= 1e-9 * scale && it > 2 {
                    stuck = true;
                    last_violations = vs;
                    last = Some(p);
                    break;
                }
                last_cost = cost;
                // Damp the linearisation point while violations remain
                // (undamped steps can cycle between separating planes).
                // A certified iterate is collision-free: take it as the new
                // linearisation point (a fixed-point iteration), damping
                // only after FULL_STEPS such steps in case it cycles.
                if it == 1 || (strategy.full_step && vs.is_empty() && full_steps < FULL_STEPS) {
                    if it > 1 {
                        full_steps += 1;
                    }
                    reference = a;
                } else {
                    for (r, x) in reference.iter_mut().zip(&a) {
                        *r = 0.5 * (*r + x);
                    }
                }
                last_violations = vs;
                last = Some(p);
            }
        }
    }
    if let Some(mut b) = best {
        b.report.iterations = it;
        return Ok(PlanOutcome::Ok(b));
    }
    let reason = describe(&last_violations, req);
    if stuck {
        let has = |k| last_violations.iter().any(|v| v.kind == k);
        let nonconvex = match (
            has(ConstraintKind::Obstacle),
            has(ConstraintKind::HeadingRate),
        ) {
            (true, true) => "obstacle avoidance and the heading-rate limit are non-convex",
            (true, false) => "obstacle avoidance is non-convex",
            (false, true) => "the heading-rate limit is non-convex",
            (false, false) => "the problem is non-convex",
        };
        Ok(PlanOutcome::Infeasible {
            reason: format!(
                "the sequential convex method reached a stationary point that still violates: {reason} ({nonconvex}: this is a local answer; try more segments, a higher degree or longer durations)"
            ),
            violations: last_violations,
            best: last,
        })
    } else {
        Ok(PlanOutcome::NotConverged {
            reason: format!("after {it} iterations still violated: {reason}"),
            violations: last_violations,
            best: last,
        })
    }
}

fn pos(form: &Form, a: &[f64], seg: usize, s: f64) -> V3 {
    V3::new(
        poly::eval(form.coeffs(a, 0, seg), s),
        poly::eval(form.coeffs(a, 1, seg), s),
        poly::eval(form.coeffs(a, 2, seg), s),
    )
}

fn vel_s(form: &Form, a: &[f64], seg: usize, s: f64) -> V3 {
    V3::new(
        poly::eval_derivative(form.coeffs(a, 0, seg), 1, s),
        poly::eval_derivative(form.coeffs(a, 1, seg), 1, s),
        poly::eval_derivative(form.coeffs(a, 2, seg), 1, s),
    )
}

fn deterministic_perpendicular(u: &V3) -> V3 {
    let c = V3::z().cross(u);
    if c.norm() > 1e-6 {
        c.normalize()
    } else {
        V3::x().cross(u).normalize()
    }
}

/// Separating planes for every (piece, obstacle), from the reference
/// (golden-section normals with `strategy.full_step`; coarse planes for
/// far pieces and the coarse bracket for near ones as `strategy` says).
fn build_planes(
    form: &Form,
    a: &[f64],
    pieces: usize,
    bodies: &[(Body, String)],
    margin: f64,
    strategy: &Strategy,
    budget: &Budget,
) -> Result<Vec<Plane>, crate::budget::Interrupted> {
    let refine = strategy.full_step;
    let coarse_far = strategy.coarse_far_planes;
    let mut out = Vec::new();
    // Intervals of the nearest-point search on a piece: 33 samples, then a
    // golden-section refinement (25 steps) so planes move continuously with
    // the reference; with `coarse_far_planes` 9 samples first, which alone
    // give the plane of a far piece (and, with `coarse_bracket`, the
    // bracket of a near one).
    const SAMPLES: usize = 32;
    const COARSE: usize = 8;
    for (oi, (body, _)) in bodies.iter().enumerate() {
        for seg in 0..form.m() {
            // (one obstacle and segment: `pieces` golden-section searches)
            budget.check()?;
            for p in 0..pieces {
                let s0 = p as f64 / pieces as f64;
                let s1 = (p + 1) as f64 / pieces as f64;
                // the separating plane of this piece with admissible normal `n`
                let plane = |n: V3| Plane {
                    segment: seg,
                    s0,
                    s1,
                    n,
                    rhs: body.support(&n) + margin,
                    obstacle: oi,
                };
                // Nearest of `count + 1` evenly spaced samples of the
                // reference piece (distance, s, point, gradient), and the
                // sampled path length.
                let nearest = |count: usize| {
                    let mut best = (f64::INFINITY, 0.0, V3::zeros(), V3::zeros());
                    let mut path = 0.0;
                    let mut prev: Option<V3> = None;
                    for q in 0..=count {
                        let s = s0 + (s1 - s0) * q as f64 / count as f64;
                        let x = pos(form, a, seg, s);
                        let (d, g) = body.signed_distance(&x);
                        if d < best.0 {
                            best = (d, s, x, g);
                        }
                        if let Some(p) = prev {
                            path += (x - p).norm();
                        }
                        prev = Some(x);
                    }
                    (best, path)
                };
                let mut best = (f64::INFINITY, 0.0, V3::zeros(), V3::zeros());
                if coarse_far {
                    // A piece farther from the body than twice its own
                    // sampled length gets its plane from 9 samples: any
                    // admissible normal gives a valid separating plane, and
                    // one this far from the reference does not bind.
                    let (coarse, path) = nearest(COARSE);
                    best = coarse;
                    if best.0 > 2.0 * path
                        && let Some(n) = body.admissible_normal(best.3)
                    {
                        out.push(plane(n));
                        continue;
                    }
                }
                // With the coarse samples at hand, the golden-section search
                // may bracket their best (a quarter of the piece) instead of
                // the best of 33 samples (1/16 of it).
                let bracket = coarse_far && strategy.coarse_bracket && refine;
                let count = if bracket { COARSE } else { SAMPLES };
                if !bracket {
                    best = nearest(SAMPLES).0;
                }
                if refine {
                    // Golden-section search around the best sample, so the
                    // plane moves continuously with the reference (a
                    // fixed-point iteration over sampled normals jitters).
                    let h = (s1 - s0) / count as f64;
                    let (mut lo, mut hi) = ((best.1 - h).max(s0), (best.1 + h).min(s1));
                    let f = |s: f64| body.signed_distance(&pos(form, a, seg, s)).0;
                    const G: f64 = 0.618_033_988_749_894_9;
                    let mut c = hi - G * (hi - lo);
                    let mut e = lo + G * (hi - lo);
                    let (mut fc, mut fe) = (f(c), f(e));
                    // the same final bracket: (1/4) 0.618^28 ~ (1/16) 0.618^25
                    for _ in 0..if bracket { 28 } else { 25 } {
                        if fc < fe {
                            hi = e;
                            e = c;
                            fe = fc;
                            c = hi - G * (hi - lo);
                            fc = f(c);
                        } else {
                            lo = c;
                            c = e;
                            fc = fe;
                            e = lo + G * (hi - lo);
                            fe = f(e);
                        }
                    }
                    let s = 0.5 * (lo + hi);
                    let x = pos(form, a, seg, s);
                    let (d, g) = body.signed_distance(&x);
                    if d < best.0 {
                        best = (d, s, x, g);
                    }
                }
                let (d, s, x, g) = best;
                let n = if d > 0.0 {
                    body.admissible_normal(g)
                } else {
                    // Penetrating: push sideways from the local direction of travel.
                    let mut u = vel_s(form, a, seg, s);
                    if u.norm() < 1e-9 {
                        u = form.joints[seg + 1] - form.joints[seg];
                    }
                    if u.norm() < 1e-12 {
                        u = V3::x();
                    }
                    let u = u.normalize();
                    let c = body.center();
                    let r = x - c;
                    let w = r - u * u.dot(&r);
                    let dir = if w.norm() > 1e-6 * (1.0 + r.norm()) {
                        w
                    } else {
                        deterministic_perpendicular(&u)
                    };
                    body.admissible_normal(dir)
                        .or_else(|| body.admissible_normal(deterministic_perpendicular(&u)))
                        .or_else(|| body.admissible_normal(g))
                };
                let Some(n) = n else { continue };
                out.push(plane(n));
            }
        }
    }
    Ok(out)
}

/// Horizontal speeds (as multiples of the heading threshold) below which a
/// heading sample is linearised in the product form (see [`heading_rows`]):
/// the quotient form above 1.2x the threshold speed, the product form
/// between 1x and 1.2x, and no row below the threshold.
const HEADING_PRODUCT_BAND: f64 = 1.2;

/// Linearised heading-rate rows at the sample points where the reference
/// has horizontal speed above the threshold `thr` (m/s); `psi` in rad/s.
///
/// Well above the threshold the row linearises the quotient
/// `psi_dot = (x' y'' - y' x'') / (x'^2 + y'^2)` between `-psi` and `psi`.
/// Near it (up to [`HEADING_PRODUCT_BAND`] x `thr`) the quotient's
/// `1/v^2` makes that linearisation useless (a step that slows the vehicle
/// a little changes `psi_dot` a lot), so two rows linearise the product
/// form `+-(x' y'' - y' x'') - psi (x'^2 + y'^2) <= 0` instead (the same
/// set where the speed is nonzero, polynomial in the coefficients), each
/// divided by the reference's `v^2` so it reads in rad/s like the others.
fn heading_rows(
    form: &Form,
    a: &[f64],
    samples: &[(usize, f64)],
    psi: f64,
    thr: f64,
) -> Vec<HeadingRow> {
    let starts = form.starts();
    let mut out = Vec::new();
    for &(seg, s) in samples {
        let t = form.durations[seg];
        let cx = form.coeffs(a, 0, seg);
        let cy = form.coeffs(a, 1, seg);
        let (x1, y1) = (
            poly::eval_derivative(cx, 1, s),
            poly::eval_derivative(cy, 1, s),
        );
        let (x2, y2) = (
            poly::eval_derivative(cx, 2, s),
            poly::eval_derivative(cy, 2, s),
        );
        // Normalised-time derivatives: v = x1 / t, a = x2 / t^2.
        let d = x1 * x1 + y1 * y1;
        if d <= (thr * t).powi(2) {
            continue;
        }
        let num = x1 * y2 - y1 * x2;
        let r1 = derivative_row(form.n, 1, s);
        let r2 = derivative_row(form.n, 2, s);
        let time = starts[seg] + s * t;
        // One linear row `gx1 x1 + gy1 y1 + gx2 x2 + gy2 y2` over the
        // coefficients, with `g . a0` at the reference.
        let row = |gx1: f64, gy1: f64, gx2: f64, gy2: f64| {
            let mut cols = Vec::with_capacity(2 * form.nc());
            let mut ga = 0.0;
            for k in 0..form.nc() {
                let cxk = gx1 * r1[k] + gx2 * r2[k];
                let cyk = gy1 * r1[k] + gy2 * r2[k];
                let ix = form.idx(0, seg, k);
                let iy = form.idx(1, seg, k);
                ga += cxk * a[ix] + cyk * a[iy];
                cols.push((ix, cxk));
                cols.push((iy, cyk));
            }
            (cols, ga)
        };
        if d <= (HEADING_PRODUCT_BAND * thr * t).powi(2) {
            // h(a) = (sign num / t - psi d) / d0 <= 0, linearised at the
            // reference: g . a <= g . a0 - h0.
            for sign in [1.0, -1.0] {
                let h0 = (sign * num / t - psi * d) / d;
                let (cols, ga) = row(
                    (sign * y2 / t - psi * 2.0 * x1) / d,
                    (-sign * x2 / t - psi * 2.0 * y1) / d,
                    -sign * y1 / t / d,
                    sign * x1 / t / d,
                );
                out.push(HeadingRow {
                    cols,
                    lo: f64::NEG_INFINITY,
                    hi: ga - h0,
                    segment: seg,
                    time,
                });
            }
            continue;
        }
        let f = num / d / t;
        let (cols, ga) = row(
            (y2 * d - num * 2.0 * x1) / (d * d) / t,
            (-x2 * d - num * 2.0 * y1) / (d * d) / t,
            -y1 / d / t,
            x1 / d / t,
        );
        // f(a) ~ f0 + g (a - a0) in [-psi, psi]
        out.push(HeadingRow {
            cols,
            lo: -psi - f + ga,
            hi: psi - f + ga,
            segment: seg,
            time,
        });
    }
    out
}
