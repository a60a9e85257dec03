//! The constraint region H of eq. (4) (MODEL.md §3, Fig. 3) and the segment LL' of Fig. 4.
//!
//! For a given θ_R every wheel's contact patch has a footprint: the paper-frame bounding box of the
//! rotated patch rectangle. A hand is on the paper when its footprint lies wholly inside the sheet; a foot
//! is off the paper when its footprint does not meet the sheet. The box is exact for the hands and
//! conservative for the feet (by at most the patch's corner, a fraction of a millimetre). With it, every
//! wheel's condition on the robot centre `(x_R, y_R)` is an axis-aligned rectangle of the paper frame: the
//! sheet shrunk (hands) or grown (feet) by the footprint, shifted by `−R(θ_R)·p_i`, and
//! `H = (Hand1 ∩ Hand2) \ (Foot3 ∪ Foot4)`, an orthogonal polygon that need not be convex.
//!
//! Not here: how the robot moves inside H (`kinematics`, `control`).

use nalgebra::Vector2;
use serde::Serialize;

use super::geometry::{rot_of, Heading, Pose2, RobotGeometry, Sheet};

/// An axis-aligned rectangle `[lo.x, hi.x] × [lo.y, hi.y]` of the paper frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// The corner of smallest x and y (m).
    pub lo: Vector2<f64>,
    /// The corner of largest x and y (m).
    pub hi: Vector2<f64>,
}

impl Rect {
    pub(crate) fn is_empty(&self) -> bool {
        !(self.lo.x < self.hi.x && self.lo.y < self.hi.y)
    }
    fn contains_closed(&self, p: &Vector2<f64>) -> bool {
        p.x >= self.lo.x && p.x <= self.hi.x && p.y >= self.lo.y && p.y <= self.hi.y
    }
    fn contains_open(&self, p: &Vector2<f64>) -> bool {
        p.x > self.lo.x && p.x < self.hi.x && p.y > self.lo.y && p.y < self.hi.y
    }
}

/// Which sheet edge a wheel meets: the axis normal to that edge (0 = x, 1 = y) and its side (−1 or +1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub(crate) struct SheetEdge {
    pub(crate) axis: usize,
    pub(crate) side: i8,
}

/// The constraint that ends a segment: wheel index (0..4) and the sheet edge it reaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub(crate) struct Bound {
    pub(crate) wheel: usize,
    pub(crate) edge: SheetEdge,
}

/// The three kinds of switching point of §5.2 (Fig. 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum SwitchKind {
    /// A vertex of H made by hand constraints alone: a hand at a paper corner.
    P,
    /// A vertex of H made by a hand edge and a foot edge (or two feet).
    Q,
    /// Two opposite (parallel) edges of H converge.
    R,
}

impl SwitchKind {
    pub(crate) fn label(&self) -> &'static str {
        match self {
            SwitchKind::P => "P",
            SwitchKind::Q => "Q",
            SwitchKind::R => "R",
        }
    }
}

/// The connected piece of the line through `(x_R, y_R)` along `g` (Fig. 4) inside H.
///
/// The parameter `t` (m) runs along `u = (cos θ_R, sin θ_R)`; `t = 0` is the current robot centre.
/// Moving along `+u` drives the robot forwards, its hands deeper onto the sheet: that end is `L_min`
/// (robot closest to the paper); the `−u` end is `L_max` (robot farthest from it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Parameter of L_max (≤ 0).
    pub(crate) t_max_end: f64,
    /// Parameter of L_min (≥ 0).
    pub(crate) t_min_end: f64,
    /// Constraint at L_max.
    pub(crate) bound_at_max: Bound,
    /// Constraint at L_min.
    pub(crate) bound_at_min: Bound,
}

impl Segment {
    /// Parameter length of the segment, from L_max to L_min (m along `u`).
    pub fn length(&self) -> f64 {
        self.t_min_end - self.t_max_end
    }
    /// Parameter of L_mid.
    pub fn t_mid(&self) -> f64 {
        0.5 * (self.t_min_end + self.t_max_end)
    }
    /// Signed distance d from the robot centre to L_mid along `u` (eq. 15).
    pub fn d(&self) -> f64 {
        self.t_mid()
    }
    /// The kind of switching point this segment would close at.
    pub(crate) fn switch_kind(&self) -> SwitchKind {
        let (a, b) = (self.bound_at_max, self.bound_at_min);
        if a.edge.axis == b.edge.axis {
            SwitchKind::R
        } else if a.wheel < 2 && b.wheel < 2 {
            SwitchKind::P
        } else {
            SwitchKind::Q
        }
    }
}

/// The pieces of a line that lie in H ([`Region::line_pieces`]), in order of `t`: at most three, the
/// hands' interval cut by the two feet's intervals (each foot's interval is one piece of the line, so
/// it splits at most one piece in two). Held inline: the controller asks for them at every step of
/// every look-ahead.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LinePieces {
    items: [Option<Segment>; 3],
    len: usize,
}

impl LinePieces {
    fn push(&mut self, s: Segment) {
        self.items[self.len] = Some(s);
        self.len += 1;
    }
}

impl IntoIterator for LinePieces {
    type Item = Segment;
    type IntoIter = std::iter::Flatten<std::array::IntoIter<Option<Segment>, 3>>;
    fn into_iter(self) -> Self::IntoIter {
        self.items.into_iter().flatten()
    }
}

