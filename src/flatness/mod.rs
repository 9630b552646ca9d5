//! Differential flatness of the FWAV (paper section III-A): from the flat
//! outputs `sigma = (x, y, z)` and their derivatives up to snap, the states
//! and inputs of the vehicle.
//!
//! Principal types: [`FlatnessSample`] (state and inputs at one instant),
//! [`FlatnessOptions`] (heading hold), [`Sampling`] (which instants),
//! [`Feasibility`] (where the inputs leave the actuator ranges). Functions:
//! [`evaluate_sample`] (one instant, allocation-free) and [`evaluate`] (a
//! sampled trajectory with its feasibility summary).
//!
//! # The map, step by step
//!
//! Inputs: velocity `v`, acceleration `a`, jerk `j`, snap `s` (inertial).
//!
//! 1. **Heading** `psi = atan2(y_dot, x_dot)` (ERRATA 1), unwrapped against
//!    the previous sample; `psi_dot = (x_dot y_ddot - y_dot x_ddot) / v_h^2`
//!    and `psi_ddot` its exact derivative (uses jerk). Where the horizontal
//!    speed `v_h` is below `heading_hold_speed_m_per_s` (default 1e-3 m/s) the
//!    heading is undefined: the previous heading is held (before any defined
//!    heading, the caller's `initial_heading_rad`, default 0) with zero rate
//!    and acceleration, and the sample is flagged `heading_held`. Leaving a
//!    hold, the heading jumps to the velocity direction (an honest
//!    discontinuity of the `psi = atan2` assumption, not smoothed).
//! 2. **Vertical frame** (inertial rotated by `psi` about z): `^V v = R(psi)^T v`
//!    (= `(v_h, 0, z_dot)`: the non-holonomic `^V v_y = 0` holds by
//!    construction), and `^V v_dot = R^T a - psi_dot e3 x ^V v`, the time
//!    derivative of its components. (The paper's eqs. vertical3-4 carry the
//!    opposite sign on the `omega_psi` terms; the derivative above is the
//!    kinematic identity, checked against finite differences in the tests.)
//! 3. **Force balance** in the vertical frame (eqs. vertical3-5, thrustx,
//!    thrustz): `m R^T (a + g e3) = T + F_d` with the vertical-frame drag
//!    `F_d,i = -^V k_d,i sgn(^V v_i) ^V v_i^2`. All three rows are used: with
//!    `^V v_y = ^V v_y_dot = 0`, row y says the lateral thrust supplies the
//!    centripetal force (`^V F_th,y = m psi_dot v_h`), which fixes the bank.
//!    Thrust `||T||`, flapping frequency `f = sqrt(||T|| / k_tf)`, and the
//!    body z axis in the vertical frame `b = T / ||T||`.
//! 4. **Reduced attitude and q_e**: `q_e` is the paper's
//!    `q_er = s_e [Gamma.e3 + 1, Gamma x e3]`, normalised, with **s_e = +1**
//!    (scalar part >= 0). It is the shortest-arc rotation taking `Gamma` to
//!    `e3`, equivalently `e3` to `b`, so `Gamma = R(q_e)^T e3 = (-b_x, -b_y, b_z)`
//!    and the thrust components are `^V F_th = k_tf f^2 (-Gamma_x, -Gamma_y,
//!    Gamma_z)` as in eqs. thrustx/thrustz. The sign `s_e` does not change
//!    the rotation; `+1` keeps `q_e` continuous for `b` off `-e3`.
//! 5. **Attitude** `R = R(psi) R(q_e)`, i.e. `q = q_psi (x) q_e` with
//!    `q_psi = [cos(psi/2), 0, 0, sin(psi/2)]`. Because `psi` is unwrapped,
//!    `q` is continuous in time (a full turn returns `-q`, the same rotation).
//! 6. **Body rate and acceleration**, analytically: `T_dot`, `T_ddot` from
//!    jerk and snap (and the drag's derivatives), then `b_dot`, `b_ddot`,
//!    `q_e_dot`, `q_e_ddot`, `q_dot`, `q_ddot` by the product and quotient
//!    rules; `omega = 2 vec(q* q_dot)` and `omega_dot = 2 vec(q* q_ddot)`
//!    (exact: `q_dot* q_dot` is real).
//! 7. **Tail inputs**: the required torque `J omega_dot + omega x J omega`
//!    minus the deflection-free torques (wind vane, rate damping) must come
//!    from the tail (eq. tau_theta): the roll row gives the rudder, the pitch
//!    row the elevator (the paper's choice: the rudder's yaw torque is
//!    small). The yaw row is then over-determined; what it leaves unbalanced
//!    is reported as `yaw_torque_residual_nm`.
//!
//! The flapping frequency and deflections are the *actuator states* the
//! model needs. `flap_command_hz = f + k_flap,c f_dot` is the command that
//! makes the first-order flapping actuator produce `f` exactly.
//!
//! # Singularities
//!
//! - `v_h` below the threshold: heading held (step 1).
//! - Required vertical thrust `<= 0` (descending faster than free fall
//!   allows): flagged `non_positive_thrust`, reported infeasible. The
//!   attitude is still the one pointing the thrust along `T` unless `T` is
//!   zero or points straight down (`degenerate_attitude`): then the level
//!   attitude `R(psi)` is used.
//! - Tail gain ~0 (e.g. no flapping and no airspeed): the deflection is set
//!   to 0, flagged `control_authority_lost`, reported infeasible.
//!
//! ```
//! use fwav::flatness::{evaluate, FlatnessOptions, Sampling};
//! use fwav::trajectory::{Segment, Trajectory};
//! use fwav::vehicle::VehicleParams;
//! // Hover at (0, 0, 1) for 1 s.
//! let tr = Trajectory::new(vec![Segment::new(1.0, [vec![0.0], vec![0.0], vec![1.0]])]).unwrap();
//! let p = VehicleParams::default();
//! let out = evaluate(&tr, &Sampling::new(10.0), &p, &FlatnessOptions::default()).unwrap();
//! assert_eq!(out.samples.len(), 11);
//! let s = &out.samples[5];
//! assert!((s.thrust_n - p.mass_kg * p.gravity_m_per_s2).abs() < 1e-12);
//! assert!((s.flap_frequency_hz - p.hover_frequency_hz()).abs() < 1e-9);
//! assert!(s.heading_held && s.rudder_rad == 0.0 && s.elevator_rad == 0.0);
//! ```

