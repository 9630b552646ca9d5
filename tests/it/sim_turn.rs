//! Yaw behaviour of the full model: a bank (rudder) produces a turn through the
//! wind-vane effect (paper Fig. Rotate), and the wind vane turns the nose into
//! the air-relative velocity.

use fwav::sim::{ActuatorCommand, DragModel, SimConfig, Simulator, WindConfig, trim_steady_flight};
use fwav::vehicle::{VehicleParams, wrap_angle};
use nalgebra::{UnitQuaternion, Vector3};

#[derive(Debug)]
struct Turn {
    /// Final heading of the ground velocity, rad.
    velocity_heading: f64,
    /// Final heading of the body (vertical frame), rad.
    body_heading: f64,
    /// Final sideslip atan2(u_y, u_x), rad.
    sideslip: f64,
    /// Largest |Gamma_y| during the flight.
    max_gamma_y: f64,
    /// Final Gamma_y.
    final_gamma_y: f64,
    /// Heading of the body at the end of the rudder pulse, rad.
    body_heading_after_pulse: f64,
    /// Largest |rho| of the roll rate during the pulse and the largest |yaw rate| after it.
    max_roll_rate_in_pulse: f64,
    max_yaw_rate_in_pulse: f64,
}

/// Straight trimmed flight at 0.5 m/s along +x, a rudder pulse, then neutral.
fn fly_rudder_pulse(params: &VehicleParams, rudder: f64, pulse_s: f64, total_s: f64) -> Turn {
    let v0 = Vector3::new(0.5, 0.0, 0.0);
    let trim = trim_steady_flight(
        params,
        DragModel::Body,
        Vector3::new(0.0, 0.0, 2.0),
        v0,
        Vector3::zeros(),
    )
    .unwrap();
    let mut sim = Simulator::new(params, SimConfig::default(), trim.state).unwrap();
    let pulse = ActuatorCommand {
        rudder_rad: rudder,
        ..trim.command
    };
    let mut t = Turn {
        velocity_heading: 0.0,
        body_heading: 0.0,
        sideslip: 0.0,
        max_gamma_y: 0.0,
        final_gamma_y: 0.0,
        body_heading_after_pulse: 0.0,
        max_roll_rate_in_pulse: 0.0,
        max_yaw_rate_in_pulse: 0.0,
    };
    let steps = (total_s / sim.dt_s()).round() as u64;
    let pulse_steps = (pulse_s / sim.dt_s()).round() as u64;
    for k in 0..steps {
        let cmd = if k < pulse_steps { pulse } else { trim.command };
        sim.step(&cmd).unwrap();
        let s = sim.state();
        t.max_gamma_y = t.max_gamma_y.max(s.reduced_attitude().y.abs());
        if k < pulse_steps {
            t.max_roll_rate_in_pulse = t.max_roll_rate_in_pulse.max(s.angular_velocity.x.abs());
            t.max_yaw_rate_in_pulse = t.max_yaw_rate_in_pulse.max(s.angular_velocity.z.abs());
        }
        if k + 1 == pulse_steps {
            t.body_heading_after_pulse = s.heading();
        }
    }
    let s = sim.state();
    let u = s.body_velocity();
    t.velocity_heading = s.velocity.y.atan2(s.velocity.x);
    t.body_heading = s.heading();
    t.sideslip = u.y.atan2(u.x);
    t.final_gamma_y = s.reduced_attitude().y;
    t
}

#[test]
fn rudder_bank_turns_the_vehicle_through_the_wind_vane() {
    let p = VehicleParams::default();
    // Negative rudder: positive roll torque (right wing down, Gamma_y > 0).
    let turn = fly_rudder_pulse(&p, -0.1, 0.2, 2.0);

    // Phase 2: roll dominates while the rudder is deflected.
    assert!(
        turn.max_roll_rate_in_pulse > 1.5 * turn.max_yaw_rate_in_pulse,
        "{turn:?}"
    );
    assert!(turn.body_heading_after_pulse.abs() < 0.05, "{turn:?}");
    // The bank turned the velocity to the right (clockwise seen from above).
    assert!(turn.velocity_heading < -0.8, "{turn:?}");
    // Phase 3: the wind vane turned the body after the velocity: small
    // sideslip and the body heading close to the velocity heading.
    assert!(turn.sideslip.abs() < 0.15, "{turn:?}");
    assert!(
        wrap_angle(turn.body_heading - turn.velocity_heading).abs() < 0.15,
        "{turn:?}"
    );
    // Phase 4: the body y axis came back toward the horizontal plane.
    assert!(turn.max_gamma_y > 0.15, "{turn:?}");
    assert!(
        turn.final_gamma_y.abs() < 0.4 * turn.max_gamma_y,
        "{turn:?}"
    );
}

#[test]
fn without_the_wind_vane_the_vehicle_slides_instead_of_turning() {
    let p = VehicleParams {
        wind_vane_n_m_s2_per_m2_rad: 0.0,
        ..VehicleParams::default()
    };
    let turn = fly_rudder_pulse(&p, -0.1, 0.2, 2.0);
    // The velocity still swings right (sideways thrust) ...
    assert!(turn.velocity_heading < -0.8, "{turn:?}");
    // ... but the body barely yaws (only the small direct rudder yaw torque),
    // so the sideslip stays large and the bank stays.
    assert!(
        turn.body_heading.abs() < 0.2 * turn.velocity_heading.abs(),
        "{turn:?}"
    );
    assert!(turn.sideslip < -0.8, "{turn:?}");
    assert!(turn.final_gamma_y > 0.2, "{turn:?}");
}

#[test]
fn turn_is_mirror_symmetric() {
    let p = VehicleParams::default();
    let right = fly_rudder_pulse(&p, -0.1, 0.2, 1.5);
    let left = fly_rudder_pulse(&p, 0.1, 0.2, 1.5);
    assert!((right.velocity_heading + left.velocity_heading).abs() < 1e-9);
    assert!((right.body_heading + left.body_heading).abs() < 1e-9);
    assert!((right.final_gamma_y + left.final_gamma_y).abs() < 1e-9);
}

#[test]
fn wind_vane_turns_the_nose_into_the_wind() {
    // Hovering trim in a 1 m/s wind blowing toward -y (from +y): the trim
    // faces the wind (heading +pi/2) and tilts into it to hold position.
    let p = VehicleParams::default();
    let wind = Vector3::new(0.0, -1.0, 0.0);
    let trim = trim_steady_flight(
        &p,
        DragModel::Body,
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::zeros(),
        wind,
    )
    .unwrap();
    assert!((trim.state.heading() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    let config = SimConfig {
        wind: WindConfig {
            steady_m_per_s: wind,
            ..WindConfig::default()
        },
        ..SimConfig::default()
    };
    // The trim is an equilibrium in that wind.
    let mut sim = Simulator::new(&p, config, trim.state).unwrap();
    sim.run_until(2.0, &trim.command).unwrap();
    assert!((sim.state().position - trim.state.position).norm() < 1e-9);

    // Yawed 0.3 rad away from the wind (about inertial z), the vehicle turns back.
    let mut s = trim.state;
    s.attitude = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3) * s.attitude;
    let mut sim = Simulator::new(&p, config, s).unwrap();
    let mut min_err = f64::INFINITY;
    for _ in 0..1000 {
        sim.step(&trim.command).unwrap();
        let err = wrap_angle(sim.state().heading() - std::f64::consts::FRAC_PI_2);
        min_err = min_err.min(err.abs());
    }
    // Within 1 s the heading error fell well below its initial 0.3 rad.
    assert!(min_err < 0.1, "closest approach {min_err}");
}
