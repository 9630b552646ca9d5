//! The Riccati-style recursion of the equality family: the path for the
//! problems the snap-only closed forms do not take (a positive velocity
//! weight, degree below 7, continuity 0 or 7 and above; see the chain in
//! [`super`]).
//!
//! Principal items: [`solve`] (one-shot), [`solve_with`] with a reusable
//! [`Workspace`], and [`MAX_NEIGHBOUR_RATIO`] (its refusal). The problem
//! is [`ClosedFormProblem`].
//!
//! # Method (the recursion)
//!
//! A backward Riccati-style dynamic programme over the joints, i.e. a
//! structured elimination of the block-banded KKT system. The state at joint
//! `i` is its derivatives `1..=k` (the position is fixed data); the decision
//! of segment `i` is the rest of its `n` coefficients `a_1..a_n`. Each stage
//! is a small equality-constrained quadratic programme (dimension `<= n`),
//! solved by Gauss-Jordan elimination with complete pivoting on the
//! constraints and a Cholesky factorisation of the reduced Hessian.
//! Constraints a stage cannot absorb (e.g. a degree-6, C3 segment ending at
//! rest has 3 free coefficients for 4 end conditions) are propagated to the
//! previous joint, as in constrained LQR. Cost: O(M n^3) flops, one pass
//! back, one forward, no allocation inside the loops.
//!
//! Stage variables (two bases, same problem): the *monomial* decisions are
//! the coefficients `a_{k+1}..a_n`; the *Hermite/bubble* decisions (see
//! `decision_basis`) are the end position and end Taylor coefficients with
//! the start state fixed, snap-orthogonal to the bubbles
//! `s^(k+1) (1-s)^(k+1) s^j` (the directions that move neither the end
//! position nor the next joint state), which come last, snap-orthonormal.
//! In the Hermite variables the next joint's value function adds to the
//! end-state block only and the bubbles stay unit-scaled, so the stage
//! Hessian is graded rather than mixed. Measured with the optimality
//! conditions (below), it is 10-1000x more accurate from C3 up, the
//! monomials slightly more for C0-C2; each continuity uses the better one
//! first and the other where the first finds a singular reduced Hessian. A
//! weak pivot (a diagonal below 1e-9 of the stage's largest, or a pivot
//! below 1e-9 of its diagonal) can be rounding noise on a zero-snap
//! direction, which the Hermite variables do not keep exactly zero; then
//! uniqueness is decided on the same structure at unit durations with the
//! monomials (uniqueness does not depend on the durations).
//!
//! Numerical scaling: each segment uses normalised time `s = t / T_i` (its
//! coefficients are `a_j = c_j T_i^j`), the joint state at joint `i` is its
//! Taylor coefficients in the time scale `tau_i = min(T_{i-1}, T_i)`
//! (`T_0` and `T_{M-1}` at the ends), and the cost is normalised by the
//! geometric-mean duration.
//!
//! # Supported combinations
//!
//! Degree `1..=`[`MAX_DEGREE`] and any continuity `k < degree`, as long as
//! the problem has exactly one solution; on the recursion's path (not
//! snap-only with degree >= 7 and C1..C6) also neighbouring durations
//! differing by at most [`MAX_NEIGHBOUR_RATIO`] (100x):
//! - there a larger neighbouring ratio is an [`InvalidInput`] naming the later
//!   `segment_durations_s[i]`: beyond it both recursions were seen to
//!   return wrong optima (at 300x and 1000x: costs up to 16x too high,
//!   infeasible output for degree 6 with C4) and the closed form cannot
//!   certify its own answer; the planner then uses its dense or sparse
//!   solve;
//! - too few coefficients for the boundary conditions (e.g. degree 5 with
//!   C4 and rest-with-jerk at both ends of one segment) is an
//!   [`InvalidInput`] naming `options.degree`;
//! - a family of equally good solutions (e.g. continuity 0 or free boundary
//!   derivatives leaving a zero-snap cubic undetermined, with no velocity
//!   weight) is an [`InvalidInput`] naming `options.continuity_order`;
//! - so is a problem both recursions find too ill-conditioned (a reduced
//!   Hessian pivot below 1e-12 of its diagonal): seen for continuity of
//!   degree - 2 or more with mostly free boundary derivatives, and for
//!   degrees 10 and 11 with C4 at 100x. Degrees 5..=11 with C2..C4 at 30x
//!   and 100x otherwise solve (they were refused before the Hermite
//!   variables for degrees 10-11 at 30x and degree 8 at 100x).
//!
//! Accuracy of the recursion (tests, measured before the natural path took
//! over snap-only degree >= 7; it now serves velocity weights and degrees
//! below 7, which the random and structural tests still cover): against a
//! dense KKT solve, cost within 1e-8 relative
//! for durations within a factor 4, 1e-10 (worst seen) for neighbouring
//! ratios up to 30, 3.8e-4 at 100x (degree 7, C4; 1e-4 for C3); positions,
//! continuity and boundary values within 1e-7 of the size of the
//! derivative (1e-6 at 100x). Against the optimality conditions (an
//! independent reference: for snap only, degree >= 7 and C1..C6 the
//! optimum is piecewise degree 7 with `p^(7-d)` continuous at the joints
//! for `d <= k`, zero on both sides for `k < d <= 3`, and zero at a free
//! boundary derivative `d`; the dense solve meets them to 4e-8), relative
//! to the size of the derivative: C3 and up within 3e-4 at durations within
//! 10^+-0.9 and C3 within 5e-3 at 100x; **C4 at 100x and C1-C2 are worse**
//! (up to 1 in the 6th derivative at degree 7, C4, 100x, while the cost is
//! within 4e-4): the cost is insensitive to those errors, the high
//! derivatives are not.
//!
//! Degrees 5..=11 with every continuity below the degree and every boundary
//! pattern are covered by the tests (those that are well posed solve, bar
//! the ill-conditioned ones above; the others return the errors above).
//!
//! # Example
//!
//! ```
//! use fwav::planner::equality::{riccati, ClosedFormProblem};
//! // 1-D rest to rest over 2 m in 1.5 s, degree 6 (below the snap-only
//! // closed forms' degree 7), with a velocity weight.
//! let rest = Some([0.0; 3]);
//! let p = ClosedFormProblem {
//!     degree: 6,
//!     continuity: 2,
//!     durations: &[1.5],
//!     joints: &[[0.0; 3], [2.0, 0.0, 0.0]],
//!     start: [rest, rest, None],
//!     goal: [rest, rest, None],
//!     snap_weight: 1.0,
//!     velocity_weight: 0.1,
//! };
//! let segs = riccati::solve(&p).unwrap();
//! assert_eq!(segs.len(), 1);
//! assert!((segs[0].eval_local(1.5)[0] - nalgebra::Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-9);
//! ```

