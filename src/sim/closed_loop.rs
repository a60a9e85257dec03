//! Closed loop (§6.2): at each camera frame the controller gets the measured sheet pose and the
//! measured x_R (the measured robot pose relative to the measured sheet), computes ω with its
//! feedback gain K, and ω is held until the next frame.
//!
//! The camera's frames are taken at `k·period − latency`, so they arrive on the grid `k·period`
//! starting at t = 0 (the frames before t = 0 show the resting start). One controller step per
//! delivered frame: a command that the controller shortened to land on a corner of the path is still
//! held until the next frame (the controller's s waits at the corner meanwhile), as a robot that only
//! acts on camera updates would.
//!
//! Not here: open loop (`open_loop`).

use crate::control::{Command, Controller, Events, Measurement, Phase};
use crate::model::Region;
use crate::plant::kinematic::KinematicPlant;
use crate::plant::{Plant, PlantError};
use crate::sensing::Camera;
use crate::sim::TrajectoryRow;

use super::metrics::Tracker;
use super::rows::{row, RowInput};
use super::{s_during, step_budget, Outcome, RunSummary};

/// Two instants closer than this are the same (s); see `sensing`.
const TIME_EPS_S: f64 = 1e-9;

/// The frame taken at `taken_at`, measured as `m`, carried to `now` by the controller's own model
/// under the wheel speeds `issued` (time each was commanded, ascending; none before the first):
/// what the controller would see with no latency if its model and the camera were exact.
fn predicted(
    m: &Measurement,
    taken_at: f64,
    now: f64,
    issued: &[(f64, [f64; 4])],
    controller: &Controller,
) -> Result<Measurement, PlantError> {
    let mut model = KinematicPlant::new(*controller.kinematics(), m.paper, m.shape, PREDICT_STEP_S);
    let mut t = taken_at;
    while t < now - TIME_EPS_S {
        // The command in effect at t, and when the next one took over.
        let omega = issued
            .iter()
            .rev()
            .find(|(at, _)| *at <= t + TIME_EPS_S)
            .map_or([0.0; 4], |(_, w)| *w);
        let until = issued
            .iter()
            .find(|(at, _)| *at > t + TIME_EPS_S)
            .map_or(now, |(at, _)| at.min(now));
        model.advance(&omega, until - t)?;
        t = until;
    }
    let st = model.state();
    Ok(Measurement {
        paper: st.paper,
        shape: st.paper.relative(&st.robot),
    })
}

/// Longest RK4 step of the latency prediction (s): the quasi-static motion moves millimetres over
/// a 50 ms latency, so 10 ms steps carry it far below the camera's noise.
const PREDICT_STEP_S: f64 = 0.01;

