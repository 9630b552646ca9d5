//! The fixed-time formulation: joints, boundary derivatives, interior timed
//! waypoints, the equality rows and the quadratic cost, in normalised
//! coefficients (`a_k = c_k T^k`, see [`super::basis`]).
//!
//! A joint is fixed (its position pins the end of the segment before it and
//! the start of the one after it: two [`EqTag::Joint`] rows) or free (a
//! decision variable, as MINCO's intermediate points: one
//! [`EqTag::FreeJoint`] row, position continuity between the two
//! segments). A free joint is an interior joint whose entry in
//! [`Form::joints`] is [`Form::free_joint`] (NaN on every axis); see
//! [`Form::is_free`].

use nalgebra::{DMatrix, Vector3};

use super::basis::{energy_hessian, ff};
use crate::trajectory::{Segment, Trajectory};

type V3 = Vector3<f64>;

/// A timed waypoint strictly inside a segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Interior {
    /// Segment index.
    pub segment: usize,
    /// Normalised local time in (0, 1).
    pub s: f64,
    /// Position, m.
    pub position: V3,
    /// Index of the waypoint in the request.
    pub waypoint: usize,
}

/// A fixed-time problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Form {
    /// Degree.
    pub n: usize,
    /// Continuity order at joints.
    pub k: usize,
    /// Durations, s.
    pub durations: Vec<f64>,
    /// Joint positions (M + 1), m. An interior joint may be free
    /// ([`Form::free_joint`], NaN on every axis): its position is then a
    /// decision variable. The start and the goal are always fixed.
    pub joints: Vec<V3>,
    /// Start velocity, acceleration, jerk (None = free).
    pub start: [Option<V3>; 3],
    /// Goal velocity, acceleration, jerk (None = free).
    pub goal: [Option<V3>; 3],
    /// Interior timed waypoints.
    pub interior: Vec<Interior>,
    /// Snap weight.
    pub mu_p: f64,
    /// Velocity weight.
    pub mu_v: f64,
}

/// Where an equality row comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EqTag {
    /// Position at a fixed joint (index).
    Joint(usize),
    /// Position continuity at a free joint (index): the end of the segment
    /// before it equals the start of the segment after it.
    FreeJoint(usize),
    /// Continuity of derivative order at a joint.
    Continuity(usize, usize),
    /// Start derivative order.
    Start(usize),
    /// Goal derivative order.
    Goal(usize),
    /// Interior waypoint (request index).
    Waypoint(usize),
}

/// One equality row per axis: `sum cols * a = rhs[axis]`, with `cols`
/// indexing the per-axis layout `seg * N + k`.
#[derive(Debug, Clone)]
pub struct EqRow {
    /// Sparse coefficients.
    pub cols: Vec<(usize, f64)>,
    /// Right-hand side per axis.
    pub rhs: [f64; 3],
    /// Origin.
    pub tag: EqTag,
}

impl Form {
    /// The entry of [`Form::joints`] that marks a free joint (NaN on every
    /// axis).
    pub fn free_joint() -> V3 {
        V3::repeat(f64::NAN)
    }

    /// True when joint `i` is free (a decision variable).
    pub fn is_free(&self, i: usize) -> bool {
        self.joints[i].iter().all(|v| v.is_nan())
    }

    /// True when any joint is free.
    pub fn has_free_joints(&self) -> bool {
        (0..self.joints.len()).any(|i| self.is_free(i))
    }

    /// Size of the problem: the diagonal of the bounding box of the fixed
    /// joints (the start at least), at least 1 mm, m.
    pub fn fixed_joint_scale(&self) -> f64 {
        let mut lo = self.joints[0];
        let mut hi = lo;
        for (i, j) in self.joints.iter().enumerate() {
            if self.is_free(i) {
                continue;
            }
            lo = lo.inf(j);
            hi = hi.sup(j);
        }
        (hi - lo).norm().max(1e-3)
    }

    /// Number of segments.
    pub fn m(&self) -> usize {
        self.durations.len()
    }

    /// Coefficients per segment axis.
    pub fn nc(&self) -> usize {
        self.n + 1
    }

    /// Number of variables per axis.
    pub fn nv_axis(&self) -> usize {
        self.m() * self.nc()
    }

    /// Global index of coefficient `k` of `axis` in segment `seg`.
    pub fn idx(&self, axis: usize, seg: usize, k: usize) -> usize {
        (axis * self.m() + seg) * self.nc() + k
    }

    /// Global start times of segments, s.
    pub fn starts(&self) -> Vec<f64> {
        let mut t = 0.0;
        self.durations
            .iter()
            .map(|d| {
                let s = t;
                t += d;
                s
            })
            .collect()
    }

