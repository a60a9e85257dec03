//! The pivot model of the shape system and a planner over its primitives: where the robot's hand
//! axle and foot axle can go on the sheet, and how to move it far (centimetres, tens of degrees) to
//! a place from which tracking clears a switching point.
//!
//! # The model (MODEL.md §2)
//! Let `h = x_R + a·x̂` be the midpoint of the hand axle and `f = x_R − a·x̂` that of the foot axle
//! (x̂ the robot's heading in the paper frame, ŷ its left). The hands roll on the sheet, so relative
//! to the sheet the robot's lateral velocity at `+a·x̂` is `−a·Ω_rel + a·Ω_rel = 0`: **relative to the
//! paper h moves only along x̂**. The feet roll on the desk, so **in the desk frame f moves only along
//! x̂**; relative to the sheet, f moves at `λ·x̂ − v_P(f)` with `v_P(q)` the velocity of the sheet's
//! material at the paper-frame point q. Per unit of path parameter,
//! `v_P(q) = R(−θ_P)·p'_P(s) + θ'_P(s)·k×q`, and its component across x̂ turns the robot about h:
//!
//! `dθ_R/ds = v_P(f)·ŷ / 2a`  (h held),
//!
//! while α moves h along x̂ at `(c/4)·α − ½·β·v_P·x̂/T` (the same for every point on the axis). So
//! the shape system is a car-like system: h moves only along its heading (a *slide*, β = 0, any α),
//! the heading turns only as s moves (a *pivot*, β = ±1 with α = [`PivotModel::hold_alpha`] holding h
//! still), at the rate the sheet's flow under the feet sets. On a straight move (uniform flow in
//! direction ψ) this is `dθ_R/dℓ = sin(ψ − θ_R)/2a` whatever h is; in an in-place turn about q,
//! `dθ_R/dφ = ((h − q)·x̂ − 2a)/2a`, so where h stands along x̂ sets the rate: its equilibria are where
//! `(f − q)·x̂ = 0` (the feet's midpoint moving tangentially about q), stable for one sign of dφ and
//! unstable for the other. Both are checked against the ideal model's shape rate in the tests below.
//!
//! # The planner
//! A best-first search over states (h, θ_R, s) kept exactly, deduplicated on cells
//! (`ControllerParams::pivot_cell`: 3 mm of h, 2° of θ_R and 1 s of path by default), within 20δt
//! behind the current s and up to the pinch. From
//! a node, every child is checked on the model, the shape inside H with the escapes' room at every
//! step of every pivot (steps of 0.1 s of path, each in closed form: [`PivotStep`]) and along
//! every slide (each millimetre). A pivot's steps are not checked one by one: a lower bound on
//! the clearance over a range of headings (`Region::min_clearance_bound_over`, exact for the
//! hands) proves whole ranges of them in H, found by halving, and only the steps it does not
//! prove get their checks, in order (`PivotModel::integrate`): the same verdicts, to rounding,
//! and on 20 searches from fixed states (`examples/pivot_bench.rs`) 0.82× the planner's CPU of
//! the code before it, which went through every step (README). The children:
//! * slide h to one of six places spread over its piece of LL', or stay;
//! * then pivot with h held by ±δt/2 or ±2δt of path, or to a corner or turn middle in range —
//!   a pivot that would leave H stops short of it (and counts when it moved a quarter second);
//! * *parking cycles*: slide, pivot out by ±δt/2 or ±δt, slide to one of four places, pivot back
//!   to the node's s. On a straight move θ_R comes back where it was (its rate does not depend on
//!   h) and h has moved across x̂ by about the second slide times the angle turned; in a turn θ_R
//!   also changes, by the angle times the slides' difference along x̂ over 2a. These are what move
//!   the robot along the sheet's edge, centimetres per cycle, where single pivots only swing it.
//!
//! The goals are the start search's candidates (`StartSearch::goals_at`) at the corners and turn
//! middles in range: shape poses from which tracking alone keeps LL' ≥ 2w until twice the
//! look-ahead past the pinch, on a grid of `pivot_goal_offsets` places along each sheet edge and
//! headings every `pivot_goal_step_deg` within ±90° of straight into the sheet (11 and 7.5° by
//! default, the start search's). Where that search finds no plan, the *deep search* runs with
//! `pivot_deep_expansions` (10 000) expansions over cells `pivot_deep_cell_scale` (2) times as
//! large, on a second grid, `pivot_fallback_goal_offsets` and `pivot_fallback_goal_step_deg` (21
//! and 3.75° by default, four times as fine, holding the first grid's goals). With
//! `pivot_second_grid = "each"` the second grid is searched at the first's expansions too, before
//! the deep search, and the deep search runs on the first grid and then the second: on the
//! benchmark that completes 100 of 100 paths against 99 for the default, at 1/0.84 its CPU
//! (README). The second grid alone once completed 70 of the benchmark's 100 paths against 69,
//! none lost (README). From the starts of the benchmark's failures the deep searches on both grids
//! found plans of 48–782 s of motion (median 200 s), so the escape's budget (`max_repetitions`, 150 by
//! default) holds them (README, *Switching points*). It does not go on past its expansions while
//! it improves (`pivot_deep_patience`, 0): on the benchmark every plan it found it found within
//! them, and the searches that went on found none. The goals that clear are thin sets in the grid: on the default grid the
//! benchmark's failed searches got within 1 cm of a goal pose without a tracking test from there
//! clearing, or spent their 1000 expansions still improving; a search allowed ten times the
//! expansions found plans for 6 of 8 of them, of 220–570 s of motion, mostly more than the escape
//! had left (README, *Switching points*). A node is ranked by where a pivot to each goal's path parameter
//! would take it (without H, in closed form): the weighted distance there to that
//! parameter's nearest goal (across its g, 0.3 × along it, 3a per radian), plus 2 mm per second of
//! path to get there, plus 0.2 mm per second of motion spent (slides at their servo's pace to
//! 0.05 mm, where the controller ends them, pivots at β = ±1; a negative weight in
//! [`PivotBounds::time_weight_m_per_s`] is that many times the start's fastest cycle's rate).
//!
//! What bounds a parking cycle's reach, measured from the starts of 12 of the benchmark's failed
//! searches (`PivotReport::start_cycles`; README): at the pinch itself LL' is 2–4 mm long, and the
//! pivot back into it refuses every second slide longer than about 3 mm (0.2 mm/s across x̂, none
//! at all where LL' is 2 mm), whatever the pivot's length; a few centimetres away LL' is 1.3–4.3 cm
//! and the fastest cycles move h 2–5.5 mm/s across x̂ (second slides up to 3.6 cm, pivots of
//! 0.8–2.4 s turning 22–66°, slides a quarter to a third of the time). The plans found there take
//! 80–280 moves and 220–580 s for goals 7–15 cm away: their length is the search's route, not the
//! cycles' reach, so longer pivots (`PivotTuning::cycle_dt`, `far_cycle_dt` beyond `far_m`), and
//! second slides as far as the pivot back allows (`PivotBounds::cycle_extreme_steps`, by
//! bisection) are there to measure, off by default.
//!
//! A slide runs at β = 0 on its own servo (`ControllerParams::pivot_slide_rate_per_s`, 10 /s by
//! default, h's speed capped at `pivot_slide_speed_m_s`, 5 cm/s): on the tracking α servo's
//! 0.9 /s a slide of 1 cm took 5.9 s, and the two slides of a parking cycle about two thirds of
//! its time; with its own servo the benchmark completes 67 of 100 paths against 60 (README). Comparing a node with goals at its own s instead ranked nodes that
//! matched a goal's pose seconds of path before its s — where a turn then swings θ_R by tens of
//! degrees — best, and found plans for 11 of the benchmark's 55 failures against 24. A node within
//! 1.5 cm of a goal (the first 400), or the nearest yet, is tested by tracking, from itself and
//! from where the pivot to that goal's parameter takes it when that stays in H; the search ends at
//! the first test that clears, or when its expansions are spent and it has not got nearer a
//! goal over the last `ControllerParams::pivot_patience` of them (250 by default; at most four
//! times the expansions): a search still improving at 1000 goes on (deterministic: no wall
//! clock). On the benchmark that patience completes 71 of 100 paths against 70 at the same CPU,
//! and a patience of 1000 73 at 1.63× it (README).
//!
//! A search in an escape is bounded by the motion time the escape has left
//! ([`PivotBounds::max_motion_s`]: what is left of its budget, and of the run's limit after
//! tracking the rest of the path from the pinch): a child whose motion so far exceeds it cannot
//! begin a plan that fits, and is not kept, so the search spends its expansions on plans that
//! can run instead of returning one that cannot. A search that found no plan is not run again
//! for the same pinch from a start in the same cell with no more time (`PivotReport::repeated`).
//!
//! # Shortening a plan (measured, off by default)
//! `shorten` replaces the moves between two states of a plan found by one *join* (slide,
//! pivot to a turning point, slide, pivot to the later state's s) that reaches the later state
//! exactly in less motion time. On the benchmark's failures whose plans did not fit (trials 2,
//! 12, 36, 61, 99: 18–171 moves, 42–424 s) it saved 2–9 % on trial 2's plans and nothing on the
//! others: trial 2's and 61's plans turn θ_R by 85–110° with h ending within 1–2 cm of where it began, a few
//! degrees per parking cycle, and one join cannot turn more than a cycle does — the mismatch of
//! θ_R at the turning point has no root between states more
//! than a few cycles apart (README). `ControllerParams::pivot_shorten_joins` turns it on.

//! Not here: executing a plan (the controller does, `Controller::pivot_step`).

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashSet};

use nalgebra::Vector2;

use crate::model::geometry::Heading;
use crate::model::{rot, wrap_angle, Kinematics, Path, PathSegment, Pose2, Region};

/// Sub-step of a pivot whose H check is not proved for a whole path segment at once (s of path at
/// β = ±1): each step is exact ([`PivotStep`]); H is checked at its end and between its ends.
const PIVOT_STEP_S: f64 = 0.1;

/// How many times its `max_expansions` a search that is still improving may expand at most
/// ([`PivotBounds::patience`]).
const PATIENCE_CAP: usize = 4;

/// How far the heading of a parking cycle's end may lie from its cell's edges (rad) for the cycle
/// to be dropped before its pivot back is checked in H ([`PivotBounds::skip_seen_cycles`]).
const SKIP_MARGIN_RAD: f64 = 1e-7;

/// The least room the pivot's in-between checks are spaced for (m), when a pivot is checked with
/// less (or none): 50 µm.
const MIN_ROOM_M: f64 = 5e-5;

/// What a pivot allows for rounding when it skips a check that the clearance's Lipschitz bound,
/// or a step whose headings the interval bound (`Region::min_clearance_bound_over`), proves in H
/// (m): far above the 1e-17 m of the clearances' arithmetic.
const CLEARANCE_ROUNDING_M: f64 = 1e-12;

#[cfg(test)]
thread_local! {
    /// Steps whose checks [`PivotModel::step_leaves`] went through (the tests' count of the steps
    /// the interval bound did not prove).
    static STEPS_CHECKED: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    /// Clearances [`PivotModel::slide_places`] computed (the tests' count of the checks the
    /// Lipschitz bound did not prove).
    static SLIDE_CHECKS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// One step of a pivot on a path segment, in closed form. On a segment the sheet's flow per unit
/// of path parameter is constant: a translation v (a straight move) or a rotation at rate ω about
/// a fixed point r of the paper frame (an in-place turn, `r = J·v/ω`). With h held:
/// * straight, u = θ_R − ψ (ψ the direction of v): `du/ds = −|v|·sin u / 2a`, so
///   `tan(u/2)` decays as `exp(−|v|·s/2a)`;
/// * turn, u = θ_R − γ (γ the direction of h − r, ρ its length): `du/dφ = (ρ·cos u − 2a)/2a` with
///   `dφ = ω·ds`, so `t = tan(u/2)` obeys the Riccati equation `dt/dφ = A − B·t²`,
///   `A = (ρ − 2a)/4a`, `B = (ρ + 2a)/4a`.
///
/// Both are linear in the half-angle's (sin, cos) = (p, q), t = p/q: `(p, q)' = (−k/2·p, k/2·q)`
/// with k = |v|/2a, and `(p, q)' = ω·(A·q, B·p)`. A step of ds multiplies (p, q) by the constant
/// matrix `exp(ds·M)`, exact for any ds (its determinant is 1); the heading turns by twice the
/// angle between (q, p) before and after, which resolves turns of θ_R of less than 2π: a
/// straight's always are, and a turn's when it turns the sheet by less than π or h is 2a or
/// more from its centre ([`PivotStep::safe`]).
#[derive(Debug, Clone, Copy)]
struct PivotStep {
    /// `exp(ds·M)`, row-major.
    map: [f64; 4],
    /// (p, q) at the step's start heading: sin and cos of half of u.
    start: (f64, f64),
    /// (sin, cos) of the direction u is measured from (θ_R = that direction + u).
    base: (f64, f64),
    /// Whether the step turns θ_R by less than 2π for certain (the angle [`Self::apply`] returns
    /// is then the turn; otherwise it may be the turn less a multiple of 2π).
    safe: bool,
    /// The sheet's turn over the step (rad; 0 on a straight).
    sheet_turn: f64,
}

/// What a pivot's steps on one path segment share, from one heading with h held: the flow's
/// constants and the half angle and base direction of u ([`PivotStep`]), so that the steps of
/// several lengths from that heading each cost one map.
#[derive(Debug, Clone, Copy)]
struct PivotFrom {
    /// `k = |v|/2a` on a straight; on a turn the sheet's turn rate ω, `A·B` of the Riccati
    /// equation, and `A` and `B` ([`PivotStep`]).
    flow: PivotFlow,
    /// (p, q) at the start heading: sin and cos of half of u.
    start: (f64, f64),
    /// (sin, cos) of the direction u is measured from.
    base: (f64, f64),
}

/// The flow's constants of a [`PivotFrom`].
#[derive(Debug, Clone, Copy)]
enum PivotFlow {
    Straight { k: f64 },
    Turn { w: f64, ca: f64, cb: f64, rho: f64 },
}

impl PivotFrom {
    /// The steps from heading `theta` with h held, on a segment of flow terms `(v, w)`
    /// ([`PivotModel::flow_terms`]).
    fn new((v, w): (Vector2<f64>, f64), h: Vector2<f64>, theta: f64, a: f64) -> Self {
        let (flow, base) = if w == 0.0 {
            (
                PivotFlow::Straight {
                    k: v.norm() / (2.0 * a),
                },
                v,
            )
        } else {
            // The centre of the rotation: v + w·J·r = 0.
            let r = Vector2::new(-v.y, v.x) / w;
            let d = h - r;
            let rho = d.norm();
            let (ca, cb) = ((rho - 2.0 * a) / (4.0 * a), (rho + 2.0 * a) / (4.0 * a));
            (PivotFlow::Turn { w, ca, cb, rho }, d)
        };
        let (p, q) = (0.5 * (theta - base.y.atan2(base.x))).sin_cos();
        // h at a turn's centre has no direction from it: u from 0, as atan2(0, 0) gives.
        let n = base.norm();
        let base = if n > 0.0 {
            (base.y / n, base.x / n)
        } else {
            (0.0, 1.0)
        };
        Self {
            flow,
            start: (p, q),
            base,
        }
    }

    /// The step of `ds` of path from this heading.
    fn step(&self, a: f64, ds: f64) -> PivotStep {
        let (map, safe, sheet_turn) = match self.flow {
            PivotFlow::Straight { k } => {
                let e = (0.5 * k * ds).exp();
                // u = θ_R − ψ moves towards 0 without crossing ±π: any step is safe.
                ([1.0 / e, 0.0, 0.0, e], true, 0.0)
            }
            PivotFlow::Turn { w, ca, cb, rho } => {
                let lam = w * ds;
                let ab = ca * cb;
                let (c, sn) = if ab > 0.0 {
                    let m = ab.sqrt();
                    ((lam * m).cosh(), (lam * m).sinh() / m)
                } else if ab < 0.0 {
                    let m = (-ab).sqrt();
                    ((lam * m).cos(), (lam * m).sin() / m)
                } else {
                    (1.0, lam)
                };
                // Beyond 2a from the centre θ_R stays between two equilibria of the rate, less
                // than 2π apart, and nearer |du/dφ| ≤ (ρ + 2a)/2a < 2: either way |Δu| < 2π,
                // which the half angle's turn in (−π, π] resolves.
                let safe = rho >= 2.0 * a || lam.abs() < std::f64::consts::PI;
                ([c, sn * ca, sn * cb, c], safe, lam)
            }
        };
        PivotStep {
            map,
            start: self.start,
            base: self.base,
            sheet_turn,
            safe,
        }
    }
}

impl PivotStep {
    /// The heading `theta + turned` with its sine and cosine from the half angle `(p, q)` (up to
    /// scale) of u it was reached at: `cos u = (q² − p²)/(p² + q²)`, `sin u = 2pq/(p² + q²)`.
    fn heading(&self, (p, q): (f64, f64), theta: f64) -> Heading {
        let n = p * p + q * q;
        let (su, cu) = (2.0 * p * q / n, (q * q - p * p) / n);
        let (sb, cb) = self.base;
        Heading {
            angle: theta,
            sin: sb * cu + cb * su,
            cos: cb * cu - sb * su,
        }
    }

    /// (p, q) after one step from `(p, q)` (up to scale), and the angle θ_R turned over it.
    fn apply(&self, (p, q): (f64, f64)) -> ((f64, f64), f64) {
        let [m00, m01, m10, m11] = self.map;
        let (mut np, mut nq) = (m00 * p + m01 * q, m10 * p + m11 * q);
        // The angle below does not depend on the scale: rescaled only far from over- and
        // underflow.
        let big = np.abs().max(nq.abs());
        if !(1e-100..=1e100).contains(&big) {
            (np, nq) = (np / big, nq / big);
        }
        let turned = 2.0 * (q * np - p * nq).atan2(q * nq + p * np);
        ((np, nq), turned)
    }
}

/// The pivot model of one robot, sheet and path.
#[derive(Clone, Copy)]
pub struct PivotModel<'a> {
    /// The ideal no-slip model.
    pub kinematics: &'a Kinematics,
    /// The region H.
    pub region: &'a Region,
    /// The path.
    pub path: &'a Path,
}

