//! Simulator benches: one RK4 step of the full model, and a 30 s flight at
//! 1 kHz (30 000 steps) with every disturbance and 100 Hz motion capture on.
//!
//! Run: `cargo bench --bench sim`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use fwav::sim::{
    ActuatorCommand, DragModel, MotionCapture, MotionCaptureConfig, SimConfig, Simulator,
    WindConfig, trim_steady_flight,
};
use fwav::vehicle::VehicleParams;
use nalgebra::Vector3;

fn disturbed() -> SimConfig {
    SimConfig {
        control_period_s: Some(0.02),
        wind: WindConfig {
            steady_m_per_s: Vector3::new(0.2, 0.1, 0.0),
            gust_std_m_per_s: 0.2,
            gust_time_constant_s: 1.0,
            vertical_gusts: true,
        },
        parameter_mismatch: 0.1,
        seed: 1,
        ..SimConfig::default()
    }
}

fn bench_step(c: &mut Criterion) {
    let p = VehicleParams::default();
    let trim = trim_steady_flight(
        &p,
        DragModel::Body,
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(0.5, 0.0, 0.0),
        Vector3::zeros(),
    )
    .unwrap();
    let mut sim = Simulator::new(&p, SimConfig::default(), trim.state).unwrap();
    c.bench_function("sim/step_full_model", |b| {
        b.iter(|| {
            sim.step(black_box(&trim.command)).unwrap();
        })
    });
    let mut sim = Simulator::new(&p, disturbed(), trim.state).unwrap();
    c.bench_function("sim/step_with_gusts", |b| {
        b.iter(|| {
            sim.step(black_box(&trim.command)).unwrap();
        })
    });
}

fn bench_flight(c: &mut Criterion) {
    let p = VehicleParams::default();
    let trim = Simulator::trim_hover(&p, Vector3::new(0.0, 0.0, 1.0));
    let mocap_cfg = MotionCaptureConfig {
        position_noise_m: 5e-4,
        attitude_noise_rad: 5e-3,
        latency_s: 0.01,
        seed: 1,
        ..MotionCaptureConfig::default()
    };
    let mut group = c.benchmark_group("sim");
    group.sample_size(20);
    group.bench_function("flight_30s_1khz", |b| {
        b.iter(|| {
            let mut sim = Simulator::new(&p, disturbed(), trim.state).unwrap();
            let mut mocap = MotionCapture::new(mocap_cfg).unwrap();
            let mut cmd = trim.command;
            let mut z = 1.0;
            for _ in 0..30_000 {
                if sim.control_due() {
                    // Stand-in controller: altitude hold, sinusoidal surfaces.
                    let t = sim.time_s();
                    cmd = ActuatorCommand::new(
                        trim.command.flap_hz + 2.0 * (1.0 - z),
                        0.05 * (2.0 * t).sin(),
                        0.05 * (3.0 * t).sin(),
                    );
                }
                sim.step(&cmd).unwrap();
                if let Some(m) = mocap.update(sim.time_s(), sim.state()) {
                    z = m.position.z;
                }
            }
            black_box(*sim.state())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_step, bench_flight);
criterion_main!(benches);
