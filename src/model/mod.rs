//! The controller's model of the Mobipulator: frames, no-slip kinematics (eq. 3–9), the constraint
//! region H (eq. 4), paths, and the controllability tests of §4.
//!
//! Not here: any control decision (`control`) or any physics (`plant`).

pub(crate) mod geometry;
pub(crate) mod kinematics;
pub(crate) mod lie;
pub(crate) mod path;
pub(crate) mod region;

pub(crate) use geometry::{rot, WheelRole, SHEET_SIDE_MIN_M, WHEEL_ROLES};
pub use geometry::{wrap_angle, Pose2, RobotGeometry, Sheet};
pub use kinematics::{Kinematics, Rates};
pub use path::Path;
pub(crate) use path::PathSegment;
pub use region::{Rect, Region, Segment, SwitchKind, WheelRects};
