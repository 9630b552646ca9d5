//! Time allocation: a trapezoidal speed profile per leg, anchored windows,
//! total-duration scaling and an optional refinement of the durations.

use nalgebra::Vector3;

use super::problem::Form;
use super::qp::{EqSolve, solve_equality_dense};
use super::types::Limits;

type V3 = Vector3<f64>;

/// Default cruise speed (m/s) and acceleration (m/s^2) where no limit is given.
pub const DEFAULT_SPEED: f64 = 1.0;
/// Default acceleration, m/s^2.
pub const DEFAULT_ACCEL: f64 = 1.0;
/// Shortest allocated leg, s (duplicate waypoints still get a segment).
pub const MIN_LEG: f64 = 0.2;

/// Time of a rest-to-rest trapezoidal (or triangular) profile over `d`
/// metres with cruise speed `v` and acceleration `a`.
pub fn trapezoid(d: f64, v: f64, a: f64) -> f64 {
    if d <= 0.0 {
        0.0
    } else if d < v * v / a {
        2.0 * (d / a).sqrt()
    } else {
        d / v + v / a
    }
}

/// Leg durations for `joints`; `anchors[i]` fixes the time of joint `i`
/// (`anchors[0]` is 0). Legs between anchors are scaled to fit; legs after
/// the last anchor keep their trapezoidal times.
pub fn allocate(joints: &[V3], anchors: &[Option<f64>], limits: &Limits) -> Vec<f64> {
    let a = limits.max_acceleration.unwrap_or(DEFAULT_ACCEL);
    let vh = limits.max_horizontal_speed.unwrap_or(DEFAULT_SPEED);
    let vv = limits.max_vertical_speed.unwrap_or(DEFAULT_SPEED);
    let mut d: Vec<f64> = joints
        .windows(2)
        .map(|w| {
            let delta = w[1] - w[0];
            trapezoid(delta.xy().norm(), vh, a)
                .max(trapezoid(delta.z.abs(), vv, a))
                .max(MIN_LEG)
        })
        .collect();
    // Scale each anchored window.
    let mut i0 = 0;
    for j in 1..joints.len() {
        if let Some(tj) = anchors[j] {
            let t0 = anchors[i0].unwrap_or(0.0);
            let sum: f64 = d[i0..j].iter().sum();
            let f = (tj - t0) / sum;
            for x in &mut d[i0..j] {
                *x *= f;
            }
            i0 = j;
        }
    }
    d
}

/// Refines the durations by a few projected gradient steps (finite
/// differences in log-duration) on equality-only cost + `time_weight` *
/// total time. Returns the input when it cannot improve.
pub fn refine(form: &Form, time_weight: f64) -> Vec<f64> {
    let objective = |d: &[f64]| -> Option<f64> {
        let mut f = form.clone();
        f.durations = d.to_vec();
        match solve_equality_dense(&f) {
            EqSolve::Solved(a) => Some(f.cost(&a).0 + time_weight * d.iter().sum::<f64>()),
            _ => None,
        }
    };
    if form.nv_axis() > super::qp::DENSE_MAX {
        return form.durations.clone();
    }
    let mut d = form.durations.clone();
    let Some(mut fcur) = objective(&d) else {
        return d;
    };
    let mut step = 0.2;
    for _ in 0..30 {
        let h: f64 = 1e-5;
        let mut g = vec![0.0; d.len()];
        for i in 0..d.len() {
            let mut dp = d.clone();
            dp[i] *= h.exp();
            let Some(fp) = objective(&dp) else { return d };
            g[i] = (fp - fcur) / h;
        }
        let gn = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if gn < 1e-9 * fcur.abs().max(1e-12) {
            break;
        }
        loop {
            let cand: Vec<f64> = d
                .iter()
                .zip(&g)
                .map(|(x, gi)| x * (-step * gi / gn).exp())
                .collect();
            match objective(&cand) {
                Some(fc) if fc < fcur => {
                    d = cand;
                    fcur = fc;
                    step *= 1.5;
                    break;
                }
                _ => {
                    step *= 0.5;
                    if step < 1e-6 {
                        return d;
                    }
                }
            }
        }
    }
    d
}
