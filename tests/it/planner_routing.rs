//! Routing around obstacles (issue 15, item 3): a "start, goal, obstacles,
//! limits" request whose straight problem is blocked is routed
//! (`fwav::planner::route`) and answered OK whenever a route with clearance
//! exists, every clearance certified and checked densely; INFEASIBLE naming
//! the clearance when none does.

use crate::planner_check;
use crate::planner_golden;
use crate::util;

use fwav::planner::{Obstacle, PlanOutcome, PlanRequest, Shape, plan};
use nalgebra::Vector3;

type V3 = Vector3<f64>;

/// A wall across x = 0 (|x| <= 0.1 m) spanning far beyond the route's
/// workspace, with one gap of width `gap` (m) centred at y = 0.6 m (off
/// the straight line from (-1, 0, 0) to (1, 0, 0)).
fn wall_with_gap(gap: f64) -> PlanRequest {
    let mut req = PlanRequest::rest_to_rest(V3::new(-1.0, 0.0, 0.0), V3::new(1.0, 0.0, 0.0));
    let (c, h) = (0.6, gap / 2.0);
    req.obstacles = vec![
        Obstacle {
            shape: Shape::Box {
                min: V3::new(-0.1, -20.0, -20.0),
                max: V3::new(0.1, c - h, 20.0),
            },
            name: "wall below the gap".into(),
        },
        Obstacle {
            shape: Shape::Box {
                min: V3::new(-0.1, c + h, -20.0),
                max: V3::new(0.1, 20.0, 20.0),
            },
            name: "wall above the gap".into(),
        },
    ];
    req.options.safety_margin = 0.05;
    req.limits.max_horizontal_speed = Some(1.0);
    req
}

/// A ball on the straight line, the default degree 7 (one rest-to-rest
/// segment has no freedom: this was INFEASIBLE "no freedom") and a speed
/// limit: routed, OK, certified.
#[test]
fn a_ball_on_the_line_is_routed_around() {
    let mut req = PlanRequest::rest_to_rest(V3::zeros(), V3::new(3.0, 0.0, 0.0));
    req.obstacles = vec![Obstacle {
        shape: Shape::Sphere {
            center: V3::new(1.5, 0.0, 0.0),
            radius: 0.4,
        },
        name: "ball".into(),
    }];
    req.options.safety_margin = 0.05;
    req.limits.max_horizontal_speed = Some(1.0);
    req.limits.max_vertical_speed = Some(0.5);
    let p = planner_check::certified_plan("ball", &req);
    let c = &p.report.certificate.clearances[0];
    println!(
        "ball: {} segments, clearance {:.4} m, cost {:.4}",
        p.trajectory.segments().len(),
        c.min_clearance,
        p.report.cost
    );
    assert!(p.trajectory.segments().len() >= 2);
    assert!(c.min_clearance >= 0.05);
}

/// The wall with a 0.4 m gap: the only way through is the gap; the answer
/// is OK and keeps 0.05 m from both walls.
#[test]
fn a_gap_wide_enough_is_flown_through() {
    let req = wall_with_gap(0.4);
    let p = planner_check::certified_plan("gap 0.4 m", &req);
    for c in &p.report.certificate.clearances {
        assert!(c.min_clearance >= 0.05, "{c:?}");
    }
    // it crosses the wall's plane inside the gap (0.4..0.8 m in y)
    let n = 2000;
    let crossing = (0..=n)
        .map(|i| {
            p.trajectory
                .position(p.trajectory.duration() * i as f64 / n as f64)
        })
        .min_by(|a, b| a.x.abs().total_cmp(&b.x.abs()))
        .unwrap();
    println!("gap 0.4 m: OK, crosses x = 0 at y = {:.3} m", crossing.y);
    assert!((0.45..=0.75).contains(&crossing.y), "{crossing:?}");
}

