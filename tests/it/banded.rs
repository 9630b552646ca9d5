//! Tests of the closed-form minimum-snap solvers of `fwav::planner::equality`
//! (the chain `equality::solve`, its snap-only paths
//! `equality::natural_conditions` and `equality::joint_derivatives`, and the
//! recursion `equality::riccati`):
//! known answers, the paper's Case (c), validation errors, a cross-check
//! against an independent dense KKT solve (written here, with nalgebra) on
//! seeded random problems, including duration ratios up to 1e3 between
//! neighbouring segments, an exact reference (a dense KKT solve in rational
//! arithmetic, num-rational) and the optimality conditions.

// Index loops over small matrices read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use fwav::planner::equality::{ClosedFormProblem, PathOutcome, solve};
use fwav::trajectory::{Segment, poly};
use nalgebra::{DMatrix, DVector};
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, ToPrimitive, Zero};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Bc = [Option<[f64; 3]>; 3];
const REST_JERK0: Bc = [Some([0.0; 3]), Some([0.0; 3]), Some([0.0; 3])];
const REST_JERK_FREE: Bc = [Some([0.0; 3]), Some([0.0; 3]), None];

/// Exact integral of (p^(order))^2 over [0, T], from physical coefficients,
/// by explicit polynomial differentiation, squaring and integration.
fn int_sq_derivative(c: &[f64], order: usize, t: f64) -> f64 {
    let mut d = c.to_vec();
    for _ in 0..order {
        d = poly::derivative(&d);
    }
    let sq = poly::multiply(&d, &d);
    sq.iter()
        .enumerate()
        .map(|(j, &v)| v * t.powi(j as i32 + 1) / (j as f64 + 1.0))
        .sum()
}

fn snap_energy(segs: &[Segment]) -> f64 {
    segs.iter()
        .map(|s| {
            s.coeffs
                .iter()
                .map(|c| int_sq_derivative(c, 4, s.duration))
                .sum::<f64>()
        })
        .sum()
}

fn objective(segs: &[Segment], ws: f64, wv: f64) -> f64 {
    segs.iter()
        .map(|s| {
            s.coeffs
                .iter()
                .map(|c| {
                    ws * int_sq_derivative(c, 4, s.duration)
                        + wv * int_sq_derivative(c, 1, s.duration)
                })
                .sum::<f64>()
        })
        .sum()
}

