//! `mobipulator calibrate --quick` on a small calibration (the R experiments, two parameters, two
//! trials each): the same bytes for any `--jobs`, an interrupted run resumed from its torn journal
//! to the same bytes, calibrated values inside their ranges, and bad calibration files refused with
//! the file, line, key and value.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use mobipulator::batch::journal::frame;
use mobipulator::calibrate::evaluate::{identity, JOURNAL};
use mobipulator::calibrate::{Calibration, OUTPUTS};

fn bin() -> Command {
    Command::cargo_bin("mobipulator").expect("binary built")
}

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn calibrate(file: &Path, out: &Path, jobs: &str, resume: bool) -> String {
    let mut c = bin();
    c.args([
        "calibrate",
        file.to_str().unwrap(),
        "--quick",
        "--jobs",
        jobs,
    ])
    .args(["--out", out.to_str().unwrap()]);
    if resume {
        c.arg("--resume");
    }
    let o = c.assert().success().get_output().stdout.clone();
    String::from_utf8(o).unwrap()
}

fn same_outputs(a: &Path, b: &Path) {
    for f in OUTPUTS {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f} differs between '{}' and '{}'",
            a.display(),
            b.display()
        );
    }
    assert!(
        !b.join(JOURNAL).exists(),
        "a finished run removes its journal"
    );
}

#[test]
fn quick_calibration_is_the_same_for_any_jobs_and_resumes_to_the_same_bytes() {
    let file = repo("tests/data/calibration_quick.toml");
    let d = tempfile::tempdir().unwrap();
    let (one, two, cut) = (
        d.path().join("one"),
        d.path().join("two"),
        d.path().join("cut"),
    );
    calibrate(&file, &one, "1", false);
    calibrate(&file, &two, "2", false);
    same_outputs(&one, &two);

    // Every calibrated value inside its range; the fits and the held-out table are there.
    let cal = Calibration::load(&file, true).unwrap();
    let best = std::fs::read_to_string(one.join("best.toml")).unwrap();
    assert!(best.contains("name = \"calibrated_robot\""));
    let samples = std::fs::read_to_string(one.join("samples.csv")).unwrap();
    let lines: Vec<&str> = samples.lines().collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    for p in &cal.parameters {
        let c = header.iter().position(|h| *h == p.name).unwrap();
        for l in &lines[1..] {
            let v: f64 = l.split(',').nth(c).unwrap().parse().unwrap();
            assert!((p.low..=p.high).contains(&v), "{} = {v}", p.name);
        }
    }
    let phases: Vec<&str> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    for want in ["design", "fit_closed", "profile"] {
        assert!(phases.contains(&want), "no {want} row in {phases:?}");
    }
    // A figure named by its column, and one shown beside the fitted ones: both measured, only
    // the fitted one summed into the likelihood.
    for want in [
        "values:switch_r_closed_loop/escape_position_error_m",
        "values:switch_r_closed_loop/start_goal_position_error_m",
    ] {
        assert!(header.contains(&want), "samples.csv lacks {want}");
    }
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (ll, shown) = (
        col("log_likelihood"),
        col("log_p:switch_r_closed_loop/start_goal_position_error_m"),
    );
    let fitted: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| h.starts_with("log_p:") && **h != header[shown])
        .map(|(k, _)| k)
        .collect();
    for l in &lines[1..] {
        let cells: Vec<&str> = l.split(',').collect();
        if cells[shown].is_empty() {
            continue;
        }
        let sum: f64 = fitted
            .iter()
            .filter_map(|&k| cells[k].parse::<f64>().ok())
            .sum();
        let total: f64 = cells[ll].parse().unwrap();
        // The row's log-likelihood is the fitted figures' sum (printed with 17 digits: 1e-9).
        assert!((total - sum).abs() < 1e-9, "{total} against {sum} in {l}");
    }
    let table = std::fs::read_to_string(one.join("table.md")).unwrap();
    for want in [
        "## Held out",
        "| open | switch_r_closed_loop |",
        "| closed | switch_r_open_loop |",
        "start_goal_position_error_m (`escape_position_error_m`)",
        "shown, not fitted",
        "of 4 fitted figures inside their interval",
    ] {
        assert!(table.contains(want), "table.md lacks {want:?}:\n{table}");
    }
    // The profile figure has one panel per parameter.
    let svg = std::fs::read_to_string(one.join("profile.svg")).unwrap();
    for p in &cal.parameters {
        assert!(
            svg.contains(&p.name),
            "profile.svg lacks a panel for {}",
            p.name
        );
    }

    // An interrupted run: its journal holds the head, some rows in the order they finished and
    // half of the row that was being written when it was killed.
    std::fs::create_dir_all(&cut).unwrap();
    let mut journal = frame(identity(&cal).as_bytes());
    journal.extend(frame(lines[0].as_bytes()));
    for k in [2, 1, 4] {
        journal.extend(frame(lines[k].as_bytes()));
    }
    let torn = frame(lines[3].as_bytes());
    journal.extend(&torn[..torn.len() / 2]);
    std::fs::write(cut.join(JOURNAL), journal).unwrap();
    let said = calibrate(&file, &cut, "2", true);
    same_outputs(&one, &cut);
    let rows = lines.len() - 1;
    assert!(
        said.contains(&format!("{rows} points ({} run now)", rows - 3)),
        "{said}"
    );

    // A journal of another calibration is refused.
    let other = d.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    let mut j = frame(b"calibration file=x content=0 seed=1 quick=true version=0");
    j.extend(frame(lines[0].as_bytes()));
    std::fs::write(other.join(JOURNAL), j).unwrap();
    bin()
        .args(["calibrate", file.to_str().unwrap(), "--quick", "--resume"])
        .args(["--out", other.to_str().unwrap()])
        .assert()
        .code(2)
        .stderr(predicates::str::contains("holds another calibration run"));
}

