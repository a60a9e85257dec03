//! `mobipulator search-start [SCENARIO]`: searches start poses x_R (and the sheet's reference point)
//! from which the scenario's path meets no switching point under the tracking policy.
//!
//! Each candidate straddles the sheet's −x edge at a lateral offset y_R and heading θ_R, centred on
//! L_mid; the ideal model is rolled out over the whole path with β = +1 and the tracking α policy, and
//! the shortest LL' segment met is its score. The best candidates are printed and the best is checked
//! with the full controller (held commands, look-ahead) on the kinematic plant.

use std::path::PathBuf;
use std::process::ExitCode;

use rayon::prelude::*;

use crate::control::Predictor;
use crate::model::Pose2;
use crate::scenario::{NamedPoint, ReferencePoint, Scenario};
use crate::sim::{run as run_sim, Outcome};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario TOML file; the built-in hexagon when left out.
    pub scenario: Option<PathBuf>,
    /// Lateral offsets y_R tried on each side of the edge midpoint (m).
    #[arg(long, default_value_t = 0.08)]
    pub y_range: f64,
    /// Step of y_R (m).
    #[arg(long, default_value_t = 0.005)]
    pub y_step: f64,
    /// Headings θ_R tried on each side of 0 (deg).
    #[arg(long, default_value_t = 40.0)]
    pub theta_range_deg: f64,
    /// Step of θ_R (deg).
    #[arg(long, default_value_t = 2.5)]
    pub theta_step_deg: f64,
    /// How many of the best candidates to print per reference point.
    #[arg(long, default_value_t = 5)]
    pub top: usize,
}

/// One candidate start and what the ideal model met from it.
#[derive(Debug, Clone, Copy)]
pub struct Candidate {
    pub reference: NamedPoint,
    pub start: Pose2,
    /// Shortest LL' met over the whole path (m); 0 if H was left.
    pub min_length: f64,
    /// Smallest wheel clearance met over the whole path (m): the score.
    pub min_clearance: f64,
}

/// The start on the line along g through `(x, y)` at heading θ: the midpoint of its segment in H.
fn centred_start(sc: &Scenario, y: f64, theta: f64) -> Option<Pose2> {
    let region = sc.region();
    let edge = -0.5 * sc.file.sheet.width;
    let probe = Pose2::new(edge, y, theta);
    let pieces = region.line_pieces(&probe);
    let piece = pieces
        .iter()
        .min_by(|a, b| a.t_mid().abs().total_cmp(&b.t_mid().abs()))?;
    let t = piece.t_mid();
    Some(Pose2::new(
        edge + t * theta.cos(),
        y + t * theta.sin(),
        theta,
    ))
}

/// Scores every candidate for one reference point (in parallel; the order of the result is fixed).
pub fn search(base: &Scenario, reference: NamedPoint, args: &Args) -> Vec<Candidate> {
    let mut sc = base.clone();
    sc.file.path.reference_point = ReferencePoint::Named(reference);
    let Ok(sc) = Scenario::rebuild(sc) else {
        return Vec::new();
    };
    let ny = (args.y_range / args.y_step).round() as i64;
    let nt = (args.theta_range_deg / args.theta_step_deg).round() as i64;
    let grid: Vec<(f64, f64)> = (-ny..=ny)
        .flat_map(|i| {
            (-nt..=nt).map(move |j| {
                (
                    i as f64 * args.y_step,
                    (j as f64 * args.theta_step_deg).to_radians(),
                )
            })
        })
        .collect();
    let (k, region) = (sc.kinematics(), sc.region());
    let c = sc.file.controller;
    let policy = c.tracking_policy();
    let mut out: Vec<Candidate> = grid
        .par_iter()
        .filter_map(|&(y, theta)| {
            let start = centred_start(&sc, y, theta)?;
            let p = Predictor {
                kinematics: &k,
                region: &region,
                path: &sc.path,
            };
            let r = p.rollout(
                start,
                0.0,
                1.0,
                &policy,
                1.05 * sc.path.duration(),
                c.lookahead_step_s,
            );
            let done = r.stayed_in_h && r.end_s >= 1.0;
            Some(Candidate {
                reference,
                start,
                min_length: if done { r.min_length } else { 0.0 },
                min_clearance: if done {
                    r.min_clearance
                } else {
                    f64::NEG_INFINITY
                },
            })
        })
        .collect();
    // Best first: switching-free, then the largest clearance kept over the whole path.
    out.sort_by(|a, b| {
        let free = |c: &Candidate| c.min_length >= base.file.controller.switch_length_m;
        free(b)
            .cmp(&free(a))
            .then(b.min_clearance.total_cmp(&a.min_clearance))
            .then(a.start.y.total_cmp(&b.start.y))
    });
    out
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let base = super::load_scenario(args.scenario.as_ref())?;
    let threshold = base.file.controller.switch_length_m;
    let mut best: Option<Candidate> = None;
    for reference in [NamedPoint::EdgeMinusX, NamedPoint::Centre] {
        let found = search(&base, reference, &args);
        let free = found.iter().filter(|c| c.min_length >= threshold).count();
        println!(
            "reference point {reference:?}: {} candidate starts, {free} meet no switching point (LL' never below {threshold} m)",
            found.len()
        );
        for c in found.iter().take(args.top) {
            println!(
                "  x_r = {:.5}  y_r = {:.4}  theta_r_deg = {:5.1}  shortest LL' = {:.4} m  least clearance = {:.4} m",
                c.start.x,
                c.start.y,
                c.start.theta.to_degrees(),
                c.min_length,
                c.min_clearance
            );
        }
        if let Some(c) = found.first() {
            if best.is_none_or(|b| c.min_length >= threshold && c.min_clearance > b.min_clearance) {
                best = Some(*c);
            }
        }
    }
    let Some(best) = best else {
        println!("no candidate start lies in H");
        return Ok(ExitCode::from(1));
    };
    // Check the best with the full controller on the kinematic plant.
    let mut sc = base.clone();
    sc.file.path.reference_point = ReferencePoint::Named(best.reference);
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
        "best: reference {:?}, start [x_r, y_r, theta_r_deg] = [{:.5}, {:.4}, {:.1}]: full controller run {:?}, {} switching point(s)",
        best.reference,
        best.start.x,
        best.start.y,
        best.start.theta.to_degrees(),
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
