//! What sets the closed loop's tracking error on the calibrated robot: each candidate element varied
//! alone on the calibration's own closed-loop experiments (README, *The closed-loop gap: what moves
//! it*).
//!
//! The experiments are `scenarios/calibration.toml`'s `hexagon_closed_loop` (§6.2) and
//! `switch_r_closed_loop` (§6.3, the paper's §5.3 policy) at the calibrated point (the best row of
//! the fit on every experiment in `results/calibration/samples.csv`), with the calibration's seed and
//! trial count, so trial i draws the same robot for every value (common random numbers) and the row
//! "camera latency 0.05 s" is the calibration's own evaluation. Each row changes one element:
//!
//! - `latency`: the camera's delay from exposure to the controller (`camera.latency_s`);
//! - `period`: the camera's frame period (`camera.period_s`; the controller steps once per frame);
//! - `servo`: the wheels' velocity servo, both gains of `[[physics.drivetrain]]` scaled by one factor
//!   (the printed time constant is the slowest pole of the linear servo, J s² + (K_v k_p + b) s +
//!   K_v k_i = 0, without the contact);
//! - `gain`: K of §6.2 on (x_P, y_P, θ_P) (`controller.feedback_gain`, 1/s; the paper gives none),
//!   set through the calibration's own parameters `feedback_gain_position_per_s` and
//!   `feedback_gain_heading_per_s`;
//! - `bracket`: §5.3's δt, each half of a bracket repetition (`controller.bracket_dt_s`), and its
//!   threshold w (`controller.escape_clearance_m`), which set R's repetitions.
//!
//! Per value: of the hexagon, the trials that keep dual-differential drive, their largest and median
//! maximum deviation from the path and their largest angle deviation; of R, the tests with the sheet
//! at its goal (the paper's "successful", `goal_reached`), their median location error and bracket
//! repetitions and time.
//!
//! Of R also the tests' error where the escape completed (`escape_position_error_m`, §6.3's "resulting
//! error in the location of the paper", the figure the calibration fits) beside their error at the
//! path's end.
//!
//! `dt` (not among the defaults): R alone at δt = 1.7, 2, 2.5 and the calibrated point's δt, one line
//! per test of the calibrated robot — whether the sheet reached its goal, how the run ended (failure
//! class, loss of drive), where the sheet ended, its switching points and repetitions, the tracking
//! between an escape and the next switching point — and per δt the endings counted, on the
//! calibrated robot, with its camera's noise at the range's low end and off, and on the controller's
//! own model with and without that noise: what makes shorter δt lose tests.
//!
//! `escape` (not among the defaults): the loop during escapes (README, *What the 1.4 cm is*) — the
//! window of repetitions without progress (`controller.no_progress_repetitions`), §6.2's correction
//! on or held while escaping (`controller.escape_feedback`), repetitions placed from the measured
//! shape or from the model's prediction (`controller.escape_from_model`), and the calibration's R
//! closed loop at δt = 1.7 s: per row the hexagon's closed loop, R's endings, its tests at the goal
//! (repetitions, time, error where the escape completed and at the end) and the sheet's error change
//! over each repetition.
//!
//! `--row N` takes row N of `samples.csv` in place of the calibrated point.
//!
//! `cargo run --release --example closed_loop_gap -- [latency] [period] [servo] [gain] [bracket] [dt]
//! [escape] [--row N]` (all but `dt` and `escape` without arguments; `--trials N` caps the trials
//! per experiment). About 20 CPU-s a row.

/// Prints one line of output with every `NaN` (a median or range over no trial) shown as "–".
macro_rules! row {
    ($($arg:tt)*) => {
        println!("{}", dash_nan(&format!($($arg)*)))
    };
}

use std::path::Path;

use mobipulator::batch::trials::{metric_schema, trial_setup, LoopTrial};
use mobipulator::batch::{draw_trial, TrialRunner, Value};
use mobipulator::calibrate::evaluate::{calibrated_point, sample_point};
use mobipulator::calibrate::{Calibration, Parameter, SetAs};
use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run_trial, PlantKind};
use rayon::prelude::*;

/// One change to the calibrated robot.
#[derive(Debug, Clone, Copy)]
enum Change {
    Latency(f64),
    Period(f64),
    Servo(f64),
    Gain([f64; 3]),
    BracketHalf(f64),
    Threshold(f64),
    /// `controller.no_progress_repetitions`, whether the correction acts during escapes
    /// (`controller.escape_feedback`) and whether a repetition the model cannot place from the
    /// measured shape is placed from its own prediction (`controller.escape_from_model`).
    Escape {
        window: u32,
        feedback: bool,
        from_model: bool,
        /// δt of §5.3 in place of the point's (s).
        dt: Option<f64>,
    },
}

