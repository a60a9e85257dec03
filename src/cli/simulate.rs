//! `mobipulator simulate SCENARIO [--out FILE]`: one run, one trajectory CSV.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::report::{csv_bytes, write_atomically};
use crate::sim::{run as run_sim, Outcome};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario TOML file; the built-in hexagon when left out.
    pub scenario: Option<PathBuf>,
    /// Where to write the trajectory CSV.
    #[arg(long, default_value = "results/trajectory.csv")]
    pub out: PathBuf,
}

impl Args {
    pub fn default_job() -> Self {
        Self {
            scenario: None,
            out: PathBuf::from("results/trajectory.csv"),
        }
    }
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let sc = super::load_scenario(args.scenario.as_ref())?;
    let mut controller = sc.controller();
    let mut plant = sc.kinematic_plant();
    let region = sc.region();
    let mut rows = Vec::new();
    let summary = run_sim(
        &mut controller,
        &mut plant,
        &region,
        sc.max_duration(),
        |r| rows.push(r),
    );
    write_atomically(&args.out, &csv_bytes(&rows)?)?;
    let end = summary.final_state.paper;
    let goal = sc.path.paper_pose(1.0);
    let err = ((end.x - goal.x).powi(2) + (end.y - goal.y).powi(2)).sqrt();
    println!(
        "{}: {:?} after {:.1} s simulated; {} switching point(s), {} bracket repetition(s); \
         paper end error {:.3e} m, {:.3e} rad; {} step(s) outside H; wrote {} rows to {}",
        sc.name,
        summary.outcome,
        summary.duration,
        summary.switching_points,
        summary.repetitions,
        err,
        crate::model::wrap_angle(end.theta - goal.theta).abs(),
        summary.steps_outside_h,
        rows.len(),
        args.out.display()
    );
    Ok(if summary.outcome == Outcome::Completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
