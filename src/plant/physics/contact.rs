//! What a wheel's contact patch stands on: the fraction of its area that lies on the sheet.
//!
//! The patch is the rectangle `2·patch_half_length × 2·patch_half_width` centred on the contact point and
//! turned with the wheel; it is clipped against the sheet rectangle in the paper frame with parry's
//! polygon clipper. The wheel's load is split between paper and desk by that area fraction (a uniform
//! pressure over the patch). Not here: the friction the load produces (`friction`).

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
