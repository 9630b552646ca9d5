//! The per-sample flatness map: flat outputs and their derivatives up to snap
//! -> heading, vertical-frame kinematics, attitude, body rates and
//! accelerations, thrust, flapping frequency, rudder and elevator.
//!
//! Everything here is closed form: the derivatives of the attitude are
//! obtained by differentiating each step of the chain explicitly (jerk enters
//! the body rate, snap the body acceleration); nothing is finite-differenced.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::error::InvalidInput;
use crate::trajectory::FlatState;
use crate::vehicle::VehicleParams;

use super::torque;

/// Default horizontal speed below which the heading is held, m/s.
pub const DEFAULT_HEADING_HOLD_SPEED_MPS: f64 = 1e-3;

/// Thrust magnitudes below this are treated as zero (free fall), N. The
/// attitude there is undefined; the sample falls back to a level attitude.
pub const ZERO_THRUST_N: f64 = 1e-12;

/// Options of the flatness map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatnessOptions {
    /// Heading used where the horizontal speed is below the hold threshold
    /// before any defined heading, rad.
    pub initial_heading_rad: f64,
    /// Horizontal speed below which the heading `atan2(y_dot, x_dot)` is
    /// taken as undefined and the previous heading is held, m/s (>= 0).
    pub heading_hold_speed_m_per_s: f64,
}

impl Default for FlatnessOptions {
    fn default() -> Self {
        Self {
            initial_heading_rad: 0.0,
            heading_hold_speed_m_per_s: DEFAULT_HEADING_HOLD_SPEED_MPS,
        }
    }
}

impl FlatnessOptions {
    /// Checks the options (field names as in the wire request).
    pub fn validate(&self) -> Result<(), InvalidInput> {
        crate::error::require_finite("initial_heading_rad", self.initial_heading_rad)?;
        crate::error::require_non_negative(
            "heading_hold_speed_m_per_s",
            self.heading_hold_speed_m_per_s,
        )?;
        Ok(())
    }
}

/// The state and inputs of the vehicle at one instant, as the flatness map
/// derives them from the flat outputs (SI units; frames as in the crate docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatnessSample {
    /// The flat outputs and derivatives up to snap (inertial frame).
    pub flat: FlatState,
    /// Velocity in the vertical frame `R(psi)^T v`, m/s. Where the heading is
    /// defined this is `(v_h, 0, z_dot)` with `v_h` the horizontal speed.
    pub vertical_velocity: Vector3<f64>,
    /// Time derivative of the vertical-frame velocity components, m/s^2.
    pub vertical_acceleration: Vector3<f64>,
    /// Heading psi, rad, unwrapped (continuous from sample to sample).
    pub heading_rad: f64,
    /// Heading rate psi_dot, rad/s.
    pub heading_rate_rad_per_s: f64,
    /// Heading acceleration psi_ddot, rad/s^2.
    pub heading_acceleration_rad_per_s2: f64,
    /// True where the horizontal speed was below the hold threshold and the
    /// heading was held (its rate and acceleration are then 0).
    pub heading_held: bool,
    /// Reduced attitude `Gamma = R^T e3` (unit vector, body frame).
    pub reduced_attitude: Vector3<f64>,
    /// Attitude `R = R(psi) R(q_e)`, body -> inertial.
    pub attitude: UnitQuaternion<f64>,
    /// Body angular velocity, rad/s, body frame.
    pub angular_velocity: Vector3<f64>,
    /// Body angular acceleration (d omega / dt of the body-frame components),
    /// rad/s^2.
    pub angular_acceleration: Vector3<f64>,
    /// Velocity in the body frame `R^T v`, m/s.
    pub body_velocity: Vector3<f64>,
    /// Magnitude of the required thrust `||m (a + g e3) - F_drag||`, N.
    pub thrust_n: f64,
    /// Vertical (inertial z) component of the required thrust, N. The FWAV
    /// flies upright, so a value <= 0 is infeasible.
    pub thrust_vertical_n: f64,
    /// Flapping frequency `sqrt(thrust / k_tf)`, Hz (the actuator's state).
    pub flap_frequency_hz: f64,
    /// Time derivative of the flapping frequency, Hz/s.
    pub flap_frequency_rate_hz_per_s: f64,
    /// Flapping-frequency command that makes the first-order actuator
    /// (eq. firstflap) follow `flap_frequency_hz` exactly:
    /// `f_c = f + k_flap,c f_dot`, Hz.
    pub flap_command_hz: f64,
    /// Rudder deflection (actuator state) that produces the required roll
    /// torque, rad. 0 where the roll authority vanishes (see
    /// `control_authority_lost`).
    pub rudder_rad: f64,
    /// Elevator deflection that produces the required pitch torque, rad.
    pub elevator_rad: f64,
    /// Body-z torque the model leaves unbalanced, N m: the required yaw
    /// torque minus what the rudder (fixed by the roll row), the wind vane
    /// and the damping provide. The paper neglects it (three torque rows,
    /// two tail inputs); it measures how far the heading assumption is from
    /// the vehicle's own yaw dynamics.
    pub yaw_torque_residual_nm: f64,
    /// Required vertical thrust <= 0: the sample is not flyable.
    pub non_positive_thrust: bool,
    /// Thrust zero or pointing straight down: the attitude is undefined and
    /// was replaced by the level attitude `R(psi)` with `omega = psi_dot e3`.
    pub degenerate_attitude: bool,
    /// A tail surface has no torque authority here (its gain is ~0): the
    /// corresponding deflection was set to 0 and the sample is infeasible.
    pub control_authority_lost: bool,
}

