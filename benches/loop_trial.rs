//! Cost of the whole loop (plant, controller, camera, metrics): µs per simulated physics step and the
//! real-time factor of 3-minute hexagon trials, open and closed loop, on the perfect robot and on the
//! realistic one (trial 0 of the scenario files, as a batch draws it).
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
         ({} steps; re-solved {:.1} %, unsettled {}, solver iterations/step {:.1}); deviation {:.4} m, {:.2}°",
        m.duration_s,
        m.duration_s / wall,
        1e6 * wall / m.steps.max(1) as f64,
        m.steps,
        100.0 * s.resolved_steps as f64 / s.steps.max(1) as f64,
        s.unsettled_steps,
        s.iterations_per_step(),
        m.max_position_deviation_m,
        m.max_angle_deviation_rad.to_degrees(),
    );
}

/// Trial 0 of a scenario file with distributions (seed 1), as the batch runner would draw and run it.
fn drawn(file: &str, max_duration_s: Option<f64>) -> TrialSetup {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
    let template = mobipulator::scenario::sampling::Template::load(&path).expect("scenario");
    let (tseed, sc, _) = mobipulator::batch::draw_trial(&template, 1, 0);
    let mut sc = sc.expect("valid draw");
    if let Some(d) = max_duration_s {
        sc.file.simulation.max_duration_s = d;
        sc = Scenario::rebuild(sc).expect("valid");
    }
    mobipulator::batch::trials::trial_setup(&sc, tseed)
}

fn main() {
    let quick = std::env::args().any(|a| a == "quick");
    let full = Scenario::builtin_default();
    let mut short = full.clone();
    short.file.simulation.max_duration_s = 20.0;
    let short = Scenario::rebuild(short).expect("valid");

    println!("first 20 s of the hexagon, physics plant (adaptive steps):");
    let open = short.trial(PlantKind::Physics, LoopKind::Open);
    measure("  perfect robot, open loop", &open);
    let mut coarse = open.clone();
    // dt_s is read only at fixed steps.
    coarse.physics.implicit.step = mobipulator::plant::physics::StepKind::Fixed;
    coarse.physics.dt_s = 2e-3;
    measure("  perfect robot, open loop, fixed 2 ms steps", &coarse);
    measure(
        "  realistic robot, closed loop",
        &drawn("scenarios/hexagon_closed_loop.toml", Some(20.0)),
    );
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
            &format!(
                "  perfect robot, {} plant, {} loop",
                plant.label(),
                lp.label()
            ),
            &full.trial(plant, lp),
        );
    }
    for file in [
        "scenarios/hexagon_open_loop.toml",
        "scenarios/hexagon_closed_loop.toml",
    ] {
        measure(&format!("  realistic robot, {file}"), &drawn(file, None));
    }
}
