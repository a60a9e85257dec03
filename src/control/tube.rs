//! The tube of a straight: from which offsets across g tracking with α alone (β ≥ 0) can still reach
//! the straight's exit, and where along LL' α should servo to stay among them.
//!
//! # The leaf in (offset, position along g)
//! While the sheet only translates, θ_R at a path parameter is fixed by θ_R where the straight began
//! (`control::feasibility`), and the drift `F·x'_P` is the same at every (x_R, y_R) (the θ̇_P terms of
//! MODEL.md §2 vanish; for the ideal robot it is −½ of the sheet's velocity in its own frame). Write
//! the robot centre as `p = c·n + t·u` with `u = (cos θ_R, sin θ_R)` along g and `n` its left normal:
//! `c` is the offset of the line LL' from the sheet's centre, `t` the place on it. α moves `t` and
//! nothing else; over a slice of the straight in which θ_R turns from θ_k to θ_{k+1} and the drift moves
//! the robot by `D_k`,
//! `c_{k+1} = n_{k+1}·(c_k·n_k + t·u_k + D_k)`: affine in the place `t` the robot holds, with slope
//! `n_{k+1}·u_k = −sin(θ_{k+1} − θ_k)`. Where θ_R still turns, standing further along g therefore moves
//! the line across g — the same sideways authority the bracket has, without going back — and it
//! vanishes as θ_R settles on ψ. (A single slice's `c_{k+1}` is checked against the ideal model's
//! integration in the tests below.)
//!
//! # What the tube is
//! On a grid of offsets (1 mm), slice by slice from the exit back to the entry, a *value* (m): at the
//! last slice the slack `LL' − min_length` of the longest piece of H on the offset's line; at an
//! earlier slice the most, over the pieces of its line and the places `t` the servo can hold on them
//! (the middle four fifths), of the smaller of that piece's slack and the next slice's value where `t`
//! carries the offset (linear between cells, so the boundary moves by less than a cell per slice
//! where the map moves the offset by less). The tube is where the value is ≥ 0: the offsets from
//! which α-only tracking with a servo that follows its piece crosses the rest of the straight keeping
//! LL' ≥ `min_length` (2w), and the value is the least slack such a crossing keeps. Forward only:
//! brackets (going back) reach more (the oracle's leaf components), at a cost.
//!
//! Approximations (a planner's, not a proof's, unlike the oracle): offsets between cells are
//! interpolated; the piece a successor lands in is not required to be the one the robot was in (the
//! feet split a line in at most three pieces); the servo is taken to follow its target. Measured on
//! the ideal model (tests below, five straights entered 60–115° from ψ): from the entries at least
//! 2 mm deep, tube following crosses from at least 90 %; from those 3 mm or more outside, neither it
//! nor L_mid crosses from more than 1 %.
//!
//! # What it gave
//! With `tube_tracking` on, tracking on a straight servos α to the place the tube prefers wherever
//! L_mid alone would not cross it, and turn plans count an end inside the next straight's tube as
//! clear; with `tube_exit_turn` the exit slice keeps only the offsets from which tracking gets through
//! the turn after the straight (`Tube::build_with_exit`); with `leaf_slide` the slide's goal is the
//! tube. On the random-path benchmark none of these completes more paths than the default (the slide
//! as many as the leaf slide alone), and the exit condition shows why (README, switching-point
//! bullet): of the 55 failures, 41 follow a straight from whose exit no place gets tracking through
//! the next turn, so what fails is the escape in that turn, not anything done on the straight.

//! Not here: when the controller follows the tube (`Controller`, `tube_tracking`).

use nalgebra::Vector2;

use super::predict::Predictor;
use super::{feasibility, AlphaPolicy, ShapePolicy};
use crate::model::{PathSegment, Pose2, Region};

/// Width of an offset cell (m).
const CELL_M: f64 = 1e-3;

/// Longest slice of the straight (m of sheet travel).
const MAX_SLICE_M: f64 = 2e-3;

