use super::*;
use crate::trajectory::Segment;

/// A test double: follows the reference with the origin rule, commands a
/// fixed hover, and records the calls it gets.
struct RefLaw {
    traj: Trajectory,
    mode: LawMode,
    offset: Vector3<f64>,
    start: f64,
    hold_at: Vector3<f64>,
    begins: usize,
    holds: usize,
    steps: usize,
}

impl RefLaw {
    fn new(traj: Trajectory) -> Self {
        Self {
            traj,
            mode: LawMode::Stabilising,
            offset: Vector3::zeros(),
            start: 0.0,
            hold_at: Vector3::zeros(),
            begins: 0,
            holds: 0,
            steps: 0,
        }
    }
}

impl ControlLaw for RefLaw {
    fn step(&mut self, s: &ValidState) -> ControlStep {
        self.steps += 1;
        let mut out = ControlStep::at_rest(s.position);
        out.mode = self.mode;
        out.flap_frequency_hz = 11.0;
        out.rudder_rad = 10.0; // beyond the limit: the session clamps
        match self.mode {
            LawMode::Tracking => {
                let tr = s.time - self.start;
                let r = self.traj.eval(tr);
                out.trajectory_time_s = tr;
                out.reference_position = r.position + self.offset;
                out.reference_velocity = r.velocity;
            }
            LawMode::Holding => out.reference_position = self.hold_at,
            LawMode::Stabilising => {}
        }
        out
    }
    fn begin_tracking(&mut self, s: &ValidState, setup: TrackingSetup) {
        self.begins += 1;
        self.mode = LawMode::Tracking;
        self.start = setup.start_time;
        self.offset = match setup.origin {
            OriginPolicy::CurrentPosition => s.position - self.traj.position(0.0),
            OriginPolicy::Absolute => Vector3::zeros(),
        };
    }
    fn hold(&mut self, s: &ValidState) {
        self.holds += 1;
        self.mode = LawMode::Holding;
        self.hold_at = s.position;
    }
    fn mode(&self) -> LawMode {
        self.mode
    }
}

fn line() -> Trajectory {
    Trajectory::new(vec![Segment::new(10.0, [vec![0.0, 0.4], vec![], vec![]])]).unwrap()
}

fn state(seq: u64, t: f64, x: f64) -> StateSample {
    StateSample {
        sequence: seq,
        sample_time_s: t,
        position: Some(Vector3::new(x, 0.0, 1.0)),
        velocity: Some(Vector3::zeros()),
        attitude: Some(Quaternion::identity()),
        angular_velocity: Some(Vector3::zeros()),
    }
}

fn session(cfg: SessionConfig) -> Session<RefLaw> {
    cfg.validate().unwrap();
    let law = RefLaw::new(cfg.trajectory.clone());
    Session::new(cfg, law)
}

#[test]
fn echo_validity_clamps_and_metrics() {
    let mut s = session(SessionConfig::new(line()));
    for k in 0..20u64 {
        let t = 0.02 * k as f64;
        // The vehicle lags the reference by 0.1 m along +x.
        let out = s.on_state(&state(
            100 + 2 * k,
            t,
            5.0 + 0.4 * t - 0.1 * (k > 0) as u8 as f64,
        ));
        assert_eq!(out.command.sequence, 100 + 2 * k);
        assert_eq!(out.command.sample_time_s, t);
        assert!((out.command.valid_until_s - (t + 0.1)).abs() < 1e-12);
        assert_eq!(out.command.mode, CommandMode::Tracking);
        assert_eq!(out.command.rudder_rad, 0.7, "clamped to rudder_max_rad");
        assert!(out.end.is_none());
    }
    let end = s.finish(EndReason::ClientClosed, "bye");
    assert_eq!(end.states_received, 20);
    assert_eq!(end.commands_sent, 20);
    assert_eq!(end.bad_states, 0);
    assert_eq!(end.report.sample_count, 20);
    assert!((end.report.along_track.max - 0.1).abs() < 1e-12);
    assert!((end.report.along_track.rms - (19.0f64 / 20.0).sqrt() * 0.1).abs() < 1e-12);
    assert!(end.report.cross_track.max < 1e-12);
}

