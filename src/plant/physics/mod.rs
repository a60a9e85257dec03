//! The rapier2d physics plant (MODEL.md §5): the controller's wheel-speed commands drive a robot whose
//! wheels grip the sheet and the desk through Coulomb friction, so slip comes from forces.
//!
//! * `params`: [`PhysicsParams`] and its validation;
//! * `contact`: which surface each wheel's patch stands on (parry2d, paper frame);
//! * `drivetrain`: a wheel's spin, servo and threshold torque, folded into its contact's rolling row;
//! * `implicit`: the default solver, one convex problem per step (inertia, friction circles,
//!   drivetrains) minimised by Newton's method;
//! * `friction`: the other solver, Coulomb friction as rapier joint motors with a circular limit;
//! * `plant`: the scene and [`PhysicsPlant`], which implements [`crate::plant::Plant`];
//! * `convert`: the only glam ↔ nalgebra conversions.
//!
//! Not here: the ideal plant (`plant::kinematic`), the camera, or any control.

pub mod contact;
pub mod convert;
pub mod drivetrain;
pub mod friction;
pub mod implicit;
pub mod loads;
pub mod oring;
pub mod params;
#[cfg(test)]
mod patch_tests;
pub mod plant;

pub use params::{
    DrivetrainParams, FrictionPair, LoadModel, LoadParams, ORingParams, PhysicsError,
    PhysicsParams, SolverKind, TangentialLaw, WheelTolerance,
};
pub use plant::{DriveLoss, DriveLossReason, PhysicsPlant, PhysicsStats};
