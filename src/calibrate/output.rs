//! What a calibration writes: `best.toml` (the base scenario with the calibrated values, a base
//! for the paper's experiments), `table.md` (each of the paper's figures against the harness's
//! predictive interval under the calibrated robot, and the held-out predictions) and
//! `profile.svg` (the log-likelihood along each parameter around the best point).
//!
//! Writers produce text; `super::run` puts it on disk.

use plotters::prelude::*;

use super::evaluate::Evaluation;
use super::likelihood::{predictive_interval, FigureData};
use super::search::{Fit, Outcome};
use super::spec::{Calibration, Figure, Statistic};
use crate::plot::{chart, mesh, palette, svg_canvas, PlotError, FONT, SERIES_WIDTH};

/// `best.toml`: the base scenario's text with the values of row `best` written in, its name
/// `calibrated_robot`, and a header saying where the values come from.
pub fn best_toml(cal: &Calibration, best: &Evaluation, fit: &Fit) -> Result<String, String> {
    let text = cal
        .base_scenario(&best.x)
        .map_err(|e| format!("the best point's base scenario: {e}"))?;
    let mut head = format!(
        "# The calibrated robot: '{}' with the values `mobipulator calibrate {}` found most likely\n\
         # to give the paper's §6 figures (fit on every experiment: log-likelihood {:.2}, row {} of\n\
         # samples.csv). Each value lies in the range the calibration file gives with its source.\n",
        cal.base.file_name().map_or(String::new(), |f| f.to_string_lossy().to_string()),
        cal.file.display(),
        fit.log_likelihood,
        best.index
    );
    for (p, v) in cal.parameters.iter().zip(&best.x) {
        head.push_str(&format!(
            "#   {} = {} ({:?} of {}; range {}–{})\n",
            p.name,
            fmt_num(*v),
            p.set,
            p.keys.join(", "),
            fmt_num(p.low),
            fmt_num(p.high)
        ));
    }
    let mut out = head;
    let mut named = false;
    for line in text.split_inclusive('\n') {
        if !named && line.trim_start().starts_with("name") && line.contains('=') {
            out.push_str("name = \"calibrated_robot\"\n");
            named = true;
        } else {
            out.push_str(line);
        }
    }
    if !named {
        out = format!("name = \"calibrated_robot\"\n{out}");
    }
    Ok(out)
}

fn fmt_num(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e4) {
        format!("{v:.4e}")
    } else {
        format!("{v:.4}")
    }
}

fn in_unit(f: &Figure, v: f64) -> String {
    match f.unit.as_str() {
        "m" => format!("{:.1} cm", 100.0 * v),
        "deg" => format!("{v:.1}°"),
        "s" => format!("{v:.0} s"),
        _ => format!("{v:.1}"),
    }
}

/// The paper's figure as `table.md` writes it (`10/15`, `max 16.0 cm (2 runs)`, …).
pub fn paper_text(f: &Figure) -> String {
    match f.statistic {
        Statistic::Rate => format!("{:.0}/{}", f.value * f.runs as f64, f.runs),
        Statistic::Max => format!("max {} ({} runs)", in_unit(f, f.value), f.runs),
        Statistic::Typical => format!("≈ {} ({} runs)", in_unit(f, f.value), f.runs),
    }
}

