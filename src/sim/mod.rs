//! The loops that run the controller against a plant (§6):
//!
//! * [`run`]: the ideal loop — true state in, the control law evaluated continuously on the plant
//!   (the paper's §6.1 simulator when the plant is the kinematic one);
//! * open loop (§6.1, `open_loop`): the controller runs on the ideal kinematic plant, its wheel
//!   speeds ω(t) are recorded at every step of the target plant, then replayed on that plant with no
//!   feedback; the camera only logs;
//! * closed loop (§6.2, `closed_loop`): at each camera frame the controller gets the measured poses
//!   and its ω is held until the next frame.
//!
//! [`run_trial`] sets either up from a [`TrialSetup`] and returns its [`RunMetrics`]; [`parting`]
//! finds where two runs of one trial part.
//!
//! Not here: what the controller decides (`control`), how the world moves (`plant`), what the camera
//! sees (`sensing`), or reading scenario files (`scenario`).

pub(crate) mod closed_loop;
pub(crate) mod metrics;
pub(crate) mod open_loop;
mod parting;
mod rows;
mod trajectory;
mod trial;
pub(crate) mod world;

use serde::{Deserialize, Serialize};

use crate::control::{Command, Controller, Event, Failure, Measurement, Phase};
use crate::model::Region;
use crate::plant::{Plant, PlantError, PlantState};
pub use metrics::{PhaseSlip, RunMetrics};
pub use parting::{parting, FramePoses, Parting};
pub use trajectory::TrajectoryRow;
pub use trial::{run_trial, TrialError, TrialResult, TrialSetup};
pub(crate) use world::loss_label;

/// Which plant a trial runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// The ideal no-slip model (the controller's own).
    Kinematic,
    /// The rapier2d contact-physics plant.
    #[default]
    Physics,
}

/// How the controller is connected to the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopKind {
    /// §6.1: ω(t) from the simulator, replayed without feedback; the camera only logs.
    Open,
    /// §6.2: camera feedback at every frame.
    #[default]
    Closed,
}

impl PlantKind {
    /// The kind's name as scenario files, `--plant` and the outputs spell it.
    pub fn label(&self) -> &'static str {
        match self {
            PlantKind::Kinematic => "kinematic",
            PlantKind::Physics => "physics",
        }
    }
}

impl LoopKind {
    /// The kind's name as scenario files, `--loop` and the outputs spell it.
    pub fn label(&self) -> &'static str {
        match self {
            LoopKind::Open => "open",
            LoopKind::Closed => "closed",
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// The path was followed to s = 1.
    Completed,
    /// The controller gave up a switching point, for this reason.
    Stuck(Failure),
    /// The time budget ran out.
    TimedOut,
    /// The plant failed (diverged).
    PlantFailed(PlantError),
    /// Ended at the first loss of dual-differential drive, as asked (`TrialSetup::stop_on_loss`).
    StoppedAtLoss,
    /// The run took more steps than its time budget allows at its step length ([`step_budget`]):
    /// something stopped advancing time. `what` counts controller or plant steps.
    StepBudgetExceeded {
        /// Which steps ran over: `controller` or `plant`.
        what: &'static str,
        /// The budget that was exceeded (steps).
        limit: u64,
        /// Simulated time when the run stopped (s).
        time: f64,
    },
}

/// The most steps of length `step_s` a run whose time budget is `max_time` s may take: twice what
/// the time needs, plus 10 000 for the short commands that land the controller on path corners.
/// A loop that exceeds it stops with [`Outcome::StepBudgetExceeded`] instead of spinning.
pub fn step_budget(max_time: f64, step_s: f64) -> u64 {
    let steps = 2.0 * max_time.max(0.0) / step_s;
    if steps.is_finite() {
        (steps.ceil() as u64).saturating_add(10_000)
    } else {
        10_000
    }
}

impl Outcome {
    /// The failure class of `trials.csv` and the trajectory: empty when completed, the escape's
    /// `Failure::class` when stuck, else `timed_out`, `plant_failed`, `step_budget_exceeded` or
    /// `stopped_at_loss`.
    pub fn failure_class(&self) -> &'static str {
        match self {
            Outcome::Completed => "",
            Outcome::Stuck(f) => f.class(),
            Outcome::TimedOut => "timed_out",
            Outcome::PlantFailed(_) => "plant_failed",
            Outcome::StepBudgetExceeded { .. } => "step_budget_exceeded",
            Outcome::StoppedAtLoss => "stopped_at_loss",
        }
    }

    /// The bracket rank found at the pinch, when the class is `no_escape_direction`.
    pub(crate) fn escape_rank(&self) -> Option<u8> {
        match self {
            Outcome::Stuck(f) => f.rank(),
            _ => None,
        }
    }
}

