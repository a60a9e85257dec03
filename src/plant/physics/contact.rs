//! What a wheel's contact patch stands on: the fraction of it that lies on the sheet.
//!
//! Two patches, for the two plants:
//!
//! * The model's patch (the ideal plant, `plant::kinematic`): the rectangle
//!   `2·patch_half_length × 2·patch_half_width` centred on the contact point and turned with the
//!   wheel, the patch the controller's region H keeps on or off the sheet. It is clipped against the
//!   sheet rectangle in the paper frame with parry's polygon clipper ([`Clipper`]); the fraction is by
//!   area.
//! * The O-ring's Hertz ellipse (the physics plant, [`paper_load_fraction`]): the fraction is that of
//!   the Hertz pressure p ∝ √(1 − x²/a² − y²/b²), so it is the share of the wheel's load that the sheet
//!   carries. Projected on any direction that pressure is (3/4)(1 − u²) in the ellipse's normalised
//!   support coordinate u ∈ [−1, 1], so behind one straight edge at normalised distance t the share is
//!   (2 + 3t − t³)/4 exactly; at a corner of the sheet (two edges across the ellipse) it is integrated
//!   numerically.
//!
//! Not here: the friction the load produces (`friction`, `implicit`).

use nalgebra::Vector2;
use parry2d_f64::bounding_volume::Aabb;

use super::convert::{pose_at, vec_from_glam, vec_to_glam};
use crate::model::Sheet;
use crate::plant::Surface;

/// Area fractions closer than this to 0 or 1 count as wholly off or on the sheet (dimensionless). Far
/// below any physical effect (1e-9 of a 16 mm² patch is 1.6e-14 m²), far above rounding (1e-16).
pub(crate) const FRACTION_EPS: f64 = 1e-9;

/// A wheel's contact patch, in the paper frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Patch {
    /// Centre of the patch, paper frame (m).
    pub(crate) center: Vector2<f64>,
    /// Heading of the patch's rolling direction, paper frame (rad).
    pub(crate) heading: f64,
    /// Half the patch's length along the rolling direction (m).
    pub(crate) half_length: f64,
    /// Half the patch's width across it (m).
    pub(crate) half_width: f64,
}

/// Reusable buffers for the clipper (so a step allocates nothing).
#[derive(Debug, Default, Clone)]
pub(crate) struct Clipper {
    points: Vec<rapier2d_f64::math::Vector>,
    workspace: Vec<rapier2d_f64::math::Vector>,
}

impl Clipper {
    /// Fraction (0..=1, dimensionless) of the patch's area on the sheet.
    pub(crate) fn paper_fraction(&mut self, sheet: &Sheet, patch: &Patch) -> f64 {
        let h = sheet.half_extents();
        let sheet_box = Aabb::new(vec_to_glam(-h), vec_to_glam(h));
        let pose = pose_at(patch.center, patch.heading);
        let (l, w) = (patch.half_length, patch.half_width);
        self.points.clear();
        // Counter-clockwise corners, as the clipper and the shoelace formula expect.
        for (x, y) in [(-l, -w), (l, -w), (l, w), (-l, w)] {
            self.points
                .push(pose.transform_point(vec_to_glam(Vector2::new(x, y))));
        }
        // Wholly inside (the common case), or wholly beyond one of the sheet's edges: no clipping.
        let inside = |q: &rapier2d_f64::math::Vector| q.x.abs() <= h.x && q.y.abs() <= h.y;
        if self.points.iter().all(inside) {
            return 1.0;
        }
        let beyond = [
            self.points.iter().all(|q| q.x >= h.x),
            self.points.iter().all(|q| q.x <= -h.x),
            self.points.iter().all(|q| q.y >= h.y),
            self.points.iter().all(|q| q.y <= -h.y),
        ];
        if beyond.iter().any(|b| *b) {
            return 0.0;
        }
        sheet_box.clip_polygon_with_workspace(&mut self.points, &mut self.workspace);
        let n = self.points.len();
        if n < 3 {
            return 0.0;
        }
        let twice_area: f64 = (0..n)
            .map(|k| {
                let (a, b) = (
                    vec_from_glam(self.points[k]),
                    vec_from_glam(self.points[(k + 1) % n]),
                );
                a.perp(&b)
            })
            .sum();
        (0.5 * twice_area / (4.0 * l * w)).clamp(0.0, 1.0)
    }
}

/// A wheel's Hertz contact ellipse, in the paper frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Ellipse {
    /// Centre of the ellipse, paper frame (m).
    pub(crate) center: Vector2<f64>,
    /// Heading of the wheel's rolling direction, paper frame (rad).
    pub(crate) heading: f64,
    /// Semi-axis along the rolling direction (m).
    pub(crate) half_length: f64,
    /// Semi-axis across it (m).
    pub(crate) half_width: f64,
}