mod fasteval;
mod feasibility;
mod map;
mod torque;

pub use feasibility::{
    Feasibility, FeasibilityInterval, FeasibilityKind, FeasibilityTracker, feasibility,
};
pub use map::{
    DEFAULT_HEADING_HOLD_SPEED_MPS, FlatnessOptions, FlatnessSample, HeadingState, ZERO_THRUST_N,
    evaluate_sample,
};

use crate::budget::Budget;
use crate::error::{InvalidInput, WorkError};
use crate::trajectory::Trajectory;
use crate::vehicle::VehicleParams;

/// Which instants to sample: `t_k = start + k / rate` for `t_k < end`, and
/// `end` itself always (times in s from the trajectory start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampling {
    /// Sample rate, Hz (> 0).
    pub rate_hz: f64,
    /// First sample time, s (default 0).
    pub start_s: Option<f64>,
    /// Last sample time, s (default: the trajectory's end).
    pub end_s: Option<f64>,
}

/// Sample times within this fraction of a period of the end are merged
/// with the end sample.
const END_MERGE: f64 = 1e-9;

impl Sampling {
    /// Whole-trajectory sampling at `rate_hz`.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            start_s: None,
            end_s: None,
        }
    }

    /// Validates against a trajectory of `duration` s and returns the
    /// resolved `(start, end)`. Field names are those of the wire request
    /// (`sampling.rate_hz`, `sampling.start_s`, `sampling.end_s`).
    pub fn resolve(&self, duration: f64) -> Result<(f64, f64), InvalidInput> {
        crate::error::require_positive("sampling.rate_hz", self.rate_hz)?;
        let start = self.start_s.unwrap_or(0.0);
        let end = self.end_s.unwrap_or(duration);
        if !(start.is_finite() && (0.0..=duration).contains(&start)) {
            return Err(InvalidInput::new(
                "sampling.start_s",
                format!("must be finite and within [0, {duration}] s, got {start}"),
            ));
        }
        if !(end.is_finite() && end >= start && end <= duration) {
            return Err(InvalidInput::new(
                "sampling.end_s",
                format!("must be finite and within [start_s = {start}, {duration}] s, got {end}"),
            ));
        }
        Ok((start, end))
    }

    /// Number of samples for a resolved `(start, end)` (saturating; compare
    /// with a limit before allocating).
    pub fn count(&self, start: f64, end: f64) -> u64 {
        let periods = (end - start) * self.rate_hz;
        let whole = (periods + END_MERGE).floor();
        // regular samples k = 0..=whole, plus the end when it is not one of them
        let regular = whole as u64; // saturating cast
        let extra = u64::from(periods - whole > END_MERGE);
        regular.saturating_add(1).saturating_add(extra)
    }

    /// Time of sample `k` of `count` for a resolved `(start, end)`, s.
    #[inline]
    pub fn time(&self, k: u64, count: u64, start: f64, end: f64) -> f64 {
        if k + 1 >= count {
            end
        } else {
            (start + k as f64 / self.rate_hz).min(end)
        }
    }
}

