//! Robust tracking (issue 16, item 2): the perturbed case (20 % parameter
//! mismatch, 0.5 m/s gusts, 2 mm / 0.5 deg motion-capture noise, 20 ms
//! latency, 3 s stabilisation, the CLI's `fwav simulate --perturbed`) on the
//! authors' line, (a), (b) and the planner's heading-limited (c) and
//! quickstart examples: every flight at or below 0.12 m 3-D RMS, none
//! diverged.
//!
//! The target is not met on every seed (docs/control.md, "Robust
//! tracking"). Seeds: tuned on seeds 1-10, candidates compared on the check
//! set 501-520; the table reports seeds 1001-1100 (held out) by default,
//! and the asserted test flies held-out seeds 2001-2010.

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

/// The paper preset before this work (issue 5's tuning): no body-rate
/// feed-forward.
pub(crate) fn issue5_gains() -> Gains {
    Gains {
        attitude_rate_feedforward: 0.0,
        ..Gains::default()
    }
}

/// The default gains (`FWAV_ROBUST_GAINS=issue5`: [`issue5_gains`]), with
/// exploration overrides from the environment (`FWAV_G_<FIELD>`,
/// exploration only; none set means the preset).
fn gains() -> Gains {
    let env = |k: &str| -> Option<f64> { std::env::var(k).ok().and_then(|v| v.parse().ok()) };
    let mut g = if std::env::var("FWAV_ROBUST_GAINS").is_ok_and(|v| v == "issue5") {
        issue5_gains()
    } else {
        Gains::default()
    };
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
        "FWAV_G_RATE_FF" => attitude_rate_feedforward,
    );
    g.position_gain.y = g.position_gain.x;
    g.velocity_gain.y = g.velocity_gain.x;
    g
}

