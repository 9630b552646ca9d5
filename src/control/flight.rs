//! Closed loop: the simulator ([`crate::sim`]) flown by the [`Controller`].
//!
//! Principal types: [`FlightConfig`] (trajectory, gains, models, rates,
//! [`Disturbances`], timing), [`closed_loop`] and its [`FlightReport`]
//! ([`crate::metrics::TrackingReport`] over the tracking phase, optional decimated
//! [`TraceSample`]s).
//!
//! Timing: the simulator integrates at `simulator_hz` (RK4); the controller
//! runs at `control_hz` with a zero-order hold of its commands; it sees the
//! latest motion-capture sample (rate `motion_capture_hz`, with noise and
//! latency) and runs on that sample's time stamp, as the streaming service
//! does. Tracking starts at `stabilise_s` (sim time) from the measured
//! position. The report compares the *true* position at each motion-capture
//! instant of the tracking phase with the reference at the same time
//! (trajectory time = time - tracking start), so latency shows up as error.
//!
//! Sensing ([`FlightConfig::sensing`], [`Sensing`]): by default the
//! controller sees the measured (noisy, delayed) pose with the *true*
//! (delayed) velocity and body rate, as in the issue's cases;
//! [`Sensing::GroundStation`] gives it the authors' ground-station rates
//! (finite differences of the measured poses, N-tap moving average,
//! [`crate::sim::RateSource::MovingAverage`]); [`Sensing::Estimator`] runs
//! the raw poses through a [`StateEstimator`] at the motion-capture rate
//! (every pose, not only at control instants), with the body rate from the
//! estimator or from a gyro (the true body rate of the sample: an ideal
//! onboard gyro, [`BodyRate`]). A model-aided estimator
//! ([`EstimatorConfig::model_aided`]) is built with the controller's
//! vehicle model and gets, after each controller step, the commanded flap
//! frequency and the controller's disturbance estimate as its input
//! ([`StateEstimator::set_input`]).
//!
//! The statistics come from [`crate::metrics::TrackingAccumulator`]
//! (along/cross/altitude as in the paper's Table, tangent = horizontal
//! reference velocity direction, frozen below 1e-3 m/s).
//!
//! ```
//! use std::sync::Arc;
//! use fwav::control::flight::{closed_loop, FlightConfig};
//! use fwav::trajectory::{Segment, Trajectory};
//! let line = Trajectory::new(vec![Segment::new(2.0, [vec![0.0, 0.4], vec![0.0], vec![0.0]])]).unwrap();
//! let mut cfg = FlightConfig::new(Arc::new(line));
//! cfg.stabilise_s = 0.5;
//! cfg.hold_s = 0.2;
//! let r = closed_loop(&cfg).unwrap();
//! assert!(r.diverged.is_none());
//! assert!(r.stats.position.rms < 0.1);
//! ```

use std::sync::Arc;

use nalgebra::{UnitQuaternion, Vector3};

use super::controller::{Controller, MeasuredState, Mode, OriginPolicy};
use super::estimator::{EstimatorConfig, EstimatorInput, ModelAid, StateEstimator};
use super::gains::Gains;
use crate::budget::Budget;
use crate::error::{InvalidInput, WorkError};
use crate::sim::{
    ActuatorCommand, Measurement, MotionCapture, MotionCaptureConfig, RateSource, SimConfig,
    Simulator, WindConfig, trim_hover,
};
use crate::trajectory::Trajectory;
use crate::vehicle::VehicleParams;

/// Disturbances and imperfections (all off by default).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Disturbances {
    /// Steady wind, m/s, inertial.
    pub wind_m_per_s: Vector3<f64>,
    /// Gust standard deviation per axis (Gauss-Markov), m/s; >= 0.
    pub gust_amplitude_m_per_s: f64,
    /// Gust correlation time, s; > 0 (`None`: 1 s).
    pub gust_time_constant_s: Option<f64>,
    /// Relative mismatch of the simulated vehicle's coefficients, in [0, 0.9].
    pub parameter_mismatch: f64,
    /// Motion-capture position noise (std), m; >= 0.
    pub position_noise_m: f64,
    /// Motion-capture attitude noise (std per axis), rad; >= 0.
    pub attitude_noise_rad: f64,
    /// Sensing latency, s; >= 0.
    pub latency_s: f64,
}

