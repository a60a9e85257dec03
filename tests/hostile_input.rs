//! Hostile scenario input against the binary: a committed corpus of bad files with the message each
//! must give, a draw that is not a number inside a batch, and a property test that generates
//! scenario files from the schema and mutates them (values out of range, non-finite, huge and tiny;
//! keys dropped, duplicated, misspelt; arrays lengthened and shortened; `base` chains and cycles).
//!
//! For every case: no panic (exit 101), no hang, and for what is invalid exit 2 with the file, the
//! line and column, and the key. `hostile_input_census` (ignored by default; `cargo test --release
//! --test hostile_input -- --ignored --nocapture`) runs many more cases and prints the counts the
//! README states.

use std::path::{Path, PathBuf};
use std::time::Duration;

use assert_cmd::Command;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestRunner};

fn bin() -> Command {
    Command::cargo_bin("mobipulator").expect("binary built")
}

/// A case that runs longer than this is a hang: the slowest valid generated case needs well under
/// a second (a 5 mm path, at most 5 s simulated).
const HANG_S: u64 = 60;

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad")
}

#[test]
fn every_file_of_the_bad_corpus_is_refused_with_its_message() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(corpus_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 30, "the corpus holds {} files", files.len());
    let out = tempfile::tempdir().unwrap();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let expected: Vec<&str> = text
            .lines()
            .filter_map(|l| l.strip_prefix("# expect: "))
            .collect();
        assert!(!expected.is_empty(), "{}: no `# expect:` line", f.display());
        let batch = text.lines().any(|l| l.trim() == "# command: batch");
        let target = out.path().join(f.file_stem().unwrap());
        let mut cmd = bin();
        cmd.current_dir(corpus_dir());
        let name = f.file_name().unwrap().to_str().unwrap();
        if batch {
            cmd.args(["batch", name, "--trials", "1", "--jobs", "1", "--out"]);
        } else {
            cmd.args(["simulate", name, "--plant", "kinematic", "--out"]);
        }
        let o = cmd
            .arg(&target)
            .timeout(Duration::from_secs(HANG_S))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {stderr}");
        for e in &expected {
            assert!(stderr.contains(e), "{name}: expected «{e}» in «{stderr}»");
        }
        assert!(
            !target.exists(),
            "{name}: nothing is written for a refused file"
        );
    }
}

