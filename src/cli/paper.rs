//! `mobipulator paper` (and `cargo run --release` with no arguments): the paper's §6 experiments —
//! hexagon open and closed loop, switching point R open and closed loop — as batches of at least the
//! paper's trial counts, written to `results/paper/`, and a table of each of the paper's figures beside
//! the harness's median and spread, and the figures (`plot`) in `results/paper/figures/`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use super::plot::{self, LOCI_EXPERIMENTS};
use crate::batch::trials::{runner_for, LociTrial};
use crate::batch::{load_template, run_batch, BatchSpec, TrialRunner, TrialTable};
use crate::report::stats::{quantile, wilson};
use crate::report::write_atomically;

/// The paper's figures (MODEL.md §6), committed as `results/paper_reference.csv`.
pub const REFERENCE: &str = include_str!("../../results/paper_reference.csv");

/// The main job's trials per hexagon experiment: the paper ran 2 open and 4 closed; a trial costs
/// about a second, so the spread is measured on ten times the paper's closed-loop count.
pub const HEXAGON_TRIALS: usize = 20;
/// The main job's trials per switching-point-R experiment: twice the paper's 15 and 15.
pub const SWITCH_TRIALS: usize = 30;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder of the scenario files.
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
    /// Where the batches and the table go.
    #[arg(long, default_value = "results/paper")]
    pub out: PathBuf,
    /// Trials of each hexagon experiment (the paper ran 2 open and 4 closed).
    #[arg(long, default_value_t = HEXAGON_TRIALS)]
    pub hexagon_trials: usize,
    /// Trials of each switching-point-R experiment (the paper ran 15 and 15).
    #[arg(long, default_value_t = SWITCH_TRIALS)]
    pub switch_trials: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Skip the figures (by default drawn into OUT/figures, as `mobipulator plot` would).
    #[arg(long)]
    pub no_figures: bool,
}

impl Args {
    pub fn default_job() -> Self {
        Self {
            scenarios: PathBuf::from("scenarios"),
            out: PathBuf::from("results/paper"),
            hexagon_trials: HEXAGON_TRIALS,
            switch_trials: SWITCH_TRIALS,
            seed: 1,
            jobs: None,
            no_figures: false,
        }
    }
}

/// One experiment: its scenario file (in the scenarios folder) and trial count.
fn experiments(a: &Args) -> [(&'static str, usize); 4] {
    [
        ("hexagon_open_loop", a.hexagon_trials),
        ("hexagon_closed_loop", a.hexagon_trials),
        ("switch_r_open_loop", a.switch_trials),
        ("switch_r_closed_loop", a.switch_trials),
    ]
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

fn values(t: &TrialTable, col: &str, scale: f64) -> Vec<f64> {
    let (Some(c), Some(ok)) = (t.column(col), t.column("ok")) else {
        return Vec::new();
    };
    let mut v: Vec<f64> = t
        .rows
        .iter()
        .filter(|r| r[ok] == "true")
        .filter_map(|r| r[c].parse::<f64>().ok())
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
        let (Some(c), n) = (t.column(col), t.rows.len()) else {
            return "not measured".into();
        };
        let k = t.rows.iter().filter(|r| r[c] == "true").count();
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
pub fn table(out: &Path) -> anyhow::Result<Vec<TableRow>> {
    let mut rd = csv::Reader::from_reader(REFERENCE.as_bytes());
    let mut rows = Vec::new();
    for rec in rd.records() {
        let r = rec?;
        let (exp, metric, statistic, value, unit, trials) =
            (&r[0], &r[1], &r[2], &r[3], &r[4], &r[5]);
        let t = crate::batch::read_trials(&out.join(exp))
            .with_context(|| format!("reading the '{exp}' batch"))?;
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

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    for (name, trials) in experiments(&a) {
        let path = a.scenarios.join(format!("{name}.toml"));
        let template = load_template(&path)?;
        let spec = BatchSpec {
            trials,
            seed: a.seed,
            jobs,
            out: a.out.join(name),
            resume: false,
            shard: None,
            progress: std::io::stderr().is_terminal(),
        };
        let started = std::time::Instant::now();
        // The hexagon batches keep each trial's sheet locus for Fig. 6b and 6c.
        let runner: Box<dyn TrialRunner> = if LOCI_EXPERIMENTS.contains(&name) {
            Box::new(LociTrial::new(spec.out.join("loci")))
        } else {
            runner_for(&template.nominal)
        };
        let t = run_batch(&template, runner.as_ref(), &spec)?;
        eprintln!(
            "{name}: {} trials in {:.0} s",
            t.rows.len(),
            started.elapsed().as_secs_f64()
        );
    }
    let rows = table(&a.out)?;
    let md = render_table(&rows);
    write_atomically(&a.out.join("table.md"), md.as_bytes())?;
    write_atomically(&a.out.join("table.csv"), &crate::report::csv_bytes(&rows)?)?;
    print!("{md}");
    println!("\nbatches, table.md and table.csv in '{}'", a.out.display());
    if !a.no_figures {
        let mut p = plot::Args::defaults(
            a.scenarios.clone(),
            Some(a.out.clone()),
            a.out.join("figures"),
        );
        p.gate = a.scenarios.join("ci").join("gate.toml");
        // The paper draws Fig. 3 at θ_R = π/6, where H is not a plain rectangle.
        p.theta_r_deg = Some(30.0);
        let written = plot::draw_all(&p).context("drawing the figures")?;
        println!("{} figure(s) in '{}'", written.len(), p.out.display());
    }
    Ok(ExitCode::SUCCESS)
}
