//! Evaluating candidates: each experiment's trials at a parameter set, with the same trial seeds
//! for every candidate (common random numbers: trial i of an experiment draws from the same random
//! stream whatever the parameters, so two candidates differ by what the parameters do, not by luck),
//! and the log-probability of each of the paper's figures.
//!
//! Every evaluated point becomes a row of `samples.csv` with a fixed index. A row goes to
//! `samples.journal.csv` (the batch journal's checksummed lines) the moment it finishes, so an
//! interrupted calibration keeps it: `--resume` replays the same deterministic search and takes
//! each point it asks for from the journal instead of running it (a row depends only on its point
//! and the calibration's [`identity`]), ending with the bytes an uninterrupted run writes. A point asked for again (a Nelder–Mead vertex from the design, a
//! profile step clamped onto the best point) is served from the rows already made.
//!
//! Not here: the search (`search`), the likelihood's formulas (`likelihood`).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rayon::prelude::*;

use super::likelihood::{log_probability, FigureData, LOG_FLOOR};
use super::spec::{Calibration, Statistic};
use super::CalibrateError;
use crate::batch::journal::{verified_lines, Journal};
use crate::batch::trials::runner_for;
use crate::batch::{fingerprint, trial_row, TrialRow, HARNESS_VERSION};
use crate::files::write_atomically;

/// One figure at one point.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureResult {
    /// The trials' values in the paper's unit, in trial order (for a rate, 1 = success, 0 = not).
    pub values: Vec<f64>,
    /// The log-probability of the paper's figure from these values.
    pub log_p: f64,
}

/// One evaluated point: a row of `samples.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// The row's index in `samples.csv`.
    pub index: usize,
    /// Which step of the calibration asked for it first (`design`, `fit_all`, `profile`, …).
    pub phase: String,
    /// The parameter values, in the calibration's order.
    pub x: Vec<f64>,
    /// Which experiments ran.
    pub experiments: Vec<bool>,
    /// Per figure of the calibration; `None` for figures of experiments that did not run.
    pub figures: Vec<Option<FigureResult>>,
    /// Trials that could not produce their metrics (an invalid draw, a diverged run).
    pub failed_trials: usize,
    /// Why the scenario at this point is not valid, if it is not.
    pub infeasible: Option<String>,
}

impl Evaluation {
    /// The sum of the log-probabilities of the figures `want` selects (each figure that did not
    /// run counts as the floor).
    pub fn log_likelihood(&self, want: &[bool]) -> f64 {
        self.figures
            .iter()
            .zip(want)
            .filter(|(_, w)| **w)
            .map(|(f, _)| f.as_ref().map_or(LOG_FLOOR, |f| f.log_p))
            .sum()
    }

    fn covers(&self, x: &[f64], experiments: &[bool]) -> bool {
        self.x
            .iter()
            .zip(x)
            .all(|(a, b)| a.to_bits() == b.to_bits())
            && self
                .experiments
                .iter()
                .zip(experiments)
                .all(|(have, want)| *have || !*want)
    }
}

fn num(v: f64) -> String {
    format!("{v:?}")
}

