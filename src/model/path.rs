//! Paths x_P(s), s ∈ [0, 1], of the sheet (§3, §6): straight moves and in-place rotations of a reference
//! point fixed on the sheet, and the hexagon of §6.
//!
//! The path prescribes the pose of the reference point `r_ref` (paper frame). An in-place rotation turns
//! the sheet about that point, so the choice decides which paths are switching-free. The sheet's own pose
//! (centre and heading) follows as `θ_P = θ_ref`, `p_P = p_ref − R(θ_P)·r_ref`.
//!
//! Time scaling: s advances at `ṡ = β / T`, where `T` is the path's nominal duration from the nominal
//! linear and angular speeds, and s is spread over the segments in proportion to their durations, so β = 1
//! drives every segment at its nominal speed.

use nalgebra::{Vector2, Vector3};
use thiserror::Error;

use super::geometry::{rot, Heading, Pose2};

/// One piece of a path of the reference point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum PathSegment {
    /// Straight move at constant heading `theta` (rad) from `from` to `to` (m).
    Line {
        from: Vector2<f64>,
        to: Vector2<f64>,
        theta: f64,
    },
    /// In-place rotation about `at` (m) from heading `from` to `to` (rad).
    Turn {
        at: Vector2<f64>,
        from: f64,
        to: f64,
    },
}

#[derive(Debug, Error, PartialEq)]
pub(crate) enum PathError {
    #[error("a path needs at least two waypoints, got {0}")]
    TooFewWaypoints(usize),
    #[error("waypoints {index} and {next} are the same pose: the path does not move between them")]
    Degenerate { index: usize, next: usize },
    #[error("nominal speeds must be positive: linear {linear} m/s, angular {angular} rad/s")]
    Speeds { linear: f64, angular: f64 },
    #[error("waypoint {index} is not finite: {pose:?}")]
    NotFinite { index: usize, pose: Pose2 },
}

/// A path of the sheet: reference-pose segments with their share of s.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    segments: Vec<PathSegment>,
    /// `s` at the start of each segment, plus 1.0 at the end.
    s_breaks: Vec<f64>,
    /// Nominal duration T (s) at β = 1.
    duration: f64,
    /// The sheet's reference point in the paper frame (m).
    reference_point: Vector2<f64>,
    /// For each segment, the index of the waypoint it runs towards.
    segment_waypoint: Vec<usize>,
    /// For each straight segment, its constant heading with its sine and cosine (the look-ahead
    /// asks for the sheet's frame at every step); `None` for a turn.
    line_headings: Vec<Option<Heading>>,
}

impl Path {
    /// Builds a path through reference-point waypoints. Between two waypoints the point moves straight
    /// and then the sheet turns in place, each part only when it is not zero.
    pub(crate) fn from_waypoints(
        waypoints: &[Pose2],
        reference_point: Vector2<f64>,
        linear_speed: f64,
        angular_speed: f64,
    ) -> Result<Self, PathError> {
        if waypoints.len() < 2 {
            return Err(PathError::TooFewWaypoints(waypoints.len()));
        }
        if !(linear_speed > 0.0 && angular_speed > 0.0) {
            return Err(PathError::Speeds {
                linear: linear_speed,
                angular: angular_speed,
            });
        }
        let mut segments = Vec::new();
        let mut durations = Vec::new();
        let mut segment_waypoint = Vec::new();
        for (i, w) in waypoints.windows(2).enumerate() {
            let (a, b) = (w[0], w[1]);
            if !a.is_finite() || !b.is_finite() {
                let (index, pose) = if a.is_finite() { (i + 1, b) } else { (i, a) };
                return Err(PathError::NotFinite { index, pose });
            }
            let d = (b.position() - a.position()).norm();
            let dt = b.theta - a.theta;
            if d == 0.0 && dt == 0.0 {
                return Err(PathError::Degenerate {
                    index: i,
                    next: i + 1,
                });
            }
            if d > 0.0 {
                segments.push(PathSegment::Line {
                    from: a.position(),
                    to: b.position(),
                    theta: a.theta,
                });
                durations.push(d / linear_speed);
                segment_waypoint.push(i + 1);
            }
            if dt != 0.0 {
                segments.push(PathSegment::Turn {
                    at: b.position(),
                    from: a.theta,
                    to: b.theta,
                });
                durations.push(dt.abs() / angular_speed);
                segment_waypoint.push(i + 1);
            }
        }
        let duration: f64 = durations.iter().sum();
        let mut s_breaks = Vec::with_capacity(segments.len() + 1);
        let mut acc = 0.0;
        for d in &durations {
            s_breaks.push(acc / duration);
            acc += d;
        }
        s_breaks.push(1.0);
        let line_headings = segments
            .iter()
            .map(|seg| match seg {
                PathSegment::Line { theta, .. } => Some(Heading::new(*theta)),
                PathSegment::Turn { .. } => None,
            })
            .collect();
        Ok(Self {
            segments,
            s_breaks,
            duration,
            reference_point,
            segment_waypoint,
            line_headings,
        })
    }

