//! Quadratic programs: the clarabel QP/SOCP with Bernstein hull constraints
//! (the equality-only problem's KKT solves are in [`super::equality::kkt`]).
//!
//! [`solve_qp`] with [`QpSpec::lazy`] builds every hull constraint (one
//! second-order cone per velocity / acceleration control point of every
//! piece, two rows per vertical-speed control point, one row per position
//! control point of every plane) as a candidate, but puts into clarabel only
//! a working set: the candidates near binding at [`QpSpec::reference`],
//! then, after each solve, every candidate the answer violates (checked
//! exactly over all of them) until none is. The result is the optimum of the
//! full QP; an infeasible relaxation proves the full QP infeasible. The
//! working-set path solves to 1e-8 and then projects exactly onto the
//! equality rows (least-norm correction), so boundary, waypoint and
//! continuity conditions hold to rounding.
//!
//! With [`QpSpec::nullspace`] (the path of the planner's
//! loop) the equality rows are not given to clarabel at all:
//! [`NullSpace`] writes the Bernstein variables of each axis as
//! `x = x_p + N z` (least-norm particular solution and orthonormal
//! null-space basis of the equality matrix, from one SVD per form), the
//! objective and every inequality row are mapped to the free variables
//! `z`, and the answer is expanded back. For case (b) that is 18 free
//! variables (three axes) instead of 42 and 24 equality rows; the QP's KKT
//! system is correspondingly smaller, and it is solved without clarabel's
//! iterative refinement (same IPM iterations, about half the time). The
//! equalities hold by construction, and the least-norm projection still
//! polishes them to rounding. A [`WorkTally`] ([`QpSpec::work`]) counts
//! QPs, solves, IPM iterations and time inside clarabel, and the dual
//! active-set solves, for the plan's report.
//!
//! With [`QpSpec::dual`] each working-set round of the null-space path goes
//! first to the dense dual active-set solver ([`super::dual`]); clarabel
//! answers only when that one reports infeasibility or fails. A
//! [`QpCache`] ([`QpSpec::cache`]) keeps what does not change between the
//! QPs of one loop: the hull candidate blocks with their mapped rows, the
//! control-point matrices, the objective without a proximal term and the
//! equality rows.
//!
//! Files by job: this module has the inputs and outputs ([`QpSpec`],
//! [`QpResult`], [`Plane`], [`HeadingRow`], [`RowTag`]), the work tally
//! ([`WorkTally`]) and the working-set loop ([`solve_qp`]); `nullspace.rs`
//! the equality elimination ([`NullSpace`]); `hull.rs` the hull candidate
//! blocks and the per-loop [`QpCache`]; `plane_rows.rs` the separating
//! planes' rows; `objective.rs` the objective and the final projection onto
//! the equality rows; `round.rs` one working-set round through the dual
//! active-set solver or clarabel.
#![allow(clippy::needless_range_loop)] // index-heavy numerics read better with indices

use std::cell::Cell;

use nalgebra::Vector3;

use super::basis::mono_to_bern;
use super::problem::{EqRow, Form};
use super::types::{ConstraintKind, SolverWork};
use crate::budget::{Budget, Interrupted};

mod hull;
mod nullspace;
mod objective;
mod plane_rows;
mod round;

pub use hull::QpCache;
use hull::{Block, CacheInner, CpCache, HullKey, map_row};
pub use nullspace::NullSpace;
use objective::{Objective, build_objective, project_equalities};
use plane_rows::PlaneRows;
use round::solve_round;

type V3 = Vector3<f64>;

/// A tally of the QP solvers' work, kept by the caller of [`solve_qp`]
/// ([`QpSpec::work`]) for the QPs of one plan and read into
/// [`crate::planner::SolverWork`]. Single-threaded (cells), no globals.
#[derive(Debug, Clone, Default)]
pub struct WorkTally {
    qps: Cell<u64>,
    solves: Cell<u64>,
    ipm_iterations: Cell<u64>,
    solver_nanos: Cell<u64>,
    dual_solves: Cell<u64>,
    dual_steps: Cell<u64>,
    dual_nanos: Cell<u64>,
}

impl WorkTally {
    /// The counts so far.
    pub fn read(&self) -> SolverWork {
        SolverWork {
            qps: self.qps.get(),
            clarabel_solves: self.solves.get(),
            ipm_iterations: self.ipm_iterations.get(),
            clarabel_time_s: self.solver_nanos.get() as f64 * 1e-9,
            dual_solves: self.dual_solves.get(),
            dual_steps: self.dual_steps.get(),
            dual_time_s: self.dual_nanos.get() as f64 * 1e-9,
        }
    }

    fn add(c: &Cell<u64>, x: u64) {
        c.set(c.get() + x);
    }

