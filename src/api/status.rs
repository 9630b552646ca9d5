//! The one place where errors become gRPC statuses, each with its
//! `google.rpc.ErrorInfo` (domain [`DOMAIN`], reason the name of a
//! [`pb::ErrorReason`] without its `ERROR_REASON_` prefix: [`reason_name`]).
//! Every constructor here attaches it; nothing else in the server builds an
//! error status by hand. [`REASONS`] lists each reason with its gRPC code
//! and whether this build sends it.
//!
//! | error | gRPC code | ErrorInfo.reason | other details |
//! |---|---|---|---|
//! | [`InvalidInput`] / [`invalid`] | `INVALID_ARGUMENT` | `INVALID_FIELD` | BadRequest field violation |
//! | an answer that would carry a non-finite number ([`non_finite_answer`]) | `INVALID_ARGUMENT` | `INVALID_FIELD` | |
//! | request over a published limit ([`over_limit`], [`limit_exceeded`]; an answer over one: [`check_answer_size`], [`summary_too_large`]) | `INVALID_ARGUMENT` | `LIMIT_EXCEEDED` | field violation; metadata `limit` (e.g. `max_segments`) |
//! | body that does not decode ([`undecodable`]) | `INVALID_ARGUMENT` | `UNDECODABLE_MESSAGE` | |
//! | unknown required features ([`unknown_features`], [`unknown_required_features`]) | `INVALID_ARGUMENT` | `UNKNOWN_FEATURE` | metadata `features` |
//! | TrackControl message out of order ([`protocol_violation`]) | `INVALID_ARGUMENT` | `PROTOCOL_VIOLATION` | field violation |
//! | too many bad states ([`bad_states`]) | `INVALID_ARGUMENT` | `BAD_STATES` | |
//! | [`Interrupted::DeadlineExceeded`] / [`call_deadline`] | `DEADLINE_EXCEEDED` | `CALL_DEADLINE` | |
//! | no SessionStart in time ([`session_start_timeout`]) | `DEADLINE_EXCEEDED` | `SESSION_START_TIMEOUT` | |
//! | watchdog ([`watchdog`]) | `DEADLINE_EXCEEDED` | `WATCHDOG` | |
//! | work slots and queue full ([`exhausted`]) | `RESOURCE_EXHAUSTED` | `WORK_QUEUE_FULL` | |
//! | session limits ([`session_refused`]) | `RESOURCE_EXHAUSTED` | `SESSION_LIMIT` / `CALLER_SESSION_LIMIT` | |
//! | no open session with the id ([`session_not_found`]) | `NOT_FOUND` | `SESSION_NOT_FOUND` | metadata `session_id` |
//! | fleet watchers at their limit ([`watcher_limit`]) | `RESOURCE_EXHAUSTED` | `WATCHER_LIMIT` | |
//! | shutting down ([`shutting_down`]) | `UNAVAILABLE` | `SHUTTING_DOWN` | |
//! | no valid bearer token ([`unauthenticated`]) | `UNAUTHENTICATED` | `UNAUTHENTICATED` | |
//! | token without the RPC's scope ([`permission_denied`]) | `PERMISSION_DENIED` | `SCOPE_MISSING` | metadata `scope` |
//! | RPC not in this build ([`unimplemented()`](fn@unimplemented)) | `UNIMPLEMENTED` | `NOT_IMPLEMENTED` | |
//! | [`Interrupted::Cancelled`] | `CANCELLED` | `CANCELLED` | |
//! | a bug caught at the edge ([`internal`]) | `INTERNAL` | `INTERNAL` | |
//!
//! Statuses tonic makes itself (an unknown method, a request over
//! `max_message_bytes`, a transport-level timeout) get their ErrorInfo from
//! [`with_error_info`] in the server's metrics layer when they are answered
//! as trailers-only responses (`crate::server::telemetry`).
//!
//! Outcomes (an infeasible plan, an out-of-range input) are *answers* and
//! never reach this module.

use std::collections::HashMap;

use tonic::{Code, Status};
use tonic_types::{ErrorDetails, StatusExt};

