//! The force and torque model of the vehicle, shared by the simulator, the
//! flatness map and the controller so that all three use the same equations.
//!
//! All functions are pure and allocation-free. `u` is always the
//! **air-relative velocity in the body frame**, `u = R(q)^T (v - w)` with `w`
//! the wind (inertial); `omega` is the body angular velocity.

use nalgebra::{UnitQuaternion, Vector3};

use super::VehicleParams;

/// Sign-quadratic term `x |x|` (= sgn(x) x^2, with 0 at 0).
#[inline]
pub fn sign_square(x: f64) -> f64 {
    x * x.abs()
}

/// The paper's signum `sgn: R -> {-1, 1}` as used in eq. (tau_theta):
/// `+1` for `x >= 0` (including `+0` and `-0`), `-1` for `x < 0`.
#[inline]
pub fn sgn_nonzero(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

/// Heading `psi` of an attitude, rad in `(-pi, pi]`: the angle of the
/// vertical frame in the factorisation `R(q) = R_z(psi) R(q_e)` of the
/// paper (section III-A), where `q_e` is the tilt without twist about the
/// inertial z axis (rotation axis horizontal).
///
/// In quaternion form `q = q_z(psi) (x) q_e` with `q_e = (a, b, c, 0)`, so
/// `psi = 2 atan2(q_z, q_w)`. Undefined (returns the value of `atan2(0, 0)`
/// = 0) only when the body is exactly upside down (`Gamma = -e3`).
#[inline]
pub fn heading_of_attitude(q: &UnitQuaternion<f64>) -> f64 {
    let psi = 2.0 * q.k.atan2(q.w);
    wrap_angle(psi)
}

/// Wraps an angle to `(-pi, pi]`, rad.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// Reduced attitude `Gamma = R(q)^T e3` (inertial up in body axes).
#[inline]
pub fn reduced_attitude(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.inverse_transform_vector(&Vector3::z())
}

impl VehicleParams {
    /// Thrust force in the body frame, N: `(0, 0, k_tf f^2)` (eq. th-vs-flap).
    #[inline]
    pub fn thrust_force_body(&self, flap_hz: f64) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, self.thrust_n(flap_hz))
    }

    /// Body-frame drag of eq. (v-vs-drag) on the air-relative body velocity
    /// `u` (m/s), N: `-k_d,i sgn(u_i) u_i^2` per body axis.
    #[inline]
    pub fn body_drag_force(&self, u: &Vector3<f64>) -> Vector3<f64> {
        let k = &self.body_drag_n_s2_per_m2;
        Vector3::new(
            -k[0] * sign_square(u.x),
            -k[1] * sign_square(u.y),
            -k[2] * sign_square(u.z),
        )
    }

    /// Vertical-frame drag on the air-relative velocity in the vertical frame
    /// `v_v` (m/s), N, in the vertical frame: `-V k_d,i sgn(v_i) v_i^2`.
    #[inline]
    pub fn vertical_drag_force(&self, v_v: &Vector3<f64>) -> Vector3<f64> {
        let k = &self.vertical_drag_n_s2_per_m2;
        Vector3::new(
            -k[0] * sign_square(v_v.x),
            -k[1] * sign_square(v_v.y),
            -k[2] * sign_square(v_v.z),
        )
    }

    /// Tail control effectiveness `e_i = k_tau,i sgn(u_z) u_x^2 + k_flap,i f^2`
    /// (N m / rad) of eq. (tau_theta), per body axis, so that the tail torque
    /// is `tau = -(e_x theta_rud, e_y theta_ele, e_z theta_rud)`.
    ///
    /// **Velocity term (ERRATA 6):** this crate uses the body-frame form of
    /// eq. (tau_theta), `sgn(B u_z) (B u_x)^2`, on the *air-relative* body
    /// velocity, with `sgn(0) = +1` (the paper's `sgn: R -> {-1, 1}`). The
    /// vertical-frame `V v_z^2` of eq. (atau) is not used anywhere.
    #[inline]
    pub fn tail_effectiveness(&self, u: &Vector3<f64>, flap_hz: f64) -> Vector3<f64> {
        let q = sgn_nonzero(u.z) * u.x * u.x;
        let f2 = flap_hz * flap_hz;
        let kv = &self.tail_velocity_torque_n_m_s2_per_m2_rad;
        let kf = &self.tail_flap_torque_n_m_per_hz2_rad;
        Vector3::new(
            kv[0] * q + kf[0] * f2,
            kv[1] * q + kf[1] * f2,
            kv[2] * q + kf[2] * f2,
        )
    }

    /// Tail torque of eq. (tau_theta), N m, body frame:
    /// `tau = -(e_x theta_rud, e_y theta_ele, e_z theta_rud)` with `e` from
    /// [`VehicleParams::tail_effectiveness`].
    #[inline]
    pub fn tail_torque(
        &self,
        u: &Vector3<f64>,
        flap_hz: f64,
        rudder_rad: f64,
        elevator_rad: f64,
    ) -> Vector3<f64> {
        let e = self.tail_effectiveness(u, flap_hz);
        Vector3::new(-e.x * rudder_rad, -e.y * elevator_rad, -e.z * rudder_rad)
    }

    /// Wind-vane (weathercock) torque, N m, body frame (added term, see the
    /// `sim` module docs): `(0, 0, k_wv |u_xy| u_y)` where `u_xy = (u_x, u_y)`.
    ///
    /// Equal to `k_wv |u_xy|^2 sin(beta)` with the sideslip
    /// `beta = atan2(u_y, u_x)`: it yaws the nose (body x) toward the
    /// air-relative velocity, zero when that velocity lies in the body x-z
    /// plane (the paper's phase 1/4 of Fig. Rotate).
    #[inline]
    pub fn wind_vane_torque(&self, u: &Vector3<f64>) -> Vector3<f64> {
        let speed_xy = (u.x * u.x + u.y * u.y).sqrt();
        Vector3::new(0.0, 0.0, self.wind_vane_n_m_s2_per_m2_rad * speed_xy * u.y)
    }

    /// Aerodynamic rate damping, N m, body frame: `-c_i omega_i` (added term).
    #[inline]
    pub fn rate_damping_torque(&self, omega: &Vector3<f64>) -> Vector3<f64> {
        let c = &self.rate_damping_n_m_s_per_rad;
        Vector3::new(-c[0] * omega.x, -c[1] * omega.y, -c[2] * omega.z)
    }

    /// All aerodynamic torques of the full model (tail + wind vane + rate
    /// damping), N m, body frame.
    #[inline]
    pub fn aerodynamic_torque(
        &self,
        u: &Vector3<f64>,
        omega: &Vector3<f64>,
        flap_hz: f64,
        rudder_rad: f64,
        elevator_rad: f64,
    ) -> Vector3<f64> {
        self.tail_torque(u, flap_hz, rudder_rad, elevator_rad)
            + self.wind_vane_torque(u)
            + self.rate_damping_torque(omega)
    }

    /// Body angular acceleration from Euler's equation, rad/s^2:
    /// `J^-1 (tau - omega x J omega)` (J diagonal).
    #[inline]
    pub fn angular_acceleration(
        &self,
        omega: &Vector3<f64>,
        torque: &Vector3<f64>,
    ) -> Vector3<f64> {
        let j = self.inertia();
        let h = j.component_mul(omega);
        (torque - omega.cross(&h)).component_div(&j)
    }

    /// Body torque needed for angular acceleration `omega_dot` at rate
    /// `omega`, N m: `J omega_dot + omega x J omega` (inverse of
    /// [`VehicleParams::angular_acceleration`]).
    #[inline]
    pub fn torque_for_angular_acceleration(
        &self,
        omega: &Vector3<f64>,
        omega_dot: &Vector3<f64>,
    ) -> Vector3<f64> {
        let j = self.inertia();
        j.component_mul(omega_dot) + omega.cross(&j.component_mul(omega))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn heading_of_yaw_then_tilt() {
        for &psi in &[0.0, 0.3, -1.2, 2.9, -3.0] {
            for &(ax, ang) in &[
                (Vector3::x_axis(), 0.2),
                (Vector3::y_axis(), -0.4),
                (Vector3::x_axis(), 1.0),
            ] {
                // Tilt about a horizontal axis, then yaw about inertial z.
                let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi)
                    * UnitQuaternion::from_axis_angle(&ax, ang);
                assert!((heading_of_attitude(&q) - psi).abs() < 1e-12);
                // q and -q are the same attitude.
                let neg = UnitQuaternion::new_unchecked(-q.into_inner());
                assert!(wrap_angle(heading_of_attitude(&neg) - psi).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn wrap() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
    }

    #[test]
    fn drag_opposes_motion_quadratically() {
        let p = VehicleParams::default();
        let u = Vector3::new(0.5, -2.0, 1.0);
        let d = p.body_drag_force(&u);
        assert!((d.x + p.body_drag_n_s2_per_m2[0] * 0.25).abs() < 1e-15);
        assert!((d.y - p.body_drag_n_s2_per_m2[1] * 4.0).abs() < 1e-15);
        assert!(d.dot(&u) < 0.0);
        assert_eq!(p.body_drag_force(&(2.0 * u)), 4.0 * d);
    }

    #[test]
    fn tail_signs_follow_the_paper_caption() {
        // A rudder deflection giving positive roll gives a smaller negative yaw.
        let p = VehicleParams::default();
        let u = Vector3::new(0.5, 0.0, 0.05);
        let tau = p.tail_torque(&u, p.hover_frequency_hz(), -0.2, 0.0);
        assert!(tau.x > 0.0 && tau.z < 0.0 && tau.z.abs() < tau.x.abs() / 2.0);
        assert_eq!(tau.y, 0.0);
        // Effectiveness is positive over the whole envelope of the defaults.
        for &fx in &[-2.0, 2.0] {
            for &fz in &[-1.0, 1.0] {
                let e = p.tail_effectiveness(&Vector3::new(fx, 0.0, fz), p.flap_frequency_min_hz);
                assert!(e.x > 0.0 && e.y > 0.0);
            }
        }
        // sgn(0) = +1.
        let e0 = p.tail_effectiveness(&Vector3::new(1.0, 0.0, 0.0), 10.0);
        let ep = p.tail_effectiveness(&Vector3::new(1.0, 0.0, 1e-9), 10.0);
        assert_eq!(e0, ep);
    }

    #[test]
    fn wind_vane_turns_nose_toward_air_velocity() {
        let p = VehicleParams::default();
        // Air-relative velocity to the left (+y) and forward: yaw left (+z).
        assert!(p.wind_vane_torque(&Vector3::new(1.0, 0.2, 0.0)).z > 0.0);
        assert!(p.wind_vane_torque(&Vector3::new(1.0, -0.2, 0.0)).z < 0.0);
        assert_eq!(p.wind_vane_torque(&Vector3::new(1.0, 0.0, 0.3)).z, 0.0);
        // Small sideslip: k |u|^2 beta.
        let beta: f64 = 0.01;
        let u = Vector3::new(beta.cos(), beta.sin(), 0.0) * 0.8;
        let t = p.wind_vane_torque(&u).z;
        assert!((t - p.wind_vane_n_m_s2_per_m2_rad * 0.64 * beta).abs() < 1e-4 * t.abs());
    }

    #[test]
    fn euler_inverse() {
        let p = VehicleParams::default();
        let w = Vector3::new(1.0, -2.0, 3.0);
        let wd = Vector3::new(-0.5, 0.25, 4.0);
        let tau = p.torque_for_angular_acceleration(&w, &wd);
        assert!((p.angular_acceleration(&w, &tau) - wd).norm() < 1e-12);
    }
}
