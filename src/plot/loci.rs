//! Fig. 6b and 6c: the locus of the sheet's reference point in every trial of a batch, over the
//! intended path (the hexagon of §6).

use plotters::prelude::*;

use super::{
    bounds, chart, cm, legend, mesh, palette, svg_canvas, PlotError, INTENDED_WIDTH, SERIES_WIDTH,
};
use crate::batch::locus::LocusRow;
use crate::model::{Path, Pose2};

/// One trial's locus: its label and the reference point's positions, desk frame (m), at `times` (s).
#[derive(Debug, Clone, PartialEq)]
pub struct LocusSeries {
    pub(crate) label: String,
    pub(crate) times: Vec<f64>,
    /// The reference point's position at each of `times`, desk frame (m).
    pub points: Vec<nalgebra::Vector2<f64>>,
}

impl LocusSeries {
    /// The reference point of `path` (the point the path moves) along a trial's sheet poses.
    pub fn of_reference_point(label: String, path: &Path, rows: &[LocusRow]) -> Self {
        Self {
            label,
            times: rows.iter().map(|r| r.t).collect(),
            points: rows
                .iter()
                .map(|r| {
                    path.reference_from_paper(&Pose2::new(r.x_p, r.y_p, r.theta_p))
                        .position()
                })
                .collect(),
        }
    }
}

/// The intended path of the reference point, sampled finely enough to show its corners: each
/// straight piece by its two ends (a turn in place adds no length).
pub fn intended_path(path: &Path) -> Vec<nalgebra::Vector2<f64>> {
    let mut pts = Vec::new();
    for s in path.segments() {
        if let crate::model::PathSegment::Line { from, to, .. } = s {
            if pts.last() != Some(from) {
                pts.push(*from);
            }
            pts.push(*to);
        }
    }
    if pts.is_empty() {
        pts.push(path.reference_pose(0.0).0.position());
    }
    pts
}

/// Distance from `p` to the polyline `line` (m).
pub fn distance_to(line: &[nalgebra::Vector2<f64>], p: &nalgebra::Vector2<f64>) -> f64 {
    match line {
        [] => f64::NAN,
        [only] => (p - only).norm(),
        _ => line
            .windows(2)
            .map(|w| {
                let d = w[1] - w[0];
                let t = ((p - w[0]).dot(&d) / d.norm_squared().max(1e-300)).clamp(0.0, 1.0);
                (p - (w[0] + d * t)).norm()
            })
            .fold(f64::INFINITY, f64::min),
    }
}

/// Fig. 6b/6c: above, the intended path (black, wide) and each trial's locus (one colour per trial,
/// listed in the legend), each trial's end marked by a dot and the path's start (and goal) by a
/// square; below, each trial's distance from the intended path against time, which shows the
/// trials apart where their loci overlap at the scale of the path.
pub fn loci_figure(
    title: &str,
    intended: &[nalgebra::Vector2<f64>],
    loci: &[LocusSeries],
) -> Result<String, PlotError> {
    const FIG: &str = "Fig. 6b/6c";
    if loci.iter().all(|l| l.points.is_empty()) {
        return Err(PlotError::NoData {
            figure: FIG,
            why: "no trial has a locus".into(),
        });
    }
    let all = intended
        .iter()
        .chain(loci.iter().flat_map(|l| l.points.iter()))
        .map(|p| cm(*p));
    let (x, mut y) = bounds(all, 4.0).ok_or_else(|| PlotError::NoData {
        figure: FIG,
        why: "no finite point to draw".into(),
    })?;
    // Room above the data for the legend (about 17 px a line in a plot some 700 px tall), so that it
    // hides no locus.
    y.end += (loci.len() + 1) as f64 * 0.026 * (y.end - y.start);
    let t_end = loci
        .iter()
        .flat_map(|l| l.times.iter())
        .fold(0.0f64, |a, &b| a.max(b))
        .max(1e-3);
    let deviations: Vec<Vec<(f64, f64)>> = loci
        .iter()
        .map(|l| {
            l.times
                .iter()
                .zip(&l.points)
                .map(|(t, p)| (*t, 100.0 * distance_to(intended, p)))
                .collect()
        })
        .collect();
    let d_max = deviations
        .iter()
        .flatten()
        .map(|p| p.1)
        .filter(|d| d.is_finite())
        .fold(0.0f64, f64::max);
    svg_canvas(FIG, (860, 1120), |root| {
        let (top, bottom) = root.split_vertically(820);
        let mut d = chart(
            &bottom,
            "distance of each trial's reference point from the intended path",
            0.0..t_end,
            0.0..(1.1 * d_max).max(0.05),
            false,
        )?;
        mesh(&mut d, "time (s)", "distance (cm)")?;
        for (k, dev) in deviations.iter().enumerate() {
            d.draw_series(std::iter::once(PathElement::new(
                dev.clone(),
                palette::series(k).stroke_width(SERIES_WIDTH),
            )))
            .map_err(|e| e.to_string())?;
        }
        let root = &top;
        let mut c = chart(root, title, x, y, true)?;
        mesh(
            &mut c,
            "x of the sheet's reference point, desk frame (cm)",
            "y, desk frame (cm)",
        )?;
        let ring: Vec<(f64, f64)> = intended.iter().map(|p| cm(*p)).collect();
        c.draw_series(std::iter::once(PathElement::new(
            ring.clone(),
            palette::INTENDED.stroke_width(INTENDED_WIDTH),
        )))
        .map_err(|e| e.to_string())?
        .label("intended path")
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 18, y)],
                palette::INTENDED.stroke_width(INTENDED_WIDTH),
            )
        });
        if let Some(&start) = ring.first() {
            c.draw_series(std::iter::once(
                EmptyElement::at(start)
                    + Rectangle::new([(-6, -6), (6, 6)], palette::INTENDED.filled())
                    + Text::new("start / goal", (10, 8), (super::FONT, 14)),
            ))
            .map_err(|e| e.to_string())?;
        }
        for (k, l) in loci.iter().enumerate() {
            let color = palette::series(k);
            let pts: Vec<(f64, f64)> = l.points.iter().map(|p| cm(*p)).collect();
            let end = pts.last().copied();
            c.draw_series(std::iter::once(PathElement::new(
                pts,
                color.stroke_width(SERIES_WIDTH),
            )))
            .map_err(|e| e.to_string())?
            .label(l.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(SERIES_WIDTH))
            });
            if let Some(e) = end {
                c.draw_series(std::iter::once(Circle::new(e, 5, color.filled())))
                    .map_err(|e| e.to_string())?;
            }
        }
        legend(&mut c, SeriesLabelPosition::UpperRight)
    })
}
