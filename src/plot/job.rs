//! The figure job behind `mobipulator plot` and the main job: the paper's figures and the batch
//! statistics as SVG files.
//!
//! - Fig. 3 and 4 from a scenario's start (the hexagon's unless told), Fig. 3 at `--theta-r-deg` if
//!   given;
//! - Fig. 5 from ideal-model runs of scenarios with switching points (`switch_p`, `switch_q`,
//!   `switch_r`): the first of each kind, or all of them with `--every-switching-point`;
//! - Fig. 6a from an ideal-model run of the hexagon;
//! - Fig. 6b/6c from batches that kept their trials' loci (`batch --loci`; the main job does for the
//!   hexagon experiments);
//! - the path-error CDF and the success rates of batches, and path error against friction over the
//!   CI gate's sweep (its committed baseline, and `results/check` when a gate run left it).
//!
//! The paper job's folder (`--paper`, default `results/paper` when it exists) supplies the batches.

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::batch::locus::{read_loci, LocusError};
use crate::batch::{read_trials, BatchError};
use crate::files::{write_atomically, FileError};
use crate::plot::{
    self, Experiment, LocusSeries, PlotError, RotationMotion, SweepLevel, SweepSeries,
};
use crate::report::gate::GateSpec;
use crate::report::paper::{LOCI_EXPERIMENTS, PAPER_EXPERIMENTS};
use crate::scenario::{Scenario, ScenarioError};
use crate::sim::LoopKind;

