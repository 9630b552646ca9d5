//! `fwav simulate`: closed-loop simulation along a trajectory (in process,
//! the same code as the SimulateFlight RPC). Prints the
//! `SimulateFlightResponse` report as proto3 JSON; `--plot` draws the
//! reference against the flown path (top view, altitude) and the errors over
//! time to an SVG file.

use std::path::PathBuf;

use plotters::prelude::*;

use super::CliError;
use crate::api::{ServiceContext, pb, simulation};
use crate::control::flight::{FlightReport, closed_loop};

/// Arguments of `fwav simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Trajectory in proto3 JSON (`{"segments": [...]}`, or a
    /// PlanTrajectoryResponse as `fwav plan` prints it); `-` reads standard
    /// input.
    #[arg(long)]
    pub trajectory: PathBuf,
    /// Draw reference against flown path to this SVG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Gain preset: paper or flown.
    #[arg(long, default_value = "paper")]
    pub gains: String,
    /// Gust amplitude (std per axis), m/s.
    #[arg(long, default_value_t = 0.0)]
    pub gust: f64,
    /// Relative parameter mismatch of the simulated vehicle, in [0, 0.9].
    #[arg(long, default_value_t = 0.0)]
    pub mismatch: f64,
    /// Motion-capture position noise (std), m.
    #[arg(long, default_value_t = 0.0)]
    pub position_noise: f64,
    /// Motion-capture attitude noise (std), deg.
    #[arg(long, default_value_t = 0.0)]
    pub attitude_noise_deg: f64,
    /// Sensing latency, s.
    #[arg(long, default_value_t = 0.0)]
    pub latency: f64,
    /// A perturbed flight: 20 % model mismatch, 0.5 m/s gusts, 2 mm and
    /// 0.5 deg motion-capture noise, 20 ms latency; overrides the individual
    /// options.
    #[arg(long)]
    pub perturbed: bool,
    /// Controller rate, Hz.
    #[arg(long, default_value_t = 50.0)]
    pub control_hz: f64,
    /// Stabilisation before tracking, s.
    #[arg(long, default_value_t = 3.0)]
    pub stabilise: f64,
    /// Initial velocity "vx,vy,vz", m/s.
    #[arg(long)]
    pub initial_velocity: Option<String>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Include the trace (at this rate, Hz) in the printed JSON.
    #[arg(long, default_value_t = 0.0)]
    pub trace_rate: f64,
}

fn parse_vec(s: &str) -> Result<pb::Vector3, CliError> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| CliError::Other(format!("--initial-velocity: {e}")))?;
    if v.len() != 3 {
        return Err(CliError::Other(
            "--initial-velocity needs three comma-separated numbers".into(),
        ));
    }
    Ok(pb::Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    })
}

/// The request the arguments describe.
pub fn request(args: &Args) -> Result<pb::SimulateFlightRequest, CliError> {
    let traj = super::read_pb_trajectory(&args.trajectory)?;
    let preset = match args.gains.as_str() {
        "paper" => pb::GainPreset::Paper,
        "flown" => pb::GainPreset::Flown,
        other => {
            return Err(CliError::Other(format!(
                "--gains must be paper or flown, got {other}"
            )));
        }
    };
    let mut d = pb::Disturbances {
        gust_amplitude_m_per_s: args.gust,
        parameter_mismatch: args.mismatch,
        position_noise_m: args.position_noise,
        attitude_noise_rad: args.attitude_noise_deg.to_radians(),
        latency_s: args.latency,
        ..Default::default()
    };
    if args.perturbed {
        d = pb::Disturbances {
            gust_amplitude_m_per_s: 0.5,
            parameter_mismatch: 0.2,
            position_noise_m: 0.002,
            attitude_noise_rad: 0.5_f64.to_radians(),
            latency_s: 0.02,
            ..Default::default()
        };
    }
    let trace_rate = if args.plot.is_some() {
        args.trace_rate.max(50.0)
    } else {
        args.trace_rate
    };
    Ok(pb::SimulateFlightRequest {
        trajectory: Some(traj),
        gains: Some(pb::ControllerGains {
            preset: preset as i32,
            ..Default::default()
        }),
        disturbances: Some(d),
        rates: Some(pb::SimulationRates {
            control_hz: Some(args.control_hz),
            ..Default::default()
        }),
        seed: args.seed,
        stabilise_duration_s: Some(args.stabilise),
        initial_velocity_m_per_s: args
            .initial_velocity
            .as_deref()
            .map(parse_vec)
            .transpose()?,
        trace_rate_hz: trace_rate,
        ..Default::default()
    })
}

