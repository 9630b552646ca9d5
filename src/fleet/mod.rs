//! The fleet registry: every open TrackControl session as the fleet view
//! sees it, the events that happen to them, and the way an operator's
//! command reaches a session. Transport-independent: `api::fleet` serves it
//! (FleetService), `api::control` publishes into it.
//!
//! Principal types: [`Registry`] (shared by the server's services),
//! [`SessionHandle`] (held by one session's task: publishes its commands,
//! receives operator requests, unregisters on drop), [`SessionRecord`] (one
//! session's static [`SessionInfo`] and its [`LiveState`]), [`FleetEvent`],
//! [`Watcher`] (one subscriber), [`OperatorCommand`] and [`CommandError`].
//!
//! ## The control path never waits for the fleet view
//!
//! - A session publishes after each command it sends: its [`LiveState`] is
//!   written under a mutex of its own that no one holds for longer than a
//!   copy (readers copy the `Copy` struct out); the registry's map is only
//!   locked to insert, remove or list the entries.
//! - Events go into one `tokio::sync::broadcast` channel of
//!   [`EVENT_CAPACITY`] events: sending never waits; a subscriber that
//!   falls more than that behind loses the oldest events and is told how
//!   many ([`Watcher::next_event`] gives [`WatchItem::Missed`]).
//! - Events are sent on changes only: a session's start and end, a change
//!   of its commands' mode, its commands entering failsafe (or the failsafe
//!   cause changing), its watchdog, an operator's command. Steady commands
//!   only update the live state.
//! - Operator requests reach the session task through a bounded channel of
//!   [`OPERATOR_QUEUE`] requests; the session takes each as its own ground
//!   station's action (`crate::session::Session::on_action`) and answers it
//!   at once.
//!
//! ```
//! use fwav::fleet::{Registry, SessionInfo};
//! use fwav::trajectory::{Segment, Trajectory};
//! let registry = Registry::default();
//! let line = Trajectory::new(vec![Segment::new(10.0, [vec![0.0, 0.4], vec![], vec![]])]).unwrap();
//! let (handle, _operator_requests) = registry.register(SessionInfo::new("s1", "demo", "peer:127.0.0.1", line));
//! assert_eq!(registry.list().len(), 1);
//! drop(handle);
//! assert!(registry.list().is_empty());
//! ```

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, SystemTime};

use nalgebra::Vector3;
use thiserror::Error;
use tokio::sync::{broadcast, mpsc, oneshot};

use crate::session::{ActionOutcome, CommandMode, EndReason, FailsafeCause, SessionCommand};
use crate::trajectory::Trajectory;

/// How the failsafe reason of an operator's abort starts (then the
/// operator's name, a colon and the reason), in place of the client's
/// `crate::session::ABORT_REASON`.
pub const OPERATOR_ABORT_REASON: &str = "aborted by operator";

/// Events kept for subscribers; one that falls further behind loses the
/// oldest (and is told how many).
pub const EVENT_CAPACITY: usize = 1024;

/// Operator requests waiting for one session to take them; one more is
/// refused ([`CommandError::Busy`]).
pub const OPERATOR_QUEUE: usize = 8;

/// Longest wait for a session to take an operator's request (it takes it
/// at once unless its task is gone).
pub const OPERATOR_REPLY_TIMEOUT: Duration = Duration::from_secs(5);

/// What does not change over a session's life.
#[derive(Debug, Clone)]
pub struct SessionInfo {
    /// Server-assigned id (`s<n>`).
    pub id: String,
    /// The client's label.
    pub label: String,
    /// Who runs it (`token:<name>` or `peer:<ip>`).
    pub owner: String,
    /// When it was accepted.
    pub started_at: SystemTime,
    /// The reference trajectory as given.
    pub trajectory: Arc<Trajectory>,
}

impl SessionInfo {
    /// A session accepted now.
    pub fn new(
        id: impl Into<String>,
        label: impl Into<String>,
        owner: impl Into<String>,
        trajectory: Trajectory,
    ) -> Self {
        Self {
            id: id.into(),
            label: label.into(),
            owner: owner.into(),
            started_at: SystemTime::now(),
            trajectory: Arc::new(trajectory),
        }
    }
}