/// Shortest slice (m): where θ_R turns fastest (1/2a rad per metre) a slice still turns it by about
/// half a degree at most.
const MIN_SLICE_M: f64 = 2e-4;

/// θ_R a slice may turn by (rad): half a degree.
const SLICE_TURN_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// How far from L_mid the servo is sent, as a fraction of half of LL': the places tube following
/// chooses among (λ) reach as far, and the tube assumes no further.
const PLACE_REACH: f64 = 0.8;

/// The places on LL' tube following chooses among: λ from −0.8 (near L_max) over 0 (L_mid) to 0.8.
const PLACES: [f64; 9] = [0.0, -0.2, 0.2, -0.4, 0.4, -0.6, 0.6, -0.8, 0.8];

/// The tube of the rest of one straight (module doc).
#[derive(Debug, Clone)]
pub(crate) struct Tube {
    /// Path parameter of each slice boundary.
    s: Vec<f64>,
    /// θ_R at each slice boundary (rad, sheet frame).
    theta: Vec<f64>,
    /// The drift's displacement of the robot centre over each slice with α = 0 (m, sheet frame).
    drift: Vec<Vector2<f64>>,
    /// Offset of cell 0 (m).
    c_lo: f64,
    /// Per slice boundary and cell: the tube's value (m) — the most, over the places α can hold, of
    /// the least slack `LL' − min_length` met from there to the exit; negative outside the tube.
    value: Vec<Vec<f64>>,
}

/// The value at offset c of one slice, interpolated linearly between cell centres (−1 off the grid).
fn value_at(v: &[f64], c_lo: f64, c: f64) -> f64 {
    let x = (c - c_lo) / CELL_M;
    if !(x >= 0.0 && x <= (v.len() - 1) as f64) {
        return -1.0;
    }
    let j = (x.floor() as usize).min(v.len() - 2);
    let f = x - j as f64;
    v[j] * (1.0 - f) + v[j + 1] * f
}

/// The largest value over the offsets `[x, y]` of one slice (interpolated: the ends and the cell
/// centres between).
fn max_on(v: &[f64], c_lo: f64, x: f64, y: f64) -> f64 {
    let mut best = value_at(v, c_lo, x).max(value_at(v, c_lo, y));
    let (a, b) = (((x - c_lo) / CELL_M).ceil(), ((y - c_lo) / CELL_M).floor());
    // Cell centres lie inside only when the interval reaches the grid: one wholly off it would
    // otherwise saturate to an end cell.
    if b >= a && b >= 0.0 && a <= (v.len() - 1) as f64 {
        let (a, b) = (a.max(0.0) as usize, (b.min((v.len() - 1) as f64)) as usize);
        for &w in v.iter().take(b + 1).skip(a) {
            best = best.max(w);
        }
    }
    best
}

/// The offset of the line through `p` along `theta`, and the place of `p` on it.
fn offset_and_place(p: &Vector2<f64>, theta: f64) -> (f64, f64) {
    let (s, c) = theta.sin_cos();
    (-s * p.x + c * p.y, c * p.x + s * p.y)
}

/// The point at offset `c` and place `t` of the line along `theta`.
fn point(c: f64, t: f64, theta: f64) -> Vector2<f64> {
    let (s, co) = theta.sin_cos();
    Vector2::new(-s * c + co * t, co * c + s * t)
}

impl Tube {
    /// The tube from path parameter `s0`, where the robot's heading relative to the sheet is `theta0`,
    /// to the end of the straight that holds `s0`; `None` when s0 is not on a straight move. Pieces
    /// of LL' must be at least `min_length` long, and the place held within their middle four fifths
    /// (`PLACE_REACH`).
    pub(crate) fn build(p: &Predictor<'_>, s0: f64, theta0: f64, min_length: f64) -> Option<Self> {
        Self::build_with_exit(p, s0, theta0, min_length, None)
    }

