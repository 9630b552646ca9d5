//! Simulator state, actuator commands and trim (equilibrium) inputs.

use nalgebra::{UnitQuaternion, Vector3};

use crate::error::{InvalidInput, require_finite};
use crate::vehicle::VehicleParams;

use super::config::DragModel;

/// The full simulator state (the paper's 16-dimensional state).
///
/// Frames as in the crate docs: `position` and `velocity` inertial (z up);
/// `attitude` body -> inertial; `angular_velocity` in the body frame. The
/// actuator entries are the *actual* actuator positions (the outputs of the
/// first-order actuator models), not the commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimState {
    /// Position of the centre of mass, m, inertial.
    pub position: Vector3<f64>,
    /// Velocity (ground-relative), m/s, inertial.
    pub velocity: Vector3<f64>,
    /// Attitude, body -> inertial (Hamilton, scalar first).
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity, rad/s, body frame.
    pub angular_velocity: Vector3<f64>,
    /// Flapping frequency f_flap, Hz.
    pub flap_hz: f64,
    /// Rudder deflection theta_rud, rad.
    pub rudder_rad: f64,
    /// Elevator deflection theta_ele, rad.
    pub elevator_rad: f64,
}

impl SimState {
    /// At rest at `position`, level (body z up, heading 0), actuators at
    /// `flap_hz` and neutral surfaces.
    pub fn at_rest(position: Vector3<f64>, flap_hz: f64) -> Self {
        Self {
            position,
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            angular_velocity: Vector3::zeros(),
            flap_hz,
            rudder_rad: 0.0,
            elevator_rad: 0.0,
        }
    }

    /// Reduced attitude `Gamma = R^T e3` (inertial up seen in the body frame).
    pub fn reduced_attitude(&self) -> Vector3<f64> {
        crate::vehicle::reduced_attitude(&self.attitude)
    }

    /// Heading `psi` of the vertical frame (`R = R_z(psi) R(q_e)`), rad.
    pub fn heading(&self) -> f64 {
        crate::vehicle::heading_of_attitude(&self.attitude)
    }

    /// Velocity in the body frame, m/s (ground-relative; subtract the wind
    /// first for the air-relative value).
    pub fn body_velocity(&self) -> Vector3<f64> {
        self.attitude.inverse_transform_vector(&self.velocity)
    }

    /// Checks that every entry is finite and the attitude is unit (to 1e-6),
    /// naming the field relative to the state: `position.x`, `attitude`,
    /// `flap_hz`, ... ([`super::Simulator::new`] prefixes `initial_state.`).
    pub fn validate(&self) -> Result<(), InvalidInput> {
        let vecs = [
            ("position", &self.position),
            ("velocity", &self.velocity),
            ("angular_velocity", &self.angular_velocity),
        ];
        for (name, v) in vecs {
            for (axis, value) in ["x", "y", "z"].iter().zip(v.iter()) {
                require_finite(&format!("{name}.{axis}"), *value)?;
            }
        }
        let q = self.attitude.quaternion();
        if !(q.w.is_finite() && q.i.is_finite() && q.j.is_finite() && q.k.is_finite()) {
            return Err(InvalidInput::new("attitude", "must be finite"));
        }
        if (q.norm() - 1.0).abs() > 1e-6 {
            return Err(InvalidInput::new(
                "attitude",
                format!("must be a unit quaternion, norm {}", q.norm()),
            ));
        }
        require_finite("flap_hz", self.flap_hz)?;
        require_finite("rudder_rad", self.rudder_rad)?;
        require_finite("elevator_rad", self.elevator_rad)?;
        Ok(())
    }
}

/// Commanded actuator inputs (`f_flap,c`, `theta_rud,c`, `theta_ele,c` of
/// eqs. firstflap, thetarud, thetaele). The simulator saturates them to the
/// vehicle's ranges before they drive the actuator models.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorCommand {
    /// Commanded flapping frequency, Hz.
    pub flap_hz: f64,
    /// Commanded rudder deflection, rad.
    pub rudder_rad: f64,
    /// Commanded elevator deflection, rad.
    pub elevator_rad: f64,
}

impl ActuatorCommand {
    /// A command.
    pub fn new(flap_hz: f64, rudder_rad: f64, elevator_rad: f64) -> Self {
        Self {
            flap_hz,
            rudder_rad,
            elevator_rad,
        }
    }

