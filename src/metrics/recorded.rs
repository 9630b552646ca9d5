//! Evaluation of recorded flights against a reference trajectory.
//!
//! ## Windowing
//!
//! The window runs from the first sample with `t > start_s` to the first
//! sample with `t > end_s`, both included (so the window reaches just past
//! `end_s`, as the paper's analysis did). Without `start_s` it starts at the
//! first sample; without `end_s`, or when no sample is later than `end_s`, it
//! ends at the last sample. Repeated time stamps (the logs' coarse clock) are
//! kept unless [`EvaluationOptions::drop_duplicate_times`] is set, in which
//! case a sample whose time equals the previous kept sample's is skipped.
//!
//! ## Reference time and origin
//!
//! The reference is evaluated at `t_ref = t - t0` where `t0 = start_s` when
//! given (the instant tracking started: the logs start tracking at exactly
//! 3 s) and the first window sample's time otherwise
//! ([`TimeZero::WindowBound`], the default); [`TimeZero::FirstSample`] always
//! uses the first window sample. Only the default reproduces the paper's
//! Table (0.307/0.113 m along-track on the pooled line flights;
//! `FirstSample` gives 0.312/0.115 m). The trajectory is clamped outside its
//! time range (it holds its end point).
//!
//! The trajectory is translated (never rotated) by the [`Origin`]: so that
//! its start point `sigma(0)` lies at the first window sample's position
//! (`FirstSample`, as the paper's analysis and the flight code: the origin is
//! the vehicle's position when tracking starts), not at all (`Absolute`), or
//! by a fixed offset (`Fixed`). The desired position of a sample at time `t`
//! is `p_d = offset + sigma(t - t0)`.

use nalgebra::Vector3;

use super::{TrackingAccumulator, TrackingReport};
use crate::budget::Budget;
use crate::error::{InvalidInput, WorkError};
use crate::trajectory::Trajectory;

/// One recorded position sample (s, m inertial).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedSample {
    /// Time on the recording's clock, s.
    pub time_s: f64,
    /// Measured position, m, inertial frame.
    pub position: Vector3<f64>,
}

/// Placement of the reference trajectory against the recording.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Origin {
    /// Trajectory start `sigma(0)` moved to the first window sample's position
    /// (the paper's analysis).
    #[default]
    FirstSample,
    /// Trajectory in absolute coordinates.
    Absolute,
    /// Trajectory translated by this offset, m.
    Fixed(Vector3<f64>),
}

/// Which instant is reference time zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeZero {
    /// `start_s` when given, else the first window sample's time.
    #[default]
    WindowBound,
    /// Always the first window sample's time.
    FirstSample,
}

/// Options of [`evaluate_recorded`] (see the module docs for the rules).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EvaluationOptions {
    /// Window start bound, s.
    pub start_s: Option<f64>,
    /// Window end bound, s.
    pub end_s: Option<f64>,
    /// Origin placement.
    pub origin: Origin,
    /// Reference time zero.
    pub time_zero: TimeZero,
    /// Skip samples whose time repeats the previous kept sample's.
    pub drop_duplicate_times: bool,
}

