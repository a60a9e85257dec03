//! Fig. 6a: the robot's motion during one in-place rotation of the sheet, in the desk frame.

use plotters::prelude::*;

use super::{
    bounds, chart, cm, draw_robot, legend, mesh, palette, sheet_ring, svg_canvas, PlotError,
};
use crate::model::{Path, PathSegment, Pose2, RobotGeometry, Sheet};
use crate::sim::TrajectoryRow;

/// Snapshots of one rotation of the sheet.
#[derive(Debug, Clone, PartialEq)]
pub struct RotationMotion {
    /// Which turn of the path (0: the first).
    pub(crate) turn: usize,
    /// The sheet's heading change over the turn (rad).
    pub angle: f64,
    /// The point the sheet turns about, desk frame (m).
    pub(crate) pivot: nalgebra::Vector2<f64>,
    /// (t, sheet pose, robot pose) at evenly spaced instants of the turn, desk frame.
    pub snapshots: Vec<(f64, Pose2, Pose2)>,
    /// The robot centre through the whole turn, desk frame (m).
    pub(crate) trail: Vec<nalgebra::Vector2<f64>>,
    /// What run this is, for the title (e.g. "ideal model").
    pub(crate) source: Option<String>,
}

impl RotationMotion {
    /// The `turn`-th in-place rotation of `path` in a run's rows, with `snapshots` instants (the first
    /// and last row of the turn among them). `None` when the path has no such turn or the run did not
    /// reach it.
    pub fn from_rows(
        path: &Path,
        rows: &[TrajectoryRow],
        turn: usize,
        snapshots: usize,
    ) -> Option<Self> {
        let (i, (at, from, to)) = path
            .segments()
            .iter()
            .enumerate()
            .filter_map(|(i, s)| match *s {
                PathSegment::Turn { at, from, to } => Some((i, (at, from, to))),
                _ => None,
            })
            .nth(turn)?;
        let (s0, s1) = (path.s_breaks()[i], path.s_breaks()[i + 1]);
        let inside: Vec<&TrajectoryRow> = rows.iter().filter(|r| r.s >= s0 && r.s <= s1).collect();
        if inside.len() < 2 {
            return None;
        }
        let n = snapshots.max(2).min(inside.len());
        let pick = (0..n).map(|k| inside[k * (inside.len() - 1) / (n - 1)]);
        Some(Self {
            turn,
            angle: to - from,
            pivot: at,
            snapshots: pick
                .map(|r| {
                    (
                        r.t,
                        Pose2::new(r.x_p, r.y_p, r.theta_p),
                        Pose2::new(r.x_robot, r.y_robot, r.theta_robot),
                    )
                })
                .collect(),
            trail: inside
                .iter()
                .map(|r| nalgebra::Vector2::new(r.x_robot, r.y_robot))
                .collect(),
            source: None,
        })
    }
}

/// Fig. 6a: the sheet's outline and the robot (hands solid, feet half-tone) at each snapshot of one
/// rotation, from light (start) to dark (end), the robot centre's path, and the pivot.
pub fn rotation_figure(
    geometry: &RobotGeometry,
    sheet: &Sheet,
    m: &RotationMotion,
) -> Result<String, PlotError> {
    const FIG: &str = "Fig. 6a";
    if m.snapshots.is_empty() {
        return Err(PlotError::NoData {
            figure: FIG,
            why: "no snapshot of the rotation".into(),
        });
    }
    let sheets: Vec<Vec<(f64, f64)>> = m
        .snapshots
        .iter()
        .map(|(_, p, _)| sheet_ring(sheet, p))
        .collect();
    let (x, y) =
        bounds(sheets.iter().flatten().copied(), 2.0).ok_or_else(|| PlotError::NoData {
            figure: FIG,
            why: "no finite sheet pose to draw".into(),
        })?;
    let (t0, t1) = (m.snapshots[0].0, m.snapshots[m.snapshots.len() - 1].0);
    let title = format!(
        "Fig. 6a: the robot during turn {} of the sheet ({:+.0}°, t = {:.0}–{:.0} s){}",
        m.turn + 1,
        m.angle.to_degrees(),
        t0,
        t1,
        m.source
            .as_deref()
            .map_or(String::new(), |s| format!(", {s}"))
    );
    let n = m.snapshots.len();
    let shade = |k: usize| 0.25 + 0.75 * k as f64 / (n - 1).max(1) as f64;
    svg_canvas(FIG, (820, 760), |root| {
        let mut c = chart(root, &title, x, y, true)?;
        mesh(&mut c, "x, desk frame (cm)", "y, desk frame (cm)")?;
        for (k, ring) in sheets.iter().enumerate() {
            c.draw_series(std::iter::once(PathElement::new(
                ring.clone(),
                palette::SHEET_EDGE.mix(shade(k)).stroke_width(1),
            )))
            .map_err(|e| e.to_string())?;
        }
        let trail: Vec<(f64, f64)> = m.trail.iter().map(|p| cm(*p)).collect();
        c.draw_series(std::iter::once(PathElement::new(
            trail,
            palette::LINE.stroke_width(1),
        )))
        .map_err(|e| e.to_string())?
        .label("robot centre")
        .legend(|(x, y)| {
            PathElement::new(vec![(x, y), (x + 18, y)], palette::LINE.stroke_width(1))
        });
        for (k, (_, _, robot)) in m.snapshots.iter().enumerate() {
            // Faded towards white rather than made transparent, so overlapping snapshots stay readable.
            draw_robot(
                &mut c,
                geometry,
                robot,
                fade(palette::AFTER_BRACKET, shade(k)),
                2,
            )?;
        }
        c.draw_series(std::iter::once(Circle::new(
            cm(m.pivot),
            6,
            palette::AT_SWITCH.filled(),
        )))
        .map_err(|e| e.to_string())?
        .label("pivot of the turn")
        .legend(|(x, y)| Circle::new((x + 9, y), 5, palette::AT_SWITCH.filled()));
        c.draw_series(std::iter::once(PathElement::new(
            vec![],
            palette::SHEET_EDGE.stroke_width(1),
        )))
        .map_err(|e| e.to_string())?
        .label(format!("sheet at {n} instants"))
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 18, y)],
                palette::SHEET_EDGE.stroke_width(1),
            )
        });
        c.draw_series(std::iter::once(PathElement::new(
            vec![],
            palette::AFTER_BRACKET.stroke_width(2),
        )))
        .map_err(|e| e.to_string())?
        .label("robot, light to dark in time")
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 18, y)],
                palette::AFTER_BRACKET.stroke_width(2),
            )
        });
        legend(&mut c, SeriesLabelPosition::UpperLeft)
    })
}

/// `c` blended towards white: `1.0` is the colour itself.
fn fade(c: RGBColor, amount: f64) -> RGBColor {
    let f = |v: u8| (255.0 - amount * (255.0 - v as f64)).round() as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}
