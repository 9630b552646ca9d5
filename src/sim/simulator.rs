//! The fixed-step RK4 simulator.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use thiserror::Error;

use crate::error::InvalidInput;
use crate::vehicle::VehicleParams;

use super::config::{DragModel, ModelOptions, SimConfig, mismatched_params};
use super::state::{ActuatorCommand, SimState, Trim, trim_hover};

/// RNG stream of the parameter-mismatch draw.
const STREAM_MISMATCH: u64 = 1;
/// RNG stream of the gusts.
const STREAM_GUST: u64 = 2;

/// Why a step could not be taken.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A command entry was NaN or infinite (the state is left unchanged).
    #[error("actuator command {field} is not finite: {value}")]
    NonFiniteCommand {
        /// `flap_hz`, `rudder_rad` or `elevator_rad`.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// The integration produced a non-finite state (the state is left at the
    /// last finite value).
    #[error("the simulated state became non-finite at t = {time_s} s")]
    NonFiniteState {
        /// Time of the failed step's start, s.
        time_s: f64,
    },
}

/// Rigid-body part of the state, integrated by RK4 (quaternion not
/// normalised inside a step).
#[derive(Clone, Copy)]
struct Rigid {
    p: Vector3<f64>,
    v: Vector3<f64>,
    q: Quaternion<f64>,
    w: Vector3<f64>,
}

impl Rigid {
    #[inline]
    fn add_scaled(&self, d: &Rigid, h: f64) -> Rigid {
        Rigid {
            p: self.p + d.p * h,
            v: self.v + d.v * h,
            q: self.q + d.q * h,
            w: self.w + d.w * h,
        }
    }
}

/// Actuator positions (f, theta_rud, theta_ele) at one instant.
#[derive(Clone, Copy)]
struct Actuators {
    flap: f64,
    rudder: f64,
    elevator: f64,
}

/// Gauss-Markov gust state.
#[derive(Debug, Clone)]
struct Gust {
    value: Vector3<f64>,
    a: f64,
    b: f64,
    vertical: bool,
    rng: ChaCha8Rng,
}

impl Gust {
    fn new(config: &SimConfig) -> Self {
        let std = config.wind.gust_std_m_per_s;
        let a = (-config.dt_s / config.wind.gust_time_constant_s).exp();
        let b = std * (1.0 - a * a).sqrt();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(STREAM_GUST);
        let mut g = Self {
            value: Vector3::zeros(),
            a,
            b,
            vertical: config.wind.vertical_gusts,
            rng,
        };
        if std > 0.0 {
            g.value = Vector3::new(g.normal(), g.normal(), g.normal()) * std;
            if !g.vertical {
                g.value.z = 0.0;
            }
        }
        g
    }

    #[inline]
    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    #[inline]
    fn advance(&mut self) {
        if self.b == 0.0 {
            return;
        }
        let n = Vector3::new(self.normal(), self.normal(), self.normal());
        self.value = self.value * self.a + n * self.b;
        if !self.vertical {
            self.value.z = 0.0;
        }
    }
}

/// The FWAV simulator: the full rigid-body model of eq. (ConDynamics) with
/// the added yaw terms, integrated with fixed-step RK4. See the module docs
/// for the equations, the stepping API and an example.
#[derive(Debug, Clone)]
pub struct Simulator {
    params: VehicleParams,
    config: SimConfig,
    state: SimState,
    step_index: u64,
    steps_per_control: u64,
    held: ActuatorCommand,
    gust: Gust,
    inertia: Vector3<f64>,
    inv_inertia: Vector3<f64>,
    inv_mass: f64,
    /// Actuator decay factors over half a step and a full step:
    /// `exp(-dt / (2 tau))`, `exp(-dt / tau)` for (flap, rudder, elevator).
    decay_half: [f64; 3],
    decay_full: [f64; 3],
}

