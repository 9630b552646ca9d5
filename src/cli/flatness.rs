//! `fwav flatness`: sample the differential-flatness map along a trajectory.
//!
//! Prints the per-sample states and inputs (proto3 JSON
//! `EvaluateFlatnessResponse`, or CSV with the feasibility summary on
//! stderr) and optionally plots the inputs against their limits (SVG or
//! PNG, see [`super::plot`]).

use std::path::{Path, PathBuf};

use super::{CliError, plot};
use crate::api::convert::flatness::response_to_pb;
use crate::flatness::{self, FlatnessEvaluation, FlatnessOptions, Sampling};
use crate::vehicle::VehicleParams;

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// proto3 JSON `EvaluateFlatnessResponse`.
    Json,
    /// One CSV row per sample (more columns than the wire message).
    Csv,
    /// Only the feasibility summary, as JSON.
    Summary,
}

/// Arguments of `fwav flatness`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Trajectory in proto3 JSON (`{"segments": [...]}`, or a
    /// PlanTrajectoryResponse as `fwav plan` prints it); `-` reads standard
    /// input.
    #[arg(long)]
    pub trajectory: PathBuf,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    pub format: Format,
    /// Draw the inputs against their limits to this file: SVG, or PNG when
    /// it ends in `.png`.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Vehicle parameters (TOML in the format of `config/vehicle.toml`);
    /// default: the built-in defaults.
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Heading where the horizontal speed is below the hold threshold
    /// before any defined heading, rad.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub initial_heading: f64,
    /// Horizontal speed below which the heading is held, m/s.
    #[arg(long, default_value_t = flatness::DEFAULT_HEADING_HOLD_SPEED_MPS)]
    pub hold_speed: f64,
    /// First sample time, s (default 0).
    #[arg(long)]
    pub start: Option<f64>,
    /// Last sample time, s (default: the trajectory's end).
    #[arg(long)]
    pub end: Option<f64>,
}

fn read_vehicle(path: &Path) -> Result<VehicleParams, CliError> {
    VehicleParams::from_toml_file(path)
        .map_err(|e| CliError::Other(format!("{}: {e}", path.display())))
}

/// Runs the command.
pub fn run(args: Args) -> Result<(), CliError> {
    if let Some(path) = &args.plot {
        plot::format_for("--plot", path)?;
    }
    let traj = super::read_trajectory(&args.trajectory)?;
    let vehicle = match &args.vehicle {
        Some(p) => read_vehicle(p)?,
        None => VehicleParams::default(),
    };
    let sampling = Sampling {
        rate_hz: args.rate,
        start_s: args.start,
        end_s: args.end,
    };
    let opts = FlatnessOptions {
        initial_heading_rad: args.initial_heading,
        heading_hold_speed_m_per_s: args.hold_speed,
    };
    let (start, end) = sampling.resolve(traj.duration())?;
    let count = sampling.count(start, end);
    const CLI_MAX_SAMPLES: u64 = 50_000_000;
    if count > CLI_MAX_SAMPLES {
        return Err(CliError::Other(format!(
            "--rate {} gives {count} samples (at most {CLI_MAX_SAMPLES})",
            args.rate
        )));
    }
    let eval = flatness::evaluate(&traj, &sampling, &vehicle, &opts)?;
    if let Some(path) = &args.plot {
        let title = plot::Title {
            command: "fwav flatness".into(),
            subject: plot::input_label(&args.trajectory),
            conditions: vec![
                match &args.vehicle {
                    Some(v) => format!("vehicle {}", plot::input_label(v)),
                    None => "default vehicle".into(),
                },
                format!("{} Hz", args.rate),
                if eval.feasibility.feasible {
                    "feasible".into()
                } else {
                    format!(
                        "INFEASIBLE ({} intervals)",
                        eval.feasibility.intervals.len()
                    )
                },
            ],
            seed: None,
        };
        plot(&eval, &vehicle, path, &title)?;
    }
    match args.format {
        Format::Json => super::print_json(&response_to_pb(&eval)),
        Format::Summary => super::print_json(&crate::api::convert::flatness::summary_to_pb(&eval)),
        Format::Csv => {
            write_csv(&eval, std::io::stdout().lock())?;
            let summary =
                serde_json::to_string_pretty(&crate::api::convert::flatness::summary_to_pb(&eval))
                    .map_err(|e| CliError::Other(format!("cannot encode JSON: {e}")))?;
            eprintln!("{summary}");
            Ok(())
        }
    }
}

/// CSV column names, in order.
pub const CSV_HEADER: &[&str] = &[
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "vx_m_per_s",
    "vy_m_per_s",
    "vz_m_per_s",
    "vertical_vx_m_per_s",
    "vertical_vy_m_per_s",
    "vertical_vz_m_per_s",
    "vertical_ax_m_per_s2",
    "vertical_ay_m_per_s2",
    "vertical_az_m_per_s2",
    "psi_rad",
    "psi_dot_rad_per_s",
    "psi_ddot_rad_per_s2",
    "heading_held",
    "gamma_x",
    "gamma_y",
    "gamma_z",
    "qw",
    "qx",
    "qy",
    "qz",
    "wx_rad_per_s",
    "wy_rad_per_s",
    "wz_rad_per_s",
    "wdx_rad_per_s2",
    "wdy_rad_per_s2",
    "wdz_rad_per_s2",
    "thrust_n",
    "flap_hz",
    "flap_cmd_hz",
    "rudder_rad",
    "elevator_rad",
    "yaw_torque_residual_nm",
    "non_positive_thrust",
];

