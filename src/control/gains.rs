//! The controller's gain set ([`Gains`]), its presets and its validation.

use nalgebra::Vector3;

use crate::error::InvalidInput;

/// Which law computes the desired reduced-attitude component `Gamma_yd`
/// (the heading actuator, section IV-A).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GammaYLaw {
    /// The paper's robust law, eq. (gammay), with the bounds
    /// `l_Gamma_min`, `l_Gamma_max` and the rate gain `k_omega`, in the
    /// dimensionally consistent form derived from eq. (newdV2) (see the
    /// module docs of [`crate::control`]).
    Robust,
    /// The law that flew (ERRATA): `Gamma_yd = -k_psi h_psi sqrt(1 - cos d_psi)`
    /// (sign for this crate's frames), clamped to `+-gamma_y_max`.
    HeadingError,
}

/// Where the desired heading `psi_d` comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingReference {
    /// Eq. (psidd) with the drag compensation: the direction of the
    /// horizontal force demand `a_d,xy + (k_dx / m) |v_h| v_h` (held below
    /// `heading_demand_min_m_per_s2`; a small backward demand keeps the heading
    /// line). Needs the thrust to point along the heading only (the paper's
    /// `Gamma_y = 0` positional subsystem).
    ForceDemand,
    /// The direction of the desired horizontal velocity `v_d,xy` (held below
    /// `heading_speed_min_m_per_s`): where the wind vane turns the vehicle
    /// anyway; used with the lateral-acceleration term of `Gamma_yd`.
    DesiredVelocity,
}

/// Named gain sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainPreset {
    /// Section IV of the paper with this project's tuned defaults (with the
    /// disturbance observer and the hover velocity damping, see
    /// [`Gains::paper`]).
    Paper,
    /// The gains and laws that flew (ERRATA "The controller that flew
    /// differs"), with signs translated to this crate's frames.
    Flown,
}

