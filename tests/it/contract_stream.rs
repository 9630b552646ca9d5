//! The TrackControl stream contract of `proto/fwav/v1/control.proto`,
//! through a real in-process server on loopback: one test per row of the
//! lifecycle table on `ControlService.TrackControl` (named `row_...`), then
//! failsafe causes, command triggers and the "answers no state" sequence
//! and times of the watchdog's and the shutdown's commands, action
//! acknowledgement, server timing, and feature negotiation.

use crate::util;
use util::RawCodec;

use std::sync::Arc;
use std::time::Duration;

use fwav::api::ServiceContext;
use fwav::api::control::ControlApi;
use fwav::api::pb;
use fwav::api::pb::track_control_request::Message as In;
use fwav::api::pb::track_control_response::Message as Out;
use fwav::server::ServerConfig;
use fwav::session::DrainMode;
use prost::Message;
use tonic::Code;
use tonic::transport::Channel;

type Client = pb::control_service_client::ControlServiceClient<Channel>;
use util::ControlStream as Stream;

use pb::ActionResultCode as Ack;
use pb::ClientAction as Action;
use pb::CommandTrigger as Trigger;
use pb::FailsafeCause as Cause;
use pb::SessionEndReason as EndReason;

/// `command_validity_s` of every session here.
const VALIDITY_S: f64 = 0.05;

fn v3(x: f64, y: f64, z: f64) -> Option<pb::Vector3> {
    Some(pb::Vector3 { x, y, z })
}

/// The line session of the harness with `watchdog_s` and [`VALIDITY_S`].
fn start(watchdog_s: f64) -> pb::SessionStart {
    pb::SessionStart {
        command_validity_s: Some(VALIDITY_S),
        ..util::line_session_start(watchdog_s)
    }
}

/// A plausible state near (0.3 t, 0, 1), level, moving along x.
fn state(seq: u64, t: f64) -> pb::VehicleState {
    pb::VehicleState {
        sequence: seq,
        sample_time_s: t,
        position_m: v3(0.3 * t, 0.01, 1.0),
        velocity_m_per_s: v3(0.3, 0.0, 0.0),
        attitude: Some(pb::Quaternion {
            w: 1.0,
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        angular_velocity_rad_per_s: v3(0.0, 0.0, 0.0),
    }
}

fn command(action: i32, command_id: u64) -> In {
    In::Command(pb::ClientCommand { action, command_id })
}

fn config(f: impl FnOnce(&mut ServerConfig)) -> ServerConfig {
    let mut c = ServerConfig::default();
    f(&mut c);
    c
}

/// A server, a client and an accepted session with `first`.
async fn session_on(server: &util::TestServer, first: pb::SessionStart) -> (Client, Stream) {
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, In::Start(first)).await.unwrap();
    s.accepted().await;
    (client, s)
}

/// Sends states `from..=to` (sample time 0.02 k) and checks each answer
/// echoes its state with trigger STATE and no failsafe; returns the last.
async fn fly(s: &mut Stream, from: u64, to: u64) -> pb::ActuatorCommand {
    let mut last = None;
    for k in from..=to {
        s.send(In::State(state(k, 0.02 * k as f64))).await;
        let c = s.command().await;
        assert_eq!((c.sequence, c.sample_time_s), (k, 0.02 * k as f64));
        assert_eq!(c.trigger(), Trigger::State);
        assert_ne!(c.mode(), pb::ControlMode::Failsafe, "{c:?}");
        assert_eq!(c.failsafe_cause(), Cause::Unspecified);
        assert!(c.failsafe_reason.is_empty());
        last = Some(c);
    }
    last.expect("at least one state")
}

/// The status of a stream refused before acceptance: no message at all.
async fn refused_status(client: &mut Client, first: Option<In>) -> tonic::Status {
    match Stream::open(client, first).await {
        Err(e) => e,
        Ok(mut s) => {
            let (seen, status) = s.status().await;
            assert!(seen.is_empty(), "no message before acceptance: {seen:?}");
            status
        }
    }
}

fn ack(r: &pb::ActionResult) -> (u64, i32, Ack) {
    (r.command_id, r.action, r.result())
}

// ---- the lifecycle table, one test per row --------------------------------

#[tokio::test]
async fn row_client_half_closes_session_end_client_closed_then_ok() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(5.0)).await;
    fly(&mut s, 1, 3).await;
    s.close();
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::ClientClosed);
    assert_eq!((end.states_received, end.commands_sent), (3, 3));
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::Ok);
}

