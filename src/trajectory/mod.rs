//! Piecewise 3-D polynomial trajectories: the flat outputs `sigma = (x, y, z)`.
//!
//! Principal types: [`Trajectory`] (validated, immutable), [`Segment`] (one
//! polynomial piece) and [`FlatState`] (position and its derivatives up to
//! snap at one instant).
//!
//! Conventions: position in metres in the inertial frame (z up); time in
//! seconds. Each segment is a polynomial in *local* time `t in [0, duration]`
//! with coefficients in ascending powers (`c[k]` multiplies `t^k`, unit
//! m / s^k). Segments follow each other: segment `i` starts at the sum of the
//! durations before it. The global time of the trajectory runs from 0 to
//! [`Trajectory::duration`]; evaluation outside that range is clamped to it
//! (the vehicle is taken to sit at the end point with the end derivatives).
//! At a joint the later segment is used.
//!
//! ```
//! use fwav::trajectory::{Segment, Trajectory};
//! // x = 0.4 t for 10 s (the paper's flown line), y = 0, z = 0.
//! let line = Trajectory::new(vec![Segment::new(10.0, [vec![0.0, 0.4], vec![0.0], vec![0.0]])]).unwrap();
//! let s = line.eval(2.5);
//! assert!((s.position.x - 1.0).abs() < 1e-12);
//! assert!((s.velocity.x - 0.4).abs() < 1e-12);
//! ```

pub mod poly;

use nalgebra::Vector3;

use crate::error::InvalidInput;

/// Position and its time derivatives up to snap at one instant (SI, inertial frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlatState {
    /// Global time, s.
    pub time: f64,
    /// Position, m.
    pub position: Vector3<f64>,
    /// Velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Acceleration, m/s^2.
    pub acceleration: Vector3<f64>,
    /// Jerk, m/s^3.
    pub jerk: Vector3<f64>,
    /// Snap, m/s^4.
    pub snap: Vector3<f64>,
}

/// One polynomial piece: a duration and the coefficients of x, y and z in
/// ascending powers of local time.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Duration, s (> 0 and finite in a validated trajectory).
    pub duration: f64,
    /// Coefficients of x, y, z (index 0, 1, 2), ascending powers of local
    /// time; lengths may differ (missing high coefficients are zero).
    pub coeffs: [Vec<f64>; 3],
}

impl Segment {
    /// A segment of `duration` seconds with the given per-axis coefficients.
    pub fn new(duration: f64, coeffs: [Vec<f64>; 3]) -> Self {
        Self { duration, coeffs }
    }

    /// Highest power present on any axis (0 for constants and empty axes).
    pub fn degree(&self) -> usize {
        self.coeffs
            .iter()
            .map(|c| c.len().saturating_sub(1))
            .max()
            .unwrap_or(0)
    }

    /// Derivatives 0..=4 of all three axes at local time `t` (not clamped).
    #[inline]
    pub fn eval_local(&self, t: f64) -> [Vector3<f64>; 5] {
        let mut out = [Vector3::zeros(); 5];
        for (axis, c) in self.coeffs.iter().enumerate() {
            let d: [f64; 5] = poly::eval_derivatives(c, t);
            for (k, v) in d.iter().enumerate() {
                out[k][axis] = *v;
            }
        }
        out
    }
}

/// A validated piecewise-polynomial trajectory starting at global time 0.
///
/// Invariants: at least one segment; every duration finite and > 0; every
/// coefficient finite; `starts[i]` is the global start time of segment `i`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    segments: Vec<Segment>,
    starts: Vec<f64>,
    duration: f64,
}

impl Trajectory {
    /// Validates and builds a trajectory. Errors name the offending field as
    /// `segments[i].duration_s` or `segments[i].x[k]` (and `y`, `z`).
    pub fn new(segments: Vec<Segment>) -> Result<Self, InvalidInput> {
        if segments.is_empty() {
            return Err(InvalidInput::new(
                "segments",
                "at least one segment is required",
            ));
        }
        let mut starts = Vec::with_capacity(segments.len());
        let mut t = 0.0;
        for (i, s) in segments.iter().enumerate() {
            if !(s.duration.is_finite() && s.duration > 0.0) {
                return Err(InvalidInput::new(
                    format!("segments[{i}].duration_s"),
                    format!("must be finite and > 0, got {}", s.duration),
                ));
            }
            for (axis, name) in ["x", "y", "z"].iter().enumerate() {
                if let Some(k) = s.coeffs[axis].iter().position(|c| !c.is_finite()) {
                    return Err(InvalidInput::new(
                        format!("segments[{i}].{name}[{k}]"),
                        format!("coefficient must be finite, got {}", s.coeffs[axis][k]),
                    ));
                }
            }
            starts.push(t);
            t += s.duration;
        }
        if !t.is_finite() {
            return Err(InvalidInput::new("segments", "total duration overflows"));
        }
        Ok(Self {
            segments,
            starts,
            duration: t,
        })
    }

