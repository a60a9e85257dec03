//! The two switching policies (`control::escape`), their failure classes, and the start search
//! (`control::start`), on the ideal model.

use std::path::Path;

use mobipulator::batch::draw_trial;
use mobipulator::control::{
    Controller, Failure, PlannerOutcome, Predictor, StartGrid, StartSearch, SwitchingPolicy,
};
use mobipulator::model::Pose2;
use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::{NamedPoint, ReferencePoint, Scenario};
use mobipulator::sim::TrajectoryRow;
use mobipulator::sim::{run, Outcome, RunSummary};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(&root().join("scenarios").join(format!("{name}.toml")))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn simulate(sc: &Scenario) -> (RunSummary, Vec<TrajectoryRow>) {
    simulate_with(sc, &mut sc.controller())
}

/// The scenario on the kinematic plant driven by `controller`, which the caller keeps to read its
/// reports afterwards.
fn simulate_with(sc: &Scenario, controller: &mut Controller) -> (RunSummary, Vec<TrajectoryRow>) {
    let mut rows = Vec::new();
    let summary = run(
        controller,
        &mut sc.kinematic_plant(),
        &sc.region(),
        sc.max_duration(),
        |r| rows.push(r),
    );
    (summary, rows)
}

/// Every row that follows an escape phase (not tracking, done or stuck) keeps the ideal model in H.
fn assert_escape_steps_in_h(rows: &[TrajectoryRow]) {
    let out: Vec<String> = rows
        .windows(2)
        .filter(|w| !matches!(w[0].phase.as_str(), "tracking" | "done" | "stuck"))
        .filter(|w| w[1].min_clearance < 0.0)
        .map(|w| {
            format!(
                "t {:.2} s {:.4} {} → {} {:?}: {:.2} mm",
                w[1].t,
                w[1].s,
                w[0].phase,
                w[1].phase,
                w[1].event,
                1e3 * w[1].min_clearance
            )
        })
        .collect();
    assert!(out.is_empty(), "escape steps out of H: {out:?}");
}

fn with_policy(mut sc: Scenario, policy: SwitchingPolicy) -> Scenario {
    sc.file.controller.switching_policy = policy;
    sc
}

/// Eq. (18): over one repetition of the paper's policy the drift k_F cancels and the net motion is
/// k_g·(α₁ + α₂)·δt, i.e. g at the start times ∫α dt over both halves.
fn check_eq_18(name: &str) {
    let mut sc = with_policy(scenario(name), SwitchingPolicy::Paper);
    let dt = 0.2;
    sc.file.controller.bracket_dt_s = dt;
    sc.file.controller.control_period_s = 0.01;
    let (_, rows) = simulate(&sc);
    let first = rows
        .iter()
        .position(|r| r.phase == "bracket_back")
        .unwrap_or_else(|| panic!("{name}: no repetition"));
    let start_event = &rows[first].event;
    // The paper's pattern: the same end in both halves.
    assert!(
        start_event.ends_with("lmax_lmax") || start_event.ends_with("lmin_lmin"),
        "{name}: {start_event}"
    );
    let last = first
        + rows[first..]
            .iter()
            .position(|r| r.phase != "bracket_back" && r.phase != "bracket_forward")
            .unwrap_or(rows.len() - first)
            .max(1);
    let last = (first + 1..=last)
        .find(|&i| {
            i > first && rows[i].phase == "bracket_back" && rows[i - 1].phase == "bracket_forward"
        })
        .unwrap_or(last);
    let (a, b) = (&rows[first], &rows[last]);
    let c = sc.file.robot.c;
    let kg = nalgebra::Vector2::new(a.theta_r.cos(), a.theta_r.sin()) * (c / 4.0);
    let alpha_dt: f64 = rows[first..last]
        .windows(2)
        .map(|w| w[0].alpha * (w[1].t - w[0].t))
        .sum();
    let net = nalgebra::Vector2::new(b.x_r - a.x_r, b.y_r - a.y_r);
    let predicted = kg * alpha_dt;
    // The drift each half cancels: |k_F|·δt, k_F = F·x'_P/T at the start.
    let (k, r) = (sc.kinematics(), sc.region());
    let p = Predictor {
        kinematics: &k,
        region: &r,
        path: &sc.path,
    };
    let d = p.shape_rate(&Pose2::new(a.x_r, a.y_r, a.theta_r), a.s, 1.0, 0.0);
    let drift = (d[0].hypot(d[1])) * dt;
    // Second-order terms (the bracket [f_β, f_α] over δt², α held per 10 ms step) stay far below the
    // first-order drift the two halves cancel.
    assert!(
        (net - predicted).norm() < 0.1 * drift,
        "{name}: net {net:?} vs k_g(α₁+α₂)δt {predicted:?}, drift cancelled {drift:e} m"
    );
    assert!(
        b.s == a.s,
        "{name}: the repetition returns the sheet to where it was"
    );
}

#[test]
fn paper_repetition_is_eq_18_at_p() {
    check_eq_18("switch_p");
}

#[test]
fn paper_repetition_is_eq_18_at_q() {
    check_eq_18("switch_q");
}

/// `sc` as the tests of the escapes' other mechanisms were measured: without the deep search
/// (`pivot_deep_expansions = 0`) and with the budgets before it (50 repetitions, the run's limit
/// 3T + 2δt·50), its start searched again so. With the deep search, several of their paths
/// complete without the mechanism too.
fn without_the_deep_search(mut sc: Scenario) -> Scenario {
    sc.file.controller.pivot_deep_expansions = 0;
    sc.file.controller.max_repetitions = 50;
    if sc.file.simulation.max_duration_s == 0.0 {
        sc.file.simulation.max_duration_s =
            3.0 * sc.path.duration() + 2.0 * sc.file.controller.bracket_dt_s * 50.0;
    }
    Scenario::rebuild(sc).unwrap_or_else(|e| panic!("{e}"))
}

fn benchmark() -> Template {
    Template::load(&root().join("scenarios/bench/random_paths.toml"))
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn no_step_leaves_h_on_the_first_20_benchmark_paths_under_either_policy() {
    let t = benchmark();
    for i in 0..20 {
        let (_, sc, _) = draw_trial(&t, 1, i);
        let sc = sc.unwrap_or_else(|e| panic!("trial {i}: {e}"));
        for policy in [SwitchingPolicy::Search, SwitchingPolicy::Paper] {
            let sc = with_policy(sc.clone(), policy);
            let (s, rows) = simulate(&sc);
            // The escapes (repetitions and approaches, checked on the model before they run) never
            // leave H. Tracking between switching points can: its look-ahead samples H every 50 ms
            // and the L_mid servo lags a fast-moving segment (README: measured depth).
            assert!(
                rows.windows(2)
                    .filter(|w| !matches!(w[0].phase.as_str(), "tracking" | "done" | "stuck"))
                    .all(|w| w[1].min_clearance >= 0.0),
                "trial {i}, {policy:?}: a step of an escape left H"
            );
            let worst = rows.iter().map(|r| r.min_clearance).fold(0.0, f64::min);
            if worst < 0.0 {
                eprintln!("trial {i}, {policy:?}: tracking left H by {:.2e} m", -worst);
            }
            // Every run ends completed or with a failure class (never the time budget).
            assert!(
                matches!(s.outcome, Outcome::Completed | Outcome::Stuck(_)),
                "trial {i}, {policy:?}: {:?}",
                s.outcome
            );
        }
    }
}

#[test]
fn a_pinch_during_pure_translation_has_no_escape_direction() {
    // Benchmark trial 3 (batch seed 1): an R pinch met while the sheet only translates, where the
    // brackets span 3 of the 4 dimensions and θ_R cannot change at fixed s (`model::lie`). The
    // repetitions alone, without the sequence search that goes back into the turn before.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 3);
    let mut sc = sc.unwrap();
    sc.file.controller.sequence_search = false;
    let (s, _) = simulate(&sc);
    assert_eq!(
        s.outcome,
        Outcome::Stuck(Failure::NoEscapeDirection { rank: 3 }),
        "{:?}",
        s.events.last()
    );
}

#[test]
fn a_benchmark_path_completes_only_with_halves_that_start_at_their_end() {
    // Benchmark trial 50 (batch seed 1): its R pinches are escaped by repetitions whose halves begin
    // with α servoing to the half's end at β = 0; with the paper's halves alone it is given up.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 50);
    let sc = sc.unwrap();
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(s.switching_points >= 1);
    let shifted = rows
        .iter()
        .filter(|r| r.phase.starts_with("bracket_") && r.beta == 0.0)
        .count();
    assert!(shifted > 0, "no step of a bracket half ran at β = 0");
    assert!(
        rows.iter()
            .filter(|r| r.phase.starts_with("bracket_"))
            .all(|r| r.min_clearance >= 0.0),
        "a bracket step left H"
    );
    let mut without = sc.clone();
    without.file.controller.bracket_shift = false;
    without.file.controller.sequence_search = false;
    let (s, _) = simulate(&without);
    assert!(
        matches!(s.outcome, Outcome::Stuck(_)),
        "without shifts: {:?}",
        s.outcome
    );
}

#[test]
fn turn_anticipation_keeps_a_benchmark_path_switching_free() {
    // Benchmark trial 98 (batch seed 1): the straight move after a turn pulls the sheet towards the
    // robot (θ_R's equilibrium there is unstable), so tracking the turn at L_mid meets R in that move,
    // where no repetition can turn θ_R (rank 3). Servoing α elsewhere on LL' through the turn leaves
    // θ_R where the move stays clear.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 98);
    let sc = sc.unwrap();
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert_eq!(s.switching_points, 0);
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
    let mut without = sc.clone();
    without.file.controller.turn_anticipation = false;
    without.file.controller.sequence_search = false;
    let (s, _) = simulate(&without);
    assert_eq!(
        s.outcome,
        Outcome::Stuck(Failure::NoEscapeDirection { rank: 3 }),
        "{:?}",
        s.events.last()
    );
    // The paper's controller tracks at L_mid throughout: the same pinch.
    let (s, _) = simulate(&with_policy(sc, SwitchingPolicy::Paper));
    assert!(s.switching_points > 0);
}

#[test]
fn identical_repetitions_end_no_progress_long_before_the_budget() {
    let sc = with_policy(scenario("switch_q"), SwitchingPolicy::Paper);
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Stuck(Failure::NoProgress));
    let c = sc.file.controller;
    assert!(
        s.repetitions <= c.no_progress_repetitions + 1,
        "{}",
        s.repetitions
    );
    assert!(s.repetitions < c.max_repetitions / 5);
    // The paper's repetitions are all alike: one pattern throughout.
    let patterns: std::collections::BTreeSet<String> = rows
        .iter()
        .filter(|r| r.event.starts_with("repetition_") || r.event.starts_with("switch_"))
        .map(|r| r.event.rsplit('_').take(2).collect::<Vec<_>>().join("_"))
        .collect();
    assert_eq!(patterns.len(), 1, "{patterns:?}");
}

