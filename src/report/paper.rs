//! The main job (`mobipulator paper`, and `cargo run --release` with no arguments): the paper's §6
//! experiments — hexagon open and closed loop, switching point R open and closed loop — as batches of
//! at least the paper's trial counts; R under both switching policies (the default `search` and the
//! paper's §5.3 `paper`); the random-path benchmark (`scenarios/bench/random_paths.toml`) under both
//! policies on the ideal model and in closed-loop physics; every physics experiment on each robot base
//! (the prior `realistic_robot.toml` and, when it exists, `calibrated_robot.toml`). Then a table of
//! each of the paper's figures beside the harness's median and spread (`table.md`, `table.csv`), the
//! worst trial of each batch replayed into a viewer page (`view/<batch>.html`), and `index.html`
//! linking them with the figures.
//!
//! Layout of `OUT`: the first robot's batches in `OUT/<batch>/`, each further robot's in
//! `OUT/<robot>/<batch>/`; a batch is `<experiment>` under the default policy and
//! `<experiment>_policy_paper` under the paper's. A batch that is not its scenario file as written
//! (another base, another policy or plant) runs from the file composed for it, `OUT/<batch>/scenario.toml`.
//!
//! Not here: the figures (`plot::job`, which the command line runs after the batches).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::batch::trials::{runner_for, LociTrial, ReplayTrial};
use crate::batch::{
    draw_trial, load_template, read_trials, read_trials_with, run_batch, trial_row, BatchError,
    BatchSpec, TrialRunner, TrialTable, TrialWriter, Value,
};
use crate::control::SwitchingPolicy;
use crate::files::{csv_bytes, write_atomically, FileError};
use crate::scenario::sampling::Template;
use crate::scenario::ScenarioError;
use crate::sim::{LoopKind, PlantKind};
use crate::stats::{quantile, wilson};

/// What stops the main job.
#[derive(Debug, Error)]
pub enum PaperError {
    /// A batch could not run or be written.
    #[error(transparent)]
    Batch(#[from] BatchError),
    /// A file of the job could not be written.
    #[error(transparent)]
    File(#[from] FileError),
    /// A finished batch could not be read back for the table.
    #[error("reading the '{experiment}' batch: {source}")]
    Experiment {
        /// The batch's folder under `OUT`.
        experiment: String,
        /// Why.
        #[source]
        source: BatchError,
    },
    /// The built-in reference table is malformed.
    #[error("results/paper_reference.csv (built in) line {line}: {message}")]
    Reference {
        /// Its line (1-based, header included).
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A batch's scenario could not be composed, or did not say what it was composed to say.
    #[error("composing '{file}' from '{source_file}': {message}")]
    Compose {
        /// The composed file.
        file: PathBuf,
        /// The experiment's file it was composed from.
        source_file: PathBuf,
        /// What failed.
        message: String,
    },
    /// The experiment's file or the robot base could not be read for composing.
    #[error("composing '{file}': {source}")]
    ComposeScenario {
        /// The composed file.
        file: PathBuf,
        /// The scenario error, with the file and line it names.
        #[source]
        source: Box<ScenarioError>,
    },
    /// The worst trial of a batch could not be replayed or drawn.
    #[error("the worst trial of '{batch}': {message}")]
    View {
        /// The batch's folder under `OUT`.
        batch: String,
        /// What failed.
        message: String,
    },
    /// A robot base named on the command line is not a file.
    #[error("robot base '{0}': not a file")]
    Robot(PathBuf),
    /// A robot base that is not one: it sets what the experiments set, or is named twice.
    #[error("robot base '{file}': {message}")]
    RobotBase {
        /// The robot base.
        file: PathBuf,
        /// What is wrong, with the file and line where it stands.
        message: String,
    },
    /// A trial count out of its range.
    #[error("{flag} = {value}: {message}")]
    Trials {
        /// The flag (`--hexagon-trials`, …).
        flag: &'static str,
        /// The value given.
        value: usize,
        /// The range.
        message: String,
    },
}

/// The tables a robot base may not set: they are the experiment's (its path and start), and the
/// experiments' own would be replaced by them under the experiment's name.
const EXPERIMENT_TABLES: [&str; 2] = ["path", "start"];

impl PaperJob {
    /// Checks the job before anything runs: trial counts in range (the §6 experiments at least one,
    /// the random paths 0 to leave them out), each robot base a file named once that sets no
    /// experiment table.
    pub fn check(&self) -> Result<(), PaperError> {
        let max = crate::batch::MAX_TRIALS;
        for (flag, value, low) in [
            ("--hexagon-trials", self.hexagon_trials, 1),
            ("--switch-trials", self.switch_trials, 1),
            ("--random-paths", self.random_paths, 0),
            ("--random-paths-physics", self.random_paths_physics, 0),
        ] {
            if !(low..=max).contains(&value) {
                return Err(PaperError::Trials {
                    flag,
                    value,
                    message: format!("give {low} to {max} trials"),
                });
            }
        }
        let mut seen: Vec<(PathBuf, String)> = Vec::new();
        for r in &self.robots {
            if !r.is_file() {
                return Err(PaperError::Robot(r.clone()));
            }
            let canonical = r.canonicalize().unwrap_or_else(|_| r.clone());
            let label = crate::scenario::default_name(r);
            if let Some((first, _)) = seen.iter().find(|(c, _)| *c == canonical) {
                return Err(PaperError::RobotBase {
                    file: r.clone(),
                    message: format!(
                        "named twice ('{}'): each --robot runs every experiment, so name it once",
                        first.display()
                    ),
                });
            }
            if seen.iter().any(|(_, l)| *l == label) {
                return Err(PaperError::RobotBase {
                    file: r.clone(),
                    message: format!(
                        "another robot base is named '{label}' too: each robot's batches and \
                         table column are named by its file's name, so two of one name would \
                         share them; rename one"
                    ),
                });
            }
            seen.push((canonical, label));
            let (text, map) =
                crate::scenario::include::read(r).map_err(|e| PaperError::RobotBase {
                    file: r.clone(),
                    message: e.to_string(),
                })?;
            let Ok(table) = text.parse::<toml::Table>() else {
                continue; // not TOML: the composed scenario's parse names the line
            };
            for t in EXPERIMENT_TABLES {
                if table.contains_key(t) {
                    let at = crate::scenario::locate::key_position(&text, t)
                        .and_then(|(l, _)| map.source(l))
                        .map_or(String::new(), |(f, l)| format!(" ({f}, line {l})"));
                    return Err(PaperError::RobotBase {
                        file: r.clone(),
                        message: format!(
                            "sets [{t}]{at}, which is the experiment's: a robot base sets the \
                             robot, its physics, camera and controller; run a whole scenario with \
                             `batch`"
                        ),
                    });
                }
            }
        }
        Ok(())
    }
}

/// The paper's §6 experiments, in the order the statistics list them.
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
/// Paths of the random-path benchmark per policy on the ideal model: about 0.25 CPU-s each, so the
/// two policies cost about 20 CPU-s; a completion rate of 40 paths has a Wilson interval of about
/// ±15 points, enough to tell the policies apart when they differ in kind.
pub const RANDOM_PATHS_IDEAL: usize = 40;
/// Paths of the random-path benchmark per policy and robot in closed-loop physics (about 0.4 CPU-s
/// each).
pub const RANDOM_PATHS_PHYSICS: usize = 20;
/// The prior robot base: the experiments' files are written on it.
pub const PRIOR_ROBOT: &str = "realistic_robot.toml";
/// The calibrated robot base, shown beside the prior when it exists.
pub const CALIBRATED_ROBOT: &str = "calibrated_robot.toml";
/// The random-path benchmark, under the scenarios folder.
pub const RANDOM_PATHS: &str = "bench/random_paths.toml";

/// The robot bases the job runs on by default: the prior and, when it exists, the calibrated one.
pub fn default_robots(scenarios: &Path) -> Vec<PathBuf> {
    [PRIOR_ROBOT, CALIBRATED_ROBOT]
        .iter()
        .map(|f| scenarios.join(f))
        .filter(|p| p.is_file())
        .collect()
}

/// One experiment of the job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiment {
    /// §6.1: the hexagon, open loop.
    HexagonOpenLoop,
    /// §6.2: the hexagon, closed loop.
    HexagonClosedLoop,
    /// §6.3: switching point R, open loop.
    SwitchROpenLoop,
    /// §6.3: switching point R, closed loop.
    SwitchRClosedLoop,
    /// The random-path benchmark on the ideal model (its file as it stands).
    RandomPathsIdeal,
    /// The random-path benchmark in closed-loop physics on a robot base.
    RandomPathsClosedLoop,
}

impl Experiment {
    /// Every experiment, in the order the job runs and the table lists them.
    pub const ALL: [Experiment; 6] = [
        Experiment::HexagonOpenLoop,
        Experiment::HexagonClosedLoop,
        Experiment::SwitchROpenLoop,
        Experiment::SwitchRClosedLoop,
        Experiment::RandomPathsIdeal,
        Experiment::RandomPathsClosedLoop,
    ];

    /// The experiment's name (its batch folder under the default policy).
    pub fn name(self) -> &'static str {
        match self {
            Experiment::HexagonOpenLoop => "hexagon_open_loop",
            Experiment::HexagonClosedLoop => "hexagon_closed_loop",
            Experiment::SwitchROpenLoop => "switch_r_open_loop",
            Experiment::SwitchRClosedLoop => "switch_r_closed_loop",
            Experiment::RandomPathsIdeal => "random_paths_ideal",
            Experiment::RandomPathsClosedLoop => "random_paths_closed_loop",
        }
    }

    /// The experiment of a name ([`Self::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.name() == name)
    }

