//! The vehicle parameter set, its defaults (`config/vehicle.toml`), loading
//! and validation.

use std::path::Path;
use std::sync::LazyLock;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::error::{InvalidInput, require_finite, require_non_negative, require_positive};

/// The default parameter file, embedded at compile time. [`VehicleParams::default`]
/// is exactly this file parsed.
pub const DEFAULT_VEHICLE_TOML: &str = include_str!("../../config/vehicle.toml");

static DEFAULT_PARAMS: LazyLock<VehicleParams> = LazyLock::new(|| {
    VehicleParams::from_toml_str(DEFAULT_VEHICLE_TOML)
        .expect("the embedded config/vehicle.toml parses and validates (tested)")
});

/// Every physical parameter of the FWAV model (SI units, body axes as in the
/// crate docs: x forward, y left, z along the thrust).
///
/// Field names equal the proto `fwav.v1.VehicleParameters` fields; the
/// `[f64; 3]` fields are `[x, y, z]` about/along the body axes. Only the mass
/// and gravity are known; all other defaults are documented assumptions
/// (`config/vehicle.toml`, `docs/vehicle.md`). A value built by hand or
/// deserialised is not checked until [`VehicleParams::validate`] is called.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Mass m, kg; > 0.
    pub mass_kg: f64,
    /// Gravitational acceleration g, m/s^2; > 0.
    pub gravity_m_per_s2: f64,
    /// Diagonal of the inertia matrix J about the body axes, kg m^2; each > 0.
    pub inertia_kg_m2: [f64; 3],
    /// Thrust coefficient k_tf: thrust = k_tf f_flap^2 (N / Hz^2) along body z; > 0.
    pub thrust_coefficient_n_per_hz2: f64,
    /// Body-frame sign-quadratic drag (k_d,x, k_d,y, k_d,z) of eq.
    /// (v-vs-drag) on the air-relative body velocity, N / (m/s)^2; each >= 0.
    pub body_drag_n_s2_per_m2: [f64; 3],
    /// Vertical-frame drag (V k_d,x, V k_d,y, V k_d,z), N / (m/s)^2, used by
    /// the flatness map and the controller; each >= 0.
    pub vertical_drag_n_s2_per_m2: [f64; 3],
    /// Velocity-induced tail torque (k_tau,x, k_tau,y, k_tau,z) of eq.
    /// (tau_theta), N m / ((m/s)^2 rad), multiplying `sgn(B v_z) (B v_x)^2`;
    /// any sign, finite.
    pub tail_velocity_torque_n_m_s2_per_m2_rad: [f64; 3],
    /// Flapping-induced tail torque (k_flap,x, k_flap,y, k_flap,z) of eq.
    /// (tau_theta), N m / (Hz^2 rad), multiplying `f_flap^2`; any sign, finite.
    pub tail_flap_torque_n_m_per_hz2_rad: [f64; 3],
    /// Wind-vane (weathercock) yaw torque coefficient k_wv, N m / ((m/s)^2
    /// rad): `tau_z = k_wv |u_xy| u_y` on the air-relative body velocity u; >= 0.
    pub wind_vane_n_m_s2_per_m2_rad: f64,
    /// Aerodynamic body-rate damping c, N m / (rad/s), per body axis:
    /// `tau = -c * omega`; each >= 0.
    pub rate_damping_n_m_s_per_rad: [f64; 3],
    /// Flapping-frequency actuator time constant k_flap,c (eq. firstflap), s; > 0.
    pub flap_time_constant_s: f64,
    /// Rudder servo time constant k_rud,c (eq. thetarud), s; > 0.
    pub rudder_time_constant_s: f64,
    /// Elevator servo time constant k_ele,c (eq. thetaele), s; > 0.
    pub elevator_time_constant_s: f64,
    /// Lowest flapping frequency, Hz; >= 0 and < `flap_frequency_max_hz`.
    pub flap_frequency_min_hz: f64,
    /// Highest flapping frequency, Hz; finite.
    pub flap_frequency_max_hz: f64,
    /// Rudder limit (symmetric, +-), rad; > 0.
    pub rudder_max_rad: f64,
    /// Elevator limit (symmetric, +-), rad; > 0.
    pub elevator_max_rad: f64,
}

