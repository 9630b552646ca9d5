//! Closed-form, O(M) solve of the snap-only, equality-only, fixed-time
//! minimum-snap problem from its optimality (natural) conditions: one square
//! banded linear system, solved by banded LU with partial pivoting.
//!
//! Principal items: [`applies`] (which problems this path solves),
//! [`solve`] / [`solve_with`] with a reusable [`Workspace`]. The problem is
//! [`ClosedFormProblem`] (see [`super`]); [`super::solve`] uses
//! this path whenever [`applies`] holds and the faster joint-derivative
//! path [`super::joint_derivatives`] does not take the problem (continuity 1 or 2,
//! neighbouring durations more than [`super::joint_derivatives::MAX_NEIGHBOUR_RATIO`]
//! apart, or a weak pivot there).
//!
//! # Optimality conditions
//!
//! Snap weight only (`velocity_weight == 0`), degree `n >= 7`, continuity
//! `k in 1..=6`. Let `p` minimise `J = sum_i int_0^T_i (p_i'''')^2 dt` over
//! piecewise smooth functions through the joints with derivatives `1..=k`
//! continuous and the given boundary derivatives. For an admissible
//! variation `h` (zero at every joint, derivatives `1..=k` continuous, zero
//! at fixed boundary derivatives), `dJ = 2 sum_i int p^(4) h^(4) dt`, and
//! four integrations by parts give
//!
//! ```text
//! int p^(4) h^(4) = int p^(8) h + [p^(4) h''' - p^(5) h'' + p^(6) h' - p^(7) h]
//! ```
//!
//! over every segment. Variations inside a segment give `p^(8) = 0`: the
//! optimum is **piecewise of degree 7** (so it is also the optimum of every
//! degree `n >= 7`, whose coefficients above 7 are zero). The bracket
//! vanishes for every admissible `h` exactly when (`h = 0` at the joints
//! removes the `p^(7)` term; `h^(m)`, `m = 1..=3`, multiplies `p^(7-m)`):
//!
//! - at the start and the goal: the position, each fixed derivative
//!   `m in 1..=3`, and for each **free** one the natural condition
//!   `p^(7-m) = 0` (4 conditions per end);
//! - at an interior joint, with `k' = min(k, 3)`: the position from both
//!   sides (2), derivatives `1..=k'` continuous (`k'`), the jumps of
//!   `p^(7-m)` zero for `m = 1..=k'` (`h^(m)` is continuous there: `k'`),
//!   and `p^(7-m) = 0` on both sides for `m = k'+1..=3` (`h^(m)` may jump:
//!   `2 (3 - k')`); `2 + 2k' + 2(3 - k') = 8` per joint.
//!
//! With 8 coefficients per segment that is a square `8M x 8M` system
//! (`4 + 8 (M - 1) + 4` rows). For `k >= 3` the conditions make the degree-7
//! optimum `C^6` at every joint (derivatives 1..3 by constraint, 4..6 by the
//! zero jumps), so it satisfies the `C^4..C^6` constraints too and is their
//! optimum: continuity 4, 5 and 6 give the same system as 3 (the tests
//! check `C^6` and equality with the dense KKT of continuity 3..6).
//!
//! The system has exactly one solution iff the problem has: its solutions
//! are the minimisers of the convex problem over degree-7 pieces, and two
//! minimisers differ by a zero-snap direction (a piecewise cubic meeting the
//! homogeneous conditions). A singular system (e.g. continuity 1 with many
//! segments: the slopes at interior joints are free; or all boundary
//! derivatives free on one segment) is an [`InvalidInput`] naming
//! `options.continuity_order`, decided in closed form for one segment and
//! for continuity 3 and above, and by the pivots at unit durations for C1
//! and C2 (see [`solve_with`]; that uniqueness does not depend on the
//! durations is proved for the closed-form cases and assumed for C1, C2).
//!
//! # Numerics
//!
//! Unknowns: per segment the coefficients in **normalised time**
//! `s = t / T_i`, `p_i = sum_j a_ij s^j` (`a_ij = c_ij T_i^j`), 8 per
//! segment, segment by segment. A derivative `r` at the end of a segment is
//! the Taylor row `sum_j binom(j, r) a_ij` (times `r! / T_i^r`), at its
//! start the single entry `a_ir`. A continuity (or zero-jump) row of order
//! `r` between segments of durations `T_a`, `T_b` is multiplied by
//! `tau^r / r!`, `tau = min(T_a, T_b)`, so each side's factor is
//! `(tau / T)^r <= 1`, and every row is then divided by its largest entry:
//! each row has max-norm 1 and each column an entry 1 (from its segment's
//! end position row), so the system is already row- and column-equilibrated
//! (Ruiz scaling was tried and changes nothing). Rows are ordered by
//! derivative within a joint, so the matrix has lower bandwidth [`KL`] = 4
//! and upper bandwidth [`KU`] = 5 for every continuity and boundary pattern
//! (checked by a debug assertion on every entry).
//!
//! Banded LU (own code, `lu_solve` and `resolve`, about 120 lines:
//! nalgebra, already a dependency, has no banded factorisation): row
//! interchanges among the `KL` rows below the diagonal, fill up to
//! `KL + KU` above it, `8M KL (KL + KU)` multiply-adds, the three axes as
//! three right-hand sides of the one factorisation. The pivot is chosen by
//! **scaled** partial pivoting (largest entry relative to the max-norm of
//! its current row). When neighbouring durations differ by more than 4x,
//! **one step of iterative refinement** follows (residual `b - A x` in f64
//! from a copy of the assembled band, correction solved with the same
//! factors: about `8M (KL + KU + 1)` more multiply-adds per axis, no second
//! factorisation).
//!
//! What each step bought, against the exact reference below, at the worst
//! case (durations `[1, 1e-3, 1, 1e3]`, free boundary derivatives):
//! plain partial pivoting: cost errors up to 4.6 relative, and an exactly
//! zero pivot for a regular system; scaled pivoting: cost 5.9e-10,
//! coefficients 1.0e-4, derivatives 6.2e-2 (7.4e-4 at ratios <= 1e2); one
//! refinement step: the table. (Ruiz equilibration was tried and changes
//! nothing: the rows and columns are already equilibrated.)
//!
//! Accuracy against an exact rational dense KKT solve (`tests/it/banded.rs`,
//! `natural_matches_exact_rational_kkt`: M = 1..=4, C1..C6, degrees 7 and 9,
//! three boundary patterns; worst seen), by the largest neighbouring ratio:
//!
//! | ratio | cost (rel.) | coefficients | derivatives 0..=6 at the joints |
//! |---|---|---|---|
//! | 1 | 6.5e-14 | 2.9e-14 | 1.8e-14 |
//! | 1e2 | 2.5e-15 | 4.9e-14 | 4.0e-14 |
//! | 1e3 | 3.3e-14 | 9.2e-13 | 1.1e-9 |
//!
//! (coefficients relative to the largest of their segment and axis,
//! derivatives relative to the size of their own terms.) On random
//! problems with M = 1..=20, degrees 7..=11, C1..C6 and neighbouring
//! ratios up to 756 the optimality conditions hold to 3.2e-14 relative
//! (`natural_conditions_hold_at_extreme_ratios`). Not measured: ratios
//! between 1 and 4 without refinement on the exact reference (the random
//! problems of the other tests in `tests/it/banded.rs` cover them against the
//! f64 dense KKT), and neighbouring ratios beyond 1e3 (accepted up to the
//! overall [`super::MAX_DURATION_RATIO`]).

