//! Paths no controller can complete are refused before they run (`control::feasibility`,
//! failure class `path_infeasible`), as `simulate`, the trajectory and `trials.csv` show; paths that
//! may be completed are not.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use predicates::prelude::*;

use mobipulator::batch::draw_trial;
use mobipulator::control::Oracle;
use mobipulator::scenario::sampling::Template;

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn bin() -> Command {
    Command::cargo_bin("mobipulator").expect("binary built")
}

/// A robot with its axles 6 mm apart (a = 3 mm; 2 mm patches, 6 cm track) moving the sheet's centre
/// 14 cm towards `heading_deg` in the sheet's frame: at 45° no edge or corner admits it (facing an
/// edge it may be turned by about 6° at most; at a corner facing the diagonal its hands and feet need
/// 2 mm more than 2a).
fn short_robot(heading_deg: f64, start: &str) -> String {
    let h = heading_deg.to_radians();
    format!(
        r#"
name = "short_robot"
[robot]
a = 0.003
[path]
kind = "waypoints"
reference_point = "centre"
waypoints = [[0.0, 0.0, 0.0], [{:.6}, {:.6}, 0.0]]
[start]
{start}
[simulation]
plant = "kinematic"
loop = "open"
"#,
        0.14 * h.cos(),
        0.14 * h.sin()
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn failure_classes(trials_csv: &Path) -> Vec<String> {
    let mut r = csv::Reader::from_path(trials_csv).unwrap();
    let col = r
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "failure_class")
        .expect("trials.csv has failure_class");
    r.records().map(|x| x.unwrap()[col].to_string()).collect()
}

#[test]
fn an_uncrossable_straight_is_refused_with_its_class_and_reason() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write(dir.path(), "diag.toml", &short_robot(45.0, "auto = true"));
    let traj = dir.path().join("t.csv");
    bin()
        .args([
            "simulate",
            sc.to_str().unwrap(),
            "--out",
            traj.to_str().unwrap(),
        ])
        .assert()
        .code(1)
        .stdout(predicate::str::contains("path_infeasible"))
        .stdout(predicate::str::contains(
            "on the straight from waypoint 0 to 1, the sheet moving towards 45° in its own frame; \
             no edge or corner of the sheet admits it",
        ));
    // The trajectory: one stopped row whose event names the class, the straight and θ_R.
    let text = std::fs::read_to_string(&traj).unwrap();
    assert_eq!(text.lines().count(), 2, "{text}");
    assert!(
        text.contains(",stuck,path_infeasible_waypoint_0_to_1_theta_r_"),
        "{text}"
    );
    // A batch of it: each trial a row with the class, and the batch goes on.
    let out = dir.path().join("b");
    bin()
        .args(["batch", sc.to_str().unwrap(), "--trials", "2", "--out"])
        .arg(&out)
        .assert()
        .success();
    assert_eq!(
        failure_classes(&out.join("trials.csv")),
        ["path_infeasible", "path_infeasible"]
    );
}

#[test]
fn the_same_straight_for_the_default_robot_is_not_refused() {
    // a = 3 cm: at a corner facing the diagonal there is room (the oracle finds crossings), so the
    // controller runs the path.
    let dir = tempfile::tempdir().unwrap();
    let text = short_robot(45.0, "auto = true").replace("[robot]\na = 0.003\n", "");
    let sc = write(dir.path(), "default.toml", &text);
    let out = dir.path().join("b");
    bin()
        .args(["batch", sc.to_str().unwrap(), "--trials", "1", "--out"])
        .arg(&out)
        .assert()
        .success();
    let classes = failure_classes(&out.join("trials.csv"));
    assert_eq!(classes.len(), 1);
    assert_ne!(classes[0], "path_infeasible");
}

/// No committed scenario and none of the benchmark's first 20 paths is refused: the oracle proves
/// nothing about them (on the benchmark it proves none of the 100 infeasible; README).
#[test]
fn committed_scenarios_and_benchmark_paths_are_not_refused() {
    let mut checked = 0;
    let dirs = ["scenarios", "scenarios/ci"].map(repo);
    for entry in dirs.iter().flat_map(|d| std::fs::read_dir(d).unwrap()) {
        let p = entry.unwrap().path();
        if p.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        // Not every TOML there is a scenario (the calibration's own file is not); a scenario with
        // distributions is checked at its nominal values.
        let Ok(sc) = Template::load(&p).map(|t| t.nominal) else {
            continue;
        };
        let region = sc.region();
        assert_eq!(
            Oracle::new(&region, 0.0).check(&sc.path),
            Ok(()),
            "{}",
            p.display()
        );
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} scenarios loaded");
    let text = std::fs::read_to_string(repo("scenarios/bench/random_paths.toml")).unwrap();
    // The path alone is needed: the oracle allows any start.
    let template = Template::parse(
        &text.replace("auto = true", "auto = false"),
        "random_paths.toml",
        "bench",
    )
    .unwrap();
    let region = template.nominal.region();
    let oracle = Oracle::new(&region, 0.0);
    for i in 0..20 {
        let (_, sc, _) = draw_trial(&template, 1, i);
        let sc = sc.unwrap();
        assert_eq!(oracle.check(&sc.path), Ok(()), "benchmark trial {i}");
    }
}
