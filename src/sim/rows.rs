//! Builds trajectory rows from what a loop knows at one instant.

use crate::control::{Command, Controller};
use crate::model::{wrap_angle, Path, Pose2, Region};
use crate::plant::kinematic::wheel_surfaces;
use crate::plant::DriveLoss;
use crate::plant::{PlantState, WheelContact};
use crate::sensing::Frame;
use crate::sim::TrajectoryRow;

use super::world::loss_label;

/// What a row shows besides the true state.
pub(crate) struct RowInput<'a> {
    pub(crate) state: &'a PlantState,
    /// The camera frame the controller (or the log) has at this instant; `None`: the true state.
    pub(crate) frame: Option<&'a Frame>,
    /// The controller's s now.
    pub(crate) s: f64,
    pub(crate) cmd: &'a Command,
    /// The wheel speeds commanded now (rad/s).
    pub(crate) omega: [f64; 4],
    pub(crate) events: String,
    pub(crate) losses: &'a [DriveLoss],
    pub(crate) first_loss: Option<DriveLoss>,
    pub(crate) contacts: Option<[WheelContact; 4]>,
}

pub(crate) fn row(inp: RowInput<'_>, region: &Region, path: &Path) -> TrajectoryRow {
    let st = inp.state;
    let shape = st.shape();
    let seg = region.segment(&shape);
    let target = path.paper_pose(inp.s);
    let (paper_m, robot_m, frame_time) = match inp.frame {
        Some(f) => (f.paper, f.robot, f.taken_at),
        None => (st.paper, st.robot, st.time),
    };
    let shape_m: Pose2 = paper_m.relative(&robot_m);
    let per_wheel =
        |f: fn(&WheelContact) -> f64| inp.contacts.map_or([0.0; 4], |c| c.each_ref().map(f));
    let slip = per_wheel(|w| w.slip_speed);
    let normal = per_wheel(|w| w.normal_force);
    let traction = per_wheel(|w| w.friction_force);
    let spin = per_wheel(|w| w.spin_torque);
    let used = per_wheel(|w| w.utilisation);
    let surfaces = match inp.contacts {
        Some(c) => c.map(|w| w.surface),
        None => wheel_surfaces(&region.geometry, &region.sheet, &shape),
    };
    let surface = |i: usize| surfaces[i].label().to_string();
    let mode = inp
        .losses
        .first()
        .map_or("dual_diff", |l| loss_label(&l.reason))
        .to_string();
    let cmd = inp.cmd;
    TrajectoryRow {
        t: st.time,
        s: inp.s,
        beta: cmd.beta,
        alpha: cmd.alpha,
        x_p: st.paper.x,
        y_p: st.paper.y,
        theta_p: st.paper.theta,
        x_r: shape.x,
        y_r: shape.y,
        theta_r: shape.theta,
        omega_1: inp.omega[0],
        omega_2: inp.omega[1],
        omega_3: inp.omega[2],
        omega_4: inp.omega[3],
        mode,
        phase: cmd.phase.label().to_string(),
        event: inp.events,
        segment_length: seg.map_or(0.0, |s| s.length()),
        min_clearance: region.min_clearance(&shape),
        x_p_target: target.x,
        y_p_target: target.y,
        theta_p_target: target.theta,
        x_robot: st.robot.x,
        y_robot: st.robot.y,
        theta_robot: st.robot.theta,
        frame_time,
        x_p_meas: paper_m.x,
        y_p_meas: paper_m.y,
        theta_p_meas: paper_m.theta,
        x_robot_meas: robot_m.x,
        y_robot_meas: robot_m.y,
        theta_robot_meas: robot_m.theta,
        x_r_meas: shape_m.x,
        y_r_meas: shape_m.y,
        theta_r_meas: shape_m.theta,
        slip_1: slip[0],
        slip_2: slip[1],
        slip_3: slip[2],
        slip_4: slip[3],
        surface_1: surface(0),
        surface_2: surface(1),
        surface_3: surface(2),
        surface_4: surface(3),
        normal_1: normal[0],
        normal_2: normal[1],
        normal_3: normal[2],
        normal_4: normal[3],
        traction_1: traction[0],
        traction_2: traction[1],
        traction_3: traction[2],
        traction_4: traction[3],
        spin_torque_1: spin[0],
        spin_torque_2: spin[1],
        spin_torque_3: spin[2],
        spin_torque_4: spin[3],
        utilisation_1: used[0],
        utilisation_2: used[1],
        utilisation_3: used[2],
        utilisation_4: used[3],
        position_deviation: (st.paper.position() - target.position()).norm(),
        angle_deviation: wrap_angle(st.paper.theta - target.theta).abs(),
        loss_time: inp.first_loss.map(|l| l.time),
        loss_wheel: inp.first_loss.map(|l| l.wheel + 1),
        loss_reason: inp
            .first_loss
            .map_or("", |l| loss_label(&l.reason))
            .to_string(),
    }
}

/// A row of the ideal loop ([`super::run`]): true state, no camera, no contacts; losses from H.
pub(crate) fn ideal_row(
    state: &PlantState,
    cmd: &Command,
    controller: &Controller,
    region: &Region,
) -> TrajectoryRow {
    let losses = super::world::losses_from_region(region, state);
    row(
        RowInput {
            state,
            frame: None,
            s: cmd.s,
            cmd,
            omega: cmd.omega,
            events: cmd.events.label(),
            losses: &losses,
            first_loss: None,
            contacts: None,
        },
        region,
        controller.path(),
    )
}