/// A sampled flatness evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatnessEvaluation {
    /// The samples in time order.
    pub samples: Vec<FlatnessSample>,
    /// Feasibility of the sampled inputs.
    pub feasibility: Feasibility,
}

/// Samples `traj` and evaluates the flatness map at every instant, with the
/// feasibility summary. Errors name the offending field (sampling, options);
/// `max_samples` limits are the caller's (see [`Sampling::count`]).
pub fn evaluate(
    traj: &Trajectory,
    sampling: &Sampling,
    params: &VehicleParams,
    opts: &FlatnessOptions,
) -> Result<FlatnessEvaluation, InvalidInput> {
    match evaluate_budgeted(traj, sampling, params, opts, &Budget::unlimited()) {
        Ok(e) => Ok(e),
        Err(WorkError::Invalid(e)) => Err(e),
        Err(WorkError::Interrupted(i)) => {
            unreachable!("an unlimited budget never interrupts ({i})")
        }
    }
}

/// Samples between budget checks in [`evaluate_budgeted`].
pub const CHECK_EVERY_SAMPLES: u64 = 1024;

/// [`evaluate`] under a work [`Budget`], checked before the evaluator is
/// built and every [`CHECK_EVERY_SAMPLES`] samples: the same answer while
/// the budget lasts, [`WorkError::Interrupted`] once it has run out or been
/// cancelled (the samples so far are dropped).
pub fn evaluate_budgeted(
    traj: &Trajectory,
    sampling: &Sampling,
    params: &VehicleParams,
    opts: &FlatnessOptions,
    budget: &Budget,
) -> Result<FlatnessEvaluation, WorkError> {
    budget.check()?;
    opts.validate()?;
    let (start, end) = sampling.resolve(traj.duration())?;
    let count = sampling.count(start, end);
    let count_usize = usize::try_from(count)
        .map_err(|_| InvalidInput::new("sampling.rate_hz", "too many samples"))?;
    let mut samples = Vec::new();
    samples.try_reserve_exact(count_usize).map_err(|_| {
        InvalidInput::new("sampling.rate_hz", format!("too many samples ({count})"))
    })?;
    let mut heading = HeadingState::new(opts);
    let mut tracker = FeasibilityTracker::new();
    let mut ev = fasteval::Evaluator::new(traj);
    for k in 0..count {
        if k.is_multiple_of(CHECK_EVERY_SAMPLES) {
            budget.check()?;
        }
        let t = sampling.time(k, count, start, end);
        let s = evaluate_sample(&ev.eval(t), params, opts, &mut heading);
        tracker.push(&s, params);
        samples.push(s);
    }
    Ok(FlatnessEvaluation {
        samples,
        feasibility: tracker.finish(),
    })
}

/// Evaluates the map at the given times (in order) into `out` (cleared
/// first; reuses its allocation). For benchmarks and callers that sample
/// on their own grid.
pub fn evaluate_into(
    traj: &Trajectory,
    times: &[f64],
    params: &VehicleParams,
    opts: &FlatnessOptions,
    out: &mut Vec<FlatnessSample>,
) {
    out.clear();
    out.reserve(times.len());
    let mut heading = HeadingState::new(opts);
    let mut ev = fasteval::Evaluator::new(traj);
    out.extend(
        times
            .iter()
            .map(|&t| evaluate_sample(&ev.eval(t), params, opts, &mut heading)),
    );
}
