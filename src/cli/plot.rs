//! `mobipulator plot`: the paper's figures and the batch statistics as SVG files (`plot::job`).

use std::process::ExitCode;

use super::say;
use crate::plot::job::{draw_all, FigureJob};

pub(crate) type Args = FigureJob;

pub(crate) fn run(a: Args) -> anyhow::Result<ExitCode> {
    let figures = draw_all(&a)?;
    for n in &figures.notes {
        eprintln!("note: {n}");
    }
    for (file, what) in &figures.written {
        say(format_args!("{:<44} {what}\n", file.display()))?;
    }
    say(format_args!(
        "{} figure(s) in '{}'\n",
        figures.written.len(),
        a.out.display()
    ))?;
    Ok(ExitCode::SUCCESS)
}
