//! `fwav load --rpc track --rate-hz R`: paced (open-loop) TrackControl
//! sessions, the way ground stations send states.
//!
//! N sessions, each on its own TrackControl stream, spread round-robin over
//! K HTTP/2 connections. All sessions are opened (SessionStart, then
//! SessionAccepted) before the schedule starts at a common instant `t0`;
//! session `i` sends its state `k` at `t0 + (i / N + k) / R` (absolute
//! deadlines, so the start phases are spread evenly across one period and a
//! late wake-up does not shift later states: open loop, the schedule never
//! waits for an answer). States due in the first `warmup_s` are sent but
//! not measured; then states due in the next `duration_s` are measured.
//!
//! For each measured state: the round trip (state handed to the stream ->
//! its command read back, client clock), and whether the command is
//! **late**: it arrived after that session's next state was due
//! (`due + 1/R`). A state whose command never comes within
//! [`ANSWER_TIMEOUT`] after the schedule's end is **unanswered**. A state
//! that cannot be queued because the stream's send queue is full (the
//! transport is that far behind) is **skipped** (the schedule goes on).
//!
//! Memory per session: with `server_pid` (the server on this machine,
//! Linux), the server's resident memory (`VmRSS` of `/proc/<pid>/status`)
//! before connecting and after every session was accepted, divided by the
//! sessions accepted. The admin listener's metrics have no process-memory
//! metric, so the generator reads the kernel's figure.
//!
//! Fleet watchers: with `watchers > 0`, that many `FleetService/
//! WatchSessions` streams at `watch_rate_hz` run on their own HTTP/2
//! connection and their own runtime on their own thread (as a fleet
//! manager's would run apart from the ground stations: decoding their
//! snapshots must not delay the paced sessions' tasks), from the moment
//! every session is open until the schedule's end, reading everything
//! they are sent; the report counts their snapshots, events and the
//! updates the server says they missed. Comparing runs with and without watchers gives what the
//! fleet view costs the control path (BENCHMARKS.md).
//!
//! A server that drains (shutdown) sends each session one final command
//! that answers no state (`COMMAND_TRIGGER_SHUTDOWN`): it is counted in
//! `sessions_drained`, not as an error or an unexpected answer; the states
//! in flight then are unanswered.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use futures::future::BoxFuture;
use serde::Serialize;
use tokio::sync::{mpsc, oneshot, watch};
use tokio::time::Instant;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::ReceiverStream;

use super::CliError;
use super::client::AuthChannel;
use super::load::{Percentiles, hover_state, track_session_start};
use crate::api::pb;

use pb::track_control_request::Message as Req;
use pb::track_control_response::Message as Resp;

/// How long after the schedule's end the generator waits for the last
/// commands before counting them unanswered.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(2);

/// Watchdog of the paced sessions, s: every session is opened before the
/// first state of any is sent.
pub const OPEN_WATCHDOG_S: f64 = 30.0;

/// Capacity of each session's send queue (states not yet taken by the
/// transport).
pub const SEND_QUEUE: usize = 64;

/// Sessions per HTTP/2 connection when `--connections` is not given (half
/// of the common server default of 200 concurrent streams).
pub const SESSIONS_PER_CONNECTION: usize = 100;

/// What to run.
#[derive(Debug, Clone)]
pub struct PacedConfig {
    /// Sessions (streams).
    pub sessions: usize,
    /// States per second per session, Hz.
    pub rate_hz: f64,
    /// Measured time, s.
    pub duration_s: f64,
    /// Time before the measured window, s (states sent, not measured).
    pub warmup_s: f64,
    /// PID of the server process for the memory figures (Linux).
    pub server_pid: Option<u32>,
    /// Fleet watchers (WatchSessions streams) during the run.
    pub watchers: usize,
    /// Snapshot rate each watcher asks for, Hz.
    pub watch_rate_hz: f64,
}

