//! `SimulationService`: the SimulateFlight RPC.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::{ServiceContext, pb, status};

/// Whether this build implements SimulateFlight.
pub const IMPLEMENTED: bool = false;

/// The SimulationService implementation.
#[derive(Debug, Clone)]
pub struct SimulationApi {
    #[allow(dead_code)]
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
        _request: Request<pb::SimulateFlightRequest>,
    ) -> Result<Response<pb::SimulateFlightResponse>, Status> {
        Err(status::unimplemented(
            "SimulateFlight",
            "the simulator and tracking controller (issues 4 and 5) have not landed",
        ))
    }
}
