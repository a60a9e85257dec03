//! The rapier2d physics plant (MODEL.md §5): the controller's wheel-speed commands drive a robot whose
//! wheels grip the sheet and the desk through Coulomb friction, so slip comes from forces.
//!
//! * `params`: [`PhysicsParams`] and its validation, with each step solver's own table
//!   ([`ImplicitParams`], [`JointParams`]);
//! * `scene`: the bodies, the wheels with their loads and surfaces, and the step's contact list,
//!   enumerated once for both solvers;
//! * `solver`: the step-solver trait and the choice of solver;
//! * `implicit_solver`, `joint_solver`: the two step solvers, each with its own state;
//! * `contact`: which surface each wheel's patch stands on, and the share of its load on the sheet
//!   (the model's rectangle clipped with parry2d for the ideal plant, the Hertz ellipse's pressure
//!   for this one; paper frame);
//! * `drivetrain`: a wheel's gear motor, servo and threshold torque (the implicit step's spin terms,
//!   and the closed-form law the joint solver folds into its contact's rolling row);
//! * `oring`: the O-ring patch's spin lever, tangential (brush) and vertical (Hertz) stiffness;
//! * `loads`: the four normal loads from a rigid chassis on four O-rings;
//! * `implicit`: the implicit solver's convex problem (inertia, the patches' limit surfaces,
//!   drivetrains) and its Newton minimiser;
//! * `friction`: the joint solver's Coulomb contacts as rapier joint motors with a circular limit,
//!   and its re-solve loop;
//! * `plant`: [`PhysicsPlant`], which implements [`crate::plant::Plant`]: the step loop, the
//!   surfaces and loads after each step, drive losses;
//! * `stepping`: the step lengths (fixed, or adaptive under a local error bound, short at events);
//! * `convert`: the only glam ↔ nalgebra conversions.
//!
//! Public: the plant, its parameters, its statistics and the O-ring patch law (`oring::hertz_patch`);
//! the rest is crate-internal.
//!
//! Not here: the ideal plant (`plant::kinematic`), the camera, or any control.

pub(crate) mod contact;
mod convert;
mod drivetrain;
mod friction;
mod implicit;
mod implicit_solver;
mod joint_solver;
mod loads;
pub mod oring;
mod params;
#[cfg(test)]
mod patch_tests;
mod plant;
mod scene;
mod solver;
mod stepping;

pub use params::{
    DamperForm, DrivetrainParams, FrictionPair, ImplicitParams, JointParams, LoadModel, LoadParams,
    ORingParams, PhysicsError, PhysicsParams, SolverKind, StepKind, TangentialLaw, WheelTolerance,
};
pub use plant::{PhysicsPlant, PhysicsStats};
pub use stepping::{StepCaps, StepStats};
