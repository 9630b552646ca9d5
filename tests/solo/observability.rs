//! The admin listener against the real server on loopback: `/metrics` is
//! valid Prometheus text documenting every metric, the request counters and
//! latency histogram count calls exactly, `/healthz` and gRPC health on the
//! admin port follow the server into its shutdown, the listener stops with
//! the server, a TrackControl stream is timed over its life (and counted
//! CANCELLED when abandoned), `--admin-listen off` opens nothing, and log lines of
//! `fwav serve` carry the call's span (rpc, peer, request id) without ANSI
//! colour on a pipe.
//!
//! The metrics recorder is process-global, so counts are compared as
//! deltas, and only one test in this binary calls PlanTrajectory.

use crate::util;

use std::collections::{BTreeMap, BTreeSet};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use fwav::api::pb;
use fwav::server::telemetry::{self, MetricKind};
use fwav::server::{RunningServer, ServerConfig};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};

const PLAN: &str = "fwav.v1.PlanningService/PlanTrajectory";

/// A server with both listeners on free loopback ports.
async fn spawn_with_admin() -> (util::TestServer, SocketAddr) {
    let config = ServerConfig {
        admin: Some("127.0.0.1:0".parse().unwrap()),
        ..ServerConfig::default()
    };
    let t = util::spawn_server_with(config).await;
    let admin = t.server.admin_addr().expect("admin listener configured");
    assert!(admin.ip().is_loopback() && admin.port() != 0, "{admin}");
    (t, admin)
}

/// One HTTP/1.1 answer.
#[derive(Debug)]
struct HttpAnswer {
    status: u16,
    headers: BTreeMap<String, String>,
    body: String,
}

/// `GET path` over a fresh connection (`Connection: close`), bounded in time.
async fn http_get(addr: SocketAddr, path: &str) -> std::io::Result<HttpAnswer> {
    let exchange = async {
        let mut s = tokio::net::TcpStream::connect(addr).await?;
        let req = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
        s.write_all(req.as_bytes()).await?;
        let mut raw = Vec::new();
        s.read_to_end(&mut raw).await?;
        Ok::<_, std::io::Error>(raw)
    };
    let raw = tokio::time::timeout(Duration::from_secs(10), exchange)
        .await
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::TimedOut, "no answer in 10 s"))??;
    let text = String::from_utf8(raw).expect("UTF-8 answer");
    let (head, body) = text.split_once("\r\n\r\n").expect("header end");
    let mut lines = head.split("\r\n");
    let status_line = lines.next().unwrap();
    let status: u16 = status_line
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("bad status line {status_line:?}"));
    let headers: BTreeMap<String, String> = lines
        .map(|l| {
            let (k, v) = l.split_once(':').expect("header line");
            (k.trim().to_ascii_lowercase(), v.trim().to_owned())
        })
        .collect();
    let body = if headers.get("transfer-encoding").map(String::as_str) == Some("chunked") {
        dechunk(body)
    } else {
        if let Some(n) = headers.get("content-length") {
            assert_eq!(body.len(), n.parse::<usize>().unwrap(), "content-length");
        }
        body.to_owned()
    };
    Ok(HttpAnswer {
        status,
        headers,
        body,
    })
}

fn dechunk(mut rest: &str) -> String {
    let mut out = String::new();
    loop {
        let (size, after) = rest.split_once("\r\n").expect("chunk size line");
        let n = usize::from_str_radix(size.trim(), 16).expect("hex chunk size");
        if n == 0 {
            return out;
        }
        out.push_str(&after[..n]);
        rest = &after[n + 2..];
    }
}

// ---------------------------------------------------------------------------
// A checker of the Prometheus text exposition format (0.0.4).

/// One sample line.
#[derive(Debug, Clone)]
struct Sample {
    name: String,
    labels: BTreeMap<String, String>,
    value: f64,
}

