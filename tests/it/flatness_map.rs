//! The flatness map against finite differences, closed-form trims and the
//! model equations it inverts.

use fwav::flatness::{
    FeasibilityKind, FlatnessOptions, FlatnessSample, HeadingState, Sampling, evaluate,
    evaluate_sample,
};
use fwav::trajectory::{Segment, Trajectory};
use fwav::vehicle::VehicleParams;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// A climbing, turning, accelerating single segment (no special symmetry).
fn wiggly() -> Trajectory {
    Trajectory::new(vec![Segment::new(
        3.0,
        [
            vec![0.1, 0.5, 0.1, -0.02, 0.004, -0.0003],
            vec![-0.2, 0.05, 0.3, -0.05, -0.002, 0.0004],
            vec![1.0, 0.2, -0.1, 0.03, 0.006, -0.001],
        ],
    )])
    .unwrap()
}

/// Taylor coefficients of `r cos(w t + phase)` (or sin) to degree `n`.
fn taylor_trig(r: f64, w: f64, phase: f64, sine: bool, n: usize) -> Vec<f64> {
    // d^k/dt^k cos(w t + phase) at 0 = w^k cos(phase + k pi/2)
    let mut out = Vec::with_capacity(n + 1);
    let mut fact = 1.0;
    for k in 0..=n {
        if k > 0 {
            fact *= k as f64;
        }
        let ang = phase + k as f64 * std::f64::consts::FRAC_PI_2;
        let d = if sine { ang.sin() } else { ang.cos() };
        out.push(r * w.powi(k as i32) * d / fact);
    }
    out
}

/// Level circle of radius `r` at angular rate `w` (counter-clockwise), as a
/// degree-44 polynomial (truncation error below f64 resolution for w t <= 7).
fn circle(r: f64, w: f64, duration: f64) -> Trajectory {
    Trajectory::new(vec![Segment::new(
        duration,
        [
            taylor_trig(r, w, 0.0, false, 44),
            taylor_trig(r, w, 0.0, true, 44),
            vec![1.0],
        ],
    )])
    .unwrap()
}

fn sample_at(tr: &Trajectory, t: f64, p: &VehicleParams, heading0: f64) -> FlatnessSample {
    let opts = FlatnessOptions::default();
    let mut h = HeadingState::at(heading0);
    evaluate_sample(&tr.eval(t), p, &opts, &mut h)
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol * (1.0 + b.abs()),
        "{what}: {a} vs {b} (tol {tol})"
    );
}

fn close_v(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64, what: &str) {
    assert!(
        (a - b).norm() <= tol * (1.0 + b.norm()),
        "{what}: {a:?} vs {b:?} (diff {:e}, tol {tol})",
        (a - b).norm()
    );
}

/// The torque model of the simulator, written out independently of the
/// flatness code: tail torque of eq. (tau_theta) in the body form
/// sgn(^B v_z) ^B v_x^2 with sgn(0) = +1 (ERRATA 6, the simulator's choice),
/// wind-vane yaw torque k_wv |v_xy| v_y and linear rate damping.
fn model_torque(
    p: &VehicleParams,
    vb: &Vector3<f64>,
    om: &Vector3<f64>,
    f: f64,
    rud: f64,
    ele: f64,
) -> Vector3<f64> {
    let sgn_z = if vb.z < 0.0 { -1.0 } else { 1.0 };
    let q = sgn_z * vb.x * vb.x;
    let f2 = f * f;
    let kt = p.tail_velocity_torque_n_m_s2_per_m2_rad;
    let kf = p.tail_flap_torque_n_m_per_hz2_rad;
    let c = p.rate_damping_n_m_s_per_rad;
    let speed_xy = (vb.x * vb.x + vb.y * vb.y).sqrt();
    Vector3::new(
        -(kt[0] * q + kf[0] * f2) * rud - c[0] * om.x,
        -(kt[1] * q + kf[1] * f2) * ele - c[1] * om.y,
        -(kt[2] * q + kf[2] * f2) * rud - c[2] * om.z
            + p.wind_vane_n_m_s2_per_m2_rad * speed_xy * vb.y,
    )
}

