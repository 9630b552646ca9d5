//! The authors' trajectory files load through the wire type, evaluate to the
//! positions their setups prescribe (ERRATA.md), and round-trip.

use crate::util;

use fwav::api::{convert, pb};
use fwav::trajectory::Trajectory;
use nalgebra::Vector3;

fn load(rel: &str) -> Trajectory {
    convert::trajectory_from_pb(&util::read_pb_trajectory(rel)).expect("valid trajectory")
}

fn close(a: Vector3<f64>, b: [f64; 3], tol: f64) -> bool {
    (a - Vector3::from(b)).norm() < tol
}

#[test]
fn every_file_round_trips_through_proto_json() {
    for rel in util::AUTHOR_TRAJECTORIES {
        let original: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(util::shared_data(rel)).unwrap())
                .unwrap();
        let t = load(rel);
        let back = serde_json::to_value(convert::trajectory_to_pb(&t)).unwrap();
        assert_eq!(back, original, "{rel} did not round-trip unchanged");
        // and the re-read trajectory is identical
        let again: pb::Trajectory = serde_json::from_value(back).unwrap();
        assert_eq!(convert::trajectory_from_pb(&again).unwrap(), t);
    }
}

#[test]
fn case_a_goes_from_origin_to_one_one_one_in_three_seconds_at_rest() {
    let t = load("trajectories/case-a-ball.json");
    assert_eq!(t.duration(), 3.0);
    assert!(close(t.eval(0.0).position, [0.0, 0.0, 0.0], 1e-9));
    let end = t.eval(3.0);
    assert!(
        close(end.position, [1.0, 1.0, 1.0], 1e-6),
        "{:?}",
        end.position
    );
    assert!(end.velocity.norm() < 1e-6 && t.eval(0.0).velocity.norm() < 1e-9);
}

#[test]
fn case_b_ends_at_zero_two_zero_and_is_continuous() {
    let t = load("trajectories/case-b-wall.json");
    assert_eq!(t.segment_starts(), &[0.0, 2.0]);
    assert!(close(t.eval(4.0).position, [0.0, 2.0, 0.0], 1e-6));
    for order in 0..=2 {
        assert!(t.max_joint_discontinuity(order) < 1e-6, "order {order}");
    }
}

#[test]
fn case_c_passes_its_waypoints_on_both_radii() {
    let t = load("trajectories/case-c-waypoints.json");
    assert_eq!(t.duration(), 12.0);
    let on = |r: f64, deg: f64| [r * deg.to_radians().cos(), r * deg.to_radians().sin(), 0.0];
    // joints at 0, 120, 240, 360 degrees on radius 1.5; midpoints on radius 0.3
    for (time, point) in [
        (0.0, on(1.5, 0.0)),
        (2.0, on(0.3, 60.0)),
        (4.0, on(1.5, 120.0)),
        (6.0, on(0.3, 180.0)),
        (8.0, on(1.5, 240.0)),
        (10.0, on(0.3, 300.0)),
        (12.0, on(1.5, 360.0)),
    ] {
        assert!(
            close(t.eval(time).position, point, 1e-5),
            "t = {time}: {:?} vs {point:?}",
            t.eval(time).position
        );
    }
}

#[test]
fn the_line_is_x_equals_zero_point_four_t() {
    let t = load("trajectories/line-0p4mps.json");
    for time in [0.0, 1.0, 2.5, 7.0, 10.0] {
        let s = t.eval(time);
        assert!(
            close(s.position, [0.4 * time, 0.0, 0.0], 1e-9),
            "t = {time}"
        );
        assert!(close(s.velocity, [0.4, 0.0, 0.0], 1e-9));
        assert!(s.acceleration.norm() < 1e-9 && s.jerk.norm() < 1e-9 && s.snap.norm() < 1e-9);
    }
}

#[test]
fn derivatives_agree_with_finite_differences_on_every_file() {
    for rel in util::AUTHOR_TRAJECTORIES {
        let t = load(rel);
        let h = 1e-5;
        for k in 1..50 {
            let time = t.duration() * k as f64 / 50.0 + 1e-3;
            if time + h >= t.duration() {
                continue;
            }
            let (a, b, s) = (t.eval(time - h), t.eval(time + h), t.eval(time));
            // skip samples that straddle a joint
            if t.locate(time - h).0 != t.locate(time + h).0 {
                continue;
            }
            let fd = |x: Vector3<f64>, y: Vector3<f64>| (y - x) / (2.0 * h);
            assert!(
                (fd(a.position, b.position) - s.velocity).norm() < 1e-6,
                "{rel} v at {time}"
            );
            assert!(
                (fd(a.velocity, b.velocity) - s.acceleration).norm() < 1e-6,
                "{rel} a at {time}"
            );
            assert!(
                (fd(a.acceleration, b.acceleration) - s.jerk).norm() < 1e-5,
                "{rel} j at {time}"
            );
            assert!(
                (fd(a.jerk, b.jerk) - s.snap).norm() < 1e-4,
                "{rel} s at {time}"
            );
        }
    }
}