/// A parsed exposition: samples, and `# HELP` / `# TYPE` by family.
#[derive(Debug, Default)]
struct Exposition {
    samples: Vec<Sample>,
    help: BTreeMap<String, String>,
    types: BTreeMap<String, String>,
}

impl Exposition {
    /// The value of the sample `name` whose labels include `labels`
    /// (0 when absent: a counter not yet incremented); panics when several match.
    fn value(&self, name: &str, labels: &[(&str, &str)]) -> f64 {
        let found: Vec<&Sample> = self
            .samples
            .iter()
            .filter(|s| {
                s.name == name
                    && labels
                        .iter()
                        .all(|(k, v)| s.labels.get(*k).map(String::as_str) == Some(*v))
            })
            .collect();
        assert!(found.len() <= 1, "several samples match {name} {labels:?}");
        found.first().map_or(0.0, |s| s.value)
    }
}

fn valid_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_' || c == ':')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':')
}

/// `{a="x",b="y"}` (after the name) into a map; the rest of the line after it.
fn parse_labels(s: &str) -> Result<(BTreeMap<String, String>, &str), String> {
    let mut labels = BTreeMap::new();
    let Some(mut rest) = s.strip_prefix('{') else {
        return Ok((labels, s));
    };
    loop {
        if let Some(after) = rest.strip_prefix('}') {
            return Ok((labels, after));
        }
        let (key, after) = rest.split_once("=\"").ok_or("label without =\"")?;
        if !valid_name(key) || key.contains(':') {
            return Err(format!("bad label name {key:?}"));
        }
        let mut value = String::new();
        let mut chars = after.char_indices();
        let end = loop {
            match chars.next() {
                None => return Err("unterminated label value".into()),
                Some((i, '"')) => break i,
                Some((_, '\\')) => match chars.next() {
                    Some((_, 'n')) => value.push('\n'),
                    Some((_, c @ ('\\' | '"'))) => value.push(c),
                    other => return Err(format!("bad escape {other:?}")),
                },
                Some((_, '\n')) => return Err("newline in label value".into()),
                Some((_, c)) => value.push(c),
            }
        };
        if labels.insert(key.to_owned(), value).is_some() {
            return Err(format!("label {key} twice"));
        }
        rest = &after[end + 1..];
        rest = rest.strip_prefix(',').unwrap_or(rest);
    }
}

/// Checks `text` line by line: comments are `# HELP name text` or
/// `# TYPE name kind` (before the family's samples), every other non-blank
/// line is `name{labels} value` with a finite value and no timestamp, every
/// family has both HELP and TYPE, and histograms are cumulative with the
/// `+Inf` bucket equal to `_count`.
fn parse_exposition(text: &str) -> Result<Exposition, String> {
    let mut e = Exposition::default();
    for (n, line) in text.lines().enumerate() {
        let at = |m: String| format!("line {}: {m}: {line:?}", n + 1);
        if line.trim().is_empty() {
            continue;
        }
        if let Some(comment) = line.strip_prefix('#') {
            let mut parts = comment.trim_start().splitn(3, ' ');
            match (parts.next(), parts.next(), parts.next()) {
                (Some("HELP"), Some(name), Some(help)) if valid_name(name) => {
                    if e.help.insert(name.into(), help.into()).is_some() {
                        return Err(at("second HELP".into()));
                    }
                }
                (Some("TYPE"), Some(name), Some(kind)) if valid_name(name) => {
                    if !["counter", "gauge", "histogram", "summary", "untyped"].contains(&kind) {
                        return Err(at(format!("unknown type {kind}")));
                    }
                    if e.samples.iter().any(|s| family(&s.name, kind) == name) {
                        return Err(at("TYPE after samples".into()));
                    }
                    if e.types.insert(name.into(), kind.into()).is_some() {
                        return Err(at("second TYPE".into()));
                    }
                }
                _ => return Err(at("comment is neither HELP nor TYPE".into())),
            }
            continue;
        }
        let name_end = line.find(['{', ' ']).ok_or_else(|| at("no value".into()))?;
        let name = &line[..name_end];
        if !valid_name(name) {
            return Err(at(format!("bad metric name {name:?}")));
        }
        let (labels, rest) = parse_labels(&line[name_end..]).map_err(at)?;
        let value_text = rest
            .strip_prefix(' ')
            .ok_or_else(|| at("no space before the value".into()))?;
        if value_text.contains(' ') {
            return Err(at("timestamp or trailing text".into()));
        }
        let value: f64 = value_text
            .parse()
            .map_err(|_| at(format!("value {value_text:?} is not a number")))?;
        if !value.is_finite() {
            return Err(at("value not finite".into()));
        }
        e.samples.push(Sample {
            name: name.into(),
            labels,
            value,
        });
    }
    for s in &e.samples {
        let fam = e
            .types
            .iter()
            .find(|(f, kind)| family(&s.name, kind) == f.as_str())
            .map(|(f, _)| f.clone())
            .ok_or_else(|| format!("sample {} has no # TYPE", s.name))?;
        if !e.help.contains_key(&fam) {
            return Err(format!("family {fam} has no # HELP"));
        }
    }
    check_histograms(&e)?;
    Ok(e)
}