/// The region H for one robot and sheet.
#[derive(Debug, Clone, Copy)]
pub struct Region {
    /// The robot's wheel layout.
    pub geometry: RobotGeometry,
    pub(crate) sheet: Sheet,
}

/// One wheel's rectangle of robot-centre positions at a given θ_R: inside it a hand is on the sheet;
/// inside it (open) a foot touches the sheet.
#[derive(Debug, Clone, Copy)]
pub struct WheelRects {
    /// Wheels 1..4's rectangles (paper frame, m): the two hands', then the two feet's.
    pub rects: [Rect; 4],
}

impl Region {
    /// The region of a robot with layout `geometry` on `sheet`.
    pub fn new(geometry: RobotGeometry, sheet: Sheet) -> Self {
        Self { geometry, sheet }
    }

    /// Half extents of a wheel footprint (the paper-frame box of the rotated contact patch).
    pub(crate) fn footprint_half_extents(&self, theta_r: f64) -> Vector2<f64> {
        let (s, c) = theta_r.sin_cos();
        self.footprint_of(s, c)
    }

    /// [`Self::footprint_half_extents`] from sin θ_R and cos θ_R.
    fn footprint_of(&self, s: f64, c: f64) -> Vector2<f64> {
        let (l, w) = (
            self.geometry.patch_half_length,
            self.geometry.patch_half_width,
        );
        Vector2::new(l * c.abs() + w * s.abs(), l * s.abs() + w * c.abs())
    }

    /// Per-wheel rectangles of Fig. 3 (the light rectangles).
    pub fn wheel_rects(&self, theta_r: f64) -> WheelRects {
        let (s, c) = theta_r.sin_cos();
        self.wheel_rects_of(s, c)
    }

    /// [`Self::wheel_rects`] from sin θ_R and cos θ_R.
    fn wheel_rects_of(&self, s: f64, c: f64) -> WheelRects {
        let e = self.footprint_of(s, c);
        let h = self.sheet.half_extents();
        let r = rot_of(s, c);
        let rects = std::array::from_fn(|i| {
            let q = r * self.geometry.wheel_position(i);
            let half = if i < 2 { h - e } else { h + e };
            Rect {
                lo: -half - q,
                hi: half - q,
            }
        });
        WheelRects { rects }
    }

    /// Hand1 ∩ Hand2: where both hands are on the sheet.
    pub(crate) fn hands_rect(&self, theta_r: f64) -> Rect {
        let w = self.wheel_rects(theta_r);
        Rect {
            lo: w.rects[0].lo.sup(&w.rects[1].lo),
            hi: w.rects[0].hi.inf(&w.rects[1].hi),
        }
    }

    /// Whether the shape `x_R` is in H (boundary included).
    pub(crate) fn contains(&self, shape: &Pose2) -> bool {
        let w = self.wheel_rects(shape.theta);
        let p = shape.position();
        w.rects[0].contains_closed(&p)
            && w.rects[1].contains_closed(&p)
            && !w.rects[2].contains_open(&p)
            && !w.rects[3].contains_open(&p)
    }

    /// Each wheel's clearance to the edge that constrains it (m): for a hand, how far its footprint is
    /// inside the sheet; for a foot, how far its footprint is outside. Negative when violated.
    pub(crate) fn clearances(&self, shape: &Pose2) -> [f64; 4] {
        let (s, c) = shape.theta.sin_cos();
        self.clearances_of(shape, s, c)
    }

    /// [`Self::clearances`] from sin θ_R and cos θ_R.
    fn clearances_of(&self, shape: &Pose2, s: f64, c: f64) -> [f64; 4] {
        let e = self.footprint_of(s, c);
        let h = self.sheet.half_extents();
        let r = rot_of(s, c);
        std::array::from_fn(|i| {
            let p = shape.position() + r * self.geometry.wheel_position(i);
            if i < 2 {
                (h.x - e.x - p.x.abs()).min(h.y - e.y - p.y.abs())
            } else {
                (p.x.abs() - h.x - e.x).max(p.y.abs() - h.y - e.y)
            }
        })
    }

    /// A bound r on how fast a wheel's clearance changes as the robot turns on the sheet: the
    /// farthest wheel's distance from the robot centre plus the half-diagonal of its patch (a
    /// footprint's half extent turns at most that fast, |d/dθ (l|cos θ| + w|sin θ|)| ≤ √(l² + w²)).
    /// Every clearance changes at most at |ẋ_R| + r·|θ̇_R|.
    pub(crate) fn clearance_lever(&self) -> f64 {
        let g = &self.geometry;
        (0..4)
            .map(|i| g.wheel_position(i).norm())
            .fold(0.0, f64::max)
            + g.patch_half_length.hypot(g.patch_half_width)
    }

    /// [`Self::min_clearance_bound_over`] between two angles (rad), computed in full.
    #[cfg(test)]
    pub(crate) fn min_clearance_bound_about(&self, h: Vector2<f64>, from: f64, to: f64) -> f64 {
        self.min_clearance_bound_over(h, Heading::new(from), Heading::new(to), f64::NEG_INFINITY)
    }

