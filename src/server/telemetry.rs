//! Metrics and per-call log spans of the gRPC server.
//!
//! - [`prometheus`] installs the process's one Prometheus recorder (for the
//!   `metrics` facade every module records with), describes
//!   every fwav metric, and returns the [`PrometheusHandle`] whose
//!   `render()` the admin listener serves at `/metrics`.
//! - [`GrpcMetricsLayer`] is the tower layer around all gRPC services that
//!   counts calls by RPC and status code (`fwav_grpc_requests_total`) and
//!   observes their duration (`fwav_grpc_request_duration_seconds`). The
//!   code is read from the `grpc-status` of the response headers
//!   (trailers-only answers) or of the trailers when the body ends; a body
//!   dropped before its end (the client went away) counts as `CANCELLED`.
//!   A stream's duration is its whole life. An error status without
//!   details (one tonic made itself: an unknown method, a message over the
//!   size limit) gets its google.rpc.ErrorInfo here
//!   ([`crate::api::status::with_error_info`]).
//! - [`rpc_span`] makes the `grpc` span of each call: the RPC path, the
//!   peer address and a request id (the caller's `x-request-id` when it is
//!   short and plain, else one made here).
//!
//! ```
//! use fwav::server::telemetry;
//! let handle = telemetry::prometheus();
//! // Counters without labels are there from the start, at 0.
//! let text = handle.render();
//! assert!(text.contains("# HELP fwav_control_watchdog_expiries_total"));
//! assert!(text.contains("# TYPE fwav_control_watchdog_expiries_total counter"));
//! assert!(text.contains("\nfwav_control_watchdog_expiries_total 0\n"));
//! ```

use std::collections::HashSet;
use std::future::Future;
use std::pin::Pin;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use http_body::{Body, Frame, SizeHint};
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};
use tonic::Code;

/// Counter: finished gRPC calls by `rpc` and `code`.
pub const REQUESTS_TOTAL: &str = "fwav_grpc_requests_total";
/// Histogram: gRPC call duration by `rpc` (a stream's whole life).
pub const REQUEST_DURATION: &str = "fwav_grpc_request_duration_seconds";
/// Gauge: 1, labelled with this build's `version` and `commit`.
pub const BUILD_INFO: &str = "fwav_build_info";
/// The `rpc` label of calls to methods this server does not have (so that
/// random paths cannot grow the label set).
pub const UNKNOWN_RPC: &str = "unknown";

/// Bucket upper bounds (seconds) of every `_seconds` histogram: 100 us to 30 s.
pub const LATENCY_BUCKETS_S: &[f64] = &[
    0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5,
    5.0, 10.0, 30.0,
];

/// Bucket upper bounds of `fwav_planner_scp_iterations`.
pub const ITERATION_BUCKETS: &[f64] = &[
    1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0, 50.0, 100.0, 1000.0,
];

/// How often histogram samples are folded in when nobody scrapes.
const UPKEEP_PERIOD: Duration = Duration::from_secs(5);

/// The kind of a described metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MetricKind {
    /// A monotonic counter.
    Counter,
    /// A value that goes up and down.
    Gauge,
    /// A distribution, exported as a Prometheus histogram.
    Histogram,
}

/// One metric fwav records: its name, kind, label names and help text.
#[derive(Debug, Clone, Copy)]
pub struct MetricInfo {
    /// The metric's name.
    pub name: &'static str,
    /// Its kind.
    pub kind: MetricKind,
    /// The names of its labels (possibly none).
    pub labels: &'static [&'static str],
    /// The `# HELP` text.
    pub help: &'static str,
}

