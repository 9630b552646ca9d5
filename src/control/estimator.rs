//! State estimator for motion-capture poses: steady-state Kalman
//! (alpha-beta) filters on the position (per inertial axis) and on the
//! attitude (multiplicative, per body axis), giving position, velocity,
//! attitude and body rate with far less lag than the ground station's
//! moving average of differences ([`crate::sim::RateSource::MovingAverage`]).
//!
//! Principal types: [`StateEstimator`] (one per flight or session; pure,
//! allocation-free, one [`StateEstimator::update`] per pose), its
//! [`EstimatorConfig`] (presets: `Default`, tuned without a model, and
//! [`EstimatorConfig::model_aided`]), the gain pair [`AlphaBeta`], and for
//! the model-aided prediction the acceleration model [`ModelAid`] and the
//! per-step [`EstimatorInput`].
//!
//! ## Model and gains
//!
//! Per axis, the constant-velocity model with piecewise-constant white
//! acceleration of std `sigma_a` over each period `T` (Bar-Shalom's
//! "discrete white noise acceleration" model):
//! `x_{k+1} = F x_k + G w_k`, `x = (p, v)`, `F = [[1, T], [0, 1]]`,
//! `G = (T^2/2, T)`, `w ~ N(0, sigma_a^2)`, measurement `z = p + n`,
//! `n ~ N(0, sigma_z^2)`. The steady-state Kalman gain is
//! `K = (alpha, beta / T)` with the tracking index
//! `lambda = sigma_a T^2 / sigma_z` and (Kalata's closed form)
//! `alpha = -(lambda^2 + 8 lambda - (lambda + 4) sqrt(lambda^2 + 8 lambda)) / 8`,
//! `beta = (lambda^2 + 4 lambda - lambda sqrt(lambda^2 + 8 lambda)) / 4`
//! ([`AlphaBeta::steady_state`]; the unit tests check it against the
//! iterated discrete Riccati equation). Each update predicts with the
//! actual time since the previous pose, then corrects with the steady-state
//! gain (exact for the fixed motion-capture period).
//!
//! Properties (tests): unbiased on a ramp (zero steady-state error for a
//! constant velocity); for a constant acceleration `a` the position lags by
//! `a T^2 (1 - alpha) / beta` (the classical alpha-beta bias); the
//! velocity noise is far below the raw difference's `sqrt(2) sigma_z / T`.
//!
//! The attitude filter is the same law on the body-frame rotation vector:
//! predict `q^- = q exp(omega T)`, innovation `r = log((q^-)^-1 q_meas)`
//! (body frame), `q = q^- exp(alpha r)`, `omega += (beta / T) r`, with its
//! own `sigma_alpha` (angular acceleration) and `sigma_att`. The body rate
//! from poses is much noisier than the velocity (0.5 deg of attitude noise
//! against angular accelerations of tens of rad/s^2); on a real vehicle the
//! body rate should come from an onboard gyro (no differentiation, kHz
//! rate, no motion-capture latency), which is why the closed loop offers
//! both ([`crate::control::flight::BodyRate`]).
//!
//! Optional latency compensation: the outputs are predicted `lead_s`
//! ahead with the estimated velocity and rate (constant-velocity
//! extrapolation; set it to the known transport latency).
//!
//! ## Model-aided prediction (Kalman filter with control input)
//!
//! With [`EstimatorConfig::model_aided`] and a [`ModelAid`] (built from the
//! controller's vehicle model, [`StateEstimator::with_model`]), the
//! position filter predicts with a known acceleration input `u` instead of
//! zero: `p^- = p + v dt + u dt^2 / 2`, `v^- = v + u dt` (`x_{k+1} = F x_k +
//! G u_k + G w_k`), where `u` is the controller's model acceleration
//! (thrust `k_tf f^2 / m` along the estimated thrust axis `R e3`, gravity,
//! the vertical-frame drag on the estimated velocity, as the disturbance
//! observer of `control::observer` uses it) plus the disturbance estimate
//! `d_hat` of that observer. The flapping frequency is the first-order
//! actuator model (time constant of the vehicle) driven by the last
//! command; both the command and `d_hat` are given with
//! [`StateEstimator::set_input`] after each controller step (held until the
//! next). A deterministic input does not change the Kalman gain, so the
//! gains are the same closed form; `w` is now only the acceleration the
//! model and `d_hat` miss, so `sigma_a` can be much lower (less noise)
//! without the constant-acceleration lag: with the right input the filter
//! is unbiased on a constant acceleration (test). The lead then predicts
//! with the input too (`p + v L + u L^2 / 2`, `v + u L`). Until the first
//! input (or without a model) the prediction is the constant-velocity one.
//!
//! With [`EstimatorConfig::attitude_model_aided`] (and
//! [`StateEstimator::with_vehicle`]) the attitude filter predicts with the
//! angular acceleration of the vehicle's torque model too
//! (`crate::vehicle` model: first-order servo models driven by the
//! commanded rudder and elevator, tail torque, wind vane and rate damping
//! on the estimated body velocity, the ground velocity since the wind is
//! unknown, and Euler's equation): `q^- = q exp((omega + alpha dt / 2) dt)`,
//! `omega^- = omega + alpha dt`. Without it (or until the first input) the
//! attitude filter keeps the constant-rate model.

use nalgebra::{UnitQuaternion, Vector3};

use crate::error::{InvalidInput, require_finite, require_non_negative, require_positive};
use crate::vehicle::VehicleParams;

/// Steady-state gains of an alpha-beta (constant-velocity Kalman) filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaBeta {
    /// Position gain, dimensionless, in (0, 1).
    pub alpha: f64,
    /// Velocity gain times the period, dimensionless, in (0, 2); the
    /// velocity correction is `beta / T` times the innovation.
    pub beta: f64,
}

