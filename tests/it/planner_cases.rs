//! The paper's cases (a), (b), (c) and the line as fixtures (setups in
//! ERRATA.md), each solved and certified, checked densely, and compared with
//! the authors' stored solutions in ../shared/data/trajectories/.
//!
//! Test report, before -> after the working-set QP and the undamped
//! fixed-point SCP (`cargo test --test it planner_cases:: -- --nocapture`):
//!
//! | case | cost before | iterations before | cost after | iterations after |
//! |---|---|---|---|---|
//! | (a) authors' setup | 13.431196 | 7 | 13.431196 | 3 |
//! | (a) degree 7 + heading limit | 13.431067 | 7 | 13.431067 | 3 |
//! | (b) wall | 10.947577 | 30 (iteration limit, best certified iterate) | 10.835989 | 10 (converged) |
//! | (c), line | unchanged (equality only) | 0 | unchanged | 0 |
//!
//! The stall rule (third round: stop after 3 certified iterations without
//! progress, answer with the lowest-cost certified iterate): (a) unchanged,
//! (b) 10.835989 in 10 iterations -> 10.822282 in 6; the loops those
//! figures came from are kept as recorded answers
//! (`plan_keeps_the_earlier_loops_answers`).

use crate::planner_check;
use crate::util;

use fwav::planner::{BoundaryState, Obstacle, PlanOutcome, PlanRequest, Shape, Waypoint, plan};
use fwav::trajectory::{Segment, Trajectory};
use nalgebra::Vector3;

fn data(name: &str) -> Trajectory {
    let p = util::shared_data(&format!("trajectories/{name}"));
    let text = std::fs::read_to_string(&p)
        .unwrap_or_else(|e| panic!("reference data {} missing: {e}", p.display()));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let segs = v["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let c = |k: &str| {
                s[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect::<Vec<f64>>()
            };
            Segment::new(s["duration_s"].as_f64().unwrap(), [c("x"), c("y"), c("z")])
        })
        .collect();
    Trajectory::new(segs).unwrap()
}

fn pv_only(p: Vector3<f64>) -> BoundaryState {
    BoundaryState {
        position: p,
        velocity: Some(Vector3::zeros()),
        acceleration: None,
        jerk: None,
    }
}

/// Authors' setup of Case (a): degree 6, p and v fixed at both ends, mu_v = 1.
pub fn case_a() -> PlanRequest {
    let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(1.0, 1.0, 1.0));
    req.start = pv_only(req.start.position);
    req.goal = pv_only(req.goal.position);
    req.durations = vec![3.0];
    req.options.degree = 6;
    req.options.continuity = 2;
    req.options.velocity_weight = 1.0;
    req.obstacles = vec![Obstacle {
        shape: Shape::Sphere {
            center: Vector3::new(0.5, 0.5, 0.5),
            radius: 0.5,
        },
        name: "ball".into(),
    }];
    req.limits.max_horizontal_speed = Some(0.8);
    req.limits.max_vertical_speed = Some(0.5);
    req
}

pub fn case_b() -> PlanRequest {
    let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(0.0, 2.0, 0.0));
    req.start = pv_only(req.start.position);
    req.goal = pv_only(req.goal.position);
    // The authors' joint is a free variable; ours are fixed points: their
    // joint position (rounded) at t = 2 s.
    req.waypoints = vec![Waypoint {
        position: Vector3::new(0.0, 1.156, -0.103),
        time: None,
    }];
    req.durations = vec![2.0, 2.0];
    req.options.degree = 6;
    req.options.continuity = 2;
    req.options.velocity_weight = 1.0;
    req.obstacles = [(0.5, -0.2), (1.5, 0.1)]
        .iter()
        .enumerate()
        .map(|(i, &(y, z))| Obstacle {
            shape: Shape::Cylinder {
                point: Vector3::new(0.0, y, z),
                axis: Vector3::x(),
                radius: 0.3,
                length: None,
            },
            name: format!("cylinder {i}"),
        })
        .collect();
    req
}