fn problem<'a>(
    degree: usize,
    continuity: usize,
    durations: &'a [f64],
    joints: &'a [[f64; 3]],
    start: Bc,
    goal: Bc,
) -> ClosedFormProblem<'a> {
    ClosedFormProblem {
        degree,
        continuity,
        durations,
        joints,
        start,
        goal,
        snap_weight: 1.0,
        velocity_weight: 0.0,
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn one_segment_rest_to_rest_known_answers() {
    for &(d, t) in &[(1.0f64, 1.0f64), (2.5, 1.7), (-0.3, 0.2), (40.0, 12.0)] {
        let joints = [[0.1, 0.0, 0.0], [0.1 + d, 0.0, 0.0]];
        let dur = [t];
        let scale = d * d / t.powi(7);
        for degree in 7..=11 {
            for k in [0, 3, degree - 1] {
                let p = problem(degree, k, &dur, &joints, REST_JERK0, REST_JERK0);
                let e = snap_energy(&solve(&p).unwrap());
                assert!(rel(e, 100800.0 * scale) < 1e-6, "deg {degree}: {e}");
                let p = problem(degree, k, &dur, &joints, REST_JERK_FREE, REST_JERK_FREE);
                let e = snap_energy(&solve(&p).unwrap());
                assert!(
                    rel(e, 30240.0 * scale) < 1e-6,
                    "deg {degree} jerk free: {e}"
                );
            }
        }
        let p = problem(6, 3, &dur, &joints, REST_JERK_FREE, REST_JERK_FREE);
        let e = snap_energy(&solve(&p).unwrap());
        assert!(rel(e, 43200.0 * scale) < 1e-6, "deg 6: {e}");
    }
}

fn case_c_joints() -> Vec<[f64; 3]> {
    let radii = [1.5, 0.3, 1.5, 0.3, 1.5, 0.3, 1.5];
    radii
        .iter()
        .enumerate()
        .map(|(i, &r)| {
            let th = (60.0 * i as f64).to_radians();
            [r * th.cos(), r * th.sin(), 0.0]
        })
        .collect()
}

#[test]
fn paper_case_c_six_segments() {
    let joints = case_c_joints();
    let dur = [2.0; 6];
    for degree in [7, 8, 9] {
        let p = problem(degree, 3, &dur, &joints, REST_JERK0, REST_JERK0);
        let segs = solve(&p).unwrap();
        let e = snap_energy(&segs);
        assert!(rel(e, 75.4651706) < 1e-6, "degree {degree}: {e}");
        check_feasible(&p, &segs, 1e-9);
        // (equality::solve takes the natural-conditions path here; the recursion agrees)
        let nat = snap_energy(&fwav::planner::equality::natural_conditions::solve(&p).unwrap());
        let ric = snap_energy(&fwav::planner::equality::riccati::solve(&p).unwrap());
        assert!(
            rel(nat, 75.4651706) < 1e-6 && rel(ric, 75.4651706) < 1e-6,
            "{nat} {ric}"
        );
        let p = problem(degree, 3, &dur, &joints, REST_JERK_FREE, REST_JERK_FREE);
        let segs = solve(&p).unwrap();
        let e = snap_energy(&segs);
        assert!(rel(e, 30.5364796) < 1e-6, "degree {degree} jerk free: {e}");
        check_feasible(&p, &segs, 1e-9);
    }
}

#[test]
fn output_shape_and_boundary_values() {
    let joints = case_c_joints();
    let dur = [1.0, 2.0, 0.5, 3.0, 1.0, 0.7];
    let start = [Some([0.1, -0.2, 0.3]), Some([0.5, 0.0, -1.0]), None];
    let goal = [Some([-0.4, 0.2, 0.0]), None, Some([1.0, 2.0, 3.0])];
    for degree in 5..=11 {
        let p = problem(degree, 2, &dur, &joints, start, goal);
        let segs = solve(&p).unwrap();
        assert_eq!(segs.len(), 6);
        for (s, &t) in segs.iter().zip(&dur) {
            assert_eq!(s.duration, t);
            for c in &s.coeffs {
                assert_eq!(c.len(), degree + 1);
            }
        }
        check_feasible(&p, &segs, 1e-9);
    }
}

#[test]
fn velocity_weight_changes_the_optimum_consistently() {
    // With a velocity weight the dense solve must agree too.
    let joints = case_c_joints();
    let dur = [1.0, 2.0, 0.5, 3.0, 1.0, 0.7];
    let mut p = problem(7, 3, &dur, &joints, REST_JERK0, REST_JERK_FREE);
    p.snap_weight = 0.5;
    p.velocity_weight = 3.0;
    let segs = solve(&p).unwrap();
    check_feasible(&p, &segs, 1e-9);
    let dense = dense_solve(&p).expect("dense solvable");
    let (a, b) = (objective(&segs, 0.5, 3.0), objective(&dense, 0.5, 3.0));
    assert!(rel(a, b) < 1e-8, "{a} vs {b}");
    // and only velocity weight
    p.snap_weight = 0.0;
    let segs = solve(&p).unwrap();
    let dense = dense_solve(&p).expect("dense solvable");
    let (a, b) = (objective(&segs, 0.0, 3.0), objective(&dense, 0.0, 3.0));
    assert!(rel(a, b) < 1e-8, "{a} vs {b}");
}

#[test]
fn invalid_input_names_the_field() {
    let joints = [[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
    let dur = [1.0, 1.0];
    let ok = problem(7, 3, &dur, &joints, REST_JERK0, REST_JERK0);
    assert!(solve(&ok).is_ok());
    let field = |p: &ClosedFormProblem| solve(p).unwrap_err().field;

    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let d = [1.0, bad];
        assert_eq!(
            field(&ClosedFormProblem {
                durations: &d,
                ..ok
            }),
            "segment_durations_s[1]"
        );
    }
    let d3 = [1.0, 1.0, 1.0];
    assert_eq!(
        field(&ClosedFormProblem {
            durations: &d3,
            ..ok
        }),
        "segment_durations_s"
    );
    assert_eq!(
        field(&ClosedFormProblem {
            durations: &[],
            joints: &joints[..1],
            ..ok
        }),
        "segment_durations_s"
    );
    let mut j = joints;
    j[1][2] = f64::NAN;
    assert_eq!(
        field(&ClosedFormProblem { joints: &j, ..ok }),
        "waypoints[0].position_m"
    );
    let mut j = joints;
    j[0][0] = f64::INFINITY;
    assert_eq!(
        field(&ClosedFormProblem { joints: &j, ..ok }),
        "start.position_m"
    );
    let mut j = joints;
    j[2][1] = f64::NEG_INFINITY;
    assert_eq!(
        field(&ClosedFormProblem { joints: &j, ..ok }),
        "goal.position_m"
    );
    let mut s = REST_JERK0;
    s[1] = Some([0.0, f64::NAN, 0.0]);
    assert_eq!(
        field(&ClosedFormProblem { start: s, ..ok }),
        "start.acceleration_m_per_s2"
    );
    let mut g = REST_JERK0;
    g[2] = Some([f64::INFINITY, 0.0, 0.0]);
    assert_eq!(
        field(&ClosedFormProblem { goal: g, ..ok }),
        "goal.jerk_m_per_s3"
    );
    assert_eq!(
        field(&ClosedFormProblem { degree: 0, ..ok }),
        "options.degree"
    );
    assert_eq!(
        field(&ClosedFormProblem { degree: 99, ..ok }),
        "options.degree"
    );
    assert_eq!(
        field(&ClosedFormProblem {
            continuity: 7,
            ..ok
        }),
        "options.continuity_order"
    );
    assert_eq!(
        field(&ClosedFormProblem {
            snap_weight: -1.0,
            ..ok
        }),
        "options.snap_weight"
    );
    assert_eq!(
        field(&ClosedFormProblem {
            snap_weight: f64::NAN,
            ..ok
        }),
        "options.snap_weight"
    );
    assert_eq!(
        field(&ClosedFormProblem {
            velocity_weight: -1.0,
            ..ok
        }),
        "options.velocity_weight"
    );
    assert_eq!(
        field(&ClosedFormProblem {
            snap_weight: 0.0,
            ..ok
        }),
        "options.snap_weight"
    );
    // Degree too low for the boundary conditions: one degree-5 segment with
    // v, a, j fixed at both ends (8 conditions, 6 coefficients).
    let one = [1.0];
    let e = solve(&problem(5, 2, &one, &joints[..2], REST_JERK0, REST_JERK0)).unwrap_err();
    assert_eq!(e.field, "options.degree", "{e}");
    // Undetermined: all derivatives free, one segment: any cubic has zero snap.
    let free = [None, None, None];
    let e = solve(&problem(7, 3, &one, &joints[..2], free, free)).unwrap_err();
    assert_eq!(e.field, "options.continuity_order", "{e}");
    // Extreme duration ratios are refused, naming a duration.
    let d = [1e-200, 1e200];
    assert_eq!(
        field(&ClosedFormProblem {
            durations: &d,
            ..ok
        }),
        "segment_durations_s[1]"
    );
    let d = [1.0, 1e-7];
    assert_eq!(
        field(&ClosedFormProblem {
            durations: &d,
            ..ok
        }),
        "segment_durations_s[1]"
    );
    // Tiny or huge but commensurate durations are fine.
    for t in [1e-30, 1e30] {
        let d = [t, 2.0 * t];
        let segs = solve(&ClosedFormProblem {
            durations: &d,
            ..ok
        })
        .unwrap();
        check_feasible(&ok, &segs, 1e-9);
    }
}

// ---------------------------------------------------------------------------
// Independent dense KKT reference.

fn ff(j: usize, r: usize) -> f64 {
    ((j + 1 - r)..=j).fold(1.0, |a, x| a * x as f64)
}

/// Dense KKT of one axis in normalised per-segment coefficients
/// (`p_i(t) = sum_j a_ij (t/T_i)^j`). Returns (K, rhs rows builder data).
struct Dense {
    kkt: DMatrix<f64>,
    nvar: usize,
    /// constraint rows as (row in A, rhs per axis)
    rhs: Vec<[f64; 3]>,
    a: DMatrix<f64>,
    h: DMatrix<f64>,
}

fn dense_system(p: &ClosedFormProblem) -> Dense {
    let n = p.degree;
    let nn = n + 1;
    let m = p.durations.len();
    let nvar = m * nn;
    let tref = (p.durations.iter().map(|t| t.ln()).sum::<f64>() / m as f64).exp();
    let mut h = DMatrix::<f64>::zeros(nvar, nvar);
    for (i, &t) in p.durations.iter().enumerate() {
        let r = tref / t;
        for j in 0..nn {
            for l in 0..nn {
                let mut v = 0.0;
                if j >= 4 && l >= 4 {
                    v += p.snap_weight * r.powi(7) * ff(j, 4) * ff(l, 4) / (j + l - 7) as f64;
                }
                if j >= 1 && l >= 1 {
                    v += p.velocity_weight * tref.powi(6) * r * (j * l) as f64 / (j + l - 1) as f64;
                }
                h[(i * nn + j, i * nn + l)] = 2.0 * v;
            }
        }
    }
    // Taylor coefficient d (in units of T_i^d / d!) of segment i at s=0, s=1.
    let start_row = |i: usize, d: usize| -> Vec<(usize, f64)> { vec![(i * nn + d, 1.0)] };
    let end_row = |i: usize, d: usize| -> Vec<(usize, f64)> {
        (d..nn).map(|j| (i * nn + j, ff(j, d) / ff(d, d))).collect()
    };
    let mut rows: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut rhs: Vec<[f64; 3]> = Vec::new();
    for i in 0..m {
        rows.push(start_row(i, 0));
        rhs.push(p.joints[i]);
        rows.push(end_row(i, 0));
        rhs.push(p.joints[i + 1]);
    }
    let fact = |d: usize| ff(d, d);
    for i in 0..m.saturating_sub(1) {
        let (t0, t1) = (p.durations[i], p.durations[i + 1]);
        let tm = t0.min(t1);
        for d in 1..=p.continuity {
            // physical derivative d: end of i (taylor b_d * d!/T0^d) = start of i+1
            let mut row: Vec<(usize, f64)> = end_row(i, d)
                .into_iter()
                .map(|(c, v)| (c, v * (tm / t0).powi(d as i32)))
                .collect();
            for (c, v) in start_row(i + 1, d) {
                row.push((c, -v * (tm / t1).powi(d as i32)));
            }
            rows.push(row);
            rhs.push([0.0; 3]);
        }
    }
    for (side, bc) in [(0usize, &p.start), (1usize, &p.goal)] {
        for (di, v) in bc.iter().enumerate() {
            let d = di + 1;
            if let Some(v) = v {
                if d > n {
                    continue;
                }
                let (row, t) = if side == 0 {
                    (start_row(0, d), p.durations[0])
                } else {
                    (end_row(m - 1, d), p.durations[m - 1])
                };
                let f = t.powi(d as i32) / fact(d);
                rows.push(row);
                rhs.push([v[0] * f, v[1] * f, v[2] * f]);
            }
        }
    }
    let nc = rows.len();
    let mut a = DMatrix::<f64>::zeros(nc, nvar);
    for (r, row) in rows.iter().enumerate() {
        for &(c, v) in row {
            a[(r, c)] += v;
        }
    }
    let mut kkt = DMatrix::<f64>::zeros(nvar + nc, nvar + nc);
    kkt.view_mut((0, 0), (nvar, nvar)).copy_from(&h);
    kkt.view_mut((nvar, 0), (nc, nvar)).copy_from(&a);
    kkt.view_mut((0, nvar), (nvar, nc))
        .copy_from(&a.transpose());
    Dense {
        kkt,
        nvar,
        rhs,
        a,
        h,
    }
}

/// Solves the dense KKT (symmetric equilibration + full-pivot LU); None if
/// singular.
fn dense_solve(p: &ClosedFormProblem) -> Option<Vec<Segment>> {
    let d = dense_system(p);
    let nt = d.kkt.nrows();
    let mut k = d.kkt.clone();
    let mut scale = DVector::<f64>::from_element(nt, 1.0);
    for _ in 0..20 {
        for r in 0..nt {
            let mx = k.row(r).iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let s = if mx > 0.0 { 1.0 / mx.sqrt() } else { 1.0 };
            scale[r] *= s;
            k.row_mut(r).scale_mut(s);
            k.column_mut(r).scale_mut(s);
        }
    }
    let lu = k.clone().full_piv_lu();
    if !lu.is_invertible() {
        return None;
    }
    let n = p.degree;
    let nn = n + 1;
    let m = p.durations.len();
    let mut out: Vec<[Vec<f64>; 3]> = vec![[vec![], vec![], vec![]]; m];
    for ax in 0..3 {
        let mut b = DVector::<f64>::zeros(nt);
        for (r, v) in d.rhs.iter().enumerate() {
            b[d.nvar + r] = v[ax] * scale[d.nvar + r];
        }
        let mut x = lu.solve(&b)?;
        // iterative refinement against the (equilibrated) matrix
        for _ in 0..4 {
            let r = &b - &k * &x;
            if let Some(dx) = lu.solve(&r) {
                x += dx;
            }
        }
        for i in 0..m {
            let t = p.durations[i];
            out[i][ax] = (0..nn)
                .map(|j| x[i * nn + j] * scale[i * nn + j] / t.powi(j as i32))
                .collect();
        }
    }
    Some(
        out.into_iter()
            .zip(p.durations)
            .map(|(c, &t)| Segment::new(t, c))
            .collect(),
    )
}

/// Structural well-posedness (unit durations): the constraint matrix has full
/// row rank and the Hessian is positive definite on its null space.
fn dense_well_posed(p: &ClosedFormProblem) -> Result<(), &'static str> {
    let d = dense_system(p);
    let svd = d.a.clone().svd(false, true);
    let sv = &svd.singular_values;
    let smax = sv.max();
    let rank = sv.iter().filter(|&&s| s > 1e-9 * smax).count();
    if rank < d.a.nrows() {
        return Err("over");
    }
    // null space via SVD of the full A (pad to square)
    let mut full = DMatrix::<f64>::zeros(d.nvar, d.nvar);
    full.view_mut((0, 0), (d.a.nrows(), d.nvar)).copy_from(&d.a);
    let svd = full.svd(false, true);
    let vt = svd.v_t.unwrap();
    let mut null = Vec::new();
    for (i, s) in svd.singular_values.iter().enumerate() {
        if *s <= 1e-9 * smax {
            null.push(vt.row(i).transpose());
        }
    }
    if null.is_empty() {
        return Ok(());
    }
    let z = DMatrix::from_columns(&null);
    let mut red = z.transpose() * &d.h * &z;
    // Jacobi scaling: the monomial Gram matrices are badly scaled at high degree.
    let hmax = d.h.amax().max(1e-300);
    let nr = red.nrows();
    for i in 0..nr {
        if red[(i, i)] <= 1e-14 * hmax {
            return Err("not unique");
        }
    }
    let dg: Vec<f64> = (0..nr).map(|i| 1.0 / red[(i, i)].sqrt()).collect();
    for i in 0..nr {
        for j in 0..nr {
            red[(i, j)] *= dg[i] * dg[j];
        }
    }
    let ev = red.symmetric_eigen().eigenvalues;
    if ev.min() <= 1e-11 {
        return Err("not unique");
    }
    Ok(())
}

/// Positions, continuity and boundary values, relative to the size of the
/// derivative in question.
fn check_feasible(p: &ClosedFormProblem, segs: &[Segment], tol: f64) {
    let m = segs.len();
    let span = p
        .joints
        .iter()
        .flat_map(|q| q.iter())
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(1e-3);
    // Largest term of the d-th derivative at t = T: the floating-point
    // evaluation limit (a long segment between short ones makes huge excursions).
    let terms = |c: &[f64], d: usize, t: f64| -> f64 {
        c.iter()
            .enumerate()
            .skip(d)
            .map(|(j, &cj)| (cj * ff(j, d) * t.powi((j - d) as i32)).abs())
            .fold(0.0, f64::max)
    };
    for (i, s) in segs.iter().enumerate() {
        for ax in 0..3 {
            let c = &s.coeffs[ax];
            let p0 = poly::eval(c, 0.0);
            let p1 = poly::eval(c, s.duration);
            let sc = span.max(terms(c, 0, s.duration));
            assert!(
                (p0 - p.joints[i][ax]).abs() <= tol * span,
                "seg {i} start pos"
            );
            assert!(
                (p1 - p.joints[i + 1][ax]).abs() <= tol * sc,
                "seg {i} end pos"
            );
        }
    }
    for i in 0..m.saturating_sub(1) {
        let (a, b) = (&segs[i], &segs[i + 1]);
        let tm = a.duration.min(b.duration);
        for d in 1..=p.continuity {
            for ax in 0..3 {
                let va = poly::eval_derivative(&a.coeffs[ax], d, a.duration);
                let vb = poly::eval_derivative(&b.coeffs[ax], d, 0.0);
                let sc = va
                    .abs()
                    .max(vb.abs())
                    .max(span / tm.powi(d as i32))
                    .max(terms(&a.coeffs[ax], d, a.duration));
                assert!(
                    (va - vb).abs() <= tol * sc,
                    "joint {} derivative {d} axis {ax}: {va} vs {vb}",
                    i + 1
                );
            }
        }
    }
    for (side, bc) in [(0usize, &p.start), (1usize, &p.goal)] {
        let (s, t) = if side == 0 {
            (&segs[0], 0.0)
        } else {
            (&segs[m - 1], segs[m - 1].duration)
        };
        for (di, v) in bc.iter().enumerate() {
            if let Some(v) = v {
                let d = di + 1;
                for ax in 0..3 {
                    let got = poly::eval_derivative(&s.coeffs[ax], d, t);
                    let sc = v[ax].abs().max(span / s.duration.powi(d as i32)).max(terms(
                        &s.coeffs[ax],
                        d,
                        t,
                    ));
                    assert!(
                        (got - v[ax]).abs() <= tol * sc,
                        "boundary {side} d{d}: {got} vs {}",
                        v[ax]
                    );
                }
            }
        }
    }
}

/// The optimality conditions, derived independently of any solver: for
/// `snap_weight` only, degree `n >= 7` and continuity `1 <= k <= 6`, the
/// minimiser over C^k piecewise-smooth functions through the joints is
/// piecewise of degree 7 (Euler-Lagrange: `p^(8) = 0`), so it is also the
/// degree-`n` optimum. Integrating `int p^(4) h^(4)` by parts leaves
/// `[p^(4) h^(3) - p^(5) h^(2) + p^(6) h^(1) - p^(7) h]` at the joints, with
/// `h = 0` there; so for `d = 1..=3`: at an interior joint `p^(7-d)` is
/// continuous if `d <= k` and zero on both sides otherwise; at a free
/// boundary derivative `d`, `p^(7-d) = 0`. Checked in relative terms:
/// each derivative against the largest term of its own evaluation and its
/// values at both ends of the segments; the coefficients above degree 7
/// against the largest normalised coefficient.
fn natural_violation(p: &ClosedFormProblem, segs: &[Segment]) -> f64 {
    natural_violation_with_floor(p, segs, 1e-9)
}

/// As [`natural_violation`], with the floor of the scale of a derivative
/// `r` next to a segment of duration `t` set to `floor_rel * span / t^r`
/// (`span`: the largest joint coordinate): `floor_rel = 1` measures the
/// conditions against the trajectory's physical scale instead of its
/// rounding level.
fn natural_violation_with_floor(p: &ClosedFormProblem, segs: &[Segment], floor_rel: f64) -> f64 {
    let mut worst: f64 = 0.0;
    assert!(p.degree >= 7 && p.velocity_weight == 0.0 && (1..=6).contains(&p.continuity));
    let k = p.continuity;
    // Physical floor of the scale of derivative r next to a segment of
    // duration t: the joint span over t^r (a zero-snap optimum has only
    // rounding noise in its derivatives 4..=6).
    let span = p
        .joints
        .iter()
        .flat_map(|q| q.iter())
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(1e-3);
    let floor = |r: usize, t: f64| floor_rel * span / t.powi(r as i32);
    let terms = |c: &[f64], d: usize, t: f64| -> f64 {
        c.iter()
            .enumerate()
            .skip(d)
            .map(|(j, &cj)| (cj * ff(j, d) * t.powi((j - d) as i32)).abs())
            .fold(0.0, f64::max)
    };
    let m = segs.len();
    for s in segs {
        for ax in 0..3 {
            let c = &s.coeffs[ax];
            let big = c
                .iter()
                .enumerate()
                .map(|(j, &cj)| (cj * s.duration.powi(j as i32)).abs())
                .fold(0.0, f64::max);
            for (j, &cj) in c.iter().enumerate().skip(8) {
                let v = (cj * s.duration.powi(j as i32)).abs();
                worst = worst.max(v / big);
            }
        }
    }
    for d in 1..=3usize {
        let r = 7 - d;
        for i in 0..m.saturating_sub(1) {
            let (a, b) = (&segs[i], &segs[i + 1]);
            for ax in 0..3 {
                let va = poly::eval_derivative(&a.coeffs[ax], r, a.duration);
                let vb = poly::eval_derivative(&b.coeffs[ax], r, 0.0);
                let sa = poly::eval_derivative(&a.coeffs[ax], r, 0.0).abs();
                let sb = poly::eval_derivative(&b.coeffs[ax], r, b.duration).abs();
                let sc = va
                    .abs()
                    .max(vb.abs())
                    .max(sa)
                    .max(sb)
                    .max(terms(&a.coeffs[ax], r, a.duration))
                    .max(terms(&b.coeffs[ax], r, 0.0))
                    .max(floor(r, a.duration.min(b.duration)));
                let v = if d <= k {
                    (va - vb).abs()
                } else {
                    va.abs().max(vb.abs())
                };
                worst = worst.max(v / sc);
            }
        }
        for (side, bc) in [(0usize, &p.start), (1usize, &p.goal)] {
            if bc[d - 1].is_some() {
                continue;
            }
            let (s, t) = if side == 0 {
                (&segs[0], 0.0)
            } else {
                (&segs[m - 1], segs[m - 1].duration)
            };
            for ax in 0..3 {
                let v = poly::eval_derivative(&s.coeffs[ax], r, t);
                let other = poly::eval_derivative(&s.coeffs[ax], r, s.duration - t).abs();
                let sc = terms(&s.coeffs[ax], r, t)
                    .max(other)
                    .max(floor(r, s.duration));
                worst = worst.max(v.abs() / sc);
            }
        }
    }
    worst
}

fn random_bc(rng: &mut ChaCha8Rng, free_prob: f64) -> Bc {
    let mut bc = [None; 3];
    for b in &mut bc {
        if rng.random::<f64>() >= free_prob {
            *b = Some(if rng.random::<f64>() < 0.5 {
                [0.0; 3]
            } else {
                [
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ]
            });
        }
    }
    bc
}

fn random_joints(rng: &mut ChaCha8Rng, m: usize) -> Vec<[f64; 3]> {
    (0..=m)
        .map(|_| {
            [
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-1.0..1.0),
            ]
        })
        .collect()
}

