//! FleetService's messages: session records and fleet events out
//! ([`record_to_pb`], [`snapshot_to_pb`], [`event_to_pb`]), operator
//! commands in ([`operator_command_from_pb`]) and their outcomes out
//! ([`outcome_to_pb`], [`operator_override_to_pb`]), the watch rate
//! ([`watch_rate_from_pb`]).

use std::time::{Duration, SystemTime};

use super::control::{end_reason_to_pb, failsafe_cause_to_pb, mode_to_pb};
use super::{trajectory_to_pb, vec3_to_pb};
use crate::api::pb;
use crate::error::InvalidInput;
use crate::fleet::{
    EventKind, FleetEvent, OPERATOR_ABORT_REASON, OperatorAction, OperatorCommand, SessionRecord,
};
use crate::session::{ActionOutcome, CommandMode, FailsafeCause};

/// Slowest snapshot rate of WatchSessions, Hz.
pub const MIN_WATCH_RATE_HZ: f64 = 1.0;
/// Fastest snapshot rate of WatchSessions, Hz.
pub const MAX_WATCH_RATE_HZ: f64 = 20.0;
/// Snapshot rate of WatchSessions when the request gives none, Hz.
pub const DEFAULT_WATCH_RATE_HZ: f64 = 5.0;
/// Longest operator reason accepted, bytes.
pub const MAX_REASON_BYTES: usize = 256;