    /// The index of the waypoint the path runs towards at s (1 on the way from the first to the
    /// second waypoint).
    pub(crate) fn waypoint_ahead(&self, s: f64) -> usize {
        self.segment_waypoint[self.locate(s).0]
    }

    /// The hexagon of §6: six straight sides, the sheet turned by `turn` (rad) at each vertex, the
    /// direction of travel turning with it. `width` is the vertex-to-vertex width (m), so each side is
    /// `width / 2`. Starts and ends at `start` (reference-point pose); the travel direction starts at
    /// `start.theta + travel_offset`.
    pub(crate) fn hexagon(
        start: Pose2,
        width: f64,
        turn: f64,
        travel_offset: f64,
        reference_point: Vector2<f64>,
        linear_speed: f64,
        angular_speed: f64,
    ) -> Result<Self, PathError> {
        let side = 0.5 * width;
        let mut waypoints = vec![start];
        let mut p = start.position();
        for k in 0..6 {
            let heading = start.theta + k as f64 * turn;
            let dir = heading + travel_offset;
            p += side * Vector2::new(dir.cos(), dir.sin());
            waypoints.push(Pose2::new(p.x, p.y, heading + turn));
        }
        Self::from_waypoints(&waypoints, reference_point, linear_speed, angular_speed)
    }

    /// The index of the waypoint segment `i` runs towards (1 on the way from the first to the
    /// second waypoint).
    pub(crate) fn segment_waypoint(&self, i: usize) -> usize {
        self.segment_waypoint[i]
    }

    pub(crate) fn segments(&self) -> &[PathSegment] {
        &self.segments
    }

    /// Nominal duration T (s): the time the path takes at β = 1.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// `s` where each segment starts (and 1.0 at the end).
    pub(crate) fn s_breaks(&self) -> &[f64] {
        &self.s_breaks
    }

    /// Index of the segment that holds s (clamped to [0, 1]) and the local fraction in it.
    pub(crate) fn locate(&self, s: f64) -> (usize, f64) {
        let i = self.segment_index(s);
        let s = s.clamp(0.0, 1.0);
        let (s0, s1) = (self.s_breaks[i], self.s_breaks[i + 1]);
        (i, (s - s0) / (s1 - s0))
    }

    /// The index of [`Self::locate`]: the first segment whose end lies beyond s (clamped to
    /// [0, 1]), the last one if none does.
    fn segment_index(&self, s: f64) -> usize {
        let s = s.clamp(0.0, 1.0);
        let n = self.segments.len();
        match self.s_breaks[1..n].iter().position(|&b| s < b) {
            Some(i) => i,
            None => n - 1,
        }
    }

    /// [`Self::segment_index`] of s, tried first at segment `hint` (the look-ahead moves through
    /// the segments in order): the same index whatever the hint.
    pub(crate) fn segment_index_near(&self, s: f64, hint: usize) -> usize {
        let n = self.segments.len();
        if hint < n {
            let s = s.clamp(0.0, 1.0);
            // Segment i holds s exactly when no earlier segment's end lies beyond s (s ≥ its start)
            // and its own end does (or it is the last).
            let after_start = hint == 0 || s >= self.s_breaks[hint];
            let before_end = hint == n - 1 || s < self.s_breaks[hint + 1];
            if after_start && before_end {
                return hint;
            }
        }
        self.segment_index(s)
    }

