//! `docs/data-files.md` documents every column of every CSV the harness writes: the headers are read
//! from files the binary writes, so a new column without its line in the page fails here.

use std::path::{Path, PathBuf};

use assert_cmd::Command;

mod common;

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn header(p: &Path) -> Vec<String> {
    csv::Reader::from_path(p)
        .unwrap()
        .headers()
        .unwrap()
        .iter()
        .map(String::from)
        .collect()
}

fn assert_documented(doc: &str, file: &str, cols: &[String]) {
    let missing: Vec<&String> = cols
        .iter()
        .filter(|c| !doc.contains(&format!("| `{c}` |")))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/data-files.md has no line for these columns of {file}: {missing:?}"
    );
}

#[test]
fn every_column_of_every_csv_is_documented() {
    let doc = std::fs::read_to_string(repo("docs/data-files.md")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("r.toml");
    std::fs::write(&sc, common::r_turn_scenario("doc", 1.0, "")).unwrap();

    let traj = dir.path().join("t.csv");
    let code = Command::cargo_bin("mobipulator")
        .unwrap()
        .args([
            "simulate",
            repo("scenarios/switch_q.toml").to_str().unwrap(),
        ])
        .args(["--plant", "kinematic", "--out", traj.to_str().unwrap()])
        .output()
        .unwrap()
        .status
        .code();
    assert!(matches!(code, Some(0 | 1)), "{code:?}");
    assert_documented(&doc, "the trajectory CSV", &header(&traj));

    let out = dir.path().join("batch");
    Command::cargo_bin("mobipulator")
        .unwrap()
        .args(["batch", sc.to_str().unwrap(), "--trials", "2", "--loci"])
        .args(["--out", out.to_str().unwrap()])
        .assert()
        .success();
    let trials = header(&out.join("trials.csv"));
    // The drawn keys stand between `failure` and the metrics; the page documents them as a group.
    let failure = trials.iter().position(|c| c == "failure").unwrap();
    let drawn = trials
        .iter()
        .position(|c| c == "start.theta_r_deg")
        .unwrap();
    assert_eq!(drawn, failure + 1, "{trials:?}");
    let fixed: Vec<String> = trials
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != drawn)
        .map(|(_, c)| c.clone())
        .collect();
    assert_documented(&doc, "trials.csv", &fixed);
    assert_documented(&doc, "summary.csv", &header(&out.join("summary.csv")));
    assert_documented(&doc, "loci", &header(&out.join("loci/trial_0000.csv")));
}
