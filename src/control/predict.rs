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

impl Rollout {
    /// Whether a coarse rollout's answers stand for the fine rollout's (`watch`: the longest
    /// length they are compared with, plus [`COARSE_MARGIN_M`]): it stayed in H with every wheel
    /// at least `COARSE_MARGIN_M` inside, and LL′ at least `watch` long. Both margins are
    /// needed: LL′'s bound ([`Predictor::rollout_watched`]) keeps the coarse steps away from
    /// LL′'s closings, but the shape can also leave H through an end of an LL′ that is still
    /// long (the servo lagging an end that moves towards it). There the coarse rollout has gone
    /// back to the fine step, but its shape is some µm from the fine one's (the coarse steps'
    /// error before), and it can stay in H by µm where the fine one leaves it.
    pub(crate) fn coarse_stands(&self, watch: f64) -> bool {
        self.stayed_in_h && self.min_length >= watch && self.min_clearance >= COARSE_MARGIN_M
    }
}

/// How far a coarse look-ahead's answers must stay from the thresholds they are compared with
/// (m), in LL′'s length and in the wheels' clearance, for them to stand
/// ([`Rollout::coarse_stands`]); otherwise the look-ahead is run again at the fine step. A coarse
/// step's estimated error is at most 0.1 mm (`COARSE_STEP_ERROR_M`), and 3 s hold at most six.
pub(crate) const COARSE_MARGIN_M: f64 = 1e-3;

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

/// A tracking run judged as [`Predictor::clear_run`] judges it, at a step `h` (s) it is given
/// and kept: LL' is checked at the start and after each step (check k at k·h), and the run stops
/// at the first check where H is left or LL' is shorter than `threshold` (m), or at s = 1. It can
/// be asked again for more checks ([`ClearSteps::clear_through`]) and goes on from where it
/// stopped, so one run answers for every duration: the pivot planner's goal poses are tested
/// from the same poses at the same path parameter for tracking runs of many durations
/// (`Controller::goal_poses_on`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ClearSteps {
    policy: ShapePolicy,
    h: f64,
    ds: f64,
    threshold: f64,
    /// The shape at the last check made, and its path parameter.
    x: Pose2,
    pub(crate) s: f64,
    /// Where the path's segment is looked for first.
    segment: usize,
    /// Checks passed (0..checked).
    checked: usize,
    /// The heading and segment of the last check, when it passed and the step from it is not
    /// taken yet.
    pending: Option<(Heading, Segment)>,
    /// The check that failed, if one did: no later check is made.
    failed: Option<usize>,
    /// Whether a check passed at s = 1: the run is clear for any number of checks.
    pub(crate) ended: bool,
    /// The shortest LL' met (m); 0 once H was left.
    pub(crate) min_length: f64,
}

impl ClearSteps {
    /// A run from `shape` at path parameter `s` under `policy`, with steps of `h` (s) that each
    /// advance s by `ds`, against `threshold` (m); no check made yet.
    pub(crate) fn new(
        shape: Pose2,
        s: f64,
        policy: ShapePolicy,
        h: f64,
        ds: f64,
        threshold: f64,
    ) -> Self {
        Self {
            policy,
            h,
            ds,
            threshold,
            x: shape,
            s,
            segment: 0,
            checked: 0,
            pending: None,
            failed: None,
            ended: false,
            min_length: f64::INFINITY,
        }
    }

