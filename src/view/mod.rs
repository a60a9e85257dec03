//! A trial seen in the browser: trajectory CSVs turned into one self-contained HTML page that plays the
//! trial back — the sheet, the robot's body, each wheel's contact patch coloured by the surface under it
//! and its slip, LL′ with L_min, L_mid and L_max (§5, eq. 15), the intended path and the sheet's locus,
//! a time slider with play/pause and speed, the events as marks on the timeline, and slip per wheel and
//! path error against time. Several trajectories overlay (e.g. open and closed loop of one trial).
//!
//! The page needs no network: its script, style and data are inline. It exposes what a test reads back:
//! the robot body of trajectory `k` is `<g id="robot-k">` with `data-x`, `data-y`, `data-theta` (the
//! CSV's true robot pose, world frame, at the slider's time) and the SVG transform that draws it there;
//! the slider is `<input id="time">`; event marks are `<button class="mark" data-t=…>`.
//!
//! Not here: running trials (`sim`) or the SVG figures of batches (`plot`).

pub(crate) mod index;

use std::path::Path;

use anyhow::{bail, Context};
use serde::Serialize;

use crate::model::{Pose2, Region};
use crate::sim::TrajectoryRow;

/// The page's script and style, inlined into every page.
const SCRIPT: &str = include_str!("viewer.js");
const STYLE: &str = include_str!("viewer.css");

/// One trajectory to show, with the label the page gives it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Trace {
    pub(crate) label: String,
    pub(crate) rows: Vec<TrajectoryRow>,
}

/// Reads a trajectory CSV (as `simulate` writes it); errors name the file and the line.
pub(crate) fn read_trajectory(path: &Path) -> anyhow::Result<Vec<TrajectoryRow>> {
    if path.is_dir() {
        bail!(
            "'{}' is a folder; give a trajectory CSV (one `simulate --out` wrote, or a batch's \
             trajectories/trial_NNNN.csv)",
            path.display()
        );
    }
    let mut rd = csv::Reader::from_path(path)
        .with_context(|| format!("reading trajectory '{}'", path.display()))?;
    let mut rows = Vec::new();
    for (k, r) in rd.deserialize().enumerate() {
        let r: TrajectoryRow = r.with_context(|| {
            format!(
                "'{}' line {}: not a trajectory row of `simulate`",
                path.display(),
                k + 2
            )
        })?;
        // The page draws the true poses; a pose that is not a number cannot be drawn (a run that
        // diverged ends its finite rows on the line before).
        let pose = [
            ("t", r.t),
            ("x_p", r.x_p),
            ("y_p", r.y_p),
            ("theta_p", r.theta_p),
            ("x_r", r.x_r),
            ("y_r", r.y_r),
            ("theta_r", r.theta_r),
            ("x_robot", r.x_robot),
            ("y_robot", r.y_robot),
            ("theta_robot", r.theta_robot),
        ];
        if let Some((name, v)) = pose.iter().find(|(_, v)| !v.is_finite()) {
            bail!(
                "'{}' line {}: {name} = {v}: the time or pose is not finite, and the page cannot \
                 draw it",
                path.display(),
                k + 2
            );
        }
        // Labels the page colours or names: one it does not know is a file `simulate` did not write.
        if let Some((name, v)) = surfaces(&r)
            .into_iter()
            .find(|(_, v)| surface_code(v).is_none())
        {
            bail!(
                "'{}' line {}: {name} = '{v}': not a surface (paper, desk or edge)",
                path.display(),
                k + 2
            );
        }
        if !MODES.contains(&r.mode.as_str()) {
            bail!(
                "'{}' line {}: mode = '{}': not a drive mode ({})",
                path.display(),
                k + 2,
                r.mode,
                MODES.join(", ")
            );
        }
        rows.push(r);
    }
    if rows.is_empty() {
        bail!("'{}' holds no trajectory rows", path.display());
    }
    if let Some(k) = rows.windows(2).position(|w| w[1].t < w[0].t) {
        bail!(
            "'{}' line {}: time t = {} goes back from {} on the line before",
            path.display(),
            k + 3,
            rows[k + 1].t,
            rows[k].t
        );
    }
    Ok(rows)
}

/// One mark on the timeline.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct Mark {
    /// When (s).
    t: f64,
    /// `switch`, `repetition`, `escaped`, `stuck`, `left_region`, `completed` or `loss`.
    kind: &'static str,
    /// What the mark says when pointed at.
    text: String,
}

