//! Start poses found for the user: where on the sheet the robot should stand so that tracking keeps the
//! most clearance over the whole path (`[start] auto = true`, `mobipulator search-start`).
//!
//! Candidates straddle each of the four sheet edges, heading into the sheet (θ_R = 0 at the −x edge,
//! π at +x, π/2 at −y, −π/2 at +y) turned by up to `theta_range_deg`, at offsets along the edge; each is
//! centred on L_mid of its line along g. The ideal model is rolled out from each over the whole path with
//! β = +1 and the tracking α policy. A candidate *completes* when it reaches s = 1 inside H with LL' never
//! shorter than the switching threshold; completing candidates rank by the least wheel clearance met
//! (most first), the others by how far along the path they get before their first switching point. A
//! coarse grid is searched first, then a finer one around the best few.
//!
//! When no candidate completes, `[start] auto` (in `scenario`) runs the full controller on the ideal
//! model from the best few [`distinct`] candidates and takes the first whose run completes, escapes
//! included: which edge the robot starts at decides which straight moves meet R (θ_R's drift there
//! is fixed by its value at the move's start), and tracking alone cannot see what the escapes make of
//! it.
//!
//! Not here: the escape from switching points that a non-completing start will meet (`escape`).

use std::collections::HashMap;

use nalgebra::Vector2;
use rayon::prelude::*;
use serde::Serialize;
use thiserror::Error;

use super::predict::ClearSteps;
use super::{ControllerParams, Predictor};
use crate::model::{Kinematics, Path, Pose2, Region};

/// The grid of start poses tried.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartGrid {
    /// Offsets tried along each edge, spread evenly over the part the robot fits on (≥ 1).
    pub(crate) offsets_per_edge: usize,
    /// Headings tried on each side of straight into the sheet (deg).
    pub(crate) theta_range_deg: f64,
    /// Step of the heading (deg).
    pub(crate) theta_step_deg: f64,
    /// How many of the best coarse candidates are refined on a grid twice as fine around them.
    pub(crate) refine: usize,
}

impl Default for StartGrid {
    fn default() -> Self {
        Self {
            offsets_per_edge: 7,
            theta_range_deg: 40.0,
            theta_step_deg: 10.0,
            refine: 3,
        }
    }
}

/// A sheet edge the robot straddles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Edge {
    /// The sheet's side at −x (paper frame).
    MinusX,
    /// The sheet's side at +x.
    PlusX,
    /// The sheet's side at −y.
    MinusY,
    /// The sheet's side at +y.
    PlusY,
}

impl Edge {
    pub(crate) const ALL: [Edge; 4] = [Edge::MinusX, Edge::PlusX, Edge::MinusY, Edge::PlusY];

    /// The edge's name in the outputs: `-x`, `+x`, `-y` or `+y`.
    pub fn label(&self) -> &'static str {
        match self {
            Edge::MinusX => "-x",
            Edge::PlusX => "+x",
            Edge::MinusY => "-y",
            Edge::PlusY => "+y",
        }
    }

    /// Heading into the sheet (rad).
    fn heading(&self) -> f64 {
        use std::f64::consts::{FRAC_PI_2, PI};
        match self {
            Edge::MinusX => 0.0,
            Edge::PlusX => PI,
            Edge::MinusY => FRAC_PI_2,
            Edge::PlusY => -FRAC_PI_2,
        }
    }

    /// The point of the edge at `offset` along it (paper frame), and the edge's half-length.
    fn point(&self, half: Vector2<f64>, offset: f64) -> Vector2<f64> {
        match self {
            Edge::MinusX => Vector2::new(-half.x, offset),
            Edge::PlusX => Vector2::new(half.x, offset),
            Edge::MinusY => Vector2::new(offset, -half.y),
            Edge::PlusY => Vector2::new(offset, half.y),
        }
    }

    fn half_length(&self, half: Vector2<f64>) -> f64 {
        match self {
            Edge::MinusX | Edge::PlusX => half.y,
            Edge::MinusY | Edge::PlusY => half.x,
        }
    }
}

