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
    #[error("reading '{path}'{hint}: {message}")]
    Read {
        path: PathBuf,
        hint: &'static str,
        message: String,
    },
    #[error("'{path}': columns are {found:?}, expected {expected:?}")]
    Columns {
        path: PathBuf,
        found: Vec<String>,
        expected: [&'static str; 4],
    },
    #[error("'{path}' line {line}: {message}")]
    Row {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

/// One kept instant of a locus: the sheet's pose x_P in the desk frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocusRow {
    /// Time (s).
    pub t: f64,
    /// Sheet centre, desk frame (m).
    pub x_p: f64,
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

/// Keeps the first row, then one row whenever at least `every_s` passed since the last one kept, and
/// the last row offered (so the locus ends where the trial ended).
#[derive(Debug, Clone)]
pub struct Decimator {
    every_s: f64,
    kept: Vec<LocusRow>,
    pending: Option<LocusRow>,
}

impl Decimator {
    pub fn new(every_s: f64) -> Self {
        Self {
            every_s,
            kept: Vec::new(),
            pending: None,
        }
    }

    pub fn offer(&mut self, row: LocusRow) {
        match self.kept.last() {
            Some(last) if row.t - last.t < self.every_s => self.pending = Some(row),
            _ => {
                self.kept.push(row);
                self.pending = None;
            }
        }
    }

    pub fn finish(mut self) -> Vec<LocusRow> {
        self.kept.extend(self.pending);
        self.kept
    }
}

/// The file of trial `index` in a loci folder.
pub fn locus_file(dir: &Path, index: usize) -> PathBuf {
    dir.join(format!("trial_{index:04}.csv"))
}

/// Reads one locus file; the error names the file and the line.
pub fn read_locus(path: &Path) -> Result<Vec<LocusRow>, LocusError> {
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