    /// Its scenario file under the scenarios folder.
    fn source(self) -> String {
        match self {
            Experiment::RandomPathsIdeal | Experiment::RandomPathsClosedLoop => {
                RANDOM_PATHS.to_string()
            }
            e => format!("{}.toml", e.name()),
        }
    }

    /// The switching policies it runs under: the hexagon meets no switching point, so only the
    /// default; the rest under both.
    pub fn policies(self) -> &'static [SwitchingPolicy] {
        match self {
            Experiment::HexagonOpenLoop | Experiment::HexagonClosedLoop => {
                &[SwitchingPolicy::Search]
            }
            _ => &[SwitchingPolicy::Search, SwitchingPolicy::Paper],
        }
    }

    /// The controller keys it writes under a policy beyond `switching_policy` (key, TOML value):
    /// R in closed loop under the paper's policy runs §6.3's loop as `scenarios/calibration.toml`
    /// reads it (README, *What the 1.4 cm is*) — §6.2's correction held while a switching point is
    /// escaped (`escape_feedback = false`), and a repetition the noisy measured shape admits none
    /// of placed from the model's prediction (`escape_from_model = true`) — so that the job's
    /// calibrated-robot rows run the loop the calibration fitted.
    pub fn loop_keys(self, policy: SwitchingPolicy) -> &'static [(&'static str, bool)] {
        match (self, policy) {
            (Experiment::SwitchRClosedLoop, SwitchingPolicy::Paper) => {
                &[("escape_feedback", false), ("escape_from_model", true)]
            }
            _ => &[],
        }
    }

    /// Whether it runs on each robot base (the ideal model has none: the controller's own model).
    pub fn per_robot(self) -> bool {
        self != Experiment::RandomPathsIdeal
    }

    /// The plant and loop it forces on its file, if any.
    fn plant(self) -> Option<(PlantKind, LoopKind)> {
        match self {
            Experiment::RandomPathsIdeal => Some((PlantKind::Kinematic, LoopKind::Open)),
            Experiment::RandomPathsClosedLoop => Some((PlantKind::Physics, LoopKind::Closed)),
            _ => None,
        }
    }
}

/// The batch folder's name of an experiment under a policy.
pub fn batch_name(experiment: Experiment, policy: SwitchingPolicy) -> String {
    if policy == SwitchingPolicy::default() {
        experiment.name().to_string()
    } else {
        format!("{}_policy_{}", experiment.name(), policy.label())
    }
}

/// A robot base the job runs on.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Its file; `None`: the experiments' files as written (no robot base was found).
    pub file: Option<PathBuf>,
    /// Its name in the table (the file's stem).
    pub label: String,
    /// Its folder under `OUT` (empty for the first robot).
    pub folder: PathBuf,
}

