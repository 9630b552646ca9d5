//! Robustness inputs (issue 3): each gives a precise InvalidInput naming the
//! field or an INFEASIBLE answer with its reason; nothing panics.

use crate::planner_check;

use fwav::planner::{
    ConstraintKind, Limits, Obstacle, PlanOutcome, PlanRequest, Shape, TimeAllocation, Waypoint,
    plan,
};
use nalgebra::Vector3;

fn base() -> PlanRequest {
    let mut r = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(2.0, 1.0, 0.5));
    r.waypoints = vec![Waypoint {
        position: Vector3::new(1.0, 0.0, 0.2),
        time: None,
    }];
    r.durations = vec![2.0, 2.0];
    r
}

fn field(r: &PlanRequest) -> String {
    match plan(r) {
        Err(e) => e.field,
        Ok(o) => panic!("expected InvalidInput, got {o:?}"),
    }
}

fn ok(r: &PlanRequest) -> fwav::planner::Plan {
    match plan(r).unwrap() {
        PlanOutcome::Ok(p) => {
            planner_check::assert_certified(&p, r);
            p
        }
        o => panic!("expected OK, got {o:#?}"),
    }
}

#[test]
fn bad_numbers_name_the_field() {
    for (i, bad) in [0.0, -1.0, f64::NAN, f64::INFINITY].into_iter().enumerate() {
        let mut r = base();
        r.durations[1] = bad;
        assert_eq!(field(&r), "segment_durations_s[1]", "case {i}");
    }
    let mut r = base();
    r.waypoints[0].position.y = f64::NAN;
    assert_eq!(field(&r), "waypoints[0].position_m.y");
    let mut r = base();
    r.start.position.x = f64::INFINITY;
    assert_eq!(field(&r), "start.position_m.x");
    let mut r = base();
    r.goal.velocity = Some(Vector3::new(0.0, f64::NAN, 0.0));
    assert_eq!(field(&r), "goal.velocity_m_per_s.y");
    let mut r = base();
    r.limits.max_horizontal_speed = Some(-1.0);
    assert_eq!(field(&r), "limits.max_horizontal_speed_m_per_s");
    let mut r = base();
    r.obstacles = vec![Obstacle {
        shape: Shape::Sphere {
            center: Vector3::zeros(),
            radius: 0.0,
        },
        name: String::new(),
    }];
    assert_eq!(field(&r), "obstacles[0].sphere.radius_m");
    let mut r = base();
    r.obstacles = vec![Obstacle {
        shape: Shape::Polyhedron {
            normals: vec![Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y()],
            offsets: vec![1.0; 4],
        },
        name: String::new(),
    }];
    assert_eq!(field(&r), "obstacles[0].polyhedron.half_spaces");
    let mut r = base();
    r.waypoints[0].time = Some(-1.0);
    assert_eq!(field(&r), "waypoints[0].time_s");
    // (an extra duration is a free joint now, see planner_free_joints; an
    // untimed waypoint without an interior joint is still refused)
    let mut r = base();
    r.durations.pop();
    assert_eq!(field(&r), "segment_durations_s");
}

#[test]
fn degree_and_continuity() {
    let mut r = base();
    r.options.degree = 4;
    assert_eq!(field(&r), "options.degree");
    let mut r = base();
    r.options.degree = 12;
    assert_eq!(field(&r), "options.degree");
    let mut r = base();
    r.options.degree = 5;
    r.options.continuity = 5;
    assert_eq!(field(&r), "options.continuity_order");
    // degree 5 rest-to-rest with jerk fixed: 8 conditions on 6 coefficients per segment end
    let mut r = base();
    r.options.degree = 5;
    r.options.continuity = 3;
    match plan(&r).unwrap() {
        PlanOutcome::Infeasible {
            violations, reason, ..
        } => {
            assert_eq!(violations[0].kind, ConstraintKind::Equality, "{reason}");
        }
        o => panic!("{o:?}"),
    }
    // no unique minimiser: everything free, snap only
    let mut r = base();
    for b in [&mut r.start, &mut r.goal] {
        b.velocity = None;
        b.acceleration = None;
        b.jerk = None;
    }
    r.waypoints.clear();
    r.durations = vec![1.0];
    assert_eq!(field(&r), "options.velocity_weight");
}

