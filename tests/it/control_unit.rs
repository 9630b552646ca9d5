//! Controller unit tests: modes, failsafe, saturations, signs, bounds.

use std::sync::Arc;

use fwav::control::{
    Controller, FailsafeReason, GainPreset, Gains, GammaYLaw, MeasuredState, Mode, OriginPolicy,
};
use fwav::trajectory::{Segment, Trajectory};
use fwav::vehicle::VehicleParams;
use nalgebra::{UnitQuaternion, Vector3};

fn line() -> Arc<Trajectory> {
    Arc::new(
        Trajectory::new(vec![Segment::new(
            2.0,
            [vec![0.0, 0.4], vec![0.0], vec![0.0]],
        )])
        .unwrap(),
    )
}

fn controller(gains: Gains) -> Controller {
    Controller::new(line(), gains, VehicleParams::default()).unwrap()
}

fn level(p: Vector3<f64>) -> MeasuredState {
    MeasuredState::at_rest(p, 0.0)
}

#[test]
fn mode_transitions_and_origin() {
    let mut c = controller(Gains::default());
    let p0 = Vector3::new(1.0, 2.0, 1.5);
    let o = c.step(&level(p0), 0.0);
    assert_eq!(o.mode, Mode::Stabilising);
    assert_eq!(o.reference.position, p0);
    assert_eq!(o.reference.reduced_attitude, Vector3::z());
    c.begin_tracking(1.0, p0);
    let o = c.step(&level(p0), 1.0);
    assert_eq!(o.mode, Mode::Tracking);
    // origin moved to the vehicle: reference starts where the vehicle is
    assert!((o.reference.position - p0).norm() < 1e-12);
    assert!((o.reference.velocity - Vector3::new(0.4, 0.0, 0.0)).norm() < 1e-12);
    let o = c.step(&level(p0), 2.0);
    assert!((o.reference.trajectory_time - 1.0).abs() < 1e-12);
    assert!((o.reference.position - (p0 + Vector3::new(0.4, 0.0, 0.0))).norm() < 1e-12);
    // after the end: holding at the final reference; the vehicle is 0.8 m
    // behind it (heading 0), so the position hold tilts it forward
    // (Gamma_x < 0, eq. thrustx)
    let o = c.step(&level(p0), 3.5);
    assert_eq!(o.mode, Mode::Holding);
    assert!((o.reference.position - (p0 + Vector3::new(0.8, 0.0, 0.0))).norm() < 1e-12);
    assert_eq!(o.reference.velocity, Vector3::zeros());
    assert!((o.errors.position - Vector3::new(0.8, 0.0, 0.0)).norm() < 1e-12);
    let g = o.reference.reduced_attitude;
    assert!(g.x < -0.05 && g.y.abs() < 1e-6, "Gamma_p {g:?}");
    // the flown preset keeps the paper's hold: altitude only, level
    let mut c = controller(Gains::preset(GainPreset::Flown));
    c.step(&level(p0), 0.0);
    c.begin_tracking(1.0, p0);
    c.step(&level(p0), 1.0);
    let o = c.step(&level(p0), 3.5);
    assert_eq!(o.mode, Mode::Holding);
    assert!((o.reference.position - (p0 + Vector3::new(0.8, 0.0, 0.0))).norm() < 1e-12);
    assert_eq!(o.reference.reduced_attitude, Vector3::z());
}

#[test]
fn absolute_origin_and_explicit_hold() {
    let mut c = controller(Gains::default());
    c.set_origin_policy(OriginPolicy::Absolute);
    let p0 = Vector3::new(1.0, 2.0, 1.5);
    c.step(&level(p0), 0.0);
    c.begin_tracking(0.0, p0);
    let o = c.step(&level(p0), 0.5);
    assert!((o.reference.position - Vector3::new(0.2, 0.0, 0.0)).norm() < 1e-12);
    assert!((o.errors.position - (Vector3::new(0.2, 0.0, 0.0) - p0)).norm() < 1e-12);
    c.hold(0.5);
    let o = c.step(&level(p0), 0.6);
    assert_eq!(o.mode, Mode::Holding);
    assert!((o.reference.position - Vector3::new(0.2, 0.0, 0.0)).norm() < 1e-12);
}

