//! Monte Carlo batches: trials run in parallel with rayon, each physics world single-threaded; each
//! trial's seed derives from (scenario seed, trial index), so the output bytes do not depend on the
//! number of threads. Finished trials go to a journal as they finish, so an interrupted batch keeps them
//! and `resume` completes it to the same bytes; `--shard K/N` runs a deterministic slice and `merge`
//! joins slices into what a single run writes.
//!
//! Not here: what a trial measures (`TrialRunner` implementations) or how rows are summarised
//! (`crate::stats`).

mod files;

pub mod journal;
pub mod locus;
pub mod summary;
pub(crate) mod table;
pub mod trials;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use thiserror::Error;

use crate::files::FileError;
use crate::scenario::sampling::Template;
use crate::scenario::{Scenario, ScenarioError};

pub(crate) use files::read_trials_with;
pub use files::{
    check_shards, load_identity, merge_dirs, read_trials, BatchMeta, TrialTable, HARNESS_VERSION,
};
pub use table::{Columns, MetricKind, MetricSpec, TrialReader, TrialRow, TrialWriter, Value};

/// What can stop a batch (a trial's own failure never does: it becomes its row).
#[derive(Debug, Error)]
pub enum BatchError {
    /// Reading, writing or renaming a file failed.
    #[error(transparent)]
    File(#[from] FileError),
    /// A trial table (`trials.csv` or the journal) does not parse.
    #[error(transparent)]
    Table(#[from] table::TableError),
    /// The batch's scenario file does not load.
    #[error("loading scenario '{path}': {source}")]
    Scenario {
        /// The scenario file.
        path: PathBuf,
        /// Why it does not load.
        #[source]
        source: Box<ScenarioError>,
    },
    /// A batch's identity file (`batch.toml`) does not parse or cannot be written.
    #[error("'{path}': {message}")]
    Meta {
        /// The identity file.
        path: PathBuf,
        /// The TOML error.
        message: String,
    },
    /// `--resume` into a folder that holds another batch.
    #[error("'{dir}' holds a different batch ({differences}); refusing to resume into it (`batch --force` replaces it, or change --out)")]
    OtherBatch {
        /// The output folder.
        dir: PathBuf,
        /// What differs between the folder's batch and this one.
        differences: String,
    },
    /// A journal line that verifies (length and checksum) but is not a row of this batch.
    #[error("'{path}' line {line}: {message}")]
    Journal {
        /// The journal file.
        path: PathBuf,
        /// The 1-based line of the journal.
        line: usize,
        /// What is wrong with the line.
        message: String,
    },
    /// Shard folders that do not join into one batch (different batches, overlapping or missing
    /// shards).
    #[error("{0}")]
    Merge(String),
    /// The worker thread pool could not be started.
    #[error("starting {jobs} worker thread(s): {message}")]
    Threads {
        /// The number of threads asked for.
        jobs: usize,
        /// The pool's error.
        message: String,
    },
    /// The CI gate file is invalid, or a level's batch lacks what the gate judges.
    #[error("gate '{path}': {message}")]
    Gate {
        /// The gate file, or the level folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl BatchError {
    pub(crate) fn io(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        Self::File(FileError::io(action, path, source))
    }
}

/// The most trials a batch (or a gate level) may have. A running batch keeps about 40 bytes per
/// trial (where its journal line is) and the summary's numbers, and `trials.csv` takes a few
/// hundred bytes a row: a million trials is a few hundred MB on disk, and days of physics.
pub const MAX_TRIALS: usize = 1_000_000;

/// FNV-1a 64: a fingerprint of bytes (for identities and journal lines; not a cryptographic hash).
pub(crate) fn fingerprint(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// What a batch runs for each trial.
pub trait TrialRunner: Sync {
    /// The metric columns, the same for every trial of a batch.
    fn metrics(&self) -> Vec<MetricSpec>;
    /// Runs one trial of `scenario` with `seed` (for any randomness of its own, e.g. camera noise):
    /// one value per metric, of its kind. `Err` is a trial that could not produce its metrics
    /// (diverged, invalid), with the reason.
    fn run(&self, scenario: &Scenario, seed: u64) -> Result<Vec<Value>, String>;
    /// Runs trial `index`; runners that write a file per trial (e.g. its locus) name it by the index.
    fn run_indexed(
        &self,
        scenario: &Scenario,
        seed: u64,
        _index: usize,
    ) -> Result<Vec<Value>, String> {
        self.run(scenario, seed)
    }
    /// Whether finished trial `index` (its row a `success`: it ran and its first metric is true)
    /// lacks a per-trial file this runner writes, so that a resumed batch runs it again to write
    /// it (a batch resumed with `--loci` that started without). Runners that write none: never.
    fn lacks_files(&self, _index: usize, _success: bool) -> bool {
        false
    }
}

/// Whether a row is a `success` as the per-trial files judge it: the trial ran and its first
/// metric is true.
fn row_success(row: &TrialRow) -> bool {
    row.ok() && matches!(row.metric(0), Some(Value::Flag(true)))
}

/// A slice of a batch: trials with `index % count == part - 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K of `K/N`: which slice, from 1.
    pub part: usize,
    /// N of `K/N`: how many slices the batch is cut into.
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

impl Shard {
    /// Whether trial `index` of the whole batch falls in this slice.
    pub fn holds(&self, index: usize) -> bool {
        index % self.count == self.part - 1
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
    /// The number of trials of the whole batch (indices 0..trials, before sharding).
    pub trials: usize,
    /// The batch seed; each trial's seed derives from it and the trial index.
    pub seed: u64,
    /// Worker threads (0 is taken as 1); the output bytes do not depend on it.
    pub jobs: usize,
    /// The output folder (`trials.csv`, `summary.csv`, `batch.toml`, the journal).
    pub out: PathBuf,
    /// Keep the trials an interrupted run of the same batch journaled in `out`, run the rest.
    pub resume: bool,
    /// Run only this slice of the trials.
    pub shard: Option<Shard>,
    /// Draw a progress bar on stderr (it stays hidden when stderr is not a terminal).
    pub progress: bool,
}

/// SplitMix64: a trial's seed from the batch seed and its index, well mixed for neighbouring indices.
pub(crate) fn trial_seed(seed: u64, index: usize) -> u64 {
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

/// Trial `index` of the batch of `template` with batch seed `seed`, run by `runner` exactly as
/// `run_batch` runs it: its `trials.csv` row (a replay of one trial gives the batch's row).
pub(crate) fn trial_row(
    template: &Template,
    runner: &dyn TrialRunner,
    seed: u64,
    index: usize,
) -> TrialRow {
    run_trial(template, runner, &runner.metrics(), seed, index)
}

/// One trial's row.
fn run_trial(
    template: &Template,
    runner: &dyn TrialRunner,
    metrics: &[MetricSpec],
    seed: u64,
    index: usize,
) -> TrialRow {
    let (tseed, sc, drawn) = draw_trial(template, seed, index);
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
    let checked = outcome.and_then(|values| {
        if values.len() != metrics.len() {
            return Err(format!(
                "trial returned {} metrics, expected {}",
                values.len(),
                metrics.len()
            ));
        }
        match values.iter().zip(metrics).find(|(v, m)| v.kind() != m.kind) {
            Some((v, m)) => Err(format!(
                "trial returned a {:?} for metric '{}', declared {:?}",
                v.kind(),
                m.name,
                m.kind
            )),
            None => Ok(values),
        }
    });
    let (failure, values) = match checked {
        Ok(v) => (None, v),
        Err(reason) => (Some(reason.replace(['\n', '\r'], " ")), Vec::new()),
    };
    TrialRow {
        scenario: template.nominal.name.clone(),
        trial: index,
        seed: tseed,
        failure,
        inputs: drawn,
        metrics: values,
    }
}

/// The columns of `trials.csv` for a template and runner.
pub(crate) fn columns(template: &Template, runner: &dyn TrialRunner) -> Columns {
    Columns::new(
        template.draws.iter().map(|d| d.key.clone()).collect(),
        runner.metrics(),
    )
}

/// Where one finished trial's line sits in the journal: byte offset and length of its payload, and
/// its 1-based line (for errors).
#[derive(Debug, Clone, Copy)]
struct JournalEntry {
    offset: u64,
    len: usize,
    line: usize,
    /// Whether the row is a success ([`row_success`]).
    success: bool,
}

/// What an output folder already holds of this batch when it is resumed.
enum Finished {
    /// Nothing: start a new journal.
    Nothing,
    /// A journal whose verified lines span `keep` bytes, and where each finished trial's line is
    /// (the first line of a trial journaled twice).
    Journal {
        keep: usize,
        lines: usize,
        entries: std::collections::BTreeMap<usize, JournalEntry>,
    },
    /// A finished `trials.csv` of the same batch (no journal): its rows go into a new journal.
    Table,
}

/// One journal payload (a `trials.csv` row) parsed as a row of `columns`.
fn parse_line(
    payload: &[u8],
    columns: &Columns,
    path: &Path,
    line: usize,
) -> Result<TrialRow, BatchError> {
    let mut rd = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(payload);
    let record = rd
        .records()
        .next()
        .and_then(Result::ok)
        .ok_or_else(|| BatchError::Journal {
            path: path.to_path_buf(),
            line,
            message: "a verified line that is not a CSV record".into(),
        })?;
    Ok(TrialRow::parse(
        &record,
        columns,
        &path.display().to_string(),
        line,
    )?)
}

/// What an interrupted batch in `out` already finished: its journal (lines that verify; the rest run
/// again) or, without one, its `trials.csv`. Refuses a folder of another batch.
fn finished_rows(
    out: &Path,
    meta: &BatchMeta,
    columns: &Columns,
    schema: &[MetricSpec],
) -> Result<Finished, BatchError> {
    let journal_path = out.join(JOURNAL);
    if journal_path.exists() {
        let bytes = std::fs::read(&journal_path)
            .map_err(|e| BatchError::io("reading", &journal_path, e))?;
        let (spans, keep) = journal::verified_spans(&bytes);
        let lines: Vec<&[u8]> = spans
            .iter()
            .map(|&(at, len)| &bytes[at..at + len])
            .collect();
        let head = journal_head(meta, columns);
        if lines.len() < head.len() {
            // Killed before its head was written: nothing finished.
            return Ok(Finished::Nothing);
        }
        if lines[..head.len()] != head.iter().map(Vec::as_slice).collect::<Vec<_>>()[..] {
            let found = String::from_utf8_lossy(lines[0]).to_string();
            let ours = String::from_utf8_lossy(&head[0]).to_string();
            // The identity lines are `key=value` words: name the ones that differ.
            let words = |l: &str| -> Vec<(String, String)> {
                l.split(' ')
                    .filter_map(|w| w.split_once('='))
                    .map(|(k, v)| (k.to_string(), v.to_string()))
                    .collect()
            };
            let (theirs, mine) = (words(&found), words(&ours));
            let differ: Vec<String> = mine
                .iter()
                .filter_map(|(k, v)| {
                    let t = theirs
                        .iter()
                        .find(|(tk, _)| tk == k)
                        .map(|(_, tv)| tv.as_str());
                    (t != Some(v.as_str())).then(|| {
                        format!(
                            "{k} {} vs {v}",
                            t.filter(|t| !t.is_empty()).unwrap_or("(none)")
                        )
                    })
                })
                .collect();
            return Err(BatchError::OtherBatch {
                dir: out.to_path_buf(),
                differences: if differ.is_empty() {
                    format!("its journal's columns differ (journal of {found})")
                } else {
                    format!(
                        "its journal differs: {} (journal of {found})",
                        differ.join(", ")
                    )
                },
            });
        }
        let mut entries = std::collections::BTreeMap::new();
        for (k, payload) in lines.iter().enumerate().skip(head.len()) {
            let row = parse_line(payload, columns, &journal_path, k + 1)?;
            // A trial journaled twice (finished in two runs) keeps its first row.
            entries.entry(row.trial).or_insert(JournalEntry {
                offset: spans[k].0 as u64,
                len: payload.len(),
                line: k + 1,
                success: row_success(&row),
            });
        }
        return Ok(Finished::Journal {
            keep,
            lines: lines.len(),
            entries,
        });
    }
    if out.join("trials.csv").exists() {
        let meta_found = load_identity(out)?;
        let columns_found = files::open_trials(out, schema)?.columns().clone();
        if !meta_found.same_batch(meta)
            || meta_found.shard != meta.shard
            || columns_found != *columns
        {
            let mut d = meta_found.differences(meta);
            if meta_found.shard != meta.shard {
                d.push("another shard".into());
            }
            if columns_found != *columns {
                d.push("other columns".into());
            }
            return Err(BatchError::OtherBatch {
                dir: out.to_path_buf(),
                differences: d.join(", "),
            });
        }
        return Ok(Finished::Table);
    }
    Ok(Finished::Nothing)
}

/// The journal's file name in a batch folder.
pub(crate) const JOURNAL: &str = "trials.journal.csv";

/// The folders of per-trial files a batch may write (`batch --loci`, `batch --trajectories`).
pub(crate) const TRIAL_FOLDERS: [&str; 2] = ["loci", "trajectories"];

/// A finished batch's own files in its folder.
const BATCH_FILES: [&str; 3] = ["trials.csv", "summary.csv", "batch.toml"];

/// Whether a file name is a per-trial file (`trial_NNNN.csv`) or one half-written (`.partial`).
fn trial_file(name: &str) -> Option<bool> {
    let partial = name.ends_with(".csv.partial");
    let body =
        name.strip_prefix("trial_")?
            .strip_suffix(if partial { ".csv.partial" } else { ".csv" })?;
    (!body.is_empty() && body.bytes().all(|b| b.is_ascii_digit())).then_some(partial)
}

/// Readies a batch folder: removes what a killed writer left half-written (the `.partial` twins
/// of the batch's files and of its per-trial files) and, when `fresh`, the batch the folder held
/// before (`trials.csv`, `summary.csv`, `batch.toml` and every `loci/` and `trajectories/`
/// `trial_NNNN.csv`), so that a new batch's files never sit beside an older one's. Other files
/// are left alone. Returns how many files it removed.
pub(crate) fn clear_batch_folder(out: &Path, fresh: bool) -> Result<usize, BatchError> {
    let mut removed = 0;
    let mut remove = |p: &Path| -> Result<(), BatchError> {
        match std::fs::remove_file(p) {
            Ok(()) => {
                removed += 1;
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(BatchError::io("removing", p, e)),
        }
    };
    for f in BATCH_FILES {
        let p = out.join(f);
        remove(&crate::files::partial_path(&p))?;
        if fresh {
            remove(&p)?;
        }
    }
    for folder in TRIAL_FOLDERS {
        let dir = out.join(folder);
        let entries = match std::fs::read_dir(&dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(BatchError::io("listing", &dir, e)),
        };
        for e in entries {
            let e = e.map_err(|e| BatchError::io("listing", &dir, e))?;
            let name = e.file_name();
            match name.to_str().and_then(trial_file) {
                Some(true) => remove(&e.path())?,
                Some(false) if fresh => remove(&e.path())?,
                _ => {}
            }
        }
    }
    Ok(removed)
}

/// A journal's first line (the batch's identity) in words — `scenario 'x', 20 trials, seed 1,
/// shard 1/2` — when the journal's first line verifies.
pub(crate) fn journal_head_line(bytes: &[u8]) -> Option<String> {
    let (lines, _) = journal::verified_lines(bytes);
    let head = std::str::from_utf8(lines.first()?).ok()?;
    let field = |k: &str| {
        head.split(' ')
            .find_map(|w| w.strip_prefix(k)?.strip_prefix('='))
            .filter(|v| !v.is_empty())
    };
    let mut out = format!(
        "scenario '{}', {} trials, seed {}",
        field("scenario")?,
        field("trials")?,
        field("seed")?
    );
    if let Some(s) = field("shard") {
        out.push_str(&format!(", shard {s}"));
    }
    Some(out)
}

/// The journal's first lines: the batch's identity, then the table header.
fn journal_head(meta: &BatchMeta, columns: &Columns) -> Vec<Vec<u8>> {
    let shard = meta.shard.map(|s| s.to_string()).unwrap_or_default();
    vec![
        format!(
            "batch scenario={} content={} seed={} trials={} shard={} version={}",
            meta.scenario, meta.content_hash, meta.seed, meta.trials, shard, meta.version
        )
        .into_bytes(),
        TrialWriter::new(columns.clone()).header(),
    ]
}

/// What a finished batch wrote (its rows are in `trials.csv`; [`read_trials`] streams them).
#[derive(Debug, Clone, PartialEq)]
pub struct BatchRun {
    /// The batch's identity, as written to `batch.toml`.
    pub meta: BatchMeta,
    /// The columns of its `trials.csv`.
    pub columns: Columns,
    /// Rows in `trials.csv` (every trial of the batch or of its shard).
    pub trials: usize,
    /// Of those, the trials that ran (`ok`).
    pub ran: usize,
}

/// The journal while the batch runs: the open file and where each finished trial's line is.
struct Journaled {
    journal: journal::Journal,
    entries: std::collections::BTreeMap<usize, JournalEntry>,
    /// Lines in the file so far (head included), for the next entry's line number.
    lines: usize,
}

impl Journaled {
    fn append(&mut self, trial: usize, payload: &[u8], success: bool) -> std::io::Result<()> {
        let offset = self.journal.append(payload)?;
        self.lines += 1;
        let line = self.lines;
        self.entries.entry(trial).or_insert(JournalEntry {
            offset,
            len: payload.len(),
            line,
            success,
        });
        Ok(())
    }
}

/// Runs (or resumes) a batch and writes `trials.csv`, `summary.csv` and `batch.toml` in `spec.out`.
///
/// Rows are never held in memory: each finished trial's line goes to the journal as it finishes
/// (in any order), and at the end `trials.csv` is written from the journal in trial order while the
/// summary is fed one row at a time. What is kept per trial is where its journal line is (about 40
/// bytes) and the summary's numbers.
pub fn run_batch(
    template: &Template,
    runner: &dyn TrialRunner,
    spec: &BatchSpec,
) -> Result<BatchRun, BatchError> {
    std::fs::create_dir_all(&spec.out)
        .map_err(|e| BatchError::io("creating folder", &spec.out, e))?;
    let columns = columns(template, runner);
    let schema = runner.metrics();
    let meta = BatchMeta::new(template, spec.seed, spec.trials, spec.shard);
    let journal_path = spec.out.join(JOURNAL);
    let finished = if spec.resume {
        finished_rows(&spec.out, &meta, &columns, &schema)?
    } else {
        Finished::Nothing
    };
    // A batch that starts from nothing clears the folder's older batch; one that resumes keeps its
    // trials' files. Either way no half-written file of a killed run stays.
    clear_batch_folder(&spec.out, matches!(finished, Finished::Nothing))?;

    // The journal: its head, then one line per finished trial, flushed as each finishes.
    let writer = TrialWriter::new(columns.clone());
    let journal_io = |e| BatchError::io("writing", &journal_path, e);
    let head = journal_head(&meta, &columns);
    let journaled = match finished {
        Finished::Journal {
            keep,
            lines,
            entries,
        } => Journaled {
            journal: journal::Journal::reopen(&journal_path, keep).map_err(journal_io)?,
            lines,
            entries,
        },
        Finished::Nothing | Finished::Table => {
            let mut j = Journaled {
                journal: journal::Journal::create(&journal_path, &head).map_err(journal_io)?,
                entries: std::collections::BTreeMap::new(),
                lines: head.len(),
            };
            if let Finished::Table = finished {
                for r in files::open_trials(&spec.out, &schema)? {
                    let r = r?;
                    j.append(r.trial, &writer.row(&r), row_success(&r))
                        .map_err(journal_io)?;
                }
            }
            j
        }
    };
    // The trials to run: those not finished, and finished ones that lack a per-trial file this run
    // writes (resumed with `--loci` or `--trajectories` it did not start with). A trial runs to
    // the same row every time; the journal keeps a trial's first row.
    let todo: Vec<usize> = (0..spec.trials)
        .filter(|&i| spec.shard.is_none_or(|s| s.holds(i)))
        .filter(|i| {
            journaled
                .entries
                .get(i)
                .is_none_or(|e| runner.lacks_files(*i, e.success))
        })
        .collect();
    let journal = Mutex::new(journaled);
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
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(spec.jobs.max(1))
        .build()
        .map_err(|e| BatchError::Threads {
            jobs: spec.jobs,
            message: e.to_string(),
        })?;
    pool.install(|| {
        // One trial per rayon task: a task's trials run one after another and cannot be stolen once
        // it has started, so with the default split (a quarter of the batch per task on two
        // workers) one worker could still be in a long task while the other has nothing left.
        todo.par_iter().with_max_len(1).try_for_each(|&i| {
            let row = run_trial(template, runner, &schema, spec.seed, i);
            let line = writer.row(&row);
            let success = row_success(&row);
            // A poisoned lock means another worker panicked while writing; its journal line
            // may be torn, which the reader detects, so carry on with the file.
            let mut j = journal.lock().unwrap_or_else(|p| p.into_inner());
            j.append(i, &line, success).map_err(journal_io)?;
            bar.inc(1);
            Ok::<(), BatchError>(())
        })
    })?;
    bar.finish_and_clear();
    let journaled = journal.into_inner().unwrap_or_else(|p| p.into_inner());
    drop(journaled.journal);
    let (trials, ran) = write_from_journal(
        &spec.out,
        &journal_path,
        &journaled.entries,
        &meta,
        &columns,
    )?;
    std::fs::remove_file(&journal_path).ok();
    Ok(BatchRun {
        meta,
        columns,
        trials,
        ran,
    })
}

/// Writes `trials.csv` (the journal's lines in trial order), `summary.csv` and `batch.toml`; returns
/// the rows written and how many of them ran.
fn write_from_journal(
    out: &Path,
    journal_path: &Path,
    entries: &std::collections::BTreeMap<usize, JournalEntry>,
    meta: &BatchMeta,
    columns: &Columns,
) -> Result<(usize, usize), BatchError> {
    let mut reader = journal::Reader::open(journal_path)
        .map_err(|e| BatchError::io("reading", journal_path, e))?;
    let writer = TrialWriter::new(columns.clone());
    let mut file = crate::files::AtomicFile::create(&out.join("trials.csv"))?;
    file.write_all(&writer.header())?;
    let mut summary = summary::SummaryBuilder::new(columns);
    let mut ran = 0;
    for e in entries.values() {
        let payload = reader
            .payload(e.offset, e.len)
            .map_err(|err| BatchError::io("reading", journal_path, err))?;
        let row = parse_line(payload, columns, journal_path, e.line)?;
        ran += row.ok() as usize;
        summary.push(&row);
        file.write_all(payload)?;
    }
    file.commit()?;
    files::write_summary_and_meta(out, summary.finish(&meta.scenario), meta)?;
    Ok((entries.len(), ran))
}

/// A scenario as a command that draws no trial reads it (`search-start`, `plot`, `view`): a plain
/// one as written, one with distributions at its nominal values (each at its mean, or the middle of
/// its range). `drawn` names the keys drawn, `path_drawn` the one that draws the whole path, whose
/// nominal is one path of the family and no more (such a command asks for a trial instead).
pub struct Nominal {
    /// The nominal scenario.
    pub scenario: Scenario,
    /// The keys drawn per trial, in file order.
    pub drawn: Vec<String>,
    /// The key that draws the path, if one does.
    pub path_drawn: Option<String>,
}

impl Nominal {
    /// The drawn keys for a message: the first three, then how many more.
    pub fn drawn_text(&self) -> String {
        let mut keys: Vec<String> = self.drawn.iter().take(3).cloned().collect();
        if self.drawn.len() > 3 {
            keys.push(format!("{} more", self.drawn.len() - 3));
        }
        keys.join(", ")
    }
}

/// Loads `path` as [`Nominal`].
pub fn load_nominal(path: &Path) -> Result<Nominal, BatchError> {
    let t = load_template(path)?;
    Ok(Nominal {
        drawn: t.draws.iter().map(|d| d.key().to_string()).collect(),
        path_drawn: t
            .draws
            .iter()
            .find(|d| d.draws_path())
            .map(|d| d.key().to_string()),
        scenario: t.nominal,
    })
}

/// Loads a scenario template for a batch (distributions allowed).
pub fn load_template(path: &Path) -> Result<Template, BatchError> {
    Template::load(path).map_err(|source| BatchError::Scenario {
        path: path.to_path_buf(),
        source: Box::new(source),
    })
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
    fn only_trial_files_and_their_partial_twins_are_a_batchs_per_trial_files() {
        assert_eq!(trial_file("trial_0007.csv"), Some(false));
        assert_eq!(trial_file("trial_12345.csv.partial"), Some(true));
        for other in [
            "trial_.csv",
            "trial_7a.csv",
            "trials.csv",
            "notes.txt",
            "trial_0007.svg",
        ] {
            assert_eq!(trial_file(other), None, "{other}");
        }
    }

    #[test]
    fn a_journal_head_reads_as_its_batch_in_words() {
        let mut bytes = journal::frame(
            b"batch scenario=hex content=00ff seed=3 trials=40 shard=2/4 version=0.1.0+src.x",
        );
        bytes.extend(journal::frame(b"scenario,trial"));
        assert_eq!(
            journal_head_line(&bytes).as_deref(),
            Some("scenario 'hex', 40 trials, seed 3, shard 2/4")
        );
        let whole =
            journal::frame(b"batch scenario=hex content=00ff seed=3 trials=40 shard= version=v");
        assert_eq!(
            journal_head_line(&whole).as_deref(),
            Some("scenario 'hex', 40 trials, seed 3")
        );
        // A torn head is no head.
        assert_eq!(journal_head_line(&whole[..whole.len() - 3]), None);
    }

    #[test]
    fn trial_seeds_differ_between_neighbours() {
        let a: std::collections::BTreeSet<u64> = (0..1000).map(|i| trial_seed(42, i)).collect();
        assert_eq!(a.len(), 1000);
        assert_ne!(trial_seed(1, 0), trial_seed(2, 0));
    }
}