#[test]
fn bad_states_get_failsafe_and_end_after_the_limit() {
    let mut cfg = SessionConfig::new(line());
    cfg.max_bad_states = 4;
    let mut s = session(cfg);
    assert!(s.on_state(&state(10, 1.0, 0.0)).end.is_none());
    let mut bad = Vec::new();
    let mut q = state(11, 1.1, 0.0);
    q.attitude = Some(Quaternion::new(1.05, 0.0, 0.0, 0.0));
    bad.push((q, "norm"));
    bad.push((state(10, 1.2, 0.0), "duplicate or old"));
    bad.push((state(12, 0.9, 0.0), "backwards"));
    let mut n = state(13, 1.3, 0.0);
    n.velocity = Some(Vector3::new(f64::NAN, 0.0, 0.0));
    bad.push((n, "velocity_m_per_s is not finite"));
    for (i, (b, why)) in bad.iter().enumerate() {
        let out = s.on_state(b);
        assert_eq!(out.command.sequence, b.sequence);
        assert_eq!(out.command.mode, CommandMode::Failsafe);
        assert_eq!(out.command.trigger, CommandTrigger::State);
        let cause = if i == 3 {
            FailsafeCause::NonFiniteState
        } else {
            FailsafeCause::BadState
        };
        assert_eq!(out.command.failsafe_cause, Some(cause), "{why}");
        assert!(
            out.command.failsafe_reason.contains(why),
            "{}",
            out.command.failsafe_reason
        );
        assert_eq!(out.command.rudder_rad, 0.0);
        assert!(out.command.flap_frequency_hz < s.config().vehicle.hover_frequency_hz());
        if i < 3 {
            assert!(out.end.is_none());
            // A good state in between is answered normally and the bad ones
            // did not advance the sequence.
        } else {
            let end = out.end.expect("fourth bad state ends the session");
            assert_eq!(end.reason, EndReason::BadStates);
            assert_eq!(end.bad_states, 4);
            assert_eq!(end.states_received, 5);
            assert_eq!(end.commands_sent, 5);
        }
    }
    assert!(s.is_ended());
    assert_eq!(
        s.controller().steps,
        1,
        "bad states never reach the controller"
    );
}

#[test]
fn bad_states_do_not_advance_the_clock() {
    let mut s = session(SessionConfig::new(line()));
    s.on_state(&state(1, 1.0, 0.0));
    let mut nan = state(2, 2.0, 0.0);
    nan.position = None;
    assert_eq!(s.on_state(&nan).command.mode, CommandMode::Failsafe);
    // seq 2 and time 1.5 are still acceptable: the bad state left no trace.
    let out = s.on_state(&state(2, 1.5, 0.0));
    assert_eq!(out.command.mode, CommandMode::Tracking);
}

