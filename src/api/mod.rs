//! The wire layer: generated prost/tonic types ([`pb`]), every conversion
//! to and from the core types ([`convert`], one submodule per service), the
//! one mapping of errors to statuses ([`status`]), and one service's
//! handlers per file ([`planning`], [`flatness`], [`simulation`],
//! [`control`], [`evaluation`], [`info`], [`fleet`]). No other module sees prost or
//! tonic types; the numerical core never depends on this module, and
//! validates the values (the edge translates shapes and enforces the
//! published limits).
//!
//! Principal types: [`ServiceContext`] (read-only configuration shared by all
//! services and sessions), [`ServerLimits`] (the request limits published
//! by `GetServerInfo` and enforced here before any work: the cost model) and
//! [`work::WorkLimiter`] (deadlines and the concurrency limit of the
//! CPU-heavy RPCs).
//!
//! ```
//! use std::sync::Arc;
//! use fwav::api::{ServiceContext, info::InfoApi};
//! let ctx = Arc::new(ServiceContext::default());
//! let _info = InfoApi::new(ctx.clone());
//! assert!(ctx.limits.max_segments >= 10_000);
//! ```

pub mod codec;
pub mod control;
pub mod convert;
pub mod evaluation;
pub mod flatness;
pub mod fleet;
pub mod info;
pub mod planning;
pub mod simulation;
pub mod status;
pub mod work;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};
use tokio::sync::Notify;

use crate::budget::{Budget, Canceller};
use crate::vehicle::VehicleParams;

/// Generated `fwav.v1` messages, services and proto3 JSON (serde) impls.
pub mod pb {
    #![allow(missing_docs, clippy::all, clippy::pedantic)]
    tonic::include_proto!("fwav.v1");
    include!(concat!(env!("OUT_DIR"), "/fwav.v1.serde.rs"));
    /// Encoded `FileDescriptorSet` of the fwav.v1 protos (for reflection).
    pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("fwav_descriptor");
}

/// The server's request limits (the cost model). Requests over them are
/// refused with `INVALID_ARGUMENT` naming the field before any work is done;
/// GetServerInfo publishes exactly these values. Together with the call
/// deadline they bound the time and memory of every call (measured:
/// BENCHMARKS.md, "Bounded work").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServerLimits {
    /// Most segments in a planning request or a trajectory.
    pub max_segments: usize,
    /// Most waypoints in a planning request (each untimed waypoint adds a
    /// segment, so [`ServerLimits::effective_max_waypoints`] is what is
    /// enforced and published: at most `max_segments - 1`).
    pub max_waypoints: usize,
    /// Most polynomial coefficients per axis of one trajectory segment
    /// (degree + 1) in any request that carries a trajectory.
    pub max_coefficients_per_segment: usize,
    /// Most constraint units of a planning request with any limit or
    /// obstacle: segments x (obstacles + limits given, each of horizontal
    /// speed, vertical speed, acceleration and heading rate counting one).
    /// Requests without limits or obstacles (the O(M) equality solve) are
    /// bounded by `max_segments` only.
    pub max_plan_constraint_units: usize,
    /// Most obstacles in a planning request.
    pub max_obstacles: usize,
    /// Most samples one StreamFlatness request may produce
    /// (EvaluateFlatness is also bounded by `max_unary_response_bytes`).
    pub max_flatness_samples: usize,
    /// Most concurrent TrackControl sessions.
    pub max_control_sessions: usize,
    /// Longest simulated flight, s.
    pub max_simulation_duration_s: f64,
    /// Most recorded samples in one evaluation request.
    pub max_recorded_samples: usize,
    /// Largest request message, bytes (also tonic's encoding limit).
    pub max_message_bytes: usize,
    /// Largest unary answer, bytes (4 MiB: gRPC's stock receive limit).
    /// EvaluateFlatness and SimulateFlight refuse up front a request whose
    /// samples would not fit: see [`ServerLimits::items_per_response`].
    pub max_unary_response_bytes: usize,
    /// Largest message of a server stream (StreamFlatness,
    /// StreamSimulation), bytes: see [`ServerLimits::items_per_chunk`].
    pub max_stream_message_bytes: usize,
    /// Most trace samples one StreamSimulation may produce.
    pub max_trace_samples: usize,
    /// Most FleetService.WatchSessions streams open at once.
    pub max_fleet_watchers: usize,
}