    /// A lower bound (m) on [`Self::min_clearance`] over every shape whose hand axle's midpoint is
    /// `h` (paper frame, m) and whose heading lies between `from` and `to` (either order, each
    /// with its sine and cosine): the shapes a pivot about h passes through as it turns from one
    /// heading to the other. Given up as soon as it is known to be below `floor` (m): it is then
    /// some value below `floor`.
    ///
    /// With h held, every wheel's position and its footprint's half extents are, within a quadrant
    /// of θ_R (where the signs of sin θ_R and cos θ_R hold), of the form `K + A·cos θ + B·sin θ`,
    /// and so is each of the terms a clearance is made of: a hand's is the smallest of four
    /// (`H.x − e.x ∓ p.x`, `H.y − e.y ∓ p.y`), a foot's the largest of four. Over an interval
    /// shorter than π such a term's least value is at an end, or `K − √(A² + B²)` when its
    /// derivative goes from negative to positive inside. The hands' bound is exact (the least of a
    /// least is the least of the least values); a foot's takes the largest of its terms' least
    /// values, which is exact where one term is the largest over the whole interval and low
    /// otherwise.
    pub(crate) fn min_clearance_bound_over(
        &self,
        h: Vector2<f64>,
        from: Heading,
        to: Heading,
        floor: f64,
    ) -> f64 {
        use std::f64::consts::{FRAC_PI_2, PI};
        let (lo, hi) = if from.angle <= to.angle {
            (from, to)
        } else {
            (to, from)
        };
        // No bound for headings not finite, beyond where a quadrant's index is exact, or more
        // than two turns apart (a pivot turns less than one): the caller checks them instead.
        if !(lo.angle.abs() <= 1e6 && hi.angle.abs() <= 1e6 && hi.angle - lo.angle <= 4.0 * PI) {
            return f64::NEG_INFINITY;
        }
        let g = &self.geometry;
        let (l, w) = (g.patch_half_length, g.patch_half_width);
        let half = self.sheet.half_extents();
        // The wheels relative to h, in the robot frame.
        let q: [Vector2<f64>; 4] =
            std::array::from_fn(|i| g.wheel_position(i) - Vector2::new(g.a, 0.0));
        // (sin, cos) at the quadrant boundaries kπ/2, by k mod 4.
        const AXES: [(f64, f64); 4] = [(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)];
        let mut bound = f64::INFINITY;
        let mut k = (lo.angle / FRAC_PI_2).floor();
        let mut start = (lo.angle, (lo.sin, lo.cos));
        let (hi, end_sc) = (hi.angle, (hi.sin, hi.cos));
        loop {
            let next_axis = (k + 1.0) * FRAC_PI_2;
            let quadrant = k.rem_euclid(4.0) as usize;
            let end = if next_axis < hi {
                (next_axis, AXES[(quadrant + 1) % 4])
            } else {
                (hi, end_sc)
            };
            // The signs of sin and cos inside the quadrant.
            let (ss, sc) = match quadrant {
                0 => (1.0, 1.0),
                1 => (1.0, -1.0),
                2 => (-1.0, -1.0),
                _ => (-1.0, 1.0),
            };
            let (s0, c0) = start.1;
            let (s1, c1) = end.1;
            // The least value over the piece of K + A·cos θ + B·sin θ.
            let least = |kk: f64, aa: f64, bb: f64| {
                let f0 = kk + aa * c0 + bb * s0;
                let f1 = kk + aa * c1 + bb * s1;
                let d0 = bb * c0 - aa * s0;
                let d1 = bb * c1 - aa * s1;
                if d0 < 0.0 && d1 > 0.0 {
                    kk - (aa * aa + bb * bb).sqrt()
                } else {
                    f0.min(f1)
                }
            };
            // Footprint half extents e = (ex_c·cos + ex_s·sin, ey_c·cos + ey_s·sin).
            let e = [(l * sc, w * ss), (w * sc, l * ss)];
            for (i, qi) in q.iter().enumerate() {
                // Wheel position p = h + R(θ)·q: (h.x + q.x·cos − q.y·sin, h.y + q.x·sin + q.y·cos).
                let p = [(h.x, qi.x, -qi.y), (h.y, qi.y, qi.x)];
                let mut wheel = if i < 2 {
                    f64::INFINITY
                } else {
                    f64::NEG_INFINITY
                };
                'terms: for axis in 0..2 {
                    let (pk, pc, ps) = p[axis];
                    let (ec, es) = e[axis];
                    for sign in [1.0, -1.0] {
                        if i < 2 {
                            // H − e − sign·p.
                            let v = least(half[axis] - sign * pk, -ec - sign * pc, -es - sign * ps);
                            if v < floor {
                                return v;
                            }
                            wheel = wheel.min(v);
                        } else {
                            // sign·p − H − e.
                            let v = least(sign * pk - half[axis], sign * pc - ec, sign * ps - es);
                            wheel = wheel.max(v);
                            if wheel >= bound {
                                // The foot cannot lower the bound: its other terms are not needed.
                                break 'terms;
                            }
                        }
                    }
                }
                bound = bound.min(wheel);
                if bound < floor {
                    return bound;
                }
            }
            if end.0 >= hi {
                break;
            }
            start = end;
            k += 1.0;
        }
        bound
    }

    /// The smallest clearance over the four wheels (m); ≥ 0 exactly when the shape is in H.
    pub(crate) fn min_clearance(&self, shape: &Pose2) -> f64 {
        self.clearances(shape)
            .into_iter()
            .fold(f64::INFINITY, f64::min)
    }

    /// [`Self::segment`] and [`Self::min_clearance`] of one shape, its heading's sine and cosine
    /// taken once (the look-ahead asks for both at every step).
    pub(crate) fn segment_and_clearance(&self, shape: &Pose2) -> (Option<Segment>, f64) {
        self.segment_and_clearance_in(shape, &Heading::new(shape.theta))
    }

    /// [`Self::min_clearance`] with the shape's heading `shape.theta` given by its sine and cosine.
    pub(crate) fn min_clearance_of(&self, shape: &Pose2, sin: f64, cos: f64) -> f64 {
        self.clearances_of(shape, sin, cos)
            .into_iter()
            .fold(f64::INFINITY, f64::min)
    }

    /// [`Self::segment_and_clearance`] with the shape's heading `shape.theta` given with its sine
    /// and cosine.
    pub(crate) fn segment_and_clearance_in(
        &self,
        shape: &Pose2,
        heading: &Heading,
    ) -> (Option<Segment>, f64) {
        debug_assert_eq!(heading.angle.to_bits(), shape.theta.to_bits());
        let (s, c) = (heading.sin, heading.cos);
        let clearance = self
            .clearances_of(shape, s, c)
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        (self.segment_of(shape, s, c), clearance)
    }

    /// [`Self::segment`] with the shape's heading `shape.theta` given with its sine and cosine.
    pub(crate) fn segment_in(&self, shape: &Pose2, heading: &Heading) -> Option<Segment> {
        debug_assert_eq!(heading.angle.to_bits(), shape.theta.to_bits());
        self.segment_of(shape, heading.sin, heading.cos)
    }

    /// The segment LL' through the current robot centre, or `None` when the centre is not in H.
    pub fn segment(&self, shape: &Pose2) -> Option<Segment> {
        let (s, c) = shape.theta.sin_cos();
        self.segment_of(shape, s, c)
    }

    /// [`Self::segment`] from sin θ_R and cos θ_R.
    fn segment_of(&self, shape: &Pose2, sin: f64, cos: f64) -> Option<Segment> {
        // The piece of [`Self::line_pieces`] that holds t = 0, followed through the feet's cuts alone:
        // the pieces are disjoint, and a piece without t = 0 has no part with it.
        let w = self.wheel_rects_of(sin, cos);
        let p = shape.position();
        let u = Vector2::new(cos, sin);
        let mut seg = hands_piece(&w, &p, &u)?;
        if !(seg.t_max_end <= 0.0 && seg.t_min_end >= 0.0) {
            return None;
        }
        for wheel in 2..4 {
            let Some((enter, exit)) = slab(&w.rects[wheel], &p, &u) else {
                continue;
            };
            if exit.0 <= enter.0 || exit.0 <= seg.t_max_end || enter.0 >= seg.t_min_end {
                continue;
            }
            if enter.0 > seg.t_max_end && enter.0 >= 0.0 {
                seg.t_min_end = enter.0;
                seg.bound_at_min = Bound {
                    wheel,
                    edge: enter.1,
                };
            } else if exit.0 < seg.t_min_end && exit.0 <= 0.0 {
                seg.t_max_end = exit.0;
                seg.bound_at_max = Bound {
                    wheel,
                    edge: exit.1,
                };
            } else {
                return None;
            }
        }
        Some(seg)
    }

    /// Every piece of the line through the robot centre along `u` that lies in H, in order of `t`.
    /// Outside H, the robot can get back along g to the nearest of them.
    pub(crate) fn line_pieces(&self, shape: &Pose2) -> LinePieces {
        let mut pieces = LinePieces::default();
        let w = self.wheel_rects(shape.theta);
        let p = shape.position();
        let u = Vector2::new(shape.theta.cos(), shape.theta.sin());
        let Some(hands) = hands_piece(&w, &p, &u) else {
            return pieces;
        };
        // Cut the hands' interval by each foot's open interval; a foot enters its rectangle where it
        // first touches the sheet from outside and leaves it where it clears the sheet again.
        pieces.push(hands);
        for wheel in 2..4 {
            let Some((enter, exit)) = slab(&w.rects[wheel], &p, &u) else {
                continue;
            };
            if exit.0 <= enter.0 {
                continue;
            }
            let mut next = LinePieces::default();
            for pc in pieces {
                if exit.0 <= pc.t_max_end || enter.0 >= pc.t_min_end {
                    next.push(pc);
                    continue;
                }
                if enter.0 > pc.t_max_end {
                    next.push(Segment {
                        t_min_end: enter.0,
                        bound_at_min: Bound {
                            wheel,
                            edge: enter.1,
                        },
                        ..pc
                    });
                }
                if exit.0 < pc.t_min_end {
                    next.push(Segment {
                        t_max_end: exit.0,
                        bound_at_max: Bound {
                            wheel,
                            edge: exit.1,
                        },
                        ..pc
                    });
                }
            }
            pieces = next;
        }
        pieces
    }

    /// Outside H: the parameter `t` of the nearest point of H on the line along g, if the line meets H.
    pub(crate) fn recovery_t(&self, shape: &Pose2) -> Option<f64> {
        self.line_pieces(shape)
            .into_iter()
            .map(|p| 0.0f64.clamp(p.t_max_end, p.t_min_end))
            .min_by(|a, b| a.abs().total_cmp(&b.abs()))
    }

    /// The kind of switching point a closing segment is (§5.2, Fig. 5): P when a hand that bounds it
    /// stands within `corner_tolerance` (m) of two perpendicular sheet edges (a hand at a paper corner);
    /// otherwise by its two bounding constraints (`Segment::switch_kind`).
    pub(crate) fn classify(
        &self,
        shape: &Pose2,
        seg: &Segment,
        corner_tolerance: f64,
    ) -> SwitchKind {
        let e = self.footprint_half_extents(shape.theta);
        let h = self.sheet.half_extents();
        let at_corner = [seg.bound_at_max.wheel, seg.bound_at_min.wheel]
            .into_iter()
            .any(|i| {
                if i >= 2 {
                    return false;
                }
                let p = shape.transform_point(self.geometry.wheel_position(i));
                h.x - e.x - p.x.abs() <= corner_tolerance
                    && h.y - e.y - p.y.abs() <= corner_tolerance
            });
        if at_corner {
            SwitchKind::P
        } else {
            seg.switch_kind()
        }
    }

    /// H as disjoint axis-aligned cells: the grid of all rectangle edges, keeping the cells inside H.
    /// Exact for this representation; used for plotting, vertex counts and brute-force checks.
    pub(crate) fn cells(&self, theta_r: f64) -> Vec<Rect> {
        let hands = self.hands_rect(theta_r);
        if hands.is_empty() {
            return Vec::new();
        }
        let w = self.wheel_rects(theta_r);
        let mut xs = vec![hands.lo.x, hands.hi.x];
        let mut ys = vec![hands.lo.y, hands.hi.y];
        for f in &w.rects[2..] {
            for x in [f.lo.x, f.hi.x] {
                if x > hands.lo.x && x < hands.hi.x {
                    xs.push(x);
                }
            }
            for y in [f.lo.y, f.hi.y] {
                if y > hands.lo.y && y < hands.hi.y {
                    ys.push(y);
                }
            }
        }
        xs.sort_by(f64::total_cmp);
        ys.sort_by(f64::total_cmp);
        xs.dedup();
        ys.dedup();
        let mut out = Vec::new();
        for xw in xs.windows(2) {
            for yw in ys.windows(2) {
                let mid = Vector2::new(0.5 * (xw[0] + xw[1]), 0.5 * (yw[0] + yw[1]));
                if !w.rects[2].contains_open(&mid) && !w.rects[3].contains_open(&mid) {
                    out.push(Rect {
                        lo: Vector2::new(xw[0], yw[0]),
                        hi: Vector2::new(xw[1], yw[1]),
                    });
                }
            }
        }
        out
    }

    /// The boundary of H as closed polygons (counter-clockwise outer rings, vertices without repeats),
    /// traced from `cells`. Collinear vertices are merged, so the vertex count is that of the polygon.
    pub fn polygons(&self, theta_r: f64) -> Vec<Vec<Vector2<f64>>> {
        trace_boundary(&self.cells(theta_r))
    }
}

