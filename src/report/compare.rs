//! `compare`: two batches side by side, metric by metric, with a verdict under a tolerance.
//!
//! Success rates are compared with Fisher's exact test (one-sided: is the candidate's rate lower?);
//! continuous metrics with a bootstrap 95 % interval on the difference of medians when both sides have
//! their trial rows, and by the medians alone (said so in the output) when one side is a summary.
//! A metric regresses when it got worse by more than its tolerance *and* the evidence says so.
//!
//! Not here: reading arguments or printing (the `cli`), running batches.

use std::collections::BTreeMap;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::batch::table::{Columns, MetricKind, TableError, TrialReader, TrialRow, Value};
use crate::batch::trials::metric_schema;
use crate::batch::TrialTable;
use crate::files::FileError;
use crate::stats::{fisher_lower, quantile, wilson};

#[derive(Debug, Error)]
/// Why two batches could not be compared.
pub(crate) enum CompareError {
    #[error("cannot read '{file}': {message}")]
    Read { file: String, message: String },
    #[error("'{file}' is neither a trials.csv (no 'trial' column) nor a summary.csv (no 'metric' column)")]
    UnknownFile { file: String },
    #[error("'{file}' line {line}, column '{column}': '{value}' is not {expected}")]
    NotNumeric {
        file: String,
        line: usize,
        column: String,
        value: String,
        expected: &'static str,
    },
    #[error("'{file}' line {line}: {message}")]
    Inconsistent {
        file: String,
        line: usize,
        message: String,
    },
    #[error(transparent)]
    Table(#[from] TableError),
    #[error(transparent)]
    File(#[from] FileError),
    #[error("rendering the report: {0}")]
    Render(String),
    #[error(
        "the tolerances name metric '{metric}', which the batches do not have (metrics: {known})"
    )]
    UnknownToleranceMetric { metric: String, known: String },
    #[error("'{file}' has no column '{column}'")]
    MissingColumn { file: String, column: String },
    #[error(
        "the files are from different scenarios: '{base}' in {base_file}, '{cand}' in {cand_file}"
    )]
    DifferentScenarios {
        base: String,
        cand: String,
        base_file: String,
        cand_file: String,
    },
    #[error("metric '{metric}' is in {has} but not in {lacks}")]
    MissingMetric {
        metric: String,
        has: String,
        lacks: String,
    },
    #[error("tolerance file '{file}': {message}")]
    Tolerances { file: String, message: String },
    #[error("the tolerance of '{metric}' sets '{key}', which does not apply to {kind}")]
    ToleranceKind {
        metric: String,
        key: &'static str,
        kind: &'static str,
    },
    #[error("the {side} '{file}' holds no trials: nothing to compare")]
    Empty { side: &'static str, file: String },
    #[error("'{file}' line {line}: {message}")]
    Repeated {
        file: String,
        line: usize,
        message: String,
    },
}

/// Which way is better for a metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum Direction {
    LowerIsBetter,
    HigherIsBetter,
    /// Reported, never a regression.
    Ignore,
}

/// Tolerance of one metric; every field optional, falling back to `[defaults]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Tolerance {
    /// May get worse by this much (metric units).
    pub(crate) absolute: Option<f64>,
    /// Or by this fraction of the base value, whichever allows more.
    pub(crate) relative: Option<f64>,
    /// For rates: may drop by this much (0–1).
    pub(crate) rate_drop: Option<f64>,
    pub(crate) direction: Option<Direction>,
}

/// The tolerance file: `[defaults]` and `[metrics.NAME]` tables.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct Tolerances {
    pub(crate) defaults: Tolerance,
    /// Significance level of the tests (default 0.05).
    pub(crate) significance: Option<f64>,
    pub(crate) metrics: BTreeMap<String, Tolerance>,
}

