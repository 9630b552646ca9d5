//! The transport-independent state machine of one tracking-control session
//! (the core of the `TrackControl` stream; `api::control` only converts wire
//! messages and runs the clock).
//!
//! Principal types: [`Session`] (one per stream, owns its controller and its
//! metrics), [`SessionConfig`] (validated start configuration),
//! [`StateSample`] (one measured state as received), [`SessionCommand`] (the
//! answer to one state), [`SessionEnd`] (the summary), and the
//! [`ControlLaw`] trait the controller implements.
//!
//! ## Rules
//!
//! - Every state passed to [`Session::on_state`] gets exactly one command
//!   ([`CommandTrigger::State`]), echoing its sequence number, with
//!   `valid_until = sample time + command_validity_s`. The session never emits a command by itself except
//!   the single failsafe of [`Session::on_watchdog`] and the single final
//!   command of [`Session::drain`] (server shutdown).
//! - A state is *bad* when a value is missing or non-finite, the quaternion
//!   norm is further than `quaternion_norm_tolerance` from 1, its sequence
//!   number is not greater than the last good state's, or its sample time is
//!   not greater than the last good state's; or when it is outside the
//!   server's plausible envelope ([`StateEnvelope`], set by the server, not
//!   the client): position further than `max_position_m` from the origin,
//!   speed above `max_speed_m_per_s`, body rate above `max_angular_rate_rad_per_s`
//!   (speed and rate only where the state's own values are used), sequence
//!   above [`MAX_SEQUENCE`] or more than `max_sequence_jump` ahead of the
//!   last good sequence. The last two keep a session from being wedged: a
//!   good state can advance the sequence by at most the jump and never to
//!   `u64::MAX`, so a state carrying `2^64 - 1` is refused as bad instead of
//!   making every later state "not greater". A bad state is answered with a
//!   failsafe command (neutral surfaces, descent throttle, see
//!   [`failsafe_actuators`]) and a reason; it does not advance the
//!   controller, the sequence or the clock. The `max_bad_states`-th bad
//!   state (counted over the whole session) ends the session
//!   ([`EndReason::BadStates`]) after its failsafe answer.
//! - Watchdog: when no state arrives within `watchdog_timeout_s` of the
//!   previous one (or of the session start), the transport calls
//!   [`Session::on_watchdog`]: one failsafe command, then the end
//!   ([`EndReason::Watchdog`]). That command ([`CommandTrigger::Watchdog`])
//!   answers no state: its sequence and sample time are the last good
//!   state's (0 if none), `valid_until = sample time + the server-measured
//!   gap + command_validity_s`.
//! - Every command says what sent it ([`SessionCommand::trigger`]) and,
//!   exactly when it is a failsafe, why ([`SessionCommand::failsafe_cause`],
//!   [`FailsafeCause`], with the words in `failsafe_reason`): a bad state
//!   ([`FailsafeCause::BadState`], or [`FailsafeCause::NonFiniteState`] when
//!   a component is not finite), the controller's own failsafe
//!   ([`FailsafeCause::UpsideDown`]), the abort, the watchdog, the shutdown.
//! - Start modes: stabilise for `stabilise_duration_s` of sample time from
//!   the first good state, then track; track immediately; or stabilise until
//!   [`ClientAction::BeginTracking`] (which at any time (re)starts tracking
//!   from the next good state, origin placed again). [`ClientAction::Hold`]
//!   holds the current reference point from the next good state and cancels
//!   a pending automatic start.
//! - Drain (server shutdown, [`Session::drain`]): one final command, then
//!   the end ([`EndReason::ServerShutdown`]). With [`DrainMode::Hold`] the
//!   controller is switched to holding ([`ControlLaw::hold`]: the current
//!   reference point when tracking, else the point it already holds) and
//!   stepped once more on the last good state it had (no time advance), so
//!   the command is a HOLDING one computed by the session's own controller;
//!   with [`DrainMode::Failsafe`], or when no good state came yet, after an
//!   abort or when the controller's answer is not usable, it is a failsafe
//!   (cause [`FailsafeCause::ServerShutdown`], after an abort too; the
//!   controller's cause when its answer was a failsafe),
//!   whose `failsafe_reason` starts with [`SHUTDOWN_REASON`]; a HOLDING
//!   command has no failsafe cause or reason. Like the watchdog's, the
//!   command ([`CommandTrigger::Shutdown`]) answers no state: the last good
//!   state's sequence and sample time (0 if none), `valid_until = sample
//!   time + the server-measured gap + command_validity_s`.
//! - Abort: after [`ClientAction::Abort`] nothing reaches the controller:
//!   every later state (good or bad) is answered with a failsafe command
//!   (cause [`FailsafeCause::ClientAbort`], reason `aborted by the client`),
//!   and the session stays open until the client closes its stream, which
//!   ends it [`EndReason::Aborted`] (also with no state after the abort).
//!   If no state comes within the watchdog timeout, the watchdog's failsafe
//!   (cause [`FailsafeCause::ClientAbort`]) is sent and the end is still
//!   [`EndReason::Aborted`]; a drain sends its failsafe
//!   ([`FailsafeCause::ServerShutdown`]). States after an abort are not
//!   counted as bad states (the vehicle is already in failsafe); one that
//!   passes the checks moves the last good sequence and time on. Why the
//!   session does not end after the first failsafe answer: a vehicle in
//!   flight needs a failsafe command at every control step of its descent,
//!   and each is valid only `command_validity_s` past its state's sample
//!   time (default 0.1 s); a session that ended after one would leave the
//!   vehicle on expired commands a tenth of a second after the abort, with
//!   no way back to the server's failsafe (a new session starts
//!   stabilising, not in failsafe), and the states already in flight at
//!   100-500 Hz would go unanswered, against the rule that every state
//!   gets exactly one command. The client knows when the vehicle is down
//!   or another controller has it, so it ends the session. A ground station
//!   that wants the failsafe without waiting for its next sample sends the
//!   abort followed by its latest state. Why not a command answering the
//!   abort itself: every command must echo a state's sequence number and
//!   carry a `valid_until` on the client's clock, which only a state
//!   provides (the watchdog's failsafe is the one exception, when no state
//!   exists). Other actions after an abort are ignored
//!   ([`ActionOutcome::Ignored`]).
//! - [`Session::on_action`] says how each action was taken
//!   ([`ActionOutcome`]): accepted, ignored after an abort, or rejected
//!   where it would not apply (a begin-tracking while a hold waits for the
//!   next state: the hold wins); the transport acknowledges it.
//! - State estimation ([`SessionConfig::state_estimation`]): with
//!   [`StateEstimation::Estimator`] a state needs only its position and
//!   attitude (and its angular velocity when the body rate is taken from it,
//!   [`BodyRate::Gyro`]); its velocity is ignored. Each good state updates
//!   the session's [`StateEstimator`] (inline, no heap), the controller gets
//!   the estimate predicted `lead_s` past the sample time, and after its step
//!   the estimator gets the command's flapping frequency and the
//!   controller's disturbance estimate (model-aided prediction). Bad states
//!   do not reach the estimator; a gap of more than
//!   [`ESTIMATOR_RESTART_GAP_S`] restarts it. The metrics then compare the
//!   reference with the estimated position.
//! - A good state is answered without heap allocation (failsafe answers
//!   format their reason); `tests/it/metrics_alloc.rs` checks it.
//! - Metrics: every good state answered in tracking mode is pushed into a
//!   [`TrackingAccumulator`] (reference position and velocity against the
//!   measured position); the report is in [`SessionEnd`].
//!
//! ```
//! use fwav::session::{Session, SessionConfig, StateSample, ControlLaw, ControlStep, LawMode, TrackingSetup};
//! use fwav::trajectory::{Segment, Trajectory};
//! use nalgebra::{Quaternion, Vector3};
//!
//! // A stand-in law that always commands hover (the real one is `control`).
//! struct Hover;
//! impl ControlLaw for Hover {
//!     fn step(&mut self, s: &fwav::session::ValidState) -> ControlStep {
//!         ControlStep { flap_frequency_hz: 11.0, ..ControlStep::at_rest(s.position) }
//!     }
//!     fn begin_tracking(&mut self, _s: &fwav::session::ValidState, _setup: TrackingSetup) {}
//!     fn hold(&mut self, _s: &fwav::session::ValidState) {}
//!     fn mode(&self) -> LawMode { LawMode::Stabilising }
//! }
//! let line = Trajectory::new(vec![Segment::new(10.0, [vec![0.0, 0.4], vec![], vec![]])]).unwrap();
//! let mut session = Session::new(SessionConfig::new(line), Hover);
//! let state = StateSample {
//!     sequence: 7,
//!     sample_time_s: 1.0,
//!     position: Some(Vector3::zeros()),
//!     velocity: Some(Vector3::zeros()),
//!     attitude: Some(Quaternion::identity()),
//!     angular_velocity: Some(Vector3::zeros()),
//! };
//! let out = session.on_state(&state);
//! assert_eq!(out.command.sequence, 7);
//! assert!((out.command.valid_until_s - 1.1).abs() < 1e-12);
//! assert!(out.end.is_none());
//! ```