/// Summary of a finished run of [`run`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// How the run ended.
    pub outcome: Outcome,
    /// Simulated duration (s).
    pub duration: f64,
    /// Switching points the controller met.
    pub switching_points: u32,
    /// Bracket repetitions the controller ran, over all switching points.
    pub repetitions: u32,
    /// Steps at which the true shape was outside H.
    pub steps_outside_h: u32,
    /// Whether s ever decreased outside a bracket phase.
    pub(crate) s_went_back_outside_brackets: bool,
    /// The plant's state when the run ended.
    pub final_state: PlantState,
    /// The controller's events, each with its simulated time (s).
    pub events: Vec<(f64, Event)>,
    /// Controller steps taken.
    pub controller_steps: u64,
}

impl RunSummary {
    fn new(state: PlantState) -> Self {
        Self {
            outcome: Outcome::TimedOut,
            duration: 0.0,
            switching_points: 0,
            repetitions: 0,
            steps_outside_h: 0,
            s_went_back_outside_brackets: false,
            final_state: state,
            events: Vec::new(),
            controller_steps: 0,
        }
    }

    /// Books one controller step at time `t` on `shape` (the shape the controller saw).
    fn note(&mut self, t: f64, cmd: &Command, region: &Region, shape: &crate::model::Pose2) {
        self.controller_steps += 1;
        for e in cmd.events.iter() {
            match e {
                Event::SwitchingPoint { .. } => self.switching_points += 1,
                Event::Escaped { repetitions, .. } | Event::EscapeFailed { repetitions, .. } => {
                    self.repetitions += repetitions
                }
                _ => {}
            }
            self.events.push((t, e));
        }
        if cmd.beta < 0.0 && cmd.phase != Phase::BracketBack {
            self.s_went_back_outside_brackets = true;
        }
        if region.segment(shape).is_none() {
            self.steps_outside_h += 1;
        }
    }

    /// The outcome a finished command implies, if it ends the run.
    fn finished(cmd: &Command) -> Option<Outcome> {
        match cmd.phase {
            Phase::Done => Some(Outcome::Completed),
            Phase::Stuck => Some(Outcome::Stuck(match cmd.events.last() {
                Some(Event::EscapeFailed { failure, .. } | Event::PathRefused { failure }) => {
                    failure
                }
                _ => Failure::NoProgress,
            })),
            _ => None,
        }
    }
}

/// The controller's s `elapsed` seconds into command `cmd` (its s stops at the command's end when
/// the command is held longer).
pub(crate) fn s_during(cmd: &Command, elapsed: f64, path_duration: f64) -> f64 {
    let e = elapsed.clamp(0.0, cmd.duration);
    (cmd.s + cmd.beta * e / path_duration).clamp(0.0, 1.0)
}

/// The ideal loop: measure the true state, step the controller, advance the plant with the law
/// evaluated continuously for the command's duration. Runs until the path completes, the controller
/// is stuck, the plant fails or `max_time` passes. `on_step` sees every control step's row.
pub fn run(
    controller: &mut Controller,
    plant: &mut dyn Plant,
    region: &Region,
    max_time: f64,
    mut on_step: impl FnMut(TrajectoryRow),
) -> RunSummary {
    drive(
        controller,
        plant,
        region,
        max_time,
        |row, _| on_step(row),
        |plant, controller, cmd| plant.advance_law(&ideal_law(controller, cmd), cmd.duration),
    )
}

/// The control law within one command on the ideal model: the controller's wheel speeds at each
/// instant from the plant's own (exact) state.
pub(crate) fn ideal_law<'a>(
    controller: &'a Controller,
    cmd: &'a Command,
) -> impl Fn(f64, &PlantState) -> [f64; 4] + 'a {
    move |elapsed: f64, st: &PlantState| {
        controller.wheel_speeds_during(
            cmd,
            elapsed,
            &Measurement {
                paper: st.paper,
                shape: st.shape(),
            },
        )
    }
}

/// The loop of [`run`] with the plant's advance over one command left to `advance`.
pub(crate) fn drive(
    controller: &mut Controller,
    plant: &mut dyn Plant,
    region: &Region,
    max_time: f64,
    mut on_step: impl FnMut(TrajectoryRow, &Command),
    mut advance: impl FnMut(&mut dyn Plant, &Controller, &Command) -> Result<(), PlantError>,
) -> RunSummary {
    let mut summary = RunSummary::new(plant.state());
    let budget = step_budget(max_time, controller.params().control_period_s);
    loop {
        let state = plant.state();
        if summary.controller_steps >= budget {
            summary.outcome = Outcome::StepBudgetExceeded {
                what: "controller",
                limit: budget,
                time: state.time,
            };
            break;
        }
        let shape = state.shape();
        let m = Measurement {
            paper: state.paper,
            shape,
        };
        let cmd = controller.step(&m);
        summary.note(state.time, &cmd, region, &shape);
        on_step(rows::ideal_row(&state, &cmd, controller, region), &cmd);
        if let Some(outcome) = RunSummary::finished(&cmd) {
            summary.outcome = outcome;
            break;
        }
        if state.time >= max_time {
            break;
        }
        if let Err(e) = advance(plant, controller, &cmd) {
            summary.outcome = Outcome::PlantFailed(e);
            break;
        }
    }
    summary.final_state = plant.state();
    summary.duration = summary.final_state.time;
    summary
}
