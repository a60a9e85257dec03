//! Figures of one run ([`RunMetrics`]), gathered step by step by a [`Tracker`]; a batch runner can
//! reduce them over trials.
//!
//! Two ways of measuring how far the sheet is from where it should be:
//! * against the path at the controller's s: the true sheet pose (centre, heading) minus x_P(s) —
//!   what the time scaling asked for at that moment;
//! * against the drawn path (Fig. 6): the distance from the true reference point (the sheet point the
//!   path moves; the hexagon is its trace) to the nearest point of the trace. Position only: near a
//!   vertex, where the sheet turns in place, "the heading at the nearest point" is not defined.
//!
//! Not here: running anything.

use crate::control::Phase;
use crate::model::{wrap_angle, Path, PathSegment, Pose2};
use crate::plant::DriveLoss;
use crate::plant::PlantState;

use super::{LoopKind, Outcome, PlantKind};

/// Slip and path travelled while the controller was in one kind of phase.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseSlip {
    /// Path travelled, Σ|Δs|·T: seconds of nominal path, both directions counted (s).
    pub path_s: f64,
    /// Simulated time spent in these phases (s).
    pub time_s: f64,
    /// Slip of all four wheels over that time (m).
    pub(crate) slip_m: f64,
}

impl PhaseSlip {
    /// Slip per second of nominal path (m/s); 0 when no path was travelled.
    pub fn slip_per_path_second(&self) -> f64 {
        if self.path_s > 0.0 {
            self.slip_m / self.path_s
        } else {
            0.0
        }
    }
}

/// Everything a run is judged by.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMetrics {
    /// The plant the run was on.
    pub plant: PlantKind,
    /// How the controller was connected to it.
    pub loop_kind: LoopKind,
    /// How the run ended.
    pub outcome: Outcome,
    /// The path was completed (never stuck, never timed out, the plant never failed).
    pub success: bool,
    /// Simulated duration (s).
    pub duration_s: f64,
    /// Largest |true sheet centre − x_P(s)| at the controller's s (m).
    pub max_position_deviation_m: f64,
    /// Largest |true heading − θ_P(s)| (rad).
    pub max_angle_deviation_rad: f64,
    /// Largest distance from the true reference point to the nearest point of the path's trace (m).
    pub max_path_distance_m: f64,
    /// |final true sheet centre − x_P(1)| (m).
    pub goal_position_error_m: f64,
    /// |final true heading − θ_P(1)| (rad).
    pub goal_angle_error_rad: f64,
    /// Open loop only: largest |true sheet centre − the ideal run's| at the same time (m).
    pub max_ideal_deviation_m: Option<f64>,
    /// |true sheet centre − x_P(s)| when the last escape from a switching point completed (m): at
    /// the first plant step whose controller phase is tracking (or done) after a bracket motion
    /// (§5.3) or an approach; `None` when no escape completed. In open loop the phase and s are
    /// the simulator's.
    pub escape_position_error_m: Option<f64>,
    /// Switching points the controller met.
    pub switching_points: u32,
    /// Bracket repetitions the controller ran, over all switching points.
    pub bracket_repetitions: u32,
    /// The first loss of dual-differential drive: time, wheel, reason.
    pub first_loss: Option<DriveLoss>,
    /// ∫ slip speed dt per wheel (m).
    pub slip_distance_m: [f64; 4],
    /// Slip and path while tracking (β = +1 policy).
    pub tracking: PhaseSlip,
    /// Slip and path during bracket motions (§5.3).
    pub bracket: PhaseSlip,
    /// Plant steps taken.
    pub steps: u64,
    /// Controller steps taken (in open loop: on the ideal model).
    pub controller_steps: u64,
}

impl RunMetrics {
    /// The path was completed and the sheet ended within `tolerance_m` and `tolerance_rad` of its
    /// goal x_P(1). Completion is part of it: on a closed path (the hexagon) the goal is the start,
    /// so a run stopped in its first second ends "at its goal" too.
    pub fn goal_reached(&self, tolerance_m: f64, tolerance_rad: f64) -> bool {
        self.success
            && self.goal_position_error_m <= tolerance_m
            && self.goal_angle_error_rad <= tolerance_rad
    }
}

