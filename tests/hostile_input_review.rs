//! Input a first-time user gives the binary by mistake, and output folders reused: flags out of
//! range, scenario keys that would not be used, bad distributions, folders that hold another batch,
//! figures drawn from a batch's own scenario. Each case exits 2 with a message naming the flag or the
//! file, key and line, or writes only files of the batch it ran, and never panics.

use std::path::{Path, PathBuf};
use std::time::Duration;

use assert_cmd::Command;

mod common;

fn bin() -> Command {
    let mut c = Command::cargo_bin("mobipulator").expect("binary built");
    // A flag that is not refused may start a search or a batch that runs for minutes; every case
    // here ends in well under this when it is refused or run as meant.
    c.timeout(Duration::from_secs(60));
    c
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// Runs `cmd`, expects exit 2 without a panic, and returns stderr.
fn refused(cmd: &mut Command) -> String {
    let o = cmd.output().expect("runs");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{cmd:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// Runs `simulate` with `args` and expects it to run (exit 0, a success, or 1, another outcome),
/// not to be refused.
fn simulated(args: &[&std::ffi::OsStr]) {
    let o = bin().arg("simulate").args(args).output().expect("runs");
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "simulate {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The R turn of `tests/common`, with a drawn θ_R, on the kinematic plant: a trial takes a few ms.
fn tiny(dir: &Path) -> PathBuf {
    let p = dir.join("tiny_turn.toml");
    std::fs::write(
        &p,
        common::r_turn_scenario("tiny_turn", 2.0, "loop = \"closed\"\n"),
    )
    .unwrap();
    p
}

fn batch(scenario: &Path, out: &Path, trials: usize, extra: &[&str]) -> Command {
    let mut c = bin();
    c.arg("batch")
        .arg(scenario)
        .args(["--jobs", "1", "--trials", &trials.to_string(), "--out"])
        .arg(out)
        .args(extra);
    c
}

#[test]
fn search_start_refuses_grids_that_would_hang_or_mean_nothing() {
    for (flag, value, says) in [
        ("--theta-step-deg", "0", "--theta-step-deg 0"),
        ("--theta-step-deg", "0.000001", "cells"),
        ("--theta-step-deg", "-5", "--theta-step-deg -5"),
        ("--theta-step-deg", "nan", "--theta-step-deg"),
        ("--theta-range-deg", "nan", "--theta-range-deg"),
        ("--theta-range-deg", "inf", "--theta-range-deg"),
        ("--theta-range-deg", "200", "--theta-range-deg 200"),
        ("--offsets-per-edge", "0", "--offsets-per-edge 0"),
        (
            "--offsets-per-edge",
            "1000000",
            "--offsets-per-edge 1000000",
        ),
    ] {
        let err = refused(
            bin()
                .arg("search-start")
                .arg(repo("scenarios/hexagon.toml"))
                .arg(format!("{flag}={value}")),
        );
        assert!(err.contains(says), "{flag} {value}: {err}");
    }
    // The ranges are in the help.
    let help = bin().args(["search-start", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("1 to 1000") && help.contains("100 000 cells"),
        "{help}"
    );
}

#[test]
fn batch_refuses_worker_and_trial_counts_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let sc = tiny(dir.path());
    for (flag, value, says) in [
        ("--jobs", "0", "leave --jobs out"),
        ("--jobs", "100000", "at most 256"),
        ("--jobs", "-1", "--jobs"),
        ("--trials", "0", "from 1 to 1000000"),
        ("--trials", "99999999999", "from 1 to 1000000"),
    ] {
        let err = refused(
            bin()
                .arg("batch")
                .arg(&sc)
                .arg("--out")
                .arg(dir.path().join("b"))
                .arg(format!("{flag}={value}")),
        );
        assert!(
            err.contains(flag) && err.contains(says),
            "{flag} {value}: {err}"
        );
        assert!(!dir.path().join("b").exists(), "nothing written");
    }
    let help = bin().args(["batch", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("1 to 256") && help.contains("1 to 1 000 000"),
        "{help}"
    );
}

#[test]
fn a_bad_distribution_gets_the_same_message_from_simulate_and_batch() {
    let dir = tempfile::tempdir().unwrap();
    let base = repo("scenarios/switch_q.toml");
    let write = |name: &str, value: &str| {
        let p = dir.path().join(name);
        std::fs::write(
            &p,
            format!(
                "base = {:?}\n[camera]\nposition_noise_std_m = {value}\n",
                base.display().to_string()
            ),
        )
        .unwrap();
        p
    };
    let lohi = write("lohi.toml", "{ uniform = [0.001, 0.0001] }");
    let gamma = write("gamma.toml", "{ gamma = [1, 2] }");
    for (file, says) in [
        (&lohi, "low must not exceed high"),
        (&gamma, "`gamma` is not a distribution"),
    ] {
        for cmd in ["simulate", "batch"] {
            let err = refused(
                bin()
                    .arg(cmd)
                    .arg(file)
                    .arg("--out")
                    .arg(dir.path().join("out")),
            );
            assert!(
                err.contains(says) && err.contains(":3:") && err.contains("position_noise_std_m"),
                "{cmd} {}: {err}",
                file.display()
            );
            assert!(!err.contains("invalid type: map"), "{err}");
        }
    }
    // The unknown name's message lists the forms a value may take.
    let err = refused(bin().arg("simulate").arg(&gamma));
    for form in [
        "normal = [mean, std]",
        "uniform = [low, high]",
        "truncated_normal",
    ] {
        assert!(err.contains(form), "{err}");
    }
}

#[test]
fn start_keys_the_start_search_replaces_are_refused_where_the_file_sets_both() {
    let dir = tempfile::tempdir().unwrap();
    let path = "[path]\nkind = \"waypoints\"\nreference_point = \"edge_plus_y\"\n\
                waypoints = [[0.0, 0.0, 0.0], [0.0, 0.0, -30.0]]\n";
    let both = dir.path().join("both.toml");
    std::fs::write(
        &both,
        format!("{path}[start]\nauto = true\ny_r = 0.1397\n[simulation]\nplant = \"kinematic\"\n"),
    )
    .unwrap();
    for cmd in ["simulate", "batch", "search-start"] {
        let err = refused(bin().current_dir(dir.path()).args([cmd, "both.toml"]).args(
            if cmd == "search-start" {
                vec![]
            } else {
                vec!["--out", "o"]
            },
        ));
        assert!(
            err.contains("both.toml:7:")
                && err.contains("start.y_r")
                && err.contains("start.auto = true` (line 6)")
                && err.contains("would not be used"),
            "{cmd}: {err}"
        );
    }
    // A file may turn the search on over a base that gives a start: it cannot unset the base's keys.
    let base = dir.path().join("base.toml");
    std::fs::write(
        &base,
        format!("{path}[start]\nx_r = -0.00338\ny_r = 0.1397\ntheta_r_deg = -82.0\n[simulation]\nplant = \"kinematic\"\n"),
    )
    .unwrap();
    let derived = dir.path().join("derived.toml");
    std::fs::write(&derived, "base = \"base.toml\"\n[start]\nauto = true\n").unwrap();
    simulated(&[
        derived.as_os_str(),
        "--out".as_ref(),
        dir.path().join("t.csv").as_os_str(),
    ]);
    // `--batch-seed` means nothing without `--trial`.
    let err = refused(
        bin()
            .arg("simulate")
            .arg(&derived)
            .args(["--batch-seed", "3"]),
    );
    assert!(err.contains("--trial"), "{err}");
    // The other way round: a file that writes a start over a base that searches it would not start
    // there. It is refused at the file's key, naming the base's `auto` line; `auto = false` in the
    // file lets it start there.
    let searching = dir.path().join("searching.toml");
    std::fs::write(
        &searching,
        format!("{path}[start]\nauto = true\n[simulation]\nplant = \"kinematic\"\n"),
    )
    .unwrap();
    let over = dir.path().join("over.toml");
    std::fs::write(&over, "base = \"searching.toml\"\n[start]\nx_r = 0.01\n").unwrap();
    let err = refused(bin().arg("simulate").arg(&over).args(["--out", "o"]));
    assert!(
        err.contains("over.toml:3:")
            && err.contains("start.x_r")
            && err.contains("searching.toml, line 6)")
            && err.contains("would not be used"),
        "{err}"
    );
    let unset = dir.path().join("unset.toml");
    std::fs::write(
        &unset,
        "base = \"searching.toml\"\n[start]\nauto = false\nx_r = -0.00338\ny_r = 0.1397\n\
         theta_r_deg = -82.0\n",
    )
    .unwrap();
    simulated(&[
        unset.as_os_str(),
        "--out".as_ref(),
        dir.path().join("u.csv").as_os_str(),
    ]);
}

#[test]
fn a_scenario_that_is_not_utf8_names_the_line_and_byte() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("latin1.toml");
    std::fs::write(&p, b"name = \"x\"\n[robot]\nc = 0.012 # \xb5m\n").unwrap();
    let err = refused(bin().arg("simulate").arg(&p));
    assert!(
        err.contains("latin1.toml:3:13") && err.contains("byte 31 (0xb5)") && err.contains("UTF-8"),
        "{err}"
    );
}

#[test]
fn a_batch_folder_holds_one_batch_and_none_of_an_older_ones_files() {
    let dir = tempfile::tempdir().unwrap();
    let sc = tiny(dir.path());
    let out = dir.path().join("b");
    batch(&sc, &out, 3, &["--loci"]).assert().success();
    let trials_csv = std::fs::read(out.join("trials.csv")).unwrap();

    // Another batch into the folder: refused, saying how to go on; the folder is as it was.
    let err = refused(&mut batch(&sc, &out, 2, &["--loci"]));
    assert!(
        err.contains("'tiny_turn' (3 trials, seed 1)")
            && err.contains("--resume")
            && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(out.join("trials.csv")).unwrap(), trials_csv);
    // --resume into it with another trial count: refused, naming what differs and --force.
    let err = refused(&mut batch(&sc, &out, 2, &["--loci", "--resume"]));
    assert!(
        err.contains("3 vs 2 trials") && err.contains("--force"),
        "{err}"
    );

    // --resume of the same batch keeps it, and removes what a killed writer left half-written.
    let partial = out.join("loci/trial_0001.csv.partial");
    std::fs::write(&partial, "t,x_p").unwrap();
    std::fs::write(out.join("trials.csv.partial"), "scenario").unwrap();
    batch(&sc, &out, 3, &["--loci", "--resume"])
        .assert()
        .success();
    assert!(!partial.exists() && !out.join("trials.csv.partial").exists());
    assert_eq!(std::fs::read(out.join("trials.csv")).unwrap(), trials_csv);

    // --force replaces it: the older batch's per-trial files go, files of the user's stay.
    std::fs::write(out.join("loci/trial_0099.csv"), "t,x_p,y_p,theta_p\n").unwrap();
    std::fs::write(out.join("loci/notes.txt"), "mine").unwrap();
    batch(&sc, &out, 2, &["--force"]).assert().success();
    let mut left: Vec<String> = std::fs::read_dir(out.join("loci"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["notes.txt"], "a batch without --loci leaves no loci");
    let rows = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    assert_eq!(rows.lines().count(), 3, "{rows}");

    // A replay checks batch.toml's content against its fingerprint.
    let meta = out.join("batch.toml");
    let text = std::fs::read_to_string(&meta).unwrap();
    let edited = text.replacen("-86.0", "-80.0", 1);
    assert_ne!(edited, text);
    std::fs::write(&meta, edited).unwrap();
    let err = refused(
        bin()
            .args(["simulate", "--trial", "0", "--batch"])
            .arg(&out)
            .arg("--out")
            .arg(dir.path().join("t.csv")),
    );
    assert!(
        err.contains("content_hash") && err.contains("batch.toml"),
        "{err}"
    );
}

#[test]
fn merge_refuses_an_unfinished_shard_and_a_folder_holding_a_batch() {
    let dir = tempfile::tempdir().unwrap();
    let sc = tiny(dir.path());
    let (s1, s2) = (dir.path().join("s1"), dir.path().join("s2"));
    batch(&sc, &s1, 4, &["--shard", "1/2", "--loci"])
        .assert()
        .success();
    batch(&sc, &s2, 4, &["--shard", "2/2", "--loci"])
        .assert()
        .success();
    // Shard 2 as a killed run leaves it: its journal, no batch.toml.
    let head = mobipulator::batch::journal::frame(
        b"batch scenario=tiny_turn content=0 seed=1 trials=4 shard=2/2 version=x",
    );
    let unfinished = dir.path().join("s2_killed");
    std::fs::create_dir_all(&unfinished).unwrap();
    std::fs::write(unfinished.join("trials.journal.csv"), head).unwrap();
    let merged = dir.path().join("m");
    let err = refused(
        bin()
            .arg("merge")
            .arg(&s1)
            .arg(&unfinished)
            .arg("--out")
            .arg(&merged),
    );
    assert!(
        err.contains("unfinished shard") && err.contains("shard 2/2") && err.contains("--resume"),
        "{err}"
    );
    // The same shard twice.
    let err = refused(
        bin()
            .arg("merge")
            .arg(&s1)
            .arg(&s1)
            .arg("--out")
            .arg(&merged),
    );
    assert!(err.contains("both shard 1/2"), "{err}");
    // Merged into a folder that holds stale loci of another batch: only the shards' loci remain.
    std::fs::create_dir_all(merged.join("loci")).unwrap();
    std::fs::write(merged.join("loci/trial_0099.csv"), "t,x_p,y_p,theta_p\n").unwrap();
    bin()
        .arg("merge")
        .arg(&s1)
        .arg(&s2)
        .arg("--out")
        .arg(&merged)
        .assert()
        .success();
    let mut loci: Vec<String> = std::fs::read_dir(merged.join("loci"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    loci.sort();
    assert_eq!(
        loci,
        [
            "trial_0000.csv",
            "trial_0001.csv",
            "trial_0002.csv",
            "trial_0003.csv"
        ]
    );
    // Again into the merged folder: refused without --force.
    let err = refused(
        bin()
            .arg("merge")
            .arg(&s1)
            .arg(&s2)
            .arg("--out")
            .arg(&merged),
    );
    assert!(err.contains("--force"), "{err}");
    bin()
        .arg("merge")
        .arg(&s1)
        .arg(&s2)
        .arg("--out")
        .arg(&merged)
        .arg("--force")
        .assert()
        .success();
}

/// `plot` of one batch's Fig. 6c, with `--scenarios` at `scenarios`; the other figures' scenarios are
/// given explicitly, so only the batch's figure depends on the folder.
fn plot_loci(batch: &Path, scenarios: &Path, out: &Path) -> std::process::Output {
    bin()
        .arg("plot")
        .arg("--scenarios")
        .arg(scenarios)
        .arg("--scenario")
        .arg(repo("scenarios/hexagon.toml"))
        .arg("--switching")
        .arg(repo("scenarios/switch_q.toml"))
        .arg("--gate")
        .arg(repo("scenarios/ci/gate.toml"))
        .arg("--loci")
        .arg(batch)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn plot_loci_draws_the_path_the_batch_ran_and_refuses_a_missing_locus() {
    let dir = tempfile::tempdir().unwrap();
    let sc = tiny(dir.path());
    let b = dir.path().join("b");
    batch(&sc, &b, 2, &["--loci"]).assert().success();
    // The scenarios folder holds the batch's scenario as it ran, another file of the same name, or
    // none: the figure is the same.
    let svgs: Vec<Vec<u8>> = ["same", "other", "none"]
        .iter()
        .map(|k| {
            let scen = dir.path().join(format!("scen_{k}"));
            std::fs::create_dir_all(&scen).unwrap();
            match *k {
                "same" => {
                    std::fs::copy(&sc, scen.join("tiny_turn.toml")).unwrap();
                }
                "other" => {
                    let text = std::fs::read_to_string(&sc).unwrap().replace(
                        "[[0.0, 0.0, 0.0], [0.0, 0.0, -86.0]]",
                        "[[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.05, 0.0, -86.0]]",
                    );
                    std::fs::write(scen.join("tiny_turn.toml"), text).unwrap();
                }
                _ => {}
            }
            let out = dir.path().join(format!("figs_{k}"));
            let o = plot_loci(&b, &scen, &out);
            assert!(
                o.status.success(),
                "{k}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            std::fs::read(out.join("fig6c_tiny_turn.svg")).unwrap()
        })
        .collect();
    assert!(svgs[0] == svgs[1] && svgs[1] == svgs[2]);

    // A trial that ran without its locus: refused, naming the file.
    std::fs::remove_file(b.join("loci/trial_0001.csv")).unwrap();
    let o = plot_loci(
        &b,
        &dir.path().join("scen_none"),
        &dir.path().join("figs_x"),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("trial_0001.csv") && err.contains("--loci"),
        "{err}"
    );

    // θ_R of Fig. 3 that is not a number.
    let err = refused(
        bin()
            .args(["plot", "--theta-r-deg", "nan", "--out"])
            .arg(dir.path().join("figs_nan")),
    );
    assert!(
        err.contains("--theta-r-deg") && !err.contains("H is empty"),
        "{err}"
    );
}

#[test]
fn view_names_a_folder_a_pose_that_is_not_a_number_and_labels_it_does_not_know() {
    let dir = tempfile::tempdir().unwrap();
    let err = refused(
        bin()
            .arg("view")
            .arg(dir.path())
            .arg("--out")
            .arg(dir.path().join("v.html")),
    );
    assert!(err.contains("is a folder; give a trajectory CSV"), "{err}");
    let csv = dir.path().join("t.csv");
    simulated(&[
        repo("scenarios/switch_q.toml").as_os_str(),
        "--plant".as_ref(),
        "kinematic".as_ref(),
        "--out".as_ref(),
        csv.as_os_str(),
    ]);
    bin()
        .arg("view")
        .arg(&csv)
        .arg("--out")
        .arg(dir.path().join("v.html"))
        .assert()
        .success();
    // x_p, then t, of the second row (line 3) made NaN; a surface and a mode the plants never
    // write.
    for (name, value, message) in [
        ("x_p", "NaN", "x_p = NaN"),
        ("t", "NaN", "t = NaN"),
        ("surface_3", "carpet", "surface_3 = 'carpet': not a surface"),
        ("mode", "hovering", "mode = 'hovering': not a drive mode"),
    ] {
        let mut rd = csv::Reader::from_path(&csv).unwrap();
        let header = rd.headers().unwrap().clone();
        let col = header.iter().position(|c| c == name).unwrap();
        let bad = dir.path().join(format!("nan_{name}.csv"));
        let mut wr = csv::Writer::from_path(&bad).unwrap();
        wr.write_record(&header).unwrap();
        for (k, r) in rd.records().enumerate() {
            let r = r.unwrap();
            let cells: Vec<&str> = r
                .iter()
                .enumerate()
                .map(|(i, c)| if k == 1 && i == col { value } else { c })
                .collect();
            wr.write_record(&cells).unwrap();
        }
        wr.flush().unwrap();
        let page = dir.path().join(format!("v_{name}.html"));
        let err = refused(bin().arg("view").arg(&bad).arg("--out").arg(&page));
        assert!(err.contains("line 3") && err.contains(message), "{err}");
        assert!(!page.exists());
    }
}

#[test]
fn outputs_are_never_written_over_what_a_command_reads() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A scenario on a base, and a trajectory of it.
    std::fs::write(d.join("base.toml"), std::fs::read(tiny(d)).unwrap()).unwrap();
    std::fs::write(
        d.join("derived.toml"),
        "name = \"derived\"\nbase = \"base.toml\"\n",
    )
    .unwrap();
    let traj = d.join("t.csv");
    simulated(&[
        d.join("base.toml").as_os_str(),
        "--trial".as_ref(),
        "0".as_ref(),
        "--out".as_ref(),
        traj.as_os_str(),
    ]);
    let before = |p: &Path| std::fs::read(p).unwrap();
    let (base, trajectory) = (before(&d.join("base.toml")), before(&traj));

    // simulate: the scenario's base.
    let err = refused(
        bin()
            .arg("simulate")
            .arg(d.join("derived.toml"))
            .arg("--out")
            .arg(d.join("base.toml")),
    );
    assert!(err.contains("a base of the scenario"), "{err}");
    // view: a trajectory it shows, and the scenario (with its base).
    for (out, what) in [
        (traj.clone(), "a trajectory it shows"),
        (d.join("base.toml"), "the scenario"),
    ] {
        let err = refused(
            bin()
                .arg("view")
                .arg(&traj)
                .arg("--scenario")
                .arg(d.join("derived.toml"))
                .arg("--out")
                .arg(&out),
        );
        assert!(
            err.contains(what) && err.contains("destroy an input"),
            "{err}"
        );
    }
    assert!(before(&d.join("base.toml")) == base && before(&traj) == trajectory);

    // simulate --batch: the batch's per-trial files.
    let b = d.join("b");
    batch(&tiny(d), &b, 2, &["--loci"]).assert().success();
    let locus = b.join("loci/trial_0001.csv");
    let kept = before(&locus);
    let err = refused(
        bin()
            .arg("simulate")
            .arg("--batch")
            .arg(&b)
            .args(["--trial", "1", "--out"])
            .arg(&locus),
    );
    assert!(err.contains("a file of the batch"), "{err}");
    assert!(before(&locus) == kept);

    // calibrate: --scenario-out over the calibration file, --out over a finished calibration or
    // a resume of one; each refused before anything runs.
    let cal = d.join("cal.toml");
    let text = std::fs::read_to_string(repo("tests/data/calibration_quick.toml")).unwrap();
    std::fs::write(
        &cal,
        text.replace("../../", &format!("{}/", repo("").display())),
    )
    .unwrap();
    let cal_text = before(&cal);
    let calibrate = |extra: &[&str]| {
        let mut c = bin();
        c.arg("calibrate").arg(&cal).arg("--quick").args(extra);
        c
    };
    let out = d.join("cal_out");
    let err = refused(calibrate(&["--out", out.to_str().unwrap(), "--scenario-out"]).arg(&cal));
    assert!(err.contains("the calibration file"), "{err}");
    assert!(before(&cal) == cal_text);
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("samples.csv"), "a finished run's rows\n").unwrap();
    let err = refused(&mut calibrate(&["--out", out.to_str().unwrap()]));
    assert!(
        err.contains("holds a finished calibration") && err.contains("--force"),
        "{err}"
    );
    let err = refused(&mut calibrate(&[
        "--out",
        out.to_str().unwrap(),
        "--resume",
    ]));
    assert!(err.contains("nothing to resume"), "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join("samples.csv")).unwrap(),
        "a finished run's rows\n"
    );
}

#[test]
fn paper_refuses_trial_counts_out_of_range_and_robot_bases_that_are_not_robots() {
    let dir = tempfile::tempdir().unwrap();
    let paper = |args: &[&str]| {
        let mut c = bin();
        c.arg("paper")
            .args(args)
            .arg("--scenarios")
            .arg(repo("scenarios"))
            .arg("--out")
            .arg(dir.path().join("p"));
        c
    };
    for (flag, value) in [
        ("--hexagon-trials", "0"),
        ("--switch-trials", "0"),
        ("--hexagon-trials", "2000000"),
        ("--random-paths", "1000001"),
    ] {
        let err = refused(&mut paper(&[flag, value]));
        assert!(
            err.contains(&format!("{flag} = {value}")) && err.contains("1000000"),
            "{err}"
        );
    }
    let q = repo("scenarios/switch_q.toml");
    let err = refused(&mut paper(&["--robot", q.to_str().unwrap()]));
    assert!(
        err.contains("sets [path]") && err.contains("switch_q.toml, line"),
        "{err}"
    );
    let robot = repo("scenarios/realistic_robot.toml");
    let r = robot.to_str().unwrap();
    let err = refused(&mut paper(&["--robot", r, "--robot", r]));
    assert!(err.contains("named twice"), "{err}");
    let other = dir.path().join("realistic_robot.toml");
    std::fs::copy(&robot, &other).unwrap();
    let err = refused(&mut paper(&[
        "--robot",
        r,
        "--robot",
        other.to_str().unwrap(),
    ]));
    assert!(err.contains("is named 'realistic_robot' too"), "{err}");
    assert!(
        !dir.path().join("p").exists(),
        "nothing is written before the job is checked"
    );
}

#[test]
fn search_start_lists_each_pose_once_and_reads_scenarios_with_distributions() {
    let run = |args: &[&str]| {
        let o = bin().arg("search-start").args(args).output().expect("runs");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // A step of 360° tries 0°, 360° and −360° on each edge: one pose, listed once, wrapped.
    let q = repo("scenarios/switch_q.toml");
    let (code, out, err) = run(&[
        q.to_str().unwrap(),
        "--theta-range-deg",
        "180",
        "--theta-step-deg",
        "360",
        "--offsets-per-edge",
        "1",
        "--top",
        "10",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains(": 4 candidate starts in H"), "{out}");
    assert_eq!(out.lines().filter(|l| l.starts_with("  edge")).count(), 4);
    assert!(!out.contains("360.0") && !out.contains("540.0"), "{out}");
    // Headings past 90° from straight in put the robot by another edge: each pose is labelled by
    // the edge its centre stands at (the hexagon's sheet is 21.59 × 27.94 cm, centred).
    let h = repo("scenarios/hexagon.toml");
    let (code, out, err) = run(&[
        h.to_str().unwrap(),
        "--theta-range-deg",
        "180",
        "--theta-step-deg",
        "120",
        "--offsets-per-edge",
        "1",
        "--top",
        "20",
    ]);
    assert!(code.is_some_and(|c| c < 2), "{err}");
    let mut labelled = 0;
    for l in out.lines().filter(|l| l.starts_with("  edge")) {
        let w: Vec<&str> = l.split_whitespace().collect();
        let num = |k: &str| -> f64 {
            let i = w.iter().position(|x| *x == k).unwrap();
            w[i + 2].parse().unwrap()
        };
        let (x, y) = (num("x_r"), num("y_r"));
        let near = [
            ("-x", (x + 0.10795).abs()),
            ("+x", (x - 0.10795).abs()),
            ("-y", (y + 0.1397).abs()),
            ("+y", (y - 0.1397).abs()),
        ]
        .into_iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap()
        .0;
        assert_eq!(w[1], near, "{l}");
        labelled += 1;
    }
    assert!(labelled >= 8, "{out}");
    // Distributions: searched at the nominal values, with a note; a drawn path needs --trial.
    let r = repo("scenarios/switch_r_closed_loop.toml");
    let (code, out, err) = run(&[r.to_str().unwrap(), "--top", "1"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("searching its nominal scenario") && err.contains("more"),
        "{err}"
    );
    assert!(out.contains("candidate starts in H"), "{out}");
    let bench = repo("scenarios/bench/random_paths.toml");
    let (code, _, err) = run(&[bench.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("path.waypoints") && err.contains("--trial N"),
        "{err}"
    );
}

#[test]
fn a_closed_path_stopped_at_its_start_has_not_reached_its_goal() {
    // The hexagon's goal is its start: a run stopped within its first second ends "at" it.
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("lowmu.toml");
    std::fs::write(
        &sc,
        "name = \"lowmu\"\n[physics.ring_on_paper]\nmu_static = 0.2\nmu_kinetic = 0.15\n",
    )
    .unwrap();
    let o = bin()
        .arg("simulate")
        .arg(&sc)
        .args(["--stop-on-loss", "--out"])
        .arg(dir.path().join("t.csv"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("StoppedAtLoss"), "{out}");
    assert!(
        out.contains("goal not reached (the path did not complete)"),
        "{out}"
    );
}

#[test]
fn merge_keeps_the_shards_trajectories_as_one_run_writes_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sc = tiny(d);
    let flags = ["--trajectories", "all", "--loci"];
    batch(&sc, &d.join("one"), 4, &flags).assert().success();
    for k in ["1/2", "2/2"] {
        let mut f = flags.to_vec();
        f.extend(["--shard", k]);
        batch(&sc, &d.join(k.replace('/', "of")), 4, &f)
            .assert()
            .success();
    }
    bin()
        .arg("merge")
        .arg(d.join("1of2"))
        .arg(d.join("2of2"))
        .arg("--out")
        .arg(d.join("merged"))
        .assert()
        .success();
    for folder in ["trajectories", "loci"] {
        let names = |root: &Path| {
            let mut v: Vec<String> = std::fs::read_dir(root.join(folder))
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        };
        let (one, merged) = (names(&d.join("one")), names(&d.join("merged")));
        assert_eq!(one.len(), 4, "{folder}: {one:?}");
        assert_eq!(one, merged, "{folder}");
        for n in &one {
            let read = |root: &Path| std::fs::read(root.join(folder).join(n)).unwrap();
            assert!(
                read(&d.join("one")) == read(&d.join("merged")),
                "{folder}/{n}"
            );
        }
    }
}

#[test]
fn replay_refuses_a_trial_of_another_shard_and_a_batch_without_its_rows_before_running() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sc = tiny(d);
    let shard = d.join("1of2");
    batch(&sc, &shard, 4, &["--shard", "1/2"])
        .assert()
        .success();
    let replay = |folder: &Path, n: &str| {
        let mut c = bin();
        c.arg("simulate")
            .arg("--batch")
            .arg(folder)
            .args(["--trial", n, "--out"])
            .arg(d.join(format!("replay_{n}.csv")));
        c
    };
    // Shard 1/2 holds trials 0 and 2: trial 1 is shard 2/2's, and there is no row to compare with.
    let err = refused(&mut replay(&shard, "1"));
    assert!(
        err.contains("shard 1/2") && err.contains("trial 1 is in shard 2/2"),
        "{err}"
    );
    assert!(!d.join("replay_1.csv").exists());
    // A trial the shard holds replays and matches its row.
    let o = replay(&shard, "2").output().unwrap();
    assert!(matches!(o.status.code(), Some(0 | 1)), "{o:?}");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("equals the batch's row byte for byte"),
        "{o:?}"
    );
    // Without trials.csv the replay is refused before it runs: nothing is written.
    std::fs::remove_file(shard.join("trials.csv")).unwrap();
    let err = refused(&mut replay(&shard, "0"));
    assert!(err.contains("trials.csv"), "{err}");
    assert!(!d.join("replay_0.csv").exists());
}
