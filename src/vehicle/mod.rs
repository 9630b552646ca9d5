//! Vehicle parameters of the FWAV model (paper section II).
//!
//! Principal type: [`VehicleParams`]. All values SI; frames as in the crate
//! docs. Only the mass and gravity come from the paper; every other default
//! is an assumption (see `params.rs`).

mod params;

pub use params::VehicleParams;
