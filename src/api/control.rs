//! `ControlService`: the TrackControl bidirectional stream.
//!
//! This file converts wire messages and runs the clock; the session logic
//! (validation of states, sequencing, modes, failsafes, metrics) is
//! [`crate::session::Session`] over the controller [`crate::control::Controller`].
//!
//! ## The stream
//!
//! 1. The first client message must be a `SessionStart`, within
//!    [`StreamConfig::session_start_timeout`] (default 2 s, `fwav serve
//!    --session-start-timeout-s`), else the stream is closed with
//!    `DEADLINE_EXCEEDED`. It is validated as a whole;
//!    an invalid one ends the stream at once with `INVALID_ARGUMENT` naming the
//!    field (e.g. `start.watchdog_timeout_s`, `start.gains.position_gain.x`,
//!    `start.trajectory.segments[0].duration_s`). Only a valid `SessionStart`
//!    takes a session slot: `RESOURCE_EXHAUSTED` when
//!    `limits.max_control_sessions` sessions run, or when this caller already
//!    runs [`StreamConfig::max_sessions_per_caller`] (the caller is the
//!    token's name, [`crate::api::Caller`], or without a token the peer's IP
//!    address). Otherwise the server answers `SessionAccepted`. A stream that
//!    has not started takes no slot, so streams that never send a
//!    `SessionStart` cannot lock a ground station out.
//!    `SessionStart.required_features` is checked first: a name not in
//!    [`super::supported_features`] refuses the start with `INVALID_ARGUMENT`
//!    ([`unknown_features_status`]: one `google.rpc.BadRequest` violation
//!    `start.required_features[i]` per unknown name, the message naming
//!    them). `SessionAccepted` carries `supported_features` (as
//!    GetServerInfo) and the server's wall-clock time.
//! 2. Each `VehicleState` is answered by exactly one `ActuatorCommand` with
//!    trigger `COMMAND_TRIGGER_STATE`, echoing its sequence number and sample
//!    time, `valid_until_s = sample_time_s + command_validity_s`. The server
//!    sends a command by itself only twice, both answering no state: the
//!    watchdog's failsafe (`COMMAND_TRIGGER_WATCHDOG`) and the final command
//!    at shutdown (`COMMAND_TRIGGER_SHUTDOWN`); their sequence and sample
//!    time are the last good state's (0 when none came) and `valid_until_s =
//!    sample_time_s + the server-measured gap since the last state's arrival
//!    + command_validity_s`. A failsafe command carries its
//!    `failsafe_cause` ([`failsafe_cause_to_pb`] of
//!    [`crate::session::FailsafeCause`]) and `failsafe_reason` in words;
//!    every other command has neither. `server_received_s` (the state's
//!    arrival, or when the watchdog or the drain fired) and `server_sent_s`
//!    (just before the command enters the outbound queue) are seconds on the
//!    server's monotonic clock since `SessionAccepted`.
//!
//!    A `ClientCommand` is acknowledged by an `ActionResult` echoing its
//!    `command_id` and action in the next message the server sends (the
//!    next command, whatever its trigger, or the `SessionEnd`), in arrival
//!    order: `ACCEPTED` (begin-tracking and hold from the next good state,
//!    abort at the next state), `REJECTED` with why (a begin-tracking while
//!    a hold waits for the next state: the hold wins; begin-tracking while
//!    tracking is accepted, it restarts tracking), `IGNORED` after an abort,
//!    `UNSUPPORTED` for `CLIENT_ACTION_UNSPECIFIED` or a number this server
//!    does not know (the session goes on). At most [`MAX_PENDING_ACTIONS`]
//!    wait for one message; one more ends the session as a protocol error. A
//!    request with no (or an unknown) oneof member is ignored (logged at
//!    debug level).
//! 3. Every accepted session ends with one `SessionEnd` (the tracking report
//!    over the tracking phase, the acknowledgements not yet sent), then the
//!    stream's status; before acceptance there is no message, only the
//!    status:
//!
//! | what happens | last messages | status |
//! |---|---|---|
//! | client half-closes its stream | `SessionEnd` `CLIENT_CLOSED` | `OK` |
//! | `CLIENT_ACTION_ABORT`, then a state | a failsafe command answering it (cause `CLIENT_ABORT`, reason `aborted by the client`), `SessionEnd` `ABORTED` | `OK` |
//! | `CLIENT_ACTION_ABORT`, then no state within the watchdog | the watchdog's command (cause `CLIENT_ABORT`), `SessionEnd` `ABORTED` | `OK` |
//! | `CLIENT_ACTION_ABORT`, then the client half-closes | `SessionEnd` `ABORTED` (with the abort's acknowledgement), no command | `OK` |
//! | `max_bad_states`-th bad state | its failsafe answer (cause `BAD_STATE`, or `NON_FINITE_STATE`), `SessionEnd` `BAD_STATES` | `INVALID_ARGUMENT`, field `state`: the client sent bad data; resending it would fail again |
//! | no state within `watchdog_timeout_s` of the previous one's arrival (server monotonic clock, tokio timer; from `SessionAccepted` for the first) | the watchdog's command (cause `WATCHDOG`), `SessionEnd` `WATCHDOG` | `DEADLINE_EXCEEDED` |
//! | server shutdown (SIGTERM in `fwav serve`) | the shutdown command, then `SessionEnd` `SERVER_SHUTDOWN` (below) | `UNAVAILABLE` |
//! | a later message that does not decode | `SessionEnd` `PROTOCOL_ERROR` | `INVALID_ARGUMENT` (`request body is not a valid TrackControlRequest`) |
//! | a second `SessionStart` | `SessionEnd` `PROTOCOL_ERROR` | `INVALID_ARGUMENT`, field `start` |
//! | more than [`MAX_PENDING_ACTIONS`] `ClientCommand`s without a state between | `SessionEnd` `PROTOCOL_ERROR` | `INVALID_ARGUMENT`, field `command` |
//! | first message not a `SessionStart` (a state, a command, an empty request) | none | `INVALID_ARGUMENT`, field `start` |
//! | invalid `SessionStart` | none | `INVALID_ARGUMENT` naming the field |
//! | unknown required feature | none | `INVALID_ARGUMENT`, fields `start.required_features[i]` |
//! | no `SessionStart` within the start timeout | none | `DEADLINE_EXCEEDED` |
//! | session limit (server or caller) | none | `RESOURCE_EXHAUSTED` |
//! | server shutdown before a `SessionStart` | none | `UNAVAILABLE` |
//! | client gone (reset, disconnect) | nothing can be sent; resources are released | |
//!
//! The shutdown command is computed by the session's controller for the
//! last good state it had, in `CONTROL_MODE_HOLDING` (it holds the current
//! reference point when tracking, the point it already holds otherwise; see
//! [`crate::session`]; no failsafe cause or reason), or `CONTROL_MODE_FAILSAFE`
//! with `--drain-mode failsafe` (env `FWAV_DRAIN_MODE`), when no good
//! state came yet or after an abort (cause `SERVER_SHUTDOWN`, reason
//! starting `server shutting down`).
//!
//! `SessionStart.state_estimation` (absent or `STATE_ESTIMATION_MODE_NONE`:
//! the states are used as sent) with `STATE_ESTIMATION_MODE_ESTIMATOR` runs
//! the session's estimator on the poses (velocity ignored, may be absent):
//! [`state_estimation_from_pb`] converts it (absent options: the model-aided
//! preset [`EstimatorConfig::model_aided`]; errors name e.g.
//! `start.state_estimation.lead_s`), [`crate::session`] runs it.
//!
//! During shutdown new streams are refused with `UNAVAILABLE` (and the
//! transport refuses new streams and connections); unary work still running
//! when the grace period ends is cancelled, and `fwav serve` exits within
//! the grace period plus 1 s in every case ([`crate::server::RunningServer::wait`]).
//!
//! States outside the server's plausible envelope ([`StreamConfig::envelope`],
//! [`StateEnvelope`]: position, speed, body rate, sequence jumps) are bad
//! states (answered in failsafe, counted against `max_bad_states`).
//!
//! Only states reset the watchdog (a `ClientCommand` does not). An abort puts
//! the vehicle in failsafe at its next state (see [`crate::session`] for why
//! not by an unprompted command): a client that wants it without waiting for
//! its next sample sends the abort followed by its latest state.
//!
//! ## Resources
//!
//! One tokio task per stream; the outbound queue is a bounded channel of
//! [`OUTBOUND_CAPACITY`] messages, so a client that does not read stops the
//! server reading its states (HTTP/2 flow control pushes back) instead of
//! growing memory. At most `limits.max_control_sessions` sessions run at once
//! (`RESOURCE_EXHAUSTED` beyond); [`ControlApi::active_sessions`] is the
//! gauge (also the metric `fwav_control_sessions_active`; commands by mode
//! `fwav_control_commands_total`, failsafes by cause
//! `fwav_control_failsafes_total` (label `reason`: [`FailsafeCause::label`],
//! e.g. `bad_state`, `non_finite_state`, `upside_down`, `aborted`,
//! `watchdog`, `server_shutdown`), `fwav_control_watchdog_expiries_total`,
//! refusals by reason `fwav_control_sessions_refused_total`). Each session
//! runs in a `tracing` span `track_control` with its id and label.
//!
//! Principal types: [`ControlApi`] and [`StreamConfig`].