impl Tolerances {
    /// Reads a tolerance file; unknown keys and values out of range are refused with the file,
    /// line, key and value named.
    pub(crate) fn load(path: &Path) -> Result<Self, CompareError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| CompareError::Read {
            file: file.clone(),
            message: e.to_string(),
        })?;
        let tol: Self = toml::from_str(&text).map_err(|e| CompareError::Tolerances {
            file: file.clone(),
            message: e.to_string().trim().to_string(),
        })?;
        match tol.invalid("") {
            Some((key, problem)) => Err(CompareError::Tolerances {
                file,
                message: located(&text, &key, &problem),
            }),
            None => Ok(tol),
        }
    }

    /// The first value out of range, as its dotted key (under `prefix`, e.g. `"tolerances."`) and
    /// what is wrong with it: `absolute` and `relative` finite and 0 or more, `rate_drop` within
    /// 0–1, `significance` strictly between 0 and 1.
    pub(crate) fn invalid(&self, prefix: &str) -> Option<(String, String)> {
        let mut tables = vec![("defaults".to_string(), &self.defaults)];
        tables.extend(
            self.metrics
                .iter()
                .map(|(k, t)| (format!("metrics.{k}"), t)),
        );
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        let rate = |v: f64| (0.0..=1.0).contains(&v);
        for (table, t) in tables {
            type Rule<'a> = (&'a str, Option<f64>, &'a dyn Fn(f64) -> bool, &'a str);
            let fields: [Rule; 3] = [
                (
                    "absolute",
                    t.absolute,
                    &non_negative,
                    "a finite number, 0 or more",
                ),
                (
                    "relative",
                    t.relative,
                    &non_negative,
                    "a finite fraction, 0 or more",
                ),
                (
                    "rate_drop",
                    t.rate_drop,
                    &rate,
                    "a drop in rate from 0 to 1",
                ),
            ];
            for (field, v, ok, rule) in fields {
                if let Some(v) = v.filter(|v| !ok(*v)) {
                    return Some((
                        format!("{prefix}{table}.{field}"),
                        format!("{v} is not {rule}"),
                    ));
                }
            }
        }
        match self.significance {
            Some(a) if !(a > 0.0 && a < 1.0) => Some((
                format!("{prefix}significance"),
                format!("{a} is not a significance level strictly between 0 and 1"),
            )),
            _ => None,
        }
    }

    fn for_metric(&self, name: &str, is_rate: bool) -> (f64, f64, f64, Direction) {
        let m = self.metrics.get(name).copied().unwrap_or_default();
        let d = self.defaults;
        let direction = m.direction.or(d.direction).unwrap_or(if is_rate {
            Direction::HigherIsBetter
        } else {
            Direction::LowerIsBetter
        });
        // Defaults: a continuous metric may get 10 % worse (and always by 1e-9, a floor below which
        // differences are rounding), a rate may not drop at all beyond what the test calls noise.
        (
            m.absolute.or(d.absolute).unwrap_or(1e-9),
            m.relative.or(d.relative).unwrap_or(0.10),
            m.rate_drop.or(d.rate_drop).unwrap_or(0.0),
            direction,
        )
    }
}

/// `problem` with the key it is about, and the key's line in `text` when it is written there.
pub(crate) fn located(text: &str, key: &str, problem: &str) -> String {
    match crate::scenario::locate::key_position(text, key) {
        Some((line, _)) => format!("line {line}: key '{key}': {problem}"),
        None => format!("key '{key}': {problem}"),
    }
}

/// One side's data for a metric.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Data {
    Rate {
        successes: usize,
        n: usize,
    },
    Values(Vec<f64>),
    /// From a summary.csv: the median and count only.
    Median {
        median: f64,
        n: usize,
    },
}

/// A batch as compare sees it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Evidence {
    pub(crate) file: String,
    pub(crate) scenario: String,
    pub(crate) seeds: String,
    pub(crate) trials: usize,
    pub(crate) metrics: Vec<(String, Data)>,
}

