//! Which paths any controller can complete: a feasibility oracle under the no-slip model
//! (MODEL.md §2–3), run before a path is driven.
//!
//! # What a straight move forces
//! While the sheet only translates (θ̇_P = 0), the robot's turn rate relative to the sheet is
//! `Ω_rel = (paper velocity)·(robot's left unit vector) / 2a` (MODEL.md §2: the lateral components of
//! the feet's and the hands' twists). With ψ the direction the sheet moves in its own frame and ℓ the
//! distance it has moved, `dθ_R/dℓ = sin(ψ − θ_R)/2a`: α does not enter, nor does the reference point
//! (every point of a translating sheet moves alike). Integrated,
//! `tan((θ_R − ψ)/2) = tan((θ₀ − ψ)/2)·exp(−ℓ/2a)`: θ_R relaxes towards ψ over a length 2a, ψ + π is
//! the unstable rest, and θ_R at a given s on a straight move is fixed by θ₀, θ_R where the move began
//! ([`heading_after`]). The states of one crossing therefore lie on a leaf
//! `{(x_R, y_R, θ_R(ℓ(s); θ₀), s)}`, on which `f_β`, `f_α` and `[f_β, f_α]` (∝ `g′(θ_R)·dθ_R/ds`, the
//! move sideways at fixed s) span (x_R, y_R, s) wherever θ_R ≠ ψ, ψ + π. β ∈ [−1, 1] makes the system
//! driftless, so the reachable part of a leaf is at most the connected piece of the leaf inside H that
//! holds the entry state.
//!
//! # Why that decides whether a path can be completed
//! Any run that completes the path crosses each maximal run of straight moves (a *straight*) a last
//! time, from its first s to its last with s strictly between meanwhile: θ₀ is fixed during that
//! crossing, so the leaf of θ₀ must join the entry slice to the exit slice inside H. Between the last
//! crossings of two consecutive straights the state stays in H (the turns between have rank 4, and a
//! run may also go back into either straight), so the exit of one and the entry of the next lie in one
//! connected component of H in (x_R, y_R, θ_R). A start anywhere in H is allowed. The oracle checks
//! exactly these necessary conditions:
//! * **infeasible** is a proof, under the no-slip model and the region's footprints (the same H the
//!   controller keeps), that no controller from any start completes the path;
//! * **maybe feasible** is only an upper bound: the turns may not realise what their components allow,
//!   and within a leaf a crossing near θ_R = ψ has little sideways authority.
//!
//! # Conservative membership
//! θ₀ is cut into intervals of `step` (1°) and each straight into slices over which θ_R moves by at
//! most about half a step; the flow keeps the order of θ₀, and θ_R is monotone in ℓ on each leaf, so the
//! θ_R a slice of an interval can hold is the hull of its four corner values, exactly. Over such a range
//! `[θ₁, θ₂]` every wheel's contact point moves by at most `|p_i|·(θ₂ − θ₁)/2` from where it is at the
//! middle, and the footprint's half extents shrink by at most `√(l² + w²)·(θ₂ − θ₁)/2`: the hands'
//! rectangles are grown and the feet's shrunk by those amounts, so the region of a slice contains H at
//! every θ_R of its range (an orthogonal polygon, cut exactly into cells by its edges). Pieces of
//! consecutive slices are joined when they touch (they share the states at the slice boundary). So the
//! connectivity the oracle finds contains the true one, and a straight it finds uncrossable is.
//! The resolution only decides how tight the upper bound is, never the proof.
//!
//! Not here: finding the motion that realises a feasible path (`controller`, `sequence`, `replace`).

use std::collections::BTreeSet;
use std::f64::consts::PI;

use nalgebra::Vector2;

use crate::model::{rot, wrap_angle, Path, PathSegment, Rect, Region};

/// Width of the θ₀ intervals, and about twice the θ_R range of a slice (rad): 1°.
pub(crate) const STEP_RAD: f64 = PI / 180.0;

/// Outward growth of every over-approximating rectangle for rounding (m).
const ROUNDING_M: f64 = 1e-9;

/// Shortest slice of a straight (m): keeps the slicing finite near θ_R = ψ ± π/2 at tiny steps.
const MIN_SLICE_M: f64 = 1e-5;

