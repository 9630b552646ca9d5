//! The equality-only, fixed-time minimum-snap problem (no inequality
//! constraints): one family of solvers and the one chain that picks among
//! them.
//!
//! Principal items: [`ClosedFormProblem`] (the problem of the closed
//! forms), [`solve`] / [`solve_with`] with a reusable [`Workspace`] (the
//! closed-form chain), [`PathOutcome`] with [`Declined`] (what a path that
//! may decline did: solved, or declined and why), [`EqSolve`] (the answer
//! of a KKT solve and of the planner's solve of a [`Form`]), and
//! [`energy`] (exact integral of a squared derivative of a piecewise
//! polynomial). The paths, each in its own module:
//!
//! - [`joint_derivatives`]: the joint velocities, accelerations and jerks
//!   as unknowns, one SPD block-tridiagonal system, block Cholesky;
//! - [`natural_conditions`]: the optimality (natural) conditions as one
//!   square banded system, banded LU with partial pivoting;
//! - [`riccati`]: a backward Riccati-style recursion over the joints;
//! - [`kkt`]: the dense and the sparse KKT solves of the planner's
//!   [`Form`] (the fallback of the closed forms).
//!
//! The paths import only this module's types and helpers (the problem,
//! the outcome, validation); none calls the chain.
//!
//! # Outcomes and errors
//!
//! A path that may leave a problem to the next one answers
//! `Result<PathOutcome, InvalidInput>`: [`PathOutcome::Solved`], or
//! [`PathOutcome::Declined`] with the reason ([`Declined::NotApplicable`],
//! [`Declined::NeighbourRatio`], [`Declined::WeakPivot`]); declining is not
//! an error. [`InvalidInput`] is kept for problems that are invalid for the
//! path that takes them (fields out of range, too few coefficients for the
//! boundary conditions, no unique solution, neighbouring durations beyond
//! the recursion's accuracy), as in the field list below. The last path of
//! a chain ([`natural_conditions`] where it applies, else [`riccati`])
//! answers `Result<Vec<Segment>, InvalidInput>`: its error is the chain's.
//!
//! # The chain
//!
//! [`solve`] / [`solve_with`] (the closed forms, on a
//! [`ClosedFormProblem`]), in this order:
//! 1. **snap weight only, degree >= 7, continuity 3..=6, neighbouring
//!    durations within [`joint_derivatives::MAX_NEIGHBOUR_RATIO`] (4x)**:
//!    [`joint_derivatives`] (the fastest path, see `BENCHMARKS.md`).
//!    Declined when it does not apply ([`Declined::NotApplicable`]), for a
//!    larger neighbouring ratio ([`Declined::NeighbourRatio`], where its
//!    accuracy falls) and for a weak Cholesky pivot
//!    ([`Declined::WeakPivot`]); then step 2 or 3. Its errors (invalid
//!    fields, no unique solution) are the answer.
//! 2. **snap weight only, degree >= 7, continuity 1..=6**:
//!    [`natural_conditions`] (any neighbouring duration ratio within the
//!    overall [`MAX_DURATION_RATIO`]); its answer or error is final.
//! 3. everything else (a positive velocity weight, degree < 7, continuity
//!    0 or 7 and above): [`riccati`], which refuses neighbouring ratios
//!    above [`riccati::MAX_NEIGHBOUR_RATIO`] (100x) with an
//!    [`InvalidInput`]; inside, a singular reduced Hessian in one stage
//!    basis hands the problem to the other basis.
//!
//! The planner's equality-only solve of a [`Form`] (`solve_form`, called
//! by the sequential convex loop in `solve.rs`, and `form_cost`, called by
//! the duration refinement in `alloc.rs`), in this order:
//! 1. the closed-form chain (`closed_form`), declined for a form with
//!    interior timed waypoints or free joints ([`Declined::NotApplicable`]), for an answer
//!    with a non-finite coefficient ([`Declined::NonFiniteCoefficients`];
//!    for `form_cost` also a non-finite cost) and for **every** error of the
//!    chain ([`Declined::Refused`], stated in `closed_form`: the KKT solves
//!    then decide the form and report it with their own diagnostics);
//! 2. the dense KKT solve ([`kkt::solve_dense`]) up to [`DENSE_MAX`]
//!    unknowns per axis;
//! 3. above it, the sparse KKT solve ([`kkt::solve_sparse`]) for
//!    `solve_form`; `form_cost` answers `None` there (the refinement leaves
//!    such durations as allocated).
//!
//! # Problem
//!
//! For each axis independently (the three axes share every matrix; only the
//! right-hand sides differ), find `M` polynomials `p_i` of degree `n` in local
//! time `t in [0, T_i]` minimising
//!
//! ```text
//! sum_i  snap_weight * int_0^T_i (p_i'''')^2 dt + velocity_weight * int_0^T_i (p_i')^2 dt
//! ```
//!
//! subject to: `p_i(0) = q_i`, `p_i(T_i) = q_{i+1}` (all joint positions
//! fixed), derivatives `1..=k` continuous at the interior joints (`k` =
//! `continuity`), and the start/goal velocity, acceleration and jerk fixed
//! where given (`Some`) and free otherwise (`None`); boundary derivatives
//! above 3 are free.
//!
//! # Field names in errors
//!
//! `segment_durations_s[i]`, `start.position_m` (joint 0),
//! `waypoints[i-1].position_m` (interior joint `i`), `goal.position_m`
//! (joint `M`), `start.velocity_m_per_s`, `start.acceleration_m_per_s2`,
//! `start.jerk_m_per_s3` (and `goal.*`), `options.degree`,
//! `options.continuity_order`, `options.snap_weight`,
//! `options.velocity_weight`. A caller whose joints are not the request's
//! waypoints one to one remaps them.
//!
//! # Example
//!
//! ```
//! use fwav::planner::equality::{solve, ClosedFormProblem, energy};
//! // 1-D rest to rest (v = a = j = 0) over D = 2 m in T = 1.5 s, degree 7.
//! let rest = Some([0.0; 3]);
//! let p = ClosedFormProblem {
//!     degree: 7,
//!     continuity: 3,
//!     durations: &[1.5],
//!     joints: &[[0.0; 3], [2.0, 0.0, 0.0]],
//!     start: [rest, rest, rest],
//!     goal: [rest, rest, rest],
//!     snap_weight: 1.0,
//!     velocity_weight: 0.0,
//! };
//! let segs = solve(&p).unwrap();
//! let j = energy(&segs, 4);
//! let expect = 100800.0 * 2.0_f64.powi(2) / 1.5_f64.powi(7);
//! assert!((j - expect).abs() < 1e-9 * expect);
//!
//! // The joint-derivative path alone: it solves this one, and leaves a
//! // weak pivot to the chain as a declined outcome, not an error.
//! use fwav::planner::equality::{joint_derivatives, PathOutcome};
//! let mut ws = joint_derivatives::Workspace::default();
//! match joint_derivatives::solve_with(&mut ws, &p).unwrap() {
//!     PathOutcome::Solved(s) => assert!((energy(&s, 4) - expect).abs() < 1e-9 * expect),
//!     PathOutcome::Declined(why) => panic!("declined: {why}"),
//! }
//! ```

