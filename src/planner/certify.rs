//! The certificate: exact extrema over all t and obstacle clearances.
//!
//! Speeds, accelerations and heading rate: the maximum of a polynomial (or
//! rational function) on each segment is attained at an end point or at a
//! real root of its derivative, found by Bernstein root isolation
//! ([`super::roots`]); segments whose Bernstein-hull bound is below the
//! best exact value found are skipped (see [`certify`]). Clearance: branch and bound over sub-intervals with
//! the Bernstein convex hull giving a rigorous lower bound
//! (`min_i n . P_i - h(n) <= sd(p(t))`) and point evaluations an upper one.
#![allow(clippy::needless_range_loop)] // index-heavy numerics read better with indices

use nalgebra::Vector3;

use super::basis::{split_bernstein_in_place, to_bernstein};
use super::geometry::Body;
use super::problem::Form;
use super::roots::{max_unit, roots_unit};
use super::types::{Certificate, Clearance, ConstraintKind, Extremum, Limits, Violation};
use crate::trajectory::poly;

type V3 = Vector3<f64>;

fn neg(c: &[f64]) -> Vec<f64> {
    c.iter().map(|v| -v).collect()
}

fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len().max(b.len())];
    for (i, v) in a.iter().enumerate() {
        out[i] += v;
    }
    for (i, v) in b.iter().enumerate() {
        out[i] += v;
    }
    out
}

fn sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    add(a, &neg(b))
}

/// Heading rate |psi_dot| (rad/s) of segment-local normalised derivative
/// polynomials at s, or None where the horizontal speed is at or below the threshold.
fn heading_rate_at(
    xd: &[f64],
    yd: &[f64],
    xdd: &[f64],
    ydd: &[f64],
    t: f64,
    s: f64,
    thr: f64,
) -> Option<f64> {
    let (vx, vy) = (poly::eval(xd, s), poly::eval(yd, s));
    let d = vx * vx + vy * vy;
    if d <= (thr * t).powi(2) {
        return None;
    }
    let (ax, ay) = (poly::eval(xdd, s), poly::eval(ydd, s));
    Some(((vx * ay - vy * ax) / d).abs() / t)
}

/// One segment's derivative polynomials in normalised time `s = t / T`.
struct SegPolys {
    /// Duration T, s.
    t: f64,
    xd: Vec<f64>,
    yd: Vec<f64>,
    zd: Vec<f64>,
    xdd: Vec<f64>,
    ydd: Vec<f64>,
    /// Squared horizontal speed (x'^2 + y'^2, in s).
    h2: Vec<f64>,
    /// Squared acceleration norm (in s).
    a2: Vec<f64>,
    /// Heading-rate numerator x' y'' - y' x'' (in s).
    num: Vec<f64>,
}

impl SegPolys {
    fn new(form: &Form, a: &[f64], seg: usize) -> SegPolys {
        let x = form.coeffs(a, 0, seg);
        let y = form.coeffs(a, 1, seg);
        let z = form.coeffs(a, 2, seg);
        let (xd, yd, zd) = (
            poly::derivative(x),
            poly::derivative(y),
            poly::derivative(z),
        );
        let (xdd, ydd, zdd) = (
            poly::derivative(&xd),
            poly::derivative(&yd),
            poly::derivative(&zd),
        );
        let h2 = add(&poly::multiply(&xd, &xd), &poly::multiply(&yd, &yd));
        let a2 = add(
            &add(&poly::multiply(&xdd, &xdd), &poly::multiply(&ydd, &ydd)),
            &poly::multiply(&zdd, &zdd),
        );
        let num = sub(&poly::multiply(&xd, &ydd), &poly::multiply(&yd, &xdd));
        SegPolys {
            t: form.durations[seg],
            xd,
            yd,
            zd,
            xdd,
            ydd,
            h2,
            a2,
            num,
        }
    }