    /// [`Self::build`], an offset at the exit counting only when `exit` accepts the robot at L_mid of
    /// its piece there (what comes after the straight: the controller asks whether the turn that
    /// follows can be tracked through). `exit` is asked at every second cell; a cell between two
    /// takes the smaller answer.
    pub(crate) fn build_with_exit(
        p: &Predictor<'_>,
        s0: f64,
        theta0: f64,
        min_length: f64,
        exit: Option<&dyn Fn(Pose2) -> bool>,
    ) -> Option<Self> {
        let path = p.path;
        let (i0, _) = path.locate(s0 + 1e-12);
        let segments = path.segments();
        if !matches!(segments[i0], PathSegment::Line { .. }) {
            return None;
        }
        let a = p.kinematics.geometry().a;
        let br = path.s_breaks();
        let t_path = path.duration();
        let (mut s, mut theta, mut drift) = (vec![s0], vec![theta0], Vec::new());
        let mut k = i0;
        while k < segments.len() {
            let PathSegment::Line {
                from,
                to,
                theta: heading,
            } = segments[k]
            else {
                break;
            };
            let d = to - from;
            let psi = crate::model::wrap_angle(d.y.atan2(d.x) - heading);
            let (s_a, s_b) = (br[k], br[k + 1]);
            let per_s = d.norm() / (s_b - s_a);
            let mut at = *s.last().expect("a slice");
            while at < s_b - 1e-12 {
                let th = *theta.last().expect("a slice");
                let rate = ((psi - th).sin() / (2.0 * a)).abs();
                let dl = (SLICE_TURN_RAD / rate.max(1e-12)).clamp(MIN_SLICE_M, MAX_SLICE_M);
                let ds = (dl / per_s).min(s_b - at);
                let dl = ds * per_s;
                let mid = feasibility::heading_after(th, psi, 0.5 * dl, a);
                let rate = p.shape_rate(&Pose2::new(0.0, 0.0, mid), at + 0.5 * ds, 1.0, 0.0);
                drift.push(Vector2::new(rate[0], rate[1]) * (ds * t_path));
                theta.push(feasibility::heading_after(th, psi, dl, a));
                at += ds;
                s.push(if s_b - at < 1e-12 { s_b } else { at });
            }
            k += 1;
        }
        let half = p.region.sheet.half_extents();
        let reach = half.norm();
        let cells = (2.0 * reach / CELL_M).ceil() as usize + 1;
        let c_lo = -reach;
        let n = s.len();
        let mut value = vec![vec![-1.0f64; cells]; n];
        // The pieces of the line at offset c along theta, as (length slack, place interval reachable
        // by the servo: the middle four fifths).
        let pieces = |c: f64, theta: f64| {
            let q = point(c, 0.0, theta);
            p.region
                .line_pieces(&Pose2::new(q.x, q.y, theta))
                .into_iter()
                .map(|pc| {
                    let half = 0.5 * PLACE_REACH * pc.length();
                    (
                        pc.length() - min_length,
                        pc.t_mid() - half,
                        pc.t_mid() + half,
                    )
                })
        };
        let last = n - 1;
        for (j, v) in value[last].iter_mut().enumerate() {
            *v = pieces(c_lo + j as f64 * CELL_M, theta[last])
                .map(|x| x.0)
                .fold(-1.0, f64::max);
        }
        if let Some(exit) = exit {
            let th = theta[last];
            let u = Vector2::new(th.cos(), th.sin());
            let accepted = |j: usize| {
                let q = point(c_lo + j as f64 * CELL_M, 0.0, th);
                p.region
                    .line_pieces(&Pose2::new(q.x, q.y, th))
                    .into_iter()
                    .filter(|pc| pc.length() >= min_length)
                    .any(|pc| {
                        let x = q + pc.t_mid() * u;
                        exit(Pose2::new(x.x, x.y, th))
                    })
            };
            let v = &mut value[last];
            let mut ok = vec![false; cells];
            for j in (0..cells).step_by(2) {
                ok[j] = v[j] >= 0.0 && accepted(j);
            }
            for j in (1..cells).step_by(2) {
                ok[j] = ok[j - 1] && ok.get(j + 1).copied().unwrap_or(false);
            }
            for (x, ok) in v.iter_mut().zip(ok) {
                if !ok {
                    *x = -1.0;
                }
            }
        }
        for k in (0..last).rev() {
            let (t0, t1) = (theta[k], theta[k + 1]);
            let n1 = Vector2::new(-t1.sin(), t1.cos());
            let slope = n1.dot(&Vector2::new(t0.cos(), t0.sin()));
            let (next, here) = {
                let (a, b) = value.split_at_mut(k + 1);
                (&b[0], &mut a[k])
            };
            for (j, v) in here.iter_mut().enumerate() {
                let c = c_lo + j as f64 * CELL_M;
                let base = n1.dot(&(point(c, 0.0, t0) + drift[k]));
                *v = pieces(c, t0)
                    .map(|(slack, ta, tb)| {
                        let (x, y) = (base + slope * ta, base + slope * tb);
                        slack.min(max_on(next, c_lo, x.min(y), x.max(y)))
                    })
                    .fold(-1.0, f64::max);
            }
        }
        Some(Self {
            s,
            theta,
            drift,
            c_lo,
            value,
        })
    }

