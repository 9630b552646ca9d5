//! `PlanningService`: the PlanTrajectory RPC, and the conversions between
//! `pb::PlanTrajectoryRequest`/`Response` and [`crate::planner`] types.
//!
//! The answer message is deterministic (same request, same bytes); the
//! wall-clock solve time travels in the [`SOLVE_TIME_HEADER`] response header.

use std::sync::Arc;

use nalgebra::Vector3;
use tonic::{Request, Response, Status};

use super::convert::{trajectory_to_pb, vec3_from_pb, vec3_to_pb};
use super::work::{Arrival, run_blocking};
use super::{ServerLimits, ServiceContext, pb, status};
use crate::budget::Budget;
use crate::error::InvalidInput;
use crate::planner::{
    self, BoundaryState, ConstraintKind, Limits, Obstacle, Options, Plan, PlanOutcome, PlanRequest,
    Shape, TimeAllocation, Violation, Waypoint,
};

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

fn boundary_from_pb(
    field: &str,
    b: Option<&pb::BoundaryState>,
) -> Result<BoundaryState, InvalidInput> {
    let b = b.ok_or_else(|| InvalidInput::new(field, "is required"))?;
    let position =
        vec3_from_pb("position_m", b.position_m.as_ref()).map_err(|e| e.within(field))?;
    // Each derivative is a oneof: fixed (a vector), free, or absent (rest).
    let fixed = |name: &str, v: &pb::Vector3| -> Result<Option<Vector3<f64>>, InvalidInput> {
        Ok(Some(
            vec3_from_pb(name, Some(v)).map_err(|e| e.within(field))?,
        ))
    };
    use pb::boundary_state::{Acceleration as A, Jerk as J, Velocity as V};
    Ok(BoundaryState {
        position,
        velocity: match &b.velocity {
            None => Some(Vector3::zeros()),
            Some(V::VelocityMPerS(v)) => fixed("velocity_m_per_s", v)?,
            Some(V::FreeVelocity(_)) => None,
        },
        acceleration: match &b.acceleration {
            None => Some(Vector3::zeros()),
            Some(A::AccelerationMPerS2(v)) => fixed("acceleration_m_per_s2", v)?,
            Some(A::FreeAcceleration(_)) => None,
        },
        jerk: match &b.jerk {
            None => Some(Vector3::zeros()),
            Some(J::JerkMPerS3(v)) => fixed("jerk_m_per_s3", v)?,
            Some(J::FreeJerk(_)) => None,
        },
    })
}

fn unit(field: &str, v: Option<&pb::Vector3>) -> Result<Vector3<f64>, InvalidInput> {
    let v = vec3_from_pb(field, v)?;
    let n = v.norm();
    if !(n.is_finite() && n > 1e-12) {
        return Err(InvalidInput::new(field, "must be non-zero"));
    }
    Ok(v / n)
}

fn obstacle_from_pb(i: usize, o: &pb::Obstacle) -> Result<Obstacle, InvalidInput> {
    use pb::obstacle::Shape as S;
    let p = format!("obstacles[{i}]");
    let shape = match &o.shape {
        None => return Err(InvalidInput::new(format!("{p}.shape"), "is required")),
        Some(S::Sphere(s)) => Shape::Sphere {
            center: vec3_from_pb(&format!("{p}.sphere.center_m"), s.center_m.as_ref())?,
            radius: s.radius_m,
        },
        Some(S::Cylinder(c)) => Shape::Cylinder {
            point: vec3_from_pb(&format!("{p}.cylinder.point_m"), c.point_m.as_ref())?,
            axis: unit(&format!("{p}.cylinder.axis"), c.axis.as_ref())?,
            radius: c.radius_m,
            length: c.length_m,
        },
        Some(S::Box(b)) => Shape::Box {
            min: vec3_from_pb(&format!("{p}.box.min_m"), b.min_m.as_ref())?,
            max: vec3_from_pb(&format!("{p}.box.max_m"), b.max_m.as_ref())?,
        },
        Some(S::Polyhedron(h)) => {
            let mut normals = Vec::new();
            let mut offsets = Vec::new();
            for (j, hs) in h.half_spaces.iter().enumerate() {
                let f = format!("{p}.polyhedron.half_spaces[{j}]");
                let raw = vec3_from_pb(&format!("{f}.normal"), hs.normal.as_ref())?;
                let n = raw.norm();
                if !(n.is_finite() && n > 1e-12) {
                    return Err(InvalidInput::new(format!("{f}.normal"), "must be non-zero"));
                }
                normals.push(raw / n);
                offsets.push(hs.offset_m);
            }
            Shape::Polyhedron { normals, offsets }
        }
    };
    Ok(Obstacle {
        shape,
        name: o.name.clone(),
    })
}

