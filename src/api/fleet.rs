//! `FleetService`: the fleet view over [`crate::fleet::Registry`] (the
//! handlers, [`FleetApi`]; conversions in [`super::convert::fleet`]).
//!
//! - `ListSessions`: the registry's records now.
//! - `WatchSessions`: one task per watcher. It sends a snapshot at once and
//!   then every period (`rate_hz`, 1-20 Hz, default 5), and each event as
//!   the registry publishes it, into a bounded queue of
//!   [`WATCH_QUEUE_CAPACITY`] messages that the transport drains. It never
//!   waits on that queue: a message that does not fit is dropped and
//!   counted, and the next one that fits is preceded by a `MissedUpdates`
//!   with the counts (events the registry's broadcast overwrote before the
//!   task read them are counted too). Snapshot ticks missed while the task
//!   was not scheduled are skipped, not bunched. So a watcher that never
//!   reads costs the control sessions nothing but the events' broadcast
//!   (which never waits) and one short lock per snapshot and session. At
//!   most `limits.max_fleet_watchers` watchers are open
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
//! Principal type: [`FleetApi`].

use std::pin::Pin;
use std::sync::Arc;
use std::time::SystemTime;

use futures::Stream;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status};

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

/// The FleetService implementation.
#[derive(Debug, Clone)]
pub struct FleetApi {
    ctx: Arc<ServiceContext>,
}

impl FleetApi {
    /// A service over the shared context (its registry is `ctx.fleet`).
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }
}

/// The server half of a WatchSessions stream.
pub type WatchSessionsStream =
    Pin<Box<dyn Stream<Item = Result<pb::WatchSessionsResponse, Status>> + Send>>;

type WatchTx = mpsc::Sender<Result<pb::WatchSessionsResponse, Status>>;

/// What a watcher lost since it last said so.
#[derive(Debug, Default)]
struct Missed {
    events: u64,
    snapshots: u64,
}

/// Queues `m` without waiting; on a full queue counts it as missed (a
/// snapshot when `snapshot`). A pending `MissedUpdates` goes first.
/// `false` when the watcher is gone.
fn offer(
    tx: &WatchTx,
    missed: &mut Missed,
    m: pb::watch_sessions_response::Message,
    snapshot: bool,
) -> bool {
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
        match tx.try_send(Ok(pb::WatchSessionsResponse {
            message: Some(note),
        })) {
            Ok(()) => *missed = Missed::default(),
            Err(TrySendError::Full(_)) => {
                count(missed);
                return true;
            }
            Err(TrySendError::Closed(_)) => return false,
        }
    }
    match tx.try_send(Ok(pb::WatchSessionsResponse { message: Some(m) })) {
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

    async fn watch_sessions(
        &self,
        request: Request<pb::WatchSessionsRequest>,
    ) -> Result<Response<Self::WatchSessionsStream>, Status> {
        if self.ctx.shutdown.is_triggered() {
            return Err(status::shutting_down());
        }
        let period = fleet_pb::watch_rate_from_pb(request.get_ref())?;
        let max = self.ctx.limits.max_fleet_watchers;
        let mut watcher = self
            .ctx
            .fleet
            .subscribe(max)
            .ok_or_else(|| status::watcher_limit(max))?;
        let (tx, rx) = mpsc::channel(WATCH_QUEUE_CAPACITY);
        let shutdown = self.ctx.shutdown.clone();
        tokio::spawn(async move {
            use pb::watch_sessions_response::Message as M;
            let mut ticks = tokio::time::interval(period);
            ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            let mut missed = Missed::default();
            loop {
                let alive = tokio::select! {
                    () = tx.closed() => false,
                    () = shutdown.wait() => {
                        let _ = tx.try_send(Err(status::shutting_down()));
                        false
                    }
                    _ = ticks.tick() => {
                        if tx.capacity() == 0 {
                            // Do not build a snapshot that cannot be queued.
                            missed.snapshots += 1;
                            true
                        } else {
                            let snap = chunked_snapshot(watcher.registry()).await;
                            offer(&tx, &mut missed, M::Snapshot(snap), true)
                        }
                    }
                    item = watcher.next_event() => match item {
                        WatchItem::Event(e) => offer(&tx, &mut missed, M::Event(fleet_pb::event_to_pb(&e)), false),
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
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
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