/// The family a sample belongs to, for a family of `kind`.
fn family<'a>(sample: &'a str, kind: &str) -> &'a str {
    if kind == "histogram" || kind == "summary" {
        for suffix in ["_bucket", "_sum", "_count"] {
            if let Some(base) = sample.strip_suffix(suffix) {
                return base;
            }
        }
    }
    sample
}

/// A histogram series' buckets: (upper bound, cumulative count).
type Buckets = Vec<(f64, f64)>;

fn check_histograms(e: &Exposition) -> Result<(), String> {
    for (fam, kind) in &e.types {
        if kind != "histogram" {
            continue;
        }
        // Series by their labels other than `le`.
        let mut series: BTreeMap<Vec<(String, String)>, Buckets> = BTreeMap::new();
        for s in e
            .samples
            .iter()
            .filter(|s| s.name == format!("{fam}_bucket"))
        {
            let le = s
                .labels
                .get("le")
                .ok_or(format!("{fam}_bucket without le"))?;
            let le: f64 = if le == "+Inf" {
                f64::INFINITY
            } else {
                le.parse().map_err(|_| format!("{fam}: le {le:?}"))?
            };
            let key = s
                .labels
                .iter()
                .filter(|(k, _)| *k != "le")
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            series.entry(key).or_default().push((le, s.value));
        }
        for (key, mut buckets) in series {
            buckets.sort_by(|a, b| a.0.total_cmp(&b.0));
            if buckets.windows(2).any(|w| w[1].1 < w[0].1) {
                return Err(format!("{fam}{key:?}: buckets not cumulative {buckets:?}"));
            }
            let last = buckets.last().unwrap();
            let labels: Vec<(&str, &str)> =
                key.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
            let count = e.value(&format!("{fam}_count"), &labels);
            if last.0 != f64::INFINITY || last.1 != count {
                return Err(format!(
                    "{fam}{key:?}: +Inf bucket {last:?} is not _count {count}"
                ));
            }
        }
    }
    Ok(())
}

async fn scrape(admin: SocketAddr) -> Exposition {
    let a = http_get(admin, "/metrics").await.expect("GET /metrics");
    assert_eq!(a.status, 200, "{a:?}");
    let ct = a.headers.get("content-type").expect("content-type");
    assert!(ct.starts_with("text/plain; version=0.0.4"), "{ct}");
    parse_exposition(&a.body).unwrap_or_else(|e| panic!("{e}\n{}", a.body))
}