mod output;

pub use output::{NormalizedChannels, OutputKind, OutputMapping, PwmPulses};

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::control::{
    Controller, EstimatorConfig, EstimatorInput, FailsafeReason, MeasuredState, Mode, ModelAid,
    StateEstimator,
};
use crate::error::{Compact, InvalidInput, require_non_negative, require_positive};
use crate::metrics::{TrackingAccumulator, TrackingReport, decompose};
use crate::trajectory::Trajectory;
use crate::vehicle::VehicleParams;

/// Longest accepted watchdog timeout, s (a longer one would hold a session
/// slot for an hour without a state).
pub const MAX_WATCHDOG_TIMEOUT_S: f64 = 3600.0;

/// The `failsafe_reason` of the command answering the first state after an
/// abort.
pub const ABORT_REASON: &str = "aborted by the client";

/// Largest accepted sequence number (`i64::MAX`: also safe for clients
/// with signed 64-bit integers). With [`StateEnvelope::max_sequence_jump`]
/// it keeps a session from being wedged by a huge sequence number.
pub const MAX_SEQUENCE: u64 = i64::MAX as u64;

/// The `failsafe_reason` of the final command sent when the server shuts
/// down ([`Session::drain`]).
pub const SHUTDOWN_REASON: &str = "server shutting down";

/// The plausible envelope of a vehicle state, set by the server operator
/// (not by the client): a state outside it is a bad state. Defaults: 1 km
/// from the origin, 50 m/s, 50 rad/s, sequence jumps of at most 10^6.
///
/// ```
/// use fwav::session::StateEnvelope;
/// let e = StateEnvelope::default();
/// assert_eq!((e.max_position_m, e.max_speed_m_per_s, e.max_angular_rate_rad_per_s), (1000.0, 50.0, 50.0));
/// assert_eq!(e.max_sequence_jump, 1_000_000);
/// assert!(e.validate().is_ok());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateEnvelope {
    /// Largest distance of a position from the inertial origin, m (> 0).
    pub max_position_m: f64,
    /// Largest speed `|v|`, m/s (> 0).
    pub max_speed_m_per_s: f64,
    /// Largest body rate `|omega|`, rad/s (> 0).
    pub max_angular_rate_rad_per_s: f64,
    /// Largest step of the sequence number over the last good state's (>= 1).
    pub max_sequence_jump: u64,
}

impl Default for StateEnvelope {
    fn default() -> Self {
        Self {
            max_position_m: 1000.0,
            max_speed_m_per_s: 50.0,
            max_angular_rate_rad_per_s: 50.0,
            max_sequence_jump: 1_000_000,
        }
    }
}

impl StateEnvelope {
    /// Checks every value (paths are the field names).
    pub fn validate(&self) -> Result<(), InvalidInput> {
        require_positive("max_position_m", self.max_position_m)?;
        require_positive("max_speed_m_per_s", self.max_speed_m_per_s)?;
        require_positive(
            "max_angular_rate_rad_per_s",
            self.max_angular_rate_rad_per_s,
        )?;
        if self.max_sequence_jump == 0 {
            return Err(InvalidInput::new(
                "max_sequence_jump",
                "must be >= 1, got 0",
            ));
        }
        Ok(())
    }
}

/// What the final command of a session is when the server shuts down
/// ([`Session::drain`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DrainMode {
    /// A HOLDING command from the session's controller (default).
    #[default]
    Hold,
    /// A failsafe command (neutral surfaces, descent throttle).
    Failsafe,
}

impl std::str::FromStr for DrainMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "hold" => Ok(Self::Hold),
            "failsafe" => Ok(Self::Failsafe),
            other => Err(format!(
                "drain mode must be hold or failsafe, got {other:?}"
            )),
        }
    }
}

/// Fraction of the hover flapping frequency commanded in failsafe (a slow
/// descent), clamped to the vehicle's frequency range.
pub const FAILSAFE_HOVER_FRACTION: f64 = 0.9;