/// The columns of `samples.csv` for a calibration.
pub fn header(cal: &Calibration) -> Vec<String> {
    let mut h: Vec<String> = ["evaluation", "phase", "experiments"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    h.extend(cal.parameters.iter().map(|p| p.name.clone()));
    h.extend(
        ["log_likelihood", "failed_trials", "infeasible"]
            .iter()
            .map(|s| s.to_string()),
    );
    for f in &cal.figures {
        let l = f.label(&cal.experiments);
        h.push(format!("log_p:{l}"));
        h.push(format!("values:{l}"));
    }
    h
}

fn fields(cal: &Calibration, e: &Evaluation) -> Vec<String> {
    let mut r = vec![
        e.index.to_string(),
        e.phase.clone(),
        cal.experiments
            .iter()
            .zip(&e.experiments)
            .filter(|(_, on)| **on)
            .map(|(x, _)| x.name.as_str())
            .collect::<Vec<_>>()
            .join(" "),
    ];
    r.extend(e.x.iter().map(|v| num(*v)));
    r.push(num(e.log_likelihood(&cal.fitted_figures(&e.experiments))));
    r.push(e.failed_trials.to_string());
    r.push(e.infeasible.clone().unwrap_or_default());
    for f in &e.figures {
        match f {
            Some(f) => {
                r.push(num(f.log_p));
                r.push(
                    f.values
                        .iter()
                        .map(|v| num(*v))
                        .collect::<Vec<_>>()
                        .join(" "),
                );
            }
            None => {
                r.push(String::new());
                r.push(String::new());
            }
        }
    }
    r
}

fn csv_line(fields: &[String]) -> Vec<u8> {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    // Writing to a Vec cannot fail.
    let _ = w.write_record(fields);
    let mut b = w.into_inner().unwrap_or_default();
    if b.last() == Some(&b'\n') {
        b.pop();
    }
    b
}

/// Parses a row written by [`fields`]; `None` if it is not one.
fn parse(cal: &Calibration, rec: &csv::StringRecord) -> Option<Evaluation> {
    let d = cal.parameters.len();
    if rec.len() != header(cal).len() {
        return None;
    }
    let index = rec.get(0)?.parse().ok()?;
    let phase = rec.get(1)?.to_string();
    let names: Vec<&str> = rec.get(2)?.split(' ').filter(|s| !s.is_empty()).collect();
    let experiments: Vec<bool> = cal
        .experiments
        .iter()
        .map(|e| names.contains(&e.name.as_str()))
        .collect();
    let x: Vec<f64> = (0..d)
        .map(|j| rec.get(3 + j)?.parse().ok())
        .collect::<Option<_>>()?;
    let failed_trials = rec.get(4 + d)?.parse().ok()?;
    let infeasible = Some(rec.get(5 + d)?.to_string()).filter(|s| !s.is_empty());
    let mut figures = Vec::new();
    for k in 0..cal.figures.len() {
        let (lp, vals) = (rec.get(6 + d + 2 * k)?, rec.get(7 + d + 2 * k)?);
        if lp.is_empty() {
            figures.push(None);
            continue;
        }
        let values = vals
            .split(' ')
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().ok())
            .collect::<Option<Vec<f64>>>()?;
        figures.push(Some(FigureResult {
            values,
            log_p: lp.parse().ok()?,
        }));
    }
    Some(Evaluation {
        index,
        phase,
        x,
        experiments,
        figures,
        failed_trials,
        infeasible,
    })
}

/// A finished run's `samples.csv`, its columns found by name (so a file of another set of figures
/// still reads): the evaluation, phase and log-likelihood columns and the parameters' columns in the
/// calibration's order.
struct SampleColumns {
    path: PathBuf,
    evaluation: usize,
    phase: usize,
    log_likelihood: usize,
    parameters: Vec<usize>,
}

impl SampleColumns {
    /// The file opened, its columns found.
    fn open(
        cal: &Calibration,
        samples: &Path,
    ) -> Result<(csv::Reader<std::fs::File>, Self), CalibrateError> {
        let bad = |message: String| Self::error(samples, message);
        let mut rd = csv::Reader::from_path(samples).map_err(|e| bad(e.to_string()))?;
        let head = rd.headers().map_err(|e| bad(e.to_string()))?.clone();
        let need = |name: &str| {
            head.iter()
                .position(|h| h == name)
                .ok_or_else(|| bad(format!("no column '{name}'")))
        };
        let columns = Self {
            path: samples.to_path_buf(),
            evaluation: need("evaluation")?,
            phase: need("phase")?,
            log_likelihood: need("log_likelihood")?,
            parameters: cal
                .parameters
                .iter()
                .map(|p| need(&p.name))
                .collect::<Result<_, _>>()?,
        };
        Ok((rd, columns))
    }

    fn error(path: &Path, message: String) -> CalibrateError {
        CalibrateError::Samples {
            path: path.to_path_buf(),
            message,
        }
    }

    fn bad(&self, message: String) -> CalibrateError {
        Self::error(&self.path, message)
    }

    /// A record as read from the file.
    fn record(
        &self,
        r: Result<csv::StringRecord, csv::Error>,
    ) -> Result<csv::StringRecord, CalibrateError> {
        r.map_err(|e| self.bad(e.to_string()))
    }

