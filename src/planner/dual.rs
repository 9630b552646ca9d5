//! Dense dual active-set QP solver (Goldfarb and Idnani, 1983) for the
//! small working-set QPs of the null-space path.
//!
//! Principal types: [`DenseQp`] (the problem), [`DualOutcome`] (the
//! answer). Entry point: [`solve`].
//!
//! The problem is `min 1/2 x'Px + q'x` over `x` in R^n subject to
//! `s = b - A x` with every *linear* row `s_i >= 0` and every second-order
//! cone block `s_0 >= |(s_1, .., s_k)|`. `P` must be positive definite
//! (the caller regularises slack columns). Units are whatever the caller
//! uses; the planner passes its scaled Bernstein QP.
//!
//! The method starts at the unconstrained minimiser and adds one violated
//! constraint at a time, keeping the dual iterate feasible (multipliers
//! non-negative) and dropping constraints whose multiplier would turn
//! negative. The factorisation is `P = L L'` once, then `J = L^-T Q` and the
//! triangular `R` of the active normals are updated by Givens rotations,
//! O(n^2) per step. Cone blocks enter as tangent cuts: when a block is
//! violated at `x`, the half-space `s_0 - u's_{1..} >= 0` with `u` the unit
//! direction of `s_{1..}` (it contains the cone and cuts off `x`) joins the
//! constraint pool. Each cut only relaxes the cone, so the answer is
//! optimal for an outer approximation that the cones violate by at most
//! [`DenseQp::cone_tol`] (relative to `max(1, |b_0|)`); the linear rows hold
//! to [`DenseQp::lin_tol`].
//!
//! The outcomes are exact statements only in one direction: `Solved` is a
//! primal point meeting every row and cone to the tolerances with
//! non-negative multipliers (the caller still checks everything it needs),
//! while `Infeasible` and `Failed` make the caller fall back to clarabel,
//! which explains infeasibility with its certificate.
//!
//! ```
//! use fwav::planner::dual::{DenseQp, DualOutcome, solve};
//! // min (x0-2)^2 + (x1-2)^2 subject to x0 + x1 <= 2 and |(x0, x1)| <= 1.2
//! let qp = DenseQp {
//!     n: 2,
//!     p: vec![2.0, 0.0, 0.0, 2.0],
//!     q: vec![-4.0, -4.0],
//!     a: vec![1.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, -1.0],
//!     b: vec![2.0, 1.2, 0.0, 0.0],
//!     n_lin: 1,
//!     cones: vec![3],
//!     lin_tol: 1e-12,
//!     cone_tol: 1e-10,
//!     max_steps: 1000,
//!     initial: vec![],
//! };
//! let DualOutcome::Solved { x, .. } = solve(&qp) else { panic!() };
//! let r = 1.2 / 2f64.sqrt();
//! assert!((x[0] - r).abs() < 1e-6 && (x[1] - r).abs() < 1e-6);
//! ```
#![allow(clippy::needless_range_loop)] // index-heavy numerics read better with indices

use crate::budget::{Budget, Interrupted};

/// Partial steps (each `O(n^2)`) between budget checks in [`solve_budgeted`].
pub const CHECK_EVERY: usize = 16;

/// A dense QP with linear rows and second-order-cone blocks.
#[derive(Debug, Clone)]
pub struct DenseQp {
    /// Number of variables.
    pub n: usize,
    /// Hessian, `n x n`, column-major, symmetric, positive definite.
    pub p: Vec<f64>,
    /// Linear term, length `n`.
    pub q: Vec<f64>,
    /// Constraint matrix, row-major, `rows x n`: first the `n_lin` linear
    /// rows, then the cone blocks in order.
    pub a: Vec<f64>,
    /// Right-hand sides, one per row.
    pub b: Vec<f64>,
    /// Number of linear rows (`b_i - A_i x >= 0`).
    pub n_lin: usize,
    /// Sizes of the cone blocks (each at least 2: `s_0 >= |s_1..|`).
    pub cones: Vec<usize>,
    /// Feasibility tolerance of a linear row, relative to `max(1, |b_i|)`.
    pub lin_tol: f64,
    /// Feasibility tolerance of a cone, relative to `max(1, |b_0|)`.
    pub cone_tol: f64,
    /// Step limit (additions plus drops) before giving up.
    pub max_steps: usize,
    /// Linear rows added first, in this order, before any violation scan
    /// (e.g. the `slack >= 0` rows of regularised slack columns, which the
    /// unconstrained minimiser violates by far); each must be independent
    /// of the ones before it.
    pub initial: Vec<usize>,
}

