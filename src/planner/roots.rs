//! Real roots and maxima of polynomials on [0, 1] by Bernstein subdivision.
//!
//! Root isolation uses the variation-diminishing property: the number of
//! real roots in an interval is at most the number of sign changes of the
//! Bernstein coefficients there. An interval with no sign change has no
//! root; one with exactly one has exactly one, found by a bracketing
//! regula falsi (Illinois) step.

use super::basis::{split_bernstein, to_bernstein};
use crate::trajectory::poly;

/// Most halvings of [0, 1] in [`roots_unit`]; an interval still ambiguous
/// there (or narrower than 1e-15, which comes first) is reported as a root
/// at its midpoint (a multiple or clustered root).
const MAX_DEPTH: usize = 52;
/// Most intervals [`roots_unit`] visits before it reports each remaining
/// ambiguous interval by its midpoint (bounds the work on nearly
/// degenerate polynomials).
const MAX_INTERVALS: usize = 20_000;

fn sign_changes(b: &[f64], tol: f64) -> usize {
    let mut last = 0.0_f64;
    let mut n = 0;
    for &v in b {
        if v.abs() <= tol {
            continue;
        }
        if last != 0.0 && (v > 0.0) != (last > 0.0) {
            n += 1;
        }
        last = v;
    }
    n
}

/// Real roots in [0, 1] of the monomial polynomial `c` (ascending powers, in
/// the variable on [0, 1]). Roots at multiplicity > 1 may be reported once
/// (as the midpoint of a tiny interval). An identically (numerically) zero
/// polynomial has no reported roots.
pub fn roots_unit(c: &[f64]) -> Vec<f64> {
    let mut c = c.to_vec();
    while c.len() > 1 && c[c.len() - 1] == 0.0 {
        c.pop();
    }
    if c.len() <= 1 {
        return Vec::new();
    }
    let b = to_bernstein(&c);
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if scale == 0.0 || !scale.is_finite() {
        return Vec::new();
    }
    let tol = scale * 1e-15;
    let mut out = Vec::new();
    if b[0].abs() <= tol {
        out.push(0.0);
    }
    if b[b.len() - 1].abs() <= tol {
        out.push(1.0);
    }
    let mut stack = vec![(0.0_f64, 1.0_f64, b, 0usize)];
    let mut visited = 0;
    while let Some((lo, hi, b, depth)) = stack.pop() {
        visited += 1;
        let sc = sign_changes(&b, tol);
        if sc == 0 {
            continue;
        }
        let f0 = b[0];
        let f1 = b[b.len() - 1];
        if sc == 1 && f0.abs() > tol && f1.abs() > tol && (f0 > 0.0) != (f1 > 0.0) {
            out.push(refine_root(&c, lo, hi, f0, f1, 1e3 * tol));
            continue;
        }
        if depth >= MAX_DEPTH || visited > MAX_INTERVALS || hi - lo < 1e-15 {
            out.push(0.5 * (lo + hi));
            continue;
        }
        let (l, r) = split_bernstein(&b, 0.5);
        let mid = 0.5 * (lo + hi);
        if l[l.len() - 1].abs() <= tol {
            out.push(mid);
        }
        stack.push((mid, hi, r, depth + 1));
        stack.push((lo, mid, l, depth + 1));
    }
    out.sort_by(f64::total_cmp);
    out.dedup_by(|a, b| (*a - *b).abs() < 1e-14);
    out
}

/// Width of the bracket (in the variable on [0, 1]) down to which
/// [`refine_root`] bisects before it takes guarded Illinois (regula falsi)
/// steps.
const BISECT_TO: f64 = 1.0 / 1024.0;