/// The piece of the line `p + t·u` inside both hands' rectangles (Hand1 ∩ Hand2), each end with the
/// hand and the sheet edge that bound it; `None` when the line misses it.
#[inline(always)]
fn hands_piece(w: &WheelRects, p: &Vector2<f64>, u: &Vector2<f64>) -> Option<Segment> {
    let (mut lo, mut hi) = (
        (f64::NEG_INFINITY, None::<Bound>),
        (f64::INFINITY, None::<Bound>),
    );
    for wheel in 0..2 {
        let (enter, exit) = slab(&w.rects[wheel], p, u)?;
        // A hand leaves its rectangle through the side that stands for the sheet edge it reaches.
        if enter.0 > lo.0 {
            lo = (
                enter.0,
                Some(Bound {
                    wheel,
                    edge: enter.1,
                }),
            );
        }
        if exit.0 < hi.0 {
            hi = (
                exit.0,
                Some(Bound {
                    wheel,
                    edge: exit.1,
                }),
            );
        }
    }
    let (Some(lo_b), Some(hi_b)) = (lo.1, hi.1) else {
        return None;
    };
    if lo.0 > hi.0 {
        return None;
    }
    Some(Segment {
        t_max_end: lo.0,
        t_min_end: hi.0,
        bound_at_max: lo_b,
        bound_at_min: hi_b,
    })
}

