//! `SimulationService`: the SimulateFlight and StreamSimulation RPCs
//! (simulator + tracking controller in closed loop, in process), and the
//! wire conversions of the controller's messages (`ControllerGains`,
//! `OriginPolicy`, `ControlMode`), which the TrackControl service shares.
//!
//! SimulateFlight's trace must fit in one answer of
//! `limits.max_unary_response_bytes` (else `INVALID_ARGUMENT`,
//! `LIMIT_EXCEEDED`, naming `trace_rate_hz`, before any work);
//! StreamSimulation's (`trace_rate_hz` > 0 required) is bounded by
//! `limits.max_trace_samples`. StreamSimulation runs the whole flight as
//! one job under the work limiter, deadline and cancellation of
//! SimulateFlight ([`run_blocking`]), then sends the trace in chunks
//! through a bounded channel ([`send_chunks`]) and the summary last, with
//! the wall-clock time as the trailer [`WALL_TIME_HEADER`]; chunks and
//! summary come from the same report as the unary answer.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::control::gains_from_pb;
use super::convert::{opt_vec3_from_pb, quat_to_pb, required_trajectory, vec3_to_pb};
use super::evaluation::report_to_pb;
use super::flatness::{Answer, check_answer_size, summary_too_large};
use super::work::{Arrival, run_blocking, send_chunks};
use super::{CHUNK_HEADROOM_BYTES, ServiceContext, convert, pb, status};
use crate::control::Mode;
use crate::control::flight::{
    Disturbances, FlightConfig, FlightReport, Rates, closed_loop_budgeted,
};
use crate::error::InvalidInput;
use crate::vehicle::VehicleParams;
use tonic::metadata::MetadataMap;

/// The fully qualified name of SimulateFlight (metrics label).
pub const RPC: &str = "fwav.v1.SimulationService/SimulateFlight";

/// The fully qualified name of StreamSimulation (metrics label).
pub const STREAM_RPC: &str = "fwav.v1.SimulationService/StreamSimulation";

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

/// The closed-loop configuration of a SimulateFlight request, validated
/// against `ctx`'s limits (the trace must fit in one answer of
/// `max_unary_response_bytes`); errors name the field.
pub fn flight_from_pb(
    req: &pb::SimulateFlightRequest,
    ctx: &ServiceContext,
) -> Result<FlightConfig, tonic::Status> {
    flight_for(req, ctx, Answer::Unary)
}

/// The number of trace samples a configuration records (as
/// `control::flight` decimates: every round(simulator_hz / trace_rate_hz)
/// steps, both ends included); 0 without a trace.
pub fn trace_samples(cfg: &FlightConfig) -> f64 {
    if cfg.trace_rate_hz > 0.0 {
        let steps = cfg.total_time_s() * cfg.rates.simulator_hz;
        let every = (cfg.rates.simulator_hz / cfg.trace_rate_hz)
            .round()
            .max(1.0);
        (steps / every).floor() + 1.0
    } else {
        0.0
    }
}

/// The most trace samples for `answer` under `limits`, and the name of the
/// limit that binds: `max_trace_samples`, or, for [`Answer::Unary`], the
/// samples that fit in one answer of `max_unary_response_bytes`.
pub fn max_trace(limits: &super::ServerLimits, answer: Answer) -> (usize, &'static str) {
    let by_bytes = limits.items_per_response(trace_sample_max_bytes());
    if answer == Answer::Unary && by_bytes < limits.max_trace_samples {
        (by_bytes, "max_unary_response_bytes")
    } else {
        (limits.max_trace_samples, "max_trace_samples")
    }
}

/// [`flight_from_pb`] for `answer`: a stream's trace is bounded by
/// `max_trace_samples` only.
pub fn flight_for(
    req: &pb::SimulateFlightRequest,
    ctx: &ServiceContext,
    answer: Answer,
) -> Result<FlightConfig, tonic::Status> {
    let cfg = flight_fields(req, ctx)?;
    let total = cfg.total_time_s();
    if total.is_nan() || total > ctx.limits.max_simulation_duration_s {
        return Err(status::limit_exceeded(
            "trajectory",
            &format!(
                "stabilise + trajectory + hold = {total} s exceeds the limit of {} s \
                 (GetServerInfo.limits.max_simulation_duration_s)",
                ctx.limits.max_simulation_duration_s
            ),
            "max_simulation_duration_s",
        ));
    }
    let steps = total * cfg.rates.simulator_hz;
    if steps > 1e8 {
        return Err(status::invalid(
            "rates.simulator_hz",
            &format!("{steps:.0} simulator steps exceed the limit of 1e8"),
        ));
    }
    let trace = trace_samples(&cfg);
    let (limit, name) = max_trace(&ctx.limits, answer);
    if trace > limit as f64 {
        let why = if name == "max_unary_response_bytes" {
            "the trace samples that fit in one answer of GetServerInfo.limits.max_unary_response_bytes; \
             StreamSimulation carries more"
        } else {
            "GetServerInfo.limits.max_trace_samples"
        };
        return Err(status::limit_exceeded(
            "trace_rate_hz",
            &format!("{trace:.0} trace samples exceed the limit of {limit} ({why})"),
            name,
        ));
    }
    Ok(cfg)
}