/// The single root in `(lo, hi)`: bisection down to [`BISECT_TO`], then
/// the Illinois variant of regula falsi (superlinear, and the bracket is
/// kept). The end values are the Bernstein end coefficients `f_lo`, `f_hi`
/// (nonzero, opposite signs), not monomial evaluations: next to a root at a
/// subdivision point the monomial value there can have the wrong sign.
///
/// Secant steps are guarded against a bracket end whose value is rounding
/// noise (`|f| <= noise`, e.g. the end of a rest-to-rest segment, where the
/// speed's derivative has a root of high multiplicity): a secant point
/// would be drawn to that end, and the root inside lost. Bisection first
/// moves such an end away unless the root is within [`BISECT_TO`] of it; a
/// secant point closer than 1e-3 of the bracket to a noisy end is replaced
/// by a bisection, and so is every eighth step. It stops when the bracket
/// is a few ulps wide: about 10 + 6 evaluations, against about 52 for
/// bisection alone.
fn refine_root(
    c: &[f64],
    mut lo: f64,
    mut hi: f64,
    mut f_lo: f64,
    mut f_hi: f64,
    noise: f64,
) -> f64 {
    // -1: the last step moved `lo`, +1: it moved `hi`.
    let mut side = 0i8;
    for k in 0..400 {
        let w = hi - lo;
        if w <= 4.0 * f64::EPSILON * hi.abs().max(lo.abs()) || w <= f64::MIN_POSITIVE {
            break;
        }
        let mut x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        let near_noisy_end = (x - lo < 1e-3 * w && f_lo.abs() <= noise)
            || (hi - x < 1e-3 * w && f_hi.abs() <= noise);
        if w > BISECT_TO || !(x > lo && x < hi) || near_noisy_end || k % 8 == 7 {
            x = 0.5 * (lo + hi);
            if x <= lo || x >= hi {
                break;
            }
            side = 0;
        }
        let fx = poly::eval(c, x);
        if fx == 0.0 {
            return x;
        }
        if (fx > 0.0) == (f_lo > 0.0) {
            lo = x;
            f_lo = fx;
            if side == -1 {
                f_hi *= 0.5;
            }
            side = -1;
        } else {
            hi = x;
            f_hi = fx;
            if side == 1 {
                f_lo *= 0.5;
            }
            side = 1;
        }
    }
    0.5 * (lo + hi)
}

