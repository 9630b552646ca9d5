//! Scalar polynomials in ascending-power coefficient form.
//!
//! `c[k]` is the coefficient of `t^k`; time is local to a segment (s) and the
//! unit of `c[k]` is the unit of the value divided by s^k.
//!
//! Evaluation uses a plain multiply-add, not `f64::mul_add`: on baseline
//! x86-64 (no FMA target feature) the latter is a library call and was the
//! largest cost in `Trajectory::eval`.

/// Value of the polynomial `c` at `t` (Horner's scheme). An empty slice is 0.
#[inline]
pub fn eval(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ck| acc * t + ck)
}

/// Value of the `order`-th derivative of `c` at `t`.
#[inline]
pub fn eval_derivative(c: &[f64], order: usize, t: f64) -> f64 {
    let mut acc = 0.0_f64;
    for k in (order..c.len()).rev() {
        acc = acc * t + c[k] * falling_factorial(k, order);
    }
    acc
}

/// Values of the derivatives 0..N of `c` at `t` (`out[k]` = k-th derivative).
///
/// One pass over the coefficients per order; N is small (5 for snap).
#[inline]
pub fn eval_derivatives<const N: usize>(c: &[f64], t: f64) -> [f64; N] {
    let mut out = [0.0; N];
    for (order, o) in out.iter_mut().enumerate() {
        *o = eval_derivative(c, order, t);
    }
    out
}

/// Coefficients of the derivative of `c`.
pub fn derivative(c: &[f64]) -> Vec<f64> {
    c.iter()
        .enumerate()
        .skip(1)
        .map(|(k, &ck)| ck * k as f64)
        .collect()
}

/// Coefficients of the product `a * b`.
pub fn multiply(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &ai) in a.iter().enumerate() {
        for (j, &bj) in b.iter().enumerate() {
            out[i + j] += ai * bj;
        }
    }
    out
}

/// `k! / (k - order)!`, the factor a derivative of order `order` puts on `t^k`.
#[inline]
pub fn falling_factorial(k: usize, order: usize) -> f64 {
    debug_assert!(order <= k);
    ((k - order + 1)..=k).fold(1.0, |acc, i| acc * i as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horner_matches_hand_values() {
        // p(t) = 1 + 2t + 3t^2 at t = 2: 1 + 4 + 12 = 17.
        assert_eq!(eval(&[1.0, 2.0, 3.0], 2.0), 17.0);
        // p'(t) = 2 + 6t -> 14; p''(t) = 6.
        assert_eq!(eval_derivative(&[1.0, 2.0, 3.0], 1, 2.0), 14.0);
        assert_eq!(eval_derivative(&[1.0, 2.0, 3.0], 2, 2.0), 6.0);
        assert_eq!(eval_derivative(&[1.0, 2.0, 3.0], 3, 2.0), 0.0);
        assert_eq!(eval(&[], 3.0), 0.0);
    }

    #[test]
    fn derivative_and_product() {
        assert_eq!(derivative(&[1.0, 2.0, 3.0]), vec![2.0, 6.0]);
        // (1 + t)(1 - t) = 1 - t^2
        assert_eq!(multiply(&[1.0, 1.0], &[1.0, -1.0]), vec![1.0, 0.0, -1.0]);
        assert_eq!(falling_factorial(7, 4), 7.0 * 6.0 * 5.0 * 4.0);
        assert_eq!(falling_factorial(3, 0), 1.0);
    }

    #[test]
    fn eval_derivatives_agrees_with_single_orders() {
        let c = [0.3, -1.0, 0.5, 2.0, -0.25, 0.125, 0.01, -0.002];
        let all: [f64; 5] = eval_derivatives(&c, 1.7);
        for (k, v) in all.iter().enumerate() {
            assert!((v - eval_derivative(&c, k, 1.7)).abs() < 1e-12);
        }
    }
}
