//! The image itself, run the way `deploy/compose.yaml` runs it, with podman
//! and runc: read-only root filesystem, a `/tmp` tmpfs, uid 10001, every
//! capability dropped, `no-new-privileges`, the compose memory limit, the
//! gRPC port published on the host's loopback only, the compose environment.
//! Checked against the running container: the image's health check and
//! `fwav health` inside it, gRPC health, GetServerInfo, a PlanTrajectory
//! (cross-checked with an in-process server) and a TrackControl session
//! through the published port, the user, capabilities and read-only root
//! seen from inside, JSON logs, and `podman stop` draining an open session
//! within the grace. When the image's `fwav serve --help` has the flags:
//! TLS and bearer tokens from files mounted read-only and named by
//! environment variables (as compose's TLS variant does), and the admin
//! port (Prometheus `/metrics`, `/healthz`, gRPC health).
//!
//! Skipped (with a message) unless `FWAV_CONTAINER_IMAGE` names a built
//! image: `.ci/run` builds it with `deploy/container/build-image.sh` and sets
//! it. `FWAV_PODMAN` overrides the podman command (default
//! `podman --runtime runc`). Loopback traffic only.

use crate::deploy_support;
use crate::util;

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::Path;
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use deploy_support::*;
use fwav::api::pb;
use fwav::api::pb::track_control_request::Message as In;
use fwav::api::pb::track_control_response::Message as Out;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::transport::{Channel, Endpoint};
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};

/// The image under test, or `None` (and a printed reason) to skip.
fn image() -> Option<String> {
    match std::env::var("FWAV_CONTAINER_IMAGE") {
        Ok(i) if !i.is_empty() => Some(i),
        _ => {
            eprintln!(
                "skipped: FWAV_CONTAINER_IMAGE is not set (build the image with \
                 deploy/container/build-image.sh and set it to the printed name; .ci/run does)"
            );
            None
        }
    }
}

/// The podman command line (program and global options).
fn podman() -> Command {
    let cmd = std::env::var("FWAV_PODMAN").unwrap_or_else(|_| "podman --runtime runc".into());
    let mut words = cmd.split_whitespace();
    let mut c = Command::new(words.next().expect("FWAV_PODMAN is empty"));
    c.args(words);
    c
}

/// Runs podman with `args`; panics (with its stderr) unless it succeeds.
fn podman_ok(args: &[&str]) -> String {
    let out = podman().args(args).output().expect("run podman");
    assert!(
        out.status.success(),
        "podman {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_owned()
}

/// `fwav serve --help` of the image (once per test binary).
fn image_serve_help(image: &str) -> &'static str {
    static HELP: OnceLock<String> = OnceLock::new();
    HELP.get_or_init(|| {
        podman_ok(&[
            "run",
            "--rm",
            "--no-healthcheck",
            "--ulimit",
            "nofile=1024:1024",
            "--ulimit",
            "nproc=1024:1024",
            image,
            "serve",
            "--help",
        ])
    })
}

/// The compose service's settings, as podman `run` options. The host side of
/// every published port is the compose host address with port 0 (podman
/// picks a free port; tests run side by side).
struct ComposeRun {
    env: BTreeMap<String, String>,
    options: Vec<String>,
    /// (host address, container port) of each published port.
    ports: Vec<(String, u16)>,
    stop_grace_s: f64,
    command: Vec<String>,
}