use std::collections::HashMap;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::Stream;
use nalgebra::{Quaternion, Vector3};
use tokio::sync::mpsc;
use tokio::time::Instant;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status, Streaming};
use tracing::{Instrument, debug, info, info_span, warn};

use super::evaluation::report_to_pb;
use super::{Caller, ServiceContext, convert, pb, status};
use crate::control::{Controller, EstimatorConfig, GainPreset, Gains, GammaYLaw};
use crate::error::InvalidInput;
use crate::session::{
    ActionOutcome, BodyRate, ClientAction, CommandMode, CommandTrigger, DrainMode, EndReason,
    FailsafeCause, OutputKind, OutputMapping, Session, SessionCommand, SessionConfig, SessionEnd,
    StartMode, StateEnvelope, StateEstimation, StateSample, validate_estimator_config,
};

/// Capacity of each session's outbound queue (messages).
pub const OUTBOUND_CAPACITY: usize = 16;

/// Default longest wait for the first message (`SessionStart`).
pub const DEFAULT_SESSION_START_TIMEOUT: Duration = Duration::from_secs(2);

/// Session and connection hygiene: TrackControl's start timeout, per-caller
/// limit, drain mode and state envelope, and the HTTP/2 / TCP settings of
/// every accepted connection (applied by `crate::server`). In
/// `ServerConfig.streams` and [`ServiceContext::streams`]; every field is a
/// `fwav serve` flag.
///
/// ```
/// use std::time::Duration;
/// use fwav::api::control::StreamConfig;
/// let c = StreamConfig::default();
/// assert_eq!(c.session_start_timeout, Duration::from_secs(2));
/// assert_eq!(c.max_sessions_per_caller, 8);
/// assert_eq!(c.preface_timeout, Duration::from_secs(5));
/// assert_eq!(c.idle_timeout, Some(Duration::from_secs(300)));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct StreamConfig {
    /// Longest wait for the `SessionStart` of a TrackControl stream
    /// (`--session-start-timeout-s`, default 2 s); then `DEADLINE_EXCEEDED`.
    pub session_start_timeout: Duration,
    /// Most concurrent sessions of one caller (token name, or peer IP
    /// address without a token; `--max-sessions-per-caller`, default 8).
    pub max_sessions_per_caller: usize,
    /// The final command of every open session at shutdown
    /// (`--drain-mode hold|failsafe`, default hold).
    pub drain_mode: DrainMode,
    /// Plausible envelope of states: outside it a state is bad.
    pub envelope: StateEnvelope,
    /// Interval of HTTP/2 keepalive pings (`--http2-keepalive-s`, default
    /// 20 s; `None` disables them). A peer that does not acknowledge a ping
    /// within [`StreamConfig::http2_keepalive_timeout`] is disconnected.
    pub http2_keepalive_interval: Option<Duration>,
    /// Time to wait for a keepalive ping's acknowledgement (default 10 s).
    pub http2_keepalive_timeout: Duration,
    /// TCP keepalive idle time of accepted sockets (default 60 s).
    pub tcp_keepalive: Option<Duration>,
    /// A connection that has not sent its first 24 bytes (the HTTP/2
    /// client preface, or as much of a TLS handshake) within this time is
    /// closed (`--preface-timeout-s`, default 5 s).
    pub preface_timeout: Duration,
    /// After this age a connection is sent GOAWAY: it takes no new
    /// streams, and the streams open on it finish normally (none is cut)
    /// (`--max-connection-age-s`, default 1 h; `None`: no limit).
    pub max_connection_age: Option<Duration>,
    /// A connection that has had no open gRPC stream (no call in flight,
    /// no open TrackControl stream) for this time is closed
    /// (`--idle-timeout-s`, default 300 s; `None`: never). HTTP/2 pings
    /// are not activity; streams are counted, not bytes, so it works the
    /// same under TLS (`crate::server::conn`).
    pub idle_timeout: Option<Duration>,
}

