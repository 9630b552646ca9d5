//! Bit-identical answers of the planner on a fixed corpus (issue 15, item 1).
//!
//! The restructuring of the planner must not change a single bit of any
//! answer. This test plans a deterministic corpus of requests (the paper's
//! cases, the examples, and seeded families that reach every solver path:
//! equality-only problems of many sizes, degrees, boundary conditions and
//! duration ratios; limits; obstacles of every shape; heading limits;
//! infeasible and not-converged cases; bad input) and compares a
//! fingerprint of every answer with `tests/data/planner_golden.txt`.
//!
//! The fingerprint covers the outcome kind, the reason text, every
//! violation, and of each plan (the answer and any best iterate) the
//! durations and every coefficient as IEEE-754 bits, the cost, the snap
//! energy, the iteration count and the certificate. It leaves out only the
//! wall-clock solve time. A line of the file is `name kind iterations
//! cost fnv64`; a change names the cases it moved.
//!
//! Re-bless (only for a change that is meant to move answers, and say so in
//! the commit): `FWAV_BLESS_PLANNER_GOLDEN=1 cargo test --test it planner_golden`.

use std::fmt::Write as _;

use fwav::planner::{
    BoundaryState, Limits, Obstacle, Plan, PlanOutcome, PlanRequest, Shape, TimeAllocation,
    Waypoint, plan,
};
use nalgebra::Vector3;

use crate::planner_cases::{case_a, case_b, case_c};
use crate::util;

type V3 = Vector3<f64>;

/// The corpus: (name, request), in a fixed order.
pub fn corpus() -> Vec<(String, PlanRequest)> {
    let mut out: Vec<(String, PlanRequest)> = vec![
        ("case-a".into(), case_a()),
        ("case-b".into(), case_b()),
        ("case-c".into(), case_c()),
    ];
    for name in [
        "case-a-ball",
        "case-a-default",
        "case-b-wall",
        "case-c-heading-limited",
        "case-c-waypoints",
        "line",
        "quickstart-plan",
    ] {
        out.push((format!("example-{name}"), example(name)));
    }
    for seed in 0..48 {
        out.push((format!("equality-{seed}"), equality(seed)));
    }
    for seed in 0..24 {
        out.push((format!("limits-{seed}"), limited(seed)));
    }
    for seed in 0..24 {
        out.push((format!("obstacles-{seed}"), obstacles(seed)));
    }
    for (n, heading) in [(8, true), (16, true), (30, false)] {
        let pb = util::random_walk(n, heading);
        let req = fwav::api::convert::planning::request_from_pb(&pb).unwrap();
        out.push((format!("walk-{n}-{heading}"), req));
    }
    out.extend(edges());
    out
}

/// An example request (proto3 JSON in `examples/`), converted as the RPC does.
fn example(name: &str) -> PlanRequest {
    let p = util::root().join("examples").join(format!("{name}.json"));
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let pb: fwav::api::pb::PlanTrajectoryRequest = serde_json::from_str(&text).unwrap();
    fwav::api::convert::planning::request_from_pb(&pb).unwrap()
}

fn point(r: &mut impl FnMut() -> f64, scale: f64) -> V3 {
    V3::new(
        scale * (2.0 * r() - 1.0),
        scale * (2.0 * r() - 1.0),
        0.3 * scale * (2.0 * r() - 1.0),
    )
}

/// A boundary state of one of three kinds: at rest, velocity given with
/// acceleration and jerk free, or only the position given.
fn boundary(kind: u64, p: V3, r: &mut impl FnMut() -> f64) -> BoundaryState {
    match kind % 3 {
        0 => BoundaryState::rest(p),
        1 => BoundaryState {
            position: p,
            velocity: Some(point(r, 0.5)),
            acceleration: None,
            jerk: None,
        },
        _ => BoundaryState {
            position: p,
            velocity: None,
            acceleration: None,
            jerk: None,
        },
    }
}

