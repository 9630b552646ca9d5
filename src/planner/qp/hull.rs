//! The hull candidate blocks of a QP ([`Block`]: one speed or acceleration
//! cone per Bernstein control point of a piece, or one vertical-speed or
//! plane row pair, with their rows mapped to the QP's variables) and the
//! per-loop [`QpCache`] that keeps what does not depend on the iterate.
#![allow(clippy::needless_range_loop)] // index-heavy numerics read better with indices

use super::RowTag;
use super::objective::Objective;
use super::plane_rows;
use nalgebra::DMatrix;

use super::super::basis::control_point_matrix;
use super::super::problem::EqRow;

/// A sparse row and its right-hand side.
pub(super) type RowRef<'a> = (&'a [(usize, f64)], f64);

/// Work shared by the QPs of one sequential convex loop over one form:
/// the hull candidate blocks (speed and acceleration cones on every
/// piece, with their rows mapped to the QP's variables once) and the
/// control-point matrices do not depend on the iterate, only on the form,
/// the pieces and the limits (the key; a different key rebuilds). Single
/// threaded (interior mutability); one per loop.
#[derive(Default)]
pub struct QpCache {
    pub(super) inner: std::cell::RefCell<CacheInner>,
}

impl std::fmt::Debug for QpCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("QpCache").finish_non_exhaustive()
    }
}

/// Everything in a [`CacheInner`] belongs to one problem shape: degree,
/// segments, variables per axis and the null space's (variables, free)
/// per axis. A different shape empties the cache.
pub(super) type CacheShape = (usize, usize, usize, Option<(usize, usize)>);

#[derive(Default)]
pub(super) struct CacheInner {
    pub(super) shape: Option<CacheShape>,
    pub(super) cp: CpCache,
    pub(super) hull: Option<(HullKey, Vec<Block>)>,
    /// Only objectives without a proximal term.
    pub(super) objective: Option<Objective>,
    pub(super) eq_rows: Option<Vec<EqRow>>,
    pub(super) pieces: plane_rows::PieceMaps,
}

/// What the cached hull candidates depend on besides the shape.
#[derive(PartialEq)]
pub(super) struct HullKey {
    pub(super) pieces: usize,
    pub(super) limits: [Option<u64>; 3],
}

/// Memo of Bernstein control-point matrices by (order, piece bounds).
#[derive(Default)]
pub(super) struct CpCache {
    pub(super) n: usize,
    pub(super) items: Vec<(usize, f64, f64, std::rc::Rc<DMatrix<f64>>)>,
    /// Position control points of a piece from the segment's Bernstein
    /// coefficients (`control_point_matrix(n, 0, s0, s1) * B^-1`).
    pub(super) bern: Vec<(f64, f64, std::rc::Rc<DMatrix<f64>>)>,
}

impl CpCache {
    pub(super) fn get_bernstein(
        &mut self,
        s0: f64,
        s1: f64,
        binv: &DMatrix<f64>,
    ) -> std::rc::Rc<DMatrix<f64>> {
        if let Some(m) = self.bern.iter().find(|(a, b, _)| *a == s0 && *b == s1) {
            return m.2.clone();
        }
        let m = std::rc::Rc::new(&*self.get(0, s0, s1) * binv);
        self.bern.push((s0, s1, m.clone()));
        m
    }

    pub(super) fn get(&mut self, order: usize, s0: f64, s1: f64) -> std::rc::Rc<DMatrix<f64>> {
        if let Some(m) = self
            .items
            .iter()
            .find(|(o, a, b, _)| *o == order && *a == s0 && *b == s1)
        {
            return m.3.clone();
        }
        let m = std::rc::Rc::new(control_point_matrix(self.n, order, s0, s1));
        self.items.push((order, s0, s1, m.clone()));
        m
    }
}

/// Maps a row over monomial coefficients (and slack columns at or beyond
/// `nv`) to the Bernstein variables of each segment axis block.
pub(super) fn map_row(
    binv: &DMatrix<f64>,
    nc: usize,
    nv: usize,
    cols: &[(usize, f64)],
) -> Vec<(usize, f64)> {
    let mut blocks: Vec<(usize, Vec<f64>)> = Vec::new();
    let mut other: Vec<(usize, f64)> = Vec::new();
    for &(c, v) in cols {
        if c < nv {
            let blk = c / nc;
            match blocks.iter_mut().find(|(b, _)| *b == blk) {
                Some((_, w)) => w[c % nc] += v,
                None => {
                    let mut w = vec![0.0; nc];
                    w[c % nc] = v;
                    blocks.push((blk, w));
                }
            }
        } else {
            other.push((c, v));
        }
    }
    let mut mapped = Vec::with_capacity(blocks.len() * nc + other.len());
    for (blk, w) in blocks {
        for j in 0..nc {
            let v: f64 = (0..nc).map(|k| w[k] * binv[(k, j)]).sum();
            if v != 0.0 {
                mapped.push((blk * nc + j, v));
            }
        }
    }
    mapped.extend(other.into_iter().filter(|&(_, v)| v != 0.0));
    mapped
}

/// One candidate constraint of the hull restriction: rows `s = b - A a`
/// that must lie in a cone (each row non-negative, or one second-order cone
/// `s_0 >= |s_1..|`), over the monomial coefficients `a`.
pub(super) struct Block {
    /// Rows over monomial coefficients (used by the exact checks).
    pub(super) rows: Vec<Vec<(usize, f64)>>,
    /// The same rows over the Bernstein variables (used by the QP; filled
    /// when the block first enters the working set).
    pub(super) mapped: Vec<Vec<(usize, f64)>>,
    /// The mapped rows over the free variables of the null space, with
    /// their adjusted right-hand sides (filled with `mapped` when the QP
    /// has a null space).
    pub(super) reduced: Vec<(Vec<(usize, f64)>, f64)>,
    /// Right-hand sides.
    pub(super) b: Vec<f64>,
    /// Second-order cone (else non-negative rows).
    pub(super) soc: bool,
    /// Origin, for infeasibility reasons.
    pub(super) tag: RowTag,
    /// Natural size of the constraint (its limit).
    pub(super) size: f64,
}

impl Block {
    /// The rows as the QP takes them: over the free variables with
    /// `reduced`, else over the Bernstein variables.
    pub(super) fn rows_for(&self, reduced: bool) -> impl Iterator<Item = RowRef<'_>> {
        let free = reduced.then(|| self.reduced.iter().map(|(c, r)| (c.as_slice(), *r)));
        let bern = (!reduced).then(|| {
            self.mapped
                .iter()
                .map(|c| c.as_slice())
                .zip(self.b.iter().copied())
        });
        free.into_iter().flatten().chain(bern.into_iter().flatten())
    }

    /// Violation of the rows at `a` (positive = violated; without slack).
    pub(super) fn measure(&self, a: &[f64]) -> f64 {
        let s = |r: usize| self.b[r] - self.rows[r].iter().map(|&(c, v)| v * a[c]).sum::<f64>();
        if self.soc {
            let t = s(0);
            let n2: f64 = (1..self.rows.len()).map(|r| s(r).powi(2)).sum();
            n2.sqrt() - t
        } else {
            (0..self.rows.len())
                .map(|r| -s(r))
                .fold(f64::NEG_INFINITY, f64::max)
        }
    }
}
