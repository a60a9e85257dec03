//! The controller's state machine: tracking with β = +1, switching-point detection by look-ahead on
//! the ideal model, and the bracket motion of §5.3.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::escape::{escape_span, paper_end, Failure, SwitchingPolicy};
use super::feasibility::Oracle;
use super::pivot::{self, PivotBounds, PivotGoal, PivotModel, PivotMove, PivotReport};
use super::predict::{Predictor, ShapePolicy};
use super::replace::{goal_search, Goal, GoalBounds, ReplaceReport};
use super::sequence::{beam_search, primitives, Primitive, Score, SearchBounds, SearchReport};
use super::start::{GoalRuns, StartGrid, StartSearch};
use super::tube::{place_policy, Tube};
use super::AlphaPolicy;
use crate::model::{wrap_angle, Kinematics, Path, PathSegment, Pose2, Region, SwitchKind};

use super::predict::COARSE_MARGIN_M;

/// Wheel clearance an escape keeps on the model (m): see `Controller::model_repetition`.
const MODEL_ROOM_M: f64 = 2.5e-4;

/// Tunable parameters of the controller (§5, §6.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// Where α servos while tracking (eq. 15 uses `mid`).
    pub(crate) alpha_policy: AlphaPolicy,
    /// k_p of eq. (15): α per metre of distance to the target on LL' (rad/s per m). Range 0.01–1e5:
    /// (c/4)·k_p is the servo's rate, 1e-4 /s at the bottom (no servo within any path) and 300 /s at the
    /// top for c = 12 mm, beyond what a held command of a few milliseconds keeps stable.
    pub alpha_gain: f64,
    /// Control period: how long each command is held (s). Range 1 ms–10 s: every step runs the
    /// look-ahead, so a shorter period only multiplies the work; a longer one is not feedback.
    pub control_period_s: f64,
    /// How far ahead the ideal model is run to see switching points coming (s). Range
    /// `lookahead_step_s`–600 s and at most 10 000 steps of `lookahead_step_s` (each control step runs it).
    pub(crate) lookahead_s: f64,
    /// Integration step of the look-ahead (s). Range 0.1 ms–1 s: the shape servo's 1 s time constant is
    /// resolved by far at the bottom, not at all beyond the top.
    pub lookahead_step_s: f64,
    /// The longest step of tracking's look-ahead (s): it takes whole multiples of
    /// `lookahead_step_s` up to this long wherever LL′ provably stays longer than the lengths it is
    /// compared with (`switch_length_m`, 2·`escape_clearance_m`) through the step
    /// (`Predictor::rollout_watched`), and `lookahead_step_s` elsewhere; its answer stands only
    /// where LL′ stays 1 mm longer than those and every wheel 1 mm inside H, else the look-ahead
    /// is run again at `lookahead_step_s`. Equal to `lookahead_step_s` or shorter, every step is
    /// that. Range 1e-4–1 s (the servo's 1 s time constant). Default 0.5 s: the same answers, and
    /// the same bytes, as the fine step on every run it was compared on (README, *The
    /// look-ahead's step*).
    pub lookahead_max_step_s: f64,
    /// A switching point is declared when LL' would become shorter than this within the look-ahead (m).
    /// Range 0–1 m (no region H is longer).
    pub switch_length_m: f64,
    /// Threshold w of §5.3: the bracket motion continues until the look-ahead keeps at least w of
    /// clearance along LL' at both ends, i.e. a segment of at least 2w (m). Range 1 µm–1 m.
    pub(crate) escape_clearance_m: f64,
    /// δt of §5.3: duration of each half of a bracket repetition (s). Range 1 ms–600 s and at most
    /// 10 000 look-ahead steps (each repetition is simulated on the model first).
    pub bracket_dt_s: f64,
    /// Distance kept from L_max or L_min when servoing to it (m). Range 0–1 m.
    pub(crate) end_margin_m: f64,
    /// The same as a fraction of LL'; the larger of the two is kept. Range 0–0.5 (0.5 is L_mid).
    pub(crate) end_margin_fraction: f64,
    /// Repetitions of the bracket motion before the controller gives up on a switching point; the
    /// time of as many repetitions of δt halves is the escape's time budget as well
    /// ([`Self::escape_budget_s`]). Range 1–10 000 (the paper needed 18); each adds 4·`bracket_dt_s`
    /// to the run's default time limit ([`Self::default_run_limit_s`]), which a scenario must keep
    /// within 1e5 s (with `simulation.max_duration_s = 0`, at most about 8300 repetitions at
    /// δt = 3 s). 150 by default (900 s of escape at δt = 3 s): the deep search's plans on the
    /// benchmark take 48–782 s of motion (median 200 s; README).
    pub max_repetitions: u32,
    /// Repetitions simulated on the model with each pattern when choosing where α servos. Range
    /// 0–100; 0 counts as 1.
    pub(crate) probe_repetitions: u32,
    /// Camera feedback gain K of §6.2 on (x_P, y_P, θ_P) (1/s); zero is open loop. Range 0–100 /s
    /// each: with the 0.1 s frame period a delayed proportional loop is unstable long before 100 /s.
    #[serde(deserialize_with = "crate::bounds::exact")]
    pub(crate) feedback_gain: [f64; 3],
    /// How switching points are escaped: `search` (default) or `paper` (§5.3 as written).
    pub switching_policy: SwitchingPolicy,
    /// Under the search policy, tracking through an in-place turn of the path servos α to a place on
    /// LL' (from 10 % off L_max to 10 % off L_min) that keeps the model clear of switching points
    /// through the next segment, when `alpha_policy` does not (`Controller::plan_turn`); `false`:
    /// `alpha_policy` throughout (eq. 15).
    pub turn_anticipation: bool,
    /// A switching point is given up when this many repetitions in a row did not improve its score
    /// (how far tracking gets before LL' closes below 2w, then the shortest LL' met). Range 1–10 000.
    pub no_progress_repetitions: u32,
    /// Whether the §6.2 correction K·(x_P(s) − x̂_P) acts while a switching point is escaped
    /// (bracket repetitions, approaches, searched sequences); `false`: the escape runs §5.3's motion
    /// on the path's feed-forward alone (eq. 16–18) and the correction resumes with tracking.
    pub escape_feedback: bool,
    /// At a switching point, a repetition that cannot be placed from the measured x̂_R (the model
    /// finds none that stays in H from it: camera noise near an edge) is placed from the shape the
    /// model predicted for the end of the last one instead of giving the switching point up; whether
    /// it is escaped is still judged on the measurement.
    pub escape_from_model: bool,
    /// The search policy also considers repetitions whose halves each begin with a shift at β = 0,
    /// α servoing to that half's end for two time constants of the α servo (the `paper` policy never
    /// shifts).
    pub bracket_shift: bool,
    /// Under the search policy, where repetitions stop making progress (or none stays in H), a beam
    /// search over sequences of (β ∈ {−1, 0, +1}, α to L_max / L_mid / L_min) primitives of δt/2 on
    /// the model, s free to go back and forth (`control::sequence`), runs before the switching point is
    /// given up; a sequence it finds that escapes on the model is executed.
    pub sequence_search: bool,
    /// Nodes the sequence search expands (each tries the nine primitives) before it gives up. Range
    /// 1–100 000.
    pub sequence_expansions: u32,
    /// Under the search policy, where the sequence search finds nothing, a goal-directed search
    /// (`control::replace`) over the same primitives towards shape poses at every sheet edge from
    /// which tracking alone clears the pinch, found at the corners and turn middles behind it; a
    /// sequence it finds is executed like the sequence search's. Off by default: on the benchmark it
    /// found no sequence (README, *Switching points on paths a user draws*).
    pub replacement_search: bool,
    /// Nodes the re-placement search expands before it gives up. Range 1–100 000.
    pub replacement_expansions: u32,
    /// Under the search policy, where the sequence search finds nothing, the pivot planner
    /// (`control::pivot`): a best-first search over slides of the hand axle along the robot's
    /// heading and pivots about it towards poses from which tracking clears the pinch; a plan it
    /// finds is executed move by move (slide: β = 0, α servoing h to its place; pivot: β = ±1, α
    /// holding h), re-planned from the measured state when it strays. It runs only with
    /// `sequence_search` on, after a sequence search that found nothing (at most four searches per
    /// switching point).
    pub pivot_planner: bool,
    /// Nodes the pivot planner expands on the first goal grid before it gives up (the deep
    /// search, `pivot_deep_expansions`, follows where it finds nothing; with
    /// `pivot_second_grid = "each"` the second grid's search comes between). Range 1–100 000.
    pub pivot_expansions: u32,
    /// Expansions the pivot planner goes on for past `pivot_expansions` while it is still getting
    /// nearer a goal: a search that has spent `pivot_expansions` stops once its nearest distance
    /// to a goal has not improved over the last `pivot_patience` expansions, and at four times
    /// `pivot_expansions` in any case; 0 stops at `pivot_expansions`. 250 by default: on the
    /// benchmark 71 of 100 paths complete against 70 at the same CPU (0.97×), where 1000 completes
    /// 73 at 1.63× the CPU (README). Range 0–100 000.
    pub pivot_patience: u32,
    /// The pivot planner's goal poses per sheet edge at each path parameter it steers to (the
    /// start search's grid: offsets spread along each edge, headings within ±90° of straight into
    /// the sheet every `pivot_goal_step_deg`, each kept when tracking from it clears the pinch).
    /// 11 and 7.5° by default (the start search's). Four times as fine (21, 3.75°) completed
    /// benchmark trials 12 and 27 as well but lost trial 52, so it is not the default (README);
    /// it is the second grid, `pivot_fallback_goal_offsets`, searched where this one finds no plan.
    /// Range 1–101.
    pub pivot_goal_offsets: u32,
    /// Step of the pivot planner's goal headings (deg). Range 0.5–45.
    pub pivot_goal_step_deg: f64,
    /// A second goal grid for the pivot planner, searched only when a search on
    /// `pivot_goal_offsets`/`pivot_goal_step_deg` finds no plan (by the searches
    /// `pivot_second_grid` says): goal poses per sheet edge (0: no second grid). 21 by default,
    /// with headings every 3.75°: four times as fine as the first, its goals holding the first
    /// grid's. Searched after the first at `pivot_expansions`, before the deep search, it
    /// completed 70 of 100 benchmark paths against 69 (trial 27 as well, none lost) at 1.56 s of
    /// CPU per minute of path against 1.02 s (README). Range 0–101.
    pub pivot_fallback_goal_offsets: u32,
    /// Step of the second grid's goal headings (deg); 3.75° by default. Range 0.5–45.
    pub pivot_fallback_goal_step_deg: f64,
    /// Which searches the second goal grid is searched by (`pivot_fallback_goal_offsets`):
    /// `"deep"` (the default), only by the deep search, which runs on it alone where the first
    /// grid's search finds no plan (its goals hold the first grid's; without a deep search the
    /// second grid follows the first, as with `"each"`); `"each"`, by each search after the first
    /// grid where that finds nothing (the first grid at `pivot_expansions`, the second, the deep
    /// search on the first grid, the deep search on the second). On the benchmark `"deep"`
    /// completes 99 of 100 paths against 100 at 0.84× the controller's CPU (README).
    pub pivot_second_grid: SecondGrid,
    /// The deep search: where the pivot planner's search finds no plan, it searches once more
    /// with this many expansions (and `pivot_deep_patience`) over cells `pivot_deep_cell_scale`
    /// times as large, on the second goal grid (`pivot_second_grid = "deep"`, the default; on the
    /// first where there is no second), or on the first grid and then the second
    /// (`"each"`). 0: no deep search. Range 0–100 000.
    pub pivot_deep_expansions: u32,
    /// `pivot_patience` for the deep search. 0 by default, so it stops at
    /// `pivot_deep_expansions`: every plan it found on the benchmark it found within them (the
    /// most, 9935 expansions), and going on while it still improved (up to four times as many)
    /// only spent more on the searches that found none. Range 0–100 000.
    pub pivot_deep_patience: u32,
    /// The deep search's cells, as a multiple of `pivot_cell`. Range 1–10.
    pub pivot_deep_cell_scale: f64,
    /// The pivot planner's parking cycles also with their second slide as far either way as the
    /// pivot back allows in H, found by bisection with this many halvings
    /// (`PivotBounds::cycle_extreme_steps`); 0: none. Range 0–20.
    pub pivot_cycle_extreme_steps: u32,
    /// Joins tried when a pivot plan found is shortened before it is checked against the time
    /// left (`control::pivot::shorten`: from each state of the plan, the farthest later state one
    /// slide–pivot–slide–pivot join reaches in less motion time replaces the moves between
    /// them, checked on the model and kept only when tracking from its end still clears); 0: plans
    /// are run as found. Range 0–100000.
    pub pivot_shorten_joins: u32,
    /// Whether a pivot planner search in an escape keeps only the nodes whose motion so far fits
    /// in what the escape has left (its budget, and the run's limit after tracking the rest of
    /// the path from the pinch; `PivotBounds::max_motion_s`); off: a search may return a plan
    /// that cannot run (it is then not started). On by default.
    pub pivot_time_bound: bool,
    /// The pivot planner's deduplication cells: of the hand axle's midpoint h (m), of θ_R (deg)
    /// and of the path parameter (s of path); a state whose cell a state reached before is not
    /// expanded. Ranges 0.1 mm–5 cm, 0.1–30°, 0.05–10 s.
    pub pivot_cell: [f64; 3],
    /// Repeated parking cycles in the pivot planner (`control::pivot`, `PivotBounds::cycle_repeats`):
    /// from each node, the cycles that move h furthest across x̂ either way and turn θ_R furthest
    /// either way per second of motion are also run again as one child after 2, 4, 8, … and this
    /// many cycles; 0: none. Range 0–64.
    pub pivot_cycle_repeats: u32,
    /// The rate (1/s) of the servo a pivot plan's slides run on, h moving along x̂ at this rate
    /// times its distance to its place, at most `pivot_slide_speed_m_s`; 0: the tracking α servo
    /// ((c/4)·`alpha_gain`, about 0.9 /s), uncapped. A slide runs at β = 0 with every wheel at
    /// α/4 (the null vector of B: the robot drives along its heading, the sheet still). Range 0
    /// or 0.01–18 /s (at the top, 0.9 of a step per control period of 50 ms).
    pub pivot_slide_rate_per_s: f64,
    /// With `pivot_slide_rate_per_s` above 0, the most h moves along x̂ in a slide (m/s). Range
    /// 1 mm/s–0.5 m/s.
    pub pivot_slide_speed_m_s: f64,
    /// Partial pivot plans per switching point: where the switching point would be given up
    /// after a pivot planner search that found no plan, the moves to the node that search came
    /// nearest a goal by run instead (when it came 5 mm nearer than its start and they fit the
    /// escape's budget and the run's time), and the planner searches again from where they end;
    /// at most this many per switching point; 0: none. Range 0–16.
    pub pivot_partial_plans: u32,
    /// Under the search policy, an escape whose repetitions have run this fraction of the escape's
    /// time budget (2δt·`max_repetitions`) without escaping, and in which no sequence search has
    /// run yet (the repetitions kept improving, so `no_progress_repetitions` never called it),
    /// runs the sequence search and the pivot planner then; 0: only at no progress. Range 0–1.
    pub escape_plans_after: f64,
    /// Under the search policy, a switching point whose pinch has no escape direction at fixed s
    /// (the brackets there do not span what opens LL', as on a straight move) starts with the
    /// sequence search and, where it finds nothing, the pivot planner, instead of spending
    /// `no_progress_repetitions` repetitions first. On by default: on the benchmark
    /// (`scenarios/bench/random_paths.toml`) trials 14 and 31 complete only with it, and no path
    /// that completed without it fails (README).
    pub escape_plans_first: bool,
    /// Under the search policy, with `pivot_planner`: where tracking enters a path segment, the
    /// model is run with the tracking policy to the segment's end and a look-ahead beyond
    /// (`Controller::plan_ahead`); when that meets a pinch (`no_direction`: only one whose brackets
    /// have no escape direction; `any`: every pinch), the sequence search and the pivot planner run
    /// from there, before the look-ahead would declare the switching point. Where they find
    /// nothing, tracking goes on. `off`: the planners run only at a declared switching point.
    pub plan_ahead: PlanAhead,
    /// Under the search policy, where tracking enters an in-place turn that no place on LL' gets
    /// through (`Controller::plan_turn`), *turn setup* first: parking cycles at the turn's start
    /// (slide, pivot into the turn, slide, pivot back to its start; `control::pivot`), chosen one
    /// at a time on the model by how much they turn θ_R against the turn's drift, until tracking
    /// from the turn's start clears the turn and the segment after it (`Controller::turn_setup`).
    /// Found cycles run as a pivot plan. With `pivot_planner` on only.
    pub turn_setup: bool,
    /// Under the search policy, on a straight move where the sequence search finds nothing: slide the
    /// robot across g along the straight's leaf (`Controller::leaf_slide`) towards the nearest place
    /// at the same s from which tracking clears the pinch, by repetitions whose halves servo α to
    /// opposite ends (with `tube_tracking`: towards the straight's tube). Off by default (measured in
    /// the README's switching-point bullet).
    pub leaf_slide: bool,
    /// Under the search policy, tracking on a straight move servos α to the place on LL' that keeps
    /// the line's offset deepest in the straight's tube (`control::tube`: the offsets from which α
    /// alone still reaches the straight's exit with LL' ≥ 2w), where the robot's offset is in it;
    /// `false`: `alpha_policy` on straight moves (eq. 15). No effect under `switching_policy =
    /// "paper"`.
    pub tube_tracking: bool,
    /// With `tube_tracking`, the tube's exit counts only the offsets from which tracking gets through
    /// the turn that follows and the segment after it (`Controller::turn_after_is_clear`). No effect
    /// without `tube_tracking`.
    pub tube_exit_turn: bool,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            alpha_policy: AlphaPolicy::Mid,
            // (c/4)·k_p is the servo's rate: 0.003 m · 300 /m ≈ 1 /s, a one-second time constant.
            alpha_gain: 300.0,
            control_period_s: 0.05,
            lookahead_s: 3.0,
            lookahead_step_s: 0.05,
            lookahead_max_step_s: 0.5,
            switch_length_m: 0.002,
            escape_clearance_m: 0.003,
            bracket_dt_s: 3.0,
            end_margin_m: 0.0005,
            end_margin_fraction: 0.2,
            max_repetitions: 150,
            probe_repetitions: 2,
            feedback_gain: [0.0; 3],
            switching_policy: SwitchingPolicy::Search,
            turn_anticipation: true,
            no_progress_repetitions: 5,
            escape_feedback: true,
            escape_from_model: false,
            bracket_shift: true,
            sequence_search: true,
            sequence_expansions: 300,
            replacement_search: false,
            replacement_expansions: 300,
            pivot_planner: true,
            pivot_expansions: 1000,
            pivot_patience: 250,
            pivot_goal_offsets: 11,
            pivot_goal_step_deg: 7.5,
            pivot_fallback_goal_offsets: 21,
            pivot_fallback_goal_step_deg: 3.75,
            pivot_second_grid: SecondGrid::Deep,
            pivot_deep_expansions: 10_000,
            pivot_deep_cell_scale: 2.0,
            pivot_deep_patience: 0,
            pivot_cycle_extreme_steps: 0,
            pivot_shorten_joins: 0,
            pivot_time_bound: true,
            pivot_cell: [3e-3, 2.0, 1.0],
            pivot_cycle_repeats: 0,
            // A slide's time constant of 0.1 s, at most 5 cm/s (every wheel at 4.2 rad/s for
            // c = 12 mm, an eighth of the default motor's no-load speed): on the benchmark's
            // failures plans come out shorter than on the tracking servo's 1.1 s (README).
            pivot_slide_rate_per_s: 10.0,
            pivot_slide_speed_m_s: 0.05,
            pivot_partial_plans: 0,
            escape_plans_after: 0.5,
            escape_plans_first: true,
            plan_ahead: PlanAhead::Off,
            turn_setup: false,
            leaf_slide: false,
            tube_tracking: false,
            tube_exit_turn: false,
        }
    }
}

