//! Shared test harness: an in-process fwav server on a loopback port, typed
//! clients for it, and the paths of the shared reference data.
//!
//! Each test binary includes it with `mod util;`. Not every binary uses
//! every helper.

use std::net::SocketAddr;
use std::path::PathBuf;

use fwav::api::pb;
use fwav::server::{RunningServer, ServerConfig};
use tonic::transport::Channel;

/// A server running for the duration of a test.
pub struct TestServer {
    /// The running server (shut it down with `server.shutdown().await`).
    pub server: RunningServer,
    /// Its loopback address.
    pub addr: SocketAddr,
}

impl TestServer {
    /// `http://addr` for clients.
    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// A connected channel.
    pub async fn channel(&self) -> Channel {
        Channel::from_shared(self.url())
            .expect("valid url")
            .connect()
            .await
            .expect("connect to test server")
    }

    /// A PlanningService client.
    pub async fn planning(&self) -> pb::planning_service_client::PlanningServiceClient<Channel> {
        pb::planning_service_client::PlanningServiceClient::new(self.channel().await)
    }

    /// A FlatnessService client.
    pub async fn flatness(&self) -> pb::flatness_service_client::FlatnessServiceClient<Channel> {
        pb::flatness_service_client::FlatnessServiceClient::new(self.channel().await)
    }

    /// A ControlService client.
    pub async fn control(&self) -> pb::control_service_client::ControlServiceClient<Channel> {
        pb::control_service_client::ControlServiceClient::new(self.channel().await)
    }

    /// A SimulationService client.
    pub async fn simulation(
        &self,
    ) -> pb::simulation_service_client::SimulationServiceClient<Channel> {
        pb::simulation_service_client::SimulationServiceClient::new(self.channel().await)
    }

    /// An EvaluationService client.
    pub async fn evaluation(
        &self,
    ) -> pb::evaluation_service_client::EvaluationServiceClient<Channel> {
        pb::evaluation_service_client::EvaluationServiceClient::new(self.channel().await)
    }

    /// An InfoService client.
    pub async fn info(&self) -> pb::info_service_client::InfoServiceClient<Channel> {
        pb::info_service_client::InfoServiceClient::new(self.channel().await)
    }
}

/// Starts a server with the default configuration on a free loopback port.
pub async fn spawn_server() -> TestServer {
    spawn_server_with(ServerConfig::default()).await
}

/// Starts a server with `config` (its listen address is replaced by a free
/// loopback port).
pub async fn spawn_server_with(mut config: ServerConfig) -> TestServer {
    config.listen = "127.0.0.1:0".parse().unwrap();
    let server = RunningServer::start(config)
        .await
        .expect("test server starts");
    let addr = server.local_addr();
    TestServer { server, addr }
}

/// The repository root (the crate's manifest directory).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The reference data file `<rel>`, the one way tests find the shared data:
/// under `$FWAV_SHARED_DATA` when set, else `../shared/data/<rel>` from the
/// repository root (as CI's clone and the README lay it out). Panics with the
/// path when the file is missing, so a test that needs the data fails instead
/// of passing.
pub fn shared_data(rel: &str) -> PathBuf {
    let dir = match std::env::var_os("FWAV_SHARED_DATA") {
        Some(dir) => PathBuf::from(dir),
        None => root().join("../shared/data"),
    };
    let path = dir.join(rel);
    assert!(
        path.exists(),
        "reference data missing: {} (tests read ../shared/data beside the repository, or $FWAV_SHARED_DATA; see ../shared/data/README.md)",
        path.display()
    );
    path
}

/// The four authors' trajectory files.
pub const AUTHOR_TRAJECTORIES: &[&str] = &[
    "trajectories/case-a-ball.json",
    "trajectories/case-b-wall.json",
    "trajectories/case-c-waypoints.json",
    "trajectories/line-0p4mps.json",
];