/// Largest accepted [`Disturbances::parameter_mismatch`].
pub const MAX_PARAMETER_MISMATCH: f64 = 0.9;

/// Largest accepted [`Disturbances::latency_s`], s.
pub const MAX_LATENCY_S: f64 = 1.0;

impl Disturbances {
    /// Checks every field; paths are the `SimulationDisturbances` wire
    /// names (`gust_amplitude_m_per_s`, `parameter_mismatch`, ...; callers
    /// prefix `disturbances`): the wind finite, amplitudes, noises and
    /// latency finite and >= 0, the gust time constant > 0, the mismatch
    /// at most [`MAX_PARAMETER_MISMATCH`] and the latency at most
    /// [`MAX_LATENCY_S`].
    pub fn validate(&self) -> Result<(), InvalidInput> {
        use crate::error::{require_finite, require_non_negative, require_positive};
        for (axis, c) in ["x", "y", "z"].iter().zip(self.wind_m_per_s.iter()) {
            require_finite(&format!("wind_m_per_s.{axis}"), *c)?;
        }
        require_non_negative("gust_amplitude_m_per_s", self.gust_amplitude_m_per_s)?;
        if let Some(t) = self.gust_time_constant_s {
            require_positive("gust_time_constant_s", t)?;
        }
        require_non_negative("parameter_mismatch", self.parameter_mismatch)?;
        require_non_negative("position_noise_m", self.position_noise_m)?;
        require_non_negative("attitude_noise_rad", self.attitude_noise_rad)?;
        require_non_negative("latency_s", self.latency_s)?;
        if self.parameter_mismatch > MAX_PARAMETER_MISMATCH {
            return Err(InvalidInput::new(
                "parameter_mismatch",
                format!("must be in [0, 0.9], got {}", self.parameter_mismatch),
            ));
        }
        if self.latency_s > MAX_LATENCY_S {
            return Err(InvalidInput::new(
                "latency_s",
                format!("must be <= 1 s, got {}", self.latency_s),
            ));
        }
        Ok(())
    }

    /// The issue's "perturbed" case: parameters off by 20 %, gusts of
    /// 0.5 m/s, motion-capture noise 2 mm and 0.5 deg, 20 ms latency.
    pub fn perturbed() -> Self {
        Self {
            wind_m_per_s: Vector3::zeros(),
            gust_amplitude_m_per_s: 0.5,
            gust_time_constant_s: None,
            parameter_mismatch: 0.2,
            position_noise_m: 0.002,
            attitude_noise_rad: 0.5_f64.to_radians(),
            latency_s: 0.02,
        }
    }
}

/// Where the controller's body rate comes from with
/// [`Sensing::GroundStation`] or [`Sensing::Estimator`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BodyRate {
    /// Derived from the attitude poses (the ground station's moving
    /// average, or the estimator's).
    #[default]
    Estimated,
    /// An ideal onboard gyro: the true body rate at the pose's sample time
    /// (no noise; delayed with the pose;
    /// [`Measurement::gyro_angular_velocity`]).
    Gyro,
}

/// What the controller is given of the motion-capture data.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Sensing {
    /// Measured pose (noise, latency) with the true velocity and body rate
    /// of the same (delayed) sample. The default, reproducing the issue's
    /// cases.
    #[default]
    Truth,
    /// The authors' ground station: velocity and body rate from finite
    /// differences of the measured poses, averaged over `taps` samples
    /// (20 in the authors' logs; lag `taps / (2 rate)`); `taps` in
    /// 1..=[`RateSource::MAX_TAPS`]. With `body_rate: Gyro` only the
    /// velocity comes from the ground station.
    GroundStation {
        /// Number of differences averaged.
        taps: usize,
        /// Source of the body rate.
        body_rate: BodyRate,
    },
    /// Raw measured poses through a [`StateEstimator`] (its `period_s`
    /// should be `1 / rates.motion_capture_hz`; model-aided with the
    /// controller's model when `config.model_aided`); the controller sees the
    /// estimate (position, velocity, attitude, and the body rate chosen by
    /// `body_rate`), at the pose time stamp plus the estimator's `lead_s`.
    Estimator {
        /// The estimator's configuration.
        config: EstimatorConfig,
        /// Source of the body rate.
        body_rate: BodyRate,
    },
}

