//! The trajectory-tracking controller of the paper's section IV, and the
//! closed loop with the simulator.
//!
//! Principal types: [`Controller`] (one value per flight or session;
//! [`Controller::step`] maps a [`MeasuredState`] to a [`Command`]), its gain
//! set [`Gains`] with the presets [`GainPreset::Paper`] and
//! [`GainPreset::Flown`], and the building blocks [`SecondOrderFilter`],
//! [`Hysteresis`] and [`DisturbanceObserver`], and the pose estimator
//! [`StateEstimator`] (steady-state Kalman filters: velocity and body rate
//! from motion-capture poses, optionally model-aided with the controller's
//! acceleration model and disturbance estimate, [`ModelAid`]).
//!
//! ```
//! use std::sync::Arc;
//! use fwav::control::{Controller, Gains, MeasuredState, Mode};
//! use fwav::trajectory::{Segment, Trajectory};
//! use fwav::vehicle::VehicleParams;
//! use nalgebra::Vector3;
//! let line = Arc::new(Trajectory::new(vec![Segment::new(10.0, [vec![0.0, 0.4], vec![0.0], vec![0.0]])]).unwrap());
//! let mut c = Controller::new(line, Gains::default(), VehicleParams::default()).unwrap();
//! let s = MeasuredState::at_rest(Vector3::new(0.0, 0.0, 1.0), 0.0);
//! let hover = c.step(&s, 0.0);
//! assert_eq!(hover.mode, Mode::Stabilising);
//! c.begin_tracking(0.02, s.position);
//! let cmd = c.step(&s, 0.02);
//! assert_eq!(cmd.mode, Mode::Tracking);
//! assert!(cmd.flap_hz >= 7.0 && cmd.flap_hz <= 15.0);
//! ```
//!
//! ## The laws (section IV), in this crate's frames
//!
//! Outer loop (inertial frame): `e_p = p_d - p`,
//! `v_d = sigma_dot_r + K_p tanh(s_v e_p)`, `e_v = v_d - v`,
//! `a_d = v_dot_d + K_v K_p^-1 tanh(s_a e_p) + K_v tanh(e_v)` (+ an altitude
//! integral, see below), `v_dot_d` from a second-order command filter on
//! `v_d`. Vertical frame (heading `psi` of the tilt-twist decomposition
//! `R = R_z(psi) R(q_e)`): `v_dot_cx = (R(psi)^T a_d)_x + k_dx |Vv_x| Vv_x / m`
//! (eq. vcx), `v_dot_cz = a_zd + g + k_dz |v_z| v_z / m` (eq. vcz),
//! `Gamma_xd = -v_dot_cx / n`, `Gamma_zd = v_dot_cz / n`,
//! `n = sqrt(v_dot_cx^2 + v_dot_cz^2)`. Heading: `delta = psi_d - psi`,
//! `h_psi` by eqs. (HHlaw1-2), `omega_psi_d = psi_dot_d + k_psi h sqrt(1 - cos delta)`
//! (eq. omegapsid), then `Gamma_yd` (eq. gammay, or the flown law).
//! `Gamma_p` = normalised `(clamp(Gamma_xd), Gamma_yd, Gamma_zd)` (IV-D).
//! Inner loop: `u_roll = k_rud (Gamma_yp Gamma_z - Gamma_zp Gamma_y) - k_omega,x omega_x`,
//! `u_pitch = k_ele (Gamma_zp Gamma_x - Gamma_xp Gamma_z) - k_omega,y omega_y`
//! with body rates.
//!
//! ## Departures from the paper (each shown in closed loop, `tests/it/closed_loop.rs`, `docs/control.md`)
//!
//! - **Surface signs.** The paper's inner law is the reduced-attitude
//!   torque law `tau = -k Gamma x Gamma_p - k_d omega` (Lyapunov
//!   `1 - Gamma . Gamma_p`) *if a positive deflection gives a positive
//!   torque*. Its own torque model, eq. (tau_theta), has
//!   `tau = -(k_tau v^2 + k_flap f^2) theta`, so with positive coefficients
//!   the literal law has the wrong sign and diverges. We compute the law as a
//!   torque demand `u` and command `theta = sgn(b) u`, with `b` the
//!   deflection-to-torque gain of eq. (tau_theta) at hover from the
//!   controller's vehicle model.
//! - **Desired heading.** Eq. (psidd) takes `psi_d = atan2(a_yd, a_xd)`
//!   (arguments swapped in the text, ERRATA 1) from `a_d` *before* the drag
//!   compensation; in steady cruise `a_d -> 0` and the direction is
//!   undefined, and any deceleration turns the vehicle around. Two fixed
//!   sources ([`HeadingReference`]): `ForceDemand` (the direction of the
//!   drag-compensated horizontal demand `a_d,xy + (k_dx / m) |v_h| v_h`,
//!   held below `heading_demand_min_m_per_s2`, a small backward demand keeping
//!   the heading line; used by the flown preset) and `DesiredVelocity` (the
//!   direction of `v_d,xy`, held below `heading_speed_min_m_per_s`; the paper
//!   preset), which is where the wind vane turns the vehicle anyway. Unwrapped.
//! - **Lateral term.** The paper's positional subsystem assumes
//!   `Gamma_y = 0` and leaves the lateral motion to the heading loop. The
//!   sideways thrust `V a_y = -(k_tf f^2 / m) Gamma_y` is a direct lateral
//!   actuator, so `Gamma_yd` gets `-lateral_feedforward * V c_y / v_dot_cz`
//!   (`V c_y` the lateral part of the force demand) added to the heading law
//!   (paper preset 1, flown 0). Without it the cross-track error of the line
//!   was 0.3 m in simulation; with it 0.007 m.
//! - **Feed-forward lead.** The `v_d` command filter is fed the reference
//!   velocity `feedforward_lead_s` (0.15 s) ahead, so `v_dot_d` anticipates
//!   the attitude and actuator lag (case (a): 0.053 -> 0.040 m RMS).
//! - **`V v_dot_xd`.** Eq. (dvxd) sets it to `|a_d,xy|` (always forward);
//!   we use the signed projection of `a_d` on the measured heading, so a
//!   heading error reduces the forward push instead of pushing sideways, and
//!   a small backward tilt (`gamma_x_max`) is possible.
//! - **Robust `Gamma_y` law.** Eq. (gammay) scales the feed-forward by
//!   `k_omega / l_Gamma`, which is not what eq. (newdV2) needs and is
//!   dimensionally inconsistent. With the yaw dynamics
//!   `omega_psi_dot = -L Gamma_y`, `L in [l_min, l_max]` (eq. atau1; the sign
//!   agrees with this crate's frames: a roll to the right, `Gamma_y > 0`,
//!   turns the vehicle right through the wind vane), the law that makes the
//!   flow bound (dV2flow) hold is
//!   `Gamma_yd = -F / l_max - (1/l_min - 1/l_max) sgn(e_omega) |F| - (k_omega / l_min) e_omega`
//!   with `F = (k_omega / (2 k_psi)) h sqrt(1 - cos delta) + omega_dot_psi_d`.
//! - **Thrust.** `f^2 = m v_dot_cz / (k_tf max(Gamma_z, 0.5))` with the
//!   *measured* `Gamma_z` (tilt compensation: the vertical force balance holds
//!   whatever the attitude lag), instead of `m n / k_tf`; plus an altitude
//!   integral (`altitude_integral_gain`, bounded) standing in for the flown
//!   throttle PID, so parameter mismatch leaves no steady altitude error.
//! - **Filters** give true derivatives and are reset when `omega_psi_d`
//!   jumps (the paper asks for it; the flown code did neither).
//! - **Disturbance observer** (issue 5, perturbed target; not in the paper).
//!   [`DisturbanceObserver`] estimates, from the measured velocity, the
//!   acceleration the controller's model does not explain: `a - a_m` with
//!   `a_m = (k_tf f^2 / m) R e3 - g e3 - drag_model(v)`, `f` from a
//!   first-order model of the flapping actuator driven by the issued
//!   commands, `R e3` measured, the drag model the one the force demand
//!   compensates. The estimate `d_hat` (critically damped, 12 rad/s in the
//!   paper preset, each axis clamped to +-5 m/s^2 as anti-windup) is
//!   subtracted from `a_d` before the force demand: vertically always (with
//!   the altitude integral), horizontally whenever the horizontal motion is
//!   controlled. Gusts act on this vehicle through the drag of the
//!   air-relative velocity (0.5 m/s of gust is 0.35-0.7 m/s^2 at hover), a
//!   slow force the position loop alone rejects only as `d / (K_v/K_p + K_v K_p)`;
//!   `observer_estimates_the_drag_of_a_steady_wind` is the known answer.
//!   `disturbance_observer_bandwidth_rad_per_s = 0` gives the paper's law.
//! - **Hover velocity damping** (not in the paper). The paper's stabilising
//!   mode holds the reduced attitude `e3` and the altitude only; gusts then
//!   leave the vehicle with up to ~0.5 m/s at tracking start. With
//!   `hover_velocity_gain` `k_h > 0` (paper preset 2 1/s, flown 0) the hover
//!   modes (stabilising, holding) command `a_d,xy = -k_h v_xy` (plus the
//!   observer's compensation) through the same tilt channels as tracking
//!   (signed `V v_dot_cx`, the lateral `Gamma_y` term), with the heading
//!   held; `hover_velocity_damping_stops_the_drift`.
//! - **Position hold** (issue 16; the paper's holding mode holds the
//!   altitude only). With `hold_reference_bandwidth_rad_per_s` `w > 0`
//!   (paper preset 2 rad/s, flown 0) [`Mode::Holding`] is a cascaded
//!   position -> reduced-attitude hold: the *tracking* law (the same
//!   `K_p`, `K_v`, observer, vertical-frame tilt `Gamma_x` and lateral tilt
//!   `Gamma_y` channels) flown on a stop reference
//!   `p_d = p_hold + (v t + (a + 2 w v) t^2 / 2) e^(-w t)`, `t` since the
//!   hand-over, `v`, `a` the reference velocity and acceleration handed over
//!   (a critically damped third-order settling, so position, velocity and
//!   acceleration of the reference are continuous and nothing in the
//!   controller is reset: the commands change no faster than in tracking).
//!   A trajectory ending in motion (the line ends at 0.4 m/s) overshoots
//!   the point by at most `0.84 |v| / w` (0.17 m) and comes back. Horizontal
//!   position is held by tilting the thrust axis toward the error, resolved
//!   in the vertical frame of the *measured* heading (forward through
//!   `Gamma_x`, sideways through `Gamma_y`), so it works whatever the heading.
//!   **The heading is not held** at hover: yaw torque comes only from the
//!   wind vane (zero without airspeed) and from the rudder, whose yaw torque
//!   is locked to its roll torque (`e_z = -e_x / 5`, eq. tau_theta); the
//!   roll torque averages to zero while the attitude is held, and so does
//!   the rudder's yaw torque. The heading law would need airspeed, i.e. a
//!   motion the position hold forbids, so its `Gamma_y` term fades out as
//!   `(1 + w t) e^(-w t)` and `psi_d` stays at its hand-over value (reported
//!   as the heading error). Nominally the heading then stays where the
//!   trajectory left it; gusts turn it into the relative wind.
//!   `position_hold_*` in `tests/it/position_hold.rs`, figures in
//!   `docs/control.md`.
//! - **Pitch-rate feed-forward** (issue 16, robust tracking; not in the
//!   paper). The inner law damps the body rate itself, `-k_omega,y omega_y`,
//!   which also brakes every commanded pitch change (with `k_ele = 1.5`,
//!   `k_omega,y = 0.3` the pitch loop is overdamped, slow pole ~4.7 rad/s).
//!   With `attitude_rate_feedforward` `w > 0` (paper preset 0.2, flown 0)
//!   the elevator damps `omega_y - w omega_d,y`, `omega_d = Gamma_p_dot x Gamma_p`
//!   the body rate that turns the reduced attitude along the desired one
//!   (`Gamma_p_dot` from a second-order command filter of `Gamma_p`). Roll
//!   keeps the plain damping: the same term on the rudder made the
//!   authors' case (c) worse (0.071 -> 0.114 m nominal at `w` = 0.1);
//!   larger `w` makes the loop ring (on both axes, 0.5: 19 of the 50
//!   tuning flights above 0.12 m). Figures in `docs/control.md`, "Robust tracking".
//! - **Retuned paper preset** (issue 5): with the observer the outer loop
//!   is limited by the attitude loop's lag and by parameter mismatch (a
//!   limit cycle in the along-track channel on some seeds), not by the
//!   gusts; `K_p,xy = 1.5`, `K_v,xy = 10`, `k_omega = 0.1`, a forward tilt
//!   up to `Gamma_x = -0.4`, `k_rud = 2` / `k_omega,x = 0.45`,
//!   `k_ele = 1.5` / `k_omega,y = 0.3` (`docs/control.md`, tuning).
//!
//! ## Modes
//!
//! [`Mode::Stabilising`] (first) -> [`Mode::Tracking`] on
//! [`Controller::begin_tracking`] -> [`Mode::Holding`] automatically after the
//! trajectory (the final reference point in 3-D with the position hold,
//! else its altitude) or on [`Controller::hold`] (the stabilising mode, and
//! the holding mode without the position hold, damp the horizontal velocity
//! when `hover_velocity_gain > 0`);
//! [`Controller::failsafe`] latches [`Mode::Failsafe`]. Non-finite or
//! upside-down states give a failsafe command without changing the state.

mod controller;
mod estimator;
mod filter;
pub mod flight;
mod gains;
mod heading;
mod observer;

pub use controller::{
    Command, Controller, Diagnostics, Errors, FailsafeReason, MeasuredState, Mode, OriginPolicy,
    Reference,
};
pub use estimator::{
    AlphaBeta, Estimate, EstimatorConfig, EstimatorInput, ModelAid, StateEstimator,
};
pub use filter::{SecondOrderFilter, VectorFilter};
pub use gains::{GainPreset, Gains, GammaYLaw, HeadingReference};
pub use heading::{
    Hysteresis, azimuth_error, heading_from_attitude, heading_rate, unwrap_angle, wrap_angle,
};
pub use observer::DisturbanceObserver;
