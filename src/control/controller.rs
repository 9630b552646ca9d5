//! The tracking controller: one value, one `step` per measured state.

use std::sync::Arc;

use nalgebra::{UnitQuaternion, Vector3};

use super::filter::{SecondOrderFilter, VectorFilter};
use super::gains::{Gains, GammaYLaw, HeadingReference};
use super::heading::{Hysteresis, heading_from_attitude, heading_rate, unwrap_angle, wrap_angle};
use super::observer::DisturbanceObserver;
use crate::error::InvalidInput;
use crate::trajectory::Trajectory;
use crate::vehicle::VehicleParams;

/// A measured vehicle state (e.g. from motion capture), SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredState {
    /// Position, m, inertial frame.
    pub position: Vector3<f64>,
    /// Velocity, m/s, inertial frame.
    pub velocity: Vector3<f64>,
    /// Attitude, body to inertial.
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity, rad/s, body frame.
    pub angular_velocity: Vector3<f64>,
}

impl MeasuredState {
    /// At rest at `position`, level, heading `psi` (rad).
    pub fn at_rest(position: Vector3<f64>, psi: f64) -> Self {
        Self {
            position,
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi),
            angular_velocity: Vector3::zeros(),
        }
    }

    /// True if every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position.iter().all(|v| v.is_finite())
            && self.velocity.iter().all(|v| v.is_finite())
            && self.attitude.coords.iter().all(|v| v.is_finite())
            && self.angular_velocity.iter().all(|v| v.is_finite())
    }
}

/// Controller mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Reduced-attitude hold `Gamma_p = (0, 0, 1)`, altitude held at the
    /// hold point (first measured position); horizontal position free, and
    /// with `Gains::hover_velocity_gain > 0` the horizontal velocity damped
    /// (then `Gamma_p` tilts as needed).
    Stabilising,
    /// Tracking the reference trajectory.
    Tracking,
    /// After the trajectory (or on request): with
    /// `Gains::hold_reference_bandwidth_rad_per_s > 0` (the paper preset)
    /// the hold point in 3-D (the final reference point after the
    /// trajectory), flown by the tracking law along a smooth stop reference;
    /// the heading is not held at hover (no yaw authority without airspeed,
    /// see the module docs). With 0 (the flown preset), reduced-attitude
    /// hold at the hold point's altitude, as flown (horizontal velocity
    /// damped as in [`Mode::Stabilising`] when `hover_velocity_gain > 0`).
    Holding,
    /// Neutral surfaces and a descent thrust; latched.
    Failsafe,
}

/// Where the reference trajectory is placed in space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OriginPolicy {
    /// At tracking start the trajectory is translated (not rotated) so that
    /// it starts at the vehicle's position (as the paper flew).
    #[default]
    CurrentPosition,
    /// The trajectory is in absolute inertial coordinates.
    Absolute,
}

/// Why a command is a failsafe command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailsafeReason {
    /// The state had a non-finite component (not latched: the next valid
    /// state is controlled normally).
    NonFiniteState,
    /// The attitude is upside down (`Gamma_z ~ -1`): heading undefined (not latched).
    UpsideDown,
    /// [`Controller::failsafe`] was called (latched).
    Requested,
}

impl FailsafeReason {
    /// A short human-readable reason.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::NonFiniteState => "state has a non-finite component",
            Self::UpsideDown => "attitude upside down",
            Self::Requested => "failsafe requested",
        }
    }
}

/// The reference tracked at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Time along the trajectory, s (0 before tracking, clamped to the
    /// duration after it).
    pub trajectory_time: f64,
    /// Desired position `p_d`, m, inertial (origin applied). Outside
    /// tracking: the hold point (not the position hold's internal stop
    /// reference).
    pub position: Vector3<f64>,
    /// Reference velocity `sigma_dot_r`, m/s, inertial (zero outside tracking).
    pub velocity: Vector3<f64>,
    /// Desired heading `psi_d`, rad (unwrapped: continuous over time).
    pub heading: f64,
    /// Desired reduced attitude `Gamma_p` (unit, body frame).
    pub reduced_attitude: Vector3<f64>,
}

/// Tracking errors at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    /// `e_p = p_d - p`, m, inertial (outside tracking: the hold point
    /// minus `p`, the hold error).
    pub position: Vector3<f64>,
    /// `e_v = v_d - v`, m/s, inertial.
    pub velocity: Vector3<f64>,
    /// Heading error `psi_d - psi` wrapped to `(-pi, pi]`, rad.
    pub heading: f64,
}

