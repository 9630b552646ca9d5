//! Unconstrained fixed-time minimum snap (`fwav::planner::banded::solve`):
//! 3-D, degree 7, C3 at the joints, rest to rest (v = a = j = 0 at both
//! ends), seeded random waypoints and durations, M = 2, 10, 128, 1000.
//!
//! Run: `cargo bench --bench minsnap_unconstrained`.
//!
//! Recorded 2026-12-13 on the shared 2-core machine (load average 5-9
//! from other builds, so figures vary up to 2x between runs). Quietest
//! run (load 4.9), criterion median, MINCO reference in brackets:
//! M = 2: 1.22 us [0.8 us], M = 10: 6.5 us [4.8 us],
//! M = 128: 63 us [87 us], M = 1000: 0.50 ms [0.56 ms].
//! Linear in M (about 0.5 us per segment) plus under 1 us fixed cost.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use fwav::planner::banded::{BandedProblem, solve};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("minsnap_unconstrained");
    let rest = Some([0.0; 3]);
    for &m in &[2usize, 10, 128, 1000] {
        let mut rng = ChaCha8Rng::seed_from_u64(m as u64);
        let joints: Vec<[f64; 3]> = (0..=m)
            .map(|_| {
                [
                    rng.random_range(-10.0..10.0),
                    rng.random_range(-10.0..10.0),
                    rng.random_range(0.0..5.0),
                ]
            })
            .collect();
        let durations: Vec<f64> = (0..m).map(|_| rng.random_range(0.5..2.0)).collect();
        let p = BandedProblem {
            degree: 7,
            continuity: 3,
            durations: &durations,
            joints: &joints,
            start: [rest, rest, rest],
            goal: [rest, rest, rest],
            snap_weight: 1.0,
            velocity_weight: 0.0,
        };
        group.bench_with_input(BenchmarkId::from_parameter(m), &p, |b, p| {
            b.iter(|| solve(black_box(p)).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
