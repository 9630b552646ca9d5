//! The vehicle parameter set and its defaults.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Every physical parameter of the FWAV model (SI units, body axes as in the
/// crate docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Mass m, kg.
    pub mass_kg: f64,
    /// Gravitational acceleration g, m/s^2.
    pub gravity_mps2: f64,
    /// Diagonal of the inertia matrix J, kg m^2.
    pub inertia_kgm2: [f64; 3],
    /// Thrust coefficient k_tf: thrust = k_tf f_flap^2 (N / Hz^2) along body z.
    pub thrust_coefficient_n_per_hz2: f64,
    /// Body-frame sign-quadratic drag (k_d,x, k_d,y, k_d,z), N / (m/s)^2.
    pub body_drag_n_per_mps2: [f64; 3],
    /// Vertical-frame drag (V k_d,x, V k_d,y, V k_d,z), N / (m/s)^2.
    pub vertical_drag_n_per_mps2: [f64; 3],
    /// Velocity-induced tail torque (k_tau,x, k_tau,y, k_tau,z), N m / ((m/s)^2 rad).
    pub tail_velocity_torque_nm_per_mps2_rad: [f64; 3],
    /// Flapping-induced tail torque (k_flap,x, k_flap,y, k_flap,z), N m / (Hz^2 rad).
    pub tail_flap_torque_nm_per_hz2_rad: [f64; 3],
    /// Wind-vane yaw torque coefficient, N m / ((m/s)^2 rad).
    pub wind_vane_nm_per_mps2_rad: f64,
    /// Aerodynamic body-rate damping, N m / (rad/s), per body axis.
    pub rate_damping_nm_per_radps: [f64; 3],
    /// Flapping-frequency actuator time constant, s.
    pub flap_time_constant_s: f64,
    /// Rudder servo time constant, s.
    pub rudder_time_constant_s: f64,
    /// Elevator servo time constant, s.
    pub elevator_time_constant_s: f64,
    /// Lowest flapping frequency, Hz.
    pub flap_frequency_min_hz: f64,
    /// Highest flapping frequency, Hz.
    pub flap_frequency_max_hz: f64,
    /// Rudder limit (+-), rad.
    pub rudder_max_rad: f64,
    /// Elevator limit (+-), rad.
    pub elevator_max_rad: f64,
}

impl Default for VehicleParams {
    /// Provisional defaults (the vehicle issue documents and refines them).
    fn default() -> Self {
        let mass = 0.029;
        let g = 9.8;
        let hover_hz: f64 = 11.0;
        Self {
            mass_kg: mass,
            gravity_mps2: g,
            inertia_kgm2: [2.0e-5, 2.0e-5, 1.0e-5],
            thrust_coefficient_n_per_hz2: mass * g / (hover_hz * hover_hz),
            body_drag_n_per_mps2: [0.05, 0.08, 0.05],
            vertical_drag_n_per_mps2: [0.05, 0.08, 0.05],
            tail_velocity_torque_nm_per_mps2_rad: [1.0e-4, 1.0e-4, 2.0e-5],
            tail_flap_torque_nm_per_hz2_rad: [1.0e-6, 1.0e-6, 2.0e-7],
            wind_vane_nm_per_mps2_rad: 1.0e-4,
            rate_damping_nm_per_radps: [1.0e-4, 1.0e-4, 1.0e-4],
            flap_time_constant_s: 0.05,
            rudder_time_constant_s: 0.03,
            elevator_time_constant_s: 0.03,
            flap_frequency_min_hz: 7.0,
            flap_frequency_max_hz: 15.0,
            rudder_max_rad: 0.7,
            elevator_max_rad: 0.5,
        }
    }
}

impl VehicleParams {
    /// Checks every value (finite; positive where physical; ranges ordered).
    /// Field paths are the proto `VehicleParameters` names.
    pub fn validate(&self) -> Result<(), crate::error::InvalidInput> {
        use crate::error::{InvalidInput, require_non_negative, require_positive};
        require_positive("mass_kg", self.mass_kg)?;
        require_positive("gravity_mps2", self.gravity_mps2)?;
        for (i, v) in self.inertia_kgm2.iter().enumerate() {
            require_positive(&format!("inertia_kgm2.{}", ["x", "y", "z"][i]), *v)?;
        }
        require_positive(
            "thrust_coefficient_n_per_hz2",
            self.thrust_coefficient_n_per_hz2,
        )?;
        require_positive("flap_time_constant_s", self.flap_time_constant_s)?;
        require_positive("rudder_time_constant_s", self.rudder_time_constant_s)?;
        require_positive("elevator_time_constant_s", self.elevator_time_constant_s)?;
        require_non_negative("flap_frequency_min_hz", self.flap_frequency_min_hz)?;
        require_positive("flap_frequency_max_hz", self.flap_frequency_max_hz)?;
        if self.flap_frequency_min_hz >= self.flap_frequency_max_hz {
            return Err(InvalidInput::new(
                "flap_frequency_min_hz",
                "must be below flap_frequency_max_hz",
            ));
        }
        require_positive("rudder_max_rad", self.rudder_max_rad)?;
        require_positive("elevator_max_rad", self.elevator_max_rad)?;
        Ok(())
    }

    /// Diagonal inertia as a vector, kg m^2.
    pub fn inertia(&self) -> Vector3<f64> {
        Vector3::from(self.inertia_kgm2)
    }

    /// Flapping frequency that balances gravity with the body z axis up, Hz.
    pub fn hover_frequency_hz(&self) -> f64 {
        (self.mass_kg * self.gravity_mps2 / self.thrust_coefficient_n_per_hz2).sqrt()
    }
}
