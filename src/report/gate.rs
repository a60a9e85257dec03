//! The slip-robustness gate behind `mobipulator check`: one batch per friction level of a sweep,
//! compared with a committed baseline level by level.
//!
//! A gate file names a base scenario, the levels (each a set of dotted scenario keys and their values,
//! highest friction first), the trial count and seed, and what "works" means: a success rate at least
//! `min_success_rate` and a median path error at most `max_path_error_m`. The baseline tolerates down to
//! its lowest level from which every higher level works too; at and above that level the candidate
//! must work, and its success rate may not drop nor its path error grow beyond tolerance (`compare`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::compare::{compare, located, Evidence, Tolerances};
use crate::batch::table::{MetricKind, MetricSpec};
use crate::batch::MAX_TRIALS;
use crate::batch::{
    read_trials, read_trials_with, run_batch, BatchError, BatchSpec, TrialRunner, TrialTable,
};
use crate::scenario::sampling::Template;

/// One friction level.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Level {
    /// A short label, used for folder names (`level_<name>`).
    pub name: String,
    /// Dotted scenario keys and the values this level gives them.
    pub set: BTreeMap<String, f64>,
}

/// A gate file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GateSpec {
    /// The base scenario, relative to the gate file.
    pub(crate) scenario: PathBuf,
    /// The committed baseline folder, relative to the gate file.
    pub baseline: PathBuf,
    pub(crate) trials: usize,
    pub(crate) seed: u64,
    /// A level works when at least this fraction of trials succeed…
    pub(crate) min_success_rate: f64,
    /// …and the median of `path_error_metric` is at most this (m).
    pub(crate) max_path_error_m: f64,
    /// The metric whose median `max_path_error_m` bounds (default `max_position_deviation_m`).
    #[serde(default = "default_path_metric")]
    pub path_error_metric: String,
    #[serde(default = "default_success_metric")]
    pub(crate) success_metric: String,
    /// Tolerances for the level-by-level comparison (the `compare` tolerance schema).
    #[serde(default)]
    pub(crate) tolerances: Tolerances,
    /// The `[[level]]` tables: the friction levels, run and judged in this order.
    #[serde(rename = "level")]
    pub levels: Vec<Level>,
    /// The gate file and its text, for errors that name a level's line.
    #[serde(skip)]
    file: PathBuf,
    #[serde(skip)]
    text: String,
}

fn default_path_metric() -> String {
    "max_position_deviation_m".into()
}
fn default_success_metric() -> String {
    "success".into()
}

/// What one level showed.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LevelResult {
    pub(crate) name: String,
    pub(crate) success_rate: f64,
    pub(crate) median_path_error_m: f64,
    pub(crate) works: bool,
}

fn level_result(
    spec: &GateSpec,
    name: &str,
    t: &TrialTable,
    file: &Path,
) -> Result<LevelResult, BatchError> {
    let column = |metric: &str| {
        t.columns.metric(metric).ok_or_else(|| BatchError::Gate {
            path: file.to_path_buf(),
            message: format!("trials.csv has no metric '{metric}'"),
        })
    };
    let (sc, pe) = (
        column(&spec.success_metric)?,
        column(&spec.path_error_metric)?,
    );
    let n = t.rows.len().max(1);
    let succ = t
        .rows
        .iter()
        .filter(|r| r.metric(sc).and_then(|v| v.flag()) == Some(true))
        .count();
    let mut errs: Vec<f64> = t
        .rows
        .iter()
        .filter_map(|r| r.metric(pe).and_then(|v| v.number()))
        .filter(|v| !v.is_nan())
        .collect();
    errs.sort_by(f64::total_cmp);
    let median = if errs.is_empty() {
        f64::INFINITY
    } else {
        crate::stats::quantile(&errs, 0.5)
    };
    let rate = succ as f64 / n as f64;
    Ok(LevelResult {
        name: name.into(),
        success_rate: rate,
        median_path_error_m: median,
        works: rate >= spec.min_success_rate && median <= spec.max_path_error_m,
    })
}

/// The index of the lowest level the controller tolerates: every level down to it works.
pub(crate) fn tolerated(results: &[LevelResult]) -> Option<usize> {
    let n = results.iter().take_while(|r| r.works).count();
    n.checked_sub(1)
}