impl ControllerParams {
    /// An escape's time budget (s): `max_repetitions` repetitions of two δt halves. Every motion
    /// at a switching point counts against it.
    pub fn escape_budget_s(&self) -> f64 {
        2.0 * self.bracket_dt_s * self.max_repetitions as f64
    }

    /// The run's time limit when `simulation.max_duration_s` leaves it to the default (s), for a
    /// path of nominal duration `path_s`: three times the path, plus two escapes' budgets.
    pub fn default_run_limit_s(&self, path_s: f64) -> f64 {
        3.0 * path_s + 2.0 * self.escape_budget_s()
    }

    /// The shape policy that servos α to `target` with these gains and margins.
    pub(crate) fn shape_policy(&self, target: AlphaPolicy) -> ShapePolicy {
        ShapePolicy {
            target,
            gain: self.alpha_gain,
            end_margin: self.end_margin_m,
            end_margin_fraction: self.end_margin_fraction,
        }
    }

    /// The threshold w of §5.3 (m).
    pub fn escape_clearance_m(&self) -> f64 {
        self.escape_clearance_m
    }

    /// How far ahead the ideal model is run to see switching points coming (s).
    pub fn lookahead_s(&self) -> f64 {
        self.lookahead_s
    }

    /// The tracking policy (`alpha_policy`).
    pub fn tracking_policy(&self) -> ShapePolicy {
        self.shape_policy(self.alpha_policy)
    }
}

/// When the planners run ahead of a switching point (`ControllerParams::plan_ahead`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PlanAhead {
    /// Only at a switching point the look-ahead declares.
    #[default]
    Off,
    /// At a segment's entry, for a pinch met before the segment's end whose brackets have no
    /// escape direction.
    NoDirection,
    /// At a segment's entry, for any pinch met before the segment's end.
    Any,
}

/// A pivot planner search that found no plan (`Controller::fitting_pivot_search`).
#[derive(Debug, Clone)]
struct FailedPivot {
    /// The pinch's path parameter.
    s_ref: f64,
    /// The start's hand axle midpoint h (paper frame, m), θ_R (rad) and path parameter.
    start: (Vector2<f64>, f64, f64),
    /// The motion time the search allowed (s).
    allowed_s: f64,
    /// Its report.
    report: PivotReport,
}

/// Which pivot planner searches the second goal grid is searched by
/// (`ControllerParams::pivot_second_grid`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SecondGrid {
    /// Only by the deep search, on its own: the first grid's search, then where it finds no plan
    /// the deep search on the second grid. Without a deep search (`pivot_deep_expansions = 0`)
    /// the second grid follows the first, as with [`SecondGrid::Each`].
    #[default]
    Deep,
    /// By each search, after the first grid where that finds no plan.
    Each,
}

/// What the controller is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum Phase {
    /// β = +1 with the tracking α policy.
    Tracking,
    /// β = −1, first half of a bracket repetition.
    BracketBack,
    /// β = +1, second half of a bracket repetition.
    BracketForward,
    /// β = +1 with the tracking α policy towards a pinch, to a path parameter the escape search chose.
    Approach,
    /// The path is complete: the wheels stop.
    Done,
    /// A switching point could not be escaped (the reason is in `Event::EscapeFailed`).
    Stuck,
}

impl Phase {
    pub(crate) fn label(&self) -> &'static str {
        match self {
            Phase::Tracking => "tracking",
            Phase::BracketBack => "bracket_back",
            Phase::BracketForward => "bracket_forward",
            Phase::Approach => "approach",
            Phase::Done => "done",
            Phase::Stuck => "stuck",
        }
    }
}

/// Things worth a line in the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Event {
    /// A switching point was seen ahead at path parameter `s`; the first repetition servos as `pattern`.
    SwitchingPoint {
        /// Which kind of switching point (P, Q or R).
        kind: SwitchKind,
        /// Path parameter where it was seen.
        s: f64,
        /// How the first repetition servos α.
        pattern: Pattern,
    },
    /// A bracket repetition starts, servoing α as `pattern` says (`count` from 1).
    Repetition {
        /// Which repetition this is, from 1.
        count: u32,
        /// How this repetition servos α.
        pattern: Pattern,
    },
    /// The look-ahead is clear again after `repetitions` repetitions.
    Escaped {
        /// The kind of the switching point escaped.
        kind: SwitchKind,
        /// Repetitions it took.
        repetitions: u32,
    },
    /// The switching point was given up after `repetitions` repetitions, for `failure`.
    EscapeFailed {
        /// The kind of the switching point given up.
        kind: SwitchKind,
        /// Repetitions spent on it.
        repetitions: u32,
        /// Why it was given up.
        failure: Failure,
    },
    /// The escape search tracks on towards the pinch up to path parameter `to_s` first.
    Approach {
        /// Path parameter the approach tracks to.
        to_s: f64,
    },
    /// The sequence search found `primitives` primitives that escape on the model, spanning path
    /// parameters `s_low`..`s_high`; they run next.
    Sequence {
        /// Primitives in the sequence.
        primitives: u32,
        /// Lowest path parameter the sequence reaches.
        s_low: f64,
        /// Highest path parameter the sequence reaches.
        s_high: f64,
    },
    /// The pivot planner found a plan of `moves` slides and pivots that escapes on the model,
    /// spanning path parameters `s_low`..`s_high`; it runs next.
    PivotPlan {
        /// Moves in the plan (each a slide, then a pivot).
        moves: u32,
        /// Lowest path parameter the plan reaches.
        s_low: f64,
        /// Highest path parameter the plan reaches.
        s_high: f64,
    },
    /// The path was refused before it ran: the feasibility oracle proves that no controller completes
    /// it (`failure` is `Failure::PathInfeasible`, naming the straight and why).
    PathRefused {
        /// Why.
        failure: Failure,
    },
    /// The measured shape is outside H.
    LeftRegion,
    /// s reached 1.
    Completed,
}

impl Event {
    pub(crate) fn label(&self) -> String {
        match self {
            Event::SwitchingPoint { kind, pattern, .. } => {
                format!("switch_{}_{}", kind.label(), pattern.label())
            }
            Event::Repetition { count, pattern } => {
                format!("repetition_{count}_{}", pattern.label())
            }
            Event::Escaped { kind, repetitions } => {
                format!("escaped_{}_after_{repetitions}", kind.label())
            }
            Event::EscapeFailed {
                kind,
                repetitions,
                failure,
            } => {
                format!(
                    "stuck_{}_{}_after_{repetitions}",
                    kind.label(),
                    failure.label()
                )
            }
            Event::Approach { .. } => "approach".into(),
            Event::Sequence { primitives, .. } => format!("sequence_{primitives}"),
            Event::PivotPlan { moves, .. } => format!("pivot_plan_{moves}"),
            Event::PathRefused { failure } => failure.label(),
            Event::LeftRegion => "left_region".into(),
            Event::Completed => "completed".into(),
        }
    }
}

fn target_label(p: AlphaPolicy) -> &'static str {
    match p {
        AlphaPolicy::Mid => "lmid",
        AlphaPolicy::Max => "lmax",
        AlphaPolicy::Min => "lmin",
    }
}

/// What the controller measured: the sheet's pose (world) and the robot's pose relative to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Measurement {
    pub(crate) paper: Pose2,
    pub(crate) shape: Pose2,
}

/// One control step's output, held for `control_period_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Command {
    /// Path parameter at the start of the step.
    pub(crate) s: f64,
    /// β = ṡ·T (dimensionless; +1 is the nominal rate).
    pub(crate) beta: f64,
    /// α = Σω (rad/s).
    pub(crate) alpha: f64,
    /// Wheel speeds ω (rad/s), eq. (6), at the start of the step.
    pub(crate) omega: [f64; 4],
    /// Where α servos during this step.
    pub(crate) target: AlphaPolicy,
    /// How long the command is held (s): the control period, or less so that s lands exactly on the
    /// next corner of the path (x'_P jumps there).
    pub(crate) duration: f64,
    /// The path segment this step runs on.
    pub(crate) segment: usize,
    pub(crate) phase: Phase,
    /// What happened in this step, in order.
    pub(crate) events: Events,
}

/// The events of one control step, in the order they happened. Two at most in practice: the ideal
/// model leaving H and what the step then did, or a switching point and the decision its escape
/// starts with (a switching point is only declared inside H); room is kept for three.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Events([Option<Event>; 3]);

impl Events {
    /// Books `e` after the others (a fourth would replace the third; no step books more than two).
    pub(crate) fn push(&mut self, e: Event) {
        let slot = self.0.iter().position(Option::is_none);
        debug_assert!(
            slot.is_some(),
            "a fourth event in one step: {self:?}, {e:?}"
        );
        self.0[slot.unwrap_or(2)] = Some(e);
    }

    /// Books each of `more` in turn.
    pub(crate) fn extend(&mut self, more: impl IntoIterator<Item = Event>) {
        for e in more {
            self.push(e);
        }
    }

    /// The events in order.
    pub(crate) fn iter(&self) -> impl Iterator<Item = Event> + '_ {
        self.0.iter().flatten().copied()
    }

    /// The last event booked: a stop's reason (`EscapeFailed`, `PathRefused`, `Completed`).
    pub(crate) fn last(&self) -> Option<Event> {
        self.iter().last()
    }

    /// The events' labels joined by `;` (empty when none), as the trajectory's `event` column
    /// holds them.
    pub(crate) fn label(&self) -> String {
        self.iter().map(|e| e.label()).collect::<Vec<_>>().join(";")
    }
}

impl Command {
    /// All wheels at rest at path parameter `s`, held for no time.
    pub(crate) fn stopped(s: f64, phase: Phase, events: Events) -> Self {
        Self {
            s,
            beta: 0.0,
            alpha: 0.0,
            omega: [0.0; 4],
            target: AlphaPolicy::Mid,
            duration: 0.0,
            segment: 0,
            phase,
            events,
        }
    }
}

/// Where α servos in each half of a bracket repetition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Pattern {
    pub(crate) back: AlphaPolicy,
    pub(crate) forward: AlphaPolicy,
}

impl Pattern {
    /// The four ways of servoing to L_max or L_min in each half. The same end in both halves is the
    /// paper's eq. (16)–(18) (net motion along g); opposite ends enclose area in (position along g, s)
    /// and turn θ_R through the bracket [f_β, f_α].
    pub(crate) const ALL: [Pattern; 4] = [
        Pattern {
            back: AlphaPolicy::Max,
            forward: AlphaPolicy::Max,
        },
        Pattern {
            back: AlphaPolicy::Min,
            forward: AlphaPolicy::Min,
        },
        Pattern {
            back: AlphaPolicy::Max,
            forward: AlphaPolicy::Min,
        },
        Pattern {
            back: AlphaPolicy::Min,
            forward: AlphaPolicy::Max,
        },
    ];

    pub(crate) fn label(&self) -> String {
        format!("{}_{}", target_label(self.back), target_label(self.forward))
    }
}

#[derive(Debug, Clone, Copy)]
struct Bracket {
    kind: SwitchKind,
    pattern: Pattern,
    repetitions: u32,
    /// Time left in the back half (s).
    phase_left: f64,
    /// Time at β = 0 before each half, α servoing to that half's end (s): 0 for the paper's halves.
    shift_dt: f64,
    /// Time left in the current shift (s).
    shift_left: f64,
    /// s where the current forward half (or approach) ends: where the repetition started, so each
    /// repetition's net motion of the paper is zero (eq. 18) even when the back half was cut short at
    /// s = 0; or the approach's goal.
    s_return: f64,
    /// The shape and s of the pinch the look-ahead saw when the switching point was declared.
    pinch: (Pose2, f64),
    /// The paper policy's end, chosen once at the switching point.
    paper_end: AlphaPolicy,
    /// The margin from the end as a fraction of LL' in the current repetition.
    end_fraction: f64,
    /// Best score reached at this switching point, and repetitions since it last improved.
    best: Score,
    stale: u32,
    /// Time spent on this switching point so far (s).
    elapsed: f64,
    /// Sequence searches run at this switching point.
    sequences: u32,
    /// Partial pivot plans run at this switching point (`pivot_partial_plans`).
    partials: u32,
    /// The shape the model predicts for the end of the current repetition (`escape_from_model`).
    predicted: Option<Pose2>,
    /// Whether an escape found (a sequence, a pivot plan) was not started because it and then
    /// tracking the rest of the path would not end within the run's time limit: the escape is
    /// then given up as `repetition_budget` (the budget spent is time), not as `no_progress`.
    out_of_time: bool,
}

impl Bracket {
    /// A switching point's escape as it begins at s = `s`: no repetition run, `best` the score there.
    fn begin(
        kind: SwitchKind,
        pinch: (Pose2, f64),
        paper_end: AlphaPolicy,
        s: f64,
        end_fraction: f64,
        best: Score,
    ) -> Self {
        Bracket {
            kind,
            pattern: Pattern::ALL[0],
            repetitions: 0,
            phase_left: 0.0,
            shift_dt: 0.0,
            shift_left: 0.0,
            s_return: s,
            pinch,
            paper_end,
            end_fraction,
            best,
            stale: 0,
            elapsed: 0.0,
            sequences: 0,
            partials: 0,
            predicted: None,
            out_of_time: false,
        }
    }
}

/// One decision of the escape: track on to `approach_to` first (an approach), or run one repetition
/// with `pattern` and a back half of `back_dt` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Plan {
    Approach {
        to_s: f64,
    },
    Repetition {
        pattern: Pattern,
        back_dt: f64,
        /// Time at β = 0 before each half, α servoing to the half's end (s).
        shift_dt: f64,
        /// The margin kept from the end as a fraction of LL' (the paper's policy: what it needs).
        end_fraction: f64,
    },
}

/// The controller of §5 and §6.2.
pub struct Controller {
    kinematics: Kinematics,
    region: Region,
    path: Path,
    params: ControllerParams,
    s: f64,
    phase: Phase,
    bracket: Option<Bracket>,
    outside: bool,
    /// Where α servos while tracking through an in-place turn of the path, chosen when the turn is
    /// entered (`Controller::plan_turn`): the path segment and the policy.
    turn_plan: Option<(usize, ShapePolicy)>,
    /// The primitive being executed and those left of a sequence the search found (`sequence_search`).
    sequence: Option<(Primitive, std::collections::VecDeque<Primitive>)>,
    /// What each sequence search found, in the order they ran.
    searches: Vec<SearchReport>,
    /// What each re-placement search found, in the order they ran.
    replacements: Vec<ReplaceReport>,
    /// Whether the feasibility oracle has been asked about the path (at the first step).
    path_checked: bool,
    /// The tube of the straight being tracked (`tube_tracking`), built where tracking first needed it,
    /// and whether tracking with `alpha_policy` from there crosses the straight on its own.
    tube: Option<(Tube, bool)>,
    /// Where α servos while tracking on a straight move (`tube_tracking`), chosen at every step: the
    /// path segment and the policy.
    straight_plan: Option<(usize, ShapePolicy)>,
    /// Every tube tracking built, in order.
    tubes: Vec<TubeReport>,
    /// The pivot plan being executed (`pivot_planner`).
    pivot: Option<PivotRun>,
    /// What each pivot planner search found, in the order they ran.
    pivot_reports: Vec<PivotReport>,
    /// Time the run has taken so far (s).
    run_time: f64,
    /// The run's time limit (s): `simulation.max_duration_s`, or its default 3T + 4δt·max_repetitions
    /// ([`ControllerParams::default_run_limit_s`]).
    run_limit_s: f64,
    /// The last turn a turn setup was sought at (`turn_setup`).
    setup_tried: Option<usize>,
    /// The last path segment whose run to its end was checked on entry (`plan_ahead`).
    ahead_checked: Option<usize>,
    /// What the planners last gave at the switching point being escaped.
    planner_last: PlannerOutcome,
    /// Where and how the run's switching point was given up, if it was.
    give_up: Option<GiveUpReport>,
    /// The last pivot planner search that found no plan: the shape and s it ran from, its report
    /// (with the moves to its nearest node) and the pinch (`pivot_partial_plans`).
    last_partial: Option<(Pose2, f64, PivotReport, f64)>,
    /// The tracking runs the goal poses of the pivot planner and the re-placement were tested
    /// by ([`StartSearch::goals_at`]): the searches at a pinch and at the pinches after it test
    /// the same poses at the same path corners for longer or shorter runs, and each run goes on
    /// from where it stopped.
    goal_cache: GoalCache,
    /// The pivot planner searches that found no plan: the pinch's path parameter, the start's
    /// hand axle midpoint h, θ_R and s, the motion time they allowed and their report.
    failed_pivots: Vec<FailedPivot>,
}

/// [`Controller`]'s goal pose runs (`goal_cache`).
type GoalCache = std::sync::Mutex<GoalRuns>;

/// A pivot plan being executed: the move under way (sliding first, then pivoting) and those left.
#[derive(Debug, Clone)]
struct PivotRun {
    current: PivotMove,
    rest: std::collections::VecDeque<PivotMove>,
    sliding: bool,
    /// Time spent in the current stage (s).
    stage_time: f64,
    /// Re-plans made from the measured state.
    replans: u32,
    /// The pinch the plan escapes.
    s_ref: f64,
    /// Whether the plan is partial (`pivot_partial_plans`): it ends at the node a failed search
    /// came nearest a goal at, and the planner searches again from there.
    partial: bool,
}

