//! PlanTrajectory's messages: `pb::PlanTrajectoryRequest` to a
//! [`PlanRequest`] ([`request_from_pb`]), a [`PlanOutcome`] to
//! `pb::PlanTrajectoryResponse` ([`response_to_pb`]), and the published
//! default options ([`default_options_pb`]).
//!
//! Shapes only: a required message (`start`, `goal`, a position, an
//! obstacle's `shape`), the `oneof`s of a boundary derivative, unknown
//! enum numbers, and `options.total_duration_s` with
//! `TIME_ALLOCATION_TOTAL_DURATION`; directions are normalised here (the
//! core takes unit vectors). Values are checked by the planner's validator.

use nalgebra::Vector3;

use super::{trajectory_to_pb, vec3_from_pb, vec3_to_pb};
use crate::api::pb;
use crate::error::InvalidInput;
use crate::planner::{
    BoundaryState, ConstraintKind, Limits, Obstacle, Options, Plan, PlanOutcome, PlanRequest,
    Shape, TimeAllocation, Violation, Waypoint,
};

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

/// An optional count from the wire, `default` when absent.
fn opt_u32(v: Option<u32>, default: usize) -> usize {
    v.map_or(default, |v| v as usize)
}

/// Converts a wire request into a core request (validation of values is
/// completed by [`crate::planner::plan`]).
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
                Ok(pb::TimeAllocation::Fastest) => TimeAllocation::Fastest,
                Ok(pb::TimeAllocation::TimeRegularised) => TimeAllocation::TimeRegularised {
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
                degree: opt_u32(o.degree, od.degree),
                continuity: opt_u32(o.continuity_order, od.continuity),
                snap_weight: o.snap_weight.unwrap_or(od.snap_weight),
                velocity_weight: o.velocity_weight.unwrap_or(od.velocity_weight),
                safety_margin: o.safety_margin_m.unwrap_or(od.safety_margin),
                time_allocation,
                max_iterations: opt_u32(o.max_iterations, od.max_iterations),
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