#[test]
fn exposition_checker_rejects_malformed_text() {
    let good = "# HELP a_total A.\n# TYPE a_total counter\na_total{x=\"1\"} 2\n";
    assert_eq!(
        parse_exposition(good)
            .unwrap()
            .value("a_total", &[("x", "1")]),
        2.0
    );
    for bad in [
        "a_total 1\n",                                   // no TYPE
        "# TYPE a_total counter\na_total 1\n",           // no HELP
        "# HELP a A.\n# TYPE a gauge\na NaN\n",          // not finite
        "# HELP a A.\n# TYPE a gauge\na{x=\"1} 1\n",     // unterminated label
        "# HELP a A.\n# TYPE a gauge\na 1 1700000000\n", // timestamp
        "# HELP a A.\n# TYPE a gauge\n# hello\na 1\n",   // stray comment
        "# HELP a A.\n# TYPE a gauge\n1a 1\n",           // bad name
        "# HELP h H.\n# TYPE h histogram\nh_bucket{le=\"1\"} 2\nh_bucket{le=\"+Inf\"} 1\nh_sum 1\nh_count 1\n",
        "# HELP h H.\n# TYPE h histogram\nh_bucket{le=\"1\"} 1\nh_bucket{le=\"+Inf\"} 1\nh_sum 1\nh_count 2\n",
    ] {
        assert!(parse_exposition(bad).is_err(), "accepted {bad:?}");
    }
}

#[tokio::test]
async fn metrics_is_prometheus_text_documenting_every_fwav_metric() {
    let (t, admin) = spawn_with_admin().await;
    t.info()
        .await
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    // Give every fwav metric a sample so that each family is rendered (the
    // labelled ones with a test label value that no other test reads).
    for m in telemetry::METRICS {
        let labels: Vec<(&'static str, &'static str)> = m
            .labels
            .iter()
            .map(|l| (*l, "observability-test"))
            .collect();
        match m.kind {
            MetricKind::Counter => ::metrics::counter!(m.name, &labels).increment(0),
            MetricKind::Gauge => ::metrics::gauge!(m.name, &labels).increment(0.0),
            MetricKind::Histogram => ::metrics::histogram!(m.name, &labels).record(0.003),
        }
    }
    let e = scrape(admin).await;
    for m in telemetry::METRICS {
        let kind = match m.kind {
            MetricKind::Counter => "counter",
            MetricKind::Gauge => "gauge",
            MetricKind::Histogram => "histogram",
        };
        assert_eq!(
            e.types.get(m.name).map(String::as_str),
            Some(kind),
            "{}",
            m.name
        );
        assert_eq!(
            e.help.get(m.name).map(String::as_str),
            Some(m.help),
            "{}",
            m.name
        );
        // Every sample of the family uses only the declared labels.
        let declared: BTreeSet<&str> = m.labels.iter().copied().chain(["le"]).collect();
        for s in e.samples.iter().filter(|s| family(&s.name, kind) == m.name) {
            for k in s.labels.keys() {
                assert!(declared.contains(k.as_str()), "{}: label {k}", s.name);
            }
        }
    }
    // The histogram sample of 3 ms lands between the 2.5 ms and 5 ms buckets.
    let test = [("le", "0.0025")];
    assert_eq!(e.value("fwav_planner_solve_seconds_bucket", &test), 0.0);
    assert!(e.value("fwav_planner_solve_seconds_bucket", &[("le", "0.005")]) >= 1.0);
    assert_eq!(
        e.value("fwav_build_info", &[("version", env!("CARGO_PKG_VERSION"))]),
        1.0
    );
    assert!(
        e.value(
            "fwav_grpc_requests_total",
            &[("rpc", "fwav.v1.InfoService/GetServerInfo"), ("code", "OK")]
        ) >= 1.0
    );
    t.server.shutdown().await.unwrap();
}