#[test]
fn collinear_duplicate_and_nearly_duplicate_waypoints() {
    let mut r = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(3.0, 0.0, 0.0));
    r.waypoints = [1.0, 2.0, 2.0, 2.0 + 1e-12]
        .iter()
        .map(|&x| Waypoint {
            position: Vector3::new(x, 0.0, 0.0),
            time: None,
        })
        .collect();
    // allocated durations (duplicates get the minimum leg)
    let p = ok(&r);
    assert_eq!(p.report.durations.len(), 5);
    // with limits
    r.limits.max_horizontal_speed = Some(1.0);
    let p = ok(&r);
    assert!(p.report.certificate.max_horizontal_speed.value <= 1.0);
}

#[test]
fn points_inside_obstacles_are_infeasible() {
    let ball = |c: Vector3<f64>| Obstacle {
        shape: Shape::Sphere {
            center: c,
            radius: 0.3,
        },
        name: "b".into(),
    };
    for (c, what) in [
        (Vector3::new(1.0, 0.0, 0.2), "waypoints[0]"),
        (Vector3::zeros(), "start"),
        (Vector3::new(2.0, 1.0, 0.5), "goal"),
    ] {
        let mut r = base();
        r.obstacles = vec![ball(Vector3::new(9.0, 9.0, 9.0)), ball(c)];
        match plan(&r).unwrap() {
            PlanOutcome::Infeasible {
                reason, violations, ..
            } => {
                assert!(reason.starts_with(what), "{reason}");
                assert_eq!(violations[0].obstacle_index, Some(1));
                assert_eq!(violations[0].kind, ConstraintKind::Obstacle);
            }
            o => panic!("{o:?}"),
        }
    }
    // the safety margin inflates
    let mut r = base();
    r.obstacles = vec![ball(Vector3::new(1.0, 0.0, 0.7))];
    r.options.safety_margin = 0.25;
    assert!(matches!(plan(&r).unwrap(), PlanOutcome::Infeasible { .. }));
}

#[test]
fn limits_no_timing_can_meet() {
    let mut r = base();
    r.start.velocity = Some(Vector3::new(2.0, 0.0, 0.0));
    r.limits.max_horizontal_speed = Some(1.0);
    match plan(&r).unwrap() {
        PlanOutcome::Infeasible { violations, .. } => {
            assert_eq!(violations[0].kind, ConstraintKind::HorizontalSpeed)
        }
        o => panic!("{o:?}"),
    }
    // a fixed timing that is too short for the limit: 2.2 m in 1 s at 1 m/s
    let mut r = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(2.2, 0.0, 0.0));
    r.durations = vec![1.0];
    r.options.degree = 9;
    r.limits.max_horizontal_speed = Some(1.0);
    match plan(&r).unwrap() {
        PlanOutcome::Infeasible {
            violations, reason, ..
        } => {
            assert!(
                violations
                    .iter()
                    .any(|v| v.kind == ConstraintKind::HorizontalSpeed),
                "{reason}"
            );
        }
        o => panic!("{o:?}"),
    }
    // vertical: timed waypoint too far too soon
    let mut r = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(0.0, 0.0, 3.0));
    r.waypoints = vec![Waypoint {
        position: Vector3::new(0.0, 0.0, 2.0),
        time: Some(1.0),
    }];
    r.limits.max_vertical_speed = Some(0.5);
    match plan(&r).unwrap() {
        PlanOutcome::Infeasible { violations, .. } => {
            assert!(
                violations
                    .iter()
                    .any(|v| v.kind == ConstraintKind::VerticalSpeed)
            );
        }
        o => panic!("{o:?}"),
    }
}