pub mod joint_derivatives;
pub mod kkt;
pub mod natural_conditions;
pub mod riccati;

use riccati::MAX_NEIGHBOUR_RATIO;

use nalgebra::Vector3;

use super::problem::Form;
use super::qp::DENSE_MAX;
use crate::error::InvalidInput;
use crate::trajectory::Segment;

type V3 = Vector3<f64>;

/// Highest polynomial degree [`solve`] accepts.
pub const MAX_DEGREE: usize = 15;

/// Largest accepted ratio of the longest to the shortest segment duration.
pub const MAX_DURATION_RATIO: f64 = 1e6;

/// An equality-only, fixed-time minimum-snap problem (see the module docs).
#[derive(Debug, Clone, Copy)]
pub struct ClosedFormProblem<'a> {
    /// Polynomial degree `n` of every segment and axis (`1..=MAX_DEGREE`).
    pub degree: usize,
    /// Continuity order `k` at interior joints: derivatives `1..=k` are
    /// continuous (`k < degree`).
    pub continuity: usize,
    /// Segment durations `T_i`, s; `M >= 1` entries, each finite and > 0.
    pub durations: &'a [f64],
    /// Joint positions, m, inertial frame: `M + 1` entries, start and goal
    /// included.
    pub joints: &'a [[f64; 3]],
    /// Start velocity (m/s), acceleration (m/s^2), jerk (m/s^3): `Some` =
    /// fixed, `None` = free.
    pub start: [Option<[f64; 3]>; 3],
    /// Goal velocity, acceleration, jerk, as `start`.
    pub goal: [Option<[f64; 3]>; 3],
    /// Weight of `int ||snap||^2 dt` (>= 0).
    pub snap_weight: f64,
    /// Weight of `int ||velocity||^2 dt` (>= 0; not both weights zero).
    pub velocity_weight: f64,
}

