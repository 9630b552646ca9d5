//! The CLI in pipelines: `-` reads standard input, a command that reads a
//! trajectory also takes what `fwav plan` prints, and a reader that closes
//! the pipe early ends the program quietly.

use crate::util;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

use fwav::api::pb;

fn example(name: &str) -> PathBuf {
    util::root().join("examples").join(name)
}

fn fwav(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_fwav"));
    c.args(args).env("FWAV_LOG", "warn");
    c
}

/// Runs `cmd` with `input` on its standard input.
fn with_stdin(mut cmd: Command, input: &[u8]) -> Output {
    let mut child = cmd
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    stdin.write_all(input).unwrap();
    drop(stdin);
    child.wait_with_output().unwrap()
}

fn ok(out: &Output) -> &Output {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn plan_output_flies_in_simulate_and_flatness_through_standard_input() {
    let plan = fwav(&["plan", "--request"])
        .arg(example("line.json"))
        .output()
        .unwrap();
    let answer: pb::PlanTrajectoryResponse = serde_json::from_slice(&ok(&plan).stdout).unwrap();
    assert_eq!(answer.status(), pb::PlanStatus::Ok);

    // fwav plan ... | fwav simulate --trajectory -
    let sim = with_stdin(
        fwav(&["simulate", "--trajectory", "-", "--seed", "3"]),
        &plan.stdout,
    );
    let flown: pb::SimulateFlightResponse = serde_json::from_slice(&ok(&sim).stdout).unwrap();
    assert_eq!(
        flown.status(),
        pb::SimulationStatus::Completed,
        "{}",
        flown.reason
    );

    // the same trajectory given as a Trajectory file flies the same flight
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t.json");
    std::fs::write(&file, serde_json::to_vec(&answer.trajectory).unwrap()).unwrap();
    let direct = fwav(&["simulate", "--seed", "3", "--trajectory"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(ok(&direct).stdout, sim.stdout);

    // and the plan answer from a file works in flatness
    let plan_file = dir.path().join("plan.json");
    std::fs::write(&plan_file, &plan.stdout).unwrap();
    let flat = fwav(&[
        "flatness",
        "--rate",
        "10",
        "--format",
        "summary",
        "--trajectory",
    ])
    .arg(&plan_file)
    .output()
    .unwrap();
    let s: pb::FlatnessSummary = serde_json::from_slice(&ok(&flat).stdout).unwrap();
    assert!(s.sample_count > 10);

    // a request on standard input: fwav plan --request -
    let again = with_stdin(
        fwav(&["plan", "--request", "-"]),
        &std::fs::read(example("line.json")).unwrap(),
    );
    assert_eq!(ok(&again).stdout, plan.stdout);
}

#[test]
fn a_plan_answer_without_a_certified_trajectory_is_refused_with_its_status() {
    let answer = pb::PlanTrajectoryResponse {
        status: pb::PlanStatus::Infeasible as i32,
        reason: "horizontal speed limit binds".into(),
        best_attempt: Some(pb::Trajectory {
            segments: vec![pb::PolynomialSegment {
                duration_s: 1.0,
                x: vec![0.0],
                y: vec![0.0],
                z: vec![1.0],
            }],
        }),
        ..Default::default()
    };
    let out = with_stdin(
        fwav(&["simulate", "--trajectory", "-"]),
        &serde_json::to_vec(&answer).unwrap(),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("PLAN_STATUS_INFEASIBLE") && err.contains("horizontal speed limit binds"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}

/// Starts `cmd`, closes its standard output at once (as `| head -0`
/// would), and returns its exit status and standard error.
fn with_closed_stdout(mut cmd: Command) -> (std::process::ExitStatus, String) {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    (child.wait().unwrap(), err)
}

#[test]
fn a_closed_pipe_ends_every_printing_command_quietly() {
    let line = example("line.json");
    let line = line.to_str().unwrap();
    let plan_out = fwav(&["plan", "--request", line]).output().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let plan_file = dir.path().join("plan.json");
    std::fs::write(&plan_file, &ok(&plan_out).stdout).unwrap();
    let plan_file = plan_file.to_str().unwrap();
    for args in [
        vec!["info"],
        vec!["plan", "--request", line],
        vec![
            "flatness",
            "--rate",
            "2000",
            "--format",
            "csv",
            "--trajectory",
            plan_file,
        ],
        vec!["flatness", "--rate", "2000", "--trajectory", plan_file],
    ] {
        let (status, err) = with_closed_stdout(fwav(&args));
        assert!(
            status.success() && !err.contains("panicked") && !err.contains("Broken pipe"),
            "{args:?}: {status:?} {err}"
        );
    }
}

#[test]
fn origin_m_takes_commas_or_spaces() {
    let traj = fwav::api::convert::trajectory_to_pb(
        &fwav::api::convert::trajectory_from_pb(&pb::Trajectory {
            segments: vec![pb::PolynomialSegment {
                duration_s: 2.0,
                x: vec![0.0, 0.5],
                y: vec![0.0],
                z: vec![1.0],
            }],
        })
        .unwrap(),
    );
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("t.json");
    std::fs::write(&t, serde_json::to_vec(&traj).unwrap()).unwrap();
    let log = dir.path().join("log.csv");
    // a flight log (the columns of shared/data/flights) that flew the
    // trajectory shifted by (1, -2, 0.5) exactly
    let mut csv = String::from(
        "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,wx_radps,wy_radps,wz_radps,\
         gamma_x,gamma_y,gamma_z,gamma_cmd_x,gamma_cmd_y,gamma_cmd_z,psi_rad,xd_m,yd_m,zd_m,\
         cmd_throttle,cmd_roll,cmd_pitch,cmd_yaw\n",
    );
    for k in 0..=20 {
        let s = k as f64 * 0.1;
        let x = 1.0 + 0.5 * s;
        csv += &format!("{s},{x},-2,1.5,0.5,0,0,1,0,0,0,0,0,0,0,0,1,0,0,1,0,{x},-2,1.5,0,0,0,0\n");
    }
    std::fs::write(&log, csv).unwrap();
    let run = |origin: &[&str]| {
        let mut c = fwav(&["evaluate", "--origin", "fixed", "--trajectory"]);
        c.arg(&t)
            .arg("--log")
            .arg(&log)
            .arg("--origin-m")
            .args(origin);
        c.output().unwrap()
    };
    let commas = run(&["1,-2,0.5"]);
    let spaces = run(&["1", "-2", "0.5"]);
    assert_eq!(ok(&commas).stdout, ok(&spaces).stdout);
    let r: pb::EvaluateTrackingResponse = serde_json::from_slice(&commas.stdout).unwrap();
    // the trajectory shifted by (1, -2, 0.5) follows the log exactly
    let pos = r.report.unwrap().position.unwrap();
    assert!(pos.max_m < 1e-9, "{pos:?}");
    let two = run(&["1,2"]);
    assert!(!two.status.success());
    assert!(String::from_utf8_lossy(&two.stderr).contains("three numbers"));
}
