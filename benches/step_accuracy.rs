//! The physics step's accuracy yardstick (issue 17 item 2): each trial run as a batch runs it, once
//! with the scenario's own steps (adaptive by default: 0.25–20 ms under the local error bounds of `[physics.implicit]`)
//! and once at fixed 0.25 ms reference steps, every `trials.csv` metric of both side by side with
//! their difference, and the wall time of each.
//!
//! ```text
//! cargo bench --bench step_accuracy            # 3 trials of each drawn scenario (about 2 min)
//! cargo bench --bench step_accuracy -- 20      # the issue's 20 trials
//! cargo bench --bench step_accuracy -- 2 --reference-dt 0.0005
//! cargo bench --bench step_accuracy -- 3 --step-error 3e-7   # the default run at another bound
//! cargo bench --bench step_accuracy -- 3 --only closed         # the cases whose label has "closed"
//! cargo bench --bench step_accuracy -- 20 --only closed --perturb 5e-5 --check-dt 0.000125
//! cargo bench --bench step_accuracy -- 20 --only closed --reject  # reject_event_steps on
//! ```
//!
//! Probes of the reference's own determinacy, each an extra column of differences from the
//! reference (starred where outside the target):
//! * `--perturb D`: the reference again with the robot's start moved by +D and by −D metres along
//!   the sheet's x axis (x_R ± D): how far two runs at the same fine steps drift apart from a
//!   difference of the size the default's steps leave;
//! * `--check-dt S`: the reference again at fixed steps of S (finer): whether the reference is
//!   converged.
//!
//! Each case ends with a verdict on its judged metrics other than the slip integrals: inside;
//! outside with the reference sensitive (a moved start puts the reference outside on a metric
//! where the default is outside); outside with the reference unconverged (the finer reference
//! does); or outside.
//!
//! Cases: the default hexagon on the physics plant in closed loop (perfect robot), then the first N
//! trials (batch seed 1) of `hexagon_closed_loop`, `hexagon_open_loop`, `switch_r_closed_loop` and
//! `switch_r_open_loop` (the realistic robot, drawn per trial). Verdicts against the issue's target: every
//! length within 0.5 mm, every angle within 0.1°, the same yes/no outcomes, reasons and counts; other
//! metrics (durations, slip rates) are shown without a verdict.

use std::path::Path;
use std::time::Instant;

use mobipulator::batch::trials::LoopTrial;
use mobipulator::batch::{draw_trial, TrialRunner, Value};
use mobipulator::plant::physics::StepKind;
use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{LoopKind, PlantKind};

/// The issue's accuracy target for lengths (m).
const LENGTH_TOLERANCE_M: f64 = 0.5e-3;
/// The issue's accuracy target for angles (rad): 0.1°.
const ANGLE_TOLERANCE_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;

/// How a metric's two values are judged.
#[derive(Clone, Copy, PartialEq)]
enum Judge {
    Length,
    Angle,
    Equal,
    Shown,
}

fn judge(name: &str) -> Judge {
    if name.ends_with("_rad") {
        Judge::Angle
    } else if name.ends_with("_m") {
        Judge::Length
    } else if matches!(
        name,
        "switching_points" | "bracket_repetitions" | "mode_lost_wheel" | "mode_lost_reason"
    ) {
        Judge::Equal
    } else if name.ends_with("_s") || name.ends_with("_m_s") {
        Judge::Shown
    } else {
        Judge::Equal
    }
}

/// One metric of one trial at both steps: its text, the difference when both are numbers, and
/// whether it is within the target (None: not judged).
fn compare(name: &str, a: &Value, b: &Value) -> (String, String, String, Option<bool>) {
    let (fa, fb) = (a.field(), b.field());
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let d = y - x;
            let both_nan = x.is_nan() && y.is_nan();
            let ok = match judge(name) {
                Judge::Length => Some(both_nan || d.abs() <= LENGTH_TOLERANCE_M),
                Judge::Angle => Some(both_nan || d.abs() <= ANGLE_TOLERANCE_RAD),
                Judge::Equal => Some(both_nan || x == y),
                Judge::Shown => None,
            };
            let diff = if both_nan {
                "—".into()
            } else {
                format!("{d:+.3e}")
            };
            (fa, fb, diff, ok)
        }
        _ => {
            let same = fa == fb;
            (
                fa,
                fb,
                if same { "=" } else { "differs" }.into(),
                Some(same),
            )
        }
    }
}