/// Rings and sectors of the corner quadrature: 24 × 48 points of the unit disk (1152 evaluations,
/// only for an ellipse across two of the sheet's edges at once); the fraction is then within ≈1 % of
/// the ellipse's load.
const CORNER_RINGS: usize = 24;
const CORNER_SECTORS: usize = 48;

/// Fraction (0..=1, dimensionless) of the Hertz pressure of `patch` that lies on the sheet: the share of
/// the wheel's load the sheet carries.
pub(crate) fn paper_load_fraction(sheet: &Sheet, patch: &Ellipse) -> f64 {
    let h = sheet.half_extents();
    let (cos, sin) = (patch.heading.cos(), patch.heading.sin());
    let (a, b) = (patch.half_length, patch.half_width);
    // Support half-widths of the ellipse along the paper's x and y (m).
    let rho_x = (a * cos).hypot(b * sin);
    let rho_y = (a * sin).hypot(b * cos);
    let c = patch.center;
    // Each edge's distance from the centre, inwards, in units of the ellipse's support half-width
    // across it: ≥ 1 the ellipse lies wholly inside that edge, ≤ −1 wholly beyond it.
    let t = [
        (h.x - c.x) / rho_x,
        (h.x + c.x) / rho_x,
        (h.y - c.y) / rho_y,
        (h.y + c.y) / rho_y,
    ];
    if t.iter().any(|&t| t <= -1.0) {
        return 0.0;
    }
    let mut cuts = t.iter().filter(|&&t| t < 1.0);
    match (cuts.next(), cuts.next()) {
        (None, _) => 1.0,
        (Some(&t), None) => (2.0 + 3.0 * t - t * t * t) / 4.0,
        (Some(_), Some(_)) => {
            // p = √(1 − r²) on the unit disk; with v = √(1 − r²), p·r·dr = v²·dv, smooth in v.
            let (mut on, mut all) = (0.0, 0.0);
            for i in 0..CORNER_RINGS {
                let v = (i as f64 + 0.5) / CORNER_RINGS as f64;
                let r = (1.0 - v * v).sqrt();
                let w = v * v;
                for j in 0..CORNER_SECTORS {
                    let phi = std::f64::consts::TAU * (j as f64 + 0.5) / CORNER_SECTORS as f64;
                    let (x, y) = (a * r * phi.cos(), b * r * phi.sin());
                    let q = c + Vector2::new(cos * x - sin * y, sin * x + cos * y);
                    all += w;
                    if q.x.abs() <= h.x && q.y.abs() <= h.y {
                        on += w;
                    }
                }
            }
            on / all
        }
    }
}

