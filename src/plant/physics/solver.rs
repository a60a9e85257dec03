//! The step-solver trait: what turns one step's commands into the forces on the scene's bodies and
//! the wheels' spins, and the rapier world each solver wants.
//!
//! Two solvers implement it, each with its own state and its own parameter table:
//! [`ImplicitSolver`](super::implicit_solver::ImplicitSolver) (`[physics.implicit]`, the default) and
//! [`JointSolver`](super::joint_solver::JointSolver) (`[physics.joints]`). Keys both read (the
//! friction pairs, `stick_speed_m_s`, masses, drivetrains, the O-rings) stay in `[physics]`.
//!
//! Not here: the scene (`scene`), drive-loss judgement and step bookkeeping (`plant`).

use rapier2d_f64::prelude::PhysicsWorld;

use super::friction::new_world;
use super::implicit_solver::ImplicitSolver;
use super::joint_solver::JointSolver;
use super::params::{PhysicsParams, SolverKind};
use super::plant::PhysicsStats;
use super::scene::Scene;

/// One step of the physics plant: forces, spins and the bodies' motion over `h` seconds.
pub(crate) trait StepSolver: Send {
    /// Advances the scene by `h` under the wheel-speed commands `omega_cmd` (rad/s): sets each
    /// wheel's command, spin, servo integral, ground force, rolling force, spin torque and
    /// utilisation, acts on the bodies and steps rapier's world once. Adds its figures to `stats`.
    /// The surfaces and loads are those the scene measured after the last step.
    fn step(&mut self, scene: &mut Scene, omega_cmd: &[f64; 4], h: f64, stats: &mut PhysicsStats);

    /// Keeps what the solver carries from step to step, before a step that may be rejected (the
    /// adaptive steps; the joint solver keeps fixed steps and needs none).
    fn save(&mut self) {}

    /// Puts back what [`Self::save`] kept.
    fn restore(&mut self) {}
}

/// The rapier world `kind` solves in: the joint solver's iterations, or a single pass for the
/// implicit solver (rapier then has no constraint to solve, only bodies to integrate).
pub(crate) fn world_for(params: &PhysicsParams) -> PhysicsWorld {
    match params.solver {
        SolverKind::Joints => new_world(
            params.dt_s,
            params.joints.solver_iterations,
            params.joints.pgs_iterations,
        ),
        SolverKind::Implicit => new_world(params.dt_s, 1, 1),
    }
}

/// The solver `params.solver` names, with its state set up on `scene`.
pub(crate) fn solver_for(scene: &mut Scene, params: &PhysicsParams) -> Box<dyn StepSolver> {
    match params.solver {
        SolverKind::Implicit => Box::new(ImplicitSolver::new(params)),
        SolverKind::Joints => Box::new(JointSolver::new(scene, params)),
    }
}
