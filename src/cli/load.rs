//! `fwav load`: a bounded load generator for a running fwav server.
//!
//! It sends a fixed number of requests (or TrackControl states) from a fixed
//! number of concurrent workers, stops at `--requests` or `--max-duration-s`
//! whichever comes first, and prints throughput and latency percentiles as
//! JSON. Point it only at servers you run (e.g. on loopback).
//!
//! ```sh
//! fwav serve --listen 127.0.0.1:50051 &
//! fwav load --addr http://127.0.0.1:50051 --rpc plan --concurrency 4 --requests 2000
//! fwav load --addr http://127.0.0.1:50051 --rpc track --concurrency 8 --requests 4000
//! # paced: 100 sessions at 100 Hz for 10 s after 1 s of warm-up (cli::paced)
//! fwav load --addr http://127.0.0.1:50051 --rpc track --concurrency 100 --rate-hz 100 --duration-s 10
//! # against a TLS server with tokens (README, "Securing the service")
//! FWAV_TOKEN_FILE=planner.token fwav load --addr https://localhost:50051 --ca-cert ca.pem --rpc plan
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;
use tokio::sync::mpsc;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::ReceiverStream;
use tonic::service::interceptor::InterceptedService;

use super::client::{AuthChannel, ClientArgs, connect_endpoint};
use super::{CliError, print_json, read_json, runtime};
use crate::api::pb;

/// Which RPC to load.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadRpc {
    /// GetServerInfo (transport overhead only).
    Info,
    /// PlanTrajectory with `--request` or the embedded quickstart request.
    Plan,
    /// EvaluateFlatness on the authors' line (10 s) at 100 Hz.
    Flatness,
    /// TrackControl: each worker runs one session and sends its share of
    /// states back to back, waiting for each command (round-trip latency);
    /// with `--rate-hz`, paced sessions on a fixed schedule instead
    /// ([`super::paced`]).
    Track,
}

/// Arguments of `fwav load`.
#[derive(Debug, Clone, clap::Args)]
pub struct LoadArgs {
    /// Server address.
    #[arg(long, default_value = "http://127.0.0.1:50051")]
    pub addr: String,
    /// RPC to load.
    #[arg(long, value_enum, default_value = "plan")]
    pub rpc: LoadRpc,
    /// Concurrent workers (each with its own HTTP/2 connection), 1..=4096;
    /// with `--rate-hz`, the number of paced sessions.
    #[arg(long, default_value_t = 4)]
    pub concurrency: usize,
    /// Paced mode (`--rpc track` only): every session sends one state every
    /// 1/R s on a fixed schedule, without waiting for answers; in (0, 10000].
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Paced mode: the measured window, s, in (0, 3600].
    #[arg(long, default_value_t = 10.0)]
    pub duration_s: f64,
    /// Paced mode: states sent before the measured window (not measured),
    /// s, in [0, 600].
    #[arg(long, default_value_t = 1.0)]
    pub warmup_s: f64,
    /// Paced mode: HTTP/2 connections the sessions are spread over
    /// (round-robin); default one per 100 sessions.
    #[arg(long)]
    pub connections: Option<usize>,
    /// Paced mode: PID of the server (on this machine, Linux) whose
    /// resident memory (`/proc/<pid>/status` VmRSS) is reported before and
    /// after the sessions open.
    #[arg(long)]
    pub server_pid: Option<u32>,
    /// Paced mode: fleet watchers (FleetService/WatchSessions streams, on
    /// their own connection) during the run, 0..=64 (the server refuses
    /// more than its `max_fleet_watchers`, default 16). With tokens, the
    /// token needs the `operator` scope too.
    #[arg(long, default_value_t = 0)]
    pub watchers: usize,
    /// Paced mode: snapshot rate of each watcher, Hz, in [1, 20].
    #[arg(long, default_value_t = 10.0)]
    pub watch_rate_hz: f64,
    /// Total requests (states, for `track`), 1..=10,000,000.
    #[arg(long, default_value_t = 1000)]
    pub requests: usize,
    /// Stop after this many seconds even if requests remain, (0, 3600].
    #[arg(long, default_value_t = 60.0)]
    pub max_duration_s: f64,
    /// PlanTrajectoryRequest in proto3 JSON, for `--rpc plan`.
    #[arg(long)]
    pub request: Option<PathBuf>,
    /// TLS and token settings.
    #[command(flatten)]
    pub client: ClientArgs,
}

