//! The CI gate catches a real regression: a deliberately weakened controller makes `check` exit 1
//! against the committed baseline. (`.ci/run` runs `check` on the real controller, which must exit 0.)

use std::path::PathBuf;

use assert_cmd::Command;
use predicates::prelude::*;

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

#[test]
fn a_controller_servoing_to_l_max_fails_the_gate() {
    let d = tempfile::tempdir().unwrap();
    // The gate's own scenario with the tracking policy moved from L_mid (eq. 15) to L_max: a wheel
    // rides at an edge of the sheet, where slip and camera noise push it over. A controller that gets
    // stuck would spend its whole bracket budget at the pinch on the slow physics plant, so the weak
    // one is given two repetitions (its time budget follows: 3 × the path plus the brackets); running
    // out of them is a failed trial too.
    let weak = d.path().join("weak.toml");
    std::fs::write(
        &weak,
        format!(
            "name = \"friction_sweep\"\nbase = \"{}\"\n[controller]\nalpha_policy = \"max\"\nend_margin_fraction = 0.0\nend_margin_m = 0.0\nmax_repetitions = 2\n",
            repo("scenarios/ci/friction_sweep.toml").display()
        ),
    )
    .unwrap();
    let gate = std::fs::read_to_string(repo("scenarios/ci/gate.toml")).unwrap();
    let gate = gate
        .replace(
            "scenario = \"friction_sweep.toml\"",
            &format!("scenario = \"{}\"", weak.display()),
        )
        .replace(
            "baseline = \"../../results/baselines/friction_sweep\"",
            &format!(
                "baseline = \"{}\"",
                repo("results/baselines/friction_sweep").display()
            ),
        );
    assert!(
        gate.contains(&weak.display().to_string()),
        "the gate file's scenario line moved"
    );
    // Only the levels the baseline tolerates are judged; the highest is among them (asserted below
    // through the printed baseline level), so the test runs that level alone to stay quick.
    let second = gate
        .match_indices("[[level]]")
        .nth(1)
        .map_or(gate.len(), |(i, _)| i);
    let gate = gate[..second].to_string();
    let first = gate
        .split("[[level]]")
        .nth(1)
        .and_then(|l| l.split("name = \"").nth(1))
        .and_then(|l| l.split('"').next())
        .expect("the gate's first level has a name")
        .to_string();
    let gate_path = d.path().join("gate.toml");
    std::fs::write(&gate_path, gate).unwrap();
    let junit = d.path().join("junit.xml");
    Command::cargo_bin("mobipulator")
        .unwrap()
        .args([
            "check",
            gate_path.to_str().unwrap(),
            "--out",
            d.path().join("out").to_str().unwrap(),
            "--junit",
            junit.to_str().unwrap(),
        ])
        .assert()
        .code(1)
        .stdout(
            predicate::str::contains(format!("REGRESSION level {first}")).and(
                predicate::str::contains(format!(
                    "lowest friction level at which the controller still works: none (baseline: {first})"
                )),
            ),
        );
    // The JUnit report: the level is a suite whose `works` case and success-rate case failed, with
    // the rates in the failure text.
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let suite = doc
        .descendants()
        .find(|n| n.has_tag_name("testsuite"))
        .expect("a suite per level");
    assert_eq!(
        suite.attribute("name"),
        Some(format!("check level {first}").as_str())
    );
    let failed: Vec<&str> = suite
        .children()
        .filter(|c| c.has_tag_name("testcase"))
        .filter(|c| c.children().any(|n| n.has_tag_name("failure")))
        .filter_map(|c| c.attribute("name"))
        .collect();
    assert!(failed.contains(&"works"), "{failed:?} in {xml}");
    let works = suite
        .descendants()
        .find(|n| n.has_tag_name("failure"))
        .and_then(|f| f.text())
        .unwrap();
    assert!(
        works.contains("success rate") && works.contains("at least 0.3"),
        "{works}"
    );
}

/// The committed gate with its scenario and baseline as absolute paths, written to `dir`, its text
/// passed through `edit`.
fn gate_copy(dir: &std::path::Path, edit: impl Fn(String) -> String) -> PathBuf {
    let gate = std::fs::read_to_string(repo("scenarios/ci/gate.toml"))
        .unwrap()
        .replace(
            "scenario = \"friction_sweep.toml\"",
            &format!(
                "scenario = \"{}\"",
                repo("scenarios/ci/friction_sweep.toml").display()
            ),
        )
        .replace(
            "baseline = \"../../results/baselines/friction_sweep\"",
            &format!(
                "baseline = \"{}\"",
                repo("results/baselines/friction_sweep").display()
            ),
        );
    let p = dir.join("gate.toml");
    std::fs::write(&p, edit(gate)).unwrap();
    p
}

#[test]
fn a_level_the_scenario_refuses_is_named_at_its_line_of_the_gate_before_any_level_runs() {
    let d = tempfile::tempdir().unwrap();
    // The second level's kinetic friction above its static: refused, at the gate's line of that
    // level's `set`, before the first level's batch runs.
    let gate = gate_copy(d.path(), |g| {
        g.replacen(
            "\"physics.ring_on_paper.mu_kinetic\" = 0.8,",
            "\"physics.ring_on_paper.mu_kinetic\" = 1.5,",
            1,
        )
    });
    let text = std::fs::read_to_string(&gate).unwrap();
    let line = 1 + text
        .lines()
        .position(|l| l.contains("\"physics.ring_on_paper.mu_kinetic\" = 1.5"))
        .expect("the edit applied");
    let out = d.path().join("check");
    let refused = |gate: &std::path::Path| {
        let o = assert_cmd::Command::cargo_bin("mobipulator")
            .unwrap()
            .args(["check"])
            .arg(gate)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{err}");
        err
    };
    let err = refused(&gate);
    assert!(
        err.contains(&format!("line {line}: key 'level[1].set'"))
            && err.contains("level 'mu_1.00' sets 'physics.ring_on_paper.mu_kinetic' = 1.5")
            && err.contains("must not exceed"),
        "{err}"
    );
    assert!(!out.join("level_mu_1.20").exists(), "no level ran");
    // A misspelt key of a level: the same, with what is wrong.
    let gate = gate_copy(d.path(), |g| {
        g.replacen(
            "\"physics.ring_on_desk.mu_static\" = 0.9",
            "\"physics.ring_on_desk.mu_statik\" = 0.9",
            1,
        )
    });
    let err = refused(&gate);
    assert!(
        err.contains(&format!("line {line}: key 'level[1].set'"))
            && err.contains("mu_statik")
            && err.contains("does not set"),
        "{err}"
    );
}