use super::pb::ErrorReason;
use crate::budget::Interrupted;
use crate::error::{InvalidInput, WorkError};

/// The `domain` of every ErrorInfo this server sends.
pub const DOMAIN: &str = "fwav.v1";

/// The wire reason of `r`: its name without the `ERROR_REASON_` prefix.
///
/// ```
/// use fwav::api::{pb::ErrorReason, status::reason_name};
/// assert_eq!(reason_name(ErrorReason::LimitExceeded), "LIMIT_EXCEEDED");
/// ```
pub fn reason_name(r: ErrorReason) -> &'static str {
    let n = r.as_str_name();
    n.strip_prefix("ERROR_REASON_").unwrap_or(n)
}

/// Every reason with the gRPC code it comes with and whether this build
/// sends it (`false`: documented in the proto, not produced yet).
pub const REASONS: &[(ErrorReason, Code, bool)] = &[
    (ErrorReason::InvalidField, Code::InvalidArgument, true),
    (ErrorReason::LimitExceeded, Code::InvalidArgument, true),
    (ErrorReason::UndecodableMessage, Code::InvalidArgument, true),
    (ErrorReason::UnknownFeature, Code::InvalidArgument, true),
    (ErrorReason::ProtocolViolation, Code::InvalidArgument, true),
    (ErrorReason::BadStates, Code::InvalidArgument, true),
    (ErrorReason::CallDeadline, Code::DeadlineExceeded, true),
    (
        ErrorReason::SessionStartTimeout,
        Code::DeadlineExceeded,
        true,
    ),
    (ErrorReason::Watchdog, Code::DeadlineExceeded, true),
    (ErrorReason::WorkQueueFull, Code::ResourceExhausted, true),
    (ErrorReason::SessionLimit, Code::ResourceExhausted, true),
    (
        ErrorReason::CallerSessionLimit,
        Code::ResourceExhausted,
        true,
    ),
    (ErrorReason::ShuttingDown, Code::Unavailable, true),
    (ErrorReason::Unauthenticated, Code::Unauthenticated, true),
    (ErrorReason::ScopeMissing, Code::PermissionDenied, true),
    (ErrorReason::NotImplemented, Code::Unimplemented, true),
    (ErrorReason::Cancelled, Code::Cancelled, true),
    (ErrorReason::Internal, Code::Internal, true),
    // Idle close and drain are HTTP/2 GOAWAYs (crate::server::conn): the
    // client's transport reports them, no status is sent.
    (ErrorReason::ConnectionClosing, Code::Unavailable, false),
    (ErrorReason::SessionNotFound, Code::NotFound, true),
    (ErrorReason::WatcherLimit, Code::ResourceExhausted, true),
];

/// The gRPC code `r` comes with (`UNKNOWN` for `UNSPECIFIED`).
pub fn code_of(r: ErrorReason) -> Code {
    REASONS
        .iter()
        .find(|(x, _, _)| *x == r)
        .map_or(Code::Unknown, |(_, c, _)| *c)
}

/// A status of `reason`'s code with `message`, ErrorInfo (`metadata`
/// pairs) and, when `field` is given, a BadRequest violation naming it.
pub fn error(
    reason: ErrorReason,
    message: impl Into<String>,
    metadata: &[(&str, String)],
    field: Option<(&str, &str)>,
) -> Status {
    let mut details = ErrorDetails::new();
    let metadata: HashMap<String, String> = metadata
        .iter()
        .map(|(k, v)| ((*k).to_owned(), v.clone()))
        .collect();
    details.set_error_info(reason_name(reason), DOMAIN, metadata);
    if let Some((f, d)) = field {
        details.add_bad_request_violation(f, d);
    }
    Status::with_error_details(code_of(reason), message, details)
}

/// Metadata of a tonic-made status's ErrorInfo.
type Meta = &'static [(&'static str, &'static str)];