#[test]
fn every_shape_is_avoided() {
    let shapes = vec![
        Shape::Sphere {
            center: Vector3::new(1.0, 0.05, 0.0),
            radius: 0.3,
        },
        Shape::Cylinder {
            point: Vector3::new(1.0, 0.0, 0.0),
            axis: Vector3::z(),
            radius: 0.25,
            length: None,
        },
        Shape::Cylinder {
            point: Vector3::new(1.0, 0.0, 0.0),
            axis: Vector3::new(0.0, 0.6, 0.8),
            radius: 0.25,
            length: Some(0.5),
        },
        Shape::Box {
            min: Vector3::new(0.8, -0.2, -0.2),
            max: Vector3::new(1.2, 0.25, 0.2),
        },
        Shape::Polyhedron {
            normals: vec![
                Vector3::new(1.0, 1.0, 1.0).normalize(),
                Vector3::new(-1.0, -1.0, 1.0).normalize(),
                Vector3::new(-1.0, 1.0, -1.0).normalize(),
                Vector3::new(1.0, -1.0, -1.0).normalize(),
            ],
            offsets: vec![
                0.2 + 1.0 / 3f64.sqrt(),
                0.2 - 1.0 / 3f64.sqrt(),
                0.2 - 1.0 / 3f64.sqrt(),
                0.2 + 1.0 / 3f64.sqrt(),
            ],
        },
    ];
    for (i, s) in shapes.into_iter().enumerate() {
        let mut r = PlanRequest::rest_to_rest(Vector3::zeros(), Vector3::new(2.0, 0.0, 0.0));
        r.durations = vec![3.0];
        r.options.degree = 9;
        r.start.jerk = None;
        r.goal.jerk = None;
        r.obstacles = vec![Obstacle {
            shape: s,
            name: format!("shape {i}"),
        }];
        let p = ok(&r);
        let c = &p.report.certificate.clearances[0];
        assert!(
            c.lower_bound >= -1e-9 && c.min_clearance < 0.1,
            "shape {i}: {c:?}"
        );
    }
}

#[test]
fn allocation_modes() {
    let mut r = base();
    r.durations.clear();
    r.limits = Limits {
        max_horizontal_speed: Some(0.8),
        max_vertical_speed: Some(0.4),
        ..Limits::default()
    };
    let p = ok(&r);
    assert_eq!(p.report.durations.len(), 2);
    r.options.time_allocation = TimeAllocation::TotalDuration(9.0);
    let p = ok(&r);
    assert!((p.report.total_duration - 9.0).abs() < 1e-9);
    let mut r2 = base();
    r2.durations.clear();
    r2.options.time_allocation = TimeAllocation::Refined { time_weight: 100.0 };
    let p = ok(&r2);
    let mut r3 = r2.clone();
    r3.options.time_allocation = TimeAllocation::Trapezoidal;
    let q = ok(&r3);
    let total = |p: &fwav::planner::Plan| p.report.cost + 100.0 * p.report.total_duration;
    assert!(
        total(&p) <= total(&q) + 1e-9,
        "refined {} vs trapezoidal {}",
        total(&p),
        total(&q)
    );
}

#[test]
fn deterministic() {
    let mut r = base();
    r.obstacles = vec![Obstacle {
        shape: Shape::Sphere {
            center: Vector3::new(1.5, 0.5, 0.4),
            radius: 0.3,
        },
        name: "b".into(),
    }];
    r.limits.max_horizontal_speed = Some(1.5);
    let mut a = plan(&r).unwrap();
    let mut b = plan(&r).unwrap();
    for o in [&mut a, &mut b] {
        if let PlanOutcome::Ok(p) = o {
            // the wall-clock figures; everything else is deterministic
            p.report.solve_time_s = 0.0;
            p.report.work.clarabel_time_s = 0.0;
            p.report.work.dual_time_s = 0.0;
        }
    }
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    planner_check::assert_certified(a.ok().expect("ok"), &r);
}

#[test]
fn heading_rate_limit_is_enforced() {
    // The paper's Case (c) reaches ~10 rad/s; limit it to 4 rad/s with the
    // waypoints as joints and free durations scaled up by the allocator.
    let pt = |rr: f64, deg: f64| {
        let a = deg.to_radians();
        Vector3::new(rr * a.cos(), rr * a.sin(), 0.0)
    };
    let mut r = PlanRequest::rest_to_rest(pt(1.5, 0.0), pt(1.5, 0.0));
    r.waypoints = [
        (0.3, 60.0),
        (1.5, 120.0),
        (0.3, 180.0),
        (1.5, 240.0),
        (0.3, 300.0),
    ]
    .iter()
    .map(|&(rr, d)| Waypoint {
        position: pt(rr, d),
        time: None,
    })
    .collect();
    r.durations = vec![2.0; 6];
    let unconstrained = ok(&r);
    let psi0 = unconstrained.report.certificate.max_heading_rate.value;
    r.limits.max_heading_rate = Some(0.7 * psi0);
    let p = ok(&r);
    assert!(p.report.certificate.max_heading_rate.value <= 0.7 * psi0);
    assert!(p.report.iterations > 0);
}
