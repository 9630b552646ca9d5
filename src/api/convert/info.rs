//! GetServerInfo's answer: the server's configuration on the wire
//! ([`server_info_to_pb`]: the [`crate::api::ServerLimits`] with the work
//! limits, the defaults every absent request field takes, and the RPCs and
//! features of this build).

use crate::api::{RPCS, ServiceContext, pb, supported_features};
use crate::control::{GainPreset, Gains};

/// The GetServerInfo answer for `ctx`; `build` is the build description.
pub fn server_info_to_pb(ctx: &ServiceContext, build: String) -> pb::GetServerInfoResponse {
    pb::GetServerInfoResponse {
        server_version: env!("CARGO_PKG_VERSION").to_owned(),
        api_version: "fwav.v1".to_owned(),
        build,
        default_vehicle: Some(super::vehicle_to_pb(&ctx.default_vehicle)),
        default_gains: Some(super::gains_to_pb(
            &Gains::preset(GainPreset::Paper),
            GainPreset::Paper,
        )),
        limits: Some(limits_to_pb(ctx)),
        supported_features: supported_features(),
        default_session_start: Some(super::control::default_session_start_pb()),
        default_plan_options: Some(super::planning::default_options_pb()),
        default_heading_rate_min_speed_m_per_s:
            super::planning::default_heading_rate_min_speed_m_per_s(),
        implemented_rpcs: RPCS.iter().map(|n| (*n).to_owned()).collect(),
    }
}

/// The published limits: `ctx`'s [`crate::api::ServerLimits`] with its
/// work limits and slots (counts saturate at `u32::MAX`; `max_waypoints`
/// is [`crate::api::ServerLimits::effective_max_waypoints`]).
pub fn limits_to_pb(ctx: &ServiceContext) -> pb::ServerLimits {
    let l = &ctx.limits;
    let w = &ctx.work;
    let clamp = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
    pb::ServerLimits {
        max_segments: clamp(l.max_segments),
        max_waypoints: clamp(l.effective_max_waypoints()),
        max_obstacles: clamp(l.max_obstacles),
        max_flatness_samples: clamp(l.max_flatness_samples),
        max_control_sessions: clamp(l.max_control_sessions),
        max_simulation_duration_s: l.max_simulation_duration_s,
        max_recorded_samples: clamp(l.max_recorded_samples),
        max_message_bytes: clamp(l.max_message_bytes),
        max_coefficients_per_segment: clamp(l.max_coefficients_per_segment),
        max_plan_constraint_units: clamp(l.max_plan_constraint_units),
        call_timeout_s: w.call_timeout.as_secs_f64(),
        max_concurrent_work: clamp(ctx.limiter.max_concurrent()),
        max_queued_work: clamp(w.max_queued),
        max_unary_response_bytes: clamp(l.max_unary_response_bytes),
        max_stream_message_bytes: clamp(l.max_stream_message_bytes),
        max_trace_samples: clamp(l.max_trace_samples),
        max_fleet_watchers: clamp(l.max_fleet_watchers),
    }
}