// Index loops over small matrices read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::ClosedFormProblem;
use crate::error::InvalidInput;
use crate::trajectory::Segment;

/// Lower bandwidth of the assembled system (every pattern).
pub const KL: usize = 4;
/// Upper bandwidth of the assembled system (every pattern).
pub const KU: usize = 5;
/// Stored entries per row: columns `q - KL ..= q + KL + KU` (room for the
/// fill of partial pivoting).
const W: usize = 2 * KL + KU + 1;
/// A pivot below this (rows have max-norm 1) is treated as zero at unit
/// durations: the problem has no unique solution.
const SINGULAR_TOL: f64 = 1e-10;
/// A pivot below this at the given durations sends the uniqueness question
/// to the same structure at unit durations.
const WEAK_TOL: f64 = 1e-10;

/// Binomials `binom(j, r)` for `j, r <= 7`.
const BINOM: [[f64; 8]; 8] = {
    let mut b = [[0.0; 8]; 8];
    let mut j = 0;
    while j < 8 {
        b[j][0] = 1.0;
        let mut r = 1;
        while r <= j {
            b[j][r] = b[j - 1][r - 1] + if r < j { b[j - 1][r] } else { 0.0 };
            r += 1;
        }
        j += 1;
    }
    b
};

/// `1 / r!` for `r <= 7`.
const INV_FACT: [f64; 8] = [
    1.0,
    1.0,
    0.5,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
];