#[test]
fn failsafe_on_bad_state_is_not_latched_but_request_is() {
    let mut c = controller(Gains::default());
    let p = Vector3::new(0.0, 0.0, 1.0);
    c.step(&level(p), 0.0);
    let mut bad = level(p);
    bad.velocity.y = f64::NAN;
    let o = c.step(&bad, 0.02);
    assert_eq!(o.mode, Mode::Failsafe);
    assert_eq!(o.failsafe, Some(FailsafeReason::NonFiniteState));
    assert_eq!((o.rudder_rad, o.elevator_rad), (0.0, 0.0));
    let v = VehicleParams::default();
    assert!(o.flap_hz < v.hover_frequency_hz() && o.flap_hz >= v.flap_frequency_min_hz);
    // not latched
    assert_eq!(c.step(&level(p), 0.04).mode, Mode::Stabilising);
    // upside down
    let mut inv = level(p);
    inv.attitude = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    assert_eq!(
        c.step(&inv, 0.06).failsafe,
        Some(FailsafeReason::UpsideDown)
    );
    // requested: latched, begin_tracking ignored
    c.failsafe();
    c.begin_tracking(0.1, p);
    let o = c.step(&level(p), 0.1);
    assert_eq!(o.mode, Mode::Failsafe);
    assert_eq!(o.failsafe, Some(FailsafeReason::Requested));
    assert_eq!(c.mode(), Mode::Failsafe);
}

#[test]
fn commands_stay_in_the_actuator_ranges_and_tanh_bounds_hold() {
    let v = VehicleParams::default();
    for preset in [GainPreset::Paper, GainPreset::Flown] {
        let g = Gains::preset(preset);
        let mut c = controller(g.clone());
        c.step(&level(Vector3::zeros()), 0.0);
        c.begin_tracking(0.0, Vector3::zeros());
        let mut t = 0.0;
        for k in 0..400 {
            t += 0.02;
            let s = (k as f64 * 0.37).sin();
            let st = MeasuredState {
                // huge errors (100 m off, saturating every tanh), fast, tilted, spinning
                position: Vector3::new(100.0 + 0.01 * k as f64, -50.0, 30.0),
                velocity: Vector3::new(5.0, -3.0, 2.0),
                attitude: UnitQuaternion::from_euler_angles(0.8 * s, -0.6, 3.0 * s),
                angular_velocity: Vector3::new(4.0, -3.0 * s, 2.0),
            };
            let o = c.step(&st, t);
            assert!(o.flap_hz >= v.flap_frequency_min_hz && o.flap_hz <= v.flap_frequency_max_hz);
            assert!(o.rudder_rad.abs() <= v.rudder_max_rad);
            assert!(o.elevator_rad.abs() <= v.elevator_max_rad);
            assert!((o.reference.reduced_attitude.norm() - 1.0).abs() < 1e-12);
            // (until the feed-forward lead reaches past the line's end into
            // the position hold's stop reference: before, the line has no
            // feed-forward and a_d is feedback only)
            if o.mode == Mode::Tracking && k > 20 && t < 2.0 - g.feedforward_lead_s {
                // v_d - sigma_dot is bounded by K_p (tanh saturation)
                let vd = o.errors.velocity + st.velocity;
                let fb = vd - o.reference.velocity;
                for i in 0..3 {
                    assert!(fb[i].abs() <= g.position_gain[i] + 1e-12);
                }
                // the feedback part of a_d is bounded by K_v/K_p + K_v (+ integral
                // limit on z), plus the disturbance compensation, itself bounded by
                // the observer's anti-windup limit
                let a = o.diagnostics.acceleration;
                let d_lim = if g.disturbance_observer_bandwidth_rad_per_s > 0.0 {
                    g.disturbance_observer_limit_m_per_s2
                } else {
                    0.0
                };
                let d = c.disturbance_estimate();
                for i in 0..3 {
                    assert!(d[i].abs() <= d_lim, "d_hat {d:?}");
                }
                for i in 0..2 {
                    let bound =
                        g.velocity_gain[i] / g.position_gain[i] + g.velocity_gain[i] + d_lim + 1e-3;
                    assert!(a[i].abs() <= bound, "a {a:?}");
                }
            }
        }
    }
}