    fn number(&self, r: &csv::StringRecord, k: usize, c: usize) -> Result<f64, CalibrateError> {
        r[c].parse::<f64>()
            .map_err(|_| self.bad(format!("line {}: '{}' is not a number", k + 2, &r[c])))
    }

    fn evaluation(&self, r: &csv::StringRecord, k: usize) -> Result<usize, CalibrateError> {
        let c = self.evaluation;
        r[c].parse()
            .map_err(|_| self.bad(format!("line {}: evaluation '{}'", k + 2, &r[c])))
    }

    /// The parameter values of record `k`, in the calibration's order.
    fn point(&self, r: &csv::StringRecord, k: usize) -> Result<Vec<f64>, CalibrateError> {
        self.parameters
            .iter()
            .map(|&c| self.number(r, k, c))
            .collect()
    }
}

/// The point a finished run calibrated, read from its `samples.csv` by column name (so a file of
/// another set of figures still reads): the row of the design or of the fit on every experiment
/// with the highest `log_likelihood` (ties: the earlier row), and its parameter values in the
/// calibration's order.
pub fn calibrated_point(
    cal: &Calibration,
    samples: &Path,
) -> Result<(usize, Vec<f64>), CalibrateError> {
    let (mut rd, cols) = SampleColumns::open(cal, samples)?;
    let mut best: Option<(f64, usize, Vec<f64>)> = None;
    for (k, r) in rd.records().enumerate() {
        let r = cols.record(r)?;
        if !matches!(&r[cols.phase], "design" | "fit_all") {
            continue;
        }
        let l = cols
            .number(&r, k, cols.log_likelihood)
            .unwrap_or(f64::NEG_INFINITY);
        if best.as_ref().is_none_or(|(b, _, _)| l > *b) {
            best = Some((l, cols.evaluation(&r, k)?, cols.point(&r, k)?));
        }
    }
    best.map(|(_, i, x)| (i, x))
        .ok_or_else(|| cols.bad("no row of the design or of the fit on every experiment".into()))
}

/// The parameter values of row `evaluation` of a finished run's `samples.csv`, in the calibration's
/// order (read by column name, as [`calibrated_point`]); a row whose evaluation is not a number is
/// an error naming its line.
pub fn sample_point(
    cal: &Calibration,
    samples: &Path,
    evaluation: usize,
) -> Result<Vec<f64>, CalibrateError> {
    let (mut rd, cols) = SampleColumns::open(cal, samples)?;
    for (k, r) in rd.records().enumerate() {
        let r = cols.record(r)?;
        if cols.evaluation(&r, k)? == evaluation {
            return cols.point(&r, k);
        }
    }
    Err(cols.bad(format!("no evaluation {evaluation}")))
}

/// The journal's file name in the output folder.
pub const JOURNAL: &str = "samples.journal.csv";

/// What decides the content of a row besides its point: the base and experiment texts and trial
/// counts, the parameters' names, keys and settings, the figures with their bands, the seed and the
/// harness version. The design (points, iterations, profile) and the ranges are not part of it: a
/// journal of a run with another design still holds valid rows, found by their parameter values.
pub fn identity(cal: &Calibration) -> String {
    let mut bytes = cal.base_text.clone().into_bytes();
    for e in &cal.experiments {
        bytes.extend(
            format!(
                "\nexperiment {} {} {} success={}\n",
                e.name, e.group, e.trials, e.success
            )
            .as_bytes(),
        );
        bytes.extend(e.text.as_bytes());
    }
    for p in &cal.parameters {
        bytes.extend(format!("\nparameter {} {:?} {:?}", p.name, p.keys, p.set).as_bytes());
    }
    for f in &cal.figures {
        bytes.extend(
            format!(
                "\nfigure {} {} {} {} {:?} {} {:?} {:?} {} {}",
                f.experiment,
                f.metric,
                f.column,
                f.fitted,
                f.statistic,
                f.runs,
                f.value,
                f.band,
                f.successful_only,
                f.scale
            )
            .as_bytes(),
        );
    }
    format!(
        "calibration content={:016x} seed={} version={}",
        fingerprint(&bytes),
        cal.seed,
        HARNESS_VERSION
    )
}