    /// Width of the tube (m of offset) at its first slice, and at the exit.
    pub(crate) fn width(&self) -> (f64, f64) {
        let n = |v: &Vec<f64>| v.iter().filter(|&&x| x >= 0.0).count() as f64 * CELL_M;
        (n(&self.value[0]), n(self.value.last().expect("a slice")))
    }

    /// Path parameters the tube spans.
    pub(crate) fn s_range(&self) -> (f64, f64) {
        (self.s[0], *self.s.last().expect("a slice"))
    }

    /// The slice boundary at or just before s.
    fn slice_at(&self, s: f64) -> usize {
        self.s
            .partition_point(|&x| x <= s + 1e-12)
            .saturating_sub(1)
    }

    /// θ_R the tube has at slice boundary k (rad).
    pub(crate) fn theta_at(&self, s: f64) -> f64 {
        self.theta[self.slice_at(s)]
    }

    /// The tube's value (m) of the offset of position `p` at the slice boundary at or before s:
    /// negative outside the tube.
    pub(crate) fn value_of(&self, s: f64, p: &Vector2<f64>) -> f64 {
        let k = self.slice_at(s);
        self.value_at(k, p)
    }

    fn value_at(&self, k: usize, p: &Vector2<f64>) -> f64 {
        value_at(
            &self.value[k],
            self.c_lo,
            offset_and_place(p, self.theta[k]).0,
        )
    }

    /// Where α should servo on LL' from `shape` at s: λ from −0.8 (near L_max) over 0 (L_mid) to
    /// 0.8 (near L_min), each held as a place on the robot's piece while the slices are stepped over
    /// `horizon` of path parameter (the servo taken to follow), scored by the least tube value met on
    /// the way and at its end (−1 when the line leaves H); ties go to the place nearest L_mid. `None`
    /// when the robot's offset is not in the tube.
    pub(crate) fn choose(
        &self,
        region: &Region,
        shape: &Pose2,
        s: f64,
        horizon: f64,
    ) -> Option<f64> {
        let k0 = self.slice_at(s);
        if self.value_at(k0, &shape.position()) < 0.0 {
            return None;
        }
        let k_end = self.slice_at(s + horizon).max(k0);
        let mut best: Option<(f64, f64)> = None;
        for lambda in PLACES {
            let mut p = shape.position();
            let mut score = f64::INFINITY;
            for k in k0..=k_end {
                let th = self.theta[k];
                let Some(seg) = region.segment(&Pose2::new(p.x, p.y, th)) else {
                    score = -1.0;
                    break;
                };
                score = score.min(self.value_at(k, &p));
                if k == k_end || score < 0.0 {
                    break;
                }
                let t = seg.t_mid() + lambda * 0.5 * seg.length();
                p += t * Vector2::new(th.cos(), th.sin()) + self.drift[k];
            }
            // A place must beat L_mid by 0.1 mm of slack to be chosen.
            if best.is_none_or(|(b, _)| score > b + 1e-4) {
                best = Some((score, lambda));
            }
        }
        best.filter(|(v, _)| *v >= 0.0).map(|(_, l)| l)
    }
}

