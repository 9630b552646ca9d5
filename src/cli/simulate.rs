//! `fwav simulate`: closed-loop simulation along a trajectory.

use std::path::PathBuf;

use super::CliError;

/// Arguments of `fwav simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Trajectory in proto3 JSON (`{"segments": [...]}`).
    #[arg(long)]
    pub trajectory: PathBuf,
    /// Draw reference against flown path to this SVG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Runs the command.
pub fn run(_args: Args) -> Result<(), CliError> {
    Err(CliError::Other("`fwav simulate` is not implemented in this build: the simulator and controller (issues 4, 5) have not landed".into()))
}
