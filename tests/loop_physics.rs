//! The loops of §6 on the physics plant, against the ideal model and against each other.
//!
//! The hexagon is the built-in scenario (`Scenario::builtin_default()`): a 180 s path, 0.56 m wide,
//! the sheet turned 60° at each vertex, no switching points from the default start. Each full trial
//! simulates 180 000 physics steps of 1 ms.

use mobipulator::plant::physics::{FrictionPair, PhysicsParams, StepKind, TangentialLaw};
use mobipulator::plant::DriveLossReason;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run_trial, LoopKind, PlantKind, TrialResult, TrialSetup};

fn hexagon() -> Scenario {
    Scenario::builtin_default()
}

fn run(setup: &TrialSetup) -> TrialResult {
    run_trial(setup, |_| {}).expect("a valid trial")
}

/// Rubber that grips far beyond what the hexagon needs.
fn high_friction() -> PhysicsParams {
    PhysicsParams {
        ring_on_paper: FrictionPair::new(1.5, 1.4),
        ring_on_desk: FrictionPair::new(1.5, 1.4),
        ..PhysicsParams::default()
    }
}

/// The perfect robot's open-loop hexagon with high friction and the O-ring patch as set.
fn perfect_open_loop(tangential: TangentialLaw, spin: bool) -> mobipulator::sim::RunMetrics {
    let mut setup = hexagon().trial(PlantKind::Physics, LoopKind::Open);
    setup.physics = high_friction();
    setup.physics.oring.tangential = tangential;
    setup.physics.oring.spin_friction = spin;
    let m = run(&setup).metrics;
    eprintln!(
        "perfect robot, open loop, {tangential:?} patches, spin friction {spin}: start-goal {:.4} m, \
         {:.3}°; {:.3e} m from the simulator",
        m.goal_position_error_m,
        m.goal_angle_error_rad.to_degrees(),
        m.max_ideal_deviation_m.unwrap_or(f64::NAN)
    );
    // The whole 180 s path was replayed, not a stub of it, and nothing broke dual-differential drive.
    assert!(m.success, "{:?}", m.outcome);
    assert!(m.duration_s > 179.0, "{}", m.duration_s);
    assert!(m.first_loss.is_none(), "{:?}", m.first_loss);
    m
}

#[test]
fn a_perfect_robot_on_rigid_point_contacts_replays_the_ideal_hexagon_to_a_millimetre() {
    let m = perfect_open_loop(TangentialLaw::Rigid, false);
    let ideal = m
        .max_ideal_deviation_m
        .expect("open loop compares with the simulator");
    // Requirement: 1 mm of sheet position, at every physics step, over the whole path.
    assert!(ideal < 1e-3, "{ideal} m from the simulator");
}

#[test]
fn the_patches_creep_and_twist_make_the_perfect_robots_turns_lose_heading() {
    // The same robot and friction: O-rings that creep under traction (brush model), then patches that
    // also resist twisting. Every turn of the sheet needs traction from the hands and the feet and
    // twists the patches on the sheet and the desk; the sheet falls behind the simulator's.
    let creep = perfect_open_loop(TangentialLaw::Brush, false).goal_angle_error_rad;
    let twist = perfect_open_loop(TangentialLaw::Brush, true).goal_angle_error_rad;
    // More than a degree over the six turns from creep alone (rigid point contacts: within the
    // millimetre of the test above; measured 49°), and more with spin friction, which resists every
    // twist of a patch (measured 0.15° more: the Hertz patch's 0.53 mm lever is small).
    assert!(creep.to_degrees() > 1.0, "{}°", creep.to_degrees());
    assert!(
        twist > creep,
        "{}° vs {}°",
        twist.to_degrees(),
        creep.to_degrees()
    );
}