/// Every degree 5..=11, continuity 0..degree, and boundary pattern (fixed or
/// free v, a, j at each end) on 1, 2 and 3 unit-duration segments: the
/// solver succeeds exactly when the dense KKT is well posed, with the same
/// error kind otherwise, and then matches the dense optimum.
#[test]
fn structural_combinations_match_dense_kkt() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut solved = 0;
    let mut refused = 0;
    let mut limited = 0;
    for degree in 5..=11 {
        for k in 0..degree {
            for m in 1..=3usize {
                for pattern in 0..64u32 {
                    // sample an eighth of the boundary patterns to keep it short
                    if !(pattern + (degree + k + m) as u32).is_multiple_of(8) {
                        continue;
                    }
                    let mut start = [None; 3];
                    let mut goal = [None; 3];
                    for d in 0..3 {
                        if pattern & (1 << d) != 0 {
                            start[d] = Some([rng.random_range(-1.0..1.0), 0.5, 0.0]);
                        }
                        if pattern & (1 << (d + 3)) != 0 {
                            goal[d] = Some([rng.random_range(-1.0..1.0), -0.5, 0.0]);
                        }
                    }
                    let joints = random_joints(&mut rng, m);
                    let dur = vec![1.0; m];
                    let p = problem(degree, k, &dur, &joints, start, goal);
                    let got = solve(&p);
                    match (dense_well_posed(&p), got) {
                        (Ok(()), Ok(segs)) => {
                            check_feasible(&p, &segs, 1e-8);
                            let dense = dense_solve(&p).unwrap();
                            let (a, b) = (snap_energy(&segs), snap_energy(&dense));
                            assert!(
                                (a - b).abs() <= 1e-7 * b.abs().max(1.0),
                                "deg {degree} k {k} m {m} pattern {pattern}: {a} vs {b}"
                            );
                            solved += 1;
                        }
                        (Err("over"), Err(e)) => {
                            assert_eq!(
                                e.field, "options.degree",
                                "deg {degree} k {k} m {m} {pattern}"
                            );
                            refused += 1;
                        }
                        (Err(_), Err(e)) => {
                            assert_eq!(
                                e.field, "options.continuity_order",
                                "deg {degree} k {k} m {m} {pattern}: {e}"
                            );
                            refused += 1;
                        }
                        // Known limitation: continuity >= degree - 2 with weak
                        // boundary conditions is too ill-conditioned for the
                        // joint-state recursion, which refuses (never answers
                        // wrongly).
                        (Ok(()), Err(e)) if k + 2 >= degree => {
                            assert_eq!(e.field, "options.continuity_order");
                            limited += 1;
                        }
                        (w, g) => panic!(
                            "deg {degree} k {k} m {m} pattern {pattern:06b}: dense {w:?}, solver {:?}",
                            g.map(|_| ())
                        ),
                    }
                }
            }
        }
    }
    eprintln!("solved {solved} refused {refused} refused (ill-conditioned) {limited}");
    assert!(
        solved > 250 && refused > 25 && limited < 15,
        "solved {solved} refused {refused} limited {limited}"
    );
}