/// The abort rows of a lifecycle table: the lines from the first one
/// whose first cell starts with `marker` up to the next row not about the
/// abort, joined and with the table's spacing squeezed.
fn abort_rows(text: &str, marker: &str) -> String {
    let rows: Vec<&str> = text
        .lines()
        .map(|l| l.trim_start_matches([' ', '/', '!']).trim())
        .skip_while(|l| !l.starts_with(marker))
        .take_while(|l| l.starts_with('|') && !l.contains("bad state"))
        .collect();
    rows.join(" ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// The abort semantics as written (CLIENT_ACTION_ABORT's comment and the
/// lifecycle tables of `control.proto` and `src/api/control.rs`) and as
/// served: every state after an abort is answered in failsafe, the session
/// stays open, and the client's half-close ends it ABORTED with status OK.
/// If the docs go back to "the next state, then the end", or the server
/// ends the session after the first failsafe answer, this fails.
#[tokio::test]
async fn row_abort_then_states_then_half_close_every_state_failsafe_then_aborted_and_ok() {
    let root = util::root();
    let proto = std::fs::read_to_string(root.join("proto/fwav/v1/control.proto")).unwrap();
    let rust = std::fs::read_to_string(root.join("src/api/control.rs")).unwrap();
    let action = proto
        .split("CLIENT_ACTION_HOLD = 2;")
        .nth(1)
        .and_then(|t| t.split("CLIENT_ACTION_ABORT = 3;").next())
        .unwrap();
    let action = action.split_whitespace().collect::<Vec<_>>().join(" ");
    for phrase in [
        "every later // VehicleState",
        "the session stays open",
        "its half-close gives SessionEnd (SESSION_END_REASON_ABORTED) // and status OK",
    ] {
        assert!(
            action.contains(phrase),
            "CLIENT_ACTION_ABORT: {phrase:?} in {action}"
        );
    }
    let table = abort_rows(&proto, "| ABORT");
    assert!(
        table.contains(
            "| ABORT, then states, then half-close | a failsafe command for every state | OK |"
        ),
        "control.proto's table: {table}"
    );
    assert!(
        !table.contains("ABORT, then a state "),
        "the old row: {table}"
    );
    let table = abort_rows(&rust, "| `CLIENT_ACTION_ABORT`");
    assert!(
        table.contains(
            "`CLIENT_ACTION_ABORT`, then states, then the client half-closes | a failsafe command answering every state"
        ) && table.contains("`SessionEnd` `ABORTED` at the half-close | `OK` |"),
        "src/api/control.rs's table: {table}"
    );

    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(5.0)).await;
    fly(&mut s, 1, 2).await;
    s.send(command(Action::Abort as i32, 7)).await;
    for k in 3..=7u64 {
        let t = 0.02 * k as f64;
        s.send(In::State(state(k, t))).await;
        let c = s.command().await;
        assert_eq!(c.mode(), pb::ControlMode::Failsafe, "state {k}");
        assert_eq!(c.failsafe_cause(), Cause::ClientAbort);
        assert_eq!(c.trigger(), Trigger::State);
        assert_eq!((c.sequence, c.sample_time_s), (k, t), "echoes the state");
        assert!((c.valid_until_s - (t + VALIDITY_S)).abs() < 1e-12);
        let acks = c.action_results.iter().map(ack).collect::<Vec<_>>();
        if k == 3 {
            assert_eq!(acks, vec![(7, Action::Abort as i32, Ack::Accepted)]);
        } else {
            assert!(acks.is_empty(), "acknowledged once");
        }
    }
    s.close();
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::Aborted);
    assert_eq!((end.states_received, end.commands_sent), (7, 7));
    assert!(end.action_results.is_empty(), "already acknowledged");
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::Ok);
}

#[tokio::test]
async fn row_abort_then_no_state_watchdog_command_client_abort_then_aborted_and_ok() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(0.2)).await;
    fly(&mut s, 1, 2).await;
    s.send(command(Action::Abort as i32, 8)).await;
    let c = s.command().await;
    assert_eq!(c.mode(), pb::ControlMode::Failsafe);
    assert_eq!(c.failsafe_cause(), Cause::ClientAbort);
    assert_eq!(c.trigger(), Trigger::Watchdog);
    assert_eq!(
        (c.sequence, c.sample_time_s),
        (2, 0.04),
        "the last good state"
    );
    assert_eq!(c.action_results.len(), 1);
    assert_eq!(ack(&c.action_results[0]), (8, 3, Ack::Accepted));
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::Aborted);
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::Ok, "OK, not DEADLINE_EXCEEDED");
}