/// What stops the figure job.
#[derive(Debug, Error)]
pub(crate) enum FigureError {
    #[error("loading scenario '{path}': {source}")]
    Scenario {
        path: PathBuf,
        #[source]
        source: Box<ScenarioError>,
    },
    #[error("reading the batch '{dir}': {source}")]
    Batch {
        dir: PathBuf,
        #[source]
        source: BatchError,
    },
    #[error(transparent)]
    Gate(BatchError),
    #[error(transparent)]
    Locus(#[from] LocusError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error(transparent)]
    File(#[from] FileError),
    #[error("{0}")]
    Input(String),
}

/// The CI gate file the sweep figure reads by default.
pub(crate) const DEFAULT_GATE: &str = "scenarios/ci/gate.toml";
/// The gate level key whose value is the friction axis, by default.
pub(crate) const DEFAULT_FRICTION_KEY: &str = "physics.ring_on_paper.mu_static";
/// The metric that is "path error" in the CDF, by default.
pub(crate) const DEFAULT_PATH_ERROR_METRIC: &str = "max_position_deviation_m";
/// The metric that is "success", by default.
pub(crate) const DEFAULT_SUCCESS_METRIC: &str = "success";

/// What the figure job draws, and from what.
#[derive(Debug, Clone)]
pub(crate) struct FigureJob {
    /// Where the SVG files go.
    pub(crate) out: PathBuf,
    /// Folder of the scenario files the figures default to (a batch's figures take its scenario
    /// from its batch.toml).
    pub(crate) scenarios: PathBuf,
    /// The scenario of Fig. 3, 4 and 6a; default: SCENARIOS/hexagon.toml.
    pub(crate) scenario: Option<PathBuf>,
    /// θ_R of Fig. 3 (degrees); default: the scenario's start.
    pub(crate) theta_r_deg: Option<f64>,
    /// Scenarios whose switching points Fig. 5 shows; default: SCENARIOS/switch_{p,q,r}.toml.
    pub(crate) switching: Vec<PathBuf>,
    /// Fig. 5 shows every switching point the runs met (up to six), not the first of each kind.
    pub(crate) every_switching_point: bool,
    /// The paper job's output folder; default: results/paper when it exists and neither --batch nor
    /// --loci is given (else those figures are skipped).
    pub(crate) paper: Option<PathBuf>,
    /// Batch folders for the statistics figures (instead of the paper job's four).
    pub(crate) batch: Vec<PathBuf>,
    /// Batch folders with loci for Fig. 6b/6c (instead of the paper job's hexagon batches).
    pub(crate) loci: Vec<PathBuf>,
    /// The CI gate file: its levels' friction and its committed baseline.
    pub(crate) gate: PathBuf,
    /// Folders of gate runs (with `level_<name>/` inside); default: the gate's baseline, and
    /// results/check when it exists.
    pub(crate) sweep: Vec<PathBuf>,
    /// The gate level key whose value is the friction axis.
    pub(crate) friction_key: String,
    /// The metric that is "path error" in the CDF (the sweep uses the gate's own).
    pub(crate) path_error_metric: String,
    /// The metric that is "success".
    pub(crate) success_metric: String,
}

impl FigureJob {
    /// The defaults, with the figures going to `out`.
    pub(crate) fn defaults(scenarios: PathBuf, paper: Option<PathBuf>, out: PathBuf) -> Self {
        Self {
            out,
            scenarios,
            scenario: None,
            theta_r_deg: None,
            switching: Vec::new(),
            every_switching_point: false,
            paper,
            batch: Vec::new(),
            loci: Vec::new(),
            gate: PathBuf::from(DEFAULT_GATE),
            sweep: Vec::new(),
            friction_key: DEFAULT_FRICTION_KEY.into(),
            path_error_metric: DEFAULT_PATH_ERROR_METRIC.into(),
            success_metric: DEFAULT_SUCCESS_METRIC.into(),
        }
    }
}

/// What the figure job did.
#[derive(Debug, Clone, Default)]
pub(crate) struct Figures {
    /// Each file written and what it shows.
    pub(crate) written: Vec<(PathBuf, String)>,
    /// What was skipped and why.
    pub(crate) notes: Vec<String>,
}

/// Whether `dir` holds the paper job's output: a batch of one of its experiments.
fn holds_paper_job(dir: &Path) -> bool {
    PAPER_EXPERIMENTS
        .iter()
        .chain(LOCI_EXPERIMENTS.iter())
        .any(|e| dir.join(e).join("batch.toml").is_file())
}

/// Draws every figure the job asks for.
pub(crate) fn draw_all(a: &FigureJob) -> Result<Figures, FigureError> {
    // Batches: the paper job's folder unless batch folders are named (then `results/paper` is only
    // used when asked for with --paper, so that what is drawn does not depend on the working folder).
    // Decided before anything is written: the default --out lies inside `results/paper`, and the
    // folder the figures create is not the paper job's output; that is one that holds a batch of
    // the job's.
    let named = !(a.batch.is_empty() && a.loci.is_empty());
    let paper = match &a.paper {
        Some(p) => Some(p.clone()),
        None if named => None,
        None => Some(PathBuf::from("results/paper")).filter(|p| holds_paper_job(p)),
    };
    let mut written = Vec::new();
    let mut notes = Vec::new();
    let mut put = |name: &str, svg: String, what: String| -> Result<(), FigureError> {
        let p = a.out.join(name);
        // Two batches of one scenario would draw the same file, the second over the first.
        if let Some((_, earlier)) = written.iter().find(|(q, _)| *q == p) {
            return Err(FigureError::Input(format!(
                "'{}' would be written twice in this run: by «{earlier}» and by «{what}» (two \
                 batches of one scenario); plot them into separate --out folders",
                p.display()
            )));
        }
        write_atomically(&p, svg.as_bytes())?;
        written.push((p, what));
        Ok(())
    };

    // Figs. 3, 4 and 6a: the hexagon scenario and an ideal run of it.
    let sc_path = a
        .scenario
        .clone()
        .unwrap_or_else(|| a.scenarios.join("hexagon.toml"));
    let sc = load(&sc_path, &mut notes)?;
    let region = sc.region();
    if let Some(t) = a
        .theta_r_deg
        .filter(|t| !(t.is_finite() && t.abs() <= 360.0))
    {
        return Err(FigureError::Input(format!(
            "θ_R of Fig. 3 (--theta-r-deg) is {}: give an angle from −360 to 360 degrees",
            crate::cli::quoted(t)
        )));
    }
    let theta = a.theta_r_deg.map_or(sc.start_shape.theta, f64::to_radians);
    put(
        "fig3_region.svg",
        plot::region_figure(&region, theta)?,
        format!("Fig. 3: H at θ_R = {:.1}°", theta.to_degrees()),
    )?;
    put(
        "fig4_line.svg",
        plot::line_figure(&region, &sc.start_shape)?,
        format!("Fig. 4: LL' at the start of {}", sc.name),
    )?;
    let rows = ideal_rows(&sc);
    let mut motion = RotationMotion::from_rows(&sc.path, &rows, 0, 5).ok_or_else(|| {
        FigureError::Input(format!(
            "Fig. 6a: the ideal run of '{}' has no in-place rotation of the sheet",
            sc_path.display()
        ))
    })?;
    motion.source = Some("ideal model".into());
    put(
        "fig6a_rotation.svg",
        plot::rotation_figure(&sc.file.robot, &sc.file.sheet, &motion)?,
        format!("Fig. 6a: turn 1 of {}", sc.name),
    )?;

    // Fig. 5: switching points met by ideal runs.
    let switching: Vec<PathBuf> = if a.switching.is_empty() {
        ["switch_p", "switch_q", "switch_r"]
            .iter()
            .map(|n| a.scenarios.join(format!("{n}.toml")))
            .collect()
    } else {
        a.switching.clone()
    };
    let mut cases = Vec::new();
    let mut geometry = None;
    for p in &switching {
        let s = load(p, &mut notes)?;
        let found = plot::switch_cases(&s.name, &ideal_rows(&s));
        if found.is_empty() {
            notes.push(format!("'{}' met no switching point", p.display()));
        }
        cases.extend(found);
        geometry.get_or_insert((s.file.robot, s.file.sheet));
    }
    let cases = if a.every_switching_point {
        cases
    } else {
        plot::first_of_each_kind(&cases)
    };
    if let Some((g, sheet)) = geometry.filter(|_| !cases.is_empty()) {
        let kinds: Vec<&str> = cases.iter().map(|c| c.kind.as_str()).collect();
        put(
            "fig5_switching.svg",
            plot::switching_figure(&g, &sheet, &cases, "ideal model")?,
            format!("Fig. 5: switching points {}", kinds.join(", ")),
        )?;
    }

    // The folders named on the command line, else the paper job's experiments (if any).
    let dirs = |named: &[PathBuf], experiments: &[&str]| -> Vec<PathBuf> {
        match &paper {
            _ if !named.is_empty() => named.to_vec(),
            Some(p) => experiments.iter().map(|e| p.join(e)).collect(),
            None => Vec::new(),
        }
    };
    let loci_dirs = dirs(&a.loci, &LOCI_EXPERIMENTS);
    for dir in &loci_dirs {
        let (name, svg, what) = loci_figure(a, dir)?;
        put(&name, svg, what)?;
    }
    let stat_dirs = dirs(&a.batch, &PAPER_EXPERIMENTS);
    if !stat_dirs.is_empty() {
        let exps = stat_dirs
            .iter()
            .map(|d| experiment(a, d))
            .collect::<Result<Vec<_>, _>>()?;
        put(
            "stats_path_error_cdf.svg",
            plot::path_error_cdf_figure(&exps, &a.path_error_metric)?,
            format!("path-error CDF of {} batch(es)", exps.len()),
        )?;
        put(
            "stats_success_rates.svg",
            plot::success_rate_figure(&exps, &a.success_metric)?,
            format!("success rates of {} batch(es)", exps.len()),
        )?;
    }
    if paper.is_none() && a.batch.is_empty() && a.loci.is_empty() {
        notes.push(
            "no paper job's batches in results/paper (run `mobipulator paper`, or pass \
             --paper/--batch/--loci): \
             Fig. 6b, 6c and the batch statistics skipped"
                .into(),
        );
    }

    // The gate's friction sweep.
    let (gate, gate_dir) = GateSpec::load(&a.gate).map_err(FigureError::Gate)?;
    let sweeps: Vec<(String, PathBuf)> = if a.sweep.is_empty() {
        let mut v = vec![("baseline".to_string(), gate_dir.join(&gate.baseline))];
        let check = PathBuf::from("results/check");
        if check.is_dir() {
            v.push(("results/check".to_string(), check));
        }
        v
    } else {
        a.sweep
            .iter()
            .map(|d| (d.display().to_string(), d.clone()))
            .collect()
    };
    let mut series = Vec::new();
    for (label, dir) in &sweeps {
        let mut levels = Vec::new();
        for level in &gate.levels {
            let Some(&friction) = level.set.get(&a.friction_key) else {
                return Err(FigureError::Input(format!(
                    "'{}': level '{}' does not set '{}' (choose the axis with --friction-key)",
                    a.gate.display(),
                    level.name,
                    a.friction_key
                )));
            };
            let d = dir.join(format!("level_{}", level.name));
            levels.push(SweepLevel {
                name: level.name.clone(),
                friction,
                experiment: experiment(a, &d)?,
            });
        }
        series.push(SweepSeries {
            label: label.clone(),
            levels,
        });
    }
    let desc = match a.friction_key.as_str() {
        "physics.ring_on_paper.mu_static" => {
            "O-ring on paper, static friction μ_s (the gate scales the desk O-ring with it)"
                .to_string()
        }
        k => k.to_string(),
    };
    put(
        "stats_friction_sweep.svg",
        plot::sweep_figure(
            &series,
            &desc,
            &gate.path_error_metric,
            Some(gate.max_path_error_m),
        )?,
        format!("path error against friction, {} sweep(s)", series.len()),
    )?;
    remove_stale(&a.out, &written, &mut notes)?;
    Ok(Figures { written, notes })
}

/// Whether `name` is a file name the figure job writes: `fig*.svg` or `stats_*.svg`.
fn is_figure_name(name: &str) -> bool {
    name.ends_with(".svg") && (name.starts_with("fig") || name.starts_with("stats_"))
}

/// Removes the figures an earlier run left in `out` that this one did not draw (a Fig. 5 of
/// switching points this run's scenarios do not meet, a locus figure of a batch not named now), so
/// that the folder holds one run's figures, as a batch folder holds one batch. Each is noted.
fn remove_stale(
    out: &Path,
    written: &[(PathBuf, String)],
    notes: &mut Vec<String>,
) -> Result<(), FigureError> {
    let entries = std::fs::read_dir(out).map_err(|e| {
        FigureError::Input(format!(
            "reading the figures' folder '{}': {e}",
            out.display()
        ))
    })?;
    let mut stale: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(is_figure_name)
                && !written.iter().any(|(w, _)| w == p)
        })
        .collect();
    stale.sort();
    for p in stale {
        std::fs::remove_file(&p).map_err(|e| {
            FigureError::Input(format!(
                "removing '{}', a figure of an earlier run: {e}",
                p.display()
            ))
        })?;
        notes.push(format!(
            "removed '{}', a figure of an earlier run that this one did not draw",
            p.display()
        ));
    }
    Ok(())
}

