//! `fwav evaluate`: tracking errors of a recorded flight (the paper's Table).
//!
//! Reads a trajectory (proto3 JSON, `{"segments": [...]}`) and a flight log
//! CSV in the layout of `shared/data/flights/`, and prints the
//! `EvaluateTrackingResponse` (a `TrackingReport`) as proto3 JSON. The rules
//! are those of the `EvaluateTracking` RPC (see `crate::metrics`):
//!
//! - Window: from the first sample with `t > --from` to the first sample with
//!   `t > --to`, both included; repeated time stamps are kept unless
//!   `--drop-duplicate-times`.
//! - Reference time: `t - --from` (the instant tracking started), or `t -` the
//!   first window sample's time without `--from`.
//! - Origin: `first-sample` puts the trajectory's start point at the first
//!   window sample's position (as the paper's analysis and the flight code);
//!   `absolute` uses the trajectory as given; `fixed` translates it by
//!   `--origin-m x,y,z`.
//!
//! `--plot PATH` draws the flight against the placed reference (top view to
//! scale, altitude over time) and the errors over the window, shaded on the
//! time axes (SVG, or PNG for `.png`; see [`super::plot`]).
//!
//! Example (the paper's Lines row for one flight):
//! `fwav evaluate --trajectory line-0p4mps.json --log flight.csv --from 3 --to 7 --origin first-sample --plot eval.svg`.

use std::path::PathBuf;

use super::{CliError, plot};
use crate::api::{convert, evaluation, pb};
use crate::metrics::{self, Placement, RecordedSample, flight_log};
use crate::trajectory::Trajectory;

/// Where the reference is placed (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OriginArg {
    /// Trajectory start at the first window sample's position.
    FirstSample,
    /// Trajectory in absolute coordinates.
    Absolute,
    /// Trajectory translated by --origin-m.
    Fixed,
}

/// Arguments of `fwav evaluate`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Window: from the first sample with t > FROM to the first sample with t > TO, \
both included; repeated time stamps kept (unless --drop-duplicate-times). Reference time is \
t - FROM (t - first window sample without --from). Origin first-sample: the trajectory's start \
point is put at the first window sample's position, as the paper's analysis did."
)]
pub struct Args {
    /// Reference trajectory in proto3 JSON: a Trajectory or a
    /// PlanTrajectoryResponse (`fwav plan` output); `-` reads standard input.
    #[arg(long)]
    pub trajectory: PathBuf,
    /// Flight log CSV (layout of shared/data/flights).
    #[arg(long = "log", id = "flight_log", value_name = "CSV")]
    pub log: PathBuf,
    /// Window start: the first sample with t > FROM (s) is the first one
    /// used; also reference time zero. Default: the first sample.
    #[arg(long)]
    pub from: Option<f64>,
    /// Window end: the first sample with t > TO (s) is the last one used.
    /// Default: the last sample.
    #[arg(long)]
    pub to: Option<f64>,
    /// Origin placement.
    #[arg(long, value_enum, default_value = "first-sample")]
    pub origin: OriginArg,
    /// Offset for --origin fixed, m, as `x,y,z`.
    #[arg(long, value_delimiter = ',', num_args = 1..=3, allow_negative_numbers = true)]
    pub origin_m: Option<Vec<f64>>,
    /// Drop samples whose time repeats the previous one.
    #[arg(long)]
    pub drop_duplicate_times: bool,
    /// Draw flown against reference (top view to scale, altitude) and the
    /// errors over time, the evaluated window shaded, to this file: SVG, or
    /// PNG when it ends in `.png`.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// The request the command sends to the evaluation core.
pub fn request(args: &Args) -> Result<pb::EvaluateTrackingRequest, CliError> {
    let trajectory = super::read_trajectory(&args.trajectory)?;
    let rows = flight_log::load_csv(&args.log).map_err(|e| CliError::Other(e.to_string()))?;
    let origin_m = match (&args.origin, &args.origin_m) {
        (OriginArg::Fixed, None) => {
            return Err(CliError::Other(
                "--origin fixed needs --origin-m x,y,z".into(),
            ));
        }
        (_, Some(v)) => match v[..] {
            [x, y, z] => Some(pb::Vector3 { x, y, z }),
            _ => {
                return Err(CliError::Other(format!(
                    "--origin-m needs three numbers x,y,z (or x y z), got {}",
                    v.len()
                )));
            }
        },
        (_, None) => None,
    };
    Ok(pb::EvaluateTrackingRequest {
        trajectory: Some(convert::trajectory_to_pb(&trajectory)),
        samples: rows
            .iter()
            .map(|r| pb::RecordedSample {
                time_s: r.t_s,
                position_m: Some(convert::vec3_to_pb(&r.position())),
            })
            .collect(),
        start_s: args.from,
        end_s: args.to,
        origin_policy: match args.origin {
            OriginArg::FirstSample => pb::OriginPolicy::CurrentPosition,
            OriginArg::Absolute => pb::OriginPolicy::Absolute,
            OriginArg::Fixed => pb::OriginPolicy::Fixed,
        } as i32,
        origin_m,
        drop_duplicate_times: args.drop_duplicate_times,
    })
}

/// Runs the command: prints the `EvaluateTrackingResponse` as JSON (and
/// draws the plot with `--plot`).
pub fn run(args: Args) -> Result<(), CliError> {
    if let Some(path) = &args.plot {
        plot::format_for("--plot", path)?;
    }
    let req = request(&args)?;
    let api = evaluation::EvaluationApi::new(Default::default());
    let answer = api
        .evaluate(&req)
        .map_err(|s| CliError::Other(format!("invalid input: {}", s.message())))?;
    if let Some(path) = &args.plot {
        let trajectory = convert::required_trajectory("trajectory", req.trajectory.as_ref())?;
        let samples = convert::evaluation::samples_from_pb(&req.samples)?;
        let options = convert::evaluation::options_from_pb(&req)?;
        let placed = metrics::placement(&trajectory, &samples, &options)?;
        let report = answer.report.unwrap_or_default();
        let window = format!(
            "window {}..{} s",
            args.from.map_or("first sample".into(), |t| t.to_string()),
            args.to.map_or("last sample".into(), |t| t.to_string())
        );
        let origin = match args.origin {
            OriginArg::FirstSample => "origin first-sample",
            OriginArg::Absolute => "origin absolute",
            OriginArg::Fixed => "origin fixed",
        };
        let title = plot::Title {
            command: "fwav evaluate".into(),
            subject: format!(
                "{} vs {}",
                plot::input_label(&args.trajectory),
                plot::input_label(&args.log)
            ),
            conditions: vec!["recorded flight".into(), window, origin.into()],
            seed: None,
        };
        plot::write("--plot", path, &title, |area| {
            draw(area, &trajectory, &samples, &placed, &report)
        })?;
    }
    super::print_json(&answer)
}

/// At most this many samples of a log are drawn per curve (evenly thinned).
const MAX_DRAWN: usize = 5000;

/// Flown against reference (top view to scale, altitude over time) and the
/// errors over the evaluated window, shaded on the time axes.
fn draw(
    area: &plot::Area<'_>,
    trajectory: &Trajectory,
    samples: &[RecordedSample],
    placed: &Placement,
    report: &pb::TrackingReport,
) -> plot::DrawResult {
    let thin = |s: &[RecordedSample]| -> Vec<RecordedSample> {
        let step = s.len().div_ceil(MAX_DRAWN).max(1);
        let mut v: Vec<RecordedSample> = s.iter().step_by(step).copied().collect();
        if let Some(&b) = s.last()
            && v.last() != Some(&b)
        {
            v.push(b);
        }
        v
    };
    let all = thin(samples);
    let inside = thin(&samples[placed.first..=placed.last]);
    let window = Some((samples[placed.first].time_s, samples[placed.last].time_s));
    let desired = |t: f64| placed.desired(trajectory, t);
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 3 / 5);
    let (left, right) = top.split_horizontally(area.dim_in_pixel().0 / 2);