#[test]
fn start_modes_and_client_actions() {
    let mut cfg = SessionConfig::new(line());
    cfg.start_mode = StartMode::StabiliseThenTrack(0.5);
    let mut s = session(cfg.clone());
    assert_eq!(
        s.on_state(&state(0, 10.0, 0.0)).command.mode,
        CommandMode::Stabilising
    );
    assert_eq!(
        s.on_state(&state(1, 10.49, 0.0)).command.mode,
        CommandMode::Stabilising
    );
    let out = s.on_state(&state(2, 10.5, 2.0));
    assert_eq!(out.command.mode, CommandMode::Tracking);
    // origin at the position when tracking started
    assert_eq!(out.command.step.unwrap().reference_position.x, 2.0);
    s.on_action(ClientAction::Hold);
    assert_eq!(
        s.on_state(&state(3, 10.6, 2.1)).command.mode,
        CommandMode::Holding
    );
    assert_eq!(
        s.on_state(&state(4, 10.7, 2.1)).command.mode,
        CommandMode::Holding
    );
    s.on_action(ClientAction::BeginTracking);
    assert_eq!(
        s.on_state(&state(5, 10.8, 2.1)).command.mode,
        CommandMode::Tracking
    );
    assert_eq!(s.controller().begins, 2);

    cfg.start_mode = StartMode::WaitForBegin;
    cfg.origin = OriginPolicy::Absolute;
    let mut s = session(cfg);
    for k in 0..5 {
        let out = s.on_state(&state(k, k as f64, 3.0));
        assert_eq!(out.command.mode, CommandMode::Stabilising);
    }
    s.on_action(ClientAction::BeginTracking);
    let out = s.on_state(&state(9, 9.0, 3.0));
    assert_eq!(out.command.mode, CommandMode::Tracking);
    assert_eq!(
        out.command.step.unwrap().reference_position.x,
        0.0,
        "absolute origin"
    );
    s.on_action(ClientAction::Abort);
    assert!(s.is_aborting() && !s.is_ended());
    // Every later state is answered in failsafe; the session stays open.
    for k in 10..13 {
        let out = s.on_state(&state(k, k as f64, 3.0));
        assert_eq!(out.command.mode, CommandMode::Failsafe);
        assert_eq!(out.command.sequence, k);
        assert_eq!(out.command.failsafe_reason, ABORT_REASON);
        assert!(out.end.is_none(), "the client ends an aborted session");
        assert!(s.is_aborting());
    }
    // The failsafe answers never reach the controller.
    assert_eq!(s.controller().steps, 6);
    let end = s.finish(EndReason::ClientClosed, "closed");
    assert_eq!(end.reason, EndReason::Aborted);
    assert!(
        end.message.contains("3 state(s) answered in failsafe"),
        "{}",
        end.message
    );
    assert_eq!(end.report.sample_count, 1);
    assert_eq!((end.states_received, end.commands_sent), (9, 9));
}

#[test]
fn abort_is_answered_at_the_next_state_whatever_it_is() {
    let (f, r, e) = failsafe_actuators(&VehicleParams::default());
    // A bad state after an abort: the abort's failsafe, not a bad-state count.
    let mut s = session(SessionConfig::new(line()));
    s.on_state(&state(1, 1.0, 0.0));
    assert_eq!(s.on_action(ClientAction::Abort), ActionOutcome::Accepted);
    // Actions after the abort change nothing.
    for a in [
        ClientAction::BeginTracking,
        ClientAction::Hold,
        ClientAction::Abort,
    ] {
        assert!(matches!(s.on_action(a), ActionOutcome::Ignored(_)));
    }
    let mut bad = state(2, 1.02, 0.0);
    bad.position = None;
    let out = s.on_state(&bad);
    assert_eq!(out.command.failsafe_reason, ABORT_REASON);
    assert_eq!(out.command.failsafe_cause, Some(FailsafeCause::ClientAbort));
    assert_eq!(
        (
            out.command.flap_frequency_hz,
            out.command.rudder_rad,
            out.command.elevator_rad
        ),
        (f, r, e)
    );
    assert!((out.command.valid_until_s - 1.12).abs() < 1e-12);
    assert!(out.end.is_none());
    // A good state after it: failsafe too, and it moves the last good
    // sequence and time on (the watchdog's command carries them).
    let out = s.on_state(&state(3, 1.04, 0.0));
    assert_eq!(out.command.failsafe_cause, Some(FailsafeCause::ClientAbort));
    let (cmd, end) = s.on_watchdog(0.5);
    assert_eq!((cmd.sequence, cmd.sample_time_s), (3, 1.04));
    assert_eq!(cmd.failsafe_cause, Some(FailsafeCause::ClientAbort));
    assert_eq!((end.reason, end.bad_states), (EndReason::Aborted, 0));
    assert_eq!(s.controller().steps, 1);
    assert_eq!(s.controller().begins, 1);
    assert_eq!(s.controller().holds, 0);

    // No state after the abort: the watchdog's failsafe, reason still Aborted.
    let mut s = session(SessionConfig::new(line()));
    s.on_state(&state(5, 2.0, 0.0));
    s.on_action(ClientAction::Abort);
    let (cmd, end) = s.on_watchdog(0.5);
    assert_eq!((cmd.sequence, cmd.mode), (5, CommandMode::Failsafe));
    assert_eq!(cmd.trigger, CommandTrigger::Watchdog);
    assert_eq!(cmd.failsafe_cause, Some(FailsafeCause::ClientAbort));
    assert!(cmd.failsafe_reason.starts_with(ABORT_REASON));
    assert_eq!(end.reason, EndReason::Aborted);
    assert_eq!(end.commands_sent, 2);

    // The client closes after the abort: Aborted, no command.
    let mut s = session(SessionConfig::new(line()));
    s.on_state(&state(5, 2.0, 0.0));
    s.on_action(ClientAction::Abort);
    let end = s.finish(EndReason::ClientClosed, "closed");
    assert_eq!((end.reason, end.commands_sent), (EndReason::Aborted, 1));
    // A shutdown keeps its own reason.
    let mut s = session(SessionConfig::new(line()));
    s.on_action(ClientAction::Abort);
    let end = s.finish(EndReason::ServerShutdown, "bye");
    assert_eq!(end.reason, EndReason::ServerShutdown);
}