impl Change {
    fn label(&self) -> String {
        match self {
            Change::Latency(v) => format!("camera latency {v} s"),
            Change::Period(v) => format!("camera period {v} s ({:.0} Hz)", 1.0 / v),
            Change::Servo(f) => {
                let p = mobipulator::plant::physics::DrivetrainParams::default();
                format!(
                    "servo gains × {f} (slowest pole {:.0} ms)",
                    1e3 * slowest_pole_s(&p, *f)
                )
            }
            Change::Gain([x, y, t]) if x == y && y == t => format!("feedback gain K = {x} /s"),
            Change::Gain([x, _, t]) => {
                format!("feedback gain K = {x} /s on x_P, y_P and {t} /s on θ_P")
            }
            Change::BracketHalf(v) => format!("bracket half δt = {v} s"),
            Change::Threshold(v) => format!("threshold w = {} mm (from 3 mm)", 1e3 * v),
            Change::Escape {
                window,
                feedback,
                from_model,
                dt,
            } => format!(
                "window {window} repetitions, correction {} during escapes{}{}",
                if *feedback { "on" } else { "held" },
                if *from_model {
                    ", placed from the model's prediction"
                } else {
                    ""
                },
                dt.map_or(String::new(), |d| format!(", δt = {d} s"))
            ),
        }
    }

    /// The calibration's point `x` with this change in it (δt and w, added to the calibration's
    /// parameters in `main`).
    fn point(&self, cal: &Calibration, x: &[f64]) -> Vec<f64> {
        let mut x = x.to_vec();
        match *self {
            Change::BracketHalf(v) => x[parameter(cal, "bracket_dt_s")] = v,
            Change::Threshold(v) => x[parameter(cal, "escape_clearance_m")] = v,
            Change::Gain([gx, gy, gt]) => {
                assert_eq!(gx, gy, "one position gain on x_P and y_P");
                x[parameter(cal, "feedback_gain_position_per_s")] = gx;
                x[parameter(cal, "feedback_gain_heading_per_s")] = gt;
            }
            _ => {}
        }
        x
    }

    /// The drawn scenario with this change applied.
    fn apply(&self, sc: &mut Scenario) {
        match *self {
            Change::Latency(v) => sc.file.camera.latency_s = v,
            Change::Period(v) => sc.file.camera.period_s = v,
            Change::Servo(f) => {
                for d in &mut sc.file.physics.drivetrain {
                    d.servo_gain_v_s_per_rad *= f;
                    d.servo_integral_gain_v_per_rad *= f;
                }
            }
            Change::Escape {
                window,
                feedback,
                from_model,
                dt,
            } => {
                if let Some(d) = dt {
                    sc.file.controller.bracket_dt_s = d;
                }
                sc.file.controller.no_progress_repetitions = window;
                sc.file.controller.max_repetitions = sc.file.controller.max_repetitions.max(window);
                sc.file.controller.escape_feedback = feedback;
                sc.file.controller.escape_from_model = from_model;
            }
            Change::Gain(_) | Change::BracketHalf(_) | Change::Threshold(_) => {}
        }
    }
}

/// The slowest pole's time constant (s) of the default drivetrain's servo with both gains × `f`.
fn slowest_pole_s(p: &mobipulator::plant::physics::DrivetrainParams, f: f64) -> f64 {
    let j = p.spin_inertia_kg_m2 + p.gear_ratio * p.gear_ratio * p.rotor_inertia_kg_m2;
    let kv = p.stall_torque_nm / p.supply_voltage_v;
    let b = p.stall_torque_nm / p.no_load_speed_rad_s;
    let (c1, c0) = (
        kv * f * p.servo_gain_v_s_per_rad + b,
        kv * f * p.servo_integral_gain_v_per_rad,
    );
    // Roots of j s² + c1 s + c0: the real part of the slower one.
    let disc = c1 * c1 - 4.0 * j * c0;
    let re = if disc >= 0.0 {
        (c1 - disc.sqrt()) / (2.0 * j)
    } else {
        c1 / (2.0 * j)
    };
    1.0 / re
}

fn parameter(cal: &Calibration, name: &str) -> usize {
    cal.parameters
        .iter()
        .position(|p| p.name == name)
        .unwrap_or_else(|| panic!("scenarios/calibration.toml has no parameter {name}"))
}