    let flown: Vec<(f64, f64)> = all.iter().map(|s| (s.position.x, s.position.y)).collect();
    let reference: Vec<(f64, f64)> = inside
        .iter()
        .map(|s| {
            let d = desired(s.time_s);
            (d.x, d.y)
        })
        .collect();
    plot::top_view_flown(
        &left,
        &reference,
        "reference (window)",
        &flown,
        "flown (whole log)",
    )?;

    let t = plot::padded(plot::bounds(all.iter().map(|s| s.time_s), 1e-3));
    let zr: Vec<(f64, f64)> = inside
        .iter()
        .map(|s| (s.time_s, desired(s.time_s).z))
        .collect();
    let zf: Vec<(f64, f64)> = all.iter().map(|s| (s.time_s, s.position.z)).collect();
    let z = plot::padded(plot::bounds(zr.iter().chain(&zf).map(|p| p.1), 0.05));
    let right = plot::captioned(&right, "altitude over time")?;
    let mut c = plot::chart(&right, t.clone(), z, "time, s", "z, m")?;
    plot::shade_window(&mut c, window)?;
    plot::line(&mut c, zr, plot::REFERENCE, "reference")?;
    plot::line(&mut c, zf, plot::FLOWN, "flown")?;
    plot::legend(&mut c)?;

    let rms_max =
        |e: &Option<pb::ErrorStats>| e.as_ref().map_or((0.0, 0.0), |e| (e.rms_m, e.max_m));
    let (prms, pmax) = rms_max(&report.position);
    let (arms, _) = rms_max(&report.along_track);
    let (crms, _) = rms_max(&report.cross_track);
    let bottom = plot::captioned(
        &bottom,
        &format!(
            "position error over the evaluated window: RMS {prms:.3} m, max {pmax:.3} m \
             (along {arms:.3}, cross {crms:.3}; {} samples)",
            report.sample_count
        ),
    )?;
    let norm: Vec<(f64, f64)> = inside
        .iter()
        .map(|s| (s.time_s, (desired(s.time_s) - s.position).norm()))
        .collect();
    let alt: Vec<(f64, f64)> = inside
        .iter()
        .map(|s| (s.time_s, desired(s.time_s).z - s.position.z))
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
