//! Escaping switching points (§5.2–5.3): the two switching policies, the failure classes, and the
//! controllability test of §4 at a pinch.
//!
//! # The paper's policy (`switching_policy = "paper"`), §5.3 as written
//! Each repetition is β = −1 for δt, then β = +1 for δt, α servoing to the *same* end of LL' in both
//! halves. By eq. (16)–(18), with `k_F = F·x'_P` and `k_g = g` constant over the repetition, the drift
//! cancels and the net motion is `δx_R ≈ k_g(α₁ + α₂)δt`: along g, towards the end servoed to (α > 0 moves
//! the robot along `+u`, towards L_min; α < 0 towards L_max). The end is chosen once, from the direction
//! the switching point needs, and kept until the look-ahead clears w:
//! * **P** (a hand at a paper corner): the hand must leave the corner, i.e. move along the corner's inward
//!   diagonal `d`; the end is L_min when `u·d > 0` (the paper's "along x_R"), else L_max.
//! * **Q** (a hand and a foot at perpendicular edges): the foot must clear its edge, moving along that
//!   edge's outward normal `n` (the paper's "along −y_R"); L_min when `u·n > 0`, else L_max. With two feet,
//!   the foot at the L_min end is the one the drift drives onto the sheet.
//! * **R** (two opposite edges converge): a hand and a foot stand at the *same* sheet edge, normal `n`.
//!   Along the line p + t·u both wheels move by `t(u·n)` across the edge, so the hand's and the foot's
//!   clearances trade one for one and the length of LL',
//!   `L(θ_R) = (n·(p_hand − p_foot) − e_hand − e_foot)/|u·n|`, depends on θ_R alone: no motion along g
//!   opens it, to first order. What a net shift Δ along g changes is the drift that follows: while the
//!   sheet turns, the θ-row of `F·x'_P` depends on where the robot stands (the sheet turns about the
//!   reference point, not about the robot), so after the shift θ_R drifts at
//!   `θ̇_R + Δ·∂(F_θ·x'_P)/∂t`. LL' opens when `∂L/∂θ_R · Δ · ∂(F_θ·x'_P)/∂t > 0`: the end is L_min (Δ > 0)
//!   when `∂L/∂θ_R · ∂(F_θ·x'_P)/∂t > 0`, else L_max. Both derivatives are taken on the model at the pinch.
//!   While the sheet only translates the second factor vanishes and R cannot be escaped this way (nor any
//!   way at that s: see [`escape_span`]).
//!
//! No margin is kept from the end beyond `end_margin_m` (none as a fraction of LL'); a repetition whose
//! model run would leave H is not executed: δt is halved until it stays (at most three times).
//!
//! # The default policy (`switching_policy = "search"`)
//! A receding-horizon search over (β, α) primitives on the ideal model, scored by clearance. At each
//! decision the candidates are repetitions with any of the four end patterns (L_max/L_min in each half:
//! the same end is eq. (18); opposite ends enclose area in (position along g, s) and so move along the
//! bracket [f_β, f_α]) with a back half of δt, δt/2, or — on a straight move that follows a turn — back
//! into the middle of that turn (at most 10δt), where the brackets have rank 4; each either as the
//! paper has its halves (α servoing while s moves) or with a *shift* before each half: β = 0 for two
//! time constants of the α servo while α takes the robot to that half's end (`bracket_shift`). In a
//! turn the θ_R a repetition gains is the area it encloses in (position along g, s) times
//! ∂θ̇_R/∂(position along g) (= ω_P/2a for the ideal robot); with the servo moving during the halves
//! much of that area is lost to its transit, and the shift restores it: on the §6 hexagon about its
//! centre, 2.2° per repetition with shifts against 1.0° without, same back half. Each is run on the model,
//! repeated once more, and scored by how far tracking then gets along the path before LL' closes below
//! 2w, ties by the shortest LL' met. When no repetition here beats the present score, the search also
//! tries tracking on first towards the pinch (half and nine tenths of the way, and δt when that is short
//! of it) and repeating there: an *approach*, executed only when it scores better. Only the first
//! primitive of the best candidate is executed; then the search runs again. A candidate whose model run
//! leaves H, or comes within 0.25 mm of an edge (the model's 50 ms midpoint steps against the loop's
//! finer integration), is never executed.
//!
//! Why a search over primitives and not a Lafferriere–Sussmann synthesis of the needed bracket: on
//! `scenarios/bench/random_paths.toml` 65 of the 68 switching points given up are R (README), and R's
//! LL' depends on θ_R alone (above), so what an escape must produce is a change of θ_R. While the sheet
//! translates, nothing at fixed s produces one (rank 3, `model::lie`): a synthesis of the missing
//! direction there does not exist, and 26 of the 100 benchmark paths end exactly there
//! (`no_escape_direction`, rank 3). Where the sheet turns, the four end patterns already generate the
//! first bracket orders; what the measurement showed missing was *where* to bracket — at the place a
//! pinch is first seen the sheet is often still translating, seconds before the turn that closes LL'
//! (the §6 hexagon with `reference_point = "centre"`: choosing among the four patterns at the current s
//! only, 50 identical repetitions at s = 0.126, before the turn at s = 0.130) — and that is what the
//! approach and the long back half add.
//!
//! Beside the escape, the search policy anticipates at each in-place turn of the path
//! (`turn_anticipation`, `Controller::plan_turn`): in a turn θ_R drifts at a rate that depends on the
//! robot's position along g (first order in α, no bracket needed), so α during the turn sets θ_R at the
//! start of the straight move after it — the only thing that decides whether that move meets R, as
//! nothing at fixed s turns θ_R there. The turn is tracked at L_mid unless another place on LL' keeps
//! the model clear through the next segment while L_mid does not.
//!
//! At a pinch whose brackets do not span the direction that opens LL' at fixed s (the test of
//! `no_escape_direction`, as on a straight move), repetitions cannot open it, so the escape begins
//! with the sequence search and the pivot planner below (`escape_plans_first`, on by default;
//! benchmark trials 14 and 31 complete only with it). Otherwise, when the repetitions stop making
//! progress (or none stays in H), or when they have spent half the escape's time budget without
//! escaping and no search has run at that switching point (`escape_plans_after` = 0.5: their
//! score kept improving, too slowly to escape in the budget; benchmark trials 41 and 56 complete
//! only with it, README), the policy falls back on a search
//! over *sequences* of primitives with s free to go back and forth (`sequence_search`,
//! `control::sequence`): β ∈ {−1, 0, +1} × α to L_max, L_mid or L_min for δt/2, and going back at
//! β = −1 to the path's corners and the turns' middles up to 20δt behind — on a straight move the
//! state at s is fixed by the state where the move began up to the position along g, so a pinch there
//! can only be escaped from the turn before. A sequence found is executed, then the escape goes on.
//!
//! Where that search finds nothing, the pivot planner (`pivot_planner`, `control::pivot`) plans in
//! the reduced model of the shape system — the hand axle's midpoint slides along the robot's heading,
//! the heading turns about it only as s moves — towards poses from which tracking clears, and the
//! plan is run move by move: 54 of the benchmark's 100 paths complete with it against 45 without
//! (measured before the planners ran first); with the planners first 60, and with a plan's slides
//! on their own servo, the default, 67 (README).
//!
//! Measured on the first 100 benchmark paths (README): 45 complete under this policy without the pivot planner (16 of the 71 that
//! meet a switching point; 29 are kept switching-free), 41 without the sequence search, 26 under the
//! paper's, with the start chosen by running the controller from distinct starts
//! (`start.auto_controller_runs`; 41, 37 and 24 from the start tracking ranks best); without shifts,
//! anticipation and sequences 35 (31). 0.1–0.5 s of wall time per minute of path for the whole controller
//! and the ideal plant. A tracking plan over the whole path (a beam search over the place on LL' per
//! segment) was measured and not kept: 37–38, because where α stands on LL' sets position and not θ_R
//! on a straight move. Where the sequence search finds nothing, it mostly ends at its depth cap
//! (60 primitives) with tracking from its best state a few thousandths of the path further.
//!
//! # Failing
//! Both policies stop with a [`Failure`]: `no_progress` when the score has not grown over
//! `no_progress_repetitions` repetitions; `no_escape_direction` when, in addition, the brackets at the
//! pinch do not span the direction that opens LL' at fixed s (the rank found is reported);
//! `start_infeasible` when the pinch is met before the path has gone far enough to back up (s·T < δt/4);
//! `repetition_budget` when `max_repetitions` were spent while still progressing, or their time, or
//! the run's: a decision (repetition, sequence, pivot plan) whose least time and then the rest of
//! the path at β = 1 would not end within `simulation.max_duration_s` is not begun, and the escape
//! is given up there, before the limit (no run of the ideal model ends `timed_out` at a switching
//! point; benchmark trials 89 and, in the batch, 3 did); and, before any
//! of this, `path_infeasible` when the feasibility oracle (`control::feasibility`) proves that no
//! controller completes the path from any start. On a straight move rank 3 is full rank on the leaf
//! θ_R = θ_R(s; θ₀) the move forces: `no_escape_direction` says that nothing at the pinch opens LL'
//! by changing θ_R, not that the leaf is closed (the oracle finds it open on every benchmark path).