#[test]
fn the_paper_policy_escapes_the_committed_r() {
    let sc = with_policy(scenario("switch_r"), SwitchingPolicy::Paper);
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Completed);
    assert!(s.repetitions >= 1);
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0));
}

fn least_clearance(sc: &Scenario, start: Pose2) -> f64 {
    let (k, r) = (sc.kinematics(), sc.region());
    let c = sc.file.controller;
    let p = Predictor {
        kinematics: &k,
        region: &r,
        path: &sc.path,
    };
    let out = p.rollout(
        start,
        0.0,
        1.0,
        &c.tracking_policy(),
        1.05 * sc.path.duration(),
        c.lookahead_step_s,
    );
    assert!(out.stayed_in_h && out.end_s >= 1.0);
    out.min_clearance
}

#[test]
fn start_auto_finds_a_hexagon_start_at_least_as_clear_as_the_committed_one() {
    let committed = Scenario::builtin_default();
    let mut file = committed.file.clone();
    file.start.auto = true;
    let auto = Scenario::rebuild(Scenario {
        file,
        ..committed.clone()
    })
    .unwrap();
    let (a, b) = (
        least_clearance(&auto, auto.start_shape),
        least_clearance(&committed, committed.start_shape),
    );
    // Equal to 1 µm: the grid does not hold the committed pose itself; the refined best lies 0.06 µm
    // below it.
    assert!(
        a >= b - 1e-6,
        "auto start {:?}: {a} m; committed: {b} m",
        auto.start_shape
    );
    let (s, _) = simulate(&auto);
    assert_eq!(s.outcome, Outcome::Completed);
    assert_eq!(s.switching_points, 0);
}

#[test]
fn the_search_covers_every_edge_and_finds_no_free_start_about_the_centre() {
    let base = Scenario::builtin_default();
    let search = |reference| {
        let mut sc = base.clone();
        sc.file.path.reference_point = ReferencePoint::Named(reference);
        let sc = Scenario::rebuild(sc).unwrap();
        let (k, r) = (sc.kinematics(), sc.region());
        StartSearch {
            kinematics: &k,
            region: &r,
            path: &sc.path,
            params: &sc.file.controller,
        }
        .candidates(&StartGrid::default())
    };
    let edge = search(NamedPoint::EdgeMinusX);
    let centre = search(NamedPoint::Centre);
    let edges: std::collections::BTreeSet<&str> = edge.iter().map(|c| c.edge.label()).collect();
    assert_eq!(edges.len(), 4, "{edges:?}");
    assert!(
        edge[0].completes,
        "no switching-free start about the edge midpoint"
    );
    assert!(centre.iter().all(|c| !c.completes));
    assert!(edge
        .iter()
        .chain(&centre)
        .all(|c| c.min_clearance.is_finite() && c.s_reached.is_finite()));
}

#[test]
fn a_random_path_is_refused_when_the_drawn_waypoints_are_bad() {
    let e = Template::parse(
        "[path]\nkind = \"waypoints\"\nwaypoints = { random_waypoints = [1, 6, 0.05, 0.3, 120.0] }\n",
        "r.toml",
        "r",
    )
    .unwrap_err();
    assert_eq!(e.key(), Some("path.waypoints"));
    assert!(e.to_string().starts_with("r.toml:3:"), "{e}");
}

#[test]
fn a_path_no_start_can_begin_is_refused_naming_the_waypoint() {
    // A quarter turn of the sheet about its centre at 120°/s (the path lasts 0.75 s): about the centre
    // θ_R drifts by more than twice the sheet's angle from any edge, so from every start tracking
    // pinches before the path has gone δt/4 (0.75 s) — there is no room to back up.
    let text = "[path]\nkind = \"waypoints\"\nreference_point = \"centre\"\n\
                angular_speed_deg_s = 120.0\nwaypoints = [[0.0, 0.0, 0.0], [0.0, 0.0, 90.0]]\n\
                [start]\nauto = true\n";
    let e = Scenario::from_toml(text, "p.toml", "p").unwrap_err();
    assert_eq!(e.key(), Some("start.auto"));
    let msg = e.to_string();
    assert!(msg.starts_with("p.toml:7:1:"), "{msg}");
    assert!(msg.contains("waypoint 1"), "{msg}");
    // Slower, the same turn can be begun (and is then escaped or given up with a class).
    let slow = text.replace("120.0", "30.0");
    assert!(Scenario::from_toml(&slow, "p.toml", "p").is_ok());
}

#[test]
fn an_unknown_switching_policy_is_refused_with_its_line() {
    let e = Scenario::from_toml("[controller]\nswitching_policy = \"fast\"\n", "c.toml", "c")
        .unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("c.toml:2:"), "{msg}");
    assert!(msg.contains("fast"), "{msg}");
    let e = Scenario::from_toml("[controller]\nno_progress_repetitions = 0\n", "c.toml", "c")
        .unwrap_err();
    assert_eq!(e.key(), Some("controller.no_progress_repetitions"));
    let e = Scenario::from_toml("\n[controller]\npivot_patience = 200000\n", "c.toml", "c")
        .unwrap_err();
    assert_eq!(e.key(), Some("controller.pivot_patience"));
    let msg = e.to_string();
    assert!(
        msg.starts_with("c.toml:3:") && msg.contains("200000"),
        "{msg}"
    );
    let ok = Scenario::from_toml("[controller]\npivot_patience = 300\n", "c.toml", "c").unwrap();
    assert_eq!(ok.file.controller.pivot_patience, 300);
}

#[test]
fn the_auto_start_takes_a_start_the_full_controller_completes_from() {
    // Benchmark trial 35 (batch seed 1): tracking alone meets a switching point from every candidate
    // start, and the escapes from the start it ranks best give up; from a distinct candidate further
    // down they succeed, and `start.auto` finds it by running the controller on the ideal model.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 35);
    let sc = without_the_deep_search(sc.unwrap());
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(s.switching_points >= 1);
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
    let mut ranked = sc.clone();
    ranked.file.start.auto_controller_runs = 0;
    let ranked = Scenario::rebuild(ranked).unwrap_or_else(|e| panic!("{e}"));
    assert_ne!(ranked.start_shape, sc.start_shape);
    let (s, _) = simulate(&ranked);
    assert!(
        matches!(s.outcome, Outcome::Stuck(_)),
        "from the start tracking ranks best: {:?}",
        s.outcome
    );
}

