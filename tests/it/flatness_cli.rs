//! `fwav flatness` end to end: JSON, CSV, summary, plot, and refusals.

use std::process::Command;

use fwav::api::pb;

const LINE: &str = r#"{"segments": [{"duration_s": 2.0, "x": [0.0, 0.4], "y": [], "z": [1.0]}]}"#;

fn fwav(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(args)
        .output()
        .expect("run fwav")
}

#[test]
fn prints_json_csv_summary_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("line.json");
    std::fs::write(&traj, LINE).unwrap();
    let traj = traj.to_str().unwrap();

    let out = fwav(&["flatness", "--trajectory", traj, "--rate", "10"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: pb::EvaluateFlatnessResponse = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r.samples.len(), 21);
    assert_eq!(r.status, pb::FlatnessStatus::Feasible as i32);
    assert!(r.feasibility.unwrap().intervals.is_empty());

    let svg = dir.path().join("inputs.svg");
    let out = fwav(&[
        "flatness",
        "--trajectory",
        traj,
        "--rate",
        "100",
        "--format",
        "csv",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header, fwav::cli::flatness::CSV_HEADER);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 201);
    let last: Vec<f64> = rows[200].split(',').map(|x| x.parse().unwrap()).collect();
    assert_eq!(last.len(), header.len());
    assert_eq!(last[0], 2.0);
    assert!((last[1] - 0.8).abs() < 1e-12);
    // the summary goes to stderr in CSV mode
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("\"status\": \"FLATNESS_STATUS_FEASIBLE\"")
    );
    let plot = std::fs::read_to_string(&svg).unwrap();
    for title in [
        "flapping frequency (Hz)",
        "rudder (rad)",
        "elevator (rad)",
        "heading rate (rad/s)",
    ] {
        assert!(plot.contains(title), "plot lacks {title}");
    }

    let out = fwav(&[
        "flatness",
        "--trajectory",
        traj,
        "--rate",
        "10",
        "--format",
        "summary",
    ]);
    assert!(out.status.success());
    let s: pb::FlatnessSummary = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s.status, pb::FlatnessStatus::Feasible as i32);
    assert_eq!(s.sample_count, 21);
    assert!(s.feasibility.unwrap().min_flap_frequency_hz > 10.0);
}

#[test]
fn refuses_bad_input_with_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("line.json");
    std::fs::write(&traj, LINE).unwrap();
    let out = fwav(&[
        "flatness",
        "--trajectory",
        traj.to_str().unwrap(),
        "--rate",
        "0",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("sampling.rate_hz"));

    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"segments": [{"duration_s": -1.0, "x": [0.0]}]}"#).unwrap();
    let out = fwav(&["flatness", "--trajectory", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("trajectory.segments[0].duration_s"));
}