/// What the escape planners (sequence search, pivot planner) last gave at the switching point
/// being escaped (`GiveUpReport`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum PlannerOutcome {
    /// No planner ran at this switching point (the paper policy, the planners off, or given up
    /// before they were asked).
    #[default]
    NotTried,
    /// The four searches a switching point allows were spent.
    SearchesSpent,
    /// A sequence was found and ran.
    SequenceRan,
    /// The pivot planner found a plan and it ran.
    PlanRan,
    /// A partial pivot plan ran (`pivot_partial_plans`).
    PartialRan,
    /// Neither the sequence search nor the pivot planner found anything within their expansions.
    NoPlan {
        /// Nodes the pivot planner expanded (0: it did not run).
        expanded: usize,
        /// Goal poses it steered towards.
        goals: usize,
    },
    /// A plan (or sequence) was found but its motion did not fit what was left of the escape's
    /// time budget or of the run's time limit.
    TooLong {
        /// The plan's motion (s).
        motion_s: f64,
        /// What was left of the escape's budget when it was found (s).
        budget_left_s: f64,
        /// What was left of the run's time limit after tracking the rest of the path at β = 1 (s).
        run_slack_s: f64,
    },
}

/// Bounds of a pivot planner search ([`Controller::pivot_search_with`]); the default is the
/// controller's own at the default parameters (the goal grid is `pivot_goal_offsets` and
/// `pivot_goal_step_deg` in [`Controller::pivot_search`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PivotTuning {
    /// The deduplication cells: of h (m), of θ_R (rad), of s (s of path).
    pub cell: (f64, f64, f64),
    /// The cells times this.
    pub cell_scale: f64,
    /// How far behind the search's s its range and goals reach (δt).
    pub back_dt: f64,
    /// Goal poses per sheet edge along it.
    pub goal_offsets: usize,
    /// Step of the goal poses' headings (deg).
    pub goal_step_deg: f64,
    /// Goals also every this many δt of path back from the pinch (0: only at the corners and
    /// turn middles).
    pub mark_every_dt: f64,
    /// Tracking tests before only the nearest-yet nodes are tested.
    pub max_tests: usize,
    /// Rank (m) per second of motion.
    pub time_weight_m_per_s: f64,
    /// The parking cycles' pivot lengths (δt; 0: unused).
    pub cycle_dt: [f64; 2],
    /// The parking cycles' pivot lengths (δt; 0: unused) from a node farther than `far_m` from a
    /// goal (none: the same as near).
    pub far_cycle_dt: [f64; 2],
    /// Where `far_cycle_dt` takes over (weighted distance to the nearest goal, m).
    pub far_m: f64,
    /// Places a cycle's slides may go to on LL'.
    pub cycle_places: usize,
    /// Halvings of the bisection for a cycle's second slide as far as its pivot back allows
    /// (0: none; `PivotBounds::cycle_extreme_steps`).
    pub cycle_extreme_steps: usize,
    /// The most motion time a plan may take (s; `PivotBounds::max_motion_s`; infinite: no bound).
    pub max_motion_s: f64,
    /// The search's patience (`PivotBounds::patience`; none: `ControllerParams::pivot_patience`).
    pub patience: Option<usize>,
}

impl Default for PivotTuning {
    fn default() -> Self {
        Self {
            cell: (3e-3, 2f64.to_radians(), 1.0),
            cell_scale: 1.0,
            back_dt: 20.0,
            goal_offsets: 11,
            goal_step_deg: 7.5,
            mark_every_dt: 0.0,
            max_tests: 400,
            time_weight_m_per_s: 2e-4,
            cycle_dt: [0.5, 1.0],
            far_cycle_dt: [0.0, 0.0],
            far_m: f64::INFINITY,
            cycle_places: 4,
            cycle_extreme_steps: 0,
            max_motion_s: f64::INFINITY,
            patience: None,
        }
    }
}

/// Where and how a switching point was given up (`Controller::give_up`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GiveUpReport {
    /// Path parameter where the run stopped.
    pub s: f64,
    /// Path parameter of the pinch the look-ahead saw when the switching point was declared.
    pub pinch_s: f64,
    /// The robot's shape at the pinch the look-ahead saw.
    pub pinch_shape: Pose2,
    /// Whether the pinch lies on an in-place turn of the path (else on a straight move).
    pub pinch_on_turn: bool,
    /// Time the escape had spent, and its budget 2δt·max_repetitions (s).
    pub escape_elapsed_s: f64,
    /// The escape's time budget (s).
    pub escape_budget_s: f64,
    /// Time the run had taken, and its limit (s).
    pub run_time_s: f64,
    /// The run's time limit (s).
    pub run_limit_s: f64,
    /// Repetitions spent on the switching point.
    pub repetitions: u32,
    /// What the planners last gave at it.
    pub planner: PlannerOutcome,
}

/// A tube tracking built (`tube_tracking`, `control::tube`): where, and what it held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TubeReport {
    /// Path parameter it was built from.
    pub s: f64,
    /// Path parameter of the straight's exit.
    pub s_exit: f64,
    /// θ_R it was built for (rad).
    pub theta_r: f64,
    /// The tube's value at the robot's offset (m; negative outside the tube).
    pub value_m: f64,
    /// Width of the tube where it was built, and at the exit (m of offset across g).
    pub entry_width_m: f64,
    /// Width at the exit (m).
    pub exit_width_m: f64,
    /// Whether `alpha_policy` alone crossed (and, with `tube_exit_turn`, got through the turn after).
    pub alpha_policy_crosses: bool,
}

impl Controller {
    pub(crate) fn new(
        kinematics: Kinematics,
        region: Region,
        path: Path,
        params: ControllerParams,
    ) -> Self {
        let run_limit_s = params.default_run_limit_s(path.duration());
        Self {
            kinematics,
            region,
            path,
            params,
            s: 0.0,
            phase: Phase::Tracking,
            bracket: None,
            outside: false,
            turn_plan: None,
            sequence: None,
            searches: Vec::new(),
            replacements: Vec::new(),
            path_checked: false,
            tube: None,
            straight_plan: None,
            tubes: Vec::new(),
            pivot: None,
            pivot_reports: Vec::new(),
            run_time: 0.0,
            run_limit_s,
            setup_tried: None,
            ahead_checked: None,
            planner_last: PlannerOutcome::NotTried,
            give_up: None,
            last_partial: None,
            goal_cache: GoalCache::default(),
            failed_pivots: Vec::new(),
        }
    }

    /// The same controller for a run limited to `seconds` (`simulation.max_duration_s`): plans
    /// that would not leave time to track the rest of the path within it are not started.
    pub(crate) fn with_run_limit(mut self, seconds: f64) -> Self {
        self.run_limit_s = seconds;
        self
    }

    /// Where and how this run's switching point was given up, when it was (a diagnostic: what
    /// the escape had left of its budgets and what the planners last gave).
    pub fn give_up(&self) -> Option<&GiveUpReport> {
        self.give_up.as_ref()
    }

    /// Records the give-up of the escape `b` (None: the controller's own, when it runs one).
    fn record_give_up(&mut self, b: Option<Bracket>, s: f64, event: &Option<Event>) {
        let Some(Event::EscapeFailed { repetitions, .. }) = *event else {
            return;
        };
        let Some(b) = b.or(self.bracket) else {
            return;
        };
        let (k, _) = self.path.locate(b.pinch.1.clamp(0.0, 1.0));
        self.give_up = Some(GiveUpReport {
            s,
            pinch_s: b.pinch.1,
            pinch_shape: b.pinch.0,
            pinch_on_turn: matches!(self.path.segments()[k], PathSegment::Turn { .. }),
            escape_elapsed_s: b.elapsed,
            escape_budget_s: self.params.escape_budget_s(),
            run_time_s: self.run_time,
            run_limit_s: self.run_limit_s,
            repetitions,
            planner: self.planner_last,
        });
    }

    /// What each pivot planner search of this run found (`pivot_planner`), in the order they ran.
    pub fn pivot_searches(&self) -> &[PivotReport] {
        &self.pivot_reports
    }

    /// What each re-placement search of this run found (`replacement_search`), in the order they ran.
    pub fn replacement_searches(&self) -> &[ReplaceReport] {
        &self.replacements
    }

    /// Every tube tracking built in this run (`tube_tracking`), in order.
    pub fn tubes(&self) -> &[TubeReport] {
        &self.tubes
    }

    /// What each sequence search of this run found (`sequence_search`), in the order they ran.
    pub fn sequence_searches(&self) -> &[SearchReport] {
        &self.searches
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// The model the controller plans on.
    pub(crate) fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    pub(crate) fn params(&self) -> &ControllerParams {
        &self.params
    }

    pub(crate) fn s(&self) -> f64 {
        self.s
    }

    pub(crate) fn phase(&self) -> Phase {
        self.phase
    }

    fn predictor(&self) -> Predictor<'_> {
        Predictor {
            kinematics: &self.kinematics,
            region: &self.region,
            path: &self.path,
        }
    }

    /// The shape policy that servos to `target` in a bracket half. The paper's keeps no margin from the
    /// end beyond `end_margin_m` and the fraction of LL' its current repetition needed to stay in H on
    /// the model (`Bracket::end_fraction`).
    fn policy(&self, target: AlphaPolicy) -> ShapePolicy {
        self.policy_with(target, self.bracket.map(|b| b.end_fraction))
    }

    fn policy_with(&self, target: AlphaPolicy, fraction: Option<f64>) -> ShapePolicy {
        let mut p = self.params.shape_policy(target);
        if target != AlphaPolicy::Mid {
            match (self.params.switching_policy, fraction) {
                (_, Some(f)) => p.end_margin_fraction = f,
                (SwitchingPolicy::Paper, None) => p.end_margin_fraction = 0.0,
                (SwitchingPolicy::Search, None) => {}
            }
        }
        p
    }

    /// Runs one bracket repetition on the model from (shape, s) with a back half of `back_dt`, each
    /// half preceded by `shift_dt` at β = 0: `(shape, s, stayed in H)`.
    fn model_repetition(
        &self,
        shape: Pose2,
        s: f64,
        pattern: Pattern,
        back_dt: f64,
        shift_dt: f64,
        fraction: Option<f64>,
    ) -> (Pose2, f64, bool) {
        let p = self.predictor();
        let h = self.params.lookahead_step_s;
        // The model steps 50 ms with a midpoint rule; the loop holds commands and integrates finer. A
        // quarter millimetre of wheel clearance on the model covers the difference (measured on the
        // benchmark: the deepest excursion without it was 0.19 mm).
        // Where the robot already stands closer than that, it must not get closer than half its
        // clearance now.
        let need = MODEL_ROOM_M.min(0.5 * self.region.min_clearance(&shape));
        let room = |r: &super::Rollout| r.stayed_in_h && r.min_clearance >= need;
        let back_policy = self.policy_with(pattern.back, fraction);
        let forward_policy = self.policy_with(pattern.forward, fraction);
        let shift = |x: Pose2, s: f64, policy: &ShapePolicy| {
            if shift_dt > 0.0 {
                let r = p.rollout(x, s, 0.0, policy, shift_dt, h);
                room(&r).then_some(r.end_shape)
            } else {
                Some(x)
            }
        };
        let Some(shape) = shift(shape, s, &back_policy) else {
            return (shape, s, false);
        };
        let back = p.rollout(shape, s, -1.0, &back_policy, back_dt, h);
        if !room(&back) {
            return (back.end_shape, back.end_s, false);
        }
        // Forward until the paper is back where it started (the back half may have been cut at s = 0).
        let forward_time = (s - back.end_s) * self.path.duration();
        if forward_time <= 0.0 {
            return (back.end_shape, back.end_s, true);
        }
        let Some(turned) = shift(back.end_shape, back.end_s, &forward_policy) else {
            return (back.end_shape, back.end_s, false);
        };
        let fwd = p.rollout(turned, back.end_s, 1.0, &forward_policy, forward_time, h);
        (fwd.end_shape, fwd.end_s, room(&fwd))
    }

    /// Whether tracking anticipates the path's turns (`turn_anticipation`, under the search policy only:
    /// the paper's controller tracks with eq. (15) throughout).
    fn anticipates(&self) -> bool {
        self.params.turn_anticipation && self.params.switching_policy == SwitchingPolicy::Search
    }

    /// The turn-tracking policy in force at s, if any.
    fn turn_policy_at(&self, s: f64) -> Option<(usize, ShapePolicy)> {
        self.turn_plan
            .or(self.straight_plan)
            .filter(|(k, _)| self.path.locate(s + 1e-9).0 == *k)
    }

    /// The path parameter where the straight that holds s ends (the next turn, or the path's end).
    fn straight_exit(&self, s: f64) -> f64 {
        let (k, _) = self.path.locate(s + 1e-9);
        let segs = self.path.segments();
        let mut j = k;
        while j + 1 < segs.len() && matches!(segs[j + 1], PathSegment::Line { .. }) {
            j += 1;
        }
        self.path.s_breaks()[j + 1]
    }

    /// Whether tracking from `x` at the end of a straight (`s_exit`) gets through the turn that follows
    /// and the segment after it with LL' above the switching threshold, α held at one place of LL'
    /// through the turn (λ = 0, ±0.3, ±0.6, ±0.9: what `plan_turn` chooses among); `true` at the
    /// path's end or where no turn follows.
    fn turn_after_is_clear(&self, x: Pose2, s_exit: f64) -> bool {
        let (k, _) = self.path.locate(s_exit + 1e-9);
        if s_exit >= 1.0 - 1e-12 || !matches!(self.path.segments()[k], PathSegment::Turn { .. }) {
            return true;
        }
        let t_path = self.path.duration();
        let br = self.path.s_breaks();
        let turn = (br[k + 1] - s_exit) * t_path;
        let after = (br[(k + 2).min(br.len() - 1)] - br[k + 1]) * t_path + self.params.lookahead_s;
        let h = self.params.lookahead_step_s;
        let p = self.predictor();
        let tracking = self.params.tracking_policy();
        [0.0, -0.3, 0.3, -0.6, 0.6, -0.9, 0.9]
            .into_iter()
            .any(|lambda| {
                let r = p.rollout(
                    x,
                    s_exit,
                    1.0,
                    &place_policy(tracking, lambda),
                    turn.max(h),
                    h,
                );
                r.stayed_in_h
                    && r.min_clearance >= MODEL_ROOM_M
                    && r.min_length >= self.params.switch_length_m
                    && p.clear_run(
                        r.end_shape,
                        r.end_s,
                        &tracking,
                        after,
                        h,
                        self.params.switch_length_m,
                    )
                    .clear
            })
    }

    /// Tube following on a straight move (`tube_tracking`, `control::tube`): the tube of the rest of
    /// the straight is built when tracking first needs it (again when the measured θ_R is half a
    /// degree off the tube's, or s is outside it), and, unless `alpha_policy` crosses the straight
    /// from there on its own, the place on LL' that keeps the offset deepest in it over the
    /// look-ahead is chosen at every step. Outside the tube, `alpha_policy`.
    fn plan_straight(&mut self, shape: Pose2, s: f64) {
        self.straight_plan = None;
        if !(self.params.tube_tracking && self.params.switching_policy == SwitchingPolicy::Search) {
            return;
        }
        let (k, _) = self.path.locate(s + 1e-9);
        if !matches!(self.path.segments()[k], PathSegment::Line { .. }) {
            return;
        }
        let stale = self.tube.as_ref().is_none_or(|(t, _)| {
            let (a, b) = t.s_range();
            s < a - 1e-12
                || s > b + 1e-12
                || wrap_angle(t.theta_at(s) - shape.theta).abs() > 0.5f64.to_radians()
        });
        if stale {
            let p = self.predictor();
            let threshold = 2.0 * self.params.escape_clearance_m;
            let s_exit = self.straight_exit(s);
            let exit = |x: Pose2| self.turn_after_is_clear(x, s_exit);
            let exit_ref: Option<&dyn Fn(Pose2) -> bool> =
                self.params.tube_exit_turn.then_some(&exit);
            self.tube = Tube::build_with_exit(&p, s, shape.theta, threshold, exit_ref).map(|t| {
                let rest = (t.s_range().1 - s) * self.path.duration();
                let run = p.rollout(
                    shape,
                    s,
                    1.0,
                    &self.params.tracking_policy(),
                    rest.max(self.params.lookahead_step_s),
                    self.params.lookahead_step_s,
                );
                let crosses = run.stayed_in_h
                    && run.min_length >= threshold
                    && (!self.params.tube_exit_turn || exit(run.end_shape));
                (t, crosses)
            });
            if let Some((t, crosses)) = self.tube.as_ref() {
                let (entry_width_m, exit_width_m) = t.width();
                self.tubes.push(TubeReport {
                    s,
                    s_exit: t.s_range().1,
                    theta_r: shape.theta,
                    value_m: t.value_of(s, &shape.position()),
                    entry_width_m,
                    exit_width_m,
                    alpha_policy_crosses: *crosses,
                });
            }
        }
        // Where `alpha_policy` crosses on its own it is kept: what it leaves for the turn after the
        // straight is what the turn's plan was made for.
        let Some((tube, false)) = self.tube.as_ref() else {
            return;
        };
        let horizon = self.params.lookahead_s / self.path.duration();
        if let Some(lambda) = tube.choose(&self.region, &shape, s, horizon) {
            self.straight_plan = Some((k, place_policy(self.params.tracking_policy(), lambda)));
        }
    }

