//! Batch statistics: the distribution of path error per experiment (empirical CDF), success rates
//! with their Wilson 95 % intervals, and path error against friction over the CI gate's sweep.

use std::path::Path as FsPath;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{chart, counted, legend, mesh, palette, svg_canvas, PlotError, FONT, SERIES_WIDTH};
use crate::batch::{MetricKind, TrialTable};
use crate::stats::{quantile, wilson};

/// A metric's name for an axis: what it measures, in cm when it is a length in metres.
pub(crate) fn metric_axis(metric: &str) -> String {
    let what = match metric {
        "max_position_deviation_m" => "max. deviation of the sheet from x_P(s)",
        "max_path_distance_m" => "max. distance of the sheet from the drawn path",
        "start_goal_position_error_m" => "start–goal position error",
        m => m.strip_suffix("_m").unwrap_or(m),
    };
    if metric.ends_with("_m") {
        format!("{what} (cm)")
    } else {
        what.to_string()
    }
}

/// What the statistics figures need of one batch.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// The label of the batch in the figures.
    pub name: String,
    /// Trials in the batch.
    pub trials: usize,
    /// How many of them succeeded (the success metric is true).
    pub successes: usize,
    /// Path error of each trial that ran (m), in trial order.
    pub path_errors_m: Vec<f64>,
}

impl Experiment {
    /// Reads an experiment from a batch's rows; `file` names the `trials.csv` in errors.
    pub fn from_table(
        name: &str,
        table: &TrialTable,
        file: &FsPath,
        success_metric: &str,
        path_error_metric: &str,
    ) -> Result<Self, PlotError> {
        let col = |c: &str, kind: MetricKind| {
            table
                .columns
                .metric(c)
                .filter(|k| table.columns.metrics[*k].kind == kind)
                .ok_or_else(|| PlotError::BadTable {
                    file: file.display().to_string(),
                    message: format!(
                        "no {kind:?} metric '{c}' (metrics: {})",
                        table
                            .columns
                            .metrics
                            .iter()
                            .map(|m| m.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                })
        };
        let (sc, pe) = (
            col(success_metric, MetricKind::Flag)?,
            col(path_error_metric, MetricKind::Number)?,
        );
        let mut path_errors_m = Vec::new();
        let mut successes = 0;
        for r in table.rows.iter().filter(|r| r.ok()) {
            if r.metric(sc).and_then(|v| v.flag()) == Some(true) {
                successes += 1;
            }
            if let Some(v) = r
                .metric(pe)
                .and_then(|v| v.number())
                .filter(|v| v.is_finite())
            {
                path_errors_m.push(v);
            }
        }
        Ok(Self {
            name: name.to_string(),
            trials: table.rows.len(),
            successes,
            path_errors_m,
        })
    }
}

/// The empirical CDF of path error, one step line per experiment.
pub fn path_error_cdf_figure(
    experiments: &[Experiment],
    metric: &str,
) -> Result<String, PlotError> {
    const FIG: &str = "path-error CDF";
    let max = experiments
        .iter()
        .flat_map(|e| e.path_errors_m.iter())
        .fold(0.0f64, |a, &b| a.max(b));
    if experiments.iter().all(|e| e.path_errors_m.is_empty()) {
        return Err(PlotError::NoData {
            figure: FIG,
            why: "no trial of any experiment ran".into(),
        });
    }
    let x_end = (100.0 * max * 1.1).max(0.1);
    svg_canvas(FIG, (860, 560), |root| {
        let mut c = chart(
            root,
            "Path error per experiment: empirical CDF over its trials",
            0.0..x_end,
            0.0..1.05,
            false,
        )?;
        mesh(
            &mut c,
            &metric_axis(metric),
            "fraction of trials with at most this error",
        )?;
        for (k, e) in experiments.iter().enumerate() {
            let color = palette::series(k);
            let mut v: Vec<f64> = e.path_errors_m.iter().map(|x| 100.0 * x).collect();
            v.sort_by(f64::total_cmp);
            if v.is_empty() {
                continue;
            }
            let n = v.len() as f64;
            let mut pts = vec![(0.0, 0.0)];
            for (i, x) in v.iter().enumerate() {
                pts.push((*x, i as f64 / n));
                pts.push((*x, (i + 1) as f64 / n));
            }
            pts.push((x_end, 1.0));
            c.draw_series(std::iter::once(PathElement::new(
                pts,
                color.stroke_width(SERIES_WIDTH),
            )))
            .map_err(|e| e.to_string())?
            .label(counted(&e.name, v.len()))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(SERIES_WIDTH))
            });
        }
        legend(&mut c, SeriesLabelPosition::LowerRight)
    })
}

