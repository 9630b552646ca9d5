//! `fwav plan`: plan a trajectory offline from a PlanTrajectoryRequest.
//!
//! Reads the request in proto3 JSON, prints the PlanTrajectoryResponse in
//! proto3 JSON; `--plot plan.svg` (or `.png`) draws top and side views to
//! scale with obstacles, waypoints, start and goal, and speed and heading
//! rate against time with the limits (see [`super::plot`]).

use std::path::PathBuf;

use nalgebra::Vector3;
use plotters::prelude::*;

use super::{CliError, plot};
use crate::api::{ServerLimits, pb, planning};
use crate::planner::PlanRequest;
use crate::planner::geometry::Body;
use crate::trajectory::Trajectory;

/// Arguments of `fwav plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// PlanTrajectoryRequest in proto3 JSON; `-` reads standard input.
    #[arg(long)]
    pub request: PathBuf,
    /// Draw the plan (top and side views to scale with obstacles, speed and
    /// heading rate with limits) to this file: SVG, or PNG when it ends in
    /// `.png`.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: Args) -> Result<(), CliError> {
    if let Some(path) = &args.plot {
        plot::format_for("--plot", path)?;
    }
    let text = super::read_input(&args.request)?;
    let req: pb::PlanTrajectoryRequest =
        serde_json::from_str(&text).map_err(|source| CliError::Json {
            path: args.request.clone(),
            what: "PlanTrajectoryRequest",
            source,
        })?;
    let t0 = std::time::Instant::now();
    let resp = planning::plan_pb(&req, &ServerLimits::default())
        .map_err(|s| CliError::Other(format!("{}: {}", s.code(), s.message())))?;
    tracing::info!(
        solve_time_s = t0.elapsed().as_secs_f64(),
        status = resp.status().as_str_name(),
        "planned"
    );
    let json = serde_json::to_string_pretty(&resp).map_err(|e| CliError::Other(e.to_string()))?;
    super::write_stdout(&json)?;
    if let Some(path) = &args.plot {
        let core = crate::api::convert::planning::request_from_pb(&req)?;
        let traj = resp
            .trajectory
            .as_ref()
            .map(crate::api::convert::trajectory_from_pb)
            .transpose()?;
        let title = plot::Title {
            command: "fwav plan".into(),
            subject: plot::input_label(&args.request),
            conditions: vec![
                format!("status {}", resp.status().as_str_name()),
                format!(
                    "obstacles: {}, waypoints: {}",
                    core.obstacles.len(),
                    core.waypoints.len()
                ),
            ],
            seed: None,
        };
        plot::write("--plot", path, &title, |area| {
            draw(area, &core, traj.as_ref())
        })?;
    }
    Ok(())
}

/// Outline of the projection of a convex body onto the plane of axes
/// `(i, j)`: intersection of supporting lines in 96 directions, clipped to `clip`.
fn outline(body: &Body, i: usize, j: usize, clip: f64) -> Vec<(f64, f64)> {
    let k = 96;
    let lines: Vec<(f64, f64, f64)> = (0..k)
        .map(|q| {
            let th = std::f64::consts::TAU * q as f64 / k as f64;
            let mut n = Vector3::zeros();
            n[i] = th.cos();
            n[j] = th.sin();
            let h = match body.infinite_axis() {
                Some(a) if a.dot(&n).abs() > 1e-9 => clip,
                _ => body.support(&n).min(clip),
            };
            (th.cos(), th.sin(), h)
        })
        .collect();
    (0..k)
        .filter_map(|q| {
            let (a1, b1, c1) = lines[q];
            let (a2, b2, c2) = lines[(q + 1) % k];
            let det = a1 * b2 - a2 * b1;
            (det.abs() > 1e-12).then(|| ((c1 * b2 - c2 * b1) / det, (a1 * c2 - a2 * c1) / det))
        })
        .collect()
}

/// (time s, position m, velocity m/s, acceleration m/s^2).
type Sample = (f64, Vector3<f64>, Vector3<f64>, Vector3<f64>);