/// The small calibration with one parameter replaced by `parameter` (TOML of a `[[parameter]]`).
fn with_parameter(dir: &Path, parameter: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo("tests/data/calibration_quick.toml")).unwrap();
    let root = repo("");
    let text = text.replace("../../", &format!("{}/", root.display()));
    let at = text
        .find("[[parameter]]\nname = \"camera_noise_scale\"")
        .unwrap();
    let end = at + text[at..].find("[[experiment]]").unwrap();
    let out = format!("{}{parameter}\n{}", &text[..at], &text[end..]);
    let p = dir.join("bad.toml");
    std::fs::write(&p, out).unwrap();
    p
}

#[test]
fn bad_calibration_files_are_refused_with_file_line_key_and_value() {
    let d = tempfile::tempdir().unwrap();
    let cases = [
        (
            // A misspelt key: the scenario's validation refuses it.
            "[[parameter]]\nname = \"latency\"\nkeys = [\"camera.latency\"]\nset = \"value\"\nrange = [0.02, 0.2]\nsource = \"x\"\n",
            vec!["latency", "camera.latency", "0.02"],
        ),
        (
            // A range the scenario refuses (latency above 10 s).
            "[[parameter]]\nname = \"latency\"\nkeys = [\"camera.latency_s\"]\nset = \"value\"\nrange = [0.02, 20.0]\nsource = \"x\"\n",
            vec!["latency", "camera.latency_s", "20"],
        ),
        (
            // A spread of a key the scenario does not write.
            "[[parameter]]\nname = \"yaw\"\nkeys = [\"physics.wheels[0].axle_yaw\"]\nset = \"spread\"\nrange = [0.001, 0.01]\nsource = \"x\"\n",
            vec!["yaw", "physics.wheels[0].axle_yaw", "does not write"],
        ),
        (
            "[[parameter]]\nname = \"noise\"\nkeys = [\"camera.position_noise_std_m\"]\nset = \"scale\"\nrange = [2.0, 1.0]\nsource = \"x\"\n",
            vec!["noise", "[2, 1]", "low < high"],
        ),
    ];
    for (parameter, wants) in cases {
        let p = with_parameter(d.path(), parameter);
        let text = std::fs::read_to_string(&p).unwrap();
        let line = text[..text.find(parameter).unwrap()].matches('\n').count() + 1;
        let at = format!("{}:{line}:", p.display());
        let wants: Vec<&str> = wants.into_iter().chain([at.as_str()]).collect();
        refused(&p, &d.path().join("out"), &wants);
    }
    // A figure not in the reference.
    let p = edited(
        d.path(),
        "metric = \"bracket_duration_s\"",
        "metric = \"bracket_time_s\"",
    );
    refused(
        &p,
        &d.path().join("out"),
        &["bracket_time_s", "no such row"],
    );
    // A figure's column the trials do not measure.
    let p = edited(
        d.path(),
        "column = \"escape_position_error_m\"",
        "column = \"escape_error_m\"",
    );
    refused(
        &p,
        &d.path().join("out"),
        &["escape_error_m", "the trials measure no"],
    );
    // Two figures of one experiment on one column.
    let p = edited(
        d.path(),
        "column = \"escape_position_error_m\"",
        "column = \"start_goal_position_error_m\"",
    );
    refused(
        &p,
        &d.path().join("out"),
        &[
            "switch_r_closed_loop/start_goal_position_error_m",
            "the same column",
        ],
    );
    // A fit budget of no points.
    let p = edited(d.path(), "fit_evaluations = 6", "fit_evaluations = 0");
    refused(
        &p,
        &d.path().join("out"),
        &["quick.fit_evaluations", "1–100000"],
    );
    // A trial count out of range is named by its own key (`quick_trials` under --quick).
    for (from, to, key) in [
        ("quick_trials = 2", "quick_trials = 0", "quick_trials"),
        ("trials = 4", "trials = 0", ".trials"),
    ] {
        let p = edited(d.path(), from, to);
        let err = refused(&p, &d.path().join("out"), &[key, "1–100000", "= 0"]);
        if key == "quick_trials" {
            assert!(!err.contains("'.trials"), "{err}");
        }
    }
    // The design's size given twice.
    let p = edited(
        d.path(),
        "[quick]\npoints = 3",
        "[quick]\npoints = 3\npoints_per_parameter = 2",
    );
    refused(
        &p,
        &d.path().join("out"),
        &[
            "quick.points",
            "exactly one of points and points_per_parameter",
        ],
    );
    // A success column that is no pass/fail column.
    let p = edited(
        d.path(),
        "quick_trials = 2",
        "quick_trials = 2\nsuccess = \"duration_s\"",
    );
    refused(
        &p,
        &d.path().join("out"),
        &["success", "duration_s", "not a pass/fail column"],
    );
    // A switching policy that does not exist.
    let p = edited(
        d.path(),
        "quick_trials = 2",
        "quick_trials = 2\nswitching_policy = \"papr\"",
    );
    refused(&p, &d.path().join("out"), &["switching_policy", "papr"]);
    // Controller keys of an experiment: a misspelt one, and one of the wrong type, each named with
    // the experiment's line and the value.
    for (keys, wants) in [
        (
            "controller = { escape_feedbak = false }",
            ["controller.escape_feedbak", "false"],
        ),
        (
            "controller = { escape_feedback = 3 }",
            ["controller.escape_feedback", "3"],
        ),
    ] {
        let p = edited(
            d.path(),
            "quick_trials = 2",
            &format!("quick_trials = 2\n{keys}"),
        );
        let err = refused(&p, &d.path().join("out"), &wants);
        assert!(err.contains(&format!("{}:", p.display())), "{err}");
    }
    // TOML that does not parse.
    std::fs::write(&p, "seed = \n").unwrap();
    let at = format!("{}:1:", p.display());
    refused(&p, &d.path().join("out"), &[at.as_str()]);
}