use nalgebra::{Matrix4, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::model::lie::ShapeSystem;
use crate::model::{Kinematics, Path, Pose2, Region, Segment, SwitchKind};

use super::AlphaPolicy;

/// How the controller escapes switching points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SwitchingPolicy {
    /// Receding-horizon search over (β, α) primitives on the ideal model (module doc).
    #[default]
    Search,
    /// §5.3 as written: β = −1 then +1 for δt, α to the same end in both halves.
    Paper,
}

impl SwitchingPolicy {
    /// The policy's name as scenario files and the outputs spell it.
    pub fn label(&self) -> &'static str {
        match self {
            SwitchingPolicy::Search => "search",
            SwitchingPolicy::Paper => "paper",
        }
    }
}

/// Why a switching point was not escaped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// The pinch is met before the path has gone far enough to back up from it: no start pose of this
    /// path begins it with this robot pose.
    StartInfeasible,
    /// No progress, and the brackets at the pinch do not span the direction that opens LL' at fixed s;
    /// `rank` is the rank of `[f_β, f_α, [f_β, f_α], [f_β, [f_β, f_α]]]` found there.
    NoEscapeDirection {
        /// Rank of the bracket matrix at the pinch (below 4).
        rank: u8,
    },
    /// The clearance stopped growing over `no_progress_repetitions` repetitions.
    NoProgress,
    /// The budget spent while still making progress: `max_repetitions` repetitions, their time
    /// (2δt·max_repetitions) at this switching point, or the run's time — the next decision of the
    /// escape (its least time) and then the rest of the path at β = 1 would not end within the
    /// run's limit (`simulation.max_duration_s`), so the escape is given up before it.
    RepetitionBudget,
    /// The feasibility oracle proves that no controller completes the path from any start
    /// (`control::feasibility`): the straight from waypoint `from_waypoint` to `to_waypoint` cannot be
    /// crossed. The path is refused before it runs.
    PathInfeasible {
        /// The waypoint the uncrossable straight starts from.
        from_waypoint: u32,
        /// The waypoint it ends at.
        to_waypoint: u32,
        /// θ_R forced where the best entry's piece of H ends (°, rounded, sheet frame).
        theta_r_deg: i16,
        /// The direction the sheet moves in its own frame there (°, rounded).
        psi_deg: i16,
    },
}

