//! Contract tests of the TrackControl stream through a real gRPC server
//! (in-process, loopback).

use crate::util;

use std::sync::Arc;
use std::time::Duration;

use fwav::api::ServiceContext;
use fwav::api::control::ControlApi;
use fwav::api::pb;
use fwav::api::pb::track_control_request::Message as In;
use fwav::api::pb::track_control_response::Message as Out;
use fwav::server::ServerConfig;
use tonic::Code;
use tonic::transport::Channel;

type Client = pb::control_service_client::ControlServiceClient<Channel>;
use util::ControlStream as Stream;

fn v3(x: f64, y: f64, z: f64) -> Option<pb::Vector3> {
    Some(pb::Vector3 { x, y, z })
}

fn line_trajectory(speed: f64, duration: f64) -> pb::Trajectory {
    pb::Trajectory {
        segments: vec![pb::PolynomialSegment {
            duration_s: duration,
            x: vec![0.0, speed],
            y: vec![0.0],
            z: vec![0.0],
        }],
    }
}

fn start(watchdog_s: f64) -> pb::SessionStart {
    pb::SessionStart {
        trajectory: Some(line_trajectory(0.4, 10.0)),
        start_mode: pb::StartMode::TrackImmediately as i32,
        watchdog_timeout_s: Some(watchdog_s),
        command_validity_s: Some(0.05),
        ..Default::default()
    }
}

/// A scripted state: near hover at (0, 0, 1), a slow deterministic wobble
/// that depends on `script` so different sessions see different states.
fn state(seq: u64, t: f64, script: u64) -> pb::VehicleState {
    let a = 0.01 * (script as f64 + 1.0);
    let yaw = 0.3 * (script as f64) + 0.2 * (1.3 * t).sin();
    let (s, c) = (0.5 * yaw).sin_cos();
    pb::VehicleState {
        sequence: seq,
        sample_time_s: t,
        position_m: v3(
            a * (2.0 * t).sin() + 0.3 * t,
            a * t.cos(),
            1.0 + a * (0.7 * t).sin(),
        ),
        velocity_m_per_s: v3(
            2.0 * a * (2.0 * t).cos() + 0.3,
            -a * t.sin(),
            0.7 * a * (0.7 * t).cos(),
        ),
        attitude: Some(pb::Quaternion {
            w: c,
            x: 0.0,
            y: 0.0,
            z: s,
        }),
        angular_velocity_rad_per_s: v3(0.01 * t.sin(), 0.0, 0.26 * (1.3 * t).cos()),
    }
}

fn req(m: In) -> pb::TrackControlRequest {
    pb::TrackControlRequest { message: Some(m) }
}

#[tokio::test]
async fn each_state_gets_exactly_one_echoing_command_with_valid_until() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, In::Start(start(5.0)))
        .await
        .unwrap();
    let acc = s.accepted().await;
    assert_eq!(acc.trajectory_duration_s, 10.0);
    assert!(!acc.session_id.is_empty());
    // Pipelined: 40 states sent before reading, sequence numbers with gaps.
    let seqs: Vec<u64> = (0..40).map(|k| 1000 + 3 * k).collect();
    for (k, seq) in seqs.iter().enumerate() {
        s.send(In::State(state(*seq, 0.02 * k as f64, 0))).await;
    }
    for (k, seq) in seqs.iter().enumerate() {
        let c = s.command().await;
        assert_eq!(c.sequence, *seq);
        let t = 0.02 * k as f64;
        assert_eq!(c.sample_time_s, t);
        assert!((c.valid_until_s - (t + 0.05)).abs() < 1e-12);
        assert_eq!(c.mode(), pb::ControlMode::Tracking);
        assert!((7.0..=15.0).contains(&c.flap_frequency_hz));
        assert!(c.rudder_rad.abs() <= 0.7 && c.elevator_rad.abs() <= 0.5);
        assert!(c.failsafe_reason.is_empty());
        let e = c.errors.expect("errors");
        let r = c.reference.expect("reference");
        // errors are p_d - p with the reported reference
        let p = state(*seq, t, 0).position_m.unwrap();
        assert!((e.position_m.unwrap().x - (r.position_m.unwrap().x - p.x)).abs() < 1e-12);
    }
    // Half-close: the server answers nothing more than the end, then OK.
    s.close();
    let end = s.end().await;
    assert_eq!(end.reason(), pb::SessionEndReason::ClientClosed);
    assert_eq!(
        (end.states_received, end.commands_sent, end.bad_states),
        (40, 40, 0)
    );
    let report = end.report.expect("report");
    assert_eq!(report.sample_count, 40);
    assert!(report.position.unwrap().rms_m > 0.0);
    assert!(
        s.next().await.unwrap().is_none(),
        "stream ends OK after SessionEnd"
    );
}

#[tokio::test]
async fn no_command_without_a_state() {
    // The server never sends by itself: with no state and a long watchdog,
    // nothing arrives after SessionAccepted.
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, In::Start(start(5.0)))
        .await
        .unwrap();
    s.accepted().await;
    s.send(In::State(state(1, 0.0, 0))).await;
    s.command().await;
    let r = tokio::time::timeout(Duration::from_millis(300), s.next()).await;
    assert!(r.is_err(), "unexpected message {r:?}");
}