/// The paced run's result (printed as JSON by `fwav load`).
#[derive(Debug, Default, Serialize)]
pub struct PacedReport {
    /// Always `track`.
    pub rpc: &'static str,
    /// Always `paced`.
    pub mode: &'static str,
    /// Sessions requested.
    pub sessions: usize,
    /// HTTP/2 connections the sessions were spread over.
    pub connections: usize,
    /// States per second per session, Hz.
    pub rate_hz: f64,
    /// Warm-up, s.
    pub warmup_s: f64,
    /// Measured window, s.
    pub duration_s: f64,
    /// Sessions the server accepted.
    pub sessions_accepted: usize,
    /// Sessions that ended with the server's shutdown command.
    pub sessions_drained: usize,
    /// States due in the measured window over all sessions (the schedule).
    pub states_scheduled: usize,
    /// States of the window handed to the transport.
    pub states_sent: usize,
    /// States of the window not sent: the send queue was full.
    pub states_skipped: usize,
    /// Commands answering states of the window.
    pub commands: usize,
    /// Commands of the window that arrived after the session's next state
    /// was due.
    pub late: usize,
    /// States of the window without a command (within [`ANSWER_TIMEOUT`]
    /// after the schedule's end, or before the stream ended).
    pub unanswered: usize,
    /// Commands (of any state) that came after the answer timeout, while
    /// the stream was closing; their states are counted unanswered.
    pub answered_after_timeout: usize,
    /// Answers that match no state sent (should be 0).
    pub unexpected: usize,
    /// Failed sessions and streams by gRPC code name (or what went wrong).
    pub errors: BTreeMap<String, usize>,
    /// Commands of the window per second of the window.
    pub throughput_per_s: f64,
    /// Round trip state -> command of the window's states, microseconds.
    pub latency_us: Percentiles,
    /// How late the generator handed states to the transport after their
    /// due time, microseconds (the generator's own scheduling delay).
    pub send_lag_us: Percentiles,
    /// Server memory, when `--server-pid` was given.
    pub memory: Option<MemoryReport>,
    /// The fleet watchers, when there were any.
    pub watch: Option<WatchReport>,
}

/// What the fleet watchers of a paced run received.
#[derive(Debug, Default, Serialize)]
pub struct WatchReport {
    /// Watchers asked for.
    pub watchers: usize,
    /// Their snapshot rate, Hz.
    pub rate_hz: f64,
    /// Watchers whose stream opened.
    pub opened: usize,
    /// Snapshots received (all watchers).
    pub snapshots: u64,
    /// Session records in those snapshots.
    pub records: u64,
    /// Events received.
    pub events: u64,
    /// Snapshots the server said were missed (`MissedUpdates`).
    pub missed_snapshots: u64,
    /// Events the server said were missed.
    pub missed_events: u64,
    /// Failed watchers by gRPC code name.
    pub errors: BTreeMap<String, usize>,
}

/// One watcher's counts.
#[derive(Debug, Default)]
struct WatchResult {
    opened: bool,
    snapshots: u64,
    records: u64,
    events: u64,
    missed_snapshots: u64,
    missed_events: u64,
    error: Option<String>,
}

/// One WatchSessions message as a paced run's watcher reads it: its kind
/// (the oneof's field number), the session records of a snapshot (counted
/// by skipping over them, not decoded) and, for a `MissedUpdates`, its
/// counts. A fleet manager on another machine decodes everything; on this
/// one the generator must not spend the cores it shares with the server
/// on that, so a watcher reads only what the report counts.
#[derive(Debug, Default)]
struct WatchFrame {
    /// 1 snapshot, 2 event, 3 missed (WatchSessionsResponse's field numbers).
    kind: u32,
    /// Records of a snapshot.
    records: u64,
    /// A MissedUpdates' counts.
    missed: Option<pb::MissedUpdates>,
}

