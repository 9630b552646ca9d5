//! One working-set round of a QP: the rows in triplet form ([`Rows`]), the
//! solve through the dual active-set solver ([`solve_round_dual`], on the
//! null-space path) or clarabel ([`solve_round`], with its [`settings`]).
#![allow(clippy::needless_range_loop)] // index-heavy numerics read better with indices

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use super::super::dual;
use super::super::types::ConstraintKind;
use super::hull::{Block, map_row};
use super::plane_rows::PlaneRows;
use super::{DENSE_MAX, NullSpace, QpResult, QpSpec, RowTag, check};
use crate::budget::Budget;

/// clarabel settings: tolerance `tol`; `refine` keeps clarabel's iterative
/// refinement of each KKT solve (off on the null-space path: the reduced
/// system is small and the same number of IPM iterations reaches the same
/// tolerances in about half the time, measured; the equality projection
/// and the exact certificate follow either way).
/// A `budget` with a deadline sets clarabel's `time_limit` to the time
/// left (none otherwise: the default, unlimited).
pub(super) fn settings(
    tol: f64,
    refine: bool,
    budget: Option<&Budget>,
) -> clarabel::solver::DefaultSettings<f64> {
    let mut b = DefaultSettingsBuilder::default();
    if let Some(left) = budget.and_then(Budget::remaining) {
        b.time_limit(left.as_secs_f64());
    }
    b.verbose(false)
        .max_iter(200)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_infeas_abs(tol)
        .tol_infeas_rel(tol)
        .iterative_refinement_enable(refine)
        .build()
        .expect("static clarabel settings are valid")
}

/// Constraint rows in triplet form, with their origins.
#[derive(Default)]
pub(super) struct Rows {
    pub(super) ai: Vec<usize>,
    pub(super) aj: Vec<usize>,
    pub(super) av: Vec<f64>,
    pub(super) b: Vec<f64>,
    pub(super) tags: Vec<Option<RowTag>>,
}

impl Rows {
    pub(super) fn push(
        &mut self,
        cols: &[(usize, f64)],
        extra: Option<(usize, f64)>,
        rhs: f64,
        tag: Option<RowTag>,
    ) {
        let r = self.b.len();
        for &(c, v) in cols.iter().chain(extra.iter()) {
            self.ai.push(r);
            self.aj.push(c);
            self.av.push(v);
        }
        self.b.push(rhs);
        self.tags.push(tag);
    }
}

pub(super) type Triplets<'a> = (&'a [usize], &'a [usize], &'a [f64]);

