//! Closed-form, O(M) solver for the equality-only, fixed-time minimum-snap
//! problem.
//!
//! Principal items: [`BandedProblem`] (the problem), [`solve`] (one-shot),
//! [`Workspace`] with [`solve_with`] (reuse buffers across calls), and
//! [`energy`] (exact integral of a squared derivative of a piecewise
//! polynomial).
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
//! # Method
//!
//! A backward Riccati-style dynamic programme over the joints, i.e. a
//! structured elimination of the block-banded KKT system. The state at joint
//! `i` is its derivatives `1..=k` (the position is fixed data); the decision
//! of segment `i` is its coefficients `k+1..=n`. Each stage is a small
//! equality-constrained quadratic programme (dimension `<= n`), solved by
//! Gauss-Jordan elimination with complete pivoting on the constraints and a
//! Cholesky factorisation of the reduced Hessian. Constraints a stage cannot
//! absorb (e.g. a degree-6, C3 segment ending at rest has 3 free
//! coefficients for 4 end conditions) are propagated to the previous joint,
//! as in constrained LQR. Cost: O(M n^3) flops, one pass back, one forward,
//! no allocation inside the loops.
//!
//! Numerical scaling: each segment uses normalised time `s = t / T_i` (its
//! coefficients are `a_j = c_j T_i^j`), the joint state at joint `i` is its
//! Taylor coefficients in the time scale `tau_i = min(T_{i-1}, T_i)`
//! (`T_0` and `T_{M-1}` at the ends), and the cost is normalised by the
//! geometric-mean duration. Tested against a dense KKT solve with adjacent
//! duration ratios from 1e-3 to 1e3.
//!
//! # Supported combinations
//!
//! Degree `1..=`[`MAX_DEGREE`] and any continuity `k < degree`, as long as
//! the problem has exactly one solution:
//! - too few coefficients for the boundary conditions (e.g. degree 5 with
//!   C4 and rest-with-jerk at both ends of one segment) is an
//!   [`InvalidInput`] naming `options.degree`;
//! - a family of equally good solutions (e.g. continuity 0 or free boundary
//!   derivatives leaving a zero-snap cubic undetermined, with no velocity
//!   weight) is an [`InvalidInput`] naming `options.continuity_order`;
//! - so is a problem the recursion finds too ill-conditioned (a reduced
//!   Hessian pivot below 1e-12 of its diagonal): seen for continuity of
//!   degree - 2 or more with mostly free boundary derivatives, for degrees
//!   10 and 11 with neighbouring durations differing by 30x or more, for
//!   degree 8 at 100x and for degrees 6 and 7 at 1000x (degrees 6 and 7 at
//!   100x solve). The cause is the sum of stage costs whose scales differ by
//!   `ratio^7`; the remedy (not done) is to eliminate first the segment
//!   directions that do not move the next joint state (the
//!   `s^(k+1) (1-s)^(k+1)` bubbles). The solver refuses rather than answer
//!   inaccurately.
//!
//! Accuracy (tests, against a dense KKT solve): cost within 1e-8 relative
//! for durations within a factor 4, within 1e-5 for neighbouring duration
//! ratios up to 1e3 (typically 1e-9 or better); positions, continuity and
//! boundary values within 1e-7 of the size of the derivative.
//!
//! Degrees 5..=11 with every continuity below the degree and every boundary
//! pattern are covered by the tests (those that are well posed solve; the
//! others return the errors above).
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
//! use fwav::planner::banded::{solve, BandedProblem, energy};
//! // 1-D rest to rest (v = a = j = 0) over D = 2 m in T = 1.5 s, degree 7.
//! let rest = Some([0.0; 3]);
//! let p = BandedProblem {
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
//! ```

// Index loops over small matrices read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use fwav::error::InvalidInput;
use fwav::trajectory::Segment;

/// Highest polynomial degree [`solve`] accepts.
pub const MAX_DEGREE: usize = 15;

/// Largest accepted ratio of the longest to the shortest segment duration.
pub const MAX_DURATION_RATIO: f64 = 1e6;

/// Capacity of the per-stage scratch matrices (coefficients per segment).
const CAP: usize = MAX_DEGREE + 1;
/// Capacity of the per-stage constraint rows (position, propagated, boundary).
const RCAP: usize = CAP + 8;
/// Relative pivot threshold for the constraint elimination (rows normalised
/// to unit max-norm).
const CONSTRAINT_TOL: f64 = 1e-10;
/// Relative pivot threshold for the reduced-Hessian Cholesky.
const HESSIAN_TOL: f64 = 1e-12;

/// An equality-only, fixed-time minimum-snap problem (see the module docs).
#[derive(Debug, Clone, Copy)]
pub struct BandedProblem<'a> {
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
pub fn solve(p: &BandedProblem) -> Result<Vec<Segment>, InvalidInput> {
    thread_local! {
        static WS: std::cell::RefCell<Workspace> = std::cell::RefCell::new(Workspace::default());
    }
    WS.with(|ws| match ws.try_borrow_mut() {
        Ok(mut ws) => solve_with(&mut ws, p),
        // Re-entrant call (cannot happen today): use a fresh workspace.
        Err(_) => solve_with(&mut Workspace::default(), p),
    })
}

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