/// Runs and remembers evaluations.
pub struct Evaluator<'a> {
    cal: &'a Calibration,
    pool: rayon::ThreadPool,
    rows: Vec<Evaluation>,
    /// Rows of an interrupted run's journal: points already evaluated, found by their parameter
    /// values and experiments (a row's content depends on nothing else).
    journaled: Vec<Evaluation>,
    journal: Mutex<Journal>,
    journal_path: PathBuf,
    samples: PathBuf,
    bar: indicatif::ProgressBar,
    /// Evaluations that ran (not taken from the journal or the rows).
    pub ran: usize,
}

impl<'a> Evaluator<'a> {
    /// Opens `out` for a calibration: a new journal, or with `resume` the journal there (which
    /// must be of this calibration).
    pub fn open(
        cal: &'a Calibration,
        out: &Path,
        jobs: usize,
        resume: bool,
        bar: indicatif::ProgressBar,
    ) -> Result<Self, CalibrateError> {
        std::fs::create_dir_all(out).map_err(|e| CalibrateError::io("creating folder", out, e))?;
        let journal_path = out.join(JOURNAL);
        let head = vec![identity(cal).into_bytes(), csv_line(&header(cal))];
        let io = |e| CalibrateError::io("writing", &journal_path, e);
        let mut journaled = Vec::new();
        let journal = match resume && journal_path.exists() {
            true => {
                let bytes = std::fs::read(&journal_path)
                    .map_err(|e| CalibrateError::io("reading", &journal_path, e))?;
                let (lines, keep) = verified_lines(&bytes);
                if lines.len() < head.len() {
                    Journal::create(&journal_path, &head).map_err(io)?
                } else {
                    if lines[0] != head[0].as_slice() || lines[1] != head[1].as_slice() {
                        return Err(CalibrateError::OtherRun {
                            dir: out.to_path_buf(),
                            found: String::from_utf8_lossy(lines[0]).to_string(),
                            this: String::from_utf8_lossy(&head[0]).to_string(),
                        });
                    }
                    for (k, line) in lines.iter().enumerate().skip(head.len()) {
                        let mut rd = csv::ReaderBuilder::new()
                            .has_headers(false)
                            .from_reader(*line);
                        let row = rd
                            .records()
                            .next()
                            .and_then(Result::ok)
                            .and_then(|r| parse(cal, &r))
                            .ok_or_else(|| CalibrateError::Journal {
                                path: journal_path.clone(),
                                line: k + 1,
                                message: "a verified line that is not a samples row".into(),
                            })?;
                        journaled.push(row);
                    }
                    Journal::reopen(&journal_path, keep).map_err(io)?
                }
            }
            false => Journal::create(&journal_path, &head).map_err(io)?,
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs.max(1))
            .build()
            .map_err(|e| CalibrateError::Threads {
                jobs,
                message: e.to_string(),
            })?;
        Ok(Self {
            cal,
            pool,
            rows: Vec::new(),
            journaled,
            journal: Mutex::new(journal),
            journal_path,
            samples: out.join("samples.csv"),
            bar,
            ran: 0,
        })
    }

    /// The rows so far, by index.
    pub fn rows(&self) -> &[Evaluation] {
        &self.rows
    }