#[test]
fn a_draw_that_is_not_a_number_fails_its_trial_and_the_batch_goes_on() {
    let d = tempfile::tempdir().unwrap();
    let sc = d.path().join("draw.toml");
    // The uniform's width overflows f64; robot.c is an ordinary draw beside it.
    std::fs::write(
        &sc,
        "name = \"draw\"\n[path]\nkind = \"waypoints\"\nwaypoints = [[0.0, 0.0, 0.0], [0.005, 0.0, 0.0]]\n\
         linear_speed_m_s = 0.01\n[robot]\nc = { normal = [0.012, 0.0005] }\n[controller]\n\
         feedback_gain = [{ uniform = [-1.7e308, 1.7e308] }, 1.0, 1.0]\n[simulation]\nplant = \"kinematic\"\n",
    )
    .unwrap();
    let out = d.path().join("out");
    bin()
        .args([
            "batch",
            sc.to_str().unwrap(),
            "--trials",
            "4",
            "--jobs",
            "2",
            "--out",
        ])
        .arg(&out)
        .timeout(Duration::from_secs(HANG_S))
        .assert()
        .success();
    let mut r = csv::Reader::from_path(out.join("trials.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), 4);
    for row in &rows {
        assert_eq!(&row[col("ok")], "false");
        let why = &row[col("failure")];
        assert!(
            why.contains("draw.toml:9:18")
                && why.contains("controller.feedback_gain[0]")
                && why.contains("overflows"),
            "{why}"
        );
        // The ordinary draw was still made and recorded.
        let c: f64 = row[col("robot.c")].parse().unwrap();
        assert!((c - 0.012).abs() < 0.01, "{c}");
    }
}

// ---------------------------------------------------------------------------------------------
// The generator.

/// One line `key = value` of a section; arrays keep their elements so one can be mutated.
#[derive(Debug, Clone)]
enum Value {
    Scalar(String),
    Array(Vec<String>),
}

impl Value {
    fn text(&self) -> String {
        match self {
            Value::Scalar(s) => s.clone(),
            Value::Array(v) => format!("[{}]", v.join(", ")),
        }
    }
}

#[derive(Debug, Clone)]
struct Section {
    /// `[robot]`, `[[physics.wheels]]`; `None` for the top-level keys.
    header: Option<String>,
    lines: Vec<(String, Value)>,
}

fn sc(header: Option<&str>, lines: &[(&str, &str)]) -> Section {
    Section {
        header: header.map(String::from),
        lines: lines
            .iter()
            .map(|(k, v)| {
                let v = if let Some(inner) = v.strip_prefix('[').and_then(|x| x.strip_suffix(']')) {
                    if inner.starts_with('[') {
                        Value::Scalar(v.to_string())
                    } else {
                        Value::Array(inner.split(", ").map(String::from).collect())
                    }
                } else {
                    Value::Scalar(v.to_string())
                };
                (k.to_string(), v)
            })
            .collect(),
    }
}

/// A valid scenario that runs in milliseconds: a 5 mm push of the sheet, at most 5 s simulated.
fn valid_document(physics_plant: bool) -> Vec<Section> {
    let plant = if physics_plant {
        "\"physics\""
    } else {
        "\"kinematic\""
    };
    let mut doc = vec![
        sc(None, &[("name", "\"hostile\"")]),
        sc(
            Some("[path]"),
            &[
                ("kind", "\"waypoints\""),
                ("waypoints", "[[0.0, 0.0, 0.0], [0.005, 0.0, 0.0]]"),
                ("linear_speed_m_s", "0.01"),
                ("angular_speed_deg_s", "9.0"),
            ],
        ),
        sc(
            Some("[robot]"),
            &[
                ("a", "0.03"),
                ("b", "0.03"),
                ("c", "0.012"),
                ("patch_half_length", "0.002"),
                ("patch_half_width", "0.002"),
            ],
        ),
        sc(
            Some("[sheet]"),
            &[("width", "0.2159"), ("height", "0.2794")],
        ),
        sc(
            Some("[start]"),
            &[
                ("x_r", "-0.10795"),
                ("y_r", "-0.055"),
                ("theta_r_deg", "-5.0"),
                ("auto_controller_runs", "8"),
            ],
        ),
        sc(
            Some("[controller]"),
            &[
                ("alpha_gain", "300.0"),
                ("control_period_s", "0.05"),
                ("lookahead_s", "3.0"),
                ("lookahead_step_s", "0.05"),
                ("lookahead_max_step_s", "0.05"),
                ("switch_length_m", "0.002"),
                ("escape_clearance_m", "0.003"),
                ("bracket_dt_s", "3.0"),
                ("end_margin_m", "0.0005"),
                ("end_margin_fraction", "0.2"),
                ("max_repetitions", "50"),
                ("probe_repetitions", "2"),
                ("feedback_gain", "[1.0, 1.0, 1.0]"),
            ],
        ),
        sc(
            Some("[simulation]"),
            &[
                ("plant", plant),
                ("loop", "\"closed\""),
                ("kinematic_step_s", "0.005"),
                ("max_duration_s", "5.0"),
                ("goal_tolerance_m", "0.02"),
                ("goal_tolerance_deg", "5.0"),
            ],
        ),
        sc(
            Some("[camera]"),
            &[
                ("period_s", "0.1"),
                ("latency_s", "0.05"),
                ("position_noise_std_m", "0.0005"),
                ("angle_noise_std_rad", "0.003"),
            ],
        ),
        sc(
            Some("[physics]"),
            &[
                ("dt_s", "0.001"),
                ("paper_mass_kg", "0.0045"),
                ("robot_mass_kg", "0.3"),
                ("gravity_m_s2", "9.81"),
                ("weight_share", "[0.25, 0.25, 0.25, 0.25]"),
                ("stick_speed_m_s", "0.0001"),
                ("hand_slip_threshold_m_s", "0.001"),
                ("hand_slip_duration_s", "0.1"),
            ],
        ),
        sc(
            Some("[physics.ring_on_desk]"),
            &[("mu_static", "0.9"), ("mu_kinetic", "0.7")],
        ),
        sc(
            Some("[physics.oring]"),
            &[("shore_a_hardness", "70.0"), ("cross_section_m", "0.00178")],
        ),
        sc(
            Some("[physics.loads]"),
            &[
                ("sheet_thickness_m", "0.0001"),
                ("chassis_twist_stiffness_n_per_m", "12000.0"),
            ],
        ),
        sc(
            Some("[physics.implicit]"),
            &[
                ("newton_tolerance_m_s", "1e-8"),
                ("rigidity_per_s", "1e9"),
                ("newton_max_iterations", "50"),
                ("min_dt_s", "0.00025"),
                ("max_dt_s", "0.02"),
                ("step_error_m", "1e-7"),
                ("escape_step_error_m", "3e-7"),
                ("closed_loop_step_error_m", "1e-5"),
                ("near_slip_step_error_m", "1e-7"),
                ("near_slip_utilisation", "0.9"),
            ],
        ),
        sc(
            Some("[physics.joints]"),
            &[
                ("pgs_iterations", "100"),
                ("rigidity_per_s", "1e7"),
                ("slip_force_tolerance_n", "0.0001"),
            ],
        ),
    ];
    for _ in 0..4 {
        doc.push(sc(
            Some("[[physics.wheels]]"),
            &[
                ("radius_offset_m", "0.0"),
                ("axle_yaw_rad", "0.0"),
                ("position_offset_m", "[0.0, 0.0]"),
            ],
        ));
    }
    for _ in 0..4 {
        doc.push(sc(
            Some("[[physics.drivetrain]]"),
            &[
                ("spin_inertia_kg_m2", "2e-7"),
                ("rotor_inertia_kg_m2", "1e-8"),
                ("gear_ratio", "100.0"),
                ("stall_torque_nm", "0.216"),
                ("no_load_speed_rad_s", "33.5"),
                ("supply_voltage_v", "6.0"),
                ("electrical_time_constant_s", "5e-4"),
                ("servo_gain_v_s_per_rad", "0.38"),
                ("servo_integral_gain_v_per_rad", "28.0"),
                ("threshold_torque_nm", "0.002"),
            ],
        ));
    }
    doc
}

/// A number the schema bounds: the section it stands in (the `nth` of that header), its key, the
/// array element when it is one, and its range as the scenario documents it.
struct Bounded {
    header: &'static str,
    nth: usize,
    key: &'static str,
    element: Option<usize>,
    min: f64,
    max: f64,
    int: bool,
}

const fn f(header: &'static str, key: &'static str, min: f64, max: f64) -> Bounded {
    Bounded {
        header,
        nth: 0,
        key,
        element: None,
        min,
        max,
        int: false,
    }
}

const fn nth(header: &'static str, nth: usize, key: &'static str, min: f64, max: f64) -> Bounded {
    Bounded {
        nth,
        ..f(header, key, min, max)
    }
}

const fn el(
    header: &'static str,
    key: &'static str,
    element: usize,
    min: f64,
    max: f64,
) -> Bounded {
    Bounded {
        element: Some(element),
        ..f(header, key, min, max)
    }
}

const fn int(header: &'static str, key: &'static str, min: f64, max: f64) -> Bounded {
    Bounded {
        int: true,
        ..f(header, key, min, max)
    }
}

const YAW: f64 = std::f64::consts::FRAC_PI_4;

const SCHEMA: &[Bounded] = &[
    f("[path]", "linear_speed_m_s", 1e-4, 1.0),
    f("[path]", "angular_speed_deg_s", 0.1, 360.0),
    f("[robot]", "a", 1e-4, 10.0),
    f("[robot]", "b", 1e-4, 10.0),
    f("[robot]", "c", 1e-4, 10.0),
    f("[robot]", "patch_half_length", 0.0, 10.0),
    f("[robot]", "patch_half_width", 0.0, 10.0),
    f("[sheet]", "width", 0.01, 2.0),
    f("[sheet]", "height", 0.01, 2.0),
    f("[start]", "x_r", -10.0, 10.0),
    f("[start]", "y_r", -10.0, 10.0),
    f("[start]", "theta_r_deg", -720.0, 720.0),
    int("[start]", "auto_controller_runs", 0.0, 64.0),
    f("[controller]", "alpha_gain", 0.01, 1e5),
    f("[controller]", "control_period_s", 1e-3, 10.0),
    f("[controller]", "lookahead_s", 0.05, 600.0),
    f("[controller]", "lookahead_step_s", 1e-4, 1.0),
    f("[controller]", "lookahead_max_step_s", 1e-4, 1.0),
    f("[controller]", "switch_length_m", 0.0, 1.0),
    f("[controller]", "escape_clearance_m", 1e-6, 1.0),
    f("[controller]", "bracket_dt_s", 1e-3, 600.0),
    f("[controller]", "end_margin_m", 0.0, 1.0),
    f("[controller]", "end_margin_fraction", 0.0, 0.5),
    int("[controller]", "max_repetitions", 1.0, 10_000.0),
    int("[controller]", "probe_repetitions", 0.0, 100.0),
    el("[controller]", "feedback_gain", 0, 0.0, 100.0),
    el("[controller]", "feedback_gain", 2, 0.0, 100.0),
    f("[simulation]", "kinematic_step_s", 1e-5, 1.0),
    f("[simulation]", "max_duration_s", 0.0, 1e5),
    f("[simulation]", "goal_tolerance_m", 1e-6, 10.0),
    f("[simulation]", "goal_tolerance_deg", 1e-6, 180.0),
    f("[camera]", "period_s", 1e-3, 10.0),
    f("[camera]", "latency_s", 0.0, 10.0),
    f("[camera]", "position_noise_std_m", 0.0, 0.1),
    f("[camera]", "angle_noise_std_rad", 0.0, 1.0),
    f("[physics]", "dt_s", 1e-5, 1e-2),
    f("[physics]", "paper_mass_kg", 1e-4, 1.0),
    f("[physics]", "robot_mass_kg", 1e-2, 100.0),
    f("[physics]", "gravity_m_s2", 0.0, 100.0),
    el("[physics]", "weight_share", 1, 0.0, 1.0),
    f("[physics]", "stick_speed_m_s", 1e-9, 0.1),
    f("[physics]", "hand_slip_threshold_m_s", 1e-6, 1.0),
    f("[physics]", "hand_slip_duration_s", 0.0, 100.0),
    f("[physics.ring_on_desk]", "mu_static", 0.0, 5.0),
    f("[physics.ring_on_desk]", "mu_kinetic", 0.0, 5.0),
    nth("[[physics.wheels]]", 0, "radius_offset_m", -0.01, 0.01),
    nth("[[physics.wheels]]", 1, "axle_yaw_rad", -YAW, YAW),
    Bounded {
        nth: 3,
        ..el("[[physics.wheels]]", "position_offset_m", 1, -0.01, 0.01)
    },
    nth(
        "[[physics.drivetrain]]",
        2,
        "spin_inertia_kg_m2",
        1e-10,
        1e-2,
    ),
    nth(
        "[[physics.drivetrain]]",
        0,
        "servo_gain_v_s_per_rad",
        1e-6,
        1e3,
    ),
    nth("[[physics.drivetrain]]", 3, "stall_torque_nm", 1e-4, 10.0),
    nth("[[physics.drivetrain]]", 1, "gear_ratio", 1.0, 1e4),
    nth("[physics.oring]", 0, "shore_a_hardness", 30.0, 90.0),
    nth("[physics.oring]", 0, "cross_section_m", 1e-4, 0.02),
    nth("[physics.loads]", 0, "sheet_thickness_m", 0.0, 5e-3),
    f("[physics.implicit]", "newton_tolerance_m_s", 1e-15, 1e-3),
    f("[physics.implicit]", "rigidity_per_s", 1e3, 1e13),
    int("[physics.implicit]", "newton_max_iterations", 1.0, 1e4),
    f("[physics.implicit]", "min_dt_s", 1e-5, 1e-2),
    f("[physics.implicit]", "max_dt_s", 2.5e-4, 0.1),
    f("[physics.implicit]", "step_error_m", 1e-12, 1e-3),
    f("[physics.implicit]", "escape_step_error_m", 1e-12, 1e-3),
    f(
        "[physics.implicit]",
        "closed_loop_step_error_m",
        1e-12,
        1e-3,
    ),
    f("[physics.implicit]", "near_slip_step_error_m", 1e-12, 1e-3),
    f("[physics.implicit]", "near_slip_utilisation", 0.5, 1.0),
    int("[physics.joints]", "pgs_iterations", 1.0, 1e3),
    f("[physics.joints]", "rigidity_per_s", 1e2, 1e12),
    f("[physics.joints]", "slip_force_tolerance_n", 0.0, 10.0),
    nth(
        "[physics.loads]",
        0,
        "chassis_twist_stiffness_n_per_m",
        10.0,
        1e12,
    ),
    nth(
        "[[physics.drivetrain]]",
        2,
        "electrical_time_constant_s",
        0.0,
        1.0,
    ),
    nth(
        "[[physics.drivetrain]]",
        1,
        "threshold_torque_nm",
        0.0,
        10.0,
    ),
];

/// The arrays with a fixed length: (header, nth, key).
const FIXED_ARRAYS: &[(&str, usize, &str)] = &[
    ("[controller]", 0, "feedback_gain"),
    ("[physics]", 0, "weight_share"),
    ("[[physics.wheels]]", 2, "position_offset_m"),
];

/// What a case does to the valid document.
#[derive(Debug, Clone)]
enum Mutation {
    /// Sets a bounded number; `pick` chooses the kind of value.
    Set {
        key: usize,
        pick: u8,
        fraction: f64,
    },
    Drop {
        line: usize,
    },
    Duplicate {
        line: usize,
    },
    Misspell {
        line: usize,
    },
    /// Lengthens (`longer`) or shortens a fixed-size array.
    Resize {
        array: usize,
        longer: bool,
    },
    /// One more (or one fewer) `[[physics.wheels]]` or `[[physics.drivetrain]]`.
    Elements {
        drivetrain: bool,
        more: bool,
    },
    Waypoints {
        count: usize,
    },
}

/// A generated case: the plant, the mutation, and how the document is split into `base` files
/// (`splits` section indices; a cycle when `cycle`).
#[derive(Debug, Clone)]
struct Case {
    physics_plant: bool,
    mutation: Mutation,
    splits: Vec<usize>,
    cycle: bool,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        6 => (0..SCHEMA.len(), 0u8..14, 0.0..1.0f64).prop_map(|(key, pick, fraction)| Mutation::Set { key, pick, fraction }),
        1 => (0..200usize).prop_map(|line| Mutation::Drop { line }),
        1 => (0..200usize).prop_map(|line| Mutation::Duplicate { line }),
        1 => (0..200usize).prop_map(|line| Mutation::Misspell { line }),
        1 => (0..FIXED_ARRAYS.len(), any::<bool>()).prop_map(|(array, longer)| Mutation::Resize { array, longer }),
        1 => (any::<bool>(), any::<bool>()).prop_map(|(drivetrain, more)| Mutation::Elements { drivetrain, more }),
        1 => (0..6usize).prop_map(|count| Mutation::Waypoints { count }),
    ]
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop::bool::weighted(0.3),
        mutation(),
        prop::collection::vec(1..19usize, 0..3),
        prop::bool::weighted(0.1),
    )
        .prop_map(|(physics_plant, mutation, mut splits, cycle)| {
            splits.sort_unstable();
            splits.dedup();
            Case {
                physics_plant,
                mutation,
                splits,
                cycle,
            }
        })
}