/// Equality-only problems: segment counts 1..150, degrees 5..11, three
/// kinds of boundary, neighbouring durations up to 1000x apart, velocity
/// weight, timed waypoints and every allocation mode.
fn equality(seed: u64) -> PlanRequest {
    let mut r = util::rng(0xe9_0000 + seed);
    let m = [1, 2, 3, 4, 6, 10, 25, 60, 150][(seed % 9) as usize];
    let start = boundary(seed, V3::zeros(), &mut r);
    let goal_p = point(&mut r, 3.0);
    let goal = boundary(seed / 3, goal_p, &mut r);
    let mut req = PlanRequest::rest_to_rest(V3::zeros(), goal_p);
    req.start = start;
    req.goal = goal;
    req.waypoints = (1..m)
        .map(|i| Waypoint {
            position: goal_p * (i as f64 / m as f64) + point(&mut r, 0.4),
            time: None,
        })
        .collect();
    let (degree, continuity) =
        [(7, 3), (8, 3), (9, 3), (11, 3), (5, 2), (6, 2), (9, 4)][(seed % 7) as usize];
    req.options.degree = degree;
    req.options.continuity = continuity;
    if seed % 4 == 3 {
        req.options.velocity_weight = 0.05 + r();
    }
    match seed % 6 {
        // allocated durations, three modes
        0 => {}
        1 => req.options.time_allocation = TimeAllocation::TotalDuration(2.0 + 3.0 * r()),
        2 if m <= 25 => {
            req.options.time_allocation = TimeAllocation::Refined {
                time_weight: 10.0 + 100.0 * r(),
            }
        }
        // given durations, with one neighbour ratio spike
        _ => {
            let mut d: Vec<f64> = (0..m).map(|_| 0.5 + 2.0 * r()).collect();
            let spike = [5.0, 12.0, 1000.0, 1e-3][(seed / 6 % 4) as usize];
            let k = (r() * m as f64) as usize % m;
            d[k] *= spike;
            req.durations = d;
        }
    }
    // a few timed waypoints inside segments (times from the start, s)
    if seed % 8 == 5 && req.durations.is_empty() && m >= 3 {
        req.waypoints[1].time = Some(1.5 + r());
    }
    req
}

/// Limits: a few waypoints in a 4 m box, subsets of the four limits,
/// allocated or given durations, degree 7 or 9.
fn limited(seed: u64) -> PlanRequest {
    let mut r = util::rng(0x11_0000 + seed);
    let n = 1 + (seed % 5) as usize;
    let mut req = PlanRequest::rest_to_rest(point(&mut r, 2.0), point(&mut r, 2.0));
    req.waypoints = (0..n)
        .map(|_| Waypoint {
            position: point(&mut r, 2.0),
            time: None,
        })
        .collect();
    req.options.degree = if seed.is_multiple_of(2) { 7 } else { 9 };
    let bits = seed % 16 + 1;
    req.limits = Limits {
        max_horizontal_speed: (bits & 1 != 0).then(|| 0.6 + r()),
        max_vertical_speed: (bits & 2 != 0).then(|| 0.2 + 0.5 * r()),
        max_heading_rate: (bits & 4 != 0).then(|| 1.0 + 2.0 * r()),
        max_acceleration: (bits & 8 != 0).then(|| 0.5 + 1.5 * r()),
        ..Limits::default()
    };
    if seed % 3 == 2 {
        req.durations = (0..=n).map(|_| 1.0 + 3.0 * r()).collect();
    }
    req
}

fn shape(kind: u64, c: V3, r: &mut impl FnMut() -> f64) -> Shape {
    let s = 0.2 + 0.3 * r();
    match kind % 5 {
        0 => Shape::Sphere {
            center: c,
            radius: s,
        },
        1 => Shape::Cylinder {
            point: c,
            axis: V3::z(),
            radius: s,
            length: None,
        },
        2 => Shape::Cylinder {
            point: c,
            axis: V3::new(r() - 0.5, 1.0, 0.3).normalize(),
            radius: 0.7 * s,
            length: Some(1.0),
        },
        3 => Shape::Box {
            min: c - V3::new(s, 0.8 * s, 0.6 * s),
            max: c + V3::new(s, 0.8 * s, 0.6 * s),
        },
        _ => {
            // a tetrahedron-like polytope: 4 outward unit normals
            let normals = vec![
                V3::new(1.0, 1.0, 1.0).normalize(),
                V3::new(-1.0, -1.0, 1.0).normalize(),
                V3::new(-1.0, 1.0, -1.0).normalize(),
                V3::new(1.0, -1.0, -1.0).normalize(),
            ];
            let offsets = normals.iter().map(|n| n.dot(&c) + s).collect();
            Shape::Polyhedron { normals, offsets }
        }
    }
}