/// Reads and parses one of the authors' trajectory files as the wire type.
pub fn read_pb_trajectory(rel: &str) -> pb::Trajectory {
    let path = shared_data(rel);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The field violations of a status.
pub fn violations(status: &tonic::Status) -> Vec<(String, String)> {
    fwav::api::status::field_violations(status)
}

/// Deterministic xorshift64 numbers in [0, 1).
pub fn rng(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The largest heading-limited [`random_walk`] the default limits accept
/// (3 constraint units per segment): a plan that runs for tens of seconds
/// (about 27 s for 100 waypoints in a release build), for tests of
/// deadlines, cancellation and shutdown with work in flight.
pub fn slow_plan() -> pb::PlanTrajectoryRequest {
    random_walk(LARGEST_HEADING_WALK, true)
}

/// Waypoints of the largest heading-limited [`random_walk`] the default
/// limits accept: 3 constraint units per segment, one segment more than
/// waypoints.
pub const LARGEST_HEADING_WALK: usize = fwav::api::DEFAULT_MAX_PLAN_CONSTRAINT_UNITS / 3 - 1;

/// The hard case: a random walk of `n` waypoints (0.3 m steps),
/// allocated times, `vh 1.0, vv 0.5` and optionally `heading 1.5 rad/s`.
pub fn random_walk(n: usize, heading: bool) -> pb::PlanTrajectoryRequest {
    let mut r = rng(0x5eed_0000 + n as u64);
    let mut p = [0.0_f64; 3];
    let mut waypoints = Vec::with_capacity(n);
    for _ in 0..n {
        let th = 2.0 * std::f64::consts::PI * r();
        let dz = 0.1 * (2.0 * r() - 1.0);
        p[0] += 0.3 * th.cos();
        p[1] += 0.3 * th.sin();
        p[2] += dz;
        waypoints.push(pb::Waypoint {
            position_m: Some(fwav::api::convert::planning::v3(p[0], p[1], p[2])),
            time_s: None,
        });
    }
    let th = 2.0 * std::f64::consts::PI * r();
    pb::PlanTrajectoryRequest {
        start: Some(pb::BoundaryState {
            position_m: Some(fwav::api::convert::planning::v3(0.0, 0.0, 0.0)),
            ..Default::default()
        }),
        goal: Some(pb::BoundaryState {
            position_m: Some(fwav::api::convert::planning::v3(
                p[0] + 0.3 * th.cos(),
                p[1] + 0.3 * th.sin(),
                p[2],
            )),
            ..Default::default()
        }),
        waypoints,
        limits: Some(pb::PlanLimits {
            max_horizontal_speed_m_per_s: Some(1.0),
            max_vertical_speed_m_per_s: Some(0.5),
            max_heading_rate_rad_per_s: heading.then_some(1.5),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// A child process that is killed (and reaped) when dropped, so a test that
/// fails midway leaves no server behind holding its ports.
pub struct KillOnDrop(pub std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A TrackControl session start on a 10 s line at 0.4 m/s along x from the
/// origin, tracking from the first state, with `watchdog_timeout_s` (s).
pub fn line_session_start(watchdog_timeout_s: f64) -> pb::SessionStart {
    pb::SessionStart {
        trajectory: Some(pb::Trajectory {
            segments: vec![pb::PolynomialSegment {
                duration_s: 10.0,
                x: vec![0.0, 0.4],
                y: vec![0.0],
                z: vec![0.0],
            }],
        }),
        start_mode: pb::StartMode::TrackImmediately as i32,
        watchdog_timeout_s: Some(watchdog_timeout_s),
        ..Default::default()
    }
}

/// A TrackControl stream as a ground station drives it: requests go through
/// a channel (dropped by [`ControlStream::close`] to half-close), answers are
/// read one message at a time.
pub struct ControlStream {
    tx: Option<tokio::sync::mpsc::Sender<pb::TrackControlRequest>>,
    rx: tonic::Streaming<pb::TrackControlResponse>,
}

fn control_request(m: pb::track_control_request::Message) -> pb::TrackControlRequest {
    pb::TrackControlRequest { message: Some(m) }
}

impl ControlStream {
    /// Opens a stream, sending `first` (if any) before the call starts.
    pub async fn open(
        client: &mut pb::control_service_client::ControlServiceClient<Channel>,
        first: impl Into<Option<pb::track_control_request::Message>>,
    ) -> Result<Self, tonic::Status> {
        let (tx, rx) = tokio::sync::mpsc::channel(64);
        if let Some(m) = first.into() {
            tx.send(control_request(m)).await.unwrap();
        }
        let rx = client
            .track_control(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await?
            .into_inner();
        Ok(Self { tx: Some(tx), rx })
    }

    /// A stream from a request channel and the call's answers (for calls
    /// opened by hand, e.g. with extra metadata).
    pub fn from_parts(
        tx: tokio::sync::mpsc::Sender<pb::TrackControlRequest>,
        rx: tonic::Streaming<pb::TrackControlResponse>,
    ) -> Self {
        Self { tx: Some(tx), rx }
    }

    /// A sender of requests on this stream (while it is open).
    pub fn sender(&self) -> tokio::sync::mpsc::Sender<pb::TrackControlRequest> {
        self.tx.clone().expect("request stream open")
    }

    /// Half-closes the request stream.
    pub fn close(&mut self) {
        self.tx = None;
    }

    /// Sends one request.
    pub async fn send(&self, m: pb::track_control_request::Message) {
        self.sender()
            .send(control_request(m))
            .await
            .expect("request stream open");
    }

    /// The next answer, `None` at the end of the stream.
    pub async fn next(
        &mut self,
    ) -> Result<Option<pb::track_control_response::Message>, tonic::Status> {
        Ok(self
            .rx
            .message()
            .await?
            .map(|r| r.message.expect("response has a message")))
    }

    /// The next answer, which must be SessionAccepted.
    pub async fn accepted(&mut self) -> pb::SessionAccepted {
        match self.next().await {
            Ok(Some(pb::track_control_response::Message::Accepted(a))) => a,
            other => panic!("expected SessionAccepted, got {other:?}"),
        }
    }

    /// The next answer, which must be a command.
    pub async fn command(&mut self) -> pb::ActuatorCommand {
        match self.next().await {
            Ok(Some(pb::track_control_response::Message::Command(c))) => c,
            other => panic!("expected a command, got {other:?}"),
        }
    }

    /// The next answer, which must be SessionEnd.
    pub async fn end(&mut self) -> pb::SessionEnd {
        match self.next().await {
            Ok(Some(pb::track_control_response::Message::End(e))) => e,
            other => panic!("expected SessionEnd, got {other:?}"),
        }
    }

    /// The status that ends the stream (after any messages, which are returned).
    pub async fn status(&mut self) -> (Vec<pb::track_control_response::Message>, tonic::Status) {
        let mut seen = Vec::new();
        loop {
            match self.next().await {
                Ok(Some(m)) => seen.push(m),
                Ok(None) => return (seen, tonic::Status::ok("")),
                Err(e) => return (seen, e),
            }
        }
    }
}

/// A 0.4 m/s straight line along x at 1 m altitude lasting `duration` s,
/// on the wire.
pub fn line_pb(duration: f64) -> pb::Trajectory {
    pb::Trajectory {
        segments: vec![pb::PolynomialSegment {
            duration_s: duration,
            x: vec![0.0, 0.4],
            y: vec![],
            z: vec![1.0],
        }],
    }
}

/// A flatness request sampling `traj` at `rate` Hz, everything else default.
pub fn flatness_request(traj: pb::Trajectory, rate: f64) -> pb::EvaluateFlatnessRequest {
    pb::EvaluateFlatnessRequest {
        trajectory: Some(traj),
        sampling: Some(pb::Sampling {
            rate_hz: rate,
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// A codec that sends and receives raw message bytes (for requests a typed
/// client cannot make: undecodable bodies, unknown oneof members).
#[derive(Debug, Clone, Copy, Default)]
pub struct RawCodec;

impl tonic::codec::Codec for RawCodec {
    type Encode = Vec<u8>;
    type Decode = Vec<u8>;
    type Encoder = RawCodec;
    type Decoder = RawCodec;
    fn encoder(&mut self) -> Self::Encoder {
        RawCodec
    }
    fn decoder(&mut self) -> Self::Decoder {
        RawCodec
    }
}

impl tonic::codec::Encoder for RawCodec {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn encode(
        &mut self,
        item: Vec<u8>,
        buf: &mut tonic::codec::EncodeBuf<'_>,
    ) -> Result<(), tonic::Status> {
        prost::bytes::BufMut::put_slice(buf, &item);
        Ok(())
    }
}

impl tonic::codec::Decoder for RawCodec {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn decode(
        &mut self,
        buf: &mut tonic::codec::DecodeBuf<'_>,
    ) -> Result<Option<Vec<u8>>, tonic::Status> {
        use prost::bytes::Buf;
        let n = buf.remaining();
        Ok(Some(buf.copy_to_bytes(n).to_vec()))
    }
}

/// One HTTP/1.1 answer: status, headers (names lower-case) and body.
#[derive(Debug)]
pub struct HttpAnswer {
    /// Status code.
    pub status: u16,
    /// Headers, names lower-case.
    pub headers: Vec<(String, String)>,
    /// Body (as sent; the admin listener does not chunk these answers).
    pub body: String,
}

impl HttpAnswer {
    /// The value of header `name` (lower-case), if present.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }

    /// The body as JSON.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {:?}", self.body))
    }
}

/// Sends one HTTP/1.1 request (`Connection: close`) to `addr` and reads the
/// whole answer. `headers` are extra `Name: value` lines.
pub async fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> HttpAnswer {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = tokio::net::TcpStream::connect(addr).await.expect("connect");
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (n, v) in headers {
        req.push_str(&format!("{n}: {v}\r\n"));
    }
    req.push_str("\r\n");
    req.push_str(body);
    s.write_all(req.as_bytes()).await.expect("send");
    let mut raw = Vec::new();
    tokio::time::timeout(std::time::Duration::from_secs(20), s.read_to_end(&mut raw))
        .await
        .expect("answer in time")
        .expect("read");
    let text = String::from_utf8(raw).expect("utf-8 answer");
    let (head, body) = text.split_once("\r\n\r\n").expect("a header block");
    let mut lines = head.lines();
    let status = lines
        .next()
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|c| c.parse().ok())
        .expect("a status line");
    let headers = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(n, v)| (n.trim().to_ascii_lowercase(), v.trim().to_owned()))
        .collect();
    HttpAnswer {
        status,
        headers,
        body: body.to_owned(),
    }
}