/// One solve of the equalities, the heading rows and the active candidate
/// blocks (dual active set first when [`QpSpec::dual`] applies, else or
/// then clarabel): `Ok((a, largest plane slack, largest heading slack,
/// answered by the dual solver))`.
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_round(
    spec: &QpSpec,
    planes: &PlaneRows,
    cands: &[&mut Block],
    active: &[bool],
    eq_rows: &[(Vec<(usize, f64)>, f64)],
    p_trip: Triplets,
    q0: &[f64],
    wscale: f64,
    binv: &DMatrix<f64>,
    n_head: usize,
    ns: Option<&NullSpace>,
) -> Result<(Vec<f64>, f64, f64, bool), QpResult> {
    let form = spec.form;
    let (m, nc) = (form.m(), form.nc());
    // Columns of the QP's own variables (free variables with `ns`).
    let nv = q0.len();
    // Columns of the Bernstein variables the rows are written in.
    let nvb = 3 * form.nv_axis();
    // `active`: the plane rows (`per` per plane), then the hull blocks.
    let per = planes.per_plane();
    let (plane_active, active) = active.split_at(planes.planes() * per);
    // Slack columns: one per active plane, then one per heading row.
    let mut plane_col = vec![usize::MAX; planes.planes()];
    let mut n_plane = 0;
    for (i, rows) in plane_active.chunks(per.max(1)).enumerate() {
        if rows.iter().any(|&on| on) {
            plane_col[i] = nv + n_plane;
            n_plane += 1;
        }
    }
    let nx = nv + n_plane + n_head;
    let mut q = q0.to_vec();
    q.resize(nx, 0.0);
    for i in 0..n_plane {
        q[nv + i] = spec.plane_penalty / wscale;
    }
    for i in 0..n_head {
        q[nv + n_plane + i] = spec.heading_penalty / wscale;
    }
    check(spec.budget).map_err(QpResult::Interrupted)?;
    let p = CscMatrix::new_from_triplets(
        nx,
        nx,
        p_trip.0.to_vec(),
        p_trip.1.to_vec(),
        p_trip.2.to_vec(),
    );
    let mut rw = Rows::default();
    // (slack column, row) of every `slack >= 0` row
    let mut slack_bounds: Vec<(usize, usize)> = Vec::new();
    let mapr = |cols: &[(usize, f64)], rhs: f64| match ns {
        Some(ns) => ns.map(cols, rhs),
        None => (cols.to_vec(), rhs),
    };
    let neq = if ns.is_some() { 0 } else { eq_rows.len() };
    if ns.is_none() {
        for (cols, rhs) in eq_rows {
            rw.push(cols, None, *rhs, None);
        }
    }
    let mut cones = vec![SupportedConeT::ZeroConeT(neq)];
    let n0 = neq;
    let nf = ns.map(|ns| ns.nf);
    for (k, _) in plane_active.iter().enumerate().filter(|(_, on)| **on) {
        let (i, r) = (k / per, k % per);
        let row = rw.b.len();
        let rhs = planes.row(form, i, r, nf, |c, v| {
            rw.ai.push(row);
            rw.aj.push(c);
            rw.av.push(v);
        });
        rw.push(&[], Some((plane_col[i], -1.0)), rhs, Some(planes.tag(i)));
    }
    for (c, &on) in cands.iter().zip(active) {
        if !on || c.soc {
            continue;
        }
        for (cols, rhs) in c.rows_for(ns.is_some()) {
            rw.push(cols, None, rhs, Some(c.tag));
        }
    }
    for &col in plane_col.iter().filter(|&&c| c != usize::MAX) {
        slack_bounds.push((col, rw.b.len()));
        rw.push(&[(col, -1.0)], None, 0.0, None);
    }
    for (i, h) in spec.heading.iter().enumerate() {
        let tag = RowTag {
            kind: ConstraintKind::HeadingRate,
            segment: h.segment,
            time: h.time,
            obstacle: None,
        };
        let sl = (nv + n_plane + i, -1.0);
        let cols = map_row(binv, nc, nvb, &h.cols);
        let (hc, hi) = mapr(&cols, h.hi);
        rw.push(&hc, Some(sl), hi, Some(tag));
        if h.lo.is_finite() {
            let neg: Vec<(usize, f64)> = cols.iter().map(|&(c, v)| (c, -v)).collect();
            let (nc_, nlo) = mapr(&neg, -h.lo);
            rw.push(&nc_, Some(sl), nlo, Some(tag));
        }
        slack_bounds.push((sl.0, rw.b.len()));
        rw.push(&[sl], None, 0.0, None);
    }
    let nn = rw.b.len() - n0;
    if nn > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(nn));
    }
    for (c, &on) in cands.iter().zip(active) {
        if !on || !c.soc {
            continue;
        }
        for (cols, rhs) in c.rows_for(ns.is_some()) {
            rw.push(cols, None, rhs, Some(c.tag));
        }
        cones.push(SupportedConeT::SecondOrderConeT(c.rows.len()));
    }
    let Rows {
        ai,
        aj,
        av,
        b,
        tags,
    } = rw;
    let nrows = b.len();
    let post = |x: &[f64]| {
        let plane_slack = x[nv..nv + n_plane].iter().fold(0.0_f64, |m, v| m.max(*v));
        let heading_slack = x[nv + n_plane..].iter().fold(0.0_f64, |m, v| m.max(*v));
        let xb = match ns {
            Some(ns) => ns.expand(&x[..nv]),
            None => x[..nv].to_vec(),
        };
        let mut a = vec![0.0; nvb];
        for blk in 0..3 * m {
            let o = blk * nc;
            let ab = binv * DVector::from_column_slice(&xb[o..o + nc]);
            a[o..o + nc].copy_from_slice(ab.as_slice());
        }
        (a, plane_slack, heading_slack)
    };
    if let Some(b) = spec.budget {
        b.check().map_err(QpResult::Interrupted)?;
    }
    if spec.dual && spec.lazy && ns.is_some() && neq == 0 {
        let t0 = std::time::Instant::now();
        let out = solve_round_dual(
            spec.budget,
            nx,
            nv,
            p_trip,
            &q,
            (&ai, &aj, &av),
            &b,
            &cones,
            slack_bounds,
        );
        let steps = match &out {
            dual::DualOutcome::Solved { steps, .. } => Some(*steps),
            _ => None,
        };
        if let Some(w) = spec.work {
            w.dual(steps, t0.elapsed().as_nanos() as u64);
        }
        match out {
            dual::DualOutcome::Solved { x, .. } => {
                let (a, ps, hs) = post(&x);
                return Ok((a, ps, hs, true));
            }
            dual::DualOutcome::Interrupted(i) => return Err(QpResult::Interrupted(i)),
            _ => {}
        }
    }
    check(spec.budget).map_err(QpResult::Interrupted)?;
    let a = CscMatrix::new_from_triplets(nrows, nx, ai, aj, av);
    let mut solver = None;
    // The working-set path polishes the equalities afterwards (see
    // `project_equalities`), so 1e-8 suffices there.
    let tols = if spec.lazy && form.nv_axis() <= DENSE_MAX {
        [1e-8, 1e-7]
    } else {
        [1e-10, 1e-8]
    };
    for tol in tols {
        if let Some(b) = spec.budget {
            b.check().map_err(QpResult::Interrupted)?;
        }
        let t0 = std::time::Instant::now();
        let Ok(mut s) = DefaultSolver::new(
            &p,
            &q,
            &a,
            &b,
            &cones,
            settings(tol, ns.is_none(), spec.budget),
        ) else {
            return Err(QpResult::Failed(
                "clarabel rejected the problem data".into(),
            ));
        };
        if let Some(b) = spec.budget {
            // The set-up above (ordering and symbolic factorisation of the
            // KKT matrix) is one uninterruptible stretch and the first
            // factorisation and iteration another: check in between.
            b.check().map_err(QpResult::Interrupted)?;
            // Then checked at every interior-point iteration (cancellation;
            // the deadline is also its `time_limit`).
            let b = b.clone();
            s.set_termination_callback(move |_| b.check().is_err());
        }
        s.solve();
        if let Some(w) = spec.work {
            w.solve(s.solution.iterations, t0.elapsed().as_nanos() as u64);
        }
        let done = matches!(
            s.solution.status,
            SolverStatus::Solved
                | SolverStatus::AlmostSolved
                | SolverStatus::PrimalInfeasible
                | SolverStatus::AlmostPrimalInfeasible
        );
        solver = Some(s);
        if done {
            break;
        }
    }
    // (a clarabel stop at its time limit is an interruption, not a failure)
    if let Some(b) = spec.budget {
        b.check().map_err(QpResult::Interrupted)?;
    }
    let solver = solver.expect("at least one attempt");
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let x = &sol.x;
            if x.iter().any(|v| !v.is_finite()) {
                return Err(QpResult::Failed(
                    "clarabel returned non-finite values".into(),
                ));
            }
            let (a, ps, hs) = post(x);
            Ok((a, ps, hs, false))
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            let z = &sol.z;
            let zmax = z.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let mut tagged: Vec<(RowTag, f64)> = Vec::new();
            let eq_weight = z[..neq].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            for (r, tag) in tags.iter().enumerate() {
                if let Some(tag) = tag
                    && z[r].abs() > 1e-3 * zmax
                {
                    tagged.push((*tag, z[r].abs() / zmax));
                }
            }
            if tagged.is_empty() && (eq_weight > 0.0 || ns.is_some()) {
                tagged.push((
                    RowTag {
                        kind: ConstraintKind::Equality,
                        segment: 0,
                        time: 0.0,
                        obstacle: None,
                    },
                    1.0,
                ));
            }
            Err(QpResult::Infeasible(tagged))
        }
        s => Err(QpResult::Failed(format!(
            "clarabel stopped with status {s:?}"
        ))),
    }
}

