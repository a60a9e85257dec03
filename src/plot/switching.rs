//! Fig. 5: the switching points P, Q and R met in runs, and the configurations P′, Q′, R′ the
//! bracket motion of §5.3 leaves the robot in, drawn in the paper frame over the sheet.

use plotters::prelude::*;

use super::{
    bounds, chart, cm, draw_robot, mesh, palette, robot_rings, svg_canvas, PlotError, FONT,
};
use crate::model::{Pose2, RobotGeometry, Sheet};
use crate::sim::TrajectoryRow;

/// One switching point met in a run, read from its trajectory rows.
#[derive(Debug, Clone, PartialEq)]
pub struct SwitchCase {
    /// Where it was met (the scenario's name).
    pub(crate) run: String,
    /// "P", "Q" or "R".
    pub kind: String,
    /// Time the look-ahead saw it (s).
    pub(crate) t_switch: f64,
    /// x_R then: the robot in the paper frame at the switching point.
    pub(crate) at_switch: Pose2,
    /// When the bracket motion ended, its repetitions, and x_R then; `None` if the run ended first.
    pub after: Option<(f64, u32, Pose2)>,
    /// Whether the bracket motion escaped (`false`: it gave up after `max_repetitions`).
    pub escaped: bool,
    /// The robot centre's path in the paper frame from the switching point to the end of the bracket.
    pub(crate) trail: Vec<Pose2>,
}

fn shape_of(r: &TrajectoryRow) -> Pose2 {
    Pose2::new(r.x_r, r.y_r, r.theta_r)
}

/// The switching points of a run, in order: each starts at an event `switch_<K>_…` and ends at the
/// next `escaped_<K>_after_<n>` or `stuck_<K>_after_<n>`.
pub fn switch_cases(run: &str, rows: &[TrajectoryRow]) -> Vec<SwitchCase> {
    let mut out: Vec<SwitchCase> = Vec::new();
    let mut open: Option<SwitchCase> = None;
    for r in rows {
        if let Some(c) = open.as_mut() {
            c.trail.push(shape_of(r));
        }
        for ev in r.event.split(';').filter(|e| !e.is_empty()) {
            if let Some(rest) = ev.strip_prefix("switch_") {
                if let Some(c) = open.take() {
                    out.push(c);
                }
                open = Some(SwitchCase {
                    run: run.to_string(),
                    kind: rest.split('_').next().unwrap_or("?").to_string(),
                    t_switch: r.t,
                    at_switch: shape_of(r),
                    after: None,
                    escaped: false,
                    trail: vec![shape_of(r)],
                });
            } else if let Some((escaped, rest)) = ev
                .strip_prefix("escaped_")
                .map(|s| (true, s))
                .or_else(|| ev.strip_prefix("stuck_").map(|s| (false, s)))
            {
                if let Some(mut c) = open.take() {
                    let n = rest
                        .rsplit('_')
                        .next()
                        .and_then(|n| n.parse().ok())
                        .unwrap_or(0);
                    c.after = Some((r.t, n, shape_of(r)));
                    c.escaped = escaped;
                    out.push(c);
                }
            }
        }
    }
    out.extend(open);
    out
}

/// The first switching point of each kind, in the order P, Q, R (for Fig. 5).
pub fn first_of_each_kind(cases: &[SwitchCase]) -> Vec<SwitchCase> {
    ["P", "Q", "R"]
        .iter()
        .filter_map(|k| cases.iter().find(|c| c.kind == *k).cloned())
        .collect()
}

