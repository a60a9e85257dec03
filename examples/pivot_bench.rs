//! CPU of the pivot planner on a fixed set of searches, for comparing the planner's own cost
//! between versions of the code without the runs' divergence in the way.
//!
//! cargo run --release --example pivot_bench -- [TRIALS]
//!
//! Benchmark trials 0..TRIALS (`scenarios/bench/random_paths.toml`, batch seed 1; 40 by default)
//! are run on the ideal model under the default policy with the pivot planner off, from the
//! start tracking ranks best: where one is stuck, the state it stopped at does not depend on
//! the planner's code. From each such state `Controller::pivot_search` runs (1000 expansions on
//! the first goal grid, then the deep search where that finds nothing, as in an escape), and its
//! CPU time
//! is measured. `DEEP_PATIENCE=n` sets `controller.pivot_deep_patience`, `SECOND=deep|each`
//! `controller.pivot_second_grid`. Prints each search and
//! the totals; the same searches on two versions of the code give the ratio of their cost (run
//! them side by side: this machine's speed varies from one minute to the next).

use std::path::PathBuf;

use mobipulator::batch::draw_trial;
use mobipulator::control::SecondGrid;
use mobipulator::model::Pose2;
use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run, Outcome};

#[path = "common/cpu.rs"]
mod cpu;
use cpu::process_cpu_s;

fn main() {
    let trials: usize = match std::env::args().nth(1) {
        None => 40,
        Some(v) => v.parse().unwrap_or_else(|_| {
            eprintln!("pivot_bench: TRIALS (first argument) must be a count, got {v:?}");
            std::process::exit(2)
        }),
    };
    let deep_patience: Option<u32> = std::env::var("DEEP_PATIENCE").ok().map(|v| {
        v.parse().unwrap_or_else(|_| {
            eprintln!("pivot_bench: DEEP_PATIENCE must be a count, got {v:?}");
            std::process::exit(2)
        })
    });
    let second_grid: Option<SecondGrid> = std::env::var("SECOND").ok().map(|v| match v.as_str() {
        "deep" => SecondGrid::Deep,
        "each" => SecondGrid::Each,
        _ => {
            eprintln!("pivot_bench: SECOND must be deep or each, got {v:?}");
            std::process::exit(2)
        }
    });
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let template =
        Template::load(&root.join("scenarios/bench/random_paths.toml")).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(1)
        });
    let (mut searches, mut found, mut cpu) = (0usize, 0usize, 0.0);
    for i in 0..trials {
        let (_, sc, _) = draw_trial(&template, 1, i);
        let Ok(mut sc) = sc else { continue };
        sc.file.controller.pivot_planner = false;
        sc.file.start.auto_controller_runs = 0;
        let Ok(sc) = Scenario::rebuild(sc) else {
            continue;
        };
        let mut controller = sc.controller();
        let mut last = None;
        let summary = run(
            &mut controller,
            &mut sc.kinematic_plant(),
            &sc.region(),
            sc.max_duration(),
            |r| last = Some((r.s, Pose2::new(r.x_r, r.y_r, r.theta_r))),
        );
        let (Outcome::Stuck(_), Some((s_end, end))) = (summary.outcome, last) else {
            continue;
        };
        let mut sc = sc;
        if deep_patience.is_some() || second_grid.is_some() {
            let c = &mut sc.file.controller;
            c.pivot_deep_patience = deep_patience.unwrap_or(c.pivot_deep_patience);
            c.pivot_second_grid = second_grid.unwrap_or(c.pivot_second_grid);
            sc = Scenario::rebuild(sc).unwrap_or_else(|e| panic!("{e}"));
        }
        let s_ref = s_end + sc.file.controller.lookahead_s() / sc.path.duration();
        let planner = sc.controller();
        let c0 = process_cpu_s();
        let (plan, report) = planner.pivot_search(end, s_end, s_ref, 1000);
        let dc = process_cpu_s() - c0;
        searches += 1;
        found += usize::from(plan.is_some());
        cpu += dc;
        println!(
            "trial {i}: s = {s_end:.3}: {}{}, {} expanded in the last search, {dc:.2} s CPU",
            if plan.is_some() { "found" } else { "none" },
            if report.deep { " (deep)" } else { "" },
            report.expanded
        );
    }
    println!("{searches} searches, {found} found a plan; {cpu:.1} s CPU");
}