// Index loops over small matrices read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::{ClosedFormProblem, MAX_DEGREE, validate};
use crate::error::InvalidInput;
use crate::trajectory::Segment;

/// Largest accepted ratio of neighbouring segment durations on the
/// recursion's path: beyond it the recursion (in either basis) was seen to
/// return wrong optima (degrees 5 to 11 at 300x and 1000x, against a dense
/// KKT solve and the optimality conditions), so it refuses; callers fall
/// back to a dense solve. The natural-conditions path
/// ([`super::natural_conditions`]) does not apply it.
pub const MAX_NEIGHBOUR_RATIO: f64 = 100.0;

/// Capacity of the per-stage scratch matrices (coefficients per segment).
const CAP: usize = MAX_DEGREE + 1;
/// Capacity of the per-stage constraint rows (position, propagated, boundary).
const RCAP: usize = CAP + 8;
/// Relative pivot threshold for the constraint elimination (rows normalised
/// to unit max-norm).
const CONSTRAINT_TOL: f64 = 1e-10;
/// Relative pivot threshold for the reduced-Hessian Cholesky.
const HESSIAN_TOL: f64 = 1e-12;
/// A reduced-Hessian diagonal below this fraction of the stage's largest,
/// or a pivot below this fraction of its diagonal, is weak: the solve then
/// checks uniqueness on the same structure at unit durations.
const WEAK_TOL: f64 = 1e-9;

/// Reusable buffers for [`solve_with`] (grow to the largest problem seen).
#[derive(Default, Clone)]
pub struct Workspace {
    /// Per-stage affine decision laws `D z + d`, packed.
    laws: Vec<f64>,
    /// Fixed-size scratch, created on first use.
    scratch: Option<Box<Scratch>>,
}

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workspace")
            .field("laws_len", &self.laws.len())
            .finish_non_exhaustive()
    }
}

/// Everything of fixed size a solve needs.
#[derive(Clone)]
struct Scratch {
    st: StageScratch,
    vf: ValueFn,
    geo: StageGeometry,
    tabs: Tables,
}

/// The Riccati-style recursion only (the path of [`super::solve_with`] where
/// [`super::natural_conditions::applies`] does not hold), for any supported
/// combination, with the [`MAX_NEIGHBOUR_RATIO`] refusal.
pub fn solve(p: &ClosedFormProblem) -> Result<Vec<Segment>, InvalidInput> {
    solve_with(&mut Workspace::default(), p)
}

/// As [`solve`], reusing the buffers of `ws`.
pub fn solve_with(ws: &mut Workspace, p: &ClosedFormProblem) -> Result<Vec<Segment>, InvalidInput> {
    validate(p, true)?;
    // Monomorphise on the degree so the small loops have constant bounds.
    match p.degree {
        1 => solve_dispatch::<1>(ws, p),
        2 => solve_dispatch::<2>(ws, p),
        3 => solve_dispatch::<3>(ws, p),
        4 => solve_dispatch::<4>(ws, p),
        5 => solve_dispatch::<5>(ws, p),
        6 => solve_dispatch::<6>(ws, p),
        7 => solve_dispatch::<7>(ws, p),
        8 => solve_dispatch::<8>(ws, p),
        9 => solve_dispatch::<9>(ws, p),
        10 => solve_dispatch::<10>(ws, p),
        11 => solve_dispatch::<11>(ws, p),
        12 => solve_dispatch::<12>(ws, p),
        13 => solve_dispatch::<13>(ws, p),
        14 => solve_dispatch::<14>(ws, p),
        _ => solve_dispatch::<15>(ws, p),
    }
}

/// One recursion (Hermite/bubble stage variables for continuity >= 3,
/// monomials below); where it finds a (numerically) singular reduced
/// Hessian, the other decides. If the other does not solve either (a
/// singular reduced Hessian or an error), the first one's finding is the
/// error (`options.continuity_order`).
fn solve_dispatch<const N: usize>(
    ws: &mut Workspace,
    p: &ClosedFormProblem,
) -> Result<Vec<Segment>, InvalidInput> {
    // Which goes first: measured by the optimality conditions (tests/it/banded.rs,
    // `optimality_conditions_hold`): the Hermite variables are 10-1000x more
    // accurate for continuity >= 3, the monomials somewhat more for <= 2.
    let monomial_first = p.continuity <= 2;
    let segment = match solve_impl::<N>(ws, p, monomial_first)? {
        Recursion::Solved(segs) => return Ok(segs),
        Recursion::SingularReducedHessian { segment } => segment,
    };
    match solve_impl::<N>(ws, p, !monomial_first) {
        Ok(Recursion::Solved(segs)) => Ok(segs),
        Ok(Recursion::SingularReducedHessian { .. }) | Err(_) => {
            Err(StageError::NotUnique.into_input(segment, p))
        }
    }
}

/// What one run of the recursion (one stage basis) did: solved, or
/// declined at a stage without a (numerically) regular reduced Hessian
/// (the other basis then decides, see [`solve_dispatch`]).
enum Recursion {
    Solved(Vec<Segment>),
    SingularReducedHessian {
        /// The stage (segment) where it was found.
        segment: usize,
    },
}