/// Obstacles near the straight line between start and goal: 1 to 4 of
/// random shapes, margin 0 or 0.05 m, 0 to 2 waypoints off the line,
/// degree 7, 9 or 11, sometimes a speed limit.
fn obstacles(seed: u64) -> PlanRequest {
    let mut r = util::rng(0x0b_0000 + seed);
    let start = V3::new(-2.0, 0.3 * r(), 0.0);
    let goal = V3::new(2.0, 0.3 * r(), 0.2 * r());
    let mut req = PlanRequest::rest_to_rest(start, goal);
    let k = 1 + (seed % 4) as usize;
    req.obstacles = (0..k)
        .map(|i| {
            let along = -1.2 + 2.4 * (i as f64 + 0.5) / k as f64;
            let c = V3::new(along, 0.35 * (2.0 * r() - 1.0), 0.1 * r());
            Obstacle {
                shape: shape(seed + i as u64, c, &mut r),
                name: format!("o{i}"),
            }
        })
        .collect();
    let w = (seed / 4 % 3) as usize;
    req.waypoints = (0..w)
        .map(|i| Waypoint {
            position: V3::new(
                -1.0 + 2.0 * i as f64,
                if i % 2 == 0 { 0.9 } else { -0.9 },
                0.1,
            ),
            time: None,
        })
        .collect();
    req.options.degree = [7, 9, 11][(seed % 3) as usize];
    if seed % 5 == 1 {
        req.options.safety_margin = 0.05;
    }
    if seed % 6 == 4 {
        req.limits.max_horizontal_speed = Some(1.0);
    }
    req
}

/// Edge cases: iteration limits, an unreachable limit, a waypoint inside
/// an obstacle, and bad input.
fn edges() -> Vec<(String, PlanRequest)> {
    let mut out = Vec::new();
    for it in [1, 2] {
        let mut r = case_b();
        r.options.max_iterations = it;
        out.push((format!("edge-case-b-max-iter-{it}"), r));
    }
    for it in [1, 3] {
        let mut r = case_c();
        r.limits.max_heading_rate = Some(1.5);
        r.options.max_iterations = it;
        out.push((format!("edge-case-c-heading-max-iter-{it}"), r));
    }
    let mut r = PlanRequest::rest_to_rest(V3::zeros(), V3::new(4.0, 0.0, 0.0));
    r.durations = vec![1.0];
    r.options.degree = 9;
    r.limits.max_horizontal_speed = Some(1.0);
    out.push(("edge-speed-no-timing-can-meet".into(), r));
    let mut r = PlanRequest::rest_to_rest(V3::zeros(), V3::new(3.0, 0.0, 0.0));
    r.waypoints = vec![Waypoint {
        position: V3::new(1.5, 0.0, 0.0),
        time: None,
    }];
    r.obstacles = vec![Obstacle {
        shape: Shape::Sphere {
            center: V3::new(1.5, 0.1, 0.0),
            radius: 0.3,
        },
        name: "inside".into(),
    }];
    out.push(("edge-waypoint-inside".into(), r));
    let mut r = PlanRequest::rest_to_rest(V3::zeros(), V3::new(1.0, 0.0, 0.0));
    r.durations = vec![1.0, 1.0];
    out.push(("edge-durations-without-joint".into(), r));
    out
}