/// The hand axle's midpoint h of a shape (paper frame, m).
pub(crate) fn hand_point(shape: &Pose2, a: f64) -> Vector2<f64> {
    shape.position() + a * Vector2::new(shape.theta.cos(), shape.theta.sin())
}

/// The shape whose hand axle's midpoint is `h` at heading `theta`.
pub(crate) fn shape_at(h: Vector2<f64>, theta: f64, a: f64) -> Pose2 {
    let c = h - a * Vector2::new(theta.cos(), theta.sin());
    Pose2::new(c.x, c.y, theta)
}

impl PivotModel<'_> {
    fn a(&self) -> f64 {
        self.kinematics.geometry().a
    }

    /// The velocity of the sheet's material at paper-frame point q per unit of path parameter, in
    /// the paper frame, on path segment `i`: `R(−θ_P)·p'_P + θ'_P·k×q`.
    pub(crate) fn flow(&self, i: usize, s: f64, q: Vector2<f64>) -> Vector2<f64> {
        let (paper, tan) = self.path.paper_pose_and_tangent_on(i, s);
        let v = rot(-paper.theta) * Vector2::new(tan.x, tan.y);
        v + tan.z * Vector2::new(-q.y, q.x)
    }

    /// The terms of [`Self::flow`] at s on path segment `i`: the sheet's translation per unit of
    /// path parameter in the paper frame, and its turn rate `θ'_P`.
    fn flow_terms(&self, i: usize, s: f64) -> (Vector2<f64>, f64) {
        let (paper, tan) = self.path.paper_pose_and_tangent_on(i, s);
        (rot(-paper.theta) * Vector2::new(tan.x, tan.y), tan.z)
    }

    /// `dθ_R/ds` with h held: the flow under the feet across the robot's heading over 2a.
    pub(crate) fn pivot_rate(&self, i: usize, s: f64, h: Vector2<f64>, theta: f64) -> f64 {
        let a = self.a();
        let (st, ct) = theta.sin_cos();
        let f = h - 2.0 * a * Vector2::new(ct, st);
        self.flow(i, s, f).dot(&Vector2::new(-st, ct)) / (2.0 * a)
    }

    /// The α that holds h still at rate β (eq. 8: h moves along x̂ at `(c/4)·α − ½·v·x̂` with v the
    /// sheet's flow per second, the same at every point of the robot's axis).
    pub(crate) fn hold_alpha(&self, i: usize, s: f64, shape: &Pose2, beta: f64) -> f64 {
        let (st, ct) = shape.theta.sin_cos();
        let along = self.flow(i, s, shape.position()).dot(&Vector2::new(ct, st))
            * (beta / self.path.duration());
        2.0 * along / self.kinematics.geometry().c
    }

    /// The α that holds h still at rate β, on the path segment that holds s (eq. 8: h moves along
    /// x̂ at `(c/4)·α − ½·v·x̂` with v the sheet's flow per second).
    pub fn holding_alpha(&self, s: f64, shape: &Pose2, beta: f64) -> f64 {
        self.hold_alpha(self.path.locate(s).0, s, shape, beta)
    }

    /// The segment a motion from s towards `s_to` is on (the side of a corner it leaves from).
    fn segment_towards(&self, s: f64, s_to: f64) -> usize {
        let eps = if s_to >= s { 1e-9 } else { -1e-9 };
        self.path.locate(s + eps).0
    }

    /// θ_R after a pivot from (h, θ, s) to `s_to` with h held, or `None` when a step of it leaves H
    /// or comes within `room` (m) of an edge. In closed form, checked in steps of at most
    /// [`PIVOT_STEP_S`] of path ([`Self::integrate`]).
    pub(crate) fn pivot(
        &self,
        h: Vector2<f64>,
        theta: f64,
        s: f64,
        s_to: f64,
        room: f64,
    ) -> Option<f64> {
        let (th, reached) = self.pivot_until(h, theta, s, s_to, room);
        ((reached - s_to).abs() <= 1e-12).then_some(th)
    }

    /// A pivot from (h, θ, s) towards `s_to` with h held, stopped before the first step that would
    /// leave H or come within `room` (m) of an edge: θ_R and s where it stopped (steps of at most
    /// [`PIVOT_STEP_S`] of path, each path segment with its own tangent).
    pub(crate) fn pivot_until(
        &self,
        h: Vector2<f64>,
        theta: f64,
        s: f64,
        s_to: f64,
        room: f64,
    ) -> (f64, f64) {
        self.integrate(h, theta, s, s_to, PIVOT_STEP_S, Some(room), true)
    }

    /// θ_R after a pivot from (h, θ, s) to `s_to` with h held, H not checked: where a pivot would
    /// take the heading (in closed form; `step_s` matters only to rounding).
    pub(crate) fn pivot_free(
        &self,
        h: Vector2<f64>,
        theta: f64,
        s: f64,
        s_to: f64,
        step_s: f64,
    ) -> f64 {
        self.integrate(h, theta, s, s_to, step_s, None, true).0
    }

    /// The pivot from (h, θ, s) towards `s_to` with h held, each path segment in closed form
    /// ([`PivotStep`]): in one map where no H check is asked or H is proved for every heading of
    /// the segment, else in steps of at most `step_s` of path; with `room`, stopped before the
    /// first step that would leave H or come within `room` (m) of an edge. θ_R and s where it
    /// stopped.
    ///
    /// A step's verdict is that of its checks ([`Self::step_leaves`]). With `fast`, the steps
    /// whose headings [`Region::min_clearance_bound_over`] proves keep the room are not checked:
    /// the steps are found by halving the segment's range of them (a range whose headings the
    /// bound proves is not cut further; a step's heading is one map from the segment's start),
    /// and only the single steps the bound does not prove are checked, in order. A whole segment
    /// the bound proves is crossed in one map. Without `fast`, every step is mapped from the one
    /// before and checked (a reference for the tests: the same stop, to rounding).
    #[allow(clippy::too_many_arguments)]
    fn integrate(
        &self,
        h: Vector2<f64>,
        theta: f64,
        s: f64,
        s_to: f64,
        step_s: f64,
        room: Option<f64>,
        fast: bool,
    ) -> (f64, f64) {
        let t_path = self.path.duration();
        let a = self.a();
        let (mut th, mut s_now) = (theta, s);
        // The heading with its sine and cosine, when H is checked.
        let mut hd = room.map(|_| Heading::new(theta));
        // The last heading H was checked at and its clearance ([`Self::step_leaves`]).
        let mut known: Option<(f64, f64)> = None;
        let dir = if s_to >= s { 1.0 } else { -1.0 };
        // Whether the bound proves every heading between two keeps r (less a margin of rounding).
        let keeps = |r: f64, from: Heading, to: Heading| {
            let floor = r + CLEARANCE_ROUNDING_M;
            self.region.min_clearance_bound_over(h, from, to, floor) >= floor
        };
        while dir * (s_to - s_now) > 1e-12 {
            let i = self.segment_towards(s_now, s_to);
            let br = self.path.s_breaks();
            let seg_end = if dir > 0.0 { br[i + 1] } else { br[i] };
            let end = if dir > 0.0 {
                s_to.min(seg_end)
            } else {
                s_to.max(seg_end)
            };
            // On a path segment the sheet's flow terms are constant, and the pivot has a closed
            // form ([`PivotStep`]): over the whole piece to `end` in one map when it cannot turn
            // θ_R by 2π or more (`safe`). θ_R is monotone on it (it never crosses an
            // equilibrium of the rate), so its headings are those between its two ends, and
            // those of any part of it between that part's ends.
            let terms = self.flow_terms(i, s_now);
            let from = PivotFrom::new(terms, h, th, a);
            let whole = from.step(a, end - s_now);
            // The segment's end heading, with its sine and cosine when H is checked.
            let th_end = whole.safe.then(|| {
                let (half, turned) = whole.apply(whole.start);
                (th + turned, room.map(|_| whole.heading(half, th + turned)))
            });
            if let Some((th_e, hd_e)) = th_end {
                let proved = match (room, hd, hd_e) {
                    (None, ..) => true,
                    (Some(r), Some(h0), Some(h1)) if fast => keeps(r, h0, h1),
                    _ => false,
                };
                if proved {
                    (th, s_now, hd) = (th_e, end, hd_e);
                    continue;
                }
            }
            // Steps that each turn the sheet by less than π are safe.
            let n = (((end - s_now).abs() * t_path) / step_s)
                .ceil()
                .max((whole.sheet_turn.abs() / 3.0).ceil())
                .max(1.0) as usize;
            let ds = (end - s_now) / n as f64;
            match (room, hd, th_end) {
                (Some(r), Some(h_start), Some((th_e, Some(h_end)))) if fast => {
                    // The heading after k steps, in one map from the segment's start.
                    let heading = |k: usize| {
                        let m = from.step(a, k as f64 * ds);
                        let (half, turned) = m.apply(m.start);
                        m.heading(half, th + turned)
                    };
                    // The steps in order, by halving the ranges the bound does not prove: a
                    // stack of ranges (k0, k1) of steps with their end headings, the earliest on
                    // top; a single step not proved is checked. The whole segment's range is
                    // known not proved (the bound was asked above).
                    // (On the call's stack: a range's halves are pushed in place of it, so at
                    // most one range per halving is held, ⌈log₂ n⌉ + 1 ≤ 65.)
                    let mut stack = [(0, n, h_start, h_end, false); 65];
                    let mut depth = 1;
                    while depth > 0 {
                        depth -= 1;
                        let (k0, k1, h0, h1, ask) = stack[depth];
                        if ask && keeps(r, h0, h1) {
                            continue;
                        }
                        if k1 - k0 == 1 {
                            if self.step_leaves(h, h0.angle, h1.angle, r, &mut known, true) {
                                return (h0.angle, s_now + k0 as f64 * ds);
                            }
                            continue;
                        }
                        let km = k0 + (k1 - k0) / 2;
                        let hm = heading(km);
                        stack[depth] = (km, k1, hm, h1, true);
                        stack[depth + 1] = (k0, km, h0, hm, true);
                        depth += 2;
                    }
                    (th, s_now, hd) = (th_e, end, Some(h_end));
                }
                _ => {
                    let step = from.step(a, ds);
                    let mut half = step.start;
                    let s0 = s_now;
                    for k in 0..n {
                        let (next_half, turned) = step.apply(half);
                        let next = th + turned;
                        if let Some(r) = room {
                            if self.step_leaves(h, th, next, r, &mut known, fast) {
                                return (th, s_now);
                            }
                            hd = Some(step.heading(next_half, next));
                        }
                        th = next;
                        half = next_half;
                        s_now = if k + 1 == n {
                            end
                        } else {
                            s0 + (k + 1) as f64 * ds
                        };
                    }
                }
            }
        }
        (th, s_now)
    }

    /// Whether one step of a pivot about `h`, from heading `th` to `next`, leaves H or comes
    /// within `r` (m) of an edge at one of its checks: H is checked at the step's end and between
    /// its ends, at headings close enough that no clearance can dip below 0 between two checks
    /// that keep `r`. With h held the robot turns about h, so a clearance changes at most at
    /// (a + lever)·|θ̇| (`Region::clearance_lever`), and checks at most r/2 of it apart leave at
    /// least 3r/4. (A fast turn, 22°/s and 2.2° a step, dipped 0.13 mm out of H between a step's
    /// two ends, which both kept r.)
    ///
    /// The clearance is Lipschitz in θ_R with that bound, so a check within (c − r)/rate of a
    /// heading of clearance c keeps r and is not computed (less a margin of rounding): `known`
    /// holds the last heading checked and its clearance. The checks computed, and so the
    /// verdict, are those of computing every one (which `skip` false does: a reference for the
    /// tests).
    fn step_leaves(
        &self,
        h: Vector2<f64>,
        th: f64,
        next: f64,
        r: f64,
        known: &mut Option<(f64, f64)>,
        skip: bool,
    ) -> bool {
        #[cfg(test)]
        STEPS_CHECKED.with(|c| c.set(c.get() + 1));
        let a = self.a();
        let rate = a + self.region.clearance_lever();
        let checks = (rate * (next - th).abs() / (0.5 * r.max(MIN_ROOM_M)))
            .ceil()
            .max(1.0) as usize;
        let span = (next - th).abs();
        let mut j = 1;
        while j <= checks {
            let at = th + (next - th) * j as f64 / checks as f64;
            if let Some((at0, c0)) = known.filter(|_| skip) {
                let reach = (c0 - r - CLEARANCE_ROUNDING_M) / rate;
                if (at - at0).abs() <= reach {
                    // The checks that keep r for certain form a run of j (the headings are
                    // monotone in j): jump to one short of its end as computed.
                    let ahead = (at0 - th) * (next - th).signum() + reach;
                    let run_end = (ahead / span * checks as f64).floor() - 1.0;
                    j = if run_end > j as f64 {
                        (run_end as usize).min(checks)
                    } else {
                        j
                    } + 1;
                    continue;
                }
            }
            let (sn, cs) = at.sin_cos();
            let centre = h - a * Vector2::new(cs, sn);
            let c = self
                .region
                .min_clearance_of(&Pose2::new(centre.x, centre.y, at), sn, cs);
            if c < r {
                return true;
            }
            *known = Some((at, c));
            j += 1;
        }
        false
    }

    /// The piece of LL' `shape` stands on, less `margin` (m) at each end: the lowest and highest
    /// slide along x̂ (m from the current centre), when it is not empty.
    pub(crate) fn piece(&self, shape: &Pose2, margin: f64) -> Option<(f64, f64)> {
        let seg = self.region.segment(shape)?;
        let (lo, hi) = (seg.t_max_end + margin, seg.t_min_end - margin);
        (hi > lo).then_some((lo, hi))
    }

    /// Whether a slide by `t` (m along x̂) from `shape` stays on its piece of LL' less `margin`
    /// (m), with `room` of clearance every millimetre on the way and at its end.
    pub(crate) fn slide_ok(&self, shape: &Pose2, t: f64, margin: f64, room: f64) -> bool {
        let Some((lo, hi)) = self.piece(shape, margin) else {
            return false;
        };
        if t < lo || t > hi {
            return false;
        }
        let u = Vector2::new(shape.theta.cos(), shape.theta.sin());
        let n = (t.abs() / 1e-3).ceil().max(1.0) as usize;
        (1..=n).all(|j| {
            let c = shape.position() + t * (j as f64 / n as f64) * u;
            self.region
                .min_clearance(&Pose2::new(c.x, c.y, shape.theta))
                >= room
        })
    }

    /// Places along x̂ (parameter t of LL', m from the current centre) a slide may go to on the piece
    /// of LL' the shape stands on: `count` evenly spread between the ends less `margin` (m), each
    /// with `room` of clearance there and every millimetre on the way. The current place (t = 0)
    /// is not among them.
    pub(crate) fn slide_places(
        &self,
        shape: &Pose2,
        count: usize,
        margin: f64,
        room: f64,
    ) -> Vec<f64> {
        let Some(seg) = self.region.segment(shape) else {
            return Vec::new();
        };
        let (lo, hi) = (seg.t_max_end + margin, seg.t_min_end - margin);
        if hi <= lo || count == 0 {
            return Vec::new();
        }
        let u = Vector2::new(shape.theta.cos(), shape.theta.sin());
        let at = |t: f64| {
            let c = shape.position() + t * u;
            Pose2::new(c.x, c.y, shape.theta)
        };
        // With θ_R held the clearance is 1-Lipschitz in the centre's position (every term of it
        // moves at most as fast as the centre does), so a check within c − room of a check of
        // clearance c keeps room and is not computed (less a margin of rounding): the verdict is
        // that of computing every check. The shape's own clearance starts every place's run.
        let here = (0.0, self.region.min_clearance(shape));
        let mut out = Vec::with_capacity(count);
        for k in 0..count {
            let t = if count == 1 {
                0.5 * (lo + hi)
            } else {
                lo + (hi - lo) * k as f64 / (count - 1) as f64
            };
            if t.abs() < 1e-3 {
                continue;
            }
            let n = (t.abs() / 1e-3).ceil() as usize;
            let mut known = here;
            let mut ok = true;
            let mut j = 1;
            while j <= n {
                let tj = t * j as f64 / n as f64;
                let reach = known.1 - room - CLEARANCE_ROUNDING_M;
                if (tj - known.0).abs() <= reach {
                    // The checks within reach form a run of j (|tj| grows with j): jump to one
                    // short of its end as computed.
                    let run_end = ((known.0.abs() + reach) / t.abs() * n as f64).floor() - 1.0;
                    j = if run_end > j as f64 {
                        (run_end as usize).min(n)
                    } else {
                        j
                    } + 1;
                    continue;
                }
                #[cfg(test)]
                SLIDE_CHECKS.with(|c| c.set(c.get() + 1));
                let c = self.region.min_clearance(&at(tj));
                if c < room || c.is_nan() {
                    ok = false;
                    break;
                }
                known = (tj, c);
                j += 1;
            }
            if ok {
                out.push(t);
            }
        }
        out
    }
}

