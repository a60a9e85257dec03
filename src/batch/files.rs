//! The batch's files: `trials.csv` (one row per trial, sorted by trial), `summary.csv` (recomputed
//! from the rows), `batch.toml` (which batch this is) and, while running, `trials.journal.csv`.

use std::path::Path;

use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};

use super::Shard;
use crate::report::stats::{self, SummaryRow};
use crate::report::{csv_bytes, write_atomically};

/// Which batch a folder holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BatchMeta {
    pub scenario: String,
    pub seed: u64,
    pub trials: usize,
    #[serde(default, skip_serializing_if = "Option::is_none", with = "shard_text")]
    pub shard: Option<Shard>,
}

mod shard_text {
    use super::Shard;
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(s: &Option<Shard>, ser: S) -> Result<S::Ok, S::Error> {
        match s {
            Some(s) => ser.serialize_str(&s.to_string()),
            None => ser.serialize_none(),
        }
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<Option<Shard>, D::Error> {
        let s: Option<String> = Option::deserialize(de)?;
        s.map(|s| s.parse().map_err(serde::de::Error::custom))
            .transpose()
    }
}

/// The rows of a batch as text fields, in header order.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialTable {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    pub meta: BatchMeta,
}

impl TrialTable {
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

/// One CSV record as bytes, with its line end.
pub fn csv_line(fields: &[String]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(fields).expect("writing to memory");
    w.into_inner().expect("flushing to memory")
}

pub fn journal_header(header: &[String], meta: &BatchMeta) -> String {
    let shard = meta.shard.map(|s| s.to_string()).unwrap_or_default();
    let first = vec![
        "#batch".to_string(),
        meta.scenario.clone(),
        meta.seed.to_string(),
        meta.trials.to_string(),
        shard,
    ];
    let mut s = String::from_utf8(csv_line(&first)).expect("utf8");
    s.push_str(&String::from_utf8(csv_line(header)).expect("utf8"));
    s
}

/// Reads a journal left by an interrupted batch. Rows with the wrong number of fields (a line cut off
/// mid-write) are dropped: those trials run again.
pub fn read_journal(
    path: &Path,
    header: &[String],
    meta: &BatchMeta,
) -> anyhow::Result<Vec<Vec<String>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading '{}'", path.display()))?;
    let expect = journal_header(header, meta);
    if !text.starts_with(&expect) {
        bail!(
            "'{}' was written by a different batch (scenario, seed, trials, shard or columns differ); remove it or change --out",
            path.display()
        );
    }
    let mut rd = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(&text.as_bytes()[expect.len()..]);
    let mut rows = Vec::new();
    let complete_text = text.ends_with('\n');
    let records: Vec<_> = rd.records().collect();
    let n = records.len();
    for (k, r) in records.into_iter().enumerate() {
        let Ok(r) = r else { continue };
        // The last line counts only if it ended: a killed writer may have left half a line.
        if k + 1 == n && !complete_text {
            continue;
        }
        if r.len() == header.len() {
            rows.push(r.iter().map(String::from).collect());
        }
    }
    // A trial that was journaled twice (resumed twice) keeps its first row.
    let mut seen = std::collections::BTreeSet::new();
    rows.retain(|r: &Vec<String>| seen.insert(r[1].clone()));
    Ok(rows)
}

/// Writes `trials.csv`, `summary.csv` and `batch.toml` (each atomically).
pub fn write_outputs(dir: &Path, table: &TrialTable) -> anyhow::Result<()> {
    let mut bytes = csv_line(&table.header);
    for r in &table.rows {
        bytes.extend(csv_line(r));
    }
    write_atomically(&dir.join("trials.csv"), &bytes)?;
    write_atomically(&dir.join("summary.csv"), &csv_bytes(&summarise(table))?)?;
    write_atomically(
        &dir.join("batch.toml"),
        toml::to_string(&table.meta)?.as_bytes(),
    )?;
    Ok(())
}

/// Reads a batch folder's `trials.csv` and `batch.toml`.
pub fn read_trials(dir: &Path) -> anyhow::Result<TrialTable> {
    let meta_path = dir.join("batch.toml");
    let meta: BatchMeta = toml::from_str(
        &std::fs::read_to_string(&meta_path)
            .with_context(|| format!("reading '{}'", meta_path.display()))?,
    )
    .with_context(|| format!("parsing '{}'", meta_path.display()))?;
    let path = dir.join("trials.csv");
    let mut rd =
        csv::Reader::from_path(&path).with_context(|| format!("reading '{}'", path.display()))?;
    let header: Vec<String> = rd.headers()?.iter().map(String::from).collect();
    let mut rows = Vec::new();
    for (k, r) in rd.records().enumerate() {
        let r = r.with_context(|| format!("'{}' line {}", path.display(), k + 2))?;
        rows.push(r.iter().map(String::from).collect());
    }
    Ok(TrialTable { header, rows, meta })
}