#[tokio::test]
async fn row_abort_then_half_close_session_end_aborted_with_the_acks_then_ok() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(5.0)).await;
    fly(&mut s, 1, 1).await;
    s.send(command(Action::Abort as i32, 11)).await;
    // After the abort: known actions are ignored, unknown ones unsupported.
    s.send(command(Action::Hold as i32, 12)).await;
    s.send(command(Action::Abort as i32, 13)).await;
    s.send(command(42, 14)).await;
    s.close();
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::Aborted);
    assert_eq!(end.commands_sent, 1, "no command for the abort");
    assert_eq!(
        end.action_results.iter().map(ack).collect::<Vec<_>>(),
        vec![
            (11, Action::Abort as i32, Ack::Accepted),
            (12, Action::Hold as i32, Ack::Ignored),
            (13, Action::Abort as i32, Ack::Ignored),
            (14, 42, Ack::Unsupported),
        ]
    );
    for r in &end.action_results[1..] {
        assert!(!r.message.is_empty(), "{r:?}");
    }
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::Ok);
}

#[tokio::test]
async fn row_max_bad_states_failsafe_bad_state_then_bad_states_and_invalid_argument() {
    let server = util::spawn_server().await;
    let first = pb::SessionStart {
        max_bad_states: Some(2),
        ..start(5.0)
    };
    let (_c, mut s) = session_on(&server, first).await;
    fly(&mut s, 1, 1).await;
    for k in 0..2 {
        // a duplicate sequence number: bad (stale)
        s.send(In::State(state(1, 0.1 + 0.01 * k as f64))).await;
        let c = s.command().await;
        assert_eq!(c.mode(), pb::ControlMode::Failsafe);
        assert_eq!(c.failsafe_cause(), Cause::BadState);
        assert_eq!(c.trigger(), Trigger::State);
        assert!(
            c.failsafe_reason.contains("duplicate"),
            "{}",
            c.failsafe_reason
        );
    }
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::BadStates);
    assert_eq!(end.bad_states, 2);
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&status)[0].0, "state");
}

#[tokio::test]
async fn row_no_state_within_the_watchdog_command_watchdog_then_deadline_exceeded() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(0.2)).await;
    fly(&mut s, 1, 3).await;
    let c = s.command().await;
    assert_eq!(c.mode(), pb::ControlMode::Failsafe);
    assert_eq!(c.failsafe_cause(), Cause::Watchdog);
    assert_eq!(c.trigger(), Trigger::Watchdog);
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::Watchdog);
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::DeadlineExceeded);
}

#[tokio::test]
async fn row_server_shutdown_shutdown_command_then_server_shutdown_and_unavailable() {
    // Hold (default): a HOLDING command, no failsafe cause.
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(30.0)).await;
    let last = fly(&mut s, 1, 5).await;
    // A second session that aborted and waits for its next state.
    let (_c2, mut aborted) = session_on(&server, start(30.0)).await;
    fly(&mut aborted, 1, 2).await;
    aborted.send(command(Action::Abort as i32, 5)).await;
    tokio::time::sleep(Duration::from_millis(50)).await;
    server.server.shutdown_signal().trigger();
    let c = aborted.command().await;
    assert_eq!(c.mode(), pb::ControlMode::Failsafe);
    assert_eq!(c.trigger(), Trigger::Shutdown);
    assert_eq!(c.failsafe_cause(), Cause::ServerShutdown);
    assert_eq!(
        c.action_results.iter().map(ack).collect::<Vec<_>>(),
        vec![(5, Action::Abort as i32, Ack::Accepted)]
    );
    assert_eq!(aborted.end().await.reason(), EndReason::ServerShutdown);
    let c = s.command().await;
    assert_eq!(c.mode(), pb::ControlMode::Holding);
    assert_eq!(c.trigger(), Trigger::Shutdown);
    assert_eq!(c.failsafe_cause(), Cause::Unspecified);
    assert_eq!(c.failsafe_reason, "");
    assert_eq!((c.sequence, c.sample_time_s), (5, last.sample_time_s));
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::ServerShutdown);
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::Unavailable);

    // Failsafe drain mode: FAILSAFE, cause SERVER_SHUTDOWN.
    let server =
        util::spawn_server_with(config(|c| c.streams.drain_mode = DrainMode::Failsafe)).await;
    let (_c, mut s) = session_on(&server, start(30.0)).await;
    fly(&mut s, 1, 2).await;
    server.server.shutdown_signal().trigger();
    let c = s.command().await;
    assert_eq!(c.mode(), pb::ControlMode::Failsafe);
    assert_eq!(c.trigger(), Trigger::Shutdown);
    assert_eq!(c.failsafe_cause(), Cause::ServerShutdown);
    assert!(c.failsafe_reason.starts_with("server shutting down"));
    assert_eq!(s.end().await.reason(), EndReason::ServerShutdown);
    assert_eq!(s.status().await.1.code(), Code::Unavailable);
}