/// One move of a pivot plan: slide h along x̂ to `hand` (paper frame, m), then pivot with h held
/// to path parameter `s_to` (no pivot when it is the slide's s). `theta_end` is θ_R the model
/// predicts at the end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PivotMove {
    /// Where h is slid to (paper frame, m).
    pub hand: Vector2<f64>,
    /// θ_R during the slide (rad).
    pub theta: f64,
    /// Path parameter the slide is made at.
    pub s_from: f64,
    /// Path parameter the pivot ends at.
    pub s_to: f64,
    /// θ_R the model predicts at the pivot's end (rad).
    pub theta_end: f64,
}

/// One goal: a shape pose at a path parameter from which tracking clears.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PivotGoal {
    /// Path parameter.
    pub(crate) s: f64,
    /// The shape pose x_R.
    pub(crate) pose: Pose2,
}

/// Bounds and weights of one planner search.
#[derive(Debug, Clone, PartialEq)]
pub struct PivotBounds {
    /// Nodes expanded before the search gives up (unless `patience` keeps it going).
    pub max_expansions: usize,
    /// Past `max_expansions`, the search goes on while its nearest distance to a goal improved
    /// within the last `patience` expansions, up to four times `max_expansions` (a search that
    /// never improved counts from expansion 0, so a patience above `max_expansions` runs it on).
    pub patience: usize,
    /// Places a slide may go to on LL' (besides staying).
    pub slide_places: usize,
    /// Pivot lengths tried either way (s of path at β = ±1).
    pub pivot_lengths_s: Vec<f64>,
    /// Pivot lengths of the parking cycles (slide, pivot out, slide, pivot back to the same s),
    /// either way (s of path).
    pub cycle_lengths_s: Vec<f64>,
    /// Pivot lengths of the parking cycles from a node farther than `far_m` from a goal (empty:
    /// `cycle_lengths_s` there too).
    pub far_cycle_lengths_s: Vec<f64>,
    /// Weighted distance to the nearest goal (m) beyond which `far_cycle_lengths_s` are used.
    pub far_m: f64,
    /// Places a cycle's slides may go to on LL' (besides staying).
    pub cycle_places: usize,
    /// Also the cycles whose second slide goes as far as the pivot back allows, either way: the
    /// largest slide found by bisection (this many halvings) between staying and the piece's end
    /// with the pivot back in H with the room (0: none).
    pub cycle_extreme_steps: usize,
    /// Repeated cycles: from a node, the cycles that move h furthest across x̂ either way per
    /// second of motion, and those that turn θ_R furthest either way (in a turn), are also
    /// repeated, the same slides along x̂ and the same pivots, as one child after each of these
    /// counts of cycles (empty: none).
    pub cycle_repeats: Vec<usize>,
    /// Lowest and highest path parameter the plan may visit.
    pub s_range: (f64, f64),
    /// Path parameters pivots may also end at (corners, turn middles), within `s_range`.
    pub marks: Vec<f64>,
    /// Clearance every wheel keeps on the model (m).
    pub room_m: f64,
    /// A node this near a goal (weighted, m) is tested by tracking.
    pub test_within_m: f64,
    /// Tracking tests before only the nearest-yet nodes are tested.
    pub max_tests: usize,
    /// Metres of rank per second of motion (the cost so far).
    pub time_weight_m_per_s: f64,
    /// Metres of distance per second of path between a node's s and a goal's.
    pub s_weight_m_per_s: f64,
    /// Cells of the deduplication: of h (m), of θ_R (rad) and of s (s of path).
    pub cell: (f64, f64, f64),
    /// Joins tried when a plan found is shortened (`shorten`; 0: plans are not shortened).
    pub shorten_joins: usize,
    /// The most motion time (s) a plan may take: a node whose motion so far exceeds it cannot
    /// begin a plan that fits, and is not kept (infinite: no bound).
    pub max_motion_s: f64,
    /// Whether a parking cycle whose end lies in a cell reached before is dropped before its
    /// pivot back is checked in H (the same search, for less work; off: every cycle is checked,
    /// a reference for the tests).
    pub skip_seen_cycles: bool,
}

/// What a planner search found.
#[derive(Debug, Clone, PartialEq)]
pub struct PivotReport {
    /// Path parameter the search started at.
    pub s_start: f64,
    /// Goal poses it steered towards.
    pub goals: usize,
    /// Whether a plan from whose end tracking clears was found.
    pub found: bool,
    /// Moves in the plan found.
    pub moves: usize,
    /// Motion time of the plan found (s): slides at their servo's pace plus pivots at β = ±1.
    pub motion_s: f64,
    /// Nodes expanded.
    pub expanded: usize,
    /// Distinct states reached in H with room.
    pub states: usize,
    /// Nodes tested by tracking.
    pub tests: usize,
    /// Weighted distance to the nearest goal (m): from the start, and the nearest any node came.
    pub start_distance_m: f64,
    /// The nearest any node came to a goal (weighted, m).
    pub best_distance_m: f64,
    /// Path parameters the plan spans (lowest, highest).
    pub s_span: (f64, f64),
    /// The goal nearest the start (weighted): how far its h is from the start's (m), its θ_R
    /// (rad) and its path parameter (s of path).
    pub start_goal: (f64, f64, f64),
    /// The fastest parking cycle from the start: h's motion across the start's heading per second
    /// of the cycle's motion (m/s).
    pub cycle_rate_m_per_s: f64,
    /// When no plan was found: the moves to the node that came nearest a goal (`best_distance_m`,
    /// judged where a pivot to the goal's path parameter takes it) and their motion time (s);
    /// empty when no node came nearer than the start.
    pub partial: Vec<PivotMove>,
    /// The motion time of `partial` (s).
    pub partial_motion_s: f64,
    /// The shape the search started from (`s_start` its path parameter).
    pub start_shape: Pose2,
    /// The pinch's path parameter the search escapes (NaN when not given).
    pub s_ref: f64,
    /// Children the expansions generated in H with the escapes' room (before the cells' dedup;
    /// without the parking cycles dropped unchecked, `seen_skipped`).
    pub children: usize,
    /// Parking cycles dropped before their pivot back was checked in H, their end in a cell
    /// reached before ([`PivotBounds::skip_seen_cycles`]; not in `children`, `dedup_dropped`,
    /// `h_refused` or `over_time`).
    pub seen_skipped: usize,
    /// Of those, the ones dropped because their cell was already reached.
    pub dedup_dropped: usize,
    /// Moves the expansions tried that H (with the room) refused: slides to places without room,
    /// pivots that stopped within a quarter second, cycles whose slide or pivot back left H.
    pub h_refused: usize,
    /// The expansion at which the nearest-yet distance last improved (0: never).
    pub best_at_expansion: usize,
    /// The most expansions between two improvements of the nearest-yet distance (from the
    /// search's start, and to where a plan was found): how long the search went without getting
    /// nearer.
    pub longest_stall: usize,
    /// The parking cycles from the start that stay in H with the escapes' room (a diagnostic of
    /// what bounds their reach).
    pub start_cycles: Vec<CycleSurvey>,
    /// The start's turn rate of θ_R with h held (rad per second of path at β = 1).
    pub start_turn_rate: f64,
    /// The length of the piece of LL' the start stands on (m; 0 when none).
    pub start_piece_m: f64,
    /// Whether this search ran on the second goal grid
    /// (`ControllerParams::pivot_fallback_goal_offsets`), after the first found no plan.
    pub fallback: bool,
    /// Whether this is the deep search's report (`ControllerParams::pivot_deep_expansions`),
    /// run after the searches before it found no plan (`ControllerParams::pivot_second_grid`
    /// says which).
    pub deep: bool,
    /// The plan as the search found it, before it was shortened: its moves and motion time (s)
    /// (the same as `moves` and `motion_s` when nothing was shortened).
    pub found_moves: usize,
    /// The motion time of the plan as found (s).
    pub found_motion_s: f64,
    /// Children not kept because their motion so far exceeded [`PivotBounds::max_motion_s`].
    pub over_time: usize,
    /// Whether the search was not run again: a search for a pinch within a cell's path time
    /// from a start within a cell (3 mm of each of h's coordinates, 2° of θ_R, 1 s of path) with
    /// at least as much time found no plan before (`Controller::fitting_pivot_search`); the rest
    /// of the report is that search's, but for its start and pinch (this one's) and its partial
    /// moves (none).
    pub repeated: bool,
    /// Wall time of each stage the search ran (s; 0 for a stage not run): the first goal grid,
    /// the second, the deep search on the first and on the second (goal poses included). A
    /// diagnostic of where planning time goes (`examples/escape_bench.rs`); never written to
    /// results.
    pub stage_wall_s: [f64; 4],
}

