//! TrackControl's messages: a `SessionStart` to a validated
//! [`SessionConfig`] and its [`Controller`] ([`session_from_pb`], with
//! [`output_from_pb`] and [`state_estimation_from_pb`]), the published
//! start defaults ([`default_session_start_pb`]), states in
//! ([`state_from_pb`]), and commands, acknowledgements and the
//! [`SessionEnd`] out ([`command_to_pb`], [`action_result_to_pb`],
//! [`end_to_pb`]).

use std::sync::Arc;

use nalgebra::{Quaternion, Vector3};

use super::opt;
use crate::api::{ServiceContext, pb};
use crate::control::{Controller, EstimatorConfig, GainPreset, Gains};
use crate::error::InvalidInput;
use crate::session::{
    ActionOutcome, BodyRate, ClientAction, CommandMode, CommandTrigger, EndReason, FailsafeCause,
    OutputKind, OutputMapping, SessionCommand, SessionConfig, SessionEnd, StartMode,
    StateEstimation, StateSample, validate_estimator_config,
};

/// A ClientCommand's action from the wire (`None`: unspecified, or a
/// number this server does not know; the command is then `UNSUPPORTED`).
pub fn client_action_from_pb(action: i32) -> Option<ClientAction> {
    match pb::ClientAction::try_from(action) {
        Ok(pb::ClientAction::BeginTracking) => Some(ClientAction::BeginTracking),
        Ok(pb::ClientAction::Hold) => Some(ClientAction::Hold),
        Ok(pb::ClientAction::Abort) => Some(ClientAction::Abort),
        Ok(pb::ClientAction::Unspecified) | Err(_) => None,
    }
}

/// The acknowledgement of ClientCommand `c` on the wire: `taken` is its
/// action and how the session took it (`None`: not understood).
pub fn action_result_to_pb(
    c: &pb::ClientCommand,
    taken: Option<(ClientAction, ActionOutcome)>,
) -> pb::ActionResult {
    use pb::ActionResultCode as Code;
    let (result, message) = match taken {
        None => (
            Code::Unsupported,
            format!(
                "unknown or unspecified ClientAction {}; nothing was done",
                c.action
            ),
        ),
        Some((a, outcome)) => match outcome {
            ActionOutcome::Accepted => (
                Code::Accepted,
                match a {
                    ClientAction::BeginTracking => "tracking (re)starts at the next good state",
                    ClientAction::Hold => "holding from the next good state",
                    ClientAction::Abort => {
                        "every later state is answered in failsafe until the stream is closed"
                    }
                }
                .to_owned(),
            ),
            ActionOutcome::Rejected(why) => (Code::Rejected, why.to_owned()),
            ActionOutcome::Ignored(why) => (Code::Ignored, why.to_owned()),
        },
    };
    pb::ActionResult {
        command_id: c.command_id,
        action: c.action,
        result: result as i32,
        message,
    }
}

/// The `SessionAccepted` of session `session_id` over `config`, with the
/// server's supported features and wall-clock time `now`.
pub fn accepted_to_pb(
    session_id: String,
    config: &SessionConfig,
    now: std::time::SystemTime,
) -> pb::SessionAccepted {
    pb::SessionAccepted {
        session_id,
        trajectory_duration_s: config.trajectory.duration(),
        supported_features: crate::api::supported_features(),
        server_unix_time_s: now
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64()),
    }
}

/// Output mapping from the wire (defaults for absent fields; not yet validated).
pub fn output_from_pb(o: Option<&pb::OutputMapping>) -> Result<OutputMapping, InvalidInput> {
    let mut m = OutputMapping::default();
    let Some(o) = o else { return Ok(m) };
    m.kind = match pb::OutputKind::try_from(o.kind) {
        Ok(pb::OutputKind::Unspecified | pb::OutputKind::Physical) => OutputKind::Physical,
        Ok(pb::OutputKind::Normalized) => OutputKind::Normalized,
        Ok(pb::OutputKind::Pwm) => OutputKind::Pwm,
        Err(_) => {
            return Err(InvalidInput::new(
                "kind",
                format!("unknown OutputKind {}", o.kind),
            ));
        }
    };
    opt(&mut m.channel_limit, o.channel_limit);
    opt(&mut m.pwm_min_us, o.pwm_min_us);
    opt(&mut m.pwm_max_us, o.pwm_max_us);
    m.invert_roll = o.invert_roll;
    m.invert_pitch = o.invert_pitch;
    Ok(m)
}

