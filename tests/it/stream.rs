//! Shutdown drain and stream hygiene of TrackControl through a real server
//! on loopback: the final HOLDING / FAILSAFE command at shutdown, slots
//! taken only by a valid SessionStart, the start timeout, per-caller
//! limits, sequence wedging, the plausible envelope, the preface timeout,
//! the idle-connection timeout, compact numbers, reflection of the google.rpc types, and `fwav serve`
//! exiting within grace + 1 s after SIGTERM.

use crate::util;

use std::sync::Arc;
use std::time::{Duration, Instant};

use fwav::api::control::{ControlApi, StreamConfig};
use fwav::api::pb;
use fwav::api::pb::track_control_request::Message as In;
use fwav::api::pb::track_control_response::Message as Out;
use fwav::api::{Caller, Scopes, ServiceContext};
use fwav::server::ServerConfig;
use fwav::session::DrainMode;
use tokio::io::AsyncReadExt;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::Code;
use tonic::transport::Channel;

type Client = pb::control_service_client::ControlServiceClient<Channel>;
use util::ControlStream as Stream;

fn v3(x: f64, y: f64, z: f64) -> Option<pb::Vector3> {
    Some(pb::Vector3 { x, y, z })
}

fn start() -> pb::SessionStart {
    pb::SessionStart {
        command_validity_s: Some(0.05),
        ..util::line_session_start(30.0)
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

fn req(m: In) -> pb::TrackControlRequest {
    pb::TrackControlRequest { message: Some(m) }
}

fn config(f: impl FnOnce(&mut ServerConfig)) -> ServerConfig {
    let mut c = ServerConfig::default();
    f(&mut c);
    c
}

/// Runs `n` tracking states and returns the last command.
async fn track(s: &mut Stream, n: u64) -> pb::ActuatorCommand {
    let mut last = None;
    for k in 1..=n {
        s.send(In::State(state(k, 0.02 * k as f64))).await;
        let c = s.command().await;
        assert_eq!(c.sequence, k);
        last = Some(c);
    }
    last.unwrap()
}

#[tokio::test]
async fn shutdown_sends_a_final_holding_command_then_server_shutdown() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, Some(In::Start(start())))
        .await
        .unwrap();
    s.accepted().await;
    let last = track(&mut s, 20).await;
    assert_eq!(last.mode(), pb::ControlMode::Tracking);
    server.server.shutdown_signal().trigger();
    let fin = s.command().await;
    assert_eq!(fin.mode(), pb::ControlMode::Holding, "{fin:?}");
    // No failsafe: no cause, no reason; the trigger says it is the shutdown's.
    assert_eq!(fin.failsafe_reason, "");
    assert_eq!(fin.failsafe_cause(), pb::FailsafeCause::Unspecified);
    assert_eq!(fin.trigger(), pb::CommandTrigger::Shutdown);
    // It answers no state, like the watchdog's: the last good state's
    // sequence and sample time, valid for the gap plus the validity.
    assert_eq!(fin.sequence, 20);
    assert_eq!(fin.sample_time_s, last.sample_time_s);
    assert!(fin.valid_until_s >= fin.sample_time_s + 0.05 - 1e-12);
    assert!(fin.valid_until_s < fin.sample_time_s + 0.05 + 5.0);
    // Computed by the session's controller for the last state: it holds
    // the reference point of that state (the one the last TRACKING command
    // tracked), within the vehicle's ranges.
    let p_last = last.reference.unwrap().position_m.unwrap();
    let p_hold = fin.reference.as_ref().unwrap().position_m.unwrap();
    for (a, b) in [
        (p_last.x, p_hold.x),
        (p_last.y, p_hold.y),
        (p_last.z, p_hold.z),
    ] {
        assert!((a - b).abs() < 1e-12, "hold point {p_hold:?} != {p_last:?}");
    }
    assert!(fin.flap_frequency_hz > 0.0 && fin.flap_frequency_hz.is_finite());
    let end = s.end().await;
    assert_eq!(end.reason(), pb::SessionEndReason::ServerShutdown);
    assert_eq!((end.states_received, end.commands_sent), (20, 21));
    assert!(end.message.contains("HOLDING"), "{}", end.message);
    let (rest, status) = s.status().await;
    assert!(rest.is_empty(), "{rest:?}");
    assert_eq!(status.code(), Code::Unavailable);
    // New sessions are refused while (and after) the server shuts down.
    let refused = match Stream::open(&mut client, Some(In::Start(start()))).await {
        Err(e) => e,
        Ok(mut s) => s.status().await.1,
    };
    assert_eq!(refused.code(), Code::Unavailable, "{refused:?}");
}

