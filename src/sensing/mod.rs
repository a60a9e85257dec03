//! Sensing: the overhead camera of §6 that tracks fiducials on the sheet and on the robot.
//!
//! Not here: what the controller does with a measurement (`control`), or the true state it samples
//! (`plant`). Noise is added to measurements only, never to the plant.

mod camera;

pub(crate) use camera::Frame;
pub use camera::{Camera, CameraError, CameraParams};
