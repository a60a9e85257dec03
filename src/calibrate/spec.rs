//! The calibration file: the unknown parameters (each a set of scenario keys, a physical range and
//! the source of that range), the experiments (scenario files of the paper's §6, their trial
//! counts and hold-out group) and the paper's figures they must explain (rows of
//! `results/paper_reference.csv`, each with the band its likelihood uses).
//!
//! Loading checks everything that can be checked before a trial runs: every parameter is applied at
//! both ends of its range to every experiment's scenario, which the scenario's own validation then
//! reads, so a misspelt key or a range the scenario refuses is an error naming the calibration
//! file, its line, the key and the value.
//!
//! Not here: running trials (`evaluate`), the likelihood (`likelihood`).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::CalibrateError;
use crate::batch::load_template;
use crate::scenario::sampling::{set_values, Setting, Template};

/// How a parameter's value is written at its keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SetAs {
    /// The number itself (a distribution there becomes this fixed number).
    Value,
    /// The centre of the distribution there (mean; a truncated range moves along).
    Centre,
    /// The spread of the distribution there, as a standard deviation.
    Spread,
    /// A factor on the number or on the whole distribution there (mean, spread and range); the
    /// factors of several parameters on one key multiply.
    Scale,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParameterFile {
    name: String,
    keys: Vec<String>,
    set: SetAs,
    range: [f64; 2],
    source: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExperimentFile {
    name: String,
    scenario: PathBuf,
    group: String,
    trials: usize,
    quick_trials: usize,
    #[serde(default)]
    success: Option<String>,
    #[serde(default)]
    switching_policy: Option<String>,
    /// Controller keys written into the scenario's `[controller]` (after `switching_policy`).
    #[serde(default)]
    controller: toml::Table,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FigureFile {
    experiment: String,
    metric: String,
    #[serde(default)]
    band: Option<[f64; 2]>,
    #[serde(default)]
    successful_only: bool,
    #[serde(default)]
    runs: Option<usize>,
    #[serde(default)]
    column: Option<String>,
    #[serde(default = "yes")]
    fitted: bool,
    source: String,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct DesignFile {
    #[serde(default)]
    points: Option<usize>,
    #[serde(default)]
    points_per_parameter: Option<usize>,
    fit_iterations: u64,
    #[serde(default)]
    fit_evaluations: Option<u64>,
    #[serde(default = "one")]
    fit_starts: usize,
    #[serde(default = "default_simplex_step")]
    simplex_step: f64,
    profile_steps: Vec<f64>,
}

fn one() -> usize {
    1
}

fn default_simplex_step() -> f64 {
    0.1
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationFile {
    base: PathBuf,
    reference: PathBuf,
    seed: u64,
    interval: f64,
    design: DesignFile,
    quick: DesignFile,
    parameter: Vec<toml::Spanned<ParameterFile>>,
    experiment: Vec<toml::Spanned<ExperimentFile>>,
    figure: Vec<toml::Spanned<FigureFile>>,
}

/// One unknown parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// Its name (a column of `samples.csv`).
    pub name: String,
    /// Scenario keys (dotted) the value is written at, all to the same value.
    pub keys: Vec<String>,
    /// How the value is written at the keys.
    pub set: SetAs,
    /// The physically plausible range, in the keys' unit.
    pub low: f64,
    /// The range's upper end.
    pub high: f64,
    /// Where the range comes from.
    pub source: String,
    /// Line of the parameter in the calibration file.
    pub line: usize,
}

impl Parameter {
    /// The value at `u` ∈ [0, 1] of the range (clamped).
    pub fn at(&self, u: f64) -> f64 {
        self.low + u.clamp(0.0, 1.0) * (self.high - self.low)
    }

    fn settings(&self, v: f64) -> Vec<(String, Setting)> {
        let s = match self.set {
            SetAs::Value => Setting::Value(v),
            SetAs::Centre => Setting::Centre(v),
            SetAs::Spread => Setting::Spread(v),
            SetAs::Scale => Setting::Scale(v),
        };
        self.keys.iter().map(|k| (k.clone(), s)).collect()
    }
}

/// One experiment of the paper.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Its name in the paper's reference.
    pub name: String,
    /// The scenario file.
    pub scenario: PathBuf,
    /// Hold-out group (`hexagon`, `r`): fits on one group predict the others.
    pub group: String,
    /// Trials per evaluation (the same trial seeds for every candidate).
    pub trials: usize,
    /// The `trials.csv` flag that is the paper's "successful test" here: its `success` figure's
    /// column, and what `successful_only` figures keep (default `success`).
    pub success: String,
    /// Its text with `base` files joined and its `switching_policy` and `controller` keys (if it
    /// names any) written in `[controller]` (the prior).
    pub text: String,
    /// The template of `text`.
    pub template: Template,
    /// Line of the experiment in the calibration file.
    pub line: usize,
}

/// What the paper reports of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Statistic {
    /// k of n runs succeeded.
    Rate,
    /// The largest value over n runs.
    Max,
    /// A typical value over n runs (taken as their median).
    Typical,
}

/// One of the paper's figures the calibration must explain.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Index into [`Calibration::experiments`].
    pub experiment: usize,
    /// The metric's name in `paper_reference.csv`.
    pub metric: String,
    /// The `trials.csv` column that measures it: the figure's `column` when it names one, else
    /// the metric's own (`_deg` read from `_rad`; `success` from the experiment's `success`).
    pub column: String,
    /// The file named the column (the figure's label is then `experiment/column`).
    pub named_column: bool,
    /// Part of the likelihood (`fitted = false`: shown in `table.md` beside the others only).
    pub fitted: bool,
    /// Factor from the column's unit to the paper's (rad → deg).
    pub scale: f64,
    /// The paper's unit (`m`, `deg`, `s`, or empty).
    pub unit: String,
    /// What the paper reports.
    pub statistic: Statistic,
    /// The paper's value, in its unit (a rate as a fraction).
    pub value: f64,
    /// The paper's number of runs the statistic is over.
    pub runs: usize,
    /// The band around the value whose probability is its likelihood (not for rates).
    pub band: Option<(f64, f64)>,
    /// Only the trials that succeeded count (the paper reports these figures of its successes).
    pub successful_only: bool,
    /// Where the figure is in the paper.
    pub source: String,
    /// Line of the figure in the calibration file.
    pub line: usize,
}

