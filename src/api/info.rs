//! `InfoService`: the GetServerInfo RPC.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::{RPCS, ServiceContext, convert, pb};

/// The InfoService implementation.
#[derive(Debug, Clone)]
pub struct InfoApi {
    ctx: Arc<ServiceContext>,
}

impl InfoApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }

    /// The answer GetServerInfo gives (also used by the CLI).
    pub fn info(&self) -> pb::GetServerInfoResponse {
        let l = &self.ctx.limits;
        let w = &self.ctx.work;
        let clamp = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        pb::GetServerInfoResponse {
            server_version: env!("CARGO_PKG_VERSION").to_owned(),
            api_version: "fwav.v1".to_owned(),
            build: build_description(),
            default_vehicle: Some(convert::vehicle_to_pb(&self.ctx.default_vehicle)),
            default_gains: Some(super::control::gains_to_pb(
                &crate::control::Gains::preset(crate::control::GainPreset::Paper),
                crate::control::GainPreset::Paper,
            )),
            limits: Some(pb::ServerLimits {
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
                max_concurrent_work: clamp(self.ctx.limiter.max_concurrent()),
                max_queued_work: clamp(w.max_queued),
                max_unary_response_bytes: clamp(l.max_unary_response_bytes),
                max_stream_message_bytes: clamp(l.max_stream_message_bytes),
                max_trace_samples: clamp(l.max_trace_samples),
            }),
            supported_features: super::supported_features(),
            default_session_start: Some(super::control::default_session_start_pb()),
            default_plan_options: Some(super::planning::default_options_pb()),
            default_heading_rate_min_speed_m_per_s:
                super::planning::default_heading_rate_min_speed_m_per_s(),
            implemented_rpcs: RPCS.iter().map(|n| (*n).to_owned()).collect(),
        }
    }
}

/// `"<git commit or unknown> <profile>"`, fixed at build time.
pub fn build_description() -> String {
    let commit = option_env!("FWAV_GIT_COMMIT").unwrap_or("unknown-commit");
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    format!("{commit} {profile}")
}

#[tonic::async_trait]
impl pb::info_service_server::InfoService for InfoApi {
    async fn get_server_info(
        &self,
        _request: Request<pb::GetServerInfoRequest>,
    ) -> Result<Response<pb::GetServerInfoResponse>, Status> {
        Ok(Response::new(self.info()))
    }
}