/// `monomial`: monomial stage variables, weak pivots accepted (the
/// fallback, and at unit durations the uniqueness check); otherwise the
/// Hermite/bubble stage variables of [`decision_basis`]. A stage without a
/// (numerically) regular reduced Hessian declines
/// ([`Recursion::SingularReducedHessian`]); the other stage failures are
/// errors.
fn solve_impl<const N: usize>(
    ws: &mut Workspace,
    p: &ClosedFormProblem,
    monomial: bool,
) -> Result<Recursion, InvalidInput> {
    let n = N;
    debug_assert_eq!(n, p.degree);
    let k = p.continuity;
    let big_m = p.durations.len();
    let m = n - k;
    let scratch = ws.scratch.get_or_insert_with(|| {
        Box::new(Scratch {
            st: StageScratch::new(),
            vf: ValueFn::zero(),
            geo: StageGeometry::new(),
            tabs: Tables::new(0, 0, false),
        })
    });
    let Scratch { st, vf, geo, tabs } = &mut **scratch;
    let hermite = !monomial;
    if tabs.degree != n || tabs.continuity != k || tabs.hermite != hermite {
        *tabs = Tables::new(n, k, hermite);
    }
    let tabs = &*tabs;
    vf.r = 0;
    for row in vf.pm.iter_mut().take(k) {
        row[..k].fill(0.0);
    }
    for v in vf.pv.iter_mut().take(k) {
        *v = [0.0; 3];
    }

    // Cost normalisation: geometric-mean duration.
    let t_ref = (p.durations.iter().map(|t| t.ln()).sum::<f64>() / big_m as f64).exp();
    let s_norm = p.snap_weight + p.velocity_weight * t_ref.powi(6);
    let ws_n = p.snap_weight / s_norm;
    let wv_n = p.velocity_weight * t_ref.powi(6) / s_norm;

    let tau = |j: usize| -> f64 {
        if j == 0 {
            p.durations[0]
        } else if j == big_m {
            p.durations[big_m - 1]
        } else {
            p.durations[j - 1].min(p.durations[j])
        }
    };

    // Packed storage: stage 0 holds n x 3 (no parameters); stage i >= 1
    // holds m x k (gain) + m x 3 (offset).
    let stride = m * k + 3 * m;
    let need = 3 * n + (big_m - 1) * stride;
    ws.laws.clear();
    ws.laws.resize(need, 0.0);

    let mut weak = false;
    for i in (0..big_m).rev() {
        let ti = p.durations[i];
        let rho = ti / tau(i);
        let sigma = tau(i + 1) / ti;
        geo.update::<N>(k, rho, sigma, tabs);
        let alpha = ws_n * (t_ref / ti).powi(7);
        let beta = wv_n * (t_ref / ti);
        // Boundary rows.
        st.extra_len = 0;
        if i == 0 {
            for (d, v) in p.start.iter().enumerate() {
                if let Some(v) = v {
                    let d = d + 1;
                    if d > n {
                        continue; // validated: zero
                    }
                    let row = &mut st.extra_rows[st.extra_len];
                    for r in 0..n {
                        row[r] = tabs.start_rows[d - 1][r] * geo.lam[r];
                    }
                    let f = ti.powi(d as i32) / tabs.fact[d];
                    st.extra_rhs[st.extra_len] = [v[0] * f, v[1] * f, v[2] * f];
                    st.extra_len += 1;
                }
            }
        }
        if i == big_m - 1 {
            for (d, v) in p.goal.iter().enumerate() {
                if let Some(v) = v {
                    let d = d + 1;
                    if d > n {
                        continue;
                    }
                    let row = &mut st.extra_rows[st.extra_len];
                    for r in 0..n {
                        row[r] = tabs.goal_rows[d - 1][r] * geo.lam[r];
                    }
                    let f = ti.powi(d as i32) / tabs.fact[d];
                    st.extra_rhs[st.extra_len] = [v[0] * f, v[1] * f, v[2] * f];
                    st.extra_len += 1;
                }
            }
        }
        let qi = p.joints[i];
        let qn = p.joints[i + 1];
        let npar = if i == 0 { 0 } else { k };
        let (off, len) = if i == 0 {
            (0, 3 * n)
        } else {
            (3 * n + (i - 1) * stride, stride)
        };
        let law = &mut ws.laws[off..off + len];
        let weak_stage = match st.run::<N>(
            k,
            npar,
            geo,
            tabs,
            alpha,
            beta,
            [qn[0] - qi[0], qn[1] - qi[1], qn[2] - qi[2]],
            vf,
            law,
        ) {
            Ok(weak_stage) => weak_stage,
            Err(StageError::NotUnique) => {
                return Ok(Recursion::SingularReducedHessian { segment: i });
            }
            Err(e) => return Err(e.into_input(i, p)),
        };
        weak |= weak_stage;
    }

    // A weak pivot is either rounding noise on an exactly singular
    // direction (a family of optimal solutions: the Hermite/bubble
    // variables mix the exactly-zero-snap cubic directions with the others,
    // so the noise does not stay exactly zero) or the legitimate grading of
    // very different durations. Uniqueness does not depend on the durations
    // (the null directions are piecewise cubics meeting homogeneous
    // conditions), so decide it on the same structure at unit durations with
    // the monomial variables, whose zero-snap directions are exact.
    if weak && hermite {
        let ones = vec![1.0; big_m];
        let unit = ClosedFormProblem {
            durations: &ones,
            ..*p
        };
        if let Recursion::SingularReducedHessian { segment } =
            solve_impl::<N>(&mut Workspace::default(), &unit, true)?
        {
            return Ok(Recursion::SingularReducedHessian { segment });
        }
    }

    // Forward pass.
    let mut out = Vec::with_capacity(big_m);
    let mut z = [[0.0f64; 3]; CAP];
    let mut y = [[0.0f64; 3]; CAP];
    for i in 0..big_m {
        let ti = p.durations[i];
        let rho = ti / tau(i);
        let sigma = tau(i + 1) / ti;
        geo.update::<N>(k, rho, sigma, tabs);
        if i == 0 {
            let law = &ws.laws[0..3 * n];
            for r in 0..n {
                y[r] = [law[3 * r], law[3 * r + 1], law[3 * r + 2]];
            }
        } else {
            let off = 3 * n + (i - 1) * stride;
            let gain = &ws.laws[off..off + m * k];
            let ofs = &ws.laws[off + m * k..off + stride];
            y[..k].copy_from_slice(&z[..k]);
            for r in 0..m {
                let mut acc = [ofs[3 * r], ofs[3 * r + 1], ofs[3 * r + 2]];
                for c in 0..k {
                    let g = gain[r * k + c];
                    for ax in 0..3 {
                        acc[ax] += g * z[c][ax];
                    }
                }
                y[k + r] = acc;
            }
        }
        // Coefficients, physical.
        let inv_t = 1.0 / ti;
        let mut coeffs: [Vec<f64>; 3] = [
            Vec::with_capacity(n + 1),
            Vec::with_capacity(n + 1),
            Vec::with_capacity(n + 1),
        ];
        let qi = p.joints[i];
        for ax in 0..3 {
            coeffs[ax].push(qi[ax]);
        }
        let mut scale = 1.0;
        for r in 0..n {
            scale *= inv_t;
            let f = geo.lam[r] * scale;
            // a_{r+1} = lam[r] sum_s L0[r][s] y[s] (L0 is the identity on
            // the start state, r < k).
            let mut a = if r < k || !tabs.hermite {
                y[r]
            } else {
                [0.0; 3]
            };
            if r >= k && tabs.hermite {
                for s in k..n {
                    let l = tabs.l0[r][s];
                    for ax in 0..3 {
                        a[ax] += l * y[s][ax];
                    }
                }
            }
            for ax in 0..3 {
                coeffs[ax].push(a[ax] * f);
            }
        }
        for ax in 0..3 {
            if coeffs[ax].iter().any(|c| !c.is_finite()) {
                return Err(InvalidInput::new(
                    format!("segment_durations_s[{i}]"),
                    "durations span too wide a range for a finite solution",
                ));
            }
        }
        out.push(Segment::new(ti, coeffs));
        // Next state.
        if i + 1 < big_m {
            for d in 0..k {
                let mut acc = [0.0; 3];
                for r in d..n {
                    let f = geo.f[d][r];
                    for ax in 0..3 {
                        acc[ax] += f * y[r][ax];
                    }
                }
                z[d] = acc;
            }
        }
    }
    Ok(Recursion::Solved(out))
}