/// The next answer of a raw stream, decoded.
async fn next_raw(answers: &mut tonic::Streaming<Vec<u8>>) -> Result<Option<Out>, tonic::Status> {
    Ok(answers.message().await?.map(|b| {
        pb::TrackControlResponse::decode(b.as_slice())
            .unwrap()
            .message
            .unwrap()
    }))
}

#[tokio::test]
async fn row_a_later_message_that_does_not_decode_protocol_error_then_invalid_argument() {
    let server = util::spawn_server().await;
    let channel = server.channel().await;
    let first = pb::TrackControlRequest {
        message: Some(In::Start(start(5.0))),
    }
    .encode_to_vec();
    let a_state = pb::TrackControlRequest {
        message: Some(In::State(state(1, 0.0))),
    }
    .encode_to_vec();
    // A field 1 with wire type 7 (invalid) cannot decode as any message.
    let garbage = vec![0x0f, 0xff, 0xff, 0xff];
    let (tx, rx) = tokio::sync::mpsc::channel::<Vec<u8>>(4);
    let mut grpc = tonic::client::Grpc::new(channel);
    grpc.ready().await.unwrap();
    let mut answers = grpc
        .streaming(
            tonic::Request::new(tokio_stream::wrappers::ReceiverStream::new(rx)),
            http::uri::PathAndQuery::from_static("/fwav.v1.ControlService/TrackControl"),
            RawCodec,
        )
        .await
        .unwrap()
        .into_inner();
    tx.send(first).await.unwrap();
    assert!(matches!(
        next_raw(&mut answers).await,
        Ok(Some(Out::Accepted(_)))
    ));
    // A newer client's oneof member (field 9, varint 1): ignored.
    tx.send(vec![0x48, 0x01]).await.unwrap();
    tx.send(a_state).await.unwrap();
    match next_raw(&mut answers).await {
        Ok(Some(Out::Command(c))) => assert_eq!(c.sequence, 1),
        other => panic!("expected the state's command, got {other:?}"),
    }
    tx.send(garbage).await.unwrap();
    match next_raw(&mut answers).await {
        Ok(Some(Out::End(e))) => {
            assert_eq!(e.reason(), EndReason::ProtocolError);
            assert_eq!(e.states_received, 1);
        }
        other => panic!("expected SessionEnd, got {other:?}"),
    }
    let status = next_raw(&mut answers).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(
        status.message(),
        "request body is not a valid TrackControlRequest"
    );
}

#[tokio::test]
async fn row_a_second_session_start_protocol_error_then_invalid_argument() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(5.0)).await;
    fly(&mut s, 1, 1).await;
    s.send(command(Action::Hold as i32, 21)).await;
    s.send(In::Start(start(5.0))).await;
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::ProtocolError);
    // The hold was not acknowledged in a command yet: it is in the end.
    assert_eq!(
        end.action_results.iter().map(ack).collect::<Vec<_>>(),
        vec![(21, Action::Hold as i32, Ack::Accepted)]
    );
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&status)[0].0, "start");
}

#[tokio::test]
async fn row_first_message_not_a_session_start_invalid_argument_and_no_message() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    for first in [
        In::State(state(1, 0.0)),
        command(Action::BeginTracking as i32, 1),
    ] {
        let status = refused_status(&mut client, Some(first)).await;
        assert_eq!(status.code(), Code::InvalidArgument);
        assert_eq!(util::violations(&status)[0].0, "start");
    }
    // An empty request first is not a SessionStart either.
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    tx.send(pb::TrackControlRequest { message: None })
        .await
        .unwrap();
    let answers = client
        .track_control(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    let mut s = Stream::from_parts(tx, answers);
    let (seen, status) = s.status().await;
    assert!(seen.is_empty(), "{seen:?}");
    assert_eq!(status.code(), Code::InvalidArgument);
}