/// Internal signals of one step, for logs and plots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnostics {
    /// Desired acceleration `a_d`, m/s^2, inertial (incl. altitude integral).
    pub acceleration: Vector3<f64>,
    /// Measured heading `psi` (unwrapped), rad.
    pub heading: f64,
    /// Measured heading rate `omega_psi`, rad/s.
    pub heading_rate: f64,
    /// Desired heading rate `omega_psi_d` of eq. (omegapsid), rad/s.
    pub heading_rate_desired: f64,
    /// Hysteretic sign `h_psi`.
    pub hysteresis: f64,
    /// Combined velocity rates `(v_dot_cx, v_dot_cz)` of eqs. (vcx, vcz), m/s^2.
    pub combined_rates: (f64, f64),
    /// Unclamped `(Gamma_xd, Gamma_yd, Gamma_zd)` before clamping and normalisation.
    pub gamma_desired: Vector3<f64>,
}

/// The command computed for one measured state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// The state's time, s.
    pub time: f64,
    /// Mode the controller was in for this step.
    pub mode: Mode,
    /// Flapping frequency, Hz, within the vehicle's range.
    pub flap_hz: f64,
    /// Rudder angle, rad, within `+-rudder_max_rad`.
    pub rudder_rad: f64,
    /// Elevator angle, rad, within `+-elevator_max_rad`.
    pub elevator_rad: f64,
    /// The reference tracked.
    pub reference: Reference,
    /// The tracking errors.
    pub errors: Errors,
    /// Internal signals.
    pub diagnostics: Diagnostics,
    /// Set when this is a failsafe command.
    pub failsafe: Option<FailsafeReason>,
}

/// The tracking controller of section IV (see the module docs of
/// [`crate::control`] for the laws and the departures from the paper).
///
/// Pure and allocation-free per [`Controller::step`]. The trajectory is
/// shared read-only (`Arc`).
#[derive(Debug, Clone)]
pub struct Controller {
    trajectory: Arc<Trajectory>,
    gains: Gains,
    vehicle: VehicleParams,
    origin_policy: OriginPolicy,
    // derived constants
    roll_sign: f64,
    pitch_sign: f64,
    hover_hz: f64,
    // state
    mode: Mode,
    origin: Vector3<f64>,
    track_start: f64,
    hold_point: Vector3<f64>,
    // position hold (Holding with `hold_reference_bandwidth_rad_per_s` > 0):
    // on for this hold, its start (global time, s), the reference velocity
    // (m/s) and acceleration (m/s^2) handed over, inertial
    hold_xy: bool,
    hold_start: f64,
    hold_velocity: Vector3<f64>,
    hold_acceleration: Vector3<f64>,
    // the last measured position, m, inertial (a hold from stabilising)
    last_position: Vector3<f64>,
    last_time: Option<f64>,
    reset_filters: bool,
    vd_filter: VectorFilter,
    // command filter of the desired reduced attitude (its rate is the
    // inner loop's rate feed-forward)
    gamma_filter: VectorFilter,
    psi_filter: SecondOrderFilter,
    wpsi_filter: SecondOrderFilter,
    hysteresis: Hysteresis,
    psi_d: f64,
    psi_meas: f64,
    z_integral: f64,
    xy_integral: Vector3<f64>,
    observer: DisturbanceObserver,
    // the previous step's measured velocity (m/s), thrust axis R e3 and
    // flapping estimate (Hz), the flap command issued then (Hz)
    obs_prev_velocity: Vector3<f64>,
    obs_prev_thrust_axis: Vector3<f64>,
    obs_flap_estimate_hz: f64,
    obs_flap_command_hz: f64,
}

fn sign_or_one(v: f64) -> f64 {
    if v < 0.0 { -1.0 } else { 1.0 }
}

fn tanh3(v: &Vector3<f64>, s: f64) -> Vector3<f64> {
    Vector3::new((s * v.x).tanh(), (s * v.y).tanh(), (s * v.z).tanh())
}

/// The stop reference of the position hold, relative to the hold point:
/// offset (m), velocity (m/s) and acceleration (m/s^2), inertial, `tau` s
/// after the hand-over, per axis
/// `o(tau) = (v tau + c tau^2) e^(-w tau)`, `c = (a + 2 w v) / 2`: the
/// response of the critically damped third-order system
/// `o''' = -3 w o'' - 3 w^2 o' - w^3 o` from `(0, v, a)`, so position,
/// velocity and acceleration are continuous at the hand-over and the offset
/// returns to 0 (a reference still moving at the end overshoots the point by
/// at most about `0.84 |v| / w` and comes back). `w` in rad/s, > 0;
/// `tau >= 0` s.
fn stop_reference(
    v: &Vector3<f64>,
    a: &Vector3<f64>,
    w: f64,
    tau: f64,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let e = (-w * tau).exp();
    let c = (a + v * (2.0 * w)) * 0.5;
    // o' = (v + b tau - w c tau^2) e, b = 2 c - w v
    let b = c * 2.0 - v * w;
    let o = (v * tau + c * (tau * tau)) * e;
    let o1 = (v + b * tau - c * (w * tau * tau)) * e;
    // o'' = (b - w v - (2 w c + w b) tau + w^2 c tau^2) e
    let o2 = (b - v * w - (c * (2.0 * w) + b * w) * tau + c * (w * w * tau * tau)) * e;
    (o, o1, o2)
}