/// Reference heading carried from sample to sample: the value held where
/// the heading is undefined and the branch used for unwrapping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingState {
    /// Last heading, rad (unwrapped): `wrapped_rad + 2 pi turns`, or the
    /// caller's value before any defined heading.
    heading_rad: f64,
    /// The same, wrapped to [-pi, pi] (so unwrapping the next raw `atan2`
    /// needs at most one +-2 pi correction, no `fmod`).
    wrapped_rad: f64,
    /// Whole turns between the unwrapped and the wrapped heading.
    turns: i64,
}

impl HeadingState {
    /// The state before the first sample: the caller's initial heading.
    pub fn new(opts: &FlatnessOptions) -> Self {
        Self::at(opts.initial_heading_rad)
    }

    /// A state whose last heading is `heading_rad` (rad; it is held where
    /// the heading is undefined and sets the unwrapping branch).
    pub fn at(heading_rad: f64) -> Self {
        let wrapped = wrap_pi(heading_rad);
        let turns = ((heading_rad - wrapped) / std::f64::consts::TAU).round();
        Self {
            heading_rad,
            wrapped_rad: wrapped,
            // saturating cast; absurd headings only lose the turn count
            turns: turns as i64,
        }
    }

    /// Last heading, rad (unwrapped).
    pub fn heading_rad(&self) -> f64 {
        self.heading_rad
    }
}

/// `e3 x u`.
#[inline(always)]
fn s3(u: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(-u.y, u.x, 0.0)
}

/// Sign with `sgn(0) = 0` (the drag law is odd and smooth through 0).
#[inline(always)]
pub(crate) fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// `x` wrapped to `[-pi, pi)`.
#[inline(always)]
fn wrap_pi(x: f64) -> f64 {
    use std::f64::consts::PI;
    if (-PI..PI).contains(&x) {
        x
    } else {
        (x + PI).rem_euclid(2.0 * PI) - PI
    }
}

