//! `FlatnessService`: the EvaluateFlatness and StreamFlatness handlers
//! ([`FlatnessApi`]) and their validated job ([`FlatnessJob`]: the request
//! in [`crate::flatness`] types, within the server's limits). The
//! conversions are [`super::convert::flatness`].
//!
//! Validation happens before any work, with `INVALID_ARGUMENT` naming the
//! field: `trajectory` (required; `trajectory.segments[i].duration_s`,
//! `trajectory.segments[i].x[k]`, ...; at most `limits.max_segments`
//! segments), `sampling` (required), `sampling.rate_hz` (finite, > 0, and
//! not producing more than `limits.max_flatness_samples` samples, nor, for
//! EvaluateFlatness, more than fit in one answer of
//! `limits.max_unary_response_bytes`: see [`max_samples`]),
//! `sampling.start_s`, `sampling.end_s`, `vehicle.*`, `initial_heading_rad`,
//! `heading_hold_speed_m_per_s`. StreamFlatness names the same fields
//! under `request.` and checks `samples_per_chunk` (>= 1; at most, and by
//! default, what fits in one message of `limits.max_stream_message_bytes`).
//!
//! StreamFlatness runs the whole evaluation as one job under the same work
//! limiter, deadline and cancellation as EvaluateFlatness ([`run_blocking`]:
//! a client that goes away while it runs cancels it), then sends the
//! samples from it in chunks through a bounded channel ([`send_chunks`]: a
//! slow reader holds the sender back, a reader gone ends it), and the
//! summary last. Memory is bounded by `limits.max_flatness_samples` per
//! call, and a reader that stalls holds it until the call's deadline; the
//! chunks and summary are built from the same evaluation as the unary
//! answer, so they are the same samples and summary.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::convert::flatness::{self as flat_pb, response_to_pb, sample_to_pb, summary_to_pb};
use super::work::{Arrival, run_blocking, send_chunks};
use super::{Answer, CHUNK_HEADROOM_BYTES, ServiceContext, convert, pb, status};
use crate::budget::Budget;
use crate::error::{InvalidInput, WorkError};
use crate::flatness::{self, FlatnessEvaluation, FlatnessOptions, Sampling};
use crate::trajectory::Trajectory;
use crate::vehicle::VehicleParams;

/// The FlatnessService implementation.
#[derive(Debug, Clone)]
pub struct FlatnessApi {
    ctx: Arc<ServiceContext>,
}

impl FlatnessApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }
}

/// A validated EvaluateFlatness request in core types.
#[derive(Debug, Clone)]
pub struct FlatnessJob {
    /// The trajectory.
    pub trajectory: Trajectory,
    /// The sampling.
    pub sampling: Sampling,
    /// The vehicle (request fields over the server defaults).
    pub vehicle: VehicleParams,
    /// Heading options.
    pub options: FlatnessOptions,
}

/// Validates a request for EvaluateFlatness against `ctx`'s limits and
/// defaults; the error names the offending field.
pub fn job_from_pb(
    req: &pb::EvaluateFlatnessRequest,
    ctx: &ServiceContext,
) -> Result<FlatnessJob, Status> {
    job_for(req, ctx, Answer::Unary)
}