impl ComposeRun {
    fn load() -> Self {
        let svc = compose_service();
        let mut options = vec![
            "--ulimit".to_owned(),
            "nofile=1024:1024".to_owned(),
            "--ulimit".to_owned(),
            "nproc=1024:1024".to_owned(),
        ];
        if svc["read_only"].as_bool() == Some(true) {
            options.push("--read-only".into());
        }
        for t in svc["tmpfs"].as_sequence().into_iter().flatten() {
            options.extend(["--tmpfs".into(), t.as_str().unwrap().to_owned()]);
        }
        options.extend(["--user".into(), s(&svc, "user").to_owned()]);
        for c in svc["cap_drop"].as_sequence().into_iter().flatten() {
            options.extend(["--cap-drop".into(), c.as_str().unwrap().to_owned()]);
        }
        for o in svc["security_opt"].as_sequence().into_iter().flatten() {
            // compose's `no-new-privileges:true` is podman's `no-new-privileges`
            let o = o.as_str().unwrap();
            let o = o.strip_suffix(":true").unwrap_or(o);
            options.extend(["--security-opt".into(), o.to_owned()]);
        }
        let memory = s(&svc, "deploy.resources.limits.memory");
        options.extend(["--memory".into(), memory.to_owned()]);
        let stop_signal = s(&svc, "stop_signal");
        options.extend(["--stop-signal".into(), stop_signal.to_owned()]);
        let mut ports = Vec::new();
        for p in svc["ports"].as_sequence().into_iter().flatten() {
            let p = p.as_str().expect("short port syntax");
            let parts: Vec<&str> = p.split(':').collect();
            let [host, _, container] = parts.as_slice() else {
                panic!("compose port {p:?} does not name a host address")
            };
            ports.push(((*host).to_owned(), container.parse().unwrap()));
        }
        let command = svc["command"]
            .as_sequence()
            .unwrap()
            .iter()
            .map(|c| c.as_str().unwrap().to_owned())
            .collect();
        Self {
            env: compose_env(&svc),
            options,
            ports,
            stop_grace_s: duration_s(s(&svc, "stop_grace_period")),
            command,
        }
    }
}

/// A running container, removed when dropped.
struct Container {
    name: String,
    /// Container port -> published host port (on 127.0.0.1).
    published: BTreeMap<u16, u16>,
    stop_grace_s: f64,
}

static COUNTER: AtomicUsize = AtomicUsize::new(0);

