//! Closed-form and invariant checks of the simulator's rigid-body model.

use fwav::sim::{
    ActuatorCommand, DragModel, ModelOptions, SimConfig, SimError, SimState, Simulator, trim_hover,
    trim_steady_flight,
};
use fwav::vehicle::VehicleParams;
use nalgebra::{UnitQuaternion, Vector3};

/// Parameters with no aerodynamics at all: zero drag, wind vane and damping,
/// and a flapping range starting at 0 Hz (thrust can be switched off).
fn no_aero() -> VehicleParams {
    VehicleParams {
        body_drag_n_s2_per_m2: [0.0; 3],
        vertical_drag_n_s2_per_m2: [0.0; 3],
        wind_vane_n_m_s2_per_m2_rad: 0.0,
        rate_damping_n_m_s_per_rad: [0.0; 3],
        flap_frequency_min_hz: 0.0,
        ..VehicleParams::default()
    }
}

const OFF: ActuatorCommand = ActuatorCommand {
    flap_hz: 0.0,
    rudder_rad: 0.0,
    elevator_rad: 0.0,
};

#[test]
fn hover_trim_holds_position_full_model() {
    let p = VehicleParams::default();
    for (heading, duration) in [(0.0, 10.0), (1.0, 2.0), (-2.5, 2.0)] {
        let trim = trim_hover(&p, Vector3::new(0.3, -0.2, 1.5), heading);
        assert!(trim.command.within_limits(&p));
        let mut sim = Simulator::new(&p, SimConfig::default(), trim.state).unwrap();
        sim.run_until(duration, &trim.command).unwrap();
        let s = sim.state();
        assert_eq!(sim.steps(), (duration * 1000.0) as u64);
        assert!(
            (s.position - trim.state.position).norm() < 1e-9,
            "{:?}",
            s.position
        );
        assert!(s.velocity.norm() < 1e-10);
        assert!(s.angular_velocity.norm() < 1e-12);
        assert!((s.heading() - heading).abs() < 1e-12);
    }
    // Simulator::trim_hover is the heading-0 hover trim.
    let t = Simulator::trim_hover(&p, Vector3::zeros());
    assert_eq!(t, trim_hover(&p, Vector3::zeros(), 0.0));
}

#[test]
fn hover_at_wrong_frequency_accelerates_as_predicted() {
    // 1 Hz above hover with ideal actuators: z_ddot = k f^2 / m - g (at rest
    // no drag); RK4 with drag on reproduces the initial acceleration.
    let p = VehicleParams::default();
    let trim = trim_hover(&p, Vector3::zeros(), 0.0);
    let f = trim.command.flap_hz + 1.0;
    let mut state = trim.state;
    state.flap_hz = f;
    let config = SimConfig {
        model: ModelOptions {
            actuator_dynamics: false,
            ..ModelOptions::FULL
        },
        ..SimConfig::default()
    };
    let sim = Simulator::new(&p, config, state).unwrap();
    let (_, acc, _) = sim.derivatives();
    let expected = p.thrust_n(f) / p.mass_kg - p.gravity_m_per_s2;
    assert!((acc.z - expected).abs() < 1e-12, "{} vs {expected}", acc.z);
    assert!(acc.x.abs() < 1e-15 && acc.y.abs() < 1e-15);
}

#[test]
fn free_fall_matches_closed_form() {
    let p = no_aero();
    let z0 = 10.0;
    let v0 = Vector3::new(0.3, -0.2, 1.0);
    let mut s = SimState::at_rest(Vector3::new(0.0, 0.0, z0), 0.0);
    s.velocity = v0;
    // A tumbling attitude must not matter with thrust off.
    s.attitude = UnitQuaternion::from_euler_angles(0.4, -0.3, 1.0);
    s.angular_velocity = Vector3::new(0.5, 1.0, -2.0);
    let mut sim = Simulator::new(&p, SimConfig::default(), s).unwrap();
    sim.run_until(2.0, &OFF).unwrap();
    let t = sim.time_s();
    let g = p.gravity_m_per_s2;
    let expected = Vector3::new(v0.x * t, v0.y * t, z0 + v0.z * t - 0.5 * g * t * t);
    assert!((sim.state().position - expected).norm() < 1e-10);
    assert!((sim.state().velocity - Vector3::new(v0.x, v0.y, v0.z - g * t)).norm() < 1e-10);
}

