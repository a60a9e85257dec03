//! The figures: each SVG is parsed and checked for what it must show (the region's vertices, the
//! marked points, one locus per trial, one entry per experiment…), and the per-trial loci a batch
//! keeps are checked for determinism. Runs on the ideal model, tiny batches or synthetic data.

use std::path::{Path, PathBuf};

use mobipulator::batch::locus::{read_loci, LocusRow};
use mobipulator::batch::trials::LociTrial;
use mobipulator::batch::{read_trials, run_batch, BatchSpec};
use mobipulator::model::{Pose2, Region};
use mobipulator::plot::{
    self, palette, Experiment, LocusSeries, PlotError, RotationMotion, SweepLevel, SweepSeries,
    INTENDED_WIDTH, SERIES_WIDTH,
};
use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::Scenario;
use mobipulator::sim::TrajectoryRow;

mod common;
#[path = "common/paper_folder.rs"]
mod paper_folder;

/// One drawn element: its tag and attributes, and its text.
#[derive(Debug, Clone)]
struct El {
    tag: String,
    attrs: Vec<(String, String)>,
    text: String,
}

impl El {
    fn get(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(a, _)| a == k)
            .map(|(_, v)| v.as_str())
    }
    fn num(&self, k: &str) -> f64 {
        self.get(k).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)
    }
    fn points(&self) -> Vec<(f64, f64)> {
        self.get("points")
            .unwrap_or("")
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(',').expect("x,y");
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect()
    }
}

fn parse(svg: &str) -> Vec<El> {
    let doc = roxmltree::Document::parse(svg).expect("the SVG is well-formed XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.is_element())
        .map(|n| El {
            tag: n.tag_name().name().to_string(),
            attrs: n
                .attributes()
                .map(|a| (a.name().to_string(), a.value().to_string()))
                .collect(),
            text: n.text().unwrap_or("").trim().to_string(),
        })
        .collect()
}

fn with<'a>(els: &'a [El], tag: &str, key: &str, value: &str) -> Vec<&'a El> {
    els.iter()
        .filter(|e| e.tag == tag && e.get(key) == Some(value))
        .collect()
}

/// The curves (polylines of more than two points) stroked in `colour`.
fn curves<'a>(els: &'a [El], colour: &str) -> Vec<&'a El> {
    with(els, "polyline", "stroke", colour)
        .into_iter()
        .filter(|e| e.points().len() > 2)
        .collect()
}