pub fn case_c() -> PlanRequest {
    let pt = |r: f64, deg: f64| {
        let a = deg.to_radians();
        Vector3::new(r * a.cos(), r * a.sin(), 0.0)
    };
    let mut req = PlanRequest::rest_to_rest(pt(1.5, 0.0), pt(1.5, 0.0));
    req.start = pv_only(req.start.position);
    req.goal = pv_only(req.goal.position);
    req.waypoints = vec![
        Waypoint {
            position: pt(0.3, 60.0),
            time: Some(2.0),
        },
        Waypoint {
            position: pt(1.5, 120.0),
            time: None,
        },
        Waypoint {
            position: pt(0.3, 180.0),
            time: Some(6.0),
        },
        Waypoint {
            position: pt(1.5, 240.0),
            time: None,
        },
        Waypoint {
            position: pt(0.3, 300.0),
            time: Some(10.0),
        },
    ];
    req.durations = vec![4.0; 3];
    req.options.degree = 6;
    req.options.continuity = 2;
    req.options.velocity_weight = 0.05;
    req
}

fn cost(tr: &Trajectory, mu_v: f64) -> f64 {
    planner_check::snap_energy(tr) + mu_v * planner_check::energy(tr, 1)
}

fn solve_and_check(name: &str, req: &PlanRequest, authors: Option<&str>) -> f64 {
    let out = plan(req).unwrap();
    let p = match &out {
        PlanOutcome::Ok(p) => p,
        o => panic!("{name}: expected OK, got {o:#?}"),
    };
    let d = planner_check::assert_certified(p, req);
    let c = &p.report.certificate;
    // certificate agrees with the dense check (dense maxima are below the exact ones)
    assert!(d.max_vh <= c.max_horizontal_speed.value * (1.0 + 1e-9) + 1e-12);
    assert!(
        c.max_horizontal_speed.value - d.max_vh < 1e-4,
        "{name}: cert {} dense {}",
        c.max_horizontal_speed.value,
        d.max_vh
    );
    assert!(d.max_vv <= c.max_vertical_speed.value * (1.0 + 1e-9) + 1e-12);
    for (k, cl) in c.clearances.iter().enumerate() {
        assert!(
            cl.lower_bound <= d.min_clearance[k] + 1e-9,
            "{name}: certified bound above a sample"
        );
        assert!(d.min_clearance[k] - cl.min_clearance < 1e-4);
    }
    let ours = cost(&p.trajectory, req.options.velocity_weight);
    assert!(
        (ours - p.report.cost).abs() <= 1e-6 * ours.max(1e-9),
        "{name}: cost {ours} vs report {}",
        p.report.cost
    );
    if let Some(f) = authors {
        let theirs = data(f);
        let dt = planner_check::dense(&theirs, req);
        println!(
            "| {name} | ours: cost {:.6}, max v_h {:.4}, max v_v {:.4}, min clearance {:?}, iterations {} | authors: cost {:.6}, max v_h {:.4}, max v_v {:.4}, min clearance {:?} |",
            p.report.cost,
            d.max_vh,
            d.max_vv,
            d.min_clearance,
            p.report.iterations,
            cost(&theirs, req.options.velocity_weight),
            dt.max_vh,
            dt.max_vv,
            dt.min_clearance
        );
    }
    p.report.cost
}

#[test]
fn case_a_ball_authors_setup() {
    solve_and_check("case (a)", &case_a(), Some("case-a-ball.json"));
}

#[test]
fn case_a_default_degree_with_heading_limit() {
    let mut req = case_a();
    req.options.degree = 7;
    req.options.continuity = 3;
    req.limits.max_heading_rate = Some(std::f64::consts::PI);
    solve_and_check("case (a) deg 7 + heading", &req, Some("case-a-ball.json"));
}

#[test]
fn case_a_one_degree6_segment_with_fixed_accelerations_is_infeasible() {
    let mut req = case_a();
    req.start.acceleration = Some(Vector3::zeros());
    req.goal.acceleration = Some(Vector3::zeros());
    match plan(&req).unwrap() {
        PlanOutcome::Infeasible {
            reason, violations, ..
        } => {
            assert!(!violations.is_empty());
            assert!(!reason.is_empty());
            println!("case (a) deg 6 fixed acc: {reason}");
        }
        o => panic!("expected infeasible, got {o:#?}"),
    }
}