/// One parking cycle from a search's start: what it moves and what it costs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleSurvey {
    /// The first slide along the start's x̂ (m).
    pub first_slide_m: f64,
    /// The pivot out: path time (s, signed: + forward) and θ_R turned (rad).
    pub out_s: f64,
    /// θ_R turned by the pivot out (rad).
    pub out_turn_rad: f64,
    /// The second slide along the turned x̂ (m).
    pub second_slide_m: f64,
    /// The length of the piece of LL' the second slide runs on (m).
    pub second_piece_m: f64,
    /// h's net motion across the start's x̂ (m) and θ_R's net turn (rad).
    pub across_m: f64,
    /// θ_R's net turn (rad).
    pub turn_rad: f64,
    /// Motion time (s) and, of it, the slides' (s).
    pub time_s: f64,
    /// The slides' share of `time_s` (s).
    pub slide_s: f64,
}

impl PivotReport {
    /// A search from path parameter `s0` towards `goals` goal poses, `d0` (weighted, m) from the
    /// nearest, before anything is expanded.
    pub(crate) fn start(s0: f64, goals: usize, d0: f64) -> Self {
        PivotReport {
            s_start: s0,
            goals,
            found: false,
            moves: 0,
            motion_s: 0.0,
            expanded: 0,
            states: 0,
            tests: 0,
            start_distance_m: d0,
            best_distance_m: d0,
            s_span: (s0, s0),
            start_goal: (f64::NAN, f64::NAN, f64::NAN),
            cycle_rate_m_per_s: 0.0,
            partial: Vec::new(),
            partial_motion_s: 0.0,
            start_shape: Pose2::new(f64::NAN, f64::NAN, f64::NAN),
            s_ref: f64::NAN,
            children: 0,
            dedup_dropped: 0,
            seen_skipped: 0,
            h_refused: 0,
            best_at_expansion: 0,
            longest_stall: 0,
            start_cycles: Vec::new(),
            start_turn_rate: f64::NAN,
            start_piece_m: 0.0,
            fallback: false,
            deep: false,
            found_moves: 0,
            found_motion_s: 0.0,
            over_time: 0,
            repeated: false,
            stage_wall_s: [0.0; 4],
        }
    }
}

#[derive(Debug, Clone)]
struct Node {
    rank: f64,
    /// Weighted distance to the nearest goal (m), judged where a pivot to its s takes it.
    dist: f64,
    id: usize,
    hand: Vector2<f64>,
    theta: f64,
    s: f64,
    time: f64,
    /// The node's last move in the search's move arena (`Trail`), `None` at the root: each node
    /// keeps only the moves that reach it from its parent, so memory grows with the children made,
    /// not with their depth (a copy of every path from the root took 31 MB in one search).
    tail: Option<usize>,
}

/// Every move a search has made, each with the arena index of the move before it on its path.
#[derive(Default)]
struct Trail {
    steps: Vec<(Option<usize>, PivotMove)>,
}

impl Trail {
    /// Appends `added` after `tail`; the new tail.
    fn extend(&mut self, tail: Option<usize>, added: &[PivotMove]) -> Option<usize> {
        added.iter().fold(tail, |t, m| {
            self.steps.push((t, *m));
            Some(self.steps.len() - 1)
        })
    }

    /// The moves from the root to `tail`, in order.
    fn moves(&self, mut tail: Option<usize>) -> Vec<PivotMove> {
        let mut out = Vec::new();
        while let Some(i) = tail {
            let (before, m) = self.steps[i];
            out.push(m);
            tail = before;
        }
        out.reverse();
        out
    }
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
    /// The lowest rank first out of the max-heap; ties to the earliest made.
    fn cmp(&self, o: &Self) -> Ordering {
        o.rank.total_cmp(&self.rank).then(o.id.cmp(&self.id))
    }
}

/// Weighted distance (m) of a shape at s to the nearest goal: across the goal's g, 0.3 × along it
/// (tracking's servo moves the robot along g by itself), 3a per radian of θ_R, and `sw` per second
/// of path between s and the goal's.
fn nearest(goals: &[PivotGoal], shape: &Pose2, s: f64, a: f64, t_path: f64, sw: f64) -> f64 {
    let aimed: Vec<Aimed> = goals.iter().map(Aimed::new).collect();
    nearest_aimed(&aimed, shape, s, a, t_path, sw)
}

/// A goal with its heading's cosine and sine, taken once: the ranking measures every child against
/// every goal.
#[derive(Debug, Clone, Copy)]
struct Aimed {
    goal: PivotGoal,
    cos: f64,
    sin: f64,
}

impl Aimed {
    fn new(goal: &PivotGoal) -> Self {
        Self {
            goal: *goal,
            cos: goal.pose.theta.cos(),
            sin: goal.pose.theta.sin(),
        }
    }
}

/// [`nearest`] over goals with their headings' cosines and sines.
fn nearest_aimed(goals: &[Aimed], shape: &Pose2, s: f64, a: f64, t_path: f64, sw: f64) -> f64 {
    goals
        .iter()
        .map(
            |&Aimed {
                 goal: g,
                 cos: c,
                 sin: sn,
             }| {
                let dv = shape.position() - g.pose.position();
                let along = dv.x * c + dv.y * sn;
                let across = -dv.x * sn + dv.y * c;
                across.hypot(0.3 * along)
                    + 3.0 * a * wrap_angle(shape.theta - g.pose.theta).abs()
                    + sw * (s - g.s).abs() * t_path
            },
        )
        .fold(f64::INFINITY, f64::min)
}

/// A child of a node: the moves that reach it from the node, h, θ_R, s and the motion time so far.
type Child = (Vec<PivotMove>, Vector2<f64>, f64, f64, f64);

/// How near its place a slide ends (m): the controller ends a slide when h is this near its place
/// along x̂ (`Controller::pivot_step`).
pub(crate) const SLIDE_DONE_M: f64 = 5e-5;

/// The servo a plan's slides run on: h moves along x̂ at `rate`·(its distance to the place) (1/s),
/// at most `speed_m_s` (m/s; infinite: no cap).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SlideServo {
    /// The servo's rate (1/s): (c/4)·(α per metre of h's distance to its place).
    pub(crate) rate: f64,
    /// The most h moves along x̂ per second (m/s).
    pub(crate) speed_m_s: f64,
}

impl SlideServo {
    /// The time a slide of `dist` (m) takes: at the capped speed while `rate`·distance exceeds it,
    /// then exponentially to within [`SLIDE_DONE_M`], as the controller runs it.
    pub(crate) fn slide_time(&self, dist: f64) -> f64 {
        if dist <= SLIDE_DONE_M {
            return 0.0;
        }
        let rate = self.rate.max(1e-9);
        // Where the servo's speed falls below the cap.
        let knee = (self.speed_m_s / rate).max(SLIDE_DONE_M);
        if dist > knee {
            (dist - knee) / self.speed_m_s + (knee / SLIDE_DONE_M).ln() / rate
        } else {
            (dist / SLIDE_DONE_M).ln() / rate
        }
    }
}

/// Best-first search over slides and pivots from (shape, s) towards `goals`; `is_goal` says
/// whether tracking from a state clears. Returns the plan found and the report.
pub(crate) fn plan(
    model: &PivotModel<'_>,
    start: (Pose2, f64),
    goals: &[PivotGoal],
    bounds: &PivotBounds,
    servo_rate: SlideServo,
    track: impl Fn(Pose2, f64) -> bool,
) -> (Option<Vec<PivotMove>>, PivotReport) {
    let a = model.a();
    let t_path = model.path.duration();
    let (shape0, s0) = start;
    let d0 = nearest(goals, &shape0, s0, a, t_path, bounds.s_weight_m_per_s);
    let mut report = PivotReport::start(s0, goals.len(), d0);
    report.start_shape = shape0;
    if goals.is_empty() || bounds.max_motion_s <= 0.0 {
        return (None, report);
    }
    // The goals by path parameter: a node is judged by where a pivot to each goal's s would put it.
    let mut groups: Vec<(f64, Vec<Aimed>)> = Vec::new();
    for g in goals {
        match groups.iter_mut().find(|(m, _)| (*m - g.s).abs() < 1e-12) {
            Some((_, v)) => v.push(Aimed::new(g)),
            None => groups.push((g.s, vec![Aimed::new(g)])),
        }
    }
    let sw = bounds.s_weight_m_per_s;
    let projected = |hand: Vector2<f64>, th: f64, s: f64| {
        let mut best = (f64::INFINITY, s);
        for (m, gs) in &groups {
            let th_m = model.pivot_free(hand, th, s, *m, 1.0);
            let d = nearest_aimed(gs, &shape_at(hand, th_m, a), *m, a, t_path, 0.0)
                + sw * (s - m).abs() * t_path;
            if d < best.0 {
                best = (d, *m);
            }
        }
        best
    };
    let cell = |h: Vector2<f64>, th: f64, s: f64| {
        (
            (h.x / bounds.cell.0).round() as i64,
            (h.y / bounds.cell.0).round() as i64,
            (wrap_angle(th) / bounds.cell.1).round() as i64,
            (s * t_path / bounds.cell.2).round() as i64,
        )
    };
    let h0 = hand_point(&shape0, a);
    let mut seen = HashSet::new();
    seen.insert(cell(h0, shape0.theta, s0));
    let mut heap = BinaryHeap::new();
    let mut next_id = 0usize;
    let root = Node {
        rank: d0,
        dist: d0,
        id: 0,
        hand: h0,
        theta: shape0.theta,
        s: s0,
        time: 0.0,
        tail: None,
    };
    let mut trail = Trail::default();
    // How far the nearest goal is, and how fast the parking cycles move h across x̂ from here.
    if let Some(g) = goals.iter().min_by(|p, q| {
        let d = |g: &PivotGoal| nearest(&[*g], &shape0, s0, a, t_path, sw);
        d(p).total_cmp(&d(q))
    }) {
        report.start_goal = (
            (hand_point(&g.pose, a) - h0).norm(),
            wrap_angle(g.pose.theta - shape0.theta).abs(),
            (g.s - s0).abs() * t_path,
        );
    }
    let y0 = Vector2::new(-shape0.theta.sin(), shape0.theta.cos());
    let u0 = Vector2::new(shape0.theta.cos(), shape0.theta.sin());
    let root_children = expand(model, bounds, servo_rate, &root, None).0;
    report.cycle_rate_m_per_s = root_children
        .iter()
        .filter(|c| c.0.len() == 2 && c.4 > 0.0)
        .map(|c| (c.1 - h0).dot(&y0).abs() / c.4)
        .fold(0.0, f64::max);
    report.start_turn_rate =
        model.pivot_rate(model.segment_towards(s0, s0 + 1e-6), s0, h0, shape0.theta) / t_path;
    report.start_piece_m = model.piece(&shape0, 0.0).map_or(0.0, |(lo, hi)| hi - lo);
    report.start_cycles = root_children
        .iter()
        .filter(|c| {
            c.0.len() == 2 && (c.0[1].s_to - s0).abs() < 1e-12 && (c.0[0].s_to - s0).abs() > 0.0
        })
        .map(|c| {
            let (out, back) = (c.0[0], c.0[1]);
            let u1 = Vector2::new(out.theta_end.cos(), out.theta_end.sin());
            let pivots = 2.0 * (out.s_to - s0).abs() * t_path;
            CycleSurvey {
                first_slide_m: (out.hand - h0).dot(&u0),
                out_s: (out.s_to - s0) * t_path,
                out_turn_rad: wrap_angle(out.theta_end - shape0.theta),
                second_slide_m: (back.hand - out.hand).dot(&u1),
                second_piece_m: model
                    .piece(&shape_at(out.hand, out.theta_end, a), 0.0)
                    .map_or(0.0, |(lo, hi)| hi - lo),
                across_m: (c.1 - h0).dot(&y0),
                turn_rad: wrap_angle(c.2 - shape0.theta),
                time_s: c.4,
                slide_s: c.4 - pivots,
            }
        })
        .collect();
    // A negative time weight: that many times the start's fastest parking cycle's rate, so that
    // the rank is the motion time so far plus the distance left at that rate.
    let time_weight = if bounds.time_weight_m_per_s < 0.0 {
        -bounds.time_weight_m_per_s * report.cycle_rate_m_per_s
    } else {
        bounds.time_weight_m_per_s
    };
    heap.push(root);
    let mut best_d = d0;
    let finish = |mut report: PivotReport, moves: Vec<PivotMove>, time: f64| {
        report.found = true;
        report.longest_stall = report
            .longest_stall
            .max(report.expanded - report.best_at_expansion);
        report.partial.clear();
        report.partial_motion_s = 0.0;
        report.found_moves = moves.len();
        report.found_motion_s = time;
        let (moves, time) = match shorten(
            model,
            bounds,
            servo_rate,
            (h0, shape0.theta, s0),
            &moves,
            &track,
        ) {
            Some((m, t)) if t < time => (m, t),
            _ => (moves, time),
        };
        report.moves = moves.len();
        report.motion_s = time;
        let mut span = (s0, s0);
        for m in &moves {
            span = (span.0.min(m.s_to), span.1.max(m.s_to));
        }
        report.s_span = span;
        (Some(moves), report)
    };
    while let Some(node) = heap.pop() {
        if report.expanded >= bounds.max_expansions
            && (report.expanded >= PATIENCE_CAP * bounds.max_expansions
                || report.expanded - report.best_at_expansion >= bounds.patience)
        {
            break;
        }
        report.expanded += 1;
        // A cycle whose end's cell was reached before is dropped: its heading from the pivot
        // without H is within rounding of the checked one (one closed-form map per path segment
        // against steps of it; the hyperbolic map of a turn loses digits as e^(2λm), still far
        // below 1e-7 rad for the turns of a path), so it is skipped only when that margin keeps
        // the same cell.
        let reached = |h: Vector2<f64>, th: f64, s: f64| {
            let c = cell(h, th, s);
            c == cell(h, th - SKIP_MARGIN_RAD, s)
                && c == cell(h, th + SKIP_MARGIN_RAD, s)
                && seen.contains(&c)
        };
        let skip = bounds
            .skip_seen_cycles
            .then_some(&reached as &dyn Fn(Vector2<f64>, f64, f64) -> bool);
        let (children, refused, skipped) = expand(model, bounds, servo_rate, &node, skip);
        report.children += children.len();
        report.seen_skipped += skipped;
        report.h_refused += refused;
        for (added, hand, th, s, time) in children {
            // No plan through a node whose motion already exceeds the bound fits.
            if time > bounds.max_motion_s {
                report.over_time += 1;
                continue;
            }
            if !seen.insert(cell(hand, th, s)) {
                report.dedup_dropped += 1;
                continue;
            }
            report.states += 1;
            let shape = shape_at(hand, th, a);
            let (d, mark) = projected(hand, th, s);
            let tail = trail.extend(node.tail, &added);
            let improved = d < best_d;
            if improved {
                best_d = d;
                report.longest_stall = report
                    .longest_stall
                    .max(report.expanded - report.best_at_expansion);
                report.best_at_expansion = report.expanded;
                report.best_distance_m = d;
                report.partial = trail.moves(tail);
                report.partial_motion_s = time;
            }
            if (d <= bounds.test_within_m && report.tests < bounds.max_tests) || improved {
                report.tests += 1;
                if track(shape, s) {
                    return finish(report, trail.moves(tail), time);
                }
                // And from where a pivot to the nearest goal's s takes it, when that stays in H.
                if (mark - s).abs() * t_path > 1e-6
                    && time + (mark - s).abs() * t_path <= bounds.max_motion_s
                {
                    let (th_m, reached) = model.pivot_until(hand, th, s, mark, bounds.room_m);
                    if (reached - mark).abs() <= 1e-12 {
                        report.tests += 1;
                        if track(shape_at(hand, th_m, a), mark) {
                            let mut moves = trail.moves(tail);
                            moves.push(PivotMove {
                                hand,
                                theta: th,
                                s_from: s,
                                s_to: mark,
                                theta_end: th_m,
                            });
                            return finish(report, moves, time + (mark - s).abs() * t_path);
                        }
                    }
                }
            }
            next_id += 1;
            heap.push(Node {
                rank: d + time_weight * time,
                dist: d,
                id: next_id,
                hand,
                theta: th,
                s,
                time,
                tail,
            });
        }
    }
    report.longest_stall = report
        .longest_stall
        .max(report.expanded - report.best_at_expansion);
    (None, report)
}

