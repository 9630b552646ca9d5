//! PlanTrajectory over gRPC: the example requests, field-named
//! INVALID_ARGUMENT, server limits refused up front, 10,000 segments.

use crate::planner_check;
use crate::util;

use fwav::api::convert::planning::{request_from_pb, v3};
use fwav::api::pb;
use fwav::api::pb::boundary_state::Velocity;
use fwav::server::ServerConfig;

fn example(name: &str) -> pb::PlanTrajectoryRequest {
    let p = util::root().join("examples").join(name);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap()
}

fn check_ok(req: &pb::PlanTrajectoryRequest, resp: &pb::PlanTrajectoryResponse) {
    assert_eq!(resp.status, pb::PlanStatus::Ok as i32, "{}", resp.reason);
    let tr = fwav::api::convert::trajectory_from_pb(resp.trajectory.as_ref().unwrap()).unwrap();
    let core = request_from_pb(req).unwrap();
    let d = planner_check::assert_keeps_everything(&tr, &core);
    let claimed = planner_check::Claimed::of_pb(resp.report.as_ref().unwrap());
    planner_check::assert_sound(&claimed, &d, &tr, &core);
}

#[tokio::test]
async fn examples_over_grpc() {
    let t = util::spawn_server().await;
    let mut c = t.planning().await;
    for name in [
        "case-a-ball.json",
        "case-b-wall.json",
        "case-c-waypoints.json",
        "line.json",
        "case-a-default.json",
        "case-c-heading-limited.json",
    ] {
        let req = example(name);
        let resp = c.plan_trajectory(req.clone()).await.unwrap().into_inner();
        check_ok(&req, &resp);
        let r = resp.report.as_ref().unwrap();
        assert!(r.cost > 0.0 && r.total_duration_s > 0.0, "{name}");
        if !req.obstacles.is_empty() {
            assert_eq!(r.clearances.len(), req.obstacles.len());
        }
    }
    // infeasible answers carry reasons and violations
    let mut req = example("case-a-ball.json");
    for b in [req.start.as_mut().unwrap(), req.goal.as_mut().unwrap()] {
        b.acceleration = None; // fixed to rest instead of free
    }
    let resp = c.plan_trajectory(req).await.unwrap().into_inner();
    assert_eq!(resp.status, pb::PlanStatus::Infeasible as i32);
    assert!(!resp.reason.is_empty() && !resp.violations.is_empty());
    t.server.shutdown().await.unwrap();
}

/// The heading-limited case (c) replanned from a moving start, as a ground
/// station replans at tracking start: the start velocity is each of the five
/// logged velocities at tracking start in `../shared/data/flights/` (the
/// contract tests' `V_WAYPOINTS`, `V_WALL`, `V_LINES`). Every OK answer is
/// certified and densely checked; every other answer is a normal outcome
/// naming the heading-rate limit. 3 of the 5 are OK (with the product-form
/// heading rows near the speed threshold; 1 of 5 before them); the wall
/// start (0.35 m/s at 77 deg, 92 deg off the first leg) and the third
/// line start stop at a local point of the SCP.
#[tokio::test]
async fn case_c_heading_limited_replanned_from_moving_starts() {
    let t = util::spawn_server().await;
    let mut c = t.planning().await;
    let starts = [
        (-0.1768, -0.4391, 0.1678),
        (0.0789, 0.3354, -0.0985),
        (0.2588, 0.0564, -0.0064),
        (0.5030, 0.0316, -0.0816),
        (0.3859, 0.1515, 0.1642),
    ];
    let mut ok = 0;
    for (x, y, z) in starts {
        let mut req = example("case-c-heading-limited.json");
        req.start.as_mut().unwrap().velocity =
            Some(Velocity::VelocityMPerS(pb::Vector3 { x, y, z }));
        let resp = c.plan_trajectory(req.clone()).await.unwrap().into_inner();
        if resp.status == pb::PlanStatus::Ok as i32 {
            check_ok(&req, &resp);
            ok += 1;
        } else {
            assert!(
                resp.reason.contains("heading-rate limit") && !resp.violations.is_empty(),
                "start velocity ({x}, {y}, {z}): {}",
                resp.reason
            );
        }
    }
    println!("{ok} of 5 moving starts planned");
    assert!(ok >= 3, "{ok} of 5 moving starts planned");
    t.server.shutdown().await.unwrap();
}

