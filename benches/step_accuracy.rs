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
//! cargo bench --bench step_accuracy -- 20 --only "switch_r_closed_loop trial 4,hexagon_open_loop trial 17"
//! cargo bench --bench step_accuracy -- 20 --only closed --perturb 5e-5 --check-dt 0.000125
//! cargo bench --bench step_accuracy -- 20 --only closed --reject  # reject_event_steps on
//! cargo bench --bench step_accuracy -- 20 --only "switch_r_closed_loop trial 14" --cloud
//! cargo bench --bench step_accuracy -- 20 --only "switch_r_closed_loop trial 14" --cloud --cloud-scale 0.1
//! cargo bench --bench step_accuracy -- 20 --only switch_r_closed --tracking-error 1e-7
//! cargo bench --bench step_accuracy -- 20 --only "hexagon_open_loop trial 17" --reference-dt 0.000125 \
//!     --check-dt 0.0000625 --max-duration 300
//! ```
//!
//! Probes of the reference's own determinacy, each an extra column of differences from the
//! reference (starred where outside the target):
//! * `--perturb D`: the reference again with the robot's start moved by +D and by −D metres along
//!   the sheet's x axis (x_R ± D): how far two runs at the same fine steps drift apart from a
//!   difference of the size the default's steps leave;
//! * `--check-dt S`: the reference again at fixed steps of S (finer): whether the reference is
//!   converged;
//! * `--cloud`: for each case outside the target only, a cloud of six runs of the reference with
//!   the robot's start moved by the default's own size, ±D along the sheet's x and y axes and ±Θ
//!   in θ_R. D and Θ are measured on the case (`sim::parting`): where the two runs part (the
//!   camera frame from which their true poses stay more than 0.5 mm or 0.1° apart to the end: the
//!   sheet's centre and heading, the robot's position and heading on the sheet), or the first loss
//!   of drive if that comes first, the median difference of position and of heading over the
//!   frames within the target in the second before it. The cloud's spread (each metric's largest
//!   difference from the reference) is printed beside the default's difference. A start moved at
//!   the start can grow before the default's difference does: a probe apart from the reference
//!   before the default departs from it (is first apart, or loses its drive) is not of the
//!   default's size and does not count towards the verdict (it is named). `--cloud-scale F`
//!   moves the cloud's starts by F·D and F·Θ instead (e.g. 0.1: would a step control that left a
//!   tenth of the default's difference be held to the target there?).
//!
//! `--step-error B` sets the three local error bounds of the default run; `--tracking-error B` and
//! `--escape-error B` then set one of the closed loop's two (`closed_loop_step_error_m`,
//! `escape_step_error_m`); `--near-slip-error B` and `--near-slip-utilisation U` the bound while a
//! patch is near its stick/slip boundary (`near_slip_step_error_m`, `near_slip_utilisation`).
//!
//! `--damper shear_rate` runs every case with the O-ring damper on the bristles' shear rate
//! (`[physics.oring] damper`; `slip`, the default, otherwise).
//!
//! `--max-duration S` cuts every run at S seconds (`simulation.max_duration_s`): a reference finer
//! than 0.125 ms over the default limit (3 × the path's duration) is past the step budget.
//!
//! Each case ends with a verdict on its judged metrics other than the slip integrals: inside;
//! outside with the reference sensitive (with `--cloud`, a start moved by the default's own size
//! puts the reference outside on a metric where the default is outside; without it, a start moved
//! by ±D of `--perturb`); outside with the reference unconverged (the finer reference does); or
//! outside.
//!
//! Cases: the default hexagon on the physics plant in closed loop (perfect robot), then the first N
//! trials (batch seed 1) of `hexagon_closed_loop`, `hexagon_open_loop`, `switch_r_closed_loop` and
//! `switch_r_open_loop` (the realistic robot, drawn per trial). Verdicts against the issue's target: every
//! length within 0.5 mm, every angle within 0.1°, the same yes/no outcomes, reasons and counts; other
//! metrics (durations, slip rates) are shown without a verdict.

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;

use mobipulator::batch::trials::LoopTrial;
use mobipulator::batch::{draw_trial, TrialRunner, Value};
use mobipulator::plant::physics::{DamperForm, StepKind};
use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{parting, FramePoses, LoopKind, Parting, PlantKind, TrajectoryRow};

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

