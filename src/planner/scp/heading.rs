//! Heading-rate rows of the sequential convex loop: where they are sampled
//! ([`add_samples`]) and how the non-convex limit is linearised at the
//! reference ([`heading_rows`]).
//!
//! The heading-rate limit (non-convex) enters as rows linearised at the
//! reference, at 15 sample times per segment plus the time of each
//! violation, with L1-penalised slacks and a proximal term (in the loop):
//! the quotient `psi_dot` itself well above the threshold speed, its
//! product form `|x' y'' - y' x''| <= psi (x'^2 + y'^2)` near it, where the
//! quotient's `1/v^2` linearises badly; samples below the threshold speed
//! get no row. Heading `psi = atan2(y_dot, x_dot)` in the inertial frame,
//! rad; rates in rad/s; sample points are (segment, normalised time
//! `s in [0, 1]`).

use super::super::basis::derivative_row;
use super::super::problem::Form;
use super::super::qp::HeadingRow;
use super::super::types::{ConstraintKind, Violation};
use crate::trajectory::poly;

/// Adds sample points for the heading rows: the time of each heading-rate
/// violation of the last iterate (`violations`), and, while heading
/// violations remain and there are fewer than 8 per segment, the 15 interior
/// sixteenths of every segment. Existing points are kept (a point within
/// 1e-3, resp. 1e-9, of one there is not added again).
pub(in crate::planner) fn add_samples(
    form: &Form,
    violations: &[Violation],
    samples: &mut Vec<(usize, f64)>,
) {
    for v in violations {
        if v.kind == ConstraintKind::HeadingRate {
            let s = (v.time - form.starts()[v.segment]) / form.durations[v.segment];
            if !samples
                .iter()
                .any(|&(g, t)| g == v.segment && (t - s).abs() < 1e-3)
            {
                samples.push((v.segment, s.clamp(0.0, 1.0)));
            }
        }
    }
    if samples.len() < 8 * form.m()
        && violations
            .iter()
            .any(|v| v.kind == ConstraintKind::HeadingRate)
    {
        for seg in 0..form.m() {
            for q in 1..16 {
                let s = q as f64 / 16.0;
                if !samples
                    .iter()
                    .any(|&(g, t)| g == seg && (t - s).abs() < 1e-9)
                {
                    samples.push((seg, s));
                }
            }
        }
    }
}

/// Horizontal speeds (as multiples of the heading threshold) below which a
/// heading sample is linearised in the product form (see [`heading_rows`]):
/// the quotient form above 1.2x the threshold speed, the product form
/// between 1x and 1.2x, and no row below the threshold.
const HEADING_PRODUCT_BAND: f64 = 1.2;

/// Linearised heading-rate rows at the sample points where the reference
/// has horizontal speed above the threshold `thr` (m/s); `psi` in rad/s.
///
/// Well above the threshold the row linearises the quotient
/// `psi_dot = (x' y'' - y' x'') / (x'^2 + y'^2)` between `-psi` and `psi`.
/// Near it (up to [`HEADING_PRODUCT_BAND`] x `thr`) the quotient's
/// `1/v^2` makes that linearisation useless (a step that slows the vehicle
/// a little changes `psi_dot` a lot), so two rows linearise the product
/// form `+-(x' y'' - y' x'') - psi (x'^2 + y'^2) <= 0` instead (the same
/// set where the speed is nonzero, polynomial in the coefficients), each
/// divided by the reference's `v^2` so it reads in rad/s like the others.
pub(in crate::planner) fn heading_rows(
    form: &Form,
    a: &[f64],
    samples: &[(usize, f64)],
    psi: f64,
    thr: f64,
) -> Vec<HeadingRow> {
    let starts = form.starts();
    let mut out = Vec::new();
    for &(seg, s) in samples {
        let t = form.durations[seg];
        let cx = form.coeffs(a, 0, seg);
        let cy = form.coeffs(a, 1, seg);
        let (x1, y1) = (
            poly::eval_derivative(cx, 1, s),
            poly::eval_derivative(cy, 1, s),
        );
        let (x2, y2) = (
            poly::eval_derivative(cx, 2, s),
            poly::eval_derivative(cy, 2, s),
        );
        // Normalised-time derivatives: v = x1 / t, a = x2 / t^2.
        let d = x1 * x1 + y1 * y1;
        if d <= (thr * t).powi(2) {
            continue;
        }
        let num = x1 * y2 - y1 * x2;
        let r1 = derivative_row(form.n, 1, s);
        let r2 = derivative_row(form.n, 2, s);
        let time = starts[seg] + s * t;
        // One linear row `gx1 x1 + gy1 y1 + gx2 x2 + gy2 y2` over the
        // coefficients, with `g . a0` at the reference.
        let row = |gx1: f64, gy1: f64, gx2: f64, gy2: f64| {
            let mut cols = Vec::with_capacity(2 * form.nc());
            let mut ga = 0.0;
            for k in 0..form.nc() {
                let cxk = gx1 * r1[k] + gx2 * r2[k];
                let cyk = gy1 * r1[k] + gy2 * r2[k];
                let ix = form.idx(0, seg, k);
                let iy = form.idx(1, seg, k);
                ga += cxk * a[ix] + cyk * a[iy];
                cols.push((ix, cxk));
                cols.push((iy, cyk));
            }
            (cols, ga)
        };
        if d <= (HEADING_PRODUCT_BAND * thr * t).powi(2) {
            // h(a) = (sign num / t - psi d) / d0 <= 0, linearised at the
            // reference: g . a <= g . a0 - h0.
            for sign in [1.0, -1.0] {
                let h0 = (sign * num / t - psi * d) / d;
                let (cols, ga) = row(
                    (sign * y2 / t - psi * 2.0 * x1) / d,
                    (-sign * x2 / t - psi * 2.0 * y1) / d,
                    -sign * y1 / t / d,
                    sign * x1 / t / d,
                );
                out.push(HeadingRow {
                    cols,
                    lo: f64::NEG_INFINITY,
                    hi: ga - h0,
                    segment: seg,
                    time,
                });
            }
            continue;
        }
        let f = num / d / t;
        let (cols, ga) = row(
            (y2 * d - num * 2.0 * x1) / (d * d) / t,
            (-x2 * d - num * 2.0 * y1) / (d * d) / t,
            -y1 / d / t,
            x1 / d / t,
        );
        // f(a) ~ f0 + g (a - a0) in [-psi, psi]
        out.push(HeadingRow {
            cols,
            lo: -psi - f + ga,
            hi: psi - f + ga,
            segment: seg,
            time,
        });
    }
    out
}
