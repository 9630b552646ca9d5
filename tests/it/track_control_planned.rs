//! Contract tests of TrackControl on planned trajectories: each case is
//! planned through the real `PlanTrajectory` RPC (the requests in
//! `examples/*.json`), then flown over the real `TrackControl` stream of an
//! in-process server, with the simulator closing the loop in the test and a
//! nonzero velocity at tracking start (as in the real flights).
//!
//! Three referees for every flight:
//! - the session's own end-of-stream report (measured positions at the
//!   control instants, 50 Hz);
//! - an independent RMS computed here from the *true* simulated states at
//!   the motion-capture instants (100 Hz) and the planned trajectory placed
//!   at the position where tracking started (plain sum of squares, no
//!   `fwav::metrics`);
//! - the in-process closed loop [`fwav::control::flight::closed_loop`] with
//!   the same inputs, whose 1 kHz trace must equal the streamed flight step
//!   for step and whose report must equal the independent figure.
//!
//! Setting (unless stated): default vehicle, nominal model (no mismatch, wind, noise or
//! latency), simulator 1 kHz, motion capture 100 Hz, control 50 Hz
//! (zero-order hold), paper gains, start at (0.5, -0.3, 1.2) m in hover
//! attitude moving at the entry velocity, tracking from the first state
//! (`START_MODE_TRACK_IMMEDIATELY`, origin at the current position), 1 s
//! after the trajectory. Entry velocities are the logged velocities at
//! tracking start (first sample after t = 3 s) of the real flights.
//!
//! Figures when this was written (`cargo test --test it track_control_planned::
//! -- --nocapture`; RMS 3-D over the trajectory, m: session report /
//! independent; the in-process figure equals the independent one):
//!
//! | case | entry velocity, m/s | RMS 3-D | MAX 3-D | asserted |
//! |---|---|---|---|---|
//! | (a) planned | wall log (0.08, 0.34, -0.10) | 0.0368 / 0.0368 | 0.071 | <= 0.05 |
//! | (a) planned | line logs (0.26-0.51 m/s) | 0.050-0.070 | 0.086-0.154 | recorded |
//! | (a) planned | waypoint log (-0.18, -0.44, 0.17) | 0.105 / 0.105 | 0.243 | recorded |
//! | (a) planned from the entry state | line log (0.50, 0.03, -0.08) | 0.0244 / 0.0244 | 0.044 | <= 0.05 |
//! | (b) planned | wall log | 0.0272 / 0.0273 | 0.066 | <= 0.05 |
//! | line planned | goodline (0.26, 0.06, -0.01) | 0.0087 / 0.0087 | 0.038 | <= 0.05 |
//! | line planned | videoline (0.50, 0.03, -0.08) | 0.0041 / 0.0041 | 0.016 | <= 0.05 |
//! | line planned | 10-02-0659 (0.39, 0.15, 0.16) | 0.0073 / 0.0073 | 0.030 | <= 0.05 |
//! | (c) heading-limited plan (2 rad/s) | waypoint log | 0.0411 / 0.0411 | 0.087 | <= 0.5 x authors' |
//! | (c) authors' file | waypoint log | 0.1088 / 0.1089 | 0.323 | |
//! | (c) heading-limited plan | rest | 0.0454 / 0.0454 | 0.110 | < authors' |
//! | (c) authors' file | rest | 0.0754 / 0.0755 | 0.197 | |
//!
//! Flown as the real flights started (`START_MODE_STABILISE_THEN_TRACK`,
//! 3 s of stabilisation from the logged drift, 0.13-0.16 m/s left at
//! tracking start), asserted <= 0.05 m for (a), (b), line:
//!
//! | case | drift at t = 0 | speed at tracking start | RMS 3-D |
//! |---|---|---|---|
//! | (a) planned | wall log | 0.146 m/s | 0.0305 / 0.0304 |
//! | (b) planned | wall log | 0.146 m/s | 0.0154 / 0.0154 |
//! | line planned | the three line logs | 0.13-0.16 m/s | 0.0131-0.0151 |
//! | (c) heading-limited plan | waypoint log | 0.147 m/s | 0.0398 / 0.0398 |
//! | (c) authors' file | waypoint log | 0.147 m/s | 0.0874 / 0.0874 |
//!
//! The rest-to-rest plan of (a) (3 s for 1.7 m, around the ball) is short: entered at more
//! than ~0.25 m/s it misses 0.05 m; replanned from the entry state (start
//! velocity = the measured one) it meets it.