/// `sc` with the robot's start moved by `dx_m` and `dy_m` along the sheet's axes and by
/// `dtheta_rad` in heading; an error when the moved start is not a valid one.
fn with_start_moved(
    sc: &Scenario,
    dx_m: f64,
    dy_m: f64,
    dtheta_rad: f64,
) -> Result<Scenario, String> {
    let mut sc = sc.clone();
    sc.file.start.x_r += dx_m;
    sc.file.start.y_r += dy_m;
    sc.file.start.theta_r_deg += dtheta_rad.to_degrees();
    Scenario::rebuild(sc).map_err(|e| format!("{e:#}"))
}

/// The default run's local error bounds where the command line sets them.
#[derive(Clone, Copy)]
struct Bounds {
    /// All three (`--step-error`).
    all: Option<f64>,
    /// The closed loop's while it tracks (`--tracking-error`).
    tracking: Option<f64>,
    /// The closed loop's in switching-point motions (`--escape-error`).
    escape: Option<f64>,
    /// Near a stick/slip boundary (`--near-slip-error`).
    near_slip: Option<f64>,
    /// The utilisation from which a patch is near it (`--near-slip-utilisation`).
    near_slip_utilisation: Option<f64>,
}

impl Bounds {
    fn any(&self) -> bool {
        self.all.is_some()
            || self.tracking.is_some()
            || self.escape.is_some()
            || self.near_slip.is_some()
            || self.near_slip_utilisation.is_some()
    }

    /// `sc` with these bounds.
    fn apply(&self, sc: &Scenario) -> Scenario {
        let mut sc = sc.clone();
        let implicit = &mut sc.file.physics.implicit;
        if let Some(b) = self.all {
            implicit.step_error_m = b;
            implicit.escape_step_error_m = b;
            implicit.closed_loop_step_error_m = b;
        }
        if let Some(b) = self.tracking {
            implicit.closed_loop_step_error_m = b;
        }
        if let Some(b) = self.escape {
            implicit.escape_step_error_m = b;
        }
        if let Some(b) = self.near_slip {
            implicit.near_slip_step_error_m = Some(b);
        }
        if let Some(u) = self.near_slip_utilisation {
            implicit.near_slip_utilisation = u;
        }
        Scenario::rebuild(sc).expect("valid error bound")
    }
}

/// One trial's cells, its trajectory rows and its wall time (s).
fn timed(sc: &Scenario, seed: u64) -> (Result<Vec<Value>, String>, Vec<TrajectoryRow>, f64) {
    let t0 = Instant::now();
    let mut rows = Vec::new();
    let r = LoopTrial.run_observing(sc, seed, |row| rows.push(row));
    (r, rows, t0.elapsed().as_secs_f64())
}

/// How long before the runs part the default's own difference is taken (s): ten camera frames.
const BEFORE_PARTING_S: f64 = 1.0;

/// The flags that take a value (the value is not the trial count).
const VALUE_FLAGS: [&str; 11] = [
    "--max-duration",
    "--reference-dt",
    "--step-error",
    "--tracking-error",
    "--escape-error",
    "--near-slip-error",
    "--near-slip-utilisation",
    "--perturb",
    "--check-dt",
    "--only",
    "--cloud-scale",
];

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

/// The trial count: the first argument that is neither a flag nor a flag's value.
fn trial_count(args: &[String]) -> Option<usize> {
    let mut skip = false;
    for a in args {
        if std::mem::take(&mut skip) {
            continue;
        }
        if a.starts_with("--") {
            skip = VALUE_FLAGS.contains(&a.as_str());
            continue;
        }
        return Some(
            a.parse()
                .unwrap_or_else(|_| panic!("the trial count: a whole number, not '{a}'")),
        );
    }
    None
}

