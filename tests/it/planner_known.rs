//! Known answers of the minimum-snap formulation (issue 3), to 1e-6 relative.

use crate::planner_check;

use fwav::planner::{BoundaryState, PlanOutcome, PlanRequest, Waypoint, plan};
use nalgebra::Vector3;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn one_d(degree: usize, jerk_free: bool, d: f64, t: f64) -> PlanOutcome {
    let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(d, 0.0, 0.0));
    req.durations = vec![t];
    req.options.degree = degree;
    req.options.continuity = 3.min(degree - 1);
    if jerk_free {
        req.start.jerk = None;
        req.goal.jerk = None;
    }
    let out = plan(&req).unwrap();
    if let PlanOutcome::Ok(p) = &out {
        planner_check::assert_certified(p, &req);
    }
    out
}

#[test]
fn rest_to_rest_one_segment() {
    let (d, t) = (1.3, 2.2);
    for degree in [7, 8, 9, 11] {
        let out = one_d(degree, false, d, t);
        let p = out.ok().expect("ok");
        let want = 100800.0 * d * d / t.powi(7);
        assert!(
            rel(p.report.snap_energy, want) < 1e-6,
            "deg {degree}: {} vs {want}",
            p.report.snap_energy
        );
        assert!(rel(planner_check::snap_energy(&p.trajectory), want) < 1e-6);
        let out = one_d(degree, true, d, t);
        let p = out.ok().expect("ok");
        let want = 30240.0 * d * d / t.powi(7);
        assert!(
            rel(p.report.snap_energy, want) < 1e-6,
            "deg {degree} jerk free: {} vs {want}",
            p.report.snap_energy
        );
    }
    let p = one_d(6, true, d, t);
    let p = p.ok().expect("ok");
    let want = 43200.0 * d * d / t.powi(7);
    assert!(
        rel(p.report.snap_energy, want) < 1e-6,
        "deg 6: {} vs {want}",
        p.report.snap_energy
    );
    // degree 6 with jerk fixed too: 8 conditions on 7 coefficients
    match one_d(6, false, d, t) {
        PlanOutcome::Infeasible {
            reason, violations, ..
        } => {
            assert!(reason.contains("contradict"), "{reason}");
            assert_eq!(violations[0].kind, fwav::planner::ConstraintKind::Equality);
        }
        o => panic!("expected infeasible, got {o:?}"),
    }
}

/// The certificate's known answers: a 1-D rest-to-rest degree-7 segment is
/// x(s) = D (35 s^4 - 84 s^5 + 70 s^6 - 20 s^7), so the peak speed is
/// 35/16 D/T at t = T/2 and the peak acceleration (at s = 1/2 - sqrt(5)/10)
/// is 84 sqrt(5)/25 D/T^2. The peak sits at a bisection point of the root
/// finder with exact dyadic coefficients (the case a sign slip once missed).
#[test]
fn certified_maxima_of_rest_to_rest() {
    for (d, t) in [(1.0, 1.0), (2.0, 4.0), (2.0, 2.0), (0.3, 8.0)] {
        let out = one_d(7, false, d, t);
        let c = &out.ok().expect("certified").report.certificate;
        let v = 35.0 / 16.0 * d / t;
        assert!(
            rel(c.max_horizontal_speed.value, v) < 1e-9,
            "D={d} T={t}: {:?} vs {v}",
            c.max_horizontal_speed
        );
        assert!((c.max_horizontal_speed.time - t / 2.0).abs() < 1e-6 * t);
        let a = 84.0 * 5f64.sqrt() / 25.0 * d / (t * t);
        assert!(
            rel(c.max_acceleration.value, a) < 1e-9,
            "D={d} T={t}: {:?} vs {a}",
            c.max_acceleration
        );
    }
}

fn case_c_six(degree: usize, jerk_free: bool) -> PlanRequest {
    let pt = |r: f64, deg: f64| {
        let a = deg.to_radians();
        Vector3::new(r * a.cos(), r * a.sin(), 0.0)
    };
    let mut req =
        PlanRequest::rest_to_rest(Vector3::new(1.5, 0.0, 0.0), Vector3::new(1.5, 0.0, 0.0));
    req.waypoints = [
        (0.3, 60.0),
        (1.5, 120.0),
        (0.3, 180.0),
        (1.5, 240.0),
        (0.3, 300.0),
    ]
    .iter()
    .map(|&(r, d)| Waypoint {
        position: pt(r, d),
        time: None,
    })
    .collect();
    req.durations = vec![2.0; 6];
    req.options.degree = degree;
    if jerk_free {
        req.start.jerk = None;
        req.goal.jerk = None;
    }
    req
}