/// The wall with a 0.22 m gap: too narrow for the first route's cushion
/// (0.05 m margin + 0.1 m on each side), wide enough for the margin alone;
/// the second route is flown.
#[test]
fn a_gap_too_narrow_for_the_cushion_uses_the_margin_alone() {
    let req = wall_with_gap(0.22);
    let p = planner_check::certified_plan("gap 0.22 m", &req);
    for c in &p.report.certificate.clearances {
        assert!(c.min_clearance >= 0.05, "{c:?}");
    }
}

/// The wall with a 0.08 m gap, narrower than twice the 0.05 m margin: no
/// route with clearance exists, and the answer says so, naming it.
#[test]
fn a_gap_narrower_than_twice_the_margin_is_infeasible_naming_the_clearance() {
    let req = wall_with_gap(0.08);
    match plan(&req).unwrap() {
        PlanOutcome::Infeasible { reason, .. } => {
            println!("gap 0.08 m: {reason}");
            assert!(
                reason.contains("no route with clearance 0.05 m between start and goal"),
                "{reason}"
            );
        }
        o => panic!("expected INFEASIBLE, got {o:#?}"),
    }
}

/// The corpus scenes that are "start, goal, obstacles" requests (no
/// waypoints, allocated durations) and were INFEASIBLE before routing:
/// OK now, every clearance checked densely.
#[test]
fn the_blocked_corpus_scenes_are_routed_and_certified() {
    let corpus = planner_golden::corpus();
    for name in ["obstacles-0", "obstacles-3", "obstacles-12", "obstacles-15"] {
        let (_, req) = corpus.iter().find(|(n, _)| n == name).unwrap();
        assert!(req.waypoints.is_empty() && req.durations.is_empty());
        planner_check::certified_plan(name, req);
    }
}

/// Over the RPC: the narrow gap is INFEASIBLE with the reason; the ball on
/// the line is OK.
#[tokio::test]
async fn routing_over_the_rpc() {
    use fwav::api::convert::planning::v3;
    use fwav::api::pb;
    let t = util::spawn_server().await;
    let mut client = t.planning().await;
    let mut req = pb::PlanTrajectoryRequest {
        start: Some(pb::BoundaryState {
            position_m: Some(v3(0.0, 0.0, 0.0)),
            ..Default::default()
        }),
        goal: Some(pb::BoundaryState {
            position_m: Some(v3(3.0, 0.0, 0.0)),
            ..Default::default()
        }),
        obstacles: vec![pb::Obstacle {
            name: "ball".into(),
            shape: Some(pb::obstacle::Shape::Sphere(pb::Sphere {
                center_m: Some(v3(1.5, 0.0, 0.0)),
                radius_m: 0.4,
            })),
        }],
        options: Some(pb::PlanOptions {
            safety_margin_m: Some(0.05),
            ..Default::default()
        }),
        ..Default::default()
    };
    let out = client
        .plan_trajectory(req.clone())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(out.status, pb::PlanStatus::Ok as i32, "{out:?}");
    assert!(out.trajectory.unwrap().segments.len() >= 2);
    // the wall with the narrow gap, over the wire
    let wall = wall_with_gap(0.08);
    let pb_box = |o: &Obstacle| {
        let Shape::Box { min, max } = &o.shape else {
            unreachable!()
        };
        pb::Obstacle {
            name: o.name.clone(),
            shape: Some(pb::obstacle::Shape::Box(pb::Box {
                min_m: Some(v3(min.x, min.y, min.z)),
                max_m: Some(v3(max.x, max.y, max.z)),
            })),
        }
    };
    req.start = Some(pb::BoundaryState {
        position_m: Some(v3(-1.0, 0.0, 0.0)),
        ..Default::default()
    });
    req.goal = Some(pb::BoundaryState {
        position_m: Some(v3(1.0, 0.0, 0.0)),
        ..Default::default()
    });
    req.obstacles = wall.obstacles.iter().map(pb_box).collect();
    let out = client.plan_trajectory(req).await.unwrap().into_inner();
    assert_eq!(out.status, pb::PlanStatus::Infeasible as i32, "{out:?}");
    assert!(
        out.reason.contains("no route with clearance 0.05 m"),
        "{}",
        out.reason
    );
}
