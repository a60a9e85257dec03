//! Trial runners: what one trial of a batch runs and measures.

use std::path::PathBuf;

use super::{Cell, TrialRunner};
use crate::report::locus::{locus_file, Decimator, LocusRow};
use crate::report::{csv_bytes, write_atomically, TrajectoryRow};
use crate::scenario::Scenario;
use crate::sim::{loss_label, run_trial, TrialSetup};

/// One trial of the scenario's own plant and loop (`[simulation] plant`, `loop`): the physics plant in
/// closed or open loop, or the ideal model. The camera's noise is seeded from the trial seed.
pub struct LoopTrial;

/// What a batch trial of `sc` with trial seed `seed` runs: the scenario's own plant and loop, the
/// camera's noise seeded from the trial seed.
pub fn trial_setup(sc: &Scenario, seed: u64) -> TrialSetup {
    let mut setup = sc.default_trial();
    setup.camera.seed = seed;
    setup
}

/// The metric columns of `trials.csv`, in order.
pub const METRICS: [&str; 25] = [
    "success",
    "completed",
    "goal_reached",
    "duration_s",
    "max_position_deviation_m",
    "max_angle_deviation_rad",
    "max_path_distance_m",
    "start_goal_position_error_m",
    "start_goal_angle_error_rad",
    "switching_points",
    "bracket_repetitions",
    "bracket_duration_s",
    "mode_lost",
    "mode_lost_time_s",
    "mode_lost_reason",
    "mode_lost_wheel",
    "slip_wheel_1_m",
    "slip_wheel_2_m",
    "slip_wheel_3_m",
    "slip_wheel_4_m",
    "tracking_slip_per_path_s_m_s",
    "bracket_slip_per_path_s_m_s",
    "max_ideal_deviation_m",
    "failure_class",
    "escape_rank",
];

impl TrialRunner for LoopTrial {
    fn metric_names(&self) -> Vec<String> {
        METRICS.iter().map(|s| s.to_string()).collect()
    }

    fn run(&self, sc: &Scenario, seed: u64) -> Result<Vec<Cell>, String> {
        self.cells(sc, seed, |_| {})
    }
}

impl LoopTrial {
    /// Runs one trial, `on_row` seeing its trajectory rows, and gathers its metric cells.
    fn cells(
        &self,
        sc: &Scenario,
        seed: u64,
        on_row: impl FnMut(TrajectoryRow),
    ) -> Result<Vec<Cell>, String> {
        let r = run_trial(&trial_setup(sc, seed), on_row).map_err(|e| e.to_string())?;
        let m = &r.metrics;
        if !r.final_state.is_finite() {
            return Err(format!(
                "diverged: the state is not finite at t = {} s",
                r.final_state.time
            ));
        }
        let lost = m.first_loss.as_ref();
        let sim = &sc.file.simulation;
        let goal_reached = m.goal_position_error_m <= sim.goal_tolerance_m
            && m.goal_angle_error_rad <= sim.goal_tolerance_deg.to_radians();
        Ok(vec![
            // A trial succeeds when it completes the path without ever leaving dual-differential drive
            // (the paper's sense: its R trials that succeeded still ended ≈1.4 cm off). Whether the
            // sheet ended at its goal is `goal_reached`.
            Cell::Bool(m.success && lost.is_none()),
            Cell::Bool(m.success),
            Cell::Bool(goal_reached),
            Cell::Num(m.duration_s),
            Cell::Num(m.max_position_deviation_m),
            Cell::Num(m.max_angle_deviation_rad),
            Cell::Num(m.max_path_distance_m),
            Cell::Num(m.goal_position_error_m),
            Cell::Num(m.goal_angle_error_rad),
            Cell::Num(m.switching_points as f64),
            Cell::Num(m.bracket_repetitions as f64),
            Cell::Num(m.bracket.time_s),
            Cell::Bool(lost.is_some()),
            Cell::Num(lost.map_or(f64::NAN, |l| l.time)),
            Cell::Text(lost.map_or(String::new(), |l| loss_label(&l.reason).to_string())),
            Cell::Num(lost.map_or(f64::NAN, |l| (l.wheel + 1) as f64)),
            Cell::Num(m.slip_distance_m[0]),
            Cell::Num(m.slip_distance_m[1]),
            Cell::Num(m.slip_distance_m[2]),
            Cell::Num(m.slip_distance_m[3]),
            Cell::Num(m.tracking.slip_per_path_second()),
            Cell::Num(m.bracket.slip_per_path_second()),
            Cell::Num(m.max_ideal_deviation_m.unwrap_or(f64::NAN)),
            Cell::Text(m.outcome.failure_class().to_string()),
            Cell::Num(m.outcome.escape_rank().map_or(f64::NAN, f64::from)),
        ])
    }
}

/// [`LoopTrial`] that also writes each trial's sheet pose, one row every `every_s` seconds, to
/// `dir/trial_NNNN.csv` (for Fig. 6b/6c). The file of a trial depends only on the trial, not on
/// the order or thread the batch ran it in.
pub struct LociTrial {
    pub dir: PathBuf,
    /// Least time between two kept rows (s).
    pub every_s: f64,
}

impl LociTrial {
    /// Half a second between rows: a 3-minute hexagon keeps about 360 poses.
    pub const DEFAULT_EVERY_S: f64 = 0.5;

    pub fn new(dir: PathBuf) -> Self {
        Self {
            dir,
            every_s: Self::DEFAULT_EVERY_S,
        }
    }
}

impl TrialRunner for LociTrial {
    fn metric_names(&self) -> Vec<String> {
        LoopTrial.metric_names()
    }

    fn run(&self, sc: &Scenario, seed: u64) -> Result<Vec<Cell>, String> {
        LoopTrial.run(sc, seed)
    }

    fn run_indexed(&self, sc: &Scenario, seed: u64, index: usize) -> Result<Vec<Cell>, String> {
        let mut locus = Decimator::new(self.every_s);
        let cells =
            LoopTrial.cells(sc, seed, |r: TrajectoryRow| locus.offer(LocusRow::from(&r)))?;
        let path = locus_file(&self.dir, index);
        csv_bytes(&locus.finish())
            .and_then(|b| write_atomically(&path, &b))
            .map_err(|e| format!("writing the locus: {e:#}"))?;
        Ok(cells)
    }
}

/// The trial a scenario asks for.
pub fn runner_for(_scenario: &Scenario) -> Box<dyn TrialRunner> {
    Box::new(LoopTrial)
}
