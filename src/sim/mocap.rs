//! Motion-capture sampler: sampling rate, noise on position and attitude
//! (and optionally on the rates), sensing latency.
//!
//! The rates a ground station reports are chosen by [`RateSource`]: the
//! truth plus white noise (the simulation default), raw finite differences
//! of the measured poses, or the authors' ground-station estimator
//! ([`RateSource::MovingAverage`]: finite differences of the measured poses
//! averaged over the last `N` samples; `/work/shared/data/README.md`:
//! "velocity from finite differences and a 20-tap moving average (about
//! 0.1 s lag)").
//!
//! ## Moving average of differences: lag and noise (known answers)
//!
//! With a constant sampling period `T` and differences
//! `d_j = (p_j - p_{j-1}) / T`, the `N`-tap mean is
//! `v_k = (1/N) sum_{j=k-N+1..k} d_j = (p_k - p_{k-N}) / (N T)` (the sum
//! telescopes). Hence:
//!
//! - **ramp** `p = p0 + v t`: `v_k = v` exactly (every difference is `v`);
//! - **lag**: for `p = a t^2 / 2`, `d_j = a (t_j - T/2)` and
//!   `v_k = a (t_k - N T / 2)`: the reported velocity is the true velocity
//!   `N T / 2` earlier (`N/2` samples: `(N-1)/2` from the averaging window
//!   plus `1/2` from the difference itself; 0.1 s for `N = 20` at 100 Hz),
//!   on top of any transport latency;
//! - **noise**: white position noise of std `sigma` per axis gives
//!   `(n_k - n_{k-N}) / (N T)`, std `sqrt(2) sigma / (N T)` exactly
//!   (0.0141 m/s for 2 mm, `N = 20`, 100 Hz; the raw difference, `N = 1`,
//!   has `sqrt(2) sigma / T` = 0.283 m/s). Successive outputs are
//!   correlated over `N` samples.
//!
//! The body rate is formed likewise from the body-frame rotation vectors
//! `log(q_{j-1}^-1 q_j) / T` of the measured attitudes (for small
//! per-sample rotations the same lag and, per body axis, the same noise
//! `sqrt(2) sigma_att / (N T)` hold approximately: the rotation vectors do
//! not telescope exactly). Until `N` differences exist the mean is over
//! those available; the very first sample reports the true rates.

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
    /// (`velocity_noise_m_per_s`, `angular_velocity_noise_rad_per_s`).
    #[default]
    TruthPlusNoise,
    /// Finite differences of consecutive *measured* (noisy) samples, as a
    /// motion-capture system reports them: `v = (p_k - p_{k-1}) / dt`,
    /// `omega = log(q_{k-1}^-1 q_k) / dt` (body frame). The first sample
    /// uses the true values (no previous sample).
    FiniteDifference,
    /// The authors' ground-station estimator: the finite differences of
    /// [`RateSource::FiniteDifference`] averaged over the last `taps`
    /// samples (`taps` in 1..=1000; 20 at 100 Hz in the authors' logs,
    /// [`RateSource::AUTHORS_GROUND_STATION`]). Lag `taps * T / 2`, noise std
    /// `sqrt(2) sigma / (taps T)` (module docs). `taps = 1` is
    /// `FiniteDifference`.
    MovingAverage {
        /// Number of differences averaged, 1..=1000.
        taps: usize,
    },
}

impl RateSource {
    /// The authors' ground station: a 20-tap moving average of differences.
    pub const AUTHORS_GROUND_STATION: RateSource = RateSource::MovingAverage { taps: 20 };