fn opt_u32(field: &str, v: Option<u32>, default: usize) -> Result<usize, InvalidInput> {
    let _ = field;
    Ok(v.map_or(default, |v| v as usize))
}

/// Converts a wire request into a core request (validation of values is
/// completed by [`planner::plan`]).
pub fn request_from_pb(r: &pb::PlanTrajectoryRequest) -> Result<PlanRequest, InvalidInput> {
    let start = boundary_from_pb("start", r.start.as_ref())?;
    let goal = boundary_from_pb("goal", r.goal.as_ref())?;
    let waypoints = r
        .waypoints
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let f = format!("waypoints[{i}]");
            Ok(Waypoint {
                position: vec3_from_pb("position_m", w.position_m.as_ref())
                    .map_err(|e| e.within(&f))?,
                time: w.time_s,
            })
        })
        .collect::<Result<Vec<_>, InvalidInput>>()?;
    let obstacles = r
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| obstacle_from_pb(i, o))
        .collect::<Result<Vec<_>, _>>()?;
    let d = Limits::default();
    let limits = match &r.limits {
        None => d,
        Some(l) => Limits {
            max_horizontal_speed: l.max_horizontal_speed_m_per_s,
            max_vertical_speed: l.max_vertical_speed_m_per_s,
            max_heading_rate: l.max_heading_rate_rad_per_s,
            heading_rate_min_speed: l
                .heading_rate_min_speed_m_per_s
                .unwrap_or(d.heading_rate_min_speed),
            max_acceleration: l.max_acceleration_m_per_s2,
        },
    };
    let od = Options::default();
    let options = match &r.options {
        None => od,
        Some(o) => {
            let time_allocation = match pb::TimeAllocation::try_from(o.time_allocation) {
                Ok(pb::TimeAllocation::Unspecified | pb::TimeAllocation::Trapezoidal) => {
                    TimeAllocation::Trapezoidal
                }
                Ok(pb::TimeAllocation::TotalDuration) => match o.total_duration_s {
                    Some(t) => TimeAllocation::TotalDuration(t),
                    None => {
                        return Err(InvalidInput::new(
                            "options.total_duration_s",
                            "is required with TIME_ALLOCATION_TOTAL_DURATION",
                        ));
                    }
                },
                Ok(pb::TimeAllocation::Refined) => TimeAllocation::Refined {
                    time_weight: o.time_weight.unwrap_or(DEFAULT_TIME_WEIGHT),
                },
                Err(_) => {
                    return Err(InvalidInput::new(
                        "options.time_allocation",
                        format!("unknown value {}", o.time_allocation),
                    ));
                }
            };
            Options {
                degree: opt_u32("options.degree", o.degree, od.degree)?,
                continuity: opt_u32(
                    "options.continuity_order",
                    o.continuity_order,
                    od.continuity,
                )?,
                snap_weight: o.snap_weight.unwrap_or(od.snap_weight),
                velocity_weight: o.velocity_weight.unwrap_or(od.velocity_weight),
                safety_margin: o.safety_margin_m.unwrap_or(od.safety_margin),
                time_allocation,
                max_iterations: opt_u32(
                    "options.max_iterations",
                    o.max_iterations,
                    od.max_iterations,
                )?,
            }
        }
    };
    Ok(PlanRequest {
        start,
        goal,
        waypoints,
        durations: r.segment_durations_s.clone(),
        obstacles,
        limits,
        options,
    })
}

/// Default `PlanOptions.time_weight` of `TIME_ALLOCATION_REFINED`.
pub const DEFAULT_TIME_WEIGHT: f64 = 100.0;

/// The default planning options as GetServerInfo publishes them, every
/// optional field set (`total_duration_s` has no default: it is required
/// with `TIME_ALLOCATION_TOTAL_DURATION`). Built from the values
/// [`request_from_pb`] fills in.
pub fn default_options_pb() -> pb::PlanOptions {
    let o = Options::default();
    pb::PlanOptions {
        degree: Some(o.degree as u32),
        continuity_order: Some(o.continuity as u32),
        snap_weight: Some(o.snap_weight),
        velocity_weight: Some(o.velocity_weight),
        safety_margin_m: Some(o.safety_margin),
        time_allocation: pb::TimeAllocation::Trapezoidal as i32,
        total_duration_s: None,
        time_weight: Some(DEFAULT_TIME_WEIGHT),
        max_iterations: Some(o.max_iterations as u32),
    }
}

/// The default `PlanLimits.heading_rate_min_speed_m_per_s`, m/s.
pub fn default_heading_rate_min_speed_m_per_s() -> f64 {
    Limits::default().heading_rate_min_speed
}

