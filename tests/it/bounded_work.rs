//! Bounded work against the real server on loopback: deadlines
//! (`grpc-timeout` and the server's call timeout) answered with
//! DEADLINE_EXCEEDED promptly, abandoned calls that free their slot, the
//! concurrency limit's bounded queue (RESOURCE_EXHAUSTED beyond it), the
//! cost model (refusals naming the field; published limits equal to what is
//! enforced, at the limit accepted, one over refused), and the planner's
//! budget: interrupted mid-loop, and bit-identical answers while it lasts.
//!
//! The timing bounds are generous for a shared 2-core machine running a
//! debug-profile build; the figures are printed (`--nocapture`) and the
//! release figures are in BENCHMARKS.md ("Bounded work").

use crate::util;

use std::time::{Duration, Instant};

use fwav::api::convert::planning::{request_from_pb, response_to_pb, v3};
use fwav::api::planning::check_limits;
use fwav::api::work::WorkLimits;
use fwav::api::{ServerLimits, pb};
use fwav::budget::{Budget, GapProbe, Interrupted};
use fwav::planner::{self, PlanError};
use fwav::server::ServerConfig;
use tonic::Code;

/// A tiny plan that answers at once.
fn quick_plan() -> pb::PlanTrajectoryRequest {
    pb::PlanTrajectoryRequest {
        start: Some(pb::BoundaryState {
            position_m: Some(v3(0.0, 0.0, 0.0)),
            ..Default::default()
        }),
        goal: Some(pb::BoundaryState {
            position_m: Some(v3(1.0, 0.0, 0.0)),
            ..Default::default()
        }),
        segment_durations_s: vec![2.0],
        ..Default::default()
    }
}

fn with_timeout<T>(msg: T, timeout: Duration) -> tonic::Request<T> {
    let mut r = tonic::Request::new(msg);
    r.set_timeout(timeout);
    r
}

fn config(max_concurrent: usize, max_queued: usize) -> ServerConfig {
    ServerConfig {
        work: WorkLimits {
            call_timeout: Duration::from_secs(30),
            max_concurrent,
            max_queued,
        },
        ..ServerConfig::default()
    }
}