/// The outcome of a gate run.
#[derive(Debug, Clone)]
pub(crate) struct GateOutcome {
    pub(crate) candidate: Vec<LevelResult>,
    pub(crate) baseline: Vec<LevelResult>,
    /// Per level at or above the baseline's tolerated level: what went wrong, if anything.
    pub(crate) problems: Vec<String>,
    /// How many levels were judged against the baseline (those it tolerates); with none, the gate
    /// has shown nothing.
    pub(crate) compared: usize,
    /// The comparison with the baseline of each judged level, by level index.
    pub(crate) reports: Vec<(usize, crate::report::compare::Report)>,
}

impl GateSpec {
    /// Reads a gate file; returns it and the folder its paths are relative to.
    pub fn load(path: &Path) -> Result<(Self, PathBuf), BatchError> {
        let gate_error = |message: String| BatchError::Gate {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| BatchError::io("reading", path, e))?;
        let mut spec: GateSpec =
            toml::from_str(&text).map_err(|e| gate_error(e.to_string().trim().to_string()))?;
        if spec.levels.is_empty() {
            return Err(gate_error("no [[level]]".into()));
        }
        if let Some((key, problem)) = spec.invalid() {
            return Err(gate_error(located(&text, &key, &problem)));
        }
        spec.file = path.to_path_buf();
        spec.text = text;
        Ok((spec, path.parent().unwrap_or(Path::new(".")).to_path_buf()))
    }

    /// The first value that cannot be used, as its dotted key and what is wrong with it; checked
    /// before any level runs.
    fn invalid(&self) -> Option<(String, String)> {
        if !(1..=MAX_TRIALS).contains(&self.trials) {
            return Some((
                "trials".into(),
                format!(
                    "{} is not a trial count from 1 to {MAX_TRIALS}",
                    self.trials
                ),
            ));
        }
        if !(0.0..=1.0).contains(&self.min_success_rate) {
            return Some((
                "min_success_rate".into(),
                format!("{} is not a rate from 0 to 1", self.min_success_rate),
            ));
        }
        if !(self.max_path_error_m.is_finite() && self.max_path_error_m > 0.0) {
            return Some((
                "max_path_error_m".into(),
                format!(
                    "{} is not a finite length above 0 (m)",
                    self.max_path_error_m
                ),
            ));
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, level) in self.levels.iter().enumerate() {
            let key = |k: &str| format!("level[{i}].{k}");
            let folder_safe = !level.name.is_empty()
                && level
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
                && level.name != "."
                && level.name != "..";
            if !folder_safe {
                return Some((
                    key("name"),
                    format!(
                        "'{}' is not a level name (letters, digits, '.', '_' and '-': it names the \
                         folder level_<name>)",
                        level.name
                    ),
                ));
            }
            if !names.insert(level.name.as_str()) {
                return Some((
                    key("name"),
                    format!(
                        "'{}' names two levels (their batches would share a folder)",
                        level.name
                    ),
                ));
            }
            if let Some((k, v)) = level.set.iter().find(|(_, v)| !v.is_finite()) {
                return Some((key("set"), format!("'{k}' = {v} is not a finite value")));
            }
        }
        self.tolerances.invalid("tolerances.")
    }