impl Default for StreamConfig {
    fn default() -> Self {
        Self {
            session_start_timeout: DEFAULT_SESSION_START_TIMEOUT,
            max_sessions_per_caller: 8,
            drain_mode: DrainMode::Hold,
            envelope: StateEnvelope::default(),
            http2_keepalive_interval: Some(Duration::from_secs(20)),
            http2_keepalive_timeout: Duration::from_secs(10),
            tcp_keepalive: Some(Duration::from_secs(60)),
            preface_timeout: Duration::from_secs(5),
            max_connection_age: Some(Duration::from_secs(3600)),
            idle_timeout: Some(Duration::from_secs(300)),
        }
    }
}

static NEXT_SESSION: AtomicU64 = AtomicU64::new(1);

/// The ControlService implementation. Clones share the session slots.
#[derive(Debug, Clone)]
pub struct ControlApi {
    ctx: Arc<ServiceContext>,
    slots: Arc<Slots>,
}

impl ControlApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self {
            ctx,
            slots: Arc::new(Slots::default()),
        }
    }

    /// Number of sessions running now (the gauge).
    pub fn active_sessions(&self) -> usize {
        self.slots.active.load(Ordering::SeqCst)
    }
}

/// The session slots: how many run, and how many per caller.
#[derive(Debug, Default)]
struct Slots {
    active: AtomicUsize,
    per_caller: Mutex<HashMap<String, usize>>,
}

/// Holds one session slot; releases it on drop (whatever ends the task).
struct SessionSlot {
    slots: Arc<Slots>,
    caller: String,
}

impl SessionSlot {
    /// A slot for `caller`, or why not (the `sessions_refused` reason and
    /// the message).
    fn acquire(
        slots: &Arc<Slots>,
        caller: &str,
        max: usize,
        per_caller: usize,
    ) -> Result<Self, (&'static str, String)> {
        let mut map = slots
            .per_caller
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let mine = map.get(caller).copied().unwrap_or(0);
        if slots.active.load(Ordering::SeqCst) >= max {
            return Err((
                "max_sessions",
                format!(
                    "{max} TrackControl sessions are running (limits.max_control_sessions); try later"
                ),
            ));
        }
        if mine >= per_caller {
            return Err((
                "max_sessions_per_caller",
                format!(
                    "this caller already runs {mine} TrackControl sessions (at most {per_caller} per caller)"
                ),
            ));
        }
        map.insert(caller.to_owned(), mine + 1);
        let n = slots.active.fetch_add(1, Ordering::SeqCst) + 1;
        ::metrics::gauge!("fwav_control_sessions_active").set(n as f64);
        Ok(Self {
            slots: slots.clone(),
            caller: caller.to_owned(),
        })
    }
}

