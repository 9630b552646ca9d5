//! EvaluateTracking through the gRPC server and `fwav evaluate` as a
//! process, cross-checked against the core on the real flight logs.

use crate::util;

use std::path::PathBuf;

use fwav::api::pb;
use fwav::metrics::{self, EvaluationOptions, Origin, flight_log};
use fwav::server::ServerConfig;
use tonic::Code;

fn data(rel: &str) -> PathBuf {
    util::shared_data(rel)
}

const LOG: &str = "flights/line-2023-10-02-0659.csv";
const TRAJ: &str = "trajectories/line-0p4mps.json";

fn request() -> pb::EvaluateTrackingRequest {
    let traj: pb::Trajectory =
        serde_json::from_str(&std::fs::read_to_string(data(TRAJ)).unwrap()).unwrap();
    let rows = flight_log::load_csv(data(LOG)).unwrap();
    pb::EvaluateTrackingRequest {
        trajectory: Some(traj),
        samples: rows
            .iter()
            .map(|r| pb::RecordedSample {
                time_s: r.t_s,
                position_m: Some(pb::Vector3 {
                    x: r.x_m,
                    y: r.y_m,
                    z: r.z_m,
                }),
            })
            .collect(),
        start_s: Some(3.0),
        end_s: Some(7.0),
        origin_policy: pb::OriginPolicy::CurrentPosition as i32,
        ..Default::default()
    }
}

fn core_report() -> metrics::TrackingReport {
    let traj: pb::Trajectory =
        serde_json::from_str(&std::fs::read_to_string(data(TRAJ)).unwrap()).unwrap();
    let traj = fwav::api::convert::trajectory_from_pb(&traj).unwrap();
    let rows = flight_log::load_csv(data(LOG)).unwrap();
    let opts = EvaluationOptions {
        start_s: Some(3.0),
        end_s: Some(7.0),
        origin: Origin::FirstSample,
        ..Default::default()
    };
    metrics::evaluate_recorded(&traj, &flight_log::position_samples(&rows), &opts).unwrap()
}

fn assert_same(r: &pb::TrackingReport, c: &metrics::TrackingReport) {
    let pairs = [
        (r.along_track.unwrap(), c.along_track),
        (r.cross_track.unwrap(), c.cross_track),
        (r.altitude.unwrap(), c.altitude),
        (r.position.unwrap(), c.position),
    ];
    for (w, k) in pairs {
        assert!(
            (w.max_m - k.max).abs() < 1e-12 && (w.rms_m - k.rms).abs() < 1e-12,
            "{w:?} vs {k:?}"
        );
    }
    assert_eq!(u64::from(r.sample_count), c.sample_count);
}

#[tokio::test]
async fn rpc_equals_the_core_and_validates_fields() {
    let server = util::spawn_server().await;
    let mut client = server.evaluation().await;
    let r = client
        .evaluate_tracking(request())
        .await
        .unwrap()
        .into_inner()
        .report
        .unwrap();
    let core = core_report();
    assert_same(&r, &core);
    assert!(
        r.along_track.unwrap().rms_m > 0.1,
        "a real flight has real errors"
    );
    assert!((r.duration_s - 4.0).abs() < 0.05, "{}", r.duration_s);

    // Dropping duplicates changes the count, not the physics much.
    let mut req = request();
    req.drop_duplicate_times = true;
    let d = client
        .evaluate_tracking(req)
        .await
        .unwrap()
        .into_inner()
        .report
        .unwrap();
    assert!(d.sample_count < r.sample_count);

    // Absolute origin: the error is dominated by the flight's start position.
    let mut req = request();
    req.origin_policy = pb::OriginPolicy::Absolute as i32;
    let a = client
        .evaluate_tracking(req)
        .await
        .unwrap()
        .into_inner()
        .report
        .unwrap();
    assert!(a.position.unwrap().rms_m > r.position.unwrap().rms_m);

    let bad = |mutate: fn(&mut pb::EvaluateTrackingRequest)| {
        let mut req = request();
        mutate(&mut req);
        req
    };
    let cases: Vec<(pb::EvaluateTrackingRequest, &str)> = vec![
        (bad(|r| r.trajectory = None), "trajectory"),
        (bad(|r| r.samples[5].time_s = f64::NAN), "samples[5].time_s"),
        (
            bad(|r| r.samples[7].position_m = None),
            "samples[7].position_m",
        ),
        (bad(|r| r.samples[9].time_s = -1.0), "samples[9].time_s"),
        (
            bad(|r| {
                r.start_s = Some(1e6);
                r.end_s = None;
            }),
            "start_s",
        ),
        (bad(|r| r.end_s = Some(1.0)), "end_s"),
        (
            bad(|r| r.origin_policy = pb::OriginPolicy::Fixed as i32),
            "origin_m",
        ),
        (bad(|r| r.origin_policy = 42), "origin_policy"),
        (bad(|r| r.samples.clear()), "samples"),
    ];
    for (req, field) in cases {
        let e = client.evaluate_tracking(req).await.unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{field}: {e:?}");
        assert_eq!(util::violations(&e)[0].0, field, "{e:?}");
    }
}

#[tokio::test]
async fn sample_limit_is_enforced_before_work() {
    let mut config = ServerConfig::default();
    config.limits.max_recorded_samples = 1000;
    let server = util::spawn_server_with(config).await;
    let mut client = server.evaluation().await;
    let e = client.evaluate_tracking(request()).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&e)[0].0, "samples");
}

#[test]
fn cli_prints_the_same_report_as_json() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(["evaluate", "--trajectory"])
        .arg(data(TRAJ))
        .arg("--log")
        .arg(data(LOG))
        .args(["--from", "3", "--to", "7", "--origin", "first-sample"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let resp: pb::EvaluateTrackingResponse = serde_json::from_slice(&out.stdout).unwrap();
    assert_same(&resp.report.unwrap(), &core_report());

    // A missing log names the path and fails.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(["evaluate", "--trajectory"])
        .arg(data(TRAJ))
        .args(["--log", "/nonexistent/flight.csv"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/flight.csv"));
    // --origin fixed needs --origin-m.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(["evaluate", "--trajectory"])
        .arg(data(TRAJ))
        .arg("--log")
        .arg(data(LOG))
        .args(["--origin", "fixed"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--origin-m"));
}