    /// Checks, before any level runs, that the success and path-error metrics are metrics of the
    /// trials (`schema`) of the kinds they are judged as; `file` names the gate file.
    pub(crate) fn check_metrics(
        &self,
        schema: &[MetricSpec],
        file: &Path,
    ) -> Result<(), BatchError> {
        for (key, name, kind) in [
            ("success_metric", &self.success_metric, MetricKind::Flag),
            (
                "path_error_metric",
                &self.path_error_metric,
                MetricKind::Number,
            ),
        ] {
            let known = || {
                schema
                    .iter()
                    .filter(|m| m.kind == kind)
                    .map(|m| m.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            if !schema.iter().any(|m| m.name == *name && m.kind == kind) {
                return Err(BatchError::Gate {
                    path: file.to_path_buf(),
                    message: format!(
                        "key '{key}': '{name}' is not a {} metric of the trials ({})",
                        if kind == MetricKind::Flag {
                            "true/false"
                        } else {
                            "numeric"
                        },
                        known()
                    ),
                });
            }
        }
        Ok(())
    }

    /// The scenario template of one level: the base scenario with the level's keys set.
    pub(crate) fn level_template(&self, dir: &Path, level: &Level) -> Result<Template, BatchError> {
        let base = dir.join(&self.scenario);
        let scenario_error = |source| BatchError::Scenario {
            path: base.clone(),
            source: Box::new(source),
        };
        let (text, map) = crate::scenario::include::read(&base).map_err(scenario_error)?;
        let label = format!("{} (level {})", base.display(), level.name);
        // An error about a key the level sets is the level's: named at its line of the gate file.
        // Any other names the line of the file (the scenario or a base) where the key is written.
        let level_error = |e: crate::scenario::ScenarioError| {
            let key = match &e {
                crate::scenario::ScenarioError::Invalid { key, .. } => Some(key.clone()),
                _ => None,
            };
            match key.and_then(|k| level.set.get(&k).map(|v| (k, *v))) {
                Some((k, v)) => {
                    let i = self.levels.iter().position(|l| l == level).unwrap_or(0);
                    BatchError::Gate {
                        path: self.file.clone(),
                        message: located(
                            &self.text,
                            &format!("level[{i}].set"),
                            &format!(
                                "level '{}' sets '{k}' = {v}, which '{}' refuses: {}",
                                level.name,
                                base.display(),
                                map.remap(e)
                            ),
                        ),
                    }
                }
                None => scenario_error(map.remap(e)),
            }
        };
        let set: Vec<(String, f64)> = level.set.iter().map(|(k, v)| (k.clone(), *v)).collect();
        let text =
            crate::scenario::sampling::override_values(&text, &label, &set).map_err(level_error)?;
        let stem = crate::scenario::default_name(&base);
        Template::parse(&text, &label, &stem).map_err(level_error)
    }

    /// The folder of level `level` under a gate run's (or the baseline's) folder.
    pub(crate) fn level_dir(dir: &Path, level: &Level) -> PathBuf {
        dir.join(format!("level_{}", level.name))
    }

    /// Runs every level's batch into `out/level_<name>`; returns each level's table.
    pub(crate) fn run_levels(
        &self,
        dir: &Path,
        runner: &dyn TrialRunner,
        jobs: usize,
        out: &Path,
        progress: bool,
    ) -> Result<Vec<TrialTable>, BatchError> {
        self.levels
            .iter()
            .map(|level| {
                let template = self.level_template(dir, level)?;
                let bspec = BatchSpec {
                    trials: self.trials,
                    seed: self.seed,
                    jobs,
                    out: Self::level_dir(out, level),
                    resume: false,
                    shard: None,
                    progress,
                };
                run_batch(&template, runner, &bspec)?;
                read_trials_with(&bspec.out, &runner.metrics())
            })
            .collect()
    }
}

/// Runs every level into `out/level_<name>`, then judges it against the baseline.
pub(crate) fn run_gate(
    spec: &GateSpec,
    dir: &Path,
    runner: &dyn TrialRunner,
    jobs: usize,
    out: &Path,
    progress: bool,
) -> Result<GateOutcome, BatchError> {
    let base_dir = dir.join(&spec.baseline);
    // Before the sweep runs: a baseline of other trials or another seed cannot judge this run.
    for level in &spec.levels {
        let bdir = GateSpec::level_dir(&base_dir, level);
        let meta = crate::batch::load_identity(&bdir).map_err(|e| BatchError::Gate {
            path: bdir.clone(),
            message: format!(
                "reading the baseline of level '{}' (run `check --update-baseline` once): {e}",
                level.name
            ),
        })?;
        if meta.trials != spec.trials || meta.seed != spec.seed {
            return Err(BatchError::Gate {
                path: bdir.clone(),
                message: format!(
                    "the baseline of level '{}' holds {} trials of seed {}, the gate file asks for \
                     {} trials of seed {}: restore trials and seed, or review a run and make it \
                     the baseline (`check --update-baseline`)",
                    level.name, meta.trials, meta.seed, spec.trials, spec.seed
                ),
            });
        }
    }
    let tables = spec.run_levels(dir, runner, jobs, out, progress)?;
    let mut candidate = Vec::new();
    let mut baseline = Vec::new();
    let mut base_tables = Vec::new();
    for (level, t) in spec.levels.iter().zip(&tables) {
        let cdir = GateSpec::level_dir(out, level);
        candidate.push(level_result(spec, &level.name, t, &cdir)?);
        let bdir = GateSpec::level_dir(&base_dir, level);
        let b = read_trials(&bdir).map_err(|e| BatchError::Gate {
            path: bdir.clone(),
            message: format!(
                "reading the baseline of level '{}' (run `check --update-baseline` once): {e}",
                level.name
            ),
        })?;
        baseline.push(level_result(spec, &level.name, &b, &bdir)?);
        base_tables.push((bdir, b));
    }
    let mut problems = Vec::new();
    let mut reports = Vec::new();
    let upto = tolerated(&baseline).map_or(0, |i| i + 1);
    for (i, level) in spec.levels.iter().enumerate().take(upto) {
        let c = &candidate[i];
        if !c.works {
            problems.push(format!(
                "level {}: no longer works (success {:.2} < {:.2} or median path error {:.4} m > {:.4} m)",
                level.name, c.success_rate, spec.min_success_rate, c.median_path_error_m, spec.max_path_error_m
            ));
        }
        let (bdir, b) = &base_tables[i];
        let b = Evidence::from_table(&bdir.join("trials.csv").display().to_string(), b);
        let cand = Evidence::from_table(
            &GateSpec::level_dir(out, level)
                .join("trials.csv")
                .display()
                .to_string(),
            &tables[i],
        );
        let report = compare(&b, &cand, &spec.tolerances).map_err(|e| BatchError::Gate {
            path: bdir.clone(),
            message: format!("comparing level '{}': {e}", level.name),
        })?;
        for r in report.rows.iter().filter(|r| r.verdict == "regression") {
            if r.metric == spec.success_metric || r.metric == spec.path_error_metric {
                problems.push(format!(
                    "level {}: {} regressed from {:.4} to {:.4} ({}: {})",
                    level.name, r.metric, r.base, r.candidate, r.test, r.evidence
                ));
            }
        }
        reports.push((i, report));
    }
    Ok(GateOutcome {
        candidate,
        baseline,
        problems,
        compared: upto,
        reports,
    })
}

/// Copies a gate run's level folders into the baseline folder; returns each file written.
///
/// All or nothing: every file is read first, the new baseline is put together in a staging folder
/// beside the old one (`.<name>.partial`, starting as a copy of it, so files the gate does not
/// write are kept), and only then swapped in by two renames. An interruption before the swap
/// leaves the old baseline as it was; the next update clears what it left.
pub(crate) fn update_baseline(
    spec: &GateSpec,
    dir: &Path,
    out: &Path,
) -> Result<Vec<PathBuf>, BatchError> {
    const FILES: [&str; 3] = ["trials.csv", "summary.csv", "batch.toml"];
    let base_dir = dir.join(&spec.baseline);
    let mut new_files = Vec::new();
    for level in &spec.levels {
        let from = GateSpec::level_dir(out, level);
        for f in FILES {
            let src = from.join(f);
            let bytes = std::fs::read(&src).map_err(|e| BatchError::io("reading", &src, e))?;
            new_files.push((GateSpec::level_dir(Path::new(""), level).join(f), bytes));
        }
    }
    let name = base_dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "baseline".into());
    let staging = base_dir.with_file_name(format!(".{name}.partial"));
    let old = base_dir.with_file_name(format!(".{name}.old"));
    for leftover in [&staging, &old] {
        if leftover.exists() {
            std::fs::remove_dir_all(leftover)
                .map_err(|e| BatchError::io("removing", leftover, e))?;
        }
    }
    if base_dir.is_dir() {
        copy_tree(&base_dir, &staging)?;
    } else {
        std::fs::create_dir_all(&staging)
            .map_err(|e| BatchError::io("creating folder", &staging, e))?;
    }
    for (rel, bytes) in &new_files {
        crate::files::write_atomically(&staging.join(rel), bytes)?;
    }
    if base_dir.exists() {
        std::fs::rename(&base_dir, &old).map_err(|e| BatchError::io("renaming", &base_dir, e))?;
    }
    std::fs::rename(&staging, &base_dir)
        .map_err(|e| BatchError::io("renaming into place", &base_dir, e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| BatchError::io("removing", &old, e))?;
    }
    Ok(new_files
        .into_iter()
        .map(|(rel, _)| base_dir.join(rel))
        .collect())
}

/// Copies folder `from` (files and sub-folders) to `to`.
fn copy_tree(from: &Path, to: &Path) -> Result<(), BatchError> {
    std::fs::create_dir_all(to).map_err(|e| BatchError::io("creating folder", to, e))?;
    let entries = std::fs::read_dir(from).map_err(|e| BatchError::io("listing", from, e))?;
    for e in entries {
        let e = e.map_err(|e| BatchError::io("listing", from, e))?;
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if src.is_dir() {
            copy_tree(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst).map_err(|e| BatchError::io("copying", &src, e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lr(works: bool) -> LevelResult {
        LevelResult {
            name: String::new(),
            success_rate: 0.0,
            median_path_error_m: 0.0,
            works,
        }
    }

    #[test]
    fn tolerated_level_is_the_last_of_the_working_run_from_the_top() {
        assert_eq!(
            tolerated(&[lr(true), lr(true), lr(false), lr(true)]),
            Some(1)
        );
        assert_eq!(tolerated(&[lr(false), lr(true)]), None);
        assert_eq!(tolerated(&[lr(true)]), Some(0));
    }

    fn spec(levels: &[&str]) -> GateSpec {
        let mut text = String::from(
            "scenario = \"s.toml\"\nbaseline = \"base\"\ntrials = 2\nseed = 1\n\
             min_success_rate = 0.5\nmax_path_error_m = 0.1\n",
        );
        for l in levels {
            text.push_str(&format!("[[level]]\nname = \"{l}\"\nset = {{}}\n"));
        }
        toml::from_str(&text).unwrap()
    }

    fn write_level(dir: &Path, level: &str, tag: &str, files: &[&str]) {
        let d = dir.join(format!("level_{level}"));
        std::fs::create_dir_all(&d).unwrap();
        for f in files {
            std::fs::write(d.join(f), format!("{tag} {f}")).unwrap();
        }
    }

    #[test]
    fn a_baseline_update_is_all_or_nothing_and_keeps_files_the_gate_does_not_write() {
        let d = tempfile::tempdir().unwrap();
        let spec = spec(&["a", "b"]);
        let all = ["trials.csv", "summary.csv", "batch.toml"];
        let base = d.path().join("base");
        for l in ["a", "b"] {
            write_level(&base, l, "old", &all);
        }
        std::fs::write(base.join("README.md"), "kept").unwrap();
        // A run whose second level lacks a file: nothing of the baseline changes.
        let run = d.path().join("run");
        write_level(&run, "a", "new", &all);
        write_level(&run, "b", "new", &all[..2]);
        let e = update_baseline(&spec, d.path(), &run).unwrap_err();
        assert!(e.to_string().contains("batch.toml"), "{e}");
        for l in ["a", "b"] {
            for f in all {
                let got = std::fs::read_to_string(base.join(format!("level_{l}")).join(f));
                assert_eq!(got.unwrap(), format!("old {f}"));
            }
        }
        // A whole run replaces every level's files, keeps the others and leaves no staging folder.
        write_level(&run, "b", "new", &all);
        let written = update_baseline(&spec, d.path(), &run).unwrap();
        assert_eq!(written.len(), 6);
        for p in &written {
            let f = p.file_name().unwrap().to_string_lossy();
            assert_eq!(std::fs::read_to_string(p).unwrap(), format!("new {f}"));
        }
        assert_eq!(
            std::fs::read_to_string(base.join("README.md")).unwrap(),
            "kept"
        );
        let names: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.starts_with(".base")), "{names:?}");
        // A staging folder left by an interrupted update is cleared by the next one.
        std::fs::create_dir_all(d.path().join(".base.partial/level_a")).unwrap();
        std::fs::write(d.path().join(".base.partial/level_a/stale.csv"), "x").unwrap();
        update_baseline(&spec, d.path(), &run).unwrap();
        assert!(!d.path().join(".base.partial").exists());
        assert!(!base.join("level_a/stale.csv").exists());
    }

    #[test]
    fn level_names_must_be_distinct_folder_names() {
        assert_eq!(spec(&["a", "b"]).invalid(), None);
        let (key, why) = spec(&["a", "a"]).invalid().unwrap();
        assert_eq!(key, "level[1].name");
        assert!(why.contains("names two levels"), "{why}");
        for bad in ["", "..", "a/b", "x y"] {
            let (key, _) = spec(&["ok", bad]).invalid().unwrap();
            assert_eq!(key, "level[1].name", "{bad:?}");
        }
    }
}