use crate::util;

use std::sync::Arc;

use fwav::api::pb;
use fwav::api::pb::track_control_request::Message as In;
use fwav::api::pb::track_control_response::Message as Out;
use fwav::control::flight::{FlightConfig, FlightReport, closed_loop};
use fwav::sim::{
    ActuatorCommand, MotionCapture, MotionCaptureConfig, SimConfig, SimState, Simulator,
    WindConfig, trim_hover,
};
use fwav::trajectory::Trajectory;
use nalgebra::Vector3;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::transport::Channel;

type ControlClient = pb::control_service_client::ControlServiceClient<Channel>;

/// Simulator rate, Hz (as `control::flight::Rates::default`).
const SIM_HZ: f64 = 1000.0;
/// Control rate, Hz.
const CONTROL_HZ: f64 = 50.0;
/// Motion-capture rate, Hz.
const MOCAP_HZ: f64 = 100.0;
/// Seed of the flights (no randomness is used when nominal; kept explicit).
const SEED: u64 = 3;
/// Time flown after the trajectory, s.
const HOLD_S: f64 = 1.0;
/// Where the vehicle is when the flight starts, m.
const P0: Vector3<f64> = Vector3::new(0.5, -0.3, 1.2);

fn v3(v: &Vector3<f64>) -> Option<pb::Vector3> {
    Some(pb::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    })
}