/// Whether this path solves `p`: snap weight only, degree >= 7, continuity
/// 1..=6 (any durations, within the validation limits of
/// [`super`]).
pub fn applies(p: &ClosedFormProblem) -> bool {
    p.velocity_weight == 0.0
        && p.snap_weight > 0.0
        && p.degree >= 7
        && (1..=6).contains(&p.continuity)
}

/// Reusable buffers for [`solve_with`] (grow to the largest problem seen).
#[derive(Default, Clone)]
pub struct Workspace {
    /// Band rows, `W` entries each.
    band: Vec<f64>,
    /// Right-hand sides (x, y, z), overwritten by the solution.
    rhs: Vec<[f64; 3]>,
    /// Row interchanges of the factorisation.
    perm: Vec<usize>,
    /// The assembled band and right-hand sides, kept for refinement.
    orig: Vec<f64>,
    /// (see `orig`)
    b0: Vec<[f64; 3]>,
    /// Residual / correction of a refinement step.
    d: Vec<[f64; 3]>,
}

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workspace")
            .field("rows", &self.rhs.len())
            .finish_non_exhaustive()
    }
}

/// Solves `p` by the natural conditions; one [`Segment`] per duration with
/// `degree + 1` coefficients per axis (those above 7 are zero).
///
/// Errors: as [`super::solve`] (except that neighbouring durations
/// may differ by any factor within [`super::MAX_DURATION_RATIO`]),
/// and `options.velocity_weight` / `options.degree` /
/// `options.continuity_order` when [`applies`] does not hold.
pub fn solve(p: &ClosedFormProblem) -> Result<Vec<Segment>, InvalidInput> {
    super::with_workspace(|ws| solve_with(&mut ws.natural, p))
}

/// As [`solve`], reusing the buffers of `ws`.
///
/// Uniqueness: decided in closed form for one segment and for continuity 3
/// and above (`structurally_unique`: no unique solution is an [`InvalidInput`]
/// naming `options.continuity_order`, and small pivots are then only the
/// grading of very different durations). Otherwise (C1, C2 with two or more
/// segments) a pivot below `1e-10` (rows have max-norm 1) at the given
/// durations re-factorises the same structure at unit durations, and a
/// pivot below `1e-10` there is that error; if not, the original
/// factorisation is used.
pub fn solve_with(ws: &mut Workspace, p: &ClosedFormProblem) -> Result<Vec<Segment>, InvalidInput> {
    super::validate(p, false)?;
    if !applies(p) {
        return Err(outside(
            p,
            "the natural-conditions solve needs snap weight only, degree >= 7 and continuity 1..=6",
        ));
    }
    let structural = structurally_unique(p);
    if structural == Some(false) {
        return Err(not_unique(p));
    }
    let min_pivot = factor_solve(ws, p);
    if min_pivot.is_nan() || min_pivot < WEAK_TOL {
        if structural.is_none() {
            let ones = vec![1.0; p.durations.len()];
            let unit = ClosedFormProblem {
                durations: &ones,
                ..*p
            };
            let unit_pivot = factor_solve(&mut Workspace::default(), &unit);
            if unit_pivot.is_nan() || unit_pivot < SINGULAR_TOL {
                return Err(not_unique(p));
            }
        }
        if min_pivot.is_nan() || min_pivot <= 0.0 {
            // An exact zero pivot at these durations although the structure
            // is regular: refuse rather than divide by zero.
            return Err(InvalidInput::new(
                "segment_durations_s",
                "durations span too wide a range for the natural-conditions solve",
            ));
        }
    }
    let mut out = Vec::with_capacity(p.durations.len());
    for (i, &t) in p.durations.iter().enumerate() {
        let a: [[f64; 8]; 3] =
            std::array::from_fn(|ax| std::array::from_fn(|j| ws.rhs[8 * i + j][ax]));
        out.push(segment_from_normalised(i, t, p.degree, &a)?);
    }
    Ok(out)
}