impl Controller {
    /// A controller for `trajectory` with `gains` and the controller's model
    /// of the vehicle. Starts in [`Mode::Stabilising`]; the hold point is
    /// the first measured position. Errors name the gain or vehicle field.
    pub fn new(
        trajectory: Arc<Trajectory>,
        gains: Gains,
        vehicle: VehicleParams,
    ) -> Result<Self, InvalidInput> {
        gains.validate()?;
        crate::error::require_positive("vehicle.mass_kg", vehicle.mass_kg)?;
        crate::error::require_positive("vehicle.gravity_m_per_s2", vehicle.gravity_m_per_s2)?;
        crate::error::require_positive(
            "vehicle.thrust_coefficient_n_per_hz2",
            vehicle.thrust_coefficient_n_per_hz2,
        )?;
        for (name, v) in [
            ("flap_frequency_min_hz", vehicle.flap_frequency_min_hz),
            ("flap_frequency_max_hz", vehicle.flap_frequency_max_hz),
            ("rudder_max_rad", vehicle.rudder_max_rad),
            ("elevator_max_rad", vehicle.elevator_max_rad),
        ] {
            crate::error::require_non_negative(&format!("vehicle.{name}"), v)?;
        }
        if vehicle.flap_frequency_max_hz < vehicle.flap_frequency_min_hz {
            return Err(InvalidInput::new(
                "vehicle.flap_frequency_max_hz",
                "must be >= flap_frequency_min_hz",
            ));
        }
        for (name, v) in [
            (
                "vehicle.vertical_drag_n_s2_per_m2",
                vehicle.vertical_drag_n_s2_per_m2,
            ),
            (
                "vehicle.tail_flap_torque_n_m_per_hz2_rad",
                vehicle.tail_flap_torque_n_m_per_hz2_rad,
            ),
        ] {
            for (axis, c) in ["x", "y", "z"].iter().zip(v) {
                crate::error::require_finite(&format!("{name}.{axis}"), c)?;
            }
        }
        let hover_hz = vehicle.hover_frequency_hz();
        // eq. (tau_theta): tau_x = -(k_tau,x sgn(v_z) v_x^2 + k_flap,x f^2) theta_rud;
        // at hover the deflection-to-torque gain is -k_flap f_hover^2.
        let f2 = hover_hz * hover_hz;
        let eff = |k_flap: f64, k_vel: f64| {
            let b = -k_flap * f2;
            if b != 0.0 {
                sign_or_one(b)
            } else {
                sign_or_one(-k_vel)
            }
        };
        let roll_sign = eff(
            vehicle.tail_flap_torque_n_m_per_hz2_rad[0],
            vehicle.tail_velocity_torque_n_m_s2_per_m2_rad[0],
        );
        let pitch_sign = eff(
            vehicle.tail_flap_torque_n_m_per_hz2_rad[1],
            vehicle.tail_velocity_torque_n_m_s2_per_m2_rad[1],
        );
        let wn = gains.filter_natural_frequency_rad_per_s;
        let zeta = gains.filter_damping;
        let delta = gains.hysteresis_delta;
        let observer = DisturbanceObserver::new(
            gains.disturbance_observer_bandwidth_rad_per_s,
            gains.disturbance_observer_limit_m_per_s2,
        );
        Ok(Self {
            trajectory,
            gains,
            vehicle,
            origin_policy: OriginPolicy::CurrentPosition,
            roll_sign,
            pitch_sign,
            hover_hz,
            mode: Mode::Stabilising,
            origin: Vector3::zeros(),
            track_start: 0.0,
            hold_point: Vector3::zeros(),
            hold_xy: false,
            hold_start: 0.0,
            hold_velocity: Vector3::zeros(),
            hold_acceleration: Vector3::zeros(),
            last_position: Vector3::zeros(),
            last_time: None,
            reset_filters: true,
            vd_filter: VectorFilter::new(wn, zeta),
            gamma_filter: VectorFilter::new(wn, zeta),
            psi_filter: SecondOrderFilter::new(wn, zeta),
            wpsi_filter: SecondOrderFilter::new(wn, zeta),
            hysteresis: Hysteresis::new(delta, 1.0),
            psi_d: 0.0,
            psi_meas: 0.0,
            z_integral: 0.0,
            xy_integral: Vector3::zeros(),
            observer,
            obs_prev_velocity: Vector3::zeros(),
            obs_prev_thrust_axis: Vector3::z(),
            obs_flap_estimate_hz: hover_hz,
            obs_flap_command_hz: hover_hz,
        })
    }