#[test]
fn analytic_derivatives_match_finite_differences() {
    let tr = wiggly();
    let p = VehicleParams::default();
    let h = 1e-5;
    for &t in &[0.3, 0.9, 1.4, 2.2, 2.7] {
        let s = sample_at(&tr, t, &p, 0.0);
        let sp = sample_at(&tr, t + h, &p, s.heading_rad);
        let sm = sample_at(&tr, t - h, &p, s.heading_rad);
        assert!(!s.heading_held && !s.non_positive_thrust && !s.degenerate_attitude);
        let d = |a: f64, b: f64| (a - b) / (2.0 * h);
        close(
            d(sp.heading_rad, sm.heading_rad),
            s.heading_rate_rad_per_s,
            1e-7,
            "psi_dot",
        );
        close(
            d(sp.heading_rate_rad_per_s, sm.heading_rate_rad_per_s),
            s.heading_acceleration_rad_per_s2,
            1e-6,
            "psi_ddot",
        );
        close_v(
            &((sp.vertical_velocity - sm.vertical_velocity) / (2.0 * h)),
            &s.vertical_acceleration,
            1e-7,
            "vertical acceleration",
        );
        close(
            d(sp.flap_frequency_hz, sm.flap_frequency_hz),
            s.flap_frequency_rate_hz_per_s,
            1e-6,
            "f_dot",
        );
        // Body rate from the attitude alone: [omega]x = R^T R_dot.
        let r = s.attitude.to_rotation_matrix().into_inner();
        let rd = (sp.attitude.to_rotation_matrix().into_inner()
            - sm.attitude.to_rotation_matrix().into_inner())
            / (2.0 * h);
        let w = r.transpose() * rd;
        let om_fd = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        close_v(&om_fd, &s.angular_velocity, 1e-7, "omega");
        close_v(
            &((sp.angular_velocity - sm.angular_velocity) / (2.0 * h)),
            &s.angular_acceleration,
            1e-6,
            "omega_dot",
        );
        // the skew part is skew: the attitude derivative is a rotation rate
        assert!((w + w.transpose()).norm() < 1e-7);
    }
}

#[test]
fn reduced_attitude_is_unit_and_is_r_transpose_e3() {
    let tr = wiggly();
    let p = VehicleParams::default();
    let out = evaluate(&tr, &Sampling::new(50.0), &p, &FlatnessOptions::default()).unwrap();
    for s in &out.samples {
        close(s.reduced_attitude.norm(), 1.0, 1e-14, "|Gamma|");
        close(
            (s.attitude.quaternion().norm() - 1.0).abs(),
            0.0,
            1e-14,
            "|q|",
        );
        let g = s.attitude.inverse_transform_vector(&Vector3::z());
        close_v(&g, &s.reduced_attitude, 1e-13, "Gamma = R^T e3");
        // R = R(psi) R(q_e): R(psi)^T R maps Gamma to e3 by the shortest arc,
        // whose axis Gamma x e3 is horizontal -> its rotation has no z part.
        let qpsi = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), s.heading_rad);
        let qe = qpsi.inverse() * s.attitude;
        assert!(
            qe.quaternion().k.abs() < 1e-14,
            "q_e has a yaw part: {qe:?}"
        );
        assert!(qe.quaternion().w >= 0.0, "s_e = +1");
        close_v(
            &qe.transform_vector(&s.reduced_attitude),
            &Vector3::z(),
            1e-13,
            "q_e Gamma = e3",
        );
        // vertical velocity has no lateral part where the heading is defined
        if !s.heading_held {
            assert!(s.vertical_velocity.y.abs() < 1e-14);
            assert!(s.vertical_velocity.x > 0.0);
        }
    }
}