/// Result of [`solve`].
#[derive(Debug, Clone, PartialEq)]
pub enum DualOutcome {
    /// Optimal (to the tolerances).
    Solved {
        /// Primal solution.
        x: Vec<f64>,
        /// Steps taken (additions plus drops).
        steps: usize,
    },
    /// A violated constraint cannot be added: the constraints are
    /// (numerically) inconsistent.
    Infeasible,
    /// `P` is not numerically positive definite, the data are not finite,
    /// or the step limit was reached.
    Failed(&'static str),
    /// The budget of [`solve_budgeted`] ran out or was cancelled.
    Interrupted(Interrupted),
}

/// A constraint of the pool: `normal' x >= rhs` (normal = -A_i, rhs = -b_i).
struct Pool {
    n: usize,
    normals: Vec<f64>,
    rhs: Vec<f64>,
}

impl Pool {
    fn normal(&self, i: usize) -> &[f64] {
        &self.normals[i * self.n..(i + 1) * self.n]
    }
    fn push(&mut self, normal: &[f64], rhs: f64) -> usize {
        self.normals.extend_from_slice(normal);
        self.rhs.push(rhs);
        self.rhs.len() - 1
    }
}

/// Dot product in four independent lanes (lets the compiler vectorise; the
/// summation order is fixed, so results are deterministic).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        for l in 0..4 {
            acc[l] += a[4 * c + l] * b[4 * c + l];
        }
    }
    let mut tail = 0.0;
    for i in 4 * chunks..n {
        tail += a[i] * b[i];
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// The constraint chosen to enter next.
enum Pick {
    /// A linear row (pool index).
    Row(usize),
    /// A cone block (its tangent cut enters).
    Cone(usize),
}

/// Fills `buf` with the slacks `s = b - A x` of the cone block of `k` rows
/// starting at row `o`, and returns `|s_1..|`.
fn cone_slacks(qp: &DenseQp, o: usize, k: usize, x: &[f64], buf: &mut Vec<f64>) -> f64 {
    let n = qp.n;
    buf.clear();
    buf.extend((o..o + k).map(|row| qp.b[row] - dot(&qp.a[row * n..(row + 1) * n], x)));
    buf[1..].iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Solves the QP; see the module docs.
pub fn solve(qp: &DenseQp) -> DualOutcome {
    solve_budgeted(qp, &Budget::unlimited())
}

/// [`solve`] under a work budget, checked before each constraint is added
/// and every [`CHECK_EVERY`] steps of the partial-step loop.
pub fn solve_budgeted(qp: &DenseQp, budget: &Budget) -> DualOutcome {
    let n = qp.n;
    let rows = qp.b.len();
    if qp.p.len() != n * n
        || qp.q.len() != n
        || qp.a.len() != rows * n
        || qp.n_lin + qp.cones.iter().sum::<usize>() != rows
        || qp.cones.iter().any(|&k| k < 2)
        || qp.initial.iter().any(|&i| i >= qp.n_lin)
    {
        return DualOutcome::Failed("inconsistent dimensions");
    }
    if !(qp.p.iter().chain(&qp.q).chain(&qp.a).chain(&qp.b)).all(|v| v.is_finite()) {
        return DualOutcome::Failed("non-finite data");
    }
    // Cholesky P = L L' (L lower, row-major: contiguous row dot products;
    // P is symmetric, so its column-major storage reads the same).
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..j {
            let v = qp.p[j * n + i] - dot(&l[j * n..j * n + i], &l[i * n..i * n + i]);
            l[j * n + i] = v / l[i * n + i];
        }
        let d = qp.p[j * n + j] - dot(&l[j * n..j * n + j], &l[j * n..j * n + j]);
        if d.is_nan() || d <= 1e-14 * qp.p[j * n + j].abs().max(f64::MIN_POSITIVE) {
            return DualOutcome::Failed("P is not positive definite");
        }
        l[j * n + j] = d.sqrt();
    }
    // J = L^-T (upper triangular, column-major): row k of J is column k of
    // L^-1, from forward substitution L y = e_k (y_i = 0 for i < k).
    let mut jm = vec![0.0; n * n];
    let mut y = vec![0.0; n];
    for k in 0..n {
        y[k] = 1.0 / l[k * n + k];
        for i in k + 1..n {
            y[i] = -dot(&l[i * n + k..i * n + i], &y[k..i]) / l[i * n + i];
        }
        for i in k..n {
            jm[i * n + k] = y[i];
        }
    }
    // Unconstrained minimiser x = -P^-1 q = -J J' q.
    let mut x = vec![0.0; n];
    {
        let jtq: Vec<f64> = (0..n)
            .map(|c| dot(&jm[c * n..(c + 1) * n], &qp.q))
            .collect();
        for c in 0..n {
            let col = &jm[c * n..(c + 1) * n];
            for i in 0..n {
                x[i] -= col[i] * jtq[c];
            }
        }
    }
    let mut pool = Pool {
        n,
        normals: Vec::with_capacity(qp.n_lin * n + 64 * n),
        rhs: Vec::with_capacity(qp.n_lin + 64),
    };
    let mut lin_scale = Vec::with_capacity(qp.n_lin);
    for i in 0..qp.n_lin {
        let row: Vec<f64> = qp.a[i * n..(i + 1) * n].iter().map(|v| -v).collect();
        pool.push(&row, -qp.b[i]);
        lin_scale.push(qp.lin_tol * qp.b[i].abs().max(1.0));
    }
    let cone_start: Vec<usize> = qp
        .cones
        .iter()
        .scan(qp.n_lin, |s, &k| {
            let o = *s;
            *s += k;
            Some(o)
        })
        .collect();
    // Active set: pool indices, multipliers; R (upper triangular, column-major n x n).
    let mut active: Vec<usize> = Vec::with_capacity(n);
    let mut u: Vec<f64> = Vec::with_capacity(n + 1);
    let mut r = vec![0.0; n * n];
    let mut in_active = vec![false; qp.n_lin];
    let mut d = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut steps = 0usize;
    let mut s_buf = Vec::new();
    let mut nz = Vec::with_capacity(n);
    let mut initial = qp.initial.iter().copied();
    // Lazy scan: a row (cone) whose last computed value minus its
    // Lipschitz constant times the path length travelled since cannot be
    // violated now, and is not recomputed.
    let mut path = 0.0_f64;
    let lin_norm: Vec<f64> = (0..qp.n_lin)
        .map(|i| dot(pool.normal(i), pool.normal(i)).sqrt())
        .collect();
    let mut lin_last = vec![(f64::NEG_INFINITY, 0.0_f64); qp.n_lin];
    let cone_lip: Vec<f64> = cone_start
        .iter()
        .zip(&qp.cones)
        .map(|(&o, &k)| {
            let row = |r: usize| dot(&qp.a[r * n..(r + 1) * n], &qp.a[r * n..(r + 1) * n]);
            row(o).sqrt() + (o + 1..o + k).map(row).sum::<f64>().sqrt()
        })
        .collect();
    let mut cone_last = vec![(f64::NEG_INFINITY, 0.0_f64); qp.cones.len()];
    loop {
        if let Err(i) = budget.check() {
            return DualOutcome::Interrupted(i);
        }
        // The next constraint to add: a pending initial row, else the most
        // violated row or cone (scaled violation above 1, first wins ties).
        let mut pick: Option<Pick> = None;
        for i in initial.by_ref() {
            if in_active[i] {
                return DualOutcome::Failed("initial row repeated");
            }
            // only a violated row can enter with a tight, non-negative multiplier
            if dot(pool.normal(i), &x) - pool.rhs[i] < 0.0 {
                pick = Some(Pick::Row(i));
                break;
            }
        }
        if pick.is_none() {
            let mut worst = 1.0_f64;
            for i in 0..qp.n_lin {
                if in_active[i] {
                    continue;
                }
                let (last, at) = lin_last[i];
                if last - lin_norm[i] * (path - at) >= -0.5 * lin_scale[i] {
                    continue;
                }
                let s = dot(pool.normal(i), &x) - pool.rhs[i];
                lin_last[i] = (s, path);
                let v = -s / lin_scale[i];
                if v > worst {
                    worst = v;
                    pick = Some(Pick::Row(i));
                }
            }
            for (c, &o) in cone_start.iter().enumerate() {
                let tol = qp.cone_tol * qp.b[o].abs().max(1.0);
                let (last, at) = cone_last[c];
                if last - cone_lip[c] * (path - at) >= -0.5 * tol {
                    continue;
                }
                let norm = cone_slacks(qp, o, qp.cones[c], &x, &mut s_buf);
                cone_last[c] = (s_buf[0] - norm, path);
                let v = (norm - s_buf[0]) / tol;
                if v > worst {
                    worst = v;
                    pick = Some(Pick::Cone(c));
                }
            }
        }
        let p = match pick {
            None => {
                // a non-finite iterate scans as feasible (every comparison
                // with NaN is false): never report it as solved
                if x.iter().any(|v| !v.is_finite()) {
                    return DualOutcome::Failed("non-finite iterate");
                }
                return DualOutcome::Solved { x, steps };
            }
            Some(Pick::Row(i)) => i,
            Some(Pick::Cone(c)) => {
                // Tangent cut s_0 - u's_1.. >= 0 of cone c at x.
                let (o, k) = (cone_start[c], qp.cones[c]);
                let norm = cone_slacks(qp, o, k, &x, &mut s_buf);
                let mut normal = vec![0.0; n];
                let mut rhs = -qp.b[o];
                for (j, nv) in normal.iter_mut().enumerate() {
                    *nv = -qp.a[o * n + j];
                }
                if norm > 0.0 {
                    for t in 1..k {
                        let w = s_buf[t] / norm;
                        rhs += w * qp.b[o + t];
                        for j in 0..n {
                            normal[j] += w * qp.a[(o + t) * n + j];
                        }
                    }
                }
                pool.push(&normal, rhs)
            }
        };
        // Add p, possibly after dropping constraints (partial steps).
        u.push(0.0);
        loop {
            steps += 1;
            if steps > qp.max_steps {
                return DualOutcome::Failed("step limit");
            }
            if steps.is_multiple_of(CHECK_EVERY)
                && let Err(i) = budget.check()
            {
                return DualOutcome::Interrupted(i);
            }
            let q_act = active.len();
            let np = pool.normal(p);
            nz.clear();
            nz.extend((0..n).filter(|&i| np[i] != 0.0));
            if 4 * nz.len() < n {
                for c in 0..n {
                    let col = &jm[c * n..(c + 1) * n];
                    d[c] = nz.iter().map(|&i| col[i] * np[i]).sum();
                }
            } else {
                for c in 0..n {
                    d[c] = dot(&jm[c * n..(c + 1) * n], np);
                }
            }
            // z = J2 d2
            z.iter_mut().for_each(|v| *v = 0.0);
            for c in q_act..n {
                let dc = d[c];
                if dc == 0.0 {
                    continue;
                }
                let col = &jm[c * n..(c + 1) * n];
                for i in 0..n {
                    z[i] += col[i] * dc;
                }
            }
            // rr = R^-1 d1 (back substitution)
            let mut rr = vec![0.0; q_act];
            let d1_zero = d[..q_act].iter().all(|&v| v == 0.0);
            for i in (0..q_act).rev() {
                if d1_zero {
                    break;
                }
                let mut v = d[i];
                for k in i + 1..q_act {
                    v -= r[k * n + i] * rr[k];
                }
                rr[i] = v / r[i * n + i];
            }
            let ztn = dot(&z, np);
            let dd = dot(&d, &d);
            let full = if ztn > 1e-24 * dd {
                let s = dot(np, &x) - pool.rhs[p];
                Some(-s / ztn)
            } else {
                None
            };
            let mut partial: Option<(f64, usize)> = None;
            for (k, &rk) in rr.iter().enumerate() {
                if rk > 0.0 {
                    let t = u[k] / rk;
                    if partial.is_none_or(|(tp, _)| t < tp) {
                        partial = Some((t, k));
                    }
                }
            }
            let t = match (full, partial) {
                (None, None) => return DualOutcome::Infeasible,
                (Some(f), None) => f,
                (None, Some((tp, _))) => tp,
                (Some(f), Some((tp, _))) => f.min(tp),
            };
            let t = t.max(0.0);
            if full.is_some() && t > 0.0 {
                for i in 0..n {
                    x[i] += t * z[i];
                }
                path += t * dot(&z, &z).sqrt();
            }
            for k in 0..q_act {
                u[k] -= t * rr[k];
            }
            u[q_act] += t;
            let take_full = matches!(full, Some(f) if partial.is_none_or(|(tp, _)| f <= tp));
            if take_full {
                // Add p: rotate d[q_act..] into d[q_act], same rotations on J's columns.
                for j in (q_act + 1..n).rev() {
                    let (a0, b0) = (d[j - 1], d[j]);
                    if b0 == 0.0 {
                        continue;
                    }
                    let h = a0.hypot(b0);
                    let (cs, sn) = (a0 / h, b0 / h);
                    d[j - 1] = h;
                    d[j] = 0.0;
                    let (left, right) = jm.split_at_mut(j * n);
                    let cj1 = &mut left[(j - 1) * n..j * n];
                    let cj = &mut right[..n];
                    for i in 0..n {
                        let (x1, x2) = (cj1[i], cj[i]);
                        cj1[i] = cs * x1 + sn * x2;
                        cj[i] = -sn * x1 + cs * x2;
                    }
                }
                for i in 0..=q_act {
                    r[q_act * n + i] = d[i];
                }
                active.push(p);
                if p < qp.n_lin {
                    in_active[p] = true;
                }
                break;
            }
            // Partial step: drop constraint k and retry adding p.
            let (_, k) = partial.expect("partial step chosen");
            let dropped = active.remove(k);
            if dropped < qp.n_lin {
                in_active[dropped] = false;
                lin_last[dropped] = (0.0, path);
            }
            u.remove(k);
            // Remove column k of R and restore the triangle by rotations on rows.
            for c in k..q_act - 1 {
                for i in 0..=c + 1 {
                    r[c * n + i] = r[(c + 1) * n + i];
                }
            }
            for i in 0..n {
                r[(q_act - 1) * n + i] = 0.0;
            }
            for c in k..q_act - 1 {
                let (a0, b0) = (r[c * n + c], r[c * n + c + 1]);
                if b0 == 0.0 {
                    continue;
                }
                let h = a0.hypot(b0);
                let (cs, sn) = (a0 / h, b0 / h);
                for cc in c..q_act - 1 {
                    let (x1, x2) = (r[cc * n + c], r[cc * n + c + 1]);
                    r[cc * n + c] = cs * x1 + sn * x2;
                    r[cc * n + c + 1] = -sn * x1 + cs * x2;
                }
                r[c * n + c + 1] = 0.0;
                let (left, right) = jm.split_at_mut((c + 1) * n);
                let jc = &mut left[c * n..(c + 1) * n];
                let jc1 = &mut right[..n];
                for i in 0..n {
                    let (x1, x2) = (jc[i], jc1[i]);
                    jc[i] = cs * x1 + sn * x2;
                    jc1[i] = -sn * x1 + cs * x2;
                }
            }
            // The dropped constraint's multiplier was zero; the new one is u's last.
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    };

    fn clarabel_reference(qp: &DenseQp) -> Option<Vec<f64>> {
        let n = qp.n;
        let rows = qp.b.len();
        let (mut pi, mut pj, mut pv) = (vec![], vec![], vec![]);
        for c in 0..n {
            for r in 0..=c {
                pi.push(r);
                pj.push(c);
                pv.push(qp.p[c * n + r]);
            }
        }
        let p = CscMatrix::new_from_triplets(n, n, pi, pj, pv);
        let (mut ai, mut aj, mut av) = (vec![], vec![], vec![]);
        for r in 0..rows {
            for c in 0..n {
                ai.push(r);
                aj.push(c);
                av.push(qp.a[r * n + c]);
            }
        }
        let a = CscMatrix::new_from_triplets(rows, n, ai, aj, av);
        let mut cones = vec![SupportedConeT::NonnegativeConeT(qp.n_lin)];
        cones.extend(
            qp.cones
                .iter()
                .map(|&k| SupportedConeT::SecondOrderConeT(k)),
        );
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .unwrap();
        let mut s = DefaultSolver::new(&p, &qp.q, &a, &qp.b, &cones, settings).ok()?;
        s.solve();
        matches!(
            s.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
        .then(|| s.solution.x.clone())
    }

    fn objective(qp: &DenseQp, x: &[f64]) -> f64 {
        let n = qp.n;
        let mut f = dot(&qp.q, x);
        for c in 0..n {
            for r in 0..n {
                f += 0.5 * x[r] * qp.p[c * n + r] * x[c];
            }
        }
        f
    }

    /// Random PD P = M'M + I/10, rows through a random interior point so the
    /// problem is feasible, some cones of size 3 and 4.
    fn random_qp(seed: u64, n: usize, n_lin: usize, cones: &[usize]) -> DenseQp {
        let mut rnd = crate::planner::xorshift_unit(seed);
        let mut g = || 2.0 * rnd() - 1.0;
        let m: Vec<f64> = (0..n * n).map(|_| g()).collect();
        let mut p = vec![0.0; n * n];
        for c in 0..n {
            for r in 0..n {
                let v: f64 = (0..n).map(|k| m[r * n + k] * m[c * n + k]).sum();
                p[c * n + r] = v + if r == c { 0.1 } else { 0.0 };
            }
        }
        let q: Vec<f64> = (0..n).map(|_| 5.0 * g()).collect();
        let x0: Vec<f64> = (0..n).map(|_| 0.3 * g()).collect();
        let rows = n_lin + cones.iter().sum::<usize>();
        let a: Vec<f64> = (0..rows * n).map(|_| g()).collect();
        let mut b = vec![0.0; rows];
        for i in 0..n_lin {
            b[i] = dot(&a[i * n..(i + 1) * n], &x0) + 0.1 * (g() + 1.0);
        }
        let mut o = n_lin;
        for &k in cones {
            // s = b - A x0 strictly inside the cone
            let mut s: Vec<f64> = (0..k).map(|_| g()).collect();
            let tail = s[1..].iter().map(|v| v * v).sum::<f64>().sqrt();
            s[0] = tail + 0.1 * (g() + 1.0) + 0.01;
            for t in 0..k {
                b[o + t] = s[t] + dot(&a[(o + t) * n..(o + t + 1) * n], &x0);
            }
            o += k;
        }
        DenseQp {
            n,
            p,
            q,
            a,
            b,
            n_lin,
            cones: cones.to_vec(),
            lin_tol: 1e-12,
            cone_tol: 1e-11,
            max_steps: 10_000,
            initial: vec![],
        }
    }

    #[test]
    fn matches_clarabel_on_random_feasible_qps() {
        let mut checked = 0;
        for seed in 1..=60u64 {
            let n = 3 + (seed as usize % 9);
            let n_lin = 2 * n + (seed as usize % 5);
            let cones: Vec<usize> = (0..(seed as usize % 6)).map(|i| 3 + i % 2).collect();
            let qp = random_qp(seed, n, n_lin, &cones);
            let DualOutcome::Solved { x, .. } = solve(&qp) else {
                panic!("seed {seed}: {:?}", solve(&qp));
            };
            let Some(xr) = clarabel_reference(&qp) else {
                continue;
            };
            let (f, fr) = (objective(&qp, &x), objective(&qp, &xr));
            assert!(
                (f - fr).abs() <= 1e-7 * (1.0 + fr.abs()),
                "seed {seed}: {f} vs clarabel {fr}"
            );
            // feasibility to the tolerances
            for i in 0..qp.n_lin {
                let s = qp.b[i] - dot(&qp.a[i * n..(i + 1) * n], &x);
                assert!(s >= -1e-9, "seed {seed}: row {i} s = {s}");
            }
            let mut o = qp.n_lin;
            for &k in &qp.cones {
                let s: Vec<f64> = (o..o + k)
                    .map(|r| qp.b[r] - dot(&qp.a[r * n..(r + 1) * n], &x))
                    .collect();
                let tail = s[1..].iter().map(|v| v * v).sum::<f64>().sqrt();
                assert!(tail - s[0] <= 1e-9, "seed {seed}: cone at {o}");
                o += k;
            }
            checked += 1;
        }
        assert!(checked >= 55, "only {checked} compared");
    }

    /// The planner's structure: soft rows `b_i - A_i x + sigma_k >= 0`
    /// sharing slack columns with a linear cost and `sigma >= 0`, the slack
    /// Hessian only the tiny regularisation the planner uses (so `P^-1` is
    /// huge along the slacks), rows that conflict so some slacks are
    /// positive, soft rows scaled down beside their unit slack coefficient,
    /// slack columns first and their bounds as `initial` rows. Against
    /// clarabel on the unregularised problem. (This caught a dependence
    /// test relative to `|J'n|^2`, which the slack directions inflate.)
    #[test]
    fn matches_clarabel_with_regularised_slack_columns() {
        for seed in 100..130u64 {
            let (nf, ns) = (4 + seed as usize % 6, 3);
            let base = random_qp(seed, nf, 3 * nf, &[3, 3]);
            let n = nf + ns;
            let mut p = vec![0.0; n * n];
            for c in 0..nf {
                for r in 0..nf {
                    p[(c + ns) * n + r + ns] = base.p[c * nf + r];
                }
            }
            let mut q = vec![0.0; n];
            for k in 0..ns {
                q[k] = 1.0 + k as f64;
            }
            q[ns..].copy_from_slice(&base.q);
            // soft rows: every third linear row of the base, pushed the
            // wrong way so it conflicts, with slack k = i % ns
            let mut a = Vec::new();
            let mut b = Vec::new();
            for i in 0..base.n_lin {
                let mut row = vec![0.0; n];
                row[ns..].copy_from_slice(&base.a[i * nf..(i + 1) * nf]);
                let mut bi = base.b[i];
                if i % 3 == 0 {
                    // small coefficients beside the unit slack coefficient
                    // (planner rows span scales like this)
                    row[ns..].iter_mut().for_each(|v| *v *= 1e-2);
                    bi = 1e-2 * (bi - 1.5);
                    row[i % ns] = -1.0;
                }
                a.extend(row);
                b.push(bi);
            }
            for k in 0..ns {
                let mut row = vec![0.0; n];
                row[k] = -1.0;
                a.extend(row);
                b.push(0.0);
            }
            let n_lin = base.n_lin + ns;
            for r in base.n_lin..base.b.len() {
                let mut row = vec![0.0; n];
                row[ns..].copy_from_slice(&base.a[r * nf..(r + 1) * nf]);
                a.extend(row);
                b.push(base.b[r]);
            }
            let exact = DenseQp {
                n,
                p,
                q,
                a,
                b,
                n_lin,
                cones: base.cones.clone(),
                lin_tol: 1e-12,
                cone_tol: 1e-11,
                max_steps: 10_000,
                initial: (base.n_lin..n_lin).collect(),
            };
            let mut reg = exact.clone();
            let dmax = (ns..n).map(|i| reg.p[i * n + i]).fold(0.0_f64, f64::max);
            for k in 0..ns {
                reg.p[k * n + k] = 1e-8 * dmax;
            }
            let DualOutcome::Solved { x, .. } = solve(&reg) else {
                panic!("seed {seed}: {:?}", solve(&reg));
            };
            let xr = clarabel_reference(&exact).expect("clarabel solves the reference");
            let (f, fr) = (objective(&exact, &x), objective(&exact, &xr));
            assert!(
                (f - fr).abs() <= 1e-7 * (1.0 + fr.abs()),
                "seed {seed}: {f} vs clarabel {fr}"
            );
            assert!(
                xr[..ns].iter().any(|&v| v > 1e-5),
                "seed {seed}: slacks bind"
            );
        }
    }

    #[test]
    fn reports_inconsistent_rows_as_infeasible() {
        // x0 >= 1 and x0 <= 0
        let qp = DenseQp {
            n: 2,
            p: vec![1.0, 0.0, 0.0, 1.0],
            q: vec![0.0, 0.0],
            a: vec![-1.0, 0.0, 1.0, 0.0],
            b: vec![-1.0, 0.0],
            n_lin: 2,
            cones: vec![],
            lin_tol: 1e-12,
            cone_tol: 1e-12,
            max_steps: 100,
            initial: vec![],
        };
        assert_eq!(solve(&qp), DualOutcome::Infeasible);
    }

    #[test]
    fn an_expired_or_cancelled_budget_interrupts() {
        let qp = DenseQp {
            n: 2,
            p: vec![2.0, 0.0, 0.0, 2.0],
            q: vec![-4.0, -4.0],
            a: vec![1.0, 1.0],
            b: vec![2.0],
            n_lin: 1,
            cones: vec![],
            lin_tol: 1e-12,
            cone_tol: 1e-12,
            max_steps: 100,
            initial: vec![],
        };
        let expired = Budget::unlimited().with_deadline(std::time::Instant::now());
        assert_eq!(
            solve_budgeted(&qp, &expired),
            DualOutcome::Interrupted(Interrupted::DeadlineExceeded)
        );
        let (b, c) = Budget::new(None);
        assert!(matches!(
            solve_budgeted(&qp, &b),
            DualOutcome::Solved { .. }
        ));
        c.cancel();
        assert_eq!(
            solve_budgeted(&qp, &b),
            DualOutcome::Interrupted(Interrupted::Cancelled)
        );
    }

    /// Data whose steps overflow (a huge linear term against a tiny
    /// Hessian): the iterate leaves the finite numbers, and the answer is
    /// `Failed`, never `Solved` with infinities or NaN.
    #[test]
    fn overflowing_iterates_fail_instead_of_solving() {
        let qp = DenseQp {
            n: 2,
            p: vec![1e-300, 0.0, 0.0, 1e-300],
            q: vec![1e300, -1e300],
            a: vec![1.0, 1.0],
            b: vec![1.0],
            n_lin: 1,
            cones: vec![],
            lin_tol: 1e-12,
            cone_tol: 1e-12,
            max_steps: 100,
            initial: vec![],
        };
        assert!(
            matches!(solve(&qp), DualOutcome::Failed(_)),
            "{:?}",
            solve(&qp)
        );
    }

    #[test]
    fn refuses_an_indefinite_hessian() {
        let qp = DenseQp {
            n: 2,
            p: vec![1.0, 0.0, 0.0, -1.0],
            q: vec![0.0, 0.0],
            a: vec![],
            b: vec![],
            n_lin: 0,
            cones: vec![],
            lin_tol: 1e-12,
            cone_tol: 1e-12,
            max_steps: 100,
            initial: vec![],
        };
        assert!(matches!(solve(&qp), DualOutcome::Failed(_)));
    }
}
