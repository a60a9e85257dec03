//! `simulate`'s verdict: exit 0 only for a success (path completed, dual-differential drive kept),
//! 1 for any other outcome with the outcome and its reason on stderr, 2 for an error; `--stop-on-loss`.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use mobipulator::sim::TrajectoryRow;
use predicates::prelude::*;

/// A 3 cm push of the sheet, 3 s of path.
const PUSH: &str = r#"
name = "push"
[path]
kind = "waypoints"
waypoints = [[0.0, 0.0, 0.0], [0.03, 0.0, 0.0]]
linear_speed_m_s = 0.01
"#;

/// The push with O-rings that barely grip the sheet (μ = 0.05 against 1.0 on the desk): the hands
/// slip from the first step, so drive is lost by hand slip.
const SLIPPERY: &str = r#"
[physics]
ring_on_paper = { mu_static = 0.05, mu_kinetic = 0.04 }
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn simulate(scenario: &Path, extra: &[&str], out: &Path) -> assert_cmd::assert::Assert {
    Command::cargo_bin("mobipulator")
        .unwrap()
        .arg("simulate")
        .arg(scenario)
        .args(extra)
        .arg("--out")
        .arg(out)
        .assert()
}

fn rows(p: &Path) -> Vec<TrajectoryRow> {
    csv::Reader::from_path(p)
        .unwrap()
        .deserialize()
        .collect::<Result<_, _>>()
        .unwrap()
}

#[test]
fn a_completed_path_with_drive_kept_exits_0_and_says_the_goal_was_reached() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write(dir.path(), "push.toml", PUSH);
    simulate(&sc, &["--plant", "kinematic"], &dir.path().join("t.csv"))
        .code(0)
        .stdout(
            predicate::str::contains("goal reached")
                .and(predicate::str::contains("verdict: success")),
        )
        .stderr(predicate::str::is_empty());
}

#[test]
fn a_completed_path_that_lost_drive_exits_1_with_when_which_wheel_and_why() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write(dir.path(), "slip.toml", &format!("{PUSH}{SLIPPERY}"));
    for lp in ["closed", "open"] {
        let out = dir.path().join(format!("{lp}.csv"));
        simulate(&sc, &["--plant", "physics", "--loop", lp], &out)
            .code(1)
            .stdout(
                predicate::str::contains("Completed")
                    .and(predicate::str::contains("goal not reached")),
            )
            .stderr(
                predicate::str::contains("path completed, but dual-differential drive lost at t =")
                    .and(predicate::str::contains("(wheel 1, hand_slip)")),
            );
        let r = rows(&out);
        // The whole 3 s path was run.
        assert!(
            r.last().unwrap().t >= 3.0 - 1e-9,
            "{lp}: {}",
            r.last().unwrap().t
        );
    }
}

#[test]
fn stop_on_loss_ends_the_run_and_its_trajectory_at_the_loss() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write(dir.path(), "slip.toml", &format!("{PUSH}{SLIPPERY}"));
    for lp in ["closed", "open"] {
        let out = dir.path().join(format!("{lp}.csv"));
        simulate(
            &sc,
            &["--plant", "physics", "--loop", lp, "--stop-on-loss"],
            &out,
        )
        .code(1)
        .stdout(predicate::str::contains("StoppedAtLoss"))
        .stderr(predicate::str::contains(
            "stopped at the loss (--stop-on-loss)",
        ));
        let r = rows(&out);
        let last = r.last().unwrap();
        assert_eq!(last.loss_reason, "hand_slip", "{lp}");
        let lost_at = last.loss_time.unwrap();
        // A hand slip is a loss once it has lasted `hand_slip_duration_s` (0.1 s by default; its loss
        // time is when it began): the run ends at the end of the loop's piece of plant time that
        // confirms it (pieces of at most `[physics.implicit] max_dt_s`, 20 ms by default).
        let confirmed = lost_at + 0.1;
        assert!(
            last.t >= confirmed - 1e-9 && last.t <= confirmed + 0.02 + 1e-9,
            "{lp}: last row at {} for a loss at {lost_at}",
            last.t
        );
        // Rows before the loss show drive kept.
        assert!(r
            .iter()
            .filter(|x| x.t < lost_at)
            .all(|x| x.loss_time.is_none()));
    }
}

#[test]
fn stuck_and_timed_out_exit_1_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let stuck = write(
        dir.path(),
        "stuck.toml",
        &format!(
            "base = {:?}\nname = \"stuck\"\n[controller]\nmax_repetitions = 1\nbracket_dt_s = 0.05\n\
             [simulation]\nplant = \"kinematic\"\n",
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("scenarios/switch_r.toml")
                .display()
                .to_string()
        ),
    );
    simulate(&stuck, &[], &dir.path().join("s.csv"))
        .code(1)
        .stderr(
            predicate::str::contains("(Stuck(RepetitionBudget))")
                .and(predicate::str::contains("stuck at switching point R"))
                .and(predicate::str::contains(
                    "after 1 bracket repetition(s): repetition_budget",
                )),
        );
    let short = write(
        dir.path(),
        "short.toml",
        &format!("{PUSH}[simulation]\nplant = \"kinematic\"\nmax_duration_s = 0.5\n"),
    );
    simulate(&short, &[], &dir.path().join("t.csv"))
        .code(1)
        .stderr(
            predicate::str::contains("(TimedOut)")
                .and(predicate::str::contains("timed out at t = 0.5 s")),
        );
}

#[test]
fn errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    simulate(
        &dir.path().join("missing.toml"),
        &[],
        &dir.path().join("t.csv"),
    )
    .code(2)
    .stderr(predicate::str::contains("missing.toml"));
}
