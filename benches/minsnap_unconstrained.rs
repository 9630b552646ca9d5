//! Unconstrained fixed-time minimum snap (`fwav::planner::equality::solve`):
//! 3-D, degree 7, C3 at the joints, rest to rest (v = a = j = 0 at both
//! ends), seeded random waypoints and durations, M = 2, 10, 128, 1000.
//!
//! Run: `cargo bench --bench minsnap_unconstrained -- --warm-up-time 1 --measurement-time 3`.
//!
//! Each size is measured in the same group as: `banded`
//! (`equality::solve`, which takes the joint-derivative path
//! `equality::joint_derivatives` for this snap-only problem, whose
//! neighbouring durations are within 4x), `natural`
//! (`equality::natural_conditions::solve`, the path it took before, now the
//! one for wider ratios), `riccati` (`equality::riccati::solve`, the
//! recursion it used before), so the ratios are free of the machine's load
//! (the solver as it was before the small-M work is compared by running
//! this bench at an earlier revision, as BENCHMARKS.md records);
//! `banded_wide` is the same problem with durations
//! spread over 10^+-1.5 (neighbouring ratios up to ~1e3: the natural
//! path with its refinement step). Figures are in `BENCHMARKS.md`. A same-machine C++ reference of
//! MINCO's method (`benches/reference/minco_style.cpp`) runs with this
//! bench's `banded` rows from `benches/reference/run.sh`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use fwav::planner::equality::{ClosedFormProblem, natural_conditions, riccati, solve};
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
        let p = ClosedFormProblem {
            degree: 7,
            continuity: 3,
            durations: &durations,
            joints: &joints,
            start: [rest, rest, rest],
            goal: [rest, rest, rest],
            snap_weight: 1.0,
            velocity_weight: 0.0,
        };
        group.bench_with_input(BenchmarkId::new("banded", m), &p, |b, p| {
            b.iter(|| solve(black_box(p)).unwrap())
        });
        group.bench_with_input(BenchmarkId::new("natural", m), &p, |b, p| {
            b.iter(|| natural_conditions::solve(black_box(p)).unwrap())
        });
        let mut ws = riccati::Workspace::default();
        group.bench_with_input(BenchmarkId::new("riccati", m), &p, |b, p| {
            b.iter(|| riccati::solve_with(&mut ws, black_box(p)).unwrap())
        });
        // The same waypoints with durations log-uniform over 10^+-1.5
        // (neighbouring ratios up to ~1e3): the natural path with its
        // refinement step (the recursion refuses these).
        let wide: Vec<f64> = (0..m)
            .map(|_| 10f64.powf(rng.random_range(-1.5..1.5)))
            .collect();
        let pw = ClosedFormProblem {
            durations: &wide,
            ..p
        };
        group.bench_with_input(BenchmarkId::new("banded_wide", m), &pw, |b, p| {
            b.iter(|| solve(black_box(p)).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
