//! Where a trial's default steps part from its fixed-step reference: one drawn trial (batch seed
//! 1, as `cargo bench --bench step_accuracy` draws it) run with the scenario's own steps and at
//! fixed reference steps, both trajectories written, and the time-aligned difference of the true
//! poses printed at each camera frame where it first passes a decade, with both runs' controller
//! phase and events there.
//!
//! ```text
//! cargo run --release --example step_trace -- switch_r_closed_loop.toml 4
//! cargo run --release --example step_trace -- hexagon_closed_loop.toml 6 --out /tmp/trace
//! cargo run --release --example step_trace -- switch_r_closed_loop.toml 4 --step-error 3e-8
//! cargo run --release --example step_trace -- switch_r_closed_loop.toml 4 --perturb 1e-5
//! cargo run --release --example step_trace -- switch_r_closed_loop.toml 4 --perturb 1e-5 --step-error 1e-7
//! ```
//!
//! `--step-error B` sets all three local error bounds of the first run (`--tracking-error`,
//! `--escape-error` one of the closed loop's; `--near-slip-error B` and `--near-slip-utilisation U`
//! the bound while a patch is near its stick/slip boundary); `--own-dt S` runs it at fixed steps of S instead;
//! `--perturb D` moves its robot's start by D metres along the sheet's x axis (`--perturb-y D`
//! along y, `--perturb-theta-deg A` in θ_R), and alone (no bound) makes it the reference again
//! with its start moved; `--reference-dt S` the
//! reference's step (0.25 ms). After the table, where the two runs part (`sim::parting`: the frame
//! from which their poses stay 0.5 mm or 0.1° apart) and the largest difference over the second
//! before it. Files: `OUT_default.csv`, `OUT_reference.csv` (default `OUT`:
//! `results/step_trace/<scenario>_<trial>`).

use std::path::{Path, PathBuf};

use mobipulator::batch::draw_trial;
use mobipulator::batch::trials::trial_setup;
use mobipulator::files::csv_bytes;
use mobipulator::model::wrap_angle;
use mobipulator::plant::physics::StepKind;
use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{parting, run_trial, FramePoses, TrajectoryRow};

fn arg<T: std::str::FromStr>(args: &[String], name: &str) -> Option<T> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|s| {
            s.parse()
                .unwrap_or_else(|_| panic!("{name}: cannot read '{s}'"))
        })
}

