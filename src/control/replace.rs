//! Goal-directed re-placement of the robot on the sheet for the rest of the path: where the
//! repetitions and the clearance-ranked sequence search (`control::sequence`) give a switching point
//! up, a best-first search over the same (β, α) primitives towards shape poses known to clear it.
//!
//! The goals come from the start search's machinery (`StartSearch::goals_at`): at path parameters
//! s_b behind the pinch — the corners of the path and the middles of its turns, where the brackets
//! span all four shape dimensions — the candidate poses at every sheet edge from which tracking
//! alone, started at s_b, keeps LL' at least 2w long until well past the pinch. The search runs from
//! the current state (x_R, y_R, θ_R, s), each primitive's integration steps in H with the escapes'
//! room (the caller's `step`), and ranks a node by its distance to the nearest goal,
//! `|(Δ⊥, k·Δ∥)| + a·|Δθ_R| + v·T·|Δs|` (Δ⊥, Δ∥: the position's offset across and along the goal's g, k < 1 since tracking's α servo moves the robot along g by itself) (`GoalBounds`), plus a small cost per primitive; a node
//! near a goal (or the nearest so far) is tested by tracking from it, and the search ends at the
//! first whose tracking clears the pinch, or when its expansions are spent. What it got to is
//! reported either way ([`ReplaceReport`]: the nearest any node came to a goal, in metres and
//! degrees), so that a search that finds nothing says how far off the goals stayed.
//!
//! Not here: executing the sequence (the controller does, as it does the sequence search's) or any
//! check of H beyond what `step` reports.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashSet};

use super::sequence::{cell, Primitive};
use crate::model::{wrap_angle, Pose2};

/// One goal: a shape pose at a path parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Goal {
    /// Path parameter the pose is a goal at.
    pub(crate) s: f64,
    /// The shape pose x_R.
    pub(crate) pose: Pose2,
}

/// Bounds and weights of one search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GoalBounds {
    /// Nodes expanded (each tries every primitive) before the search gives up.
    pub(crate) max_expansions: usize,
    /// Sequences no longer than this many primitives.
    pub(crate) max_depth: usize,
    /// Metres of distance per radian of θ_R.
    pub(crate) angle_weight_m: f64,
    /// Weight of the distance along the goal's line g against the distance across it (0–1).
    pub(crate) along_g_weight: f64,
    /// Metres of distance per second of path between a node's s and a goal's.
    pub(crate) s_weight_m_per_s: f64,
    /// Metres added to a node's rank per primitive of its sequence (the A*-like cost so far).
    pub(crate) depth_cost_m: f64,
    /// A node this near a goal is tested by tracking (m).
    pub(crate) test_within_m: f64,
    /// Tracking tests run before the search stops testing all but the nearest nodes so far.
    pub(crate) max_tests: usize,
    /// Path duration T (s).
    pub(crate) path_duration_s: f64,
    /// States closer than this in s (and than 1 mm and 0.5° in x_R) are one (path parameter).
    pub(crate) s_resolution: f64,
}

/// What a re-placement search found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaceReport {
    /// Path parameter where the search started.
    pub s_start: f64,
    /// Path parameters goals were sought at, and the goals found there.
    pub goal_marks: Vec<(f64, usize)>,
    /// Whether a sequence from whose end tracking clears the pinch was found.
    pub found: bool,
    /// Primitives in the sequence found, or in the nearest node's when none was.
    pub depth: usize,
    /// Nodes expanded.
    pub expanded: usize,
    /// Distinct states reached that stayed in H.
    pub states: usize,
    /// Nodes tested by tracking.
    pub tests: usize,
    /// The start's distance to the nearest goal: position (m), θ_R (deg), s (path parameter).
    pub start_distance: (f64, f64, f64),
    /// The nearest any node came to a goal, the same way.
    pub best_distance: (f64, f64, f64),
    /// Path parameter of the goal the nearest node came to.
    pub best_goal_s: f64,
    /// The nearest any node came to a goal at the goal's own path parameter (within the states'
    /// resolution in s): position (m), θ_R (deg).
    pub best_at_goal_s: (f64, f64),
    /// Wall time the goals took and the search took (s).
    pub wall_s: (f64, f64),
}