    /// Whether checks 0..=n all pass (the run stays clear for n steps), making those not made yet.
    pub(crate) fn clear_through(&mut self, pred: &Predictor<'_>, n: usize) -> bool {
        if let Some(k) = self.failed {
            return k > n;
        }
        while !self.ended && self.checked <= n {
            if let Some((heading, seg)) = self.pending.take() {
                self.x = pred.midpoint_step(
                    &self.x,
                    &heading,
                    self.s,
                    1.0,
                    &self.policy,
                    &seg,
                    self.h,
                    self.ds,
                    &mut self.segment,
                );
                self.s = (self.s + self.ds).min(1.0);
            }
            let heading = Heading::new(self.x.theta);
            let Some(seg) = pred.region.segment_in(&self.x, &heading) else {
                self.min_length = 0.0;
                self.failed = Some(self.checked);
                return false;
            };
            self.min_length = self.min_length.min(seg.length());
            if seg.length() < self.threshold {
                self.failed = Some(self.checked);
                return false;
            }
            self.checked += 1;
            if self.s >= 1.0 {
                self.ended = true;
            } else {
                self.pending = Some((heading, seg));
            }
        }
        true
    }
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
    /// `clear` says the whole run kept LL' at least `threshold` long. The run takes the n = ⌈duration
    /// / h⌉ steps of duration / n that end at `duration` ([`ClearSteps`] with that step).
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
        let mut run = ClearSteps::new(shape, s, *policy, h, ds, threshold);
        let clear = run.clear_through(self, n);
        ClearRun {
            clear,
            // A run that stayed clear short of s = 1 ends a step after its last check.
            s_reached: if clear && !run.ended {
                (run.s + ds).min(1.0)
            } else {
                run.s
            },
            min_length: run.min_length,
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
        self.midpoint_finish(x, k1, a0, s, beta, policy, h, ds, segment)
            .0
    }

    /// The rest of [`Self::midpoint_step`] once the start's rate `k1` (at α = `a0`) is known: the
    /// step's end, the midpoint's rate and the midpoint's segment (`None` outside H).
    #[allow(clippy::too_many_arguments)]
    fn midpoint_finish(
        &self,
        x: &Pose2,
        k1: [f64; 3],
        a0: f64,
        s: f64,
        beta: f64,
        policy: &ShapePolicy,
        h: f64,
        ds: f64,
        segment: &mut usize,
    ) -> (Pose2, [f64; 3], Option<Segment>) {
        let mid = Pose2::new(
            x.x + 0.5 * h * k1[0],
            x.y + 0.5 * h * k1[1],
            x.theta + 0.5 * h * k1[2],
        );
        let mid_heading = Heading::new(mid.theta);
        let mid_seg = self.region.segment_in(&mid, &mid_heading);
        let a1 = mid_seg.map_or(a0, |sg| policy.alpha(&sg));
        let k2 = self.shape_rate_in(&mid, &mid_heading, s + 0.5 * ds, beta, a1, segment);
        (
            Pose2::new(x.x + h * k2[0], x.y + h * k2[1], x.theta + h * k2[2]),
            k2,
            mid_seg,
        )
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
        self.rollout_watched(shape, s, beta, policy, duration, h, None)
    }