impl Figure {
    /// `experiment/metric` (`experiment/column` when the file named the column): the figure's
    /// name in columns and tables.
    pub fn label(&self, experiments: &[Experiment]) -> String {
        let what = if self.named_column {
            &self.column
        } else {
            &self.metric
        };
        format!("{}/{}", experiments[self.experiment].name, what)
    }
}

/// How much to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Latin-hypercube points (each evaluated on every experiment): `points`, or
    /// `points_per_parameter` × the number of parameters.
    pub points: usize,
    /// Nelder–Mead iterations per run at most.
    pub fit_iterations: u64,
    /// Distinct points one fit may ask for, its starts included; the fit restarts from its best
    /// point until they are spent. `None`: one run per start, no restarts.
    pub fit_evaluations: Option<u64>,
    /// Nelder–Mead runs per fit, one from each of the design's best points for that fit.
    pub fit_starts: usize,
    /// The edge of each start's simplex, as a fraction of every range.
    pub simplex_step: f64,
    /// Offsets along each parameter around the best point, as fractions of its range.
    pub profile_steps: Vec<f64>,
}

/// A loaded, checked calibration file.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The calibration file.
    pub file: PathBuf,
    /// The file's text (part of the calibration's identity).
    pub text: String,
    /// The base scenario (the prior) and its own text, which `best.toml` is written from.
    pub base: PathBuf,
    /// The base scenario's own text.
    pub base_text: String,
    /// Trial seeds (the same for every candidate) and the design's seed.
    pub seed: u64,
    /// The predictive interval's probability (0.9: from the 5 % to the 95 % quantile).
    pub interval: f64,
    /// How much to run.
    pub design: Design,
    /// The unknown parameters.
    pub parameters: Vec<Parameter>,
    /// The experiments.
    pub experiments: Vec<Experiment>,
    /// The figures to explain.
    pub figures: Vec<Figure>,
    /// Trials per experiment are `quick_trials` and the design is `[quick]`.
    pub quick: bool,
}

/// The trials' pass/fail columns an experiment's `success` may name.
const FLAG_COLUMNS: [&str; 3] = ["success", "completed", "goal_reached"];