/// The reason a status of `code` made outside this module (by tonic)
/// stands for, and its metadata; `None` for codes tonic does not make for
/// fwav calls (left without ErrorInfo).
fn reason_of_code(code: Code) -> Option<(ErrorReason, Meta)> {
    Some(match code {
        Code::Unimplemented => (ErrorReason::NotImplemented, &[]),
        Code::DeadlineExceeded => (ErrorReason::CallDeadline, &[]),
        Code::Cancelled => (ErrorReason::Cancelled, &[]),
        // tonic: a message over max_decoding_message_size /
        // max_encoding_message_size
        Code::OutOfRange | Code::ResourceExhausted => (
            ErrorReason::LimitExceeded,
            &[("limit", "max_message_bytes")],
        ),
        Code::Internal | Code::Unknown => (ErrorReason::Internal, &[]),
        _ => return None,
    })
}

/// `status` with an ErrorInfo for its code added when it has no details
/// (statuses tonic makes itself: UNIMPLEMENTED for an unknown method,
/// OUT_OF_RANGE for a request over the size limit, CANCELLED on a
/// transport timeout); statuses with details, OK, and codes tonic does not
/// make are returned as they are.
pub fn with_error_info(status: Status) -> Status {
    if status.code() == Code::Ok || !status.details().is_empty() {
        return status;
    }
    let Some((reason, meta)) = reason_of_code(status.code()) else {
        return status;
    };
    let mut details = ErrorDetails::new();
    details.set_error_info(
        reason_name(reason),
        DOMAIN,
        meta.iter()
            .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
            .collect::<HashMap<_, _>>(),
    );
    Status::with_error_details_and_metadata(
        status.code(),
        status.message().to_owned(),
        details,
        status.metadata().clone(),
    )
}

/// The ErrorInfo of a status: `(reason, domain, metadata)` (for clients and
/// tests).
pub fn error_info(status: &Status) -> Option<(String, String, HashMap<String, String>)> {
    status
        .get_details_error_info()
        .map(|i| (i.reason, i.domain, i.metadata))
}

impl From<InvalidInput> for Status {
    fn from(e: InvalidInput) -> Self {
        invalid(&e.field, &e.message)
    }
}

impl From<Interrupted> for Status {
    fn from(i: Interrupted) -> Self {
        match i {
            Interrupted::DeadlineExceeded => {
                call_deadline("the call's deadline passed before the work finished")
            }
            Interrupted::Cancelled => cancelled(
                "the work was cancelled (the client went away, or the server is stopping)",
            ),
        }
    }
}

impl From<WorkError> for Status {
    fn from(e: WorkError) -> Self {
        match e {
            WorkError::Invalid(e) => e.into(),
            WorkError::Interrupted(i) => i.into(),
        }
    }
}

/// `INVALID_ARGUMENT` naming `field` (`INVALID_FIELD`, with a BadRequest
/// detail).
pub fn invalid(field: &str, message: &str) -> Status {
    error(
        ErrorReason::InvalidField,
        format!("{field}: {message}"),
        &[],
        Some((field, message)),
    )
}

/// `INVALID_ARGUMENT` for a request over the published limit `limit` (a
/// field of GetServerInfo.limits, e.g. `max_unary_response_bytes`):
/// `LIMIT_EXCEEDED` with metadata `limit`, and a BadRequest naming `field`.
pub fn limit_exceeded(field: &str, message: &str, limit: &str) -> Status {
    error(
        ErrorReason::LimitExceeded,
        format!("{field}: {message}"),
        &[("limit", limit.to_owned())],
        Some((field, message)),
    )
}

/// `INVALID_ARGUMENT` for `count` entries of `field` over the published
/// limit `limit_name` of value `limit` ([`limit_exceeded`]).
pub fn over_limit(field: &str, count: usize, limit: usize, limit_name: &str) -> Status {
    limit_exceeded(
        field,
        &format!(
            "has {count} entries; this server accepts at most {limit} \
             (see GetServerInfo.limits.{limit_name})"
        ),
        limit_name,
    )
}