#[test]
fn unpowered_fall_approaches_terminal_velocity_in_closed_form() {
    // Upright, falling along body -z with body drag k_dz only:
    // m v_dot = -m g + k v^2  =>  v(t) = -v_t tanh(g t / v_t),
    // z(t) = z0 - (v_t^2 / g) ln cosh(g t / v_t), v_t = sqrt(m g / k).
    let p = VehicleParams {
        flap_frequency_min_hz: 0.0,
        ..VehicleParams::default()
    };
    let k = p.body_drag_n_s2_per_m2[2];
    let g = p.gravity_m_per_s2;
    let vt = (p.mass_kg * g / k).sqrt();
    assert!((vt - 1.885).abs() < 1e-3, "documented 1.88 m/s, got {vt}");
    let z0 = 50.0;
    let mut sim = Simulator::new(
        &p,
        SimConfig::default(),
        SimState::at_rest(Vector3::new(0.0, 0.0, z0), 0.0),
    )
    .unwrap();
    for checkpoint in [0.1, 0.5, 1.0, 3.0] {
        sim.run_until(checkpoint, &OFF).unwrap();
        let t = sim.time_s();
        let s = sim.state();
        let v = -vt * (g * t / vt).tanh();
        let z = z0 - vt * vt / g * (g * t / vt).cosh().ln();
        assert!(
            (s.velocity.z - v).abs() < 1e-9,
            "t={t}: {} vs {v}",
            s.velocity.z
        );
        assert!(
            (s.position.z - z).abs() < 1e-9,
            "t={t}: {} vs {z}",
            s.position.z
        );
        assert!(s.velocity.xy().norm() < 1e-15 && s.angular_velocity.norm() < 1e-15);
    }
    // After 3 s (4.7 time constants v_t/g) it is within 0.1 % of v_t.
    assert!((sim.state().velocity.z + vt).abs() < 1e-3 * vt);
}

#[test]
fn constant_thrust_climb_matches_closed_form() {
    let p = no_aero();
    let f = 15.0;
    let mut s = SimState::at_rest(Vector3::zeros(), f);
    s.attitude = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3);
    let mut sim = Simulator::new(&p, SimConfig::default(), s).unwrap();
    let cmd = ActuatorCommand::new(f, 0.0, 0.0);
    sim.run_until(1.5, &cmd).unwrap();
    let t = sim.time_s();
    let a = Vector3::new(0.3_f64.sin(), 0.0, 0.3_f64.cos()) * p.thrust_n(f) / p.mass_kg
        - Vector3::new(0.0, 0.0, p.gravity_m_per_s2);
    assert!((sim.state().position - a * (0.5 * t * t)).norm() < 1e-10);
}

#[test]
fn ballistic_flight_conserves_energy_and_horizontal_momentum() {
    let p = no_aero();
    let mut s = SimState::at_rest(Vector3::new(0.0, 0.0, 5.0), 0.0);
    s.velocity = Vector3::new(1.0, 2.0, 3.0);
    let mut sim = Simulator::new(&p, SimConfig::default(), s).unwrap();
    let energy =
        |s: &SimState| 0.5 * p.mass_kg * s.velocity.norm_squared() + p.weight_n() * s.position.z;
    let e0 = energy(sim.state());
    for _ in 0..1000 {
        sim.step(&OFF).unwrap();
        let s = sim.state();
        assert!((energy(s) - e0).abs() < 1e-12 * e0.abs().max(1.0));
        assert!((s.velocity.xy() - Vector3::new(1.0, 2.0, 0.0).xy()).norm() < 1e-14);
    }
}

