//! The binary the image runs, run the way the container runs it: `fwav serve`
//! as a child process with the container's environment (from
//! deploy/compose.yaml, FWAV_LISTEN moved to a free loopback port), the
//! chart's vehicle ConfigMap TOML through FWAV_VEHICLE, the Dockerfile's
//! HEALTHCHECK command, GetServerInfo, SIGTERM and JSON logs; and two
//! replicas side by side. Loopback only.

use crate::deploy_support;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use deploy_support::*;
use fwav::api::pb;
use fwav::vehicle::VehicleParams;

/// The environment the compose service gives the container.
fn container_env() -> BTreeMap<String, String> {
    let mut env = Dockerfile::load().stage("runtime").env();
    env.extend(compose_env(&compose_service()));
    env
}

/// A `fwav serve` child process and its stderr (JSON log lines).
struct Replica {
    child: Child,
    addr: String,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Replica {
    /// Starts `fwav serve` with `env` (FWAV_LISTEN on an OS-chosen loopback
    /// port) and waits for its "listening" log line.
    fn start(mut env: BTreeMap<String, String>) -> Self {
        env.insert("FWAV_LISTEN".into(), "127.0.0.1:0".into());
        env.insert("FWAV_ADMIN_LISTEN".into(), "127.0.0.1:0".into());
        let mut child = Command::new(env!("CARGO_BIN_EXE_fwav"))
            .arg("serve")
            .env_clear()
            .envs(&env)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start fwav serve");
        let stderr = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let mut r = Self {
            child,
            addr: String::new(),
            lines,
            seen: Vec::new(),
        };
        let listening = r.wait_for_message("fwav server listening", Duration::from_secs(30));
        r.addr = listening["fields"]["addr"]
            .as_str()
            .expect("listening line carries the address")
            .to_owned();
        r.wait_for_sigterm_handler(Duration::from_secs(10));
        r
    }

    /// Waits until the process catches SIGTERM. The server installs its
    /// handler just after it starts listening; a SIGTERM before that kills it
    /// with the default action (no drain, status "signal 15").
    fn wait_for_sigterm_handler(&self, limit: Duration) {
        let status = format!("/proc/{}/status", self.child.id());
        let deadline = Instant::now() + limit;
        loop {
            let text = std::fs::read_to_string(&status).expect("procfs");
            let caught = text
                .lines()
                .find_map(|l| l.strip_prefix("SigCgt:"))
                .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
                .expect("SigCgt line");
            if caught & (1 << (15 - 1)) != 0 {
                return;
            }
            assert!(
                Instant::now() < deadline,
                "no SIGTERM handler after {limit:?}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Waits for a JSON log line whose message is `message`.
    fn wait_for_message(&mut self, message: &str, limit: Duration) -> serde_json::Value {
        let deadline = Instant::now() + limit;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = match self.lines.recv_timeout(left) {
                Ok(l) => l,
                Err(e) => panic!("no {message:?} log line ({e}); saw {:#?}", self.seen),
            };
            self.seen.push(line.clone());
            let v: serde_json::Value = serde_json::from_str(&line)
                .unwrap_or_else(|e| panic!("log line is not JSON ({e}): {line}"));
            if v["fields"]["message"] == message {
                return v;
            }
        }
    }

    /// Sends SIGTERM and waits (bounded) for the exit; returns the exit
    /// status, the time it took, and every log line.
    fn terminate(mut self, limit: Duration) -> (std::process::ExitStatus, Duration, Vec<String>) {
        let pid = self.child.id().to_string();
        let start = Instant::now();
        let kill = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
        assert!(kill.success());
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if start.elapsed() > limit {
                let _ = self.child.kill();
                panic!("fwav did not exit within {limit:?} of SIGTERM");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let took = start.elapsed();
        // The reader thread ends at EOF; collect what is left.
        while let Ok(l) = self.lines.recv_timeout(Duration::from_secs(5)) {
            self.seen.push(l);
        }
        (status, took, std::mem::take(&mut self.seen))
    }
}

/// Parses every stderr line as a JSON log record.
fn json_logs(lines: &[String]) -> Vec<serde_json::Value> {
    lines
        .iter()
        .map(|l| {
            serde_json::from_str(l).unwrap_or_else(|e| panic!("log line is not JSON ({e}): {l}"))
        })
        .collect()
}

impl Drop for Replica {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs the Dockerfile's HEALTHCHECK command against `url` (extra args are
/// appended, e.g. `--service`), returning (exit ok, stdout).
fn run_health_check(url: &str, extra: &[&str]) -> (bool, String) {
    let (_, rest) = Dockerfile::load()
        .stage("runtime")
        .one("HEALTHCHECK")
        .flags();
    let argv = json_array(rest.strip_prefix("CMD").unwrap().trim()).unwrap();
    assert!(argv[0].ends_with("/fwav"));
    let out = Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(&argv[1..])
        .args(extra)
        .env("FWAV_HEALTH_ADDR", url)
        .env("FWAV_LOG_FORMAT", "json")
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).trim().to_owned(),
    )
}

async fn server_info(url: &str) -> pb::GetServerInfoResponse {
    let mut c = pb::info_service_client::InfoServiceClient::connect(url.to_owned())
        .await
        .expect("connect");
    c.get_server_info(pb::GetServerInfoRequest {})
        .await
        .expect("GetServerInfo")
        .into_inner()
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

#[test]
fn container_environment_serves_health_info_and_stops_on_sigterm() {
    // The vehicle TOML the chart's ConfigMap ships, as a mounted file.
    let toml_text = chart_vehicle_toml();
    let vehicle: VehicleParams = toml::from_str(&toml_text).unwrap();
    assert_ne!(
        vehicle,
        VehicleParams::default(),
        "the example must differ from the defaults, or this test could not tell it was loaded"
    );
    let dir = tempfile::tempdir().unwrap();
    let vehicle_path = dir.path().join("vehicle.toml");
    std::fs::write(&vehicle_path, &toml_text).unwrap();

    let mut env = container_env();
    assert_eq!(env["FWAV_LOG_FORMAT"], "json");
    env.insert("FWAV_VEHICLE".into(), vehicle_path.display().to_string());
    let grace: f64 = env["FWAV_SHUTDOWN_GRACE_S"].parse().unwrap();
    let max_sessions: u32 = env["FWAV_MAX_SESSIONS"].parse().unwrap();
    let replica = Replica::start(env);
    let url = replica.url();

    // The image's HEALTHCHECK (FWAV_HEALTH_ADDR pointed at the test port),
    // and the Kubernetes liveness probe's service.
    let (ok, out) = run_health_check(&url, &[]);
    assert!(ok, "health check failed: {out}");
    assert_eq!(out, "SERVING");
    let (ok, out) = run_health_check(&url, &["--service", "fwav.v1.InfoService"]);
    assert!(ok && out == "SERVING", "{out}");

    let info = runtime().block_on(server_info(&url));
    assert_eq!(info.api_version, "fwav.v1");
    assert_eq!(info.server_version, env!("CARGO_PKG_VERSION"));
    assert_eq!(
        info.default_vehicle,
        Some(fwav::api::convert::vehicle_to_pb(&vehicle)),
        "FWAV_VEHICLE was not applied"
    );
    assert_eq!(
        info.limits.as_ref().unwrap().max_control_sessions,
        max_sessions
    );

    let (status, took, logs) = replica.terminate(Duration::from_secs_f64(grace + 5.0));
    assert!(status.success(), "exit status {status:?} after SIGTERM");
    assert!(
        took.as_secs_f64() < grace,
        "idle shutdown took {took:?}, grace is {grace} s"
    );
    let logs = json_logs(&logs);
    let messages: Vec<&str> = logs
        .iter()
        .map(|l| {
            for k in ["timestamp", "level", "target"] {
                assert!(l[k].is_string(), "log line lacks {k}: {l}");
            }
            l["fields"]["message"].as_str().unwrap_or("")
        })
        .collect();
    for m in ["SIGTERM received", "server stopped"] {
        assert!(messages.contains(&m), "no {m:?} in {messages:?}");
    }
    // The health check could no longer connect.
    let (ok, _) = run_health_check(&url, &[]);
    assert!(!ok, "health check passed against a stopped server");
}

#[test]
fn two_replicas_serve_side_by_side() {
    let a = Replica::start(container_env());
    let b = Replica::start(container_env());
    assert_ne!(a.addr, b.addr);
    for r in [&a, &b] {
        let (ok, out) = run_health_check(&r.url(), &[]);
        assert!(ok, "{}: {out}", r.addr);
        // A fresh runtime per call: its connection closes with it.
        let info = runtime().block_on(server_info(&r.url()));
        assert_eq!(info.api_version, "fwav.v1");
        assert_eq!(
            info.default_vehicle,
            Some(fwav::api::convert::vehicle_to_pb(&VehicleParams::default()))
        );
    }
    // Stopping one leaves the other serving.
    let (status, _, _) = a.terminate(Duration::from_secs(15));
    assert!(status.success());
    let (ok, _) = run_health_check(&b.url(), &[]);
    assert!(ok, "replica b stopped with a");
    let (status, _, _) = b.terminate(Duration::from_secs(15));
    assert!(status.success());
}

#[test]
fn a_broken_vehicle_file_stops_the_server_at_start() {
    // A bad ConfigMap must crash-loop the pod, not serve other parameters.
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("vehicle.toml");
    let text = chart_vehicle_toml().replace("mass_kg = 0.032", "mass_kg = -1.0");
    std::fs::write(&bad, text).unwrap();
    let mut env = container_env();
    env.insert("FWAV_LISTEN".into(), "127.0.0.1:0".into());
    env.insert("FWAV_VEHICLE".into(), bad.display().to_string());
    let out = Command::new(env!("CARGO_BIN_EXE_fwav"))
        .arg("serve")
        .env_clear()
        .envs(&env)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(!out.status.success(), "served with a negative mass");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("mass_kg"),
        "error does not name the field: {err}"
    );
}

/// A multi-threaded runtime that keeps client connections alive in the
/// background (as a long-running client process would).
fn client_runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap()
}

async fn connect(url: &str) -> tonic::transport::Channel {
    tonic::transport::Channel::from_shared(url.to_owned())
        .unwrap()
        .connect()
        .await
        .unwrap()
}

#[test]
fn an_open_client_connection_does_not_delay_shutdown() {
    let env = container_env();
    let grace: f64 = env["FWAV_SHUTDOWN_GRACE_S"].parse().unwrap();
    let replica = Replica::start(env);
    let url = replica.url();
    let rt = client_runtime();
    // gRPC clients keep their channel (one HTTP/2 connection) open.
    let channel = rt.block_on(async {
        let channel = connect(&url).await;
        let mut info = pb::info_service_client::InfoServiceClient::new(channel.clone());
        info.get_server_info(pb::GetServerInfoRequest {})
            .await
            .unwrap();
        channel
    });
    let (status, took, logs) = replica.terminate(Duration::from_secs_f64(grace + 5.0));
    drop(channel);
    assert!(status.success(), "exit {status:?}: {logs:#?}");
    assert!(
        took.as_secs_f64() < grace / 2.0,
        "an idle connection held the shutdown for {took:?}"
    );
    json_logs(&logs);
}

/// Opens a grpc.health.v1 Watch on the whole server (what gRPC client-side
/// health checking does on every connection), sends SIGTERM, and returns the
/// statuses the stream delivered, the exit status, the time to exit and the
/// logs.
fn sigterm_under_health_watch() -> (
    Vec<tonic_health::pb::health_check_response::ServingStatus>,
    std::process::ExitStatus,
    Duration,
    Vec<String>,
    f64,
) {
    use tokio_stream::StreamExt;
    use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};

    // A short grace keeps the suite fast; the bound is what is checked.
    let mut env = container_env();
    env.insert("FWAV_SHUTDOWN_GRACE_S".into(), "2".into());
    let grace = 2.0;
    let replica = Replica::start(env);
    let url = replica.url();
    let rt = client_runtime();
    let (first, mut watch) = rt.block_on(async {
        let mut health = HealthClient::new(connect(&url).await);
        let mut watch = health
            .watch(HealthCheckRequest {
                service: String::new(),
            })
            .await
            .unwrap()
            .into_inner();
        let first = watch.next().await.unwrap().unwrap();
        (first, watch)
    });
    let watcher = rt.spawn(async move {
        let mut seen = vec![first.status()];
        while let Some(Ok(m)) = watch.next().await {
            seen.push(m.status());
        }
        seen
    });
    let (status, took, logs) = replica.terminate(Duration::from_secs_f64(grace + 5.0));
    let seen = rt.block_on(watcher).unwrap();
    (seen, status, took, logs, grace)
}

#[test]
fn health_watchers_see_not_serving_and_shutdown_stays_bounded() {
    use tonic_health::pb::health_check_response::ServingStatus;
    let (seen, _status, took, _logs, grace) = sigterm_under_health_watch();
    assert_eq!(
        seen,
        vec![ServingStatus::Serving, ServingStatus::NotServing],
        "a watching client must learn of the drain"
    );
    // Bounded by the grace period (plus process exit), whatever the stream does.
    assert!(took.as_secs_f64() < grace + 2.0, "took {took:?}");
}

/// A health Watch stream ends when shutdown starts (`server::health`), so a
/// pod with a watching client drains at once instead of waiting out
/// FWAV_SHUTDOWN_GRACE_S and exiting 1.
#[test]
fn health_watch_does_not_hold_up_shutdown() {
    let (_seen, status, took, logs, grace) = sigterm_under_health_watch();
    assert!(status.success(), "exit {status:?}");
    assert!(took.as_secs_f64() < grace / 2.0, "took {took:?}");
    json_logs(&logs);
}