impl Failure {
    /// The class, as written in `trials.csv`'s `failure_class`.
    pub(crate) fn class(&self) -> &'static str {
        match self {
            Failure::StartInfeasible => "start_infeasible",
            Failure::NoEscapeDirection { .. } => "no_escape_direction",
            Failure::NoProgress => "no_progress",
            Failure::RepetitionBudget => "repetition_budget",
            Failure::PathInfeasible { .. } => "path_infeasible",
        }
    }

    /// The bracket rank found at the pinch, for `no_escape_direction`.
    pub(crate) fn rank(&self) -> Option<u8> {
        match self {
            Failure::NoEscapeDirection { rank } => Some(*rank),
            _ => None,
        }
    }

    /// The class with its rank, for event labels and messages.
    pub(crate) fn label(&self) -> String {
        match self {
            Failure::NoEscapeDirection { rank } => format!("no_escape_direction_rank_{rank}"),
            Failure::PathInfeasible {
                from_waypoint,
                to_waypoint,
                theta_r_deg,
                ..
            } => format!(
                "path_infeasible_waypoint_{from_waypoint}_to_{to_waypoint}_theta_r_{theta_r_deg}deg"
            ),
            other => other.class().to_string(),
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::NoEscapeDirection { rank } => write!(
                f,
                "no_escape_direction (the brackets at the pinch have rank {rank} and do not span the \
                 direction that opens LL')"
            ),
            Failure::PathInfeasible {
                from_waypoint,
                to_waypoint,
                theta_r_deg,
                psi_deg,
            } => write!(
                f,
                "path_infeasible (θ_R forced to {theta_r_deg}° on the straight from waypoint \
                 {from_waypoint} to {to_waypoint}, the sheet moving towards {psi_deg}° in its own \
                 frame; no edge or corner of the sheet admits it: no controller completes this path \
                 under the no-slip model, from any start)"
            ),
            other => f.write_str(other.class()),
        }
    }
}

