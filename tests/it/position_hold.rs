//! The position hold of the holding mode (issue 16): after the trajectory
//! the paper preset holds the final reference point in 3-D, with a smooth
//! hand-over from tracking.
//!
//! Targets: within 0.05 m of the final point after a 5 s hold without
//! disturbances, within 0.15 m perturbed (20 % parameter mismatch, 0.5 m/s
//! gusts, 2 mm / 0.5 deg noise, 20 ms latency). The hold was tuned
//! (`hold_reference_bandwidth_rad_per_s`, docs/control.md) on the authors'
//! line and case (b), perturbed seeds 1-3; the seeds asserted here are
//! others. Trajectories: the authors' line, (a), (b), and the planner's
//! examples (quickstart, heading-limited (c)), planned by the built binary.

use crate::util;

use std::process::Command;
use std::sync::Arc;

use fwav::control::flight::{Disturbances, FlightConfig, FlightReport, closed_loop};
use fwav::control::{Controller, GainPreset, Gains, MeasuredState, Mode};
use fwav::trajectory::{Segment, Trajectory};
use nalgebra::Vector3;

fn segments(v: &serde_json::Value) -> Arc<Trajectory> {
    let segs = v["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let axis = |k: &str| {
                s[k].as_array()
                    .map(|a| a.iter().map(|c| c.as_f64().unwrap()).collect::<Vec<_>>())
                    .unwrap_or_else(|| vec![0.0])
            };
            Segment::new(
                s["duration_s"].as_f64().unwrap(),
                [axis("x"), axis("y"), axis("z")],
            )
        })
        .collect();
    Arc::new(Trajectory::new(segs).unwrap())
}

/// One of the authors' trajectories in `../shared/data/trajectories`.
pub(crate) fn authors(name: &str) -> Arc<Trajectory> {
    let path = util::shared_data("trajectories").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    segments(&serde_json::from_str(&text).unwrap())
}

/// `examples/<name>` planned by the built binary (`fwav plan`).
pub(crate) fn planned(name: &str) -> Arc<Trajectory> {
    let request = util::root().join("examples").join(name);
    let out = Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(["plan", "--request", request.to_str().unwrap()])
        .env("FWAV_LOG", "warn")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "fwav plan {name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    segments(&v["trajectory"])
}

/// A flight of `traj` ending with a hold of `hold_s`, perturbed with
/// `seed` or nominal (`None`); 3 s of stabilisation as the CLI's default.
fn fly(traj: Arc<Trajectory>, hold_s: f64, seed: Option<u64>) -> FlightReport {
    let mut cfg = FlightConfig::new(traj);
    cfg.stabilise_s = 3.0;
    cfg.hold_s = hold_s;
    cfg.trace_rate_hz = 10.0;
    if let Some(seed) = seed {
        cfg.disturbances = Disturbances::perturbed();
        cfg.seed = seed;
    }
    let r = closed_loop(&cfg).unwrap();
    assert!(r.diverged.is_none(), "{:?}", r.diverged);
    r
}

fn hold_error(r: &FlightReport) -> f64 {
    r.final_error_m.unwrap().norm()
}

/// The heading change over the hold, rad (wrapped): last trace sample
/// against the first one in holding.
fn heading_drift(r: &FlightReport) -> f64 {
    let psi = |q| fwav::control::heading_from_attitude(q).unwrap();
    let first = r.trace.iter().find(|t| t.mode == Mode::Holding).unwrap();
    let last = r.trace.last().unwrap();
    fwav::control::wrap_angle(psi(&last.attitude) - psi(&first.attitude))
}