fn run(sc: &Scenario, seed: u64) -> (Vec<TrajectoryRow>, String) {
    let mut rows = Vec::new();
    let summary = match run_trial(&trial_setup(sc, seed), |r| rows.push(r)) {
        Ok(r) => format!(
            "{:?} at {:.2} s, {} switching point(s), {} repetition(s), start–goal {:.2} mm {:.3}°, \
             {}",
            r.metrics.outcome,
            r.metrics.duration_s,
            r.summary.switching_points,
            r.summary.repetitions,
            r.metrics.goal_position_error_m * 1e3,
            r.metrics.goal_angle_error_rad.to_degrees(),
            r.physics_stats
                .map(|p| format!("{} steps", p.steps))
                .unwrap_or_default()
        ),
        Err(e) => format!("failed: {e}"),
    };
    (rows, summary)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let file = args.first().expect("a scenario file under scenarios/");
    let trial: usize = args
        .get(1)
        .and_then(|s| s.parse().ok())
        .expect("a trial index");
    let reference_dt: f64 = arg(&args, "--reference-dt").unwrap_or(0.25e-3);
    let bound: Option<f64> = arg(&args, "--step-error");
    let perturb: Option<f64> = arg(&args, "--perturb");
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(file);
    let template = Template::load(&path).expect("scenario");
    let (seed, sc, _) = draw_trial(&template, 1, trial);
    let sc = sc.expect("valid draw");
    let out: PathBuf = arg(&args, "--out").unwrap_or_else(|| {
        Path::new("results/step_trace").join(format!("{}_{trial}", file.trim_end_matches(".toml")))
    });
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).expect("output folder");
    }

    let reference = {
        let mut s = sc.clone();
        s.file.physics.dt_s = reference_dt;
        s.file.physics.implicit.step = StepKind::Fixed;
        s
    };
    let tracking: Option<f64> = arg(&args, "--tracking-error");
    let escape: Option<f64> = arg(&args, "--escape-error");
    let own_dt: Option<f64> = arg(&args, "--own-dt");
    let near_slip: Option<f64> = arg(&args, "--near-slip-error");
    let near_slip_utilisation: Option<f64> = arg(&args, "--near-slip-utilisation");
    // `--perturb-y D`, `--perturb-theta-deg A`: the start moved along the sheet's y axis or in θ_R.
    let perturb_y: Option<f64> = arg(&args, "--perturb-y");
    let perturb_theta: Option<f64> = arg(&args, "--perturb-theta-deg");
    let moved = perturb.is_some() || perturb_y.is_some() || perturb_theta.is_some();
    let bounds_given = bound.is_some()
        || tracking.is_some()
        || escape.is_some()
        || near_slip.is_some()
        || near_slip_utilisation.is_some();
    // A moved start alone moves the reference's start; with a bound it moves the adaptive run's.
    let mut own = if moved && !bounds_given {
        reference.clone()
    } else {
        sc.clone()
    };
    own.file.start.x_r += perturb.unwrap_or(0.0);
    own.file.start.y_r += perturb_y.unwrap_or(0.0);
    own.file.start.theta_r_deg += perturb_theta.unwrap_or(0.0);
    let implicit = &mut own.file.physics.implicit;
    if let Some(b) = bound {
        implicit.step_error_m = b;
        implicit.escape_step_error_m = b;
        implicit.closed_loop_step_error_m = b;
    }
    // `--tracking-error B` / `--escape-error B`: one of the two bounds alone.
    if let Some(b) = tracking {
        implicit.closed_loop_step_error_m = b;
    }
    if let Some(b) = escape {
        implicit.escape_step_error_m = b;
    }
    // `--near-slip-error B` / `--near-slip-utilisation U`: the bound near a stick/slip boundary.
    if let Some(b) = near_slip {
        implicit.near_slip_step_error_m = Some(b);
    }
    if let Some(u) = near_slip_utilisation {
        implicit.near_slip_utilisation = u;
    }
    // `--own-dt S`: the first run at fixed steps of S instead (two references against each other).
    if let Some(dt) = own_dt {
        own.file.physics.dt_s = dt;
        own.file.physics.implicit.step = StepKind::Fixed;
    }
    // `--reject`: steps with an event in them taken again shorter (`reject_event_steps`).
    if args.iter().any(|a| a == "--reject") {
        own.file.physics.implicit.reject_event_steps = true;
    }
    // `--max-duration S`: both runs cut at S seconds (`simulation.max_duration_s`), for steps
    // finer than 0.125 ms, which the step budget refuses over the default's longer limit.
    let mut reference = reference;
    if let Some(limit) = arg::<f64>(&args, "--max-duration") {
        own.file.simulation.max_duration_s = limit;
        reference.file.simulation.max_duration_s = limit;
    }
    let own = Scenario::rebuild(own).expect("valid scenario");
    let reference = Scenario::rebuild(reference).expect("valid scenario");
    let (a, sa) = run(&own, seed);
    let (b, sb) = run(&reference, seed);
    println!("default:   {sa}\nreference: {sb}");
    for (rows, tag) in [(&a, "default"), (&b, "reference")] {
        let p = PathBuf::from(format!("{}_{tag}.csv", out.display()));
        // Written whole, then renamed into place.
        let tmp = p.with_extension("csv.part");
        std::fs::write(&tmp, csv_bytes(rows).expect("rows")).expect("write");
        std::fs::rename(&tmp, &p).expect("rename");
        println!("wrote {}", p.display());
    }

    // Rows are camera frames at the same times in both runs (while both run), to a step.
    println!(
        "\n{:>8} {:>11} {:>11} {:>11} {:>11}  {:<16} {:<16} events (default | reference)",
        "t (s)", "|Δ x_P| m", "Δ θ_P °", "|Δ x_R| m", "Δ θ_R °", "phase def", "phase ref"
    );
    let mut decade = 1e-8;
    let mut last_phase = (String::new(), String::new());
    // Frames at the same time to 1 ms, as `sim::parting` pairs them: a fixed-step run's frames lie
    // up to one of its steps off the default's.
    let mut j = 0;
    for ra in &a {
        while j < b.len() && b[j].t < ra.t - 1e-3 {
            j += 1;
        }
        let Some(rb) = b.get(j).filter(|rb| (rb.t - ra.t).abs() <= 1e-3) else {
            if j >= b.len() {
                break;
            }
            continue;
        };
        j += 1;
        let dp = (ra.x_p - rb.x_p).hypot(ra.y_p - rb.y_p);
        let dr = (ra.x_r - rb.x_r).hypot(ra.y_r - rb.y_r);
        let dth = wrap_angle(ra.theta_p - rb.theta_p).to_degrees();
        let dthr = wrap_angle(ra.theta_r - rb.theta_r).to_degrees();
        let worst = dp.max(dr);
        let phases = (ra.phase.clone(), rb.phase.clone());
        let events = !ra.event.is_empty() || !rb.event.is_empty();
        if worst >= decade || phases != last_phase || events {
            while worst >= decade {
                decade *= 10.0;
            }
            println!(
                "{:>8.2} {:>11.3e} {:>+11.4} {:>11.3e} {:>+11.4}  {:<16} {:<16} {} | {}",
                ra.t, dp, dth, dr, dthr, ra.phase, rb.phase, ra.event, rb.event
            );
        }
        last_phase = phases;
    }
    let poses = |rows: &[TrajectoryRow]| rows.iter().map(FramePoses::from).collect::<Vec<_>>();
    // The issue's target: 0.5 mm and 0.1°; the second before the runs part.
    let p = parting(&poses(&a), &poses(&b), 0.5e-3, 0.1f64.to_radians(), 1.0);
    println!("\n{p} (apart: over 0.5 mm or 0.1°; the frames of the second before)");
}
