//! The controller against the ideal kinematic plant, end to end, on the committed scenarios.

use std::path::Path;

use mobipulator::control::{Event, SwitchingPolicy};
use mobipulator::model::{wrap_angle, SwitchKind};
use mobipulator::scenario::Scenario;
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

/// §5.3's escape criterion: a switching point is left only when the look-ahead keeps LL′ at least
/// 2w long, so on the controller's own model the run that follows an escape keeps LL′ ≥ 2w for the
/// look-ahead's horizon unless a new switching point is declared in it — under both switching
/// policies, at the committed P, Q and R.
#[test]
fn after_an_escape_the_ideal_run_keeps_ll_at_least_2w_for_the_look_ahead() {
    for policy in [SwitchingPolicy::Search, SwitchingPolicy::Paper] {
        for name in ["switch_p", "switch_q", "switch_r"] {
            let mut sc = scenario(name);
            sc.file.controller.switching_policy = policy;
            let sc = Scenario::rebuild(sc).unwrap();
            let (_, rows) = simulate(&sc);
            let p = &sc.file.controller;
            let (two_w, horizon) = (2.0 * p.escape_clearance_m(), p.lookahead_s());
            let escapes: Vec<usize> = (0..rows.len())
                .filter(|&i| rows[i].event.contains("escaped_"))
                .collect();
            if policy == SwitchingPolicy::Search {
                assert!(!escapes.is_empty(), "{name}: no escape under {policy:?}");
            }
            for &i in &escapes {
                let t0 = rows[i].t;
                let mut shortest = f64::INFINITY;
                for r in rows[i..].iter().take_while(|r| r.t <= t0 + horizon) {
                    if r.t > t0 && r.event.contains("switch_") {
                        break;
                    }
                    shortest = shortest.min(r.segment_length);
                }
                eprintln!(
                    "{name} {policy:?}: escaped at {t0:.1} s ({}); LL' at least {:.1} mm over the next {horizon} s",
                    rows[i].event,
                    1e3 * shortest
                );
                assert!(
                    shortest >= two_w,
                    "{name} {policy:?}: escaped at {t0} s, then LL' = {shortest} m < 2w = {two_w} m"
                );
            }
        }
    }
}
