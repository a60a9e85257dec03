//! The controller's model of the Mobipulator: frames, no-slip kinematics (eq. 3–9), the constraint
//! region H (eq. 4), paths, and the controllability tests of §4.
//!
//! Not here: any control decision (`control`) or any physics (`plant`).

pub mod geometry;
pub mod kinematics;
pub mod lie;
pub mod path;
pub mod region;

pub use geometry::{
    rot, wrap_angle, Pose2, RobotGeometry, Sheet, WheelRole, ROBOT_LENGTH_MAX_M,
    ROBOT_LENGTH_MIN_M, SHEET_SIDE_MAX_M, SHEET_SIDE_MIN_M, WHEEL_ROLES,
};
pub use kinematics::{Kinematics, Rates, N_B};
pub use path::{Path, PathSegment};
pub use region::{Bound, Region, Segment, SheetEdge, SwitchKind};