#[test]
fn torque_free_rotation_conserves_momentum_and_energy_and_unit_quaternion() {
    // Asymmetric body tumbling near its intermediate axis (y): no torque at
    // all (surfaces neutral, no damping, no wind vane, no drag, no thrust).
    let p = no_aero();
    let j = p.inertia();
    assert!(j.x > j.y && j.y > j.z);
    let mut s = SimState::at_rest(Vector3::zeros(), 0.0);
    s.angular_velocity = Vector3::new(0.1, 5.0, 0.2);
    s.attitude = UnitQuaternion::from_euler_angles(0.2, 0.1, -0.3);
    let mut sim = Simulator::new(&p, SimConfig::default(), s).unwrap();
    let momentum = |s: &SimState| {
        s.attitude
            .transform_vector(&j.component_mul(&s.angular_velocity))
    };
    let energy = |s: &SimState| {
        0.5 * s
            .angular_velocity
            .dot(&j.component_mul(&s.angular_velocity))
    };
    let l0 = momentum(sim.state());
    let e0 = energy(sim.state());
    let mut max_wx: f64 = 0.0;
    for _ in 0..10_000 {
        sim.step(&OFF).unwrap();
        let s = sim.state();
        assert!((s.attitude.quaternion().norm() - 1.0).abs() < 1e-14);
        max_wx = max_wx.max(s.angular_velocity.x.abs());
    }
    let s = sim.state();
    assert!(
        (momentum(s) - l0).norm() < 1e-8 * l0.norm(),
        "{:?} vs {:?}",
        momentum(s),
        l0
    );
    assert!((energy(s) - e0).abs() < 1e-8 * e0);
    // The intermediate-axis instability really flipped energy between axes.
    assert!(max_wx > 1.0, "max |w_x| {max_wx}");
}

#[test]
fn axisymmetric_torque_free_precession_matches_closed_form() {
    // Ixx = Iyy: omega_z constant and (omega_x, omega_y) rotates at
    // Omega = (Izz - Ixx) / Ixx * omega_z in the body frame.
    let mut p = no_aero();
    p.inertia_kg_m2 = [1.0e-4, 1.0e-4, 0.6e-4];
    let w0 = Vector3::new(1.0, 0.0, 3.0);
    let mut s = SimState::at_rest(Vector3::zeros(), 0.0);
    s.angular_velocity = w0;
    let mut sim = Simulator::new(&p, SimConfig::default(), s).unwrap();
    sim.run_until(5.0, &OFF).unwrap();
    let t = sim.time_s();
    let omega = (0.6e-4 - 1.0e-4) / 1.0e-4 * w0.z;
    // d/dt (wx, wy) = Omega (-wy, wx)  =>  rotation by Omega t.
    let expected = Vector3::new((omega * t).cos(), (omega * t).sin(), 3.0);
    assert!((sim.state().angular_velocity - expected).norm() < 1e-9);
}

#[test]
fn quaternion_stays_unit_in_aggressive_full_model_flight() {
    let p = VehicleParams::default();
    let trim = trim_hover(&p, Vector3::zeros(), 0.0);
    let mut sim = Simulator::new(&p, SimConfig::default(), trim.state).unwrap();
    for k in 0..5000u32 {
        let t = f64::from(k) * 1e-3;
        let cmd = ActuatorCommand::new(
            11.0 + 4.0 * (3.0 * t).sin(),
            0.7 * (5.0 * t).sin(),
            0.5 * (7.0 * t).cos(),
        );
        sim.step(&cmd).unwrap();
        assert!((sim.state().attitude.quaternion().norm() - 1.0).abs() < 1e-14);
    }
}