/// A scenario's name as part of a file name: letters, digits, `-`, `_` and `.` as they are, any
/// other character `_` (a name from an older batch's `trials.csv` may hold anything).
fn file_stem(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A scenario the figures draw: a plain one as written, one with distributions at its nominal
/// values (noted), never one that draws its path (it has no one path to draw).
fn load(path: &Path, notes: &mut Vec<String>) -> Result<Scenario, FigureError> {
    let nominal = crate::batch::load_nominal(path).map_err(|e| match e {
        crate::batch::BatchError::Scenario { source, .. } => FigureError::Scenario {
            path: path.to_path_buf(),
            source,
        },
        other => FigureError::Input(other.to_string()),
    })?;
    if let Some(key) = &nominal.path_drawn {
        return Err(FigureError::Input(format!(
            "'{}' draws its path from a distribution ({key}): the figures draw one path; give a \
             scenario of one path (`simulate {} --trial N` runs one of this family)",
            path.display(),
            path.display()
        )));
    }
    if !nominal.drawn.is_empty() {
        notes.push(format!(
            "'{}' draws {} from distributions: drawn at its nominal values",
            path.display(),
            nominal.drawn_text()
        ));
    }
    Ok(nominal.scenario)
}

fn batch_error(dir: &Path) -> impl Fn(BatchError) -> FigureError + '_ {
    |source| FigureError::Batch {
        dir: dir.to_path_buf(),
        source,
    }
}

