//! The torque model the flatness map inverts. It must be the simulator's
//! model term for term (see `crate::sim`); the flatness tests check the two
//! against each other.

use nalgebra::Vector3;

use crate::vehicle::VehicleParams;

/// Tail gains with magnitude below this (N m / rad) count as no authority.
pub(crate) const MIN_GAIN: f64 = 1e-15;

/// Partial derivatives of the tail torque (eq. tau_theta) with respect to
/// the deflections, N m / rad, body frame. The tail torque is
/// `(roll_per_rudder * rud, pitch_per_elevator * ele, yaw_per_rudder * rud)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TailGains {
    pub roll_per_rudder: f64,
    pub pitch_per_elevator: f64,
    pub yaw_per_rudder: f64,
}

/// Tail gains at body velocity `vb` (m/s) and flapping frequency `f` (Hz).
#[inline(always)]
pub(crate) fn tail_gains(p: &VehicleParams, vb: &Vector3<f64>, f: f64) -> TailGains {
    let q = if vb.z < 0.0 { -1.0 } else { 1.0 } * vb.x * vb.x;
    let f2 = f * f;
    let kt = &p.tail_velocity_torque_nm_per_mps2_rad;
    let kf = &p.tail_flap_torque_nm_per_hz2_rad;
    TailGains {
        roll_per_rudder: -(kt[0] * q + kf[0] * f2),
        pitch_per_elevator: -(kt[1] * q + kf[1] * f2),
        yaw_per_rudder: -(kt[2] * q + kf[2] * f2),
    }
}

/// Torque that does not depend on the deflections (wind vane and rate
/// damping), N m, body frame.
#[inline(always)]
pub(crate) fn passive_torque(p: &VehicleParams, vb: &Vector3<f64>, om: &Vector3<f64>) -> Vector3<f64> {
    let c = &p.rate_damping_nm_per_radps;
    let speed_xy = (vb.x * vb.x + vb.y * vb.y).sqrt();
    Vector3::new(
        -c[0] * om.x,
        -c[1] * om.y,
        -c[2] * om.z + p.wind_vane_nm_per_mps2_rad * speed_xy * vb.y,
    )
}