#[tokio::test]
async fn failsafe_drain_mode_and_a_session_without_states() {
    let server = util::spawn_server_with(config(|c| {
        c.streams.drain_mode = DrainMode::Failsafe;
    }))
    .await;
    let mut client = server.control().await;
    let mut a = Stream::open(&mut client, Some(In::Start(start())))
        .await
        .unwrap();
    a.accepted().await;
    track(&mut a, 5).await;
    server.server.shutdown_signal().trigger();
    let fin = a.command().await;
    assert_eq!(fin.mode(), pb::ControlMode::Failsafe);
    assert_eq!(fin.failsafe_reason, "server shutting down");
    assert_eq!(fin.failsafe_cause(), pb::FailsafeCause::ServerShutdown);
    assert_eq!(fin.trigger(), pb::CommandTrigger::Shutdown);
    assert_eq!(fin.sequence, 5);
    assert_eq!(a.end().await.reason(), pb::SessionEndReason::ServerShutdown);

    // Hold mode, but no state yet: nothing to hold on, so a failsafe.
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut b = Stream::open(&mut client, Some(In::Start(start())))
        .await
        .unwrap();
    b.accepted().await;
    server.server.shutdown_signal().trigger();
    let fin = b.command().await;
    assert_eq!(fin.mode(), pb::ControlMode::Failsafe);
    assert!(
        fin.failsafe_reason.starts_with("server shutting down"),
        "{}",
        fin.failsafe_reason
    );
    assert_eq!(fin.failsafe_cause(), pb::FailsafeCause::ServerShutdown);
    assert_eq!((fin.sequence, fin.sample_time_s), (0, 0.0));
    assert_eq!(b.end().await.reason(), pb::SessionEndReason::ServerShutdown);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn squatters_without_session_start_take_no_slot_and_are_closed_after_the_timeout() {
    let server = util::spawn_server().await; // 64 sessions, start timeout 2 s
    let t0 = Instant::now();
    let mut squatters = Vec::new();
    for _ in 0..8 {
        // 8 connections, 8 streams each
        let mut client = server.control().await;
        for _ in 0..8 {
            squatters.push(Stream::open(&mut client, None).await.unwrap());
        }
    }
    assert_eq!(squatters.len(), 64);
    // A real ground station is accepted and flies while they squat.
    let mut client = server.control().await;
    let mut g = Stream::open(&mut client, Some(In::Start(start())))
        .await
        .unwrap();
    g.accepted().await;
    track(&mut g, 3).await;
    // Every squatter is closed with DEADLINE_EXCEEDED after about 2 s.
    for s in &mut squatters {
        let (msgs, status) = s.status().await;
        assert!(msgs.is_empty(), "{msgs:?}");
        assert_eq!(status.code(), Code::DeadlineExceeded, "{status:?}");
    }
    let took = t0.elapsed();
    assert!(
        took >= Duration::from_secs(2) && took < Duration::from_secs(5),
        "{took:?}"
    );
    // The ground station is still served.
    track(&mut g, 1).await;
}

/// A ControlService whose caller is set from the `x-test-caller` header (a
/// stand-in for the auth layer, which inserts `Caller` the same way).
async fn per_caller_server(per_caller: usize) -> (ControlApi, String) {
    let ctx = ServiceContext {
        streams: StreamConfig {
            max_sessions_per_caller: per_caller,
            ..StreamConfig::default()
        },
        ..ServiceContext::default()
    };
    let api = ControlApi::new(Arc::new(ctx));
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let svc = pb::control_service_server::ControlServiceServer::new(api.clone());
    let layer = tower::util::MapRequestLayer::new(|mut r: http::Request<tonic::body::Body>| {
        if let Some(name) = r
            .headers()
            .get("x-test-caller")
            .and_then(|v| v.to_str().ok())
            .map(str::to_owned)
        {
            r.extensions_mut().insert(Caller {
                name,
                scopes: Scopes::all(),
            });
        }
        r
    });
    tokio::spawn(
        tonic::transport::Server::builder()
            .layer(layer)
            .add_service(svc)
            .serve_with_incoming(tokio_stream::wrappers::TcpListenerStream::new(listener)),
    );
    (api, format!("http://{addr}"))
}

async fn open_as(client: &mut Client, caller: Option<&str>) -> (Stream, Result<(), Code>) {
    let (tx, rx) = mpsc::channel(64);
    tx.send(req(In::Start(start()))).await.unwrap();
    let mut r = tonic::Request::new(ReceiverStream::new(rx));
    if let Some(c) = caller {
        r.metadata_mut().insert("x-test-caller", c.parse().unwrap());
    }
    let rx = client.track_control(r).await.unwrap().into_inner();
    let mut s = Stream::from_parts(tx, rx);
    let got = match s.next().await {
        Ok(Some(Out::Accepted(_))) => Ok(()),
        Err(e) => Err(e.code()),
        other => panic!("{other:?}"),
    };
    (s, got)
}

#[tokio::test]
async fn per_caller_limit_by_token_name_and_by_peer_address() {
    let (api, url) = per_caller_server(2).await;
    let mut client = Client::connect(url).await.unwrap();
    let mut keep = Vec::new();
    for _ in 0..2 {
        let (s, r) = open_as(&mut client, Some("station-a")).await;
        assert_eq!(r, Ok(()));
        keep.push(s);
    }
    let (_, r) = open_as(&mut client, Some("station-a")).await;
    assert_eq!(r, Err(Code::ResourceExhausted));
    // Another token is another caller.
    let (s, r) = open_as(&mut client, Some("station-b")).await;
    assert_eq!(r, Ok(()));
    keep.push(s);
    // Without a token the caller is the peer address (127.0.0.1).
    for _ in 0..2 {
        let (s, r) = open_as(&mut client, None).await;
        assert_eq!(r, Ok(()));
        keep.push(s);
    }
    let (_, r) = open_as(&mut client, None).await;
    assert_eq!(r, Err(Code::ResourceExhausted));
    assert_eq!(api.active_sessions(), 5);
    // A slot of station-a comes back when one of its sessions ends.
    drop(keep.remove(0));
    let mut ok = false;
    for _ in 0..100 {
        if open_as(&mut client, Some("station-a")).await.1 == Ok(()) {
            ok = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(ok);
}

#[tokio::test]
async fn huge_sequence_numbers_do_not_wedge_the_session() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, Some(In::Start(start())))
        .await
        .unwrap();
    s.accepted().await;
    // As the first state: above the largest accepted sequence.
    s.send(In::State(state(u64::MAX, 0.01))).await;
    let c = s.command().await;
    assert_eq!(c.mode(), pb::ControlMode::Failsafe);
    assert!(
        c.failsafe_reason.contains("sequence"),
        "{}",
        c.failsafe_reason
    );
    track(&mut s, 3).await;
    // After good states: 2^64 - 1, then a jump just over the window.
    for bad in [u64::MAX, 3 + 1_000_001] {
        s.send(In::State(state(bad, 0.2))).await;
        let c = s.command().await;
        assert_eq!(c.sequence, bad);
        assert_eq!(c.mode(), pb::ControlMode::Failsafe, "{c:?}");
        assert!(
            c.failsafe_reason.starts_with("bad state: sequence"),
            "{}",
            c.failsafe_reason
        );
    }
    // The next genuine state is good: nothing is wedged.
    s.send(In::State(state(4, 0.3))).await;
    assert_eq!(s.command().await.mode(), pb::ControlMode::Tracking);
    // A jump of exactly the window is accepted.
    s.send(In::State(state(4 + 1_000_000, 0.32))).await;
    assert_eq!(s.command().await.mode(), pb::ControlMode::Tracking);
}

#[tokio::test]
async fn states_outside_the_plausible_envelope_are_bad_states() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, Some(In::Start(start())))
        .await
        .unwrap();
    s.accepted().await;
    track(&mut s, 2).await;
    let mut far = state(3, 0.1);
    far.position_m = v3(1e300, 0.0, 1.0);
    let mut fast = state(3, 0.1);
    fast.velocity_m_per_s = v3(0.0, 60.0, 0.0);
    let mut spin = state(3, 0.1);
    spin.angular_velocity_rad_per_s = v3(0.0, 0.0, 51.0);
    let mut squashed = state(3, 0.1);
    squashed.attitude = Some(pb::Quaternion {
        w: 0.5,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    });
    for (st, what) in [
        (
            far,
            "position_m has magnitude 1e300 m, outside the plausible envelope (1000 m)",
        ),
        (fast, "velocity_m_per_s has magnitude 60 m/s"),
        (spin, "angular_velocity_rad_per_s has magnitude 51 rad/s"),
        (squashed, "attitude norm 0.5 is further than 0.01 from 1"),
    ] {
        s.send(In::State(st)).await;
        let c = s.command().await;
        assert_eq!(c.mode(), pb::ControlMode::Failsafe);
        assert!(
            c.failsafe_reason.starts_with(&format!("bad state: {what}")),
            "{}",
            c.failsafe_reason
        );
    }
    s.send(In::State(state(3, 0.1))).await;
    assert_eq!(s.command().await.mode(), pb::ControlMode::Tracking);
}