struct Case {
    label: String,
    scenario: Scenario,
    seed: u64,
}

fn drawn_cases(file: &str, trials: usize) -> Vec<Case> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(file);
    let template = Template::load(&path).expect("scenario");
    (0..trials)
        .map(|i| {
            let (seed, sc, _) = draw_trial(&template, 1, i);
            Case {
                label: format!("{} trial {i}", template.nominal.name),
                scenario: sc.expect("valid draw"),
                seed,
            }
        })
        .collect()
}

/// `sc` with fixed steps of `dt_s`.
fn with_step(sc: &Scenario, dt_s: f64) -> Scenario {
    let mut sc = sc.clone();
    sc.file.physics.dt_s = dt_s;
    sc.file.physics.implicit.step = StepKind::Fixed;
    Scenario::rebuild(sc).expect("valid step length")
}

/// `sc` with the robot's start moved by `dx_m` along the sheet's x axis.
fn with_start_moved(sc: &Scenario, dx_m: f64) -> Scenario {
    let mut sc = sc.clone();
    sc.file.start.x_r += dx_m;
    Scenario::rebuild(sc).expect("valid start")
}

/// `sc` with adaptive steps under the local error bound `bound_m`.
fn with_bound(sc: &Scenario, bound_m: f64) -> Scenario {
    let mut sc = sc.clone();
    sc.file.physics.implicit.step_error_m = bound_m;
    sc.file.physics.implicit.escape_step_error_m = bound_m;
    sc.file.physics.implicit.closed_loop_step_error_m = bound_m;
    Scenario::rebuild(sc).expect("valid error bound")
}

fn timed(sc: &Scenario, seed: u64) -> (Result<Vec<Value>, String>, f64) {
    let t0 = Instant::now();
    let r = LoopTrial.run(sc, seed);
    (r, t0.elapsed().as_secs_f64())
}

/// The value of `--name` after it, read as `T`.
fn flag<T: std::str::FromStr>(args: &[String], name: &str, what: &str) -> Option<T> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|s| {
            s.parse()
                .unwrap_or_else(|_| panic!("{name}: {what}, not '{s}'"))
        })
}

/// The judged metrics (not the slip integrals) on which `a` is outside the target of `b`.
fn outside(names: &[String], a: &[Value], b: &[Value]) -> Vec<usize> {
    names
        .iter()
        .enumerate()
        .filter(|(k, n)| {
            !n.starts_with("slip_wheel_") && compare(n, &a[*k], &b[*k]).3 == Some(false)
        })
        .map(|(k, _)| k)
        .collect()
}

/// One probe of the reference's own determinacy: another run of it, and what it is.
struct Probe {
    /// Column heading.
    heading: String,
    /// The runs' values, when the run went.
    values: Option<Vec<Value>>,
}

/// A trial's verdict against the target: inside, outside for a reason a probe shows, or outside.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Verdict {
    Inside,
    /// Outside; a start moved by ±D puts the reference itself outside on one of those metrics.
    Sensitive,
    /// Outside; the finer reference differs from the reference by as much on one of them.
    Unconverged,
    Outside,
}