/// Validates the fields of a request (not the published limits on
/// duration and trace: [`flight_for`]).
fn flight_fields(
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

/// [`WALL_TIME_HEADER`] of `seconds`, as metadata.
fn wall_time(seconds: f64) -> MetadataMap {
    let mut md = MetadataMap::new();
    if let Ok(v) = format!("{seconds:.9}").parse() {
        md.insert(WALL_TIME_HEADER, v);
    }
    md
}

/// StreamSimulation's last message for a report: SimulateFlight's answer
/// without the trace, and the number of trace samples.
pub fn summary_to_pb(r: &FlightReport) -> pb::SimulationSummary {
    let (status, reason) = status_to_pb(r);
    pb::SimulationSummary {
        status: status as i32,
        reason,
        report: Some(report_to_pb(&r.stats)),
        stopped_at_s: r.simulated_s,
        sample_count: r.trace.len() as u64,
    }
}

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
            use prost::Message;
            let cfg = flight_from_pb(&req, &ctx)?;
            drop(req);
            let t0 = std::time::Instant::now();
            let report = closed_loop_budgeted(&cfg, budget)?;
            let seconds = t0.elapsed().as_secs_f64();
            let answer = response_to_pb(&report);
            check_answer_size(
                answer.encoded_len(),
                ctx.limits.max_unary_response_bytes,
                "trace_rate_hz",
                "StreamSimulation",
            )?;
            Ok((answer, seconds))
        })
        .await?;
        let (answer, seconds) = answer;
        let mut response = Response::new(answer);
        *response.metadata_mut() = wall_time(seconds);
        Ok(response)
    }

    type StreamSimulationStream =
        futures::stream::BoxStream<'static, Result<pb::StreamSimulationResponse, Status>>;

    async fn stream_simulation(
        &self,
        request: Request<pb::StreamSimulationRequest>,
    ) -> Result<Response<Self::StreamSimulationStream>, Status> {
        use pb::stream_simulation_response::Message as Out;
        use prost::Message;
        let arrival = Arrival::of(&request);
        let req = request.into_inner();
        let per_chunk = self
            .ctx
            .limits
            .samples_per_chunk(req.samples_per_chunk, trace_sample_max_bytes())?;
        let inner = self
            .ctx
            .limits
            .stream_request(req.request, |r| r.trajectory.as_ref())?;
        let ctx = self.ctx.clone();
        let (report, seconds) = run_blocking(&self.ctx, STREAM_RPC, arrival, move |budget| {
            let cfg = flight_for(&inner, &ctx, Answer::Stream)?;
            drop(inner);
            if cfg.trace_rate_hz <= 0.0 {
                return Err(status::invalid(
                    "trace_rate_hz",
                    "must be > 0 for StreamSimulation (SimulateFlight answers without a trace)",
                ));
            }
            let t0 = std::time::Instant::now();
            let report = closed_loop_budgeted(&cfg, budget)?;
            Ok((report, t0.elapsed().as_secs_f64()))
        })
        .await
        .map_err(|s| status::within("request", s))?;
        let summary = summary_to_pb(&report);
        if summary.encoded_len() + CHUNK_HEADROOM_BYTES > self.ctx.limits.max_stream_message_bytes {
            return Err(summary_too_large(
                summary.encoded_len(),
                self.ctx.limits.max_stream_message_bytes,
                "request",
            ));
        }
        let chunks = send_chunks(
            &self.ctx,
            STREAM_RPC,
            arrival,
            report.trace,
            per_chunk,
            |first, samples| pb::StreamSimulationResponse {
                message: Some(Out::Chunk(pb::TraceChunk {
                    first_index: first,
                    samples: samples.iter().map(trace_sample_to_pb).collect(),
                })),
            },
            (
                pb::StreamSimulationResponse {
                    message: Some(Out::Summary(summary)),
                },
                Some(wall_time(seconds)),
            ),
        );
        Ok(Response::new(chunks))
    }
}
