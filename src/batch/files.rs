//! The batch's files: `trials.csv` (one row per trial, sorted by trial), `summary.csv` (recomputed
//! from the rows), `batch.toml` (which batch this is) and, while running, `trials.journal.csv`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::summary::SummaryBuilder;
use super::table::{Columns, MetricSpec, TrialReader, TrialRow, TrialWriter};
use super::{trials, BatchError, Shard};
use crate::files::{csv_bytes, write_atomically, AtomicFile};
use crate::scenario::sampling::Template;
use crate::scenario::ScenarioError;

/// The harness version a batch (and a calibration) records, since its results depend on it: the
/// package version and the fingerprint of the crate's source and lock file (`build.rs`), so code
/// that changed without a version bump is another harness.
pub const HARNESS_VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    "+src.",
    env!("MOBIPULATOR_SOURCE_HASH")
);

/// Which batch a folder holds (`batch.toml`): its identity is the fingerprint of its fully resolved
/// scenario content (after `base` files and any gate level's values), its seed, trial count and the
/// harness version. `--resume` and `merge` accept only folders of the same identity.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BatchMeta {
    /// The scenario's name.
    pub scenario: String,
    pub(crate) seed: u64,
    pub(crate) trials: usize,
    #[serde(default, skip_serializing_if = "Option::is_none", with = "shard_text")]
    pub(crate) shard: Option<Shard>,
    /// The harness version that ran the batch.
    #[serde(default)]
    pub(crate) version: String,
    /// The scenario file the batch was loaded from, when it came from one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) scenario_file: Option<String>,
    /// FNV-1a 64 fingerprint of `content` (16 hex digits).
    #[serde(default)]
    pub(crate) content_hash: String,
    /// The scenario text the batch ran, `base` files joined in.
    #[serde(default)]
    pub(crate) content: String,
}

impl BatchMeta {
    /// The identity of a batch of `trials` trials of `template` with batch seed `seed`.
    pub(crate) fn new(template: &Template, seed: u64, trials: usize, shard: Option<Shard>) -> Self {
        let content = template.resolved_text().to_string();
        Self {
            scenario: template.nominal.name.clone(),
            seed,
            trials,
            shard,
            version: HARNESS_VERSION.to_string(),
            scenario_file: template
                .nominal
                .source
                .as_ref()
                .map(|p| p.display().to_string()),
            content_hash: format!("{:016x}", super::fingerprint(content.as_bytes())),
            content,
        }
    }

    /// What makes two folders hold the same batch (shard and source path aside).
    fn identity(&self) -> (&str, &str, u64, usize, &str) {
        (
            &self.scenario,
            &self.content_hash,
            self.seed,
            self.trials,
            &self.version,
        )
    }

    /// Whether `other` is (a slice of) the same batch.
    pub(crate) fn same_batch(&self, other: &BatchMeta) -> bool {
        self.identity() == other.identity()
    }

    /// How `other` differs from this batch, in words (empty when it is the same batch).
    pub(crate) fn differences(&self, other: &BatchMeta) -> Vec<String> {
        let mut d = Vec::new();
        if self.scenario != other.scenario {
            d.push(format!(
                "scenario '{}' vs '{}'",
                self.scenario, other.scenario
            ));
        }
        if self.content_hash != other.content_hash {
            d.push(format!(
                "scenario content {} vs {}",
                or_none(&self.content_hash),
                or_none(&other.content_hash)
            ));
        }
        if self.seed != other.seed {
            d.push(format!("seed {} vs {}", self.seed, other.seed));
        }
        if self.trials != other.trials {
            d.push(format!("{} vs {} trials", self.trials, other.trials));
        }
        if self.version != other.version {
            d.push(format!(
                "harness version {} vs {}",
                or_none(&self.version),
                or_none(&other.version)
            ));
        }
        d
    }

    /// The scenario template the batch ran, rebuilt from its recorded content (for replaying a
    /// trial with [`super::draw_trial`]).
    pub fn template(&self) -> Result<Template, ScenarioError> {
        let file = self
            .scenario_file
            .clone()
            .unwrap_or_else(|| format!("{} (batch.toml)", self.scenario));
        // Where the scenario file still joins to the recorded content, errors name the lines of
        // it and its bases, as the batch's own rows do; otherwise the lines of the recorded
        // (joined) content, said so.
        if let Some(Ok((text, map))) = self
            .scenario_file
            .as_ref()
            .map(|f| crate::scenario::include::read(std::path::Path::new(f)))
        {
            if text == self.content {
                return Template::parse_mapped(&self.content, &file, &self.scenario, map);
            }
        }
        let file = match &self.scenario_file {
            Some(f) => format!("{f} (as batch.toml records it, bases joined)"),
            None => file,
        };
        Template::parse(&self.content, &file, &self.scenario)
    }
}

fn or_none(s: &str) -> &str {
    if s.is_empty() {
        "(not recorded)"
    } else {
        s
    }
}

