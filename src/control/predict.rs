//! Look-ahead on the controller's ideal model: how the shape x_R evolves under a policy, so switching
//! points are seen before a constraint is violated and bracket directions can be compared.
//!
//! The paper is assumed on its path (x_P = x_P(s)); only the shape and s are integrated, with
//! `ẋ_R = F·x'_P(s)·β/T + g·α` (eq. 8 with eq. 11).

use super::AlphaPolicy;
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
        for _ in 0..=n {
            let Some(seg) = self.region.segment(&x) else {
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
            x = self.midpoint_step(&x, s, 1.0, policy, &seg, h, ds);
            s = (s + ds).min(1.0);
        }
        ClearRun {
            clear: true,
            s_reached: s,
            min_length,
        }
    }

    /// One midpoint step of the shape from `x` (in H, on segment `seg`) at rate β.
    #[allow(clippy::too_many_arguments)]
    fn midpoint_step(
        &self,
        x: &Pose2,
        s: f64,
        beta: f64,
        policy: &ShapePolicy,
        seg: &Segment,
        h: f64,
        ds: f64,
    ) -> Pose2 {
        let a0 = policy.alpha(seg);
        let k1 = self.shape_rate(x, s, beta, a0);
        let mid = Pose2::new(
            x.x + 0.5 * h * k1[0],
            x.y + 0.5 * h * k1[1],
            x.theta + 0.5 * h * k1[2],
        );
        let a1 = self.region.segment(&mid).map_or(a0, |sg| policy.alpha(&sg));
        let k2 = self.shape_rate(&mid, s + 0.5 * ds, beta, a1);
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
        for _ in 0..n {
            // The clearance of every shape reached, the start's included (min is idempotent).
            let (seg, clearance) = self.region.segment_and_clearance(&x);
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
            x = self.midpoint_step(&x, s, beta, policy, &seg, h, ds);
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
