//! `fwav evaluate`: tracking errors of a recorded flight.

use std::path::PathBuf;

use super::CliError;

/// Arguments of `fwav evaluate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Reference trajectory in proto3 JSON.
    #[arg(long)]
    pub trajectory: PathBuf,
    /// Flight log CSV (layout of shared/data/flights).
    #[arg(long)]
    pub log: PathBuf,
}

/// Runs the command.
pub fn run(_args: Args) -> Result<(), CliError> {
    Err(CliError::Other("`fwav evaluate` is not implemented in this build: the tracking metrics (issue 5) have not landed".into()))
}