/// Success rate of each experiment: the observed rate k/n with its Wilson 95 % interval.
pub fn success_rate_figure(experiments: &[Experiment], metric: &str) -> Result<String, PlotError> {
    const FIG: &str = "success rates";
    if experiments.is_empty() {
        return Err(PlotError::NoData {
            figure: FIG,
            why: "no experiment".into(),
        });
    }
    let n = experiments.len();
    let width = (220 * n as u32 + 120).max(560);
    svg_canvas(FIG, (width, 560), |root| {
        let mut c = chart(
            root,
            &format!(
                "Success rate per experiment ({}), Wilson 95 % intervals",
                match metric {
                    "success" => "path completed without losing dual-differential drive",
                    m => m,
                }
            ),
            0.0..n as f64,
            -0.16..1.08,
            false,
        )?;
        c.configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .x_label_formatter(&|_| String::new())
            .y_desc("success rate")
            .axis_desc_style((FONT, 15))
            .label_style((FONT, 12))
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()
            .map_err(|e| e.to_string())?;
        let centre = Pos::new(HPos::Center, VPos::Center);
        for (k, e) in experiments.iter().enumerate() {
            let color = palette::series(k);
            let x = k as f64 + 0.5;
            let rate = e.successes as f64 / e.trials.max(1) as f64;
            let (lo, hi) = wilson(e.successes, e.trials);
            c.draw_series(std::iter::once(PathElement::new(
                vec![(x, lo), (x, hi)],
                color.stroke_width(3),
            )))
            .map_err(|e| e.to_string())?;
            for end in [lo, hi] {
                c.draw_series(std::iter::once(PathElement::new(
                    vec![(x - 0.12, end), (x + 0.12, end)],
                    color.stroke_width(3),
                )))
                .map_err(|e| e.to_string())?;
            }
            c.draw_series(std::iter::once(Circle::new((x, rate), 7, color.filled())))
                .map_err(|e| e.to_string())?;
            c.draw_series([
                Text::new(
                    format!("{}/{}", e.successes, e.trials),
                    (x + 0.2, rate),
                    TextStyle::from((FONT, 15)).pos(Pos::new(HPos::Left, VPos::Center)),
                ),
                Text::new(
                    e.name.clone(),
                    (x, -0.08),
                    TextStyle::from((FONT, 13)).pos(centre),
                ),
            ])
            .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

/// One friction level of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepLevel {
    /// The gate level's name.
    pub name: String,
    /// The level's friction (the swept coefficient's value).
    pub friction: f64,
    /// The level's batch.
    pub experiment: Experiment,
}

/// One run of the sweep (e.g. the committed baseline, or a candidate).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSeries {
    /// The run's label in the legend.
    pub label: String,
    /// Its levels, in order of friction (their medians are joined in this order).
    pub levels: Vec<SweepLevel>,
}

/// Path error against friction: every trial as a small dot, each level's median joined by a line,
/// the success count written beside it, and the gate's limit on the median as a grey line.
pub fn sweep_figure(
    series: &[SweepSeries],
    friction_desc: &str,
    metric: &str,
    limit_m: Option<f64>,
) -> Result<String, PlotError> {
    const FIG: &str = "friction sweep";
    let frictions: Vec<f64> = series
        .iter()
        .flat_map(|s| s.levels.iter().map(|l| l.friction))
        .collect();
    if frictions.is_empty() {
        return Err(PlotError::NoData {
            figure: FIG,
            why: "no level".into(),
        });
    }
    let (f_lo, f_hi) = frictions
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &f| {
            (a.min(f), b.max(f))
        });
    let pad = 0.08 * (f_hi - f_lo).max(0.1);
    let e_max = series
        .iter()
        .flat_map(|s| {
            s.levels
                .iter()
                .flat_map(|l| l.experiment.path_errors_m.iter())
        })
        .copied()
        .chain(limit_m)
        .fold(0.0f64, f64::max);
    let y_end = (100.0 * e_max * 1.15).max(0.1);
    svg_canvas(FIG, (860, 560), |root| {
        let mut c = chart(
            root,
            "CI gate sweep: path error against friction",
            f_lo - pad..f_hi + pad,
            0.0..y_end,
            false,
        )?;
        mesh(&mut c, friction_desc, &metric_axis(metric))?;
        if let Some(limit) = limit_m {
            let g = RGBColor(120, 120, 120);
            c.draw_series(DashedLineSeries::new(
                [(f_lo - pad, 100.0 * limit), (f_hi + pad, 100.0 * limit)],
                8,
                5,
                g.stroke_width(1),
            ))
            .map_err(|e| e.to_string())?
            .label("gate's limit on the median")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], g.stroke_width(1)));
        }
        let n_series = series.len().max(1) as f64;
        for (k, s) in series.iter().enumerate() {
            let color = palette::series(k);
            // Series side by side around each level so their dots do not hide each other.
            let shift = (k as f64 - 0.5 * (n_series - 1.0)) * 0.25 * pad;
            let mut medians = Vec::new();
            for l in &s.levels {
                let x = l.friction + shift;
                c.draw_series(
                    l.experiment
                        .path_errors_m
                        .iter()
                        .map(|e| Circle::new((x, 100.0 * e), 3, color.mix(0.5).filled())),
                )
                .map_err(|e| e.to_string())?;
                let mut v = l.experiment.path_errors_m.clone();
                v.sort_by(f64::total_cmp);
                if !v.is_empty() {
                    let m = 100.0 * quantile(&v, 0.5);
                    medians.push((x, m));
                    c.draw_series(std::iter::once(
                        EmptyElement::at((x, m))
                            + Text::new(
                                format!("{}/{}", l.experiment.successes, l.experiment.trials),
                                (9, -20),
                                TextStyle::from((FONT, 13)).color(&color),
                            ),
                    ))
                    .map_err(|e| e.to_string())?;
                }
            }
            c.draw_series(std::iter::once(PathElement::new(
                medians.clone(),
                color.stroke_width(SERIES_WIDTH),
            )))
            .map_err(|e| e.to_string())?
            .label(format!("{}: median (dots: trials; k/n succeeded)", s.label))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(SERIES_WIDTH))
            });
            c.draw_series(medians.iter().map(|&p| Circle::new(p, 6, color.filled())))
                .map_err(|e| e.to_string())?;
        }
        legend(&mut c, SeriesLabelPosition::UpperRight)
    })
}