/// θ_R after the sheet has translated `travelled` metres towards `psi` (both angles in the sheet's
/// frame, rad) from θ_R = `theta0`, for a robot whose hands and feet are `a` either side of its centre:
/// `tan((θ − ψ)/2) = tan((θ₀ − ψ)/2)·exp(−ℓ/2a)`. Any α, any β: the result depends on the distance
/// travelled along the straight alone (negative `travelled` goes back). Continuous in θ₀: the
/// result differs from `theta0` by the change of `θ − ψ` wrapped to (−π, π].
pub fn heading_after(theta0: f64, psi: f64, travelled: f64, a: f64) -> f64 {
    let phi = wrap_angle(theta0 - psi);
    let next = 2.0 * ((0.5 * phi).tan() * (-travelled / (2.0 * a)).exp()).atan();
    theta0 + (next - phi)
}

/// A maximal run of straight moves of the path, with no turn between them.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Straight {
    /// Index of the waypoint it starts from.
    pub(crate) from_waypoint: usize,
    /// Index of the waypoint it ends at.
    pub(crate) to_waypoint: usize,
    /// Each straight move: the direction the sheet moves in its own frame (rad) and its length (m).
    pub(crate) legs: Vec<(f64, f64)>,
    /// s where it begins and ends.
    pub(crate) s_range: (f64, f64),
}

impl Straight {
    /// Total length the sheet moves (m).
    pub(crate) fn length(&self) -> f64 {
        self.legs.iter().map(|l| l.1).sum()
    }
}

/// The path's straights in order.
pub(crate) fn straights(path: &Path) -> Vec<Straight> {
    let mut out: Vec<Straight> = Vec::new();
    let mut open = false;
    for (i, seg) in path.segments().iter().enumerate() {
        match *seg {
            PathSegment::Line { from, to, theta } => {
                let d = to - from;
                let leg = (wrap_angle(d.y.atan2(d.x) - theta), d.norm());
                let s1 = path.s_breaks()[i + 1];
                match out.last_mut() {
                    Some(st) if open => {
                        st.legs.push(leg);
                        st.to_waypoint = path.segment_waypoint(i);
                        st.s_range.1 = s1;
                    }
                    _ => out.push(Straight {
                        from_waypoint: path.segment_waypoint(i) - 1,
                        to_waypoint: path.segment_waypoint(i),
                        legs: vec![leg],
                        s_range: (path.s_breaks()[i], s1),
                    }),
                }
                open = true;
            }
            PathSegment::Turn { .. } => open = false,
        }
    }
    out
}

/// The legs of straight `st` from fraction `f` of path segment `i` on.
fn straights_legs_from(path: &Path, i: usize, f: f64, st: &Straight) -> Vec<(f64, f64)> {
    let s_at = |k: usize| path.s_breaks()[k];
    let mut legs = Vec::new();
    let mut k = i;
    let mut frac = f;
    while k < path.segments().len() && s_at(k) < st.s_range.1 - 1e-12 {
        if let PathSegment::Line { from, to, theta } = path.segments()[k] {
            let d = to - from;
            legs.push((wrap_angle(d.y.atan2(d.x) - theta), d.norm() * (1.0 - frac)));
        }
        frac = 0.0;
        k += 1;
    }
    legs.retain(|l| l.1 > 0.0);
    if legs.is_empty() {
        legs.push((st.legs.last().map_or(0.0, |l| l.0), 0.0));
    }
    legs
}

/// A straight of a path and the θ₀ from which it may be crossed.
#[derive(Debug, Clone, PartialEq)]
pub struct StraightWindows {
    /// The waypoint it starts from.
    pub from_waypoint: usize,
    /// The waypoint it ends at.
    pub to_waypoint: usize,
    /// Direction the sheet moves in its own frame on its first leg (rad).
    pub psi: f64,
    /// Its length (m).
    pub length_m: f64,
    /// s where it begins and ends.
    pub s_range: (f64, f64),
    /// θ₀ intervals (rad, sheet frame, unwrapped from ψ − π) from which a crossing may exist.
    pub windows: Vec<(f64, f64)>,
}

/// Why no crossing of a straight is possible.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// From every θ_R at its entry, the piece of H the leaf starts in ends before the straight does.
    NoCrossing,
    /// Crossings exist, but none begins in a component of H that the previous straight's crossings
    /// end in.
    NotConnected,
}