#[test]
fn hands_slip_when_their_friction_is_below_what_the_motion_needs() {
    // The first 5 s of the hexagon: the hands push the sheet along at 1.2 cm/s. That takes
    // μ_pd·(2·N_hand + m_p·g) ≈ 0.3·1.5 N ≈ 0.45 N from two hands that can give 2·μ·N_hand = 1.47·μ N:
    // below μ ≈ 0.3 they must slip.
    let mut sc = hexagon();
    sc.file.simulation.max_duration_s = 5.0;
    let sc = Scenario::rebuild(sc).unwrap();
    let grip = run(&sc.trial(PlantKind::Physics, LoopKind::Open));
    let mut setup = sc.trial(PlantKind::Physics, LoopKind::Open);
    setup.physics.ring_on_paper = FrictionPair::new(0.2, 0.15);
    let slide = run(&setup);
    eprintln!(
        "default friction: loss {:?}, {:.3e} m from the simulator; low: loss {:?}, {:.3e} m",
        grip.metrics.first_loss,
        grip.metrics.max_ideal_deviation_m.unwrap(),
        slide.metrics.first_loss,
        slide.metrics.max_ideal_deviation_m.unwrap()
    );
    assert!(
        grip.metrics.first_loss.is_none(),
        "{:?}",
        grip.metrics.first_loss
    );
    let loss = slide.metrics.first_loss.expect("the hand slip is reported");
    let threshold = PhysicsParams::default().hand_slip_threshold_m_s;
    assert!(loss.wheel < 2, "{loss:?}");
    assert!(
        matches!(loss.reason, DriveLossReason::HandSlip(v) if v > threshold),
        "{loss:?}"
    );
    // The sheet lags the simulator's: the hands roll over it instead of carrying it.
    assert!(
        slide.metrics.max_ideal_deviation_m.unwrap()
            > 10.0 * grip.metrics.max_ideal_deviation_m.unwrap(),
        "{:?} {:?}",
        slide.metrics.max_ideal_deviation_m,
        grip.metrics.max_ideal_deviation_m
    );
}

/// Open loop on the hexagon at fixed physics steps of `dt` (s).
///
/// The O-rings' static and kinetic coefficients are equal here: where a foot breaks loose in a turn
/// (μ_s > μ_k) the run forks, and on which step it forks moves with the step (default friction:
/// 1 ms and 0.5 ms end 4.2 cm apart, 0.5 and 0.25 ms 0.4 cm).
fn hexagon_fixed(dt: f64) -> TrialResult {
    let mut setup = hexagon().trial(PlantKind::Physics, LoopKind::Open);
    // Fixed steps: the default adaptive steps do not read `dt_s` (they are checked against fixed
    // fine steps, and as their error bound shrinks, in tests/physics_plant.rs).
    setup.physics.implicit.step = StepKind::Fixed;
    setup.physics.dt_s = dt;
    setup.physics.ring_on_desk = FrictionPair::new(0.9, 0.9);
    setup.physics.ring_on_paper = FrictionPair::new(1.0, 1.0);
    run(&setup)
}

/// Two runs' final sheet positions apart (m), headings apart (rad), and their max deviations (m).
fn apart(coarse: &TrialResult, fine: &TrialResult, what: &str) -> (f64, f64, f64, f64) {
    let (a, b) = (coarse.final_state.paper, fine.final_state.paper);
    let r = (
        (a.position() - b.position()).norm(),
        (a.theta - b.theta).abs(),
        coarse.metrics.max_position_deviation_m,
        fine.metrics.max_position_deviation_m,
    );
    eprintln!(
        "hexagon, {what}: final sheet {:.3e} m, {:.3e} rad apart; max deviation {:.3e} vs {:.3e} m",
        r.0, r.1, r.2, r.3
    );
    r
}

/// Tolerance of a halved step: 0.5 mm in the final pose and in the worst deviation along the way, and
/// 2 mrad (0.1°) in heading: half the 1 mm tracking requirement, and hundreds of times below the
/// open-loop drift (16 cm, 27° in the paper) that the harness measures.
fn assert_halving_changes_little((moved, turned, dev_coarse, dev_fine): (f64, f64, f64, f64)) {
    assert!(moved < 5e-4, "{moved}");
    assert!(
        (dev_coarse - dev_fine).abs() < 5e-4,
        "{dev_coarse} {dev_fine}"
    );
    assert!(turned < 2e-3, "{turned}");
}

#[test]
fn halving_the_fixed_physics_step_changes_the_hexagon_little_and_at_the_first_order() {
    // With the joint solver the halving to 0.5 ms failed: its feet slid sideways at 3 mm/s in three
    // of the six turns.
    let runs = [2e-3, 1e-3, 5e-4].map(hexagon_fixed);
    let coarse = apart(&runs[0], &runs[1], "2 ms against 1 ms");
    let fine = apart(&runs[1], &runs[2], "1 ms against 0.5 ms");
    assert_halving_changes_little(coarse);
    assert_halving_changes_little(fine);
    // Backward Euler is first order: each halving moves the end half as far (measured 3.4e-5 m,
    // then 1.7e-5 m), and the step is read at all.
    assert!(
        fine.0 > 0.3 * coarse.0 && fine.0 < 0.7 * coarse.0,
        "2 → 1 ms: {} m, 1 → 0.5 ms: {} m",
        coarse.0,
        fine.0
    );
}