    /// Evaluates points (parameter values, and which experiments to run) in parallel; returns
    /// each one's row index. A point already evaluated (with at least these experiments) is not
    /// run again.
    pub fn evaluate(
        &mut self,
        phase: &str,
        points: &[(Vec<f64>, Vec<bool>)],
    ) -> Result<Vec<usize>, CalibrateError> {
        let mut out = Vec::with_capacity(points.len());
        let mut todo: Vec<(usize, Vec<f64>, Vec<bool>)> = Vec::new();
        let mut taken: Vec<Evaluation> = Vec::new();
        let next = self.rows.len();
        for (x, ex) in points {
            if let Some(r) = self.rows.iter().find(|r| r.covers(x, ex)) {
                out.push(r.index);
                continue;
            }
            if let Some((i, _, _)) = todo.iter().find(|(_, tx, te)| tx == x && te == ex) {
                out.push(*i);
                continue;
            }
            let index = next + todo.len();
            todo.push((index, x.clone(), ex.clone()));
            out.push(index);
        }
        // Points an interrupted run already evaluated: the same row, indexed and named by this run.
        todo.retain(|(index, x, ex)| {
            let found = self.journaled.iter().find(|r| {
                r.x.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits()) && r.experiments == *ex
            });
            match found {
                Some(r) => {
                    let mut r = r.clone();
                    r.index = *index;
                    r.phase = phase.to_string();
                    taken.push(r);
                    false
                }
                None => true,
            }
        });
        self.bar.inc(taken.len() as u64);
        let cal = self.cal;
        let journal = &self.journal;
        let journal_path = &self.journal_path;
        let bar = &self.bar;
        let fresh: Vec<Result<Evaluation, CalibrateError>> = self.pool.install(|| {
            todo.par_iter()
                .map(|(index, x, ex)| {
                    let e = run_point(cal, *index, phase, x, ex);
                    let line = csv_line(&fields(cal, &e));
                    let mut j = journal.lock().unwrap_or_else(|p| p.into_inner());
                    j.append(&line)
                        .map_err(|err| CalibrateError::io("writing", journal_path, err))?;
                    bar.inc(1);
                    Ok(e)
                })
                .collect()
        });
        self.ran += fresh.len();
        let mut new: Vec<Evaluation> = taken;
        for e in fresh {
            new.push(e?);
        }
        new.sort_by_key(|e| e.index);
        self.rows.extend(new);
        self.write_samples()?;
        Ok(out)
    }

    /// `samples.csv`: every row so far, by index (rewritten whole, atomically).
    pub fn write_samples(&self) -> Result<(), CalibrateError> {
        let mut bytes = csv_line(&header(self.cal));
        bytes.push(b'\n');
        for r in &self.rows {
            bytes.extend(csv_line(&fields(self.cal, r)));
            bytes.push(b'\n');
        }
        write_atomically(&self.samples, &bytes)?;
        Ok(())
    }

    /// Removes the journal (the run finished; `samples.csv` holds every row).
    pub fn finish(self) {
        self.bar.finish_and_clear();
        drop(self.journal);
        std::fs::remove_file(&self.journal_path).ok();
    }
}