/// A proof that the path cannot be completed: the first straight no crossing gets over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Infeasibility {
    /// Which straight (index among the path's straights).
    pub straight: usize,
    /// The waypoint it starts from.
    pub from_waypoint: usize,
    /// The waypoint it ends at.
    pub to_waypoint: usize,
    /// Direction the sheet moves in its own frame on its first leg (rad).
    pub psi: f64,
    /// Its length (m).
    pub length_m: f64,
    /// The farthest any entry's piece of H reaches along it (m).
    pub reached_m: f64,
    /// θ_R forced where that piece ends (rad, sheet frame).
    pub theta_r: f64,
    /// Which of the two necessary conditions fails.
    pub cause: Cause,
}

impl Infeasibility {
    /// The failure class a refused path ends with.
    pub(crate) fn failure(&self) -> super::Failure {
        let deg = |x: f64| x.to_degrees().round().clamp(-180.0, 180.0) as i16;
        super::Failure::PathInfeasible {
            from_waypoint: self.from_waypoint as u32,
            to_waypoint: self.to_waypoint as u32,
            theta_r_deg: deg(self.theta_r),
            psi_deg: deg(self.psi),
        }
    }
}

impl std::fmt::Display for Infeasibility {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.cause {
            Cause::NoCrossing => write!(
                f,
                "θ_R forced to {:.0}° on the straight from waypoint {} to {} (the sheet moving towards \
                 {:.0}° in its own frame, {:.3} m): from every θ_R at its entry no edge or corner of the \
                 sheet admits the robot beyond {:.3} m along it",
                self.theta_r.to_degrees(),
                self.from_waypoint,
                self.to_waypoint,
                self.psi.to_degrees(),
                self.length_m,
                self.reached_m
            ),
            Cause::NotConnected => write!(
                f,
                "the straight from waypoint {} to {} (the sheet moving towards {:.0}° in its own frame) \
                 can only be crossed from places in H that no crossing of the straight before reaches",
                self.from_waypoint,
                self.to_waypoint,
                self.psi.to_degrees()
            ),
        }
    }
}

/// A connected piece of the over-approximating region of one slice: closed cells.
#[derive(Debug, Clone)]
struct Piece {
    cells: Vec<Rect>,
}

fn touches(a: &Rect, b: &Rect) -> bool {
    a.lo.x <= b.hi.x && b.lo.x <= a.hi.x && a.lo.y <= b.hi.y && b.lo.y <= a.hi.y
}

impl Piece {
    fn touches(&self, other: &Piece) -> bool {
        self.cells
            .iter()
            .any(|a| other.cells.iter().any(|b| touches(a, b)))
    }
}

struct UnionFind(Vec<usize>);

impl UnionFind {
    fn add(&mut self) -> usize {
        self.0.push(self.0.len());
        self.0.len() - 1
    }
    fn root(&mut self, mut i: usize) -> usize {
        while self.0[i] != i {
            self.0[i] = self.0[self.0[i]];
            i = self.0[i];
        }
        i
    }
    fn join(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.root(a), self.root(b));
        if ra != rb {
            self.0[ra.max(rb)] = ra.min(rb);
        }
    }
}

