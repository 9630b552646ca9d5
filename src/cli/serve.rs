//! `fwav serve`: run the gRPC server until SIGINT/SIGTERM.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use super::{CliError, runtime};
use crate::api::work::WorkLimits;
use crate::server::{RunningServer, ServerConfig, termination_signal};
use crate::vehicle::VehicleParams;

/// Arguments of `fwav serve` (each also settable from the environment).
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "FWAV_LISTEN", default_value = crate::server::DEFAULT_LISTEN)]
    pub listen: SocketAddr,
    /// Seconds to wait for in-flight calls and streams on shutdown.
    #[arg(long, env = "FWAV_SHUTDOWN_GRACE_S", default_value_t = 10.0)]
    pub shutdown_grace_s: f64,
    /// Vehicle parameter file (TOML) used where requests give none.
    /// Default: the embedded `config/vehicle.toml`.
    #[arg(long, env = "FWAV_VEHICLE")]
    pub vehicle: Option<PathBuf>,
    /// Most concurrent TrackControl sessions.
    #[arg(long, env = "FWAV_MAX_SESSIONS", default_value_t = 64)]
    pub max_sessions: usize,
    /// Deadline of every PlanTrajectory, EvaluateFlatness, SimulateFlight
    /// and EvaluateTracking call, s (a client's shorter grpc-timeout wins).
    #[arg(long, env = "FWAV_CALL_TIMEOUT_S", default_value_t = 30.0)]
    pub call_timeout_s: f64,
    /// Most of those calls working at once. Default: the number of cores.
    #[arg(long, env = "FWAV_MAX_CONCURRENT_WORK")]
    pub max_concurrent_work: Option<usize>,
    /// Most of those calls waiting for a slot (beyond: RESOURCE_EXHAUSTED).
    /// Default: twice the number of cores.
    #[arg(long, env = "FWAV_MAX_QUEUED_WORK")]
    pub max_queued_work: Option<usize>,
}

impl ServeArgs {
    /// The server configuration these arguments describe.
    pub fn config(&self) -> Result<ServerConfig, CliError> {
        if !(self.shutdown_grace_s.is_finite() && self.shutdown_grace_s >= 0.0) {
            return Err(CliError::Other(format!(
                "--shutdown-grace-s must be finite and >= 0, got {}",
                self.shutdown_grace_s
            )));
        }
        let vehicle = match &self.vehicle {
            None => VehicleParams::default(),
            Some(path) => VehicleParams::from_toml_file(path)
                .map_err(|e| CliError::Other(format!("--vehicle {}: {e}", path.display())))?,
        };
        let mut config = ServerConfig {
            listen: self.listen,
            shutdown_grace: Duration::from_secs_f64(self.shutdown_grace_s),
            vehicle,
            ..ServerConfig::default()
        };
        config.limits.max_control_sessions = self.max_sessions;
        if !(self.call_timeout_s.is_finite() && self.call_timeout_s > 0.0) {
            return Err(CliError::Other(format!(
                "--call-timeout-s must be finite and > 0, got {}",
                self.call_timeout_s
            )));
        }
        let cores = crate::api::work::cores();
        config.work = WorkLimits {
            call_timeout: Duration::from_secs_f64(self.call_timeout_s),
            max_concurrent: self.max_concurrent_work.unwrap_or(cores),
            max_queued: self.max_queued_work.unwrap_or(2 * cores),
        };
        if config.work.max_concurrent == 0 {
            return Err(CliError::Other(
                "--max-concurrent-work must be at least 1".into(),
            ));
        }
        Ok(config)
    }
}

/// Runs the server until a termination signal, then shuts down gracefully.
pub fn run(args: ServeArgs) -> Result<(), CliError> {
    let config = args.config()?;
    runtime()?.block_on(async move {
        let terminated = termination_signal()
            .map_err(|e| CliError::Other(format!("cannot install signal handlers: {e}")))?;
        let server = RunningServer::start(config).await?;
        let signal = server.shutdown_signal();
        tokio::spawn(async move {
            terminated.await;
            signal.trigger();
        });
        server.wait().await?;
        tracing::info!("server stopped");
        Ok(())
    })
}
