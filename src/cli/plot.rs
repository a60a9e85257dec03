//! `mobipulator plot`: the paper's figures and the batch statistics as SVG files (`plot::job`).

use std::path::PathBuf;
use std::process::ExitCode;

use super::say;
use crate::plot::job::{self, draw_all, FigureJob};

/// What the figures are drawn from, and where they go (`plot::job::FigureJob`).
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct Args {
    /// Where the SVG files go.
    #[arg(long, default_value = "results/paper/figures")]
    pub(crate) out: PathBuf,
    /// Folder of the scenario files the figures default to (below). A batch's figures take its
    /// scenario from its batch.toml.
    #[arg(long, default_value = "scenarios")]
    pub(crate) scenarios: PathBuf,
    /// The scenario of Fig. 3, 4 and 6a; default: SCENARIOS/hexagon.toml.
    #[arg(long)]
    pub(crate) scenario: Option<PathBuf>,
    /// θ_R of Fig. 3 (degrees); default: the scenario's start.
    #[arg(long, allow_hyphen_values = true, value_parser = super::parse_finite)]
    pub(crate) theta_r_deg: Option<f64>,
    /// Scenarios whose switching points Fig. 5 shows; default: SCENARIOS/switch_{p,q,r}.toml.
    #[arg(long, num_args = 1..)]
    pub(crate) switching: Vec<PathBuf>,
    /// Fig. 5 shows every switching point the runs met (up to six), not the first of each kind.
    #[arg(long)]
    pub(crate) every_switching_point: bool,
    /// The paper job's output folder; default: results/paper when it exists and neither --batch nor
    /// --loci is given (else those figures are skipped).
    #[arg(long)]
    pub(crate) paper: Option<PathBuf>,
    /// Batch folders for the statistics figures (instead of the paper job's four).
    #[arg(long, num_args = 1..)]
    pub(crate) batch: Vec<PathBuf>,
    /// Batch folders with loci for Fig. 6b/6c (instead of the paper job's hexagon batches).
    #[arg(long, num_args = 1..)]
    pub(crate) loci: Vec<PathBuf>,
    /// The CI gate file: its levels' friction and its committed baseline.
    #[arg(long, default_value = job::DEFAULT_GATE)]
    pub(crate) gate: PathBuf,
    /// Folders of gate runs (with `level_<name>/` inside); default: the gate's baseline, and
    /// results/check when it exists.
    #[arg(long, num_args = 1..)]
    pub(crate) sweep: Vec<PathBuf>,
    /// The gate level key whose value is the friction axis.
    #[arg(long, default_value = job::DEFAULT_FRICTION_KEY)]
    pub(crate) friction_key: String,
    /// The metric that is "path error" in the CDF (the sweep uses the gate's own).
    #[arg(long, default_value = job::DEFAULT_PATH_ERROR_METRIC)]
    pub(crate) path_error_metric: String,
    /// The metric that is "success".
    #[arg(long, default_value = job::DEFAULT_SUCCESS_METRIC)]
    pub(crate) success_metric: String,
}

impl From<Args> for FigureJob {
    fn from(a: Args) -> Self {
        FigureJob {
            out: a.out,
            scenarios: a.scenarios,
            scenario: a.scenario,
            theta_r_deg: a.theta_r_deg,
            switching: a.switching,
            every_switching_point: a.every_switching_point,
            paper: a.paper,
            batch: a.batch,
            loci: a.loci,
            gate: a.gate,
            sweep: a.sweep,
            friction_key: a.friction_key,
            path_error_metric: a.path_error_metric,
            success_metric: a.success_metric,
        }
    }
}

pub(crate) fn run(a: Args) -> anyhow::Result<ExitCode> {
    super::refuse_file_as_folder("--out", &a.out)?;
    let a = FigureJob::from(a);
    let figures = draw_all(&a)?;
    for n in &figures.notes {
        eprintln!("note: {n}");
    }
    for (file, what) in &figures.written {
        say(format_args!("{:<44} {what}\n", file.display()))?;
    }
    say(format_args!(
        "{} figure(s) in '{}'\n",
        figures.written.len(),
        a.out.display()
    ))?;
    Ok(ExitCode::SUCCESS)
}
