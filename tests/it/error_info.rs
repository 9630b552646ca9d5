//! Every error status carries google.rpc.ErrorInfo (domain "fwav.v1",
//! reason an ErrorReason name without its prefix): each reason this build
//! can produce is provoked against a real server and decoded, and every
//! ErrorReason value is either sent or listed as not produced yet.

use crate::util;
use util::RawCodec;
use util::{flatness_request as flatness, line_pb as line};

use std::collections::{HashMap, HashSet};
use std::sync::Arc;
use std::time::Duration;

use fwav::api::pb;
use fwav::api::pb::track_control_request::Message as In;
use fwav::api::status::{REASONS, reason_name};
use fwav::api::work::WorkLimits;
use fwav::server::ServerConfig;
use fwav::server::auth::Tokens;
use fwav::server::security::SecurityConfig;
use tonic::Code;
use tonic::metadata::MetadataValue;
use util::ControlStream;

/// The reason, checking code and domain.
fn reason(s: &tonic::Status, code: Code) -> (String, HashMap<String, String>) {
    assert_eq!(s.code(), code, "{s:?}");
    let (reason, domain, meta) =
        fwav::api::status::error_info(s).unwrap_or_else(|| panic!("no ErrorInfo: {s:?}"));
    assert_eq!(domain, "fwav.v1", "{s:?}");
    (reason, meta)
}

fn long_flight() -> pb::SimulateFlightRequest {
    pb::SimulateFlightRequest {
        trajectory: Some(line(5.0)),
        hold_duration_s: Some(590.0),
        ..Default::default()
    }
}

async fn raw_unary(
    t: &util::TestServer,
    path: &'static str,
    body: Vec<u8>,
) -> Result<Vec<u8>, tonic::Status> {
    let mut grpc = tonic::client::Grpc::new(t.channel().await);
    grpc.ready().await.unwrap();
    grpc.unary(
        tonic::Request::new(body),
        http::uri::PathAndQuery::from_static(path),
        RawCodec,
    )
    .await
    .map(|r| r.into_inner())
}