/// The figure's values from one experiment's rows.
fn figure_values(cal: &Calibration, k: usize, rows: &[TrialRow]) -> Vec<f64> {
    let f = &cal.figures[k];
    let col = |name: &str| {
        crate::batch::trials::METRICS
            .iter()
            .position(|(n, _)| *n == name)
    };
    let success = col(&cal.experiments[f.experiment].success);
    let succeeded = |r: &TrialRow| {
        success
            .and_then(|c| r.metric(c))
            .and_then(|v| v.flag())
            .unwrap_or(false)
    };
    if f.statistic == Statistic::Rate {
        let c = col(&f.column);
        return rows
            .iter()
            .map(|r| {
                let yes = c.and_then(|c| r.metric(c)).and_then(|v| v.flag()) == Some(true);
                if yes {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
    }
    let Some(c) = col(&f.column) else {
        return Vec::new();
    };
    rows.iter()
        .filter(|r| !f.successful_only || succeeded(r))
        .filter_map(|r| r.metric(c).and_then(|v| v.number()))
        .map(|v| v * f.scale)
        .filter(|v| v.is_finite())
        .collect()
}

/// Runs every selected experiment's trials at `x` (the trials in parallel, on the caller's pool).
fn run_point(cal: &Calibration, index: usize, phase: &str, x: &[f64], ex: &[bool]) -> Evaluation {
    let mut e = Evaluation {
        index,
        phase: phase.to_string(),
        x: x.to_vec(),
        experiments: ex.to_vec(),
        figures: vec![None; cal.figures.len()],
        failed_trials: 0,
        infeasible: None,
    };
    let mut templates = Vec::new();
    for (k, on) in ex.iter().enumerate() {
        if !on {
            continue;
        }
        match cal.template(k, x) {
            Ok(t) => templates.push((k, t)),
            Err(err) => {
                e.infeasible = Some(
                    format!("experiment '{}': {err}", cal.experiments[k].name)
                        .replace(['\n', '\r'], " "),
                );
                for (f, slot) in cal.figures.iter().zip(e.figures.iter_mut()) {
                    if ex[f.experiment] {
                        *slot = Some(FigureResult {
                            values: Vec::new(),
                            log_p: LOG_FLOOR,
                        });
                    }
                }
                return e;
            }
        }
    }
    let jobs: Vec<(usize, usize)> = templates
        .iter()
        .enumerate()
        .flat_map(|(t, (k, _))| (0..cal.experiments[*k].trials).map(move |i| (t, i)))
        .collect();
    let runners: Vec<_> = templates
        .iter()
        .map(|(_, t)| runner_for(&t.nominal))
        .collect();
    let rows: Vec<(usize, TrialRow)> = jobs
        .par_iter()
        .map(|&(t, i)| {
            (
                t,
                trial_row(&templates[t].1, runners[t].as_ref(), cal.seed, i),
            )
        })
        .collect();
    for (t, (k, _)) in templates.iter().enumerate() {
        let mine: Vec<TrialRow> = rows
            .iter()
            .filter(|(tt, _)| *tt == t)
            .map(|(_, r)| r.clone())
            .collect();
        e.failed_trials += mine.iter().filter(|r| !r.ok()).count();
        for (fi, f) in cal.figures.iter().enumerate() {
            if f.experiment != *k {
                continue;
            }
            let values = figure_values(cal, fi, &mine);
            let log_p = log_probability(&FigureData {
                statistic: f.statistic,
                runs: f.runs,
                observed: f.value,
                band: f.band,
                values: &values,
            });
            e.figures[fi] = Some(FigureResult { values, log_p });
        }
    }
    e
}

#[cfg(test)]
mod tests {
    use super::{calibrated_point, sample_point};
    use crate::calibrate::{CalibrateError, Calibration};
    use std::path::Path;

    /// A `samples.csv` of three rows over the committed calibration's parameters, the columns in
    /// another order than the parameters' and an unrelated column among them.
    fn samples(dir: &Path, cal: &Calibration, third_evaluation: &str) -> std::path::PathBuf {
        let names: Vec<&str> = cal
            .parameters
            .iter()
            .rev()
            .map(|p| p.name.as_str())
            .collect();
        let mut text = format!(
            "phase,other,{},log_likelihood,evaluation\n",
            names.join(",")
        );
        let row = |phase: &str, base: f64, ll: &str, ev: &str| {
            let xs: Vec<String> = (0..names.len())
                .map(|j| (base + j as f64).to_string())
                .collect();
            format!("{phase},x,{},{ll},{ev}\n", xs.join(","))
        };
        text += &row("design", 10.0, "-3.5", "0");
        text += &row("fit_hexagon", 20.0, "-1.0", "1"); // better, but not a fit on every experiment
        text += &row("fit_all", 30.0, "-2.0", third_evaluation);
        let path = dir.join("samples.csv");
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn the_calibrated_and_a_named_row_are_read_by_column_name() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let cal = Calibration::load(&root.join("scenarios/calibration.toml"), true).unwrap();
        let n = cal.parameters.len();
        let dir = tempfile::tempdir().unwrap();
        let path = samples(dir.path(), &cal, "2");
        // The parameters' values in the calibration's order: the columns were written reversed.
        let expect = |base: f64| -> Vec<f64> { (0..n).rev().map(|j| base + j as f64).collect() };
        assert_eq!(calibrated_point(&cal, &path).unwrap(), (2, expect(30.0)));
        assert_eq!(sample_point(&cal, &path, 1).unwrap(), expect(20.0));
        assert_eq!(sample_point(&cal, &path, 0).unwrap(), expect(10.0));
        let missing = sample_point(&cal, &path, 7).unwrap_err().to_string();
        assert!(missing.contains("no evaluation 7"), "{missing}");

        // An evaluation that is not a number is an error naming its line, for both readers.
        let path = samples(dir.path(), &cal, "two");
        for e in [
            calibrated_point(&cal, &path).unwrap_err(),
            sample_point(&cal, &path, 5).unwrap_err(),
        ] {
            assert!(matches!(e, CalibrateError::Samples { .. }), "{e}");
            assert!(e.to_string().contains("line 4: evaluation 'two'"), "{e}");
        }
    }
}