/// The features this build supports ([`pb::Feature`] names without the
/// prefix, lower case), published in GetServerInfo and SessionAccepted and
/// checked against `SessionStart.required_features`.
pub const SUPPORTED_FEATURES: &[pb::Feature] = &[
    pb::Feature::StateEstimation,
    pb::Feature::ActionAck,
    pb::Feature::ServerTiming,
    pb::Feature::FailsafeCause,
    pb::Feature::StreamingAnswers,
    pb::Feature::DrainCommand,
    pb::Feature::OperatorOverride,
];

/// The wire name of a feature: `FEATURE_ACTION_ACK` -> `action_ack`.
pub fn feature_name(f: pb::Feature) -> String {
    let n = f.as_str_name();
    n.strip_prefix("FEATURE_").unwrap_or(n).to_ascii_lowercase()
}

/// [`SUPPORTED_FEATURES`] as wire strings.
pub fn supported_features() -> Vec<String> {
    SUPPORTED_FEATURES
        .iter()
        .map(|f| feature_name(*f))
        .collect()
}

/// Bytes of a unary response reserved for everything but its repeated
/// samples (the feasibility summary or tracking report, the reason):
/// 1.6 % of the 4 MiB default. An answer whose summary is larger still (a
/// pathological number of feasibility intervals) is refused after the work
/// with the same error, so no answer exceeds the limit.
pub const RESPONSE_HEADROOM_BYTES: usize = 64 * 1024;

/// Bytes of a stream message reserved for everything but its samples: the
/// `oneof` member's tag and length (at most 1 + 5) and `first_index` (at
/// most 1 + 10).
pub const CHUNK_HEADROOM_BYTES: usize = 32;

impl ServerLimits {
    /// How many repeated items of at most `item_bytes` encoded bytes each fit
    /// in one unary response of at most `max_unary_response_bytes`, after
    /// [`RESPONSE_HEADROOM_BYTES`] for the rest of the message.
    ///
    /// ```
    /// use fwav::api::ServerLimits;
    /// let l = ServerLimits::default();
    /// assert_eq!(l.items_per_response(1000), ((4 << 20) - 64 * 1024) / 1000);
    /// ```
    pub fn items_per_response(&self, item_bytes: usize) -> usize {
        self.max_unary_response_bytes
            .saturating_sub(RESPONSE_HEADROOM_BYTES)
            / item_bytes.max(1)
    }

    /// How many repeated items of at most `item_bytes` encoded bytes each fit
    /// in one stream message of at most `max_stream_message_bytes`, after
    /// [`CHUNK_HEADROOM_BYTES`] (at least 1).
    ///
    /// ```
    /// use fwav::api::ServerLimits;
    /// let l = ServerLimits::default();
    /// assert_eq!(l.items_per_chunk(1000), ((1 << 20) - 32) / 1000);
    /// ```
    pub fn items_per_chunk(&self, item_bytes: usize) -> usize {
        (self
            .max_stream_message_bytes
            .saturating_sub(CHUNK_HEADROOM_BYTES)
            / item_bytes.max(1))
        .max(1)
    }

    /// The samples per chunk of a stream request: `requested` (>= 1, else
    /// `INVALID_ARGUMENT` naming `samples_per_chunk`), at most
    /// [`ServerLimits::items_per_chunk`], which is also the default.
    pub fn samples_per_chunk(
        &self,
        requested: Option<u32>,
        item_bytes: usize,
    ) -> Result<usize, tonic::Status> {
        let most = self.items_per_chunk(item_bytes);
        match requested {
            None => Ok(most),
            Some(0) => Err(status::invalid(
                "samples_per_chunk",
                &format!("must be >= 1 (absent: {most}, the most that fit in one message)"),
            )),
            Some(n) => Ok((n as usize).min(most)),
        }
    }

    /// The most waypoints a planning request may have: `max_waypoints`, and
    /// no more than `max_segments - 1` (untimed waypoints make one segment
    /// each). Published as GetServerInfo's `max_waypoints`.
    ///
    /// ```
    /// use fwav::api::ServerLimits;
    /// let l = ServerLimits { max_segments: 100, max_waypoints: 500, ..ServerLimits::default() };
    /// assert_eq!(l.effective_max_waypoints(), 99);
    /// assert_eq!(ServerLimits::default().effective_max_waypoints(), 9_999);
    /// ```
    pub fn effective_max_waypoints(&self) -> usize {
        self.max_waypoints.min(self.max_segments.saturating_sub(1))
    }

