//! `summary.csv`: the statistics of a trial table, fed one row at a time (so a table streamed from
//! disk is never held twice).
//!
//! `ok` (the trial ran) is a rate over all trials; every input and metric is summarised over the
//! trials that ran: a flag as a rate, a number by its statistics. A label (`failure_class`,
//! `mode_lost_reason`) has no statistics and no row, so that every summary of one table's columns
//! lists the same rows whatever its trials did (its counts are in `trials.csv`).
//!
//! Not here: the statistics themselves (`crate::stats`).

use super::table::{Columns, MetricKind, TrialRow, Value};
use crate::stats::{self, SummaryRow};

/// Accumulates a table's columns, then computes its summary rows.
#[derive(Debug, Clone)]
pub(crate) struct SummaryBuilder {
    columns: Columns,
    ok: Vec<bool>,
    inputs: Vec<Vec<f64>>,
    flags: Vec<Vec<bool>>,
    numbers: Vec<Vec<f64>>,
}

impl SummaryBuilder {
    /// An empty summary of a table with `columns`.
    pub(crate) fn new(columns: &Columns) -> Self {
        let m = columns.metrics.len();
        Self {
            columns: columns.clone(),
            ok: Vec::new(),
            inputs: vec![Vec::new(); columns.inputs.len()],
            flags: vec![Vec::new(); m],
            numbers: vec![Vec::new(); m],
        }
    }

    /// Adds one trial.
    pub(crate) fn push(&mut self, row: &TrialRow) {
        self.ok.push(row.ok());
        if !row.ok() {
            return;
        }
        for (col, v) in self.inputs.iter_mut().zip(&row.inputs) {
            col.push(*v);
        }
        for (k, v) in row.metrics.iter().enumerate() {
            match v {
                Value::Flag(b) => self.flags[k].push(*b),
                Value::Number(x) => self.numbers[k].push(*x),
                Value::Label(_) => {}
            }
        }
    }

    /// The summary rows of scenario `scenario`, in column order.
    pub(crate) fn finish(self, scenario: &str) -> Vec<SummaryRow> {
        let mut out = vec![stats::rate("ok", &self.ok)];
        for (key, v) in self.columns.inputs.iter().zip(&self.inputs) {
            out.push(stats::numeric(key, v));
        }
        for (k, m) in self.columns.metrics.iter().enumerate() {
            match m.kind {
                MetricKind::Flag => out.push(stats::rate(&m.name, &self.flags[k])),
                MetricKind::Number => out.push(stats::numeric(&m.name, &self.numbers[k])),
                MetricKind::Label => {}
            }
        }
        for r in &mut out {
            r.scenario = scenario.to_string();
        }
        out
    }
}

/// The summary of a whole table.
pub fn summarise<'a>(
    columns: &Columns,
    rows: impl IntoIterator<Item = &'a TrialRow>,
    scenario: &str,
) -> Vec<SummaryRow> {
    let mut b = SummaryBuilder::new(columns);
    for r in rows {
        b.push(r);
    }
    b.finish(scenario)
}

#[cfg(test)]
mod tests {
    use super::super::table::MetricSpec;
    use super::*;

    fn summary_metrics(reasons: &[&str]) -> Vec<String> {
        let columns = Columns::new(
            vec!["start.x_r".into()],
            vec![
                MetricSpec::new("success", MetricKind::Flag),
                MetricSpec::new("err_m", MetricKind::Number),
                MetricSpec::new("reason", MetricKind::Label),
            ],
        );
        let mut b = SummaryBuilder::new(&columns);
        for (k, r) in reasons.iter().enumerate() {
            b.push(&TrialRow {
                scenario: "s".into(),
                trial: k,
                seed: k as u64,
                failure: None,
                inputs: vec![0.01 * k as f64],
                metrics: vec![
                    Value::Flag(r.is_empty()),
                    Value::Number(0.001 * k as f64),
                    Value::Label(r.to_string()),
                ],
            });
        }
        b.finish("s").into_iter().map(|r| r.metric).collect()
    }

    #[test]
    fn a_summary_lists_the_same_rows_whatever_its_trials_labels() {
        let none = summary_metrics(&["", "", ""]);
        let some = summary_metrics(&["", "slip", ""]);
        let all = summary_metrics(&["slip", "slip", "stuck"]);
        assert_eq!(none, ["ok", "start.x_r", "success", "err_m"]);
        assert_eq!(some, none);
        assert_eq!(all, none);
    }
}
