//! `mobipulator check [GATE] [--jobs J] [--out DIR] [--update-baseline] [--junit FILE]`: the CI slip-robustness gate.
//!
//! Exit codes: 0 every level the baseline tolerates still works and nothing regressed; 1 a regression;
//! 2 an error (missing baseline, bad gate file) or nothing to judge (the baseline tolerates no level).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use super::{jobs_or_cores, say};
use crate::batch::trials::runner_for;
use crate::report::gate::{run_gate, tolerated, update_baseline, GateSpec};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// The gate file.
    #[arg(default_value = "scenarios/ci/gate.toml")]
    pub(crate) gate: PathBuf,
    /// Worker threads, 1 to 256 (the output does not depend on it); defaults to the number of cores.
    #[arg(long, value_parser = super::parse_jobs)]
    pub(crate) jobs: Option<usize>,
    /// Where this run's level batches go.
    #[arg(long, default_value = "results/check")]
    pub(crate) out: PathBuf,
    /// Make this run the new baseline (after reviewing it) instead of judging it.
    #[arg(long)]
    pub(crate) update_baseline: bool,
    /// Also write JUnit XML here (per level: whether it works, and one test case per compared metric).
    #[arg(long)]
    pub(crate) junit: Option<PathBuf>,
}

pub(crate) fn run(a: Args) -> anyhow::Result<ExitCode> {
    super::refuse_file_as_folder("--out", &a.out)?;
    let (spec, dir) = GateSpec::load(&a.gate)?;
    // A run into the baseline would overwrite what it is judged against (and an update would skip
    // the review it asks for).
    let baseline = dir.join(&spec.baseline);
    let scenario = dir.join(&spec.scenario);
    let inputs = [
        ("the baseline folder", baseline.as_path()),
        ("the gate file", a.gate.as_path()),
        ("the base scenario", scenario.as_path()),
    ];
    crate::files::refuse_overwriting_inputs("--out", &a.out, &inputs)?;
    if let Some(j) = &a.junit {
        crate::files::refuse_overwriting_inputs("--junit", j, &inputs)?;
    }
    let jobs = jobs_or_cores(a.jobs);
    let progress = std::io::stderr().is_terminal();
    // Every level's scenario is read before any runs: a level the scenario refuses stops the
    // gate before the first batch, not after it.
    for level in &spec.levels[1..] {
        spec.level_template(&dir, level)?;
    }
    let runner = runner_for(&spec.level_template(&dir, &spec.levels[0])?.nominal);
    spec.check_metrics(&runner.metrics(), &a.gate)?;
    if a.update_baseline {
        spec.run_levels(&dir, runner.as_ref(), jobs, &a.out, progress)?;
        let written = update_baseline(&spec, &dir, &a.out)?;
        for p in &written {
            say(format_args!("wrote {}\n", p.display()))?;
        }
        say(format_args!(
            "baseline '{}' updated from '{}' ({} files)\n",
            dir.join(&spec.baseline).display(),
            a.out.display(),
            written.len()
        ))?;
        return Ok(ExitCode::SUCCESS);
    }
    let g = run_gate(&spec, &dir, runner.as_ref(), jobs, &a.out, progress)?;
    say(format_args!(
        "{:<10} {:>12} {:>12} {:>16} {:>16}  works (candidate / baseline)\n",
        "level", "success", "(baseline)", "path error (m)", "(baseline)"
    ))?;
    for (c, b) in g.candidate.iter().zip(&g.baseline) {
        say(format_args!(
            "{:<10} {:>12.3} {:>12.3} {:>16.4} {:>16.4}  {} / {}\n",
            c.name,
            c.success_rate,
            b.success_rate,
            c.median_path_error_m,
            b.median_path_error_m,
            if c.works { "yes" } else { "no" },
            if b.works { "yes" } else { "no" }
        ))?;
    }
    if let Some(path) = &a.junit {
        let suites = crate::report::junit::gate_suites(&spec, &g);
        crate::files::write_atomically(
            path,
            &crate::report::junit::xml("mobipulator check", &suites),
        )?;
    }
    let name = |i: Option<usize>| i.map_or("none".to_string(), |i| spec.levels[i].name.clone());
    say(format_args!(
        "lowest friction level at which the controller still works: {} (baseline: {})\n",
        name(tolerated(&g.candidate)),
        name(tolerated(&g.baseline))
    ))?;
    if !g.problems.is_empty() {
        for p in &g.problems {
            say(format_args!("REGRESSION {p}\n"))?;
        }
        return Ok(ExitCode::from(1));
    }
    if g.compared == 0 {
        eprintln!(
            "check: nothing to judge: the baseline '{}' tolerates no level (its highest level, '{}', \
             does not work), so no level could be compared; fix or regenerate the baseline",
            dir.join(&spec.baseline).display(),
            spec.levels[0].name
        );
        return Ok(ExitCode::from(2));
    }
    say(format_args!(
        "check: within tolerance ({} level(s) compared)\n",
        g.compared
    ))?;
    Ok(ExitCode::SUCCESS)
}