/// Maximum over [0, 1] of the monomial polynomial `c` and where: checks the
/// end points and every real root of the derivative.
pub fn max_unit(c: &[f64]) -> (f64, f64) {
    let d = poly::derivative(c);
    let mut best = (poly::eval(c, 0.0), 0.0);
    let mut consider = |s: f64| {
        let v = poly::eval(c, s);
        if v > best.0 {
            best = (v, s);
        }
    };
    consider(1.0);
    for s in roots_unit(&d) {
        consider(s);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_known_roots() {
        // (s - 0.2)(s - 0.5)(s - 0.9) = s^3 - 1.6 s^2 + 0.73 s - 0.09
        let c = [-0.09, 0.73, -1.6, 1.0];
        let r = roots_unit(&c);
        assert_eq!(r.len(), 3);
        for (a, b) in r.iter().zip([0.2, 0.5, 0.9]) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        // no roots in [0,1]: s^2 + 1
        assert!(roots_unit(&[1.0, 0.0, 1.0]).is_empty());
    }

    /// A maximum exactly at a subdivision point (s = 1/2, 1/4, 3/4) with
    /// high-multiplicity roots at the ends, as the squared speed of an exact
    /// rest-to-rest minimum-snap segment has: found, not a neighbour.
    #[test]
    fn maximum_at_a_subdivision_point() {
        // x(s) = 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7 (rest to rest, degree 7):
        // x'(s) = 140 s^3 (1 - s)^3, maximum 140/64 = 2.1875 at s = 1/2.
        let xd = [0.0, 0.0, 0.0, 140.0, -420.0, 420.0, -140.0];
        let h2 = poly::multiply(&xd, &xd);
        let (v, s) = max_unit(&h2);
        assert!((s - 0.5).abs() < 1e-9, "argmax {s}");
        assert!((v.sqrt() - 2.1875).abs() < 1e-12, "max {}", v.sqrt());
        // the same bump moved to 1/4 and 3/4: p(s) = (s (1 - s))^3 scaled
        for centre in [0.25, 0.75] {
            // q(s) = -(s - centre)^2 (s + 1)(2 - s), maximum 0 at `centre`
            let m = poly::multiply(&[-centre, 1.0], &[-centre, 1.0]);
            let q = poly::multiply(&poly::multiply(&m, &[1.0, 1.0]), &[2.0, -1.0]);
            let q: Vec<f64> = q.iter().map(|v| -v).collect();
            let (v, s) = max_unit(&q);
            assert!(
                (s - centre).abs() < 1e-6 && v.abs() < 1e-10,
                "{centre}: {s} {v}"
            );
        }
    }

    /// Products of up to 12 linear factors with roots at least 0.01 apart
    /// (deterministic pseudo-random): every root found, to working precision.
    #[test]
    fn finds_every_root_of_products_of_factors() {
        let mut next = crate::planner::xorshift_unit(0x2545_f491_4f6c_dd1d_u64);
        for trial in 0..200 {
            let k = 1 + trial % 12;
            let mut roots: Vec<f64> = Vec::new();
            while roots.len() < k {
                let r = 0.005 + 0.99 * next();
                if roots.iter().all(|q| (q - r).abs() >= 0.01) {
                    roots.push(r);
                }
            }
            roots.sort_by(f64::total_cmp);
            let scale = 0.5 + 2.0 * next();
            let mut c = vec![scale];
            for r in &roots {
                c = poly::multiply(&c, &[-r, 1.0]);
            }
            let got = roots_unit(&c);
            assert_eq!(got.len(), k, "trial {trial}: {got:?} vs {roots:?}");
            for (g, r) in got.iter().zip(&roots) {
                // a root to working precision (|p(g)| within Horner's
                // rounding bound) and the right one: the expanded
                // coefficients are rounded, which moves clustered roots by
                // up to ~2e-8 at degree 8 and 4e-6 at degree 15, and at
                // degree 19 merges some (the roots are 0.01 apart, so 1e-4
                // tells them apart; degree <= 12 here)
                let bound: f64 = c
                    .iter()
                    .enumerate()
                    .map(|(i, v)| v.abs() * g.powi(i as i32))
                    .sum::<f64>()
                    * 4.0
                    * c.len() as f64
                    * f64::EPSILON;
                let v = poly::eval(&c, *g);
                assert!(
                    v.abs() <= bound,
                    "trial {trial}: p({g}) = {v}, bound {bound}"
                );
                assert!((g - r).abs() < 1e-4, "trial {trial}: {g} vs {r}");
            }
        }
    }

    /// The squared horizontal speed of the last segment of the planner's
    /// 10,000-segment test (degree 7, rest at the goal): its derivative has
    /// a simple root at 0.0716 and one of multiplicity 5 at s = 1, where the
    /// end value is rounding noise of the wrong sign (-1e-12 against
    /// coefficients of ~900). Pure secant steps from that noisy end found
    /// the root at 1 and missed the maximum (2.035 m/s certified where the
    /// samples reach 2.066 m/s).
    #[test]
    fn root_beside_a_noisy_multiple_root_at_the_end() {
        let h2 = [
            4.1428151662372015,
            3.4559352809495447,
            -22.037512176643016,
            -24.802184988031204,
            48.58788248514493,
            74.25596590654656,
            -60.746889185071346,
            -115.03870254774725,
            48.08698541173202,
            99.33298389764914,
            -23.702028437154105,
            -55.89709326996885,
            24.36184245635635,
        ];
        let d = poly::derivative(&h2);
        let r = roots_unit(&d);
        assert!(
            r.iter()
                .any(|s| (s - 0.071_580_891_561_750_85).abs() < 1e-9),
            "{r:?}"
        );
        let (v, s) = max_unit(&h2);
        assert!((s - 0.071_580_891_561_750_85).abs() < 1e-9, "argmax {s}");
        let dense = (0..=100_000)
            .map(|i| poly::eval(&h2, i as f64 / 100_000.0))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(v >= dense && v - dense < 1e-9, "{v} vs sampled {dense}");
    }

    #[test]
    fn max_of_a_bump() {
        // 4 s (1 - s) has max 1 at 0.5
        let (v, s) = max_unit(&[0.0, 4.0, -4.0]);
        assert!((v - 1.0).abs() < 1e-14 && (s - 0.5).abs() < 1e-8);
        // monotone: max at the end
        let (v, s) = max_unit(&[0.0, 1.0]);
        assert_eq!((v, s), (1.0, 1.0));
    }
}