    /// The unary request inside a streaming variant's (field `request`,
    /// required), with its trajectory (from `trajectory`) checked by
    /// [`Self::check_trajectory`]; errors name `request.…`.
    pub fn stream_request<T>(
        &self,
        inner: Option<T>,
        trajectory: impl Fn(&T) -> Option<&pb::Trajectory>,
    ) -> Result<T, tonic::Status> {
        let inner = inner.ok_or_else(|| status::invalid("request", "is required"))?;
        if let Some(t) = trajectory(&inner) {
            self.check_trajectory("trajectory", t)
                .map_err(|s| status::within("request", s))?;
        }
        Ok(inner)
    }

    /// Refuses a wire trajectory (request field `field`) with more than
    /// `max_segments` segments or more than `max_coefficients_per_segment`
    /// coefficients on an axis of a segment, naming the field
    /// (`trajectory.segments[3].x`), before any work.
    pub fn check_trajectory(&self, field: &str, t: &pb::Trajectory) -> Result<(), tonic::Status> {
        if t.segments.len() > self.max_segments {
            return Err(status::over_limit(
                &format!("{field}.segments"),
                t.segments.len(),
                self.max_segments,
                "max_segments",
            ));
        }
        for (i, s) in t.segments.iter().enumerate() {
            for (axis, c) in [("x", &s.x), ("y", &s.y), ("z", &s.z)] {
                if c.len() > self.max_coefficients_per_segment {
                    return Err(status::limit_exceeded(
                        &format!("{field}.segments[{i}].{axis}"),
                        &format!(
                            "has {} coefficients; this server accepts at most {} per segment and axis \
                             (degree {}; see GetServerInfo.limits.max_coefficients_per_segment)",
                            c.len(),
                            self.max_coefficients_per_segment,
                            self.max_coefficients_per_segment.saturating_sub(1)
                        ),
                        "max_coefficients_per_segment",
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Default of [`ServerLimits::max_plan_constraint_units`], set by stop
/// latency (BENCHMARKS.md, "Bounded work"): a cancelled or expired plan
/// must stop within 50 ms, and the longest stretch between two budget
/// checks is one clarabel set-up or interior-point iteration on the
/// largest QP, which grows with the units. On the heaviest case found (a
/// random walk with horizontal, vertical and heading-rate limits) the
/// longest stretch measured 32 ms of CPU time at 300 units, 44 ms at 402
/// and 133 ms at 798 (release build, [`crate::budget::GapProbe`]). At 300
/// units (100 segments with all three limits) such a plan peaks at about
/// 67 MiB, so memory (512 MiB in the deploy files, 2 work slots) is not
/// what binds. A server that can accept longer stops raises it with
/// `fwav serve --max-plan-constraint-units`.
pub const DEFAULT_MAX_PLAN_CONSTRAINT_UNITS: usize = 300;

impl Default for ServerLimits {
    fn default() -> Self {
        Self {
            max_segments: 10_000,
            max_waypoints: 9_999,
            max_coefficients_per_segment: 16,
            max_plan_constraint_units: DEFAULT_MAX_PLAN_CONSTRAINT_UNITS,
            max_obstacles: 256,
            max_flatness_samples: 100_000,
            max_control_sessions: 64,
            max_simulation_duration_s: 600.0,
            max_recorded_samples: 1_000_000,
            max_message_bytes: 64 * 1024 * 1024,
            max_unary_response_bytes: 4 * 1024 * 1024,
            max_stream_message_bytes: 1024 * 1024,
            max_trace_samples: 1_000_000,
            max_fleet_watchers: 16,
        }
    }
}

/// Which answer a request is validated for: its sample limits differ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answer {
    /// One unary message of at most `limits.max_unary_response_bytes`.
    Unary,
    /// A server stream (bounded by the sample-count limit only).
    Stream,
}

/// Read-only configuration shared by every service and session.
#[derive(Debug, Clone, Default)]
pub struct ServiceContext {
    /// Request limits.
    pub limits: ServerLimits,
    /// Vehicle parameters used where a request gives none.
    pub default_vehicle: VehicleParams,
    /// Triggered when the server begins a graceful shutdown: long-lived
    /// streams end themselves (with a reason) when they see it.
    pub shutdown: Shutdown,
    /// TrackControl session and connection hygiene (start timeout,
    /// per-caller limit, drain mode, state envelope).
    pub streams: control::StreamConfig,
    /// Deadlines and concurrency of the CPU-heavy RPCs.
    pub work: work::WorkLimits,
    /// The slots of the CPU-heavy RPCs (made from `work`; shared by clones).
    pub limiter: work::WorkLimiter,
    /// The open TrackControl sessions as FleetService sees them (shared by
    /// clones).
    pub fleet: crate::fleet::Registry,
}

impl ServiceContext {
    /// A context with `work`'s limits and a fresh limiter for them.
    pub fn with_work(mut self, work: work::WorkLimits) -> Self {
        self.limiter = work::WorkLimiter::new(&work);
        self.work = work;
        self
    }
}

/// A one-way shutdown signal shared by the server and its sessions, and the
/// parent budget of all unary work ([`Shutdown::work_budget`]), cancelled
/// when the shutdown grace ends ([`Shutdown::cancel_work`]).
#[derive(Debug, Clone)]
pub struct Shutdown(Arc<ShutdownInner>);

#[derive(Debug)]
struct ShutdownInner {
    triggered: AtomicBool,
    notify: Notify,
    work: Budget,
    work_canceller: Canceller,
}

impl Default for Shutdown {
    fn default() -> Self {
        let (work, work_canceller) = Budget::new(None);
        Self(Arc::new(ShutdownInner {
            triggered: AtomicBool::new(false),
            notify: Notify::default(),
            work,
            work_canceller,
        }))
    }
}

impl Shutdown {
    /// The parent budget of every call's work: make each call's budget a
    /// [`Budget::child`] of it, so [`Shutdown::cancel_work`] stops them all.
    pub fn work_budget(&self) -> &Budget {
        &self.0.work
    }

    /// Cancels all work budgeted under [`Shutdown::work_budget`] (called when
    /// the shutdown grace period ends).
    pub fn cancel_work(&self) {
        self.0.work_canceller.cancel();
    }

    /// Starts the shutdown (idempotent) and wakes every waiter.
    pub fn trigger(&self) {
        self.0.triggered.store(true, Ordering::SeqCst);
        self.0.notify.notify_waiters();
    }

    /// Whether shutdown has started.
    pub fn is_triggered(&self) -> bool {
        self.0.triggered.load(Ordering::SeqCst)
    }

    /// Resolves once shutdown has started (at once if it already has).
    pub async fn wait(&self) {
        loop {
            let notified = self.0.notify.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            if self.is_triggered() {
                return;
            }
            notified.await;
        }
    }
}

/// Who is calling: set by the server's authentication layer as a request
/// extension (`request.extensions().get::<Caller>()`) on every call it lets
/// through. Without tokens configured (plaintext on loopback) every call is
/// [`Caller::anonymous`] with every scope.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Caller {
    /// The token's name from the tokens file (never the secret), or
    /// `"anonymous"`.
    pub name: String,
    /// What the caller may do.
    pub scopes: Scopes,
}

impl Caller {
    /// The caller when no tokens are configured: every scope.
    pub fn anonymous() -> Self {
        Self {
            name: "anonymous".into(),
            scopes: Scopes::all(),
        }
    }
}

/// Token scopes. `plan` covers PlanTrajectory, EvaluateFlatness,
/// StreamFlatness, SimulateFlight, StreamSimulation and EvaluateTracking; `control` covers TrackControl;
/// `operator` covers fleet operations (listing and commanding other
/// callers' sessions). GetServerInfo and reflection need any valid token;
/// `grpc.health.v1` needs none.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Scopes {
    /// Planning and evaluation RPCs.
    pub plan: bool,
    /// Vehicle control (TrackControl).
    pub control: bool,
    /// Fleet operator actions.
    pub operator: bool,
}

impl Scopes {
    /// Every scope.
    pub fn all() -> Self {
        Self {
            plan: true,
            control: true,
            operator: true,
        }
    }
}

/// Fully qualified names (`fwav.v1.Service/Method`) of every RPC of the v1
/// API, in the order the protos declare them: the one list, generated by
/// `build.rs` from the descriptor set. This build serves each of them.
pub const RPCS: &[&str] = include!(concat!(env!("OUT_DIR"), "/fwav_rpcs.rs"));
