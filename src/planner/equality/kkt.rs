//! The KKT solves of the equality family: the whole problem as one
//! equality-constrained quadratic programme in the planner's [`Form`]
//! (normalised coefficients), for what the closed forms decline.
//!
//! Principal items: [`solve_dense`] (one dense, equilibrated KKT system
//! for the three axes, solved by SVD, with structural checks: inconsistent
//! or redundant rows, uniqueness; up to [`DENSE_MAX`] unknowns per axis;
//! three steps of iterative refinement for forms with free joints, whose
//! systems lose up to 5e-7 relative without them) and
//! [`solve_sparse`] (clarabel's sparse KKT through [`solve_qp`], for larger
//! problems). Both answer with an [`EqSolve`]. Which problems reach them is
//! the chain in [`super`].
//!
//! # Example
//!
//! ```
//! use fwav::planner::equality::{EqSolve, kkt};
//! use fwav::planner::problem::Form;
//! use nalgebra::Vector3;
//! let rest = [Some(Vector3::zeros()); 3];
//! let form = Form {
//!     n: 7,
//!     k: 3,
//!     durations: vec![1.5],
//!     joints: vec![Vector3::zeros(), Vector3::new(2.0, 0.0, 0.0)],
//!     start: rest,
//!     goal: rest,
//!     interior: Vec::new(),
//!     mu_p: 1.0,
//!     mu_v: 0.0,
//! };
//! let EqSolve::Solved(a) = kkt::solve_dense(&form) else { panic!("solvable") };
//! assert_eq!(a.len(), 3 * form.nv_axis());
//! ```

use nalgebra::{DMatrix, DVector};

use super::EqSolve;
use crate::planner::basis::{energy_hessian, mono_to_bern};
use crate::planner::problem::Form;
#[cfg(doc)]
use crate::planner::qp::DENSE_MAX;
use crate::planner::qp::{QpResult, QpSpec, solve_qp};

