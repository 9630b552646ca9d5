//! The separating-plane rows of one QP, without a block per row.
//!
//! A plane `n . P_r >= rhs` on the position control points `P_r` of one
//! piece gives one soft row per control point. Every piece of the loop has
//! a [`PieceMap`] (cached in the [`super::QpCache`]): the matrices from the
//! segment's monomial coefficients and from its Bernstein variables to the
//! piece's control points and, with a null space, the control points as an
//! affine function of the free variables (`P_{r,axis} = c_{r,axis} + g_r .
//! z_axis`; the basis is the same for the three axes). A plane row is then
//! written straight from the plane's normal, and the violations of every
//! row at an iterate take one matrix product per piece.
//!
//! Conventions: the rows are those the generic path builds (the row over
//! the monomial coefficients through `map_row` and `NullSpace::map`):
//! `s = b - A x` with `b = -rhs`, `A x = -n . P_r` (plus the plane's slack
//! column), over the Bernstein variables (no null space) or the free
//! variables; the violation is `rhs - n . P_r` (m, positive = violated,
//! without slack). Positions in m, normalised time `s in [0, 1]` per
//! segment, inertial frame.

use std::collections::HashMap;
use std::rc::Rc;

use nalgebra::DMatrix;

use super::{CpCache, NullSpace, Plane, RowTag};
use crate::planner::problem::Form;
use crate::planner::types::ConstraintKind;

/// The control points of one piece as functions of the QP variables.
pub(super) struct PieceMap {
    seg: usize,
    /// Monomial coefficients of the segment axis to control points.
    cp: Rc<DMatrix<f64>>,
    /// Bernstein variables of the segment axis to control points.
    cpb: Rc<DMatrix<f64>>,
    /// With a null space: `g` (`nc x nf`, row `r` is `g_r`) and `c`
    /// (`nc x 3`, row-major: `c[3 r + axis]`).
    free: Option<(Vec<f64>, Vec<f64>)>,
}

/// (segment, piece bounds, with a null space).
type PieceKey = (usize, u64, u64, bool);

/// Piece maps by (segment, piece bounds), for the QPs of one loop.
#[derive(Default)]
pub(super) struct PieceMaps {
    items: Vec<PieceMap>,
    by_key: HashMap<PieceKey, usize>,
}

impl PieceMaps {
    /// Index of the map of piece `[s0, s1]` of `seg`, built on first use.
    fn index(
        &mut self,
        form: &Form,
        seg: usize,
        (s0, s1): (f64, f64),
        cache: &mut CpCache,
        binv: &DMatrix<f64>,
        ns: Option<&NullSpace>,
    ) -> usize {
        let key = (seg, s0.to_bits(), s1.to_bits(), ns.is_some());
        if let Some(&i) = self.by_key.get(&key) {
            return i;
        }
        let nc = form.nc();
        let cp = cache.get(0, s0, s1);
        let cpb = cache.get_bernstein(s0, s1, binv);
        let free = ns.map(|ns| {
            let (nva, nf) = (ns.nv_axis, ns.nf);
            let mut g = vec![0.0; nc * nf];
            let mut c = vec![0.0; 3 * nc];
            for r in 0..nc {
                for k in 0..nc {
                    let w = cpb[(r, k)];
                    if w == 0.0 {
                        continue;
                    }
                    let col = seg * nc + k;
                    for j in 0..nf {
                        g[r * nf + j] += w * ns.basis[(col, j)];
                    }
                    for axis in 0..3 {
                        c[3 * r + axis] += w * ns.xp[axis * nva + col];
                    }
                }
            }
            (g, c)
        });
        self.items.push(PieceMap { seg, cp, cpb, free });
        self.by_key.insert(key, self.items.len() - 1);
        self.items.len() - 1
    }
}

/// One plane of the QP.
struct PlaneCand {
    piece: usize,
    n: [f64; 3],
    rhs: f64,
    tag: RowTag,
}

/// The plane rows of one QP: `nc` rows per plane, row `i nc + r` for
/// control point `r` of plane `i`.
pub(super) struct PlaneRows<'c> {
    planes: Vec<PlaneCand>,
    maps: &'c [PieceMap],
    nc: usize,
    /// Natural size of the rows (the problem's length scale), m.
    pub(super) size: f64,
}

