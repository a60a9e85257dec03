//! The main job's index page and worst-trial viewers, on a small stand-in of the paper's
//! scenarios folder with two robot bases (a prior and a temporary "calibrated" one): the index's
//! links resolve to files the job wrote, each batch's worst trial is the documented one and replays
//! to the viewer's trajectory, both robots' batches are in the table, and in headless Chromium the
//! index loads with no console error and every viewer it links loads too.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use assert_cmd::Command;

#[path = "common/browser.rs"]
mod browser;
#[path = "common/paper_folder.rs"]
mod paper_folder;

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn bin() -> Command {
    Command::cargo_bin("mobipulator").expect("binary built")
}

/// A short turn that meets switching point R on the kinematic plant, on the robot base `base`.
fn tiny_experiment(name: &str, lp: &str) -> String {
    format!(
        r#"name = "{name}"
base = "realistic_robot.toml"
[path]
kind = "waypoints"
reference_point = "edge_plus_y"
waypoints = [[0.0, 0.0, 0.0], [0.0, 0.0, -86.0]]
[start]
x_r = -0.00338
y_r = 0.1397
theta_r_deg = {{ normal = [-82.0, 2.0] }}
[simulation]
plant = "kinematic"
loop = "{lp}"
"#
    )
}

/// The job's output on the stand-in folder, made once for every test of this file.
struct Fixture {
    _dir: tempfile::TempDir,
    out: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let scen = paper_folder::write(dir.path(), true, tiny_experiment);
        // The committed benchmark's paths, with the start search's full-controller runs left out:
        // they multiply a random path's cost about thirteenfold (the job's batches and this file's
        // replays run each path again) and `tests/switching_policies.rs` covers them.
        let bench = scen.join("bench/random_paths.toml");
        let text = std::fs::read_to_string(&bench).unwrap();
        assert!(text.contains("\nauto = true\n"), "{text}");
        std::fs::write(
            &bench,
            text.replace(
                "\nauto = true\n",
                "\nauto = true\nauto_controller_runs = 0\n",
            ),
        )
        .unwrap();
        // Two robots that differ in one drawn parameter, so each batch's columns say which it ran on.
        std::fs::write(
            scen.join("realistic_robot.toml"),
            "name = \"realistic_robot\"\n[camera]\nposition_noise_std_m = 0.0005\n",
        )
        .unwrap();
        std::fs::write(
            scen.join("calibrated_robot.toml"),
            "name = \"calibrated_robot\"\n# calibrated (test stand-in)\n[camera]\n\
             position_noise_std_m = { truncated_normal = [0.0004, 0.0001, 0.0001, 0.001] }\n",
        )
        .unwrap();
        let out = dir.path().join("paper");
        let o = bin()
            .args(["paper", "--hexagon-trials", "2", "--switch-trials", "3"])
            .args(["--random-paths", "2", "--random-paths-physics", "1"])
            .arg("--scenarios")
            .arg(&scen)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "paper: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        Fixture { _dir: dir, out }
    })
}

/// Every `href="…"` and `src="…"` of a page.
fn links(html: &str) -> Vec<String> {
    let mut v = Vec::new();
    for attr in ["href=\"", "src=\""] {
        for (k, _) in html.match_indices(attr) {
            let rest = &html[k + attr.len()..];
            v.push(rest[..rest.find('"').unwrap()].to_string());
        }
    }
    v
}

/// `(batch, trial)` of each `<tr class="batch" …>` of the index.
fn batches(html: &str) -> Vec<(String, Option<usize>)> {
    html.match_indices("<tr class=\"batch\"")
        .map(|(k, _)| {
            let tag = &html[k..k + html[k..].find('>').unwrap()];
            let attr = |name: &str| {
                let at = tag.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
                tag[at..at + tag[at..].find('"').unwrap()].to_string()
            };
            (attr("data-batch"), attr("data-trial").parse().ok())
        })
        .collect()
}

/// The worst trial of a `trials.csv` by the rule the index states, worked out here from the CSV's
/// text: of the trials that ran, not a success before a success, then the largest
/// `max_position_deviation_m`, then the lowest index.
fn documented_worst(trials_csv: &Path) -> Option<usize> {
    let mut rd = csv::Reader::from_path(trials_csv).unwrap();
    let h = rd.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (ok, trial, success, error) = (
        col("ok"),
        col("trial"),
        col("success"),
        col("max_position_deviation_m"),
    );
    let mut best: Option<(bool, f64, usize)> = None;
    for r in rd.records() {
        let r = r.unwrap();
        if &r[ok] != "true" {
            continue;
        }
        let s = &r[success] == "true";
        let e: f64 = r[error].parse().unwrap_or(f64::NAN);
        let e = if e.is_nan() { f64::NEG_INFINITY } else { e };
        let t: usize = r[trial].parse().unwrap();
        let worse = match best {
            None => true,
            Some((bs, be, _)) => (!s && bs) || (s == bs && e > be),
        };
        if worse {
            best = Some((s, e, t));
        }
    }
    best.map(|b| b.2)
}