/// A session's values from its last command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LiveState {
    /// Mode of the last command (`None` before the first).
    pub mode: Option<CommandMode>,
    /// Reference time along the trajectory of the last tracked command, s.
    pub trajectory_time_s: f64,
    /// Position of the last good state, m (`None` before the first).
    pub position: Option<Vector3<f64>>,
    /// Heading psi of the last good state, rad in (-pi, pi], about
    /// inertial z from +x (`None` before the first).
    pub heading_rad: Option<f64>,
    /// Along-track error of the last command, m.
    pub along_track_m: f64,
    /// Cross-track error of the last command, m.
    pub cross_track_m: f64,
    /// Altitude error of the last command, m.
    pub altitude_m: f64,
    /// Failsafe commands sent.
    pub failsafes: u64,
    /// Commands sent.
    pub commands_sent: u64,
    /// States received (one per command answering a state).
    pub states_received: u64,
    /// Trajectory time and reference position of the last tracked command
    /// (where the trajectory is placed: [`SessionRecord::origin`]).
    pub last_tracked_reference: Option<(f64, Vector3<f64>)>,
    /// Cause of the last failsafe command.
    pub last_failsafe_cause: Option<FailsafeCause>,
}

/// One open session: what does not change and its live state.
#[derive(Debug, Clone)]
pub struct SessionRecord {
    /// Static information.
    pub info: Arc<SessionInfo>,
    /// Live state (a copy).
    pub live: LiveState,
    /// failsafe_reason of the last failsafe command (empty if none).
    pub last_failsafe_reason: String,
}

impl SessionRecord {
    /// The translation the controller applies to the trajectory (reference
    /// = trajectory + origin), m, from the last tracked command (`None`
    /// before the session tracked).
    pub fn origin(&self) -> Option<Vector3<f64>> {
        self.live
            .last_tracked_reference
            .map(|(t, p)| p - self.info.trajectory.position(t))
    }
}

/// An operator's action on a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorAction {
    /// Hold the current reference point (as the client's hold).
    Hold,
    /// From holding or stabilising, track again: the trajectory restarts
    /// from its beginning at the next good state (as the client's
    /// begin-tracking); refused while tracking.
    Resume,
    /// Failsafe at the next state, then the end (as the client's abort).
    Abort,
}

/// An operator's command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OperatorCommand {
    /// What to do.
    pub action: OperatorAction,
    /// Why, in the operator's words.
    pub reason: String,
    /// The operator (token name or `anonymous`).
    pub operator: String,
}

/// How a session took an operator's command: its outcome and the mode of
/// its last command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OperatorReply {
    /// The session's outcome.
    pub outcome: ActionOutcome,
    /// Mode of its last command when it took it.
    pub mode: Option<CommandMode>,
}

/// An operator's command on its way to a session's task, with the channel
/// for the answer.
#[derive(Debug)]
pub struct OperatorRequest {
    /// The command.
    pub command: OperatorCommand,
    /// Where the session answers.
    pub reply: oneshot::Sender<OperatorReply>,
}

/// Why an operator's command did not reach a session.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CommandError {
    /// No open session has this id.
    #[error("no open session {0:?}")]
    NotFound(String),
    /// The session ended before it took the command.
    #[error("session {0:?} ended before it took the command")]
    Ended(String),
    /// The session has [`OPERATOR_QUEUE`] requests waiting.
    #[error("session {0:?} has {OPERATOR_QUEUE} operator commands waiting; retry")]
    Busy(String),
}

/// What happened to a session.
#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// It was accepted (its record then).
    Started(Box<SessionRecord>),
    /// It ended (`None`: its stream was gone before a SessionEnd).
    Ended {
        /// Why.
        reason: Option<EndReason>,
        /// Detail.
        message: String,
    },
    /// Its commands changed mode.
    ModeChanged {
        /// Previous mode (`None`: the first command).
        from: Option<CommandMode>,
        /// New mode.
        to: CommandMode,
    },
    /// Its commands entered failsafe or changed failsafe cause.
    Failsafe {
        /// The cause.
        cause: Option<FailsafeCause>,
        /// The command's failsafe reason.
        reason: String,
    },
    /// Its watchdog expired after `gap_s` s without a state.
    Watchdog {
        /// Time without a state, s.
        gap_s: f64,
    },
    /// An operator commanded it.
    Operator {
        /// The command.
        command: OperatorCommand,
        /// How it was taken.
        outcome: ActionOutcome,
    },
}

