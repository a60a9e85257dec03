//! Trial runners: what one trial of a batch runs and measures.

use std::path::PathBuf;
use std::sync::Mutex;

use super::locus::{locus_file, Decimator, LocusRow};
use super::table::{MetricKind, MetricSpec, Value};
use super::TrialRunner;
use crate::files::{csv_bytes, write_atomically};
use crate::scenario::Scenario;
use crate::sim::TrajectoryRow;
use crate::sim::{loss_label, run_trial, TrialResult, TrialSetup};

/// One trial of the scenario's own plant and loop (`[simulation] plant`, `loop`): the physics plant in
/// closed or open loop, or the ideal model. The camera's noise is seeded from the trial seed.
pub struct LoopTrial;

/// What a batch trial of `sc` with trial seed `seed` runs: the scenario's own plant and loop, the
/// camera's noise seeded from the trial seed.
pub fn trial_setup(sc: &Scenario, seed: u64) -> TrialSetup {
    sc.batch_trial(seed)
}

/// The metric columns of `trials.csv`, in order, with their kinds.
pub(crate) const METRICS: [(&str, MetricKind); 26] = [
    ("success", MetricKind::Flag),
    ("completed", MetricKind::Flag),
    ("goal_reached", MetricKind::Flag),
    ("duration_s", MetricKind::Number),
    ("max_position_deviation_m", MetricKind::Number),
    ("max_angle_deviation_rad", MetricKind::Number),
    ("max_path_distance_m", MetricKind::Number),
    ("start_goal_position_error_m", MetricKind::Number),
    ("start_goal_angle_error_rad", MetricKind::Number),
    ("switching_points", MetricKind::Number),
    ("bracket_repetitions", MetricKind::Number),
    ("bracket_duration_s", MetricKind::Number),
    ("mode_lost", MetricKind::Flag),
    ("mode_lost_time_s", MetricKind::Number),
    ("mode_lost_reason", MetricKind::Label),
    ("mode_lost_wheel", MetricKind::Number),
    ("slip_wheel_1_m", MetricKind::Number),
    ("slip_wheel_2_m", MetricKind::Number),
    ("slip_wheel_3_m", MetricKind::Number),
    ("slip_wheel_4_m", MetricKind::Number),
    ("tracking_slip_per_path_s_m_s", MetricKind::Number),
    ("bracket_slip_per_path_s_m_s", MetricKind::Number),
    ("max_ideal_deviation_m", MetricKind::Number),
    ("failure_class", MetricKind::Label),
    ("escape_rank", MetricKind::Number),
    ("escape_position_error_m", MetricKind::Number),
];

/// The loop trial's metric columns (name and kind, in `trials.csv` order): the schema every reader of a loop batch's `trials.csv` types it by.
pub fn metric_schema() -> Vec<MetricSpec> {
    METRICS
        .iter()
        .map(|(name, kind)| {
            if COUNTS.contains(name) {
                MetricSpec::count(name)
            } else {
                MetricSpec::new(name, *kind)
            }
        })
        .collect()
}

/// The metrics of [`METRICS`] that count: whole numbers, 0 or more (or not measured).
const COUNTS: [&str; 4] = [
    "switching_points",
    "bracket_repetitions",
    "mode_lost_wheel",
    "escape_rank",
];

impl TrialRunner for LoopTrial {
    fn metrics(&self) -> Vec<MetricSpec> {
        metric_schema()
    }

    fn run(&self, sc: &Scenario, seed: u64) -> Result<Vec<Value>, String> {
        self.cells(sc, seed, |_| {})
    }
}

impl LoopTrial {
    /// [`TrialRunner::run`] with `on_row` seeing the trial's trajectory rows (one per camera frame)
    /// as they are made: the same cells, and the trajectory a batch does not write.
    pub fn run_observing(
        &self,
        sc: &Scenario,
        seed: u64,
        on_row: impl FnMut(TrajectoryRow),
    ) -> Result<Vec<Value>, String> {
        self.cells(sc, seed, on_row)
    }

    /// Runs one trial, `on_row` seeing its trajectory rows, and gathers its metric cells.
    fn cells(
        &self,
        sc: &Scenario,
        seed: u64,
        on_row: impl FnMut(TrajectoryRow),
    ) -> Result<Vec<Value>, String> {
        self.observed(sc, seed, on_row).1
    }