#[test]
fn case_b_wall() {
    let req = case_b();
    solve_and_check("case (b)", &req, Some("case-b-wall.json"));
    // converged (stationary), not stopped by the iteration limit
    let out = plan(&req).unwrap();
    let p = out.ok().expect("ok");
    assert!(
        p.report.iterations < req.options.max_iterations,
        "case (b) used {} of {} iterations",
        p.report.iterations,
        req.options.max_iterations
    );
}

/// Answers of the sequential convex loops this one replaced, recorded at
/// revision a914879 (`cargo test --test it planner_cases:: -- --nocapture`
/// there printed them; the loops ran through `plan_with` and its `Strategy`
/// presets, removed since): (name, loop, cost, SCP iterations).
///
/// - `baseline`: the first fixed schedule (every hull constraint and plane
///   in every QP, 8 -> 16 -> 32 pieces, damping 0.5);
/// - `fixed point`: the second round (run to the fixed point and answer
///   with it; a 64-piece retry before each stretch);
/// - `rows`: the equality rows given to clarabel instead of the null-space
///   elimination;
/// - `round 4`: every QP through clarabel, every plane from 33 samples and
///   a golden-section search, no per-loop QP cache;
/// - `round 6`: the dual active-set solver and coarse far planes, but no
///   rise rule (the loop stopped by the stall rule only) and every near
///   piece's plane search over 33 samples.
///
/// Each was an independent route to the same optimum (other QP solvers,
/// other constraint schedules, other stop rules), so they stay as
/// reference answers for the loop that is left.
const EARLIER_LOOPS: [(&str, &str, f64, usize); 22] = [
    ("case (a)", "baseline", 13.431195565, 7),
    ("case (b)", "baseline", 10.947576841, 30),
    ("case (a)", "fixed point", 13.431195557, 4),
    ("case (b)", "fixed point", 10.835988233, 10),
    ("case-a-ball", "fixed point", 13.431195557, 4),
    ("case-b-wall", "fixed point", 10.835988233, 10),
    ("case-a-default", "fixed point", 136.188827316, 4),
    ("case-c-heading-limited", "fixed point", 74.187575422, 30),
    ("case (a)", "rows", 13.431195565, 3),
    ("case (b)", "rows", 10.822278466, 4),
    ("case (a)", "round 4", 13.431193830, 4),
    ("case (b)", "round 4", 10.822282275, 6),
    ("case-a-ball", "round 4", 13.431193830, 4),
    ("case-b-wall", "round 4", 10.822282275, 6),
    ("case-a-default", "round 4", 135.911301521, 4),
    ("case-c-heading-limited", "round 4", 74.187582861, 22),
    ("case (a)", "round 6", 13.431195565, 3),
    ("case (b)", "round 6", 10.822279377, 6),
    ("case-a-ball", "round 6", 13.431195565, 3),
    ("case-b-wall", "round 6", 10.822279377, 6),
    ("case-a-default", "round 6", 135.911301593, 4),
    ("case-c-heading-limited", "round 6", 74.187582998, 22),
];

