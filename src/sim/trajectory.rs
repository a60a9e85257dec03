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
    pub x_p: f64,
    pub y_p: f64,
    pub theta_p: f64,
    pub x_r: f64,
    pub y_r: f64,
    pub theta_r: f64,
    /// Commanded wheel speeds (rad/s).
    pub omega_1: f64,
    pub omega_2: f64,
    pub omega_3: f64,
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
    /// The path's target paper pose at s (world).
    pub x_p_target: f64,
    pub y_p_target: f64,
    pub theta_p_target: f64,
    /// True robot pose, world (m, m, rad).
    pub x_robot: f64,
    pub y_robot: f64,
    pub theta_robot: f64,
    /// When the camera frame of the `_meas` columns was taken (s).
    pub frame_time: f64,
    /// Measured sheet pose, world.
    pub x_p_meas: f64,
    pub y_p_meas: f64,
    pub theta_p_meas: f64,
    /// Measured robot pose, world.
    pub x_robot_meas: f64,
    pub y_robot_meas: f64,
    pub theta_robot_meas: f64,
    /// Measured x_R (what the shape policy uses in closed loop).
    pub x_r_meas: f64,
    pub y_r_meas: f64,
    pub theta_r_meas: f64,
    /// Each wheel's slip speed beyond rolling over the last physics step (m/s; 0 on the ideal plant).
    pub slip_1: f64,
    pub slip_2: f64,
    pub slip_3: f64,
    pub slip_4: f64,
    /// What each wheel stands on: paper, desk, edge.
    pub surface_1: String,
    pub surface_2: String,
    pub surface_3: String,
    pub surface_4: String,
    /// Each wheel's normal load over the last physics step (N; 0 on the ideal plant).
    pub normal_1: f64,
    pub normal_2: f64,
    pub normal_3: f64,
    pub normal_4: f64,
    /// Magnitude of each wheel's in-plane friction (traction) force over the last physics step (N).
    pub traction_1: f64,
    pub traction_2: f64,
    pub traction_3: f64,
    pub traction_4: f64,
    /// Each wheel's spin-friction torque about the vertical over the last physics step (N·m, counter-
    /// clockwise on the wheel).
    pub spin_torque_1: f64,
    pub spin_torque_2: f64,
    pub spin_torque_3: f64,
    pub spin_torque_4: f64,
    /// Where each wheel's patch is on its limit surface, √((|F|/μN)² + (|τ|/(μN·e))²), over the last
    /// physics step (0–1; 1 is sliding).
    pub utilisation_1: f64,
    pub utilisation_2: f64,
    pub utilisation_3: f64,
    pub utilisation_4: f64,
    /// |true sheet centre − x_P(s)| (m) and the heading difference (rad).
    pub position_deviation: f64,
    pub angle_deviation: f64,
    /// First loss of dual-differential drive so far: when (s; empty if none), which wheel (1..4) and
    /// why.
    pub loss_time: Option<f64>,
    pub loss_wheel: Option<usize>,
    pub loss_reason: String,
}