    /// [`Self::rollout`] that, given `coarse`, takes steps of up to `coarse.max_step` (whole
    /// multiples of the fine step `h`) wherever LL′ provably stays at least `coarse.watch` long
    /// through them, and the fine step elsewhere. Without `coarse` it is [`Self::rollout`].
    ///
    /// Why a coarse step cannot hide a closing of LL′ below `watch`: the ball of radius c (the
    /// smallest wheel clearance, `Region::min_clearance`) about the shape lies in H's slice at
    /// θ_R (a hand's clearance is its distance to the sheet's edge, a foot's a lower bound of its
    /// distance to the sheet), so LL′, which holds the shape, is at least 2c long. Every patch's
    /// point moves over the sheet at most at |ẋ_R| + |θ̇_R|·r, r the farthest wheel's lever plus
    /// the footprint's turning half-diagonal (`Region::clearance_lever`), so c falls at most that
    /// fast. A step of length H is coarse only when `COARSE_RATE_MARGIN`·v·H ≤ c − watch/2, v the
    /// larger of that speed at the step's start and at its midpoint (the two rates the midpoint
    /// rule evaluates): then c stays above watch/2 and LL′ above `watch` through the step, unless
    /// the speed more than doubles within it. It cannot jump inside a coarse step: none spans a
    /// corner of the path (where x′_P jumps), and none whose midpoint's LL′ is bounded by other
    /// wheels or sheet edges than its start's (where α = k_p·t_mid jumps). So every shape at
    /// which the fine rollout's LL′ is shorter than `watch` lies in a stretch this one takes at
    /// the fine step, up to the difference the coarse steps made to the shape before it (the
    /// midpoint rule's error: the shape servo's 1 s time constant at 0.5 s steps), which each
    /// coarse step keeps under `COARSE_STEP_ERROR_M` by its own estimate. A caller that must answer
    /// as the fine rollout does near its thresholds runs that one where this one comes close
    /// (`Controller::tracking_rollout`).
    #[allow(clippy::too_many_arguments)]
    pub fn rollout_watched(
        &self,
        shape: Pose2,
        s: f64,
        beta: f64,
        policy: &ShapePolicy,
        duration: f64,
        h: f64,
        coarse: Option<Coarse>,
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
        let max_k = coarse.map_or(1, |c| {
            ((c.max_step / h) * (1.0 + 1e-9)).floor().max(1.0) as usize
        });
        let lever = self.region.clearance_lever();
        let (mut x, mut s) = (shape, s);
        let mut segment = 0;
        let mut i = 0;
        while i < n {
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
            let k_room = max_k.min(n - i);
            let room = coarse.map_or(0.0, |c| clearance - 0.5 * c.watch);
            if k_room < 2 || room <= 0.0 {
                x = self.midpoint_step(&x, &heading, s, beta, policy, &seg, h, ds, &mut segment);
                s = (s + ds).clamp(0.0, 1.0);
                i += 1;
                continue;
            }
            let a0 = policy.alpha(&seg);
            let k1 = self.shape_rate_in(&x, &heading, s, beta, a0, &mut segment);
            let speed = |k: &[f64; 3]| k[0].hypot(k[1]) + lever * k[2].abs();
            let v0 = speed(&k1);
            // Whole fine steps: as many as the clearance allows at the start's speed, and none
            // past the path's next corner.
            let mut k = if v0 > 0.0 {
                ((room / (COARSE_RATE_MARGIN * v0 * h)).floor()).min(k_room as f64) as usize
            } else {
                k_room
            };
            let breaks = self.path.s_breaks();
            let to_corner = if beta > 0.0 {
                breaks[segment + 1] - s
            } else {
                s - breaks[segment]
            };
            k = k.min((to_corner / ds.abs()).floor().max(0.0) as usize);
            if k >= 2 {
                let hk = h * k as f64;
                let dsk = ds * k as f64;
                let (end, k2, mid_seg) =
                    self.midpoint_finish(&x, k1, a0, s, beta, policy, hk, dsk, &mut segment);
                let same_bounds = mid_seg.is_some_and(|m| {
                    m.bound_at_max == seg.bound_at_max && m.bound_at_min == seg.bound_at_min
                });
                // The midpoint rule's own error over the step, against the Euler step it refines:
                // half the step times the change of rate from start to midpoint.
                let dk = [k2[0] - k1[0], k2[1] - k1[1], k2[2] - k1[2]];
                if same_bounds
                    && COARSE_RATE_MARGIN * v0.max(speed(&k2)) * hk <= room
                    && 0.5 * hk * speed(&dk) <= COARSE_STEP_ERROR_M
                {
                    x = end;
                    s = (s + dsk).clamp(0.0, 1.0);
                    i += k;
                    continue;
                }
            }
            x = self
                .midpoint_finish(&x, k1, a0, s, beta, policy, h, ds, &mut segment)
                .0;
            s = (s + ds).clamp(0.0, 1.0);
            i += 1;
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

/// How far a rollout's step may grow where LL′ cannot close ([`Predictor::rollout_watched`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coarse {
    /// The longest step (s); steps are whole multiples of the fine one.
    pub max_step: f64,
    /// The LL′ length the rollout's answers are compared with (m): a step is coarse only where LL′
    /// stays at least this long through it.
    pub watch: f64,
}

/// The largest estimated error of a coarse step (m): half the step times the change of the
/// patches' speed from its start to its midpoint, the midpoint rule against the Euler step it
/// refines. It keeps the coarse shapes near the fine ones where the shape servo is in a transient
/// (a start away from its target, a corner just passed): without it, 4 of 205,000 starts along the
/// hexagon left H in the fine rollout by 11–34 µm and not in the coarse one; with it none does
/// (the module's test), at 2 % more instructions on the hexagon trial than without.
const COARSE_STEP_ERROR_M: f64 = 1e-4;

/// The factor on the patches' speed over the sheet by which a coarse step's clearance must exceed
/// what that speed takes away in it (a speed that doubles within the step is still covered).
const COARSE_RATE_MARGIN: f64 = 2.0;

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
    fn with_the_sheet_still_the_mid_servo_closes_on_l_mid_as_exp_of_minus_c_kp_over_4() {
        // β = 0: x'_P·β vanishes, ẋ_R = g·α with |g| = c/4 and α = k_p·d (eq. 15), so the shape
        // slides along LL′ (the line through it along g, which stays the line) and the distance to
        // L_mid falls as d₀·exp(−(c/4)·k_p·t). The servos to L_max and L_min close likewise on their
        // targets, an end less the margin.
        let g = RobotGeometry::default();
        let kin = Kinematics::new(g);
        let region = Region::new(g, Sheet::default());
        let path = hexagon();
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        // About 8 mm inside the −x edge, which bounds both ends of LL′: L_mid about 8 mm away.
        let shape = Pose2::new(-0.1, -0.04, -0.05);
        let seg = region.segment(&shape).expect("in H");
        let gain = 300.0;
        let rate = g.c / 4.0 * gain;
        for (target, margin) in [
            (AlphaPolicy::Mid, 0.0),
            (AlphaPolicy::Max, 0.001),
            (AlphaPolicy::Min, 0.001),
        ] {
            let policy = ShapePolicy {
                target,
                gain,
                end_margin: margin,
                end_margin_fraction: 0.0,
            };
            // The servo's target relative to the shape, at the start and after 2 s.
            let aim = |sg: &Segment| policy.alpha(sg) / gain;
            let d0 = aim(&seg);
            assert!(d0.abs() > 1e-3, "{target:?}: {d0}");
            let end = p.rollout(shape, 0.1, 0.0, &policy, 2.0, 1e-3).end_shape;
            assert!((end.theta - shape.theta).abs() < 1e-15);
            let d = aim(&region.segment(&end).expect("in H"));
            let want = d0 * (-rate * 2.0).exp();
            assert!(
                (d - want).abs() < 1e-6 * d0.abs(),
                "{target:?}: d {d} against {want} (d0 {d0})"
            );
        }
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

    fn hexagon_predictor_parts() -> (Kinematics, Region, Path) {
        let g = RobotGeometry::default();
        (
            Kinematics::new(g),
            Region::new(g, Sheet::default()),
            hexagon(),
        )
    }

    /// Tracking's shape policy at the controller's defaults (k_p 300 /m, end margins).
    fn tracking_policy() -> ShapePolicy {
        ShapePolicy {
            target: AlphaPolicy::Mid,
            gain: 300.0,
            end_margin: 0.0005,
            end_margin_fraction: 0.2,
        }
    }

    #[test]
    fn a_coarse_look_ahead_sees_a_graze_that_a_fixed_coarse_step_steps_over() {
        // From 15 mm before the hexagon's second corner (s = 0.5) with θ_R = −25°, the 50 ms
        // rollout's LL′ dips to 6.8 mm at the corner and opens again; fixed 0.5 s steps sample
        // its shortest at 8.5 mm. With the threshold between the two the fixed coarse step misses
        // the closing; the watched rollout must see it, where and how short the fine one does.
        let (kin, region, path) = hexagon_predictor_parts();
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let policy = tracking_policy();
        let (start, s0, watch) = (
            Pose2::new(-0.10795, 0.0, (-25f64).to_radians()),
            0.485,
            0.0075,
        );
        let fine = p.rollout(start, s0, 1.0, &policy, 3.0, 0.05);
        let fixed = p.rollout(start, s0, 1.0, &policy, 3.0, 0.5);
        assert!(fine.stayed_in_h && fine.min_length < watch, "{fine:?}");
        assert!(fixed.stayed_in_h && fixed.min_length > watch, "{fixed:?}");
        let coarse = Coarse {
            max_step: 0.5,
            watch,
        };
        let got = p.rollout_watched(start, s0, 1.0, &policy, 3.0, 0.05, Some(coarse));
        assert!(got.stayed_in_h && got.min_length < watch, "{got:?}");
        assert!(
            (got.min_length - fine.min_length).abs() < 2e-5,
            "{} vs {}",
            got.min_length,
            fine.min_length
        );
        assert!((got.pinch_s - fine.pinch_s).abs() < 0.5 * 0.05 / path.duration());
        // It did take coarse steps elsewhere: fewer shapes than the fine rollout's 61 would give
        // the same end only by chance, so count them through the end's difference.
        assert_ne!(got.end_shape, fine.end_shape);
    }

    #[test]
    fn a_coarse_look_ahead_that_stays_in_h_by_micrometres_where_the_fine_one_leaves_it_does_not_stand(
    ) {
        // Trial 6's situation (`tests/data/lookahead_exit.toml`): tracking's look-ahead leaves H
        // through an end of an LL′ that stays 13.8 mm long, so LL′'s bound lets the coarse steps
        // run until the wheel's clearance is small; the coarse shapes' µm of error then keep it
        // in H. That answer must not stand for the fine one's.
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/lookahead_exit.toml");
        let sc = crate::scenario::Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let (kin, region) = (sc.kinematics(), sc.region());
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &sc.path,
        };
        let c = sc.file.controller;
        let policy = c.tracking_policy();
        let watch = c.switch_length_m.max(2.0 * c.escape_clearance_m) + COARSE_MARGIN_M;
        let coarse = Coarse {
            max_step: 0.5,
            watch,
        };
        let (shape, s) = (
            Pose2::new(
                -0.10259110040059893,
                -0.0666546288098945,
                -0.10291244503173602,
            ),
            0.6834492338260606,
        );
        let fine = p.rollout(shape, s, 1.0, &policy, c.lookahead_s(), c.lookahead_step_s);
        let got = p.rollout_watched(
            shape,
            s,
            1.0,
            &policy,
            c.lookahead_s(),
            c.lookahead_step_s,
            Some(coarse),
        );
        assert!(!fine.stayed_in_h && fine.min_clearance < 0.0, "{fine:?}");
        // LL′ at its shortest in H is far longer than anything compared with it.
        let (_, seg) = fine.pinch_state.expect("a pinch");
        assert!(seg.length() > 0.01, "{seg:?}");
        // The coarse run stays in H with LL′ clear: LL′'s bound alone would keep it...
        assert!(got.stayed_in_h && got.min_length >= watch, "{got:?}");
        assert!(
            got.min_clearance > 0.0 && got.min_clearance < 1e-5,
            "{got:?}"
        );
        // ...and the clearance margin does not.
        assert!(!got.coarse_stands(watch));
        assert!(!fine.coarse_stands(watch));
    }

    #[test]
    fn a_coarse_look_ahead_answers_as_the_fine_one_from_every_start_along_the_hexagon() {
        // Starts along the whole hexagon (every 1/100 of s), across the sheet's edge region
        // (y_R every 5 mm) and turned (θ_R every 5°): whether tracking's look-ahead stays in H
        // with LL′ at least the switching length (2 mm) and at least 2w (6 mm) must be the 50 ms
        // rollout's answer (most of those that close leave H), and a closing that stays in H must
        // be found where the fine one finds it.
        let (kin, region, path) = hexagon_predictor_parts();
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let policy = tracking_policy();
        let coarse = Coarse {
            max_step: 0.5,
            watch: 0.006,
        };
        let (mut runs, mut closings) = (0, 0);
        // The largest difference of the smallest wheel clearance between the two, where both stay
        // in H: far under the margin `Rollout::coarse_stands` keeps from H's boundary.
        let mut worst_clearance = 0.0f64;
        for si in 0..100 {
            let s0 = si as f64 / 100.0;
            for yi in -20..=20 {
                for ti in -12..=12 {
                    let x = Pose2::new(-0.10795, 0.005 * yi as f64, (5.0 * ti as f64).to_radians());
                    if region.segment(&x).is_none_or(|sg| sg.length() < 0.02) {
                        continue;
                    }
                    let fine = p.rollout(x, s0, 1.0, &policy, 3.0, 0.05);
                    let got = p.rollout_watched(x, s0, 1.0, &policy, 3.0, 0.05, Some(coarse));
                    runs += 1;
                    if got.stayed_in_h && fine.stayed_in_h {
                        worst_clearance =
                            worst_clearance.max((got.min_clearance - fine.min_clearance).abs());
                    }
                    for threshold in [0.002, 0.006] {
                        let ok = |r: &Rollout| r.stayed_in_h && r.min_length >= threshold;
                        assert_eq!(
                            ok(&got),
                            ok(&fine),
                            "from {x:?} at s = {s0}, LL′ {threshold}: {got:?} vs {fine:?}"
                        );
                    }
                    if !fine.stayed_in_h || fine.min_length < 0.006 {
                        closings += 1;
                        if fine.stayed_in_h {
                            let step_s = 0.05 / path.duration();
                            assert!((got.pinch_s - fine.pinch_s).abs() < 0.5 * step_s);
                        }
                    }
                }
            }
        }
        assert!(
            runs > 40_000 && closings > 500,
            "{runs} runs, {closings} closings"
        );
        assert!(
            worst_clearance < 0.1 * COARSE_MARGIN_M,
            "clearances differ by up to {worst_clearance} m"
        );
    }

    /// Starts on the hexagon's −x edge a little before each of its corners, and near its end: some
    /// keep LL' long for seconds, some close it at the corner or at once, some reach s = 1.
    fn clear_run_starts(path: &Path) -> Vec<(Pose2, f64)> {
        let t = path.duration();
        let breaks = path.s_breaks();
        let mut out = Vec::new();
        for s0 in breaks[1..breaks.len() - 1]
            .iter()
            .map(|b| b - 1.5 / t)
            .chain([1.0 - 1.0 / t])
        {
            for y in [0.0, -0.03] {
                for deg in [-35.0, -25.0, -15.0, 0.0, 15.0] {
                    out.push((Pose2::new(-0.10795, y, f64::to_radians(deg)), s0));
                }
            }
            // Off the sheet's edge, out of H.
            out.push((Pose2::new(-0.3, 0.0, 0.0), s0));
        }
        out
    }

    #[test]
    fn a_clear_run_is_its_loop_of_checks_and_steps() {
        // `clear_run` as a loop written with the public pieces: check LL' at the shape, stop when
        // H is left or LL' is short or s = 1, else take a step of duration / ⌈duration / h⌉. A
        // run that stays clear reports s a step past its last check.
        let (kin, region, path) = hexagon_predictor_parts();
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let policy = tracking_policy();
        let threshold = 0.0075;
        let (mut kinds, mut n1) = ([0usize; 4], 0);
        for (start, s0) in clear_run_starts(&path) {
            for duration in [0.03, 0.7, 4.0, 12.3, 40.0] {
                let got = p.clear_run(start, s0, &policy, duration, 0.05, threshold);
                let n = (duration / 0.05).ceil() as usize;
                let h = duration / n as f64;
                let ds = h / path.duration();
                let (mut x, mut s, mut min_length) = (start, s0, f64::INFINITY);
                let mut want = None;
                for _ in 0..=n {
                    let Some(seg) = region.segment(&x) else {
                        want = Some((false, s, 0.0));
                        break;
                    };
                    min_length = min_length.min(seg.length());
                    if seg.length() < threshold {
                        want = Some((false, s, min_length));
                        break;
                    }
                    if s >= 1.0 {
                        break;
                    }
                    x = fresh_step(&p, &x, s, 1.0, &policy, &seg, h, ds);
                    s = (s + ds).min(1.0);
                }
                let (clear, s_reached, min_length) = want.unwrap_or((true, s, min_length));
                assert_eq!(
                    (got.clear, got.s_reached.to_bits(), got.min_length.to_bits()),
                    (clear, s_reached.to_bits(), min_length.to_bits()),
                    "from {start:?} at s = {s0}, {duration} s: {got:?}"
                );
                kinds[if !clear && min_length == 0.0 {
                    0
                } else if !clear {
                    1
                } else if s >= 1.0 {
                    3
                } else {
                    2
                }] += 1;
                n1 += usize::from(n == 1);
            }
        }
        // Runs that leave H, that close LL', that stay clear for their duration, and that stop at
        // s = 1; and runs of one step.
        assert!(kinds.iter().all(|&k| k > 0) && n1 > 0, "{kinds:?} {n1}");
    }

    #[test]
    fn a_run_asked_again_answers_as_a_new_run_for_every_number_of_checks() {
        // One run asked for more checks, then fewer, then more again, goes on from where it
        // stopped or answers from what it saw; each answer is a new run's, and the shortest LL'
        // it reports after its longest ask is a new run's to the bit.
        let (kin, region, path) = hexagon_predictor_parts();
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let (policy, h, threshold) = (tracking_policy(), 0.05, 0.0075);
        let ds = h / path.duration();
        let asks = [3usize, 0, 40, 12, 41, 200, 7, 60, 120, 2600, 900];
        let (mut clear, mut closed, mut crossed) = (0, 0, 0);
        for (start, s0) in clear_run_starts(&path) {
            let mut kept = ClearSteps::new(start, s0, policy, h, ds, threshold);
            let mut last = None;
            for &n in &asks {
                let mut fresh = ClearSteps::new(start, s0, policy, h, ds, threshold);
                let want = fresh.clear_through(&p, n);
                let got = kept.clear_through(&p, n);
                assert_eq!(got, want, "from {start:?} at s = {s0}, {n} checks");
                if n == 2600 {
                    assert_eq!(kept.min_length.to_bits(), fresh.min_length.to_bits());
                    assert_eq!(kept.s.to_bits(), fresh.s.to_bits());
                }
                if got {
                    clear += 1;
                } else {
                    closed += 1;
                }
                // A start clear for fewer checks and closed for more: the asks crossed the
                // check where LL' closed, both ways.
                crossed += usize::from(last.is_some_and(|l| l != got));
                last = Some(got);
            }
            // Around the check that closed LL', asked once the run has stopped there.
            if let Some(k) = kept.failed {
                for n in k.saturating_sub(1)..=k + 1 {
                    let want =
                        ClearSteps::new(start, s0, policy, h, ds, threshold).clear_through(&p, n);
                    assert_eq!(kept.clear_through(&p, n), want, "{n} checks, closed at {k}");
                    assert_eq!(want, n < k);
                }
            }
        }
        assert!(
            clear > 0 && closed > 0 && crossed >= 4,
            "{clear} {closed} {crossed}"
        );
    }
}