/// Solves `p`; one [`Segment`] per duration, coefficients in ascending powers
/// of local time (`degree + 1` per axis).
///
/// Errors name the offending field (see the module docs).
///
/// Uses a thread-local [`Workspace`], so repeated calls allocate only the
/// output.
pub fn solve(p: &ClosedFormProblem) -> Result<Vec<Segment>, InvalidInput> {
    with_workspace(|ws| solve_with(ws, p))
}

/// Runs `f` on this thread's [`Workspace`] (shared by [`solve`] and
/// [`super::natural_conditions::solve`]); a re-entrant call (cannot happen today)
/// gets a fresh one.
pub(crate) fn with_workspace<R>(f: impl FnOnce(&mut Workspace) -> R) -> R {
    thread_local! {
        static WS: std::cell::RefCell<Workspace> = std::cell::RefCell::new(Workspace::default());
    }
    WS.with(|ws| match ws.try_borrow_mut() {
        Ok(mut ws) => f(&mut ws),
        Err(_) => f(&mut Workspace::default()),
    })
}

/// Reusable buffers for [`solve_with`] (grow to the largest problem seen).
#[derive(Default, Clone, Debug)]
pub struct Workspace {
    /// Buffers of the Riccati recursion.
    riccati: riccati::Workspace,
    /// Buffers of the natural-conditions path.
    natural: natural_conditions::Workspace,
    /// Buffers of the joint-derivative path.
    joint: joint_derivatives::Workspace,
}

/// As [`solve`], reusing the buffers of `ws`.
///
/// The chain (see the module docs): [`joint_derivatives`], which may
/// decline; [`natural_conditions`] where it applies; [`riccati`] for the
/// rest. An error of a path that takes the problem is the answer (no later
/// path is tried).
pub fn solve_with(ws: &mut Workspace, p: &ClosedFormProblem) -> Result<Vec<Segment>, InvalidInput> {
    if let PathOutcome::Solved(segs) = joint_derivatives_step(&mut ws.joint, p)? {
        return Ok(segs);
    }
    if let PathOutcome::Solved(segs) = natural_conditions_step(&mut ws.natural, p)? {
        return Ok(segs);
    }
    riccati::solve_with(&mut ws.riccati, p)
}

/// Step 1 of the chain: [`joint_derivatives`] for the problems it applies
/// to with neighbouring durations within its
/// [`joint_derivatives::MAX_NEIGHBOUR_RATIO`]; declined otherwise, and
/// where it finds a weak pivot.
fn joint_derivatives_step(
    ws: &mut joint_derivatives::Workspace,
    p: &ClosedFormProblem,
) -> Result<PathOutcome, InvalidInput> {
    if !joint_derivatives::applies(p) {
        return Ok(PathOutcome::Declined(Declined::NotApplicable));
    }
    // (never NaN: the largest ratio is folded from 1)
    let ratio = joint_derivatives::neighbour_ratio(p);
    let limit = joint_derivatives::MAX_NEIGHBOUR_RATIO;
    if ratio > limit {
        return Ok(PathOutcome::Declined(Declined::NeighbourRatio {
            ratio,
            limit,
        }));
    }
    joint_derivatives::solve_with(ws, p)
}

