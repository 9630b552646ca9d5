//! The figures the README quotes come from the commands it shows: this test
//! runs them (through the built binary, as a user would) and checks that
//! the README states what they print, rounded as quoted.

use crate::util;

use std::process::Command;

use fwav::api::pb;

fn fwav(args: &[&str]) -> Vec<u8> {
    let out = Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(args)
        .env("FWAV_LOG", "warn")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "fwav {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

fn readme() -> String {
    std::fs::read_to_string(util::root().join("README.md")).unwrap()
}

#[test]
fn the_case_c_figures_are_what_the_commands_print() {
    let root = util::root();
    let request = root.join("examples/case-c-heading-limited.json");
    let plan_json = fwav(&["plan", "--request", request.to_str().unwrap()]);
    let plan: pb::PlanTrajectoryResponse = serde_json::from_slice(&plan_json).unwrap();
    assert_eq!(plan.status(), pb::PlanStatus::Ok);
    let rate = plan.report.as_ref().unwrap().max_heading_rate_rad_per_s;

    let dir = tempfile::tempdir().unwrap();
    let plan_file = dir.path().join("plan.json");
    std::fs::write(&plan_file, &plan_json).unwrap();
    let rms = |trajectory: &str| {
        let r: pb::SimulateFlightResponse =
            serde_json::from_slice(&fwav(&["simulate", "--trajectory", trajectory])).unwrap();
        assert_eq!(r.status(), pb::SimulationStatus::Completed, "{}", r.reason);
        r.report.unwrap().position.unwrap().rms_m
    };
    let planned = rms(plan_file.to_str().unwrap());
    let authors = rms(util::shared_data("trajectories/case-c-waypoints.json")
        .to_str()
        .unwrap());

    let text = readme();
    for quoted in [
        format!("({rate:.3} rad/s at its worst)"),
        format!(
            "tracks with {planned:.3} m RMS error against {authors:.3} m for the authors' file"
        ),
        format!("# {planned:.3} m RMS"),
        format!("# {authors:.3} m"),
    ] {
        assert!(text.contains(&quoted), "README does not say {quoted:?}");
    }
    // the planned trajectory flies better than the authors' (the point of the example)
    assert!(planned < 0.6 * authors, "{planned} vs {authors}");
}
