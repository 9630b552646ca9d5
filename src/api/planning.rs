//! `PlanningService`: the PlanTrajectory RPC.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::{ServiceContext, pb, status};

/// Whether this build implements PlanTrajectory.
pub const IMPLEMENTED: bool = false;

/// The PlanningService implementation.
#[derive(Debug, Clone)]
pub struct PlanningApi {
    #[allow(dead_code)]
    ctx: Arc<ServiceContext>,
}

impl PlanningApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }
}

#[tonic::async_trait]
impl pb::planning_service_server::PlanningService for PlanningApi {
    async fn plan_trajectory(
        &self,
        _request: Request<pb::PlanTrajectoryRequest>,
    ) -> Result<Response<pb::PlanTrajectoryResponse>, Status> {
        Err(status::unimplemented(
            "PlanTrajectory",
            "the minimum-snap planner (issue 3) has not landed",
        ))
    }
}