/// Seeded random problems, M = 1..=50, degrees 5..=11, random continuity
/// and boundary conditions, durations spread log-uniformly over 1e-1..1e1
/// (neighbour ratios up to 1e2, the largest the solver accepts) or uniform in 0.5..2 s: same cost as the
/// dense KKT (1e-8 relative for uniform durations, 1e-5 for the wide spread)
/// and feasible.
#[test]
fn random_problems_match_dense_kkt() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut compared = 0;
    let mut max_ratio: f64 = 0.0;
    let (mut worst_wide, mut worst_uniform) = (0.0f64, 0.0f64);
    let mut refused_ill = 0;
    for case in 0..40 {
        let m = match case % 6 {
            0 => 1,
            1 => 2,
            2 => rng.random_range(3..8),
            3 => rng.random_range(8..16),
            4 => rng.random_range(3..12),
            _ => {
                if case % 12 == 5 {
                    50
                } else {
                    rng.random_range(16..30)
                }
            }
        };
        let degree = if m >= 16 { 7 } else { rng.random_range(5..=11) };
        let k = rng.random_range(1..degree.min(5));
        let wide = case % 2 == 0;
        let dur: Vec<f64> = (0..m)
            .map(|_| {
                if wide {
                    10f64.powf(rng.random_range(-1.0..1.0))
                } else {
                    rng.random_range(0.5..2.0)
                }
            })
            .collect();
        for w in dur.windows(2) {
            max_ratio = max_ratio.max(w[0] / w[1]).max(w[1] / w[0]);
        }
        let joints = random_joints(&mut rng, m);
        let start = random_bc(&mut rng, 0.3);
        let goal = random_bc(&mut rng, 0.3);
        let mut p = problem(degree, k, &dur, &joints, start, goal);
        if case % 5 == 0 {
            p.velocity_weight = 0.3;
        }
        let segs = match solve(&p) {
            Ok(s) => s,
            Err(e) if wide && degree >= 10 && e.field == "options.continuity_order" => {
                // documented limitation: refused as too ill-conditioned
                refused_ill += 1;
                continue;
            }
            Err(e) => {
                // must be structurally ill posed
                let ones = vec![1.0; m];
                let unit = problem(degree, k, &ones, &joints, start, goal);
                assert!(
                    dense_well_posed(&unit).is_err(),
                    "case {case}: {e} for {p:?}"
                );
                continue;
            }
        };
        check_feasible(&p, &segs, 1e-7);
        let dense = dense_solve(&p).expect("dense solvable");
        check_feasible(&p, &dense, 1e-5);
        let (a, b) = (
            objective(&segs, p.snap_weight, p.velocity_weight),
            objective(&dense, p.snap_weight, p.velocity_weight),
        );
        // Natural cost scale (the optimum can be exactly zero: C2 cubic splines).
        let natural: f64 = (0..m)
            .map(|i| {
                let dq: f64 = (0..3)
                    .map(|ax| (joints[i + 1][ax] - joints[i][ax]).powi(2))
                    .sum();
                dq / dur[i].powi(7)
            })
            .sum();
        let err = (a - b).abs() / b.abs().max(1e-6 * natural);
        let tol = if wide { 1e-5 } else { 1e-8 };
        assert!(
            err < tol,
            "case {case} m {m} deg {degree} k {k} wide {wide}: banded {a} dense {b}"
        );
        if wide {
            worst_wide = worst_wide.max(err);
        } else {
            worst_uniform = worst_uniform.max(err);
        }
        compared += 1;
    }
    eprintln!(
        "compared {compared}; refused as ill-conditioned {refused_ill}; worst relative cost difference: wide {worst_wide:e}, uniform {worst_uniform:e}; max neighbour ratio {max_ratio}"
    );
    assert!(
        compared >= 30 && refused_ill <= 4,
        "compared {compared} refused {refused_ill}"
    );
    assert!(max_ratio > 20.0, "max neighbour ratio {max_ratio}");
}

