//! The batch's files: the typed table reads and writes the committed baseline to its own bytes; a
//! batch's identity keeps `--resume` and `merge` from mixing batches; the journal survives repeated
//! interruptions.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mobipulator::batch::summary::summarise;
use mobipulator::batch::trials::metric_schema;
use mobipulator::batch::{
    load_identity, merge_dirs, run_batch, trials::LoopTrial, BatchSpec, Shard, TrialReader,
    TrialWriter,
};
use mobipulator::scenario::sampling::Template;

mod common;

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn spec(out: &Path, trials: usize) -> BatchSpec {
    BatchSpec {
        trials,
        seed: 3,
        jobs: 2,
        out: out.to_path_buf(),
        resume: false,
        shard: None,
        progress: false,
    }
}

#[test]
fn the_committed_baseline_reads_and_writes_to_its_own_bytes() {
    let levels: Vec<PathBuf> = std::fs::read_dir(repo("results/baselines/friction_sweep"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("trials.csv").exists())
        .collect();
    assert!(levels.len() >= 2, "{levels:?}");
    for dir in levels {
        let trials = std::fs::read(dir.join("trials.csv")).unwrap();
        let rd = TrialReader::new(&trials[..], &metric_schema(), "trials.csv").unwrap();
        let columns = rd.columns().clone();
        let rows: Vec<_> = rd.map(Result::unwrap).collect();
        assert!(!rows.is_empty());
        let w = TrialWriter::new(columns.clone());
        let mut out = w.header();
        for r in &rows {
            out.extend(w.row(r));
        }
        assert!(out == trials, "{}: trials.csv changed", dir.display());
        let meta = load_identity(&dir).unwrap();
        let summary =
            mobipulator::files::csv_bytes(&summarise(&columns, &rows, &meta.scenario)).unwrap();
        assert!(
            summary == std::fs::read(dir.join("summary.csv")).unwrap(),
            "{}: summary.csv changed",
            dir.display()
        );
    }
}

fn template(extra: &str) -> Template {
    let text = common::r_turn_scenario("same_name", 3.0, extra);
    Template::parse(&text, "same_name.toml", "same_name").unwrap()
}

#[test]
fn resume_and_merge_refuse_another_scenario_of_the_same_name() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (template(""), template("[controller]\nalpha_gain = 250.0\n"));
    let out = d.path().join("one");
    run_batch(&a, &LoopTrial, &spec(&out, 4)).unwrap();
    let mut again = spec(&out, 4);
    again.resume = true;
    // The same batch resumes (to nothing left to do)...
    run_batch(&a, &LoopTrial, &again).unwrap();
    // ...another content under the same name, seed and trials does not.
    let e = run_batch(&b, &LoopTrial, &again).unwrap_err().to_string();
    assert!(
        e.contains("different batch") && e.contains("scenario content"),
        "{e}"
    );
    // Shards of two contents do not merge.
    let mut dirs = Vec::new();
    for (k, t) in [(1, &a), (2, &b)] {
        let p = d.path().join(format!("s{k}"));
        let mut s = spec(&p, 4);
        s.shard = Some(Shard { part: k, count: 2 });
        run_batch(t, &LoopTrial, &s).unwrap();
        dirs.push(p);
    }
    let refs: Vec<&Path> = dirs.iter().map(PathBuf::as_path).collect();
    let e = merge_dirs(&refs, &d.path().join("m"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("another batch") && e.contains("scenario content"),
        "{e}"
    );
    // The identity rebuilds the template a trial was drawn from.
    let meta = load_identity(&out).unwrap();
    assert_eq!(meta.template().unwrap().resolved_text(), a.resolved_text());
}

/// Waits until the journal in `dir` holds more than `lines` lines, then kills the batch.
fn kill_after(mut child: std::process::Child, dir: &Path, lines: usize) -> bool {
    let journal = dir.join("trials.journal.csv");
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(60) {
        if let Ok(Some(_)) = child.try_wait() {
            return false;
        }
        let n = std::fs::read(&journal)
            .map(|b| b.iter().filter(|c| **c == b'\n').count())
            .unwrap_or(0);
        if n > lines {
            child.kill().unwrap();
            child.wait().unwrap();
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().ok();
    child.wait().ok();
    false
}

/// Cuts the journal in the middle of its last line, as a kill during a write leaves it.
fn tear(dir: &Path) {
    let p = dir.join("trials.journal.csv");
    let mut b = std::fs::read(&p).unwrap();
    let last = b[..b.len() - 1].iter().rposition(|c| *c == b'\n').unwrap();
    b.truncate(last + 1 + (b.len() - last) / 2);
    std::fs::write(&p, b).unwrap();
}

#[test]
fn a_torn_journal_survives_two_interruptions_and_resumes_to_the_same_bytes() {
    let d = tempfile::tempdir().unwrap();
    let sc = d.path().join("mc.toml");
    std::fs::write(&sc, common::r_turn_scenario("mc", 3.0, "")).unwrap();
    let run = |out: &Path, resume: bool| {
        let mut c = std::process::Command::new(assert_cmd::cargo::cargo_bin("mobipulator"));
        c.args([
            "batch",
            sc.to_str().unwrap(),
            "--trials",
            "60",
            "--seed",
            "4",
        ])
        .args(["--jobs", "1", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
        if resume {
            c.arg("--resume");
        }
        c
    };
    let whole = d.path().join("whole");
    assert!(run(&whole, false).status().unwrap().success());
    let cut = d.path().join("cut");
    let mut interrupted = 0;
    // Killed after a few trials, torn; resumed, killed again later, torn again; then finished.
    if kill_after(run(&cut, false).spawn().unwrap(), &cut, 6) {
        tear(&cut);
        interrupted += 1;
        if kill_after(run(&cut, true).spawn().unwrap(), &cut, 20) {
            tear(&cut);
            interrupted += 1;
        }
    }
    assert!(run(&cut, true).status().unwrap().success());
    for f in ["trials.csv", "summary.csv", "batch.toml"] {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(cut.join(f)).unwrap(),
            "{f} differs after {interrupted} interruption(s)"
        );
    }
    eprintln!("interrupted {interrupted} time(s)");
    assert!(
        interrupted >= 1,
        "the batch finished before it could be killed"
    );
}