#[test]
fn paper_case_c_six_segments() {
    for degree in [7, 8, 9] {
        let req = case_c_six(degree, false);
        let p = plan(&req).unwrap();
        let p = p.ok().expect("ok");
        assert!(
            rel(p.report.snap_energy, 75.4651706) < 1e-6,
            "deg {degree}: {}",
            p.report.snap_energy
        );
        planner_check::assert_certified(p, &req);
        let req = case_c_six(degree, true);
        let p = plan(&req).unwrap();
        let p = p.ok().expect("ok");
        assert!(
            rel(p.report.snap_energy, 30.5364796) < 1e-6,
            "deg {degree} jerk free: {}",
            p.report.snap_energy
        );
        planner_check::assert_certified(p, &req);
    }
}

#[test]
fn timed_waypoints_inside_segments_are_met() {
    // Paper's Case (c) layout: joints at 120/240 deg, midpoints timed inside segments.
    let pt = |r: f64, deg: f64| {
        let a = deg.to_radians();
        Vector3::new(r * a.cos(), r * a.sin(), 0.0)
    };
    let mut req = PlanRequest::rest_to_rest(pt(1.5, 0.0), pt(1.5, 0.0));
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
    let p = plan(&req).unwrap();
    let p = p.ok().expect("ok");
    planner_check::assert_certified(p, &req);
    // The same points with all waypoints timed (joints at 4 s and 8 s) give the same plan.
    let mut req2 = req.clone();
    req2.waypoints[1].time = Some(4.0);
    req2.waypoints[3].time = Some(8.0);
    let p2 = plan(&req2).unwrap();
    let p2 = p2.ok().expect("ok");
    assert!(rel(p2.report.snap_energy, p.report.snap_energy) < 1e-9);
    let _ = BoundaryState::rest(Vector3::zeros());
}

/// The banded O(M) path (used by `plan`) agrees with the dense KKT solve
/// over random problems with duration ratios up to 1e2.
#[test]
fn banded_agrees_with_dense_kkt() {
    use fwav::planner::equality::{EqSolve, kkt};
    use fwav::planner::problem::Form;
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for case in 0..12 {
        let m = 1 + case % 6;
        let n = 5 + case % 7;
        let k = (1 + case % 4).min(n - 1);
        let durations: Vec<f64> = (0..m)
            .map(|_| 10f64.powf(rng.random_range(-1.0..1.0)))
            .collect();
        let joints: Vec<Vector3<f64>> = (0..=m)
            .map(|_| {
                Vector3::new(
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-1.0..1.0),
                )
            })
            .collect();
        let z = Some(Vector3::zeros());
        let form = Form {
            n,
            k,
            durations,
            joints,
            start: [z, if case % 2 == 0 { z } else { None }, None],
            goal: [z, z, if case % 3 == 0 { z } else { None }],
            interior: vec![],
            mu_p: 1.0,
            mu_v: if case % 5 == 0 { 0.5 } else { 0.0 },
        };
        let dense = match kkt::solve_dense(&form) {
            EqSolve::Solved(a) => a,
            other => {
                // ill-posed combinations: nothing to compare
                println!("case {case}: dense {other:?}");
                continue;
            }
        };
        let (jd, _) = form.cost(&dense);
        let resid = |a: &[f64]| {
            let nv = form.nv_axis();
            form.equality_rows()
                .iter()
                .map(|r| {
                    (0..3)
                        .map(|ax| {
                            (r.cols.iter().map(|&(c, v)| v * a[ax * nv + c]).sum::<f64>()
                                - r.rhs[ax])
                                .abs()
                        })
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max)
        };
        assert!(
            resid(&dense) < 1e-6,
            "case {case}: dense residual {:.2e}",
            resid(&dense)
        );
        // sparse clarabel path as a second reference
        if let EqSolve::Solved(sp) = kkt::solve_sparse(&form) {
            let (js, _) = form.cost(&sp);
            // clarabel's sparse path (fallback for large M with interior
            // waypoints) is accurate for moderate duration ratios only.
            let ratio = form.durations.iter().fold(0.0_f64, |a, &d| a.max(d))
                / form.durations.iter().fold(f64::MAX, |a, &d| a.min(d));
            if ratio < 20.0 && n <= 9 {
                assert!(
                    (js - jd).abs() <= 1e-4 * jd.max(1e-6),
                    "case {case}: sparse {js} vs dense {jd}"
                );
            }
        }
        let mut req = PlanRequest::rest_to_rest(form.joints[0], form.joints[m]);
        req.start.acceleration = form.start[1];
        req.start.jerk = form.start[2];
        req.goal.acceleration = form.goal[1];
        req.goal.jerk = form.goal[2];
        req.waypoints = form.joints[1..m]
            .iter()
            .map(|&p| Waypoint {
                position: p,
                time: None,
            })
            .collect();
        req.durations = form.durations.clone();
        req.options.degree = n;
        req.options.continuity = k;
        req.options.velocity_weight = form.mu_v;
        let p = plan(&req).unwrap();
        let p = p.ok().expect("ok");
        planner_check::assert_certified(p, &req);
        assert!(
            resid(&form.from_segments(p.trajectory.segments())) < 1e-6,
            "case {case}: plan residual"
        );
        assert!(
            (p.report.cost - jd).abs() <= 1e-6 * jd.max(1e-6),
            "case {case} (n {n}, k {k}, m {m}): plan {} vs dense {jd}",
            p.report.cost
        );
    }
}

