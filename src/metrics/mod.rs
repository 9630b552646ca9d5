//! Tracking-error metrics: along-track, cross-track and altitude errors (MAX
//! and RMS) as in the paper's Table, plus statistics of the 3-D error norm.
//!
//! Principal types: [`TrackingAccumulator`] (streaming, allocation-free
//! [`TrackingAccumulator::push`]), [`TrackingReport`] and [`ErrorStats`] (the
//! result), [`TangentTracker`] (the frozen-tangent rule), and for recorded
//! flights [`evaluate_recorded`] with [`EvaluationOptions`] and the CSV loader
//! in [`flight_log`].
//!
//! ## Definitions (inertial frame, z up, metres)
//!
//! - Position error `e = p_d - p` (desired minus measured).
//! - Tangent `t = (cos chi, sin chi, 0)` with `chi = atan2(v_y, v_x)` of the
//!   *reference* velocity (the authors' analysis script swapped the
//!   arguments; this module does not).
//! - Where the reference horizontal speed is below
//!   [`TANGENT_SPEED_THRESHOLD_MPS`] (1e-3 m/s) the tangent is *frozen* at its
//!   last defined value; before any defined tangent it is `+x`. So a hover
//!   reference measures along-track as the x error and cross-track as the y
//!   error, and a rest-to-rest trajectory keeps its final direction at the end.
//! - `along = e . t`, `cross = e . (e_z x t)` (positive to the left of the
//!   direction of travel), `altitude = e_z`.
//! - For each component: `max = max |e_i|`, `rms = sqrt(mean e_i^2)`; for the
//!   3-D norm: `max ||e||`, `rms = sqrt(mean ||e||^2)`.
//!
//! ```
//! use fwav::metrics::TrackingAccumulator;
//! use nalgebra::Vector3;
//! let mut acc = TrackingAccumulator::new();
//! // Reference flying +y at 1 m/s; the vehicle is 0.1 m behind and 0.2 m to the right.
//! let v = Vector3::new(0.0, 1.0, 0.0);
//! let c = acc.push(0.0, Vector3::new(0.0, 0.1, 1.0), v, Vector3::new(0.2, 0.0, 1.0));
//! assert!((c.along - 0.1).abs() < 1e-12);
//! assert!((c.cross - 0.2).abs() < 1e-12); // e = (-0.2, 0.1, 0); left of +y is -x
//! let r = acc.report();
//! assert_eq!(r.sample_count, 1);
//! assert!((r.position.rms - 0.05f64.sqrt()).abs() < 1e-12);
//! ```

pub mod flight_log;
mod recorded;

pub use recorded::{
    CHECK_EVERY_SAMPLES, EvaluationOptions, Origin, Placement, RecordedSample, TimeZero,
    accumulate_recorded, evaluate_recorded, evaluate_recorded_budgeted, placement, select_window,
};

use nalgebra::Vector3;

/// Reference horizontal speed (m/s) below which the along-track tangent is
/// frozen at its last defined value (`+x` before any).
pub const TANGENT_SPEED_THRESHOLD_MPS: f64 = 1e-3;

/// MAX and RMS of one error component, m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    /// Largest absolute value, m.
    pub max: f64,
    /// Root mean square, m.
    pub rms: f64,
}

/// Error statistics of a tracked path against its reference (the paper's Table).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingReport {
    /// Along-track error, m.
    pub along_track: ErrorStats,
    /// Cross-track error, m.
    pub cross_track: ErrorStats,
    /// Altitude error, m.
    pub altitude: ErrorStats,
    /// 3-D error norm `||e||`, m.
    pub position: ErrorStats,
    /// Number of samples.
    pub sample_count: u64,
    /// Time covered: last minus first sample time, s (summed over pooled
    /// accumulators).
    pub duration_s: f64,
}

/// The error of one sample split along the reference path, m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorComponents {
    /// `e . t`, m.
    pub along: f64,
    /// `e . (e_z x t)`, m.
    pub cross: f64,
    /// `e_z`, m.
    pub altitude: f64,
    /// `||e||`, m.
    pub norm: f64,
}

