//! Disturbances and imperfections: determinism for a seed, gust statistics,
//! motion-capture noise statistics and latency, zero-order hold, mismatch.

use fwav::sim::{
    ActuatorCommand, Measurement, MotionCapture, MotionCaptureConfig, RateSource, SimConfig,
    SimState, Simulator, WindConfig, trim_hover,
};
use fwav::vehicle::VehicleParams;
use nalgebra::{UnitQuaternion, Vector3};

fn disturbed_config(seed: u64) -> SimConfig {
    SimConfig {
        control_period_s: Some(0.02),
        wind: WindConfig {
            steady_m_per_s: Vector3::new(0.2, -0.1, 0.0),
            gust_std_m_per_s: 0.3,
            gust_time_constant_s: 0.5,
            vertical_gusts: true,
        },
        parameter_mismatch: 0.2,
        seed,
        ..SimConfig::default()
    }
}

fn noisy_mocap(seed: u64) -> MotionCaptureConfig {
    MotionCaptureConfig {
        rate_hz: 100.0,
        position_noise_m: 1e-3,
        attitude_noise_rad: 0.01,
        velocity_noise_m_per_s: 0.02,
        angular_velocity_noise_rad_per_s: 0.05,
        latency_s: 0.015,
        rate_source: RateSource::TruthPlusNoise,
        seed,
    }
}

/// One second of open-loop flight with every disturbance on; returns the
/// final state and all delivered measurements.
fn run(seed: u64) -> (SimState, Vec<Measurement>) {
    let p = VehicleParams::default();
    let trim = trim_hover(&p, Vector3::new(0.0, 0.0, 1.0), 0.0);
    let mut sim = Simulator::new(&p, disturbed_config(seed), trim.state).unwrap();
    let mut mocap = MotionCapture::new(noisy_mocap(seed)).unwrap();
    let mut out = Vec::new();
    out.extend(mocap.update(sim.time_s(), sim.state()));
    for k in 0..1000u32 {
        let t = f64::from(k) * 1e-3;
        let cmd = ActuatorCommand::new(
            10.7 + (9.0 * t).sin(),
            0.05 * (4.0 * t).sin(),
            0.05 * (6.0 * t).cos(),
        );
        sim.step(&cmd).unwrap();
        out.extend(mocap.update(sim.time_s(), sim.state()));
    }
    (*sim.state(), out)
}

#[test]
fn same_seed_same_flight_bit_for_bit() {
    let (a, ma) = run(42);
    let (b, mb) = run(42);
    assert_eq!(a, b);
    assert_eq!(ma, mb);
    assert_eq!(ma.len(), 99); // 0..=0.98 s delivered by t = 1 s (15 ms latency)
    let (c, mc) = run(43);
    assert_ne!(a.position, c.position);
    assert_ne!(ma[10].position, mc[10].position);
}

#[test]
fn gusts_are_gauss_markov_with_the_configured_statistics() {
    // Coarse step (20 ms) to cover 400 s = 800 correlation times cheaply.
    let p = VehicleParams {
        flap_frequency_min_hz: 0.0,
        ..VehicleParams::default()
    };
    let std = 0.5;
    let tau = 0.5;
    let config = SimConfig {
        dt_s: 0.02,
        wind: WindConfig {
            steady_m_per_s: Vector3::new(1.0, 0.0, 0.0),
            gust_std_m_per_s: std,
            gust_time_constant_s: tau,
            vertical_gusts: true,
        },
        seed: 5,
        ..SimConfig::default()
    };
    let trim = trim_hover(&p, Vector3::zeros(), 0.0);
    let mut sim = Simulator::new(&p, config, trim.state).unwrap();
    let n = 20_000usize;
    let lag = (tau / config.dt_s).round() as usize; // one correlation time
    let mut g: Vec<Vector3<f64>> = Vec::with_capacity(n);
    for _ in 0..n {
        g.push(sim.wind() - config.wind.steady_m_per_s);
        sim.step(&ActuatorCommand::default()).unwrap();
    }
    for axis in 0..3 {
        let xs: Vec<f64> = g.iter().map(|v| v[axis]).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let cov = (0..n - lag)
            .map(|i| (xs[i] - mean) * (xs[i + lag] - mean))
            .sum::<f64>()
            / (n - lag) as f64;
        let rho = cov / var;
        // 800 correlation times: ~400 independent samples.
        assert!(mean.abs() < 0.1, "axis {axis}: mean {mean}");
        assert!(
            (var.sqrt() / std - 1.0).abs() < 0.12,
            "axis {axis}: std {}",
            var.sqrt()
        );
        assert!(
            (rho - (-1.0f64).exp()).abs() < 0.1,
            "axis {axis}: rho(tau) {rho}"
        );
    }
    // Horizontal-only gusts leave z calm.
    let mut c2 = config;
    c2.wind.vertical_gusts = false;
    let mut sim = Simulator::new(&p, c2, trim.state).unwrap();
    for _ in 0..100 {
        assert_eq!(sim.wind().z, 0.0);
        assert_ne!(sim.wind().x, 1.0);
        sim.step(&ActuatorCommand::default()).unwrap();
    }
}