#[test]
fn actuator_step_responses_match_time_constants_and_saturate() {
    let p = VehicleParams::default();
    let mut s = SimState::at_rest(Vector3::zeros(), p.flap_frequency_min_hz);
    s.rudder_rad = 0.0;
    s.elevator_rad = 0.0;
    let mut sim = Simulator::new(&p, SimConfig::default(), s).unwrap();
    // Beyond the limits: saturates at 15 Hz, +0.7 rad, -0.5 rad.
    let cmd = ActuatorCommand::new(40.0, 3.0, -2.0);
    let f0 = p.flap_frequency_min_hz;
    for _ in 0..200 {
        sim.step(&cmd).unwrap();
        let t = sim.time_s();
        let st = sim.state();
        let f = 15.0 + (f0 - 15.0) * (-t / p.flap_time_constant_s).exp();
        let r = 0.7 * (1.0 - (-t / p.rudder_time_constant_s).exp());
        let e = -0.5 * (1.0 - (-t / p.elevator_time_constant_s).exp());
        assert!((st.flap_hz - f).abs() < 1e-12, "t={t}");
        assert!((st.rudder_rad - r).abs() < 1e-12);
        assert!((st.elevator_rad - e).abs() < 1e-12);
    }
    assert_eq!(*sim.held_command(), ActuatorCommand::new(15.0, 0.7, -0.5));
    // 63.2 % of the step after one time constant (rudder: 40 ms).
    let mut sim = Simulator::new(&p, SimConfig::default(), s).unwrap();
    sim.run_until(p.rudder_time_constant_s, &cmd).unwrap();
    let frac = sim.state().rudder_rad / 0.7;
    assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{frac}");
}

