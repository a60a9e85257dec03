//! `mobipulator search-start [SCENARIO]`: searches start poses x_R for the scenario's path and reference
//! point (`control::start`, the search `[start] auto = true` uses): every sheet edge, offsets along it
//! and headings, scored by the clearance tracking keeps over the whole path. The best candidates are
//! printed; the best that completes is checked with the full controller on the kinematic plant. When
//! none completes, the full controller is run from the best `start.auto_controller_runs` distinct
//! candidates, as `[start] auto` does, and the first that completes with its escapes is printed.
//!
//! Exit codes: 0 a start completes the path without switching points (and the controller confirms it),
//! 1 none does, 2 error.

use std::path::PathBuf;

use anyhow::Context;
use std::process::ExitCode;

use anyhow::bail;

use crate::control::{distinct, StartCandidate, StartGrid, StartSearch};
use crate::scenario::{escaping_start, Scenario};
use crate::sim::{run as run_sim, Outcome};

/// The most cells (edge × offset × heading) the coarse grid may have: about a millisecond each on
/// the hexagon (the default grid's 252 take half a second), so a minute or two at most.
pub(crate) const MAX_CELLS: usize = 100_000;

/// The most offsets tried along one edge.
pub(crate) const MAX_OFFSETS_PER_EDGE: usize = 1000;

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Scenario TOML file; the built-in hexagon when left out. One with distributions is searched at
    /// its nominal values, or as trial N draws it with --trial (needed when it draws its path).
    pub(crate) scenario: Option<PathBuf>,
    /// Search trial N of a scenario with distributions, as `batch --seed S` draws it.
    #[arg(long, requires = "scenario")]
    pub(crate) trial: Option<usize>,
    /// The batch seed of --trial.
    #[arg(long, default_value_t = 1, requires = "trial")]
    pub(crate) batch_seed: u64,
    /// Offsets tried along each sheet edge: 1 to 1000.
    #[arg(long, default_value_t = 7)]
    pub(crate) offsets_per_edge: usize,
    /// Headings θ_R tried on each side of straight into the sheet (deg): 0 to 180.
    #[arg(long, default_value_t = 40.0, value_parser = super::parse_finite)]
    pub(crate) theta_range_deg: f64,
    /// Step of θ_R (deg): above 0, at most 360; the grid (4 edges × offsets × headings) may have at
    /// most 100 000 cells.
    #[arg(long, default_value_t = 10.0, value_parser = super::parse_finite)]
    pub(crate) theta_step_deg: f64,
    /// How many of the best candidates to print.
    #[arg(long, default_value_t = 5)]
    pub(crate) top: usize,
}

/// A count as a whole number, or in powers of ten when it has more digits than anyone reads.
fn count(x: f64) -> String {
    if x < 1e12 {
        format!("{x:.0}")
    } else {
        format!("{x:.2e}")
    }
}

impl Args {
    /// The grid the flags ask for, or why it is refused (naming the flag and its value).
    pub(crate) fn grid(&self) -> anyhow::Result<StartGrid> {
        let n = self.offsets_per_edge;
        if !(1..=MAX_OFFSETS_PER_EDGE).contains(&n) {
            bail!("--offsets-per-edge {n}: must be from 1 to {MAX_OFFSETS_PER_EDGE}");
        }
        let range = self.theta_range_deg;
        if !(0.0..=180.0).contains(&range) {
            bail!(
                "--theta-range-deg {}: must be from 0 to 180 (degrees each side)",
                super::quoted(range)
            );
        }
        let step = self.theta_step_deg;
        if !(step > 0.0 && step <= 360.0) {
            bail!(
                "--theta-step-deg {}: must be above 0 and at most 360 (degrees)",
                super::quoted(step)
            );
        }
        // The coarse grid's cells, as `StartSearch` lays them out: every edge, every offset, the
        // headings −range..=range in steps.
        let headings = 2.0 * (range / step).round() + 1.0;
        let cells = 4.0 * n as f64 * headings;
        if cells > MAX_CELLS as f64 {
            let (range, step) = (super::quoted(range), super::quoted(step));
            bail!(
                "--offsets-per-edge {n}, --theta-range-deg {range}, --theta-step-deg {step}: \
                 4 edges × {n} offsets × {} headings is {} cells, more than the \
                 {MAX_CELLS} a search may try (about a millisecond each); take a larger step or \
                 fewer offsets",
                count(headings),
                count(cells)
            );
        }
        Ok(StartGrid {
            offsets_per_edge: n,
            theta_range_deg: range,
            theta_step_deg: step,
            ..StartGrid::default()
        })
    }
}

fn describe(sc: &Scenario, c: &StartCandidate) -> String {
    let what = if c.completes {
        format!("completes, least clearance {:.4} m", c.min_clearance)
    } else {
        format!(
            "meets a switching point at s = {:.4} (towards waypoint {})",
            c.s_reached,
            sc.path.waypoint_ahead(c.s_reached)
        )
    };
    format!(
        "edge {:>2}  x_r = {:.5}  y_r = {:.5}  theta_r_deg = {:6.1}  shortest LL' = {:.4} m  {what}",
        straddled_edge(sc, c),
        c.start.x,
        c.start.y,
        crate::model::wrap_angle(c.start.theta).to_degrees(),
        c.min_length,
    )
}

