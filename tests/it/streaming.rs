//! StreamFlatness and StreamSimulation over gRPC: chunks in order with the
//! right first_index, the summary last, the same samples and summary as the
//! unary answer, the per-message limit, the unary limit they lift, refusals
//! naming the field, and cancellation freeing the work slot.

use crate::util;
use util::{flatness_request as flatness, line_pb};

use std::time::{Duration, Instant};

use fwav::api::pb;
use fwav::api::work::WorkLimits;
use fwav::server::ServerConfig;
use prost::Message;
use tonic::Code;

fn stream_req(r: pb::EvaluateFlatnessRequest, per_chunk: Option<u32>) -> pb::StreamFlatnessRequest {
    pb::StreamFlatnessRequest {
        request: Some(r),
        samples_per_chunk: per_chunk,
    }
}

fn flight(file: &str, trace_rate_hz: f64) -> pb::SimulateFlightRequest {
    pb::SimulateFlightRequest {
        trajectory: Some(util::read_pb_trajectory(file)),
        stabilise_duration_s: Some(0.5),
        hold_duration_s: Some(0.5),
        seed: 7,
        disturbances: Some(pb::Disturbances {
            gust_amplitude_m_per_s: 0.2,
            position_noise_m: 0.001,
            ..Default::default()
        }),
        trace_rate_hz,
        ..Default::default()
    }
}

type FlatnessClient = pb::flatness_service_client::FlatnessServiceClient<tonic::transport::Channel>;
type SimClient = pb::simulation_service_client::SimulationServiceClient<tonic::transport::Channel>;

/// Every message of a StreamFlatness: the chunks (checked in order and
/// within `max_bytes`) and the summary, last.
async fn collect_flatness(
    c: &mut FlatnessClient,
    req: pb::StreamFlatnessRequest,
    max_bytes: usize,
) -> Result<(Vec<pb::FlatnessChunk>, pb::FlatnessSummary), tonic::Status> {
    use pb::stream_flatness_response::Message as M;
    let mut s = c.stream_flatness(req).await?.into_inner();
    let mut chunks: Vec<pb::FlatnessChunk> = Vec::new();
    let mut summary = None;
    while let Some(m) = s.message().await? {
        assert!(summary.is_none(), "a message after the summary");
        assert!(m.encoded_len() <= max_bytes, "{} bytes", m.encoded_len());
        match m.message.expect("a message") {
            M::Chunk(ch) => {
                let next: u64 = chunks.iter().map(|c| c.samples.len() as u64).sum();
                assert_eq!(ch.first_index, next);
                assert!(!ch.samples.is_empty());
                chunks.push(ch);
            }
            M::Summary(sm) => summary = Some(sm),
        }
    }
    Ok((chunks, summary.expect("the summary, last")))
}

fn info_of(s: &tonic::Status) -> (String, std::collections::HashMap<String, String>) {
    let (reason, domain, meta) = fwav::api::status::error_info(s).expect("ErrorInfo");
    assert_eq!(domain, "fwav.v1");
    (reason, meta)
}