/// Binomials, factorials and the normalised Hessians of one degree and
/// continuity, in the stage variables `y` (see [`StageGeometry`]).
#[derive(Clone)]
struct Tables {
    degree: usize,
    continuity: usize,
    /// Whether `l0` is the Hermite/bubble basis (else the identity).
    hermite: bool,
    fact: [f64; CAP],
    /// `L0' Q4 L0` with `Q4[r][s] = int_0^1 (d^4/ds^4 s^(r+1))(d^4/ds^4 s^(s+1)) ds`.
    q4: [[f64; CAP]; CAP],
    /// `L0' Q1 L0`, `Q1` as `Q4` with first derivatives.
    q1: [[f64; CAP]; CAP],
    /// The basis change `L0` (coefficients `a_{r+1} = sum_s L0[r][s] y[s]`
    /// before the per-segment scaling): identity on the first `k` columns
    /// (the start state), Hermite-like end-state columns and bubbles on the
    /// rest.
    l0: [[f64; CAP]; CAP],
    /// Position row `sum_r L0[r][s]` (the end position minus the start).
    ones: [f64; CAP],
    /// End-state map `bt[d][s] = sum_r binom(r+1, d+1) L0[r][s]`: Taylor
    /// coefficient `d + 1` at `s = 1`.
    bt: [[f64; CAP]; CAP],
    /// Start derivative `d + 1` rows (`L0[d][s]`).
    start_rows: [[f64; CAP]; 3],
    /// Goal derivative `d + 1` rows (`sum_r binom(r+1, d+1) L0[r][s]`).
    goal_rows: [[f64; CAP]; 3],
}

impl Tables {
    fn new(n: usize, k: usize, hermite: bool) -> Self {
        let mut binom = [[0.0; CAP]; CAP];
        for j in 0..CAP {
            binom[j][0] = 1.0;
            for d in 1..=j {
                binom[j][d] = binom[j - 1][d - 1] + if d < j { binom[j - 1][d] } else { 0.0 };
            }
        }
        let mut fact = [1.0; CAP];
        for d in 1..CAP {
            fact[d] = fact[d - 1] * d as f64;
        }
        let ff = |j: usize, r: usize| -> f64 { ((j + 1 - r)..=j).fold(1.0, |a, x| a * x as f64) };
        // Monomial Gram matrices over the coefficients a_1..a_n (index r <-> a_{r+1}).
        let mut q4m = [[0.0; CAP]; CAP];
        let mut q1m = [[0.0; CAP]; CAP];
        for r in 0..n {
            for s in 0..n {
                let (j, l) = (r + 1, s + 1);
                if j >= 4 && l >= 4 {
                    q4m[r][s] = ff(j, 4) * ff(l, 4) / (j + l - 7) as f64;
                }
                q1m[r][s] = (j * l) as f64 / (j + l - 1) as f64;
            }
        }
        let l0 = decision_basis(n, k, &binom, &q4m, hermite);
        let mut q4 = [[0.0; CAP]; CAP];
        let mut q1 = [[0.0; CAP]; CAP];
        // t = Q L0, then L0' t.
        let mut t4 = [[0.0; CAP]; CAP];
        let mut t1 = [[0.0; CAP]; CAP];
        for r in 0..n {
            for s in 0..n {
                for u in 0..n {
                    t4[r][s] += q4m[r][u] * l0[u][s];
                    t1[r][s] += q1m[r][u] * l0[u][s];
                }
            }
        }
        for r in 0..n {
            for s in 0..n {
                for u in 0..n {
                    q4[r][s] += l0[u][r] * t4[u][s];
                    q1[r][s] += l0[u][r] * t1[u][s];
                }
            }
        }
        for r in 0..n {
            for s in 0..r {
                let (a, b) = (0.5 * (q4[r][s] + q4[s][r]), 0.5 * (q1[r][s] + q1[s][r]));
                q4[r][s] = a;
                q4[s][r] = a;
                q1[r][s] = b;
                q1[s][r] = b;
            }
        }
        let mut ones = [0.0; CAP];
        let mut bt = [[0.0; CAP]; CAP];
        let mut start_rows = [[0.0; CAP]; 3];
        let mut goal_rows = [[0.0; CAP]; 3];
        for s in 0..n {
            for r in 0..n {
                ones[s] += l0[r][s];
                for d in 0..n {
                    bt[d][s] += binom[r + 1][d + 1] * l0[r][s];
                }
                for d in 0..3 {
                    goal_rows[d][s] += binom[r + 1][d + 1] * l0[r][s];
                }
            }
            for d in 0..3.min(n) {
                start_rows[d][s] = l0[d][s];
            }
        }
        Self {
            degree: n,
            continuity: k,
            hermite,
            fact,
            q4,
            q1,
            l0,
            ones,
            bt,
            start_rows,
            goal_rows,
        }
    }
}

