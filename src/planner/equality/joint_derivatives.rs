//! Fast path of the snap-only, equality-only, fixed-time minimum-snap
//! problem for continuity 3 and above: the joint derivatives as unknowns,
//! one symmetric positive definite block-tridiagonal system with `3 x 3`
//! blocks, solved by block Cholesky.
//!
//! Principal items: [`applies`] (which problems this path takes),
//! [`solve_with`] with a reusable [`Workspace`] (a [`PathOutcome`]:
//! [`Declined::WeakPivot`] hands the problem to
//! [`super::natural_conditions`]), and [`MAX_NEIGHBOUR_RATIO`] (the
//! duration ratios [`super::solve`] sends here). The problem is
//! [`ClosedFormProblem`].
//!
//! # Method
//!
//! Snap weight only, degree `n >= 7`, continuity `k in 3..=6`. By the
//! optimality conditions of [`super::natural_conditions`] the optimum is piecewise of
//! degree 7 and `C^6` at the joints (the interpolating septic spline), so a
//! segment is fixed by its **Hermite data**: the position, velocity,
//! acceleration and jerk at both ends. Positions are given; the unknowns are
//! the velocity, acceleration and jerk at every interior joint, plus the
//! free boundary derivatives. Continuity 1..=3 holds by construction, and
//! the remaining conditions (continuity of derivatives 4..=6, zero
//! derivatives `7 - m` at a free boundary derivative `m`) are exactly the
//! stationarity of the snap energy in those unknowns. So they solve
//!
//! ```text
//! minimise  sum_i T_i^-7 h_i' H h_i   over the free joint derivatives,
//! ```
//!
//! where `h_i` is segment `i`'s Hermite data in normalised time
//! `s = t / T_i` (Taylor coefficients `d_r T_i^r / r!`, `r = 0..=3`, start
//! then end) and `H` (`8 x 8`, constant) is the Gram matrix of the fourth
//! derivative over `[0, 1]` in that basis, computed at compile time from
//! the monomials (`a_0..a_3` are the start data, `a_4..a_7` follow from the
//! end data by the inverse of a `4 x 4` binomial matrix). The normal
//! equations are block tridiagonal in the joints (`3 x 3` blocks, one per
//! joint, the same matrix for the three axes), symmetric positive definite
//! exactly when the problem has one solution: block Cholesky, no pivoting.
//!
//! Scaling: the unknowns at joint `j` are Taylor coefficients in the time
//! scale `tau_j = min(T_{j-1}, T_j)` (`T_0`, `T_{M-1}` at the ends), so
//! segment `i` sees them multiplied by `(T_i / tau_j)^r >= 1`. Cholesky is
//! invariant under symmetric diagonal scaling, so this only keeps the
//! entries in range.
//!
//! Cost per segment: about 300 flops in all (assembly, factorisation, the
//! three axes' solves and the conversion to coefficients), with no
//! data-dependent branches for interior segments; the natural path spends
//! 288 multiply-adds per segment on the elimination alone, plus its pivot
//! search, on a system of 8 unknowns per segment instead of 3. Measured:
//! 2.6-3.2x faster than the natural path (`BENCHMARKS.md`).
//!
//! # Accuracy
//!
//! Against an exact rational dense KKT solve (`tests/it/banded.rs`,
//! `septic_matches_exact_rational_kkt`: M = 1..=4, C3..C6, degrees 7 and
//! 9, three boundary patterns; worst seen), by the largest neighbouring
//! duration ratio (coefficients relative to the largest of their segment
//! and axis, derivatives 0..=6 at the joints relative to the size of their
//! own terms):
//!
//! | ratio | cost (rel.) | coefficients | derivatives |
//! |---|---|---|---|
//! | 1 | 8.7e-14 | 5.1e-14 | 5.0e-12 |
//! | 2..4 | 6.0e-14 | 3.7e-13 | 3.6e-11 |
//! | 10 | 4.4e-14 | 1.1e-10 | 3.6e-8 |
//! | 1e2 | 1.5e-14 | 2.5e-11 | 2.2e-7 |
//! | 1e3 | 2.1e-5 | 1.5e-2 | 1.8e3 |
//!
//! The cost and the coefficients match the natural path's up to 4x; the
//! derivatives are 10-100x less accurate than there even at equal
//! durations, because the natural boundary conditions (`p^(7-m) = 0` at a
//! free derivative `m`) and the continuity of derivatives 4..=6 hold
//! through the solve, not by construction. Beyond 4x the accuracy falls
//! with the ratio (the conditioning of the joint system grows with it,
//! which the natural path's pivoted LU with refinement does not suffer),
//! so [`MAX_NEIGHBOUR_RATIO`] is 4 and [`super::solve`] sends
//! larger ratios to [`super::natural_conditions`]. Uniqueness is decided as there
//! (`septic_uniqueness_matches_dense_kkt`: all 64 boundary patterns on
//! 1..=3 segments, C3..C6).
//!
//! # Units and conventions
//!
//! Durations in s, positions in m, boundary derivatives in m/s, m/s^2,
//! m/s^3 (any consistent units work: the problem is linear); local time
//! `t in [0, T_i]` per segment; the three axes are independent.
//!
//! # Example
//!
//! ```
//! use fwav::planner::equality::{energy, joint_derivatives, ClosedFormProblem, PathOutcome};
//! let rest = Some([0.0; 3]);
//! let p = ClosedFormProblem {
//!     degree: 7,
//!     continuity: 3,
//!     durations: &[1.0, 2.0],
//!     joints: &[[0.0; 3], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]],
//!     start: [rest, rest, rest],
//!     goal: [rest, rest, rest],
//!     snap_weight: 1.0,
//!     velocity_weight: 0.0,
//! };
//! assert!(joint_derivatives::applies(&p));
//! let mut ws = joint_derivatives::Workspace::default();
//! let PathOutcome::Solved(segs) = joint_derivatives::solve_with(&mut ws, &p).unwrap() else {
//!     panic!("well conditioned: not declined");
//! };
//! let nat = fwav::planner::equality::natural_conditions::solve(&p).unwrap();
//! let (a, b) = (energy(&segs, 4), energy(&nat, 4));
//! assert!((a - b).abs() <= 1e-12 * b);
//! ```