impl AlphaBeta {
    /// Kalata's closed form for the tracking index
    /// `lambda = sigma_a T^2 / sigma_z` (module docs). `lambda` must be
    /// finite and > 0 (callers validate).
    pub fn steady_state(lambda: f64) -> Self {
        let l2 = lambda * lambda;
        let r = (l2 + 8.0 * lambda).sqrt();
        Self {
            alpha: -(l2 + 8.0 * lambda - (lambda + 4.0) * r) / 8.0,
            beta: (l2 + 4.0 * lambda - lambda * r) / 4.0,
        }
    }

    /// Tracking index `sigma_a T^2 / sigma_z` (acceleration std m/s^2,
    /// period s, measurement std m, or the angular equivalents).
    pub fn tracking_index(sigma_a: f64, period_s: f64, sigma_z: f64) -> f64 {
        sigma_a * period_s * period_s / sigma_z
    }
}

/// Configuration of the [`StateEstimator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// Nominal pose period (the motion-capture period), s; > 0.
    pub period_s: f64,
    /// Position measurement noise std per axis, m; > 0.
    pub position_noise_m: f64,
    /// Process noise: acceleration std per axis, m/s^2; > 0.
    pub acceleration_noise_m_per_s2: f64,
    /// Attitude measurement noise std per body axis, rad; > 0.
    pub attitude_noise_rad: f64,
    /// Process noise: angular acceleration std per body axis, rad/s^2; > 0.
    pub angular_acceleration_noise_rad_per_s2: f64,
    /// Prediction of the outputs ahead of the pose time stamp, s; >= 0
    /// (0: none; the transport latency to compensate it).
    pub lead_s: f64,
    /// Predict the position filter with the model acceleration and the
    /// disturbance estimate (module docs, "Model-aided prediction"); needs a
    /// [`ModelAid`] ([`StateEstimator::with_model`]), else ignored.
    pub model_aided: bool,
    /// Also predict the attitude filter with the vehicle's torque model
    /// (servo lags, tail, wind vane, rate damping, Euler's equation; on the
    /// ground velocity: the wind is unknown); needs `model_aided` and
    /// [`StateEstimator::with_vehicle`], else ignored.
    pub attitude_model_aided: bool,
}

impl Default for EstimatorConfig {
    /// Tuned in closed loop for the perturbed case of `flight` (100 Hz,
    /// 2 mm, 0.5 deg; `docs/control.md`, "Sensing"): `sigma_a` 20 m/s^2
    /// (tracking index 1: `alpha = 0.75`, `beta = 0.5`), `sigma_alpha`
    /// 100 rad/s^2 (`alpha = 0.77`, `beta = 0.55`), no lead.
    fn default() -> Self {
        Self {
            period_s: 0.01,
            position_noise_m: 0.002,
            acceleration_noise_m_per_s2: 20.0,
            attitude_noise_rad: 0.5_f64.to_radians(),
            angular_acceleration_noise_rad_per_s2: 100.0,
            lead_s: 0.0,
            model_aided: false,
            attitude_model_aided: false,
        }
    }
}

impl EstimatorConfig {
    /// The model-aided preset (module docs, "Model-aided prediction"),
    /// tuned in closed loop on seeds 1-6 of the perturbed case
    /// (`docs/control.md`, "Sensing"): 100 Hz, 2 mm, 0.5 deg, `sigma_a`
    /// 12 m/s^2 (only the acceleration the model and `d_hat` miss;
    /// tracking index 0.6: `alpha = 0.66`, `beta = 0.35`), the attitude
    /// filter with the torque model and `sigma_alpha` 70 rad/s^2, lead 20 ms
    /// (the perturbed case's latency).
    pub fn model_aided() -> Self {
        Self {
            acceleration_noise_m_per_s2: 12.0,
            angular_acceleration_noise_rad_per_s2: 70.0,
            lead_s: 0.02,
            model_aided: true,
            attitude_model_aided: true,
            ..Self::default()
        }
    }

    /// Checks every field (paths are the field names).
    pub fn validate(&self) -> Result<(), InvalidInput> {
        require_positive("period_s", self.period_s)?;
        require_positive("position_noise_m", self.position_noise_m)?;
        require_positive(
            "acceleration_noise_m_per_s2",
            self.acceleration_noise_m_per_s2,
        )?;
        require_positive("attitude_noise_rad", self.attitude_noise_rad)?;
        require_positive(
            "angular_acceleration_noise_rad_per_s2",
            self.angular_acceleration_noise_rad_per_s2,
        )?;
        require_non_negative("lead_s", self.lead_s)?;
        for (name, l) in [
            ("acceleration_noise_m_per_s2", self.position_gains_index()),
            (
                "angular_acceleration_noise_rad_per_s2",
                self.attitude_gains_index(),
            ),
        ] {
            require_finite(name, l)?;
            if l <= 0.0 {
                return Err(InvalidInput::new(
                    name,
                    "tracking index sigma T^2 / sigma_z underflows to 0",
                ));
            }
        }
        Ok(())
    }

    fn position_gains_index(&self) -> f64 {
        AlphaBeta::tracking_index(
            self.acceleration_noise_m_per_s2,
            self.period_s,
            self.position_noise_m,
        )
    }

    fn attitude_gains_index(&self) -> f64 {
        AlphaBeta::tracking_index(
            self.angular_acceleration_noise_rad_per_s2,
            self.period_s,
            self.attitude_noise_rad,
        )
    }

