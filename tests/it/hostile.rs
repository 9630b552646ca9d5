//! Hostile clients against the real server on loopback: random and mutated
//! protobuf bodies for every RPC (seeded, deterministic), slow and idle
//! clients, abandoned calls. Asserted: no INTERNAL (or UNKNOWN) answer to
//! bad input, no panic (the server keeps answering; a final GetServerInfo
//! succeeds), every call answered within a bound.
//!
//! `FWAV_FUZZ_CASES` (default 10 000) sets the number of bodies,
//! `FWAV_FUZZ_SEED` (default 14) the seed. Figures of longer runs are in
//! BENCHMARKS.md ("Hostile clients").

use crate::util;
use util::RawCodec;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use futures::StreamExt;
use fwav::api::pb;
use prost::Message;
use tonic::Code;
use tonic::transport::Channel;

/// splitmix64: a small deterministic generator for the test's randomness.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

fn v3(x: f64, y: f64, z: f64) -> Option<pb::Vector3> {
    Some(pb::Vector3 { x, y, z })
}

fn line(duration: f64) -> pb::Trajectory {
    pb::Trajectory {
        segments: vec![pb::PolynomialSegment {
            duration_s: duration,
            x: vec![0.0, 0.4],
            y: vec![0.0],
            z: vec![1.0],
        }],
    }
}

/// One RPC: its path, whether it is a client stream, and a valid request.
struct Rpc {
    path: &'static str,
    streaming: bool,
    seed: Vec<u8>,
}

fn rpcs() -> Vec<Rpc> {
    let plan = pb::PlanTrajectoryRequest {
        start: Some(pb::BoundaryState {
            position_m: v3(0.0, 0.0, 1.0),
            ..Default::default()
        }),
        goal: Some(pb::BoundaryState {
            position_m: v3(1.0, 0.0, 1.0),
            ..Default::default()
        }),
        waypoints: vec![pb::Waypoint {
            position_m: v3(0.5, 0.2, 1.0),
            ..Default::default()
        }],
        segment_durations_s: vec![1.0, 1.0],
        ..Default::default()
    };
    let flatness = pb::EvaluateFlatnessRequest {
        trajectory: Some(line(2.0)),
        sampling: Some(pb::Sampling {
            rate_hz: 10.0,
            ..Default::default()
        }),
        ..Default::default()
    };
    let simulate = pb::SimulateFlightRequest {
        trajectory: Some(line(0.5)),
        stabilise_duration_s: Some(0.0),
        hold_duration_s: Some(0.0),
        initial_position_m: v3(0.0, 0.0, 1.0),
        trace_rate_hz: 10.0,
        ..Default::default()
    };
    let evaluate = pb::EvaluateTrackingRequest {
        trajectory: Some(line(1.0)),
        samples: (0..10)
            .map(|k| pb::RecordedSample {
                time_s: 0.1 * k as f64,
                position_m: v3(0.04 * k as f64, 0.01, 1.0),
            })
            .collect(),
        ..Default::default()
    };
    let control = pb::TrackControlRequest {
        message: Some(pb::track_control_request::Message::Start(
            pb::SessionStart {
                trajectory: Some(line(1.0)),
                watchdog_timeout_s: Some(0.5),
                ..Default::default()
            },
        )),
    };
    vec![
        Rpc {
            path: "/fwav.v1.PlanningService/PlanTrajectory",
            streaming: false,
            seed: plan.encode_to_vec(),
        },
        Rpc {
            path: "/fwav.v1.FlatnessService/EvaluateFlatness",
            streaming: false,
            seed: flatness.encode_to_vec(),
        },
        Rpc {
            path: "/fwav.v1.SimulationService/SimulateFlight",
            streaming: false,
            seed: simulate.encode_to_vec(),
        },
        Rpc {
            path: "/fwav.v1.EvaluationService/EvaluateTracking",
            streaming: false,
            seed: evaluate.encode_to_vec(),
        },
        Rpc {
            path: "/fwav.v1.InfoService/GetServerInfo",
            streaming: false,
            seed: pb::GetServerInfoRequest {}.encode_to_vec(),
        },
        Rpc {
            path: "/fwav.v1.ControlService/TrackControl",
            streaming: true,
            seed: control.encode_to_vec(),
        },
    ]
}