/// The pieces of a region that contains H at every θ_R in `[t1, t2]` (module doc), `margin_m` of
/// clearance required on top.
fn pieces(region: &Region, t1: f64, t2: f64, margin_m: f64) -> Vec<Piece> {
    let g = &region.geometry;
    let (mid, half) = (0.5 * (t1 + t2), 0.5 * (t2 - t1).abs());
    let spin = g.patch_half_length.hypot(g.patch_half_width) * half;
    let e = region
        .footprint_half_extents(mid)
        .map(|v| (v - spin).max(0.0));
    let h = region.sheet.half_extents();
    let r = rot(mid);
    let rect = |i: usize| {
        let p = g.wheel_position(i);
        let q = r * p;
        let sweep = p.norm() * half + ROUNDING_M;
        if i < 2 {
            let hh = h - e - Vector2::repeat(margin_m);
            Rect {
                lo: -hh - q - Vector2::repeat(sweep),
                hi: hh - q + Vector2::repeat(sweep),
            }
        } else {
            let hh = h + e + Vector2::repeat(margin_m);
            Rect {
                lo: -hh - q + Vector2::repeat(sweep),
                hi: hh - q - Vector2::repeat(sweep),
            }
        }
    };
    let (h1, h2) = (rect(0), rect(1));
    let hands = Rect {
        lo: h1.lo.sup(&h2.lo),
        hi: h1.hi.inf(&h2.hi),
    };
    if hands.is_empty() {
        return Vec::new();
    }
    let feet = [rect(2), rect(3)];
    let mut xs = vec![hands.lo.x, hands.hi.x];
    let mut ys = vec![hands.lo.y, hands.hi.y];
    for f in &feet {
        xs.extend(
            [f.lo.x, f.hi.x]
                .into_iter()
                .filter(|&x| x > hands.lo.x && x < hands.hi.x),
        );
        ys.extend(
            [f.lo.y, f.hi.y]
                .into_iter()
                .filter(|&y| y > hands.lo.y && y < hands.hi.y),
        );
    }
    xs.sort_by(f64::total_cmp);
    ys.sort_by(f64::total_cmp);
    xs.dedup();
    ys.dedup();
    let (nx, ny) = (xs.len() - 1, ys.len() - 1);
    // A cell is kept when no foot rectangle's interior holds it (the feet's rectangles are open).
    let kept: Vec<bool> = (0..nx * ny)
        .map(|k| {
            let (i, j) = (k / ny, k % ny);
            let m = Vector2::new(0.5 * (xs[i] + xs[i + 1]), 0.5 * (ys[j] + ys[j + 1]));
            !feet.iter().any(|f| {
                !f.is_empty() && m.x > f.lo.x && m.x < f.hi.x && m.y > f.lo.y && m.y < f.hi.y
            })
        })
        .collect();
    // Closed cells that share a side or a corner touch: 8-neighbourhood.
    let mut label = vec![usize::MAX; nx * ny];
    let mut out = Vec::new();
    for start in 0..nx * ny {
        if !kept[start] || label[start] != usize::MAX {
            continue;
        }
        let id = out.len();
        let mut stack = vec![start];
        label[start] = id;
        let mut cells = Vec::new();
        while let Some(k) = stack.pop() {
            let (i, j) = (k / ny, k % ny);
            cells.push(Rect {
                lo: Vector2::new(xs[i], ys[j]),
                hi: Vector2::new(xs[i + 1], ys[j + 1]),
            });
            for di in -1i64..=1 {
                for dj in -1i64..=1 {
                    let (a, b) = (i as i64 + di, j as i64 + dj);
                    if a < 0 || b < 0 || a >= nx as i64 || b >= ny as i64 {
                        continue;
                    }
                    let n = a as usize * ny + b as usize;
                    if kept[n] && label[n] == usize::MAX {
                        label[n] = id;
                        stack.push(n);
                    }
                }
            }
        }
        out.push(Piece { cells });
    }
    out
}

/// H over all θ_R, sliced by `STEP_RAD`, with the connected component of every piece.
struct Components {
    /// Slice k covers θ_R in `[−π + k·step, −π + (k+1)·step]`: its pieces and their component ids.
    slices: Vec<Vec<(Piece, usize)>>,
    count: usize,
}

impl Components {
    fn new(region: &Region, margin_m: f64) -> Self {
        let n = (2.0 * PI / STEP_RAD).round() as usize;
        let step = 2.0 * PI / n as f64;
        let raw: Vec<Vec<Piece>> = (0..n)
            .map(|k| {
                let t = -PI + k as f64 * step;
                pieces(region, t, t + step, margin_m)
            })
            .collect();
        let mut uf = UnionFind(Vec::new());
        let ids: Vec<Vec<usize>> = raw
            .iter()
            .map(|s| s.iter().map(|_| uf.add()).collect())
            .collect();
        for k in 0..n {
            let next = (k + 1) % n;
            for (a, pa) in raw[k].iter().enumerate() {
                for (b, pb) in raw[next].iter().enumerate() {
                    if pa.touches(pb) {
                        uf.join(ids[k][a], ids[next][b]);
                    }
                }
            }
        }
        let mut roots = BTreeSet::new();
        let slices = raw
            .into_iter()
            .zip(ids)
            .map(|(ps, is)| {
                ps.into_iter()
                    .zip(is)
                    .map(|(p, i)| {
                        let r = uf.root(i);
                        roots.insert(r);
                        (p, r)
                    })
                    .collect()
            })
            .collect();
        Self {
            slices,
            count: roots.len(),
        }
    }