/// What the tube of the straight at `s` says about `shape` there (`control::tube`), for diagnosis: the
/// tube's value at the shape's offset (m, negative outside), the width of the tube at that slice (m of
/// offset) and its largest value there (m); `None` when s is not on a straight move.
pub fn tube_at(
    kinematics: &crate::model::Kinematics,
    region: &Region,
    path: &crate::model::Path,
    s: f64,
    shape: &Pose2,
    min_length: f64,
) -> Option<(f64, f64, f64)> {
    let p = Predictor {
        kinematics,
        region,
        path,
    };
    let tube = Tube::build(&p, s, shape.theta, min_length)?;
    let v = &tube.value[0];
    let width = v.iter().filter(|&&x| x >= 0.0).count() as f64 * CELL_M;
    let top = v.iter().copied().fold(-1.0, f64::max);
    Some((tube.value_of(s, &shape.position()), width, top))
}

/// The shape policy that servos α to place λ on LL' (−1 L_max, 0 L_mid, +1 L_min), from the tracking
/// policy's gains.
pub(crate) fn place_policy(tracking: ShapePolicy, lambda: f64) -> ShapePolicy {
    if lambda.abs() < 1e-9 {
        tracking
    } else {
        ShapePolicy {
            target: if lambda < 0.0 {
                AlphaPolicy::Max
            } else {
                AlphaPolicy::Min
            },
            end_margin_fraction: 0.5 * (1.0 - lambda.abs()),
            ..tracking
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Kinematics, Path, RobotGeometry, Sheet};

    fn setup() -> (Kinematics, Region) {
        let g = RobotGeometry::default();
        (Kinematics::new(g), Region::new(g, Sheet::default()))
    }

    /// A straight move of the sheet's centre towards `psi` in its own frame (sheet heading 0).
    fn straight(psi_deg: f64, length: f64) -> Path {
        let psi = psi_deg.to_radians();
        let w = [
            Pose2::new(0.0, 0.0, 0.0),
            Pose2::new(length * psi.cos(), length * psi.sin(), 0.0),
        ];
        Path::from_waypoints(&w, Vector2::zeros(), 0.005, 0.05).unwrap()
    }

    #[test]
    fn one_slice_of_offset_matches_the_ideal_model() {
        // The affine map of the module doc against the model's own integration under α = 0 over one
        // slice (under a millimetre of travel here: θ_R 50° from ψ turns fast, which is also where
        // the map's slope in t matters most).
        let (kin, region) = setup();
        let path = straight(30.0, 0.2);
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let theta0 = 80f64.to_radians();
        let tube = Tube::build(&p, 0.0, theta0, 0.006).unwrap();
        // The robot astride the sheet's −y edge, a few millimetres from L_mid of its LL'; α = 0 holds
        // it there while the slice's drift acts.
        let x0 = Pose2::new(0.01, -0.14, theta0);
        let seg = region.segment(&x0).expect("astride the edge");
        let start =
            x0.position() + (seg.t_mid() + 0.004) * Vector2::new(theta0.cos(), theta0.sin());
        let ds = tube.s[1] - tube.s[0];
        let r = p.rollout(
            Pose2::new(start.x, start.y, theta0),
            0.0,
            1.0,
            &ShapePolicy {
                target: AlphaPolicy::Mid,
                gain: 0.0,
                end_margin: 0.0,
                end_margin_fraction: 0.0,
            },
            ds * path.duration(),
            1e-3,
        );
        let predicted = {
            let n1 = Vector2::new(-tube.theta[1].sin(), tube.theta[1].cos());
            n1.dot(&(start + tube.drift[0]))
        };
        assert!(r.stayed_in_h);
        let (c1, _) = offset_and_place(&r.end_shape.position(), r.end_shape.theta);
        // Over one slice the midpoint drift is second-order exact: 1e-8 m over the slice.
        assert!((c1 - predicted).abs() < 1e-8, "{c1} vs {predicted}");
        assert!((r.end_shape.theta - tube.theta[1]).abs() < 1e-9);
        // The drift does not depend on where the robot stands (the sheet only translates).
        let here = p.shape_rate(&Pose2::new(0.03, -0.05, theta0), 0.0, 1.0, 0.0);
        let there = p.shape_rate(&Pose2::new(-0.07, 0.02, theta0), 0.0, 1.0, 0.0);
        for i in 0..3 {
            assert!((here[i] - there[i]).abs() < 1e-15);
        }
    }

    /// Tube following on the model from `shape` at s = 0: λ chosen every 50 ms (the control period),
    /// then the model run for 50 ms servoing there. Whether LL' stayed ≥ `min_length` to the end.
    fn follow(p: &Predictor<'_>, tube: &Tube, shape: Pose2, min_length: f64) -> bool {
        let (dt, t_path) = (0.05, p.path.duration());
        let tracking = ShapePolicy {
            target: AlphaPolicy::Mid,
            gain: 300.0,
            end_margin: 5e-4,
            end_margin_fraction: 0.2,
        };
        let (mut x, mut s) = (shape, 0.0);
        while s < 1.0 {
            let lambda = tube.choose(p.region, &x, s, 3.0 / t_path).unwrap_or(0.0);
            let r = p.rollout(x, s, 1.0, &place_policy(tracking, lambda), dt, 0.01);
            if !r.stayed_in_h || r.min_length < min_length {
                return false;
            }
            (x, s) = (r.end_shape, r.end_s);
        }
        true
    }

    /// From each offset of the entry slice whose line holds a piece of 2w (the robot at its L_mid):
    /// (offset's tube value, whether tube following crosses on the model, whether L_mid does).
    fn entries(psi_deg: f64, theta0_deg: f64) -> Vec<(f64, bool, bool)> {
        let (kin, region) = setup();
        let path = straight(psi_deg, 0.15);
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let th = theta0_deg.to_radians();
        let tube = Tube::build(&p, 0.0, th, 0.006).unwrap();
        let tracking = ShapePolicy {
            target: AlphaPolicy::Mid,
            gain: 300.0,
            end_margin: 5e-4,
            end_margin_fraction: 0.2,
        };
        let u = Vector2::new(th.cos(), th.sin());
        (0..tube.value[0].len())
            .filter_map(|j| {
                let q = point(tube.c_lo + j as f64 * CELL_M, 0.0, th);
                let pc = region
                    .line_pieces(&Pose2::new(q.x, q.y, th))
                    .into_iter()
                    .filter(|pc| pc.length() >= 0.006)
                    .max_by(|a, b| a.length().total_cmp(&b.length()))?;
                let x = q + pc.t_mid() * u;
                let x = Pose2::new(x.x, x.y, th);
                let mid = p.clear_run(x, 0.0, &tracking, path.duration() + 1.0, 0.01, 0.006);
                Some((tube.value[0][j], follow(&p, &tube, x, 0.006), mid.clear))
            })
            .collect()
    }

    #[test]
    fn inside_the_tube_following_crosses_and_far_outside_nothing_does() {
        // Five straights entered 60–115° from ψ, where the line still turns across the sheet's edges:
        // of the entries at least 2 mm deep in the tube (value ≥ 2 mm), tube following on the model
        // crosses from at least 90 % (the servo lags the places the tube assumes); of those 3 mm or
        // more outside it, neither tube following nor L_mid crosses from more than 1 %.
        let (mut deep, mut deep_ok, mut far, mut far_ok, mut inside_mid_fails) = (0, 0, 0, 0, 0);
        for (psi, th) in [
            (30.0, 100.0),
            (0.0, -60.0),
            (90.0, -20.0),
            (135.0, 20.0),
            (-45.0, 60.0),
        ] {
            let e = entries(psi, th);
            for (j, &(v, follows, mid)) in e.iter().enumerate() {
                if v >= 0.002 {
                    deep += 1;
                    deep_ok += usize::from(follows);
                    inside_mid_fails += usize::from(!mid);
                }
                let lo = j.saturating_sub(3);
                let hi = (j + 4).min(e.len());
                if e[lo..hi].iter().all(|x| x.0 < 0.0) {
                    far += 1;
                    far_ok += usize::from(follows || mid);
                }
            }
        }
        assert!(deep >= 100 && far >= 300, "{deep} deep, {far} far entries");
        assert!(
            10 * deep_ok >= 9 * deep,
            "{deep_ok} of {deep} deep entries crossed"
        );
        assert!(100 * far_ok <= far, "{far_ok} of {far} far entries crossed");
        // The tube is not L_mid's own crossing: from some entries in it only the places it chooses cross.
        assert!(inside_mid_fails > 0);
    }

    #[test]
    fn an_exit_condition_only_narrows_the_tube() {
        // Accepting every exit leaves the tube as it is up to the cells the exit's sampling loses;
        // accepting none empties it; accepting one side of the exit keeps a tube no wider than the
        // plain one, valued no higher anywhere.
        let (kin, region) = setup();
        let path = straight(30.0, 0.15);
        let p = Predictor {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let th = 100f64.to_radians();
        let plain = Tube::build(&p, 0.0, th, 0.006).unwrap();
        let all = Tube::build_with_exit(&p, 0.0, th, 0.006, Some(&|_| true)).unwrap();
        let none = Tube::build_with_exit(&p, 0.0, th, 0.006, Some(&|_| false)).unwrap();
        let half = Tube::build_with_exit(&p, 0.0, th, 0.006, Some(&|x: Pose2| x.x > 0.0)).unwrap();
        // Accepting every exit loses at most the odd cell at each end of a run of the exit (the
        // exit is asked at every second cell): the tube narrows by a few cells at most.
        assert!(plain.width().0 > 0.0);
        assert!(all.width().1 >= plain.width().1 - 4.0 * CELL_M);
        assert!(all.width().0 >= plain.width().0 - 4.0 * CELL_M);
        assert_eq!(none.width(), (0.0, 0.0));
        assert!(half.width().1 <= plain.width().1 && half.width().0 <= plain.width().0);
        for t in [&all, &half] {
            let lower = t.value[0]
                .iter()
                .zip(&plain.value[0])
                .all(|(a, b)| *a <= *b + 1e-12);
            assert!(lower);
        }
    }

    #[test]
    fn the_exit_width_counts_the_offsets_whose_line_holds_a_long_enough_piece() {
        // At the exit slice every offset whose line holds a piece of LL' ≥ min_length is in the plain
        // tube (nothing is left to cross) and no other is: the exit width is that count of cells,
        // counted here from the region's own pieces.
        let (kin, region) = setup();
        for (psi, th) in [(30.0, 100.0), (0.0, -60.0), (90.0, -20.0)] {
            let path = straight(psi, 0.15);
            let p = Predictor {
                kinematics: &kin,
                region: &region,
                path: &path,
            };
            let tube = Tube::build(&p, 0.0, f64::to_radians(th), 0.006).unwrap();
            let theta = *tube.theta.last().unwrap();
            let long_enough = (0..tube.value[0].len())
                .filter(|&j| {
                    let q = point(tube.c_lo + j as f64 * CELL_M, 0.0, theta);
                    region
                        .line_pieces(&Pose2::new(q.x, q.y, theta))
                        .into_iter()
                        .any(|pc| pc.length() >= 0.006)
                })
                .count();
            assert!(long_enough > 0, "ψ {psi}°, θ₀ {th}°: no piece at the exit");
            // Cells are counted, so the widths agree to rounding.
            let exit = tube.width().1;
            assert!(
                (exit - long_enough as f64 * CELL_M).abs() < 1e-12,
                "ψ {psi}°, θ₀ {th}°: exit width {exit} m, {long_enough} cells with a piece"
            );
        }
    }
}
