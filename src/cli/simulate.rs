//! `mobipulator simulate [SCENARIO] [--plant kinematic|physics] [--loop open|closed] [--seed N]
//! [--stop-on-loss] [--out FILE]`: one trial, one trajectory CSV, its figures on stdout.
//!
//! Replay: `simulate --batch DIR --trial N` re-runs trial N of a batch from its `batch.toml` (the
//! resolved scenario content and seed) and checks that its `trials.csv` row comes out byte for byte;
//! `simulate SCENARIO --trial N [--batch-seed S]` runs trial N as `batch --seed S` would draw it.
//!
//! Exit codes (the verdict a script can trust): 0 success — the path completed with dual-differential
//! drive kept throughout, as `batch` counts `success`; 1 any other outcome (drive lost, stuck, timed
//! out, plant failed, stopped at the loss), with the outcome and its reason on stderr; 2 an error.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};

use crate::batch::trials::ReplayTrial;
use crate::batch::{
    columns, draw_trial, fingerprint, load_identity, load_template, trial_row, TrialWriter,
    HARNESS_VERSION,
};
use crate::control::Event;
use crate::files::{csv_bytes, write_atomically};
use crate::plant::physics::PhysicsStats;
use crate::scenario::sampling::Template;
use crate::scenario::Scenario;
use crate::sim::{loss_label, run_trial, LoopKind, Outcome, PlantKind, TrialResult};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Scenario TOML file; the built-in hexagon when left out.
    pub(crate) scenario: Option<PathBuf>,
    /// Where to write the trajectory CSV.
    #[arg(long, default_value = "results/trajectory.csv")]
    pub(crate) out: PathBuf,
    /// The plant; default: the scenario's `simulation.plant` (physics unless it says otherwise).
    #[arg(long, value_enum, conflicts_with = "trial")]
    pub(crate) plant: Option<PlantArg>,
    /// The loop; default: the scenario's `simulation.loop` (closed unless it says otherwise).
    #[arg(long = "loop", value_enum, conflicts_with = "trial")]
    pub(crate) loop_kind: Option<LoopArg>,
    /// The camera's noise seed; default: the scenario's `camera.seed`.
    #[arg(long, conflicts_with = "trial")]
    pub(crate) seed: Option<u64>,
    /// End the run at the first loss of dual-differential drive (the trajectory ends there).
    #[arg(long, conflicts_with = "trial")]
    pub(crate) stop_on_loss: bool,
    /// Run trial N as a batch draws it (a scenario with distributions, or `--batch DIR`).
    #[arg(long)]
    pub(crate) trial: Option<usize>,
    /// Replay trial N of this batch folder (its batch.toml); its trials.csv row must come out the same.
    #[arg(long, requires = "trial", conflicts_with = "scenario")]
    pub(crate) batch: Option<PathBuf>,
    /// With `SCENARIO --trial N`: the batch seed `batch --seed` would be given.
    #[arg(
        long,
        default_value_t = 1,
        requires = "trial",
        conflicts_with = "batch"
    )]
    pub(crate) batch_seed: u64,
}

/// `--plant`'s values, one per `sim::PlantKind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum PlantArg {
    /// The ideal no-slip model (the controller's own).
    Kinematic,
    /// The rapier2d contact-physics plant.
    Physics,
}

impl From<PlantArg> for PlantKind {
    fn from(p: PlantArg) -> Self {
        match p {
            PlantArg::Kinematic => PlantKind::Kinematic,
            PlantArg::Physics => PlantKind::Physics,
        }
    }
}

/// `--loop`'s values, one per `sim::LoopKind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum LoopArg {
    /// §6.1: ω(t) from the simulator, replayed without feedback; the camera only logs.
    Open,
    /// §6.2: camera feedback at every frame.
    Closed,
}

impl From<LoopArg> for LoopKind {
    fn from(l: LoopArg) -> Self {
        match l {
            LoopArg::Open => LoopKind::Open,
            LoopArg::Closed => LoopKind::Closed,
        }
    }
}

