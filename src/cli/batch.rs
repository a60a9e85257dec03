//! `mobipulator batch SCENARIO [--trials N] [--seed S] [--jobs J] [--out DIR] [--resume] [--shard K/N]
//! [--loci] [--trajectories failed|all]`
//! and `mobipulator merge SHARD_DIR... --out DIR`.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use super::{jobs_or_cores, say};
use crate::batch::trials::{runner_for, KeepTrajectories, RecordingTrial};
use crate::batch::{load_template, merge_dirs, run_batch, BatchSpec, Shard, TrialRunner};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Scenario TOML file; numbers may be distributions, drawn per trial.
    pub(crate) scenario: PathBuf,
    /// Number of trials in the whole batch (a shard runs its slice of them).
    #[arg(long, default_value_t = 20)]
    pub(crate) trials: usize,
    /// Batch seed; trial i's seed derives from (seed, i).
    #[arg(long, default_value_t = 1)]
    pub(crate) seed: u64,
    /// Worker threads (the output does not depend on it); defaults to the number of cores.
    #[arg(long)]
    pub(crate) jobs: Option<usize>,
    /// Output folder for trials.csv, summary.csv and batch.toml.
    #[arg(long, default_value = "results/batch")]
    pub(crate) out: PathBuf,
    /// Finish an interrupted batch in --out, keeping the trials it already ran (the folder must
    /// hold the same batch: scenario content, seed, trials, harness version).
    #[arg(long)]
    pub(crate) resume: bool,
    /// Run only trials with index % N == K − 1.
    #[arg(long)]
    pub(crate) shard: Option<Shard>,
    /// Also write each trial's sheet pose every half second to `loci/trial_NNNN.csv` (for `plot`).
    #[arg(long)]
    pub(crate) loci: bool,
    /// Also write the full trajectory of the failed trials (not a `success`), or of all, to
    /// `trajectories/trial_NNNN.csv` (for `view`).
    #[arg(long, value_enum)]
    pub(crate) trajectories: Option<KeepArg>,
}

/// `--trajectories`' values, one per `batch::trials::KeepTrajectories`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum KeepArg {
    /// Trials that were not a `success` (or could not run).
    Failed,
    /// Every trial.
    All,
}

impl From<KeepArg> for KeepTrajectories {
    fn from(k: KeepArg) -> Self {
        match k {
            KeepArg::Failed => KeepTrajectories::Failed,
            KeepArg::All => KeepTrajectories::All,
        }
    }
}

pub(crate) fn run(a: Args) -> anyhow::Result<ExitCode> {
    let template = load_template(&a.scenario)?;
    let spec = BatchSpec {
        trials: a.trials,
        seed: a.seed,
        jobs: jobs_or_cores(a.jobs),
        out: a.out.clone(),
        resume: a.resume,
        shard: a.shard,
        progress: std::io::stderr().is_terminal(),
    };
    let runner: Box<dyn TrialRunner> = if a.loci || a.trajectories.is_some() {
        Box::new(RecordingTrial {
            loci: a.loci.then(|| a.out.join("loci")),
            trajectories: a
                .trajectories
                .map(|k| (a.out.join("trajectories"), k.into())),
        })
    } else {
        runner_for(&template.nominal)
    };
    let run = run_batch(&template, runner.as_ref(), &spec)?;
    say(format_args!(
        "{}: {} trial(s) in '{}' ({} ran, {} failed to run); summary in summary.csv\n",
        template.nominal.name,
        run.trials,
        a.out.display(),
        run.ran,
        run.trials - run.ran
    ))?;
    Ok(ExitCode::SUCCESS)
}

#[derive(Debug, clap::Args)]
pub(crate) struct MergeArgs {
    /// Shard output folders (each from `batch --shard K/N`).
    #[arg(required = true)]
    pub(crate) shards: Vec<PathBuf>,
    /// Where to write the merged batch.
    #[arg(long)]
    pub(crate) out: PathBuf,
}

pub(crate) fn merge(a: MergeArgs) -> anyhow::Result<ExitCode> {
    let dirs: Vec<&std::path::Path> = a.shards.iter().map(|p| p.as_path()).collect();
    let (meta, trials) = merge_dirs(&dirs, &a.out)?;
    say(format_args!(
        "merged {} shard(s): {trials} trials of '{}' into '{}'\n",
        dirs.len(),
        meta.scenario,
        a.out.display()
    ))?;
    Ok(ExitCode::SUCCESS)
}