/// The top-level fields of `buf` as (field number, length-delimited
/// payload); other wire types are skipped.
fn fields(mut buf: &[u8]) -> Result<Vec<(u32, &[u8])>, String> {
    use prost::encoding::{WireType, decode_key, decode_varint};
    let mut out = Vec::new();
    while !buf.is_empty() {
        let (tag, wire) = decode_key(&mut buf).map_err(|e| e.to_string())?;
        match wire {
            WireType::LengthDelimited => {
                let n = decode_varint(&mut buf).map_err(|e| e.to_string())?;
                let n = usize::try_from(n).map_err(|_| "length overflows".to_owned())?;
                if n > buf.len() {
                    return Err("truncated field".into());
                }
                let (payload, rest) = buf.split_at(n);
                out.push((tag, payload));
                buf = rest;
            }
            WireType::Varint => {
                decode_varint(&mut buf).map_err(|e| e.to_string())?;
            }
            WireType::SixtyFourBit if buf.len() >= 8 => buf = &buf[8..],
            WireType::ThirtyTwoBit if buf.len() >= 4 => buf = &buf[4..],
            _ => return Err("unexpected wire type".into()),
        }
    }
    Ok(out)
}

impl WatchFrame {
    fn parse(body: &[u8]) -> Result<Self, String> {
        let mut frame = WatchFrame::default();
        if let Some(&(kind, payload)) = fields(body)?.first() {
            frame.kind = kind;
            match kind {
                1 => {
                    frame.records =
                        fields(payload)?.iter().filter(|(tag, _)| *tag == 1).count() as u64;
                }
                3 => {
                    frame.missed =
                        Some(prost::Message::decode(payload).map_err(|e| e.to_string())?);
                }
                _ => {}
            }
        }
        Ok(frame)
    }
}

/// The watchers' codec: prost for the request, [`WatchFrame`] for answers.
#[derive(Debug, Default, Clone, Copy)]
struct WatchCodec;

/// [`WatchCodec`]'s decoder.
#[derive(Debug, Default, Clone, Copy)]
struct WatchFrameDecoder;

impl tonic::codec::Decoder for WatchFrameDecoder {
    type Item = WatchFrame;
    type Error = tonic::Status;

    fn decode(
        &mut self,
        src: &mut tonic::codec::DecodeBuf<'_>,
    ) -> Result<Option<WatchFrame>, tonic::Status> {
        use prost::bytes::Buf;
        let body = src.copy_to_bytes(src.remaining());
        WatchFrame::parse(&body)
            .map(Some)
            .map_err(|e| tonic::Status::internal(format!("WatchSessionsResponse: {e}")))
    }
}

impl tonic::codec::Codec for WatchCodec {
    type Encode = pb::WatchSessionsRequest;
    type Decode = WatchFrame;
    type Encoder = tonic_prost::ProstEncoder<pb::WatchSessionsRequest>;
    type Decoder = WatchFrameDecoder;

    fn encoder(&mut self) -> Self::Encoder {
        tonic_prost::ProstCodec::<pb::WatchSessionsRequest, pb::WatchSessionsResponse>::default()
            .encoder()
    }

    fn decoder(&mut self) -> Self::Decoder {
        WatchFrameDecoder
    }
}

/// One fleet watcher: WatchSessions at `rate_hz` until `end`.
async fn watcher(channel: AuthChannel, rate_hz: f64, end: Instant) -> WatchResult {
    let mut out = WatchResult::default();
    let mut grpc = tonic::client::Grpc::new(channel);
    let opened = async {
        grpc.ready()
            .await
            .map_err(|e| tonic::Status::unavailable(e.to_string()))?;
        grpc.server_streaming(
            tonic::Request::new(pb::WatchSessionsRequest {
                rate_hz: Some(rate_hz),
            }),
            http::uri::PathAndQuery::from_static("/fwav.v1.FleetService/WatchSessions"),
            WatchCodec,
        )
        .await
    };
    let mut stream = match opened.await {
        Ok(s) => s.into_inner(),
        Err(s) => {
            out.error = Some(code_name(&s));
            return out;
        }
    };
    out.opened = true;
    loop {
        tokio::select! {
            () = tokio::time::sleep_until(end) => break,
            m = stream.next() => match m {
                Some(Ok(frame)) => match frame.kind {
                    1 => {
                        out.snapshots += 1;
                        out.records += frame.records;
                    }
                    2 => out.events += 1,
                    3 => {
                        let m = frame.missed.unwrap_or_default();
                        out.missed_snapshots += m.snapshots;
                        out.missed_events += m.events;
                    }
                    _ => {}
                },
                Some(Err(s)) => {
                    out.error = Some(code_name(&s));
                    break;
                }
                None => {
                    out.error = Some("stream ended".into());
                    break;
                }
            },
        }
    }
    out
}

