//! The gRPC server: all seven fwav.v1 services plus `grpc.health.v1` and
//! server reflection (v1 and v1alpha), request tracing, message-size limits
//! and a graceful shutdown bounded by a timeout.
//!
//! Connections ([`crate::api::control::StreamConfig`]): HTTP/2 keepalive
//! pings (a peer that does not answer is disconnected), TCP keepalive, a
//! maximum connection age (GOAWAY; open streams finish), a timeout for
//! connections that never send the HTTP/2 preface, and an idle timeout that
//! closes a connection without an open gRPC stream ([`conn::PrefaceGuard`],
//! streams counted by [`conn::ActivityLayer`]).
//! Request bodies that do not decode are `INVALID_ARGUMENT`
//! ([`crate::api::codec`]). Reflection also serves the `google.rpc` types
//! of the error details (`BadRequest`).
//!
//! Shutdown ([`RunningServer::wait`]): health turns NOT_SERVING, the
//! listener closes and every connection is sent GOAWAY (new streams are
//! refused, `UNAVAILABLE` to the client), every open TrackControl session
//! gets its final command and `SessionEnd` (see [`crate::api::control`]);
//! when the grace period ends, all unary work is cancelled
//! ([`crate::api::Shutdown::cancel_work`]) and the server task is aborted,
//! so `wait` returns within the grace period (plus scheduling).
//!
//! Principal types: [`ServerConfig`] and [`RunningServer`]; TLS, bearer
//! tokens and the loopback rule are in [`security`], [`tls`] and [`auth`].
//! Metrics and call spans are in [`telemetry`], the admin listener in [`admin`].
//!
//! ```no_run
//! # async fn demo() -> Result<(), fwav::server::ServerError> {
//! use fwav::server::{ServerConfig, RunningServer};
//! let server = RunningServer::start(ServerConfig::default()).await?;
//! println!("listening on {}", server.local_addr());
//! server.shutdown().await?;
//! # Ok(()) }
//! ```

pub mod admin;
pub mod auth;
pub mod conn;
pub mod fleet_page;
pub mod health;
pub mod security;
pub mod telemetry;
pub mod tls;

pub use security::SecurityConfig;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use thiserror::Error;
use tokio::net::TcpListener;
use tokio::task::JoinHandle;
use tokio_stream::StreamExt;
use tonic::transport::server::TcpIncoming;
use tracing::{info, warn};

use crate::api::codec::Finite;
use crate::api::control::{ControlApi, StreamConfig};
use crate::api::evaluation::EvaluationApi;
use crate::api::flatness::FlatnessApi;
use crate::api::fleet::{FleetApi, FleetServer};
use crate::api::info::InfoApi;
use crate::api::pb;
use crate::api::planning::PlanningApi;
use crate::api::simulation::SimulationApi;
use crate::api::work::{WorkLimits, stamp_arrival};
use crate::api::{ServerLimits, ServiceContext, Shutdown};
use crate::vehicle::VehicleParams;

/// Default listen address (also `FWAV_LISTEN`).
pub const DEFAULT_LISTEN: &str = "127.0.0.1:50051";

/// Default admin listener address of `fwav serve` (also `FWAV_ADMIN_LISTEN`).
pub const DEFAULT_ADMIN_LISTEN: &str = "127.0.0.1:9090";

/// Server configuration.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Address to listen on; port 0 picks a free port.
    pub listen: SocketAddr,
    /// Longest wait for in-flight calls and streams after shutdown starts.
    pub shutdown_grace: Duration,
    /// Request limits.
    pub limits: ServerLimits,
    /// Default vehicle parameters.
    pub vehicle: VehicleParams,
    /// TrackControl session and connection hygiene.
    pub streams: StreamConfig,
    /// Call deadlines and the concurrency limit of the CPU-heavy RPCs.
    pub work: WorkLimits,
    /// TLS, bearer tokens and the loopback rule (default: plaintext, no
    /// tokens, loopback only).
    pub security: SecurityConfig,
    /// Admin listener address (`/metrics`, `/healthz`, gRPC health); `None`
    /// opens none. `fwav serve` defaults to [`DEFAULT_ADMIN_LISTEN`].
    pub admin: Option<SocketAddr>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            listen: DEFAULT_LISTEN.parse().expect("constant address parses"),
            shutdown_grace: Duration::from_secs(10),
            limits: ServerLimits::default(),
            vehicle: VehicleParams::default(),
            streams: StreamConfig::default(),
            work: WorkLimits::default(),
            security: SecurityConfig::default(),
            admin: None,
        }
    }
}