/// Segment `i` of duration `t` (s) from its degree-7 coefficients in
/// normalised time `s = t / T` (`a[axis][j]`, i.e. `c_j T^j`): physical
/// coefficients `a_j / T^j`, padded with zeros to `degree + 1`. A
/// non-finite coefficient (durations too far apart) is an
/// [`InvalidInput`] naming `segment_durations_s[i]`.
pub(super) fn segment_from_normalised(
    i: usize,
    t: f64,
    degree: usize,
    a: &[[f64; 8]; 3],
) -> Result<Segment, InvalidInput> {
    let inv_t = 1.0 / t;
    let mut coeffs: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::with_capacity(degree + 1));
    for (c, a) in coeffs.iter_mut().zip(a) {
        let mut scale = 1.0;
        for &x in a {
            c.push(x * scale);
            scale *= inv_t;
        }
        c.resize(degree + 1, 0.0);
        if c.iter().any(|v| !v.is_finite()) {
            return Err(InvalidInput::new(
                format!("segment_durations_s[{i}]"),
                "durations span too wide a range for a finite solution",
            ));
        }
    }
    Ok(Segment::new(t, coeffs))
}

/// The refusal of a snap-only path for a problem outside it, naming the
/// first field that puts it there (velocity weight, degree, continuity).
pub(super) fn outside(p: &ClosedFormProblem, why: &str) -> InvalidInput {
    let field = if p.velocity_weight != 0.0 {
        "options.velocity_weight"
    } else if p.degree < 7 {
        "options.degree"
    } else {
        "options.continuity_order"
    };
    InvalidInput::new(field, why)
}

/// Uniqueness decided in closed form where it can be: `Some(unique)` for
/// one segment (any continuity) and for continuity >= 3 (any `M`), `None`
/// otherwise (continuity 1, 2 with two or more segments: decided
/// numerically at unit durations).
///
/// Two optima differ by a zero-snap direction `h`: a piecewise cubic,
/// zero at every joint, with derivatives `1..=k` continuous and the fixed
/// boundary derivatives zero. For `k >= 3` the cubics of neighbouring
/// segments agree in value and derivatives 1..3, so `h` is one cubic with
/// `M + 1` distinct roots: zero for `M >= 3`; for `M = 2`,
/// `h = c (t - t0)(t - t1)(t - t2)`, whose first, second and third
/// derivatives are all non-zero at both ends, so any fixed boundary
/// derivative forces `c = 0`. For `M = 1`, `h = s (s - 1)(a s + b)` in
/// normalised time, and the fixed derivatives are the rows (in `(a, b)`)
/// start v `(0, -1)`, a `(-1, 1)`, j `(1, 0)`, goal v `(1, 1)`, a `(2, 1)`,
/// j `(1, 0)` (up to positive factors, independent of `T`): unique iff two
/// of them are independent.
pub(super) fn structurally_unique(p: &ClosedFormProblem) -> Option<bool> {
    let m = p.durations.len();
    if m == 1 {
        const START: [[f64; 2]; 3] = [[0.0, -1.0], [-1.0, 1.0], [1.0, 0.0]];
        const GOAL: [[f64; 2]; 3] = [[1.0, 1.0], [2.0, 1.0], [1.0, 0.0]];
        let mut rows = [[0.0; 2]; 6];
        let mut len = 0;
        for d in 0..3 {
            if p.start[d].is_some() {
                rows[len] = START[d];
                len += 1;
            }
            if p.goal[d].is_some() {
                rows[len] = GOAL[d];
                len += 1;
            }
        }
        let rank2 = (0..len).any(|i| {
            (i + 1..len).any(|j| rows[i][0] * rows[j][1] - rows[i][1] * rows[j][0] != 0.0)
        });
        return Some(rank2);
    }
    if p.continuity >= 3 {
        let any_fixed = p.start.iter().chain(&p.goal).any(Option::is_some);
        return Some(m >= 3 || any_fixed);
    }
    None
}