/// The per-segment basis change `L0` (n x n, over the coefficients
/// `a_1..a_n` of a segment in normalised time): identity on the first `k`
/// variables (the start state); on the `n - k` decision variables
/// `[E | N]`, where `N` spans the bubbles `s^(k+1) (1-s)^(k+1) s^j` (every
/// direction that moves neither the end position nor the end derivatives
/// `1..=k`), orthonormal in the snap Gram matrix `Q4` (positive definite on them for `k >= 1`), and `E` maps
/// unit changes of the end position and of the end Taylor coefficients
/// `1..` (as many as there are decisions, at most `k + 1`) with the start
/// state fixed, orthogonal to `N` in the same Gram matrix (so a cubic
/// completion stays exactly cubic: zero-snap directions stay visible).
/// For `k = 0` the monomials are kept.
///
/// In these variables the stage Hessian separates into an end-state block,
/// to which the next joint's value function adds directly, and a
/// unit-scaled bubble block; in the monomial basis the two are mixed and a
/// value function larger by `ratio^5` (a long segment ending at a short one)
/// swamps the bubble directions in rounding.
fn decision_basis(
    n: usize,
    k: usize,
    binom: &[[f64; CAP]; CAP],
    q4m: &[[f64; CAP]; CAP],
    hermite: bool,
) -> [[f64; CAP]; CAP] {
    use nalgebra::DMatrix;
    let mut l0 = [[0.0; CAP]; CAP];
    for r in 0..n {
        l0[r][r] = 1.0;
    }
    if k == 0 || !hermite {
        // Bubbles s (1 - s) s^j have no snap: keep the monomials.
        return l0;
    }
    for r in k..n {
        l0[r][r] = 0.0;
    }
    let nd = n - k;
    let top = nd.min(k + 1);
    let nb = nd - top;
    // Gram matrix of the decisions (coefficients a_{k+1}..a_n).
    let gram = DMatrix::from_fn(nd, nd, |r, s| q4m[k + r][k + s]);
    // End position (row 0) and Taylor coefficients 1..top-1 at s = 1.
    let c = DMatrix::from_fn(top, nd, |d, col| {
        let j = k + 1 + col;
        if d == 0 { 1.0 } else { binom[j][d] }
    });
    // Bubbles, Gram-Schmidt (twice) in `gram`.
    let mut nmat = DMatrix::<f64>::zeros(nd, nb);
    for b in 0..nb {
        // s^(k+1+b) (1 - s)^(k+1): coefficient of s^(k+1+b+i) is (-1)^i C(k+1, i).
        for i in 0..=k + 1 {
            let j = k + 1 + b + i;
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            nmat[(j - k - 1, b)] = sign * binom[k + 1][i];
        }
    }
    for _ in 0..2 {
        for b in 0..nb {
            for a in 0..b {
                let proj = (nmat.column(a).transpose() * &gram * nmat.column(b))[(0, 0)];
                let ca = nmat.column(a).into_owned();
                nmat.column_mut(b).axpy(-proj, &ca, 1.0);
            }
            let norm = (nmat.column(b).transpose() * &gram * nmat.column(b))[(0, 0)].sqrt();
            nmat.column_mut(b).scale_mut(1.0 / norm);
        }
    }
    // Right inverse of c, then made gram-orthogonal to the bubbles.
    let e0 = if top == nd {
        c.clone().try_inverse()
    } else {
        (&c * c.transpose())
            .try_inverse()
            .map(|g| c.transpose() * g)
    };
    let Some(e0) = e0
    // (cannot fail: the end-value map of s^(k+1).. is injective; the
    // monomial basis is the fallback)
    else {
        for r in k..n {
            l0[r][r] = 1.0;
        }
        return l0;
    };
    let e = if nb > 0 {
        let coup = nmat.transpose() * &gram * &e0;
        &e0 - &nmat * coup
    } else {
        e0
    };
    for r in 0..nd {
        for col in 0..top {
            l0[k + r][k + col] = e[(r, col)];
        }
        for b in 0..nb {
            l0[k + r][k + top + b] = nmat[(r, b)];
        }
    }
    l0
}

/// Per-segment maps: `a_{r+1} = lam[r] y[r]` (coefficients from the stage
/// variables) and `z_next[d] = sum_r f[d][r] y[r]` (next joint state).
#[derive(Clone)]
struct StageGeometry {
    lam: [f64; CAP],
    f: [[f64; CAP]; CAP],
}

