//! mobipulator: the bilateral time-scaling controller of the Mobipulator, put through contact physics.
//!
//! Dependencies point one way (each module uses only those before it): `model` (kinematics, region,
//! paths) ← `control` (policies, time scaling, switching points) ← `plant` (ideal kinematic plant,
//! rapier2d physics plant) and `sensing` (camera) ← `sim` (open and closed loops, run metrics, the
//! trajectory row, `TrialSetup`) ← `scenario` (TOML input, validation, per-trial distributions) ←
//! `batch` (Monte Carlo runs, the typed trial table, summary, merge) ← `report`
//! (compare, the CI gate, the paper table) ← `plot` (figures) ← `calibrate` (fitting a base
//! scenario to the paper's figures) ← `cli`. `stats` (statistics), `files` (atomic
//! writes, CSV bytes) and `bounds` (parameter ranges) depend on nothing of the crate. `ARCHITECTURE.md` has the map.
//!
//! ```
//! use mobipulator::model::{Kinematics, Pose2, RobotGeometry};
//! use nalgebra::Vector3;
//!
//! // Eq. (6): the wheel speeds that move the sheet at 1 cm/s along x while α = Σω = 2 rad/s.
//! let k = Kinematics::new(RobotGeometry::default());
//! let shape = Pose2::new(-0.108, 0.0, 0.0); // robot straddling the sheet's −x edge
//! let omega = k.wheel_speeds(0.0, &shape, &Vector3::new(0.01, 0.0, 0.0), 2.0);
//! let rates = k.rates(0.0, &shape, &omega);
//! assert!((rates.paper - Vector3::new(0.01, 0.0, 0.0)).norm() < 1e-12);
//! assert!((omega.iter().sum::<f64>() - 2.0).abs() < 1e-9);
//! ```

#![deny(missing_docs)]

pub mod batch;
pub mod bounds;
pub mod calibrate;
pub mod cli;
pub mod control;
pub mod files;
pub mod model;
pub mod plant;
pub mod plot;
pub mod report;
pub mod scenario;
pub mod sensing;
pub mod sim;
pub mod stats;
pub(crate) mod view;