    /// Rigorous upper bounds on the segment's horizontal speed, vertical
    /// speed, acceleration norm and heading rate (SI units), from the
    /// Bernstein convex hull of each polynomial on [0, 1].
    fn bounds(&self, thr: f64) -> [f64; 4] {
        let hull = |c: &[f64]| {
            to_bernstein(c)
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                })
        };
        let t = self.t;
        let (h_lo, h_hi) = hull(&self.h2);
        let (z_lo, z_hi) = hull(&self.zd);
        let (_, a_hi) = hull(&self.a2);
        let (n_lo, n_hi) = hull(&self.num);
        // where the heading rate counts, x'^2 + y'^2 > (thr T)^2
        let den = h_lo.max((thr * t).powi(2));
        let heading = if den > 0.0 {
            n_lo.abs().max(n_hi.abs()) / den / t
        } else {
            f64::INFINITY
        };
        [
            h_hi.max(0.0).sqrt() / t,
            z_lo.abs().max(z_hi.abs()) / t,
            a_hi.max(0.0).sqrt() / (t * t),
            heading,
        ]
    }
}

/// Relative slack on the hull bounds before a segment is skipped (the
/// conversion to Bernstein form rounds).
const BOUND_SLACK: f64 = 1e-9;

/// Computes the certificate of normalised coefficients `a`.
///
/// Each maximum is exact (end points and the real roots of the derivative,
/// per segment), searched branch-and-bound style: segments in decreasing
/// order of their Bernstein-hull upper bound, stopping once the bound is
/// below the best exact value found. Among equal maxima the earliest
/// segment is reported, as a plain scan would.
pub fn certify(
    form: &Form,
    a: &[f64],
    limits: &Limits,
    bodies: &[(Body, String)],
    margin: f64,
) -> Certificate {
    certify_with(form, a, limits, bodies, margin, true)
}

/// [`certify`], with the bound pruning on or off (off: every segment is
/// searched exactly; the tests check both give the same certificate).
fn certify_with(
    form: &Form,
    a: &[f64],
    limits: &Limits,
    bodies: &[(Body, String)],
    margin: f64,
    prune: bool,
) -> Certificate {
    let mut cert = Certificate::default();
    let starts = form.starts();
    let thr = limits.heading_rate_min_speed;
    let m = form.m();
    let bounds: Vec<[f64; 4]> = (0..m)
        .map(|seg| SegPolys::new(form, a, seg).bounds(thr))
        .collect();
    // Extremum update with the earliest segment winning a tie.
    let upd = |e: &mut Extremum, value: f64, time: f64, segment: usize| {
        if value > e.value || (value == e.value && segment < e.segment && value > 0.0) {
            *e = Extremum {
                value,
                time,
                segment,
            };
        }
    };
    let mut order: Vec<usize> = (0..m).collect();
    for q in 0..4 {
        order.sort_by(|&i, &j| bounds[j][q].total_cmp(&bounds[i][q]).then(i.cmp(&j)));
        for &seg in &order {
            let e = match q {
                0 => &cert.max_horizontal_speed,
                1 => &cert.max_vertical_speed,
                2 => &cert.max_acceleration,
                _ => &cert.max_heading_rate,
            };
            if prune && bounds[seg][q] * (1.0 + BOUND_SLACK) < e.value {
                break;
            }
            let p = SegPolys::new(form, a, seg);
            let (t, t0) = (p.t, starts[seg]);
            match q {
                0 => {
                    let (v, s) = max_unit(&p.h2);
                    let e = &mut cert.max_horizontal_speed;
                    upd(e, v.max(0.0).sqrt() / t, t0 + s * t, seg);
                }
                1 => {
                    for c in [p.zd.clone(), neg(&p.zd)] {
                        let (v, s) = max_unit(&c);
                        upd(&mut cert.max_vertical_speed, v / t, t0 + s * t, seg);
                    }
                }
                2 => {
                    let (v, s) = max_unit(&p.a2);
                    let e = &mut cert.max_acceleration;
                    upd(e, v.max(0.0).sqrt() / (t * t), t0 + s * t, seg);
                }
                _ => {
                    // candidates: the ends, the threshold crossings and the
                    // critical points of N / D
                    let dnum = poly::derivative(&p.num);
                    let dden = poly::derivative(&p.h2);
                    let crit = sub(
                        &poly::multiply(&dnum, &p.h2),
                        &poly::multiply(&p.num, &dden),
                    );
                    let mut thr_poly = p.h2.clone();
                    thr_poly[0] -= (thr * t).powi(2);
                    let mut cands = vec![0.0, 1.0];
                    cands.extend(roots_unit(&crit));
                    for r in roots_unit(&thr_poly) {
                        // just inside the admissible region on both sides
                        cands.push((r + 1e-12).min(1.0));
                        cands.push((r - 1e-12).max(0.0));
                    }
                    for s in cands {
                        if let Some(v) = heading_rate_at(&p.xd, &p.yd, &p.xdd, &p.ydd, t, s, thr) {
                            upd(&mut cert.max_heading_rate, v, t0 + s * t, seg);
                        }
                    }
                }
            }
        }
    }
    for (oi, (body, name)) in bodies.iter().enumerate() {
        let mut best = Clearance {
            obstacle_index: oi,
            name: name.clone(),
            min_clearance: f64::INFINITY,
            lower_bound: f64::INFINITY,
            time: 0.0,
        };
        for seg in 0..form.m() {
            let (ub, lb, s) = clearance_segment(form, a, seg, body, margin);
            if ub < best.min_clearance {
                best.min_clearance = ub;
                best.time = starts[seg] + s * form.durations[seg];
            }
            best.lower_bound = best.lower_bound.min(lb);
        }
        cert.clearances.push(best);
    }
    cert
}

