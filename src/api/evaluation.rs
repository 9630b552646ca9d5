//! `EvaluationService`: the EvaluateTracking handler ([`EvaluationApi`]),
//! over [`crate::metrics::evaluate_recorded`]. The conversions are
//! [`super::convert::evaluation`].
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

use super::convert::evaluation as eval_pb;
use super::work::{Arrival, run_blocking};
use super::{ServiceContext, convert, pb, status};
use crate::budget::Budget;
use crate::metrics;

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

    /// Refuses a request over the published limits (`samples` over
    /// `max_recorded_samples`, a trajectory over
    /// [`super::ServerLimits::check_trajectory`]), before any work.
    pub fn check_limits(&self, req: &pb::EvaluateTrackingRequest) -> Result<(), Status> {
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
        Ok(())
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
        self.check_limits(req)?;
        let trajectory = convert::required_trajectory("trajectory", req.trajectory.as_ref())?;
        let samples = eval_pb::samples_from_pb(&req.samples)?;
        let options = eval_pb::options_from_pb(req)?;
        budget.check()?;
        let report = metrics::evaluate_recorded_budgeted(&trajectory, &samples, &options, budget)?;
        Ok(pb::EvaluateTrackingResponse {
            report: Some(convert::tracking_report_to_pb(&report)),
        })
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
        self.check_limits(&req)?;
        // Up to a million samples: keep the async worker free.
        let api = self.clone();
        let answer = run_blocking(&self.ctx, RPC, arrival, move |budget| {
            api.evaluate_budgeted(&req, budget)
        })
        .await?;
        Ok(Response::new(answer))
    }
}