/// Seconds since the Unix epoch (0 before it).
pub fn unix_s(t: SystemTime) -> f64 {
    t.duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn mode_pb(m: Option<CommandMode>) -> i32 {
    m.map_or(pb::ControlMode::Unspecified, mode_to_pb) as i32
}

/// One session's record on the wire.
pub fn record_to_pb(r: &SessionRecord) -> pb::SessionRecord {
    let l = &r.live;
    pb::SessionRecord {
        session_id: r.info.id.clone(),
        session_label: r.info.label.clone(),
        owner: r.info.owner.clone(),
        start_unix_time_s: unix_s(r.info.started_at),
        mode: mode_pb(l.mode),
        trajectory_time_s: l.trajectory_time_s,
        trajectory_duration_s: r.info.trajectory.duration(),
        position_m: l.position.as_ref().map(vec3_to_pb),
        along_track_error_m: l.along_track_m,
        cross_track_error_m: l.cross_track_m,
        altitude_error_m: l.altitude_m,
        failsafe_count: l.failsafes,
        commands_sent: l.commands_sent,
        states_received: l.states_received,
        last_failsafe_reason: r.last_failsafe_reason.clone(),
        heading_rad: l.heading_rad,
    }
}

/// Every open session at `now` (ListSessions' answer, WatchSessions'
/// snapshot).
pub fn snapshot_to_pb(records: &[SessionRecord], now: SystemTime) -> pb::ListSessionsResponse {
    pb::ListSessionsResponse {
        sessions: records.iter().map(record_to_pb).collect(),
        server_unix_time_s: unix_s(now),
    }
}

/// An operator action from the wire (`action`, refused when unspecified
/// or unknown).
pub fn operator_action_from_pb(action: i32) -> Result<OperatorAction, InvalidInput> {
    match pb::OperatorAction::try_from(action) {
        Ok(pb::OperatorAction::Hold) => Ok(OperatorAction::Hold),
        Ok(pb::OperatorAction::Resume) => Ok(OperatorAction::Resume),
        Ok(pb::OperatorAction::Abort) => Ok(OperatorAction::Abort),
        Ok(pb::OperatorAction::Unspecified) => Err(InvalidInput::new(
            "action",
            "is required (OPERATOR_ACTION_HOLD, _RESUME or _ABORT)",
        )),
        Err(_) => Err(InvalidInput::new(
            "action",
            format!("unknown OperatorAction {action}"),
        )),
    }
}

/// An operator action on the wire.
pub fn operator_action_to_pb(a: OperatorAction) -> pb::OperatorAction {
    match a {
        OperatorAction::Hold => pb::OperatorAction::Hold,
        OperatorAction::Resume => pb::OperatorAction::Resume,
        OperatorAction::Abort => pb::OperatorAction::Abort,
    }
}

/// A session id from the wire (`session_id`, required).
pub fn session_id_from_pb(id: &str) -> Result<&str, InvalidInput> {
    if id.is_empty() {
        return Err(InvalidInput::new("session_id", "is required"));
    }
    Ok(id)
}

/// A CommandSession request as the operator `operator`'s command
/// (errors name `session_id`, `action`, `reason`).
pub fn operator_command_from_pb(
    r: &pb::CommandSessionRequest,
    operator: &str,
) -> Result<OperatorCommand, InvalidInput> {
    session_id_from_pb(&r.session_id)?;
    let action = operator_action_from_pb(r.action)?;
    if r.reason.len() > MAX_REASON_BYTES {
        return Err(InvalidInput::new(
            "reason",
            format!("has {} bytes; at most {MAX_REASON_BYTES}", r.reason.len()),
        ));
    }
    Ok(OperatorCommand {
        action,
        reason: r.reason.clone(),
        operator: operator.to_owned(),
    })
}

/// How a session took an operator's command, on the wire, with the words.
pub fn outcome_to_pb(
    action: OperatorAction,
    outcome: ActionOutcome,
) -> (pb::CommandSessionStatus, String) {
    match outcome {
        ActionOutcome::Accepted => (
            pb::CommandSessionStatus::Accepted,
            match action {
                OperatorAction::Hold => "holding from the session's next good state",
                OperatorAction::Resume => {
                    "tracking restarts from the trajectory's beginning at the session's next good state"
                }
                OperatorAction::Abort => {
                    "the session's next state is answered in failsafe, then the session ends"
                }
            }
            .to_owned(),
        ),
        ActionOutcome::Rejected(why) => (pb::CommandSessionStatus::Rejected, why.to_owned()),
        ActionOutcome::Ignored(why) => (pb::CommandSessionStatus::Ignored, why.to_owned()),
    }
}

/// The `operator_override` of the command after an operator's command.
pub fn operator_override_to_pb(c: &OperatorCommand) -> pb::OperatorOverride {
    pb::OperatorOverride {
        action: operator_action_to_pb(c.action) as i32,
        reason: c.reason.clone(),
        operator: c.operator.clone(),
    }
}

/// A fleet event on the wire.
pub fn event_to_pb(e: &FleetEvent) -> pb::FleetEvent {
    use pb::fleet_event::Kind;
    let kind = match &e.kind {
        EventKind::Started(r) => Kind::Started(pb::SessionStarted {
            session: Some(record_to_pb(r)),
        }),
        EventKind::Ended { reason, message } => Kind::Ended(pb::SessionEnded {
            reason: reason.map_or(pb::SessionEndReason::Unspecified, end_reason_to_pb) as i32,
            message: message.clone(),
        }),
        EventKind::ModeChanged { from, to } => Kind::ModeChanged(pb::ModeChanged {
            from: mode_pb(*from),
            to: mode_to_pb(*to) as i32,
        }),
        EventKind::Failsafe { cause, reason } => Kind::Failsafe(pb::FailsafeEntered {
            // An operator's abort is the client's abort in the core; its
            // reason says whose (as on the owning stream).
            cause: match cause {
                Some(FailsafeCause::ClientAbort) if reason.starts_with(OPERATOR_ABORT_REASON) => {
                    pb::FailsafeCause::OperatorAbort
                }
                Some(c) => failsafe_cause_to_pb(*c),
                None => pb::FailsafeCause::Unspecified,
            } as i32,
            reason: reason.clone(),
        }),
        EventKind::Watchdog { gap_s } => Kind::Watchdog(pb::WatchdogExpired { gap_s: *gap_s }),
        EventKind::Operator { command, outcome } => {
            let (status, _) = outcome_to_pb(command.action, *outcome);
            Kind::OperatorCommand(pb::OperatorCommand {
                action: operator_action_to_pb(command.action) as i32,
                reason: command.reason.clone(),
                operator: command.operator.clone(),
                status: status as i32,
            })
        }
    };
    pb::FleetEvent {
        session_id: e.session_id.clone(),
        session_label: e.label.clone(),
        server_unix_time_s: unix_s(e.at),
        kind: Some(kind),
    }
}

/// The snapshot period of a WatchSessions request (`rate_hz`: absent
/// [`DEFAULT_WATCH_RATE_HZ`], else within
/// [`MIN_WATCH_RATE_HZ`]..=[`MAX_WATCH_RATE_HZ`]).
pub fn watch_rate_from_pb(r: &pb::WatchSessionsRequest) -> Result<Duration, InvalidInput> {
    let rate = r.rate_hz.unwrap_or(DEFAULT_WATCH_RATE_HZ);
    if !(MIN_WATCH_RATE_HZ..=MAX_WATCH_RATE_HZ).contains(&rate) {
        return Err(InvalidInput::new(
            "rate_hz",
            format!(
                "must be within [{MIN_WATCH_RATE_HZ}, {MAX_WATCH_RATE_HZ}] Hz, got {}",
                crate::error::Compact(rate)
            ),
        ));
    }
    Ok(Duration::from_secs_f64(1.0 / rate))
}

/// A session's trajectory answer.
pub fn trajectory_answer_to_pb(r: &SessionRecord) -> pb::GetSessionTrajectoryResponse {
    pb::GetSessionTrajectoryResponse {
        session_id: r.info.id.clone(),
        trajectory: Some(trajectory_to_pb(&r.info.trajectory)),
        origin_m: r.origin().as_ref().map(vec3_to_pb),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn watch_rates_outside_the_bounds_name_the_field() {
        for bad in [0.5, 21.0, f64::NAN, -1.0, 0.0] {
            let e =
                watch_rate_from_pb(&pb::WatchSessionsRequest { rate_hz: Some(bad) }).unwrap_err();
            assert_eq!(e.field, "rate_hz", "{bad}");
        }
        assert_eq!(
            watch_rate_from_pb(&pb::WatchSessionsRequest { rate_hz: None }).unwrap(),
            Duration::from_millis(200)
        );
        assert_eq!(
            watch_rate_from_pb(&pb::WatchSessionsRequest {
                rate_hz: Some(20.0)
            })
            .unwrap(),
            Duration::from_millis(50)
        );
    }

    #[test]
    fn operator_commands_need_an_id_and_a_known_action() {
        let ok = pb::CommandSessionRequest {
            session_id: "s1".into(),
            action: pb::OperatorAction::Hold as i32,
            reason: "wind".into(),
        };
        assert_eq!(
            operator_command_from_pb(&ok, "op").unwrap().action,
            OperatorAction::Hold
        );
        let field =
            |r: pb::CommandSessionRequest| operator_command_from_pb(&r, "op").unwrap_err().field;
        assert_eq!(
            field(pb::CommandSessionRequest {
                session_id: String::new(),
                ..ok.clone()
            }),
            "session_id"
        );
        assert_eq!(
            field(pb::CommandSessionRequest {
                action: 0,
                ..ok.clone()
            }),
            "action"
        );
        assert_eq!(
            field(pb::CommandSessionRequest {
                action: 99,
                ..ok.clone()
            }),
            "action"
        );
        assert_eq!(
            field(pb::CommandSessionRequest {
                reason: "x".repeat(257),
                ..ok
            }),
            "reason"
        );
    }
}
