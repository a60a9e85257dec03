//! The controller against the ideal kinematic plant, end to end, on the committed scenarios.

use std::path::Path;

use mobipulator::cli::search_start;
use mobipulator::control::Event;
use mobipulator::model::{wrap_angle, SwitchKind};
use mobipulator::scenario::{NamedPoint, Scenario};
use mobipulator::sim::TrajectoryRow;
use mobipulator::sim::{run, Outcome, RunSummary};

fn scenario(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn simulate(sc: &Scenario) -> (RunSummary, Vec<TrajectoryRow>) {
    let mut rows = Vec::new();
    let summary = run(
        &mut sc.controller(),
        &mut sc.kinematic_plant(),
        &sc.region(),
        sc.max_duration(),
        |r| rows.push(r),
    );
    (summary, rows)
}

/// Checked on the rows, independently of the controller's own bookkeeping: the sheet moved backwards
/// along its path only while a bracket's back half was running.
fn s_went_back_only_in_brackets(rows: &[TrajectoryRow]) -> bool {
    rows.windows(2)
        .all(|w| w[1].s >= w[0].s || w[0].phase == "bracket_back")
}

fn switching_kinds(s: &RunSummary) -> Vec<SwitchKind> {
    s.events
        .iter()
        .filter_map(|(_, e)| {
            if let Event::SwitchingPoint { kind, .. } = e {
                Some(*kind)
            } else {
                None
            }
        })
        .collect()
}

fn escapes(s: &RunSummary) -> Vec<(SwitchKind, u32)> {
    s.events
        .iter()
        .filter_map(|(_, e)| {
            if let Event::Escaped { kind, repetitions } = e {
                Some((*kind, *repetitions))
            } else {
                None
            }
        })
        .collect()
}

fn end_error(sc: &Scenario, s: &RunSummary) -> (f64, f64) {
    let goal = sc.path.paper_pose(1.0);
    let end = s.final_state.paper;
    (
        (end.position() - goal.position()).norm(),
        wrap_angle(end.theta - goal.theta).abs(),
    )
}

#[test]
fn default_hexagon_ends_on_the_goal_inside_h_with_no_switching_point() {
    let sc = scenario("hexagon");
    let builtin = Scenario::builtin_default();
    let unnamed = mobipulator::scenario::ScenarioFile {
        name: None,
        ..sc.file.clone()
    };
    assert_eq!(
        unnamed, builtin.file,
        "scenarios/hexagon.toml is the built-in default"
    );
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Completed);
    let (pos, ang) = end_error(&sc, &s);
    assert!(pos < 1e-6 && ang < 1e-6, "end error {pos} m, {ang} rad");
    assert!(
        rows.iter()
            .all(|r| r.min_clearance >= 0.0 && r.mode == "dual_diff"),
        "a step left H"
    );
    assert_eq!(s.switching_points, 0);
    // §6: "the robot took about 3 minutes".
    assert!((150.0..=210.0).contains(&s.duration), "{} s", s.duration);
}

#[test]
fn the_default_start_is_switching_free_from_the_edge_midpoint_but_not_from_the_centre() {
    let base = Scenario::builtin_default();
    let args = search_start::Args {
        scenario: None,
        y_range: 0.06,
        y_step: 0.02,
        theta_range_deg: 30.0,
        theta_step_deg: 10.0,
        top: 1,
    };
    let threshold = base.file.controller.switch_length_m;
    let edge = search_start::search(&base, NamedPoint::EdgeMinusX, &args);
    let centre = search_start::search(&base, NamedPoint::Centre, &args);
    assert!(!edge.is_empty() && !centre.is_empty());
    assert!(
        edge.iter().any(|c| c.min_length >= threshold),
        "no switching-free start about the edge midpoint"
    );
    assert!(
        centre.iter().all(|c| c.min_length < threshold),
        "a switching-free start about the centre"
    );
}

#[test]
fn hexagon_from_a_poor_start_meets_switching_points_and_escapes_them_all() {
    let sc = scenario("hexagon_switching");
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Completed);
    let kinds = switching_kinds(&s);
    assert!(!kinds.is_empty(), "expected switching points");
    assert_eq!(
        escapes(&s).len(),
        kinds.len(),
        "every switching point escaped"
    );
    assert!(rows.iter().all(|r| r.min_clearance >= 0.0), "a step left H");
    assert!(s_went_back_only_in_brackets(&rows));
    assert!(
        rows.iter().any(|r| r.s > 0.0 && r.beta < 0.0),
        "no backwards motion at all"
    );
    let (pos, ang) = end_error(&sc, &s);
    assert!(pos < 1e-6 && ang < 1e-6, "end error {pos} m, {ang} rad");
}

fn check_switching_scenario(name: &str, kind: SwitchKind) {
    let sc = scenario(name);
    let (s, rows) = simulate(&sc);
    assert_eq!(s.outcome, Outcome::Completed, "{name}");
    assert!(
        switching_kinds(&s).contains(&kind),
        "{name}: {:?}",
        switching_kinds(&s)
    );
    let esc = escapes(&s);
    assert_eq!(
        esc.len(),
        switching_kinds(&s).len(),
        "{name}: every switching point escaped"
    );
    assert!(esc
        .iter()
        .any(|(k, n)| *k == kind && *n >= 1 && *n <= sc.file.controller.max_repetitions));
    assert!(
        rows.iter().all(|r| r.min_clearance >= 0.0),
        "{name}: a step left H"
    );
    assert!(s_went_back_only_in_brackets(&rows), "{name}");
    // The bracket really moved the sheet backwards.
    assert!(rows
        .iter()
        .any(|r| r.beta < 0.0 && r.phase == "bracket_back"));
    let (pos, _) = end_error(&sc, &s);
    assert!(pos < 1e-6, "{name}: end error {pos} m");
}

#[test]
fn switching_point_p_is_detected_and_escaped() {
    check_switching_scenario("switch_p", SwitchKind::P);
}

#[test]
fn switching_point_q_is_detected_and_escaped() {
    check_switching_scenario("switch_q", SwitchKind::Q);
}

#[test]
fn switching_point_r_is_detected_and_escaped() {
    check_switching_scenario("switch_r", SwitchKind::R);
}

#[test]
fn without_brackets_the_switching_scenarios_leave_h() {
    // The same scenarios with the switching threshold at zero and no look-ahead room: tracking alone
    // drives a wheel over an edge, so the escapes above are the bracket's doing.
    for name in ["hexagon_switching", "switch_p", "switch_q", "switch_r"] {
        let sc = scenario(name);
        let k = sc.kinematics();
        let r = sc.region();
        let c = sc.file.controller;
        let pol = c.tracking_policy();
        let p = mobipulator::control::Predictor {
            kinematics: &k,
            region: &r,
            path: &sc.path,
        };
        let out = p.rollout(
            sc.start_shape,
            0.0,
            1.0,
            &pol,
            1.05 * sc.path.duration(),
            c.lookahead_step_s,
        );
        assert!(
            !out.stayed_in_h || out.min_length < c.switch_length_m,
            "{name}: tracking alone never pinched (shortest LL' {} m)",
            out.min_length
        );
    }
}
