//! Vehicle parameters and the force/torque model of the FWAV (paper section II).
//!
//! Principal type: [`VehicleParams`], one typed parameter set (serde; TOML
//! file `config/vehicle.toml`, proto `fwav.v1.VehicleParameters`) holding
//! everything the model needs. Only the mass (0.029 kg) and gravity
//! (9.8 m/s^2) come from the paper; every other default is an assumption,
//! labelled with its reasoning in `config/vehicle.toml` and `docs/vehicle.md`.
//! [`VehicleParams::default`] *is* that file (embedded with `include_str!`).
//!
//! The force and torque equations live here (module `model`, methods on
//! [`VehicleParams`]) so that the simulator, the flatness map and the
//! controller evaluate the *same* model:
//!
//! - thrust `k_tf f^2` along body z ([`VehicleParams::thrust_n`]);
//! - sign-quadratic body drag on the air-relative body velocity
//!   ([`VehicleParams::body_drag_force`]) and the vertical-frame drag
//!   ([`VehicleParams::vertical_drag_force`]);
//! - the tail torques of eq. (tau_theta) in the **body-frame form**
//!   `sgn(B u_z) (B u_x)^2` (ERRATA 6; [`VehicleParams::tail_torque`],
//!   [`VehicleParams::tail_effectiveness`]);
//! - the added wind-vane torque and rate damping
//!   ([`VehicleParams::wind_vane_torque`], [`VehicleParams::rate_damping_torque`]).
//!
//! Units: SI (kg, m, s, N, N m, rad); flapping frequency in Hz.
//!
//! ```
//! use fwav::vehicle::VehicleParams;
//! let p = VehicleParams::default();
//! p.validate().unwrap();
//! let f = p.hover_frequency_hz();
//! assert!(f > 10.0 && f < 12.0);
//! assert!((p.thrust_n(f) - p.mass_kg * p.gravity_m_per_s2).abs() < 1e-12);
//!
//! let mut bad = p.clone();
//! bad.thrust_coefficient_n_per_hz2 = -1.0;
//! assert_eq!(bad.validate().unwrap_err().field, "vehicle.thrust_coefficient_n_per_hz2");
//! ```

pub mod model;
mod params;

pub use model::{heading_of_attitude, reduced_attitude, wrap_angle};
pub use params::{DEFAULT_VEHICLE_TOML, VehicleParams, VehicleParamsError};