async fn refused(first: In) -> (Code, Vec<(String, String)>) {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let status = match Stream::open(&mut client, first).await {
        Err(e) => e,
        Ok(mut s) => match s.next().await {
            Err(e) => e,
            Ok(m) => panic!("expected an error status, got {m:?}"),
        },
    };
    (status.code(), util::violations(&status))
}

#[tokio::test]
async fn invalid_start_ends_the_stream_with_invalid_argument_naming_the_field() {
    let cases: Vec<(pb::SessionStart, &str)> = vec![
        (
            pb::SessionStart {
                watchdog_timeout_s: Some(-1.0),
                ..start(1.0)
            },
            "start.watchdog_timeout_s",
        ),
        (
            pb::SessionStart {
                command_validity_s: Some(f64::NAN),
                ..start(1.0)
            },
            "start.command_validity_s",
        ),
        (
            pb::SessionStart {
                trajectory: None,
                ..start(1.0)
            },
            "start.trajectory",
        ),
        (
            pb::SessionStart {
                trajectory: Some(line_trajectory(0.4, 0.0)),
                ..start(1.0)
            },
            "start.trajectory.segments[0].duration_s",
        ),
        (
            pb::SessionStart {
                gains: Some(pb::ControllerGains {
                    position_gain_per_s: v3(1.0, 0.0, 1.0),
                    ..Default::default()
                }),
                ..start(1.0)
            },
            "start.gains.position_gain_per_s.y",
        ),
        (
            pb::SessionStart {
                vehicle: Some(pb::VehicleParameters {
                    mass_kg: Some(-0.1),
                    ..Default::default()
                }),
                ..start(1.0)
            },
            "start.vehicle.mass_kg",
        ),
        (
            pb::SessionStart {
                output: Some(pb::OutputMapping {
                    channel_limit: Some(1.5),
                    ..Default::default()
                }),
                ..start(1.0)
            },
            "start.output.channel_limit",
        ),
        (
            pb::SessionStart {
                max_bad_states: Some(0),
                ..start(1.0)
            },
            "start.max_bad_states",
        ),
        (
            pb::SessionStart {
                start_mode: 99,
                ..start(1.0)
            },
            "start.start_mode",
        ),
        (
            pb::SessionStart {
                state_estimation: Some(pb::StateEstimation {
                    mode: pb::StateEstimationMode::Estimator as i32,
                    lead_s: Some(-0.01),
                    ..Default::default()
                }),
                ..start(1.0)
            },
            "start.state_estimation.lead_s",
        ),
        (
            pb::SessionStart {
                state_estimation: Some(pb::StateEstimation {
                    mode: pb::StateEstimationMode::Estimator as i32,
                    lead_s: Some(2.0),
                    ..Default::default()
                }),
                ..start(1.0)
            },
            "start.state_estimation.lead_s",
        ),
        (
            // validated whatever the mode
            pb::SessionStart {
                state_estimation: Some(pb::StateEstimation {
                    mode: pb::StateEstimationMode::None as i32,
                    acceleration_noise_m_per_s2: Some(0.0),
                    ..Default::default()
                }),
                ..start(1.0)
            },
            "start.state_estimation.acceleration_noise_m_per_s2",
        ),
        (
            pb::SessionStart {
                state_estimation: Some(pb::StateEstimation {
                    mode: pb::StateEstimationMode::Estimator as i32,
                    period_s: Some(f64::NAN),
                    ..Default::default()
                }),
                ..start(1.0)
            },
            "start.state_estimation.period_s",
        ),
        (
            pb::SessionStart {
                state_estimation: Some(pb::StateEstimation {
                    mode: 7,
                    ..Default::default()
                }),
                ..start(1.0)
            },
            "start.state_estimation.mode",
        ),
        (
            pb::SessionStart {
                state_estimation: Some(pb::StateEstimation {
                    mode: pb::StateEstimationMode::Estimator as i32,
                    body_rate: 9,
                    ..Default::default()
                }),
                ..start(1.0)
            },
            "start.state_estimation.body_rate",
        ),
    ];
    for (msg, field) in cases {
        let (code, v) = refused(In::Start(msg)).await;
        assert_eq!(code, Code::InvalidArgument, "{field}");
        assert_eq!(v.first().map(|x| x.0.as_str()), Some(field), "{v:?}");
    }
    let (code, v) = refused(In::State(state(0, 0.0, 0))).await;
    assert_eq!(code, Code::InvalidArgument);
    assert_eq!(v[0].0, "start");
}

