//! One trial from a [`TrialSetup`]: build the plant, the camera and the controller, run the chosen
//! loop, and gather its [`RunMetrics`].

use thiserror::Error;

use crate::control::{Controller, ControllerParams};
use crate::model::{wrap_angle, Kinematics, Path, Pose2, Region, RobotGeometry, Sheet};
use crate::plant::physics::{PhysicsError, PhysicsParams, PhysicsStats};
use crate::plant::DriveLoss;
use crate::plant::{KinematicPlant, PhysicsPlant, Plant, PlantState};
use crate::sensing::{Camera, CameraError, CameraParams};
use crate::sim::TrajectoryRow;

use super::metrics::{RunMetrics, Tracker};
use super::world::IdealWorld;
use super::{closed_loop, open_loop, LoopKind, Outcome, PlantKind, RunSummary};

/// Everything one trial needs (a scenario builds it: `Scenario::trial`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSetup {
    pub(crate) robot: RobotGeometry,
    pub(crate) sheet: Sheet,
    pub(crate) path: Path,
    /// The controller's parameters; in closed loop its `feedback_gain` is K of §6.2. Open loop runs
    /// the simulator without feedback (K = 0): the paper's simulator had no camera.
    pub controller: ControllerParams,
    /// x_R at the start; the sheet starts on its path at s = 0.
    pub(crate) start_shape: Pose2,
    /// The physics plant's parameters (unused on the kinematic plant).
    pub physics: PhysicsParams,
    /// The camera's parameters (closed loop measures with it; open loop only logs it).
    pub camera: CameraParams,
    pub(crate) plant: PlantKind,
    pub(crate) loop_kind: LoopKind,
    /// Largest RK4 step of the kinematic plant (s).
    pub(crate) kinematic_step_s: f64,
    /// The run stops here whatever the controller is doing (s).
    pub(crate) max_duration_s: f64,
    /// End the run at the first loss of dual-differential drive (the plant's first step that loses
    /// it), with a last row there.
    pub(crate) stop_on_loss: bool,
}

/// Why a trial could not run to an outcome.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TrialError {
    /// The physics plant could not be built from the setup's parameters.
    #[error("building the physics plant: {0}")]
    Physics(#[from] PhysicsError),
    /// The camera could not be built from the setup's parameters.
    #[error("building the camera: {0}")]
    Camera(#[from] CameraError),
    /// The run took more steps than its time budget allows ([`super::step_budget`]).
    #[error(
        "step budget exceeded: {limit} {what} steps by t = {time} s of a {max_duration_s} s run \
         (a loop stopped advancing time)"
    )]
    StepBudget {
        /// Which steps ran over: `controller` or `plant`.
        what: &'static str,
        /// The budget that was exceeded (steps).
        limit: u64,
        /// Simulated time when the run stopped (s).
        time: f64,
        /// The run's time budget, `simulation.max_duration_s` (s).
        max_duration_s: f64,
    },
}

/// A finished trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// Everything the run is judged by.
    pub metrics: RunMetrics,
    /// The controller-side summary (events, switching points); in open loop, the simulator's.
    pub summary: RunSummary,
    /// The plant's true state when the run ended.
    pub final_state: PlantState,
    /// The physics plant's solver counters; `None` on the kinematic plant.
    pub physics_stats: Option<PhysicsStats>,
}

impl TrialSetup {
    pub(crate) fn start_paper(&self) -> Pose2 {
        self.path.paper_pose(0.0)
    }

    /// The true state at t = 0: the sheet at the path's start, the robot at `start_shape` on it.
    pub fn start_state(&self) -> PlantState {
        let paper = self.start_paper();
        PlantState {
            time: 0.0,
            paper,
            robot: paper.compose(&self.start_shape),
        }
    }

    pub(crate) fn region(&self) -> Region {
        Region::new(self.robot, self.sheet)
    }

    pub(crate) fn kinematic_plant(&self) -> KinematicPlant {
        KinematicPlant::new(
            Kinematics::new(self.robot),
            self.start_paper(),
            self.start_shape,
            self.kinematic_step_s,
        )
    }

    pub(crate) fn physics_plant(&self) -> Result<PhysicsPlant, PhysicsError> {
        PhysicsPlant::new(self.robot, self.sheet, &self.physics, self.start_state())
    }

    /// The controller of this trial's loop: in open loop without feedback (K = 0); in closed loop
    /// stepping once per camera frame (its control period is the camera's).
    pub(crate) fn controller(&self) -> Controller {
        let mut params = self.controller;
        match self.loop_kind {
            LoopKind::Open => params.feedback_gain = [0.0; 3],
            LoopKind::Closed => params.control_period_s = self.camera.period_s,
        }
        self.controller_with(params)
    }

