//! Motion-capture sampler: sampling rate, noise on position and attitude
//! (and optionally on the rates), sensing latency.

use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::{InvalidInput, require_non_negative, require_positive};

use super::state::SimState;

/// RNG stream of the motion-capture noise.
const STREAM_MOCAP: u64 = 3;

/// How the measured velocity and angular velocity are formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RateSource {
    /// The true velocity and body rate plus their own white noise
    /// (`velocity_noise_mps`, `angular_velocity_noise_radps`).
    #[default]
    TruthPlusNoise,
    /// Finite differences of consecutive *measured* (noisy) samples, as a
    /// motion-capture system reports them: `v = (p_k - p_{k-1}) / dt`,
    /// `omega = log(q_{k-1}^-1 q_k) / dt` (body frame). The first sample
    /// uses the true values (no previous sample).
    FiniteDifference,
}

/// Motion-capture configuration. `Default`: 100 Hz, no noise, no latency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionCaptureConfig {
    /// Sampling rate, Hz; > 0.
    pub rate_hz: f64,
    /// Position noise standard deviation per axis, m; >= 0.
    pub position_noise_m: f64,
    /// Attitude noise standard deviation per body axis (a small rotation
    /// `exp(delta)` applied on the body side), rad; >= 0.
    pub attitude_noise_rad: f64,
    /// Velocity noise per axis for [`RateSource::TruthPlusNoise`], m/s; >= 0.
    pub velocity_noise_mps: f64,
    /// Body-rate noise per axis for [`RateSource::TruthPlusNoise`], rad/s; >= 0.
    pub angular_velocity_noise_radps: f64,
    /// Latency: a sample taken at `t` is delivered at `t + latency_s`, s; >= 0.
    pub latency_s: f64,
    /// How velocities are measured.
    pub rate_source: RateSource,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for MotionCaptureConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            position_noise_m: 0.0,
            attitude_noise_rad: 0.0,
            velocity_noise_mps: 0.0,
            angular_velocity_noise_radps: 0.0,
            latency_s: 0.0,
            rate_source: RateSource::TruthPlusNoise,
            seed: 0,
        }
    }
}

impl MotionCaptureConfig {
    /// Checks every field (paths are the field names).
    pub fn validate(&self) -> Result<(), InvalidInput> {
        require_positive("rate_hz", self.rate_hz)?;
        require_non_negative("position_noise_m", self.position_noise_m)?;
        require_non_negative("attitude_noise_rad", self.attitude_noise_rad)?;
        require_non_negative("velocity_noise_mps", self.velocity_noise_mps)?;
        require_non_negative(
            "angular_velocity_noise_radps",
            self.angular_velocity_noise_radps,
        )?;
        require_non_negative("latency_s", self.latency_s)?;
        if self.latency_s * self.rate_hz > 1e6 {
            return Err(InvalidInput::new(
                "latency_s",
                format!(
                    "latency_s * rate_hz must be <= 1e6 samples in flight, got {}",
                    self.latency_s * self.rate_hz
                ),
            ));
        }
        Ok(())
    }
}

/// One motion-capture measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Time the sample was taken (the state's time), s. With latency it is
    /// delivered `latency_s` later.
    pub time_s: f64,
    /// Measured position, m, inertial.
    pub position: Vector3<f64>,
    /// Measured velocity, m/s, inertial.
    pub velocity: Vector3<f64>,
    /// Measured attitude, body -> inertial.
    pub attitude: UnitQuaternion<f64>,
    /// Measured angular velocity, rad/s, body frame.
    pub angular_velocity: Vector3<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    release_s: f64,
    m: Measurement,
}

/// Fixed-capacity FIFO (no allocation after construction).
#[derive(Debug, Clone)]
struct Ring {
    buf: Vec<Option<Pending>>,
    head: usize,
    len: usize,
}

impl Ring {
    fn with_capacity(n: usize) -> Self {
        Self {
            buf: vec![None; n.max(1)],
            head: 0,
            len: 0,
        }
    }
    fn push(&mut self, p: Pending) {
        if self.len == self.buf.len() {
            // Full: drop the oldest (cannot happen with the sized capacity).
            self.pop();
        }
        let idx = (self.head + self.len) % self.buf.len();
        self.buf[idx] = Some(p);
        self.len += 1;
    }
    fn front(&self) -> Option<&Pending> {
        if self.len == 0 {
            None
        } else {
            self.buf[self.head].as_ref()
        }
    }
    fn pop(&mut self) -> Option<Pending> {
        if self.len == 0 {
            return None;
        }
        let p = self.buf[self.head].take();
        self.head = (self.head + 1) % self.buf.len();
        self.len -= 1;
        p
    }
}

