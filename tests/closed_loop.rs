//! Closed-loop tests: the simulator flown by the section-IV controller.

use std::path::PathBuf;
use std::sync::Arc;

use fwav::control::flight::{Disturbances, FlightConfig, FlightReport, closed_loop};
use fwav::control::{GainPreset, Gains};
use fwav::trajectory::{Segment, Trajectory};
use nalgebra::Vector3;

fn data_dir() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/trajectories");
    if p.is_dir() {
        return p;
    }
    let alt = PathBuf::from("/work/shared/data/trajectories");
    assert!(
        alt.is_dir(),
        "trajectory data not found at {} or {}",
        p.display(),
        alt.display()
    );
    alt
}

fn load(name: &str) -> Arc<Trajectory> {
    let path = data_dir().join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let segs = v["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let axis = |k: &str| {
                s[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|c| c.as_f64().unwrap())
                    .collect::<Vec<_>>()
            };
            Segment::new(
                s["duration_s"].as_f64().unwrap(),
                [axis("x"), axis("y"), axis("z")],
            )
        })
        .collect();
    Arc::new(Trajectory::new(segs).unwrap())
}

fn show(name: &str, r: &FlightReport) {
    let s = &r.stats;
    println!(
        "{name:>24}: 3D rms {:.4} max {:.4} | along {:.4}/{:.4} cross {:.4}/{:.4} alt {:.4}/{:.4} (rms/max) n={} v0={:?} div={:?}",
        s.position.rms_m,
        s.position.max_m,
        s.along.rms_m,
        s.along.max_m,
        s.cross.rms_m,
        s.cross.max_m,
        s.altitude.rms_m,
        s.altitude.max_m,
        s.samples,
        r.velocity_at_tracking_start.as_slice(),
        r.diverged
    );
}

fn run(name: &str, traj: Arc<Trajectory>, perturbed: bool, v0: Vector3<f64>) -> FlightReport {
    let mut cfg = FlightConfig::new(traj);
    cfg.stabilise_s = 1.0;
    cfg.hold_s = 0.5;
    cfg.initial_velocity = v0;
    cfg.seed = 3;
    cfg.gains = env_gains();
    if perturbed {
        cfg.disturbances = Disturbances::perturbed();
    }
    let r = closed_loop(&cfg).unwrap();
    show(name, &r);
    r
}

fn env_gains() -> Gains {
    let mut g = Gains::default();
    let f = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .map(|v| v.parse::<f64>().unwrap())
            .unwrap_or(d)
    };
    g.position_gain = Vector3::repeat(f("KP", g.position_gain.x));
    g.velocity_gain = Vector3::repeat(f("KV", g.velocity_gain.x));
    g.heading_gain = f("KPSI", g.heading_gain);
    g.heading_rate_gain = f("KW", g.heading_rate_gain);
    g.gamma_bound_min = f("LMIN", g.gamma_bound_min);
    g.gamma_bound_max = f("LMAX", g.gamma_bound_max);
    g.rudder_gain = f("KR", g.rudder_gain);
    g.rudder_rate_damping = f("KRD", g.rudder_rate_damping);
    g.elevator_gain = f("KE", g.elevator_gain);
    g.elevator_rate_damping = f("KED", g.elevator_rate_damping);
    g.lateral_feedforward = f("LAT", g.lateral_feedforward);
    if std::env::var("FLOWN").is_ok() {
        g = Gains::preset(GainPreset::Flown);
    }
    g
}

#[test]
fn explore() {
    let line = load("line-0p4mps.json");
    run(
        "line nominal",
        line.clone(),
        false,
        Vector3::new(0.1, 0.1, 0.0),
    );
    run(
        "a nominal",
        load("case-a-ball.json"),
        false,
        Vector3::zeros(),
    );
    run(
        "b nominal",
        load("case-b-wall.json"),
        false,
        Vector3::zeros(),
    );
    run(
        "c nominal",
        load("case-c-waypoints.json"),
        false,
        Vector3::zeros(),
    );
    run("line perturbed", line, true, Vector3::new(0.1, 0.1, 0.0));
    let _ = Gains::preset(GainPreset::Flown);
}

#[test]
fn debug_line() {
    use fwav::control::{Controller, MeasuredState};
    use fwav::sim::{ActuatorCommand, SimConfig, Simulator, trim_hover};
    use fwav::vehicle::VehicleParams;
    let traj = load(&std::env::var("TRAJ").unwrap_or("line-0p4mps.json".into()));
    let p = VehicleParams::default();
    let mut init = trim_hover(&p, Vector3::new(0.0, 0.0, 1.0), 0.0).state;
    init.velocity = Vector3::new(0.1, 0.1, 0.0);
    let mut sim = Simulator::new(
        &p,
        SimConfig {
            control_period_s: Some(0.02),
            ..SimConfig::default()
        },
        init,
    )
    .unwrap();
    let mut c = Controller::new(traj.clone(), env_gains(), p.clone()).unwrap();
    c.begin_tracking(0.0, init.position);
    let mut cmd = ActuatorCommand::new(init.flap_hz, 0.0, 0.0);
    for k in 0..(traj.duration() * 1000.0) as usize {
        let s = *sim.state();
        if sim.control_due() {
            let m = MeasuredState {
                position: s.position,
                velocity: s.velocity,
                attitude: s.attitude,
                angular_velocity: s.angular_velocity,
            };
            let o = c.step(&m, sim.time_s());
            cmd = ActuatorCommand::new(o.flap_hz, o.rudder_rad, o.elevator_rad);
            if k % 200 == 0 {
                let d = o.diagnostics;
                let g = s.reduced_attitude();
                println!(
                    "t {:.2} p {:.3} {:.3} {:.3} v {:.2} {:.2} | psi {:.2} psid {:.2} w {:.2} wd {:.2} h {} | Gd {:.3} {:.3} {:.3} G {:.3} {:.3} {:.3} | f {:.2} r {:.2} e {:.2} | ad {:.2} {:.2} {:.2}",
                    sim.time_s(),
                    s.position.x,
                    s.position.y,
                    s.position.z,
                    s.velocity.x,
                    s.velocity.y,
                    d.heading,
                    o.reference.heading,
                    d.heading_rate,
                    d.heading_rate_desired,
                    d.hysteresis,
                    o.reference.reduced_attitude.x,
                    o.reference.reduced_attitude.y,
                    o.reference.reduced_attitude.z,
                    g.x,
                    g.y,
                    g.z,
                    o.flap_hz,
                    o.rudder_rad,
                    o.elevator_rad,
                    d.acceleration.x,
                    d.acceleration.y,
                    d.acceleration.z
                );
            }
        }
        sim.step(&cmd).unwrap();
    }
}
trait T {
    fn time_placeholder(&self) -> f64;
}
impl T for fwav::sim::SimState {
    fn time_placeholder(&self) -> f64 {
        0.0
    }
}