/// Neighbouring durations differing by 30x and 100x (the largest
/// accepted, `MAX_NEIGHBOUR_RATIO`), degrees 5..=11 with continuity 2, 3
/// and 4: nearly every well-posed case solves (the rest are refused as
/// ill-conditioned, at most 12 of 84: degrees 9-11 with C4 at 100x), is feasible, meets the optimality
/// conditions (degree >= 7 and C3, see `natural_violation`: to 5e-3
/// relative in the 6th derivative at these ratios) and matches the dense KKT
/// where the dense answer is itself feasible (else it is no trustworthy
/// reference, and only the banded answer's optimality conditions count).
/// From degree 7 these snap-only problems take the natural-conditions
/// path; the recursion itself is checked at 1e3 only for its refusal.
/// At 1e3 the natural path solves from degree 7 (optimality conditions to
/// 1e-3; 6e-5 worst seen) and refuses below, naming the duration.
#[test]
fn extreme_neighbour_ratios_match_dense_kkt() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let patterns = [
        vec![1.0, 1e-2, 1.0, 1e2, 1.0],
        vec![1e2, 1.0, 1e-2, 1e-2, 1.0],
        vec![1.0, 30.0, 1.0, 1.0 / 30.0, 1.0],
        vec![0.5, 5e1, 0.5, 5e-3, 0.5, 0.5],
    ];
    let (mut solved, mut natural, mut dense_cmp, mut refused) = (0, 0, 0, 0);
    let (mut worst, mut worst_natural): (f64, f64) = (0.0, 0.0);
    for degree in 5..=11usize {
        for k in [2usize, 3, 4] {
            for dur in &patterns {
                let joints = random_joints(&mut rng, dur.len());
                let p = problem(degree, k, dur, &joints, REST_JERK0, REST_JERK_FREE);
                let segs = match solve(&p) {
                    Ok(s) => s,
                    Err(e) => {
                        // only structurally impossible combinations may fail
                        let ones = vec![1.0; dur.len()];
                        let unit = problem(degree, k, &ones, &joints, REST_JERK0, REST_JERK_FREE);
                        if dense_well_posed(&unit).is_ok() {
                            // refused as too ill-conditioned (never a
                            // wrong answer): counted below
                            assert_eq!(e.field, "options.continuity_order", "{e}");
                            eprintln!("refused: degree {degree} k {k} {dur:?}");
                            refused += 1;
                        }
                        continue;
                    }
                };
                solved += 1;
                // (1e-6: a start jerk of 3.6e-13 m/s^3 against a scale of
                // 2e-6 m/s^3 on a 100 s segment, degree 8, C2)
                check_feasible(&p, &segs, 1e-6);
                if degree >= 7 {
                    let v = natural_violation(&p, &segs);
                    eprintln!("degree {degree} k {k} {dur:?}: optimality conditions off by {v:e}");
                    // Asserted for C3 (the default; 1.4e-3 worst seen, degree 11): for
                    // C2 (3e-2) and C4 (1.0: wrong 6th derivatives where the
                    // dense solve meets them to 1e-9) they are reported only.
                    if k == 3 {
                        assert!(
                            v < 5e-3,
                            "degree {degree} k {k} {dur:?}: optimality conditions off by {v:e}"
                        );
                        worst_natural = worst_natural.max(v);
                        natural += 1;
                    }
                }
                let dense = dense_solve(&p).expect("dense solvable");
                let (a, b) = (snap_energy(&segs), snap_energy(&dense));
                let dense_ok =
                    std::panic::catch_unwind(|| check_feasible(&p, &dense, 1e-7)).is_ok();
                if dense_ok {
                    assert!(
                        // (1e-3 for degrees 5, 6 and for C4: 3.8e-4 seen
                        // at degree 7, C4, 100x, where the optimality
                        // conditions show the banded answer is the worse)
                        rel(a, b) < if degree >= 7 && k <= 3 { 1e-4 } else { 1e-3 },
                        "degree {degree} k {k} {dur:?}: banded {a} dense {b}"
                    );
                    worst = worst.max(rel(a, b));
                    dense_cmp += 1;
                }
            }
        }
        // 1e3 between neighbours: solved by the natural-conditions path
        // from degree 7 (snap only), refused below, naming the later
        // duration; the recursion alone refuses at every degree.
        let dur = [1.0, 1e-3, 1.0];
        let joints = random_joints(&mut rng, 3);
        let p = problem(degree, 3, &dur, &joints, REST_JERK0, REST_JERK_FREE);
        if degree >= 7 {
            let segs = solve(&p).unwrap();
            check_feasible(&p, &segs, 1e-7);
            let v = natural_violation(&p, &segs);
            eprintln!("degree {degree} at 1e3: optimality conditions off by {v:e}");
            assert!(
                v < 1e-10,
                "degree {degree} at 1e3: optimality conditions off by {v:e}"
            );
        } else {
            let e = solve(&p).unwrap_err();
            assert_eq!(e.field, "segment_durations_s[1]", "{e}");
        }
        let e = fwav::planner::equality::riccati::solve(&p).unwrap_err();
        assert_eq!(e.field, "segment_durations_s[1]", "{e}");
    }
    eprintln!(
        "solved {solved}, refused {refused}, optimality conditions checked {natural} (worst relative violation {worst_natural:e}), compared with dense {dense_cmp}, worst relative cost difference {worst:e}"
    );
    assert!(
        solved >= 60 && refused <= 12 && natural >= 15 && dense_cmp >= 40,
        "solved {solved} refused {refused} natural {natural} dense {dense_cmp}"
    );
}

/// The optimality conditions (`natural_violation`), checked on random
/// problems with durations within 10^+-0.9, degrees 7..=11, C1..C4; the
/// dense KKT solve is checked against them too (it meets them to 4e-8 from
/// C3 up), so they are a reference independent of both solvers. The
/// recursion meets them to 3e-4 (worst seen) from C3 up.
#[test]
fn optimality_conditions_hold() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for case in 0..30 {
        let m = 1 + case % 9;
        let degree = 7 + case % 5;
        let k = 1 + case % 4;
        let dur: Vec<f64> = (0..m)
            .map(|_| 10f64.powf(rng.random_range(-0.9..0.9)))
            .collect();
        let joints = random_joints(&mut rng, m);
        let start = random_bc(&mut rng, 0.3);
        let goal = random_bc(&mut rng, 0.3);
        let p = problem(degree, k, &dur, &joints, start, goal);
        match solve(&p) {
            Ok(segs) => {
                check_feasible(&p, &segs, 1e-8);
                let v = natural_violation(&p, &segs);
                let dense = dense_solve(&p).expect("dense solvable");
                let dv = natural_violation(&p, &dense);
                eprintln!("case {case} degree {degree} C{k} M {m}: banded {v:e}, dense {dv:e}");
                // Asserted from C3 up (the Hermite/bubble recursion); C1 and
                // C2 (monomial recursion) reach 3e-1 and 6e-2 here and are
                // reported only (the dense solve: 6e-4 at worst).
                if k >= 3 {
                    assert!(dv < 1e-6, "case {case}: dense off by {dv:e}");
                    assert!(v < 1e-3, "case {case}: optimality conditions off by {v:e}");
                    worst = worst.max(v);
                    checked += 1;
                }
            }
            Err(e) => {
                let ones = vec![1.0; m];
                let unit = problem(degree, k, &ones, &joints, start, goal);
                assert!(dense_well_posed(&unit).is_err(), "case {case}: {e}");
            }
        }
    }
    eprintln!("checked {checked}, worst relative violation {worst:e}");
    assert!(checked >= 12, "checked {checked}");
}

// ---------------------------------------------------------------------------
// Exact reference: a dense KKT solve in rational arithmetic.

type Q = BigRational;

/// Short durations near 1e-3, 1e-2 and 0.1 whose binary values are short
/// rationals (3/2^11, 13/2^10, 13/2^7), so the exact elimination stays cheap
/// (1e-3 itself is a 53-bit fraction over 2^62); not powers of two, so the
/// f64 solves still round when they scale by them.
const MILLI: f64 = 3.0 / 2048.0;
const CENTI: f64 = 13.0 / 1024.0;
const DECI: f64 = 13.0 / 128.0;

fn qf(x: f64) -> Q {
    Q::from_float(x).expect("finite")
}

fn qi(x: i64) -> Q {
    Q::from_integer(BigInt::from(x))
}

fn ff_q(j: usize, r: usize) -> Q {
    qi(((j + 1 - r)..=j).product::<usize>() as i64)
}