    /// Steady-state gains of the position filter.
    pub fn position_gains(&self) -> AlphaBeta {
        AlphaBeta::steady_state(self.position_gains_index())
    }

    /// Steady-state gains of the attitude filter.
    pub fn attitude_gains(&self) -> AlphaBeta {
        AlphaBeta::steady_state(self.attitude_gains_index())
    }
}

/// The controller's acceleration model used by a model-aided
/// [`StateEstimator`] (module docs): per unit mass, inertial frame, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelAid {
    /// Thrust per squared flapping frequency and unit mass `k_tf / m`,
    /// m/s^2 / Hz^2.
    pub thrust_m_per_s2_hz2: f64,
    /// Horizontal drag `V k_d,x / m` on the ground speed, 1/m.
    pub horizontal_drag_per_m: f64,
    /// Vertical drag `V k_d,z / m`, 1/m.
    pub vertical_drag_per_m: f64,
    /// Gravity, m/s^2.
    pub gravity_m_per_s2: f64,
    /// Flapping actuator time constant, s (0: the command acts at once).
    pub flap_time_constant_s: f64,
}

impl ModelAid {
    /// The model of the controller's vehicle parameters (the same terms as
    /// the controller's disturbance observer). Errors name the field.
    pub fn from_vehicle(v: &VehicleParams) -> Result<Self, InvalidInput> {
        require_positive("vehicle.mass_kg", v.mass_kg)?;
        let m = v.mass_kg;
        let aid = Self {
            thrust_m_per_s2_hz2: v.thrust_coefficient_n_per_hz2 / m,
            horizontal_drag_per_m: v.vertical_drag_n_s2_per_m2[0] / m,
            vertical_drag_per_m: v.vertical_drag_n_s2_per_m2[2] / m,
            gravity_m_per_s2: v.gravity_m_per_s2,
            flap_time_constant_s: v.flap_time_constant_s,
        };
        for (name, x) in [
            (
                "vehicle.thrust_coefficient_n_per_hz2",
                aid.thrust_m_per_s2_hz2,
            ),
            (
                "vehicle.vertical_drag_n_s2_per_m2.x",
                aid.horizontal_drag_per_m,
            ),
            (
                "vehicle.vertical_drag_n_s2_per_m2.z",
                aid.vertical_drag_per_m,
            ),
            ("vehicle.gravity_m_per_s2", aid.gravity_m_per_s2),
        ] {
            require_finite(name, x)?;
        }
        require_non_negative("vehicle.flap_time_constant_s", aid.flap_time_constant_s)?;
        Ok(aid)
    }

    /// Model acceleration, m/s^2, inertial, for the squared flapping
    /// frequency `f2` (Hz^2), thrust axis `axis` (unit, inertial) and
    /// velocity `v` (m/s): `axis k_tf f2 / m - (k_x |v_h| v_x, k_x |v_h| v_y,
    /// g + k_z |v_z| v_z)`.
    pub fn acceleration(&self, f2: f64, axis: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        let speed_h = v.x.hypot(v.y);
        let kx = self.horizontal_drag_per_m;
        axis * (self.thrust_m_per_s2_hz2 * f2)
            - Vector3::new(
                kx * speed_h * v.x,
                kx * speed_h * v.y,
                self.gravity_m_per_s2 + self.vertical_drag_per_m * v.z.abs() * v.z,
            )
    }
}

/// The input of a model-aided [`StateEstimator`], given after each
/// controller step and held until the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorInput {
    /// The flapping frequency commanded, Hz.
    pub flap_command_hz: f64,
    /// The controller's disturbance estimate `d_hat`, m/s^2, inertial.
    pub disturbance_m_per_s2: Vector3<f64>,
    /// The rudder commanded, rad (used by the attitude model only).
    pub rudder_command_rad: f64,
    /// The elevator commanded, rad (used by the attitude model only).
    pub elevator_command_rad: f64,
}

/// One estimate (at the pose time stamp plus `lead_s`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Position, m, inertial.
    pub position: Vector3<f64>,
    /// Velocity, m/s, inertial.
    pub velocity: Vector3<f64>,
    /// Attitude, body -> inertial.
    pub attitude: UnitQuaternion<f64>,
    /// Body rate, rad/s, body frame.
    pub angular_velocity: Vector3<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Filtered {
    time_s: f64,
    est: Estimate,
}

/// The model-aided part of the state: the model, the input held, and the
/// flapping frequency of the actuator model at the last pose (Hz).
#[derive(Debug, Clone, Copy)]
struct Aid {
    model: ModelAid,
    input: Option<EstimatorInput>,
    flap_hz: f64,
    /// Rudder and elevator of the servo models at the last pose, rad.
    surfaces: [f64; 2],
}

/// Steady-state Kalman estimator of position, velocity, attitude and body
/// rate from poses (module docs). Pure and allocation-free.
///
/// ```
/// use fwav::control::{EstimatorConfig, StateEstimator};
/// use nalgebra::{UnitQuaternion, Vector3};
/// let mut e = StateEstimator::new(EstimatorConfig::default()).unwrap();
/// let v = Vector3::new(0.4, 0.0, 0.0);
/// let mut last = None;
/// for k in 0..200 {
///     let t = k as f64 * 0.01;
///     last = Some(e.update(t, v * t, UnitQuaternion::identity()));
/// }
/// assert!((last.unwrap().velocity - v).norm() < 1e-6); // unbiased on a ramp
/// ```
#[derive(Debug, Clone)]
pub struct StateEstimator {
    config: EstimatorConfig,
    position_gains: AlphaBeta,
    attitude_gains: AlphaBeta,
    state: Option<Filtered>,
    aid: Option<Aid>,
    torque_model: Option<VehicleParams>,
}