impl Evidence {
    /// The evidence of a trial table: `ok` as a rate over all trials, each flag as a rate and each
    /// number as its values over the trials that ran. Labels and drawn inputs are not results.
    pub(crate) fn from_trials<I, E>(file: &str, columns: &Columns, rows: I) -> Result<Self, E>
    where
        I: IntoIterator<Item = Result<TrialRow, E>>,
    {
        let m = columns.metrics.len();
        let mut flags: Vec<(usize, usize)> = vec![(0, 0); m];
        let mut numbers: Vec<Vec<f64>> = vec![Vec::new(); m];
        let (mut trials, mut ran) = (0, 0);
        let mut first: Option<(String, u64)> = None;
        for row in rows {
            let row = row?;
            trials += 1;
            first.get_or_insert_with(|| (row.scenario.clone(), row.seed));
            if !row.ok() {
                continue;
            }
            ran += 1;
            for (k, v) in row.metrics.iter().enumerate() {
                match v {
                    Value::Flag(b) => {
                        flags[k].0 += usize::from(*b);
                        flags[k].1 += 1;
                    }
                    Value::Number(x) => numbers[k].push(*x),
                    Value::Label(_) => {}
                }
            }
        }
        let mut metrics = vec![(
            "ok".to_string(),
            Data::Rate {
                successes: ran,
                n: trials,
            },
        )];
        for (k, spec) in columns.metrics.iter().enumerate() {
            match spec.kind {
                MetricKind::Flag => metrics.push((
                    spec.name.clone(),
                    Data::Rate {
                        successes: flags[k].0,
                        n: flags[k].1,
                    },
                )),
                MetricKind::Number => metrics.push((
                    spec.name.clone(),
                    Data::Values(std::mem::take(&mut numbers[k])),
                )),
                MetricKind::Label => {}
            }
        }
        let (scenario, seed) = first.unwrap_or_default();
        Ok(Self {
            file: file.to_string(),
            scenario,
            seeds: if trials > 0 {
                format!("trial seeds from {seed}…")
            } else {
                String::new()
            },
            trials,
            metrics,
        })
    }

    /// The evidence of a batch in memory.
    pub(crate) fn from_table(file: &str, table: &TrialTable) -> Self {
        Self::from_trials::<_, std::convert::Infallible>(
            file,
            &table.columns,
            table.rows.iter().cloned().map(Ok),
        )
        .unwrap_or_else(|e| match e {})
    }
}

/// Loads a batch folder (its trials.csv), a trials.csv or a summary.csv; the trial rows are typed
/// by the loop trial's metrics and streamed, a summary's rows are taken for what they say.
pub(crate) fn load(path: &Path) -> Result<Evidence, CompareError> {
    let path = if path.is_dir() {
        path.join("trials.csv")
    } else {
        path.to_path_buf()
    };
    let file = path.display().to_string();
    let read_error = |e: &dyn std::fmt::Display| CompareError::Read {
        file: file.clone(),
        message: e.to_string(),
    };
    let header: Vec<String> = csv::Reader::from_path(&path)
        .and_then(|mut rd| rd.headers().map(|h| h.iter().map(String::from).collect()))
        .map_err(|e| read_error(&e))?;
    if header.iter().any(|h| h == "trial") {
        let rd = TrialReader::open(&path, &metric_schema())?;
        let columns = rd.columns().clone();
        return Ok(Evidence::from_trials(&file, &columns, rd)?);
    }
    if !header.iter().any(|h| h == "metric") {
        return Err(CompareError::UnknownFile { file });
    }
    load_summary(&path, &file, &header)
}