/// Every gain and clamp of the tracking controller (section IV).
///
/// Mirrors the wire message `ControllerGains` field for field; the fields marked "not on the wire" always take the preset's value there.
///
/// Sign conventions are this crate's (see `src/lib.rs`): in particular a
/// forward acceleration along the vertical-frame `x` axis needs
/// `Gamma_x < 0` (eq. thrustx: `V F_th,x = -k_tf f^2 Gamma_x`), so the flown
/// clamp `Gamma_x in [-0.05, 0.25]` (flight-code sign) is `[-0.25, 0.05]`
/// here.
///
/// ```
/// use fwav::control::{GainPreset, Gains, GammaYLaw};
/// let g = Gains::preset(GainPreset::Flown);
/// assert_eq!(g.gamma_y_law, GammaYLaw::HeadingError);
/// assert_eq!(g.velocity_tanh_scale_per_m, 0.1);
/// assert!(g.validate().is_ok());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// Diagonal of `K_p` in `v_d = sigma_dot_r + K_p tanh(s_v e_p)`, 1/s
    /// (m/s of velocity command per unit of `tanh`); each > 0.
    pub position_gain: Vector3<f64>,
    /// Diagonal of `K_v` in `a_d = v_dot_d + K_v K_p^-1 tanh(s_a e_p) +
    /// K_v tanh(e_v)`, 1/s; each > 0.
    pub velocity_gain: Vector3<f64>,
    /// Scale `s_v` inside `tanh(s_v e_p)` of `v_d`, 1/m; > 0. Paper 1, flown 0.1.
    pub velocity_tanh_scale_per_m: f64,
    /// Scale `s_a` inside `tanh(s_a e_p)` of `a_d`, 1/m; > 0. Paper 1, flown 0.5.
    pub acceleration_tanh_scale_per_m: f64,
    /// Hysteresis threshold `delta` of eqs. (HHlaw1-2), dimensionless, in (0, 1).
    pub hysteresis_delta: f64,
    /// Heading gain `k_psi` of eq. (omegapsid), rad/s; > 0.
    pub heading_gain: f64,
    /// Heading-rate gain `k_omega` of eq. (gammay), 1/s; > 0.
    pub heading_rate_gain: f64,
    /// Lower bound `l_Gamma_min` of the heading control gain (yaw angular
    /// acceleration per unit `Gamma_y`), rad/s^2; > 0.
    pub gamma_bound_min: f64,
    /// Upper bound `l_Gamma_max`, rad/s^2; >= `gamma_bound_min`.
    pub gamma_bound_max: f64,
    /// The `Gamma_yd` law.
    pub gamma_y_law: GammaYLaw,
    /// Clamp on `|Gamma_yd|`, dimensionless, in (0, 1).
    pub gamma_y_max: f64,
    /// Lower clamp on `Gamma_xd` (most forward tilt), in (-1, 1).
    pub gamma_x_min: f64,
    /// Upper clamp on `Gamma_xd` (most backward tilt), in (-1, 1), > `gamma_x_min`.
    pub gamma_x_max: f64,
    /// Attitude gain `k_rud` of the rudder (roll) law, rad per unit
    /// reduced-attitude error; >= 0.
    pub rudder_gain: f64,
    /// Attitude gain `k_ele` of the elevator (pitch) law, rad per unit
    /// reduced-attitude error; >= 0.
    pub elevator_gain: f64,
    /// Body-rate damping `k_omega,x` of the rudder law, rad per rad/s; >= 0.
    pub rudder_rate_damping: f64,
    /// Body-rate damping `k_omega,y` of the elevator law, rad per rad/s; >= 0.
    pub elevator_rate_damping: f64,
    /// Natural frequency of the second-order command filters, rad/s; > 0.
    pub filter_natural_frequency_rad_per_s: f64,
    /// Damping ratio of the command filters; > 0.
    pub filter_damping: f64,
    /// (Not on the wire.) Integral gain on the altitude error, 1/s^3
    /// (m/s^2 of vertical acceleration command per m s of integrated
    /// error); >= 0. Stands in for the flown throttle PID's integral; 0
    /// gives the paper's pure law.
    pub altitude_integral_gain: f64,
    /// (Not on the wire.) Integral gain on the horizontal position error
    /// while tracking, 1/s^3; >= 0 (reset outside tracking).
    pub horizontal_integral_gain: f64,
    /// (Not on the wire.) Anti-windup bound on each integral's
    /// contribution, m/s^2; >= 0.
    pub altitude_integral_limit_m_per_s2: f64,
    /// (Not on the wire.) Below this horizontal force demand (per unit
    /// mass), m/s^2, the desired heading `psi_d` is held instead of
    /// recomputed (its direction is undefined at zero demand); >= 0.
    pub heading_demand_min_m_per_s2: f64,
    /// (Not on the wire.) Lead time of the acceleration feed-forward, s:
    /// the `v_d` command filter is fed the reference velocity this much
    /// ahead, so `v_dot_d` anticipates the attitude and actuator lag; >= 0
    /// (0: the paper's filter).
    pub feedforward_lead_s: f64,
    /// (Not on the wire.) Source of the desired heading.
    pub heading_reference: HeadingReference,
    /// (Not on the wire.) Below this desired horizontal speed, m/s, the
    /// desired heading is held ([`HeadingReference::DesiredVelocity`]); >= 0.
    pub heading_speed_min_m_per_s: f64,
    /// (Not on the wire.) Weight of the lateral-acceleration term of
    /// `Gamma_yd`: `-lateral_feedforward * V c_y / v_dot_cz`, the sideways
    /// thrust tilt that produces the lateral part `V c_y` of the horizontal
    /// force demand (not in the paper, whose positional subsystem takes
    /// `Gamma_y = 0`); in [0, 1]. Paper preset 1, flown 0.
    pub lateral_feedforward: f64,
    /// Bandwidth of the outer-loop disturbance observer
    /// ([`crate::control::DisturbanceObserver`]), rad/s; >= 0, 0 switches it
    /// off (the paper's law). Its estimate of the unmodelled acceleration
    /// (gusts through the drag, parameter mismatch) is subtracted from `a_d`
    /// before the force demand. Not in the paper.
    pub disturbance_observer_bandwidth_rad_per_s: f64,
    /// Per-axis bound on the disturbance estimate, m/s^2
    /// (anti-windup); >= 0.
    pub disturbance_observer_limit_m_per_s2: f64,
    /// Horizontal velocity damping of the hover modes
    /// ([`crate::control::Mode::Stabilising`], [`crate::control::Mode::Holding`]),
    /// 1/s: `a_d,xy = -hover_velocity_gain v_xy` (m/s^2 per m/s), flown by
    /// the same tilt channels as tracking; >= 0. 0 gives the paper's
    /// stabilising mode (reduced attitude `e3` and altitude only, horizontal
    /// motion free). Not in the paper.
    pub hover_velocity_gain: f64,
    /// (Not on the wire.) Position hold of [`crate::control::Mode::Holding`],
    /// rad/s; >= 0. Above 0, holding flies the tracking law (same gains,
    /// observer, lateral tilt) toward the hold point in 3-D, along a stop
    /// reference that starts with the reference velocity and acceleration of
    /// the hand-over and settles on the point as
    /// `(v t + (a + 2 w v) t^2 / 2) e^(-w t)` with this `w`; the heading law
    /// fades out as `(1 + w t) e^(-w t)` and the heading is free (see the
    /// module docs of [`crate::control`], *Position hold*). 0 gives the
    /// paper's hold: altitude only (with the hover velocity damping).
    /// Paper preset 2 (chosen in closed loop, `docs/control.md`), flown 0.
    pub hold_reference_bandwidth_rad_per_s: f64,
    /// (Not on the wire.) Weight of the pitch-rate feed-forward of the
    /// inner attitude law, in [0, 1]: the elevator's rate damping acts on
    /// `omega_y - w omega_d,y`, `omega_d = Gamma_p_dot x Gamma_p` the body
    /// rate that turns the reduced attitude along the desired one
    /// (`Gamma_p_dot` from a command filter of `Gamma_p`, the `v_d`
    /// filter's constants); the rudder's damping keeps the body rate alone.
    /// 0 gives the paper's law. Paper preset 0.2 (chosen in closed loop,
    /// `docs/control.md`, "Robust tracking"), flown 0. Not in the paper.
    pub attitude_rate_feedforward: f64,
    /// (Not on the wire.) Failsafe thrust as a fraction of the model's
    /// weight (neutral surfaces, slow descent), in [0, 1].
    pub failsafe_thrust_fraction: f64,
}