    /// Anticipation at an in-place turn (the paper's "choose the policy", §5.1, done on the model):
    /// while the sheet turns, where the robot stands along g sets how fast θ_R drifts (the θ-row of
    /// F·x'_P depends on the robot's position relative to the turn's centre), so α during the turn
    /// chooses θ_R at its end — and θ_R at the start of the straight move that follows decides whether
    /// that move meets R, where nothing at fixed s turns θ_R (rank 3). Each candidate place on LL'
    /// (λ from −0.9, near L_max, over L_mid, 0, to 0.9, near L_min; a grid of 0.3 refined to 0.011) is
    /// run on the model through the rest of the turn, keeping the escapes' room from every edge, then
    /// tracking on with `alpha_policy` to the end of the next segment and a look-ahead beyond, and
    /// scored by how far that gets before LL' closes below the switching threshold. The best replaces
    /// L_mid only when its run is clear and L_mid's is not.
    fn plan_turn(&mut self, shape: Pose2, s: f64) {
        if !self.anticipates() {
            return;
        }
        let (k, _) = self.path.locate(s + 1e-9);
        if !matches!(self.path.segments()[k], PathSegment::Turn { .. }) {
            self.turn_plan = None;
            return;
        }
        if self.turn_plan.is_some_and(|(pk, _)| pk == k) {
            return;
        }
        let t_path = self.path.duration();
        let br = self.path.s_breaks();
        let turn_left = (br[k + 1] - s) * t_path;
        let after = (br[(k + 2).min(br.len() - 1)] - br[k + 1]) * t_path + self.params.lookahead_s;
        let h = self.params.lookahead_step_s;
        let room = MODEL_ROOM_M.min(0.5 * self.region.min_clearance(&shape));
        let tracking = self.params.tracking_policy();
        let p = self.predictor();
        let tube_on = self.params.tube_tracking
            && matches!(
                self.path.segments().get(k + 1),
                Some(PathSegment::Line { .. })
            );
        let next_tube = |x: Pose2, s_end: f64| {
            tube_on
                .then(|| Tube::build(&p, s_end, x.theta, 2.0 * self.params.escape_clearance_m))
                .flatten()
        };
        let score_of = |pol: &ShapePolicy| -> Option<Score> {
            let r = p.rollout(shape, s, 1.0, pol, turn_left.max(h), h);
            if !r.stayed_in_h || r.min_clearance < room {
                return None;
            }
            if r.min_length < self.params.switch_length_m {
                return Some(Score {
                    clear: false,
                    s_reached: r.pinch_s,
                    min_length: r.min_length,
                });
            }
            // With tube following, a turn that leaves the robot in the next straight's tube clears
            // all of that straight (`control::tube`), the tube's value (the least slack of LL' over
            // 2w on the way) ranking such ends.
            if let Some(tube) = next_tube(r.end_shape, r.end_s) {
                let v = tube.value_of(r.end_s, &r.end_shape.position());
                if v >= 0.0 {
                    return Some(Score {
                        clear: true,
                        s_reached: tube.s_range().1,
                        min_length: (2.0 * self.params.escape_clearance_m + v).min(r.min_length),
                    });
                }
            }
            let c = p.clear_run(
                r.end_shape,
                r.end_s,
                &tracking,
                after,
                h,
                self.params.switch_length_m,
            );
            Some(Score {
                clear: c.clear,
                s_reached: c.s_reached,
                min_length: c.min_length.min(r.min_length),
            })
        };
        // Only a plan that keeps the whole horizon clear replaces L_mid: where every candidate meets a
        // switching point, the escape from L_mid's (measured on the benchmark) does better than
        // meeting another one a little later. So where L_mid's own run is clear, L_mid is the plan
        // and no candidate is run.
        let mid = score_of(&tracking);
        if mid.is_some_and(|m| m.clear) {
            self.turn_plan = Some((k, tracking));
            return;
        }
        // λ ∈ [−0.9, 0.9]: the place on LL' from L_max (−1) over L_mid (0) to L_min (+1).
        let at = |lambda: f64| place_policy(tracking, lambda);
        let mut best = (0.0, mid);
        let consider = |lambda: f64, best: &mut (f64, Option<Score>)| {
            if let Some(sc) = score_of(&at(lambda)) {
                if best.1.as_ref().is_none_or(|b| sc.beats(b)) {
                    *best = (lambda, Some(sc));
                }
            }
        };
        for lambda in [-0.9, -0.6, -0.3, 0.3, 0.6, 0.9] {
            consider(lambda, &mut best);
        }
        // θ_R at the end of the turn is monotone in λ and the straight move that follows may need it
        // to a degree (an unstable heading when the sheet moves towards the robot): refine.
        for step in [0.1, 0.033, 0.011] {
            let c = best.0;
            for lambda in [c - step, c + step] {
                if lambda.abs() <= 0.9 + 1e-9 {
                    consider(lambda, &mut best);
                }
            }
        }
        let best = if best.1.is_some_and(|b| b.clear) {
            (at(best.0), best.1)
        } else {
            (tracking, None)
        };
        self.turn_plan = Some((k, best.0));
    }

    /// The look-ahead of tracking: β = +1, α as tracking servos it (the turn's plan through the rest
    /// of the turn, `alpha_policy` after it).
    fn tracking_lookahead(&self, shape: Pose2, s: f64) -> super::Rollout {
        self.tracking_rollout(shape, s, self.params.lookahead_s)
    }

    /// Tracking run on the model for `look` seconds from (shape, s): the turn's plan through the
    /// rest of the turn, `alpha_policy` after it.
    fn tracking_rollout(&self, shape: Pose2, s: f64, look: f64) -> super::Rollout {
        // Its answers are whether it stays in H and LL′'s length against `switch_length_m` (a
        // switching point) and 2w (clear). The coarse run is kept only where it answers them by
        // `COARSE_MARGIN_M` (`Rollout::coarse_stands`); any other answer (a closing, a near one,
        // H left or nearly) is the fine run's, so every switching point and every "not clear" is
        // decided on the fine step's shapes.
        let watch = self
            .params
            .switch_length_m
            .max(2.0 * self.params.escape_clearance_m)
            + COARSE_MARGIN_M;
        if self.params.lookahead_max_step_s > self.params.lookahead_step_s {
            let coarse = super::Coarse {
                max_step: self.params.lookahead_max_step_s,
                watch,
            };
            let r = self.tracking_rollout_with(shape, s, look, Some(coarse));
            if r.coarse_stands(watch) {
                return r;
            }
        }
        self.tracking_rollout_with(shape, s, look, None)
    }

    /// [`Self::tracking_rollout`] at the fine step throughout, or with `coarse` steps.
    fn tracking_rollout_with(
        &self,
        shape: Pose2,
        s: f64,
        look: f64,
        coarse: Option<super::Coarse>,
    ) -> super::Rollout {
        let Some((k, pol)) = self.turn_policy_at(s) else {
            let pol = self.policy(self.params.alpha_policy);
            return self.predictor().rollout_watched(
                shape,
                s,
                1.0,
                &pol,
                look,
                self.params.lookahead_step_s,
                coarse,
            );
        };
        let p = self.predictor();
        let h = self.params.lookahead_step_s;
        let turn_left = (self.path.s_breaks()[k + 1] - s) * self.path.duration();
        if turn_left >= look - 1e-9 {
            return p.rollout_watched(shape, s, 1.0, &pol, look, h, coarse);
        }
        let first = p.rollout_watched(shape, s, 1.0, &pol, turn_left.max(1e-6), h, coarse);
        if !first.stayed_in_h {
            return first;
        }
        let rest = p.rollout_watched(
            first.end_shape,
            first.end_s,
            1.0,
            &self.params.tracking_policy(),
            look - turn_left,
            h,
            coarse,
        );
        let (pinch_state, pinch_s) = if rest.min_length < first.min_length {
            (rest.pinch_state, rest.pinch_s)
        } else {
            (first.pinch_state, first.pinch_s)
        };
        super::Rollout {
            min_length: first.min_length.min(rest.min_length),
            min_clearance: first.min_clearance.min(rest.min_clearance),
            stayed_in_h: rest.stayed_in_h,
            end_shape: rest.end_shape,
            end_s: rest.end_s,
            pinch_state,
            pinch_s,
        }
    }

    /// The look-ahead with β = +1 under a policy.
    fn lookahead(&self, shape: Pose2, s: f64, target: AlphaPolicy) -> super::Rollout {
        let pol = self.policy(target);
        self.predictor().rollout(
            shape,
            s,
            1.0,
            &pol,
            self.params.lookahead_s,
            self.params.lookahead_step_s,
        )
    }

    /// Whether a look-ahead keeps the clearance w of §5.3 at both ends of LL'.
    fn clear(&self, look: &super::Rollout) -> bool {
        look.stayed_in_h && look.min_length >= 2.0 * self.params.escape_clearance_m
    }

    /// The score of a state (`Score`): tracking run on the model over twice the look-ahead.
    fn score(&self, shape: Pose2, s: f64) -> Score {
        let run = self.predictor().clear_run(
            shape,
            s,
            &self.params.tracking_policy(),
            2.0 * self.params.lookahead_s,
            self.params.lookahead_step_s,
            2.0 * self.params.escape_clearance_m,
        );
        Score {
            clear: run.clear,
            s_reached: run.s_reached,
            min_length: run.min_length,
        }
    }

    /// The next decision at a switching point, or why there is none.
    fn plan(&self, shape: Pose2, s: f64, b: &Bracket) -> Result<Plan, ()> {
        let dt = self.params.bracket_dt_s;
        match self.params.switching_policy {
            SwitchingPolicy::Paper => {
                let pattern = Pattern {
                    back: b.paper_end,
                    forward: b.paper_end,
                };
                // A repetition that would leave H on the model is not executed: the margin from the end
                // grows, then δt halves, until the model stays in H, with some room for the held
                // commands of the real loop (a fifth of the margin the model needed, at least 0.05).
                let mut back_dt = dt;
                for _ in 0..4 {
                    for fraction in [0.0, 0.1, 0.2, 0.3] {
                        let f = if fraction > 0.0 { fraction + 0.05 } else { 0.0 };
                        if self
                            .model_repetition(shape, s, pattern, back_dt, 0.0, Some(fraction))
                            .2
                            && self
                                .model_repetition(shape, s, pattern, back_dt, 0.0, Some(f))
                                .2
                        {
                            return Ok(Plan::Repetition {
                                pattern,
                                back_dt,
                                shift_dt: 0.0,
                                end_fraction: f,
                            });
                        }
                    }
                    back_dt *= 0.5;
                }
                Err(())
            }
            SwitchingPolicy::Search => {
                let t_path = self.path.duration();
                let tracking = self.params.tracking_policy();
                let room = MODEL_ROOM_M.min(0.5 * self.region.min_clearance(&shape));
                // Back halves: δt and δt/2, and back into the middle of the turn before this straight
                // move (at most 10δt back): while the sheet only translates θ_R cannot change at fixed
                // s (rank 3), but it can there.
                let mut backs = vec![dt, 0.5 * dt];
                let (seg, _) = self.path.locate(s);
                if seg > 0
                    && matches!(self.path.segments()[seg], PathSegment::Line { .. })
                    && matches!(self.path.segments()[seg - 1], PathSegment::Turn { .. })
                {
                    let br = self.path.s_breaks();
                    let back = (s - 0.5 * (br[seg - 1] + br[seg])) * t_path;
                    if back > dt && back <= 10.0 * dt {
                        backs.push(back);
                    }
                }
                // Each half as the paper has it, or preceded by a shift at β = 0 to its end (two time
                // constants of the α servo): the halves then run at the ends, and the area the
                // repetition encloses in (position along g, s) — what the bracket [f_β, f_α] turns
                // θ_R by — is not eaten by the servo's transit.
                let shifts: &[f64] = if self.params.bracket_shift {
                    &[0.0, self.shift_time()]
                } else {
                    &[0.0]
                };
                // The best repetition from (x0, s0), scored after `probe_repetitions` of it.
                let best_from = |x0: Pose2, s0: f64| {
                    let mut best: Option<(Pattern, f64, f64, Score)> = None;
                    for pattern in Pattern::ALL {
                        for (&back_dt, &shift_dt) in backs
                            .iter()
                            .flat_map(|b| shifts.iter().map(move |h| (b, h)))
                        {
                            let (mut x, mut ss) = (x0, s0);
                            let mut ok = true;
                            for _ in 0..self.params.probe_repetitions.max(1) {
                                let (nx, ns, stayed) =
                                    self.model_repetition(x, ss, pattern, back_dt, shift_dt, None);
                                if !stayed {
                                    ok = false;
                                    break;
                                }
                                (x, ss) = (nx, ns);
                            }
                            if !ok {
                                continue;
                            }
                            let sc = self.score(x, ss);
                            if best.as_ref().is_none_or(|(_, _, _, bs)| sc.beats(bs)) {
                                best = Some((pattern, back_dt, shift_dt, sc));
                            }
                        }
                    }
                    best
                };
                let here = best_from(shape, s);
                let now = self.score(shape, s);
                if let Some((pattern, back_dt, shift_dt, sc)) = here {
                    if sc.beats(&now) {
                        return Ok(Plan::Repetition {
                            pattern,
                            back_dt,
                            shift_dt,
                            end_fraction: self.params.end_margin_fraction,
                        });
                    }
                }
                // No repetition here improves: try approaching the pinch first (half and nine tenths
                // of the way the look-ahead sees to it, and δt of path when that is short of it).
                let look = self.lookahead(shape, s, self.params.alpha_policy);
                let to_pinch = (look.pinch_s - s) * t_path;
                let mut advances = Vec::new();
                if !self.clear(&look) && to_pinch > self.params.control_period_s {
                    advances.extend([0.5 * to_pinch, 0.9 * to_pinch]);
                    if dt < 0.5 * to_pinch {
                        advances.push(dt);
                    }
                }
                let mut best_approach: Option<(f64, Score)> = None;
                for advance in advances {
                    let to_s = (s + advance / t_path).min(1.0);
                    let r = self.predictor().rollout(
                        shape,
                        s,
                        1.0,
                        &tracking,
                        (to_s - s) * t_path,
                        self.params.lookahead_step_s,
                    );
                    if !r.stayed_in_h
                        || r.min_clearance < room
                        || r.min_length < self.params.switch_length_m
                    {
                        continue;
                    }
                    if let Some((_, _, _, sc)) = best_from(r.end_shape, r.end_s) {
                        if best_approach.as_ref().is_none_or(|(_, bs)| sc.beats(bs)) {
                            best_approach = Some((r.end_s, sc));
                        }
                    }
                }
                match (here, best_approach) {
                    (Some((_, _, _, h)), Some((to_s, a))) if a.beats(&h) => {
                        Ok(Plan::Approach { to_s })
                    }
                    (None, Some((to_s, _))) => Ok(Plan::Approach { to_s }),
                    (Some((pattern, back_dt, shift_dt, _)), _) => Ok(Plan::Repetition {
                        pattern,
                        back_dt,
                        shift_dt,
                        end_fraction: self.params.end_margin_fraction,
                    }),
                    (None, None) => Err(()),
                }
            }
        }
    }

    /// Whether the escape of `b` starts with the sequence search and the pivot planner
    /// (`escape_plans_first`): when the brackets at its pinch do not span the direction that opens
    /// LL' at fixed s (`no_escape_direction`'s test), which repetitions then cannot change.
    fn plans_first(&self, b: &Bracket) -> bool {
        self.params.escape_plans_first
            && self.params.switching_policy == SwitchingPolicy::Search
            && !escape_span(
                &self.kinematics,
                &self.region,
                &self.path,
                &b.pinch.0,
                b.pinch.1,
            )
            .has_direction()
    }

    /// Planning ahead (`plan_ahead`): at the first tracking step in a path segment, tracking is run
    /// on the model to the segment's end and a look-ahead beyond; where that meets a pinch whose
    /// brackets have no escape direction (`no_direction`, the test of [`Self::plans_first`]) or
    /// any pinch (`any`), the sequence search and the pivot planner run at once for it, from here. What they find starts as the escape of a switching
    /// point (its event is returned); where they find nothing, tracking goes on and the look-ahead
    /// declares the switching point when it comes.
    fn plan_ahead(&mut self, shape: Pose2) -> Option<[Event; 2]> {
        if !(self.params.plan_ahead != PlanAhead::Off
            && self.params.pivot_planner
            && self.params.switching_policy == SwitchingPolicy::Search)
        {
            return None;
        }
        let (k, _) = self.path.locate(self.s + 1e-9);
        if self.ahead_checked == Some(k) {
            return None;
        }
        self.ahead_checked = Some(k);
        let t_path = self.path.duration();
        let to_end = (self.path.s_breaks()[k + 1] - self.s) * t_path;
        let look = self.params.lookahead_s;
        if to_end <= 1e-9 {
            return None;
        }
        let run = self.tracking_rollout(shape, self.s, to_end + look);
        if run.min_length >= self.params.switch_length_m && run.stayed_in_h {
            return None;
        }
        let (pinch_shape, pinch) = run.pinch_state?;
        // Within the look-ahead the switching point is declared as usual.
        if (run.pinch_s - self.s) * t_path <= look + 1e-9 {
            return None;
        }
        let kind = self
            .region
            .classify(&pinch_shape, &pinch, self.params.escape_clearance_m);
        let end = paper_end(
            &self.kinematics,
            &self.region,
            &self.path,
            kind,
            &pinch_shape,
            &pinch,
            run.pinch_s,
        );
        let mut b = Bracket::begin(
            kind,
            (pinch_shape, run.pinch_s),
            end,
            self.s,
            self.params.end_margin_fraction,
            self.score(shape, self.s),
        );
        let no_direction = !escape_span(
            &self.kinematics,
            &self.region,
            &self.path,
            &b.pinch.0,
            b.pinch.1,
        )
        .has_direction();
        if (self.params.plan_ahead == PlanAhead::NoDirection && !no_direction)
            || !self.ends_in_time(0.0, self.s, 1.0)
        {
            return None;
        }
        let first = self.try_sequence(&mut b, shape)?;
        self.bracket = Some(b);
        Some([
            Event::SwitchingPoint {
                kind,
                s: self.s,
                pattern: b.pattern,
            },
            first,
        ])
    }

    /// Why the switching point `b` is given up: the run's time (an escape was found that would not
    /// end in time), no escape direction at the pinch (with the rank found), a pinch too early in
    /// the path to back up from, or no progress.
    fn failure(&self, b: &Bracket, s: f64) -> Failure {
        if b.out_of_time {
            return Failure::RepetitionBudget;
        }
        if s * self.path.duration() < 0.25 * self.params.bracket_dt_s {
            return Failure::StartInfeasible;
        }
        let span = escape_span(
            &self.kinematics,
            &self.region,
            &self.path,
            &b.pinch.0,
            b.pinch.1,
        );
        if span.has_direction() {
            Failure::NoProgress
        } else {
            Failure::NoEscapeDirection { rank: span.rank }
        }
    }

    /// The commanded paper velocity ẋ_P* = x'_P(s)·β/T + K·(x_P(s) − x̂_P) (world frame).
    fn paper_velocity(
        &self,
        segment: usize,
        s: f64,
        beta: f64,
        measured_paper: &Pose2,
    ) -> Vector3<f64> {
        let (target, tangent) = self.path.paper_pose_and_tangent_on(segment, s);
        let k = self.params.feedback_gain;
        let err = Vector3::new(
            target.x - measured_paper.x,
            target.y - measured_paper.y,
            wrap_angle(target.theta - measured_paper.theta),
        );
        tangent * (beta / self.path.duration())
            + Vector3::new(k[0] * err.x, k[1] * err.y, k[2] * err.z)
    }

