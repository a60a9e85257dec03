//! The figures of the paper (Figs. 3–6) and of the batches, as SVG drawn with plotters.
//!
//! Every figure function takes data (a region, trajectory rows, loci, trial tables) and returns the
//! SVG text; `job` gathers the inputs (ideal runs, batch folders) and writes the files. Geometry is
//! drawn in centimetres with equal scales on both axes. Each figure's roles have fixed colours
//! (`palette`), so that a test can find in the SVG what a figure must contain.
//!
//! Not here: running batches.

pub(crate) mod job;
pub mod loci;
pub(crate) mod motion;
pub(crate) mod region;
pub(crate) mod stats;
pub(crate) mod switching;

use std::ops::Range;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;

use crate::model::{Pose2, RobotGeometry, Sheet};

pub use loci::{loci_figure, LocusSeries};
pub use motion::{rotation_figure, RotationMotion};
pub use region::{line_figure, region_figure};
pub use stats::{
    path_error_cdf_figure, success_rate_figure, sweep_figure, Experiment, SweepLevel, SweepSeries,
};
pub use switching::{first_of_each_kind, switch_cases, switching_figure, SwitchCase};

/// Why a figure could not be drawn.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlotError {
    /// The inputs hold nothing the figure could show.
    #[error("{figure}: nothing to draw: {why}")]
    NoData {
        /// The figure ("Fig. 3", …).
        figure: &'static str,
        /// What is missing.
        why: String,
    },
    /// A trial table lacks a column the figure needs, or holds a value of the wrong kind.
    #[error("'{file}': {message}")]
    BadTable {
        /// The `trials.csv` read.
        file: String,
        /// What is wrong with it.
        message: String,
    },
    /// The plotting backend failed.
    #[error("{figure}: drawing failed: {message}")]
    Draw {
        /// The figure.
        figure: &'static str,
        /// The backend's error.
        message: String,
    },
}

/// The fixed colours of the figures' roles.
pub mod palette {
    use plotters::style::RGBColor;

    /// The region H (Fig. 3, 4).
    pub const REGION: RGBColor = RGBColor(70, 130, 180);
    /// The rectangles of wheels 1–4 (Fig. 3): hands warm, feet cool.
    pub const WHEEL: [RGBColor; 4] = [
        RGBColor(214, 39, 40),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
    ];
    /// The line LL' (Fig. 4).
    pub(crate) const LINE: RGBColor = RGBColor(90, 90, 90);
    /// L_max, L_mid, L_min (Fig. 4).
    pub const MARK: RGBColor = RGBColor(200, 0, 120);
    /// The robot centre x_R (Fig. 4).
    pub(crate) const ROBOT: RGBColor = RGBColor(20, 20, 20);
    /// The robot at a switching point (Fig. 5).
    pub const AT_SWITCH: RGBColor = RGBColor(214, 39, 40);
    /// The robot after the bracket motion (Fig. 5).
    pub const AFTER_BRACKET: RGBColor = RGBColor(31, 119, 180);
    /// The sheet of paper.
    pub(crate) const SHEET: RGBColor = RGBColor(250, 240, 200);
    /// The outline of the sheet.
    pub const SHEET_EDGE: RGBColor = RGBColor(150, 130, 80);
    /// The intended path (Fig. 6b, 6c).
    pub const INTENDED: RGBColor = RGBColor(0, 0, 0);
    /// Trials and experiments, in order (repeating after ten).
    pub(crate) const SERIES: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];

    /// The `#RRGGBB` text the SVG backend writes for a colour.
    pub fn svg(c: RGBColor) -> String {
        format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
    }

    /// The colour of the `i`-th trial or experiment of a figure.
    pub fn series(i: usize) -> RGBColor {
        SERIES[i % SERIES.len()]
    }
}

/// Width of the intended path's line (px): it stands out over the trials' 1.5 px.
pub const INTENDED_WIDTH: u32 = 4;
/// Width of a trial's or an experiment's line (px).
pub const SERIES_WIDTH: u32 = 2;

/// A closed outline of points (cm).
pub(crate) type Ring = Vec<(f64, f64)>;

pub(crate) type Chart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

const MARGIN: u32 = 12;
const X_LABEL_AREA: u32 = 45;
const Y_LABEL_AREA: u32 = 60;
pub(crate) const FONT: &str = "sans-serif";

pub(crate) fn draw_err(figure: &'static str) -> impl Fn(String) -> PlotError {
    move |message| PlotError::Draw { figure, message }
}

/// Runs `draw` on a white SVG canvas of `size` pixels and returns the SVG text.
pub(crate) fn svg_canvas(
    figure: &'static str,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<String, PlotError> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| e.to_string())
            .and_then(|_| {
                draw(&root)?;
                root.present().map_err(|e| e.to_string())
            })
            .map_err(draw_err(figure))?;
    }
    Ok(buf)
}

