//! Tracking's look-ahead with coarse steps where LL′ cannot close (`controller.lookahead_max_step_s`,
//! the default; `Predictor::rollout_watched`) against the same look-ahead at its fine step
//! throughout, on the committed scenarios and on a start-search run where H is left through an end
//! of a long LL′: every trajectory row must be the same.

use std::path::Path;

use mobipulator::scenario::Scenario;
use mobipulator::sim::{run_trial, LoopKind, PlantKind, TrajectoryRow};

fn scenario(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The coarse step the tests compare (s): the longest the key allows before the servo's 1 s.
const COARSE_S: f64 = 0.5;

/// The run's rows, with the look-ahead's longest step coarse or the fine step.
fn rows(sc: &Scenario, plant: PlantKind, loop_kind: LoopKind, fine: bool) -> Vec<TrajectoryRow> {
    let mut setup = sc.trial(plant, loop_kind);
    setup.controller.lookahead_max_step_s = if fine {
        setup.controller.lookahead_step_s
    } else {
        COARSE_S
    };
    let mut out = Vec::new();
    run_trial(&setup, |r| out.push(r)).expect("a valid trial");
    out
}

#[test]
fn the_coarse_look_ahead_is_the_default() {
    // The runs below compare the default with the fine step throughout.
    let sc = scenario("hexagon");
    let c = sc.file.controller;
    assert_eq!(c.lookahead_max_step_s, COARSE_S, "{c:?}");
    assert!(COARSE_S >= 5.0 * c.lookahead_step_s, "{c:?}");
}

/// First row where two runs differ.
fn first_difference(a: &[TrajectoryRow], b: &[TrajectoryRow]) -> Option<usize> {
    (0..a.len().max(b.len())).find(|&i| a.get(i) != b.get(i))
}

#[test]
fn the_coarse_look_ahead_declares_the_switching_point_where_the_fine_one_leaves_h_through_a_long_ll(
) {
    // `tests/data/lookahead_exit.toml`: trial 6's start-search run, where at t = 201.98 s the
    // 50 ms look-ahead leaves H through an end of an LL′ 13.8 mm long and a coarse one stays in H
    // by 1.9 µm. Without the clearance margin of `Rollout::coarse_stands` the coarse run went on
    // tracking there (and completed, where the fine run ends `no_progress`).
    // The run `start.auto` makes (`scenario::escaping_start`): the controller on the ideal plant.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/lookahead_exit.toml");
    let mut sc = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let fine_step = sc.file.controller.lookahead_step_s;
    let mut run = |max_step: f64| {
        sc.file.controller.lookahead_max_step_s = max_step;
        let mut out = Vec::new();
        mobipulator::sim::run(
            &mut sc.controller(),
            &mut sc.kinematic_plant(),
            &sc.region(),
            sc.max_duration(),
            |r| out.push(r),
        );
        out
    };
    let coarse = run(COARSE_S);
    let fine = run(fine_step);
    let declared = fine
        .iter()
        .position(|r| (r.t - 201.98).abs() < 0.01 && r.event.starts_with("switch_R"))
        .expect("the fine run declares R at t = 201.98 s");
    if let Some(i) = first_difference(&coarse, &fine) {
        panic!(
            "row {i} differs (R declared at row {declared}):\n{:?}\n{:?}",
            coarse.get(i),
            fine.get(i)
        );
    }
}

#[test]
fn the_coarse_look_ahead_moves_no_committed_run() {
    // The perfect-robot hexagon in both loops, the switching points P, Q and R (the look-ahead
    // declares them) and the hexagon with switching points, on the ideal model and on the physics
    // plant, each in the loop its scenario names (the hexagon in both).
    let mut runs = 0;
    for (name, loops) in [
        ("hexagon", &[LoopKind::Closed, LoopKind::Open][..]),
        ("switch_p", &[LoopKind::Closed][..]),
        ("switch_q", &[LoopKind::Closed][..]),
        ("switch_r", &[LoopKind::Closed][..]),
        ("hexagon_switching", &[LoopKind::Closed][..]),
    ] {
        let sc = scenario(name);
        for &loop_kind in loops {
            for plant in [PlantKind::Kinematic, PlantKind::Physics] {
                let coarse = rows(&sc, plant, loop_kind, false);
                let fine = rows(&sc, plant, loop_kind, true);
                assert!(!fine.is_empty());
                if let Some(i) = first_difference(&coarse, &fine) {
                    panic!(
                        "{name} on {plant:?} in {loop_kind:?}: row {i} differs:\n{:?}\n{:?}",
                        coarse.get(i),
                        fine.get(i)
                    );
                }
                runs += 1;
            }
        }
    }
    assert_eq!(runs, 12);
}