    /// [`Self::cells`], and the finished trial itself when it ran.
    fn observed(
        &self,
        sc: &Scenario,
        seed: u64,
        on_row: impl FnMut(TrajectoryRow),
    ) -> (Option<TrialResult>, Result<Vec<Value>, String>) {
        match run_trial(&trial_setup(sc, seed), on_row) {
            Err(e) => (None, Err(e.to_string())),
            Ok(r) => {
                let cells = Self::cells_of(sc, &r);
                (Some(r), cells)
            }
        }
    }

    fn cells_of(sc: &Scenario, r: &TrialResult) -> Result<Vec<Value>, String> {
        let m = &r.metrics;
        if !r.final_state.is_finite() {
            return Err(format!(
                "diverged: the state is not finite at t = {} s",
                r.final_state.time
            ));
        }
        let lost = m.first_loss.as_ref();
        let sim = &sc.file.simulation;
        let goal_reached =
            m.goal_reached(sim.goal_tolerance_m, sim.goal_tolerance_deg.to_radians());
        Ok(vec![
            // A trial succeeds when it completes the path without ever leaving dual-differential drive
            // (the paper's sense: its R trials that succeeded still ended ≈1.4 cm off). Whether the
            // sheet ended at its goal is `goal_reached`.
            Value::Flag(m.success && lost.is_none()),
            Value::Flag(m.success),
            Value::Flag(goal_reached),
            Value::Number(m.duration_s),
            Value::Number(m.max_position_deviation_m),
            Value::Number(m.max_angle_deviation_rad),
            Value::Number(m.max_path_distance_m),
            Value::Number(m.goal_position_error_m),
            Value::Number(m.goal_angle_error_rad),
            Value::Number(m.switching_points as f64),
            Value::Number(m.bracket_repetitions as f64),
            Value::Number(m.bracket.time_s),
            Value::Flag(lost.is_some()),
            Value::Number(lost.map_or(f64::NAN, |l| l.time)),
            Value::Label(lost.map_or(String::new(), |l| loss_label(&l.reason).to_string())),
            Value::Number(lost.map_or(f64::NAN, |l| (l.wheel + 1) as f64)),
            Value::Number(m.slip_distance_m[0]),
            Value::Number(m.slip_distance_m[1]),
            Value::Number(m.slip_distance_m[2]),
            Value::Number(m.slip_distance_m[3]),
            Value::Number(m.tracking.slip_per_path_second()),
            Value::Number(m.bracket.slip_per_path_second()),
            Value::Number(m.max_ideal_deviation_m.unwrap_or(f64::NAN)),
            Value::Label(m.outcome.failure_class().to_string()),
            Value::Number(m.outcome.escape_rank().map_or(f64::NAN, f64::from)),
            Value::Number(m.escape_position_error_m.unwrap_or(f64::NAN)),
        ])
    }
}

/// [`LoopTrial`] that also writes each trial's sheet pose, one row every `every_s` seconds, to
/// `dir/trial_NNNN.csv` (for Fig. 6b/6c). The file of a trial depends only on the trial, not on
/// the order or thread the batch ran it in.
pub struct LociTrial {
    pub(crate) dir: PathBuf,
    /// Period of the kept rows (s): one at each multiple of it from the first row's time.
    pub(crate) every_s: f64,
}

impl LociTrial {
    /// Half a second between rows: a 3-minute hexagon keeps about 360 poses.
    pub(crate) const DEFAULT_EVERY_S: f64 = 0.5;

    /// Loci kept every half second into `dir`.
    pub fn new(dir: PathBuf) -> Self {
        Self {
            dir,
            every_s: Self::DEFAULT_EVERY_S,
        }
    }
}

impl TrialRunner for LociTrial {
    fn metrics(&self) -> Vec<MetricSpec> {
        metric_schema()
    }

    fn run(&self, sc: &Scenario, seed: u64) -> Result<Vec<Value>, String> {
        LoopTrial.run(sc, seed)
    }

    fn run_indexed(&self, sc: &Scenario, seed: u64, index: usize) -> Result<Vec<Value>, String> {
        let mut locus = Decimator::new(self.every_s);
        let cells =
            LoopTrial.cells(sc, seed, |r: TrajectoryRow| locus.offer(LocusRow::from(&r)))?;
        let path = locus_file(&self.dir, index);
        csv_bytes(&locus.finish())
            .and_then(|b| write_atomically(&path, &b))
            .map_err(|e| format!("writing the locus: {e:#}"))?;
        Ok(cells)
    }