/// Whether `label` contains `text` where no digit follows it (`trial 1` is not `trial 14`).
fn label_matches(label: &str, text: &str) -> bool {
    label.match_indices(text).any(|(i, _)| {
        !label[i + text.len()..]
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_digit())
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

/// What a probe of the reference is.
#[derive(Clone, Copy, PartialEq, Eq)]
enum ProbeKind {
    /// The start moved by ±D of `--perturb` along x.
    Moved,
    /// The start moved by the default's own size (`--cloud`).
    Cloud,
    /// Finer fixed steps (`--check-dt`).
    Finer,
}

/// One probe of the reference's own determinacy: another run of it, and what it is.
struct Probe {
    kind: ProbeKind,
    /// Column heading.
    heading: String,
    /// The run's values, or why it did not go.
    values: Result<Vec<Value>, String>,
    /// The first camera frame at which its poses are apart from the reference's by more than the
    /// target (s), if any.
    apart_s: Option<f64>,
}

/// The frames' poses of `rows`.
fn poses(rows: &[TrajectoryRow]) -> Vec<FramePoses> {
    rows.iter().map(FramePoses::from).collect()
}

/// Where `a` and `b` part, against the issue's target.
fn part(a: &[FramePoses], b: &[FramePoses]) -> Parting {
    parting(
        a,
        b,
        LENGTH_TOLERANCE_M,
        ANGLE_TOLERANCE_RAD,
        BEFORE_PARTING_S,
    )
}

/// Runs each probe scenario (in parallel: each is one deterministic trial), each compared frame
/// by frame with the reference's poses.
fn run_probes(
    specs: Vec<(ProbeKind, String, Result<Scenario, String>)>,
    seed: u64,
    reference: &[FramePoses],
) -> Vec<Probe> {
    specs
        .into_par_iter()
        .map(|(kind, heading, sc)| {
            let mut rows = Vec::new();
            let values = sc.and_then(|sc| LoopTrial.run_observing(&sc, seed, |r| rows.push(r)));
            Probe {
                kind,
                heading,
                values,
                apart_s: part(&poses(&rows), reference).first_apart_s,
            }
        })
        .collect()
}

/// A trial's verdict against the target: inside, outside for a reason a probe shows, or outside.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Verdict {
    Inside,
    /// Outside; a moved start (the cloud of the default's own size with `--cloud`) puts the
    /// reference itself outside on one of those metrics.
    Sensitive,
    /// Outside; the finer reference differs from the reference by as much on one of them.
    Unconverged,
    Outside,
}

impl Verdict {
    fn label(self, cloud: bool) -> &'static str {
        match (self, cloud) {
            (Verdict::Inside, _) => "inside",
            (Verdict::Sensitive, true) => {
                "outside, reference sensitive (a start moved by the default's own size puts the \
                 reference outside too)"
            }
            (Verdict::Sensitive, false) => {
                "outside, reference sensitive (a moved start puts the reference outside too)"
            }
            (Verdict::Unconverged, _) => {
                "outside, reference unconverged (the finer reference is outside it too)"
            }
            (Verdict::Outside, _) => "outside",
        }
    }
}

/// |x − y| of two numbers (0 when both are NaN, infinite when one is); for other values 0 when
/// equal, else infinite.
fn distance(a: &Value, b: &Value) -> f64 {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x.is_nan() && y.is_nan() => 0.0,
        (Value::Number(x), Value::Number(y)) if x.is_nan() || y.is_nan() => f64::INFINITY,
        (Value::Number(x), Value::Number(y)) => (y - x).abs(),
        _ if a.field() == b.field() => 0.0,
        _ => f64::INFINITY,
    }
}

/// A difference in the unit its metric is judged in: mm, degrees, or the number itself.
fn shown(name: &str, d: f64) -> String {
    if d.is_infinite() {
        return "differs".into();
    }
    match judge(name) {
        Judge::Length => format!("{:.3} mm", d * 1e3),
        Judge::Angle => format!("{:.3}°", d.to_degrees()),
        _ => format!("{d}"),
    }
}

/// What one case found, for the summary at the end.
struct CaseVerdict {
    label: String,
    verdict: Verdict,
    /// The metrics outside, each with the default's difference and the cloud's spread.
    which: String,
    /// Where the runs part and the default's size before it, with `--cloud`.
    parting: Option<Parting>,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let trials = trial_count(&args).unwrap_or(3);
    let reference_dt: f64 =
        flag(&args, "--reference-dt", "a step length in seconds").unwrap_or(0.25e-3);
    let bounds = Bounds {
        all: flag(&args, "--step-error", "a local error bound in metres"),
        tracking: flag(&args, "--tracking-error", "a local error bound in metres"),
        escape: flag(&args, "--escape-error", "a local error bound in metres"),
        near_slip: flag(&args, "--near-slip-error", "a local error bound in metres"),
        near_slip_utilisation: flag(&args, "--near-slip-utilisation", "a utilisation (0–1)"),
    };
    let perturb: Option<f64> = flag(&args, "--perturb", "a distance in metres");
    let check_dt: Option<f64> = flag(&args, "--check-dt", "a step length in seconds");
    let reject = args.iter().any(|a| a == "--reject");
    let cloud = args.iter().any(|a| a == "--cloud");
    let cloud_scale: f64 = flag(&args, "--cloud-scale", "a factor").unwrap_or(1.0);
    assert!(
        cloud_scale.is_finite() && cloud_scale > 0.0,
        "--cloud-scale: a positive factor, not {cloud_scale}"
    );

