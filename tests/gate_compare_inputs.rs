//! `check`, `compare`, `merge` and `simulate` against inputs that would defeat them: an output
//! written over an input (the gate's baseline, a compared file, a shard, the scenario), gate and
//! tolerance values out of range, and trial tables that repeat or contradict themselves. Each is
//! refused with exit code 2 before anything runs or is written, naming the file, line, key or value.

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

/// Every file under `dir`, with its bytes, sorted by path.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(tree(&p));
        } else {
            let bytes = std::fs::read(&p).unwrap();
            out.push((p, bytes));
        }
    }
    out.sort();
    out
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if src.is_dir() {
            copy_tree(&src, &dst);
        } else {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}

/// The committed gate file with its scenario and baseline pointed into `dir`: the scenario by
/// absolute path, the baseline a copy of the committed one at `dir/baseline`. Returns the gate
/// file's path and the baseline folder.
fn gate_copy(dir: &Path, edit: impl Fn(String) -> String) -> (PathBuf, PathBuf) {
    let baseline = dir.join("baseline");
    copy_tree(&repo("results/baselines/friction_sweep"), &baseline);
    let text = std::fs::read_to_string(repo("scenarios/ci/gate.toml"))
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
            "baseline = \"baseline\"",
        );
    assert!(
        text.contains("baseline = \"baseline\""),
        "the gate file's baseline line moved"
    );
    let gate = dir.join("gate.toml");
    std::fs::write(&gate, edit(text)).unwrap();
    (gate, baseline)
}

#[test]
fn a_gate_run_into_its_own_baseline_is_refused_and_the_baseline_is_left_alone() {
    let d = tempfile::tempdir().unwrap();
    let (gate, baseline) = gate_copy(d.path(), |t| t);
    let before = tree(&baseline);
    for out in [baseline.clone(), baseline.join("level_mu_1.20")] {
        for update in [false, true] {
            let mut c = bin();
            c.args([
                "check",
                gate.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ]);
            if update {
                c.arg("--update-baseline");
            }
            c.assert().code(2).stderr(
                predicate::str::contains("--out")
                    .and(predicate::str::contains("the baseline folder"))
                    .and(predicate::str::contains("give another --out")),
            );
        }
    }
    assert_eq!(tree(&baseline), before, "the baseline was written");
}