/// Where the controller's body rate comes from with
/// [`StateEstimation::Estimator`]: the control module's type, re-exported
/// (`Estimated`: the estimator's attitude filter; `Gyro`: the state's
/// `angular_velocity` as sent, e.g. an onboard gyro).
pub use crate::control::flight::BodyRate;

/// Largest accepted estimator lead, s.
pub const MAX_ESTIMATOR_LEAD_S: f64 = 1.0;

/// A gap between good states longer than this (s of sample time) restarts
/// the session's estimator (its prediction over the gap is not trusted).
pub const ESTIMATOR_RESTART_GAP_S: f64 = 0.25;

/// Server-side state estimation of a session (`SessionStart.state_estimation`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum StateEstimation {
    /// The states as sent (velocity and angular velocity required).
    #[default]
    None,
    /// Position and attitude through a [`StateEstimator`] (model-aided when
    /// `config.model_aided`, with the session's vehicle model and the
    /// controller's disturbance estimate as input); the state's velocity is
    /// ignored, its angular velocity too unless `body_rate` is
    /// [`BodyRate::Gyro`]. The controller sees the estimate at the sample
    /// time plus `config.lead_s` (its clock runs `lead_s` ahead of the
    /// samples); commands echo the sample time.
    Estimator {
        /// The estimator's configuration.
        config: EstimatorConfig,
        /// Source of the body rate.
        body_rate: BodyRate,
    },
}

/// Checks an estimator configuration for a session: every field of
/// [`EstimatorConfig::validate`] and `lead_s <= MAX_ESTIMATOR_LEAD_S`
/// (paths are the field names).
pub fn validate_estimator_config(c: &EstimatorConfig) -> Result<(), InvalidInput> {
    c.validate()?;
    if c.lead_s > MAX_ESTIMATOR_LEAD_S {
        return Err(InvalidInput::new(
            "lead_s",
            format!("must be at most {MAX_ESTIMATOR_LEAD_S} s, got {}", c.lead_s),
        ));
    }
    Ok(())
}

/// A measured state as received: every field may be missing or bad; the
/// session checks it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateSample {
    /// Client sequence number (strictly increasing).
    pub sequence: u64,
    /// Sample time on the client's clock, s (strictly increasing).
    pub sample_time_s: f64,
    /// Position, m, inertial.
    pub position: Option<Vector3<f64>>,
    /// Velocity, m/s, inertial.
    pub velocity: Option<Vector3<f64>>,
    /// Attitude (body to inertial), not yet normalised.
    pub attitude: Option<Quaternion<f64>>,
    /// Angular velocity, rad/s, body frame.
    pub angular_velocity: Option<Vector3<f64>>,
}

/// A checked state handed to the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidState {
    /// Sample time, s (client clock).
    pub time: f64,
    /// Position, m, inertial.
    pub position: Vector3<f64>,
    /// Velocity, m/s, inertial.
    pub velocity: Vector3<f64>,
    /// Attitude (body to inertial), normalised.
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity, rad/s, body frame.
    pub angular_velocity: Vector3<f64>,
}

/// The controller's own mode (failsafe is the session's business).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawMode {
    /// Reduced-attitude hold, altitude held.
    Stabilising,
    /// Tracking the reference.
    Tracking,
    /// Holding the final or a requested reference point.
    Holding,
}

/// Mode reported with a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandMode {
    /// See [`LawMode::Stabilising`].
    Stabilising,
    /// See [`LawMode::Tracking`].
    Tracking,
    /// See [`LawMode::Holding`].
    Holding,
    /// Failsafe: neutral surfaces, descent throttle.
    Failsafe,
}

impl From<LawMode> for CommandMode {
    fn from(m: LawMode) -> Self {
        match m {
            LawMode::Stabilising => Self::Stabilising,
            LawMode::Tracking => Self::Tracking,
            LawMode::Holding => Self::Holding,
        }
    }
}

/// Where the reference goes at tracking start: the controller's own type,
/// re-exported (one enum for the controller, the closed loop and the
/// session; the wire conversion is in `api::control`).
pub use crate::control::OriginPolicy;

/// What the session does first.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum StartMode {
    /// Stabilise for this long (s of sample time from the first good state), then track.
    StabiliseThenTrack(f64),
    /// Track from the first state.
    #[default]
    TrackImmediately,
    /// Stabilise until the client asks to begin tracking.
    WaitForBegin,
}

/// Passed to [`ControlLaw::begin_tracking`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingSetup {
    /// Origin policy.
    pub origin: OriginPolicy,
    /// Sample time at which tracking starts (reference time 0), s.
    pub start_time: f64,
}

/// One controller output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStep {
    /// Controller mode.
    pub mode: LawMode,
    /// Flapping frequency, Hz.
    pub flap_frequency_hz: f64,
    /// Rudder angle, rad.
    pub rudder_rad: f64,
    /// Elevator angle, rad.
    pub elevator_rad: f64,
    /// Reference time along the trajectory, s.
    pub trajectory_time_s: f64,
    /// Desired position p_d (origin applied), m.
    pub reference_position: Vector3<f64>,
    /// Reference velocity, m/s.
    pub reference_velocity: Vector3<f64>,
    /// Desired heading, rad.
    pub reference_heading: f64,
    /// Desired reduced attitude Gamma_p.
    pub reference_reduced_attitude: Vector3<f64>,
    /// Velocity error e_v = v_d - v, m/s.
    pub velocity_error: Vector3<f64>,
    /// Heading error psi_d - psi wrapped to (-pi, pi], rad.
    pub heading_error: f64,
    /// Set when the controller itself answered in failsafe (e.g. an
    /// upside-down attitude); the command is then a failsafe with this reason.
    pub failsafe_reason: Option<&'static str>,
}

impl ControlStep {
    /// A neutral output holding `position` (zero actuators, zero errors,
    /// Gamma_p = e3), for building outputs field by field.
    pub fn at_rest(position: Vector3<f64>) -> Self {
        Self {
            mode: LawMode::Stabilising,
            flap_frequency_hz: 0.0,
            rudder_rad: 0.0,
            elevator_rad: 0.0,
            trajectory_time_s: 0.0,
            reference_position: position,
            reference_velocity: Vector3::zeros(),
            reference_heading: 0.0,
            reference_reduced_attitude: Vector3::z(),
            velocity_error: Vector3::zeros(),
            heading_error: 0.0,
            failsafe_reason: None,
        }
    }
}