    /// Sets the origin policy used by the next [`Self::begin_tracking`].
    pub fn set_origin_policy(&mut self, policy: OriginPolicy) {
        self.origin_policy = policy;
    }

    /// The origin policy.
    pub fn origin_policy(&self) -> OriginPolicy {
        self.origin_policy
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The gains.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The controller's vehicle model.
    pub fn vehicle(&self) -> &VehicleParams {
        &self.vehicle
    }

    /// The reference trajectory (untranslated).
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// The trajectory origin offset in use, m (zero for absolute coordinates).
    pub fn origin(&self) -> Vector3<f64> {
        self.origin
    }

    /// Global time at which tracking started, s (meaningful once tracking).
    pub fn tracking_start(&self) -> f64 {
        self.track_start
    }

    /// Starts tracking at global time `time` (s); with
    /// [`OriginPolicy::CurrentPosition`] the trajectory is translated so it
    /// starts at `position` (m). Ignored in [`Mode::Failsafe`].
    pub fn begin_tracking(&mut self, time: f64, position: Vector3<f64>) {
        if self.mode == Mode::Failsafe {
            return;
        }
        self.origin = match self.origin_policy {
            OriginPolicy::CurrentPosition => position - self.trajectory.position(0.0),
            OriginPolicy::Absolute => Vector3::zeros(),
        };
        self.track_start = time;
        self.mode = Mode::Tracking;
        self.hold_xy = false;
        self.reset_filters = true;
    }

    /// Holds at the current reference position (global time `time`, s).
    /// With `hold_reference_bandwidth_rad_per_s > 0` (the paper preset) the
    /// hold is in 3-D: from tracking, the reference point at `time`, reached
    /// along the stop reference from the reference velocity and
    /// acceleration at `time` (commands continuous, filters not reset);
    /// from stabilising, the last measured horizontal position at the
    /// altitude already held. With 0, the altitude of that point only
    /// (attitude level, horizontal velocity damped). Ignored in
    /// [`Mode::Failsafe`] and while already holding (the hold in progress
    /// goes on).
    pub fn hold(&mut self, time: f64) {
        match self.mode {
            Mode::Failsafe | Mode::Holding => {}
            Mode::Tracking => {
                let t = (time - self.track_start).clamp(0.0, self.trajectory.duration());
                let s = self.trajectory.eval(t);
                self.enter_hold(time, s.position + self.origin, s.velocity, s.acceleration);
            }
            Mode::Stabilising => {
                let mut p = self.hold_point;
                if self.last_time.is_some() {
                    p.x = self.last_position.x;
                    p.y = self.last_position.y;
                }
                self.enter_hold(time, p, Vector3::zeros(), Vector3::zeros());
                self.reset_filters = true;
            }
        }
    }

    /// Switches to [`Mode::Holding`] at global time `time` (s) on `point`
    /// (m) with the reference velocity `v` (m/s) and acceleration `a`
    /// (m/s^2) handed over (inertial).
    fn enter_hold(&mut self, time: f64, point: Vector3<f64>, v: Vector3<f64>, a: Vector3<f64>) {
        self.hold_point = point;
        self.hold_xy = self.gains.hold_reference_bandwidth_rad_per_s > 0.0;
        self.hold_start = time;
        self.hold_velocity = v;
        self.hold_acceleration = a;
        self.mode = Mode::Holding;
        if !self.hold_xy {
            self.reset_filters = true;
        }
    }

    /// Latches the failsafe mode.
    pub fn failsafe(&mut self) {
        self.mode = Mode::Failsafe;
    }

    /// The failsafe command (neutral surfaces, descent thrust) at `time`.
    pub fn failsafe_command(&self, time: f64, reason: FailsafeReason) -> Command {
        let v = &self.vehicle;
        let f = (self.gains.failsafe_thrust_fraction.sqrt() * self.hover_hz)
            .clamp(v.flap_frequency_min_hz, v.flap_frequency_max_hz);
        Command {
            time,
            mode: Mode::Failsafe,
            flap_hz: f,
            rudder_rad: 0.0,
            elevator_rad: 0.0,
            reference: Reference {
                trajectory_time: 0.0,
                position: self.hold_point,
                velocity: Vector3::zeros(),
                heading: self.psi_d,
                reduced_attitude: Vector3::z(),
            },
            errors: Errors {
                position: Vector3::zeros(),
                velocity: Vector3::zeros(),
                heading: 0.0,
            },
            diagnostics: Diagnostics {
                acceleration: Vector3::zeros(),
                heading: self.psi_meas,
                heading_rate: 0.0,
                heading_rate_desired: 0.0,
                hysteresis: self.hysteresis.value(),
                combined_rates: (0.0, 0.0),
                gamma_desired: Vector3::z(),
            },
            failsafe: Some(reason),
        }
    }

    /// The controller's model acceleration, m/s^2, inertial, for thrust
    /// `k_tf f2 / m` along `axis` at velocity `v`: gravity and the same drag
    /// model the force demand compensates (vertical-frame `x` coefficient
    /// horizontally on the ground speed, `z` coefficient vertically).
    fn model_acceleration(&self, f2: f64, axis: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        let p = &self.vehicle;
        let m = p.mass_kg;
        let kdx = p.vertical_drag_n_s2_per_m2[0] / m;
        let kdz = p.vertical_drag_n_s2_per_m2[2] / m;
        let speed_h = v.x.hypot(v.y);
        axis * (p.thrust_coefficient_n_per_hz2 * f2 / m)
            - Vector3::new(
                kdx * speed_h * v.x,
                kdx * speed_h * v.y,
                p.gravity_m_per_s2 + kdz * v.z.abs() * v.z,
            )
    }

    /// Advances the disturbance observer to this measurement (no-op when
    /// it is off) and returns its estimate. The flapping frequency applied
    /// over the last interval is the first-order actuator model (time
    /// constant of the controller's vehicle) driven by the last command.
    fn observe(
        &mut self,
        state: &MeasuredState,
        thrust_axis: &Vector3<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        if self.gains.disturbance_observer_bandwidth_rad_per_s <= 0.0 {
            return Vector3::zeros();
        }
        // a long gap (failsafe, dropped states): restart the velocity
        // estimate, keep the disturbance estimate
        // (dt is finite and >= 0 here: the time was checked by `step`)
        if !self.observer.is_initialised() || dt <= 0.0 || dt > 0.25 {
            if !self.observer.is_initialised() || dt > 0.25 {
                self.observer.reset(state.velocity);
                self.obs_prev_velocity = state.velocity;
                self.obs_prev_thrust_axis = *thrust_axis;
            }
            return self.observer.estimate();
        }
        let tau = self.vehicle.flap_time_constant_s;
        let decay = if tau > 0.0 { (-dt / tau).exp() } else { 0.0 };
        let f0 = self.obs_flap_estimate_hz;
        let f1 = self.obs_flap_command_hz + (f0 - self.obs_flap_command_hz) * decay;
        let f2 = 0.5 * (f0 * f0 + f1 * f1);
        let a0 = self.model_acceleration(f2, &self.obs_prev_thrust_axis, &self.obs_prev_velocity);
        let a1 = self.model_acceleration(f2, thrust_axis, &state.velocity);
        self.observer
            .update(&state.velocity, &((a0 + a1) * 0.5), dt);
        self.obs_flap_estimate_hz = f1;
        self.obs_prev_velocity = state.velocity;
        self.obs_prev_thrust_axis = *thrust_axis;
        self.observer.estimate()
    }

    /// The current disturbance estimate of the outer loop, m/s^2, inertial
    /// (zero when the observer is off).
    pub fn disturbance_estimate(&self) -> Vector3<f64> {
        self.observer.estimate()
    }

    /// One control step for the state measured at global time `time` (s,
    /// non-decreasing across calls). Allocation-free.
    pub fn step(&mut self, state: &MeasuredState, time: f64) -> Command {
        if !(state.is_finite() && time.is_finite()) {
            return self.failsafe_command(time, FailsafeReason::NonFiniteState);
        }
        if self.mode == Mode::Failsafe {
            return self.failsafe_command(time, FailsafeReason::Requested);
        }
        let q = &state.attitude;
        let gamma = q.inverse_transform_vector(&Vector3::z());
        let Some(psi_wrapped) = heading_from_attitude(q) else {
            return self.failsafe_command(time, FailsafeReason::UpsideDown);
        };
        let omega_psi = heading_rate(&gamma, &state.angular_velocity);

        let dt = match self.last_time {
            None => {
                self.hold_point = state.position;
                self.psi_meas = psi_wrapped;
                self.psi_d = psi_wrapped;
                0.0
            }
            Some(t0) => (time - t0).max(0.0),
        };
        self.last_time = Some(time);
        self.last_position = state.position;
        self.psi_meas = unwrap_angle(self.psi_meas, psi_wrapped);
        let psi = self.psi_meas;
        let thrust_axis = q.transform_vector(&Vector3::z());
        let d_hat = self.observe(state, &thrust_axis, dt);
        // the hand-over to holding, at the trajectory's end time
        let duration = self.trajectory.duration();
        if self.mode == Mode::Tracking && time - self.track_start > duration {
            let s = self.trajectory.eval(duration);
            let t_end = self.track_start + duration;
            self.enter_hold(t_end, s.position + self.origin, s.velocity, s.acceleration);
        }
        let g = &self.gains;
        let v = &self.vehicle;
        let m = v.mass_kg;

        // --- reference
        let tracking = self.mode == Mode::Tracking;
        // the position hold flies the tracking law on the stop reference
        let hold_xy = self.mode == Mode::Holding && self.hold_xy;
        let controlled = tracking || hold_xy;
        let (t_traj, p_d, sigma_dot, sigma_ddot, sigma_dot_lead) = if tracking {
            let t = (time - self.track_start).clamp(0.0, duration);
            let s = self.trajectory.eval(t);
            let t_lead = t + g.feedforward_lead_s;
            let lead = if g.feedforward_lead_s <= 0.0 {
                s.velocity
            } else if t_lead > duration && g.hold_reference_bandwidth_rad_per_s > 0.0 {
                // the lead looks past the end into the position hold's stop
                // reference, so the filter input is continuous at the hand-over
                let end = self.trajectory.eval(duration);
                stop_reference(
                    &end.velocity,
                    &end.acceleration,
                    g.hold_reference_bandwidth_rad_per_s,
                    t_lead - duration,
                )
                .1
            } else {
                self.trajectory.eval(t_lead).velocity
            };
            (
                t,
                s.position + self.origin,
                s.velocity,
                s.acceleration,
                lead,
            )
        } else if hold_xy {
            let w = g.hold_reference_bandwidth_rad_per_s;
            let tau = (time - self.hold_start).max(0.0);
            let (o, o1, o2) = stop_reference(&self.hold_velocity, &self.hold_acceleration, w, tau);
            let lead = if g.feedforward_lead_s > 0.0 {
                stop_reference(
                    &self.hold_velocity,
                    &self.hold_acceleration,
                    w,
                    tau + g.feedforward_lead_s,
                )
                .1
            } else {
                o1
            };
            (duration, self.hold_point + o, o1, o2, lead)
        } else {
            let z = Vector3::zeros();
            (0.0, self.hold_point, z, z, z)
        };

        // --- outer loop (section IV-A), eqs. (ep), (vd), (ev), (dotv)
        let mut e_p = p_d - state.position;
        if !controlled {
            // stabilising / the paper's holding: altitude only
            e_p.x = 0.0;
            e_p.y = 0.0;
        }
        let kp = &g.position_gain;
        let kv = &g.velocity_gain;
        let v_d = sigma_dot + kp.component_mul(&tanh3(&e_p, g.velocity_tanh_scale_per_m));
        if self.reset_filters {
            let d_fb = kp.component_mul(&e_p.map(|e| {
                let t = (g.velocity_tanh_scale_per_m * e).tanh();
                g.velocity_tanh_scale_per_m * (1.0 - t * t)
            }));
            // rate of v_d = sigma_ddot + K_p s (1 - tanh^2) (sigma_dot - v)
            let mut e_v_dot = sigma_dot - state.velocity;
            if !controlled {
                e_v_dot.x = 0.0;
                e_v_dot.y = 0.0;
            }
            self.vd_filter
                .reset(v_d, sigma_ddot + d_fb.component_mul(&e_v_dot));
        }
        // the filter sees the reference velocity `feedforward_lead_s` ahead,
        // so v_dot_d anticipates the attitude and actuator lag
        self.vd_filter
            .update(v_d + (sigma_dot_lead - sigma_dot), dt);
        let v_dot_d = self.vd_filter.rate();
        let mut e_v = v_d - state.velocity;
        if !controlled {
            e_v.x = 0.0;
            e_v.y = 0.0;
        }
        let mut a_d = v_dot_d
            + kv.component_mul(&kp.map(|k| 1.0 / k))
                .component_mul(&tanh3(&e_p, g.acceleration_tanh_scale_per_m))
            + kv.component_mul(&tanh3(&e_v, 1.0));
        // hover modes: the paper leaves the horizontal motion free; with
        // `hover_velocity_gain` > 0 the horizontal velocity is damped
        // (not in the paper)
        let hover_damping = !controlled && g.hover_velocity_gain > 0.0;
        if !controlled {
            a_d.x = -g.hover_velocity_gain * state.velocity.x;
            a_d.y = -g.hover_velocity_gain * state.velocity.y;
        }
        let i_lim = if g.altitude_integral_gain > 0.0 {
            g.altitude_integral_limit_m_per_s2 / g.altitude_integral_gain
        } else {
            0.0
        };
        self.z_integral = (self.z_integral + e_p.z * dt).clamp(-i_lim, i_lim);
        a_d.z += g.altitude_integral_gain * self.z_integral;
        if controlled && g.horizontal_integral_gain > 0.0 {
            let lim = g.altitude_integral_limit_m_per_s2 / g.horizontal_integral_gain;
            self.xy_integral.x = (self.xy_integral.x + e_p.x * dt).clamp(-lim, lim);
            self.xy_integral.y = (self.xy_integral.y + e_p.y * dt).clamp(-lim, lim);
            a_d.x += g.horizontal_integral_gain * self.xy_integral.x;
            a_d.y += g.horizontal_integral_gain * self.xy_integral.y;
        } else {
            self.xy_integral = Vector3::zeros();
        }

        // disturbance compensation (not in the paper): the observer's
        // estimate of the unmodelled acceleration is cancelled in the force
        // demand (horizontal only while tracking: the stabilising mode leaves
        // the horizontal position free)
        a_d.z -= d_hat.z;
        if controlled || hover_damping {
            a_d.x -= d_hat.x;
            a_d.y -= d_hat.y;
        }

        // --- heading subsystem (eqs. epsi, omegapsid, HHlaw1-2, gammay)
        let kdx = v.vertical_drag_n_s2_per_m2[0] / m;
        let kdz = v.vertical_drag_n_s2_per_m2[2] / m;
        let v_h = Vector3::new(state.velocity.x, state.velocity.y, 0.0);
        let speed_h = v_h.norm();
        // horizontal force demand per unit mass: a_d plus drag compensation
        let c_x = a_d.x + kdx * speed_h * v_h.x;
        let c_y = a_d.y + kdx * speed_h * v_h.y;
        if tracking {
            let target = match g.heading_reference {
                HeadingReference::DesiredVelocity => {
                    if v_d.x.hypot(v_d.y) >= g.heading_speed_min_m_per_s {
                        Some(v_d.y.atan2(v_d.x))
                    } else {
                        None
                    }
                }
                HeadingReference::ForceDemand => {
                    if c_x.hypot(c_y) >= g.heading_demand_min_m_per_s2 {
                        let (sh, ch) = psi.sin_cos();
                        let along = ch * c_x + sh * c_y;
                        // A demand behind the current heading that the
                        // backward tilt (gamma_x_max) and the drag can meet
                        // keeps the heading line instead of turning around.
                        let back_capacity =
                            v.gravity_m_per_s2 * g.gamma_x_max.max(0.0) + kdx * speed_h * speed_h;
                        let mut t = c_y.atan2(c_x);
                        if along < 0.0 && c_x.hypot(c_y) <= back_capacity {
                            t += std::f64::consts::PI;
                        }
                        Some(t)
                    } else {
                        None
                    }
                }
            };
            if let Some(t) = target {
                self.psi_d = unwrap_angle(self.psi_d, t);
            }
        }
        if !controlled {
            self.psi_d = unwrap_angle(self.psi_d, psi);
        }
        // (position hold: psi_d stays at its hand-over value)
        let psi_d = self.psi_d;
        if self.reset_filters {
            self.psi_filter.reset(psi_d, 0.0);
        }
        self.psi_filter.update(psi_d, dt);
        let psi_dot_d = self.psi_filter.rate();
        let delta = psi_d - psi;
        let h_before = self.hysteresis.value();
        let h = self.hysteresis.update(delta);
        let root = (1.0 - delta.cos()).max(0.0).sqrt();
        let omega_psi_d = psi_dot_d + g.heading_gain * h * root;
        if self.reset_filters || h != h_before {
            // the paper's reset on a jump of omega_psi_d
            self.wpsi_filter.reset(omega_psi_d, 0.0);
        }
        self.wpsi_filter.update(omega_psi_d, dt);
        let omega_dot_psi_d = self.wpsi_filter.rate();
        let e_omega = omega_psi_d - omega_psi;
        let gamma_yd = if controlled {
            let raw = match g.gamma_y_law {
                GammaYLaw::Robust => {
                    // yaw dynamics omega_psi_dot = -L Gamma_y, L in [l_min, l_max]
                    let f =
                        g.heading_rate_gain / (2.0 * g.heading_gain) * h * root + omega_dot_psi_d;
                    -f / g.gamma_bound_max
                        - (1.0 / g.gamma_bound_min - 1.0 / g.gamma_bound_max)
                            * e_omega.signum()
                            * f.abs()
                        - g.heading_rate_gain / g.gamma_bound_min * e_omega
                }
                GammaYLaw::HeadingError => -g.heading_gain * h * root,
            };
            // lateral acceleration through the sideways thrust component:
            // V a_y = -(k_tf f^2 / m) Gamma_y ~ -v_dot_cz Gamma_y
            let (sh, ch) = psi.sin_cos();
            let lat = -sh * c_x + ch * c_y;
            let vcz = (a_d.z + v.gravity_m_per_s2).max(0.1 * v.gravity_m_per_s2);
            // position hold: the heading law fades out as (1 + w tau) e^(-w tau)
            // (C1 at the hand-over) and the lateral tilt takes the whole
            // lateral demand; at hover the wind vane has no airspeed, so
            // Gamma_y moves the vehicle sideways and no longer turns it
            let (heading_weight, lateral_weight) = if hold_xy {
                let wt = g.hold_reference_bandwidth_rad_per_s * (time - self.hold_start).max(0.0);
                let f = (1.0 + wt) * (-wt).exp();
                (f, 1.0 - f * (1.0 - g.lateral_feedforward))
            } else {
                (1.0, g.lateral_feedforward)
            };
            heading_weight * raw - lateral_weight * lat / vcz
        } else if hover_damping {
            // the lateral part of the damping demand, by the sideways tilt
            let (sh, ch) = psi.sin_cos();
            let lat = -sh * c_x + ch * c_y;
            let vcz = (a_d.z + v.gravity_m_per_s2).max(0.1 * v.gravity_m_per_s2);
            -lat / vcz
        } else {
            0.0
        };

        // --- vertical-frame accelerations and positional inputs (IV-A)
        let (sp, cp) = psi.sin_cos();
        let vvx = cp * state.velocity.x + sp * state.velocity.y;
        let vz = state.velocity.z;
        let v_dot_cx = if controlled || hover_damping {
            // eq. (vcx) with the signed projection of a_d on the measured heading
            let ax_v = cp * a_d.x + sp * a_d.y;
            ax_v + kdx * vvx.abs() * vvx
        } else {
            0.0
        };
        let v_dot_cz =
            (a_d.z + v.gravity_m_per_s2 + kdz * vz.abs() * vz).max(0.1 * v.gravity_m_per_s2);
        let n = v_dot_cx.hypot(v_dot_cz);
        let gamma_xd = -v_dot_cx / n;
        let gamma_zd = v_dot_cz / n;
        let gx = gamma_xd.clamp(g.gamma_x_min, g.gamma_x_max);
        let gamma_yd = gamma_yd.clamp(-g.gamma_y_max, g.gamma_y_max);
        let gamma_raw = Vector3::new(gamma_xd, gamma_yd, gamma_zd);
        // normalisation (IV-D)
        let gamma_p = Vector3::new(gx, gamma_yd, gamma_zd).normalize();

        // thrust: vertical force balance with the measured tilt
        let gz_meas = gamma.z.max(0.5);
        let f2 = m * v_dot_cz / (v.thrust_coefficient_n_per_hz2 * gz_meas);
        let flap = f2
            .max(0.0)
            .sqrt()
            .clamp(v.flap_frequency_min_hz, v.flap_frequency_max_hz);

        // --- inner attitude law (IV-D) in torque space, mapped by the
        // deflection-to-torque sign of eq. (tau_theta)
        // pitch-rate feed-forward (not in the paper): the pitch component of
        // the body rate that turns the reduced attitude along Gamma_p,
        // omega_d = Gamma_p_dot x Gamma_p, enters the elevator's damping
        // term (the rudder's keeps the body rate alone)
        if self.reset_filters {
            self.gamma_filter.reset(gamma_p, Vector3::zeros());
        }
        self.gamma_filter.update(gamma_p, dt);
        let pitch_rate_d = if g.attitude_rate_feedforward > 0.0 && (controlled || hover_damping) {
            self.gamma_filter.rate().cross(&gamma_p).y * g.attitude_rate_feedforward
        } else {
            0.0
        };
        let w = Vector3::new(
            state.angular_velocity.x,
            state.angular_velocity.y - pitch_rate_d,
            state.angular_velocity.z,
        );
        let u_roll = g.rudder_gain * (gamma_p.y * gamma.z - gamma_p.z * gamma.y)
            - g.rudder_rate_damping * w.x;
        let u_pitch = g.elevator_gain * (gamma_p.z * gamma.x - gamma_p.x * gamma.z)
            - g.elevator_rate_damping * w.y;
        let rudder = (self.roll_sign * u_roll).clamp(-v.rudder_max_rad, v.rudder_max_rad);
        let elevator = (self.pitch_sign * u_pitch).clamp(-v.elevator_max_rad, v.elevator_max_rad);

        self.obs_flap_command_hz = flap;
        self.reset_filters = false;
        // outside tracking the reported reference is the hold point at rest
        // (the position hold's stop reference shapes the law only), so the
        // reported position error is the hold error
        let (p_out, v_out) = if tracking {
            (p_d, sigma_dot)
        } else {
            (self.hold_point, Vector3::zeros())
        };
        Command {
            time,
            mode: self.mode,
            flap_hz: flap,
            rudder_rad: rudder,
            elevator_rad: elevator,
            reference: Reference {
                trajectory_time: t_traj,
                position: p_out,
                velocity: v_out,
                heading: psi_d,
                reduced_attitude: gamma_p,
            },
            errors: Errors {
                position: p_out - state.position,
                velocity: e_v,
                heading: wrap_angle(delta),
            },
            diagnostics: Diagnostics {
                acceleration: a_d,
                heading: psi,
                heading_rate: omega_psi,
                heading_rate_desired: omega_psi_d,
                hysteresis: h,
                combined_rates: (v_dot_cx, v_dot_cz),
                gamma_desired: gamma_raw,
            },
            failsafe: None,
        }
    }
}