#[test]
fn a_benchmark_path_completes_only_with_the_sequence_search() {
    // Benchmark trial 17 (batch seed 1): a straight move pulls the sheet towards the robot, θ_R's
    // unstable heading, and meets R where nothing at fixed s turns θ_R (rank 3). The sequence search
    // goes back into the turn before (s down to 0.21 from 0.32) and finds the primitives there that
    // leave θ_R where the move stays clear. With `escape_plans_first` off (its start searched so
    // too): with it, the default, the sequence search runs at the pinch before any repetition.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 17);
    let mut sc = sc.unwrap();
    sc.file.controller.escape_plans_first = false;
    let sc = Scenario::rebuild(sc).unwrap();
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    let sequences: Vec<&TrajectoryRow> = rows
        .iter()
        .filter(|r| r.event.split(';').any(|e| e.starts_with("sequence_")))
        .collect();
    assert!(!sequences.is_empty(), "no sequence ran");
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
    // The first sequence goes back more than two of a repetition's δt halves.
    let path_s = sc.path.duration();
    let first = rows
        .iter()
        .position(|r| r.event.split(';').any(|e| e.starts_with("sequence_")))
        .unwrap();
    // The sequence's rows: up to the next decision's event.
    let next_decision = |r: &&TrajectoryRow| {
        ["repetition_", "escaped_", "approach", "stuck_"]
            .iter()
            .any(|k| r.event.contains(k))
    };
    let lowest = rows[first..]
        .iter()
        .take_while(|r| !next_decision(r))
        .map(|r| r.s)
        .fold(f64::INFINITY, f64::min);
    assert!(
        (rows[first].s - lowest) * path_s > 2.0 * sc.file.controller.bracket_dt_s,
        "the sequence went back {:.1} s only",
        (rows[first].s - lowest) * path_s
    );
    let mut without = sc.clone();
    without.file.controller.sequence_search = false;
    let (s, _) = simulate(&without);
    assert!(
        matches!(s.outcome, Outcome::Stuck(_)),
        "without the sequence search: {:?}",
        s.outcome
    );
}

