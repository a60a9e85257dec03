//! `mobipulator simulate [SCENARIO] [--plant kinematic|physics] [--loop open|closed] [--seed N]
//! [--out FILE]`: one trial, one trajectory CSV, its figures on stdout.
//!
//! Exit codes (the verdict a script can trust): 0 success — the path completed with dual-differential
//! drive kept throughout, as `batch` counts `success`; 1 any other outcome (drive lost, stuck, timed
//! out, plant failed, stopped at the loss), with the outcome and its reason on stderr; 2 an error.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::control::Event;
use crate::files::{csv_bytes, write_atomically};
use crate::sim::{loss_label, run_trial, LoopKind, Outcome, PlantKind, TrialResult};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario TOML file; the built-in hexagon when left out.
    pub scenario: Option<PathBuf>,
    /// Where to write the trajectory CSV.
    #[arg(long, default_value = "results/trajectory.csv")]
    pub out: PathBuf,
    /// The plant; default: the scenario's `simulation.plant` (physics unless it says otherwise).
    #[arg(long, value_enum)]
    pub plant: Option<PlantKind>,
    /// The loop; default: the scenario's `simulation.loop` (closed unless it says otherwise).
    #[arg(long = "loop", value_enum)]
    pub loop_kind: Option<LoopKind>,
    /// The camera's noise seed; default: the scenario's `camera.seed`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// End the run at the first loss of dual-differential drive (the trajectory ends there).
    #[arg(long)]
    pub stop_on_loss: bool,
}

/// Why a finished trial is not a success, or `None` when it is (path completed, drive kept).
pub fn failure_reason(r: &TrialResult) -> Option<String> {
    let m = &r.metrics;
    let loss = m.first_loss.as_ref().map(|l| {
        format!(
            "dual-differential drive lost at t = {:.3} s (wheel {}, {})",
            l.time,
            l.wheel + 1,
            loss_label(&l.reason)
        )
    });
    let why = match &m.outcome {
        Outcome::Completed => return loss.map(|l| format!("path completed, but {l}")),
        Outcome::StoppedAtLoss => format!(
            "stopped at the loss (--stop-on-loss): {}",
            loss.as_deref().unwrap_or("drive lost")
        ),
        Outcome::Stuck => {
            let last = r.summary.events.iter().rev().find_map(|(t, e)| match e {
                Event::EscapeFailed { kind, repetitions } => Some(format!(
                    "stuck at switching point {} at t = {t:.3} s: {repetitions} bracket repetition(s) \
                     did not clear it",
                    kind.label()
                )),
                _ => None,
            });
            last.unwrap_or_else(|| "stuck: the controller gave up".into())
        }
        Outcome::TimedOut => format!(
            "timed out at t = {:.1} s (simulation.max_duration_s) before the path completed",
            m.duration_s
        ),
        Outcome::PlantFailed(e) => format!("the plant failed: {e}"),
        Outcome::StepBudgetExceeded { what, limit, time } => {
            format!("stopped after {limit} {what} steps at t = {time:.3} s: time stopped advancing")
        }
    };
    Some(match (&m.outcome, loss) {
        (Outcome::StoppedAtLoss, _) | (_, None) => why,
        (_, Some(l)) => format!("{why}; {l}"),
    })
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let sc = super::load_scenario(args.scenario.as_ref())?;
    let sim = &sc.file.simulation;
    let mut setup = sc.trial(
        args.plant.unwrap_or(sim.plant),
        args.loop_kind.unwrap_or(sim.loop_kind),
    );
    if let Some(seed) = args.seed {
        setup.camera.seed = seed;
    }
    setup.stop_on_loss = args.stop_on_loss;
    let mut rows = Vec::new();
    let started = std::time::Instant::now();
    let result = run_trial(&setup, |r| rows.push(r))?;
    let wall = started.elapsed().as_secs_f64();
    write_atomically(&args.out, &csv_bytes(&rows)?)?;
    let m = &result.metrics;
    let loss = match &m.first_loss {
        Some(l) => format!(
            "drive lost at {:.3} s (wheel {}, {})",
            l.time,
            l.wheel + 1,
            loss_label(&l.reason)
        ),
        None => "dual-differential drive kept".to_string(),
    };
    println!(
        "{}: {} plant, {} loop: {:?} after {:.1} s simulated ({:.2} s wall, real-time factor {:.0}); \
         {} switching point(s), {} bracket repetition(s); {loss}",
        sc.name,
        m.plant.label(),
        m.loop_kind.label(),
        m.outcome,
        m.duration_s,
        wall,
        m.duration_s / wall.max(1e-9),
        m.switching_points,
        m.bracket_repetitions,
    );
    println!(
        "  start-goal error {:.4} m, {:.2}°; max deviation from x_P(s) {:.4} m, {:.2}°; \
         from the drawn path {:.4} m",
        m.goal_position_error_m,
        m.goal_angle_error_rad.to_degrees(),
        m.max_position_deviation_m,
        m.max_angle_deviation_rad.to_degrees(),
        m.max_path_distance_m,
    );
    println!(
        "  slip per wheel {:.2e} {:.2e} {:.2e} {:.2e} m; wrote {} rows to {}",
        m.slip_distance_m[0],
        m.slip_distance_m[1],
        m.slip_distance_m[2],
        m.slip_distance_m[3],
        rows.len(),
        args.out.display()
    );
    let goal_reached = m.goal_position_error_m <= sim.goal_tolerance_m
        && m.goal_angle_error_rad <= sim.goal_tolerance_deg.to_radians();
    println!(
        "  goal {}: {:.4} m and {:.2}° from it (tolerance {} m, {}°)",
        if goal_reached {
            "reached"
        } else {
            "not reached"
        },
        m.goal_position_error_m,
        m.goal_angle_error_rad.to_degrees(),
        sim.goal_tolerance_m,
        sim.goal_tolerance_deg,
    );
    if let Some(d) = m.max_ideal_deviation_m {
        println!("  open loop: largest distance from the simulator's sheet {d:.3e} m");
    }
    if let Some(s) = &result.physics_stats {
        let per_step = 1e6 * wall / s.steps.max(1) as f64;
        if s.pgs_sweeps > 0 {
            println!(
                "  physics (joint solver): {} steps, {per_step:.2} µs/step of the whole loop; re-solved \
                 {:.1} %, unsettled {}, PGS sweeps/step {:.0} (max {}), max |F|/μN {:.6}; re-solves: \
                 friction {}, drivetrain {}, convergence {}",
                s.steps,
                100.0 * s.resolved_steps as f64 / s.steps.max(1) as f64,
                s.unsettled_steps,
                s.iterations_per_step(),
                s.max_pgs_iterations,
                s.max_limit_ratio,
                s.friction_resolves,
                s.drivetrain_resolves,
                s.convergence_resolves,
            );
        } else {
            println!(
                "  physics (implicit solver): {} steps, {per_step:.2} µs/step of the whole loop; Newton \
                 iterations/step {:.2} (max {}), unconverged steps {}; highest limit-surface \
                 utilisation {:.3} (wheel {} at {:.3} s)",
                s.steps,
                s.iterations_per_step(),
                s.max_newton_iterations,
                s.unsettled_steps,
                s.max_utilisation,
                s.max_utilisation_wheel + 1,
                s.max_utilisation_time,
            );
        }
    }
    Ok(match failure_reason(&result) {
        None => {
            println!("  verdict: success (path completed, dual-differential drive kept)");
            ExitCode::SUCCESS
        }
        Some(why) => {
            eprintln!("{}: not a success ({:?}): {why}", sc.name, m.outcome);
            ExitCode::from(1)
        }
    })
}