/// Slab test of the line `p + t·u` against a rectangle: `((t_enter, edge), (t_exit, edge))`, where the
/// edges are the rectangle sides crossed, or `None` when the line misses it. Entering through the low
/// side of an axis is reported as side −1.
///
/// Inlined into its callers (every look-ahead step asks for four), with each axis's entry and exit
/// kept as a parameter and a side until the end: an axis's entry replaces the x axis's only when it
/// comes strictly later, its exit only when strictly earlier.
#[inline(always)]
fn slab(
    r: &Rect,
    p: &Vector2<f64>,
    u: &Vector2<f64>,
) -> Option<((f64, SheetEdge), (f64, SheetEdge))> {
    let (mut t_enter, mut enter_axis, mut enter_side) = (f64::NEG_INFINITY, 0, -1);
    let (mut t_exit, mut exit_axis, mut exit_side) = (f64::INFINITY, 0, 1);
    // The two axes in turn, written out (the loop's index known in each).
    let mut axis_step = |axis: usize, lo: f64, hi: f64, pk: f64, uk: f64| -> bool {
        if uk.abs() < 1e-15 {
            return !(pk < lo || pk > hi);
        }
        let (t_lo, t_hi) = ((lo - pk) / uk, (hi - pk) / uk);
        let forwards = t_lo < t_hi;
        let (t_in, t_out) = if forwards { (t_lo, t_hi) } else { (t_hi, t_lo) };
        if t_in > t_enter {
            t_enter = t_in;
            enter_axis = axis;
            enter_side = if forwards { -1 } else { 1 };
        }
        if t_out < t_exit {
            t_exit = t_out;
            exit_axis = axis;
            exit_side = if forwards { 1 } else { -1 };
        }
        true
    };
    if !axis_step(0, r.lo.x, r.hi.x, p.x, u.x) || !axis_step(1, r.lo.y, r.hi.y, p.y, u.y) {
        return None;
    }
    (t_enter <= t_exit).then_some((
        (
            t_enter,
            SheetEdge {
                axis: enter_axis,
                side: enter_side,
            },
        ),
        (
            t_exit,
            SheetEdge {
                axis: exit_axis,
                side: exit_side,
            },
        ),
    ))
}