/// (upper estimate of the minimum, rigorous lower bound, s of the minimum)
/// of the signed distance over one segment.
fn clearance_segment(
    form: &Form,
    a: &[f64],
    seg: usize,
    body: &Body,
    _margin: f64,
) -> (f64, f64, f64) {
    let c: [&[f64]; 3] = [
        form.coeffs(a, 0, seg),
        form.coeffs(a, 1, seg),
        form.coeffs(a, 2, seg),
    ];
    let pos = |s: f64| {
        V3::new(
            poly::eval(c[0], s),
            poly::eval(c[1], s),
            poly::eval(c[2], s),
        )
    };
    let scale = (0..3)
        .map(|i| c[i].iter().fold(0.0_f64, |m, v| m.max(v.abs())))
        .fold(1.0_f64, f64::max);
    // Search tolerance on the minimum (the lower bound stays rigorous).
    let tol = 1e-11 * scale;
    let mut ub = f64::INFINITY;
    let mut ub_s = 0.0;
    for i in 0..=64 {
        let s = i as f64 / 64.0;
        let d = body.signed_distance(&pos(s)).0;
        if d < ub {
            ub = d;
            ub_s = s;
        }
    }
    // Depth-first over halvings of [0, 1]: the nodes' Bernstein
    // coefficients live in one flat stack, `3 nc` per node (x, y, z).
    let nc = c[0].len();
    let stride = 3 * nc;
    let mut pts: Vec<f64> = Vec::with_capacity(stride * 64);
    for ci in c {
        pts.extend(to_bernstein(ci));
    }
    let mut nodes = vec![(0.0_f64, 1.0_f64, 0usize)];
    let mut cur = vec![0.0; stride];
    let (mut left, mut right) = (vec![0.0; stride], vec![0.0; stride]);
    let mut lb = f64::INFINITY;
    let mut visited = 0usize;
    while let Some((lo, hi, depth)) = nodes.pop() {
        visited += 1;
        cur.copy_from_slice(&pts[pts.len() - stride..]);
        pts.truncate(pts.len() - stride);
        let mid = 0.5 * (lo + hi);
        let (d, g) = body.signed_distance(&pos(mid));
        if d < ub {
            ub = d;
            ub_s = mid;
        }
        let n = body.admissible_normal(g).unwrap_or(g);
        let h = body.support(&n);
        let (bx, rest) = cur.split_at(nc);
        let (by, bz) = rest.split_at(nc);
        let l = (0..nc)
            .map(|i| n.x * bx[i] + n.y * by[i] + n.z * bz[i])
            .fold(f64::INFINITY, f64::min)
            - h;
        if l >= ub - tol || depth >= 30 || visited > 5_000 {
            lb = lb.min(l.min(ub));
            continue;
        }
        for ((w, l), r) in cur
            .chunks_exact_mut(nc)
            .zip(left.chunks_exact_mut(nc))
            .zip(right.chunks_exact_mut(nc))
        {
            split_bernstein_in_place(w, 0.5, l, r);
        }
        // the left half is searched first
        pts.extend_from_slice(&right);
        nodes.push((mid, hi, depth + 1));
        pts.extend_from_slice(&left);
        nodes.push((lo, mid, depth + 1));
    }
    (ub, lb, ub_s)
}