#[test]
fn ideal_actuators_follow_the_saturated_command_instantly() {
    let p = VehicleParams::default();
    let config = SimConfig {
        model: ModelOptions::FLATNESS_REFERENCE,
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(&p, config, SimState::at_rest(Vector3::zeros(), 11.0)).unwrap();
    sim.step(&ActuatorCommand::new(12.0, -1.0, 0.2)).unwrap();
    let s = sim.state();
    assert_eq!((s.flap_hz, s.rudder_rad, s.elevator_rad), (12.0, -0.7, 0.2));
}

#[test]
fn steady_flight_trims_are_equilibria() {
    let p = VehicleParams::default();
    let cases = [
        (
            DragModel::Body,
            Vector3::new(0.8, 0.0, 0.0),
            Vector3::zeros(),
        ),
        (
            DragModel::Body,
            Vector3::new(-0.3, 0.5, 0.2),
            Vector3::zeros(),
        ),
        (
            DragModel::Body,
            Vector3::new(0.4, 0.0, 0.0),
            Vector3::new(0.3, -0.5, 0.0),
        ),
        (
            DragModel::Vertical,
            Vector3::new(0.2, 0.6, -0.3),
            Vector3::zeros(),
        ),
        (
            DragModel::Body,
            Vector3::new(0.0, 0.0, 0.5),
            Vector3::zeros(),
        ),
    ];
    for (drag, v, w) in cases {
        let trim = trim_steady_flight(&p, drag, Vector3::new(0.0, 0.0, 1.0), v, w).unwrap();
        assert!(trim.command.within_limits(&p), "{trim:?}");
        let config = SimConfig {
            model: ModelOptions {
                drag,
                ..ModelOptions::FULL
            },
            wind: fwav::sim::WindConfig {
                steady_m_per_s: w,
                ..Default::default()
            },
            ..SimConfig::default()
        };
        let mut sim = Simulator::new(&p, config, trim.state).unwrap();
        sim.run_until(2.0, &trim.command).unwrap();
        let s = sim.state();
        let expected = trim.state.position + v * sim.time_s();
        assert!(
            (s.position - expected).norm() < 1e-8,
            "{drag:?} {v:?}: {:?}",
            s.position - expected
        );
        assert!((s.velocity - v).norm() < 1e-9);
        assert!(s.angular_velocity.norm() < 1e-9);
    }
    // 0.8 m/s forward needs about 5 deg of tilt with the default drag (docs).
    let trim = trim_steady_flight(
        &p,
        DragModel::Body,
        Vector3::zeros(),
        Vector3::new(0.8, 0.0, 0.0),
        Vector3::zeros(),
    )
    .unwrap();
    let tilt = trim.state.reduced_attitude().z.acos().to_degrees();
    assert!((4.5..5.5).contains(&tilt), "{tilt} deg");
    assert!(
        trim.state.reduced_attitude().x < 0.0,
        "pitched forward: Gamma_x < 0"
    );
}

#[test]
fn bad_inputs_are_rejected_with_field_names() {
    let p = VehicleParams::default();
    let s = SimState::at_rest(Vector3::zeros(), 11.0);
    let mut bad = p.clone();
    bad.mass_kg = f64::NAN;
    assert_eq!(
        Simulator::new(&bad, SimConfig::default(), s)
            .unwrap_err()
            .field,
        "vehicle.mass_kg"
    );
    let cfg = SimConfig {
        dt_s: 0.0,
        ..SimConfig::default()
    };
    assert_eq!(Simulator::new(&p, cfg, s).unwrap_err().field, "dt_s");
    let cfg = SimConfig {
        parameter_mismatch: 0.95,
        ..SimConfig::default()
    };
    assert_eq!(
        Simulator::new(&p, cfg, s).unwrap_err().field,
        "parameter_mismatch"
    );
    let mut cfg = SimConfig::default();
    cfg.wind.steady_m_per_s.y = f64::INFINITY;
    assert_eq!(
        Simulator::new(&p, cfg, s).unwrap_err().field,
        "wind.steady_m_per_s.y"
    );
    let mut bs = s;
    bs.velocity.z = f64::NAN;
    assert_eq!(
        Simulator::new(&p, SimConfig::default(), bs)
            .unwrap_err()
            .field,
        "initial_state.velocity.z"
    );

    let mut sim = Simulator::new(&p, SimConfig::default(), s).unwrap();
    let before = *sim.state();
    let e = sim
        .step(&ActuatorCommand::new(11.0, f64::NAN, 0.0))
        .unwrap_err();
    assert!(matches!(
        e,
        SimError::NonFiniteCommand {
            field: "rudder_rad",
            ..
        }
    ));
    assert_eq!(*sim.state(), before);
    assert_eq!(sim.steps(), 0);
}

#[test]
fn rk4_converges_at_fourth_order_on_the_full_model() {
    // Manoeuvring flight (constant off-trim command through the actuator
    // lags, so the inputs are smooth in time). The model is only piecewise
    // smooth where a body velocity component changes sign (u |u| drag has a
    // second-derivative jump at 0; the tail term switches with sgn(u_z)),
    // which would cap the observed order near 3: the sideslip u_y does
    // oscillate through 0 here, so the lateral drag and the velocity-induced
    // tail term are off; u_x and u_z keep their sign.
    let mut p = VehicleParams {
        tail_velocity_torque_n_m_s2_per_m2_rad: [0.0; 3],
        ..VehicleParams::default()
    };
    p.body_drag_n_s2_per_m2[1] = 0.0;
    let trim = trim_steady_flight(
        &p,
        DragModel::Body,
        Vector3::zeros(),
        Vector3::new(0.5, 0.0, 0.0),
        Vector3::zeros(),
    )
    .unwrap();
    let cmd = ActuatorCommand::new(12.0, 0.1, -0.1);
    let final_state = |dt: f64| {
        let cfg = SimConfig {
            dt_s: dt,
            ..SimConfig::default()
        };
        let mut sim = Simulator::new(&p, cfg, trim.state).unwrap();
        sim.run_until(0.8, &cmd).unwrap();
        assert!((sim.time_s() - 0.8).abs() < 1e-12);
        *sim.state()
    };
    let reference = final_state(1.25e-4);
    let err = |s: &SimState| {
        (s.position - reference.position).norm()
            + (s.velocity - reference.velocity).norm()
            + (s.angular_velocity - reference.angular_velocity).norm() * 0.1
            + s.attitude.angle_to(&reference.attitude)
    };
    let e4 = err(&final_state(4e-3));
    let e2 = err(&final_state(2e-3));
    let e1 = err(&final_state(1e-3));
    eprintln!("RK4 errors at 4, 2, 1 ms: {e4:e}, {e2:e}, {e1:e}");
    // The manoeuvre is real: it turned and rolled.
    assert!(reference.angular_velocity.norm() > 0.5);
    for (coarse, fine) in [(e4, e2), (e2, e1)] {
        let ratio = coarse / fine;
        assert!(
            (12.0..20.0).contains(&ratio),
            "error ratio {ratio} ({e4:e}, {e2:e}, {e1:e})"
        );
    }
    assert!(e1 < 1e-9, "{e1:e}");
}