/// Summary rows recomputed from the text of the rows, so a merged batch summarises to the same bytes.
/// `ok` (the trial ran) is a rate over all trials; every later column is summarised over the trials
/// that ran: a rate when its values are true/false, statistics when they are numbers.
pub fn summarise(table: &TrialTable) -> Vec<SummaryRow> {
    let Some(ok_col) = table.column("ok") else {
        return Vec::new();
    };
    let ok: Vec<bool> = table.rows.iter().map(|r| r[ok_col] == "true").collect();
    let mut out = vec![stats::rate("ok", &ok)];
    let first = table.column("failure").map_or(ok_col + 1, |c| c + 1);
    for (c, name) in table.header.iter().enumerate().skip(first) {
        let vals: Vec<&str> = table
            .rows
            .iter()
            .zip(&ok)
            .filter(|(_, ok)| **ok)
            .map(|(r, _)| r[c].as_str())
            .collect();
        if !vals.is_empty() && vals.iter().all(|v| *v == "true" || *v == "false") {
            out.push(stats::rate(
                name,
                &vals.iter().map(|v| *v == "true").collect::<Vec<_>>(),
            ));
        } else if let Some(nums) = vals
            .iter()
            .map(|v| {
                if v.is_empty() {
                    Some(f64::NAN)
                } else {
                    v.parse::<f64>().ok()
                }
            })
            .collect::<Option<Vec<f64>>>()
        {
            out.push(stats::numeric(name, &nums));
        }
    }
    for r in &mut out {
        r.scenario = table.meta.scenario.clone();
    }
    out
}

/// Joins shard folders into the files a single run of the whole batch writes.
pub fn merge_dirs(dirs: &[&Path], out: &Path) -> anyhow::Result<TrialTable> {
    if dirs.is_empty() {
        bail!("nothing to merge");
    }
    let tables: Vec<TrialTable> = dirs
        .iter()
        .map(|d| read_trials(d))
        .collect::<anyhow::Result<_>>()?;
    let first = &tables[0];
    let mut parts = std::collections::BTreeSet::new();
    for (t, d) in tables.iter().zip(dirs) {
        if t.header != first.header {
            bail!(
                "'{}' has other columns than '{}'",
                d.display(),
                dirs[0].display()
            );
        }
        if (&t.meta.scenario, t.meta.seed, t.meta.trials)
            != (&first.meta.scenario, first.meta.seed, first.meta.trials)
        {
            bail!(
                "'{}' is another batch (scenario {}, seed {}, {} trials) than '{}' (scenario {}, seed {}, {} trials)",
                d.display(),
                t.meta.scenario,
                t.meta.seed,
                t.meta.trials,
                dirs[0].display(),
                first.meta.scenario,
                first.meta.seed,
                first.meta.trials
            );
        }
        let Some(s) = t.meta.shard else {
            bail!("'{}' is not a shard", d.display())
        };
        if s.count != first.meta.shard.map_or(0, |f| f.count) || !parts.insert(s.part) {
            bail!(
                "'{}' (shard {s}) does not fit with the other shards",
                d.display()
            );
        }
    }
    let count = first.meta.shard.map_or(0, |s| s.count);
    if parts.len() != count {
        let missing: Vec<String> = (1..=count)
            .filter(|k| !parts.contains(k))
            .map(|k| format!("{k}/{count}"))
            .collect();
        bail!("shards missing: {}", missing.join(", "));
    }
    let mut rows: Vec<Vec<String>> = tables.iter().flat_map(|t| t.rows.iter().cloned()).collect();
    rows.sort_by_key(|r| r[1].parse::<usize>().unwrap_or(usize::MAX));
    let expected: Vec<String> = (0..first.meta.trials).map(|i| i.to_string()).collect();
    let got: Vec<String> = rows.iter().map(|r| r[1].clone()).collect();
    if got != expected {
        bail!(
            "the shards do not hold each of the {} trials exactly once (is one still running?)",
            first.meta.trials
        );
    }
    let table = TrialTable {
        header: first.header.clone(),
        rows,
        meta: BatchMeta {
            shard: None,
            ..first.meta.clone()
        },
    };
    write_outputs(out, &table)?;
    copy_loci(dirs, out)?;
    Ok(table)
}

/// Copies the shards' per-trial loci (`loci/trial_NNNN.csv`, written by `batch --loci`) into `out`.
fn copy_loci(dirs: &[&Path], out: &Path) -> anyhow::Result<()> {
    for d in dirs {
        let from = d.join("loci");
        let Ok(entries) = std::fs::read_dir(&from) else {
            continue;
        };
        for e in entries {
            let e = e.with_context(|| format!("listing '{}'", from.display()))?;
            let name = e.file_name();
            if !name.to_string_lossy().starts_with("trial_") {
                continue;
            }
            let bytes = std::fs::read(e.path())
                .with_context(|| format!("reading '{}'", e.path().display()))?;
            write_atomically(&out.join("loci").join(&name), &bytes)?;
        }
    }
    Ok(())
}