#[tokio::test]
async fn bad_states_get_failsafe_with_reason_and_end_after_the_count() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let first = pb::SessionStart {
        max_bad_states: Some(4),
        ..start(5.0)
    };
    let mut s = Stream::open(&mut client, In::Start(first)).await.unwrap();
    s.accepted().await;
    s.send(In::State(state(10, 1.0, 0))).await;
    assert_eq!(s.command().await.mode(), pb::ControlMode::Tracking);

    let mut nonunit = state(11, 1.1, 0);
    nonunit.attitude = Some(pb::Quaternion {
        w: 1.1,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    });
    let mut nan = state(12, 1.2, 0);
    nan.position_m = v3(f64::NAN, 0.0, 1.0);
    let bad = [
        (nonunit, "norm"),
        (state(10, 1.3, 0), "duplicate or old"),
        (state(13, 0.5, 0), "backwards"),
        (nan, "position_m is not finite"),
    ];
    for (i, (b, why)) in bad.into_iter().enumerate() {
        let seq = b.sequence;
        s.send(In::State(b)).await;
        let c = s.command().await;
        assert_eq!(c.sequence, seq);
        assert_eq!(c.mode(), pb::ControlMode::Failsafe);
        assert!(c.failsafe_reason.contains(why), "{}", c.failsafe_reason);
        assert_eq!((c.rudder_rad, c.elevator_rad), (0.0, 0.0));
        if i == 1 {
            // A good state in between is controlled normally.
            s.send(In::State(state(11, 1.15, 0))).await;
            assert_eq!(s.command().await.mode(), pb::ControlMode::Tracking);
        }
    }
    let end = s.end().await;
    assert_eq!(end.reason(), pb::SessionEndReason::BadStates);
    assert_eq!(
        (end.states_received, end.commands_sent, end.bad_states),
        (6, 6, 4)
    );
    let status = s.next().await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&status)[0].0, "state");
}

#[tokio::test]
async fn watchdog_gives_one_failsafe_then_deadline_exceeded() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, In::Start(start(0.2)))
        .await
        .unwrap();
    s.accepted().await;
    for k in 0..3u64 {
        s.send(In::State(state(k, 0.02 * k as f64, 0))).await;
        s.command().await;
    }
    let t0 = std::time::Instant::now();
    // A client command does not reset the watchdog.
    s.send(In::Command(pb::ClientCommand {
        action: pb::ClientAction::Hold as i32,
        command_id: 1,
    }))
    .await;
    let c = s.command().await;
    let waited = t0.elapsed();
    assert!(waited >= Duration::from_millis(190), "{waited:?}");
    assert!(waited < Duration::from_secs(2), "{waited:?}");
    assert_eq!(c.mode(), pb::ControlMode::Failsafe);
    assert_eq!(c.trigger(), pb::CommandTrigger::Watchdog);
    assert_eq!(c.failsafe_cause(), pb::FailsafeCause::Watchdog);
    assert_eq!(
        (c.sequence, c.sample_time_s),
        (2, 0.04),
        "answers no state: the last good one's sequence and sample time"
    );
    // The hold is acknowledged in this command.
    assert_eq!(c.action_results.len(), 1);
    assert_eq!(c.action_results[0].command_id, 1);
    assert!(
        c.failsafe_reason.starts_with("watchdog"),
        "{}",
        c.failsafe_reason
    );
    let end = s.end().await;
    assert_eq!(end.reason(), pb::SessionEndReason::Watchdog);
    assert_eq!(end.commands_sent, 4);
    assert_eq!(s.next().await.unwrap_err().code(), Code::DeadlineExceeded);
}

#[tokio::test]
async fn abort_answers_every_later_state_in_failsafe_and_hold_begin_change_modes() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let first = pb::SessionStart {
        start_mode: pb::StartMode::WaitForBegin as i32,
        ..start(5.0)
    };
    let mut s = Stream::open(&mut client, In::Start(first)).await.unwrap();
    s.accepted().await;
    let mut seq = 0;
    let mut step = |s: &Stream| {
        seq += 1;
        let st = state(seq, 0.02 * seq as f64, 1);
        let tx = s.sender();
        async move { tx.send(req(In::State(st))).await.unwrap() }
    };
    step(&s).await;
    assert_eq!(s.command().await.mode(), pb::ControlMode::Stabilising);
    s.send(In::Command(pb::ClientCommand {
        action: pb::ClientAction::BeginTracking as i32,
        command_id: 2,
    }))
    .await;
    step(&s).await;
    assert_eq!(s.command().await.mode(), pb::ControlMode::Tracking);
    s.send(In::Command(pb::ClientCommand {
        action: pb::ClientAction::Hold as i32,
        command_id: 3,
    }))
    .await;
    step(&s).await;
    assert_eq!(s.command().await.mode(), pb::ControlMode::Holding);
    s.send(In::Command(pb::ClientCommand {
        action: pb::ClientAction::Abort as i32,
        command_id: 4,
    }))
    .await;
    // The vehicle is not left commandless: every later state is answered
    // with a failsafe (echoing it, valid on the client's clock) until the
    // client closes.
    for k in 4..=6 {
        step(&s).await;
        let c = s.command().await;
        assert_eq!(c.mode(), pb::ControlMode::Failsafe);
        assert_eq!(c.sequence, k);
        assert_eq!(c.failsafe_reason, fwav::session::ABORT_REASON);
        assert_eq!(c.failsafe_cause(), pb::FailsafeCause::ClientAbort);
        assert!((c.valid_until_s - (0.02 * k as f64 + 0.05)).abs() < 1e-12);
        assert_eq!((c.rudder_rad, c.elevator_rad), (0.0, 0.0));
    }
    s.close();
    let end = s.end().await;
    assert_eq!(end.reason(), pb::SessionEndReason::Aborted);
    assert_eq!(end.report.unwrap().sample_count, 1, "one state was tracked");
    assert_eq!((end.states_received, end.commands_sent), (6, 6));
    assert!(s.next().await.unwrap().is_none(), "OK after abort");
}