/// Gathers the step-by-step figures of [`RunMetrics`].
#[derive(Debug, Clone)]
pub(crate) struct Tracker<'a> {
    path: &'a Path,
    pub(crate) max_position_deviation_m: f64,
    pub(crate) max_angle_deviation_rad: f64,
    pub(crate) max_path_distance_m: f64,
    pub(crate) max_ideal_deviation_m: Option<f64>,
    pub(crate) escape_position_error_m: Option<f64>,
    pub(crate) tracking: PhaseSlip,
    pub(crate) bracket: PhaseSlip,
    pub(crate) steps: u64,
    last_s: Option<f64>,
    last_phase: Option<Phase>,
    /// Time of the last observation (s).
    last_time: Option<f64>,
    last_slip: f64,
}

/// Deviation of a true sheet pose from x_P(s): (position (m), heading (rad)).
pub(crate) fn deviation_at_s(path: &Path, paper: &Pose2, s: f64) -> (f64, f64) {
    let target = path.paper_pose(s);
    (
        (paper.position() - target.position()).norm(),
        wrap_angle(paper.theta - target.theta).abs(),
    )
}

/// Distance (m) from the sheet's reference point to the nearest point of the path's trace (its
/// straight moves; in-place turns add no trace).
pub(crate) fn distance_to_path(path: &Path, paper: &Pose2) -> f64 {
    let q = path.reference_from_paper(paper).position();
    let mut best = f64::INFINITY;
    for seg in path.segments() {
        let d = match *seg {
            PathSegment::Line { from, to, .. } => {
                let d = to - from;
                let f = ((q - from).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
                (q - (from + d * f)).norm()
            }
            PathSegment::Turn { at, .. } => (q - at).norm(),
        };
        best = best.min(d);
    }
    best
}

impl<'a> Tracker<'a> {
    pub(crate) fn new(path: &'a Path) -> Self {
        Self {
            path,
            max_position_deviation_m: 0.0,
            max_angle_deviation_rad: 0.0,
            max_path_distance_m: 0.0,
            max_ideal_deviation_m: None,
            escape_position_error_m: None,
            tracking: PhaseSlip::default(),
            bracket: PhaseSlip::default(),
            steps: 0,
            last_s: None,
            last_phase: None,
            last_time: None,
            last_slip: 0.0,
        }
    }

    /// The path deviations are measured against.
    pub(crate) fn path(&self) -> &'a Path {
        self.path
    }

    /// After each plant step: the true state, the controller's s and phase over the step, and the
    /// plant's total slip distance so far (m, all wheels).
    pub(crate) fn observe(&mut self, st: &PlantState, s: f64, phase: Phase, slip_total_m: f64) {
        self.steps += 1;
        let (dp, da) = deviation_at_s(self.path, &st.paper, s);
        self.max_position_deviation_m = self.max_position_deviation_m.max(dp);
        self.max_angle_deviation_rad = self.max_angle_deviation_rad.max(da);
        let np = distance_to_path(self.path, &st.paper);
        self.max_path_distance_m = self.max_path_distance_m.max(np);
        let ds = self.last_s.map_or(0.0, |l| (s - l).abs()) * self.path.duration();
        let slip = slip_total_m - self.last_slip;
        let bucket = match phase {
            Phase::BracketBack | Phase::BracketForward => &mut self.bracket,
            _ => &mut self.tracking,
        };
        bucket.path_s += ds;
        bucket.slip_m += slip;
        bucket.time_s += self.last_time.map_or(0.0, |l| st.time - l);
        // The controller leaves a bracket motion or an approach for tracking exactly when it has
        // escaped the switching point (`Event::Escaped`); a give-up goes to `stuck` instead.
        let escaping = |p: Phase| {
            matches!(
                p,
                Phase::BracketBack | Phase::BracketForward | Phase::Approach
            )
        };
        if self.last_phase.is_some_and(escaping) && matches!(phase, Phase::Tracking | Phase::Done) {
            self.escape_position_error_m = Some(dp);
        }
        self.last_phase = Some(phase);
        self.last_time = Some(st.time);
        self.last_s = Some(s);
        self.last_slip = slip_total_m;
    }

    /// Open loop: the ideal run's sheet pose at the same time.
    pub(crate) fn observe_ideal(&mut self, st: &PlantState, ideal_paper: &Pose2) {
        let d = (st.paper.position() - ideal_paper.position()).norm();
        self.max_ideal_deviation_m = Some(self.max_ideal_deviation_m.unwrap_or(0.0).max(d));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn hexagon() -> Path {
        Path::hexagon(
            Pose2::new(0.0, 0.0, 0.0),
            0.56,
            60f64.to_radians(),
            0.0,
            Vector2::new(-0.108, 0.0),
            0.012,
            9f64.to_radians(),
        )
        .unwrap()
    }

    #[test]
    fn the_path_itself_deviates_by_nothing() {
        let p = hexagon();
        for k in 0..=500 {
            let s = k as f64 / 500.0;
            let paper = p.paper_pose(s);
            let (dp, da) = deviation_at_s(&p, &paper, s);
            // Rounding of poses built from sums of six 0.28 m sides: 1e-12.
            assert!(dp < 1e-12 && da < 1e-12, "s = {s}: {dp} {da}");
            assert!(distance_to_path(&p, &paper) < 1e-12, "s = {s}");
        }
    }

    #[test]
    fn the_escape_error_is_the_deviation_where_the_last_bracket_motion_hands_back_to_tracking() {
        let p = hexagon();
        let s = 0.5 * p.s_breaks()[1];
        let at = |t: f64, dy: f64| {
            let mut paper = p.paper_pose(s);
            paper.y += dy;
            PlantState {
                time: t,
                paper,
                robot: paper,
            }
        };
        let mut tr = Tracker::new(&p);
        tr.observe(&at(0.0, 0.001), s, Phase::Tracking, 0.0);
        // Tracking alone is no escape.
        assert_eq!(tr.escape_position_error_m, None);
        tr.observe(&at(0.1, 0.002), s, Phase::BracketBack, 0.0);
        tr.observe(&at(0.2, 0.003), s, Phase::BracketForward, 0.0);
        // Still in the bracket motion: nothing yet.
        assert_eq!(tr.escape_position_error_m, None);
        tr.observe(&at(0.3, 0.004), s, Phase::Tracking, 0.0);
        tr.observe(&at(0.4, 0.009), s, Phase::Tracking, 0.0);
        // The first tracking step after the motion, not a later one (1e-12: pose rounding).
        let e = tr.escape_position_error_m.unwrap();
        assert!((e - 0.004).abs() < 1e-12, "{e}");
        // A later switching point's escape (here from an approach) replaces it.
        tr.observe(&at(0.5, 0.005), s, Phase::Approach, 0.0);
        tr.observe(&at(0.6, 0.006), s, Phase::Done, 0.0);
        let e = tr.escape_position_error_m.unwrap();
        assert!((e - 0.006).abs() < 1e-12, "{e}");
        // A bracket motion given up (stuck) is no escape.
        let mut stuck = Tracker::new(&p);
        stuck.observe(&at(0.0, 0.002), s, Phase::BracketBack, 0.0);
        stuck.observe(&at(0.1, 0.002), s, Phase::Stuck, 0.0);
        assert_eq!(stuck.escape_position_error_m, None);
    }

    #[test]
    fn a_shifted_sheet_is_as_far_from_the_trace_as_it_was_moved() {
        let p = hexagon();
        // Half way along the first side (along +x), moved 1 cm to the left of the direction of travel.
        let mut paper = p.paper_pose(0.5 * p.s_breaks()[1]);
        paper.y += 0.01;
        assert!((distance_to_path(&p, &paper) - 0.01).abs() < 1e-12);
        let (dp, _) = deviation_at_s(&p, &paper, 0.5 * p.s_breaks()[1]);
        assert!((dp - 0.01).abs() < 1e-12);
    }
}