/// A summary.csv as evidence: rates for rows with successes, medians for the others; rows that are
/// not metrics of the loop trial (the drawn inputs) are left out.
fn load_summary(path: &Path, file: &str, header: &[String]) -> Result<Evidence, CompareError> {
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| CompareError::MissingColumn {
                file: file.to_string(),
                column: name.to_string(),
            })
    };
    let (sc, m, n, med, succ) = (
        col("scenario")?,
        col("metric")?,
        col("n")?,
        col("median")?,
        col("successes")?,
    );
    let bad = |line: usize, c: usize, v: &str, expected: &'static str| CompareError::NotNumeric {
        file: file.to_string(),
        line,
        column: header[c].clone(),
        value: v.to_string(),
        expected,
    };
    let count = |line: usize, c: usize, v: &str| -> Result<usize, CompareError> {
        v.parse::<usize>()
            .map_err(|_| bad(line, c, v, "a count (a whole number, 0 or more)"))
    };
    let known: std::collections::BTreeSet<String> = metric_schema()
        .into_iter()
        .filter(|m| m.kind != MetricKind::Label)
        .map(|m| m.name)
        .collect();
    let mut rd = csv::Reader::from_path(path).map_err(|e| CompareError::Read {
        file: file.to_string(),
        message: e.to_string(),
    })?;
    let mut metrics = Vec::new();
    let (mut trials, mut scenario) = (0, None::<String>);
    let mut seen = std::collections::BTreeSet::new();
    for r in rd.records() {
        let r = r.map_err(|e| CompareError::Read {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let line = r.position().map_or(0, |p| p.line() as usize);
        let get = |c: usize| r.get(c).unwrap_or("");
        let first = scenario.get_or_insert_with(|| get(sc).to_string());
        if get(sc) != first.as_str() {
            return Err(CompareError::Repeated {
                file: file.to_string(),
                line,
                message: format!("scenario '{}' in a summary of scenario '{first}'", get(sc)),
            });
        }
        let name = get(m).to_string();
        if !seen.insert(name.clone()) {
            return Err(CompareError::Repeated {
                file: file.to_string(),
                line,
                message: format!("metric '{name}' appears twice"),
            });
        }
        let total = count(line, n, get(n))?;
        if name == "ok" {
            trials = total;
        }
        if name != "ok" && !known.contains(&name) {
            continue;
        }
        if !get(succ).is_empty() {
            let successes = count(line, succ, get(succ))?;
            if successes > total {
                return Err(CompareError::Inconsistent {
                    file: file.to_string(),
                    line,
                    message: format!("{successes} successes of '{name}' in n = {total} trials"),
                });
            }
            metrics.push((
                name,
                Data::Rate {
                    successes,
                    n: total,
                },
            ));
        } else {
            let median = match get(med) {
                "" => f64::NAN,
                v => v
                    .parse::<f64>()
                    .map_err(|_| bad(line, med, v, "a number"))?,
            };
            metrics.push((name, Data::Median { median, n: total }));
        }
    }
    Ok(Evidence {
        file: file.to_string(),
        scenario: scenario.unwrap_or_default(),
        seeds: "(summary: seeds not recorded)".into(),
        trials,
        metrics,
    })
}

/// The verdict on one metric.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub(crate) struct Row {
    pub(crate) metric: String,
    pub(crate) base: f64,
    pub(crate) candidate: f64,
    pub(crate) difference: f64,
    /// How much worse the candidate may be.
    pub(crate) allowed: f64,
    pub(crate) test: String,
    /// p-value, or the interval on the difference, as text.
    pub(crate) evidence: String,
    pub(crate) base_n: usize,
    pub(crate) candidate_n: usize,
    /// `ok`, `improved`, `regression`, `ignored`, or `unmeasured` (no finite value on either side,
    /// or none in the base: nothing to compare).
    pub(crate) verdict: String,
}

/// The whole comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub(crate) struct Report {
    pub(crate) scenario: String,
    pub(crate) base: String,
    pub(crate) candidate: String,
    pub(crate) base_trials: usize,
    pub(crate) candidate_trials: usize,
    pub(crate) base_seeds: String,
    pub(crate) candidate_seeds: String,
    pub(crate) rows: Vec<Row>,
}

impl Report {
    /// Whether any metric regressed.
    pub(crate) fn regressed(&self) -> bool {
        self.rows.iter().any(|r| r.verdict == "regression")
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    quantile(&s, 0.5)
}

/// Percentile bootstrap 95 % interval of median(cand) − median(base); seeded, so reproducible.
pub(crate) fn bootstrap_median_difference(
    base: &[f64],
    cand: &[f64],
    resamples: usize,
) -> (f64, f64) {
    let (b, c): (Vec<f64>, Vec<f64>) = (
        base.iter().copied().filter(|x| !x.is_nan()).collect(),
        cand.iter().copied().filter(|x| !x.is_nan()).collect(),
    );
    if b.is_empty() || c.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0x6d6f_6269);
    let mut diffs: Vec<f64> = (0..resamples)
        .map(|_| {
            let rb: Vec<f64> = (0..b.len())
                .map(|_| b[rng.random_range(0..b.len())])
                .collect();
            let rc: Vec<f64> = (0..c.len())
                .map(|_| c[rng.random_range(0..c.len())])
                .collect();
            let (mc, mb) = (median(&rc), median(&rb));
            // Equal medians differ by nothing, infinite ones too (inf − inf would be NaN).
            if mc == mb {
                0.0
            } else {
                mc - mb
            }
        })
        .collect();
    diffs.sort_by(f64::total_cmp);
    (quantile(&diffs, 0.025), quantile(&diffs, 0.975))
}

