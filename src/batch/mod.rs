//! Monte Carlo batches: trials run in parallel with rayon, each physics world single-threaded; each
//! trial's seed derives from (scenario seed, trial index), so the output bytes do not depend on the
//! number of threads. Finished trials go to a journal as they finish, so an interrupted batch keeps them
//! and `resume` completes it to the same bytes; `--shard K/N` runs a deterministic slice and `merge`
//! joins slices into what a single run writes.
//!
//! Not here: what a trial measures (`TrialRunner` implementations) or how rows are summarised
//! (`report::stats`).

mod files;
pub mod gate;
pub mod trials;

use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{bail, Context};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::scenario::sampling::Template;
use crate::scenario::{Scenario, ScenarioError};

pub use files::{merge_dirs, read_trials, summarise, write_outputs, BatchMeta, TrialTable};

/// One metric value of a trial.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Num(f64),
    Bool(bool),
    Text(String),
}

impl Cell {
    /// The CSV field: shortest round-trip decimal for numbers, so parsing it gives the same f64 back.
    pub fn field(&self) -> String {
        match self {
            Cell::Num(v) => format!("{v:?}"),
            Cell::Bool(b) => b.to_string(),
            Cell::Text(t) => t.clone(),
        }
    }
}

/// What a batch runs for each trial.
pub trait TrialRunner: Sync {
    /// Names of the metric columns, the same for every trial of a batch.
    fn metric_names(&self) -> Vec<String>;
    /// Runs one trial of `scenario` with `seed` (for any randomness of its own, e.g. camera noise).
    /// `Err` is a trial that could not produce its metrics (diverged, invalid), with the reason.
    fn run(&self, scenario: &Scenario, seed: u64) -> Result<Vec<Cell>, String>;
    /// Runs trial `index`; runners that write a file per trial (e.g. its locus) name it by the index.
    fn run_indexed(
        &self,
        scenario: &Scenario,
        seed: u64,
        _index: usize,
    ) -> Result<Vec<Cell>, String> {
        self.run(scenario, seed)
    }
}

/// A slice of a batch: trials with `index % count == part - 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub part: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard '{s}' is not K/N"))?;
        let part: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("shard '{s}': K is not a number"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("shard '{s}': N is not a number"))?;
        if count == 0 || part == 0 || part > count {
            return Err(format!("shard '{s}': need 1 ≤ K ≤ N"));
        }
        Ok(Shard { part, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.part, self.count)
    }
}

/// How to run a batch.
#[derive(Debug, Clone)]
pub struct BatchSpec {
    pub trials: usize,
    pub seed: u64,
    pub jobs: usize,
    pub out: PathBuf,
    pub resume: bool,
    pub shard: Option<Shard>,
    /// Draw a progress bar on stderr (it stays hidden when stderr is not a terminal).
    pub progress: bool,
}

/// SplitMix64: a trial's seed from the batch seed and its index, well mixed for neighbouring indices.
pub fn trial_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed
        ^ (index as u64)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Trial `index` of a batch with seed `seed`, as the batch draws it: the trial's own seed, its
/// scenario (or why the draw is not a valid scenario), and the drawn values in template order.
pub fn draw_trial(
    template: &Template,
    seed: u64,
    index: usize,
) -> (u64, Result<Scenario, ScenarioError>, Vec<f64>) {
    let tseed = trial_seed(seed, index);
    let mut rng = ChaCha8Rng::seed_from_u64(tseed);
    let (sc, drawn) = template.sample(&mut rng);
    (tseed, sc, drawn)
}

/// One trial's row: its fields in header order.
fn run_trial(
    template: &Template,
    runner: &dyn TrialRunner,
    seed: u64,
    index: usize,
    n_metrics: usize,
) -> Vec<String> {
    let (tseed, sc, drawn) = draw_trial(template, seed, index);
    let mut fields = vec![
        template.nominal.name.clone(),
        index.to_string(),
        tseed.to_string(),
    ];
    let outcome = match sc {
        Err(e) => Err(format!("scenario: {e}")),
        Ok(sc) => match catch_unwind(AssertUnwindSafe(|| runner.run_indexed(&sc, tseed, index))) {
            Ok(r) => r,
            Err(p) => {
                let msg = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                Err(format!("panicked: {msg}"))
            }
        },
    };
    let (ok, failure, metrics) = match outcome {
        Ok(m) if m.len() == n_metrics => (true, String::new(), m.iter().map(Cell::field).collect()),
        Ok(m) => (
            false,
            format!("trial returned {} metrics, expected {n_metrics}", m.len()),
            vec![String::new(); n_metrics],
        ),
        Err(reason) => (
            false,
            reason.replace(['\n', '\r'], " "),
            vec![String::new(); n_metrics],
        ),
    };
    fields.push(ok.to_string());
    fields.push(failure);
    fields.extend(drawn.iter().map(|v| format!("{v:?}")));
    fields.extend(metrics);
    fields
}