#[test]
fn force_balance_and_torque_rows_hold() {
    let tr = wiggly();
    let p = VehicleParams::default();
    let out = evaluate(&tr, &Sampling::new(20.0), &p, &FlatnessOptions::default()).unwrap();
    for s in &out.samples {
        // Translational dynamics in the inertial frame with vertical-frame drag.
        let kd = p.vertical_drag_n_s2_per_m2;
        let vv = s.vertical_velocity;
        let fd_v = Vector3::new(
            -kd[0] * vv.x * vv.x.abs(),
            -kd[1] * vv.y * vv.y.abs(),
            -kd[2] * vv.z * vv.z.abs(),
        );
        let rpsi = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), s.heading_rad);
        let thrust = s.attitude.transform_vector(&Vector3::z())
            * (p.thrust_coefficient_n_per_hz2 * s.flap_frequency_hz.powi(2));
        let acc =
            (thrust + rpsi.transform_vector(&fd_v)) / p.mass_kg - Vector3::z() * p.gravity_m_per_s2;
        close_v(&acc, &s.flat.acceleration, 1e-12, "m a = T + F_d - m g e3");
        close_v(
            &rpsi.inverse_transform_vector(&s.flat.velocity),
            &vv,
            1e-14,
            "V v",
        );
        // Rotational dynamics: roll and pitch rows balanced exactly, yaw row
        // off by the reported residual.
        let j = p.inertia();
        let om = s.angular_velocity;
        let lhs = j.component_mul(&s.angular_acceleration) + om.cross(&j.component_mul(&om));
        let vb = s.attitude.inverse_transform_vector(&s.flat.velocity);
        close_v(&vb, &s.body_velocity, 1e-14, "body velocity");
        let tau = model_torque(
            &p,
            &vb,
            &om,
            s.flap_frequency_hz,
            s.rudder_rad,
            s.elevator_rad,
        );
        close(tau.x, lhs.x, 1e-12, "roll row");
        close(tau.y, lhs.y, 1e-12, "pitch row");
        close(
            lhs.z - tau.z,
            s.yaw_torque_residual_nm,
            1e-12,
            "yaw residual",
        );
    }
}

#[test]
fn hover_balances_gravity() {
    let p = VehicleParams::default();
    let tr = Trajectory::new(vec![Segment::new(2.0, [vec![1.0], vec![2.0], vec![3.0]])]).unwrap();
    let opts = FlatnessOptions {
        initial_heading_rad: 0.7,
        ..Default::default()
    };
    let out = evaluate(&tr, &Sampling::new(4.0), &p, &opts).unwrap();
    assert_eq!(out.samples.len(), 9);
    for s in &out.samples {
        assert!(s.heading_held);
        assert_eq!(s.heading_rad, 0.7);
        close(
            s.thrust_n,
            p.mass_kg * p.gravity_m_per_s2,
            1e-15,
            "hover thrust",
        );
        close(
            s.flap_frequency_hz,
            p.hover_frequency_hz(),
            1e-14,
            "hover frequency",
        );
        assert_eq!(s.reduced_attitude, Vector3::z());
        assert_eq!(s.angular_velocity, Vector3::zeros());
        assert_eq!(s.angular_acceleration, Vector3::zeros());
        assert_eq!(
            (s.rudder_rad, s.elevator_rad, s.yaw_torque_residual_nm),
            (0.0, 0.0, 0.0)
        );
        let expect = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7);
        assert!(s.attitude.angle_to(&expect) < 1e-15);
    }
    assert!(out.feasibility.feasible);
    close(
        out.feasibility.min_flap_frequency_hz,
        p.hover_frequency_hz(),
        1e-14,
        "min f",
    );
}

