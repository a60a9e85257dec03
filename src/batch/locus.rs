//! A trial's paper-pose locus: the sheet's true pose, decimated in time, one CSV per trial
//! (`loci/trial_0000.csv`), for the figures of its batch (Fig. 6b, 6c).
//!
//! Not here: running the trial (`batch::trials::LociTrial`) or drawing it (`plot`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::sim::TrajectoryRow;

/// A locus file or folder that cannot be read.
#[derive(Debug, Error)]
pub enum LocusError {
    /// The file or folder could not be opened or listed.
    #[error("reading '{path}'{hint}: {message}")]
    Read {
        /// The locus file or the batch's `loci/` folder.
        path: PathBuf,
        /// What to do about it, when the folder is missing (else empty).
        hint: &'static str,
        /// The error opening or reading it.
        message: String,
    },
    /// The header is not `t,x_p,y_p,theta_p`.
    #[error("'{path}': columns are {found:?}, expected {expected:?}")]
    Columns {
        /// The locus file.
        path: PathBuf,
        /// The header found.
        found: Vec<String>,
        /// The header a locus file has.
        expected: [&'static str; 4],
    },
    /// A row that is not four numbers.
    #[error("'{path}' line {line}: {message}")]
    Row {
        /// The locus file.
        path: PathBuf,
        /// The 1-based line of the file.
        line: usize,
        /// The CSV error.
        message: String,
    },
}

/// One kept instant of a locus: the sheet's pose x_P in the desk frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocusRow {
    /// Time (s).
    pub t: f64,
    /// Sheet centre x, desk frame (m).
    pub x_p: f64,
    /// Sheet centre y, desk frame (m).
    pub y_p: f64,
    /// Sheet heading (rad).
    pub theta_p: f64,
}

impl From<&TrajectoryRow> for LocusRow {
    fn from(r: &TrajectoryRow) -> Self {
        Self {
            t: r.t,
            x_p: r.x_p,
            y_p: r.y_p,
            theta_p: r.theta_p,
        }
    }
}

/// Rows this close to an instant of the grid count as on it (s): far below any row cadence (1 ms
/// physics steps), far above the rounding of times summed from 0.1 s frames (1e-15 s).
const GRID_EPS_S: f64 = 1e-9;

/// Keeps the first row (at t0), then the first row at or after each instant t0 + k·`every_s` of a
/// fixed grid, and the last row offered (so the locus ends where the trial ended). Rows that come at
/// a cadence dividing the period (the 0.1 s camera frames, for 0.5 s) are kept exactly one period
/// apart; measuring from the last kept row instead would let rounding push every gap to the next
/// frame (0.6 s).
#[derive(Debug, Clone)]
pub(crate) struct Decimator {
    every_s: f64,
    /// Index k of the next grid instant to keep a row at.
    next: u64,
    t0: Option<f64>,
    kept: Vec<LocusRow>,
    pending: Option<LocusRow>,
}

impl Decimator {
    /// Keeps a row at most every `every_s` seconds of simulated time.
    pub(crate) fn new(every_s: f64) -> Self {
        Self {
            every_s,
            next: 1,
            t0: None,
            kept: Vec::new(),
            pending: None,
        }
    }

    /// Offers the next row of the run (rows come in time order).
    pub(crate) fn offer(&mut self, row: LocusRow) {
        let t0 = *self.t0.get_or_insert(row.t);
        let due = t0 + self.next as f64 * self.every_s;
        if self.kept.is_empty() || row.t >= due - GRID_EPS_S {
            if !self.kept.is_empty() {
                // Skip the grid instants this row passed (rows sparser than the period).
                let k = ((row.t - t0 + GRID_EPS_S) / self.every_s).floor() as u64;
                self.next = k.max(self.next) + 1;
            }
            self.kept.push(row);
            self.pending = None;
        } else {
            self.pending = Some(row);
        }
    }

    /// The kept rows, ending with the last one offered.
    pub(crate) fn finish(mut self) -> Vec<LocusRow> {
        self.kept.extend(self.pending);
        self.kept
    }
}

/// The file of trial `index` in a loci folder.
pub(crate) fn locus_file(dir: &Path, index: usize) -> PathBuf {
    dir.join(format!("trial_{index:04}.csv"))
}

