//! `mobipulator check [GATE] [--jobs J] [--out DIR] [--update-baseline] [--junit FILE]`: the CI slip-robustness gate.
//!
//! Exit codes: 0 every level the baseline tolerates still works and nothing regressed; 1 a regression;
//! 2 an error (missing baseline, bad gate file).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use crate::batch::gate::{run_gate, tolerated, update_baseline, GateSpec};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The gate file.
    #[arg(default_value = "scenarios/ci/gate.toml")]
    pub gate: PathBuf,
    /// Worker threads (the output does not depend on it).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Where this run's level batches go.
    #[arg(long, default_value = "results/check")]
    pub out: PathBuf,
    /// Make this run the new baseline (after reviewing it) instead of judging it.
    #[arg(long)]
    pub update_baseline: bool,
    /// Also write JUnit XML here (per level: whether it works, and one test case per compared metric).
    #[arg(long)]
    pub junit: Option<PathBuf>,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let (spec, dir) = GateSpec::load(&a.gate)?;
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let runner =
        crate::batch::trials::runner_for(&spec.level_template(&dir, &spec.levels[0])?.nominal);
    if a.update_baseline {
        for level in &spec.levels {
            let t = spec.level_template(&dir, level)?;
            let bspec = crate::batch::BatchSpec {
                trials: spec.trials,
                seed: spec.seed,
                jobs,
                out: a.out.join(format!("level_{}", level.name)),
                resume: false,
                shard: None,
                progress: std::io::stderr().is_terminal(),
            };
            crate::batch::run_batch(&t, runner.as_ref(), &bspec)?;
        }
        update_baseline(&spec, &dir, &a.out)?;
        println!(
            "baseline '{}' updated from '{}'",
            dir.join(&spec.baseline).display(),
            a.out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let g = run_gate(
        &spec,
        &dir,
        runner.as_ref(),
        jobs,
        &a.out,
        std::io::stderr().is_terminal(),
    )?;
    println!(
        "{:<10} {:>12} {:>12} {:>16} {:>16}  works (candidate / baseline)",
        "level", "success", "(baseline)", "path error (m)", "(baseline)"
    );
    for (c, b) in g.candidate.iter().zip(&g.baseline) {
        println!(
            "{:<10} {:>12.3} {:>12.3} {:>16.4} {:>16.4}  {} / {}",
            c.name,
            c.success_rate,
            b.success_rate,
            c.median_path_error_m,
            b.median_path_error_m,
            if c.works { "yes" } else { "no" },
            if b.works { "yes" } else { "no" }
        );
    }
    if let Some(path) = &a.junit {
        let suites = crate::report::junit::gate_suites(&spec, &g);
        crate::report::write_atomically(
            path,
            &crate::report::junit::xml("mobipulator check", &suites),
        )?;
    }
    let name = |i: Option<usize>| i.map_or("none".to_string(), |i| spec.levels[i].name.clone());
    println!(
        "lowest friction level at which the controller still works: {} (baseline: {})",
        name(tolerated(&g.candidate)),
        name(tolerated(&g.baseline))
    );
    if g.problems.is_empty() {
        println!("check: within tolerance");
        Ok(ExitCode::SUCCESS)
    } else {
        for p in &g.problems {
            println!("REGRESSION {p}");
        }
        Ok(ExitCode::from(1))
    }
}