/// The load generator's result.
#[derive(Debug, Serialize)]
pub struct LoadReport {
    /// RPC loaded.
    pub rpc: LoadRpc,
    /// Workers.
    pub concurrency: usize,
    /// Calls completed (successfully or not).
    pub completed: usize,
    /// Calls answered OK.
    pub ok: usize,
    /// Non-OK answers by gRPC code name.
    pub errors: BTreeMap<String, usize>,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Completed calls per second.
    pub throughput_per_s: f64,
    /// Latency percentiles of OK calls, microseconds.
    pub latency_us: Percentiles,
    /// `track`: sessions the server drained (its shutdown command answers
    /// no state, so it is neither an answer nor an error; the state in
    /// flight then is not counted).
    pub sessions_drained: usize,
}

/// Latency percentiles, microseconds.
#[derive(Debug, Default, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Percentiles {
    /// Percentiles of `samples` (sorted in place).
    pub fn of(samples: &mut [Duration]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        samples.sort_unstable();
        let at = |q: f64| {
            let i = ((samples.len() as f64 - 1.0) * q).round() as usize;
            samples[i].as_secs_f64() * 1e6
        };
        let mean =
            samples.iter().map(Duration::as_secs_f64).sum::<f64>() / samples.len() as f64 * 1e6;
        Self {
            p50: at(0.5),
            p90: at(0.9),
            p99: at(0.99),
            p999: at(0.999),
            max: at(1.0),
            mean,
        }
    }
}

#[derive(Default)]
struct WorkerResult {
    latencies: Vec<Duration>,
    errors: BTreeMap<String, usize>,
    drained: bool,
}

impl WorkerResult {
    fn record(&mut self, started: Instant, outcome: Result<(), tonic::Status>) {
        match outcome {
            Ok(()) => self.latencies.push(started.elapsed()),
            Err(s) => *self.errors.entry(format!("{:?}", s.code())).or_default() += 1,
        }
    }
}

/// The line x = 0.4 t for 10 s, as the authors flew it.
fn line_trajectory() -> pb::Trajectory {
    pb::Trajectory {
        segments: vec![pb::PolynomialSegment {
            duration_s: 10.0,
            x: vec![0.0, 0.4],
            y: vec![0.0],
            z: vec![0.0],
        }],
    }
}

/// Runs the load generator.
pub fn run(args: LoadArgs) -> Result<(), CliError> {
    if args.concurrency == 0 || args.concurrency > 4096 {
        return Err(CliError::Other(format!(
            "--concurrency must be in 1..=4096, got {}",
            args.concurrency
        )));
    }
    if args.requests == 0 || args.requests > 10_000_000 {
        return Err(CliError::Other(format!(
            "--requests must be in 1..=10000000, got {}",
            args.requests
        )));
    }
    if !(args.max_duration_s > 0.0 && args.max_duration_s <= 3600.0) {
        return Err(CliError::Other(format!(
            "--max-duration-s must be in (0, 3600], got {}",
            args.max_duration_s
        )));
    }
    if let Some(rate_hz) = args.rate_hz {
        let cfg = paced_config(&args, rate_hz)?;
        let report = runtime()?.block_on(async {
            let channels = connect(&args, connections(&args)).await?;
            super::paced::run(cfg, channels, Some(watch_connector(&args))).await
        })?;
        return print_json(&report);
    }
    let plan_request: pb::PlanTrajectoryRequest = match &args.request {
        Some(path) => read_json(path, "PlanTrajectoryRequest")?,
        None => serde_json::from_str(super::quickstart::QUICKSTART_REQUEST)
            .map_err(|e| CliError::Other(format!("embedded request: {e}")))?,
    };
    let report = runtime()?.block_on(load(args, Arc::new(plan_request)))?;
    print_json(&report)
}

/// The paced run's settings from the flags, checked.
pub fn paced_config(args: &LoadArgs, rate_hz: f64) -> Result<super::paced::PacedConfig, CliError> {
    if args.rpc != LoadRpc::Track {
        return Err(CliError::Other("--rate-hz needs --rpc track".into()));
    }
    if !(rate_hz > 0.0 && rate_hz <= 10_000.0) {
        return Err(CliError::Other(format!(
            "--rate-hz must be in (0, 10000], got {rate_hz}"
        )));
    }
    if !(args.duration_s > 0.0 && args.duration_s <= 3600.0) {
        return Err(CliError::Other(format!(
            "--duration-s must be in (0, 3600], got {}",
            args.duration_s
        )));
    }
    if !(args.warmup_s >= 0.0 && args.warmup_s <= 600.0) {
        return Err(CliError::Other(format!(
            "--warmup-s must be in [0, 600], got {}",
            args.warmup_s
        )));
    }
    if matches!(args.connections, Some(k) if k == 0 || k > args.concurrency) {
        return Err(CliError::Other(format!(
            "--connections must be in 1..=--concurrency ({}), got {:?}",
            args.concurrency, args.connections
        )));
    }
    if args.watchers > 64 {
        return Err(CliError::Other(format!(
            "--watchers must be in 0..=64, got {}",
            args.watchers
        )));
    }
    if !(1.0..=20.0).contains(&args.watch_rate_hz) {
        return Err(CliError::Other(format!(
            "--watch-rate-hz must be in [1, 20], got {}",
            args.watch_rate_hz
        )));
    }
    Ok(super::paced::PacedConfig {
        watchers: args.watchers,
        watch_rate_hz: args.watch_rate_hz,
        sessions: args.concurrency,
        rate_hz,
        duration_s: args.duration_s,
        warmup_s: args.warmup_s,
        server_pid: args.server_pid,
    })
}

