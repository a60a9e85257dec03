//! Broken inputs and outputs at the command line: `compare` on broken result files, `check` with
//! nothing to judge, output targets that are not files, standard output that fails or is closed.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use predicates::prelude::*;

mod common;

fn bin() -> Command {
    Command::cargo_bin("mobipulator").expect("binary built")
}

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// A 12-trial batch of the short R turn in `dir/name`.
fn batch(dir: &Path, name: &str) -> PathBuf {
    let sc = dir.join("mc.toml");
    std::fs::write(&sc, common::r_turn_scenario("mc", 3.0, "")).unwrap();
    let out = dir.join(name);
    bin()
        .args(["batch", sc.to_str().unwrap(), "--trials", "12"])
        .args(["--out", out.to_str().unwrap()])
        .assert()
        .success();
    out
}

/// `trials.csv` of `dir` with every cell of `column` set to `value`, as a file of its own.
fn with_column(dir: &Path, column: &str, value: &str, to: &Path) -> PathBuf {
    let text = std::fs::read_to_string(dir.join("trials.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let c = header.split(',').position(|h| h == column).unwrap();
    let mut out = format!("{header}\n");
    for l in lines {
        let mut cells: Vec<&str> = l.split(',').collect();
        cells[c] = value;
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    std::fs::write(to, out).unwrap();
    to.to_path_buf()
}

#[test]
fn compare_does_not_pass_what_is_broken() {
    let d = tempfile::tempdir().unwrap();
    let base = batch(d.path(), "base");
    let b = base.to_str().unwrap();
    // A path error that is NaN (or inf) in every trial is no measurement: a regression.
    for v in ["NaN", "inf"] {
        let bad = with_column(
            &base,
            "max_position_deviation_m",
            v,
            &d.path().join("nan.csv"),
        );
        bin()
            .args(["compare", b, bad.to_str().unwrap(), "--format", "csv"])
            .assert()
            .code(1)
            .stdout(predicate::str::is_match("max_position_deviation_m,.*,regression").unwrap());
    }
    // A metric no trial on either side measured is "unmeasured", and does not fail the comparison.
    bin()
        .args(["compare", b, b, "--format", "csv"])
        .assert()
        .code(0)
        .stdout(predicate::str::is_match("mode_lost_time_s,.*,unmeasured").unwrap());
    // A trials.csv base against a summary.csv candidate, as the README says.
    bin()
        .args(["compare", b, base.join("summary.csv").to_str().unwrap()])
        .assert()
        .code(0);
    // Counts that are negative, or successes beyond the trials, are refused (not read as zero, no hang).
    let summary = std::fs::read_to_string(base.join("summary.csv")).unwrap();
    let ok_line = summary.lines().find(|l| l.starts_with("mc,ok,")).unwrap();
    // Columns: scenario, metric, n, mean, std, min, median, p95, max, successes, …
    let with_cell = |c: usize, v: &str| {
        let mut cells: Vec<&str> = ok_line.split(',').collect();
        cells[c] = v;
        cells.join(",")
    };
    for (label, bad_line, message) in [
        ("negative", with_cell(2, "-3"), "'-3' is not a count"),
        ("too many", with_cell(9, "1000"), "1000 successes"),
    ] {
        let p = d.path().join(format!("{label}.csv"));
        std::fs::write(&p, summary.replace(ok_line, &bad_line)).unwrap();
        bin()
            .args(["compare", p.to_str().unwrap(), b])
            .timeout(std::time::Duration::from_secs(30))
            .assert()
            .code(2)
            .stderr(predicate::str::contains(message));
    }
    // A misspelt metric in a tolerance file is named.
    let tol = d.path().join("tol.toml");
    std::fs::write(&tol, "[metrics.sucess]\nrate_drop = 0.5\n").unwrap();
    bin()
        .args(["compare", b, b, "--tolerances", tol.to_str().unwrap()])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("'sucess'"));
}

/// A one-level gate of the repository's gate scenario with `trials` trials and `baseline`.
fn tiny_gate(dir: &Path, baseline: &Path, trials: usize, max_path_error_m: f64) -> PathBuf {
    let gate = std::fs::read_to_string(repo("scenarios/ci/gate.toml")).unwrap();
    let level = gate.split("[[level]]").nth(1).unwrap();
    let text = format!(
        "scenario = \"{}\"\nbaseline = \"{}\"\ntrials = {trials}\nseed = 1\nmin_success_rate = 0.3\n\
         max_path_error_m = {max_path_error_m:?}\n[[level]]{level}",
        repo("scenarios/ci/friction_sweep.toml").display(),
        baseline.display()
    );
    let p = dir.join("gate.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn check_never_passes_with_nothing_compared_and_names_what_it_writes() {
    let d = tempfile::tempdir().unwrap();
    // --update-baseline prints each file it writes (a 2-trial baseline: the gate refuses to judge
    // a run against a baseline of other trials or another seed).
    let fresh = d.path().join("fresh_baseline");
    let gate = tiny_gate(d.path(), &fresh, 2, 0.08);
    let out = bin()
        .args([
            "check",
            gate.to_str().unwrap(),
            "--update-baseline",
            "--out",
        ])
        .arg(d.path().join("run2"))
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let out = String::from_utf8(out).unwrap();
    for f in ["trials.csv", "summary.csv", "batch.toml"] {
        let written = std::fs::read_dir(&fresh)
            .unwrap()
            .map(|e| e.unwrap().path().join(f))
            .next()
            .unwrap();
        assert!(written.exists());
        assert!(
            out.contains(&format!("wrote {}", written.display())),
            "{out}"
        );
    }
    // No trial errs by less than 1 nm: the baseline tolerates no level, so nothing is judged.
    let gate = tiny_gate(d.path(), &fresh, 2, 1e-9);
    bin()
        .args(["check", gate.to_str().unwrap(), "--out"])
        .arg(d.path().join("run"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("nothing to judge"))
        .stdout(predicate::str::contains("within tolerance").not());
}

#[cfg(unix)]
#[test]
fn output_targets_that_are_not_files_are_refused_and_failing_stdout_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let base = batch(d.path(), "base");
    let b = base.to_str().unwrap();
    let folder = d.path().join("a_folder");
    std::fs::create_dir(&folder).unwrap();
    for target in [Path::new("/dev/null"), folder.as_path()] {
        bin()
            .args(["compare", b, b, "--out", target.to_str().unwrap()])
            .assert()
            .code(2)
            .stderr(predicate::str::contains("not a regular file"));
    }
    assert!(folder.is_dir());
    let sc = d.path().join("mc.toml");
    let run_into_full = |args: &[&str]| {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = std::process::Command::new(assert_cmd::cargo::cargo_bin("mobipulator"))
            .args(args)
            .stdout(full)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains("standard output") && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    };
    run_into_full(&["compare", b, b]);
    let again = d.path().join("again");
    run_into_full(&[
        "batch",
        sc.to_str().unwrap(),
        "--trials",
        "2",
        "--out",
        again.to_str().unwrap(),
    ]);
    // The batch's files were written before its report failed to print.
    assert!(again.join("summary.csv").exists());
    let traj = d.path().join("t.csv");
    run_into_full(&[
        "simulate",
        repo("scenarios/switch_r.toml").to_str().unwrap(),
        "--plant",
        "kinematic",
        "--out",
        traj.to_str().unwrap(),
    ]);
}

#[cfg(unix)]
#[test]
fn the_main_job_writes_every_file_when_no_one_reads_its_output() {
    // `mobipulator paper | true`: the reader is gone before anything is printed.
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("paper");
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("mobipulator"))
        .current_dir(repo(""))
        .args([
            "paper",
            "--hexagon-trials",
            "1",
            "--switch-trials",
            "1",
            "--random-paths",
            "0",
            "--random-paths-physics",
            "0",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let status = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&status.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    for f in ["table.md", "table.csv", "index.html"] {
        assert!(out.join(f).exists(), "{f}: {stderr}");
    }
    let figures: Vec<_> = std::fs::read_dir(out.join("figures"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    for f in [
        "fig3_region.svg",
        "fig5_switching.svg",
        "fig6c_hexagon_closed_loop.svg",
        "stats_friction_sweep.svg",
    ] {
        assert!(figures.iter().any(|g| g == f), "{f} missing: {figures:?}");
    }
}