/// Top and side views to scale (obstacles, waypoints, start and end), speed
/// and heading rate against time with the limits.
fn draw(area: &plot::Area<'_>, req: &PlanRequest, traj: Option<&Trajectory>) -> plot::DrawResult {
    let panels = area.split_evenly((2, 2));
    let samples: Vec<Sample> = traj.map_or(Vec::new(), |t| {
        (0..=2000)
            .map(|q| {
                let time = t.duration() * q as f64 / 2000.0;
                let s = t.eval(time);
                (time, s.position, s.velocity, s.acceleration)
            })
            .collect()
    });
    let mut pts: Vec<Vector3<f64>> = samples.iter().map(|s| s.1).collect();
    pts.push(req.start.position);
    pts.push(req.goal.position);
    pts.extend(req.waypoints.iter().map(|w| w.position));
    let bodies: Vec<Body> = req
        .obstacles
        .iter()
        .map(|o| Body::new(o.shape.clone()))
        .collect();
    for (panel, (i, j, title)) in panels.iter().zip([
        (0, 1, "top view (x, y), to scale"),
        (0, 2, "side view (x, z), to scale"),
    ]) {
        let panel = plot::captioned(panel, title)?;
        let names = ["x, m", "y, m", "z, m"];
        let mut chart =
            plot::chart_to_scale(&panel, pts.iter().map(|p| (p[i], p[j])), names[i], names[j])?;
        let (xr, yr) = (chart.x_range(), chart.y_range());
        let lo = Vector3::new(xr.start, yr.start, 0.0).abs().amax();
        let hi = Vector3::new(xr.end, yr.end, 0.0).abs().amax();
        let clip = 10.0 * (lo + hi + 1.0);
        for (n, b) in bodies.iter().enumerate() {
            let poly = plot::clip_polygon(&outline(b, i, j, clip), &xr, &yr);
            if poly.len() < 3 {
                continue;
            }
            let style = plot::OBSTACLE.mix(0.35).filled();
            let s = chart.draw_series(std::iter::once(Polygon::new(poly, style)))?;
            if n == 0 {
                s.label("obstacle")
                    .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], style));
            }
        }
        let path: Vec<(f64, f64)> = samples.iter().map(|s| (s.1[i], s.1[j])).collect();
        plot::line(&mut chart, path.iter().copied(), plot::REFERENCE, "plan")?;
        let marks: Vec<(f64, f64)> = req
            .waypoints
            .iter()
            .map(|w| (w.position[i], w.position[j]))
            .collect();
        if !marks.is_empty() {
            chart
                .draw_series(marks.iter().map(|&p| Circle::new(p, 4, BLACK.filled())))?
                .label("waypoint")
                .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.filled()));
        }
        let (s, g) = (req.start.position, req.goal.position);
        plot::start_end(&mut chart, (s[i], s[j]), (g[i], g[j]), true)?;
        plot::legend(&mut chart)?;
    }
    let tmax = traj.map_or(1.0, Trajectory::duration);
    let thr = req.limits.heading_rate_min_speed;
    let vh: Vec<(f64, f64)> = samples.iter().map(|s| (s.0, s.2.xy().norm())).collect();
    let vv: Vec<(f64, f64)> = samples.iter().map(|s| (s.0, s.2.z.abs())).collect();
    let ymax = vh
        .iter()
        .chain(&vv)
        .map(|p| p.1)
        .chain(req.limits.max_horizontal_speed)
        .chain(req.limits.max_vertical_speed)
        .fold(0.1_f64, f64::max)
        * 1.1;
    let panel = plot::captioned(&panels[2], "speed against time (limits dashed)")?;
    let t = 0.0..tmax;
    let mut chart = plot::chart(&panel, t.clone(), 0.0..ymax, "t, s", "m/s")?;
    plot::line(&mut chart, vh, plot::REFERENCE, "horizontal")?;
    plot::line(&mut chart, vv, plot::SECOND, "vertical |v_z|")?;
    if let Some(l) = req.limits.max_horizontal_speed {
        plot::limit(&mut chart, &t, l, "horizontal limit")?;
    }
    if let Some(l) = req.limits.max_vertical_speed {
        plot::limit(&mut chart, &t, l, "vertical limit")?;
    }
    plot::legend(&mut chart)?;
    let psi: Vec<(f64, f64)> = samples
        .iter()
        .filter_map(|s| {
            let h2 = s.2.xy().norm_squared();
            (h2 > thr * thr).then(|| (s.0, (s.2.x * s.3.y - s.2.y * s.3.x) / h2))
        })
        .collect();
    let pmax = psi
        .iter()
        .map(|p| p.1.abs())
        .chain(req.limits.max_heading_rate)
        .fold(0.1_f64, f64::max)
        * 1.1;
    let panel = plot::captioned(
        &panels[3],
        &format!("heading rate where horizontal speed > {thr} m/s"),
    )?;
    let mut chart = plot::chart(&panel, t.clone(), -pmax..pmax, "t, s", "rad/s")?;
    chart
        .draw_series(
            psi.iter()
                .map(|&p| Circle::new(p, 1, plot::REFERENCE.filled())),
        )?
        .label("heading rate")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, plot::REFERENCE.filled()));
    if let Some(l) = req.limits.max_heading_rate {
        plot::limit(&mut chart, &t, l, "limit")?;
        plot::limit(&mut chart, &t, -l, "")?;
    }
    plot::legend(&mut chart)?;
    Ok(())
}