    /// The equality rows.
    pub fn equality_rows(&self) -> Vec<EqRow> {
        let (m, n, nc) = (self.m(), self.n, self.nc());
        let mut rows = Vec::new();
        let v3 = |v: &V3| [v.x, v.y, v.z];
        for i in 0..m {
            if !self.is_free(i) {
                rows.push(EqRow {
                    cols: vec![(i * nc, 1.0)],
                    rhs: v3(&self.joints[i]),
                    tag: EqTag::Joint(i),
                });
            } else {
                // p_{i-1}(T) - p_i(0) = 0 (the start is never free: i >= 1)
                let mut cols: Vec<(usize, f64)> =
                    (0..nc).map(|k| ((i - 1) * nc + k, 1.0)).collect();
                cols.push((i * nc, -1.0));
                rows.push(EqRow {
                    cols,
                    rhs: [0.0; 3],
                    tag: EqTag::FreeJoint(i),
                });
            }
            if !self.is_free(i + 1) {
                rows.push(EqRow {
                    cols: (0..nc).map(|k| (i * nc + k, 1.0)).collect(),
                    rhs: v3(&self.joints[i + 1]),
                    tag: EqTag::Joint(i + 1),
                });
            }
        }
        for i in 0..m.saturating_sub(1) {
            let (ta, tb) = (self.durations[i], self.durations[i + 1]);
            let h = ta.min(tb);
            for j in 1..=self.k {
                let fa = (h / ta).powi(j as i32);
                let fb = (h / tb).powi(j as i32);
                let mut cols: Vec<(usize, f64)> =
                    (j..nc).map(|k| (i * nc + k, fa * ff(k, j))).collect();
                cols.push(((i + 1) * nc + j, -fb * ff(j, j)));
                rows.push(EqRow {
                    cols,
                    rhs: [0.0; 3],
                    tag: EqTag::Continuity(i + 1, j),
                });
            }
        }
        let t0 = self.durations[0];
        let tl = self.durations[m - 1];
        for j in 1..=3usize.min(n) {
            if let Some(v) = self.start[j - 1] {
                let sc = t0.powi(j as i32);
                rows.push(EqRow {
                    cols: vec![(j, ff(j, j))],
                    rhs: [v.x * sc, v.y * sc, v.z * sc],
                    tag: EqTag::Start(j),
                });
            }
            if let Some(v) = self.goal[j - 1] {
                let sc = tl.powi(j as i32);
                rows.push(EqRow {
                    cols: (j..nc).map(|k| ((m - 1) * nc + k, ff(k, j))).collect(),
                    rhs: [v.x * sc, v.y * sc, v.z * sc],
                    tag: EqTag::Goal(j),
                });
            }
        }
        for w in &self.interior {
            rows.push(EqRow {
                cols: (0..nc)
                    .map(|k| (w.segment * nc + k, w.s.powi(k as i32)))
                    .collect(),
                rhs: v3(&w.position),
                tag: EqTag::Waypoint(w.waypoint),
            });
        }
        rows
    }

    /// Cost matrix `W_i` of one segment axis: cost = a^T W a.
    pub fn segment_cost(&self, seg: usize, h4: &DMatrix<f64>, h1: &DMatrix<f64>) -> DMatrix<f64> {
        let t = self.durations[seg];
        h4 * (self.mu_p * t.powi(-7)) + h1 * (self.mu_v / t)
    }

    /// (cost, snap energy) of normalised coefficients `a`.
    pub fn cost(&self, a: &[f64]) -> (f64, f64) {
        let h4 = energy_hessian(self.n, 4);
        let h1 = energy_hessian(self.n, 1);
        let nc = self.nc();
        let (mut snap, mut vel) = (0.0, 0.0);
        for axis in 0..3 {
            for seg in 0..self.m() {
                let o = self.idx(axis, seg, 0);
                let x = nalgebra::DVector::from_column_slice(&a[o..o + nc]);
                let t = self.durations[seg];
                snap += (x.transpose() * &h4 * &x)[0] * t.powi(-7);
                vel += (x.transpose() * &h1 * &x)[0] / t;
            }
        }
        (self.mu_p * snap + self.mu_v * vel, snap)
    }

    /// Normalised coefficients of one segment axis.
    pub fn coeffs<'a>(&self, a: &'a [f64], axis: usize, seg: usize) -> &'a [f64] {
        let o = self.idx(axis, seg, 0);
        &a[o..o + self.nc()]
    }

    /// Converts normalised coefficients to a trajectory (ascending powers of
    /// local time in seconds).
    pub fn trajectory(&self, a: &[f64]) -> Option<Trajectory> {
        let segs = (0..self.m())
            .map(|seg| {
                let t = self.durations[seg];
                let c = |axis: usize| {
                    self.coeffs(a, axis, seg)
                        .iter()
                        .enumerate()
                        .map(|(k, v)| v / t.powi(k as i32))
                        .collect::<Vec<f64>>()
                };
                Segment::new(t, [c(0), c(1), c(2)])
            })
            .collect();
        Trajectory::new(segs).ok()
    }

    /// Normalised coefficients from per-segment t-coefficients (inverse of
    /// [`Self::trajectory`]).
    pub fn from_segments(&self, segs: &[Segment]) -> Vec<f64> {
        let mut a = vec![0.0; 3 * self.nv_axis()];
        for (seg, s) in segs.iter().enumerate().take(self.m()) {
            let t = self.durations[seg];
            for axis in 0..3 {
                for (k, c) in s.coeffs[axis].iter().enumerate().take(self.nc()) {
                    a[self.idx(axis, seg, k)] = c * t.powi(k as i32);
                }
            }
        }
        a
    }
}
