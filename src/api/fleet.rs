//! `FleetService`: the fleet view over [`crate::fleet::Registry`] (the
//! handlers, [`FleetApi`]; conversions in [`super::convert::fleet`]).
//!
//! - `ListSessions`: the registry's records now.
//! - `WatchSessions`: one task per watcher. It sends a snapshot at once
//!   (read for it alone) and then one every period (`rate_hz`, 1-20 Hz,
//!   default 5), and each event as the registry publishes it, into a
//!   bounded queue of [`WATCH_QUEUE_CAPACITY`] messages that the transport
//!   drains. The periodic snapshots are shared: every watcher's ticks fall
//!   on multiples of its period from one origin, so the watchers of a rate
//!   tick together, and the first of a tick to ask reads the registry,
//!   converts the records and encodes the message for all of them (a
//!   watcher that asks a period or more after its tick reads its own, so
//!   none gets a snapshot older than its period); [`FleetServer`] serves
//!   WatchSessions with [`super::codec::WatchCodec`], which sends those
//!   bytes as they are. A task never waits on its queue: a message that does not
//!   fit is dropped and counted, and the next one that fits is preceded by
//!   a `MissedUpdates` with the counts (events the registry's broadcast
//!   overwrote before the task read them are counted too); a full queue
//!   takes no snapshot. Snapshot ticks missed while the task was not
//!   scheduled are skipped, not bunched. So a watcher that never reads
//!   costs the control sessions nothing but the events' broadcast (which
//!   never waits), and the watchers together one short lock per tick and
//!   session. At most `limits.max_fleet_watchers` watchers are open
//!   (`RESOURCE_EXHAUSTED` `WATCHER_LIMIT`); a watcher ends with
//!   `UNAVAILABLE` when the server shuts down.
//! - `CommandSession`: the command goes to the session's task, which takes
//!   it as its own client's action and answers at once
//!   ([`crate::fleet::Registry::command`]); `NOT_FOUND` for an unknown or
//!   ended id. HOLD is the client's HOLD; RESUME is the client's
//!   BEGIN_TRACKING (the trajectory restarts from its beginning, placed by
//!   the session's origin policy), refused while tracking; ABORT is the
//!   client's ABORT (the failsafe cause on the wire is `OPERATOR_ABORT`).
//! - `GetSessionTrajectory`: the session's reference trajectory and origin.
//!
//! Every RPC needs the `operator` scope ([`crate::server::auth`]).
//!
//! Principal types: [`FleetApi`] (the handlers) and [`FleetServer`] (the
//! tonic service the server mounts).

use std::pin::Pin;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, SystemTime};

use futures::Stream;
use prost::Message;
use prost::bytes::Bytes;
use tokio::sync::{OnceCell, mpsc};
use tokio::time::Instant;
use tokio_stream::wrappers::ReceiverStream;
use tonic::server::NamedService;
use tonic::{Request, Response, Status};

use super::codec::WatchCodec;
use super::convert::fleet as fleet_pb;
use super::{Caller, ServiceContext, pb, status};
use crate::fleet::{CommandError, OperatorAction, WatchItem};

/// Capacity of each watcher's outbound queue (messages).
pub const WATCH_QUEUE_CAPACITY: usize = 16;

/// Session records a watcher converts between yields to the runtime while
/// it builds a snapshot (so that a snapshot of a thousand sessions does not
/// hold a worker thread that control sessions are waiting for).
pub const SNAPSHOT_CHUNK: usize = 32;

/// A snapshot of every open session, converted [`SNAPSHOT_CHUNK`] records
/// at a time with a yield in between. (The records are read at once; only
/// the conversion is spread.)
async fn chunked_snapshot(registry: &crate::fleet::Registry) -> pb::ListSessionsResponse {
    let records = registry.list();
    let now = SystemTime::now();
    let mut sessions = Vec::with_capacity(records.len());
    for chunk in records.chunks(SNAPSHOT_CHUNK) {
        tokio::task::yield_now().await;
        sessions.extend(chunk.iter().map(fleet_pb::record_to_pb));
    }
    pb::ListSessionsResponse {
        sessions,
        server_unix_time_s: fleet_pb::unix_s(now),
    }
}