/// One candidate start and what tracking met from it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StartCandidate {
    /// The sheet edge the robot straddles at this start.
    pub edge: Edge,
    /// Offset along the edge (m).
    pub(crate) offset: f64,
    /// The start pose x_R (paper frame).
    pub start: Pose2,
    /// Tracking alone reaches s = 1 with LL' never below the switching threshold.
    pub completes: bool,
    /// Path parameter where tracking first meets a switching point (1 when it completes).
    pub s_reached: f64,
    /// Shortest LL' met up to there (m).
    pub(crate) min_length: f64,
    /// Least wheel clearance met up to there (m); finite.
    pub min_clearance: f64,
}

impl StartCandidate {
    /// Best first: completing, then the most clearance; else the furthest along the path.
    fn better_than(&self, o: &StartCandidate) -> std::cmp::Ordering {
        o.completes.cmp(&self.completes).then(if self.completes {
            o.min_clearance.total_cmp(&self.min_clearance)
        } else {
            o.s_reached
                .total_cmp(&self.s_reached)
                .then(o.min_clearance.total_cmp(&self.min_clearance))
        })
    }
}

/// No start pose begins the path.
#[derive(Debug, Clone, PartialEq, Error)]
pub(crate) enum StartError {
    #[error(
        "no start pose at any sheet edge begins this path: from the best of {tried} starts (edge {edge}, \
         θ_R = {theta_deg:.0}°) tracking meets a switching point at s = {s:.4}, on the way to waypoint \
         {waypoint}, before the path has gone far enough to back up from it (H closes there)"
    )]
    Infeasible {
        tried: usize,
        edge: &'static str,
        theta_deg: f64,
        s: f64,
        /// Index of the waypoint the path runs towards there (0 is the first waypoint).
        waypoint: usize,
    },
    #[error("no candidate start lies in H at any sheet edge")]
    NoCandidate,
}

/// The start searcher for one robot, sheet and path.
pub struct StartSearch<'a> {
    /// The ideal no-slip model tracking is rolled out with.
    pub kinematics: &'a Kinematics,
    /// The region H of the robot and sheet.
    pub region: &'a Region,
    /// The path the sheet follows.
    pub path: &'a Path,
    /// The controller whose tracking (and switching threshold) each start is judged by.
    pub params: &'a ControllerParams,
}