/// The header of `trials.csv` for a template and runner.
pub fn header(template: &Template, runner: &dyn TrialRunner) -> Vec<String> {
    let mut h: Vec<String> = ["scenario", "trial", "seed", "ok", "failure"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    h.extend(template.draws.iter().map(|d| d.key.clone()));
    h.extend(runner.metric_names());
    h
}

/// Runs (or resumes) a batch and writes `trials.csv`, `summary.csv` and `batch.toml` in `spec.out`.
pub fn run_batch(
    template: &Template,
    runner: &dyn TrialRunner,
    spec: &BatchSpec,
) -> anyhow::Result<TrialTable> {
    std::fs::create_dir_all(&spec.out)
        .with_context(|| format!("creating '{}'", spec.out.display()))?;
    let header = header(template, runner);
    let meta = BatchMeta {
        scenario: template.nominal.name.clone(),
        seed: spec.seed,
        trials: spec.trials,
        shard: spec.shard,
    };
    let journal_path = spec.out.join("trials.journal.csv");
    let mut done: Vec<Vec<String>> = Vec::new();
    if spec.resume && journal_path.exists() {
        done = files::read_journal(&journal_path, &header, &meta)?;
    } else if spec.resume && spec.out.join("trials.csv").exists() {
        let t = read_trials(&spec.out)?;
        if t.header != header || t.meta != meta {
            bail!(
                "'{}' holds a different batch; refusing to resume into it",
                spec.out.display()
            );
        }
        done = t.rows;
    }
    let finished: std::collections::BTreeSet<usize> =
        done.iter().filter_map(|r| r[1].parse().ok()).collect();
    let todo: Vec<usize> = (0..spec.trials)
        .filter(|i| spec.shard.is_none_or(|s| i % s.count == s.part - 1))
        .filter(|i| !finished.contains(i))
        .collect();

    // The journal: its header, then one line per finished trial, flushed as each finishes.
    let journal = if spec.resume && journal_path.exists() {
        std::fs::OpenOptions::new()
            .append(true)
            .open(&journal_path)?
    } else {
        let mut f = std::fs::File::create(&journal_path)
            .with_context(|| format!("creating '{}'", journal_path.display()))?;
        f.write_all(files::journal_header(&header, &meta).as_bytes())?;
        for r in &done {
            f.write_all(&files::csv_line(r))?;
        }
        f
    };
    let journal = Mutex::new(journal);
    let bar = if spec.progress {
        let b = indicatif::ProgressBar::with_draw_target(
            Some(todo.len() as u64),
            indicatif::ProgressDrawTarget::stderr(),
        );
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} trials, {elapsed} elapsed, eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_prefix(template.nominal.name.clone());
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let n_metrics = runner.metric_names().len();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(spec.jobs.max(1))
        .build()?;
    let new_rows: Vec<anyhow::Result<Vec<String>>> = pool.install(|| {
        todo.par_iter()
            .map(|&i| {
                let row = run_trial(template, runner, spec.seed, i, n_metrics);
                let mut j = journal
                    .lock()
                    .map_err(|_| anyhow::anyhow!("journal lock poisoned"))?;
                j.write_all(&files::csv_line(&row))?;
                j.flush()?;
                bar.inc(1);
                Ok(row)
            })
            .collect()
    });
    bar.finish_and_clear();
    for r in new_rows {
        done.push(r?);
    }
    done.sort_by_key(|r| r[1].parse::<usize>().unwrap_or(usize::MAX));
    let table = TrialTable {
        header,
        rows: done,
        meta,
    };
    write_outputs(&spec.out, &table)?;
    std::fs::remove_file(&journal_path).ok();
    Ok(table)
}

/// Loads a scenario template for a batch (distributions allowed).
pub fn load_template(path: &Path) -> anyhow::Result<Template> {
    Template::load(path).with_context(|| format!("loading scenario '{}'", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_partition() {
        let s: Shard = "2/3".parse().unwrap();
        assert_eq!(s, Shard { part: 2, count: 3 });
        assert!("0/3".parse::<Shard>().is_err());
        assert!("4/3".parse::<Shard>().is_err());
        assert!("x".parse::<Shard>().is_err());
    }

    #[test]
    fn trial_seeds_differ_between_neighbours() {
        let a: std::collections::BTreeSet<u64> = (0..1000).map(|i| trial_seed(42, i)).collect();
        assert_eq!(a.len(), 1000);
        assert_ne!(trial_seed(1, 0), trial_seed(2, 0));
    }
}