/// `INVALID_ARGUMENT` (`INVALID_FIELD`, no field violation) for an answer
/// that would carry a non-finite number at `at` (a path in the answer,
/// `crate::api::codec::non_finite`): the input overflows double precision.
pub fn non_finite_answer(at: &str) -> Status {
    error(
        ErrorReason::InvalidField,
        format!(
            "the answer would carry a non-finite number at {at}: the input overflows double precision"
        ),
        &[],
        None,
    )
}

/// `INVALID_ARGUMENT` for a body that is not a valid `message`
/// (`UNDECODABLE_MESSAGE`).
pub fn undecodable(message: &str) -> Status {
    error(
        ErrorReason::UndecodableMessage,
        format!("request body is not a valid {message}"),
        &[],
        None,
    )
}

/// `INVALID_ARGUMENT` for SessionStart.required_features naming features
/// this server does not know (`UNKNOWN_FEATURE`, metadata `features`).
pub fn unknown_features(field: &str, features: &[String]) -> Status {
    let list = features.join(",");
    let message = format!("this server does not know the feature(s) {list}");
    error(
        ErrorReason::UnknownFeature,
        format!("{field}: {message}"),
        &[("features", list)],
        Some((field, &message)),
    )
}

/// `INVALID_ARGUMENT` [`UNKNOWN_FEATURE`] with one BadRequest violation
/// per unknown feature (`(field, description)`), metadata `features` the
/// comma-separated unknown names.
pub fn unknown_features_at(
    message: impl Into<String>,
    features: &[String],
    violations: &[(String, String)],
) -> Status {
    let mut details = ErrorDetails::new();
    let metadata = HashMap::from([("features".to_owned(), features.join(","))]);
    details.set_error_info(reason_name(ErrorReason::UnknownFeature), DOMAIN, metadata);
    for (f, d) in violations {
        details.add_bad_request_violation(f.clone(), d.clone());
    }
    Status::with_error_details(code_of(ErrorReason::UnknownFeature), message, details)
}

/// `INVALID_ARGUMENT` for a `SessionStart` whose `required_features` this
/// server does not support: one `google.rpc.BadRequest` violation
/// `start.required_features[i]` per unknown name (at most 16 listed, names
/// cut to 64 characters), the message naming them and the `supported`
/// ones; `None` when every required feature is supported.
pub fn unknown_required_features(required: &[String], supported: &[String]) -> Option<Status> {
    let unknown: Vec<(usize, &String)> = required
        .iter()
        .enumerate()
        .filter(|(_, f)| !supported.contains(f))
        .collect();
    if unknown.is_empty() {
        return None;
    }
    let shown = |f: &str| -> String {
        let cut: String = f.chars().take(64).collect();
        format!("{cut:?}")
    };
    let names: Vec<String> = unknown.iter().take(16).map(|(_, f)| shown(f)).collect();
    let more = unknown.len().saturating_sub(16);
    let list = if more > 0 {
        format!("{} and {more} more", names.join(", "))
    } else {
        names.join(", ")
    };
    let supported_list = supported.join(", ");
    let violations: Vec<(String, String)> = unknown
        .iter()
        .take(16)
        .map(|(i, f)| {
            (
                format!("start.required_features[{i}]"),
                format!(
                    "unknown feature {} (this server supports: {supported_list})",
                    shown(f)
                ),
            )
        })
        .collect();
    let field = violations.first().map_or_else(String::new, |v| v.0.clone());
    let features: Vec<String> = unknown
        .iter()
        .take(16)
        .map(|(_, f)| f.chars().take(64).collect())
        .collect();
    Some(unknown_features_at(
        format!(
            "{field}: this server does not support the required feature(s) {list} (it supports: {supported_list})"
        ),
        &features,
        &violations,
    ))
}

/// `INVALID_ARGUMENT` for a TrackControl message out of order
/// (`PROTOCOL_VIOLATION`, with a BadRequest naming `field`).
pub fn protocol_violation(field: &str, message: &str) -> Status {
    error(
        ErrorReason::ProtocolViolation,
        format!("{field}: {message}"),
        &[],
        Some((field, message)),
    )
}