/// The main job's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperJob {
    /// Folder of the scenario files (`<experiment>.toml`, `bench/random_paths.toml`).
    pub scenarios: PathBuf,
    /// Where the batches (`<experiment>/`) and the table go.
    pub out: PathBuf,
    /// Trials of each hexagon experiment.
    pub hexagon_trials: usize,
    /// Trials of each switching-point-R experiment.
    pub switch_trials: usize,
    /// Paths of the random-path benchmark per policy on the ideal model (0: not run).
    pub random_paths: usize,
    /// Paths of the random-path benchmark per policy and robot in closed-loop physics (0: not run).
    pub random_paths_physics: usize,
    /// Robot bases; the first is the one the experiments' files name (they run as written on it).
    /// Empty: the files as written.
    pub robots: Vec<PathBuf>,
    /// The batch seed of every batch.
    pub seed: u64,
    /// Worker threads (the output does not depend on it).
    pub jobs: usize,
    /// Draw progress bars on stderr.
    pub progress: bool,
}

/// One batch the job runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// What it runs.
    pub experiment: Experiment,
    /// Under which switching policy.
    pub policy: SwitchingPolicy,
    /// Index into [`PaperJob::robot_list`]; `None` for the ideal model.
    pub robot: Option<usize>,
    /// Its folder, relative to `OUT`.
    pub dir: PathBuf,
    /// Its trial count.
    pub trials: usize,
}

impl Plan {
    /// The batch's name: its folder's last part.
    pub fn name(&self) -> String {
        batch_name(self.experiment, self.policy)
    }
}

impl PaperJob {
    /// The default job: `scenarios/` into `results/paper/`, seed 1.
    pub fn default_job(jobs: usize) -> Self {
        let scenarios = PathBuf::from("scenarios");
        Self {
            robots: default_robots(&scenarios),
            scenarios,
            out: PathBuf::from("results/paper"),
            hexagon_trials: HEXAGON_TRIALS,
            switch_trials: SWITCH_TRIALS,
            random_paths: RANDOM_PATHS_IDEAL,
            random_paths_physics: RANDOM_PATHS_PHYSICS,
            seed: 1,
            jobs,
            progress: false,
        }
    }

    /// The robot bases with their labels and folders.
    pub fn robot_list(&self) -> Vec<Robot> {
        if self.robots.is_empty() {
            return vec![Robot {
                file: None,
                label: "as written".into(),
                folder: PathBuf::new(),
            }];
        }
        self.robots
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let label = crate::scenario::default_name(p);
                Robot {
                    file: Some(p.clone()),
                    folder: if k == 0 {
                        PathBuf::new()
                    } else {
                        PathBuf::from(&label)
                    },
                    label,
                }
            })
            .collect()
    }

    fn trials_of(&self, e: Experiment) -> usize {
        match e {
            Experiment::HexagonOpenLoop | Experiment::HexagonClosedLoop => self.hexagon_trials,
            Experiment::SwitchROpenLoop | Experiment::SwitchRClosedLoop => self.switch_trials,
            Experiment::RandomPathsIdeal => self.random_paths,
            Experiment::RandomPathsClosedLoop => self.random_paths_physics,
        }
    }

    /// Every batch of the job, in the order it runs them: each robot's experiments, then the ideal
    /// model's. A random-path count of 0 leaves that benchmark out.
    pub fn plans(&self) -> Vec<Plan> {
        let robots = self.robot_list();
        let mut plans = Vec::new();
        for (k, r) in robots.iter().enumerate() {
            for e in Experiment::ALL.into_iter().filter(|e| e.per_robot()) {
                for &policy in e.policies() {
                    plans.push(Plan {
                        experiment: e,
                        policy,
                        robot: Some(k),
                        dir: r.folder.join(batch_name(e, policy)),
                        trials: self.trials_of(e),
                    });
                }
            }
        }
        for &policy in Experiment::RandomPathsIdeal.policies() {
            plans.push(Plan {
                experiment: Experiment::RandomPathsIdeal,
                policy,
                robot: None,
                dir: PathBuf::from(batch_name(Experiment::RandomPathsIdeal, policy)),
                trials: self.random_paths,
            });
        }
        let random = [
            Experiment::RandomPathsIdeal,
            Experiment::RandomPathsClosedLoop,
        ];
        plans.retain(|p| !(random.contains(&p.experiment) && p.trials == 0));
        plans
    }

    /// The scenario template of a batch: its experiment's file as written when that is what the
    /// batch runs, else the file composed for it in `OUT/<batch>/scenario.toml`.
    pub fn template(&self, plan: &Plan) -> Result<Template, PaperError> {
        let source = self.scenarios.join(plan.experiment.source());
        let written = load_template(&source)?;
        let robots = self.robot_list();
        // The robot's file stands in for the experiment's base unless it is that very file.
        let base = plan
            .robot
            .and_then(|k| robots[k].file.clone())
            .filter(|robot| {
                let own = written
                    .nominal
                    .file
                    .base
                    .as_ref()
                    .map(|b| source.parent().unwrap_or(Path::new(".")).join(b));
                !own.is_some_and(|own| same_file(&own, robot))
            });
        let mut edits: Vec<(&str, &str, String)> = Vec::new();
        if written.nominal.file.controller.switching_policy != plan.policy {
            edits.push((
                "controller",
                "switching_policy",
                format!("{:?}", plan.policy.label()),
            ));
        }
        let loop_keys = plan.experiment.loop_keys(plan.policy);
        let written_ctl = &written.nominal.file.controller;
        for &(key, value) in loop_keys {
            if loop_key(written_ctl, key) != Some(value) {
                edits.push(("controller", key, value.to_string()));
            }
        }
        if let Some((plant, lp)) = plan.experiment.plant() {
            let sim = &written.nominal.file.simulation;
            if sim.plant != plant {
                edits.push(("simulation", "plant", format!("{:?}", plant.label())));
            }
            if sim.loop_kind != lp {
                edits.push(("simulation", "loop", format!("{:?}", lp.label())));
            }
        }
        if base.is_none() && edits.is_empty() {
            return Ok(written);
        }
        let file = self.out.join(&plan.dir).join("scenario.toml");
        let (joined, _) = match &base {
            Some(b) => crate::scenario::include::read_with_base(&source, b),
            None => crate::scenario::include::read(&source),
        }
        .map_err(|e| PaperError::ComposeScenario {
            file: file.clone(),
            source: Box::new(e),
        })?;
        let compose_error = |message: String| PaperError::Compose {
            file: file.clone(),
            source_file: source.clone(),
            message,
        };
        let mut header = format!(
            "# Composed by `mobipulator paper` from '{}'",
            source.display()
        );
        if let Some(b) = &base {
            header.push_str(&format!(" on the robot base '{}'", b.display()));
        }
        for (table, key, value) in &edits {
            header.push_str(&format!(", with {table}.{key} = {value}"));
        }
        header.push_str(". It stands alone: `mobipulator batch` runs it as the paper job did.\n");
        let text = compose(&joined, &plan.name(), &edits).map_err(compose_error)?;
        write_atomically(&file, format!("{header}{text}").as_bytes())?;
        let t = load_template(&file)?;
        // The edits are checked on what the scenario now says, not on the text.
        let (sim, ctl) = (&t.nominal.file.simulation, &t.nominal.file.controller);
        let mut wrong = Vec::new();
        if ctl.switching_policy != plan.policy {
            wrong.push(format!(
                "switching_policy is {}, not {}",
                ctl.switching_policy.label(),
                plan.policy.label()
            ));
        }
        for &(key, value) in loop_keys {
            if loop_key(ctl, key) != Some(value) {
                wrong.push(format!("{key} is not {value}"));
            }
        }
        if let Some((plant, lp)) = plan.experiment.plant() {
            if (sim.plant, sim.loop_kind) != (plant, lp) {
                wrong.push(format!(
                    "plant and loop are {} {}, not {} {}",
                    sim.plant.label(),
                    sim.loop_kind.label(),
                    plant.label(),
                    lp.label()
                ));
            }
        }
        if !wrong.is_empty() {
            return Err(compose_error(wrong.join("; ")));
        }
        Ok(t)
    }
}

