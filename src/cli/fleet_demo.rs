//! `fwav fleet-demo`: start the server (with its admin listener) and fly
//! `--vehicles N` simulated vehicles over real TrackControl streams, one
//! task per vehicle, until Ctrl-C. Each vehicle is an in-process simulator
//! ([`crate::sim::Simulator`], with motion capture) paced to wall-clock
//! time, starting from its own place on a 3 m grid; it flies the planner's
//! examples (`examples/*.json`, embedded, planned once at start through
//! PlanTrajectory) one after the other, in a loop. A flight ends 2 s after
//! its trajectory, unless an operator's HOLD keeps it (until a RESUME or
//! ABORT, or 10 minutes); an operator's ABORT ends it at once, and the
//! vehicle starts its next flight.
//!
//! Principal types: [`Args`] and [`Flight`] (one flight's summary).

use std::sync::Arc;
use std::time::Duration;

use nalgebra::Vector3;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;

use super::client::{AuthChannel, ClientArgs};
use super::{CliError, runtime, serve};
use crate::api::pb;
use crate::server::{RunningServer, termination_signal};
use crate::sim::{ActuatorCommand, MotionCapture, MotionCaptureConfig, SimConfig, Simulator};
use crate::vehicle::VehicleParams;

/// The embedded planning requests the vehicles fly (name, request JSON).
pub const EXAMPLES: &[(&str, &str)] = &[
    ("line", include_str!("../../examples/line.json")),
    (
        "case-c-heading-limited",
        include_str!("../../examples/case-c-heading-limited.json"),
    ),
    (
        "case-a-ball",
        include_str!("../../examples/case-a-ball.json"),
    ),
    (
        "case-b-wall",
        include_str!("../../examples/case-b-wall.json"),
    ),
];

/// Most vehicles a demo flies.
pub const MAX_VEHICLES: usize = 64;

/// Control period of the simulated vehicles, s (50 Hz).
pub const CONTROL_PERIOD_S: f64 = 0.02;

/// Longest flight, s (an operator's HOLD keeps a flight going until then).
pub const MAX_FLIGHT_S: f64 = 600.0;

/// Arguments of `fwav fleet-demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Server settings (as for `fwav serve`).
    #[command(flatten)]
    pub serve: serve::ServeArgs,
    /// How the demo's vehicles reach the server: with --tokens, a token with
    /// the `plan` and `control` scopes.
    #[command(flatten)]
    pub client: ClientArgs,
    /// Number of simulated vehicles (1-64).
    #[arg(long, default_value_t = 4)]
    pub vehicles: usize,
    /// Stop after this many seconds instead of at Ctrl-C (for tests).
    #[arg(long)]
    pub duration_s: Option<f64>,
}

/// What one flight did.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    /// Commands received.
    pub commands: u64,
    /// The SessionEnd's reason, when one came.
    pub end: Option<pb::SessionEndReason>,
}

/// Where vehicle `i` starts: a 3 m grid, four to a row, 1 m up.
pub fn start_position(i: usize) -> Vector3<f64> {
    Vector3::new(3.0 * (i % 4) as f64, 3.0 * (i / 4) as f64, 1.0)
}

