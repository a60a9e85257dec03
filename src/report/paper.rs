//! The main job (`mobipulator paper`, and `cargo run --release` with no arguments): the paper's §6
//! experiments — hexagon open and closed loop, switching point R open and closed loop — as batches of
//! at least the paper's trial counts, and a table of each of the paper's figures beside the
//! harness's median and spread (`table.md`, `table.csv`).
//!
//! Not here: the figures (`plot::job`, which the command line runs after this).

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::batch::trials::{runner_for, LociTrial};
use crate::batch::{
    load_template, read_trials, run_batch, BatchError, BatchSpec, TrialRunner, TrialTable,
};
use crate::files::{csv_bytes, write_atomically, FileError};
use crate::stats::{quantile, wilson};

/// What stops the main job.
#[derive(Debug, Error)]
pub enum PaperError {
    #[error(transparent)]
    Batch(#[from] BatchError),
    #[error(transparent)]
    File(#[from] FileError),
    #[error("reading the '{experiment}' batch: {source}")]
    Experiment {
        experiment: String,
        #[source]
        source: BatchError,
    },
    #[error("results/paper_reference.csv (built in) line {line}: {message}")]
    Reference { line: usize, message: String },
}

/// The paper job's experiments, in the order the statistics list them.
pub const PAPER_EXPERIMENTS: [&str; 4] = [
    "hexagon_open_loop",
    "hexagon_closed_loop",
    "switch_r_open_loop",
    "switch_r_closed_loop",
];
/// The paper job's experiments that keep their loci (Fig. 6b, 6c).
pub const LOCI_EXPERIMENTS: [&str; 2] = ["hexagon_open_loop", "hexagon_closed_loop"];

/// The paper's figures (MODEL.md §6), committed as `results/paper_reference.csv`.
pub const REFERENCE: &str = include_str!("../../results/paper_reference.csv");

/// The main job's trials per hexagon experiment: the paper ran 2 open and 4 closed; a trial costs
/// about a second, so the spread is measured on ten times the paper's closed-loop count.
pub const HEXAGON_TRIALS: usize = 20;
/// The main job's trials per switching-point-R experiment: twice the paper's 15 and 15.
pub const SWITCH_TRIALS: usize = 30;

/// The main job's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperJob {
    /// Folder of the scenario files (`<experiment>.toml`).
    pub scenarios: PathBuf,
    /// Where the batches (`<experiment>/`) and the table go.
    pub out: PathBuf,
    /// Trials of each hexagon experiment.
    pub hexagon_trials: usize,
    /// Trials of each switching-point-R experiment.
    pub switch_trials: usize,
    pub seed: u64,
    /// Worker threads (the output does not depend on it).
    pub jobs: usize,
    /// Draw progress bars on stderr.
    pub progress: bool,
}

impl PaperJob {
    /// The default job: `scenarios/` into `results/paper/`, seed 1.
    pub fn default_job(jobs: usize) -> Self {
        Self {
            scenarios: PathBuf::from("scenarios"),
            out: PathBuf::from("results/paper"),
            hexagon_trials: HEXAGON_TRIALS,
            switch_trials: SWITCH_TRIALS,
            seed: 1,
            jobs,
            progress: false,
        }
    }