impl Drop for SessionSlot {
    fn drop(&mut self) {
        let mut map = self
            .slots
            .per_caller
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(n) = map.get_mut(&self.caller) {
            *n -= 1;
            if *n == 0 {
                map.remove(&self.caller);
            }
        }
        let n = self.slots.active.fetch_sub(1, Ordering::SeqCst) - 1;
        ::metrics::gauge!("fwav_control_sessions_active").set(n as f64);
    }
}

/// Who a session belongs to for the per-caller limit: the token's name
/// (`token:<name>`), or without a token the peer's IP address (`peer:<ip>`).
fn caller_key<T>(request: &Request<T>) -> String {
    match request.extensions().get::<Caller>() {
        Some(c) if c.name != Caller::anonymous().name => format!("token:{}", c.name),
        _ => request
            .remote_addr()
            .map_or_else(|| "peer:unknown".to_owned(), |a| format!("peer:{}", a.ip())),
    }
}

fn refused(reason: &'static str) {
    ::metrics::counter!("fwav_control_sessions_refused_total", "reason" => reason).increment(1);
}

/// Records a command sent (by mode, and failsafes by cause: the
/// `reason` label is [`FailsafeCause::label`]).
fn count_command(c: &SessionCommand) {
    let mode = match c.mode {
        CommandMode::Stabilising => "STABILISING",
        CommandMode::Tracking => "TRACKING",
        CommandMode::Holding => "HOLDING",
        CommandMode::Failsafe => "FAILSAFE",
    };
    ::metrics::counter!("fwav_control_commands_total", "mode" => mode).increment(1);
    if c.mode == CommandMode::Failsafe {
        let cause = c.failsafe_cause.map_or("other", FailsafeCause::label);
        ::metrics::counter!("fwav_control_failsafes_total", "reason" => cause).increment(1);
    }
}

/// Most ClientCommands a session holds unacknowledged (sent without a
/// state in between); one more ends the session as a protocol error
/// (the acknowledgements must fit in one message).
pub const MAX_PENDING_ACTIONS: usize = 1024;

/// `INVALID_ARGUMENT` for a `SessionStart` whose `required_features` this
/// server does not support: one `google.rpc.BadRequest` violation
/// `start.required_features[i]` per unknown name (at most 16 listed, names
/// cut to 64 characters), the message naming them and the supported ones.
pub fn unknown_features_status(required: &[String]) -> Option<Status> {
    let supported = super::supported_features();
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
    Some(status::unknown_features_at(
        format!(
            "{field}: this server does not support the required feature(s) {list} (it supports: {supported_list})"
        ),
        &features,
        &violations,
    ))
}

/// The server half of a TrackControl stream.
pub type TrackControlStream =
    Pin<Box<dyn Stream<Item = Result<pb::TrackControlResponse, Status>> + Send>>;

#[tonic::async_trait]
impl pb::control_service_server::ControlService for ControlApi {
    type TrackControlStream = TrackControlStream;

    async fn track_control(
        &self,
        request: Request<Streaming<pb::TrackControlRequest>>,
    ) -> Result<Response<Self::TrackControlStream>, Status> {
        if self.ctx.shutdown.is_triggered() {
            refused("shutting_down");
            return Err(status::shutting_down());
        }
        let caller = caller_key(&request);
        let slots = self.slots.clone();
        let inbound = request.into_inner();
        let (tx, rx) = mpsc::channel(OUTBOUND_CAPACITY);
        let id = format!("s{}", NEXT_SESSION.fetch_add(1, Ordering::Relaxed));
        let span = info_span!("track_control", session = %id, label = tracing::field::Empty);
        let ctx = self.ctx.clone();
        tokio::spawn(
            async move {
                run_session(ctx, id, inbound, tx, slots, caller).await;
            }
            .instrument(span),
        );
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }
}

type Tx = mpsc::Sender<Result<pb::TrackControlResponse, Status>>;

fn msg(m: pb::track_control_response::Message) -> Result<pb::TrackControlResponse, Status> {
    Ok(pb::TrackControlResponse { message: Some(m) })
}

/// Sends; `false` when the client is gone.
async fn send(tx: &Tx, item: Result<pb::TrackControlResponse, Status>) -> bool {
    tx.send(item).await.is_ok()
}

/// The sending half of an accepted session: the channel, the session's
/// clock (from `SessionAccepted`) and the acknowledgements waiting for the
/// next server message.
struct Outbound {
    tx: Tx,
    accepted_at: Instant,
    acks: Vec<pb::ActionResult>,
}

impl Outbound {
    /// Seconds from acceptance to `t` (server monotonic clock).
    fn since(&self, t: Instant) -> f64 {
        t.saturating_duration_since(self.accepted_at).as_secs_f64()
    }