/// Gamma -> Gamma_p: the inner law's deflections produce torques that reduce
/// the reduced-attitude error, with the simulator's torque model (the sign
/// fix: eq. tau_theta has tau = -e theta).
#[test]
fn inner_loop_torques_reduce_the_attitude_error() {
    let v = VehicleParams::default();
    let mut c = controller(Gains::default());
    let p = Vector3::new(0.0, 0.0, 1.0);
    c.step(&level(p), 0.0);
    for (roll, pitch) in [
        (0.2, 0.0),
        (-0.2, 0.0),
        (0.0, 0.2),
        (0.0, -0.2),
        (0.15, -0.1),
    ] {
        let mut s = level(p);
        s.attitude = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
        let o = c.step(&s, 0.02);
        assert_eq!(o.mode, Mode::Stabilising);
        let f = o.flap_hz;
        let tau = v.tail_torque(&Vector3::zeros(), f, o.rudder_rad, o.elevator_rad);
        // d/dt (1 - Gamma . e3) = -(Gamma x omega) . e3 = omega . (Gamma x e3)... descent
        // direction for omega: -(Gamma x Gamma_p); the torque must point along it.
        let gamma = s.attitude.inverse_transform_vector(&Vector3::z());
        let desc = -gamma.cross(&Vector3::z());
        assert!(
            tau.x * desc.x + tau.y * desc.y > 0.0,
            "roll {roll} pitch {pitch}: tau {tau:?} desc {desc:?}"
        );
    }
}

/// Heading laws turn toward psi_d: a desired heading to the left
/// (delta > 0) asks for Gamma_y < 0 (bank left: thrust to +y, the wind vane
/// then yaws left), for both laws.
#[test]
fn heading_laws_bank_toward_the_desired_heading() {
    for law in [GammaYLaw::Robust, GammaYLaw::HeadingError] {
        let g = Gains {
            gamma_y_law: law,
            lateral_feedforward: 0.0,
            ..Gains::default()
        };
        // trajectory along +y; vehicle flying along +x at the same speed
        let traj = Arc::new(
            Trajectory::new(vec![Segment::new(
                5.0,
                [vec![0.0], vec![0.0, 0.4], vec![0.0]],
            )])
            .unwrap(),
        );
        let mut c = Controller::new(traj, g, VehicleParams::default()).unwrap();
        let mut s = level(Vector3::zeros());
        s.velocity = Vector3::new(0.4, 0.0, 0.0);
        c.step(&s, 0.0);
        c.begin_tracking(0.0, s.position);
        let mut last = None;
        for k in 1..5 {
            last = Some(c.step(&s, 0.02 * k as f64));
        }
        let o = last.unwrap();
        assert!(
            o.errors.heading > 0.3,
            "{law:?}: heading error {}",
            o.errors.heading
        );
        assert!(
            o.diagnostics.gamma_desired.y < 0.0,
            "{law:?}: Gamma_yd {}",
            o.diagnostics.gamma_desired.y
        );
    }
}

#[test]
fn invalid_gains_and_vehicle_are_refused() {
    let g = Gains {
        filter_natural_frequency_rad_per_s: 0.0,
        ..Gains::default()
    };
    let e = Controller::new(line(), g, VehicleParams::default()).unwrap_err();
    assert_eq!(e.field, "filter_natural_frequency_rad_per_s");
    let v = VehicleParams {
        thrust_coefficient_n_per_hz2: -1.0,
        ..VehicleParams::default()
    };
    let e = Controller::new(line(), Gains::default(), v).unwrap_err();
    assert_eq!(e.field, "vehicle.thrust_coefficient_n_per_hz2");
}