/// One trial's cells, by column name.
struct Cells(Vec<Value>);

impl Cells {
    fn cell(&self, name: &str) -> &Value {
        let i = metric_schema().iter().position(|m| m.name == name);
        &self.0[i.expect(name)]
    }
    fn num(&self, name: &str) -> f64 {
        match self.cell(name) {
            Value::Number(v) => *v,
            _ => f64::NAN,
        }
    }
    fn label(&self, name: &str) -> String {
        match self.cell(name) {
            Value::Label(s) => s.clone(),
            _ => String::new(),
        }
    }
    fn flag(&self, name: &str) -> bool {
        matches!(self.cell(name), Value::Flag(true))
    }
}

/// A line with each `NaN` (a statistic over no trial) replaced by "–", and a range of two such by one.
fn dash_nan(line: &str) -> String {
    line.replace("NaN–NaN", "–").replace("NaN", "–")
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    0.5 * (v[(n - 1) / 2] + v[n / 2])
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

#[path = "common/args.rs"]
mod args;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cap = args::flag_value::<usize>(&args, "--trials")?;
    let want = |s: &str| {
        let named: Vec<&String> = args
            .iter()
            .filter(|a| {
                [
                    "latency", "period", "servo", "gain", "bracket", "dt", "escape",
                ]
                .contains(&a.as_str())
            })
            .collect();
        (named.is_empty() && s != "dt" && s != "escape") || named.iter().any(|a| *a == s)
    };
    let mut cal = Calibration::load(Path::new("scenarios/calibration.toml"), false)?;
    let samples = Path::new("results/calibration/samples.csv");
    let (row, mut x) = match args::flag_value::<usize>(&args, "--row")? {
        Some(n) => (n, sample_point(&cal, samples, n)?),
        None => calibrated_point(&cal, samples)?,
    };
    // §5.3's w (and δt, K where the calibration file does not fit them) set through the same
    // mechanism, at the controller's defaults unless a row changes them.
    for (name, key, default) in [
        ("bracket_dt_s", "controller.bracket_dt_s", 3.0),
        ("escape_clearance_m", "controller.escape_clearance_m", 0.003),
    ] {
        if cal.parameters.iter().any(|p| p.name == name) {
            continue;
        }
        cal.parameters.push(Parameter {
            name: name.into(),
            keys: vec![key.into()],
            set: SetAs::Value,
            low: 0.0,
            high: f64::MAX,
            source: "closed_loop_gap".into(),
            line: 0,
        });
        x.push(default);
    }
    let exp = |name: &str| {
        let k = cal
            .experiments
            .iter()
            .position(|e| e.name == name)
            .expect(name);
        let n = cap.map_or(cal.experiments[k].trials, |c| {
            c.min(cal.experiments[k].trials)
        });
        (k, n)
    };
    let (hex, n_hex) = exp("hexagon_closed_loop");
    let (r, n_r) = exp("switch_r_closed_loop");
    if want("dt") {
        let calibrated = x[parameter(&cal, "bracket_dt_s")];
        bracket_detail(&cal, &x, row, r, n_r, calibrated);
    }

    if want("escape") {
        // The last rows: the calibration's R closed loop at the δt the paper's 18 repetitions in
        // about a minute ask for (60 s / 36 halves), with the window at 5 and at the paper's 18.
        let changes: Vec<Change> = [
            (5, true, false, None),
            (18, true, false, None),
            (5, false, false, None),
            (5, true, true, None),
            (18, true, true, None),
            (5, false, true, None),
            (5, false, true, Some(1.7)),
            (18, false, true, Some(1.7)),
        ]
        .into_iter()
        .map(|(window, feedback, from_model, dt)| Change::Escape {
            window,
            feedback,
            from_model,
            dt,
        })
        .collect();
        escape_rows(&cal, &x, row, (hex, n_hex), (r, n_r), &changes);
    }

    let mut changes = Vec::new();
    if !["latency", "period", "servo", "gain", "bracket"]
        .iter()
        .any(|w| want(w))
    {
        return Ok(());
    }
    if want("latency") {
        changes.extend([0.0, 0.05, 0.1, 0.2, 0.3].map(Change::Latency));
    }
    if want("period") {
        changes.extend([0.05, 0.2].map(Change::Period));
    }
    if want("servo") {
        changes.extend([0.3, 0.1, 0.03].map(Change::Servo));
    }
    if want("gain") {
        changes.extend([0.1, 0.3, 3.0].map(|k| Change::Gain([k; 3])));
        // Position and heading gains apart: the paper's 4.6 cm and 4° ask for different ones.
        changes.extend([[0.1, 0.1, 0.3], [0.1, 0.1, 0.4]].map(Change::Gain));
    }
    if want("bracket") {
        changes.extend([1.0, 1.7, 2.0].map(Change::BracketHalf));
        changes.extend([0.0015, 0.006].map(Change::Threshold));
    }
    // Each change's two templates, then every (change, experiment, trial), run in parallel and
    // gathered in that order.
    let templates: Vec<[Template; 2]> = changes
        .iter()
        .map(|c| {
            let x = c.point(&cal, &x);
            [hex, r].map(|k| cal.template(k, &x).expect("a valid point"))
        })
        .collect();
    let jobs = trial_jobs(changes.len(), n_hex, n_r);
    let cells: Vec<Result<Cells, String>> = jobs
        .par_iter()
        .map(|&(c, is_hex, i)| {
            let t = &templates[c][usize::from(!is_hex)];
            let (seed, sc, _) = draw_trial(t, cal.seed, i);
            let mut sc = sc.map_err(|e| e.to_string())?;
            changes[c].apply(&mut sc);
            LoopTrial.run(&sc, seed).map(Cells)
        })
        .collect();

    row!(
        "calibrated point: row {row} of results/calibration/samples.csv; {n_hex} hexagon and {n_r} R \
         closed-loop trials a row, seed {}",
        cal.seed
    );
    println!();
    row!(
        "| change (one at a time) | hexagon: drive kept (the lost) | drive kept: max deviation, largest (median) | \
         drive kept: max angle deviation, largest | R: sheet at its goal | R: location error at the \
         path's end, median (range) | R: error where the escape completed, median (range) | R: \
         bracket repetitions, median | R: bracket time, median |"
    );
    row!("|---|---|---|---|---|---|---|---|---|");
    for (c, change) in changes.iter().enumerate() {
        let mine: Vec<(bool, usize, &Result<Cells, String>)> = jobs
            .iter()
            .zip(&cells)
            .filter(|((cc, _, _), _)| *cc == c)
            .map(|((_, h, i), r)| (*h, *i, r))
            .collect();
        let failed: Vec<&String> = mine
            .iter()
            .filter_map(|(_, _, r)| r.as_ref().err())
            .collect();
        let ok = |hex: bool| -> Vec<&Cells> {
            mine.iter()
                .filter(|(h, _, _)| *h == hex)
                .filter_map(|(_, _, r)| r.as_ref().ok())
                .collect()
        };
        let lost: Vec<String> = mine
            .iter()
            .filter(|(h, _, _)| *h)
            .filter_map(|(_, i, r)| r.as_ref().ok().map(|t| (i, t)))
            .filter(|(_, t)| t.flag("mode_lost"))
            .map(|(i, t)| {
                format!(
                    "trial {i}: {} at {:.0} s, {:.1} cm",
                    t.label("mode_lost_reason"),
                    t.num("mode_lost_time_s"),
                    100.0 * t.num("max_position_deviation_m")
                )
            })
            .collect();
        let (h, rr) = (ok(true), ok(false));
        let kept: Vec<&&Cells> = h.iter().filter(|t| !t.flag("mode_lost")).collect();
        let dev: Vec<f64> = kept
            .iter()
            .map(|t| t.num("max_position_deviation_m"))
            .collect();
        let ang: Vec<f64> = kept
            .iter()
            .map(|t| t.num("max_angle_deviation_rad").to_degrees())
            .collect();
        let at_goal: Vec<&&Cells> = rr.iter().filter(|t| t.flag("goal_reached")).collect();
        let loc: Vec<f64> = at_goal
            .iter()
            .map(|t| t.num("start_goal_position_error_m"))
            .collect();
        let escape: Vec<f64> = at_goal
            .iter()
            .map(|t| t.num("escape_position_error_m"))
            .filter(|v| v.is_finite())
            .collect();
        let reps: Vec<f64> = at_goal
            .iter()
            .map(|t| t.num("bracket_repetitions"))
            .collect();
        let bracket_s: Vec<f64> = at_goal
            .iter()
            .map(|t| t.num("bracket_duration_s"))
            .collect();
        let failed_note = if failed.is_empty() {
            String::new()
        } else {
            format!(" ({} trials failed: {})", failed.len(), failed[0])
        };
        row!(
            "| {}{failed_note} | {}/{} ({}) | {:.1} mm ({:.1} mm) | {:.1}° | {}/{} | {:.1} mm ({:.1}–{:.1} mm) | {:.1} mm ({:.1}–{:.1} mm) | {:.0} | {:.0} s |",
            change.label(),
            kept.len(),
            h.len(),
            lost.join("; "),
            1e3 * max(&dev),
            1e3 * median(dev.clone()),
            max(&ang),
            at_goal.len(),
            rr.len(),
            1e3 * median(loc.clone()),
            1e3 * loc.iter().copied().fold(f64::NAN, f64::min),
            1e3 * max(&loc),
            1e3 * median(escape.clone()),
            1e3 * escape.iter().copied().fold(f64::NAN, f64::min),
            1e3 * max(&escape),
            median(reps),
            median(bracket_s),
        );
    }
    Ok(())
}