impl StartSearch<'_> {
    /// The start on the line along g through the edge point at heading θ: the midpoint of its piece of H.
    fn centred(&self, edge: Edge, offset: f64, theta: f64) -> Option<Pose2> {
        let p = edge.point(self.region.sheet.half_extents(), offset);
        let probe = Pose2::new(p.x, p.y, theta);
        let piece = self
            .region
            .line_pieces(&probe)
            .into_iter()
            .min_by(|a, b| a.t_mid().abs().total_cmp(&b.t_mid().abs()))?;
        let t = piece.t_mid();
        let start = Pose2::new(p.x + t * theta.cos(), p.y + t * theta.sin(), theta);
        self.region.segment(&start).map(|_| start)
    }

    /// Tracking from one candidate over the whole path.
    fn evaluate(&self, edge: Edge, offset: f64, theta: f64) -> Option<StartCandidate> {
        let start = self.centred(edge, offset, theta)?;
        let pred = Predictor {
            kinematics: self.kinematics,
            region: self.region,
            path: self.path,
        };
        let c = self.params;
        let run = pred.clear_run(
            start,
            0.0,
            &c.tracking_policy(),
            1.05 * self.path.duration(),
            c.lookahead_step_s,
            c.switch_length_m,
        );
        let completes = run.clear && run.s_reached >= 1.0;
        // The least clearance up to where tracking got.
        let upto = (run.s_reached * self.path.duration()).max(c.lookahead_step_s);
        let r = pred.rollout(
            start,
            0.0,
            1.0,
            &c.tracking_policy(),
            upto,
            c.lookahead_step_s,
        );
        Some(StartCandidate {
            edge,
            offset,
            start,
            completes,
            s_reached: if completes { 1.0 } else { run.s_reached },
            min_length: run.min_length,
            min_clearance: r.min_clearance.max(-1.0),
        })
    }

    /// The coarse grid's (edge, offset along it, θ_R) cells, edge by edge, offset by offset.
    fn cells(&self, grid: &StartGrid) -> Vec<(Edge, f64, f64)> {
        let half = self.region.sheet.half_extents();
        let reach = self.region.geometry.b + self.region.geometry.patch_half_width;
        let nt = (grid.theta_range_deg / grid.theta_step_deg.max(1e-6)).round() as i64;
        let n = grid.offsets_per_edge.max(1);
        let mut cells = Vec::new();
        for edge in Edge::ALL {
            let span = edge_span(half, reach, edge);
            for i in 0..n {
                let offset = if n == 1 {
                    0.0
                } else {
                    -span + 2.0 * span * i as f64 / (n - 1) as f64
                };
                for j in -nt..=nt {
                    let theta = edge.heading() + (j as f64 * grid.theta_step_deg).to_radians();
                    cells.push((edge, offset, theta));
                }
            }
        }
        cells
    }

    /// Every candidate of the grid (and the refinement), best first.
    pub fn candidates(&self, grid: &StartGrid) -> Vec<StartCandidate> {
        let mut out: Vec<StartCandidate> = self
            .cells(grid)
            .par_iter()
            .filter_map(|&(e, o, t)| self.evaluate(e, o, t))
            .collect();
        out.sort_by(|a, b| a.better_than(b));
        // Refine around the best: half steps in offset and heading.
        for level in [0.5, 0.25] {
            out = self.refine(out, grid, level);
        }
        out
    }

    /// Adds candidates around the best `grid.refine`, at `level` times the grid's steps.
    fn refine(
        &self,
        mut out: Vec<StartCandidate>,
        grid: &StartGrid,
        level: f64,
    ) -> Vec<StartCandidate> {
        let half = self.region.sheet.half_extents();
        let reach = self.region.geometry.b + self.region.geometry.patch_half_width;
        let n = grid.offsets_per_edge.max(1);
        let d_th = level * grid.theta_step_deg.to_radians();
        let mut fine = Vec::new();
        for c in out.iter().take(grid.refine) {
            let span = edge_span(half, reach, c.edge);
            let d_off = if n > 1 {
                2.0 * span / (n - 1) as f64
            } else {
                0.0
            };
            for di in [-level, 0.0, level] {
                for dj in [-1.0, 0.0, 1.0] {
                    if di == 0.0 && dj == 0.0 {
                        continue;
                    }
                    let o = (c.offset + di * d_off).clamp(-span, span);
                    fine.push((c.edge, o, c.start.theta + dj * d_th));
                }
            }
        }
        let more: Vec<StartCandidate> = fine
            .par_iter()
            .filter_map(|&(e, o, t)| self.evaluate(e, o, t))
            .collect();
        out.extend(more);
        out.sort_by(|a, b| a.better_than(b));
        // Refining neighbouring candidates tries some poses twice; equal poses score alike and sort
        // together.
        out.dedup_by(|a, b| a.start == b.start);
        out
    }

    /// The best of the ranked candidates `all` ([`StartSearch::candidates`]), or why the path cannot be
    /// begun: when even the best candidate meets a switching point before the path has gone a quarter
    /// of δt (too early to back up from), the path is refused, naming the waypoint it runs towards
    /// there.
    pub(crate) fn best_of(&self, all: &[StartCandidate]) -> Result<StartCandidate, StartError> {
        let best = *all.first().ok_or(StartError::NoCandidate)?;
        let min_s = 0.25 * self.params.bracket_dt_s / self.path.duration();
        if !best.completes && best.s_reached < min_s {
            return Err(StartError::Infeasible {
                tried: all.len(),
                edge: best.edge.label(),
                theta_deg: best.start.theta.to_degrees(),
                s: best.s_reached,
                waypoint: self.path.waypoint_ahead(best.s_reached),
            });
        }
        Ok(best)
    }
}