/// Why a parameter file could not be used.
#[derive(Debug, Error)]
pub enum VehicleParamsError {
    /// The file could not be read.
    #[error("cannot read vehicle parameter file {path}: {source}")]
    Io {
        /// The path given.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML for [`VehicleParams`] (syntax, missing or
    /// unknown key, wrong type); the message has the line and column.
    #[error("vehicle parameters: {0}")]
    Parse(String),
    /// The values parse but fail [`VehicleParams::validate`].
    #[error("invalid vehicle parameters: {0}")]
    Invalid(#[from] InvalidInput),
}

impl Default for VehicleParams {
    /// The documented defaults: `config/vehicle.toml` ([`DEFAULT_VEHICLE_TOML`]).
    fn default() -> Self {
        DEFAULT_PARAMS.clone()
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

fn vec_field(
    name: &str,
    v: &[f64; 3],
    check: fn(&str, f64) -> Result<f64, InvalidInput>,
) -> Result<(), InvalidInput> {
    for (value, axis) in v.iter().zip(AXES) {
        check(&format!("{name}.{axis}"), *value)?;
    }
    Ok(())
}

impl VehicleParams {
    /// Parses and validates TOML text in the format of `config/vehicle.toml`
    /// (every key required, no unknown keys).
    ///
    /// ```
    /// use fwav::vehicle::{VehicleParams, DEFAULT_VEHICLE_TOML};
    /// let p = VehicleParams::from_toml_str(DEFAULT_VEHICLE_TOML).unwrap();
    /// assert_eq!(p, VehicleParams::default());
    /// let bad = DEFAULT_VEHICLE_TOML.replace("mass_kg = 0.029", "mass_kg = -1.0");
    /// let err = VehicleParams::from_toml_str(&bad).unwrap_err();
    /// assert!(err.to_string().contains("vehicle.mass_kg"));
    /// ```
    pub fn from_toml_str(text: &str) -> Result<Self, VehicleParamsError> {
        let p: Self = toml::from_str(text).map_err(|e| VehicleParamsError::Parse(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// Reads, parses and validates a TOML parameter file.
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, VehicleParamsError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| VehicleParamsError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text)
    }

    /// This parameter set as TOML (same keys as `config/vehicle.toml`, no comments).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("VehicleParams serialises to TOML (plain floats and arrays)")
    }

    /// Checks every field, naming the first bad one as `vehicle.<field>`
    /// (vector components as `vehicle.<field>.x|y|z`), the proto field paths
    /// of a `vehicle` request field.
    ///
    /// Rules: mass, gravity, inertia, k_tf, time constants and surface limits
    /// finite and > 0; drag, wind-vane and damping finite and >= 0; tail
    /// torque coefficients finite (any sign); flapping range finite with
    /// `0 <= min < max`.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        self.validate_fields().map_err(|e| e.within("vehicle"))
    }

    /// As [`VehicleParams::validate`] but with field paths relative to the
    /// parameter message (`mass_kg`, `inertia_kg_m2.x`, ...), for callers whose
    /// request field has another name (e.g. `simulated_vehicle`).
    pub fn validate_fields(&self) -> Result<(), InvalidInput> {
        require_positive("mass_kg", self.mass_kg)?;
        require_positive("gravity_m_per_s2", self.gravity_m_per_s2)?;
        vec_field("inertia_kg_m2", &self.inertia_kg_m2, require_positive)?;
        require_positive(
            "thrust_coefficient_n_per_hz2",
            self.thrust_coefficient_n_per_hz2,
        )?;
        vec_field(
            "body_drag_n_s2_per_m2",
            &self.body_drag_n_s2_per_m2,
            require_non_negative,
        )?;
        vec_field(
            "vertical_drag_n_s2_per_m2",
            &self.vertical_drag_n_s2_per_m2,
            require_non_negative,
        )?;
        vec_field(
            "tail_velocity_torque_n_m_s2_per_m2_rad",
            &self.tail_velocity_torque_n_m_s2_per_m2_rad,
            require_finite,
        )?;
        vec_field(
            "tail_flap_torque_n_m_per_hz2_rad",
            &self.tail_flap_torque_n_m_per_hz2_rad,
            require_finite,
        )?;
        require_non_negative(
            "wind_vane_n_m_s2_per_m2_rad",
            self.wind_vane_n_m_s2_per_m2_rad,
        )?;
        vec_field(
            "rate_damping_n_m_s_per_rad",
            &self.rate_damping_n_m_s_per_rad,
            require_non_negative,
        )?;
        require_positive("flap_time_constant_s", self.flap_time_constant_s)?;
        require_positive("rudder_time_constant_s", self.rudder_time_constant_s)?;
        require_positive("elevator_time_constant_s", self.elevator_time_constant_s)?;
        require_non_negative("flap_frequency_min_hz", self.flap_frequency_min_hz)?;
        require_finite("flap_frequency_max_hz", self.flap_frequency_max_hz)?;
        if self.flap_frequency_max_hz <= self.flap_frequency_min_hz {
            return Err(InvalidInput::new(
                "flap_frequency_max_hz",
                format!(
                    "must be > flap_frequency_min_hz ({}), got {}",
                    self.flap_frequency_min_hz, self.flap_frequency_max_hz
                ),
            ));
        }
        require_positive("rudder_max_rad", self.rudder_max_rad)?;
        require_positive("elevator_max_rad", self.elevator_max_rad)?;
        Ok(())
    }

    /// Diagonal inertia as a vector, kg m^2 (body axes).
    pub fn inertia(&self) -> Vector3<f64> {
        Vector3::from(self.inertia_kg_m2)
    }

    /// The inertia matrix J (diagonal), kg m^2 (body axes).
    pub fn inertia_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&self.inertia())
    }

    /// Weight m g, N.
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * self.gravity_m_per_s2
    }