#[test]
fn the_replacement_search_keeps_the_model_in_h_and_reports_how_near_it_got() {
    // Benchmark trial 2 (batch seed 1) from the start tracking ranks best: R on a straight move
    // (rank 3), where the sequence search finds nothing and the re-placement search runs.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 2);
    let mut sc = sc.unwrap();
    sc.file.start.auto_controller_runs = 0;
    let mut sc = without_the_deep_search(sc);
    sc.file.controller.replacement_search = true;
    let once = || {
        let mut controller = sc.controller();
        let (s, rows) = simulate_with(&sc, &mut controller);
        (s, rows, controller.replacement_searches().to_vec())
    };
    let (s, rows, reports) = once();
    assert!(!reports.is_empty(), "no re-placement search ran");
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
    let expansions = sc.file.controller.replacement_expansions as usize;
    for r in &reports {
        let goals: usize = r.goal_marks.iter().map(|g| g.1).sum();
        assert!(goals > 0, "no goal poses behind the pinch: {r:?}");
        assert!(r.expanded <= expansions && r.states > 0, "{r:?}");
        // The nearest approach is a distance: finite, and no nearer than 0 nor farther than the
        // start's position and heading offsets put together.
        let (dp, dth, _) = r.best_distance;
        assert!(
            dp.is_finite() && dth.is_finite() && dp >= 0.0 && dth >= 0.0,
            "{r:?}"
        );
        assert!(r.best_at_goal_s.0.is_finite(), "{r:?}");
    }
    // Same inputs, same searches (wall times aside) and the same run.
    let (s2, rows2, reports2) = once();
    let strip = |v: &[mobipulator::control::ReplaceReport]| {
        v.iter()
            .map(|r| {
                let mut r = r.clone();
                r.wall_s = (0.0, 0.0);
                r
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&reports), strip(&reports2));
    assert_eq!(s.outcome, s2.outcome);
    assert_eq!(rows.len(), rows2.len());
}

#[test]
fn a_benchmark_path_completes_only_with_the_leaf_slide() {
    // Benchmark trial 92 (batch seed 1): the sequence search finds nothing at a pinch on a straight
    // move; the leaf slide (`leaf_slide`, off by default) moves the robot across g along the move's
    // leaf, by repetitions whose halves servo to opposite ends, to where tracking gets further.
    // The pivot planner off: the leaf slide is measured alone.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 92);
    let mut sc = sc.unwrap();
    sc.file.controller.pivot_planner = false;
    let sc = Scenario::rebuild(sc).unwrap();
    let (s, _) = simulate(&sc);
    assert!(
        matches!(s.outcome, Outcome::Stuck(_)),
        "without the leaf slide: {:?}",
        s.outcome
    );
    let mut with = sc.clone();
    with.file.controller.leaf_slide = true;
    // The start search runs the controller being measured, as the benchmark does.
    let with = Scenario::rebuild(with).unwrap();
    let (s, rows) = simulate(&with);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(
        rows.iter()
            .any(|r| r.event.split(';').any(|e| e.starts_with("sequence_"))),
        "no slide ran"
    );
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
}

/// The benchmark scenario of trial `i` (batch seed 1) with tube following on, the tube's exit
/// conditioned on the next turn and the leaf slide aimed at the tube, the pivot planner off; the
/// start searched again with that controller, as the benchmark does.
fn with_tubes(i: usize) -> Scenario {
    let (_, sc, _) = draw_trial(&benchmark(), 1, i);
    let mut sc = sc.unwrap_or_else(|e| panic!("trial {i}: {e}"));
    sc.file.controller.pivot_planner = false;
    // As measured: the planners after the repetitions, not first (`escape_plans_first`).
    sc.file.controller.escape_plans_first = false;
    sc.file.controller.tube_tracking = true;
    sc.file.controller.tube_exit_turn = true;
    sc.file.controller.leaf_slide = true;
    Scenario::rebuild(sc).unwrap_or_else(|e| panic!("trial {i}: {e}"))
}

#[test]
fn tube_following_keeps_the_escapes_in_h_and_reports_its_tubes() {
    // The first five benchmark paths with every tube key on: no step of an escape leaves H, every
    // run ends completed or with a class, and each run reports the tubes it built — within the
    // straights they were built on, with an exit no wider than the sheet's diagonal.
    for i in 0..5 {
        let sc = with_tubes(i);
        let mut controller = sc.controller();
        let (s, rows) = simulate_with(&sc, &mut controller);
        assert!(
            rows.windows(2)
                .filter(|w| !matches!(w[0].phase.as_str(), "tracking" | "done" | "stuck"))
                .all(|w| w[1].min_clearance >= 0.0),
            "trial {i}: a step of an escape left H"
        );
        assert!(
            matches!(s.outcome, Outcome::Completed | Outcome::Stuck(_)),
            "trial {i}: {:?}",
            s.outcome
        );
        let tubes = controller.tubes();
        assert!(!tubes.is_empty(), "trial {i}: no tube built");
        // A robot inside its tube (value ≥ 0) stands within a cell of one in it: the entry slice's
        // width counts at least that cell (1 mm). The exit width against the region's own pieces is
        // the unit test `control::tube::tests::the_exit_width_counts_…`.
        for t in tubes.iter().filter(|t| t.value_m >= 0.0) {
            assert!(t.entry_width_m >= 1e-3 - 1e-12, "trial {i}: {t:?}");
        }
    }
}

#[test]
fn the_leaf_slide_aimed_at_the_tube_completes_a_benchmark_path() {
    // Benchmark trial 92, as with the leaf slide alone: with tube following on, the slide's goal is
    // 1 mm inside the tube of the rest of the straight (`control::tube`), and it gets there.
    let sc = with_tubes(92);
    let mut controller = sc.controller();
    let (s, rows) = simulate_with(&sc, &mut controller);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    let slide_s = rows
        .iter()
        .find(|r| r.event.split(';').any(|e| e.starts_with("sequence_")))
        .map(|r| r.s)
        .expect("no slide ran");
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
    // Where the slide left the robot: the first tube tracking builds after it (the escape clears
    // the one before) holds the robot's offset 1 mm or more deep, where every tube of that straight
    // built before the slide had the robot outside.
    let tubes = controller.tubes();
    let after = tubes
        .iter()
        .find(|t| t.s >= slide_s)
        .expect("no tube built after the slide");
    assert!(after.value_m >= 1e-3, "{after:?}");
    let before = tubes
        .iter()
        .filter(|t| t.s_exit == after.s_exit && t.s < slide_s);
    assert!(before.clone().count() > 0 && before.clone().all(|t| t.value_m < 0.0));
}

/// Benchmark trial `i` (batch seed 1) run under the default policy without the pivot planner (its
/// start searched with that controller), and the state where it stopped.
fn stopped_trial(i: usize) -> (Scenario, Controller, RunSummary, (f64, Pose2)) {
    let (_, sc, _) = draw_trial(&benchmark(), 1, i);
    let mut sc = sc.unwrap();
    sc.file.controller.pivot_planner = false;
    let sc = Scenario::rebuild(sc).unwrap();
    let mut controller = sc.controller();
    let (s, rows) = simulate_with(&sc, &mut controller);
    let last = rows.last().expect("rows");
    let end = (last.s, Pose2::new(last.x_r, last.y_r, last.theta_r));
    (sc, controller, s, end)
}

#[test]
fn the_deep_search_stops_at_its_expansions_unless_given_patience() {
    // Where the default policy without the planner gives benchmark trial 93 up: a first search
    // of one expansion on one grid finds nothing, and a deep search of 3 expansions follows.
    // With `pivot_deep_patience` 0 (the default) it stops at its 3 with no plan; given
    // patience, a search still getting nearer a goal goes on past them (and finds a plan at
    // its fifth, measured).
    let (sc, _, _, (s_end, end)) = stopped_trial(93);
    let s_ref = s_end + sc.file.controller.lookahead_s() / sc.path.duration();
    let search = |deep_patience: u32| {
        let mut sc = sc.clone();
        let c = &mut sc.file.controller;
        c.pivot_patience = 0;
        c.pivot_fallback_goal_offsets = 0;
        c.pivot_deep_expansions = 3;
        c.pivot_deep_patience = deep_patience;
        let sc = Scenario::rebuild(sc).unwrap_or_else(|e| panic!("{e}"));
        sc.controller().pivot_search(end, s_end, s_ref, 1).1
    };
    assert_eq!(
        mobipulator::control::ControllerParams::default().pivot_deep_patience,
        0
    );
    let without = search(0);
    assert!(without.deep && !without.found, "{without:?}");
    assert_eq!(without.expanded, 3);
    let with = search(1000);
    assert!(with.deep && with.found, "{with:?}");
    assert!(with.expanded > 3 && with.expanded <= 4 * 3, "{with:?}");
}

#[test]
fn the_deep_search_runs_on_the_second_goal_grid_alone_unless_each_search_is_asked_to() {
    // Where the default policy without the planner gives benchmark trial 93 up, a first search
    // of one expansion finds nothing. By default (`pivot_second_grid = "deep"`) the deep search
    // follows at once, on the second goal grid alone (whose goals hold the first grid's, by the
    // grids' construction: 21 offsets and 3.75° hold 11 and 7.5°): its
    // report has that grid's goals, and no search on the second grid at the first's expansions
    // or deep search on the first grid ran. With "each" both of those run first.
    use mobipulator::control::SecondGrid;
    let (sc, _, _, (s_end, end)) = stopped_trial(93);
    let s_ref = s_end + sc.file.controller.lookahead_s() / sc.path.duration();
    let search = |edit: &dyn Fn(&mut mobipulator::control::ControllerParams)| {
        let mut sc = sc.clone();
        let c = &mut sc.file.controller;
        c.pivot_patience = 0;
        c.pivot_deep_expansions = 3;
        edit(c);
        let sc = Scenario::rebuild(sc).unwrap_or_else(|e| panic!("{e}"));
        sc.controller().pivot_search(end, s_end, s_ref, 1).1
    };
    assert_eq!(
        mobipulator::control::ControllerParams::default().pivot_second_grid,
        SecondGrid::Deep
    );
    // Each grid's goals, from one search on it alone.
    let goals = |offsets: u32, step: f64| {
        search(&|c| {
            c.pivot_goal_offsets = offsets;
            c.pivot_goal_step_deg = step;
            c.pivot_fallback_goal_offsets = 0;
            c.pivot_deep_expansions = 0;
        })
        .goals
    };
    let d = mobipulator::control::ControllerParams::default();
    let (coarse, fine) = (
        goals(d.pivot_goal_offsets, d.pivot_goal_step_deg),
        goals(
            d.pivot_fallback_goal_offsets,
            d.pivot_fallback_goal_step_deg,
        ),
    );
    assert!(fine > coarse && coarse > 0, "{fine} goals against {coarse}");
    let deep = search(&|_| {});
    assert!(deep.deep && deep.fallback, "{deep:?}");
    assert_eq!(deep.goals, fine);
    let w = deep.stage_wall_s;
    assert!(
        w[0] > 0.0 && w[1] == 0.0 && w[2] == 0.0 && w[3] > 0.0,
        "{w:?}"
    );
    let each = search(&|c| c.pivot_second_grid = SecondGrid::Each);
    let w = each.stage_wall_s;
    assert!(each.deep && w.iter().all(|&t| t > 0.0), "{each:?}");
}

#[test]
fn a_pivot_plan_run_on_the_ideal_model_stays_in_h_and_clears_the_pinch() {
    // Where the default policy gives benchmark trial 93 up, the pivot planner (`control::pivot`)
    // plans slides of the hand axle and pivots about it. Executed here on the ideal model by its
    // own laws — slide: β = 0, α = k_p·(error of h along x̂); pivot: β = ±1, α holding h plus the
    // same servo — at 10 ms steps: every step stays in H, each move ends where the plan says, and
    // tracking from the end keeps LL' ≥ 2w until twice the look-ahead past the pinch.
    let (sc, controller, s, (s_end, end)) = stopped_trial(93);
    assert!(matches!(s.outcome, Outcome::Stuck(_)), "{:?}", s.outcome);
    let c = &sc.file.controller;
    let t_path = sc.path.duration();
    let s_ref = s_end + c.lookahead_s() / t_path;
    let (plan, report) = controller.pivot_search(end, s_end, s_ref, 1000);
    let plan = plan.unwrap_or_else(|| panic!("no plan: {report:?}"));
    assert!(report.found && report.moves == plan.len() && !plan.is_empty());
    let (kin, region) = (sc.kinematics(), sc.region());
    let pred = Predictor {
        kinematics: &kin,
        region: &region,
        path: &sc.path,
    };
    let model = mobipulator::control::PivotModel {
        kinematics: &kin,
        region: &region,
        path: &sc.path,
    };
    let a = region.geometry.a;
    let hand = |x: &Pose2| x.position() + a * nalgebra::Vector2::new(x.theta.cos(), x.theta.sin());
    let (mut x, mut s) = (end, s_end);
    let h = 0.01;
    let mut steps = 0usize;
    let mut advance = |x: &mut Pose2, s: &mut f64, beta: f64, target: nalgebra::Vector2<f64>| {
        // Midpoint rule, the law evaluated at both stages.
        let law = |x: &Pose2, s: f64| {
            let u = nalgebra::Vector2::new(x.theta.cos(), x.theta.sin());
            let err = (target - hand(x)).dot(&u);
            let hold = if beta != 0.0 {
                model.holding_alpha(s, x, beta)
            } else {
                0.0
            };
            pred.shape_rate(x, s, beta, hold + c.alpha_gain * err)
        };
        let k1 = law(x, *s);
        let mid = Pose2::new(
            x.x + 0.5 * h * k1[0],
            x.y + 0.5 * h * k1[1],
            x.theta + 0.5 * h * k1[2],
        );
        let k2 = law(&mid, *s + 0.5 * beta * h / t_path);
        *x = Pose2::new(x.x + h * k2[0], x.y + h * k2[1], x.theta + h * k2[2]);
        *s += beta * h / t_path;
        steps += 1;
        assert!(region.segment(x).is_some(), "left H at s = {s}: {x:?}");
    };
    for m in &plan {
        // The slide: to within 10 µm of its place along x̂.
        for _ in 0..10_000 {
            let u = nalgebra::Vector2::new(x.theta.cos(), x.theta.sin());
            if (m.hand - hand(&x)).dot(&u).abs() < 1e-5 {
                break;
            }
            advance(&mut x, &mut s, 0.0, m.hand);
        }
        assert!(
            (hand(&x) - m.hand).norm() < 1e-4,
            "slide ended off its place"
        );
        // The pivot, to the step that reaches its path parameter.
        let beta = (m.s_to - s).signum();
        let n = ((m.s_to - s).abs() * t_path / h).round() as usize;
        for _ in 0..n {
            advance(&mut x, &mut s, beta, m.hand);
        }
        s = m.s_to;
        // The model's RK4 of the pivot against this integration of the ideal shape rate: 0.1° and
        // 0.5 mm (the slides stop 10 µm short, the pivot's servo holds h against that).
        assert!(
            (x.theta - m.theta_end).abs() < 0.1f64.to_radians(),
            "θ_R {} against the plan's {}",
            x.theta.to_degrees(),
            m.theta_end.to_degrees()
        );
        assert!((hand(&x) - m.hand).norm() < 5e-4);
    }
    assert!(steps > 1000, "{steps} steps");
    let run = pred.rollout(
        x,
        s,
        1.0,
        &c.tracking_policy(),
        ((s_ref - s) * t_path).max(0.0) + 2.0 * c.lookahead_s(),
        c.lookahead_step_s,
    );
    assert!(run.stayed_in_h, "tracking from the plan's end leaves H");
    assert!(
        run.min_length >= 2.0 * c.escape_clearance_m(),
        "LL' closes to {} m",
        run.min_length
    );
}

#[test]
fn a_benchmark_path_completes_only_with_the_pivot_planner() {
    // Benchmark trial 1, from the start the default's search takes for it: with the pivot planner
    // (`pivot_planner`, the default) the plans it finds are executed and the path completes, every
    // step of the run in H; from the same start without the planner the default policy gives a
    // switching point up.
    let (_, with, _) = draw_trial(&benchmark(), 1, 1);
    let with = with.unwrap();
    assert!(with.file.controller.pivot_planner && with.file.start.auto);
    let without = from_the_same_start(&with, false);
    assert_eq!(without.start_shape, with.start_shape);
    let (s, _) = simulate(&without);
    assert!(matches!(s.outcome, Outcome::Stuck(_)), "{:?}", s.outcome);
    let mut controller = with.controller();
    let (s, rows) = simulate_with(&with, &mut controller);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(
        rows.iter()
            .any(|r| r.event.split(';').any(|e| e.starts_with("pivot_plan_"))),
        "no pivot plan ran"
    );
    assert!(controller.pivot_searches().iter().any(|r| r.found));
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
    // s goes back (β < 0) only in `bracket_back` (the trajectory's phase column,
    // docs/data-files.md), the plans' pivots back along the path included.
    let back = |r: &&TrajectoryRow| r.beta < 0.0;
    assert!(
        rows.iter().filter(back).count() > 0,
        "no step back along the path"
    );
    for r in rows.iter().filter(back) {
        assert_eq!(r.phase, "bracket_back", "β = {} at t = {} s", r.beta, r.t);
    }
}

/// Turn setup on the §6 hexagon about its centre (`scenarios/hexagon_centre.toml`, ideal model):
/// the first switching point is met on the first side, its pinch in the first turn; the setup
/// pivots to the turn's start and parks there, turning θ_R up by tens of degrees against the
/// turn's drift, every step of the ideal model in H; the escape ends in tracking from the turn's
/// start, which then crosses the turn and the whole second side without another switching point.
#[test]
fn turn_setup_takes_the_hexagon_about_its_centre_through_its_first_turn_and_second_side() {
    // The default budgets: this run's assertions end on the second side, and the scenario's own
    // budgets let the run go on for 2304 s (the next test).
    let sc = hexagon_centre_with_default_budgets();
    assert!(sc.file.controller.turn_setup);
    let mut controller = sc.controller();
    let (_, rows) = simulate_with(&sc, &mut controller);
    // The hexagon's sides and turns: 23⅓ s and 6⅔ s of its 180 s (a turn of 60° at 9 °/s, a side
    // of 28 cm at 1.2 cm/s): the first turn from 7/54 of the path, the second from 16/54.
    let (turn_1, turn_2) = (7.0 / 54.0, 16.0 / 54.0);
    let first = rows
        .iter()
        .position(|r| r.event.starts_with("switch_"))
        .expect("a switching point");
    assert!(rows[first].s < turn_1, "met at s = {}", rows[first].s);
    let escaped = first
        + rows[first..]
            .iter()
            .position(|r| r.event.starts_with("escaped_"))
            .expect("the first switching point is escaped");
    let setup = &controller.pivot_searches()[0];
    assert!(
        setup.found && setup.goals == 0,
        "the first plan is the setup's: {setup:?}"
    );
    for r in &rows[first..=escaped] {
        assert!(
            r.min_clearance >= 0.0,
            "t = {}: left H ({})",
            r.t,
            r.min_clearance
        );
    }
    // Back at the turn's start (to the 1e-6 of s a pivot ends on), θ_R turned up by at least 20°
    // (29.4° measured) against a drift of −110° to −160° over the turn.
    assert!(
        (rows[escaped].s - turn_1).abs() < 1e-6,
        "s = {}",
        rows[escaped].s
    );
    let turned = (rows[escaped].theta_r - rows[first].theta_r).to_degrees();
    assert!(turned > 20.0, "θ_R turned by {turned}°");
    let next = rows[escaped + 1..]
        .iter()
        .find(|r| r.event.starts_with("switch_"));
    if let Some(r) = next {
        assert!(r.s > turn_2, "next switching point at s = {}", r.s);
    }
}

/// `scenarios/hexagon_centre.toml` with the default pivot expansions, repetitions and run limit in
/// place of its own.
fn hexagon_centre_with_default_budgets() -> Scenario {
    let mut plain = scenario("hexagon_centre");
    let defaults = mobipulator::control::ControllerParams::default();
    assert!(plain.file.controller.pivot_expansions > defaults.pivot_expansions);
    plain.file.controller.pivot_expansions = defaults.pivot_expansions;
    plain.file.controller.max_repetitions = defaults.max_repetitions;
    plain.file.simulation.max_duration_s = 0.0;
    Scenario::rebuild(plain).unwrap()
}

/// The §6 hexagon about its centre completes on the ideal loop (K = 1/s) under the default policy
/// with the budgets its scenario file gives (20 000 pivot expansions, 200 repetitions' time per
/// switching point, a 3360 s run): 3097 s and 20 switching points measured (2304 s and 22 with
/// the deep search on both grids, measured before the goal tests' fixed step), every escape step
/// in H. With the default budgets it completes
/// from the same start too (2069 s, 19 switching points measured), where the deep search runs
/// on the second goal grid alone (`pivot_second_grid = "deep"`, the default); with the deep
/// search on both grids after the second grid's search at the first's expansions (`"each"`) the
/// same run gives up at the end of the third side (s = 0.450 measured; in the second turn before
/// the deep search).
#[test]
fn the_hexagon_about_its_centre_completes_with_its_scenarios_budgets_and_with_the_default_budgets_only_with_the_deep_search_on_the_second_grid(
) {
    let sc = scenario("hexagon_centre");
    assert_eq!(sc.file.controller.switching_policy, SwitchingPolicy::Search);
    let mut controller = sc.controller();
    let (summary, rows) = simulate_with(&sc, &mut controller);
    assert_eq!(summary.outcome, Outcome::Completed, "{:?}", rows.last());
    assert!(
        summary.switching_points >= 15, // 20 measured (17 before the goal tests' fixed step)
        "{} switching points",
        summary.switching_points
    );
    assert_escape_steps_in_h(&rows);
    let run_s = rows.last().unwrap().t;
    // Longer than the default limit before the deep search (3T + 2δt·50 = 840 s).
    assert!(run_s > 3.0 * sc.path.duration() + 300.0, "{run_s} s");

    let plain = hexagon_centre_with_default_budgets();
    assert_eq!(
        plain.file.controller.pivot_second_grid,
        mobipulator::control::SecondGrid::Deep
    );
    let mut controller = plain.controller();
    let (summary, rows) = simulate_with(&plain, &mut controller);
    assert_eq!(summary.outcome, Outcome::Completed, "{:?}", rows.last());
    assert_escape_steps_in_h(&rows);
    assert!(controller
        .pivot_searches()
        .iter()
        .any(|r| r.deep && r.fallback && r.found));

    let mut each = plain.clone();
    each.file.controller.pivot_second_grid = mobipulator::control::SecondGrid::Each;
    let each = Scenario::rebuild(each).unwrap();
    let (summary, rows) = simulate_with(&each, &mut each.controller());
    assert!(
        matches!(summary.outcome, Outcome::Stuck(_)),
        "{:?}",
        summary.outcome
    );
    // Past the second turn (16/54 to 18/54 of the path; sides of 23⅓ s, turns of 6⅔ s), before
    // the third turn's end (27/54).
    let s_end = rows.last().unwrap().s;
    assert!(
        (18.0 / 54.0..27.0 / 54.0).contains(&s_end),
        "stopped at s = {s_end}"
    );
}

/// `with` and `without` (a variant of it), each run from `with`'s start pose: the summary of the
/// run without, and the summary, rows and controller of the run with.
fn with_and_without(
    with: &Scenario,
    without: &Scenario,
) -> (RunSummary, RunSummary, Vec<TrajectoryRow>, Controller) {
    let on = with.file.controller.pivot_planner;
    let mut other = without.clone();
    other.start_shape = with.start_shape;
    let other = from_the_same_start(&other, without.file.controller.pivot_planner);
    let (s, _) = simulate_with(&other, &mut other.controller());
    let with = from_the_same_start(with, on);
    let mut controller = with.controller();
    let (summary, rows) = simulate_with(&with, &mut controller);
    (s, summary, rows, controller)
}

/// `sc` with `pivot_planner` set to `on`, started from `sc`'s own start pose (`start.auto` off:
/// no new search, which with the other setting could take another start).
fn from_the_same_start(sc: &Scenario, on: bool) -> Scenario {
    let mut other = sc.clone();
    other.file.controller.pivot_planner = on;
    other.file.start.auto = false;
    other.file.start.x_r = sc.start_shape.x;
    other.file.start.y_r = sc.start_shape.y;
    other.file.start.theta_r_deg = sc.start_shape.theta.to_degrees();
    let mut other = Scenario::rebuild(other).unwrap();
    // Exactly the searched pose (degrees and back may round).
    other.start_shape = sc.start_shape;
    other
}

#[test]
fn a_pivot_plan_is_not_started_when_the_rest_would_outlast_max_duration() {
    // Benchmark trial 1 under the default policy: the first plan starts at t_plan, at s_plan.
    // With `simulation.max_duration_s` a second past t_plan + (1 − s_plan)·T, every decision
    // before t_plan still fits (it and the rest of the path at β = 1 end in time), so the run is
    // the same up to t_plan and the planner finds a plan there again; but the plan's motion and
    // then tracking the rest of the path could not end in time, so it is not started, and the
    // escape is given up for time (`repetition_budget`) before the limit.
    let (_, with, _) = draw_trial(&benchmark(), 1, 1);
    let with = with.unwrap();
    let (_, rows) = simulate_with(&with, &mut with.controller());
    let plan_event = |r: &TrajectoryRow| r.event.split(';').any(|e| e.starts_with("pivot_plan_"));
    let at_plan = rows.iter().find(|r| plan_event(r)).expect("a plan starts");
    let limit = at_plan.t + (1.0 - at_plan.s) * with.path.duration() + 1.0;
    let mut short = with.clone();
    short.file.simulation.max_duration_s = limit;
    // With its searches bounded by the time left the planner would find no plan there at all;
    // unbounded it returns the plan, which must not start.
    short.file.controller.pivot_time_bound = false;
    let mut short = Scenario::rebuild(short).unwrap();
    short.start_shape = with.start_shape;
    assert!(
        limit < with.max_duration(),
        "the default limit would let the plan start"
    );
    let mut controller = short.controller();
    let (s, rows) = simulate_with(&short, &mut controller);
    assert!(
        controller.pivot_searches().iter().any(|r| r.found),
        "the planner finds a plan"
    );
    assert!(!rows.iter().any(plan_event), "a plan started");
    assert_eq!(s.outcome, Outcome::Stuck(Failure::RepetitionBudget));
    assert!(s.duration < limit);
}

#[test]
fn a_run_whose_time_limit_falls_in_its_escapes_ends_repetition_budget_before_the_limit() {
    // The committed R on the ideal model completes; with `simulation.max_duration_s` cut to
    // anywhere between its first switching point and a second before its end, the run is the same
    // up to a decision of an escape whose least time and then the rest of the path at β = 1 would
    // not end within the limit, and is given up there as the budget spent (`repetition_budget`),
    // before the limit: never `timed_out`. With the limit past its end it completes as before.
    let sc = scenario("switch_r");
    let (full, rows) = simulate(&sc);
    assert_eq!(full.outcome, Outcome::Completed);
    let t_switch = rows
        .iter()
        .find(|r| r.event.split(';').any(|e| e.starts_with("switch_")))
        .expect("a switching point")
        .t;
    let with_limit = |limit: f64| {
        let mut short = sc.clone();
        short.file.simulation.max_duration_s = limit;
        let mut short = Scenario::rebuild(short).unwrap();
        short.start_shape = sc.start_shape;
        assert_eq!(short.max_duration(), limit);
        simulate(&short).0
    };
    let last = full.duration - 1.0;
    assert!(last > t_switch + 1.0, "{t_switch} s, {} s", full.duration);
    for k in 0..8 {
        let limit = t_switch + 0.05 + (last - t_switch - 0.05) * k as f64 / 7.0;
        let s = with_limit(limit);
        assert_eq!(
            s.outcome,
            Outcome::Stuck(Failure::RepetitionBudget),
            "limit {limit:.2} s"
        );
        assert!(s.duration < limit, "{} s ≥ {limit:.2} s", s.duration);
    }
    let s = with_limit(full.duration + 0.5);
    assert_eq!(s.outcome, Outcome::Completed);
    assert_eq!(s.duration, full.duration);
}

#[test]
fn benchmark_trial_89_ends_repetition_budget_before_its_time_limit() {
    // Under the default policy benchmark trial 89 escapes one switching point after another until
    // a P pinch at s = 0.976, 650 s into its 663 s (3T + 2δt·max_repetitions): the repetition
    // there (two halves of δt, each after a shift) and then the rest of the path would end after
    // the limit, so it is given up there, not run into `timed_out`. That is with
    // `escape_plans_first` off (its start searched so too); with it, the default, trial 89
    // completes.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 89);
    let mut sc = sc.unwrap();
    sc.file.controller.escape_plans_first = false;
    // As measured: a pivot plan's slides on the tracking servo. With their own servo (the
    // default) its plans are shorter and it completes.
    sc.file.controller.pivot_slide_rate_per_s = 0.0;
    let sc = without_the_deep_search(sc);
    let (s, _) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Stuck(Failure::RepetitionBudget));
    assert!(s.duration < sc.max_duration(), "{} s", s.duration);
}