/// What the harness must do with a case.
#[derive(Debug, Clone, PartialEq)]
enum Expect {
    /// Exit 2, the message naming `key` (a part of it) at a line and column of some file.
    Refused { key: String },
    /// Exit 2 naming a `base` cycle.
    Cycle,
    /// Either runs (exit 0 or 1) or is refused with a located message: a value in its range may
    /// still break another rule (a robot that no longer straddles the sheet, a budget).
    Either,
}

fn number(v: f64, int: bool) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        }
    } else if int && v.abs() < 1e18 {
        format!("{}", v.round() as i64)
    } else {
        format!("{v:?}")
    }
}

/// The section index of the `nth` section with `header`.
fn find(doc: &[Section], header: &str, nth: usize) -> usize {
    doc.iter()
        .enumerate()
        .filter(|(_, s)| s.header.as_deref() == Some(header))
        .nth(nth)
        .map(|(i, _)| i)
        .expect("the schema names sections of the document")
}

fn line_of(doc: &[Section], section: usize, key: &str) -> usize {
    doc[section]
        .lines
        .iter()
        .position(|(k, _)| k == key)
        .expect("the schema names keys of the document")
}

/// Applies a mutation; what the harness must then do.
fn apply(doc: &mut Vec<Section>, m: &Mutation) -> Expect {
    let all_lines: Vec<(usize, usize)> = doc
        .iter()
        .enumerate()
        .flat_map(|(s, sec)| (0..sec.lines.len()).map(move |l| (s, l)))
        .collect();
    match *m {
        Mutation::Set {
            key,
            pick,
            fraction,
        } => {
            let b = &SCHEMA[key];
            let s = find(doc, b.header, b.nth);
            let l = line_of(doc, s, b.key);
            let (lo, hi) = (b.min, b.max);
            let v = match pick {
                0 => {
                    if lo > 0.0 {
                        lo / 10.0
                    } else {
                        lo - 1.0
                    }
                }
                1 => {
                    if hi > 0.0 {
                        hi * 10.0
                    } else {
                        hi + 1.0
                    }
                }
                2 => f64::NAN,
                3 => f64::INFINITY,
                4 => f64::NEG_INFINITY,
                5 => 1e300,
                6 => 1e-300,
                7 => -1e-300,
                // Just outside each end, where a bound that is looser than documented shows.
                8 => {
                    if lo > 0.0 {
                        lo * (1.0 - 1e-6)
                    } else if lo < 0.0 {
                        lo * (1.0 + 1e-6)
                    } else {
                        -1e-9
                    }
                }
                9 => {
                    if hi > 0.0 {
                        hi * (1.0 + 1e-6)
                    } else if hi < 0.0 {
                        hi * (1.0 - 1e-6)
                    } else {
                        1e-9
                    }
                }
                _ => {
                    // Inside the range (log-spaced across a wide positive one), off its ends.
                    let t = 0.001 + 0.998 * fraction;
                    if lo > 0.0 && hi / lo > 100.0 {
                        (lo.ln() + t * (hi.ln() - lo.ln())).exp()
                    } else {
                        lo + t * (hi - lo)
                    }
                }
            };
            let v = if b.int && v.is_finite() { v.round() } else { v };
            let inside =
                v.is_finite() && v >= lo && v <= hi && !(b.key == "axle_yaw_rad" && v.abs() >= YAW);
            let text = number(v, b.int);
            match (&mut doc[s].lines[l].1, b.element) {
                (Value::Array(a), Some(k)) => a[k] = text,
                (slot, _) => *slot = Value::Scalar(text),
            }
            if inside {
                Expect::Either
            } else {
                Expect::Refused {
                    key: b.key.to_string(),
                }
            }
        }
        Mutation::Drop { line } => {
            let (s, l) = all_lines[line % all_lines.len()];
            doc[s].lines.remove(l);
            Expect::Either
        }
        Mutation::Duplicate { line } => {
            let (s, l) = all_lines[line % all_lines.len()];
            let dup = doc[s].lines[l].clone();
            let key = dup.0.clone();
            doc[s].lines.insert(l + 1, dup);
            Expect::Refused { key }
        }
        Mutation::Misspell { line } => {
            let (s, l) = all_lines[line % all_lines.len()];
            let k = &mut doc[s].lines[l].0;
            // Drop the last letter: `dt_`, `linear_speed_m_`; a one-letter key gets a suffix.
            if k.len() > 1 {
                k.pop();
            } else {
                k.push_str("_x");
            }
            Expect::Refused { key: k.clone() }
        }
        Mutation::Resize { array, longer } => {
            let (header, n, key) = FIXED_ARRAYS[array];
            let s = find(doc, header, n);
            let l = line_of(doc, s, key);
            if let Value::Array(a) = &mut doc[s].lines[l].1 {
                if longer {
                    a.push("0.0".into());
                } else {
                    a.pop();
                }
            }
            Expect::Refused {
                key: key.to_string(),
            }
        }
        Mutation::Elements { drivetrain, more } => {
            let header = if drivetrain {
                "[[physics.drivetrain]]"
            } else {
                "[[physics.wheels]]"
            };
            let first = find(doc, header, 0);
            if more {
                let copy = doc[first].clone();
                doc.insert(first, copy);
            } else {
                doc.remove(first);
            }
            Expect::Refused {
                key: if drivetrain {
                    "physics.drivetrain"
                } else {
                    "physics.wheels"
                }
                .into(),
            }
        }
        Mutation::Waypoints { count } => {
            let s = find(doc, "[path]", 0);
            let l = line_of(doc, s, "waypoints");
            let points: Vec<String> = (0..count)
                .map(|i| format!("[{:?}, 0.0, 0.0]", 0.002 * i as f64))
                .collect();
            doc[s].lines[l].1 = Value::Scalar(format!("[{}]", points.join(", ")));
            if count >= 2 {
                Expect::Either
            } else {
                Expect::Refused {
                    key: "waypoints".into(),
                }
            }
        }
    }
}