impl Simulator {
    /// A simulator of the vehicle `params` (the *nominal* parameters: with
    /// `config.parameter_mismatch > 0` the simulated vehicle is
    /// [`mismatched_params`] of them, drawn from `config.seed`), started at
    /// `initial` (time 0). The held command starts as the initial actuator
    /// positions (saturated).
    ///
    /// Errors name the offending field: `vehicle.*` for parameters, the
    /// [`SimConfig::validate`] paths for the configuration, `initial_state.*`
    /// for the state.
    pub fn new(
        params: &VehicleParams,
        config: SimConfig,
        initial: SimState,
    ) -> Result<Self, InvalidInput> {
        params.validate()?;
        config.validate()?;
        initial.validate().map_err(|e| e.within("initial_state"))?;
        let true_params = if config.parameter_mismatch > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            rng.set_stream(STREAM_MISMATCH);
            mismatched_params(params, config.parameter_mismatch, &mut rng)
        } else {
            params.clone()
        };
        let held = ActuatorCommand::new(initial.flap_hz, initial.rudder_rad, initial.elevator_rad)
            .saturated(&true_params);
        let mut state = initial;
        if !config.model.actuator_dynamics {
            state.flap_hz = held.flap_hz;
            state.rudder_rad = held.rudder_rad;
            state.elevator_rad = held.elevator_rad;
        }
        let taus = [
            true_params.flap_time_constant_s,
            true_params.rudder_time_constant_s,
            true_params.elevator_time_constant_s,
        ];
        let decay = |h: f64| taus.map(|tau| (-h / tau).exp());
        Ok(Self {
            inertia: true_params.inertia(),
            inv_inertia: true_params.inertia().map(|j| 1.0 / j),
            inv_mass: 1.0 / true_params.mass_kg,
            decay_half: decay(0.5 * config.dt_s),
            decay_full: decay(config.dt_s),
            params: true_params,
            steps_per_control: config.steps_per_control(),
            gust: Gust::new(&config),
            config,
            state,
            step_index: 0,
            held,
        })
    }

    /// Hover trim of `params` at `position` (heading 0): the state and the
    /// command that hold it (see [`super::trim_hover`]).
    pub fn trim_hover(params: &VehicleParams, position: Vector3<f64>) -> Trim {
        trim_hover(params, position, 0.0)
    }

    /// The current state.
    #[inline]
    pub fn state(&self) -> &SimState {
        &self.state
    }

    /// Simulation time, s (`steps() * dt`).
    #[inline]
    pub fn time_s(&self) -> f64 {
        self.step_index as f64 * self.config.dt_s
    }

    /// Number of steps taken.
    #[inline]
    pub fn steps(&self) -> u64 {
        self.step_index
    }

    /// Integration step, s.
    #[inline]
    pub fn dt_s(&self) -> f64 {
        self.config.dt_s
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The simulated ("true") vehicle parameters (after mismatch).
    pub fn vehicle(&self) -> &VehicleParams {
        &self.params
    }

    /// The command currently held (saturated), i.e. acting on the actuators.
    #[inline]
    pub fn held_command(&self) -> &ActuatorCommand {
        &self.held
    }

    /// Whether the next [`Simulator::step`] latches its command (a control
    /// instant of the zero-order hold). Always true without a control period.
    #[inline]
    pub fn control_due(&self) -> bool {
        self.step_index.is_multiple_of(self.steps_per_control)
    }

    /// The wind acting during the next step (steady + gust), m/s, inertial.
    #[inline]
    pub fn wind(&self) -> Vector3<f64> {
        self.config.wind.steady_m_per_s + self.gust.value
    }

    /// Replaces the state (e.g. to restart from a trim); time and the held
    /// command are kept.
    pub fn set_state(&mut self, state: SimState) -> Result<(), InvalidInput> {
        state.validate().map_err(|e| e.within("state"))?;
        self.state = state;
        Ok(())
    }

    /// Advances one step of `dt_s`.
    ///
    /// If a control instant is due ([`Simulator::control_due`]) `cmd` is
    /// saturated and latched; otherwise it is ignored and the held command
    /// acts (zero-order hold). Then the rigid body is integrated with RK4
    /// (actuators exact, see the module docs), the quaternion renormalised,
    /// and the gust advanced. Allocation-free.
    pub fn step(&mut self, cmd: &ActuatorCommand) -> Result<(), SimError> {
        if self.control_due() {
            for (field, value) in [
                ("flap_hz", cmd.flap_hz),
                ("rudder_rad", cmd.rudder_rad),
                ("elevator_rad", cmd.elevator_rad),
            ] {
                if !value.is_finite() {
                    return Err(SimError::NonFiniteCommand { field, value });
                }
            }
            self.held = cmd.saturated(&self.params);
        }
        let h = self.config.dt_s;
        let wind = self.wind();
        let x0 = Rigid {
            p: self.state.position,
            v: self.state.velocity,
            q: *self.state.attitude.quaternion(),
            w: self.state.angular_velocity,
        };
        // Actuator positions at the start of the step: the state's (they
        // are continuous), or with ideal actuators the command latched just
        // now (they jump to it at the control instant; taking the state's
        // value, the previous command, in the first RK4 stage would be an
        // O(dt) input error at every command change).
        let a0 = if self.config.model.actuator_dynamics {
            Actuators {
                flap: self.state.flap_hz,
                rudder: self.state.rudder_rad,
                elevator: self.state.elevator_rad,
            }
        } else {
            Actuators {
                flap: self.held.flap_hz,
                rudder: self.held.rudder_rad,
                elevator: self.held.elevator_rad,
            }
        };
        let a_half = self.actuators_after(&a0, &self.decay_half);
        let a_end = self.actuators_after(&a0, &self.decay_full);

        let k1 = self.derivative(&x0, &a0, &wind);
        let k2 = self.derivative(&x0.add_scaled(&k1, 0.5 * h), &a_half, &wind);
        let k3 = self.derivative(&x0.add_scaled(&k2, 0.5 * h), &a_half, &wind);
        let k4 = self.derivative(&x0.add_scaled(&k3, h), &a_end, &wind);
        let sixth = h / 6.0;
        let p = x0.p + (k1.p + (k2.p + k3.p) * 2.0 + k4.p) * sixth;
        let v = x0.v + (k1.v + (k2.v + k3.v) * 2.0 + k4.v) * sixth;
        let q = x0.q + (k1.q + (k2.q + k3.q) * 2.0 + k4.q) * sixth;
        let w = x0.w + (k1.w + (k2.w + k3.w) * 2.0 + k4.w) * sixth;

        let finite = p
            .iter()
            .chain(v.iter())
            .chain(w.iter())
            .all(|x| x.is_finite())
            && q.coords.iter().all(|x| x.is_finite())
            && q.norm() > 0.0;
        if !finite {
            return Err(SimError::NonFiniteState {
                time_s: self.time_s(),
            });
        }
        self.state = SimState {
            position: p,
            velocity: v,
            attitude: UnitQuaternion::from_quaternion(q),
            angular_velocity: w,
            flap_hz: a_end.flap,
            rudder_rad: a_end.rudder,
            elevator_rad: a_end.elevator,
        };
        self.step_index += 1;
        self.gust.advance();
        Ok(())
    }

    /// Steps until `time_s() >= t_end - dt/2` with a constant command.
    pub fn run_until(&mut self, t_end: f64, cmd: &ActuatorCommand) -> Result<(), SimError> {
        while self.time_s() < t_end - 0.5 * self.config.dt_s {
            self.step(cmd)?;
        }
        Ok(())
    }

    /// The state derivative of the rigid body (translational and rotational
    /// accelerations) at the current state, for inspection and tests:
    /// `(velocity, acceleration (inertial), angular acceleration (body))`.
    pub fn derivatives(&self) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let x = Rigid {
            p: self.state.position,
            v: self.state.velocity,
            q: *self.state.attitude.quaternion(),
            w: self.state.angular_velocity,
        };
        let a = Actuators {
            flap: self.state.flap_hz,
            rudder: self.state.rudder_rad,
            elevator: self.state.elevator_rad,
        };
        let d = self.derivative(&x, &a, &self.wind());
        (d.p, d.v, d.w)
    }

    /// Actuator positions `s` seconds into the step, given the decay factors
    /// `exp(-s / tau)`: the exact solution of the first-order lag toward the
    /// held command (or the command itself with ideal actuators).
    #[inline]
    fn actuators_after(&self, a0: &Actuators, decay: &[f64; 3]) -> Actuators {
        let c = &self.held;
        if !self.config.model.actuator_dynamics {
            return Actuators {
                flap: c.flap_hz,
                rudder: c.rudder_rad,
                elevator: c.elevator_rad,
            };
        }
        let lag = |x0: f64, target: f64, d: f64| target + (x0 - target) * d;
        Actuators {
            flap: lag(a0.flap, c.flap_hz, decay[0]),
            rudder: lag(a0.rudder, c.rudder_rad, decay[1]),
            elevator: lag(a0.elevator, c.elevator_rad, decay[2]),
        }
    }

    /// Right-hand side of eq. (ConDynamics) plus the added terms.
    #[inline]
    fn derivative(&self, x: &Rigid, a: &Actuators, wind: &Vector3<f64>) -> Rigid {
        let p = &self.params;
        let opts: &ModelOptions = &self.config.model;
        // Rotation of the (possibly slightly non-unit) stage quaternion.
        let rot = UnitQuaternion::new_normalize(x.q);
        let air = x.v - wind;
        let u = rot.inverse_transform_vector(&air);

        // Aerodynamic force (thrust + drag), inertial.
        let force = match opts.drag {
            DragModel::Body => {
                rot.transform_vector(&(p.thrust_force_body(a.flap) + p.body_drag_force(&u)))
            }
            DragModel::Vertical => {
                let psi = crate::vehicle::heading_of_attitude(&rot);
                let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi);
                let air_v = yaw.inverse_transform_vector(&air);
                rot.transform_vector(&p.thrust_force_body(a.flap))
                    + yaw.transform_vector(&p.vertical_drag_force(&air_v))
            }
        };
        let acc = force * self.inv_mass - Vector3::new(0.0, 0.0, p.gravity_m_per_s2);

        // Torques in the body frame.
        let mut tau = p.tail_torque(&u, a.flap, a.rudder, a.elevator);
        if opts.wind_vane {
            tau += p.wind_vane_torque(&u);
        }
        if opts.rate_damping {
            tau += p.rate_damping_torque(&x.w);
        }
        let jw = self.inertia.component_mul(&x.w);
        let w_dot = (tau - x.w.cross(&jw)).component_mul(&self.inv_inertia);

        // q_dot = 1/2 q (x) (0, omega)
        let q_dot = x.q * Quaternion::from_parts(0.0, x.w) * 0.5;
        Rigid {
            p: x.v,
            v: acc,
            q: q_dot,
            w: w_dot,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::ModelOptions;

    /// A vehicle whose model is smooth everywhere (no sign-quadratic drag,
    /// no `sgn(u_z)` tail term, no wind vane), so RK4 must show its full
    /// order across command changes.
    fn smooth_vehicle() -> VehicleParams {
        VehicleParams {
            body_drag_n_s2_per_m2: [0.0; 3],
            vertical_drag_n_s2_per_m2: [0.0; 3],
            tail_velocity_torque_n_m_s2_per_m2_rad: [0.0; 3],
            wind_vane_n_m_s2_per_m2_rad: 0.0,
            ..VehicleParams::default()
        }
    }

    /// The state after 25 control periods of 20 ms, a different command in
    /// each (zero-order hold), integrated with `n` steps per period.
    fn run(n: u32, actuator_dynamics: bool) -> SimState {
        let params = smooth_vehicle();
        let period = 0.02;
        let config = SimConfig {
            dt_s: period / f64::from(n),
            control_period_s: Some(period),
            model: ModelOptions {
                actuator_dynamics,
                ..ModelOptions::FULL
            },
            ..SimConfig::default()
        };
        let mut init = trim_hover(&params, Vector3::new(0.0, 0.0, 1.0), 0.3).state;
        init.velocity = Vector3::new(0.3, 0.1, 0.05);
        init.angular_velocity = Vector3::new(0.2, -0.1, 0.3);
        let hover = params.hover_frequency_hz();
        let mut sim = Simulator::new(&params, config, init).unwrap();
        for k in 0..25 {
            let k = f64::from(k);
            let cmd = ActuatorCommand::new(
                hover + 0.4 * (1.7 * k).sin(),
                0.08 * (1.3 * k).cos(),
                -0.06 * (0.7 * k).sin(),
            );
            for _ in 0..n {
                sim.step(&cmd).unwrap();
            }
        }
        *sim.state()
    }

    fn distance(a: &SimState, b: &SimState) -> f64 {
        (a.position - b.position).norm()
            + (a.velocity - b.velocity).norm()
            + (a.angular_velocity - b.angular_velocity).norm()
            + a.attitude.angle_to(&b.attitude)
    }

    /// Observed orders of convergence for n = 1, 2, 4 steps per period
    /// against n = 64.
    fn orders(actuator_dynamics: bool) -> [f64; 2] {
        let reference = run(64, actuator_dynamics);
        let e: Vec<f64> = [1, 2, 4]
            .iter()
            .map(|&n| distance(&run(n, actuator_dynamics), &reference))
            .collect();
        [(e[0] / e[1]).log2(), (e[1] / e[2]).log2()]
    }

    #[test]
    fn ideal_actuators_keep_fourth_order_across_command_changes() {
        // With the previous command in the first stage the order was 1
        // (an O(dt) input error at each of the 25 command changes).
        let o = orders(false);
        eprintln!("ideal actuators: observed orders {o:?}");
        assert!(o.iter().all(|&p| p > 3.5), "observed orders {o:?}");
    }

    #[test]
    fn first_order_actuators_keep_fourth_order_across_command_changes() {
        let o = orders(true);
        eprintln!("first-order actuators: observed orders {o:?}");
        assert!(o.iter().all(|&p| p > 3.5), "observed orders {o:?}");
    }
}