/// Nominal: after 5 s of holding every trajectory is within 0.05 m of its
/// final point, and the paper's altitude-only hold (the flown preset's, or
/// `hold_reference_bandwidth_rad_per_s = 0`) is not, on the line.
#[test]
fn position_hold_nominal_within_5_cm() {
    let mut failures = Vec::new();
    for (name, traj) in [
        ("line", authors("line-0p4mps.json")),
        ("(a)", authors("case-a-ball.json")),
        ("(b)", authors("case-b-wall.json")),
        ("quickstart", planned("quickstart-plan.json")),
        (
            "(c) heading-limited",
            planned("case-c-heading-limited.json"),
        ),
    ] {
        let r = fly(traj, 5.0, None);
        let e = hold_error(&r);
        println!(
            "{name}: hold error {e:.4} m, tracking rms {:.4}, heading drift {:+.3} rad",
            r.stats.position.rms,
            heading_drift(&r)
        );
        if e > 0.05 {
            failures.push(format!("{name}: {e:.4}"));
        }
    }
    assert!(failures.is_empty(), "above 0.05 m after 5 s: {failures:?}");

    let mut cfg = FlightConfig::new(authors("line-0p4mps.json"));
    cfg.hold_s = 5.0;
    cfg.gains.hold_reference_bandwidth_rad_per_s = 0.0;
    let altitude_only = hold_error(&closed_loop(&cfg).unwrap());
    println!("line, altitude-only hold: {altitude_only:.4} m");
    assert!(altitude_only > 0.1, "{altitude_only}");
}

/// Perturbed, on seeds not used for tuning (the tuning used 1-3): within
/// 0.15 m of the final point after 5 s.
#[test]
fn position_hold_perturbed_within_15_cm_on_held_out_seeds() {
    let mut failures = Vec::new();
    for (name, traj) in [
        ("line", authors("line-0p4mps.json")),
        ("(a)", authors("case-a-ball.json")),
        ("(b)", authors("case-b-wall.json")),
        ("quickstart", planned("quickstart-plan.json")),
    ] {
        for seed in [41, 42, 43] {
            let e = hold_error(&fly(traj.clone(), 5.0, Some(seed)));
            println!("{name} seed {seed}: hold error {e:.4} m");
            if e > 0.15 {
                failures.push(format!("{name} seed {seed}: {e:.4}"));
            }
        }
    }
    assert!(failures.is_empty(), "above 0.15 m after 5 s: {failures:?}");
}

/// The hand-over from tracking to holding is smooth: the commands change
/// across it no more than the largest change between two control steps
/// during the last second of tracking, plus a small margin (no step beyond
/// what the actuator filters pass), and nothing is reset. The line ends at
/// 0.4 m/s, the hardest case: the stop reference starts with that velocity.
#[test]
fn position_hold_hand_over_is_smooth() {
    let traj = authors("line-0p4mps.json");
    let p = fwav::vehicle::VehicleParams::default();
    let mut c = Controller::new(traj.clone(), Gains::default(), p).unwrap();
    let dt = 0.02;
    let v = Vector3::new(0.4, 0.0, 0.0);
    let start = Vector3::new(0.0, 0.0, 1.0);
    c.step(&MeasuredState::at_rest(start, 0.0), 0.0);
    c.begin_tracking(dt, start);
    let mut prev = None;
    let mut max_tracking: [f64; 3] = [0.0; 3];
    let mut across: [f64; 3] = [0.0; 3];
    for k in 1..=600 {
        let t = k as f64 * dt;
        // a vehicle on the reference, level, heading along x, that keeps
        // the reference's velocity through the hand-over
        let s = MeasuredState {
            position: start + v * (t - dt),
            velocity: v,
            ..MeasuredState::at_rest(start, 0.0)
        };
        let cmd = c.step(&s, t);
        let u = [cmd.flap_hz, cmd.rudder_rad, cmd.elevator_rad];
        if let Some((pm, pu)) = prev {
            let pu: [f64; 3] = pu;
            let d = [0, 1, 2].map(|i| (u[i] - pu[i]).abs());
            match (pm, cmd.mode) {
                (Mode::Tracking, Mode::Tracking) if t > 9.0 => {
                    for i in 0..3 {
                        max_tracking[i] = max_tracking[i].max(d[i]);
                    }
                }
                (Mode::Tracking, Mode::Holding) | (Mode::Holding, Mode::Holding)
                    if t < 10.0 + 0.2 =>
                {
                    for i in 0..3 {
                        across[i] = across[i].max(d[i]);
                    }
                }
                _ => {}
            }
        }
        prev = Some((cmd.mode, u));
    }
    println!("per-step change: tracking {max_tracking:?}, hand-over {across:?}");
    // flap 0.2 Hz, surfaces 0.02 rad per 20 ms step above the tracking's
    for (i, margin) in [0.2, 0.02, 0.02].iter().enumerate() {
        assert!(
            across[i] <= max_tracking[i] + margin,
            "channel {i}: {across:?} vs {max_tracking:?}"
        );
    }
    assert_eq!(c.mode(), Mode::Holding);
}