impl Default for Gains {
    /// The [`GainPreset::Paper`] preset.
    fn default() -> Self {
        Self::preset(GainPreset::Paper)
    }
}

impl Gains {
    /// The gains of a named preset.
    pub fn preset(preset: GainPreset) -> Self {
        match preset {
            GainPreset::Paper => Self::paper(),
            GainPreset::Flown => Self::flown(),
        }
    }

    /// Section IV with this project's defaults (tuned in closed loop on the
    /// simulator against issue 5's nominal and perturbed cases, see
    /// `docs/control.md`), including two departures from the paper: the
    /// outer-loop disturbance observer (12 rad/s) and the horizontal
    /// velocity damping of the hover modes (2 1/s); set
    /// `disturbance_observer_bandwidth_rad_per_s` and `hover_velocity_gain` to 0
    /// for the paper's laws.
    pub fn paper() -> Self {
        Self {
            position_gain: Vector3::new(1.5, 1.5, 4.0),
            velocity_gain: Vector3::new(10.0, 10.0, 12.0),
            velocity_tanh_scale_per_m: 1.0,
            acceleration_tanh_scale_per_m: 1.0,
            hysteresis_delta: 0.1,
            heading_gain: 0.1,
            heading_rate_gain: 0.1,
            gamma_bound_min: 20.0,
            gamma_bound_max: 40.0,
            gamma_y_law: GammaYLaw::Robust,
            gamma_y_max: 0.4,
            gamma_x_min: -0.4,
            gamma_x_max: 0.25,
            rudder_gain: 2.0,
            elevator_gain: 1.5,
            rudder_rate_damping: 0.45,
            elevator_rate_damping: 0.3,
            filter_natural_frequency_rad_per_s: 2.0 * std::f64::consts::PI * 8.0,
            filter_damping: 0.8,
            altitude_integral_gain: 8.0,
            altitude_integral_limit_m_per_s2: 3.0,
            horizontal_integral_gain: 0.0,
            heading_demand_min_m_per_s2: 0.05,
            failsafe_thrust_fraction: 0.85,
            lateral_feedforward: 1.0,
            heading_reference: HeadingReference::DesiredVelocity,
            feedforward_lead_s: 0.15,
            heading_speed_min_m_per_s: 0.05,
            disturbance_observer_bandwidth_rad_per_s: 12.0,
            disturbance_observer_limit_m_per_s2: 5.0,
            hover_velocity_gain: 2.0,
            hold_reference_bandwidth_rad_per_s: 2.0,
            attitude_rate_feedforward: 0.2,
        }
    }

