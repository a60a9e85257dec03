//! Plants the controller drives: the ideal kinematic plant (the paper's §6.1 "simulator") and, behind
//! the same trait, the rapier2d physics plant.
//!
//! Not here: any control decision. A plant takes wheel-speed commands and reports true poses, its
//! losses of dual-differential drive and its slip.

pub mod kinematic;
pub mod physics;

use serde::Serialize;
use thiserror::Error;

use crate::model::Pose2;

pub use kinematic::KinematicPlant;
pub use physics::PhysicsPlant;

/// The true state of the world (what a perfect camera would see).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Simulated time (s).
    pub time: f64,
    /// The sheet's pose in the world: its centre and the heading of its x axis.
    pub paper: Pose2,
    /// The robot's pose in the world: its centre and heading.
    pub robot: Pose2,
}

impl PlantState {
    /// x_R: the robot's pose relative to the sheet.
    pub fn shape(&self) -> Pose2 {
        self.paper.relative(&self.robot)
    }

    /// Whether the time and both poses are finite numbers.
    pub fn is_finite(&self) -> bool {
        self.time.is_finite() && self.paper.is_finite() && self.robot.is_finite()
    }
}

/// What a wheel's contact patch stands on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Surface {
    /// The patch lies wholly on the sheet.
    Paper,
    /// The patch lies wholly on the desk.
    Desk,
    /// The patch lies across the sheet's edge.
    Edge,
}

impl Surface {
    /// The surface's name in the trajectory: `paper`, `desk` or `edge`.
    pub fn label(&self) -> &'static str {
        match self {
            Surface::Paper => "paper",
            Surface::Desk => "desk",
            Surface::Edge => "edge",
        }
    }
}

/// One wheel's contact as the plant resolved it over the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelContact {
    /// What the wheel's patch stands on.
    pub surface: Surface,
    /// Speed of the contact point relative to the surface under it, beyond rolling (m/s).
    pub slip_speed: f64,
    /// Normal load on the wheel (N).
    pub normal_force: f64,
    /// Magnitude of the in-plane friction (traction) force on the wheel (N).
    pub friction_force: f64,
    /// Friction torque about the vertical on the wheel's patch (N·m): spin friction.
    pub spin_torque: f64,
    /// Where the patch's wrench lies on its limit surface, √((|F|/μN)² + (|τ|/(μN·e))²): 0 (no load
    /// on the friction) to 1 (sliding). The larger of the sheet's and the desk's for a patch on the
    /// edge.
    pub utilisation: f64,
}

/// Why dual-differential drive is lost (MODEL.md §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DriveLossReason {
    /// A hand's patch is not wholly on the sheet.
    HandOffPaper,
    /// A foot's patch touches the sheet.
    FootOnPaper,
    /// A hand has slipped on the sheet faster than the threshold for the set duration; the fastest slip
    /// speed of that spell so far (m/s).
    HandSlip(f64),
}

/// One wheel's loss of dual-differential drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveLoss {
    /// Simulated time (s) at the end of the step where it was seen; for a hand slip, of the first step
    /// of the slip that lasted `hand_slip_duration_s`.
    pub time: f64,
    /// Wheel index 0..4 (the paper's wheels 1..4).
    pub wheel: usize,
    /// Why the wheel lost it.
    pub reason: DriveLossReason,
}

/// Why a plant step failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlantError {
    /// The state stopped being finite.
    #[error("the plant state is no longer finite at t = {time} s")]
    Diverged {
        /// Simulated time of the step that diverged (s).
        time: f64,
    },
    /// The command could not be applied (the text says why).
    #[error("invalid plant command: {0}")]
    BadCommand(String),
}

/// What [`Plant::advance_observed`] shows its observer between steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The true state.
    pub state: PlantState,
    /// ∫ slip speed dt summed over the wheels since the start (m).
    pub slip_total_m: f64,
    /// Whether dual-differential drive has been lost since the start.
    pub lost: bool,
}

impl Observation {
    /// The observation of `plant` now.
    pub fn of<P: Plant + ?Sized>(plant: &P) -> Self {
        Self {
            state: plant.state(),
            slip_total_m: plant.slip_distances().iter().sum(),
            lost: plant.first_loss().is_some(),
        }
    }
}

/// A plant driven by wheel-speed commands.
pub trait Plant {
    /// The true state now.
    fn state(&self) -> PlantState;

    /// Holds the commanded wheel speeds ω (rad/s, wheels 1..4) for `duration` seconds.
    fn advance(&mut self, omega_cmd: &[f64; 4], duration: f64) -> Result<(), PlantError>;

    /// Holds ω for `duration` seconds like [`Plant::advance`], showing `observe` the plant between its
    /// steps: at least once every `every` seconds of simulated time and at the end. `observe`
    /// returning true stops the advance there (then `Ok(true)`). The default advances in equal
    /// pieces no longer than `every` and observes after each; a plant with steps of its own observes
    /// at the first step's end past each `every`, so the observations do not cut its steps.
    fn advance_observed(
        &mut self,
        omega_cmd: &[f64; 4],
        duration: f64,
        every: f64,
        observe: &mut dyn FnMut(&Observation) -> bool,
    ) -> Result<bool, PlantError> {
        // 1e-9 absorbs rounding in durations that are whole multiples of `every`.
        let n = (duration / every - 1e-9).ceil().max(1.0) as usize;
        let h = duration / n as f64;
        for _ in 0..n {
            self.advance(omega_cmd, h)?;
            if observe(&Observation::of(self)) {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Advances `duration` seconds with wheel speeds given by `law(elapsed, state)`. A plant that models
    /// a real robot samples the law once and holds it (the default); the ideal simulator evaluates it
    /// continuously.
    fn advance_law(
        &mut self,
        law: &dyn Fn(f64, &PlantState) -> [f64; 4],
        duration: f64,
    ) -> Result<(), PlantError> {
        let omega = law(0.0, &self.state());
        self.advance(&omega, duration)
    }

    /// Per-wheel contact detail, for plants that resolve contacts.
    fn wheel_contacts(&self) -> Option<[WheelContact; 4]> {
        None
    }

    /// Longest step the loops take on this plant (s).
    fn step_s(&self) -> f64;

    /// Every wheel that breaks dual-differential drive now (none for a plant that does not judge it).
    fn current_losses(&self) -> Vec<DriveLoss> {
        Vec::new()
    }

    /// The first loss of dual-differential drive since the start.
    fn first_loss(&self) -> Option<DriveLoss> {
        None
    }

    /// ∫ slip speed dt per wheel since the start (m); zero for a plant that cannot slip.
    fn slip_distances(&self) -> [f64; 4] {
        [0.0; 4]
    }

    /// Solver figures (physics only).
    fn physics_stats(&self) -> Option<physics::PhysicsStats> {
        None
    }

    /// Whether the closed loop tracks the path under the camera's feedback, with no switching-point
    /// motion (bracket, approach) under way: a plant with adaptive steps then takes them under its
    /// closed-loop error bound. Nothing by default.
    fn set_feedback_tracking(&mut self, _tracking: bool) {}
}
