//! The trajectory CSV: one row per control step (ideal runs) or per camera frame (runs on a plant
//! with the camera).

use serde::{Deserialize, Serialize};

/// One row of a run. `x_p`…`theta_r` are the true poses (x_P and x_R); the `_meas` columns are what
/// the camera delivered at `t` (equal to the true ones where there is no camera).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRow {
    /// Time of the row (s).
    pub t: f64,
    /// Path parameter of the controller at `t`.
    pub s: f64,
    /// β (+1 nominal forward rate, −1 backwards).
    pub beta: f64,
    /// α = Σω (rad/s).
    pub alpha: f64,
    /// True sheet centre x, world (m).
    pub x_p: f64,
    /// True sheet centre y, world (m).
    pub y_p: f64,
    /// True sheet heading, world (rad).
    pub theta_p: f64,
    /// True robot centre x relative to the sheet, paper frame (m).
    pub x_r: f64,
    /// True robot centre y relative to the sheet, paper frame (m).
    pub y_r: f64,
    /// True robot heading relative to the sheet (rad).
    pub theta_r: f64,
    /// Commanded speed of wheel 1 (rad/s).
    pub omega_1: f64,
    /// Commanded speed of wheel 2 (rad/s).
    pub omega_2: f64,
    /// Commanded speed of wheel 3 (rad/s).
    pub omega_3: f64,
    /// Commanded speed of wheel 4 (rad/s).
    pub omega_4: f64,
    /// `dual_diff`, or why dual-differential drive is lost now: `hand_off_paper`, `foot_on_paper`,
    /// `hand_slip`.
    pub mode: String,
    /// Controller phase: tracking, bracket_back, bracket_forward, done, stuck.
    pub phase: String,
    /// Switching points, bracket repetitions, escapes since the last row (`;`-separated); empty
    /// otherwise.
    pub event: String,
    /// Length of LL' through the true robot centre (m); 0 outside H.
    pub segment_length: f64,
    /// Smallest wheel clearance to its constraining edge, true shape (m); negative outside H.
    pub min_clearance: f64,
    /// The path's target sheet centre x at s, world (m).
    pub x_p_target: f64,
    /// The path's target sheet centre y at s, world (m).
    pub y_p_target: f64,
    /// The path's target sheet heading at s, world (rad).
    pub theta_p_target: f64,
    /// True robot centre x, world (m).
    pub x_robot: f64,
    /// True robot centre y, world (m).
    pub y_robot: f64,
    /// True robot heading, world (rad).
    pub theta_robot: f64,
    /// When the camera frame of the `_meas` columns was taken (s).
    pub frame_time: f64,
    /// Measured sheet centre x, world (m).
    pub x_p_meas: f64,
    /// Measured sheet centre y, world (m).
    pub y_p_meas: f64,
    /// Measured sheet heading, world (rad).
    pub theta_p_meas: f64,
    /// Measured robot centre x, world (m).
    pub x_robot_meas: f64,
    /// Measured robot centre y, world (m).
    pub y_robot_meas: f64,
    /// Measured robot heading, world (rad).
    pub theta_robot_meas: f64,
    /// Measured x_R: robot centre x relative to the sheet, paper frame (m); what the shape policy
    /// uses in closed loop.
    pub x_r_meas: f64,
    /// Measured robot centre y relative to the sheet, paper frame (m).
    pub y_r_meas: f64,
    /// Measured robot heading relative to the sheet (rad).
    pub theta_r_meas: f64,
    /// Wheel 1's slip speed beyond rolling over the last physics step (m/s; 0 on the ideal plant).
    pub slip_1: f64,
    /// Wheel 2's slip speed beyond rolling over the last physics step (m/s; 0 on the ideal plant).
    pub slip_2: f64,
    /// Wheel 3's slip speed beyond rolling over the last physics step (m/s; 0 on the ideal plant).
    pub slip_3: f64,
    /// Wheel 4's slip speed beyond rolling over the last physics step (m/s; 0 on the ideal plant).
    pub slip_4: f64,
    /// What wheel 1 stands on: paper, desk, edge.
    pub surface_1: String,
    /// What wheel 2 stands on: paper, desk, edge.
    pub surface_2: String,
    /// What wheel 3 stands on: paper, desk, edge.
    pub surface_3: String,
    /// What wheel 4 stands on: paper, desk, edge.
    pub surface_4: String,
    /// Wheel 1's normal load over the last physics step (N; 0 on the ideal plant).
    pub normal_1: f64,
    /// Wheel 2's normal load over the last physics step (N; 0 on the ideal plant).
    pub normal_2: f64,
    /// Wheel 3's normal load over the last physics step (N; 0 on the ideal plant).
    pub normal_3: f64,
    /// Wheel 4's normal load over the last physics step (N; 0 on the ideal plant).
    pub normal_4: f64,
    /// Magnitude of wheel 1's in-plane friction force over the last physics step (N).
    pub traction_1: f64,
    /// Magnitude of wheel 2's in-plane friction force over the last physics step (N).
    pub traction_2: f64,
    /// Magnitude of wheel 3's in-plane friction force over the last physics step (N).
    pub traction_3: f64,
    /// Magnitude of wheel 4's in-plane friction force over the last physics step (N).
    pub traction_4: f64,
    /// Wheel 1's spin-friction torque about the vertical over the last physics step (N·m,
    /// counter-clockwise on the wheel).
    pub spin_torque_1: f64,
    /// Wheel 2's spin-friction torque about the vertical over the last physics step (N·m,
    /// counter-clockwise on the wheel).
    pub spin_torque_2: f64,
    /// Wheel 3's spin-friction torque about the vertical over the last physics step (N·m,
    /// counter-clockwise on the wheel).
    pub spin_torque_3: f64,
    /// Wheel 4's spin-friction torque about the vertical over the last physics step (N·m,
    /// counter-clockwise on the wheel).
    pub spin_torque_4: f64,
    /// Where wheel 1's patch is on its limit surface, √((|F|/μN)² + (|τ|/(μN·e))²), over the last
    /// physics step (0–1; 1 is sliding).
    pub utilisation_1: f64,
    /// Where wheel 2's patch is on its limit surface over the last physics step (0–1; 1 is
    /// sliding).
    pub utilisation_2: f64,
    /// Where wheel 3's patch is on its limit surface over the last physics step (0–1; 1 is
    /// sliding).
    pub utilisation_3: f64,
    /// Where wheel 4's patch is on its limit surface over the last physics step (0–1; 1 is
    /// sliding).
    pub utilisation_4: f64,
    /// |true sheet centre − x_P(s)| (m).
    pub position_deviation: f64,
    /// |true sheet heading − θ_P(s)| (rad).
    pub angle_deviation: f64,
    /// When dual-differential drive was first lost so far (s); empty if it never was.
    pub loss_time: Option<f64>,
    /// Which wheel (1..4) lost dual-differential drive first; empty if none did.
    pub loss_wheel: Option<usize>,
    /// Why dual-differential drive was first lost; empty if it never was.
    pub loss_reason: String,
}
