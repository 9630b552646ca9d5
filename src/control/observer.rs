//! Disturbance observer of the outer loop: an estimate of the acceleration
//! the controller's model does not explain (gusts acting through the drag,
//! parameter mismatch, thrust-coefficient error), from the measured
//! velocity.
//!
//! Per inertial axis, with the measured velocity `v_k` at time `t_k` and the
//! model acceleration `a_m` averaged over `[t_{k-1}, t_k]` (trapezoidal:
//! thrust from the estimated flapping frequency along the measured thrust
//! axis `R e3`, gravity, the controller's drag model on the measured
//! velocity), the observer is the discrete second-order estimator
//!
//! ```text
//! v_pred = v_hat + dt (a_m + d_hat)        prediction over the step
//! r      = v_k - v_pred                    innovation, m/s
//! v_hat  = v_pred + l1 r
//! d_hat  = clamp(d_hat + l2 r, +-limit)    m/s^2
//! ```
//!
//! For a constant disturbance `d` the estimation error `(v - v_hat, d - d_hat)`
//! evolves by `[[1 - l1, (1 - l1) dt], [-l2, 1 - l2 dt]]`, whose
//! characteristic polynomial is `z^2 - (2 - l1 - l2 dt) z + (1 - l1)`; the
//! gains `l1 = 1 - p^2`, `l2 = (1 - p)^2 / dt` with `p = exp(-w_o dt)` put
//! both poles at `p`: the exact discretisation of a critically damped
//! continuous observer of bandwidth `w_o` (rad/s), for any step `dt`.
//! Transfer from `d` to `d_hat` is unit at DC (no steady bias).
//!
//! The clamp is the anti-windup: the estimate never exceeds `limit` per axis
//! whatever the innovation (a wrong model or a collision cannot command an
//! unbounded compensation). Allocation-free.

use nalgebra::Vector3;

/// The outer-loop disturbance observer (see the module docs of
/// `control::observer` for the equations and the pole placement).
///
/// ```
/// use fwav::control::DisturbanceObserver;
/// use nalgebra::Vector3;
/// // a constant unmodelled 0.5 m/s^2 along x, observed at 50 Hz
/// let mut o = DisturbanceObserver::new(4.0, 3.0);
/// let (dt, d) = (0.02, Vector3::new(0.5, 0.0, 0.0));
/// let mut v = Vector3::zeros();
/// o.reset(v);
/// for _ in 0..200 {
///     v += d * dt; // model acceleration zero, the disturbance moves the vehicle
///     o.update(&v, &Vector3::zeros(), dt);
/// }
/// assert!((o.estimate() - d).norm() < 1e-6);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceObserver {
    bandwidth_rad_per_s: f64,
    limit_m_per_s2: f64,
    v_hat: Vector3<f64>,
    d_hat: Vector3<f64>,
    initialised: bool,
}

impl DisturbanceObserver {
    /// An observer of bandwidth `bandwidth_rad_per_s` (rad/s, > 0 for a working
    /// observer; 0 keeps the estimate at zero) with the per-axis clamp
    /// `limit_m_per_s2` (m/s^2, >= 0). Starts uninitialised (estimate zero).
    pub fn new(bandwidth_rad_per_s: f64, limit_m_per_s2: f64) -> Self {
        Self {
            bandwidth_rad_per_s,
            limit_m_per_s2,
            v_hat: Vector3::zeros(),
            d_hat: Vector3::zeros(),
            initialised: false,
        }
    }

    /// Restarts the velocity estimate at the measured velocity `v` (m/s,
    /// inertial), keeping the disturbance estimate.
    pub fn reset(&mut self, v: Vector3<f64>) {
        self.v_hat = v;
        self.initialised = true;
    }

