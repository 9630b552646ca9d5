//! `fwav serve`: run the gRPC server until SIGINT/SIGTERM.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use super::{CliError, runtime};
use crate::api::work::WorkLimits;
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
    /// Largest planning request, in constraint units (segments x
    /// (obstacles + limits set)); published in GetServerInfo. Larger
    /// values allow bigger constrained plans at the price of a longer stop
    /// when one is cancelled or expires (about 0.2 ms per unit beyond a few
    /// hundred; BENCHMARKS.md, "Bounded work") and more memory (about
    /// 0.2 MiB per unit).
    #[arg(long, env = "FWAV_MAX_PLAN_CONSTRAINT_UNITS", default_value_t = crate::api::DEFAULT_MAX_PLAN_CONSTRAINT_UNITS)]
    pub max_plan_constraint_units: usize,
    /// Seconds a TrackControl stream may take to send its SessionStart
    /// (then DEADLINE_EXCEEDED); only a valid SessionStart takes a slot.
    #[arg(long, env = "FWAV_SESSION_START_TIMEOUT_S", default_value_t = 2.0)]
    pub session_start_timeout_s: f64,
    /// Most concurrent TrackControl sessions of one caller (token name, or
    /// peer IP address without tokens).
    #[arg(long, env = "FWAV_MAX_SESSIONS_PER_CALLER", default_value_t = 8)]
    pub max_sessions_per_caller: usize,
    /// Final command of every open session at shutdown: `hold` (a HOLDING
    /// command from the session's controller) or `failsafe`.
    #[arg(long, env = "FWAV_DRAIN_MODE", default_value = "hold")]
    pub drain_mode: crate::session::DrainMode,
    /// Plausible envelope: largest distance of a state's position from the
    /// origin, m (beyond it the state is bad).
    #[arg(long, env = "FWAV_ENVELOPE_RADIUS_M", default_value_t = 1000.0)]
    pub envelope_radius_m: f64,
    /// Plausible envelope: largest speed of a state, m/s.
    #[arg(long, env = "FWAV_ENVELOPE_SPEED_MPS", default_value_t = 50.0)]
    pub envelope_speed_m_per_s: f64,
    /// Plausible envelope: largest body rate of a state, rad/s.
    #[arg(long, env = "FWAV_ENVELOPE_RATE_RADPS", default_value_t = 50.0)]
    pub envelope_rate_rad_per_s: f64,
    /// Largest step of a state's sequence number over the last good one.
    #[arg(long, env = "FWAV_MAX_SEQUENCE_JUMP", default_value_t = 1_000_000)]
    pub max_sequence_jump: u64,
    /// Seconds between HTTP/2 keepalive pings (0 disables them).
    #[arg(long, env = "FWAV_HTTP2_KEEPALIVE_S", default_value_t = 20.0)]
    pub http2_keepalive_s: f64,
    /// Seconds a new connection may take to send the HTTP/2 preface.
    #[arg(long, env = "FWAV_PREFACE_TIMEOUT_S", default_value_t = 5.0)]
    pub preface_timeout_s: f64,
    /// Seconds after which a connection gets GOAWAY (its open streams
    /// finish; 0: no limit).
    #[arg(long, env = "FWAV_MAX_CONNECTION_AGE_S", default_value_t = 3600.0)]
    pub max_connection_age_s: f64,
    /// Seconds a connection may stay without an open gRPC stream (no call
    /// in flight, no TrackControl stream) before it is closed (0: never).
    #[arg(long, env = "FWAV_IDLE_TIMEOUT_S", default_value_t = 300.0)]
    pub idle_timeout_s: f64,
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

/// A duration from a flag in seconds (finite, >= 0, below 10^9 s).
fn secs(flag: &str, v: f64) -> Result<Duration, CliError> {
    if v.is_finite() && (0.0..1e9).contains(&v) {
        Ok(Duration::from_secs_f64(v))
    } else {
        Err(CliError::Other(format!(
            "--{flag} must be finite, >= 0 and < 1e9, got {}",
            crate::error::Compact(v)
        )))
    }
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
        if self.max_plan_constraint_units == 0 {
            return Err(CliError::Other(
                "--max-plan-constraint-units must be at least 1".into(),
            ));
        }
        config.limits.max_plan_constraint_units = self.max_plan_constraint_units;
        let s = &mut config.streams;
        s.session_start_timeout = secs("session-start-timeout-s", self.session_start_timeout_s)?;
        s.max_sessions_per_caller = self.max_sessions_per_caller;
        s.drain_mode = self.drain_mode;
        s.envelope = crate::session::StateEnvelope {
            max_position_m: self.envelope_radius_m,
            max_speed_m_per_s: self.envelope_speed_m_per_s,
            max_angular_rate_rad_per_s: self.envelope_rate_rad_per_s,
            max_sequence_jump: self.max_sequence_jump,
        };
        s.envelope
            .validate()
            .map_err(|e| CliError::Other(format!("envelope: {e}")))?;
        let keepalive = secs("http2-keepalive-s", self.http2_keepalive_s)?;
        s.http2_keepalive_interval = (!keepalive.is_zero()).then_some(keepalive);
        s.preface_timeout = secs("preface-timeout-s", self.preface_timeout_s)?;
        let age = secs("max-connection-age-s", self.max_connection_age_s)?;
        s.max_connection_age = (!age.is_zero()).then_some(age);
        let idle = secs("idle-timeout-s", self.idle_timeout_s)?;
        s.idle_timeout = (!idle.is_zero()).then_some(idle);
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

/// How long the runtime may take to stop after the server has: blocking
/// work still running (cancelled when the grace ended) is left behind.
pub const RUNTIME_STOP: Duration = Duration::from_millis(300);

/// Runs the server until a termination signal, then shuts down gracefully:
/// the process exits within the shutdown grace plus about
/// [`RUNTIME_STOP`] even with work still running.
pub fn run(args: ServeArgs) -> Result<(), CliError> {
    let config = args.config()?;
    let rt = runtime()?;
    let result = rt.block_on(async move {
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
    });
    // Do not wait for leftover `spawn_blocking` work at runtime drop.
    rt.shutdown_timeout(RUNTIME_STOP);
    result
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

    #[test]
    fn max_plan_constraint_units_defaults_to_the_published_limit_and_is_settable() {
        // (FWAV_MAX_PLAN_CONSTRAINT_UNITS unset in the test environment.)
        let default = serve(&[]).config().unwrap();
        assert_eq!(
            default.limits.max_plan_constraint_units,
            crate::api::DEFAULT_MAX_PLAN_CONSTRAINT_UNITS
        );
        let raised = serve(&["--max-plan-constraint-units", "1200"])
            .config()
            .unwrap();
        assert_eq!(raised.limits.max_plan_constraint_units, 1200);
        let zero = serve(&["--max-plan-constraint-units", "0"])
            .config()
            .unwrap_err();
        assert!(
            zero.to_string().contains("--max-plan-constraint-units"),
            "{zero}"
        );
        assert!(
            Cli::try_parse_from(["fwav", "serve", "--max-plan-constraint-units", "-1"]).is_err()
        );
    }
}