/// A body: random bytes, or the seed with bytes flipped, truncated,
/// extended, inserted or a chunk duplicated.
fn body(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut b = seed.to_vec();
    match rng.below(6) {
        0 => {
            let n = rng.below(200);
            return rng.bytes(n);
        }
        1 => {
            for _ in 0..1 + rng.below(4) {
                if !b.is_empty() {
                    let i = rng.below(b.len());
                    b[i] ^= 1 << rng.below(8);
                }
            }
        }
        2 => {
            let n = rng.below(b.len() + 1);
            b.truncate(n);
        }
        3 => {
            let n = 1 + rng.below(16);
            b.extend(rng.bytes(n));
        }
        4 => {
            let i = rng.below(b.len() + 1);
            let n = 1 + rng.below(8);
            let ins = rng.bytes(n);
            b.splice(i..i, ins);
        }
        _ => {
            for _ in 0..1 + rng.below(3) {
                if !b.is_empty() {
                    let i = rng.below(b.len());
                    b[i] = rng.next() as u8;
                }
            }
        }
    }
    b
}

const CALL_BOUND: Duration = Duration::from_secs(30);

/// Sends one body; the status code that ends the call (OK included).
async fn call(channel: Channel, path: &'static str, streaming: bool, body: Vec<u8>) -> Code {
    let mut grpc = tonic::client::Grpc::new(channel);
    if let Err(e) = grpc.ready().await {
        panic!("channel not ready: {e}");
    }
    let path = http::uri::PathAndQuery::from_static(path);
    if streaming {
        let r = grpc
            .streaming(
                tonic::Request::new(tokio_stream::iter(vec![body])),
                path,
                RawCodec,
            )
            .await;
        let mut s = match r {
            Ok(r) => r.into_inner(),
            Err(e) => return e.code(),
        };
        loop {
            match s.message().await {
                Ok(Some(_)) => {}
                Ok(None) => return Code::Ok,
                Err(e) => return e.code(),
            }
        }
    } else {
        match grpc.unary(tonic::Request::new(body), path, RawCodec).await {
            Ok(_) => Code::Ok,
            Err(e) => e.code(),
        }
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn random_and_mutated_bodies_never_get_internal() {
    let cases = env_u64("FWAV_FUZZ_CASES", 10_000);
    let mut rng = Rng(env_u64("FWAV_FUZZ_SEED", 14));
    let server = util::spawn_server().await;
    let channel = server.channel().await;
    let rpcs = rpcs();
    let rpcs = &rpcs;
    // Bodies are made as they are sent (memory stays flat for long runs).
    let jobs = (0..cases).map(|k| {
        let i = k as usize % rpcs.len();
        (i, body(&mut rng, &rpcs[i].seed))
    });
    let t0 = Instant::now();
    let results: Vec<(usize, Code, Duration)> = futures::stream::iter(jobs)
        .map(|(i, b)| {
            let channel = channel.clone();
            let (path, streaming) = (rpcs[i].path, rpcs[i].streaming);
            async move {
                let t = Instant::now();
                let code =
                    tokio::time::timeout(CALL_BOUND, call(channel, path, streaming, b.clone()))
                        .await
                        .unwrap_or_else(|_| {
                            panic!("{path}: no answer within {CALL_BOUND:?} to {b:?}")
                        });
                assert!(
                    !matches!(code, Code::Internal | Code::Unknown),
                    "{path}: {code:?} for body {b:?}"
                );
                (i, code, t.elapsed())
            }
        })
        .buffer_unordered(16)
        .collect()
        .await;
    let took = t0.elapsed();
    let mut by: BTreeMap<(&str, String), usize> = BTreeMap::new();
    let mut slowest = Duration::ZERO;
    for (i, code, d) in &results {
        *by.entry((rpcs[*i].path, format!("{code:?}"))).or_default() += 1;
        slowest = slowest.max(*d);
    }
    eprintln!(
        "{cases} bodies in {took:?} ({:.0}/s), slowest call {slowest:?}",
        cases as f64 / took.as_secs_f64()
    );
    for ((rpc, code), n) in &by {
        eprintln!("  {rpc} {code}: {n}");
    }
    assert_eq!(results.len() as u64, cases);
    // Every RPC got both refusals and (from mutations that stay valid) answers.
    for r in rpcs {
        let invalid = by
            .get(&(r.path, "InvalidArgument".to_owned()))
            .copied()
            .unwrap_or(0);
        if r.path.ends_with("GetServerInfo") {
            continue; // an empty message: every body decodes or is refused
        }
        assert!(invalid > 0, "{}: no INVALID_ARGUMENT in {by:?}", r.path);
    }
    // Still answering.
    let mut info = server.info().await;
    info.get_server_info(pb::GetServerInfoRequest {})
        .await
        .expect("the server still answers");
}

#[tokio::test]
async fn undecodable_bodies_are_invalid_argument_with_a_short_message() {
    let server = util::spawn_server().await;
    let channel = server.channel().await;
    // A field 1 with wire type 7 (invalid) cannot decode as any message.
    let garbage = vec![0x0f, 0xff, 0xff, 0xff];
    for (path, name) in [
        (
            "/fwav.v1.PlanningService/PlanTrajectory",
            "PlanTrajectoryRequest",
        ),
        (
            "/fwav.v1.FlatnessService/EvaluateFlatness",
            "EvaluateFlatnessRequest",
        ),
        (
            "/fwav.v1.SimulationService/SimulateFlight",
            "SimulateFlightRequest",
        ),
        (
            "/fwav.v1.EvaluationService/EvaluateTracking",
            "EvaluateTrackingRequest",
        ),
        ("/fwav.v1.InfoService/GetServerInfo", "GetServerInfoRequest"),
        // Served by its own route (api::fleet::FleetServer, WatchCodec).
        (
            "/fwav.v1.FleetService/WatchSessions",
            "WatchSessionsRequest",
        ),
    ] {
        let mut grpc = tonic::client::Grpc::new(channel.clone());
        grpc.ready().await.unwrap();
        let e = grpc
            .unary(
                tonic::Request::new(garbage.clone()),
                http::uri::PathAndQuery::from_static(path),
                RawCodec,
            )
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{path}");
        assert_eq!(e.message(), format!("request body is not a valid {name}"));
    }
    let mut grpc = tonic::client::Grpc::new(channel.clone());
    grpc.ready().await.unwrap();
    let mut s = grpc
        .streaming(
            tonic::Request::new(tokio_stream::iter(vec![garbage])),
            http::uri::PathAndQuery::from_static("/fwav.v1.ControlService/TrackControl"),
            RawCodec,
        )
        .await
        .unwrap()
        .into_inner();
    let e = loop {
        match s.message().await {
            Ok(Some(_)) => {}
            Ok(None) => panic!("stream ended OK"),
            Err(e) => break e,
        }
    };
    assert_eq!(e.code(), Code::InvalidArgument);
    assert_eq!(
        e.message(),
        "request body is not a valid TrackControlRequest"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_connections_and_silent_sessions_do_not_lock_out_a_ground_station() {
    let mut config = fwav::server::ServerConfig::default();
    config.limits.max_control_sessions = 8;
    config.streams.max_sessions_per_caller = 8;
    config.streams.preface_timeout = Duration::from_millis(500);
    let server = util::spawn_server_with(config).await;
    // 32 TCP connections that send nothing.
    let mut idle = Vec::new();
    for _ in 0..32 {
        idle.push(tokio::net::TcpStream::connect(server.addr).await.unwrap());
    }
    // 8 sessions that send a SessionStart (watchdog 0.5 s) and then nothing.
    let t0 = Instant::now();
    let mut silent = Vec::new();
    let mut client = server.control().await;
    for _ in 0..8 {
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        tx.send(pb::TrackControlRequest {
            message: Some(pb::track_control_request::Message::Start(
                pb::SessionStart {
                    trajectory: Some(line(1.0)),
                    watchdog_timeout_s: Some(0.5),
                    ..Default::default()
                },
            )),
        })
        .await
        .unwrap();
        let s = client
            .track_control(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .unwrap()
            .into_inner();
        silent.push((tx, s));
    }
    // Each gets SessionAccepted, the watchdog's failsafe, SessionEnd, then
    // DEADLINE_EXCEEDED: the slots come back.
    for (_, s) in &mut silent {
        let mut kinds = Vec::new();
        let status = loop {
            match s.message().await {
                Ok(Some(m)) => kinds.push(match m.message {
                    Some(pb::track_control_response::Message::Accepted(_)) => "accepted",
                    Some(pb::track_control_response::Message::Command(c)) => {
                        assert_eq!(c.mode(), pb::ControlMode::Failsafe);
                        "command"
                    }
                    Some(pb::track_control_response::Message::End(_)) => "end",
                    None => "none",
                }),
                Ok(None) => panic!("ended OK"),
                Err(e) => break e,
            }
        };
        assert_eq!(kinds, ["accepted", "command", "end"]);
        assert_eq!(status.code(), Code::DeadlineExceeded);
    }
    let took = t0.elapsed();
    assert!(took < Duration::from_secs(3), "{took:?}");
    // A ground station gets a session now, while the idle connections are
    // closed by the preface timeout.
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    tx.send(pb::TrackControlRequest {
        message: Some(pb::track_control_request::Message::Start(
            pb::SessionStart {
                trajectory: Some(line(1.0)),
                ..Default::default()
            },
        )),
    })
    .await
    .unwrap();
    let mut s = client
        .track_control(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    assert!(matches!(
        s.message().await.unwrap().unwrap().message,
        Some(pb::track_control_response::Message::Accepted(_))
    ));
    for mut c in idle {
        let mut buf = [0u8; 64];
        let r = tokio::time::timeout(Duration::from_secs(5), async {
            use tokio::io::AsyncReadExt;
            loop {
                match c.read(&mut buf).await {
                    Ok(0) | Err(_) => return,
                    Ok(_) => {}
                }
            }
        })
        .await;
        assert!(r.is_ok(), "idle connection still open");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn abandoned_calls_leave_the_server_answering() {
    let server = util::spawn_server().await;
    let channel = server.channel().await;
    // Medium flatness streams (50 001 samples, over the unary limit)
    // abandoned after 20 ms.
    let req = pb::EvaluateFlatnessRequest {
        trajectory: Some(line(10.0)),
        sampling: Some(pb::Sampling {
            rate_hz: 5000.0,
            ..Default::default()
        }),
        ..Default::default()
    };
    for _ in 0..8 {
        let mut c = pb::flatness_service_client::FlatnessServiceClient::new(channel.clone());
        let call = async {
            let mut s = c
                .stream_flatness(pb::StreamFlatnessRequest {
                    request: Some(req.clone()),
                    samples_per_chunk: None,
                })
                .await?
                .into_inner();
            while s.message().await?.is_some() {}
            Ok::<_, tonic::Status>(())
        };
        let r = tokio::time::timeout(Duration::from_millis(20), call).await;
        assert!(r.is_err() || r.unwrap().is_ok());
    }
    // Streams abandoned mid-session (dropped without a close).
    for _ in 0..8 {
        let mut c = server.control().await;
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        tx.send(pb::TrackControlRequest {
            message: Some(pb::track_control_request::Message::Start(
                pb::SessionStart {
                    trajectory: Some(line(1.0)),
                    ..Default::default()
                },
            )),
        })
        .await
        .unwrap();
        let mut s = c
            .track_control(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .unwrap()
            .into_inner();
        s.message().await.unwrap();
        drop((tx, s, c));
    }
    let t = Instant::now();
    let mut info = server.info().await;
    info.get_server_info(pb::GetServerInfoRequest {})
        .await
        .expect("the server still answers");
    assert!(t.elapsed() < Duration::from_secs(10));
}

#[tokio::test]
async fn overflowing_input_is_refused_instead_of_a_non_finite_answer() {
    let server = util::spawn_server().await;
    let mut c = server.flatness().await;
    let e = c
        .evaluate_flatness(pb::EvaluateFlatnessRequest {
            trajectory: Some(pb::Trajectory {
                segments: vec![pb::PolynomialSegment {
                    duration_s: 1.0,
                    x: vec![0.0, 1e308, 1e308],
                    y: vec![],
                    z: vec![],
                }],
            }),
            sampling: Some(pb::Sampling {
                rate_hz: 10.0,
                ..Default::default()
            }),
            ..Default::default()
        })
        .await
        .expect_err("an answer with NaN attitude and infinite bounds must not be OK");
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(
        e.message()
            .starts_with("the answer would carry a non-finite number at samples["),
        "{}",
        e.message()
    );
    assert!(e.message().len() < 200, "{}", e.message());
    // A plain request still answers OK, every number finite.
    let ok = c
        .evaluate_flatness(pb::EvaluateFlatnessRequest {
            trajectory: Some(line(2.0)),
            sampling: Some(pb::Sampling {
                rate_hz: 10.0,
                ..Default::default()
            }),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(ok.samples.len(), 21);
    assert_eq!(
        fwav::api::codec::non_finite(".fwav.v1.EvaluateFlatnessResponse", &ok.encode_to_vec()),
        None
    );
}