pub(super) fn not_unique(p: &ClosedFormProblem) -> InvalidInput {
    InvalidInput::new(
        "options.continuity_order",
        format!(
            "degree {} with continuity {} and these boundary conditions leave the trajectory \
             undetermined (a zero-snap piecewise cubic can be added); fix boundary derivatives, \
             add a velocity weight or raise the continuity order",
            p.degree, p.continuity
        ),
    )
}

/// Assembles the natural system of `p` into `ws`, factorises it and solves
/// for the three axes (solution in `ws.rhs`, normalised coefficients).
/// Returns the smallest pivot magnitude.
fn factor_solve(ws: &mut Workspace, p: &ClosedFormProblem) -> f64 {
    assemble(ws, p);
    let refine = p
        .durations
        .windows(2)
        .any(|w| w[0] > REFINE_RATIO * w[1] || w[1] > REFINE_RATIO * w[0]);
    if refine {
        ws.orig.clone_from(&ws.band);
        ws.b0.clone_from(&ws.rhs);
    }
    let piv = lu_solve(&mut ws.band, &mut ws.rhs, &mut ws.perm);
    if refine && piv > 0.0 {
        for _ in 0..REFINE_STEPS {
            ws.d.resize(ws.rhs.len(), [0.0; 3]);
            residual(&ws.orig, &ws.b0, &ws.rhs, &mut ws.d);
            resolve(&ws.band, &ws.perm, &mut ws.d);
            for (x, d) in ws.rhs.iter_mut().zip(&ws.d) {
                for ax in 0..3 {
                    x[ax] += d[ax];
                }
            }
        }
    }
    piv
}

/// Neighbouring durations further apart than this get iterative refinement.
const REFINE_RATIO: f64 = 4.0;
/// Refinement steps (residual in f64, solve with the same factors).
const REFINE_STEPS: usize = 1;
/// Writes one row: `entries` as (column, value), scaled to max-norm 1.
#[inline]
fn put_row(band: &mut [f64], rhs: &mut [[f64; 3]], q: usize, cols: &[(usize, f64)], b: [f64; 3]) {
    let mut big = 0.0f64;
    for &(_, v) in cols {
        big = big.max(v.abs());
    }
    let s = 1.0 / big;
    let row = &mut band[q * W..(q + 1) * W];
    for &(c, v) in cols {
        debug_assert!(
            c + KL >= q && c <= q + KU,
            "row {q} col {c} outside the band"
        );
        row[c + KL - q] = v * s;
    }
    rhs[q] = [b[0] * s, b[1] * s, b[2] * s];
}

/// A Taylor row at `s = 1`: `sum_{j >= r} f binom(j, r) a_j` for segment
/// columns starting at `c0`.
#[inline]
fn end_row(buf: &mut [(usize, f64); 9], c0: usize, r: usize, f: f64) -> usize {
    let mut len = 0;
    for j in r..8 {
        buf[len] = (c0 + j, f * BINOM[j][r]);
        len += 1;
    }
    len
}

