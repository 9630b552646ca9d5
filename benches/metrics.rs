//! Per-sample cost of the tracking metrics and of one TrackControl session
//! step (state validation + controller step + output mapping + metrics),
//! without transport.
//!
//! Run: `cargo bench --bench metrics`.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use fwav::control::{Controller, GainPreset, Gains};
use fwav::metrics::TrackingAccumulator;
use fwav::session::{OutputKind, Session, SessionConfig, StateSample};
use fwav::trajectory::{Segment, Trajectory};
use fwav::vehicle::VehicleParams;
use nalgebra::{Quaternion, Vector3};

fn bench(c: &mut Criterion) {
    c.bench_function("metrics push (one sample)", |b| {
        let mut acc = TrackingAccumulator::new();
        let mut t: f64 = 0.0;
        b.iter(|| {
            t += 0.01;
            let v = Vector3::new(0.4, 0.1 * t.sin(), 0.0);
            black_box(acc.push(
                t,
                black_box(Vector3::new(0.4 * t, 0.0, 1.0)),
                v,
                black_box(Vector3::new(0.4 * t - 0.05, 0.02, 1.01)),
            ));
        });
        black_box(acc.report());
    });

    c.bench_function(
        "session on_state (controller + PWM mapping + metrics)",
        |b| {
            let line = Trajectory::new(vec![Segment::new(
                1e6,
                [vec![0.0, 0.4], vec![0.0], vec![0.0]],
            )])
            .unwrap();
            let mut config = SessionConfig::new(line.clone());
            config.output.kind = OutputKind::Pwm;
            let controller = Controller::new(
                Arc::new(line),
                Gains::preset(GainPreset::Paper),
                VehicleParams::default(),
            )
            .unwrap();
            let mut session = Session::new(config, controller);
            let mut k = 0u64;
            b.iter(|| {
                k += 1;
                let t = 0.02 * k as f64;
                let s = StateSample {
                    sequence: k,
                    sample_time_s: t,
                    position: Some(Vector3::new(0.4 * t - 0.03, 0.01 * t.sin(), 1.0)),
                    velocity: Some(Vector3::new(0.4, 0.0, 0.0)),
                    attitude: Some(Quaternion::new(0.999, 0.0, 0.03, 0.0).normalize()),
                    angular_velocity: Some(Vector3::new(0.0, 0.01, 0.0)),
                };
                black_box(session.on_state(black_box(&s)));
            });
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