// Index loops over small matrices read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::{ClosedFormProblem, Declined, PathOutcome};
use crate::error::InvalidInput;

/// Largest neighbouring duration ratio [`super::solve`] sends to
/// this path (larger ones go to [`super::natural_conditions`]); chosen from the
/// accuracy measured in `tests/it/banded.rs` (see the module docs).
pub const MAX_NEIGHBOUR_RATIO: f64 = 4.0;

/// A Cholesky pivot below this fraction of its diagonal entry hands the
/// problem to the natural path (which decides it with pivoting).
const PIVOT_TOL: f64 = 1e-10;

/// `binom(j, r)` for `j, r <= 7`.
const fn binom(j: usize, r: usize) -> f64 {
    if r > j {
        return 0.0;
    }
    let mut v = 1.0;
    let mut i = 0;
    while i < r {
        v = v * (j - i) as f64 / (i + 1) as f64;
        i += 1;
    }
    v
}

/// Inverse of `B[r][c] = binom(4 + c, r)` (`r, c = 0..=3`): the end Taylor
/// coefficients in terms of `a_4..a_7` (Gauss-Jordan at compile time; the
/// leading minors of `B` are non-zero, so no pivoting).
const BINV: [[f64; 4]; 4] = {
    let mut a = [[0.0; 8]; 4];
    let mut r = 0;
    while r < 4 {
        let mut c = 0;
        while c < 4 {
            a[r][c] = binom(4 + c, r);
            c += 1;
        }
        a[r][4 + r] = 1.0;
        r += 1;
    }
    let mut p = 0;
    while p < 4 {
        let d = a[p][p];
        let mut c = 0;
        while c < 8 {
            a[p][c] /= d;
            c += 1;
        }
        let mut r = 0;
        while r < 4 {
            if r != p {
                let f = a[r][p];
                let mut c = 0;
                while c < 8 {
                    a[r][c] -= f * a[p][c];
                    c += 1;
                }
            }
            r += 1;
        }
        p += 1;
    }
    let mut inv = [[0.0; 4]; 4];
    let mut r = 0;
    while r < 4 {
        let mut c = 0;
        while c < 4 {
            inv[r][c] = a[r][4 + c];
            c += 1;
        }
        r += 1;
    }
    inv
};