    /// Whether [`Self::reset`] has been called.
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// One step: `v` is the velocity measured now (m/s, inertial),
    /// `model_acceleration` the model's acceleration averaged over the last
    /// `dt` seconds (m/s^2, inertial, without the disturbance). Non-finite
    /// or non-positive `dt`, or non-finite inputs, leave the state unchanged.
    pub fn update(&mut self, v: &Vector3<f64>, model_acceleration: &Vector3<f64>, dt: f64) {
        let finite_inputs = v
            .iter()
            .chain(model_acceleration.iter())
            .all(|c| c.is_finite());
        let valid_step = dt > 0.0 && dt.is_finite();
        if !(valid_step && finite_inputs) {
            return;
        }
        if !self.initialised {
            self.reset(*v);
            return;
        }
        if self.bandwidth_rad_per_s <= 0.0 {
            self.v_hat = *v;
            return;
        }
        let p = (-self.bandwidth_rad_per_s * dt).exp();
        let l1 = 1.0 - p * p;
        let l2 = (1.0 - p) * (1.0 - p) / dt;
        let v_pred = self.v_hat + (model_acceleration + self.d_hat) * dt;
        let r = v - v_pred;
        self.v_hat = v_pred + r * l1;
        let lim = self.limit_m_per_s2;
        self.d_hat = (self.d_hat + r * l2).map(|c| c.clamp(-lim, lim));
    }

    /// The disturbance estimate `d_hat`, m/s^2, inertial (each component
    /// within `+-limit`).
    pub fn estimate(&self) -> Vector3<f64> {
        self.d_hat
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The error dynamics have a double pole at exp(-w dt): after n steps a
    /// step disturbance's estimation error is (1 + c n) p^n-shaped; check
    /// the closed form of the first steps against the recursion and the
    /// final convergence, for two step sizes.
    #[test]
    fn step_disturbance_converges_with_the_placed_poles() {
        for dt in [0.02_f64, 0.005] {
            let w = 5.0_f64;
            let p: f64 = (-w * dt).exp();
            let mut o = DisturbanceObserver::new(w, 10.0);
            let d = 0.8;
            let mut v = 0.0;
            o.reset(Vector3::zeros());
            // the error recursion e_{k+1} = A e_k with A from the module docs
            let l1 = 1.0 - p * p;
            let l2 = (1.0 - p).powi(2) / dt;
            let (mut ev, mut ed) = (0.0, d);
            // 8 s: 40 time constants of the double pole
            for _ in 0..(8.0 / dt).round() as usize {
                v += d * dt;
                o.update(&Vector3::new(v, 0.0, 0.0), &Vector3::zeros(), dt);
                let (nv, nd) = ((1.0 - l1) * (ev + dt * ed), ed - l2 * (ev + dt * ed));
                ev = nv;
                ed = nd;
                assert!((d - o.estimate().x - ed).abs() < 1e-9);
            }
            assert!(
                (o.estimate().x - d).abs() < 1e-9,
                "dt {dt}: {:?}",
                o.estimate()
            );
            // characteristic polynomial: trace 2p, determinant p^2
            let tr = (1.0 - l1) + (1.0 - l2 * dt);
            let det = (1.0 - l1) * (1.0 - l2 * dt) + l2 * dt * (1.0 - l1);
            assert!((tr - 2.0 * p).abs() < 1e-12 && (det - p * p).abs() < 1e-12);
        }
    }

    #[test]
    fn clamp_bad_input_and_off() {
        let mut o = DisturbanceObserver::new(4.0, 1.0);
        o.reset(Vector3::zeros());
        o.update(&Vector3::new(100.0, 0.0, 0.0), &Vector3::zeros(), 0.02);
        assert!(o.estimate().x <= 1.0 && o.estimate().x > 0.0);
        let before = o;
        o.update(&Vector3::new(f64::NAN, 0.0, 0.0), &Vector3::zeros(), 0.02);
        o.update(&Vector3::zeros(), &Vector3::zeros(), 0.0);
        o.update(&Vector3::zeros(), &Vector3::zeros(), f64::INFINITY);
        assert_eq!(o, before);
        let mut off = DisturbanceObserver::new(0.0, 1.0);
        off.reset(Vector3::zeros());
        off.update(&Vector3::new(1.0, 2.0, 3.0), &Vector3::zeros(), 0.02);
        assert_eq!(off.estimate(), Vector3::zeros());
    }
}