    /// Largest number of taps of [`RateSource::MovingAverage`].
    pub const MAX_TAPS: usize = 1000;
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
    pub velocity_noise_m_per_s: f64,
    /// Body-rate noise per axis for [`RateSource::TruthPlusNoise`], rad/s; >= 0.
    pub angular_velocity_noise_rad_per_s: f64,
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
            velocity_noise_m_per_s: 0.0,
            angular_velocity_noise_rad_per_s: 0.0,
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
        require_non_negative("velocity_noise_m_per_s", self.velocity_noise_m_per_s)?;
        require_non_negative(
            "angular_velocity_noise_rad_per_s",
            self.angular_velocity_noise_rad_per_s,
        )?;
        require_non_negative("latency_s", self.latency_s)?;
        if let RateSource::MovingAverage { taps } = self.rate_source
            && !(1..=RateSource::MAX_TAPS).contains(&taps)
        {
            return Err(InvalidInput::new(
                "rate_source.taps",
                format!("must be in 1..={}, got {taps}", RateSource::MAX_TAPS),
            ));
        }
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
    /// True angular velocity at `time_s` (what an ideal onboard gyro
    /// sampled with the pose would read), rad/s, body frame.
    pub gyro_angular_velocity: Vector3<f64>,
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
    /// Last differences (velocity, body rate) of `RateSource::MovingAverage`
    /// (capacity `taps`, allocated once).
    differences: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Next slot of `differences` to overwrite once full.
    differences_next: usize,
    rng: ChaCha8Rng,
}