    /// The command saturated to the ranges of `params`.
    pub fn saturated(&self, params: &VehicleParams) -> Self {
        Self {
            flap_hz: params.clamp_flap_hz(self.flap_hz),
            rudder_rad: params.clamp_rudder_rad(self.rudder_rad),
            elevator_rad: params.clamp_elevator_rad(self.elevator_rad),
        }
    }

    /// Whether every entry lies inside the ranges of `params`.
    pub fn within_limits(&self, params: &VehicleParams) -> bool {
        self.saturated(params) == *self
    }
}

/// An equilibrium: a state and the constant command that keeps it (for the
/// model with zero body rates and neutral surfaces).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trim {
    /// The equilibrium state (actuators already at the command).
    pub state: SimState,
    /// The command holding it. Not saturated: check
    /// [`ActuatorCommand::within_limits`].
    pub command: ActuatorCommand,
}

/// Hover trim in still air: at rest at `position`, body z up, heading
/// `heading_rad`, flapping at [`VehicleParams::hover_frequency_hz`], surfaces
/// neutral. An exact equilibrium of the simulator's full model (thrust equals
/// weight; no drag, tail, wind-vane or damping torque at rest).
pub fn trim_hover(params: &VehicleParams, position: Vector3<f64>, heading_rad: f64) -> Trim {
    let f = params.hover_frequency_hz();
    let mut state = SimState::at_rest(position, f);
    state.attitude = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading_rad);
    Trim {
        state,
        command: ActuatorCommand::new(f, 0.0, 0.0),
    }
}

/// Trim for straight flight at constant ground velocity `velocity` (m/s,
/// inertial) in a steady wind `wind` (m/s, inertial), with drag model `drag`.
///
/// The heading is that of the horizontal air-relative velocity `v - w` (zero
/// sideslip, so the wind-vane torque vanishes); if that is zero the heading
/// is 0. The attitude is that heading followed by a pitch `theta` about body
/// y; `theta` and the flapping frequency solve the force balance
/// `k_tf f^2 R e3 + F_drag = m g e3` (fixed-point iteration on `theta`,
/// exact in one step for the vertical-frame drag). Surfaces are neutral and
/// rates zero, so all torques vanish.
///
/// Returns `None` for non-finite input or when the iteration does not
/// converge (drag comparable to the weight). The command may lie outside the
/// actuator range (see [`ActuatorCommand::within_limits`]).
pub fn trim_steady_flight(
    params: &VehicleParams,
    drag: DragModel,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    wind: Vector3<f64>,
) -> Option<Trim> {
    let air = velocity - wind;
    if !(air.iter().all(|x| x.is_finite()) && position.iter().all(|x| x.is_finite())) {
        return None;
    }
    let horizontal = (air.x * air.x + air.y * air.y).sqrt();
    let psi = if horizontal > 0.0 {
        air.y.atan2(air.x)
    } else {
        0.0
    };
    let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi);
    // Air-relative velocity in the vertical frame: (horizontal, 0, air.z).
    let air_v = Vector3::new(horizontal, 0.0, air.z);
    let weight = params.weight_n();
    let mut theta = 0.0_f64;
    let mut converged = false;
    let mut thrust_v = Vector3::zeros();
    for _ in 0..500 {
        let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), theta);
        // Drag in the vertical frame.
        let drag_v = match drag {
            DragModel::Body => {
                let u_b = pitch.inverse_transform_vector(&air_v);
                pitch.transform_vector(&params.body_drag_force(&u_b))
            }
            DragModel::Vertical => params.vertical_drag_force(&air_v),
        };
        thrust_v = Vector3::new(0.0, 0.0, weight) - drag_v;
        let next = thrust_v.x.atan2(thrust_v.z);
        let delta = (next - theta).abs();
        theta = next;
        if delta < 1e-15 {
            converged = true;
            break;
        }
    }
    let thrust = thrust_v.norm();
    if !converged || thrust.is_nan() || thrust <= 0.0 || !thrust.is_finite() {
        return None;
    }
    let f = params.flap_frequency_for_thrust_hz(thrust);
    let attitude = yaw * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), theta);
    Some(Trim {
        state: SimState {
            position,
            velocity,
            attitude,
            angular_velocity: Vector3::zeros(),
            flap_hz: f,
            rudder_rad: 0.0,
            elevator_rad: 0.0,
        },
        command: ActuatorCommand::new(f, 0.0, 0.0),
    })
}