fn bits(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

fn write_plan(s: &mut String, p: &Plan) {
    for seg in p.trajectory.segments() {
        s.push_str(&bits(seg.duration));
        for axis in &seg.coeffs {
            s.push('|');
            for c in axis {
                s.push_str(&bits(*c));
            }
        }
        s.push(';');
    }
    let rep = &p.report;
    let _ = write!(
        s,
        "cost {} snap {} it {} total {} durations {:?} cert {:?}",
        bits(rep.cost),
        bits(rep.snap_energy),
        rep.iterations,
        bits(rep.total_duration),
        rep.durations.iter().map(|d| bits(*d)).collect::<Vec<_>>(),
        rep.certificate,
    );
}

/// `(kind, iterations, cost, fingerprint)` of one answer. The certificate
/// and violations go in by `Debug`, whose `f64` output round-trips exactly.
fn fingerprint(req: &PlanRequest) -> (String, usize, f64, String) {
    let mut s = String::new();
    let (kind, plan_of) = match plan(req) {
        Err(e) => {
            let _ = write!(s, "invalid {} {}", e.field, e.message);
            return ("INVALID".into(), 0, 0.0, s);
        }
        Ok(PlanOutcome::Ok(p)) => ("OK", Some(p)),
        Ok(PlanOutcome::Infeasible {
            reason,
            violations,
            best,
        }) => {
            let _ = write!(s, "{reason} {violations:?}");
            ("INFEASIBLE", best)
        }
        Ok(PlanOutcome::NotConverged {
            reason,
            violations,
            best,
        }) => {
            let _ = write!(s, "{reason} {violations:?}");
            ("NOT_CONVERGED", best)
        }
        Ok(PlanOutcome::SolverFailure { reason, best }) => {
            let _ = write!(s, "{reason}");
            ("SOLVER_FAILURE", best)
        }
    };
    let (it, cost) = match &plan_of {
        Some(p) => {
            write_plan(&mut s, p);
            (p.report.iterations, p.report.cost)
        }
        None => (0, 0.0),
    };
    (kind.into(), it, cost, s)
}

/// FNV-1a, 64 bits.
fn fnv64(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn golden_path() -> std::path::PathBuf {
    util::root().join("tests/data/planner_golden.txt")
}

#[test]
fn planner_answers_are_bit_identical_to_the_golden_file() {
    let mut lines = Vec::new();
    for (name, req) in corpus() {
        let (kind, it, cost, fp) = fingerprint(&req);
        lines.push(format!(
            "{name} {kind} {it} {cost:.12e} {:016x}",
            fnv64(&fp)
        ));
    }
    let text = format!(
        "# planner answers on tests/it/planner_golden.rs's corpus: name kind iterations cost fnv64\n{}\n",
        lines.join("\n")
    );
    let path = golden_path();
    if std::env::var_os("FWAV_BLESS_PLANNER_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (bless with FWAV_BLESS_PLANNER_GOLDEN=1)",
            path.display()
        )
    });
    let want: Vec<&str> = want.lines().skip(1).collect();
    let got: Vec<&str> = text.lines().skip(1).collect();
    let moved: Vec<String> = got
        .iter()
        .zip(&want)
        .filter(|(g, w)| g != w)
        .map(|(g, w)| format!("  want {w}\n  got  {g}"))
        .collect();
    assert!(
        moved.is_empty() && got.len() == want.len(),
        "{} of {} answers moved ({} cases now, {} in the file):\n{}",
        moved.len(),
        want.len(),
        got.len(),
        want.len(),
        moved.join("\n")
    );
}

/// The corpus reaches every outcome and both closed-form and iterating
/// answers, so a bit-identical run means something.
#[test]
fn the_corpus_covers_every_outcome() {
    let path = golden_path();
    let text = std::fs::read_to_string(&path).unwrap();
    let kinds: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split_whitespace().nth(1).unwrap())
        .collect();
    for k in ["OK", "INFEASIBLE", "NOT_CONVERGED", "INVALID"] {
        let n = kinds.iter().filter(|x| **x == k).count();
        assert!(n >= 1, "no {k} answer in the corpus");
    }
    let iterating = text
        .lines()
        .skip(1)
        .filter(|l| {
            l.split_whitespace()
                .nth(2)
                .unwrap()
                .parse::<usize>()
                .unwrap()
                > 1
        })
        .count();
    assert!(iterating >= 10, "only {iterating} iterating answers");
}