impl Verdict {
    fn label(self) -> &'static str {
        match self {
            Verdict::Inside => "inside",
            Verdict::Sensitive => {
                "outside, reference sensitive (a moved start puts the reference outside too)"
            }
            Verdict::Unconverged => {
                "outside, reference unconverged (the finer reference is outside it too)"
            }
            Verdict::Outside => "outside",
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let trials: usize = args
        .iter()
        .filter(|a| !a.starts_with('-'))
        .find_map(|a| a.parse().ok())
        .unwrap_or(3);
    let reference_dt: f64 =
        flag(&args, "--reference-dt", "a step length in seconds").unwrap_or(0.25e-3);
    let bound: Option<f64> = flag(&args, "--step-error", "a local error bound in metres");
    let perturb: Option<f64> = flag(&args, "--perturb", "a distance in metres");
    let check_dt: Option<f64> = flag(&args, "--check-dt", "a step length in seconds");
    let reject = args.iter().any(|a| a == "--reject");

    // `--only TEXT`: the cases whose label contains TEXT (e.g. `closed_loop`).
    let only: Option<&String> = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1));
    let mut hexagon = Scenario::builtin_default();
    hexagon.file.simulation.plant = PlantKind::Physics;
    hexagon.file.simulation.loop_kind = LoopKind::Closed;
    hexagon.name = "hexagon (perfect robot, physics, closed loop)".into();
    let mut cases = vec![Case {
        label: hexagon.name.clone(),
        scenario: Scenario::rebuild(hexagon).expect("valid"),
        seed: 1,
    }];
    for file in [
        "hexagon_closed_loop.toml",
        "hexagon_open_loop.toml",
        "switch_r_closed_loop.toml",
        "switch_r_open_loop.toml",
    ] {
        cases.extend(drawn_cases(file, trials));
    }
    if let Some(text) = only {
        cases.retain(|c| c.label.contains(text.as_str()));
    }

    let names: Vec<String> = LoopTrial.metrics().into_iter().map(|m| m.name).collect();
    let mut worst = vec![0.0_f64; names.len()];
    let mut failed = vec![0_usize; names.len()];
    let (mut wall_default, mut wall_reference) = (0.0, 0.0);
    let mut verdicts: Vec<(String, Verdict, String)> = Vec::new();
    for case in &cases {
        let mut own = match bound {
            Some(b) => with_bound(&case.scenario, b),
            None => case.scenario.clone(),
        };
        if reject {
            own.file.physics.implicit.reject_event_steps = true;
            own = Scenario::rebuild(own).expect("valid");
        }
        let reference = with_step(&case.scenario, reference_dt);
        let (a, ta) = timed(&own, case.seed);
        let (b, tb) = timed(&reference, case.seed);
        wall_default += ta;
        wall_reference += tb;
        let mode = own
            .file
            .physics
            .step_mode(own.file.simulation.loop_kind == LoopKind::Closed);
        println!(
            "\n{}: {mode}{} in {ta:.2} s, fixed {:.2} ms reference in {tb:.2} s ({:.1}× the time)",
            case.label,
            if reject {
                ", rejecting event steps"
            } else {
                ""
            },
            reference_dt * 1e3,
            tb / ta
        );
        let (a, b) = match (a, b) {
            (Ok(a), Ok(b)) => (a, b),
            (a, b) => {
                println!(
                    "  a run failed: default {:?}, reference {:?}",
                    a.err(),
                    b.err()
                );
                verdicts.push((case.label.clone(), Verdict::Outside, "a run failed".into()));
                continue;
            }
        };
        // The probes of the reference itself: its start moved by ±D, and finer fixed steps.
        let mut probes: Vec<Probe> = Vec::new();
        if let Some(d) = perturb {
            for sign in [1.0, -1.0] {
                let moved = with_step(&with_start_moved(&case.scenario, sign * d), reference_dt);
                probes.push(Probe {
                    heading: format!("start {:+.0e}", sign * d),
                    values: LoopTrial.run(&moved, case.seed).ok(),
                });
            }
        }
        if let Some(dt) = check_dt {
            probes.push(Probe {
                heading: format!("fixed {:.4} ms", dt * 1e3),
                values: LoopTrial
                    .run(&with_step(&case.scenario, dt), case.seed)
                    .ok(),
            });
        }
        print!(
            "  {:<30} {:>24} {:>24} {:>11}  within",
            "metric", "default", "reference", "ref − def"
        );
        for p in &probes {
            print!(" {:>14}", p.heading);
        }
        println!();
        for (k, name) in names.iter().enumerate() {
            let (fa, fb, diff, ok) = compare(name, &a[k], &b[k]);
            if let (Value::Number(x), Value::Number(y)) = (&a[k], &b[k]) {
                if (y - x).is_finite() {
                    worst[k] = worst[k].max((y - x).abs());
                }
            }
            if ok == Some(false) {
                failed[k] += 1;
            }
            let verdict = match ok {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "",
            };
            print!("  {name:<30} {fa:>24} {fb:>24} {diff:>11}  {verdict:<6}");
            // Each probe's difference from the reference, starred where it is outside the target.
            for p in &probes {
                let cell = match &p.values {
                    Some(v) => {
                        let (_, _, d, ok) = compare(name, &v[k], &b[k]);
                        format!("{d}{}", if ok == Some(false) { "*" } else { "" })
                    }
                    None => "failed".into(),
                };
                print!(" {cell:>14}");
            }
            println!();
        }
        let off = outside(&names, &a, &b);
        let probe_off = |p: &Probe| -> bool {
            p.values
                .as_ref()
                .is_some_and(|v| outside(&names, v, &b).iter().any(|k| off.contains(k)))
        };
        let n_moved = if perturb.is_some() { 2 } else { 0 };
        let verdict = if off.is_empty() {
            Verdict::Inside
        } else if probes[..n_moved].iter().any(probe_off) {
            Verdict::Sensitive
        } else if probes[n_moved..].iter().any(probe_off) {
            Verdict::Unconverged
        } else {
            Verdict::Outside
        };
        let which: Vec<&str> = off.iter().map(|&k| names[k].as_str()).collect();
        println!("  verdict: {}", verdict.label());
        verdicts.push((case.label.clone(), verdict, which.join(" ")));
    }

    println!(
        "\nover {} cases: default step {wall_default:.1} s, reference {wall_reference:.1} s of wall time",
        cases.len()
    );
    println!("  {:<30} {:>12} {:>8}", "metric", "largest |Δ|", "outside");
    for (k, name) in names.iter().enumerate() {
        let target = match judge(name) {
            Judge::Length => "0.5 mm",
            Judge::Angle => "0.1°",
            Judge::Equal => "equal",
            Judge::Shown => "—",
        };
        println!(
            "  {name:<30} {:>12.3e} {:>8}  (target {target})",
            worst[k], failed[k]
        );
    }
    // The slip integrals ∫|slip speed| dt converge at the first order of the step (the O-ring's
    // damping, README): the default's 3 ms steps leave them 8–11 % from the 0.25 ms reference, so
    // they are counted apart from the pose metrics and the outcomes.
    let slip = |name: &str| name.starts_with("slip_wheel_");
    let outside_slip: usize = names
        .iter()
        .zip(&failed)
        .filter(|(n, _)| slip(n))
        .map(|(_, f)| f)
        .sum();
    let outside_count: usize = failed.iter().sum::<usize>() - outside_slip;
    println!(
        "{}; slip integrals (slip_wheel_*_m) outside 0.5 mm: {outside_slip}",
        if outside_count == 0 {
            "every other judged metric of every case is within the target".to_string()
        } else {
            format!("{outside_count} other metric value(s) outside the target")
        }
    );
    println!("\nper case (judged metrics other than the slip integrals):");
    for (label, v, which) in &verdicts {
        if *v == Verdict::Inside {
            println!("  {label}: inside");
        } else {
            println!("  {label}: {} — {which}", v.label());
        }
    }
    for v in [
        Verdict::Inside,
        Verdict::Sensitive,
        Verdict::Unconverged,
        Verdict::Outside,
    ] {
        let n = verdicts.iter().filter(|(_, w, _)| *w == v).count();
        println!("  {n:>3} {}", v.label());
    }
}