impl Sensing {
    /// The authors' ground station, 20 taps, velocity and body rate.
    pub const AUTHORS_GROUND_STATION: Sensing = Sensing::GroundStation {
        taps: 20,
        body_rate: BodyRate::Estimated,
    };
}

/// Loop rates, Hz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    /// Simulator (RK4) rate, Hz. Default 1000.
    pub simulator_hz: f64,
    /// Controller rate (zero-order hold), Hz. Default 50.
    pub control_hz: f64,
    /// Motion-capture rate, Hz. Default 100.
    pub motion_capture_hz: f64,
}

/// The accepted range of [`Rates::simulator_hz`], Hz.
pub const SIMULATOR_HZ_RANGE: std::ops::RangeInclusive<f64> = 100.0..=10_000.0;

impl Rates {
    /// Checks every rate; paths are the `SimulationRates` wire names
    /// (`simulator_hz`, `control_hz`, `motion_capture_hz`; callers prefix
    /// `rates`): each finite and > 0, the simulator's in
    /// [`SIMULATOR_HZ_RANGE`], and neither the controller's nor the motion
    /// capture's above the simulator's.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        for (name, v) in [
            ("simulator_hz", self.simulator_hz),
            ("control_hz", self.control_hz),
            ("motion_capture_hz", self.motion_capture_hz),
        ] {
            crate::error::require_positive(name, v)?;
        }
        if !SIMULATOR_HZ_RANGE.contains(&self.simulator_hz) {
            return Err(InvalidInput::new(
                "simulator_hz",
                format!("must be in [100, 10000] Hz, got {}", self.simulator_hz),
            ));
        }
        for (name, v) in [
            ("control_hz", self.control_hz),
            ("motion_capture_hz", self.motion_capture_hz),
        ] {
            if v > self.simulator_hz {
                return Err(InvalidInput::new(
                    name,
                    "must not exceed rates.simulator_hz",
                ));
            }
        }
        Ok(())
    }
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            simulator_hz: 1000.0,
            control_hz: 50.0,
            motion_capture_hz: 100.0,
        }
    }
}

/// A closed-loop flight.
#[derive(Debug, Clone)]
pub struct FlightConfig {
    /// Reference trajectory, m.
    pub trajectory: Arc<Trajectory>,
    /// Controller gains.
    pub gains: Gains,
    /// The controller's vehicle model.
    pub model: VehicleParams,
    /// The simulated vehicle before mismatch (`None`: the model).
    pub truth: Option<VehicleParams>,
    /// Disturbances.
    pub disturbances: Disturbances,
    /// Rates.
    pub rates: Rates,
    /// Seed of gusts, noise and mismatch signs.
    pub seed: u64,
    /// Stabilisation before tracking, s (>= 0).
    pub stabilise_s: f64,
    /// Time simulated after the trajectory ends, s (>= 0).
    pub hold_s: f64,
    /// Initial position, m, inertial.
    pub initial_position: Vector3<f64>,
    /// Initial velocity, m/s, inertial.
    pub initial_velocity: Vector3<f64>,
    /// Initial heading, rad.
    pub initial_heading_rad: f64,
    /// Origin policy of the controller.
    pub origin_policy: OriginPolicy,
    /// Rate of the returned trace, Hz (0: no trace).
    pub trace_rate_hz: f64,
    /// What the controller sees of the motion capture (default
    /// [`Sensing::Truth`]).
    pub sensing: Sensing,
}

impl FlightConfig {
    /// Defaults: paper gains, default vehicle, no disturbance, default
    /// rates, seed 0, 3 s stabilisation, 1 s hold, start at rest at
    /// (0, 0, 1) m heading 0, origin at the current position, no trace.
    pub fn new(trajectory: Arc<Trajectory>) -> Self {
        Self {
            trajectory,
            gains: Gains::default(),
            model: VehicleParams::default(),
            truth: None,
            disturbances: Disturbances::default(),
            rates: Rates::default(),
            seed: 0,
            stabilise_s: 3.0,
            hold_s: 1.0,
            initial_position: Vector3::new(0.0, 0.0, 1.0),
            initial_velocity: Vector3::zeros(),
            initial_heading_rad: 0.0,
            origin_policy: OriginPolicy::CurrentPosition,
            trace_rate_hz: 0.0,
            sensing: Sensing::Truth,
        }
    }

