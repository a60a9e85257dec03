//! A bounded beam search over sequences of (β, α) primitives on the ideal model, with s free to go
//! back and forth (the bilateral time scaling of §5): the escape the search policy falls back on when
//! its repetitions of one bracket pattern at a switching point stop making progress.
//!
//! A primitive holds β ∈ {−1, 0, +1} and α servoing to L_max, L_mid or L_min for δt/2; besides these
//! nine, a node may go back at β = −1 (α at L_mid) to each corner of the path and to the middle of
//! each turn up to 20δt behind it: on a straight move nothing at fixed s changes θ_R or the line LL'
//! (rank 3), so what decides R there is made in the turn before, and getting there one short
//! primitive at a time would spend the search's depth on ties. A node is the state (x_R, y_R, θ_R, s) after a sequence of them, every integration step of which
//! stayed in H with room (the caller's `step`). Nodes are ranked by the same score as the
//! repetitions' ([`Score`]: how far tracking then gets before LL' closes, then the shortest LL' met),
//! the beam keeps the best `beam` distinct ones per path segment (cells of 1 mm, 1 mm, 0.5° and, in
//! the controller, 0.25 s of path) per depth, and the search ends at the first node from which tracking clears the goal, or when
//! `max_expansions` nodes were expanded. What it found is reported either way ([`SearchReport`]).
//!
//! Not here: executing the sequence (the controller does, primitive by primitive) or any check of H
//! beyond what `step` reports.

use super::AlphaPolicy;
use crate::model::Pose2;

/// How good a state is for escaping: how far tracking gets before LL' closes below 2w (path
/// parameter), then the shortest LL' met until there (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Score {
    pub(crate) clear: bool,
    pub(crate) s_reached: f64,
    pub(crate) min_length: f64,
}

impl Score {
    /// Whether `self` beats `other` by more than the resolution of the comparison: 1e-6 of s (a fifth
    /// of a millisecond of a 180 s path) or 10 µm of LL'.
    pub(crate) fn beats(&self, other: &Score) -> bool {
        if self.clear != other.clear {
            return self.clear;
        }
        if self.s_reached > other.s_reached + 1e-6 {
            return true;
        }
        self.s_reached > other.s_reached - 1e-6 && self.min_length > other.min_length + 1e-5
    }
}

/// One primitive of a sequence: β and where α servos, held for `duration` (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Primitive {
    /// β = ṡ·T: −1, 0 or +1.
    pub(crate) beta: f64,
    /// Where α servos.
    pub(crate) target: AlphaPolicy,
    /// How long the primitive is held (s).
    pub(crate) duration: f64,
}

/// The nine primitives of one duration.
pub(crate) fn primitives(duration: f64) -> Vec<Primitive> {
    let mut out = Vec::with_capacity(12);
    for beta in [-1.0, 0.0, 1.0] {
        for target in [AlphaPolicy::Max, AlphaPolicy::Mid, AlphaPolicy::Min] {
            out.push(Primitive {
                beta,
                target,
                duration,
            });
        }
    }
    out
}

/// Bounds of one search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SearchBounds {
    /// Nodes kept per depth.
    pub(crate) beam: usize,
    /// Sequences no longer than this many primitives.
    pub(crate) max_depth: usize,
    /// Nodes expanded (each tries every primitive) before the search gives up.
    pub(crate) max_expansions: usize,
    /// States closer than this in s (and than 1 mm and 0.5° in x_R) are one (path parameter).
    pub(crate) s_resolution: f64,
}

/// What a search found.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchReport {
    /// Path parameter where the search started.
    pub s_start: f64,
    /// Whether a sequence reaching the goal was found.
    pub found: bool,
    /// Primitives in the sequence found, or the depth reached when none was.
    pub depth: usize,
    /// Nodes expanded.
    pub expanded: usize,
    /// Distinct states reached that stayed in H.
    pub states: usize,
    /// The best node's score: how far tracking gets from it (path parameter) and the shortest LL'
    /// met until there (m); the start's for comparison.
    pub best_s_reached: f64,
    /// Shortest LL' tracking meets from the best node (m).
    pub best_min_length_m: f64,
    /// How far tracking gets from the start (path parameter).
    pub start_s_reached: f64,
    /// Path parameters the best sequence spans (lowest, highest).
    pub s_span: (f64, f64),
    /// Wall time of the search, its tracking tests included (s; set by the controller, 0 from
    /// the search itself).
    pub wall_s: f64,
}

#[derive(Clone)]
struct Node {
    shape: Pose2,
    s: f64,
    score: Score,
    seq: Vec<Primitive>,
    s_span: (f64, f64),
}

/// The cell a state falls in, for keeping the beam's nodes distinct.
pub(crate) fn cell(shape: &Pose2, s: f64, s_resolution: f64) -> (i64, i64, i64, i64) {
    (
        (shape.x / 1e-3).round() as i64,
        (shape.y / 1e-3).round() as i64,
        (shape.theta / 0.5f64.to_radians()).round() as i64,
        (s / s_resolution).round() as i64,
    )
}