/// Validates `samples` (finite, time non-decreasing) and the bounds, and
/// returns the index range `[first, last]` (inclusive) of the window.
/// Errors name `samples[i].time_s`, `samples[i].position_m`, `start_s`, `end_s`.
pub fn select_window(
    samples: &[RecordedSample],
    start_s: Option<f64>,
    end_s: Option<f64>,
) -> Result<(usize, usize), InvalidInput> {
    if samples.is_empty() {
        return Err(InvalidInput::new(
            "samples",
            "at least one sample is required",
        ));
    }
    let mut prev = f64::NEG_INFINITY;
    for (i, s) in samples.iter().enumerate() {
        if !s.time_s.is_finite() {
            return Err(InvalidInput::new(
                format!("samples[{i}].time_s"),
                format!("must be finite, got {}", s.time_s),
            ));
        }
        if s.time_s < prev {
            return Err(InvalidInput::new(
                format!("samples[{i}].time_s"),
                format!("times must not decrease ({} after {prev})", s.time_s),
            ));
        }
        prev = s.time_s;
        if !s.position.iter().all(|v| v.is_finite()) {
            return Err(InvalidInput::new(
                format!("samples[{i}].position_m"),
                "must be finite",
            ));
        }
    }
    if let Some(f) = start_s
        && !f.is_finite()
    {
        return Err(InvalidInput::new(
            "start_s",
            format!("must be finite, got {f}"),
        ));
    }
    if let Some(t) = end_s {
        if !t.is_finite() {
            return Err(InvalidInput::new(
                "end_s",
                format!("must be finite, got {t}"),
            ));
        }
        if let Some(f) = start_s
            && t < f
        {
            return Err(InvalidInput::new(
                "end_s",
                format!("must be >= start_s ({f}), got {t}"),
            ));
        }
    }
    let first = match start_s {
        None => 0,
        Some(f) => samples.partition_point(|s| s.time_s <= f),
    };
    if first >= samples.len() {
        return Err(InvalidInput::new(
            "start_s",
            format!(
                "no sample is later than start_s = {}",
                start_s.unwrap_or_default()
            ),
        ));
    }
    let last = match end_s {
        None => samples.len() - 1,
        Some(t) => samples
            .partition_point(|s| s.time_s <= t)
            .min(samples.len() - 1),
    };
    Ok((first, last.max(first)))
}

/// The tracking report of `samples` against `trajectory` under `options`.
///
/// ```
/// use fwav::metrics::{evaluate_recorded, EvaluationOptions, RecordedSample};
/// use fwav::trajectory::{Segment, Trajectory};
/// use nalgebra::Vector3;
/// let line = Trajectory::new(vec![Segment::new(10.0, [vec![0.0, 0.4], vec![], vec![]])]).unwrap();
/// // A vehicle flying 0.5 m/s from (1, 2, 3), sampled at 10 Hz from t = 3 s.
/// let samples: Vec<_> = (0..=20)
///     .map(|k| {
///         let t = 3.0 + 0.1 * k as f64;
///         RecordedSample { time_s: t, position: Vector3::new(1.0 + 0.5 * (t - 3.0), 2.0, 3.0) }
///     })
///     .collect();
/// let opts = EvaluationOptions { start_s: Some(2.95), end_s: Some(4.55), ..Default::default() };
/// let r = evaluate_recorded(&line, &samples, &opts).unwrap();
/// // Window: t = 3.0 up to 4.6 (the first sample later than 4.55), 17 samples.
/// assert_eq!(r.sample_count, 17);
/// // Reference time t - 2.95, sigma(0) at the sample at t = 3.0 (x = 1):
/// // e_x = p_d - p = 1 + 0.4 (t - 2.95) - 1 - 0.5 (t - 3) = 0.32 - 0.1 t,
/// // largest in magnitude at t = 4.6.
/// assert!((r.along_track.max - 0.14).abs() < 1e-9);
/// ```
pub fn evaluate_recorded(
    trajectory: &Trajectory,
    samples: &[RecordedSample],
    options: &EvaluationOptions,
) -> Result<TrackingReport, InvalidInput> {
    accumulate_recorded(trajectory, samples, options).map(|a| a.report())
}

/// As [`evaluate_recorded`], but returns the accumulator, so that several
/// flights can be pooled with [`TrackingAccumulator::merge`].
pub fn accumulate_recorded(
    trajectory: &Trajectory,
    samples: &[RecordedSample],
    options: &EvaluationOptions,
) -> Result<TrackingAccumulator, InvalidInput> {
    match accumulate_recorded_budgeted(trajectory, samples, options, &Budget::unlimited()) {
        Ok(a) => Ok(a),
        Err(WorkError::Invalid(e)) => Err(e),
        Err(WorkError::Interrupted(i)) => {
            unreachable!("an unlimited budget never interrupts ({i})")
        }
    }
}

