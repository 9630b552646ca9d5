//! Mapping of physical actuator commands to normalized radio channels and
//! PWM pulse widths.
//!
//! Throttle maps `[flap_frequency_min_hz, flap_frequency_max_hz]` linearly to
//! `[-1, 1]`; roll maps `[-rudder_max_rad, rudder_max_rad]` and pitch
//! `[-elevator_max_rad, elevator_max_rad]` to `[-1, 1]` (negated when
//! inverted); every channel is then clamped to `[-channel_limit,
//! channel_limit]`; yaw is always 0. PWM: `pwm_min_us + (n + 1) / 2 *
//! (pwm_max_us - pwm_min_us)` of the clamped channel `n`.

use crate::error::{InvalidInput, require_finite};
use crate::vehicle::VehicleParams;

/// Which representations a command carries (physical is always present).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OutputKind {
    /// Physical units only.
    #[default]
    Physical,
    /// Plus normalized channels.
    Normalized,
    /// Plus normalized channels and PWM.
    Pwm,
}

/// Output mapping configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputMapping {
    /// Representations.
    pub kind: OutputKind,
    /// Clamp on every channel, in (0, 1]. Default 1.
    pub channel_limit: f64,
    /// Pulse for -1, us. Default 1000.
    pub pwm_min_us: f64,
    /// Pulse for +1, us. Default 2000.
    pub pwm_max_us: f64,
    /// Negate roll.
    pub invert_roll: bool,
    /// Negate pitch.
    pub invert_pitch: bool,
}

impl Default for OutputMapping {
    fn default() -> Self {
        Self {
            kind: OutputKind::Physical,
            channel_limit: 1.0,
            pwm_min_us: 1000.0,
            pwm_max_us: 2000.0,
            invert_roll: false,
            invert_pitch: false,
        }
    }
}

/// Normalized channels, each within `[-channel_limit, channel_limit]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalizedChannels {
    /// Throttle.
    pub throttle: f64,
    /// Roll (rudder).
    pub roll: f64,
    /// Pitch (elevator).
    pub pitch: f64,
    /// Yaw (always 0).
    pub yaw: f64,
}

/// PWM pulse widths, us.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PwmPulses {
    /// Throttle, us.
    pub throttle_us: f64,
    /// Roll, us.
    pub roll_us: f64,
    /// Pitch, us.
    pub pitch_us: f64,
    /// Yaw (neutral), us.
    pub yaw_us: f64,
}

impl OutputMapping {
    /// Checks the values; field names as in the proto `OutputMapping`.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        let l = self.channel_limit;
        if !(l.is_finite() && l > 0.0 && l <= 1.0) {
            return Err(InvalidInput::new(
                "channel_limit",
                format!("must be in (0, 1], got {l}"),
            ));
        }
        require_finite("pwm_min_us", self.pwm_min_us)?;
        require_finite("pwm_max_us", self.pwm_max_us)?;
        if self.pwm_min_us < 0.0 {
            return Err(InvalidInput::new(
                "pwm_min_us",
                format!("must be >= 0, got {}", self.pwm_min_us),
            ));
        }
        if self.pwm_max_us <= self.pwm_min_us {
            return Err(InvalidInput::new(
                "pwm_max_us",
                format!(
                    "must be > pwm_min_us ({}), got {}",
                    self.pwm_min_us, self.pwm_max_us
                ),
            ));
        }
        Ok(())
    }

    /// The normalized channels and PWM pulses of a physical command (Hz,
    /// rad, rad) for the configured kind.
    pub fn map(
        &self,
        vehicle: &VehicleParams,
        flap_frequency_hz: f64,
        rudder_rad: f64,
        elevator_rad: f64,
    ) -> (Option<NormalizedChannels>, Option<PwmPulses>) {
        if self.kind == OutputKind::Physical {
            return (None, None);
        }
        let lim = self.channel_limit;
        let clamp = |v: f64| if v.is_nan() { 0.0 } else { v.clamp(-lim, lim) };
        let (fmin, fmax) = (vehicle.flap_frequency_min_hz, vehicle.flap_frequency_max_hz);
        let throttle = clamp(2.0 * (flap_frequency_hz - fmin) / (fmax - fmin) - 1.0);
        let sign = |inv: bool| if inv { -1.0 } else { 1.0 };
        let roll = clamp(sign(self.invert_roll) * rudder_rad / vehicle.rudder_max_rad);
        let pitch = clamp(sign(self.invert_pitch) * elevator_rad / vehicle.elevator_max_rad);
        let n = NormalizedChannels {
            throttle,
            roll,
            pitch,
            yaw: 0.0,
        };
        if self.kind == OutputKind::Normalized {
            return (Some(n), None);
        }
        let pulse =
            |v: f64| self.pwm_min_us + 0.5 * (v + 1.0) * (self.pwm_max_us - self.pwm_min_us);
        let p = PwmPulses {
            throttle_us: pulse(n.throttle),
            roll_us: pulse(n.roll),
            pitch_us: pulse(n.pitch),
            yaw_us: pulse(0.0),
        };
        (Some(n), Some(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_mapping_clamps_and_inversion() {
        let v = VehicleParams::default(); // 7..15 Hz, rudder 0.7, elevator 0.5
        let m = OutputMapping {
            kind: OutputKind::Pwm,
            channel_limit: 0.8,
            invert_pitch: true,
            ..Default::default()
        };
        let (n, p) = m.map(&v, 11.0, 0.35, 0.5);
        let (n, p) = (n.unwrap(), p.unwrap());
        assert!((n.throttle - 0.0).abs() < 1e-12);
        assert!((n.roll - 0.5).abs() < 1e-12);
        assert!(
            (n.pitch + 0.8).abs() < 1e-12,
            "clamped to -limit after inversion"
        );
        assert_eq!(n.yaw, 0.0);
        assert!((p.throttle_us - 1500.0).abs() < 1e-9);
        assert!((p.roll_us - 1750.0).abs() < 1e-9);
        assert!((p.pitch_us - 1100.0).abs() < 1e-9);
        assert!((p.yaw_us - 1500.0).abs() < 1e-9);
        let (n, _) = m.map(&v, 100.0, -5.0, f64::NAN);
        let n = n.unwrap();
        assert_eq!((n.throttle, n.roll, n.pitch), (0.8, -0.8, 0.0));
        let phys = OutputMapping::default();
        assert_eq!(phys.map(&v, 11.0, 0.0, 0.0), (None, None));
        let norm = OutputMapping {
            kind: OutputKind::Normalized,
            ..Default::default()
        };
        let (n, p) = norm.map(&v, 7.0, 0.0, 0.0);
        assert_eq!(n.unwrap().throttle, -1.0);
        assert!(p.is_none());
    }

    #[test]
    fn validation_names_fields() {
        let bad = |m: OutputMapping| m.validate().unwrap_err().field;
        let d = OutputMapping::default();
        assert_eq!(
            bad(OutputMapping {
                channel_limit: 0.0,
                ..d
            }),
            "channel_limit"
        );
        assert_eq!(
            bad(OutputMapping {
                channel_limit: 1.5,
                ..d
            }),
            "channel_limit"
        );
        assert_eq!(
            bad(OutputMapping {
                pwm_max_us: 900.0,
                ..d
            }),
            "pwm_max_us"
        );
        assert_eq!(
            bad(OutputMapping {
                pwm_min_us: f64::NAN,
                ..d
            }),
            "pwm_min_us"
        );
        assert!(d.validate().is_ok());
    }
}