#[tokio::test]
async fn row_invalid_session_start_invalid_argument_and_no_message() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let bad = pb::SessionStart {
        watchdog_timeout_s: Some(-1.0),
        ..start(5.0)
    };
    let status = refused_status(&mut client, Some(In::Start(bad))).await;
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&status)[0].0, "start.watchdog_timeout_s");
}

#[tokio::test]
async fn row_unknown_required_feature_invalid_argument_naming_it_and_no_message() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let first = pb::SessionStart {
        required_features: vec!["action_ack".into(), "teleportation".into()],
        ..start(5.0)
    };
    let status = refused_status(&mut client, Some(In::Start(first))).await;
    assert_eq!(status.code(), Code::InvalidArgument);
    assert!(status.message().contains("\"teleportation\""), "{status:?}");
    assert!(!status.message().contains("\"action_ack\""), "{status:?}");
    let v = util::violations(&status);
    assert_eq!(v.len(), 1, "{v:?}");
    assert_eq!(v[0].0, "start.required_features[1]");
    assert!(v[0].1.contains("teleportation"), "{v:?}");
    // Refused before taking a slot: with one slot, a session still starts.
    let server = util::spawn_server_with(config(|c| c.limits.max_control_sessions = 1)).await;
    let mut client = server.control().await;
    let first = pb::SessionStart {
        required_features: vec!["x".into(), "y".into()],
        ..start(5.0)
    };
    let status = refused_status(&mut client, Some(In::Start(first))).await;
    assert_eq!(status.code(), Code::InvalidArgument);
    let fields: Vec<String> = util::violations(&status).into_iter().map(|v| v.0).collect();
    assert_eq!(
        fields,
        vec!["start.required_features[0]", "start.required_features[1]"]
    );
    let (_c, mut s) = session_on(&server, start(5.0)).await;
    fly(&mut s, 1, 1).await;
}

#[tokio::test]
async fn row_no_session_start_within_the_timeout_deadline_exceeded_and_no_message() {
    let server = util::spawn_server_with(config(|c| {
        c.streams.session_start_timeout = Duration::from_millis(300);
    }))
    .await;
    let mut client = server.control().await;
    let t0 = std::time::Instant::now();
    let status = refused_status(&mut client, None).await;
    assert_eq!(status.code(), Code::DeadlineExceeded);
    assert!(
        t0.elapsed() >= Duration::from_millis(290),
        "{:?}",
        t0.elapsed()
    );
}

#[tokio::test]
async fn row_session_limit_resource_exhausted_and_no_message() {
    let server = util::spawn_server_with(config(|c| c.limits.max_control_sessions = 1)).await;
    let (mut client, mut a) = session_on(&server, start(5.0)).await;
    let status = refused_status(&mut client, Some(In::Start(start(5.0)))).await;
    assert_eq!(status.code(), Code::ResourceExhausted);
    fly(&mut a, 1, 1).await;
}

#[tokio::test]
async fn row_shutdown_before_acceptance_unavailable_and_no_message() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    // A stream that has not sent its SessionStart when the server stops.
    let mut s = Stream::open(&mut client, None).await.unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    server.server.shutdown_signal().trigger();
    let (seen, status) = s.status().await;
    assert!(seen.is_empty(), "{seen:?}");
    assert_eq!(status.code(), Code::Unavailable);
    // And a stream opened during the shutdown.
    let status = refused_status(&mut client, Some(In::Start(start(5.0)))).await;
    assert_eq!(status.code(), Code::Unavailable);
}

#[tokio::test]
async fn row_client_gone_resources_freed() {
    let api = ControlApi::new(Arc::new(ServiceContext::default()));
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    tokio::spawn(
        tonic::transport::Server::builder()
            .add_service(pb::control_service_server::ControlServiceServer::new(
                api.clone(),
            ))
            .serve_with_incoming(tokio_stream::wrappers::TcpListenerStream::new(listener)),
    );
    let mut client = Client::connect(url).await.unwrap();
    let mut s = Stream::open(&mut client, In::Start(start(30.0)))
        .await
        .unwrap();
    s.accepted().await;
    fly(&mut s, 1, 2).await;
    assert_eq!(api.active_sessions(), 1);
    drop(s);
    drop(client);
    for _ in 0..200 {
        if api.active_sessions() == 0 {
            return;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("the session was not released");
}

#[tokio::test]
async fn an_empty_request_is_ignored_and_the_session_goes_on() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(5.0)).await;
    fly(&mut s, 1, 1).await;
    s.sender()
        .send(pb::TrackControlRequest { message: None })
        .await
        .unwrap();
    fly(&mut s, 2, 3).await;
    s.close();
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::ClientClosed);
    assert_eq!(end.states_received, 3);
}

