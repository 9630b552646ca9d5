//! `FlatnessService`: the EvaluateFlatness RPC.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::{ServiceContext, pb, status};

/// Whether this build implements EvaluateFlatness.
pub const IMPLEMENTED: bool = false;

/// The FlatnessService implementation.
#[derive(Debug, Clone)]
pub struct FlatnessApi {
    #[allow(dead_code)]
    ctx: Arc<ServiceContext>,
}

impl FlatnessApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }
}

#[tonic::async_trait]
impl pb::flatness_service_server::FlatnessService for FlatnessApi {
    async fn evaluate_flatness(
        &self,
        _request: Request<pb::EvaluateFlatnessRequest>,
    ) -> Result<Response<pb::EvaluateFlatnessResponse>, Status> {
        Err(status::unimplemented(
            "EvaluateFlatness",
            "the differential-flatness map (issue 4) has not landed",
        ))
    }
}
