//! `ControlService`: the TrackControl bidirectional stream.
//!
//! This file runs the stream and its clock (the handler, [`ControlApi`]);
//! the conversions are [`super::convert::control`]; the session logic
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
//!    ([`status::unknown_required_features`]: one `google.rpc.BadRequest` violation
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
//!    `failsafe_cause` ([`ctl_pb::failsafe_cause_to_pb`] of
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
//!    abort from the next state on), `REJECTED` with why (a begin-tracking while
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
//! | `CLIENT_ACTION_ABORT`, then states, then the client half-closes | a failsafe command answering every state (cause `CLIENT_ABORT`, reason `aborted by the client`), `SessionEnd` `ABORTED` at the half-close | `OK` |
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
//! [`ctl_pb::state_estimation_from_pb`] converts it (absent options: the model-aided
//! preset [`crate::control::EstimatorConfig::model_aided`]; errors name e.g.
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
//! the vehicle in failsafe from its next state on, every state answered in
//! failsafe until the client half-closes (a vehicle in flight needs a fresh
//! failsafe command at every step of its descent; see [`crate::session`]
//! for the reasons, and for why not by an unprompted command): a client that
//! wants it without waiting for its next sample sends the abort followed by
//! its latest state.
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
use tokio::sync::mpsc;
use tokio::time::Instant;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status, Streaming};
use tracing::{Instrument, debug, info, info_span, warn};

use super::convert::control::{
    self as ctl_pb, command_to_pb, end_to_pb, session_from_pb, state_from_pb,
};
use super::{Caller, ServiceContext, pb, status};
use crate::control::Controller;
use crate::fleet::{
    OperatorAction, OperatorCommand, OperatorReply, OperatorRequest, SessionHandle, SessionInfo,
};
use crate::session::{
    ABORT_REASON, ActionOutcome, ClientAction, CommandMode, DrainMode, EndReason, FailsafeCause,
    Session, SessionCommand, SessionEnd, StateEnvelope,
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

/// The commands-by-mode counters of one session, looked up once (a
/// labelled `counter!` looks its key up in the registry at every call).
#[derive(Debug)]
struct CommandCounters([::metrics::Counter; 4]);

impl CommandCounters {
    fn new() -> Self {
        let c =
            |mode: &'static str| ::metrics::counter!("fwav_control_commands_total", "mode" => mode);
        Self([c("STABILISING"), c("TRACKING"), c("HOLDING"), c("FAILSAFE")])
    }

    /// Records a command sent (by mode, and failsafes by cause: the
    /// `reason` label is [`FailsafeCause::label`]).
    fn count(&self, c: &SessionCommand) {
        let i = match c.mode {
            CommandMode::Stabilising => 0,
            CommandMode::Tracking => 1,
            CommandMode::Holding => 2,
            CommandMode::Failsafe => 3,
        };
        self.0[i].increment(1);
        if c.mode == CommandMode::Failsafe {
            let cause = c.failsafe_cause.map_or("other", FailsafeCause::label);
            ::metrics::counter!("fwav_control_failsafes_total", "reason" => cause).increment(1);
        }
    }
}

/// Most ClientCommands a session holds unacknowledged (sent without a
/// state in between); one more ends the session as a protocol error
/// (the acknowledgements must fit in one message).
pub const MAX_PENDING_ACTIONS: usize = 1024;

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
    /// The session's place in the fleet registry.
    fleet: SessionHandle,
    /// An operator's command taken since the last command sent (its
    /// `operator_override`).
    operator: Option<OperatorCommand>,
    /// The operator's abort, once taken (its failsafe and end name it).
    operator_abort: Option<OperatorCommand>,
    /// This session's command counters.
    counters: CommandCounters,
}