#[test]
fn straight_line_at_constant_speed_is_a_steady_trim() {
    let p = VehicleParams::default();
    let v = 0.4;
    // x = 0.4 t heading along +y rotated: velocity (0.4 cos 30deg, 0.4 sin 30deg, 0)
    let (sa, ca) = (30f64.to_radians()).sin_cos();
    let tr = Trajectory::new(vec![Segment::new(
        10.0,
        [vec![0.0, v * ca], vec![0.0, v * sa], vec![0.5]],
    )])
    .unwrap();
    let out = evaluate(&tr, &Sampling::new(10.0), &p, &FlatnessOptions::default()).unwrap();
    // Closed form: thrust balances weight and the vertical-frame drag
    // k_dx v^2 along the heading: tilt forward by atan(k v^2 / (m g)).
    let drag = p.vertical_drag_n_s2_per_m2[0] * v * v;
    let w = p.mass_kg * p.gravity_m_per_s2;
    let thrust = drag.hypot(w);
    let tilt = (drag / w).atan();
    let first = out.samples[0];
    for s in &out.samples {
        close(s.heading_rad, 30f64.to_radians(), 1e-14, "heading");
        assert_eq!(
            (s.heading_rate_rad_per_s, s.heading_acceleration_rad_per_s2),
            (0.0, 0.0)
        );
        close(s.thrust_n, thrust, 1e-14, "trim thrust");
        close_v(
            &s.reduced_attitude,
            &Vector3::new(-tilt.sin(), 0.0, tilt.cos()),
            1e-14,
            "trim Gamma (nose down into the drag)",
        );
        close_v(
            &s.vertical_velocity,
            &Vector3::new(v, 0.0, 0.0),
            1e-14,
            "V v",
        );
        assert!(s.angular_velocity.norm() < 1e-14 && s.angular_acceleration.norm() < 1e-14);
        assert!(s.rudder_rad.abs() < 1e-12 && s.elevator_rad.abs() < 1e-12);
        // steady: every sample equal to the first (but the position)
        close(
            s.flap_frequency_hz,
            first.flap_frequency_hz,
            1e-15,
            "steady f",
        );
        assert!(s.attitude.angle_to(&first.attitude) < 1e-14);
    }
    close(
        first.body_velocity.x,
        v * tilt.cos(),
        1e-14,
        "body x velocity",
    );
    close(
        first.body_velocity.z,
        v * tilt.sin(),
        1e-14,
        "body z velocity",
    );
}

#[test]
fn level_circle_is_a_coordinated_turn() {
    let p = VehicleParams {
        vertical_drag_n_s2_per_m2: [0.0; 3],
        ..VehicleParams::default()
    };
    let (r, w) = (1.0, 1.2);
    let tr = circle(r, w, 1.5);
    let out = evaluate(&tr, &Sampling::new(10.0), &p, &FlatnessOptions::default()).unwrap();
    // bank angle phi with tan phi = v^2 / (r g), thrust m sqrt(g^2 + (v^2/r)^2)
    let v = r * w;
    let ac = v * v / r;
    let g = p.gravity_m_per_s2;
    let phi = (ac / g).atan();
    for s in &out.samples {
        let t = s.flat.time;
        close(
            s.heading_rad,
            w * t + std::f64::consts::FRAC_PI_2,
            1e-12,
            "heading",
        );
        close(s.heading_rate_rad_per_s, w, 1e-12, "heading rate");
        assert!(s.heading_acceleration_rad_per_s2.abs() < 1e-10);
        close(s.thrust_n, p.mass_kg * g.hypot(ac), 1e-12, "turn thrust");
        // banked into the turn (to the left): body z leans to +y_V, so Gamma_y < 0
        close_v(
            &s.reduced_attitude,
            &Vector3::new(0.0, -phi.sin(), phi.cos()),
            1e-12,
            "bank",
        );
        // steady turn: omega = psi_dot Gamma (constant), omega_dot = 0
        close_v(
            &s.angular_velocity,
            &(s.reduced_attitude * w),
            1e-11,
            "omega",
        );
        assert!(
            s.angular_acceleration.norm() < 1e-9,
            "{:?}",
            s.angular_acceleration
        );
        assert!(!s.heading_held);
    }
}

