//! The QP objective ([`Objective`]: snap and velocity energy over the
//! Bernstein variables, the proximal term, the null-space reduction) and
//! the least-norm projection onto the equality rows after a solve
//! ([`project_equalities`]).
#![allow(clippy::needless_range_loop)] // index-heavy numerics read better with indices

use super::{NullSpace, QpSpec};
use nalgebra::{DMatrix, DVector};

use super::super::basis::energy_hessian;
use super::super::problem::EqRow;

/// The QP objective: upper-triangle Hessian triplets and linear term over
/// the QP variables (free variables with a null space), scaled by
/// `1 / wscale`.
pub(super) struct Objective {
    pub(super) p: (Vec<usize>, Vec<usize>, Vec<f64>),
    pub(super) q0: Vec<f64>,
    pub(super) wscale: f64,
}

/// Builds the [`Objective`] of `spec` (snap and velocity energy over the
/// Bernstein variables, the proximal term, the null-space reduction).
pub(super) fn build_objective(
    spec: &QpSpec,
    bmat: &DMatrix<f64>,
    binv: &DMatrix<f64>,
    ns: Option<&NullSpace>,
) -> Objective {
    let form = spec.form;
    let (m, nc) = (form.m(), form.nc());
    let nv = 3 * form.nv_axis();
    let h4 = energy_hessian(form.n, 4);
    let h1 = energy_hessian(form.n, 1);
    let mut wblocks = Vec::with_capacity(m);
    let mut wscale = 0.0_f64;
    for seg in 0..m {
        let w = form.segment_cost(seg, &h4, &h1);
        wscale = wscale.max(w.amax());
        wblocks.push(w);
    }
    let wscale = if wscale > 0.0 { wscale } else { 1.0 };
    let wblocks: Vec<DMatrix<f64>> = wblocks
        .iter()
        .map(|w| binv.transpose() * w * binv)
        .collect();
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut q0 = vec![0.0; nv];
    for axis in 0..3 {
        for (seg, w) in wblocks.iter().enumerate() {
            let o = form.idx(axis, seg, 0);
            for r in 0..nc {
                for c in r..nc {
                    let mut v = 2.0 * w[(r, c)] / wscale;
                    if r == c
                        && let Some((rho, _)) = spec.proximal
                    {
                        v += 2.0 * rho / wscale;
                    }
                    if v != 0.0 {
                        pi.push(o + r);
                        pj.push(o + c);
                        pv.push(v);
                    }
                }
            }
        }
    }
    if let Some((rho, aref)) = spec.proximal {
        for blk in 0..3 * m {
            let o = blk * nc;
            let bref = bmat * DVector::from_column_slice(&aref[o..o + nc]);
            for r in 0..nc {
                q0[o + r] -= 2.0 * rho * bref[r] / wscale;
            }
        }
    }
    let (pi, pj, pv, q0) = match ns {
        Some(ns) => ns.reduce_objective((&pi, &pj, &pv), &q0),
        None => (pi, pj, pv, q0),
    };
    Objective {
        p: (pi, pj, pv),
        q0,
        wscale,
    }
}

/// Moves `a` (per axis) by the least-norm correction onto the equality
/// rows, so boundary, waypoint and continuity conditions hold to rounding
/// even when the QP was solved to 1e-8. The hull constraints move by the
/// same tiny amount, inside the internal buffers; the certificate is
/// computed afterwards on the corrected coefficients.
pub(super) fn project_equalities(rows: &[EqRow], nv_axis: usize, a: &mut [f64]) {
    let ne = rows.len();
    if ne == 0 {
        return;
    }
    let mut am = DMatrix::<f64>::zeros(ne, nv_axis);
    for (r, row) in rows.iter().enumerate() {
        for &(c, v) in &row.cols {
            am[(r, c)] += v;
        }
    }
    let gram = &am * am.transpose();
    let Some(chol) = gram.cholesky() else { return };
    for axis in 0..3 {
        let x = DVector::from_column_slice(&a[axis * nv_axis..(axis + 1) * nv_axis]);
        let res = &am * &x - DVector::from_iterator(ne, rows.iter().map(|r| r.rhs[axis]));
        let y = chol.solve(&res);
        let corr = am.transpose() * y;
        if corr.iter().all(|v| v.is_finite()) {
            for i in 0..nv_axis {
                a[axis * nv_axis + i] -= corr[i];
            }
        }
    }
}
