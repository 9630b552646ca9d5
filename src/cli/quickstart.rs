//! `fwav quickstart`: start the server, send a first planning request on the
//! embedded example `examples/quickstart-plan.json` through a real gRPC
//! client, print the answer, and keep serving until Ctrl-C (or stop at once
//! with `--exit`).

use super::{CliError, client, print_json, runtime, serve};
use crate::api::pb;
use crate::server::{RunningServer, termination_signal};

/// The embedded first request: the paper's Case (c) waypoints.
pub const QUICKSTART_REQUEST: &str = include_str!("../../examples/quickstart-plan.json");

/// Arguments of `fwav quickstart`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Server settings (as for `fwav serve`).
    #[command(flatten)]
    pub serve: serve::ServeArgs,
    /// How the quickstart's own client reaches the server it starts: with
    /// --tls-cert it needs --ca-cert (and, with --tls-client-ca, a client
    /// certificate); with --tokens, a token with the `plan` scope.
    #[command(flatten)]
    pub client: client::ClientArgs,
    /// Stop after printing the answer instead of serving on.
    #[arg(long)]
    pub exit: bool,
}

/// Runs the quickstart.
pub fn run(args: Args) -> Result<(), CliError> {
    let config = args.serve.config()?;
    let config_has_tls = config.security.tls.is_some();
    let request: pb::PlanTrajectoryRequest = serde_json::from_str(QUICKSTART_REQUEST)
        .map_err(|e| CliError::Other(format!("embedded quickstart request: {e}")))?;
    runtime()?.block_on(async move {
        let terminated = termination_signal()
            .map_err(|e| CliError::Other(format!("cannot install signal handlers: {e}")))?;
        let server = RunningServer::start(config).await?;
        let tls = config_has_tls;
        let url = format!(
            "{}://{}",
            if tls { "https" } else { "http" },
            server.local_addr()
        );
        let channel = args.client.connect(&url).await?;
        let mut info = pb::info_service_client::InfoServiceClient::new(channel.clone());
        let about = info
            .get_server_info(pb::GetServerInfoRequest {})
            .await?
            .into_inner();
        eprintln!(
            "fwav {} ({}) serving {} at {url}",
            about.server_version, about.build, about.api_version
        );
        let mut planner = pb::planning_service_client::PlanningServiceClient::new(channel);
        eprintln!("PlanTrajectory on the embedded example (examples/quickstart-plan.json):");
        match planner.plan_trajectory(request).await {
            Ok(answer) => {
                let seconds: f64 = answer
                    .metadata()
                    .get(crate::api::planning::SOLVE_TIME_HEADER)
                    .and_then(|v| v.to_str().ok())
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(f64::NAN);
                let answer = answer.into_inner();
                print_json(&answer)?;
                let r = answer.report.clone().unwrap_or_default();
                eprintln!(
                    "{:?}: {} segments, {:.1} s, snap cost {:.4}, certified max horizontal speed {:.3} m/s, \
                     max heading rate {:.3} rad/s, solved in {:.2} ms {}",
                    answer.status(),
                    r.segment_durations_s.len(),
                    r.total_duration_s,
                    r.cost,
                    r.max_horizontal_speed_m_per_s,
                    r.max_heading_rate_rad_per_s,
                    seconds * 1e3,
                    answer.reason
                );
            }
            Err(status) => eprintln!(
                "PlanTrajectory answered {:?}: {}",
                status.code(),
                status.message()
            ),
        }
        if args.exit {
            return Ok(server.shutdown().await?);
        }
        if tls {
            eprintln!("serving on {url}; Ctrl-C to stop");
        } else {
            eprintln!(
                "serving on {url}; try `grpcurl -plaintext {} list`; Ctrl-C to stop",
                server.local_addr()
            );
        }
        let signal = server.shutdown_signal();
        tokio::spawn(async move {
            terminated.await;
            signal.trigger();
        });
        Ok(server.wait().await?)
    })
}
