//! `mobipulator search-start SCENARIO`: placeholder, filled in below.

use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario TOML file; the built-in hexagon when left out.
    pub scenario: Option<PathBuf>,
}

pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not yet")
}