/// `TimeAllocation::Refined` with timed waypoints: the refined plan has a
/// lower cost + time_weight * T than the unrefined (trapezoidal) one, keeps
/// every anchored time (timed waypoints at their times, the sum of each
/// anchored stretch unchanged) and is verified by the dense check.
#[test]
fn refined_allocation_keeps_anchors() {
    use fwav::planner::TimeAllocation;
    let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(4.0, 1.0, 0.5));
    let wp = |x: f64, y: f64, time: Option<f64>| Waypoint {
        position: Vector3::new(x, y, 0.3),
        time,
    };
    // Joints 1..=5; joints 2 and 4 anchored at 3 s and 7 s.
    req.waypoints = vec![
        wp(0.5, 0.8, None),
        wp(1.0, 2.0, Some(3.0)),
        wp(2.5, 1.5, None),
        wp(3.0, 0.0, Some(7.0)),
        wp(3.5, 0.2, None),
    ];
    let time_weight = 5.0;
    req.options.time_allocation = TimeAllocation::Trapezoidal;
    let base_out = plan(&req).unwrap();
    let base = base_out.ok().expect("ok");
    planner_check::assert_certified(base, &req);
    req.options.time_allocation = TimeAllocation::Refined { time_weight };
    let refined_out = plan(&req).unwrap();
    let refined = refined_out.ok().expect("ok");
    // dense check, including the timed waypoints at their times
    planner_check::assert_certified(refined, &req);
    let total = |p: &fwav::planner::Plan| p.report.cost + time_weight * p.report.total_duration;
    assert!(
        total(refined) < total(base) * (1.0 - 1e-3),
        "refined {} vs unrefined {}",
        total(refined),
        total(base)
    );
    // anchored joint times: joint 2 at 3 s, joint 4 at 7 s
    let d = &refined.report.durations;
    assert_eq!(d.len(), 6);
    let at = |j: usize| d[..j].iter().sum::<f64>();
    assert!((at(2) - 3.0).abs() < 1e-9, "joint 2 at {}", at(2));
    assert!((at(4) - 7.0).abs() < 1e-9, "joint 4 at {}", at(4));
    // the durations did move inside the stretches
    let b = &base.report.durations;
    assert!(
        d.iter().zip(b).any(|(x, y)| (x - y).abs() > 1e-3),
        "{d:?} vs {b:?}"
    );
    assert!((d[0] + d[1] - b[0] - b[1]).abs() < 1e-9);
    for w in &req.waypoints {
        if let Some(t) = w.time {
            assert!((refined.trajectory.position(t) - w.position).norm() < 1e-7);
        }
    }
}
