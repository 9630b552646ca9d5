//! The `fwav` command line: `serve`, `quickstart`, `fleet-demo`, `info`, and offline
//! front ends to the core (`plan`, `flatness`, `simulate`, `evaluate`) that
//! read and write the same proto3 JSON as the wire.
//!
//! Principal types: [`Cli`] (the parsed command line) and [`CliError`].
//!
//! ```
//! use clap::Parser;
//! let cli = fwav::cli::Cli::try_parse_from(["fwav", "serve", "--listen", "127.0.0.1:0"]).unwrap();
//! assert!(matches!(cli.command, fwav::cli::Command::Serve(_)));
//! ```

pub mod client;
pub mod evaluate;
pub mod flatness;
pub mod fleet_demo;
pub mod load;
pub mod paced;
pub mod plan;
pub mod plot;
pub mod quickstart;
pub mod serve;
pub mod simulate;

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};
use serde::Serialize;
use serde::de::DeserializeOwned;
use thiserror::Error;

use crate::api::{convert, pb};
use crate::error::InvalidInput;
use crate::trajectory::Trajectory;

/// fwav: minimum-snap planning, differential flatness and tracking control
/// for flapping-wing aerial vehicles, as a gRPC service.
#[derive(Debug, Parser)]
#[command(name = "fwav", version, about, long_about = None)]
pub struct Cli {
    /// Log filter (tracing `EnvFilter` syntax), e.g. `info` or `fwav=debug`.
    #[arg(
        long = "log-filter",
        global = true,
        env = "FWAV_LOG",
        default_value = "info"
    )]
    pub log: String,
    /// Log format: `text` or `json`.
    #[arg(long, global = true, env = "FWAV_LOG_FORMAT", default_value = "text")]
    pub log_format: LogFormat,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Log output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the gRPC server.
    Serve(serve::ServeArgs),
    /// Start the server, send it a first planning request on an embedded
    /// example, print the answer, and keep serving (or exit with --exit).
    Quickstart(quickstart::Args),
    /// Print GetServerInfo (of a running server with --addr, else of this build).
    Info(InfoArgs),
    /// Check a running server's gRPC health (exit 0 when SERVING); for
    /// container health checks and scripts.
    Health(HealthArgs),
    /// Plan a trajectory from a PlanTrajectoryRequest in proto3 JSON.
    Plan(plan::Args),
    /// Evaluate the differential flatness map along a trajectory.
    Flatness(flatness::Args),
    /// Simulate a closed-loop flight along a trajectory.
    Simulate(simulate::Args),
    /// Evaluate a recorded flight against its reference trajectory.
    Evaluate(evaluate::Args),
    /// Load a running server with a bounded number of requests and report
    /// throughput and latency percentiles.
    Load(load::LoadArgs),
    /// Start the server and fly N simulated vehicles over real TrackControl
    /// streams on the planner's examples, looping, until Ctrl-C (a fleet
    /// for FleetService).
    FleetDemo(fleet_demo::Args),
}

/// Arguments of `fwav info`.
#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// Server address, e.g. `http://127.0.0.1:50051`. Absent: this build's own info.
    #[arg(long)]
    pub addr: Option<String>,
    /// TLS and token settings for --addr.
    #[command(flatten)]
    pub client: client::ClientArgs,
}

/// Arguments of `fwav health`.
#[derive(Debug, clap::Args)]
pub struct HealthArgs {
    /// Server address.
    #[arg(
        long,
        env = "FWAV_HEALTH_ADDR",
        default_value = "http://127.0.0.1:50051"
    )]
    pub addr: String,
    /// Service to check (empty: the server as a whole).
    #[arg(long, default_value = "")]
    pub service: String,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 3.0)]
    pub timeout_s: f64,
    /// TLS settings (health needs no token).
    #[command(flatten)]
    pub client: client::ClientArgs,
}

/// Why a command failed.
#[derive(Debug, Error)]
pub enum CliError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file is not valid JSON for the expected message.
    #[error("{path}: not a valid {what} in proto3 JSON: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The expected message.
        what: &'static str,
        /// The cause.
        source: serde_json::Error,
    },
    /// The input is well-formed but invalid.
    #[error("invalid input: {0}")]
    Invalid(#[from] InvalidInput),
    /// A remote call failed.
    #[error("rpc failed: {0}")]
    Rpc(#[from] tonic::Status),
    /// The server failed.
    #[error(transparent)]
    Server(#[from] crate::server::ServerError),
    /// Standard output was closed by its reader (e.g. `| head -1`): the
    /// command ends quietly with success.
    #[error("standard output closed")]
    BrokenPipe,
    /// Anything else, with a message.
    #[error("{0}")]
    Other(String),
}

/// Parses the command line, sets up logging and runs the command. Returns
/// the process exit code.
pub fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    if let Err(e) = init_logging(&cli.log, cli.log_format) {
        eprintln!("error: {e}");
        return std::process::ExitCode::from(2);
    }
    match run(cli.command) {
        Ok(()) | Err(CliError::BrokenPipe) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            report_failure(&e, cli.log_format);
            std::process::ExitCode::FAILURE
        }
    }
}