/// Dense KKT solve, one factorisation for the three axes. For problems
/// up to [`DENSE_MAX`] unknowns per axis.
pub fn solve_dense(form: &Form) -> EqSolve {
    let rows = form.equality_rows();
    let nv = form.nv_axis();
    let ne = rows.len();
    let nc = form.nc();
    let h4 = energy_hessian(form.n, 4);
    let h1 = energy_hessian(form.n, 1);
    let mut a_mat = DMatrix::<f64>::zeros(ne, nv);
    for (r, row) in rows.iter().enumerate() {
        for &(c, v) in &row.cols {
            a_mat[(r, c)] += v;
        }
    }
    // Row-equilibrate the KKT system: scale the cost to unit size.
    let mut w = DMatrix::<f64>::zeros(nv, nv);
    for seg in 0..form.m() {
        let ws = form.segment_cost(seg, &h4, &h1);
        w.view_mut((seg * nc, seg * nc), (nc, nc)).copy_from(&ws);
    }
    let wscale = w.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-300);
    let w = w / wscale;
    let dim = nv + ne;
    let mut rhs0 = DMatrix::<f64>::zeros(dim, 3);
    for (r, row) in rows.iter().enumerate() {
        for axis in 0..3 {
            rhs0[(nv + r, axis)] = row.rhs[axis];
        }
    }
    // Structural checks on the (well-scaled) equality rows: full row rank,
    // else inconsistent or redundant; uniqueness iff no zero-cost direction
    // (per-segment polynomials of degree < 4, or constants when mu_v > 0)
    // satisfies the homogeneous rows.
    let asvd = a_mat.clone().svd(true, true);
    let amax = asvd.singular_values.max();
    if !amax.is_finite() {
        return EqSolve::Failed("non-finite equality rows".into());
    }
    let rank_tol = amax * 1e-10;
    let rank = asvd
        .singular_values
        .iter()
        .filter(|&&v| v > rank_tol)
        .count();
    if rank < ne {
        let mut worst = 0.0_f64;
        for axis in 0..3 {
            let b = DVector::from_iterator(ne, rows.iter().map(|r| r.rhs[axis]));
            if let Ok(x) = asvd.solve(&b, rank_tol) {
                worst = worst.max((&a_mat * x - &b).amax());
            }
        }
        let scale = rows.iter().fold(1.0_f64, |m, r| {
            m.max(r.rhs.iter().fold(0.0_f64, |a, v| a.max(v.abs())))
        });
        if worst > 1e-9 * scale {
            return EqSolve::Inconsistent(worst);
        }
        return EqSolve::Failed(format!(
            "the equality rows are redundant ({ne} rows of rank {rank}); remove duplicated conditions"
        ));
    }
    let free_order = if form.mu_v > 0.0 && form.mu_p > 0.0 {
        1
    } else if form.mu_p > 0.0 {
        4
    } else {
        1
    };
    let cols: Vec<usize> = (0..form.m())
        .flat_map(|seg| (0..free_order.min(nc)).map(move |k| seg * nc + k))
        .collect();
    let sub = DMatrix::from_fn(ne, cols.len(), |r, c| a_mat[(r, cols[c])]);
    let ssvd = sub.svd(false, false);
    let srank = ssvd
        .singular_values
        .iter()
        .filter(|&&v| v > rank_tol)
        .count();
    if srank < cols.len() {
        return EqSolve::NotUnique;
    }
    // Solve in Bernstein variables b = B a per segment (better conditioned).
    let binv = mono_to_bern(form.n)
        .try_inverse()
        .expect("unit lower triangular");
    let mut tb = DMatrix::<f64>::zeros(nv, nv);
    for seg in 0..form.m() {
        tb.view_mut((seg * nc, seg * nc), (nc, nc)).copy_from(&binv);
    }
    let a_b = &a_mat * &tb;
    let w_b = tb.transpose() * &w * &tb;
    let mut kkt = DMatrix::<f64>::zeros(dim, dim);
    kkt.view_mut((0, 0), (nv, nv)).copy_from(&(&w_b * 2.0));
    kkt.view_mut((nv, 0), (ne, nv)).copy_from(&a_b);
    kkt.view_mut((0, nv), (nv, ne)).copy_from(&a_b.transpose());
    let mut rhs = rhs0;
    let mut dscale = DVector::<f64>::from_element(dim, 1.0);
    for _ in 0..8 {
        for i in 0..dim {
            let r = kkt.row(i).amax();
            let f = if r > 0.0 { 1.0 / r.sqrt() } else { 1.0 };
            dscale[i] *= f;
            kkt.row_mut(i).scale_mut(f);
            kkt.column_mut(i).scale_mut(f);
        }
    }
    for i in 0..dim {
        rhs.row_mut(i).scale_mut(dscale[i]);
    }
    let svd = kkt.clone().svd(true, true);
    tracing::debug!(
        smin = svd.singular_values.min(),
        smax = svd.singular_values.max(),
        dim,
        "dense KKT"
    );
    let Ok(mut sol) = svd.solve(&rhs, 0.0) else {
        return EqSolve::Failed("KKT solve failed".into());
    };
    if form.has_free_joints() {
        // Iterative refinement (free joints only: other forms keep their
        // bits): the residual of the equilibrated system, solved again.
        for _ in 0..3 {
            let res = &rhs - &kkt * &sol;
            match svd.solve(&res, 0.0) {
                Ok(d) => sol += d,
                Err(_) => break,
            }
        }
    }
    for i in 0..dim {
        sol.row_mut(i).scale_mut(dscale[i]);
    }
    let coef = &tb * sol.rows(0, nv);
    let mut a = vec![0.0; 3 * nv];
    for axis in 0..3 {
        for i in 0..nv {
            a[axis * nv + i] = coef[(i, axis)];
        }
    }
    if a.iter().any(|v| !v.is_finite()) {
        return EqSolve::Failed("non-finite KKT solution".into());
    }
    EqSolve::Solved(a)
}

/// Equality-only solve through clarabel's sparse KKT (for large M).
pub fn solve_sparse(form: &Form) -> EqSolve {
    let spec = QpSpec {
        form,
        pieces: 1,
        vh: None,
        vv: None,
        amax: None,
        planes: Vec::new(),
        plane_penalty: 0.0,
        heading: Vec::new(),
        heading_penalty: 0.0,
        proximal: None,
        reference: None,
        lazy: false,
        nullspace: None,
        dual: false,
        cache: None,
        budget: None,
        work: None,
    };
    match solve_qp(&spec) {
        QpResult::Solved { a, .. } => EqSolve::Solved(a),
        QpResult::Infeasible(_) => EqSolve::Inconsistent(f64::NAN),
        QpResult::Failed(s) => EqSolve::Failed(s),
        QpResult::Interrupted(i) => EqSolve::Failed(format!("interrupted: {i}")),
    }
}