/// Relative tolerance by which certified maxima may exceed a limit (rounding only).
pub const LIMIT_RTOL: f64 = 1e-9;

/// The limits and clearances the certificate violates (empty = certified).
pub fn violations(cert: &Certificate, limits: &Limits, margin: f64) -> Vec<Violation> {
    let mut out = Vec::new();
    let mut check = |kind, e: &Extremum, lim: Option<f64>| {
        if let Some(l) = lim
            && e.value > l * (1.0 + LIMIT_RTOL)
        {
            out.push(Violation {
                kind,
                obstacle_index: None,
                time: e.time,
                segment: e.segment,
                excess: e.value - l,
            });
        }
    };
    check(
        ConstraintKind::HorizontalSpeed,
        &cert.max_horizontal_speed,
        limits.max_horizontal_speed,
    );
    check(
        ConstraintKind::VerticalSpeed,
        &cert.max_vertical_speed,
        limits.max_vertical_speed,
    );
    check(
        ConstraintKind::HeadingRate,
        &cert.max_heading_rate,
        limits.max_heading_rate,
    );
    check(
        ConstraintKind::Acceleration,
        &cert.max_acceleration,
        limits.max_acceleration,
    );
    for c in &cert.clearances {
        if c.lower_bound < margin - 1e-9 {
            out.push(Violation {
                kind: ConstraintKind::Obstacle,
                obstacle_index: Some(c.obstacle_index),
                time: c.time,
                segment: 0,
                excess: margin - c.min_clearance.min(c.lower_bound),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pruned and exhaustive searches give the same certificate, bit for
    /// bit (values, times and segments, ties included), on seeded random
    /// problems: degrees 5-9, C2-C3, durations over 0.3-3 s, moving ends,
    /// and a back-and-forth path whose segments repeat (ties).
    #[test]
    fn pruning_keeps_the_certificate() {
        let mut next = crate::planner::xorshift_unit(0x853c_49e6_748f_ea9b_u64);
        let mut pruned = 0usize;
        for trial in 0..60 {
            let m = 1 + trial % 12;
            let n = 5 + trial % 5;
            let back_and_forth = trial % 6 == 0;
            let joints: Vec<V3> = (0..=m)
                .map(|i| {
                    if back_and_forth {
                        V3::new((i % 2) as f64, 0.0, 0.0)
                    } else {
                        V3::new(4.0 * next() - 2.0, 4.0 * next() - 2.0, 2.0 * next())
                    }
                })
                .collect();
            let durations: Vec<f64> = (0..m)
                .map(|_| {
                    if back_and_forth {
                        1.0
                    } else {
                        0.3 + 2.7 * next()
                    }
                })
                .collect();
            let v0 = if back_and_forth {
                V3::zeros()
            } else {
                V3::new(next() - 0.5, next() - 0.5, 0.2 * next())
            };
            let form = Form {
                n,
                k: 2 + trial % 2,
                durations,
                joints,
                start: [Some(v0), Some(V3::zeros()), None],
                goal: [Some(V3::zeros()), Some(V3::zeros()), None],
                interior: Vec::new(),
                mu_p: 1.0,
                mu_v: if trial % 3 == 0 { 0.5 } else { 0.0 },
            };
            let a = match super::super::equality::closed_form(&form) {
                super::super::equality::PathOutcome::Solved(a) => a,
                super::super::equality::PathOutcome::Declined(_) => continue,
            };
            let limits = Limits {
                heading_rate_min_speed: 0.05,
                ..Limits::default()
            };
            let fast = certify_with(&form, &a, &limits, &[], 0.0, true);
            let full = certify_with(&form, &a, &limits, &[], 0.0, false);
            assert_eq!(fast, full, "trial {trial}: m {m}, degree {n}");
            pruned += usize::from(m > 2);
        }
        assert!(pruned >= 30, "{pruned} multi-segment trials");
    }
}