impl StateEstimator {
    /// An estimator; errors name the bad field of `config`.
    pub fn new(config: EstimatorConfig) -> Result<Self, InvalidInput> {
        config.validate()?;
        Ok(Self {
            position_gains: config.position_gains(),
            attitude_gains: config.attitude_gains(),
            config,
            state: None,
            aid: None,
            torque_model: None,
        })
    }

    /// A model-aided estimator when `config.model_aided` (else the same as
    /// [`Self::new`]); errors name the bad field of `config` or `vehicle.*`.
    pub fn with_model(config: EstimatorConfig, model: ModelAid) -> Result<Self, InvalidInput> {
        let mut e = Self::new(config)?;
        if config.model_aided {
            e.aid = Some(Aid {
                model,
                input: None,
                flap_hz: 0.0,
                surfaces: [0.0; 2],
            });
        }
        Ok(e)
    }

    /// [`Self::with_model`] with the model of `vehicle`, and the torque
    /// model of `vehicle` for the attitude filter when
    /// `config.attitude_model_aided` (and `config.model_aided`). Errors name
    /// the bad field of `config` or `vehicle.*`.
    pub fn with_vehicle(
        config: EstimatorConfig,
        vehicle: &VehicleParams,
    ) -> Result<Self, InvalidInput> {
        let mut e = Self::with_model(config, ModelAid::from_vehicle(vehicle)?)?;
        if config.model_aided && config.attitude_model_aided {
            vehicle.validate_fields().map_err(|e| e.within("vehicle"))?;
            e.torque_model = Some(vehicle.clone());
        }
        Ok(e)
    }

    /// Whether the position prediction uses the model.
    pub fn is_model_aided(&self) -> bool {
        self.aid.is_some()
    }