/// The rows of an ideal-model run (the controller's own model, no camera): one per control step.
fn ideal_rows(sc: &Scenario) -> Vec<crate::sim::TrajectoryRow> {
    let mut rows = Vec::new();
    let mut controller = sc.controller();
    let mut plant = sc.kinematic_plant();
    crate::sim::run(
        &mut controller,
        &mut plant,
        &sc.region(),
        sc.max_duration(),
        |r| rows.push(r),
    );
    rows
}

/// A batch folder's experiment for the statistics figures.
fn experiment(a: &FigureJob, dir: &Path) -> Result<Experiment, FigureError> {
    let t = read_trials(dir).map_err(batch_error(dir))?;
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .map_or_else(|| t.meta.scenario.clone(), String::from);
    Ok(Experiment::from_table(
        &name,
        &t,
        &dir.join("trials.csv"),
        &a.success_metric,
        &a.path_error_metric,
    )?)
}

/// Fig. 6b (open loop) or 6c (closed loop) of one batch with loci: file name, SVG, description.
fn loci_figure(a: &FigureJob, dir: &Path) -> Result<(String, String, String), FigureError> {
    let t = read_trials(dir).map_err(batch_error(dir))?;
    // The path the batch ran is in its batch.toml (the resolved scenario content), whatever the
    // scenario files say now.
    let template = t.meta.template().map_err(|e| {
        FigureError::Input(format!(
            "the batch '{}' ran scenario '{}': the scenario recorded in its batch.toml does not \
             load: {e}",
            dir.display(),
            t.meta.scenario,
        ))
    })?;
    let sc = &template.nominal;
    let loci_dir = dir.join("loci");
    let loci = read_loci(&loci_dir)?;
    if loci.is_empty() {
        return Err(FigureError::Input(format!(
            "'{}' holds no trial_NNNN.csv (run the batch with --loci)",
            loci_dir.display()
        )));
    }
    // Every trial that ran wrote its locus; one missing means the folder is not what the batch
    // left (files removed, or another batch's loci), and a figure without it would not say so.
    let missing: Vec<usize> = t
        .rows
        .iter()
        .filter(|r| r.ok() && loci.binary_search_by_key(&r.trial, |(i, _)| *i).is_err())
        .map(|r| r.trial)
        .collect();
    if let Some(first) = missing.first() {
        return Err(FigureError::Input(format!(
            "'{}' has no locus of {} trial(s) the batch ran (the first: '{}'): rerun the batch \
             with --loci",
            loci_dir.display(),
            missing.len(),
            crate::batch::locus::locus_file(&loci_dir, *first).display()
        )));
    }
    let succ = t.columns.metric(&a.success_metric);
    let (goal, goal_angle) = (
        t.columns.metric("start_goal_position_error_m"),
        t.columns.metric("start_goal_angle_error_rad"),
    );
    // Only the batch's own trials (rows are sorted by trial): a folder reused for a smaller batch
    // may hold older loci.
    let series: Vec<LocusSeries> = loci
        .iter()
        .filter_map(|(i, rows)| {
            let row = t
                .rows
                .binary_search_by_key(i, |r| r.trial)
                .ok()
                .map(|k| &t.rows[k])?;
            Some((i, rows, row))
        })
        .map(|(i, rows, row)| {
            let verdict = match succ.map(|s| row.metric(s).and_then(|v| v.flag())) {
                _ if !row.ok() => " (did not run)",
                Some(Some(true)) => "",
                Some(_) => " (failed)",
                None => "",
            };
            let number = |c: Option<usize>| {
                c.and_then(|c| row.metric(c))
                    .and_then(|v| v.number())
                    .filter(|v| v.is_finite())
            };
            let goal_error = match (number(goal), number(goal_angle)) {
                (Some(e), Some(a)) => format!(
                    ", start–goal error {:.1} cm, {:.1}°",
                    100.0 * e,
                    a.to_degrees()
                ),
                (Some(e), None) => format!(", start–goal error {:.1} cm", 100.0 * e),
                _ => String::new(),
            };
            LocusSeries::of_reference_point(
                format!("trial {i}{verdict}{goal_error}"),
                &sc.path,
                rows,
            )
        })
        .collect();
    let (fig, file, loop_name) = match sc.file.simulation.loop_kind {
        LoopKind::Open => (
            "6b",
            "fig6b",
            "open loop (simulator's ω replayed)".to_string(),
        ),
        LoopKind::Closed => (
            "6c",
            "fig6c",
            format!(
                "closed loop (camera at {:.0} Hz)",
                1.0 / sc.file.camera.period_s
            ),
        ),
    };
    let title = format!(
        "Fig. {fig}: sheet locus, {loop_name}, {} trial(s) of {}",
        series.len(),
        t.meta.scenario
    );
    let svg = plot::loci_figure(&title, &plot::loci::intended_path(&sc.path), &series)?;
    Ok((
        format!("{file}_{}.svg", file_stem(&t.meta.scenario)),
        svg,
        format!("Fig. {fig}: {} loci of {}", series.len(), dir.display()),
    ))
}