/// The children of a node: every slide, pivot and parking cycle from it that stays in H with the
/// escapes' room, each with the moves that reach it from the node, its state and the motion time
/// so far; and how many moves tried H refused (pivots stopped within a quarter second, a cycle's
/// second slide or pivot back out of H), and how many cycles `seen` dropped unchecked.
///
/// `seen` (when given) tells whether a state's cell was certainly reached before: a parking cycle
/// ends at the node's s, at the h its second slide gives and at the heading its pivot back takes
/// with or without H, so one whose end is in such a cell is not checked in H at all — the search
/// would drop it either way. Without repeated cycles only (they are built from every cycle).
fn expand(
    model: &PivotModel<'_>,
    bounds: &PivotBounds,
    servo_rate: SlideServo,
    node: &Node,
    seen: Option<&dyn Fn(Vector2<f64>, f64, f64) -> bool>,
) -> (Vec<Child>, usize, usize) {
    let seen = seen.filter(|_| bounds.cycle_repeats.is_empty());
    let mut skipped = 0usize;
    let mut refused = 0usize;
    let a = model.a();
    let t_path = model.path.duration();
    let margin = 5e-4_f64.max(bounds.room_m);
    let shape = shape_at(node.hand, node.theta, a);
    let u = Vector2::new(node.theta.cos(), node.theta.sin());
    let mut places = vec![0.0];
    places.extend(model.slide_places(&shape, bounds.slide_places, margin, bounds.room_m));
    // Pivot ends: ± each length, and the marks, within range.
    let mut ends: Vec<f64> = Vec::new();
    for &l in &bounds.pivot_lengths_s {
        for dir in [-1.0, 1.0] {
            let e = node.s + dir * l / t_path;
            if e >= bounds.s_range.0 && e <= bounds.s_range.1 {
                ends.push(e);
            }
        }
    }
    for &m in &bounds.marks {
        if (m - node.s).abs() * t_path > 0.25 && m >= bounds.s_range.0 && m <= bounds.s_range.1 {
            ends.push(m);
        }
    }
    // Each child: the moves that reach it, its state and the motion time so far.
    let mut children: Vec<Child> = Vec::new();
    for &t in &places {
        let hand = node.hand + t * u;
        let slid = node.time + servo_rate.slide_time(t.abs());
        // A slide alone (at the node's s), then each pivot from there.
        if t != 0.0 {
            children.push((
                vec![PivotMove {
                    hand,
                    theta: node.theta,
                    s_from: node.s,
                    s_to: node.s,
                    theta_end: node.theta,
                }],
                hand,
                node.theta,
                node.s,
                slid,
            ));
        }
        for &e in &ends {
            // A pivot that would leave H stops short of it; one that moved less than a quarter
            // second of path is no move.
            let (th, reached) = model.pivot_until(hand, node.theta, node.s, e, bounds.room_m);
            if (reached - node.s).abs() * t_path >= 0.25 {
                children.push((
                    vec![PivotMove {
                        hand,
                        theta: node.theta,
                        s_from: node.s,
                        s_to: reached,
                        theta_end: th,
                    }],
                    hand,
                    th,
                    reached,
                    slid + (reached - node.s).abs() * t_path,
                ));
            } else {
                refused += 1;
            }
        }
    }
    // Parking cycles: slide, pivot out, slide, pivot back to the node's s. On a straight move θ_R
    // comes back to where it was and h has moved across x̂ by about the second slide times the
    // angle turned; in a turn θ_R also changes, by the angle times the two slides' difference
    // along x̂ over 2a.
    let mut cycle_places = vec![0.0];
    cycle_places.extend(model.slide_places(&shape, bounds.cycle_places, margin, bounds.room_m));
    let y = Vector2::new(-node.theta.sin(), node.theta.cos());
    let mut cycles: Vec<Cycle> = Vec::new();
    for &t1 in &cycle_places {
        let hand1 = node.hand + t1 * u;
        let slid1 = node.time + servo_rate.slide_time(t1.abs());
        let lengths = if !bounds.far_cycle_lengths_s.is_empty() && node.dist > bounds.far_m {
            &bounds.far_cycle_lengths_s
        } else {
            &bounds.cycle_lengths_s
        };
        for &l in lengths {
            for dir in [-1.0, 1.0] {
                let e = (node.s + dir * l / t_path).clamp(bounds.s_range.0, bounds.s_range.1);
                let (th1, r1) = model.pivot_until(hand1, node.theta, node.s, e, bounds.room_m);
                if (r1 - node.s).abs() * t_path < 0.25 {
                    refused += 1;
                    continue;
                }
                let out = PivotMove {
                    hand: hand1,
                    theta: node.theta,
                    s_from: node.s,
                    s_to: r1,
                    theta_end: th1,
                };
                let mid = shape_at(hand1, th1, a);
                let u1 = Vector2::new(th1.cos(), th1.sin());
                let time1 = slid1 + (r1 - node.s).abs() * t_path;
                let mut seconds =
                    model.slide_places(&mid, bounds.cycle_places, margin, bounds.room_m);
                if bounds.cycle_extreme_steps > 0 {
                    seconds.extend(extreme_slides(
                        model,
                        &mid,
                        (hand1, th1, r1, node.s),
                        margin,
                        bounds.room_m,
                        bounds.cycle_extreme_steps,
                    ));
                }
                for t2 in seconds {
                    let hand2 = hand1 + t2 * u1;
                    if let Some(seen) = seen {
                        let free = model.pivot_free(hand2, th1, r1, node.s, PIVOT_STEP_S);
                        if seen(hand2, free, node.s) {
                            skipped += 1;
                            continue;
                        }
                    }
                    let Some(th2) = model.pivot(hand2, th1, r1, node.s, bounds.room_m) else {
                        refused += 1;
                        continue;
                    };
                    let back = PivotMove {
                        hand: hand2,
                        theta: th1,
                        s_from: r1,
                        s_to: node.s,
                        theta_end: th2,
                    };
                    let time =
                        time1 + servo_rate.slide_time(t2.abs()) + (r1 - node.s).abs() * t_path;
                    children.push((vec![out, back], hand2, th2, node.s, time));
                    let fraction = |x: &Pose2, t: f64| {
                        model
                            .piece(x, margin)
                            .map_or(0.5, |(lo, hi)| (t - lo) / (hi - lo))
                    };
                    cycles.push(Cycle {
                        f1: (t1 != 0.0).then(|| fraction(&shape, t1)),
                        s_out: r1,
                        f2: fraction(&mid, t2),
                        across: (hand2 - node.hand).dot(&y),
                        turn: wrap_angle(th2 - node.theta),
                        time: time - node.time,
                    });
                }
            }
        }
    }
    if !bounds.cycle_repeats.is_empty() {
        children.extend(repeated_cycles(
            model, bounds, servo_rate, node, &cycles, margin,
        ));
    }
    (children, refused, skipped)
}

/// The second slides of a parking cycle that go furthest either way along x̂ at `mid` (the
/// shape after the pivot out: h, θ_R, its s and the node's s to pivot back to) with the slide and
/// the pivot back in H with `room`: bisection over `steps` halvings between staying (t = 0) and
/// the end of the piece of LL' less `margin`, each kept when it is at least 1 mm.
fn extreme_slides(
    model: &PivotModel<'_>,
    mid: &Pose2,
    (hand1, th1, r1, s_back): (Vector2<f64>, f64, f64, f64),
    margin: f64,
    room: f64,
    steps: usize,
) -> Vec<f64> {
    let Some((lo, hi)) = model.piece(mid, margin) else {
        return Vec::new();
    };
    let u1 = Vector2::new(th1.cos(), th1.sin());
    let ok = |t: f64| {
        model.slide_ok(mid, t, margin, room)
            && model.pivot(hand1 + t * u1, th1, r1, s_back, room).is_some()
    };
    let mut out = Vec::new();
    for end in [lo, hi] {
        if end.abs() < 1e-3 {
            continue;
        }
        let t = if ok(end) {
            end
        } else {
            let (mut good, mut bad) = (0.0, end);
            for _ in 0..steps {
                let m = 0.5 * (good + bad);
                if ok(m) {
                    good = m;
                } else {
                    bad = m;
                }
            }
            good
        };
        if t.abs() >= 1e-3 {
            out.push(t);
        }
    }
    out
}

/// One parking cycle from a node, by its parameters: where the first slide goes, as a fraction
/// of the piece of LL' (less the margin) from its L_max end (`None`: no slide), the pivot's far
/// end (path parameter), where the second slide goes there (the same kind of fraction); what it
/// did: h across the node's ŷ (m), θ_R turned (rad), motion time (s).
#[derive(Debug, Clone, Copy)]
struct Cycle {
    f1: Option<f64>,
    s_out: f64,
    f2: f64,
    across: f64,
    turn: f64,
    time: f64,
}

/// The repeated cycles of a node ([`PivotBounds::cycle_repeats`]): each of the cycles that move h
/// furthest across x̂ either way per second of motion, and that turn θ_R furthest either way per
/// second (when by half a degree or more), run again from where it ended — slides to the same
/// places of the piece of LL' then, the same pivot out and back to the node's s — each step checked in H with
/// the escapes' room; a child after each count in `cycle_repeats`, until a cycle fails.
fn repeated_cycles(
    model: &PivotModel<'_>,
    bounds: &PivotBounds,
    servo_rate: SlideServo,
    node: &Node,
    cycles: &[Cycle],
    margin: f64,
) -> Vec<Child> {
    let a = model.a();
    let t_path = model.path.duration();
    let best = |key: &dyn Fn(&Cycle) -> f64| {
        cycles
            .iter()
            .filter(|c| c.time > 0.0 && key(c) > 0.0)
            .max_by(|p, q| (key(p) / p.time).total_cmp(&(key(q) / q.time)))
            .copied()
    };
    let min_turn = 0.5f64.to_radians();
    let mut picked: Vec<Cycle> = Vec::new();
    for c in [
        best(&|c: &Cycle| c.across),
        best(&|c: &Cycle| -c.across),
        best(&|c: &Cycle| c.turn - min_turn),
        best(&|c: &Cycle| -c.turn - min_turn),
    ]
    .into_iter()
    .flatten()
    {
        if !picked
            .iter()
            .any(|p| p.f1 == c.f1 && p.s_out == c.s_out && p.f2 == c.f2)
        {
            picked.push(c);
        }
    }
    let most = bounds.cycle_repeats.iter().copied().max().unwrap_or(0);
    let mut out = Vec::new();
    for c in picked {
        let (mut hand, mut th, mut time) = (node.hand, node.theta, node.time);
        let mut moves: Vec<PivotMove> = Vec::new();
        // Clamped: `lo + 1.0·(hi − lo)` can round an ulp beyond hi, and `slide_ok` refuses it.
        let place = |x: &Pose2, f: f64| {
            model
                .piece(x, margin)
                .map(|(lo, hi)| (lo + f * (hi - lo)).clamp(lo, hi))
        };
        for k in 1..=most {
            let shape = shape_at(hand, th, a);
            let t1 = match c.f1 {
                None => 0.0,
                Some(f) => match place(&shape, f) {
                    Some(t) => t,
                    None => break,
                },
            };
            if t1 != 0.0 && !model.slide_ok(&shape, t1, margin, bounds.room_m) {
                break;
            }
            let hand1 = hand + t1 * Vector2::new(th.cos(), th.sin());
            let Some(th1) = model.pivot(hand1, th, node.s, c.s_out, bounds.room_m) else {
                break;
            };
            let mid = shape_at(hand1, th1, a);
            let Some(t2) = place(&mid, c.f2) else {
                break;
            };
            if !model.slide_ok(&mid, t2, margin, bounds.room_m) {
                break;
            }
            let hand2 = hand1 + t2 * Vector2::new(th1.cos(), th1.sin());
            let Some(th2) = model.pivot(hand2, th1, c.s_out, node.s, bounds.room_m) else {
                break;
            };
            moves.push(PivotMove {
                hand: hand1,
                theta: th,
                s_from: node.s,
                s_to: c.s_out,
                theta_end: th1,
            });
            moves.push(PivotMove {
                hand: hand2,
                theta: th1,
                s_from: c.s_out,
                s_to: node.s,
                theta_end: th2,
            });
            time += servo_rate.slide_time(t1.abs())
                + servo_rate.slide_time(t2.abs())
                + 2.0 * (c.s_out - node.s).abs() * t_path;
            (hand, th) = (hand2, th2);
            if k > 1 && bounds.cycle_repeats.contains(&k) {
                out.push((moves.clone(), hand, th, node.s, time));
            }
        }
    }
    out
}

/// A state of a plan: h (paper frame, m), θ_R (rad) and s.
type PlanState = (Vector2<f64>, f64, f64);

/// Step of the pivots while a join's intermediate s is sought, H not checked (s of path; the
/// pivots are in closed form, so it matters only to rounding): the join found is then checked at
/// [`PIVOT_STEP_S`].
const JOIN_SCAN_STEP_S: f64 = 1.0;

/// Joins tried from one state of a plan, to the farthest later states first.
const JOINS_PER_STATE: usize = 8;