/// The first tick after `now` of a watcher with `period`: the next multiple
/// of `period` since `epoch`, so that every watcher of one rate ticks at
/// the same instants (and those of rates with common multiples at those).
fn first_tick(epoch: Instant, now: Instant, period: Duration) -> Instant {
    let p = period.as_nanos().max(1);
    let elapsed = now.saturating_duration_since(epoch).as_nanos();
    let next = (elapsed / p + 1).saturating_mul(p);
    u64::try_from(next)
        .ok()
        .and_then(|n| epoch.checked_add(Duration::from_nanos(n)))
        .unwrap_or(now + period)
}

/// `snap` as the `WatchSessionsResponse` that carries it, encoded.
fn encode_snapshot(snap: pb::ListSessionsResponse) -> Bytes {
    let m = pb::WatchSessionsResponse {
        message: Some(pb::watch_sessions_response::Message::Snapshot(snap)),
    };
    Bytes::from(m.encode_to_vec())
}

/// One tick's snapshot (encoded, [`encode_snapshot`]), built by the first
/// watcher that asks for it.
type TickCell = Arc<OnceCell<Bytes>>;

/// The snapshots of the ticks now current, shared by the watchers whose
/// ticks fall at the same instant ([`first_tick`]): one registry read, one
/// conversion and one encoding per tick instead of one per watcher.
#[derive(Debug)]
struct SharedSnapshots {
    /// Origin of every watcher's ticks.
    epoch: Instant,
    /// Each current tick: its instant, until when a watcher may still take
    /// its snapshot (its instant plus the longest period of the watchers
    /// that asked for it), and the snapshot.
    ticks: Mutex<Vec<(Instant, Instant, TickCell)>>,
}

impl SharedSnapshots {
    fn new() -> Self {
        Self {
            epoch: Instant::now(),
            ticks: Mutex::new(Vec::new()),
        }
    }

    /// The snapshot of the tick at `tick` for a watcher with `period`,
    /// encoded: shared with every watcher of that tick, built (from the
    /// registry at or after `tick`) by the first to ask. A watcher that
    /// comes a period or more after its tick builds its own, so no watcher
    /// gets a snapshot older than its period. Waits for nothing but the one
    /// build (never on a watcher's queue).
    async fn at(
        &self,
        registry: &crate::fleet::Registry,
        tick: Instant,
        period: Duration,
    ) -> Bytes {
        let now = Instant::now();
        let until = tick + period;
        if now >= until {
            return encode_snapshot(chunked_snapshot(registry).await);
        }
        let cell = {
            let mut ticks = self.ticks.lock().unwrap_or_else(PoisonError::into_inner);
            ticks.retain(|(_, kept_until, _)| *kept_until > now);
            if let Some((_, kept_until, cell)) = ticks.iter_mut().find(|(t, _, _)| *t == tick) {
                *kept_until = (*kept_until).max(until);
                cell.clone()
            } else {
                let cell = TickCell::default();
                ticks.push((tick, until, cell.clone()));
                cell
            }
        };
        cell.get_or_init(|| async { encode_snapshot(chunked_snapshot(registry).await) })
            .await
            .clone()
    }
}

/// The FleetService implementation.
#[derive(Debug, Clone)]
pub struct FleetApi {
    ctx: Arc<ServiceContext>,
    snapshots: Arc<SharedSnapshots>,
}

impl FleetApi {
    /// A service over the shared context (its registry is `ctx.fleet`).
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self {
            ctx,
            snapshots: Arc::new(SharedSnapshots::new()),
        }
    }

    /// WatchSessions: a new watcher's stream of frames (the module's doc
    /// says what it sends when).
    pub fn watch(&self, request: &pb::WatchSessionsRequest) -> Result<WatchFrameStream, Status> {
        if self.ctx.shutdown.is_triggered() {
            return Err(status::shutting_down());
        }
        let period = fleet_pb::watch_rate_from_pb(request)?;
        let max = self.ctx.limits.max_fleet_watchers;
        let mut watcher = self
            .ctx
            .fleet
            .subscribe(max)
            .ok_or_else(|| status::watcher_limit(max))?;
        let (tx, rx) = mpsc::channel(WATCH_QUEUE_CAPACITY);
        let shutdown = self.ctx.shutdown.clone();
        let shared = self.snapshots.clone();
        tokio::spawn(async move {
            use pb::watch_sessions_response::Message as M;
            let mut missed = Missed::default();
            // The first snapshot at once (its own, read now), then the
            // shared one of each tick.
            let first = chunked_snapshot(watcher.registry()).await;
            if !offer(&tx, &mut missed, message(M::Snapshot(first)), true) {
                return;
            }
            let start = first_tick(shared.epoch, Instant::now(), period);
            let mut ticks = tokio::time::interval_at(start, period);
            ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            loop {
                let alive = tokio::select! {
                    () = tx.closed() => false,
                    () = shutdown.wait() => {
                        let _ = tx.try_send(Err(status::shutting_down()));
                        false
                    }
                    tick = ticks.tick() => {
                        if tx.capacity() == 0 {
                            // Do not take a snapshot that cannot be queued.
                            missed.snapshots += 1;
                            true
                        } else {
                            let snap = shared.at(watcher.registry(), tick, period).await;
                            offer(&tx, &mut missed, WatchFrame::Encoded(snap), true)
                        }
                    }
                    item = watcher.next_event() => match item {
                        WatchItem::Event(e) => {
                            offer(&tx, &mut missed, message(M::Event(fleet_pb::event_to_pb(&e))), false)
                        }
                        WatchItem::Missed(n) => {
                            missed.events += n;
                            true
                        }
                        WatchItem::Closed => false,
                    },
                };
                if !alive {
                    break;
                }
            }
        });
        Ok(ReceiverStream::new(rx))
    }
}