#[tokio::test]
async fn a_connection_that_never_sends_the_preface_is_closed_within_the_timeout() {
    let server = util::spawn_server_with(config(|c| {
        c.streams.preface_timeout = Duration::from_millis(500);
    }))
    .await;
    let mut silent = Vec::new();
    let t0 = Instant::now();
    for _ in 0..20 {
        silent.push(tokio::net::TcpStream::connect(server.addr).await.unwrap());
    }
    // One that sends half a preface is closed too.
    let mut half = tokio::net::TcpStream::connect(server.addr).await.unwrap();
    tokio::io::AsyncWriteExt::write_all(&mut half, b"PRI * HTTP/2.0")
        .await
        .unwrap();
    silent.push(half);
    for c in &mut silent {
        let mut buf = [0u8; 256];
        // Reads until EOF or reset (hyper may write nothing before closing).
        let r = tokio::time::timeout(Duration::from_secs(5), async {
            loop {
                match c.read(&mut buf).await {
                    Ok(0) | Err(_) => return,
                    Ok(_) => {}
                }
            }
        })
        .await;
        assert!(r.is_ok(), "connection still open after 5 s");
    }
    let took = t0.elapsed();
    assert!(
        took >= Duration::from_millis(500) && took < Duration::from_millis(2500),
        "closed after {took:?}"
    );
    // A real client is unaffected.
    let mut info = server.info().await;
    info.get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
}