    /// Thrust k_tf f^2 at flapping frequency `flap_hz`, N (along body z).
    #[inline]
    pub fn thrust_n(&self, flap_hz: f64) -> f64 {
        self.thrust_coefficient_n_per_hz2 * flap_hz * flap_hz
    }

    /// Flapping frequency giving thrust `thrust_n` (N, >= 0): sqrt(T / k_tf), Hz.
    /// Not clamped to the actuator range; NaN for negative thrust.
    #[inline]
    pub fn flap_frequency_for_thrust_hz(&self, thrust_n: f64) -> f64 {
        (thrust_n / self.thrust_coefficient_n_per_hz2).sqrt()
    }

    /// Flapping frequency that balances gravity with the body z axis up
    /// (hover, no wind), Hz: sqrt(m g / k_tf).
    pub fn hover_frequency_hz(&self) -> f64 {
        self.flap_frequency_for_thrust_hz(self.weight_n())
    }

    /// Largest thrust (at `flap_frequency_max_hz`), N.
    pub fn max_thrust_n(&self) -> f64 {
        self.thrust_n(self.flap_frequency_max_hz)
    }

    /// Smallest thrust (at `flap_frequency_min_hz`), N.
    pub fn min_thrust_n(&self) -> f64 {
        self.thrust_n(self.flap_frequency_min_hz)
    }

    /// `flap_hz` clamped to `[flap_frequency_min_hz, flap_frequency_max_hz]`.
    #[inline]
    pub fn clamp_flap_hz(&self, flap_hz: f64) -> f64 {
        flap_hz.clamp(self.flap_frequency_min_hz, self.flap_frequency_max_hz)
    }

    /// `rudder_rad` clamped to `[-rudder_max_rad, rudder_max_rad]`.
    #[inline]
    pub fn clamp_rudder_rad(&self, rudder_rad: f64) -> f64 {
        rudder_rad.clamp(-self.rudder_max_rad, self.rudder_max_rad)
    }