/// As [`solve`], reusing the buffers of `ws`.
pub fn solve_with(ws: &mut Workspace, p: &BandedProblem) -> Result<Vec<Segment>, InvalidInput> {
    validate(p)?;
    // Monomorphise on the degree so the small loops have constant bounds.
    match p.degree {
        1 => solve_impl::<1>(ws, p),
        2 => solve_impl::<2>(ws, p),
        3 => solve_impl::<3>(ws, p),
        4 => solve_impl::<4>(ws, p),
        5 => solve_impl::<5>(ws, p),
        6 => solve_impl::<6>(ws, p),
        7 => solve_impl::<7>(ws, p),
        8 => solve_impl::<8>(ws, p),
        9 => solve_impl::<9>(ws, p),
        10 => solve_impl::<10>(ws, p),
        11 => solve_impl::<11>(ws, p),
        12 => solve_impl::<12>(ws, p),
        13 => solve_impl::<13>(ws, p),
        14 => solve_impl::<14>(ws, p),
        _ => solve_impl::<15>(ws, p),
    }
}

fn solve_impl<const N: usize>(
    ws: &mut Workspace,
    p: &BandedProblem,
) -> Result<Vec<Segment>, InvalidInput> {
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
            tabs: Tables::new(0),
        })
    });
    let Scratch { st, vf, geo, tabs } = &mut **scratch;
    if tabs.degree != n {
        *tabs = Tables::new(n);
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
                    row[..n].fill(0.0);
                    row[d - 1] = geo.lam[d - 1];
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
                        row[r] = tabs.binom[r + 1][d] * geo.lam[r];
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
        st.run::<N>(
            k,
            npar,
            geo,
            tabs,
            alpha,
            beta,
            qi,
            [qn[0] - qi[0], qn[1] - qi[1], qn[2] - qi[2]],
            vf,
            law,
        )
        .map_err(|e| e.into_input(i, p))?;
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
            for ax in 0..3 {
                coeffs[ax].push(y[r][ax] * f);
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
    Ok(out)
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
                        * fwav::trajectory::poly::falling_factorial(j, order)
                        * fwav::trajectory::poly::falling_factorial(l, order)
                        * t.powi(e)
                        / e as f64;
                }
            }
        }
    }
    total
}

fn validate(p: &BandedProblem) -> Result<(), InvalidInput> {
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
            fwav::error::require_positive(&format!("segment_durations_s[{i}]"), t)?;
        }
        if t < tmin {
            (tmin, imin) = (t, i);
        }
        if t > tmax {
            (tmax, imax) = (t, i);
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
        fwav::error::require_non_negative(name, w)?;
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

/// Binomials, factorials and the normalised Hessians of one degree.
#[derive(Clone)]
struct Tables {
    degree: usize,
    binom: [[f64; CAP]; CAP],
    fact: [f64; CAP],
    /// `int_0^1 (d^4/ds^4 s^j)(d^4/ds^4 s^l) ds`.
    q4: [[f64; CAP]; CAP],
    /// `int_0^1 (d/ds s^j)(d/ds s^l) ds`.
    q1: [[f64; CAP]; CAP],
}

impl Tables {
    fn new(n: usize) -> Self {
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
        let mut q4 = [[0.0; CAP]; CAP];
        let mut q1 = [[0.0; CAP]; CAP];
        for j in 0..=n {
            for l in 0..=n {
                if j >= 4 && l >= 4 {
                    q4[j][l] = ff(j, 4) * ff(l, 4) / (j + l - 7) as f64;
                }
                if j >= 1 && l >= 1 {
                    q1[j][l] = (j * l) as f64 / (j + l - 1) as f64;
                }
            }
        }
        Self {
            degree: n,
            binom,
            fact,
            q4,
            q1,
        }
    }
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
                self.f[d][r] = sp * tabs.binom[r + 1][d + 1] * self.lam[r];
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
    fn into_input(self, stage: usize, p: &BandedProblem) -> InvalidInput {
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
        qi: [f64; 3],
        dq: [f64; 3],
        vf: &mut ValueFn,
        law: &mut [f64],
    ) -> Result<(), StageError> {
        let n = N;
        let lam = &geo.lam;
        // Stage Hessian hy = 2 L'HsL + F'PF and linear term.
        for r in 0..n {
            for s in r..n {
                let hs = alpha * tabs.q4[r + 1][s + 1] + beta * tabs.q1[r + 1][s + 1];
                self.hy[r][s] = 2.0 * hs * lam[r] * lam[s];
            }
            let hs0 = alpha * tabs.q4[r + 1][0] + beta * tabs.q1[r + 1][0];
            let c = 2.0 * hs0 * lam[r];
            self.hv[r] = [c * qi[0], c * qi[1], c * qi[2]];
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
        self.rows[nr][..n].copy_from_slice(&lam[..n]);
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
        Ok(())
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