/// The surface a patch with this paper fraction stands on.
pub(crate) fn surface_of(paper_fraction: f64) -> Surface {
    if paper_fraction >= 1.0 - FRACTION_EPS {
        Surface::Paper
    } else if paper_fraction <= FRACTION_EPS {
        Surface::Desk
    } else {
        Surface::Edge
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ellipse(x: f64, y: f64, heading: f64) -> Ellipse {
        Ellipse {
            center: Vector2::new(x, y),
            heading,
            half_length: 1.0e-3,
            half_width: 0.4e-3,
        }
    }

    /// The Hertz pressure's share on the sheet by brute force: a 2000 × 2000 grid over the
    /// ellipse's own frame, each cell weighted by √(1 − x²/a² − y²/b²).
    fn brute_force(sheet: &Sheet, e: &Ellipse) -> f64 {
        let h = sheet.half_extents();
        let n = 2000;
        let (mut on, mut all) = (0.0, 0.0);
        for i in 0..n {
            for j in 0..n {
                let u = 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
                let v = 2.0 * (j as f64 + 0.5) / n as f64 - 1.0;
                let r2 = u * u + v * v;
                if r2 >= 1.0 {
                    continue;
                }
                let p = (1.0 - r2).sqrt();
                let (x, y) = (e.half_length * u, e.half_width * v);
                let (c, s) = (e.heading.cos(), e.heading.sin());
                let q = e.center + Vector2::new(c * x - s * y, s * x + c * y);
                all += p;
                if q.x.abs() <= h.x && q.y.abs() <= h.y {
                    on += p;
                }
            }
        }
        on / all
    }

    #[test]
    fn the_hertz_share_on_the_sheet_follows_its_closed_form_across_one_edge() {
        let sheet = Sheet::default();
        let hx = sheet.width / 2.0;
        assert_eq!(paper_load_fraction(&sheet, &ellipse(0.0, 0.0, 0.7)), 1.0);
        assert_eq!(
            paper_load_fraction(&sheet, &ellipse(hx + 1.1e-3, 0.0, 0.0)),
            0.0
        );
        // Centred on an edge: half, at any heading (the pressure is symmetric about the centre).
        for heading in [0.0, 0.4, 1.3] {
            let f = paper_load_fraction(&sheet, &ellipse(hx, 0.0, heading));
            assert!((f - 0.5).abs() < 1e-15, "{f}");
            assert_eq!(surface_of(f), Surface::Edge);
        }
        // Obliquely across the right edge: the closed form (2 + 3t − t³)/4 against the grid. The
        // grid's cells are 1e-3 of the axes: its share is good to ≈1e-3.
        for (dx, heading) in [(-0.5e-3, 0.3), (0.2e-3, 0.9), (0.6e-3, -0.4)] {
            let e = ellipse(hx + dx, 0.01, heading);
            let (f, g) = (paper_load_fraction(&sheet, &e), brute_force(&sheet, &e));
            assert!(
                (f - g).abs() < 2e-3,
                "dx {dx}, heading {heading}: {f} vs {g}"
            );
        }
        // The label follows the ellipse, not the model's 4 × 4 mm patch: 1.05 mm inside the edge
        // along the rolling direction the ellipse (1 mm semi-axis) is wholly on the sheet.
        assert_eq!(
            surface_of(paper_load_fraction(
                &sheet,
                &ellipse(hx - 1.05e-3, 0.0, 0.0)
            )),
            Surface::Paper
        );
        assert_eq!(
            surface_of(paper_load_fraction(
                &sheet,
                &ellipse(hx - 0.95e-3, 0.0, 0.0)
            )),
            Surface::Edge
        );
    }

    #[test]
    fn at_a_corner_of_the_sheet_the_hertz_share_is_integrated() {
        let sheet = Sheet::default();
        let h = sheet.half_extents();
        // Centred on the corner, axes along the edges: a quarter by symmetry.
        let f = paper_load_fraction(&sheet, &ellipse(h.x, h.y, 0.0));
        assert!((f - 0.25).abs() < 1e-2, "{f}");
        // Turned and off-centre, against the grid: the quadrature's 24 × 48 points are good to ≈1 %.
        let e = ellipse(h.x - 0.3e-3, h.y - 0.1e-3, 0.6);
        let (f, g) = (paper_load_fraction(&sheet, &e), brute_force(&sheet, &e));
        assert!((f - g).abs() < 1e-2, "{f} vs {g}");
    }

    fn patch(x: f64, y: f64, heading: f64) -> Patch {
        Patch {
            center: Vector2::new(x, y),
            heading,
            half_length: 0.002,
            half_width: 0.001,
        }
    }

    #[test]
    fn inside_outside_and_half() {
        let sheet = Sheet::default();
        let mut c = Clipper::default();
        let hx = sheet.width / 2.0;
        assert_eq!(
            surface_of(c.paper_fraction(&sheet, &patch(0.0, 0.0, 0.7))),
            Surface::Paper
        );
        assert_eq!(
            surface_of(c.paper_fraction(&sheet, &patch(hx + 0.01, 0.0, 0.7))),
            Surface::Desk
        );
        // Centred on the right edge, rolling along x: exactly half on the sheet.
        let f = c.paper_fraction(&sheet, &patch(hx, 0.0, 0.0));
        assert!((f - 0.5).abs() < 1e-12, "{f}");
        assert_eq!(surface_of(f), Surface::Edge);
    }

    #[test]
    fn fraction_is_linear_across_an_edge_and_matches_a_strip_count() {
        // Rolling along x across the right edge: the covered length grows linearly with the centre.
        let sheet = Sheet::default();
        let mut c = Clipper::default();
        let hx = sheet.width / 2.0;
        for k in 0..=8 {
            let x = hx - 0.002 + 0.0005 * k as f64;
            let expected = ((hx - (x - 0.002)) / 0.004).clamp(0.0, 1.0);
            let f = c.paper_fraction(&sheet, &patch(x, 0.0, 0.0));
            assert!((f - expected).abs() < 1e-9, "x = {x}: {f} vs {expected}");
        }
        // A turned patch over a corner, against an independent midpoint-rule count of the area.
        let p = patch(hx - 0.0005, sheet.height / 2.0 - 0.0003, 0.6);
        let f = c.paper_fraction(&sheet, &p);
        let n = 400;
        let mut inside = 0usize;
        for i in 0..n {
            for j in 0..n {
                let u = -p.half_length + (i as f64 + 0.5) * 2.0 * p.half_length / n as f64;
                let v = -p.half_width + (j as f64 + 0.5) * 2.0 * p.half_width / n as f64;
                let q = p.center + crate::model::rot(p.heading) * Vector2::new(u, v);
                if q.x.abs() <= hx && q.y.abs() <= sheet.height / 2.0 {
                    inside += 1;
                }
            }
        }
        let counted = inside as f64 / (n * n) as f64;
        // The midpoint count errs by about one row of cells along each edge: ~2/n.
        assert!((f - counted).abs() < 2.0 / n as f64, "{f} vs {counted}");
        assert!(f > 0.05 && f < 0.95);
    }
}