/// What a session needs of a controller. `step` must not allocate.
pub trait ControlLaw {
    /// One control step at the state's sample time.
    fn step(&mut self, state: &ValidState) -> ControlStep;
    /// Switches to tracking (origin placed per `setup`).
    fn begin_tracking(&mut self, state: &ValidState, setup: TrackingSetup);
    /// Holds the current reference point.
    fn hold(&mut self, state: &ValidState);
    /// The current mode.
    fn mode(&self) -> LawMode;
    /// Failsafe actuators `(flap Hz, rudder rad, elevator rad)`: neutral
    /// surfaces and a descent throttle. Default: [`failsafe_actuators`].
    fn failsafe(&self, vehicle: &VehicleParams) -> (f64, f64, f64) {
        failsafe_actuators(vehicle)
    }
    /// The law's estimate of the unmodelled acceleration, m/s^2, inertial
    /// (the input of a model-aided estimator). Default: zero.
    fn disturbance_estimate(&self) -> Vector3<f64> {
        Vector3::zeros()
    }
}

impl ControlLaw for Controller {
    fn step(&mut self, state: &ValidState) -> ControlStep {
        let m = MeasuredState {
            position: state.position,
            velocity: state.velocity,
            attitude: state.attitude,
            angular_velocity: state.angular_velocity,
        };
        let c = Controller::step(self, &m, state.time);
        ControlStep {
            mode: match c.mode {
                Mode::Stabilising => LawMode::Stabilising,
                Mode::Tracking => LawMode::Tracking,
                // The session never latches the controller's failsafe; a
                // failsafe answer is flagged by `failsafe_reason` below.
                Mode::Holding | Mode::Failsafe => LawMode::Holding,
            },
            flap_frequency_hz: c.flap_hz,
            rudder_rad: c.rudder_rad,
            elevator_rad: c.elevator_rad,
            trajectory_time_s: c.reference.trajectory_time,
            reference_position: c.reference.position,
            reference_velocity: c.reference.velocity,
            reference_heading: c.reference.heading,
            reference_reduced_attitude: c.reference.reduced_attitude,
            velocity_error: c.errors.velocity,
            heading_error: c.errors.heading,
            failsafe_reason: c.failsafe.map(|r| r.as_str()),
        }
    }
    fn begin_tracking(&mut self, state: &ValidState, setup: TrackingSetup) {
        self.set_origin_policy(setup.origin);
        Controller::begin_tracking(self, setup.start_time, state.position);
    }
    fn hold(&mut self, state: &ValidState) {
        Controller::hold(self, state.time);
    }
    fn mode(&self) -> LawMode {
        match Controller::mode(self) {
            Mode::Stabilising => LawMode::Stabilising,
            Mode::Tracking => LawMode::Tracking,
            Mode::Holding | Mode::Failsafe => LawMode::Holding,
        }
    }
    fn failsafe(&self, _vehicle: &VehicleParams) -> (f64, f64, f64) {
        let c = self.failsafe_command(0.0, FailsafeReason::Requested);
        (c.flap_hz, c.rudder_rad, c.elevator_rad)
    }
    fn disturbance_estimate(&self) -> Vector3<f64> {
        Controller::disturbance_estimate(self)
    }
}

/// A client's explicit command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClientAction {
    /// Start tracking now.
    BeginTracking,
    /// Hold the current reference point.
    Hold,
    /// Failsafe from the next state on, until the session ends.
    Abort,
}

/// How a session took a [`ClientAction`] ([`Session::on_action`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionOutcome {
    /// Taken: it shows from the next command on (begin-tracking and hold at
    /// the next good state, abort at the next state).
    Accepted,
    /// Does not apply now; the session goes on unchanged. The text says why.
    Rejected(&'static str),
    /// After an abort (or the end): nothing is done. The text says why.
    Ignored(&'static str),
}

/// Why a command is a failsafe (`SessionCommand::failsafe_cause`; the
/// wire's `FailsafeCause`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailsafeCause {
    /// The state was bad (missing value, quaternion norm, stale sequence or
    /// sample time, outside the plausible envelope).
    BadState,
    /// The state had a non-finite component (also a bad state), or the
    /// controller produced a non-finite command.
    NonFiniteState,
    /// The controller found the attitude upside down (heading undefined).
    UpsideDown,
    /// The client aborted.
    ClientAbort,
    /// No state within the watchdog timeout.
    Watchdog,
    /// The server is shutting down (drain mode failsafe, or no good state to
    /// hold on).
    ServerShutdown,
    /// A state after the session ended.
    SessionEnded,
}

impl FailsafeCause {
    /// The label of the `fwav_control_failsafes_total` metric.
    pub fn label(self) -> &'static str {
        match self {
            Self::BadState => "bad_state",
            Self::NonFiniteState => "non_finite_state",
            Self::UpsideDown => "upside_down",
            Self::ClientAbort => "aborted",
            Self::Watchdog => "watchdog",
            Self::ServerShutdown => "server_shutdown",
            Self::SessionEnded => "session_ended",
        }
    }

    /// The cause of a controller's own failsafe, from its reason
    /// ([`ControlStep::failsafe_reason`]).
    pub fn of_controller(reason: &str) -> Self {
        if reason == FailsafeReason::UpsideDown.as_str() {
            Self::UpsideDown
        } else if reason == FailsafeReason::NonFiniteState.as_str() {
            Self::NonFiniteState
        } else {
            Self::BadState
        }
    }
}

/// What made the session send a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandTrigger {
    /// It answers a state ([`Session::on_state`]).
    State,
    /// The watchdog ([`Session::on_watchdog`]); answers no state.
    Watchdog,
    /// The server shutdown ([`Session::drain`]); answers no state.
    Shutdown,
}

/// Why a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// The client closed its stream.
    ClientClosed,
    /// The client aborted (and then closed its stream, or its states
    /// stopped for the watchdog timeout).
    Aborted,
    /// No state within the watchdog timeout.
    Watchdog,
    /// Too many bad states.
    BadStates,
    /// The server is shutting down.
    ServerShutdown,
    /// The client broke the protocol (a second start, a message that does
    /// not decode); set by the transport ([`Session::finish`]).
    ProtocolError,
}

/// The validated configuration of a session.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionConfig {
    /// Reference trajectory.
    pub trajectory: Trajectory,
    /// Vehicle model of the controller (also the actuator ranges).
    pub vehicle: VehicleParams,
    /// Start behaviour.
    pub start_mode: StartMode,
    /// Origin policy.
    pub origin: OriginPolicy,
    /// Longest allowed gap between state arrivals, s (in (0, 3600]). Default 0.5.
    pub watchdog_timeout_s: f64,
    /// Command validity horizon, s (> 0). Default 0.1.
    pub command_validity_s: f64,
    /// Output mapping.
    pub output: OutputMapping,
    /// Bad states that end the session (>= 1). Default 10.
    pub max_bad_states: u32,
    /// Tolerance on `| ||q|| - 1 |` (>= 0). Default 0.01.
    pub quaternion_norm_tolerance: f64,
    /// Label for logs.
    pub label: String,
    /// Server-side state estimation. Default [`StateEstimation::None`].
    pub state_estimation: StateEstimation,
    /// The plausible envelope of states (the server's, not the client's).
    /// Default [`StateEnvelope::default`].
    pub envelope: StateEnvelope,
}

