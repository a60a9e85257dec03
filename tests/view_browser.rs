//! The trial viewer in a real browser: headless Chromium driven through the DevTools protocol.
//!
//! Needs a Chromium on the machine (`.ci/run` installs Debian's `chromium` when it is missing). Without
//! one the test says so loudly and passes locally; under `CI=true` it fails instead.

use std::path::{Path, PathBuf};
use std::time::Duration;

use assert_cmd::Command;
use headless_chrome::protocol::cdp::Page;
use headless_chrome::Tab;
use mobipulator::sim::TrajectoryRow;

#[path = "common/browser.rs"]
mod browser;
use browser::{browser, error_collector, eval_string, probe};

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn bin() -> Command {
    Command::cargo_bin("mobipulator").expect("binary built")
}

fn read_rows(p: &Path) -> Vec<TrajectoryRow> {
    let mut rd = csv::Reader::from_path(p).unwrap();
    rd.deserialize().map(|r| r.unwrap()).collect()
}

/// What the page draws for trajectory 0 now: (the page's time, data-x, data-y, data-theta, transform).
/// The page's time is the slider's `data-time`; its `value` is the same to the range input's rounding.
fn drawn(tab: &Tab) -> (f64, f64, f64, f64, [f64; 3]) {
    let s = eval_string(
        tab,
        "(() => { const r = document.getElementById('robot-0'); \
         const s = document.getElementById('time'); \
         return JSON.stringify([s.dataset.time, r.dataset.x, r.dataset.y, r.dataset.theta, \
         r.getAttribute('transform'), s.value]); })()",
    );
    let v: Vec<String> = serde_json::from_str(&s).unwrap();
    let num = |x: &str| x.parse::<f64>().unwrap_or_else(|_| panic!("'{x}' in {s}"));
    // "translate(X Y) rotate(A)"
    let tf: Vec<f64> = v[4]
        .split(['(', ')', ' '])
        .filter_map(|p| p.parse::<f64>().ok())
        .collect();
    assert_eq!(tf.len(), 3, "transform '{}'", v[4]);
    let (t, shown) = (num(&v[0]), num(&v[5]));
    // A range input keeps about 15 significant digits.
    assert!(
        (t - shown).abs() <= 1e-12 * t.abs().max(1.0),
        "page time {t}, slider {shown}"
    );
    (t, num(&v[1]), num(&v[2]), num(&v[3]), [tf[0], tf[1], tf[2]])
}

/// The row the page should show at `t`: the last at or before it.
fn row_at(rows: &[TrajectoryRow], t: f64) -> &TrajectoryRow {
    let k = rows.partition_point(|r| r.t <= t);
    &rows[k.saturating_sub(1)]
}

/// The drawn body is at the CSV's true robot pose: the data attributes exactly (they carry the CSV's
/// numbers through JSON, both shortest round-trip decimals), and the SVG transform that draws it there
/// (world y up, SVG y down) to rounding of the degree conversion.
fn assert_drawn_at(tab: &Tab, rows: &[TrajectoryRow], what: &str) -> f64 {
    let (t, x, y, theta, tf) = drawn(tab);
    let r = row_at(rows, t);
    assert_eq!(
        (x, y, theta),
        (r.x_robot, r.y_robot, r.theta_robot),
        "{what}: slider at {t}"
    );
    assert_eq!(tf[0], r.x_robot, "{what}: transform x");
    assert_eq!(tf[1], -r.y_robot, "{what}: transform y");
    assert!(
        (tf[2] + r.theta_robot.to_degrees()).abs() < 1e-9,
        "{what}: rotate {} for θ = {}",
        tf[2],
        r.theta_robot
    );
    t
}