/// The value of one of [`Experiment::loop_keys`]' keys in a scenario's controller.
fn loop_key(ctl: &crate::control::ControllerParams, key: &str) -> Option<bool> {
    match key {
        "escape_feedback" => Some(ctl.escape_feedback),
        "escape_from_model" => Some(ctl.escape_from_model),
        _ => None,
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Whether a line is a table header (`[name]` or `[[name]]`, a comment after it allowed), and its
/// name; a line of a multi-line array (`[0.1, 0.2],`) is not.
/// The table a TOML header line opens (`[a.b]`, `[[a]]`, a trailing comment allowed), or `None`
/// (also for a line of a multi-line array such as `  [0.0, 0.1],`).
pub(crate) fn header_name(line: &str) -> Option<&str> {
    let t = line.trim();
    let t = t.split('#').next().unwrap_or("").trim();
    let inner = t.strip_prefix('[')?.strip_suffix(']')?;
    let inner = inner
        .strip_prefix('[')
        .and_then(|i| i.strip_suffix(']'))
        .unwrap_or(inner)
        .trim();
    let ok = !inner.is_empty()
        && inner
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | ' '));
    ok.then_some(inner)
}

/// Whether `line` sets `key` (`key = …`).
pub(crate) fn sets_key(line: &str, key: &str) -> bool {
    line.trim_start()
        .strip_prefix(key)
        .is_some_and(|rest| rest.trim_start().starts_with('='))
}

/// A joined scenario text made to stand alone and run one batch: its `base` line commented out (the
/// base is joined in already), its `name` set, and `table.key = value` set for each edit (replacing
/// the key's line, added under the table's header, or a new table at the end).
fn compose(joined: &str, name: &str, edits: &[(&str, &str, String)]) -> Result<String, String> {
    let mut lines: Vec<String> = joined.lines().map(String::from).collect();
    let head = lines
        .iter()
        .position(|l| header_name(l).is_some())
        .unwrap_or(lines.len());
    let mut named = false;
    for l in &mut lines[..head] {
        if sets_key(l, "base") {
            *l = format!("# (joined in) {l}");
        } else if sets_key(l, "name") {
            *l = format!("name = {name:?}");
            named = true;
        }
    }
    if !named {
        lines.insert(0, format!("name = {name:?}"));
    }
    for (table, key, value) in edits {
        let set = format!("{key} = {value}");
        match lines.iter().position(|l| header_name(l) == Some(*table)) {
            Some(h) => {
                let end = lines[h + 1..]
                    .iter()
                    .position(|l| header_name(l).is_some())
                    .map_or(lines.len(), |k| h + 1 + k);
                match (h + 1..end).find(|&k| sets_key(&lines[k], key)) {
                    Some(k) => {
                        if lines[k].trim_end().ends_with(['{', '[']) {
                            return Err(format!("{table}.{key} spans lines; cannot set it"));
                        }
                        lines[k] = set;
                    }
                    None => lines.insert(h + 1, set),
                }
            }
            None => {
                if lines.iter().any(|l| sets_key(l, table)) {
                    return Err(format!(
                        "[{table}] is written inline; cannot add {key} to it"
                    ));
                }
                lines.push(String::new());
                lines.push(format!("[{table}]"));
                lines.push(set);
            }
        }
    }
    let mut out = lines.join("\n");
    out.push('\n');
    Ok(out)
}

/// What the main job did.
#[derive(Debug, Clone)]
pub struct PaperOutcome {
    /// The table, one row per figure, batch and robot.
    pub rows: Vec<TableRow>,
    /// The table as Markdown (as written to `table.md`).
    pub markdown: String,
    /// The files written besides the batches.
    pub written: Vec<PathBuf>,
    /// Each batch, with its worst trial's viewer.
    pub batches: Vec<BatchView>,
    /// The robot bases, in the table's column order.
    pub robots: Vec<Robot>,
}

/// A batch as the index shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchView {
    /// The batch.
    pub plan: Plan,
    /// Robot label ("ideal model" for the ideal benchmark).
    pub robot: String,
    /// Its trials.
    pub trials: usize,
    /// Trials that ran (the rest could not, e.g. an invalid draw).
    pub ran: usize,
    /// Trials that were a `success`.
    pub successes: usize,
    /// Its worst trial, replayed (`None` when no trial ran).
    pub worst: Option<WorstView>,
}

/// The worst trial of a batch, replayed.
#[derive(Debug, Clone, PartialEq)]
pub struct WorstView {
    /// Which trial and why.
    pub worst: Worst,
    /// Its viewer page and trajectory CSV, relative to `OUT`.
    pub page: PathBuf,
    /// Its trajectory CSV, relative to `OUT`.
    pub trajectory: PathBuf,
    /// Whether the replay's `trials.csv` row equals the batch's byte for byte.
    pub reproduced: bool,
}

