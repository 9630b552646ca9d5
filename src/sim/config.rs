//! Simulator configuration: integration step, model options, control-rate
//! hold, wind and gusts, parameter mismatch, seed.

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::error::{InvalidInput, require_finite, require_non_negative, require_positive};
use crate::vehicle::VehicleParams;

/// Which drag law acts on the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DragModel {
    /// Eq. (v-vs-drag): `-k_d,i sgn(u_i) u_i^2` on the air-relative velocity
    /// in the **body** frame (`body_drag_n_s2_per_m2`). The full model.
    #[default]
    Body,
    /// The paper's vertical-frame drag: `-V k_d,i sgn(v_i) v_i^2` on the
    /// air-relative velocity in the **vertical** frame (inertial rotated by
    /// the attitude's heading, [`crate::vehicle::heading_of_attitude`]),
    /// with `vertical_drag_n_s2_per_m2`. The model the flatness map assumes.
    Vertical,
}

/// Which terms of the model are active. [`ModelOptions::FULL`] is the
/// default; [`ModelOptions::FLATNESS_REFERENCE`] is the simplified model the
/// flatness map assumes (for open-loop consistency checks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelOptions {
    /// Drag law.
    pub drag: DragModel,
    /// Wind-vane (weathercock) yaw torque on.
    pub wind_vane: bool,
    /// Aerodynamic rate damping on.
    pub rate_damping: bool,
    /// First-order actuator dynamics on. Off: the actuators take the
    /// (saturated, held) command instantly.
    pub actuator_dynamics: bool,
}

impl ModelOptions {
    /// The full model: body drag, wind vane, rate damping, actuator lags.
    pub const FULL: Self = Self {
        drag: DragModel::Body,
        wind_vane: true,
        rate_damping: true,
        actuator_dynamics: true,
    };

    /// The model of the flatness map: vertical-frame drag and ideal
    /// actuators (the flatness inputs are actuator *positions*), with the
    /// wind vane and the rate damping kept (they act about body z only, and
    /// damping is part of the torque balance the map inverts).
    pub const FLATNESS_REFERENCE: Self = Self {
        drag: DragModel::Vertical,
        wind_vane: true,
        rate_damping: true,
        actuator_dynamics: false,
    };
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self::FULL
    }
}

/// Steady wind plus first-order Gauss-Markov gusts (inertial frame).
///
/// Each gust axis `g` is an Ornstein-Uhlenbeck process with stationary
/// standard deviation `gust_std_m_per_s` and correlation time
/// `gust_time_constant_s`, sampled exactly at the integration step:
/// `g[k+1] = a g[k] + gust_std_m_per_s sqrt(1 - a^2) n[k]`, `a = exp(-dt/T)`,
/// `n ~ N(0, 1)`; the initial gust is drawn from the stationary law. The wind
/// is held constant over each integration step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindConfig {
    /// Steady wind, m/s, inertial.
    pub steady_m_per_s: Vector3<f64>,
    /// Gust standard deviation per axis, m/s; >= 0 (0: no gusts).
    pub gust_std_m_per_s: f64,
    /// Gust correlation time, s; > 0.
    pub gust_time_constant_s: f64,
    /// Whether the vertical axis gusts too (default `true`).
    pub vertical_gusts: bool,
}

impl Default for WindConfig {
    fn default() -> Self {
        Self {
            steady_m_per_s: Vector3::zeros(),
            gust_std_m_per_s: 0.0,
            gust_time_constant_s: 1.0,
            vertical_gusts: true,
        }
    }
}