/// How an R test ended, for the `dt` rows: at the goal, or why not.
fn ending(t: &Cells) -> String {
    if t.flag("goal_reached") {
        return "at the goal".into();
    }
    let lost = t.flag("mode_lost").then(|| {
        format!(
            "drive lost ({}, wheel {}, {:.0} s)",
            t.label("mode_lost_reason"),
            t.num("mode_lost_wheel"),
            t.num("mode_lost_time_s")
        )
    });
    let how = if t.flag("completed") {
        "path completed off the goal".to_string()
    } else {
        format!("not completed ({})", t.label("failure_class"))
    };
    match lost {
        Some(l) => format!("{how}; {l}"),
        None => how,
    }
}

/// What the `dt` rows keep of one R test: its cells, and from its trajectory's events the
/// tracking time from each escape to the next switching point and from the last escape to the end.
struct RTest {
    cells: Cells,
    /// Tracking between an escape and the next switching point (s), in order.
    tracking_s: Vec<f64>,
    /// Time from the last escape to the run's end (s).
    after_escape_s: Option<f64>,
}

fn r_test(sc: &Scenario, seed: u64) -> Result<RTest, String> {
    let cells = LoopTrial.run(sc, seed).map(Cells)?;
    let mut tracking_s = Vec::new();
    let (mut escape_t, mut end_t) = (None::<f64>, 0.0);
    let mut pending = false;
    run_trial(&trial_setup(sc, seed), |r| {
        end_t = r.t;
        for e in r.event.split(';') {
            if e.starts_with("switch_") {
                if let (true, Some(t)) = (pending, escape_t) {
                    tracking_s.push(r.t - t);
                }
                pending = false;
            } else if e.starts_with("escaped_") {
                escape_t = Some(r.t);
                pending = true;
            }
        }
    })
    .map_err(|e| e.to_string())?;
    Ok(RTest {
        cells,
        tracking_s,
        after_escape_s: escape_t.map(|t| end_t - t),
    })
}