/// Why a finished trial is not a success, or `None` when it is (path completed, drive kept).
pub(crate) fn failure_reason(r: &TrialResult) -> Option<String> {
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
        Outcome::Stuck(failure) => {
            let last = r.summary.events.iter().rev().find_map(|(t, e)| match e {
                Event::EscapeFailed {
                    kind, repetitions, ..
                } => Some(format!(
                    "stuck at switching point {} at t = {t:.3} s after {repetitions} bracket \
                     repetition(s): {failure}",
                    kind.label()
                )),
                _ => None,
            });
            last.unwrap_or_else(|| format!("stuck: {failure}"))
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

/// Loads a plain scenario; one with distributions is an error that says how to run one of its trials,
/// and a distribution that is not valid is the error its template gives (the plain reading only
/// sees a table where a number belongs).
fn load_plain(path: Option<&PathBuf>) -> anyhow::Result<Scenario> {
    super::load_scenario(path).map_err(|e| {
        let drawn = path.map(|p| (p, Template::load(p)));
        match drawn {
            Some((p, Err(te))) => {
                anyhow::Error::new(te).context(format!("loading scenario '{}'", p.display()))
            }
            Some((p, Ok(t))) if !t.draws.is_empty() => {
                let mut keys: Vec<String> = t.draws.iter().take(3).map(|d| d.key.clone()).collect();
                if t.draws.len() > 3 {
                    keys.push(format!("{} more", t.draws.len() - 3));
                }
                anyhow::anyhow!(
                    "'{}' draws {} from distributions; a plain `simulate` runs fixed values. Run \
                     trial N as `batch` draws it with `simulate {} --trial N [--batch-seed S]`, or \
                     replay a batch's trial with `simulate --batch DIR --trial N`",
                    p.display(),
                    keys.join(", "),
                    p.display()
                )
            }
            _ => e,
        }
    })
}

pub(crate) fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Before running: the trajectory must not be written over what the run reads.
    // The batch's own files and its per-trial folders (loci, trajectories) are its record.
    let batch_files = args.batch.as_ref().map(|d| {
        let [loci, trajectories] = crate::batch::TRIAL_FOLDERS.map(|f| d.join(f));
        [
            d.join("trials.csv"),
            d.join("batch.toml"),
            d.join("summary.csv"),
            loci,
            trajectories,
        ]
    });
    let scenario_files = args
        .scenario
        .as_deref()
        .map(crate::scenario::include::files_read)
        .unwrap_or_default();
    let mut inputs: Vec<(&str, &std::path::Path)> = Vec::new();
    for (i, p) in scenario_files.iter().enumerate() {
        inputs.push((
            if i == 0 {
                "the scenario"
            } else {
                "a base of the scenario"
            },
            p,
        ));
    }
    for f in batch_files.iter().flatten() {
        inputs.push(("a file of the batch", f));
    }
    crate::files::refuse_overwriting_inputs("--out", &args.out, &inputs)?;
    if let Some(n) = args.trial {
        return replay(&args, n);
    }
    let sc = load_plain(args.scenario.as_ref())?;
    let sim = &sc.file.simulation;
    let mut setup = sc.trial(
        args.plant.map_or(sim.plant, PlantKind::from),
        args.loop_kind.map_or(sim.loop_kind, LoopKind::from),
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
    Ok(report(&sc, &result, rows.len(), wall, &args.out))
}

/// Trial `n` of a batch (`--batch DIR`) or of a scenario with distributions, run as `batch` runs it.
fn replay(args: &Args, n: usize) -> anyhow::Result<ExitCode> {
    let (template, seed) = match (&args.batch, &args.scenario) {
        (Some(dir), _) => {
            let meta = load_identity(dir)?;
            if n >= meta.trials {
                bail!(
                    "trial {n} is not in the batch in '{}': it has trials 0..{}",
                    dir.display(),
                    meta.trials.saturating_sub(1)
                );
            }
            if let Some(sh) = meta.shard.filter(|sh| !sh.holds(n)) {
                bail!(
                    "trial {n} is not in '{}': that folder is shard {sh} of the batch, holding the \
                     trials i with i mod {} = {}; trial {n} is in shard {}/{} (replay it from that \
                     shard's folder or from the merged batch)",
                    dir.display(),
                    sh.count,
                    sh.part - 1,
                    n % sh.count + 1,
                    sh.count
                );
            }
            // batch.toml records its content's fingerprint: content edited by hand is not the
            // batch's, and its rows would not come out.
            let hash = format!("{:016x}", fingerprint(meta.content.as_bytes()));
            if hash != meta.content_hash {
                bail!(
                    "'{}': the scenario content's fingerprint is {hash}, its content_hash says {}: \
                     the content is not what the batch ran (edited?)",
                    dir.join("batch.toml").display(),
                    if meta.content_hash.is_empty() {
                        "nothing"
                    } else {
                        &meta.content_hash
                    }
                );
            }
            let t = meta
                .template()
                .with_context(|| format!("the scenario recorded in '{}'", dir.display()))?;
            (t, meta.seed)
        }
        (None, Some(p)) => (load_template(p)?, args.batch_seed),
        (None, None) => bail!("--trial N needs a scenario file or --batch DIR"),
    };
    // The batch's row is read before the trial runs: a folder without a readable trials.csv is
    // refused at once, not after the run.
    let theirs = match &args.batch {
        Some(dir) => Some(batch_line(dir, n)?),
        None => None,
    };
    let runner = ReplayTrial::default();
    let started = std::time::Instant::now();
    let row = trial_row(&template, &runner, seed, n);
    let wall = started.elapsed().as_secs_f64();
    let line = TrialWriter::new(columns(&template, &runner)).row(&row);
    let (rows, result) = runner.take().unwrap_or_default();
    let (Some(result), Ok(sc)) = (result, draw_trial(&template, seed, n).1) else {
        bail!(
            "trial {n} (seed {}) did not run: {}",
            row.seed,
            row.failure.unwrap_or_default()
        );
    };
    write_atomically(&args.out, &csv_bytes(&rows)?)?;
    let code = report(&sc, &result, rows.len(), wall, &args.out);
    let line_text = String::from_utf8_lossy(&line);
    println!("  trials.csv row of trial {n}: {}", line_text.trim_end());
    if let (Some(dir), Some(theirs)) = (&args.batch, theirs) {
        match theirs {
            Some(theirs) if theirs == line => {
                println!("  equals the batch's row byte for byte")
            }
            Some(theirs) => {
                let meta = load_identity(dir)?;
                let harness = if meta.version == HARNESS_VERSION {
                    format!("the same harness, {HARNESS_VERSION}")
                } else {
                    format!(
                        "the batch ran on harness {}, this is {HARNESS_VERSION}",
                        if meta.version.is_empty() {
                            "(not recorded)"
                        } else {
                            &meta.version
                        }
                    )
                };
                eprintln!(
                    "replay of trial {n} does not reproduce the batch's row ({harness}){}:\n  \
                     batch:  {}\n  replay: {}",
                    differing_columns(dir, &theirs, &line)
                        .map(|d| format!("; they differ in {d}"))
                        .unwrap_or_default(),
                    String::from_utf8_lossy(&theirs).trim_end(),
                    line_text.trim_end()
                );
                return Ok(ExitCode::from(2));
            }
            None => println!(
                "  (the trials.csv in '{}' has no row of trial {n} to compare with)",
                dir.display()
            ),
        }
    }
    Ok(code)
}

/// The columns (by `dir/trials.csv`'s header) in which two of its rows differ, with both values:
/// `max_position_deviation_m (batch 0.0123, replay 0.0125), …`; `None` when the header or a row
/// cannot be read as CSV or no field differs.
fn differing_columns(dir: &Path, batch: &[u8], replay: &[u8]) -> Option<String> {
    let bytes = std::fs::read(dir.join("trials.csv")).ok()?;
    let header_end = bytes.iter().position(|b| *b == b'\n')?;
    let record = |line: &[u8]| -> Option<csv::StringRecord> {
        csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(line)
            .records()
            .next()?
            .ok()
    };
    let (header, a, b) = (
        record(&bytes[..header_end])?,
        record(batch)?,
        record(replay)?,
    );
    let d: Vec<String> = header
        .iter()
        .zip(a.iter().zip(b.iter()))
        .filter(|(_, (x, y))| x != y)
        .map(|(h, (x, y))| format!("{h} (batch {x}, replay {y})"))
        .collect();
    (!d.is_empty()).then(|| d.join(", "))
}

/// The bytes of trial `n`'s line in `dir/trials.csv`, line end included.
fn batch_line(dir: &Path, n: usize) -> anyhow::Result<Option<Vec<u8>>> {
    let path = dir.join("trials.csv");
    let bytes = std::fs::read(&path).with_context(|| format!("reading '{}'", path.display()))?;
    let want = format!(",{n},");
    Ok(bytes
        .split_inclusive(|b| *b == b'\n')
        .skip(1)
        .find(|l| {
            // The second field is the trial index; the first (the scenario's name) may be quoted.
            let mut rd = csv::ReaderBuilder::new().has_headers(false).from_reader(*l);
            rd.records()
                .next()
                .and_then(Result::ok)
                .is_some_and(|r| r.get(1) == Some(want.trim_matches(',')))
        })
        .map(<[u8]>::to_vec))
}

/// The step lengths of a physics run: how many, how long, the error bound, and what cut them short.
fn step_summary(sc: &Scenario, s: &PhysicsStats) -> String {
    let l = &s.step_lengths;
    let ms = |t: f64| format!("{:.3} ms", 1e3 * t);
    let mode = sc
        .file
        .physics
        .step_mode(sc.file.simulation.loop_kind == LoopKind::Closed);
    let c = &l.caps;
    // The steps planned under the near-slip bound, where a scenario sets one.
    let implicit = &sc.file.physics.implicit;
    let near_slip = if sc.file.physics.adaptive_steps() && implicit.near_slip_step_error_m.is_some()
    {
        format!(
            "; steps planned under the near-slip bound {}",
            l.near_slip_steps
        )
    } else {
        String::new()
    };
    format!(
        "steps ({mode}): {} steps, mean {} (shortest {}, longest {}), largest error estimate {:.1e} \
         m; steps cut short by a command change {}, steps after a stick/slip change {}, after an \
         edge crossing {}; each step's length set by the error estimate {}, the growth limit {}, \
         the longest step {}, a command change {}, an event or the start {}, an advance's end {}; \
         steps rejected and taken again shorter {} ({} for an event in them){near_slip}",
        s.steps,
        ms(l.time_s / s.steps.max(1) as f64),
        ms(l.shortest_s),
        ms(l.longest_s),
        l.max_error_m,
        l.command_cuts,
        l.stick_slip_cuts,
        l.edge_cuts,
        c.error,
        c.growth,
        c.longest,
        c.command,
        c.event,
        c.advance_end,
        l.rejected,
        l.rejected_for_event
    )
}

/// Prints a finished trial's figures and verdict; the exit code of the verdict.
fn report(sc: &Scenario, result: &TrialResult, n_rows: usize, wall: f64, out: &Path) -> ExitCode {
    let sim = &sc.file.simulation;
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
        "{}: {} plant, {} loop: {} after {:.1} s simulated ({:.2} s wall, real-time factor {:.0}); \
         {} switching point(s), {} bracket repetition(s); {loss}",
        sc.name,
        m.plant.label(),
        m.loop_kind.label(),
        match &m.outcome {
            Outcome::Stuck(f) => format!("Stuck ({f})"),
            other => format!("{other:?}"),
        },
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
        n_rows,
        out.display()
    );
    let goal_reached = m.goal_reached(sim.goal_tolerance_m, sim.goal_tolerance_deg.to_radians());
    println!(
        "  goal {}: {:.4} m and {:.2}° from it (tolerance {} m, {}°)",
        if goal_reached {
            "reached"
        } else if m.success {
            "not reached"
        } else {
            "not reached (the path did not complete)"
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
        println!("  {}", step_summary(sc, s));
    }
    match failure_reason(result) {
        None => {
            println!("  verdict: success (path completed, dual-differential drive kept)");
            ExitCode::SUCCESS
        }
        Some(why) => {
            eprintln!("{}: not a success ({:?}): {why}", sc.name, m.outcome);
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::ValueEnum;

    use super::*;

    /// Each command-line value names the kind it converts into, as the run's summary labels it.
    #[test]
    fn arg_values_are_the_kinds_labels() {
        for p in PlantArg::value_variants() {
            let name = p.to_possible_value().unwrap();
            assert_eq!(name.get_name(), PlantKind::from(*p).label());
        }
        for l in LoopArg::value_variants() {
            let name = l.to_possible_value().unwrap();
            assert_eq!(name.get_name(), LoopKind::from(*l).label());
        }
    }
}