// ---- failsafe causes ------------------------------------------------------

#[tokio::test]
async fn each_failsafe_cause_a_client_can_provoke() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(5.0)).await;
    fly(&mut s, 1, 1).await;
    let mut nonunit = state(2, 0.04);
    nonunit.attitude = Some(pb::Quaternion {
        w: 1.2,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    });
    let mut far = state(2, 0.04);
    far.position_m = v3(5000.0, 0.0, 1.0);
    let mut nan = state(2, 0.04);
    nan.velocity_m_per_s = v3(f64::NAN, 0.0, 0.0);
    let mut inf_time = state(2, 0.04);
    inf_time.sample_time_s = f64::INFINITY;
    // Upside down: half a turn about x (a unit quaternion, a valid state,
    // but the heading is undefined: the controller's own failsafe).
    let mut upside_down = state(2, 0.04);
    upside_down.attitude = Some(pb::Quaternion {
        w: 0.0,
        x: 1.0,
        y: 0.0,
        z: 0.0,
    });
    for (st, cause) in [
        (nonunit, Cause::BadState),
        (far, Cause::BadState),
        (state(1, 0.04), Cause::BadState),
        (nan, Cause::NonFiniteState),
        (inf_time, Cause::NonFiniteState),
        (upside_down, Cause::UpsideDown),
    ] {
        s.send(In::State(st)).await;
        let c = s.command().await;
        assert_eq!(c.mode(), pb::ControlMode::Failsafe, "{cause:?}");
        assert_eq!(c.failsafe_cause(), cause, "{}", c.failsafe_reason);
        assert_eq!(c.trigger(), Trigger::State);
        assert!(!c.failsafe_reason.is_empty());
    }
    // Upside down was a good state (it advanced the sequence); the next
    // level one is controlled again.
    let c = fly(&mut s, 3, 3).await;
    assert_eq!(c.failsafe_cause(), Cause::Unspecified);
    // Abort (CLIENT_ABORT), watchdog (WATCHDOG) and shutdown
    // (SERVER_SHUTDOWN) have their rows above; CLIENT_ABORT once more here.
    s.send(command(Action::Abort as i32, 1)).await;
    s.send(In::State(state(4, 0.08))).await;
    assert_eq!(s.command().await.failsafe_cause(), Cause::ClientAbort);
    s.close();
    assert_eq!(s.end().await.reason(), EndReason::Aborted);
}

// ---- triggers and the commands that answer no state -----------------------

#[tokio::test]
async fn the_watchdog_command_answers_no_state() {
    let server = util::spawn_server().await;
    // Before any state: sequence and sample time 0.
    let (_c, mut s) = session_on(&server, start(0.2)).await;
    let c = s.command().await;
    assert_eq!(c.trigger(), Trigger::Watchdog);
    assert_eq!((c.sequence, c.sample_time_s), (0, 0.0));
    let gap = c.valid_until_s - c.sample_time_s - VALIDITY_S;
    assert!((0.19..5.0).contains(&gap), "gap {gap}");
    assert_eq!(s.end().await.reason(), EndReason::Watchdog);

    // After states: the last good one's, not "last + 1"; a bad state after
    // it changes nothing.
    let (_c, mut s) = session_on(&server, start(0.3)).await;
    let last = fly(&mut s, 10, 12).await;
    s.send(In::State(state(11, 0.5))).await; // stale
    let bad = s.command().await;
    assert_eq!(bad.failsafe_cause(), Cause::BadState);
    let c = s.command().await;
    assert_eq!(c.trigger(), Trigger::Watchdog);
    assert_eq!(c.failsafe_cause(), Cause::Watchdog);
    assert_eq!((c.sequence, c.sample_time_s), (12, last.sample_time_s));
    // valid until the sample time + the gap the server measured (from the
    // last state's arrival, the bad one's: any state resets the watchdog) +
    // the validity.
    let gap = c.valid_until_s - c.sample_time_s - VALIDITY_S;
    assert!((0.29..5.0).contains(&gap), "gap {gap}");
    let measured = c.server_received_s - bad.server_received_s;
    assert!(
        (gap - measured).abs() < 0.05,
        "gap {gap}, measured {measured}"
    );
}