/// The final error of a failed command on stderr: a plain `error: ...` line,
/// or, under `--log-format json`, one JSON log record (level ERROR, fields
/// `message` and `error`), so log collectors parse every line.
fn report_failure(e: &CliError, format: LogFormat) {
    match format {
        LogFormat::Text => eprintln!("error: {e}"),
        LogFormat::Json => tracing::error!(error = %e, "command failed"),
    }
}

/// Runs one command.
pub fn run(command: Command) -> Result<(), CliError> {
    match command {
        Command::Serve(a) => serve::run(a),
        Command::Quickstart(a) => quickstart::run(a),
        Command::Info(a) => info(a),
        Command::Health(a) => health(a),
        Command::Plan(a) => plan::run(a),
        Command::Flatness(a) => flatness::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Evaluate(a) => evaluate::run(a),
        Command::Load(a) => load::run(a),
        Command::FleetDemo(a) => fleet_demo::run(a),
    }
}

/// Whether log lines on stderr get ANSI colours: only on a terminal, and
/// not when `NO_COLOR` is set to a non-empty value (<https://no-color.org>).
///
/// ```
/// use fwav::cli::use_ansi;
/// assert!(use_ansi(true, None));
/// assert!(!use_ansi(false, None));
/// assert!(!use_ansi(true, Some("1")));
/// assert!(use_ansi(true, Some("")));
/// ```
pub fn use_ansi(is_terminal: bool, no_color: Option<&str>) -> bool {
    is_terminal && no_color.is_none_or(str::is_empty)
}

fn init_logging(filter: &str, format: LogFormat) -> Result<(), String> {
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_new(filter)
        .map_err(|e| format!("--log-filter (FWAV_LOG) {filter:?} is not a valid filter: {e}"))?;
    let no_color = std::env::var_os("NO_COLOR");
    let ansi = use_ansi(
        std::io::stderr().is_terminal(),
        no_color.as_ref().map(|v| v.to_str().unwrap_or("set")),
    );
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(ansi)
        .with_writer(std::io::stderr);
    // A second initialisation (tests) is harmless: keep the first.
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().try_init(),
    };
    Ok(())
}

fn info(args: InfoArgs) -> Result<(), CliError> {
    let answer = match args.addr {
        None => crate::api::info::InfoApi::new(Default::default()).info(),
        Some(addr) => runtime()?.block_on(async move {
            let mut client =
                pb::info_service_client::InfoServiceClient::new(args.client.connect(&addr).await?);
            Ok::<_, CliError>(
                client
                    .get_server_info(pb::GetServerInfoRequest {})
                    .await?
                    .into_inner(),
            )
        })?,
    };
    print_json(&answer)
}

fn health(args: HealthArgs) -> Result<(), CliError> {
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        return Err(CliError::Other(format!(
            "--timeout-s must be finite and > 0, got {}",
            args.timeout_s
        )));
    }
    let timeout = std::time::Duration::from_secs_f64(args.timeout_s);
    let addr = args.addr.clone();
    let status = runtime()?.block_on(async move {
        let check = async {
            let mut client = HealthClient::new(args.client.connect(&addr).await?);
            let r = client
                .check(HealthCheckRequest {
                    service: args.service.clone(),
                })
                .await?;
            Ok::<_, CliError>(r.into_inner().status())
        };
        tokio::time::timeout(timeout, check).await.map_err(|_| {
            CliError::Other(format!("no health answer from {addr} within {timeout:?}"))
        })?
    })?;
    write_stdout(status.as_str_name())?;
    if status == ServingStatus::Serving {
        Ok(())
    } else {
        Err(CliError::Other(format!(
            "server is {}",
            status.as_str_name()
        )))
    }
}

/// A multi-threaded tokio runtime for commands that need one.
pub fn runtime() -> Result<tokio::runtime::Runtime, CliError> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Other(format!("cannot start the async runtime: {e}")))
}