#[test]
fn watchdog_answers_the_missing_state_once() {
    let mut s = session(SessionConfig::new(line()));
    s.on_state(&state(41, 2.0, 0.0));
    let (cmd, end) = s.on_watchdog(0.75);
    // It answers no state: the last good one's sequence and sample time,
    // valid for the gap plus the validity.
    assert_eq!((cmd.sequence, cmd.sample_time_s), (41, 2.0));
    assert!((cmd.valid_until_s - (2.0 + 0.75 + 0.1)).abs() < 1e-12);
    assert_eq!(cmd.mode, CommandMode::Failsafe);
    assert_eq!(cmd.trigger, CommandTrigger::Watchdog);
    assert_eq!(cmd.failsafe_cause, Some(FailsafeCause::Watchdog));
    assert!(cmd.failsafe_reason.starts_with("watchdog"));
    assert_eq!(end.reason, EndReason::Watchdog);
    assert_eq!(end.commands_sent, 2);
    let mut fresh = session(SessionConfig::new(line()));
    let (cmd, _) = fresh.on_watchdog(0.5);
    assert_eq!((cmd.sequence, cmd.sample_time_s), (0, 0.0));
    assert!((cmd.valid_until_s - 0.6).abs() < 1e-12);
}

#[test]
fn config_validation_names_fields() {
    let f = |m: &dyn Fn(&mut SessionConfig)| {
        let mut c = SessionConfig::new(line());
        m(&mut c);
        c.validate().unwrap_err().field
    };
    assert_eq!(f(&|c| c.watchdog_timeout_s = 0.0), "watchdog_timeout_s");
    assert_eq!(f(&|c| c.watchdog_timeout_s = 1e300), "watchdog_timeout_s");
    assert_eq!(
        f(&|c| c.command_validity_s = f64::NAN),
        "command_validity_s"
    );
    assert_eq!(f(&|c| c.max_bad_states = 0), "max_bad_states");
    assert_eq!(
        f(&|c| c.quaternion_norm_tolerance = -1.0),
        "quaternion_norm_tolerance"
    );
    assert_eq!(
        f(&|c| c.start_mode = StartMode::StabiliseThenTrack(-1.0)),
        "stabilise_duration_s"
    );
    assert_eq!(f(&|c| c.output.channel_limit = 2.0), "output.channel_limit");
    assert_eq!(f(&|c| c.vehicle.mass_kg = 0.0), "vehicle.mass_kg");
}

#[test]
fn non_finite_controller_output_becomes_failsafe() {
    struct Nan;
    impl ControlLaw for Nan {
        fn step(&mut self, s: &ValidState) -> ControlStep {
            ControlStep {
                flap_frequency_hz: f64::NAN,
                ..ControlStep::at_rest(s.position)
            }
        }
        fn begin_tracking(&mut self, _: &ValidState, _: TrackingSetup) {}
        fn hold(&mut self, _: &ValidState) {}
        fn mode(&self) -> LawMode {
            LawMode::Stabilising
        }
    }
    let mut s = Session::new(SessionConfig::new(line()), Nan);
    let out = s.on_state(&state(0, 0.0, 0.0));
    assert_eq!(out.command.mode, CommandMode::Failsafe);
    assert!(out.command.failsafe_reason.contains("non-finite"));
    assert_eq!(
        out.command.failsafe_cause,
        Some(FailsafeCause::NonFiniteState)
    );
}

