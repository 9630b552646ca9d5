//! Criterion benches: one controller step (the default gains, and the same
//! gains with the disturbance observer and the hover damping off, as a
//! same-run baseline for their cost), and a full 30 s closed-loop flight
//! (simulator 1 kHz, control 50 Hz, motion capture 100 Hz).

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use fwav::control::flight::{BodyRate, FlightConfig, Sensing, closed_loop};
use fwav::control::{
    Controller, EstimatorConfig, EstimatorInput, Gains, MeasuredState, StateEstimator,
};
use fwav::trajectory::{Segment, Trajectory};
use fwav::vehicle::VehicleParams;
use nalgebra::{UnitQuaternion, Vector3};

fn line(duration: f64) -> Arc<Trajectory> {
    Arc::new(
        Trajectory::new(vec![Segment::new(
            duration,
            [vec![0.0, 0.4], vec![0.0, 0.05, 0.01], vec![0.0]],
        )])
        .unwrap(),
    )
}

fn bench_step_with(c: &mut Criterion, name: &str, gains: Gains) {
    let mut ctl = Controller::new(line(1e6), gains, VehicleParams::default()).unwrap();
    let mut s = MeasuredState {
        position: Vector3::new(0.0, 0.0, 1.0),
        velocity: Vector3::new(0.35, 0.02, 0.01),
        attitude: UnitQuaternion::from_euler_angles(0.05, -0.1, 0.2),
        angular_velocity: Vector3::new(0.1, -0.2, 0.05),
    };
    ctl.step(&s, 0.0);
    ctl.begin_tracking(0.0, s.position);
    let mut t = 0.0;
    c.bench_function(name, |b| {
        b.iter(|| {
            t += 0.02;
            s.position.x = 0.4 * t - 0.03;
            black_box(ctl.step(black_box(&s), t))
        })
    });
}

fn bench_step(c: &mut Criterion) {
    bench_step_with(c, "controller_step_tracking", Gains::default());
    bench_step_with(
        c,
        "controller_step_tracking_observer_off",
        Gains {
            disturbance_observer_bandwidth_rad_per_s: 0.0,
            hover_velocity_gain: 0.0,
            ..Gains::default()
        },
    );
}

/// One pose through the state estimator (position and attitude filters).
fn bench_estimator(c: &mut Criterion) {
    let mut e = StateEstimator::new(EstimatorConfig::default()).unwrap();
    let q = UnitQuaternion::from_euler_angles(0.05, -0.1, 0.2);
    let mut t = 0.0;
    c.bench_function("estimator_update", |b| {
        b.iter(|| {
            t += 0.01;
            let p = Vector3::new(0.4 * t, 0.01, 1.0);
            black_box(e.update(black_box(t), black_box(p), black_box(q)))
        })
    });
    // the model-aided preset: the same pose update with the model
    // acceleration input (actuator model, thrust, drag, d_hat) and the
    // torque model of the attitude filter (servos, tail, wind vane, Euler)
    let mut m =
        StateEstimator::with_vehicle(EstimatorConfig::model_aided(), &VehicleParams::default())
            .unwrap();
    m.set_input(EstimatorInput {
        flap_command_hz: 11.0,
        disturbance_m_per_s2: Vector3::new(0.1, -0.2, 0.05),
        rudder_command_rad: 0.05,
        elevator_command_rad: -0.02,
    });
    let mut t = 0.0;
    c.bench_function("estimator_update_model_aided", |b| {
        b.iter(|| {
            t += 0.01;
            let p = Vector3::new(0.4 * t, 0.01, 1.0);
            black_box(m.update(black_box(t), black_box(p), black_box(q)))
        })
    });
}

fn bench_flight(c: &mut Criterion) {
    let mut cfg = FlightConfig::new(line(26.0));
    cfg.stabilise_s = 3.0;
    cfg.hold_s = 1.0; // 30 s in all
    let mut g = c.benchmark_group("closed_loop");
    g.sample_size(10);
    g.bench_function("flight_30s_sim1k_ctl50_mocap100", |b| {
        b.iter(|| black_box(closed_loop(black_box(&cfg)).unwrap()))
    });
    let mut est = cfg.clone();
    est.sensing = Sensing::Estimator {
        config: EstimatorConfig::default(),
        body_rate: BodyRate::Estimated,
    };
    g.bench_function("flight_30s_sim1k_ctl50_mocap100_estimator", |b| {
        b.iter(|| black_box(closed_loop(black_box(&est)).unwrap()))
    });
    let mut aided = cfg.clone();
    aided.sensing = Sensing::Estimator {
        config: EstimatorConfig::model_aided(),
        body_rate: BodyRate::Estimated,
    };
    g.bench_function("flight_30s_sim1k_ctl50_mocap100_model_aided", |b| {
        b.iter(|| black_box(closed_loop(black_box(&aided)).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench_step, bench_estimator, bench_flight);
criterion_main!(benches);