/// Opens one more connection like [`connect`]'s, for the fleet watchers.
pub fn watch_connector(args: &LoadArgs) -> super::paced::WatchConnector {
    let args = args.clone();
    Box::new(move || {
        Box::pin(async move {
            connect(&args, 1)
                .await?
                .pop()
                .ok_or_else(|| CliError::Other("no connection".into()))
        })
    })
}

/// Connections of a paced run: `--connections`, else one per
/// [`super::paced::SESSIONS_PER_CONNECTION`] sessions.
pub fn connections(args: &LoadArgs) -> usize {
    args.connections.unwrap_or_else(|| {
        args.concurrency
            .div_ceil(super::paced::SESSIONS_PER_CONNECTION)
    })
}

/// `n` channels (HTTP/2 connections, TCP_NODELAY) with the token.
pub async fn connect(args: &LoadArgs, n: usize) -> Result<Vec<AuthChannel>, CliError> {
    let mut channels = Vec::with_capacity(n);
    let bearer = args.client.bearer()?;
    for _ in 0..n {
        let endpoint = args.client.endpoint(&args.addr)?.tcp_nodelay(true);
        channels.push(InterceptedService::new(
            connect_endpoint(endpoint, &args.addr).await?,
            bearer.clone(),
        ));
    }
    Ok(channels)
}