/// How far (s of path) beyond the two states' path parameters a join's turning point is sought.
const JOIN_REACH_S: f64 = 8.0;

/// A shorter plan with the same end ([`PivotBounds::shorten_joins`]): from each state of the plan
/// the farthest later state (after at least two moves) that one *join* reaches in less motion time
/// replaces the moves between them. A join is one parking-cycle-like pair of moves — slide along
/// x̂ by t₁, pivot with h held to an intermediate s_m, slide along the new x̂ by t₂, pivot with h
/// held to the later state's s — whose end is that state's h exactly and its θ_R to 1e-9 rad: θ_R
/// at s_m is where the later state's pivot back from s_m must start (integrated backwards from it
/// with h at its place), the two slides are where the line of the first slide meets the line of
/// the second, and s_m is the root of the mismatch of θ_R at s_m between the two, scanned over a
/// second of path and refined by bisection. Every join is checked on the model like every move of
/// the search (slides each millimetre, pivots at [`PIVOT_STEP_S`], in H with the escapes' room);
/// the shortened plan is then replayed from the start (each slide along the replayed x̂ to its
/// place's projection) with the same checks and kept only when tracking from its end clears
/// (`track`) and it is shorter. At most `shorten_joins` joins are tried. Returns the plan and its
/// motion time, or `None` when nothing shorter was found.
pub(crate) fn shorten(
    model: &PivotModel<'_>,
    bounds: &PivotBounds,
    servo: SlideServo,
    start: PlanState,
    moves: &[PivotMove],
    track: &impl Fn(Pose2, f64) -> bool,
) -> Option<(Vec<PivotMove>, f64)> {
    if bounds.shorten_joins == 0 || moves.len() < 2 {
        return None;
    }
    let t_path = model.path.duration();
    let margin = 5e-4_f64.max(bounds.room_m);
    // The states of the plan and the motion time to each.
    let mut states: Vec<PlanState> = vec![start];
    let mut times = vec![0.0];
    for m in moves {
        let (h, _, s) = *states.last().expect("a start");
        let t = times.last().expect("a start")
            + servo.slide_time((m.hand - h).norm())
            + (m.s_to - s).abs() * t_path;
        states.push((m.hand, m.theta_end, m.s_to));
        times.push(t);
    }
    let n = moves.len();
    let mut out: Vec<PivotMove> = Vec::new();
    let mut joins = 0usize;
    let mut joined = false;
    let mut i = 0usize;
    // Where the last join ended: the state the next move starts from.
    let mut here = start;
    while i < n {
        let mut next = None;
        let mut tried = 0usize;
        for j in ((i + 2)..=n).rev() {
            if joins >= bounds.shorten_joins || tried >= JOINS_PER_STATE {
                break;
            }
            let (hb, thb, sb) = states[j];
            // A join turns θ_R by tens of degrees at most and slides along LL' (centimetres).
            if wrap_angle(thb - here.1).abs() > 0.6 || (hb - here.0).norm() > 0.08 {
                continue;
            }
            let saved = times[j] - times[i];
            // Its pivots alone take at least the path time between the states.
            if (sb - here.2).abs() * t_path + 0.5 >= saved {
                continue;
            }
            joins += 1;
            tried += 1;
            if let Some((pair, t)) = join(model, bounds, servo, margin, here, states[j]) {
                if t + 0.5 < saved {
                    next = Some((j, pair));
                    break;
                }
            }
        }
        match next {
            Some((j, pair)) => {
                here = (pair[1].hand, pair[1].theta_end, pair[1].s_to);
                out.extend(pair);
                i = j;
                joined = true;
            }
            None => {
                let m = moves[i];
                out.push(m);
                here = (m.hand, m.theta_end, m.s_to);
                i += 1;
            }
        }
    }
    if !joined {
        return None;
    }
    let end = out.last().expect("moves");
    let time = plan_motion(servo, t_path, start, &out);
    track(shape_at(end.hand, end.theta_end, model.a()), end.s_to).then_some((out, time))
}

/// The motion time of `moves` from `start` (s): slides at the servo's pace, pivots at β = ±1.
fn plan_motion(servo: SlideServo, t_path: f64, start: PlanState, moves: &[PivotMove]) -> f64 {
    let (mut h, mut s) = (start.0, start.2);
    let mut time = 0.0;
    for m in moves {
        time += servo.slide_time((m.hand - h).norm()) + (m.s_to - s).abs() * t_path;
        (h, s) = (m.hand, m.s_to);
    }
    time
}

/// One join from state `a` to state `b` ([`shorten`]): the two moves and their motion time, or
/// `None` when no turning point s_m gives one that stays in H with the room.
fn join(
    model: &PivotModel<'_>,
    bounds: &PivotBounds,
    servo: SlideServo,
    margin: f64,
    a: PlanState,
    b: PlanState,
) -> Option<([PivotMove; 2], f64)> {
    let (ha, tha, sa) = a;
    let (hb, thb, sb) = b;
    let t_path = model.path.duration();
    let len = model.a();
    let ua = Vector2::new(tha.cos(), tha.sin());
    let cross = |p: Vector2<f64>, q: Vector2<f64>| p.x * q.y - p.y * q.x;
    // At turning point sm: the slides t1 (from a along its x̂) and t2 (along x̂ at sm) and the
    // mismatch of θ_R at sm between the pivot out from a's line and the pivot back to b.
    let at = |sm: f64, step: f64| -> Option<(f64, f64, f64, f64)> {
        let th1_back = model.pivot_free(hb, thb, sb, sm, step);
        let u1 = Vector2::new(th1_back.cos(), th1_back.sin());
        let det = cross(ua, u1);
        if det.abs() < 2f64.to_radians().sin() {
            return None;
        }
        let d = hb - ha;
        let t1 = cross(d, u1) / det;
        let t2 = cross(ua, d) / det;
        if t1.abs() > 0.1 || t2.abs() > 0.1 {
            return None;
        }
        let th1 = model.pivot_free(ha + t1 * ua, tha, sa, sm, step);
        Some((wrap_angle(th1 - th1_back), t1, t2, th1_back))
    };
    let (lo, hi) = (
        (sa.min(sb) - JOIN_REACH_S / t_path).max(bounds.s_range.0),
        (sa.max(sb) + JOIN_REACH_S / t_path).min(bounds.s_range.1),
    );
    let n = (((hi - lo) * t_path).ceil() as usize).max(1);
    let grid: Vec<f64> = (0..=n)
        .map(|k| lo + (hi - lo) * k as f64 / n as f64)
        .collect();
    let vals: Vec<Option<(f64, f64, f64, f64)>> =
        grid.iter().map(|&sm| at(sm, JOIN_SCAN_STEP_S)).collect();
    let mut best: Option<([PivotMove; 2], f64)> = None;
    // Roots: between grid points where the mismatch changes sign, and at grid points where it
    // vanishes (on a straight move θ_R's course does not depend on h, so the mismatch is zero at
    // every turning point between two states of the same θ_R and s).
    let mut brackets: Vec<(f64, f64, f64)> = Vec::new();
    for k in 0..grid.len() {
        if let Some(f) = vals[k] {
            if f.0.abs() < 1e-9 {
                brackets.push((grid[k], grid[k], f.0));
                continue;
            }
        }
        if k + 1 == grid.len() {
            continue;
        }
        let (Some(f0), Some(f1)) = (vals[k], vals[k + 1]) else {
            continue;
        };
        if f0.0.signum() == f1.0.signum() || (f0.0 - f1.0).abs() > 0.5 {
            continue;
        }
        brackets.push((grid[k], grid[k + 1], f0.0));
    }
    for (l0, r0, f0) in brackets {
        // Bisection at the checking step.
        let (mut l, mut r, mut fl) = (l0, r0, f0);
        let mut root = None;
        if l0 == r0 {
            root = at(l0, PIVOT_STEP_S).map(|f| (l0, f));
        }
        for _ in 0..if l0 == r0 { 0 } else { 40 } {
            let m = 0.5 * (l + r);
            let Some(fm) = at(m, PIVOT_STEP_S) else {
                break;
            };
            root = Some((m, fm));
            if fm.0.abs() < 1e-10 {
                break;
            }
            if fm.0.signum() == fl.signum() {
                (l, fl) = (m, fm.0);
            } else {
                r = m;
            }
        }
        let Some((sm, (f, t1, t2, _))) = root else {
            continue;
        };
        if f.abs() > 1e-8 {
            continue;
        }
        let time = servo.slide_time(t1.abs())
            + servo.slide_time(t2.abs())
            + ((sm - sa).abs() + (sb - sm).abs()) * t_path;
        if best.as_ref().is_some_and(|(_, t)| *t <= time) {
            continue;
        }
        // Checked on the model as a search's moves are.
        let shape_a = shape_at(ha, tha, len);
        if t1.abs() > SLIDE_DONE_M && !model.slide_ok(&shape_a, t1, margin, bounds.room_m) {
            continue;
        }
        let h1 = ha + t1 * ua;
        let Some(th1) = model.pivot(h1, tha, sa, sm, bounds.room_m) else {
            continue;
        };
        let mid = shape_at(h1, th1, len);
        if t2.abs() > SLIDE_DONE_M && !model.slide_ok(&mid, t2, margin, bounds.room_m) {
            continue;
        }
        let h2 = h1 + t2 * Vector2::new(th1.cos(), th1.sin());
        let Some(th2) = model.pivot(h2, th1, sm, sb, bounds.room_m) else {
            continue;
        };
        if (h2 - hb).norm() > 1e-9 || wrap_angle(th2 - thb).abs() > 1e-8 {
            continue;
        }
        best = Some((
            [
                PivotMove {
                    hand: h1,
                    theta: tha,
                    s_from: sa,
                    s_to: sm,
                    theta_end: th1,
                },
                PivotMove {
                    hand: h2,
                    theta: th1,
                    s_from: sm,
                    s_to: sb,
                    theta_end: th2,
                },
            ],
            time,
        ));
    }
    best
}