#[test]
fn heading_unwraps_and_is_held_below_threshold() {
    let p = VehicleParams::default();
    // Flying along -x with a small lateral wiggle: heading near pi, never
    // jumping by 2 pi.
    let tr = Trajectory::new(vec![Segment::new(
        4.0,
        [vec![0.0, -0.5], vec![0.0, 0.0, 0.01, -0.004], vec![1.0]],
    )])
    .unwrap();
    let out = evaluate(&tr, &Sampling::new(100.0), &p, &FlatnessOptions::default()).unwrap();
    for w in out.samples.windows(2) {
        assert!((w[1].heading_rad - w[0].heading_rad).abs() < 0.05);
    }
    assert!(
        out.samples
            .iter()
            .all(|s| (s.heading_rad.abs() - std::f64::consts::PI).abs() < 0.6)
    );
    // Rest-to-rest: held at the start (caller's heading) and at the end (last
    // defined heading).
    let tr = Trajectory::new(vec![Segment::new(
        2.0,
        // y = 3 t^2 - 2 t^3 over [0, 1] scaled to 2 s: v(0) = v(2) = 0
        [vec![0.0], vec![0.0, 0.0, 0.75, -0.25], vec![1.0]],
    )])
    .unwrap();
    let opts = FlatnessOptions {
        initial_heading_rad: -0.3,
        heading_hold_speed_m_per_s: 1e-3,
    };
    let out = evaluate(&tr, &Sampling::new(1000.0), &p, &opts).unwrap();
    let s0 = &out.samples[0];
    assert!(s0.heading_held && s0.heading_rad == -0.3);
    let mid = &out.samples[1000];
    assert!(!mid.heading_held);
    close(
        mid.heading_rad,
        std::f64::consts::FRAC_PI_2,
        1e-12,
        "mid heading",
    );
    let last = out.samples.last().unwrap();
    assert!(last.heading_held);
    close(
        last.heading_rad,
        std::f64::consts::FRAC_PI_2,
        1e-12,
        "held heading",
    );
    // where held, the values stay finite
    for s in &out.samples {
        assert!(s.angular_acceleration.iter().all(|x| x.is_finite()));
        assert!(s.rudder_rad.is_finite() && s.elevator_rad.is_finite());
    }
}

#[test]
fn faster_than_free_fall_is_reported_infeasible() {
    let p = VehicleParams {
        vertical_drag_n_s2_per_m2: [0.0; 3],
        ..VehicleParams::default()
    };
    // hover 1 s, then z = 1 - 5 t^2 (a_z = -10 < -g) for 0.5 s
    let tr = Trajectory::new(vec![
        Segment::new(1.0, [vec![0.0], vec![0.0], vec![1.0]]),
        Segment::new(0.5, [vec![0.0], vec![0.0], vec![1.0, 0.0, -5.0]]),
    ])
    .unwrap();
    let out = evaluate(&tr, &Sampling::new(10.0), &p, &FlatnessOptions::default()).unwrap();
    assert!(!out.feasibility.feasible);
    let iv: Vec<_> = out
        .feasibility
        .intervals
        .iter()
        .filter(|i| i.kind == FeasibilityKind::NonPositiveThrust)
        .collect();
    assert_eq!(iv.len(), 1);
    close(iv[0].start_s, 1.0, 1e-12, "start");
    close(iv[0].end_s, 1.5, 1e-12, "end");
    close(
        iv[0].max_excess,
        p.mass_kg * (10.0 - p.gravity_m_per_s2),
        1e-12,
        "excess N",
    );
    // the attitude there is the degenerate fallback (thrust straight down),
    // still a finite, unit quaternion
    let s = out.samples.iter().find(|s| s.flat.time > 1.2).unwrap();
    assert!(s.non_positive_thrust && s.degenerate_attitude);
    assert!(s.attitude.quaternion().coords.iter().all(|x| x.is_finite()));
    // the flap frequency needed is below the minimum too
    assert!(
        out.feasibility
            .intervals
            .iter()
            .any(|i| i.kind == FeasibilityKind::FlapFrequencyLow)
    );
}