/// `INVALID_ARGUMENT` for a session ended after too many bad states
/// (`BAD_STATES`).
pub fn bad_states(message: &str) -> Status {
    error(
        ErrorReason::BadStates,
        format!("state: {message}"),
        &[],
        Some(("state", message)),
    )
}

/// `DEADLINE_EXCEEDED`: the call's deadline passed (`CALL_DEADLINE`).
pub fn call_deadline(message: impl Into<String>) -> Status {
    error(ErrorReason::CallDeadline, message, &[], None)
}

/// `DEADLINE_EXCEEDED`: no SessionStart in time (`SESSION_START_TIMEOUT`).
pub fn session_start_timeout(message: impl Into<String>) -> Status {
    error(ErrorReason::SessionStartTimeout, message, &[], None)
}

/// `DEADLINE_EXCEEDED`: the session's watchdog expired (`WATCHDOG`).
pub fn watchdog(message: impl Into<String>) -> Status {
    error(ErrorReason::Watchdog, message, &[], None)
}

/// `RESOURCE_EXHAUSTED`: every work slot busy and the queue full
/// (`WORK_QUEUE_FULL`).
pub fn exhausted(message: &str) -> Status {
    error(ErrorReason::WorkQueueFull, message, &[], None)
}

/// `RESOURCE_EXHAUSTED` for a refused TrackControl session: `why` is the
/// session table's reason (`"max_sessions_per_caller"` for the per-caller
/// limit, anything else the server-wide one): `CALLER_SESSION_LIMIT` or
/// `SESSION_LIMIT`.
pub fn session_refused(why: &str, message: &str) -> Status {
    let reason = if why == "max_sessions_per_caller" {
        ErrorReason::CallerSessionLimit
    } else {
        ErrorReason::SessionLimit
    };
    error(reason, message, &[], None)
}

/// `NOT_FOUND`: no open TrackControl session has id `id`
/// (`SESSION_NOT_FOUND`, metadata `session_id`).
pub fn session_not_found(id: &str, message: &str) -> Status {
    error(
        ErrorReason::SessionNotFound,
        message,
        &[("session_id", id.to_owned())],
        None,
    )
}

/// `RESOURCE_EXHAUSTED`: `max` fleet watchers are open (`WATCHER_LIMIT`).
pub fn watcher_limit(max: usize) -> Status {
    error(
        ErrorReason::WatcherLimit,
        format!("{max} WatchSessions streams are open (limits.max_fleet_watchers); try later"),
        &[],
        None,
    )
}

/// `UNAVAILABLE`: the server is shutting down (`SHUTTING_DOWN`).
pub fn shutting_down() -> Status {
    error(ErrorReason::ShuttingDown, "server shutting down", &[], None)
}

/// `CANCELLED`: the client went away or the server stopped the work
/// (`CANCELLED`).
pub fn cancelled(message: impl Into<String>) -> Status {
    error(ErrorReason::Cancelled, message, &[], None)
}

/// `UNIMPLEMENTED` naming the missing capability (`NOT_IMPLEMENTED`).
pub fn unimplemented(rpc: &str, missing: &str) -> Status {
    error(
        ErrorReason::NotImplemented,
        format!("{rpc} is not implemented in this build: {missing}"),
        &[],
        None,
    )
}

/// `INTERNAL` for invariant breaks caught at the edge, never for bad input
/// (`INTERNAL`).
pub fn internal(message: &str) -> Status {
    error(ErrorReason::Internal, message, &[], None)
}

/// `OK` carrying `metadata` as a server stream's trailers (the stream
/// ends with it after its last message; not an error).
pub fn ok_trailers(metadata: tonic::metadata::MetadataMap) -> Status {
    Status::with_metadata(Code::Ok, "", metadata)
}

/// The only message of `UNAUTHENTICATED` answers.
pub const UNAUTHENTICATED_MESSAGE: &str = "missing or invalid credentials";

/// `UNAUTHENTICATED` for a missing, malformed or unknown bearer token
/// (the auth layer, `crate::server::auth`): reason `UNAUTHENTICATED`, no
/// other detail.
pub fn unauthenticated() -> Status {
    error(
        ErrorReason::Unauthenticated,
        UNAUTHENTICATED_MESSAGE,
        &[],
        None,
    )
}

