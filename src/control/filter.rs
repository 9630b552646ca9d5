//! Second-order command filters with true derivatives (section IV-D).
//!
//! The filter is the continuous system `y'' = wn^2 (u - y) - 2 zeta wn y'`
//! with state `(y, y')`; it is advanced by its exact zero-order-hold
//! discretisation (matrix exponential in closed form for under-, critically
//! and over-damped cases), so it is stable for any step and its derivative
//! output `y'` is the exact time derivative of its output `y` (not a per-step
//! increment, which is what the flown code used; ERRATA).

use nalgebra::Vector3;

/// Exact ZOH transition of the filter over `dt`: returns `Phi` as
/// `[[p00, p01], [p10, p11]]` acting on `(y - u, y')`.
#[inline]
fn transition(wn: f64, zeta: f64, dt: f64) -> [[f64; 2]; 2] {
    // A = [[0, 1], [-wn^2, -2 zeta wn]], eigenvalues s = -zeta wn +- ...
    // e^{A t} = e^{sig t} [ C I + S (A - sig I) ], sig = -zeta wn.
    let sig = -zeta * wn;
    let disc = zeta * zeta - 1.0;
    let (c, s) = if disc.abs() < 1e-9 {
        (1.0, dt)
    } else if disc < 0.0 {
        let wd = wn * (-disc).sqrt();
        ((wd * dt).cos(), (wd * dt).sin() / wd)
    } else {
        let b = wn * disc.sqrt();
        ((b * dt).cosh(), (b * dt).sinh() / b)
    };
    let e = (sig * dt).exp();
    // A - sig I = [[-sig, 1], [-wn^2, -2 zeta wn - sig]] = [[zeta wn, 1], [-wn^2, -zeta wn]]
    let zw = zeta * wn;
    [
        [e * (c + s * zw), e * s],
        [e * (-s * wn * wn), e * (c - s * zw)],
    ]
}

/// A scalar second-order low-pass command filter with derivative output.
///
/// ```
/// use fwav::control::SecondOrderFilter;
/// let mut f = SecondOrderFilter::new(2.0 * std::f64::consts::PI * 8.0, 0.8);
/// f.reset(0.0, 0.0);
/// for _ in 0..500 { f.update(1.0, 0.002); }
/// assert!((f.value() - 1.0).abs() < 1e-6 && f.rate().abs() < 1e-4);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrderFilter {
    wn: f64,
    zeta: f64,
    y: f64,
    dy: f64,
    cached_dt: f64,
    phi: [[f64; 2]; 2],
}

impl SecondOrderFilter {
    /// A filter of natural frequency `wn` (rad/s, > 0) and damping `zeta`
    /// (> 0), at rest at zero.
    pub fn new(wn: f64, zeta: f64) -> Self {
        Self {
            wn,
            zeta,
            y: 0.0,
            dy: 0.0,
            cached_dt: f64::NAN,
            phi: [[1.0, 0.0], [0.0, 1.0]],
        }
    }

    /// Sets the state: output `value` and derivative `rate` (per second).
    #[inline]
    pub fn reset(&mut self, value: f64, rate: f64) {
        self.y = value;
        self.dy = rate;
    }

    /// Advances by `dt` seconds with the input held at `input` over the
    /// step; returns the new output. `dt <= 0` (or non-finite) leaves the
    /// state unchanged.
    #[inline]
    pub fn update(&mut self, input: f64, dt: f64) -> f64 {
        if !(dt > 0.0 && dt.is_finite()) {
            return self.y;
        }
        if dt != self.cached_dt {
            self.phi = transition(self.wn, self.zeta, dt);
            self.cached_dt = dt;
        }
        let e = self.y - input;
        let p = &self.phi;
        let e1 = p[0][0] * e + p[0][1] * self.dy;
        let d1 = p[1][0] * e + p[1][1] * self.dy;
        self.y = input + e1;
        self.dy = d1;
        self.y
    }

    /// Filtered value.
    #[inline]
    pub fn value(&self) -> f64 {
        self.y
    }

    /// Exact time derivative of [`Self::value`], per second.
    #[inline]
    pub fn rate(&self) -> f64 {
        self.dy
    }
}

/// Three independent [`SecondOrderFilter`]s for a vector signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VectorFilter {
    axes: [SecondOrderFilter; 3],
}

impl VectorFilter {
    /// Three filters of natural frequency `wn` (rad/s) and damping `zeta`.
    pub fn new(wn: f64, zeta: f64) -> Self {
        Self {
            axes: [SecondOrderFilter::new(wn, zeta); 3],
        }
    }

    /// Sets value and rate of every axis.
    #[inline]
    pub fn reset(&mut self, value: Vector3<f64>, rate: Vector3<f64>) {
        for i in 0..3 {
            self.axes[i].reset(value[i], rate[i]);
        }
    }