/// One way of running R for the `dt` rows.
#[derive(Clone, Copy)]
enum Variant {
    /// The calibrated robot as fitted.
    Calibrated,
    /// Its camera's position noise at the low end of the calibrated range (`camera_noise_scale`
    /// 0.4).
    LowNoise,
    /// Its camera without noise (position and heading).
    NoNoise,
    /// The controller's own model (kinematic plant) behind the same camera.
    Ideal,
    /// The controller's own model behind a camera without noise.
    IdealNoNoise,
}

impl Variant {
    fn label(&self) -> &'static str {
        match self {
            Variant::Calibrated => "calibrated robot",
            Variant::LowNoise => "camera noise × 0.4 (the range's low end)",
            Variant::NoNoise => "camera without noise",
            Variant::Ideal => "the controller's own model (no slip), same camera",
            Variant::IdealNoNoise => "the controller's own model, camera without noise",
        }
    }
    fn point(&self, cal: &Calibration, x: &mut [f64]) {
        if let Variant::LowNoise = self {
            x[parameter(cal, "camera_noise_scale")] = 0.4;
        }
    }
    fn apply(&self, sc: &mut Scenario) {
        if matches!(self, Variant::NoNoise | Variant::IdealNoNoise) {
            sc.file.camera.position_noise_std_m = 0.0;
            sc.file.camera.angle_noise_std_rad = 0.0;
        }
        if matches!(self, Variant::Ideal | Variant::IdealNoNoise) {
            sc.file.simulation.plant = PlantKind::Kinematic;
        }
    }
}

