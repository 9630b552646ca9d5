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
//! (b) 10.835989 in 10 iterations -> 10.822282 in 6
//! (`stall_rule_answers_the_lowest_certified_cost_no_later`).

use crate::planner_check;
use crate::util;

use fwav::planner::{
    BoundaryState, Obstacle, PlanOutcome, PlanRequest, Shape, Strategy, Waypoint, plan, plan_with,
};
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

/// The OK plan of `req` under `s` (panics naming `name` otherwise).
fn planned(name: &str, req: &PlanRequest, s: Strategy) -> fwav::planner::Plan {
    match plan_with(req, s).unwrap() {
        PlanOutcome::Ok(p) => p,
        o => panic!("{name} ({s:?}): expected OK, got {o:#?}"),
    }
}

fn ok_cost(req: &PlanRequest, s: Strategy) -> (f64, usize) {
    let p = planned("", req, s);
    (p.report.cost, p.report.iterations)
}

/// The working-set QP and fixed-point loop against the earlier schedule
/// (every constraint in every QP, 8 -> 16 -> 32 pieces, damping 0.5): on
/// Case (a), where both end converged at 32 pieces, the same optimum; on
/// Case (b) (the old schedule stops at the iteration limit) no worse.
#[test]
fn fast_strategy_matches_the_full_qp_schedule() {
    let a = case_a();
    let (fast, it_fast) = ok_cost(&a, Strategy::FAST);
    let (base, it_base) = ok_cost(&a, Strategy::BASELINE);
    println!("case (a): fast {fast:.9} ({it_fast} it), baseline {base:.9} ({it_base} it)");
    assert!((fast - base).abs() <= 1e-6 * base, "{fast} vs {base}");
    assert!(it_fast < it_base);
    let b = case_b();
    let (fast, it_fast) = ok_cost(&b, Strategy::FAST);
    let (base, it_base) = ok_cost(&b, Strategy::BASELINE);
    println!("case (b): fast {fast:.9} ({it_fast} it), baseline {base:.9} ({it_base} it)");
    assert!(fast <= base * (1.0 + 1e-9), "{fast} vs {base}");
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

/// Segment durations of a plan, s.
fn durations(p: &fwav::planner::Plan) -> Vec<f64> {
    p.trajectory.segments().iter().map(|s| s.duration).collect()
}

/// An example request (proto3 JSON in `examples/`), converted as the RPC does.
fn example(name: &str) -> PlanRequest {
    let p = util::root().join("examples").join(format!("{name}.json"));
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let pb: fwav::api::pb::PlanTrajectoryRequest = serde_json::from_str(&text).unwrap();
    fwav::api::convert::planning::request_from_pb(&pb).unwrap()
}

/// `plan` (the stall rule: stop after 3 certified iterations without
/// progress and answer with the lowest-cost certified iterate; a stretch
/// before a 64-piece retry) against the second round's loop
/// (`Strategy::ROUND2`: run to the fixed point and answer with it) on the
/// fixtures and examples that iterate. `plan` never costs more than 1e-6
/// (relative) above it, never takes more iterations and keeps the
/// durations; its answer is checked densely.
/// On case (b) it is strictly cheaper and strictly sooner (the fixed point,
/// 10.8360, costs more than the certified iterate 3, 10.8223).
#[test]
fn stall_rule_answers_the_lowest_certified_cost_no_later() {
    for (name, req) in iterating_cases() {
        let fast = match plan(&req).unwrap() {
            PlanOutcome::Ok(p) => p,
            o => panic!("{name}: expected OK, got {o:#?}"),
        };
        let fixed = match plan_with(&req, Strategy::ROUND2).unwrap() {
            PlanOutcome::Ok(p) => p,
            o => panic!("{name} (round 2): expected OK, got {o:#?}"),
        };
        planner_check::assert_certified(&fast, &req);
        let (cf, cr) = (fast.report.cost, fixed.report.cost);
        let (itf, itr) = (fast.report.iterations, fixed.report.iterations);
        println!("{name}: plan {cf:.9} ({itf} it), fixed point {cr:.9} ({itr} it)");
        // Where the fixed point is the cheaper answer, the stall rule stops
        // within 1e-6 (relative) of it: the heading-limited loop converges
        // linearly; it stops 1.0e-7 (relative) above its fixed point, 8 iterations sooner.
        assert!(cf <= cr * (1.0 + 1e-6), "{name}: {cf} > {cr}");
        assert!(itf <= itr, "{name}: {itf} > {itr} iterations");
        assert_eq!(durations(&fast), durations(&fixed), "{name}: durations");
        if name == "case (b)" {
            assert!(cf < cr * (1.0 - 1e-4), "{name}: {cf} vs {cr}");
            assert!(itf < itr, "{name}: {itf} vs {itr} iterations");
        }
    }
}

/// The QP over the null space of the equality rows (`plan`) against the
/// same loop with the equality rows given to clarabel (`Strategy::FAST`
/// with `nullspace` off): the same SCP iterations and the same optimum to
/// solver tolerance on Cases (a) and (b).
#[test]
fn null_space_qp_matches_the_equality_row_path() {
    let rows_path = Strategy {
        nullspace: false,
        ..Strategy::FAST
    };
    for (name, req) in [("a", case_a()), ("b", case_b())] {
        let (ns, it_ns) = ok_cost(&req, Strategy::FAST);
        let (rows, it_rows) = ok_cost(&req, rows_path);
        println!("case ({name}): null space {ns:.9} ({it_ns} it), rows {rows:.9} ({it_rows} it)");
        assert!((ns - rows).abs() <= 1e-6 * rows, "{name}: {ns} vs {rows}");
        assert_eq!(it_ns, it_rows, "{name}");
    }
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

/// The fifth and sixth speed rounds (`Strategy::ROUND6`) against the
/// fourth (`Strategy::ROUND4`: every QP
/// through clarabel, every plane from 33 samples and a golden-section
/// search), one change at a time, on the fixtures and examples that
/// iterate: the dual active-set QP solver and the coarse planes of far
/// pieces each keep the answer (cost to 1e-6 relative, the same
/// durations, SCP iterations within one), and both together too. Every
/// answer is checked densely. Clarabel's answers are accurate to about
/// 1e-8 relative, at the edge of the loop's 1e-7 convergence test: case
/// (a) through clarabel takes 4 iterations, through the dual solver 3.
#[test]
fn dual_active_set_and_coarse_far_planes_keep_the_answer() {
    let only_dual = Strategy {
        coarse_far_planes: false,
        ..Strategy::ROUND6
    };
    let only_coarse = Strategy {
        dual_active_set: false,
        ..Strategy::ROUND6
    };
    for (name, req) in iterating_cases() {
        let run = |s: Strategy| planned(name, &req, s);
        let reference = run(Strategy::ROUND4);
        for (label, s) in [
            ("dual", only_dual),
            ("coarse", only_coarse),
            ("both", Strategy::ROUND6),
        ] {
            let p = run(s);
            planner_check::assert_certified(&p, &req);
            let (c, cr) = (p.report.cost, reference.report.cost);
            println!(
                "{name} {label}: {c:.9} ({} it), round 4 {cr:.9} ({} it)",
                p.report.iterations, reference.report.iterations
            );
            assert!((c - cr).abs() <= 1e-6 * cr, "{name} {label}: {c} vs {cr}");
            assert!(
                p.report.iterations.abs_diff(reference.report.iterations) <= 1,
                "{name} {label}: {} vs {} iterations",
                p.report.iterations,
                reference.report.iterations
            );
            assert_eq!(durations(&p), durations(&reference), "{name} {label}");
        }
    }
}

/// The seventh speed round against the sixth (`Strategy::ROUND6`), one
/// change at a time, on the fixtures and examples that iterate:
///
/// - the rise rule (`Strategy::stop_on_rise`: stop when a certified
///   iterate costs more than the lowest-cost certified iterate just before
///   it) gives the same answer (cost to 1e-9 relative) in no more
///   iterations; on case (b) it saves the stall rule's 2 extra iterations
///   (the cost rises from iteration 3 on), on case-a-default one;
/// - the coarse bracket (`Strategy::coarse_bracket`: a near piece's plane
///   search brackets the best coarse sample) keeps the answer to 1e-6
///   relative in the same iterations;
///
/// and both together (`plan`) to 1e-6 in no more iterations. The same
/// durations throughout; every answer is checked densely.
#[test]
fn seventh_round_keeps_the_answer() {
    let only_rise = Strategy {
        coarse_bracket: false,
        ..Strategy::FAST
    };
    let only_bracket = Strategy {
        stop_on_rise: false,
        ..Strategy::FAST
    };
    for (name, req) in iterating_cases() {
        let run = |s: Strategy| planned(name, &req, s);
        let stall = run(Strategy::ROUND6);
        let (cs, its) = (stall.report.cost, stall.report.iterations);
        for (label, s, rtol) in [
            ("rise", only_rise, 1e-9),
            ("bracket", only_bracket, 1e-6),
            ("both", Strategy::FAST, 1e-6),
        ] {
            let p = run(s);
            planner_check::assert_certified(&p, &req);
            let (c, it) = (p.report.cost, p.report.iterations);
            println!("{name} {label}: {c:.9} ({it} it), round 6 {cs:.9} ({its} it)");
            assert!((c - cs).abs() <= rtol * cs, "{name} {label}: {c} vs {cs}");
            assert_eq!(durations(&p), durations(&stall), "{name} {label}");
            if label == "bracket" {
                assert_eq!(it, its, "{name} {label}");
            } else {
                assert!(it <= its, "{name} {label}: {it} > {its} iterations");
            }
            let case_b = name.contains("(b)") || name == "case-b-wall";
            if label != "bracket" && case_b {
                assert!(it + 2 <= its, "{name} {label}: {it} vs {its} iterations");
            }
            if label != "bracket" && name == "case-a-default" {
                assert!(it < its, "{name} {label}: {it} vs {its} iterations");
            }
        }
    }
}