impl SessionConfig {
    /// Defaults around `trajectory`: default vehicle, track immediately,
    /// current-position origin, watchdog 0.5 s, validity 0.1 s, physical
    /// output, 10 bad states, quaternion tolerance 0.01.
    pub fn new(trajectory: Trajectory) -> Self {
        Self {
            trajectory,
            vehicle: VehicleParams::default(),
            start_mode: StartMode::TrackImmediately,
            origin: OriginPolicy::CurrentPosition,
            watchdog_timeout_s: 0.5,
            command_validity_s: 0.1,
            output: OutputMapping::default(),
            max_bad_states: 10,
            quaternion_norm_tolerance: 0.01,
            label: String::new(),
            state_estimation: StateEstimation::None,
            envelope: StateEnvelope::default(),
        }
    }

    /// Checks every value; errors name the `SessionStart` field.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        self.vehicle.validate()?;
        if let StartMode::StabiliseThenTrack(d) = self.start_mode {
            require_non_negative("stabilise_duration_s", d)?;
        }
        require_positive("watchdog_timeout_s", self.watchdog_timeout_s)?;
        if self.watchdog_timeout_s > MAX_WATCHDOG_TIMEOUT_S {
            return Err(InvalidInput::new(
                "watchdog_timeout_s",
                format!(
                    "must be at most {MAX_WATCHDOG_TIMEOUT_S} s, got {}",
                    self.watchdog_timeout_s
                ),
            ));
        }
        require_positive("command_validity_s", self.command_validity_s)?;
        if self.max_bad_states == 0 {
            return Err(InvalidInput::new("max_bad_states", "must be >= 1, got 0"));
        }
        require_non_negative("quaternion_norm_tolerance", self.quaternion_norm_tolerance)?;
        if self.quaternion_norm_tolerance >= 1.0 {
            return Err(InvalidInput::new(
                "quaternion_norm_tolerance",
                format!("must be < 1, got {}", self.quaternion_norm_tolerance),
            ));
        }
        self.output.validate().map_err(|e| e.within("output"))?;
        if let StateEstimation::Estimator { config, .. } = &self.state_estimation {
            validate_estimator_config(config).map_err(|e| e.within("state_estimation"))?;
            ModelAid::from_vehicle(&self.vehicle)?;
        }
        Ok(())
    }
}

/// The answer to one state (or the watchdog's failsafe).
#[derive(Debug, Clone, PartialEq)]
pub struct SessionCommand {
    /// Echoed sequence number.
    pub sequence: u64,
    /// The state's sample time, s.
    pub sample_time_s: f64,
    /// Do not apply after this client time, s.
    pub valid_until_s: f64,
    /// Mode.
    pub mode: CommandMode,
    /// Flapping frequency, Hz, within the vehicle's range.
    pub flap_frequency_hz: f64,
    /// Rudder, rad, within +-rudder_max_rad.
    pub rudder_rad: f64,
    /// Elevator, rad, within +-elevator_max_rad.
    pub elevator_rad: f64,
    /// Normalized channels (normalized and PWM output kinds).
    pub normalized: Option<NormalizedChannels>,
    /// PWM pulses (PWM output kind).
    pub pwm: Option<PwmPulses>,
    /// The controller output behind the command (`None` for failsafes
    /// without a controller step).
    pub step: Option<ControlStep>,
    /// Position error e = p_d - p, m (zero in failsafe).
    pub position_error: Vector3<f64>,
    /// Along-track error, m.
    pub along_track_m: f64,
    /// Cross-track error, m.
    pub cross_track_m: f64,
    /// Why the command is a failsafe, in words (empty otherwise).
    pub failsafe_reason: String,
    /// Why the command is a failsafe (`Some` exactly when `mode` is
    /// [`CommandMode::Failsafe`]).
    pub failsafe_cause: Option<FailsafeCause>,
    /// What made the session send it.
    pub trigger: CommandTrigger,
}

/// The summary sent last.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionEnd {
    /// Why.
    pub reason: EndReason,
    /// Detail.
    pub message: String,
    /// Tracking errors over the tracking phase.
    pub report: TrackingReport,
    /// States received (good and bad).
    pub states_received: u64,
    /// Commands sent (including failsafes).
    pub commands_sent: u64,
    /// Bad states.
    pub bad_states: u64,
}

/// The result of one state.
#[derive(Debug, Clone, PartialEq)]
pub struct StateOutcome {
    /// The command answering it.
    pub command: SessionCommand,
    /// `Some` when the session ends after this command.
    pub end: Option<SessionEnd>,
}

/// Largest `| ||q|| - 1 |` taken as "unit up to rounding" (a few ulps).
pub const UNIT_NORM_ROUNDING: f64 = 4.0 * f64::EPSILON;

/// `q / n` (`n = ||q||`), except that a quaternion that is unit up to
/// rounding ([`UNIT_NORM_ROUNDING`]) is taken as it is: dividing by a norm
/// of `1 +- 2 eps` only flips last bits, and keeping them makes the stream
/// bit-transparent to a client that sends normalised quaternions (the
/// streamed flight equals the in-process one bit for bit).
fn normalise(q: Quaternion<f64>, n: f64) -> UnitQuaternion<f64> {
    if (n - 1.0).abs() <= UNIT_NORM_ROUNDING {
        UnitQuaternion::new_unchecked(q)
    } else {
        UnitQuaternion::from_quaternion(q)
    }
}

/// Neutral surfaces and a descent throttle
/// ([`FAILSAFE_HOVER_FRACTION`] of hover, within the range), Hz and rad.
pub fn failsafe_actuators(vehicle: &VehicleParams) -> (f64, f64, f64) {
    let hover = vehicle.hover_frequency_hz();
    let f = if hover.is_finite() {
        (FAILSAFE_HOVER_FRACTION * hover)
            .clamp(vehicle.flap_frequency_min_hz, vehicle.flap_frequency_max_hz)
    } else {
        vehicle.flap_frequency_min_hz
    };
    (f, 0.0, 0.0)
}