mod shard_text {
    use super::Shard;
    use serde::{Deserialize, Deserializer, Serializer};
    pub(crate) fn serialize<S: Serializer>(s: &Option<Shard>, ser: S) -> Result<S::Ok, S::Error> {
        match s {
            Some(s) => ser.serialize_str(&s.to_string()),
            None => ser.serialize_none(),
        }
    }
    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<Option<Shard>, D::Error> {
        let s: Option<String> = Option::deserialize(de)?;
        s.map(|s| s.parse().map_err(serde::de::Error::custom))
            .transpose()
    }
}

/// A batch's trials in memory, sorted by trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialTable {
    pub(crate) meta: BatchMeta,
    pub(crate) columns: Columns,
    /// One row per trial that was run, in trial order.
    pub rows: Vec<TrialRow>,
}

impl TrialTable {
    /// How many trials ran (`ok`).
    pub fn ran(&self) -> usize {
        self.rows.iter().filter(|r| r.ok()).count()
    }
}

/// Reads a folder's `batch.toml`: the identity of the batch it holds.
pub fn load_identity(dir: &Path) -> Result<BatchMeta, BatchError> {
    let path = dir.join("batch.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| BatchError::io("reading", &path, e))?;
    toml::from_str(&text).map_err(|e| BatchError::Meta {
        path,
        message: e.to_string().trim().to_string(),
    })
}

/// Writes `summary.csv` and `batch.toml` (each atomically), after `trials.csv`.
pub(crate) fn write_summary_and_meta(
    dir: &Path,
    summary: Vec<crate::stats::SummaryRow>,
    meta: &BatchMeta,
) -> Result<(), BatchError> {
    write_atomically(&dir.join("summary.csv"), &csv_bytes(&summary)?)?;
    write_meta(dir, meta)
}

fn write_meta(dir: &Path, meta: &BatchMeta) -> Result<(), BatchError> {
    let text = toml::to_string(meta).map_err(|e| BatchError::Meta {
        path: dir.join("batch.toml"),
        message: e.to_string(),
    })?;
    Ok(write_atomically(&dir.join("batch.toml"), text.as_bytes())?)
}

/// Opens a folder's `trials.csv` as a stream of rows typed by `schema`.
pub(crate) fn open_trials(
    dir: &Path,
    schema: &[MetricSpec],
) -> Result<TrialReader<std::fs::File>, BatchError> {
    Ok(TrialReader::open(&dir.join("trials.csv"), schema)?)
}

/// Reads a batch folder's `trials.csv` (typed by the loop trial's metrics) and `batch.toml`.
pub fn read_trials(dir: &Path) -> Result<TrialTable, BatchError> {
    read_trials_with(dir, &trials::metric_schema())
}

/// Reads a batch folder whose metrics are `schema`.
pub(crate) fn read_trials_with(
    dir: &Path,
    schema: &[MetricSpec],
) -> Result<TrialTable, BatchError> {
    let meta = load_identity(dir)?;
    let rd = open_trials(dir, schema)?;
    let columns = rd.columns().clone();
    let rows = rd.collect::<Result<Vec<_>, _>>()?;
    Ok(TrialTable {
        meta,
        columns,
        rows,
    })
}

/// Joins shard folders into the files a single run of the whole batch writes, streaming: the
/// shards' rows (each shard sorted by trial) are merged in trial order straight into `trials.csv`
/// and the summary, never held in memory. Returns the merged batch's identity and trial count.
pub fn merge_dirs(dirs: &[&Path], out: &Path) -> Result<(BatchMeta, usize), BatchError> {
    merge_dirs_with(dirs, out, &trials::metric_schema())
}

/// Checks that `dirs` are the shards of one batch, each once and none missing, without reading
/// their trials or writing anything; returns their identities in the order given.
pub fn check_shards(dirs: &[&Path]) -> Result<Vec<BatchMeta>, BatchError> {
    let merge_error = |m: String| BatchError::Merge(m);
    if dirs.is_empty() {
        return Err(merge_error("nothing to merge".into()));
    }
    let metas: Vec<BatchMeta> = dirs
        .iter()
        .map(|d| load_identity(d))
        .collect::<Result<_, _>>()?;
    let first = &metas[0];
    let mut parts = std::collections::BTreeMap::new();
    for (m, d) in metas.iter().zip(dirs) {
        if !first.same_batch(m) {
            return Err(merge_error(format!(
                "'{}' is another batch than '{}' ({})",
                d.display(),
                dirs[0].display(),
                first.differences(m).join(", ")
            )));
        }
        let Some(s) = m.shard else {
            return Err(merge_error(format!("'{}' is not a shard", d.display())));
        };
        if s.count != first.shard.map_or(0, |f| f.count) {
            return Err(merge_error(format!(
                "'{}' (shard {s}) does not fit with the other shards",
                d.display()
            )));
        }
        // The same shard given twice (the same folder, or two runs of one shard).
        if let Some(other) = parts.insert(s.part, *d) {
            return Err(merge_error(format!(
                "'{}' and '{}' are both shard {s}: give each shard once",
                other.display(),
                d.display()
            )));
        }
    }
    let count = first.shard.map_or(0, |s| s.count);
    if parts.len() != count {
        let missing: Vec<String> = (1..=count)
            .filter(|k| !parts.contains_key(k))
            .map(|k| format!("{k}/{count}"))
            .collect();
        return Err(merge_error(format!(
            "shards missing: {}",
            missing.join(", ")
        )));
    }
    Ok(metas)
}

/// [`merge_dirs`] for shards whose metrics are `schema`.
pub(crate) fn merge_dirs_with(
    dirs: &[&Path],
    out: &Path,
    schema: &[MetricSpec],
) -> Result<(BatchMeta, usize), BatchError> {
    let merge_error = |m: String| BatchError::Merge(m);
    if dirs.is_empty() {
        return Err(merge_error("nothing to merge".into()));
    }
    let shards: Vec<(&str, &Path)> = dirs.iter().map(|d| ("the shard", *d)).collect();
    crate::files::refuse_overwriting_inputs("--out", out, &shards)?;
    let metas = check_shards(dirs)?;
    let first = &metas[0];
    let count = first.shard.map_or(0, |s| s.count);
    let mut readers = dirs
        .iter()
        .map(|d| open_trials(d, schema))
        .collect::<Result<Vec<_>, _>>()?;
    let columns = readers[0].columns().clone();
    for (r, d) in readers.iter().zip(dirs) {
        if *r.columns() != columns {
            return Err(merge_error(format!(
                "'{}' has other columns than '{}'",
                d.display(),
                dirs[0].display()
            )));
        }
    }
    // Shard K of N holds the trials with index % N == K − 1, so trial i is the next row of the
    // shard of part i % N + 1: a round robin over the shards in part order, no search.
    let mut by_part: Vec<Option<usize>> = vec![None; count];
    for (k, m) in metas.iter().enumerate() {
        by_part[m.shard.map_or(0, |s| s.part - 1)] = Some(k);
    }
    let writer = TrialWriter::new(columns.clone());
    let mut file = AtomicFile::create(&out.join("trials.csv"))?;
    file.write_all(&writer.header())?;
    let mut summary = SummaryBuilder::new(&columns);
    let incomplete = || {
        merge_error(format!(
            "the shards do not hold each of the {} trials exactly once (is one still running?)",
            first.trials
        ))
    };
    for i in 0..first.trials {
        let k = by_part[i % count].ok_or_else(incomplete)?;
        let row = readers[k].next().ok_or_else(incomplete)??;
        if row.trial != i {
            return Err(incomplete());
        }
        file.write_all(&writer.row(&row))?;
        summary.push(&row);
    }
    if readers.iter_mut().any(|r| r.next().is_some()) {
        return Err(incomplete());
    }
    file.commit()?;
    let summary = summary.finish(&first.scenario);
    write_atomically(&out.join("summary.csv"), &csv_bytes(&summary)?)?;
    let meta = BatchMeta {
        shard: None,
        ..first.clone()
    };
    write_meta(out, &meta)?;
    copy_per_trial(dirs, &metas, out)?;
    Ok((meta, first.trials))
}

/// Copies the shards' per-trial files (`loci/trial_NNNN.csv`, `trajectories/trial_NNNN.csv`) into
/// `out`: only those of trials the shard holds (a file left in a shard's folder by another batch,
/// or a `.partial` one of an interrupted write, is not this batch's).
fn copy_per_trial(dirs: &[&Path], metas: &[BatchMeta], out: &Path) -> Result<(), BatchError> {
    for folder in super::TRIAL_FOLDERS {
        copy_folder(dirs, metas, out, folder)?;
    }
    Ok(())
}

fn copy_folder(
    dirs: &[&Path],
    metas: &[BatchMeta],
    out: &Path,
    folder: &str,
) -> Result<(), BatchError> {
    for (d, meta) in dirs.iter().zip(metas) {
        let from = d.join(folder);
        let Ok(entries) = std::fs::read_dir(&from) else {
            continue;
        };
        let holds = |trial: usize| trial < meta.trials && meta.shard.is_none_or(|s| s.holds(trial));
        for e in entries {
            let e = e.map_err(|e| BatchError::io("listing", &from, e))?;
            let name = e.file_name();
            let trial = name
                .to_str()
                .and_then(|n| n.strip_prefix("trial_"))
                .and_then(|n| n.strip_suffix(".csv"))
                .and_then(|n| n.parse::<usize>().ok());
            if !trial.is_some_and(holds) {
                continue;
            }
            let path: PathBuf = e.path();
            let bytes = std::fs::read(&path).map_err(|e| BatchError::io("reading", &path, e))?;
            write_atomically(&out.join(folder).join(&name), &bytes)?;
        }
    }
    Ok(())
}