/// `PERMISSION_DENIED` for a valid token without the scope `scope` that
/// `rpc` needs, naming only the RPC (`SCOPE_MISSING`, metadata `scope`).
pub fn permission_denied(rpc: &str, scope: &str) -> Status {
    error(
        ErrorReason::ScopeMissing,
        format!("this token may not call {rpc}"),
        &[("scope", scope.to_owned())],
        None,
    )
}

/// Refuses (after the work) a unary answer that still exceeds
/// `max_unary_response_bytes` although its samples fit: only a
/// pathological number of feasibility intervals overruns the headroom.
pub fn check_answer_size(
    encoded_len: usize,
    limit: usize,
    field: &str,
    stream: &str,
) -> Result<(), Status> {
    if encoded_len > limit {
        return Err(limit_exceeded(
            field,
            &format!(
                "the answer would be {encoded_len} bytes, over GetServerInfo.limits.max_unary_response_bytes \
                 ({limit}); use {stream}"
            ),
            "max_unary_response_bytes",
        ));
    }
    Ok(())
}

/// Refuses (after the work) a stream whose summary alone would exceed
/// `max_stream_message_bytes`: only a pathological number of feasibility
/// intervals gets there.
pub fn summary_too_large(bytes: usize, limit: usize, field: &str) -> Status {
    limit_exceeded(
        field,
        &format!(
            "the summary would be {bytes} bytes, over GetServerInfo.limits.max_stream_message_bytes ({limit})"
        ),
        "max_stream_message_bytes",
    )
}

/// `status` with its BadRequest field paths, and the field at the start of
/// its message, put under `prefix` (`sampling.rate_hz` ->
/// `request.sampling.rate_hz`): a stream request's validation errors name
/// the fields of its nested request. Statuses without field violations are
/// returned as they are.
pub fn within(prefix: &str, status: Status) -> Status {
    let mut details = status.get_error_details();
    let Some(bad) = details.bad_request() else {
        return status;
    };
    let old: Vec<(String, String)> = bad
        .field_violations
        .iter()
        .map(|v| (v.field.clone(), v.description.clone()))
        .collect();
    let mut message = status.message().to_owned();
    if let Some((first, _)) = old.first()
        && let Some(rest) = message.strip_prefix(&format!("{first}: "))
    {
        message = format!("{prefix}.{first}: {rest}");
    }
    details.set_bad_request(
        old.iter()
            .map(|(f, d)| tonic_types::FieldViolation::new(format!("{prefix}.{f}"), d.clone()))
            .collect::<Vec<_>>(),
    );
    Status::with_error_details_and_metadata(
        status.code(),
        message,
        details,
        status.metadata().clone(),
    )
}

/// The field violations of a status, as `(field, description)` pairs
/// (for clients and tests).
pub fn field_violations(status: &Status) -> Vec<(String, String)> {
    status
        .get_error_details()
        .bad_request()
        .map(|b| {
            b.field_violations
                .iter()
                .map(|v| (v.field.clone(), v.description.clone()))
                .collect()
        })
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interruptions_map_to_deadline_exceeded_and_cancelled() {
        let d: Status = WorkError::Interrupted(Interrupted::DeadlineExceeded).into();
        assert_eq!(d.code(), Code::DeadlineExceeded);
        let c: Status = Interrupted::Cancelled.into();
        assert_eq!(c.code(), Code::Cancelled);
        let i: Status = WorkError::Invalid(InvalidInput::new("x", "bad")).into();
        assert_eq!(i.code(), Code::InvalidArgument);
    }

    #[test]
    fn invalid_input_maps_to_invalid_argument_with_field() {
        let s: Status =
            InvalidInput::new("trajectory.segments[0].duration_s", "must be > 0").into();
        assert_eq!(s.code(), Code::InvalidArgument);
        assert_eq!(
            field_violations(&s),
            vec![(
                "trajectory.segments[0].duration_s".to_owned(),
                "must be > 0".to_owned()
            )]
        );
    }
}