/// A batch's worst trial and what made it the worst.
#[derive(Debug, Clone, PartialEq)]
pub struct Worst {
    /// The trial's index.
    pub trial: usize,
    /// Whether it was a `success`.
    pub success: bool,
    /// Its `max_position_deviation_m` (NaN when not measured).
    pub path_error_m: f64,
    /// Its `failure_class` (empty on success).
    pub failure_class: String,
    /// Its `mode_lost_reason` (empty when drive was kept).
    pub mode_lost_reason: String,
}

impl Worst {
    /// Why it is not a success, in words (or "a success").
    pub fn verdict(&self) -> String {
        if self.success {
            return "a success".into();
        }
        let mut why = Vec::new();
        if !self.failure_class.is_empty() {
            why.push(self.failure_class.clone());
        }
        if !self.mode_lost_reason.is_empty() {
            why.push(format!("drive lost: {}", self.mode_lost_reason));
        }
        if why.is_empty() {
            "not a success".into()
        } else {
            format!("not a success ({})", why.join("; "))
        }
    }
}

/// How the worst trial is chosen, as the index and README state it.
pub const WORST_RULE: &str = "of the trials that ran, one that is not a success before any that \
     is; among those, the largest max_position_deviation_m (the sheet's largest distance from \
     x_P(s)); on a tie, the lowest trial index";

/// The worst trial of a batch by [`WORST_RULE`]; `None` when no trial ran.
pub fn worst_trial(t: &TrialTable) -> Option<Worst> {
    let col = |name: &str| t.columns.metric(name);
    let (success, error, class, lost) = (
        col("success"),
        col("max_position_deviation_m"),
        col("failure_class"),
        col("mode_lost_reason"),
    );
    let candidates = t.rows.iter().filter(|r| r.ok()).map(|r| {
        let get = |c: Option<usize>| c.and_then(|c| r.metric(c));
        Worst {
            trial: r.trial,
            success: get(success).and_then(|v| v.flag()).unwrap_or(false),
            path_error_m: get(error).and_then(|v| v.number()).unwrap_or(f64::NAN),
            failure_class: get(class).and_then(label).unwrap_or_default().to_string(),
            mode_lost_reason: get(lost).and_then(label).unwrap_or_default().to_string(),
        }
    });
    // NaN errors rank below every number; ties go to the lower trial.
    let error = |w: &Worst| {
        if w.path_error_m.is_nan() {
            f64::NEG_INFINITY
        } else {
            w.path_error_m
        }
    };
    candidates.min_by(|a, b| {
        a.success
            .cmp(&b.success)
            .then(error(b).total_cmp(&error(a)))
            .then(a.trial.cmp(&b.trial))
    })
}

/// Runs every batch of the job (the hexagon ones keep each trial's locus), writes the table, and
/// replays each batch's worst trial into its viewer. `on_batch` hears each finished batch: its
/// folder, trials and wall time (s).
pub fn run(
    job: &PaperJob,
    mut on_batch: impl FnMut(&str, usize, f64),
) -> Result<PaperOutcome, PaperError> {
    job.check()?;
    let robots = job.robot_list();
    let mut finished = Vec::new();
    for plan in job.plans() {
        let template = job.template(&plan)?;
        let spec = BatchSpec {
            trials: plan.trials,
            seed: job.seed,
            jobs: job.jobs,
            out: job.out.join(&plan.dir),
            resume: false,
            shard: None,
            progress: job.progress,
        };
        let started = std::time::Instant::now();
        let runner: Box<dyn TrialRunner> = if LOCI_EXPERIMENTS.contains(&plan.experiment.name()) {
            Box::new(LociTrial::new(spec.out.join("loci")))
        } else {
            runner_for(&template.nominal)
        };
        let run = run_batch(&template, runner.as_ref(), &spec)?;
        // The worst trial is chosen from the rows, read back from the batch's `trials.csv`.
        let t = read_trials_with(&spec.out, &runner.metrics())?;
        on_batch(
            &plan.dir.display().to_string(),
            run.trials,
            started.elapsed().as_secs_f64(),
        );
        finished.push((plan, template, t));
    }
    // The worst trials replay in parallel, one per worker; each writes only its own files.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(job.jobs.max(1))
        .build()
        .map_err(|e| BatchError::Threads {
            jobs: job.jobs,
            message: e.to_string(),
        })?;
    let views: Vec<Result<Option<WorstView>, PaperError>> = pool.install(|| {
        use rayon::prelude::*;
        finished
            .par_iter()
            .map(|(plan, template, t)| view_worst(job, plan, template, t))
            .collect()
    });
    let mut batches = Vec::new();
    for ((plan, _, t), worst) in finished.into_iter().zip(views) {
        let success = t.columns.metric("success");
        batches.push(BatchView {
            robot: plan
                .robot
                .map_or(IDEAL_MODEL.to_string(), |k| robots[k].label.clone()),
            trials: t.rows.len(),
            ran: t.ran(),
            successes: t
                .rows
                .iter()
                .filter(|r| success.and_then(|c| r.metric(c)).and_then(|v| v.flag()) == Some(true))
                .count(),
            worst: worst?,
            plan,
        });
    }
    let rows = table(job)?;
    let markdown = render_table(&rows, &robots);
    let (md, csv) = (job.out.join("table.md"), job.out.join("table.csv"));
    write_atomically(&md, markdown.as_bytes())?;
    write_atomically(&csv, &csv_bytes(&rows)?)?;
    Ok(PaperOutcome {
        rows,
        markdown,
        written: vec![md, csv],
        batches,
        robots,
    })
}