    /// Sends a command (and records it in the metrics) with the pending
    /// acknowledgements and the server times (`received`: the state's
    /// arrival, or when the watchdog or the drain fired); `false` when the
    /// client is gone.
    async fn command(&mut self, c: &SessionCommand, received: Instant) -> bool {
        count_command(c);
        let mut m = command_to_pb(c);
        m.action_results = std::mem::take(&mut self.acks);
        m.server_received_s = self.since(received);
        m.server_sent_s = self.since(Instant::now()).max(m.server_received_s);
        send(
            &self.tx,
            msg(pb::track_control_response::Message::Command(m)),
        )
        .await
    }

    /// Sends the SessionEnd with the acknowledgements not yet sent.
    async fn end(&mut self, end: &SessionEnd) -> bool {
        let mut m = end_to_pb(end);
        m.action_results = std::mem::take(&mut self.acks);
        send(&self.tx, msg(pb::track_control_response::Message::End(m))).await
    }

    /// Sends the stream's final status.
    async fn status(&self, status: Status) -> bool {
        send(&self.tx, Err(status)).await
    }
}

/// How the session took a ClientCommand, as its acknowledgement.
fn action_result(
    session: &mut Session<Controller>,
    c: &pb::ClientCommand,
    pending: usize,
) -> pb::ActionResult {
    use pb::ActionResultCode as Code;
    let action = match pb::ClientAction::try_from(c.action) {
        Ok(pb::ClientAction::BeginTracking) => Some(ClientAction::BeginTracking),
        Ok(pb::ClientAction::Hold) => Some(ClientAction::Hold),
        Ok(pb::ClientAction::Abort) => Some(ClientAction::Abort),
        Ok(pb::ClientAction::Unspecified) | Err(_) => None,
    };
    let (result, message) = match action {
        None => (
            Code::Unsupported,
            format!(
                "unknown or unspecified ClientAction {}; nothing was done",
                c.action
            ),
        ),
        Some(a) => match session.on_action(a) {
            ActionOutcome::Accepted => (
                Code::Accepted,
                match a {
                    ClientAction::BeginTracking => "tracking (re)starts at the next good state",
                    ClientAction::Hold => "holding from the next good state",
                    ClientAction::Abort => "the next state is answered in failsafe, then the end",
                }
                .to_owned(),
            ),
            ActionOutcome::Rejected(why) => (Code::Rejected, why.to_owned()),
            ActionOutcome::Ignored(why) => (Code::Ignored, why.to_owned()),
        },
    };
    debug!(
        action = c.action,
        command_id = c.command_id,
        ?result,
        pending,
        "client action"
    );
    pb::ActionResult {
        command_id: c.command_id,
        action: c.action,
        result: result as i32,
        message,
    }
}

