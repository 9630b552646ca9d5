//! Heading-subsystem helpers: heading from attitude, heading rate from body
//! rates, the azimuth error of eq. (epsi), the hysteretic sign `h_psi` of
//! eqs. (HHlaw1-2), angle unwrapping.

use nalgebra::{UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// Wraps an angle to `(-pi, pi]`, rad.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let mut w = a.rem_euclid(2.0 * PI);
    if w > PI {
        w -= 2.0 * PI;
    }
    w
}

/// The continuous (unwrapped) angle closest to `previous` that equals
/// `angle` modulo `2 pi`, rad.
#[inline]
pub fn unwrap_angle(previous: f64, angle: f64) -> f64 {
    previous + wrap_angle(angle - previous)
}

/// The azimuth error of eq. (epsi): `e_psi = sqrt(2) - sqrt(1 + cos(psi_d - psi))`,
/// in `[0, sqrt 2]`, zero iff `psi = psi_d` (mod `2 pi`).
#[inline]
pub fn azimuth_error(delta: f64) -> f64 {
    std::f64::consts::SQRT_2 - (1.0 + delta.cos()).max(0.0).sqrt()
}

/// Heading `psi` (rad, in `(-pi, pi]`) of the tilt-twist decomposition
/// `R = R_z(psi) R(q_e)` of the paper (section III-A), where `q_e` is the
/// minimal rotation taking `Gamma = R^T e3` to `e3`. `None` when the body is
/// upside down (`Gamma_z` within 1e-9 of -1), where the decomposition is
/// undefined.
#[inline]
pub fn heading_from_attitude(q: &UnitQuaternion<f64>) -> Option<f64> {
    let g = q.inverse_transform_vector(&Vector3::z());
    let w = 1.0 + g.z;
    if w <= 1e-9 {
        return None;
    }
    // q_e ~ [1 + Gz, (Gy, -Gx, 0)]; q_psi = q * conj(q_e) has zero x, y parts.
    let qe_conj = nalgebra::Quaternion::new(w, -g.y, g.x, 0.0);
    let qp = q.quaternion() * qe_conj;
    Some(wrap_angle(2.0 * qp.k.atan2(qp.w)))
}

/// Rate of the heading of [`heading_from_attitude`] for the body angular
/// velocity `omega_b` (rad/s, body frame) and reduced attitude `gamma`:
/// `psi_dot = (Gamma + e3) . omega_b / (1 + Gamma_z)`, rad/s. (Derived from
/// `R = R_z(psi) R(q_e)`; equals the inertial yaw rate `Gamma . omega_b` at
/// zero tilt.) Returns the inertial yaw rate when `Gamma_z <= -1 + 1e-9`.
#[inline]
pub fn heading_rate(gamma: &Vector3<f64>, omega_b: &Vector3<f64>) -> f64 {
    let w = 1.0 + gamma.z;
    if w <= 1e-9 {
        return gamma.dot(omega_b);
    }
    (gamma.x * omega_b.x + gamma.y * omega_b.y) / w + omega_b.z
}

/// The hysteretic sign `h_psi in {-1, +1}` of eqs. (HHlaw1-2).
///
/// With `s = sin(delta_psi)`, `c = cos(delta_psi)`: if `c > 0`, `h` becomes
/// `sgn(s)` (kept when `s = 0`, the set-valued `sgn` of eq. Setv); if
/// `c <= 0`, `h` flips only when `h s <= -delta`, otherwise it is held. So
/// near `delta_psi = pi` the turn direction does not chatter.
///
/// ```
/// use fwav::control::Hysteresis;
/// let mut h = Hysteresis::new(0.1, 1.0);
/// assert_eq!(h.update(3.1), 1.0);   // behind, slightly left: keep turning left
/// assert_eq!(h.update(-3.1), 1.0);  // crossed pi by < asin(0.1): still left
/// assert_eq!(h.update(-2.9), -1.0); // past the band: turn right
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hysteresis {
    delta: f64,
    h: f64,
}

impl Hysteresis {
    /// Threshold `delta` (in (0, 1)) and initial sign `h0` (sign taken, 0 -> +1).
    pub fn new(delta: f64, h0: f64) -> Self {
        Self {
            delta,
            h: if h0 < 0.0 { -1.0 } else { 1.0 },
        }
    }

    /// Current `h_psi`.
    #[inline]
    pub fn value(&self) -> f64 {
        self.h
    }