/// Server-side state estimation from the wire (field paths relative to
/// `state_estimation`). Absent: [`StateEstimation::None`]. The estimator
/// options are validated whatever the mode; absent options take
/// [`EstimatorConfig::model_aided`]'s values (documented in the proto).
pub fn state_estimation_from_pb(
    e: Option<&pb::StateEstimation>,
) -> Result<StateEstimation, InvalidInput> {
    let Some(e) = e else {
        return Ok(StateEstimation::None);
    };
    let mut c = EstimatorConfig::model_aided();
    opt(&mut c.period_s, e.period_s);
    opt(&mut c.position_noise_m, e.position_noise_m);
    opt(
        &mut c.acceleration_noise_m_per_s2,
        e.acceleration_noise_m_per_s2,
    );
    opt(&mut c.attitude_noise_rad, e.attitude_noise_rad);
    opt(
        &mut c.angular_acceleration_noise_rad_per_s2,
        e.angular_acceleration_noise_rad_per_s2,
    );
    opt(&mut c.lead_s, e.lead_s);
    match pb::PredictionModel::try_from(e.prediction_model) {
        Ok(pb::PredictionModel::Unspecified | pb::PredictionModel::Vehicle) => c.model_aided = true,
        Ok(pb::PredictionModel::Kinematic) => c.model_aided = false,
        Err(_) => {
            return Err(InvalidInput::new(
                "prediction_model",
                format!("unknown PredictionModel {}", e.prediction_model),
            ));
        }
    }
    validate_estimator_config(&c)?;
    let body_rate = match pb::BodyRateSource::try_from(e.body_rate) {
        Ok(pb::BodyRateSource::Unspecified | pb::BodyRateSource::Estimated) => BodyRate::Estimated,
        Ok(pb::BodyRateSource::State) => BodyRate::Gyro,
        Err(_) => {
            return Err(InvalidInput::new(
                "body_rate",
                format!("unknown BodyRateSource {}", e.body_rate),
            ));
        }
    };
    match pb::StateEstimationMode::try_from(e.mode) {
        Ok(pb::StateEstimationMode::Unspecified | pb::StateEstimationMode::None) => {
            Ok(StateEstimation::None)
        }
        Ok(pb::StateEstimationMode::Estimator) => Ok(StateEstimation::Estimator {
            config: c,
            body_rate,
        }),
        Err(_) => Err(InvalidInput::new(
            "mode",
            format!("unknown StateEstimationMode {}", e.mode),
        )),
    }
}