/// Why the server could not start or stop cleanly.
#[derive(Debug, Error)]
pub enum ServerError {
    /// The listen address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The cause.
        source: std::io::Error,
    },
    /// The reflection service could not be built from the descriptors.
    #[error("reflection service: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
    /// The transport failed.
    #[error("transport: {0}")]
    Transport(#[from] tonic::transport::Error),
    /// In-flight calls did not finish within the grace period.
    #[error("shutdown grace period of {0:?} expired; remaining calls were cancelled")]
    GraceExpired(Duration),
    /// The security settings refuse this address, or TLS setup failed.
    #[error(transparent)]
    Security(#[from] security::SecurityError),
    /// The server task panicked or was cancelled.
    #[error("server task failed: {0}")]
    Task(String),
}

/// A server running on a tokio runtime.
#[derive(Debug)]
pub struct RunningServer {
    addr: SocketAddr,
    shutdown: Shutdown,
    grace: Duration,
    task: JoinHandle<Result<(), tonic::transport::Error>>,
    admin: Option<admin::AdminServer>,
}

impl RunningServer {
    /// Binds the address and starts serving in a background task.
    pub async fn start(config: ServerConfig) -> Result<Self, ServerError> {
        config.security.check_listen(config.listen)?;
        let listener =
            TcpListener::bind(config.listen)
                .await
                .map_err(|source| ServerError::Bind {
                    addr: config.listen,
                    source,
                })?;
        let addr = listener.local_addr().map_err(|source| ServerError::Bind {
            addr: config.listen,
            source,
        })?;
        let shutdown = Shutdown::default();
        let ctx = Arc::new(
            ServiceContext {
                limits: config.limits.clone(),
                default_vehicle: config.vehicle.clone(),
                shutdown: shutdown.clone(),
                streams: config.streams.clone(),
                ..ServiceContext::default()
            }
            .with_work(config.work.clone()),
        );
        let (health_reporter, _) = tonic_health::server::health_reporter();
        let connections = conn::Connections::new();
        let page = fleet_page::FleetPage::new(ctx.clone(), config.security.tokens.clone());
        let router = router(
            ctx,
            health_reporter.clone(),
            &config.security,
            connections.clone(),
        )
        .await?;
        let admin = match config.admin {
            Some(a) => {
                Some(admin::AdminServer::start(a, health_reporter, shutdown.clone(), page).await?)
            }
            None => None,
        };
        let signal = shutdown.clone();
        // Accepted sockets get TCP_NODELAY: small gRPC frames (one command
        // per state) must not wait for Nagle's algorithm and delayed ACKs;
        // and TCP keepalive, a preface timeout and an idle timeout.
        let preface = config.streams.preface_timeout;
        let idle = config.streams.idle_timeout;
        let incoming = TcpIncoming::from(listener)
            .with_nodelay(Some(true))
            .with_keepalive(config.streams.tcp_keepalive)
            .map(move |conn| {
                conn.map(|stream| {
                    conn::PrefaceGuard::new(stream, preface).with_idle_timeout(idle, &connections)
                })
            });
        let task = tokio::spawn(async move {
            router
                .serve_with_incoming_shutdown(incoming, signal.wait())
                .await
        });
        info!(%addr, "fwav server listening");
        Ok(Self {
            addr,
            shutdown,
            grace: config.shutdown_grace,
            task,
            admin,
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The bound admin listener address, if one is configured.
    pub fn admin_addr(&self) -> Option<SocketAddr> {
        self.admin.as_ref().map(admin::AdminServer::local_addr)
    }

    /// The shutdown signal (trigger it to stop the server).
    pub fn shutdown_signal(&self) -> Shutdown {
        self.shutdown.clone()
    }

    /// Waits until the server stops by itself (after its signal is triggered).
    pub async fn wait(self) -> Result<(), ServerError> {
        let grace = self.grace;
        let shutdown = self.shutdown.clone();
        let mut task = self.task;
        tokio::select! {
            r = &mut task => return flatten(r),
            () = shutdown.wait() => {}
        }
        info!(?grace, "shutting down: draining in-flight calls");
        match tokio::time::timeout(grace, &mut task).await {
            Ok(r) => flatten(r),
            Err(_) => {
                warn!(?grace, "grace period expired; cancelling remaining calls");
                shutdown.cancel_work();
                task.abort();
                Err(ServerError::GraceExpired(grace))
            }
        }
    }

    /// Starts a graceful shutdown and waits for it (bounded by the grace period).
    pub async fn shutdown(self) -> Result<(), ServerError> {
        self.shutdown.trigger();
        self.wait().await
    }
}

fn flatten(
    r: Result<Result<(), tonic::transport::Error>, tokio::task::JoinError>,
) -> Result<(), ServerError> {
    match r {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(e.into()),
        Err(e) => Err(ServerError::Task(e.to_string())),
    }
}

/// The router [`router`] returns: tonic's, with fwav's tower layers.
pub type LayeredRouter = tonic::transport::server::Router<security::Layers>;

/// The tonic router with every service, health (its statuses kept in
/// `health_reporter`) and reflection; the streams of each call are counted
/// in the activity record of its connection in `connections` (where
/// [`conn::PrefaceGuard::with_idle_timeout`] registers it).
pub async fn router(
    ctx: Arc<ServiceContext>,
    health_reporter: tonic_health::server::HealthReporter,
    security: &SecurityConfig,
    connections: Arc<conn::Connections>,
) -> Result<LayeredRouter, ServerError> {
    use pb::control_service_server::ControlServiceServer;
    use pb::evaluation_service_server::EvaluationServiceServer;
    use pb::flatness_service_server::FlatnessServiceServer;
    use pb::fleet_service_server::FleetServiceServer;
    use pb::info_service_server::InfoServiceServer;
    use pb::planning_service_server::PlanningServiceServer;
    use pb::simulation_service_server::SimulationServiceServer;
    // (the CPU-heavy services: each call stamped with its arrival and
    // grpc-timeout when its headers arrive, for its deadline)
    use tonic::service::interceptor::InterceptedService;

    let max = ctx.limits.max_message_bytes;
    let health_service =
        tonic_health::pb::health_server::HealthServer::new(health::DrainingHealth::new(
            tonic_health::server::HealthService::from_health_reporter(health_reporter.clone()),
            ctx.shutdown.clone(),
        ));
    health_reporter
        .set_serving::<PlanningServiceServer<PlanningApi>>()
        .await;
    health_reporter
        .set_serving::<FlatnessServiceServer<FlatnessApi>>()
        .await;
    health_reporter
        .set_serving::<ControlServiceServer<ControlApi>>()
        .await;
    health_reporter
        .set_serving::<SimulationServiceServer<SimulationApi>>()
        .await;
    health_reporter
        .set_serving::<EvaluationServiceServer<EvaluationApi>>()
        .await;
    health_reporter
        .set_serving::<InfoServiceServer<InfoApi>>()
        .await;
    health_reporter
        .set_serving::<FleetServiceServer<FleetApi>>()
        .await;
    // On shutdown, report NOT_SERVING so load balancers drain this replica.
    {
        let reporter = health_reporter.clone();
        let signal = ctx.shutdown.clone();
        tokio::spawn(async move {
            signal.wait().await;
            reporter
                .set_service_status("", tonic_health::ServingStatus::NotServing)
                .await;
        });
    }

    let reflection_v1 = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(pb::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_types::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    let reflection_v1alpha = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(pb::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_types::pb::FILE_DESCRIPTOR_SET)
        .build_v1alpha()?;

    let streams = &ctx.streams;
    // Layers: connection activity outermost (every call keeps its
    // connection open), then metrics (so refused calls are counted too),
    // then auth.
    let mut builder = security
        .server_builder(
            tonic::transport::Server::builder()
                .layer(conn::ActivityLayer::new(connections))
                .layer(telemetry::GrpcMetricsLayer),
        )?
        .http2_keepalive_interval(streams.http2_keepalive_interval)
        .http2_keepalive_timeout(Some(streams.http2_keepalive_timeout));
    if let Some(age) = streams.max_connection_age {
        builder = builder.max_connection_age(age);
    }
    Ok(builder
        .trace_fn(telemetry::rpc_span)
        .add_service(health_service)
        .add_service(reflection_v1)
        .add_service(reflection_v1alpha)
        .add_service(InterceptedService::new(
            PlanningServiceServer::new(Finite(PlanningApi::new(ctx.clone())))
                .max_decoding_message_size(max)
                .max_encoding_message_size(max),
            stamp_arrival,
        ))
        .add_service(InterceptedService::new(
            FlatnessServiceServer::new(Finite(FlatnessApi::new(ctx.clone())))
                .max_decoding_message_size(max)
                .max_encoding_message_size(max),
            stamp_arrival,
        ))
        .add_service(
            ControlServiceServer::new(ControlApi::new(ctx.clone()))
                .max_decoding_message_size(max)
                .max_encoding_message_size(max),
        )
        .add_service(InterceptedService::new(
            SimulationServiceServer::new(Finite(SimulationApi::new(ctx.clone())))
                .max_decoding_message_size(max)
                .max_encoding_message_size(max),
            stamp_arrival,
        ))
        .add_service(InterceptedService::new(
            EvaluationServiceServer::new(Finite(EvaluationApi::new(ctx.clone())))
                .max_decoding_message_size(max)
                .max_encoding_message_size(max),
            stamp_arrival,
        ))
        .add_service(FleetServer::new(FleetApi::new(ctx.clone()), max))
        .add_service(
            InfoServiceServer::new(InfoApi::new(ctx))
                .max_decoding_message_size(max)
                .max_encoding_message_size(max),
        ))
}

/// Installs the SIGINT (Ctrl-C) and, on Unix, SIGTERM handlers now, and
/// returns a future that resolves when either arrives. Call it before
/// binding, so a signal that comes during start-up is not lost (the default
/// action would kill the process without a graceful drain). Must be called
/// inside a tokio runtime.
pub fn termination_signal() -> std::io::Result<impl std::future::Future<Output = ()> + Send> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut interrupt = signal(SignalKind::interrupt())?;
        let mut terminate = signal(SignalKind::terminate())?;
        Ok(async move {
            tokio::select! {
                _ = interrupt.recv() => info!("SIGINT received"),
                _ = terminate.recv() => info!("SIGTERM received"),
            }
        })
    }
    #[cfg(not(unix))]
    {
        Ok(async move {
            if tokio::signal::ctrl_c().await.is_ok() {
                info!("Ctrl-C received");
            } else {
                std::future::pending::<()>().await;
            }
        })
    }
}