    /// `elevator_rad` clamped to `[-elevator_max_rad, elevator_max_rad]`.
    #[inline]
    pub fn clamp_elevator_rad(&self, elevator_rad: f64) -> f64 {
        elevator_rad.clamp(-self.elevator_max_rad, self.elevator_max_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_the_embedded_file_and_valid() {
        let p = VehicleParams::default();
        p.validate().unwrap();
        // The file on disk (not only the embedded copy) is the default.
        let on_disk = concat!(env!("CARGO_MANIFEST_DIR"), "/config/vehicle.toml");
        assert_eq!(
            std::fs::read_to_string(on_disk).unwrap(),
            DEFAULT_VEHICLE_TOML
        );
        assert_eq!(p, VehicleParams::from_toml_file(on_disk).unwrap());
        // Spot-check that the file really is what default() returns.
        assert_eq!(p.mass_kg, 0.029);
        assert_eq!(p.gravity_m_per_s2, 9.8);
        assert_eq!(p.flap_frequency_min_hz, 7.0);
        assert_eq!(p.flap_frequency_max_hz, 15.0);
        assert_eq!(p.rudder_max_rad, 0.7);
        assert_eq!(p.elevator_max_rad, 0.5);
    }

    #[test]
    fn default_hover_is_between_10_and_12_hz() {
        let p = VehicleParams::default();
        let f = p.hover_frequency_hz();
        assert!((10.0..=12.0).contains(&f), "hover at {f} Hz");
        assert!((p.thrust_n(f) - p.weight_n()).abs() < 1e-15);
        assert!(p.min_thrust_n() < p.weight_n() && p.weight_n() < p.max_thrust_n());
    }

    #[test]
    fn toml_round_trip() {
        let p = VehicleParams::default();
        let q = VehicleParams::from_toml_str(&p.to_toml_string()).unwrap();
        assert_eq!(p, q);
    }

    #[test]
    fn validation_names_the_field() {
        type Case = (fn(&mut VehicleParams), &'static str);
        let cases: Vec<Case> = vec![
            (|p| p.mass_kg = 0.0, "vehicle.mass_kg"),
            (
                |p| p.gravity_m_per_s2 = f64::NAN,
                "vehicle.gravity_m_per_s2",
            ),
            (|p| p.inertia_kg_m2[1] = -1e-5, "vehicle.inertia_kg_m2.y"),
            (
                |p| p.thrust_coefficient_n_per_hz2 = f64::INFINITY,
                "vehicle.thrust_coefficient_n_per_hz2",
            ),
            (
                |p| p.body_drag_n_s2_per_m2[2] = -0.1,
                "vehicle.body_drag_n_s2_per_m2.z",
            ),
            (
                |p| p.vertical_drag_n_s2_per_m2[0] = f64::NAN,
                "vehicle.vertical_drag_n_s2_per_m2.x",
            ),
            (
                |p| p.tail_velocity_torque_n_m_s2_per_m2_rad[2] = f64::NEG_INFINITY,
                "vehicle.tail_velocity_torque_n_m_s2_per_m2_rad.z",
            ),
            (
                |p| p.tail_flap_torque_n_m_per_hz2_rad[0] = f64::NAN,
                "vehicle.tail_flap_torque_n_m_per_hz2_rad.x",
            ),
            (
                |p| p.wind_vane_n_m_s2_per_m2_rad = -1.0,
                "vehicle.wind_vane_n_m_s2_per_m2_rad",
            ),
            (
                |p| p.rate_damping_n_m_s_per_rad[1] = -1.0,
                "vehicle.rate_damping_n_m_s_per_rad.y",
            ),
            (
                |p| p.flap_time_constant_s = 0.0,
                "vehicle.flap_time_constant_s",
            ),
            (
                |p| p.rudder_time_constant_s = -0.1,
                "vehicle.rudder_time_constant_s",
            ),
            (
                |p| p.elevator_time_constant_s = f64::NAN,
                "vehicle.elevator_time_constant_s",
            ),
            (
                |p| p.flap_frequency_min_hz = -1.0,
                "vehicle.flap_frequency_min_hz",
            ),
            (
                |p| p.flap_frequency_max_hz = 7.0,
                "vehicle.flap_frequency_max_hz",
            ),
            (
                |p| p.flap_frequency_max_hz = f64::INFINITY,
                "vehicle.flap_frequency_max_hz",
            ),
            (|p| p.rudder_max_rad = 0.0, "vehicle.rudder_max_rad"),
            (|p| p.elevator_max_rad = -0.5, "vehicle.elevator_max_rad"),
        ];
        for (modify, field) in cases {
            let mut p = VehicleParams::default();
            modify(&mut p);
            let e = p.validate().unwrap_err();
            assert_eq!(e.field, field, "{e}");
            let e2 = p.validate_fields().unwrap_err();
            assert_eq!(format!("vehicle.{}", e2.field), field);
        }
    }

    #[test]
    fn negative_tail_coefficients_are_allowed() {
        let p = VehicleParams {
            tail_flap_torque_n_m_per_hz2_rad: [-1e-5, -1e-5, 1e-5],
            ..VehicleParams::default()
        };
        p.validate().unwrap();
    }

    #[test]
    fn toml_errors_are_clear() {
        let missing = DEFAULT_VEHICLE_TOML.replace("mass_kg = 0.029", "");
        let e = VehicleParams::from_toml_str(&missing).unwrap_err();
        assert!(matches!(e, VehicleParamsError::Parse(_)));
        assert!(e.to_string().contains("mass_kg"), "{e}");

        let unknown = format!("{DEFAULT_VEHICLE_TOML}\nwingspan_m = 0.34\n");
        let e = VehicleParams::from_toml_str(&unknown).unwrap_err();
        assert!(e.to_string().contains("wingspan_m"), "{e}");

        let short = DEFAULT_VEHICLE_TOML.replace(
            "inertia_kg_m2 = [1.4e-4, 0.8e-4, 0.6e-4]",
            "inertia_kg_m2 = [1.4e-4, 0.8e-4]",
        );
        assert_ne!(short, DEFAULT_VEHICLE_TOML);
        assert!(matches!(
            VehicleParams::from_toml_str(&short),
            Err(VehicleParamsError::Parse(_))
        ));

        let bad_range = DEFAULT_VEHICLE_TOML.replace(
            "flap_frequency_max_hz = 15.0",
            "flap_frequency_max_hz = 5.0",
        );
        match VehicleParams::from_toml_str(&bad_range) {
            Err(VehicleParamsError::Invalid(e)) => {
                assert_eq!(e.field, "vehicle.flap_frequency_max_hz")
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn file_loading() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.toml");
        std::fs::write(&path, DEFAULT_VEHICLE_TOML).unwrap();
        assert_eq!(
            VehicleParams::from_toml_file(&path).unwrap(),
            VehicleParams::default()
        );
        let e = VehicleParams::from_toml_file(dir.path().join("absent.toml")).unwrap_err();
        assert!(matches!(e, VehicleParamsError::Io { .. }));
        assert!(e.to_string().contains("absent.toml"));
    }
}