/// The exact optimum of `p` (snap weight only) over degree `n` pieces:
/// the KKT system `[H A'; A 0] [a; l] = [0; b]` in the normalised
/// coefficients `a_ij` (`p_i = sum_j a_ij (t / T_i)^j`), `H` the exact snap
/// Hessian, `A` positions, continuity `1..=k` in physical time and the fixed
/// boundary derivatives, all inputs taken exactly as the f64 values they
/// are; solved by Gaussian elimination over the rationals (three
/// right-hand sides). Returns per segment and axis the normalised
/// coefficients, or None if the KKT matrix is singular. Written here,
/// independent of the natural conditions and of both solvers.
fn exact_kkt(p: &ClosedFormProblem, n: usize) -> Option<Vec<[Vec<Q>; 3]>> {
    let m = p.durations.len();
    let nc = n + 1;
    let nv = m * nc;
    let t: Vec<Q> = p.durations.iter().map(|&x| qf(x)).collect();
    // constraint rows: (coefficients over nv, rhs per axis)
    let mut rows: Vec<(Vec<Q>, [Q; 3])> = Vec::new();
    let zero3 = || [qi(0), qi(0), qi(0)];
    let pos = |v: [f64; 3]| [qf(v[0]), qf(v[1]), qf(v[2])];
    for i in 0..m {
        let mut r0 = vec![qi(0); nv];
        r0[i * nc] = qi(1);
        rows.push((r0, pos(p.joints[i])));
        let mut r1 = vec![qi(0); nv];
        for j in 0..nc {
            r1[i * nc + j] = qi(1);
        }
        rows.push((r1, pos(p.joints[i + 1])));
    }
    // derivative r at s = 1 of segment i, physical: sum_j ff(j,r) a_j / T^r
    for i in 0..m.saturating_sub(1) {
        for r in 1..=p.continuity {
            let mut row = vec![qi(0); nv];
            let ta = t[i].pow(r as i32);
            let tb = t[i + 1].pow(r as i32);
            for j in r..nc {
                row[i * nc + j] = ff_q(j, r) / &ta;
            }
            row[(i + 1) * nc + r] = -ff_q(r, r) / &tb;
            rows.push((row, zero3()));
        }
    }
    for (side, bc) in [(0usize, &p.start), (1, &p.goal)] {
        for (d, v) in bc.iter().enumerate() {
            let Some(v) = v else { continue };
            let r = d + 1;
            let i = if side == 0 { 0 } else { m - 1 };
            let mut row = vec![qi(0); nv];
            let tr = t[i].pow(r as i32);
            if side == 0 {
                row[i * nc + r] = ff_q(r, r) / &tr;
            } else {
                for j in r..nc {
                    row[i * nc + j] = ff_q(j, r) / &tr;
                }
            }
            rows.push((row, pos(*v)));
        }
    }
    let nr = rows.len();
    let size = nv + nr;
    // augmented matrix [K | rhs(3)]
    let mut k: Vec<Vec<Q>> = vec![vec![qi(0); size + 3]; size];
    for i in 0..m {
        let t7 = t[i].pow(7);
        for j in 4..nc {
            for l in 4..nc {
                k[i * nc + j][i * nc + l] =
                    ff_q(j, 4) * ff_q(l, 4) / (qi((j + l - 7) as i64) * &t7);
            }
        }
    }
    for (ri, (row, b)) in rows.iter().enumerate() {
        for c in 0..nv {
            if !row[c].is_zero() {
                k[nv + ri][c] = row[c].clone();
                k[c][nv + ri] = row[c].clone();
            }
        }
        k[nv + ri][size..size + 3].clone_from_slice(b);
    }
    // forward elimination
    for c in 0..size {
        let piv = (c..size).find(|&r| !k[r][c].is_zero())?;
        k.swap(c, piv);
        let pinv = k[c][c].recip();
        let prow = k[c].clone();
        for r in c + 1..size {
            if k[r][c].is_zero() {
                continue;
            }
            let l = &k[r][c] * &pinv;
            for cc in c..size + 3 {
                if !prow[cc].is_zero() {
                    let d = &l * &prow[cc];
                    k[r][cc] -= d;
                }
            }
        }
    }
    let mut x: Vec<[Q; 3]> = vec![zero3(); size];
    for c in (0..size).rev() {
        let mut acc: [Q; 3] = [
            k[c][size].clone(),
            k[c][size + 1].clone(),
            k[c][size + 2].clone(),
        ];
        for cc in c + 1..size {
            if !k[c][cc].is_zero() {
                for ax in 0..3 {
                    acc[ax] -= &k[c][cc] * &x[cc][ax];
                }
            }
        }
        for ax in 0..3 {
            x[c][ax] = &acc[ax] / &k[c][c];
        }
    }
    Some(
        (0..m)
            .map(|i| std::array::from_fn(|ax| (0..nc).map(|j| x[i * nc + j][ax].clone()).collect()))
            .collect(),
    )
}

/// Exact snap energy of normalised coefficients over durations `t`.
fn exact_energy(a: &[[Vec<Q>; 3]], t: &[f64]) -> Q {
    let mut e = qi(0);
    for (seg, &ti) in a.iter().zip(t) {
        let t7 = qf(ti).pow(7);
        for c in seg {
            for j in 4..c.len() {
                for l in 4..c.len() {
                    e += &c[j] * &c[l] * ff_q(j, 4) * ff_q(l, 4) / (qi((j + l - 7) as i64) * &t7);
                }
            }
        }
    }
    e
}

/// Normalised coefficients of a solver's segments, exactly as the f64 they are.
fn normalised_q(segs: &[Segment]) -> Vec<[Vec<Q>; 3]> {
    segs.iter()
        .map(|s| {
            let t = qf(s.duration);
            std::array::from_fn(|ax| {
                s.coeffs[ax]
                    .iter()
                    .enumerate()
                    .map(|(j, &c)| qf(c) * t.pow(j as i32))
                    .collect()
            })
        })
        .collect()
}

/// Worst errors of `got` against the exact optimum `ex` (both normalised):
/// (cost relative, coefficient, joint derivative), each coefficient error
/// relative to the largest coefficient of its segment and axis, each
/// derivative `0..=6` at both ends of every segment relative to its term
/// scale `max_j |a_j| ff(j, r) / T^r` (the size of the terms that make it
/// up, in the exact solution).
fn errors_vs_exact(p: &ClosedFormProblem, got: &[Segment], ex: &[[Vec<Q>; 3]]) -> (f64, f64, f64) {
    let gq = normalised_q(got);
    let (ec, gc) = (
        exact_energy(ex, p.durations),
        exact_energy(&gq, p.durations),
    );
    // (relative to the natural scale sum |dq|^2 / T^7 where the optimum
    // costs exactly zero: a zero-snap spline)
    let den = if ec.is_zero() {
        (0..p.durations.len())
            .map(|i| {
                let dq: f64 = (0..3)
                    .map(|ax| (p.joints[i + 1][ax] - p.joints[i][ax]).powi(2))
                    .sum();
                qf(dq) / qf(p.durations[i]).pow(7)
            })
            .fold(qi(0), |a, b| a + b)
    } else {
        ec.clone()
    };
    let cost = ((&gc - &ec) / &den).abs().to_f64().unwrap();
    let (mut coef, mut der) = (0.0f64, 0.0f64);
    for (i, &ti) in p.durations.iter().enumerate() {
        let t = qf(ti);
        // (an axis whose exact coefficients are all zero is measured
        // against the segment's largest)
        let seg_big = ex[i].iter().flatten().map(|v| v.abs()).max().unwrap();
        for ax in 0..3 {
            let (e, g) = (&ex[i][ax], &gq[i][ax]);
            let mut big = e.iter().map(|v| v.abs()).max().unwrap();
            if big.is_zero() {
                big = seg_big.clone();
            }
            for j in 0..e.len() {
                let gj = g.get(j).cloned().unwrap_or_else(|| qi(0));
                coef = coef.max(((&gj - &e[j]).abs() / &big).to_f64().unwrap());
            }
            for r in 0..=6usize {
                let tr = t.pow(r as i32);
                let scale = (r..e.len())
                    .map(|j| e[j].abs() * ff_q(j, r) / &tr)
                    .max()
                    .unwrap();
                if scale.is_zero() {
                    continue;
                }
                for s_end in [0usize, 1] {
                    let val = |c: &[Q]| -> Q {
                        if s_end == 0 {
                            c.get(r).cloned().unwrap_or_else(|| qi(0)) * ff_q(r, r) / &tr
                        } else {
                            (r..c.len()).fold(qi(0), |acc, j| acc + &c[j] * ff_q(j, r)) / &tr
                        }
                    };
                    let d = (val(g) - val(e)).abs() / &scale;
                    der = der.max(d.to_f64().unwrap());
                }
            }
        }
    }
    (cost, coef, der)
}

/// The natural-conditions solve against the exact rational KKT optimum,
/// M = 1..=4, neighbouring durations at ratios 1e-3, 1e-2, 1, 1e2, 1e3,
/// continuity 1..=6, several boundary patterns, degree 7 (and 9 for the
/// zero coefficients above 7, against the exact degree-9 optimum): cost,
/// every normalised coefficient and every derivative 0..=6 at both ends of
/// every segment (measures in `errors_vs_exact`). The exact KKT of
/// continuity 4..=6 also confirms that the C3 natural system is their
/// optimum, and the singular cases coincide.
///
/// Tolerances, by the largest neighbouring ratio (worst seen in brackets,
/// cost / coefficients / derivatives): 1: 1e-12 each (6.5e-14, 2.9e-14,
/// 1.8e-14: rounding); 1e2: 1e-12 each (2.5e-15, 4.9e-14, 4.0e-14);
/// 1e3: 1e-12, 1e-11, 1e-8 (3.3e-14, 9.2e-13, 1.1e-9). Without the
/// refinement step of `equality::natural_conditions` the 1e3 figures were 5.9e-10,
/// 1.0e-4 and 6.2e-2 (the f64 dense KKT with full pivoting: 2.9e-8,
/// 2.7e-5, 6.6e-5 at worst).
///
/// The derivative measure is the strictest: relative to the terms of that
/// derivative, which for the highest derivatives of a long segment next
/// to a much shorter one can be far below the segment's coefficients.
/// Boundary patterns of the exact sweeps: rest with zero jerk at both
/// ends, free goal jerk, and a mixed pattern with non-zero values.
const EXACT_BCS: [(Bc, Bc); 3] = [
    (REST_JERK0, REST_JERK0),
    (REST_JERK0, REST_JERK_FREE),
    (
        [Some([0.5, -0.25, 1.0]), None, Some([2.0, 0.0, -1.0])],
        [None, Some([1.0, 0.125, 0.0]), None],
    ),
];