/// The path of WatchSessions.
const WATCH_SESSIONS_PATH: &str = "/fwav.v1.FleetService/WatchSessions";

/// FleetService's server: the generated one, except that WatchSessions is
/// served with [`WatchCodec`] (its frames go to the wire as they are, so
/// a tick's snapshot encoded once is not encoded again for each watcher).
/// The generated server's `watch_sessions` ([`FleetApi`]'s, which decodes
/// those frames back into messages) is then not called by the transport.
#[derive(Clone)]
pub struct FleetServer {
    api: FleetApi,
    inner: pb::fleet_service_server::FleetServiceServer<FleetApi>,
    max_message_bytes: usize,
}

impl std::fmt::Debug for FleetServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FleetServer")
            .field("max_message_bytes", &self.max_message_bytes)
            .finish_non_exhaustive()
    }
}

impl FleetServer {
    /// `api` with messages of at most `max_message_bytes` either way.
    pub fn new(api: FleetApi, max_message_bytes: usize) -> Self {
        Self {
            inner: pb::fleet_service_server::FleetServiceServer::new(api.clone())
                .max_decoding_message_size(max_message_bytes)
                .max_encoding_message_size(max_message_bytes),
            api,
            max_message_bytes,
        }
    }
}

impl NamedService for FleetServer {
    const NAME: &'static str =
        <pb::fleet_service_server::FleetServiceServer<FleetApi> as NamedService>::NAME;
}

/// WatchSessions for [`tonic::server::Grpc`] (with [`WatchCodec`]).
struct WatchRoute(FleetApi);

impl tonic::server::ServerStreamingService<pb::WatchSessionsRequest> for WatchRoute {
    type Response = WatchFrame;
    type ResponseStream = WatchFrameStream;
    type Future = std::future::Ready<Result<Response<WatchFrameStream>, Status>>;

    fn call(&mut self, request: Request<pb::WatchSessionsRequest>) -> Self::Future {
        std::future::ready(self.0.watch(request.get_ref()).map(Response::new))
    }
}