/// `H`: the Gram matrix of `p''''` over `[0, 1]` in the Hermite data
/// `h = (u_0..u_3, w_0..w_3)` (start and end Taylor coefficients). With
/// `a_hi = BINV (w - C u)`, `C[r][j] = binom(j, r)`, i.e. `a_hi = G h`, and
/// `Q[j][k] = j!/(j-4)! k!/(k-4)! / (j + k - 7)` (`j, k = 4..=7`),
/// `H = G' Q G`.
const H: [[f64; 8]; 8] = {
    // G: 4 x 8
    let mut g = [[0.0; 8]; 4];
    let mut r = 0;
    while r < 4 {
        let mut c = 0;
        while c < 4 {
            g[r][4 + c] = BINV[r][c];
            // -(BINV C)[r][c] = -sum_s BINV[r][s] binom(c, s)
            let mut acc = 0.0;
            let mut s = 0;
            while s < 4 {
                acc += BINV[r][s] * binom(c, s);
                s += 1;
            }
            g[r][c] = -acc;
            c += 1;
        }
        r += 1;
    }
    let mut q = [[0.0; 4]; 4];
    let mut j = 0;
    while j < 4 {
        let mut k = 0;
        while k < 4 {
            let fj = ((j + 4) * (j + 3) * (j + 2) * (j + 1)) as f64;
            let fk = ((k + 4) * (k + 3) * (k + 2) * (k + 1)) as f64;
            q[j][k] = fj * fk / (j + k + 1) as f64;
            k += 1;
        }
        j += 1;
    }
    let mut h = [[0.0; 8]; 8];
    let mut a = 0;
    while a < 8 {
        let mut b = 0;
        while b < 8 {
            let mut acc = 0.0;
            let mut j = 0;
            while j < 4 {
                let mut k = 0;
                while k < 4 {
                    acc += g[j][a] * q[j][k] * g[k][b];
                    k += 1;
                }
                j += 1;
            }
            h[a][b] = acc;
            b += 1;
        }
        a += 1;
    }
    h
};

/// `1 / r!` for `r <= 3`.
const INV_FACT: [f64; 4] = [1.0, 1.0, 0.5, 1.0 / 6.0];

type M3 = [[f64; 3]; 3];

/// Reusable buffers for [`solve_with`] (grow to the largest problem seen).
#[derive(Default, Clone)]
pub struct Workspace {
    /// Per joint: the diagonal block, then its Cholesky factor (lower, with
    /// reciprocal diagonal).
    diag: Vec<M3>,
    /// Per joint `j`: the block `A[j][j+1]`, then `L[j+1][j]`.
    off: Vec<M3>,
    /// Per joint: right-hand sides `[r][axis]`, then the solution.
    rhs: Vec<M3>,
}

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workspace")
            .field("joints", &self.diag.len())
            .finish_non_exhaustive()
    }
}

/// Whether this path solves `p`: snap weight only, degree >= 7 and
/// continuity 3..=6 (any durations within the validation limits of
/// [`super`]; see [`MAX_NEIGHBOUR_RATIO`] for where
/// [`super::solve`] uses it).
pub fn applies(p: &ClosedFormProblem) -> bool {
    p.velocity_weight == 0.0 && p.degree >= 7 && (3..=6).contains(&p.continuity)
}