impl PartialEq for SessionRecord {
    fn eq(&self, other: &Self) -> bool {
        self.info.id == other.info.id
            && self.live == other.live
            && self.last_failsafe_reason == other.last_failsafe_reason
    }
}

/// One event of one session.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetEvent {
    /// The session's id.
    pub session_id: String,
    /// The session's label.
    pub label: String,
    /// When.
    pub at: SystemTime,
    /// What.
    pub kind: EventKind,
}

struct Entry {
    order: u64,
    info: Arc<SessionInfo>,
    live: Mutex<(LiveState, String)>,
    operator: mpsc::Sender<OperatorRequest>,
}

impl Entry {
    fn live(&self) -> MutexGuard<'_, (LiveState, String)> {
        self.live.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn record(&self) -> SessionRecord {
        let (live, reason) = {
            let g = self.live();
            (g.0, g.1.clone())
        };
        SessionRecord {
            info: self.info.clone(),
            live,
            last_failsafe_reason: reason,
        }
    }
}

struct Inner {
    sessions: Mutex<BTreeMap<String, Arc<Entry>>>,
    next_order: Mutex<u64>,
    events: broadcast::Sender<FleetEvent>,
    watchers: AtomicUsize,
}

/// The registry of open sessions (clones share it).
#[derive(Clone)]
pub struct Registry {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Registry")
            .field("sessions", &self.sessions().len())
            .field("watchers", &self.watchers())
            .finish()
    }
}

impl Default for Registry {
    fn default() -> Self {
        let (events, _) = broadcast::channel(EVENT_CAPACITY);
        Self {
            inner: Arc::new(Inner {
                sessions: Mutex::new(BTreeMap::new()),
                next_order: Mutex::new(0),
                events,
                watchers: AtomicUsize::new(0),
            }),
        }
    }
}

impl Registry {
    fn sessions(&self) -> MutexGuard<'_, BTreeMap<String, Arc<Entry>>> {
        self.inner
            .sessions
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    fn publish(&self, info: &SessionInfo, kind: EventKind) {
        // No receiver is not an error: nobody watches.
        let _ = self.inner.events.send(FleetEvent {
            session_id: info.id.clone(),
            label: info.label.clone(),
            at: SystemTime::now(),
            kind,
        });
    }

    /// Registers an accepted session: its handle (unregisters on drop) and
    /// the receiver of the operator requests for it.
    pub fn register(&self, info: SessionInfo) -> (SessionHandle, mpsc::Receiver<OperatorRequest>) {
        let (tx, rx) = mpsc::channel(OPERATOR_QUEUE);
        let order = {
            let mut n = self
                .inner
                .next_order
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            *n += 1;
            *n
        };
        let entry = Arc::new(Entry {
            order,
            info: Arc::new(info),
            live: Mutex::new((LiveState::default(), String::new())),
            operator: tx,
        });
        self.sessions().insert(entry.info.id.clone(), entry.clone());
        self.publish(&entry.info, EventKind::Started(Box::new(entry.record())));
        (
            SessionHandle {
                registry: self.clone(),
                entry,
                end: None,
            },
            rx,
        )
    }

    /// Every open session, in the order they were accepted.
    pub fn list(&self) -> Vec<SessionRecord> {
        let mut entries: Vec<Arc<Entry>> = self.sessions().values().cloned().collect();
        entries.sort_by_key(|e| e.order);
        entries.iter().map(|e| e.record()).collect()
    }

    /// One open session.
    pub fn get(&self, id: &str) -> Option<SessionRecord> {
        let entry = self.sessions().get(id).cloned();
        entry.map(|e| e.record())
    }

    /// Sends an operator's command to session `id` and waits (at most
    /// [`OPERATOR_REPLY_TIMEOUT`]) for the session to take it.
    pub async fn command(
        &self,
        id: &str,
        command: OperatorCommand,
    ) -> Result<OperatorReply, CommandError> {
        let entry = self
            .sessions()
            .get(id)
            .cloned()
            .ok_or_else(|| CommandError::NotFound(id.to_owned()))?;
        let (reply, answer) = oneshot::channel();
        entry
            .operator
            .try_send(OperatorRequest { command, reply })
            .map_err(|e| match e {
                mpsc::error::TrySendError::Full(_) => CommandError::Busy(id.to_owned()),
                mpsc::error::TrySendError::Closed(_) => CommandError::Ended(id.to_owned()),
            })?;
        match tokio::time::timeout(OPERATOR_REPLY_TIMEOUT, answer).await {
            Ok(Ok(r)) => Ok(r),
            _ => Err(CommandError::Ended(id.to_owned())),
        }
    }