/// `sc` with `escape_plans_first` set to `on`, started from `sc`'s own start pose.
fn plans_first_from_the_same_start(sc: &Scenario, on: bool) -> Scenario {
    let mut with = sc.clone();
    with.file.controller.escape_plans_first = on;
    from_the_same_start(&with, sc.file.controller.pivot_planner)
}

#[test]
fn a_benchmark_path_completes_only_when_the_planners_run_first_at_a_pinch_with_no_direction() {
    // Benchmark trial 31, from the start the search takes for it with `escape_plans_first` on
    // (the default): with it, a pinch whose brackets do not span what opens LL' goes to the sequence search and
    // the pivot planner at once, and the path completes, every escape step in H; from the same
    // start without it the repetitions there come first and the switching point is given up.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 31);
    let mut sc = sc.unwrap();
    assert!(sc.file.controller.escape_plans_first);
    // As measured: a pivot plan's slides on the tracking servo (its start searched so too). With
    // their own servo (the default) trial 31 completes without the planners first as well.
    sc.file.controller.pivot_slide_rate_per_s = 0.0;
    let sc = without_the_deep_search(sc);
    let with = plans_first_from_the_same_start(&sc, true);
    let without = plans_first_from_the_same_start(&sc, false);
    let (s, _) = simulate(&without);
    assert!(matches!(s.outcome, Outcome::Stuck(_)), "{:?}", s.outcome);
    let (s, rows) = simulate(&with);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(
        rows.windows(2)
            .filter(|w| !matches!(w[0].phase.as_str(), "tracking" | "done" | "stuck"))
            .all(|w| w[1].min_clearance >= 0.0),
        "a step of an escape left H"
    );
}