/// Compares two batches metric by metric.
pub(crate) fn compare(
    base: &Evidence,
    cand: &Evidence,
    tol: &Tolerances,
) -> Result<Report, CompareError> {
    for (side, e) in [("base", base), ("candidate", cand)] {
        if e.trials == 0 {
            return Err(CompareError::Empty {
                side,
                file: e.file.clone(),
            });
        }
    }
    if base.scenario != cand.scenario {
        return Err(CompareError::DifferentScenarios {
            base: base.scenario.clone(),
            cand: cand.scenario.clone(),
            base_file: base.file.clone(),
            cand_file: cand.file.clone(),
        });
    }
    if let Some(metric) = tol
        .metrics
        .keys()
        .find(|k| !base.metrics.iter().any(|(n, _)| n == *k))
    {
        return Err(CompareError::UnknownToleranceMetric {
            metric: metric.clone(),
            known: base
                .metrics
                .iter()
                .map(|(n, _)| n.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    // A tolerance that cannot apply to its metric's kind would be silently ignored.
    for (metric, t) in &tol.metrics {
        let is_rate = base
            .metrics
            .iter()
            .any(|(n, d)| n == metric && matches!(d, Data::Rate { .. }));
        let wrong = if is_rate {
            [("absolute", t.absolute), ("relative", t.relative)]
                .into_iter()
                .find_map(|(k, v)| v.map(|_| k))
        } else {
            t.rate_drop.map(|_| "rate_drop")
        };
        if let Some(key) = wrong {
            return Err(CompareError::ToleranceKind {
                metric: metric.clone(),
                key,
                kind: if is_rate {
                    "a rate (use rate_drop)"
                } else {
                    "a continuous metric (use absolute or relative)"
                },
            });
        }
    }
    let alpha = tol.significance.unwrap_or(0.05);
    let mut rows = Vec::new();
    for (name, bd) in &base.metrics {
        let Some((_, cd)) = cand.metrics.iter().find(|(n, _)| n == name) else {
            return Err(CompareError::MissingMetric {
                metric: name.clone(),
                has: base.file.clone(),
                lacks: cand.file.clone(),
            });
        };
        let is_rate = matches!(bd, Data::Rate { .. });
        let (abs_tol, rel_tol, rate_drop, dir) = tol.for_metric(name, is_rate);
        let row = match (bd, cd) {
            (
                Data::Rate {
                    successes: k1,
                    n: n1,
                },
                Data::Rate {
                    successes: k2,
                    n: n2,
                },
            ) => {
                let (r1, r2) = (
                    *k1 as f64 / (*n1).max(1) as f64,
                    *k2 as f64 / (*n2).max(1) as f64,
                );
                let inconsistent = |file: &str, k: usize, n: usize| CompareError::Inconsistent {
                    file: file.to_string(),
                    line: 0,
                    message: format!("{k} successes of '{name}' in n = {n} trials"),
                };
                let p_lower = fisher_lower(*k1, *n1, *k2, *n2)
                    .ok_or_else(|| inconsistent(&base.file, *k1, *n1))?;
                let p_higher = fisher_lower(*k2, *n2, *k1, *n1)
                    .ok_or_else(|| inconsistent(&cand.file, *k2, *n2))?;
                let (lo1, hi1) = wilson(*k1, *n1);
                let (lo2, hi2) = wilson(*k2, *n2);
                let (worse, p) = match dir {
                    Direction::HigherIsBetter => (r1 - r2, p_lower),
                    _ => (r2 - r1, p_higher),
                };
                let verdict = if dir == Direction::Ignore {
                    "ignored"
                } else if worse > rate_drop && p < alpha {
                    "regression"
                } else if -worse > rate_drop
                    && (if dir == Direction::HigherIsBetter {
                        p_higher
                    } else {
                        p_lower
                    }) < alpha
                {
                    "improved"
                } else {
                    "ok"
                };
                Row {
                    metric: name.clone(),
                    base: r1,
                    candidate: r2,
                    difference: r2 - r1,
                    allowed: rate_drop,
                    test: "Fisher exact, one-sided".into(),
                    evidence: format!(
                        "p = {p:.3}; Wilson 95 % [{lo1:.3}, {hi1:.3}] vs [{lo2:.3}, {hi2:.3}]"
                    ),
                    base_n: *n1,
                    candidate_n: *n2,
                    verdict: verdict.into(),
                }
            }
            (Data::Rate { .. }, _) | (_, Data::Rate { .. }) => {
                return Err(CompareError::MissingMetric {
                    metric: format!("{name} (as a rate)"),
                    has: base.file.clone(),
                    lacks: cand.file.clone(),
                });
            }
            _ => {
                let (m1, n1, v1) = match bd {
                    Data::Values(v) => (median(v), v.len(), Some(v)),
                    Data::Median { median, n } => (*median, *n, None),
                    Data::Rate { .. } => unreachable!("handled above"),
                };
                let (m2, n2, v2) = match cd {
                    Data::Values(v) => (median(v), v.len(), Some(v)),
                    Data::Median { median, n } => (*median, *n, None),
                    Data::Rate { .. } => unreachable!("handled above"),
                };
                let allowed = abs_tol.max(rel_tol * m1.abs());
                let sign = if dir == Direction::HigherIsBetter {
                    -1.0
                } else {
                    1.0
                };
                let worse = sign * (m2 - m1);
                let finite = |d: &Data| match d {
                    Data::Values(v) => v.iter().any(|x| x.is_finite()),
                    Data::Median { median, .. } => median.is_finite(),
                    Data::Rate { .. } => true,
                };
                let (test, evidence, verdict) = match (v1, v2) {
                    // A metric no trial measured as a finite number says nothing either way; one
                    // the candidate no longer measures at all got worse.
                    _ if !finite(cd) => (
                        "none (no finite value)".to_string(),
                        format!(
                            "finite values: base {}, candidate none",
                            if finite(bd) { "some" } else { "none" }
                        ),
                        if dir == Direction::Ignore {
                            "ignored"
                        } else if finite(bd) {
                            "regression"
                        } else {
                            "unmeasured"
                        },
                    ),
                    _ if !finite(bd) => (
                        "none (no finite value)".to_string(),
                        "finite values: base none".to_string(),
                        if dir == Direction::Ignore {
                            "ignored"
                        } else {
                            "unmeasured"
                        },
                    ),
                    (Some(a), Some(b)) => {
                        let (lo, hi) = bootstrap_median_difference(a, b, 2000);
                        // In "worse" units: the interval flips for higher-is-better metrics.
                        let (wlo, whi) = if sign > 0.0 { (lo, hi) } else { (-hi, -lo) };
                        let v = if dir == Direction::Ignore {
                            "ignored"
                        } else if wlo > allowed {
                            "regression"
                        } else if whi < -allowed {
                            "improved"
                        } else {
                            "ok"
                        };
                        (
                            "bootstrap, difference of medians".to_string(),
                            format!("95 % [{lo:.4e}, {hi:.4e}]"),
                            v,
                        )
                    }
                    _ => {
                        let v = if dir == Direction::Ignore {
                            "ignored"
                        } else if worse > allowed {
                            "regression"
                        } else {
                            "ok"
                        };
                        ("none (summary only: medians)".to_string(), String::new(), v)
                    }
                };
                Row {
                    metric: name.clone(),
                    base: m1,
                    candidate: m2,
                    difference: m2 - m1,
                    allowed,
                    test,
                    evidence,
                    base_n: n1,
                    candidate_n: n2,
                    verdict: verdict.into(),
                }
            }
        };
        rows.push(row);
    }
    Ok(Report {
        scenario: base.scenario.clone(),
        base: base.file.clone(),
        candidate: cand.file.clone(),
        base_trials: base.trials,
        candidate_trials: cand.trials,
        base_seeds: base.seeds.clone(),
        candidate_seeds: cand.seeds.clone(),
        rows,
    })
}

/// How a report is rendered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Format {
    /// Aligned columns for a terminal.
    Table,
    /// One row per metric, with a header.
    Csv,
    /// The whole report as a JSON object.
    Json,
    /// A Markdown table.
    Markdown,
}

fn fmt_num(v: f64) -> String {
    if v.is_nan() {
        "—".into()
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.4e}")
    } else {
        format!("{v:.4}")
    }
}

/// The report as bytes in a format.
pub(crate) fn render(r: &Report, format: Format) -> Result<Vec<u8>, CompareError> {
    Ok(match format {
        Format::Json => {
            serde_json::to_vec_pretty(r).map_err(|e| CompareError::Render(e.to_string()))?
        }
        Format::Csv => crate::files::csv_bytes(&r.rows)?,
        Format::Markdown | Format::Table => {
            let head = [
                "metric",
                "base",
                "candidate",
                "difference",
                "allowed",
                "test",
                "evidence",
                "verdict",
            ];
            let body: Vec<[String; 8]> = r
                .rows
                .iter()
                .map(|x| {
                    [
                        x.metric.clone(),
                        fmt_num(x.base),
                        fmt_num(x.candidate),
                        fmt_num(x.difference),
                        fmt_num(x.allowed),
                        x.test.clone(),
                        x.evidence.clone(),
                        x.verdict.clone(),
                    ]
                })
                .collect();
            let mut out = String::new();
            let intro = format!(
                "scenario '{}': base {} ({} trials, {}) vs candidate {} ({} trials, {})\n",
                r.scenario,
                r.base,
                r.base_trials,
                r.base_seeds,
                r.candidate,
                r.candidate_trials,
                r.candidate_seeds
            );
            if format == Format::Markdown {
                out.push_str(&format!(
                    "### {}\n\n{}\n",
                    if r.regressed() {
                        "Regression"
                    } else {
                        "Within tolerance"
                    },
                    intro
                ));
                out.push_str(&format!(
                    "| {} |\n|{}\n",
                    head.join(" | "),
                    "---|".repeat(head.len())
                ));
                for b in &body {
                    out.push_str(&format!("| {} |\n", b.join(" | ")));
                }
            } else {
                out.push_str(&intro);
                let widths: Vec<usize> = (0..8)
                    .map(|i| {
                        body.iter()
                            .map(|b| b[i].chars().count())
                            .chain([head[i].len()])
                            .max()
                            .unwrap_or(0)
                    })
                    .collect();
                let line = |cells: Vec<&str>| {
                    cells
                        .iter()
                        .zip(&widths)
                        .map(|(c, w)| format!("{c:<w$}", w = *w))
                        .collect::<Vec<_>>()
                        .join("  ")
                        .trim_end()
                        .to_string()
                        + "\n"
                };
                out.push_str(&line(head.to_vec()));
                for b in &body {
                    out.push_str(&line(b.iter().map(String::as_str).collect()));
                }
                out.push_str(if r.regressed() {
                    "verdict: REGRESSION\n"
                } else {
                    "verdict: within tolerance\n"
                });
            }
            out.into_bytes()
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(scenario: &str, metrics: Vec<(&str, Data)>) -> Evidence {
        Evidence {
            file: format!("{scenario}.csv"),
            scenario: scenario.into(),
            seeds: "s".into(),
            trials: 20,
            metrics: metrics
                .into_iter()
                .map(|(n, d)| (n.to_string(), d))
                .collect(),
        }
    }

    #[test]
    fn a_clear_drop_in_success_is_a_regression_and_noise_is_not() {
        let base = ev(
            "x",
            vec![(
                "success",
                Data::Rate {
                    successes: 18,
                    n: 20,
                },
            )],
        );
        let worse = ev(
            "x",
            vec![(
                "success",
                Data::Rate {
                    successes: 6,
                    n: 20,
                },
            )],
        );
        let noise = ev(
            "x",
            vec![(
                "success",
                Data::Rate {
                    successes: 16,
                    n: 20,
                },
            )],
        );
        let t = Tolerances::default();
        assert!(compare(&base, &worse, &t).unwrap().regressed());
        assert!(!compare(&base, &noise, &t).unwrap().regressed());
    }

    #[test]
    fn an_infinite_trial_neither_hides_a_regression_nor_makes_one() {
        let b: Vec<f64> = (0..30).map(|i| 0.01 + 0.001 * (i % 7) as f64).collect();
        let t = Tolerances::default();
        let base = ev("x", vec![("err_m", Data::Values(b.clone()))]);
        let verdict = |c: Vec<f64>| {
            let r = compare(&base, &ev("x", vec![("err_m", Data::Values(c))]), &t).unwrap();
            (r.rows[0].verdict.clone(), r.rows[0].evidence.clone())
        };
        // Ten times worse, one trial at inf: still a regression, with a finite interval.
        let mut worse: Vec<f64> = b.iter().map(|x| x * 10.0).collect();
        worse[0] = f64::INFINITY;
        let (v, e) = verdict(worse);
        assert_eq!(v, "regression", "{e}");
        assert!(!e.contains("NaN"), "{e}");
        // The same trials with one at inf: one outlier does not move a median beyond noise.
        let mut one = b.clone();
        one[3] = f64::INFINITY;
        assert_eq!(verdict(one).0, "ok");
        // Most trials at inf: the median is inf, a regression.
        let most: Vec<f64> = b
            .iter()
            .enumerate()
            .map(|(i, &x)| if i % 3 == 0 { x } else { f64::INFINITY })
            .collect();
        let (v, e) = verdict(most);
        assert_eq!(v, "regression", "{e}");
        assert!(!e.contains("NaN"), "{e}");
    }

    #[test]
    fn continuous_metrics_need_a_shift_beyond_tolerance_and_noise() {
        let b: Vec<f64> = (0..30).map(|i| 0.01 + 0.001 * (i % 7) as f64).collect();
        let shifted: Vec<f64> = b.iter().map(|x| x * 2.0).collect();
        let similar: Vec<f64> = b.iter().rev().map(|x| x * 1.02).collect();
        let t = Tolerances::default();
        let base = ev("x", vec![("err_m", Data::Values(b.clone()))]);
        let r = compare(&base, &ev("x", vec![("err_m", Data::Values(shifted))]), &t).unwrap();
        assert_eq!(r.rows[0].verdict, "regression");
        let r = compare(&base, &ev("x", vec![("err_m", Data::Values(similar))]), &t).unwrap();
        assert_eq!(r.rows[0].verdict, "ok");
        // Higher-is-better flips it.
        let mut t2 = Tolerances::default();
        t2.metrics.insert(
            "err_m".into(),
            Tolerance {
                direction: Some(Direction::HigherIsBetter),
                ..Default::default()
            },
        );
        let r = compare(
            &base,
            &ev(
                "x",
                vec![("err_m", Data::Values(b.iter().map(|x| x * 2.0).collect()))],
            ),
            &t2,
        )
        .unwrap();
        assert_eq!(r.rows[0].verdict, "improved");
    }

    #[test]
    fn different_scenarios_and_missing_metrics_are_refused() {
        let a = ev("a", vec![("m", Data::Values(vec![1.0]))]);
        let b = ev("b", vec![("m", Data::Values(vec![1.0]))]);
        assert!(matches!(
            compare(&a, &b, &Tolerances::default()),
            Err(CompareError::DifferentScenarios { .. })
        ));
        let c = ev("a", vec![]);
        assert!(matches!(
            compare(&a, &c, &Tolerances::default()),
            Err(CompareError::MissingMetric { .. })
        ));
    }
}
