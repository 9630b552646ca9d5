//! The flatness map and the simulator check each other.
//!
//! 1. Instantaneous: put the simulator in the state the flatness map gives
//!    at time t, apply its inputs, and compare the simulator's derivatives
//!    with the trajectory: translational acceleration, and the roll/pitch
//!    angular accelerations exactly (1e-10); the yaw one differs by exactly
//!    the reported yaw-torque residual / J_z (the paper's flatness has two
//!    tail inputs for three torque rows).
//! 2. Open loop: start the simulator on the trajectory's initial state and
//!    feed it the flatness inputs, no feedback, no disturbances, in the
//!    model the flatness assumes (`ModelOptions::FLATNESS_REFERENCE`:
//!    vertical-frame drag, ideal actuators, wind vane and rate damping on).
//!    The attitude dynamics are a chain of integrators, so any error grows
//!    like t^4 in position: the check is over a short horizon.
//!
//! Integration details that make the open-loop check tight: the simulator
//! holds the command over each RK4 step, so the command for step
//! [t_k, t_k + dt] is the flatness input at the midpoint t_k + dt/2 (the
//! hold error is then O(dt^2) instead of O(dt)); dt = 1e-4 s.

use fwav::flatness::{FlatnessOptions, FlatnessSample, HeadingState, evaluate_sample};
use fwav::sim::{ActuatorCommand, ModelOptions, SimConfig, SimState, Simulator};
use fwav::trajectory::{Segment, Trajectory};
use fwav::vehicle::VehicleParams;

/// Climb and accelerate along x, in the x-z plane (no heading change: the
/// yaw row is balanced, residual 0).
fn planar() -> Trajectory {
    Trajectory::new(vec![Segment::new(
        3.0,
        [
            vec![0.0, 0.3, 0.15, -0.03, 0.002],
            vec![0.0],
            vec![1.0, 0.05, 0.08, -0.02, 0.001],
        ],
    )])
    .unwrap()
}

/// Climbing, turning, accelerating (the general case).
fn turning() -> Trajectory {
    Trajectory::new(vec![Segment::new(
        3.0,
        [
            vec![0.1, 0.5, 0.1, -0.02, 0.004, -0.0003],
            vec![-0.2, 0.05, 0.3, -0.05, -0.002, 0.0004],
            vec![1.0, 0.2, -0.1, 0.03, 0.006, -0.001],
        ],
    )])
    .unwrap()
}

fn state_of(s: &FlatnessSample) -> SimState {
    SimState {
        position: s.flat.position,
        velocity: s.flat.velocity,
        attitude: s.attitude,
        angular_velocity: s.angular_velocity,
        flap_hz: s.flap_frequency_hz,
        rudder_rad: s.rudder_rad,
        elevator_rad: s.elevator_rad,
    }
}

fn command_of(s: &FlatnessSample) -> ActuatorCommand {
    ActuatorCommand::new(s.flap_frequency_hz, s.rudder_rad, s.elevator_rad)
}

fn config(dt: f64) -> SimConfig {
    SimConfig {
        dt_s: dt,
        model: ModelOptions::FLATNESS_REFERENCE,
        ..SimConfig::default()
    }
}

#[test]
fn simulator_derivatives_at_flatness_states_match_the_trajectory() {
    let p = VehicleParams::default();
    let opts = FlatnessOptions::default();
    let j = p.inertia();
    let mut worst_yaw_residual: f64 = 0.0;
    for tr in [planar(), turning()] {
        let mut h = HeadingState::new(&opts);
        for k in 0..=30 {
            let t = 0.1 * k as f64;
            let s = evaluate_sample(&tr.eval(t), &p, &opts, &mut h);
            assert!(s.flap_frequency_hz > p.flap_frequency_min_hz);
            assert!(
                s.rudder_rad.abs() < p.rudder_max_rad && s.elevator_rad.abs() < p.elevator_max_rad
            );
            let sim = Simulator::new(&p, config(1e-3), state_of(&s)).unwrap();
            let (v, a, wd) = sim.derivatives();
            assert!((v - s.flat.velocity).norm() < 1e-15);
            assert!(
                (a - s.flat.acceleration).norm() < 1e-10,
                "t = {t}: sim a = {a:?}, trajectory a = {:?}",
                s.flat.acceleration
            );
            let om = s.angular_acceleration;
            assert!(
                (wd.x - om.x).abs() < 1e-9 * (1.0 + om.x.abs()),
                "t = {t}: roll {wd:?} vs {om:?}"
            );
            assert!(
                (wd.y - om.y).abs() < 1e-9 * (1.0 + om.y.abs()),
                "t = {t}: pitch {wd:?} vs {om:?}"
            );
            let expect_z = om.z - s.yaw_torque_residual_nm / j.z;
            assert!(
                (wd.z - expect_z).abs() < 1e-9 * (1.0 + om.z.abs()),
                "t = {t}: yaw {} vs {expect_z}",
                wd.z
            );
            worst_yaw_residual = worst_yaw_residual.max(s.yaw_torque_residual_nm.abs());
        }
    }
    // the residual is genuinely there on the turning trajectory
    assert!(worst_yaw_residual > 1e-7, "{worst_yaw_residual}");
}