/// Evaluates the flatness map at one instant.
///
/// `heading` carries the previous heading (for holding and unwrapping) and
/// is updated. Allocation-free; it never panics, and for finite input it
/// returns finite values (singular cases are flagged, see the module docs).
#[inline]
pub fn evaluate_sample(
    flat: &FlatState,
    params: &VehicleParams,
    opts: &FlatnessOptions,
    heading: &mut HeadingState,
) -> FlatnessSample {
    let v = flat.velocity;
    let a = flat.acceleration;
    let j = flat.jerk;
    let sn = flat.snap;
    let m = params.mass_kg;
    let g = params.gravity_m_per_s2;

    // --- heading psi = atan2(y_dot, x_dot) and its derivatives (ERRATA 1, 2).
    let h2 = v.x * v.x + v.y * v.y;
    let h = h2.sqrt();
    let held = !(h >= opts.heading_hold_speed_m_per_s && h2 > 0.0);
    // (psi, rates) and the half-angle (sin, cos) of psi for q_psi.
    let (psi, psi_d, psi_dd, sh, ch) = if held {
        let psi = heading.heading_rad;
        let (sh, ch) = (0.5 * psi).sin_cos();
        (psi, 0.0, 0.0, sh, ch)
    } else {
        use std::f64::consts::{PI, TAU};
        let raw = v.y.atan2(v.x);
        let step = raw - heading.wrapped_rad; // in [-2 pi, 2 pi]
        if step >= PI {
            heading.turns -= 1;
        } else if step < -PI {
            heading.turns += 1;
        }
        heading.wrapped_rad = raw;
        let psi = raw + TAU * heading.turns as f64;
        heading.heading_rad = psi;
        // Half angle of raw from (cos, sin) = v_xy / v_h without sin_cos:
        // the larger factor from a square root, the other from
        // sin = 2 sin(raw/2) cos(raw/2) (accurate everywhere; the sign of
        // v_y, -0 included, matches atan2's branch). psi/2 = raw/2 + pi turns.
        let (c, s) = (v.x / h, v.y / h);
        let (mut sh, mut ch) = if c >= 0.0 {
            let ch = (0.5 * (1.0 + c)).sqrt();
            (s / (2.0 * ch), ch)
        } else {
            let sh = (0.5 * (1.0 - c)).sqrt().copysign(s);
            (sh, s / (2.0 * sh))
        };
        if heading.turns & 1 != 0 {
            sh = -sh;
            ch = -ch;
        }
        let num = v.x * a.y - v.y * a.x;
        let num_d = v.x * j.y - v.y * j.x;
        let h2_d = 2.0 * (v.x * a.x + v.y * a.y);
        let psi_d = num / h2;
        let psi_dd = (num_d - psi_d * h2_d) / h2;
        (psi, psi_d, psi_dd, sh, ch)
    };
    // R(psi) from the half angle (double-angle identities).
    let cp = (ch - sh) * (ch + sh);
    let sp = 2.0 * sh * ch;
    // R(psi)^T x
    let rt = |x: &Vector3<f64>| Vector3::new(cp * x.x + sp * x.y, -sp * x.x + cp * x.y, x.z);

    // --- vertical-frame kinematics: d/dt R^T x = R^T x_dot - psi_dot e3 x (R^T x).
    let u = rt(&v);
    let ra = rt(&a);
    let rj = rt(&j);
    let rs = rt(&sn);
    let u_d = ra - s3(&u) * psi_d;
    let u_dd = rj - s3(&ra) * psi_d - s3(&u) * psi_dd - s3(&u_d) * psi_d;

    // Specific force without drag, W = R^T (a + g e3), and its derivatives.
    let w = ra + Vector3::new(0.0, 0.0, g);
    let w_d = rj - s3(&w) * psi_d;
    let w_dd = rs - s3(&rj) * psi_d - s3(&w) * psi_dd - s3(&w_d) * psi_d;

    // Vertical-frame drag F_d = -K sgn(u) u^2 (componentwise) and derivatives.
    let kd = &params.vertical_drag_n_s2_per_m2;
    let mut fd = Vector3::zeros();
    let mut fd_d = Vector3::zeros();
    let mut fd_dd = Vector3::zeros();
    for i in 0..3 {
        let (ui, ud, udd) = (u[i], u_d[i], u_dd[i]);
        fd[i] = -kd[i] * ui.abs() * ui;
        fd_d[i] = -kd[i] * 2.0 * ui.abs() * ud;
        fd_dd[i] = -kd[i] * 2.0 * (sgn(ui) * ud * ud + ui.abs() * udd);
    }

    // --- required thrust (vertical frame): m (a + g e3) = T + F_drag.
    let tv = w * m - fd;
    let tv_d = w_d * m - fd_d;
    let tv_dd = w_dd * m - fd_dd;
    let n = tv.norm();
    let thrust_vertical = tv.z;

    // Unit thrust axis b = body z in the vertical frame, with derivatives.
    let degenerate = n.is_nan() || n <= ZERO_THRUST_N || tv.z <= -n * (1.0 - 1e-9);
    let (b, b_d, b_dd, n_d) = if degenerate {
        (Vector3::z(), Vector3::zeros(), Vector3::zeros(), 0.0)
    } else {
        let b = tv / n;
        let n_d = b.dot(&tv_d);
        let b_d = (tv_d - b * n_d) / n;
        let n_dd = b_d.dot(&tv_d) + b.dot(&tv_dd);
        let b_dd = (tv_dd - b * n_dd - b_d * (2.0 * n_d)) / n;
        (b, b_d, b_dd, n_d)
    };
    // Gamma = R^T e3 = R(q_e)^T e3 = (-b_x, -b_y, b_z) for the shortest arc q_e.
    let gamma = Vector3::new(-b.x, -b.y, b.z);

    // --- q_e: shortest arc taking e3 to b (equivalently Gamma to e3), the
    // paper's q_er = s_e [Gamma.e3 + 1, Gamma x e3] with s_e = +1 (scalar
    // part >= 0, continuous while b stays off -e3).
    let r = Quaternion::new(1.0 + b.z, -b.y, b.x, 0.0);
    let r_d = Quaternion::new(b_d.z, -b_d.y, b_d.x, 0.0);
    let r_dd = Quaternion::new(b_dd.z, -b_dd.y, b_dd.x, 0.0);
    let rho = r.norm();
    let qe = r / rho;
    let rho_d = r.dot(&r_d) / rho;
    let qe_d = (r_d - qe * rho_d) / rho;
    let rho_dd = (r_d.dot(&r_d) + r.dot(&r_dd) - rho_d * rho_d) / rho;
    let qe_dd = (r_dd - qe * rho_dd - qe_d * (2.0 * rho_d)) / rho;

    // --- q_psi: rotation by psi about z, with derivatives.
    let qp = Quaternion::new(ch, 0.0, 0.0, sh);
    let dq = Quaternion::new(-sh, 0.0, 0.0, ch); // d qp / d psi * 2
    let qp_d = dq * (0.5 * psi_d);
    let qp_dd = dq * (0.5 * psi_dd) - qp * (0.25 * psi_d * psi_d);

    // --- q = q_psi (x) q_e and its derivatives; omega = 2 vec(q* q_dot),
    // omega_dot = 2 vec(q* q_ddot) (the q_dot* q_dot term is real).
    let q = qp * qe;
    let q_d = qp_d * qe + qp * qe_d;
    let q_dd = qp_dd * qe + (qp_d * qe_d) * 2.0 + qp * qe_dd;
    let qc = q.conjugate();
    let om = (qc * q_d).imag() * 2.0;
    let om_d = (qc * q_dd).imag() * 2.0;
    let attitude = UnitQuaternion::new_unchecked(q);

    // Body velocity: R^T v = R(q_e)^T (R(psi)^T v).
    let vb = UnitQuaternion::new_unchecked(qe).inverse_transform_vector(&u);

    // --- thrust and flapping frequency.
    let ktf = params.thrust_coefficient_n_per_hz2;
    let f = (n / ktf).sqrt();
    let f_d = if f > 0.0 { n_d / (2.0 * ktf * f) } else { 0.0 };
    let f_cmd = f + params.flap_time_constant_s * f_d;

    // --- torques: J omega_dot + omega x J omega = tau_tail + tau_vane + tau_damp.
    let required = params.torque_for_angular_acceleration(&om, &om_d);
    let tail = torque::tail_gains(params, &vb, f);
    let passive = torque::passive_torque(params, &vb, &om);
    let need = required - passive;
    let mut authority_lost = false;
    let rudder = if tail.roll_per_rudder.abs() > torque::MIN_GAIN {
        need.x / tail.roll_per_rudder
    } else {
        authority_lost = true;
        0.0
    };
    let elevator = if tail.pitch_per_elevator.abs() > torque::MIN_GAIN {
        need.y / tail.pitch_per_elevator
    } else {
        authority_lost = true;
        0.0
    };
    let yaw_residual = need.z - tail.yaw_per_rudder * rudder;

    FlatnessSample {
        flat: *flat,
        vertical_velocity: u,
        vertical_acceleration: u_d,
        heading_rad: psi,
        heading_rate_rad_per_s: psi_d,
        heading_acceleration_rad_per_s2: psi_dd,
        heading_held: held,
        reduced_attitude: gamma,
        attitude,
        angular_velocity: om,
        angular_acceleration: om_d,
        body_velocity: vb,
        thrust_n: n,
        thrust_vertical_n: thrust_vertical,
        flap_frequency_hz: f,
        flap_frequency_rate_hz_per_s: f_d,
        flap_command_hz: f_cmd,
        rudder_rad: rudder,
        elevator_rad: elevator,
        yaw_torque_residual_nm: yaw_residual,
        non_positive_thrust: thrust_vertical <= 0.0,
        degenerate_attitude: degenerate,
        control_authority_lost: authority_lost,
    }
}