/// Bounds of a set of points, grown by `pad` on every side.
pub(crate) fn bounds(
    points: impl IntoIterator<Item = (f64, f64)>,
    pad: f64,
) -> Option<(Range<f64>, Range<f64>)> {
    let mut it = points
        .into_iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let first = it.next()?;
    let (mut x, mut y) = (first.0..first.0, first.1..first.1);
    for (px, py) in it {
        x = x.start.min(px)..x.end.max(px);
        y = y.start.min(py)..y.end.max(py);
    }
    Some((x.start - pad..x.end + pad, y.start - pad..y.end + pad))
}

/// Grows the shorter data range so that one unit is as long on both axes of a plot area of
/// `pixels` (width, height).
pub(crate) fn equal_aspect(
    x: Range<f64>,
    y: Range<f64>,
    pixels: (u32, u32),
) -> (Range<f64>, Range<f64>) {
    let (pw, ph) = (pixels.0.max(1) as f64, pixels.1.max(1) as f64);
    let (dx, dy) = ((x.end - x.start).max(1e-12), (y.end - y.start).max(1e-12));
    let scale = (dx / pw).max(dy / ph);
    let (cx, cy) = (0.5 * (x.start + x.end), 0.5 * (y.start + y.end));
    let (hx, hy) = (0.5 * scale * pw, 0.5 * scale * ph);
    (cx - hx..cx + hx, cy - hy..cy + hy)
}

/// A chart of `area` with a title, axis descriptions and the given data ranges (no mesh yet).
pub(crate) fn chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    title: &str,
    x: Range<f64>,
    y: Range<f64>,
    equal: bool,
) -> Result<Chart<'a, 'b>, String> {
    let titled = area.titled(title, (FONT, 17)).map_err(|e| e.to_string())?;
    let (w, h) = titled.dim_in_pixel();
    let plot_px = (
        w.saturating_sub(2 * MARGIN + Y_LABEL_AREA),
        h.saturating_sub(2 * MARGIN + X_LABEL_AREA),
    );
    let (x, y) = if equal {
        equal_aspect(x, y, plot_px)
    } else {
        (x, y)
    };
    ChartBuilder::on(&titled)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x, y)
        .map_err(|e| e.to_string())
}

/// Draws the mesh with axis descriptions and labels at one decimal where needed.
pub(crate) fn mesh(c: &mut Chart<'_, '_>, x_desc: &str, y_desc: &str) -> Result<(), String> {
    c.configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style((FONT, 15))
        .label_style((FONT, 12))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(|e| e.to_string())
}

/// The chart's data window as `(lo, hi)` corners.
pub(crate) fn window(c: &Chart<'_, '_>) -> ((f64, f64), (f64, f64)) {
    let (x, y) = (c.x_range(), c.y_range());
    ((x.start, y.start), (x.end, y.end))
}

/// The pieces of a polyline inside the window `[lo, hi]` (Liang–Barsky on each segment). Plotters
/// clamps points outside the plotted range onto its border, which bends lines; clip them first.
pub(crate) fn clip_polyline(
    points: &[(f64, f64)],
    lo: (f64, f64),
    hi: (f64, f64),
) -> Vec<Vec<(f64, f64)>> {
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut visible = true;
        for (p, q) in [
            (-dx, a.0 - lo.0),
            (dx, hi.0 - a.0),
            (-dy, a.1 - lo.1),
            (dy, hi.1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    visible = false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !visible || t0 > t1 {
            if current.len() >= 2 {
                pieces.push(std::mem::take(&mut current));
            }
            current.clear();
            continue;
        }
        let p0 = (a.0 + t0 * dx, a.1 + t0 * dy);
        let p1 = (a.0 + t1 * dx, a.1 + t1 * dy);
        if current.last() != Some(&p0) {
            if current.len() >= 2 {
                pieces.push(std::mem::take(&mut current));
            }
            current = vec![p0];
        }
        current.push(p1);
        if t1 < 1.0 {
            pieces.push(std::mem::take(&mut current));
        }
    }
    if current.len() >= 2 {
        pieces.push(current);
    }
    pieces
}

/// The legend box in a corner of the plot.
pub(crate) fn legend<'a, 'b: 'a>(
    c: &mut Chart<'a, 'b>,
    at: SeriesLabelPosition,
) -> Result<(), String> {
    c.configure_series_labels()
        .position(at)
        .label_font((FONT, 13))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(160, 160, 160))
        .draw()
        .map_err(|e| e.to_string())
}