    /// Advances every axis by `dt` with the input held; returns the output.
    #[inline]
    pub fn update(&mut self, input: Vector3<f64>, dt: f64) -> Vector3<f64> {
        Vector3::new(
            self.axes[0].update(input.x, dt),
            self.axes[1].update(input.y, dt),
            self.axes[2].update(input.z, dt),
        )
    }

    /// Filtered value.
    #[inline]
    pub fn value(&self) -> Vector3<f64> {
        Vector3::new(
            self.axes[0].value(),
            self.axes[1].value(),
            self.axes[2].value(),
        )
    }

    /// Exact time derivative of the filtered value.
    #[inline]
    pub fn rate(&self) -> Vector3<f64> {
        Vector3::new(
            self.axes[0].rate(),
            self.axes[1].rate(),
            self.axes[2].rate(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Runs the filter on a smooth input and checks the derivative output
    /// against a central finite difference of the value output.
    fn derivative_matches_fd(zeta: f64) {
        let wn = 2.0 * PI * 8.0;
        let dt = 1e-4;
        let mut f = SecondOrderFilter::new(wn, zeta);
        f.reset(0.0, 0.0);
        let n = 20_000;
        let mut ys = Vec::with_capacity(n);
        let mut ds = Vec::with_capacity(n);
        for k in 0..n {
            let t = k as f64 * dt;
            let u = (3.0 * t).sin() + 0.5 * (11.0 * t).cos() + if t > 0.7 { 1.0 } else { 0.0 };
            f.update(u, dt);
            ys.push(f.value());
            ds.push(f.rate());
        }
        let mut worst: f64 = 0.0;
        for k in 1..n - 1 {
            let fd = (ys[k + 1] - ys[k - 1]) / (2.0 * dt);
            worst = worst.max((fd - ds[k]).abs());
        }
        // The step at t = 0.7 makes y'' jump (bounded by wn^2 * 1), so the
        // central difference has an O(wn^2 dt) error at that sample only.
        assert!(worst < wn * wn * dt, "zeta {zeta}: worst {worst}");
        // Away from the step the agreement is O(dt^2).
        let mut smooth: f64 = 0.0;
        for k in 1..6000 {
            let fd = (ys[k + 1] - ys[k - 1]) / (2.0 * dt);
            smooth = smooth.max((fd - ds[k]).abs());
        }
        assert!(smooth < 1e-3, "zeta {zeta}: smooth {smooth}");
    }

    #[test]
    fn derivative_is_true_derivative_all_damping_regimes() {
        derivative_matches_fd(0.8);
        derivative_matches_fd(1.0);
        derivative_matches_fd(1.7);
    }

    #[test]
    fn discretisation_is_exact_for_held_input() {
        // One step of 20 ms equals 2000 steps of 10 us with the same held
        // input (exact ZOH), in every damping regime.
        for zeta in [0.3, 0.8, 1.0, 2.5] {
            let mut a = SecondOrderFilter::new(50.0, zeta);
            let mut b = a;
            a.reset(0.3, -4.0);
            b.reset(0.3, -4.0);
            a.update(1.0, 0.02);
            for _ in 0..2000 {
                b.update(1.0, 1e-5);
            }
            assert!((a.value() - b.value()).abs() < 1e-10, "zeta {zeta}");
            assert!((a.rate() - b.rate()).abs() < 1e-8, "zeta {zeta}");
        }
    }

    #[test]
    fn ramp_slope_and_lag() {
        // u = 2 t sampled finely: y' -> 2 and the lag -> 2 * 2 zeta / wn.
        let (wn, zeta, dt) = (50.0, 0.8, 1e-4);
        let mut f = SecondOrderFilter::new(wn, zeta);
        let mut t = 0.0;
        for _ in 0..30_000 {
            t += dt;
            f.update(2.0 * (t - dt / 2.0), dt);
        }
        assert!((f.rate() - 2.0).abs() < 1e-4, "rate {}", f.rate());
        let lag = 2.0 * t - f.value();
        assert!((lag - 2.0 * 2.0 * zeta / wn).abs() < 1e-5, "lag {lag}");
    }

    #[test]
    fn non_positive_dt_is_a_no_op_and_reset_sets_state() {
        let mut f = SecondOrderFilter::new(10.0, 0.8);
        f.reset(1.5, -2.0);
        assert_eq!(f.update(7.0, 0.0), 1.5);
        assert_eq!(f.update(7.0, -1.0), 1.5);
        assert_eq!(f.update(7.0, f64::NAN), 1.5);
        assert_eq!(f.rate(), -2.0);
        let mut v = VectorFilter::new(10.0, 0.8);
        v.reset(Vector3::new(1.0, 2.0, 3.0), Vector3::zeros());
        v.update(Vector3::new(1.0, 2.0, 3.0), 0.01);
        assert_eq!(v.value(), Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(v.rate(), Vector3::zeros());
    }
}