    /// The segments in time order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Global start time of each segment, s.
    pub fn segment_starts(&self) -> &[f64] {
        &self.starts
    }

    /// Total duration, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Index of the segment active at global time `t` (clamped to the
    /// trajectory; at a joint, the later segment) and the local time in it.
    #[inline]
    pub fn locate(&self, t: f64) -> (usize, f64) {
        let t = if t.is_nan() {
            0.0
        } else {
            t.clamp(0.0, self.duration)
        };
        let i = self.starts.partition_point(|&s| s <= t).saturating_sub(1);
        let local = (t - self.starts[i]).min(self.segments[i].duration);
        (i, local)
    }

    /// Position and derivatives up to snap at global time `t` (s), clamped
    /// to `[0, duration]`. The returned `time` is the clamped time.
    #[inline]
    pub fn eval(&self, t: f64) -> FlatState {
        let (i, local) = self.locate(t);
        let [p, v, a, j, s] = self.segments[i].eval_local(local);
        FlatState {
            time: self.starts[i] + local,
            position: p,
            velocity: v,
            acceleration: a,
            jerk: j,
            snap: s,
        }
    }

    /// Position at global time `t` (s), clamped; cheaper than [`Self::eval`].
    #[inline]
    pub fn position(&self, t: f64) -> Vector3<f64> {
        let (i, local) = self.locate(t);
        let c = &self.segments[i].coeffs;
        Vector3::new(
            poly::eval(&c[0], local),
            poly::eval(&c[1], local),
            poly::eval(&c[2], local),
        )
    }

    /// The same trajectory translated by `offset` (m): every position moves,
    /// derivatives are unchanged.
    #[must_use]
    pub fn translated(&self, offset: Vector3<f64>) -> Self {
        let mut out = self.clone();
        for s in &mut out.segments {
            for axis in 0..3 {
                if s.coeffs[axis].is_empty() {
                    s.coeffs[axis].push(0.0);
                }
                s.coeffs[axis][0] += offset[axis];
            }
        }
        out
    }

    /// Largest jump of derivative `order` (0 = position) across any joint,
    /// over the three axes. Zero for a single segment.
    pub fn max_joint_discontinuity(&self, order: usize) -> f64 {
        let mut worst: f64 = 0.0;
        for w in self.segments.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            for axis in 0..3 {
                let end = poly::eval_derivative(&a.coeffs[axis], order, a.duration);
                let start = poly::eval_derivative(&b.coeffs[axis], order, 0.0);
                worst = worst.max((end - start).abs());
            }
        }
        worst
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_piece() -> Trajectory {
        // x: t^2 on [0, 1], then 1 + 2t on [0, 2] (C1 joint).
        Trajectory::new(vec![
            Segment::new(1.0, [vec![0.0, 0.0, 1.0], vec![], vec![5.0]]),
            Segment::new(2.0, [vec![1.0, 2.0], vec![], vec![5.0]]),
        ])
        .unwrap()
    }

    #[test]
    fn locate_and_eval_across_joint() {
        let tr = two_piece();
        assert_eq!(tr.duration(), 3.0);
        assert_eq!(tr.locate(0.5), (0, 0.5));
        assert_eq!(tr.locate(1.0), (1, 0.0));
        assert_eq!(tr.locate(2.5), (1, 1.5));
        let s = tr.eval(2.5);
        assert_eq!(s.position, Vector3::new(4.0, 0.0, 5.0));
        assert_eq!(s.velocity.x, 2.0);
        // clamped outside
        assert_eq!(tr.eval(-1.0).position.x, 0.0);
        assert_eq!(tr.eval(10.0).position.x, 5.0);
        assert_eq!(tr.eval(f64::NAN).time, 0.0);
        assert_eq!(tr.max_joint_discontinuity(0), 0.0);
        assert_eq!(tr.max_joint_discontinuity(1), 0.0);
        assert_eq!(tr.max_joint_discontinuity(2), 2.0);
    }

    #[test]
    fn validation_names_the_field() {
        let e = Trajectory::new(vec![]).unwrap_err();
        assert_eq!(e.field, "segments");
        let e = Trajectory::new(vec![
            Segment::new(1.0, [vec![0.0], vec![], vec![]]),
            Segment::new(0.0, [vec![0.0], vec![], vec![]]),
        ])
        .unwrap_err();
        assert_eq!(e.field, "segments[1].duration_s");
        let e = Trajectory::new(vec![Segment::new(
            1.0,
            [vec![0.0], vec![1.0, f64::NAN], vec![]],
        )])
        .unwrap_err();
        assert_eq!(e.field, "segments[0].y[1]");
    }

    #[test]
    fn translation_moves_positions_only() {
        let tr = two_piece().translated(Vector3::new(1.0, 2.0, 3.0));
        let s = tr.eval(0.5);
        assert_eq!(s.position, Vector3::new(1.25, 2.0, 8.0));
        assert_eq!(s.velocity.x, 1.0);
    }
}