    /// Number of open watchers.
    pub fn watchers(&self) -> usize {
        self.inner.watchers.load(Ordering::SeqCst)
    }

    /// A new subscriber, unless `max` are open (`None`).
    pub fn subscribe(&self, max: usize) -> Option<Watcher> {
        let taken = self
            .inner
            .watchers
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| {
                (n < max).then_some(n + 1)
            });
        taken.ok()?;
        Some(Watcher {
            registry: self.clone(),
            events: self.inner.events.subscribe(),
        })
    }
}

/// One subscriber to the events (holds a watcher slot until dropped).
#[derive(Debug)]
pub struct Watcher {
    registry: Registry,
    events: broadcast::Receiver<FleetEvent>,
}

/// What a watcher gets next.
#[derive(Debug, Clone, PartialEq)]
pub enum WatchItem {
    /// An event.
    Event(FleetEvent),
    /// It fell behind and lost this many events.
    Missed(u64),
    /// The registry is gone.
    Closed,
}

impl Watcher {
    /// The registry watched.
    pub fn registry(&self) -> &Registry {
        &self.registry
    }

    /// The next event (waits for one).
    pub async fn next_event(&mut self) -> WatchItem {
        match self.events.recv().await {
            Ok(e) => WatchItem::Event(e),
            Err(broadcast::error::RecvError::Lagged(n)) => WatchItem::Missed(n),
            Err(broadcast::error::RecvError::Closed) => WatchItem::Closed,
        }
    }
}

impl Drop for Watcher {
    fn drop(&mut self) {
        self.registry.inner.watchers.fetch_sub(1, Ordering::SeqCst);
    }
}

/// One session's place in the registry, held by its task: publishes what
/// the session sends; on drop the session leaves the registry (with the
/// end recorded by [`SessionHandle::ended`], if any).
pub struct SessionHandle {
    registry: Registry,
    entry: Arc<Entry>,
    end: Option<(EndReason, String)>,
}

impl std::fmt::Debug for SessionHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionHandle")
            .field("id", &self.entry.info.id)
            .finish()
    }
}

impl SessionHandle {
    /// The session's id.
    pub fn id(&self) -> &str {
        &self.entry.info.id
    }

    /// Records a command the session sent: the live state, and the mode
    /// change and failsafe events. Allocation-free unless an event is sent.
    pub fn on_command(&self, c: &SessionCommand) {
        let (previous, cause_changed) = {
            let mut g = self.entry.live();
            let (live, reason) = &mut *g;
            let previous = live.mode;
            live.mode = Some(c.mode);
            live.commands_sent += 1;
            if c.trigger == crate::session::CommandTrigger::State {
                live.states_received += 1;
            }
            live.along_track_m = c.along_track_m;
            live.cross_track_m = c.cross_track_m;
            live.altitude_m = c.position_error.z;
            if let Some(step) = &c.step {
                live.position = Some(step.reference_position - c.position_error);
                // psi = psi_d - (psi_d - psi); a controller's own failsafe
                // carries no heading error, so it keeps the last heading.
                if step.failsafe_reason.is_none() {
                    live.heading_rad = Some(crate::control::wrap_angle(
                        step.reference_heading - step.heading_error,
                    ));
                }
                if c.mode == CommandMode::Tracking {
                    live.trajectory_time_s = step.trajectory_time_s;
                    live.last_tracked_reference =
                        Some((step.trajectory_time_s, step.reference_position));
                }
            }
            let mut cause_changed = false;
            if c.mode == CommandMode::Failsafe {
                live.failsafes += 1;
                cause_changed = previous != Some(CommandMode::Failsafe)
                    || live.last_failsafe_cause != c.failsafe_cause;
                live.last_failsafe_cause = c.failsafe_cause;
                if *reason != c.failsafe_reason {
                    reason.clone_from(&c.failsafe_reason);
                }
            }
            (previous, cause_changed)
        };
        if previous != Some(c.mode) {
            self.registry.publish(
                &self.entry.info,
                EventKind::ModeChanged {
                    from: previous,
                    to: c.mode,
                },
            );
        }
        if cause_changed {
            self.registry.publish(
                &self.entry.info,
                EventKind::Failsafe {
                    cause: c.failsafe_cause,
                    reason: c.failsafe_reason.clone(),
                },
            );
        }
    }