    /// The gains that flew (ERRATA): `K_p = 1`, `K_v = 3`, `tanh(0.1 e_p)`
    /// in `v_d` and `tanh(0.5 e_p)` in `a_d`, `delta = 0.1`, `k_psi = 1`,
    /// the plain heading-error `Gamma_y` law clamped to `+-0.4`, `Gamma_x`
    /// clamped to `[-0.25, 0.05]` (flight-code sign `[-0.05, 0.25]`),
    /// `k_rud = k_ele = 3`, `k_omega,x = k_omega,y = 1`, filters
    /// `2 pi 8` rad/s and 0.8. The filters here give true derivatives (the
    /// flown code's were per-step increments) and the damping uses body
    /// rates (the flown code used inertial rates); the flown altitude PID is
    /// represented by the altitude integral.
    pub fn flown() -> Self {
        Self {
            position_gain: Vector3::new(1.0, 1.0, 1.0),
            velocity_gain: Vector3::new(3.0, 3.0, 3.0),
            velocity_tanh_scale_per_m: 0.1,
            acceleration_tanh_scale_per_m: 0.5,
            hysteresis_delta: 0.1,
            heading_gain: 1.0,
            gamma_y_law: GammaYLaw::HeadingError,
            gamma_y_max: 0.4,
            gamma_x_min: -0.25,
            gamma_x_max: 0.05,
            altitude_integral_gain: 2.0,
            rudder_gain: 3.0,
            elevator_gain: 3.0,
            rudder_rate_damping: 1.0,
            elevator_rate_damping: 1.0,
            lateral_feedforward: 0.0,
            heading_reference: HeadingReference::ForceDemand,
            feedforward_lead_s: 0.0,
            // not in the flown code
            disturbance_observer_bandwidth_rad_per_s: 0.0,
            hover_velocity_gain: 0.0,
            hold_reference_bandwidth_rad_per_s: 0.0,
            attitude_rate_feedforward: 0.0,
            ..Self::paper()
        }
    }