/// The harness's predictive interval of figure `k` at one row as `table.md` writes it: its text,
/// whether the paper's value lies inside (`yes`, `**no**`), the log-probability and the number of
/// values.
pub fn interval(cal: &Calibration, k: usize, row: &Evaluation) -> (String, String, String, usize) {
    let f = &cal.figures[k];
    let Some(r) = row.figures[k].as_ref() else {
        return ("not run".into(), "–".into(), "–".into(), 0);
    };
    let data = FigureData {
        statistic: f.statistic,
        runs: f.runs,
        observed: f.value,
        band: f.band,
        values: &r.values,
    };
    let n = r.values.len();
    match predictive_interval(&data, cal.interval) {
        None => (
            "not measured".into(),
            "no".into(),
            format!("{:.2}", r.log_p),
            n,
        ),
        Some((lo, hi)) => {
            let inside = f.value >= lo - 1e-12 && f.value <= hi + 1e-12;
            let text = match f.statistic {
                Statistic::Rate => {
                    let k = r.values.iter().filter(|v| **v > 0.5).count();
                    format!(
                        "{:.0}/{} – {:.0}/{} (harness {k}/{n})",
                        lo * f.runs as f64,
                        f.runs,
                        hi * f.runs as f64,
                        f.runs
                    )
                }
                _ => format!("{} – {}", in_unit(f, lo), in_unit(f, hi)),
            };
            (
                text,
                if inside { "yes" } else { "**no**" }.into(),
                format!("{:.2}", r.log_p),
                n,
            )
        }
    }
}

/// A figure's name in the tables, with the column that counts as the paper's success where it is
/// not the trials' own `success`.
pub fn figure_name(cal: &Calibration, f: &crate::calibrate::Figure) -> String {
    let success = &cal.experiments[f.experiment].success;
    let what = if f.named_column {
        format!("{} (`{}`)", f.metric, f.column)
    } else {
        f.metric.clone()
    };
    let name = if f.metric == "success" && f.column != "success" {
        format!("success (`{}`)", f.column)
    } else if f.successful_only && success != "success" {
        format!("{what} (of `{success}` trials)")
    } else {
        what
    };
    if f.fitted {
        name
    } else {
        format!("{name}, shown, not fitted")
    }
}