/// The server's resident memory (`VmRSS`) around opening the sessions.
#[derive(Debug, Default, Serialize)]
pub struct MemoryReport {
    /// PID read.
    pub pid: u32,
    /// Before the generator connected, KiB.
    pub before_kib: u64,
    /// With every session open, before the schedule, KiB.
    pub sessions_open_kib: u64,
    /// After the measured window, sessions still open, KiB.
    pub after_run_kib: u64,
    /// `(sessions_open - before) / sessions_accepted`, KiB.
    pub per_session_kib: f64,
}

/// `VmRSS` of process `pid` in KiB, from `/proc/<pid>/status`.
pub fn resident_kib(pid: u32) -> Result<u64, CliError> {
    let path = format!("/proc/{pid}/status");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| CliError::Other(format!("--server-pid {pid}: cannot read {path}: {e}")))?;
    text.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .ok_or_else(|| CliError::Other(format!("--server-pid {pid}: no VmRSS in {path}")))
}

/// What one session saw.
#[derive(Default)]
struct SessionResult {
    accepted: bool,
    drained: bool,
    scheduled: usize,
    sent: usize,
    skipped: usize,
    commands: usize,
    late: usize,
    unanswered: usize,
    after_timeout: usize,
    unexpected: usize,
    error: Option<String>,
    latencies: Vec<Duration>,
    send_lags: Vec<Duration>,
}

/// One state in flight.
struct InFlight {
    sequence: u64,
    sent: Instant,
    next_due: Instant,
    measured: bool,
}

/// The schedule of one session.
#[derive(Clone, Copy)]
struct Schedule {
    first_due: Instant,
    period: Duration,
    measure_from: Instant,
    end: Instant,
}

impl Schedule {
    fn due(&self, k: u32) -> Instant {
        self.first_due + self.period * k
    }
}

/// Opens the fleet watchers' connection; called on the watchers' own
/// runtime (a tonic channel is driven by the runtime it was made on).
pub type WatchConnector =
    Box<dyn FnOnce() -> BoxFuture<'static, Result<AuthChannel, CliError>> + Send>;

/// Where the watchers' thread sends their results.
type WatchersDone = oneshot::Receiver<Result<Vec<WatchResult>, CliError>>;

/// Starts the watchers' thread: it connects, waits for the schedule's
/// `end` (sent once every session is open) and runs `n` watchers until
/// then; their results come back on the returned receiver.
fn start_watchers(
    n: usize,
    rate_hz: f64,
    connector: WatchConnector,
) -> Result<(oneshot::Sender<Instant>, WatchersDone), CliError> {
    let (go_tx, go_rx) = oneshot::channel::<Instant>();
    let (done_tx, done_rx) = oneshot::channel();
    std::thread::Builder::new()
        .name("fwav-load-watchers".into())
        .spawn(move || {
            let result = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .map_err(|e| CliError::Other(format!("watchers' runtime: {e}")))
                .and_then(|rt| {
                    rt.block_on(async move {
                        let channel = connector().await?;
                        let Ok(end) = go_rx.await else {
                            return Ok(Vec::new());
                        };
                        let runs = (0..n).map(|_| watcher(channel.clone(), rate_hz, end));
                        Ok(futures::future::join_all(runs).await)
                    })
                });
            let _ = done_tx.send(result);
        })
        .map_err(|e| CliError::Other(format!("watchers' thread: {e}")))?;
    Ok((go_tx, done_rx))
}

