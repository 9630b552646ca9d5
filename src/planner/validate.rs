//! Validation of a [`PlanRequest`], naming fields as in the wire request
//! (`waypoints[2].position_m`, `segment_durations_s[0]`, `options.degree`).

use nalgebra::Vector3;

use super::geometry::{polyhedron_unbounded, polyhedron_vertices};
use super::types::{PlanRequest, Shape, TimeAllocation};
use crate::error::{InvalidInput, require_non_negative, require_positive};

/// Smallest and largest supported degree.
pub const DEGREE_RANGE: (usize, usize) = (5, 11);

/// Largest coordinate magnitude accepted, m (keeps powers of coefficients finite).
pub const MAX_COORD: f64 = 1e6;

fn vec3(field: &str, v: &Vector3<f64>) -> Result<(), InvalidInput> {
    for (i, name) in ["x", "y", "z"].iter().enumerate() {
        let x = v[i];
        if !x.is_finite() || x.abs() > MAX_COORD {
            return Err(InvalidInput::new(
                format!("{field}.{name}"),
                format!("must be finite with magnitude <= {MAX_COORD}, got {x}"),
            ));
        }
    }
    Ok(())
}

fn opt_pos(field: &str, v: Option<f64>) -> Result<(), InvalidInput> {
    if let Some(v) = v {
        require_positive(field, v)?;
    }
    Ok(())
}

