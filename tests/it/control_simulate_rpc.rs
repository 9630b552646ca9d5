//! gRPC contract of SimulateFlight: answers equal the in-process closed
//! loop, the trace is decimated as asked, and bad requests are refused with
//! INVALID_ARGUMENT naming the field.

use crate::util;

use fwav::api::ServiceContext;
use fwav::api::pb;
use fwav::api::simulation::flight_from_pb;
use fwav::control::flight::closed_loop;

/// The authors' trajectory `rel` (under the shared data, see
/// `util::shared_data`).
fn trajectory(rel: &str) -> pb::Trajectory {
    util::read_pb_trajectory(rel)
}

fn request(file: &str) -> pb::SimulateFlightRequest {
    pb::SimulateFlightRequest {
        trajectory: Some(trajectory(file)),
        stabilise_duration_s: Some(0.5),
        hold_duration_s: Some(0.5),
        initial_velocity_m_per_s: Some(pb::Vector3 {
            x: 0.1,
            y: -0.05,
            z: 0.0,
        }),
        seed: 5,
        ..Default::default()
    }
}

#[tokio::test]
async fn simulate_flight_answers_like_the_core_and_meets_the_nominal_target() {
    let server = util::spawn_server().await;
    let mut client = server.simulation().await;
    let mut req = request("trajectories/case-b-wall.json");
    req.trace_rate_hz = 20.0;
    let answer = client.simulate_flight(req.clone()).await.unwrap();
    let wall: f64 = answer
        .metadata()
        .get("fwav-wall-time-s")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse().ok())
        .expect("fwav-wall-time-s header");
    let resp = answer.into_inner();
    assert_eq!(
        resp.status,
        pb::SimulationStatus::Completed as i32,
        "{}",
        resp.reason
    );
    assert!(resp.reason.is_empty());
    let rep = resp.report.unwrap();
    let pos = rep.position.unwrap();
    assert!(pos.rms_m <= 0.05, "{pos:?}");
    assert_eq!(rep.sample_count, 401);
    assert!((rep.duration_s - 4.0).abs() < 1e-9);
    // same numbers as the in-process closed loop
    let cfg = flight_from_pb(&req, &ServiceContext::default()).unwrap();
    let core = closed_loop(&cfg).unwrap();
    assert_eq!(pos.rms_m, core.stats.position.rms);
    assert_eq!(rep.along_track.unwrap().max_m, core.stats.along_track.max);
    // 5 s simulated at 20 Hz
    assert_eq!(resp.trace.len(), 100);
    assert!(
        resp.trace
            .iter()
            .any(|t| t.mode == pb::ControlMode::Tracking as i32)
    );
    assert!(
        resp.trace
            .iter()
            .all(|t| t.flap_frequency_hz >= 7.0 && t.flap_frequency_hz <= 15.0)
    );
    assert!(wall > 0.0);
    server.server.shutdown().await.expect("clean shutdown");
}

#[tokio::test]
async fn bad_requests_name_the_field() {
    let server = util::spawn_server().await;
    let mut client = server.simulation().await;
    let cases: Vec<(pb::SimulateFlightRequest, &str)> = vec![
        (
            pb::SimulateFlightRequest {
                trajectory: None,
                ..request("trajectories/line-0p4mps.json")
            },
            "trajectory",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.gains = Some(pb::ControllerGains {
                    position_gain_per_s: Some(pb::Vector3 {
                        x: -1.0,
                        y: 1.0,
                        z: 1.0,
                    }),
                    ..Default::default()
                });
                r
            },
            "gains.position_gain_per_s.x",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.gains = Some(pb::ControllerGains {
                    hysteresis_delta: Some(1.5),
                    ..Default::default()
                });
                r
            },
            "gains.hysteresis_delta",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.gains = Some(pb::ControllerGains {
                    hover_velocity_gain_per_s: Some(-2.0),
                    ..Default::default()
                });
                r
            },
            "gains.hover_velocity_gain_per_s",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.simulated_vehicle = Some(pb::VehicleParameters {
                    mass_kg: Some(0.0),
                    ..Default::default()
                });
                r
            },
            "simulated_vehicle.mass_kg",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.vehicle = Some(pb::VehicleParameters {
                    thrust_coefficient_n_per_hz2: Some(f64::NAN),
                    ..Default::default()
                });
                r
            },
            "vehicle.thrust_coefficient_n_per_hz2",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.rates = Some(pb::SimulationRates {
                    control_hz: Some(5000.0),
                    ..Default::default()
                });
                r
            },
            "rates.control_hz",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.disturbances = Some(pb::Disturbances {
                    parameter_mismatch: 0.95,
                    ..Default::default()
                });
                r
            },
            "disturbances.parameter_mismatch",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.disturbances = Some(pb::Disturbances {
                    gust_amplitude_m_per_s: -0.1,
                    ..Default::default()
                });
                r
            },
            "disturbances.gust_amplitude_m_per_s",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.hold_duration_s = Some(1e6);
                r
            },
            "trajectory",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.origin_policy = 42;
                r
            },
            "origin_policy",
        ),
        (
            {
                let mut r = request("trajectories/line-0p4mps.json");
                r.initial_position_m = Some(pb::Vector3 {
                    x: f64::INFINITY,
                    y: 0.0,
                    z: 1.0,
                });
                r
            },
            "initial_position_m.x",
        ),
    ];
    for (req, field) in cases {
        let err = client.simulate_flight(req).await.unwrap_err();
        assert_eq!(err.code(), tonic::Code::InvalidArgument, "{field}: {err:?}");
        let v = util::violations(&err);
        assert_eq!(v.first().map(|x| x.0.as_str()), Some(field), "{err:?}");
    }
    server.server.shutdown().await.expect("clean shutdown");
}

/// A trace that would not fit in one unary answer of the server's published
/// size is refused up front naming `trace_rate_hz`; one that fits is answered
/// within the limit (measured on the encoded answer).
#[tokio::test]
async fn traces_never_exceed_the_unary_limit() {
    use prost::Message;
    let mut config = fwav::server::ServerConfig::default();
    config.limits.max_unary_response_bytes =
        fwav::api::RESPONSE_HEADROOM_BYTES + 50 * fwav::api::simulation::trace_sample_max_bytes();
    let limit = config.limits.max_unary_response_bytes;
    let server = util::spawn_server_with(config).await;
    let mut client = server.simulation().await;
    // 5 s at 20 Hz = 100 samples > 50
    let mut req = request("trajectories/case-b-wall.json");
    req.trace_rate_hz = 20.0;
    let e = client.simulate_flight(req.clone()).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
    let v = util::violations(&e);
    assert_eq!(v.len(), 1, "{v:?}");
    assert_eq!(v[0].0, "trace_rate_hz");
    assert!(v[0].1.contains("max_unary_response_bytes"), "{}", v[0].1);
    assert!(v[0].1.contains("StreamSimulation"), "{}", v[0].1);
    // 5 s at 5 Hz = 25 samples: answered, within the limit
    req.trace_rate_hz = 5.0;
    let resp = client.simulate_flight(req).await.unwrap().into_inner();
    assert_eq!(resp.trace.len(), 25);
    assert!(resp.encoded_len() <= limit, "{}", resp.encoded_len());
    server.server.shutdown().await.unwrap();
}
