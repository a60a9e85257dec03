//! The turn setup's parking cycles (`Controller::turn_setup_search`) from one state at the start of
//! a turn: the cycles chosen, θ_R and h after each, and whether tracking then clears.
//!
//! cargo run --release --example turn_setup -- SCENARIO S0 X_R Y_R THETA_R_DEG S_UNTIL [CYCLES]
//!
//! S0 is the turn's start (path parameter), (X_R, Y_R, THETA_R_DEG) the robot relative to the
//! sheet there (m, m, °), S_UNTIL how far tracking from S0 must clear; CYCLES at most (12). For
//! the first turn of `scenarios/hexagon_centre.toml`: S0 = 0.1296296296296, S_UNTIL = 0.313.

use std::time::Instant;

use mobipulator::model::Pose2;
use mobipulator::scenario::Scenario;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 7 {
        eprintln!("usage: turn_setup SCENARIO S0 X_R Y_R THETA_R_DEG S_UNTIL [CYCLES]");
        std::process::exit(2);
    }
    let sc = Scenario::load(std::path::Path::new(&args[1])).unwrap_or_else(|e| panic!("{e}"));
    let num = |i: usize| -> f64 {
        args[i]
            .parse()
            .unwrap_or_else(|_| panic!("argument {i} '{}' is not a number", args[i]))
    };
    let (s0, shape) = (num(2), Pose2::new(num(3), num(4), num(5).to_radians()));
    let s_until = num(6);
    let cycles = args.get(7).and_then(|v| v.parse().ok()).unwrap_or(12);
    let controller = sc.controller();
    let started = Instant::now();
    let (plan, report) = controller.turn_setup_search(shape, s0, s_until, cycles);
    println!(
        "{} cycle(s), {:.0} s of motion, tracking clears: {} ({} candidates tracked, {:.2} s wall)",
        report.expanded,
        report.motion_s,
        report.found,
        report.tests,
        started.elapsed().as_secs_f64()
    );
    for m in plan {
        println!(
            "  slide h to ({:+.4}, {:+.4}) m at θ_R {:+.1}°, pivot from s {:.4} to {:.4}: θ_R {:+.1}°",
            m.hand.x,
            m.hand.y,
            m.theta.to_degrees(),
            m.s_from,
            m.s_to,
            m.theta_end.to_degrees()
        );
    }
}