/// Validates a request for `answer` against `ctx`'s limits and defaults;
/// the error names the offending field (relative to the
/// EvaluateFlatnessRequest).
pub fn job_for(
    req: &pb::EvaluateFlatnessRequest,
    ctx: &ServiceContext,
    answer: Answer,
) -> Result<FlatnessJob, Status> {
    let traj_pb = req
        .trajectory
        .as_ref()
        .ok_or_else(|| status::invalid("trajectory", "is required"))?;
    ctx.limits.check_trajectory("trajectory", traj_pb)?;
    let trajectory = convert::trajectory_from_pb(traj_pb).map_err(|e| e.within("trajectory"))?;
    let sampling = flat_pb::sampling_from_pb(req.sampling.as_ref())?;
    let (start, end) = sampling.resolve(trajectory.duration())?;
    let count = sampling.count(start, end);
    let (limit, name) = max_samples(&ctx.limits, answer);
    if count > limit as u64 {
        let why = if name == "max_unary_response_bytes" {
            "the samples that fit in one answer of GetServerInfo.limits.max_unary_response_bytes; \
             StreamFlatness carries more"
        } else {
            "GetServerInfo.limits.max_flatness_samples"
        };
        return Err(status::limit_exceeded(
            "sampling.rate_hz",
            &format!(
                "{} Hz over [{start}, {end}] s gives {count} samples; this server accepts at most \
                 {limit} ({why}): lower the rate or shorten the window",
                sampling.rate_hz
            ),
            name,
        ));
    }
    let vehicle = convert::vehicle_from_pb(req.vehicle.as_ref(), &ctx.default_vehicle)
        .map_err(|e| e.within("vehicle"))?;
    let options = flat_pb::options_from_pb(req);
    options.validate()?;
    Ok(FlatnessJob {
        trajectory,
        sampling,
        vehicle,
        options,
    })
}

impl FlatnessJob {
    /// Runs the evaluation (CPU-bound; call from a blocking context).
    pub fn run(&self) -> Result<FlatnessEvaluation, InvalidInput> {
        flatness::evaluate(
            &self.trajectory,
            &self.sampling,
            &self.vehicle,
            &self.options,
        )
    }

    /// [`FlatnessJob::run`] under a work budget.
    pub fn run_budgeted(&self, budget: &Budget) -> Result<FlatnessEvaluation, WorkError> {
        flatness::evaluate_budgeted(
            &self.trajectory,
            &self.sampling,
            &self.vehicle,
            &self.options,
            budget,
        )
    }
}

/// The fully qualified name of EvaluateFlatness (metrics label).
pub const RPC: &str = "fwav.v1.FlatnessService/EvaluateFlatness";

/// The fully qualified name of StreamFlatness (metrics label).
pub const STREAM_RPC: &str = "fwav.v1.FlatnessService/StreamFlatness";

/// Upper bound of one sample's encoded size inside the response, bytes:
/// every field present (proto3 omits zeros, so real samples are no larger)
/// plus the repeated field's tag and length prefix.
pub fn sample_max_bytes() -> usize {
    use prost::Message;
    static BYTES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *BYTES.get_or_init(|| {
        let v = || {
            Some(pb::Vector3 {
                x: 1.5,
                y: -2.5,
                z: 3.5,
            })
        };
        let full = pb::FlatnessSample {
            time_s: 1.0,
            position_m: v(),
            velocity_m_per_s: v(),
            acceleration_m_per_s2: v(),
            jerk_m_per_s3: v(),
            snap_m_per_s4: v(),
            vertical_velocity_m_per_s: v(),
            vertical_acceleration_m_per_s2: v(),
            heading_rad: 1.0,
            heading_rate_rad_per_s: 1.0,
            heading_acceleration_rad_per_s2: 1.0,
            heading_held: true,
            reduced_attitude: v(),
            attitude: Some(pb::Quaternion {
                w: 0.5,
                x: 0.5,
                y: 0.5,
                z: 0.5,
            }),
            angular_velocity_rad_per_s: v(),
            angular_acceleration_rad_per_s2: v(),
            thrust_n: 1.0,
            flap_frequency_hz: 1.0,
            rudder_rad: 1.0,
            elevator_rad: 1.0,
        };
        let len = full.encoded_len();
        len + 1 + prost::encoding::encoded_len_varint(len as u64)
    })
}