/// Metres to centimetres, the unit of every geometric figure.
pub(crate) fn cm(p: nalgebra::Vector2<f64>) -> (f64, f64) {
    (100.0 * p.x, 100.0 * p.y)
}

/// A rectangle `[lo, hi]` of frame `pose` as a closed ring of points (cm).
pub(crate) fn box_ring(pose: &Pose2, lo: (f64, f64), hi: (f64, f64)) -> Vec<(f64, f64)> {
    let corners = [
        (lo.0, lo.1),
        (hi.0, lo.1),
        (hi.0, hi.1),
        (lo.0, hi.1),
        (lo.0, lo.1),
    ];
    corners
        .iter()
        .map(|&(x, y)| cm(pose.transform_point(nalgebra::Vector2::new(x, y))))
        .collect()
}

/// The robot seen from above at `pose`: its body and its four wheels, each a closed ring (cm).
/// The body spans the wheel axles plus a wheel radius; a wheel is its diameter long and its contact
/// patch wide (drawn at least 4 mm wide so it shows).
pub(crate) fn robot_rings(g: &RobotGeometry, pose: &Pose2) -> (Ring, Vec<Ring>) {
    let body = box_ring(pose, (-g.a - g.c, -g.b), (g.a + g.c, g.b));
    let half_w = g.patch_half_width.max(0.002);
    let wheels = (0..4)
        .map(|i| {
            let p = g.wheel_position(i);
            box_ring(pose, (p.x - g.c, p.y - half_w), (p.x + g.c, p.y + half_w))
        })
        .collect();
    (body, wheels)
}

/// Draws a robot: body outline, wheels filled (hands solid, feet half-tone), a tick along its heading.
pub(crate) fn draw_robot(
    c: &mut Chart<'_, '_>,
    g: &RobotGeometry,
    pose: &Pose2,
    color: RGBColor,
    width: u32,
) -> Result<(), String> {
    let (body, wheels) = robot_rings(g, pose);
    for (i, w) in wheels.into_iter().enumerate() {
        let fill = if i < 2 {
            color.filled()
        } else {
            color.mix(0.45).filled()
        };
        c.draw_series(std::iter::once(Polygon::new(w, fill)))
            .map_err(|e| e.to_string())?;
    }
    c.draw_series(std::iter::once(PathElement::new(
        body,
        color.stroke_width(width),
    )))
    .map_err(|e| e.to_string())?;
    let tip = cm(pose.transform_point(nalgebra::Vector2::new(g.a + g.c, 0.0)));
    let mid = cm(pose.position());
    c.draw_series(std::iter::once(PathElement::new(
        vec![mid, tip],
        color.stroke_width(width),
    )))
    .map_err(|e| e.to_string())?;
    Ok(())
}

/// The sheet's outline at paper pose `paper` (desk frame), closed (cm).
pub(crate) fn sheet_ring(sheet: &Sheet, paper: &Pose2) -> Vec<(f64, f64)> {
    let h = sheet.half_extents();
    box_ring(paper, (-h.x, -h.y), (h.x, h.y))
}

/// A short series label: "name (n = 4)".
pub(crate) fn counted(name: &str, n: usize) -> String {
    format!("{name} (n = {n})")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_through_the_window_is_cut_at_its_border_without_bending() {
        let pieces = clip_polyline(&[(-10.0, -5.0), (10.0, 5.0)], (-2.0, -2.0), (2.0, 2.0));
        assert_eq!(pieces.len(), 1);
        let p = &pieces[0];
        assert_eq!(p.len(), 2);
        assert!(
            (p[0].0 + 2.0).abs() < 1e-12 && (p[0].1 + 1.0).abs() < 1e-12,
            "{p:?}"
        );
        assert!(
            (p[1].0 - 2.0).abs() < 1e-12 && (p[1].1 - 1.0).abs() < 1e-12,
            "{p:?}"
        );
        // A polyline leaving and re-entering the window gives two pieces; one outside, none.
        let zig = [(0.0, 0.0), (5.0, 0.0), (5.0, 1.0), (0.0, 1.0)];
        assert_eq!(clip_polyline(&zig, (-2.0, -2.0), (2.0, 2.0)).len(), 2);
        assert!(clip_polyline(&[(5.0, 5.0), (6.0, 6.0)], (-1.0, -1.0), (1.0, 1.0)).is_empty());
    }

    #[test]
    fn equal_aspect_makes_a_unit_as_long_on_both_axes() {
        let (x, y) = equal_aspect(0.0..10.0, 0.0..1.0, (500, 250));
        let (sx, sy) = ((x.end - x.start) / 500.0, (y.end - y.start) / 250.0);
        assert!((sx - sy).abs() < 1e-12);
        assert!(x.start <= 0.0 && x.end >= 10.0 && y.start <= 0.0 && y.end >= 1.0);
    }
}