impl MotionCapture {
    /// A sampler; errors name the bad field of `config`.
    pub fn new(config: MotionCaptureConfig) -> Result<Self, InvalidInput> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(STREAM_MOCAP);
        let capacity = (config.latency_s * config.rate_hz).ceil() as usize + 2;
        let taps = match config.rate_source {
            RateSource::MovingAverage { taps } => taps,
            _ => 0,
        };
        Ok(Self {
            differences: Vec::with_capacity(taps),
            differences_next: 0,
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
            (RateSource::MovingAverage { taps }, Some(prev)) if time_s > prev.time_s => {
                let dt = time_s - prev.time_s;
                let v = (position - prev.position) / dt;
                let w = (prev.attitude.inverse() * attitude).scaled_axis() / dt;
                if self.differences.len() < taps {
                    self.differences.push((v, w));
                } else {
                    self.differences[self.differences_next] = (v, w);
                    self.differences_next = (self.differences_next + 1) % taps;
                }
                let n = self.differences.len() as f64;
                let (sv, sw) = self
                    .differences
                    .iter()
                    .fold((Vector3::zeros(), Vector3::zeros()), |(a, b), (v, w)| {
                        (a + v, b + w)
                    });
                (sv / n, sw / n)
            }
            (RateSource::FiniteDifference | RateSource::MovingAverage { .. }, _) => {
                (state.velocity, state.angular_velocity)
            }
            (RateSource::TruthPlusNoise, _) => {
                let v = state.velocity + self.normal3() * c.velocity_noise_m_per_s;
                let w =
                    state.angular_velocity + self.normal3() * c.angular_velocity_noise_rad_per_s;
                (v, w)
            }
        };
        let m = Measurement {
            time_s,
            position,
            velocity,
            attitude,
            angular_velocity,
            gyro_angular_velocity: state.angular_velocity,
        };
        self.previous = Some(m);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 0.01;

    fn ma_mocap(taps: usize, position_noise_m: f64, attitude_noise_rad: f64) -> MotionCapture {
        MotionCapture::new(MotionCaptureConfig {
            position_noise_m,
            attitude_noise_rad,
            rate_source: RateSource::MovingAverage { taps },
            seed: 11,
            ..MotionCaptureConfig::default()
        })
        .unwrap()
    }

    fn state_at(position: Vector3<f64>, attitude: UnitQuaternion<f64>) -> SimState {
        let mut s = SimState::at_rest(position, 10.0);
        s.attitude = attitude;
        s
    }

    #[test]
    fn moving_average_is_exact_on_a_ramp_and_a_constant_rotation() {
        let v = Vector3::new(0.4, -0.3, 0.1);
        let w = Vector3::new(0.5, -1.0, 2.0);
        let mut m = ma_mocap(20, 0.0, 0.0);
        for k in 0..60 {
            let t = k as f64 * T;
            let mut s = state_at(v * t, UnitQuaternion::from_scaled_axis(w * t));
            // The first sample (no previous one) reports the true rates.
            s.velocity = v;
            s.angular_velocity = w;
            let got = m.update(t, &s).unwrap();
            // Every difference of a ramp (and of a rotation about a fixed
            // body axis at a constant rate) is the rate itself.
            assert!((got.velocity - v).norm() < 1e-9, "k {k}: {}", got.velocity);
            assert!(
                (got.angular_velocity - w).norm() < 1e-9,
                "k {k}: {}",
                got.angular_velocity
            );
        }
    }

    #[test]
    fn moving_average_lags_by_half_the_window() {
        // p = a t^2 / 2: the N-tap mean of differences is a (t_k - N T / 2)
        // once N differences exist (module docs), i.e. 0.1 s of lag for 20
        // taps at 100 Hz; with fewer differences the window is shorter.
        let a = 0.7;
        for taps in [1usize, 5, 20] {
            let mut m = ma_mocap(taps, 0.0, 0.0);
            for k in 0..80 {
                let t = k as f64 * T;
                let s = state_at(
                    Vector3::new(0.5 * a * t * t, 0.0, 0.0),
                    UnitQuaternion::identity(),
                );
                let got = m.update(t, &s).unwrap();
                if k >= taps {
                    let expected = a * (t - taps as f64 * T / 2.0);
                    assert!(
                        (got.velocity.x - expected).abs() < 1e-9,
                        "taps {taps} k {k}: {} vs {expected}",
                        got.velocity.x
                    );
                } else if k >= 1 {
                    let expected = a * (t - k as f64 * T / 2.0);
                    assert!((got.velocity.x - expected).abs() < 1e-9);
                }
            }
        }
    }

    /// Sample standard deviation of every `stride`-th output (independent
    /// samples for `stride >= taps`) over the three axes.
    fn noise_std(taps: usize, sigma_p: f64, sigma_a: f64, samples: usize) -> (f64, f64) {
        let mut m = ma_mocap(taps, sigma_p, sigma_a);
        let s = state_at(Vector3::new(0.0, 0.0, 1.0), UnitQuaternion::identity());
        let (mut sv, mut sw, mut n) = (0.0, 0.0, 0usize);
        for k in 0..samples * taps + taps + 1 {
            let got = m.update(k as f64 * T, &s).unwrap();
            if k > taps && k % taps == 0 {
                sv += got.velocity.norm_squared();
                sw += got.angular_velocity.norm_squared();
                n += 3;
            }
        }
        ((sv / n as f64).sqrt(), (sw / n as f64).sqrt())
    }

    #[test]
    fn moving_average_noise_is_sqrt2_sigma_over_window() {
        // Exact for positions: std = sqrt(2) sigma / (N T) (telescoping sum);
        // 3000 independent samples: the std estimate is within ~1.3 % (1 sigma).
        for taps in [1usize, 20] {
            let sigma = 0.002;
            let (sv, sw) = noise_std(taps, sigma, 0.5_f64.to_radians(), 1000);
            let expected = 2f64.sqrt() * sigma / (taps as f64 * T);
            assert!(
                (sv / expected - 1.0).abs() < 0.05,
                "taps {taps}: velocity noise {sv} vs {expected}"
            );
            // Body rate: small-angle approximation of the same formula.
            let expected_w = 2f64.sqrt() * 0.5_f64.to_radians() / (taps as f64 * T);
            assert!(
                (sw / expected_w - 1.0).abs() < 0.08,
                "taps {taps}: rate noise {sw} vs {expected_w}"
            );
        }
        // The authors' 20 taps at 100 Hz and 2 mm: 0.0141 m/s.
        let (sv, _) = noise_std(20, 0.002, 0.0, 1000);
        assert!((sv - 0.01414).abs() < 0.0007, "{sv}");
    }

    #[test]
    fn taps_are_validated() {
        for taps in [0usize, RateSource::MAX_TAPS + 1] {
            let e = MotionCapture::new(MotionCaptureConfig {
                rate_source: RateSource::MovingAverage { taps },
                ..MotionCaptureConfig::default()
            })
            .unwrap_err();
            assert_eq!(e.field, "rate_source.taps");
        }
    }
}