fn example(name: &str) -> pb::PlanTrajectoryRequest {
    let p = util::root().join("examples").join(name);
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[tokio::test]
async fn a_100_ms_grpc_timeout_ends_with_deadline_exceeded_promptly() {
    let t = util::spawn_server_with(config(1, 1)).await;
    let mut c = t.planning().await;
    let slow = util::slow_plan();
    // warm the connection (the first call's set-up is not the server's work)
    c.plan_trajectory(quick_plan()).await.unwrap();
    let mut worst = Duration::ZERO;
    for _ in 0..3 {
        let t0 = Instant::now();
        let e = c
            .plan_trajectory(with_timeout(slow.clone(), Duration::from_millis(100)))
            .await
            .unwrap_err();
        let el = t0.elapsed();
        assert_eq!(e.code(), Code::DeadlineExceeded, "{e:?}");
        assert!(e.message().contains("deadline"), "{}", e.message());
        worst = worst.max(el);
        // The abandoned work stops by itself at its next budget check: the
        // single slot is free again for the next call, which waits in the
        // queue at most until then.
        let t1 = Instant::now();
        let ok = c
            .plan_trajectory(with_timeout(quick_plan(), Duration::from_secs(5)))
            .await
            .unwrap()
            .into_inner();
        assert_eq!(ok.status, pb::PlanStatus::Ok as i32);
        let freed = t1.elapsed();
        println!("deadline 100 ms: answered after {el:?}; next call answered after {freed:?}");
        assert!(
            freed < Duration::from_millis(500),
            "slot freed after {freed:?}"
        );
    }
    assert!(worst < Duration::from_millis(150), "worst {worst:?}");
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn the_server_call_timeout_bounds_calls_without_grpc_timeout() {
    let mut cfg = config(2, 2);
    cfg.work.call_timeout = Duration::from_millis(200);
    let t = util::spawn_server_with(cfg).await;
    let mut c = t.planning().await;
    c.plan_trajectory(quick_plan()).await.unwrap();
    let t0 = Instant::now();
    let e = c.plan_trajectory(util::slow_plan()).await.unwrap_err();
    let el = t0.elapsed();
    println!("call timeout 200 ms: answered after {el:?}");
    assert_eq!(e.code(), Code::DeadlineExceeded, "{e:?}");
    assert!(
        el >= Duration::from_millis(180) && el < Duration::from_millis(250),
        "{el:?}"
    );
    // a client's longer grpc-timeout does not extend it
    let t0 = Instant::now();
    let e = c
        .plan_trajectory(with_timeout(util::slow_plan(), Duration::from_secs(10)))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::DeadlineExceeded);
    assert!(
        t0.elapsed() < Duration::from_millis(250),
        "{:?}",
        t0.elapsed()
    );
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_dropped_call_frees_its_slot() {
    // one slot, no queue: a second call while the slot is busy is shed
    let t = util::spawn_server_with(config(1, 0)).await;
    let mut c = t.planning().await;
    c.plan_trajectory(quick_plan()).await.unwrap();
    let mut slow_client = c.clone();
    let slow = tokio::spawn(async move { slow_client.plan_trajectory(util::slow_plan()).await });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let busy = c.plan_trajectory(quick_plan()).await.unwrap_err();
    assert_eq!(busy.code(), Code::ResourceExhausted, "{busy:?}");
    // the client goes away: the handler's future is dropped, its guard
    // cancels the budget and the planner stops at its next check
    slow.abort();
    let dropped = Instant::now();
    let freed = loop {
        match c.plan_trajectory(quick_plan()).await {
            Ok(r) => {
                assert_eq!(r.into_inner().status, pb::PlanStatus::Ok as i32);
                break dropped.elapsed();
            }
            Err(e) => {
                assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
                assert!(
                    dropped.elapsed() < Duration::from_secs(2),
                    "slot never freed"
                );
                tokio::time::sleep(Duration::from_millis(2)).await;
            }
        }
    };
    println!("dropped call: slot free again after {freed:?}");
    assert!(freed < Duration::from_millis(500), "{freed:?}");
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn calls_beyond_the_slots_and_the_queue_are_shed_at_once() {
    let t = util::spawn_server_with(config(1, 1)).await;
    let mut c = t.planning().await;
    let mut f = t.flatness().await;
    c.plan_trajectory(quick_plan()).await.unwrap();
    let spawn_slow = |mut c: pb::planning_service_client::PlanningServiceClient<_>| {
        tokio::spawn(async move {
            c.plan_trajectory(with_timeout(util::slow_plan(), Duration::from_secs(20)))
                .await
        })
    };
    let working = spawn_slow(c.clone());
    tokio::time::sleep(Duration::from_millis(200)).await;
    let queued = spawn_slow(c.clone());
    tokio::time::sleep(Duration::from_millis(200)).await;
    // slot and queue full: every CPU-heavy RPC is shed at once
    let t0 = Instant::now();
    let e = c.plan_trajectory(quick_plan()).await.unwrap_err();
    let shed_after = t0.elapsed();
    assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
    let e = f
        .evaluate_flatness(pb::EvaluateFlatnessRequest {
            trajectory: Some(line_trajectory(2)),
            sampling: Some(pb::Sampling {
                rate_hz: 10.0,
                start_s: None,
                end_s: None,
            }),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
    println!("shed after {shed_after:?}");
    assert!(shed_after < Duration::from_millis(100), "{shed_after:?}");
    // a waiter gives up at its own deadline
    working.abort();
    queued.abort();
    // (GetServerInfo is not limited)
    let mut i = t.info().await;
    i.get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_queued_call_gives_up_at_its_deadline() {
    let t = util::spawn_server_with(config(1, 4)).await;
    let mut c = t.planning().await;
    c.plan_trajectory(quick_plan()).await.unwrap();
    let mut sc = c.clone();
    let working = tokio::spawn(async move {
        sc.plan_trajectory(with_timeout(util::slow_plan(), Duration::from_secs(20)))
            .await
    });
    tokio::time::sleep(Duration::from_millis(200)).await;
    let t0 = Instant::now();
    let e = c
        .plan_trajectory(with_timeout(quick_plan(), Duration::from_millis(100)))
        .await
        .unwrap_err();
    let el = t0.elapsed();
    println!("queued call with a 100 ms deadline: answered after {el:?}");
    assert_eq!(e.code(), Code::DeadlineExceeded, "{e:?}");
    assert!(el < Duration::from_millis(150), "{el:?}");
    working.abort();
    t.server.shutdown().await.unwrap();
}

/// A straight line as `segments` segments of 1 s, coefficients of degree 1.
fn line_trajectory(segments: usize) -> pb::Trajectory {
    pb::Trajectory {
        segments: (0..segments)
            .map(|i| pb::PolynomialSegment {
                duration_s: 1.0,
                x: vec![i as f64, 1.0],
                y: vec![],
                z: vec![1.0],
            })
            .collect(),
    }
}

fn flatness_request(traj: pb::Trajectory) -> pb::EvaluateFlatnessRequest {
    pb::EvaluateFlatnessRequest {
        trajectory: Some(traj),
        sampling: Some(pb::Sampling {
            rate_hz: 10.0,
            start_s: None,
            end_s: None,
        }),
        ..Default::default()
    }
}

async fn published_limits(t: &util::TestServer) -> pb::ServerLimits {
    let mut i = t.info().await;
    i.get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner()
        .limits
        .unwrap()
}

#[tokio::test]
async fn published_limits_are_the_enforced_ones() {
    // The defaults: GetServerInfo's max_waypoints is accepted, one more is
    // refused (it said 10000 and refused 10000 before).
    let t = util::spawn_server().await;
    let l = published_limits(&t).await;
    let defaults = ServerLimits::default();
    assert_eq!(l.max_waypoints, 9_999);
    assert_eq!(l.max_coefficients_per_segment, 16);
    assert_eq!(
        l.max_plan_constraint_units as usize,
        defaults.max_plan_constraint_units
    );
    assert_eq!(l.max_concurrent_work as usize, fwav::api::work::cores());
    assert_eq!(l.call_timeout_s, 30.0);
    let mut req = quick_plan();
    req.segment_durations_s.clear();
    req.waypoints = vec![
        pb::Waypoint {
            position_m: Some(v3(0.5, 0.0, 0.0)),
            time_s: None
        };
        l.max_waypoints as usize
    ];
    check_limits(&req, &defaults).expect("published max_waypoints is accepted");
    req.waypoints.push(req.waypoints[0]);
    let e = check_limits(&req, &defaults).unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "waypoints");
    assert!(
        e.message()
            .contains(&format!("at most {}", l.max_waypoints))
    );

    // Coefficients per segment over the wire: at the limit accepted, one
    // over refused naming the axis of the segment.
    let mut f = t.flatness().await;
    let n = l.max_coefficients_per_segment as usize;
    let mut traj = line_trajectory(3);
    traj.segments[1].y = vec![0.0; n];
    f.evaluate_flatness(flatness_request(traj.clone()))
        .await
        .expect("max_coefficients_per_segment is accepted");
    traj.segments[1].y.push(0.0);
    let e = f
        .evaluate_flatness(flatness_request(traj.clone()))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert_eq!(util::violations(&e)[0].0, "trajectory.segments[1].y");
    // the same for the other trajectory-carrying RPCs
    let mut s = t.simulation().await;
    let e = s
        .simulate_flight(pb::SimulateFlightRequest {
            trajectory: Some(traj.clone()),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "trajectory.segments[1].y");
    let mut ev = t.evaluation().await;
    let e = ev
        .evaluate_tracking(pb::EvaluateTrackingRequest {
            trajectory: Some(traj),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "trajectory.segments[1].y");
    // the 10^6-coefficient segment is refused at once
    let mut huge = line_trajectory(1);
    huge.segments[0].x = vec![0.0; 1_000_000];
    let t0 = Instant::now();
    let e = f
        .evaluate_flatness(flatness_request(huge))
        .await
        .unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "trajectory.segments[0].x");
    assert!(t0.elapsed() < Duration::from_secs(2), "{:?}", t0.elapsed());
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn small_configured_limits_are_published_and_enforced_over_the_wire() {
    let mut cfg = ServerConfig::default();
    cfg.limits.max_segments = 40;
    cfg.limits.max_waypoints = 100; // more than the segments allow
    cfg.limits.max_plan_constraint_units = 20;
    let t = util::spawn_server_with(cfg).await;
    let l = published_limits(&t).await;
    assert_eq!(l.max_waypoints, 39, "published as enforced");
    assert_eq!(l.max_plan_constraint_units, 20);
    let mut c = t.planning().await;
    // waypoints: 39 accepted, 40 refused
    let mut req = quick_plan();
    req.segment_durations_s.clear();
    req.waypoints = (1..=39)
        .map(|i| pb::Waypoint {
            position_m: Some(v3(i as f64 / 40.0, 0.0, 0.0)),
            time_s: None,
        })
        .collect();
    let r = c.plan_trajectory(req.clone()).await.unwrap().into_inner();
    assert_eq!(r.status, pb::PlanStatus::Ok as i32, "{}", r.reason);
    req.waypoints.push(pb::Waypoint {
        position_m: Some(v3(0.99, 0.0, 0.0)),
        time_s: None,
    });
    let e = c.plan_trajectory(req).await.unwrap_err();
    assert_eq!(util::violations(&e)[0].0, "waypoints");
    // constraint units: 10 segments x 2 limits = 20 accepted, 21 refused
    let mut req = quick_plan();
    req.goal.as_mut().unwrap().position_m = Some(v3(10.0, 0.0, 0.0));
    req.segment_durations_s = vec![2.0; 10];
    req.waypoints = (1..10)
        .map(|i| pb::Waypoint {
            position_m: Some(v3(i as f64, 0.0, 0.0)),
            time_s: None,
        })
        .collect();
    req.limits = Some(pb::PlanLimits {
        max_horizontal_speed_m_per_s: Some(5.0),
        max_vertical_speed_m_per_s: Some(5.0),
        ..Default::default()
    });
    let r = c.plan_trajectory(req.clone()).await.unwrap().into_inner();
    assert_eq!(r.status, pb::PlanStatus::Ok as i32, "{}", r.reason);
    req.limits.as_mut().unwrap().max_acceleration_m_per_s2 = Some(50.0);
    let e = c.plan_trajectory(req.clone()).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    let v = util::violations(&e);
    assert_eq!(v[0].0, "segment_durations_s");
    assert!(v[0].1.contains("30 constraint units"), "{}", v[0].1);
    assert!(v[0].1.contains("max_plan_constraint_units"), "{}", v[0].1);
    t.server.shutdown().await.unwrap();
}

/// FNV-1a over the encoded response (deterministic bytes).
fn digest(resp: &pb::PlanTrajectoryResponse) -> u64 {
    use prost::Message;
    resp.encode_to_vec()
        .iter()
        .fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
}

const EXAMPLES: &[&str] = &[
    "case-a-ball.json",
    "case-a-default.json",
    "case-b-wall.json",
    "case-c-heading-limited.json",
    "case-c-waypoints.json",
    "line.json",
    "quickstart-plan.json",
];

/// Digests of `planner::plan`'s answers to the examples, computed with the
/// planner before the budget was threaded through it (commit 0f757be), then
/// re-recorded for the fwav.v1 revision (the wire form changed: new field
/// names and numbers); the trajectories and reports were checked equal, in
/// proto3 JSON, to those of the release build of commit 2b9a346.
const BEFORE: &[(&str, u64)] = &[
    ("case-a-ball.json", 0xaa7d611ac9a1497b),
    ("case-a-default.json", 0xcb9b76c20ac869e0),
    ("case-b-wall.json", 0xdbc0bcd69743a093),
    ("case-c-heading-limited.json", 0xbeed1f25b08759b3),
    ("case-c-waypoints.json", 0x8153996882a5cd8c),
    ("line.json", 0x21bafdb46cd34e52),
    ("quickstart-plan.json", 0xc79ec41e4d07079a),
];

#[test]
fn unlimited_and_ample_budgets_give_bit_identical_plans() {
    let far = Budget::unlimited().with_deadline(Instant::now() + Duration::from_secs(3600));
    let (cancellable, _keep) = Budget::new(Some(Instant::now() + Duration::from_secs(3600)));
    let mut changed = Vec::new();
    for name in EXAMPLES {
        let req = request_from_pb(&example(name)).unwrap();
        let plain = planner::plan(&req).unwrap();
        let d = digest(&response_to_pb(&plain, &req));
        println!("(\"{name}\", {d:#018x}),");
        if let Some((_, before)) = BEFORE.iter().find(|(n, _)| n == name)
            && d != *before
        {
            changed.push(*name);
        }
        for b in [&Budget::unlimited(), &far, &cancellable] {
            let budgeted = planner::plan_budgeted(&req, b).unwrap();
            assert_eq!(
                digest(&response_to_pb(&budgeted, &req)),
                d,
                "{name}: budgeted answer differs"
            );
        }
    }
    assert!(changed.is_empty(), "answers changed: {changed:?}");
    assert_eq!(BEFORE.len(), EXAMPLES.len(), "every example has its digest");
}

#[test]
fn a_cancelled_budget_interrupts_the_planner_mid_loop() {
    let req = request_from_pb(&util::random_walk(200, true)).unwrap();
    for delay_ms in [50u64, 300, 1000] {
        let (budget, canceller) = Budget::new(None);
        let t0 = Instant::now();
        let cancel_at = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(delay_ms));
            canceller.cancel();
            Instant::now()
        });
        let out = planner::plan_budgeted(&req, &budget);
        let returned = Instant::now();
        let cancelled = cancel_at.join().unwrap();
        assert_eq!(out, Err(PlanError::Interrupted(Interrupted::Cancelled)));
        let lag = returned.saturating_duration_since(cancelled);
        println!(
            "cancelled after {delay_ms} ms: planner returned {lag:?} later ({:?} in all)",
            returned - t0
        );
        // interrupted, not run to the end (this plan takes minutes): the
        // bound leaves room for a loaded CI machine in the dev profile (it
        // failed at 201 ms once); the stop latency itself is measured in
        // release (BENCHMARKS.md, "Bounded work")
        assert!(lag < Duration::from_secs(1), "{lag:?}");
    }
    // and a deadline
    let t0 = Instant::now();
    let b = Budget::unlimited().with_deadline(t0 + Duration::from_millis(100));
    assert_eq!(
        planner::plan_budgeted(&req, &b),
        Err(PlanError::Interrupted(Interrupted::DeadlineExceeded))
    );
    assert!(
        t0.elapsed() < Duration::from_millis(300),
        "{:?}",
        t0.elapsed()
    );
}

/// Stop latency (how long after a cancellation the work returns), sampled
/// at `FWAV_STOP_TRIALS` (default 8) cancellation times spread over the
/// first `FWAV_STOP_SPAN_MS` (default 3000) ms of each of the worst inputs:
/// an estimate of the longest gap between budget checks. Reported as wall
/// time and as the CPU time the working thread used after the cancel (the
/// same on a quiet machine; the second is free of time the scheduler gave
/// to other processes), with the longest stretch of CPU time between two
/// budget checks over each run ([`GapProbe`]: what the sampled figures
/// estimate from below). `FWAV_STOP_ONLY` keeps the cases whose name
/// contains it; `FWAV_STOP_WAYPOINTS=50,100` adds heading-limited walks of
/// those sizes. For measurements (BENCHMARKS.md, "Bounded work"):
/// `cargo test --release --test it bounded_work::stop_latency -- --ignored --nocapture`
#[test]
#[ignore = "measurement; run with --release"]
fn stop_latency() {
    let env = |k: &str, d: u64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let trials = env("FWAV_STOP_TRIALS", 8);
    let span = env("FWAV_STOP_SPAN_MS", 3000);
    type Work = Box<dyn Fn(&Budget) -> Result<(), Interrupted>>;
    let plan = |n: usize, heading: bool| -> Work {
        let req = request_from_pb(&util::random_walk(n, heading)).unwrap();
        Box::new(move |b: &Budget| match planner::plan_budgeted(&req, b) {
            Err(PlanError::Interrupted(i)) => Err(i),
            Err(e) => panic!("{e}"),
            Ok(_) => Ok(()),
        })
    };
    let flat: Work = {
        // 10^4 segments of degree 15, 10^5 samples (the published limits)
        let traj = pb::Trajectory {
            segments: (0..10_000)
                .map(|i| pb::PolynomialSegment {
                    duration_s: 1.0,
                    x: (0..16)
                        .map(|k| if k == 1 { 1.0 } else { 1e-3 / (k + 1) as f64 })
                        .collect(),
                    y: (0..16).map(|k| 1e-3 * ((i + k) % 5) as f64).collect(),
                    z: vec![1.0],
                })
                .collect(),
        };
        let tr = fwav::api::convert::trajectory_from_pb(&traj).unwrap();
        Box::new(move |b: &Budget| {
            let sampling = fwav::flatness::Sampling {
                rate_hz: 10.0,
                start_s: None,
                end_s: None,
            };
            match fwav::flatness::evaluate_budgeted(
                &tr,
                &sampling,
                &fwav::vehicle::VehicleParams::default(),
                &fwav::flatness::FlatnessOptions::default(),
                b,
            ) {
                Err(fwav::error::WorkError::Interrupted(i)) => Err(i),
                Err(e) => panic!("{e}"),
                Ok(_) => Ok(()),
            }
        })
    };
    // a random walk with all three limits has 3 units per segment (n + 1
    // segments for n waypoints): the largest one the default limits allow
    let units = |n: usize| 3 * (n + 1);
    let largest = util::LARGEST_HEADING_WALK;
    assert!(check_limits(&util::random_walk(largest, true), &ServerLimits::default()).is_ok());
    assert!(
        check_limits(
            &util::random_walk(largest + 1, true),
            &ServerLimits::default()
        )
        .is_err()
    );
    let walk = |n: usize, note: &str| -> (String, Work) {
        (
            format!(
                "plan: {n}-waypoint random walk, vh + vv + heading ({} units{note})",
                units(n)
            ),
            plan(n, true),
        )
    };
    let mut cases: Vec<(String, Work)> = vec![
        (
            "plan: 2000-waypoint random walk, vh + vv".into(),
            plan(2000, false),
        ),
        walk(largest, ", the largest allowed"),
        walk(2 * largest, ", refused by the default limits"),
        walk(265, ", refused by the default limits"),
        (
            "flatness: 10^4 segments x 16 coefficients, 10^5 samples".into(),
            flat,
        ),
    ];
    // more walks by size, for the table in BENCHMARKS.md
    if let Ok(ns) = std::env::var("FWAV_STOP_WAYPOINTS") {
        for n in ns.split(',').filter_map(|v| v.trim().parse::<usize>().ok()) {
            cases.push(walk(n, ""));
        }
    }
    let only = std::env::var("FWAV_STOP_ONLY").unwrap_or_default();
    let mut r = util::rng(7);
    for (name, work) in cases.iter().filter(|(n, _)| n.contains(only.as_str())) {
        let mut worst = Duration::ZERO;
        let mut worst_cpu = Duration::ZERO;
        let mut longest = Duration::ZERO;
        let mut finished = 0;
        for _ in 0..trials {
            let delay = Duration::from_micros((r() * span as f64 * 1000.0) as u64);
            let (budget, canceller) = Budget::new(None);
            let worker = ThreadCpuClock::current();
            let probe = GapProbe::start(this_thread_cpu);
            let stopper = std::thread::spawn(move || {
                std::thread::sleep(delay);
                let cpu = worker.now();
                canceller.cancel();
                (Instant::now(), cpu)
            });
            let out = work(&budget);
            let returned = Instant::now();
            let returned_cpu = ThreadCpuClock::current().now();
            longest = longest.max(probe.longest());
            drop(probe);
            let (cancelled, cancelled_cpu) = stopper.join().unwrap();
            match out {
                Ok(()) => finished += 1,
                Err(i) => {
                    assert_eq!(i, Interrupted::Cancelled);
                    worst = worst.max(returned.saturating_duration_since(cancelled));
                    worst_cpu = worst_cpu.max(returned_cpu.saturating_sub(cancelled_cpu));
                }
            }
        }
        println!(
            "{name}: worst stop latency {worst:?} (the work's own CPU time {worst_cpu:?}) over {} interrupted trials ({finished} finished first); longest stretch between budget checks {longest:?} of CPU time",
            trials - finished
        );
    }
}

/// The CPU-time clock of one thread (`pthread_getcpuclockid`): readable
/// from another thread, so a stop latency can be measured in the time the
/// worker itself ran, apart from the time the scheduler gave to others.
#[derive(Clone, Copy)]
struct ThreadCpuClock(libc::clockid_t);

// SAFETY: a clock id is a plain integer; reading it from another thread
// is what `pthread_getcpuclockid` is for (valid while the thread lives,
// and the worker outlives every read here).
unsafe impl Send for ThreadCpuClock {}

impl ThreadCpuClock {
    /// The calling thread's clock.
    fn current() -> Self {
        let mut id: libc::clockid_t = 0;
        // SAFETY: `pthread_self` is always valid; `id` is a valid out pointer.
        let rc = unsafe { libc::pthread_getcpuclockid(libc::pthread_self(), &mut id) };
        assert_eq!(rc, 0, "pthread_getcpuclockid");
        Self(id)
    }

    /// CPU time the thread has used.
    fn now(self) -> Duration {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid out pointer; the clock id came from a live thread.
        let rc = unsafe { libc::clock_gettime(self.0, &mut ts) };
        assert_eq!(rc, 0, "clock_gettime");
        Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
    }
}

/// This thread's CPU time (the clock of the [`GapProbe`]s here).
fn this_thread_cpu() -> Duration {
    ThreadCpuClock::current().now()
}

/// `VmHWM` (peak resident set) of this process, KiB.
fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

/// Time and peak memory of one random-walk plan under the default 30 s
/// call timeout: `FWAV_MEM_WAYPOINTS` (default 500) waypoints,
/// `FWAV_MEM_HEADING=1` adds the heading limit, `FWAV_MEM_OBSTACLES` spheres
/// off the path (default 0). One case per process (the peak is the
/// process's): for BENCHMARKS.md ("Bounded work"),
/// `FWAV_MEM_WAYPOINTS=500 FWAV_MEM_HEADING=1 cargo test --release --test it bounded_work::peak_memory -- --ignored --nocapture`
#[test]
#[ignore = "measurement; run with --release, one case per process"]
fn peak_memory() {
    let n: usize = std::env::var("FWAV_MEM_WAYPOINTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(500);
    let heading = std::env::var("FWAV_MEM_HEADING").is_ok_and(|v| v == "1");
    let obstacles: usize = std::env::var("FWAV_MEM_OBSTACLES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let mut wire = util::random_walk(n, heading);
    wire.obstacles = (0..obstacles)
        .map(|i| pb::Obstacle {
            name: format!("s{i}"),
            shape: Some(pb::obstacle::Shape::Sphere(pb::Sphere {
                center_m: Some(v3(1000.0 + 3.0 * i as f64, 1000.0, 0.0)),
                radius_m: 1.0,
            })),
        })
        .collect();
    let (segments, units) = fwav::api::planning::constraint_units(&wire);
    let req = request_from_pb(&wire).unwrap();
    let before = peak_rss_kib();
    let t0 = Instant::now();
    let b = Budget::unlimited().with_deadline(t0 + Duration::from_secs(30));
    let out = planner::plan_budgeted(&req, &b);
    let el = t0.elapsed();
    let status = match &out {
        Ok(planner::PlanOutcome::Ok(_)) => "OK".to_owned(),
        Ok(planner::PlanOutcome::Infeasible { .. }) => "INFEASIBLE".to_owned(),
        Ok(planner::PlanOutcome::NotConverged { .. }) => "NOT_CONVERGED".to_owned(),
        Ok(planner::PlanOutcome::SolverFailure { .. }) => "SOLVER_FAILURE".to_owned(),
        Err(e) => e.to_string(),
    };
    println!(
        "MEM waypoints {n} heading {heading} obstacles {obstacles}: {segments} segments, {units} units: {status} after {:.2} s, peak RSS {} MiB (before {} MiB)",
        el.as_secs_f64(),
        peak_rss_kib() / 1024,
        before / 1024
    );
}
