//! Real roots and maxima of polynomials on [0, 1] by Bernstein subdivision.
//!
//! Root isolation uses the variation-diminishing property: the number of
//! real roots in an interval is at most the number of sign changes of the
//! Bernstein coefficients there. An interval with no sign change has no
//! root; one with exactly one has exactly one, found by bisection.

use super::basis::{split_bernstein, to_bernstein};
use crate::trajectory::poly;

const MAX_DEPTH: usize = 52;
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
            out.push(bisect(&c, lo, hi, f0 > 0.0));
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

/// Bisection for the single root in `(lo, hi)`. The sign at `lo` is the
/// Bernstein end coefficient's (`lo_positive`), not a monomial evaluation:
/// next to a root at a subdivision point (`lo` itself within rounding of a
/// root, e.g. exact dyadic coefficients) the monomial value at `lo` can have
/// the wrong sign, and trusting it would walk the bisection to `hi`.
fn bisect(c: &[f64], mut lo: f64, mut hi: f64, lo_positive: bool) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let fm = poly::eval(c, mid);
        if fm == 0.0 {
            return mid;
        }
        if (fm > 0.0) == lo_positive {
            lo = mid;
        } else {
            hi = mid;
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
