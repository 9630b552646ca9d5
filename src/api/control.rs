//! `ControlService`: the TrackControl bidirectional stream.

use std::pin::Pin;
use std::sync::Arc;

use futures::Stream;
use tonic::{Request, Response, Status, Streaming};

use super::{ServiceContext, pb, status};

/// Whether this build implements TrackControl.
pub const IMPLEMENTED: bool = false;

/// The ControlService implementation.
#[derive(Debug, Clone)]
pub struct ControlApi {
    #[allow(dead_code)]
    ctx: Arc<ServiceContext>,
}

impl ControlApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }
}

/// The server half of a TrackControl stream.
pub type TrackControlStream =
    Pin<Box<dyn Stream<Item = Result<pb::TrackControlResponse, Status>> + Send>>;

#[tonic::async_trait]
impl pb::control_service_server::ControlService for ControlApi {
    type TrackControlStream = TrackControlStream;

    async fn track_control(
        &self,
        _request: Request<Streaming<pb::TrackControlRequest>>,
    ) -> Result<Response<Self::TrackControlStream>, Status> {
        Err(status::unimplemented(
            "TrackControl",
            "the tracking controller (issue 5) has not landed",
        ))
    }
}