    /// Sets `h_psi` to the sign of `h` (0 -> +1).
    #[inline]
    pub fn set(&mut self, h: f64) {
        self.h = if h < 0.0 { -1.0 } else { 1.0 };
    }

    /// Applies the jump map for the deviation `delta_psi = psi_d - psi`
    /// (rad) and returns the (possibly updated) `h_psi`.
    #[inline]
    pub fn update(&mut self, delta_psi: f64) -> f64 {
        let (s, c) = delta_psi.sin_cos();
        if c > 0.0 {
            if s != 0.0 {
                self.h = s.signum();
            }
        } else if self.h * s <= -self.delta {
            self.h = -self.h;
        }
        self.h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_and_unwrap() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
        let mut a = 0.0;
        // a heading turning steadily left through many wraps stays continuous
        for k in 0..1000 {
            let true_angle = k as f64 * 0.05;
            a = unwrap_angle(a, wrap_angle(true_angle));
            assert!((a - true_angle).abs() < 1e-9);
        }
    }

    #[test]
    fn azimuth_error_properties() {
        assert_eq!(azimuth_error(0.0), 0.0);
        assert!((azimuth_error(PI) - std::f64::consts::SQRT_2).abs() < 1e-12);
        assert!((azimuth_error(2.0 * PI)).abs() < 1e-12);
        for k in 1..100 {
            let d = k as f64 * 0.06;
            assert!(azimuth_error(d) > 0.0);
            assert!((azimuth_error(d) - azimuth_error(-d)).abs() < 1e-15);
        }
    }

    #[test]
    fn heading_of_tilted_bodies() {
        for psi in [-3.0, -1.0, 0.0, 0.4, 2.5] {
            for (ax, ang) in [
                (Vector3::x(), 0.3),
                (Vector3::y(), -0.4),
                (Vector3::new(1.0, 1.0, 0.0), 0.7),
            ] {
                let tilt = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(ax), ang);
                let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi) * tilt;
                let h = heading_from_attitude(&q).unwrap();
                assert!((wrap_angle(h - psi)).abs() < 1e-12, "psi {psi} got {h}");
            }
        }
        let flipped = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
        assert!(heading_from_attitude(&flipped).is_none());
    }

    #[test]
    fn heading_rate_matches_finite_difference() {
        // Propagate q with a constant body rate and compare d(psi)/dt.
        let q0 = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let w = Vector3::new(0.7, -1.1, 0.4);
        let dt = 1e-6;
        let step = UnitQuaternion::from_scaled_axis(w * dt);
        let q1 = q0 * step;
        let qm = q0 * UnitQuaternion::from_scaled_axis(-w * dt);
        let fd =
            wrap_angle(heading_from_attitude(&q1).unwrap() - heading_from_attitude(&qm).unwrap())
                / (2.0 * dt);
        let g = q0.inverse_transform_vector(&Vector3::z());
        assert!(
            (heading_rate(&g, &w) - fd).abs() < 1e-6,
            "{} vs {fd}",
            heading_rate(&g, &w)
        );
    }

    #[test]
    fn hysteresis_holds_near_pi_and_follows_sign_in_front() {
        let mut h = Hysteresis::new(0.1, -1.0);
        // in front (cos > 0): follows sign(sin)
        assert_eq!(h.update(0.5), 1.0);
        assert_eq!(h.update(-0.5), -1.0);
        assert_eq!(h.update(0.0), -1.0); // sin = 0: either sign allowed, held
        // behind: h = -1 (turn right). Deviation just left of pi (sin > 0 small): hold
        assert_eq!(h.update(PI - 0.05), -1.0);
        // h * sin = -sin(pi - 0.2) = -0.199 <= -0.1: flip to +1
        assert_eq!(h.update(PI - 0.2), 1.0);
        // crossing to the other side within the band: hold +1
        assert_eq!(h.update(-PI + 0.05), 1.0);
        assert_eq!(h.update(PI - 0.05), 1.0);
        // past the band on the other side: flip
        assert_eq!(h.update(-PI + 0.2), -1.0);
        // exactly behind: sin ~ 0, held
        assert_eq!(h.update(PI), -1.0);
        // no chattering under noise around pi smaller than the band
        let mut flips = 0;
        let mut last = h.value();
        for k in 0..1000 {
            let noise = 0.08 * ((k as f64) * 1.7).sin();
            let v = h.update(PI + noise);
            if v != last {
                flips += 1;
                last = v;
            }
        }
        assert_eq!(flips, 0);
    }
}