    /// One control step from a measurement: the command to hold for `control_period_s`.
    pub(crate) fn step(&mut self, m: &Measurement) -> Command {
        let dt = self.params.control_period_s;
        let s_now = self.s;
        let seg = self.region.segment(&m.shape);
        let mut events = Events::default();
        if seg.is_none() && !self.outside {
            events.push(Event::LeftRegion);
        }
        self.outside = seg.is_none();

        let (beta, target) = match self.phase {
            Phase::Done | Phase::Stuck => {
                return Command::stopped(s_now, self.phase, events);
            }
            Phase::Tracking => {
                if !self.path_checked {
                    self.path_checked = true;
                    // A path no controller completes is refused before anything runs.
                    if let Err(proof) = Oracle::new(&self.region, 0.0).check(&self.path) {
                        self.phase = Phase::Stuck;
                        events.push(Event::PathRefused {
                            failure: proof.failure(),
                        });
                        return Command::stopped(s_now, self.phase, events);
                    }
                }
                if self.s >= 1.0 {
                    self.phase = Phase::Done;
                    events.push(Event::Completed);
                    return Command::stopped(s_now, self.phase, events);
                }
                let mut policy = self.params.alpha_policy;
                if seg.is_some() {
                    self.plan_turn(m.shape, self.s);
                    self.plan_straight(m.shape, self.s);
                }
                if let Some((k, p)) = self.turn_plan.or(self.straight_plan) {
                    if self.path.locate(self.s + 1e-9).0 == k {
                        policy = p.target;
                    }
                }
                let look = if seg.is_some() {
                    Some(self.tracking_lookahead(m.shape, self.s))
                } else {
                    None
                };

                match look {
                    Some(look)
                        if look.min_length < self.params.switch_length_m || !look.stayed_in_h =>
                    {
                        let (kind, pinch, paper_end) = match look.pinch_state {
                            Some((shape, pinch)) => {
                                let kind = self.region.classify(
                                    &shape,
                                    &pinch,
                                    self.params.escape_clearance_m,
                                );
                                let s_pinch = look.pinch_s;
                                let end = paper_end(
                                    &self.kinematics,
                                    &self.region,
                                    &self.path,
                                    kind,
                                    &shape,
                                    &pinch,
                                    s_pinch,
                                );
                                (kind, (shape, s_pinch), end)
                            }
                            None => (
                                seg.map_or(SwitchKind::Q, |p| p.switch_kind()),
                                (m.shape, self.s),
                                AlphaPolicy::Max,
                            ),
                        };
                        self.planner_last = PlannerOutcome::NotTried;
                        let mut b = Bracket::begin(
                            kind,
                            pinch,
                            paper_end,
                            self.s,
                            self.params.end_margin_fraction,
                            self.score(m.shape, self.s),
                        );
                        // A new escape is not begun when tracking the rest of the path would not
                        // end within the run's time, nor is its first decision run when that
                        // decision's least time ([`Self::plan_in_time`]) and then the rest would
                        // not: it is given up as the budget spent (the budget is time).
                        let out_of_time = !self.ends_in_time(0.0, self.s, 1.0);
                        // The escape's first decision (none when it is a first repetition, whose
                        // pattern the switching point names), or why it is given up.
                        let mut pattern = None;
                        let started = if out_of_time {
                            Err(Failure::RepetitionBudget)
                        } else if let Some(first) = self.turn_setup(&mut b, m.shape).or_else(|| {
                            if self.plans_first(&b) {
                                self.try_sequence(&mut b, m.shape)
                            } else {
                                None
                            }
                        }) {
                            Ok(Some(first))
                        } else {
                            match self.plan(m.shape, self.s, &b) {
                                Ok(plan) if !self.plan_in_time(&plan) => {
                                    Err(Failure::RepetitionBudget)
                                }
                                Ok(plan) => {
                                    b.predicted = self.predicted_end(m.shape, plan);
                                    match self.start_plan(&mut b, plan) {
                                        Event::Repetition { pattern: p, .. } => {
                                            pattern = Some(p);
                                            Ok(None)
                                        }
                                        first => Ok(Some(first)),
                                    }
                                }
                                Err(()) => self
                                    .try_sequence(&mut b, m.shape)
                                    .or_else(|| self.try_partial(&mut b, m.shape))
                                    .map(Some)
                                    .ok_or_else(|| self.failure(&b, self.s)),
                            }
                        };
                        match started {
                            Ok(first) => {
                                events.push(Event::SwitchingPoint {
                                    kind,
                                    s: self.s,
                                    pattern: pattern.unwrap_or(b.pattern),
                                });
                                events.extend(first);
                                self.bracket = Some(b);
                            }
                            Err(failure) => {
                                self.phase = Phase::Stuck;
                                let e = Event::EscapeFailed {
                                    kind,
                                    repetitions: 0,
                                    failure,
                                };
                                self.record_give_up(Some(b), s_now, &Some(e));
                                events.push(e);
                                return Command::stopped(s_now, self.phase, events);
                            }
                        }
                        self.half_target()
                    }
                    Some(_) => match self.plan_ahead(m.shape) {
                        Some(e) => {
                            events.extend(e);
                            self.half_target()
                        }
                        None => (1.0, policy),
                    },
                    _ => (1.0, policy),
                }
            }
            Phase::BracketBack | Phase::BracketForward | Phase::Approach => {
                if self.pivot.is_some() {
                    match self.pivot_step(m, seg.is_some()) {
                        Ok(e) => events.extend(e),
                        Err(e) => {
                            self.phase = Phase::Stuck;
                            self.record_give_up(None, s_now, &Some(e));
                            events.push(e);
                            return Command::stopped(s_now, self.phase, events);
                        }
                    }
                    // The plan may have ended in a decision that starts a repetition or a sequence.
                    self.half_target()
                } else if self.sequence.is_some() {
                    match self.sequence_step(m, seg.is_some()) {
                        Ok(e) => events.extend(e),
                        Err(e) => {
                            self.phase = Phase::Stuck;
                            self.record_give_up(None, s_now, &Some(e));
                            events.push(e);
                            return Command::stopped(s_now, self.phase, events);
                        }
                    }
                    // The sequence may have ended in a decision that starts a repetition.
                    self.half_target()
                } else {
                    let b = self
                        .bracket
                        .as_mut()
                        .expect("a bracket phase has its bracket");
                    let shifting = matches!(self.phase, Phase::BracketBack | Phase::BracketForward)
                        && b.shift_left > 1e-9;
                    let half_done = !shifting
                        && match self.phase {
                            Phase::BracketBack => b.phase_left <= 1e-9 || self.s <= 0.0,
                            _ => self.s >= b.s_return - 1e-12,
                        };
                    if half_done {
                        if self.phase == Phase::BracketBack {
                            self.phase = Phase::BracketForward;
                            b.shift_left = b.shift_dt;
                        } else {
                            let repeated = self.phase == Phase::BracketForward;
                            if repeated {
                                b.repetitions += 1;
                            }
                            let b = *b;
                            match self.next_decision(b, m, seg.is_some(), repeated) {
                                Ok(e) => events.extend(e),
                                Err(e) => {
                                    self.phase = Phase::Stuck;
                                    self.record_give_up(None, s_now, &Some(e));
                                    events.push(e);
                                    return Command::stopped(s_now, self.phase, events);
                                }
                            }
                        }
                    }
                    self.half_target()
                }
            }
        };
        let t_path = self.path.duration();
        let mut s_next = (s_now + beta * dt / t_path).clamp(0.0, 1.0);
        // Stop at a corner of the path rather than step across it.
        // The forward half of a repetition ends where the repetition began.
        if let (Phase::BracketForward | Phase::Approach, Some(b), None, None) = (
            self.phase,
            self.bracket.as_ref(),
            self.sequence.as_ref(),
            self.pivot.as_ref(),
        ) {
            s_next = s_next.min(b.s_return);
        }
        // A pivot ends at its planned path parameter.
        if let Some(run) = self.pivot.as_ref().filter(|r| !r.sliding) {
            s_next = if beta > 0.0 {
                s_next.min(run.current.s_to)
            } else {
                s_next.max(run.current.s_to)
            };
        }
        let corner = if beta > 0.0 {
            self.path
                .s_breaks()
                .iter()
                .copied()
                .find(|&b| b > s_now + 1e-12 && b < s_next)
        } else {
            self.path
                .s_breaks()
                .iter()
                .rev()
                .copied()
                .find(|&b| b < s_now - 1e-12 && b > s_next)
        };
        if let Some(b) = corner {
            s_next = b;
        }
        // At an end of the path s cannot move further: the paper holds still for the step.
        let beta = if s_next == s_now { 0.0 } else { beta };
        let duration = if beta != 0.0 {
            ((s_next - s_now) * t_path / beta).abs()
        } else {
            dt
        };
        let segment = self.path.locate(0.5 * (s_now + s_next)).0;
        let (alpha, omega) = self.law(segment, s_now, beta, (self.phase, target), m);
        self.s = s_next;
        self.run_time += duration;
        if let Some(b) = self.bracket.as_mut() {
            if beta == 0.0 && b.shift_left > 1e-9 {
                b.shift_left -= duration;
            } else {
                b.phase_left -= duration;
            }
            b.elapsed += duration;
        }
        Command {
            s: s_now,
            beta,
            alpha,
            omega,
            target,
            duration,
            segment,
            phase: self.phase,
            events,
        }
    }

    /// β and the α target of the current phase (β = 0 while shifting to a half's end).
    fn half_target(&self) -> (f64, AlphaPolicy) {
        if let Some(run) = &self.pivot {
            let beta = if run.sliding {
                0.0
            } else {
                (run.current.s_to - self.s).signum()
            };
            return (beta, AlphaPolicy::Mid);
        }
        if let Some((p, _)) = &self.sequence {
            return (p.beta, p.target);
        }
        let moving = |b: &Bracket, beta: f64| if b.shift_left > 1e-9 { 0.0 } else { beta };
        match (self.phase, self.bracket.as_ref()) {
            (Phase::BracketBack, Some(b)) => (moving(b, -1.0), b.pattern.back),
            (Phase::BracketForward, Some(b)) => (moving(b, 1.0), b.pattern.forward),
            _ => (1.0, self.params.alpha_policy),
        }
    }

    /// The servo a pivot plan's slides run on (`pivot_slide_rate_per_s`).
    fn slide_servo(&self) -> pivot::SlideServo {
        let quarter_c = 0.25 * self.kinematics.geometry().c;
        if self.params.pivot_slide_rate_per_s > 0.0 {
            pivot::SlideServo {
                rate: self.params.pivot_slide_rate_per_s,
                speed_m_s: self.params.pivot_slide_speed_m_s,
            }
        } else {
            pivot::SlideServo {
                rate: quarter_c * self.params.alpha_gain,
                speed_m_s: f64::INFINITY,
            }
        }
    }

    /// The shift before a half: two time constants of the α servo ((c/4)·k_p is its rate), in whole
    /// control periods.
    fn shift_time(&self) -> f64 {
        let rate = 0.25 * self.kinematics.geometry().c * self.params.alpha_gain;
        let dt = self.params.control_period_s;
        ((2.0 / rate.max(1e-9)) / dt).ceil() * dt
    }

    /// Where the model puts the shape at the end of `plan`'s repetition from `shape`, when
    /// `escape_from_model` asks for it.
    fn predicted_end(&self, shape: Pose2, plan: Plan) -> Option<Pose2> {
        match plan {
            Plan::Repetition {
                pattern,
                back_dt,
                shift_dt,
                end_fraction,
            } if self.params.escape_from_model => Some(
                self.model_repetition(
                    shape,
                    self.s,
                    pattern,
                    back_dt,
                    shift_dt,
                    Some(end_fraction),
                )
                .0,
            ),
            _ => None,
        }
    }

    /// Starts a decision of the escape on `b`: the event it books.
    fn start_plan(&mut self, b: &mut Bracket, plan: Plan) -> Event {
        match plan {
            Plan::Approach { to_s } => {
                b.s_return = to_s;
                self.phase = Phase::Approach;
                Event::Approach { to_s }
            }
            Plan::Repetition {
                pattern,
                back_dt,
                shift_dt,
                end_fraction,
            } => {
                b.pattern = pattern;
                b.end_fraction = end_fraction;
                b.s_return = self.s;
                b.phase_left = back_dt;
                b.shift_dt = shift_dt;
                b.shift_left = shift_dt;
                self.phase = Phase::BracketBack;
                Event::Repetition {
                    count: b.repetitions + 1,
                    pattern,
                }
            }
        }
    }

    /// After a repetition or an approach: escaped, given up (the event as `Err`), or the next decision.
    fn next_decision(
        &mut self,
        mut b: Bracket,
        m: &Measurement,
        in_h: bool,
        repeated: bool,
    ) -> Result<Option<Event>, Event> {
        let (kind, reps) = (b.kind, b.repetitions);
        // Escaped when the look-ahead under the tracking policy keeps w at both ends.
        let escaped = in_h && self.clear(&self.tracking_lookahead(m.shape, self.s));
        if escaped {
            self.phase = Phase::Tracking;
            self.bracket = None;
            // Tracking on re-plans the rest of a turn, and rebuilds the straight's tube (whether
            // `alpha_policy` crosses it is decided again), from where the escape left the robot.
            self.turn_plan = None;
            self.straight_plan = None;
            self.tube = None;
            return Ok(Some(Event::Escaped {
                kind,
                repetitions: reps,
            }));
        }
        let fail = |failure| Event::EscapeFailed {
            kind,
            repetitions: reps,
            failure,
        };
        if repeated {
            let now = self.score(m.shape, self.s);
            if now.beats(&b.best) {
                b.best = now;
                b.stale = 0;
            } else {
                b.stale += 1;
            }
            if b.stale >= self.params.no_progress_repetitions.max(1) {
                if let Some(e) = self.try_sequence(&mut b, m.shape) {
                    self.bracket = Some(b);
                    return Ok(Some(e));
                }
                if let Some(e) = self.try_partial(&mut b, m.shape) {
                    self.bracket = Some(b);
                    return Ok(Some(e));
                }
                return Err(fail(self.failure(&b, self.s)));
            }
            // The budget is `max_repetitions` repetitions, or their time at δt each half (long back
            // halves and approaches count by their time).
            let budget_s = self.params.escape_budget_s();
            // Slow progress: the planners once the repetitions have spent `escape_plans_after` of
            // the budget, when none has run at this switching point.
            let after = self.params.escape_plans_after;
            if after > 0.0 && b.sequences == 0 && b.elapsed >= after * budget_s {
                if let Some(e) = self.try_sequence(&mut b, m.shape) {
                    self.bracket = Some(b);
                    return Ok(Some(e));
                }
            }
            if reps >= self.params.max_repetitions || b.elapsed >= budget_s {
                return Err(fail(Failure::RepetitionBudget));
            }
        }
        // The run's time: given up once tracking the rest of the path would no longer end within
        // the run's time limit (`simulation.max_duration_s`), and below once the next decision's
        // least time and then the rest would not.
        if !self.ends_in_time(0.0, self.s, 1.0) {
            return Err(fail(Failure::RepetitionBudget));
        }
        let from_model = b.predicted.filter(|_| self.params.escape_from_model);
        let planned = match self.plan(m.shape, self.s, &b) {
            Ok(p) => Ok((m.shape, p)),
            Err(()) => from_model
                .ok_or(())
                .and_then(|x| self.plan(x, self.s, &b).map(|p| (x, p))),
        };
        let plan = match planned {
            Ok((_, p)) if !self.plan_in_time(&p) => {
                return Err(fail(Failure::RepetitionBudget));
            }
            Ok((from, p)) => {
                b.predicted = self.predicted_end(from, p);
                p
            }
            Err(()) => {
                if let Some(e) = self.try_sequence(&mut b, m.shape) {
                    self.bracket = Some(b);
                    return Ok(Some(e));
                }
                if let Some(e) = self.try_partial(&mut b, m.shape) {
                    self.bracket = Some(b);
                    return Ok(Some(e));
                }
                return Err(fail(self.failure(&b, self.s)));
            }
        };
        let e = self.start_plan(&mut b, plan);
        self.bracket = Some(b);
        Ok(Some(e))
    }

    /// One control step of a sequence: the next primitive when the current one has run its time (or
    /// met an end of the path), and after the last the same decision as after a repetition.
    fn sequence_step(&mut self, m: &Measurement, in_h: bool) -> Result<Option<Event>, Event> {
        let s = self.s;
        let b = self
            .bracket
            .as_mut()
            .expect("a sequence runs at a switching point");
        let Some((current, rest)) = self.sequence.as_mut() else {
            return Ok(None);
        };
        let at_end = (current.beta < 0.0 && s <= 0.0) || (current.beta > 0.0 && s >= 1.0);
        if b.phase_left > 1e-9 && !at_end {
            return Ok(None);
        }
        // The next primitive runs only when, from the measured state, it keeps the model in H with
        // the escapes' room: the sequence was planned from where the search began, and where the
        // run has strayed from it (over tens of primitives) its next primitive may leave H.
        let next = rest.front().copied();
        if let Some(next) = next.filter(|n| in_h && self.primitive_stays(&m.shape, s, n)) {
            let b = self
                .bracket
                .as_mut()
                .expect("a sequence runs at a switching point");
            let (current, rest) = self.sequence.as_mut().expect("a sequence runs");
            rest.pop_front();
            *current = next;
            b.phase_left = next.duration;
            self.phase = Self::sequence_phase(&next);
            return Ok(None);
        }
        self.sequence = None;
        let b = self
            .bracket
            .as_mut()
            .expect("a sequence runs at a switching point");
        b.repetitions += 1;
        let b = *b;
        self.next_decision(b, m, in_h, true)
    }

    /// Whether primitive `prim` from `shape` at `s` keeps the model in H with the escapes' room
    /// ([`Controller::primitive_step`]), integrated in pieces that end at the path's corners: a
    /// model step across a corner takes one segment's rate for all of it, which near the end of a
    /// turn (θ_R turning tens of degrees a second) misses the edge by a few tenths of a millimetre.
    fn primitive_stays(&self, shape: &Pose2, s: f64, prim: &Primitive) -> bool {
        let t_path = self.path.duration();
        let step = self.primitive_step(shape);
        let (mut x, mut s_now, mut left) = (*shape, s, prim.duration);
        while left > 1e-9 {
            let corner = if prim.beta > 0.0 {
                self.path
                    .s_breaks()
                    .iter()
                    .copied()
                    .find(|&b| b > s_now + 1e-12)
            } else if prim.beta < 0.0 {
                self.path
                    .s_breaks()
                    .iter()
                    .rev()
                    .copied()
                    .find(|&b| b < s_now - 1e-12)
            } else {
                None
            };
            let piece = corner.map_or(left, |b| ((b - s_now) * t_path / prim.beta).min(left));
            let piece = if piece <= 1e-9 { left } else { piece };
            let Some((nx, ns)) = step(
                x,
                s_now,
                &Primitive {
                    duration: piece,
                    ..*prim
                },
            ) else {
                return false;
            };
            (x, s_now) = (nx, ns);
            left -= piece;
        }
        true
    }