/// Runs the closed loop until the controller is done or stuck, the plant fails, `max_time` passes or,
/// with `stop_on_loss`, dual-differential drive is first lost. The camera must have been built to take
/// its first frame at `−latency`. One row per controller step, and a last one at a loss it stops at
/// (its `_meas` columns the true state: no frame is due then).
#[allow(clippy::too_many_arguments)]
pub(crate) fn run<P: Plant>(
    controller: &mut Controller,
    plant: &mut P,
    camera: &mut Camera,
    region: &Region,
    max_time: f64,
    stop_on_loss: bool,
    tracker: &mut Tracker<'_>,
    mut on_row: impl FnMut(TrajectoryRow),
) -> RunSummary {
    let path = tracker.path();
    let t_path = path.duration();
    let mut summary = RunSummary::new(plant.state());
    let mut held: Option<(f64, Command)> = None;
    // The wheel speeds commanded so far and when (for `predict_latency`).
    let mut issued: Vec<(f64, [f64; 4])> = Vec::new();
    let controller_budget = step_budget(max_time, camera.params().period_s);
    let plant_budget = step_budget(max_time, plant.step_s());
    let mut plant_steps = 0u64;
    let result: Result<(), PlantError> = (|| {
        loop {
            let st = plant.state();
            let now = st.time;
            let over = if summary.controller_steps >= controller_budget {
                Some(("controller", controller_budget))
            } else if plant_steps >= plant_budget {
                Some(("plant", plant_budget))
            } else {
                None
            };
            if let Some((what, limit)) = over {
                summary.outcome = Outcome::StepBudgetExceeded {
                    what,
                    limit,
                    time: now,
                };
                return Ok(());
            }
            camera.sample_due_frames(now, &st);
            if let Some(frame) = camera.deliver(now) {
                let m = if camera.params().predict_latency {
                    predicted(
                        &frame.measurement(),
                        frame.taken_at,
                        now,
                        &issued,
                        controller,
                    )?
                } else {
                    frame.measurement()
                };
                let cmd = controller.step(&m);
                issued.push((now, cmd.omega));
                // Only the commands since the oldest frame still to come are needed.
                let horizon = now - camera.params().latency_s - camera.params().period_s;
                let keep_from = issued.iter().rposition(|(t, _)| *t <= horizon).unwrap_or(0);
                issued.drain(..keep_from);
                summary.note(now, &cmd, region, &m.shape);
                let losses = plant.current_losses();
                on_row(row(
                    RowInput {
                        state: &st,
                        frame: Some(&frame),
                        s: cmd.s,
                        cmd: &cmd,
                        omega: cmd.omega,
                        events: cmd.events.label(),
                        losses: &losses,
                        first_loss: plant.first_loss(),
                        contacts: plant.wheel_contacts(),
                    },
                    region,
                    path,
                ));
                if let Some(outcome) = RunSummary::finished(&cmd) {
                    summary.outcome = outcome;
                    return Ok(());
                }
                held = Some((now, cmd));
            }
            if now >= max_time - TIME_EPS_S {
                return Ok(());
            }
            let next = camera.next_event_time().min(max_time);
            let span = next - now;
            if span <= TIME_EPS_S {
                // Only possible if the camera's schedule stalls; never spin on it.
                return Err(PlantError::BadCommand(format!(
                    "camera schedule does not advance at t = {now} s"
                )));
            }
            let dt = plant.step_s();
            let n = (span / dt - 1e-9).ceil().max(1.0) as usize;
            let h = span / n as f64;
            let (omega, t_cmd, cmd) = match &held {
                Some((t, c)) => (c.omega, *t, Some(*c)),
                None => ([0.0; 4], now, None),
            };
            plant_steps += n as u64;
            // The tracker sees the plant at least every `dt` of simulated time, between the plant's
            // own steps (they are not cut for it).
            let (s_now, phase_now) = (controller.s(), controller.phase());
            plant.set_feedback_tracking(matches!(&cmd, Some(c) if c.phase == Phase::Tracking));
            let stopped = plant.advance_observed(&omega, span, h, &mut |o| {
                let (s, phase) = match &cmd {
                    Some(c) => (s_during(c, o.state.time - t_cmd, t_path), c.phase),
                    None => (s_now, phase_now),
                };
                tracker.observe(&o.state, s, phase, o.slip_total_m);
                stop_on_loss && o.lost
            })?;
            if stopped {
                let st = plant.state();
                let (s, phase) = match &cmd {
                    Some(c) => (s_during(c, st.time - t_cmd, t_path), c.phase),
                    None => (s_now, phase_now),
                };
                // Before the first frame nothing was commanded: the wheels stand still.
                let shown = cmd.unwrap_or_else(|| Command::stopped(s, phase, Events::default()));
                let losses = plant.current_losses();
                on_row(row(
                    RowInput {
                        state: &st,
                        frame: None,
                        s,
                        cmd: &shown,
                        omega,
                        events: String::new(),
                        losses: &losses,
                        first_loss: plant.first_loss(),
                        contacts: plant.wheel_contacts(),
                    },
                    region,
                    path,
                ));
                summary.outcome = Outcome::StoppedAtLoss;
                return Ok(());
            }
        }
    })();
    if let Err(e) = result {
        summary.outcome = Outcome::PlantFailed(e);
    }
    summary.final_state = plant.state();
    summary.duration = summary.final_state.time;
    summary
}