#[test]
fn quaternions_unit_up_to_rounding_pass_unchanged() {
    // A quaternion as a client computes it: unit up to rounding, taken as is
    // (so the stream adds nothing to the client's numbers) ...
    for (r, p, y) in [(0.1f64, -0.2f64, 0.3f64), (1.0, 0.5, -2.0), (0.0, 0.0, 0.7)] {
        let q = UnitQuaternion::from_euler_angles(r, p, y).into_inner();
        let n = q.norm();
        assert!((n - 1.0).abs() <= UNIT_NORM_ROUNDING);
        assert_eq!(*normalise(q, n).quaternion(), q);
    }
    // ... anything further from 1 (within the tolerance) is normalised.
    let q = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3).into_inner() * 1.005;
    let u = normalise(q, q.norm());
    assert!((u.quaternion().norm() - 1.0).abs() < 1e-15);
    assert!((u.quaternion() - q / q.norm()).norm() < 1e-15);
}

/// Records the state the law is given (hover command, stabilising).
struct Seen(Option<ValidState>);

impl ControlLaw for Seen {
    fn step(&mut self, s: &ValidState) -> ControlStep {
        self.0 = Some(*s);
        ControlStep {
            flap_frequency_hz: 11.0,
            ..ControlStep::at_rest(s.position)
        }
    }
    fn begin_tracking(&mut self, _s: &ValidState, _setup: TrackingSetup) {}
    fn hold(&mut self, _s: &ValidState) {}
    fn mode(&self) -> LawMode {
        LawMode::Stabilising
    }
}

fn estimating(body_rate: BodyRate) -> SessionConfig {
    let mut cfg = SessionConfig::new(line());
    cfg.start_mode = StartMode::WaitForBegin;
    cfg.state_estimation = StateEstimation::Estimator {
        config: EstimatorConfig {
            lead_s: 0.02,
            ..EstimatorConfig::default()
        },
        body_rate,
    };
    cfg.validate().unwrap();
    cfg
}

fn pose(seq: u64, t: f64) -> StateSample {
    StateSample {
        velocity: None,
        angular_velocity: None,
        ..state(seq, t, 0.4 * t)
    }
}

#[test]
fn estimator_sessions_take_poses_only_and_lead_the_controller() {
    let mut s = Session::new(estimating(BodyRate::Estimated), Seen(None));
    for k in 0..300u64 {
        let t = 0.01 * k as f64;
        let out = s.on_state(&pose(k, t));
        assert!(
            out.command.failsafe_reason.is_empty(),
            "{k}: {}",
            out.command.failsafe_reason
        );
        // commands echo the sample time, the controller runs lead_s ahead
        assert_eq!(out.command.sample_time_s, t);
        assert_eq!(out.command.valid_until_s, t + 0.1);
        let seen = s.controller().0.unwrap();
        assert!((seen.time - (t + 0.02)).abs() < 1e-12);
        if k == 299 {
            // unbiased on the ramp, predicted to the present
            assert!((seen.velocity - Vector3::new(0.4, 0.0, 0.0)).norm() < 1e-8);
            assert!((seen.position.x - 0.4 * (t + 0.02)).abs() < 1e-9);
        }
    }
    // a gap restarts the estimator (at rest, at the pose)
    s.on_state(&pose(300, 3.5));
    let seen = s.controller().0.unwrap();
    assert_eq!(seen.velocity, Vector3::zeros());
    assert_eq!(seen.position.x, 0.4 * 3.5);
    // the body rate from the state: required then, passed through
    let mut g = Session::new(estimating(BodyRate::Gyro), Seen(None));
    let out = g.on_state(&pose(0, 0.0));
    assert!(
        out.command
            .failsafe_reason
            .contains("angular_velocity_rad_per_s is missing")
    );
    let w = Vector3::new(0.1, -0.2, 0.3);
    g.on_state(&StateSample {
        angular_velocity: Some(w),
        ..pose(1, 0.01)
    });
    assert_eq!(g.controller().0.unwrap().angular_velocity, w);
    // without an estimator the velocity is required
    let mut n = Session::new(SessionConfig::new(line()), Seen(None));
    let out = n.on_state(&pose(0, 0.0));
    assert!(
        out.command
            .failsafe_reason
            .contains("velocity_m_per_s is missing")
    );
}