/// Replays the worst trial of a finished batch as `simulate --batch DIR --trial N` does and writes
/// its viewer page and trajectory into the robot's `view/` folder; a physics trial's page overlays
/// the same draw run in the other loop.
fn view_worst(
    job: &PaperJob,
    plan: &Plan,
    template: &Template,
    t: &TrialTable,
) -> Result<Option<WorstView>, PaperError> {
    let Some(worst) = worst_trial(t) else {
        return Ok(None);
    };
    let err = |message: String| PaperError::View {
        batch: plan.dir.display().to_string(),
        message,
    };
    let runner = ReplayTrial::default();
    let row = trial_row(template, &runner, job.seed, worst.trial);
    let writer = TrialWriter::new(t.columns.clone());
    let reproduced = t
        .rows
        .iter()
        .find(|r| r.trial == worst.trial)
        .is_some_and(|theirs| writer.row(theirs) == writer.row(&row));
    let (rows, _) = runner
        .take()
        .ok_or_else(|| err(format!("trial {} did not run again", worst.trial)))?;
    if rows.is_empty() {
        return Err(err(format!(
            "trial {} left no trajectory rows",
            worst.trial
        )));
    }
    let (tseed, sc, _) = draw_trial(template, job.seed, worst.trial);
    let sc = sc.map_err(|e| err(e.to_string()))?;
    let own = sc.batch_trial(tseed);
    let mut traces = vec![crate::view::Trace {
        label: format!("trial {} ({} loop)", worst.trial, own.loop_kind.label()),
        rows: rows.clone(),
    }];
    // On the physics plant, the same robot and draw in the other loop, overlaid: how much of the
    // error feedback takes out (open loop), or what the robot does without it (closed loop).
    if own.plant == PlantKind::Physics {
        let other = match own.loop_kind {
            LoopKind::Open => LoopKind::Closed,
            LoopKind::Closed => LoopKind::Open,
        };
        let setup = crate::sim::TrialSetup {
            loop_kind: other,
            ..own.clone()
        };
        let mut other_rows = Vec::new();
        if crate::sim::run_trial(&setup, |r| other_rows.push(r)).is_ok() && !other_rows.is_empty() {
            traces.push(crate::view::Trace {
                label: format!("the same draw, {} loop", other.label()),
                rows: other_rows,
            });
        }
    }
    let folder = plan.dir.parent().unwrap_or(Path::new("")).join("view");
    let (page, trajectory) = (
        folder.join(format!("{}.html", plan.name())),
        folder.join(format!("{}.csv", plan.name())),
    );
    let title = format!(
        "{}: trial {}, the worst ({})",
        plan.dir.display(),
        worst.trial,
        worst.verdict()
    );
    let html =
        crate::view::page(&title, &traces, &sc.region()).map_err(|e| err(format!("{e:#}")))?;
    write_atomically(&job.out.join(&trajectory), &csv_bytes(&rows)?)?;
    write_atomically(&job.out.join(&page), &html)?;
    Ok(Some(WorstView {
        worst,
        page,
        trajectory,
        reproduced,
    }))
}

/// One line of the table: one figure of one batch.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TableRow {
    /// The experiment's name.
    pub experiment: String,
    /// The switching policy (`search`, `paper`).
    pub policy: String,
    /// The robot base's name, or `ideal model`.
    pub robot: String,
    /// The figure: a `trials.csv` metric (`_deg` ones converted from `_rad`).
    pub metric: String,
    /// The paper's figure, as text.
    pub paper: String,
    /// The harness's figure, as text.
    pub harness: String,
    /// Trials of the batch.
    pub trials: usize,
}

