//! `TrackingAccumulator::push` and a good-state `Session::on_state` do not
//! allocate, with the states as sent and with server-side estimation from
//! poses only. Checked with a counting global allocator that counts each
//! thread's allocations apart, so the other tests of this binary, running on
//! their own threads meanwhile, do not disturb the count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Arc;

use fwav::control::EstimatorConfig;
use fwav::control::{Controller, GainPreset, Gains};
use fwav::metrics::TrackingAccumulator;
use fwav::session::{BodyRate, OutputKind, Session, SessionConfig, StateEstimation, StateSample};
use fwav::trajectory::{Segment, Trajectory};
use fwav::vehicle::VehicleParams;
use nalgebra::{Quaternion, Vector3};

struct Counting;

thread_local! {
    // const-initialised and without a destructor: reading it never
    // allocates, so the allocator may use it
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

/// Allocations made so far on the calling thread.
fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // try_with: the slot may be gone while a thread is being torn down
        let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn push_and_good_state_steps_do_not_allocate() {
    let mut acc = TrackingAccumulator::new();
    let before = allocs();
    for k in 0..1000 {
        let t = 0.01 * k as f64;
        acc.push(
            t,
            Vector3::new(0.4 * t, 0.0, 1.0),
            Vector3::new(0.4, 0.05 * t.sin(), 0.0),
            Vector3::new(0.4 * t - 0.02, 0.01, 1.0),
        );
    }
    let r = acc.report();
    assert_eq!(allocs(), before, "push allocated");
    assert_eq!(r.sample_count, 1000);

    let line = Trajectory::new(vec![Segment::new(
        20.0,
        [vec![0.0, 0.4], vec![0.0], vec![0.0]],
    )])
    .unwrap();
    let mut config = SessionConfig::new(line.clone());
    config.output.kind = OutputKind::Pwm;
    let controller = Controller::new(
        Arc::new(line.clone()),
        Gains::preset(GainPreset::Paper),
        VehicleParams::default(),
    )
    .unwrap();
    let mut session = Session::new(config, controller);
    let state = |k: u64| {
        let t = 0.02 * k as f64;
        StateSample {
            sequence: k,
            sample_time_s: t,
            position: Some(Vector3::new(0.4 * t - 0.03, 0.01, 1.0)),
            velocity: Some(Vector3::new(0.4, 0.0, 0.0)),
            attitude: Some(Quaternion::new(1.0, 0.0, 0.0, 0.0)),
            angular_velocity: Some(Vector3::zeros()),
        }
    };
    // Warm-up (first step), then count.
    session.on_state(&state(0));
    let before = allocs();
    for k in 1..500 {
        let out = session.on_state(&state(k));
        assert!(out.command.failsafe_reason.is_empty());
    }
    assert_eq!(allocs(), before, "a good-state step allocated");

    // Server-side estimation (model-aided, body rate estimated): poses only.
    let mut config = SessionConfig::new(line.clone());
    config.output.kind = OutputKind::Pwm;
    let mut est = EstimatorConfig::model_aided();
    est.period_s = 0.02;
    config.state_estimation = StateEstimation::Estimator {
        config: est,
        body_rate: BodyRate::Estimated,
    };
    let controller = Controller::new(
        Arc::new(line),
        Gains::preset(GainPreset::Paper),
        VehicleParams::default(),
    )
    .unwrap();
    let mut session = Session::new(config, controller);
    let pose = |k: u64| StateSample {
        velocity: None,
        angular_velocity: None,
        ..state(k)
    };
    session.on_state(&pose(0));
    let before = allocs();
    for k in 1..500 {
        let out = session.on_state(&pose(k));
        assert!(
            out.command.failsafe_reason.is_empty(),
            "{}",
            out.command.failsafe_reason
        );
    }
    assert_eq!(
        allocs(),
        before,
        "a good-state step with server-side estimation allocated"
    );
}