/// Waits (at most 5 s) until `f` holds for a fresh scrape, and returns it.
async fn scrape_until(admin: SocketAddr, f: impl Fn(&Exposition) -> bool) -> Exposition {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let e = scrape(admin).await;
        if f(&e) || Instant::now() > deadline {
            return e;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test]
async fn plan_ok_and_invalid_argument_each_count_exactly_once() {
    let (t, admin) = spawn_with_admin().await;
    let count = |e: &Exposition, code: &str| {
        e.value("fwav_grpc_requests_total", &[("rpc", PLAN), ("code", code)])
    };
    let latency =
        |e: &Exposition| e.value("fwav_grpc_request_duration_seconds_count", &[("rpc", PLAN)]);
    let before = scrape(admin).await;

    let path = util::root().join("examples/line.json");
    let req: pb::PlanTrajectoryRequest =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut planning = t.planning().await;
    let ok = planning
        .plan_trajectory(req.clone())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(ok.status(), pb::PlanStatus::Ok, "{}", ok.reason);
    let mut bad = req;
    bad.obstacles.push(pb::Obstacle::default());
    let e = planning.plan_trajectory(bad).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");

    let after = scrape_until(admin, |e| latency(e) >= latency(&before) + 2.0).await;
    assert_eq!(count(&after, "OK") - count(&before, "OK"), 1.0);
    assert_eq!(
        count(&after, "INVALID_ARGUMENT") - count(&before, "INVALID_ARGUMENT"),
        1.0
    );
    assert_eq!(latency(&after) - latency(&before), 2.0);
    let sum = |e: &Exposition| e.value("fwav_grpc_request_duration_seconds_sum", &[("rpc", PLAN)]);
    let added = sum(&after) - sum(&before);
    assert!(added > 0.0 && added < 60.0, "latency sum grew by {added} s");
    // No other code was counted for PlanTrajectory.
    for s in after
        .samples
        .iter()
        .filter(|s| s.name == "fwav_grpc_requests_total")
    {
        if s.labels["rpc"] == PLAN {
            let code = s.labels["code"].as_str();
            assert!(["OK", "INVALID_ARGUMENT"].contains(&code), "{code}");
        }
    }
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn unknown_methods_are_counted_under_one_label() {
    let (t, admin) = spawn_with_admin().await;
    let unknown = |e: &Exposition| {
        e.value(
            "fwav_grpc_requests_total",
            &[("rpc", telemetry::UNKNOWN_RPC), ("code", "UNIMPLEMENTED")],
        )
    };
    let before = scrape(admin).await;
    let mut grpc = tonic::client::Grpc::new(t.channel().await);
    for path in ["/fwav.v1.PlanningService/Nope", "/random.Service/x-1"] {
        grpc.ready().await.unwrap();
        let e = grpc
            .unary::<pb::GetServerInfoRequest, pb::GetServerInfoResponse, _>(
                tonic::Request::new(pb::GetServerInfoRequest {}),
                path.parse().unwrap(),
                tonic_prost::ProstCodec::default(),
            )
            .await
            .unwrap_err();
        assert_eq!(e.code(), tonic::Code::Unimplemented);
    }
    let after = scrape_until(admin, |e| unknown(e) >= unknown(&before) + 2.0).await;
    assert_eq!(unknown(&after) - unknown(&before), 2.0);
    assert!(
        !after.samples.iter().any(|s| s
            .labels
            .get("rpc")
            .is_some_and(|r| r.contains("Nope") || r.contains("random"))),
        "a path the server does not serve became a label"
    );
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn track_control_duration_is_the_stream_life_and_a_dropped_stream_is_cancelled() {
    use fwav::api::pb::track_control_request::Message as In;
    use fwav::api::pb::track_control_response::Message as Out;
    const TRACK: &str = "fwav.v1.ControlService/TrackControl";
    let (t, admin) = spawn_with_admin().await;
    let count = |e: &Exposition, code: &str| {
        e.value(
            "fwav_grpc_requests_total",
            &[("rpc", TRACK), ("code", code)],
        )
    };
    let n = |e: &Exposition| {
        e.value(
            "fwav_grpc_request_duration_seconds_count",
            &[("rpc", TRACK)],
        )
    };
    let sum = |e: &Exposition| e.value("fwav_grpc_request_duration_seconds_sum", &[("rpc", TRACK)]);
    let start = util::line_session_start(5.0);
    let control = t.control().await;
    let open = |mut control: pb::control_service_client::ControlServiceClient<_>| {
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        tx.try_send(pb::TrackControlRequest {
            message: Some(In::Start(start.clone())),
        })
        .unwrap();
        async move {
            let call = control.track_control(tokio_stream::wrappers::ReceiverStream::new(rx));
            (tx, call.await.unwrap().into_inner())
        }
    };
    let before = scrape(admin).await;

    // A session held open for 400 ms, then closed by the client.
    let opened = Instant::now();
    let (tx, mut rx) = open(control.clone()).await;
    let first = rx.message().await.unwrap().and_then(|r| r.message);
    assert!(matches!(first, Some(Out::Accepted(_))), "{first:?}");
    tokio::time::sleep(Duration::from_millis(400)).await;
    drop(tx);
    while rx.message().await.unwrap().is_some() {}
    let life = opened.elapsed().as_secs_f64();
    let after = scrape_until(admin, |e| n(e) >= n(&before) + 1.0).await;
    assert_eq!(n(&after) - n(&before), 1.0);
    assert_eq!(count(&after, "OK") - count(&before, "OK"), 1.0);
    let measured = sum(&after) - sum(&before);
    assert!(
        (0.4..=life + 0.05).contains(&measured),
        "duration {measured} s for a stream of {life} s"
    );

    // A session the client abandons (drops the call) counts as CANCELLED.
    let (tx, mut rx) = open(control.clone()).await;
    let first = rx.message().await.unwrap().and_then(|r| r.message);
    assert!(matches!(first, Some(Out::Accepted(_))), "{first:?}");
    drop(rx);
    drop(tx);
    let last = scrape_until(admin, |e| n(e) >= n(&after) + 1.0).await;
    assert_eq!(n(&last) - n(&after), 1.0);
    assert_eq!(count(&last, "CANCELLED") - count(&after, "CANCELLED"), 1.0);
    assert_eq!(count(&last, "OK"), count(&after, "OK"));
    t.server.shutdown().await.unwrap();
}

async fn admin_health(admin: SocketAddr, service: &str) -> Result<ServingStatus, tonic::Status> {
    let channel = tonic::transport::Endpoint::from_shared(format!("http://{admin}"))
        .unwrap()
        .connect()
        .await
        .expect("connect to the admin port over h2c");
    HealthClient::new(channel)
        .check(HealthCheckRequest {
            service: service.into(),
        })
        .await
        .map(|r| r.into_inner().status())
}

#[tokio::test]
async fn healthz_and_grpc_health_follow_the_server_into_shutdown() {
    let (t, admin) = spawn_with_admin().await;
    let a = http_get(admin, "/healthz").await.unwrap();
    assert_eq!((a.status, a.body.as_str()), (200, "SERVING\n"));
    assert_eq!(
        admin_health(admin, "").await.unwrap(),
        ServingStatus::Serving
    );
    assert_eq!(
        admin_health(admin, "fwav.v1.PlanningService")
            .await
            .unwrap(),
        ServingStatus::Serving
    );
    let unknown = admin_health(admin, "nope.Service").await.unwrap_err();
    assert_eq!(unknown.code(), tonic::Code::NotFound);
    assert_eq!(http_get(admin, "/nope").await.unwrap().status, 404);

    // Shutdown begins; the admin listener stays up until the server is gone.
    t.server.shutdown_signal().trigger();
    let a = http_get(admin, "/healthz").await.unwrap();
    assert_eq!((a.status, a.body.as_str()), (503, "NOT_SERVING\n"));
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let s = admin_health(admin, "").await.unwrap();
        if s == ServingStatus::NotServing {
            break;
        }
        assert!(Instant::now() < deadline, "admin gRPC health still {s:?}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    t.server.wait().await.unwrap();

    // Stopped with the server: connections are refused.
    let deadline = Instant::now() + Duration::from_secs(5);
    while tokio::net::TcpStream::connect(admin).await.is_ok() {
        assert!(
            Instant::now() < deadline,
            "admin port still open after stop"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test]
async fn no_admin_address_opens_no_admin_listener() {
    let server = RunningServer::start(ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        ..ServerConfig::default()
    })
    .await
    .unwrap();
    assert_eq!(server.admin_addr(), None);
    server.shutdown().await.unwrap();
}

#[tokio::test]
async fn taken_admin_port_fails_start_naming_the_address() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap();
    let e = RunningServer::start(ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        admin: Some(addr),
        ..ServerConfig::default()
    })
    .await
    .unwrap_err();
    assert!(e.to_string().contains(&addr.to_string()), "{e}");
}

// ---------------------------------------------------------------------------
// `fwav serve` as a process: the flag, its listening sockets, log lines.

#[cfg(target_os = "linux")]
mod process {
    use std::io::{BufRead, BufReader};
    use std::process::{Child, Command, Stdio};
    use std::sync::mpsc;

    use super::*;

    /// A `fwav serve` child, killed if the test fails.
    struct Serve {
        child: Child,
        lines: mpsc::Receiver<String>,
        seen: Vec<String>,
    }

    impl Serve {
        fn start(admin: &str) -> Self {
            let mut child = Command::new(env!("CARGO_BIN_EXE_fwav"))
                .args(["serve", "--listen", "127.0.0.1:0", "--admin-listen", admin])
                .env("FWAV_LOG", "info,fwav=debug")
                .env("FWAV_LOG_FORMAT", "text")
                .env_remove("NO_COLOR")
                .env_remove("FWAV_ADMIN_LISTEN")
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
            Self {
                child,
                lines,
                seen: Vec::new(),
            }
        }

        /// The first (new) log line containing every one of `parts`.
        fn wait_for(&mut self, parts: &[&str]) -> String {
            let deadline = Instant::now() + Duration::from_secs(30);
            loop {
                let left = deadline.saturating_duration_since(Instant::now());
                let line = match self.lines.recv_timeout(left) {
                    Ok(l) => l,
                    Err(e) => panic!("no line with {parts:?} ({e}); saw {:#?}", self.seen),
                };
                self.seen.push(line.clone());
                if parts.iter().all(|p| line.contains(p)) {
                    return line;
                }
            }
        }

        /// The address after `addr=` in a log line.
        fn addr_in(line: &str) -> SocketAddr {
            let tail = line.split("addr=").nth(1).expect("addr= field");
            tail.split_whitespace()
                .next()
                .unwrap()
                .parse()
                .expect("an address")
        }

        /// Sockets this process listens on (TCP, v4 and v6).
        fn listening_sockets(&self) -> usize {
            let pid = self.child.id();
            let mut inodes = BTreeSet::new();
            for table in ["tcp", "tcp6"] {
                let text =
                    std::fs::read_to_string(format!("/proc/{pid}/net/{table}")).unwrap_or_default();
                for row in text.lines().skip(1) {
                    let cols: Vec<&str> = row.split_whitespace().collect();
                    if cols.len() > 9 && cols[3] == "0A" {
                        inodes.insert(cols[9].to_owned());
                    }
                }
            }
            std::fs::read_dir(format!("/proc/{pid}/fd"))
                .unwrap()
                .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
                .filter_map(|target| {
                    let t = target.to_string_lossy().into_owned();
                    t.strip_prefix("socket:[")?
                        .strip_suffix(']')
                        .map(str::to_owned)
                })
                .filter(|inode| inodes.contains(inode))
                .count()
        }

        /// SIGTERM, then the exit (bounded); returns whether it exited 0.
        fn terminate(mut self) -> (bool, Vec<String>) {
            // The handler is installed right after "listening": wait for it.
            let status = format!("/proc/{}/status", self.child.id());
            let deadline = Instant::now() + Duration::from_secs(10);
            loop {
                let text = std::fs::read_to_string(&status).unwrap();
                let caught = text
                    .lines()
                    .find_map(|l| l.strip_prefix("SigCgt:"))
                    .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
                    .unwrap();
                if caught & (1 << (15 - 1)) != 0 {
                    break;
                }
                assert!(Instant::now() < deadline, "no SIGTERM handler");
                std::thread::sleep(Duration::from_millis(5));
            }
            // SAFETY: kill(2) on our own child's pid.
            assert_eq!(
                unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) },
                0
            );
            let deadline = Instant::now() + Duration::from_secs(15);
            let ok = loop {
                if let Some(s) = self.child.try_wait().unwrap() {
                    break s.success();
                }
                assert!(Instant::now() < deadline, "no exit 15 s after SIGTERM");
                std::thread::sleep(Duration::from_millis(20));
            };
            while let Ok(l) = self.lines.recv_timeout(Duration::from_secs(2)) {
                self.seen.push(l);
            }
            (ok, std::mem::take(&mut self.seen))
        }
    }

    impl Drop for Serve {
        fn drop(&mut self) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }

    // Multi-threaded: the client's connection task must run (and close its
    // connection) while this test blocks on the child's log and exit.
    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn serve_with_admin_flag_serves_probes_and_logs_call_spans_without_ansi() {
        let mut p = Serve::start("127.0.0.1:0");
        // The admin listener is bound first, then the gRPC port.
        let admin = Serve::addr_in(&p.wait_for(&["admin listener", "addr="]));
        let main = Serve::addr_in(&p.wait_for(&["fwav server listening", "addr="]));
        assert!(admin.ip().is_loopback() && admin.port() != main.port());
        assert_eq!(p.listening_sockets(), 2, "gRPC and admin");
        let a = http_get(admin, "/healthz").await.unwrap();
        assert_eq!(a.status, 200);

        // A call with a request id: its span is in the log line of the
        // planner's debug event.
        let channel = tonic::transport::Endpoint::from_shared(format!("http://{main}"))
            .unwrap()
            .connect()
            .await
            .unwrap();
        let path = util::root().join("examples/line.json");
        let req: pb::PlanTrajectoryRequest =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let mut request = tonic::Request::new(req);
        request
            .metadata_mut()
            .insert("x-request-id", "obs-test-7".parse().unwrap());
        pb::planning_service_client::PlanningServiceClient::new(channel)
            .plan_trajectory(request)
            .await
            .unwrap();
        let line = p.wait_for(&["planned", "request_id=obs-test-7"]);
        assert!(line.contains(&format!("rpc=/{PLAN}")), "{line}");
        assert!(line.contains("peer=127.0.0.1:"), "{line}");

        let (ok, lines) = p.terminate();
        assert!(ok, "fwav serve did not exit 0: {lines:#?}");
        for l in &lines {
            assert!(!l.contains('\u{1b}'), "ANSI escape on a pipe: {l:?}");
        }
    }

    #[test]
    fn serve_with_admin_off_listens_only_on_the_grpc_port() {
        let mut p = Serve::start("off");
        p.wait_for(&["fwav server listening"]);
        assert_eq!(p.listening_sockets(), 1, "only the gRPC port");
        let (ok, lines) = p.terminate();
        assert!(ok, "{lines:#?}");
        assert!(
            !lines.iter().any(|l| l.contains("admin listener")),
            "{lines:#?}"
        );
    }
}