fn texts(els: &[El]) -> Vec<String> {
    els.iter()
        .filter(|e| e.tag == "text")
        .map(|e| e.text.clone())
        .collect()
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn ideal_rows(sc: &Scenario) -> (Vec<TrajectoryRow>, mobipulator::sim::RunSummary) {
    let mut rows = Vec::new();
    let mut c = sc.controller();
    let mut plant = sc.kinematic_plant();
    let s = mobipulator::sim::run(&mut c, &mut plant, &sc.region(), sc.max_duration(), |r| {
        rows.push(r)
    });
    (rows, s)
}

#[test]
fn fig3_draws_every_vertex_of_h_and_the_four_wheel_rectangles_to_scale() {
    let sc = Scenario::builtin_default();
    let region = sc.region();
    for theta_deg in [30.0f64, -5.0, 0.0] {
        let theta = theta_deg.to_radians();
        let svg = plot::region_figure(&region, theta).unwrap();
        let els = parse(&svg);
        let rings = region.polygons(theta);
        let filled = with(&els, "polygon", "fill", &palette::svg(palette::REGION));
        assert_eq!(
            filled.len(),
            rings.len(),
            "θ_R = {theta_deg}°: one fill per ring"
        );
        let drawn: usize = filled.iter().map(|p| p.points().len()).sum();
        let want: usize = rings.iter().map(|r| r.len()).sum();
        assert_eq!(drawn, want, "θ_R = {theta_deg}°: H's vertex count");
        // The outline too: each ring closed, one more point than its vertices.
        let outlines = with(&els, "polyline", "stroke", &palette::svg(palette::REGION));
        assert_eq!(
            outlines.iter().map(|p| p.points().len()).sum::<usize>(),
            want + rings.len()
        );
        let rects = region.wheel_rects(theta).rects;
        for (i, r) in rects.iter().enumerate() {
            let outline: Vec<&El> = with(&els, "rect", "stroke", &palette::svg(palette::WHEEL[i]))
                .into_iter()
                .filter(|e| e.get("fill") == Some("none"))
                .collect();
            assert_eq!(outline.len(), 1, "wheel {}'s rectangle", i + 1);
            // Equal scales: the rectangle's pixel aspect is its aspect in metres (to a pixel in
            // ~500, the backend's rounding).
            let (w, h) = (outline[0].num("width"), outline[0].num("height"));
            let want = (r.hi.x - r.lo.x) / (r.hi.y - r.lo.y);
            assert!(
                ((w / h) / want - 1.0).abs() < 0.01,
                "wheel {}: {w}×{h} px for aspect {want}",
                i + 1
            );
        }
        for i in 1..=4 {
            assert!(
                texts(&els)
                    .iter()
                    .any(|t| t.starts_with(&format!("wheel {i}"))),
                "legend names wheel {i}"
            );
        }
        assert!(texts(&els).iter().any(|t| t.contains("(cm)")), "axes in cm");
    }
}

#[test]
fn fig3_refuses_an_empty_region() {
    let mut sc = Scenario::builtin_default();
    // A sheet narrower than the robot's axle spacing: no θ_R lets it straddle an edge.
    sc.file.sheet.width = 0.01;
    sc.file.sheet.height = 0.01;
    let region = Region::new(sc.file.robot, sc.file.sheet);
    match plot::region_figure(&region, 0.0) {
        Err(PlotError::NoData { figure, .. }) => assert_eq!(figure, "Fig. 3"),
        other => panic!("expected NoData, got {:?}", other.map(|s| s.len())),
    }
}

#[test]
fn fig4_marks_l_max_l_mid_l_min_on_the_line_in_order() {
    let sc = Scenario::builtin_default();
    let region = sc.region();
    // The start (on L_mid) and a shape off the middle, so that x_R and L_mid differ.
    let off = Pose2::new(
        sc.start_shape.x + 0.01,
        sc.start_shape.y,
        sc.start_shape.theta,
    );
    for shape in [sc.start_shape, off] {
        let seg = region.segment(&shape).expect("in H");
        let els = parse(&plot::line_figure(&region, &shape).unwrap());
        let t = texts(&els);
        for name in ["L_max", "L_mid", "L_min", "x_R"] {
            assert_eq!(t.iter().filter(|s| *s == name).count(), 1, "{name} once");
        }
        let marks = with(&els, "circle", "fill", &palette::svg(palette::MARK));
        assert_eq!(marks.len(), 3);
        let p: Vec<(f64, f64)> = marks.iter().map(|m| (m.num("cx"), m.num("cy"))).collect();
        // Drawn in the order L_max, L_mid, L_min: L_mid halfway (to the pixel rounding)…
        let mid = (0.5 * (p[0].0 + p[2].0), 0.5 * (p[0].1 + p[2].1));
        assert!((mid.0 - p[1].0).abs() <= 1.0 && (mid.1 - p[1].1).abs() <= 1.0);
        // …and L_min ahead of L_max along the heading (pixel y points down).
        let u = (shape.theta.cos(), -shape.theta.sin());
        let along = |q: (f64, f64)| q.0 * u.0 + q.1 * u.1;
        assert!(along(p[2]) > along(p[0]));
        // The segment's pixel length is its length in metres at the figure's scale: check through
        // the distance from x_R (the cross's centre is not an attribute; use the marks only).
        let px_len = ((p[2].0 - p[0].0).powi(2) + (p[2].1 - p[0].1).powi(2)).sqrt();
        assert!(
            px_len > 20.0,
            "the segment shows ({px_len} px, {} m)",
            seg.length()
        );
    }
    let outside = Pose2::new(0.0, 0.0, 0.0);
    assert!(matches!(
        plot::line_figure(&region, &outside),
        Err(PlotError::NoData { .. })
    ));
}

#[test]
fn fig5_shows_each_switching_point_met_and_the_configuration_after_its_bracket() {
    let mut all = Vec::new();
    for name in ["switch_p", "switch_q", "switch_r"] {
        let sc = Scenario::load(&repo(&format!("scenarios/{name}.toml"))).unwrap();
        let (rows, summary) = ideal_rows(&sc);
        let cases = plot::switch_cases(&sc.name, &rows);
        assert_eq!(
            cases.len() as u32,
            summary.switching_points,
            "{name}: one case per switching point of the run"
        );
        assert!(cases.iter().all(|c| c.escaped && c.after.is_some()));
        all.extend(cases);
    }
    let picked = plot::first_of_each_kind(&all);
    let kinds: Vec<&str> = picked.iter().map(|c| c.kind.as_str()).collect();
    assert_eq!(kinds, ["P", "Q", "R"]);
    let sc = Scenario::builtin_default();
    let els = parse(
        &plot::switching_figure(&sc.file.robot, &sc.file.sheet, &picked, "ideal model").unwrap(),
    );
    let t = texts(&els);
    for k in ["P", "Q", "R"] {
        assert!(t.iter().any(|s| s == k), "{k} marked");
        assert!(t.iter().any(|s| *s == format!("{k}′")), "{k}′ marked");
        assert!(
            t.iter().any(|s| s.starts_with(&format!("{k} in "))),
            "{k}'s panel"
        );
    }
    // One robot body (a closed 5-point outline) per configuration, in each configuration's colour.
    let bodies = |c| {
        with(&els, "polyline", "stroke", &palette::svg(c))
            .iter()
            .filter(|e| e.points().len() == 5)
            .count()
    };
    assert_eq!(bodies(palette::AT_SWITCH), 3);
    assert_eq!(bodies(palette::AFTER_BRACKET), 3);
    assert!(plot::switching_figure(&sc.file.robot, &sc.file.sheet, &[], "").is_err());
}

#[test]
fn fig6a_draws_the_robot_and_the_sheet_at_each_instant_of_one_turn() {
    let sc = Scenario::builtin_default();
    let (rows, _) = ideal_rows(&sc);
    let m = RotationMotion::from_rows(&sc.path, &rows, 0, 5).expect("the hexagon turns");
    assert_eq!(m.snapshots.len(), 5);
    assert!((m.angle.to_degrees() - 60.0).abs() < 1e-9);
    // The snapshots span the turn: the sheet's heading changes by the turn's angle.
    let dtheta = m.snapshots[4].1.theta - m.snapshots[0].1.theta;
    assert!((dtheta - m.angle).abs() < 0.02, "{dtheta}");
    let els = parse(&plot::rotation_figure(&sc.file.robot, &sc.file.sheet, &m).unwrap());
    let sheets = with(
        &els,
        "polyline",
        "stroke",
        &palette::svg(palette::SHEET_EDGE),
    )
    .into_iter()
    .filter(|e| e.points().len() == 5)
    .count();
    assert_eq!(sheets, 5, "one sheet outline per instant");
    let bodies = els
        .iter()
        .filter(|e| e.tag == "polyline" && e.get("stroke-width") == Some("2"))
        .filter(|e| e.points().len() == 5)
        .count();
    assert_eq!(bodies, 5, "one robot body per instant");
    let wheels = els
        .iter()
        .filter(|e| e.tag == "polygon" && e.points().len() == 5)
        .count();
    assert_eq!(wheels, 20, "four wheels per instant");
    assert_eq!(
        with(&els, "circle", "fill", &palette::svg(palette::AT_SWITCH))
            .iter()
            .filter(|c| c.get("r") == Some("6"))
            .count(),
        1,
        "the pivot"
    );
    assert!(
        RotationMotion::from_rows(&sc.path, &rows, 6, 5).is_none(),
        "six turns"
    );
}

/// Sheet poses of a trial that follows the path with the reference point shifted by `dy` (m).
fn shifted_locus(sc: &Scenario, dy: f64) -> Vec<LocusRow> {
    (0..=400)
        .map(|k| {
            let s = k as f64 / 400.0;
            let p = sc.path.paper_pose(s);
            LocusRow {
                t: s * sc.path.duration(),
                x_p: p.x,
                y_p: p.y + dy,
                theta_p: p.theta,
            }
        })
        .collect()
}

#[test]
fn fig6b_draws_one_locus_per_trial_over_the_intended_hexagon() {
    let sc = Scenario::builtin_default();
    let intended = plot::loci::intended_path(&sc.path);
    assert_eq!(intended.len(), 7, "a hexagon: six sides from its start");
    assert!((intended[0] - intended[6]).norm() < 1e-9, "closed");
    let loci: Vec<LocusSeries> = (0..3)
        .map(|k| {
            LocusSeries::of_reference_point(
                format!("trial {k}"),
                &sc.path,
                &shifted_locus(&sc, 0.01 * k as f64),
            )
        })
        .collect();
    // Trial 0 follows the path: its reference point is on the hexagon's corners.
    assert!((loci[0].points[0] - intended[0]).norm() < 1e-12);
    let els = parse(&plot::loci_figure("Fig. 6b: test", &intended, &loci).unwrap());
    for (k, l) in loci.iter().enumerate() {
        let lines: Vec<&El> = curves(&els, &palette::svg(palette::series(k)))
            .into_iter()
            .filter(|e| e.get("stroke-width") == Some(&SERIES_WIDTH.to_string()))
            .collect();
        // Its locus above and its distance from the path below, a point per kept pose each.
        assert_eq!(lines.len(), 2, "trial {k}: one locus, one distance curve");
        assert!(lines.iter().all(|e| e.points().len() == l.points.len()));
        // A trial shifted by k cm is at most k cm, and on the horizontal sides exactly k cm, off.
        let d: Vec<f64> = l
            .points
            .iter()
            .map(|p| plot::loci::distance_to(&intended, p))
            .collect();
        let shift = 0.01 * k as f64;
        assert!(d.iter().all(|x| *x <= shift + 1e-9));
        assert!((d.iter().fold(0.0f64, |a, &b| a.max(b)) - shift).abs() < 1e-9);
    }
    let path_lines = curves(&els, &palette::svg(palette::INTENDED));
    assert_eq!(path_lines.len(), 1, "the intended path, once");
    assert_eq!(path_lines[0].points().len(), 7);
    assert_eq!(
        path_lines[0].get("stroke-width"),
        Some(&*INTENDED_WIDTH.to_string())
    );
    // The intended path stands out: wider than any trial's line.
    const { assert!(INTENDED_WIDTH > SERIES_WIDTH) };
    let t = texts(&els);
    for k in 0..3 {
        assert!(t.contains(&format!("trial {k}")));
    }
    assert!(t.contains(&"intended path".to_string()));
    assert!(plot::loci_figure("x", &intended, &[]).is_err());
}

fn experiments() -> Vec<Experiment> {
    vec![
        Experiment {
            name: "a".into(),
            trials: 4,
            successes: 3,
            path_errors_m: vec![0.01, 0.02, 0.03, 0.015],
        },
        Experiment {
            name: "b".into(),
            trials: 2,
            successes: 0,
            path_errors_m: vec![0.05],
        },
        Experiment {
            name: "c".into(),
            trials: 15,
            successes: 10,
            path_errors_m: vec![0.002; 15],
        },
    ]
}

#[test]
fn statistics_figures_have_one_entry_per_experiment() {
    let exps = experiments();
    let els = parse(&plot::path_error_cdf_figure(&exps, "max_position_deviation_m").unwrap());
    for (k, e) in exps.iter().enumerate() {
        let steps = curves(&els, &palette::svg(palette::series(k)));
        assert_eq!(steps.len(), 1, "{}: one CDF", e.name);
        // (0, 0), two points per trial, and the run-out to the right edge.
        assert_eq!(steps[0].points().len(), 2 * e.path_errors_m.len() + 2);
        assert!(texts(&els).contains(&format!("{} (n = {})", e.name, e.path_errors_m.len())));
    }
    assert!(texts(&els).iter().any(|t| t.contains("(cm)")));

    let els = parse(&plot::success_rate_figure(&exps, "success").unwrap());
    let t = texts(&els);
    for (k, e) in exps.iter().enumerate() {
        assert!(t.contains(&format!("{}/{}", e.successes, e.trials)));
        assert!(t.contains(&e.name));
        let c = palette::svg(palette::series(k));
        assert_eq!(
            with(&els, "circle", "fill", &c).len(),
            1,
            "{}: its rate",
            e.name
        );
        // The interval: one vertical bar and two caps.
        assert_eq!(with(&els, "polyline", "stroke", &c).len(), 3);
    }
}

#[test]
fn the_sweep_figure_has_one_median_per_level_from_the_committed_baseline() {
    let (gate, dir) =
        mobipulator::report::gate::GateSpec::load(&repo("scenarios/ci/gate.toml")).unwrap();
    let mut levels = Vec::new();
    for l in &gate.levels {
        let d = dir.join(&gate.baseline).join(format!("level_{}", l.name));
        let t = read_trials(&d).unwrap();
        let e = Experiment::from_table(
            &l.name,
            &t,
            &d.join("trials.csv"),
            "success",
            &gate.path_error_metric,
        )
        .unwrap();
        levels.push(SweepLevel {
            name: l.name.clone(),
            friction: l.set["physics.ring_on_paper.mu_static"],
            experiment: e,
        });
    }
    let dots: usize = levels
        .iter()
        .map(|l| l.experiment.path_errors_m.len())
        .sum();
    let n_levels = levels.len();
    let series = [SweepSeries {
        label: "baseline".into(),
        levels,
    }];
    let els =
        parse(&plot::sweep_figure(&series, "μ", &gate.path_error_metric, Some(0.06)).unwrap());
    let c = palette::svg(palette::series(0));
    let medians = curves(&els, &c);
    assert_eq!(medians.len(), 1);
    assert_eq!(medians[0].points().len(), n_levels);
    let small = with(&els, "circle", "fill", &c)
        .iter()
        .filter(|e| e.get("r") == Some("3"))
        .count();
    assert_eq!(small, dots, "one dot per trial that ran");
}

#[test]
fn bad_tables_are_refused_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("batch.toml"),
        "scenario = \"x\"\nseed = 1\ntrials = 1\n",
    )
    .unwrap();
    std::fs::write(
        d.join("trials.csv"),
        "scenario,trial,seed,ok,failure,success\nx,0,1,true,,true\n",
    )
    .unwrap();
    let t = read_trials(d).unwrap();
    let file = d.join("trials.csv");
    let e = Experiment::from_table("x", &t, &file, "success", "max_position_deviation_m")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("trials.csv") && e.contains("max_position_deviation_m"),
        "{e}"
    );
    // A metric cell that is not of its metric's type is refused where the table is read.
    std::fs::write(
        d.join("trials.csv"),
        "scenario,trial,seed,ok,failure,success,max_position_deviation_m\nx,0,1,true,,true,abc\n",
    )
    .unwrap();
    let e = read_trials(d).unwrap_err().to_string();
    assert!(
        e.contains("trials.csv") && e.contains("line 2") && e.contains("abc"),
        "{e}"
    );
}