/// `sc` with `pivot_slide_rate_per_s` set to `rate`, started from `sc`'s own start pose.
fn slides_from_the_same_start(sc: &Scenario, rate: f64) -> Scenario {
    let mut with = sc.clone();
    with.file.controller.pivot_slide_rate_per_s = rate;
    from_the_same_start(&with, sc.file.controller.pivot_planner)
}

#[test]
fn a_benchmark_path_completes_only_when_a_pivot_plans_slides_run_on_their_own_servo() {
    // Benchmark trial 70, from the start the search takes for it by default: a pivot plan's
    // slides on their own servo (10 /s, at most 5 cm/s; the default) take a fraction of the
    // tracking servo's time, so the plans it needs fit the escape's budget and the run's time,
    // and the path completes, every escape step in H; from the same start with the slides on the
    // tracking servo (`pivot_slide_rate_per_s = 0`) it is given up.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 70);
    let sc = without_the_deep_search(sc.unwrap());
    assert_eq!(sc.file.controller.pivot_slide_rate_per_s, 10.0);
    let (s, _) = simulate(&slides_from_the_same_start(&sc, 0.0));
    assert!(matches!(s.outcome, Outcome::Stuck(_)), "{:?}", s.outcome);
    let with = slides_from_the_same_start(&sc, 10.0);
    let mut controller = with.controller();
    let (s, rows) = simulate_with(&with, &mut controller);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(
        controller.pivot_searches().iter().any(|r| r.found),
        "no pivot plan was found"
    );
    assert!(
        rows.windows(2)
            .filter(|w| !matches!(w[0].phase.as_str(), "tracking" | "done" | "stuck"))
            .all(|w| w[1].min_clearance >= 0.0),
        "a step of an escape left H"
    );
}

