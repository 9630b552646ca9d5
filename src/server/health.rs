//! `grpc.health.v1` that lets the server drain.
//!
//! tonic-health's `Watch` streams never end by themselves, so a client that
//! watches health (as gRPC client-side health checking does) would hold a
//! graceful shutdown open until the grace period expires. [`DrainingHealth`]
//! delegates to tonic-health and ends every `Watch` stream when shutdown
//! starts, after a last answer: `NOT_SERVING` for the server as a whole
//! (service `""`), otherwise the service's status when the watch began
//! (the fwav services stay SERVING while draining).

use std::pin::Pin;

use futures::Stream;
use futures::StreamExt;
use tonic::{Request, Response, Status};
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_server::Health;
use tonic_health::pb::{HealthCheckRequest, HealthCheckResponse};
use tonic_health::server::HealthService;

use crate::api::Shutdown;

/// Health service whose watch streams end at shutdown.
pub struct DrainingHealth {
    inner: HealthService,
    shutdown: Shutdown,
}

impl DrainingHealth {
    /// Wraps tonic-health's service.
    pub fn new(inner: HealthService, shutdown: Shutdown) -> Self {
        Self { inner, shutdown }
    }
}

type WatchStream = Pin<Box<dyn Stream<Item = Result<HealthCheckResponse, Status>> + Send>>;

#[tonic::async_trait]
impl Health for DrainingHealth {
    async fn check(
        &self,
        request: Request<HealthCheckRequest>,
    ) -> Result<Response<HealthCheckResponse>, Status> {
        self.inner.check(request).await
    }

    type WatchStream = WatchStream;

    async fn watch(
        &self,
        request: Request<HealthCheckRequest>,
    ) -> Result<Response<Self::WatchStream>, Status> {
        let service = request.get_ref().service.clone();
        let final_status = service.is_empty().then_some(ServingStatus::NotServing);
        let updates = self.inner.watch(request).await?.into_inner();
        let signal = self.shutdown.clone();
        let last = async_last(final_status, service, &self.inner).await;
        let stream = updates
            .take_until(async move { signal.wait().await })
            .chain(futures::stream::iter(
                last.map(|status| Ok(HealthCheckResponse { status })),
            ));
        Ok(Response::new(Box::pin(stream)))
    }
}

/// The status a watch stream ends with: the given one, else the service's
/// registered status.
async fn async_last(
    given: Option<ServingStatus>,
    service: String,
    inner: &HealthService,
) -> Option<i32> {
    if let Some(s) = given {
        return Some(s as i32);
    }
    inner
        .check(Request::new(HealthCheckRequest { service }))
        .await
        .ok()
        .map(|r| r.into_inner().status)
}