#[test]
fn the_index_links_what_the_job_wrote_and_each_batch_shows_its_documented_worst_trial() {
    let f = fixture();
    let index = std::fs::read_to_string(f.out.join("index.html")).unwrap();
    let hrefs = links(&index);
    assert!(!hrefs.is_empty());
    for h in &hrefs {
        assert!(
            !h.contains("://") && !h.starts_with('/'),
            "a link that is not relative: {h}"
        );
        assert!(f.out.join(h).is_file(), "'{h}' is not a file the job wrote");
    }
    // Every figure the job drew is linked.
    let figures: BTreeSet<String> = std::fs::read_dir(f.out.join("figures"))
        .unwrap()
        .map(|e| format!("figures/{}", e.unwrap().file_name().to_string_lossy()))
        .collect();
    assert!(figures.len() >= 9, "{figures:?}");
    for fig in &figures {
        assert!(hrefs.contains(fig), "{fig} is not linked");
    }

    let listed = batches(&index);
    let names: BTreeSet<&str> = listed.iter().map(|(b, _)| b.as_str()).collect();
    // Both robots × (2 hexagon + 2 R × 2 policies + random paths in physics × 2 policies), and
    // the ideal model's random paths × 2 policies.
    for robot in ["", "calibrated_robot/"] {
        for b in [
            "hexagon_open_loop",
            "hexagon_closed_loop",
            "switch_r_open_loop",
            "switch_r_open_loop_policy_paper",
            "switch_r_closed_loop",
            "switch_r_closed_loop_policy_paper",
            "random_paths_closed_loop",
            "random_paths_closed_loop_policy_paper",
        ] {
            assert!(names.contains(format!("{robot}{b}").as_str()), "{robot}{b}");
        }
    }
    for b in ["random_paths_ideal", "random_paths_ideal_policy_paper"] {
        assert!(names.contains(b), "{b}");
    }
    assert_eq!(names.len(), 18, "{names:?}");

    for (batch, trial) in &listed {
        let dir = f.out.join(batch);
        assert_eq!(
            *trial,
            documented_worst(&dir.join("trials.csv")),
            "{batch}: the index's worst trial"
        );
        let Some(n) = trial else { continue };
        // The viewer's trajectory is the trial replayed as `simulate --batch DIR --trial N` does.
        let (parent, name) = match batch.rsplit_once('/') {
            Some((p, n)) => (f.out.join(p), n.to_string()),
            None => (f.out.clone(), batch.clone()),
        };
        let shown = parent.join("view").join(format!("{name}.csv"));
        let page = parent.join("view").join(format!("{name}.html"));
        assert!(
            index.contains(&format!(
                "href=\"{}\"",
                page.strip_prefix(&f.out).unwrap().display()
            )),
            "{batch}: its viewer is linked"
        );
        let replayed = f
            .out
            .join(format!("replay_{}.csv", batch.replace('/', "_")));
        let o = bin()
            .args(["simulate", "--batch"])
            .arg(&dir)
            .args(["--trial", &n.to_string(), "--out"])
            .arg(&replayed)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            stdout.contains("equals the batch's row byte for byte"),
            "{batch}: {stdout}"
        );
        assert_eq!(
            std::fs::read(&replayed).unwrap(),
            std::fs::read(&shown).unwrap(),
            "{batch}: the viewer's trajectory is trial {n} replayed"
        );
        std::fs::remove_file(&replayed).unwrap();
        assert!(
            std::fs::read_to_string(&page)
                .unwrap()
                .contains(&format!("trial {n}")),
            "{batch}"
        );
    }
}