fn assemble(ws: &mut Workspace, p: &ClosedFormProblem) {
    let big_m = p.durations.len();
    let nrow = 8 * big_m;
    ws.band.clear();
    ws.band.resize(nrow * W, 0.0);
    ws.rhs.clear();
    ws.rhs.resize(nrow, [0.0; 3]);
    let band = &mut ws.band[..];
    let rhs = &mut ws.rhs[..];
    let kk = p.continuity.min(3);
    let mut buf = [(0usize, 0.0f64); 9];

    // Start rows 0..3 (segment 0), sorted by their column: position (0),
    // fixed derivative m (column m) or natural p^(7-m) = 0 (column 7 - m).
    {
        let t0 = p.durations[0];
        let mut rows: [(usize, [f64; 3]); 4] = [
            (0, p.joints[0]),
            (0, [0.0; 3]),
            (0, [0.0; 3]),
            (0, [0.0; 3]),
        ];
        for m in 1..=3 {
            rows[m] = match p.start[m - 1] {
                Some(v) => {
                    let f = t0.powi(m as i32) * INV_FACT[m];
                    (m, [v[0] * f, v[1] * f, v[2] * f])
                }
                None => (7 - m, [0.0; 3]),
            };
        }
        rows.sort_unstable_by_key(|r| r.0);
        for (q, &(c, b)) in rows.iter().enumerate() {
            put_row(band, rhs, q, &[(c, 1.0)], b);
        }
    }

    // Interior joints.
    for i in 1..big_m {
        let (ta, tb) = (p.durations[i - 1], p.durations[i]);
        let tau = ta.min(tb);
        let (ra, rb) = (tau / ta, tau / tb);
        let (ca, cb) = (8 * (i - 1), 8 * i);
        let q = p.joints[i];
        let mut row = 8 * i - 4;
        // position, left
        let len = end_row(&mut buf, ca, 0, 1.0);
        put_row(band, rhs, row, &buf[..len], q);
        row += 1;
        let (mut fa, mut fb) = (1.0, 1.0);
        for r in 1..=6 {
            fa *= ra;
            fb *= rb;
            if r <= kk || r >= 7 - kk {
                // continuity of derivative r (r <= k') or zero jump of
                // p^(r) (r = 7 - m, m <= k')
                let len = end_row(&mut buf, ca, r, fa);
                buf[len] = (cb + r, -fb);
                put_row(band, rhs, row, &buf[..len + 1], [0.0; 3]);
                row += 1;
            } else if r >= 4 {
                // p^(r) = 0 on both sides (r = 7 - m, m > k')
                let len = end_row(&mut buf, ca, r, 1.0);
                put_row(band, rhs, row, &buf[..len], [0.0; 3]);
                put_row(band, rhs, row + 1, &[(cb + r, 1.0)], [0.0; 3]);
                row += 2;
            }
        }
        // position, right
        put_row(band, rhs, row, &[(cb, 1.0)], q);
        debug_assert_eq!(row, 8 * i + 3);
    }

    // Goal rows (last segment), sorted by their first column.
    {
        let tl = p.durations[big_m - 1];
        let c0 = 8 * (big_m - 1);
        let mut rows: [(usize, [f64; 3]); 4] = [
            (0, p.joints[big_m]),
            (0, [0.0; 3]),
            (0, [0.0; 3]),
            (0, [0.0; 3]),
        ];
        for m in 1..=3 {
            rows[m] = match p.goal[m - 1] {
                Some(v) => {
                    let f = tl.powi(m as i32) * INV_FACT[m];
                    (m, [v[0] * f, v[1] * f, v[2] * f])
                }
                None => (7 - m, [0.0; 3]),
            };
        }
        rows.sort_unstable_by_key(|r| r.0);
        for (t, &(r, b)) in rows.iter().enumerate() {
            let len = end_row(&mut buf, c0, r, 1.0);
            put_row(band, rhs, nrow - 4 + t, &buf[..len], b);
        }
    }
}

