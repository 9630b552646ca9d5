//! Time optimisation (issue 15, item 4): the fastest-feasible and the
//! time-regularised allocations, certified, with the durations they found.

use crate::planner_check;
use crate::util;

use fwav::planner::{
    FASTEST_TOLERANCE, Obstacle, Plan, PlanRequest, Shape, TimeAllocation, Waypoint, plan,
};
use nalgebra::Vector3;

/// `req` with its durations fixed to `d` (allocation off).
fn at(req: &PlanRequest, d: &[f64]) -> PlanRequest {
    let mut r = req.clone();
    r.durations = d.to_vec();
    r.options.time_allocation = TimeAllocation::Trapezoidal;
    r
}

/// Known answer: one rest-to-rest segment of degree 7 has no freedom; its
/// speed peaks at `35/16 D / T` (the septic `D (35 s^4 - 84 s^5 + 70 s^6 -
/// 20 s^7)` at `s = 1/2`), so the fastest certified duration under a
/// horizontal speed limit `v` is `T* = 35/16 D / v`. The answer is within
/// the tolerance above it (and not below it: the certificate holds).
#[test]
fn fastest_one_segment_meets_the_closed_form_duration() {
    let d = 2.0;
    let v = 1.0;
    let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(d, 0.0, 0.0));
    req.limits.max_horizontal_speed = Some(v);
    req.options.time_allocation = TimeAllocation::Fastest;
    let p = planner_check::certified_plan("fastest", &req);
    let t_star = 35.0 / 16.0 * d / v;
    let t = p.report.total_duration;
    println!("fastest one segment: T = {t:.6} s, closed form {t_star:.6} s");
    assert!(t >= t_star * (1.0 - 1e-9), "{t} < {t_star}");
    assert!(
        t <= t_star * (1.0 + 2.0 * FASTEST_TOLERANCE),
        "{t} vs {t_star}"
    );
    assert_eq!(p.report.durations, vec![t]);
}

/// A multi-segment request with all three limits: the fastest answer is
/// certified, no slower than the trapezoidal allocation's answer, its
/// durations scaled 1% faster are no longer certifiable (the limits bind),
/// and a speed limit is met within 5% of its value.
#[test]
fn fastest_is_certified_and_a_faster_scaling_is_not() {
    let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(3.0, 1.0, 0.4));
    req.waypoints = vec![
        Waypoint {
            position: Vector3::new(1.0, 0.8, 0.2),
            time: None,
        },
        Waypoint {
            position: Vector3::new(2.0, 0.0, 0.3),
            time: None,
        },
    ];
    req.limits.max_horizontal_speed = Some(1.0);
    req.limits.max_vertical_speed = Some(0.5);
    req.limits.max_acceleration = Some(1.5);
    let trapezoidal = planner_check::certified_plan("trapezoidal", &req);
    req.options.time_allocation = TimeAllocation::Fastest;
    let fast = planner_check::certified_plan("fastest", &req);
    let (tf, tt) = (
        fast.report.total_duration,
        trapezoidal.report.total_duration,
    );
    println!("fastest {tf:.4} s, trapezoidal {tt:.4} s");
    assert!(tf <= tt, "{tf} > {tt}");
    let faster: Vec<f64> = fast.report.durations.iter().map(|d| d * 0.99).collect();
    assert!(
        plan(&at(&req, &faster)).unwrap().ok().is_none(),
        "1% faster is still certified: not the fastest scaling"
    );
    let c = &fast.report.certificate;
    let binds = [
        c.max_horizontal_speed.value / 1.0,
        c.max_vertical_speed.value / 0.5,
        c.max_acceleration.value / 1.5,
    ]
    .into_iter()
    .fold(0.0_f64, f64::max);
    assert!(binds > 0.95, "no limit binds: {c:?}");
}

/// With an obstacle the fastest answer keeps every clearance (checked
/// densely) and is no slower than the trapezoidal one.
#[test]
fn fastest_around_an_obstacle_keeps_the_clearance() {
    let mut req = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(3.0, 0.0, 0.0));
    req.waypoints = vec![Waypoint {
        position: Vector3::new(1.5, 0.6, 0.0),
        time: None,
    }];
    req.obstacles = vec![Obstacle {
        shape: Shape::Sphere {
            center: Vector3::new(1.5, 0.0, 0.0),
            radius: 0.3,
        },
        name: "ball".into(),
    }];
    req.options.safety_margin = 0.05;
    req.limits.max_horizontal_speed = Some(1.0);
    let trapezoidal = planner_check::certified_plan("trapezoidal", &req);
    req.options.time_allocation = TimeAllocation::Fastest;
    let fast = planner_check::certified_plan("fastest", &req);
    assert!(fast.report.total_duration <= trapezoidal.report.total_duration);
}

