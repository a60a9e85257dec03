//! Open loop (§6.1): the controller runs on the ideal kinematic plant (the simulator) and its wheel
//! speeds are recorded; the recording is then replayed on a plant with no feedback.
//!
//! ω(t) is recorded at the target plant's step (the physics step, 1 ms by default): the simulator
//! integrates each control step in pieces of that length (one RK4 step each), and each piece gets the
//! mean of the continuously evaluated law over it (the trapezoid of its two ends), so a wheel turns
//! through the simulator's angle over every piece. The replay holds each piece's ω for its length.
//! The camera only logs.
//!
//! Not here: closed loop (`closed_loop`).

use crate::control::{Command, Controller, Events, Phase};
use crate::model::{Pose2, Region};
use crate::plant::{KinematicPlant, Plant, PlantError};
use crate::sensing::Camera;
use crate::sim::TrajectoryRow;

use super::metrics::Tracker;
use super::rows::{row, RowInput};
use super::{drive, s_during, Outcome, RunSummary};

/// One recorded piece of ω(t), held for `duration`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Piece {
    /// Start time (s).
    pub(crate) t: f64,
    /// Length (s).
    pub(crate) duration: f64,
    /// Mean wheel speeds over the piece (rad/s).
    pub(crate) omega: [f64; 4],
    /// Index of the controller command it belongs to in [`Recording::commands`].
    pub(crate) command: usize,
    /// The simulator's sheet pose at the end of the piece.
    pub(crate) paper_end: Pose2,
}

/// A controller command of the simulator run, and when it started (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RecordedCommand {
    pub(crate) t: f64,
    pub(crate) cmd: Command,
}

/// The simulator's run: its commands, ω(t) in pieces, and its summary.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Recording {
    pub(crate) commands: Vec<RecordedCommand>,
    /// The command that ended the run (done, stuck, or the last one when time ran out).
    pub(crate) last: Option<Command>,
    pub(crate) pieces: Vec<Piece>,
    pub(crate) summary: RunSummary,
}

/// Runs `controller` on the ideal plant (true state, law evaluated continuously) and records ω(t) in
/// pieces no longer than `piece_s` (s) that end on every control step's end.
pub(crate) fn record(
    controller: &mut Controller,
    plant: &mut KinematicPlant,
    region: &Region,
    max_time: f64,
    piece_s: f64,
) -> Recording {
    let mut commands = Vec::new();
    let mut pieces = Vec::new();
    let mut last = None;
    let summary = drive(
        controller,
        plant,
        region,
        max_time,
        |_, cmd| last = Some(*cmd),
        |plant, controller, cmd| {
            let index = commands.len();
            let t0 = plant.state().time;
            commands.push(RecordedCommand { t: t0, cmd: *cmd });
            let law = super::ideal_law(controller, cmd);
            if cmd.duration <= 0.0 {
                return Ok(());
            }
            // The same split as the physics plant's advance: equal pieces ending exactly on the command.
            let n = (cmd.duration / piece_s - 1e-9).ceil().max(1.0) as usize;
            let h = cmd.duration / n as f64;
            let mut w0 = law(0.0, &plant.state());
            for k in 0..n {
                let offset = k as f64 * h;
                let t = plant.state().time;
                plant.advance_law(&|e, st| law(offset + e, st), h)?;
                let end = plant.state();
                let w1 = law(offset + h, &end);
                let omega = std::array::from_fn(|i| 0.5 * (w0[i] + w1[i]));
                pieces.push(Piece {
                    t,
                    duration: h,
                    omega,
                    command: index,
                    paper_end: end.paper,
                });
                w0 = w1;
            }
            Ok(())
        },
    );
    Recording {
        commands,
        last,
        pieces,
        summary,
    }
}

/// Replays a recording on `plant` (no feedback), the camera logging one row per delivered frame and
/// a last row at the end. The tracker sees every step. Stops at the first plant failure and, with
/// `stop_on_loss`, at the first loss of dual-differential drive (then `Ok(true)`, the last row there).
pub(crate) fn replay<P: Plant>(
    rec: &Recording,
    plant: &mut P,
    camera: &mut Camera,
    region: &Region,
    stop_on_loss: bool,
    tracker: &mut Tracker<'_>,
    mut on_row: impl FnMut(TrajectoryRow),
) -> Result<bool, PlantError> {
    let path = tracker.path();
    let t_path = path.duration();
    let mut events = String::new();
    let mut next_command = 0;
    let idle = Command::stopped(0.0, Phase::Tracking, Events::default());
    let mut log = |plant: &P,
                   camera: &mut Camera,
                   events: &mut String,
                   current: Option<(&RecordedCommand, [f64; 4])>,
                   force: bool| {
        let st = plant.state();
        camera.sample_due_frames(st.time, &st);
        let frame = camera.deliver(st.time);
        if frame.is_none() && !force {
            return;
        }
        let (cmd, omega, s) = match current {
            Some((rc, w)) => (rc.cmd, w, s_during(&rc.cmd, st.time - rc.t, t_path)),
            None => {
                let cmd = rec.last.unwrap_or(idle);
                (cmd, cmd.omega, cmd.s)
            }
        };
        let losses = plant.current_losses();
        on_row(row(
            RowInput {
                state: &st,
                frame: frame.as_ref(),
                s,
                cmd: &cmd,
                omega,
                events: std::mem::take(events),
                losses: &losses,
                first_loss: plant.first_loss(),
                contacts: plant.wheel_contacts(),
            },
            region,
            path,
        ));
    };
    for piece in &rec.pieces {
        // Events of the commands that started by now.
        while next_command <= piece.command {
            for e in rec.commands[next_command].cmd.events.iter() {
                if !events.is_empty() {
                    events.push(';');
                }
                events.push_str(&e.label());
            }
            next_command += 1;
        }
        let rc = &rec.commands[piece.command];
        log(plant, camera, &mut events, Some((rc, piece.omega)), false);
        plant.advance(&piece.omega, piece.duration)?;
        let st = plant.state();
        let s = s_during(&rc.cmd, st.time - rc.t, t_path);
        let slip: f64 = plant.slip_distances().iter().sum();
        tracker.observe(&st, s, rc.cmd.phase, slip);
        tracker.observe_ideal(&st, &piece.paper_end);
        if stop_on_loss && plant.first_loss().is_some() {
            log(plant, camera, &mut events, Some((rc, piece.omega)), true);
            return Ok(true);
        }
    }
    // The command that ended the run was never advanced: its events (completed or stuck, after
    // leaving H when it did) are booked here.
    if matches!(rec.summary.outcome, Outcome::Completed | Outcome::Stuck(_)) {
        if let Some(last) = rec.last {
            for e in last.events.iter() {
                if !events.is_empty() {
                    events.push(';');
                }
                events.push_str(&e.label());
            }
        }
    }
    log(plant, camera, &mut events, None, true);
    Ok(false)
}
