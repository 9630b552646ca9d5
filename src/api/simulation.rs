//! `SimulationService`: the SimulateFlight RPC (simulator + tracking
//! controller in closed loop, in process), and the wire conversions of the
//! controller's messages (`ControllerGains`, `OriginPolicy`, `ControlMode`),
//! which the TrackControl service shares.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::control::gains_from_pb;
use super::convert::{opt_vec3_from_pb, quat_to_pb, required_trajectory, vec3_to_pb};
use super::evaluation::report_to_pb;
use super::work::{Arrival, run_blocking};
use super::{ServiceContext, convert, pb};
use crate::control::Mode;
use crate::control::flight::{
    Disturbances, FlightConfig, FlightReport, Rates, closed_loop_budgeted,
};
use crate::error::InvalidInput;
use crate::vehicle::VehicleParams;

/// Whether this build implements SimulateFlight.
pub const IMPLEMENTED: bool = true;

/// The fully qualified name of SimulateFlight (metrics label).
pub const RPC: &str = "fwav.v1.SimulationService/SimulateFlight";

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
    super::convert::vehicle_from_pb(v, base).map_err(|e| e.within(field))
}

fn opt_f64(field: &str, v: Option<f64>, default: f64) -> Result<f64, InvalidInput> {
    match v {
        None => Ok(default),
        Some(x) => crate::error::require_positive(field, x),
    }
}

/// The closed-loop configuration of a request, validated against `ctx`.
pub fn flight_from_pb(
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
    cfg.gains = gains_from_pb(req.gains.as_ref()).map_err(|e| e.within("gains"))?;
    cfg.model = vehicle_field("vehicle", req.vehicle.as_ref(), &ctx.default_vehicle)?;
    cfg.truth = match &req.simulated_vehicle {
        None => None,
        Some(v) => Some(vehicle_field("simulated_vehicle", Some(v), &cfg.model)?),
    };
    if let Some(d) = &req.disturbances {
        let nn =
            |f: &str, x: f64| crate::error::require_non_negative(&format!("disturbances.{f}"), x);
        cfg.disturbances = Disturbances {
            wind_m_per_s: opt_vec3_from_pb("disturbances.wind_m_per_s", d.wind_m_per_s.as_ref())?
                .unwrap_or_default(),
            gust_amplitude_m_per_s: nn("gust_amplitude_m_per_s", d.gust_amplitude_m_per_s)?,
            gust_time_constant_s: match d.gust_time_constant_s {
                None => None,
                Some(x) => Some(crate::error::require_positive(
                    "disturbances.gust_time_constant_s",
                    x,
                )?),
            },
            parameter_mismatch: nn("parameter_mismatch", d.parameter_mismatch)?,
            position_noise_m: nn("position_noise_m", d.position_noise_m)?,
            attitude_noise_rad: nn("attitude_noise_rad", d.attitude_noise_rad)?,
            latency_s: nn("latency_s", d.latency_s)?,
        };
        if cfg.disturbances.parameter_mismatch > 0.9 {
            return Err(InvalidInput::new(
                "disturbances.parameter_mismatch",
                format!("must be in [0, 0.9], got {}", d.parameter_mismatch),
            ));
        }
        if cfg.disturbances.latency_s > 1.0 {
            return Err(InvalidInput::new(
                "disturbances.latency_s",
                format!("must be <= 1 s, got {}", d.latency_s),
            ));
        }
    }
    let def = Rates::default();
    if let Some(r) = &req.rates {
        cfg.rates = Rates {
            simulator_hz: opt_f64("rates.simulator_hz", r.simulator_hz, def.simulator_hz)?,
            control_hz: opt_f64("rates.control_hz", r.control_hz, def.control_hz)?,
            motion_capture_hz: opt_f64(
                "rates.motion_capture_hz",
                r.motion_capture_hz,
                def.motion_capture_hz,
            )?,
        };
    }
    let r = &cfg.rates;
    if !(100.0..=10_000.0).contains(&r.simulator_hz) {
        return Err(InvalidInput::new(
            "rates.simulator_hz",
            format!("must be in [100, 10000] Hz, got {}", r.simulator_hz),
        ));
    }
    if r.control_hz > r.simulator_hz || r.motion_capture_hz > r.simulator_hz {
        let f = if r.control_hz > r.simulator_hz {
            "rates.control_hz"
        } else {
            "rates.motion_capture_hz"
        };
        return Err(InvalidInput::new(f, "must not exceed rates.simulator_hz"));
    }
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
    cfg.origin_policy = convert::origin_policy_from_pb(req.origin_policy)?;
    cfg.trace_rate_hz = crate::error::require_non_negative("trace_rate_hz", req.trace_rate_hz)?;
    if cfg.trace_rate_hz > cfg.rates.simulator_hz {
        return Err(InvalidInput::new(
            "trace_rate_hz",
            "must not exceed rates.simulator_hz",
        ));
    }
    let total = cfg.total_time_s();
    if total.is_nan() || total > ctx.limits.max_simulation_duration_s {
        return Err(InvalidInput::new(
            "trajectory",
            format!(
                "stabilise + trajectory + hold = {total} s exceeds the limit of {} s",
                ctx.limits.max_simulation_duration_s
            ),
        ));
    }
    let steps = total * cfg.rates.simulator_hz;
    if steps > 1e8 {
        return Err(InvalidInput::new(
            "rates.simulator_hz",
            format!("{steps:.0} simulator steps exceed the limit of 1e8"),
        ));
    }
    // As `control::flight` decimates: every round(simulator_hz / trace_rate_hz)
    // steps, both ends included.
    let trace = if cfg.trace_rate_hz > 0.0 {
        let every = (cfg.rates.simulator_hz / cfg.trace_rate_hz)
            .round()
            .max(1.0);
        (steps / every).floor()
    } else {
        0.0
    };
    let by_bytes = ctx.limits.items_per_response(trace_sample_max_bytes());
    let (limit, why) = if by_bytes < ctx.limits.max_recorded_samples {
        (
            by_bytes,
            "the trace samples that fit in one response of GetServerInfo.limits.max_message_bytes",
        )
    } else {
        (
            ctx.limits.max_recorded_samples,
            "GetServerInfo.limits.max_recorded_samples",
        )
    };
    if trace > 0.0 && trace + 1.0 > limit as f64 {
        return Err(InvalidInput::new(
            "trace_rate_hz",
            format!("{trace:.0} trace samples exceed the limit of {limit} ({why})"),
        ));
    }
    Ok(cfg)
}

