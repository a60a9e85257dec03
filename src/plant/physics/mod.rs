//! The rapier2d physics plant (MODEL.md §5): the controller's wheel-speed commands drive a robot whose
//! wheels grip the sheet and the desk through Coulomb friction, so slip comes from forces.
//!
//! * `params`: [`PhysicsParams`] and its validation;
//! * `contact`: which surface each wheel's patch stands on (parry2d, paper frame);
//! * `drivetrain`: a wheel's gear motor, servo and threshold torque (the implicit step's spin terms,
//!   and the closed-form law the joint solver folds into its contact's rolling row);
//! * `oring`: the O-ring patch's spin lever, tangential (brush) and vertical (Hertz) stiffness;
//! * `loads`: the four normal loads from a rigid chassis on four O-rings;
//! * `implicit`: the default solver, one convex problem per step (inertia, the patches' limit
//!   surfaces, drivetrains) minimised by Newton's method;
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

pub use crate::plant::{DriveLoss, DriveLossReason};
pub use params::{
    DrivetrainParams, FrictionPair, LoadModel, LoadParams, ORingParams, PhysicsError,
    PhysicsParams, SolverKind, TangentialLaw, WheelTolerance,
};
pub use plant::{PhysicsPlant, PhysicsStats};