    /// Total simulated time, s.
    pub fn total_time_s(&self) -> f64 {
        self.stabilise_s + self.trajectory.duration() + self.hold_s
    }
}

/// One decimated trace sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// Simulation time, s.
    pub time_s: f64,
    /// True position, m, inertial.
    pub position: Vector3<f64>,
    /// Reference position, m, inertial (the hold point outside tracking).
    pub reference: Vector3<f64>,
    /// True attitude, body to inertial.
    pub attitude: UnitQuaternion<f64>,
    /// Controller mode (of the last command).
    pub mode: Mode,
    /// Applied (actual actuator) flapping frequency, Hz.
    pub flap_hz: f64,
    /// Applied rudder, rad.
    pub rudder_rad: f64,
    /// Applied elevator, rad.
    pub elevator_rad: f64,
}

/// The result of [`closed_loop`].
#[derive(Debug, Clone, PartialEq)]
pub struct FlightReport {
    /// Errors over the tracking phase.
    pub stats: crate::metrics::TrackingReport,
    /// Decimated trace (empty unless `trace_rate_hz > 0`).
    pub trace: Vec<TraceSample>,
    /// Why the simulation stopped early (left the safe envelope), if it did.
    pub diverged: Option<String>,
    /// True velocity at tracking start, m/s.
    pub velocity_at_tracking_start: Vector3<f64>,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Simulation times, s, of the first and last samples in `stats` (the
    /// window the statistics cover: tracking, without stabilisation and
    /// hold); `None` when no sample was tracked.
    pub tracked_window_s: Option<(f64, f64)>,
    /// The reference at the last simulated instant minus the true position
    /// then, m, inertial: after the trajectory, the final reference point
    /// minus where the hold left the vehicle (the hold error); `None` when
    /// tracking never started.
    pub final_error_m: Option<Vector3<f64>>,
}

/// Largest position error, m, before the flight counts as diverged.
pub const DIVERGENCE_ERROR_M: f64 = 10.0;

/// Runs one closed-loop flight. Errors name the invalid configuration field
/// (`gains.*`, `vehicle.*`, `rates.*`, `disturbances.*`, ...).
pub fn closed_loop(cfg: &FlightConfig) -> Result<FlightReport, InvalidInput> {
    match closed_loop_budgeted(cfg, &Budget::unlimited()) {
        Ok(r) => Ok(r),
        Err(WorkError::Invalid(e)) => Err(e),
        Err(WorkError::Interrupted(i)) => {
            unreachable!("an unlimited budget never interrupts ({i})")
        }
    }
}

/// Simulator steps between budget checks in [`closed_loop_budgeted`].
pub const CHECK_EVERY_STEPS: u64 = 256;

/// [`closed_loop`] under a work [`Budget`], checked every
/// [`CHECK_EVERY_STEPS`] simulator steps: the same flight while the budget
/// lasts, [`WorkError::Interrupted`] once it has run out or been cancelled.
pub fn closed_loop_budgeted(
    cfg: &FlightConfig,
    budget: &Budget,
) -> Result<FlightReport, WorkError> {
    budget.check()?;
    let r = &cfg.rates;
    r.validate().map_err(|e| e.within("rates"))?;
    crate::error::require_non_negative("stabilise_duration_s", cfg.stabilise_s)?;
    crate::error::require_non_negative("hold_duration_s", cfg.hold_s)?;
    crate::error::require_non_negative("trace_rate_hz", cfg.trace_rate_hz)?;
    for (name, v) in [
        ("initial_position_m", cfg.initial_position),
        ("initial_velocity_m_per_s", cfg.initial_velocity),
    ] {
        for (axis, c) in ["x", "y", "z"].iter().zip(v.iter()) {
            crate::error::require_finite(&format!("{name}.{axis}"), *c)?;
        }
    }
    crate::error::require_finite("initial_heading_rad", cfg.initial_heading_rad)?;
    let d = &cfg.disturbances;
    d.validate().map_err(|e| e.within("disturbances"))?;
    let truth = cfg.truth.as_ref().unwrap_or(&cfg.model);
    truth
        .validate_fields()
        .map_err(|e| e.within("simulated_vehicle"))?;
    cfg.model.validate()?;
    let sim_cfg = SimConfig {
        dt_s: 1.0 / r.simulator_hz,
        control_period_s: Some(1.0 / r.control_hz),
        wind: WindConfig {
            steady_m_per_s: d.wind_m_per_s,
            gust_std_m_per_s: d.gust_amplitude_m_per_s,
            gust_time_constant_s: d.gust_time_constant_s.unwrap_or(1.0),
            ..WindConfig::default()
        },
        parameter_mismatch: d.parameter_mismatch,
        seed: cfg.seed,
        ..SimConfig::default()
    };
    let mut init = trim_hover(truth, cfg.initial_position, cfg.initial_heading_rad).state;
    init.velocity = cfg.initial_velocity;
    let mut sim = Simulator::new(truth, sim_cfg, init).map_err(|e| {
        if e.field.starts_with("vehicle.") {
            InvalidInput::new(
                e.field.replacen("vehicle.", "simulated_vehicle.", 1),
                e.message,
            )
        } else {
            e.within("disturbances")
        }
    })?;
    let rate_source = match cfg.sensing {
        Sensing::GroundStation { taps, .. } => {
            if !(1..=RateSource::MAX_TAPS).contains(&taps) {
                return Err(InvalidInput::new(
                    "sensing.taps",
                    format!("must be in 1..={}, got {taps}", RateSource::MAX_TAPS),
                )
                .into());
            }
            RateSource::MovingAverage { taps }
        }
        Sensing::Truth | Sensing::Estimator { .. } => RateSource::TruthPlusNoise,
    };
    let mut estimator = match cfg.sensing {
        Sensing::Estimator { config, body_rate } => {
            ModelAid::from_vehicle(&cfg.model)?;
            Some((
                StateEstimator::with_vehicle(config, &cfg.model).map_err(|e| {
                    if e.field.starts_with("vehicle.") {
                        e
                    } else {
                        e.within("sensing.estimator")
                    }
                })?,
                body_rate,
            ))
        }
        _ => None,
    };
    let ground_station_gyro = matches!(
        cfg.sensing,
        Sensing::GroundStation {
            body_rate: BodyRate::Gyro,
            ..
        }
    );
    let sense =
        |estimator: &mut Option<(StateEstimator, BodyRate)>, m: Measurement| -> Measurement {
            match estimator.as_mut() {
                None if ground_station_gyro => Measurement {
                    angular_velocity: m.gyro_angular_velocity,
                    ..m
                },
                None => m,
                Some((est, body_rate)) => {
                    let e = est.update(m.time_s, m.position, m.attitude);
                    Measurement {
                        time_s: m.time_s + est.config().lead_s,
                        gyro_angular_velocity: m.gyro_angular_velocity,
                        position: e.position,
                        velocity: e.velocity,
                        attitude: e.attitude,
                        angular_velocity: match body_rate {
                            BodyRate::Estimated => e.angular_velocity,
                            BodyRate::Gyro => m.gyro_angular_velocity,
                        },
                    }
                }
            }
        };
    let mut mocap = MotionCapture::new(MotionCaptureConfig {
        rate_hz: r.motion_capture_hz,
        position_noise_m: d.position_noise_m,
        attitude_noise_rad: d.attitude_noise_rad,
        latency_s: d.latency_s,
        rate_source,
        seed: cfg.seed,
        ..MotionCaptureConfig::default()
    })
    .map_err(|e| e.within("disturbances"))?;
    let mut ctrl = Controller::new(cfg.trajectory.clone(), cfg.gains.clone(), cfg.model.clone())
        .map_err(|e| {
            if e.field.starts_with("vehicle.") {
                e
            } else {
                e.within("gains")
            }
        })?;
    ctrl.set_origin_policy(cfg.origin_policy);

    let total = cfg.total_time_s();
    let dt = sim.dt_s();
    let n_steps = (total / dt).round() as u64;
    let metric_every = ((r.simulator_hz / r.motion_capture_hz).round() as u64).max(1);
    let trace_every = if cfg.trace_rate_hz > 0.0 {
        Some(((r.simulator_hz / cfg.trace_rate_hz).round() as u64).max(1))
    } else {
        None
    };
    let mut trace = Vec::new();
    if let Some(k) = trace_every {
        trace.reserve((n_steps / k + 1) as usize);
    }
    let mut acc = crate::metrics::TrackingAccumulator::new();
    let mut latest = mocap
        .update(sim.time_s(), sim.state())
        .map(|m| sense(&mut estimator, m));
    let mut cmd = ActuatorCommand::new(init.flap_hz, 0.0, 0.0);
    let mut mode = Mode::Stabilising;
    let mut tracking_started = false;
    let mut v_start = Vector3::zeros();
    let mut diverged = None;
    let traj = &cfg.trajectory;
    for k in 0..n_steps {
        if k.is_multiple_of(CHECK_EVERY_STEPS) {
            budget.check()?;
        }
        let t = sim.time_s();
        if sim.control_due()
            && let Some(m) = latest
        {
            if !tracking_started && t >= cfg.stabilise_s - 0.5 * dt {
                ctrl.begin_tracking(m.time_s, m.position);
                tracking_started = true;
                v_start = sim.state().velocity;
            }
            let ms = MeasuredState {
                position: m.position,
                velocity: m.velocity,
                attitude: m.attitude,
                angular_velocity: m.angular_velocity,
            };
            let c = ctrl.step(&ms, m.time_s);
            if let Some((est, _)) = estimator.as_mut() {
                est.set_input(EstimatorInput {
                    flap_command_hz: c.flap_hz,
                    disturbance_m_per_s2: ctrl.disturbance_estimate(),
                    rudder_command_rad: c.rudder_rad,
                    elevator_command_rad: c.elevator_rad,
                });
            }
            mode = c.mode;
            cmd = ActuatorCommand::new(c.flap_hz, c.rudder_rad, c.elevator_rad);
        }
        let s = *sim.state();
        let in_tracking = tracking_started && {
            let tt = t - ctrl.tracking_start();
            (0.0..=traj.duration()).contains(&tt)
        };
        let reference = if tracking_started {
            let tt = (t - ctrl.tracking_start()).clamp(0.0, traj.duration());
            traj.eval(tt)
        } else {
            traj.eval(0.0)
        };
        let ref_pos = reference.position + ctrl.origin();
        if in_tracking && k % metric_every == 0 {
            acc.push(t, ref_pos, reference.velocity, s.position);
        }
        if let Some(every) = trace_every
            && k % every == 0
        {
            trace.push(TraceSample {
                time_s: t,
                position: s.position,
                reference: if tracking_started {
                    ref_pos
                } else {
                    cfg.initial_position
                },
                attitude: s.attitude,
                mode,
                flap_hz: s.flap_hz,
                rudder_rad: s.rudder_rad,
                elevator_rad: s.elevator_rad,
            });
        }
        if tracking_started && (ref_pos - s.position).norm() > DIVERGENCE_ERROR_M {
            diverged = Some(format!(
                "position error above {DIVERGENCE_ERROR_M} m at t = {t:.3} s"
            ));
            break;
        }
        if s.reduced_attitude().z < 0.0 {
            diverged = Some(format!("vehicle inverted at t = {t:.3} s"));
            break;
        }
        if let Err(e) = sim.step(&cmd) {
            diverged = Some(format!("simulator: {e}"));
            break;
        }
        if let Some(m) = mocap.update(sim.time_s(), sim.state()) {
            latest = Some(sense(&mut estimator, m));
        }
    }
    let final_error = tracking_started.then(|| {
        let tt = (sim.time_s() - ctrl.tracking_start()).clamp(0.0, traj.duration());
        traj.position(tt) + ctrl.origin() - sim.state().position
    });
    Ok(FlightReport {
        stats: acc.report(),
        trace,
        diverged,
        velocity_at_tracking_start: v_start,
        simulated_s: sim.time_s(),
        tracked_window_s: acc.time_span(),
        final_error_m: final_error,
    })
}
