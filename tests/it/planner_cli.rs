//! `fwav plan --request req.json --plot plan.svg` end to end.

use crate::planner_check;
use crate::util;

use std::process::Command;

#[test]
fn plan_prints_json_and_draws_svg() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("plan.svg");
    let req = util::root().join("examples/case-b-wall.json");
    let out = Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(["plan", "--request"])
        .arg(&req)
        .arg("--plot")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let resp: fwav::api::pb::PlanTrajectoryResponse = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(resp.status, fwav::api::pb::PlanStatus::Ok as i32);
    let tr = fwav::api::convert::trajectory_from_pb(resp.trajectory.as_ref().unwrap()).unwrap();
    let wire: fwav::api::pb::PlanTrajectoryRequest =
        serde_json::from_str(&std::fs::read_to_string(&req).unwrap()).unwrap();
    let core = fwav::api::convert::planning::request_from_pb(&wire).unwrap();
    let d = planner_check::assert_keeps_everything(&tr, &core);
    let claimed = planner_check::Claimed::of_pb(resp.report.as_ref().unwrap());
    planner_check::assert_sound(&claimed, &d, &tr, &core);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"));
    for caption in ["top view", "side view", "speed", "heading rate"] {
        assert!(text.contains(caption), "{caption}");
    }
    // two obstacle outlines in each of the two views
    assert!(text.matches("<polygon").count() >= 4);
    // bad input: a precise error naming the field, non-zero exit
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"start": {"position_m": {"x": 0}}, "goal": {"position_m": {"x": 1}}, "segment_durations_s": [-1]}"#).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(["plan", "--request"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("segment_durations_s[0]"));
}

/// A failing command reports its error in the log format asked for: a plain
/// `error:` line, or one JSON record a log collector can parse; a bad log
/// filter is refused naming the flag.
#[test]
fn the_final_error_follows_the_log_format() {
    let missing = "/nonexistent/fwav-request.json";
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_fwav"))
            .args(args)
            .env_remove("FWAV_LOG")
            .env_remove("FWAV_LOG_FORMAT")
            .output()
            .unwrap()
    };
    let out = run(&["plan", "--request", missing]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.starts_with("error: ") && err.contains(missing), "{err}");

    let out = run(&["--log-format", "json", "plan", "--request", missing]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let last = err.lines().last().unwrap_or_default();
    let rec: serde_json::Value =
        serde_json::from_str(last).unwrap_or_else(|e| panic!("{e}: {err}"));
    assert_eq!(rec["level"], "ERROR", "{rec}");
    assert!(
        rec["fields"]["error"].as_str().unwrap().contains(missing),
        "{rec}"
    );

    let out = run(&["--log-filter", "fwav=nonsense[", "info"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--log-filter"), "{err}");
}