/// Step 2 of the chain: [`natural_conditions`] where it applies (its
/// errors are final); declined otherwise.
fn natural_conditions_step(
    ws: &mut natural_conditions::Workspace,
    p: &ClosedFormProblem,
) -> Result<PathOutcome, InvalidInput> {
    if !natural_conditions::applies(p) {
        return Ok(PathOutcome::Declined(Declined::NotApplicable));
    }
    natural_conditions::solve_with(ws, p).map(PathOutcome::Solved)
}

/// What a path of the family did with a problem it was offered: solved
/// it, or declined it (not an error: the next path of the chain takes the
/// problem). A problem that is really invalid is an [`InvalidInput`]
/// beside this outcome (`Result<PathOutcome, InvalidInput>`).
#[derive(Debug, Clone, PartialEq)]
pub enum PathOutcome<T = Vec<Segment>> {
    /// The answer: one [`Segment`] per duration (for a path on a
    /// [`ClosedFormProblem`]), or the normalised coefficients of a
    /// [`Form`] (for the planner's closed-form step).
    Solved(T),
    /// Not answered, and why.
    Declined(Declined),
}

/// Why a path declined a problem (see [`PathOutcome`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Declined {
    /// The path does not take this kind of problem: weights, degree or
    /// continuity outside its range (its `applies`), or, for the closed
    /// forms on a planner [`Form`], interior timed waypoints or free joints.
    NotApplicable,
    /// Neighbouring durations further apart (`ratio`) than the path's
    /// accuracy `limit` ([`joint_derivatives::MAX_NEIGHBOUR_RATIO`]).
    NeighbourRatio {
        /// Largest ratio of neighbouring durations of the problem.
        ratio: f64,
        /// The path's limit.
        limit: f64,
    },
    /// A Cholesky pivot of the joint-derivative system fell below `1e-10`
    /// of its diagonal entry (rounding at extreme duration ratios).
    WeakPivot,
    /// The closed-form answer has a non-finite coefficient in the planner's
    /// [`Form`] layout.
    NonFiniteCoefficients,
    /// The closed forms refused the planner's [`Form`] with this error; the
    /// KKT solves decide it (see `closed_form`).
    Refused(InvalidInput),
}

impl std::fmt::Display for Declined {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Declined::NotApplicable => write!(f, "the path does not take this kind of problem"),
            Declined::NeighbourRatio { ratio, limit } => write!(
                f,
                "neighbouring durations differ by a factor {ratio}, above the path's limit {limit}"
            ),
            Declined::WeakPivot => write!(f, "weak Cholesky pivot in the joint-derivative system"),
            Declined::NonFiniteCoefficients => write!(f, "non-finite coefficients"),
            Declined::Refused(e) => write!(f, "refused by the closed forms: {e}"),
        }
    }
}

/// Exact `sum over segments and axes of int_0^T (p^(order))^2 dt` of
/// piecewise polynomials (ascending-power coefficients): `order = 4` is the
/// snap energy, `order = 1` the velocity energy.
pub fn energy(segments: &[Segment], order: usize) -> f64 {
    let mut total = 0.0;
    for s in segments {
        let t = s.duration;
        for c in &s.coeffs {
            for (j, &cj) in c.iter().enumerate().skip(order) {
                for (l, &cl) in c.iter().enumerate().skip(order) {
                    let e = (j + l + 1 - 2 * order) as i32;
                    total += cj
                        * cl
                        * crate::trajectory::poly::falling_factorial(j, order)
                        * crate::trajectory::poly::falling_factorial(l, order)
                        * t.powi(e)
                        / e as f64;
                }
            }
        }
    }
    total
}

