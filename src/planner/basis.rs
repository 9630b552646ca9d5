//! Polynomial bases on the normalised segment time `s = t / T in [0, 1]`.
//!
//! Internally a segment axis is `p(s) = sum_k a_k s^k` with `a_k = c_k T^k`
//! (all `a_k` in metres). Bernstein control points of a restriction to a
//! sub-interval `[s0, s1]` are linear maps of `a`.

use nalgebra::DMatrix;

/// Binomial coefficient as f64.
pub fn binom(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    let k = k.min(n - k);
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// `k! / (k - r)!` (0 when r > k).
pub fn ff(k: usize, r: usize) -> f64 {
    if r > k {
        0.0
    } else {
        ((k - r + 1)..=k).fold(1.0, |acc, i| acc * i as f64)
    }
}

/// Matrix (N x N, N = deg + 1) mapping monomial coefficients on [0, 1] to
/// Bernstein coefficients on [0, 1].
pub fn mono_to_bern(deg: usize) -> DMatrix<f64> {
    let n = deg + 1;
    DMatrix::from_fn(n, n, |i, j| {
        if j <= i {
            binom(i, j) / binom(deg, j)
        } else {
            0.0
        }
    })
}

/// Matrix mapping monomial coefficients on [0, 1] to the monomial
/// coefficients of the restriction `u -> p(s0 + (s1 - s0) u)`.
pub fn restrict(deg: usize, s0: f64, s1: f64) -> DMatrix<f64> {
    let n = deg + 1;
    let h = s1 - s0;
    DMatrix::from_fn(n, n, |k, j| {
        if j >= k {
            binom(j, k) * s0.powi((j - k) as i32) * h.powi(k as i32)
        } else {
            0.0
        }
    })
}

/// Matrix ((deg - r + 1) x (deg + 1)) taking monomial coefficients to those of
/// the r-th derivative in s.
pub fn derivative_matrix(deg: usize, r: usize) -> DMatrix<f64> {
    let rows = deg + 1 - r.min(deg + 1);
    DMatrix::from_fn(rows.max(1), deg + 1, |m, k| {
        if rows > 0 && k == m + r {
            ff(k, r)
        } else {
            0.0
        }
    })
}

/// Bernstein control points (rows) of the r-th s-derivative restricted to
/// `[s0, s1]`, as a matrix applied to the monomial coefficients.
pub fn control_point_matrix(deg: usize, r: usize, s0: f64, s1: f64) -> DMatrix<f64> {
    let d = deg - r;
    mono_to_bern(d) * restrict(d, s0, s1) * derivative_matrix(deg, r)
}

/// Row vector (length deg + 1) giving the r-th s-derivative at `s`.
pub fn derivative_row(deg: usize, r: usize, s: f64) -> Vec<f64> {
    (0..=deg)
        .map(|k| {
            if k < r {
                0.0
            } else {
                ff(k, r) * s.powi((k - r) as i32)
            }
        })
        .collect()
}

/// Gram matrix of the r-th s-derivative on [0, 1]:
/// `H[k][l] = int_0^1 d^r s^k d^r s^l ds`.
pub fn energy_hessian(deg: usize, r: usize) -> DMatrix<f64> {
    let n = deg + 1;
    DMatrix::from_fn(n, n, |k, l| {
        if k < r || l < r {
            0.0
        } else {
            ff(k, r) * ff(l, r) / (k + l + 1 - 2 * r) as f64
        }
    })
}

/// Degree up to which [`to_bernstein`] reads binomials from a table.
const BINOM_TABLE_DEG: usize = 63;

/// Pascal's triangle, rows `0..=BINOM_TABLE_DEG`, row `i` at offset
/// `i (i + 1) / 2` (exact integers in f64 up to row 56, rounded beyond).
fn binom_table() -> &'static [f64] {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = Vec::with_capacity((BINOM_TABLE_DEG + 1) * (BINOM_TABLE_DEG + 2) / 2);
        for i in 0..=BINOM_TABLE_DEG {
            let o = i * (i + 1) / 2;
            for j in 0..=i {
                let v = if j == 0 || j == i {
                    1.0
                } else {
                    let p = o - i; // row i - 1
                    t[p + j - 1] + t[p + j]
                };
                t.push(v);
            }
        }
        t
    })
}