/// Runs the paced load over `channels` (sessions round-robin), with
/// `cfg.watchers` fleet watchers on a connection `watch` opens (needed when
/// there are watchers).
pub async fn run(
    cfg: PacedConfig,
    channels: Vec<AuthChannel>,
    watch: Option<WatchConnector>,
) -> Result<PacedReport, CliError> {
    if channels.is_empty() {
        return Err(CliError::Other("no connection".into()));
    }
    let watchers = match (watch, cfg.watchers) {
        (_, 0) => None,
        (Some(c), n) => Some(start_watchers(n, cfg.watch_rate_hz, c)?),
        (None, _) => return Err(CliError::Other("watchers need a connection".into())),
    };
    let before = cfg.server_pid.map(resident_kib).transpose()?;
    let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let (t0_tx, t0_rx) = watch::channel(None::<Instant>);
    let (ready_tx, mut ready_rx) = mpsc::channel::<bool>(cfg.sessions.max(1));
    let mut tasks = Vec::with_capacity(cfg.sessions);
    for i in 0..cfg.sessions {
        let channel = channels[i % channels.len()].clone();
        let t0_rx = t0_rx.clone();
        let ready_tx = ready_tx.clone();
        let (n, warmup, duration) = (
            cfg.sessions,
            Duration::from_secs_f64(cfg.warmup_s),
            Duration::from_secs_f64(cfg.duration_s),
        );
        tasks.push(tokio::spawn(async move {
            session(channel, ready_tx, t0_rx, move |t0| Schedule {
                first_due: t0 + period.mul_f64(i as f64 / n as f64),
                period,
                measure_from: t0 + warmup,
                end: t0 + warmup + duration,
            })
            .await
        }));
    }
    drop(ready_tx);
    // Every session accepted (or failed) before the schedule starts.
    let mut accepted = 0;
    for _ in 0..cfg.sessions {
        match ready_rx.recv().await {
            Some(true) => accepted += 1,
            Some(false) => {}
            None => break,
        }
    }
    let open = cfg.server_pid.map(resident_kib).transpose()?;
    let t0 = Instant::now() + Duration::from_millis(100);
    let end = t0 + Duration::from_secs_f64(cfg.warmup_s + cfg.duration_s);
    let watchers = watchers.map(|(go, done)| {
        let _ = go.send(end);
        done
    });
    let _ = t0_tx.send(Some(t0));
    tokio::time::sleep_until(end).await;
    let after = cfg.server_pid.map(resident_kib).transpose()?;

    let mut report = PacedReport {
        rpc: "track",
        mode: "paced",
        sessions: cfg.sessions,
        connections: channels.len(),
        rate_hz: cfg.rate_hz,
        warmup_s: cfg.warmup_s,
        duration_s: cfg.duration_s,
        ..Default::default()
    };
    let mut latencies = Vec::new();
    let mut lags = Vec::new();
    for t in tasks {
        let r = t
            .await
            .map_err(|e| CliError::Other(format!("session task failed: {e}")))?;
        report.sessions_accepted += usize::from(r.accepted);
        report.sessions_drained += usize::from(r.drained);
        report.states_scheduled += r.scheduled;
        report.states_sent += r.sent;
        report.states_skipped += r.skipped;
        report.commands += r.commands;
        report.late += r.late;
        report.unanswered += r.unanswered;
        report.answered_after_timeout += r.after_timeout;
        report.unexpected += r.unexpected;
        if let Some(e) = r.error {
            *report.errors.entry(e).or_default() += 1;
        }
        latencies.extend(r.latencies);
        lags.extend(r.send_lags);
    }
    if let Some(done) = watchers {
        let mut w = WatchReport {
            watchers: cfg.watchers,
            rate_hz: cfg.watch_rate_hz,
            ..WatchReport::default()
        };
        let results = done
            .await
            .map_err(|_| CliError::Other("the watchers' thread failed".into()))??;
        for r in results {
            w.opened += usize::from(r.opened);
            w.snapshots += r.snapshots;
            w.records += r.records;
            w.events += r.events;
            w.missed_snapshots += r.missed_snapshots;
            w.missed_events += r.missed_events;
            if let Some(e) = r.error {
                *w.errors.entry(e).or_default() += 1;
            }
        }
        report.watch = Some(w);
    }
    report.throughput_per_s = report.commands as f64 / cfg.duration_s;
    report.latency_us = Percentiles::of(&mut latencies);
    report.send_lag_us = Percentiles::of(&mut lags);
    if let (Some(pid), Some(before), Some(open), Some(after)) =
        (cfg.server_pid, before, open, after)
    {
        report.memory = Some(MemoryReport {
            pid,
            before_kib: before,
            sessions_open_kib: open,
            after_run_kib: after,
            per_session_kib: (open as f64 - before as f64) / accepted.max(1) as f64,
        });
    }
    Ok(report)
}