#[test]
fn gate_values_out_of_range_are_refused_before_any_level_runs() {
    let d = tempfile::tempdir().unwrap();
    let cases: [(&str, &str, &str, &str); 6] = [
        (
            "trials = 10",
            "trials = 0",
            "trials",
            "0 is not a trial count",
        ),
        (
            "min_success_rate = 0.3",
            "min_success_rate = 1.5",
            "min_success_rate",
            "1.5 is not a rate from 0 to 1",
        ),
        (
            "min_success_rate = 0.3",
            "min_success_rate = nan",
            "min_success_rate",
            "NaN is not a rate",
        ),
        (
            "max_path_error_m = 0.08",
            "max_path_error_m = -1.0",
            "max_path_error_m",
            "-1 is not a finite length above 0",
        ),
        (
            "name = \"mu_1.00\"",
            "name = \"mu_1.20\"",
            "level[1].name",
            "'mu_1.20' names two levels",
        ),
        (
            "absolute = 0.002",
            "absolute = 0.002\nsignificance = -1.0",
            "tolerances.defaults.significance",
            "",
        ),
    ];
    for (i, (from, to, key, what)) in cases.iter().enumerate() {
        let sub = d.path().join(format!("case{i}"));
        std::fs::create_dir_all(&sub).unwrap();
        let (gate, _) = gate_copy(&sub, |t| {
            assert!(t.contains(from), "the gate file has no '{from}'");
            t.replacen(from, to, 1)
        });
        let out = sub.join("run");
        let assert = bin()
            .args([
                "check",
                gate.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .assert()
            .code(2);
        let err = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
        // A significance set inside [tolerances.defaults] is an unknown key there: refused by
        // name too (the key belongs in [tolerances]).
        if *key == "tolerances.defaults.significance" {
            assert!(err.contains("significance"), "case {i}: {err}");
        } else {
            assert!(
                err.contains(&format!("key '{key}'"))
                    && err.contains(what)
                    && err.contains("line "),
                "case {i}: {err}"
            );
        }
        assert!(err.contains("gate.toml"), "case {i}: {err}");
        assert!(!out.exists(), "case {i}: a level ran");
    }
    // A significance out of range where it belongs, in [tolerances].
    let sub = d.path().join("significance");
    std::fs::create_dir_all(&sub).unwrap();
    let (gate, _) = gate_copy(&sub, |t| {
        t.replacen(
            "[tolerances.defaults]",
            "[tolerances]\nsignificance = -1.0\n\n[tolerances.defaults]",
            1,
        )
    });
    bin()
        .args([
            "check",
            gate.to_str().unwrap(),
            "--out",
            sub.join("run").to_str().unwrap(),
        ])
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("key 'tolerances.significance'")
                .and(predicate::str::contains("-1 is not a significance level")),
        );
}

#[test]
fn a_baseline_of_other_trials_or_another_seed_is_refused_before_the_sweep() {
    let d = tempfile::tempdir().unwrap();
    for (i, (from, to)) in [("trials = 10", "trials = 2"), ("seed = 1", "seed = 2")]
        .into_iter()
        .enumerate()
    {
        let sub = d.path().join(format!("case{i}"));
        std::fs::create_dir_all(&sub).unwrap();
        let (gate, _) = gate_copy(&sub, |t| t.replacen(from, to, 1));
        let out = sub.join("run");
        bin()
            .args([
                "check",
                gate.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .assert()
            .code(2)
            .stderr(
                predicate::str::contains("holds 10 trials of seed 1")
                    .and(predicate::str::contains("--update-baseline")),
            );
        assert!(!out.exists(), "a level ran");
    }
}

/// A 4-trial batch of the quick R turn into `dir/name`, as CSV text of its `trials.csv`.
fn quick_batch(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let sc = dir.join("mc.toml");
    if !sc.exists() {
        std::fs::write(&sc, common::r_turn_scenario("mc", 3.0, "")).unwrap();
    }
    let out = dir.join(name);
    bin()
        .args(["batch", sc.to_str().unwrap(), "--trials", "4", "--out"])
        .arg(&out)
        .args(extra)
        .assert()
        .success();
    out
}

#[test]
fn tolerances_out_of_range_or_of_the_wrong_kind_are_refused_with_line_and_key() {
    let d = tempfile::tempdir().unwrap();
    let base = quick_batch(d.path(), "base", &[]);
    let cases = [
        ("significance = -1.0\n", "line 1: key 'significance'"),
        ("significance = nan\n", "key 'significance'"),
        (
            "[defaults]\nrelative = nan\n",
            "line 2: key 'defaults.relative'",
        ),
        (
            "[defaults]\nrelative = -0.1\n",
            "key 'defaults.relative': -0.1 is not",
        ),
        (
            "[defaults]\nrate_drop = 2.0\n",
            "key 'defaults.rate_drop': 2 is not",
        ),
        (
            "[metrics.max_position_deviation_m]\nrate_drop = 0.1\n",
            "sets 'rate_drop', which does not apply to a continuous metric",
        ),
        (
            "[metrics.success]\nrelative = 0.1\n",
            "sets 'relative', which does not apply to a rate",
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let tol = d.path().join(format!("tol{i}.toml"));
        std::fs::write(&tol, text).unwrap();
        bin()
            .args([
                "compare",
                base.to_str().unwrap(),
                base.to_str().unwrap(),
                "--tolerances",
            ])
            .arg(&tol)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(*want));
    }
}

#[test]
fn tables_that_repeat_or_contradict_themselves_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let base = quick_batch(d.path(), "base", &[]);
    let trials = std::fs::read_to_string(base.join("trials.csv")).unwrap();
    let lines: Vec<&str> = trials.lines().collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let edit_cell = |line: &str, c: usize, v: &str| {
        let mut f: Vec<String> = line.split(',').map(String::from).collect();
        f[c] = v.to_string();
        f.join(",")
    };
    let sp = col("switching_points");
    let scen = col("scenario");
    let cases: Vec<(String, &str)> = vec![
        // A trial twice.
        (
            format!("{}\n{}\n{}\n", lines[0], lines[1], lines[1]),
            "trial 0 after trial 0",
        ),
        // A negative count.
        (
            format!("{}\n{}\n", lines[0], edit_cell(lines[1], sp, "-3.0")),
            "is not a count",
        ),
        // A fractional count.
        (
            format!("{}\n{}\n", lines[0], edit_cell(lines[1], sp, "1.5")),
            "is not a count",
        ),
        // A row of another scenario.
        (
            format!(
                "{}\n{}\n{}\n",
                lines[0],
                lines[1],
                edit_cell(lines[2], scen, "other")
            ),
            "scenario 'other' in a table of scenario 'mc'",
        ),
        // A column twice.
        (
            format!("{},success\n{},true\n", lines[0], lines[1]),
            "column 'success' appears twice",
        ),
        // A header only.
        (format!("{}\n", lines[0]), "holds no trials"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let f = d.path().join(format!("cand{i}.csv"));
        std::fs::write(&f, text).unwrap();
        bin()
            .args(["compare", base.to_str().unwrap()])
            .arg(&f)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(*want));
    }
    // summary.csv: a metric twice, or a row of another scenario.
    let summary = std::fs::read_to_string(base.join("summary.csv")).unwrap();
    let sl: Vec<&str> = summary.lines().collect();
    let twice = format!("{}\n{}\n{}\n{}\n", sl[0], sl[1], sl[2], sl[2]);
    let other = format!(
        "{}\n{}\n{}\n",
        sl[0],
        sl[1],
        sl[2].replacen("mc,", "other,", 1)
    );
    assert!(
        sl[2].starts_with("mc,"),
        "summary rows start with the scenario: {}",
        sl[2]
    );
    for (text, want) in [
        (twice, "appears twice"),
        (other, "scenario 'other' in a summary"),
    ] {
        let f = d.path().join("summary_cand.csv");
        std::fs::write(&f, text).unwrap();
        bin()
            .args(["compare", base.to_str().unwrap()])
            .arg(&f)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(want));
    }
}

#[test]
fn outputs_over_their_own_inputs_are_refused_and_the_inputs_kept() {
    let d = tempfile::tempdir().unwrap();
    let base = quick_batch(d.path(), "base", &[]);
    let cand = quick_batch(d.path(), "cand", &["--seed", "2"]);
    let cand_csv = cand.join("trials.csv");
    let before = std::fs::read(&cand_csv).unwrap();
    // compare --out onto the candidate (given as a folder or as its file).
    for c in [&cand, &cand_csv] {
        bin()
            .args([
                "compare",
                base.to_str().unwrap(),
                c.to_str().unwrap(),
                "--out",
            ])
            .arg(&cand_csv)
            .assert()
            .code(2)
            .stderr(predicate::str::contains("the same place as the candidate"));
    }
    assert_eq!(std::fs::read(&cand_csv).unwrap(), before);
    // merge --out onto one of its shards.
    let sh: Vec<PathBuf> = (1..=2)
        .map(|k| quick_batch(d.path(), &format!("sh{k}"), &["--shard", &format!("{k}/2")]))
        .collect();
    let shard_before = tree(&sh[0]);
    bin()
        .arg("merge")
        .args(&sh)
        .arg("--out")
        .arg(&sh[0])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("the same place as the shard"));
    assert_eq!(tree(&sh[0]), shard_before);
    // simulate --out onto its scenario.
    let sc = d.path().join("mc.toml");
    let sc_before = std::fs::read(&sc).unwrap();
    let plain = d.path().join("plain.toml");
    std::fs::write(
        &plain,
        common::r_turn_scenario("mc", 0.0, "").replace("{ normal = [-82.0, 0.0] }", "-82.0"),
    )
    .unwrap();
    let plain_before = std::fs::read(&plain).unwrap();
    bin()
        .args(["simulate"])
        .arg(&plain)
        .arg("--out")
        .arg(&plain)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("the same place as the scenario"));
    assert_eq!(std::fs::read(&plain).unwrap(), plain_before);
    assert_eq!(std::fs::read(&sc).unwrap(), sc_before);
}