/// In-place banded LU with partial pivoting (row interchanges among the
/// `KL` rows below the diagonal) of the `n x n` band in `band` (row `q`
/// holds columns `q - KL ..= q + KL + KU`), applied to the right-hand sides
/// as it goes, then back substitution; returns the smallest pivot
/// magnitude (0 for an exactly singular system, whose solution is then
/// not meaningful).
fn lu_solve(band: &mut [f64], rhs: &mut [[f64; 3]], perm: &mut Vec<usize>) -> f64 {
    let n = rhs.len();
    perm.clear();
    perm.resize(n, 0);
    let mut min_pivot = f64::INFINITY;
    // Max-norms of the remaining parts (columns >= c) of the candidate
    // rows c..=c+KL, by row index mod 8: 1 for a row not yet updated (rows
    // are assembled with max-norm 1), else the largest entry its last
    // update left (its entries right of that update's columns are zero),
    // so they equal the norms recomputed from the band.
    let mut norm = [1.0f64; 8];
    for c in 0..n {
        let last = (c + KL).min(n - 1);
        norm[(c + KL) & 7] = 1.0;
        // pivot search in column c
        // scaled partial pivoting: the largest entry relative to the
        // max-norm of its (remaining) row; a single non-zero candidate is
        // taken without computing norms
        let mut piv_row = c;
        let mut piv = band[c * W + KL];
        let mut nonzero = 0;
        for r in c..=last {
            let v = band[r * W + c + KL - r];
            if v != 0.0 {
                nonzero += 1;
                piv_row = r;
                piv = v;
            }
        }
        if nonzero > 1 {
            // best |v| / norm so far as the pair (|v|, norm): compared by
            // cross-multiplication, no division
            let (mut best_v, mut best_n) = (0.0f64, 1.0f64);
            for r in c..=last {
                let v = band[r * W + c + KL - r];
                if v == 0.0 {
                    continue;
                }
                let big = norm[r & 7];
                if v.abs() * best_n > best_v * big {
                    (best_v, best_n) = (v.abs(), big);
                    piv = v;
                    piv_row = r;
                }
            }
        }
        min_pivot = min_pivot.min(piv.abs());
        perm[c] = piv_row;
        if piv == 0.0 {
            continue;
        }
        if piv_row != c {
            // swap columns c ..= c + KL + KU of rows c and piv_row
            let (lo, hi) = band.split_at_mut(piv_row * W);
            let a = &mut lo[c * W + KL..c * W + W];
            let off = c + KL - piv_row;
            let b = &mut hi[off..off + KL + KU + 1];
            a.swap_with_slice(b);
            rhs.swap(c, piv_row);
            norm.swap(c & 7, piv_row & 7);
        }
        let inv = 1.0 / piv;
        let bc = rhs[c];
        for r in c + 1..=last {
            let idx = r * W + c + KL - r;
            let l = band[idx] * inv;
            if l == 0.0 {
                continue;
            }
            // (the multiplier stays below the diagonal for `resolve`)
            band[idx] = l;
            let (lo, hi) = band.split_at_mut(r * W);
            let prow: &[f64; KL + KU] = lo[c * W + KL + 1..c * W + W]
                .try_into()
                .expect("band row width");
            let off = c + KL - r + 1;
            let trow: &mut [f64; KL + KU] = (&mut hi[off..off + KL + KU])
                .try_into()
                .expect("band row width");
            let mut big = 0.0f64;
            for t in 0..KL + KU {
                let x = trow[t] - l * prow[t];
                trow[t] = x;
                big = big.max(x.abs());
            }
            norm[r & 7] = big;
            for ax in 0..3 {
                rhs[r][ax] -= l * bc[ax];
            }
        }
    }
    if min_pivot.is_nan() || min_pivot <= 0.0 {
        return 0.0;
    }
    back_substitute(band, rhs);
    min_pivot
}

/// Back substitution with the `U` of [`lu_solve`], in place.
fn back_substitute(band: &[f64], rhs: &mut [[f64; 3]]) {
    let n = rhs.len();
    // x_c: x_c = (b_c - sum_{j=1..=KL+KU} U[c][c+j] x_{c+j}) / U[c][c]
    for c in (0..n).rev() {
        let row = &band[c * W + KL..c * W + W];
        let mut acc = rhs[c];
        let top = (KL + KU).min(n - 1 - c);
        for j in 1..=top {
            let u = row[j];
            let x = rhs[c + j];
            for ax in 0..3 {
                acc[ax] -= u * x[ax];
            }
        }
        let inv = 1.0 / row[0];
        rhs[c] = [acc[0] * inv, acc[1] * inv, acc[2] * inv];
    }
}

/// Solves with the factors [`lu_solve`] left in `band` and `perm` (the
/// row interchanges and multipliers in the order they were made).
fn resolve(band: &[f64], perm: &[usize], rhs: &mut [[f64; 3]]) {
    let n = rhs.len();
    for c in 0..n {
        if perm[c] != c {
            rhs.swap(c, perm[c]);
        }
        let bc = rhs[c];
        for r in c + 1..=(c + KL).min(n - 1) {
            let l = band[r * W + c + KL - r];
            if l != 0.0 {
                for ax in 0..3 {
                    rhs[r][ax] -= l * bc[ax];
                }
            }
        }
    }
    back_substitute(band, rhs);
}

/// `b - A x` for the band `a` (as assembled) into `out`.
fn residual(a: &[f64], b: &[[f64; 3]], x: &[[f64; 3]], out: &mut [[f64; 3]]) {
    let n = x.len();
    for q in 0..n {
        let mut acc = b[q];
        let lo = q.saturating_sub(KL);
        let hi = (q + KU).min(n - 1);
        for c in lo..=hi {
            let v = a[q * W + c + KL - q];
            if v != 0.0 {
                for ax in 0..3 {
                    acc[ax] -= v * x[c][ax];
                }
            }
        }
        out[q] = acc;
    }
}