/// One session: configuration, controller, counters and metrics.
#[derive(Debug)]
pub struct Session<C> {
    config: SessionConfig,
    controller: C,
    metrics: TrackingAccumulator,
    last_sequence: Option<u64>,
    last_time: Option<f64>,
    /// The last good state as the controller saw it (for the drain).
    last_state: Option<ValidState>,
    first_time: Option<f64>,
    begin_requested: bool,
    hold_requested: bool,
    abort_requested: bool,
    /// States answered in failsafe since the abort.
    abort_answers: u64,
    tracking_started: bool,
    states_received: u64,
    commands_sent: u64,
    bad_states: u64,
    ended: bool,
    estimator: Option<(StateEstimator, BodyRate)>,
}

impl<C: ControlLaw> Session<C> {
    /// A session over a validated configuration (see
    /// [`SessionConfig::validate`]) and its controller. (An estimator
    /// configuration that does not validate leaves the session without
    /// estimator: the states are used as sent.)
    pub fn new(config: SessionConfig, controller: C) -> Self {
        let estimator = match config.state_estimation {
            StateEstimation::Estimator {
                config: c,
                body_rate,
            } => StateEstimator::with_vehicle(c, &config.vehicle)
                .ok()
                .map(|e| (e, body_rate)),
            StateEstimation::None => None,
        };
        Self {
            estimator,
            config,
            controller,
            metrics: TrackingAccumulator::new(),
            last_sequence: None,
            last_time: None,
            last_state: None,
            first_time: None,
            begin_requested: false,
            hold_requested: false,
            abort_requested: false,
            abort_answers: 0,
            tracking_started: false,
            states_received: 0,
            commands_sent: 0,
            bad_states: 0,
            ended: false,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SessionConfig {
        &self.config
    }

    /// The controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// Whether the session has ended (no further input is accepted).
    pub fn is_ended(&self) -> bool {
        self.ended
    }

    /// Whether the client aborted and the session has not ended: every
    /// state is answered in failsafe until the client closes, the watchdog
    /// fires or the server drains.
    pub fn is_aborting(&self) -> bool {
        self.abort_requested && !self.ended
    }

    /// The tracking report so far.
    pub fn report(&self) -> TrackingReport {
        self.metrics.report()
    }

    fn check(&self, s: &StateSample) -> Result<ValidState, (FailsafeCause, String)> {
        use FailsafeCause::{BadState, NonFiniteState};
        let tol = self.config.quaternion_norm_tolerance;
        if !s.sample_time_s.is_finite() {
            return Err((
                NonFiniteState,
                format!("sample_time_s is not finite ({})", Compact(s.sample_time_s)),
            ));
        }
        if s.sequence > MAX_SEQUENCE {
            return Err((
                BadState,
                format!(
                    "sequence {} is above the largest accepted sequence {MAX_SEQUENCE}",
                    s.sequence
                ),
            ));
        }
        if let Some(last) = self.last_sequence {
            if s.sequence <= last {
                return Err((
                    BadState,
                    format!(
                        "sequence {} is not greater than the last good sequence {last} (duplicate or old)",
                        s.sequence
                    ),
                ));
            }
            let jump = self.config.envelope.max_sequence_jump;
            if s.sequence - last > jump {
                return Err((
                    BadState,
                    format!(
                        "sequence {} is more than {jump} ahead of the last good sequence {last}",
                        s.sequence
                    ),
                ));
            }
        }
        if let Some(last) = self.last_time
            && s.sample_time_s <= last
        {
            return Err((
                BadState,
                format!(
                    "sample_time_s {} is not after the last good sample time {} (time going backwards)",
                    Compact(s.sample_time_s),
                    Compact(last)
                ),
            ));
        }
        let vec = |name: &str,
                   v: Option<Vector3<f64>>|
         -> Result<Vector3<f64>, (FailsafeCause, String)> {
            let v = v.ok_or_else(|| (BadState, format!("{name} is missing")))?;
            if v.iter().all(|c| c.is_finite()) {
                Ok(v)
            } else {
                Err((NonFiniteState, format!("{name} is not finite")))
            }
        };
        let env = &self.config.envelope;
        let within = |name: &str, v: Vector3<f64>, max: f64, unit: &str| {
            // hypot: no overflow for finite components (1e300 stays 1e300)
            let n = v.x.hypot(v.y).hypot(v.z);
            if n <= max {
                Ok(v)
            } else {
                Err((
                    BadState,
                    format!(
                        "{name} has magnitude {} {unit}, outside the plausible envelope ({} {unit})",
                        Compact(n),
                        Compact(max)
                    ),
                ))
            }
        };
        let position = within(
            "position_m",
            vec("position_m", s.position)?,
            env.max_position_m,
            "m",
        )?;
        // With the estimator the velocity is ignored (and so is the body
        // rate unless it is taken from the state).
        let velocity = match self.estimator {
            Some(_) => Vector3::zeros(),
            None => within(
                "velocity_m_per_s",
                vec("velocity_m_per_s", s.velocity)?,
                env.max_speed_m_per_s,
                "m/s",
            )?,
        };
        let angular_velocity = match self.estimator {
            Some((_, BodyRate::Estimated)) => Vector3::zeros(),
            _ => within(
                "angular_velocity_rad_per_s",
                vec("angular_velocity_rad_per_s", s.angular_velocity)?,
                env.max_angular_rate_rad_per_s,
                "rad/s",
            )?,
        };
        let q = s
            .attitude
            .ok_or_else(|| (BadState, "attitude is missing".to_owned()))?;
        if !q.coords.iter().all(|c| c.is_finite()) {
            return Err((NonFiniteState, "attitude is not finite".to_owned()));
        }
        let n = q.norm();
        if (n - 1.0).abs() > tol {
            return Err((
                BadState,
                format!(
                    "attitude norm {} is further than {} from 1",
                    Compact(n),
                    Compact(tol)
                ),
            ));
        }
        Ok(ValidState {
            time: s.sample_time_s,
            position,
            velocity,
            attitude: normalise(q, n),
            angular_velocity,
        })
    }

    fn failsafe(
        &self,
        sequence: u64,
        time: f64,
        cause: FailsafeCause,
        reason: String,
    ) -> SessionCommand {
        let (f, r, e) = self.controller.failsafe(&self.config.vehicle);
        let (normalized, pwm) = self.config.output.map(&self.config.vehicle, f, r, e);
        SessionCommand {
            sequence,
            sample_time_s: time,
            valid_until_s: time + self.config.command_validity_s,
            mode: CommandMode::Failsafe,
            flap_frequency_hz: f,
            rudder_rad: r,
            elevator_rad: e,
            normalized,
            pwm,
            step: None,
            position_error: Vector3::zeros(),
            along_track_m: 0.0,
            cross_track_m: 0.0,
            failsafe_reason: reason,
            failsafe_cause: Some(cause),
            trigger: CommandTrigger::State,
        }
    }

    fn end(&mut self, reason: EndReason, message: String) -> SessionEnd {
        self.ended = true;
        SessionEnd {
            reason,
            message,
            report: self.metrics.report(),
            states_received: self.states_received,
            commands_sent: self.commands_sent,
            bad_states: self.bad_states,
        }
    }

    fn auto_start(&self, state: &ValidState, t0: f64) -> bool {
        match self.config.start_mode {
            StartMode::TrackImmediately => true,
            StartMode::StabiliseThenTrack(d) => state.time - t0 >= d,
            StartMode::WaitForBegin => false,
        }
    }

    /// Answers one state with exactly one command; see the module rules.
    /// After the end, every state gets a failsafe ("session ended").
    pub fn on_state(&mut self, s: &StateSample) -> StateOutcome {
        self.states_received += 1;
        let time_for_answer = if s.sample_time_s.is_finite() {
            s.sample_time_s
        } else {
            self.last_time.unwrap_or(0.0)
        };
        if self.ended {
            self.commands_sent += 1;
            return StateOutcome {
                command: self.failsafe(
                    s.sequence,
                    time_for_answer,
                    FailsafeCause::SessionEnded,
                    "session ended".into(),
                ),
                end: None,
            };
        }
        if self.abort_requested {
            // Every state after an abort is answered in failsafe and none
            // reaches the controller; the session stays open (module rules).
            // A state that passes the checks still moves the sequence and
            // clock on, so a later watchdog or drain command carries it.
            if let Ok(v) = self.check(s) {
                self.last_sequence = Some(s.sequence);
                self.last_time = Some(v.time);
            }
            self.commands_sent += 1;
            self.abort_answers += 1;
            let command = self.failsafe(
                s.sequence,
                time_for_answer,
                FailsafeCause::ClientAbort,
                ABORT_REASON.into(),
            );
            return StateOutcome { command, end: None };
        }
        let state = match self.check(s) {
            Ok(v) => v,
            Err((cause, reason)) => {
                self.bad_states += 1;
                self.commands_sent += 1;
                let command = self.failsafe(
                    s.sequence,
                    time_for_answer,
                    cause,
                    format!("bad state: {reason}"),
                );
                let end = (self.bad_states >= u64::from(self.config.max_bad_states)).then(|| {
                    self.end(
                        EndReason::BadStates,
                        format!(
                            "{} bad states (limit {}); last: {reason}",
                            self.bad_states, self.config.max_bad_states
                        ),
                    )
                });
                return StateOutcome { command, end };
            }
        };
        let sample_time = state.time;
        let previous_time = self.last_time;
        self.last_sequence = Some(s.sequence);
        self.last_time = Some(sample_time);
        let state = self.estimate(state, previous_time);
        let t0 = *self.first_time.get_or_insert(state.time);

        // Mode transitions requested by the client or the start mode.
        if self.hold_requested {
            self.hold_requested = false;
            self.begin_requested = false;
            // A hold also cancels an automatic start still to come.
            self.tracking_started = true;
            self.controller.hold(&state);
        } else if self.begin_requested || (!self.tracking_started && self.auto_start(&state, t0)) {
            self.begin_requested = false;
            self.tracking_started = true;
            self.controller.begin_tracking(
                &state,
                TrackingSetup {
                    origin: self.config.origin,
                    start_time: state.time,
                },
            );
        }

        self.last_state = Some(state);
        let step = self.controller.step(&state);
        if let Some((est, _)) = self.estimator.as_mut() {
            est.set_input(EstimatorInput {
                flap_command_hz: step.flap_frequency_hz,
                disturbance_m_per_s2: self.controller.disturbance_estimate(),
                rudder_command_rad: step.rudder_rad,
                elevator_command_rad: step.elevator_rad,
            });
        }
        self.commands_sent += 1;
        StateOutcome {
            command: self.answer(s.sequence, sample_time, &state, step),
            end: None,
        }
    }

    /// The command for one controller step on `state`, echoing `sequence`
    /// and `sample_time` (a failsafe when the step is not finite or the
    /// controller flagged one). Allocation-free unless it is a failsafe.
    fn answer(
        &mut self,
        sequence: u64,
        sample_time: f64,
        state: &ValidState,
        step: ControlStep,
    ) -> SessionCommand {
        let v = &self.config.vehicle;
        let finite = step.flap_frequency_hz.is_finite()
            && step.rudder_rad.is_finite()
            && step.elevator_rad.is_finite();
        if !finite {
            return self.failsafe(
                sequence,
                sample_time,
                FailsafeCause::NonFiniteState,
                "controller produced a non-finite command".into(),
            );
        }
        if let Some(why) = step.failsafe_reason {
            let mut command = self.failsafe(
                sequence,
                sample_time,
                FailsafeCause::of_controller(why),
                format!("controller: {why}"),
            );
            command.step = Some(step);
            return command;
        }
        let f = step
            .flap_frequency_hz
            .clamp(v.flap_frequency_min_hz, v.flap_frequency_max_hz);
        let r = step.rudder_rad.clamp(-v.rudder_max_rad, v.rudder_max_rad);
        let e = step
            .elevator_rad
            .clamp(-v.elevator_max_rad, v.elevator_max_rad);
        let (normalized, pwm) = self.config.output.map(v, f, r, e);
        let err = step.reference_position - state.position;
        let comps = if step.mode == LawMode::Tracking {
            self.metrics.push(
                step.trajectory_time_s,
                step.reference_position,
                step.reference_velocity,
                state.position,
            )
        } else {
            decompose(&err, [1.0, 0.0])
        };
        SessionCommand {
            sequence,
            sample_time_s: sample_time,
            valid_until_s: sample_time + self.config.command_validity_s,
            mode: step.mode.into(),
            flap_frequency_hz: f,
            rudder_rad: r,
            elevator_rad: e,
            normalized,
            pwm,
            step: Some(step),
            position_error: err,
            along_track_m: comps.along,
            cross_track_m: comps.cross,
            failsafe_reason: String::new(),
            failsafe_cause: None,
            trigger: CommandTrigger::State,
        }
    }

    /// The state the controller sees: `state` itself, or with the
    /// estimator its estimate at `state.time + lead_s` (restarted after a
    /// gap of more than [`ESTIMATOR_RESTART_GAP_S`] since `previous_time`).
    /// Allocation-free.
    fn estimate(&mut self, state: ValidState, previous_time: Option<f64>) -> ValidState {
        let Some((est, body_rate)) = self.estimator.as_mut() else {
            return state;
        };
        if previous_time.is_some_and(|p| state.time - p > ESTIMATOR_RESTART_GAP_S) {
            est.reset();
        }
        let e = est.update(state.time, state.position, state.attitude);
        ValidState {
            time: state.time + est.config().lead_s,
            position: e.position,
            velocity: e.velocity,
            attitude: e.attitude,
            angular_velocity: match body_rate {
                BodyRate::Estimated => e.angular_velocity,
                BodyRate::Gyro => state.angular_velocity,
            },
        }
    }

    /// Applies a client action and says how it was taken. Begin-tracking
    /// and hold take effect at the next good state; abort makes the answer
    /// to every later state a failsafe until the session ends (see the
    /// module rules). [`ActionOutcome::Ignored`] after the end or an abort;
    /// [`ActionOutcome::Rejected`] for a begin-tracking while a hold waits
    /// for the next good state (the hold would win); otherwise
    /// [`ActionOutcome::Accepted`].
    pub fn on_action(&mut self, action: ClientAction) -> ActionOutcome {
        if self.ended {
            return ActionOutcome::Ignored("the session has ended");
        }
        if self.abort_requested {
            return ActionOutcome::Ignored("the session was aborted");
        }
        match action {
            ClientAction::BeginTracking if self.hold_requested => {
                return ActionOutcome::Rejected(
                    "a HOLD is waiting for the next state and takes precedence; send BEGIN_TRACKING after the next command",
                );
            }
            ClientAction::BeginTracking => self.begin_requested = true,
            ClientAction::Hold => self.hold_requested = true,
            ClientAction::Abort => self.abort_requested = true,
        }
        ActionOutcome::Accepted
    }

    /// `(sequence, sample time, valid until)` of a command that answers no
    /// state, `gap_s` (server clock) after the last state arrived: the last
    /// good state's sequence and sample time (0 when none came), valid
    /// until that sample time + the gap + `command_validity_s`.
    fn unprompted(&self, gap_s: f64) -> (u64, f64, f64) {
        let seq = self.last_sequence.unwrap_or(0);
        let time = self.last_time.unwrap_or(0.0);
        let gap = if gap_s.is_finite() {
            gap_s.max(0.0)
        } else {
            0.0
        };
        (seq, time, time + gap + self.config.command_validity_s)
    }

    /// The watchdog expired after `gap_s` seconds (server clock) without a
    /// state: one failsafe command ([`CommandTrigger::Watchdog`], cause
    /// [`FailsafeCause::Watchdog`], or [`FailsafeCause::ClientAbort`] when an
    /// abort was waiting for a state), then the end ([`EndReason::Watchdog`],
    /// or [`EndReason::Aborted`] after an abort). It answers no state: see
    /// the module rules for its sequence and times.
    pub fn on_watchdog(&mut self, gap_s: f64) -> (SessionCommand, SessionEnd) {
        let (seq, time, valid_until) = self.unprompted(gap_s);
        let msg = format!(
            "no state for {gap_s:.3} s (watchdog {} s)",
            self.config.watchdog_timeout_s
        );
        self.commands_sent += 1;
        let (mut cmd, end) = if self.abort_requested {
            let cmd = self.failsafe(
                seq,
                time,
                FailsafeCause::ClientAbort,
                format!("{ABORT_REASON}; watchdog: {msg}"),
            );
            let end = self.end(
                EndReason::Aborted,
                format!("aborted by the client; {msg}, the watchdog's failsafe was sent"),
            );
            (cmd, end)
        } else {
            let cmd = self.failsafe(
                seq,
                time,
                FailsafeCause::Watchdog,
                format!("watchdog: {msg}"),
            );
            (cmd, self.end(EndReason::Watchdog, msg))
        };
        cmd.trigger = CommandTrigger::Watchdog;
        cmd.valid_until_s = valid_until;
        (cmd, end)
    }

    /// The server shuts down after `gap_s` seconds (server clock) since the
    /// last state arrived: the final command ([`CommandTrigger::Shutdown`];
    /// see the module rules on the drain: a HOLDING one carries no failsafe
    /// reason, a failsafe one [`SHUTDOWN_REASON`]), then the end
    /// ([`EndReason::ServerShutdown`]).
    pub fn drain(&mut self, mode: DrainMode, gap_s: f64) -> (SessionCommand, SessionEnd) {
        let (seq, time, valid_until) = self.unprompted(gap_s);
        self.commands_sent += 1;
        let held = match (mode, self.last_state, self.abort_requested || self.ended) {
            (DrainMode::Hold, Some(state), false) => {
                self.controller.hold(&state);
                let step = self.controller.step(&state);
                let mut cmd = self.answer(seq, time, &state, step);
                if cmd.mode == CommandMode::Failsafe {
                    cmd.failsafe_reason = format!("{SHUTDOWN_REASON}; {}", cmd.failsafe_reason);
                }
                Some(cmd)
            }
            _ => None,
        };
        let mut cmd = held.unwrap_or_else(|| {
            let why = if self.abort_requested {
                format!("{SHUTDOWN_REASON}; {ABORT_REASON}")
            } else if mode == DrainMode::Hold {
                format!("{SHUTDOWN_REASON}; no good state to hold on")
            } else {
                SHUTDOWN_REASON.to_owned()
            };
            self.failsafe(seq, time, FailsafeCause::ServerShutdown, why)
        });
        cmd.trigger = CommandTrigger::Shutdown;
        cmd.valid_until_s = valid_until;
        let message = format!(
            "the server is shutting down; final command in {} mode",
            match cmd.mode {
                CommandMode::Holding => "HOLDING",
                CommandMode::Failsafe => "FAILSAFE",
                CommandMode::Tracking => "TRACKING",
                CommandMode::Stabilising => "STABILISING",
            }
        );
        (cmd, self.end(EndReason::ServerShutdown, message))
    }

    /// The session ends for an outside reason (client closed, shutdown).
    /// After an abort, a client close ends it as [`EndReason::Aborted`]
    /// (the regular end of an aborted session).
    pub fn finish(&mut self, reason: EndReason, message: impl Into<String>) -> SessionEnd {
        if self.abort_requested && reason == EndReason::ClientClosed {
            let message = format!(
                "aborted by the client; {} state(s) answered in failsafe before the close ({})",
                self.abort_answers,
                message.into()
            );
            return self.end(EndReason::Aborted, message);
        }
        self.end(reason, message.into())
    }
}

#[cfg(test)]
mod tests;