#[test]
fn merge_copies_only_the_loci_of_the_trials_each_shard_holds() {
    let d = tempfile::tempdir().unwrap();
    let sh: Vec<PathBuf> = (1..=2)
        .map(|k| {
            quick_batch(
                d.path(),
                &format!("sh{k}"),
                &["--shard", &format!("{k}/2"), "--loci"],
            )
        })
        .collect();
    // A locus left in shard 1's folder by a larger batch, and one of a trial shard 2 holds.
    let stale = sh[0].join("loci/trial_0099.csv");
    std::fs::copy(sh[0].join("loci/trial_0000.csv"), &stale).unwrap();
    std::fs::copy(
        sh[0].join("loci/trial_0000.csv"),
        sh[0].join("loci/trial_0001.csv"),
    )
    .unwrap();
    let out = d.path().join("merged");
    bin()
        .arg("merge")
        .args(&sh)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let mut names: Vec<String> = std::fs::read_dir(out.join("loci"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "trial_0000.csv",
            "trial_0001.csv",
            "trial_0002.csv",
            "trial_0003.csv"
        ]
    );
    // Trial 1's locus is shard 2's own, not the copy planted in shard 1.
    assert_eq!(
        std::fs::read(out.join("loci/trial_0001.csv")).unwrap(),
        std::fs::read(sh[1].join("loci/trial_0001.csv")).unwrap()
    );
}

#[test]
fn jobs_out_of_range_are_refused_by_every_command_that_runs_trials() {
    for cmd in [
        vec!["check", "--jobs", "0"],
        vec!["check", "--jobs", "100000"],
        vec!["paper", "--jobs", "0"],
        vec!["calibrate", "--jobs", "0"],
    ] {
        bin()
            .args(&cmd)
            .assert()
            .code(2)
            .stderr(predicate::str::contains("--jobs"));
    }
}

#[test]
fn a_forced_merge_that_cannot_merge_leaves_the_folder_it_would_replace() {
    let d = tempfile::tempdir().unwrap();
    let sh1 = quick_batch(d.path(), "sh1", &["--shard", "1/2"]);
    // --out holds an earlier batch; shard 2/2 is missing, so the merge must fail before clearing.
    let held = quick_batch(d.path(), "held", &[]);
    let before = tree(&held);
    bin()
        .args(["merge", sh1.to_str().unwrap(), "--force", "--out"])
        .arg(&held)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("shards missing: 2/2"));
    assert_eq!(tree(&held), before);
}