/// The small calibration with the first `from` replaced by `to`.
fn edited(dir: &Path, from: &str, to: &str) -> PathBuf {
    let p = with_parameter(dir, "");
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains(from), "the calibration lacks {from:?}");
    std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
    p
}

/// `calibrate --quick` on `file` must exit 2 with an error naming every one of `wants`, not a
/// panic; returns the error.
fn refused(file: &Path, out: &Path, wants: &[&str]) -> String {
    let o = bin()
        .args(["calibrate", file.to_str().unwrap(), "--quick"])
        .args(["--out", out.to_str().unwrap()])
        .assert()
        .code(2)
        .get_output()
        .stderr
        .clone();
    let err = String::from_utf8(o).unwrap();
    for w in wants {
        assert!(err.contains(w), "{err} lacks {w:?}");
    }
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn the_committed_calibration_loads_in_both_modes() {
    for quick in [false, true] {
        let cal = Calibration::load(&repo("scenarios/calibration.toml"), quick).unwrap();
        assert_eq!(cal.experiments.len(), 4);
        assert_eq!(cal.groups(), vec!["hexagon".to_string(), "r".to_string()]);
        // Every §6 figure of the reference is explained, and R's location error is also shown
        // read at the path's end.
        assert_eq!(cal.figures.iter().filter(|f| f.fitted).count(), 11);
        assert_eq!(cal.figures.len(), 12);
        let location: Vec<&str> = cal
            .figures
            .iter()
            .filter(|f| f.metric == "start_goal_position_error_m" && f.experiment == 3)
            .map(|f| f.column.as_str())
            .collect();
        assert_eq!(
            location,
            vec!["escape_position_error_m", "start_goal_position_error_m"]
        );
        assert!(!cal.figures[11].fitted);
        // §6.3's tests count as successful when the sheet reached its goal, under the paper's
        // §5.3 motion (README, *R open loop: what fails*).
        for e in cal.experiments.iter().filter(|e| e.group == "r") {
            assert_eq!(e.success, "goal_reached", "{}", e.name);
            assert_eq!(
                e.template.nominal.file.controller.switching_policy,
                mobipulator::control::SwitchingPolicy::Paper,
                "{}",
                e.name
            );
        }
        // §6.3's closed loop: the correction held while escaping, repetitions placed from the
        // model when the measured shape admits none (README, *What the 1.4 cm is*).
        let r = cal
            .experiments
            .iter()
            .find(|e| e.name == "switch_r_closed_loop")
            .unwrap();
        let c = &r.template.nominal.file.controller;
        assert!(!c.escape_feedback && c.escape_from_model);
        // The design scales with the parameters: 3 points each.
        if !quick {
            assert_eq!(cal.design.points, 3 * cal.parameters.len());
        }
    }
}
