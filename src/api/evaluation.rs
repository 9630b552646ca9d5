//! `EvaluationService`: the EvaluateTracking RPC, over
//! [`crate::metrics::evaluate_recorded`].
//!
//! Windowing: from the first sample with `time_s > start_s` to the first
//! sample with `time_s > end_s`, both included; repeated time stamps kept
//! unless `drop_duplicate_times`. Reference time: `t - start_s` when `start_s`
//! is given (the instant tracking started), else `t - ` the first window
//! sample's time. Origin: `EVALUATION_ORIGIN_FIRST_SAMPLE` (default) puts the
//! trajectory's start point at the first window sample; `ABSOLUTE` uses it
//! as given; `FIXED` translates it by `origin_m`. Requests with more than
//! `limits.max_recorded_samples` samples are refused before any work.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::work::{Arrival, run_blocking};
use super::{ServiceContext, convert, pb, status};
use crate::budget::Budget;
use crate::error::InvalidInput;
use crate::metrics::{self, EvaluationOptions, Origin, RecordedSample, TrackingReport};

/// The fully qualified name of EvaluateTracking (metrics label).
pub const RPC: &str = "fwav.v1.EvaluationService/EvaluateTracking";

/// The EvaluationService implementation.
#[derive(Debug, Clone)]
pub struct EvaluationApi {
    ctx: Arc<ServiceContext>,
}

impl EvaluationApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }

    /// The answer to one request (the RPC without transport).
    pub fn evaluate(
        &self,
        req: &pb::EvaluateTrackingRequest,
    ) -> Result<pb::EvaluateTrackingResponse, Status> {
        self.evaluate_budgeted(req, &Budget::unlimited())
    }

    /// [`EvaluationApi::evaluate`] under a work budget.
    pub fn evaluate_budgeted(
        &self,
        req: &pb::EvaluateTrackingRequest,
        budget: &Budget,
    ) -> Result<pb::EvaluateTrackingResponse, Status> {
        let limit = self.ctx.limits.max_recorded_samples;
        if req.samples.len() > limit {
            return Err(status::over_limit(
                "samples",
                req.samples.len(),
                limit,
                "max_recorded_samples",
            ));
        }
        if let Some(t) = &req.trajectory {
            self.ctx.limits.check_trajectory("trajectory", t)?;
        }
        let trajectory = convert::required_trajectory("trajectory", req.trajectory.as_ref())?;
        let samples = samples_from_pb(&req.samples)?;
        let options = options_from_pb(req)?;
        budget.check()?;
        let report = metrics::evaluate_recorded_budgeted(&trajectory, &samples, &options, budget)?;
        Ok(pb::EvaluateTrackingResponse {
            report: Some(report_to_pb(&report)),
        })
    }
}

/// Recorded samples from the wire (positions required; field paths
/// `samples[i].position_m`).
pub fn samples_from_pb(s: &[pb::RecordedSample]) -> Result<Vec<RecordedSample>, InvalidInput> {
    s.iter()
        .enumerate()
        .map(|(i, r)| {
            Ok(RecordedSample {
                time_s: r.time_s,
                position: convert::vec3_from_pb("position_m", r.position_m.as_ref())
                    .map_err(|e| e.within(&format!("samples[{i}]")))?,
            })
        })
        .collect()
}

/// The evaluation options of a request.
pub fn options_from_pb(
    req: &pb::EvaluateTrackingRequest,
) -> Result<EvaluationOptions, InvalidInput> {
    let origin = match pb::OriginPolicy::try_from(req.origin_policy) {
        Err(_) => {
            return Err(InvalidInput::new(
                "origin_policy",
                format!("unknown OriginPolicy value {}", req.origin_policy),
            ));
        }
        Ok(pb::OriginPolicy::Unspecified | pb::OriginPolicy::CurrentPosition) => {
            Origin::FirstSample
        }
        Ok(pb::OriginPolicy::Absolute) => Origin::Absolute,
        Ok(pb::OriginPolicy::Fixed) => {
            Origin::Fixed(convert::vec3_from_pb("origin_m", req.origin_m.as_ref())?)
        }
    };
    Ok(EvaluationOptions {
        start_s: req.start_s,
        end_s: req.end_s,
        origin,
        drop_duplicate_times: req.drop_duplicate_times,
        ..Default::default()
    })
}

/// One component's statistics on the wire.
pub fn stats_to_pb(s: &metrics::ErrorStats) -> pb::ErrorStats {
    pb::ErrorStats {
        max_m: s.max,
        rms_m: s.rms,
    }
}

/// A tracking report on the wire (`sample_count` saturates at `u32::MAX`).
pub fn report_to_pb(r: &TrackingReport) -> pb::TrackingReport {
    pb::TrackingReport {
        along_track: Some(stats_to_pb(&r.along_track)),
        cross_track: Some(stats_to_pb(&r.cross_track)),
        altitude: Some(stats_to_pb(&r.altitude)),
        position: Some(stats_to_pb(&r.position)),
        sample_count: u32::try_from(r.sample_count).unwrap_or(u32::MAX),
        duration_s: r.duration_s,
    }
}

#[tonic::async_trait]
impl pb::evaluation_service_server::EvaluationService for EvaluationApi {
    async fn evaluate_tracking(
        &self,
        request: Request<pb::EvaluateTrackingRequest>,
    ) -> Result<Response<pb::EvaluateTrackingResponse>, Status> {
        let arrival = Arrival::of(&request);
        let req = request.into_inner();
        let limit = self.ctx.limits.max_recorded_samples;
        if req.samples.len() > limit {
            return Err(status::over_limit(
                "samples",
                req.samples.len(),
                limit,
                "max_recorded_samples",
            ));
        }
        if let Some(t) = &req.trajectory {
            self.ctx.limits.check_trajectory("trajectory", t)?;
        }
        // Up to a million samples: keep the async worker free.
        let api = self.clone();
        let answer = run_blocking(&self.ctx, RPC, arrival, move |budget| {
            api.evaluate_budgeted(&req, budget)
        })
        .await?;
        Ok(Response::new(answer))
    }
}