/// Every metric fwav records (by any module). All are described when the
/// recorder is installed; those without labels also start at 0 (except
/// histograms, which appear with their first sample).
pub const METRICS: &[MetricInfo] = &[
    MetricInfo {
        name: REQUESTS_TOTAL,
        kind: MetricKind::Counter,
        labels: &["rpc", "code"],
        help: "Finished gRPC calls by method (rpc) and gRPC status code (code).",
    },
    MetricInfo {
        name: REQUEST_DURATION,
        kind: MetricKind::Histogram,
        labels: &["rpc"],
        help: "Duration of gRPC calls in seconds by method (for TrackControl the stream's life).",
    },
    MetricInfo {
        name: "fwav_plans_total",
        kind: MetricKind::Counter,
        labels: &["status"],
        help: "PlanTrajectory answers by plan status.",
    },
    MetricInfo {
        name: "fwav_planner_solve_seconds",
        kind: MetricKind::Histogram,
        labels: &[],
        help: "Time the planner spent solving one request, in seconds.",
    },
    MetricInfo {
        name: "fwav_planner_scp_iterations",
        kind: MetricKind::Histogram,
        labels: &[],
        help: "Sequential convex programming iterations per planner solve.",
    },
    MetricInfo {
        name: "fwav_calls_shed_total",
        kind: MetricKind::Counter,
        labels: &["rpc"],
        help: "Calls refused with RESOURCE_EXHAUSTED by the concurrency limit, by method.",
    },
    MetricInfo {
        name: "fwav_calls_cancelled_total",
        kind: MetricKind::Counter,
        labels: &["rpc", "reason"],
        help: "Calls whose work was stopped, by method and reason (deadline, cancelled).",
    },
    MetricInfo {
        name: "fwav_control_sessions_active",
        kind: MetricKind::Gauge,
        labels: &[],
        help: "TrackControl sessions currently open.",
    },
    MetricInfo {
        name: "fwav_control_commands_total",
        kind: MetricKind::Counter,
        labels: &["mode"],
        help: "TrackControl commands sent, by control mode.",
    },
    MetricInfo {
        name: "fwav_control_failsafes_total",
        kind: MetricKind::Counter,
        labels: &["reason"],
        help: "TrackControl failsafe commands, by reason.",
    },
    MetricInfo {
        name: "fwav_control_watchdog_expiries_total",
        kind: MetricKind::Counter,
        labels: &[],
        help: "TrackControl state watchdog expiries.",
    },
    MetricInfo {
        name: "fwav_control_sessions_refused_total",
        kind: MetricKind::Counter,
        labels: &["reason"],
        help: "TrackControl streams refused or closed before a session, by reason.",
    },
    MetricInfo {
        name: super::conn::CONNECTIONS_CLOSED_TOTAL,
        kind: MetricKind::Counter,
        labels: &["reason"],
        help: "Connections the server closed, by reason (preface: no HTTP/2 preface in time; idle: no open stream for the idle timeout).",
    },
    MetricInfo {
        name: BUILD_INFO,
        kind: MetricKind::Gauge,
        labels: &["version", "commit"],
        help: "Always 1; the labels name this build's version and git commit.",
    },
];

static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();

/// The process's Prometheus recorder handle, installing the recorder on
/// first use (later calls, e.g. by several servers in one test process,
/// share it). Every metric of [`METRICS`] is described, `fwav_build_info`
/// is set, and a background thread folds histogram samples in every 5 s.
///
/// If another recorder was installed globally before, fwav's metrics go
/// there; the handle returned then renders an empty registry (logged).
pub fn prometheus() -> &'static PrometheusHandle {
    HANDLE.get_or_init(install)
}

fn install() -> PrometheusHandle {
    let builder = PrometheusBuilder::new()
        .set_buckets_for_metric(Matcher::Suffix("_seconds".into()), LATENCY_BUCKETS_S)
        .and_then(|b| {
            b.set_buckets_for_metric(
                Matcher::Full("fwav_planner_scp_iterations".into()),
                ITERATION_BUCKETS,
            )
        })
        .expect("bucket lists are not empty");
    let recorder = builder.build_recorder();
    let handle = recorder.handle();
    if let Err(e) = ::metrics::set_global_recorder(recorder) {
        tracing::warn!(error = %e, "a metrics recorder was already installed; /metrics will be empty");
    }
    describe_all();
    ::metrics::gauge!(BUILD_INFO, "version" => env!("CARGO_PKG_VERSION"), "commit" => commit())
        .set(1.0);
    let upkeep = handle.clone();
    let spawned = std::thread::Builder::new()
        .name("fwav-metrics-upkeep".into())
        .spawn(move || {
            loop {
                std::thread::sleep(UPKEEP_PERIOD);
                upkeep.run_upkeep();
            }
        });
    if let Err(e) = spawned {
        tracing::warn!(error = %e, "cannot start the metrics upkeep thread");
    }
    handle
}