/// Runs the command.
pub fn run(args: Args) -> Result<(), CliError> {
    let req = request(&args)?;
    let ctx = ServiceContext::default();
    let cfg = simulation::flight_from_pb(&req, &ctx)?;
    let report = closed_loop(&cfg)?;
    if let Some(path) = &args.plot {
        plot(path, &report).map_err(|e| CliError::Other(format!("{}: {e}", path.display())))?;
    }
    let mut resp = crate::api::convert::simulation::response_to_pb(&report);
    if args.trace_rate <= 0.0 {
        resp.trace.clear();
    }
    super::print_json(&resp)
}

type PlotResult = Result<(), Box<dyn std::error::Error>>;

/// Reference vs flown path (top view and altitude) and the error norm over time.
fn plot(path: &std::path::Path, r: &FlightReport) -> PlotResult {
    let tr = &r.trace;
    if tr.is_empty() {
        return Err("no trace samples".into());
    }
    let root = SVGBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(520);
    let (left, right) = top.split_horizontally(600);
    let bounds = |f: &dyn Fn(&crate::control::flight::TraceSample) -> (f64, f64)| {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for s in tr {
            let (a, b) = f(s);
            lo = lo.min(a.min(b));
            hi = hi.max(a.max(b));
        }
        let pad = ((hi - lo) * 0.05).max(0.05);
        (lo - pad, hi + pad)
    };
    let (x0, x1) = bounds(&|s| (s.position.x, s.reference.x));
    let (y0, y1) = bounds(&|s| (s.position.y, s.reference.y));
    let mut c = ChartBuilder::on(&left)
        .caption("top view (x, y), m", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    c.configure_mesh().draw()?;
    c.draw_series(LineSeries::new(
        tr.iter().map(|s| (s.reference.x, s.reference.y)),
        &BLUE,
    ))?
    .label("reference")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    c.draw_series(LineSeries::new(
        tr.iter().map(|s| (s.position.x, s.position.y)),
        &RED,
    ))?
    .label("flown")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    c.configure_series_labels().border_style(BLACK).draw()?;
    let t_end = tr.last().map(|s| s.time_s).unwrap_or(1.0).max(1e-3);
    let (z0, z1) = bounds(&|s| (s.position.z, s.reference.z));
    let mut c = ChartBuilder::on(&right)
        .caption("altitude z, m, over time, s", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..t_end, z0..z1)?;
    c.configure_mesh().draw()?;
    c.draw_series(LineSeries::new(
        tr.iter().map(|s| (s.time_s, s.reference.z)),
        &BLUE,
    ))?;
    c.draw_series(LineSeries::new(
        tr.iter().map(|s| (s.time_s, s.position.z)),
        &RED,
    ))?;
    let emax = tr
        .iter()
        .map(|s| (s.reference - s.position).norm())
        .fold(0.0, f64::max)
        .max(1e-3);
    let mut c = ChartBuilder::on(&bottom)
        .caption(
            format!(
                "3-D position error ||p_d - p||, m (tracking RMS {:.3}, MAX {:.3})",
                r.stats.position.rms, r.stats.position.max
            ),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t_end, 0.0..emax * 1.05)?;
    c.configure_mesh().x_desc("time, s").draw()?;
    c.draw_series(LineSeries::new(
        tr.iter()
            .map(|s| (s.time_s, (s.reference - s.position).norm())),
        &BLACK,
    ))?;
    root.present()?;
    Ok(())
}