    // `--only TEXT[,TEXT…]`: the cases whose label contains one of the TEXTs (e.g. `closed_loop`,
    // `switch_r_closed_loop trial 4,switch_r_closed_loop trial 14`).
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
    if let Some(texts) = only {
        cases.retain(|c| texts.split(',').any(|t| label_matches(&c.label, t)));
    }
    // `--max-duration S`: every run of every case cut at S seconds (`simulation.max_duration_s`),
    // so that a finer reference (`--reference-dt`, `--check-dt`) stays within the step budget.
    if let Some(limit) = flag::<f64>(&args, "--max-duration", "a duration in seconds") {
        for c in &mut cases {
            c.scenario.file.simulation.max_duration_s = limit;
            c.scenario = Scenario::rebuild(c.scenario.clone()).expect("valid duration");
        }
    }

    // `--damper slip|shear_rate`: every run of every case with that O-ring damper
    // (`[physics.oring] damper`).
    if let Some(i) = args.iter().position(|a| a == "--damper") {
        let damper = match args.get(i + 1).map(String::as_str) {
            Some("slip") => DamperForm::Slip,
            Some("shear_rate") => DamperForm::ShearRate,
            other => panic!("--damper: slip or shear_rate, not {other:?}"),
        };
        for c in &mut cases {
            c.scenario.file.physics.oring.damper = damper;
            c.scenario = Scenario::rebuild(c.scenario.clone()).expect("valid damper");
        }
    }