/// `sc` with `escape_plans_after` set to `fraction`, started from `sc`'s own start pose.
fn plans_after_from_the_same_start(sc: &Scenario, fraction: f64) -> Scenario {
    let mut with = sc.clone();
    with.file.controller.escape_plans_after = fraction;
    from_the_same_start(&with, sc.file.controller.pivot_planner)
}

#[test]
fn a_benchmark_path_completes_only_when_slow_repetitions_call_the_planners_at_half_the_budget() {
    // Benchmark trial 56, from the start the search takes for it by default: its last pinch (in
    // the path's last turn) is escaped by repetitions that keep improving their score, so
    // `no_progress_repetitions` never calls the planners; with `escape_plans_after = 0.5` (the
    // default) they run once the repetitions have spent half the escape's budget, and the path
    // completes, every escape step in H. From the same start with 0 (the planners only at no
    // progress) the repetitions spend the whole budget and the run ends `repetition_budget`.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 56);
    let sc = without_the_deep_search(sc.unwrap());
    assert_eq!(sc.file.controller.escape_plans_after, 0.5);
    let without = plans_after_from_the_same_start(&sc, 0.0);
    let mut plain = without.controller();
    let (s, _) = simulate_with(&without, &mut plain);
    assert_eq!(
        s.outcome,
        Outcome::Stuck(Failure::RepetitionBudget),
        "{:?}",
        s.events.last()
    );
    let with = plans_after_from_the_same_start(&sc, 0.5);
    let mut controller = with.controller();
    let (s, rows) = simulate_with(&with, &mut controller);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(
        controller.sequence_searches().len() > plain.sequence_searches().len(),
        "no search ran at half the budget"
    );
    assert!(
        rows.windows(2)
            .filter(|w| !matches!(w[0].phase.as_str(), "tracking" | "done" | "stuck"))
            .all(|w| w[1].min_clearance >= 0.0),
        "a step of an escape left H"
    );
}

#[test]
fn a_given_up_escape_reports_where_it_stopped_and_what_was_left_of_its_budgets() {
    // The committed Q under the paper's policy ends `no_progress` after identical repetitions:
    // the controller's give-up report says where (the pinch ahead of where it stopped), how many
    // repetitions, how much of the escape's budget and of the run's limit they used, and that no
    // planner ran (the paper policy has none). A run that completes reports no give-up.
    let sc = with_policy(scenario("switch_q"), SwitchingPolicy::Paper);
    let mut controller = sc.controller();
    let (s, rows) = simulate_with(&sc, &mut controller);
    assert_eq!(s.outcome, Outcome::Stuck(Failure::NoProgress));
    let g = *controller.give_up().expect("a give-up report");
    let c = sc.file.controller;
    assert_eq!(g.repetitions, s.repetitions);
    let last = rows.last().unwrap();
    assert!((g.s - last.s).abs() < 1e-9, "{} against {}", g.s, last.s);
    assert!(
        g.pinch_s >= g.s - 1e-9,
        "pinch {} behind {}",
        g.pinch_s,
        g.s
    );
    assert_eq!(
        g.escape_budget_s,
        2.0 * c.bracket_dt_s * c.max_repetitions as f64
    );
    assert!(g.escape_elapsed_s > 0.0 && g.escape_elapsed_s < g.escape_budget_s);
    // The escape's time is part of the run's.
    assert!(g.escape_elapsed_s <= g.run_time_s + 1e-9);
    assert!(g.run_time_s <= g.run_limit_s && (g.run_limit_s - sc.max_duration()).abs() < 1e-9);
    assert!((g.run_time_s - s.duration).abs() <= c.control_period_s + 1e-9);
    assert_eq!(g.planner, PlannerOutcome::NotTried);
    let sc = scenario("switch_q");
    let mut controller = sc.controller();
    let (s, _) = simulate_with(&sc, &mut controller);
    assert_eq!(s.outcome, Outcome::Completed);
    assert!(controller.give_up().is_none());
}

/// `sc` with the pivot planner's goal grid set to `offsets` per edge and `step_deg`, started from
/// `sc`'s own start pose.
fn goals_from_the_same_start(sc: &Scenario, offsets: u32, step_deg: f64) -> Scenario {
    let mut with = sc.clone();
    with.file.controller.pivot_goal_offsets = offsets;
    with.file.controller.pivot_goal_step_deg = step_deg;
    from_the_same_start(&with, sc.file.controller.pivot_planner)
}

#[test]
#[ignore = "since the pivot's H check between step ends, benchmark trial 27 completes from this start on the default grid too (measured: the assertion that it does not fails), so this trial no longer shows the finer grid's effect; before that check, a plan's pivot back with the finer grid left H by 0.73 mm (t = 151 s, s = 0.3865); the grid is off by default"]
fn a_benchmark_path_completes_only_with_the_pivot_planners_finer_goal_grid() {
    // Benchmark trial 27 with the pivot planner's goal grid four times as fine as the default
    // (21 offsets per edge, headings every 3.75°, against the start search's 11 and 7.5°), from
    // the start the search takes with it (`escape_bench` `GOALS=21:3.75`): the planner's five
    // plans are found within a hundred expansions each and the path completes, every escape step
    // in H. From the same start on the default grid the run does not complete. (The finer grid
    // is not the default: on the whole benchmark it also completes trial 12 but loses trial 52.)
    // Measured before the pivot's H check between step ends: the run completed, the default
    // grid's did not, but one step of a plan's pivot back (phase `bracket_back`, t = 151.0 s,
    // s = 0.3865, event `left_region`) ended 0.73 mm outside H. With that check the default
    // grid's run completes too, so the first assertion below fails (the ignore reason).
    let (_, sc, _) = draw_trial(&benchmark(), 1, 27);
    let mut sc = sc.unwrap();
    assert_eq!(
        (
            sc.file.controller.pivot_goal_offsets,
            sc.file.controller.pivot_goal_step_deg
        ),
        (11, 7.5)
    );
    sc.file.controller.pivot_goal_offsets = 21;
    sc.file.controller.pivot_goal_step_deg = 3.75;
    let sc = Scenario::rebuild(sc).unwrap();
    let coarse = goals_from_the_same_start(&sc, 11, 7.5);
    let mut plain = coarse.controller();
    let (s, _) = simulate_with(&coarse, &mut plain);
    assert!(
        !matches!(s.outcome, Outcome::Completed),
        "completes on the default grid"
    );
    let searches = |c: &Controller| {
        c.pivot_searches()
            .iter()
            .map(|r| (r.found, r.expanded))
            .collect::<Vec<_>>()
    };
    let coarse_searches = searches(&plain);
    let fine = goals_from_the_same_start(&sc, 21, 3.75);
    let mut controller = fine.controller();
    let (s, rows) = simulate_with(&fine, &mut controller);
    assert_eq!(
        s.outcome,
        Outcome::Completed,
        "{:?}; searches (found, expanded): default grid {coarse_searches:?}, fine {:?}",
        s.events.last(),
        searches(&controller)
    );
    assert!(controller.pivot_searches().iter().any(|r| r.found));
    assert_escape_steps_in_h(&rows);
}