/// `table.md`.
pub fn table(cal: &Calibration, rows: &[Evaluation], outcome: &Outcome) -> String {
    let pct = (cal.interval * 100.0).round();
    let mut s = format!(
        "# Calibration against the paper's §6\n\n\
         From `mobipulator calibrate {}{}` (seed {}): {} evaluated points in `samples.csv`; \
         trials per experiment: {}.\n\n",
        cal.file.display(),
        if cal.quick { " --quick" } else { "" },
        cal.seed,
        rows.len(),
        cal.experiments
            .iter()
            .map(|e| format!("{} {}", e.name, e.trials))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let Some(all) = outcome.fits.iter().find(|f| f.name == "all") else {
        return s;
    };
    let best = &rows[all.best];
    s.push_str("## Calibrated values (fit on every experiment)\n\n");
    s.push_str(
        "| parameter | sets | range | calibrated | source of the range |\n|---|---|---|---|---|\n",
    );
    for (p, v) in cal.parameters.iter().zip(&best.x) {
        s.push_str(&format!(
            "| {} | {:?} of `{}` | {} – {} | {} | {} |\n",
            p.name,
            p.set,
            p.keys.join("`, `"),
            fmt_num(p.low),
            fmt_num(p.high),
            fmt_num(*v),
            p.source
        ));
    }
    s.push_str(&format!(
        "\n## The paper's figures under the calibrated robot\n\n\
         The harness's {pct:.0} % predictive interval of the paper's statistic (over the paper's \
         number of runs), from the trials at the best point (row {}).\n\n\
         | experiment | figure | paper | harness {pct:.0} % interval | inside | log P | trials |\n\
         |---|---|---|---|---|---|---|\n",
        best.index
    ));
    let mut outside = 0;
    for (k, f) in cal.figures.iter().enumerate() {
        let (text, inside, lp, n) = interval(cal, k, best);
        if inside != "yes" && f.fitted {
            outside += 1;
        }
        s.push_str(&format!(
            "| {} | {} | {} | {text} | {inside} | {lp} | {n} |\n",
            cal.experiments[f.experiment].name,
            figure_name(cal, f),
            paper_text(f)
        ));
    }
    let fitted = cal.figures.iter().filter(|f| f.fitted).count();
    s.push_str(&format!(
        "\n{} of {fitted} fitted figures inside their interval.\n",
        fitted - outside,
    ));
    if !outcome.predictions.is_empty() {
        s.push_str(&format!(
            "\n## Held out\n\nEach group of experiments fitted alone; its best point predicts the \
             other groups' figures, which the fit never saw.\n\n\
             | fitted on | experiment | figure | paper | predicted {pct:.0} % interval | inside | log P |\n\
             |---|---|---|---|---|---|---|\n"
        ));
        for p in &outcome.predictions {
            let row = &rows[p.row];
            for (k, f) in cal.figures.iter().enumerate() {
                if !p.experiments[f.experiment] {
                    continue;
                }
                let (text, inside, lp, _) = interval(cal, k, row);
                s.push_str(&format!(
                    "| {} | {} | {} | {} | {text} | {inside} | {lp} |\n",
                    p.fitted_on,
                    cal.experiments[f.experiment].name,
                    figure_name(cal, f),
                    paper_text(f)
                ));
            }
        }
    }
    s.push_str(
        "\n## Fits\n\n| fit | best row | log-likelihood on its figures | points seen | values |\n\
         |---|---|---|---|---|\n",
    );
    for f in &outcome.fits {
        let r = &rows[f.best];
        s.push_str(&format!(
            "| {} | {} | {:.2} | {} | {} |\n",
            f.name,
            f.best,
            f.log_likelihood,
            f.evaluations,
            cal.parameters
                .iter()
                .zip(&r.x)
                .map(|(p, v)| format!("{} {}", p.name, fmt_num(*v)))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    s
}

/// `profile.svg`: one panel per parameter, the log-likelihood on every figure at the profile's
/// points and the best point (marked), against the parameter's value over its range.
pub fn profile_figure(
    cal: &Calibration,
    rows: &[Evaluation],
    outcome: &Outcome,
) -> Result<String, PlotError> {
    const FIG: &str = "likelihood profile";
    let all = outcome
        .fits
        .iter()
        .find(|f| f.name == "all")
        .ok_or_else(|| PlotError::NoData {
            figure: FIG,
            why: "no fit on every experiment".into(),
        })?;
    let every = cal.fitted_figures(&vec![true; cal.experiments.len()]);
    let best = &rows[all.best];
    let d = cal.parameters.len();
    let cols = d.min(3);
    let nrows = d.div_ceil(cols);
    svg_canvas(FIG, (420 * cols as u32, 320 * nrows as u32), |root| {
        let panels = root.split_evenly((nrows, cols));
        for (j, p) in cal.parameters.iter().enumerate() {
            let mut pts: Vec<(f64, f64)> = outcome.profile[j]
                .iter()
                .map(|&i| (rows[i].x[j], rows[i].log_likelihood(&every)))
                .collect();
            let b = (best.x[j], best.log_likelihood(&every));
            pts.push(b);
            pts.sort_by(|a, c| a.0.total_cmp(&c.0));
            pts.dedup_by(|a, c| a.0 == c.0);
            let (ylo, yhi) = pts
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), q| {
                    (l.min(q.1), h.max(q.1))
                });
            let pad = ((yhi - ylo) * 0.1).max(0.5);
            let mut c = chart(
                &panels[j],
                &p.name,
                p.low..p.high,
                ylo - pad..yhi + pad,
                false,
            )?;
            mesh(&mut c, &format!("{:?}", p.set), "log-likelihood")?;
            let color = palette::series(0);
            c.draw_series(std::iter::once(PathElement::new(
                pts.clone(),
                color.stroke_width(SERIES_WIDTH),
            )))
            .map_err(|e| e.to_string())?;
            c.draw_series(pts.iter().map(|q| Circle::new(*q, 3, color.filled())))
                .map_err(|e| e.to_string())?;
            c.draw_series(std::iter::once(Circle::new(
                b,
                6,
                palette::AT_SWITCH.filled(),
            )))
            .map_err(|e| e.to_string())?;
            c.draw_series(std::iter::once(Text::new(
                format!("best {}", fmt_num(b.0)),
                b,
                (FONT, 12).into_font(),
            )))
            .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}