/// One check of the ranges: which parameter (none: all at their middle), its settings, its value.
type RangeCase = (Option<usize>, Vec<(String, Setting)>, f64);

fn line_of(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].matches('\n').count() + 1
}

impl Calibration {
    /// Reads and checks a calibration file; `quick` takes its `[quick]` design and `quick_trials`.
    pub fn load(path: &Path, quick: bool) -> Result<Self, CalibrateError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| CalibrateError::Read {
            path: path.to_path_buf(),
            source: e,
        })?;
        let parsed: CalibrationFile = toml::from_str(&text).map_err(|e| {
            let line = e.span().map_or(0, |s| line_of(&text, s.start));
            CalibrateError::Parse {
                file: file.clone(),
                line,
                message: e.message().to_string(),
            }
        })?;
        let bad =
            |line: usize, key: &str, value: String, message: String| CalibrateError::Invalid {
                file: file.clone(),
                line,
                key: key.to_string(),
                value,
                message,
            };
        let key_line = |key: &str| {
            text.lines()
                .position(|l| l.trim_start().starts_with(key))
                .map_or(0, |i| i + 1)
        };
        let dir = path.parent().unwrap_or(Path::new("."));
        if !(parsed.interval > 0.0 && parsed.interval < 1.0) {
            return Err(bad(
                key_line("interval"),
                "interval",
                parsed.interval.to_string(),
                "the predictive interval's probability must lie strictly between 0 and 1".into(),
            ));
        }
        let design = if quick { &parsed.quick } else { &parsed.design };
        let table = if quick { "quick" } else { "design" };
        let d = parsed.parameter.len();
        let points = match (design.points, design.points_per_parameter) {
            (Some(n), None) => n,
            (None, Some(k)) => k.saturating_mul(d),
            (n, k) => {
                return Err(bad(
                    key_line("points"),
                    &format!("{table}.points"),
                    format!("points = {n:?}, points_per_parameter = {k:?}"),
                    "give exactly one of points and points_per_parameter".into(),
                ))
            }
        };
        if points == 0 || points > 10_000 {
            return Err(bad(
                key_line("points"),
                &format!("{table}.points"),
                points.to_string(),
                "the design must have 1–10000 points".into(),
            ));
        }
        if design.fit_starts == 0 || design.fit_starts > 100 {
            return Err(bad(
                key_line("fit_starts"),
                &format!("{table}.fit_starts"),
                design.fit_starts.to_string(),
                "must be 1–100".into(),
            ));
        }
        if !(design.simplex_step > 0.0 && design.simplex_step <= 0.5) {
            return Err(bad(
                key_line("simplex_step"),
                &format!("{table}.simplex_step"),
                design.simplex_step.to_string(),
                "a fraction of the range in (0, 0.5]".into(),
            ));
        }
        if design.fit_iterations > 100_000 {
            return Err(bad(
                key_line("fit_iterations"),
                &format!("{table}.fit_iterations"),
                design.fit_iterations.to_string(),
                "must be at most 100000".into(),
            ));
        }
        if design
            .fit_evaluations
            .is_some_and(|n| n == 0 || n > 100_000)
        {
            return Err(bad(
                key_line("fit_evaluations"),
                &format!("{table}.fit_evaluations"),
                format!("{:?}", design.fit_evaluations.unwrap_or(0)),
                "must be 1–100000".into(),
            ));
        }
        if let Some(s) = design
            .profile_steps
            .iter()
            .find(|s| !(s.is_finite() && s.abs() <= 1.0 && **s != 0.0))
        {
            return Err(bad(
                key_line("profile_steps"),
                &format!("{table}.profile_steps"),
                s.to_string(),
                "each step is a non-zero fraction of the range, within ±1".into(),
            ));
        }
        let base = dir.join(&parsed.base);
        let base_text = std::fs::read_to_string(&base).map_err(|e| {
            bad(
                key_line("base"),
                "base",
                format!("{:?}", parsed.base.display().to_string()),
                format!("cannot read '{}': {e}", base.display()),
            )
        })?;

        let mut parameters: Vec<Parameter> = Vec::new();
        for p in &parsed.parameter {
            let line = line_of(&text, p.span().start);
            let p = p.get_ref();
            let [low, high] = p.range;
            if !(low.is_finite() && high.is_finite() && low < high) {
                return Err(bad(
                    line,
                    &format!("parameter '{}'.range", p.name),
                    format!("[{low}, {high}]"),
                    "needs finite low < high".into(),
                ));
            }
            if p.set == SetAs::Scale && low <= 0.0 {
                return Err(bad(
                    line,
                    &format!("parameter '{}'.range", p.name),
                    format!("[{low}, {high}]"),
                    "a scale factor must be positive".into(),
                ));
            }
            if p.keys.is_empty() || p.source.trim().is_empty() {
                return Err(bad(
                    line,
                    &format!("parameter '{}'", p.name),
                    String::new(),
                    "needs at least one key and the source of its range".into(),
                ));
            }
            if parameters.iter().any(|q| q.name == p.name) {
                return Err(bad(
                    line,
                    "parameter.name",
                    format!("{:?}", p.name),
                    "two parameters have this name".into(),
                ));
            }
            parameters.push(Parameter {
                name: p.name.clone(),
                keys: p.keys.clone(),
                set: p.set,
                low,
                high,
                source: p.source.clone(),
                line,
            });
        }
        if parameters.is_empty() {
            return Err(bad(0, "parameter", String::new(), "no parameters".into()));
        }

        let mut experiments: Vec<Experiment> = Vec::new();
        for e in &parsed.experiment {
            let line = line_of(&text, e.span().start);
            let e = e.get_ref();
            // Both counts are checked whichever run this is, each under its own key.
            for (key, n) in [("trials", e.trials), ("quick_trials", e.quick_trials)] {
                if n == 0 || n > 100_000 {
                    return Err(bad(
                        line,
                        &format!("experiment '{}'.{key}", e.name),
                        n.to_string(),
                        "must be 1–100000".into(),
                    ));
                }
            }
            let trials = if quick { e.quick_trials } else { e.trials };
            let scenario = dir.join(&e.scenario);
            let mut template = load_template(&scenario).map_err(|err| {
                bad(
                    line,
                    &format!("experiment '{}'.scenario", e.name),
                    format!("{:?}", e.scenario.display().to_string()),
                    err.to_string(),
                )
            })?;
            // Each controller setting is written and read back alone, so an error names its key.
            let settings = e
                .switching_policy
                .iter()
                .map(|p| ("switching_policy".to_string(), format!("{p:?}")))
                .chain(
                    e.controller
                        .iter()
                        .map(|(k, v)| (format!("controller.{k}"), v.to_string())),
                );
            for (what, value) in settings {
                let key = what.strip_prefix("controller.").unwrap_or(&what);
                let joined = set_in_table(template.resolved_text(), "controller", key, &value);
                let name = template.nominal.name.clone();
                template = Template::parse(&joined, &scenario.display().to_string(), &name)
                    .map_err(|err| {
                        bad(
                            line,
                            &format!("experiment '{}'.{what}", e.name),
                            value.clone(),
                            err.to_string(),
                        )
                    })?;
                template.nominal.source = Some(scenario.clone());
            }
            let success = e.success.clone().unwrap_or_else(|| "success".to_string());
            if !crate::batch::trials::METRICS
                .iter()
                .any(|(n, _)| *n == success)
                || !FLAG_COLUMNS.contains(&success.as_str())
            {
                return Err(bad(
                    line,
                    &format!("experiment '{}'.success", e.name),
                    format!("{success:?}"),
                    format!("not a pass/fail column of the trials (one of {FLAG_COLUMNS:?})"),
                ));
            }
            experiments.push(Experiment {
                name: e.name.clone(),
                scenario,
                group: e.group.clone(),
                trials,
                success,
                text: template.resolved_text().to_string(),
                template,
                line,
            });
        }

        let reference_path = dir.join(&parsed.reference);
        let reference = std::fs::read_to_string(&reference_path).map_err(|e| {
            bad(
                key_line("reference"),
                "reference",
                format!("{:?}", parsed.reference.display().to_string()),
                format!("cannot read '{}': {e}", reference_path.display()),
            )
        })?;
        let rows = reference_rows(&reference, &reference_path)?;
        let mut figures = Vec::new();
        for f in &parsed.figure {
            let line = line_of(&text, f.span().start);
            let f = f.get_ref();
            let key = format!("figure '{}/{}'", f.experiment, f.metric);
            let Some(experiment) = experiments.iter().position(|e| e.name == f.experiment) else {
                return Err(bad(
                    line,
                    &key,
                    format!("{:?}", f.experiment),
                    "names no experiment of this file".into(),
                ));
            };
            let Some(r) = rows
                .iter()
                .find(|r| r.experiment == f.experiment && r.metric == f.metric)
            else {
                return Err(bad(
                    line,
                    &key,
                    format!("{:?}", f.metric),
                    format!("no such row in '{}'", reference_path.display()),
                ));
            };
            let statistic = match r.statistic.as_str() {
                "rate" => Statistic::Rate,
                "max" => Statistic::Max,
                "approx" | "median" => Statistic::Typical,
                s => {
                    return Err(bad(
                        line,
                        &key,
                        s.to_string(),
                        "the reference's statistic is not rate, max or approx".into(),
                    ))
                }
            };
            let band = match (statistic, f.band) {
                (Statistic::Rate, None) => None,
                (Statistic::Rate, Some(b)) => {
                    return Err(bad(
                        line,
                        &format!("{key}.band"),
                        format!("{b:?}"),
                        "a rate's likelihood is binomial and takes no band".into(),
                    ))
                }
                (_, Some([lo, hi])) if lo.is_finite() && hi.is_finite() && lo < hi => {
                    if !(lo..=hi).contains(&r.value) {
                        return Err(bad(
                            line,
                            &format!("{key}.band"),
                            format!("[{lo}, {hi}]"),
                            format!("does not hold the paper's value {}", r.value),
                        ));
                    }
                    Some((lo, hi))
                }
                (_, b) => {
                    return Err(bad(
                        line,
                        &format!("{key}.band"),
                        format!("{b:?}"),
                        "needs a band [low, high] with low < high around the paper's value".into(),
                    ))
                }
            };
            let (column, scale) = match (&f.column, f.metric.strip_suffix("_deg")) {
                (Some(c), Some(_)) if c.ends_with("_rad") => {
                    (c.clone(), 180.0 / std::f64::consts::PI)
                }
                (Some(c), _) => (c.clone(), 1.0),
                (None, Some(stem)) => (format!("{stem}_rad"), 180.0 / std::f64::consts::PI),
                (None, None) if f.metric == "success" => {
                    (experiments[experiment].success.clone(), 1.0)
                }
                (None, None) => (f.metric.clone(), 1.0),
            };
            if f.column.is_some() && statistic == Statistic::Rate {
                return Err(bad(
                    line,
                    &format!("{key}.column"),
                    format!("{:?}", column),
                    "a rate is counted by the experiment's `success` column".into(),
                ));
            }
            if !crate::batch::trials::METRICS
                .iter()
                .any(|(n, _)| *n == column)
            {
                return Err(bad(
                    line,
                    &key,
                    format!("{:?}", f.column.as_deref().unwrap_or(&f.metric)),
                    format!("the trials measure no '{column}'"),
                ));
            }
            let runs = f.runs.unwrap_or(r.trials);
            if runs == 0 || runs > r.trials {
                return Err(bad(
                    line,
                    &format!("{key}.runs"),
                    runs.to_string(),
                    format!("must be 1–{} (the paper's runs)", r.trials),
                ));
            }
            figures.push(Figure {
                experiment,
                metric: f.metric.clone(),
                named_column: f.column.is_some(),
                fitted: f.fitted,
                column,
                scale,
                unit: r.unit.clone(),
                statistic,
                value: r.value,
                runs,
                band,
                successful_only: f.successful_only,
                source: f.source.clone(),
                line,
            });
        }
        if !figures.iter().any(|f| f.fitted) {
            return Err(bad(0, "figure", String::new(), "no fitted figures".into()));
        }
        for (k, f) in figures.iter().enumerate() {
            let label = f.label(&experiments);
            if figures[..k].iter().any(|g| g.label(&experiments) == label) {
                return Err(bad(
                    f.line,
                    "figure",
                    format!("{label:?}"),
                    "two figures of one experiment measure the same column (name a `column`)"
                        .into(),
                ));
            }
        }

        let cal = Self {
            file: path.to_path_buf(),
            text,
            base,
            base_text,
            seed: parsed.seed,
            interval: parsed.interval,
            design: Design {
                points,
                fit_iterations: design.fit_iterations,
                fit_evaluations: design.fit_evaluations,
                fit_starts: design.fit_starts,
                simplex_step: design.simplex_step,
                profile_steps: design.profile_steps.clone(),
            },
            parameters,
            experiments,
            figures,
            quick,
        };
        cal.check_ranges()?;
        Ok(cal)
    }

    /// Every parameter alone at both ends of its range, then all of them at their middle, on the
    /// base scenario and every experiment, read by the scenario's validation.
    fn check_ranges(&self) -> Result<(), CalibrateError> {
        let d = self.parameters.len();
        let mut cases: Vec<RangeCase> = Vec::new();
        for (j, p) in self.parameters.iter().enumerate() {
            for end in [0.0, 1.0] {
                let v = p.at(end);
                cases.push((Some(j), p.settings(v), v));
            }
        }
        cases.push((None, self.settings(&self.values(&vec![0.5; d])), f64::NAN));
        for (j, settings, v) in cases {
            let fail = |message: String| match j {
                Some(j) => {
                    let p = &self.parameters[j];
                    CalibrateError::Invalid {
                        file: self.file.display().to_string(),
                        line: p.line,
                        key: format!("parameter '{}' ({})", p.name, p.keys.join(", ")),
                        value: v.to_string(),
                        message,
                    }
                }
                None => CalibrateError::Invalid {
                    file: self.file.display().to_string(),
                    line: self.parameters[0].line,
                    key: "every parameter".into(),
                    value: "the middle of its range".into(),
                    message,
                },
            };
            self.base_with(&settings)
                .map_err(|e| fail(format!("base scenario: {e}")))?;
            for k in 0..self.experiments.len() {
                self.template_with(k, &settings)
                    .map_err(|e| fail(format!("experiment '{}': {e}", self.experiments[k].name)))?;
            }
        }
        Ok(())
    }

    /// Parameter values at unit coordinates `u` (each clamped to [0, 1]).
    pub fn values(&self, u: &[f64]) -> Vec<f64> {
        self.parameters
            .iter()
            .zip(u)
            .map(|(p, u)| p.at(*u))
            .collect()
    }

    fn settings(&self, x: &[f64]) -> Vec<(String, Setting)> {
        let mut out: Vec<(String, Setting)> = Vec::new();
        for (key, s) in self
            .parameters
            .iter()
            .zip(x)
            .flat_map(|(p, v)| p.settings(*v))
        {
            match (out.iter_mut().find(|(k, _)| *k == key), s) {
                (Some((_, Setting::Scale(a))), Setting::Scale(b)) => *a *= b,
                _ => out.push((key, s)),
            }
        }
        out
    }

    /// Experiment `k`'s template with the parameters at `x`.
    pub fn template(
        &self,
        k: usize,
        x: &[f64],
    ) -> Result<Template, crate::scenario::ScenarioError> {
        self.template_with(k, &self.settings(x))
    }

    fn template_with(
        &self,
        k: usize,
        settings: &[(String, Setting)],
    ) -> Result<Template, crate::scenario::ScenarioError> {
        let e = &self.experiments[k];
        let file = e.scenario.display().to_string();
        let text = set_values(&e.text, &file, settings)?;
        let mut t = Template::parse(&text, &file, &e.template.nominal.name)?;
        t.nominal.source = Some(e.scenario.clone());
        Ok(t)
    }

    /// The base scenario's own text with the parameters at `x` (what `best.toml` holds), checked by
    /// the scenario's validation.
    pub fn base_scenario(&self, x: &[f64]) -> Result<String, crate::scenario::ScenarioError> {
        self.base_with(&self.settings(x))
    }

    fn base_with(
        &self,
        settings: &[(String, Setting)],
    ) -> Result<String, crate::scenario::ScenarioError> {
        let file = self.base.display().to_string();
        let text = set_values(&self.base_text, &file, settings)?;
        Template::parse(&text, &file, "calibrated_robot")?;
        Ok(text)
    }

    /// The fitted figures of the experiments `experiments` selects: what a likelihood over them
    /// sums.
    pub fn fitted_figures(&self, experiments: &[bool]) -> Vec<bool> {
        self.figures
            .iter()
            .map(|f| f.fitted && experiments[f.experiment])
            .collect()
    }

    /// The hold-out groups, in the order the experiments first name them.
    pub fn groups(&self) -> Vec<String> {
        let mut g: Vec<String> = Vec::new();
        for e in &self.experiments {
            if !g.contains(&e.group) {
                g.push(e.group.clone());
            }
        }
        g
    }
}

