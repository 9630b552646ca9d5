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
    /// Admin listener (`/metrics`, `/healthz`, gRPC health for probes):
    /// an address, or `off` for none.
    #[arg(
        long,
        env = "FWAV_ADMIN_LISTEN",
        default_value = crate::server::DEFAULT_ADMIN_LISTEN,
        value_parser = parse_admin_listen
    )]
    pub admin_listen: AdminListen,
}

/// The value of `--admin-listen`: an address, or none (`off`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdminListen(pub Option<SocketAddr>);

/// Parses `--admin-listen`: `off` (any case) or a socket address.
pub fn parse_admin_listen(s: &str) -> Result<AdminListen, String> {
    if s.trim().eq_ignore_ascii_case("off") {
        return Ok(AdminListen(None));
    }
    s.trim()
        .parse()
        .map(|a| AdminListen(Some(a)))
        .map_err(|_| format!("expected an address such as 127.0.0.1:9090, or off; got {s:?}"))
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
            admin: self.admin_listen.0,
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

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::{AdminListen, parse_admin_listen};
    use crate::cli::{Cli, Command};

    fn serve(args: &[&str]) -> super::ServeArgs {
        let mut argv = vec!["fwav", "serve"];
        argv.extend_from_slice(args);
        match Cli::try_parse_from(argv).unwrap().command {
            Command::Serve(a) => a,
            other => panic!("not serve: {other:?}"),
        }
    }

    #[test]
    fn admin_listen_defaults_to_loopback_9090_and_off_disables_it() {
        // (FWAV_ADMIN_LISTEN unset in the test environment.)
        let default = serve(&[]).config().unwrap();
        assert_eq!(default.admin, Some("127.0.0.1:9090".parse().unwrap()));
        let off = serve(&["--admin-listen", "off"]).config().unwrap();
        assert_eq!(off.admin, None);
        let given = serve(&["--admin-listen", "[::1]:0"]).config().unwrap();
        assert_eq!(given.admin, Some("[::1]:0".parse().unwrap()));
        assert_eq!(parse_admin_listen("OFF"), Ok(AdminListen(None)));
        let err = parse_admin_listen("localhost").unwrap_err();
        assert!(err.contains("\"localhost\""), "{err}");
        assert!(Cli::try_parse_from(["fwav", "serve", "--admin-listen", "nope"]).is_err());
    }
}