async fn run_session(
    ctx: Arc<ServiceContext>,
    id: String,
    mut inbound: Streaming<pb::TrackControlRequest>,
    tx: Tx,
    slots: Arc<Slots>,
    caller: String,
) {
    use pb::track_control_request::Message as In;
    use pb::track_control_response::Message as Out;

    let start_timeout = ctx.streams.session_start_timeout;
    let first = tokio::select! {
        r = tokio::time::timeout(start_timeout, inbound.message()) => r,
        _ = ctx.shutdown.wait() => {
            refused("shutting_down");
            send(&tx, Err(status::shutting_down())).await;
            return;
        }
    };
    let start = match first {
        Err(_) => {
            refused("start_timeout");
            send(
                &tx,
                Err(status::session_start_timeout(format!(
                    "no SessionStart within {} s",
                    start_timeout.as_secs_f64()
                ))),
            )
            .await;
            return;
        }
        Ok(Err(e)) => {
            refused("stream_failed");
            debug!(error = %e, "client stream failed before SessionStart");
            if e.code() == tonic::Code::InvalidArgument {
                send(&tx, Err(e)).await;
            }
            return;
        }
        Ok(Ok(None)) => {
            refused("no_start");
            return;
        }
        Ok(Ok(Some(pb::TrackControlRequest {
            message: Some(In::Start(s)),
        }))) => s,
        Ok(Ok(Some(_))) => {
            refused("invalid_start");
            send(
                &tx,
                Err(status::protocol_violation(
                    "start",
                    "the first message must be a SessionStart",
                )),
            )
            .await;
            return;
        }
    };
    // Features first: a client that relies on one this server lacks would
    // misread the rest.
    if let Some(status) = unknown_features_status(&start.required_features) {
        refused("unknown_feature");
        info!("SessionStart refused: {}", status.message());
        send(&tx, Err(status)).await;
        return;
    }
    let (config, controller) = match session_from_pb(&start, &ctx) {
        Ok(v) => v,
        Err(e) => {
            let e = e.within("start");
            refused("invalid_start");
            info!(field = %e.field, "SessionStart refused: {}", e.message);
            send(&tx, Err(e.into())).await;
            return;
        }
    };
    // Only a valid SessionStart takes a slot.
    let _slot = match SessionSlot::acquire(
        &slots,
        &caller,
        ctx.limits.max_control_sessions,
        ctx.streams.max_sessions_per_caller,
    ) {
        Ok(slot) => slot,
        Err((reason, message)) => {
            refused(reason);
            info!(%caller, reason, "session refused");
            send(&tx, Err(status::session_refused(reason, &message))).await;
            return;
        }
    };
    tracing::Span::current().record("label", config.label.as_str());
    // Validated finite and in (0, 3600] s, so this cannot fail; be safe anyway.
    let watchdog =
        Duration::try_from_secs_f64(config.watchdog_timeout_s).unwrap_or(Duration::from_secs(3600));
    let accepted = pb::SessionAccepted {
        session_id: id.clone(),
        trajectory_duration_s: config.trajectory.duration(),
        supported_features: super::supported_features(),
        server_unix_time_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64()),
    };
    info!(watchdog_s = config.watchdog_timeout_s, "session accepted");
    let mut session = Session::new(config, controller);
    let mut out = Outbound {
        tx,
        accepted_at: Instant::now(),
        acks: Vec::new(),
    };
    if !send(&out.tx, msg(Out::Accepted(accepted))).await {
        return;
    }
    let mut last_arrival = out.accepted_at;
    loop {
        let deadline = last_arrival + watchdog;
        let next = tokio::select! {
            r = tokio::time::timeout_at(deadline, inbound.message()) => r,
            _ = ctx.shutdown.wait() => {
                let fired = Instant::now();
                let gap = fired.saturating_duration_since(last_arrival).as_secs_f64();
                let (cmd, end) = session.drain(ctx.streams.drain_mode, gap);
                info!(mode = ?cmd.mode, "server shutting down: final command sent");
                if out.command(&cmd, fired).await && out.end(&end).await {
                    out.status(status::shutting_down()).await;
                }
                return;
            }
        };
        let req = match next {
            Err(_) => {
                let fired = Instant::now();
                let gap = fired.saturating_duration_since(last_arrival).as_secs_f64();
                let (cmd, end) = session.on_watchdog(gap);
                warn!(gap_s = gap, "watchdog expired");
                ::metrics::counter!("fwav_control_watchdog_expiries_total").increment(1);
                if out.command(&cmd, fired).await
                    && out.end(&end).await
                    && end.reason == EndReason::Watchdog
                {
                    out.status(status::watchdog(end.message.clone())).await;
                }
                return;
            }
            Ok(Err(e)) if e.code() == tonic::Code::InvalidArgument => {
                // A message that does not decode: the client is still there.
                info!(error = %e, "undecodable message");
                let end = session.finish(
                    EndReason::ProtocolError,
                    format!("a message did not decode: {}", e.message()),
                );
                if out.end(&end).await {
                    out.status(e).await;
                }
                return;
            }
            Ok(Err(e)) => {
                // Reset or broken transport: the client is most likely gone.
                info!(error = %e, "client stream failed");
                let end = session.finish(
                    EndReason::ClientClosed,
                    format!("client stream failed: {}", e.message()),
                );
                out.end(&end).await;
                return;
            }
            Ok(Ok(None)) => {
                let end = session.finish(EndReason::ClientClosed, "the client closed its stream");
                info!(states = end.states_received, "client closed");
                out.end(&end).await;
                return;
            }
            Ok(Ok(Some(r))) => r,
        };
        match req.message {
            Some(In::State(st)) => {
                last_arrival = Instant::now();
                let outcome = session.on_state(&state_from_pb(&st));
                if !out.command(&outcome.command, last_arrival).await {
                    return;
                }
                if let Some(end) = outcome.end {
                    if end.reason == EndReason::BadStates {
                        warn!(bad_states = end.bad_states, "too many bad states");
                        if out.end(&end).await {
                            out.status(status::bad_states(&end.message)).await;
                        }
                    } else {
                        info!(reason = ?end.reason, "session ended after a state");
                        out.end(&end).await;
                    }
                    return;
                }
            }
            Some(In::Command(c)) => {
                if out.acks.len() >= MAX_PENDING_ACTIONS {
                    warn!("too many client commands without a state");
                    let message = format!(
                        "more than {MAX_PENDING_ACTIONS} ClientCommands without a state in between"
                    );
                    let end = session.finish(EndReason::ProtocolError, message.clone());
                    if out.end(&end).await {
                        out.status(status::protocol_violation("command", &message))
                            .await;
                    }
                    return;
                }
                let ack = action_result(&mut session, &c, out.acks.len());
                out.acks.push(ack);
            }
            Some(In::Start(_)) => {
                let message = "only the first message may be a SessionStart";
                info!("second SessionStart");
                let end = session.finish(EndReason::ProtocolError, message);
                if out.end(&end).await {
                    out.status(status::protocol_violation("start", message))
                        .await;
                }
                return;
            }
            None => {
                // No (or an unknown) oneof member: a newer client's message.
                debug!("empty TrackControlRequest ignored");
            }
        }
    }
}

fn opt(dst: &mut f64, src: Option<f64>) {
    if let Some(v) = src {
        *dst = v;
    }
}