impl Container {
    /// Starts `image` as compose does, with `env` replacing the compose
    /// environment and more podman options; `publish`: the compose ports on
    /// 127.0.0.1 (free host ports).
    fn start(image: &str, env: &BTreeMap<String, String>, extra: &[String], publish: bool) -> Self {
        let compose = ComposeRun::load();
        let name = format!(
            "fwav-test-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        );
        let mut args: Vec<String> = vec!["run".into(), "-d".into(), "--name".into(), name.clone()];
        args.extend(compose.options.iter().cloned());
        for (k, v) in env {
            args.extend(["-e".into(), format!("{k}={v}")]);
        }
        let ports: Vec<u16> = if publish {
            compose.ports.iter().map(|p| p.1).collect()
        } else {
            Vec::new()
        };
        for p in &ports {
            args.extend(["-p".into(), format!("127.0.0.1::{p}")]);
        }
        args.extend(extra.iter().cloned());
        args.push(image.to_owned());
        args.extend(compose.command.iter().cloned());
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        podman_ok(&argv);
        let mut c = Self {
            name,
            published: BTreeMap::new(),
            stop_grace_s: compose.stop_grace_s,
        };
        for p in ports {
            let out = podman_ok(&["port", &c.name, &format!("{p}/tcp")]);
            let (host, port) = out.lines().next().unwrap().rsplit_once(':').unwrap();
            assert_eq!(host, "127.0.0.1", "port {p} published beyond loopback");
            c.published.insert(p, port.parse().unwrap());
        }
        c
    }

    /// Starts `image` with exactly the compose environment.
    fn compose(image: &str) -> Self {
        Self::start(image, &ComposeRun::load().env, &[], true)
    }

    /// `127.0.0.1:<host port>` of a container port.
    fn addr(&self, container_port: u16) -> String {
        format!("127.0.0.1:{}", self.published[&container_port])
    }

    fn grpc_url(&self) -> String {
        format!("http://{}", self.addr(50051))
    }

    /// `podman exec` as the container's user.
    fn exec(&self, argv: &[&str]) -> Output {
        podman()
            .args(["exec", &self.name])
            .args(argv)
            .output()
            .expect("podman exec")
    }

    fn inspect(&self, format: &str) -> String {
        podman_ok(&["inspect", "--format", format, &self.name])
    }

    fn logs(&self) -> String {
        let out = podman()
            .args(["logs", &self.name])
            .output()
            .expect("podman logs");
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    }

    /// Polls gRPC health through the published port until SERVING; returns
    /// how long that took. Panics (with the logs) after `limit`.
    async fn wait_serving(&self, limit: Duration) -> Duration {
        let t0 = Instant::now();
        loop {
            if let Ok(ch) = Endpoint::from_shared(self.grpc_url())
                .unwrap()
                .connect_timeout(Duration::from_secs(1))
                .connect()
                .await
            {
                let r = HealthClient::new(ch)
                    .check(HealthCheckRequest {
                        service: String::new(),
                    })
                    .await;
                if let Ok(r) = r
                    && r.into_inner().status() == ServingStatus::Serving
                {
                    return t0.elapsed();
                }
            }
            assert!(
                t0.elapsed() < limit,
                "not SERVING after {limit:?}; state {}; logs:\n{}",
                self.inspect("{{.State.Status}} {{.State.ExitCode}}"),
                self.logs()
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// `podman stop -t <compose stop_grace_period>`; returns the time it took
    /// and the exit code.
    fn stop(&self) -> (Duration, i64) {
        let t0 = Instant::now();
        podman_ok(&[
            "stop",
            "-t",
            &format!("{}", self.stop_grace_s.ceil() as u64),
            &self.name,
        ]);
        let took = t0.elapsed();
        let code = self.inspect("{{.State.ExitCode}}").parse().unwrap();
        (took, code)
    }
}

impl Drop for Container {
    fn drop(&mut self) {
        let _ = podman().args(["rm", "-f", "-t", "0", &self.name]).output();
    }
}

async fn channel(url: &str) -> Channel {
    Endpoint::from_shared(url.to_owned())
        .unwrap()
        .connect()
        .await
        .unwrap_or_else(|e| panic!("connect {url}: {e}"))
}

fn example(name: &str) -> pb::PlanTrajectoryRequest {
    let text = read(&format!("examples/{name}"));
    serde_json::from_str(&text).unwrap()
}

fn v3(x: f64, y: f64, z: f64) -> Option<pb::Vector3> {
    Some(pb::Vector3 { x, y, z })
}

/// A session on a 0.4 m/s line along x, tracking from the first state.
fn session_start() -> pb::SessionStart {
    pb::SessionStart {
        command_validity_s: Some(0.05),
        ..util::line_session_start(5.0)
    }
}

/// Hover-like state `seq` at time `t` near the line.
fn state(seq: u64, t: f64) -> pb::VehicleState {
    pb::VehicleState {
        sequence: seq,
        sample_time_s: t,
        position_m: v3(0.4 * t + 0.01, 0.0, 1.0),
        velocity_m_per_s: v3(0.4, 0.0, 0.0),
        attitude: Some(pb::Quaternion {
            w: 1.0,
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        angular_velocity_rad_per_s: v3(0.0, 0.0, 0.0),
    }
}

type ControlClient = pb::control_service_client::ControlServiceClient<Channel>;

/// Opens a session; returns the sender and the response stream after
/// checking SessionAccepted.
async fn open_session(
    client: &mut ControlClient,
) -> (
    mpsc::Sender<pb::TrackControlRequest>,
    tonic::Streaming<pb::TrackControlResponse>,
) {
    let (tx, rx) = mpsc::channel(64);
    tx.send(pb::TrackControlRequest {
        message: Some(In::Start(session_start())),
    })
    .await
    .unwrap();
    let mut responses = client
        .track_control(ReceiverStream::new(rx))
        .await
        .expect("TrackControl opens")
        .into_inner();
    match responses.message().await.unwrap().and_then(|r| r.message) {
        Some(Out::Accepted(a)) => assert_eq!(a.trajectory_duration_s, 10.0),
        other => panic!("expected SessionAccepted, got {other:?}"),
    }
    (tx, responses)
}

/// Sends `n` states and checks one TRACKING command echoing each.
async fn fly(
    tx: &mpsc::Sender<pb::TrackControlRequest>,
    responses: &mut tonic::Streaming<pb::TrackControlResponse>,
    first_seq: u64,
    n: u64,
) {
    for k in 0..n {
        let t = 0.02 * (first_seq + k) as f64;
        tx.send(pb::TrackControlRequest {
            message: Some(In::State(state(first_seq + k, t))),
        })
        .await
        .unwrap();
        match responses.message().await.unwrap().and_then(|r| r.message) {
            Some(Out::Command(c)) => {
                assert_eq!(c.sequence, first_seq + k);
                assert_eq!(c.mode(), pb::ControlMode::Tracking);
                assert!((7.0..=15.0).contains(&c.flap_frequency_hz), "{c:?}");
                assert!((c.valid_until_s - (t + 0.05)).abs() < 1e-9);
            }
            other => panic!("expected a command, got {other:?}"),
        }
    }
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// A field of `/proc/1/status` inside the container.
fn proc_status(c: &Container, field: &str) -> String {
    let out = c.exec(&["cat", "/proc/1/status"]);
    assert!(out.status.success());
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| l.strip_prefix(&format!("{field}:")))
        .unwrap_or_else(|| panic!("no {field} in /proc/1/status"))
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn runs_as_uid_10001_with_a_read_only_root_no_capabilities_and_the_memory_limit() {
    let Some(image) = image() else { return };
    let c = Container::compose(&image);
    runtime().block_on(c.wait_serving(Duration::from_secs(30)));

    // The server (pid 1) and an exec'd process run as the image's user.
    let uid = Dockerfile::load().stage("runtime").one("USER").args.clone();
    let (u, g) = uid.split_once(':').unwrap();
    assert_eq!(proc_status(&c, "Uid"), format!("{u} {u} {u} {u}"));
    assert_eq!(proc_status(&c, "Gid"), format!("{g} {g} {g} {g}"));
    let id = c.exec(&["id", "-u"]);
    assert_eq!(String::from_utf8_lossy(&id.stdout).trim(), u);
    assert_eq!(proc_status(&c, "CapEff"), "0000000000000000");
    assert_eq!(proc_status(&c, "CapBnd"), "0000000000000000");
    assert_eq!(proc_status(&c, "NoNewPrivs"), "1");

    // Read-only root: no write anywhere but the tmpfs.
    for path in ["/x", "/usr/local/bin/x", "/etc/fwav/x"] {
        let out = c.exec(&["touch", path]);
        assert!(!out.status.success(), "{path} is writable");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("Read-only file system") || err.contains("Permission denied"),
            "{path}: {err}"
        );
    }
    let out = c.exec(&["touch", "/x"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("Read-only file system"));
    let out = c.exec(&["touch", "/tmp/x"]);
    assert!(out.status.success(), "the /tmp tmpfs is writable");
    let mounts = String::from_utf8_lossy(&c.exec(&["cat", "/proc/mounts"]).stdout).into_owned();
    let root = mounts
        .lines()
        .find(|l| l.split_whitespace().nth(1) == Some("/"))
        .expect("a / mount");
    assert!(
        root.split_whitespace()
            .nth(3)
            .unwrap()
            .split(',')
            .any(|o| o == "ro"),
        "{root}"
    );
    assert!(
        mounts
            .lines()
            .any(|l| l.starts_with("tmpfs /tmp tmpfs") && l.contains("size=16384k")),
        "{mounts}"
    );

    // The runtime's view agrees: memory limit from compose, read-only.
    let svc = compose_service();
    let memory = s(&svc, "deploy.resources.limits.memory");
    let mib: i64 = memory.trim_end_matches('m').parse().unwrap();
    assert_eq!(
        c.inspect("{{.HostConfig.Memory}}"),
        (mib * 1024 * 1024).to_string()
    );
    assert_eq!(c.inspect("{{.HostConfig.ReadonlyRootfs}}"), "true");
    assert_eq!(c.inspect("{{.Config.User}}"), s(&svc, "user"));
    // The cgroup inside enforces it.
    let limit = c.exec(&["cat", "/sys/fs/cgroup/memory.max"]);
    if limit.status.success() {
        assert_eq!(
            String::from_utf8_lossy(&limit.stdout).trim(),
            (mib * 1024 * 1024).to_string()
        );
    }
}

#[test]
fn health_inside_and_through_the_published_port_and_json_logs() {
    let Some(image) = image() else { return };
    let rt = runtime();
    let t0 = Instant::now();
    let c = Container::compose(&image);
    let run = t0.elapsed();
    let serving = rt.block_on(c.wait_serving(Duration::from_secs(30)));
    eprintln!(
        "podman run -d: {:.0} ms; then SERVING through the published port after {:.0} ms (start to SERVING {:.0} ms)",
        run.as_secs_f64() * 1e3,
        serving.as_secs_f64() * 1e3,
        (run + serving).as_secs_f64() * 1e3
    );

    // The image's HEALTHCHECK (what compose and `podman ps` report) and the
    // same command by hand.
    let hc = podman()
        .args(["healthcheck", "run", &c.name])
        .output()
        .unwrap();
    assert!(
        hc.status.success(),
        "podman healthcheck run: {} {}",
        String::from_utf8_lossy(&hc.stdout),
        String::from_utf8_lossy(&hc.stderr)
    );
    let inside = c.exec(&["/usr/local/bin/fwav", "health", "--timeout-s", "3"]);
    assert!(inside.status.success(), "{inside:?}");
    assert_eq!(String::from_utf8_lossy(&inside.stdout).trim(), "SERVING");
    // A service that does not exist is not SERVING: the check can fail.
    let unknown = c.exec(&[
        "/usr/local/bin/fwav",
        "health",
        "--timeout-s",
        "3",
        "--service",
        "nope.Service",
    ]);
    assert!(!unknown.status.success());

    rt.block_on(async {
        let mut health = HealthClient::new(channel(&c.grpc_url()).await);
        for service in ["", "fwav.v1.PlanningService", "fwav.v1.ControlService"] {
            let r = health
                .check(HealthCheckRequest {
                    service: service.into(),
                })
                .await
                .unwrap()
                .into_inner();
            assert_eq!(r.status(), ServingStatus::Serving, "{service:?}");
        }
        let mut info =
            pb::info_service_client::InfoServiceClient::new(channel(&c.grpc_url()).await);
        let i = info
            .get_server_info(pb::GetServerInfoRequest::default())
            .await
            .unwrap()
            .into_inner();
        assert_eq!(i.server_version, env!("CARGO_PKG_VERSION"));
        assert!(i.build.contains("release"), "build {:?}", i.build);
    });

    // Every log line is one JSON object (FWAV_LOG_FORMAT=json).
    let logs = c.logs();
    let lines: Vec<&str> = logs.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!lines.is_empty());
    for l in &lines {
        let v: serde_json::Value =
            serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"));
        assert!(v["fields"]["message"].is_string(), "{l}");
    }
    assert!(logs.contains("fwav server listening"), "{logs}");
}

#[test]
fn plans_and_tracks_through_the_published_port() {
    let Some(image) = image() else { return };
    let c = Container::compose(&image);
    runtime().block_on(async {
        c.wait_serving(Duration::from_secs(30)).await;
        // PlanTrajectory: the container's answer equals the in-process
        // server's (same sources; the image's build is release).
        let local = util::spawn_server().await;
        let mut remote =
            pb::planning_service_client::PlanningServiceClient::new(channel(&c.grpc_url()).await);
        let mut here = local.planning().await;
        for name in ["case-a-ball.json", "case-c-waypoints.json"] {
            let req = example(name);
            let a = remote
                .plan_trajectory(req.clone())
                .await
                .unwrap()
                .into_inner();
            let b = here.plan_trajectory(req).await.unwrap().into_inner();
            assert_eq!(a.status, pb::PlanStatus::Ok as i32, "{name}: {}", a.reason);
            assert_eq!(a.status, b.status, "{name}");
            let (ra, rb) = (a.report.unwrap(), b.report.unwrap());
            assert!(
                (ra.cost - rb.cost).abs() <= 1e-9 * rb.cost.abs().max(1.0),
                "{name}: cost {} in the container, {} in process",
                ra.cost,
                rb.cost
            );
            let (ta, tb) = (a.trajectory.unwrap(), b.trajectory.unwrap());
            assert_eq!(ta.segments.len(), tb.segments.len());
            for (sa, sb) in ta.segments.iter().zip(&tb.segments) {
                assert!((sa.duration_s - sb.duration_s).abs() < 1e-9);
                for (xa, xb) in sa.x.iter().zip(&sb.x) {
                    assert!((xa - xb).abs() <= 1e-7 * xb.abs().max(1.0), "{name}");
                }
            }
        }
        // Bad input gets INVALID_ARGUMENT from the container too.
        let mut bad = example("case-a-ball.json");
        bad.waypoints.clear();
        bad.goal = None;
        let e = remote.plan_trajectory(bad).await.unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
        local.server.shutdown().await.unwrap();

        // TrackControl: a session, 25 states, 25 commands, a clean end.
        let mut control = ControlClient::new(channel(&c.grpc_url()).await);
        let (tx, mut responses) = open_session(&mut control).await;
        fly(&tx, &mut responses, 1, 25).await;
        drop(tx);
        match responses.message().await.unwrap().and_then(|r| r.message) {
            Some(Out::End(e)) => {
                assert_eq!(e.reason(), pb::SessionEndReason::ClientClosed);
                assert_eq!((e.states_received, e.commands_sent), (25, 25));
            }
            other => panic!("expected SessionEnd, got {other:?}"),
        }
    });
}

#[test]
fn podman_stop_drains_an_open_session_within_the_grace() {
    let Some(image) = image() else { return };
    let c = Container::compose(&image);
    let grace: f64 = ComposeRun::load().env["FWAV_SHUTDOWN_GRACE_S"]
        .parse()
        .unwrap();
    let rt = runtime();
    let (tx, mut responses) = rt.block_on(async {
        c.wait_serving(Duration::from_secs(30)).await;
        let mut control = ControlClient::new(channel(&c.grpc_url()).await);
        let (tx, mut responses) = open_session(&mut control).await;
        fly(&tx, &mut responses, 1, 5).await;
        (tx, responses)
    });
    // The session stays open (the client keeps its sender) while podman
    // stops the container.
    let (took, code) = c.stop();
    eprintln!(
        "podman stop with one open TrackControl session: {:.0} ms, exit code {code}",
        took.as_secs_f64() * 1e3
    );
    assert!(
        took.as_secs_f64() < grace + 1.0,
        "podman stop took {took:?} (grace {grace} s)"
    );
    assert!(took.as_secs_f64() < c.stop_grace_s, "killed by the runtime");
    assert_eq!(code, 0, "logs:\n{}", c.logs());
    // The open session was ended by the server, not cut: a SessionEnd with
    // SERVER_SHUTDOWN (any final commands before it are fine).
    rt.block_on(async {
        let mut end = None;
        while let Ok(Some(r)) = responses.message().await {
            if let Some(Out::End(e)) = r.message {
                end = Some(e);
                break;
            }
        }
        let end = end.expect("a SessionEnd before the stream closed");
        assert_eq!(end.reason(), pb::SessionEndReason::ServerShutdown);
        assert_eq!(end.states_received, 5);
    });
    drop(tx);
    let logs = c.logs();
    assert!(logs.contains("server stopped"), "{logs}");
}

// ---- TLS and tokens (when the image's server has the flags) -------------

/// The security flags this build must have for the TLS case to run.
const TLS_FLAGS: [&str; 3] = ["--tls-cert", "--tls-key", "--tokens"];

fn has_flags(image: &str, flags: &[&str]) -> bool {
    let help = image_serve_help(image);
    flags.iter().all(|f| long_options(help).contains(*f))
}

/// A CA, a server certificate for `localhost` / 127.0.0.1 signed by it, and
/// a tokens file, written to `dir` (readable by the container's user).
fn write_secrets(dir: &Path) -> String {
    use rcgen::{BasicConstraints, CertificateParams, IsCa, Issuer, KeyPair};
    let ca_key = KeyPair::generate().unwrap();
    let mut ca_params = CertificateParams::new(Vec::<String>::new()).unwrap();
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca_params
        .distinguished_name
        .push(rcgen::DnType::CommonName, "fwav test CA");
    let ca_cert = ca_params.self_signed(&ca_key).unwrap();
    let issuer = Issuer::new(ca_params, ca_key);
    let key = KeyPair::generate().unwrap();
    let params =
        CertificateParams::new(vec!["localhost".to_owned(), "127.0.0.1".to_owned()]).unwrap();
    let cert = params.signed_by(&key, &issuer).unwrap();
    std::fs::write(dir.join("ca.crt"), ca_cert.pem()).unwrap();
    std::fs::write(dir.join("tls.crt"), cert.pem()).unwrap();
    std::fs::write(dir.join("tls.key"), key.serialize_pem()).unwrap();
    std::fs::write(
        dir.join("tokens.toml"),
        "[[token]]\nname = \"planner\"\nsecret = \"plan-secret-0123456789abcdef\"\n\
         scopes = [\"plan\"]\n\n[[token]]\nname = \"ground-station\"\n\
         secret = \"control-secret-0123456789abcdef\"\nscopes = [\"plan\", \"control\"]\n",
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    for f in ["ca.crt", "tls.crt", "tls.key", "tokens.toml"] {
        std::fs::set_permissions(dir.join(f), std::fs::Permissions::from_mode(0o644)).unwrap();
    }
    ca_cert.pem()
}

fn with_token<T>(msg: T, token: &str) -> tonic::Request<T> {
    let mut r = tonic::Request::new(msg);
    r.metadata_mut()
        .insert("authorization", format!("Bearer {token}").parse().unwrap());
    r
}

#[test]
fn tls_and_tokens_from_mounted_files_and_environment() {
    let Some(image) = image() else { return };
    if !has_flags(&image, &TLS_FLAGS) {
        eprintln!(
            "skipped: the image's `fwav serve --help` lacks {TLS_FLAGS:?} (TLS and tokens are not in this build)"
        );
        return;
    }
    // Without TLS and tokens, and without FWAV_INSECURE, the server refuses
    // to listen on 0.0.0.0.
    let mut env = ComposeRun::load().env;
    env.remove("FWAV_INSECURE");
    let refused = Container::start(&image, &env, &[], false);
    let t0 = Instant::now();
    loop {
        let state = refused.inspect("{{.State.Status}}");
        if state == "exited" {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "a plaintext server on 0.0.0.0 without FWAV_INSECURE still runs: {}",
            refused.logs()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_ne!(refused.inspect("{{.State.ExitCode}}"), "0");
    drop(refused);

    // The TLS variant of compose: secrets mounted read-only, named by env.
    let dir = tempfile::tempdir().unwrap();
    let ca = write_secrets(dir.path());
    let secrets = "/run/secrets/fwav";
    env.insert("FWAV_TLS_CERT".into(), format!("{secrets}/tls.crt"));
    env.insert("FWAV_TLS_KEY".into(), format!("{secrets}/tls.key"));
    env.insert("FWAV_TOKENS_FILE".into(), format!("{secrets}/tokens.toml"));
    env.insert("FWAV_HEALTH_ADDR".into(), "https://127.0.0.1:50051".into());
    env.insert("FWAV_CA_CERT".into(), format!("{secrets}/ca.crt"));
    let mount = vec![
        "-v".to_owned(),
        format!("{}:{secrets}:ro", dir.path().display()),
    ];
    let c = Container::start(&image, &env, &mount, true);
    let rt = runtime();
    rt.block_on(async {
        let tls = tonic::transport::ClientTlsConfig::new()
            .ca_certificate(tonic::transport::Certificate::from_pem(&ca))
            .domain_name("localhost");
        let url = format!("https://{}", c.addr(50051));
        let t0 = Instant::now();
        let ch = loop {
            let attempt = Endpoint::from_shared(url.clone())
                .unwrap()
                .tls_config(tls.clone())
                .unwrap()
                .connect()
                .await;
            match attempt {
                Ok(ch) => break ch,
                Err(e) => {
                    assert!(
                        t0.elapsed() < Duration::from_secs(30),
                        "no TLS connection: {e}; logs:\n{}",
                        c.logs()
                    );
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        };
        // Health needs no token.
        let r = HealthClient::new(ch.clone())
            .check(HealthCheckRequest {
                service: String::new(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(r.status(), ServingStatus::Serving);
        // Plaintext to the TLS port gets nothing.
        let plain = pb::info_service_client::InfoServiceClient::new(
            Endpoint::from_shared(format!("http://{}", c.addr(50051)))
                .unwrap()
                .connect_timeout(Duration::from_secs(3))
                .connect_lazy(),
        )
        .get_server_info(pb::GetServerInfoRequest::default())
        .await;
        assert!(plain.is_err(), "plaintext call answered on the TLS port");

        let mut planning = pb::planning_service_client::PlanningServiceClient::new(ch.clone());
        let req = example("case-a-ball.json");
        let e = planning.plan_trajectory(req.clone()).await.unwrap_err();
        assert_eq!(e.code(), tonic::Code::Unauthenticated, "{e:?}");
        let e = planning
            .plan_trajectory(with_token(req.clone(), "not-a-token"))
            .await
            .unwrap_err();
        assert_eq!(e.code(), tonic::Code::Unauthenticated, "{e:?}");
        let ok = planning
            .plan_trajectory(with_token(req, "plan-secret-0123456789abcdef"))
            .await
            .unwrap()
            .into_inner();
        assert_eq!(ok.status, pb::PlanStatus::Ok as i32);

        // Vehicle control needs the control scope.
        let mut control = ControlClient::new(ch.clone());
        let first = || {
            let (tx, rx) = mpsc::channel(4);
            tx.try_send(pb::TrackControlRequest {
                message: Some(In::Start(session_start())),
            })
            .unwrap();
            (tx, ReceiverStream::new(rx))
        };
        let (_tx, rx) = first();
        let denied = match control
            .track_control(with_token(rx, "plan-secret-0123456789abcdef"))
            .await
        {
            Err(e) => e,
            Ok(r) => r.into_inner().message().await.unwrap_err(),
        };
        assert_eq!(denied.code(), tonic::Code::PermissionDenied, "{denied:?}");
        let (tx, rx) = first();
        let mut responses = control
            .track_control(with_token(rx, "control-secret-0123456789abcdef"))
            .await
            .unwrap()
            .into_inner();
        match responses.message().await.unwrap().and_then(|r| r.message) {
            Some(Out::Accepted(_)) => {}
            other => panic!("expected SessionAccepted, got {other:?}"),
        }
        fly(&tx, &mut responses, 1, 3).await;
    });
    // The image's health check, over TLS with the mounted CA.
    let hc = podman()
        .args(["healthcheck", "run", &c.name])
        .output()
        .unwrap();
    assert!(hc.status.success(), "{hc:?}; logs:\n{}", c.logs());
    let (took, code) = c.stop();
    assert_eq!(code, 0, "{}", c.logs());
    eprintln!(
        "TLS container: podman stop {:.0} ms",
        took.as_secs_f64() * 1e3
    );
}

// ---- admin port (when the image's server has it) -------------------------

/// `GET path` over HTTP/1.1 on `addr`; (status code, body).
fn http_get(addr: &str, path: &str) -> (u16, String) {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("no HTTP status in {text:?}"));
    let body = text.split_once("\r\n\r\n").map(|b| b.1).unwrap_or("");
    (status, body.to_owned())
}

#[test]
fn admin_port_serves_metrics_healthz_and_grpc_health() {
    let Some(image) = image() else { return };
    if !has_flags(&image, &["--admin-listen"]) {
        eprintln!(
            "skipped: the image's `fwav serve --help` lacks --admin-listen (the admin port is not in this build)"
        );
        return;
    }
    let svc = compose_service();
    let env = ComposeRun::load().env;
    let admin = env
        .get("FWAV_ADMIN_LISTEN")
        .map(|a| port_of(a))
        .unwrap_or(9090);
    assert!(
        svc["ports"]
            .as_sequence()
            .unwrap()
            .iter()
            .any(|p| p.as_str() == Some(&format!("127.0.0.1:{admin}:{admin}"))),
        "compose publishes the admin port on loopback"
    );
    let c = Container::start(&image, &env, &[], true);
    let rt = runtime();
    rt.block_on(async {
        c.wait_serving(Duration::from_secs(30)).await;
        let mut info =
            pb::info_service_client::InfoServiceClient::new(channel(&c.grpc_url()).await);
        info.get_server_info(pb::GetServerInfoRequest::default())
            .await
            .unwrap();
        let mut health = HealthClient::new(channel(&format!("http://{}", c.addr(admin))).await);
        for service in ["", "fwav.v1.InfoService"] {
            let r = health
                .check(HealthCheckRequest {
                    service: service.into(),
                })
                .await
                .unwrap()
                .into_inner();
            assert_eq!(
                r.status(),
                ServingStatus::Serving,
                "admin health {service:?}"
            );
        }
    });
    let (code, body) = http_get(&c.addr(admin), "/healthz");
    assert_eq!(code, 200, "{body}");
    let (code, body) = http_get(&c.addr(admin), "/metrics");
    assert_eq!(code, 200);
    let line = body
        .lines()
        .find(|l| {
            l.starts_with("fwav_grpc_requests_total")
                && l.contains("GetServerInfo")
                && l.contains("OK")
        })
        .unwrap_or_else(|| panic!("no GetServerInfo count in /metrics:\n{body}"));
    let n: f64 = line.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(n >= 1.0, "{line}");
    // The probe the chart uses: gRPC health on the admin port from inside.
    let inside = c.exec(&[
        "/usr/local/bin/fwav",
        "health",
        "--timeout-s",
        "3",
        "--addr",
        &format!("http://127.0.0.1:{admin}"),
    ]);
    assert!(inside.status.success(), "{inside:?}");
}