impl<B> tower::Service<http::Request<B>> for FleetServer
where
    B: http_body::Body + Send + 'static,
    B::Error: Into<tonic::codegen::StdError> + Send + 'static,
{
    type Response = http::Response<tonic::body::Body>;
    type Error = std::convert::Infallible;
    type Future = tonic::codegen::BoxFuture<Self::Response, Self::Error>;

    fn poll_ready(
        &mut self,
        _cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Result<(), Self::Error>> {
        std::task::Poll::Ready(Ok(()))
    }

    fn call(&mut self, req: http::Request<B>) -> Self::Future {
        if req.uri().path() != WATCH_SESSIONS_PATH {
            return self.inner.call(req);
        }
        let route = WatchRoute(self.api.clone());
        let max = self.max_message_bytes;
        Box::pin(async move {
            let mut grpc = tonic::server::Grpc::new(WatchCodec)
                .apply_max_message_size_config(Some(max), Some(max));
            Ok(grpc.server_streaming(route, req).await)
        })
    }
}

/// The server half of a WatchSessions stream.
pub type WatchSessionsStream =
    Pin<Box<dyn Stream<Item = Result<pb::WatchSessionsResponse, Status>> + Send>>;

/// One message of a WatchSessions stream on its way to the transport.
#[derive(Debug, Clone, PartialEq)]
pub enum WatchFrame {
    /// A message to encode.
    Message(Box<pb::WatchSessionsResponse>),
    /// A `WatchSessionsResponse` encoded already: a tick's snapshot,
    /// encoded once for every watcher of the tick.
    Encoded(Bytes),
}

impl WatchFrame {
    /// The message (an [`WatchFrame::Encoded`] one decoded).
    pub fn into_message(self) -> Result<pb::WatchSessionsResponse, Status> {
        match self {
            Self::Message(m) => Ok(*m),
            Self::Encoded(b) => pb::WatchSessionsResponse::decode(b)
                .map_err(|e| Status::internal(format!("encoded WatchSessionsResponse: {e}"))),
        }
    }
}

/// The server half of a WatchSessions stream as [`FleetServer`] sends it.
pub type WatchFrameStream = ReceiverStream<Result<WatchFrame, Status>>;

type WatchTx = mpsc::Sender<Result<WatchFrame, Status>>;

/// What a watcher lost since it last said so.
#[derive(Debug, Default)]
struct Missed {
    events: u64,
    snapshots: u64,
}

/// `m` as a frame.
fn message(m: pb::watch_sessions_response::Message) -> WatchFrame {
    WatchFrame::Message(Box::new(pb::WatchSessionsResponse { message: Some(m) }))
}

/// Queues `m` without waiting; on a full queue counts it as missed (a
/// snapshot when `snapshot`). A pending `MissedUpdates` goes first.
/// `false` when the watcher is gone.
fn offer(tx: &WatchTx, missed: &mut Missed, m: WatchFrame, snapshot: bool) -> bool {
    use mpsc::error::TrySendError;
    let count = |missed: &mut Missed| {
        if snapshot {
            missed.snapshots += 1;
        } else {
            missed.events += 1;
        }
    };
    if missed.events > 0 || missed.snapshots > 0 {
        let note = pb::watch_sessions_response::Message::Missed(pb::MissedUpdates {
            events: missed.events,
            snapshots: missed.snapshots,
        });
        match tx.try_send(Ok(message(note))) {
            Ok(()) => *missed = Missed::default(),
            Err(TrySendError::Full(_)) => {
                count(missed);
                return true;
            }
            Err(TrySendError::Closed(_)) => return false,
        }
    }
    match tx.try_send(Ok(m)) {
        Ok(()) => true,
        Err(TrySendError::Full(_)) => {
            count(missed);
            true
        }
        Err(TrySendError::Closed(_)) => false,
    }
}

#[tonic::async_trait]
impl pb::fleet_service_server::FleetService for FleetApi {
    async fn list_sessions(
        &self,
        _request: Request<pb::ListSessionsRequest>,
    ) -> Result<Response<pb::ListSessionsResponse>, Status> {
        Ok(Response::new(fleet_pb::snapshot_to_pb(
            &self.ctx.fleet.list(),
            SystemTime::now(),
        )))
    }

    type WatchSessionsStream = WatchSessionsStream;

    /// [`FleetApi::watch`] with its frames decoded into messages. The
    /// server does not call it: [`FleetServer`] serves WatchSessions
    /// with the frames as they are.
    async fn watch_sessions(
        &self,
        request: Request<pb::WatchSessionsRequest>,
    ) -> Result<Response<Self::WatchSessionsStream>, Status> {
        use futures::StreamExt;
        let frames = self.watch(request.get_ref())?;
        Ok(Response::new(
            frames.map(|f| f.and_then(WatchFrame::into_message)).boxed(),
        ))
    }

    async fn command_session(
        &self,
        request: Request<pb::CommandSessionRequest>,
    ) -> Result<Response<pb::CommandSessionResponse>, Status> {
        let operator = request
            .extensions()
            .get::<Caller>()
            .map_or_else(|| Caller::anonymous().name, |c| c.name.clone());
        let r = request.into_inner();
        let command = fleet_pb::operator_command_from_pb(&r, &operator)?;
        let action: OperatorAction = command.action;
        tracing::info!(session = %r.session_id, ?action, %operator, reason = %r.reason, "operator command");
        match self.ctx.fleet.command(&r.session_id, command).await {
            Ok(reply) => {
                let (st, reason) = fleet_pb::outcome_to_pb(action, reply.outcome);
                Ok(Response::new(pb::CommandSessionResponse {
                    status: st as i32,
                    reason,
                    mode: reply.mode.map_or(
                        pb::ControlMode::Unspecified,
                        super::convert::control::mode_to_pb,
                    ) as i32,
                }))
            }
            Err(e @ (CommandError::NotFound(_) | CommandError::Ended(_))) => {
                Err(status::session_not_found(&r.session_id, &e.to_string()))
            }
            Err(e @ CommandError::Busy(_)) => Err(status::exhausted(&e.to_string())),
        }
    }

    async fn get_session_trajectory(
        &self,
        request: Request<pb::GetSessionTrajectoryRequest>,
    ) -> Result<Response<pb::GetSessionTrajectoryResponse>, Status> {
        let id = fleet_pb::session_id_from_pb(&request.get_ref().session_id)?;
        match self.ctx.fleet.get(id) {
            Some(r) => Ok(Response::new(fleet_pb::trajectory_answer_to_pb(&r))),
            None => Err(status::session_not_found(
                id,
                &CommandError::NotFound(id.to_owned()).to_string(),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fleet::Registry;
    use crate::fleet::tests::info;

    /// The number of sessions in an encoded snapshot.
    fn sessions(encoded: &Bytes) -> usize {
        match WatchFrame::Encoded(encoded.clone())
            .into_message()
            .unwrap()
            .message
        {
            Some(pb::watch_sessions_response::Message::Snapshot(s)) => s.sessions.len(),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn ticks_of_one_rate_fall_on_the_same_instants() {
        let epoch = Instant::now();
        let period = Duration::from_millis(100);
        let a = first_tick(epoch, epoch + Duration::from_millis(1234), period);
        let b = first_tick(epoch, epoch + Duration::from_millis(1299), period);
        assert_eq!(a, b);
        assert_eq!(a - epoch, Duration::from_millis(1300));
        // On a tick: the next one (the first snapshot is sent at once).
        let c = first_tick(epoch, epoch + Duration::from_millis(1300), period);
        assert_eq!(c - epoch, Duration::from_millis(1400));
        // 5 Hz ticks are every other 10 Hz tick.
        let d = first_tick(epoch, epoch + Duration::from_millis(1234), 2 * period);
        assert_eq!(d - epoch, Duration::from_millis(1400));
    }

    #[tokio::test]
    async fn watchers_of_one_tick_share_its_snapshot_and_a_late_one_reads_anew() {
        let registry = Registry::default();
        let shared = SharedSnapshots::new();
        let period = Duration::from_secs(1);
        let (_h1, _rx1) = registry.register(info("s1"));
        let tick = Instant::now();
        let a = shared.at(&registry, tick, period).await;
        // A session that starts after the tick's snapshot was built: the
        // tick's other watchers get the same snapshot (at most a period
        // old), not a new one.
        let (_h2, _rx2) = registry.register(info("s2"));
        let b = shared.at(&registry, tick, period).await;
        assert_eq!(a.as_ptr(), b.as_ptr(), "one encoding, shared");
        assert_eq!(sessions(&a), 1);
        // Another tick: a new snapshot.
        let c = shared
            .at(&registry, tick + Duration::from_millis(1), period)
            .await;
        assert_ne!(a.as_ptr(), c.as_ptr());
        assert_eq!(sessions(&c), 2);
        // A watcher a period or more after its tick reads the registry
        // itself (the tick's snapshot may be older than its period).
        let late_tick = Instant::now().checked_sub(2 * period).unwrap();
        let d = shared.at(&registry, late_tick, period).await;
        let e = shared.at(&registry, late_tick, period).await;
        assert_ne!(d.as_ptr(), e.as_ptr());
        // Ticks whose every watcher's period is over are forgotten.
        let now = Instant::now();
        let ending = now.checked_sub(Duration::from_millis(950)).unwrap();
        let _ = shared.at(&registry, ending, period).await;
        let slow = now.checked_sub(Duration::from_millis(1500)).unwrap();
        let _ = shared.at(&registry, slow, 2 * period).await;
        tokio::time::sleep(Duration::from_millis(100)).await;
        let _ = shared.at(&registry, Instant::now(), period).await;
        let kept: Vec<Instant> = shared.ticks.lock().unwrap().iter().map(|t| t.0).collect();
        assert!(kept.contains(&slow), "{kept:?}");
        assert!(!kept.contains(&ending) && kept.contains(&tick), "{kept:?}");
    }
}