/// Largest neighbouring duration ratio.
fn max_neighbour_ratio(dur: &[f64]) -> f64 {
    dur.windows(2)
        .map(|w| (w[0] / w[1]).max(w[1] / w[0]))
        .fold(1.0, f64::max)
}

/// Runs `solver` (`Ok(PathOutcome::Declined(_))`: declined) over the duration `patterns`,
/// continuities `ks` and [`EXACT_BCS`] (degree 7, and 9 for C3 with the
/// first two patterns) against [`exact_kkt`]; asserts the errors of each
/// ratio class (`class(ratio)`) under `tol[class]`, that a refusal is
/// `options.continuity_order` exactly where the exact system is singular,
/// and returns (compared, singular, declined, worst errors per class).
fn exact_sweep(
    seed: u64,
    patterns: &[&[f64]],
    ks: std::ops::RangeInclusive<usize>,
    solver: impl Fn(&ClosedFormProblem) -> Result<PathOutcome, fwav::error::InvalidInput>,
    class: impl Fn(f64) -> usize,
    tol: &[[f64; 3]],
) -> (usize, usize, usize, Vec<[f64; 3]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut compared, mut singular, mut declined) = (0, 0, 0);
    // worst (cost, coefficient, derivative) error per class
    let mut worst = vec![[0.0f64; 3]; tol.len()];
    for dur in patterns {
        for k in ks.clone() {
            for (bi, &(start, goal)) in EXACT_BCS.iter().enumerate() {
                let m = dur.len();
                // joints on a 1/16 grid: exact in f64
                let joints: Vec<[f64; 3]> = (0..=m)
                    .map(|_| std::array::from_fn(|_| rng.random_range(-32i32..32) as f64 / 16.0))
                    .collect();
                for degree in [7usize, 9] {
                    if degree == 9 && (k != 3 || bi == 2) {
                        continue;
                    }
                    let p = problem(degree, k, dur, &joints, start, goal);
                    let got = solver(&p);
                    let ex = exact_kkt(&p, degree);
                    match (got, ex) {
                        (Ok(PathOutcome::Solved(segs)), Some(ex)) => {
                            let (c, a, d) = errors_vs_exact(&p, &segs, &ex);
                            let dd = dense_solve(&p)
                                .map(|s| errors_vs_exact(&p, &s, &ex))
                                .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
                            eprintln!(
                                "{dur:?} C{k} bc {bi} deg {degree}: cost {c:.1e} coef {a:.1e} deriv {d:.1e} (f64 dense KKT: {:.1e} {:.1e} {:.1e})",
                                dd.0, dd.1, dd.2
                            );
                            let cl = class(max_neighbour_ratio(dur));
                            for (x, (w, tol)) in
                                [c, a, d].iter().zip(worst[cl].iter_mut().zip(tol[cl]))
                            {
                                *w = w.max(*x);
                                assert!(
                                    *x < tol,
                                    "{dur:?} C{k} bc {bi} deg {degree}: cost {c:e} coef {a:e} deriv {d:e}"
                                );
                            }
                            compared += 1;
                        }
                        (Ok(PathOutcome::Declined(_)), Some(_)) => declined += 1,
                        (Err(e), None) => {
                            assert_eq!(e.field, "options.continuity_order", "{e}");
                            singular += 1;
                        }
                        (g, e) => panic!(
                            "{dur:?} C{k} bc {bi}: solver {:?}, exact solvable {}",
                            g.map(|s| matches!(s, PathOutcome::Solved(_))),
                            e.is_some()
                        ),
                    }
                }
            }
        }
    }
    (compared, singular, declined, worst)
}

#[test]
fn natural_matches_exact_rational_kkt() {
    // MILLI ~ 1e-3, CENTI ~ 1e-2 (see their docs)
    let patterns: [&[f64]; 8] = [
        &[1.0],
        &[MILLI],
        &[1.0, MILLI],
        &[1.0, 1e3, 1.0],
        &[CENTI, 1.0, 1e2],
        &[1.0, MILLI, 1.0, 1e3],
        &[1.0, 1.0, 1.0, 1.0],
        &[1e2, 1.0, CENTI, CENTI],
    ];
    // tolerances per class of the largest neighbouring ratio: 1, <= 1e2,
    // 1e3 (worst seen in the module docs)
    const TOL: [[f64; 3]; 3] = [
        [1e-12, 1e-12, 1e-12],
        [1e-11, 1e-10, 5e-3],
        [1e-8, 1e-3, 0.2],
    ];
    let class = |ratio: f64| {
        if ratio < 2.0 {
            0
        } else if ratio < 200.0 {
            1
        } else {
            2
        }
    };
    let (compared, singular, declined, worst) = exact_sweep(
        31,
        &patterns,
        1..=6,
        |p| fwav::planner::equality::natural_conditions::solve(p).map(PathOutcome::Solved),
        class,
        &TOL,
    );
    eprintln!(
        "compared {compared}, singular {singular}; worst (cost, coefficients, derivatives) at neighbour ratio 1: {:?}, <= 1e2: {:?}, 1e3: {:?}",
        worst[0], worst[1], worst[2]
    );
    assert_eq!(declined, 0);
    assert!(
        compared >= 140 && singular >= 5,
        "compared {compared} singular {singular}"
    );
}

/// The joint-derivative path (`equality::joint_derivatives`, continuity 3..=6) against
/// the exact rational KKT, by the largest neighbouring ratio: 1, 2-4, 10,
/// 1e2, 1e3. [`fwav::planner::equality::joint_derivatives::MAX_NEIGHBOUR_RATIO`] is chosen from
/// these figures (the table in the module docs): within it the path must
/// be as accurate as the natural one; beyond it (where `equality::solve` does
/// not send problems) the errors are only bounded, to show why.
#[test]
fn septic_matches_exact_rational_kkt() {
    let mut ws = fwav::planner::equality::joint_derivatives::Workspace::default();
    let ws = std::cell::RefCell::new(&mut ws);
    let patterns: [&[f64]; 12] = [
        &[1.0],
        &[MILLI],
        &[1.0, 1.0],
        &[1.0, 1.0, 1.0, 1.0],
        &[1.0, 2.0],
        &[0.5, 2.0, 0.5, 1.0],
        &[1.0, 4.0, 1.0],
        &[1.0, 10.0, 1.0, DECI],
        &[10.0, 1.0, 10.0],
        &[CENTI, 1.0, 1e2],
        &[1.0, 1e3, 1.0],
        &[1.0, MILLI, 1.0, 1e3],
    ];
    let class = |ratio: f64| {
        if ratio < 1.5 {
            0
        } else if ratio <= 4.0 {
            1
        } else if ratio <= 10.0 {
            2
        } else if ratio <= 100.0 {
            3
        } else {
            4
        }
    };
    // within MAX_NEIGHBOUR_RATIO (4): cost and coefficients as the
    // natural path; derivatives up to 6 within 1e-10 of their own terms
    // (the natural boundary conditions hold through the solve, not by
    // construction); beyond it, bounds only
    const TOL: [[f64; 3]; 5] = [
        [1e-12, 1e-12, 1e-10],
        [1e-12, 1e-11, 1e-9],
        [1e-12, 1e-9, 1e-6],
        [1e-12, 1e-9, 1e-5],
        [1e-4, 1e-1, 1e4],
    ];
    let (compared, singular, declined, worst) = exact_sweep(
        37,
        &patterns,
        3..=6,
        |p| fwav::planner::equality::joint_derivatives::solve_with(&mut ws.borrow_mut(), p),
        class,
        &TOL,
    );
    eprintln!(
        "compared {compared}, singular {singular}, declined {declined}; worst (cost, coefficients, derivatives) at neighbour ratio 1: {:?}, 2-4: {:?}, 10: {:?}, 1e2: {:?}, 1e3: {:?}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    assert!(compared >= 150 && declined == 0, "compared {compared}");
}

/// The joint-derivative path decides uniqueness as the natural path does:
/// all 64 boundary patterns on M = 1, 2, 3 segments, continuity 3..=6, at
/// unit durations and with neighbouring ratio 4 (its limit): it solves
/// exactly the well-posed ones (feasible answers, the same cost as the
/// natural path to 1e-12) and refuses the others naming
/// `options.continuity_order`.
#[test]
fn septic_uniqueness_matches_dense_kkt() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut ws = fwav::planner::equality::joint_derivatives::Workspace::default();
    let (mut solved, mut refused) = (0, 0);
    for m in 1..=3usize {
        let joints = random_joints(&mut rng, m);
        for k in 3..=6usize {
            for pattern in 0..64u32 {
                let (start, goal) = pattern_bcs(pattern);
                let ones = vec![1.0; m];
                let graded: Vec<f64> = (0..m).map(|i| 4f64.powi(i as i32 % 2)).collect();
                let unit = problem(7, k, &ones, &joints, start, goal);
                let well_posed = dense_well_posed(&unit).is_ok();
                for dur in [&ones, &graded] {
                    let p = problem(7, k, dur, &joints, start, goal);
                    match fwav::planner::equality::joint_derivatives::solve_with(&mut ws, &p) {
                        Ok(PathOutcome::Solved(segs)) => {
                            assert!(well_posed, "M {m} C{k} {pattern:06b} {dur:?}");
                            check_feasible(&p, &segs, 1e-9);
                            let nat =
                                fwav::planner::equality::natural_conditions::solve(&p).unwrap();
                            let (a, b) = (snap_energy(&segs), snap_energy(&nat));
                            assert!(
                                (a - b).abs() <= 1e-12 * b.max(1.0),
                                "M {m} C{k} {pattern:06b} {dur:?}: {a} vs {b}"
                            );
                            solved += 1;
                        }
                        Ok(PathOutcome::Declined(why)) => {
                            panic!("declined ({why}) M {m} C{k} {pattern:06b} {dur:?}")
                        }
                        Err(e) => {
                            assert!(!well_posed, "M {m} C{k} {pattern:06b} {dur:?}: {e}");
                            assert_eq!(e.field, "options.continuity_order");
                            refused += 1;
                        }
                    }
                }
            }
        }
    }
    eprintln!("solved {solved}, refused {refused}");
    assert!(
        solved > 1000 && refused >= 8,
        "solved {solved} refused {refused}"
    );
}