/// Validates `p` (the errors of the module docs); `neighbours`: also refuse
/// neighbouring duration ratios above [`MAX_NEIGHBOUR_RATIO`].
pub(crate) fn validate(p: &ClosedFormProblem, neighbours: bool) -> Result<(), InvalidInput> {
    if p.degree == 0 || p.degree > MAX_DEGREE {
        return Err(InvalidInput::new(
            "options.degree",
            format!("must be in 1..={MAX_DEGREE}, got {}", p.degree),
        ));
    }
    if p.continuity >= p.degree {
        return Err(InvalidInput::new(
            "options.continuity_order",
            format!(
                "must be below the degree {}, got {}",
                p.degree, p.continuity
            ),
        ));
    }
    let big_m = p.durations.len();
    if big_m == 0 {
        return Err(InvalidInput::new(
            "segment_durations_s",
            "at least one segment is required",
        ));
    }
    if p.joints.len() != big_m + 1 {
        return Err(InvalidInput::new(
            "segment_durations_s",
            format!(
                "{} durations need {} joint positions, got {}",
                big_m,
                big_m + 1,
                p.joints.len()
            ),
        ));
    }
    let (mut tmin, mut tmax) = (f64::INFINITY, 0.0f64);
    let (mut imin, mut imax) = (0, 0);
    for (i, &t) in p.durations.iter().enumerate() {
        if !(t.is_finite() && t > 0.0) {
            // (format the field name only on error: this loop is hot)
            crate::error::require_positive(&format!("segment_durations_s[{i}]"), t)?;
        }
        if t < tmin {
            (tmin, imin) = (t, i);
        }
        if t > tmax {
            (tmax, imax) = (t, i);
        }
    }
    for (i, w) in p.durations.windows(2).enumerate() {
        if neighbours
            && w[0].max(w[1]) > MAX_NEIGHBOUR_RATIO * w[0].min(w[1])
            && w[0].is_finite()
            && w[1].is_finite()
        {
            return Err(InvalidInput::new(
                format!("segment_durations_s[{}]", i + 1),
                format!(
                    "neighbouring durations {} s and {} s differ by more than a factor \
                     {MAX_NEIGHBOUR_RATIO}, beyond the accuracy of the closed form",
                    w[0], w[1]
                ),
            ));
        }
    }
    if tmax > MAX_DURATION_RATIO * tmin {
        return Err(InvalidInput::new(
            format!(
                "segment_durations_s[{}]",
                if imin > imax { imin } else { imax }
            ),
            format!(
                "the longest and shortest durations ({tmax} s at [{imax}], {tmin} s at [{imin}]) \
                 differ by more than a factor {MAX_DURATION_RATIO:e}"
            ),
        ));
    }
    for (i, q) in p.joints.iter().enumerate() {
        if q.iter().any(|v| !v.is_finite()) {
            return Err(InvalidInput::new(
                joint_field(i, big_m),
                format!("must be finite, got {q:?}"),
            ));
        }
    }
    const NAMES: [&str; 3] = ["velocity_m_per_s", "acceleration_m_per_s2", "jerk_m_per_s3"];
    for (side, bc) in [("start", &p.start), ("goal", &p.goal)] {
        for (d, v) in bc.iter().enumerate() {
            if let Some(v) = v {
                // (format the field name only on error: this runs per solve)
                let field = || format!("{side}.{}", NAMES[d]);
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(InvalidInput::new(
                        field(),
                        format!("must be finite, got {v:?}"),
                    ));
                }
                if d + 1 > p.degree && v.iter().any(|&x| x != 0.0) {
                    return Err(InvalidInput::new(
                        "options.degree",
                        format!(
                            "degree {} cannot meet a non-zero {} (derivative {} is zero)",
                            p.degree,
                            field(),
                            d + 1
                        ),
                    ));
                }
            }
        }
    }
    for (name, w) in [
        ("options.snap_weight", p.snap_weight),
        ("options.velocity_weight", p.velocity_weight),
    ] {
        crate::error::require_non_negative(name, w)?;
    }
    if p.snap_weight == 0.0 && p.velocity_weight == 0.0 {
        return Err(InvalidInput::new(
            "options.snap_weight",
            "snap and velocity weights cannot both be zero",
        ));
    }
    Ok(())
}