/// Reads a whole input: the file at `path`, or standard input when `path`
/// is `-`.
pub fn read_input(path: &Path) -> Result<String, CliError> {
    let io = |source| CliError::Io {
        path: path.to_owned(),
        source,
    };
    if path == Path::new("-") {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut std::io::stdin().lock(), &mut text).map_err(io)?;
        return Ok(text);
    }
    std::fs::read_to_string(path).map_err(io)
}

/// Reads a proto3 JSON message from a file or `-` (standard input); `what`
/// names it in errors.
pub fn read_json<T: DeserializeOwned>(path: &Path, what: &'static str) -> Result<T, CliError> {
    let text = read_input(path)?;
    serde_json::from_str(&text).map_err(|source| CliError::Json {
        path: path.to_owned(),
        what,
        source,
    })
}

/// Reads a wire trajectory from a file or `-`: a `Trajectory`
/// (`{"segments": [...]}`) or a `PlanTrajectoryResponse` (what `fwav plan`
/// prints), whose certified `trajectory` is taken; a plan answer that is
/// not PLAN_STATUS_OK is refused with its status and reason (its
/// `best_attempt` is never flown).
pub fn read_pb_trajectory(path: &Path) -> Result<pb::Trajectory, CliError> {
    let text = read_input(path)?;
    let json = |what, source| CliError::Json {
        path: path.to_owned(),
        what,
        source,
    };
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| json("Trajectory", e))?;
    let is_plan_answer = value.get("segments").is_none()
        && ["status", "trajectory", "best_attempt", "report"]
            .iter()
            .any(|k| value.get(k).is_some());
    if !is_plan_answer {
        return serde_json::from_value(value).map_err(|e| json("Trajectory", e));
    }
    let answer: pb::PlanTrajectoryResponse =
        serde_json::from_value(value).map_err(|e| json("PlanTrajectoryResponse", e))?;
    match (answer.status(), answer.trajectory) {
        (pb::PlanStatus::Ok, Some(t)) => Ok(t),
        (status, _) => Err(CliError::Other(format!(
            "{}: the plan answer is {}{}; it carries no certified trajectory to use",
            path.display(),
            status.as_str_name(),
            if answer.reason.is_empty() {
                String::new()
            } else {
                format!(" ({})", answer.reason)
            }
        ))),
    }
}

/// Reads a trajectory (see [`read_pb_trajectory`]) and validates it.
pub fn read_trajectory(path: &Path) -> Result<Trajectory, CliError> {
    let t = read_pb_trajectory(path)?;
    Ok(convert::trajectory_from_pb(&t).map_err(|e| e.within("trajectory"))?)
}

/// Writes `text` and a newline to standard output; a reader that closed
/// the pipe gives [`CliError::BrokenPipe`] (a quiet success), not a panic.
pub fn write_stdout(text: &str) -> Result<(), CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.write_all(b"\n"))
        .and_then(|()| out.flush())
        .map_err(stdout_error)
}

/// The error of a failed write to standard output.
pub fn stdout_error(e: std::io::Error) -> CliError {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        CliError::BrokenPipe
    } else {
        CliError::Other(format!("cannot write to standard output: {e}"))
    }
}

/// Prints a message as pretty proto3 JSON on stdout.
pub fn print_json<T: Serialize>(value: &T) -> Result<(), CliError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| CliError::Other(format!("cannot encode JSON: {e}")))?;
    write_stdout(&text)
}

/// Writes text to a file, naming it in errors.
pub fn write_file(path: &Path, contents: &str) -> Result<(), CliError> {
    std::fs::write(path, contents).map_err(|source| CliError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Writes bytes to a file, naming it in errors.
pub fn write_file_bytes(path: &Path, contents: &[u8]) -> Result<(), CliError> {
    std::fs::write(path, contents).map_err(|source| CliError::Io {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    #[test]
    fn command_line_definition_is_consistent() {
        super::Cli::command().debug_assert();
    }

    #[test]
    fn ansi_only_on_a_terminal_without_no_color() {
        use super::use_ansi;
        // Not a terminal (a pipe, a file, a container log): never colour.
        for no_color in [None, Some(""), Some("1"), Some("0"), Some("false")] {
            assert!(!use_ansi(false, no_color), "{no_color:?}");
        }
        // A terminal: colour unless NO_COLOR has a value (any value, even "0").
        assert!(use_ansi(true, None));
        assert!(use_ansi(true, Some("")));
        for v in ["1", "0", "false", "yes"] {
            assert!(!use_ansi(true, Some(v)), "NO_COLOR={v}");
        }
    }
}