#[test]
fn estimator_config_errors_name_the_field() {
    for (c, field) in [
        (
            EstimatorConfig {
                lead_s: 2.0,
                ..EstimatorConfig::model_aided()
            },
            "state_estimation.lead_s",
        ),
        (
            EstimatorConfig {
                position_noise_m: -1.0,
                ..EstimatorConfig::model_aided()
            },
            "state_estimation.position_noise_m",
        ),
    ] {
        let mut cfg = SessionConfig::new(line());
        cfg.state_estimation = StateEstimation::Estimator {
            config: c,
            body_rate: BodyRate::Estimated,
        };
        assert_eq!(cfg.validate().unwrap_err().field, field);
    }
}

#[test]
fn drain_holds_with_the_controller_on_the_last_good_state() {
    let mut s = session(SessionConfig::new(line()));
    for k in 1..=5u64 {
        s.on_state(&state(k, 0.1 * k as f64, 0.2 + 0.04 * k as f64));
    }
    // a bad state after the last good one changes nothing
    let bad = s.on_state(&state(u64::MAX, 0.6, 0.0));
    assert_eq!(bad.command.mode, CommandMode::Failsafe);
    let steps = s.controller().steps;
    let (cmd, end) = s.drain(DrainMode::Hold, 0.25);
    assert_eq!(cmd.mode, CommandMode::Holding);
    // A HOLDING command is no failsafe: no cause, no reason; the trigger
    // says it is the shutdown's.
    assert_eq!(cmd.failsafe_reason, "");
    assert_eq!(cmd.failsafe_cause, None);
    assert_eq!(cmd.trigger, CommandTrigger::Shutdown);
    // It answers no state: the last good one's sequence and sample time.
    assert_eq!((cmd.sequence, cmd.sample_time_s), (5, 0.5));
    assert!((cmd.valid_until_s - (0.5 + 0.25 + 0.1)).abs() < 1e-12);
    // the law was asked to hold, and stepped once more, on the last good state
    assert_eq!(s.controller().holds, 1);
    assert_eq!(s.controller().steps, steps + 1);
    assert_eq!(s.controller().hold_at, Vector3::new(0.4, 0.0, 1.0));
    assert_eq!(end.reason, EndReason::ServerShutdown);
    assert_eq!((end.commands_sent, end.states_received), (7, 6));
    assert!(s.is_ended());

    // failsafe mode, and hold mode without any good state: failsafe
    let mut s = session(SessionConfig::new(line()));
    s.on_state(&state(1, 0.1, 0.0));
    let (cmd, _) = s.drain(DrainMode::Failsafe, 0.0);
    assert_eq!(cmd.mode, CommandMode::Failsafe);
    assert_eq!(cmd.failsafe_reason, SHUTDOWN_REASON);
    assert_eq!(cmd.failsafe_cause, Some(FailsafeCause::ServerShutdown));
    assert_eq!(cmd.trigger, CommandTrigger::Shutdown);
    let mut s = session(SessionConfig::new(line()));
    let (cmd, end) = s.drain(DrainMode::Hold, 0.3);
    assert_eq!(
        (cmd.mode, cmd.sequence, cmd.sample_time_s),
        (CommandMode::Failsafe, 0, 0.0)
    );
    assert_eq!(cmd.failsafe_cause, Some(FailsafeCause::ServerShutdown));
    assert_eq!(s.controller().steps, 0);
    assert_eq!(end.reason, EndReason::ServerShutdown);
}