/// Controller gains from the wire: the preset's values overridden by the
/// fields present; validated (field paths relative to `ControllerGains`).
pub fn gains_from_pb(g: Option<&pb::ControllerGains>) -> Result<Gains, InvalidInput> {
    let Some(g) = g else {
        return Ok(Gains::preset(GainPreset::Paper));
    };
    let preset = match pb::GainPreset::try_from(g.preset) {
        Ok(pb::GainPreset::Unspecified | pb::GainPreset::Paper) => GainPreset::Paper,
        Ok(pb::GainPreset::Flown) => GainPreset::Flown,
        Err(_) => {
            return Err(InvalidInput::new(
                "preset",
                format!("unknown GainPreset {}", g.preset),
            ));
        }
    };
    let mut out = Gains::preset(preset);
    if let Some(v) =
        convert::opt_vec3_from_pb("position_gain_per_s", g.position_gain_per_s.as_ref())?
    {
        out.position_gain = v;
    }
    if let Some(v) =
        convert::opt_vec3_from_pb("velocity_gain_per_s", g.velocity_gain_per_s.as_ref())?
    {
        out.velocity_gain = v;
    }
    opt(
        &mut out.velocity_tanh_scale_per_m,
        g.velocity_tanh_scale_per_m,
    );
    opt(
        &mut out.acceleration_tanh_scale_per_m,
        g.acceleration_tanh_scale_per_m,
    );
    opt(&mut out.hysteresis_delta, g.hysteresis_delta);
    opt(&mut out.heading_gain, g.heading_gain_rad_per_s);
    opt(&mut out.heading_rate_gain, g.heading_rate_gain_per_s);
    opt(&mut out.gamma_bound_min, g.gamma_bound_min);
    opt(&mut out.gamma_bound_max, g.gamma_bound_max);
    match pb::GammaYLaw::try_from(g.gamma_y_law) {
        Ok(pb::GammaYLaw::Unspecified) => {}
        Ok(pb::GammaYLaw::Robust) => out.gamma_y_law = GammaYLaw::Robust,
        Ok(pb::GammaYLaw::HeadingError) => out.gamma_y_law = GammaYLaw::HeadingError,
        Err(_) => {
            return Err(InvalidInput::new(
                "gamma_y_law",
                format!("unknown GammaYLaw {}", g.gamma_y_law),
            ));
        }
    }
    opt(&mut out.gamma_y_max, g.gamma_y_max);
    opt(&mut out.gamma_x_min, g.gamma_x_min);
    opt(&mut out.gamma_x_max, g.gamma_x_max);
    opt(&mut out.rudder_gain, g.rudder_gain_rad);
    opt(&mut out.elevator_gain, g.elevator_gain_rad);
    opt(&mut out.rudder_rate_damping, g.rudder_rate_damping_s);
    opt(&mut out.elevator_rate_damping, g.elevator_rate_damping_s);
    opt(
        &mut out.filter_natural_frequency_rad_per_s,
        g.filter_natural_frequency_rad_per_s,
    );
    opt(&mut out.filter_damping, g.filter_damping_ratio);
    opt(
        &mut out.disturbance_observer_bandwidth_rad_per_s,
        g.disturbance_observer_bandwidth_rad_per_s,
    );
    opt(
        &mut out.disturbance_observer_limit_m_per_s2,
        g.disturbance_observer_limit_m_per_s2,
    );
    opt(&mut out.hover_velocity_gain, g.hover_velocity_gain_per_s);
    out.validate()?;
    Ok(out)
}