/// The flown preset keeps the paper's altitude-only hold.
#[test]
fn position_hold_is_off_in_the_flown_preset() {
    assert_eq!(
        Gains::preset(GainPreset::Flown).hold_reference_bandwidth_rad_per_s,
        0.0
    );
    assert!(Gains::default().hold_reference_bandwidth_rad_per_s > 0.0);
}

/// The tuning table of docs/control.md: the hold error after 5 s (m) for
/// stop-reference bandwidths `w` on the tuning flights (the line and (b),
/// nominal and perturbed seeds 1-3), with the tracking RMS of each flight
/// (`w` changes the tracking only in its last 0.15 s, through the
/// feed-forward lead); `w = 0` is the paper's altitude-only hold, the
/// controller before the position hold. Run with
/// `cargo test --test it position_hold::hold_tuning_table -- --ignored --nocapture`.
#[test]
#[ignore]
fn hold_tuning_table() {
    let cases = [
        ("line", authors("line-0p4mps.json")),
        ("(b)", authors("case-b-wall.json")),
    ];
    for w in [0.0, 1.0, 2.0, 3.0, 4.0] {
        let mut row = format!("w {w:.1}:");
        for (name, traj) in &cases {
            for seed in [None, Some(1), Some(2), Some(3)] {
                let mut cfg = FlightConfig::new(traj.clone());
                cfg.hold_s = 5.0;
                cfg.gains.hold_reference_bandwidth_rad_per_s = w;
                if let Some(seed) = seed {
                    cfg.disturbances = Disturbances::perturbed();
                    cfg.seed = seed;
                }
                let r = closed_loop(&cfg).unwrap();
                let e = r.final_error_m.map_or(f64::NAN, |e| e.norm());
                let label = seed.map_or("nom".to_string(), |s| format!("s{s}"));
                row.push_str(&format!(
                    " {name} {label} {e:.4} (rms {:.4}) |",
                    r.stats.position.rms
                ));
            }
        }
        println!("{row}");
    }
}

/// Prints the hold error after 5 s and the tracking RMS per flight (the
/// figures of docs/control.md, "Position hold"): the authors' line, (a),
/// (b), (c), the planner's quickstart and heading-limited (c), nominal and
/// perturbed seeds 41-50. Run with
/// `cargo test --test it position_hold::hold_results_table -- --ignored --nocapture`.
#[test]
#[ignore]
fn hold_results_table() {
    let cases = [
        ("line", authors("line-0p4mps.json")),
        ("(a)", authors("case-a-ball.json")),
        ("(b)", authors("case-b-wall.json")),
        ("(c) authors", authors("case-c-waypoints.json")),
        ("quickstart", planned("quickstart-plan.json")),
        (
            "(c) heading-limited",
            planned("case-c-heading-limited.json"),
        ),
    ];
    for (name, traj) in &cases {
        let nominal = fly(traj.clone(), 5.0, None);
        let mut worst: f64 = 0.0;
        let mut drift: f64 = 0.0;
        let mut sum = 0.0;
        let seeds = 41..=50;
        let n = seeds.clone().count() as f64;
        for seed in seeds {
            let r = fly(traj.clone(), 5.0, Some(seed));
            let e = hold_error(&r);
            drift = drift.max(heading_drift(&r).abs());
            worst = worst.max(e);
            sum += e;
        }
        println!(
            "{name:>20}: nominal hold {:.4} m (tracking rms {:.4}, heading drift {:+.3} rad) | perturbed seeds 41-50 hold mean {:.4} worst {:.4} (largest heading drift {:.3} rad)",
            hold_error(&nominal),
            nominal.stats.position.rms,
            heading_drift(&nominal),
            sum / n,
            worst,
            drift
        );
    }
}