    /// The reference point's pose at s, and its derivative d/ds.
    pub(crate) fn reference_pose(&self, s: f64) -> (Pose2, Vector3<f64>) {
        let (i, _) = self.locate(s);
        self.reference_pose_on(i, s)
    }

    /// As `reference_pose`, on segment `i` (extended past its ends): at a corner, the side of the
    /// corner a motion is on decides the tangent.
    pub(crate) fn reference_pose_on(&self, i: usize, s: f64) -> (Pose2, Vector3<f64>) {
        let i = i.min(self.segments.len() - 1);
        let ds = self.s_breaks[i + 1] - self.s_breaks[i];
        let f = (s - self.s_breaks[i]) / ds;
        match self.segments[i] {
            PathSegment::Line { from, to, theta } => {
                let p = from + (to - from) * f;
                let d = (to - from) / ds;
                (Pose2::new(p.x, p.y, theta), Vector3::new(d.x, d.y, 0.0))
            }
            PathSegment::Turn { at, from, to } => (
                Pose2::new(at.x, at.y, from + (to - from) * f),
                Vector3::new(0.0, 0.0, (to - from) / ds),
            ),
        }
    }

    /// The sheet's pose x_P(s) (centre and heading, world frame).
    pub fn paper_pose(&self, s: f64) -> Pose2 {
        let (r, _) = self.reference_pose(s);
        self.paper_from_reference(&r)
    }

    /// `x_P(s)` and `x'_P(s) = dx_P/ds`.
    pub(crate) fn paper_pose_and_tangent(&self, s: f64) -> (Pose2, Vector3<f64>) {
        let (i, _) = self.locate(s);
        self.paper_pose_and_tangent_on(i, s)
    }

    /// `x_P(s)` and `x'_P(s)` on segment `i`.
    pub(crate) fn paper_pose_and_tangent_on(&self, i: usize, s: f64) -> (Pose2, Vector3<f64>) {
        let (paper, tangent, _) = self.paper_frame_on(i, s);
        (paper, tangent)
    }

    /// [`Self::paper_pose_and_tangent_on`] and the sheet's heading θ_P with its sine and cosine
    /// (the same numbers as `θ_P.sin_cos()`; a straight's are taken once, when the path is built).
    pub(crate) fn paper_frame_on(&self, i: usize, s: f64) -> (Pose2, Vector3<f64>, Heading) {
        let (r, dr) = self.reference_pose_on(i, s);
        let i = i.min(self.segments.len() - 1);
        let heading = self.line_headings[i].unwrap_or_else(|| Heading::new(r.theta));
        debug_assert_eq!(heading.angle.to_bits(), r.theta.to_bits());
        // p_P = p_ref − R(θ)·r_ref  ⇒  p'_P = p'_ref − θ'·J·R(θ)·r_ref.
        let arm = heading.rot() * self.reference_point;
        let p = r.position() - arm;
        let paper = Pose2::new(p.x, p.y, r.theta);
        let dp = Vector2::new(dr.x, dr.y) - dr.z * Vector2::new(-arm.y, arm.x);
        (paper, Vector3::new(dp.x, dp.y, dr.z), heading)
    }

    /// The sheet pose whose reference point has pose `r`.
    pub(crate) fn paper_from_reference(&self, r: &Pose2) -> Pose2 {
        let p = r.position() - rot(r.theta) * self.reference_point;
        Pose2::new(p.x, p.y, r.theta)
    }

