//! `fwav flatness`: sample the differential-flatness map along a trajectory.

use std::path::PathBuf;

use super::CliError;

/// Arguments of `fwav flatness`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Trajectory in proto3 JSON (`{"segments": [...]}`).
    #[arg(long)]
    pub trajectory: PathBuf,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Draw the inputs against their limits to this SVG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Runs the command.
pub fn run(_args: Args) -> Result<(), CliError> {
    Err(CliError::Other("`fwav flatness` is not implemented in this build: the flatness map (issue 4) has not landed".into()))
}