impl StartSearch<'_> {
    /// Goal poses of a re-placement (`control::replace`) and of the pivot planner: the shape poses
    /// at every sheet edge — each offset of the grid, headings `grid.theta_range_deg` either side
    /// of straight into the sheet — from which tracking alone, started at path parameter `s_b`,
    /// keeps LL' at least `threshold` (m) long for `duration` (s) or to the end of the path. The
    /// same candidates as the start search, centred on L_mid of their line along g, judged from
    /// `s_b` instead of 0; in grid order.
    ///
    /// Each candidate's run takes steps of the look-ahead's `lookahead_step_s` and is checked at
    /// each, for the ⌈duration / step⌉ steps that reach `duration` ([`ClearSteps`]; the start
    /// search's runs take the steps that end at their duration). `runs` keeps every run made, by
    /// `s_b`, pose and threshold, and the grids' poses: a later call from the same pose and `s_b`
    /// goes on from where its run stopped, or answers from it, whatever its duration. The same
    /// calls in the same order give the same goals with `runs` kept or new.
    pub(crate) fn goals_at(
        &self,
        s_b: f64,
        duration: f64,
        threshold: f64,
        grid: &StartGrid,
        runs: &mut GoalRuns,
    ) -> Vec<Pose2> {
        let pred = Predictor {
            kinematics: self.kinematics,
            region: self.region,
            path: self.path,
        };
        let c = self.params;
        let tracking = c.tracking_policy();
        let h = c.lookahead_step_s;
        let n = (duration / h).ceil().max(1.0) as usize;
        let GoalRuns { grids, runs } = runs;
        let key = (
            grid.offsets_per_edge,
            grid.theta_range_deg.to_bits(),
            grid.theta_step_deg.to_bits(),
        );
        let poses = grids.entry(key).or_insert_with(|| {
            self.cells(grid)
                .into_iter()
                .filter_map(|(edge, offset, theta)| self.centred(edge, offset, theta))
                .collect()
        });
        poses
            .iter()
            .filter(|pose| {
                let key = [
                    s_b.to_bits(),
                    pose.x.to_bits(),
                    pose.y.to_bits(),
                    pose.theta.to_bits(),
                    threshold.to_bits(),
                ];
                runs.entry(key)
                    .or_insert_with(|| {
                        ClearSteps::new(
                            **pose,
                            s_b,
                            tracking,
                            h,
                            h / self.path.duration(),
                            threshold,
                        )
                    })
                    .clear_through(&pred, n)
            })
            .copied()
            .collect()
    }
}

/// The tracking runs [`StartSearch::goals_at`] made, for one robot, sheet, path and controller:
/// each grid's centred poses, by offsets per edge, heading range and step (their bits), and each
/// pose's run, by path parameter, pose and threshold (their bits).
#[derive(Debug, Default)]
pub(crate) struct GoalRuns {
    grids: HashMap<(usize, u64, u64), Vec<Pose2>>,
    runs: HashMap<[u64; 5], ClearSteps>,
}

/// Up to `count` of the ranked candidates `all`, best first, skipping any within
/// [`DISTINCT_START_M`] and [`DISTINCT_START_DEG`] of one already taken (the refined grid puts the
/// best few's neighbours next to them, and those behave alike).
pub(crate) fn distinct(all: &[StartCandidate], count: usize) -> Vec<StartCandidate> {
    let mut out: Vec<StartCandidate> = Vec::new();
    for c in all {
        if out.len() >= count {
            break;
        }
        let near = out.iter().any(|o| {
            (o.start.position() - c.start.position()).norm() < DISTINCT_START_M
                && crate::model::wrap_angle(o.start.theta - c.start.theta).abs()
                    < DISTINCT_START_DEG.to_radians()
        });
        if !near {
            out.push(*c);
        }
    }
    out
}

/// Two starts closer than this (m) and [`DISTINCT_START_DEG`] count as one for [`distinct`]: a
/// third of the robot's 7 cm width.
pub(crate) const DISTINCT_START_M: f64 = 0.02;