/// The horizontal unit tangent of the reference path with the frozen-tangent
/// rule (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentTracker {
    tangent: [f64; 2],
}

impl Default for TangentTracker {
    fn default() -> Self {
        Self::new()
    }
}

impl TangentTracker {
    /// A tracker whose tangent is `+x` until a reference velocity defines one.
    pub const fn new() -> Self {
        Self {
            tangent: [1.0, 0.0],
        }
    }

    /// Updates with the reference velocity (m/s, inertial) and returns the
    /// unit tangent `(cos chi, sin chi)`. Non-finite velocities and speeds
    /// below [`TANGENT_SPEED_THRESHOLD_MPS`] leave it unchanged.
    #[inline]
    pub fn update(&mut self, reference_velocity: &Vector3<f64>) -> [f64; 2] {
        let (vx, vy) = (reference_velocity.x, reference_velocity.y);
        let speed = vx.hypot(vy);
        if speed.is_finite() && speed >= TANGENT_SPEED_THRESHOLD_MPS {
            let chi = vy.atan2(vx);
            self.tangent = [chi.cos(), chi.sin()];
        }
        self.tangent
    }

    /// The current unit tangent.
    pub fn tangent(&self) -> [f64; 2] {
        self.tangent
    }
}

/// Splits `e = p_d - p` (m, inertial) along the unit horizontal tangent.
#[inline]
pub fn decompose(error: &Vector3<f64>, tangent: [f64; 2]) -> ErrorComponents {
    let [tx, ty] = tangent;
    ErrorComponents {
        along: error.x * tx + error.y * ty,
        // e_z x t = (-t_y, t_x, 0)
        cross: -error.x * ty + error.y * tx,
        altitude: error.z,
        norm: error.norm(),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Moments {
    max: f64,
    sum_sq: f64,
}

impl Moments {
    #[inline]
    fn push(&mut self, v: f64) {
        self.max = self.max.max(v.abs());
        self.sum_sq += v * v;
    }
    fn merge(&mut self, o: &Self) {
        self.max = self.max.max(o.max);
        self.sum_sq += o.sum_sq;
    }
    fn stats(&self, n: u64) -> ErrorStats {
        if n == 0 {
            return ErrorStats::default();
        }
        ErrorStats {
            max: self.max,
            rms: (self.sum_sq / n as f64).sqrt(),
        }
    }
}

/// Streaming accumulator of tracking errors. [`Self::push`] does not
/// allocate; [`Self::report`] can be called at any time.
///
/// Non-finite errors are not accumulated (they are counted in
/// [`Self::rejected`]) so that one bad sample cannot poison a report.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackingAccumulator {
    tangent: TangentTracker,
    along: Moments,
    cross: Moments,
    altitude: Moments,
    norm: Moments,
    count: u64,
    rejected: u64,
    first_time: Option<f64>,
    last_time: f64,
    pooled_duration: f64,
}

impl TrackingAccumulator {
    /// An empty accumulator (tangent `+x`).
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one sample: reference time `time` (s), desired position `desired`
    /// (m), reference velocity (m/s, sets the tangent) and measured position
    /// `actual` (m), all inertial. Returns the error components of the sample.
    #[inline]
    pub fn push(
        &mut self,
        time: f64,
        desired: Vector3<f64>,
        reference_velocity: Vector3<f64>,
        actual: Vector3<f64>,
    ) -> ErrorComponents {
        let tangent = self.tangent.update(&reference_velocity);
        let c = decompose(&(desired - actual), tangent);
        self.push_components(time, &c);
        c
    }

    /// Adds an already decomposed sample at time `time` (s).
    #[inline]
    pub fn push_components(&mut self, time: f64, c: &ErrorComponents) {
        if !(c.along.is_finite() && c.cross.is_finite() && c.altitude.is_finite()) {
            self.rejected += 1;
            return;
        }
        self.along.push(c.along);
        self.cross.push(c.cross);
        self.altitude.push(c.altitude);
        self.norm.push(c.norm);
        self.count += 1;
        if time.is_finite() {
            if self.first_time.is_none() {
                self.first_time = Some(time);
            }
            self.last_time = time;
        }
    }

    /// Pools another accumulator into this one (e.g. several flights): sums of
    /// squares and counts add, maxima take the larger, durations add.
    pub fn merge(&mut self, other: &Self) {
        self.pooled_duration += other.own_duration() + other.pooled_duration;
        self.along.merge(&other.along);
        self.cross.merge(&other.cross);
        self.altitude.merge(&other.altitude);
        self.norm.merge(&other.norm);
        self.count += other.count;
        self.rejected += other.rejected;
    }

    fn own_duration(&self) -> f64 {
        self.first_time.map_or(0.0, |t0| self.last_time - t0)
    }

    /// Times (s, as pushed) of the first and last accumulated samples of
    /// this accumulator (not of merged ones); `None` when empty.
    pub fn time_span(&self) -> Option<(f64, f64)> {
        self.first_time.map(|t0| (t0, self.last_time))
    }

    /// Number of accumulated samples.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Number of samples refused because their error was not finite.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The statistics so far (all zero when empty).
    pub fn report(&self) -> TrackingReport {
        let n = self.count;
        TrackingReport {
            along_track: self.along.stats(n),
            cross_track: self.cross.stats(n),
            altitude: self.altitude.stats(n),
            position: self.norm.stats(n),
            sample_count: n,
            duration_s: self.own_duration() + self.pooled_duration,
        }
    }
}

/// Batch form: the report of paired slices of reference times (s), desired
/// positions (m), reference velocities (m/s) and measured positions (m).
/// Pairs beyond the shortest slice are ignored.
pub fn tracking_report(
    times: &[f64],
    desired: &[Vector3<f64>],
    reference_velocity: &[Vector3<f64>],
    actual: &[Vector3<f64>],
) -> TrackingReport {
    let mut acc = TrackingAccumulator::new();
    for (((t, d), v), a) in times
        .iter()
        .zip(desired)
        .zip(reference_velocity)
        .zip(actual)
    {
        acc.push(*t, *d, *v, *a);
    }
    acc.report()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn decomposition_is_an_orthogonal_split() {
        // Tangent at 30 degrees; along^2 + cross^2 + alt^2 = ||e||^2, and
        // rotating e with the path leaves the components unchanged.
        let chi = 30f64.to_radians();
        let t = [chi.cos(), chi.sin()];
        let e = Vector3::new(0.3, -0.7, 0.2);
        let c = decompose(&e, t);
        assert_relative_eq!(
            c.along * c.along + c.cross * c.cross + c.altitude * c.altitude,
            e.norm_squared(),
            epsilon = 1e-14
        );
        // Known answer: e purely to the left of the tangent.
        let left = Vector3::new(-chi.sin(), chi.cos(), 0.0) * 0.5;
        let c = decompose(&left, t);
        assert_relative_eq!(c.along, 0.0, epsilon = 1e-15);
        assert_relative_eq!(c.cross, 0.5, epsilon = 1e-15);
    }

    #[test]
    fn tangent_uses_atan2_vy_vx_and_freezes() {
        let mut tr = TangentTracker::new();
        assert_eq!(tr.update(&Vector3::zeros()), [1.0, 0.0]);
        // Flying +y: with swapped atan2 arguments this would be +x.
        let t = tr.update(&Vector3::new(0.0, 2.0, 0.0));
        assert_relative_eq!(t[0], 0.0, epsilon = 1e-15);
        assert_relative_eq!(t[1], 1.0, epsilon = 1e-15);
        // Below the threshold (and non-finite) the tangent is kept.
        let t2 = tr.update(&Vector3::new(9e-4, 0.0, 5.0));
        assert_eq!(t2, t);
        let t3 = tr.update(&Vector3::new(f64::NAN, 1.0, 0.0));
        assert_eq!(t3, t);
        // Just above: it follows.
        let t4 = tr.update(&Vector3::new(-1.1e-3, 0.0, 0.0));
        assert_relative_eq!(t4[0], -1.0, epsilon = 1e-12);
    }

    #[test]
    fn stats_known_answer_and_merge_equals_single_pass() {
        let mut a = TrackingAccumulator::new();
        let mut b = TrackingAccumulator::new();
        let mut all = TrackingAccumulator::new();
        let v = Vector3::new(1.0, 0.0, 0.0);
        let errs = [0.3, -0.4, 0.0, 0.1];
        for (i, ex) in errs.iter().enumerate() {
            let t = i as f64;
            let d = Vector3::new(*ex, 2.0 * ex, -ex);
            let acc = if i < 2 { &mut a } else { &mut b };
            acc.push(t, d, v, Vector3::zeros());
            all.push(t, d, v, Vector3::zeros());
        }
        let r = all.report();
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / 4.0).sqrt();
        assert_relative_eq!(r.along_track.rms, rms, epsilon = 1e-15);
        assert_relative_eq!(r.along_track.max, 0.4, epsilon = 1e-15);
        assert_relative_eq!(r.cross_track.rms, 2.0 * rms, epsilon = 1e-15);
        assert_relative_eq!(r.altitude.max, 0.4, epsilon = 1e-15);
        assert_relative_eq!(r.position.rms, 6f64.sqrt() * rms, epsilon = 1e-14);
        assert_eq!(r.sample_count, 4);
        assert_eq!(r.duration_s, 3.0);
        a.merge(&b);
        let m = a.report();
        assert_relative_eq!(m.along_track.rms, r.along_track.rms, epsilon = 1e-15);
        assert_eq!(m.along_track.max, r.along_track.max);
        assert_eq!(m.sample_count, 4);
        // pooled duration: 1 s + 1 s (the gap between the pieces is not counted)
        assert_eq!(m.duration_s, 2.0);
    }

    #[test]
    fn non_finite_samples_are_rejected_not_pooled() {
        let mut acc = TrackingAccumulator::new();
        acc.push(
            0.0,
            Vector3::new(f64::NAN, 0.0, 0.0),
            Vector3::zeros(),
            Vector3::zeros(),
        );
        acc.push(
            1.0,
            Vector3::new(0.5, 0.0, 0.0),
            Vector3::zeros(),
            Vector3::zeros(),
        );
        assert_eq!(acc.rejected(), 1);
        let r = acc.report();
        assert_eq!(r.sample_count, 1);
        assert_eq!(r.along_track.max, 0.5);
        assert!(TrackingAccumulator::new().report().along_track.rms == 0.0);
    }

    #[test]
    fn batch_equals_streaming() {
        let times: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let desired: Vec<_> = times
            .iter()
            .map(|t| Vector3::new(t.cos(), t.sin(), 0.1 * t))
            .collect();
        let vel: Vec<_> = times
            .iter()
            .map(|t| Vector3::new(-t.sin(), t.cos(), 0.1))
            .collect();
        let actual: Vec<_> = times
            .iter()
            .map(|t| Vector3::new(1.1 * t.cos(), t.sin(), 0.0))
            .collect();
        let r = tracking_report(&times, &desired, &vel, &actual);
        // On a circle the error (-0.1 cos t, 0, 0.1 t) is radial: cross-track
        // magnitude 0.1 cos^2 t ... check with an independent formula.
        let mut max_cross: f64 = 0.0;
        for (i, t) in times.iter().enumerate() {
            let e = desired[i] - actual[i];
            // tangent (-sin t, cos t): left normal = (-cos t, -sin t)
            let cross = -e.x * t.cos() - e.y * t.sin();
            max_cross = max_cross.max(cross.abs());
        }
        assert_relative_eq!(r.cross_track.max, max_cross, epsilon = 1e-12);
        assert_relative_eq!(r.duration_s, 4.9, epsilon = 1e-12);
    }
}