/// Traces the outline of a union of axis-aligned cells that tile a grid.
fn trace_boundary(cells: &[Rect]) -> Vec<Vec<Vector2<f64>>> {
    use std::collections::BTreeMap;
    // Directed edges, counter-clockwise around each cell; an edge shared by two cells appears once in
    // each direction and cancels. Keys are exact bit patterns: cells share corner values exactly.
    type P = (u64, u64);
    type Edge = (P, Vector2<f64>, Vector2<f64>);
    let key = |v: Vector2<f64>| (v.x.to_bits(), v.y.to_bits());
    let mut edges: BTreeMap<(P, P), (Vector2<f64>, Vector2<f64>)> = BTreeMap::new();
    for c in cells {
        let corners = [
            c.lo,
            Vector2::new(c.hi.x, c.lo.y),
            c.hi,
            Vector2::new(c.lo.x, c.hi.y),
        ];
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            if edges.remove(&(key(b), key(a))).is_none() {
                edges.insert((key(a), key(b)), (a, b));
            }
        }
    }
    let mut next: BTreeMap<P, Vec<Edge>> = BTreeMap::new();
    let mut ordered: Vec<_> = edges.into_iter().collect();
    ordered.sort_by_key(|e| e.0);
    for ((ka, kb), (a, b)) in ordered {
        next.entry(ka).or_default().push((kb, a, b));
    }
    let mut rings = Vec::new();
    while let Some(start) = next.iter().find(|(_, v)| !v.is_empty()).map(|(k, _)| *k) {
        let mut ring = Vec::new();
        let mut at = start;
        while let Some((kb, a, _b)) = next.get_mut(&at).and_then(|v| v.pop()) {
            ring.push(a);
            at = kb;
            if at == start {
                break;
            }
        }
        rings.push(simplify_ring(ring));
    }
    rings.sort_by(|a, b| {
        let ka = a
            .iter()
            .map(|v| (v.x, v.y))
            .fold(
                (f64::INFINITY, f64::INFINITY),
                |m, v| if v < m { v } else { m },
            );
        let kb = b
            .iter()
            .map(|v| (v.x, v.y))
            .fold(
                (f64::INFINITY, f64::INFINITY),
                |m, v| if v < m { v } else { m },
            );
        ka.partial_cmp(&kb).unwrap_or(std::cmp::Ordering::Equal)
    });
    rings
}

