//! Cost of one physics step: prints µs per step for a few representative motions.
//!
//! Run with `cargo bench --bench physics_step`. Both solvers, in one run, so their ratio is fair. A plain timing loop (no criterion: the figure wanted is
//! the mean cost of a step over a realistic run, including the plant's re-solves, not a micro-benchmark
//! of one call).

use std::time::Instant;

use mobipulator::model::{Kinematics, Pose2, RobotGeometry, Sheet};
use mobipulator::plant::physics::{JointParams, PhysicsParams, PhysicsPlant, SolverKind};
use mobipulator::plant::{Plant, PlantState};
use nalgebra::Vector3;

fn plant(params: &PhysicsParams) -> PhysicsPlant {
    let paper = Pose2::new(0.0, 0.0, 0.0);
    let shape = Pose2::new(-Sheet::default().width / 2.0, 0.0, 0.0);
    let initial = PlantState {
        time: 0.0,
        paper,
        robot: paper.compose(&shape),
    };
    PhysicsPlant::new(RobotGeometry::default(), Sheet::default(), params, initial)
        .expect("valid scene")
}

/// Runs `seconds` of simulated time under `omega(t)` (held 10 ms at a time) and prints the cost.
fn measure(name: &str, params: &PhysicsParams, seconds: f64, omega: impl Fn(f64) -> [f64; 4]) {
    let mut p = plant(params);
    let period = 0.01;
    let n = (seconds / period).round() as usize;
    let start = Instant::now();
    for i in 0..n {
        p.advance(&omega(i as f64 * period), period)
            .expect("finite run");
    }
    let elapsed = start.elapsed().as_secs_f64();
    let s = p.stats();
    println!(
        "{name:<56} {:>8.2} µs/step  ({} steps; re-solved {:.1} %; unsettled {}; iterations/step {:.1}, \
         max {})",
        1e6 * elapsed / s.steps as f64,
        s.steps,
        100.0 * s.resolved_steps as f64 / s.steps as f64,
        s.unsettled_steps,
        s.iterations_per_step(),
        s.max_pgs_iterations.max(s.max_newton_iterations),
    );
}

fn main() {
    let k = Kinematics::new(RobotGeometry::default());
    let shape = Pose2::new(-Sheet::default().width / 2.0, 0.0, 0.0);
    let push = k.wheel_speeds(0.0, &shape, &Vector3::new(0.01, 0.0, 0.0), 0.0);
    let reversals = move |t: f64| {
        let s = if (t / 0.1).floor() as i64 % 2 == 0 {
            1.5
        } else {
            -0.5
        };
        push.map(|w| w * s)
    };
    let implicit = PhysicsParams::default();
    let joints = PhysicsParams {
        solver: SolverKind::Joints,
        ..PhysicsParams::default()
    };
    println!(
        "1 ms steps, sheet and chassis, 16 friction contacts (10 loaded), defaults unless noted"
    );
    for (label, params) in [("implicit solver", &implicit), ("joint solver", &joints)] {
        println!("{label}:");
        measure(
            "  robot driving on the desk, sheet still",
            params,
            5.0,
            |_| [1.0; 4],
        );
        measure(
            "  pushing the sheet at 1 cm/s (from rest)",
            params,
            5.0,
            |_| push,
        );
        measure(
            "  pushing, square-wave reversals every 0.1 s",
            params,
            5.0,
            reversals,
        );
    }
    let bare = PhysicsParams {
        solver: SolverKind::Joints,
        joints: JointParams {
            pgs_iterations: 4,
            max_pgs_iterations: 4,
            resolve_passes: 0,
            ..JointParams::default()
        },
        ..PhysicsParams::default()
    };
    measure(
        "joint solver, 4 PGS sweeps, no re-solves (bare rapier)",
        &bare,
        5.0,
        |_| push,
    );
}