fn describe_all() {
    for m in METRICS {
        let (name, help) = (m.name, m.help);
        match m.kind {
            MetricKind::Counter => {
                ::metrics::describe_counter!(name, help);
                if m.labels.is_empty() {
                    ::metrics::counter!(name).increment(0);
                }
            }
            MetricKind::Gauge => {
                ::metrics::describe_gauge!(name, help);
                if m.labels.is_empty() {
                    ::metrics::gauge!(name).increment(0.0);
                }
            }
            MetricKind::Histogram if name.ends_with("_seconds") => {
                ::metrics::describe_histogram!(name, ::metrics::Unit::Seconds, help)
            }
            MetricKind::Histogram => ::metrics::describe_histogram!(name, help),
        }
    }
}

/// This build's git commit (`FWAV_GIT_COMMIT` at build time), or `unknown`.
pub fn commit() -> &'static str {
    option_env!("FWAV_GIT_COMMIT").unwrap_or("unknown")
}

/// The canonical name of a gRPC status code, as in the gRPC spec
/// (`OK`, `INVALID_ARGUMENT`, ...): the `code` label.
pub fn code_name(code: Code) -> &'static str {
    match code {
        Code::Ok => "OK",
        Code::Cancelled => "CANCELLED",
        Code::Unknown => "UNKNOWN",
        Code::InvalidArgument => "INVALID_ARGUMENT",
        Code::DeadlineExceeded => "DEADLINE_EXCEEDED",
        Code::NotFound => "NOT_FOUND",
        Code::AlreadyExists => "ALREADY_EXISTS",
        Code::PermissionDenied => "PERMISSION_DENIED",
        Code::ResourceExhausted => "RESOURCE_EXHAUSTED",
        Code::FailedPrecondition => "FAILED_PRECONDITION",
        Code::Aborted => "ABORTED",
        Code::OutOfRange => "OUT_OF_RANGE",
        Code::Unimplemented => "UNIMPLEMENTED",
        Code::Internal => "INTERNAL",
        Code::Unavailable => "UNAVAILABLE",
        Code::DataLoss => "DATA_LOSS",
        Code::Unauthenticated => "UNAUTHENTICATED",
    }
}

// The few descriptor fields needed to list the served methods (field
// numbers of google/protobuf/descriptor.proto; other fields are skipped).
#[derive(Clone, PartialEq, prost::Message)]
struct FileSet {
    #[prost(message, repeated, tag = "1")]
    file: Vec<File>,
}

#[derive(Clone, PartialEq, prost::Message)]
struct File {
    #[prost(string, tag = "2")]
    package: String,
    #[prost(message, repeated, tag = "6")]
    service: Vec<ServiceDesc>,
}

#[derive(Clone, PartialEq, prost::Message)]
struct ServiceDesc {
    #[prost(string, tag = "1")]
    name: String,
    #[prost(message, repeated, tag = "2")]
    method: Vec<MethodDesc>,
}

#[derive(Clone, PartialEq, prost::Message)]
struct MethodDesc {
    #[prost(string, tag = "1")]
    name: String,
}

/// Every method the server serves, as `package.Service/Method`: the fwav
/// services, health and both reflection versions, read from their
/// descriptor sets.
pub fn served_methods() -> &'static HashSet<String> {
    static METHODS: OnceLock<HashSet<String>> = OnceLock::new();
    METHODS.get_or_init(|| {
        let sets: [&[u8]; 4] = [
            crate::api::pb::FILE_DESCRIPTOR_SET,
            tonic_health::pb::FILE_DESCRIPTOR_SET,
            tonic_reflection::pb::v1::FILE_DESCRIPTOR_SET,
            tonic_reflection::pb::v1alpha::FILE_DESCRIPTOR_SET,
        ];
        let mut out = HashSet::new();
        for bytes in sets {
            let set = <FileSet as prost::Message>::decode(bytes)
                .expect("descriptor sets built into the binary decode");
            for file in set.file {
                for service in file.service {
                    for method in service.method {
                        let prefix = if file.package.is_empty() {
                            String::new()
                        } else {
                            format!("{}.", file.package)
                        };
                        out.insert(format!("{prefix}{}/{}", service.name, method.name));
                    }
                }
            }
        }
        out
    })
}

/// The `rpc` label of a request path: `package.Service/Method` without the
/// leading `/` when the server has that method, else [`UNKNOWN_RPC`].
pub fn rpc_label(path: &str) -> &'static str {
    let name = path.strip_prefix('/').unwrap_or(path);
    served_methods()
        .get(name)
        .map(String::as_str)
        .unwrap_or(UNKNOWN_RPC)
}

