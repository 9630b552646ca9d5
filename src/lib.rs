//! # fwav
//!
//! Minimum-snap trajectory generation, differential flatness and tracking
//! control for an under-actuated flapping-wing aerial vehicle (FWAV), after
//! "Minimum Snap Trajectory Generation and Control for an Under-actuated
//! Flapping Wing Aerial Vehicle" (see `../shared/paper/` and
//! `ARCHITECTURE.md`), served over gRPC.
//!
//! ## Units, frames and conventions (one place for the whole crate)
//!
//! - **Units**: SI throughout: metres, seconds, radians, kilograms, newtons,
//!   hertz (flapping frequency is in Hz, not rad/s).
//! - **Inertial frame**: right-handed, `z` up (gravity is `-g e3`).
//! - **Body frame**: `x` forward, `y` left, `z` along the thrust (up at hover).
//! - **Attitude**: unit quaternion `q` (Hamilton, scalar first), rotating body
//!   vectors into the inertial frame: `v_I = R(q) v_B`.
//! - **Reduced attitude**: `Gamma = R(q)^T e3`, the inertial up axis seen in the
//!   body frame (paper section II-B).
//! - **Vertical frame**: the inertial frame rotated about `z` by the heading
//!   `psi`; `v = R(psi) v_V`. Heading from velocity is
//!   `psi = atan2(y_dot, x_dot)` (the paper's eq. (psigen) swaps the arguments;
//!   ERRATA 1).
//! - **Angular velocity** `omega` is in the body frame unless a name says otherwise.
//! - **Time**: trajectories start at `t = 0`; segment polynomials are in local
//!   time with ascending-power coefficients.
//!
//! ## Modules
//!
//! Numerical core (no wire types): [`trajectory`], [`planner`], [`vehicle`],
//! [`sim`], [`flatness`], [`control`], [`session`], [`fleet`] (the registry of
//! open sessions), [`metrics`], and
//! [`budget`] (deadlines and cancellation the long computations check). Edge: [`api`] (the only
//! module that sees prost/tonic types), [`server`], [`cli`].
#![warn(missing_docs)]

pub mod api;
pub mod budget;
pub mod cli;
pub mod control;
pub mod error;
pub mod flatness;
pub mod fleet;
pub mod metrics;
pub mod planner;
pub mod server;
pub mod session;
pub mod sim;
pub mod trajectory;
pub mod vehicle;
