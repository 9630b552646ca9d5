//! `EvaluationService`: the EvaluateTracking RPC.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::{ServiceContext, pb, status};

/// Whether this build implements EvaluateTracking.
pub const IMPLEMENTED: bool = false;

/// The EvaluationService implementation.
#[derive(Debug, Clone)]
pub struct EvaluationApi {
    #[allow(dead_code)]
    ctx: Arc<ServiceContext>,
}

impl EvaluationApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }
}

#[tonic::async_trait]
impl pb::evaluation_service_server::EvaluationService for EvaluationApi {
    async fn evaluate_tracking(
        &self,
        _request: Request<pb::EvaluateTrackingRequest>,
    ) -> Result<Response<pb::EvaluateTrackingResponse>, Status> {
        Err(status::unimplemented(
            "EvaluateTracking",
            "the tracking metrics (issue 5) have not landed",
        ))
    }
}