/// What the script draws for one trajectory: columns of its rows (world frame, SI units).
#[derive(Debug, Clone, PartialEq, Serialize)]
struct TraceData {
    label: String,
    t: Vec<f64>,
    s: Vec<f64>,
    x_robot: Vec<f64>,
    y_robot: Vec<f64>,
    theta_robot: Vec<f64>,
    x_p: Vec<f64>,
    y_p: Vec<f64>,
    theta_p: Vec<f64>,
    x_p_target: Vec<f64>,
    y_p_target: Vec<f64>,
    theta_p_target: Vec<f64>,
    /// Slip speed per wheel (m/s).
    slip: [Vec<f64>; 4],
    /// Surface per wheel: 0 paper, 1 desk, 2 edge (`read_trajectory` refuses any other label).
    surface: [Vec<u8>; 4],
    /// LL′ through the true robot centre: parameters of L_max (≤ 0) and L_min (≥ 0) along the robot's
    /// heading from its centre (m); `null` outside H.
    l_max: Vec<Option<f64>>,
    l_min: Vec<Option<f64>>,
    /// |true sheet centre − x_P(s)| (m) and the heading difference (rad).
    path_error: Vec<f64>,
    angle_error: Vec<f64>,
    phase: Vec<String>,
    mode: Vec<String>,
    marks: Vec<Mark>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
struct PageData {
    title: String,
    /// Sheet extents along its x and y axes (m).
    sheet: [f64; 2],
    /// a, b (m) and the patch half-length and half-width (m).
    robot: RobotData,
    traces: Vec<TraceData>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
struct RobotData {
    a: f64,
    b: f64,
    patch_half_length: f64,
    patch_half_width: f64,
}

/// Each wheel's surface column of a trajectory row: its name and its label.
fn surfaces(r: &TrajectoryRow) -> [(&'static str, &str); 4] {
    [
        ("surface_1", &r.surface_1),
        ("surface_2", &r.surface_2),
        ("surface_3", &r.surface_3),
        ("surface_4", &r.surface_4),
    ]
}

/// The trajectory's `mode` labels: dual-differential drive, or why it is lost.
const MODES: [&str; 4] = ["dual_diff", "hand_off_paper", "foot_on_paper", "hand_slip"];

/// The page's code of a surface label (`Surface::label`), `None` for a label the plants do not write.
fn surface_code(label: &str) -> Option<u8> {
    use crate::plant::Surface;
    [Surface::Paper, Surface::Desk, Surface::Edge]
        .iter()
        .position(|s| s.label() == label)
        .map(|k| k as u8)
}

fn mark_kind(event: &str) -> &'static str {
    for (prefix, kind) in [
        ("switch_", "switch"),
        ("repetition_", "repetition"),
        ("escaped_", "escaped"),
        ("stuck_", "stuck"),
        ("left_region", "left_region"),
        ("completed", "completed"),
    ] {
        if event.starts_with(prefix) {
            return kind;
        }
    }
    "other"
}

fn trace_data(trace: &Trace, region: &Region) -> TraceData {
    let rows = &trace.rows;
    let col = |f: fn(&TrajectoryRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let segments: Vec<_> = rows
        .iter()
        .map(|r| region.segment(&Pose2::new(r.x_r, r.y_r, r.theta_r)))
        .collect();
    let mut marks = Vec::new();
    for r in rows {
        for e in r.event.split(';').filter(|e| !e.is_empty()) {
            marks.push(Mark {
                t: r.t,
                kind: mark_kind(e),
                text: e.replace('_', " "),
            });
        }
    }
    // The first loss of dual-differential drive, once, at the time the plant recorded it.
    if let Some(r) = rows.iter().find(|r| r.loss_time.is_some()) {
        marks.push(Mark {
            t: r.loss_time.unwrap_or(r.t),
            kind: "loss",
            text: format!(
                "drive lost: wheel {}, {}",
                r.loss_wheel.map_or("?".to_string(), |w| w.to_string()),
                r.loss_reason.replace('_', " ")
            ),
        });
    }
    marks.sort_by(|a, b| a.t.total_cmp(&b.t));
    TraceData {
        label: trace.label.clone(),
        t: col(|r| r.t),
        s: col(|r| r.s),
        x_robot: col(|r| r.x_robot),
        y_robot: col(|r| r.y_robot),
        theta_robot: col(|r| r.theta_robot),
        x_p: col(|r| r.x_p),
        y_p: col(|r| r.y_p),
        theta_p: col(|r| r.theta_p),
        x_p_target: col(|r| r.x_p_target),
        y_p_target: col(|r| r.y_p_target),
        theta_p_target: col(|r| r.theta_p_target),
        slip: [
            col(|r| r.slip_1),
            col(|r| r.slip_2),
            col(|r| r.slip_3),
            col(|r| r.slip_4),
        ],
        surface: std::array::from_fn(|k| {
            rows.iter()
                .map(|r| surface_code(surfaces(r)[k].1).unwrap_or(3))
                .collect()
        }),
        l_max: segments.iter().map(|s| s.map(|s| s.t_max_end)).collect(),
        l_min: segments.iter().map(|s| s.map(|s| s.t_min_end)).collect(),
        path_error: col(|r| r.position_deviation),
        angle_error: col(|r| r.angle_deviation),
        phase: rows.iter().map(|r| r.phase.clone()).collect(),
        mode: rows.iter().map(|r| r.mode.clone()).collect(),
        marks,
    }
}

pub(crate) fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The page for `traces` on a robot and sheet described by `region` (its LL′ is drawn from it).
pub(crate) fn page(title: &str, traces: &[Trace], region: &Region) -> anyhow::Result<Vec<u8>> {
    if traces.is_empty() {
        bail!("no trajectory to show");
    }
    let g = &region.geometry;
    let data = PageData {
        title: title.to_string(),
        sheet: [region.sheet.width, region.sheet.height],
        robot: RobotData {
            a: g.a,
            b: g.b,
            patch_half_length: g.patch_half_length,
            patch_half_width: g.patch_half_width,
        },
        traces: traces.iter().map(|t| trace_data(t, region)).collect(),
    };
    // `</` cannot end the script element early once written `<\/` (the same string in JSON).
    let json = serde_json::to_string(&data)?.replace("</", "<\\/");
    let html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{title}</title>\n\
         <style>\n{STYLE}</style>\n</head>\n<body>\n\
         <header><h1>{title}</h1><div id=\"legend\"></div></header>\n\
         <main>\n\
         <section class=\"panel\"><h2>Desk</h2><svg id=\"scene\" xmlns=\"http://www.w3.org/2000/svg\"></svg></section>\n\
         <section class=\"panel\"><h2>Close-up on the robot</h2><svg id=\"closeup\" xmlns=\"http://www.w3.org/2000/svg\"></svg></section>\n\
         <section class=\"panel side\"><h2>At the slider's time</h2><table id=\"readout\"></table></section>\n\
         </main>\n\
         <div id=\"controls\"><button id=\"play\" type=\"button\">Play</button>\n\
         <label>speed <select id=\"speed\"></select></label>\n\
         <div id=\"timeline\"><input id=\"time\" type=\"range\" min=\"0\" max=\"1\" step=\"any\" value=\"0\">\
         <div id=\"marks\"></div></div>\n<span id=\"clock\"></span></div>\n\
         <section class=\"chart\"><h2>Slip speed per wheel (m/s, log scale)</h2><svg id=\"chart-slip\" xmlns=\"http://www.w3.org/2000/svg\"></svg></section>\n\
         <section class=\"chart\"><h2>Path error |x<sub>P</sub> − x<sub>P</sub>(s)| (mm)</h2><svg id=\"chart-error\" xmlns=\"http://www.w3.org/2000/svg\"></svg></section>\n\
         <script id=\"data\" type=\"application/json\">{json}</script>\n\
         <script>\n{SCRIPT}</script>\n</body>\n</html>\n",
        title = escape_html(title),
    );
    Ok(html.into_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{RobotGeometry, Sheet};

    fn row(t: f64) -> TrajectoryRow {
        TrajectoryRow {
            t,
            s: t / 10.0,
            beta: 1.0,
            alpha: 0.0,
            x_p: 0.0,
            y_p: 0.0,
            theta_p: 0.0,
            x_r: -0.108,
            y_r: 0.0,
            theta_r: 0.0,
            omega_1: 0.0,
            omega_2: 0.0,
            omega_3: 0.0,
            omega_4: 0.0,
            mode: "dual_diff".into(),
            phase: "tracking".into(),
            event: String::new(),
            segment_length: 0.0,
            min_clearance: 0.0,
            x_p_target: 0.0,
            y_p_target: 0.0,
            theta_p_target: 0.0,
            x_robot: -0.108,
            y_robot: 0.0,
            theta_robot: 0.0,
            frame_time: t,
            x_p_meas: 0.0,
            y_p_meas: 0.0,
            theta_p_meas: 0.0,
            x_robot_meas: 0.0,
            y_robot_meas: 0.0,
            theta_robot_meas: 0.0,
            x_r_meas: 0.0,
            y_r_meas: 0.0,
            theta_r_meas: 0.0,
            slip_1: 0.0,
            slip_2: 0.0,
            slip_3: 0.0,
            slip_4: 0.0,
            surface_1: "paper".into(),
            surface_2: "edge".into(),
            surface_3: "desk".into(),
            surface_4: "desk".into(),
            normal_1: 0.0,
            normal_2: 0.0,
            normal_3: 0.0,
            normal_4: 0.0,
            traction_1: 0.0,
            traction_2: 0.0,
            traction_3: 0.0,
            traction_4: 0.0,
            spin_torque_1: 0.0,
            spin_torque_2: 0.0,
            spin_torque_3: 0.0,
            spin_torque_4: 0.0,
            utilisation_1: 0.0,
            utilisation_2: 0.0,
            utilisation_3: 0.0,
            utilisation_4: 0.0,
            position_deviation: 0.0,
            angle_deviation: 0.0,
            loss_time: None,
            loss_wheel: None,
            loss_reason: String::new(),
        }
    }

    fn region() -> Region {
        Region::new(RobotGeometry::default(), Sheet::default())
    }

    #[test]
    fn marks_come_from_events_and_the_first_loss() {
        let mut rows: Vec<TrajectoryRow> = (0..5).map(|k| row(k as f64)).collect();
        rows[1].event = "switch_R_lmax_lmax;repetition_1_lmax_lmax".into();
        for r in &mut rows[3..] {
            r.loss_time = Some(2.5);
            r.loss_wheel = Some(2);
            r.loss_reason = "hand_off_paper".into();
        }
        let d = trace_data(
            &Trace {
                label: "a".into(),
                rows,
            },
            &region(),
        );
        let kinds: Vec<(f64, &str)> = d.marks.iter().map(|m| (m.t, m.kind)).collect();
        assert_eq!(
            kinds,
            vec![(1.0, "switch"), (1.0, "repetition"), (2.5, "loss")]
        );
        assert!(d.marks[2].text.contains("wheel 2") && d.marks[2].text.contains("hand off paper"));
        assert_eq!(d.surface[1][0], 2);
    }

    #[test]
    fn the_page_is_self_contained_and_its_data_cannot_close_the_script() {
        let mut rows = vec![row(0.0), row(0.1)];
        rows[1].event = "</script><b>".into();
        let html = String::from_utf8(
            page(
                "x<y",
                &[Trace {
                    label: "</script>".into(),
                    rows,
                }],
                &region(),
            )
            .unwrap(),
        )
        .unwrap();
        assert_eq!(
            html.matches("</script>").count(),
            2,
            "only the two script ends"
        );
        assert!(html.contains("<title>x&lt;y</title>"));
        for remote in ["http://", "https://", "src=\"", "href=\""] {
            let n = html.matches(remote).count();
            let svg_ns = html.matches("xmlns=\"http://www.w3.org/2000/svg\"").count();
            if remote == "http://" {
                assert_eq!(
                    n,
                    svg_ns + SCRIPT.matches("http://www.w3.org/2000/svg").count()
                );
            } else {
                assert_eq!(n, 0, "{remote} in the page");
            }
        }
    }

    #[test]
    fn a_bad_trajectory_names_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        let rows = vec![row(0.0), row(0.1), row(0.05)];
        crate::files::write_atomically(&p, &crate::files::csv_bytes(&rows).unwrap()).unwrap();
        let e = format!("{:#}", read_trajectory(&p).unwrap_err());
        assert!(e.contains("t.csv") && e.contains("line 4"), "{e}");
        let text = std::fs::read_to_string(&p)
            .unwrap()
            .replacen("0.1,", "zero,", 1);
        std::fs::write(&p, text).unwrap();
        let e = format!("{:#}", read_trajectory(&p).unwrap_err());
        assert!(e.contains("t.csv") && e.contains("line 3"), "{e}");
        std::fs::write(&p, "t,s\n").unwrap();
        let e = format!("{:#}", read_trajectory(&p).unwrap_err());
        assert!(e.contains("no trajectory rows"), "{e}");
    }
}