#[tokio::test]
async fn unary_errors_carry_their_reason() {
    let t = util::spawn_server_with(ServerConfig {
        work: WorkLimits {
            call_timeout: Duration::from_secs(60),
            max_concurrent: 1,
            max_queued: 0,
        },
        ..ServerConfig::default()
    })
    .await;
    let mut f = t.flatness().await;

    // INVALID_FIELD, with BadRequest
    let e = f
        .evaluate_flatness(pb::EvaluateFlatnessRequest::default())
        .await
        .unwrap_err();
    assert_eq!(reason(&e, Code::InvalidArgument).0, "INVALID_FIELD");
    assert_eq!(util::violations(&e)[0].0, "trajectory");

    // LIMIT_EXCEEDED, with BadRequest and metadata "limit"
    let e = f
        .evaluate_flatness(flatness(line(199.99), 100.0))
        .await
        .unwrap_err();
    let (r, meta) = reason(&e, Code::InvalidArgument);
    assert_eq!(r, "LIMIT_EXCEEDED");
    assert_eq!(meta["limit"], "max_unary_response_bytes");
    assert_eq!(util::violations(&e)[0].0, "sampling.rate_hz");
    let mut many = line(1.0);
    many.segments = vec![many.segments[0].clone(); 10_001];
    let e = f.evaluate_flatness(flatness(many, 1.0)).await.unwrap_err();
    let (r, meta) = reason(&e, Code::InvalidArgument);
    assert_eq!(
        (r.as_str(), meta["limit"].as_str()),
        ("LIMIT_EXCEEDED", "max_segments")
    );

    // UNDECODABLE_MESSAGE
    let e = raw_unary(
        &t,
        "/fwav.v1.FlatnessService/EvaluateFlatness",
        vec![0xff, 0xff, 0xff],
    )
    .await
    .unwrap_err();
    assert_eq!(reason(&e, Code::InvalidArgument).0, "UNDECODABLE_MESSAGE");

    // NOT_IMPLEMENTED: a method this server does not have (tonic's answer)
    let e = raw_unary(&t, "/fwav.v1.FlatnessService/NoSuchMethod", vec![])
        .await
        .unwrap_err();
    assert_eq!(reason(&e, Code::Unimplemented).0, "NOT_IMPLEMENTED");
    let e = raw_unary(&t, "/fwav.v1.NoSuchService/Nope", vec![])
        .await
        .unwrap_err();
    assert_eq!(reason(&e, Code::Unimplemented).0, "NOT_IMPLEMENTED");

    // CALL_DEADLINE: the server's call timeout (not a client timer, whose
    // own CANCELLED could win on a loaded machine)
    let short = util::spawn_server_with(ServerConfig {
        work: WorkLimits {
            call_timeout: Duration::from_millis(300),
            max_concurrent: 1,
            max_queued: 0,
        },
        ..ServerConfig::default()
    })
    .await;
    let e = short
        .simulation()
        .await
        .simulate_flight(long_flight())
        .await
        .unwrap_err();
    assert_eq!(reason(&e, Code::DeadlineExceeded).0, "CALL_DEADLINE");
    short.server.shutdown().await.unwrap();

    // WORK_QUEUE_FULL: one slot, no queue
    let mut busy = t.simulation().await;
    let hold = tokio::spawn(async move {
        let mut r = tonic::Request::new(long_flight());
        r.set_timeout(Duration::from_secs(2));
        busy.simulate_flight(r).await
    });
    // until the long flight holds the slot, quick calls still succeed
    let waiting = std::time::Instant::now();
    let e = loop {
        match f.evaluate_flatness(flatness(line(1.0), 10.0)).await {
            Ok(_) => {
                assert!(
                    waiting.elapsed() < Duration::from_secs(1),
                    "the long flight never took the slot"
                );
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            Err(e) => break e,
        }
    };
    assert_eq!(reason(&e, Code::ResourceExhausted).0, "WORK_QUEUE_FULL");
    hold.abort();

    // a stream's refusal carries it too
    let e = f
        .stream_flatness(pb::StreamFlatnessRequest {
            request: Some(flatness(line(1.0), 10.0)),
            samples_per_chunk: Some(0),
        })
        .await
        .unwrap_err();
    assert_eq!(reason(&e, Code::InvalidArgument).0, "INVALID_FIELD");
    t.server.shutdown().await.unwrap();
}

const TOKENS: &str = r#"
[[token]]
name = "planner"
secret = "plan-only-secret-7f3a9c2e1b"
scopes = ["plan"]
"#;

fn with_token<T>(message: T, token: &str) -> tonic::Request<T> {
    let mut request = tonic::Request::new(message);
    request.metadata_mut().insert(
        "authorization",
        MetadataValue::try_from(format!("Bearer {token}")).unwrap(),
    );
    request
}

#[tokio::test]
async fn auth_errors_carry_their_reason() {
    let t = util::spawn_server_with(ServerConfig {
        security: SecurityConfig {
            tokens: Some(Arc::new(Tokens::from_toml(TOKENS, "tokens.toml").unwrap())),
            ..Default::default()
        },
        ..ServerConfig::default()
    })
    .await;
    let mut info = t.info().await;
    let e = info
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap_err();
    let (r, meta) = reason(&e, Code::Unauthenticated);
    assert_eq!(r, "UNAUTHENTICATED");
    assert!(meta.is_empty());
    let mut control = t.control().await;
    let (tx, rx) = tokio::sync::mpsc::channel::<pb::TrackControlRequest>(1);
    let e = control
        .track_control(with_token(
            tokio_stream::wrappers::ReceiverStream::new(rx),
            "plan-only-secret-7f3a9c2e1b",
        ))
        .await
        .unwrap_err();
    drop(tx);
    let (r, meta) = reason(&e, Code::PermissionDenied);
    assert_eq!(r, "SCOPE_MISSING");
    assert_eq!(meta["scope"], "control");
    // the streaming variants need the scope of their unary forms
    let mut f = t.flatness().await;
    let ok = f
        .stream_flatness(with_token(
            pb::StreamFlatnessRequest {
                request: Some(flatness(line(1.0), 10.0)),
                samples_per_chunk: None,
            },
            "plan-only-secret-7f3a9c2e1b",
        ))
        .await;
    assert!(ok.is_ok(), "{ok:?}");
    t.server.shutdown().await.unwrap();
}

fn bad_state(seq: u64) -> pb::VehicleState {
    let v = |x, y, z| Some(pb::Vector3 { x, y, z });
    pb::VehicleState {
        sequence: seq,
        sample_time_s: seq as f64 * 0.01,
        position_m: v(0.0, 0.0, 1.0),
        velocity_m_per_s: v(0.0, 0.0, 0.0),
        attitude: Some(pb::Quaternion {
            w: 1.5,
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        angular_velocity_rad_per_s: v(0.0, 0.0, 0.0),
    }
}

#[tokio::test]
async fn session_errors_carry_their_reason() {
    let mut config = ServerConfig::default();
    config.limits.max_control_sessions = 2;
    config.streams.max_sessions_per_caller = 1;
    config.streams.session_start_timeout = Duration::from_millis(200);
    let t = util::spawn_server_with(config).await;
    let mut c = t.control().await;

    // PROTOCOL_VIOLATION: a state before the SessionStart
    let mut s = ControlStream::open(&mut c, In::State(bad_state(1)))
        .await
        .unwrap();
    let (_, e) = s.status().await;
    assert_eq!(reason(&e, Code::InvalidArgument).0, "PROTOCOL_VIOLATION");

    // UNKNOWN_FEATURE: a required feature this server does not know
    let start = pb::SessionStart {
        required_features: vec!["state_estimation".into(), "teleport".into()],
        ..util::line_session_start(5.0)
    };
    let mut s = ControlStream::open(&mut c, In::Start(start)).await.unwrap();
    let (msgs, e) = s.status().await;
    assert!(msgs.is_empty(), "{msgs:?}");
    let (r, meta) = reason(&e, Code::InvalidArgument);
    assert_eq!(r, "UNKNOWN_FEATURE");
    assert_eq!(meta.get("features").map(String::as_str), Some("teleport"));
    assert_eq!(
        util::violations(&e)
            .iter()
            .map(|v| v.0.as_str())
            .collect::<Vec<_>>(),
        ["start.required_features[1]"]
    );

    // SESSION_START_TIMEOUT
    let mut s = ControlStream::open(&mut c, None).await.unwrap();
    let (_, e) = s.status().await;
    assert_eq!(
        reason(&e, Code::DeadlineExceeded).0,
        "SESSION_START_TIMEOUT"
    );

    // BAD_STATES
    let start = pb::SessionStart {
        max_bad_states: Some(1),
        ..util::line_session_start(5.0)
    };
    let mut s = ControlStream::open(&mut c, In::Start(start)).await.unwrap();
    s.accepted().await;
    s.send(In::State(bad_state(1))).await;
    s.send(In::State(bad_state(2))).await;
    let (_, e) = s.status().await;
    assert_eq!(reason(&e, Code::InvalidArgument).0, "BAD_STATES");

    // WATCHDOG
    let mut s = ControlStream::open(&mut c, In::Start(util::line_session_start(0.2)))
        .await
        .unwrap();
    s.accepted().await;
    let (_, e) = s.status().await;
    assert_eq!(reason(&e, Code::DeadlineExceeded).0, "WATCHDOG");

    // CALLER_SESSION_LIMIT: one session per caller (all of ours are one peer)
    let mut first = ControlStream::open(&mut c, In::Start(util::line_session_start(5.0)))
        .await
        .unwrap();
    first.accepted().await;
    let mut second = ControlStream::open(&mut c, In::Start(util::line_session_start(5.0)))
        .await
        .unwrap();
    let (_, e) = second.status().await;
    assert_eq!(
        reason(&e, Code::ResourceExhausted).0,
        "CALLER_SESSION_LIMIT"
    );

    // SHUTTING_DOWN: the open session ends with it at shutdown
    t.server.shutdown_signal().trigger();
    let (_, e) = first.status().await;
    assert_eq!(reason(&e, Code::Unavailable).0, "SHUTTING_DOWN");
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn the_server_wide_session_limit_carries_its_reason() {
    let mut config = ServerConfig::default();
    config.limits.max_control_sessions = 1;
    let t = util::spawn_server_with(config).await;
    let mut c = t.control().await;
    let mut first = ControlStream::open(&mut c, In::Start(util::line_session_start(5.0)))
        .await
        .unwrap();
    first.accepted().await;
    let mut second = ControlStream::open(&mut c, In::Start(util::line_session_start(5.0)))
        .await
        .unwrap();
    let (_, e) = second.status().await;
    assert_eq!(reason(&e, Code::ResourceExhausted).0, "SESSION_LIMIT");
    drop(first);
    t.server.shutdown().await.unwrap();
}

/// Every ErrorReason value is in the catalogue with the code the proto
/// states, and is either sent (and then provoked above, or below for the
/// ones a client cannot provoke) or listed as not produced yet.
#[test]
fn every_error_reason_is_catalogued() {
    let mut all = HashSet::new();
    for v in 1..100 {
        if let Ok(r) = pb::ErrorReason::try_from(v) {
            all.insert(r);
        }
    }
    let listed: HashSet<_> = REASONS.iter().map(|(r, _, _)| *r).collect();
    assert_eq!(
        all, listed,
        "REASONS lists every ErrorReason but UNSPECIFIED"
    );
    assert_eq!(REASONS.len(), listed.len(), "no duplicates");
    let not_produced: Vec<&str> = REASONS
        .iter()
        .filter(|(_, _, sent)| !sent)
        .map(|(r, _, _)| reason_name(*r))
        .collect();
    assert_eq!(not_produced, ["CONNECTION_CLOSING"]);
    // the ones a client cannot provoke over the wire: built by status.rs
    use fwav::api::status;
    for (s, want, code) in [
        (status::internal("bug"), "INTERNAL", Code::Internal),
        (
            fwav::budget::Interrupted::Cancelled.into(),
            "CANCELLED",
            Code::Cancelled,
        ),
        (
            status::unknown_features("start.required_features", &["x".into()]),
            "UNKNOWN_FEATURE",
            Code::InvalidArgument,
        ),
    ] {
        assert_eq!(reason(&s, code).0, want);
        assert_eq!(
            status::code_of(
                pb::ErrorReason::from_str_name(&format!("ERROR_REASON_{want}")).unwrap()
            ),
            code
        );
    }
    for (r, code, _) in REASONS {
        assert!(
            pb::ErrorReason::from_str_name(&format!("ERROR_REASON_{}", reason_name(*r))).is_some()
        );
        assert_ne!(*code, Code::Ok);
    }
}

/// Every reason this build sends is provoked by one of the wire tests above
/// (this list names them), or, when a client cannot provoke it, checked on
/// its constructor.
#[test]
fn every_sent_reason_is_provoked_by_a_wire_test() {
    let provoked = [
        "INVALID_FIELD",
        "LIMIT_EXCEEDED",
        "UNDECODABLE_MESSAGE",
        "NOT_IMPLEMENTED",
        "CALL_DEADLINE",
        "WORK_QUEUE_FULL",
        "UNAUTHENTICATED",
        "SCOPE_MISSING",
        "PROTOCOL_VIOLATION",
        "UNKNOWN_FEATURE",
        "SESSION_START_TIMEOUT",
        "BAD_STATES",
        "WATCHDOG",
        "CALLER_SESSION_LIMIT",
        "SHUTTING_DOWN",
        "SESSION_LIMIT",
        // tests/it/fleet.rs
        "SESSION_NOT_FOUND",
        "WATCHER_LIMIT",
    ];
    // not provokable by a client: INTERNAL (a bug), CANCELLED (a client that
    // cancels sees no answer); both unit-checked above
    let unit_only = ["INTERNAL", "CANCELLED"];
    for (r, _, sent) in REASONS {
        let n = reason_name(*r);
        if *sent {
            assert!(
                provoked.contains(&n) || unit_only.contains(&n),
                "{n} is sent but no test provokes it"
            );
        }
    }
}