/// The `dt` rows: R closed loop at several δt, one line per test of the calibrated robot and the
/// endings counted; the same with the camera's noise off and on the controller's own model.
fn bracket_detail(cal: &Calibration, x: &[f64], row: usize, r: usize, n_r: usize, calibrated: f64) {
    let mut dts = vec![1.7, 2.0, 2.5];
    if !dts.iter().any(|d: &f64| (d - calibrated).abs() < 1e-9) {
        dts.push(calibrated);
    }
    let variants = [
        Variant::Calibrated,
        Variant::LowNoise,
        Variant::NoNoise,
        Variant::Ideal,
        Variant::IdealNoNoise,
    ];
    let k = parameter(cal, "bracket_dt_s");
    let templates: Vec<Vec<Template>> = variants
        .iter()
        .map(|v| {
            dts.iter()
                .map(|dt| {
                    let mut x = x.to_vec();
                    x[k] = *dt;
                    v.point(cal, &mut x);
                    cal.template(r, &x).expect("a valid point")
                })
                .collect()
        })
        .collect();
    let jobs: Vec<(usize, usize, usize)> = (0..variants.len())
        .flat_map(|v| (0..dts.len()).flat_map(move |d| (0..n_r).map(move |i| (v, d, i))))
        .collect();
    let tests: Vec<Result<RTest, String>> = jobs
        .par_iter()
        .map(|&(v, d, i)| {
            let (seed, sc, _) = draw_trial(&templates[v][d], cal.seed, i);
            let mut sc = sc.map_err(|e| e.to_string())?;
            variants[v].apply(&mut sc);
            r_test(&sc, seed)
        })
        .collect();
    let of = |v: usize, d: usize| -> Vec<(usize, &Result<RTest, String>)> {
        jobs.iter()
            .zip(&tests)
            .filter(|((vv, dd, _), _)| *vv == v && *dd == d)
            .map(|((_, _, i), t)| (*i, t))
            .collect()
    };
    row!(
        "R closed loop (the paper's §5.3 policy) at the calibrated point (row {row}) with δt \
         changed; {n_r} tests, seed {}",
        cal.seed
    );
    for (d, dt) in dts.iter().enumerate() {
        println!();
        row!("δt = {dt:.2} s, the calibrated robot");
        row!(
            "| test | ending | goal error | escape error | switching points | repetitions | tracking from an escape to the next switching point, median | bracket time | last escape to the end |"
        );
        row!("|---|---|---|---|---|---|---|---|---|");
        for (i, t) in of(0, d) {
            match t {
                Err(e) => row!("| {i} | could not run: {e} | | | | | | | |"),
                Ok(t) => row!(
                    "| {i} | {} | {:.1} cm, {:.1}° | {:.1} cm | {:.0} | {:.0} | {:.2} s | {:.0} s | {} |",
                    ending(&t.cells),
                    100.0 * t.cells.num("start_goal_position_error_m"),
                    t.cells.num("start_goal_angle_error_rad").to_degrees(),
                    100.0 * t.cells.num("escape_position_error_m"),
                    t.cells.num("switching_points"),
                    t.cells.num("bracket_repetitions"),
                    median(t.tracking_s.clone()),
                    t.cells.num("bracket_duration_s"),
                    t.after_escape_s
                        .map_or("–".to_string(), |s| format!("{s:.1} s")),
                ),
            }
        }
    }
    println!();
    row!(
        "| variant | δt | at the goal | given up: no progress (drive lost too) | completed off the goal | other | repetitions a switching point, median | tracking from an escape to the next switching point, median | at the goal: switching points, repetitions, bracket time, last escape to the end (medians) | at the goal: escape error, goal error (medians) |"
    );
    row!("|---|---|---|---|---|---|---|---|---|---|");
    for (v, variant) in variants.iter().enumerate() {
        for (d, dt) in dts.iter().enumerate() {
            let ok: Vec<&RTest> = of(v, d)
                .into_iter()
                .filter_map(|(_, t)| t.as_ref().ok())
                .collect();
            let goal: Vec<&&RTest> = ok.iter().filter(|t| t.cells.flag("goal_reached")).collect();
            let rest: Vec<&&RTest> = ok
                .iter()
                .filter(|t| !t.cells.flag("goal_reached"))
                .collect();
            let stalled: Vec<&&RTest> = rest
                .iter()
                .copied()
                .filter(|t| {
                    !t.cells.flag("completed") && t.cells.label("failure_class") == "no_progress"
                })
                .collect();
            let stalled_lost = stalled.iter().filter(|t| t.cells.flag("mode_lost")).count();
            let off = rest.iter().filter(|t| t.cells.flag("completed")).count();
            let other = rest.len() - stalled.len() - off;
            let per_point: Vec<f64> = ok
                .iter()
                .filter(|t| t.cells.num("switching_points") > 0.0)
                .map(|t| t.cells.num("bracket_repetitions") / t.cells.num("switching_points"))
                .collect();
            let tracking: Vec<f64> = ok.iter().flat_map(|t| t.tracking_s.clone()).collect();
            let g = |name: &str| median(goal.iter().map(|t| t.cells.num(name)).collect());
            row!(
                "| {} | {dt:.2} s | {}/{} | {} ({stalled_lost}) | {off} | {other} | {:.1} | {:.2} s ({} gaps) | {:.0}, {:.0}, {:.0} s, {:.1} s | {:.1} cm, {:.1} cm |",
                variant.label(),
                goal.len(),
                ok.len(),
                stalled.len(),
                median(per_point),
                median(tracking.clone()),
                tracking.len(),
                g("switching_points"),
                g("bracket_repetitions"),
                g("bracket_duration_s"),
                median(goal.iter().filter_map(|t| t.after_escape_s).collect()),
                100.0 * g("escape_position_error_m"),
                100.0 * g("start_goal_position_error_m"),
            );
        }
    }
    println!();
}

