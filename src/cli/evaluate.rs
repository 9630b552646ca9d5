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
//! Example (the paper's Lines row for one flight):
//! `fwav evaluate --trajectory line-0p4mps.json --log flight.csv --from 3 --to 7 --origin first-sample`.

use std::path::PathBuf;

use super::CliError;
use crate::api::{convert, evaluation, pb};
use crate::metrics::flight_log;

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

/// Runs the command: prints the `EvaluateTrackingResponse` as JSON.
pub fn run(args: Args) -> Result<(), CliError> {
    let req = request(&args)?;
    let api = evaluation::EvaluationApi::new(Default::default());
    let answer = api
        .evaluate(&req)
        .map_err(|s| CliError::Other(format!("invalid input: {}", s.message())))?;
    super::print_json(&answer)
}