/// Recorded samples between budget checks in [`evaluate_recorded_budgeted`].
pub const CHECK_EVERY_SAMPLES: usize = 4096;

/// [`evaluate_recorded`] under a work [`Budget`] (checked every
/// [`CHECK_EVERY_SAMPLES`] samples).
pub fn evaluate_recorded_budgeted(
    trajectory: &Trajectory,
    samples: &[RecordedSample],
    options: &EvaluationOptions,
    budget: &Budget,
) -> Result<TrackingReport, WorkError> {
    accumulate_recorded_budgeted(trajectory, samples, options, budget).map(|a| a.report())
}

/// Where the reference lies against a recording under some options: the
/// window, reference time zero and the translation (the rules of the module
/// docs), as [`evaluate_recorded`] uses them; for plots of the evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Index of the first window sample.
    pub first: usize,
    /// Index of the last window sample (included).
    pub last: usize,
    /// Recording time of reference time zero, s.
    pub time_zero_s: f64,
    /// Translation of the trajectory, m.
    pub offset: Vector3<f64>,
}

impl Placement {
    /// The desired position, m, at recording time `time_s`:
    /// `offset + sigma(time_s - time_zero_s)`.
    pub fn desired(&self, trajectory: &Trajectory, time_s: f64) -> Vector3<f64> {
        self.offset + trajectory.position(time_s - self.time_zero_s)
    }
}

/// The [`Placement`] of `trajectory` against `samples` under `options`
/// (errors as [`evaluate_recorded`]).
pub fn placement(
    trajectory: &Trajectory,
    samples: &[RecordedSample],
    options: &EvaluationOptions,
) -> Result<Placement, InvalidInput> {
    let (first, last) = select_window(samples, options.start_s, options.end_s)?;
    let time_zero_s = match (options.time_zero, options.start_s) {
        (TimeZero::WindowBound, Some(f)) => f,
        _ => samples[first].time_s,
    };
    let offset = match options.origin {
        Origin::FirstSample => samples[first].position - trajectory.position(0.0),
        Origin::Absolute => Vector3::zeros(),
        Origin::Fixed(o) => {
            if !o.iter().all(|v| v.is_finite()) {
                return Err(InvalidInput::new("origin_m", "must be finite"));
            }
            o
        }
    };
    Ok(Placement {
        first,
        last,
        time_zero_s,
        offset,
    })
}

