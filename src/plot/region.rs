//! Fig. 3 (the region H of allowable robot centres at one θ_R, with each wheel's rectangle) and
//! Fig. 4 (the line LL' through the robot centre, with L_max, L_mid and L_min).

use plotters::prelude::*;

use super::{chart, cm, legend, mesh, palette, svg_canvas, PlotError, FONT};
use crate::model::{Pose2, Region};

const SIZE: (u32, u32) = (760, 820);

/// The outline of every traced ring of H, closed, in cm.
fn rings(region: &Region, theta_r: f64) -> Vec<Vec<(f64, f64)>> {
    region
        .polygons(theta_r)
        .iter()
        .map(|ring| {
            let mut pts: Vec<(f64, f64)> = ring.iter().map(|p| cm(*p)).collect();
            if let Some(&first) = pts.first() {
                pts.push(first);
            }
            pts
        })
        .collect()
}

/// Twice the signed area of a ring (positive: counter-clockwise, an outer boundary).
fn signed_area2(ring: &[(f64, f64)]) -> f64 {
    ring.windows(2)
        .map(|w| w[0].0 * w[1].1 - w[1].0 * w[0].1)
        .sum()
}

/// Draws H: filled outer rings (holes refilled white), and every ring's outline.
fn draw_region(
    c: &mut super::Chart<'_, '_>,
    rings: &[Vec<(f64, f64)>],
    label: &str,
) -> Result<(), String> {
    for (k, r) in rings.iter().enumerate() {
        let open = r[..r.len() - 1].to_vec();
        let fill = if signed_area2(r) > 0.0 {
            palette::REGION.mix(0.45).filled()
        } else {
            WHITE.filled()
        };
        c.draw_series(std::iter::once(Polygon::new(open, fill)))
            .map_err(|e| e.to_string())?;
        let s = c
            .draw_series(std::iter::once(PathElement::new(
                r.clone(),
                palette::REGION.stroke_width(2),
            )))
            .map_err(|e| e.to_string())?;
        if k == 0 {
            s.label(label).legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 6), (x + 18, y + 6)],
                    palette::REGION.mix(0.45).filled(),
                )
            });
        }
    }
    Ok(())
}

/// Fig. 3: H at `theta_r` (rad) — the shaded polygon of robot-centre positions `(x_R, y_R)` with
/// both hands on the sheet and both feet off it — and the four light rectangles, one per wheel, inside
/// which that wheel's contact patch is on the sheet. The sheet itself is drawn for reference.
pub fn region_figure(region: &Region, theta_r: f64) -> Result<String, PlotError> {
    const FIG: &str = "Fig. 3";
    let rings = rings(region, theta_r);
    if rings.is_empty() {
        return Err(PlotError::NoData {
            figure: FIG,
            why: format!(
                "H is empty at θ_R = {:.1}°: the robot cannot straddle the sheet",
                theta_r.to_degrees()
            ),
        });
    }
    let w = region.wheel_rects(theta_r);
    let corners = w
        .rects
        .iter()
        .flat_map(|r| [cm(r.lo), cm(r.hi)])
        .collect::<Vec<_>>();
    let (x, y) = super::bounds(corners, 1.5).ok_or_else(|| PlotError::NoData {
        figure: FIG,
        why: format!("no finite wheel rectangle at θ_R = {theta_r}"),
    })?;
    let title = format!(
        "Fig. 3: allowable robot centre (x_R, y_R) at θ_R = {:.1}°",
        theta_r.to_degrees()
    );
    svg_canvas(FIG, SIZE, |root| {
        let mut c = chart(root, &title, x, y, true)?;
        mesh(&mut c, "x_R, paper frame (cm)", "y_R, paper frame (cm)")?;
        let h = region.sheet.half_extents();
        c.draw_series(std::iter::once(Rectangle::new(
            [cm(-h), cm(h)],
            palette::SHEET_EDGE.stroke_width(1),
        )))
        .map_err(|e| e.to_string())?
        .label("sheet")
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 18, y)],
                palette::SHEET_EDGE.stroke_width(1),
            )
        });
        for (i, r) in w.rects.iter().enumerate() {
            let color = palette::WHEEL[i];
            let role = if i < 2 { "hand" } else { "foot" };
            c.draw_series(std::iter::once(Rectangle::new(
                [cm(r.lo), cm(r.hi)],
                color.mix(0.06).filled(),
            )))
            .map_err(|e| e.to_string())?;
            c.draw_series(std::iter::once(Rectangle::new(
                [cm(r.lo), cm(r.hi)],
                color.stroke_width(2),
            )))
            .map_err(|e| e.to_string())?
            .label(format!("wheel {} ({role}) on the sheet", i + 1))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        }
        draw_region(&mut c, &rings, "H: hands on, feet off")?;
        legend(&mut c, SeriesLabelPosition::UpperRight)
    })
}

