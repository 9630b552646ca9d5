//! `fwav serve`: run the gRPC server until SIGINT/SIGTERM.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use super::{CliError, runtime};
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
        Ok(config)
    }
}

/// Runs the server until a termination signal, then shuts down gracefully.
pub fn run(args: ServeArgs) -> Result<(), CliError> {
    let config = args.config()?;
    runtime()?.block_on(async move {
        let server = RunningServer::start(config).await?;
        let signal = server.shutdown_signal();
        tokio::spawn(async move {
            termination_signal().await;
            signal.trigger();
        });
        server.wait().await?;
        tracing::info!("server stopped");
        Ok(())
    })
}