/// Fig. 5: one panel per switching point (at most six), each the sheet near the robot, the robot at
/// the switching point (red, labelled P, Q or R) and after the bracket motion (blue, P′, Q′, R′), and
/// the path of its centre in between. `source` names the runs in the title (e.g. "ideal model").
pub fn switching_figure(
    geometry: &RobotGeometry,
    sheet: &Sheet,
    cases: &[SwitchCase],
    source: &str,
) -> Result<String, PlotError> {
    const FIG: &str = "Fig. 5";
    const MAX_PANELS: usize = 6;
    if cases.is_empty() {
        return Err(PlotError::NoData {
            figure: FIG,
            why: "no run met a switching point".into(),
        });
    }
    let cases = &cases[..cases.len().min(MAX_PANELS)];
    let cols = cases.len().min(3);
    let rows = cases.len().div_ceil(cols);
    let size = (440 * cols as u32, 500 * rows as u32 + 40);
    let paper = Pose2::default();
    svg_canvas(FIG, size, |root| {
        let root = root
            .titled(
                &format!(
                    "Fig. 5: switching points (red) and the configurations after the bracket motion \
                     (blue){}",
                    if source.is_empty() { String::new() } else { format!(", {source}") }
                ),
                (FONT, 18),
            )
            .map_err(|e| e.to_string())?;
        let panels = root.split_evenly((rows, cols));
        for (case, area) in cases.iter().zip(panels.iter()) {
            let mut pts: Vec<(f64, f64)> = robot_rings(geometry, &case.at_switch).0;
            if let Some((_, _, after)) = &case.after {
                pts.extend(robot_rings(geometry, after).0);
            }
            let (x, y) = bounds(pts, 4.0)
                .ok_or_else(|| format!("the robot at {} is not finite", case.kind))?;
            let prime = format!("{}′", case.kind);
            let title = match &case.after {
                Some((t, n, _)) if case.escaped => format!(
                    "{} in {}: t = {:.1} s, {prime} after {n} rep. ({:.1} s)",
                    case.kind,
                    case.run,
                    case.t_switch,
                    t - case.t_switch
                ),
                Some((_, n, _)) => format!(
                    "{} in {}: t = {:.1} s, not escaped in {n} rep.",
                    case.kind, case.run, case.t_switch
                ),
                None => format!(
                    "{} in {}: t = {:.1} s, run ended",
                    case.kind, case.run, case.t_switch
                ),
            };
            let mut c = chart(area, &title, x.clone(), y.clone(), true)?;
            mesh(&mut c, "x, paper frame (cm)", "y, paper frame (cm)")?;
            // The sheet, clipped to the panel (both are axis-aligned rectangles of the paper frame).
            let (lo, hi) = super::window(&c);
            let ring = super::sheet_ring(sheet, &paper);
            let clipped = super::region::clip_ring(&ring, lo, hi);
            if clipped.len() >= 4 {
                c.draw_series(std::iter::once(Polygon::new(
                    clipped[..clipped.len() - 1].to_vec(),
                    palette::SHEET.filled(),
                )))
                .map_err(|e| e.to_string())?;
                c.draw_series(std::iter::once(PathElement::new(
                    clipped,
                    palette::SHEET_EDGE.stroke_width(1),
                )))
                .map_err(|e| e.to_string())?;
            }
            let trail: Vec<(f64, f64)> = case.trail.iter().map(|p| cm(p.position())).collect();
            c.draw_series(
                super::clip_polyline(&trail, lo, hi)
                    .into_iter()
                    .map(|piece| PathElement::new(piece, palette::LINE.stroke_width(1))),
            )
            .map_err(|e| e.to_string())?;
            // The switching point's letter behind the robot, the primed one ahead of it.
            let label = |pose: &Pose2, text: String, color: &'static RGBColor, ahead: bool| {
                let reach = geometry.a + geometry.c + 0.012;
                let back = cm(pose.transform_point(nalgebra::Vector2::new(
                    if ahead { reach } else { -reach },
                    0.0,
                )));
                Text::new(
                    text,
                    back,
                    TextStyle::from((FONT, 22).into_font().style(FontStyle::Bold))
                        .color(color)
                        .pos(plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Center,
                            plotters::style::text_anchor::VPos::Center,
                        )),
                )
            };
            draw_robot(&mut c, geometry, &case.at_switch, palette::AT_SWITCH, 2)?;
            c.draw_series(std::iter::once(label(
                &case.at_switch,
                case.kind.clone(),
                &palette::AT_SWITCH,
                false,
            )))
            .map_err(|e| e.to_string())?;
            if let Some((_, _, after)) = &case.after {
                draw_robot(&mut c, geometry, after, palette::AFTER_BRACKET, 2)?;
                c.draw_series(std::iter::once(label(
                    after,
                    prime,
                    &palette::AFTER_BRACKET,
                    true,
                )))
                .map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    })
}