/// Simulator configuration. `Default` is the full model at 1 kHz with no
/// disturbances, commands latched every step, seed 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Fixed RK4 step, s; in (0, 0.1]. Default 1e-3.
    pub dt_s: f64,
    /// Model options.
    pub model: ModelOptions,
    /// Control period for the zero-order hold of commands, s: a command
    /// passed to [`super::Simulator::step`] is latched only at multiples of
    /// this period (rounded to whole steps, at least one); `None` latches
    /// every step.
    pub control_period_s: Option<f64>,
    /// Wind and gusts.
    pub wind: WindConfig,
    /// Relative parameter mismatch in [0, 0.9]: the simulated vehicle's
    /// coefficients are the given ones scaled by `1 +- mismatch`, signs drawn
    /// from the seed (see [`mismatched_params`]). Default 0.
    pub parameter_mismatch: f64,
    /// Seed of every random draw of the simulator (gusts, mismatch signs).
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt_s: 1e-3,
            model: ModelOptions::FULL,
            control_period_s: None,
            wind: WindConfig::default(),
            parameter_mismatch: 0.0,
            seed: 0,
        }
    }
}

impl SimConfig {
    /// Checks every field (paths: `dt_s`, `control_period_s`,
    /// `wind.steady_m_per_s.x`, `wind.gust_std_m_per_s`, `wind.gust_time_constant_s`,
    /// `parameter_mismatch`).
    pub fn validate(&self) -> Result<(), InvalidInput> {
        require_positive("dt_s", self.dt_s)?;
        if self.dt_s > 0.1 {
            return Err(InvalidInput::new(
                "dt_s",
                format!("must be <= 0.1 s, got {}", self.dt_s),
            ));
        }
        if let Some(p) = self.control_period_s {
            require_positive("control_period_s", p)?;
        }
        for (axis, v) in ["x", "y", "z"].iter().zip(self.wind.steady_m_per_s.iter()) {
            require_finite(&format!("wind.steady_m_per_s.{axis}"), *v)?;
        }
        require_non_negative("wind.gust_std_m_per_s", self.wind.gust_std_m_per_s)?;
        require_positive("wind.gust_time_constant_s", self.wind.gust_time_constant_s)?;
        require_non_negative("parameter_mismatch", self.parameter_mismatch)?;
        if self.parameter_mismatch > 0.9 {
            return Err(InvalidInput::new(
                "parameter_mismatch",
                format!("must be in [0, 0.9], got {}", self.parameter_mismatch),
            ));
        }
        Ok(())
    }

    /// Number of integration steps per control period (>= 1).
    pub fn steps_per_control(&self) -> u64 {
        match self.control_period_s {
            None => 1,
            Some(p) => ((p / self.dt_s).round() as u64).max(1),
        }
    }
}

/// The simulated vehicle for a relative mismatch: every aerodynamic and
/// inertial coefficient of `nominal` scaled by `1 + s relative`, one random
/// sign `s = +-1` per scalar (vector components independently), drawn from
/// `rng`. Scaled: inertia, k_tf, body and vertical drag, both tail-torque
/// vectors, wind vane, rate damping, the three time constants. Kept: mass
/// and gravity (measured, not identified) and the actuator ranges (known
/// to the controller). Draw order is the field order above, x, y, z.
pub fn mismatched_params(
    nominal: &VehicleParams,
    relative: f64,
    rng: &mut ChaCha8Rng,
) -> VehicleParams {
    let mut p = nominal.clone();
    let mut scale = |x: &mut f64| {
        let s = if rng.random::<bool>() { 1.0 } else { -1.0 };
        *x *= 1.0 + s * relative;
    };
    p.inertia_kg_m2.iter_mut().for_each(&mut scale);
    scale(&mut p.thrust_coefficient_n_per_hz2);
    p.body_drag_n_s2_per_m2.iter_mut().for_each(&mut scale);
    p.vertical_drag_n_s2_per_m2.iter_mut().for_each(&mut scale);
    p.tail_velocity_torque_n_m_s2_per_m2_rad
        .iter_mut()
        .for_each(&mut scale);
    p.tail_flap_torque_n_m_per_hz2_rad
        .iter_mut()
        .for_each(&mut scale);
    scale(&mut p.wind_vane_n_m_s2_per_m2_rad);
    p.rate_damping_n_m_s_per_rad.iter_mut().for_each(&mut scale);
    scale(&mut p.flap_time_constant_s);
    scale(&mut p.rudder_time_constant_s);
    scale(&mut p.elevator_time_constant_s);
    p
}