/// The validated session configuration and its controller from a
/// `SessionStart` (field paths relative to it; the caller prefixes `start`).
pub fn session_from_pb(
    s: &pb::SessionStart,
    ctx: &ServiceContext,
) -> Result<(SessionConfig, Controller), InvalidInput> {
    let trajectory = super::required_trajectory("trajectory", s.trajectory.as_ref())?;
    let max_seg = ctx.limits.max_segments;
    if trajectory.segments().len() > max_seg {
        return Err(InvalidInput::new(
            "trajectory.segments",
            format!(
                "has {} entries; this server accepts at most {max_seg}",
                trajectory.segments().len()
            ),
        ));
    }
    let gains = super::gains_from_pb(s.gains.as_ref()).map_err(|e| e.within("gains"))?;
    let vehicle = super::vehicle_from_pb(s.vehicle.as_ref(), &ctx.default_vehicle)
        .map_err(|e| e.within("vehicle"))?;
    let start_mode = match pb::StartMode::try_from(s.start_mode) {
        Ok(pb::StartMode::Unspecified | pb::StartMode::StabiliseThenTrack) => {
            StartMode::StabiliseThenTrack(
                s.stabilise_duration_s
                    .unwrap_or(DEFAULT_STABILISE_DURATION_S),
            )
        }
        Ok(pb::StartMode::TrackImmediately) => StartMode::TrackImmediately,
        Ok(pb::StartMode::WaitForBegin) => StartMode::WaitForBegin,
        Err(_) => {
            return Err(InvalidInput::new(
                "start_mode",
                format!("unknown StartMode {}", s.start_mode),
            ));
        }
    };
    let origin = super::origin_policy_from_pb(s.origin_policy)?;
    let mut config = SessionConfig::new(trajectory);
    config.envelope = ctx.streams.envelope;
    config.vehicle = vehicle;
    config.start_mode = start_mode;
    config.origin = origin;
    opt(&mut config.watchdog_timeout_s, s.watchdog_timeout_s);
    opt(&mut config.command_validity_s, s.command_validity_s);
    config.output = output_from_pb(s.output.as_ref()).map_err(|e| e.within("output"))?;
    if let Some(n) = s.max_bad_states {
        config.max_bad_states = n;
    }
    opt(
        &mut config.quaternion_norm_tolerance,
        s.quaternion_norm_tolerance,
    );
    config.label = s.session_label.chars().take(128).collect();
    config.state_estimation = state_estimation_from_pb(s.state_estimation.as_ref())
        .map_err(|e| e.within("state_estimation"))?;
    if let Some(d) = s.stabilise_duration_s
        && !matches!(start_mode, StartMode::StabiliseThenTrack(_))
    {
        // Accepted but unused; still must be a valid number.
        crate::error::require_non_negative("stabilise_duration_s", d)?;
    }
    config.validate()?;
    let controller = Controller::new(
        Arc::new(config.trajectory.clone()),
        gains,
        config.vehicle.clone(),
    )?;
    Ok((config, controller))
}

/// Default stabilisation time of `START_MODE_STABILISE_THEN_TRACK`, s (as
/// flown).
pub const DEFAULT_STABILISE_DURATION_S: f64 = 3.0;

/// The defaults of a `SessionStart` as GetServerInfo publishes them: every
/// optional field set to the value an absent field takes (the estimator's
/// options too), no trajectory. Built from the same values
/// [`session_from_pb`] and [`state_estimation_from_pb`] fill in, so the
/// published defaults cannot drift from the enforced ones.
pub fn default_session_start_pb() -> pb::SessionStart {
    // Any trajectory: only the defaults of the other fields are read.
    let hover = crate::trajectory::Segment::new(1.0, [vec![0.0], vec![0.0], vec![0.0]]);
    let c = SessionConfig::new(
        crate::trajectory::Trajectory::new(vec![hover]).expect("a one-segment constant trajectory"),
    );
    let e = EstimatorConfig::model_aided();
    let o = OutputMapping::default();
    pb::SessionStart {
        trajectory: None,
        gains: Some(super::gains_to_pb(
            &Gains::preset(GainPreset::Paper),
            GainPreset::Paper,
        )),
        vehicle: None,
        start_mode: pb::StartMode::StabiliseThenTrack as i32,
        stabilise_duration_s: Some(DEFAULT_STABILISE_DURATION_S),
        origin_policy: pb::OriginPolicy::CurrentPosition as i32,
        watchdog_timeout_s: Some(c.watchdog_timeout_s),
        command_validity_s: Some(c.command_validity_s),
        output: Some(pb::OutputMapping {
            kind: pb::OutputKind::Physical as i32,
            channel_limit: Some(o.channel_limit),
            pwm_min_us: Some(o.pwm_min_us),
            pwm_max_us: Some(o.pwm_max_us),
            invert_roll: o.invert_roll,
            invert_pitch: o.invert_pitch,
        }),
        max_bad_states: Some(c.max_bad_states),
        quaternion_norm_tolerance: Some(c.quaternion_norm_tolerance),
        session_label: String::new(),
        state_estimation: Some(pb::StateEstimation {
            mode: pb::StateEstimationMode::None as i32,
            body_rate: pb::BodyRateSource::Estimated as i32,
            period_s: Some(e.period_s),
            position_noise_m: Some(e.position_noise_m),
            acceleration_noise_m_per_s2: Some(e.acceleration_noise_m_per_s2),
            attitude_noise_rad: Some(e.attitude_noise_rad),
            angular_acceleration_noise_rad_per_s2: Some(e.angular_acceleration_noise_rad_per_s2),
            lead_s: Some(e.lead_s),
            prediction_model: if e.model_aided {
                pb::PredictionModel::Vehicle
            } else {
                pb::PredictionModel::Kinematic
            } as i32,
        }),
        required_features: Vec::new(),
    }
}

