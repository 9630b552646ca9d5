//! `SimulationService`: the SimulateFlight and StreamSimulation handlers
//! ([`SimulationApi`]: simulator + tracking controller in closed loop, in
//! process) and the limits they enforce on a flight ([`flight_for`]). The
//! conversions are [`super::convert::simulation`].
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

use tonic::metadata::MetadataMap;

use super::convert::simulation::{
    self as sim_pb, response_to_pb, summary_to_pb, trace_sample_to_pb,
};
use super::work::{Arrival, run_blocking, send_chunks};
use super::{Answer, CHUNK_HEADROOM_BYTES, ServiceContext, pb, status};
use crate::control::flight::{FlightConfig, closed_loop_budgeted};

/// The fully qualified name of SimulateFlight (metrics label).
pub const RPC: &str = "fwav.v1.SimulationService/SimulateFlight";

/// The fully qualified name of StreamSimulation (metrics label).
pub const STREAM_RPC: &str = "fwav.v1.SimulationService/StreamSimulation";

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
    let cfg = sim_pb::flight_config_from_pb(req, ctx)?;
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
            status::check_answer_size(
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
            return Err(status::summary_too_large(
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
