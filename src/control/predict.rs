//! Look-ahead on the controller's ideal model: how the shape x_R evolves under a policy, so switching
//! points are seen before a constraint is violated and bracket directions can be compared.
//!
//! The paper is assumed on its path (x_P = x_P(s)); only the shape and s are integrated, with
//! `ẋ_R = F·x'_P(s)·β/T + g·α` (eq. 8 with eq. 11).

use super::AlphaPolicy;
use crate::model::geometry::Heading;
use crate::model::{Kinematics, Path, Pose2, Region, Segment};

/// The shape policy used in a rollout: where α servos, and at which gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapePolicy {
    pub(crate) target: AlphaPolicy,
    /// k_p of eq. (15) (rad/s per m).
    pub(crate) gain: f64,
    /// Distance kept from an end when servoing to L_max or L_min (m).
    pub(crate) end_margin: f64,
    /// The same as a fraction of LL' (the larger of the two is kept).
    pub(crate) end_margin_fraction: f64,
}

impl ShapePolicy {
    /// α for this policy on a segment (eq. 15 and its L_max / L_min variants).
    pub(crate) fn alpha(&self, seg: &Segment) -> f64 {
        // Servoing to an end stops short of it by a distance or a fraction of the segment, whichever is
        // more: the end moves with the drift and a servo that lags must not cross it.
        let margin = self.end_margin.max(self.end_margin_fraction * seg.length());
        let t = match self.target {
            AlphaPolicy::Mid => seg.t_mid(),
            AlphaPolicy::Max => seg.t_max_end + margin,
            AlphaPolicy::Min => seg.t_min_end - margin,
        };
        self.gain * t
    }

    /// α outside H: back along g towards the nearest point of H, if the line meets it.
    pub(crate) fn recovery_alpha(&self, region: &Region, shape: &Pose2) -> f64 {
        region.recovery_t(shape).map_or(0.0, |t| self.gain * t)
    }
}

/// What a rollout saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rollout {
    /// Shortest LL' segment met (m); 0 when H was left.
    pub min_length: f64,
    /// Smallest wheel clearance met (m), negative when H was left.
    pub min_clearance: f64,
    /// Whether the rollout stayed in H throughout.
    pub stayed_in_h: bool,
    pub(crate) end_shape: Pose2,
    /// Path parameter where the rollout ended.
    pub end_s: f64,
    /// The shortest segment met and the shape where it was met.
    pub(crate) pinch_state: Option<(Pose2, Segment)>,
    /// The path parameter where the shortest segment was met.
    pub(crate) pinch_s: f64,
}

/// What [`Predictor::clear_run`] saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ClearRun {
    /// LL' stayed at least the threshold long for the whole run.
    pub(crate) clear: bool,
    /// Path parameter where LL' first fell below the threshold, or where the run ended.
    pub(crate) s_reached: f64,
    /// Shortest LL' met up to there (m); 0 when H was left.
    pub(crate) min_length: f64,
}

/// The shape dynamics of the ideal model along a path.
pub struct Predictor<'a> {
    /// The ideal no-slip model the shape is rolled out with.
    pub kinematics: &'a Kinematics,
    /// The region H the rollout is judged against.
    pub region: &'a Region,
    /// The path the sheet follows.
    pub path: &'a Path,
}