/// Bernstein coefficients on [0, 1] of a monomial polynomial on [0, 1]:
/// `b_i = sum_{j <= i} C(i, j) / C(deg, j) c_j`, in O(deg^2), the
/// binomials from Pascal's rule (a table up to degree 63, built once; the
/// certificate's heading-rate polynomials reach degree ~4n).
pub fn to_bernstein(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    if n == 0 {
        return Vec::new();
    }
    let deg = n - 1;
    if deg <= BINOM_TABLE_DEG {
        let t = binom_table();
        let row = |i: usize| &t[i * (i + 1) / 2..i * (i + 1) / 2 + i + 1];
        let d: Vec<f64> = c.iter().zip(row(deg)).map(|(cj, bj)| cj / bj).collect();
        return (0..n)
            .map(|i| row(i).iter().zip(&d).map(|(b, dj)| b * dj).sum::<f64>())
            .collect();
    }
    // Beyond the table: Pascal row `deg` first, for d_j = c_j / C(deg, j),
    // then rows 0..=deg again, b_i = sum_j C(i, j) d_j.
    let mut row = vec![0.0; n];
    row[0] = 1.0;
    for i in 1..n {
        for j in (1..=i).rev() {
            row[j] += row[j - 1];
        }
    }
    let d: Vec<f64> = c.iter().zip(&row).map(|(cj, bj)| cj / bj).collect();
    row.iter_mut().for_each(|v| *v = 0.0);
    row[0] = 1.0;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        if i > 0 {
            for j in (1..=i).rev() {
                row[j] += row[j - 1];
            }
        }
        out.push((0..=i).map(|j| row[j] * d[j]).sum::<f64>());
    }
    out
}

/// Splits Bernstein coefficients at `u` (de Casteljau): (left, right).
pub fn split_bernstein(b: &[f64], u: f64) -> (Vec<f64>, Vec<f64>) {
    let n = b.len();
    let mut work = b.to_vec();
    let (mut left, mut right) = (vec![0.0; n], vec![0.0; n]);
    split_bernstein_in_place(&mut work, u, &mut left, &mut right);
    (left, right)
}

/// [`split_bernstein`] without allocating: `work` holds the coefficients
/// on entry (and is overwritten); `left` and `right` (each as long as
/// `work`) receive the two halves.
pub fn split_bernstein_in_place(work: &mut [f64], u: f64, left: &mut [f64], right: &mut [f64]) {
    let n = work.len();
    for r in 0..n {
        left[r] = work[0];
        right[n - 1 - r] = work[n - 1 - r];
        for i in 0..(n - 1 - r) {
            work[i] = (1.0 - u) * work[i] + u * work[i + 1];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::poly;

    #[test]
    fn bernstein_of_restriction_matches_endpoints_and_hull() {
        let a = [0.3, -1.0, 2.0, 0.5, -0.7, 0.1, 0.2, -0.05];
        let deg = 7;
        let m = control_point_matrix(deg, 0, 0.25, 0.75);
        let cp = m * nalgebra::DVector::from_column_slice(&a);
        assert!((cp[0] - poly::eval(&a, 0.25)).abs() < 1e-12);
        assert!((cp[deg] - poly::eval(&a, 0.75)).abs() < 1e-12);
        let (lo, hi) = cp
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
        for i in 0..=1000 {
            let s = 0.25 + 0.5 * i as f64 / 1000.0;
            let v = poly::eval(&a, s);
            assert!(v >= lo - 1e-12 && v <= hi + 1e-12);
        }
        // derivative control points: first equals derivative at s0
        let m1 = control_point_matrix(deg, 1, 0.25, 0.75);
        let cp1 = m1 * nalgebra::DVector::from_column_slice(&a);
        assert!((cp1[0] - poly::eval_derivative(&a, 1, 0.25)).abs() < 1e-12);
    }

    /// The O(deg^2) conversion against the matrix of the definition, and
    /// the de Casteljau value at both ends and inside, degrees 0..=70 (the
    /// table and the path beyond it).
    #[test]
    fn to_bernstein_matches_the_definition() {
        for deg in 0..=70usize {
            let c: Vec<f64> = (0..=deg)
                .map(|j| ((j * 7919 % 13) as f64 - 6.0) / (1.0 + j as f64))
                .collect();
            let b = to_bernstein(&c);
            let m = mono_to_bern(deg) * nalgebra::DVector::from_column_slice(&c);
            let scale = b.iter().fold(1.0_f64, |s, v| s.max(v.abs()));
            for i in 0..=deg {
                assert!(
                    (b[i] - m[i]).abs() <= 1e-12 * scale,
                    "degree {deg}, coefficient {i}: {} vs {}",
                    b[i],
                    m[i]
                );
            }
            assert!((b[0] - c[0]).abs() <= 1e-14 * scale);
            let at1: f64 = c.iter().sum();
            assert!((b[deg] - at1).abs() <= 1e-12 * scale, "degree {deg}");
            if deg > 0 {
                let (l, _) = split_bernstein(&b, 0.3);
                let v = poly::eval(&c, 0.3);
                assert!((l[deg] - v).abs() <= 1e-12 * scale, "degree {deg}");
            }
        }
    }

    #[test]
    fn split_matches_evaluation() {
        let c = [1.0, -3.0, 0.5, 2.0];
        let b = to_bernstein(&c);
        let (l, r) = split_bernstein(&b, 0.5);
        assert!((l[3] - poly::eval(&c, 0.5)).abs() < 1e-14);
        assert!((r[0] - poly::eval(&c, 0.5)).abs() < 1e-14);
        assert!((r[3] - poly::eval(&c, 1.0)).abs() < 1e-14);
    }
}