fn regularised(p: &Plan, w: f64) -> f64 {
    p.report.cost + w * p.report.total_duration
}

/// Without limits the time-regularised answer is the refined allocation's
/// (the optimum without limits); with a binding limit it is certified and
/// its regularised cost is no higher than that of the fastest answer or of
/// the refined durations stretched until certified (both candidates it
/// chose among), and a small change of its scale does not lower it much.
#[test]
fn time_regularised_minimises_cost_plus_time_under_the_limits() {
    let w = 100.0;
    let mut free = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(3.0, 1.0, 0.0));
    free.waypoints = vec![Waypoint {
        position: Vector3::new(1.5, 1.2, 0.0),
        time: None,
    }];
    free.options.time_allocation = TimeAllocation::Refined { time_weight: w };
    let refined = planner_check::certified_plan("refined", &free);
    free.options.time_allocation = TimeAllocation::TimeRegularised { time_weight: w };
    let reg = planner_check::certified_plan("regularised, no limits", &free);
    assert_eq!(reg.trajectory, refined.trajectory);

    let mut lim = free.clone();
    lim.limits.max_horizontal_speed = Some(0.5);
    let reg = planner_check::certified_plan("regularised", &lim);
    lim.options.time_allocation = TimeAllocation::Fastest;
    let fast = planner_check::certified_plan("fastest", &lim);
    lim.options.time_allocation = TimeAllocation::Refined { time_weight: w };
    let stretched = planner_check::certified_plan("refined, stretched", &lim);
    let (jr, jf, js) = (
        regularised(&reg, w),
        regularised(&fast, w),
        regularised(&stretched, w),
    );
    println!(
        "regularised J {jr:.4} (T {:.4} s), fastest J {jf:.4} (T {:.4} s), stretched J {js:.4} (T {:.4} s)",
        reg.report.total_duration, fast.report.total_duration, stretched.report.total_duration
    );
    assert!(jr <= jf * (1.0 + 1e-12) && jr <= js * (1.0 + 1e-12));
    for f in [0.97, 1.03] {
        let d: Vec<f64> = reg.report.durations.iter().map(|t| t * f).collect();
        if let Some(p) = plan(&at(&lim, &d)).unwrap().ok() {
            let j = regularised(p, w);
            assert!(j >= jr * (1.0 - 2e-3), "scale {f}: J {j} < {jr}");
        }
    }
}

/// Over the RPC: the new modes answer OK with the durations in the report;
/// a timed waypoint is refused naming it.
#[tokio::test]
async fn the_time_modes_over_the_rpc() {
    use fwav::api::convert::planning::v3;
    use fwav::api::pb;
    let t = util::spawn_server().await;
    let mut client = t.planning().await;
    let req = pb::PlanTrajectoryRequest {
        start: Some(pb::BoundaryState {
            position_m: Some(v3(0.0, 0.0, 0.0)),
            ..Default::default()
        }),
        goal: Some(pb::BoundaryState {
            position_m: Some(v3(2.0, 1.0, 0.0)),
            ..Default::default()
        }),
        waypoints: vec![pb::Waypoint {
            position_m: Some(v3(1.0, 0.8, 0.0)),
            time_s: None,
        }],
        limits: Some(pb::PlanLimits {
            max_horizontal_speed_m_per_s: Some(0.8),
            ..Default::default()
        }),
        ..Default::default()
    };
    for mode in [
        pb::TimeAllocation::Fastest,
        pb::TimeAllocation::TimeRegularised,
    ] {
        let mut r = req.clone();
        r.options
            .get_or_insert_with(Default::default)
            .time_allocation = mode as i32;
        let out = client.plan_trajectory(r).await.unwrap().into_inner();
        assert_eq!(out.status, pb::PlanStatus::Ok as i32, "{mode:?}: {out:?}");
        let rep = out.report.unwrap();
        assert_eq!(rep.segment_durations_s.len(), 2);
        let total: f64 = rep.segment_durations_s.iter().sum();
        assert!((total - rep.total_duration_s).abs() < 1e-9);
    }
    let mut r = req.clone();
    r.options
        .get_or_insert_with(Default::default)
        .time_allocation = pb::TimeAllocation::Fastest as i32;
    r.waypoints[0].time_s = Some(1.0);
    let e = client.plan_trajectory(r).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert_eq!(util::violations(&e)[0].0, "waypoints[0].time_s");
}
