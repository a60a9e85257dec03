//! Calibration of the plant against the paper's measurements (`mobipulator calibrate`): the unknown
//! parameters of a base scenario (friction pairs, tolerances, camera figures, …) are fitted by the
//! likelihood of the paper's §6 figures under the harness's trial distribution, with a
//! Latin-hypercube design and Nelder–Mead; each group of experiments is also fitted alone and
//! predicts the others (hold-out).
//!
//! - `spec`: the calibration file, checked against the scenarios' own validation.
//! - `likelihood`: the probability of each figure, and the predictive intervals.
//! - `evaluate`: candidates run with common random numbers; `samples.csv` and its journal.
//! - `search`: the design, the fits, the predictions, the profile.
//! - `output`: `best.toml`, `table.md`, `profile.svg`.
//!
//! Not here: the trials themselves (`batch`, `sim`), the paper job's table (`report::paper`).
pub mod evaluate;
pub mod likelihood;
pub mod output;
pub mod search;
pub mod spec;

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::files::{write_atomically, FileError};

pub use evaluate::{Evaluation, Evaluator, FigureResult};
pub use search::{Fit, Outcome, Prediction};
pub use spec::{Calibration, Experiment, Figure, Parameter, SetAs, Statistic};

/// What stops a calibration.
#[derive(Debug, Error)]
pub enum CalibrateError {
    #[error(transparent)]
    /// A file that could not be written.
    File(#[from] FileError),
    #[error("cannot read calibration '{path}': {source}")]
    /// The calibration file could not be read.
    Read {
        /// The calibration file.
        path: PathBuf,
        #[source]
        /// Why.
        source: std::io::Error,
    },
    #[error("{file}:{line}: {message}")]
    /// The calibration file is not TOML of its schema.
    Parse {
        /// The calibration file.
        file: String,
        /// Its line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    #[error("{file}:{line}: {key} = {value}: {message}")]
    /// A value of the calibration file is refused.
    Invalid {
        /// The calibration file.
        file: String,
        /// The line of the entry that holds it.
        line: usize,
        /// What it is (the parameter and its scenario keys, the figure, …).
        key: String,
        /// The value refused.
        value: String,
        /// Why.
        message: String,
    },
    #[error("'{dir}' holds another calibration run ({found}; this is {this}); refusing to resume into it (remove it or change --out)")]
    /// `--resume` into a folder of another calibration.
    OtherRun {
        /// The output folder.
        dir: PathBuf,
        /// The identity its journal holds.
        found: String,
        /// This calibration's identity.
        this: String,
    },
    #[error("{0}")]
    /// An output folder that holds a calibration this run would replace or cannot resume.
    Exists(String),
    #[error("'{path}' line {line}: {message}")]
    /// A journal line that verifies but does not belong to this run.
    Journal {
        /// The journal.
        path: PathBuf,
        /// The line (1-based).
        line: usize,
        /// What is wrong.
        message: String,
    },
    #[error("starting {jobs} worker thread(s): {message}")]
    /// The worker threads could not start.
    Threads {
        /// Threads asked for.
        jobs: usize,
        /// Why they did not start.
        message: String,
    },
    #[error("'{path}': {message}")]
    /// A `samples.csv` that cannot be read as this calibration's.
    Samples {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    #[error("the search: {0}")]
    /// The optimiser failed.
    Search(String),
    #[error("writing the outputs: {0}")]
    /// An output could not be made.
    Output(String),
}

impl CalibrateError {
    pub(crate) fn io(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        Self::File(FileError::io(action, path, source))
    }
}

/// How to run a calibration.
#[derive(Debug, Clone)]
pub struct CalibrationJob {
    /// The calibration file.
    pub file: PathBuf,
    /// The output folder.
    pub out: PathBuf,
    /// Worker threads (the output does not depend on it).
    pub jobs: usize,
    /// Continue an interrupted run in `out` from its journal.
    pub resume: bool,
    /// Replace a calibration `out` already holds (finished or not).
    pub force: bool,
    /// The `[quick]` design and `quick_trials`.
    pub quick: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// Also write `best.toml` here (the committed `scenarios/calibrated_robot.toml`).
    pub scenario_out: Option<PathBuf>,
}

/// What a calibration did.
#[derive(Debug, Clone)]
pub struct CalibrationOutcome {
    /// The calibration as loaded.
    pub calibration: Calibration,
    /// The fits, predictions and profile.
    pub outcome: Outcome,
    /// Every evaluated point (the rows of `samples.csv`).
    pub rows: Vec<Evaluation>,
    /// Evaluations run (not taken from the journal).
    pub ran: usize,
    /// The files written.
    pub written: Vec<PathBuf>,
}

/// The files a finished calibration leaves in its folder.
pub const OUTPUTS: [&str; 4] = ["samples.csv", "best.toml", "table.md", "profile.svg"];

/// Before anything runs: the outputs may not be written over what the calibration reads (the
/// calibration file, its base scenario and the experiments' scenarios, with their bases), and a
/// folder that holds a calibration is continued only with `resume` (when it is unfinished) and
/// replaced only with `force`, whose run first removes the old one's files so that an interrupted
/// run cannot leave them beside its own.
fn check_outputs(job: &CalibrationJob, cal: &Calibration) -> Result<(), CalibrateError> {
    let mut inputs = vec![("the calibration file", cal.file.clone())];
    let scenarios = std::iter::once(&cal.base).chain(cal.experiments.iter().map(|e| &e.scenario));
    for s in scenarios {
        for f in crate::scenario::include::files_read(s) {
            if !inputs.iter().any(|(_, g)| *g == f) {
                inputs.push(("a scenario the calibration reads", f));
            }
        }
    }
    let inputs: Vec<(&str, &Path)> = inputs.iter().map(|(w, p)| (*w, p.as_path())).collect();
    crate::files::refuse_overwriting_inputs("--out", &job.out, &inputs)?;
    if let Some(p) = &job.scenario_out {
        crate::files::refuse_overwriting_inputs("--scenario-out", p, &inputs)?;
        for f in OUTPUTS.iter().chain([&evaluate::JOURNAL]) {
            crate::files::refuse_overwriting_inputs(
                "--scenario-out",
                p,
                &[("a file of the calibration's --out", &job.out.join(f))],
            )?;
        }
    }
    let journal = job.out.join(evaluate::JOURNAL);
    let samples = job.out.join("samples.csv");
    let dir = job.out.display();
    if job.force {
        for f in OUTPUTS.iter().chain([&evaluate::JOURNAL]) {
            let p = job.out.join(f);
            match std::fs::remove_file(&p) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(CalibrateError::io("removing", &p, e));
                }
                _ => {}
            }
        }
    } else if job.resume {
        if !journal.exists() && samples.exists() {
            return Err(CalibrateError::Exists(format!(
                "'{dir}' holds a finished calibration (samples.csv and no journal): there is \
                 nothing to resume; --force runs it again, or give another --out"
            )));
        }
    } else if journal.exists() || samples.exists() {
        let what = if journal.exists() {
            "an unfinished calibration (its journal); --resume continues it"
        } else {
            "a finished calibration (samples.csv)"
        };
        return Err(CalibrateError::Exists(format!(
            "'{dir}' holds {what}; --force replaces it, or give another --out"
        )));
    }
    Ok(())
}

/// Loads the calibration file, runs the search into `job.out` and writes `samples.csv`,
/// `best.toml`, `table.md` and `profile.svg` (and `job.scenario_out`).
pub fn run(job: &CalibrationJob) -> Result<CalibrationOutcome, CalibrateError> {
    let cal = Calibration::load(&job.file, job.quick)?;
    check_outputs(job, &cal)?;
    let bar = if job.progress {
        let b = indicatif::ProgressBar::with_draw_target(
            Some(search::planned(&cal)),
            indicatif::ProgressDrawTarget::stderr(),
        );
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "calibrate [{bar:30}] {pos}/~{len} points, {elapsed} elapsed, eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut ev = Evaluator::open(&cal, &job.out, job.jobs, job.resume, bar)?;
    let outcome = search::run(&mut ev, &cal)?;
    let rows = ev.rows().to_vec();
    let ran = ev.ran;
    ev.write_samples()?;
    let all = outcome
        .fits
        .iter()
        .find(|f| f.name == "all")
        .ok_or_else(|| CalibrateError::Search("no fit on every experiment".into()))?;
    let best = output::best_toml(&cal, &rows[all.best], all).map_err(CalibrateError::Output)?;
    let table = output::table(&cal, &rows, &outcome);
    let figure = output::profile_figure(&cal, &rows, &outcome)
        .map_err(|e| CalibrateError::Output(e.to_string()))?;
    let mut written = vec![job.out.join("samples.csv")];
    for (name, bytes) in [
        ("best.toml", best.as_bytes()),
        ("table.md", table.as_bytes()),
        ("profile.svg", figure.as_bytes()),
    ] {
        let p = job.out.join(name);
        write_atomically(&p, bytes)?;
        written.push(p);
    }
    if let Some(p) = &job.scenario_out {
        write_atomically(p, best.as_bytes())?;
        written.push(p.clone());
    }
    ev.finish();
    Ok(CalibrationOutcome {
        calibration: cal,
        outcome,
        rows,
        ran,
        written,
    })
}