/// Runs the simulator open loop on the flatness inputs from `t0` for
/// `horizon` s; returns the largest position error (m), the largest
/// attitude error (rad) and the largest heading error of the attitude
/// against the flatness heading (rad).
fn open_loop(tr: &Trajectory, p: &VehicleParams, t0: f64, horizon: f64, dt: f64) -> (f64, f64) {
    let opts = FlatnessOptions::default();
    let mut h = HeadingState::new(&opts);
    let s0 = evaluate_sample(&tr.eval(t0), p, &opts, &mut h);
    let mut sim = Simulator::new(p, config(dt), state_of(&s0)).unwrap();
    let steps = (horizon / dt).round() as usize;
    let (mut worst_p, mut worst_att): (f64, f64) = (0.0, 0.0);
    let mut h_mid = h;
    let mut h_end = h;
    for k in 0..steps {
        let tk = t0 + k as f64 * dt;
        let mid = evaluate_sample(&tr.eval(tk + 0.5 * dt), p, &opts, &mut h_mid);
        sim.step(&command_of(&mid)).unwrap();
        let end = evaluate_sample(&tr.eval(tk + dt), p, &opts, &mut h_end);
        worst_p = worst_p.max((sim.state().position - end.flat.position).norm());
        worst_att = worst_att.max(sim.state().attitude.angle_to(&end.attitude));
    }
    eprintln!(
        "open loop t0 = {t0} s, horizon {horizon} s, dt {dt} s: position error {worst_p:.3e} m, attitude error {worst_att:.3e} rad"
    );
    (worst_p, worst_att)
}

#[test]
fn open_loop_planar_flight_stays_on_the_trajectory() {
    // No heading change: the model is exactly flat here (yaw residual 0),
    // so the only error is the integration's. Measured: 3.3e-7 m and
    // 3e-8 rad over 1 s from rest, 6e-7 m / 1.1e-7 rad from t = 1.5 s
    // (dt = 1e-4; the error scales with dt).
    let p = VehicleParams::default();
    let (ep, ea) = open_loop(&planar(), &p, 0.0, 1.0, 1e-4);
    assert!(ep < 1e-6, "position error {ep} m");
    assert!(ea < 1e-6, "attitude error {ea} rad");
    // ... and the same from a later start, after the speed has built up
    let (ep, ea) = open_loop(&planar(), &p, 1.5, 1.0, 1e-4);
    assert!(ep < 2e-6, "position error {ep} m");
    assert!(ea < 1e-6, "attitude error {ea} rad");
}

#[test]
fn open_loop_turning_flight_stays_close_over_a_short_horizon() {
    // Turning, the yaw row is what the flatness cannot satisfy (three
    // torque rows, two tail inputs): the unbalanced yaw torque
    // (yaw_torque_residual_nm) turns the body about z away from R(psi) at
    // ~residual / J_z rad/s^2, and the thrust direction then drifts.
    // Measured (t0 = 0.5 s, dt = 1e-4): attitude 3.5e-3 rad / position
    // 2.0e-6 m after 0.1 s, 2.1e-2 rad / 1.4e-4 m after 0.3 s, 6.6e-3 m after
    // 1 s. The check is at 0.1 s and 0.3 s, where open loop is meaningful.
    let p = VehicleParams::default();
    let tr = turning();
    let (ep, ea) = open_loop(&tr, &p, 0.5, 0.1, 1e-4);
    assert!(ep < 5e-6, "position error {ep} m");
    assert!(ea < 5e-3, "attitude error {ea} rad");
    let (ep, ea) = open_loop(&tr, &p, 0.5, 0.3, 1e-4);
    assert!(ep < 3e-4, "position error {ep} m");
    assert!(ea < 0.03, "attitude error {ea} rad");
}

#[test]
fn derivative_check_covers_the_joint_of_a_multi_segment_trajectory() {
    // Continuity only up to acceleration at the joint: jerk and snap jump,
    // so omega and omega_dot jump; the flatness inputs on either side still
    // reproduce the simulator's derivatives of the respective side.
    let p = VehicleParams::default();
    let tr = Trajectory::new(vec![
        Segment::new(1.0, [vec![0.0, 0.4], vec![0.0], vec![1.0]]),
        Segment::new(
            1.0,
            [
                vec![0.4, 0.4, 0.0, 0.05],
                vec![0.0, 0.0, 0.0, 0.02],
                vec![1.0],
            ],
        ),
    ])
    .unwrap();
    let opts = FlatnessOptions::default();
    let mut h = HeadingState::new(&opts);
    let before = evaluate_sample(&tr.eval(1.0 - 1e-9), &p, &opts, &mut h);
    let after = evaluate_sample(&tr.eval(1.0), &p, &opts, &mut h);
    assert!((before.angular_velocity - after.angular_velocity).norm() > 1e-3);
    for s in [before, after] {
        let sim = Simulator::new(&p, config(1e-3), state_of(&s)).unwrap();
        let (_, a, wd) = sim.derivatives();
        assert!((a - s.flat.acceleration).norm() < 1e-10);
        let d = wd - s.angular_acceleration;
        assert!(d.x.abs() < 1e-8 && d.y.abs() < 1e-8, "{d:?}");
        assert!((d.z + s.yaw_torque_residual_nm / p.inertia().z).abs() < 1e-8);
    }
}

#[test]
#[ignore = "exploration: prints open-loop errors against horizon"]
fn open_loop_error_growth() {
    let p = VehicleParams::default();
    for hz in [0.1, 0.2, 0.3, 0.5, 1.0] {
        open_loop(&turning(), &p, 0.5, hz, 1e-4);
    }
    for hz in [0.5, 1.0, 2.0] {
        open_loop(&planar(), &p, 0.0, hz, 1e-4);
    }
    for dt in [1e-3, 1e-4] {
        open_loop(&planar(), &p, 0.0, 1.0, dt);
    }
}