#[tokio::test]
async fn the_shutdown_command_answers_no_state() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(30.0)).await;
    let last = fly(&mut s, 1, 4).await;
    tokio::time::sleep(Duration::from_millis(250)).await;
    server.server.shutdown_signal().trigger();
    let c = s.command().await;
    assert_eq!(c.trigger(), Trigger::Shutdown);
    assert_eq!((c.sequence, c.sample_time_s), (4, last.sample_time_s));
    let gap = c.valid_until_s - c.sample_time_s - VALIDITY_S;
    assert!((0.24..5.0).contains(&gap), "gap {gap}");
    let measured = c.server_received_s - last.server_received_s;
    assert!(
        (gap - measured).abs() < 0.05,
        "gap {gap}, measured {measured}"
    );
    assert_eq!(s.end().await.reason(), EndReason::ServerShutdown);

    // No state yet: 0 and 0.
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(30.0)).await;
    server.server.shutdown_signal().trigger();
    let c = s.command().await;
    assert_eq!(c.trigger(), Trigger::Shutdown);
    assert_eq!((c.sequence, c.sample_time_s), (0, 0.0));
    assert_eq!(c.failsafe_cause(), Cause::ServerShutdown);
}

// ---- action acknowledgement -----------------------------------------------

#[tokio::test]
async fn actions_are_acknowledged_in_the_next_command_in_arrival_order() {
    let server = util::spawn_server().await;
    let first = pb::SessionStart {
        start_mode: pb::StartMode::WaitForBegin as i32,
        ..start(5.0)
    };
    let (_c, mut s) = session_on(&server, first).await;
    let c = fly(&mut s, 1, 1).await;
    assert!(c.action_results.is_empty());
    assert_eq!(c.mode(), pb::ControlMode::Stabilising);
    s.send(command(Action::BeginTracking as i32, 101)).await;
    s.send(command(Action::Unspecified as i32, 102)).await;
    s.send(command(99, 103)).await;
    let c = fly(&mut s, 2, 2).await;
    assert_eq!(
        c.mode(),
        pb::ControlMode::Tracking,
        "effect from this command"
    );
    assert_eq!(
        c.action_results.iter().map(ack).collect::<Vec<_>>(),
        vec![
            (101, Action::BeginTracking as i32, Ack::Accepted),
            (102, 0, Ack::Unsupported),
            (103, 99, Ack::Unsupported),
        ]
    );
    assert!(c.action_results[2].message.contains("99"));
    // Acknowledged once: the next command carries none.
    assert!(fly(&mut s, 3, 3).await.action_results.is_empty());
    // A hold, then a begin-tracking while the hold waits: the hold wins, the
    // begin-tracking is rejected (with why).
    s.send(command(Action::Hold as i32, 104)).await;
    s.send(command(Action::BeginTracking as i32, 105)).await;
    let c = fly(&mut s, 4, 4).await;
    assert_eq!(c.mode(), pb::ControlMode::Holding);
    assert_eq!(
        c.action_results.iter().map(ack).collect::<Vec<_>>(),
        vec![
            (104, Action::Hold as i32, Ack::Accepted),
            (105, Action::BeginTracking as i32, Ack::Rejected),
        ]
    );
    assert!(!c.action_results[1].message.is_empty());
    // Ids need not be unique or non-zero.
    s.send(command(Action::BeginTracking as i32, 0)).await;
    s.send(command(Action::BeginTracking as i32, 0)).await;
    let c = fly(&mut s, 5, 5).await;
    assert_eq!(c.mode(), pb::ControlMode::Tracking);
    assert_eq!(
        c.action_results.iter().map(ack).collect::<Vec<_>>(),
        vec![(0, 1, Ack::Accepted), (0, 1, Ack::Accepted)]
    );
    // Acknowledgements ride on the watchdog's command too (see the abort
    // rows), and on the end: here a close after an unknown action.
    s.send(command(7, 106)).await;
    s.close();
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::ClientClosed);
    assert_eq!(
        end.action_results.iter().map(ack).collect::<Vec<_>>(),
        vec![(106, 7, Ack::Unsupported)]
    );
}

