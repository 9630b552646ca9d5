//! The torque model the flatness map inverts: the simulator's own
//! functions on [`VehicleParams`] (`crate::vehicle::model`), so the two
//! cannot drift apart. Tail torque of eq. (tau_theta) in the body form
//! `sgn(^B v_z) ^B v_x^2` (ERRATA 6, `sgn(0) = +1`), wind vane
//! `(0, 0, k_wv |v_xy| v_y)`, rate damping `-c omega` (body frame; the
//! flatness has no wind, so the air-relative velocity is the velocity).

use nalgebra::Vector3;

use crate::vehicle::VehicleParams;

/// Tail gains with magnitude below this (N m / rad) count as no authority.
pub(crate) const MIN_GAIN: f64 = 1e-15;

/// Partial derivatives of the tail torque with respect to the deflections,
/// N m / rad, body frame: the tail torque is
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
    let e = p.tail_effectiveness(vb, f);
    TailGains {
        roll_per_rudder: -e.x,
        pitch_per_elevator: -e.y,
        yaw_per_rudder: -e.z,
    }
}

/// Torque that does not depend on the deflections (wind vane and rate
/// damping), N m, body frame.
#[inline(always)]
pub(crate) fn passive_torque(
    p: &VehicleParams,
    vb: &Vector3<f64>,
    om: &Vector3<f64>,
) -> Vector3<f64> {
    p.wind_vane_torque(vb) + p.rate_damping_torque(om)
}