impl StageGeometry {
    fn new() -> Self {
        Self {
            lam: [1.0; CAP],
            f: [[0.0; CAP]; CAP],
        }
    }

    /// Fills `lam` and the used part of `f` (entries `f[d][r]`, `r >= d`,
    /// `d < k`) for degree `N`.
    #[inline]
    fn update<const N: usize>(&mut self, k: usize, rho: f64, sigma: f64, tabs: &Tables) {
        let mut rp = 1.0;
        for r in 0..N {
            if r < k {
                rp *= rho;
                self.lam[r] = rp;
            } else {
                self.lam[r] = 1.0;
            }
        }
        let mut sp = 1.0;
        for d in 0..k {
            sp *= sigma;
            // derivative d + 1: a_j with j >= d + 1, i.e. r >= d.
            for r in d..N {
                self.f[d][r] = sp * tabs.bt[d][r] * self.lam[r];
            }
        }
    }
}

/// Value function of a joint state `z` (dimension k): `1/2 z'Pz + z'p` on
/// the affine set `G z = g` (`r` rows), per axis in the last index.
#[derive(Clone)]
struct ValueFn {
    pm: [[f64; CAP]; CAP],
    pv: [[f64; 3]; CAP],
    gm: [[f64; CAP]; CAP],
    gv: [[f64; 3]; CAP],
    r: usize,
}

