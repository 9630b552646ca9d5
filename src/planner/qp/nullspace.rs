//! The equality rows eliminated ([`NullSpace`]): the QP over the free
//! variables `z` of `x = x_p + N z`, per axis, from one SVD of the equality
//! matrix in Bernstein variables (the same for the three axes).
#![allow(clippy::needless_range_loop)] // index-heavy numerics read better with indices

use super::DENSE_MAX;
use super::hull::map_row;
use super::round::Triplets;
use nalgebra::{DMatrix, DVector};

use super::super::basis::mono_to_bern;
use super::super::problem::Form;

/// The equality rows eliminated: per axis, the Bernstein variables of all
/// segments are `x = x_p + N z`, with `N` an orthonormal basis of the null
/// space of the equality matrix `E` (in Bernstein variables, the same for
/// the three axes) and `x_p` the least-norm solution of `E x = d_axis`,
/// both from one SVD of `E`. The QP then has only the free variables `z`
/// and no equality rows; the equalities hold by construction (to rounding).
/// Computed once per [`Form`] (the SCP iterations share it).
#[derive(Debug, Clone)]
pub struct NullSpace {
    /// Unknowns per axis.
    pub(super) nv_axis: usize,
    /// Free variables per axis.
    pub(super) nf: usize,
    /// Null-space basis, `nv_axis x nf`, orthonormal columns.
    pub(super) basis: DMatrix<f64>,
    /// Particular solution in Bernstein variables, `3 * nv_axis` (axis-major).
    pub(super) xp: Vec<f64>,
}

impl NullSpace {
    /// Builds the elimination, or `None` when it does not apply: more than
    /// [`DENSE_MAX`] unknowns per axis, no equality rows, or rows that are
    /// not of full rank (the general path then reports the problem).
    pub fn new(form: &Form) -> Option<NullSpace> {
        let nv_axis = form.nv_axis();
        let nc = form.nc();
        let rows = form.equality_rows();
        let ne = rows.len();
        if nv_axis > DENSE_MAX || ne == 0 || ne >= nv_axis {
            return None;
        }
        let binv = mono_to_bern(form.n).try_inverse()?;
        // E padded with zero rows to a square matrix, so the SVD returns
        // the full right singular basis.
        let mut e = DMatrix::<f64>::zeros(nv_axis, nv_axis);
        for (r, row) in rows.iter().enumerate() {
            for (c, v) in map_row(&binv, nc, nv_axis, &row.cols) {
                e[(r, c)] += v;
            }
        }
        let svd = e.svd(true, true);
        let (u, vt) = (svd.u.as_ref()?, svd.v_t.as_ref()?);
        let sv = &svd.singular_values;
        let smax = sv.max();
        if !smax.is_finite() || smax <= 0.0 {
            return None;
        }
        let tol = smax * 1e-10;
        let range: Vec<usize> = (0..nv_axis).filter(|&i| sv[i] > tol).collect();
        if range.len() != ne {
            return None;
        }
        let null: Vec<usize> = (0..nv_axis).filter(|&i| sv[i] <= tol).collect();
        let nf = null.len();
        let basis = DMatrix::from_fn(nv_axis, nf, |r, c| vt[(null[c], r)]);
        let mut xp = vec![0.0; 3 * nv_axis];
        for axis in 0..3 {
            // x_p = sum_i v_i (u_i . d) / s_i over the range
            for &i in &range {
                let ud: f64 = (0..ne).map(|r| u[(r, i)] * rows[r].rhs[axis]).sum();
                let f = ud / sv[i];
                for k in 0..nv_axis {
                    xp[axis * nv_axis + k] += f * vt[(i, k)];
                }
            }
        }
        if xp.iter().chain(basis.iter()).any(|v| !v.is_finite()) {
            return None;
        }
        Some(NullSpace {
            nv_axis,
            nf,
            basis,
            xp,
        })
    }

