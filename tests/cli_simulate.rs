//! The `simulate` command as a user runs it.

use std::path::PathBuf;

use assert_cmd::Command;
use predicates::prelude::*;

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn bin() -> Command {
    Command::cargo_bin("mobipulator").expect("binary built")
}

/// `simulate` of the Q scenario on the kinematic plant, writing its trajectory to `out`.
fn switch_q_on_the_ideal_plant(out: &std::path::Path) -> Vec<String> {
    vec![
        "simulate".into(),
        repo("scenarios/switch_q.toml").display().to_string(),
        "--plant".into(),
        "kinematic".into(),
        "--out".into(),
        out.display().to_string(),
    ]
}

const REQUIRED: [&str; 16] = [
    "t", "s", "beta", "alpha", "x_p", "y_p", "theta_p", "x_r", "y_r", "theta_r", "omega_1",
    "omega_2", "omega_3", "omega_4", "mode", "event",
];

#[test]
fn simulate_writes_a_trajectory_with_the_documented_columns() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("q.csv");
    bin()
        .args(switch_q_on_the_ideal_plant(&out))
        .assert()
        .success()
        .stdout(
            // Camera noise can make the look-ahead see the Q more than once; the events below say it
            // was met and escaped.
            predicate::str::contains("Completed")
                .and(predicate::str::contains("switching point(s)")),
        );
    let mut rd = csv::Reader::from_path(&out).unwrap();
    let header: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
    for col in REQUIRED {
        assert!(
            header.iter().any(|h| h == col),
            "missing column {col} in {header:?}"
        );
    }
    let idx = |c: &str| header.iter().position(|h| h == c).unwrap();
    let mut events = Vec::new();
    let mut n = 0;
    for rec in rd.records() {
        let rec = rec.unwrap();
        for c in ["t", "s", "beta", "alpha", "x_p", "omega_4"] {
            let v: f64 = rec[idx(c)]
                .parse()
                .unwrap_or_else(|_| panic!("{c} not a number: {}", &rec[idx(c)]));
            assert!(v.is_finite());
        }
        assert_eq!(&rec[idx("mode")], "dual_diff");
        if !rec[idx("event")].is_empty() {
            events.push(rec[idx("event")].to_string());
        }
        n += 1;
    }
    assert!(n > 100);
    assert!(
        events.iter().any(|e| e.starts_with("switch_Q")),
        "{events:?}"
    );
    assert!(
        events.iter().any(|e| e.starts_with("escaped_Q")),
        "{events:?}"
    );
    assert_eq!(events.last().map(String::as_str), Some("completed"));
}

fn bad_scenario(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, text).unwrap();
    (dir, p)
}

#[test]
fn start_outside_h_is_refused_before_anything_runs() {
    let (dir, p) =
        bad_scenario("name = \"bad\"\n[start]\nx_r = 0.0\ny_r = 0.0\ntheta_r_deg = 0.0\n");
    let out = dir.path().join("never.csv");
    bin()
        .args([
            "simulate",
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("bad.toml:3:1")
                .and(predicate::str::contains("start.x_r"))
                .and(predicate::str::contains("[0, 0, 0°]"))
                .and(predicate::str::contains("outside H")),
        );
    assert!(!out.exists(), "nothing is written for a refused scenario");
}

#[test]
fn a_robot_that_cannot_straddle_the_sheet_is_refused() {
    let (_d, p) = bad_scenario("[sheet]\nwidth = 0.03\nheight = 0.03\n");
    bin()
        .args(["simulate", p.to_str().unwrap()])
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("robot.a").and(predicate::str::contains("cannot straddle")),
        );
}

#[test]
fn unknown_keys_and_wrong_types_name_file_line_and_key() {
    let (_d, p) = bad_scenario("[controller]\nalpha_gain = 300.0\nalpha_gian = 3.0\n");
    bin()
        .args(["simulate", p.to_str().unwrap()])
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("bad.toml:3:1").and(predicate::str::contains("alpha_gian")),
        );
    let (_d, p) = bad_scenario("[robot]\nc = \"twelve\"\n");
    bin()
        .args(["simulate", p.to_str().unwrap()])
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("bad.toml:2:")
                .and(predicate::str::contains("\"twelve\"").or(predicate::str::contains("string"))),
        );
}

#[test]
fn a_missing_scenario_file_is_a_clear_error() {
    bin()
        .args(["simulate", "no/such/file.toml"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("no/such/file.toml"));
}

#[test]
fn output_into_a_closed_pipe_ends_quietly_not_in_a_panic() {
    // `mobipulator simulate … | head -0`: the reader is gone before the summary is printed.
    let dir = tempfile::tempdir().unwrap();
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("mobipulator"))
        .args(switch_q_on_the_ideal_plant(&dir.path().join("q.csv")))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    // It ran: the trajectory is written before the summary is printed.
    assert!(dir.path().join("q.csv").exists(), "{stderr}");
    // And it ended the way `head`'s writers do: by SIGPIPE.
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(out.status.signal(), Some(13), "{:?} {stderr}", out.status);
    }
}
