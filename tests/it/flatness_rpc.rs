//! EvaluateFlatness over gRPC: answers, and precise INVALID_ARGUMENT refusals.

use crate::util;
use util::{flatness_request as request, line_pb};

use fwav::api::pb;
use fwav::server::ServerConfig;
use fwav::vehicle::VehicleParams;

/// The authors' trajectory file `name` (under `trajectories/` of the shared data).
fn authors_trajectory(name: &str) -> pb::Trajectory {
    util::read_pb_trajectory(&format!("trajectories/{name}"))
}

async fn refused(
    client: &mut pb::flatness_service_client::FlatnessServiceClient<tonic::transport::Channel>,
    req: pb::EvaluateFlatnessRequest,
    field: &str,
) -> String {
    let e = client.evaluate_flatness(req).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
    let v = util::violations(&e);
    assert_eq!(v.len(), 1, "{v:?}");
    assert_eq!(v[0].0, field, "{e:?}");
    assert!(e.message().starts_with(field), "{}", e.message());
    v[0].1.clone()
}

#[tokio::test]
async fn answers_a_line_with_a_steady_trim() {
    let t = util::spawn_server().await;
    let mut c = t.flatness().await;
    let r = c
        .evaluate_flatness(request(line_pb(10.0), 10.0))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(r.samples.len(), 101);
    let p = VehicleParams::default();
    let drag = p.vertical_drag_n_s2_per_m2[0] * 0.16;
    let thrust = drag.hypot(p.mass_kg * p.gravity_m_per_s2);
    for (k, s) in r.samples.iter().enumerate() {
        assert!((s.time_s - k as f64 * 0.1).abs() < 1e-12);
        assert!((s.thrust_n - thrust).abs() < 1e-12);
        assert!((s.position_m.as_ref().unwrap().x - 0.4 * s.time_s).abs() < 1e-12);
        let g = s.reduced_attitude.as_ref().unwrap();
        assert!(g.x < 0.0 && g.y.abs() < 1e-15 && g.z > 0.99);
        let q = s.attitude.as_ref().unwrap();
        assert!(((q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z) - 1.0).abs() < 1e-14);
        assert!(!s.heading_held && s.heading_rad == 0.0);
    }
    let f = r.feasibility.unwrap();
    assert_eq!(r.status, pb::FlatnessStatus::Feasible as i32);
    assert!(r.reason.is_empty() && f.intervals.is_empty());
    assert!(
        (f.min_flap_frequency_hz - (thrust / p.thrust_coefficient_n_per_hz2).sqrt()).abs() < 1e-12
    );
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn case_c_shows_its_high_heading_rate() {
    let t = util::spawn_server().await;
    let mut c = t.flatness().await;
    let r = c
        .evaluate_flatness(request(authors_trajectory("case-c-waypoints.json"), 100.0))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(r.samples.len(), 1201);
    let f = r.feasibility.unwrap();
    // Sharp turns at the slow segment joints (t = 4 s, 8 s): the analytic
    // peak is ~9.8 rad/s; the paper's "about 7 rad/s" is exceeded for ~0.1 s.
    assert!(
        f.max_heading_rate_rad_per_s > 7.0 && f.max_heading_rate_rad_per_s < 11.0,
        "{f:?}"
    );
    let fast: Vec<f64> = r
        .samples
        .iter()
        .filter(|s| s.heading_rate_rad_per_s.abs() > 7.0)
        .map(|s| s.time_s)
        .collect();
    assert!(
        fast.iter()
            .all(|&t| (t - 4.0).abs() < 0.15 || (t - 8.0).abs() < 0.15),
        "{fast:?}"
    );
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn bad_requests_name_the_field() {
    let t = util::spawn_server().await;
    let mut c = t.flatness().await;

    let mut r = request(line_pb(10.0), 10.0);
    r.trajectory = None;
    refused(&mut c, r, "trajectory").await;

    refused(
        &mut c,
        request(pb::Trajectory { segments: vec![] }, 10.0),
        "trajectory.segments",
    )
    .await;

    let mut tr = line_pb(10.0);
    tr.segments[0].x[1] = f64::NAN;
    refused(&mut c, request(tr, 10.0), "trajectory.segments[0].x[1]").await;

    let mut tr = line_pb(10.0);
    tr.segments[0].z = vec![1.0, f64::INFINITY];
    refused(&mut c, request(tr, 10.0), "trajectory.segments[0].z[1]").await;

    refused(
        &mut c,
        request(line_pb(0.0), 10.0),
        "trajectory.segments[0].duration_s",
    )
    .await;

    let mut r = request(line_pb(10.0), 10.0);
    r.sampling = None;
    refused(&mut c, r, "sampling").await;

    refused(&mut c, request(line_pb(10.0), 0.0), "sampling.rate_hz").await;
    refused(&mut c, request(line_pb(10.0), -5.0), "sampling.rate_hz").await;
    refused(&mut c, request(line_pb(10.0), f64::NAN), "sampling.rate_hz").await;

    // 10 s at 1 MHz = 10^7 + 1 samples > the unary limit (about 10^4;
    // StreamFlatness: 10^5, tests/it/streaming.rs)
    let msg = refused(&mut c, request(line_pb(10.0), 1e6), "sampling.rate_hz").await;
    assert!(
        msg.contains("10000001") && msg.contains("max_unary_response_bytes"),
        "{msg}"
    );

    let mut r = request(line_pb(10.0), 10.0);
    r.sampling.as_mut().unwrap().end_s = Some(11.0);
    refused(&mut c, r, "sampling.end_s").await;

    let mut r = request(line_pb(10.0), 10.0);
    r.sampling.as_mut().unwrap().start_s = Some(f64::NAN);
    refused(&mut c, r, "sampling.start_s").await;

    let mut r = request(line_pb(10.0), 10.0);
    r.vehicle = Some(pb::VehicleParameters {
        mass_kg: Some(-1.0),
        ..Default::default()
    });
    refused(&mut c, r, "vehicle.mass_kg").await;

    let mut r = request(line_pb(10.0), 10.0);
    r.heading_hold_speed_m_per_s = Some(-1.0);
    refused(&mut c, r, "heading_hold_speed_m_per_s").await;

    let mut r = request(line_pb(10.0), 10.0);
    r.initial_heading_rad = Some(f64::INFINITY);
    refused(&mut c, r, "initial_heading_rad").await;

    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn the_published_limits_are_the_enforced_ones() {
    let mut config = ServerConfig::default();
    config.limits.max_flatness_samples = 101;
    config.limits.max_segments = 2;
    let t = util::spawn_server_with(config).await;
    let mut c = t.flatness().await;
    // exactly at the limit: answered
    let r = c
        .evaluate_flatness(request(line_pb(10.0), 10.0))
        .await
        .unwrap();
    assert_eq!(r.into_inner().samples.len(), 101);
    // one over: refused before any work
    let msg = refused(&mut c, request(line_pb(10.01), 10.0), "sampling.rate_hz").await;
    assert!(msg.contains("102") && msg.contains("101"), "{msg}");
    // a window within the limit on the longer trajectory is fine
    let mut r = request(line_pb(100.0), 10.0);
    r.sampling.as_mut().unwrap().start_s = Some(50.0);
    r.sampling.as_mut().unwrap().end_s = Some(60.0);
    let ans = c.evaluate_flatness(r).await.unwrap().into_inner();
    assert_eq!(ans.samples.len(), 101);
    assert!((ans.samples[0].time_s - 50.0).abs() < 1e-12);
    // segments over the limit
    let mut tr = line_pb(1.0);
    tr.segments = vec![tr.segments[0].clone(); 3];
    refused(&mut c, request(tr, 1.0), "trajectory.segments").await;
    t.server.shutdown().await.unwrap();
}

/// The defaults are consistent: unary answers are bounded by the 4 MiB
/// unary limit (below the sample limit), streams by the sample limit, and
/// the largest unary answer fits in one message of the published size.
#[test]
fn default_sample_limits_fit_their_messages() {
    use fwav::api::Answer;
    use fwav::api::flatness::{max_samples, sample_max_bytes};
    let l = fwav::api::ServerLimits::default();
    assert_eq!(l.max_unary_response_bytes, 4 << 20);
    let (unary, name) = max_samples(&l, Answer::Unary);
    assert_eq!(name, "max_unary_response_bytes");
    assert!(unary < l.max_flatness_samples && unary > 8_000, "{unary}");
    assert!(
        unary * sample_max_bytes() + fwav::api::RESPONSE_HEADROOM_BYTES
            <= l.max_unary_response_bytes
    );
    assert_eq!(
        max_samples(&l, Answer::Stream),
        (l.max_flatness_samples, "max_flatness_samples")
    );
}

/// A server refuses, up front and naming the field and the limit, a
/// sampling whose unary answer would not fit in max_unary_response_bytes,
/// and answers the largest one that does within the limit (measured on the
/// encoded answer), readable by a stock client (4 MiB receive limit).
#[tokio::test]
async fn answers_never_exceed_the_unary_limit() {
    use prost::Message;
    let config = ServerConfig::default();
    let t = util::spawn_server_with(config.clone()).await;
    // tonic's stock client: 4 MiB decoding limit
    let mut c = t.flatness().await;
    let (limit, name) = fwav::api::flatness::max_samples(&config.limits, fwav::api::Answer::Unary);
    assert_eq!(name, "max_unary_response_bytes");
    // `limit` samples at 1 Hz: t = 0..=limit-1 s, answered and within 4 MiB
    let ans = c
        .evaluate_flatness(request(line_pb((limit - 1) as f64), 1.0))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(ans.samples.len(), limit);
    assert!(ans.encoded_len() <= 4 << 20, "{}", ans.encoded_len());
    // one more: refused before any work, naming the limit that binds
    let msg = refused(
        &mut c,
        request(line_pb(limit as f64), 1.0),
        "sampling.rate_hz",
    )
    .await;
    assert!(msg.contains("max_unary_response_bytes"), "{msg}");
    assert!(msg.contains("StreamFlatness"), "{msg}");
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn request_vehicle_fields_override_the_defaults() {
    let t = util::spawn_server().await;
    let mut c = t.flatness().await;
    let hover = pb::Trajectory {
        segments: vec![pb::PolynomialSegment {
            duration_s: 1.0,
            x: vec![0.0],
            y: vec![0.0],
            z: vec![1.0],
        }],
    };
    let mut r = request(hover, 1.0);
    r.vehicle = Some(pb::VehicleParameters {
        mass_kg: Some(0.058),
        ..Default::default()
    });
    r.initial_heading_rad = Some(1.0);
    let ans = c.evaluate_flatness(r).await.unwrap().into_inner();
    let p = VehicleParams::default();
    for s in &ans.samples {
        assert!((s.thrust_n - 0.058 * p.gravity_m_per_s2).abs() < 1e-14);
        assert!(s.heading_held && s.heading_rad == 1.0);
    }
    t.server.shutdown().await.unwrap();
}