fn joint_field(i: usize, big_m: usize) -> String {
    if i == 0 {
        "start.position_m".to_owned()
    } else if i == big_m {
        "goal.position_m".to_owned()
    } else {
        format!("waypoints[{}].position_m", i - 1)
    }
}

/// Result of the equality-only solve.
#[derive(Debug, Clone)]
pub enum EqSolve {
    /// Normalised coefficients.
    Solved(Vec<f64>),
    /// The equality rows are inconsistent (least-squares residual, m).
    Inconsistent(f64),
    /// The minimiser is not unique (a zero-cost direction satisfies all rows).
    NotUnique,
    /// Numerical failure.
    Failed(String),
}

/// The closed-form chain ([`solve`]) on a planner form, in the form's
/// coefficient layout: declined for interior timed waypoints, for free
/// joints (the closed forms need every joint position), for a non-finite
/// answer, and for every error of the closed forms (the KKT
/// solves then answer, with their own diagnostics).
pub(crate) fn closed_form(form: &Form) -> PathOutcome<Vec<f64>> {
    if !form.interior.is_empty() || form.has_free_joints() {
        return PathOutcome::Declined(Declined::NotApplicable);
    }
    let joints: Vec<[f64; 3]> = form.joints.iter().map(|j| [j.x, j.y, j.z]).collect();
    let conv = |d: &[Option<V3>; 3]| d.map(|v| v.map(|v| [v.x, v.y, v.z]));
    let p = ClosedFormProblem {
        degree: form.n,
        continuity: form.k,
        durations: &form.durations,
        joints: &joints,
        start: conv(&form.start),
        goal: conv(&form.goal),
        snap_weight: form.mu_p,
        velocity_weight: form.mu_v,
    };
    match solve(&p) {
        Ok(segs) => {
            let a = form.from_segments(&segs);
            if a.iter().all(|v| v.is_finite()) {
                PathOutcome::Solved(a)
            } else {
                PathOutcome::Declined(Declined::NonFiniteCoefficients)
            }
        }
        // The one place where the planner falls back on an error of the
        // closed forms, deliberately on every one of them: a refusal there
        // (a neighbouring ratio beyond the recursion's accuracy, a problem
        // too ill-conditioned for it, but also one that is really invalid)
        // goes to the KKT solves, which decide the form with their own
        // diagnostics (inconsistent rows, no unique solution).
        Err(e) => PathOutcome::Declined(Declined::Refused(e)),
    }
}

/// The planner's equality-only solve of `form`: the closed-form chain
/// ([`closed_form`]), else the dense KKT solve up to [`DENSE_MAX`] unknowns
/// per axis, else the sparse one. (Forms with free joints above
/// [`DENSE_MAX`] never get here: `solve.rs` refuses them, the sparse solve
/// misses their optimum.)
pub(crate) fn solve_form(form: &Form) -> EqSolve {
    match closed_form(form) {
        PathOutcome::Solved(a) => return EqSolve::Solved(a),
        PathOutcome::Declined(why) => {
            tracing::debug!(%why, "closed form declined; KKT solve");
        }
    }
    if form.nv_axis() <= DENSE_MAX {
        kkt::solve_dense(form)
    } else {
        kkt::solve_sparse(form)
    }
}

/// Cost of `form` (equality-only) for the duration refinement: the
/// closed-form chain ([`closed_form`]) when it answers with a finite cost,
/// else the dense KKT solve up to [`DENSE_MAX`] unknowns per axis; `None`
/// when neither answers (no sparse solve here: the refinement leaves larger
/// problems as allocated).
pub(crate) fn form_cost(form: &Form) -> Option<f64> {
    if let PathOutcome::Solved(a) = closed_form(form) {
        let c = form.cost(&a).0;
        if c.is_finite() {
            return Some(c);
        }
    }
    if form.nv_axis() > DENSE_MAX {
        return None;
    }
    match kkt::solve_dense(form) {
        EqSolve::Solved(a) => Some(form.cost(&a).0),
        _ => None,
    }
}