fn example(name: &str) -> pb::PlanTrajectoryRequest {
    let p = util::root().join("examples").join(name);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Plans `examples/<name>` through the PlanTrajectory RPC; the answer must be
/// OK (certified).
async fn plan(server: &util::TestServer, name: &str) -> pb::Trajectory {
    let mut c = server.planning().await;
    let resp = c
        .plan_trajectory(example(name))
        .await
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .into_inner();
    assert_eq!(
        resp.status,
        pb::PlanStatus::Ok as i32,
        "{name}: {}",
        resp.reason
    );
    resp.trajectory.expect("an OK plan has a trajectory")
}

/// What one streamed flight gave.
struct Streamed {
    end: pb::SessionEnd,
    /// RMS 3-D error computed here from the true states, m.
    independent_rms_m: f64,
    /// MAX 3-D error computed here from the true states, m.
    independent_max_m: f64,
    /// True state before every simulator step (1 kHz).
    states: Vec<SimState>,
    /// Commands answered (one per state sent).
    commands: u64,
    /// Velocity of the state that started tracking (as sent), m/s.
    velocity_at_tracking_start: Vector3<f64>,
}

/// The in-process flight the stream must reproduce: tracking from the first
/// control step (t = 0), started at `P0` in hover attitude while moving at
/// `v0`, nominal model, default rates, `hold_s` after the trajectory.
fn flight_config(traj: &Trajectory, v0: Vector3<f64>, stabilise_s: f64) -> FlightConfig {
    let mut cfg = FlightConfig::new(Arc::new(traj.clone()));
    cfg.stabilise_s = stabilise_s;
    cfg.hold_s = HOLD_S;
    cfg.seed = SEED;
    cfg.initial_position = P0;
    cfg.initial_velocity = v0;
    cfg.trace_rate_hz = SIM_HZ;
    if stabilise_s > 0.0 {
        // As the real flights: the paper's stabilising mode (reduced
        // attitude and altitude only), so the drift survives to tracking
        // start; the default preset would damp it (hover_velocity_gain).
        cfg.gains.hover_velocity_gain = 0.0;
    }
    cfg
}

/// Flies `trajectory` over a TrackControl stream: the simulator is the
/// client, built exactly as `closed_loop` builds it for `cfg`.
async fn fly(
    client: &mut ControlClient,
    trajectory: &pb::Trajectory,
    cfg: &FlightConfig,
) -> Streamed {
    let traj = fwav::api::convert::trajectory_from_pb(trajectory).unwrap();
    let sim_cfg = SimConfig {
        dt_s: 1.0 / SIM_HZ,
        control_period_s: Some(1.0 / CONTROL_HZ),
        wind: WindConfig {
            gust_time_constant_s: 1.0,
            ..WindConfig::default()
        },
        seed: cfg.seed,
        ..SimConfig::default()
    };
    let mut init = trim_hover(&cfg.model, cfg.initial_position, cfg.initial_heading_rad).state;
    init.velocity = cfg.initial_velocity;
    let mut sim = Simulator::new(&cfg.model, sim_cfg, init).unwrap();
    let mut mocap = MotionCapture::new(MotionCaptureConfig {
        rate_hz: MOCAP_HZ,
        seed: cfg.seed,
        ..MotionCaptureConfig::default()
    })
    .unwrap();

    let (tx, rx) = mpsc::channel(4);
    let first = pb::SessionStart {
        trajectory: Some(trajectory.clone()),
        start_mode: if cfg.stabilise_s > 0.0 {
            pb::StartMode::StabiliseThenTrack
        } else {
            pb::StartMode::TrackImmediately
        } as i32,
        stabilise_duration_s: (cfg.stabilise_s > 0.0).then_some(cfg.stabilise_s),
        origin_policy: pb::OriginPolicy::CurrentPosition as i32,
        // generous: debug builds on a shared machine
        watchdog_timeout_s: Some(10.0),
        command_validity_s: Some(0.1),
        gains: Some(fwav::api::convert::gains_to_pb(
            &cfg.gains,
            fwav::control::GainPreset::Paper,
        )),
        session_label: "planned-contract".into(),
        ..Default::default()
    };
    let send = |m: In| pb::TrackControlRequest { message: Some(m) };
    tx.send(send(In::Start(first))).await.unwrap();
    let mut rx = client
        .track_control(ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    assert!(matches!(next(&mut rx).await, Out::Accepted(_)));

    let total = cfg.total_time_s();
    let n_steps = (total * SIM_HZ).round() as u64;
    let metric_every = (SIM_HZ / MOCAP_HZ).round() as u64;
    let mut cmd = ActuatorCommand::new(init.flap_hz, 0.0, 0.0);
    let mut latest = mocap.update(sim.time_s(), sim.state());
    let mut seq = 0u64;
    // (origin offset, tracking start time, velocity sent at that state)
    let mut start: Option<(Vector3<f64>, f64, Vector3<f64>)> = None;
    let (mut sum_sq, mut max_e, mut n) = (0.0, 0.0f64, 0usize);
    let mut states = Vec::with_capacity(n_steps as usize);
    for k in 0..n_steps {
        let t = sim.time_s();
        if sim.control_due()
            && let Some(m) = latest
        {
            let q = m.attitude.quaternion();
            tx.send(send(In::State(pb::VehicleState {
                sequence: seq,
                sample_time_s: m.time_s,
                position_m: v3(&m.position),
                velocity_m_per_s: v3(&m.velocity),
                attitude: Some(pb::Quaternion {
                    w: q.w,
                    x: q.i,
                    y: q.j,
                    z: q.k,
                }),
                angular_velocity_rad_per_s: v3(&m.angular_velocity),
            })))
            .await
            .unwrap();
            let Out::Command(c) = next(&mut rx).await else {
                panic!("expected a command for state {seq}")
            };
            assert_eq!(c.sequence, seq);
            assert!(c.failsafe_reason.is_empty(), "{}", c.failsafe_reason);
            seq += 1;
            if start.is_none() && c.mode() == pb::ControlMode::Tracking {
                start = Some((m.position - traj.position(0.0), m.time_s, m.velocity));
            }
            cmd = ActuatorCommand::new(c.flap_frequency_hz, c.rudder_rad, c.elevator_rad);
        }
        let s = *sim.state();
        states.push(s);
        if let Some((origin, t0, _)) = start
            && k % metric_every == 0
            && (0.0..=traj.duration()).contains(&(t - t0))
        {
            let e = (traj.position(t - t0) + origin - s.position).norm();
            sum_sq += e * e;
            max_e = max_e.max(e);
            n += 1;
        }
        sim.step(&cmd).unwrap();
        latest = mocap.update(sim.time_s(), sim.state()).or(latest);
    }
    drop(tx);
    let Out::End(end) = next(&mut rx).await else {
        panic!("expected SessionEnd")
    };
    assert!(rx.message().await.unwrap().is_none(), "OK after SessionEnd");
    let (_, _, v_start) = start.expect("tracking started");
    assert!(n > 0);
    Streamed {
        end,
        independent_rms_m: (sum_sq / n as f64).sqrt(),
        independent_max_m: max_e,
        states,
        commands: seq,
        velocity_at_tracking_start: v_start,
    }
}

async fn next(rx: &mut tonic::Streaming<pb::TrackControlResponse>) -> Out {
    rx.message()
        .await
        .unwrap()
        .and_then(|r| r.message)
        .expect("a message")
}

/// The streamed flight equals the in-process one step for step (bit for
/// bit: same simulator, same controller, same inputs), and the independent
/// RMS equals the in-process report.
fn assert_equals_in_process(name: &str, f: &Streamed, direct: &FlightReport) {
    assert!(direct.diverged.is_none(), "{name}: {:?}", direct.diverged);
    assert_eq!(f.states.len(), direct.trace.len(), "{name}: trace length");
    for (k, (s, d)) in f.states.iter().zip(&direct.trace).enumerate() {
        if s.position != d.position
            || s.attitude != d.attitude
            || [s.flap_hz, s.rudder_rad, s.elevator_rad]
                != [d.flap_hz, d.rudder_rad, d.elevator_rad]
        {
            panic!(
                "{name}: step {k} differs: streamed {:?} {:?}, in process {:?} {:?}",
                s.position, s.attitude, d.position, d.attitude
            );
        }
    }
    let rms = direct.stats.position.rms;
    assert!(
        (f.independent_rms_m - rms).abs() <= 1e-12 * rms.max(1e-3),
        "{name}: independent RMS {} vs closed_loop {}",
        f.independent_rms_m,
        rms
    );
}

/// One planned case: plan, fly streamed and in process, compare, return
/// (session RMS, independent RMS, independent MAX).
async fn planned_case(
    name: &str,
    traj_pb: &pb::Trajectory,
    v0: Vector3<f64>,
    stabilise_s: f64,
    server: &util::TestServer,
) -> (f64, f64, f64) {
    let traj = fwav::api::convert::trajectory_from_pb(traj_pb).unwrap();
    let cfg = flight_config(&traj, v0, stabilise_s);
    let mut client = server.control().await;
    let f = fly(&mut client, traj_pb, &cfg).await;
    let direct = closed_loop(&cfg).unwrap();
    // Noise-free motion capture reports the true velocity.
    assert_eq!(
        f.velocity_at_tracking_start, direct.velocity_at_tracking_start,
        "{name}: velocity at tracking start"
    );
    if stabilise_s == 0.0 {
        assert_eq!(f.velocity_at_tracking_start, v0, "{name}");
    }
    if v0 != Vector3::zeros() {
        assert!(
            f.velocity_at_tracking_start.norm() > 0.05,
            "{name}: still moving at tracking start"
        );
    }
    assert_equals_in_process(name, &f, &direct);
    assert_eq!(f.end.reason(), pb::SessionEndReason::ClientClosed);
    assert_eq!(
        (f.end.states_received, f.end.commands_sent, f.end.bad_states),
        (f.commands, f.commands, 0)
    );
    let report = f.end.report.expect("report");
    let session_rms = report.position.unwrap().rms_m;
    eprintln!(
        "{name}: v0 {:?} m/s, at tracking start {:?} m/s; RMS 3-D {:.4} m (session report), {:.4} m (independent, true states), in-process {:.4} m; MAX 3-D {:.4} m; session MAX along {:.4} cross {:.4} alt {:.4}",
        v0.as_slice(),
        f.velocity_at_tracking_start.as_slice(),
        session_rms,
        f.independent_rms_m,
        direct.stats.position.rms,
        f.independent_max_m,
        report.along_track.unwrap().max_m,
        report.cross_track.unwrap().max_m,
        report.altitude.unwrap().max_m,
    );
    // Noise-free motion capture without latency: the session's figure
    // (measured = true positions, 50 Hz) and the independent one (100 Hz)
    // differ only by the sampling.
    assert!(
        (session_rms - f.independent_rms_m).abs() <= 0.1 * f.independent_rms_m + 1e-3,
        "{name}: session {session_rms} vs independent {}",
        f.independent_rms_m
    );
    (session_rms, f.independent_rms_m, f.independent_max_m)
}

// Velocities at tracking start (first sample after t = 3 s) in the real
// flight logs of `../shared/data/flights/` (vx, vy, vz columns), m/s.
/// `wall-2023-10-09-wallvideo.csv` (flew case (b)).
const V_WALL: Vector3<f64> = Vector3::new(0.0789, 0.3354, -0.0985);
/// `waypoints-2023-10-09-wayvideo.csv` (flew case (c)).
const V_WAYPOINTS: Vector3<f64> = Vector3::new(-0.1768, -0.4391, 0.1678);
/// The three line flights (`line-2023-10-01-goodline.csv`,
/// `line-2023-10-01-videoline.csv`, `line-2023-10-02-0659.csv`).
const V_LINES: [Vector3<f64>; 3] = [
    Vector3::new(0.2588, 0.0564, -0.0064),
    Vector3::new(0.5030, 0.0316, -0.0816),
    Vector3::new(0.3859, 0.1515, 0.1642),
];

/// The nominal target, RMS 3-D, m.
const TARGET_RMS_M: f64 = 0.05;

fn assert_target(name: &str, (session, independent, _max): (f64, f64, f64)) {
    assert!(
        session <= TARGET_RMS_M && independent <= TARGET_RMS_M,
        "{name}: RMS 3-D {session:.4} m (session), {independent:.4} m (independent) > {TARGET_RMS_M} m"
    );
}

/// Case (a) (the ball) planned by the server, entered moving at the wall
/// flight's velocity (no flight of (a) is in the data; the wall flight is
/// the other obstacle case, same day).
///
/// Recorded, not asserted: the rest-to-rest plan entered at the other
/// logged velocities (0.26-0.51 m/s) misses the target (0.050-0.105 m when
/// this was written); planning from the entry state instead (start velocity
/// = the velocity at tracking start, as a ground station would replan) meets
/// it, asserted for the fastest entry (0.50 m/s, 0.024 m).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn planned_case_a_over_the_stream() {
    let server = util::spawn_server().await;
    let traj = plan(&server, "case-a-ball.json").await;
    assert_target(
        "(a), entered at the wall flight's velocity",
        planned_case(
            "(a) planned, entered at V_WALL",
            &traj,
            V_WALL,
            0.0,
            &server,
        )
        .await,
    );
    for (k, v0) in V_LINES.iter().chain([&V_WAYPOINTS]).enumerate() {
        planned_case(
            &format!("(a) planned (recorded), entry {k}"),
            &traj,
            *v0,
            0.0,
            &server,
        )
        .await;
    }
    let mut req = example("case-a-ball.json");
    req.start.as_mut().unwrap().velocity =
        v3(&V_LINES[1]).map(pb::boundary_state::Velocity::VelocityMPerS);
    let resp = server
        .planning()
        .await
        .plan_trajectory(req)
        .await
        .unwrap()
        .into_inner();
    assert_eq!(resp.status, pb::PlanStatus::Ok as i32, "{}", resp.reason);
    let replanned = resp.trajectory.unwrap();
    assert_target(
        "(a) planned from the entry state (0.50 m/s)",
        planned_case(
            "(a) planned from the entry state V_LINES[1]",
            &replanned,
            V_LINES[1],
            0.0,
            &server,
        )
        .await,
    );
}

/// Case (b) (the wall) planned by the server, entered at the wall flight's
/// velocity.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn planned_case_b_over_the_stream() {
    let server = util::spawn_server().await;
    let traj = plan(&server, "case-b-wall.json").await;
    assert_target(
        "(b)",
        planned_case(
            "(b) planned, entered at V_WALL",
            &traj,
            V_WALL,
            0.0,
            &server,
        )
        .await,
    );
}