#[test]
fn the_viewer_plays_a_trial_back_in_chromium() {
    let Some(browser) = browser() else { return };
    let dir = tempfile::tempdir().unwrap();
    // Switching point Q on the ideal plant (one switching point, bracket repetitions), overlaid with
    // the same scenario on the physics plant in open loop.
    let ideal = dir.path().join("q_ideal.csv");
    let physics = dir.path().join("q_physics.csv");
    let scenario = repo("scenarios/switch_q.toml");
    for (out, plant) in [(&ideal, "kinematic"), (&physics, "physics")] {
        // Exit 1 is a trial that did not succeed: still a trajectory to look at.
        let code = bin()
            .args(["simulate", scenario.to_str().unwrap(), "--plant", plant])
            .args(["--loop", "open", "--out", out.to_str().unwrap()])
            .output()
            .unwrap()
            .status
            .code();
        assert!(matches!(code, Some(0 | 1)), "simulate {plant}: {code:?}");
    }
    let page = dir.path().join("view.html");
    bin()
        .args(["view", ideal.to_str().unwrap(), physics.to_str().unwrap()])
        .args(["--scenario", scenario.to_str().unwrap()])
        .args(["--out", page.to_str().unwrap()])
        .assert()
        .success();
    let rows = read_rows(&ideal);
    assert!(rows.len() > 10);

    let tab = browser.new_tab().unwrap();
    tab.set_default_timeout(Duration::from_secs(60));
    let errors = error_collector(&tab);

    probe(&tab, &errors);

    let url = format!("file://{}", page.display());
    tab.navigate_to(&url)
        .unwrap()
        .wait_until_navigated()
        .unwrap();
    tab.wait_for_element("body[data-ready='true']")
        .expect("the page's script finished");
    assert_eq!(
        eval_string(&tab, "String(document.querySelectorAll('g.robot').length)"),
        "2",
        "two trajectories overlaid"
    );

    // The slider set to a row's time, to a time between rows, and to the end.
    for (what, t) in [
        ("a row's time", rows[rows.len() / 3].t),
        (
            "between rows",
            0.5 * (rows[rows.len() / 2].t + rows[rows.len() / 2 + 1].t),
        ),
        ("the end", rows[rows.len() - 1].t),
    ] {
        eval_string(
            &tab,
            &format!(
                "(() => {{ const s = document.getElementById('time'); s.value = '{t:?}'; \
                 s.dispatchEvent(new Event('input', {{ bubbles: true }})); return s.value; }})()"
            ),
        );
        let shown = assert_drawn_at(&tab, &rows, what);
        assert!(
            (shown - t).abs() <= 1e-12 * t.max(1.0),
            "{what}: the slider holds {shown}, set to {t}"
        );
    }

    // The slider dragged by the mouse to 30 % of its width.
    let slider = tab.find_element("#time").unwrap();
    let b = slider.get_box_model().unwrap().content_viewport();
    tab.click_point(headless_chrome::browser::tab::point::Point {
        x: b.x + 0.3 * b.width,
        y: b.y + 0.5 * b.height,
    })
    .unwrap();
    let t = assert_drawn_at(&tab, &rows, "mouse on the slider");
    let t_end = rows[rows.len() - 1]
        .t
        .max(read_rows(&physics).last().unwrap().t);
    assert!(
        (t / t_end - 0.3).abs() < 0.05,
        "a click at 30 % of the slider gave t = {t} of {t_end}"
    );

    // Clicking an event mark moves the slider there.
    let marks = tab.find_elements(".mark.switch[data-trace='0']").unwrap();
    assert!(!marks.is_empty(), "the switching point has a mark");
    let mark_t: f64 = marks[0]
        .get_attribute_value("data-t")
        .unwrap()
        .unwrap()
        .parse()
        .unwrap();
    marks[0].click().unwrap();
    let t = assert_drawn_at(&tab, &rows, "after clicking the mark");
    assert_eq!(t, mark_t, "the slider went to the mark");
    let switch_row = rows
        .iter()
        .find(|r| r.event.starts_with("switch_"))
        .expect("the CSV has the switching point");
    assert_eq!(mark_t, switch_row.t, "the mark sits at the CSV's event");

    // Play runs the clock forward, at 1× so that it cannot reach the end while the test looks.
    eval_string(&tab, "document.getElementById('speed').value = '1'");
    tab.find_element("#play").unwrap().click().unwrap();
    std::thread::sleep(Duration::from_millis(600));
    tab.find_element("#play").unwrap().click().unwrap();
    let (t_played, ..) = drawn(&tab);
    assert!(
        t_played > mark_t && t_played < t_end,
        "play moved the slider from {mark_t} to {t_played}"
    );

    let png = tab
        .capture_screenshot(Page::CaptureScreenshotFormatOption::Png, None, None, true)
        .unwrap();
    let artifacts = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .unwrap()
        .join("test-artifacts");
    std::fs::create_dir_all(&artifacts).unwrap();
    std::fs::write(artifacts.join("view_browser.png"), &png).unwrap();
    std::fs::copy(&page, artifacts.join("view_browser.html")).unwrap();
    assert!(png.starts_with(b"\x89PNG"), "a PNG");
    // A blank 1400×1150 page compresses to a few kB; the drawn scene, charts and table to far more.
    assert!(png.len() > 40_000, "screenshot of {} bytes", png.len());

    let errors = errors.lock().unwrap();
    assert!(errors.is_empty(), "console errors: {errors:?}");
}