#[tokio::test]
async fn stream_flatness_chunks_and_summary_equal_the_unary_answer() {
    let t = util::spawn_server().await;
    let mut c = t.flatness().await;
    for file in [
        "trajectories/case-c-waypoints.json",
        "trajectories/case-a-ball.json",
    ] {
        let req = flatness(util::read_pb_trajectory(file), 100.0);
        let unary = c.evaluate_flatness(req.clone()).await.unwrap().into_inner();
        let (chunks, summary) = collect_flatness(&mut c, stream_req(req, Some(70)), 1 << 20)
            .await
            .unwrap();
        let n = unary.samples.len();
        assert!(n > 200, "{n}");
        assert_eq!(chunks.len(), n.div_ceil(70), "{file}");
        assert!(
            chunks[..chunks.len() - 1]
                .iter()
                .all(|c| c.samples.len() == 70)
        );
        let streamed: Vec<pb::FlatnessSample> =
            chunks.into_iter().flat_map(|c| c.samples).collect();
        assert_eq!(streamed, unary.samples, "{file}");
        assert_eq!(summary.status, unary.status, "{file}");
        assert_eq!(summary.reason, unary.reason, "{file}");
        assert_eq!(summary.feasibility, unary.feasibility, "{file}");
        assert_eq!(summary.sample_count, n as u64);
    }
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn twenty_thousand_samples_are_refused_unary_and_streamed() {
    let t = util::spawn_server().await;
    // a stock client: gRPC's 4 MiB receive limit
    let mut c = t.flatness().await;
    // 0..=199.99 s at 100 Hz: 20 000 samples
    let req = flatness(line_pb(199.99), 100.0);
    let e = c.evaluate_flatness(req.clone()).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
    let v = util::violations(&e);
    assert_eq!(v[0].0, "sampling.rate_hz");
    assert!(v[0].1.contains("20000 samples"), "{}", v[0].1);
    assert!(v[0].1.contains("StreamFlatness"), "{}", v[0].1);
    let (reason, meta) = info_of(&e);
    assert_eq!(reason, "LIMIT_EXCEEDED");
    assert_eq!(meta["limit"], "max_unary_response_bytes");
    let limits = fwav::api::ServerLimits::default();
    let per = limits.items_per_chunk(fwav::api::flatness::sample_max_bytes());
    let (chunks, summary) = collect_flatness(
        &mut c,
        stream_req(req, None),
        limits.max_stream_message_bytes,
    )
    .await
    .unwrap();
    assert_eq!(summary.sample_count, 20_000);
    assert_eq!(chunks.len(), 20_000usize.div_ceil(per));
    assert_eq!(
        chunks[0].samples.len(),
        per,
        "the default is the most that fit"
    );
    assert_eq!(summary.status, pb::FlatnessStatus::Feasible as i32);
    let last = chunks.last().unwrap().samples.last().unwrap();
    assert!((last.time_s - 199.99).abs() < 1e-9, "{}", last.time_s);
    // an over-large samples_per_chunk is bounded by the message limit
    let (chunks, _) = collect_flatness(
        &mut c,
        stream_req(flatness(line_pb(199.99), 100.0), Some(u32::MAX)),
        limits.max_stream_message_bytes,
    )
    .await
    .unwrap();
    assert_eq!(chunks[0].samples.len(), per);
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn stream_flatness_refusals_name_the_field() {
    let mut config = ServerConfig::default();
    config.limits.max_flatness_samples = 1000;
    let t = util::spawn_server_with(config).await;
    let mut c = t.flatness().await;
    let refused = |r: Result<(Vec<pb::FlatnessChunk>, pb::FlatnessSummary), tonic::Status>,
                   field: &str,
                   reason: &str| {
        let e = r.unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
        assert_eq!(util::violations(&e)[0].0, field, "{e:?}");
        assert_eq!(info_of(&e).0, reason, "{e:?}");
        e
    };
    refused(
        collect_flatness(
            &mut c,
            stream_req(flatness(line_pb(1.0), 10.0), Some(0)),
            1 << 20,
        )
        .await,
        "samples_per_chunk",
        "INVALID_FIELD",
    );
    refused(
        collect_flatness(
            &mut c,
            pb::StreamFlatnessRequest {
                request: None,
                samples_per_chunk: None,
            },
            1 << 20,
        )
        .await,
        "request",
        "INVALID_FIELD",
    );
    // at the sample limit: streamed; one over: refused naming the limit
    let (_, s) = collect_flatness(
        &mut c,
        stream_req(flatness(line_pb(99.9), 10.0), None),
        1 << 20,
    )
    .await
    .unwrap();
    assert_eq!(s.sample_count, 1000);
    let e = refused(
        collect_flatness(
            &mut c,
            stream_req(flatness(line_pb(100.0), 10.0), None),
            1 << 20,
        )
        .await,
        "request.sampling.rate_hz",
        "LIMIT_EXCEEDED",
    );
    assert_eq!(info_of(&e).1["limit"], "max_flatness_samples");
    assert!(
        e.message().starts_with("request.sampling.rate_hz: "),
        "{e:?}"
    );
    let mut bad = flatness(line_pb(1.0), 10.0);
    bad.trajectory.as_mut().unwrap().segments[0].duration_s = -1.0;
    refused(
        collect_flatness(&mut c, stream_req(bad, None), 1 << 20).await,
        "request.trajectory.segments[0].duration_s",
        "INVALID_FIELD",
    );
    t.server.shutdown().await.unwrap();
}

/// A small configured message limit: every message of both streams fits,
/// and the default chunk is the most that fit.
#[tokio::test]
async fn every_stream_message_fits_the_configured_limit() {
    let mut config = ServerConfig::default();
    config.limits.max_stream_message_bytes = 10_000;
    let t = util::spawn_server_with(config.clone()).await;
    let mut c = t.flatness().await;
    let per = config
        .limits
        .items_per_chunk(fwav::api::flatness::sample_max_bytes());
    assert!(per > 5 && per < 30, "{per}");
    let (chunks, s) = collect_flatness(
        &mut c,
        stream_req(flatness(line_pb(10.0), 10.0), None),
        10_000,
    )
    .await
    .unwrap();
    assert_eq!(s.sample_count, 101);
    assert_eq!(chunks[0].samples.len(), per);
    let mut sim = t.simulation().await;
    let (chunks, summary, _) = collect_sim(
        &mut sim,
        pb::StreamSimulationRequest {
            request: Some(flight("trajectories/case-b-wall.json", 50.0)),
            samples_per_chunk: None,
        },
        10_000,
    )
    .await
    .unwrap();
    let per = config
        .limits
        .items_per_chunk(fwav::api::simulation::trace_sample_max_bytes());
    assert_eq!(chunks[0].samples.len(), per);
    assert!(summary.sample_count > 100);
    t.server.shutdown().await.unwrap();
}

/// Every message of a StreamSimulation: the chunks, the summary, the
/// trailers.
async fn collect_sim(
    c: &mut SimClient,
    req: pb::StreamSimulationRequest,
    max_bytes: usize,
) -> Result<
    (
        Vec<pb::TraceChunk>,
        pb::SimulationSummary,
        tonic::metadata::MetadataMap,
    ),
    tonic::Status,
> {
    use pb::stream_simulation_response::Message as M;
    let mut s = c.stream_simulation(req).await?.into_inner();
    let mut chunks: Vec<pb::TraceChunk> = Vec::new();
    let mut summary = None;
    while let Some(m) = s.message().await? {
        assert!(summary.is_none(), "a message after the summary");
        assert!(m.encoded_len() <= max_bytes, "{} bytes", m.encoded_len());
        match m.message.expect("a message") {
            M::Chunk(ch) => {
                let next: u64 = chunks.iter().map(|c| c.samples.len() as u64).sum();
                assert_eq!(ch.first_index, next);
                chunks.push(ch);
            }
            M::Summary(sm) => summary = Some(sm),
        }
    }
    let trailers = s.trailers().await?.unwrap_or_default();
    Ok((chunks, summary.expect("the summary, last"), trailers))
}

#[tokio::test]
async fn stream_simulation_equals_the_unary_answer_with_the_wall_time_trailer() {
    let t = util::spawn_server().await;
    let mut c = t.simulation().await;
    let req = flight("trajectories/case-b-wall.json", 20.0);
    let unary = c.simulate_flight(req.clone()).await.unwrap().into_inner();
    let (chunks, summary, trailers) = collect_sim(
        &mut c,
        pb::StreamSimulationRequest {
            request: Some(req),
            samples_per_chunk: Some(7),
        },
        1 << 20,
    )
    .await
    .unwrap();
    assert!(chunks.iter().all(|c| c.samples.len() <= 7));
    let trace: Vec<pb::TraceSample> = chunks.into_iter().flat_map(|c| c.samples).collect();
    assert!(trace.len() > 50, "{}", trace.len());
    assert_eq!(trace, unary.trace);
    assert_eq!(summary.status, unary.status);
    assert_eq!(summary.reason, unary.reason);
    assert_eq!(summary.report, unary.report);
    assert_eq!(summary.stopped_at_s, unary.stopped_at_s);
    assert_eq!(summary.sample_count, trace.len() as u64);
    let wall: f64 = trailers
        .get(fwav::api::simulation::WALL_TIME_HEADER)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse().ok())
        .expect("fwav-wall-time-s trailer");
    assert!(wall > 0.0 && wall < 60.0, "{wall}");
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn stream_simulation_needs_a_trace_and_lifts_the_unary_limit() {
    let mut config = ServerConfig::default();
    config.limits.max_unary_response_bytes =
        fwav::api::RESPONSE_HEADROOM_BYTES + 50 * fwav::api::simulation::trace_sample_max_bytes();
    config.limits.max_trace_samples = 200;
    let t = util::spawn_server_with(config).await;
    let mut c = t.simulation().await;
    let stream = |r: pb::SimulateFlightRequest| pb::StreamSimulationRequest {
        request: Some(r),
        samples_per_chunk: None,
    };
    let e = collect_sim(
        &mut c,
        stream(flight("trajectories/case-b-wall.json", 0.0)),
        1 << 20,
    )
    .await
    .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&e)[0].0, "request.trace_rate_hz");
    // 5 s at 20 Hz: over the unary limit, within the stream's
    let req = flight("trajectories/case-b-wall.json", 20.0);
    let e = c.simulate_flight(req.clone()).await.unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "trace_rate_hz");
    assert_eq!(info_of(&e).1["limit"], "max_unary_response_bytes");
    let (_, summary, _) = collect_sim(&mut c, stream(req), 1 << 20).await.unwrap();
    assert!(summary.sample_count > 50 && summary.sample_count <= 200);
    // over max_trace_samples: refused naming it
    let e = collect_sim(
        &mut c,
        stream(flight("trajectories/case-b-wall.json", 100.0)),
        1 << 20,
    )
    .await
    .unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "request.trace_rate_hz");
    let (reason, meta) = info_of(&e);
    assert_eq!(reason, "LIMIT_EXCEEDED");
    assert_eq!(meta["limit"], "max_trace_samples");
    t.server.shutdown().await.unwrap();
}

