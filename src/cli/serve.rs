//! `fwav serve`: run the gRPC server until SIGINT/SIGTERM.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use super::{CliError, runtime};
use crate::server::auth::Tokens;
use crate::server::tls::TlsConfig;
use crate::server::{RunningServer, SecurityConfig, ServerConfig, termination_signal};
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
    /// Server TLS certificate chain (PEM, leaf first); with --tls-key
    /// turns on TLS.
    #[arg(long, env = "FWAV_TLS_CERT", requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// Server TLS private key (PEM).
    #[arg(long, env = "FWAV_TLS_KEY", requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// CA (PEM) that signs client certificates: turns on mutual TLS, and
    /// clients without a certificate it signed are refused at the handshake.
    #[arg(long, env = "FWAV_TLS_CLIENT_CA", requires = "tls_cert")]
    pub tls_client_ca: Option<PathBuf>,
    /// Bearer tokens file (TOML, `[[token]]` entries with name, secret,
    /// scopes); every call but health then needs a token.
    #[arg(long, env = "FWAV_TOKENS_FILE")]
    pub tokens: Option<PathBuf>,
    /// Serve a non-loopback address without TLS or without tokens (logged
    /// as a warning). Without it such a server refuses to start.
    #[arg(
        long,
        env = "FWAV_INSECURE",
        value_parser = clap::builder::BoolishValueParser::new()
    )]
    pub insecure: bool,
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
        config.security = self.security()?;
        Ok(config)
    }
}

impl ServeArgs {
    /// The security settings: TLS files and tokens loaded and checked.
    pub fn security(&self) -> Result<SecurityConfig, CliError> {
        let tls = match (&self.tls_cert, &self.tls_key) {
            (Some(cert), Some(key)) => Some(
                TlsConfig::from_pem_files(cert, key, self.tls_client_ca.as_deref())
                    .map_err(|e| CliError::Other(e.to_string()))?,
            ),
            (None, None) => None,
            // clap's `requires` makes these unreachable from the command line
            _ => {
                return Err(CliError::Other(
                    "--tls-cert and --tls-key go together".into(),
                ));
            }
        };
        let tokens = self
            .tokens
            .as_deref()
            .map(|path| Tokens::from_file(path).map(Arc::new))
            .transpose()
            .map_err(|e| CliError::Other(e.to_string()))?;
        Ok(SecurityConfig {
            tls,
            tokens,
            insecure: self.insecure,
        })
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