/// `plan` against the earlier loops' answers ([`EARLIER_LOOPS`]) on the
/// fixtures and examples that iterate; every answer is checked densely.
///
/// - against the first schedule: the same optimum (1e-6 relative) on case
///   (a), where both converged at 32 pieces, in fewer iterations; no worse
///   on case (b), where that schedule stopped at the iteration limit;
/// - against the fixed point of round 2: never more than 1e-6 (relative)
///   above it, never more iterations; on case (b) strictly cheaper (the
///   fixed point, 10.8360, costs more than the certified iterate 3,
///   10.8223) and sooner (the stall and rise rules);
/// - against the equality-row QP: the same optimum to solver tolerance
///   (1e-6) in the same iterations;
/// - against every QP through clarabel (round 4): the same optimum to 1e-6
///   relative in at most one iteration more or less (clarabel's answers
///   are accurate to about 1e-8 relative, at the edge of the loop's 1e-7
///   convergence test: case (a) through clarabel took 4 iterations, through
///   the dual active-set solver 3), except where the stall and rise rules
///   stop sooner (case (b): 4 against 6);
/// - against round 6: the same optimum to 1e-6 in no more iterations; the
///   rise rule saves the stall rule's 2 extra iterations on case (b) (the
///   cost rises from iteration 3 on) and one on case-a-default.
#[test]
fn plan_keeps_the_earlier_loops_answers() {
    for (name, req) in &iterating_cases() {
        let p = match plan(req).unwrap() {
            PlanOutcome::Ok(p) => p,
            o => panic!("{name}: expected OK, got {o:#?}"),
        };
        planner_check::assert_certified(&p, req);
        let (c, it) = (p.report.cost, p.report.iterations);
        for (_, label, cr, itr) in EARLIER_LOOPS.iter().filter(|e| e.0 == *name) {
            println!("{name}: plan {c:.9} ({it} it), {label} {cr:.9} ({itr} it)");
            let within = (c - cr).abs() <= 1e-6 * cr;
            match *label {
                "baseline" if *name == "case (a)" => {
                    assert!(within, "{name} {label}: {c} vs {cr}");
                    assert!(it < *itr, "{name} {label}: {it} vs {itr} iterations");
                }
                "baseline" => assert!(c <= cr * (1.0 + 1e-9), "{name} {label}: {c} vs {cr}"),
                "fixed point" => {
                    assert!(c <= cr * (1.0 + 1e-6), "{name} {label}: {c} > {cr}");
                    assert!(it <= *itr, "{name} {label}: {it} > {itr} iterations");
                    if name.contains("(b)") || *name == "case-b-wall" {
                        assert!(c < cr * (1.0 - 1e-4), "{name} {label}: {c} vs {cr}");
                        assert!(it < *itr, "{name} {label}: {it} vs {itr} iterations");
                    }
                }
                "rows" => {
                    assert!(within, "{name} {label}: {c} vs {cr}");
                    assert_eq!(it, *itr, "{name} {label}");
                }
                "round 4" => {
                    assert!(within, "{name} {label}: {c} vs {cr}");
                    assert!(it <= itr + 1, "{name} {label}: {it} vs {itr} iterations");
                }
                "round 6" => {
                    assert!(within, "{name} {label}: {c} vs {cr}");
                    assert!(it <= *itr, "{name} {label}: {it} > {itr} iterations");
                    if name.contains("(b)") || *name == "case-b-wall" {
                        assert!(it + 2 <= *itr, "{name} {label}: {it} vs {itr} iterations");
                    }
                    if *name == "case-a-default" {
                        assert!(it < *itr, "{name} {label}: {it} vs {itr} iterations");
                    }
                }
                other => unreachable!("{other}"),
            }
        }
    }
}

/// The fixtures and examples whose plans iterate (obstacles or a heading
/// limit), named.
fn iterating_cases() -> [(&'static str, PlanRequest); 6] {
    [
        ("case (a)", case_a()),
        ("case (b)", case_b()),
        ("case-a-ball", example("case-a-ball")),
        ("case-b-wall", example("case-b-wall")),
        ("case-a-default", example("case-a-default")),
        ("case-c-heading-limited", example("case-c-heading-limited")),
    ]
}

/// An example request (proto3 JSON in `examples/`), converted as the RPC does.
fn example(name: &str) -> PlanRequest {
    let p = util::root().join("examples").join(format!("{name}.json"));
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let pb: fwav::api::pb::PlanTrajectoryRequest = serde_json::from_str(&text).unwrap();
    fwav::api::convert::planning::request_from_pb(&pb).unwrap()
}

#[test]
fn case_c_waypoints() {
    solve_and_check("case (c)", &case_c(), Some("case-c-waypoints.json"));
}

#[test]
fn line() {
    let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(4.0, 0.0, 0.0));
    req.start = BoundaryState {
        position: Vector3::zeros(),
        velocity: Some(Vector3::new(0.4, 0.0, 0.0)),
        acceleration: None,
        jerk: None,
    };
    req.goal = BoundaryState {
        position: Vector3::new(4.0, 0.0, 0.0),
        velocity: Some(Vector3::new(0.4, 0.0, 0.0)),
        acceleration: None,
        jerk: None,
    };
    req.durations = vec![10.0];
    req.options.degree = 6;
    req.options.continuity = 2;
    req.options.velocity_weight = 1.0;
    req.limits.max_horizontal_speed = Some(0.5);
    let c = solve_and_check("line", &req, Some("line-0p4mps.json"));
    // x = 0.4 t has zero snap; velocity energy 0.16 * 10
    assert!((c - 1.6).abs() < 1e-6, "{c}");
}

