//! SimulateFlight's and StreamSimulation's messages: the request to a
//! [`FlightConfig`] ([`flight_config_from_pb`]), and a [`FlightReport`] on
//! the wire: trace samples ([`trace_sample_to_pb`]), the unary answer
//! ([`response_to_pb`]) and the stream's last message ([`summary_to_pb`]).

use std::sync::Arc;

use super::{opt_vec3_from_pb, quat_to_pb, required_trajectory, tracking_report_to_pb, vec3_to_pb};
use crate::api::{ServiceContext, pb};
use crate::control::Mode;
use crate::control::flight::{Disturbances, FlightConfig, FlightReport, Rates};
use crate::error::InvalidInput;
use crate::vehicle::VehicleParams;

/// A controller mode on the wire.
pub fn mode_to_pb(m: Mode) -> pb::ControlMode {
    match m {
        Mode::Stabilising => pb::ControlMode::Stabilising,
        Mode::Tracking => pb::ControlMode::Tracking,
        Mode::Holding => pb::ControlMode::Holding,
        Mode::Failsafe => pb::ControlMode::Failsafe,
    }
}

/// Vehicle parameters of request field `field` over `base`.
fn vehicle_field(
    field: &str,
    v: Option<&pb::VehicleParameters>,
    base: &VehicleParams,
) -> Result<VehicleParams, InvalidInput> {
    super::vehicle_from_pb(v, base).map_err(|e| e.within(field))
}

/// The closed-loop configuration of a SimulateFlight request, its fields
/// validated (`max_segments` and the defaults from `ctx`; not the
/// published limits on duration and trace: `crate::api::simulation::flight_for`).
pub fn flight_config_from_pb(
    req: &pb::SimulateFlightRequest,
    ctx: &ServiceContext,
) -> Result<FlightConfig, InvalidInput> {
    let traj = required_trajectory("trajectory", req.trajectory.as_ref())?;
    if traj.segments().len() > ctx.limits.max_segments {
        return Err(InvalidInput::new(
            "trajectory.segments",
            format!(
                "{} segments exceed the limit {}",
                traj.segments().len(),
                ctx.limits.max_segments
            ),
        ));
    }
    let mut cfg = FlightConfig::new(Arc::new(traj));
    cfg.gains = super::gains_from_pb(req.gains.as_ref()).map_err(|e| e.within("gains"))?;
    cfg.model = vehicle_field("vehicle", req.vehicle.as_ref(), &ctx.default_vehicle)?;
    cfg.truth = match &req.simulated_vehicle {
        None => None,
        Some(v) => Some(vehicle_field("simulated_vehicle", Some(v), &cfg.model)?),
    };
    if let Some(d) = &req.disturbances {
        cfg.disturbances = Disturbances {
            wind_m_per_s: opt_vec3_from_pb("disturbances.wind_m_per_s", d.wind_m_per_s.as_ref())?
                .unwrap_or_default(),
            gust_amplitude_m_per_s: d.gust_amplitude_m_per_s,
            gust_time_constant_s: d.gust_time_constant_s,
            parameter_mismatch: d.parameter_mismatch,
            position_noise_m: d.position_noise_m,
            attitude_noise_rad: d.attitude_noise_rad,
            latency_s: d.latency_s,
        };
        cfg.disturbances
            .validate()
            .map_err(|e| e.within("disturbances"))?;
    }
    if let Some(r) = &req.rates {
        let def = Rates::default();
        cfg.rates = Rates {
            simulator_hz: r.simulator_hz.unwrap_or(def.simulator_hz),
            control_hz: r.control_hz.unwrap_or(def.control_hz),
            motion_capture_hz: r.motion_capture_hz.unwrap_or(def.motion_capture_hz),
        };
    }
    cfg.rates.validate().map_err(|e| e.within("rates"))?;
    cfg.seed = req.seed;
    if let Some(s) = req.stabilise_duration_s {
        cfg.stabilise_s = crate::error::require_non_negative("stabilise_duration_s", s)?;
    }
    if let Some(s) = req.hold_duration_s {
        cfg.hold_s = crate::error::require_non_negative("hold_duration_s", s)?;
    }
    if let Some(p) = opt_vec3_from_pb("initial_position_m", req.initial_position_m.as_ref())? {
        cfg.initial_position = p;
    }
    if let Some(v) = opt_vec3_from_pb(
        "initial_velocity_m_per_s",
        req.initial_velocity_m_per_s.as_ref(),
    )? {
        cfg.initial_velocity = v;
    }
    cfg.origin_policy = super::origin_policy_from_pb(req.origin_policy)?;
    cfg.trace_rate_hz = crate::error::require_non_negative("trace_rate_hz", req.trace_rate_hz)?;
    if cfg.trace_rate_hz > cfg.rates.simulator_hz {
        return Err(InvalidInput::new(
            "trace_rate_hz",
            "must not exceed rates.simulator_hz",
        ));
    }
    Ok(cfg)
}

/// One trace sample on the wire.
pub fn trace_sample_to_pb(t: &crate::control::flight::TraceSample) -> pb::TraceSample {
    pb::TraceSample {
        time_s: t.time_s,
        position_m: Some(vec3_to_pb(&t.position)),
        reference_m: Some(vec3_to_pb(&t.reference)),
        attitude: Some(quat_to_pb(&t.attitude)),
        mode: mode_to_pb(t.mode) as i32,
        flap_frequency_hz: t.flap_hz,
        rudder_rad: t.rudder_rad,
        elevator_rad: t.elevator_rad,
    }
}

/// The outcome of a flight report on the wire: status and reason.
pub fn status_to_pb(r: &FlightReport) -> (pb::SimulationStatus, String) {
    match &r.diverged {
        Some(why) => (pb::SimulationStatus::Diverged, why.clone()),
        None => (pb::SimulationStatus::Completed, String::new()),
    }
}

/// A flight report on the wire. Deterministic: the wall-clock time goes to
/// the response header `crate::api::simulation::WALL_TIME_HEADER`, not into the body.
pub fn response_to_pb(r: &FlightReport) -> pb::SimulateFlightResponse {
    let (status, reason) = status_to_pb(r);
    pb::SimulateFlightResponse {
        report: Some(tracking_report_to_pb(&r.stats)),
        trace: r.trace.iter().map(trace_sample_to_pb).collect(),
        reason,
        status: status as i32,
        stopped_at_s: r.simulated_s,
    }
}

/// StreamSimulation's last message for a report: SimulateFlight's answer
/// without the trace, and the number of trace samples.
pub fn summary_to_pb(r: &FlightReport) -> pb::SimulationSummary {
    let (status, reason) = status_to_pb(r);
    pb::SimulationSummary {
        status: status as i32,
        reason,
        report: Some(tracking_report_to_pb(&r.stats)),
        stopped_at_s: r.simulated_s,
        sample_count: r.trace.len() as u64,
    }
}