    /// The reference point's pose for a sheet pose.
    pub(crate) fn reference_from_paper(&self, paper: &Pose2) -> Pose2 {
        let p = paper.transform_point(self.reference_point);
        Pose2::new(p.x, p.y, paper.theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hexagon(r: Vector2<f64>) -> Path {
        Path::hexagon(
            Pose2::new(0.1, 0.2, 0.3),
            0.56,
            60f64.to_radians(),
            0.0,
            r,
            0.01,
            0.1,
        )
        .unwrap()
    }

    #[test]
    fn the_segment_found_near_a_hint_and_the_stored_headings_are_the_fresh_ones() {
        // Whatever the hint, the segment is the one `locate` finds (at the breaks, before 0 and
        // beyond 1 included); a straight's stored heading is θ's own sine and cosine, and the frame
        // built from it is the one built afresh.
        let p = hexagon(Vector2::new(-0.1, 0.05));
        let n = p.segments().len();
        let mut s_values: Vec<f64> = (0..=400).map(|k| -0.1 + 1.2 * k as f64 / 400.0).collect();
        s_values.extend_from_slice(p.s_breaks());
        for &s in &s_values {
            let want = p.locate(s).0;
            for hint in 0..n + 2 {
                assert_eq!(p.segment_index_near(s, hint), want, "s = {s}, hint {hint}");
            }
            let (paper, tangent, heading) = p.paper_frame_on(want, s);
            let (r, dr) = p.reference_pose_on(want, s);
            let fresh = p.paper_from_reference(&r);
            let (sin, cos) = r.theta.sin_cos();
            assert_eq!(
                [heading.angle, heading.sin, heading.cos].map(f64::to_bits),
                [r.theta, sin, cos].map(f64::to_bits)
            );
            assert_eq!(paper, fresh);
            let arm = rot(r.theta) * p.reference_point;
            let dp = Vector2::new(dr.x, dr.y) - dr.z * Vector2::new(-arm.y, arm.x);
            assert_eq!(tangent, Vector3::new(dp.x, dp.y, dr.z));
        }
    }

    #[test]
    fn hexagon_closes_and_turns_a_full_circle() {
        let p = hexagon(Vector2::new(-0.1, 0.0));
        assert_eq!(p.segments().len(), 12);
        let (a, _) = p.reference_pose(0.0);
        let (b, _) = p.reference_pose(1.0);
        // Six sides of 0.28 m summed: rounding of order 1e-16 per step.
        assert!((a.position() - b.position()).norm() < 1e-12);
        assert!((b.theta - a.theta - std::f64::consts::TAU).abs() < 1e-12);
        // Duration: 1.68 m at 1 cm/s plus 2π rad at 0.1 rad/s.
        assert!((p.duration() - (168.0 + 20.0 * std::f64::consts::PI)).abs() < 1e-9);
    }

    #[test]
    fn tangent_matches_finite_difference_of_the_paper_pose() {
        let p = hexagon(Vector2::new(-0.1, 0.05));
        for k in 1..200 {
            let s = k as f64 / 200.0;
            let h = 1e-7;
            let (i0, _) = p.locate(s - h);
            let (i1, _) = p.locate(s + h);
            if i0 != i1 {
                continue; // a corner of the path: x'_P is one-sided there
            }
            let (_, d) = p.paper_pose_and_tangent(s);
            let (a, b) = (p.paper_pose(s - h), p.paper_pose(s + h));
            let fd = Vector3::new(b.x - a.x, b.y - a.y, b.theta - a.theta) / (2.0 * h);
            // Central difference on a path that is at most quadratic in s over h: error ~ 1e-8 relative.
            assert!(
                (fd - d).norm() < 1e-6 * (1.0 + d.norm()),
                "s={s}: {fd} vs {d}"
            );
        }
    }

    #[test]
    fn turning_keeps_the_reference_point_still() {
        let r = Vector2::new(-0.108, 0.0);
        let p = hexagon(r);
        let i = p
            .segments()
            .iter()
            .position(|s| matches!(s, PathSegment::Turn { .. }))
            .unwrap();
        let (s0, s1) = (p.s_breaks()[i], p.s_breaks()[i + 1]);
        let a = p.paper_pose(s0 + 0.1 * (s1 - s0)).transform_point(r);
        let b = p.paper_pose(s0 + 0.9 * (s1 - s0)).transform_point(r);
        assert!((a - b).norm() < 1e-12);
    }

    #[test]
    fn bad_waypoints_are_rejected() {
        let r = Vector2::zeros();
        assert_eq!(
            Path::from_waypoints(&[Pose2::default()], r, 1.0, 1.0),
            Err(PathError::TooFewWaypoints(1))
        );
        let w = [Pose2::default(), Pose2::default()];
        assert_eq!(
            Path::from_waypoints(&w, r, 1.0, 1.0),
            Err(PathError::Degenerate { index: 0, next: 1 })
        );
        let w = [Pose2::default(), Pose2::new(1.0, 0.0, 0.0)];
        assert!(matches!(
            Path::from_waypoints(&w, r, 0.0, 1.0),
            Err(PathError::Speeds { .. })
        ));
    }
}
