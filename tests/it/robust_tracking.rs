//! Robust tracking (issue 16, item 2): the perturbed case (20 % parameter
//! mismatch, 0.5 m/s gusts, 2 mm / 0.5 deg motion-capture noise, 20 ms
//! latency, 3 s stabilisation, the CLI's `fwav simulate --perturbed`) on the
//! authors' line, (a), (b) and the planner's heading-limited (c) and
//! quickstart examples: every flight at or below 0.12 m 3-D RMS, none
//! diverged.
//!
//! Seeds: the controller was tuned on seeds 1-5 only (docs/control.md,
//! "Robust tracking"); the table reports seeds 1001-1100 (held out) by
//! default, and the asserted test flies held-out seeds 2001-2004.

use std::sync::Arc;

use fwav::control::Gains;
use fwav::control::flight::{Disturbances, FlightConfig, FlightReport, closed_loop};
use fwav::trajectory::Trajectory;

use crate::position_hold::{authors, planned};

/// The target, m of 3-D RMS.
const TARGET_M: f64 = 0.12;

/// The five trajectories of the issue.
fn cases() -> Vec<(&'static str, Arc<Trajectory>)> {
    vec![
        ("line", authors("line-0p4mps.json")),
        ("(a)", authors("case-a-ball.json")),
        ("(b)", authors("case-b-wall.json")),
        (
            "(c) heading-limited",
            planned("case-c-heading-limited.json"),
        ),
        ("quickstart", planned("quickstart-plan.json")),
    ]
}

/// Seeds from `var`: a comma-separated list of seeds or `a-b` ranges
/// (`1001-1100`, `1,2,5-9`), else `default`.
fn seeds(var: &str, default: &str) -> Vec<u64> {
    let text = std::env::var(var).unwrap_or_else(|_| default.to_string());
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (u64, u64) = (a.trim().parse().unwrap(), b.trim().parse().unwrap());
                out.extend(a..=b);
            }
            None => out.push(part.parse().unwrap()),
        }
    }
    out
}

/// The default gains, with exploration overrides from the environment
/// (`FWAV_G_<FIELD>`, exploration only; none set means the preset).
fn gains() -> Gains {
    let env = |k: &str| -> Option<f64> { std::env::var(k).ok().and_then(|v| v.parse().ok()) };
    let mut g = Gains::default();
    macro_rules! over {
        ($($name:literal => $($field:ident).+),* $(,)?) => {
            $(if let Some(v) = env($name) { g.$($field).+ = v; })*
        };
    }
    over!(
        "FWAV_G_KPXY" => position_gain.x,
        "FWAV_G_KVXY" => velocity_gain.x,
        "FWAV_G_KPZ" => position_gain.z,
        "FWAV_G_KVZ" => velocity_gain.z,
        "FWAV_G_OBS" => disturbance_observer_bandwidth_rad_per_s,
        "FWAV_G_OBS_LIM" => disturbance_observer_limit_m_per_s2,
        "FWAV_G_GXMIN" => gamma_x_min,
        "FWAV_G_GXMAX" => gamma_x_max,
        "FWAV_G_GYMAX" => gamma_y_max,
        "FWAV_G_KRUD" => rudder_gain,
        "FWAV_G_KELE" => elevator_gain,
        "FWAV_G_KWX" => rudder_rate_damping,
        "FWAV_G_KWY" => elevator_rate_damping,
        "FWAV_G_LEAD" => feedforward_lead_s,
        "FWAV_G_KPSI" => heading_gain,
        "FWAV_G_KOMEGA" => heading_rate_gain,
        "FWAV_G_KI" => horizontal_integral_gain,
        "FWAV_G_HOVER" => hover_velocity_gain,
    );
    g.position_gain.y = g.position_gain.x;
    g.velocity_gain.y = g.velocity_gain.x;
    g
}

/// One perturbed flight as `fwav simulate --perturbed --seed seed` flies it
/// (3 s stabilisation, 1 s hold), with `gains`.
fn fly(traj: &Arc<Trajectory>, seed: u64, gains: &Gains, d: Disturbances, trace: bool) -> FlightReport {
    let mut cfg = FlightConfig::new(traj.clone());
    cfg.gains = gains.clone();
    cfg.disturbances = d;
    cfg.seed = seed;
    if trace {
        cfg.trace_rate_hz = 100.0;
    }
    closed_loop(&cfg).unwrap()
}

/// Summary of one trajectory's flights.
struct Row {
    rms: Vec<(u64, f64)>,
    diverged: usize,
}

impl Row {
    fn above(&self) -> usize {
        self.rms.iter().filter(|(_, r)| *r > TARGET_M).count()
    }
    fn mean(&self) -> f64 {
        self.rms.iter().map(|(_, r)| r).sum::<f64>() / self.rms.len() as f64
    }
    fn worst(&self) -> (u64, f64) {
        self.rms
            .iter()
            .cloned()
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a })
    }
}