impl<'c> PlaneRows<'c> {
    /// The rows of `planes`, with their piece maps from (and added to)
    /// `maps`; `starts`: the segments' start times (s), for the tags.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        form: &Form,
        starts: &[f64],
        planes: &[Plane],
        maps: &'c mut PieceMaps,
        cache: &mut CpCache,
        binv: &DMatrix<f64>,
        ns: Option<&NullSpace>,
        scale: f64,
    ) -> PlaneRows<'c> {
        let cands = planes
            .iter()
            .map(|pl| PlaneCand {
                piece: maps.index(form, pl.segment, (pl.s0, pl.s1), cache, binv, ns),
                n: [pl.n[0], pl.n[1], pl.n[2]],
                rhs: pl.rhs,
                tag: RowTag {
                    kind: ConstraintKind::Obstacle,
                    segment: pl.segment,
                    time: starts[pl.segment] + 0.5 * (pl.s0 + pl.s1) * form.durations[pl.segment],
                    obstacle: Some(pl.obstacle),
                },
            })
            .collect();
        PlaneRows {
            planes: cands,
            maps: &maps.items,
            nc: form.nc(),
            size: scale,
        }
    }

    /// Number of planes.
    pub(super) fn planes(&self) -> usize {
        self.planes.len()
    }

    /// Rows per plane.
    pub(super) fn per_plane(&self) -> usize {
        self.nc
    }

    /// Origin of the rows of plane `i`.
    pub(super) fn tag(&self, i: usize) -> RowTag {
        self.planes[i].tag
    }

    /// Activation tolerance of the rows of plane `i` ([`super::activation_tol`]).
    pub(super) fn tol(&self, i: usize) -> f64 {
        super::activation_tol(self.planes[i].rhs.abs())
    }

    /// The violation of every row at the monomial coefficients `a`, into
    /// `out` (row `i nc + r`). The control points of each piece are
    /// computed once (planes of several obstacles share a piece).
    pub(super) fn measure(&self, form: &Form, a: &[f64], out: &mut Vec<f64>) {
        let nc = self.nc;
        out.clear();
        // control points by piece map, `[axis][r]` (filled on first use)
        let mut pts = vec![0.0; self.maps.len() * 3 * nc];
        let mut done = vec![false; self.maps.len()];
        for pl in &self.planes {
            let p = &mut pts[pl.piece * 3 * nc..(pl.piece + 1) * 3 * nc];
            if !done[pl.piece] {
                done[pl.piece] = true;
                let pm = &self.maps[pl.piece];
                // column-major: column k holds the weights of coefficient k
                let cp = pm.cp.as_slice();
                for (axis, pa) in p.chunks_exact_mut(nc).enumerate() {
                    for (&x, col) in form.coeffs(a, axis, pm.seg).iter().zip(cp.chunks_exact(nc)) {
                        for (v, &w) in pa.iter_mut().zip(col) {
                            *v += w * x;
                        }
                    }
                }
            }
            let (px, rest) = p.split_at(nc);
            let (py, pz) = rest.split_at(nc);
            for r in 0..nc {
                out.push(pl.rhs - (pl.n[0] * px[r] + pl.n[1] * py[r] + pl.n[2] * pz[r]));
            }
        }
    }

    /// Row `r` of plane `i` over the QP's variables (the free variables
    /// with a null space, else the Bernstein variables), without the slack
    /// column: each nonzero coefficient goes to `col`, the right-hand side
    /// is returned.
    pub(super) fn row(
        &self,
        form: &Form,
        i: usize,
        r: usize,
        nf: Option<usize>,
        mut col: impl FnMut(usize, f64),
    ) -> f64 {
        let pl = &self.planes[i];
        let pm = &self.maps[pl.piece];
        // (a piece map has `free` exactly when the QP has a null space: the
        // key says which)
        match (nf, &pm.free) {
            (Some(nf), Some((g, c))) => {
                let mut rhs = -pl.rhs;
                for axis in 0..3 {
                    rhs += pl.n[axis] * c[3 * r + axis];
                    for j in 0..nf {
                        let v = -pl.n[axis] * g[r * nf + j];
                        if v != 0.0 {
                            col(axis * nf + j, v);
                        }
                    }
                }
                rhs
            }
            _ => {
                for axis in 0..3 {
                    for k in 0..self.nc {
                        let v = -pl.n[axis] * pm.cpb[(r, k)];
                        if v != 0.0 {
                            col(form.idx(axis, pm.seg, k), v);
                        }
                    }
                }
                -pl.rhs
            }
        }
    }
}