    /// The components a piece valid over θ_R in `[t1, t2]` may lie in.
    fn of(&self, piece: &Piece, t1: f64, t2: f64, into: &mut BTreeSet<usize>) {
        let n = self.slices.len();
        let step = 2.0 * PI / n as f64;
        let k0 = ((t1 + PI) / step).floor() as i64;
        let k1 = ((t2 + PI) / step).floor() as i64;
        for k in k0..=k1.min(k0 + n as i64 - 1) {
            for (p, id) in &self.slices[k.rem_euclid(n as i64) as usize] {
                if p.touches(piece) {
                    into.insert(*id);
                }
            }
        }
    }
}

/// Pieces at one end of a crossing, each with the θ_R range its slice holds (rad).
type Ends = Vec<(Piece, f64, f64)>;

/// What one crossing of a straight from an interval of θ₀ can do.
struct Crossing {
    /// For each piece of the leaf joining entry and exit: the entry pieces with their θ_R ranges, and
    /// the exit pieces with theirs.
    joined: Vec<(Ends, Ends)>,
    /// The farthest the pieces the entry holds reach (m), and θ_R there (rad).
    reached_m: f64,
    theta_r: f64,
}

/// The oracle for one robot and sheet.
pub struct Oracle<'a> {
    region: &'a Region,
    margin_m: f64,
    components: Components,
}

/// One slice of a leaf: its θ_R range, where it starts along the straight, and its pieces' nodes.
struct Slice {
    range: (f64, f64),
    at_m: f64,
    nodes: Vec<(usize, Piece)>,
}

impl<'a> Oracle<'a> {
    /// The oracle for the region's H, asking `margin_m` of clearance on top (0: the proof is about
    /// the no-slip model itself).
    pub fn new(region: &'a Region, margin_m: f64) -> Self {
        Self {
            region,
            margin_m,
            components: Components::new(region, margin_m),
        }
    }

    /// Connected components of H in (x_R, y_R, θ_R) as the oracle resolves them.
    pub fn component_count(&self) -> usize {
        self.components.count
    }