    /// The phase a primitive runs in: back while s decreases, forward otherwise.
    fn sequence_phase(p: &Primitive) -> Phase {
        if p.beta < 0.0 {
            Phase::BracketBack
        } else {
            Phase::BracketForward
        }
    }

    /// The sequence search (`sequence_search`) at switching point `b` from `shape` at the current s:
    /// when it finds a sequence that escapes on the model, the sequence starts and its event is
    /// returned. At most four searches per switching point.
    fn try_sequence(&mut self, b: &mut Bracket, shape: Pose2) -> Option<Event> {
        if self.params.switching_policy != SwitchingPolicy::Search
            || !self.params.sequence_search
            || self.region.segment(&shape).is_none()
        {
            return None;
        }
        if b.sequences >= 4 {
            self.planner_last = PlannerOutcome::SearchesSpent;
            return None;
        }
        b.sequences += 1;
        let s0 = self.s;
        let t_path = self.path.duration();
        let (look, h) = (self.params.lookahead_s, self.params.lookahead_step_s);
        let threshold = 2.0 * self.params.escape_clearance_m;
        // Tracking from a node is run past the pinch by twice the look-ahead: a node behind it is
        // judged by what tracking then meets, not by the stretch before.
        let s_ref = b.pinch.1.max(s0);
        let tracking = self.params.tracking_policy();
        let started = std::time::Instant::now();
        let (found, mut report) = {
            let p = self.predictor();
            let step = self.primitive_step(&shape);
            let score = |x: Pose2, s: f64| {
                let duration = ((s_ref - s) * t_path).max(0.0) + 2.0 * look;
                let run = p.clear_run(x, s, &tracking, duration, h, threshold);
                Score {
                    clear: run.clear,
                    s_reached: run.s_reached,
                    min_length: run.min_length,
                }
            };
            let bounds = SearchBounds {
                beam: 6,
                max_depth: 60,
                max_expansions: self.params.sequence_expansions.max(1) as usize,
                s_resolution: 0.25 / t_path,
            };
            let dt = self.params.bracket_dt_s;
            let short = primitives(0.5 * dt);
            let br = self.path.s_breaks();
            let segments = self.path.segments();
            // Going back to the path's corners and the turns' middles, up to 20δt behind.
            let mut marks: Vec<f64> = br.to_vec();
            for (k, seg) in segments.iter().enumerate() {
                if matches!(seg, PathSegment::Turn { .. }) {
                    marks.push(0.5 * (br[k] + br[k + 1]));
                }
            }
            let prims = |s: f64| {
                let mut out = short.clone();
                for &mark in &marks {
                    let back = (s - mark) * t_path;
                    if back > 0.5 * dt + 1e-6 && back <= 20.0 * dt {
                        out.push(Primitive {
                            beta: -1.0,
                            target: AlphaPolicy::Mid,
                            duration: back,
                        });
                    }
                }
                out
            };
            beam_search(
                (shape, s0),
                prims,
                |s| self.path.locate(s).0,
                bounds,
                step,
                score,
                // Escaped: tracking from the node clears the run past the pinch. Accepting a node from
                // which tracking merely gets a look-ahead past the pinch measured 40/100 against 41
                // (`START_RUNS=0`): the next pinch is met at once.
                |sc| sc.clear,
            )
        };
        report.wall_s = started.elapsed().as_secs_f64();
        self.searches.push(report.clone());
        self.planner_last = PlannerOutcome::NoPlan {
            expanded: 0,
            goals: 0,
        };
        let (seq, (s_low, s_high)) = match found {
            Some(seq) => (seq, report.s_span),
            None => {
                if let Some(e) = self.try_pivot(b, shape, s_ref) {
                    return Some(e);
                }
                match self.leaf_slide(shape, s_ref) {
                    Some(slide) => slide,
                    None => self.replacement(shape, s_ref)?,
                }
            }
        };
        // A sequence that would not end in time, with the rest of the path after it, is not begun.
        let (least, s_end) = self.sequence_least_time(&seq);
        if !self.ends_in_time(least, s_end, 1.0) {
            b.out_of_time = true;
            self.planner_last = self.too_long(b.elapsed, least, s_end);
            return None;
        }
        self.planner_last = PlannerOutcome::SequenceRan;
        let primitives = seq.len() as u32;
        let mut seq: std::collections::VecDeque<Primitive> = seq.into();
        let first = seq.pop_front()?;
        b.phase_left = first.duration;
        b.shift_dt = 0.0;
        b.shift_left = 0.0;
        b.stale = 0;
        // The model's prediction was of the repetition before the sequence, at another s and shape.
        b.predicted = None;
        b.end_fraction = self.params.end_margin_fraction;
        self.phase = Self::sequence_phase(&first);
        self.sequence = Some((first, seq));
        Some(Event::Sequence {
            primitives,
            s_low,
            s_high,
        })
    }

    /// The most motion time (s) a pivot plan for the pinch at `s_ref` may take in an escape that
    /// has taken `elapsed`: what is left of the escape's budget, and of the run's limit after
    /// tracking the path from the plan's end (at or before the pinch) at β = 1. A plan that takes
    /// more does not fit ([`Self::plan_fits`]).
    fn motion_left(&self, elapsed: f64, s_ref: f64) -> f64 {
        let budget_s = self.params.escape_budget_s();
        let rest = (1.0 - s_ref.max(self.s)).max(0.0) * self.path.duration();
        (budget_s - elapsed).min(self.run_limit_s - self.run_time - rest)
    }

    /// The pivot planner's search from `shape` at the current s for the pinch at `s_ref` in an
    /// escape that has taken `elapsed`, for plans that fit what is left ([`Self::motion_left`]).
    /// A search that found no plan is not run again with no more time left for a pinch within a
    /// cell's path time (`pivot_cell`: 1 s of path by default) of its pinch, from a start within
    /// a cell of its start in each of h's coordinates, θ_R and s (3 mm, 2° and 1 s by default):
    /// its report comes back, marked `repeated`. The search itself merges the states within a
    /// cell; where repetitions creep (benchmark trial 12 ran seven deep searches that found
    /// nothing, from starts 1 mm and 0.1° apart, for a pinch moving 0.4 s of path each time), the
    /// searches after the first are not run.
    fn fitting_pivot_search(
        &mut self,
        shape: Pose2,
        s_ref: f64,
        elapsed: f64,
    ) -> (Option<Vec<PivotMove>>, PivotReport) {
        let left = if self.params.pivot_time_bound {
            self.motion_left(elapsed, s_ref)
        } else {
            f64::INFINITY
        };
        let a = self.kinematics.geometry().a;
        let h = pivot::hand_point(&shape, a);
        let c = self.params.pivot_cell;
        let t_path = self.path.duration();
        let near = |f: &FailedPivot| {
            let (h0, th0, s0) = f.start;
            left <= f.allowed_s
                && (s_ref - f.s_ref).abs() * t_path <= c[2]
                && (self.s - s0).abs() * t_path <= c[2]
                && (h - h0).amax() <= c[0]
                && wrap_angle(shape.theta - th0).abs() <= c[1].to_radians()
        };
        if let Some(f) = self.failed_pivots.iter().find(|f| near(f)) {
            // Where this search would have started, and no partial moves: those were planned
            // from the other start.
            return (
                None,
                PivotReport {
                    repeated: true,
                    s_start: self.s,
                    start_shape: shape,
                    s_ref,
                    partial: Vec::new(),
                    partial_motion_s: 0.0,
                    ..f.report.clone()
                },
            );
        }
        let (plan, report) = self.pivot_search_within(
            shape,
            self.s,
            s_ref,
            self.params.pivot_expansions as usize,
            left,
        );
        if plan.is_none() {
            self.failed_pivots.push(FailedPivot {
                s_ref,
                start: (h, shape.theta, self.s),
                allowed_s: left,
                report: report.clone(),
            });
        }
        (plan, report)
    }

    /// The pivot planner (`pivot_planner`) from `shape` at the current s for the pinch at `s_ref`:
    /// when it finds a plan that fits the budgets ([`Self::plan_fits`]), the plan starts (its first
    /// slide) and its event is returned. Every search is recorded. What a plan costs: its motion
    /// time counts against the escape's time budget (2δt·max_repetitions) like every motion at the
    /// switching point, and the whole plan, re-plans included, counts as one repetition.
    fn try_pivot(&mut self, b: &mut Bracket, shape: Pose2, s_ref: f64) -> Option<Event> {
        if !self.params.pivot_planner {
            return None;
        }
        let (plan, report) = self.fitting_pivot_search(shape, s_ref, b.elapsed);
        self.pivot_reports.push(report.clone());
        self.planner_last = PlannerOutcome::NoPlan {
            expanded: report.expanded,
            goals: report.goals,
        };
        self.last_partial = (plan.is_none() && self.params.pivot_partial_plans > 0)
            .then(|| (shape, self.s, report.clone(), s_ref));
        if let Some(p) = &plan {
            let s_end = p.last().map_or(self.s, |m| m.s_to);
            b.out_of_time |= !self.ends_in_time(report.motion_s, s_end, 1.0);
            if !self.plan_fits(b.elapsed, p, report.motion_s) {
                self.planner_last = self.too_long(b.elapsed, report.motion_s, s_end);
            }
        }
        let plan = plan.filter(|p| self.plan_fits(b.elapsed, p, report.motion_s))?;
        let e = self.start_pivot(plan, &report, s_ref, 0)?;
        self.planner_last = PlannerOutcome::PlanRan;
        b.stale = 0;
        b.predicted = None;
        b.shift_left = 0.0;
        b.end_fraction = self.params.end_margin_fraction;
        Some(e)
    }

    /// A partial pivot plan (`pivot_partial_plans`) where switching point `b` would be given up:
    /// when the last pivot planner search ran from `shape` at the current s and found no plan,
    /// the moves to the node it came nearest a goal at start, if that node was 5 mm nearer than
    /// the start and the moves fit the escape's budget and the run's time; at their end the
    /// planner searches again from there (`Controller::pivot_step`).
    fn try_partial(&mut self, b: &mut Bracket, shape: Pose2) -> Option<Event> {
        if b.partials >= self.params.pivot_partial_plans {
            return None;
        }
        let (x, s, report, s_ref) = self.last_partial.take()?;
        if x != shape || s != self.s || report.partial.is_empty() {
            return None;
        }
        if report.start_distance_m - report.best_distance_m < 5e-3
            || !self.plan_fits(b.elapsed, &report.partial, report.partial_motion_s)
        {
            return None;
        }
        b.partials += 1;
        let e = self.start_pivot(report.partial.clone(), &report, s_ref, 0)?;
        if let Some(run) = self.pivot.as_mut() {
            run.partial = true;
        }
        self.planner_last = PlannerOutcome::PartialRan;
        b.stale = 0;
        b.predicted = None;
        b.shift_left = 0.0;
        b.end_fraction = self.params.end_margin_fraction;
        Some(e)
    }

    /// A plan of `motion_s` seconds ending at `s_end`, found in an escape that has taken `elapsed`,
    /// that does not fit: what was left of the escape's budget and of the run's limit.
    fn too_long(&self, elapsed: f64, motion_s: f64, s_end: f64) -> PlannerOutcome {
        let budget_s = self.params.escape_budget_s();
        let rest = (1.0 - s_end).max(0.0) * self.path.duration();
        PlannerOutcome::TooLong {
            motion_s,
            budget_left_s: budget_s - elapsed,
            run_slack_s: self.run_limit_s - self.run_time - rest,
        }
    }

    /// Whether a pivot plan of `motion_s` seconds of motion may start in an escape that has taken
    /// `elapsed` (s): its motion must fit in what is left of the escape's time budget
    /// (2δt·max_repetitions, which every motion at the switching point counts against), and
    /// tracking the rest of the path from the plan's last move must still end within the run's
    /// time limit.
    fn plan_fits(&self, elapsed: f64, plan: &[PivotMove], motion_s: f64) -> bool {
        let budget_s = self.params.escape_budget_s();
        let s_end = plan.last().map_or(self.s, |m| m.s_to);
        elapsed + motion_s <= budget_s && self.ends_in_time(motion_s, s_end, 1.0)
    }

    /// Whether a run that has taken `run_time` (s) and is at path parameter `s` would still end
    /// within `fraction` of the run's time limit (`simulation.max_duration_s`, by default
    /// 3T + 4δt·max_repetitions) after `more` seconds and then tracking the rest of the path at
    /// β = 1.
    fn ends_in_time(&self, more: f64, s: f64, fraction: f64) -> bool {
        let t_path = self.path.duration();
        self.run_time + more + (1.0 - s).max(0.0) * t_path <= fraction * self.run_limit_s
    }

    /// The least time a decision of the escape takes (s), from the current s: a repetition's two
    /// halves (the back half cut short at s = 0, the forward half returning to where it began) and
    /// the shift before each; an approach only moves s forward, which tracking the rest of the path
    /// counts. Each half ends at the first control step past its time, so the repetition takes at
    /// least this.
    fn plan_least_time(&self, plan: &Plan) -> f64 {
        match *plan {
            Plan::Approach { .. } => 0.0,
            Plan::Repetition {
                back_dt, shift_dt, ..
            } => {
                let back = back_dt.min(self.s * self.path.duration()).max(0.0);
                2.0 * (back + shift_dt)
            }
        }
    }

    /// Whether the decision `plan` and then tracking the rest of the path at β = 1 would still end
    /// within the run's time limit. When it would not, the run cannot complete in time whatever
    /// follows (the rest of the path takes at least its time at β = 1), so the escape is given up
    /// as `repetition_budget` before the limit instead of running out of time (`timed_out`).
    fn plan_in_time(&self, plan: &Plan) -> bool {
        self.ends_in_time(self.plan_least_time(plan), self.s, 1.0)
    }

    /// The least time a sequence of primitives takes from the current s, and the s it ends at: a
    /// primitive at β = ±1 ends early at an end of the path.
    fn sequence_least_time(&self, seq: &[Primitive]) -> (f64, f64) {
        let t_path = self.path.duration();
        let (mut s, mut time) = (self.s, 0.0);
        for p in seq {
            let d = if p.beta < 0.0 {
                p.duration.min(s * t_path)
            } else if p.beta > 0.0 {
                p.duration.min((1.0 - s) * t_path)
            } else {
                p.duration
            }
            .max(0.0);
            s = (s + p.beta * d / t_path).clamp(0.0, 1.0);
            time += d;
        }
        (time, s)
    }

    /// Starts executing a pivot plan: the first move's slide.
    fn start_pivot(
        &mut self,
        plan: Vec<PivotMove>,
        report: &PivotReport,
        s_ref: f64,
        replans: u32,
    ) -> Option<Event> {
        let mut rest: std::collections::VecDeque<PivotMove> = plan.into();
        let current = rest.pop_front()?;
        let moves = rest.len() as u32 + 1;
        self.pivot = Some(PivotRun {
            current,
            rest,
            sliding: true,
            stage_time: 0.0,
            replans,
            s_ref,
            partial: false,
        });
        self.sequence = None;
        self.phase = Phase::BracketForward;
        Some(Event::PivotPlan {
            moves,
            s_low: report.s_span.0,
            s_high: report.s_span.1,
        })
    }

    /// One control step of a pivot plan: a slide ends when h is within 0.05 mm of its place along
    /// x̂ (or after three times the servo's time for it, plus 5 s), a pivot when s reaches its end.
    /// After each move the measured state is compared with the plan's (2 mm of h, 1° of θ_R): the
    /// plan is made again from the measurement when it strays, or when the next move would leave
    /// H (or the escapes' room) on the model from the measurement; at most three times. After the
    /// last move, the same decision as after a repetition.
    fn pivot_step(&mut self, m: &Measurement, in_h: bool) -> Result<Option<Event>, Event> {
        let a = self.kinematics.geometry().a;
        let dt = self.params.control_period_s;
        let t_path = self.path.duration();
        let h = pivot::hand_point(&m.shape, a);
        let u = Vector2::new(m.shape.theta.cos(), m.shape.theta.sin());
        let servo = self.slide_servo();
        let room = MODEL_ROOM_M.min(0.5 * self.region.min_clearance(&m.shape).max(0.0));
        let model = PivotModel {
            kinematics: &self.kinematics,
            region: &self.region,
            path: &self.path,
        };
        let s = self.s;
        let over = !self.ends_in_time(0.0, s, 1.0);
        let run = self.pivot.as_mut().expect("a pivot plan runs");
        let mut strayed = false;
        if over {
            // Out of time: the plan ends here, and the escape decides as after a repetition.
            run.rest.clear();
            run.replans = u32::MAX;
            run.sliding = false;
            run.current.s_to = s;
        }
        if run.sliding {
            let err = (run.current.hand - h).dot(&u);
            let expected = servo.slide_time(err.abs());
            if err.abs() > 5e-5 && run.stage_time < 3.0 * expected + 5.0 {
                run.stage_time += dt;
                return Ok(None);
            }
            run.sliding = false;
            run.stage_time = 0.0;
            if (run.current.s_to - s).abs() * t_path > 1e-6 {
                // The pivot from the measured state must stay in H with room on the model.
                let cur = run.current;
                if model.pivot(h, m.shape.theta, s, cur.s_to, room).is_none() {
                    strayed = true;
                } else {
                    // A pivot back along the path runs as `bracket_back`, one forward as
                    // `bracket_forward` (the slides before them keep the phase they began in).
                    self.phase = if cur.s_to < s {
                        Phase::BracketBack
                    } else {
                        Phase::BracketForward
                    };
                    return Ok(None);
                }
            }
        } else if (run.current.s_to - s).abs() > 1e-12 {
            run.stage_time += dt;
            return Ok(None);
        }
        let run = self.pivot.as_mut().expect("a pivot plan runs");
        let cur = run.current;
        strayed |= (h - cur.hand).norm() > 2e-3
            || wrap_angle(m.shape.theta - cur.theta_end).abs() > 1f64.to_radians();
        if !strayed {
            if let Some(next) = run.rest.pop_front() {
                // The next slide's place must be on the measured shape's piece of LL' with room.
                let t = (next.hand - h).dot(&u);
                let c = m.shape.position() + t * u;
                let placed = self
                    .region
                    .segment(&m.shape)
                    .is_some_and(|sg| t >= sg.t_max_end && t <= sg.t_min_end)
                    && self
                        .region
                        .min_clearance(&Pose2::new(c.x, c.y, m.shape.theta))
                        >= room;
                if placed {
                    run.current = next;
                    run.sliding = true;
                    run.stage_time = 0.0;
                    return Ok(None);
                }
                strayed = true;
            }
        }
        let run = self.pivot.take().expect("a pivot plan runs");
        let replanned = strayed && run.replans < 3 && in_h;
        if replanned {
            let elapsed = self.bracket.as_ref().map_or(0.0, |b| b.elapsed);
            let (plan, report) = self.fitting_pivot_search(m.shape, run.s_ref, elapsed);
            self.pivot_reports.push(report.clone());
            self.planner_last = match &plan {
                None => PlannerOutcome::NoPlan {
                    expanded: report.expanded,
                    goals: report.goals,
                },
                Some(p) if !self.plan_fits(elapsed, p, report.motion_s) => {
                    let s_end = p.last().map_or(s, |m| m.s_to);
                    self.too_long(elapsed, report.motion_s, s_end)
                }
                Some(_) => PlannerOutcome::PlanRan,
            };
            if let Some(plan) = plan.filter(|p| self.plan_fits(elapsed, p, report.motion_s)) {
                if let Some(e) = self.start_pivot(plan, &report, run.s_ref, run.replans + 1) {
                    return Ok(Some(e));
                }
            }
        }
        let b = self
            .bracket
            .as_mut()
            .expect("a pivot plan runs at a switching point");
        b.repetitions += 1;
        let mut b = *b;
        // After a partial plan the planner searches again from where it ended.
        if run.partial && in_h && !self.clear(&self.tracking_lookahead(m.shape, self.s)) {
            let e = match (!replanned)
                .then(|| self.try_pivot(&mut b, m.shape, run.s_ref))
                .flatten()
            {
                Some(e) => Some(e),
                None => self.try_partial(&mut b, m.shape),
            };
            if let Some(e) = e {
                self.bracket = Some(b);
                return Ok(Some(e));
            }
        }
        self.next_decision(b, m, in_h, true)
    }