    /// Free variables per axis.
    pub fn free_per_axis(&self) -> usize {
        self.nf
    }

    /// Maps a row `cols . x (+ slack columns at or beyond 3 nv_axis) <= rhs`
    /// over the Bernstein variables to the free variables (slack columns
    /// shifted to start at 3 nf) and the adjusted right-hand side.
    pub(super) fn map(&self, cols: &[(usize, f64)], rhs: f64) -> (Vec<(usize, f64)>, f64) {
        let (nva, nf) = (self.nv_axis, self.nf);
        let nv = 3 * nva;
        let mut g = [vec![0.0; nf], vec![0.0; nf], vec![0.0; nf]];
        let mut used = [false; 3];
        let mut rhs = rhs;
        let mut other = Vec::new();
        for &(c, v) in cols {
            if c < nv {
                let (axis, k) = (c / nva, c % nva);
                used[axis] = true;
                rhs -= v * self.xp[c];
                for (j, gj) in g[axis].iter_mut().enumerate() {
                    *gj += v * self.basis[(k, j)];
                }
            } else {
                other.push((c - nv + 3 * nf, v));
            }
        }
        let mut out = Vec::new();
        for axis in 0..3 {
            if used[axis] {
                out.extend(
                    g[axis]
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| **v != 0.0)
                        .map(|(j, &v)| (axis * nf + j, v)),
                );
            }
        }
        out.extend(other);
        (out, rhs)
    }

    /// Reduces the objective `1/2 x' P x + q' x` (P upper-triangular
    /// triplets over the `3 nv_axis` Bernstein variables, block diagonal
    /// per axis) to the free variables: `N' P N` (upper triangle) and
    /// `N' (q + P x_p)`.
    pub(super) fn reduce_objective(
        &self,
        p: Triplets,
        q: &[f64],
    ) -> (Vec<usize>, Vec<usize>, Vec<f64>, Vec<f64>) {
        let (nva, nf) = (self.nv_axis, self.nf);
        let mut full = [
            DMatrix::<f64>::zeros(nva, nva),
            DMatrix::<f64>::zeros(nva, nva),
            DMatrix::<f64>::zeros(nva, nva),
        ];
        for ((&r, &c), &v) in p.0.iter().zip(p.1).zip(p.2) {
            let axis = r / nva;
            let (r, c) = (r % nva, c % nva);
            full[axis][(r, c)] += v;
            if r != c {
                full[axis][(c, r)] += v;
            }
        }
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        let mut qz = vec![0.0; 3 * nf];
        for axis in 0..3 {
            let pa = &full[axis];
            let pz = self.basis.transpose() * pa * &self.basis;
            for r in 0..nf {
                for c in r..nf {
                    let v = 0.5 * (pz[(r, c)] + pz[(c, r)]);
                    if v != 0.0 {
                        pi.push(axis * nf + r);
                        pj.push(axis * nf + c);
                        pv.push(v);
                    }
                }
            }
            let xpa = DVector::from_column_slice(&self.xp[axis * nva..(axis + 1) * nva]);
            let qa = DVector::from_column_slice(&q[axis * nva..(axis + 1) * nva]) + pa * xpa;
            let g = self.basis.transpose() * qa;
            qz[axis * nf..(axis + 1) * nf].copy_from_slice(g.as_slice());
        }
        (pi, pj, pv, qz)
    }

    /// Bernstein variables `x_p + N z` from the free variables.
    pub(super) fn expand(&self, z: &[f64]) -> Vec<f64> {
        let (nva, nf) = (self.nv_axis, self.nf);
        let mut x = self.xp.clone();
        for axis in 0..3 {
            let za = DVector::from_column_slice(&z[axis * nf..(axis + 1) * nf]);
            let xa = &self.basis * za;
            for k in 0..nva {
                x[axis * nva + k] += xa[k];
            }
        }
        x
    }
}