static TINY: std::sync::LazyLock<String> =
    std::sync::LazyLock::new(|| common::r_turn_scenario("tiny_turn", 2.0, "loop = \"closed\"\n"));

fn loci_batch(out: &Path, jobs: usize) {
    let t = Template::parse(&TINY, "tiny_turn.toml", "tiny_turn").unwrap();
    let spec = BatchSpec {
        trials: 3,
        seed: 5,
        jobs,
        out: out.to_path_buf(),
        resume: false,
        shard: None,
        progress: false,
    };
    run_batch(&t, &LociTrial::new(out.join("loci")), &spec).unwrap();
}

#[test]
fn batch_loci_are_one_file_per_trial_and_do_not_depend_on_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    loci_batch(&a, 1);
    loci_batch(&b, 2);
    for k in 0..3 {
        let f = format!("loci/trial_{k:04}.csv");
        assert_eq!(
            std::fs::read(a.join(&f)).unwrap(),
            std::fs::read(b.join(&f)).unwrap(),
            "{f}"
        );
    }
    let loci = read_loci(&a.join("loci")).unwrap();
    assert_eq!(loci.iter().map(|(i, _)| *i).collect::<Vec<_>>(), [0, 1, 2]);
    for (_, rows) in &loci {
        assert!(rows.len() > 3);
        // Decimated to half a second, except the last row, which ends the trial.
        for w in rows[..rows.len() - 1].windows(2) {
            assert!(w[1].t - w[0].t >= 0.5 - 1e-9, "{} → {}", w[0].t, w[1].t);
        }
        assert!(rows
            .iter()
            .all(|r| r.x_p.is_finite() && r.theta_p.is_finite()));
    }
    // The batch's files are what a batch without loci writes.
    let c = dir.path().join("c");
    let t = Template::parse(&TINY, "tiny_turn.toml", "tiny_turn").unwrap();
    let spec = BatchSpec {
        trials: 3,
        seed: 5,
        jobs: 1,
        out: c.clone(),
        resume: false,
        shard: None,
        progress: false,
    };
    run_batch(&t, &mobipulator::batch::trials::LoopTrial, &spec).unwrap();
    assert_eq!(
        std::fs::read(a.join("trials.csv")).unwrap(),
        std::fs::read(c.join("trials.csv")).unwrap()
    );
}