/// The same request gives the same bytes (the paper cases, constrained and
/// not); the solve time is in the `fwav-solve-time-s` header instead.
#[tokio::test]
async fn answers_are_byte_identical_and_timed_in_a_header() {
    use prost::Message;
    let t = util::spawn_server().await;
    let mut c = t.planning().await;
    for name in ["case-b-wall.json", "case-c-waypoints.json"] {
        let req = example(name);
        let first = c.plan_trajectory(req.clone()).await.unwrap();
        let second = c.plan_trajectory(req).await.unwrap();
        for r in [&first, &second] {
            let header = r
                .metadata()
                .get(fwav::api::planning::SOLVE_TIME_HEADER)
                .unwrap_or_else(|| panic!("{name}: no solve-time header"));
            let seconds: f64 = header.to_str().unwrap().parse().unwrap();
            assert!(seconds > 0.0 && seconds < 60.0, "{name}: {seconds}");
        }
        assert_eq!(
            first.into_inner().encode_to_vec(),
            second.into_inner().encode_to_vec(),
            "{name}"
        );
    }
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn invalid_arguments_name_the_field() {
    let t = util::spawn_server().await;
    let mut c = t.planning().await;
    let base = example("case-c-waypoints.json");
    type Edit = Box<dyn Fn(&mut pb::PlanTrajectoryRequest)>;
    let cases: Vec<(Edit, &str)> = vec![
        (Box::new(|r| r.start = None), "start"),
        (
            Box::new(|r| r.goal.as_mut().unwrap().position_m = None),
            "goal.position_m",
        ),
        (
            Box::new(|r| r.segment_durations_s[2] = f64::NAN),
            "segment_durations_s[2]",
        ),
        (
            Box::new(|r| r.segment_durations_s[0] = -2.0),
            "segment_durations_s[0]",
        ),
        (
            Box::new(|r| r.waypoints[1].position_m = Some(v3(f64::INFINITY, 0.0, 0.0))),
            "waypoints[1].position_m.x",
        ),
        (
            Box::new(|r| r.options.as_mut().unwrap().degree = Some(3)),
            "options.degree",
        ),
        (
            Box::new(|r| r.options.as_mut().unwrap().continuity_order = Some(6)),
            "options.continuity_order",
        ),
        (
            Box::new(|r| {
                let s = r.start.as_mut().unwrap();
                s.velocity = Some(Velocity::VelocityMPerS(v3(f64::NAN, 0.0, 0.0)));
            }),
            "start.velocity_m_per_s.x",
        ),
        (
            Box::new(|r| {
                r.obstacles.push(pb::Obstacle {
                    shape: Some(pb::obstacle::Shape::Cylinder(pb::Cylinder {
                        point_m: Some(v3(0.0, 0.0, 0.0)),
                        axis: Some(v3(0.0, 0.0, 0.0)),
                        radius_m: 0.1,
                        length_m: None,
                    })),
                    name: String::new(),
                })
            }),
            "obstacles[0].cylinder.axis",
        ),
        (
            Box::new(|r| r.obstacles.push(pb::Obstacle::default())),
            "obstacles[0].shape",
        ),
    ];
    for (edit, field) in cases {
        let mut req = base.clone();
        edit(&mut req);
        let e = c.plan_trajectory(req).await.unwrap_err();
        assert_eq!(
            e.code(),
            tonic::Code::InvalidArgument,
            "{field}: {}",
            e.message()
        );
        let v = util::violations(&e);
        assert_eq!(v[0].0, field, "{}", e.message());
    }
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn server_limits_are_refused_up_front() {
    let mut cfg = ServerConfig::default();
    cfg.limits.max_obstacles = 2;
    cfg.limits.max_waypoints = 3;
    cfg.limits.max_segments = 3;
    let t = util::spawn_server_with(cfg).await;
    let mut c = t.planning().await;
    let mut req = example("case-c-waypoints.json");
    let e = c.plan_trajectory(req.clone()).await.unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "waypoints");
    req.waypoints.truncate(2);
    req.obstacles = vec![pb::Obstacle::default(); 3];
    let e = c.plan_trajectory(req.clone()).await.unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "obstacles");
    req.obstacles.clear();
    req.segment_durations_s = vec![1.0; 4];
    let e = c.plan_trajectory(req).await.unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "segment_durations_s");
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn ten_thousand_segments() {
    let t = util::spawn_server().await;
    let mut c = t.planning().await;
    let m = 10_000;
    let req = pb::PlanTrajectoryRequest {
        start: Some(pb::BoundaryState {
            position_m: Some(v3(0.0, 0.0, 0.0)),
            ..Default::default()
        }),
        goal: Some(pb::BoundaryState {
            position_m: Some(v3(m as f64, 0.0, 0.0)),
            ..Default::default()
        }),
        waypoints: (1..m)
            .map(|i| pb::Waypoint {
                position_m: Some(v3(i as f64, ((i % 7) as f64) * 0.1, 0.0)),
                time_s: None,
            })
            .collect(),
        segment_durations_s: vec![1.0; m],
        ..Default::default()
    };
    let resp = c.plan_trajectory(req.clone()).await.unwrap().into_inner();
    assert_eq!(resp.status, pb::PlanStatus::Ok as i32, "{}", resp.reason);
    let tr = fwav::api::convert::trajectory_from_pb(resp.trajectory.as_ref().unwrap()).unwrap();
    assert_eq!(tr.segments().len(), m);
    // Dense check of every segment (10^4 + 1 samples each, 10^8 in all),
    // independent of the planner: the sampled maxima never exceed the
    // certified ones and come within 1e-3 of them (the certificate is an
    // exact maximum, sampling a lower bound).
    let d = planner_check::dense(&tr, &request_from_pb(&req).unwrap());
    let rep = resp.report.as_ref().unwrap();
    for (what, sampled, certified) in [
        (
            "horizontal speed",
            d.max_vh,
            rep.max_horizontal_speed_m_per_s,
        ),
        ("vertical speed", d.max_vv, rep.max_vertical_speed_m_per_s),
        ("acceleration", d.max_acc, rep.max_acceleration_m_per_s2),
        (
            "heading rate",
            d.max_psi_dot,
            rep.max_heading_rate_rad_per_s,
        ),
    ] {
        assert!(
            sampled.is_finite() && sampled <= certified * (1.0 + 1e-9) + 1e-12,
            "{what}: sampled {sampled} above certified {certified}"
        );
        assert!(
            sampled >= certified * (1.0 - 1e-3) - 1e-9,
            "{what}: sampled {sampled} far below certified {certified}"
        );
    }
    for k in 0..=3 {
        assert!(tr.max_joint_discontinuity(k) < 1e-6, "order {k}");
    }
    for (i, w) in req.waypoints.iter().enumerate() {
        let p = w.position_m.as_ref().unwrap();
        let q = tr.position(tr.segment_starts()[i + 1]);
        assert!((q.x - p.x).abs() < 1e-6 && (q.y - p.y).abs() < 1e-6);
    }
    // one more past the limit is refused
    let mut big = req;
    big.waypoints.push(pb::Waypoint {
        position_m: Some(v3(0.0, 0.0, 0.0)),
        time_s: None,
    });
    big.segment_durations_s.push(1.0);
    let e = c.plan_trajectory(big).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    t.server.shutdown().await.unwrap();
}