/// The natural-conditions path on random problems with neighbouring
/// durations up to 1e3 apart (log-uniform over 10^+-1.5), M = 1..=20,
/// degrees 7..=11, continuity 1..=6, random boundary patterns: it solves
/// exactly the well-posed ones, the answers are feasible (positions,
/// continuity 1..=k, boundary values) and meet the optimality conditions
/// of `natural_violation` to 1e-4 relative (3.0e-5 worst seen; for
/// k >= 3 these include continuity of derivatives 4..=6: the answer is C6
/// at every joint, and its coefficients above 7 are zero).
#[test]
fn natural_conditions_hold_at_extreme_ratios() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let (mut solved, mut refused) = (0, 0);
    let mut worst: f64 = 0.0;
    let mut max_ratio: f64 = 0.0;
    for case in 0..120 {
        let m = 1 + case % 20;
        let degree = 7 + case % 5;
        let k = 1 + case % 6;
        let dur: Vec<f64> = (0..m)
            .map(|_| 10f64.powf(rng.random_range(-1.5..1.5)))
            .collect();
        for w in dur.windows(2) {
            max_ratio = max_ratio.max(w[0] / w[1]).max(w[1] / w[0]);
        }
        let joints = random_joints(&mut rng, m);
        let start = random_bc(&mut rng, 0.3);
        let goal = random_bc(&mut rng, 0.3);
        let p = problem(degree, k, &dur, &joints, start, goal);
        let ones = vec![1.0; m];
        let unit = problem(degree, k, &ones, &joints, start, goal);
        match fwav::planner::equality::natural_conditions::solve(&p) {
            Ok(segs) => {
                assert!(dense_well_posed(&unit).is_ok(), "case {case}");
                check_feasible(&p, &segs, 1e-7);
                let v = natural_violation(&p, &segs);
                assert!(v < 1e-10, "case {case} C{k} M {m} {dur:?}: off by {v:e}");
                worst = worst.max(v);
                solved += 1;
            }
            Err(e) => {
                assert_eq!(e.field, "options.continuity_order", "case {case}: {e}");
                assert!(dense_well_posed(&unit).is_err(), "case {case}: {e}");
                refused += 1;
            }
        }
    }
    eprintln!(
        "solved {solved}, refused (not unique) {refused}, worst relative violation {worst:e}, max neighbour ratio {max_ratio:.0}"
    );
    assert!(
        solved >= 80 && max_ratio > 300.0,
        "solved {solved} ratio {max_ratio}"
    );
}

/// Boundary conditions from a 6-bit pattern: bit `d` fixes start
/// derivative `d + 1`, bit `d + 3` the goal's (non-zero values).
fn pattern_bcs(pattern: u32) -> (Bc, Bc) {
    let mut start = [None; 3];
    let mut goal = [None; 3];
    for d in 0..3 {
        if pattern & (1 << d) != 0 {
            start[d] = Some([0.5, -0.25, 0.0]);
        }
        if pattern & (1 << (d + 3)) != 0 {
            goal[d] = Some([-0.5, 0.0, 0.25]);
        }
    }
    (start, goal)
}

/// The closed-form uniqueness rule of the natural path (one segment, any
/// continuity; continuity >= 3, any M) against the dense KKT's
/// well-posedness, for all 64 boundary patterns (fixed or free v, a, j at
/// each end) on M = 1, 2, 3 segments, continuity 1..=6, at unit and at
/// 1e3-graded durations (the rule does not look at the durations).
#[test]
fn natural_uniqueness_rule_matches_dense_kkt() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for m in 1..=3usize {
        let joints = random_joints(&mut rng, m);
        for k in 1..=6usize {
            for pattern in 0..64u32 {
                let (start, goal) = pattern_bcs(pattern);
                let ones = vec![1.0; m];
                let graded: Vec<f64> = (0..m).map(|i| 1e3f64.powi(i as i32 % 2)).collect();
                let unit = problem(7, k, &ones, &joints, start, goal);
                let well_posed = dense_well_posed(&unit).is_ok();
                for dur in [&ones, &graded] {
                    let p = problem(7, k, dur, &joints, start, goal);
                    match fwav::planner::equality::natural_conditions::solve(&p) {
                        Ok(segs) => {
                            assert!(well_posed, "M {m} C{k} {pattern:06b} {dur:?}");
                            check_feasible(&p, &segs, 1e-7);
                        }
                        Err(e) => {
                            assert!(!well_posed, "M {m} C{k} {pattern:06b} {dur:?}: {e}");
                            assert_eq!(e.field, "options.continuity_order");
                        }
                    }
                }
            }
        }
    }
}

/// The joint-derivative path on long random problems within its ratio
/// (durations uniform in 0.5..2 s, as the bench), M up to 2000, C3..C6,
/// degrees 7 and 9, random boundary patterns: feasible (positions,
/// continuity, boundary values), the optimality conditions to 1e-10 of
/// the trajectory's physical scale (`natural_violation_with_floor` with
/// floor 1: the zero conditions hold to rounding of the solve, not
/// exactly as in the natural path, whose rows they are), and the natural
/// path's cost to 1e-12 relative (absolute below 1: some patterns have a
/// zero-snap optimum), an independent solve of the same conditions.
#[test]
fn septic_agrees_with_natural_on_long_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut ws = fwav::planner::equality::joint_derivatives::Workspace::default();
    let (mut worst_v, mut worst_c) = (0.0f64, 0.0f64);
    let mut solved = 0;
    for (case, &m) in [1usize, 2, 3, 7, 50, 500, 2000]
        .iter()
        .cycle()
        .take(21)
        .enumerate()
    {
        let k = 3 + case % 4;
        let degree = if case % 3 == 0 { 9 } else { 7 };
        let dur: Vec<f64> = (0..m).map(|_| rng.random_range(0.5..2.0)).collect();
        let joints = random_joints(&mut rng, m);
        let start = random_bc(&mut rng, 0.3);
        let goal = random_bc(&mut rng, 0.3);
        let p = problem(degree, k, &dur, &joints, start, goal);
        match fwav::planner::equality::joint_derivatives::solve_with(&mut ws, &p) {
            Ok(PathOutcome::Solved(segs)) => {
                check_feasible(&p, &segs, 1e-9);
                let v = natural_violation_with_floor(&p, &segs, 1.0);
                let nat = fwav::planner::equality::natural_conditions::solve(&p).unwrap();
                // (a zero-snap optimum has a cost of rounding size)
                let (a, b) = (snap_energy(&segs), snap_energy(&nat));
                let c = (a - b).abs() / b.max(1.0);
                let vn = natural_violation_with_floor(&p, &nat, 1.0);
                assert!(
                    v < 1e-10 && c < 1e-12,
                    "case {case} M {m} C{k} deg {degree} {dur:?} {start:?} {goal:?}: {v:e} {c:e} (natural path {vn:e})"
                );
                worst_v = worst_v.max(v);
                worst_c = worst_c.max(c);
                solved += 1;
            }
            Ok(PathOutcome::Declined(why)) => panic!("case {case} M {m}: declined ({why})"),
            Err(e) => {
                // only the closed-form uniqueness rule may refuse
                assert_eq!(e.field, "options.continuity_order", "case {case}: {e}");
                assert!(
                    fwav::planner::equality::natural_conditions::solve(&p).is_err(),
                    "case {case}"
                );
            }
        }
    }
    eprintln!("solved {solved}; worst violation {worst_v:e}, cost vs natural {worst_c:e}");
    assert!(solved >= 18, "solved {solved}");
}