#[test]
fn bracket_motions_slip_more_per_unit_of_path_than_smooth_driving() {
    // From this start the hexagon meets R switching points that bracket motions (§5.3) escape.
    let text = "[start]\nx_r = -0.10795\ny_r = 0.0\ntheta_r_deg = 0.0\n";
    let sc = Scenario::from_toml(text, "switching.toml", "switching").unwrap();
    let r = run(&sc.trial(PlantKind::Physics, LoopKind::Open));
    let m = &r.metrics;
    let (track, bracket) = (
        m.tracking.slip_per_path_second(),
        m.bracket.slip_per_path_second(),
    );
    eprintln!(
        "switching points {}, repetitions {}; slip per path-second: tracking {track:.3e} m/s over {:.1} s, \
         bracket {bracket:.3e} m/s over {:.1} s",
        m.switching_points, m.bracket_repetitions, m.tracking.path_s, m.bracket.path_s
    );
    assert!(
        m.switching_points >= 1 && m.bracket_repetitions >= 1,
        "{m:?}"
    );
    assert!(m.bracket.path_s > 1.0, "{:?}", m.bracket);
    // Bracket motions take time: at least the path they travel (β = ±1), and less than the run.
    assert!(
        m.bracket.time_s >= m.bracket.path_s - 0.1 && m.bracket.time_s < m.duration_s,
        "{:?} of {} s",
        m.bracket,
        m.duration_s
    );
    // More than rounding (measured: 1.23×, 1.18e-3 against 9.57e-4 m/s, one repetition with the
    // shifted bracket halves; 1.7× with two before them; 8.3× on rigid point contacts: the O-rings'
    // creep under the sheet's drag, ≈3 % of every wheel's travel, is in both phases).
    assert!(bracket > 1.1 * track, "tracking {track}, bracket {bracket}");
}

/// Per-robot tolerances of a hand-built robot: wheel radii off by 1–2 %, axles turned by up to 1°.
fn realistic_robot() -> PhysicsParams {
    let c = mobipulator::model::RobotGeometry::default().c;
    let mut p = PhysicsParams::default();
    for (i, (radius, yaw_deg)) in [(0.015, -0.5), (-0.01, 0.0), (0.02, 1.0), (-0.015, 0.3)]
        .into_iter()
        .enumerate()
    {
        p.wheels[i].radius_offset_m = radius * c;
        p.wheels[i].axle_yaw_rad = f64::to_radians(yaw_deg);
    }
    p
}

#[test]
fn open_loop_drifts_and_closed_loop_stays_near_the_path() {
    // With rubber that grips (μ 1.5/1.4): at the default friction this robot's lightly loaded foot 4
    // (0.46 N, the radius offsets' warp) slides through the first turn and the closed loop loses the
    // sheet (README, *Findings*).
    let sc = hexagon();
    let mut robot = realistic_robot();
    robot.ring_on_paper = high_friction().ring_on_paper;
    robot.ring_on_desk = high_friction().ring_on_desk;
    let mut open = sc.trial(PlantKind::Physics, LoopKind::Open);
    open.physics = robot.clone();
    let mut closed = sc.trial(PlantKind::Physics, LoopKind::Closed);
    closed.physics = robot;
    let (o, c) = (run(&open).metrics, run(&closed).metrics);
    eprintln!(
        "open loop:   start-goal error {:.3} m, {:.1}°   (paper: 0.16 m, 27°); max deviation {:.3} m, {:.1}°\n\
         closed loop: max deviation {:.3} m, {:.1}°   (paper: 0.046 m, 4°); start-goal {:.3} m, {:.1}°; {:.1} s (open {:.1} s)",
        o.goal_position_error_m,
        o.goal_angle_error_rad.to_degrees(),
        o.max_position_deviation_m,
        o.max_angle_deviation_rad.to_degrees(),
        c.max_position_deviation_m,
        c.max_angle_deviation_rad.to_degrees(),
        c.goal_position_error_m,
        c.goal_angle_error_rad.to_degrees(),
        c.duration_s,
        o.duration_s,
    );
    assert!(c.success, "{:?}", c.outcome);
    // Open loop: the tolerances alone carry the sheet centimetres off (a perfect robot ends within a
    // millimetre, see above).
    assert!(o.goal_position_error_m > 0.01, "{o:?}");
    // Closed loop: within the paper's 4.6 cm, and far closer than open loop.
    assert!(c.max_position_deviation_m < 0.046, "{c:?}");
    assert!(
        c.max_position_deviation_m < 0.3 * o.max_position_deviation_m,
        "{c:?} {o:?}"
    );
    assert!(
        c.max_angle_deviation_rad < o.max_angle_deviation_rad,
        "{c:?} {o:?}"
    );
    // The time is comparable (§6.2): feedback does not slow the path down.
    assert!(
        (c.duration_s - o.duration_s).abs() < 5.0,
        "{} {}",
        c.duration_s,
        o.duration_s
    );
}

