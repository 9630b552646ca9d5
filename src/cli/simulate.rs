//! `fwav simulate`: closed-loop simulation along a trajectory (in process,
//! the same code as the SimulateFlight RPC). Prints the
//! `SimulateFlightResponse` report as proto3 JSON; `--plot` draws the
//! reference against the flown path (top view, altitude) and the errors over
//! time, with the evaluated (tracking) window shaded, to an SVG or PNG file
//! (see [`super::plot`]).

use std::path::PathBuf;

use super::{CliError, plot};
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
    /// Draw reference against flown path (top view to scale, altitude) and
    /// the error over time, the evaluated window shaded, to this file: SVG,
    /// or PNG when it ends in `.png`.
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
    /// Time simulated after the trajectory ends (holding), s.
    #[arg(long, default_value_t = 1.0)]
    pub hold: f64,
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
        hold_duration_s: Some(args.hold),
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
    if let Some(path) = &args.plot {
        plot::format_for("--plot", path)?;
    }
    let req = request(&args)?;
    let ctx = ServiceContext::default();
    let cfg = simulation::flight_from_pb(&req, &ctx)?;
    let report = closed_loop(&cfg)?;
    if let Some(path) = &args.plot {
        let mut conditions = vec![
            plot::disturbance_label(&cfg.disturbances),
            format!("gains {}", args.gains),
        ];
        if let Some(why) = &report.diverged {
            conditions.push(format!("DIVERGED: {why}"));
        }
        let title = plot::Title {
            command: "fwav simulate".into(),
            subject: plot::input_label(&args.trajectory),
            conditions,
            seed: Some(args.seed),
        };
        plot::write("--plot", path, &title, |area| draw(area, &report))?;
    }
    let mut resp = crate::api::convert::simulation::response_to_pb(&report);
    if args.trace_rate <= 0.0 {
        resp.trace.clear();
    }
    super::print_json(&resp)
}

/// Reference against flown path (top view to scale, altitude over time)
/// and the position error over time, with the evaluated (tracking) window
/// shaded on the time axes.
fn draw(area: &plot::Area<'_>, r: &FlightReport) -> plot::DrawResult {
    let tr = &r.trace;
    if tr.is_empty() {
        return Err("no trace samples".into());
    }
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 3 / 5);
    let (left, right) = top.split_horizontally(area.dim_in_pixel().0 / 2);
    let window = r.tracked_window_s;
    let reference: Vec<(f64, f64)> = tr.iter().map(|s| (s.reference.x, s.reference.y)).collect();
    let flown: Vec<(f64, f64)> = tr.iter().map(|s| (s.position.x, s.position.y)).collect();

    plot::top_view_flown(&left, &reference, "reference", &flown, "flown")?;

    let t = plot::padded(plot::bounds(tr.iter().map(|s| s.time_s), 1e-3));
    let right = plot::captioned(&right, "altitude over time")?;
    let z = plot::padded(plot::bounds(
        tr.iter().flat_map(|s| [s.position.z, s.reference.z]),
        0.05,
    ));
    let mut c = plot::chart(&right, t.clone(), z, "time, s", "z, m")?;
    plot::shade_window(&mut c, window)?;
    plot::line(
        &mut c,
        tr.iter().map(|s| (s.time_s, s.reference.z)),
        plot::REFERENCE,
        "reference",
    )?;
    plot::line(
        &mut c,
        tr.iter().map(|s| (s.time_s, s.position.z)),
        plot::FLOWN,
        "flown",
    )?;
    plot::legend(&mut c)?;

    let bottom = plot::captioned(
        &bottom,
        &format!(
            "position error over time; over the evaluated window: RMS {:.3} m, max {:.3} m \
             ({} samples)",
            r.stats.position.rms, r.stats.position.max, r.stats.sample_count
        ),
    )?;
    let norm: Vec<(f64, f64)> = tr
        .iter()
        .map(|s| (s.time_s, (s.reference - s.position).norm()))
        .collect();
    let alt: Vec<(f64, f64)> = tr
        .iter()
        .map(|s| (s.time_s, s.reference.z - s.position.z))
        .collect();
    let e = plot::padded(plot::bounds(
        norm.iter().chain(&alt).map(|p| p.1).chain([0.0]),
        1e-3,
    ));
    let mut c = plot::chart(&bottom, t, e, "time, s", "error, m")?;
    plot::shade_window(&mut c, window)?;
    plot::line(&mut c, norm, plot::ERROR, "||p_d - p||")?;
    plot::line(&mut c, alt, plot::SECOND, "z_d - z")?;
    plot::legend(&mut c)?;
    Ok(())
}
