//! Cost of the whole loop (plant, controller, camera, metrics): µs per simulated physics step and the
//! real-time factor of 3-minute hexagon trials, open and closed loop; and the physics plant's re-solve
//! rules before and after this branch's changes, measured in the same run.
//!
//! Run with `cargo bench --bench loop_trial` (add `-- quick` for the 20 s figures only). A plain
//! timing loop: the figure wanted is the mean over a realistic trial, re-solves included.

use std::time::Instant;

use mobipulator::scenario::Scenario;
use mobipulator::sim::{run_trial, LoopKind, PlantKind, TrialSetup};

fn measure(name: &str, setup: &TrialSetup) {
    let start = Instant::now();
    let r = run_trial(setup, |_| {}).expect("valid trial");
    let wall = start.elapsed().as_secs_f64();
    let m = &r.metrics;
    let s = r.physics_stats.unwrap_or_default();
    println!(
        "{name:<48} {:>7.1} s simulated in {wall:>6.2} s: real-time factor {:>6.1}, {:>7.2} µs/step \
         ({} steps; re-solved {:.1} %, unsettled {}, PGS sweeps/step {:.0}); deviation {:.4} m, {:.2}°",
        m.duration_s,
        m.duration_s / wall,
        1e6 * wall / m.steps.max(1) as f64,
        m.steps,
        100.0 * s.resolved_steps as f64 / s.steps.max(1) as f64,
        s.unsettled_steps,
        s.pgs_sweeps as f64 / s.steps.max(1) as f64,
        m.max_position_deviation_m,
        m.max_angle_deviation_rad.to_degrees(),
    );
}

fn main() {
    let quick = std::env::args().any(|a| a == "quick");
    let full = Scenario::builtin_default();
    let mut short = full.clone();
    short.file.simulation.max_duration_s = 20.0;
    let short = Scenario::rebuild(short).expect("valid");

    println!("first 20 s of the hexagon, open loop, physics plant (1 ms steps):");
    let mut before = short.trial(PlantKind::Physics, LoopKind::Open);
    before.physics.slip_force_tolerance_n = 0.0;
    before.physics.restick_on_reversal = false;
    measure("  before: every slip turn re-solved, no re-stick", &before);
    let after = short.trial(PlantKind::Physics, LoopKind::Open);
    measure("  after: force tolerance 0.1 mN, re-stick", &after);
    let mut coarse = after.clone();
    coarse.physics.dt_s = 2e-3;
    measure("  after, 2 ms physics steps", &coarse);
    measure(
        "  kinematic plant (the simulator's cost alone)",
        &short.trial(PlantKind::Kinematic, LoopKind::Open),
    );
    if quick {
        return;
    }
    println!("full 3-minute hexagon:");
    for (plant, lp) in [
        (PlantKind::Physics, LoopKind::Open),
        (PlantKind::Physics, LoopKind::Closed),
        (PlantKind::Kinematic, LoopKind::Open),
        (PlantKind::Kinematic, LoopKind::Closed),
    ] {
        measure(
            &format!("  {} plant, {} loop", plant.label(), lp.label()),
            &full.trial(plant, lp),
        );
    }
}