/// A perfect robot (default physics: no tolerances, the default O-ring patches, chassis and motors)
/// in closed loop with the default camera noise, on the scenario of `toml` (empty: the hexagon).
fn perfect_closed_loop(name: &str, toml: &str) -> mobipulator::sim::RunMetrics {
    let sc = Scenario::from_toml(toml, name, name).expect("a valid scenario");
    let m = run(&sc.trial(PlantKind::Physics, LoopKind::Closed)).metrics;
    eprintln!(
        "{name}: perfect robot, closed loop: start-goal {:.4} m, {:.2}°; max deviation {:.4} m, \
         {:.2}°; {} switching points; loss {:?}",
        m.goal_position_error_m,
        m.goal_angle_error_rad.to_degrees(),
        m.max_position_deviation_m,
        m.max_angle_deviation_rad.to_degrees(),
        m.switching_points,
        m.first_loss
    );
    m
}

/// What the paper's robot did with feedback (§6.2): it kept dual-differential drive and ended near
/// its goal. The perfect robot is held to 1 cm and 2° of the goal.
fn assert_ends_within_a_centimetre_and_two_degrees(m: &mobipulator::sim::RunMetrics) {
    assert!(m.success, "{:?} {:?}", m.outcome, m.first_loss);
    assert!(m.first_loss.is_none(), "{:?}", m.first_loss);
    assert!(m.goal_position_error_m < 0.01, "{m:?}");
    assert!(m.goal_angle_error_rad.to_degrees() < 2.0, "{m:?}");
}

#[test]
fn a_perfect_robot_in_closed_loop_ends_the_hexagon_near_its_goal() {
    let m = perfect_closed_loop("hexagon", "");
    assert_ends_within_a_centimetre_and_two_degrees(&m);
    assert_eq!(m.switching_points, 0);
}

#[test]
fn a_perfect_robot_in_closed_loop_ends_a_square_with_four_right_angle_turns_near_its_goal() {
    // 20 cm sides, the sheet turned 90° in place at each corner, from the searched start.
    let m = perfect_closed_loop(
        "square",
        r#"
[path]
kind = "waypoints"
waypoints = [[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 0.0, 90.0], [0.2, 0.2, 90.0], [0.2, 0.2, 180.0], [0.0, 0.2, 180.0], [0.0, 0.2, 270.0], [0.0, 0.0, 270.0], [0.0, 0.0, 360.0]]
[start]
auto = true
"#,
    );
    assert_ends_within_a_centimetre_and_two_degrees(&m);
    assert_eq!(m.switching_points, 0);
}

#[test]
fn a_perfect_robot_in_closed_loop_ends_a_half_turn_in_place_near_its_goal() {
    let m = perfect_closed_loop(
        "half_turn",
        r#"
[path]
kind = "waypoints"
waypoints = [[0.0, 0.0, 0.0], [0.0, 0.0, 180.0]]
[start]
auto = true
"#,
    );
    assert_ends_within_a_centimetre_and_two_degrees(&m);
}

#[test]
fn a_perfect_robot_in_closed_loop_escapes_switching_point_r_and_ends_near_its_goal() {
    // §6.3: the sheet turned −86° about its +y edge's midpoint; the bracket motion escapes R.
    let m = perfect_closed_loop(
        "switch_r",
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/switch_r.toml"
        ))
        .unwrap(),
    );
    assert!(m.switching_points >= 1, "{m:?}");
    assert_ends_within_a_centimetre_and_two_degrees(&m);
}