#[test]
fn flap_frequency_interval_has_the_right_extent_and_excess() {
    let p = VehicleParams {
        vertical_drag_n_s2_per_m2: [0.0; 3],
        ..VehicleParams::default()
    };
    // hover 1 s, then a_z = +10 for 1 s, then hover again
    let tr = Trajectory::new(vec![
        Segment::new(1.0, [vec![0.0], vec![0.0], vec![0.0]]),
        Segment::new(1.0, [vec![0.0], vec![0.0], vec![0.0, 0.0, 5.0]]),
        Segment::new(1.0, [vec![0.0], vec![0.0], vec![5.0]]),
    ])
    .unwrap();
    let out = evaluate(&tr, &Sampling::new(10.0), &p, &FlatnessOptions::default()).unwrap();
    let f_high = p.hover_frequency_hz() * ((10.0 + p.gravity_m_per_s2) / p.gravity_m_per_s2).sqrt();
    assert!(f_high > p.flap_frequency_max_hz);
    assert_eq!(
        out.feasibility.intervals.len(),
        1,
        "{:?}",
        out.feasibility.intervals
    );
    let iv = out.feasibility.intervals[0];
    assert_eq!(iv.kind, FeasibilityKind::FlapFrequencyHigh);
    close(iv.start_s, 1.0, 1e-12, "start");
    close(
        iv.end_s,
        1.9,
        1e-12,
        "end (the joint at 2 s belongs to the hover)",
    );
    close(
        iv.max_excess,
        f_high - p.flap_frequency_max_hz,
        1e-12,
        "excess",
    );
    close(
        out.feasibility.max_flap_frequency_hz,
        f_high,
        1e-12,
        "max f",
    );
}

#[test]
fn sampling_includes_the_end_and_validates() {
    let tr = wiggly();
    let p = VehicleParams::default();
    let o = FlatnessOptions::default();
    let out = evaluate(&tr, &Sampling::new(7.0), &p, &o).unwrap();
    // 3 s at 7 Hz: k = 0..=21 regular (21/7 = 3 exactly), end merged
    assert_eq!(out.samples.len(), 22);
    assert_eq!(out.samples.last().unwrap().flat.time, 3.0);
    let out = evaluate(&tr, &Sampling::new(2.5), &p, &o).unwrap();
    // 0, 0.4, ..., 2.8, then 3.0
    assert_eq!(out.samples.len(), 9);
    close(out.samples[7].flat.time, 2.8, 1e-15, "t7");
    assert_eq!(out.samples[8].flat.time, 3.0);
    let s = Sampling {
        rate_hz: 10.0,
        start_s: Some(1.0),
        end_s: Some(1.0),
    };
    assert_eq!(evaluate(&tr, &s, &p, &o).unwrap().samples.len(), 1);
    assert_eq!(
        evaluate(&tr, &Sampling::new(0.0), &p, &o)
            .unwrap_err()
            .field,
        "sampling.rate_hz"
    );
    assert_eq!(
        evaluate(&tr, &Sampling::new(f64::NAN), &p, &o)
            .unwrap_err()
            .field,
        "sampling.rate_hz"
    );
    let bad_end = Sampling {
        end_s: Some(3.5),
        ..Sampling::new(10.0)
    };
    assert_eq!(
        evaluate(&tr, &bad_end, &p, &o).unwrap_err().field,
        "sampling.end_s"
    );
    let bad_start = Sampling {
        start_s: Some(-1.0),
        ..Sampling::new(10.0)
    };
    assert_eq!(
        evaluate(&tr, &bad_start, &p, &o).unwrap_err().field,
        "sampling.start_s"
    );
    let bad_opts = FlatnessOptions {
        heading_hold_speed_m_per_s: -1.0,
        ..o
    };
    assert_eq!(
        evaluate(&tr, &Sampling::new(1.0), &p, &bad_opts)
            .unwrap_err()
            .field,
        "heading_hold_speed_m_per_s"
    );
    // huge counts saturate instead of overflowing
    assert_eq!(Sampling::new(1e300).count(0.0, 3.0), u64::MAX);
}

#[test]
fn quaternion_is_continuous_through_a_full_turn() {
    let p = VehicleParams::default();
    let tr = circle(1.0, 2.0, 3.5); // 7 rad of heading
    let out = evaluate(&tr, &Sampling::new(200.0), &p, &FlatnessOptions::default()).unwrap();
    for w in out.samples.windows(2) {
        let (a, b) = (w[0].attitude.quaternion(), w[1].attitude.quaternion());
        let d: Quaternion<f64> = a - b;
        assert!(d.norm() < 0.02, "jump {d:?}");
    }
    let span = out.samples.last().unwrap().heading_rad - out.samples[0].heading_rad;
    close(span, 7.0, 1e-9, "unwrapped heading span");
}