    /// The watchdog expired after `gap_s` s.
    pub fn on_watchdog(&self, gap_s: f64) {
        self.registry
            .publish(&self.entry.info, EventKind::Watchdog { gap_s });
    }

    /// The mode of the session's last command.
    pub fn mode(&self) -> Option<CommandMode> {
        self.entry.live().0.mode
    }

    /// An operator's command was taken with `outcome`.
    pub fn on_operator(&self, command: OperatorCommand, outcome: ActionOutcome) {
        self.registry
            .publish(&self.entry.info, EventKind::Operator { command, outcome });
    }

    /// Records how the session ended (published when the handle drops).
    pub fn ended(&mut self, reason: EndReason, message: &str) {
        self.end = Some((reason, message.to_owned()));
    }
}

impl Drop for SessionHandle {
    fn drop(&mut self) {
        let removed = self.registry.sessions().remove(&self.entry.info.id);
        if removed.is_some() {
            let (reason, message) = match self.end.take() {
                Some((r, m)) => (Some(r), m),
                None => (None, "the stream was gone before a SessionEnd".to_owned()),
            };
            self.registry
                .publish(&self.entry.info, EventKind::Ended { reason, message });
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A session `id` on a 10 s line at 0.4 m/s along x (label `l`, owner
    /// `peer:x`): the fleet tests' fixture, here and in `api::fleet`.
    pub(crate) fn info(id: &str) -> SessionInfo {
        use crate::trajectory::Segment;
        let line =
            Trajectory::new(vec![Segment::new(10.0, [vec![0.0, 0.4], vec![], vec![]])]).unwrap();
        SessionInfo::new(id, "l", "peer:x", line)
    }

    #[tokio::test]
    async fn register_list_and_end_publish_events_in_order() {
        let r = Registry::default();
        let mut w = r.subscribe(1).unwrap();
        assert!(r.subscribe(1).is_none(), "the watcher bound holds");
        let (mut h, _rx) = r.register(info("s1"));
        let (h2, _rx2) = r.register(info("s2"));
        let ids: Vec<_> = r.list().iter().map(|s| s.info.id.clone()).collect();
        assert_eq!(ids, ["s1", "s2"]);
        h.ended(EndReason::ClientClosed, "bye");
        drop(h);
        drop(h2);
        assert!(r.list().is_empty());
        let mut kinds = Vec::new();
        for _ in 0..4 {
            match w.next_event().await {
                WatchItem::Event(e) => kinds.push((e.session_id, e.kind)),
                other => panic!("{other:?}"),
            }
        }
        assert!(matches!(kinds[0].1, EventKind::Started(_)));
        assert_eq!(
            kinds[2],
            (
                "s1".into(),
                EventKind::Ended {
                    reason: Some(EndReason::ClientClosed),
                    message: "bye".into()
                }
            )
        );
        assert!(matches!(kinds[3].1, EventKind::Ended { reason: None, .. }));
        drop(w);
        assert!(r.subscribe(1).is_some(), "a dropped watcher frees its slot");
    }

    #[tokio::test]
    async fn a_lagging_watcher_is_told_how_many_events_it_lost() {
        let r = Registry::default();
        let mut w = r.subscribe(4).unwrap();
        for i in 0..(EVENT_CAPACITY + 10) {
            drop(r.register(info(&format!("s{i}"))));
        }
        assert!(matches!(w.next_event().await, WatchItem::Missed(n) if n > 0));
    }

    #[tokio::test]
    async fn commands_to_unknown_or_ended_sessions_are_errors() {
        let r = Registry::default();
        let c = OperatorCommand {
            action: OperatorAction::Hold,
            reason: "r".into(),
            operator: "o".into(),
        };
        assert_eq!(
            r.command("nope", c.clone()).await,
            Err(CommandError::NotFound("nope".into()))
        );
        let (_h, rx) = r.register(info("s1"));
        drop(rx);
        assert_eq!(
            r.command("s1", c).await,
            Err(CommandError::Ended("s1".into()))
        );
    }
}