/// Controller gains on the wire, every wire field set (as `preset`; the
/// non-wire tuning fields of [`Gains`] are not part of the message).
pub fn gains_to_pb(g: &Gains, preset: GainPreset) -> pb::ControllerGains {
    pb::ControllerGains {
        preset: match preset {
            GainPreset::Paper => pb::GainPreset::Paper,
            GainPreset::Flown => pb::GainPreset::Flown,
        } as i32,
        position_gain_per_s: Some(convert::vec3_to_pb(&g.position_gain)),
        velocity_gain_per_s: Some(convert::vec3_to_pb(&g.velocity_gain)),
        velocity_tanh_scale_per_m: Some(g.velocity_tanh_scale_per_m),
        acceleration_tanh_scale_per_m: Some(g.acceleration_tanh_scale_per_m),
        hysteresis_delta: Some(g.hysteresis_delta),
        heading_gain_rad_per_s: Some(g.heading_gain),
        heading_rate_gain_per_s: Some(g.heading_rate_gain),
        gamma_bound_min: Some(g.gamma_bound_min),
        gamma_bound_max: Some(g.gamma_bound_max),
        gamma_y_law: match g.gamma_y_law {
            GammaYLaw::Robust => pb::GammaYLaw::Robust,
            GammaYLaw::HeadingError => pb::GammaYLaw::HeadingError,
        } as i32,
        gamma_y_max: Some(g.gamma_y_max),
        gamma_x_min: Some(g.gamma_x_min),
        gamma_x_max: Some(g.gamma_x_max),
        rudder_gain_rad: Some(g.rudder_gain),
        elevator_gain_rad: Some(g.elevator_gain),
        rudder_rate_damping_s: Some(g.rudder_rate_damping),
        elevator_rate_damping_s: Some(g.elevator_rate_damping),
        filter_natural_frequency_rad_per_s: Some(g.filter_natural_frequency_rad_per_s),
        filter_damping_ratio: Some(g.filter_damping),
        disturbance_observer_bandwidth_rad_per_s: Some(g.disturbance_observer_bandwidth_rad_per_s),
        disturbance_observer_limit_m_per_s2: Some(g.disturbance_observer_limit_m_per_s2),
        hover_velocity_gain_per_s: Some(g.hover_velocity_gain),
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
    let trajectory = convert::required_trajectory("trajectory", s.trajectory.as_ref())?;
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
    let gains = gains_from_pb(s.gains.as_ref()).map_err(|e| e.within("gains"))?;
    let vehicle = convert::vehicle_from_pb(s.vehicle.as_ref(), &ctx.default_vehicle)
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
    let origin = convert::origin_policy_from_pb(s.origin_policy)?;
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
        gains: Some(gains_to_pb(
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

fn mode_to_pb(m: CommandMode) -> pb::ControlMode {
    match m {
        CommandMode::Stabilising => pb::ControlMode::Stabilising,
        CommandMode::Tracking => pb::ControlMode::Tracking,
        CommandMode::Holding => pb::ControlMode::Holding,
        CommandMode::Failsafe => pb::ControlMode::Failsafe,
    }
}

/// A session command on the wire.
pub fn command_to_pb(c: &SessionCommand) -> pb::ActuatorCommand {
    let v = convert::vec3_to_pb;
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

/// A session end on the wire.
pub fn end_to_pb(e: &SessionEnd) -> pb::SessionEnd {
    pb::SessionEnd {
        reason: match e.reason {
            EndReason::ClientClosed => pb::SessionEndReason::ClientClosed,
            EndReason::Aborted => pb::SessionEndReason::Aborted,
            EndReason::Watchdog => pb::SessionEndReason::Watchdog,
            EndReason::BadStates => pb::SessionEndReason::BadStates,
            EndReason::ServerShutdown => pb::SessionEndReason::ServerShutdown,
            EndReason::ProtocolError => pb::SessionEndReason::ProtocolError,
        } as i32,
        message: e.message.clone(),
        report: Some(report_to_pb(&e.report)),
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
    fn gains_take_the_preset_then_the_fields_present() {
        assert_eq!(
            gains_from_pb(None).unwrap(),
            Gains::preset(GainPreset::Paper)
        );
        let g = gains_from_pb(Some(&pb::ControllerGains {
            preset: pb::GainPreset::Flown as i32,
            heading_gain_rad_per_s: Some(2.5),
            position_gain_per_s: Some(pb::Vector3 {
                x: 0.5,
                y: 0.6,
                z: 0.7,
            }),
            ..Default::default()
        }))
        .unwrap();
        let flown = Gains::preset(GainPreset::Flown);
        assert_eq!(g.heading_gain, 2.5);
        assert_eq!(g.position_gain, Vector3::new(0.5, 0.6, 0.7));
        assert_eq!(g.velocity_gain, flown.velocity_gain);
        assert_eq!(g.gamma_y_law, flown.gamma_y_law);
        let law = gains_from_pb(Some(&pb::ControllerGains {
            gamma_y_law: pb::GammaYLaw::Robust as i32,
            preset: pb::GainPreset::Flown as i32,
            ..Default::default()
        }))
        .unwrap();
        assert_eq!(law.gamma_y_law, GammaYLaw::Robust);
        let e = gains_from_pb(Some(&pb::ControllerGains {
            preset: 7,
            ..Default::default()
        }))
        .unwrap_err();
        assert_eq!(e.field, "preset");
        // the disturbance observer and hover damping can be switched off
        let paper_law = gains_from_pb(Some(&pb::ControllerGains {
            disturbance_observer_bandwidth_rad_per_s: Some(0.0),
            hover_velocity_gain_per_s: Some(0.0),
            ..Default::default()
        }))
        .unwrap();
        assert_eq!(paper_law.disturbance_observer_bandwidth_rad_per_s, 0.0);
        assert_eq!(paper_law.hover_velocity_gain, 0.0);
        for (g, field) in [
            (
                pb::ControllerGains {
                    disturbance_observer_bandwidth_rad_per_s: Some(-1.0),
                    ..Default::default()
                },
                "disturbance_observer_bandwidth_rad_per_s",
            ),
            (
                pb::ControllerGains {
                    disturbance_observer_limit_m_per_s2: Some(f64::NAN),
                    ..Default::default()
                },
                "disturbance_observer_limit_m_per_s2",
            ),
            (
                pb::ControllerGains {
                    hover_velocity_gain_per_s: Some(f64::INFINITY),
                    ..Default::default()
                },
                "hover_velocity_gain_per_s",
            ),
        ] {
            assert_eq!(gains_from_pb(Some(&g)).unwrap_err().field, field);
        }
    }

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

    #[test]
    fn gains_round_trip_through_the_wire() {
        for preset in [GainPreset::Paper, GainPreset::Flown] {
            let g = Gains::preset(preset);
            let back = gains_from_pb(Some(&gains_to_pb(&g, preset))).unwrap();
            assert_eq!(back, g, "{preset:?}");
        }
    }
}