/// The tower layer that records `fwav_grpc_requests_total` and
/// `fwav_grpc_request_duration_seconds` for every call (install with
/// tonic's `Server::builder().layer(GrpcMetricsLayer)`).
#[derive(Debug, Clone, Copy, Default)]
pub struct GrpcMetricsLayer;

impl<S> tower::Layer<S> for GrpcMetricsLayer {
    type Service = GrpcMetrics<S>;

    fn layer(&self, inner: S) -> Self::Service {
        // Install the recorder before the first call records anything.
        let _ = prometheus();
        GrpcMetrics { inner }
    }
}

/// The service made by [`GrpcMetricsLayer`].
#[derive(Debug, Clone)]
pub struct GrpcMetrics<S> {
    inner: S,
}

impl<S, ReqBody, ResBody> tower::Service<http::Request<ReqBody>> for GrpcMetrics<S>
where
    S: tower::Service<http::Request<ReqBody>, Response = http::Response<ResBody>>,
    S::Future: Send + 'static,
    S::Error: Send + 'static,
    ResBody: Body + Send + 'static,
{
    type Response = http::Response<MeteredBody<ResBody>>;
    type Error = S::Error;
    type Future = Pin<Box<dyn Future<Output = Result<Self::Response, S::Error>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, request: http::Request<ReqBody>) -> Self::Future {
        let mut call = CallRecord {
            rpc: rpc_label(request.uri().path()),
            started: Instant::now(),
            code: None,
            done: false,
        };
        let future = self.inner.call(request);
        Box::pin(async move {
            match future.await {
                Ok(mut response) => {
                    add_error_info(response.headers_mut());
                    call.code = grpc_code(response.headers());
                    if call.code.is_some() && response.body().is_end_stream() {
                        // Trailers-only answer (most errors): complete now,
                        // before the client can see it.
                        call.finish();
                    }
                    Ok(response.map(|body| MeteredBody {
                        inner: Box::pin(body),
                        call,
                    }))
                }
                Err(e) => {
                    // No gRPC answer at all (tonic's services do not fail).
                    call.code = Some(Code::Unknown);
                    call.finish();
                    Err(e)
                }
            }
        })
    }
}

/// Gives an error status without details in `headers` (trailers, or the
/// headers of a trailers-only answer) the ErrorInfo of its code
/// ([`crate::api::status::with_error_info`]): the statuses tonic makes
/// itself (an unknown method, a request over the size limit, a
/// transport-level timeout) get one like every status of ours.
fn add_error_info(headers: &mut http::HeaderMap) {
    if headers.contains_key("grpc-status-details-bin") {
        return;
    }
    let Some(status) = tonic::Status::from_header_map(headers) else {
        return;
    };
    if status.code() == Code::Ok {
        return;
    }
    let _ = crate::api::status::with_error_info(status).add_header(headers);
}

/// The `grpc-status` in a header map, if any.
fn grpc_code(headers: &http::HeaderMap) -> Option<Code> {
    headers
        .get("grpc-status")
        .map(|v| Code::from_bytes(v.as_bytes()))
}

/// One call being measured: recorded once, when its body ends or is dropped.
#[derive(Debug)]
struct CallRecord {
    rpc: &'static str,
    started: Instant,
    code: Option<Code>,
    done: bool,
}

impl CallRecord {
    fn finish(&mut self) {
        if self.done {
            return;
        }
        self.done = true;
        // A body dropped before it carried a status: the client went away.
        let code = self.code.unwrap_or(Code::Cancelled);
        ::metrics::counter!(REQUESTS_TOTAL, "rpc" => self.rpc, "code" => code_name(code))
            .increment(1);
        ::metrics::histogram!(REQUEST_DURATION, "rpc" => self.rpc)
            .record(self.started.elapsed().as_secs_f64());
    }
}

impl Drop for CallRecord {
    fn drop(&mut self) {
        self.finish();
    }
}

/// A response body that records its call when it ends (or is dropped).
#[derive(Debug)]
pub struct MeteredBody<B> {
    inner: Pin<Box<B>>,
    call: CallRecord,
}