/// One R test under a change, with the sheet's error against x_P(s) at the start and end of each
/// bracket repetition (true sheet centre, m).
struct EscapeTest {
    test: RTest,
    /// (error at the repetition's start, at its end) for every repetition that ended.
    repetitions: Vec<(f64, f64)>,
}

fn escape_test(sc: &Scenario, seed: u64) -> Result<EscapeTest, String> {
    let test = r_test(sc, seed)?;
    let mut repetitions = Vec::new();
    let mut open: Option<f64> = None;
    run_trial(&trial_setup(sc, seed), |r| {
        let e = (r.x_p - r.x_p_target).hypot(r.y_p - r.y_p_target);
        for ev in r.event.split(';') {
            let ends = ev.starts_with("repetition_")
                || ev.starts_with("escaped_")
                || ev.starts_with("stuck_")
                || ev.starts_with("sequence_");
            if ends {
                if let Some(e0) = open.take() {
                    repetitions.push((e0, e));
                }
            }
            if ev.starts_with("repetition_") || ev.starts_with("switch_") {
                open = Some(e);
            }
        }
    })
    .map_err(|e| e.to_string())?;
    Ok(EscapeTest { test, repetitions })
}

/// The `escape` rows: the stop after repetitions without progress and the correction during
/// escapes, on both closed-loop experiments, with R's endings and its per-repetition error.
fn escape_rows(
    cal: &Calibration,
    x: &[f64],
    row: usize,
    (hex, n_hex): (usize, usize),
    (r, n_r): (usize, usize),
    changes: &[Change],
) {
    let templates = [hex, r].map(|k| cal.template(k, x).expect("a valid point"));
    let jobs = trial_jobs(changes.len(), n_hex, n_r);
    type Out = Result<(Option<Cells>, Option<EscapeTest>), String>;
    let out: Vec<Out> = jobs
        .par_iter()
        .map(|&(c, is_hex, i)| {
            let (seed, sc, _) = draw_trial(&templates[usize::from(!is_hex)], cal.seed, i);
            let mut sc = sc.map_err(|e| e.to_string())?;
            changes[c].apply(&mut sc);
            if is_hex {
                LoopTrial.run(&sc, seed).map(|v| (Some(Cells(v)), None))
            } else {
                escape_test(&sc, seed).map(|t| (None, Some(t)))
            }
        })
        .collect();
    row!(
        "the escape's stop and correction at row {row} of results/calibration/samples.csv; \
         {n_hex} hexagon and {n_r} R closed-loop trials a row, seed {}",
        cal.seed
    );
    println!();
    row!(
        "| change | hexagon: drive kept | hexagon: max deviation, largest of all (of drive kept) | \
         hexagon: max angle deviation, largest of all (of drive kept) | R: at the goal | R: given up, no \
         progress (drive lost too) | R: completed off the goal | R at the goal: repetitions, median \
         (range) | R at the goal: bracket time, median | R at the goal: error where the escape \
         completed, median (range) | R at the goal: error at the end, median | R: sheet error change \
         per repetition, median (90 % of repetitions) | R: error at a repetition's end, median |"
    );
    row!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (c, change) in changes.iter().enumerate() {
        let mine: Vec<&Out> = jobs
            .iter()
            .zip(&out)
            .filter(|((cc, _, _), _)| *cc == c)
            .map(|(_, o)| o)
            .collect();
        let failed = mine.iter().filter(|o| o.is_err()).count();
        let h: Vec<&Cells> = mine
            .iter()
            .filter_map(|o| o.as_ref().ok().and_then(|(h, _)| h.as_ref()))
            .collect();
        let rr: Vec<&EscapeTest> = mine
            .iter()
            .filter_map(|o| o.as_ref().ok().and_then(|(_, t)| t.as_ref()))
            .collect();
        let kept: Vec<&&Cells> = h.iter().filter(|t| !t.flag("mode_lost")).collect();
        let dev = |v: &[&Cells]| {
            max(&v
                .iter()
                .map(|t| t.num("max_position_deviation_m"))
                .collect::<Vec<_>>())
        };
        let ang = |v: &[&Cells]| {
            max(&v
                .iter()
                .map(|t| t.num("max_angle_deviation_rad").to_degrees())
                .collect::<Vec<_>>())
        };
        let kept_c: Vec<&Cells> = kept.iter().map(|t| **t).collect();
        let goal: Vec<&&EscapeTest> = rr
            .iter()
            .filter(|t| t.test.cells.flag("goal_reached"))
            .collect();
        let stalled: Vec<&&EscapeTest> = rr
            .iter()
            .filter(|t| {
                !t.test.cells.flag("goal_reached")
                    && !t.test.cells.flag("completed")
                    && t.test.cells.label("failure_class") == "no_progress"
            })
            .collect();
        let stalled_lost = stalled
            .iter()
            .filter(|t| t.test.cells.flag("mode_lost"))
            .count();
        let off = rr
            .iter()
            .filter(|t| !t.test.cells.flag("goal_reached") && t.test.cells.flag("completed"))
            .count();
        let g = |name: &str| -> Vec<f64> {
            goal.iter()
                .map(|t| t.test.cells.num(name))
                .filter(|v| v.is_finite())
                .collect()
        };
        let lo = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::min);
        let (reps, esc) = (g("bracket_repetitions"), g("escape_position_error_m"));
        let mut growth: Vec<f64> = rr
            .iter()
            .flat_map(|t| t.repetitions.iter().map(|(a, b)| b - a))
            .collect();
        growth.sort_by(f64::total_cmp);
        let q = |p: f64| {
            if growth.is_empty() {
                f64::NAN
            } else {
                growth[((growth.len() - 1) as f64 * p).round() as usize]
            }
        };
        let ends: Vec<f64> = rr
            .iter()
            .flat_map(|t| t.repetitions.iter().map(|(_, b)| *b))
            .collect();
        let failed_note = if failed > 0 {
            format!(" ({failed} trials could not run)")
        } else {
            String::new()
        };
        row!(
            "| {}{failed_note} | {}/{} | {:.1} cm ({:.1} cm) | {:.1}° ({:.1}°) | {}/{} | {} ({stalled_lost}) | {off} | {:.0} ({:.0}–{:.0}) | {:.0} s | {:.1} mm ({:.1}–{:.1} mm) | {:.1} mm | {:+.2} mm ({:+.2} to {:+.2} mm; {} repetitions) | {:.1} mm |",
            change.label(),
            kept.len(),
            h.len(),
            100.0 * dev(&h),
            100.0 * dev(&kept_c),
            ang(&h),
            ang(&kept_c),
            goal.len(),
            rr.len(),
            stalled.len(),
            median(reps.clone()),
            lo(&reps),
            max(&reps),
            median(g("bracket_duration_s")),
            1e3 * median(esc.clone()),
            1e3 * lo(&esc),
            1e3 * max(&esc),
            1e3 * median(g("start_goal_position_error_m")),
            1e3 * q(0.5),
            1e3 * q(0.05),
            1e3 * q(0.95),
            growth.len(),
            1e3 * median(ends),
        );
    }
    println!();
    println!();
}

/// Every (change, hexagon or R, trial) of a table, the hexagon's trials of a change before its R's.
fn trial_jobs(changes: usize, n_hex: usize, n_r: usize) -> Vec<(usize, bool, usize)> {
    (0..changes)
        .flat_map(|c| {
            (0..n_hex)
                .map(move |i| (c, true, i))
                .chain((0..n_r).map(move |i| (c, false, i)))
        })
        .collect()
}
