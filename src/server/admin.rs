//! The admin listener: a second port (loopback by default, `--admin-listen`)
//! for monitoring and probes, apart from the gRPC API port.
//!
//! Principal type: [`AdminServer`]. On one port, HTTP/1.1 and HTTP/2
//! (h2c, prior knowledge) alike, it serves:
//!
//! - `GET /metrics`: every metric in Prometheus text exposition format
//!   (rendered by `metrics-exporter-prometheus`, see
//!   [`telemetry`]);
//! - `GET /healthz`: `200 SERVING` while the server serves, `503
//!   NOT_SERVING` from the moment its shutdown begins (so a load balancer
//!   drains the replica during the grace period);
//! - `grpc.health.v1.Health` (`Check`, `Watch`), sharing the main server's
//!   health statuses, for Kubernetes gRPC probes;
//! - `/` and `/api/...`: the operator's fleet page and its bridge to
//!   `fwav.v1.FleetService` ([`super::fleet_page`]; the bridge checks the
//!   server's tokens and the `operator` scope as the gRPC service does).
//!
//! Other paths get 404. The listener stops when the server stops.
//!
//! ```no_run
//! # async fn demo() -> Result<(), fwav::server::ServerError> {
//! use fwav::server::{RunningServer, ServerConfig};
//! let config = ServerConfig {
//!     admin: Some("127.0.0.1:9090".parse().unwrap()),
//!     ..ServerConfig::default()
//! };
//! let server = RunningServer::start(config).await?;
//! // curl http://127.0.0.1:9090/metrics ; curl -i http://127.0.0.1:9090/healthz
//! println!("admin on {:?}", server.admin_addr());
//! server.shutdown().await?;
//! # Ok(()) }
//! ```

use std::net::SocketAddr;
use std::time::Duration;

use axum::http::{StatusCode, header};
use axum::response::IntoResponse;
use axum::routing::get;
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use tonic_health::pb::health_server::HealthServer;
use tonic_health::server::{HealthReporter, HealthService};
use tracing::{info, warn};

use super::ServerError;
use super::fleet_page::FleetPage;
use super::health::DrainingHealth;
use super::telemetry;
use crate::api::Shutdown;

/// `Content-Type` of `/metrics` (Prometheus text format 0.0.4).
pub const METRICS_CONTENT_TYPE: &str = "text/plain; version=0.0.4; charset=utf-8";

/// Longest wait for admin connections to close once the server has stopped.
const STOP_GRACE: Duration = Duration::from_secs(1);

/// The admin listener of a running server; stopped by [`AdminServer::stop`]
/// or when dropped.
#[derive(Debug)]
pub struct AdminServer {
    addr: SocketAddr,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<()>>,
}

impl AdminServer {
    /// Binds `addr` and serves `/metrics`, `/healthz`, gRPC health and the
    /// fleet page `page` in a background task. `health` is the main
    /// server's health reporter (its statuses are served here too) and
    /// `shutdown` its shutdown signal.
    pub async fn start(
        addr: SocketAddr,
        health: HealthReporter,
        shutdown: Shutdown,
        page: FleetPage,
    ) -> Result<Self, ServerError> {
        let listener = TcpListener::bind(addr)
            .await
            .map_err(|source| ServerError::Bind { addr, source })?;
        let bound = listener
            .local_addr()
            .map_err(|source| ServerError::Bind { addr, source })?;
        if page.checks_tokens() && !bound.ip().is_loopback() {
            warn!(
                addr = %bound,
                "the admin listener has no TLS: on this non-loopback address the fleet page's \
                 operator tokens cross the network in clear (put it behind a TLS proxy)"
            );
        }
        // Install the recorder now, so the first scrape sees every description.
        let _ = telemetry::prometheus();
        let app = app(health, shutdown).merge(page.routes());
        let (stop, stopped) = oneshot::channel::<()>();
        let task = tokio::spawn(async move {
            let serve = axum::serve(listener, app).with_graceful_shutdown(async move {
                let _ = stopped.await;
            });
            if let Err(e) = serve.await {
                warn!(error = %e, "admin listener failed");
            }
        });
        info!(addr = %bound, "admin listener (/ fleet page, /metrics, /healthz, grpc.health.v1) listening");
        Ok(Self {
            addr: bound,
            stop: Some(stop),
            task: Some(task),
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops accepting at once and waits (at most 1 s) for open admin
    /// connections to close.
    pub async fn stop(mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(mut task) = self.task.take()
            && tokio::time::timeout(STOP_GRACE, &mut task).await.is_err()
        {
            task.abort();
        }
    }
}

impl Drop for AdminServer {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }
}

/// The admin routes.
fn app(health: HealthReporter, shutdown: Shutdown) -> axum::Router {
    let grpc_health = HealthServer::new(DrainingHealth::new(
        HealthService::from_health_reporter(health),
        shutdown.clone(),
    ));
    tonic::service::Routes::new(grpc_health)
        .into_axum_router()
        .route("/metrics", get(metrics))
        .route(
            "/healthz",
            get(move || {
                let serving = !shutdown.is_triggered();
                async move { healthz(serving) }
            }),
        )
        .fallback(not_found)
}

async fn metrics() -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, METRICS_CONTENT_TYPE)],
        telemetry::prometheus().render(),
    )
}

fn healthz(serving: bool) -> (StatusCode, &'static str) {
    if serving {
        (StatusCode::OK, "SERVING\n")
    } else {
        (StatusCode::SERVICE_UNAVAILABLE, "NOT_SERVING\n")
    }
}

async fn not_found() -> (StatusCode, &'static str) {
    (
        StatusCode::NOT_FOUND,
        "not found: the admin listener serves / (the fleet page), /api/sessions, /metrics, /healthz and grpc.health.v1.Health\n",
    )
}