impl Predictor<'_> {
    /// `ẋ_R` for rate β and spare freedom α at (shape, s).
    pub fn shape_rate(&self, shape: &Pose2, s: f64, beta: f64, alpha: f64) -> [f64; 3] {
        let (paper, tangent) = self.path.paper_pose_and_tangent(s);
        let xdot_p = tangent * (beta / self.path.duration());
        let d = self
            .kinematics
            .shape_rate(paper.theta, shape, &xdot_p, alpha);
        [d.x, d.y, d.z]
    }

    /// [`Self::shape_rate`] with the shape's heading given with its sine and cosine, and the path's
    /// segment looked for first at `*segment` (left there for the next call): the same numbers.
    fn shape_rate_in(
        &self,
        shape: &Pose2,
        heading: &Heading,
        s: f64,
        beta: f64,
        alpha: f64,
        segment: &mut usize,
    ) -> [f64; 3] {
        *segment = self.path.segment_index_near(s, *segment);
        let (_, tangent, paper_heading) = self.path.paper_frame_on(*segment, s);
        let xdot_p = tangent * (beta / self.path.duration());
        let d = self
            .kinematics
            .shape_rate_in(&paper_heading, shape, heading, &xdot_p, alpha);
        [d.x, d.y, d.z]
    }

    /// How far tracking gets before LL' closes below `threshold` (m): the path parameter where it first
    /// does (or where the run ended, `duration` later or at s = 1) and the shortest LL' met until then.
    /// `clear` says the whole run kept LL' at least `threshold` long.
    pub(crate) fn clear_run(
        &self,
        shape: Pose2,
        s: f64,
        policy: &ShapePolicy,
        duration: f64,
        h: f64,
        threshold: f64,
    ) -> ClearRun {
        let n = (duration / h).ceil().max(1.0) as usize;
        let h = duration / n as f64;
        let ds = h / self.path.duration();
        let (mut x, mut s) = (shape, s);
        let mut min_length = f64::INFINITY;
        let mut segment = 0;
        for _ in 0..=n {
            let heading = Heading::new(x.theta);
            let Some(seg) = self.region.segment_in(&x, &heading) else {
                return ClearRun {
                    clear: false,
                    s_reached: s,
                    min_length: 0.0,
                };
            };
            min_length = min_length.min(seg.length());
            if seg.length() < threshold {
                return ClearRun {
                    clear: false,
                    s_reached: s,
                    min_length,
                };
            }
            if s >= 1.0 {
                break;
            }
            x = self.midpoint_step(&x, &heading, s, 1.0, policy, &seg, h, ds, &mut segment);
            s = (s + ds).min(1.0);
        }
        ClearRun {
            clear: true,
            s_reached: s,
            min_length,
        }
    }

    /// One midpoint step of the shape from `x` (heading `heading`; in H, on segment `seg`) at rate
    /// β. `segment`: where the path's segment is looked for first (see [`Self::shape_rate_in`]).
    ///
    /// Each heading's sine and cosine is taken once: the shape's at the start (by the caller, for
    /// LL′ there) and at the midpoint serve both LL′ and the kinematics, a straight's sheet
    /// heading comes with the path.
    #[allow(clippy::too_many_arguments)]
    fn midpoint_step(
        &self,
        x: &Pose2,
        heading: &Heading,
        s: f64,
        beta: f64,
        policy: &ShapePolicy,
        seg: &Segment,
        h: f64,
        ds: f64,
        segment: &mut usize,
    ) -> Pose2 {
        let a0 = policy.alpha(seg);
        let k1 = self.shape_rate_in(x, heading, s, beta, a0, segment);
        let mid = Pose2::new(
            x.x + 0.5 * h * k1[0],
            x.y + 0.5 * h * k1[1],
            x.theta + 0.5 * h * k1[2],
        );
        let mid_heading = Heading::new(mid.theta);
        let a1 = self
            .region
            .segment_in(&mid, &mid_heading)
            .map_or(a0, |sg| policy.alpha(&sg));
        let k2 = self.shape_rate_in(&mid, &mid_heading, s + 0.5 * ds, beta, a1, segment);
        Pose2::new(x.x + h * k2[0], x.y + h * k2[1], x.theta + h * k2[2])
    }

    /// Integrates the shape for `duration` (s) at rate β under `policy`, midpoint rule with step `h`.
    /// Stops early at s = 1 (or s = 0 going back), or when H is left.
    pub fn rollout(
        &self,
        shape: Pose2,
        s: f64,
        beta: f64,
        policy: &ShapePolicy,
        duration: f64,
        h: f64,
    ) -> Rollout {
        let mut out = Rollout {
            min_length: f64::INFINITY,
            min_clearance: self.region.min_clearance(&shape),
            stayed_in_h: true,
            end_shape: shape,
            end_s: s,
            pinch_state: None,
            pinch_s: s,
        };
        let n = (duration / h).ceil().max(1.0) as usize;
        let h = duration / n as f64;
        let ds = beta * h / self.path.duration();
        let (mut x, mut s) = (shape, s);
        let mut segment = 0;
        for _ in 0..n {
            // The clearance of every shape reached, the start's included (min is idempotent).
            let heading = Heading::new(x.theta);
            let (seg, clearance) = self.region.segment_and_clearance_in(&x, &heading);
            out.min_clearance = out.min_clearance.min(clearance);
            let Some(seg) = seg else {
                out.stayed_in_h = false;
                out.min_length = 0.0;
                break;
            };
            if seg.length() < out.min_length {
                out.min_length = seg.length();
                out.pinch_state = Some((x, seg));
                out.pinch_s = s;
            }
            if (beta > 0.0 && s >= 1.0) || (beta < 0.0 && s <= 0.0) {
                break;
            }
            x = self.midpoint_step(&x, &heading, s, beta, policy, &seg, h, ds, &mut segment);
            s = (s + ds).clamp(0.0, 1.0);
        }
        if out.stayed_in_h {
            let (seg, clearance) = self.region.segment_and_clearance(&x);
            out.min_clearance = out.min_clearance.min(clearance);
            match seg {
                Some(seg) => {
                    if seg.length() < out.min_length {
                        out.min_length = seg.length();
                        out.pinch_state = Some((x, seg));
                        out.pinch_s = s;
                    }
                }
                None => {
                    out.stayed_in_h = false;
                    out.min_length = 0.0;
                }
            }
        }
        out.end_shape = x;
        out.end_s = s;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{RobotGeometry, Sheet};
    use nalgebra::Vector2;

    /// The rollout step written with the public pieces, each heading's sine and cosine and the
    /// path's segment taken afresh at every use.
    #[allow(clippy::too_many_arguments)]
    fn fresh_step(
        p: &Predictor<'_>,
        x: &Pose2,
        s: f64,
        beta: f64,
        policy: &ShapePolicy,
        seg: &Segment,
        h: f64,
        ds: f64,
    ) -> Pose2 {
        let a0 = policy.alpha(seg);
        let k1 = p.shape_rate(x, s, beta, a0);
        let mid = Pose2::new(
            x.x + 0.5 * h * k1[0],
            x.y + 0.5 * h * k1[1],
            x.theta + 0.5 * h * k1[2],
        );
        let a1 = p.region.segment(&mid).map_or(a0, |sg| policy.alpha(&sg));
        let k2 = p.shape_rate(&mid, s + 0.5 * ds, beta, a1);
        Pose2::new(x.x + h * k2[0], x.y + h * k2[1], x.theta + h * k2[2])
    }

    /// The §6 hexagon about the sheet's −x edge, which turns in place at every vertex.
    fn hexagon() -> Path {
        Path::hexagon(
            Pose2::new(0.0, 0.0, 0.0),
            0.56,
            60f64.to_radians(),
            0.0,
            Vector2::new(-0.10795, 0.0),
            0.012,
            9f64.to_radians(),
        )
        .unwrap()
    }

    #[test]
    fn a_rollout_with_shared_headings_is_the_rollout_with_fresh_ones_to_the_bit() {
        // The rollout takes each heading's sine and cosine once (the shape's for LL′ and the
        // kinematics, a straight's sheet heading when the path is built) and looks for the path's
        // segment where the last step found it. A value carried past the state it belongs to (the
        // start's heading used at the midpoint, the last segment's after a corner, going forwards
        // or back) moves the shapes reached: here they must be the fresh computation's bits.
        let g = RobotGeometry::default();
        let (kin, region, path) = (
            Kinematics::new(g),
            Region::new(g, Sheet::default()),
            hexagon(),
        );
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let policy = ShapePolicy {
            target: AlphaPolicy::Mid,
            gain: 0.9,
            end_margin: 0.0,
            end_margin_fraction: 0.0,
        };
        let start = Pose2::new(-0.10795, -0.055, -5f64.to_radians());
        let breaks = path.s_breaks().to_vec();
        let mut corners = 0;
        // Starts just before each corner of the path (a straight's end, a turn's end), both ways.
        for &corner in &breaks[1..breaks.len() - 1] {
            for (beta, from) in [(1.0, corner - 1e-3), (-1.0, corner + 1e-3)] {
                let (h, duration) = (0.05, 3.0);
                let got = p.rollout(start, from, beta, &policy, duration, h);
                let n = (duration / h).ceil() as usize;
                let h = duration / n as f64;
                let ds = beta * h / path.duration();
                let (mut x, mut s) = (start, from);
                let mut crossed = false;
                for _ in 0..n {
                    let Some(seg) = region.segment(&x) else {
                        break;
                    };
                    x = fresh_step(&p, &x, s, beta, &policy, &seg, h, ds);
                    let next = (s + ds).clamp(0.0, 1.0);
                    crossed |= path.locate(next).0 != path.locate(s).0;
                    s = next;
                }
                corners += crossed as usize;
                assert_eq!(
                    [got.end_shape.x, got.end_shape.y, got.end_shape.theta].map(f64::to_bits),
                    [x.x, x.y, x.theta].map(f64::to_bits),
                    "from s = {from}, β = {beta}: {:?} vs {x:?}",
                    got.end_shape
                );
                assert_eq!(got.end_s.to_bits(), s.to_bits());
            }
        }
        // The rollouts did run through the corners (and so through the cached segment's change).
        assert!(corners >= 2 * (breaks.len() - 2) - 2, "{corners} corners");
    }
}
