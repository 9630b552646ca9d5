//! Separating planes of the sequential convex loop: one half-space per
//! (piece, obstacle) from the reference trajectory ([`build_planes`]),
//! applied to the position control points of the piece, so the piece's
//! convex hull, and with it the piece, stays on the free side.
//!
//! Positions in the inertial frame, m; a piece is `[s0, s1]` of normalised
//! segment time.

use nalgebra::Vector3;

use super::super::geometry::Body;
use super::super::problem::Form;
use super::super::qp::Plane;
use crate::budget::Budget;
use crate::trajectory::poly;

type V3 = Vector3<f64>;

fn pos(form: &Form, a: &[f64], seg: usize, s: f64) -> V3 {
    V3::new(
        poly::eval(form.coeffs(a, 0, seg), s),
        poly::eval(form.coeffs(a, 1, seg), s),
        poly::eval(form.coeffs(a, 2, seg), s),
    )
}

fn vel_s(form: &Form, a: &[f64], seg: usize, s: f64) -> V3 {
    V3::new(
        poly::eval_derivative(form.coeffs(a, 0, seg), 1, s),
        poly::eval_derivative(form.coeffs(a, 1, seg), 1, s),
        poly::eval_derivative(form.coeffs(a, 2, seg), 1, s),
    )
}

fn deterministic_perpendicular(u: &V3) -> V3 {
    let c = V3::z().cross(u);
    if c.norm() > 1e-6 {
        c.normalize()
    } else {
        V3::x().cross(u).normalize()
    }
}

/// Separating planes for every (piece, obstacle), from the reference: a
/// piece farther from an obstacle than twice its own length gets its plane
/// from 9 samples (any admissible normal is a valid plane; a plane that far
/// from the reference does not bind); a near piece's normal comes from a
/// golden-section search that brackets the best of those 9 samples (a
/// quarter of the piece, 28 steps), so planes move continuously with the
/// reference.
pub(in crate::planner) fn build_planes(
    form: &Form,
    a: &[f64],
    pieces: usize,
    bodies: &[(Body, String)],
    margin: f64,
    budget: &Budget,
) -> Result<Vec<Plane>, crate::budget::Interrupted> {
    let mut out = Vec::new();
    // Intervals of the nearest-point sampling of a piece: 9 samples, which
    // alone give the plane of a far piece and the bracket of a near one.
    const COARSE: usize = 8;
    for (oi, (body, _)) in bodies.iter().enumerate() {
        for seg in 0..form.m() {
            // (one obstacle and segment: `pieces` golden-section searches)
            budget.check()?;
            for p in 0..pieces {
                let s0 = p as f64 / pieces as f64;
                let s1 = (p + 1) as f64 / pieces as f64;
                // the separating plane of this piece with admissible normal `n`
                let plane = |n: V3| Plane {
                    segment: seg,
                    s0,
                    s1,
                    n,
                    rhs: body.support(&n) + margin,
                    obstacle: oi,
                };
                // Nearest of `count + 1` evenly spaced samples of the
                // reference piece (distance, s, point, gradient), and the
                // sampled path length.
                let nearest = |count: usize| {
                    let mut best = (f64::INFINITY, 0.0, V3::zeros(), V3::zeros());
                    let mut path = 0.0;
                    let mut prev: Option<V3> = None;
                    for q in 0..=count {
                        let s = s0 + (s1 - s0) * q as f64 / count as f64;
                        let x = pos(form, a, seg, s);
                        let (d, g) = body.signed_distance(&x);
                        if d < best.0 {
                            best = (d, s, x, g);
                        }
                        if let Some(p) = prev {
                            path += (x - p).norm();
                        }
                        prev = Some(x);
                    }
                    (best, path)
                };
                // A piece farther from the body than twice its own sampled
                // length gets its plane from 9 samples: any admissible
                // normal gives a valid separating plane, and one this far
                // from the reference does not bind.
                let (mut best, path) = nearest(COARSE);
                if best.0 > 2.0 * path
                    && let Some(n) = body.admissible_normal(best.3)
                {
                    out.push(plane(n));
                    continue;
                }
                // Golden-section search in the bracket of the best sample (a
                // quarter of the piece, 28 steps), so the plane moves
                // continuously with the reference (a fixed-point iteration
                // over sampled normals jitters).
                {
                    let h = (s1 - s0) / COARSE as f64;
                    let (mut lo, mut hi) = ((best.1 - h).max(s0), (best.1 + h).min(s1));
                    let f = |s: f64| body.signed_distance(&pos(form, a, seg, s)).0;
                    const G: f64 = 0.618_033_988_749_894_9;
                    let mut c = hi - G * (hi - lo);
                    let mut e = lo + G * (hi - lo);
                    let (mut fc, mut fe) = (f(c), f(e));
                    for _ in 0..28 {
                        if fc < fe {
                            hi = e;
                            e = c;
                            fe = fc;
                            c = hi - G * (hi - lo);
                            fc = f(c);
                        } else {
                            lo = c;
                            c = e;
                            fc = fe;
                            e = lo + G * (hi - lo);
                            fe = f(e);
                        }
                    }
                    let s = 0.5 * (lo + hi);
                    let x = pos(form, a, seg, s);
                    let (d, g) = body.signed_distance(&x);
                    if d < best.0 {
                        best = (d, s, x, g);
                    }
                }
                let (d, s, x, g) = best;
                let n = if d > 0.0 {
                    body.admissible_normal(g)
                } else {
                    // Penetrating: push sideways from the local direction of travel.
                    let mut u = vel_s(form, a, seg, s);
                    if u.norm() < 1e-9 {
                        u = if form.is_free(seg) || form.is_free(seg + 1) {
                            // a free joint: the segment's ends in `a`
                            pos(form, a, seg, 1.0) - pos(form, a, seg, 0.0)
                        } else {
                            form.joints[seg + 1] - form.joints[seg]
                        };
                    }
                    if u.norm() < 1e-12 {
                        u = V3::x();
                    }
                    let u = u.normalize();
                    let c = body.center();
                    let r = x - c;
                    let w = r - u * u.dot(&r);
                    let dir = if w.norm() > 1e-6 * (1.0 + r.norm()) {
                        w
                    } else {
                        deterministic_perpendicular(&u)
                    };
                    body.admissible_normal(dir)
                        .or_else(|| body.admissible_normal(deterministic_perpendicular(&u)))
                        .or_else(|| body.admissible_normal(g))
                };
                let Some(n) = n else { continue };
                out.push(plane(n));
            }
        }
    }
    Ok(out)
}