/// The sheet edge a candidate's robot centre stands nearest: the edge it straddles. That is the
/// grid edge it was tried from unless its heading turned it past 90° from straight in (a
/// `--theta-range-deg` above 90), where the centre, on L_mid along g, lands by another edge.
fn straddled_edge(sc: &Scenario, c: &StartCandidate) -> &'static str {
    let (hw, hh) = (sc.file.sheet.width / 2.0, sc.file.sheet.height / 2.0);
    let (x, y) = (c.start.x, c.start.y);
    [
        ("-x", (x + hw).abs()),
        ("+x", (x - hw).abs()),
        ("-y", (y + hh).abs()),
        ("+y", (y - hh).abs()),
    ]
    .into_iter()
    .min_by(|a, b| a.1.total_cmp(&b.1))
    .map_or(c.edge.label(), |(l, _)| l)
}

/// The candidates with each pose once: the grid's headings are not wrapped (an edge's heading
/// ± the range can pass ±180°, and a step of 360° gives 0°, 360° and −360°), and refining
/// neighbouring cells, or offsets clamped to an edge's end, try some poses twice. Poses equal to
/// 0.1 µm and 0.1 µrad (heading wrapped) are one; the first, best ranked, is kept, so the order
/// and the best are those of the search.
fn each_pose_once(all: Vec<StartCandidate>) -> Vec<StartCandidate> {
    let mut seen = std::collections::HashSet::new();
    all.into_iter()
        .filter(|c| {
            let q = |v: f64| (v * 1e7).round() as i64;
            seen.insert((
                q(c.start.x),
                q(c.start.y),
                q(crate::model::wrap_angle(c.start.theta)),
            ))
        })
        .collect()
}

/// The scenario searched: the built-in hexagon, a plain file, a file with distributions at its
/// nominal values (a note names what is drawn), or trial N of it.
fn scenario(args: &Args) -> anyhow::Result<crate::scenario::Scenario> {
    let Some(p) = &args.scenario else {
        return Ok(crate::scenario::Scenario::builtin_default());
    };
    if let Some(n) = args.trial {
        let t = crate::batch::load_template(p)?;
        let (_, sc, _) = crate::batch::draw_trial(&t, args.batch_seed, n);
        return sc.with_context(|| {
            format!(
                "trial {n} of '{}' (batch seed {}) is not a valid scenario",
                p.display(),
                args.batch_seed
            )
        });
    }
    let nominal = crate::batch::load_nominal(p)?;
    if let Some(key) = &nominal.path_drawn {
        anyhow::bail!(
            "'{}' draws its path from a distribution ({key}): give --trial N [--batch-seed S] to \
             search trial N's path as `batch` draws it",
            p.display()
        );
    }
    if !nominal.drawn.is_empty() {
        eprintln!(
            "note: '{}' draws {} from distributions; searching its nominal scenario (each at its \
             mean, or the middle of its range); --trial N searches trial N's",
            p.display(),
            nominal.drawn_text()
        );
    }
    Ok(nominal.scenario)
}

pub(crate) fn run(args: Args) -> anyhow::Result<ExitCode> {
    let grid = args.grid()?;
    let base = scenario(&args)?;
    let (kin, region) = (base.kinematics(), base.region());
    let search = StartSearch {
        kinematics: &kin,
        region: &region,
        path: &base.path,
        params: &base.file.controller,
    };
    let found = each_pose_once(search.candidates(&grid));
    let free = found.iter().filter(|c| c.completes).count();
    println!(
        "{}: {} candidate starts in H, {free} complete the path with no switching point (LL' never below {} m)",
        base.name,
        found.len(),
        base.file.controller.switch_length_m
    );
    for c in found.iter().take(args.top) {
        println!("  {}", describe(&base, c));
    }
    let Some(best) = found.iter().find(|c| c.completes) else {
        println!("no start completes the path without a switching point; none is called best");
        // What `start.auto` then does: the full controller, escapes included, from distinct starts.
        let tries = base.file.start.auto_controller_runs as usize;
        match escaping_start(&base.file, &base.path, &found, tries) {
            Some((c, switching)) => println!(
                "with escapes: the full controller on the ideal model completes from {} ({switching} \
                 switching point(s)); start.auto uses it",
                describe(&base, &c)
            ),
            None => println!(
                "with escapes: the full controller on the ideal model completes from none of the best \
                 {} distinct starts; start.auto uses the first",
                distinct(&found, tries).len()
            ),
        }
        return Ok(ExitCode::from(1));
    };
    // Check the best with the full controller on the kinematic plant.
    let mut sc = base.clone();
    sc.file.start.auto = false;
    sc.file.start.x_r = best.start.x;
    sc.file.start.y_r = best.start.y;
    sc.file.start.theta_r_deg = best.start.theta.to_degrees();
    let sc = Scenario::rebuild(sc)?;
    let summary = run_sim(
        &mut sc.controller(),
        &mut sc.kinematic_plant(),
        &sc.region(),
        sc.max_duration(),
        |_| {},
    );
    println!(
        "best: start [x_r, y_r, theta_r_deg] = [{:.5}, {:.5}, {:.1}]: full controller run {:?}, {} switching point(s)",
        best.start.x,
        best.start.y,
        crate::model::wrap_angle(best.start.theta).to_degrees(),
        summary.outcome,
        summary.switching_points
    );
    Ok(
        if summary.outcome == Outcome::Completed && summary.switching_points == 0 {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        },
    )
}