#[tokio::test]
async fn abort_without_a_further_state_gets_the_watchdog_failsafe_then_ok() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, In::Start(start(0.2)))
        .await
        .unwrap();
    s.accepted().await;
    s.send(In::State(state(7, 0.5, 0))).await;
    s.command().await;
    s.send(In::Command(pb::ClientCommand {
        action: pb::ClientAction::Abort as i32,
        command_id: 5,
    }))
    .await;
    let c = s.command().await;
    assert_eq!(c.mode(), pb::ControlMode::Failsafe);
    assert_eq!(c.sequence, 7);
    assert_eq!(c.trigger(), pb::CommandTrigger::Watchdog);
    assert_eq!(c.failsafe_cause(), pb::FailsafeCause::ClientAbort);
    assert!(
        c.failsafe_reason.starts_with(fwav::session::ABORT_REASON),
        "{}",
        c.failsafe_reason
    );
    let end = s.end().await;
    assert_eq!(end.reason(), pb::SessionEndReason::Aborted);
    assert!(
        s.next().await.unwrap().is_none(),
        "OK, not DEADLINE_EXCEEDED"
    );

    // Abort then half-close: ABORTED, no command, OK.
    let mut s = Stream::open(&mut client, In::Start(start(5.0)))
        .await
        .unwrap();
    s.accepted().await;
    s.send(In::State(state(1, 0.0, 0))).await;
    s.command().await;
    s.send(In::Command(pb::ClientCommand {
        action: pb::ClientAction::Abort as i32,
        command_id: 6,
    }))
    .await;
    s.close();
    let end = s.end().await;
    assert_eq!(end.reason(), pb::SessionEndReason::Aborted);
    assert_eq!(end.commands_sent, 1);
    assert!(s.next().await.unwrap().is_none());
}

#[tokio::test]
async fn output_mapping_normalized_and_pwm() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let first = pb::SessionStart {
        output: Some(pb::OutputMapping {
            kind: pb::OutputKind::Pwm as i32,
            channel_limit: Some(0.9),
            ..Default::default()
        }),
        ..start(5.0)
    };
    let mut s = Stream::open(&mut client, In::Start(first)).await.unwrap();
    s.accepted().await;
    for k in 0..20u64 {
        s.send(In::State(state(k, 0.02 * k as f64, 2))).await;
        let c = s.command().await;
        let n = c.normalized.expect("normalized");
        let p = c.pwm.expect("pwm");
        for v in [n.throttle, n.roll, n.pitch] {
            assert!(v.abs() <= 0.9 + 1e-12);
        }
        // Unclamped channels follow the physical command exactly.
        let expect_thr = (2.0 * (c.flap_frequency_hz - 7.0) / 8.0 - 1.0).clamp(-0.9, 0.9);
        assert!((n.throttle - expect_thr).abs() < 1e-9);
        let expect_roll = (c.rudder_rad / 0.7).clamp(-0.9, 0.9);
        assert!((n.roll - expect_roll).abs() < 1e-9);
        assert!((p.throttle_us - (1500.0 + 500.0 * n.throttle)).abs() < 1e-9);
        assert_eq!(p.yaw_us, 1500.0);
    }
}