impl<B: Body> Body for MeteredBody<B> {
    type Data = B::Data;
    type Error = B::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Self::Data>, Self::Error>>> {
        let this = &mut *self;
        let mut frame = match this.inner.as_mut().poll_frame(cx) {
            Poll::Pending => return Poll::Pending,
            Poll::Ready(frame) => frame,
        };
        if let Some(Ok(f)) = &mut frame
            && let Some(trailers) = f.trailers_mut()
        {
            add_error_info(trailers);
        }
        match &frame {
            Some(Ok(f)) => {
                if let Some(trailers) = f.trailers_ref() {
                    if let Some(code) = grpc_code(trailers) {
                        this.call.code = Some(code);
                    }
                    this.call.finish();
                }
            }
            Some(Err(_)) => {
                this.call.code.get_or_insert(Code::Internal);
                this.call.finish();
            }
            None => {
                // Ended without trailers: trailers-only (status in the
                // headers) or, failing that, an answer without a status.
                this.call.code.get_or_insert(Code::Unknown);
                this.call.finish();
            }
        }
        Poll::Ready(frame)
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

/// The peer address of a request (plaintext or TLS connection), if known.
pub fn peer_addr<B>(request: &http::Request<B>) -> Option<std::net::SocketAddr> {
    use tonic::transport::server::{TcpConnectInfo, TlsConnectInfo};
    let ext = request.extensions();
    ext.get::<TcpConnectInfo>()
        .and_then(TcpConnectInfo::remote_addr)
        .or_else(|| {
            ext.get::<TlsConnectInfo<TcpConnectInfo>>()
                .and_then(|i| i.get_ref().remote_addr())
        })
}

/// The request id of a call: the caller's `x-request-id` when it is 1 to
/// 64 characters of `[A-Za-z0-9._-]` (safe to print in logs), else a new
/// one unique in this process (`r` and a number).
pub fn request_id<B>(request: &http::Request<B>) -> String {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    let given = request
        .headers()
        .get("x-request-id")
        .and_then(|v| v.to_str().ok())
        .filter(|s| {
            !s.is_empty()
                && s.len() <= 64
                && s.bytes()
                    .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-'))
        });
    match given {
        Some(s) => s.to_owned(),
        None => format!("r{}", NEXT.fetch_add(1, Ordering::Relaxed)),
    }
}

/// The `grpc` span of one call, with fields `rpc` (the path), `peer` and
/// `request_id` (for tonic's `Server::trace_fn`).
pub fn rpc_span<B>(request: &http::Request<B>) -> tracing::Span {
    let peer = peer_addr(request)
        .map(|a| a.to_string())
        .unwrap_or_else(|| "unknown".into());
    tracing::info_span!(
        "grpc",
        rpc = %request.uri().path(),
        peer = %peer,
        request_id = %request_id(request),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn served_methods_cover_every_service() {
        let m = served_methods();
        for name in [
            "fwav.v1.PlanningService/PlanTrajectory",
            "fwav.v1.ControlService/TrackControl",
            "fwav.v1.InfoService/GetServerInfo",
            "grpc.health.v1.Health/Check",
            "grpc.health.v1.Health/Watch",
            "grpc.reflection.v1.ServerReflection/ServerReflectionInfo",
            "grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
        ] {
            assert!(m.contains(name), "{name} missing from {m:?}");
        }
        assert_eq!(
            rpc_label("/fwav.v1.PlanningService/PlanTrajectory"),
            "fwav.v1.PlanningService/PlanTrajectory"
        );
        assert_eq!(rpc_label("/fwav.v1.PlanningService/Nope"), UNKNOWN_RPC);
        assert_eq!(rpc_label("/x/y"), UNKNOWN_RPC);
    }

    #[test]
    fn code_names_round_trip_through_the_wire_number() {
        for n in 0..=16 {
            let code = Code::from_i32(n);
            let name = code_name(code);
            assert!(name.chars().all(|c| c.is_ascii_uppercase() || c == '_'));
            assert_eq!(name.replace('_', ""), format!("{code:?}").to_uppercase());
        }
        assert_eq!(code_name(Code::InvalidArgument), "INVALID_ARGUMENT");
    }

    #[test]
    fn request_ids_are_taken_only_when_plain() {
        let with = |v: &str| {
            http::Request::builder()
                .header("x-request-id", v)
                .body(())
                .unwrap()
        };
        assert_eq!(request_id(&with("abc-123_x.y")), "abc-123_x.y");
        let injected = request_id(&with("a b;c\"d"));
        assert!(injected.starts_with('r'), "{injected}");
        let long = request_id(&with(&"a".repeat(65)));
        assert!(long.starts_with('r'), "{long}");
        let a = request_id(&http::Request::new(()));
        let b = request_id(&http::Request::new(()));
        assert_ne!(a, b);
    }
}