    /// The leaf of θ₀ ∈ `[u1, u2]` over the straight.
    fn cross(&self, st: &Straight, u1: f64, u2: f64) -> Crossing {
        let a = self.region.geometry.a;
        let mut uf = UnionFind(Vec::new());
        let mut slices: Vec<Slice> = Vec::new();
        let (mut lo, mut hi) = (u1, u2);
        let mut at = 0.0;
        let mut cut = false;
        'legs: for &(psi, len) in &st.legs {
            let mut l = 0.0;
            while l < len {
                let rate = wrap_angle(lo - psi)
                    .sin()
                    .abs()
                    .max(wrap_angle(hi - psi).sin().abs());
                let mut h = if rate > 0.0 { a * STEP_RAD / rate } else { len };
                h = h.max(MIN_SLICE_M).min(len - l);
                let (lo2, hi2) = (heading_after(lo, psi, h, a), heading_after(hi, psi, h, a));
                let range = (lo.min(lo2), hi.max(hi2));
                let ps = pieces(self.region, range.0, range.1, self.margin_m);
                if ps.is_empty() {
                    cut = true;
                    slices.push(Slice {
                        range,
                        at_m: at + l,
                        nodes: Vec::new(),
                    });
                    break 'legs;
                }
                let nodes: Vec<(usize, Piece)> = ps.into_iter().map(|p| (uf.add(), p)).collect();
                if let Some(prev) = slices.last() {
                    for (i, p) in &nodes {
                        for (j, q) in &prev.nodes {
                            if p.touches(q) {
                                uf.join(*i, *j);
                            }
                        }
                    }
                }
                slices.push(Slice {
                    range,
                    at_m: at + l,
                    nodes,
                });
                l += h;
                lo = lo2;
                hi = hi2;
            }
            at += len;
        }
        if slices.is_empty() {
            // Nothing left to travel: the entry slice alone.
            let nodes = pieces(self.region, lo, hi, self.margin_m)
                .into_iter()
                .map(|p| (uf.add(), p))
                .collect();
            slices.push(Slice {
                range: (lo, hi),
                at_m: 0.0,
                nodes,
            });
        }
        let entry: BTreeSet<usize> = slices[0].nodes.iter().map(|(i, _)| uf.root(*i)).collect();
        let (mut reached_m, mut theta_r) = (0.0, 0.5 * (slices[0].range.0 + slices[0].range.1));
        for s in &slices {
            if s.nodes.iter().any(|(i, _)| entry.contains(&uf.root(*i))) {
                reached_m = s.at_m;
                theta_r = 0.5 * (s.range.0 + s.range.1);
            } else {
                // The slice where the entry's pieces end: what θ_R is forced to there.
                reached_m = s.at_m;
                theta_r = 0.5 * (s.range.0 + s.range.1);
                break;
            }
        }
        let mut joined = Vec::new();
        if !cut {
            let last = slices.last().expect("a straight has a slice");
            if last.nodes.iter().all(|(i, _)| entry.contains(&uf.root(*i))) {
                reached_m = st.length();
            }
            for &r in &entry {
                let ends = |s: &Slice, uf: &mut UnionFind| -> Ends {
                    s.nodes
                        .iter()
                        .filter(|(i, _)| uf.root(*i) == r)
                        .map(|(_, p)| (p.clone(), s.range.0, s.range.1))
                        .collect()
                };
                let exits = ends(last, &mut uf);
                if !exits.is_empty() {
                    joined.push((ends(&slices[0], &mut uf), exits));
                }
            }
        }
        Crossing {
            joined,
            reached_m,
            theta_r,
        }
    }

    /// The θ₀ intervals `[u1, u2]` (rad) from which some crossing of `st` exists, merged where they
    /// meet, in increasing θ₀ from ψ − π: the straight's entry windows (an upper bound, like every
    /// "maybe" of the oracle).
    pub(crate) fn entry_windows(&self, st: &Straight) -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = self
            .intervals(st)
            .into_iter()
            .filter(|&(u1, u2)| !self.cross(st, u1, u2).joined.is_empty())
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut out: Vec<(f64, f64)> = Vec::new();
        for w in v {
            match out.last_mut() {
                Some(last) if w.0 <= last.1 + 1e-12 => last.1 = w.1,
                _ => out.push(w),
            }
        }
        out
    }

    /// Every straight of `path` with its entry windows (θ₀ intervals, rad, sheet frame).
    pub fn windows(&self, path: &Path) -> Vec<StraightWindows> {
        straights(path)
            .iter()
            .map(|st| StraightWindows {
                from_waypoint: st.from_waypoint,
                to_waypoint: st.to_waypoint,
                psi: st.legs[0].0,
                length_m: st.length(),
                s_range: st.s_range,
                windows: self.entry_windows(st),
            })
            .collect()
    }

    /// From the state `shape` at path parameter `s` on a straight: whether the rest of that straight
    /// may be crossed (`Some(false)`: proved not, whatever is done from here), or `None` when s is not
    /// on a straight.
    pub fn crossable_from(&self, path: &Path, s: f64, shape: &crate::model::Pose2) -> Option<bool> {
        let (i, f) = path.locate(s);
        let PathSegment::Line { .. } = path.segments()[i] else {
            return None;
        };
        let st = straights(path)
            .into_iter()
            .find(|st| st.s_range.0 <= s + 1e-12 && s <= st.s_range.1 + 1e-12)?;
        // The rest of the straight from s: what is left of this leg, then the legs after it.
        let first = straights_legs_from(path, i, f, &st);
        let rest = Straight { legs: first, ..st };
        let c = self.cross(&rest, shape.theta, shape.theta);
        let p = shape.position();
        let at = Rect { lo: p, hi: p };
        Some(c.joined.iter().any(|(entries, _)| {
            entries
                .iter()
                .any(|(piece, _, _)| piece.cells.iter().any(|c| touches(c, &at)))
        }))
    }

    /// θ₀ intervals of `STEP_RAD` over the circle, nearest the first leg's ψ first.
    fn intervals(&self, st: &Straight) -> Vec<(f64, f64)> {
        let n = (2.0 * PI / STEP_RAD).round() as usize;
        let step = 2.0 * PI / n as f64;
        let psi = st.legs[0].0;
        let mut v: Vec<(f64, f64)> = (0..n)
            .map(|k| {
                let u = psi - PI + k as f64 * step;
                (u, u + step)
            })
            .collect();
        v.sort_by(|a, b| {
            let d = |x: &(f64, f64)| wrap_angle(0.5 * (x.0 + x.1) - psi).abs();
            d(a).total_cmp(&d(b))
        });
        v
    }

    /// Whether `path` can be completed by any controller from any start (module doc): `Ok` when it
    /// may be, `Err` with the proof's first uncrossable straight when it cannot.
    pub fn check(&self, path: &Path) -> Result<(), Infeasibility> {
        // Components of H the run may be in before the next straight: all of them at the start.
        let mut reach: Option<BTreeSet<usize>> = None;
        for (k, st) in straights(path).iter().enumerate() {
            let mut exits = BTreeSet::new();
            let mut any_crossing = false;
            let (mut reached_m, mut theta_r) = (-1.0, 0.0);
            for (u1, u2) in self.intervals(st) {
                let c = self.cross(st, u1, u2);
                if c.reached_m > reached_m {
                    (reached_m, theta_r) = (c.reached_m, c.theta_r);
                }
                for (entries, ends) in &c.joined {
                    any_crossing = true;
                    let mut from = BTreeSet::new();
                    for (p, t1, t2) in entries {
                        self.components.of(p, *t1, *t2, &mut from);
                    }
                    if reach.as_ref().is_some_and(|r| r.is_disjoint(&from)) {
                        continue;
                    }
                    for (p, t1, t2) in ends {
                        self.components.of(p, *t1, *t2, &mut exits);
                    }
                }
                if exits.len() == self.components.count {
                    break;
                }
            }
            if exits.is_empty() {
                return Err(Infeasibility {
                    straight: k,
                    from_waypoint: st.from_waypoint,
                    to_waypoint: st.to_waypoint,
                    psi: st.legs[0].0,
                    length_m: st.length(),
                    reached_m: reached_m.max(0.0),
                    theta_r: wrap_angle(theta_r),
                    cause: if any_crossing {
                        Cause::NotConnected
                    } else {
                        Cause::NoCrossing
                    },
                });
            }
            reach = Some(exits);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Kinematics, Pose2, RobotGeometry, Sheet};
    use nalgebra::Vector3;

    fn region() -> Region {
        Region::new(RobotGeometry::default(), Sheet::default())
    }

    /// θ_R after a straight under any α matches the closed form: RK4 of eq. (8) with α switching
    /// between ±20 rad/s every 0.37 s and β going back and forth.
    #[test]
    fn closed_form_matches_the_ideal_model_under_any_alpha() {
        let kin = Kinematics::new(RobotGeometry::default());
        let a = kin.geometry().a;
        let theta_p = 0.7;
        for (psi, theta0) in [
            (0.3f64, 2.0),
            (-2.5, 0.1),
            (1.0, 1.0 + PI - 0.05),
            (0.0, -1.2),
        ] {
            // Sheet velocity 1 cm/s towards psi in its own frame, in the world frame.
            let dir = rot(theta_p) * Vector2::new(psi.cos(), psi.sin());
            let mut x = Pose2::new(-0.1, 0.02, theta0);
            let mut travelled = 0.0;
            let dt = 1e-3;
            // β is held over each step (it enters θ_R through ℓ, counted per step); α switches
            // wherever it likes.
            let rate = |x: &Pose2, t: f64, beta: f64| {
                let alpha = if (t / 0.37).floor() as i64 % 2 == 0 {
                    20.0
                } else {
                    -20.0
                };
                let v = 0.01 * beta * dir;
                kin.shape_rate(theta_p, x, &Vector3::new(v.x, v.y, 0.0), alpha)
            };
            let add = |x: &Pose2, d: Vector3<f64>, h: f64| {
                Pose2::new(x.x + h * d.x, x.y + h * d.y, x.theta + h * d.z)
            };
            for k in 0..20_000 {
                let t = k as f64 * dt;
                let beta = if (k / 3100) % 3 == 2 { -1.0 } else { 1.0 };
                let k1 = rate(&x, t, beta);
                let k2 = rate(&add(&x, k1, 0.5 * dt), t + 0.5 * dt, beta);
                let k3 = rate(&add(&x, k2, 0.5 * dt), t + 0.5 * dt, beta);
                let k4 = rate(&add(&x, k3, dt), t + dt, beta);
                x = add(&x, (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0, dt);
                travelled += 0.01 * beta * dt;
            }
            let want = heading_after(theta0, psi, travelled, a);
            // RK4 at 1 ms on a rate of order 0.2 rad/s: truncation far below 1e-9; α switches inside
            // steps, which θ_R does not see (α does not enter its rate).
            assert!(
                (wrap_angle(x.theta - want)).abs() < 1e-6,
                "psi {psi}, theta0 {theta0}: model {} vs closed form {want}",
                x.theta
            );
        }
    }

    /// A robot whose axles are 6 mm apart (a = 3 mm) with 2 mm patches and a 6 cm track: facing a
    /// sheet edge it may be turned by at most atan(a/b) ≈ 6° less its patches, and at a corner
    /// facing the diagonal its feet and hands would need `2a − 2√2·e` = −2 mm of room (e the
    /// footprint's half extent at 45°). A straight towards 45° in the sheet's frame forces θ_R to 45°.
    fn short_robot() -> Region {
        Region::new(
            RobotGeometry {
                a: 0.003,
                ..RobotGeometry::default()
            },
            Sheet::default(),
        )
    }

    fn straight_towards(psi_deg: f64, length: f64) -> Path {
        let psi = psi_deg.to_radians();
        let w = [
            Pose2::new(0.0, 0.0, 0.3),
            Pose2::new(length * (psi + 0.3).cos(), length * (psi + 0.3).sin(), 0.3),
            Pose2::new(length * (psi + 0.3).cos(), length * (psi + 0.3).sin(), 1.3),
        ];
        Path::from_waypoints(&w, Vector2::zeros(), 0.01, 0.1).unwrap()
    }

    #[test]
    fn a_straight_no_edge_or_corner_admits_is_proved_infeasible() {
        let r = short_robot();
        let oracle = Oracle::new(&r, 0.0);
        let proof = oracle
            .check(&straight_towards(45.0, 0.2))
            .expect_err("a 45° straight is uncrossable for this robot");
        assert_eq!((proof.from_waypoint, proof.to_waypoint), (0, 1));
        assert_eq!(proof.cause, Cause::NoCrossing);
        assert!((proof.psi.to_degrees() - 45.0).abs() < 1e-9);
        // The best entry is at a sheet axis (θ₀ = 180°, where H is not empty) and its piece ends within
        // a millimetre, θ_R a few degrees on towards ψ.
        assert!(proof.reached_m < 0.001, "{proof}");
        assert!(
            wrap_angle(proof.theta_r - PI).abs() < 10f64.to_radians(),
            "{proof}"
        );
        // The same robot along the sheet's own axis, and the default robot at 45°, may cross.
        assert_eq!(oracle.check(&straight_towards(0.0, 0.2)), Ok(()));
        let default = region();
        assert_eq!(
            Oracle::new(&default, 0.0).check(&straight_towards(45.0, 0.2)),
            Ok(())
        );
    }

    #[test]
    fn a_short_enough_straight_may_be_crossed_before_theta_r_gets_there() {
        // 0.2 mm of travel turns θ_R by at most 0.2 mm / 2a ≈ 2° from any entry: an entry at a sheet
        // axis (where H is not empty) gets over it before H closes.
        let r = short_robot();
        assert_eq!(
            Oracle::new(&r, 0.0).check(&straight_towards(45.0, 0.0002)),
            Ok(())
        );
    }

    /// Every pose of H at θ_R in a range lies in some piece of the range's region.
    #[test]
    fn pieces_contain_h() {
        let r = region();
        let mut rng = 12345u64;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut inside = 0;
        for _ in 0..200_000 {
            let t1 = -PI + 2.0 * PI * next();
            let t2 = t1 + 0.05 * next();
            let theta = t1 + (t2 - t1) * next();
            let p = Pose2::new(0.3 * next() - 0.15, 0.36 * next() - 0.18, theta);
            if !r.contains(&p) {
                continue;
            }
            inside += 1;
            let cell = Rect {
                lo: p.position(),
                hi: p.position(),
            };
            let ps = pieces(&r, t1, t2, 0.0);
            assert!(
                ps.iter().any(|q| q.cells.iter().any(|c| touches(c, &cell))),
                "{p:?} in H but in no piece of [{t1}, {t2}]"
            );
        }
        assert!(inside > 1000, "only {inside} samples fell in H");
    }
}
