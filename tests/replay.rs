//! One trial of a batch, replayed: `simulate --batch DIR --trial N` and `simulate SCENARIO --trial N`
//! give the batch's own `trials.csv` row byte for byte; `batch --trajectories` keeps the trajectories
//! of failed (or all) trials, with bytes that do not depend on `--jobs`.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use predicates::prelude::*;

mod common;

fn bin() -> Command {
    Command::cargo_bin("mobipulator").expect("binary built")
}

/// The R turn on the ideal plant with 1.3 s brackets, no shifted halves and no sequence search, too
/// short for some draws of θ_R: with batch seed 5 some trials succeed and the others get stuck.
fn scenario(dir: &Path) -> PathBuf {
    let p = dir.join("r.toml");
    let text = format!(
        "{}\n[controller]\nbracket_dt_s = 1.3\nbracket_shift = false\nsequence_search = false\n",
        common::r_turn_scenario("replayed", 3.0, "")
    );
    std::fs::write(&p, text).unwrap();
    p
}

fn batch(sc: &Path, out: &Path, jobs: &str, keep: &str) {
    bin()
        .args([
            "batch",
            sc.to_str().unwrap(),
            "--trials",
            "8",
            "--seed",
            "5",
        ])
        .args(["--jobs", jobs, "--trajectories", keep, "--out"])
        .arg(out)
        .assert()
        .success();
}

/// trials.csv's lines after the header, line ends kept.
/// `simulate --batch BATCH --trial N --out OUT`: replays trial N of a batch.
fn replay(batch: &Path, trial: usize, out: &Path) -> assert_cmd::assert::Assert {
    bin()
        .args(["simulate", "--batch"])
        .arg(batch)
        .args(["--trial", &trial.to_string(), "--out"])
        .arg(out)
        .assert()
}

fn lines(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("trials.csv"))
        .unwrap()
        .split_inclusive('\n')
        .skip(1)
        .map(String::from)
        .collect()
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    assert!(dir.is_dir(), "'{}' is not a folder", dir.display());
    common::folder_files(dir)
}

/// The row `simulate --trial` printed.
fn printed_row(stdout: &[u8], n: usize) -> String {
    let text = String::from_utf8_lossy(stdout);
    let prefix = format!("  trials.csv row of trial {n}: ");
    text.lines()
        .find_map(|l| l.strip_prefix(&prefix))
        .unwrap_or_else(|| panic!("no row printed in {text}"))
        .to_string()
}

#[test]
fn replayed_trials_give_the_batch_row_and_trajectory_byte_for_byte() {
    let d = tempfile::tempdir().unwrap();
    let sc = scenario(d.path());
    let one = d.path().join("one");
    let two = d.path().join("two");
    batch(&sc, &one, "1", "all");
    batch(&sc, &two, "2", "all");
    let traj = files(&one.join("trajectories"));
    assert_eq!(traj.len(), 8, "one trajectory per trial");
    assert_eq!(
        traj,
        files(&two.join("trajectories")),
        "bytes independent of --jobs"
    );
    assert!(
        traj.iter().all(|(n, _)| n.ends_with(".csv")),
        "no partial files left"
    );

    let rows = lines(&one);
    let success_col = {
        let h = std::fs::read_to_string(one.join("trials.csv")).unwrap();
        let header: Vec<String> = h
            .lines()
            .next()
            .unwrap()
            .split(',')
            .map(String::from)
            .collect();
        header.iter().position(|c| c == "success").unwrap()
    };
    let succeeded: Vec<bool> = rows
        .iter()
        .map(|l| l.trim_end().split(',').nth(success_col) == Some("true"))
        .collect();
    assert!(
        succeeded.iter().any(|s| *s) && succeeded.iter().any(|s| !*s),
        "the batch has both outcomes: {succeeded:?}"
    );
    for n in [0, 3, 6] {
        let out = d.path().join(format!("replay_{n}.csv"));
        let expected_code = if succeeded[n] { 0 } else { 1 };
        let r = replay(&one, n, &out)
            .code(expected_code)
            .stdout(predicate::str::contains(
                "equals the batch's row byte for byte",
            ));
        assert_eq!(
            printed_row(&r.get_output().stdout, n),
            rows[n].trim_end(),
            "trial {n}"
        );
        assert_eq!(
            std::fs::read(&out).unwrap(),
            traj[n].1,
            "trial {n}: the replay's trajectory is the batch's"
        );
        // The scenario file and the batch seed draw the same trial.
        let r = bin()
            .args(["simulate", sc.to_str().unwrap(), "--trial", &n.to_string()])
            .args(["--batch-seed", "5", "--out"])
            .arg(d.path().join("again.csv"))
            .assert()
            .code(expected_code);
        assert_eq!(printed_row(&r.get_output().stdout, n), rows[n].trim_end());
    }
}

