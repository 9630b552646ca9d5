//! FleetService's contract: ListSessions, WatchSessions (events, snapshots,
//! rate bounds, the watcher limit, a slow watcher that never reads, one
//! snapshot per tick shared by the watchers of a rate),
//! CommandSession (HOLD, RESUME, ABORT reaching the owning stream and the
//! watchers; the operator scope), session end removing a session, and
//! GetSessionTrajectory.

use crate::util::{self, ControlStream};

use std::sync::Arc;
use std::time::{Duration, Instant};

use fwav::api::pb;
use fwav::server::auth::Tokens;
use fwav::server::{SecurityConfig, ServerConfig};
use pb::track_control_request::Message as In;
use pb::watch_sessions_response::Message as W;
use tonic::Code;
use tonic::metadata::MetadataValue;
use tonic::transport::Channel;

pub(crate) type Fleet = pb::fleet_service_client::FleetServiceClient<Channel>;

/// Generous bound for anything to show (debug build, loaded machine).
const WAIT: Duration = Duration::from_secs(20);

pub(crate) async fn fleet(t: &util::TestServer) -> Fleet {
    pb::fleet_service_client::FleetServiceClient::new(t.channel().await)
}

/// A good state on the 0.4 m/s line of `util::line_session_start`, 1 cm
/// to its left.
pub(crate) fn state(seq: u64, t: f64) -> In {
    state_at(seq, t, 0.01)
}