/// Samples the simulator state like a motion-capture system: at `rate_hz`,
/// with seeded Gaussian noise, delivered after `latency_s`.
///
/// Call [`MotionCapture::update`] after every simulator step with the
/// simulator time and state; it returns the measurement delivered at that
/// instant, if any. Sampling instants are `k / rate_hz`; with a simulator
/// step that does not divide the period, a sample is taken at the first step
/// at or after its instant (jitter below one step). Allocation-free after
/// construction.
///
/// ```
/// use fwav::sim::{MotionCapture, MotionCaptureConfig, Simulator, SimConfig};
/// use fwav::vehicle::VehicleParams;
/// use nalgebra::Vector3;
/// let p = VehicleParams::default();
/// let trim = Simulator::trim_hover(&p, Vector3::new(0.0, 0.0, 1.0));
/// let mut sim = Simulator::new(&p, SimConfig::default(), trim.state).unwrap();
/// let cfg = MotionCaptureConfig { latency_s: 0.02, position_noise_m: 1e-3, ..Default::default() };
/// let mut mocap = MotionCapture::new(cfg).unwrap();
/// let mut got = Vec::new();
/// got.extend(mocap.update(sim.time_s(), sim.state())); // t = 0
/// for _ in 0..100 {
///     sim.step(&trim.command).unwrap();
///     got.extend(mocap.update(sim.time_s(), sim.state()));
/// }
/// // Sampled at 0, 0.01, ..., 0.1 s; delivered 20 ms later: 0 ..= 0.08 s arrived.
/// assert_eq!(got.len(), 9);
/// assert_eq!(got[0].time_s, 0.0);
/// assert!((got[8].time_s - 0.08).abs() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct MotionCapture {
    config: MotionCaptureConfig,
    period_s: f64,
    next_sample_index: u64,
    queue: Ring,
    previous: Option<Measurement>,
    rng: ChaCha8Rng,
}

impl MotionCapture {
    /// A sampler; errors name the bad field of `config`.
    pub fn new(config: MotionCaptureConfig) -> Result<Self, InvalidInput> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(STREAM_MOCAP);
        let capacity = (config.latency_s * config.rate_hz).ceil() as usize + 2;
        Ok(Self {
            period_s: 1.0 / config.rate_hz,
            config,
            next_sample_index: 0,
            queue: Ring::with_capacity(capacity),
            previous: None,
            rng,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MotionCaptureConfig {
        &self.config
    }

    /// Feeds the state at `time_s`; returns the newest measurement whose
    /// delivery time (`sample time + latency`) has come, if any (older ones
    /// due at the same instant are superseded).
    pub fn update(&mut self, time_s: f64, state: &SimState) -> Option<Measurement> {
        let eps = 1e-9 * self.period_s;
        let due = self.next_sample_index as f64 * self.period_s;
        if time_s + eps >= due {
            let m = self.sample(time_s, state);
            self.queue.push(Pending {
                release_s: time_s + self.config.latency_s,
                m,
            });
            // Next instant strictly after this time (skip any missed).
            self.next_sample_index = ((time_s + eps) / self.period_s).floor() as u64 + 1;
        }
        let mut out = None;
        while let Some(front) = self.queue.front() {
            if front.release_s <= time_s + eps {
                out = self.queue.pop().map(|p| p.m);
            } else {
                break;
            }
        }
        out
    }

    #[inline]
    fn normal3(&mut self) -> Vector3<f64> {
        let x: f64 = StandardNormal.sample(&mut self.rng);
        let y: f64 = StandardNormal.sample(&mut self.rng);
        let z: f64 = StandardNormal.sample(&mut self.rng);
        Vector3::new(x, y, z)
    }

    /// One noisy snapshot of `state` taken at `time_s` (no latency).
    fn sample(&mut self, time_s: f64, state: &SimState) -> Measurement {
        let c = self.config;
        let position = state.position + self.normal3() * c.position_noise_m;
        let delta = self.normal3() * c.attitude_noise_rad;
        let attitude = state.attitude * UnitQuaternion::from_scaled_axis(delta);
        let (velocity, angular_velocity) = match (c.rate_source, self.previous) {
            (RateSource::FiniteDifference, Some(prev)) if time_s > prev.time_s => {
                let dt = time_s - prev.time_s;
                let v = (position - prev.position) / dt;
                let w = (prev.attitude.inverse() * attitude).scaled_axis() / dt;
                (v, w)
            }
            (RateSource::FiniteDifference, _) => (state.velocity, state.angular_velocity),
            (RateSource::TruthPlusNoise, _) => {
                let v = state.velocity + self.normal3() * c.velocity_noise_mps;
                let w = state.angular_velocity + self.normal3() * c.angular_velocity_noise_radps;
                (v, w)
            }
        };
        let m = Measurement {
            time_s,
            position,
            velocity,
            attitude,
            angular_velocity,
        };
        self.previous = Some(m);
        m
    }
}