/// One perturbed flight as `fwav simulate --perturbed --seed seed` flies it
/// (3 s stabilisation, 1 s hold), with `gains`.
fn fly(
    traj: &Arc<Trajectory>,
    seed: u64,
    gains: &Gains,
    d: Disturbances,
    trace: bool,
) -> FlightReport {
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

/// Held-out seeds of the asserted test (never flown while tuning).
const ASSERTED_SEEDS: std::ops::RangeInclusive<u64> = 2001..=2010;

/// The robust case on held-out seeds 2001-2010 (50 flights: the five
/// trajectories x 10 seeds, never flown while tuning), default gains, as
/// `fwav simulate --perturbed` flies them. The issue's target (every
/// flight <= 0.12 m) is NOT met on every seed (docs/control.md, "Robust
/// tracking": about 1 flight in 10 above it on the check seeds, the worst
/// where a gust peak needs more thrust than the vehicle has). Asserted what
/// the check seeds 501-520 support, fixed before these seeds were flown:
/// nothing diverges, at most 10 of the 50 flights above 0.12 m, the mean
/// <= 0.085 m, and the mean below the issue-5 preset's on the same flights.
#[test]
fn robust_tracking_on_held_out_seeds() {
    let seeds: Vec<u64> = ASSERTED_SEEDS.collect();
    let (g, before) = (Gains::default(), issue5_gains());
    let mut failures = Vec::new();
    let (mut above, mut above_before, mut sum, mut sum_before, mut n) = (0, 0, 0.0, 0.0, 0);
    for (name, traj) in cases() {
        let row = fly_all(&traj, &seeds, &g);
        let old = fly_all(&traj, &seeds, &before);
        let (ws, w) = row.worst();
        println!(
            "{name}: {} of {} above 0.12 m (issue-5 preset {}), mean {:.4} ({:.4}), worst {w:.4} (seed {ws}), diverged {}",
            row.above(),
            row.rms.len(),
            old.above(),
            row.mean(),
            old.mean(),
            row.diverged
        );
        if row.diverged > 0 {
            failures.push(format!("{name}: {} diverged", row.diverged));
        }
        above += row.above();
        above_before += old.above();
        sum += row.mean() * row.rms.len() as f64;
        sum_before += old.mean() * old.rms.len() as f64;
        n += row.rms.len();
    }
    let (mean, mean_before) = (sum / n as f64, sum_before / n as f64);
    println!(
        "all: {above} of {n} above 0.12 m (issue-5 preset {above_before}), mean {mean:.4} ({mean_before:.4})"
    );
    if above > 10 {
        failures.push(format!("{above} of {n} above 0.12 m"));
    }
    if mean > 0.085 {
        failures.push(format!("mean {mean:.4} > 0.085"));
    }
    if mean >= mean_before {
        failures.push(format!(
            "mean {mean:.4} not below the issue-5 preset's {mean_before:.4}"
        ));
    }
    assert!(failures.is_empty(), "{failures:#?}");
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
    // exploration: sum over flights of min(max(0, rms - 0.1 m), 0.1 m)
    let mut hinge = 0.0;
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
        hinge += row
            .rms
            .iter()
            .map(|(_, r)| (r - 0.1).clamp(0.0, 0.1))
            .sum::<f64>();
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
    println!("hinge above 0.1 m: {hinge:.4}");
}

/// Profile of one perturbed flight (exploration; the loop of
/// `flight::closed_loop` with truth sensing, rebuilt here to see the
/// controller's internals and the simulator's wind): per flight, the
/// fraction of tracking steps with the forward tilt `Gamma_x`, the lateral
/// tilt `Gamma_y` or the flapping frequency at a limit, the RMS of the
/// error while any of them is, the RMS wind speed and `d_hat`. Seeds from
/// `FWAV_TABLE_SEEDS` (default the tuning seeds 1-10), cases as
/// `robust_table`. Run with
/// `cargo test --test it robust_tracking::robust_profile -- --ignored --nocapture`.
#[test]
#[ignore]
fn robust_profile() {
    use fwav::control::{Controller, MeasuredState, Mode};
    use fwav::sim::{
        ActuatorCommand, MotionCapture, MotionCaptureConfig, RateSource, SimConfig, Simulator,
        WindConfig, trim_hover,
    };
    use fwav::vehicle::VehicleParams;
    let seeds = seeds("FWAV_TABLE_SEEDS", "1-10");
    let only = std::env::var("FWAV_ROBUST_CASES").ok();
    let g = gains();
    // FWAV_ROBUST_DUMP=t0,t1: every control step between t0 and t1 (s)
    let dump = std::env::var("FWAV_ROBUST_DUMP").ok().map(|v| {
        let (a, b) = v.split_once(',').unwrap();
        (a.parse::<f64>().unwrap(), b.parse::<f64>().unwrap())
    });
    let d = if std::env::var("FWAV_ROBUST_NOMINAL").is_ok() {
        Disturbances::default()
    } else {
        Disturbances::perturbed()
    };
    for (name, traj) in cases() {
        if let Some(o) = &only
            && !o.split(',').any(|n| n == name)
        {
            continue;
        }
        for &seed in &seeds {
            let p = VehicleParams::default();
            let mut sim = Simulator::new(
                &p,
                SimConfig {
                    control_period_s: Some(0.02),
                    wind: WindConfig {
                        gust_std_m_per_s: d.gust_amplitude_m_per_s,
                        gust_time_constant_s: 1.0,
                        ..WindConfig::default()
                    },
                    parameter_mismatch: d.parameter_mismatch,
                    seed,
                    ..SimConfig::default()
                },
                trim_hover(&p, nalgebra::Vector3::new(0.0, 0.0, 1.0), 0.0).state,
            )
            .unwrap();
            let mut mocap = MotionCapture::new(MotionCaptureConfig {
                rate_hz: 100.0,
                position_noise_m: d.position_noise_m,
                attitude_noise_rad: d.attitude_noise_rad,
                latency_s: d.latency_s,
                rate_source: RateSource::TruthPlusNoise,
                seed,
                ..MotionCaptureConfig::default()
            })
            .unwrap();
            let mut c = Controller::new(traj.clone(), g.clone(), p.clone()).unwrap();
            let mut cmd = ActuatorCommand::new(sim.state().flap_hz, 0.0, 0.0);
            let mut latest = mocap.update(0.0, sim.state());
            let mut started = false;
            let (mut n, mut nx, mut ny, mut nf, mut nany) = (0usize, 0, 0, 0, 0);
            let (mut e2, mut e2_sat, mut w2, mut d2) = (0.0, 0.0, 0.0, 0.0);
            let total = 3.0 + traj.duration();
            while sim.time_s() < total {
                if sim.control_due()
                    && let Some(m) = latest
                {
                    if !started && sim.time_s() >= 3.0 - 5e-4 {
                        c.begin_tracking(m.time_s, m.position);
                        started = true;
                    }
                    let o = c.step(
                        &MeasuredState {
                            position: m.position,
                            velocity: m.velocity,
                            attitude: m.attitude,
                            angular_velocity: m.angular_velocity,
                        },
                        m.time_s,
                    );
                    cmd = ActuatorCommand::new(o.flap_hz, o.rudder_rad, o.elevator_rad);
                    if let Some((t0, t1)) = dump
                        && (t0..=t1).contains(&sim.time_s())
                    {
                        let st = sim.state();
                        let tt = (sim.time_s() - c.tracking_start()).clamp(0.0, traj.duration());
                        let r = traj.eval(tt);
                        let e = r.position + c.origin() - st.position;
                        println!(
                            "t {:.2} e ({:+.3},{:+.3},{:+.3}) v ({:+.2},{:+.2},{:+.2}) vr ({:+.2},{:+.2}) wind ({:+.2},{:+.2},{:+.2}) d_hat ({:+.2},{:+.2},{:+.2}) a_d ({:+.2},{:+.2},{:+.2}) G_raw ({:+.2},{:+.2},{:+.2}) G_p ({:+.2},{:+.2},{:+.2}) f {:.1} psi {:+.2} psi_d {:+.2} rud {:+.2} ele {:+.2}",
                            sim.time_s(),
                            e.x,
                            e.y,
                            e.z,
                            st.velocity.x,
                            st.velocity.y,
                            st.velocity.z,
                            r.velocity.x,
                            r.velocity.y,
                            sim.wind().x,
                            sim.wind().y,
                            sim.wind().z,
                            c.disturbance_estimate().x,
                            c.disturbance_estimate().y,
                            c.disturbance_estimate().z,
                            o.diagnostics.acceleration.x,
                            o.diagnostics.acceleration.y,
                            o.diagnostics.acceleration.z,
                            o.diagnostics.gamma_desired.x,
                            o.diagnostics.gamma_desired.y,
                            o.diagnostics.gamma_desired.z,
                            o.reference.reduced_attitude.x,
                            o.reference.reduced_attitude.y,
                            o.reference.reduced_attitude.z,
                            o.flap_hz,
                            o.diagnostics.heading,
                            o.reference.heading,
                            o.rudder_rad,
                            o.elevator_rad
                        );
                    }
                    if o.mode == Mode::Tracking {
                        let tt = (sim.time_s() - c.tracking_start()).clamp(0.0, traj.duration());
                        let e =
                            (traj.position(tt) + c.origin() - sim.state().position).norm_squared();
                        let gd = o.diagnostics.gamma_desired;
                        let sx = gd.x < g.gamma_x_min || gd.x > g.gamma_x_max;
                        let sy = gd.y.abs() >= g.gamma_y_max - 1e-9;
                        let sf = o.flap_hz >= p.flap_frequency_max_hz - 1e-9
                            || o.flap_hz <= p.flap_frequency_min_hz + 1e-9;
                        n += 1;
                        nx += usize::from(sx);
                        ny += usize::from(sy);
                        nf += usize::from(sf);
                        e2 += e;
                        if sx || sy || sf {
                            nany += 1;
                            e2_sat += e;
                        }
                        w2 += sim.wind().norm_squared();
                        d2 += c.disturbance_estimate().norm_squared();
                    }
                }
                sim.step(&cmd).unwrap();
                if let Some(m) = mocap.update(sim.time_s(), sim.state()) {
                    latest = Some(m);
                }
            }
            let f = |k: usize| k as f64 / n.max(1) as f64;
            println!(
                "{name} seed {seed}: rms {:.3} | saturated Gx {:.2} Gy {:.2} flap {:.2} | rms while saturated {:.3} (share of e^2 {:.2}) | wind rms {:.2} m/s d_hat rms {:.2} m/s^2",
                (e2 / n as f64).sqrt(),
                f(nx),
                f(ny),
                f(nf),
                (e2_sat / nany.max(1) as f64).sqrt(),
                e2_sat / e2,
                (w2 / n as f64).sqrt(),
                (d2 / n as f64).sqrt()
            );
        }
    }
}
