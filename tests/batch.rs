//! Batches: same bytes for any thread count, shards that merge into a single run, resume after an
//! interruption, failed trials recorded without stopping the batch.

use std::path::{Path, PathBuf};

use mobipulator::batch::journal::frame;
use mobipulator::batch::{
    merge_dirs, run_batch, trials::LoopTrial, BatchSpec, MetricKind, MetricSpec, Shard,
    TrialReader, TrialRunner, Value,
};
use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::Scenario;

mod common;

static SCENARIO: std::sync::LazyLock<String> = std::sync::LazyLock::new(|| {
    common::r_turn_scenario(
        "mc",
        4.0,
        "[controller]\nalpha_gain = { uniform = [200.0, 400.0] }\n",
    )
});

fn template() -> Template {
    Template::parse(&SCENARIO, "mc.toml", "mc").unwrap()
}

fn spec(out: &Path, trials: usize, jobs: usize) -> BatchSpec {
    BatchSpec {
        trials,
        seed: 7,
        jobs,
        out: out.to_path_buf(),
        resume: false,
        shard: None,
        progress: false,
    }
}

fn read(dir: &Path, f: &str) -> Vec<u8> {
    std::fs::read(dir.join(f)).unwrap()
}

fn same_outputs(a: &Path, b: &Path) {
    for f in ["trials.csv", "summary.csv", "batch.toml"] {
        assert_eq!(
            read(a, f),
            read(b, f),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn output_bytes_do_not_depend_on_the_number_of_threads() {
    let d = tempfile::tempdir().unwrap();
    let (one, three): (PathBuf, PathBuf) = (d.path().join("j1"), d.path().join("j3"));
    run_batch(&template(), &LoopTrial, &spec(&one, 12, 1)).unwrap();
    run_batch(&template(), &LoopTrial, &spec(&three, 12, 3)).unwrap();
    same_outputs(&one, &three);
    // Trials really differ from each other (the draws are per trial).
    let text = String::from_utf8(read(&one, "trials.csv")).unwrap();
    let thetas: std::collections::BTreeSet<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(5).unwrap())
        .collect();
    assert_eq!(thetas.len(), 12);
}

#[test]
fn shards_merge_into_the_bytes_of_a_single_run() {
    let d = tempfile::tempdir().unwrap();
    let whole = d.path().join("whole");
    run_batch(&template(), &LoopTrial, &spec(&whole, 10, 2)).unwrap();
    let mut parts = Vec::new();
    for k in 1..=3 {
        let p = d.path().join(format!("s{k}"));
        let mut s = spec(&p, 10, 1);
        s.shard = Some(Shard { part: k, count: 3 });
        run_batch(&template(), &LoopTrial, &s).unwrap();
        parts.push(p);
    }
    let merged = d.path().join("merged");
    let dirs: Vec<&Path> = parts.iter().map(|p| p.as_path()).collect();
    merge_dirs(&dirs, &merged).unwrap();
    same_outputs(&whole, &merged);
    // A missing shard is refused.
    let e = merge_dirs(&dirs[..2], &d.path().join("m2")).unwrap_err();
    assert!(e.to_string().contains("shards missing: 3/3"), "{e}");
}

#[test]
fn resume_after_an_interruption_completes_to_the_same_bytes() {
    let d = tempfile::tempdir().unwrap();
    let whole = d.path().join("whole");
    run_batch(&template(), &LoopTrial, &spec(&whole, 8, 2)).unwrap();
    // An interrupted batch: its journal holds the header lines, some finished trials in the order
    // they finished, and half a line that was being written when it was killed.
    let cut = d.path().join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    let trials = String::from_utf8(read(&whole, "trials.csv")).unwrap();
    let lines: Vec<&str> = trials.lines().collect();
    let meta = std::fs::read_to_string(whole.join("batch.toml")).unwrap();
    let hash = meta
        .lines()
        .find_map(|l| l.strip_prefix("content_hash = "))
        .unwrap()
        .trim_matches('"');
    let head = format!(
        "batch scenario=mc content={hash} seed=7 trials=8 shard= version={}",
        mobipulator::batch::HARNESS_VERSION
    );
    let mut journal = frame(head.as_bytes());
    journal.extend(frame(format!("{}\n", lines[0]).as_bytes()));
    for l in [lines[3], lines[1], lines[6]] {
        journal.extend(frame(format!("{l}\n").as_bytes()));
    }
    let torn = frame(format!("{}\n", lines[2]).as_bytes());
    journal.extend(&torn[..torn.len() / 2]);
    std::fs::write(cut.join("trials.journal.csv"), journal).unwrap();
    let mut s = spec(&cut, 8, 2);
    s.resume = true;
    let t = run_batch(&template(), &LoopTrial, &s).unwrap();
    assert_eq!((t.trials, t.ran), (8, 8));
    same_outputs(&whole, &cut);
    assert!(!cut.join("trials.journal.csv").exists());
}

/// Panics on one trial and fails another: both are rows with their reasons, the rest run.
struct Flaky;
impl TrialRunner for Flaky {
    fn metrics(&self) -> Vec<MetricSpec> {
        vec![MetricSpec::new("value", MetricKind::Number)]
    }
    fn run(&self, sc: &Scenario, _seed: u64) -> Result<Vec<Value>, String> {
        let g = sc.file.controller.alpha_gain;
        if g < 230.0 {
            panic!("gain {g} too low for this test");
        }
        if g > 370.0 {
            return Err(format!("diverged: state not finite at gain {g}"));
        }
        Ok(vec![Value::Number(g)])
    }
}

#[test]
fn a_failing_trial_is_recorded_and_the_batch_goes_on() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("flaky");
    let t = run_batch(&template(), &Flaky, &spec(&out, 30, 2)).unwrap();
    // The rows are in trials.csv, typed by the runner's metrics.
    let csv = out.join("trials.csv");
    let rows: Vec<_> = TrialReader::new(
        std::fs::File::open(&csv).unwrap(),
        &Flaky.metrics(),
        "trials.csv",
    )
    .unwrap()
    .collect::<Result<_, _>>()
    .unwrap();
    assert_eq!(rows.len(), t.trials);
    let failed = |prefix: &str| {
        rows.iter()
            .filter(|r| r.failure.as_deref().is_some_and(|f| f.starts_with(prefix)))
            .count()
    };
    let (panicked, diverged) = (failed("panicked: gain"), failed("diverged"));
    let fine = t.ran;
    assert_eq!(fine, rows.iter().filter(|r| r.failure.is_none()).count());
    assert!(
        panicked > 0 && diverged > 0 && fine > 0,
        "{panicked} {diverged} {fine}"
    );
    assert_eq!(panicked + diverged + fine, 30);
    let summary = String::from_utf8(read(&out, "summary.csv")).unwrap();
    let ok_row = summary.lines().find(|l| l.starts_with("mc,ok,")).unwrap();
    assert!(ok_row.contains(&format!(",{fine},")), "{ok_row}");
}

#[test]
fn a_bad_distribution_is_refused_before_any_trial() {
    let e = Template::parse("[robot]\nc = { normal = [0.012] }\n", "bad.toml", "bad").unwrap_err();
    assert!(
        e.to_string().contains("bad.toml:2:5") && e.to_string().contains("robot.c"),
        "{e}"
    );
    // An impossible nominal scenario too: its start is outside H.
    let e = Template::parse(
        "[start]\nx_r = { uniform = [-0.01, 0.01] }\n",
        "bad.toml",
        "bad",
    )
    .unwrap_err();
    assert_eq!(e.key(), Some("start.x_r"));
}

#[test]
fn a_trial_reaches_its_goal_only_within_the_goal_tolerance() {
    // One ideal-model trial, judged with the default goal tolerance and with one tighter than where
    // it ends: it completes and succeeds either way, but only under the first is the sheet at its
    // goal.
    let run = |simulation_keys: &str| {
        let text = SCENARIO
            .replace(
                "theta_r_deg = { normal = [-82.0, 4.0] }",
                "theta_r_deg = -82.0",
            )
            .replace("alpha_gain = { uniform = [200.0, 400.0] }", "")
            .replace(
                "plant = \"kinematic\"",
                &format!("plant = \"kinematic\"\n{simulation_keys}"),
            );
        let sc = Scenario::from_toml(&text, "goal.toml", "goal").unwrap();
        let names = LoopTrial.metrics();
        let cells = LoopTrial.run(&sc, 1).unwrap();
        let get = |name: &str| cells[names.iter().position(|n| n.name == name).unwrap()].field();
        (
            [get("success"), get("completed"), get("goal_reached")],
            get("start_goal_position_error_m").parse::<f64>().unwrap(),
        )
    };
    let (flags, err) = run("");
    assert_eq!(flags, ["true", "true", "true"], "{err}");
    assert!(err > 0.0 && err < 0.02, "{err}");
    let (flags, _) = run(&format!("goal_tolerance_m = {:e}", err / 2.0));
    assert_eq!(flags, ["true", "true", "false"]);
}

#[test]
fn a_batch_resumed_with_loci_or_trajectories_writes_them_for_the_trials_already_done() {
    let d = tempfile::tempdir().unwrap();
    let sc = d.path().join("mc.toml");
    std::fs::write(&sc, &*SCENARIO).unwrap();
    let batch = |out: &str, extra: &[&str]| {
        assert_cmd::Command::cargo_bin("mobipulator")
            .unwrap()
            .current_dir(d.path())
            .args([
                "batch", "mc.toml", "--trials", "4", "--seed", "7", "--jobs", "2",
            ])
            .args(["--out", out])
            .args(extra)
            .assert()
            .success();
    };
    // Files of a batch that kept them from the start, against one that started without them and
    // was resumed (finished, then resumed) with them.
    batch("whole", &["--loci", "--trajectories", "all"]);
    batch("later", &[]);
    batch("later", &["--resume", "--loci", "--trajectories", "all"]);
    let w = d.path().join("whole");
    let l = d.path().join("later");
    for f in ["trials.csv", "summary.csv", "batch.toml"] {
        assert_eq!(read(&w, f), read(&l, f), "{f}");
    }
    for folder in ["loci", "trajectories"] {
        let (a, b) = (
            common::folder_files(&w.join(folder)),
            common::folder_files(&l.join(folder)),
        );
        assert_eq!(a.len(), 4, "{folder}");
        assert!(a == b, "{folder}: the resumed batch's files differ");
    }
    // Only the failed trials' trajectories: the same set either way.
    batch("wf", &["--trajectories", "failed"]);
    batch("lf", &[]);
    batch("lf", &["--resume", "--trajectories", "failed"]);
    let (a, b) = (
        common::folder_files(&d.path().join("wf/trajectories")),
        common::folder_files(&d.path().join("lf/trajectories")),
    );
    assert!(
        a == b,
        "{:?} against {:?}",
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    // Resumed again with nothing missing, no trial runs again: the files stand as they were.
    let before = common::folder_files(&l.join("loci"));
    batch("later", &["--resume", "--loci"]);
    assert!(before == common::folder_files(&l.join("loci")));
}