    fn qp(&self) {
        Self::add(&self.qps, 1);
    }

    fn solve(&self, iters: u32, nanos: u64) {
        Self::add(&self.solves, 1);
        Self::add(&self.ipm_iterations, u64::from(iters));
        Self::add(&self.solver_nanos, nanos);
    }

    /// One dual active-set attempt: `steps` if it answered, `None` if it
    /// fell back to clarabel.
    fn dual(&self, steps: Option<usize>, nanos: u64) {
        if let Some(steps) = steps {
            Self::add(&self.dual_solves, 1);
            Self::add(&self.dual_steps, steps as u64);
        }
        Self::add(&self.dual_nanos, nanos);
    }
}

/// Unknowns per axis up to which the dense KKT path is used.
///
/// The same bound gates the dense machinery elsewhere: [`NullSpace`] (one
/// SVD of the equality matrix) applies only up to it, and above it the QP
/// keeps the equality rows and clarabel's tighter tolerances (1e-10 instead
/// of 1e-8, no least-norm projection afterwards); equality-only problems
/// that the closed form declines go to the sparse KKT solve, and
/// `alloc::refine` leaves the durations as allocated.
pub const DENSE_MAX: usize = 240;

/// Origin of an inequality row or cone, for infeasibility reasons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowTag {
    /// Constraint kind.
    pub kind: ConstraintKind,
    /// Segment.
    pub segment: usize,
    /// Global time at the middle of the piece, s.
    pub time: f64,
    /// Obstacle index.
    pub obstacle: Option<usize>,
}

/// A separating half-space on the position control points of one piece:
/// `n . P_i >= rhs` for every control point (soft, with a slack).
#[derive(Debug, Clone)]
pub struct Plane {
    /// Segment.
    pub segment: usize,
    /// Piece bounds in normalised time.
    pub s0: f64,
    /// Piece end.
    pub s1: f64,
    /// Unit normal (pointing away from the obstacle).
    pub n: V3,
    /// Right-hand side, m.
    pub rhs: f64,
    /// Obstacle index.
    pub obstacle: usize,
}

/// A linearised heading-rate bound `lo <= g . a <= hi` (soft).
#[derive(Debug, Clone)]
pub struct HeadingRow {
    /// Sparse gradient over the global variables.
    pub cols: Vec<(usize, f64)>,
    /// Lower bound (`-inf`: none).
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Segment.
    pub segment: usize,
    /// Global time, s.
    pub time: f64,
}

/// Inputs of one QP.
#[derive(Debug, Clone)]
pub struct QpSpec<'a> {
    /// The problem.
    pub form: &'a Form,
    /// Pieces per segment for the hull constraints.
    pub pieces: usize,
    /// Horizontal speed limit (already shrunk by the internal buffer), m/s.
    pub vh: Option<f64>,
    /// Vertical speed limit, m/s.
    pub vv: Option<f64>,
    /// Acceleration limit, m/s^2.
    pub amax: Option<f64>,
    /// Obstacle planes (soft).
    pub planes: Vec<Plane>,
    /// Weight of plane slacks (per metre).
    pub plane_penalty: f64,
    /// Heading rows (soft).
    pub heading: Vec<HeadingRow>,
    /// Weight of heading slacks (per rad/s).
    pub heading_penalty: f64,
    /// Proximal weight and reference (trust region for the heading linearisation).
    pub proximal: Option<(f64, &'a [f64])>,
    /// Point (normalised coefficients) at which the initial working set of
    /// hull constraints and planes is chosen (those near binding there).
    pub reference: Option<&'a [f64]>,
    /// Working-set (lazy) constraint generation; `false` puts every hull
    /// constraint and plane into one QP.
    pub lazy: bool,
    /// Eliminate the equality rows ([`NullSpace`] of this form): the QP
    /// has only the free variables. `None`: equality rows in the QP.
    pub nullspace: Option<&'a NullSpace>,
    /// Try the dual active-set solver ([`super::dual`]) first on the
    /// working-set rounds of the null-space path (clarabel answers when it
    /// reports infeasibility or fails).
    pub dual: bool,
    /// Per-form cache shared by the QPs of one loop (`None`: build
    /// everything per call).
    pub cache: Option<&'a QpCache>,
    /// Work budget, checked before every working-set round and inside the
    /// solvers (clarabel's `time_limit` is set from its remaining time);
    /// `None`: unlimited.
    pub budget: Option<&'a Budget>,
    /// Where the work of this QP is counted (`None`: not counted).
    pub work: Option<&'a WorkTally>,
}