/// The line at 0.4 m/s planned by the server (`examples/line.json`), entered
/// at each line flight's velocity.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn planned_line_over_the_stream() {
    let server = util::spawn_server().await;
    let traj = plan(&server, "line.json").await;
    for (k, v0) in V_LINES.iter().enumerate() {
        let name = format!("line planned, entered at V_LINES[{k}]");
        assert_target(&name, planned_case(&name, &traj, *v0, 0.0, &server).await);
    }
}

/// Case (c) replanned by the server with the planner's heading-rate limit
/// (`examples/case-c-heading-limited.json`, 2 rad/s) against the authors'
/// case (c) file (heading rate up to ~7 rad/s), both entered at the
/// waypoint flight's velocity: the replan must track at least twice as well.
/// From rest both are recorded and the replan must still be better.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn planned_case_c_heading_limited_tracks_far_better_than_the_authors() {
    let server = util::spawn_server().await;
    let limited = plan(&server, "case-c-heading-limited.json").await;
    let authors = util::read_pb_trajectory("trajectories/case-c-waypoints.json");
    let l = planned_case(
        "(c) heading-limited plan, entered at V_WAYPOINTS",
        &limited,
        V_WAYPOINTS,
        0.0,
        &server,
    )
    .await;
    let a = planned_case(
        "(c) authors' file, entered at V_WAYPOINTS",
        &authors,
        V_WAYPOINTS,
        0.0,
        &server,
    )
    .await;
    assert!(
        l.0 <= 0.5 * a.0 && l.1 <= 0.5 * a.1,
        "(c): heading-limited {l:?} vs authors {a:?}"
    );
    let l0 = planned_case(
        "(c) heading-limited plan, from rest",
        &limited,
        Vector3::zeros(),
        0.0,
        &server,
    )
    .await;
    let a0 = planned_case(
        "(c) authors' file, from rest",
        &authors,
        Vector3::zeros(),
        0.0,
        &server,
    )
    .await;
    assert!(l0.1 < a0.1, "(c) from rest: {l0:?} vs {a0:?}");
}