#[test]
fn the_plot_command_draws_every_figure_and_names_a_missing_batch_file() {
    let dir = tempfile::tempdir().unwrap();
    let scen = dir.path().join("scenarios");
    std::fs::create_dir_all(&scen).unwrap();
    for f in [
        "hexagon.toml",
        "switch_p.toml",
        "switch_q.toml",
        "switch_r.toml",
    ] {
        std::fs::copy(repo("scenarios").join(f), scen.join(f)).unwrap();
    }
    std::fs::write(scen.join("tiny_turn.toml"), &*TINY).unwrap();
    let batch = dir.path().join("b");
    loci_batch(&batch, 1);
    let out = dir.path().join("figs");
    // `plot --scenarios SCEN`, from the repository, for the rest of the arguments.
    let plot = || {
        let mut c = assert_cmd::Command::cargo_bin("mobipulator").unwrap();
        c.current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["plot", "--scenarios"])
            .arg(&scen);
        c
    };
    plot()
        .arg("--loci")
        .arg(&batch)
        .arg("--batch")
        .arg(&batch)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let mut files: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "fig3_region.svg",
            "fig4_line.svg",
            "fig5_switching.svg",
            "fig6a_rotation.svg",
            "fig6c_tiny_turn.svg",
            "stats_friction_sweep.svg",
            "stats_path_error_cdf.svg",
            "stats_success_rates.svg",
        ]
    );
    let loci = parse(&std::fs::read_to_string(out.join("fig6c_tiny_turn.svg")).unwrap());
    assert_eq!(
        texts(&loci)
            .iter()
            .filter(|t| t.starts_with("trial "))
            .count(),
        3,
        "one legend entry per trial"
    );

    // Two batches of one scenario would write one locus figure twice: refused, naming the file.
    let twin = dir.path().join("b2");
    loci_batch(&twin, 1);
    let a = plot()
        .arg("--loci")
        .arg(&batch)
        .arg(&twin)
        .arg("--out")
        .arg(dir.path().join("twins"))
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
    assert!(
        err.contains("fig6c_tiny_turn.svg") && err.contains("written twice"),
        "{err}"
    );

    // A run that draws no locus figure removes the one the earlier run left, and says so.
    let a = plot()
        .arg("--batch")
        .arg(&batch)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let err = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
    assert!(!out.join("fig6c_tiny_turn.svg").exists());
    assert!(out.join("stats_success_rates.svg").exists());
    assert!(
        err.contains("fig6c_tiny_turn.svg") && err.contains("earlier run"),
        "{err}"
    );

    // A batch folder without trials.csv: exit 2, the file named.
    std::fs::remove_file(batch.join("trials.csv")).unwrap();
    let a = plot()
        .arg("--batch")
        .arg(&batch)
        .arg("--out")
        .arg(&out)
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
    assert!(err.contains("trials.csv"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn merged_shards_keep_every_trials_locus() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    loci_batch(&whole, 1);
    let t = Template::parse(&TINY, "tiny_turn.toml", "tiny_turn").unwrap();
    let mut shards = Vec::new();
    for part in 1..=2 {
        let out = dir.path().join(format!("shard{part}"));
        let spec = BatchSpec {
            trials: 3,
            seed: 5,
            jobs: 1,
            out: out.clone(),
            resume: false,
            shard: Some(mobipulator::batch::Shard { part, count: 2 }),
            progress: false,
        };
        run_batch(&t, &LociTrial::new(out.join("loci")), &spec).unwrap();
        shards.push(out);
    }
    let merged = dir.path().join("merged");
    let dirs: Vec<&Path> = shards.iter().map(|p| p.as_path()).collect();
    mobipulator::batch::merge_dirs(&dirs, &merged).unwrap();
    assert_eq!(
        read_loci(&merged.join("loci")).unwrap(),
        read_loci(&whole.join("loci")).unwrap()
    );
}

/// A tiny kinematic stand-in for one of the paper job's experiments.
fn tiny_experiment(name: &str, lp: &str) -> String {
    TINY.replace("name = \"tiny_turn\"", &format!("name = \"{name}\""))
        .replace("loop = \"closed\"", &format!("loop = \"{lp}\""))
}

#[test]
fn the_paper_job_keeps_hexagon_loci_and_draws_the_figures_unless_told_not_to() {
    let dir = tempfile::tempdir().unwrap();
    let scen = paper_folder::write(dir.path(), false, tiny_experiment);
    let run = |out: &Path, extra: &[&str]| {
        assert_cmd::Command::cargo_bin("mobipulator")
            .unwrap()
            .args([
                "paper",
                "--hexagon-trials",
                "2",
                "--switch-trials",
                "2",
                "--random-paths",
                "0",
                "--random-paths-physics",
                "0",
                "--jobs",
                "1",
            ])
            .arg("--scenarios")
            .arg(&scen)
            .arg("--out")
            .arg(out)
            .args(extra)
            .assert()
            .success();
    };
    let out = dir.path().join("paper");
    run(&out, &[]);
    for e in ["hexagon_open_loop", "hexagon_closed_loop"] {
        assert_eq!(
            read_loci(&out.join(e).join("loci")).unwrap().len(),
            2,
            "{e}"
        );
    }
    assert!(!out.join("switch_r_open_loop/loci").exists());
    let figs = out.join("figures");
    for f in [
        "fig3_region.svg",
        "fig4_line.svg",
        "fig5_switching.svg",
        "fig6a_rotation.svg",
        "fig6b_hexagon_open_loop.svg",
        "fig6c_hexagon_closed_loop.svg",
        "stats_friction_sweep.svg",
        "stats_path_error_cdf.svg",
        "stats_success_rates.svg",
    ] {
        parse(&std::fs::read_to_string(figs.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")));
    }
    // The statistics list the four experiments.
    let t = texts(&parse(
        &std::fs::read_to_string(figs.join("stats_success_rates.svg")).unwrap(),
    ));
    for e in [
        "hexagon_open_loop",
        "hexagon_closed_loop",
        "switch_r_open_loop",
        "switch_r_closed_loop",
    ] {
        assert!(t.contains(&e.to_string()), "{e}");
    }
    // Fig. 3 at the paper's θ_R = 30°.
    let f3 = texts(&parse(
        &std::fs::read_to_string(figs.join("fig3_region.svg")).unwrap(),
    ));
    assert!(f3.iter().any(|t| t.contains("30.0°")), "{f3:?}");

    let quiet = dir.path().join("quiet");
    run(&quiet, &["--no-figures"]);
    assert!(!quiet.join("figures").exists());
    assert!(quiet.join("table.md").exists());
}

/// Copies a folder's tree (the scenarios and the gate's baseline a fresh clone has).
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

#[test]
fn plot_on_a_fresh_clone_draws_what_it_can_and_skips_the_paper_jobs_figures() {
    // No paper job has run: `results/paper` does not exist until the figures' own default
    // --out (results/paper/figures) creates it, which must not pass for the job's output.
    let d = tempfile::tempdir().unwrap();
    copy_tree(&repo("scenarios"), &d.path().join("scenarios"));
    copy_tree(
        &repo("results/baselines"),
        &d.path().join("results/baselines"),
    );
    for round in 0..2 {
        let o = assert_cmd::Command::cargo_bin("mobipulator")
            .unwrap()
            .current_dir(d.path())
            .arg("plot")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "round {round}: {err}");
        assert!(
            err.contains("Fig. 6b, 6c and the batch statistics skipped"),
            "round {round}: {err}"
        );
        assert!(d
            .path()
            .join("results/paper/figures/fig3_region.svg")
            .is_file());
    }
}
