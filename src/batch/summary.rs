//! `summary.csv`: the statistics of a trial table, fed one row at a time (so a table streamed from
//! disk is never held twice).
//!
//! `ok` (the trial ran) is a rate over all trials; every input and metric is summarised over the
//! trials that ran: a flag as a rate, a number by its statistics. A label has no statistics; while
//! no trial carries one it gets a row with n = 0 (so that a summary lists the same rows whether or
//! not, say, any trial lost its drive mode), and none once a trial does.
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
    labelled: Vec<bool>,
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
            labelled: vec![false; m],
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
                Value::Label(s) => self.labelled[k] |= !s.is_empty(),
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
                MetricKind::Label if !self.labelled[k] => out.push(stats::numeric(&m.name, &[])),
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
