//! Time allocation: a trapezoidal speed profile per leg, anchored windows,
//! total-duration scaling and an optional refinement of the durations
//! ([`refine`]: gradient steps on cost + time weight * total time that keep
//! every anchored joint time, i.e. the sum of the durations of each stretch
//! between two anchors).

use nalgebra::Vector3;

use super::equality::form_cost;
use super::problem::Form;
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

/// The stretches of segments between anchored joints: `(first, end, sum)`
/// with `sum = Some(total)` when both ends are anchored (the total is then
/// kept) and `None` for the legs after the last anchor.
fn stretches(durations: &[f64], anchors: &[Option<f64>]) -> Vec<(usize, usize, Option<f64>)> {
    let m = durations.len();
    let mut out = Vec::new();
    let mut i0 = 0;
    for j in 1..=m {
        if anchors.get(j).copied().flatten().is_some() {
            out.push((i0, j, Some(durations[i0..j].iter().sum())));
            i0 = j;
        }
    }
    if i0 < m {
        out.push((i0, m, None));
    }
    out
}

/// Refines the durations by a few gradient steps (finite differences) on
/// the equality-only cost + `time_weight` * total time, keeping every
/// anchored joint time: `anchors[i]` (as for [`allocate`]) fixes the time
/// of joint `i`, so the durations of each stretch between two anchors keep
/// their sum (they are parameterised as `sum * softmax(u)`), and the legs
/// after the last anchor are free (`exp(u)`). Returns the input when it
/// cannot improve, or for more than [`super::qp::DENSE_MAX`] coefficients
/// per axis (a gradient costs one solve per segment).
pub fn refine(form: &Form, time_weight: f64, anchors: &[Option<f64>]) -> Vec<f64> {
    // (one gradient costs M solves: kept to the sizes the dense solve takes,
    // as before)
    if form.nv_axis() > super::qp::DENSE_MAX {
        return form.durations.clone();
    }
    let groups = stretches(&form.durations, anchors);
    let to_durations = |u: &[f64]| -> Vec<f64> {
        let mut d = vec![0.0; u.len()];
        for &(a, b, sum) in &groups {
            match sum {
                Some(s) => {
                    let mx = u[a..b].iter().fold(f64::NEG_INFINITY, |x, &y| x.max(y));
                    let z: f64 = u[a..b].iter().map(|x| (x - mx).exp()).sum();
                    for i in a..b {
                        d[i] = s * (u[i] - mx).exp() / z;
                    }
                }
                None => {
                    for i in a..b {
                        d[i] = u[i].exp();
                    }
                }
            }
        }
        d
    };
    let objective = |u: &[f64]| -> Option<f64> {
        let mut f = form.clone();
        f.durations = to_durations(u);
        if f.durations.iter().any(|t| !(t.is_finite() && *t > 0.0)) {
            return None;
        }
        let total: f64 = f.durations.iter().sum();
        form_cost(&f).map(|c| c + time_weight * total)
    };
    // Only the segments of stretches with some freedom move.
    let movable: Vec<usize> = groups
        .iter()
        .filter(|(a, b, sum)| sum.is_none() || b - a > 1)
        .flat_map(|&(a, b, _)| a..b)
        .collect();
    let mut u: Vec<f64> = form.durations.iter().map(|t| t.ln()).collect();
    let Some(mut fcur) = objective(&u) else {
        return form.durations.clone();
    };
    if movable.is_empty() {
        return form.durations.clone();
    }
    let mut step = 0.2;
    for _ in 0..30 {
        let h: f64 = 1e-5;
        let mut g = vec![0.0; u.len()];
        for &i in &movable {
            let mut up = u.clone();
            up[i] += h;
            let Some(fp) = objective(&up) else {
                return to_durations(&u);
            };
            g[i] = (fp - fcur) / h;
        }
        let gn = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if gn < 1e-9 * fcur.abs().max(1e-12) {
            break;
        }
        loop {
            let cand: Vec<f64> = u.iter().zip(&g).map(|(x, gi)| x - step * gi / gn).collect();
            match objective(&cand) {
                Some(fc) if fc < fcur => {
                    u = cand;
                    fcur = fc;
                    step *= 1.5;
                    break;
                }
                _ => {
                    step *= 0.5;
                    if step < 1e-6 {
                        return to_durations(&u);
                    }
                }
            }
        }
    }
    to_durations(&u)
}