    /// Where α servos in a primitive of a searched sequence, and whether it stays in H with the
    /// escapes' room from `shape` (the robot's state when the search began) on: one primitive on the
    /// model.
    fn primitive_step(
        &self,
        shape: &Pose2,
    ) -> impl Fn(Pose2, f64, &Primitive) -> Option<(Pose2, f64)> + '_ {
        let need = MODEL_ROOM_M.min(0.5 * self.region.min_clearance(shape));
        let fraction = Some(self.params.end_margin_fraction);
        let h = self.params.lookahead_step_s;
        move |x: Pose2, s: f64, prim: &Primitive| {
            let pol = self.policy_with(prim.target, fraction);
            let r = self
                .predictor()
                .rollout(x, s, prim.beta, &pol, prim.duration, h);
            (r.stayed_in_h && r.min_clearance >= need).then_some((r.end_shape, r.end_s))
        }
    }

    /// The leaf slide (`leaf_slide`): on a straight move θ_R at s is fixed by θ_R where the move began
    /// (`control::feasibility`), so the only way out of a pinch at this s is sideways, across g, to
    /// where the piece of H the robot stands in lets tracking through — the bracket [f_β, f_α] moves
    /// the robot across g by sin(ψ − θ_R)/2a per unit area a repetition encloses in (position along
    /// g, distance travelled). The nearest such place is sought 5 mm to 12 cm either side across g
    /// at the current s (each centred on L_mid of its own LL' and judged by tracking from there); then
    /// units of two halves — β = −1 for k·δt/2 with α to one end, β = +1 as long with α to the other,
    /// k ∈ {1, 2, 4}, never back past the start of the path segment it is on — are chosen one at a time on the model
    /// by how far they move the robot towards it, every integration step with the escapes' room, until
    /// tracking clears or a unit no longer moves it (at most 40 units). The sequence and the path
    /// parameters it spans, when tracking clears from its end. With `tube_tracking` the place sought,
    /// and where the slide ends, is 1 mm or more inside the tube of the rest of the straight
    /// (`control::tube`) instead.
    fn leaf_slide(&self, shape: Pose2, s_ref: f64) -> Option<(Vec<Primitive>, (f64, f64))> {
        if !self.params.leaf_slide {
            return None;
        }
        let s0 = self.s;
        let (i, _) = self.path.locate(s0 + 1e-9);
        let PathSegment::Line { .. } = self.path.segments()[i] else {
            return None;
        };
        let s_start = self.path.s_breaks()[i];
        let t_path = self.path.duration();
        let (look, h) = (self.params.lookahead_s, self.params.lookahead_step_s);
        let threshold = 2.0 * self.params.escape_clearance_m;
        let tracking = self.params.tracking_policy();
        let p = self.predictor();
        // How far tracking gets from a state before LL' closes below 2w (path parameter; 1 + s when
        // it clears).
        let reach = |x: Pose2, s: f64| {
            let duration = ((s_ref - s) * t_path).max(0.0) + 2.0 * look;
            let r = p.clear_run(x, s, &tracking, duration, h, threshold);
            if r.clear {
                1.0 + r.s_reached
            } else {
                r.s_reached
            }
        };
        // A place is worth sliding to when tracking from it gets δt of path further than from here;
        // with `tube_tracking`, when it lies 1 mm or more inside the tube of the rest of the straight.
        let dt = self.params.bracket_dt_s;
        let goal = reach(shape, s0) + dt / t_path;
        // The tube tracking follows when it covers s0 at this θ_R (with `tube_exit_turn`, the one whose
        // exit also gets through the turn after), else the plain tube from here.
        let kept = self.tube.as_ref().map(|(t, _)| t).filter(|t| {
            let (a, b) = t.s_range();
            s0 >= a - 1e-12
                && s0 <= b + 1e-12
                && wrap_angle(t.theta_at(s0) - shape.theta).abs() <= 0.5f64.to_radians()
        });
        let built = match kept {
            None if self.params.tube_tracking => Tube::build(&p, s0, shape.theta, threshold),
            _ => None,
        };
        let tube = if self.params.tube_tracking {
            kept.or(built.as_ref())
        } else {
            None
        };
        let arrived = |x: Pose2, s: f64| match tube {
            Some(t) => t.value_of(s, &x.position()) >= 1e-3,
            None => reach(x, s) >= goal,
        };
        let across = nalgebra::Vector2::new(-shape.theta.sin(), shape.theta.cos());
        let along = nalgebra::Vector2::new(shape.theta.cos(), shape.theta.sin());
        let side = (1..=24).find_map(|k| {
            [1.0, -1.0].into_iter().find(|&sign| {
                let q = shape.position() + sign * 0.005 * k as f64 * across;
                let pose = Pose2::new(q.x, q.y, shape.theta);
                self.region.segment(&pose).is_some_and(|seg| {
                    let c = q + seg.t_mid() * along;
                    arrived(Pose2::new(c.x, c.y, shape.theta), s0)
                })
            })
        });
        let side = side?;
        let step = self.primitive_step(&shape);
        let ends = [
            (AlphaPolicy::Max, AlphaPolicy::Min),
            (AlphaPolicy::Min, AlphaPolicy::Max),
        ];
        let (mut x, mut s) = (shape, s0);
        let mut seq = Vec::new();
        let mut s_low = s0;
        for _ in 0..40 {
            let mut best: Option<(f64, [Primitive; 2], Pose2, f64)> = None;
            for k in [1.0, 2.0, 4.0] {
                let half = 0.5 * k * dt;
                if s - half / t_path < s_start - 1e-12 {
                    continue;
                }
                for (back, forward) in ends {
                    let unit = [
                        Primitive {
                            beta: -1.0,
                            target: back,
                            duration: half,
                        },
                        Primitive {
                            beta: 1.0,
                            target: forward,
                            duration: half,
                        },
                    ];
                    let Some((mid, s_mid)) = step(x, s, &unit[0]) else {
                        continue;
                    };
                    let Some((end, s_end)) = step(mid, s_mid, &unit[1]) else {
                        continue;
                    };
                    let gain = side * across.dot(&(end.position() - x.position()));
                    if best.as_ref().is_none_or(|b| gain > b.0) {
                        best = Some((gain, unit, end, s_end));
                    }
                }
            }
            let (gain, unit, end, s_end) = best?;
            // Less than 0.1 mm across g per unit: the slide has stalled.
            if gain < 1e-4 {
                return None;
            }
            s_low = s_low.min(s - unit[0].duration / t_path);
            seq.extend(unit);
            (x, s) = (end, s_end);
            if arrived(x, s) {
                return Some((seq, (s_low, s0.max(s))));
            }
        }
        None
    }

    /// The path parameters a search goes back to from s: the path's corners and the middles of its
    /// turns, more than δt/2 and at most 20δt of path behind.
    fn marks_behind(&self, s: f64) -> Vec<f64> {
        let (t_path, dt) = (self.path.duration(), self.params.bracket_dt_s);
        let br = self.path.s_breaks();
        let mut marks: Vec<f64> = br.to_vec();
        for (k, seg) in self.path.segments().iter().enumerate() {
            if matches!(seg, PathSegment::Turn { .. }) {
                marks.push(0.5 * (br[k] + br[k + 1]));
            }
        }
        marks.retain(|&m| {
            let back = (s - m) * t_path;
            back > 0.5 * dt + 1e-6 && back <= 20.0 * dt
        });
        marks.sort_by(f64::total_cmp);
        marks
    }

    /// The re-placement search (`replacement_search`, `control::replace`) from `shape` at the current
    /// s towards goal poses behind the pinch at `s_ref`: the sequence found and the path parameters it
    /// spans. Every search is recorded.
    fn replacement(&mut self, shape: Pose2, s_ref: f64) -> Option<(Vec<Primitive>, (f64, f64))> {
        if !self.params.replacement_search {
            return None;
        }
        let started = std::time::Instant::now();
        let s0 = self.s;
        let t_path = self.path.duration();
        let (look, h) = (self.params.lookahead_s, self.params.lookahead_step_s);
        let threshold = 2.0 * self.params.escape_clearance_m;
        let tracking = self.params.tracking_policy();
        let marks = self.marks_behind(s0);
        let mut goals = Vec::new();
        let mut goal_marks = Vec::new();
        for (m, at) in self.goal_poses(&marks, s_ref) {
            goal_marks.push((m, at.len()));
            goals.extend(at.into_iter().map(|pose| Goal { s: m, pose }));
        }
        let goals_wall = started.elapsed().as_secs_f64();
        let dt = self.params.bracket_dt_s;
        let short = primitives(0.5 * dt);
        // Besides the nine short primitives: straight to each goal's path parameter more than δt/2
        // away, back or forward, α to either end or L_mid on the way.
        let prims = |s: f64| {
            let mut out = short.clone();
            for &m in &marks {
                let span = (m - s) * t_path;
                if span.abs() <= 0.5 * dt + 1e-6 {
                    continue;
                }
                for target in [AlphaPolicy::Mid, AlphaPolicy::Max, AlphaPolicy::Min] {
                    out.push(Primitive {
                        beta: span.signum(),
                        target,
                        duration: span.abs(),
                    });
                }
            }
            out
        };
        let is_goal = |x: Pose2, s: f64| {
            let duration = ((s_ref - s) * t_path).max(0.0) + 2.0 * look;
            self.predictor()
                .clear_run(x, s, &tracking, duration, h, threshold)
                .clear
        };
        let bounds = GoalBounds {
            max_expansions: self.params.replacement_expansions.max(1) as usize,
            max_depth: 60,
            angle_weight_m: 3.0 * self.kinematics.geometry().a,
            along_g_weight: 0.3,
            s_weight_m_per_s: 2e-3,
            depth_cost_m: 5e-4,
            test_within_m: 0.01,
            max_tests: 200,
            path_duration_s: t_path,
            s_resolution: 0.25 / t_path,
        };
        let (found, mut report) = goal_search(
            (shape, s0),
            &goals,
            prims,
            bounds,
            self.primitive_step(&shape),
            is_goal,
        );
        report.goal_marks = goal_marks;
        report.wall_s = (goals_wall, started.elapsed().as_secs_f64() - goals_wall);
        self.replacements.push(report);
        let seq = found?;
        // The span of s the sequence visits, from its primitives.
        let (mut s, mut span) = (s0, (s0, s0));
        for p in &seq {
            s = (s + p.beta * p.duration / t_path).clamp(0.0, 1.0);
            span = (span.0.min(s), span.1.max(s));
        }
        Some((seq, span))
    }

    /// The goal poses of the re-placement and pivot searches: at each path parameter of `marks`,
    /// the start search's candidates from which tracking alone keeps LL' ≥ 2w until twice the
    /// look-ahead past `s_ref`, checked at the look-ahead's step up to a step beyond
    /// ([`StartSearch::goals_at`]).
    fn goal_poses(&self, marks: &[f64], s_ref: f64) -> Vec<(f64, Vec<Pose2>)> {
        self.goal_poses_on(marks, s_ref, 11, 7.5)
    }

    /// [`Controller::goal_poses`] on a grid of `offsets` per edge and headings every `step_deg`.
    fn goal_poses_on(
        &self,
        marks: &[f64],
        s_ref: f64,
        offsets: usize,
        step_deg: f64,
    ) -> Vec<(f64, Vec<Pose2>)> {
        let t_path = self.path.duration();
        let look = self.params.lookahead_s;
        let threshold = 2.0 * self.params.escape_clearance_m;
        let grid = StartGrid {
            offsets_per_edge: offsets,
            theta_range_deg: 90.0,
            theta_step_deg: step_deg,
            refine: 0,
        };
        let starts = StartSearch {
            kinematics: &self.kinematics,
            region: &self.region,
            path: &self.path,
            params: &self.params,
        };
        marks
            .iter()
            .map(|&m| {
                let duration = ((s_ref - m) * t_path).max(0.0) + 2.0 * look;
                let poses = match self.goal_cache.lock() {
                    Ok(mut runs) => starts.goals_at(m, duration, threshold, &grid, &mut runs),
                    Err(_) => {
                        starts.goals_at(m, duration, threshold, &grid, &mut GoalRuns::default())
                    }
                };
                (m, poses)
            })
            .collect()
    }

    /// The pivot planner (`control::pivot`) from `shape` at path parameter `s` for a pinch at
    /// `s_ref`: goal poses at the path's corners and turn middles from 20δt behind `s` up to the
    /// pinch, from which tracking alone keeps LL' ≥ 2w until twice the look-ahead past it; a plan of
    /// slides and pivots whose end passes that test (its tracking checked at the steps that end
    /// at its duration, `Predictor::clear_run`; the goals' at the look-ahead's step, up to a
    /// step beyond), within `expansions` node expansions on
    /// the first goal grid and, where that finds nothing, the deep search's
    /// (`pivot_deep_expansions`; `pivot_second_grid` says which grids each search steers to).
    pub fn pivot_search(
        &self,
        shape: Pose2,
        s: f64,
        s_ref: f64,
        expansions: usize,
    ) -> (Option<Vec<PivotMove>>, PivotReport) {
        self.pivot_search_within(shape, s, s_ref, expansions, f64::INFINITY)
    }

    /// [`Controller::pivot_search`] for plans of at most `max_motion_s` seconds of motion
    /// (`PivotBounds::max_motion_s`).
    fn pivot_search_within(
        &self,
        shape: Pose2,
        s: f64,
        s_ref: f64,
        expansions: usize,
        max_motion_s: f64,
    ) -> (Option<Vec<PivotMove>>, PivotReport) {
        let c = self.params.pivot_cell;
        let tuning = PivotTuning {
            cell: (c[0], c[1].to_radians(), c[2]),
            goal_offsets: self.params.pivot_goal_offsets as usize,
            goal_step_deg: self.params.pivot_goal_step_deg,
            cycle_extreme_steps: self.params.pivot_cycle_extreme_steps as usize,
            max_motion_s,
            ..PivotTuning::default()
        };
        let mut walls = [0.0; 4];
        let deep = self.params.pivot_deep_expansions as usize;
        // Without a deep search the second grid follows the first, as with "each".
        let each = self.params.pivot_second_grid == SecondGrid::Each || deep == 0;
        let (plan, report) = if each {
            self.pivot_search_on_grids(shape, s, s_ref, expansions, &tuning, &mut walls[..2])
        } else {
            let started = std::time::Instant::now();
            let found = self.pivot_search_with(shape, s, s_ref, expansions, &tuning);
            walls[0] = started.elapsed().as_secs_f64();
            found
        };
        if plan.is_some() || deep == 0 {
            return (
                plan,
                PivotReport {
                    stage_wall_s: walls,
                    ..report
                },
            );
        }
        // The deep search, only where the searches before found nothing: more expansions over
        // coarser cells. Its report stands for the search either way.
        let coarse = PivotTuning {
            cell_scale: self.params.pivot_deep_cell_scale,
            patience: Some(self.params.pivot_deep_patience as usize),
            ..tuning
        };
        let fine = self.second_grid(&coarse);
        let (plan, r) = match fine.filter(|_| !each) {
            // On the second grid alone.
            Some(fine) => {
                let started = std::time::Instant::now();
                let (plan, r) = self.pivot_search_with(shape, s, s_ref, deep, &fine);
                walls[3] = started.elapsed().as_secs_f64();
                (
                    plan,
                    PivotReport {
                        fallback: true,
                        ..r
                    },
                )
            }
            None => self.pivot_search_on_grids(shape, s, s_ref, deep, &coarse, &mut walls[2..]),
        };
        (
            plan,
            PivotReport {
                deep: true,
                stage_wall_s: walls,
                ..r
            },
        )
    }

    /// `tuning` on the second goal grid (`pivot_fallback_goal_offsets`), when there is one.
    fn second_grid(&self, tuning: &PivotTuning) -> Option<PivotTuning> {
        (self.params.pivot_fallback_goal_offsets > 0).then_some(PivotTuning {
            goal_offsets: self.params.pivot_fallback_goal_offsets as usize,
            goal_step_deg: self.params.pivot_fallback_goal_step_deg,
            ..*tuning
        })
    }

    /// [`Self::pivot_search_within`] with `tuning`: on the first goal grid, then, where it finds
    /// nothing, on the second (`pivot_fallback_goal_offsets`). `walls` gets each grid's wall time.
    fn pivot_search_on_grids(
        &self,
        shape: Pose2,
        s: f64,
        s_ref: f64,
        expansions: usize,
        tuning: &PivotTuning,
        walls: &mut [f64],
    ) -> (Option<Vec<PivotMove>>, PivotReport) {
        let started = std::time::Instant::now();
        let (plan, report) = self.pivot_search_with(shape, s, s_ref, expansions, tuning);
        walls[0] = started.elapsed().as_secs_f64();
        let Some(fine) = self.second_grid(tuning).filter(|_| plan.is_none()) else {
            return (plan, report);
        };
        // The second grid, only where the first found nothing.
        let started = std::time::Instant::now();
        let second = self.pivot_search_with(shape, s, s_ref, expansions, &fine);
        walls[1] = started.elapsed().as_secs_f64();
        match second {
            (Some(p), r) => (
                Some(p),
                PivotReport {
                    fallback: true,
                    ..r
                },
            ),
            (None, _) => (None, report),
        }
    }

    /// [`Controller::pivot_search`] with the bounds of `tuning` in place of the controller's own
    /// ([`PivotTuning::default`]): a diagnostic of what bounds the search
    /// (`examples/escape_bench.rs`, `REPLAY=`).
    pub fn pivot_search_with(
        &self,
        shape: Pose2,
        s: f64,
        s_ref: f64,
        expansions: usize,
        tuning: &PivotTuning,
    ) -> (Option<Vec<PivotMove>>, PivotReport) {
        let (cell_scale, back_dt) = (tuning.cell_scale, tuning.back_dt);
        let t_path = self.path.duration();
        let (look, h) = (self.params.lookahead_s, self.params.lookahead_step_s);
        let threshold = 2.0 * self.params.escape_clearance_m;
        let tracking = self.params.tracking_policy();
        let dt = self.params.bracket_dt_s;
        let s_ref = s_ref.max(s);
        let s_range = ((s - back_dt * dt / t_path).max(0.0), s_ref);
        let mut marks = pivot::marks_in(&self.path, s_range);
        // Goals also every `mark_every_dt`·δt of path back from the pinch (diagnostic).
        let mut goal_marks = marks.clone();
        if tuning.mark_every_dt > 0.0 {
            let step = tuning.mark_every_dt * dt / t_path;
            let mut m = s_ref - step;
            while m > s_range.0 {
                goal_marks.push(m);
                m -= step;
            }
            goal_marks.sort_by(f64::total_cmp);
            marks.clone_from(&goal_marks);
        }
        let mut goals = Vec::new();
        for (m, at) in self.goal_poses_on(
            &goal_marks,
            s_ref,
            tuning.goal_offsets,
            tuning.goal_step_deg,
        ) {
            goals.extend(at.into_iter().map(|pose| PivotGoal { s: m, pose }));
        }
        // Whether tracking from a state clears the run past the pinch.
        let track = |x: Pose2, s: f64| {
            let duration = ((s_ref - s) * t_path).max(0.0) + 2.0 * look;
            self.predictor()
                .clear_run(x, s, &tracking, duration, h, threshold)
                .clear
        };
        let bounds = PivotBounds {
            max_expansions: expansions.max(1),
            patience: tuning
                .patience
                .unwrap_or(self.params.pivot_patience as usize),
            slide_places: 6,
            pivot_lengths_s: vec![0.5 * dt, 2.0 * dt],
            cycle_lengths_s: tuning
                .cycle_dt
                .iter()
                .filter(|&&k| k > 0.0)
                .map(|k| k * dt)
                .collect(),
            far_cycle_lengths_s: tuning
                .far_cycle_dt
                .iter()
                .filter(|&&k| k > 0.0)
                .map(|k| k * dt)
                .collect(),
            far_m: tuning.far_m,
            cycle_places: tuning.cycle_places,
            cycle_extreme_steps: tuning.cycle_extreme_steps,
            cycle_repeats: {
                let n = self.params.pivot_cycle_repeats as usize;
                let mut k: Vec<usize> = (1..7).map(|p| 1usize << p).filter(|&k| k < n).collect();
                if n >= 2 {
                    k.push(n);
                }
                k
            },
            s_range,
            marks,
            room_m: MODEL_ROOM_M.min(0.5 * self.region.min_clearance(&shape)),
            test_within_m: 0.015,
            max_tests: tuning.max_tests,
            time_weight_m_per_s: tuning.time_weight_m_per_s,
            shorten_joins: self.params.pivot_shorten_joins as usize,
            max_motion_s: tuning.max_motion_s,
            skip_seen_cycles: true,
            s_weight_m_per_s: 2e-3,
            // Cells of `pivot_cell` (3 mm, 2° and 1 s of path by default): on the benchmark's
            // failures (offline, from where the run without the planner stopped) the same plans
            // as 1.5 mm, 1° and 0.5 s, several of them shorter (58 s of motion against 118 s on
            // trial 1).
            cell: (
                tuning.cell.0 * cell_scale,
                tuning.cell.1 * cell_scale,
                tuning.cell.2 * cell_scale,
            ),
        };
        let model = PivotModel {
            kinematics: &self.kinematics,
            region: &self.region,
            path: &self.path,
        };
        let (plan, mut report) = pivot::plan(
            &model,
            (shape, s),
            &goals,
            &bounds,
            self.slide_servo(),
            track,
        );
        report.s_ref = s_ref;
        (plan, report)
    }

    /// Turn setup (`turn_setup`) at switching point `b`: where its pinch lies in an in-place turn
    /// and the robot stands in that turn or within the look-ahead before it, a pivot with h held
    /// to the turn's start, then parking cycles there that turn θ_R against the turn's drift
    /// ([`Controller::turn_setup_search`]); when they make tracking from the turn's start clear the
    /// turn and the segment after it on the model, and leave time for the rest of the path, they
    /// start as a pivot plan (its event). Sought once per turn.
    fn turn_setup(&mut self, b: &mut Bracket, shape: Pose2) -> Option<Event> {
        if !(self.params.turn_setup
            && self.params.pivot_planner
            && self.params.switching_policy == SwitchingPolicy::Search)
            || self.region.segment(&shape).is_none()
        {
            return None;
        }
        let t_path = self.path.duration();
        let s_pinch = b.pinch.1.max(self.s);
        let (k, _) = self.path.locate(s_pinch);
        if !matches!(self.path.segments()[k], PathSegment::Turn { .. }) {
            return None;
        }
        let br = self.path.s_breaks();
        let s0 = br[k];
        if self.setup_tried == Some(k)
            || self.s > br[k + 1]
            || (s0 - self.s) * t_path > self.params.lookahead_s + 1e-9
        {
            return None;
        }
        self.setup_tried = Some(k);
        let a = self.kinematics.geometry().a;
        let room = MODEL_ROOM_M.min(0.5 * self.region.min_clearance(&shape));
        let model = PivotModel {
            kinematics: &self.kinematics,
            region: &self.region,
            path: &self.path,
        };
        let hand = pivot::hand_point(&shape, a);
        let mut plan = Vec::new();
        let mut at = shape;
        if (self.s - s0).abs() * t_path > 1e-6 {
            let theta = model.pivot(hand, shape.theta, self.s, s0, room)?;
            plan.push(PivotMove {
                hand,
                theta: shape.theta,
                s_from: self.s,
                s_to: s0,
                theta_end: theta,
            });
            at = pivot::shape_at(hand, theta, a);
        }
        let s_until = (br[(k + 2).min(br.len() - 1)] + self.params.lookahead_s / t_path).min(1.0);
        let (cycles, mut report) = self.turn_setup_search(at, s0, s_until, 12);
        report.s_start = self.s;
        report.s_span = (report.s_span.0.min(self.s), report.s_span.1.max(self.s));
        report.motion_s += (self.s - s0).abs() * t_path;
        report.moves += plan.len();
        self.pivot_reports.push(report.clone());
        if !report.found {
            return None;
        }
        plan.extend(cycles);
        if !self.ends_in_time(report.motion_s, self.s, 1.0) {
            return None;
        }
        let e = self.start_pivot(plan, &report, s_pinch, 0)?;
        b.stale = 0;
        b.predicted = None;
        b.shift_left = 0.0;
        b.end_fraction = self.params.end_margin_fraction;
        Some(e)
    }

    /// Parking cycles at the start of a turn: from `shape` at path parameter `s0` (the turn's
    /// start), cycles of slide, pivot forwards into the turn (by δt/4 to 2δt of path, stopped short
    /// of H's edge), slide, pivot back to `s0` (`control::pivot`), every step in H with the
    /// escapes' room, chosen one at a time: the one after which tracking from `s0` clears until
    /// `s_until` (LL' ≥ 2w) with the longest shortest LL', else the one that turns θ_R furthest
    /// against the turn's drift (at least half a degree), at most `max_cycles`. In a turn about
    /// q, θ_R drifts at
    /// `((h − q)·x̂ − 2a)/2a` per radian of the sheet, so a cycle whose forward pivot holds h
    /// further along x̂ than its return turns θ_R back by the slides' difference over 2a per radian
    /// (a flat edge's 5 cm of LL' gives 4–7° a cycle on the §6 hexagon about its centre). The
    /// cycles chosen, and the search's report (`found`: tracking clears from their end;
    /// `expanded`: the choices made; `tests`: the candidates tracked).
    pub fn turn_setup_search(
        &self,
        shape: Pose2,
        s0: f64,
        s_until: f64,
        max_cycles: usize,
    ) -> (Vec<PivotMove>, PivotReport) {
        let t_path = self.path.duration();
        let a = self.kinematics.geometry().a;
        let h = self.params.lookahead_step_s;
        let threshold = 2.0 * self.params.escape_clearance_m;
        let tracking = self.params.tracking_policy();
        let dt = self.params.bracket_dt_s;
        let room = MODEL_ROOM_M.min(0.5 * self.region.min_clearance(&shape));
        let margin = 5e-4_f64.max(room);
        let model = PivotModel {
            kinematics: &self.kinematics,
            region: &self.region,
            path: &self.path,
        };
        // The slides run on the α servo, (c/4)·k_p its rate, to within 0.2 mm.
        let rate = 0.25 * self.kinematics.geometry().c * self.params.alpha_gain;
        let slide_time = |d: f64| {
            if d <= 2e-4 {
                0.0
            } else {
                (d / 2e-4).ln() / rate.max(1e-9)
            }
        };
        let duration = ((s_until - s0) * t_path).max(h);
        let clears = |x: Pose2| {
            let r = self
                .predictor()
                .clear_run(x, s0, &tracking, duration, h, threshold);
            (r.clear, r.min_length)
        };
        let mut report = PivotReport::start(s0, 0, 0.0);
        let (k, _) = self.path.locate(s0 + 1e-9);
        if !matches!(self.path.segments()[k], PathSegment::Turn { .. }) {
            return (Vec::new(), report);
        }
        let s_end = self.path.s_breaks()[k + 1];
        let mut hand = pivot::hand_point(&shape, a);
        let mut theta = shape.theta;
        // The sign of θ_R's drift in the turn where the robot stands.
        let drift = model.pivot_rate(k, s0, hand, theta).signum();
        let mut moves: Vec<PivotMove> = Vec::new();
        let mut clear = clears(shape).0;
        for _ in 0..max_cycles {
            if clear {
                break;
            }
            report.expanded += 1;
            let here = pivot::shape_at(hand, theta, a);
            let u = nalgebra::Vector2::new(theta.cos(), theta.sin());
            let mut places = vec![0.0];
            places.extend(model.slide_places(&here, 6, margin, room));
            // The best cycle: (clears, θ_R turned against the drift, its moves, motion time, the
            // shortest LL' tracking then meets).
            let mut best: Option<(bool, f64, [PivotMove; 2], f64, f64)> = None;
            for &t1 in &places {
                let h1 = hand + t1 * u;
                for l in [0.25, 0.5, 1.0, 2.0] {
                    let e = (s0 + l * dt / t_path).min(s_end);
                    let (th1, r1) = model.pivot_until(h1, theta, s0, e, room);
                    if (r1 - s0) * t_path < 0.25 {
                        continue;
                    }
                    let mid = pivot::shape_at(h1, th1, a);
                    let u1 = nalgebra::Vector2::new(th1.cos(), th1.sin());
                    for t2 in model.slide_places(&mid, 6, margin, room) {
                        let h2 = h1 + t2 * u1;
                        let Some(th2) = model.pivot(h2, th1, r1, s0, room) else {
                            continue;
                        };
                        report.states += 1;
                        let gain = -drift * wrap_angle(th2 - theta);
                        report.tests += 1;
                        let (ok, length) = clears(pivot::shape_at(h2, th2, a));
                        let time =
                            slide_time(t1.abs()) + slide_time(t2.abs()) + 2.0 * (r1 - s0) * t_path;
                        // A cycle that clears beats one that does not, the more room it leaves
                        // the better; else the one that turns θ_R furthest against the drift.
                        let better = best.as_ref().is_none_or(|b| match (ok, b.0) {
                            (true, false) => true,
                            (false, true) => false,
                            (true, true) => length > b.4,
                            (false, false) => gain > b.1,
                        });
                        if !better {
                            continue;
                        }
                        let pair = [
                            PivotMove {
                                hand: h1,
                                theta,
                                s_from: s0,
                                s_to: r1,
                                theta_end: th1,
                            },
                            PivotMove {
                                hand: h2,
                                theta: th1,
                                s_from: r1,
                                s_to: s0,
                                theta_end: th2,
                            },
                        ];
                        best = Some((ok, gain, pair, time, length));
                    }
                }
            }
            let Some((ok, _, pair, time, _)) = best.filter(|b| b.0 || b.1 > 0.5f64.to_radians())
            else {
                break;
            };
            report.s_span.1 = report.s_span.1.max(pair[0].s_to);
            report.motion_s += time;
            hand = pair[1].hand;
            theta = pair[1].theta_end;
            moves.extend(pair);
            clear = ok;
        }
        report.moves = moves.len();
        report.found = clear && !moves.is_empty();
        (moves, report)
    }

    /// The control law of one step evaluated at a state: α from the policy (eq. 15), the paper velocity
    /// ẋ_P* (eq. 11, plus §6.2's feedback), and ω from eq. (6).
    fn law(
        &self,
        segment: usize,
        s: f64,
        beta: f64,
        (phase, target): (Phase, AlphaPolicy),
        m: &Measurement,
    ) -> (f64, [f64; 4]) {
        let pol = match (phase, self.turn_plan.or(self.straight_plan)) {
            (Phase::Tracking, Some((k, p))) if k == segment => p,
            _ => self.policy(target),
        };
        let alpha = match (&self.pivot, self.region.segment(&m.shape)) {
            // A pivot plan's move: α servos h along x̂ to its place (k_p of eq. 15), and while
            // pivoting also holds h against the drift.
            (Some(run), _) if matches!(phase, Phase::BracketBack | Phase::BracketForward) => {
                let a = self.kinematics.geometry().a;
                let u = nalgebra::Vector2::new(m.shape.theta.cos(), m.shape.theta.sin());
                let err = (run.current.hand - pivot::hand_point(&m.shape, a)).dot(&u);
                let hold = if beta != 0.0 {
                    PivotModel {
                        kinematics: &self.kinematics,
                        region: &self.region,
                        path: &self.path,
                    }
                    .hold_alpha(segment, s, &m.shape, beta)
                } else {
                    0.0
                };
                let servo = self.slide_servo();
                if beta == 0.0 && run.sliding && self.params.pivot_slide_rate_per_s > 0.0 {
                    // A slide on its own servo: h's speed (c/4)·α capped.
                    let quarter_c = 0.25 * self.kinematics.geometry().c;
                    let speed = (servo.rate * err).clamp(-servo.speed_m_s, servo.speed_m_s);
                    speed / quarter_c
                } else {
                    hold + self.params.alpha_gain * err
                }
            }
            (_, Some(sg)) => pol.alpha(&sg),
            (_, None) => pol.recovery_alpha(&self.region, &m.shape),
        };
        // Without the escape's feedback the correction sees the target as measured: its error is zero.
        let corrected = self.params.escape_feedback || phase == Phase::Tracking;
        let paper = if corrected {
            m.paper
        } else {
            self.path.paper_pose_and_tangent_on(segment, s).0
        };
        let xdot = self.paper_velocity(segment, s, beta, &paper);
        (
            alpha,
            self.kinematics
                .wheel_speeds(m.paper.theta, &m.shape, &xdot, alpha),
        )
    }

    /// The wheel speeds a command asks for `elapsed` seconds into its step, at state `m`: the same law,
    /// with s advanced at the step's rate. An ideal simulator evaluates this continuously; a real robot
    /// holds `cmd.omega` for the whole step.
    pub(crate) fn wheel_speeds_during(
        &self,
        cmd: &Command,
        elapsed: f64,
        m: &Measurement,
    ) -> [f64; 4] {
        if matches!(cmd.phase, Phase::Done | Phase::Stuck) {
            return [0.0; 4];
        }
        let s = (cmd.s + cmd.beta * elapsed / self.path.duration()).clamp(0.0, 1.0);
        self.law(cmd.segment, s, cmd.beta, (cmd.phase, cmd.target), m)
            .1
    }
}