/// The gRPC code name of a status, as the report's error key.
fn code_name(s: &tonic::Status) -> String {
    format!("{:?}", s.code())
}

/// One paced session: open, say ready, wait for `t0`, run the schedule,
/// collect the last answers, half-close.
async fn session(
    channel: AuthChannel,
    ready: mpsc::Sender<bool>,
    mut t0: watch::Receiver<Option<Instant>>,
    schedule_at: impl FnOnce(Instant) -> Schedule,
) -> SessionResult {
    let mut out = SessionResult::default();
    let mut c = pb::control_service_client::ControlServiceClient::new(channel);
    let (tx, rx) = mpsc::channel(SEND_QUEUE);
    let opened = async {
        tx.send(pb::TrackControlRequest {
            // Sessions wait for each other before their first state: a
            // watchdog longer than opening a thousand of them takes.
            message: Some(Req::Start(pb::SessionStart {
                watchdog_timeout_s: Some(OPEN_WATCHDOG_S),
                ..track_session_start()
            })),
        })
        .await
        .map_err(|_| "client queue closed".to_owned())?;
        let mut responses = c
            .track_control(ReceiverStream::new(rx))
            .await
            .map_err(|s| code_name(&s))?
            .into_inner();
        match responses.next().await {
            Some(Ok(pb::TrackControlResponse {
                message: Some(Resp::Accepted(_)),
            })) => Ok(responses),
            Some(Err(s)) => Err(code_name(&s)),
            _ => Err("session not accepted".to_owned()),
        }
    };
    let mut responses = match opened.await {
        Ok(r) => r,
        Err(e) => {
            out.error = Some(e);
            let _ = ready.send(false).await;
            return out;
        }
    };
    out.accepted = true;
    let _ = ready.send(true).await;
    drop(ready);
    let t0 = loop {
        if let Some(t) = *t0.borrow_and_update() {
            break t;
        }
        if t0.changed().await.is_err() {
            return out;
        }
    };
    let sch = schedule_at(t0);
    let mut in_flight: VecDeque<InFlight> = VecDeque::with_capacity(SEND_QUEUE);
    let mut k: u32 = 0;
    let mut next_due = sch.due(0);
    let mut sending = next_due < sch.end;
    let give_up = sch.end + ANSWER_TIMEOUT;
    let mut ended = false;
    while sending || !in_flight.is_empty() {
        tokio::select! {
            biased;
            r = responses.next() => match r {
                Some(Ok(pb::TrackControlResponse { message: Some(Resp::Command(cmd)) })) => {
                    let now = Instant::now();
                    match cmd.trigger() {
                        pb::CommandTrigger::State => {
                            // Answers come in order: anything older is lost.
                            while in_flight.front().is_some_and(|f| f.sequence < cmd.sequence) {
                                if in_flight.pop_front().is_some_and(|f| f.measured) {
                                    out.unanswered += 1;
                                }
                            }
                            match in_flight.front() {
                                Some(f) if f.sequence == cmd.sequence => {
                                    if f.measured {
                                        out.commands += 1;
                                        out.latencies.push(now - f.sent);
                                        if now > f.next_due {
                                            out.late += 1;
                                        }
                                    }
                                    in_flight.pop_front();
                                }
                                _ => out.unexpected += 1,
                            }
                        }
                        pb::CommandTrigger::Shutdown => out.drained = true,
                        _ => {
                            out.error = Some(format!("{:?} command", cmd.trigger()));
                            break;
                        }
                    }
                }
                Some(Ok(pb::TrackControlResponse { message: Some(Resp::End(end)) })) => {
                    ended = true;
                    if !out.drained {
                        out.error = Some(format!("session ended early: {:?}", end.reason()));
                    }
                    break;
                }
                Some(Ok(_)) => out.unexpected += 1,
                Some(Err(s)) => {
                    out.error = Some(code_name(&s));
                    ended = true;
                    break;
                }
                None => {
                    out.error = Some("stream ended".into());
                    ended = true;
                    break;
                }
            },
            _ = tokio::time::sleep_until(next_due), if sending => {
                let measured = next_due >= sch.measure_from;
                let sequence = u64::from(k) + 1;
                let state = hover_state(sequence, sch.period.as_secs_f64() * f64::from(k));
                let sent = Instant::now();
                let queued = tx
                    .try_send(pb::TrackControlRequest { message: Some(Req::State(state)) })
                    .is_ok();
                if measured {
                    out.scheduled += 1;
                    out.send_lags.push(sent.saturating_duration_since(next_due));
                }
                if queued {
                    out.sent += usize::from(measured);
                    in_flight.push_back(InFlight {
                        sequence,
                        sent,
                        next_due: next_due + sch.period,
                        measured,
                    });
                } else {
                    out.skipped += usize::from(measured);
                }
                k += 1;
                next_due = sch.due(k);
                sending = next_due < sch.end;
            }
            _ = tokio::time::sleep_until(give_up), if !sending => break,
        }
    }
    out.unanswered += in_flight.iter().filter(|f| f.measured).count();
    drop(tx);
    if !ended {
        // Half-closed: the rest is the SessionEnd and the status.
        let rest = async {
            while let Some(r) = responses.next().await {
                match r {
                    Ok(pb::TrackControlResponse {
                        message: Some(Resp::Command(cmd)),
                    }) if cmd.trigger() == pb::CommandTrigger::Shutdown => out.drained = true,
                    Ok(pb::TrackControlResponse {
                        message: Some(Resp::End(_)),
                    }) => {}
                    // The answer to a state given up on (counted
                    // unanswered): it came after the answer timeout.
                    Ok(pb::TrackControlResponse {
                        message: Some(Resp::Command(cmd)),
                    }) if cmd.trigger() == pb::CommandTrigger::State => {
                        out.after_timeout += 1;
                    }
                    Ok(_) => out.unexpected += 1,
                    Err(_) if out.drained => {}
                    Err(s) => {
                        out.error.get_or_insert_with(|| code_name(&s));
                    }
                }
            }
        };
        if tokio::time::timeout(ANSWER_TIMEOUT, rest).await.is_err() {
            out.error
                .get_or_insert_with(|| "no SessionEnd after close".into());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;

    #[test]
    fn a_watch_frame_counts_what_a_full_decode_finds() {
        let record = |id: &str| pb::SessionRecord {
            session_id: id.into(),
            session_label: "a label".into(),
            position_m: Some(pb::Vector3 {
                x: 1.0,
                y: -2.0,
                z: 0.5,
            }),
            heading_rad: Some(0.3),
            commands_sent: 300,
            ..Default::default()
        };
        let snap = pb::WatchSessionsResponse {
            message: Some(pb::watch_sessions_response::Message::Snapshot(
                pb::ListSessionsResponse {
                    sessions: vec![record("s1"), record("s2"), record("s3")],
                    server_unix_time_s: 1.7e9,
                },
            )),
        };
        let f = WatchFrame::parse(&snap.encode_to_vec()).unwrap();
        assert_eq!((f.kind, f.records), (1, 3));
        let missed = pb::WatchSessionsResponse {
            message: Some(pb::watch_sessions_response::Message::Missed(
                pb::MissedUpdates {
                    events: 7,
                    snapshots: 2,
                },
            )),
        };
        let f = WatchFrame::parse(&missed.encode_to_vec()).unwrap();
        assert_eq!(f.kind, 3);
        assert_eq!(f.missed.unwrap().events, 7);
        let event = pb::WatchSessionsResponse {
            message: Some(pb::watch_sessions_response::Message::Event(
                pb::FleetEvent {
                    session_id: "s1".into(),
                    ..Default::default()
                },
            )),
        };
        assert_eq!(WatchFrame::parse(&event.encode_to_vec()).unwrap().kind, 2);
        assert!(WatchFrame::parse(&[0x0a, 0x05, 0x01]).is_err(), "truncated");
    }
}