async fn load(
    args: LoadArgs,
    plan_request: Arc<pb::PlanTrajectoryRequest>,
) -> Result<LoadReport, CliError> {
    let deadline = Instant::now() + Duration::from_secs_f64(args.max_duration_s);
    let per_worker = |w: usize| {
        args.requests / args.concurrency + usize::from(w < args.requests % args.concurrency)
    };
    let channels = connect(&args, args.concurrency).await?;
    let started = Instant::now();
    let mut tasks = Vec::with_capacity(args.concurrency);
    for (w, channel) in channels.into_iter().enumerate() {
        let n = per_worker(w);
        let rpc = args.rpc;
        let plan_request = plan_request.clone();
        tasks.push(tokio::spawn(async move {
            worker(rpc, channel, n, deadline, &plan_request).await
        }));
    }
    let mut latencies = Vec::with_capacity(args.requests);
    let mut errors = BTreeMap::new();
    let mut drained = 0;
    for t in tasks {
        let r = t
            .await
            .map_err(|e| CliError::Other(format!("worker failed: {e}")))?;
        drained += usize::from(r.drained);
        latencies.extend(r.latencies);
        for (k, v) in r.errors {
            *errors.entry(k).or_default() += v;
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let ok = latencies.len();
    let completed = ok + errors.values().sum::<usize>();
    Ok(LoadReport {
        rpc: args.rpc,
        concurrency: args.concurrency,
        completed,
        ok,
        errors,
        wall_time_s: wall,
        throughput_per_s: completed as f64 / wall.max(1e-9),
        latency_us: Percentiles::of(&mut latencies),
        sessions_drained: drained,
    })
}

async fn worker(
    rpc: LoadRpc,
    channel: AuthChannel,
    n: usize,
    deadline: Instant,
    plan_request: &pb::PlanTrajectoryRequest,
) -> WorkerResult {
    let mut out = WorkerResult {
        latencies: Vec::with_capacity(n),
        ..Default::default()
    };
    match rpc {
        LoadRpc::Info => {
            let mut c = pb::info_service_client::InfoServiceClient::new(channel);
            for _ in 0..n {
                if Instant::now() > deadline {
                    break;
                }
                let t = Instant::now();
                let r = c
                    .get_server_info(pb::GetServerInfoRequest {})
                    .await
                    .map(|_| ());
                out.record(t, r);
            }
        }
        LoadRpc::Plan => {
            let mut c = pb::planning_service_client::PlanningServiceClient::new(channel);
            for _ in 0..n {
                if Instant::now() > deadline {
                    break;
                }
                let t = Instant::now();
                let r = c.plan_trajectory(plan_request.clone()).await.map(|_| ());
                out.record(t, r);
            }
        }
        LoadRpc::Flatness => {
            let mut c = pb::flatness_service_client::FlatnessServiceClient::new(channel);
            let req = pb::EvaluateFlatnessRequest {
                trajectory: Some(line_trajectory()),
                sampling: Some(pb::Sampling {
                    rate_hz: 100.0,
                    ..Default::default()
                }),
                ..Default::default()
            };
            for _ in 0..n {
                if Instant::now() > deadline {
                    break;
                }
                let t = Instant::now();
                let r = c.evaluate_flatness(req.clone()).await.map(|_| ());
                out.record(t, r);
            }
        }
        LoadRpc::Track => track_worker(channel, n, deadline, &mut out).await,
    }
    out
}

/// The SessionStart of every load session: the line, tracking at once,
/// a 5 s watchdog.
pub fn track_session_start() -> pb::SessionStart {
    pb::SessionStart {
        trajectory: Some(line_trajectory()),
        start_mode: pb::StartMode::TrackImmediately as i32,
        watchdog_timeout_s: Some(5.0),
        session_label: "fwav-load".into(),
        ..Default::default()
    }
}

/// A state hovering level at (0, 0, 1) m, at rest.
pub fn hover_state(sequence: u64, sample_time_s: f64) -> pb::VehicleState {
    pb::VehicleState {
        sequence,
        sample_time_s,
        position_m: Some(pb::Vector3 {
            x: 0.0,
            y: 0.0,
            z: 1.0,
        }),
        velocity_m_per_s: Some(pb::Vector3::default()),
        attitude: Some(pb::Quaternion {
            w: 1.0,
            ..Default::default()
        }),
        angular_velocity_rad_per_s: Some(pb::Vector3::default()),
    }
}

/// One TrackControl session sending `n` hover states back to back.
async fn track_worker(channel: AuthChannel, n: usize, deadline: Instant, out: &mut WorkerResult) {
    use pb::track_control_request::Message as Req;
    use pb::track_control_response::Message as Resp;
    let mut c = pb::control_service_client::ControlServiceClient::new(channel);
    let (tx, rx) = mpsc::channel(4);
    if tx
        .send(pb::TrackControlRequest {
            message: Some(Req::Start(track_session_start())),
        })
        .await
        .is_err()
    {
        return;
    }
    let mut responses = match c.track_control(ReceiverStream::new(rx)).await {
        Ok(r) => r.into_inner(),
        Err(s) => return out.record(Instant::now(), Err(s)),
    };
    // The first answer accepts the session.
    match responses.next().await {
        Some(Ok(pb::TrackControlResponse {
            message: Some(Resp::Accepted(_)),
        })) => {}
        Some(Err(s)) => return out.record(Instant::now(), Err(s)),
        _ => {
            return out.record(
                Instant::now(),
                Err(tonic::Status::unknown("session not accepted")),
            );
        }
    }
    for seq in 1..=n as u64 {
        if Instant::now() > deadline {
            break;
        }
        let t = Instant::now();
        if tx
            .send(pb::TrackControlRequest {
                message: Some(Req::State(hover_state(seq, seq as f64 * 0.01))),
            })
            .await
            .is_err()
        {
            break;
        }
        let r = match responses.next().await {
            Some(Ok(pb::TrackControlResponse {
                message: Some(Resp::Command(cmd)),
            })) if cmd.trigger() == pb::CommandTrigger::Shutdown => {
                // The server drained the session: its final command answers
                // no state; the state in flight stays unanswered.
                out.drained = true;
                break;
            }
            Some(Ok(pb::TrackControlResponse {
                message: Some(Resp::Command(cmd)),
            })) if cmd.sequence == seq => Ok(()),
            Some(Ok(other)) => Err(tonic::Status::unknown(format!(
                "unexpected answer {other:?}"
            ))),
            Some(Err(s)) => Err(s),
            None => Err(tonic::Status::unknown("stream ended")),
        };
        let stop = r.is_err();
        out.record(t, r);
        if stop {
            break;
        }
    }
    drop(tx);
    while responses.next().await.is_some() {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_samples() {
        let mut s: Vec<Duration> = (1..=100).rev().map(Duration::from_micros).collect();
        let p = Percentiles::of(&mut s);
        assert_eq!(p.max, 100.0);
        assert!((p.p50 - 50.0).abs() <= 1.0, "{}", p.p50);
        assert!((p.p99 - 99.0).abs() <= 1.0, "{}", p.p99);
        assert!((p.mean - 50.5).abs() < 1e-9);
        assert_eq!(Percentiles::of(&mut []).max, 0.0);
    }
}
