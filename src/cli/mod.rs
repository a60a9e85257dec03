//! The command line: one file per subcommand, each parsing its arguments, calling one library
//! function and printing what it did. `main.rs` only parses and prints errors.
//!
//! Standard output is written through `say`: a reader that went away (`| head`) stops the output
//! but not the work, so a command writes the same files whether or not anyone reads it; any other
//! error writing it (a full device) is an error of the command (exit 2).

mod batch;
mod calibrate;
mod check;
mod compare;
mod paper;
mod plot;
pub(crate) mod search_start;
mod simulate;
mod view;

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use clap::{Parser, Subcommand};

use crate::scenario::Scenario;

/// The parsed command line of `mobipulator`.
#[derive(Debug, Parser)]
#[command(
    name = "mobipulator",
    version,
    about = "The Mobipulator's bilateral time-scaling controller, put through physics"
)]
pub struct Cli {
    #[command(subcommand)]
    pub(crate) command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// The paper's §6 experiments as batches, and a table beside the paper's figures (the default).
    Paper(paper::Args),
    /// Run one trial and write its trajectory CSV (one row per camera frame); exit 0 only for a success.
    Simulate(simulate::Args),
    /// Search start poses at every sheet edge for which a path meets no switching point.
    SearchStart(search_start::Args),
    /// Run a scenario as a Monte Carlo batch: trials.csv, summary.csv.
    Batch(batch::Args),
    /// Join shard folders of one batch into the files a single run writes.
    Merge(batch::MergeArgs),
    /// Compare two batches (trials.csv or summary.csv): 0 within tolerance, 1 regression, 2 error.
    Compare(compare::Args),
    /// The CI slip-robustness gate: a friction sweep against a committed baseline.
    Check(check::Args),
    /// Fit the plant's unknown parameters to the paper's §6 figures (likelihood, hold-out).
    Calibrate(calibrate::Args),
    /// Draw the paper's Figs. 3–6 and the batch statistics as SVG files.
    Plot(plot::Args),
    /// Write one self-contained HTML page that plays trajectory CSVs back (several overlay).
    View(view::Args),
}

/// Runs the subcommand (`paper` when none is given) and returns its exit code (0 success, 1 a
/// regression or a failed run); an error is for `main.rs` to print and exit 2.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Some(Command::Simulate(a)) => simulate::run(a),
        Some(Command::SearchStart(a)) => search_start::run(a),
        Some(Command::Batch(a)) => batch::run(a),
        Some(Command::Merge(a)) => batch::merge(a),
        Some(Command::Compare(a)) => compare::run(a),
        Some(Command::Check(a)) => check::run(a),
        Some(Command::Paper(a)) => paper::run(a),
        Some(Command::Calibrate(a)) => calibrate::run_cmd(a),
        Some(Command::Plot(a)) => plot::run(a),
        Some(Command::View(a)) => view::run(a),
        None => paper::run(paper::Args::default_job()),
    }
}

static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);

/// Whether a write to standard output found its reader gone.
pub fn stdout_closed() -> bool {
    STDOUT_CLOSED.load(Ordering::Relaxed)
}

/// Writes to standard output and flushes. A closed pipe silences the rest of the output (the
/// command goes on); any other failure is an error.
pub(crate) fn say(args: std::fmt::Arguments<'_>) -> anyhow::Result<()> {
    if stdout_closed() {
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    match out.write_fmt(args).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            STDOUT_CLOSED.store(true, Ordering::Relaxed);
            Ok(())
        }
        Err(e) => Err(anyhow::Error::new(e).context("writing to standard output")),
    }
}

/// `--jobs`, or the number of cores.
pub(crate) fn jobs_or_cores(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// The most worker threads `--jobs` takes. Each worker runs one trial at a time, so more workers
/// than cores only add threads to start and switch between: on two cores a two-trial gate batch
/// took 0.5 s with 2 workers, 0.9 s with 256 and 14.4 s with 2000 (wall).
pub(crate) const MAX_JOBS: usize = 256;

/// `--jobs J`: a whole number from 1 to [`MAX_JOBS`] (leave the flag out for the number of cores).
pub(crate) fn parse_jobs(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number of worker threads"))?;
    if n == 0 {
        return Err(
            "0 worker threads cannot run anything; leave --jobs out for the number \
                    of cores"
                .into(),
        );
    }
    if n > MAX_JOBS {
        return Err(format!(
            "{n} worker threads: at most {MAX_JOBS} (each runs one trial at a time; more than the \
             cores only costs)"
        ));
    }
    Ok(n)
}

/// Refuses an output folder (`flag`) that is a file (or anything but a folder): said before any
/// work, rather than as the error of the first file written into it.
pub(crate) fn refuse_file_as_folder(flag: &str, dir: &std::path::Path) -> anyhow::Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => anyhow::bail!(
            "{flag} '{}' is a file, not a folder: give a folder (it is created when missing)",
            dir.display()
        ),
        _ => Ok(()),
    }
}

/// A flag's number as a message quotes it: as written for everyday magnitudes, in powers of ten
/// for tiny and huge ones (1e-300 would otherwise print 300 digits).
pub(crate) fn quoted(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e9).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A number that must be finite (a flag's NaN or infinity is refused, naming it).
pub(crate) fn parse_finite(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number"))?;
    if !v.is_finite() {
        return Err(format!("'{s}' is not a finite number"));
    }
    Ok(v)
}

/// Loads a scenario, or the built-in default when no path is given.
pub(crate) fn load_scenario(path: Option<&PathBuf>) -> anyhow::Result<Scenario> {
    match path {
        Some(p) => Scenario::load(p).with_context(|| format!("loading scenario '{}'", p.display())),
        None => Ok(Scenario::builtin_default()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn verify_cli() {
        Cli::command().debug_assert();
    }
}
