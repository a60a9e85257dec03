//! `mobipulator compare BASE CAND [--tolerances FILE] [--format table|csv|json|markdown] [--out FILE]
//! [--junit FILE]`
//!
//! Exit codes: 0 within tolerance, 1 regression, 2 error (different scenarios, missing columns,
//! values that are not numbers, unreadable files, a tolerance for a metric the batches lack).

use std::path::PathBuf;
use std::process::ExitCode;

use super::say;
use crate::files::write_atomically;
use crate::report::compare::{compare, load, render, Format, Tolerances};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// The baseline: a batch folder, its trials.csv, or its summary.csv.
    pub(crate) base: PathBuf,
    /// The candidate, in the same forms.
    pub(crate) candidate: PathBuf,
    /// TOML with `[defaults]` and `[metrics.NAME]` tolerances (absolute, relative, rate_drop, direction).
    #[arg(long)]
    pub(crate) tolerances: Option<PathBuf>,
    /// How the report is printed (and written with --out).
    #[arg(long, value_enum, default_value_t = FormatArg::Table)]
    pub(crate) format: FormatArg,
    /// Also write the report here (a regular file; it is replaced whole).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Also write JUnit XML here (one test case per metric, the numbers in the failure text).
    #[arg(long)]
    pub(crate) junit: Option<PathBuf>,
}

/// `--format`'s values, one per `report::compare::Format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum FormatArg {
    /// Aligned columns for a terminal.
    Table,
    /// One row per metric, with a header.
    Csv,
    /// The whole report as a JSON object.
    Json,
    /// A Markdown table.
    Markdown,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Table => Format::Table,
            FormatArg::Csv => Format::Csv,
            FormatArg::Json => Format::Json,
            FormatArg::Markdown => Format::Markdown,
        }
    }
}

pub(crate) fn run(a: Args) -> anyhow::Result<ExitCode> {
    let tol = match &a.tolerances {
        Some(p) => Tolerances::load(p)?,
        None => Tolerances::default(),
    };
    // The report and the JUnit file must not be written over what is compared.
    let read = |p: &std::path::Path| {
        if p.is_dir() {
            p.join("trials.csv")
        } else {
            p.to_path_buf()
        }
    };
    let (base_file, cand_file) = (read(&a.base), read(&a.candidate));
    let mut inputs: Vec<(&str, &std::path::Path)> =
        vec![("the base", &base_file), ("the candidate", &cand_file)];
    if let Some(t) = &a.tolerances {
        inputs.push(("the tolerance file", t));
    }
    for (flag, out) in [("--out", &a.out), ("--junit", &a.junit)] {
        if let Some(out) = out {
            crate::files::check_target(out)?;
            crate::files::refuse_overwriting_inputs(flag, out, &inputs)?;
        }
    }
    let report = compare(&load(&a.base)?, &load(&a.candidate)?, &tol)?;
    let bytes = render(&report, a.format.into())?;
    if let Some(out) = &a.out {
        write_atomically(out, &bytes)?;
    }
    if let Some(path) = &a.junit {
        let suite = crate::report::junit::compare_suite(&report);
        write_atomically(
            path,
            &crate::report::junit::xml("mobipulator compare", &[suite]),
        )?;
    }
    say(format_args!("{}", String::from_utf8_lossy(&bytes)))?;
    Ok(if report.regressed() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
