//! `PlanningService`: the PlanTrajectory RPC handler ([`PlanningApi`]), the
//! cost model it enforces before any work ([`check_limits`],
//! [`constraint_units`]) and [`plan_pb`]. The conversions are
//! [`super::convert::planning`].
//!
//! The answer message is deterministic (same request, same bytes); the
//! wall-clock solve time travels in the [`SOLVE_TIME_HEADER`] response header.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::convert::planning::{request_from_pb, response_to_pb};
use super::work::{Arrival, run_blocking};
use super::{ServerLimits, ServiceContext, pb, status};
use crate::budget::Budget;
use crate::planner;

/// Response header carrying the server's wall-clock solve time in seconds
/// (decimal text, e.g. `0.000312457`), measured around validation, planning
/// and certification.
pub const SOLVE_TIME_HEADER: &str = "fwav-solve-time-s";

/// The PlanningService implementation.
#[derive(Debug, Clone)]
pub struct PlanningApi {
    ctx: Arc<ServiceContext>,
}

impl PlanningApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }
}

/// Refuses requests over the server's published limits (before any work):
/// waypoints ([`ServerLimits::effective_max_waypoints`]), obstacles,
/// segments, and the constraint units of a constrained problem
/// ([`constraint_units`] against
/// [`ServerLimits::max_plan_constraint_units`]).
pub fn check_limits(req: &pb::PlanTrajectoryRequest, limits: &ServerLimits) -> Result<(), Status> {
    let max_waypoints = limits.effective_max_waypoints();
    if req.waypoints.len() > max_waypoints {
        return Err(status::over_limit(
            "waypoints",
            req.waypoints.len(),
            max_waypoints,
            "max_waypoints",
        ));
    }
    if req.obstacles.len() > limits.max_obstacles {
        return Err(status::over_limit(
            "obstacles",
            req.obstacles.len(),
            limits.max_obstacles,
            "max_obstacles",
        ));
    }
    if req.segment_durations_s.len() > limits.max_segments {
        return Err(status::over_limit(
            "segment_durations_s",
            req.segment_durations_s.len(),
            limits.max_segments,
            "max_segments",
        ));
    }
    let (segments, units) = constraint_units(req);
    if units > limits.max_plan_constraint_units {
        let field = if req.segment_durations_s.is_empty() {
            "waypoints"
        } else {
            "segment_durations_s"
        };
        return Err(status::limit_exceeded(
            field,
            &format!(
                "{segments} segments x {} constraints (obstacles + limits) = {units} constraint units; \
                 this server accepts at most {} (GetServerInfo.limits.max_plan_constraint_units): \
                 use fewer segments, obstacles or limits",
                units / segments.max(1),
                limits.max_plan_constraint_units
            ),
            "max_plan_constraint_units",
        ));
    }
    Ok(())
}

/// The segments of a planning request (its durations, else one per
/// untimed or timed waypoint plus one) and its constraint units: segments x
/// (obstacles + the limits it sets among horizontal speed, vertical speed,
/// acceleration and heading rate); 0 without limits or obstacles.
///
/// ```
/// use fwav::api::{pb, planning::constraint_units};
/// let mut r = pb::PlanTrajectoryRequest { waypoints: vec![pb::Waypoint::default(); 9], ..Default::default() };
/// assert_eq!(constraint_units(&r), (10, 0));
/// r.limits = Some(pb::PlanLimits { max_horizontal_speed_m_per_s: Some(1.0), max_heading_rate_rad_per_s: Some(2.0), ..Default::default() });
/// r.obstacles = vec![pb::Obstacle::default(); 3];
/// assert_eq!(constraint_units(&r), (10, 50));
/// ```
pub fn constraint_units(req: &pb::PlanTrajectoryRequest) -> (usize, usize) {
    let segments = if req.segment_durations_s.is_empty() {
        req.waypoints.len() + 1
    } else {
        req.segment_durations_s.len()
    };
    let limits = req.limits.as_ref().map_or(0, |l| {
        [
            l.max_horizontal_speed_m_per_s,
            l.max_vertical_speed_m_per_s,
            l.max_acceleration_m_per_s2,
            l.max_heading_rate_rad_per_s,
        ]
        .iter()
        .filter(|v| v.is_some())
        .count()
    });
    let per = req.obstacles.len() + limits;
    (segments, segments.saturating_mul(per))
}

/// Plans one request end to end on the wire types (validation, limits, planning).
pub fn plan_pb(
    req: &pb::PlanTrajectoryRequest,
    limits: &ServerLimits,
) -> Result<pb::PlanTrajectoryResponse, Status> {
    plan_pb_budgeted(req, limits, &Budget::unlimited())
}

/// [`plan_pb`] under a work budget (`DEADLINE_EXCEEDED` / `CANCELLED` when
/// it runs out or is cancelled).
pub fn plan_pb_budgeted(
    req: &pb::PlanTrajectoryRequest,
    limits: &ServerLimits,
    budget: &Budget,
) -> Result<pb::PlanTrajectoryResponse, Status> {
    check_limits(req, limits)?;
    let core = request_from_pb(req)?;
    let out = planner::plan_budgeted(&core, budget)?;
    Ok(response_to_pb(&out, &core))
}

/// The fully qualified name of PlanTrajectory (metrics label).
pub const RPC: &str = "fwav.v1.PlanningService/PlanTrajectory";

/// Records `fwav_plans_total{status}`, `fwav_planner_solve_seconds` and
/// `fwav_planner_scp_iterations` for one answered plan.
fn record_plan(resp: &pb::PlanTrajectoryResponse, seconds: f64) {
    let name = resp.status().as_str_name();
    let name = name.strip_prefix("PLAN_STATUS_").unwrap_or(name);
    ::metrics::counter!("fwav_plans_total", "status" => name).increment(1);
    ::metrics::histogram!("fwav_planner_solve_seconds").record(seconds);
    if let Some(r) = &resp.report {
        ::metrics::histogram!("fwav_planner_scp_iterations").record(f64::from(r.iterations));
    }
}

#[tonic::async_trait]
impl pb::planning_service_server::PlanningService for PlanningApi {
    async fn plan_trajectory(
        &self,
        request: Request<pb::PlanTrajectoryRequest>,
    ) -> Result<Response<pb::PlanTrajectoryResponse>, Status> {
        let arrival = Arrival::of(&request);
        let req = request.into_inner();
        let limits = self.ctx.limits.clone();
        // the cost model, before any work and without taking a slot
        check_limits(&req, &limits)?;
        let (resp, seconds) = run_blocking(&self.ctx, RPC, arrival, move |budget| {
            let t0 = std::time::Instant::now();
            plan_pb_budgeted(&req, &limits, budget).map(|r| (r, t0.elapsed().as_secs_f64()))
        })
        .await?;
        record_plan(&resp, seconds);
        tracing::debug!(solve_time_s = seconds, status = ?resp.status(), "planned");
        let mut response = Response::new(resp);
        if let Ok(v) = format!("{seconds:.9}").parse() {
            response.metadata_mut().insert(SOLVE_TIME_HEADER, v);
        }
        Ok(response)
    }
}
