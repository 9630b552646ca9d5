//! Planner benches: unconstrained fixed-time minimum snap (3-D, degree 7,
//! C3, rest to rest, random waypoints) for M = 2, 10, 128, 1000 through
//! `plan` (validation + banded solve + certificate) and through the bare
//! equality-only solve; and the paper's constrained cases, certified.
//!
//! Run: `cargo bench --bench planner -- --warm-up-time 1 --measurement-time 3`
//!
//! Figures (2026-12-13, the shared 2-core machine with other engineers
//! compiling, so upper bounds; criterion median):
//!
//! | bench | M=2 | M=10 | M=128 | M=1000 |
//! |---|---|---|---|---|
//! | unconstrained_banded_solve_only (solve only) | 1.13 us | 5.30 us | 61.3 us | 0.484 ms |
//! | unconstrained_plan_certified (validate + solve + exact certificate) | 61.9 us | 224 us | 2.77 ms | 21.4 ms |
//! | MINCO reference (issue) | 0.8 us | 4.8 us | 87 us | 0.56 ms |
//!
//! The certificate (exact extrema of speeds, acceleration and heading rate
//! by Bernstein root isolation, ~21 us per segment) dominates `plan`.
//!
//! Paper cases: `cargo bench --bench planner -- paper_cases --warm-up-time 1
//! --measurement-time 3` runs `paper_cases_certified` (`plan`). Before each
//! case it prints a `work` line (SCP iterations, QPs, dual active-set
//! solves, clarabel solves, IPM iterations, time in clarabel, cost) from
//! the plan's report (`PlanReport::work`). The earlier loops (rounds 1-6 and the first
//! fixed schedule, "baseline" below) are no longer in the tree: to compare
//! with one, run this bench at revision a914879, whose `paper_cases_certified_*`
//! groups ran them through `plan_with` and its `Strategy` presets, in the
//! same sitting.
//!
//! Figures (2026-12-14 00:03 UTC, load 1.2-1.4, the first two groups of the
//! same binary; baseline from the full run at load 3.4-5.1):
//!
//! | paper case, certified, in process | baseline | round 1 | `plan` |
//! |---|---|---|---|
//! | case (a) ball (deg 6, authors' setup; 3 SCP iterations) | 44.6 ms | 14.3 ms | 5.52 ms |
//! | case (b) wall (2 cylinders; 10 iterations, converged) | 97.3 ms | 22.4 ms | 13.9 ms |
//! | case (c) waypoints (equality only) | 0.253 ms | - | 0.285 ms |
//! | line | - | - | 0.013 ms |
//! | case (a), default degree 9, allocated time, margin 0.05 | 240 ms | 60.0 ms | 19.5 ms |
//!
//! The 2 ms target is met for (c) only; for (b) clarabel is now less than
//! half of a plan (the plane search and the per-iteration certificate are
//! the rest); see BENCHMARKS.md.
//!
//! Fourth round (2026-12-17 18:13 UTC, load 1.2-1.5, `plan` / round 2 loop
//! in the same run): (a) 7.30 / 7.67 ms, (b) 12.2 / 17.9 ms, (c) 0.282 ms,
//! (a)-default 19.0 / 22.9 ms, (c) heading-limited 24.2 / 32.4 ms;
//! unconstrained certified plan M = 2, 10, 128, 1000: 32.4 us, 83.6 us,
//! 0.725 ms, 5.69 ms (the certificate speed-up; details in BENCHMARKS.md).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use fwav::api::convert::planning::request_from_pb;
use fwav::api::pb;
use fwav::planner::{PlanRequest, Waypoint, plan};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};

fn random_request(m: usize) -> PlanRequest {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(m as u64);
    let mut p = |_: usize| {
        Vector3::new(
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..5.0),
            rng.random_range(0.0..3.0),
        )
    };
    let mut req = PlanRequest::rest_to_rest(p(0), p(0));
    req.waypoints = (1..m)
        .map(|i| Waypoint {
            position: p(i),
            time: None,
        })
        .collect();
    req.durations = vec![1.0; m];
    req
}

fn unconstrained(c: &mut Criterion) {
    let mut g = c.benchmark_group("unconstrained_plan_certified");
    for m in [2usize, 10, 128, 1000] {
        let req = random_request(m);
        assert!(plan(&req).unwrap().ok().is_some());
        g.bench_with_input(BenchmarkId::from_parameter(m), &req, |b, r| {
            b.iter(|| plan(black_box(r)).unwrap())
        });
    }
    g.finish();
    let mut g = c.benchmark_group("unconstrained_banded_solve_only");
    for m in [2usize, 10, 128, 1000] {
        let req = random_request(m);
        let mut joints = vec![[
            req.start.position.x,
            req.start.position.y,
            req.start.position.z,
        ]];
        joints.extend(
            req.waypoints
                .iter()
                .map(|w| [w.position.x, w.position.y, w.position.z]),
        );
        joints.push([
            req.goal.position.x,
            req.goal.position.y,
            req.goal.position.z,
        ]);
        let z = Some([0.0; 3]);
        let durations = req.durations.clone();
        g.bench_function(BenchmarkId::from_parameter(m), |b| {
            b.iter(|| {
                let p = fwav::planner::equality::ClosedFormProblem {
                    degree: 7,
                    continuity: 3,
                    durations: &durations,
                    joints: &joints,
                    start: [z, z, z],
                    goal: [z, z, z],
                    snap_weight: 1.0,
                    velocity_weight: 0.0,
                };
                fwav::planner::equality::solve(black_box(&p)).unwrap()
            })
        });
    }
    g.finish();
}

fn example(name: &str) -> PlanRequest {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name);
    let req: pb::PlanTrajectoryRequest =
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    request_from_pb(&req).unwrap()
}

/// Plans once and prints the QP work (QP calls, clarabel solves,
/// IPM iterations, time inside clarabel) and the cost, so the bench output
/// says where a figure comes from.
fn report_work(label: &str, name: &str, req: &PlanRequest) {
    let out = plan(req).unwrap();
    let p = out.ok().unwrap_or_else(|| panic!("{label} {name}: not OK"));
    let w = &p.report.work;
    eprintln!(
        "work {label} {name}: {} SCP iterations, {} QPs, {} dual active-set solves ({} steps, {:.3} ms), {} clarabel solves, {} IPM iterations, {:.3} ms in clarabel, cost {:.9}",
        p.report.iterations,
        w.qps,
        w.dual_solves,
        w.dual_steps,
        w.dual_time_s * 1e3,
        w.clarabel_solves,
        w.ipm_iterations,
        w.clarabel_time_s * 1e3,
        p.report.cost
    );
}

fn constrained(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_cases_certified");
    g.sample_size(20);
    for name in [
        "case-a-ball",
        "case-b-wall",
        "case-c-waypoints",
        "line",
        "case-a-default",
        "case-c-heading-limited",
    ] {
        let req = example(&format!("{name}.json"));
        assert!(plan(&req).unwrap().ok().is_some(), "{name}");
        report_work("plan", name, &req);
        g.bench_with_input(BenchmarkId::from_parameter(name), &req, |b, r| {
            b.iter(|| plan(black_box(r)).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, unconstrained, constrained);
criterion_main!(benches);