/// Relative regularisation of the slack columns (zero Hessian) for the
/// dual active-set solver, which needs a positive definite Hessian.
pub(super) const DUAL_SLACK_REG: f64 = 1e-8;
/// Feasibility tolerance of linear rows in the dual active-set solver
/// (relative to `max(1, |b|)`; the working-set test adds rows above 1e-9).
pub(super) const DUAL_LIN_TOL: f64 = 1e-10;
/// Cone tolerance of the dual active-set solver (relative to
/// `max(1, |limit|)`), well inside the 1e-6 limit buffer of the planner.
pub(super) const DUAL_CONE_TOL: f64 = 1e-9;

/// The round's QP (no equality rows: the null-space path) through the dual
/// active-set solver; anything but `Solved` sends the caller to clarabel.
/// `slack_bounds`: (slack column, row) of the `slack >= 0` rows.
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_round_dual(
    budget: Option<&Budget>,
    nx: usize,
    nv: usize,
    p_trip: Triplets,
    q: &[f64],
    a_trip: Triplets,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    mut slack_bounds: Vec<(usize, usize)>,
) -> dual::DualOutcome {
    let mut n_lin = 0;
    let mut socs = Vec::new();
    for c in cones {
        match c {
            SupportedConeT::ZeroConeT(0) => {}
            SupportedConeT::NonnegativeConeT(k) if socs.is_empty() => n_lin += k,
            SupportedConeT::SecondOrderConeT(k) if *k >= 2 => socs.push(*k),
            _ => return dual::DualOutcome::Failed("unsupported cone layout"),
        }
    }
    // Slack columns first: their `slack >= 0` rows then enter the active
    // set in column order without a single rotation (the Hessian is block
    // diagonal, so `J = L^-T` is diagonal on the slack block).
    let ns = nx - nv;
    let col = |j: usize| if j >= nv { j - nv } else { j + ns };
    let mut p = vec![0.0; nx * nx];
    for ((&i, &j), &v) in p_trip.0.iter().zip(p_trip.1).zip(p_trip.2) {
        let (i, j) = (col(i), col(j));
        p[j * nx + i] += v;
        if i != j {
            p[i * nx + j] += v;
        }
    }
    let dmax = (ns..nx).map(|i| p[i * nx + i]).fold(0.0_f64, f64::max);
    for i in 0..ns {
        p[i * nx + i] += DUAL_SLACK_REG * dmax.max(1e-300);
    }
    let mut a = vec![0.0; b.len() * nx];
    for ((&i, &j), &v) in a_trip.0.iter().zip(a_trip.1).zip(a_trip.2) {
        a[i * nx + col(j)] += v;
    }
    let mut qd = vec![0.0; nx];
    for (j, &v) in q.iter().enumerate() {
        qd[col(j)] = v;
    }
    // the slack >= 0 rows enter first, in slack-column order
    slack_bounds.sort_unstable();
    let unlimited = Budget::unlimited();
    let qp = dual::DenseQp {
        n: nx,
        p,
        q: qd,
        a,
        b: b.to_vec(),
        n_lin,
        cones: socs,
        lin_tol: DUAL_LIN_TOL,
        cone_tol: DUAL_CONE_TOL,
        max_steps: 50 * (nx + b.len()),
        initial: slack_bounds.into_iter().map(|(_, r)| r).collect(),
    };
    let out = dual::solve_budgeted(&qp, budget.unwrap_or(&unlimited));
    match out {
        dual::DualOutcome::Solved { x, steps } => {
            let xo = (0..nx).map(|j| x[col(j)]).collect();
            dual::DualOutcome::Solved { x: xo, steps }
        }
        other => other,
    }
}
