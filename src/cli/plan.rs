//! `fwav plan`: plan a trajectory offline from a PlanTrajectoryRequest.

use std::path::PathBuf;

use super::CliError;

/// Arguments of `fwav plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// PlanTrajectoryRequest in proto3 JSON.
    #[arg(long)]
    pub request: PathBuf,
    /// Draw the plan to this SVG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Runs the command.
pub fn run(_args: Args) -> Result<(), CliError> {
    Err(CliError::Other(
        "`fwav plan` is not implemented in this build: the planner (issue 3) has not landed".into(),
    ))
}