/// Upper bound of one trace sample's encoded size inside the response,
/// bytes (every field present, plus the repeated field's tag and length).
pub fn trace_sample_max_bytes() -> usize {
    use prost::Message;
    let v = || {
        Some(pb::Vector3 {
            x: 1.5,
            y: -2.5,
            z: 3.5,
        })
    };
    let full = pb::TraceSample {
        time_s: 1.0,
        position_m: v(),
        reference_m: v(),
        attitude: Some(pb::Quaternion {
            w: 0.5,
            x: 0.5,
            y: 0.5,
            z: 0.5,
        }),
        mode: i32::MAX,
        flap_frequency_hz: 1.0,
        rudder_rad: 1.0,
        elevator_rad: 1.0,
    };
    let len = full.encoded_len();
    len + 1 + prost::encoding::encoded_len_varint(len as u64)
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
/// the response header [`WALL_TIME_HEADER`], not into the body.
pub fn response_to_pb(r: &FlightReport) -> pb::SimulateFlightResponse {
    let (status, reason) = status_to_pb(r);
    pb::SimulateFlightResponse {
        report: Some(report_to_pb(&r.stats)),
        trace: r.trace.iter().map(trace_sample_to_pb).collect(),
        reason,
        status: status as i32,
        stopped_at_s: r.simulated_s,
    }
}

/// Response header (and StreamSimulation trailer) with the wall-clock time
/// of the simulation, seconds as decimal text.
pub const WALL_TIME_HEADER: &str = "fwav-wall-time-s";

/// The SimulationService implementation.
#[derive(Debug, Clone)]
pub struct SimulationApi {
    ctx: Arc<ServiceContext>,
}

impl SimulationApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }
}

#[tonic::async_trait]
impl pb::simulation_service_server::SimulationService for SimulationApi {
    async fn simulate_flight(
        &self,
        request: Request<pb::SimulateFlightRequest>,
    ) -> Result<Response<pb::SimulateFlightResponse>, Status> {
        let arrival = Arrival::of(&request);
        let req = request.into_inner();
        if let Some(t) = &req.trajectory {
            self.ctx.limits.check_trajectory("trajectory", t)?;
        }
        let ctx = self.ctx.clone();
        let answer = run_blocking(&self.ctx, RPC, arrival, move |budget| {
            let cfg = flight_from_pb(&req, &ctx)?;
            drop(req);
            let t0 = std::time::Instant::now();
            let report = closed_loop_budgeted(&cfg, budget)?;
            Ok((response_to_pb(&report), t0.elapsed().as_secs_f64()))
        })
        .await?;
        let (answer, seconds) = answer;
        let mut response = Response::new(answer);
        if let Ok(v) = format!("{seconds:.9}").parse() {
            response.metadata_mut().insert(WALL_TIME_HEADER, v);
        }
        Ok(response)
    }

    type StreamSimulationStream =
        futures::stream::BoxStream<'static, Result<pb::StreamSimulationResponse, Status>>;

    async fn stream_simulation(
        &self,
        _request: Request<pb::StreamSimulationRequest>,
    ) -> Result<Response<Self::StreamSimulationStream>, Status> {
        Err(Status::unimplemented("StreamSimulation: not yet"))
    }
}