#[test]
fn sequence_window_and_envelope_make_bad_states() {
    let mut cfg = SessionConfig::new(line());
    cfg.envelope.max_sequence_jump = 10;
    let mut s = session(cfg);
    let first = s.on_state(&state(MAX_SEQUENCE + 1, 0.0, 0.0));
    assert!(
        first
            .command
            .failsafe_reason
            .contains("largest accepted sequence")
    );
    assert_eq!(
        s.on_state(&state(5, 0.1, 0.0)).command.mode,
        CommandMode::Tracking
    );
    let jump = s.on_state(&state(16, 0.2, 0.0));
    assert!(
        jump.command.failsafe_reason.contains("more than 10 ahead"),
        "{}",
        jump.command.failsafe_reason
    );
    assert_eq!(
        s.on_state(&state(15, 0.2, 0.0)).command.mode,
        CommandMode::Tracking
    );
    let mut far = state(16, 0.3, 0.0);
    far.position = Some(Vector3::new(0.0, 1e300, 1e300));
    let r = s.on_state(&far).command.failsafe_reason;
    assert!(
        r.contains("position_m has magnitude 1.414") && r.contains("e300 m"),
        "{r}"
    );
}

#[test]
fn actions_are_accepted_rejected_or_ignored() {
    let mut cfg = SessionConfig::new(line());
    cfg.start_mode = StartMode::WaitForBegin;
    let mut s = session(cfg);
    s.on_state(&state(1, 0.1, 0.0));
    // Begin-tracking while stabilising (or while tracking: it restarts): accepted.
    assert_eq!(
        s.on_action(ClientAction::BeginTracking),
        ActionOutcome::Accepted
    );
    assert_eq!(s.on_action(ClientAction::Hold), ActionOutcome::Accepted);
    // A hold waits for the next state and would win: rejected.
    assert!(matches!(
        s.on_action(ClientAction::BeginTracking),
        ActionOutcome::Rejected(_)
    ));
    assert_eq!(
        s.on_state(&state(2, 0.2, 0.0)).command.mode,
        CommandMode::Holding
    );
    assert_eq!(
        s.on_action(ClientAction::BeginTracking),
        ActionOutcome::Accepted
    );
    assert_eq!(
        s.on_state(&state(3, 0.3, 0.0)).command.mode,
        CommandMode::Tracking
    );
    let _ = s.finish(EndReason::ClientClosed, "bye");
    assert!(matches!(
        s.on_action(ClientAction::Hold),
        ActionOutcome::Ignored(_)
    ));
}

#[test]
fn failsafe_causes_of_states_and_of_the_controller() {
    let mut s = session(SessionConfig::new(line()));
    let mut nan_time = state(1, f64::NAN, 0.0);
    nan_time.sample_time_s = f64::INFINITY;
    let c = s.on_state(&nan_time).command;
    assert_eq!(c.failsafe_cause, Some(FailsafeCause::NonFiniteState));
    let mut q = state(1, 0.1, 0.0);
    q.attitude = Some(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
    let c = s.on_state(&q).command;
    assert_eq!(c.failsafe_cause, Some(FailsafeCause::NonFiniteState));
    let mut missing = state(1, 0.1, 0.0);
    missing.attitude = None;
    let c = s.on_state(&missing).command;
    assert_eq!(c.failsafe_cause, Some(FailsafeCause::BadState));
    let good = s.on_state(&state(1, 0.1, 0.0)).command;
    assert_eq!(
        (good.failsafe_cause, good.trigger),
        (None, CommandTrigger::State)
    );
    let _ = s.finish(EndReason::ClientClosed, "bye");
    let c = s.on_state(&state(2, 0.2, 0.0)).command;
    assert_eq!(c.failsafe_cause, Some(FailsafeCause::SessionEnded));
    assert_eq!(
        FailsafeCause::of_controller(FailsafeReason::UpsideDown.as_str()),
        FailsafeCause::UpsideDown
    );
    assert_eq!(
        FailsafeCause::of_controller(FailsafeReason::NonFiniteState.as_str()),
        FailsafeCause::NonFiniteState
    );
}
