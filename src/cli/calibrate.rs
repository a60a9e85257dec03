//! `mobipulator calibrate CALIBRATION.toml [--out DIR] [--jobs J] [--resume | --force] [--quick]
//! [--scenario-out FILE]`

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use super::{jobs_or_cores, say};
use crate::calibrate::{run, CalibrationJob};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Calibration TOML file: the parameters with their ranges, the experiments, the paper's figures.
    pub calibration: PathBuf,
    /// Output folder for samples.csv, best.toml, table.md and profile.svg.
    #[arg(long, default_value = "results/calibration")]
    pub out: PathBuf,
    /// Worker threads, 1 to 256 (the output does not depend on it); defaults to the number of cores.
    #[arg(long, value_parser = super::parse_jobs)]
    pub jobs: Option<usize>,
    /// Continue an interrupted calibration in --out, keeping the points its journal holds.
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
    /// Replace the calibration --out holds (without it, a folder holding one is refused).
    #[arg(long)]
    pub force: bool,
    /// The file's `[quick]` design and `quick_trials`: a few points and trials, for a test.
    #[arg(long)]
    pub quick: bool,
    /// Also write best.toml to this file (e.g. scenarios/calibrated_robot.toml).
    #[arg(long)]
    pub scenario_out: Option<PathBuf>,
}

pub fn run_cmd(a: Args) -> anyhow::Result<ExitCode> {
    super::refuse_file_as_folder("--out", &a.out)?;
    let job = CalibrationJob {
        file: a.calibration.clone(),
        out: a.out.clone(),
        jobs: jobs_or_cores(a.jobs),
        resume: a.resume,
        force: a.force,
        quick: a.quick,
        progress: std::io::stderr().is_terminal(),
        scenario_out: a.scenario_out.clone(),
    };
    let started = std::time::Instant::now();
    let o = run(&job)?;
    for f in &o.outcome.fits {
        let r = &o.rows[f.best];
        let values: Vec<String> = o
            .calibration
            .parameters
            .iter()
            .zip(&r.x)
            .map(|(p, v)| format!("{} = {v:.4}", p.name))
            .collect();
        say(format_args!(
            "fit on {}: log-likelihood {:.2} at row {} ({})\n",
            f.name,
            f.log_likelihood,
            f.best,
            values.join(", ")
        ))?;
    }
    say(format_args!(
        "{} points ({} run now) in {:.0} s; wrote {}\n",
        o.rows.len(),
        o.ran,
        started.elapsed().as_secs_f64(),
        o.written
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    ))?;
    Ok(ExitCode::SUCCESS)
}