    /// A controller of this trial's robot, sheet and path with `params` as given.
    pub(crate) fn controller_with(&self, params: ControllerParams) -> Controller {
        Controller::new(
            Kinematics::new(self.robot),
            self.region(),
            self.path.clone(),
            params,
        )
        .with_run_limit(self.max_duration_s)
    }

    /// The camera, its first frame at −latency so that frames arrive on `k·period` from t = 0.
    pub(crate) fn camera(&self) -> Result<Camera, CameraError> {
        Camera::new(&self.camera, -self.camera.latency_s)
    }
}

/// Runs one trial; `on_row` sees the trajectory rows as they are made.
/// What a finished loop leaves on its plant, in the order `run_trial` gathers it.
type Finished = (
    RunSummary,
    PlantState,
    Option<DriveLoss>,
    [f64; 4],
    Option<PhysicsStats>,
    Outcome,
);

/// Runs the trial on its plant and loop, handing each trajectory row to `on_row` as it is made.
pub fn run_trial(
    setup: &TrialSetup,
    on_row: impl FnMut(TrajectoryRow),
) -> Result<TrialResult, TrialError> {
    let region = setup.region();
    let mut camera = setup.camera()?;
    let mut controller = setup.controller();
    let mut tracker = Tracker::new(&setup.path);
    // One generic run per plant type (static dispatch keeps the step loop monomorphic).
    let (summary, final_state, first_loss, slip, stats, outcome) = match setup.plant {
        PlantKind::Kinematic => run_on(
            setup,
            &mut controller,
            &mut IdealWorld::new(setup.kinematic_plant(), region, setup.kinematic_step_s),
            &mut camera,
            &region,
            &mut tracker,
            on_row,
        ),
        PlantKind::Physics => run_on(
            setup,
            &mut controller,
            &mut setup.physics_plant()?,
            &mut camera,
            &region,
            &mut tracker,
            on_row,
        ),
    };
    if let Outcome::StepBudgetExceeded { what, limit, time } = outcome {
        return Err(TrialError::StepBudget {
            what,
            limit,
            time,
            max_duration_s: setup.max_duration_s,
        });
    }
    let goal = setup.path.paper_pose(1.0);
    let metrics = RunMetrics {
        plant: setup.plant,
        loop_kind: setup.loop_kind,
        success: outcome == Outcome::Completed,
        outcome,
        duration_s: final_state.time,
        max_position_deviation_m: tracker.max_position_deviation_m,
        max_angle_deviation_rad: tracker.max_angle_deviation_rad,
        max_path_distance_m: tracker.max_path_distance_m,
        goal_position_error_m: (final_state.paper.position() - goal.position()).norm(),
        goal_angle_error_rad: wrap_angle(final_state.paper.theta - goal.theta).abs(),
        max_ideal_deviation_m: tracker.max_ideal_deviation_m,
        escape_position_error_m: tracker.escape_position_error_m,
        switching_points: summary.switching_points,
        bracket_repetitions: summary.repetitions,
        first_loss,
        slip_distance_m: slip,
        tracking: tracker.tracking,
        bracket: tracker.bracket,
        steps: tracker.steps,
        controller_steps: summary.controller_steps,
    };
    Ok(TrialResult {
        metrics,
        summary,
        final_state,
        physics_stats: stats,
    })
}

/// The chosen loop on a built plant: the controller-side summary, and what the run left on the
/// plant.
fn run_on<P: Plant>(
    setup: &TrialSetup,
    controller: &mut Controller,
    plant: &mut P,
    camera: &mut Camera,
    region: &Region,
    tracker: &mut Tracker<'_>,
    on_row: impl FnMut(TrajectoryRow),
) -> Finished {
    let (summary, outcome) = match setup.loop_kind {
        LoopKind::Closed => {
            let s = closed_loop::run(
                controller,
                plant,
                camera,
                region,
                setup.max_duration_s,
                setup.stop_on_loss,
                tracker,
                on_row,
            );
            let outcome = s.outcome.clone();
            (s, outcome)
        }
        LoopKind::Open => {
            // The simulator, recorded at the target plant's step.
            let mut sim = setup.kinematic_plant();
            let rec = open_loop::record(
                controller,
                &mut sim,
                region,
                setup.max_duration_s,
                plant.step_s(),
            );
            let stop = setup.stop_on_loss;
            let outcome =
                match open_loop::replay(&rec, plant, camera, region, stop, tracker, on_row) {
                    Ok(false) => rec.summary.outcome.clone(),
                    Ok(true) => Outcome::StoppedAtLoss,
                    Err(e) => Outcome::PlantFailed(e),
                };
            (rec.summary, outcome)
        }
    };
    (
        summary,
        plant.state(),
        plant.first_loss(),
        plant.slip_distances(),
        plant.physics_stats(),
        outcome,
    )
}