/// A state from the wire; missing and non-finite values are left for the
/// session to judge.
pub fn state_from_pb(s: &pb::VehicleState) -> StateSample {
    let v = |v: &Option<pb::Vector3>| v.as_ref().map(|v| Vector3::new(v.x, v.y, v.z));
    StateSample {
        sequence: s.sequence,
        sample_time_s: s.sample_time_s,
        position: v(&s.position_m),
        velocity: v(&s.velocity_m_per_s),
        attitude: s
            .attitude
            .as_ref()
            .map(|q| Quaternion::new(q.w, q.x, q.y, q.z)),
        angular_velocity: v(&s.angular_velocity_rad_per_s),
    }
}

/// A motion-capture measurement as the VehicleState a ground station sends
/// (SI units; inertial frame z up, attitude body -> inertial, angular
/// velocity in the body frame), with its `sequence`.
pub fn measurement_to_pb(sequence: u64, m: &crate::sim::Measurement) -> pb::VehicleState {
    let v3 = |v: &Vector3<f64>| {
        Some(pb::Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        })
    };
    let q = m.attitude.quaternion();
    pb::VehicleState {
        sequence,
        sample_time_s: m.time_s,
        position_m: v3(&m.position),
        velocity_m_per_s: v3(&m.velocity),
        attitude: Some(pb::Quaternion {
            w: q.w,
            x: q.i,
            y: q.j,
            z: q.k,
        }),
        angular_velocity_rad_per_s: v3(&m.angular_velocity),
    }
}

/// A command mode on the wire.
pub fn mode_to_pb(m: CommandMode) -> pb::ControlMode {
    match m {
        CommandMode::Stabilising => pb::ControlMode::Stabilising,
        CommandMode::Tracking => pb::ControlMode::Tracking,
        CommandMode::Holding => pb::ControlMode::Holding,
        CommandMode::Failsafe => pb::ControlMode::Failsafe,
    }
}

/// A session command on the wire.
pub fn command_to_pb(c: &SessionCommand) -> pb::ActuatorCommand {
    let v = super::vec3_to_pb;
    pb::ActuatorCommand {
        sequence: c.sequence,
        sample_time_s: c.sample_time_s,
        valid_until_s: c.valid_until_s,
        mode: mode_to_pb(c.mode) as i32,
        flap_frequency_hz: c.flap_frequency_hz,
        rudder_rad: c.rudder_rad,
        elevator_rad: c.elevator_rad,
        normalized: c.normalized.map(|n| pb::NormalizedCommand {
            throttle: n.throttle,
            roll: n.roll,
            pitch: n.pitch,
            yaw: n.yaw,
        }),
        pwm: c.pwm.map(|p| pb::PwmCommand {
            throttle_us: p.throttle_us,
            roll_us: p.roll_us,
            pitch_us: p.pitch_us,
            yaw_us: p.yaw_us,
        }),
        reference: c.step.map(|s| pb::ReferenceState {
            trajectory_time_s: s.trajectory_time_s,
            position_m: Some(v(&s.reference_position)),
            velocity_m_per_s: Some(v(&s.reference_velocity)),
            heading_rad: s.reference_heading,
            reduced_attitude: Some(v(&s.reference_reduced_attitude)),
        }),
        errors: c.step.map(|s| pb::TrackingErrors {
            position_m: Some(v(&c.position_error)),
            velocity_m_per_s: Some(v(&s.velocity_error)),
            along_track_m: c.along_track_m,
            cross_track_m: c.cross_track_m,
            altitude_m: c.position_error.z,
            heading_rad: s.heading_error,
        }),
        failsafe_reason: c.failsafe_reason.clone(),
        failsafe_cause: match (c.mode, c.failsafe_cause) {
            (CommandMode::Failsafe, Some(cause)) => failsafe_cause_to_pb(cause),
            (CommandMode::Failsafe, None) => pb::FailsafeCause::BadState,
            _ => pb::FailsafeCause::Unspecified,
        } as i32,
        trigger: match c.trigger {
            CommandTrigger::State => pb::CommandTrigger::State,
            CommandTrigger::Watchdog => pb::CommandTrigger::Watchdog,
            CommandTrigger::Shutdown => pb::CommandTrigger::Shutdown,
        } as i32,
        // Filled in by the stream as the command is sent.
        action_results: Vec::new(),
        server_received_s: 0.0,
        server_sent_s: 0.0,
        operator_override: None,
    }
}