/// `text` (TOML) with `key = value` in its `[table]`: the table's line for the key replaced, else
/// the line added after the table's header, else the table added at the end.
fn set_in_table(text: &str, table: &str, key: &str, value: &str) -> String {
    use crate::report::paper::header_name as header;
    let sets_key = |l: &str| crate::report::paper::sets_key(l, key);
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let set = format!("{key} = {value}");
    match lines.iter().position(|l| header(l) == Some(table)) {
        Some(h) => {
            let end = lines[h + 1..]
                .iter()
                .position(|l| header(l).is_some())
                .map_or(lines.len(), |k| h + 1 + k);
            match (h + 1..end).find(|&k| sets_key(&lines[k])) {
                Some(k) => lines[k] = set,
                None => lines.insert(h + 1, set),
            }
        }
        None => {
            lines.push(String::new());
            lines.push(format!("[{table}]"));
            lines.push(set);
        }
    }
    let mut out = lines.join("\n");
    out.push('\n');
    out
}

/// One row of `paper_reference.csv`.
#[derive(Debug, Clone, Deserialize)]
struct ReferenceRow {
    experiment: String,
    metric: String,
    statistic: String,
    value: f64,
    unit: String,
    trials: usize,
    #[allow(dead_code)]
    source: String,
}

fn reference_rows(text: &str, path: &Path) -> Result<Vec<ReferenceRow>, CalibrateError> {
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let mut rows = Vec::new();
    for (k, r) in rd.deserialize::<ReferenceRow>().enumerate() {
        rows.push(r.map_err(|e| CalibrateError::Invalid {
            file: path.display().to_string(),
            line: k + 2,
            key: "row".into(),
            value: String::new(),
            message: e.to_string(),
        })?);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::set_in_table;

    #[test]
    fn a_key_is_set_in_its_table_replaced_added_or_in_a_new_table() {
        let text = "name = \"x\"\n[controller]\nalpha_gain = 2.0\n[camera]\nperiod_s = 0.1\n";
        // Added after the header, the other tables untouched.
        let added = set_in_table(text, "controller", "switching_policy", "\"paper\"");
        assert_eq!(
            added,
            "name = \"x\"\n[controller]\nswitching_policy = \"paper\"\nalpha_gain = 2.0\n\
             [camera]\nperiod_s = 0.1\n"
        );
        // Replaced where the table already sets it (and only there).
        let again = set_in_table(&added, "controller", "switching_policy", "\"search\"");
        assert_eq!(again.matches("switching_policy").count(), 1);
        assert!(again.contains("switching_policy = \"search\"\nalpha_gain"));
        // A key of the same prefix in another table is not it.
        let other = set_in_table(text, "camera", "period", "0.2");
        assert!(
            other.contains("[camera]\nperiod = 0.2\nperiod_s = 0.1\n"),
            "{other}"
        );
        // No such table: a new one at the end.
        let new = set_in_table(
            "name = \"x\"\n",
            "controller",
            "switching_policy",
            "\"paper\"",
        );
        assert_eq!(
            new,
            "name = \"x\"\n\n[controller]\nswitching_policy = \"paper\"\n"
        );
    }

    #[test]
    fn a_header_with_a_comment_is_its_table_and_an_array_line_is_no_header() {
        let text = "[controller]  # the loop\nfeedback_gain = [\n  [1.0],\n]\nbracket_dt_s = 3.0\n";
        let set = set_in_table(text, "controller", "bracket_dt_s", "2.0");
        assert_eq!(set.matches("[controller]").count(), 1, "{set}");
        assert_eq!(set.matches("bracket_dt_s").count(), 1, "{set}");
        assert!(set.contains("bracket_dt_s = 2.0"), "{set}");
    }
}
