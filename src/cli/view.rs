//! `mobipulator view TRAJECTORY.csv... [--scenario FILE] [--out FILE.html]`: one self-contained HTML page
//! that plays the trajectories back, overlaid (see `view`).

use std::path::PathBuf;
use std::process::ExitCode;

use crate::files::write_atomically;
use crate::view::{page, read_trajectory, Trace};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Trajectory CSVs (from `simulate` or `batch --trajectories`); several overlay.
    #[arg(required = true)]
    pub(crate) trajectories: Vec<PathBuf>,
    /// The scenario the trajectories ran (its robot and sheet are drawn, and LL′ is computed from
    /// them); a batch scenario's nominal values are used. Default: the built-in robot and sheet.
    #[arg(long)]
    pub(crate) scenario: Option<PathBuf>,
    /// Where to write the page.
    #[arg(long, default_value = "results/view.html")]
    pub(crate) out: PathBuf,
}

/// A trajectory's label: its file name with the folder above it (`trajectories/trial_0007.csv`).
fn label(p: &std::path::Path) -> String {
    let parts: Vec<String> = p
        .components()
        .rev()
        .take(2)
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    parts.into_iter().rev().collect::<Vec<_>>().join("/")
}

pub(crate) fn run(a: Args) -> anyhow::Result<ExitCode> {
    // Before reading anything: the page must not be written over what it shows.
    let scenario_files = a
        .scenario
        .as_deref()
        .map(crate::scenario::include::files_read)
        .unwrap_or_default();
    let inputs: Vec<(&str, &std::path::Path)> = a
        .trajectories
        .iter()
        // A folder given as a trajectory is refused as such when it is read.
        .filter(|p| !p.is_dir())
        .map(|p| ("a trajectory it shows", p.as_path()))
        .chain(scenario_files.iter().map(|p| ("the scenario", p.as_path())))
        .collect();
    crate::files::refuse_overwriting_inputs("--out", &a.out, &inputs)?;
    let region = match &a.scenario {
        Some(p) => crate::batch::load_template(p)?.nominal.region(),
        None => crate::scenario::Scenario::builtin_default().region(),
    };
    let traces = a
        .trajectories
        .iter()
        .map(|p| {
            Ok(Trace {
                label: label(p),
                rows: read_trajectory(p)?,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let title = traces
        .iter()
        .map(|t| t.label.as_str())
        .collect::<Vec<_>>()
        .join(" vs ");
    write_atomically(&a.out, &page(&title, &traces, &region)?)?;
    println!(
        "wrote '{}': {} trajectory(ies), {} rows; open it in a browser",
        a.out.display(),
        traces.len(),
        traces.iter().map(|t| t.rows.len()).sum::<usize>()
    );
    Ok(ExitCode::SUCCESS)
}