    /// Sets the input held until the next call (model-aided estimators;
    /// ignored otherwise or when not finite). The first input also starts
    /// the actuator model at its command.
    pub fn set_input(&mut self, input: EstimatorInput) {
        let finite = input.flap_command_hz.is_finite()
            && input.rudder_command_rad.is_finite()
            && input.elevator_command_rad.is_finite()
            && input.disturbance_m_per_s2.iter().all(|c| c.is_finite());
        if let Some(aid) = self.aid.as_mut()
            && finite
        {
            if aid.input.is_none() {
                aid.flap_hz = input.flap_command_hz;
                aid.surfaces = [input.rudder_command_rad, input.elevator_command_rad];
            }
            aid.input = Some(input);
        }
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Forgets the state (the next pose re-initialises it at rest; a
    /// model-aided estimator also forgets its input).
    pub fn reset(&mut self) {
        self.state = None;
        if let Some(aid) = self.aid.as_mut() {
            aid.input = None;
        }
    }

    /// Angular acceleration of the torque model over the next `dt` at `est`
    /// (servo models advanced to its end, surfaces averaged over it; flap
    /// frequency `f_hz`), rad/s^2, body frame; zero without the torque model
    /// or an input. Advances the servo states.
    fn angular_input(&mut self, est: &Estimate, f_hz: f64, dt: f64) -> Vector3<f64> {
        let (Some(v), Some(aid)) = (self.torque_model.as_ref(), self.aid.as_mut()) else {
            return Vector3::zeros();
        };
        let Some(input) = aid.input else {
            return Vector3::zeros();
        };
        let lag = |x0: f64, cmd: f64, tau: f64| {
            let decay = if tau > 0.0 { (-dt / tau).exp() } else { 0.0 };
            cmd + (x0 - cmd) * decay
        };
        let [r0, e0] = aid.surfaces;
        let r1 = lag(r0, input.rudder_command_rad, v.rudder_time_constant_s);
        let e1 = lag(e0, input.elevator_command_rad, v.elevator_time_constant_s);
        aid.surfaces = [r1, e1];
        let u = est.attitude.inverse_transform_vector(&est.velocity);
        let w = &est.angular_velocity;
        let torque = v.aerodynamic_torque(&u, w, f_hz, 0.5 * (r0 + r1), 0.5 * (e0 + e1));
        v.angular_acceleration(w, &torque)
    }

    /// Model acceleration plus disturbance at `est` with the squared
    /// flapping frequency `f2` (zero without a model or an input).
    fn input_acceleration(&self, est: &Estimate, f2: f64) -> Vector3<f64> {
        match self.aid {
            Some(Aid {
                model,
                input: Some(input),
                ..
            }) => {
                let axis = est.attitude.transform_vector(&Vector3::z());
                model.acceleration(f2, &axis, &est.velocity) + input.disturbance_m_per_s2
            }
            _ => Vector3::zeros(),
        }
    }

    /// Processes the pose measured at `time_s` (position m inertial,
    /// attitude body -> inertial) and returns the estimate at
    /// `time_s + lead_s`. The first pose (or one not later than the
    /// previous, or any non-finite input, or a non-finite estimate) re-initialises
    /// the filter at that pose with zero rates.
    pub fn update(
        &mut self,
        time_s: f64,
        position: Vector3<f64>,
        attitude: UnitQuaternion<f64>,
    ) -> Estimate {
        let finite = time_s.is_finite()
            && position.iter().all(|c| c.is_finite())
            && attitude.coords.iter().all(|c| c.is_finite());
        let prev = match self.state {
            Some(s) if finite && time_s > s.time_s => s,
            _ => {
                let est = Estimate {
                    position,
                    velocity: Vector3::zeros(),
                    attitude,
                    angular_velocity: Vector3::zeros(),
                };
                self.state = finite.then_some(Filtered { time_s, est });
                return est;
            }
        };
        let dt = time_s - prev.time_s;
        let t = self.config.period_s;
        let (pg, ag) = (self.position_gains, self.attitude_gains);
        // Actuator model over the step (model-aided): trapezoid of f^2.
        let (f2, f_now) = match self.aid {
            Some(Aid {
                input: Some(input),
                flap_hz,
                model,
                ..
            }) => {
                let tau = model.flap_time_constant_s;
                let decay = if tau > 0.0 { (-dt / tau).exp() } else { 0.0 };
                let c = input.flap_command_hz;
                let f1 = c + (flap_hz - c) * decay;
                (0.5 * (flap_hz * flap_hz + f1 * f1), f1)
            }
            _ => (0.0, 0.0),
        };
        let u = self.input_acceleration(&prev.est, f2);
        if let Some(aid) = self.aid.as_mut() {
            aid.flap_hz = f_now;
        }
        // Position, per axis.
        let p_pred = prev.est.position + prev.est.velocity * dt + u * (0.5 * dt * dt);
        let v_pred = prev.est.velocity + u * dt;
        let r = position - p_pred;
        let p = p_pred + r * pg.alpha;
        let v = v_pred + r * (pg.beta / t);
        // Attitude, body-frame rotation vector.
        let w0 = prev.est.angular_velocity;
        let alpha_in = self.angular_input(&prev.est, f2.sqrt(), dt);
        let q_pred =
            prev.est.attitude * UnitQuaternion::from_scaled_axis((w0 + alpha_in * (0.5 * dt)) * dt);
        let ra = (q_pred.inverse() * attitude).scaled_axis();
        let q = q_pred * UnitQuaternion::from_scaled_axis(ra * ag.alpha);
        let w = w0 + alpha_in * dt + ra * (ag.beta / t);
        let est = Estimate {
            position: p,
            velocity: v,
            attitude: q,
            angular_velocity: w,
        };
        let est_finite = [p, v, w].iter().all(|x| x.iter().all(|c| c.is_finite()))
            && q.coords.iter().all(|c| c.is_finite());
        if !est_finite {
            // a diverged model prediction: restart at this pose
            self.state = None;
            return self.update(time_s, position, attitude);
        }
        self.state = Some(Filtered { time_s, est });
        let lead = self.config.lead_s;
        if lead > 0.0 {
            let mut u = self.input_acceleration(&est, f_now * f_now);
            if !u.iter().all(|c| c.is_finite()) {
                u = Vector3::zeros();
            }
            Estimate {
                position: p + v * lead + u * (0.5 * lead * lead),
                velocity: v + u * lead,
                attitude: q * UnitQuaternion::from_scaled_axis(w * lead),
                ..est
            }
        } else {
            est
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// Iterates the discrete Riccati equation of the DWNA model to its
    /// fixed point; returns the Kalman gain (K_p, K_v) and the updated
    /// covariance.
    fn riccati_gain(sigma_a: f64, t: f64, sigma_z: f64) -> ([f64; 2], [[f64; 2]; 2]) {
        let q = [[t.powi(4) / 4.0, t.powi(3) / 2.0], [t.powi(3) / 2.0, t * t]]
            .map(|row| row.map(|x| x * sigma_a * sigma_a));
        let rz = sigma_z * sigma_z;
        let mut p = [[1.0, 0.0], [0.0, 1.0]];
        let mut k = [0.0, 0.0];
        for _ in 0..100_000 {
            // Predict: F P F^T + Q.
            let m00 = p[0][0] + 2.0 * t * p[0][1] + t * t * p[1][1] + q[0][0];
            let m01 = p[0][1] + t * p[1][1] + q[0][1];
            let m11 = p[1][1] + q[1][1];
            let s = m00 + rz;
            let k_new = [m00 / s, m01 / s];
            p = [
                [(1.0 - k_new[0]) * m00, (1.0 - k_new[0]) * m01],
                [(1.0 - k_new[0]) * m01, m11 - k_new[1] * m01],
            ];
            let done = (k_new[0] - k[0]).abs() < 1e-15 && (k_new[1] - k[1]).abs() < 1e-13;
            k = k_new;
            if done {
                break;
            }
        }
        (k, p)
    }

    #[test]
    fn closed_form_gains_match_the_riccati_solution() {
        for (sigma_a, t, sigma_z) in [
            (3.0, 0.01, 0.002),
            (0.5, 0.01, 0.002),
            (100.0, 0.01, 0.5_f64.to_radians()),
            (10.0, 0.1, 0.05),
            (1.0, 0.02, 0.01),
        ] {
            let g = AlphaBeta::steady_state(AlphaBeta::tracking_index(sigma_a, t, sigma_z));
            let (k, _) = riccati_gain(sigma_a, t, sigma_z);
            assert!(
                (g.alpha - k[0]).abs() < 1e-9,
                "{sigma_a} {t}: {g:?} vs {k:?}"
            );
            assert!(
                (g.beta / t - k[1]).abs() < 1e-7 * (1.0 + k[1]),
                "{sigma_a} {t}: {} vs {}",
                g.beta / t,
                k[1]
            );
            // Kalata's identity of the steady state: beta^2 / (1 - alpha) = lambda^2.
            let l = AlphaBeta::tracking_index(sigma_a, t, sigma_z);
            assert!((g.beta * g.beta / (1.0 - g.alpha) - l * l).abs() < 1e-9 * (1.0 + l * l));
        }
    }

    fn cfg() -> EstimatorConfig {
        EstimatorConfig::default()
    }

    #[test]
    fn unbiased_on_a_ramp_and_a_constant_rotation() {
        let v = Vector3::new(0.4, -0.2, 0.1);
        let w = Vector3::new(0.3, -0.5, 1.5);
        let mut e = StateEstimator::new(cfg()).unwrap();
        let mut last = None;
        for k in 0..300 {
            let t = k as f64 * 0.01;
            last = Some(e.update(
                t,
                Vector3::new(1.0, 2.0, 3.0) + v * t,
                UnitQuaternion::from_scaled_axis(w * t),
            ));
        }
        let est = last.unwrap();
        let t = 2.99;
        assert!((est.position - (Vector3::new(1.0, 2.0, 3.0) + v * t)).norm() < 1e-9);
        assert!((est.velocity - v).norm() < 1e-8, "{}", est.velocity);
        assert!((est.angular_velocity - w).norm() < 1e-8);
        let q_true = UnitQuaternion::from_scaled_axis(w * t);
        assert!(est.attitude.angle_to(&q_true) < 1e-9);
    }

    #[test]
    fn constant_acceleration_bias_is_the_alpha_beta_formula() {
        let a = 1.0;
        let c = cfg();
        let g = c.position_gains();
        let mut e = StateEstimator::new(c).unwrap();
        let mut est = None;
        let n = 2000;
        for k in 0..=n {
            let t = k as f64 * c.period_s;
            est = Some(e.update(
                t,
                Vector3::new(0.5 * a * t * t, 0.0, 0.0),
                UnitQuaternion::identity(),
            ));
        }
        let t = n as f64 * c.period_s;
        let lag = 0.5 * a * t * t - est.unwrap().position.x;
        let expected = a * c.period_s * c.period_s * (1.0 - g.alpha) / g.beta;
        assert!((lag - expected).abs() < 1e-9, "{lag} vs {expected}");
        // Far below the moving average's: 20 taps at 100 Hz lag 0.1 s in velocity.
        let v_lag = a * t - est.unwrap().velocity.x;
        assert!(v_lag > 0.0 && v_lag < 0.05, "{v_lag}");
    }

    #[test]
    fn noise_is_reduced_and_matches_the_steady_state_covariance() {
        for sigma_a in [3.0, 20.0] {
            noise_case(EstimatorConfig {
                acceleration_noise_m_per_s2: sigma_a,
                ..cfg()
            });
        }
        // Known answer of the default (alpha 0.75, beta 0.5): the classical
        // alpha-beta variance ratios (2 a^2 + 2 b - 3 a b) / (a (4 - 2 a - b))
        // = 2/3 (position) and 2 b^2 / (a (4 - 2 a - b)) / T^2 = 1/3 / T^2.
        let g = cfg().position_gains();
        assert!((g.alpha - 0.75).abs() < 1e-12 && (g.beta - 0.5).abs() < 1e-12);
    }

    fn noise_case(c: EstimatorConfig) {
        let mut e = StateEstimator::new(c).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut n3 = || {
            Vector3::new(
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
            )
        };
        let (mut sp, mut sv, mut n) = (0.0, 0.0, 0usize);
        for k in 0..40_000 {
            let est = e.update(
                k as f64 * c.period_s,
                n3() * c.position_noise_m,
                UnitQuaternion::from_scaled_axis(n3() * c.attitude_noise_rad),
            );
            if k > 200 && k % 10 == 0 {
                sp += est.position.norm_squared();
                sv += est.velocity.norm_squared();
                n += 3;
            }
        }
        let (sp, sv) = ((sp / n as f64).sqrt(), (sv / n as f64).sqrt());
        // Measurement noise only (no process noise in the data): the steady
        // filter's output variance is the white-noise gain of
        // x_k = (I - K H) F x_{k-1} + K z_k; computed here by iterating the
        // Lyapunov recursion (independent of the estimator's code).
        let g = c.position_gains();
        let t = c.period_s;
        let (a, b) = (g.alpha, g.beta / t);
        // A = (I - K H) F = [[1-a, (1-a) t], [-b, 1 - b t]], input K sigma_z.
        let am = [[1.0 - a, (1.0 - a) * t], [-b, 1.0 - b * t]];
        let rz = c.position_noise_m.powi(2);
        let mut p = [[0.0; 2]; 2];
        for _ in 0..20_000 {
            let mut ap = [[0.0; 2]; 2];
            for i in 0..2 {
                for j in 0..2 {
                    ap[i][j] = (0..2)
                        .map(|k| (0..2).map(|l| am[i][k] * p[k][l] * am[j][l]).sum::<f64>())
                        .sum();
                }
            }
            let kk = [a, b];
            for i in 0..2 {
                for j in 0..2 {
                    ap[i][j] += kk[i] * kk[j] * rz;
                }
            }
            p = ap;
        }
        let (ep, ev) = (p[0][0].sqrt(), p[1][1].sqrt());
        assert!((sp / ep - 1.0).abs() < 0.05, "position std {sp} vs {ep}");
        assert!((sv / ev - 1.0).abs() < 0.05, "velocity std {sv} vs {ev}");
        // Variance reduction: below the raw measurement and far below the
        // raw difference sqrt(2) sigma / T.
        assert!(sp < 0.9 * c.position_noise_m, "{sp}");
        let raw_difference = 2f64.sqrt() * c.position_noise_m / t;
        assert!(sv < 0.5 * raw_difference, "{sv} vs {raw_difference}");
        if c.acceleration_noise_m_per_s2 == 20.0 {
            assert!((ep / c.position_noise_m - (2.0f64 / 3.0).sqrt()).abs() < 1e-6);
            assert!((ev * t / c.position_noise_m - (1.0f64 / 3.0).sqrt()).abs() < 1e-6);
        }
    }

    #[test]
    fn lead_extrapolates_and_bad_input_reinitialises() {
        let c = EstimatorConfig {
            lead_s: 0.02,
            ..cfg()
        };
        let mut e = StateEstimator::new(c).unwrap();
        let v = Vector3::new(0.5, 0.0, 0.0);
        let mut est = None;
        for k in 0..300 {
            let t = k as f64 * 0.01;
            est = Some(e.update(t, v * t, UnitQuaternion::identity()));
        }
        assert!((est.unwrap().position.x - 0.5 * 3.01).abs() < 1e-8);
        let nan = e.update(
            3.0,
            Vector3::new(f64::NAN, 0.0, 0.0),
            UnitQuaternion::identity(),
        );
        assert!(nan.velocity == Vector3::zeros());
        let re = e.update(
            3.01,
            Vector3::new(1.0, 0.0, 0.0),
            UnitQuaternion::identity(),
        );
        assert_eq!(re.position, Vector3::new(1.0, 0.0, 0.0));
        assert_eq!(re.velocity, Vector3::zeros());
        for (field, c) in [
            (
                "position_noise_m",
                EstimatorConfig {
                    position_noise_m: 0.0,
                    ..cfg()
                },
            ),
            (
                "lead_s",
                EstimatorConfig {
                    lead_s: -1.0,
                    ..cfg()
                },
            ),
            (
                "period_s",
                EstimatorConfig {
                    period_s: f64::NAN,
                    ..cfg()
                },
            ),
        ] {
            assert_eq!(StateEstimator::new(c).unwrap_err().field, field);
        }
    }

    fn simple_aid(tau: f64) -> ModelAid {
        ModelAid {
            thrust_m_per_s2_hz2: 0.1,
            horizontal_drag_per_m: 0.0,
            vertical_drag_per_m: 0.0,
            gravity_m_per_s2: 9.81,
            flap_time_constant_s: tau,
        }
    }

    #[test]
    fn model_aided_is_unbiased_on_a_constant_acceleration_with_the_right_input() {
        // thrust 0.1 f^2 along e3 minus g gives a_z; d_hat gives a_x, a_y
        let a = Vector3::new(1.0, -0.5, 0.5);
        let f = ((9.81 + a.z) / 0.1_f64).sqrt();
        let (p0, v0) = (Vector3::new(0.3, -0.2, 1.0), Vector3::new(0.1, 0.2, -0.1));
        let truth = |t: f64| p0 + v0 * t + a * (0.5 * t * t);
        for lead in [0.0, 0.02] {
            let c = EstimatorConfig {
                lead_s: lead,
                ..EstimatorConfig::model_aided()
            };
            let mut aided = StateEstimator::with_model(c, simple_aid(0.0)).unwrap();
            assert!(aided.is_model_aided());
            let mut plain = StateEstimator::new(EstimatorConfig {
                model_aided: false,
                ..c
            })
            .unwrap();
            let input = EstimatorInput {
                flap_command_hz: f,
                disturbance_m_per_s2: Vector3::new(a.x, a.y, 0.0),
                rudder_command_rad: 0.0,
                elevator_command_rad: 0.0,
            };
            let (mut ea, mut ep) = (None, None);
            for k in 0..=400 {
                let t = k as f64 * c.period_s;
                let q = UnitQuaternion::identity();
                ea = Some(aided.update(t, truth(t), q));
                ep = Some(plain.update(t, truth(t), q));
                // the controller sets its input after each step
                aided.set_input(input);
                plain.set_input(input); // ignored: not model-aided
            }
            let t = 4.0 + lead;
            let (ea, ep) = (ea.unwrap(), ep.unwrap());
            assert!(
                (ea.position - truth(t)).norm() < 1e-9,
                "{lead}: {}",
                ea.position
            );
            assert!(
                (ea.velocity - (v0 + a * t)).norm() < 1e-8,
                "{}",
                ea.velocity
            );
            // the plain filter keeps its classical lag a T^2 (1 - alpha) / beta
            let g = c.position_gains();
            let bias = a * (c.period_s * c.period_s * (1.0 - g.alpha) / g.beta);
            let lag = truth(4.0) - (ep.position - ep.velocity * lead);
            assert!((lag - bias).norm() < 1e-8, "{lag} vs {bias}");
            assert!(bias.norm() > 1e-4);
        }
    }

    #[test]
    fn model_aided_follows_the_actuator_model() {
        // The flapping frequency steps from the hover command to a climb
        // command through the first-order actuator (tau = 0.05 s); the
        // positions are integrated finely from the same model. The aided
        // estimate stays within the trapezoid's small error, the plain one
        // lags by the alpha-beta bias of the changing acceleration.
        let aid = simple_aid(0.05);
        let c = EstimatorConfig {
            lead_s: 0.0,
            ..EstimatorConfig::model_aided()
        };
        let mut aided = StateEstimator::with_model(c, aid).unwrap();
        let mut plain = StateEstimator::new(EstimatorConfig {
            model_aided: false,
            ..c
        })
        .unwrap();
        let hover = (9.81 / 0.1_f64).sqrt();
        let climb = (12.81 / 0.1_f64).sqrt();
        let (mut z, mut vz, mut fl) = (1.0, 0.0, hover);
        let h = 1e-5;
        let (mut worst_aided, mut worst_plain) = (0.0f64, 0.0f64);
        let q = UnitQuaternion::identity();
        for k in 0..=100 {
            let t = k as f64 * c.period_s;
            let ea = aided.update(t, Vector3::new(0.0, 0.0, z), q);
            let ep = plain.update(t, Vector3::new(0.0, 0.0, z), q);
            if k > 0 {
                worst_aided = worst_aided.max((ea.velocity.z - vz).abs());
                worst_plain = worst_plain.max((ep.velocity.z - vz).abs());
            }
            let cmd = if k < 20 { hover } else { climb };
            aided.set_input(EstimatorInput {
                flap_command_hz: cmd,
                disturbance_m_per_s2: Vector3::zeros(),
                rudder_command_rad: 0.0,
                elevator_command_rad: 0.0,
            });
            for _ in 0..1000 {
                let a = 0.1 * fl * fl - 9.81;
                z += vz * h + 0.5 * a * h * h;
                vz += a * h;
                fl += (cmd - fl) * (h / 0.05);
            }
        }
        assert!(worst_aided < 2e-3, "aided {worst_aided}");
        assert!(
            worst_plain > 10.0 * worst_aided,
            "plain {worst_plain} aided {worst_aided}"
        );
    }

    #[test]
    fn model_aid_of_the_default_vehicle_hovers_and_has_its_drag() {
        let v = VehicleParams::default();
        let aid = ModelAid::from_vehicle(&v).unwrap();
        let f = v.hover_frequency_hz();
        let a = aid.acceleration(f * f, &Vector3::z(), &Vector3::zeros());
        assert!(a.norm() < 1e-9, "{a}");
        // horizontal drag k_x |v| v / m at 1 m/s along x, opposite to it
        let a = aid.acceleration(f * f, &Vector3::z(), &Vector3::x());
        let kx = v.vertical_drag_n_s2_per_m2[0] / v.mass_kg;
        assert!((a.x + kx).abs() < 1e-12 && a.z.abs() < 1e-9);
        let bad = VehicleParams { mass_kg: 0.0, ..v };
        assert_eq!(
            ModelAid::from_vehicle(&bad).unwrap_err().field,
            "vehicle.mass_kg"
        );
    }

    #[test]
    fn attitude_model_follows_a_constant_angular_acceleration() {
        // Rudder held at 0.1 rad from rest, tail torque from the flapping
        // term only (no damping, no wind vane, fast servo): a constant roll
        // acceleration alpha = -k_flap,x f^2 theta / J_x about body x.
        let d = VehicleParams::default();
        let v = VehicleParams {
            // no yaw torque from the rudder (else the motion is not about x only)
            tail_flap_torque_n_m_per_hz2_rad: [
                d.tail_flap_torque_n_m_per_hz2_rad[0],
                d.tail_flap_torque_n_m_per_hz2_rad[1],
                0.0,
            ],
            rate_damping_n_m_s_per_rad: [0.0; 3],
            wind_vane_n_m_s2_per_m2_rad: 0.0,
            tail_velocity_torque_n_m_s2_per_m2_rad: [0.0; 3],
            rudder_time_constant_s: 1e-9,
            elevator_time_constant_s: 1e-9,
            ..d.clone()
        };
        let f = v.hover_frequency_hz();
        let rud = 0.1;
        let alpha = -v.tail_flap_torque_n_m_per_hz2_rad[0] * f * f * rud / v.inertia_kg_m2[0];
        assert!(alpha.abs() > 0.1, "{alpha}");
        let c = EstimatorConfig {
            lead_s: 0.0,
            ..EstimatorConfig::model_aided()
        };
        let mut aided = StateEstimator::with_vehicle(c, &v).unwrap();
        let mut plain = StateEstimator::with_vehicle(
            EstimatorConfig {
                attitude_model_aided: false,
                ..c
            },
            &v,
        )
        .unwrap();
        let (mut ea, mut ep) = (None, None);
        let n = 50;
        for k in 0..=n {
            let t = k as f64 * c.period_s;
            let q = UnitQuaternion::from_scaled_axis(Vector3::x() * (0.5 * alpha * t * t));
            let p = Vector3::new(0.0, 0.0, 1.0);
            ea = Some(aided.update(t, p, q));
            ep = Some(plain.update(t, p, q));
            let input = EstimatorInput {
                flap_command_hz: f,
                disturbance_m_per_s2: Vector3::zeros(),
                rudder_command_rad: rud,
                elevator_command_rad: 0.0,
            };
            aided.set_input(input);
            plain.set_input(input);
        }
        let t = n as f64 * c.period_s;
        let w_true = Vector3::x() * (alpha * t);
        let (ea, ep) = (ea.unwrap(), ep.unwrap());
        assert!(
            (ea.angular_velocity - w_true).norm() < 1e-6,
            "{} vs {w_true}",
            ea.angular_velocity
        );
        // the constant-rate filter lags
        assert!(
            (ep.angular_velocity - w_true).norm() > 1e-3,
            "{}",
            ep.angular_velocity
        );
    }

    #[test]
    fn a_diverging_model_prediction_restarts_at_the_pose() {
        let v = VehicleParams::default();
        let mut e = StateEstimator::with_vehicle(EstimatorConfig::model_aided(), &v).unwrap();
        let q = UnitQuaternion::identity();
        e.update(0.0, Vector3::zeros(), q);
        // finite but absurd: the drag of the predicted velocity overflows
        e.set_input(EstimatorInput {
            flap_command_hz: 11.0,
            disturbance_m_per_s2: Vector3::new(f64::MAX, 0.0, 0.0),
            rudder_command_rad: 0.0,
            elevator_command_rad: 0.0,
        });
        let mut restarted = false;
        for k in 1..10 {
            let p = Vector3::new(0.0, 0.0, 1.0);
            let est = e.update(0.01 * k as f64, p, q);
            assert!(
                est.position
                    .iter()
                    .chain(est.velocity.iter())
                    .all(|c| c.is_finite()),
                "{k}: {est:?}"
            );
            restarted |= est.position == p && est.velocity == Vector3::zeros();
        }
        assert!(restarted);
    }
}