/// The text of sections `range` of a document, with a `base` line first when it has one.
fn render(doc: &[Section], base: Option<&str>) -> String {
    let mut out = String::new();
    if let Some(b) = base {
        out.push_str(&format!("base = \"{b}\"\n"));
    }
    for s in doc {
        if let Some(h) = &s.header {
            out.push_str(h);
            out.push('\n');
        }
        for (k, v) in &s.lines {
            out.push_str(&format!("{k} = {}\n", v.text()));
        }
    }
    out
}

/// Writes a case's files into `dir` and returns the file to run and, per section, the file it
/// landed in. The top-level section stays in the first file; `splits` cut the rest into a chain
/// `case.toml` → `base1.toml` → `base2.toml` (later sections in earlier files, so a derived file's
/// tables come after its base's).
fn write_case(dir: &Path, doc: &[Section], case: &Case) -> (PathBuf, Vec<String>) {
    let n = doc.len();
    // A cut inside a run of `[[…]]` elements would make the derived file's elements replace the
    // base's (tested on its own in the corpus): move it past the run.
    let past_run = |mut c: usize| {
        while c < n
            && doc[c]
                .header
                .as_deref()
                .is_some_and(|h| h.starts_with("[["))
            && doc[c].header == doc[c - 1].header
        {
            c += 1;
        }
        c
    };
    let mut cuts: Vec<usize> = case
        .splits
        .iter()
        .map(|&c| past_run(1 + c % (n - 1).max(1)))
        .collect();
    cuts.sort_unstable();
    cuts.dedup();
    // Files from the innermost base outwards: sections [1, cut0), [cut0, cut1), …, [last, n).
    let mut bounds = vec![1];
    bounds.extend(cuts.iter().copied().filter(|&c| c > 1 && c < n));
    bounds.push(n);
    let pieces: Vec<(usize, usize)> = bounds.windows(2).map(|w| (w[0], w[1])).collect();
    let names: Vec<String> = (0..pieces.len())
        .map(|i| {
            if i + 1 == pieces.len() {
                "case.toml".to_string()
            } else {
                format!("base{i}.toml")
            }
        })
        .collect();
    let mut owner = vec![names[names.len() - 1].clone(); n];
    for (i, &(a, b)) in pieces.iter().enumerate() {
        let mut secs: Vec<Section> = Vec::new();
        let is_case = i + 1 == pieces.len();
        if is_case {
            secs.push(doc[0].clone());
        }
        secs.extend_from_slice(&doc[a..b]);
        for o in owner.iter_mut().take(b).skip(a) {
            *o = names[i].clone();
        }
        let base = if i == 0 {
            // The innermost file: a cycle points it back at the case.
            (case.cycle && pieces.len() > 1).then(|| "case.toml".to_string())
        } else {
            Some(names[i - 1].clone())
        };
        std::fs::write(dir.join(&names[i]), render(&secs, base.as_deref())).unwrap();
    }
    (dir.join("case.toml"), owner)
}