/// One slot, no queue: a long StreamSimulation holds the slot; when its
/// client goes away the simulation is cancelled and the slot frees at once.
#[tokio::test]
async fn a_dropped_stream_cancels_its_work_and_frees_the_slot() {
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
    let quick = flatness(line_pb(1.0), 10.0);
    f.evaluate_flatness(quick.clone()).await.unwrap();
    let mut sim = t.simulation().await;
    let mut long = flight("trajectories/case-b-wall.json", 10.0);
    long.hold_duration_s = Some(590.0);
    let slow = tokio::spawn(async move {
        let mut s = sim
            .stream_simulation(pb::StreamSimulationRequest {
                request: Some(long),
                samples_per_chunk: None,
            })
            .await?
            .into_inner();
        while s.message().await?.is_some() {}
        Ok::<_, tonic::Status>(())
    });
    // Wait until the stream holds the one slot (on a loaded machine its
    // start can take longer than any fixed sleep): quick calls succeed
    // until then, and are refused after.
    let waiting = Instant::now();
    let busy = loop {
        match f.evaluate_flatness(quick.clone()).await {
            Ok(_) => {
                assert!(
                    waiting.elapsed() < Duration::from_secs(20),
                    "the stream never took the slot"
                );
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            Err(e) => break e,
        }
    };
    assert_eq!(busy.code(), Code::ResourceExhausted, "{busy:?}");
    assert_eq!(info_of(&busy).0, "WORK_QUEUE_FULL");
    slow.abort();
    let dropped = Instant::now();
    let freed = loop {
        match f.evaluate_flatness(quick.clone()).await {
            Ok(_) => break dropped.elapsed(),
            Err(e) => {
                assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
                assert!(
                    dropped.elapsed() < Duration::from_secs(3),
                    "slot never freed"
                );
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
        }
    };
    println!("dropped stream: slot free again after {freed:?}");
    assert!(freed < Duration::from_millis(1000), "{freed:?}");
    t.server.shutdown().await.unwrap();
}

/// A reader that stops reading holds the producer back (bounded channel),
/// and one that goes away mid-stream ends it; the server keeps answering.
#[tokio::test]
async fn a_reader_gone_mid_stream_leaves_the_server_answering() {
    let t = util::spawn_server().await;
    let mut c = t.flatness().await;
    for _ in 0..4 {
        let mut s = c
            .stream_flatness(stream_req(flatness(line_pb(999.0), 100.0), Some(1)))
            .await
            .unwrap()
            .into_inner();
        let first = s.message().await.unwrap().unwrap();
        assert!(matches!(
            first.message,
            Some(pb::stream_flatness_response::Message::Chunk(_))
        ));
        drop(s);
    }
    let (_, s) = collect_flatness(
        &mut c,
        stream_req(flatness(line_pb(1.0), 10.0), None),
        1 << 20,
    )
    .await
    .unwrap();
    assert_eq!(s.sample_count, 11);
    t.server.shutdown().await.unwrap();
}
