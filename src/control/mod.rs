//! The controller of §5: α policies (eq. 15), the bilateral time scaling s(t), switching points and the
//! bracket motion of §5.3 (eqs. 16–18), and the camera-feedback law of §6.2.
//!
//! The controller sees only measurements (paper pose, robot pose relative to the paper) and its own
//! ideal model; it never reads a plant. Not here: any integration of the world (`plant`).

mod controller;
pub(crate) mod escape;
pub(crate) mod feasibility;
mod pivot;
mod predict;
mod replace;
mod sequence;
pub(crate) mod start;
mod tube;
mod validate;

pub(crate) use controller::{Command, Events, Measurement, Phase};
pub use controller::{
    Controller, ControllerParams, Event, GiveUpReport, Pattern, PivotTuning, PlanAhead,
    PlannerOutcome, SecondGrid, TubeReport,
};
pub use escape::{Failure, SwitchingPolicy};
pub use feasibility::{heading_after, Cause, Infeasibility, Oracle, StraightWindows};
pub use pivot::{CycleSurvey, PivotBounds, PivotModel, PivotMove, PivotReport};
pub use predict::{Coarse, Predictor, Rollout, ShapePolicy};
pub use replace::ReplaceReport;
pub use sequence::SearchReport;
pub(crate) use start::distinct;
pub use start::{Edge, StartCandidate, StartGrid, StartSearch};
pub use tube::tube_at;

use serde::{Deserialize, Serialize};

/// Where α servos the robot along LL' (§5.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub(crate) enum AlphaPolicy {
    /// The midpoint of the allowed motion: the paper's choice (eq. 15).
    #[default]
    Mid,
    /// The end where the robot is farthest from the paper.
    Max,
    /// The end where the robot is closest to the paper.
    Min,
}