#[test]
fn each_robot_base_runs_its_own_batches_and_both_are_in_the_table() {
    let f = fixture();
    let header = |batch: &str| -> Vec<String> {
        let mut rd = csv::Reader::from_path(f.out.join(batch).join("trials.csv")).unwrap();
        rd.headers().unwrap().iter().map(String::from).collect()
    };
    let noise = "camera.position_noise_std_m".to_string();
    // The prior fixes the camera noise; the calibrated stand-in draws it per trial.
    for b in ["hexagon_open_loop", "switch_r_closed_loop_policy_paper"] {
        assert!(!header(b).contains(&noise), "{b}");
        assert!(
            header(&format!("calibrated_robot/{b}")).contains(&noise),
            "{b}"
        );
        let meta =
            std::fs::read_to_string(f.out.join("calibrated_robot").join(b).join("batch.toml"))
                .unwrap();
        assert!(meta.contains("calibrated (test stand-in)"), "{meta}");
    }
    // The ideal model's benchmark runs its file as it stands: no robot base.
    assert!(!header("random_paths_ideal").contains(&noise));
    assert!(header("random_paths_closed_loop").contains(&"path.waypoints".to_string()));

    let md = std::fs::read_to_string(f.out.join("table.md")).unwrap();
    let head = md.lines().next().unwrap();
    assert!(
        head.contains("| realistic_robot | trials | calibrated_robot | trials |"),
        "{head}"
    );
    // The R experiment under both policies, with the trial count per robot.
    for policy in ["search", "paper"] {
        let line = md
            .lines()
            .find(|l| {
                l.starts_with(&format!(
                    "| switch_r_closed_loop | {policy} | bracket_repetitions |"
                ))
            })
            .unwrap_or_else(|| panic!("{policy}: {md}"));
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        assert_eq!(cells[4], "≈ 18", "{line}");
        assert_eq!((cells[6], cells[8]), ("3", "3"), "{line}");
        assert!(cells[5].starts_with("median"), "{line}");
    }
    for (exp, n) in [
        ("random_paths_ideal", "2"),
        ("random_paths_closed_loop", "1"),
    ] {
        for policy in ["search", "paper"] {
            assert!(
                md.lines()
                    .any(|l| l.starts_with(&format!("| {exp} | {policy} |"))
                        && l.contains(&format!("| {n} |"))),
                "{exp} {policy}: {md}"
            );
        }
    }
    // Each column of table.csv has its line in docs/data-files.md.
    let doc = std::fs::read_to_string(repo("docs/data-files.md")).unwrap();
    let mut rd = csv::Reader::from_path(f.out.join("table.csv")).unwrap();
    for c in rd.headers().unwrap() {
        assert!(doc.contains(&format!("| `{c}` |")), "table.csv column {c}");
    }
    let csv_rows = std::fs::read_to_string(f.out.join("table.csv")).unwrap();
    assert!(csv_rows.starts_with("experiment,policy,robot,metric,paper,harness,trials\n"));
    assert!(csv_rows.contains(",paper,calibrated_robot,success,"));

    // A composed scenario stands alone: `batch` on it gives the job's rows.
    let composed = f
        .out
        .join("calibrated_robot/switch_r_closed_loop_policy_paper");
    let again = f.out.join("again");
    bin()
        .arg("batch")
        .arg(composed.join("scenario.toml"))
        .args(["--trials", "3", "--seed", "1", "--out"])
        .arg(&again)
        .assert()
        .success();
    assert_eq!(
        std::fs::read(again.join("trials.csv")).unwrap(),
        std::fs::read(composed.join("trials.csv")).unwrap()
    );
    std::fs::remove_dir_all(&again).unwrap();
}

#[test]
fn the_index_and_every_viewer_it_links_load_in_chromium() {
    let f = fixture();
    let Some(browser) = browser::browser() else {
        return;
    };
    let tab = browser.new_tab().unwrap();
    tab.set_default_timeout(Duration::from_secs(60));
    let errors = browser::error_collector(&tab);
    browser::probe(&tab, &errors);

    let index = f.out.join("index.html");
    tab.navigate_to(&format!("file://{}", index.display()))
        .unwrap()
        .wait_until_navigated()
        .unwrap();
    // Every figure thumbnail loaded (a missing file would also be a console error).
    let loaded = browser::eval_string(
        &tab,
        "JSON.stringify([...document.images].map(i => [i.getAttribute('src'), i.complete && i.naturalWidth > 0]))",
    );
    let images: Vec<(String, bool)> = serde_json::from_str(&loaded).unwrap();
    assert!(images.len() >= 9, "{images:?}");
    assert!(images.iter().all(|(_, ok)| *ok), "{images:?}");
    let viewers: Vec<String> = serde_json::from_str(&browser::eval_string(
        &tab,
        "JSON.stringify([...document.querySelectorAll('a.viewer')].map(a => a.href))",
    ))
    .unwrap();
    assert_eq!(viewers.len(), 18, "{viewers:?}");
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        errors.lock().unwrap().is_empty(),
        "index.html: {:?}",
        errors.lock().unwrap()
    );

    for v in &viewers {
        tab.navigate_to(v).unwrap().wait_until_navigated().unwrap();
        tab.wait_for_element("body[data-ready='true']")
            .unwrap_or_else(|e| panic!("{v}: the viewer's script did not finish: {e}"));
        // The trial, and on the physics plant the same draw in the other loop (here only the
        // random paths in closed loop: the hexagon and R stand-ins run on the kinematic plant).
        let want = if v.contains("random_paths_ideal")
            || v.contains("switch_r")
            || v.contains("hexagon")
        {
            "1"
        } else {
            "2"
        };
        assert_eq!(
            browser::eval_string(&tab, "String(document.querySelectorAll('g.robot').length)"),
            want,
            "{v}"
        );
        let errs = errors.lock().unwrap();
        assert!(errs.is_empty(), "{v}: {errs:?}");
    }
}