#[test]
fn failed_trajectories_only_and_replay_refusals() {
    let d = tempfile::tempdir().unwrap();
    let sc = scenario(d.path());
    let out = d.path().join("b");
    batch(&sc, &out, "2", "failed");
    let rows = lines(&out);
    let failed: Vec<String> = rows
        .iter()
        .filter(|l| !l.contains(",true,true,"))
        .map(|l| {
            format!(
                "trial_{:04}.csv",
                l.split(',').nth(1).unwrap().parse::<usize>().unwrap()
            )
        })
        .collect();
    let kept: Vec<String> = files(&out.join("trajectories"))
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    assert!(!kept.is_empty());
    assert_eq!(kept, failed, "exactly the trials that were not a success");

    // A plain simulate of a scenario with distributions says how to run one trial.
    bin()
        .args(["simulate", sc.to_str().unwrap(), "--out"])
        .arg(d.path().join("x.csv"))
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("--trial N")
                .and(predicate::str::contains("start.theta_r_deg")),
        );
    // A trial the batch does not have.
    replay(&out, 8, &d.path().join("x.csv"))
        .code(2)
        .stderr(predicate::str::contains("trials 0..7"));
    // A trials.csv whose row the replay does not reproduce.
    let text = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    let line = text.lines().nth(1).unwrap();
    let mut cells: Vec<String> = line.split(',').map(String::from).collect();
    let k = cells.len() - 2;
    let was = cells[k].clone();
    cells[k] = "12345.0".into();
    std::fs::write(
        out.join("trials.csv"),
        text.replacen(line, &cells.join(","), 1),
    )
    .unwrap();
    // The column that differs is named, with both values.
    let column = text.lines().next().unwrap().split(',').nth(k).unwrap();
    replay(&out, 0, &d.path().join("x.csv")).code(2).stderr(
        predicate::str::contains("does not reproduce the batch's row").and(
            predicate::str::contains(format!(
                "they differ in {column} (batch 12345.0, replay {was})"
            )),
        ),
    );
}

#[test]
fn a_trial_whose_draw_is_refused_is_named_at_the_same_line_in_replay_as_in_its_row() {
    let d = tempfile::tempdir().unwrap();
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/hexagon.toml");
    let sc = d.path().join("cb.toml");
    std::fs::write(
        &sc,
        format!(
            "name = \"cb\"\nbase = \"{}\"\n[controller]\nalpha_gain = {{ uniform = [-100000.0, 100010.0] }}\n",
            base.display()
        ),
    )
    .unwrap();
    let out = d.path().join("b");
    bin()
        .current_dir(d.path())
        .args([
            "batch", "cb.toml", "--trials", "8", "--jobs", "1", "--out", "b",
        ])
        .assert()
        .success();
    // A trial whose draw (half of them, below 0) is refused, at line 4 of cb.toml.
    let trials = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    let n = trials
        .lines()
        .skip(1)
        .position(|l| l.contains("cb.toml:4:"))
        .unwrap_or_else(|| panic!("no refused draw in {trials}"))
        .to_string();
    let replayed = || {
        let o = bin()
            .current_dir(d.path())
            .args(["simulate", "--batch", "b", "--trial", &n, "--out", "t.csv"])
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (code, err) = replayed();
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("cb.toml:4:"), "{err}");
    // With the scenario file gone, the lines are those of the recorded content, said so.
    std::fs::remove_file(&sc).unwrap();
    let (code, err) = replayed();
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("as batch.toml records it"), "{err}");
}
