//! The `simulate` binary on a tiny fast scenario: a 1 cm push of the sheet (1 s of path).

use assert_cmd::Command;
use mobipulator::sim::TrajectoryRow;
use predicates::prelude::*;

const TINY: &str = r#"
name = "tiny"
[path]
kind = "waypoints"
waypoints = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]]
linear_speed_m_s = 0.01
[simulation]
plant = "physics"
loop = "closed"
"#;

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn read_rows(path: &std::path::Path) -> Vec<TrajectoryRow> {
    csv::Reader::from_path(path)
        .unwrap()
        .deserialize()
        .collect::<Result<_, _>>()
        .unwrap()
}

#[test]
fn simulate_runs_the_tiny_scenario_on_every_plant_and_loop() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write(&dir, "tiny.toml", TINY);
    for (plant, lp) in [
        ("physics", "closed"),
        ("physics", "open"),
        ("kinematic", "closed"),
        ("kinematic", "open"),
    ] {
        let out = dir.path().join(format!("{plant}-{lp}.csv"));
        Command::cargo_bin("mobipulator")
            .unwrap()
            .args([
                "simulate",
                sc.to_str().unwrap(),
                "--plant",
                plant,
                "--loop",
                lp,
                "--out",
            ])
            .arg(&out)
            .assert()
            .success()
            .stdout(predicate::str::contains(format!(
                "{plant} plant, {lp} loop: Completed"
            )));
        let rows = read_rows(&out);
        // One row per 0.1 s camera frame over the ≈1 s path, and a last one.
        assert!(
            rows.len() >= 10 && rows.len() < 20,
            "{plant}/{lp}: {} rows",
            rows.len()
        );
        assert!(rows.windows(2).all(|w| w[1].t >= w[0].t));
        let last = rows.last().unwrap();
        assert_eq!(last.phase, "done", "{plant}/{lp}");
        assert!(
            last.event.contains("completed"),
            "{plant}/{lp}: {:?}",
            last.event
        );
        // The sheet was pushed about 1 cm along x. Closed loop holds the last (rounding-short) command
        // for a whole frame, 1 mm at 1 cm/s; allow that and a millimetre for slip and feedback.
        let pushed = last.x_p - rows[0].x_p;
        assert!((pushed - 0.01).abs() < 2e-3, "{plant}/{lp}: {pushed}");
        assert!(rows
            .iter()
            .all(|r| r.mode == "dual_diff" && r.loss_time.is_none()));
        let surfaces: Vec<&str> = [
            &last.surface_1,
            &last.surface_2,
            &last.surface_3,
            &last.surface_4,
        ]
        .iter()
        .map(|s| s.as_str())
        .collect();
        assert_eq!(surfaces, ["paper", "paper", "desk", "desk"], "{plant}/{lp}");
        if plant == "physics" {
            assert!(rows.iter().any(|r| r.slip_1 > 0.0));
        }
    }
}

#[test]
fn simulate_counts_the_steps_under_the_near_slip_bound_where_one_is_set() {
    // The tiny push's hands take up the load that moves the sheet at the start of the motion (at
    // μ 0.6 on the paper, up to more than half of their limit surface): with the near-slip bound
    // from half of it some steps are planned under it, and `simulate`'s step line counts them;
    // without the bound it says nothing of it.
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &str| {
        let sc = write(&dir, name, &format!("{TINY}{extra}"));
        let out = Command::cargo_bin("mobipulator")
            .unwrap()
            .args(["simulate", sc.to_str().unwrap(), "--out"])
            .arg(dir.path().join(format!("{name}.csv")))
            .assert()
            .success()
            .get_output()
            .stdout
            .clone();
        String::from_utf8(out).unwrap()
    };
    let with = run(
        "near.toml",
        "[physics]\nring_on_paper = { mu_static = 0.6, mu_kinetic = 0.5 }\n\
         [physics.implicit]\nnear_slip_step_error_m = 1e-8\nnear_slip_utilisation = 0.5\n",
    );
    let count = |text: &str, label: &str| -> Option<u64> {
        let at = text.find(label)? + label.len();
        text[at..]
            .trim_start()
            .split(|c: char| !c.is_ascii_digit())
            .next()?
            .parse()
            .ok()
    };
    let line = with
        .lines()
        .find(|l| l.contains("local error bound"))
        .expect(&with);
    let near = count(line, "steps planned under the near-slip bound").expect(line);
    // `steps (MODE): N steps, …`
    let total: u64 = line
        .split(")): ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect(line);
    assert!(near > 0 && near < total, "{near} of {total} steps: {with}");
    let without = run("plain.toml", "");
    assert!(!without.contains("near-slip"), "{without}");
}

#[test]
fn a_bad_table_value_is_named_with_file_key_and_line_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{TINY}[camera]\nperiod_s = -0.1\n");
    let sc = write(&dir, "bad.toml", &text);
    let line = text
        .lines()
        .position(|l| l.starts_with("period_s"))
        .unwrap()
        + 1;
    Command::cargo_bin("mobipulator")
        .unwrap()
        .args(["simulate", sc.to_str().unwrap(), "--out"])
        .arg(dir.path().join("x.csv"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains(format!(
            "bad.toml:{line}:1: key 'camera.period_s'"
        )));

    let text =
        format!("{TINY}[physics]\nwheels = [{{}}, {{ radius_offset_m = -1.0 }}, {{}}, {{}}]\n");
    let sc = write(&dir, "bad2.toml", &text);
    let line = text.lines().position(|l| l.starts_with("wheels")).unwrap() + 1;
    Command::cargo_bin("mobipulator")
        .unwrap()
        .args(["simulate", sc.to_str().unwrap()])
        .assert()
        .code(2)
        .stderr(predicate::str::contains(format!("bad2.toml:{line}:")))
        .stderr(predicate::str::contains(
            "physics.wheels[1].radius_offset_m",
        ));

    let text = format!("{TINY}[camera]\nframe_rate = 10\n");
    let sc = write(&dir, "bad3.toml", &text);
    Command::cargo_bin("mobipulator")
        .unwrap()
        .args(["simulate", sc.to_str().unwrap()])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("frame_rate"));

    Command::cargo_bin("mobipulator")
        .unwrap()
        .args(["simulate", "--plant", "magic"])
        .assert()
        .code(2);
}
