//! `fwav plan`: plan a trajectory offline from a PlanTrajectoryRequest.
//!
//! Reads the request in proto3 JSON, prints the PlanTrajectoryResponse in
//! proto3 JSON; `--plot plan.svg` draws top and side views with obstacles
//! and waypoints, and speed and heading rate against time with the limits.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use plotters::prelude::*;

use super::CliError;
use crate::api::{ServerLimits, pb, planning};
use crate::planner::geometry::Body;
use crate::planner::{PlanRequest, Shape};
use crate::trajectory::Trajectory;

/// Arguments of `fwav plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// PlanTrajectoryRequest in proto3 JSON; `-` reads standard input.
    #[arg(long)]
    pub request: PathBuf,
    /// Draw the plan to this SVG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: Args) -> Result<(), CliError> {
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
        draw(path, &core, traj.as_ref())
            .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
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

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw(path: &Path, req: &PlanRequest, traj: Option<&Trajectory>) -> DrawResult {
    let root = SVGBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2, 2));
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
    let mut lo = pts[0];
    let mut hi = pts[0];
    for p in &pts {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let pad = 0.15 * (hi - lo).amax().max(0.5);
    lo -= Vector3::repeat(pad);
    hi += Vector3::repeat(pad);
    let clip = 1e3 * (hi - lo).amax().max(1.0) + lo.amax().abs() + hi.amax().abs();
    let bodies: Vec<Body> = req
        .obstacles
        .iter()
        .map(|o| Body::new(o.shape.clone()))
        .collect();
    for (panel, (i, j, title)) in panels
        .iter()
        .zip([(0, 1, "top view (x, y)"), (0, 2, "side view (x, z)")])
    {
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(lo[i]..hi[i], lo[j]..hi[j])?;
        chart
            .configure_mesh()
            .x_desc(["x, m", "y, m", "z, m"][i])
            .y_desc(["x, m", "y, m", "z, m"][j])
            .draw()?;
        for (b, o) in bodies.iter().zip(&req.obstacles) {
            let poly = outline(b, i, j, clip);
            let _: &Shape = &o.shape;
            chart.draw_series(std::iter::once(Polygon::new(
                poly,
                RGBColor(220, 80, 80).mix(0.3),
            )))?;
        }
        chart.draw_series(LineSeries::new(
            samples.iter().map(|s| (s.1[i], s.1[j])),
            BLUE.stroke_width(2),
        ))?;
        let marks: Vec<(f64, f64)> = std::iter::once(req.start.position)
            .chain(req.waypoints.iter().map(|w| w.position))
            .chain(std::iter::once(req.goal.position))
            .map(|p| (p[i], p[j]))
            .collect();
        chart.draw_series(marks.iter().map(|&p| Circle::new(p, 4, BLACK.filled())))?;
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
    let mut chart = ChartBuilder::on(&panels[2])
        .caption(
            "speed (horizontal blue, vertical green; limits dashed)",
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..tmax, 0.0..ymax)?;
    chart.configure_mesh().x_desc("t, s").y_desc("m/s").draw()?;
    chart.draw_series(LineSeries::new(vh, BLUE.stroke_width(2)))?;
    chart.draw_series(LineSeries::new(vv, GREEN.stroke_width(2)))?;
    for (lim, c) in [
        (req.limits.max_horizontal_speed, BLUE),
        (req.limits.max_vertical_speed, GREEN),
    ] {
        if let Some(l) = lim {
            chart.draw_series(DashedLineSeries::new(
                vec![(0.0, l), (tmax, l)],
                6,
                4,
                c.stroke_width(1),
            ))?;
        }
    }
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
    let mut chart = ChartBuilder::on(&panels[3])
        .caption(
            "heading rate (where horizontal speed > threshold)",
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..tmax, -pmax..pmax)?;
    chart
        .configure_mesh()
        .x_desc("t, s")
        .y_desc("rad/s")
        .draw()?;
    chart.draw_series(psi.iter().map(|&p| Circle::new(p, 1, RED.filled())))?;
    if let Some(l) = req.limits.max_heading_rate {
        for v in [l, -l] {
            chart.draw_series(DashedLineSeries::new(
                vec![(0.0, v), (tmax, v)],
                6,
                4,
                BLACK.stroke_width(1),
            ))?;
        }
    }
    root.present()?;
    Ok(())
}
