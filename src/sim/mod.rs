//! In-process FWAV simulator: the full rigid-body model of the paper's
//! eq. (ConDynamics) with first-order actuators, the yaw effects the paper
//! describes but leaves out of the 6-DOF equation, disturbances, and a
//! motion-capture sampler.
//!
//! Principal types: [`Simulator`] (state + fixed-step RK4), [`SimState`],
//! [`ActuatorCommand`], [`SimConfig`] (step, [`ModelOptions`], zero-order
//! hold, [`WindConfig`], parameter mismatch, seed), [`MotionCapture`]
//! producing [`Measurement`]s, and the trims [`trim_hover`] /
//! [`trim_steady_flight`] ([`Trim`]).
//!
//! # Model
//!
//! Frames and units as in the crate docs (inertial z up; body x forward, y
//! left, z along the thrust; `q` body -> inertial, `R = R(q)`). The state is
//! `(p, v, q, omega, f, theta_rud, theta_ele)`; `w` is the wind (inertial)
//! and `u = R^T (v - w)` the **air-relative body velocity**.
//!
//! ```text
//! p_dot     = v
//! m v_dot   = -m g e3 + R (k_tf f^2 e3 + F_drag(u))                    (ConDynamics, th-vs-flap)
//! q_dot     = 1/2 q (x) (0, omega)
//! J w_dot   = -omega x J omega + tau_theta + tau_wv + tau_damp
//! F_drag    = -(k_dx sgn(u_x) u_x^2, k_dy sgn(u_y) u_y^2, k_dz sgn(u_z) u_z^2)   (v-vs-drag)
//! tau_theta = -(e_x theta_rud, e_y theta_ele, e_z theta_rud),
//!     e_i   = k_tau,i sgn(u_z) u_x^2 + k_flap,i f^2                    (tau_theta)
//! f_dot     = (f_c - f) / k_flap,c,  theta_dot = (theta_c - theta) / k_c    (firstflap, thetarud, thetaele)
//! ```
//!
//! **ERRATA 6 choice: the tail torque uses the body-frame form of eq.
//! (tau_theta), `sgn(B u_z) (B u_x)^2`, on the air-relative body velocity,
//! with `sgn(0) = +1`** (the paper's `sgn: R -> {-1, 1}`). The
//! vertical-frame `V v_z^2` of eq. (atau) is not used. The same function,
//! [`crate::vehicle::VehicleParams::tail_torque`] /
//! [`crate::vehicle::VehicleParams::tail_effectiveness`], must be used by
//! the flatness map and the controller to invert for the surfaces.
//!
//! ## Added terms (not in eq. ConDynamics)
//!
//! - **Wind vane** (weathercock), `tau_wv = (0, 0, k_wv |u_xy| u_y)` =
//!   `k_wv |u_xy|^2 sin(beta)` with sideslip `beta = atan2(u_y, u_x)`. The
//!   paper (section II-B, Fig. Rotate) says the V-shaped average wing
//!   position makes the vehicle yaw so that its velocity stays in the body
//!   x-z plane, and writes it in eq. (atau) as `V k_Gamma Gamma_y sgn(V
//!   v_x) V v_x^2`. In the 6-DOF model the sideslip is the physical cause
//!   (the paper's `Gamma_y` is its steady-state proxy: a bank tilts the
//!   thrust sideways, which creates the sideslip), so the torque is written
//!   on the air-relative sideslip. It turns the nose toward the air-relative
//!   velocity; with a steady wind it turns the vehicle into the wind.
//! - **Rate damping**, `tau_damp = -c (x) omega` per body axis: the
//!   flapping counter-torque and the yaw damping the paper's eq. (omegapsi)
//!   has as `-V k_damp sgn(omega_psi) omega_psi^2` (linear here, as the
//!   parameter `rate_damping_n_m_s_per_rad` is defined). Without it the
//!   wind vane would make the heading oscillate undamped.
//!
//! A rudder deflection therefore produces a turn as Fig. Rotate describes:
//! roll torque (phase 2) -> sideways thrust -> sideslip -> wind-vane yaw
//! toward the new velocity (phase 3); the rudder's own yaw torque is small.
//!
//! ## Model options
//!
//! [`ModelOptions::FULL`] (default) is the model above.
//! [`ModelOptions::FLATNESS_REFERENCE`] is what the flatness map assumes:
//! the vertical-frame drag `-V k_d,i sgn(v_i) v_i^2` on the air-relative
//! velocity in the vertical frame of the attitude's heading
//! ([`crate::vehicle::heading_of_attitude`]) and ideal actuators (the
//! actuators equal the held, saturated command). Each term can be switched
//! separately.
//!
//! # Integration
//!
//! Fixed-step classical RK4 (default `dt = 1 ms`) on `(p, v, q, omega)`; the
//! actuators follow their exact exponential solution toward the held
//! command inside the step (so any time constant is stable; ideal
//! actuators equal the command latched at the step's start in every stage,
//! so a command change is no input error: fourth order across command
//! changes, tested in `simulator.rs`), the wind is
//! constant over a step, and the quaternion is renormalised after each step.
//! RK4 is fourth order where the model is smooth (tested: error ratio 16 per
//! halving of `dt`); the sign-quadratic drag `u |u|` and the `sgn(u_z)` of
//! the tail term are only piecewise smooth, so steps in which a body velocity
//! component changes sign have a lower local order (the observed global
//! order drops toward 3 when the sideslip oscillates through zero).
//! Everything random (gusts, mismatch signs, motion-capture noise) comes
//! from ChaCha8 streams seeded by the configuration: the same seed gives
//! bit-identical runs. [`Simulator::step`] does not allocate.
//!
//! # Disturbances and imperfections (all off by default)
//!
//! - Steady wind and Gauss-Markov gusts: [`WindConfig`].
//! - Parameter mismatch: the simulated vehicle is the nominal one with
//!   every coefficient scaled by `1 +- mismatch` ([`mismatched_params`]);
//!   [`Simulator::vehicle`] returns it.
//! - Control-rate sampling: [`SimConfig::control_period_s`], a zero-order
//!   hold of the commands ([`Simulator::control_due`] says when a new one is
//!   latched).
//! - Motion-capture noise on position and attitude, rate noise or
//!   finite-difference rates, latency: [`MotionCapture`].
//!
//! # Closed-loop example
//!
//! A controller runs at 50 Hz on 100 Hz motion capture with 10 ms latency;
//! here a trivial altitude-hold stands in for it.
//!
//! ```
//! use fwav::sim::{ActuatorCommand, MotionCapture, MotionCaptureConfig, SimConfig, Simulator};
//! use fwav::vehicle::VehicleParams;
//! use nalgebra::Vector3;
//!
//! let params = VehicleParams::default();
//! let trim = Simulator::trim_hover(&params, Vector3::new(0.0, 0.0, 1.0));
//! let config = SimConfig { control_period_s: Some(0.02), seed: 7, ..SimConfig::default() };
//! let mut sim = Simulator::new(&params, config, trim.state).unwrap();
//! let mut mocap = MotionCapture::new(MotionCaptureConfig {
//!     rate_hz: 100.0, position_noise_m: 5e-4, latency_s: 0.01, seed: 7, ..Default::default()
//! }).unwrap();
//!
//! let mut latest = None;
//! let mut cmd = trim.command;
//! latest = mocap.update(sim.time_s(), sim.state()).or(latest);
//! for _ in 0..2000 {                      // 2 s at 1 kHz
//!     if sim.control_due() {
//!         if let Some(m) = latest {
//!             // Altitude hold on the (noisy, late) measurement.
//!             let m: fwav::sim::Measurement = m;
//!             let e = 1.0 - m.position.z;
//!             cmd = ActuatorCommand::new(trim.command.flap_hz + 2.0 * e - 0.5 * m.velocity.z, 0.0, 0.0);
//!         }
//!     }
//!     sim.step(&cmd).unwrap();
//!     latest = mocap.update(sim.time_s(), sim.state()).or(latest);
//! }
//! assert!((sim.state().position.z - 1.0).abs() < 0.01);
//! assert!((sim.state().attitude.quaternion().norm() - 1.0).abs() < 1e-12);
//! ```

mod config;
mod mocap;
mod simulator;
mod state;

pub use config::{DragModel, ModelOptions, SimConfig, WindConfig, mismatched_params};
pub use mocap::{Measurement, MotionCapture, MotionCaptureConfig, RateSource};
pub use simulator::{SimError, Simulator};
pub use state::{ActuatorCommand, SimState, Trim, trim_hover, trim_steady_flight};