/// The robot's length scale for mixing θ_R with positions (m per rad).
fn theta_scale(kin: &Kinematics) -> f64 {
    kin.geometry().a.max(1e-6)
}

/// The gradient of LL's length over (x_R, y_R, θ_R) at `shape`, by central differences; a side where
/// the robot centre leaves H counts as length 0.
pub(crate) fn length_gradient(region: &Region, shape: &Pose2) -> Vector3<f64> {
    // Steps of 1 µm and 1 µrad: LL' is piecewise linear in position and smooth in θ_R between vertex
    // changes, so the difference is exact up to rounding (~1e-10 relative) away from a change.
    let len = |p: Pose2| region.segment(&p).map_or(0.0, |s| s.length());
    let (hx, ht) = (1e-6, 1e-6);
    let d = |a: Pose2, b: Pose2, h: f64| (len(a) - len(b)) / (2.0 * h);
    Vector3::new(
        d(
            Pose2::new(shape.x + hx, shape.y, shape.theta),
            Pose2::new(shape.x - hx, shape.y, shape.theta),
            hx,
        ),
        d(
            Pose2::new(shape.x, shape.y + hx, shape.theta),
            Pose2::new(shape.x, shape.y - hx, shape.theta),
            hx,
        ),
        d(
            Pose2::new(shape.x, shape.y, shape.theta + ht),
            Pose2::new(shape.x, shape.y, shape.theta - ht),
            ht,
        ),
    )
}

/// What the brackets span at a pinch (§4.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EscapeSpan {
    /// Rank of `[f_β, f_α, [f_β, f_α], [f_β, [f_β, f_α]]]`.
    pub(crate) rank: u8,
    /// The part of ∇L (the direction that opens LL') that motions at fixed s can reach, relative to
    /// |∇L| (0: none, 1: all).
    pub(crate) reachable_fraction: f64,
}

impl EscapeSpan {
    /// Whether an escape direction exists: a tenth of the opening direction is reachable.
    pub(crate) fn has_direction(&self) -> bool {
        self.reachable_fraction > 0.1
    }
}

