//! The trajectory CSV: one row per control step.

use serde::{Deserialize, Serialize};

/// One control step of a run. Poses are the true ones; `x_r`, `y_r`, `theta_r` are x_R.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRow {
    /// Time at the start of the step (s).
    pub t: f64,
    /// Path parameter at the start of the step.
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
    pub omega_1: f64,
    pub omega_2: f64,
    pub omega_3: f64,
    pub omega_4: f64,
    /// `dual_diff` while H holds, `lost` otherwise.
    pub mode: String,
    /// Controller phase: tracking, bracket_back, bracket_forward, done, stuck.
    pub phase: String,
    /// Switching points, bracket repetitions, escapes; empty otherwise.
    pub event: String,
    /// Length of LL' through the robot centre (m); 0 outside H.
    pub segment_length: f64,
    /// Smallest wheel clearance to its constraining edge (m); negative outside H.
    pub min_clearance: f64,
    /// The path's target paper pose at s (world).
    pub x_p_target: f64,
    pub y_p_target: f64,
    pub theta_p_target: f64,
}