fn fly_all(traj: &Arc<Trajectory>, seeds: &[u64], gains: &Gains) -> Row {
    let mut row = Row {
        rms: Vec::new(),
        diverged: 0,
    };
    for &seed in seeds {
        let r = fly(traj, seed, gains, Disturbances::perturbed(), false);
        if r.diverged.is_some() {
            row.diverged += 1;
        }
        row.rms.push((seed, r.stats.position.rms));
    }
    row
}

/// 3-D RMS of the tracking error over the first 2 s of tracking and after.
fn phases(r: &FlightReport) -> (f64, f64) {
    let Some((t0, t1)) = r.tracked_window_s else {
        return (f64::NAN, f64::NAN);
    };
    let (mut a, mut na, mut b, mut nb) = (0.0, 0, 0.0, 0);
    for s in r.trace.iter().filter(|s| s.time_s >= t0 && s.time_s <= t1) {
        let e2 = (s.reference - s.position).norm_squared();
        if s.time_s - t0 < 2.0 {
            a += e2;
            na += 1;
        } else {
            b += e2;
            nb += 1;
        }
    }
    ((a / na.max(1) as f64).sqrt(), (b / nb.max(1) as f64).sqrt())
}

/// Prints the robust table of docs/control.md: per trajectory, over
/// `FWAV_TABLE_SEEDS` (default the held-out `1001-1100`), the number of
/// flights, how many are above 0.12 m 3-D RMS, mean, worst (seed) and
/// diverged. `FWAV_ROBUST_CASES=line,(a)` flies only the named cases;
/// `FWAV_ROBUST_DETAIL=1` profiles every flight above the target: along,
/// cross, altitude RMS, the first 2 s against the rest, and the same seed
/// with one perturbation removed at a time. Run with
/// `cargo test --test it robust_tracking::robust_table -- --ignored --nocapture`.
#[test]
#[ignore]
fn robust_table() {
    let seeds = seeds("FWAV_TABLE_SEEDS", "1001-1100");
    let only = std::env::var("FWAV_ROBUST_CASES").ok();
    let detail = std::env::var("FWAV_ROBUST_DETAIL").is_ok();
    let g = gains();
    println!(
        "seeds {}..{} ({} per trajectory)",
        seeds[0],
        seeds[seeds.len() - 1],
        seeds.len()
    );
    println!("| trajectory | flights | above 0.12 m | mean | worst (seed) | diverged |");
    println!("|---|---|---|---|---|---|");
    let (mut total, mut above, mut div, mut worst_all) = (0, 0, 0, 0.0f64);
    let mut sum = 0.0;
    for (name, traj) in cases() {
        if let Some(o) = &only
            && !o.split(',').any(|n| n == name)
        {
            continue;
        }
        let row = fly_all(&traj, &seeds, &g);
        let (ws, w) = row.worst();
        println!(
            "| {name} | {} | {} | {:.3} | {w:.3} ({ws}) | {} |",
            row.rms.len(),
            row.above(),
            row.mean(),
            row.diverged
        );
        total += row.rms.len();
        above += row.above();
        div += row.diverged;
        worst_all = worst_all.max(w);
        sum += row.mean() * row.rms.len() as f64;
        if detail {
            for &(seed, rms) in row.rms.iter().filter(|(_, r)| *r > TARGET_M) {
                let r = fly(&traj, seed, &g, Disturbances::perturbed(), true);
                let (early, late) = phases(&r);
                let s = &r.stats;
                let p = Disturbances::perturbed();
                let without = |d: Disturbances| fly(&traj, seed, &g, d, false).stats.position.rms;
                let no_gust = without(Disturbances {
                    gust_amplitude_m_per_s: 0.0,
                    ..p
                });
                let no_mismatch = without(Disturbances {
                    parameter_mismatch: 0.0,
                    ..p
                });
                let no_noise = without(Disturbances {
                    position_noise_m: 0.0,
                    attitude_noise_rad: 0.0,
                    ..p
                });
                let no_latency = without(Disturbances {
                    latency_s: 0.0,
                    ..p
                });
                println!(
                    "    {name} seed {seed}: {rms:.3} | along {:.3} cross {:.3} alt {:.3} | first 2 s {early:.3} after {late:.3} | without gusts {no_gust:.3} mismatch {no_mismatch:.3} noise {no_noise:.3} latency {no_latency:.3}",
                    s.along_track.rms, s.cross_track.rms, s.altitude.rms
                );
            }
        }
    }
    println!(
        "| all | {total} | {above} | {:.3} | {worst_all:.3} | {div} |",
        sum / total.max(1) as f64
    );
}