/// As the real flights started: the session's default start mode
/// (`START_MODE_STABILISE_THEN_TRACK`, 3 s of reduced-attitude hold without
/// horizontal position hold) from a vehicle drifting at the logged velocity,
/// so tracking starts while still moving (0.13-0.16 m/s left of the drift).
/// Also bit for bit equal to the in-process flight with `stabilise_s = 3`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn planned_cases_flown_as_the_real_flights_stabilise_then_track() {
    let server = util::spawn_server().await;
    let a = plan(&server, "case-a-ball.json").await;
    let b = plan(&server, "case-b-wall.json").await;
    let line = plan(&server, "line.json").await;
    let c = plan(&server, "case-c-heading-limited.json").await;
    let authors_c = util::read_pb_trajectory("trajectories/case-c-waypoints.json");
    let mut cases = vec![
        ("(a) planned, stabilised from V_WALL", &a, V_WALL),
        ("(b) planned, stabilised from V_WALL", &b, V_WALL),
    ];
    for v0 in V_LINES {
        cases.push((
            "line planned, stabilised from a line log velocity",
            &line,
            v0,
        ));
    }
    for (name, traj, v0) in cases {
        assert_target(name, planned_case(name, traj, v0, 3.0, &server).await);
    }
    let l = planned_case(
        "(c) heading-limited, stabilised from V_WAYPOINTS",
        &c,
        V_WAYPOINTS,
        3.0,
        &server,
    )
    .await;
    let o = planned_case(
        "(c) authors' file, stabilised from V_WAYPOINTS",
        &authors_c,
        V_WAYPOINTS,
        3.0,
        &server,
    )
    .await;
    assert!(l.1 < o.1, "(c): heading-limited {l:?} vs authors {o:?}");
}