fn accumulate_recorded_budgeted(
    trajectory: &Trajectory,
    samples: &[RecordedSample],
    options: &EvaluationOptions,
    budget: &Budget,
) -> Result<TrackingAccumulator, WorkError> {
    budget.check()?;
    let Placement {
        first,
        last,
        time_zero_s: t0,
        offset,
    } = placement(trajectory, samples, options)?;
    let window = &samples[first..=last];
    let mut acc = TrackingAccumulator::new();
    let mut prev_time = f64::NAN;
    for (i, s) in window.iter().enumerate() {
        if i.is_multiple_of(CHECK_EVERY_SAMPLES) {
            budget.check()?;
        }
        if options.drop_duplicate_times && s.time_s == prev_time {
            continue;
        }
        prev_time = s.time_s;
        let t_ref = s.time_s - t0;
        let r = trajectory.eval(t_ref);
        acc.push(t_ref, r.position + offset, r.velocity, s.position);
    }
    Ok(acc)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Segment;

    fn samples(times: &[f64]) -> Vec<RecordedSample> {
        times
            .iter()
            .map(|&t| RecordedSample {
                time_s: t,
                position: Vector3::new(t, 0.0, 0.0),
            })
            .collect()
    }

    #[test]
    fn window_bounds_are_first_sample_past_each_bound() {
        let s = samples(&[0.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 5.0]);
        // first with t > 1 is index 2; first with t > 3 is index 6 (included).
        assert_eq!(select_window(&s, Some(1.0), Some(3.0)).unwrap(), (2, 6));
        assert_eq!(select_window(&s, None, None).unwrap(), (0, 7));
        // to beyond the end: last sample.
        assert_eq!(select_window(&s, Some(-1.0), Some(99.0)).unwrap(), (0, 7));
        assert_eq!(select_window(&s, Some(1.5), Some(1.5)).unwrap(), (2, 2));
        assert_eq!(
            select_window(&s, Some(5.0), None).unwrap_err().field,
            "start_s"
        );
        assert_eq!(
            select_window(&s, Some(2.0), Some(1.0)).unwrap_err().field,
            "end_s"
        );
        let bad = samples(&[0.0, 2.0, 1.0]);
        assert_eq!(
            select_window(&bad, None, None).unwrap_err().field,
            "samples[2].time_s"
        );
        assert_eq!(select_window(&[], None, None).unwrap_err().field, "samples");
        let mut nan = samples(&[0.0, 1.0]);
        nan[1].position.y = f64::INFINITY;
        assert_eq!(
            select_window(&nan, None, None).unwrap_err().field,
            "samples[1].position_m"
        );
    }

    #[test]
    fn origin_time_zero_and_duplicates() {
        // Reference x = 0.4 t; vehicle exactly on x = 10 + 0.4 (t - 3) from t = 3.
        let line =
            Trajectory::new(vec![Segment::new(10.0, [vec![0.0, 0.4], vec![], vec![]])]).unwrap();
        let mut s: Vec<RecordedSample> = (0..=40)
            .map(|k| {
                let t = 3.0 + 0.05 * k as f64;
                RecordedSample {
                    time_s: t,
                    position: Vector3::new(10.0 + 0.4 * (t - 3.0), 1.0, 2.0),
                }
            })
            .collect();
        let dup = s[5];
        s.insert(5, dup);
        let opts = EvaluationOptions {
            start_s: Some(2.99),
            end_s: Some(4.01),
            ..Default::default()
        };
        // t0 = 2.99 with sigma(0) at the first sample (t = 3.0, x = 10): the
        // reference 10 + 0.4 (t - 2.99) leads the vehicle by 0.004 m throughout.
        let r = evaluate_recorded(&line, &s, &opts).unwrap();
        assert!((r.along_track.max - 0.004).abs() < 1e-12, "{r:?}");
        assert!((r.along_track.rms - 0.004).abs() < 1e-12, "{r:?}");
        assert!(r.cross_track.max < 1e-12 && r.altitude.max < 1e-12, "{r:?}");
        // 3.00..=4.00 (21 samples) + 4.05 (first past 4.01) + the duplicate.
        assert_eq!(r.sample_count, 23);
        let r2 = evaluate_recorded(
            &line,
            &s,
            &EvaluationOptions {
                drop_duplicate_times: true,
                ..opts
            },
        )
        .unwrap();
        assert_eq!(r2.sample_count, r.sample_count - 1);
        // Absolute origin: the error is the constant (-10 + 0.004, -1, -2)
        // (reference at 0.4 (t - 2.99), vehicle at 10 + 0.4 (t - 3)).
        let r3 = evaluate_recorded(
            &line,
            &s,
            &EvaluationOptions {
                origin: Origin::Absolute,
                ..opts
            },
        )
        .unwrap();
        assert!((r3.along_track.rms - 9.996).abs() < 1e-9);
        assert!((r3.cross_track.max - 1.0).abs() < 1e-9);
        assert!((r3.altitude.rms - 2.0).abs() < 1e-9);
        let r4 = evaluate_recorded(
            &line,
            &s,
            &EvaluationOptions {
                origin: Origin::Fixed(Vector3::new(10.0, 1.0, 2.0)),
                ..opts
            },
        )
        .unwrap();
        // Fixed offset with t0 = start_s = 2.99: reference at 0.4 * (t - 2.99)
        // is 0.004 m ahead of the vehicle.
        assert!((r4.along_track.max - 0.004).abs() < 1e-9, "{r4:?}");
    }
}