/// Runs the demo.
pub fn run(args: Args) -> Result<(), CliError> {
    if args.vehicles == 0 || args.vehicles > MAX_VEHICLES {
        return Err(CliError::Other(format!(
            "--vehicles must be within 1..={MAX_VEHICLES}, got {}",
            args.vehicles
        )));
    }
    if let Some(d) = args.duration_s
        && !(d.is_finite() && d > 0.0)
    {
        return Err(CliError::Other(format!(
            "--duration-s must be > 0, got {d}"
        )));
    }
    let config = args.serve.config()?;
    let tls = config.security.tls.is_some();
    runtime()?.block_on(async move {
        let terminated = termination_signal()
            .map_err(|e| CliError::Other(format!("cannot install signal handlers: {e}")))?;
        let server = RunningServer::start(config).await?;
        let url = format!(
            "{}://{}",
            if tls { "https" } else { "http" },
            server.local_addr()
        );
        let channel = args.client.connect(&url).await?;
        let trajectories = Arc::new(plan_examples(channel.clone()).await?);
        eprintln!(
            "fwav fleet-demo: {} vehicles flying {} on {url}",
            args.vehicles,
            trajectories
                .iter()
                .map(|(n, _)| n.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
        if let Some(admin) = server.admin_addr() {
            eprintln!("fleet page: http://{admin}/ (metrics: http://{admin}/metrics)");
        }
        eprintln!(
            "watch them: grpcurl -plaintext -d '{{\"rate_hz\": 2}}' {} fwav.v1.FleetService/WatchSessions",
            server.local_addr()
        );
        eprintln!(
            "hold one:   grpcurl -plaintext -d '{{\"session_id\": \"s1\", \"action\": \"OPERATOR_ACTION_HOLD\", \"reason\": \"demo\"}}' {} fwav.v1.FleetService/CommandSession",
            server.local_addr()
        );
        eprintln!("Ctrl-C to stop");
        let shutdown = server.shutdown_signal();
        for i in 0..args.vehicles {
            let channel = channel.clone();
            let trajectories = trajectories.clone();
            let shutdown = shutdown.clone();
            tokio::spawn(async move {
                let mut k = i;
                while !shutdown.is_triggered() {
                    let (name, trajectory) = &trajectories[k % trajectories.len()];
                    k += 1;
                    let label = format!("vehicle-{i} {name}");
                    match fly(channel.clone(), trajectory.clone(), start_position(i), &label).await {
                        Ok(f) => tracing::info!(%label, commands = f.commands, end = ?f.end, "flight done"),
                        Err(e) => {
                            tracing::warn!(%label, error = %e, "flight failed");
                            tokio::time::sleep(Duration::from_secs(1)).await;
                        }
                    }
                }
            });
        }
        let signal = shutdown.clone();
        let limit = args.duration_s;
        tokio::spawn(async move {
            match limit {
                Some(s) => {
                    tokio::select! {
                        () = terminated => {}
                        () = tokio::time::sleep(Duration::from_secs_f64(s)) => {}
                    }
                }
                None => terminated.await,
            }
            signal.trigger();
        });
        Ok(server.wait().await?)
    })
}

/// Plans every example through PlanTrajectory; the ones that plan OK.
async fn plan_examples(channel: AuthChannel) -> Result<Vec<(String, pb::Trajectory)>, CliError> {
    let mut planner = pb::planning_service_client::PlanningServiceClient::new(channel);
    let mut out = Vec::new();
    for (name, text) in EXAMPLES {
        let request: pb::PlanTrajectoryRequest = serde_json::from_str(text)
            .map_err(|e| CliError::Other(format!("embedded example {name}: {e}")))?;
        let answer = planner.plan_trajectory(request).await?.into_inner();
        match answer.trajectory {
            Some(t) if answer.status() == pb::PlanStatus::Ok => out.push(((*name).to_owned(), t)),
            _ => tracing::warn!(name, reason = %answer.reason, "example did not plan; skipped"),
        }
    }
    if out.is_empty() {
        return Err(CliError::Other("no example planned".into()));
    }
    Ok(out)
}

/// Flies one vehicle from `start` along `trajectory` over one TrackControl
/// stream, paced to wall-clock time (see the module docs for its end).
pub async fn fly(
    channel: AuthChannel,
    trajectory: pb::Trajectory,
    start: Vector3<f64>,
    label: &str,
) -> Result<Flight, CliError> {
    use pb::track_control_request::Message as In;
    use pb::track_control_response::Message as Out;
    let params = VehicleParams::default();
    let trim = Simulator::trim_hover(&params, start);
    let config = SimConfig {
        control_period_s: Some(CONTROL_PERIOD_S),
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(&params, config, trim.state)?;
    let mut cmd: ActuatorCommand = trim.command;
    let mut mocap = MotionCapture::new(MotionCaptureConfig::default())?;
    let duration: f64 = trajectory.segments.iter().map(|s| s.duration_s).sum();
    let (tx, rx) = mpsc::channel(8);
    let first = pb::SessionStart {
        trajectory: Some(trajectory),
        start_mode: pb::StartMode::StabiliseThenTrack as i32,
        stabilise_duration_s: Some(1.0),
        origin_policy: pb::OriginPolicy::CurrentPosition as i32,
        watchdog_timeout_s: Some(2.0),
        session_label: label.to_owned(),
        ..Default::default()
    };
    let request = |m| pb::TrackControlRequest { message: Some(m) };
    tx.send(request(In::Start(first)))
        .await
        .map_err(|_| CliError::Other("stream closed".into()))?;
    let mut control = pb::control_service_client::ControlServiceClient::new(channel);
    let mut answers = control
        .track_control(ReceiverStream::new(rx))
        .await?
        .into_inner();
    match answers.message().await? {
        Some(pb::TrackControlResponse {
            message: Some(Out::Accepted(_)),
        }) => {}
        other => return Err(CliError::Other(format!("no SessionAccepted: {other:?}"))),
    }
    let wall0 = tokio::time::Instant::now();
    let mut latest = mocap.update(sim.time_s(), sim.state());
    let mut seq = 0u64;
    let mut held = false;
    let mut commands = 0u64;
    loop {
        if sim.control_due()
            && let Some(m) = latest
        {
            let t = sim.time_s();
            if (t > duration + 1.0 + 2.0 && !held) || t > MAX_FLIGHT_S {
                break;
            }
            tokio::time::sleep_until(wall0 + Duration::from_secs_f64(t)).await;
            seq += 1;
            let state = crate::api::convert::control::measurement_to_pb(seq, &m);
            if tx.send(request(In::State(state))).await.is_err() {
                break;
            }
            match answers.message().await? {
                Some(pb::TrackControlResponse {
                    message: Some(Out::Command(c)),
                }) => {
                    commands += 1;
                    if let Some(o) = &c.operator_override {
                        held = o.action() == pb::OperatorAction::Hold;
                    }
                    cmd = ActuatorCommand::new(c.flap_frequency_hz, c.rudder_rad, c.elevator_rad);
                }
                Some(pb::TrackControlResponse {
                    message: Some(Out::End(e)),
                }) => {
                    return Ok(Flight {
                        commands,
                        end: Some(e.reason()),
                    });
                }
                _ => {
                    return Ok(Flight {
                        commands,
                        end: None,
                    });
                }
            }
        }
        if sim.step(&cmd).is_err() {
            break;
        }
        latest = mocap.update(sim.time_s(), sim.state()).or(latest);
    }
    drop(tx);
    let mut end = None;
    while let Some(r) = answers.message().await? {
        if let Some(Out::End(e)) = r.message {
            end = Some(e.reason());
        }
    }
    Ok(Flight { commands, end })
}