/// The most samples one request for `answer` may produce under `limits`,
/// and the name of the limit that binds (a GetServerInfo.limits field):
/// `max_flatness_samples`, or, for [`Answer::Unary`], the number of samples
/// that fit in one answer of `max_unary_response_bytes`
/// ([`super::ServerLimits::items_per_response`]).
///
/// ```
/// use fwav::api::{Answer, ServerLimits, flatness::max_samples};
/// let l = ServerLimits::default();
/// let (unary, name) = max_samples(&l, Answer::Unary);
/// assert_eq!(name, "max_unary_response_bytes");
/// assert!(unary > 9_000 && unary < 11_000, "{unary}");
/// assert_eq!(max_samples(&l, Answer::Stream), (100_000, "max_flatness_samples"));
/// ```
pub fn max_samples(limits: &super::ServerLimits, answer: Answer) -> (usize, &'static str) {
    let by_bytes = limits.items_per_response(sample_max_bytes());
    if answer == Answer::Unary && by_bytes < limits.max_flatness_samples {
        (by_bytes, "max_unary_response_bytes")
    } else {
        (limits.max_flatness_samples, "max_flatness_samples")
    }
}

#[tonic::async_trait]
impl pb::flatness_service_server::FlatnessService for FlatnessApi {
    async fn evaluate_flatness(
        &self,
        request: Request<pb::EvaluateFlatnessRequest>,
    ) -> Result<Response<pb::EvaluateFlatnessResponse>, Status> {
        let arrival = Arrival::of(&request);
        let req = request.into_inner();
        if let Some(t) = &req.trajectory {
            self.ctx.limits.check_trajectory("trajectory", t)?;
        }
        let ctx = self.ctx.clone();
        let answer = run_blocking(&self.ctx, RPC, arrival, move |budget| {
            use prost::Message;
            let job = job_from_pb(&req, &ctx)?;
            drop(req);
            let answer = response_to_pb(&job.run_budgeted(budget)?);
            status::check_answer_size(
                answer.encoded_len(),
                ctx.limits.max_unary_response_bytes,
                "sampling.rate_hz",
                "StreamFlatness",
            )?;
            Ok(answer)
        })
        .await?;
        Ok(Response::new(answer))
    }

    type StreamFlatnessStream =
        futures::stream::BoxStream<'static, Result<pb::StreamFlatnessResponse, Status>>;

    async fn stream_flatness(
        &self,
        request: Request<pb::StreamFlatnessRequest>,
    ) -> Result<Response<Self::StreamFlatnessStream>, Status> {
        use pb::stream_flatness_response::Message as Out;
        use prost::Message;
        let arrival = Arrival::of(&request);
        let req = request.into_inner();
        let per_chunk = self
            .ctx
            .limits
            .samples_per_chunk(req.samples_per_chunk, sample_max_bytes())?;
        let inner = self
            .ctx
            .limits
            .stream_request(req.request, |r| r.trajectory.as_ref())?;
        let ctx = self.ctx.clone();
        let evaluation = run_blocking(&self.ctx, STREAM_RPC, arrival, move |budget| {
            let job = job_for(&inner, &ctx, Answer::Stream)?;
            drop(inner);
            let e = job.run_budgeted(budget)?;
            Ok(e)
        })
        .await
        .map_err(|s| status::within("request", s))?;
        let summary = summary_to_pb(&evaluation);
        if summary.encoded_len() + CHUNK_HEADROOM_BYTES > self.ctx.limits.max_stream_message_bytes {
            return Err(status::summary_too_large(
                summary.encoded_len(),
                self.ctx.limits.max_stream_message_bytes,
                "request.sampling.rate_hz",
            ));
        }
        let chunks = send_chunks(
            &self.ctx,
            STREAM_RPC,
            arrival,
            evaluation.samples,
            per_chunk,
            |first, samples| pb::StreamFlatnessResponse {
                message: Some(Out::Chunk(pb::FlatnessChunk {
                    first_index: first,
                    samples: samples.iter().map(sample_to_pb).collect(),
                })),
            },
            (
                pb::StreamFlatnessResponse {
                    message: Some(Out::Summary(summary)),
                },
                None,
            ),
        );
        Ok(Response::new(chunks))
    }
}