/// Checks every field; the first problem found is returned.
pub fn validate(req: &PlanRequest) -> Result<(), InvalidInput> {
    let o = &req.options;
    if o.degree < DEGREE_RANGE.0 || o.degree > DEGREE_RANGE.1 {
        return Err(InvalidInput::new(
            "options.degree",
            format!(
                "must be in {}..={}, got {}",
                DEGREE_RANGE.0, DEGREE_RANGE.1, o.degree
            ),
        ));
    }
    if o.continuity < 1 || o.continuity >= o.degree {
        return Err(InvalidInput::new(
            "options.continuity_order",
            format!(
                "must be in 1..{} (below the degree {}), got {}",
                o.degree, o.degree, o.continuity
            ),
        ));
    }
    require_non_negative("options.snap_weight", o.snap_weight)?;
    require_non_negative("options.velocity_weight", o.velocity_weight)?;
    if o.snap_weight == 0.0 && o.velocity_weight == 0.0 {
        return Err(InvalidInput::new(
            "options.snap_weight",
            "snap_weight and velocity_weight cannot both be 0",
        ));
    }
    require_non_negative("options.safety_margin_m", o.safety_margin)?;
    match o.time_allocation {
        TimeAllocation::TotalDuration(t) => {
            require_positive("options.total_duration_s", t)?;
        }
        TimeAllocation::Refined { time_weight }
        | TimeAllocation::TimeRegularised { time_weight } => {
            require_positive("options.time_weight", time_weight)?;
        }
        TimeAllocation::Trapezoidal | TimeAllocation::Fastest => {}
    }
    if matches!(
        o.time_allocation,
        TimeAllocation::Fastest | TimeAllocation::TimeRegularised { .. }
    ) && req.durations.is_empty()
        && let Some(i) = req.waypoints.iter().position(|w| w.time.is_some())
    {
        return Err(InvalidInput::new(
            format!("waypoints[{i}].time_s"),
            "a timed waypoint fixes its time; the fastest and time-regularised allocations choose every duration (leave the time out, or use TIME_ALLOCATION_TRAPEZOIDAL)",
        ));
    }
    if o.max_iterations == 0 || o.max_iterations > 1000 {
        return Err(InvalidInput::new(
            "options.max_iterations",
            format!("must be in 1..=1000, got {}", o.max_iterations),
        ));
    }
    for (name, b) in [("start", &req.start), ("goal", &req.goal)] {
        vec3(&format!("{name}.position_m"), &b.position)?;
        for (d, f) in b.derivatives().iter().zip([
            "velocity_m_per_s",
            "acceleration_m_per_s2",
            "jerk_m_per_s3",
        ]) {
            if let Some(v) = d {
                vec3(&format!("{name}.{f}"), v)?;
            }
        }
    }
    let mut last_time = 0.0_f64;
    for (i, w) in req.waypoints.iter().enumerate() {
        vec3(&format!("waypoints[{i}].position_m"), &w.position)?;
        if let Some(t) = w.time {
            let f = format!("waypoints[{i}].time_s");
            require_positive(&f, t)?;
            if t <= last_time {
                return Err(InvalidInput::new(
                    f,
                    format!(
                        "timed waypoints must have increasing times, got {t} after {last_time}"
                    ),
                ));
            }
            last_time = t;
        }
    }
    let mut total = 0.0;
    for (i, &d) in req.durations.iter().enumerate() {
        let f = format!("segment_durations_s[{i}]");
        require_positive(&f, d)?;
        if !(1e-6..=1e6).contains(&d) {
            return Err(InvalidInput::new(
                f,
                format!("must be in [1e-6, 1e6] s, got {d}"),
            ));
        }
        total += d;
    }
    if !req.durations.is_empty() && last_time >= total {
        return Err(InvalidInput::new(
            "waypoints",
            format!(
                "a timed waypoint at {last_time} s is not before the end of the trajectory at {total} s"
            ),
        ));
    }
    if let TimeAllocation::TotalDuration(t) = o.time_allocation
        && req.durations.is_empty()
        && last_time >= t
    {
        return Err(InvalidInput::new(
            "options.total_duration_s",
            format!("must exceed the last waypoint time {last_time} s, got {t}"),
        ));
    }
    let l = &req.limits;
    opt_pos(
        "limits.max_horizontal_speed_m_per_s",
        l.max_horizontal_speed,
    )?;
    opt_pos("limits.max_vertical_speed_m_per_s", l.max_vertical_speed)?;
    opt_pos("limits.max_heading_rate_rad_per_s", l.max_heading_rate)?;
    opt_pos("limits.max_acceleration_m_per_s2", l.max_acceleration)?;
    require_non_negative(
        "limits.heading_rate_min_speed_m_per_s",
        l.heading_rate_min_speed,
    )?;
    for (i, ob) in req.obstacles.iter().enumerate() {
        let p = format!("obstacles[{i}]");
        match &ob.shape {
            Shape::Sphere { center, radius } => {
                vec3(&format!("{p}.sphere.center_m"), center)?;
                require_positive(&format!("{p}.sphere.radius_m"), *radius)?;
            }
            Shape::Cylinder {
                point,
                axis,
                radius,
                length,
            } => {
                vec3(&format!("{p}.cylinder.point_m"), point)?;
                vec3(&format!("{p}.cylinder.axis"), axis)?;
                if (axis.norm() - 1.0).abs() > 1e-9 {
                    return Err(InvalidInput::new(
                        format!("{p}.cylinder.axis"),
                        "must be a unit vector",
                    ));
                }
                require_positive(&format!("{p}.cylinder.radius_m"), *radius)?;
                opt_pos(&format!("{p}.cylinder.length_m"), *length)?;
            }
            Shape::Box { min, max } => {
                vec3(&format!("{p}.box.min_m"), min)?;
                vec3(&format!("{p}.box.max_m"), max)?;
                if (0..3).any(|k| max[k] <= min[k]) {
                    return Err(InvalidInput::new(
                        format!("{p}.box.max_m"),
                        "each component must exceed min_m's",
                    ));
                }
            }
            Shape::Polyhedron { normals, offsets } => {
                let f = format!("{p}.polyhedron.half_spaces");
                if normals.len() < 4 || normals.len() != offsets.len() {
                    return Err(InvalidInput::new(f, "needs at least four half-spaces"));
                }
                if normals.len() > 64 {
                    return Err(InvalidInput::new(f, "at most 64 half-spaces"));
                }
                for (j, (n, o)) in normals.iter().zip(offsets).enumerate() {
                    vec3(&format!("{f}[{j}].normal"), n)?;
                    if (n.norm() - 1.0).abs() > 1e-9 {
                        return Err(InvalidInput::new(
                            format!("{f}[{j}].normal"),
                            "must be a unit vector",
                        ));
                    }
                    if !o.is_finite() || o.abs() > MAX_COORD {
                        return Err(InvalidInput::new(
                            format!("{f}[{j}].offset_m"),
                            "must be finite",
                        ));
                    }
                }
                let verts = polyhedron_vertices(normals, offsets);
                if verts.len() < 4 {
                    return Err(InvalidInput::new(f, "the intersection is empty or flat"));
                }
                if polyhedron_unbounded(normals) {
                    return Err(InvalidInput::new(f, "the intersection is unbounded"));
                }
            }
        }
    }
    Ok(())
}
