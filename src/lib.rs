//! mobipulator: the bilateral time-scaling controller of the Mobipulator, put through contact physics.
//!
//! Data flows one way: `model` (kinematics, region, paths) ← `control` (policies, time scaling,
//! switching points) ← `plant` (ideal kinematic plant, rapier2d physics plant) and `sensing` (camera)
//! ← `sim` (open and closed loops, run metrics) ← `scenario` (TOML input) ← `report` (CSV) ← `cli`.

pub mod cli;
pub mod control;
pub mod model;
pub mod plant;
pub mod report;
pub mod scenario;
pub mod sensing;
pub mod sim;