#[test]
#[ignore = "since the pivot's H check between step ends, benchmark trial 27 completes without the second goal grid too (measured: the assertion that it does not fails), so this trial no longer shows the second grid's effect; another trial that needs the grid is not yet found"]
fn a_benchmark_path_completes_only_with_the_pivot_planners_fallback_goal_grid() {
    // Benchmark trial 27 with the pivot planner's second goal grid (21 offsets per edge, headings
    // every 3.75°, searched only where the default grid's search finds no plan), from the start
    // the start search takes with it (`escape_bench` `FALLBACK=21:3.75`): the path completes,
    // every escape step in H, with a plan only the second grid found. From the same start without
    // the second grid the run does not complete.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 27);
    let mut sc = sc.unwrap();
    sc.file.controller.pivot_fallback_goal_offsets = 21;
    sc.file.controller.pivot_fallback_goal_step_deg = 3.75;
    let sc = Scenario::rebuild(sc).unwrap();
    let mut without = sc.clone();
    without.file.controller.pivot_fallback_goal_offsets = 0;
    let (s, with, rows, controller) = with_and_without(&sc, &without);
    assert!(
        !matches!(s.outcome, Outcome::Completed),
        "completes without the second grid"
    );
    assert_eq!(with.outcome, Outcome::Completed, "{:?}", with.events.last());
    // A search the first grid ended empty found a plan on the second.
    assert!(
        controller
            .pivot_searches()
            .iter()
            .any(|r| r.found && r.fallback),
        "no plan from the second grid"
    );
    assert_escape_steps_in_h(&rows);
}

#[test]
#[ignore = "trial 4 completed with the time bound only through a plan whose pivot left H by 0.13 mm between the pivot check's samples; with H also checked between a pivot step's ends (README) that plan is refused and the run ends no_progress at 56.7 s (measured), so the completion no longer holds"]
fn a_benchmark_path_completes_only_with_the_pivot_searches_bounded_by_the_time_left() {
    // Benchmark trial 4 under the default policy, whose pivot planner searches keep only the
    // nodes whose motion so far fits in what the escape has left (`pivot_time_bound`): the path
    // completes, every escape step in H, with a plan from a search that left nodes out for time.
    // From the same start with the searches unbounded (they return the first plan they find,
    // too long to run) the run does not complete.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 4);
    let sc = sc.unwrap();
    assert!(sc.file.controller.pivot_time_bound, "on by default");
    let mut without = sc.clone();
    without.file.controller.pivot_time_bound = false;
    let (s, with, rows, controller) = with_and_without(&sc, &without);
    assert!(
        !matches!(s.outcome, Outcome::Completed),
        "completes with the searches unbounded"
    );
    assert_eq!(with.outcome, Outcome::Completed, "{:?}", with.events.last());
    assert!(
        controller
            .pivot_searches()
            .iter()
            .any(|r| r.found && r.over_time > 0),
        "no plan from a search bounded by the time left"
    );
    assert_escape_steps_in_h(&rows);
}

#[test]
fn a_switching_point_s_row_names_the_plan_its_escape_starts_with() {
    // Benchmark trial 3 on the ideal model: its escapes start with a sequence or a pivot plan at
    // the step that sees the switching point. That step's row books both, `switch_…;pivot_plan_n`,
    // and as many plans start as the pivot planner's searches found plans that were run.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 3);
    let sc = sc.unwrap();
    let both = |r: &&TrajectoryRow| {
        let mut labels = r.event.split(';');
        labels.next().is_some_and(|e| e.starts_with("switch_"))
            && labels.any(|e| e.starts_with("pivot_plan_") || e.starts_with("sequence_"))
    };
    let mut controller = sc.controller();
    let (s, rows) = simulate_with(&sc, &mut controller);
    assert_eq!(s.outcome, Outcome::Completed);
    let at_switch = rows.iter().filter(both).count();
    assert!(at_switch >= 2, "{:?}", events_of(&rows));
    // Each plan the rows name is one the planner found (a plan found is run unless it does not
    // fit in time; this run completes, so every escape it began ran).
    let plans_in_rows = rows
        .iter()
        .flat_map(|r| r.event.split(';'))
        .filter(|e| e.starts_with("pivot_plan_"))
        .count();
    let found = controller
        .pivot_searches()
        .iter()
        .filter(|r| r.found)
        .count();
    assert!(
        plans_in_rows >= 1 && plans_in_rows <= found,
        "{plans_in_rows} of {found}"
    );
}

fn events_of(rows: &[TrajectoryRow]) -> Vec<&str> {
    rows.iter()
        .filter(|r| !r.event.is_empty())
        .map(|r| r.event.as_str())
        .collect()
}

#[test]
fn a_benchmark_path_completes_only_from_a_start_past_the_eighth_distinct_candidate() {
    // Benchmark trial 58 (batch seed 1): tracking alone meets a switching point from every
    // candidate start, and the full controller completes from none of the best eight distinct
    // ones; `start.auto` (24 controller runs by default) finds one further down the ranking.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 58);
    let sc = without_the_deep_search(sc.unwrap());
    assert_eq!(sc.file.start.auto_controller_runs, 24);
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(s.switching_points >= 1);
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
    let mut eight = sc.clone();
    eight.file.start.auto_controller_runs = 8;
    let eight = Scenario::rebuild(eight).unwrap_or_else(|e| panic!("{e}"));
    assert_ne!(eight.start_shape, sc.start_shape);
    let (s, _) = simulate(&eight);
    assert!(
        matches!(s.outcome, Outcome::Stuck(_)),
        "with eight controller runs: {:?}",
        s.outcome
    );
}

#[test]
fn a_benchmark_path_completes_only_with_the_deep_search() {
    // Benchmark trial 11 (batch seed 1), from the start tracking ranks best (the start the
    // default run takes when the full controller completes from none of the distinct starts
    // without the deep search): the pivot searches on both goal grids find no plan at one of
    // its pinches, and the deep search (ten times the expansions, cells twice as large) does.
    let (_, sc, _) = draw_trial(&benchmark(), 1, 11);
    let mut sc = sc.unwrap();
    assert_eq!(sc.file.controller.pivot_deep_expansions, 10_000);
    sc.file.start.auto_controller_runs = 0;
    let sc = Scenario::rebuild(sc).unwrap_or_else(|e| panic!("{e}"));
    let sc = from_the_same_start(&sc, true);
    let mut controller = sc.controller();
    let (s, rows) = simulate_with(&sc, &mut controller);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
    let deep: Vec<_> = controller
        .pivot_searches()
        .iter()
        .filter(|r| r.deep)
        .collect();
    assert!(
        deep.iter().any(|r| r.found),
        "no deep search found a plan: {} deep searches",
        deep.len()
    );
    // And a plan it found ran: its event (`pivot_plan_<moves>`) is in the trajectory.
    let ran = |moves: usize| {
        let label = format!("pivot_plan_{moves}");
        rows.iter().any(|r| r.event.split(';').any(|e| e == label))
    };
    assert!(
        deep.iter().filter(|r| r.found).any(|r| ran(r.moves)),
        "no deep plan ran"
    );
    // A deep search that finds nothing has spent its own budget, ten times the grids'.
    assert!(deep
        .iter()
        .filter(|r| !r.found && !r.repeated)
        .all(|r| r.expanded >= 10_000));
    let mut without = sc.clone();
    without.file.controller.pivot_deep_expansions = 0;
    let without = from_the_same_start(&without, true);
    let mut controller = without.controller();
    let (s, _) = simulate_with(&without, &mut controller);
    assert!(
        matches!(s.outcome, Outcome::Stuck(_)),
        "without the deep search: {:?}",
        s.outcome
    );
    assert!(controller.pivot_searches().iter().all(|r| !r.deep));
}

#[test]
fn the_hexagon_about_its_centre_completes_with_the_defaults_from_the_start_it_finds() {
    // The §6 hexagon with `reference_point = "centre"`, every other key at its default and the
    // start searched (`start.auto`): it escapes every switching point it meets (20 measured),
    // every escape step in H, some of them by plans of the deep search (4 of 8 searches
    // measured). Before the deep search it completed from none
    // of the 24 distinct starts the search runs the controller from.
    let sc = Scenario::from_toml(
        "[path]\nkind = \"hexagon\"\nreference_point = \"centre\"\n\n[start]\nauto = true\n\n\
         [simulation]\nplant = \"kinematic\"\nloop = \"open\"\n",
        "hexagon_centre_defaults.toml",
        "hexagon_centre_defaults",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        sc.file.controller,
        Scenario::builtin_default().file.controller
    );
    let mut controller = sc.controller();
    let (s, rows) = simulate_with(&sc, &mut controller);
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.events.last());
    assert!(
        s.switching_points >= 15,
        "{} switching points",
        s.switching_points
    );
    assert_escape_steps_in_h(&rows);
    assert!(controller
        .pivot_searches()
        .iter()
        .any(|r| r.deep && r.found));
}