    let names: Vec<String> = LoopTrial.metrics().into_iter().map(|m| m.name).collect();
    let mut worst = vec![0.0_f64; names.len()];
    let mut failed = vec![0_usize; names.len()];
    let (mut wall_default, mut wall_reference) = (0.0, 0.0);
    let mut verdicts: Vec<CaseVerdict> = Vec::new();
    for case in &cases {
        let mut own = if bounds.any() {
            bounds.apply(&case.scenario)
        } else {
            case.scenario.clone()
        };
        if reject {
            own.file.physics.implicit.reject_event_steps = true;
            own = Scenario::rebuild(own).expect("valid");
        }
        let reference = with_step(&case.scenario, reference_dt);
        let (a, rows_a, ta) = timed(&own, case.seed);
        let (b, rows_b, tb) = timed(&reference, case.seed);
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
                verdicts.push(CaseVerdict {
                    label: case.label.clone(),
                    verdict: Verdict::Outside,
                    which: "a run failed".into(),
                    parting: None,
                });
                continue;
            }
        };
        let off = outside(&names, &a, &b);
        // The probes of the reference itself: its start moved by ±D, by the default's own size
        // (for a case outside), and finer fixed steps.
        let mut specs: Vec<(ProbeKind, String, Result<Scenario, String>)> = Vec::new();
        if let Some(d) = perturb {
            for sign in [1.0, -1.0] {
                specs.push((
                    ProbeKind::Moved,
                    format!("start {:+.0e}", sign * d),
                    with_start_moved(&case.scenario, sign * d, 0.0, 0.0)
                        .map(|sc| with_step(&sc, reference_dt)),
                ));
            }
        }
        let poses_b = poses(&rows_b);
        let parted = (cloud && !off.is_empty()).then(|| part(&poses(&rows_a), &poses_b));
        if let Some(p) = &parted {
            println!("  {p}");
            let (d, th) = (cloud_scale * p.position_m, cloud_scale * p.angle_rad);
            if cloud_scale != 1.0 {
                println!(
                    "  the cloud at {cloud_scale} × that: {:.2} µm, {:.5}°",
                    d * 1e6,
                    th.to_degrees()
                );
            }
            for (heading, dx, dy, dth) in [
                (format!("x {:+.1e}", d), d, 0.0, 0.0),
                (format!("x {:+.1e}", -d), -d, 0.0, 0.0),
                (format!("y {:+.1e}", d), 0.0, d, 0.0),
                (format!("y {:+.1e}", -d), 0.0, -d, 0.0),
                (format!("θ {:+.1e}°", th.to_degrees()), 0.0, 0.0, th),
                (format!("θ {:+.1e}°", -th.to_degrees()), 0.0, 0.0, -th),
            ] {
                specs.push((
                    ProbeKind::Cloud,
                    heading,
                    with_start_moved(&case.scenario, dx, dy, dth)
                        .map(|sc| with_step(&sc, reference_dt)),
                ));
            }
        }
        if let Some(dt) = check_dt {
            specs.push((
                ProbeKind::Finer,
                format!("fixed {:.4} ms", dt * 1e3),
                Ok(with_step(&case.scenario, dt)),
            ));
        }
        let probes = run_probes(specs, case.seed, &poses_b);
        // A cloud probe is of the default's size only while it stays as close to the reference:
        // one apart from it before the default departs (is first apart, or loses its drive) has
        // grown into a larger difference than the default's and does not count.
        let departure = parted.as_ref().and_then(Parting::departure_s);
        let fair = |p: &Probe| match (p.apart_s, departure) {
            (Some(t), Some(d)) => t >= d - 1e-6,
            (Some(_), None) => false,
            (None, _) => true,
        };
        for p in probes
            .iter()
            .filter(|p| p.kind == ProbeKind::Cloud && !fair(p))
        {
            println!(
                "  cloud probe {} apart from the reference at {:.2} s, before the default ({}): \
                 not counted",
                p.heading,
                p.apart_s.unwrap_or(f64::NAN),
                departure.map_or("never".into(), |d| format!("{d:.2} s"))
            );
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
                    Ok(v) => {
                        let (_, _, d, ok) = compare(name, &v[k], &b[k]);
                        format!("{d}{}", if ok == Some(false) { "*" } else { "" })
                    }
                    Err(_) => "failed".into(),
                };
                print!(" {cell:>14}");
            }
            println!();
        }
        for p in &probes {
            if let Err(e) = &p.values {
                println!("  probe {} did not run: {e}", p.heading);
            }
        }
        let probe_off = |p: &Probe| -> bool {
            p.values
                .as_ref()
                .is_ok_and(|v| outside(&names, v, &b).iter().any(|k| off.contains(k)))
        };
        let off_of = |kind: ProbeKind| {
            probes
                .iter()
                .filter(|p| p.kind == kind && (kind != ProbeKind::Cloud || fair(p)))
                .any(probe_off)
        };
        let verdict = if off.is_empty() {
            Verdict::Inside
        } else if off_of(if cloud {
            ProbeKind::Cloud
        } else {
            ProbeKind::Moved
        }) {
            Verdict::Sensitive
        } else if off_of(ProbeKind::Finer) {
            Verdict::Unconverged
        } else {
            Verdict::Outside
        };
        // Per metric outside: the default's difference and, with the cloud, the cloud's spread.
        let which: Vec<String> = off
            .iter()
            .map(|&k| {
                let name = names[k].as_str();
                let own = shown(name, distance(&a[k], &b[k]));
                let spread = |only_fair: bool| -> Option<f64> {
                    probes
                        .iter()
                        .filter(|p| p.kind == ProbeKind::Cloud && (!only_fair || fair(p)))
                        .filter_map(|p| p.values.as_ref().ok().map(|v| distance(&v[k], &b[k])))
                        .reduce(f64::max)
                };
                match (spread(false), spread(true)) {
                    (None, _) => format!("{name} ({own})"),
                    (Some(all), Some(f)) if all == f => {
                        format!("{name} ({own}; cloud {})", shown(name, all))
                    }
                    (Some(all), f) => format!(
                        "{name} ({own}; cloud {}, its probes that stay as close as the default {})",
                        shown(name, all),
                        f.map_or("none".into(), |f| shown(name, f))
                    ),
                }
            })
            .collect();
        println!("  verdict: {}", verdict.label(cloud));
        verdicts.push(CaseVerdict {
            label: case.label.clone(),
            verdict,
            which: which.join(", "),
            parting: parted,
        });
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
    if cloud && cloud_scale != 1.0 {
        println!(
            "  (the cloud's starts moved by {cloud_scale} × the default's size: \"own size\" below \
             means that)"
        );
    }
    for v in &verdicts {
        if v.verdict == Verdict::Inside {
            println!("  {}: inside", v.label);
            continue;
        }
        println!("  {}: {} — {}", v.label, v.verdict.label(cloud), v.which);
        if let Some(p) = &v.parting {
            println!("      {p}");
        }
    }
    for v in [
        Verdict::Inside,
        Verdict::Sensitive,
        Verdict::Unconverged,
        Verdict::Outside,
    ] {
        let n = verdicts.iter().filter(|w| w.verdict == v).count();
        println!("  {n:>3} {}", v.label(cloud));
    }
}