/// A good state at `y` beside that line.
fn state_at(seq: u64, t: f64, y: f64) -> In {
    In::State(pb::VehicleState {
        sequence: seq,
        sample_time_s: t,
        position_m: Some(pb::Vector3 {
            x: 0.4 * t,
            y,
            z: 0.0,
        }),
        velocity_m_per_s: Some(pb::Vector3 {
            x: 0.4,
            y: 0.0,
            z: 0.0,
        }),
        attitude: Some(pb::Quaternion {
            w: 1.0,
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        angular_velocity_rad_per_s: Some(pb::Vector3::default()),
    })
}

fn start(label: &str) -> In {
    In::Start(pb::SessionStart {
        session_label: label.into(),
        ..util::line_session_start(10.0)
    })
}

/// A session that answered `n` states (sequences 1..=n, 20 ms apart).
pub(crate) async fn session(
    c: &mut pb::control_service_client::ControlServiceClient<Channel>,
    label: &str,
    n: u64,
) -> (ControlStream, String) {
    let mut s = ControlStream::open(c, start(label)).await.unwrap();
    let id = s.accepted().await.session_id;
    for i in 1..=n {
        s.send(state(i, 0.02 * i as f64)).await;
        s.command().await;
    }
    (s, id)
}

pub(crate) async fn list(f: &mut Fleet) -> Vec<pb::SessionRecord> {
    f.list_sessions(pb::ListSessionsRequest {})
        .await
        .unwrap()
        .into_inner()
        .sessions
}

/// Waits (at most [`WAIT`]) until `f` holds for the list.
async fn list_until(f: &mut Fleet, what: &str, ok: impl Fn(&[pb::SessionRecord]) -> bool) {
    let t0 = Instant::now();
    loop {
        let l = list(f).await;
        if ok(&l) {
            return;
        }
        assert!(t0.elapsed() < WAIT, "{what}: {l:?}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn reason(s: &tonic::Status) -> String {
    fwav::api::status::error_info(s)
        .map(|(reason, _, _)| reason)
        .unwrap_or_default()
}

async fn watch(f: &mut Fleet, rate_hz: f64) -> tonic::Streaming<pb::WatchSessionsResponse> {
    f.watch_sessions(pb::WatchSessionsRequest {
        rate_hz: Some(rate_hz),
    })
    .await
    .unwrap()
    .into_inner()
}

/// A WatchSessions stream at `rate_hz` on its own connection with a 1 KiB
/// flow-control window, for a watcher that does not read: the server's
/// queue for it fills within a few messages.
async fn stalled_watcher(
    t: &util::TestServer,
    rate_hz: f64,
) -> tonic::Streaming<pb::WatchSessionsResponse> {
    let channel = Channel::from_shared(t.url())
        .unwrap()
        .initial_stream_window_size(Some(1024))
        .initial_connection_window_size(Some(1024))
        .connect()
        .await
        .unwrap();
    watch(
        &mut pb::fleet_service_client::FleetServiceClient::new(channel),
        rate_hz,
    )
    .await
}

/// The next event of `w` matching `want` (snapshots and other events are
/// skipped), within [`WAIT`].
async fn event(
    w: &mut tonic::Streaming<pb::WatchSessionsResponse>,
    want: impl Fn(&pb::FleetEvent) -> bool,
) -> pb::FleetEvent {
    let t0 = Instant::now();
    loop {
        let left = WAIT.saturating_sub(t0.elapsed());
        let m = tokio::time::timeout(left, w.message())
            .await
            .expect("event in time")
            .unwrap()
            .expect("stream open");
        if let Some(W::Event(e)) = m.message
            && want(&e)
        {
            return e;
        }
    }
}

/// Sends the next state and reads its command.
async fn next(s: &mut ControlStream, seq: &mut u64) -> pb::ActuatorCommand {
    *seq += 1;
    s.send(state(*seq, 0.02 * *seq as f64)).await;
    s.command().await
}

fn command(id: &str, action: pb::OperatorAction, why: &str) -> pb::CommandSessionRequest {
    pb::CommandSessionRequest {
        session_id: id.into(),
        action: action as i32,
        reason: why.into(),
    }
}

#[tokio::test]
async fn list_shows_each_open_session_and_its_end_removes_it() {
    let t = util::spawn_server().await;
    let mut f = fleet(&t).await;
    assert!(list(&mut f).await.is_empty());
    let mut c = t.control().await;
    let before = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    let (mut s, id) = session(&mut c, "alpha", 5).await;
    // The trajectory was placed at the first state (origin policy: the
    // current position); the sixth is 4 cm further left than the others.
    s.send(state_at(6, 0.12, 0.05)).await;
    s.command().await;
    let l = list(&mut f).await;
    assert_eq!(l.len(), 1, "{l:?}");
    let r = &l[0];
    assert_eq!(r.session_id, id);
    assert_eq!(r.session_label, "alpha");
    assert!(r.owner.starts_with("peer:127.0.0.1"), "{}", r.owner);
    assert!(
        (r.start_unix_time_s - before).abs() < 30.0,
        "{}",
        r.start_unix_time_s
    );
    assert_eq!(r.mode(), pb::ControlMode::Tracking);
    assert_eq!(
        (r.commands_sent, r.states_received, r.failsafe_count),
        (6, 6, 0)
    );
    assert!((r.trajectory_duration_s - 10.0).abs() < 1e-12);
    assert!(
        r.trajectory_time_s > 0.0 && r.trajectory_time_s < 1.0,
        "{}",
        r.trajectory_time_s
    );
    let p = r.position_m.expect("position");
    assert!(
        (p.x - 0.4 * 0.12).abs() < 1e-9 && (p.y - 0.05).abs() < 1e-9,
        "{p:?}"
    );
    assert!((r.cross_track_error_m.abs() - 0.04).abs() < 1e-6, "{r:?}");
    assert!(r.along_track_error_m.abs() < 1e-6, "{r:?}");
    assert!(r.altitude_error_m.abs() < 1e-9, "{r:?}");

    let (mut s2, id2) = session(&mut c, "bravo", 1).await;
    let ids: Vec<_> = list(&mut f)
        .await
        .into_iter()
        .map(|r| r.session_id)
        .collect();
    assert_eq!(ids, [id.clone(), id2.clone()], "in the order accepted");

    s.close();
    assert_eq!(s.end().await.reason(), pb::SessionEndReason::ClientClosed);
    list_until(&mut f, "the ended session leaves the list", |l| {
        l.len() == 1 && l[0].session_id == id2
    })
    .await;
    s2.close();
    list_until(&mut f, "empty", <[_]>::is_empty).await;
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_sessions_trajectory_is_retrievable_by_id() {
    let t = util::spawn_server().await;
    let mut f = fleet(&t).await;
    let mut c = t.control().await;
    let (_s, id) = session(&mut c, "traj", 3).await;
    let a = f
        .get_session_trajectory(pb::GetSessionTrajectoryRequest {
            session_id: id.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(a.session_id, id);
    let traj = a.trajectory.expect("trajectory");
    assert_eq!(traj.segments.len(), 1);
    assert_eq!(traj.segments[0].duration_s, 10.0);
    assert_eq!(traj.segments[0].x, [0.0, 0.4]);
    // Tracking from the first state at (0.4 t, 0.01, 0) with the origin at
    // the current position: the trajectory is moved by that state's place.
    let o = a.origin_m.expect("origin after tracking");
    assert!(
        (o.x - 0.008).abs() < 1e-9 && (o.y - 0.01).abs() < 1e-9 && o.z.abs() < 1e-9,
        "{o:?}"
    );

    let e = f
        .get_session_trajectory(pb::GetSessionTrajectoryRequest {
            session_id: "s999999".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::NotFound);
    assert_eq!(reason(&e), "SESSION_NOT_FOUND");
    let e = f
        .get_session_trajectory(pb::GetSessionTrajectoryRequest::default())
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&e)[0].0, "session_id");
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn watch_rates_are_bounded_and_so_are_the_watchers() {
    let t = util::spawn_server_with(ServerConfig {
        limits: fwav::api::ServerLimits {
            max_fleet_watchers: 1,
            ..Default::default()
        },
        ..ServerConfig::default()
    })
    .await;
    let mut f = fleet(&t).await;
    for bad in [0.5, 20.5, 0.0, -3.0] {
        let e = f
            .watch_sessions(pb::WatchSessionsRequest { rate_hz: Some(bad) })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{bad}");
        assert_eq!(util::violations(&e)[0].0, "rate_hz", "{bad}");
    }
    let info = t
        .info()
        .await
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.limits.unwrap().max_fleet_watchers, 1);
    let mut first = watch(&mut f, 20.0).await;
    // The first message is a snapshot, at once.
    let m = tokio::time::timeout(WAIT, first.message())
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    assert!(matches!(m.message, Some(W::Snapshot(_))), "{m:?}");
    let e = f
        .watch_sessions(pb::WatchSessionsRequest { rate_hz: None })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::ResourceExhausted);
    assert_eq!(reason(&e), "WATCHER_LIMIT");
    drop(first);
    // The slot is freed when the watcher goes (its task sees the close).
    let t0 = Instant::now();
    loop {
        match f
            .watch_sessions(pb::WatchSessionsRequest { rate_hz: None })
            .await
        {
            Ok(_) => break,
            Err(e) => assert!(t0.elapsed() < WAIT, "{e:?}"),
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn watchers_get_snapshots_and_the_events_of_a_session() {
    let t = util::spawn_server().await;
    let mut f = fleet(&t).await;
    // 1 Hz: a queue of 16 messages holds every event until read.
    let mut w = watch(&mut f, 1.0).await;
    let mut c = t.control().await;
    let (mut s, id) = session(&mut c, "watched", 3).await;
    let e = event(&mut w, |e| e.session_id == id).await;
    assert_eq!(e.session_label, "watched");
    let Some(pb::fleet_event::Kind::Started(st)) = e.kind else {
        panic!("first event: {e:?}")
    };
    assert_eq!(st.session.unwrap().session_id, id);
    let e = event(&mut w, |e| {
        matches!(e.kind, Some(pb::fleet_event::Kind::ModeChanged(_)))
    })
    .await;
    let Some(pb::fleet_event::Kind::ModeChanged(m)) = e.kind else {
        unreachable!()
    };
    assert_eq!(
        (m.from(), m.to()),
        (pb::ControlMode::Unspecified, pb::ControlMode::Tracking)
    );
    // A snapshot with the session's commands.
    let t0 = Instant::now();
    loop {
        let m = tokio::time::timeout(WAIT, w.message())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        if let Some(W::Snapshot(snap)) = m.message
            && snap
                .sessions
                .iter()
                .any(|r| r.session_id == id && r.commands_sent == 3)
        {
            break;
        }
        assert!(t0.elapsed() < WAIT);
    }
    s.close();
    s.end().await;
    let e = event(&mut w, |e| {
        matches!(e.kind, Some(pb::fleet_event::Kind::Ended(_)))
    })
    .await;
    let Some(pb::fleet_event::Kind::Ended(end)) = e.kind else {
        unreachable!()
    };
    assert_eq!(e.session_id, id);
    assert_eq!(end.reason(), pb::SessionEndReason::ClientClosed);
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn hold_resume_and_abort_reach_the_owning_stream_and_every_watcher() {
    use pb::OperatorAction as A;
    let t = util::spawn_server().await;
    let mut f = fleet(&t).await;
    let mut w1 = watch(&mut f, 1.0).await;
    let mut w2 = watch(&mut f, 1.0).await;
    let mut c = t.control().await;
    let (mut s, id) = session(&mut c, "override", 3).await;
    let mut seq = 3;

    let a = f
        .command_session(command(&id, A::Hold, "gust front"))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(a.status(), pb::CommandSessionStatus::Accepted, "{a:?}");
    assert_eq!(a.mode(), pb::ControlMode::Tracking);
    let cmd = next(&mut s, &mut seq).await;
    assert_eq!(cmd.mode(), pb::ControlMode::Holding);
    let o = cmd
        .operator_override
        .expect("the override is on the next command");
    assert_eq!(
        (o.action(), o.reason.as_str(), o.operator.as_str()),
        (A::Hold, "gust front", "anonymous")
    );
    assert!(
        next(&mut s, &mut seq).await.operator_override.is_none(),
        "only on the first command after it"
    );
    for w in [&mut w1, &mut w2] {
        let e = event(w, |e| {
            matches!(e.kind, Some(pb::fleet_event::Kind::OperatorCommand(_)))
        })
        .await;
        let Some(pb::fleet_event::Kind::OperatorCommand(oc)) = e.kind else {
            unreachable!()
        };
        assert_eq!(e.session_id, id);
        assert_eq!(
            (oc.action(), oc.status(), oc.reason.as_str()),
            (A::Hold, pb::CommandSessionStatus::Accepted, "gust front")
        );
        let e = event(w, |e| {
            matches!(e.kind, Some(pb::fleet_event::Kind::ModeChanged(_)))
        })
        .await;
        let Some(pb::fleet_event::Kind::ModeChanged(m)) = e.kind else {
            unreachable!()
        };
        assert_eq!(m.to(), pb::ControlMode::Holding);
    }

    let a = f
        .command_session(command(&id, A::Resume, "clear"))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(a.status(), pb::CommandSessionStatus::Accepted, "{a:?}");
    let cmd = next(&mut s, &mut seq).await;
    assert_eq!(cmd.mode(), pb::ControlMode::Tracking);
    assert_eq!(cmd.operator_override.unwrap().action(), A::Resume);
    // RESUME restarts the trajectory from its beginning.
    assert!(cmd.reference.unwrap().trajectory_time_s < 1e-9);
    let a = f
        .command_session(command(&id, A::Resume, "again"))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(a.status(), pb::CommandSessionStatus::Rejected, "{a:?}");
    assert!(!a.reason.is_empty());

    let a = f
        .command_session(command(&id, A::Abort, "lost link"))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(a.status(), pb::CommandSessionStatus::Accepted, "{a:?}");
    let cmd = next(&mut s, &mut seq).await;
    assert_eq!(cmd.mode(), pb::ControlMode::Failsafe);
    assert_eq!(cmd.failsafe_cause(), pb::FailsafeCause::OperatorAbort);
    assert!(
        cmd.failsafe_reason
            .contains("aborted by operator anonymous: lost link"),
        "{}",
        cmd.failsafe_reason
    );
    assert_eq!(cmd.operator_override.unwrap().action(), A::Abort);
    // As after the client's own abort, every later state is answered in
    // failsafe (the vehicle descends on them) until the station half-closes.
    let cmd = next(&mut s, &mut seq).await;
    assert_eq!(cmd.mode(), pb::ControlMode::Failsafe);
    assert_eq!(cmd.failsafe_cause(), pb::FailsafeCause::OperatorAbort);
    assert!(cmd.operator_override.is_none(), "only once");
    s.close();
    let end = s.end().await;
    assert_eq!(end.reason(), pb::SessionEndReason::Aborted);
    assert!(
        end.message.contains("aborted by operator"),
        "{}",
        end.message
    );
    for w in [&mut w1, &mut w2] {
        let e = event(w, |e| {
            matches!(e.kind, Some(pb::fleet_event::Kind::Failsafe(_)))
        })
        .await;
        let Some(pb::fleet_event::Kind::Failsafe(fs)) = e.kind else {
            unreachable!()
        };
        assert_eq!(fs.cause(), pb::FailsafeCause::OperatorAbort);
        let e = event(w, |e| {
            matches!(e.kind, Some(pb::fleet_event::Kind::Ended(_)))
        })
        .await;
        let Some(pb::fleet_event::Kind::Ended(end)) = e.kind else {
            unreachable!()
        };
        assert_eq!(end.reason(), pb::SessionEndReason::Aborted);
    }
    list_until(&mut f, "aborted session gone", <[_]>::is_empty).await;
    let e = f
        .command_session(command(&id, A::Hold, "late"))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::NotFound);
    assert_eq!(reason(&e), "SESSION_NOT_FOUND");
    let e = f
        .command_session(command(&id, A::Unspecified, "x"))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&e)[0].0, "action");
    t.server.shutdown().await.unwrap();
}

pub(crate) const TOKENS: &str = r#"
[[token]]
name = "planner"
secret = "planner-secret-0123456789"
scopes = ["plan"]

[[token]]
name = "station"
secret = "station-secret-0123456789"
scopes = ["plan", "control"]

[[token]]
name = "ops"
secret = "operator-secret-0123456789"
scopes = ["operator"]
"#;

pub(crate) fn with_token<T>(message: T, secret: &str) -> tonic::Request<T> {
    let mut r = tonic::Request::new(message);
    r.metadata_mut().insert(
        "authorization",
        MetadataValue::try_from(format!("Bearer {secret}")).unwrap(),
    );
    r
}

/// A session "station-1" opened with the station's token (of [`TOKENS`])
/// that has answered one state.
pub(crate) async fn station_session(t: &util::TestServer) -> (ControlStream, String) {
    let mut c = t.control().await;
    let (tx, rx) = tokio::sync::mpsc::channel(16);
    tx.send(pb::TrackControlRequest {
        message: Some(start("station-1")),
    })
    .await
    .unwrap();
    let answers = c
        .track_control(with_token(
            tokio_stream::wrappers::ReceiverStream::new(rx),
            "station-secret-0123456789",
        ))
        .await
        .unwrap()
        .into_inner();
    let mut s = ControlStream::from_parts(tx, answers);
    let id = s.accepted().await.session_id;
    s.send(state(1, 0.02)).await;
    s.command().await;
    (s, id)
}

#[tokio::test]
async fn commanding_and_listing_need_the_operator_scope() {
    let t = util::spawn_server_with(ServerConfig {
        security: SecurityConfig {
            tokens: Some(Arc::new(Tokens::from_toml(TOKENS, "tokens.toml").unwrap())),
            ..SecurityConfig::default()
        },
        ..ServerConfig::default()
    })
    .await;
    let (mut s, id) = station_session(&t).await;

    let mut f = fleet(&t).await;
    for secret in ["planner-secret-0123456789", "station-secret-0123456789"] {
        let e = f
            .command_session(with_token(
                command(&id, pb::OperatorAction::Hold, "no"),
                secret,
            ))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::PermissionDenied, "{secret}");
        assert_eq!(reason(&e), "SCOPE_MISSING");
        let e = f
            .list_sessions(with_token(pb::ListSessionsRequest {}, secret))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::PermissionDenied, "{secret}");
    }
    let e = f
        .list_sessions(pb::ListSessionsRequest {})
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::Unauthenticated);

    let ops = "operator-secret-0123456789";
    let l = f
        .list_sessions(with_token(pb::ListSessionsRequest {}, ops))
        .await
        .unwrap()
        .into_inner()
        .sessions;
    assert_eq!(l.len(), 1);
    assert_eq!(l[0].owner, "token:station");
    let a = f
        .command_session(with_token(
            command(&id, pb::OperatorAction::Hold, "yes"),
            ops,
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(a.status(), pb::CommandSessionStatus::Accepted);
    s.send(state(2, 0.04)).await;
    let cmd = s.command().await;
    assert_eq!(cmd.mode(), pb::ControlMode::Holding);
    assert_eq!(cmd.operator_override.unwrap().operator, "ops");
    t.server.shutdown().await.unwrap();
}

/// Median round trip (state sent to command read) of `n` states.
async fn median_round_trip(s: &mut ControlStream, first_seq: u64, n: u64) -> Duration {
    let mut times = Vec::new();
    for i in first_seq..first_seq + n {
        let t0 = Instant::now();
        s.send(state(i, 0.02 * i as f64)).await;
        s.command().await;
        times.push(t0.elapsed());
    }
    times.sort();
    times[times.len() / 2]
}

#[tokio::test]
async fn a_watcher_that_never_reads_does_not_slow_control_and_is_told_what_it_missed() {
    let t = util::spawn_server().await;
    let mut c = t.control().await;
    let (mut s, _) = session(&mut c, "timed", 1).await;
    let before = median_round_trip(&mut s, 2, 100).await;

    // A watcher that is never read: its queue fills within a few messages.
    let mut stalled = stalled_watcher(&t, 20.0).await;
    // Events: 150 short sessions (start, mode change, end each).
    for i in 0..150 {
        let (mut x, _) = session(&mut c, &format!("churn-{i}-{}", "x".repeat(100)), 1).await;
        x.close();
        x.end().await;
    }
    let after = median_round_trip(&mut s, 102, 100).await;
    eprintln!("median round trip: {before:?} before the stalled watcher, {after:?} with it");
    assert!(
        after <= before * 3 + Duration::from_millis(20),
        "median round trip {before:?} without the watcher, {after:?} with it"
    );

    // Now read: somewhere in the stream it is told what it lost.
    let t0 = Instant::now();
    let mut missed = None;
    while missed.is_none() && t0.elapsed() < WAIT {
        let m = tokio::time::timeout(WAIT, stalled.message())
            .await
            .expect("message in time")
            .unwrap()
            .expect("stream open");
        if let Some(W::Missed(m)) = m.message {
            missed = Some(m);
        }
    }
    let m = missed.expect("a MissedUpdates");
    eprintln!("the stalled watcher was told: {m:?}");
    assert!(m.events > 0, "{m:?}");
    s.close();
    t.server.shutdown().await.unwrap();
}

/// The server times of the next `n` snapshots of `w` (other messages
/// skipped), within [`WAIT`].
async fn snapshot_times(w: &mut tonic::Streaming<pb::WatchSessionsResponse>, n: usize) -> Vec<f64> {
    let mut times = Vec::new();
    while times.len() < n {
        let m = tokio::time::timeout(WAIT, w.message())
            .await
            .expect("message in time")
            .unwrap()
            .expect("stream open");
        if let Some(W::Snapshot(snap)) = m.message {
            times.push(snap.server_unix_time_s);
        }
    }
    times
}

#[tokio::test]
async fn watchers_of_one_rate_share_each_ticks_snapshot_and_a_stalled_one_holds_none_back() {
    let t = util::spawn_server().await;
    let mut c = t.control().await;
    let (mut s, _) = session(&mut c, "seen", 1).await;
    // A watcher of the same rate, never read.
    let stalled = stalled_watcher(&t, 10.0).await;
    let mut f = fleet(&t).await;
    let mut a = watch(&mut f, 10.0).await;
    // Another phase of subscription: the ticks are the same.
    tokio::time::sleep(Duration::from_millis(130)).await;
    let mut b = watch(&mut f, 10.0).await;
    let t0 = Instant::now();
    let (ta, tb) = tokio::join!(snapshot_times(&mut a, 16), snapshot_times(&mut b, 11));
    let elapsed = t0.elapsed();
    // The first snapshot of each is its own (read at subscription); each
    // of b's next ten is a tick's, the one a got (a watcher more than a
    // period late reads its own: a loaded machine may make a few so).
    let shared = tb[1..].iter().filter(|x| ta.contains(x)).count();
    eprintln!("{shared} of b's 10 tick snapshots were a's too, in {elapsed:?}");
    assert!(shared >= 5, "{shared} of 10 shared: a {ta:?}, b {tb:?}");
    assert!(!ta[1..].contains(&tb[0]), "b's first snapshot is its own");
    drop(stalled);
    s.close();
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn fleet_demo_flies_its_vehicles_over_real_sessions_and_stops() {
    use std::io::BufRead;
    let mut child = util::KillOnDrop(
        std::process::Command::new(env!("CARGO_BIN_EXE_fwav"))
            .args([
                "fleet-demo",
                "--vehicles",
                "3",
                "--duration-s",
                "60",
                "--listen",
                "127.0.0.1:0",
                "--admin-listen",
                "off",
                "--log-filter",
                "warn",
            ])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // "fwav fleet-demo: 3 vehicles flying ... on http://127.0.0.1:PORT"
    let stderr = child.0.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(line);
        }
    });
    let url = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(120))
            .expect("the demo says where");
        if let Some((_, u)) = line.split_once(" on http://") {
            break format!("http://{u}");
        }
    };
    let channel = Channel::from_shared(url).unwrap().connect().await.unwrap();
    let mut f = pb::fleet_service_client::FleetServiceClient::new(channel);
    let t0 = Instant::now();
    loop {
        let l = list(&mut f).await;
        let moving = l.iter().filter(|r| r.commands_sent > 10).count();
        if l.len() == 3 && moving == 3 {
            assert!(
                l.iter().all(|r| r.session_label.starts_with("vehicle-")),
                "{l:?}"
            );
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "{l:?}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    // Ctrl-C: the server drains the sessions and the demo exits 0.
    let pid = child.0.id().to_string();
    assert!(
        std::process::Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the demo did not stop"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert!(status.success(), "{status:?}");
}
