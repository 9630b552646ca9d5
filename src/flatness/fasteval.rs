//! Batch evaluation of a trajectory at increasing times: the derivative
//! coefficients of every segment are tabulated once (so each sample is five
//! Horner passes per axis) and the active segment is found by a forward
//! cursor instead of a binary search. Agrees with [`Trajectory::eval`] to
//! rounding (plain multiply-add: `f64::mul_add` is a library call on
//! baseline x86-64 and dominated the profile).

use nalgebra::Vector3;

use crate::trajectory::poly::falling_factorial;
use crate::trajectory::{FlatState, Trajectory};

/// Coefficients per derivative order in the fixed-size fast path.
const FIXED: usize = 8;

/// Derivative coefficient tables of one segment.
#[derive(Debug, Clone)]
struct Table {
    start: f64,
    duration: f64,
    /// Degree <= 7: `fixed[order][k] = [x, y, z, 0]`, zero padded, multiplies
    /// `t^k` in derivative `order` (one branch-free Horner pass for all axes).
    fixed: Option<Box<[[[f64; 4]; FIXED]; 5]>>,
    /// Any degree: `d[axis][order][k]`.
    d: [[Vec<f64>; 5]; 3],
}

/// A trajectory prepared for evaluation at increasing times.
#[derive(Debug, Clone)]
pub(crate) struct Evaluator<'a> {
    traj: &'a Trajectory,
    tables: Vec<Table>,
    cursor: usize,
}

#[inline(always)]
fn horner(c: &[f64], t: f64) -> f64 {
    let mut acc = 0.0_f64;
    for &ck in c.iter().rev() {
        acc = acc * t + ck;
    }
    acc
}

impl<'a> Evaluator<'a> {
    pub(crate) fn new(traj: &'a Trajectory) -> Self {
        let tables = traj
            .segments()
            .iter()
            .zip(traj.segment_starts())
            .map(|(s, &start)| {
                let d: [[Vec<f64>; 5]; 3] = std::array::from_fn(|axis| {
                    std::array::from_fn(|order| {
                        let c = &s.coeffs[axis];
                        (order..c.len())
                            .map(|k| c[k] * falling_factorial(k, order))
                            .collect()
                    })
                });
                let fixed = (s.degree() < FIXED).then(|| {
                    let mut f = Box::new([[[0.0; 4]; FIXED]; 5]);
                    for (axis, per_axis) in d.iter().enumerate() {
                        for (order, c) in per_axis.iter().enumerate() {
                            for (k, &ck) in c.iter().enumerate() {
                                f[order][k][axis] = ck;
                            }
                        }
                    }
                    f
                });
                Table {
                    start,
                    duration: s.duration,
                    fixed,
                    d,
                }
            })
            .collect();
        Self {
            traj,
            tables,
            cursor: 0,
        }
    }

    /// [`Trajectory::eval`] at `t`; fastest when successive calls have
    /// non-decreasing `t` (any order is correct).
    #[inline]
    pub(crate) fn eval(&mut self, t: f64) -> FlatState {
        let t = if t.is_nan() {
            0.0
        } else {
            t.clamp(0.0, self.traj.duration())
        };
        let n = self.tables.len();
        if self.tables[self.cursor].start > t {
            self.cursor = self.traj.locate(t).0;
        }
        while self.cursor + 1 < n && self.tables[self.cursor + 1].start <= t {
            self.cursor += 1;
        }
        let tb = &self.tables[self.cursor];
        let local = (t - tb.start).min(tb.duration);
        let mut out = [Vector3::zeros(); 5];
        if let Some(f) = &tb.fixed {
            for (o, c) in out.iter_mut().zip(f.iter()) {
                let mut acc = [0.0_f64; 4];
                for ck in c.iter().rev() {
                    for i in 0..4 {
                        acc[i] = acc[i] * local + ck[i];
                    }
                }
                *o = Vector3::new(acc[0], acc[1], acc[2]);
            }
        } else {
            for axis in 0..3 {
                for (order, o) in out.iter_mut().enumerate() {
                    o[axis] = horner(&tb.d[axis][order], local);
                }
            }
        }
        FlatState {
            time: tb.start + local,
            position: out[0],
            velocity: out[1],
            acceleration: out[2],
            jerk: out[3],
            snap: out[4],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Segment;

    #[test]
    fn matches_trajectory_eval_to_rounding() {
        let tr = Trajectory::new(vec![
            Segment::new(1.0, [vec![0.0, 1.0, 2.0, 3.0], vec![1.0], vec![]]),
            Segment::new(
                0.5,
                [
                    vec![6.0, -1.0, 0.5, 0.25, 0.1, 0.2, 0.3],
                    vec![1.0, 2.0],
                    vec![3.0],
                ],
            ),
            Segment::new(
                2.0,
                [
                    vec![1.0],
                    vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
                    vec![3.0, 1.0],
                ],
            ),
            // degree 9: the general (non-fixed) path
            Segment::new(
                0.5,
                [
                    vec![1.0; 10],
                    vec![0.5],
                    vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, -1.0],
                ],
            ),
        ])
        .unwrap();
        let mut ev = Evaluator::new(&tr);
        let times: Vec<f64> = (-5..=460).map(|k| k as f64 * 0.01).collect();
        for &t in times
            .iter()
            .chain([1.0, 0.3, 1.5, f64::NAN, 3.5, 9.0, -1.0].iter())
        {
            let (a, b) = (ev.eval(t), tr.eval(t));
            assert_eq!(a.time, b.time, "t = {t}");
            for (x, y) in [
                (a.position, b.position),
                (a.velocity, b.velocity),
                (a.acceleration, b.acceleration),
                (a.jerk, b.jerk),
                (a.snap, b.snap),
            ] {
                assert!(
                    (x - y).norm() <= 1e-13 * (1.0 + y.norm()),
                    "t = {t}: {x:?} vs {y:?}"
                );
            }
        }
    }
}