/// Fig. 4: H at the robot's θ_R, the line LL' through the robot centre along g (the robot's heading),
/// the piece of it inside H from L_max (robot farthest from the sheet) to L_min (closest), and its
/// midpoint L_mid, the target of α = k_p·d (eq. 15). Zoomed on the robot.
pub fn line_figure(region: &Region, shape: &Pose2) -> Result<String, PlotError> {
    const FIG: &str = "Fig. 4";
    let Some(seg) = region.segment(shape) else {
        return Err(PlotError::NoData {
            figure: FIG,
            why: format!(
                "the robot centre ({:.4}, {:.4}) m at θ_R = {:.1}° is not in H",
                shape.x,
                shape.y,
                shape.theta.to_degrees()
            ),
        });
    };
    let u = nalgebra::Vector2::new(shape.theta.cos(), shape.theta.sin());
    let p = shape.position();
    let at = |t: f64| cm(p + u * t);
    let (l_max, l_mid, l_min) = (at(seg.t_max_end), at(seg.t_mid()), at(seg.t_min_end));
    // A window around the segment, at least 8 cm across, so that H's nearby edges show.
    let half = (0.5 * 100.0 * seg.length()).max(4.0) + 2.0;
    let centre = l_mid;
    let (x, y) = (
        centre.0 - half..centre.0 + half,
        centre.1 - half..centre.1 + half,
    );
    let rings = rings(region, shape.theta);
    let title = format!(
        "Fig. 4: line LL' along g at θ_R = {:.1}° (|LL'| = {:.1} cm, d = {:.1} cm)",
        shape.theta.to_degrees(),
        100.0 * seg.length(),
        100.0 * seg.d()
    );
    svg_canvas(FIG, SIZE, |root| {
        let mut c = chart(root, &title, x.clone(), y.clone(), true)?;
        mesh(&mut c, "x_R, paper frame (cm)", "y_R, paper frame (cm)")?;
        let (lo, hi) = super::window(&c);
        let clipped: Vec<Vec<(f64, f64)>> = rings
            .iter()
            .map(|r| clip_ring(r, lo, hi))
            .filter(|r| r.len() >= 4)
            .collect();
        draw_region(&mut c, &clipped, "H")?;
        // The whole line through the window, then the piece inside H.
        let far = 3.0 * half / 100.0;
        c.draw_series(
            super::clip_polyline(&[at(-far), at(far)], lo, hi)
                .into_iter()
                .map(|piece| PathElement::new(piece, palette::LINE.stroke_width(1))),
        )
        .map_err(|e| e.to_string())?
        .label("line along g")
        .legend(|(x, y)| {
            PathElement::new(vec![(x, y), (x + 18, y)], palette::LINE.stroke_width(1))
        });
        c.draw_series(std::iter::once(PathElement::new(
            vec![l_max, l_min],
            palette::LINE.stroke_width(4),
        )))
        .map_err(|e| e.to_string())?
        .label("LL' inside H")
        .legend(|(x, y)| {
            PathElement::new(vec![(x, y), (x + 18, y)], palette::LINE.stroke_width(4))
        });
        let mark = |pt: (f64, f64), name: &str| {
            EmptyElement::at(pt)
                + Circle::new((0, 0), 6, palette::MARK.filled())
                + Text::new(
                    name.to_string(),
                    (9, -18),
                    (FONT, 15).into_font().color(&palette::MARK),
                )
        };
        c.draw_series([
            mark(l_max, "L_max"),
            mark(l_mid, "L_mid"),
            mark(l_min, "L_min"),
        ])
        .map_err(|e| e.to_string())?;
        c.draw_series(std::iter::once(
            EmptyElement::at(cm(p))
                + Cross::new((0, 0), 7, palette::ROBOT.stroke_width(2))
                + Text::new("x_R", (9, 4), (FONT, 15).into_font().color(&palette::ROBOT)),
        ))
        .map_err(|e| e.to_string())?
        .label("robot centre")
        .legend(|(x, y)| Cross::new((x + 9, y), 5, palette::ROBOT.stroke_width(2)));
        legend(&mut c, SeriesLabelPosition::UpperRight)
    })
}

/// Sutherland–Hodgman: a closed ring clipped to the window `[lo, hi]`, returned closed.
pub(crate) fn clip_ring(ring: &[(f64, f64)], lo: (f64, f64), hi: (f64, f64)) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = ring[..ring.len().saturating_sub(1)].to_vec();
    // (axis, bound, keep where coordinate ≥ bound when `low`)
    for (axis, bound, low) in [
        (0, lo.0, true),
        (0, hi.0, false),
        (1, lo.1, true),
        (1, hi.1, false),
    ] {
        if pts.is_empty() {
            break;
        }
        let coord = |p: &(f64, f64)| if axis == 0 { p.0 } else { p.1 };
        let inside = |p: &(f64, f64)| {
            if low {
                coord(p) >= bound
            } else {
                coord(p) <= bound
            }
        };
        let mut out = Vec::with_capacity(pts.len() + 4);
        for k in 0..pts.len() {
            let (a, b) = (pts[k], pts[(k + 1) % pts.len()]);
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                out.push(a);
            }
            if ia != ib {
                let t = (bound - coord(&a)) / (coord(&b) - coord(&a));
                out.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
            }
        }
        pts = out;
    }
    if let Some(&first) = pts.first() {
        pts.push(first);
    }
    pts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_a_square_to_a_window_keeps_the_overlap() {
        let sq = vec![(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0), (0.0, 0.0)];
        let c = clip_ring(&sq, (1.0, 1.0), (3.0, 3.0));
        assert_eq!(c.len(), 5);
        assert!((signed_area2(&c) - 2.0).abs() < 1e-12, "{c:?}");
        assert!(clip_ring(&sq, (5.0, 5.0), (6.0, 6.0)).len() < 4);
    }
}