/// The controllability test at a pinch: the rank of the bracket matrix at `(shape, s)`, and how much of
/// ∇L lies in its subspace of motions that leave s where it is (those a repetition can make).
pub(crate) fn escape_span(
    kin: &Kinematics,
    region: &Region,
    path: &Path,
    shape: &Pose2,
    s: f64,
) -> EscapeSpan {
    let sys = ShapeSystem::along(kin, path);
    let z = Vector4::new(shape.x, shape.y, shape.theta, s);
    let scale = Matrix4::from_diagonal(&Vector4::new(1.0, 1.0, theta_scale(kin), 1.0));
    let (sv_min, noise) = sys.rank_margin(&z);
    let mut m = scale * sys.bracket_matrix(&z);
    for j in 0..4 {
        let n = m.column(j).norm();
        if n > 0.0 {
            m.column_mut(j).scale_mut(1.0 / n);
        }
    }
    let svd = m.svd(true, false);
    let u = svd.u.expect("asked for U");
    let sv = svd.singular_values;
    let tol = (10.0 * noise).max(1e-9);
    let rank = if sv_min > tol {
        4
    } else {
        sv.iter().filter(|&&v| v > tol).count().min(3)
    };
    let grad = length_gradient(region, shape);
    let g4 = Vector4::new(grad.x, grad.y, grad.z / theta_scale(kin), 0.0);
    if g4.norm() == 0.0 {
        return EscapeSpan {
            rank: rank as u8,
            reachable_fraction: 0.0,
        };
    }
    // Orthonormal basis of the column space (the singular vectors of the kept values), restricted to
    // the combinations with no s component: P = U_r (I − ŵŵᵀ) U_rᵀ with w = U_rᵀ e_s.
    let mut order: Vec<usize> = (0..4).collect();
    order.sort_by(|&a, &b| sv[b].total_cmp(&sv[a]));
    let basis: Vec<Vector4<f64>> = order[..rank].iter().map(|&j| u.column(j).into()).collect();
    let w: Vec<f64> = basis.iter().map(|b| b[3]).collect();
    let wn = w.iter().map(|x| x * x).sum::<f64>().sqrt();
    let coeff: Vec<f64> = basis.iter().map(|b| b.dot(&g4)).collect();
    let wc: f64 = if wn > 0.0 {
        w.iter().zip(&coeff).map(|(a, b)| a * b).sum::<f64>() / wn
    } else {
        0.0
    };
    let mut p = Vector4::zeros();
    for (k, b) in basis.iter().enumerate() {
        let c = coeff[k] - if wn > 0.0 { wc * w[k] / wn } else { 0.0 };
        p += b * c;
    }
    EscapeSpan {
        rank: rank as u8,
        reachable_fraction: p.norm() / g4.norm(),
    }
}

/// The end of LL' the paper's policy servos to in both halves at a pinch (module doc).
pub(crate) fn paper_end(
    kin: &Kinematics,
    region: &Region,
    path: &Path,
    kind: SwitchKind,
    shape: &Pose2,
    seg: &Segment,
    s: f64,
) -> AlphaPolicy {
    let u = nalgebra::Vector2::new(shape.theta.cos(), shape.theta.sin());
    let h = region.sheet.half_extents();
    let towards = |d: f64| {
        if d > 0.0 {
            AlphaPolicy::Min
        } else {
            AlphaPolicy::Max
        }
    };
    let wheel_at = |i: usize| shape.transform_point(region.geometry.wheel_position(i));
    match kind {
        SwitchKind::P => {
            // The hand nearest a corner: the corner's inward diagonal.
            let hand = [seg.bound_at_max.wheel, seg.bound_at_min.wheel]
                .into_iter()
                .filter(|&i| i < 2)
                .map(|i| (i, wheel_at(i)))
                .max_by(|a, b| {
                    let k = |p: &nalgebra::Vector2<f64>| (p.x.abs() / h.x).min(p.y.abs() / h.y);
                    k(&a.1).total_cmp(&k(&b.1))
                });
            match hand {
                Some((_, p)) => {
                    let inward = nalgebra::Vector2::new(-p.x.signum(), -p.y.signum());
                    towards(u.dot(&inward))
                }
                None => AlphaPolicy::Max,
            }
        }
        SwitchKind::Q => {
            let bound = if seg.bound_at_min.wheel >= 2 {
                seg.bound_at_min
            } else {
                seg.bound_at_max
            };
            let mut n = nalgebra::Vector2::zeros();
            n[bound.edge.axis] = bound.edge.side as f64;
            towards(u.dot(&n))
        }
        SwitchKind::R => {
            let dl_dtheta = length_gradient(region, shape).z;
            let theta_rate = |p: &Pose2| {
                let (paper, tangent) = path.paper_pose_and_tangent(s);
                let (f, _) = kin.shape_fields(paper.theta, p);
                (f * tangent).z
            };
            // 0.1 mm along g: F is smooth in position, so the difference is its derivative to ~1e-8.
            let e = 1e-4;
            let ahead = Pose2::new(shape.x + e * u.x, shape.y + e * u.y, shape.theta);
            let behind = Pose2::new(shape.x - e * u.x, shape.y - e * u.y, shape.theta);
            let d_rate = (theta_rate(&ahead) - theta_rate(&behind)) / (2.0 * e);
            towards(dl_dtheta * d_rate)
        }
    }
}