#[test]
fn motion_capture_noise_has_the_configured_statistics() {
    let cfg = MotionCaptureConfig {
        latency_s: 0.0,
        ..noisy_mocap(9)
    };
    let mut mocap = MotionCapture::new(cfg).unwrap();
    let mut truth = SimState::at_rest(Vector3::new(1.0, 2.0, 3.0), 11.0);
    truth.attitude = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
    truth.velocity = Vector3::new(0.4, 0.0, -0.1);
    truth.angular_velocity = Vector3::new(0.5, -0.5, 1.0);
    let n = 20_000;
    let mut pos = Vec::with_capacity(n);
    let mut att = Vec::with_capacity(n);
    let mut vel = Vec::with_capacity(n);
    let mut rate = Vec::with_capacity(n);
    for k in 0..n {
        let m = mocap
            .update(k as f64 * 0.01, &truth)
            .expect("every call is a sampling instant");
        pos.push(m.position - truth.position);
        att.push((truth.attitude.inverse() * m.attitude).scaled_axis());
        vel.push(m.velocity - truth.velocity);
        rate.push(m.angular_velocity - truth.angular_velocity);
    }
    let check = |name: &str, xs: &[Vector3<f64>], sigma: f64| {
        for axis in 0..3 {
            let mean = xs.iter().map(|v| v[axis]).sum::<f64>() / n as f64;
            let sd = (xs.iter().map(|v| (v[axis] - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
            // 4 standard errors on the mean, 3 % on the std (SE 0.5 %).
            assert!(
                mean.abs() < 4.0 * sigma / (n as f64).sqrt(),
                "{name}[{axis}] mean {mean}"
            );
            assert!((sd / sigma - 1.0).abs() < 0.03, "{name}[{axis}] sd {sd}");
        }
        // Axes uncorrelated.
        let c01 = xs.iter().map(|v| v[0] * v[1]).sum::<f64>() / n as f64 / (sigma * sigma);
        assert!(c01.abs() < 0.04, "{name} corr {c01}");
    };
    check("position", &pos, cfg.position_noise_m);
    check("attitude", &att, cfg.attitude_noise_rad);
    check("velocity", &vel, cfg.velocity_noise_m_per_s);
    check(
        "angular_velocity",
        &rate,
        cfg.angular_velocity_noise_rad_per_s,
    );
}

#[test]
fn finite_difference_rates_have_the_predicted_noise() {
    let cfg = MotionCaptureConfig {
        rate_source: RateSource::FiniteDifference,
        latency_s: 0.0,
        ..noisy_mocap(3)
    };
    let mut mocap = MotionCapture::new(cfg).unwrap();
    // A vehicle moving at constant velocity and constant body rate.
    let v = Vector3::new(0.5, -0.2, 0.1);
    let w = Vector3::new(0.0, 0.0, 0.8);
    let n = 20_000;
    let mut errs = Vec::new();
    let mut rate_err = Vec::new();
    for k in 0..n {
        let t = k as f64 * 0.01;
        let mut s = SimState::at_rest(v * t, 11.0);
        s.velocity = v;
        s.attitude = UnitQuaternion::from_scaled_axis(w * t);
        s.angular_velocity = w;
        let m = mocap.update(t, &s).unwrap();
        if k > 0 {
            errs.push(m.velocity - v);
            rate_err.push(m.angular_velocity - w);
        }
    }
    // Differencing two samples of noise sigma over T: sigma sqrt(2) / T.
    let expect_v = cfg.position_noise_m * 2f64.sqrt() / 0.01;
    let expect_w = cfg.attitude_noise_rad * 2f64.sqrt() / 0.01;
    for axis in 0..3 {
        let sd = (errs.iter().map(|e| e[axis].powi(2)).sum::<f64>() / errs.len() as f64).sqrt();
        assert!(
            (sd / expect_v - 1.0).abs() < 0.05,
            "v[{axis}] {sd} vs {expect_v}"
        );
        let sdw =
            (rate_err.iter().map(|e| e[axis].powi(2)).sum::<f64>() / rate_err.len() as f64).sqrt();
        assert!(
            (sdw / expect_w - 1.0).abs() < 0.05,
            "w[{axis}] {sdw} vs {expect_w}"
        );
    }
    // Without noise the finite differences are exact for this motion.
    let mut clean = MotionCapture::new(MotionCaptureConfig {
        rate_source: RateSource::FiniteDifference,
        ..MotionCaptureConfig::default()
    })
    .unwrap();
    for k in 0..10 {
        let t = k as f64 * 0.01;
        let mut s = SimState::at_rest(v * t, 11.0);
        s.velocity = v;
        s.attitude = UnitQuaternion::from_scaled_axis(w * t);
        let m = clean.update(t, &s).unwrap();
        assert!((m.velocity - v).norm() < 1e-12);
        if k > 0 {
            assert!((m.angular_velocity - w).norm() < 1e-10);
        }
    }
}

#[test]
fn latency_delays_delivery_and_keeps_the_sample_time() {
    let p = VehicleParams::default();
    let mut s0 = trim_hover(&p, Vector3::zeros(), 0.0).state;
    s0.velocity = Vector3::new(0.0, 0.0, 1.0); // climbing: z changes over time
    let mut sim = Simulator::new(&p, SimConfig::default(), s0).unwrap();
    let latency = 0.025;
    let mut mocap = MotionCapture::new(MotionCaptureConfig {
        rate_hz: 100.0,
        latency_s: latency,
        ..MotionCaptureConfig::default()
    })
    .unwrap();
    let mut history = vec![(0.0, sim.state().position)];
    let mut delivered = Vec::new();
    assert!(mocap.update(0.0, sim.state()).is_none());
    let cmd = ActuatorCommand::new(p.hover_frequency_hz(), 0.0, 0.0);
    for _ in 0..300 {
        sim.step(&cmd).unwrap();
        history.push((sim.time_s(), sim.state().position));
        if let Some(m) = mocap.update(sim.time_s(), sim.state()) {
            delivered.push((sim.time_s(), m));
        }
    }
    assert_eq!(delivered.len(), 28); // samples 0 ..= 0.27 s arrived by 0.3 s
    for (k, (arrival, m)) in delivered.iter().enumerate() {
        assert!((m.time_s - k as f64 * 0.01).abs() < 1e-9);
        // Delivered at the first step at or after sample time + latency.
        assert!(
            *arrival >= m.time_s + latency - 1e-9 && *arrival < m.time_s + latency + 1e-3 + 1e-9
        );
        // Noise-free: equals the true state at the sample time.
        let (_, p_true) = history
            .iter()
            .find(|(t, _)| (t - m.time_s).abs() < 1e-9)
            .unwrap();
        assert_eq!(m.position, *p_true);
    }
}

#[test]
fn zero_order_hold_latches_commands_at_the_control_rate() {
    let p = VehicleParams::default();
    let trim = trim_hover(&p, Vector3::zeros(), 0.0);
    let config = SimConfig {
        control_period_s: Some(0.02),
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(&p, config, trim.state).unwrap();
    let mut latched = 0;
    for k in 0..100u32 {
        let due = sim.control_due();
        assert_eq!(due, k % 20 == 0, "step {k}");
        let cmd = ActuatorCommand::new(9.0 + f64::from(k) * 0.01, 0.0, 0.0);
        sim.step(&cmd).unwrap();
        let expected = 9.0 + f64::from(k - k % 20) * 0.01;
        assert!((sim.held_command().flap_hz - expected).abs() < 1e-12);
        latched += u32::from(due);
    }
    assert_eq!(latched, 5);
}

#[test]
fn parameter_mismatch_scales_each_coefficient_and_breaks_the_nominal_trim() {
    let p = VehicleParams::default();
    let trim = trim_hover(&p, Vector3::zeros(), 0.0);
    let config = SimConfig {
        parameter_mismatch: 0.2,
        seed: 11,
        ..SimConfig::default()
    };
    let sim = Simulator::new(&p, config, trim.state).unwrap();
    let t = sim.vehicle();
    t.validate().unwrap();
    assert_eq!(t.mass_kg, p.mass_kg);
    assert_eq!(t.gravity_m_per_s2, p.gravity_m_per_s2);
    assert_eq!(t.flap_frequency_max_hz, p.flap_frequency_max_hz);
    let ratio = |a: f64, b: f64| a / b;
    let mut ratios = vec![ratio(
        t.thrust_coefficient_n_per_hz2,
        p.thrust_coefficient_n_per_hz2,
    )];
    for i in 0..3 {
        ratios.push(ratio(t.inertia_kg_m2[i], p.inertia_kg_m2[i]));
        ratios.push(ratio(
            t.body_drag_n_s2_per_m2[i],
            p.body_drag_n_s2_per_m2[i],
        ));
        ratios.push(ratio(
            t.tail_flap_torque_n_m_per_hz2_rad[i],
            p.tail_flap_torque_n_m_per_hz2_rad[i],
        ));
    }
    ratios.push(ratio(t.flap_time_constant_s, p.flap_time_constant_s));
    for r in &ratios {
        assert!((r - 1.2).abs() < 1e-12 || (r - 0.8).abs() < 1e-12, "{r}");
    }
    assert!(ratios.iter().any(|r| *r > 1.0) && ratios.iter().any(|r| *r < 1.0));
    // Same seed, same vehicle; another seed, another draw.
    let again = Simulator::new(&p, config, trim.state).unwrap();
    assert_eq!(again.vehicle(), t);
    let other = Simulator::new(&p, SimConfig { seed: 12, ..config }, trim.state).unwrap();
    assert_ne!(other.vehicle(), t);

    // The nominal hover command now accelerates the vehicle vertically by
    // (k_true / k_nominal - 1) g.
    let (_, acc, _) = sim.derivatives();
    let expected = (ratios[0] - 1.0) * p.gravity_m_per_s2;
    assert!((acc.z - expected).abs() < 1e-12, "{} vs {expected}", acc.z);
}