/// Result of a QP.
#[derive(Debug, Clone)]
pub enum QpResult {
    /// Coefficients and the total slack (m for planes + rad/s for heading).
    Solved {
        /// Normalised coefficients.
        a: Vec<f64>,
        /// Largest plane slack, m.
        plane_slack: f64,
        /// Largest heading slack, rad/s.
        heading_slack: f64,
        /// Planes binding (or violated) at the solution, without slack
        /// (0: the planes do not shape the optimum).
        binding_planes: usize,
        /// The last working-set round was answered by the dual active-set
        /// solver (else by clarabel).
        by_dual: bool,
    },
    /// Primal infeasible, with the rows carrying most of the Farkas certificate.
    Infeasible(Vec<(RowTag, f64)>),
    /// Solver failure.
    Failed(String),
    /// The budget ran out or was cancelled ([`QpSpec::budget`]).
    Interrupted(Interrupted),
}

/// Fraction of its size within which a constraint counts as near binding
/// at the reference (initial working set).
const NEAR_INITIAL: f64 = 0.01;
/// Fraction of its size within which an excluded constraint is added after
/// a solve (besides the violated ones).
const NEAR_ADD: f64 = 0.02;

/// Violation above which an excluded constraint with right-hand sides of
/// largest magnitude `b_max` is violated (and added): `1e-9 max(1, b_max)`.
fn activation_tol(b_max: f64) -> f64 {
    1e-9 * b_max.max(1.0)
}
/// Working-set rounds after which every remaining constraint is included.
const MAX_ROUNDS: usize = 12;

/// `Err` when `budget` (if any) has run out or been cancelled.
fn check(budget: Option<&Budget>) -> Result<(), Interrupted> {
    budget.map_or(Ok(()), Budget::check)
}