    fn lacks_files(&self, index: usize, _success: bool) -> bool {
        !locus_file(&self.dir, index).is_file()
    }
}

/// Which trials a [`RecordingTrial`] keeps the full trajectory of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum KeepTrajectories {
    /// Trials that were not a `success` (or could not run).
    Failed,
    /// Every trial.
    All,
}

/// [`LoopTrial`] that also writes files per trial, named by its index (so their bytes depend only on
/// the trial, not on `--jobs`), each atomically: its locus to `loci/trial_NNNN.csv` (as
/// [`LociTrial`]) and its full trajectory to `trajectories/trial_NNNN.csv` for the trials `keep`
/// asks for.
pub(crate) struct RecordingTrial {
    /// Folder of the loci, when they are kept.
    pub(crate) loci: Option<PathBuf>,
    /// Folder of the trajectories and which to keep.
    pub(crate) trajectories: Option<(PathBuf, KeepTrajectories)>,
}

impl TrialRunner for RecordingTrial {
    fn metrics(&self) -> Vec<MetricSpec> {
        metric_schema()
    }

    fn run(&self, sc: &Scenario, seed: u64) -> Result<Vec<Value>, String> {
        LoopTrial.run(sc, seed)
    }

    fn run_indexed(&self, sc: &Scenario, seed: u64, index: usize) -> Result<Vec<Value>, String> {
        let mut locus = Decimator::new(LociTrial::DEFAULT_EVERY_S);
        let mut rows = Vec::new();
        let keep_rows = self.trajectories.is_some();
        let cells = LoopTrial.cells(sc, seed, |r: TrajectoryRow| {
            locus.offer(LocusRow::from(&r));
            if keep_rows {
                rows.push(r);
            }
        });
        if let Some(dir) = &self.loci {
            csv_bytes(&locus.finish())
                .and_then(|b| write_atomically(&locus_file(dir, index), &b))
                .map_err(|e| format!("writing the locus: {e:#}"))?;
        }
        if let Some((dir, keep)) = &self.trajectories {
            let success = matches!(cells.as_deref(), Ok([Value::Flag(true), ..]));
            if *keep == KeepTrajectories::All || !success {
                csv_bytes(&rows)
                    .and_then(|b| write_atomically(&locus_file(dir, index), &b))
                    .map_err(|e| format!("writing the trajectory: {e:#}"))?;
            }
        }
        cells
    }

    fn lacks_files(&self, index: usize, success: bool) -> bool {
        let locus = self
            .loci
            .as_ref()
            .is_some_and(|dir| !locus_file(dir, index).is_file());
        let trajectory = self.trajectories.as_ref().is_some_and(|(dir, keep)| {
            (*keep == KeepTrajectories::All || !success) && !locus_file(dir, index).is_file()
        });
        locus || trajectory
    }
}

/// What one run of [`ReplayTrial`] left: the trajectory rows and the finished trial (when it ran).
pub(crate) type Replayed = (Vec<TrajectoryRow>, Option<TrialResult>);

/// [`LoopTrial`] that keeps the trajectory and the finished trial of the one trial it runs, for a
/// replay that must give the batch's own `trials.csv` row.
#[derive(Default)]
pub(crate) struct ReplayTrial {
    captured: Mutex<Option<Replayed>>,
}

impl ReplayTrial {
    /// What the last run left.
    pub(crate) fn take(&self) -> Option<Replayed> {
        self.captured
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
    }
}

impl TrialRunner for ReplayTrial {
    fn metrics(&self) -> Vec<MetricSpec> {
        metric_schema()
    }

    fn run(&self, sc: &Scenario, seed: u64) -> Result<Vec<Value>, String> {
        let mut rows = Vec::new();
        let (result, cells) = LoopTrial.observed(sc, seed, |r| rows.push(r));
        *self.captured.lock().unwrap_or_else(|p| p.into_inner()) = Some((rows, result));
        cells
    }
}

/// The trial a scenario asks for.
pub(crate) fn runner_for(_scenario: &Scenario) -> Box<dyn TrialRunner> {
    Box::new(LoopTrial)
}