fn kind_to_pb(k: ConstraintKind) -> pb::ConstraintKind {
    match k {
        ConstraintKind::HorizontalSpeed => pb::ConstraintKind::HorizontalSpeed,
        ConstraintKind::VerticalSpeed => pb::ConstraintKind::VerticalSpeed,
        ConstraintKind::HeadingRate => pb::ConstraintKind::HeadingRate,
        ConstraintKind::Acceleration => pb::ConstraintKind::Acceleration,
        ConstraintKind::Obstacle => pb::ConstraintKind::Obstacle,
        ConstraintKind::Equality => pb::ConstraintKind::Equality,
    }
}

fn violation_to_pb(v: &Violation) -> pb::ConstraintViolation {
    use pb::constraint_violation::ExcessAmount as E;
    // The core reports 0 for a constraint named by an infeasibility
    // certificate (binding, amount not measured): the oneof is then absent.
    let x = v.excess;
    let excess_amount = (x != 0.0 && x.is_finite()).then_some(match v.kind {
        ConstraintKind::HorizontalSpeed | ConstraintKind::VerticalSpeed => E::ExcessMPerS(x),
        ConstraintKind::HeadingRate => E::ExcessRadPerS(x),
        ConstraintKind::Acceleration => E::ExcessMPerS2(x),
        ConstraintKind::Obstacle => E::ExcessM(x),
        ConstraintKind::Equality => E::ExcessRelative(x),
    });
    pb::ConstraintViolation {
        kind: kind_to_pb(v.kind) as i32,
        obstacle_index: v.obstacle_index.map(|i| i as u32),
        time_s: if v.time.is_finite() { v.time } else { 0.0 },
        segment_index: v.segment as u32,
        excess_amount,
    }
}

fn report_to_pb(p: &Plan) -> pb::PlanReport {
    let r = &p.report;
    let c = &r.certificate;
    pb::PlanReport {
        cost: r.cost,
        snap_energy_m2_per_s7: r.snap_energy,
        iterations: r.iterations as u32,
        max_horizontal_speed_m_per_s: c.max_horizontal_speed.value,
        max_vertical_speed_m_per_s: c.max_vertical_speed.value,
        max_heading_rate_rad_per_s: c.max_heading_rate.value,
        max_acceleration_m_per_s2: c.max_acceleration.value,
        clearances: c
            .clearances
            .iter()
            .map(|cl| pb::ObstacleClearance {
                obstacle_index: cl.obstacle_index as u32,
                name: cl.name.clone(),
                min_clearance_m: cl.min_clearance,
                time_s: cl.time,
                lower_bound_m: cl.lower_bound,
            })
            .collect(),
        segment_durations_s: r.durations.clone(),
        total_duration_s: r.total_duration,
    }
}

/// Converts an outcome to the wire response.
pub fn response_to_pb(out: &PlanOutcome, _req: &PlanRequest) -> pb::PlanTrajectoryResponse {
    let (status, reason, best, violations): (pb::PlanStatus, String, Option<&Plan>, &[Violation]) =
        match out {
            PlanOutcome::Ok(p) => (pb::PlanStatus::Ok, String::new(), Some(p), &[]),
            PlanOutcome::Infeasible {
                reason,
                violations,
                best,
            } => (
                pb::PlanStatus::Infeasible,
                reason.clone(),
                best.as_ref(),
                violations,
            ),
            PlanOutcome::NotConverged {
                reason,
                violations,
                best,
            } => (
                pb::PlanStatus::NotConverged,
                reason.clone(),
                best.as_ref(),
                violations,
            ),
            PlanOutcome::SolverFailure { reason, best } => (
                pb::PlanStatus::SolverFailure,
                reason.clone(),
                best.as_ref(),
                &[],
            ),
        };
    let ok = status == pb::PlanStatus::Ok;
    pb::PlanTrajectoryResponse {
        status: status as i32,
        reason,
        // Presence of `trajectory` means certified: a non-OK answer's
        // iterate goes to `best_attempt` only.
        trajectory: ok
            .then(|| best.map(|p| trajectory_to_pb(&p.trajectory)))
            .flatten(),
        best_attempt: (!ok)
            .then(|| best.map(|p| trajectory_to_pb(&p.trajectory)))
            .flatten(),
        report: best.map(report_to_pb),
        violations: violations.iter().map(violation_to_pb).collect(),
    }
}

/// A wire Vector3 (for building requests in examples and tests).
pub fn v3(x: f64, y: f64, z: f64) -> pb::Vector3 {
    vec3_to_pb(&Vector3::new(x, y, z))
}