/// The soundness check of `planner_check::assert_sound` can fail: on case
/// (b)'s certified plan, each tampered claim (a maximum 1 % low or 1 %
/// high, a clearance bound above the sampled minimum, a minimum reported at
/// the wrong time) is rejected, while the true claim passes.
#[test]
fn soundness_check_rejects_tampered_certificates() {
    let req = case_b();
    let out = plan(&req).unwrap();
    let p = out.ok().expect("case (b) is OK");
    let d = planner_check::dense(&p.trajectory, &req);
    let truth = planner_check::Claimed::of(p);
    planner_check::assert_sound(&truth, &d, &p.trajectory, &req);
    let rejects = |c: &planner_check::Claimed| {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            planner_check::assert_sound(c, &d, &p.trajectory, &req)
        }))
        .is_err()
    };
    let mut tampered = Vec::new();
    for scale in [0.99, 1.01] {
        let mut c = truth.clone();
        c.max_vh *= scale;
        tampered.push((format!("max_vh x {scale}"), c));
        let mut c = truth.clone();
        c.max_acc *= scale;
        tampered.push((format!("max_acc x {scale}"), c));
    }
    let mut wire = truth.clone();
    wire.at = None;
    wire.max_vv *= 1.01;
    tampered.push(("wire max_vv x 1.01".into(), wire));
    assert!(!truth.clearances.is_empty(), "case (b) has obstacles");
    let mut c = truth.clone();
    c.clearances[0].1 = d.min_clearance[0] + 1e-3;
    c.clearances[0].0 = c.clearances[0].0.max(c.clearances[0].1);
    tampered.push(("clearance bound above the samples".into(), c));
    let mut c = truth.clone();
    c.clearances[0].2 += 0.5;
    tampered.push(("clearance at the wrong time".into(), c));
    for (what, c) in &tampered {
        assert!(rejects(c), "the check accepted a tampered claim: {what}");
    }
}

/// The report counts the QP work of its own plan: none for a closed form;
/// one QP per SCP iteration with given durations, each answered by the
/// dual active-set solver or clarabel; and the same counts when two plans
/// run at once on two threads (the counts belong to the plan, not to the
/// process).
#[test]
fn the_report_counts_its_own_qp_work() {
    let c = planned_ok("case (c)", &case_c());
    assert_eq!(c.report.work, fwav::planner::SolverWork::default());
    let b = planned_ok("case (b)", &case_b());
    let w = b.report.work;
    assert_eq!(w.qps, b.report.iterations as u64, "{w:?}");
    assert!(w.dual_solves + w.clarabel_solves >= w.qps, "{w:?}");
    assert!(w.dual_time_s > 0.0 || w.clarabel_time_s > 0.0, "{w:?}");
    let counts = |p: &fwav::planner::Plan| {
        let w = p.report.work;
        (
            w.qps,
            w.clarabel_solves,
            w.ipm_iterations,
            w.dual_solves,
            w.dual_steps,
        )
    };
    let heading = example("case-c-heading-limited");
    let alone = planned_ok("heading", &heading);
    let (x, y) = std::thread::scope(|s| {
        let x = s.spawn(|| planned_ok("case (b)", &case_b()));
        let y = s.spawn(|| planned_ok("heading", &heading));
        (x.join().unwrap(), y.join().unwrap())
    });
    assert_eq!(counts(&x), counts(&b));
    assert_eq!(counts(&y), counts(&alone));
    assert!(alone.report.work.qps >= alone.report.iterations as u64);
}

fn planned_ok(name: &str, req: &PlanRequest) -> fwav::planner::Plan {
    match plan(req).unwrap() {
        PlanOutcome::Ok(p) => p,
        o => panic!("{name}: expected OK, got {o:#?}"),
    }
}