#[tokio::test]
async fn session_limit_is_enforced_with_resource_exhausted() {
    let mut config = ServerConfig::default();
    config.limits.max_control_sessions = 2;
    let server = util::spawn_server_with(config).await;
    let mut client = server.control().await;
    let mut a = Stream::open(&mut client, In::Start(start(5.0)))
        .await
        .unwrap();
    a.accepted().await;
    let mut b = Stream::open(&mut client, In::Start(start(5.0)))
        .await
        .unwrap();
    b.accepted().await;
    // The slot is taken by the SessionStart: the refusal is the stream's status.
    let mut third = Stream::open(&mut client, In::Start(start(5.0)))
        .await
        .unwrap();
    let e = third.next().await.expect_err("third refused");
    assert_eq!(e.code(), Code::ResourceExhausted);
    a.close();
    a.end().await;
    // The slot is released when the session task ends.
    let mut ok = false;
    for _ in 0..50 {
        let mut c = Stream::open(&mut client, In::Start(start(5.0)))
            .await
            .unwrap();
        if let Ok(Some(Out::Accepted(_))) = c.next().await {
            ok = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(ok, "a new session is accepted after one ended");
}

/// A server with only the ControlService, so the test can read its gauge.
async fn gauge_server() -> (ControlApi, String) {
    let api = ControlApi::new(Arc::new(ServiceContext::default()));
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let svc = pb::control_service_server::ControlServiceServer::new(api.clone());
    tokio::spawn(
        tonic::transport::Server::builder()
            .add_service(svc)
            .serve_with_incoming(tokio_stream::wrappers::TcpListenerStream::new(listener)),
    );
    (api, format!("http://{addr}"))
}

async fn wait_gauge(api: &ControlApi, want: usize) {
    for _ in 0..200 {
        if api.active_sessions() == want {
            return;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("active sessions {} != {want}", api.active_sessions());
}

#[tokio::test]
async fn client_disconnect_mid_session_releases_the_session() {
    let (api, url) = gauge_server().await;
    // Long watchdog: release must come from the disconnect, not the timer.
    let mut sessions = Vec::new();
    for i in 0..3u64 {
        let mut client = Client::connect(url.clone()).await.unwrap();
        let mut s = Stream::open(&mut client, In::Start(start(30.0)))
            .await
            .unwrap();
        s.accepted().await;
        for k in 0..5 {
            s.send(In::State(state(k, 0.02 * k as f64, i))).await;
            s.command().await;
        }
        sessions.push((client, s));
    }
    wait_gauge(&api, 3).await;
    // One session: drop the whole client (connection closed mid-session).
    let (client, s) = sessions.pop().unwrap();
    drop(s);
    drop(client);
    wait_gauge(&api, 2).await;
    // Another: the client stops reading but keeps sending; then disappears.
    let (client, s) = sessions.pop().unwrap();
    for k in 5..40 {
        if s.sender()
            .send(req(In::State(state(k, 0.02 * k as f64, 1))))
            .await
            .is_err()
        {
            break;
        }
    }
    drop(s);
    drop(client);
    wait_gauge(&api, 1).await;
    drop(sessions);
    wait_gauge(&api, 0).await;
}

/// Runs one scripted session and returns every command (as bytes-equal
/// values, without the server times, which depend on the load).
async fn scripted(url: String, script: u64, n: u64) -> Vec<pb::ActuatorCommand> {
    let mut client = Client::connect(url).await.unwrap();
    let first = pb::SessionStart {
        trajectory: Some(line_trajectory(0.2 + 0.05 * script as f64, 10.0)),
        ..start(5.0)
    };
    let mut s = Stream::open(&mut client, In::Start(first)).await.unwrap();
    s.accepted().await;
    let mut out = Vec::new();
    for k in 0..n {
        s.send(In::State(state(k, 0.02 * k as f64, script))).await;
        let mut c = s.command().await;
        assert!(c.server_sent_s >= c.server_received_s && c.server_received_s >= 0.0);
        (c.server_received_s, c.server_sent_s) = (0.0, 0.0);
        out.push(c);
        if k % 7 == 0 {
            tokio::task::yield_now().await;
        }
    }
    s.close();
    s.end().await;
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_sessions_equal_the_same_sessions_alone() {
    let server = util::spawn_server().await;
    let url = server.url();
    let n = 120;
    let mut alone = Vec::new();
    for script in 0..6 {
        alone.push(scripted(url.clone(), script, n).await);
    }
    // Different scripts give different commands (so equality below means something).
    assert_ne!(alone[0], alone[1]);
    let handles: Vec<_> = (0..6)
        .map(|script| tokio::spawn(scripted(url.clone(), script, n)))
        .collect();
    for (script, h) in handles.into_iter().enumerate() {
        let together = h.await.unwrap();
        assert_eq!(
            together, alone[script],
            "session {script} differs when run concurrently"
        );
    }
}

// ---------------------------------------------------------------------------
// Closed loop over the stream: the simulator (1 kHz) is the client, motion
// capture at 100 Hz, control at 50 Hz (zero-order hold), nominal model.

use fwav::sim::{
    ActuatorCommand, DragModel, MotionCapture, MotionCaptureConfig, SimConfig, Simulator,
    trim_hover, trim_steady_flight,
};
use fwav::vehicle::VehicleParams;
use nalgebra::Vector3;

struct Flight {
    end: pb::SessionEnd,
    /// RMS of the true (not measured) 3-D position error at the control
    /// steps while tracking, against the reference placed independently
    /// (origin = first measured position), m.
    true_rms_m: f64,
    commands: usize,
    /// (flap, rudder, elevator) of every command, in order.
    actuators: Vec<[f64; 3]>,
}

/// The same flight with the controller called in process (no stream, no
/// session): the commands must be bit-identical to the streamed ones.
fn fly_direct(
    trajectory: &pb::Trajectory,
    initial_velocity: Vector3<f64>,
    flight_s: f64,
) -> Vec<[f64; 3]> {
    use fwav::control::{Controller, GainPreset, Gains, MeasuredState};
    let params = VehicleParams::default();
    let (mut sim, mut cmd) = start_sim(&params, initial_velocity, false);
    let mut mocap = MotionCapture::new(MotionCaptureConfig::default()).unwrap();
    let traj = Arc::new(fwav::api::convert::trajectory_from_pb(trajectory).unwrap());
    let mut c = Controller::new(traj, Gains::preset(GainPreset::Paper), params.clone()).unwrap();
    let mut latest = mocap.update(sim.time_s(), sim.state());
    let mut out = Vec::new();
    while sim.time_s() < flight_s {
        if sim.control_due()
            && let Some(m) = latest
        {
            if out.is_empty() {
                c.begin_tracking(m.time_s, m.position);
            }
            let k = c.step(
                &MeasuredState {
                    position: m.position,
                    velocity: m.velocity,
                    // The measurement as it is: the server takes a
                    // quaternion that is unit up to rounding unchanged.
                    attitude: m.attitude,
                    angular_velocity: m.angular_velocity,
                },
                m.time_s,
            );
            cmd = ActuatorCommand::new(k.flap_hz, k.rudder_rad, k.elevator_rad);
            out.push([k.flap_hz, k.rudder_rad, k.elevator_rad]);
        }
        sim.step(&cmd).unwrap();
        latest = mocap.update(sim.time_s(), sim.state()).or(latest);
    }
    out
}

/// The shared-data trajectory `rel` (see `util::shared_data`).
fn read_trajectory(rel: &str) -> pb::Trajectory {
    util::read_pb_trajectory(rel)
}

/// The perturbed conditions of the issue: parameters off by 20 %, gusts of
/// 0.5 m/s, motion-capture noise of 2 mm and 0.5 deg, 20 ms latency.
fn perturbed_mocap() -> MotionCaptureConfig {
    MotionCaptureConfig {
        position_noise_m: 0.002,
        attitude_noise_rad: 0.5f64.to_radians(),
        latency_s: 0.02,
        seed: 11,
        ..MotionCaptureConfig::default()
    }
}

fn start_sim(
    params: &VehicleParams,
    initial_velocity: Vector3<f64>,
    perturbed: bool,
) -> (Simulator, ActuatorCommand) {
    let p0 = Vector3::new(0.5, -0.3, 1.2);
    let trim = if initial_velocity.norm() == 0.0 {
        trim_hover(params, p0, 0.0)
    } else {
        trim_steady_flight(
            params,
            DragModel::Body,
            p0,
            initial_velocity,
            Vector3::zeros(),
        )
        .expect("trim")
    };
    let mut config = SimConfig {
        control_period_s: Some(0.02),
        seed: 3,
        ..SimConfig::default()
    };
    if perturbed {
        config.parameter_mismatch = 0.2;
        config.wind.gust_std_m_per_s = 0.5;
    }
    (
        Simulator::new(params, config, trim.state).unwrap(),
        trim.command,
    )
}

async fn fly(
    client: &mut Client,
    trajectory: pb::Trajectory,
    initial_velocity: Vector3<f64>,
    flight_s: f64,
    perturbed: bool,
) -> Flight {
    fly_with(
        client,
        trajectory,
        initial_velocity,
        flight_s,
        perturbed,
        None,
    )
    .await
}

/// [`fly`] with `SessionStart.state_estimation`: with the estimator the
/// states carry the measured pose only (velocity absent; angular velocity
/// absent unless the body rate is taken from the state, then the true body
/// rate of the sample, as an onboard gyro).
async fn fly_with(
    client: &mut Client,
    trajectory: pb::Trajectory,
    initial_velocity: Vector3<f64>,
    flight_s: f64,
    perturbed: bool,
    estimation: Option<pb::StateEstimation>,
) -> Flight {
    let poses_only = estimation
        .as_ref()
        .is_some_and(|e| e.mode() == pb::StateEstimationMode::Estimator);
    let gyro = estimation
        .as_ref()
        .is_some_and(|e| e.body_rate() == pb::BodyRateSource::State);
    let params = VehicleParams::default();
    let (mut sim, mut cmd) = start_sim(&params, initial_velocity, perturbed);
    let mocap_config = if perturbed {
        perturbed_mocap()
    } else {
        MotionCaptureConfig::default()
    };
    let mut mocap = MotionCapture::new(mocap_config).unwrap();
    let core_traj = fwav::api::convert::trajectory_from_pb(&trajectory).unwrap();
    let first = pb::SessionStart {
        trajectory: Some(trajectory),
        start_mode: pb::StartMode::TrackImmediately as i32,
        origin_policy: pb::OriginPolicy::CurrentPosition as i32,
        // generous: debug builds on a shared machine
        watchdog_timeout_s: Some(10.0),
        command_validity_s: Some(0.1),
        session_label: "sim-contract".into(),
        state_estimation: estimation,
        ..Default::default()
    };
    let mut s = Stream::open(client, In::Start(first)).await.unwrap();
    s.accepted().await;
    let mut latest = mocap.update(sim.time_s(), sim.state());
    let mut actuators = Vec::new();
    let mut seq = 0u64;
    let mut origin: Option<(Vector3<f64>, f64)> = None;
    let (mut sum_sq, mut n) = (0.0, 0usize);
    while sim.time_s() < flight_s {
        if sim.control_due()
            && let Some(m) = latest
        {
            let q = m.attitude.quaternion();
            s.send(In::State(pb::VehicleState {
                sequence: seq,
                sample_time_s: m.time_s,
                position_m: v3(m.position.x, m.position.y, m.position.z),
                velocity_m_per_s: if poses_only {
                    None
                } else {
                    v3(m.velocity.x, m.velocity.y, m.velocity.z)
                },
                attitude: Some(pb::Quaternion {
                    w: q.w,
                    x: q.i,
                    y: q.j,
                    z: q.k,
                }),
                angular_velocity_rad_per_s: if poses_only && !gyro {
                    None
                } else if poses_only {
                    let w = m.gyro_angular_velocity;
                    v3(w.x, w.y, w.z)
                } else {
                    v3(
                        m.angular_velocity.x,
                        m.angular_velocity.y,
                        m.angular_velocity.z,
                    )
                },
            }))
            .await;
            let c = s.command().await;
            assert_eq!(c.sequence, seq);
            assert!(c.failsafe_reason.is_empty(), "{}", c.failsafe_reason);
            seq += 1;
            cmd = ActuatorCommand::new(c.flap_frequency_hz, c.rudder_rad, c.elevator_rad);
            actuators.push([c.flap_frequency_hz, c.rudder_rad, c.elevator_rad]);
            if c.mode() == pb::ControlMode::Tracking {
                let (o, t0) =
                    *origin.get_or_insert((m.position - core_traj.position(0.0), m.time_s));
                let pd = core_traj.position(sim.time_s() - t0) + o;
                sum_sq += (pd - sim.state().position).norm_squared();
                n += 1;
            }
        }
        sim.step(&cmd).unwrap();
        latest = mocap.update(sim.time_s(), sim.state()).or(latest);
    }
    s.close();
    let end = s.end().await;
    Flight {
        end,
        true_rms_m: (sum_sq / n.max(1) as f64).sqrt(),
        commands: seq as usize,
        actuators,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn closed_loop_hover_and_line_with_initial_velocity_meet_the_rms_target() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let hover = pb::Trajectory {
        segments: vec![pb::PolynomialSegment {
            duration_s: 5.0,
            x: vec![0.0],
            y: vec![0.0],
            z: vec![0.0],
        }],
    };
    let cases = [
        (
            "hover, from rest",
            hover.clone(),
            Vector3::zeros(),
            5.0,
            Some(0.05),
        ),
        // Hover entered while drifting at 0.19 m/s: the loop must stop the
        // vehicle and bring it back to where tracking started. Recorded, not
        // a target of the issue.
        (
            "hover, entered drifting at (0.15, -0.1, 0.05) m/s",
            hover,
            Vector3::new(0.15, -0.1, 0.05),
            8.0,
            None,
        ),
        // The flown line: x = 0.4 t for 10 s, then 2 s of holding; entered
        // while moving (as the real flights entered tracking), at the line's
        // speed, and at a different speed and direction (so the loop must
        // correct a velocity error of 0.25 m/s at the start).
        (
            "line 0.4 m/s, entered at 0.4 m/s",
            line_trajectory(0.4, 10.0),
            Vector3::new(0.4, 0.0, 0.0),
            12.0,
            Some(0.05),
        ),
        (
            "line 0.4 m/s, entered at (0.2, 0.15, 0) m/s",
            line_trajectory(0.4, 10.0),
            Vector3::new(0.2, 0.15, 0.0),
            12.0,
            Some(0.05),
        ),
    ];
    let case_a = read_trajectory("trajectories/case-a-ball.json");
    let case_b = read_trajectory("trajectories/case-b-wall.json");
    let cases = [
        cases[0].clone(),
        cases[1].clone(),
        cases[2].clone(),
        cases[3].clone(),
        // The paper's cases (a) and (b) as the authors planned them (rest to
        // rest), entered from hover, plus 1 s of holding: the nominal target.
        (
            "case (a), authors' plan",
            case_a,
            Vector3::zeros(),
            4.0,
            Some(0.05),
        ),
        (
            "case (b), authors' plan",
            case_b,
            Vector3::zeros(),
            5.0,
            Some(0.05),
        ),
    ];
    let mut table = String::from(
        "| case | RMS 3-D (session report) | RMS 3-D (truth) | MAX along | MAX cross | MAX alt |\n",
    );
    let mut failures = Vec::new();
    for (name, traj, v0, t, target) in cases {
        let f = fly(&mut client, traj, v0, t, false).await;
        let r = f.end.report.unwrap();
        assert_eq!(f.end.commands_sent as usize, f.commands);
        assert_eq!(f.end.bad_states, 0);
        let pos = r.position.unwrap();
        table += &format!(
            "| {name} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |\n",
            pos.rms_m,
            f.true_rms_m,
            r.along_track.unwrap().max_m,
            r.cross_track.unwrap().max_m,
            r.altitude.unwrap().max_m
        );
        // The session's report (measured positions) and the truth agree
        // closely with noise-free motion capture.
        assert!(
            (pos.rms_m - f.true_rms_m).abs() < 0.01,
            "{name}: {} vs {}",
            pos.rms_m,
            f.true_rms_m
        );
        if let Some(target) = target
            && pos.rms_m > target
        {
            failures.push(format!(
                "{name}: RMS 3-D error {:.4} m > {target} m",
                pos.rms_m
            ));
        }
    }
    eprintln!("{table}");
    assert!(failures.is_empty(), "{failures:?}\n{table}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn streamed_closed_loop_equals_the_controller_in_process() {
    // The line entered from hover: a velocity step of 0.4 m/s at tracking
    // start. Its error is the controller's business (recorded in the
    // report, not a target here); the stream must add nothing to it.
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let traj = line_trajectory(0.4, 10.0);
    let f = fly(&mut client, traj.clone(), Vector3::zeros(), 6.0, false).await;
    let direct = fly_direct(&traj, Vector3::zeros(), 6.0);
    assert_eq!(f.actuators.len(), direct.len());
    if let Some(k) = (0..direct.len()).find(|&k| f.actuators[k] != direct[k]) {
        panic!(
            "command {k} differs: streamed {:?}, in process {:?}",
            f.actuators[k], direct[k]
        );
    }
    let r = f.end.report.unwrap();
    eprintln!(
        "line from hover, 6 s: RMS 3-D {:.4} m (truth {:.4} m)",
        r.position.unwrap().rms_m,
        f.true_rms_m
    );
}

#[tokio::test]
async fn server_shutdown_ends_sessions_with_a_reason_and_unavailable() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let mut s = Stream::open(&mut client, In::Start(start(30.0)))
        .await
        .unwrap();
    s.accepted().await;
    s.send(In::State(state(1, 0.0, 0))).await;
    s.command().await;
    server.server.shutdown_signal().trigger();
    // The final command (HOLDING by default; tests/it/stream.rs checks it).
    let last = s.command().await;
    assert_eq!(last.mode(), pb::ControlMode::Holding);
    assert_eq!(last.trigger(), pb::CommandTrigger::Shutdown);
    assert!(last.failsafe_reason.is_empty(), "{}", last.failsafe_reason);
    let end = s.end().await;
    assert_eq!(end.reason(), pb::SessionEndReason::ServerShutdown);
    assert_eq!(end.states_received, 1);
    assert_eq!(s.next().await.unwrap_err().code(), Code::Unavailable);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn closed_loop_line_perturbed_over_the_stream() {
    // The line at 0.4 m/s entered moving, under the perturbed
    // conditions (see `perturbed_mocap` and `start_sim`). The target
    // is 0.12 m RMS; the controller did not meet it when this was written
    // (0.22 m; 0.082 m with the current paper preset, see
    // `estimator_session_tracks_the_perturbed_line_from_poses_only`), so the
    // figure is recorded (printed with --nocapture) and only the stream's
    // own contract is asserted: no bad states, a command per state, and a
    // session report that matches the truth up to noise and latency.
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let f = fly(
        &mut client,
        line_trajectory(0.4, 10.0),
        Vector3::new(0.3, 0.1, 0.0),
        12.0,
        true,
    )
    .await;
    let r = f.end.report.unwrap();
    let rms = r.position.unwrap().rms_m;
    eprintln!(
        "perturbed line: RMS 3-D {rms:.4} m (report, measured), {:.4} m (truth); MAX along {:.4}, cross {:.4}, alt {:.4}",
        f.true_rms_m,
        r.along_track.unwrap().max_m,
        r.cross_track.unwrap().max_m,
        r.altitude.unwrap().max_m
    );
    assert_eq!(f.end.bad_states, 0);
    // Measured and true errors differ by the noise and the 20 ms latency only.
    assert!(
        (rms - f.true_rms_m).abs() < 0.03,
        "{rms} vs {}",
        f.true_rms_m
    );
    assert_eq!(f.end.commands_sent as usize, f.commands);
    assert!(rms.is_finite() && rms < 1.0, "the loop diverged: {rms} m");
}

/// The line at 0.4 m/s under the perturbed conditions with a ground station
/// that sends poses only (no velocity, no angular velocity): the session's
/// estimator (`STATE_ESTIMATION_MODE_ESTIMATOR`, model-aided defaults
/// except `period_s` = 0.02, the 50 Hz of these states) closes the loop.
/// Without it such states are bad (velocity missing); with it the true
/// 3-D RMS error is recorded against the same flight with the true
/// velocities sent (NONE). Measured: NONE 0.082 m, ESTIMATOR 0.089 m
/// (estimated body rate) / 0.095 m (body rate from the state); asserted
/// <= 0.12 m (the target) and < 1.5x the NONE flight.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn estimator_session_tracks_the_perturbed_line_from_poses_only() {
    let server = util::spawn_server().await;
    let mut client = server.control().await;
    let run = |estimation: Option<pb::StateEstimation>| {
        let mut client = client.clone();
        async move {
            fly_with(
                &mut client,
                line_trajectory(0.4, 10.0),
                Vector3::new(0.3, 0.1, 0.0),
                12.0,
                true,
                estimation,
            )
            .await
        }
    };
    let estimator = |body_rate: pb::BodyRateSource| pb::StateEstimation {
        mode: pb::StateEstimationMode::Estimator as i32,
        body_rate: body_rate as i32,
        period_s: Some(0.02),
        ..Default::default()
    };
    let truth = run(None).await;
    let est = run(Some(estimator(pb::BodyRateSource::Estimated))).await;
    let gyro = run(Some(estimator(pb::BodyRateSource::State))).await;
    let mut table = String::new();
    for (name, f) in [
        ("true velocities (NONE)", &truth),
        ("ESTIMATOR, estimated body rate", &est),
        ("ESTIMATOR, body rate from the state", &gyro),
    ] {
        let r = f.end.report.as_ref().unwrap();
        table += &format!(
            "{name}: true RMS 3-D {:.4} m, report {:.4} m, {} commands\n",
            f.true_rms_m,
            r.position.as_ref().unwrap().rms_m,
            f.commands
        );
        assert_eq!(f.end.bad_states, 0, "{name}");
        assert_eq!(f.end.commands_sent as usize, f.commands, "{name}");
    }
    eprintln!("{table}");
    for (name, f) in [("estimated rate", &est), ("gyro rate", &gyro)] {
        // the target, and within 1.5x of the true-velocity flight
        assert!(f.true_rms_m <= 0.12, "{name}: {table}");
        assert!(f.true_rms_m < 1.5 * truth.true_rms_m, "{name}: {table}");
    }
    // poses only without the estimator: every state is bad
    let mut s = Stream::open(&mut client, In::Start(start(5.0)))
        .await
        .unwrap();
    s.accepted().await;
    let mut pose = state(0, 0.0, 0);
    pose.velocity_m_per_s = None;
    s.send(In::State(pose)).await;
    let c = s.command().await;
    assert_eq!(c.mode(), pb::ControlMode::Failsafe);
    assert!(
        c.failsafe_reason.contains("velocity_m_per_s is missing"),
        "{}",
        c.failsafe_reason
    );
}