/// Beam search from `(shape, s)`. `prims` gives the primitives tried from a node at path parameter
/// s; `group` the group of an s (the beam keeps `beam` nodes per group); `step` runs one primitive on
/// the model and returns the state it ends in when every integration step stayed in H with room;
/// `score` ranks a state; `goal` says whether tracking from a state escapes. Returns the sequence
/// found (if any) and the report.
pub(crate) fn beam_search(
    start: (Pose2, f64),
    prims: impl Fn(f64) -> Vec<Primitive>,
    group: impl Fn(f64) -> usize,
    bounds: SearchBounds,
    step: impl Fn(Pose2, f64, &Primitive) -> Option<(Pose2, f64)>,
    score: impl Fn(Pose2, f64) -> Score,
    goal: impl Fn(&Score) -> bool,
) -> (Option<Vec<Primitive>>, SearchReport) {
    let start_score = score(start.0, start.1);
    let mut seen = std::collections::HashSet::new();
    seen.insert(cell(&start.0, start.1, bounds.s_resolution));
    let mut beam = vec![Node {
        shape: start.0,
        s: start.1,
        score: start_score,
        seq: Vec::new(),
        s_span: (start.1, start.1),
    }];
    let mut best = beam[0].clone();
    let mut report = SearchReport {
        s_start: start.1,
        found: false,
        depth: 0,
        expanded: 0,
        states: 0,
        best_s_reached: start_score.s_reached,
        best_min_length_m: start_score.min_length,
        start_s_reached: start_score.s_reached,
        s_span: (start.1, start.1),
        wall_s: 0.0,
    };
    'depth: for depth in 1..=bounds.max_depth {
        let mut next: Vec<Node> = Vec::new();
        for node in &beam {
            if report.expanded >= bounds.max_expansions {
                break 'depth;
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
                let sc = score(shape, s);
                let mut seq = node.seq.clone();
                seq.push(*p);
                let child = Node {
                    shape,
                    s,
                    score: sc,
                    seq,
                    s_span: (node.s_span.0.min(s), node.s_span.1.max(s)),
                };
                if goal(&sc) {
                    report.found = true;
                    report.depth = depth;
                    report.best_s_reached = sc.s_reached;
                    report.best_min_length_m = sc.min_length;
                    report.s_span = child.s_span;
                    return (Some(child.seq), report);
                }
                if sc.beats(&best.score) {
                    best = child.clone();
                }
                next.push(child);
            }
        }
        report.depth = depth;
        if next.is_empty() {
            break;
        }
        // Best first, by (clear, s reached, shortest LL') — a total order, unlike `beats`' tolerances;
        // a stable sort keeps the primitives' order among equals, so the result depends on the inputs
        // alone.
        next.sort_by(|a, b| {
            (b.score.clear.cmp(&a.score.clear))
                .then(b.score.s_reached.total_cmp(&a.score.s_reached))
                .then(b.score.min_length.total_cmp(&a.score.min_length))
        });
        // The best `beam` of each group (path segment): a node that went back into an earlier segment
        // is not crowded out by ties at the pinch's s.
        let mut kept: std::collections::BTreeMap<usize, usize> = std::collections::BTreeMap::new();
        next.retain(|n| {
            let k = kept.entry(group(n.s)).or_default();
            *k += 1;
            *k <= bounds.beam
        });
        beam = next;
    }
    report.best_s_reached = best.score.s_reached;
    report.best_min_length_m = best.score.min_length;
    report.s_span = best.s_span;
    (None, report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A toy model: s moves by β·duration/10 and nothing else; tracking "clears" from s ≤ −0.25 only,
    /// and the score is flat everywhere else, so only a search that keeps going back finds it.
    fn toy(floor: f64, max_expansions: usize) -> (Option<Vec<Primitive>>, SearchReport) {
        let score = |_: Pose2, s: f64| Score {
            clear: s <= -0.25,
            s_reached: 0.5,
            min_length: 0.0,
        };
        beam_search(
            (Pose2::new(0.0, 0.0, 0.0), 0.0),
            |_| primitives(1.0),
            |s| (s * 10.0).round() as i64 as usize,
            SearchBounds {
                beam: 2,
                max_depth: 10,
                max_expansions,
                s_resolution: 0.01,
            },
            |x, s, p| {
                let s = s + p.beta * p.duration / 10.0;
                (s >= floor).then_some((x, s))
            },
            score,
            |sc| sc.clear,
        )
    }

    #[test]
    fn a_goal_behind_the_start_is_found_through_ties() {
        let (seq, report) = toy(-1.0, 100);
        let seq = seq.expect("the goal three steps back");
        assert!(report.found);
        assert_eq!(seq.len(), 3, "{seq:?}");
        assert!(seq.iter().all(|p| p.beta < 0.0), "{seq:?}");
        assert_eq!(report.depth, 3);
        assert!(report.s_span.0 <= -0.25);
    }

    #[test]
    fn an_unreachable_goal_is_reported_with_what_was_searched() {
        // s may not go below −0.2: no sequence reaches s ≤ −0.25.
        let (seq, report) = toy(-0.2, 30);
        assert!(seq.is_none());
        assert!(!report.found);
        assert!(report.expanded <= 30);
        assert!(report.states > 0);
        assert_eq!(report.best_s_reached, report.start_s_reached);
    }
}
