//! Known answers of the minimum-snap formulation (issue 3), to 1e-6 relative.

mod planner_check;

use fwav::planner::{plan, BoundaryState, PlanOutcome, PlanRequest, Waypoint};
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
    plan(&req).unwrap()
}

#[test]
fn rest_to_rest_one_segment() {
    let (d, t) = (1.3, 2.2);
    for degree in [7, 8, 9, 11] {
        let out = one_d(degree, false, d, t);
        let p = out.ok().expect("ok");
        let want = 100800.0 * d * d / t.powi(7);
        assert!(rel(p.report.snap_energy, want) < 1e-6, "deg {degree}: {} vs {want}", p.report.snap_energy);
        assert!(rel(planner_check::snap_energy(&p.trajectory), want) < 1e-6);
        let out = one_d(degree, true, d, t);
        let p = out.ok().expect("ok");
        let want = 30240.0 * d * d / t.powi(7);
        assert!(rel(p.report.snap_energy, want) < 1e-6, "deg {degree} jerk free: {} vs {want}", p.report.snap_energy);
    }
    let p = one_d(6, true, d, t);
    let p = p.ok().expect("ok");
    let want = 43200.0 * d * d / t.powi(7);
    assert!(rel(p.report.snap_energy, want) < 1e-6, "deg 6: {} vs {want}", p.report.snap_energy);
    // degree 6 with jerk fixed too: 8 conditions on 7 coefficients
    match one_d(6, false, d, t) {
        PlanOutcome::Infeasible { reason, violations, .. } => {
            assert!(reason.contains("contradict"), "{reason}");
            assert_eq!(violations[0].kind, fwav::planner::ConstraintKind::Equality);
        }
        o => panic!("expected infeasible, got {o:?}"),
    }
}

fn case_c_six(degree: usize, jerk_free: bool) -> PlanRequest {
    let pt = |r: f64, deg: f64| {
        let a = deg.to_radians();
        Vector3::new(r * a.cos(), r * a.sin(), 0.0)
    };
    let mut req = PlanRequest::rest_to_rest(Vector3::new(1.5, 0.0, 0.0), Vector3::new(1.5, 0.0, 0.0));
    req.waypoints = [(0.3, 60.0), (1.5, 120.0), (0.3, 180.0), (1.5, 240.0), (0.3, 300.0)]
        .iter()
        .map(|&(r, d)| Waypoint { position: pt(r, d), time: None })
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
        assert!(rel(p.report.snap_energy, 75.4651706) < 1e-6, "deg {degree}: {}", p.report.snap_energy);
        planner_check::assert_keeps_everything(&p.trajectory, &req);
        let req = case_c_six(degree, true);
        let p = plan(&req).unwrap();
        let p = p.ok().expect("ok");
        assert!(rel(p.report.snap_energy, 30.5364796) < 1e-6, "deg {degree} jerk free: {}", p.report.snap_energy);
        planner_check::assert_keeps_everything(&p.trajectory, &req);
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
        Waypoint { position: pt(0.3, 60.0), time: Some(2.0) },
        Waypoint { position: pt(1.5, 120.0), time: None },
        Waypoint { position: pt(0.3, 180.0), time: Some(6.0) },
        Waypoint { position: pt(1.5, 240.0), time: None },
        Waypoint { position: pt(0.3, 300.0), time: Some(10.0) },
    ];
    req.durations = vec![4.0; 3];
    let p = plan(&req).unwrap();
    let p = p.ok().expect("ok");
    planner_check::assert_keeps_everything(&p.trajectory, &req);
    // The same points with all waypoints timed (joints at 4 s and 8 s) give the same plan.
    let mut req2 = req.clone();
    req2.waypoints[1].time = Some(4.0);
    req2.waypoints[3].time = Some(8.0);
    let p2 = plan(&req2).unwrap();
    let p2 = p2.ok().expect("ok");
    assert!(rel(p2.report.snap_energy, p.report.snap_energy) < 1e-9);
    let _ = BoundaryState::rest(Vector3::zeros());
}