/// Largest ratio of neighbouring durations of `p` (1 for one segment).
pub fn neighbour_ratio(p: &ClosedFormProblem) -> f64 {
    p.durations
        .windows(2)
        .map(|w| (w[0] / w[1]).max(w[1] / w[0]))
        .fold(1.0, f64::max)
}

/// Solves `p` (which must satisfy [`applies`]) by block Cholesky; one
/// [`Segment`](crate::trajectory::Segment) per duration, `degree + 1` coefficients per axis in ascending
/// powers of local time (those above 7 zero).
///
/// [`PathOutcome::Solved`], or [`PathOutcome::Declined`] with
/// [`Declined::WeakPivot`]: a Cholesky pivot fell below `1e-10` of its
/// diagonal entry (rounding at extreme duration ratios); the chain then
/// solves with [`super::natural_conditions`], which decides such problems
/// with pivoting. (It does not apply [`MAX_NEIGHBOUR_RATIO`]: the chain
/// declines larger ratios before calling it.)
///
/// Errors: as [`super::solve`]; a problem without a unique
/// solution (decided in closed form, as in [`super::natural_conditions`]) is an
/// [`InvalidInput`] naming `options.continuity_order`; `options.*` when
/// [`applies`] does not hold.
pub fn solve_with(ws: &mut Workspace, p: &ClosedFormProblem) -> Result<PathOutcome, InvalidInput> {
    super::validate(p, false)?;
    if !applies(p) {
        return Err(super::natural_conditions::outside(
            p,
            "the joint-derivative solve needs snap weight only, degree >= 7 and continuity 3..=6",
        ));
    }
    if super::natural_conditions::structurally_unique(p) == Some(false) {
        return Err(super::natural_conditions::not_unique(p));
    }
    let m = p.durations.len();
    let t = p.durations;
    let tau = |j: usize| -> f64 {
        if j == 0 {
            t[0]
        } else if j == m {
            t[m - 1]
        } else {
            t[j - 1].min(t[j])
        }
    };
    // Known (fixed) boundary unknowns, as Taylor coefficients in tau.
    let mut known = [[None::<[f64; 3]>; 3]; 2];
    for (side, (bc, j)) in [(&p.start, 0), (&p.goal, m)].into_iter().enumerate() {
        let tj = tau(j);
        for r in 0..3 {
            known[side][r] = bc[r].map(|v| {
                let f = tj.powi(r as i32 + 1) * INV_FACT[r + 1];
                [v[0] * f, v[1] * f, v[2] * f]
            });
        }
    }
    let all_known = |side: usize| known[side].iter().all(Option::is_some);
    // Joints with unknowns: lo..=hi (the ends only if a derivative is free).
    let lo = usize::from(all_known(0));
    let hi = if all_known(1) { m - 1 } else { m };

    ws.diag.clear();
    ws.diag.resize(m + 1, [[0.0; 3]; 3]);
    ws.off.clear();
    ws.off.resize(m + 1, [[0.0; 3]; 3]);
    ws.rhs.clear();
    ws.rhs.resize(m + 1, [[0.0; 3]; 3]);

    // Assembly, segment by segment.
    for i in 0..m {
        let ti = t[i];
        let e = 1.0 / (ti * ti * ti * ti * ti * ti * ti);
        let ra = ti / tau(i);
        let rb = ti / tau(i + 1);
        let s = [
            1.0,
            ra,
            ra * ra,
            ra * ra * ra,
            1.0,
            rb,
            rb * rb,
            rb * rb * rb,
        ];
        let (qa, qb) = (p.joints[i], p.joints[i + 1]);
        // Scaled Gram entry.
        let hs = |a: usize, b: usize| e * H[a][b] * s[a] * s[b];
        let edge = (i == 0 && known[0].iter().any(Option::is_some))
            || (i + 1 == m && known[1].iter().any(Option::is_some));
        if !edge {
            for r in 0..3 {
                for c in 0..3 {
                    ws.diag[i][r][c] += hs(1 + r, 1 + c);
                    ws.diag[i + 1][r][c] += hs(5 + r, 5 + c);
                    ws.off[i][r][c] = hs(1 + r, 5 + c);
                }
                let (ga0, ga4) = (hs(1 + r, 0), hs(1 + r, 4));
                let (gb0, gb4) = (hs(5 + r, 0), hs(5 + r, 4));
                for ax in 0..3 {
                    ws.rhs[i][r][ax] -= ga0 * qa[ax] + ga4 * qb[ax];
                    ws.rhs[i + 1][r][ax] -= gb0 * qa[ax] + gb4 * qb[ax];
                }
            }
            continue;
        }
        // Segments at an end with fixed derivatives: entry by entry.
        // Unknown `(joint, r)` -> Hermite index; `None` where known.
        let value = |j: usize, r: usize| -> Option<[f64; 3]> {
            if j == 0 {
                known[0][r]
            } else if j == m {
                known[1][r]
            } else {
                None
            }
        };
        let ends = [(i, 1usize), (i + 1, 5usize)];
        for &(ja, ba) in &ends {
            for r in 0..3 {
                if value(ja, r).is_some() {
                    continue;
                }
                let mut b = [0.0; 3];
                for ax in 0..3 {
                    b[ax] -= hs(ba + r, 0) * qa[ax] + hs(ba + r, 4) * qb[ax];
                }
                for &(jb, bb) in &ends {
                    for c in 0..3 {
                        let h = hs(ba + r, bb + c);
                        match value(jb, c) {
                            Some(v) => {
                                for ax in 0..3 {
                                    b[ax] -= h * v[ax];
                                }
                            }
                            None if jb == ja => ws.diag[ja][r][c] += h,
                            None if jb > ja => ws.off[ja][r][c] = h,
                            None => {}
                        }
                    }
                }
                for ax in 0..3 {
                    ws.rhs[ja][r][ax] += b[ax];
                }
            }
        }
    }
    // Known components of an included end joint: identity rows.
    for (side, j) in [(0usize, 0usize), (1, m)] {
        if all_known(side) {
            continue;
        }
        for r in 0..3 {
            if let Some(v) = known[side][r] {
                for c in 0..3 {
                    ws.diag[j][r][c] = 0.0;
                    ws.diag[j][c][r] = 0.0;
                }
                ws.diag[j][r][r] = 1.0;
                ws.rhs[j][r] = v;
            }
        }
    }

    // Block Cholesky, forward substitution on the way.
    for j in lo..=hi {
        let mut d = ws.diag[j];
        let mut b = ws.rhs[j];
        if j > lo {
            let l = ws.off[j - 1];
            let w = ws.rhs[j - 1];
            for r in 0..3 {
                for c in 0..=r {
                    d[r][c] -= l[r][0] * l[c][0] + l[r][1] * l[c][1] + l[r][2] * l[c][2];
                }
                for ax in 0..3 {
                    b[r][ax] -= l[r][0] * w[0][ax] + l[r][1] * w[1][ax] + l[r][2] * w[2][ax];
                }
            }
        }
        // d = L L' (lower), L's diagonal stored as its reciprocal.
        let orig = ws.diag[j];
        let mut f = [[0.0; 3]; 3];
        for c in 0..3 {
            let mut v = d[c][c];
            for k in 0..c {
                v -= f[c][k] * f[c][k];
            }
            if v.is_nan() || v <= PIVOT_TOL * orig[c][c].abs() {
                return Ok(PathOutcome::Declined(Declined::WeakPivot));
            }
            let inv = 1.0 / v.sqrt();
            f[c][c] = inv;
            for r in c + 1..3 {
                let mut x = d[r][c];
                for k in 0..c {
                    x -= f[r][k] * f[c][k];
                }
                f[r][c] = x * inv;
            }
        }
        // w_j = L^-1 b
        for r in 0..3 {
            for ax in 0..3 {
                let mut x = b[r][ax];
                for k in 0..r {
                    x -= f[r][k] * b[k][ax];
                }
                b[r][ax] = x * f[r][r];
            }
        }
        ws.diag[j] = f;
        ws.rhs[j] = b;
        if j < hi {
            // L[j+1][j] = A[j+1][j] L^-T: row s solves L x = A[j][j+1][.][s].
            let a = ws.off[j];
            let mut l = [[0.0; 3]; 3];
            for s in 0..3 {
                for r in 0..3 {
                    let mut x = a[r][s];
                    for k in 0..r {
                        x -= f[r][k] * l[s][k];
                    }
                    l[s][r] = x * f[r][r];
                }
            }
            ws.off[j] = l;
        }
    }
    // Back substitution: y_j = L^-T (w_j - L[j+1][j]' y_{j+1}).
    for j in (lo..=hi).rev() {
        let f = ws.diag[j];
        let mut b = ws.rhs[j];
        if j < hi {
            let l = ws.off[j];
            let y = ws.rhs[j + 1];
            for r in 0..3 {
                for ax in 0..3 {
                    b[r][ax] -= l[0][r] * y[0][ax] + l[1][r] * y[1][ax] + l[2][r] * y[2][ax];
                }
            }
        }
        for r in (0..3).rev() {
            for ax in 0..3 {
                let mut x = b[r][ax];
                for k in r + 1..3 {
                    x -= f[k][r] * b[k][ax];
                }
                b[r][ax] = x * f[r][r];
            }
        }
        ws.rhs[j] = b;
    }
    // Known end joints outside lo..=hi.
    for (side, j) in [(0usize, 0usize), (1, m)] {
        if all_known(side) {
            ws.rhs[j] = known[side].map(Option::unwrap_or_default);
        }
    }

    // Hermite data -> coefficients.
    let mut out = Vec::with_capacity(m);
    for i in 0..m {
        let ti = t[i];
        let ra = ti / tau(i);
        let rb = ti / tau(i + 1);
        let sa = [ra, ra * ra, ra * ra * ra];
        let sb = [rb, rb * rb, rb * rb * rb];
        let (ya, yb) = (&ws.rhs[i], &ws.rhs[i + 1]);
        let mut a = [[0.0; 8]; 3];
        for (ax, a) in a.iter_mut().enumerate() {
            let u = [
                p.joints[i][ax],
                ya[0][ax] * sa[0],
                ya[1][ax] * sa[1],
                ya[2][ax] * sa[2],
            ];
            let w = [
                p.joints[i + 1][ax],
                yb[0][ax] * sb[0],
                yb[1][ax] * sb[1],
                yb[2][ax] * sb[2],
            ];
            // w - C u, C[r][j] = binom(j, r)
            let d = [
                w[0] - (u[0] + u[1] + u[2] + u[3]),
                w[1] - (u[1] + 2.0 * u[2] + 3.0 * u[3]),
                w[2] - (u[2] + 3.0 * u[3]),
                w[3] - u[3],
            ];
            a[..4].copy_from_slice(&u);
            for r in 0..4 {
                a[4 + r] =
                    BINV[r][0] * d[0] + BINV[r][1] * d[1] + BINV[r][2] * d[2] + BINV[r][3] * d[3];
            }
        }
        out.push(super::natural_conditions::segment_from_normalised(
            i, ti, p.degree, &a,
        )?);
    }
    Ok(PathOutcome::Solved(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `H[4][4]` is the energy of the 1-D rest-to-rest segment over unit
    /// distance and time: 100800 (the issue's known answer).
    #[test]
    fn gram_known_answer_and_symmetry() {
        assert!((H[4][4] - 100800.0).abs() < 1e-8 * 100800.0, "{}", H[4][4]);
        assert!((H[0][0] - 100800.0).abs() < 1e-8 * 100800.0);
        for a in 0..8 {
            for b in 0..8 {
                let s = H[a][b].abs().max(1.0);
                assert!((H[a][b] - H[b][a]).abs() < 1e-12 * s, "{a} {b}");
            }
        }
        // A cubic has zero snap: its Hermite data is in the null space.
        // p(s) = 1 + 2 s - s^2 + 3 s^3: u = (1, 2, -1, 3), w = (5, 9, 8, 3).
        let h = [1.0, 2.0, -1.0, 3.0, 5.0, 9.0, 8.0, 3.0];
        for a in 0..8 {
            let v: f64 = (0..8).map(|b| H[a][b] * h[b]).sum();
            assert!(v.abs() < 1e-8, "row {a}: {v}");
        }
    }

    /// Extreme absolute durations (T^-7 overflowing or vanishing) are
    /// declined ([`Declined::WeakPivot`]) or refused, never a panic or a non-finite
    /// answer; `equality::solve` then answers from the natural-conditions path.
    #[test]
    fn extreme_durations_are_handed_back_or_refused() {
        let rest = Some([0.0; 3]);
        let joints = [[0.0; 3], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]];
        let mut ws = Workspace::default();
        for t in [1e-60, 1e-30, 1e30, 1e60, 1e150] {
            let durations = [t, 2.0 * t];
            let p = ClosedFormProblem {
                degree: 7,
                continuity: 3,
                durations: &durations,
                joints: &joints,
                start: [rest, None, rest],
                goal: [rest, rest, None],
                snap_weight: 1.0,
                velocity_weight: 0.0,
            };
            match solve_with(&mut ws, &p) {
                Ok(PathOutcome::Solved(segs)) => {
                    for s in &segs {
                        assert!(s.coeffs.iter().flatten().all(|c| c.is_finite()), "{t}");
                    }
                    // the joint positions hold
                    let end = segs[1].eval_local(2.0 * t)[0];
                    assert!(
                        (end - nalgebra::Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-9,
                        "{t}"
                    );
                }
                // within range the path must answer
                Ok(PathOutcome::Declined(_)) | Err(_) => {
                    assert!(!(1e-30..=1e30).contains(&t), "{t}")
                }
            }
            // the dispatching entry point never panics either
            let _ = super::super::solve(&p);
        }
    }

    /// Problems outside [`applies`] are refused naming the field.
    #[test]
    fn outside_the_path_names_the_field() {
        let rest = Some([0.0; 3]);
        let base = ClosedFormProblem {
            degree: 7,
            continuity: 3,
            durations: &[1.0],
            joints: &[[0.0; 3], [1.0, 0.0, 0.0]],
            start: [rest, rest, rest],
            goal: [rest, rest, rest],
            snap_weight: 1.0,
            velocity_weight: 0.0,
        };
        let mut ws = Workspace::default();
        for (p, field) in [
            (
                ClosedFormProblem {
                    velocity_weight: 0.5,
                    ..base
                },
                "options.velocity_weight",
            ),
            (ClosedFormProblem { degree: 6, ..base }, "options.degree"),
            (
                ClosedFormProblem {
                    continuity: 2,
                    ..base
                },
                "options.continuity_order",
            ),
        ] {
            assert!(!applies(&p));
            let e = solve_with(&mut ws, &p).unwrap_err();
            assert_eq!(e.field, field);
        }
        assert!(matches!(
            solve_with(&mut ws, &base).unwrap(),
            PathOutcome::Solved(_)
        ));
    }

    /// `BINV` inverts the binomial block.
    #[test]
    fn binomial_inverse() {
        for r in 0..4 {
            for c in 0..4 {
                let v: f64 = (0..4).map(|k| binom(4 + k, r) * BINV[k][c]).sum();
                let want = if r == c { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-12, "{r} {c}: {v}");
            }
        }
    }
}
