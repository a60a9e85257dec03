//! `mobipulator paper` (and `cargo run --release` with no arguments): the main job
//! (`report::paper`), then its figures (`plot::job`) in `OUT/figures`, then `OUT/index.html`.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use super::{jobs_or_cores, say};
use crate::plot::job::{draw_all, FigureJob};
use crate::report::paper::{
    self, default_robots, PaperJob, HEXAGON_TRIALS, RANDOM_PATHS_IDEAL, RANDOM_PATHS_PHYSICS,
    SWITCH_TRIALS,
};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder of the scenario files.
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
    /// Where the batches and the table go.
    #[arg(long, default_value = "results/paper")]
    pub out: PathBuf,
    /// Trials of each hexagon experiment (the paper ran 2 open and 4 closed).
    #[arg(long, default_value_t = HEXAGON_TRIALS)]
    pub hexagon_trials: usize,
    /// Trials of each switching-point-R experiment, per policy (the paper ran 15 and 15).
    #[arg(long, default_value_t = SWITCH_TRIALS)]
    pub switch_trials: usize,
    /// Paths of the random-path benchmark per policy on the ideal model (0 leaves it out).
    #[arg(long, default_value_t = RANDOM_PATHS_IDEAL)]
    pub random_paths: usize,
    /// Paths of the random-path benchmark per policy and robot in closed-loop physics (0 leaves it
    /// out).
    #[arg(long, default_value_t = RANDOM_PATHS_PHYSICS)]
    pub random_paths_physics: usize,
    /// A robot base to run the experiments on (repeatable; the first is the one the experiment
    /// files name). Default: SCENARIOS/realistic_robot.toml and, when it exists,
    /// SCENARIOS/calibrated_robot.toml.
    #[arg(long = "robot", value_name = "FILE")]
    pub robots: Vec<PathBuf>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads, 1 to 256 (the output does not depend on it); defaults to the number of cores.
    #[arg(long, value_parser = super::parse_jobs)]
    pub jobs: Option<usize>,
    /// Skip the figures (by default drawn into OUT/figures, as `mobipulator plot` would).
    #[arg(long)]
    pub no_figures: bool,
}

impl Args {
    pub fn default_job() -> Self {
        let job = PaperJob::default_job(1);
        Self {
            scenarios: job.scenarios,
            out: job.out,
            hexagon_trials: job.hexagon_trials,
            switch_trials: job.switch_trials,
            random_paths: job.random_paths,
            random_paths_physics: job.random_paths_physics,
            robots: Vec::new(),
            seed: job.seed,
            jobs: None,
            no_figures: false,
        }
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    super::refuse_file_as_folder("--out", &a.out)?;
    let started = std::time::Instant::now();
    let job = PaperJob {
        scenarios: a.scenarios.clone(),
        out: a.out.clone(),
        hexagon_trials: a.hexagon_trials,
        switch_trials: a.switch_trials,
        random_paths: a.random_paths,
        random_paths_physics: a.random_paths_physics,
        robots: if a.robots.is_empty() {
            default_robots(&a.scenarios)
        } else {
            a.robots.clone()
        },
        seed: a.seed,
        jobs: jobs_or_cores(a.jobs),
        progress: std::io::stderr().is_terminal(),
    };
    let outcome = paper::run(&job, |name, trials, secs| {
        eprintln!("{name}: {trials} trials in {secs:.0} s")
    })?;
    say(format_args!("{}", outcome.markdown))?;
    say(format_args!(
        "\nbatches, table.md and table.csv in '{}'\n",
        a.out.display()
    ))?;
    let mut figures = Vec::new();
    if !a.no_figures {
        let mut p = FigureJob::defaults(
            a.scenarios.clone(),
            Some(a.out.clone()),
            a.out.join("figures"),
        );
        p.gate = a.scenarios.join("ci").join("gate.toml");
        // The paper draws Fig. 3 at θ_R = π/6, where H is not a plain rectangle.
        p.theta_r_deg = Some(30.0);
        let drawn = draw_all(&p).context("drawing the figures")?;
        for n in &drawn.notes {
            eprintln!("note: {n}");
        }
        say(format_args!(
            "{} figure(s) in '{}'\n",
            drawn.written.len(),
            p.out.display()
        ))?;
        figures = drawn.written;
    }
    let index = paper::write_index(&job, &outcome, &figures)?;
    say(format_args!(
        "index of the table, figures and worst-trial viewers: '{}' ({:.0} s in all)\n",
        index.display(),
        started.elapsed().as_secs_f64()
    ))?;
    Ok(ExitCode::SUCCESS)
}