#[cfg(test)]
mod plan_budget_tests {
    use super::*;
    use crate::scenario::Scenario;

    fn plan_to(s_to: &[f64]) -> Vec<PivotMove> {
        s_to.iter()
            .map(|&s| PivotMove {
                hand: nalgebra::Vector2::zeros(),
                theta: 0.0,
                s_from: s,
                s_to: s,
                theta_end: 0.0,
            })
            .collect()
    }

    /// A plan fits while its motion fits the escape's time budget and tracking from its last
    /// move's s still ends within the run's limit — the last move's, not the highest s it visits.
    #[test]
    fn a_plan_fits_the_escape_budget_and_the_run_limit_from_its_last_move() {
        let sc = Scenario::builtin_default();
        let mut c = sc.controller().with_run_limit(1000.0);
        let t_path = c.path.duration();
        let budget = c.params.escape_budget_s();
        c.run_time = 100.0;
        c.s = 0.5;
        let plan = plan_to(&[0.9, 0.5]);
        let motion = 60.0;
        assert!(c.plan_fits(0.0, &plan, motion));
        // The escape's budget: what it has spent plus the plan's motion.
        assert!(c.plan_fits(budget - motion, &plan, motion));
        assert!(!c.plan_fits(budget - motion + 1.0, &plan, motion));
        // The run's limit, tracked from s = 0.5 where the plan ends (not from 0.9).
        let end = 100.0 + motion + 0.5 * t_path;
        let c = c.with_run_limit(end + 0.5);
        assert!(c.plan_fits(0.0, &plan, motion));
        let c = c.with_run_limit(end - 0.5);
        assert!(!c.plan_fits(0.0, &plan, motion));
        // From 0.9 it would still fit.
        assert!(c.plan_fits(0.0, &plan_to(&[0.5, 0.9]), motion));
    }
}
