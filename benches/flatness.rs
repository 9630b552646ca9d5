//! Flatness samples per second on one core.
//!
//! `cargo bench --bench flatness`. Throughput is reported in elements
//! (flatness samples) per second; each sample includes the trajectory
//! evaluation (locate + 3 x 5 polynomial derivatives) and the full map.
//!
//! Two clocks: group `flatness` is criterion's wall clock; group
//! `flatness_cpu` measures the benchmark thread's own CPU time
//! (`CLOCK_THREAD_CPUTIME_ID`), which is the one-core figure when the
//! machine is shared (wall time then includes time spent descheduled).

use std::hint::black_box;
use std::path::PathBuf;

use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fwav::flatness::{
    FlatnessOptions, FlatnessSample, HeadingState, evaluate_into, evaluate_sample,
};
use fwav::trajectory::{Segment, Trajectory};
use fwav::vehicle::VehicleParams;

/// Case (c) (3 degree-6 segments, 12 s) when the data is present, else an
/// equivalent synthetic 3-segment trajectory.
fn trajectory() -> Trajectory {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    for p in [
        root.join("../shared/data/trajectories/case-c-waypoints.json"),
        root.join("../../shared/data/trajectories/case-c-waypoints.json"),
    ] {
        if let Ok(text) = std::fs::read_to_string(&p) {
            let t: fwav::api::pb::Trajectory = serde_json::from_str(&text).expect("valid JSON");
            return fwav::api::convert::trajectory_from_pb(&t).expect("valid trajectory");
        }
    }
    let seg = |s: f64| {
        Segment::new(
            4.0,
            [
                vec![1.5 * s, 0.1, -0.6, 0.13, 0.004, -0.003, 0.0002],
                vec![0.0, 0.2, -0.08, 0.08, 0.008, -0.006, 0.0005],
                vec![0.0, 0.0, 0.01, -0.002, 0.0, 0.0, 0.0],
            ],
        )
    };
    Trajectory::new(vec![seg(1.0), seg(-0.5), seg(0.5)]).unwrap()
}

/// CPU time of the calling thread.
struct ThreadCpuTime;

fn thread_cpu_now() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

static WALL: WallTime = WallTime;

impl Measurement for ThreadCpuTime {
    type Intermediate = Duration;
    type Value = Duration;
    fn start(&self) -> Duration {
        thread_cpu_now()
    }
    fn end(&self, i: Duration) -> Duration {
        thread_cpu_now() - i
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, v: &Duration) -> f64 {
        v.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        // nanoseconds, like the wall clock
        WALL.formatter()
    }
}

fn bench_cpu(c: &mut Criterion<ThreadCpuTime>) {
    let traj = trajectory();
    let p = VehicleParams::default();
    let opts = FlatnessOptions::default();
    const N: usize = 12_000;
    let times: Vec<f64> = (0..N)
        .map(|k| k as f64 * traj.duration() / (N - 1) as f64)
        .collect();
    let mut g = c.benchmark_group("flatness_cpu");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("evaluate_into_12k_samples", |b| {
        let mut out: Vec<FlatnessSample> = Vec::with_capacity(N);
        b.iter(|| {
            evaluate_into(&traj, black_box(&times), &p, &opts, &mut out);
            black_box(out.last().map(|s| s.rudder_rad))
        })
    });
    g.bench_function("trajectory_eval_only_12k", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &t in black_box(&times) {
                acc += traj.eval(t).snap.x;
            }
            black_box(acc)
        })
    });
    g.finish();
}

fn bench(c: &mut Criterion) {
    let traj = trajectory();
    let p = VehicleParams::default();
    let opts = FlatnessOptions::default();
    const N: usize = 12_000; // 12 s at 1 kHz
    let times: Vec<f64> = (0..N)
        .map(|k| k as f64 * traj.duration() / (N - 1) as f64)
        .collect();
    let mut g = c.benchmark_group("flatness");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("evaluate_into_12k_samples", |b| {
        let mut out: Vec<FlatnessSample> = Vec::with_capacity(N);
        b.iter(|| {
            evaluate_into(&traj, black_box(&times), &p, &opts, &mut out);
            black_box(out.last().map(|s| s.rudder_rad))
        })
    });
    g.bench_function("evaluate_sample_loop_12k", |b| {
        b.iter(|| {
            let mut h = HeadingState::new(&opts);
            let mut acc = 0.0;
            for &t in black_box(&times) {
                let s = evaluate_sample(&traj.eval(t), &p, &opts, &mut h);
                acc += s.rudder_rad + s.elevator_rad + s.flap_frequency_hz;
            }
            black_box(acc)
        })
    });
    g.bench_function("trajectory_eval_only_12k", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &t in black_box(&times) {
                acc += traj.eval(t).snap.x;
            }
            black_box(acc)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = bench_cpu
}
criterion_main!(benches, cpu_benches);