    /// Checks every field; errors name the wire field (`position_gain.x`,
    /// `hysteresis_delta`, ...).
    pub fn validate(&self) -> Result<(), InvalidInput> {
        fn positive(field: &str, v: f64) -> Result<(), InvalidInput> {
            crate::error::require_positive(field, v).map(|_| ())
        }
        fn non_negative(field: &str, v: f64) -> Result<(), InvalidInput> {
            crate::error::require_non_negative(field, v).map(|_| ())
        }
        fn open_unit(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), InvalidInput> {
            if v.is_finite() && v > lo && v < hi {
                Ok(())
            } else {
                Err(InvalidInput::new(
                    field,
                    format!("must be in ({lo}, {hi}), got {v}"),
                ))
            }
        }
        for (name, v) in [
            ("position_gain_per_s", &self.position_gain),
            ("velocity_gain_per_s", &self.velocity_gain),
        ] {
            for (axis, c) in ["x", "y", "z"].iter().zip(v.iter()) {
                positive(&format!("{name}.{axis}"), *c)?;
            }
        }
        positive("velocity_tanh_scale_per_m", self.velocity_tanh_scale_per_m)?;
        positive(
            "acceleration_tanh_scale_per_m",
            self.acceleration_tanh_scale_per_m,
        )?;
        open_unit("hysteresis_delta", self.hysteresis_delta, 0.0, 1.0)?;
        positive("heading_gain_rad_per_s", self.heading_gain)?;
        positive("heading_rate_gain_per_s", self.heading_rate_gain)?;
        positive("gamma_bound_min", self.gamma_bound_min)?;
        positive("gamma_bound_max", self.gamma_bound_max)?;
        if self.gamma_bound_max < self.gamma_bound_min {
            return Err(InvalidInput::new(
                "gamma_bound_max",
                format!(
                    "must be >= gamma_bound_min ({}), got {}",
                    self.gamma_bound_min, self.gamma_bound_max
                ),
            ));
        }
        open_unit("gamma_y_max", self.gamma_y_max, 0.0, 1.0)?;
        open_unit("gamma_x_min", self.gamma_x_min, -1.0, 1.0)?;
        open_unit("gamma_x_max", self.gamma_x_max, -1.0, 1.0)?;
        if self.gamma_x_max <= self.gamma_x_min {
            return Err(InvalidInput::new(
                "gamma_x_max",
                format!(
                    "must be > gamma_x_min ({}), got {}",
                    self.gamma_x_min, self.gamma_x_max
                ),
            ));
        }
        non_negative("rudder_gain_rad", self.rudder_gain)?;
        non_negative("elevator_gain_rad", self.elevator_gain)?;
        non_negative("rudder_rate_damping_s", self.rudder_rate_damping)?;
        non_negative("elevator_rate_damping_s", self.elevator_rate_damping)?;
        positive(
            "filter_natural_frequency_rad_per_s",
            self.filter_natural_frequency_rad_per_s,
        )?;
        positive("filter_damping_ratio", self.filter_damping)?;
        non_negative("altitude_integral_gain", self.altitude_integral_gain)?;
        non_negative("horizontal_integral_gain", self.horizontal_integral_gain)?;
        non_negative(
            "altitude_integral_limit_m_per_s2",
            self.altitude_integral_limit_m_per_s2,
        )?;
        non_negative(
            "heading_demand_min_m_per_s2",
            self.heading_demand_min_m_per_s2,
        )?;
        non_negative("heading_speed_min_m_per_s", self.heading_speed_min_m_per_s)?;
        non_negative("feedforward_lead_s", self.feedforward_lead_s)?;
        non_negative(
            "disturbance_observer_bandwidth_rad_per_s",
            self.disturbance_observer_bandwidth_rad_per_s,
        )?;
        non_negative("hover_velocity_gain_per_s", self.hover_velocity_gain)?;
        non_negative(
            "hold_reference_bandwidth_rad_per_s",
            self.hold_reference_bandwidth_rad_per_s,
        )?;
        non_negative(
            "disturbance_observer_limit_m_per_s2",
            self.disturbance_observer_limit_m_per_s2,
        )?;
        if !(self.lateral_feedforward.is_finite()
            && (0.0..=1.0).contains(&self.lateral_feedforward))
        {
            return Err(InvalidInput::new(
                "lateral_feedforward",
                format!("must be in [0, 1], got {}", self.lateral_feedforward),
            ));
        }
        if !(self.attitude_rate_feedforward.is_finite()
            && (0.0..=1.0).contains(&self.attitude_rate_feedforward))
        {
            return Err(InvalidInput::new(
                "attitude_rate_feedforward",
                format!("must be in [0, 1], got {}", self.attitude_rate_feedforward),
            ));
        }
        if !(self.failsafe_thrust_fraction.is_finite()
            && (0.0..=1.0).contains(&self.failsafe_thrust_fraction))
        {
            return Err(InvalidInput::new(
                "failsafe_thrust_fraction",
                format!("must be in [0, 1], got {}", self.failsafe_thrust_fraction),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_flown_matches_errata() {
        let p = Gains::preset(GainPreset::Paper);
        p.validate().unwrap();
        assert_eq!(p.gamma_y_law, GammaYLaw::Robust);
        assert_eq!(Gains::default(), p);
        let f = Gains::preset(GainPreset::Flown);
        f.validate().unwrap();
        assert_eq!(f.position_gain, Vector3::repeat(1.0));
        assert_eq!(f.velocity_gain, Vector3::repeat(3.0));
        assert_eq!(f.velocity_tanh_scale_per_m, 0.1);
        assert_eq!(f.acceleration_tanh_scale_per_m, 0.5);
        assert_eq!(f.hysteresis_delta, 0.1);
        assert_eq!(f.heading_gain, 1.0);
        assert_eq!(f.gamma_y_max, 0.4);
        // flight-code clamp [-0.05, 0.25] with the sign of Gamma_x flipped
        assert_eq!((f.gamma_x_min, f.gamma_x_max), (-0.25, 0.05));
        assert_eq!((f.rudder_gain, f.elevator_gain), (3.0, 3.0));
        assert_eq!((f.rudder_rate_damping, f.elevator_rate_damping), (1.0, 1.0));
        assert!(
            (f.filter_natural_frequency_rad_per_s - 2.0 * std::f64::consts::PI * 8.0).abs() < 1e-12
        );
        assert_eq!(f.filter_damping, 0.8);
        assert_eq!(f.gamma_y_law, GammaYLaw::HeadingError);
    }

    #[test]
    fn validation_names_the_field() {
        let mut g = Gains::paper();
        g.position_gain.y = 0.0;
        assert_eq!(g.validate().unwrap_err().field, "position_gain_per_s.y");
        let mut g = Gains::paper();
        g.gamma_bound_max = 0.5 * g.gamma_bound_min;
        assert_eq!(g.validate().unwrap_err().field, "gamma_bound_max");
        let mut g = Gains::paper();
        g.hysteresis_delta = 1.0;
        assert_eq!(g.validate().unwrap_err().field, "hysteresis_delta");
        let mut g = Gains::paper();
        g.gamma_x_max = g.gamma_x_min;
        assert_eq!(g.validate().unwrap_err().field, "gamma_x_max");
        let mut g = Gains::paper();
        g.filter_damping = f64::NAN;
        assert_eq!(g.validate().unwrap_err().field, "filter_damping_ratio");
        let mut g = Gains::paper();
        g.failsafe_thrust_fraction = 1.5;
        assert_eq!(g.validate().unwrap_err().field, "failsafe_thrust_fraction");
    }
}