#[derive(Debug, Clone)]
struct Node {
    rank: f64,
    id: usize,
    shape: Pose2,
    s: f64,
    seq: Vec<Primitive>,
}

impl PartialEq for Node {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    /// The lowest rank first out of the max-heap; among equal ranks the earliest made, so the order
    /// depends on the inputs alone.
    fn cmp(&self, o: &Self) -> Ordering {
        o.rank.total_cmp(&self.rank).then(o.id.cmp(&self.id))
    }
}

/// The nearest goal to (shape, s): its index, the weighted distance (m) and its parts (position
/// offset (m), θ_R offset (rad), s offset).
fn nearest(
    goals: &[Goal],
    shape: &Pose2,
    s: f64,
    b: &GoalBounds,
) -> Option<(usize, f64, (f64, f64, f64))> {
    goals
        .iter()
        .enumerate()
        .map(|(k, g)| {
            let dv = shape.position() - g.pose.position();
            let dp = dv.norm();
            // Along the goal's g, tracking's α servo moves the robot by itself.
            let (c, sn) = (g.pose.theta.cos(), g.pose.theta.sin());
            let along = dv.x * c + dv.y * sn;
            let across = -dv.x * sn + dv.y * c;
            let dth = wrap_angle(shape.theta - g.pose.theta).abs();
            let ds = (s - g.s).abs();
            let d = across.hypot(b.along_g_weight * along)
                + b.angle_weight_m * dth
                + b.s_weight_m_per_s * ds * b.path_duration_s;
            (k, d, (dp, dth, ds))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Books (shape, s) into `best_at_goal_s` when it is nearer a goal at the same s than any before.
fn at_goal_s(report: &mut ReplaceReport, goals: &[Goal], shape: &Pose2, s: f64, b: &GoalBounds) {
    let same: Vec<Goal> = goals
        .iter()
        .filter(|g| (g.s - s).abs() <= b.s_resolution)
        .copied()
        .collect();
    if let Some((_, _, (dp, dth, _))) = nearest(&same, shape, s, b) {
        let (bp, bth) = report.best_at_goal_s;
        if dp + b.angle_weight_m * dth < bp + b.angle_weight_m * bth.to_radians() {
            report.best_at_goal_s = (dp, dth.to_degrees());
        }
    }
}

/// Best-first search from `start` towards `goals`. `prims` gives the primitives tried from a node at
/// path parameter s; `step` runs one on the model and returns the state it ends in when every
/// integration step stayed in H with room; `is_goal` says whether tracking from a state clears the
/// pinch. Returns the sequence found (if any) and the report (its `goal_marks` and `wall_s` left for
/// the caller).
pub(crate) fn goal_search(
    start: (Pose2, f64),
    goals: &[Goal],
    prims: impl Fn(f64) -> Vec<Primitive>,
    bounds: GoalBounds,
    step: impl Fn(Pose2, f64, &Primitive) -> Option<(Pose2, f64)>,
    is_goal: impl Fn(Pose2, f64) -> bool,
) -> (Option<Vec<Primitive>>, ReplaceReport) {
    let deg = |(dp, dth, ds): (f64, f64, f64)| (dp, dth.to_degrees(), ds);
    let mut report = ReplaceReport {
        s_start: start.1,
        goal_marks: Vec::new(),
        found: false,
        depth: 0,
        expanded: 0,
        states: 0,
        tests: 0,
        start_distance: (f64::INFINITY, f64::INFINITY, f64::INFINITY),
        best_distance: (f64::INFINITY, f64::INFINITY, f64::INFINITY),
        best_goal_s: start.1,
        best_at_goal_s: (f64::INFINITY, f64::INFINITY),
        wall_s: (0.0, 0.0),
    };
    let Some((k0, d0, parts0)) = nearest(goals, &start.0, start.1, &bounds) else {
        return (None, report);
    };
    at_goal_s(&mut report, goals, &start.0, start.1, &bounds);
    report.start_distance = deg(parts0);
    report.best_distance = deg(parts0);
    report.best_goal_s = goals[k0].s;
    let mut best_d = d0;
    let mut seen = HashSet::new();
    seen.insert(cell(&start.0, start.1, bounds.s_resolution));
    let mut heap = BinaryHeap::new();
    let mut next_id = 0usize;
    heap.push(Node {
        rank: d0,
        id: next_id,
        shape: start.0,
        s: start.1,
        seq: Vec::new(),
    });
    while let Some(node) = heap.pop() {
        if report.expanded >= bounds.max_expansions {
            break;
        }
        if node.seq.len() >= bounds.max_depth {
            continue;
        }
        report.expanded += 1;
        for p in &prims(node.s) {
            let Some((shape, s)) = step(node.shape, node.s, p) else {
                continue;
            };
            if !seen.insert(cell(&shape, s, bounds.s_resolution)) {
                continue;
            }
            report.states += 1;
            let Some((k, d, parts)) = nearest(goals, &shape, s, &bounds) else {
                continue;
            };
            at_goal_s(&mut report, goals, &shape, s, &bounds);
            let mut seq = node.seq.clone();
            seq.push(*p);
            let improved = d < best_d;
            if improved {
                best_d = d;
                report.best_distance = deg(parts);
                report.best_goal_s = goals[k].s;
                report.depth = seq.len();
            }
            let near = d <= bounds.test_within_m;
            if (near && report.tests < bounds.max_tests) || improved {
                report.tests += 1;
                if is_goal(shape, s) {
                    report.found = true;
                    report.depth = seq.len();
                    return (Some(seq), report);
                }
            }
            next_id += 1;
            heap.push(Node {
                rank: d + bounds.depth_cost_m * seq.len() as f64,
                id: next_id,
                shape,
                s,
                seq,
            });
        }
    }
    (None, report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::AlphaPolicy;

    /// A toy plane: β moves x by β·duration·1 cm, α's target moves y (L_max −1 cm, L_min +1 cm per
    /// primitive), nothing turns θ. The goal at (5 cm, −3 cm) is tested by position.
    fn toy(
        goal: Pose2,
        wall: f64,
        max_expansions: usize,
    ) -> (Option<Vec<Primitive>>, ReplaceReport) {
        let prims = |_: f64| super::super::sequence::primitives(1.0);
        let step = |x: Pose2, s: f64, p: &Primitive| {
            let dy = match p.target {
                AlphaPolicy::Max => -0.01,
                AlphaPolicy::Min => 0.01,
                AlphaPolicy::Mid => 0.0,
            };
            let n = Pose2::new(x.x + 0.01 * p.beta * p.duration, x.y + dy, x.theta);
            // H: x below `wall`.
            (n.x < wall).then_some((n, s))
        };
        let is_goal =
            move |x: Pose2, _: f64| (x.position() - goal.position()).norm() < 1e-9 && x.x < wall;
        goal_search(
            (Pose2::new(0.0, 0.0, 0.0), 0.0),
            &[Goal { s: 0.0, pose: goal }],
            prims,
            GoalBounds {
                max_expansions,
                max_depth: 40,
                angle_weight_m: 0.03,
                along_g_weight: 1.0,
                s_weight_m_per_s: 0.0,
                depth_cost_m: 1e-4,
                test_within_m: 1e-3,
                max_tests: 100,
                path_duration_s: 1.0,
                s_resolution: 0.01,
            },
            step,
            is_goal,
        )
    }

    #[test]
    fn a_reachable_goal_is_reached_by_the_shortest_moves() {
        let (seq, report) = toy(Pose2::new(0.05, -0.03, 0.0), 1.0, 200);
        let seq = seq.expect("the goal is five moves along x and three along y away");
        assert!(report.found);
        // Diagonal moves cover both at once: five primitives, three of them to L_max.
        assert_eq!(seq.len(), 5, "{seq:?}");
        assert!(report.expanded < 50, "{report:?}");
    }

    #[test]
    fn a_goal_behind_a_wall_is_reported_with_the_nearest_approach() {
        // H ends at x = 2.5 cm: the nearest reachable point is at x = 2 cm, 3 cm short of the goal.
        let (seq, report) = toy(Pose2::new(0.05, -0.03, 0.0), 0.025, 300);
        assert!(seq.is_none());
        assert!(!report.found);
        assert!(
            (report.best_distance.0 - 0.03).abs() < 1e-9,
            "{:?}",
            report.best_distance
        );
        assert!((report.start_distance.0 - 0.05f64.hypot(0.03)).abs() < 1e-9);
        assert!(report.expanded <= 300 && report.states > 0);
    }
}
