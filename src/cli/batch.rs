//! `mobipulator batch SCENARIO [--trials N] [--seed S] [--jobs J] [--out DIR] [--resume | --force]
//! [--shard K/N] [--loci] [--trajectories failed|all]`
//! and `mobipulator merge SHARD_DIR... --out DIR [--force]`.
//!
//! A folder holds one batch: `batch` into a folder that holds a batch (finished or not) needs
//! `--resume` (keep its trials) or `--force` (replace it), and a new batch clears the folder's older
//! per-trial files (`batch::clear_batch_folder`), so no stale `loci/trial_NNNN.csv` joins it.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;

use super::{jobs_or_cores, say};
use crate::batch::trials::{runner_for, KeepTrajectories, RecordingTrial};
use crate::batch::{
    check_shards, clear_batch_folder, journal_head_line, load_identity, load_template, merge_dirs,
    run_batch, BatchSpec, Shard, TrialRunner, JOURNAL,
};

use crate::batch::MAX_TRIALS;

/// `--trials N`: a whole number from 1 to [`MAX_TRIALS`].
fn parse_trials(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number of trials"))?;
    if !(1..=MAX_TRIALS).contains(&n) {
        return Err(format!("{n} trials: must be from 1 to {MAX_TRIALS}"));
    }
    Ok(n)
}

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Scenario TOML file; numbers may be distributions, drawn per trial.
    pub(crate) scenario: PathBuf,
    /// Number of trials in the whole batch (a shard runs its slice of them): 1 to 1 000 000.
    #[arg(long, default_value_t = 20, value_parser = parse_trials)]
    pub(crate) trials: usize,
    /// Batch seed; trial i's seed derives from (seed, i).
    #[arg(long, default_value_t = 1)]
    pub(crate) seed: u64,
    /// Worker threads, 1 to 256 (the output does not depend on it); defaults to the number of cores.
    #[arg(long, value_parser = super::parse_jobs)]
    pub(crate) jobs: Option<usize>,
    /// Output folder for trials.csv, summary.csv and batch.toml.
    #[arg(long, default_value = "results/batch")]
    pub(crate) out: PathBuf,
    /// Finish an interrupted batch in --out, keeping the trials it already ran (the folder must
    /// hold the same batch: scenario content, seed, trials, harness version). With --loci or
    /// --trajectories, a trial already done that lacks its file runs again to write it (to the
    /// same row).
    #[arg(long, conflicts_with = "force")]
    pub(crate) resume: bool,
    /// Replace the batch --out holds (its trials.csv, summary.csv, batch.toml, journal and per-trial
    /// files); without it (or --resume) a folder holding a batch is refused.
    #[arg(long)]
    pub(crate) force: bool,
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
    /// Trials that were not a `success` (one whose scenario could not be drawn has none: nothing
    /// ran).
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

/// What batch `dir` holds, in words, when it holds one (finished or running): its `batch.toml`, else
/// its journal's head, else a bare `trials.csv`.
fn held_batch(dir: &Path) -> Option<String> {
    if dir.join("batch.toml").is_file() {
        return Some(match load_identity(dir) {
            Ok(m) => format!(
                "a batch of '{}' ({} trials, seed {}{})",
                m.scenario,
                m.trials,
                m.seed,
                m.shard.map(|s| format!(", shard {s}")).unwrap_or_default()
            ),
            Err(_) => "a batch (its batch.toml)".into(),
        });
    }
    let journal = dir.join(JOURNAL);
    if journal.is_file() {
        let head = std::fs::read(&journal)
            .ok()
            .and_then(|b| journal_head_line(&b));
        return Some(match head {
            Some(h) => format!("an unfinished batch ({JOURNAL}: {h})"),
            None => format!("an unfinished batch ({JOURNAL})"),
        });
    }
    dir.join("trials.csv")
        .is_file()
        .then(|| "a trials.csv".to_string())
}

pub(crate) fn run(a: Args) -> anyhow::Result<ExitCode> {
    super::refuse_file_as_folder("--out", &a.out)?;
    if !a.resume && !a.force {
        if let Some(what) = held_batch(&a.out) {
            bail!(
                "'{}' holds {what}; add --resume to finish or keep it (the same scenario, seed and \
                 trials), --force to replace it, or give another --out",
                a.out.display()
            );
        }
    }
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
    if run.ran == 0 && run.trials > 0 {
        eprintln!(
            "warning: none of the {} trial(s) ran: the failure column of '{}' says why each \
             could not",
            run.trials,
            a.out.join("trials.csv").display()
        );
    }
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
    /// Replace the batch --out holds; without it a folder holding a batch is refused.
    #[arg(long)]
    pub(crate) force: bool,
}

/// Refuses a shard folder that is not a finished shard: missing, empty, or still running (its
/// journal and no `batch.toml`), saying how to finish it.
fn check_shard(dir: &Path) -> anyhow::Result<()> {
    if dir.join("batch.toml").is_file() {
        return Ok(());
    }
    if dir.exists() && !dir.is_dir() {
        bail!(
            "'{}' is a file, not a shard folder: give the folders `batch --shard K/N --out DIR` wrote",
            dir.display()
        );
    }
    if !dir.is_dir() {
        bail!("shard folder '{}' does not exist", dir.display());
    }
    let journal = dir.join(JOURNAL);
    if journal.is_file() {
        let head = std::fs::read(&journal)
            .ok()
            .and_then(|b| journal_head_line(&b))
            .map(|h| format!(" ({h})"))
            .unwrap_or_default();
        bail!(
            "'{}' holds an unfinished shard{head}: finish it with `mobipulator batch SCENARIO \
             --trials N --seed S --shard K/N --out {} --resume` (its scenario, trials, seed and \
             shard), then merge",
            dir.display(),
            dir.display()
        );
    }
    bail!(
        "'{}' holds no batch (no batch.toml): give the folders `batch --shard K/N --out DIR` wrote",
        dir.display()
    )
}

pub(crate) fn merge(a: MergeArgs) -> anyhow::Result<ExitCode> {
    super::refuse_file_as_folder("--out", &a.out)?;
    let dirs: Vec<&std::path::Path> = a.shards.iter().map(|p| p.as_path()).collect();
    // Before anything is cleared: --out must not be (or lie inside) a shard.
    let inputs: Vec<(&str, &Path)> = dirs.iter().map(|d| ("the shard", *d)).collect();
    crate::files::refuse_overwriting_inputs("--out", &a.out, &inputs)?;
    for d in &dirs {
        check_shard(d)?;
    }
    if !a.force {
        if let Some(what) = held_batch(&a.out) {
            bail!(
                "'{}' holds {what}; add --force to replace it, or give another --out",
                a.out.display()
            );
        }
    }
    // The shards fit together (one batch, each shard once, none missing) before --force clears
    // anything: a merge that would fail leaves --out as it was.
    check_shards(&dirs)?;
    // The merged folder is written afresh: no older batch's per-trial files stay beside it.
    clear_batch_folder(&a.out, true)?;
    let (meta, trials) = merge_dirs(&dirs, &a.out)?;
    say(format_args!(
        "merged {} shard(s): {trials} trials of '{}' into '{}'\n",
        dirs.len(),
        meta.scenario,
        a.out.display()
    ))?;
    Ok(ExitCode::SUCCESS)
}