/// The words of an operator's abort in place of the client's.
fn operator_abort_words(c: &OperatorCommand) -> String {
    format!(
        "{} {}: {}",
        crate::fleet::OPERATOR_ABORT_REASON,
        c.operator,
        c.reason
    )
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
        self.counters.count(c);
        let rewritten;
        let c = match &self.operator_abort {
            Some(op) if c.failsafe_cause == Some(FailsafeCause::ClientAbort) => {
                let mut r = c.clone();
                r.failsafe_reason =
                    r.failsafe_reason
                        .replacen(ABORT_REASON, &operator_abort_words(op), 1);
                rewritten = r;
                &rewritten
            }
            _ => c,
        };
        self.fleet.on_command(c);
        let mut m = command_to_pb(c);
        if self.operator_abort.is_some() && c.failsafe_cause == Some(FailsafeCause::ClientAbort) {
            m.failsafe_cause = pb::FailsafeCause::OperatorAbort as i32;
        }
        m.operator_override = self
            .operator
            .take()
            .map(|op| super::convert::fleet::operator_override_to_pb(&op));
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
        if let Some(op) = &self.operator_abort
            && end.reason == EndReason::Aborted
        {
            m.message = m
                .message
                .replacen("aborted by the client", &operator_abort_words(op), 1);
        }
        self.fleet.ended(end.reason, &m.message);
        m.action_results = std::mem::take(&mut self.acks);
        send(&self.tx, msg(pb::track_control_response::Message::End(m))).await
    }

    /// Takes an operator's request as the session's own client action
    /// (RESUME as BEGIN_TRACKING, refused while tracking), publishes it and
    /// answers it.
    fn operator_request(&mut self, session: &mut Session<Controller>, r: OperatorRequest) {
        let mode = self.fleet.mode();
        let outcome = match r.command.action {
            OperatorAction::Hold => session.on_action(ClientAction::Hold),
            OperatorAction::Abort => session.on_action(ClientAction::Abort),
            OperatorAction::Resume
                if mode == Some(CommandMode::Tracking)
                    && !session.is_aborting()
                    && !session.is_ended() =>
            {
                ActionOutcome::Rejected(
                    "the session is tracking; RESUME applies to a holding or stabilising session",
                )
            }
            OperatorAction::Resume => session.on_action(ClientAction::BeginTracking),
        };
        info!(operator = %r.command.operator, action = ?r.command.action, reason = %r.command.reason, ?outcome, "operator command");
        if outcome == ActionOutcome::Accepted {
            if r.command.action == OperatorAction::Abort {
                self.operator_abort = Some(r.command.clone());
            }
            self.operator = Some(r.command.clone());
        }
        self.fleet.on_operator(r.command, outcome);
        // The operator may have gone (its call cancelled): nothing to do.
        let _ = r.reply.send(OperatorReply { outcome, mode });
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
    let taken = ctl_pb::client_action_from_pb(c.action).map(|a| (a, session.on_action(a)));
    let ack = ctl_pb::action_result_to_pb(c, taken);
    debug!(
        action = c.action,
        command_id = c.command_id,
        result = ?ack.result(),
        pending,
        "client action"
    );
    ack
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
    if let Some(status) =
        status::unknown_required_features(&start.required_features, &super::supported_features())
    {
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
    let accepted = ctl_pb::accepted_to_pb(id.clone(), &config, std::time::SystemTime::now());
    info!(watchdog_s = config.watchdog_timeout_s, "session accepted");
    let info = SessionInfo::new(
        id.clone(),
        config.label.clone(),
        caller.clone(),
        config.trajectory.clone(),
    );
    let mut session = Session::new(config, controller);
    let accepted_at = Instant::now();
    if !send(&tx, msg(Out::Accepted(accepted))).await {
        return;
    }
    // In the fleet view from acceptance to the end (the handle's drop).
    let (fleet, mut operator_requests) = ctx.fleet.register(info);
    let mut out = Outbound {
        tx,
        accepted_at,
        acks: Vec::new(),
        fleet,
        operator: None,
        operator_abort: None,
        counters: CommandCounters::new(),
    };
    let mut last_arrival = out.accepted_at;
    // One watchdog timer and one shutdown waiter for the whole session
    // (re-armed, not re-made, per message: making them took a lock on the
    // runtime's timer and one on the shutdown notifier's waiter list, shared
    // by every session, at each state).
    let watchdog_timer = tokio::time::sleep_until(last_arrival + watchdog);
    tokio::pin!(watchdog_timer);
    let shutdown = ctx.shutdown.wait();
    tokio::pin!(shutdown);
    loop {
        watchdog_timer.as_mut().reset(last_arrival + watchdog);
        let next = tokio::select! {
            // A message that is there wins over the watchdog firing at the
            // same instant.
            r = async {
                tokio::select! {
                    biased;
                    r = inbound.message() => Ok(r),
                    () = watchdog_timer.as_mut() => Err(()),
                }
            } => r,
            () = shutdown.as_mut() => {
                let fired = Instant::now();
                let gap = fired.saturating_duration_since(last_arrival).as_secs_f64();
                let (cmd, end) = session.drain(ctx.streams.drain_mode, gap);
                info!(mode = ?cmd.mode, "server shutting down: final command sent");
                if out.command(&cmd, fired).await && out.end(&end).await {
                    out.status(status::shutting_down()).await;
                }
                return;
            }
            Some(r) = operator_requests.recv() => {
                out.operator_request(&mut session, r);
                continue;
            }
        };
        let req = match next {
            Err(_) => {
                let fired = Instant::now();
                let gap = fired.saturating_duration_since(last_arrival).as_secs_f64();
                let (cmd, end) = session.on_watchdog(gap);
                warn!(gap_s = gap, "watchdog expired");
                out.fleet.on_watchdog(gap);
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