/// A label cell's text.
fn label(v: &Value) -> Option<&str> {
    match v {
        Value::Label(s) => Some(s),
        _ => None,
    }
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

/// The harness's side of one figure.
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
    if statistic == "classes" {
        let Some(c) = t.columns.metric(col) else {
            return "not measured".into();
        };
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        for r in &t.rows {
            match r.metric(c).and_then(label) {
                Some("") => {}
                Some(l) => *counts.entry(l).or_default() += 1,
                None => *counts.entry("did not run").or_default() += 1,
            }
        }
        if counts.is_empty() {
            return "none".into();
        }
        return counts
            .iter()
            .map(|(l, n)| format!("{l} {n}"))
            .collect::<Vec<_>>()
            .join(", ");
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

/// The random-path benchmark's figures: (experiment, metric, statistic, the paper's side).
const RANDOM_PATH_FIGURES: [(Experiment, &str, &str, &str); 6] = [
    (
        Experiment::RandomPathsIdeal,
        "completed",
        "rate",
        "any path completes (Corollary 3, §5)",
    ),
    (
        Experiment::RandomPathsIdeal,
        "bracket_repetitions",
        "median",
        "—",
    ),
    (
        Experiment::RandomPathsIdeal,
        "failure_class",
        "classes",
        "—",
    ),
    (
        Experiment::RandomPathsClosedLoop,
        "success",
        "rate",
        "— (not run in the paper)",
    ),
    (
        Experiment::RandomPathsClosedLoop,
        "completed",
        "rate",
        "— (not run in the paper)",
    ),
    (
        Experiment::RandomPathsClosedLoop,
        "failure_class",
        "classes",
        "—",
    ),
];

/// Builds the table from the job's finished batches: each of the paper's figures for each policy
/// and robot its experiment ran under, then the random-path benchmark's.
pub fn table(job: &PaperJob) -> Result<Vec<TableRow>, PaperError> {
    let robots = job.robot_list();
    let plans = job.plans();
    let mut cache: BTreeMap<PathBuf, TrialTable> = BTreeMap::new();
    let mut read = |dir: &Path| -> Result<TrialTable, PaperError> {
        if let Some(t) = cache.get(dir) {
            return Ok(t.clone());
        }
        let t = read_trials(&job.out.join(dir)).map_err(|source| PaperError::Experiment {
            experiment: dir.display().to_string(),
            source,
        })?;
        cache.insert(dir.to_path_buf(), t.clone());
        Ok(t)
    };
    let robot_label = |p: &Plan| {
        p.robot
            .map_or(IDEAL_MODEL.to_string(), |k| robots[k].label.clone())
    };
    let mut rows = Vec::new();
    let mut rd = csv::Reader::from_reader(REFERENCE.as_bytes());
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
        let Some(e) = Experiment::from_name(exp) else {
            return Err(PaperError::Reference {
                line: k + 2,
                message: format!("experiment '{exp}' is not one the job runs"),
            });
        };
        for &policy in e.policies() {
            for p in plans
                .iter()
                .filter(|p| p.experiment == e && p.policy == policy)
            {
                let t = read(&p.dir)?;
                rows.push(TableRow {
                    experiment: exp.to_string(),
                    policy: policy.label().to_string(),
                    robot: robot_label(p),
                    metric: metric.to_string(),
                    paper: paper_figure(value, statistic, unit, trials),
                    harness: harness_figure(&t, metric, statistic, unit),
                    trials: t.rows.len(),
                });
            }
        }
    }
    for (e, metric, statistic, paper) in RANDOM_PATH_FIGURES {
        for &policy in e.policies() {
            for p in plans
                .iter()
                .filter(|p| p.experiment == e && p.policy == policy)
            {
                let t = read(&p.dir)?;
                rows.push(TableRow {
                    experiment: e.name().to_string(),
                    policy: policy.label().to_string(),
                    robot: robot_label(p),
                    metric: metric.to_string(),
                    paper: paper.to_string(),
                    harness: harness_figure(&t, metric, statistic, ""),
                    trials: t.rows.len(),
                });
            }
        }
    }
    Ok(rows)
}

/// The table laid out wide: its header and lines, one line per experiment, policy and figure, a
/// column pair (figure, trials) per robot base. The ideal model's lines have no robot: their figure
/// stands in the first robot's column (`true` when there is such a line and more than one robot).
pub fn wide_table(rows: &[TableRow], robots: &[Robot]) -> (Vec<String>, Vec<Vec<String>>, bool) {
    let mut header: Vec<String> = ["experiment", "policy", "figure", "paper"]
        .map(String::from)
        .to_vec();
    for r in robots {
        header.push(r.label.clone());
        header.push("trials".into());
    }
    let mut keys: Vec<(&str, &str, &str, &str)> = Vec::new();
    for r in rows {
        let k = (
            r.experiment.as_str(),
            r.policy.as_str(),
            r.metric.as_str(),
            r.paper.as_str(),
        );
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut ideal = false;
    let mut lines = Vec::new();
    for (exp, policy, metric, paper) in keys {
        let mut line: Vec<String> = [exp, policy, metric, paper].map(String::from).to_vec();
        let of_key = |r: &&TableRow| {
            r.experiment == exp && r.policy == policy && r.metric == metric && r.paper == paper
        };
        for (k, robot) in robots.iter().enumerate() {
            let cell = rows
                .iter()
                .filter(of_key)
                .find(|r| r.robot == robot.label || (k == 0 && r.robot == IDEAL_MODEL));
            match cell {
                Some(r) => {
                    ideal |= r.robot == IDEAL_MODEL;
                    line.push(r.harness.clone());
                    line.push(r.trials.to_string());
                }
                None => line.extend(["—".to_string(), "—".to_string()]),
            }
        }
        lines.push(line);
    }
    (header, lines, ideal && robots.len() > 1)
}

/// What the table says under itself when the ideal model's lines share the first robot's column.
pub const IDEAL_NOTE: &str = "random_paths_ideal runs the controller's own model, which no robot \
     base enters: one batch, shown in the first robot's column.";

/// The robot label of the ideal model's batches.
pub const IDEAL_MODEL: &str = "ideal model";

/// The table as Markdown ([`wide_table`]).
pub fn render_table(rows: &[TableRow], robots: &[Robot]) -> String {
    let (header, lines, ideal) = wide_table(rows, robots);
    let mut s = format!(
        "| {} |\n|{}\n",
        header.join(" | "),
        "---|".repeat(header.len())
    );
    for l in lines {
        s.push_str(&format!("| {} |\n", l.join(" | ")));
    }
    if ideal {
        s.push_str(&format!("\n{IDEAL_NOTE}\n"));
    }
    s
}

/// A path relative to `OUT` as a link (forward slashes).
fn href(p: &Path) -> String {
    p.components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

/// Writes `OUT/index.html`: the table, every figure in `figures` (paths under `OUT`, with what each
/// shows), and each batch with its worst trial's viewer. Returns the page's path.
pub fn write_index(
    job: &PaperJob,
    outcome: &PaperOutcome,
    figures: &[(PathBuf, String)],
) -> Result<PathBuf, PaperError> {
    use crate::view::index::{index_page, BatchEntry, IndexPage, Link, WorstEntry};
    let (table_header, table_lines, ideal) = wide_table(&outcome.rows, &outcome.robots);
    let robots: Vec<String> = outcome
        .robots
        .iter()
        .map(|r| match &r.file {
            Some(f) => format!("{} ({})", r.label, f.display()),
            None => r.label.clone(),
        })
        .collect();
    let figures = figures
        .iter()
        .filter_map(|(p, what)| {
            let rel = p.strip_prefix(&job.out).ok()?;
            Some(Link {
                href: href(rel),
                text: format!("{}: {what}", href(rel)),
            })
        })
        .collect();
    let batches = outcome
        .batches
        .iter()
        .map(|b| {
            let ok = b.trials - b.ran;
            let mut summary = format!("{}/{} succeeded", b.successes, b.trials);
            if ok > 0 {
                summary.push_str(&format!(", {ok} could not run"));
            }
            BatchEntry {
                batch: href(&b.plan.dir),
                robot: b.robot.clone(),
                policy: b.plan.policy.label().to_string(),
                summary,
                worst: b.worst.as_ref().map(|w| {
                    let mut why = w.worst.verdict();
                    if !w.worst.path_error_m.is_nan() {
                        why.push_str(&format!(
                            "; path error {:.1} cm",
                            100.0 * w.worst.path_error_m
                        ));
                    }
                    if !w.reproduced {
                        why.push_str("; its replay did NOT reproduce the batch's row");
                    }
                    WorstEntry {
                        trial: w.worst.trial,
                        why,
                        viewer: Link {
                            href: href(&w.page),
                            text: "viewer".into(),
                        },
                        trajectory: Link {
                            href: href(&w.trajectory),
                            text: "trajectory CSV".into(),
                        },
                        replay: format!(
                            "mobipulator simulate --batch {} --trial {}",
                            job.out.join(&b.plan.dir).display(),
                            w.worst.trial
                        ),
                    }
                }),
            }
        })
        .collect();
    let page = IndexPage {
        title: "Mobipulator: the paper's §6 experiments".into(),
        intro: vec![
            format!(
                "The main job (mobipulator paper, seed {}): the hexagon in open and closed loop \
                 ({} trials each), switching point R in open and closed loop ({} trials each) \
                 under the search and the paper's §5.3 switching policies, and the random-path \
                 benchmark ({} paths per policy on the ideal model, {} per policy and robot in \
                 closed-loop physics).",
                job.seed,
                job.hexagon_trials,
                job.switch_trials,
                job.random_paths,
                job.random_paths_physics
            ),
            format!("Robot bases: {}.", robots.join("; ")),
        ],
        table_header,
        table_lines,
        table_notes: if ideal {
            vec![IDEAL_NOTE.to_string()]
        } else {
            Vec::new()
        },
        table_files: ["table.md", "table.csv"]
            .iter()
            .map(|f| Link {
                href: f.to_string(),
                text: f.to_string(),
            })
            .collect(),
        figures,
        worst_rule: WORST_RULE.to_string(),
        batches,
    };
    let path = job.out.join("index.html");
    write_atomically(&path, &index_page(&page))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::{BatchMeta, Columns, MetricKind, MetricSpec, TrialRow};

    fn table_of(rows: &[(usize, Option<(bool, f64)>)]) -> TrialTable {
        let metrics = vec![
            MetricSpec::new("success", MetricKind::Flag),
            MetricSpec::new("max_position_deviation_m", MetricKind::Number),
            MetricSpec::new("failure_class", MetricKind::Label),
            MetricSpec::new("mode_lost_reason", MetricKind::Label),
        ];
        TrialTable {
            meta: BatchMeta {
                scenario: "t".into(),
                seed: 1,
                trials: rows.len(),
                shard: None,
                version: String::new(),
                scenario_file: None,
                content_hash: String::new(),
                content: String::new(),
            },
            columns: Columns::new(Vec::new(), metrics),
            rows: rows
                .iter()
                .map(|(trial, m)| TrialRow {
                    scenario: "t".into(),
                    trial: *trial,
                    seed: 0,
                    failure: m.is_none().then(|| "did not run".to_string()),
                    inputs: Vec::new(),
                    metrics: m.map_or(Vec::new(), |(ok, e)| {
                        vec![
                            Value::Flag(ok),
                            Value::Number(e),
                            Value::Label(if ok { "" } else { "no_progress" }.into()),
                            Value::Label(String::new()),
                        ]
                    }),
                })
                .collect(),
        }
    }

    #[test]
    fn the_worst_trial_is_a_failure_first_then_the_largest_path_error_then_the_lowest_index() {
        let worst = |rows: &[(usize, Option<(bool, f64)>)]| worst_trial(&table_of(rows));
        // A failure with a small error beats a success with a large one.
        let w = worst(&[(0, Some((true, 0.9))), (1, Some((false, 0.01)))]).unwrap();
        assert_eq!((w.trial, w.success), (1, false));
        assert_eq!(w.verdict(), "not a success (no_progress)");
        // Among failures the largest error; a tie goes to the lower index; NaN ranks last.
        let w = worst(&[
            (0, Some((false, f64::NAN))),
            (1, Some((false, 0.2))),
            (2, Some((false, 0.3))),
            (3, Some((false, 0.3))),
        ])
        .unwrap();
        assert_eq!(w.trial, 2);
        // A trial that did not run has no trajectory to show; none that ran: no worst.
        let w = worst(&[(0, None), (1, Some((true, 0.1))), (2, Some((true, 0.05)))]).unwrap();
        assert_eq!((w.trial, w.verdict().as_str()), (1, "a success"));
        assert_eq!(worst(&[(0, None)]), None);
    }

    #[test]
    fn composing_sets_keys_in_place_under_their_table_or_in_a_new_one() {
        let joined = "# c\nname = \"x\"\nbase = \"b.toml\"\n[path]\nwaypoints = [\n  [0.0, 0.0, 0.0],\n]\n\
                      [simulation]\nplant = \"kinematic\" # ideal\nloop = \"open\"\n[[physics.wheels]]\n";
        let edits = [
            ("simulation", "plant", "\"physics\"".to_string()),
            ("simulation", "max_duration_s", "9.0".to_string()),
            ("controller", "switching_policy", "\"paper\"".to_string()),
        ];
        let out = compose(joined, "y", &edits).unwrap();
        let t: toml::Table = toml::from_str(&out).unwrap();
        assert_eq!(t["name"].as_str(), Some("y"));
        assert!(!t.contains_key("base"), "{out}");
        assert_eq!(t["simulation"]["plant"].as_str(), Some("physics"));
        assert_eq!(t["simulation"]["loop"].as_str(), Some("open"));
        assert_eq!(t["simulation"]["max_duration_s"].as_float(), Some(9.0));
        assert_eq!(t["controller"]["switching_policy"].as_str(), Some("paper"));
        assert_eq!(t["path"]["waypoints"].as_array().unwrap().len(), 1);
        // A text with no name gets one; a table written inline cannot take a key.
        let t: toml::Table = toml::from_str(&compose("[sheet]\n", "z", &[]).unwrap()).unwrap();
        assert_eq!(t["name"].as_str(), Some("z"));
        let e = compose(
            "controller = { alpha_policy = \"mid\" }\n",
            "z",
            &edits[2..],
        )
        .unwrap_err();
        assert!(e.contains("inline"), "{e}");
        assert_eq!(
            header_name("[[physics.wheels]] # w"),
            Some("physics.wheels")
        );
        assert_eq!(header_name("  [0.0, 0.1, 2.0],"), None);
    }
    #[test]
    fn r_closed_loop_under_the_paper_policy_runs_the_loop_the_calibration_fits() {
        // The calibration's R closed-loop experiment names its controller keys; the job's must be
        // the same, or its calibrated-robot rows would run another loop than the one fitted.
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(root.join("scenarios/calibration.toml")).unwrap();
        let spec: toml::Table = text.parse().unwrap();
        let experiment = spec["experiment"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["name"].as_str() == Some("switch_r_closed_loop"))
            .unwrap();
        assert_eq!(experiment["switching_policy"].as_str(), Some("paper"));
        let calibrated: BTreeMap<String, bool> = experiment["controller"]
            .as_table()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), v.as_bool().unwrap()))
            .collect();
        let keys = Experiment::SwitchRClosedLoop.loop_keys(SwitchingPolicy::Paper);
        let job: BTreeMap<String, bool> = keys.iter().map(|&(k, v)| (k.to_string(), v)).collect();
        assert_eq!(job, calibrated);

        // The composed scenario says so, on each robot, and only that batch has the keys.
        let out = tempfile::tempdir().unwrap();
        let mut job = PaperJob::default_job(1);
        job.scenarios = root.join("scenarios");
        job.robots = default_robots(&job.scenarios);
        job.out = out.path().to_path_buf();
        let mut composed = 0;
        for plan in job.plans() {
            if plan.experiment == Experiment::RandomPathsIdeal {
                continue;
            }
            let ctl = job.template(&plan).unwrap().nominal.file.controller;
            let held = plan.experiment == Experiment::SwitchRClosedLoop
                && plan.policy == SwitchingPolicy::Paper;
            assert_eq!(ctl.escape_feedback, !held, "{}", plan.name());
            assert_eq!(ctl.escape_from_model, held, "{}", plan.name());
            composed += usize::from(held);
        }
        assert_eq!(composed, job.robot_list().len());
    }
}