/// Reads one locus file; the error names the file and the line.
pub(crate) fn read_locus(path: &Path) -> Result<Vec<LocusRow>, LocusError> {
    let read_error = |e: &dyn std::fmt::Display| LocusError::Read {
        path: path.to_path_buf(),
        hint: "",
        message: e.to_string(),
    };
    let mut rd = csv::Reader::from_path(path).map_err(|e| read_error(&e))?;
    let expected = ["t", "x_p", "y_p", "theta_p"];
    let found: Vec<String> = rd
        .headers()
        .map_err(|e| read_error(&e))?
        .iter()
        .map(String::from)
        .collect();
    if found != expected {
        return Err(LocusError::Columns {
            path: path.to_path_buf(),
            found,
            expected,
        });
    }
    let mut rows = Vec::new();
    for (k, r) in rd.deserialize().enumerate() {
        let r: LocusRow = r.map_err(|e| LocusError::Row {
            path: path.to_path_buf(),
            line: k + 2,
            message: e.to_string(),
        })?;
        rows.push(r);
    }
    Ok(rows)
}

/// Every `trial_NNNN.csv` of a loci folder, by trial index.
pub fn read_loci(dir: &Path) -> Result<Vec<(usize, Vec<LocusRow>)>, LocusError> {
    let read_error = |e: std::io::Error| LocusError::Read {
        path: dir.to_path_buf(),
        hint: " (run the batch with loci, e.g. `batch --loci`)",
        message: e.to_string(),
    };
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(read_error)? {
        let e = e.map_err(read_error)?;
        let name = e.file_name();
        let Some(index) = name
            .to_str()
            .and_then(|n| n.strip_prefix("trial_"))
            .and_then(|n| n.strip_suffix(".csv"))
            .and_then(|n| n.parse::<usize>().ok())
        else {
            continue;
        };
        out.push((index, read_locus(&e.path())?));
    }
    out.sort_by_key(|(i, _)| *i);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64) -> LocusRow {
        LocusRow {
            t,
            x_p: t,
            y_p: 0.0,
            theta_p: 0.0,
        }
    }

    #[test]
    fn loci_of_camera_rows_are_exactly_one_period_apart() {
        // Camera frames every 0.1 s as the loops make them: times summed step by step, so most are a
        // few 1e-17 s off their decimal value, on either side.
        let mut d = Decimator::new(0.5);
        let mut t = 0.0;
        for _ in 0..=173 {
            d.offer(row(t));
            t += 0.1;
        }
        let kept: Vec<f64> = d.finish().iter().map(|r| r.t).collect();
        let (last, grid) = kept.split_last().unwrap();
        assert_eq!(grid.len(), 35, "{kept:?}");
        for (k, t) in grid.iter().enumerate() {
            // Rounding of 173 summed steps: below 1e-13 s.
            assert!((t - 0.5 * k as f64).abs() < 1e-13, "row {k} at {t}");
        }
        assert!(
            (last - 17.3).abs() < 1e-12,
            "the last row offered ends the locus"
        );
    }

    #[test]
    fn rows_sparser_than_the_period_are_all_kept_and_the_grid_goes_on() {
        let mut d = Decimator::new(0.5);
        for t in [0.0, 0.2, 1.3, 1.4, 1.5, 1.8, 2.0] {
            d.offer(row(t));
        }
        let t: Vec<f64> = d.finish().iter().map(|r| r.t).collect();
        // 1.3 is the first row after 0.5 and 1.0; the next due instant is 1.5, then 2.0.
        assert_eq!(t, vec![0.0, 1.3, 1.5, 2.0]);
    }

    #[test]
    fn decimator_keeps_first_spaced_and_last() {
        let mut d = Decimator::new(0.5);
        for k in 0..=23 {
            d.offer(row(0.1 * k as f64));
        }
        let t: Vec<f64> = d.finish().iter().map(|r| r.t).collect();
        // 0.1·k is not exact in binary, so a row lands on a kept instant or one step later.
        assert_eq!(t.len(), 6, "{t:?}");
        assert_eq!(t[0], 0.0);
        assert!((t[t.len() - 1] - 2.3).abs() < 1e-12);
        assert!(t.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn a_locus_round_trips_and_bad_columns_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let rows = vec![row(0.0), row(0.5)];
        let p = locus_file(dir.path(), 3);
        crate::files::write_atomically(&p, &crate::files::csv_bytes(&rows).unwrap()).unwrap();
        assert_eq!(read_locus(&p).unwrap(), rows);
        let all = read_loci(dir.path()).unwrap();
        assert_eq!(all.len(), 1);
        assert_eq!(all[0].0, 3);
        std::fs::write(&p, "t,x,y\n0,0,0\n").unwrap();
        let e = format!("{:#}", read_locus(&p).unwrap_err());
        assert!(
            e.contains("trial_0003.csv") && e.contains("expected"),
            "{e}"
        );
    }
}