    /// Each experiment's scenario name and trial count.
    fn experiments(&self) -> [(&'static str, usize); 4] {
        [
            (PAPER_EXPERIMENTS[0], self.hexagon_trials),
            (PAPER_EXPERIMENTS[1], self.hexagon_trials),
            (PAPER_EXPERIMENTS[2], self.switch_trials),
            (PAPER_EXPERIMENTS[3], self.switch_trials),
        ]
    }
}

/// What the main job did.
#[derive(Debug, Clone)]
pub struct PaperOutcome {
    pub rows: Vec<TableRow>,
    /// The table as Markdown (as written to `table.md`).
    pub markdown: String,
    /// The files written besides the batches.
    pub written: Vec<PathBuf>,
}

/// Runs the four batches into `job.out/<experiment>/` (the hexagon ones keep each trial's locus),
/// then writes the table. `on_batch` hears each finished batch: its name, trials and wall time (s).
pub fn run(
    job: &PaperJob,
    mut on_batch: impl FnMut(&str, usize, f64),
) -> Result<PaperOutcome, PaperError> {
    for (name, trials) in job.experiments() {
        let template = load_template(&job.scenarios.join(format!("{name}.toml")))?;
        let spec = BatchSpec {
            trials,
            seed: job.seed,
            jobs: job.jobs,
            out: job.out.join(name),
            resume: false,
            shard: None,
            progress: job.progress,
        };
        let started = std::time::Instant::now();
        let runner: Box<dyn TrialRunner> = if LOCI_EXPERIMENTS.contains(&name) {
            Box::new(LociTrial::new(spec.out.join("loci")))
        } else {
            runner_for(&template.nominal)
        };
        let t = run_batch(&template, runner.as_ref(), &spec)?;
        on_batch(name, t.rows.len(), started.elapsed().as_secs_f64());
    }
    let rows = table(&job.out)?;
    let markdown = render_table(&rows);
    let (md, csv) = (job.out.join("table.md"), job.out.join("table.csv"));
    write_atomically(&md, markdown.as_bytes())?;
    write_atomically(&csv, &csv_bytes(&rows)?)?;
    Ok(PaperOutcome {
        rows,
        markdown,
        written: vec![md, csv],
    })
}

/// One line of the table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TableRow {
    pub experiment: String,
    pub metric: String,
    pub paper: String,
    pub harness: String,
    pub trials: usize,
}

/// A number metric over the trials that ran, scaled and sorted (NaN left out).
fn values(t: &TrialTable, metric: &str, scale: f64) -> Vec<f64> {
    let Some(c) = t.columns.metric(metric) else {
        return Vec::new();
    };
    let mut v: Vec<f64> = t
        .rows
        .iter()
        .filter_map(|r| r.metric(c).and_then(|v| v.number()))
        .filter(|x| !x.is_nan())
        .map(|x| x * scale)
        .collect();
    v.sort_by(f64::total_cmp);
    v
}

/// The harness's side of one reference figure.
fn harness_figure(t: &TrialTable, metric: &str, statistic: &str, unit: &str) -> String {
    let (col, scale) = match metric {
        "start_goal_angle_error_deg" => {
            ("start_goal_angle_error_rad", 180.0 / std::f64::consts::PI)
        }
        "max_angle_deviation_deg" => ("max_angle_deviation_rad", 180.0 / std::f64::consts::PI),
        m => (m, 1.0),
    };
    if statistic == "rate" {
        let (Some(c), n) = (t.columns.metric(col), t.rows.len()) else {
            return "not measured".into();
        };
        let k = t
            .rows
            .iter()
            .filter(|r| r.metric(c).and_then(|v| v.flag()) == Some(true))
            .count();
        let (lo, hi) = wilson(k, n);
        return format!("{k}/{n} (Wilson 95 % {lo:.2}–{hi:.2})");
    }
    let v = values(t, col, scale);
    if v.is_empty() {
        return "not measured".into();
    }
    let (med, lo, hi) = (quantile(&v, 0.5), v[0], v[v.len() - 1]);
    let u = |x: f64| match unit {
        "m" => format!("{:.1} cm", 100.0 * x),
        "deg" => format!("{x:.1}°"),
        "s" => format!("{x:.0} s"),
        _ => format!("{x:.1}"),
    };
    match statistic {
        "max" => format!("max {} (median {}, min {})", u(hi), u(med), u(lo)),
        _ => format!("median {} [{} – {}]", u(med), u(lo), u(hi)),
    }
}

fn paper_figure(value: &str, statistic: &str, unit: &str, trials: &str) -> String {
    let v: f64 = value.parse().unwrap_or(f64::NAN);
    let s = match unit {
        "m" => format!("{:.1} cm", 100.0 * v),
        "deg" => format!("{v:.0}°"),
        "s" => format!("{v:.0} s"),
        _ if statistic == "rate" => {
            format!("{:.0}/{trials}", v * trials.parse::<f64>().unwrap_or(0.0))
        }
        _ => format!("{v}"),
    };
    match statistic {
        "max" => format!("max {s} ({trials} runs)"),
        "approx" => format!("≈ {s}"),
        _ => s,
    }
}

/// Builds the table from finished batches in `out/<experiment>/`.
pub fn table(out: &Path) -> Result<Vec<TableRow>, PaperError> {
    let mut rd = csv::Reader::from_reader(REFERENCE.as_bytes());
    let mut rows = Vec::new();
    for (k, rec) in rd.records().enumerate() {
        let r = rec.map_err(|e| PaperError::Reference {
            line: k + 2,
            message: e.to_string(),
        })?;
        if r.len() < 6 {
            return Err(PaperError::Reference {
                line: k + 2,
                message: format!("{} fields, expected 6", r.len()),
            });
        }
        let (exp, metric, statistic, value, unit, trials) =
            (&r[0], &r[1], &r[2], &r[3], &r[4], &r[5]);
        let t = read_trials(&out.join(exp)).map_err(|source| PaperError::Experiment {
            experiment: exp.to_string(),
            source,
        })?;
        rows.push(TableRow {
            experiment: exp.to_string(),
            metric: metric.to_string(),
            paper: paper_figure(value, statistic, unit, trials),
            harness: harness_figure(&t, metric, statistic, unit),
            trials: t.rows.len(),
        });
    }
    Ok(rows)
}

/// The table as Markdown.
pub fn render_table(rows: &[TableRow]) -> String {
    let mut s =
        String::from("| experiment | figure | paper | harness | trials |\n|---|---|---|---|---|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            r.experiment, r.metric, r.paper, r.harness, r.trials
        ));
    }
    s
}
