//! The perfect robot's open-loop heading loss per 60° turn of the hexagon against the O-ring's
//! cross-section (which, with the load, sets the Hertz patch) and the rubber's hardness (README, *The
//! O-ring contact*). Each cell is one open-loop
//! replay of the built-in hexagon on the physics plant (default friction, no tolerances): the sheet's
//! heading error at the goal divided by the six turns, and the goal position error.
//!
//! `cargo run --release --example turn_loss` (about a minute on 2 cores); `-- hifric` with rubber
//! that grips (μ 1.5/1.4) instead of the default.

use mobipulator::plant::physics::FrictionPair;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run_trial, LoopKind, PlantKind};
use rayon::prelude::*;

fn main() {
    let hifric = std::env::args().any(|a| a == "hifric");
    // O-ring cross-sections (m): AS568's 0.040, 0.070 (the default) and 0.103 in cords.
    let cords = [1.02e-3, 1.78e-3, 2.62e-3];
    let hardness = [50.0, 70.0, 90.0];
    let cells: Vec<(usize, usize)> = (0..cords.len())
        .flat_map(|i| (0..hardness.len()).map(move |j| (i, j)))
        .collect();
    let results: Vec<(f64, f64, bool)> = cells
        .par_iter()
        .map(|&(i, j)| {
            let sc = Scenario::builtin_default();
            let mut t = sc.trial(PlantKind::Physics, LoopKind::Open);
            t.physics.oring.cross_section_m = cords[i];
            t.physics.oring.shore_a_hardness = hardness[j];
            if hifric {
                t.physics.ring_on_paper = FrictionPair::new(1.5, 1.4);
                t.physics.ring_on_desk = FrictionPair::new(1.5, 1.4);
            }
            let m = run_trial(&t, |_| {}).expect("a valid trial").metrics;
            (
                m.goal_angle_error_rad.to_degrees() / 6.0,
                m.goal_position_error_m,
                m.first_loss.is_none(),
            )
        })
        .collect();
    print!("| O-ring cross-section (Hertz patch at W/4) |");
    for h in hardness {
        print!(" Shore A {h:.0} |");
    }
    println!();
    println!("|---|{}", "---|".repeat(hardness.len()));
    for (i, cord) in cords.iter().enumerate() {
        print!("| {:.2} mm |", 1e3 * cord);
        for j in 0..hardness.len() {
            let (deg, pos, kept) = results[i * hardness.len() + j];
            let lost = if kept { "" } else { ", drive lost" };
            print!(" {deg:.2}° ({:.1} cm{lost}) |", 100.0 * pos);
        }
        println!();
    }
}