/// Writes one CSV row per sample (columns [`CSV_HEADER`]).
pub fn write_csv<W: std::io::Write>(e: &FlatnessEvaluation, w: W) -> Result<(), CliError> {
    let err = |e: csv::Error| match e.into_kind() {
        csv::ErrorKind::Io(io) => super::stdout_error(io),
        other => CliError::Other(format!("cannot write CSV: {other:?}")),
    };
    let mut wr = csv::Writer::from_writer(w);
    wr.write_record(CSV_HEADER).map_err(err)?;
    for s in &e.samples {
        let q = s.attitude.quaternion();
        let nums = [
            s.flat.time,
            s.flat.position.x,
            s.flat.position.y,
            s.flat.position.z,
            s.flat.velocity.x,
            s.flat.velocity.y,
            s.flat.velocity.z,
            s.vertical_velocity.x,
            s.vertical_velocity.y,
            s.vertical_velocity.z,
            s.vertical_acceleration.x,
            s.vertical_acceleration.y,
            s.vertical_acceleration.z,
            s.heading_rad,
            s.heading_rate_rad_per_s,
            s.heading_acceleration_rad_per_s2,
            f64::from(u8::from(s.heading_held)),
            s.reduced_attitude.x,
            s.reduced_attitude.y,
            s.reduced_attitude.z,
            q.w,
            q.i,
            q.j,
            q.k,
            s.angular_velocity.x,
            s.angular_velocity.y,
            s.angular_velocity.z,
            s.angular_acceleration.x,
            s.angular_acceleration.y,
            s.angular_acceleration.z,
            s.thrust_n,
            s.flap_frequency_hz,
            s.flap_command_hz,
            s.rudder_rad,
            s.elevator_rad,
            s.yaw_torque_residual_nm,
            f64::from(u8::from(s.non_positive_thrust)),
        ];
        wr.write_record(nums.iter().map(|x| x.to_string()))
            .map_err(err)?;
    }
    wr.flush()
        .map_err(|e| CliError::Other(format!("cannot write CSV: {e}")))?;
    Ok(())
}

/// Draws flapping frequency, rudder, elevator and heading rate against
/// time, with the actuator limits as dashed lines, to `path` (SVG, or PNG
/// when it ends in `.png`); `title` heads the figure.
pub fn plot(
    e: &FlatnessEvaluation,
    p: &VehicleParams,
    path: &Path,
    title: &plot::Title,
) -> Result<(), CliError> {
    if e.samples.is_empty() {
        return Err(CliError::Other("nothing to plot".into()));
    }
    plot::write("--plot", path, title, |area| draw(area, e, p))
}

fn draw(area: &plot::Area<'_>, e: &FlatnessEvaluation, p: &VehicleParams) -> plot::DrawResult {
    let t0 = e.samples[0].flat.time;
    let t1 = e
        .samples
        .last()
        .map(|s| s.flat.time)
        .unwrap_or(t0)
        .max(t0 + 1e-9);
    let panels = area.split_evenly((2, 2));
    type Getter = fn(&flatness::FlatnessSample) -> f64;
    type Row = (&'static str, &'static str, Getter, Option<(f64, f64)>);
    let rows: [Row; 4] = [
        (
            "flapping frequency (Hz)",
            "Hz",
            |s| s.flap_frequency_hz,
            Some((p.flap_frequency_min_hz, p.flap_frequency_max_hz)),
        ),
        (
            "rudder (rad)",
            "rad",
            |s| s.rudder_rad,
            Some((-p.rudder_max_rad, p.rudder_max_rad)),
        ),
        (
            "elevator (rad)",
            "rad",
            |s| s.elevator_rad,
            Some((-p.elevator_max_rad, p.elevator_max_rad)),
        ),
        (
            "heading rate (rad/s)",
            "rad/s",
            |s| s.heading_rate_rad_per_s,
            None,
        ),
    ];
    for (area, (name, unit, get, limits)) in panels.iter().zip(rows) {
        let vals: Vec<(f64, f64)> = e.samples.iter().map(|s| (s.flat.time, get(s))).collect();
        let y = plot::padded(plot::bounds(
            vals.iter()
                .map(|v| v.1)
                .chain(limits.into_iter().flat_map(|(l, h)| [l, h])),
            // a constant input gets a readable axis around its value
            0.1,
        ));
        let caption = match limits {
            Some(_) => format!("{name} against its limits (dashed)"),
            None => name.to_string(),
        };
        let area = plot::captioned(area, &caption)?;
        let t = t0..t1;
        let mut chart = plot::chart(&area, t.clone(), y, "t, s", unit)?;
        plot::line(&mut chart, vals, plot::REFERENCE, name)?;
        if let Some((l, h)) = limits {
            plot::limit(&mut chart, &t, h, "limit")?;
            plot::limit(&mut chart, &t, l, "")?;
        }
        plot::legend(&mut chart)?;
    }
    Ok(())
}