/// A failsafe cause on the wire.
pub fn failsafe_cause_to_pb(c: FailsafeCause) -> pb::FailsafeCause {
    match c {
        FailsafeCause::BadState => pb::FailsafeCause::BadState,
        FailsafeCause::NonFiniteState => pb::FailsafeCause::NonFiniteState,
        FailsafeCause::UpsideDown => pb::FailsafeCause::UpsideDown,
        FailsafeCause::ClientAbort => pb::FailsafeCause::ClientAbort,
        FailsafeCause::Watchdog => pb::FailsafeCause::Watchdog,
        FailsafeCause::ServerShutdown => pb::FailsafeCause::ServerShutdown,
        FailsafeCause::SessionEnded => pb::FailsafeCause::SessionEnded,
    }
}

/// An end reason on the wire.
pub fn end_reason_to_pb(r: EndReason) -> pb::SessionEndReason {
    match r {
        EndReason::ClientClosed => pb::SessionEndReason::ClientClosed,
        EndReason::Aborted => pb::SessionEndReason::Aborted,
        EndReason::Watchdog => pb::SessionEndReason::Watchdog,
        EndReason::BadStates => pb::SessionEndReason::BadStates,
        EndReason::ServerShutdown => pb::SessionEndReason::ServerShutdown,
        EndReason::ProtocolError => pb::SessionEndReason::ProtocolError,
    }
}

/// A session end on the wire.
pub fn end_to_pb(e: &SessionEnd) -> pb::SessionEnd {
    pb::SessionEnd {
        reason: end_reason_to_pb(e.reason) as i32,
        message: e.message.clone(),
        report: Some(super::tracking_report_to_pb(&e.report)),
        states_received: e.states_received,
        commands_sent: e.commands_sent,
        bad_states: e.bad_states,
        // Filled in by the stream with the acknowledgements not yet sent.
        action_results: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::OriginPolicy;

    #[test]
    fn start_defaults_and_modes() {
        let ctx = ServiceContext::default();
        let start = pb::SessionStart {
            trajectory: Some(pb::Trajectory {
                segments: vec![pb::PolynomialSegment {
                    duration_s: 2.0,
                    x: vec![0.0, 1.0],
                    y: vec![],
                    z: vec![],
                }],
            }),
            ..Default::default()
        };
        let (cfg, _) = session_from_pb(&start, &ctx).unwrap();
        assert_eq!(cfg.start_mode, StartMode::StabiliseThenTrack(3.0));
        assert_eq!(cfg.origin, OriginPolicy::CurrentPosition);
        assert_eq!((cfg.watchdog_timeout_s, cfg.command_validity_s), (0.5, 0.1));
        assert_eq!(cfg.max_bad_states, 10);
        assert_eq!(cfg.output.kind, OutputKind::Physical);
        let abs = pb::SessionStart {
            origin_policy: pb::OriginPolicy::Absolute as i32,
            start_mode: pb::StartMode::WaitForBegin as i32,
            ..start
        };
        let (cfg, _) = session_from_pb(&abs, &ctx).unwrap();
        assert_eq!(
            (cfg.start_mode, cfg.origin),
            (StartMode::WaitForBegin, OriginPolicy::Absolute)
        );
    }
}