#[tokio::test]
async fn an_unknown_action_does_not_end_the_session() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(5.0)).await;
    fly(&mut s, 1, 1).await;
    s.send(command(1234, 9)).await;
    let c = fly(&mut s, 2, 2).await;
    assert_eq!(ack(&c.action_results[0]), (9, 1234, Ack::Unsupported));
    fly(&mut s, 3, 5).await;
    s.close();
    assert_eq!(s.end().await.reason(), EndReason::ClientClosed);
    assert_eq!(s.status().await.1.code(), Code::Ok);
}

// ---- server timing ----------------------------------------------------------

#[tokio::test]
async fn server_times_are_ordered_and_increase_over_commands() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(0.3)).await;
    let mut commands = Vec::new();
    for k in 1..=5u64 {
        tokio::time::sleep(Duration::from_millis(20)).await;
        commands.push(fly(&mut s, k, k).await);
    }
    // Pipelined states too.
    for k in 6..=10u64 {
        s.send(In::State(state(k, 0.02 * k as f64))).await;
    }
    for _ in 6..=10 {
        commands.push(s.command().await);
    }
    // And the watchdog's command.
    let w = s.command().await;
    assert_eq!(w.trigger(), Trigger::Watchdog);
    commands.push(w);
    for c in &commands {
        assert!(c.server_received_s >= 0.0, "{c:?}");
        assert!(c.server_sent_s >= c.server_received_s, "{c:?}");
        assert!(c.server_sent_s < 30.0, "{c:?}");
    }
    for w in commands.windows(2) {
        assert!(w[1].server_received_s >= w[0].server_received_s);
        assert!(w[1].server_sent_s >= w[0].server_sent_s);
    }
    // The sleeps between the first states show on the server's clock.
    for w in commands[..5].windows(2) {
        assert!(w[1].server_received_s - w[0].server_received_s >= 0.019);
    }
    let n = commands.len();
    let gap = commands[n - 1].server_received_s - commands[n - 2].server_received_s;
    assert!(
        gap >= 0.29,
        "the watchdog fired {gap} s after the last state"
    );
}

// ---- feature negotiation ----------------------------------------------------

#[tokio::test]
async fn known_required_features_are_accepted_and_supported_features_match_server_info() {
    let server = util::spawn_server().await;
    let info = server
        .info()
        .await
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert!(!info.supported_features.is_empty());
    let mut client = server.control().await;
    for required in [Vec::new(), info.supported_features.clone()] {
        let first = pb::SessionStart {
            required_features: required.clone(),
            ..start(5.0)
        };
        let mut s = Stream::open(&mut client, In::Start(first)).await.unwrap();
        let acc = s.accepted().await;
        assert_eq!(acc.supported_features, info.supported_features);
        assert!(acc.server_unix_time_s > 1.6e9, "{}", acc.server_unix_time_s);
        fly(&mut s, 1, 1).await;
    }
    assert!(
        info.supported_features.iter().any(|f| f == "action_ack"),
        "{:?}",
        info.supported_features
    );
    // Names are exact: an upper-case or prefixed spelling is unknown.
    let first = pb::SessionStart {
        required_features: vec!["FEATURE_ACTION_ACK".into()],
        ..start(5.0)
    };
    let status = refused_status(&mut client, Some(In::Start(first))).await;
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&status)[0].0, "start.required_features[0]");
}

#[tokio::test]
async fn too_many_unacknowledged_actions_end_the_session_as_a_protocol_error() {
    let server = util::spawn_server().await;
    let (_c, mut s) = session_on(&server, start(30.0)).await;
    fly(&mut s, 1, 1).await;
    let max = fwav::api::control::MAX_PENDING_ACTIONS as u64;
    let tx = s.sender();
    tokio::spawn(async move {
        for id in 0..=max {
            let c = pb::TrackControlRequest {
                message: Some(command(Action::Hold as i32, id)),
            };
            if tx.send(c).await.is_err() {
                break;
            }
        }
    });
    let end = s.end().await;
    assert_eq!(end.reason(), EndReason::ProtocolError);
    assert_eq!(end.action_results.len() as u64, max);
    assert!(
        end.action_results
            .iter()
            .enumerate()
            .all(|(i, r)| r.command_id == i as u64)
    );
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&status)[0].0, "command");
}