/// How a case ended, as the census counts it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Verdict {
    /// Refused with exit 2, naming file, line and key as it must.
    Refused,
    /// Ran to an end (exit 0 or 1) where that is allowed.
    Ran,
    Panicked,
    Hung,
    /// Ran although invalid, or refused without naming where and what, or printed NaN.
    Garbage,
}

fn run_case(case: &Case) -> (Verdict, String) {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = valid_document(case.physics_plant);
    let expect = apply(&mut doc, &case.mutation);
    let (file, _owner) = write_case(dir.path(), &doc, case);
    let cyclic = case.cycle && dir.path().join("base0.toml").exists();
    let expect = if cyclic { Expect::Cycle } else { expect };
    let out = dir.path().join("trajectory.csv");
    let o = bin()
        .current_dir(dir.path())
        .args([
            "simulate",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .timeout(Duration::from_secs(HANG_S))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    let story = format!(
        "{case:?}\nexpect {expect:?}\ncode {:?}\nstderr {stderr}\nstdout {stdout}",
        o.status.code()
    );
    let located = |s: &str| {
        // `file.toml:LINE:COL: ` or a key whose default was bad, `file.toml:(default)`.
        let re_like = s.split(".toml:").skip(1).any(|rest| {
            let mut it = rest.splitn(3, ':');
            let (a, b) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
            (a.parse::<usize>().is_ok() && b.parse::<usize>().is_ok()) || a.starts_with("(default)")
        });
        re_like && s.contains("key '")
    };
    let verdict = match o.status.code() {
        None => Verdict::Hung,
        Some(101) => Verdict::Panicked,
        Some(2) => match &expect {
            Expect::Refused { key } if located(&stderr) && stderr.contains(key.as_str()) => {
                Verdict::Refused
            }
            Expect::Cycle if stderr.contains("form a cycle") && located(&stderr) => {
                Verdict::Refused
            }
            Expect::Either if located(&stderr) => Verdict::Refused,
            _ => Verdict::Garbage,
        },
        Some(0 | 1) if expect == Expect::Either => {
            if stdout.contains("NaN") || stdout.contains("inf ") {
                Verdict::Garbage
            } else {
                Verdict::Ran
            }
        }
        Some(_) => Verdict::Garbage,
    };
    (verdict, story)
}

proptest! {
    #![proptest_config(Config { cases: 256, failure_persistence: None, ..Config::default() })]

    /// Each generated case is refused where it is invalid, runs where it is valid, and never
    /// panics or hangs.
    #[test]
    fn generated_and_mutated_scenarios_are_refused_or_run_never_garbage(c in case()) {
        let (verdict, story) = run_case(&c);
        prop_assert!(matches!(verdict, Verdict::Refused | Verdict::Ran), "{verdict:?}: {story}");
    }
}

/// The README's "Hostile input" figures: many generated cases, counted by how they ended.
#[test]
#[ignore = "a census of 2000 cases, about a minute: run with --ignored --nocapture"]
fn hostile_input_census() {
    let n: usize = std::env::var("HOSTILE_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let mut runner = TestRunner::deterministic();
    let strategy = case();
    let mut counts = std::collections::BTreeMap::new();
    let mut bad = Vec::new();
    for _ in 0..n {
        let c = strategy.new_tree(&mut runner).unwrap().current();
        let (v, story) = run_case(&c);
        *counts.entry(v).or_insert(0usize) += 1;
        if !matches!(v, Verdict::Refused | Verdict::Ran) && bad.len() < 5 {
            bad.push(story);
        }
    }
    let get = |v| counts.get(&v).copied().unwrap_or(0);
    println!(
        "hostile input: {n} cases tried: {} refused with file, line and key, {} ran; \
         panics {}, hangs {}, silent garbage {}",
        get(Verdict::Refused),
        get(Verdict::Ran),
        get(Verdict::Panicked),
        get(Verdict::Hung),
        get(Verdict::Garbage)
    );
    for b in &bad {
        println!("{b}\n");
    }
    assert_eq!(get(Verdict::Refused) + get(Verdict::Ran), n, "{bad:#?}");
}

/// A plant whose clock never moves: the ideal loop would ask it for commands for ever.
struct StoppedClock(mobipulator::plant::PlantState);

impl mobipulator::plant::Plant for StoppedClock {
    fn state(&self) -> mobipulator::plant::PlantState {
        self.0
    }

    fn advance(&mut self, _: &[f64; 4], _: f64) -> Result<(), mobipulator::plant::PlantError> {
        Ok(())
    }

    fn step_s(&self) -> f64 {
        1e-3
    }
}

#[test]
fn a_loop_whose_time_stops_ends_on_its_step_budget() {
    use mobipulator::sim::{step_budget, Outcome};
    // A slow hexagon (≈880 s of path, 17 600 control steps of 0.05 s) given 1 s: the controller's own
    // s would carry it on long after the stopped clock should have ended the run.
    let sc = mobipulator::scenario::Scenario::from_toml(
        "[path]\nlinear_speed_m_s = 0.002\n",
        "slow.toml",
        "slow",
    )
    .unwrap();
    let mut plant = StoppedClock(sc.default_trial().start_state());
    let mut controller = sc.controller();
    let s = mobipulator::sim::run(&mut controller, &mut plant, &sc.region(), 1.0, |_| {});
    let limit = step_budget(1.0, sc.file.controller.control_period_s);
    // 2 × 1 s / 0.05 s + 10 000 controller steps, then a clear stop instead of running on.
    assert_eq!(limit, 10_040);
    assert_eq!(
        s.outcome,
        Outcome::StepBudgetExceeded {
            what: "controller",
            limit,
            time: 0.0
        }
    );
    assert_eq!(s.controller_steps, limit);
}
