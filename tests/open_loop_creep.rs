//! The mechanism behind the open-loop disagreements with the paper (README, *Calibration against
//! the paper*), on the perfect robot (no tolerances), so that nothing but the contact is at work:
//!
//! - at switching point R the open-loop replay keeps dual-differential drive (no hand slides or
//!   leaves the sheet) while the sheet ends outside the goal's tolerance: the robot stays where the
//!   simulator put it on the sheet, and robot and sheet together lose part of the turn on the desk;
//! - the loss is set by the sheet's drag on the desk, which the O-rings carry: halving the sheet's
//!   friction on the desk more than halves it, at R and in the hexagon's turns.

use mobipulator::plant::physics::{FrictionPair, PhysicsParams};
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run_trial, LoopKind, PlantKind, TrialResult};

fn run(sc: &Scenario, plant: PlantKind, change: impl Fn(&mut PhysicsParams)) -> TrialResult {
    let mut t = sc.trial(plant, LoopKind::Open);
    change(&mut t.physics);
    run_trial(&t, |_| {}).expect("a valid trial")
}

fn half_sheet_friction(p: &mut PhysicsParams) {
    let f = p.paper_on_desk;
    p.paper_on_desk = FrictionPair::new(0.5 * f.mu_static, 0.5 * f.mu_kinetic);
}

fn switch_r() -> Scenario {
    Scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/switch_r.toml"),
    )
    .expect("scenarios/switch_r.toml loads")
}

#[test]
fn r_open_loop_keeps_the_mode_yet_misses_the_goal_because_robot_and_sheet_lose_the_turn_together() {
    let sc = switch_r();
    let ideal = run(&sc, PlantKind::Kinematic, |_| {});
    let phys = run(&sc, PlantKind::Physics, |_| {});
    let m = &phys.metrics;
    assert!(m.success, "the replay runs to its end: {:?}", m.outcome);
    assert!(m.first_loss.is_none(), "drive lost: {:?}", m.first_loss);
    // The scenario's goal tolerance is 2 cm and 5°: the turn loss alone breaks it.
    let angle = m.goal_angle_error_rad.to_degrees();
    assert!(angle > 5.0, "{angle}° from the goal");
    // Where the robot is on the sheet (x_R) ends within 2 mm of the simulator's, though the sheet is
    // centimetres off: the hands carried the sheet; the pair turned less on the desk.
    let (s, si) = (phys.final_state.shape(), ideal.final_state.shape());
    let shape_error = (s.x - si.x).hypot(s.y - si.y);
    let sheet_error = (phys.final_state.paper.x - ideal.final_state.paper.x)
        .hypot(phys.final_state.paper.y - ideal.final_state.paper.y);
    assert!(
        shape_error < 0.002,
        "x_R {shape_error} m off the simulator's"
    );
    assert!(
        sheet_error > 0.02,
        "the sheet {sheet_error} m off the simulator's"
    );
    assert!(sheet_error > 10.0 * shape_error);
}

#[test]
fn halving_the_sheets_friction_on_the_desk_more_than_halves_the_open_loop_heading_loss() {
    let r = switch_r();
    let hexagon = Scenario::builtin_default();
    for (name, sc) in [("R", &r), ("hexagon", &hexagon)] {
        let prior = run(sc, PlantKind::Physics, |_| {}).metrics;
        let half = run(sc, PlantKind::Physics, half_sheet_friction).metrics;
        let (a, b) = (prior.goal_angle_error_rad, half.goal_angle_error_rad);
        assert!(
            b < 0.5 * a,
            "{name}: {}° at the prior's sheet friction, {}° at half",
            a.to_degrees(),
            b.to_degrees()
        );
        assert!(prior.first_loss.is_none() && half.first_loss.is_none());
    }
}