/// Drops vertices that lie on a straight line between their neighbours.
fn simplify_ring(ring: Vec<Vector2<f64>>) -> Vec<Vector2<f64>> {
    let n = ring.len();
    (0..n)
        .filter(|&i| {
            let (p, c, q) = (ring[(i + n - 1) % n], ring[i], ring[(i + 1) % n]);
            let cross = (c - p).perp(&(q - c));
            cross.abs() > 0.0
        })
        .map(|i| ring[i])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry2d_f64::bounding_volume::Aabb;
    use parry2d_f64::math::Pose as ParryPose;
    use parry2d_f64::shape::Cuboid;
    use proptest::prelude::*;

    fn region() -> Region {
        Region::new(RobotGeometry::default(), Sheet::default())
    }

    #[test]
    fn the_bound_over_a_pivots_headings_holds_at_every_heading_and_is_exact_where_a_hand_binds() {
        // Pivots about random hand points over random heading intervals (up to 2π, across the
        // quadrants' boundaries), for the default robot and one whose patches are four times as
        // long as wide (so a footprint's length and width are told apart): the bound is below
        // the clearance at 400 headings of each, and where the least sampled clearance is a
        // hand's, within what the sampling misses of it. Given a floor, it tells whether it
        // reaches the floor as the full bound does, and is the full bound when it does.
        use rand::{Rng, SeedableRng};
        let long = RobotGeometry {
            patch_half_length: 4e-3,
            patch_half_width: 1e-3,
            ..RobotGeometry::default()
        };
        for region in [region(), Region::new(long, Sheet::default())] {
            let g = region.geometry;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            let (mut hand_bound, mut tight, mut loose_feet) = (0, 0, 0);
            for _ in 0..3000 {
                let h = Vector2::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2));
                let from = rng.random_range(-7.0..7.0);
                let span = [rng.random_range(0.0..0.05), rng.random_range(0.0..6.3)]
                    [rng.random_range(0..2)];
                let to = from + if rng.random_bool(0.5) { span } else { -span };
                let bound = region.min_clearance_bound_about(h, from, to);
                let floor = bound + rng.random_range(-0.01..0.01);
                let given =
                    region.min_clearance_bound_over(h, Heading::new(from), Heading::new(to), floor);
                assert_eq!(
                    given >= floor,
                    bound >= floor,
                    "h {h:?}, {from} → {to}, {floor}"
                );
                if bound >= floor {
                    assert_eq!(given.to_bits(), bound.to_bits());
                }
                let n = 400;
                let (mut least, mut by_hand) = (f64::INFINITY, false);
                for j in 0..=n {
                    let th = from + (to - from) * j as f64 / n as f64;
                    let c = h - g.a * Vector2::new(th.cos(), th.sin());
                    let cl = region.clearances(&Pose2::new(c.x, c.y, th));
                    assert!(
                        cl.iter().all(|&v| v >= bound - 1e-15),
                        "h {h:?}, {from} → {to}: clearances {cl:?} at {th} below the bound {bound}"
                    );
                    let m = cl.iter().copied().fold(f64::INFINITY, f64::min);
                    if m < least {
                        (least, by_hand) = (m, cl[0].min(cl[1]) <= m);
                    }
                }
                // Headings 400 apart over the span: the sampling can miss up to the clearance's
                // Lipschitz bound times half a gap.
                let miss = (g.a + region.clearance_lever()) * span / n as f64 * 0.5;
                if by_hand {
                    hand_bound += 1;
                    if least - bound <= miss + 1e-12 {
                        tight += 1;
                    }
                } else if least - bound > 1e-3 {
                    loose_feet += 1;
                }
            }
            // The hands' terms are exact: the bound falls short of a hand's least clearance only
            // where a foot's looser bound is lower still.
            assert!(hand_bound >= 500, "{hand_bound} intervals bound by a hand");
            assert!(
                tight * 10 >= hand_bound * 9,
                "{tight} of {hand_bound} tight"
            );
            // And a foot's bound is not so loose that it would rarely prove a pivot.
            assert!(
                loose_feet * 4 <= 3000,
                "{loose_feet} intervals a foot's bound misses by 1 mm"
            );
        }
        // Headings it gives no bound for: the caller checks them.
        let region = region();
        let h = Vector2::zeros();
        assert_eq!(
            region.min_clearance_bound_about(h, f64::NAN, 0.0),
            f64::NEG_INFINITY
        );
        assert_eq!(
            region.min_clearance_bound_about(h, 0.0, 1e17),
            f64::NEG_INFINITY
        );
        assert_eq!(
            region.min_clearance_bound_about(h, 0.0, 20.0),
            f64::NEG_INFINITY
        );
    }

    /// Independent brute force: place each wheel's patch with parry, take its box, test the sheet.
    fn brute_force_in_h(region: &Region, shape: &Pose2) -> bool {
        let g = region.geometry;
        let h = region.sheet.half_extents();
        let sheet = Aabb::new([-h.x, -h.y].into(), [h.x, h.y].into());
        let patch = Cuboid::new([g.patch_half_length, g.patch_half_width].into());
        (0..4).all(|i| {
            let c = shape.transform_point(g.wheel_position(i));
            let pose = ParryPose::new([c.x, c.y].into(), shape.theta);
            let aabb = patch.aabb(&pose);
            if i < 2 {
                aabb.mins.x >= sheet.mins.x
                    && aabb.mins.y >= sheet.mins.y
                    && aabb.maxs.x <= sheet.maxs.x
                    && aabb.maxs.y <= sheet.maxs.y
            } else {
                !(aabb.mins.x < sheet.maxs.x
                    && aabb.maxs.x > sheet.mins.x
                    && aabb.mins.y < sheet.maxs.y
                    && aabb.maxs.y > sheet.mins.y)
            }
        })
    }

    fn in_cells(cells: &[Rect], p: &Vector2<f64>) -> bool {
        cells.iter().any(|c| c.contains_closed(p))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        #[test]
        fn contains_agrees_with_brute_force(x in -0.2..0.2f64, y in -0.2..0.2f64, t in -3.2..3.2f64) {
            let r = region();
            let s = Pose2::new(x, y, t);
            prop_assert_eq!(r.contains(&s), brute_force_in_h(&r, &s));
            prop_assert_eq!(r.min_clearance(&s) >= 0.0, r.contains(&s));
            // Off the cell boundaries the cell decomposition agrees too.
            if r.min_clearance(&s).abs() > 1e-9 {
                prop_assert_eq!(in_cells(&r.cells(t), &s.position()), r.contains(&s));
            }
        }

        #[test]
        fn segment_is_the_line_piece_that_holds_the_centre(x in -0.2..0.2f64, y in -0.2..0.2f64, t in -3.2..3.2f64) {
            let r = region();
            let s = Pose2::new(x, y, t);
            let from_pieces = r
                .line_pieces(&s)
                .into_iter()
                .find(|p| p.t_max_end <= 0.0 && p.t_min_end >= 0.0);
            prop_assert_eq!(r.segment(&s), from_pieces);
        }

        #[test]
        fn segment_ends_are_on_the_boundary(x in -0.2..0.2f64, y in -0.2..0.2f64, t in -3.2..3.2f64) {
            let r = region();
            let s = Pose2::new(x, y, t);
            let seg = r.segment(&s);
            prop_assert_eq!(seg.is_some(), r.contains(&s));
            if let Some(seg) = seg {
                let u = Vector2::new(t.cos(), t.sin());
                let at = |tt: f64| { let p = s.position() + u * tt; Pose2::new(p.x, p.y, t) };
                // Every point of the segment is in H; just beyond either end is not (1 µm step, well above
                // rounding of O(1e-17) on 0.1 m coordinates).
                // Sample strictly inside: exactly at an end, rounding may put the point either side.
                for k in 0..=10 {
                    let tt = seg.t_max_end + 1e-9 + (seg.length() - 2e-9) * k as f64 / 10.0;
                    prop_assert!(brute_force_in_h(&r, &at(tt)), "t = {tt} inside {seg:?}");
                }
                prop_assert!(!brute_force_in_h(&r, &at(seg.t_min_end + 1e-6)));
                prop_assert!(!brute_force_in_h(&r, &at(seg.t_max_end - 1e-6)));
                // The bounding wheel's clearance is zero at its end.
                let c = r.clearances(&at(seg.t_min_end))[seg.bound_at_min.wheel];
                prop_assert!(c.abs() < 1e-12, "clearance {c}");
                let c = r.clearances(&at(seg.t_max_end))[seg.bound_at_max.wheel];
                prop_assert!(c.abs() < 1e-12, "clearance {c}");
            }
        }
    }

    #[test]
    fn region_is_non_convex_at_some_angle_and_polygon_is_closed() {
        let r = region();
        // Fig. 3 is drawn at θ_R = π/6; some angle must give a notch (more than 4 vertices).
        let mut seen_non_convex = false;
        for k in 0..72 {
            let t = k as f64 * 5f64.to_radians();
            let polys = r.polygons(t);
            let area: f64 = r
                .cells(t)
                .iter()
                .map(|c| (c.hi.x - c.lo.x) * (c.hi.y - c.lo.y))
                .sum();
            let poly_area: f64 = polys
                .iter()
                .map(|ring| {
                    let n = ring.len();
                    0.5 * (0..n)
                        .map(|i| ring[i].perp(&ring[(i + 1) % n]))
                        .sum::<f64>()
                })
                .sum();
            // Shoelace of the traced outline equals the cell area (both are sums of the same products).
            assert!(
                (area - poly_area).abs() < 1e-12,
                "θ={t}: {area} vs {poly_area}"
            );
            if polys.iter().any(|p| p.len() > 4) {
                seen_non_convex = true;
            }
        }
        assert!(seen_non_convex);
    }

    #[test]
    fn segment_bounds_name_the_wheel_and_the_sheet_edge() {
        // Straddling the −x edge heading +x: backing off, a hand reaches the −x edge; driving on, a foot
        // reaches it from outside.
        let r = region();
        let seg = r.segment(&Pose2::new(-0.11, 0.01, 0.0)).unwrap();
        let minus_x = SheetEdge { axis: 0, side: -1 };
        assert!(
            seg.bound_at_max.wheel < 2 && seg.bound_at_max.edge == minus_x,
            "{seg:?}"
        );
        assert!(
            seg.bound_at_min.wheel >= 2 && seg.bound_at_min.edge == minus_x,
            "{seg:?}"
        );
        // The strip between them is 2a long less a footprint half-length at each end.
        let g = r.geometry;
        assert!((seg.length() - (2.0 * g.a - 2.0 * g.patch_half_length)).abs() < 1e-12);
        // Straddling the +y edge heading −y: a hand at the +y edge backing off.
        let seg = r
            .segment(&Pose2::new(0.0, 0.145, -std::f64::consts::FRAC_PI_2))
            .unwrap();
        assert_eq!(seg.bound_at_max.edge, SheetEdge { axis: 1, side: 1 });
    }

    #[test]
    fn classification_of_a_pinch_between_parallel_edges_is_r() {
        // Robot at the bottom edge turned 45°, where hand 2 and foot 3 are equally far from the edge.
        let r = region();
        let seg = Segment {
            t_max_end: -1e-4,
            t_min_end: 1e-4,
            bound_at_max: Bound {
                wheel: 1,
                edge: SheetEdge { axis: 1, side: -1 },
            },
            bound_at_min: Bound {
                wheel: 2,
                edge: SheetEdge { axis: 1, side: -1 },
            },
        };
        assert_eq!(seg.switch_kind(), SwitchKind::R);
        let _ = r;
    }
}