#[tokio::test]
async fn error_messages_print_numbers_compactly() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut st = start();
    st.command_validity_s = Some(-1e-300);
    let mut s = Stream::open(&mut client, Some(In::Start(st)))
        .await
        .unwrap();
    let (_, status) = s.status().await;
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(
        status.message(),
        "start.command_validity_s: must be finite and > 0, got -1e-300"
    );
}

#[tokio::test]
async fn reflection_serves_the_google_rpc_error_details() {
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
    let t = util::spawn_server().await;
    let mut client = ServerReflectionClient::new(t.channel().await);
    for symbol in [
        "google.rpc.BadRequest",
        "google.rpc.ErrorInfo",
        "google.rpc.Status",
    ] {
        let req = ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::FileContainingSymbol(symbol.into())),
        };
        let mut answers = client
            .server_reflection_info(tokio_stream::iter(vec![req]))
            .await
            .unwrap()
            .into_inner();
        let first = answers.message().await.unwrap().unwrap();
        match first.message_response {
            Some(MessageResponse::FileDescriptorResponse(f)) => {
                assert!(!f.file_descriptor_proto.is_empty(), "{symbol}");
            }
            other => panic!("{symbol}: {other:?}"),
        }
    }
}

/// `fwav serve` with an open session and a long in-flight request exits
/// within grace + 1 s after SIGTERM, and the session gets its HOLDING
/// command and SessionEnd.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fwav_serve_exits_within_grace_plus_one_second_after_sigterm() {
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let grace = 1.0;
    let mut child = util::KillOnDrop(
        std::process::Command::new(env!("CARGO_BIN_EXE_fwav"))
            .args([
                "serve",
                "--listen",
                &format!("127.0.0.1:{port}"),
                "--shutdown-grace-s",
                &grace.to_string(),
                "--admin-listen",
                "off",
            ])
            .env_remove("FWAV_DRAIN_MODE")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let url = format!("http://127.0.0.1:{port}");
    let mut channel = None;
    for _ in 0..200 {
        if let Ok(c) = Channel::from_shared(url.clone()).unwrap().connect().await {
            channel = Some(c);
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let channel = channel.expect("fwav serve came up");
    let mut client = Client::new(channel.clone());
    let mut s = Stream::open(&mut client, Some(In::Start(start())))
        .await
        .unwrap();
    s.accepted().await;
    track(&mut s, 5).await;
    // A long request within the published limits: the random walk
    // of 200 waypoints with speed and heading limits (seconds of planning).
    let mut plan = pb::planning_service_client::PlanningServiceClient::new(channel.clone());
    let long = tokio::spawn(async move { plan.plan_trajectory(util::slow_plan()).await });
    tokio::time::sleep(Duration::from_millis(1500)).await;
    assert!(!long.is_finished(), "the long request should still run");
    let t0 = Instant::now();
    // SAFETY: sending a signal to our own child process.
    let rc = unsafe { libc::kill(child.0.id() as libc::pid_t, libc::SIGTERM) };
    assert_eq!(rc, 0);
    let fin = s.command().await;
    assert_eq!(fin.mode(), pb::ControlMode::Holding);
    assert_eq!(s.end().await.reason(), pb::SessionEndReason::ServerShutdown);
    let status = loop {
        if let Some(st) = child.0.try_wait().unwrap() {
            break st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "fwav serve still running 10 s after SIGTERM"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    let took = t0.elapsed();
    eprintln!("fwav serve exited {took:?} after SIGTERM (grace {grace} s): {status}");
    assert!(
        took < Duration::from_secs_f64(grace + 1.0),
        "exited {took:?} after SIGTERM"
    );
    let _ = long.await;
}

/// Reads one HTTP/2 frame: (type, flags, stream id, payload).
async fn read_frame(c: &mut tokio::net::TcpStream) -> std::io::Result<(u8, u8, u32, Vec<u8>)> {
    let mut h = [0u8; 9];
    c.read_exact(&mut h).await?;
    let len = u32::from_be_bytes([0, h[0], h[1], h[2]]) as usize;
    let id = u32::from_be_bytes([h[5], h[6], h[7], h[8]]) & 0x7fff_ffff;
    let mut payload = vec![0u8; len];
    c.read_exact(&mut payload).await?;
    Ok((h[3], h[4], id, payload))
}

/// An HTTP/2 frame header plus payload.
fn frame(kind: u8, flags: u8, id: u32, payload: &[u8]) -> Vec<u8> {
    let len = payload.len() as u32;
    let mut f = len.to_be_bytes()[1..].to_vec();
    f.extend([kind, flags]);
    f.extend(id.to_be_bytes());
    f.extend(payload);
    f
}

/// HPACK: a literal header without indexing, its name from static index `i` (< 15).
fn hpack_indexed_name(i: u8, value: &str) -> Vec<u8> {
    let mut v = vec![i, value.len() as u8];
    v.extend(value.as_bytes());
    v
}

#[tokio::test]
async fn an_idle_connection_is_closed_after_the_idle_timeout_and_pings_do_not_keep_it() {
    use tokio::io::AsyncWriteExt;
    let server = util::spawn_server_with(config(|c| {
        c.streams.idle_timeout = Some(Duration::from_secs(1));
        // Server pings every 200 ms (answered below): not activity.
        c.streams.http2_keepalive_interval = Some(Duration::from_millis(200));
        c.streams.http2_keepalive_timeout = Duration::from_secs(5);
    }))
    .await;
    let mut c = tokio::net::TcpStream::connect(server.addr).await.unwrap();
    // Preface, empty SETTINGS, and one GetServerInfo call on stream 1.
    let mut out = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n".to_vec();
    out.extend(frame(0x4, 0, 0, &[]));
    let mut headers = vec![0x83, 0x86]; // :method POST, :scheme http
    headers.extend(hpack_indexed_name(4, "/fwav.v1.InfoService/GetServerInfo"));
    headers.extend(hpack_indexed_name(1, "localhost")); // :authority
    headers.extend([0x0f, 0x10, 16]); // content-type (static 31)
    headers.extend(b"application/grpc");
    headers.extend([0x00, 2]);
    headers.extend(b"te");
    headers.push(8);
    headers.extend(b"trailers");
    out.extend(frame(0x1, 0x4, 1, &headers)); // HEADERS, END_HEADERS
    out.extend(frame(0x0, 0x1, 1, &[0, 0, 0, 0, 0])); // empty message, END_STREAM
    c.write_all(&out).await.unwrap();

    let mut answered = None; // when stream 1 ended
    let mut pings = 0;
    let mut data_bytes = 0;
    let closed = tokio::time::timeout(Duration::from_secs(6), async {
        loop {
            match read_frame(&mut c).await {
                Err(_) => return Instant::now(),
                Ok((kind, flags, id, payload)) => match kind {
                    0x4 if flags & 1 == 0 => {
                        c.write_all(&frame(0x4, 1, 0, &[])).await.unwrap();
                    }
                    0x6 if flags & 1 == 0 => {
                        pings += 1;
                        c.write_all(&frame(0x6, 1, 0, &payload)).await.unwrap();
                    }
                    0x0 if id == 1 => data_bytes += payload.len(),
                    0x1 if id == 1 && flags & 1 == 1 => answered = Some(Instant::now()),
                    _ => {}
                },
            }
        }
    })
    .await
    .expect("idle connection still open after 6 s");
    let answered = answered.expect("the call was answered (trailers on stream 1)");
    assert!(data_bytes > 5, "an answer message came: {data_bytes} bytes");
    let idle = closed - answered;
    println!("idle connection closed {idle:?} after its last call ended ({pings} pings)");
    assert!(
        idle > Duration::from_millis(800) && idle < Duration::from_secs(3),
        "closed {idle:?} after the call"
    );
    assert!(pings >= 3, "pings were answered meanwhile: {pings}");
    // The server is unaffected.
    let mut info = server.info().await;
    info.get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
}

#[tokio::test]
async fn a_connection_with_an_open_track_control_stream_is_not_idle() {
    let server = util::spawn_server_with(config(|c| {
        c.streams.idle_timeout = Some(Duration::from_secs(1));
    }))
    .await;
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, Some(In::Start(start())))
        .await
        .unwrap();
    s.accepted().await;
    // A state every 300 ms for 3 s: every one answered on the same stream.
    let t0 = Instant::now();
    for k in 1..=10 {
        tokio::time::sleep(Duration::from_millis(300)).await;
        s.send(In::State(state(k, 0.3 * k as f64))).await;
        let c = s.command().await;
        assert_eq!(c.sequence, k);
    }
    assert!(t0.elapsed() >= Duration::from_secs(3));
    // Quiet (no state) for 1.5 s with the stream open: still not idle.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    s.send(In::State(state(11, 4.5))).await;
    assert_eq!(s.command().await.sequence, 11);
}