/// Heading difference (deg) below which two near starts count as one for [`distinct`].
pub(crate) const DISTINCT_START_DEG: f64 = 15.0;

fn edge_span(half: Vector2<f64>, reach: f64, edge: Edge) -> f64 {
    (edge.half_length(half) - reach).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// The goal poses at s = 0 over the whole path are the start search's completing candidates of
    /// the coarse grid: the same poses, judged by the same tracking against the same threshold
    /// (the goals' runs at the look-ahead's step, the start search's at the step that ends at its
    /// duration: on this path no candidate is within their difference of the threshold).
    #[test]
    fn goals_at_the_path_start_are_the_completing_starts() {
        let sc = Scenario::builtin_default();
        let (k, r) = (sc.kinematics(), sc.region());
        let search = StartSearch {
            kinematics: &k,
            region: &r,
            path: &sc.path,
            params: &sc.file.controller,
        };
        let grid = StartGrid {
            refine: 0,
            ..StartGrid::default()
        };
        let c = &sc.file.controller;
        let mut runs = GoalRuns::default();
        let goals = search.goals_at(
            0.0,
            1.05 * sc.path.duration(),
            c.switch_length_m,
            &grid,
            &mut runs,
        );
        // The coarse grid's candidates, without the refinement around the best.
        let coarse: Vec<Pose2> = search
            .cells(&grid)
            .into_iter()
            .filter_map(|(e, o, t)| search.evaluate(e, o, t))
            .filter(|cand| cand.completes)
            .map(|cand| cand.start)
            .collect();
        assert!(!goals.is_empty(), "the hexagon has switching-free starts");
        assert_eq!(goals, coarse);
    }

    /// Goals asked of runs kept from the calls before are the goals of runs made anew: from path
    /// parameters asked again, for tracking runs longer and shorter than before, on two grids.
    #[test]
    fn goals_from_kept_runs_are_the_goals_of_new_runs() {
        let sc = Scenario::builtin_default();
        let (k, r) = (sc.kinematics(), sc.region());
        let search = StartSearch {
            kinematics: &k,
            region: &r,
            path: &sc.path,
            params: &sc.file.controller,
        };
        let coarse = StartGrid {
            offsets_per_edge: 5,
            theta_range_deg: 90.0,
            theta_step_deg: 15.0,
            refine: 0,
        };
        let fine = StartGrid {
            offsets_per_edge: 9,
            theta_step_deg: 7.5,
            ..coarse
        };
        let threshold = 2.0 * sc.file.controller.escape_clearance_m;
        let mut kept = GoalRuns::default();
        let (mut counts, mut changed, mut strict_fewer) = (Vec::new(), 0, 0);
        for (s_b, duration, grid) in [
            (0.25, 6.0, &coarse),
            (0.25, 30.0, &coarse),
            (0.25, 2.0, &fine),
            (0.6, 12.0, &fine),
            (0.25, 60.0, &fine),
            (0.6, 3.0, &coarse),
            (0.25, 6.0, &coarse),
        ] {
            let got = search.goals_at(s_b, duration, threshold, grid, &mut kept);
            let want = search.goals_at(s_b, duration, threshold, grid, &mut GoalRuns::default());
            assert_eq!(got, want, "from s = {s_b} for {duration} s");
            // Against a threshold twice as long, from the same poses: runs of their own.
            let strict = search.goals_at(s_b, duration, 2.0 * threshold, grid, &mut kept);
            let fresh = search.goals_at(
                s_b,
                duration,
                2.0 * threshold,
                grid,
                &mut GoalRuns::default(),
            );
            assert_eq!(
                strict, fresh,
                "from s = {s_b} for {duration} s, 2× the threshold"
            );
            strict_fewer += usize::from(strict.len() < got.len());
            changed += usize::from(counts.last().is_some_and(|&c| c != got.len()));
            counts.push(got.len());
        }
        // The durations asked decide which poses are goals.
        assert!(changed >= 3 && counts.iter().any(|&c| c > 0), "{counts:?}");
        assert!(strict_fewer > 0, "the longer threshold keeps fewer goals");
    }
}