/// Solves the QP (equalities hard; speed and acceleration hull cones hard;
/// planes and heading rows soft).
///
/// With [`QpSpec::lazy`], the hull cones and planes enter by a working set:
/// the ones near binding at the reference first, then every one the
/// solution violates (checked exactly on all candidates), re-solving until
/// none is violated. The answer is then the optimum of the full QP: it
/// satisfies every candidate and is optimal for a relaxation. An infeasible
/// relaxation proves the full QP infeasible.
pub fn solve_qp(spec: &QpSpec) -> QpResult {
    if let Some(w) = spec.work {
        w.qp();
    }
    let form = spec.form;
    let (m, nc, nv_axis) = (form.m(), form.nc(), form.nv_axis());
    let nv = 3 * nv_axis;
    let n_head = spec.heading.len();
    let starts = form.starts();
    let ns = spec.nullspace.filter(|ns| ns.nv_axis == nv_axis);
    // Per-form cache (the hull candidates and control-point matrices do
    // not depend on the iterate), or a local one.
    let mut guard;
    let mut local = CacheInner::default();
    let inner: &mut CacheInner = match spec.cache {
        Some(c) => {
            guard = c.inner.borrow_mut();
            &mut guard
        }
        None => &mut local,
    };
    let shape = (form.n, m, nv_axis, ns.map(|ns| (ns.nv_axis, ns.nf)));
    if inner.shape != Some(shape) {
        *inner = CacheInner {
            shape: Some(shape),
            cp: CpCache {
                n: form.n,
                ..CpCache::default()
            },
            ..CacheInner::default()
        };
    }
    let CacheInner {
        cp: cache,
        hull: hull_slot,
        objective: objective_slot,
        eq_rows: eq_slot,
        pieces: piece_maps,
        ..
    } = inner;
    // Variables are the Bernstein control points b = B a of each segment
    // axis (far better conditioned than monomial coefficients).
    let bmat = mono_to_bern(form.n);
    let binv = bmat
        .clone()
        .try_inverse()
        .expect("triangular with unit diagonal");
    // Objective (upper triangle over the QP variables, scaled to unit
    // size); without a proximal term it is the same for every QP of the
    // loop and cached.
    let fresh;
    let objective: &Objective = if spec.proximal.is_some() {
        fresh = build_objective(spec, &bmat, &binv, ns);
        &fresh
    } else {
        objective_slot.get_or_insert_with(|| build_objective(spec, &bmat, &binv, ns))
    };
    let Objective {
        p: (pi, pj, pv),
        q0,
        wscale,
    } = objective;
    let wscale = *wscale;
    // Equalities: the rows (for the final projection), and over the
    // Bernstein variables when the QP keeps them (no null space).
    let rows: &[EqRow] = eq_slot.get_or_insert_with(|| form.equality_rows());
    let mut eq_rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
    if ns.is_none() {
        for axis in 0..3 {
            for row in rows {
                let cols: Vec<(usize, f64)> = row
                    .cols
                    .iter()
                    .map(|&(c, v)| (axis * nv_axis + c, v))
                    .collect();
                eq_rows.push((map_row(&binv, nc, nv, &cols), row.rhs[axis]));
            }
        }
    }
    // Candidate blocks: vertical speed, horizontal speed, acceleration
    // (cached per form and limits); the plane rows are apart (`PlaneRows`).
    let mk = |rows: Vec<Vec<(usize, f64)>>, b: Vec<f64>, soc, tag, size| {
        // mapped to the Bernstein variables when first activated
        Block {
            rows,
            mapped: Vec::new(),
            reduced: Vec::new(),
            b,
            soc,
            tag,
            size,
        }
    };
    // (the fixed joints' box: a free joint has no position yet)
    let scale = form.fixed_joint_scale();
    let planes = PlaneRows::new(
        form,
        &starts,
        &spec.planes,
        piece_maps,
        cache,
        &binv,
        ns,
        scale,
    );
    let npr = planes.planes() * planes.per_plane();
    let key = HullKey {
        pieces: spec.pieces.max(1),
        limits: [spec.vh, spec.vv, spec.amax].map(|l| l.map(f64::to_bits)),
    };
    if hull_slot.as_ref().is_none_or(|(k, _)| *k != key) {
        let mut hull: Vec<Block> = Vec::new();
        let pieces = spec.pieces.max(1);
        let piece_bounds: Vec<(f64, f64)> = (0..pieces)
            .map(|p| (p as f64 / pieces as f64, (p + 1) as f64 / pieces as f64))
            .collect();
        if let Some(vv) = spec.vv {
            for seg in 0..m {
                if let Err(i) = check(spec.budget) {
                    return QpResult::Interrupted(i);
                }
                let t = form.durations[seg];
                for &(s0, s1) in &piece_bounds {
                    let cp = cache.get(1, s0, s1);
                    let tag = RowTag {
                        kind: ConstraintKind::VerticalSpeed,
                        segment: seg,
                        time: starts[seg] + 0.5 * (s0 + s1) * t,
                        obstacle: None,
                    };
                    for r in 0..cp.nrows() {
                        let cols: Vec<(usize, f64)> = (0..nc)
                            .map(|k| (form.idx(2, seg, k), cp[(r, k)] / t))
                            .collect();
                        let neg: Vec<(usize, f64)> = cols.iter().map(|&(c, v)| (c, -v)).collect();
                        hull.push(mk(vec![cols, neg], vec![vv, vv], false, tag, vv));
                    }
                }
            }
        }
        for (lim, order, axes) in [(spec.vh, 1usize, 2usize), (spec.amax, 2usize, 3usize)] {
            let Some(lim) = lim else { continue };
            let kind = if order == 1 {
                ConstraintKind::HorizontalSpeed
            } else {
                ConstraintKind::Acceleration
            };
            for seg in 0..m {
                if let Err(i) = check(spec.budget) {
                    return QpResult::Interrupted(i);
                }
                let t = form.durations[seg];
                let sc = t.powi(order as i32);
                for &(s0, s1) in &piece_bounds {
                    let cp = cache.get(order, s0, s1);
                    let tag = RowTag {
                        kind,
                        segment: seg,
                        time: starts[seg] + 0.5 * (s0 + s1) * t,
                        obstacle: None,
                    };
                    for r in 0..cp.nrows() {
                        let mut rws = vec![Vec::new()];
                        let mut b = vec![lim];
                        for axis in 0..axes {
                            rws.push(
                                (0..nc)
                                    .map(|k| (form.idx(axis, seg, k), -cp[(r, k)] / sc))
                                    .collect(),
                            );
                            b.push(0.0);
                        }
                        hull.push(mk(rws, b, true, tag, lim));
                    }
                }
            }
        }
        *hull_slot = Some((key, hull));
    }
    let hull = &mut hull_slot.as_mut().expect("filled above").1;
    let mut cands: Vec<&mut Block> = hull.iter_mut().collect();
    // Initial working set: the plane rows, then the hull blocks.
    let mut viol = Vec::new();
    let mut active: Vec<bool> = match (spec.lazy, spec.reference) {
        (false, _) => vec![true; npr + cands.len()],
        (true, Some(aref)) => {
            planes.measure(form, aref, &mut viol);
            viol.iter()
                .map(|&v| v > -NEAR_INITIAL * planes.size)
                .chain(
                    cands
                        .iter()
                        .map(|c| c.measure(aref) > -NEAR_INITIAL * c.size),
                )
                .collect()
        }
        (true, None) => vec![false; npr + cands.len()],
    };
    let mut round = 0usize;
    loop {
        if let Some(b) = spec.budget
            && let Err(i) = b.check()
        {
            return QpResult::Interrupted(i);
        }
        round += 1;
        if round > MAX_ROUNDS {
            active.iter_mut().for_each(|v| *v = true);
        }
        for (k, (c, &on)) in cands.iter_mut().zip(&active[npr..]).enumerate() {
            if !on {
                continue;
            }
            if k.is_multiple_of(1024)
                && let Err(i) = check(spec.budget)
            {
                return QpResult::Interrupted(i);
            }
            if c.mapped.is_empty() {
                c.mapped = c.rows.iter().map(|r| map_row(&binv, nc, nv, r)).collect();
            }
            if let Some(ns) = ns
                && c.reduced.is_empty()
            {
                c.reduced = c
                    .mapped
                    .iter()
                    .zip(&c.b)
                    .map(|(cols, &rhs)| ns.map(cols, rhs))
                    .collect();
            }
        }
        let res = solve_round(
            spec,
            &planes,
            &cands,
            &active,
            &eq_rows,
            (pi, pj, pv),
            q0,
            wscale,
            &binv,
            n_head,
            ns,
        );
        let (a, plane_slack, heading_slack, by_dual) = match res {
            Ok(v) => v,
            Err(other) => return other,
        };
        if let Err(i) = check(spec.budget) {
            return QpResult::Interrupted(i);
        }
        let mut added = false;
        planes.measure(form, &a, &mut viol);
        for (k, (&v, on)) in viol.iter().zip(active.iter_mut()).enumerate() {
            if *on {
                continue;
            }
            let tol = planes.tol(k / planes.per_plane());
            if v > tol || v > -NEAR_ADD * planes.size {
                *on = true;
                added |= v > tol;
            }
        }
        for (c, on) in cands.iter().zip(active[npr..].iter_mut()) {
            if *on {
                continue;
            }
            let v = c.measure(&a);
            let tol = activation_tol(c.b.iter().fold(0.0_f64, |m, x| m.max(x.abs())));
            if v > tol || v > -NEAR_ADD * c.size {
                *on = true;
                added |= v > tol;
            }
        }
        if !added {
            let mut a = a;
            if spec.lazy && nv_axis <= DENSE_MAX {
                project_equalities(rows, nv_axis, &mut a);
            }
            // (`viol` is from before the projection, which moves the
            // iterate by the solver's tolerance, far below 1e-7 of the size)
            let binding_planes = viol.iter().filter(|&&v| v > -1e-7 * planes.size).count();
            return QpResult::Solved {
                a,
                plane_slack,
                heading_slack,
                binding_planes,
                by_dual,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::basis::control_point_matrix;
    use crate::planner::equality::{EqSolve, kkt::solve_dense as solve_equality_dense};
    use nalgebra::{DMatrix, DVector};

    /// Case (a)'s authors' setup without the ball, with two hand-made
    /// separating planes (soft) on the middle pieces.
    fn case_a_form() -> Form {
        Form {
            n: 6,
            k: 2,
            durations: vec![3.0],
            joints: vec![V3::zeros(), V3::new(1.0, 1.0, 1.0)],
            start: [Some(V3::zeros()), None, None],
            goal: [Some(V3::zeros()), None, None],
            interior: Vec::new(),
            mu_p: 1.0,
            mu_v: 1.0,
        }
    }

    fn spec<'a>(form: &'a Form, reference: &'a [f64], lazy: bool) -> QpSpec<'a> {
        let n = V3::new(1.0, -1.0, 0.0).normalize();
        let planes = [(0.375, 0.5), (0.5, 0.625)]
            .iter()
            .map(|&(s0, s1)| Plane {
                segment: 0,
                s0,
                s1,
                n,
                rhs: 0.2,
                obstacle: 0,
            })
            .collect();
        QpSpec {
            form,
            pieces: 32,
            vh: Some(0.8),
            vv: Some(0.5),
            amax: Some(1.5),
            planes,
            plane_penalty: 1e3,
            heading: Vec::new(),
            heading_penalty: 0.0,
            proximal: None,
            reference: Some(reference),
            lazy,
            nullspace: None,
            dual: false,
            cache: None,
            budget: None,
            work: None,
        }
    }

    #[test]
    fn working_set_reaches_the_full_qp_optimum() {
        let form = case_a_form();
        let EqSolve::Solved(seed) = solve_equality_dense(&form) else {
            panic!("seed")
        };
        let solved = |lazy| match solve_qp(&spec(&form, &seed, lazy)) {
            QpResult::Solved { a, .. } => a,
            o => panic!("lazy {lazy}: {o:?}"),
        };
        let full = solved(false);
        let lazy = solved(true);
        let (cf, _) = form.cost(&full);
        let (cl, _) = form.cost(&lazy);
        // same optimum of the same convex QP (solver tolerances apart)
        assert!(
            (cf - cl).abs() <= 1e-6 * cf,
            "full {cf} vs working set {cl}"
        );
        let scale = full.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
        let dev = full
            .iter()
            .zip(&lazy)
            .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(dev <= 1e-4 * scale, "coefficients differ by {dev}");
        // the limits are binding (the test is not vacuous): the seed breaks them
        let (c0, _) = form.cost(&seed);
        assert!(cl > c0 * (1.0 + 1e-3), "seed {c0} vs constrained {cl}");
        // every hull constraint holds on the working-set answer: control
        // points of the velocity on every piece within the limits
        for p in 0..32 {
            let (s0, s1) = (p as f64 / 32.0, (p + 1) as f64 / 32.0);
            let cp = control_point_matrix(6, 1, s0, s1);
            let v = |axis: usize| &cp * DVector::from_column_slice(form.coeffs(&lazy, axis, 0));
            let (vx, vy, vz) = (v(0), v(1), v(2));
            for r in 0..cp.nrows() {
                let h = (vx[r].powi(2) + vy[r].powi(2)).sqrt() / 3.0;
                assert!(h <= 0.8 * (1.0 + 1e-7), "piece {p}: {h}");
                assert!(vz[r].abs() / 3.0 <= 0.5 * (1.0 + 1e-7), "piece {p}");
            }
        }
        // equalities hold to rounding after the projection
        for row in form.equality_rows() {
            for axis in 0..3 {
                let v: f64 = row.cols.iter().map(|&(c, w)| w * lazy[axis * 7 + c]).sum();
                assert!((v - row.rhs[axis]).abs() < 1e-12, "{:?}", row.tag);
            }
        }
    }

    /// A three-segment C3 degree-7 form with rest ends and an interior
    /// timed waypoint (zero-snap directions removed by the rows).
    fn three_segment_form() -> Form {
        let z = Some(V3::zeros());
        Form {
            n: 7,
            k: 3,
            durations: vec![1.5, 2.0, 1.2],
            joints: vec![
                V3::zeros(),
                V3::new(1.0, 0.5, 0.2),
                V3::new(2.0, -0.3, 0.4),
                V3::new(3.0, 0.0, 0.0),
            ],
            start: [z, z, z],
            goal: [z, z, z],
            interior: vec![super::super::problem::Interior {
                segment: 1,
                s: 0.4,
                position: V3::new(1.5, 0.6, 0.5),
                waypoint: 0,
            }],
            mu_p: 1.0,
            mu_v: 0.0,
        }
    }

    /// `x_p + N z` meets every equality row (in monomial coefficients,
    /// after the Bernstein -> monomial map) for any `z`, and `N` is
    /// orthonormal with the expected dimension.
    #[test]
    fn null_space_parametrises_the_equalities() {
        for form in [case_a_form(), three_segment_form()] {
            let ns = NullSpace::new(&form).expect("full row rank");
            let rows = form.equality_rows();
            assert_eq!(ns.free_per_axis(), form.nv_axis() - rows.len());
            let ntn = ns.basis.transpose() * &ns.basis;
            let eye = DMatrix::<f64>::identity(ns.nf, ns.nf);
            assert!((ntn - eye).amax() < 1e-12);
            let binv = mono_to_bern(form.n).try_inverse().unwrap();
            let nc = form.nc();
            for trial in 0..3 {
                let z: Vec<f64> = (0..3 * ns.nf)
                    .map(|i| ((i * 7 + trial * 13) % 11) as f64 - 5.0)
                    .collect();
                let x = ns.expand(&z);
                let mut a = vec![0.0; x.len()];
                for blk in 0..x.len() / nc {
                    let o = blk * nc;
                    let ab = &binv * DVector::from_column_slice(&x[o..o + nc]);
                    a[o..o + nc].copy_from_slice(ab.as_slice());
                }
                let scale = a.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
                for row in &rows {
                    for axis in 0..3 {
                        let v: f64 = row
                            .cols
                            .iter()
                            .map(|&(c, w)| w * a[axis * form.nv_axis() + c])
                            .sum();
                        assert!(
                            (v - row.rhs[axis]).abs() < 1e-10 * scale,
                            "{:?} axis {axis}: {v} vs {}",
                            row.tag,
                            row.rhs[axis]
                        );
                    }
                }
            }
        }
    }

    /// The plane rows written from the piece maps against the generic path
    /// (the row over monomial coefficients, mapped to the Bernstein
    /// variables, then to the free variables), and their violations
    /// against the curve: a Bezier curve passes through its first and last
    /// control points, so rows 0 and n measure `rhs - n . p(s0)` and
    /// `rhs - n . p(s1)`.
    #[test]
    fn plane_rows_match_the_generic_mapping_and_the_curve() {
        for form in [case_a_form(), three_segment_form()] {
            let ns = NullSpace::new(&form).expect("full row rank");
            let (nc, nv) = (form.nc(), 3 * form.nv_axis());
            let binv = mono_to_bern(form.n).try_inverse().unwrap();
            let planes: Vec<Plane> = (0..form.m())
                .flat_map(|seg| {
                    [(0.0, 0.25), (0.375, 0.5), (0.75, 1.0)]
                        .into_iter()
                        .map(move |(s0, s1)| Plane {
                            segment: seg,
                            s0,
                            s1,
                            n: V3::new(0.3 + 0.1 * seg as f64, -0.8, 0.0).normalize(),
                            rhs: 0.1 * seg as f64 - 0.2,
                            obstacle: seg % 2,
                        })
                })
                .collect();
            let EqSolve::Solved(a) = solve_equality_dense(&form) else {
                panic!("seed")
            };
            for with_ns in [false, true] {
                let nsr = with_ns.then_some(&ns);
                let mut maps = plane_rows::PieceMaps::default();
                let mut cp = CpCache {
                    n: form.n,
                    ..CpCache::default()
                };
                let rows = PlaneRows::new(
                    &form,
                    &form.starts(),
                    &planes,
                    &mut maps,
                    &mut cp,
                    &binv,
                    nsr,
                    1.0,
                );
                let mut viol = Vec::new();
                rows.measure(&form, &a, &mut viol);
                assert_eq!(viol.len(), planes.len() * nc);
                for (i, pl) in planes.iter().enumerate() {
                    let cpm = control_point_matrix(form.n, 0, pl.s0, pl.s1);
                    for r in 0..nc {
                        let mut mono: Vec<(usize, f64)> = Vec::new();
                        for axis in 0..3 {
                            for k in 0..nc {
                                mono.push((
                                    form.idx(axis, pl.segment, k),
                                    -pl.n[axis] * cpm[(r, k)],
                                ));
                            }
                        }
                        let bern = map_row(&binv, nc, nv, &mono);
                        let (want, want_rhs) = match nsr {
                            Some(ns) => ns.map(&bern, -pl.rhs),
                            None => (bern, -pl.rhs),
                        };
                        let mut got = Vec::new();
                        let got_rhs =
                            rows.row(&form, i, r, nsr.map(|ns| ns.nf), |c, v| got.push((c, v)));
                        let dense = |cols: &[(usize, f64)]| {
                            let mut d = vec![0.0; nv];
                            for &(c, v) in cols {
                                d[c] += v;
                            }
                            d
                        };
                        let (dg, dw) = (dense(&got), dense(&want));
                        for (x, y) in dg.iter().zip(&dw) {
                            assert!((x - y).abs() < 1e-12, "plane {i} row {r}: {x} vs {y}");
                        }
                        assert!((got_rhs - want_rhs).abs() < 1e-12 * want_rhs.abs().max(1.0));
                        // violation = rhs - n . P_r = -(b - A a) over monomials
                        let direct = pl.rhs + mono.iter().map(|&(c, v)| v * a[c]).sum::<f64>();
                        assert!((viol[i * nc + r] - direct).abs() < 1e-12);
                    }
                    let seg_pos = |s: f64| {
                        V3::from_fn(|axis, _| {
                            crate::trajectory::poly::eval(form.coeffs(&a, axis, pl.segment), s)
                        })
                    };
                    for (r, s) in [(0, pl.s0), (form.n, pl.s1)] {
                        let curve = pl.rhs - pl.n.dot(&seg_pos(s));
                        assert!(
                            (viol[i * nc + r] - curve).abs() < 1e-12,
                            "plane {i} control point {r}: {} vs {curve}",
                            viol[i * nc + r]
                        );
                    }
                }
            }
        }
    }

    /// The QP over the free variables has the same optimum as the QP with
    /// the equality rows (independent paths to one convex optimum), with
    /// binding limits and planes.
    #[test]
    fn null_space_qp_matches_the_equality_row_qp() {
        let form3 = three_segment_form();
        for form in [case_a_form(), form3] {
            let EqSolve::Solved(seed) = solve_equality_dense(&form) else {
                panic!("seed")
            };
            let ns = NullSpace::new(&form).unwrap();
            let mut sp = spec(&form, &seed, true);
            if form.m() > 1 {
                sp.planes.clear();
                sp.vh = Some(0.9 * sampled_peak_horizontal_speed(&form, &seed));
                sp.vv = None;
                sp.amax = None;
            }
            let with_rows = match solve_qp(&sp) {
                QpResult::Solved { a, .. } => a,
                QpResult::Infeasible(_) => panic!("m = {}: infeasible", form.m()),
                QpResult::Failed(s) => panic!("{s}"),
                QpResult::Interrupted(i) => panic!("{i}"),
            };
            sp.nullspace = Some(&ns);
            let reduced = match solve_qp(&sp) {
                QpResult::Solved { a, .. } => a,
                QpResult::Infeasible(_) => panic!("m = {}: infeasible", form.m()),
                QpResult::Failed(s) => panic!("{s}"),
                QpResult::Interrupted(i) => panic!("{i}"),
            };
            let (c0, _) = form.cost(&seed);
            let (cr, _) = form.cost(&with_rows);
            let (cn, _) = form.cost(&reduced);
            assert!(cr > c0 * (1.0 + 1e-3), "limits bind: seed {c0} vs {cr}");
            assert!((cr - cn).abs() <= 1e-6 * cr, "rows {cr} vs null space {cn}");
            let scale = with_rows.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
            let dev = with_rows
                .iter()
                .zip(&reduced)
                .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(dev <= 1e-4 * scale, "coefficients differ by {dev}");
            for row in form.equality_rows() {
                for axis in 0..3 {
                    let v: f64 = row
                        .cols
                        .iter()
                        .map(|&(c, w)| w * reduced[axis * form.nv_axis() + c])
                        .sum();
                    assert!((v - row.rhs[axis]).abs() < 1e-12 * scale.max(1.0));
                }
            }
        }
    }

    /// No freedom left (as many rows as unknowns): the elimination
    /// declines; with freedom it keeps `nv_axis - rows` variables.
    /// The largest horizontal speed of `a` over 201 samples per segment
    /// (90 % of it makes a binding limit), m/s.
    fn sampled_peak_horizontal_speed(form: &Form, a: &[f64]) -> f64 {
        let mut peak = 0.0_f64;
        for seg in 0..form.m() {
            for q in 0..=200 {
                let sq = q as f64 / 200.0;
                let d = |axis| {
                    crate::trajectory::poly::eval_derivative(form.coeffs(a, axis, seg), 1, sq)
                        / form.durations[seg]
                };
                peak = peak.max(d(0).hypot(d(1)));
            }
        }
        peak
    }

    /// The dual active-set solver (tangent cuts for the speed and
    /// acceleration cones) against clarabel on the same null-space QPs:
    /// case (a)'s form with planes, three cone families and a binding
    /// acceleration limit, and the three-segment form with 90 % of the
    /// seed's peak horizontal speed. Same optimum to 1e-7 and the dual
    /// solver really answered.
    #[test]
    fn dual_active_set_matches_clarabel_on_null_space_qps() {
        for form in [case_a_form(), three_segment_form()] {
            let EqSolve::Solved(seed) = solve_equality_dense(&form) else {
                panic!("seed")
            };
            let ns = NullSpace::new(&form).unwrap();
            let mut sp = spec(&form, &seed, true);
            sp.nullspace = Some(&ns);
            if form.m() > 1 {
                sp.planes.clear();
                sp.vh = Some(0.9 * sampled_peak_horizontal_speed(&form, &seed));
                sp.vv = None;
                sp.amax = None;
            }
            let solve = |sp: &QpSpec| match solve_qp(sp) {
                QpResult::Solved { a, by_dual, .. } => (a, by_dual),
                o => panic!("m = {}: {o:?}", form.m()),
            };
            let (ac, by_c) = solve(&sp);
            sp.dual = true;
            let (ad, by_d) = solve(&sp);
            assert!(!by_c && by_d, "m = {}: solver choice", form.m());
            let (c0, _) = form.cost(&seed);
            let (cc, _) = form.cost(&ac);
            let (cd, _) = form.cost(&ad);
            assert!(cc > c0 * (1.0 + 1e-3), "limits bind: seed {c0} vs {cc}");
            assert!((cc - cd).abs() <= 1e-7 * cc, "clarabel {cc} vs dual {cd}");
            let scale = ac.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
            let dev = ac
                .iter()
                .zip(&ad)
                .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(dev <= 1e-5 * scale, "coefficients differ by {dev}");
        }
    }

    #[test]
    fn null_space_declines_without_freedom() {
        let z = Some(V3::zeros());
        let mut form = case_a_form();
        form.n = 5;
        form.start = [z, z, None];
        form.goal = [z, z, None];
        assert_eq!(form.equality_rows().len(), form.nv_axis());
        assert!(NullSpace::new(&form).is_none());
        form.goal = [z, None, None];
        assert_eq!(NullSpace::new(&form).map(|n| n.nf), Some(1));
    }
}
