//! The loop that runs a controller against a plant: measure, command, hold, repeat.
//!
//! Not here: what the controller decides (`control`) or how the world moves (`plant`).

use crate::control::{Command, Controller, Event, Measurement, Phase};
use crate::model::Region;
use crate::plant::{Plant, PlantError, PlantState};
use crate::report::TrajectoryRow;

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Completed,
    /// The bracket motion could not clear a switching point.
    Stuck,
    /// The time budget ran out.
    TimedOut,
    /// The plant failed (diverged).
    PlantFailed(PlantError),
}

/// Summary of a finished run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub outcome: Outcome,
    /// Simulated duration (s).
    pub duration: f64,
    pub switching_points: u32,
    pub repetitions: u32,
    /// Steps at which the true shape was outside H.
    pub steps_outside_h: u32,
    /// Whether s ever decreased outside a bracket phase.
    pub s_went_back_outside_brackets: bool,
    pub final_state: PlantState,
    pub events: Vec<(f64, Event)>,
}

/// Runs until the path completes, the controller is stuck, the plant fails or `max_time` passes.
/// `on_step` sees every control step's row.
pub fn run(
    controller: &mut Controller,
    plant: &mut dyn Plant,
    region: &Region,
    max_time: f64,
    mut on_step: impl FnMut(TrajectoryRow),
) -> RunSummary {
    let mut summary = RunSummary {
        outcome: Outcome::TimedOut,
        duration: 0.0,
        switching_points: 0,
        repetitions: 0,
        steps_outside_h: 0,
        s_went_back_outside_brackets: false,
        final_state: plant.state(),
        events: Vec::new(),
    };
    loop {
        let state = plant.state();
        let shape = state.shape();
        let m = Measurement {
            paper: state.paper,
            shape,
        };
        let cmd = controller.step(&m);
        if let Some(e) = cmd.event {
            match e {
                Event::SwitchingPoint { .. } => summary.switching_points += 1,
                Event::Escaped { repetitions, .. } | Event::EscapeFailed { repetitions, .. } => {
                    summary.repetitions += repetitions
                }
                _ => {}
            }
            summary.events.push((state.time, e));
        }
        if cmd.beta < 0.0 && cmd.phase != Phase::BracketBack {
            summary.s_went_back_outside_brackets = true;
        }
        let seg = region.segment(&shape);
        if seg.is_none() {
            summary.steps_outside_h += 1;
        }
        on_step(row(&state, &cmd, controller, region));
        match cmd.phase {
            Phase::Done => {
                summary.outcome = Outcome::Completed;
                break;
            }
            Phase::Stuck => {
                summary.outcome = Outcome::Stuck;
                break;
            }
            _ => {}
        }
        if state.time >= max_time {
            break;
        }
        let law = |elapsed: f64, st: &PlantState| {
            controller.wheel_speeds_during(
                &cmd,
                elapsed,
                &Measurement {
                    paper: st.paper,
                    shape: st.shape(),
                },
            )
        };
        if let Err(e) = plant.advance_law(&law, cmd.duration) {
            summary.outcome = Outcome::PlantFailed(e);
            break;
        }
    }
    summary.final_state = plant.state();
    summary.duration = summary.final_state.time;
    summary
}

fn row(
    state: &PlantState,
    cmd: &Command,
    controller: &Controller,
    region: &Region,
) -> TrajectoryRow {
    let shape = state.shape();
    let seg = region.segment(&shape);
    let target = controller.path().paper_pose(cmd.s);
    TrajectoryRow {
        t: state.time,
        s: cmd.s,
        beta: cmd.beta,
        alpha: cmd.alpha,
        x_p: state.paper.x,
        y_p: state.paper.y,
        theta_p: state.paper.theta,
        x_r: shape.x,
        y_r: shape.y,
        theta_r: shape.theta,
        omega_1: cmd.omega[0],
        omega_2: cmd.omega[1],
        omega_3: cmd.omega[2],
        omega_4: cmd.omega[3],
        mode: if seg.is_some() { "dual_diff" } else { "lost" }.to_string(),
        phase: cmd.phase.label().to_string(),
        event: cmd.event.map(|e| e.label()).unwrap_or_default(),
        segment_length: seg.map_or(0.0, |s| s.length()),
        min_clearance: region.min_clearance(&shape),
        x_p_target: target.x,
        y_p_target: target.y,
        theta_p_target: target.theta,
    }
}