/// The corners of the path and the middles of its turns within `range` (path parameter).
pub(crate) fn marks_in(path: &Path, range: (f64, f64)) -> Vec<f64> {
    let br = path.s_breaks();
    let mut marks: Vec<f64> = br.to_vec();
    for (k, seg) in path.segments().iter().enumerate() {
        if matches!(seg, PathSegment::Turn { .. }) {
            marks.push(0.5 * (br[k] + br[k + 1]));
        }
    }
    marks.retain(|&m| m >= range.0 - 1e-12 && m <= range.1 + 1e-12);
    marks.sort_by(f64::total_cmp);
    marks.dedup();
    marks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::predict::Predictor;
    use crate::model::{RobotGeometry, Sheet};
    use nalgebra::Vector2;

    #[test]
    fn a_slide_takes_the_time_its_capped_servo_takes_to_come_within_the_end() {
        // h's distance d to its place under the servo: ḋ = −min(rate·d, cap), integrated finely
        // until d ≤ SLIDE_DONE_M; uncapped, the exponential's ln(d/SLIDE_DONE_M)/rate.
        for (rate, cap) in [
            (0.9, f64::INFINITY),
            (10.0, 0.05),
            (10.0, 0.01),
            (18.0, 0.002),
        ] {
            let servo = SlideServo {
                rate,
                speed_m_s: cap,
            };
            for dist in [2e-5, 3e-4, 4e-3, 0.02, 0.08] {
                let (mut d, mut t, h) = (dist, 0.0, 1e-5);
                while d > SLIDE_DONE_M {
                    let v = |d: f64| (rate * d).min(cap);
                    let k1 = v(d);
                    let k2 = v(d - 0.5 * h * k1);
                    let k3 = v(d - 0.5 * h * k2);
                    let k4 = v(d - h * k3);
                    d -= h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0;
                    t += h;
                }
                let expected = servo.slide_time(dist);
                assert!(
                    (t - expected).abs() <= 2.0 * h + 1e-3 * expected,
                    "rate {rate}, cap {cap}, {dist} m: {t} s integrated, {expected} s"
                );
            }
        }
    }

    #[test]
    fn skipping_the_steps_and_checks_the_bounds_prove_gives_every_pivot_the_same_end() {
        // Pivots from random states near H's edges, on a path with a turn, checked at every step
        // and every in-between heading, and with the steps the interval bound proves and the
        // checks the Lipschitz bound proves skipped: the same end, to rounding (a step's heading
        // is one map from its segment's start rather than one from the step before), and many
        // of them stopped at an edge (so the verdicts compared are not all "stays"). And no
        // heading the fast pivot crosses, sampled finely, is out of H with the room less what
        // the checks' spacing allows (3/4 of it).
        use rand::{Rng, SeedableRng};
        let (kin, region, path) = path_with_turn();
        let m = PivotModel {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let a = kin.geometry().a;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut tried, mut stopped, mut moved) = (0, 0, 0);
        // Steps checked by the reference and by the fast pivots.
        let mut steps = (0usize, 0usize);
        while tried < 400 {
            let (shape, clear) = shape_near_edges(&mut rng, &region);
            tried += 1;
            let h = hand_point(&shape, a);
            let (s0, s1) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
            let room = [0.0, 2.5e-4, 0.5 * clear][tried % 3];
            let counted = |fast: bool| {
                let before = STEPS_CHECKED.with(|c| c.get());
                let end = m.integrate(h, shape.theta, s0, s1, PIVOT_STEP_S, Some(room), fast);
                (end, STEPS_CHECKED.with(|c| c.get()) - before)
            };
            let (full, full_steps) = counted(false);
            let (fast, fast_steps) = counted(true);
            steps.0 += full_steps;
            steps.1 += fast_steps;
            assert!(
                (full.1 - fast.1).abs() <= 1e-12,
                "from {shape:?}, s {s0} → {s1}, room {room}: s {} vs {}",
                full.1,
                fast.1
            );
            assert!(
                (full.0 - fast.0).abs() <= 1e-9,
                "from {shape:?}, s {s0} → {s1}, room {room}: θ_R {} vs {}",
                full.0,
                fast.0
            );
            if (full.1 - s1).abs() > 1e-12 {
                stopped += 1;
            }
            if (fast.1 - s0).abs() > 1e-9 {
                moved += 1;
                for k in 0..=200 {
                    let sk = s0 + (fast.1 - s0) * k as f64 / 200.0;
                    let th = m.pivot_free(h, shape.theta, s0, sk, 1e-3);
                    let c = region.min_clearance(&shape_at(h, th, a));
                    assert!(
                        c >= 0.75 * room - 1e-12,
                        "from {shape:?}, s {s0} → {s1}, room {room}: {c} at s {sk}"
                    );
                }
            }
        }
        assert!(
            stopped >= 50,
            "{stopped} of {tried} pivots stopped at an edge"
        );
        assert!(moved >= 200, "{moved} of {tried} pivots moved");
        // The bound proves most steps, even this near H's edges: the fast pivots check under a
        // fifth of the steps the reference does.
        assert!(
            steps.1 * 5 < steps.0,
            "steps checked: {} fast against {} every step",
            steps.1,
            steps.0
        );
    }

    #[test]
    fn a_clearance_changes_no_faster_than_the_lever_bound_as_the_robot_turns_about_h() {
        // The bound the pivot's skipped checks rest on: with h held, |Δc| ≤ (a + lever)·|Δθ|.
        use rand::{Rng, SeedableRng};
        let g = RobotGeometry::default();
        let region = Region::new(g, Sheet::default());
        let rate = g.a + region.clearance_lever();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut tightest: f64 = 0.0;
        for _ in 0..20_000 {
            let shape = Pose2::new(
                rng.random_range(-0.25..0.25),
                rng.random_range(-0.25..0.25),
                rng.random_range(-3.2..3.2),
            );
            let h = hand_point(&shape, g.a);
            let d = rng.random_range(-0.05..0.05);
            let turned = shape_at(h, shape.theta + d, g.a);
            let dc = (region.min_clearance(&turned) - region.min_clearance(&shape)).abs();
            assert!(dc <= rate * d.abs() + 1e-15, "{shape:?} turned {d}: {dc}");
            tightest = tightest.max(dc / (rate * d.abs()).max(1e-300));
        }
        // The bound is not so loose that the skipping would rarely apply.
        assert!(tightest > 0.5, "largest |Δc| / bound {tightest}");
    }

    #[test]
    fn a_clearance_changes_no_faster_than_the_robot_slides() {
        // The bound the slide places' skipped checks rest on: with θ_R held, |Δc| ≤ |Δx|.
        use rand::{Rng, SeedableRng};
        let region = Region::new(RobotGeometry::default(), Sheet::default());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let mut tightest: f64 = 0.0;
        for _ in 0..20_000 {
            let shape = Pose2::new(
                rng.random_range(-0.25..0.25),
                rng.random_range(-0.25..0.25),
                rng.random_range(-3.2..3.2),
            );
            let t = rng.random_range(-0.05..0.05);
            let slid = Pose2::new(
                shape.x + t * shape.theta.cos(),
                shape.y + t * shape.theta.sin(),
                shape.theta,
            );
            let dc = (region.min_clearance(&slid) - region.min_clearance(&shape)).abs();
            assert!(dc <= t.abs() + 1e-15, "{shape:?} slid {t}: {dc}");
            tightest = tightest.max(dc / t.abs().max(1e-300));
        }
        assert!(tightest > 0.9, "largest |Δc| / |Δx| {tightest}");
    }

    #[test]
    fn skipping_the_slide_checks_the_lipschitz_bound_proves_gives_the_same_places() {
        // Slide places from random shapes near H's edges, with rooms some places do not keep:
        // the same places as checking every millimetre of every slide, with far fewer clearances
        // computed.
        use rand::{Rng, SeedableRng};
        let (kin, region, path) = straight_move();
        let m = PivotModel {
            kinematics: &kin,
            region: &region,
            path: &path,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let (mut tried, mut kept, mut refused, mut reference_checks) = (0, 0usize, 0usize, 0usize);
        let before = SLIDE_CHECKS.with(|c| c.get());
        while tried < 400 {
            let (shape, clear) = shape_near_edges(&mut rng, &region);
            tried += 1;
            let count = 1 + tried % 7;
            let margin = [5e-4, 2e-3][rng.random_range(0..2)];
            let room = [0.0, 2.5e-4, 0.5 * clear, 2.0 * clear][rng.random_range(0..4)];
            let fast = m.slide_places(&shape, count, margin, room);
            // Every millimetre of every slide.
            let Some(seg) = region.segment(&shape) else {
                assert!(fast.is_empty());
                continue;
            };
            let (lo, hi) = (seg.t_max_end + margin, seg.t_min_end - margin);
            let mut reference = Vec::new();
            for k in 0..count {
                if hi <= lo {
                    break;
                }
                let t = if count == 1 {
                    0.5 * (lo + hi)
                } else {
                    lo + (hi - lo) * k as f64 / (count - 1) as f64
                };
                if t.abs() < 1e-3 {
                    continue;
                }
                let n = (t.abs() / 1e-3).ceil() as usize;
                let ok = (1..=n).all(|j| {
                    reference_checks += 1;
                    let c = shape.position()
                        + (t * j as f64 / n as f64)
                            * Vector2::new(shape.theta.cos(), shape.theta.sin());
                    region.min_clearance(&Pose2::new(c.x, c.y, shape.theta)) >= room
                });
                if ok {
                    reference.push(t);
                    kept += 1;
                } else {
                    refused += 1;
                }
            }
            assert_eq!(
                fast, reference,
                "from {shape:?}, {count} places, room {room}"
            );
        }
        let fast_checks = SLIDE_CHECKS.with(|c| c.get()) - before;
        assert!(
            kept >= 200 && refused >= 200,
            "{kept} kept, {refused} refused"
        );
        assert!(
            fast_checks * 3 < reference_checks,
            "clearances computed: {fast_checks} against {reference_checks}"
        );
    }

    /// A random shape within 20 cm of the sheet's centre with less than 1 cm of clearance (near
    /// H's edges), and its clearance.
    fn shape_near_edges(rng: &mut impl rand::Rng, region: &Region) -> (Pose2, f64) {
        loop {
            let shape = Pose2::new(
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.2..0.2),
                rng.random_range(-3.2..3.2),
            );
            let clear = region.min_clearance(&shape);
            if (0.0..0.01).contains(&clear) {
                return (shape, clear);
            }
        }
    }

    fn setup(waypoints: &[Pose2], r: Vector2<f64>) -> (Kinematics, Region, Path) {
        let g = RobotGeometry::default();
        (
            Kinematics::new(g),
            Region::new(g, Sheet::default()),
            Path::from_waypoints(waypoints, r, 0.01, 0.1).unwrap(),
        )
    }

    /// A straight move of the sheet (12 cm along +x, 9 cm along +y, no turn).
    fn straight_move() -> (Kinematics, Region, Path) {
        setup(
            &[Pose2::new(0.0, 0.0, 0.0), Pose2::new(0.12, 0.09, 0.0)],
            Vector2::new(-0.1, 0.0),
        )
    }

    /// The parking-cycle tests' start on [`straight_move`]: a shape on the −x edge facing into the
    /// sheet, 20° off the sheet's direction of motion, with 3 mm of clearance, at s = 0.5; and
    /// bounds of one expansion (four slide and cycle places, pivots of 1.5 s, cycles of 1.5 s
    /// and 3 s, 0.25 mm of room) within `s_range`.
    fn parking_start(r: &Region, s_range: (f64, f64)) -> (Pose2, f64, PivotBounds) {
        let theta = 0.3;
        let shape = (0..60)
            .map(|j| Pose2::new(-0.15 + 0.001 * j as f64, 0.01, theta))
            .find(|x| r.min_clearance(x) > 3e-3)
            .expect("a shape in H with room");
        let bounds = PivotBounds {
            max_expansions: 1,
            patience: 0,
            slide_places: 4,
            pivot_lengths_s: vec![1.5],
            cycle_lengths_s: vec![1.5, 3.0],
            far_cycle_lengths_s: Vec::new(),
            far_m: f64::INFINITY,
            cycle_places: 4,
            cycle_extreme_steps: 0,
            cycle_repeats: Vec::new(),
            s_range,
            marks: Vec::new(),
            room_m: 2.5e-4,
            test_within_m: 0.0,
            max_tests: 0,
            time_weight_m_per_s: 0.0,
            s_weight_m_per_s: 0.0,
            cell: (3e-3, 0.035, 1.0),
            shorten_joins: 0,
            max_motion_s: f64::INFINITY,
            skip_seen_cycles: true,
        };
        (shape, 0.5, bounds)
    }

    /// A search from `shape` at `s0` towards one goal 6 cm to its left that tracking never clears
    /// from (no plan exists), slides on a 10 /s servo at most 5 cm/s: what it reports.
    fn search_without_a_plan(
        m: &PivotModel<'_>,
        shape: Pose2,
        s0: f64,
        bounds: &PivotBounds,
    ) -> PivotReport {
        let goal = PivotGoal {
            s: s0,
            pose: Pose2::new(shape.x, shape.y + 0.06, shape.theta),
        };
        let servo = SlideServo {
            rate: 10.0,
            speed_m_s: 0.05,
        };
        plan(m, (shape, s0), &[goal], bounds, servo, |_, _| false).1
    }

    /// Dropping the parking cycles whose end's cell was reached before, before their pivot back
    /// is checked in H, changes nothing the search finds: the same nodes in the same order (the
    /// same states, nearest distance and its path), from fewer cycles checked. On a straight move,
    /// and over a path with a turn whose pivots cross its corners, with a bound on the motion.
    #[test]
    fn skipping_the_cycles_into_cells_reached_before_searches_the_same_nodes() {
        for (name, (k, r, p), s_range, max_motion_s) in [
            ("straight", straight_move(), (0.3, 0.7), f64::INFINITY),
            ("turn", path_with_turn(), (0.0, 1.0), 60.0),
        ] {
            let m = PivotModel {
                kinematics: &k,
                region: &r,
                path: &p,
            };
            let (shape, s0, mut bounds) = parking_start(&r, s_range);
            bounds.max_expansions = 150;
            bounds.max_motion_s = max_motion_s;
            bounds.marks = marks_in(&p, s_range);
            let search = |skip: bool| {
                let b = PivotBounds {
                    skip_seen_cycles: skip,
                    ..bounds.clone()
                };
                search_without_a_plan(&m, shape, s0, &b)
            };
            let (skipped, checked) = (search(true), search(false));
            assert_eq!(skipped.expanded, 150, "{name}");
            assert_eq!(skipped.expanded, checked.expanded, "{name}");
            assert_eq!(skipped.states, checked.states, "{name}");
            assert_eq!(skipped.best_distance_m, checked.best_distance_m, "{name}");
            assert_eq!(
                skipped.best_at_expansion, checked.best_at_expansion,
                "{name}"
            );
            assert_eq!(skipped.partial, checked.partial, "{name}");
            assert_eq!(checked.seen_skipped, 0, "{name}");
            assert!(
                skipped.seen_skipped > 0,
                "{name}: no cycle dropped unchecked"
            );
            assert!(
                skipped.children < checked.children,
                "{name}: {} children against {}",
                skipped.children,
                checked.children
            );
        }
    }

    /// A search towards a goal tracking never clears from (no plan exists), of 20 expansions:
    /// without patience it stops at 20; with patience p it goes on past 20 while it gets nearer
    /// the goal and stops exactly when it has not over the last p expansions, or at
    /// [`PATIENCE_CAP`] times 20; its first 20 expansions are those of the search without.
    #[test]
    fn a_search_with_patience_goes_on_while_it_improves_and_stops_as_its_rule_says() {
        let (k, r, p) = straight_move();
        let m = PivotModel {
            kinematics: &k,
            region: &r,
            path: &p,
        };
        let (shape, s0, mut bounds) = parking_start(&r, (0.3, 0.7));
        bounds.max_expansions = 20;
        let search = |patience: usize| {
            let b = PivotBounds {
                patience,
                ..bounds.clone()
            };
            search_without_a_plan(&m, shape, s0, &b)
        };
        let plain = search(0);
        assert!(!plain.found);
        assert_eq!(plain.expanded, 20);
        let mut went_on = 0;
        for patience in [3, 10, 40, 1000] {
            let r = search(patience);
            assert!(!r.found);
            assert!(r.best_at_expansion >= plain.best_at_expansion);
            assert!(r.best_distance_m <= plain.best_distance_m);
            let stopped = if r.expanded == 20 {
                plain.best_at_expansion + patience <= 20
            } else {
                r.expanded == PATIENCE_CAP * 20 || r.expanded - r.best_at_expansion == patience
            };
            assert!(
                stopped,
                "patience {patience}: stopped at {} (last improved at {})",
                r.expanded, r.best_at_expansion
            );
            if r.expanded > 20 {
                went_on += 1;
            }
            if patience == 1000 {
                // More patience than the cap allows: the cap stops it.
                assert_eq!(r.expanded, PATIENCE_CAP * 20);
            }
        }
        assert!(
            went_on >= 2,
            "{went_on} searches went on past 20 expansions"
        );
    }

    /// The index of `p`'s first in-place turn and the path parameters where it starts and ends.
    fn first_turn(p: &Path) -> (usize, (f64, f64)) {
        let i = p
            .segments()
            .iter()
            .position(|s| matches!(s, PathSegment::Turn { .. }))
            .expect("a turn");
        (i, (p.s_breaks()[i], p.s_breaks()[i + 1]))
    }

    /// A straight move, then an in-place turn of 90°, then another straight.
    fn path_with_turn() -> (Kinematics, Region, Path) {
        setup(
            &[
                Pose2::new(0.0, 0.0, 0.0),
                Pose2::new(0.1, 0.05, 1.5),
                Pose2::new(0.0, 0.15, 1.5),
            ],
            Vector2::new(-0.05, 0.02),
        )
    }

    /// The pivot rate and the holding α against the ideal model's shape rate (eq. 8): with α from
    /// `hold_alpha`, h does not move and θ_R turns at `pivot_rate·β/T`; with any other α, h moves
    /// along x̂ only. To 1e-12 of the rates' size (closed forms of the same model, rounding only).
    #[test]
    fn pivot_model_is_the_ideal_shape_rate() {
        let (k, r, p) = path_with_turn();
        let m = PivotModel {
            kinematics: &k,
            region: &r,
            path: &p,
        };
        let pred = Predictor {
            kinematics: &k,
            region: &r,
            path: &p,
        };
        let a = k.geometry().a;
        let t = p.duration();
        let mut checked = 0;
        for j in 0..40 {
            let s = 0.013 + 0.024 * j as f64;
            let shape = Pose2::new(
                -0.06 + 0.003 * j as f64,
                0.02 - 0.001 * j as f64,
                -2.0 + 0.1 * j as f64,
            );
            let i = p.locate(s).0;
            for beta in [-1.0, 1.0] {
                let alpha = m.hold_alpha(i, s, &shape, beta);
                let d = pred.shape_rate(&shape, s, beta, alpha);
                let hdot = Vector2::new(d[0], d[1])
                    + a * d[2] * Vector2::new(-shape.theta.sin(), shape.theta.cos());
                // Rates of order 1e-2 (rad/s, m/s): rounding of the two closed forms, ~1e-17.
                assert!(hdot.norm() < 1e-15, "s {s}: h moves at {hdot}");
                let rate = m.pivot_rate(i, s, hand_point(&shape, a), shape.theta) * beta / t;
                assert!((d[2] - rate).abs() < 1e-15, "s {s}: {} vs {rate}", d[2]);
                // Any other α: h moves along x̂ only.
                let d = pred.shape_rate(&shape, s, beta, alpha + 3.0);
                let hdot = Vector2::new(d[0], d[1])
                    + a * d[2] * Vector2::new(-shape.theta.sin(), shape.theta.cos());
                let across = hdot.dot(&Vector2::new(-shape.theta.sin(), shape.theta.cos()));
                assert!(across.abs() < 1e-15, "s {s}: h moves across x̂ at {across}");
                assert!(hdot.norm() > 1e-4, "α moves h");
                checked += 1;
            }
        }
        assert_eq!(checked, 80);
    }

    /// On a straight: `tan((θ − ψ)/2) = tan((θ₀ − ψ)/2)·exp(−ℓ/2a)` (README's closed form), for the
    /// pivot, to 1e-12 rad (it is that closed form, as a map of the half angle's sine and cosine).
    #[test]
    fn pivot_on_a_straight_follows_the_closed_form() {
        let (k, r, p) = straight_move();
        let m = PivotModel {
            kinematics: &k,
            region: &r,
            path: &p,
        };
        let a = k.geometry().a;
        let psi = 0.09f64.atan2(0.12);
        let h = Vector2::new(-0.05, 0.0);
        for theta0 in [-2.5, -1.0, 0.2, 1.4, 2.9] {
            let s1 = 0.4;
            let th = m.pivot(h, theta0, 0.0, s1, f64::NEG_INFINITY).unwrap();
            let ell = 0.15 * s1;
            let want = psi + 2.0 * (((theta0 - psi) / 2.0).tan() * (-ell / (2.0 * a)).exp()).atan();
            assert!(
                wrap_angle(th - want).abs() < 1e-12,
                "θ₀ {theta0}: {th} vs {want}"
            );
            // And back again to the start: the pivot is reversible.
            let back = m.pivot(h, th, s1, 0.0, f64::NEG_INFINITY).unwrap();
            assert!((back - theta0).abs() < 1e-12, "{back} vs {theta0}");
        }
    }

    /// Across an in-place turn the pivot's closed form (a Riccati equation in tan(u/2), solved as
    /// a linear map) is the shape rate [`PivotModel::pivot_rate`] integrated by fine RK4: to 1e-9
    /// rad, for h nearer the turn's centre than 2a (θ_R turning one way throughout, by more than
    /// a full turn over a turn of 7 rad) and farther (two equilibria), forwards and back, with
    /// steps of any length; and, without equilibria, reversible.
    #[test]
    fn pivot_in_a_turn_is_the_shape_rate_integrated() {
        let (k, r, p) = setup(
            &[
                Pose2::new(0.0, 0.0, 0.0),
                Pose2::new(0.1, 0.05, 0.0),
                Pose2::new(0.1, 0.05, 7.0),
            ],
            Vector2::new(-0.05, 0.02),
        );
        let m = PivotModel {
            kinematics: &k,
            region: &r,
            path: &p,
        };
        let a = k.geometry().a;
        let (i, (s0, s1)) = first_turn(&p);
        let q = Vector2::new(-0.05, 0.02);
        let rk4 = |h: Vector2<f64>, th0: f64, from: f64, to: f64| {
            let n = 20_000;
            let ds = (to - from) / n as f64;
            let (mut th, mut s) = (th0, from);
            for _ in 0..n {
                let k1 = m.pivot_rate(i, s, h, th);
                let k2 = m.pivot_rate(i, s + 0.5 * ds, h, th + 0.5 * ds * k1);
                let k3 = m.pivot_rate(i, s + 0.5 * ds, h, th + 0.5 * ds * k2);
                let k4 = m.pivot_rate(i, s + ds, h, th + ds * k3);
                th += ds / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
                s += ds;
            }
            th
        };
        let mut most: f64 = 0.0;
        for (rho, gamma, th0) in [
            (0.3, 0.4, 1.0),
            (0.9, -2.0, -2.5),
            (3.0, 1.0, 0.2),
            (5.0, 2.5, 3.0),
        ] {
            let h = q + rho * a * Vector2::new(f64::cos(gamma), f64::sin(gamma));
            for (from, to) in [
                (s0, s1),
                (s1, s0),
                (s0 + 0.3 * (s1 - s0), s0 + 0.35 * (s1 - s0)),
            ] {
                let want = rk4(h, th0, from, to);
                for step in [PIVOT_STEP_S, 1.0, 100.0] {
                    let got = m.integrate(h, th0, from, to, step, None, true);
                    assert!(
                        (got.0 - want).abs() < 1e-9,
                        "ρ {rho}a, step {step}: {} vs {want}",
                        got.0
                    );
                    // Back again (where the flow has equilibria, going back from near the stable
                    // one amplifies rounding by the contraction, e^7 here: not asked there).
                    if rho < 2.0 {
                        let back = m.integrate(h, got.0, to, from, step, None, true);
                        assert!((back.0 - th0).abs() < 1e-9, "back: {} vs {th0}", back.0);
                    }
                }
                most = most.max((want - th0).abs());
            }
        }
        assert!(most > 2.0 * std::f64::consts::PI, "largest turn {most} rad");
    }

    /// In an in-place turn about q: `dθ/dφ = ((h − q)·x̂ − 2a)/2a`; at `(f − q)·x̂ = 0` the rate is
    /// zero, and a small offset from it decays for one sign of dφ and grows for the other.
    #[test]
    fn turn_rate_and_its_equilibrium() {
        let (k, r, p) = path_with_turn();
        let m = PivotModel {
            kinematics: &k,
            region: &r,
            path: &p,
        };
        let a = k.geometry().a;
        let (i, (s0, s1)) = first_turn(&p);
        let dphi_ds = 1.5 / (s1 - s0);
        // The turn's centre in the paper frame: the reference point.
        let q = Vector2::new(-0.05, 0.02);
        let s = 0.5 * (s0 + s1);
        for (hx, hy, th) in [(0.02, 0.01, 0.3), (-0.08, 0.05, -1.2), (0.06, -0.07, 2.5)] {
            let h = Vector2::new(hx, hy);
            let xh = Vector2::new(f64::cos(th), f64::sin(th));
            let want = ((h - q).dot(&xh) - 2.0 * a) / (2.0 * a) * dphi_ds;
            let got = m.pivot_rate(i, s, h, th);
            assert!(
                (got - want).abs() < 1e-9 * want.abs().max(1.0),
                "{got} vs {want}"
            );
        }
        // h = q + 2a·x̂ + n·ŷ for any n puts f on the line through q normal to x̂: an equilibrium.
        // Near it, d(θ − θ*)/dφ = (h − q)·ŷ(θ*)/2a·(θ − θ*) = n/2a·(θ − θ*): with n < 0 an offset
        // decays going forwards in φ (here forwards in s) and grows going back.
        let th = 0.7;
        let (xh, yh) = (
            Vector2::new(f64::cos(th), f64::sin(th)),
            Vector2::new(-f64::sin(th), f64::cos(th)),
        );
        let h = q + 2.0 * a * xh - 0.03 * yh;
        assert!(m.pivot_rate(i, s, h, th).abs() < 1e-12);
        let d = 0.02;
        let fwd = m
            .pivot(h, th + d, s, s + 0.1 * (s1 - s0), f64::NEG_INFINITY)
            .unwrap();
        let back = m
            .pivot(h, th + d, s, s - 0.1 * (s1 - s0), f64::NEG_INFINITY)
            .unwrap();
        assert!((fwd - th).abs() < d, "forwards: {fwd} from {}", th + d);
        assert!((back - th).abs() > d, "backwards: {back} from {}", th + d);
    }

    /// Repeated parking cycles (`PivotBounds::cycle_repeats`) on a straight: each repeated child
    /// is a chain of moves the model runs as planned (each slide along the heading it starts
    /// with, each pivot's θ_R what the model integrates, in H with the room, back at the node's
    /// s after every cycle), and the one that repeats the cycle moving h furthest across x̂ moves
    /// it further than that cycle alone.
    #[test]
    fn repeated_cycles_chain_on_the_model_and_move_h_further() {
        let (k, r, p) = straight_move();
        let m = PivotModel {
            kinematics: &k,
            region: &r,
            path: &p,
        };
        let a = k.geometry().a;
        let (shape, s0, mut bounds) = parking_start(&r, (0.0, 1.0));
        let (room, theta) = (bounds.room_m, shape.theta);
        let node = Node {
            rank: 0.0,
            dist: 0.0,
            id: 0,
            hand: hand_point(&shape, a),
            theta: shape.theta,
            s: s0,
            time: 0.0,
            tail: None,
        };
        let rate = SlideServo {
            rate: 0.9,
            speed_m_s: f64::INFINITY,
        };
        let plain = expand(&m, &bounds, rate, &node, None).0;
        bounds.cycle_repeats = vec![2, 4];
        let with = expand(&m, &bounds, rate, &node, None).0;
        assert_eq!(
            &with[..plain.len()],
            &plain[..],
            "the plain children are unchanged"
        );
        let repeated = &with[plain.len()..];
        assert!(!repeated.is_empty(), "no repeated cycle");
        let y = Vector2::new(-theta.sin(), theta.cos());
        for (moves, hand, th, s, _) in repeated {
            assert!(moves.len() >= 4 && moves.len() % 2 == 0);
            assert_eq!(*s, s0);
            let (mut h, mut t) = (node.hand, node.theta);
            for (j, mv) in moves.iter().enumerate() {
                // The slide runs along the heading it starts with.
                let d = mv.hand - h;
                let across = d.dot(&Vector2::new(-t.sin(), t.cos()));
                assert!(across.abs() < 1e-12, "move {j}: slide across x̂ {across}");
                assert_eq!(mv.theta, t);
                let end = m.pivot(mv.hand, t, mv.s_from, mv.s_to, room);
                assert_eq!(end, Some(mv.theta_end), "move {j}");
                if j % 2 == 1 {
                    assert_eq!(mv.s_to, s0, "a cycle ends at the node's s");
                }
                (h, t) = (mv.hand, mv.theta_end);
            }
            assert_eq!((h, t), (*hand, *th));
        }
        // The cycle moving h furthest across x̂ (per second), alone, and repeated.
        let single = plain
            .iter()
            .filter(|c| c.0.len() == 2 && c.4 > 0.0)
            .map(|c| ((c.1 - node.hand).dot(&y), c.4))
            .max_by(|p, q| (p.0 / p.1).total_cmp(&(q.0 / q.1)))
            .unwrap();
        let furthest = repeated
            .iter()
            .map(|c| (c.1 - node.hand).dot(&y))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(single.0 > 0.0);
        assert!(furthest > 1.5 * single.0, "{furthest} vs {}", single.0);
    }

    /// A plan of repeated parking cycles on a straight move, shortened: the joins reach the plan's
    /// own end state (h to 1e-9 m, θ_R to 1e-8 rad) in fewer moves and less motion, every slide
    /// and pivot of the shortened plan in H with the room on the model, and tracking is asked
    /// about that end.
    #[test]
    fn a_shortened_plan_reaches_the_same_end_in_less_motion() {
        let (k, r, p) = straight_move();
        let m = PivotModel {
            kinematics: &k,
            region: &r,
            path: &p,
        };
        let a = k.geometry().a;
        let (shape, s0, mut bounds) = parking_start(&r, (0.3, 0.7));
        let (room, theta) = (bounds.room_m, shape.theta);
        let h0 = hand_point(&shape, a);
        let servo = SlideServo {
            rate: 10.0,
            speed_m_s: 0.05,
        };
        // Three parking cycles, each a pivot out by 1.5 s of path, a slide of 2 mm and the pivot
        // back: what one cycle with a 6 mm slide does.
        let s1 = s0 + 1.5 / p.duration();
        let mut moves = Vec::new();
        let (mut hand, mut th) = (h0, theta);
        for _ in 0..3 {
            let out = m.pivot(hand, th, s0, s1, room).expect("the pivot out in H");
            moves.push(PivotMove {
                hand,
                theta: th,
                s_from: s0,
                s_to: s1,
                theta_end: out,
            });
            let slid = hand + 2e-3 * Vector2::new(out.cos(), out.sin());
            let back = m
                .pivot(slid, out, s1, s0, room)
                .expect("the pivot back in H");
            moves.push(PivotMove {
                hand: slid,
                theta: out,
                s_from: s1,
                s_to: s0,
                theta_end: back,
            });
            (hand, th) = (slid, back);
        }
        let s_end = s0;
        let time = plan_motion(servo, p.duration(), (h0, theta, s0), &moves);
        let asked = std::cell::Cell::new(None);
        let track = |x: Pose2, s: f64| {
            asked.set(Some((x, s)));
            true
        };
        let start = (h0, theta, s0);
        assert!(
            shorten(&m, &bounds, servo, start, &moves, &track).is_none(),
            "joins off"
        );
        bounds.shorten_joins = 1000;
        let (short, t) =
            shorten(&m, &bounds, servo, start, &moves, &track).expect("a shorter plan");
        assert!(
            short.len() < moves.len(),
            "{} moves from {}",
            short.len(),
            moves.len()
        );
        assert!(t < time, "{t} s of motion from {time} s");
        assert_eq!(t, plan_motion(servo, p.duration(), start, &short));
        let margin = 5e-4_f64.max(room);
        let (mut h, mut t_now, mut s) = (h0, theta, s0);
        for (j, mv) in short.iter().enumerate() {
            let u = Vector2::new(t_now.cos(), t_now.sin());
            let d = mv.hand - h;
            assert!(
                d.dot(&Vector2::new(-u.y, u.x)).abs() < 1e-12,
                "move {j} slides across x̂"
            );
            assert!(
                m.slide_ok(&shape_at(h, t_now, a), d.dot(&u), margin, room),
                "move {j}"
            );
            assert_eq!(
                (mv.theta, mv.s_from),
                (t_now, s),
                "move {j} starts where the last ended"
            );
            let end = m.pivot(mv.hand, t_now, s, mv.s_to, room);
            assert_eq!(end, Some(mv.theta_end), "move {j}: its pivot in H");
            (h, t_now, s) = (mv.hand, mv.theta_end, mv.s_to);
        }
        assert!(
            (h - hand).norm() < 1e-9,
            "end h {:e} m off",
            (h - hand).norm()
        );
        assert!(wrap_angle(t_now - th).abs() < 1e-8, "end θ_R off");
        assert_eq!(s, s_end);
        let (x, s_asked) = asked.get().expect("tracking asked");
        assert_eq!((x, s_asked), (shape_at(h, t_now, a), s));
    }
}