impl ValueFn {
    fn zero() -> Self {
        Self {
            pm: [[0.0; CAP]; CAP],
            pv: [[0.0; 3]; CAP],
            gm: [[0.0; CAP]; CAP],
            gv: [[0.0; 3]; CAP],
            r: 0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum StageError {
    OverConstrained,
    NotUnique,
}

impl StageError {
    fn into_input(self, stage: usize, p: &ClosedFormProblem) -> InvalidInput {
        match self {
            StageError::OverConstrained => InvalidInput::new(
                "options.degree",
                format!(
                    "degree {} with continuity {} has too few coefficients to meet the \
                     boundary conditions (found at segment {stage}); raise the degree, lower the \
                     continuity order or free some boundary derivatives",
                    p.degree, p.continuity
                ),
            ),
            StageError::NotUnique => InvalidInput::new(
                "options.continuity_order",
                format!(
                    "degree {} with continuity {} and these boundary conditions and durations \
                     leave the trajectory undetermined, or too ill-conditioned to determine \
                     (found at segment {stage}); fix boundary derivatives, add a velocity weight, \
                     lower the degree or the continuity order, or even out the durations",
                    p.degree, p.continuity
                ),
            ),
        }
    }
}

/// Scratch of one backward stage (stack-sized, reused).
#[derive(Clone)]
struct StageScratch {
    hy: [[f64; CAP]; CAP],
    hv: [[f64; 3]; CAP],
    rows: [[f64; CAP]; RCAP],
    rhs: [[f64; 3]; RCAP],
    extra_rows: [[f64; CAP]; 6],
    extra_rhs: [[f64; 3]; 6],
    extra_len: usize,
    g1: [[f64; CAP]; CAP],
    hw: [[f64; CAP]; CAP],
    ht: [[f64; 3]; CAP],
    hwv: [[f64; 3]; CAP],
    tm: [[f64; CAP]; CAP],
    kf: [[f64; CAP]; CAP],
    kv: [[f64; 3]; CAP],
    pf: [[f64; CAP]; CAP],
}

impl StageScratch {
    fn new() -> Self {
        Self {
            hy: [[0.0; CAP]; CAP],
            hv: [[0.0; 3]; CAP],
            rows: [[0.0; CAP]; RCAP],
            rhs: [[0.0; 3]; RCAP],
            extra_rows: [[0.0; CAP]; 6],
            extra_rhs: [[0.0; 3]; 6],
            extra_len: 0,
            g1: [[0.0; CAP]; CAP],
            hw: [[0.0; CAP]; CAP],
            ht: [[0.0; 3]; CAP],
            hwv: [[0.0; 3]; CAP],
            tm: [[0.0; CAP]; CAP],
            kf: [[0.0; CAP]; CAP],
            kv: [[0.0; 3]; CAP],
            pf: [[0.0; CAP]; CAP],
        }
    }

    /// One backward stage. Variables `y` (dimension `n`): the first `npar`
    /// are parameters (the joint state), the rest decisions. On return `vf`
    /// is the value function of the parameters and `law` holds the decision
    /// law `y_dec = D y_par + d` (row-major `D`, then `d` with 3 columns;
    /// just `d` when `npar == 0`).
    #[allow(clippy::too_many_arguments)]
    fn run<const N: usize>(
        &mut self,
        k: usize,
        npar: usize,
        geo: &StageGeometry,
        tabs: &Tables,
        alpha: f64,
        beta: f64,
        dq: [f64; 3],
        vf: &mut ValueFn,
        law: &mut [f64],
    ) -> Result<bool, StageError> {
        let n = N;
        let lam = &geo.lam;
        // Stage Hessian hy = 2 L'HsL + F'PF and linear term.
        for r in 0..n {
            for s in r..n {
                let hs = alpha * tabs.q4[r][s] + beta * tabs.q1[r][s];
                self.hy[r][s] = 2.0 * hs * lam[r] * lam[s];
            }
            // (the constant a_0 = q_i has no derivative: no linear term)
            self.hv[r] = [0.0; 3];
        }
        // F'PF: pf = P F (k x n), then F' pf.
        if k > 0 {
            let pf = &mut self.pf;
            for d in 0..k {
                for r in 0..n {
                    let mut acc = 0.0;
                    for e in 0..k.min(r + 1) {
                        acc += vf.pm[d][e] * geo.f[e][r];
                    }
                    pf[d][r] = acc;
                }
            }
            for r in 0..n {
                for s in r..n {
                    let mut acc = 0.0;
                    for d in 0..k.min(r + 1) {
                        acc += geo.f[d][r] * pf[d][s];
                    }
                    self.hy[r][s] += acc;
                }
                for d in 0..k.min(r + 1) {
                    let f = geo.f[d][r];
                    for ax in 0..3 {
                        self.hv[r][ax] += f * vf.pv[d][ax];
                    }
                }
            }
        }
        for r in 0..n {
            for s in 0..r {
                self.hy[r][s] = self.hy[s][r];
            }
        }

        // Constraint rows.
        let mut nr = 0;
        for r in 0..n {
            self.rows[nr][r] = tabs.ones[r] * lam[r];
        }
        self.rhs[nr] = dq;
        nr += 1;
        for t in 0..vf.r {
            for r in 0..n {
                let mut acc = 0.0;
                for d in 0..k.min(r + 1) {
                    acc += vf.gm[t][d] * geo.f[d][r];
                }
                self.rows[nr][r] = acc;
            }
            self.rhs[nr] = vf.gv[t];
            nr += 1;
        }
        for e in 0..self.extra_len {
            self.rows[nr][..n].copy_from_slice(&self.extra_rows[e][..n]);
            self.rhs[nr] = self.extra_rhs[e];
            nr += 1;
        }
        for r in 0..nr {
            let mx = self.rows[r][..n].iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if mx == 0.0 || !mx.is_finite() {
                return Err(StageError::OverConstrained);
            }
            let inv = 1.0 / mx;
            for v in &mut self.rows[r][..n] {
                *v *= inv;
            }
            for v in &mut self.rhs[r] {
                *v *= inv;
            }
        }

        // Gauss-Jordan with complete pivoting on the decision columns.
        let mut is_basic = [false; CAP];
        let mut pivcol = [0usize; RCAP];
        let npiv = self.eliminate::<N>(nr, 0, npar, n, &mut is_basic, &mut pivcol);
        // Remaining rows constrain the parameters only.
        for r in npiv..nr {
            for c in npar..n {
                self.rows[r][c] = 0.0;
            }
        }
        if npiv < nr {
            if npar == 0 {
                return Err(StageError::OverConstrained);
            }
            for r in npiv..nr {
                let mx = self.rows[r][..npar]
                    .iter()
                    .fold(0.0f64, |a, v| a.max(v.abs()));
                if mx < CONSTRAINT_TOL {
                    return Err(StageError::OverConstrained);
                }
                let inv = 1.0 / mx;
                for v in &mut self.rows[r][..npar] {
                    *v *= inv;
                }
                for v in &mut self.rhs[r] {
                    *v *= inv;
                }
            }
            let mut par_basic = [false; CAP];
            let mut par_piv = [0usize; RCAP];
            let got = self.eliminate::<N>(nr, npiv, 0, npar, &mut par_basic, &mut par_piv);
            if got < nr {
                return Err(StageError::OverConstrained);
            }
        }
        // Map of the reduced variables w = [par; free decisions].
        let mut free = [0usize; CAP];
        let mut nf = 0;
        for c in npar..n {
            if !is_basic[c] {
                free[nf] = c;
                nf += 1;
            }
        }
        let nw = npar + nf;
        let var = |w: usize| if w < npar { w } else { free[w - npar] };
        // tm[b][w]: basic variable b as a function of w; offset in rhs.
        let mut basic_row = [usize::MAX; CAP];
        for (s, &c) in pivcol.iter().enumerate().take(npiv) {
            basic_row[c] = s;
            for w in 0..nw {
                self.tm[c][w] = -self.rows[s][var(w)];
            }
        }
        let basics = &pivcol[..npiv];
        // g1 = Hy T (n x nw), ht = Hy t0 + hv.
        for r in 0..n {
            for w in 0..nw {
                let mut acc = self.hy[r][var(w)];
                for &b in basics {
                    acc += self.hy[r][b] * self.tm[b][w];
                }
                self.g1[r][w] = acc;
            }
            let mut acc = self.hv[r];
            for &b in basics {
                let h = self.hy[r][b];
                let t0 = self.rhs[basic_row[b]];
                for ax in 0..3 {
                    acc[ax] += h * t0[ax];
                }
            }
            self.ht[r] = acc;
        }
        for v in 0..nw {
            for w in v..nw {
                let mut acc = self.g1[var(v)][w];
                for &b in basics {
                    acc += self.tm[b][v] * self.g1[b][w];
                }
                self.hw[v][w] = acc;
                self.hw[w][v] = acc;
            }
            let mut acc = self.ht[var(v)];
            for &b in basics {
                let t = self.tm[b][v];
                for ax in 0..3 {
                    acc[ax] += t * self.ht[b][ax];
                }
            }
            self.hwv[v] = acc;
        }

        // Cholesky of the free block (in place, lower triangle of hw[npar..]).
        let mut dmax = 0.0f64;
        let mut weak = false;
        for t in npar..nw {
            dmax = dmax.max(self.hw[t][t].abs());
        }
        if nf > 0 && !(dmax > 0.0 && dmax.is_finite()) {
            return Err(StageError::NotUnique);
        }
        for a in npar..nw {
            let diag = self.hw[a][a];
            let mut d = diag;
            for c in npar..a {
                d -= self.hw[a][c] * self.hw[a][c];
            }
            if diag <= WEAK_TOL * dmax || d <= WEAK_TOL * diag {
                weak = true;
            }
            if !(d > HESSIAN_TOL * diag && diag > 1e-3 * HESSIAN_TOL * dmax) {
                return Err(StageError::NotUnique);
            }
            let l = d.sqrt();
            self.hw[a][a] = l;
            for b in (a + 1)..nw {
                let mut acc = self.hw[b][a];
                for c in npar..a {
                    acc -= self.hw[b][c] * self.hw[a][c];
                }
                // store L[b][a] in hw[b][a]; hw[a][b] keeps the original.
                self.hw[b][a] = acc / l;
            }
        }
        // Solve L L' X = -[Hfz | hf]: columns 0..npar (gain) and 3 offsets.
        // Right-hand sides: Hfz[t][p] = hw[p][npar + t] (upper part, untouched).
        for p in 0..npar {
            for t in 0..nf {
                self.kf[t][p] = -self.hw[p][npar + t];
            }
        }
        for t in 0..nf {
            self.kv[t] = self.hwv[npar + t];
            for ax in 0..3 {
                self.kv[t][ax] = -self.kv[t][ax];
            }
        }
        // forward substitution L x = b
        for t in 0..nf {
            let a = npar + t;
            let l = self.hw[a][a];
            for c in 0..t {
                let lv = self.hw[a][npar + c]; // L[t][c]
                for p in 0..npar {
                    self.kf[t][p] -= lv * self.kf[c][p];
                }
                for ax in 0..3 {
                    self.kv[t][ax] -= lv * self.kv[c][ax];
                }
            }
            let il = 1.0 / l;
            for p in 0..npar {
                self.kf[t][p] *= il;
            }
            for ax in 0..3 {
                self.kv[t][ax] *= il;
            }
        }
        // back substitution L' x = y
        for t in (0..nf).rev() {
            let a = npar + t;
            let l = self.hw[a][a];
            for c in (t + 1)..nf {
                let lv = self.hw[npar + c][a]; // L[c][t]
                for p in 0..npar {
                    self.kf[t][p] -= lv * self.kf[c][p];
                }
                for ax in 0..3 {
                    self.kv[t][ax] -= lv * self.kv[c][ax];
                }
            }
            let il = 1.0 / l;
            for p in 0..npar {
                self.kf[t][p] *= il;
            }
            for ax in 0..3 {
                self.kv[t][ax] *= il;
            }
        }

        // New value function of the parameters: P = Hzz + Hzf Kf, p = hz + Hzf kf.
        // Hzf[p][t] = hw[p][npar + t] (upper triangle is the original).
        // (vf.pm / vf.pv of the next joint are no longer needed.)
        let newp = &mut vf.pm;
        let newv = &mut vf.pv;
        for a in 0..npar {
            for b in a..npar {
                let mut acc = self.hw[a][b];
                for t in 0..nf {
                    acc += self.hw[a][npar + t] * self.kf[t][b];
                }
                newp[a][b] = acc;
            }
            let mut acc = self.hwv[a];
            for t in 0..nf {
                let h = self.hw[a][npar + t];
                for ax in 0..3 {
                    acc[ax] += h * self.kv[t][ax];
                }
            }
            newv[a] = acc;
        }
        // Note: hw[a][b] for a < b < npar is the original (upper) value; for
        // the diagonal too (Cholesky only touched indices >= npar).
        for a in 0..npar {
            for b in 0..a {
                newp[a][b] = newp[b][a];
            }
        }

        // Decision law.
        let ndec = n - npar;
        let (gain, ofs) = law.split_at_mut(ndec * npar);
        for (di, c) in (npar..n).enumerate() {
            if is_basic[c] {
                let s = basic_row[c];
                let mut o = self.rhs[s];
                for t in 0..nf {
                    let rc = self.rows[s][free[t]];
                    for ax in 0..3 {
                        o[ax] -= rc * self.kv[t][ax];
                    }
                }
                for p in 0..npar {
                    let mut g = -self.rows[s][p];
                    for t in 0..nf {
                        g -= self.rows[s][free[t]] * self.kf[t][p];
                    }
                    gain[di * npar + p] = g;
                }
                ofs[3 * di..3 * di + 3].copy_from_slice(&o);
            } else {
                let t = free[..nf].iter().position(|&f| f == c).unwrap_or(0);
                for p in 0..npar {
                    gain[di * npar + p] = self.kf[t][p];
                }
                ofs[3 * di..3 * di + 3].copy_from_slice(&self.kv[t]);
            }
        }

        // Propagated constraints on the parameters.
        let nprop = nr - npiv;
        for (t, r) in (npiv..nr).enumerate() {
            vf.gm[t][..npar].copy_from_slice(&self.rows[r][..npar]);
            vf.gv[t] = self.rhs[r];
        }
        vf.r = nprop;
        Ok(weak)
    }

    /// Gauss-Jordan elimination with complete pivoting over rows
    /// `first..nr` and columns `c0..c1` (all rows updated over columns
    /// `0..NCOLS`); returns the
    /// index one past the last pivot row. Pivot rows are normalised to a
    /// unit pivot; `is_basic` marks pivot columns, `pivcol[s]` the pivot
    /// column of row `s`.
    fn eliminate<const NCOLS: usize>(
        &mut self,
        nr: usize,
        first: usize,
        c0: usize,
        c1: usize,
        is_basic: &mut [bool; CAP],
        pivcol: &mut [usize; RCAP],
    ) -> usize {
        let mut piv = first;
        while piv < nr {
            let mut best = 0.0;
            let mut br = piv;
            let mut bc = c0;
            for r in piv..nr {
                for c in c0..c1 {
                    if !is_basic[c] {
                        let v = self.rows[r][c].abs();
                        if v > best {
                            best = v;
                            br = r;
                            bc = c;
                        }
                    }
                }
            }
            if best <= CONSTRAINT_TOL {
                break;
            }
            self.rows.swap(piv, br);
            self.rhs.swap(piv, br);
            let inv = 1.0 / self.rows[piv][bc];
            for v in &mut self.rows[piv][..NCOLS] {
                *v *= inv;
            }
            for v in &mut self.rhs[piv] {
                *v *= inv;
            }
            self.rows[piv][bc] = 1.0;
            let prow = self.rows[piv];
            let prhs = self.rhs[piv];
            for r in 0..nr {
                if r == piv {
                    continue;
                }
                let f = self.rows[r][bc];
                if f != 0.0 {
                    for c in 0..NCOLS {
                        self.rows[r][c] -= f * prow[c];
                    }
                    self.rows[r][bc] = 0.0;
                    for ax in 0..3 {
                        self.rhs[r][ax] -= f * prhs[ax];
                    }
                }
            }
            is_basic[bc] = true;
            pivcol[piv] = bc;
            piv += 1;
        }
        piv
    }
}
