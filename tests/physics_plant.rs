//! The physics plant against the ideal model and against itself (MODEL.md §5).
//!
//! Every scenario starts with the robot's centre on the sheet's left edge, heading into the sheet: hands
//! on the paper, feet on the desk. Wheel speeds come from the ideal model (eq. 6) driven open loop.

use mobipulator::model::{Kinematics, Pose2, Region, RobotGeometry, Sheet};
use mobipulator::plant::physics::{
    FrictionPair, PhysicsParams, PhysicsPlant, SolverKind, StepKind,
};
use mobipulator::plant::{DriveLossReason, KinematicPlant, Plant, PlantError, PlantState, Surface};
use nalgebra::{Vector2, Vector3};

/// Control period of the open-loop replays (s): the camera's 10 Hz would be coarser; 100 Hz keeps the
/// ideal run's own discretisation far below the errors measured here.
const PERIOD: f64 = 0.01;

fn start() -> (Pose2, Pose2) {
    (
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(-Sheet::default().width / 2.0, 0.0, 0.0),
    )
}

fn physics(params: &PhysicsParams) -> PhysicsPlant {
    let (paper, shape) = start();
    let initial = PlantState {
        time: 0.0,
        paper,
        robot: paper.compose(&shape),
    };
    PhysicsPlant::new(RobotGeometry::default(), Sheet::default(), params, initial).unwrap()
}

fn ideal() -> KinematicPlant {
    let (paper, shape) = start();
    KinematicPlant::new(
        Kinematics::new(RobotGeometry::default()),
        paper,
        shape,
        1e-3,
    )
}

/// Rubber that grips far beyond what any of these motions needs.
fn high_friction() -> PhysicsParams {
    PhysicsParams {
        ring_on_paper: FrictionPair::new(1.5, 1.4),
        ring_on_desk: FrictionPair::new(1.5, 1.4),
        ..PhysicsParams::default()
    }
}

/// `p` with rigid point contacts: no spin friction, no O-ring creep. The tests of over-constraint
/// compare with the ideal model, which only point contacts can follow (the O-ring's creep of ≈3 % under
/// the sheet's drag moves a perfect robot millimetres off it: `loop_physics`).
fn point_contacts(mut p: PhysicsParams) -> PhysicsParams {
    p.oring.spin_friction = false;
    p.oring.tangential = mobipulator::plant::physics::TangentialLaw::Rigid;
    p
}

/// Smooth 0 → 1 → 0 envelope over [0, t_end] with `ramp`-second cosine ramps.
fn envelope(t: f64, t_end: f64, ramp: f64) -> f64 {
    let s = |x: f64| 0.5 - 0.5 * (std::f64::consts::PI * x.clamp(0.0, 1.0)).cos();
    s(t / ramp) * s((t_end - t) / ramp)
}

/// Paper twist (velocity of the sheet's origin, m/s; rate, rad/s) that turns the sheet at `rate`
/// about its material point `q` (paper frame, m).
fn turn_about(paper: &Pose2, q: Vector2<f64>, rate: f64) -> Vector3<f64> {
    let lever = paper.position() - paper.transform_point(q);
    Vector3::new(-rate * lever.y, rate * lever.x, rate)
}

/// 5 s push of the sheet along its x at up to 1 cm/s, then 5 s turning it at up to 0.15 rad/s about the
/// point under the hands' start.
fn push_and_turn(t: f64, paper: &Pose2) -> Vector3<f64> {
    if t < 5.0 {
        Vector3::new(0.01, 0.0, 0.0) * envelope(t, 5.0, 1.0)
    } else {
        let q = Vector2::new(
            -Sheet::default().width / 2.0 + RobotGeometry::default().a,
            0.0,
        );
        turn_about(paper, q, 0.15 * envelope(t - 5.0, 5.0, 1.0))
    }
}

/// The §5 shape policy, eq. (15): α = k_p·d towards L_mid, k_p = 4/c for a 1 s time constant
/// (ẋ_R = g·α with |g| = c/4). Panics if the ideal run leaves H: the scenario would be invalid.
fn alpha(region: &Region, s: &PlantState) -> f64 {
    let seg = region
        .segment(&s.shape())
        .unwrap_or_else(|| panic!("the ideal run leaves H: {s:?}"));
    4.0 / region.geometry.c * seg.d()
}

#[derive(Debug, Default, Clone, Copy)]
struct Run {
    /// Largest |paper position (physics) − paper position (ideal)| over the run (m).
    max_paper_err: f64,
    /// Paper heading difference at the end (rad).
    final_heading_err: f64,
    /// ∫ Σ_wheels slip speed dt (m).
    slip_distance: f64,
    /// ∫ Σ_hands slip speed dt (m).
    hand_slip_distance: f64,
    /// Largest hand slip speed (m/s).
    max_hand_slip: f64,
    /// Paper path length (m).
    paper_travel: f64,
}

/// Open loop from the ideal model: every PERIOD, ω from eq. (6) at the ideal plant's state (with the
/// shape policy for α) is held on both plants.
fn replay(
    phys: &mut PhysicsPlant,
    kin: &mut KinematicPlant,
    t_end: f64,
    xdot: impl Fn(f64, &Pose2) -> Vector3<f64>,
) -> Run {
    let k = Kinematics::new(RobotGeometry::default());
    let region = Region::new(RobotGeometry::default(), Sheet::default());
    let mut run = Run::default();
    let mut last = phys.state().paper;
    let n = (t_end / PERIOD).round() as usize;
    for i in 0..n {
        let t = i as f64 * PERIOD;
        let s = kin.state();
        let omega = k.wheel_speeds(
            s.paper.theta,
            &s.shape(),
            &xdot(t + 0.5 * PERIOD, &s.paper),
            alpha(&region, &s),
        );
        kin.advance(&omega, PERIOD).unwrap();
        phys.advance(&omega, PERIOD).unwrap();
        let (a, b) = (phys.state(), kin.state());
        run.max_paper_err = run
            .max_paper_err
            .max((a.paper.position() - b.paper.position()).norm());
        run.final_heading_err = (a.paper.theta - b.paper.theta).abs();
        let c = phys.wheel_contacts().unwrap();
        run.slip_distance += c.iter().map(|c| c.slip_speed).sum::<f64>() * PERIOD;
        run.hand_slip_distance += (c[0].slip_speed + c[1].slip_speed) * PERIOD;
        run.max_hand_slip = run.max_hand_slip.max(c[0].slip_speed.max(c[1].slip_speed));
        run.paper_travel += (a.paper.position() - last.position()).norm();
        last = a.paper;
    }
    run
}

/// Every friction force stayed inside its circle, in every step, and every step's solve converged
/// (implicit solver: Newton met its tolerance; joint solver: the re-solve budget never ran out).
/// 1e-6 is the joint solver's circle tolerance; the implicit solver's forces are on or inside the
/// circle by construction, to rounding.
fn assert_circle(phys: &PhysicsPlant) {
    let s = phys.stats();
    assert!(
        s.max_limit_ratio <= 1.0 + 1e-6,
        "|F|/μN reached {} ({s:?})",
        s.max_limit_ratio
    );
    assert_eq!(s.unsettled_steps, 0, "{s:?}");
}

#[test]
fn the_implicit_and_the_joint_solver_agree_on_a_push_and_turn() {
    // Two independent solvers of the same law (Newton on one convex problem; rapier's PGS on joint
    // motors, re-solved until Coulomb's law holds), default friction: the sheet slides on the desk
    // throughout. The joint solver has neither spin friction nor the brush compliance, so the
    // implicit solver runs with rigid point contacts here; both share the chassis loads.
    let mut base = PhysicsParams::default();
    base.oring.spin_friction = false;
    base.oring.tangential = mobipulator::plant::physics::TangentialLaw::Rigid;
    let joints = PhysicsParams {
        solver: SolverKind::Joints,
        ..base.clone()
    };
    let (mut a, mut b) = (physics(&base), physics(&joints));
    replay(&mut a, &mut ideal(), 10.0, push_and_turn);
    replay(&mut b, &mut ideal(), 10.0, push_and_turn);
    let (pa, pb) = (a.state(), b.state());
    let apart = (pa.paper.position() - pb.paper.position()).norm();
    let robot_apart = (pa.robot.position() - pb.robot.position()).norm();
    let turned = (pa.paper.theta - pb.paper.theta).abs();
    eprintln!(
        "implicit vs joints after 10 s: sheet {apart:.3e} m, {turned:.3e} rad; robot {robot_apart:.3e} m"
    );
    assert_circle(&a);
    // The joint solver's circle holds; with the heavy geared wheels (reflected rotors) its re-solve
    // budget runs out on a few steps (measured: 3 of 10 000, also with twice the re-solves): at most
    // 0.1 % of the steps.
    let s = b.stats();
    assert!(s.max_limit_ratio <= 1.0 + 1e-6, "{s:?}");
    assert!(s.unsettled_steps <= s.steps / 1000, "{s:?}");
    // A tenth of the 1 mm tracking requirement over a 5 cm push and a 0.6 rad turn (measured:
    // 0.07 mm, 0.8 mrad).
    assert!(apart < 1e-4 && robot_apart < 1e-4, "{apart} {robot_apart}");
    assert!(turned < 1e-3, "{turned}");
}

#[test]
fn the_implicit_and_the_joint_solver_agree_near_the_hands_friction_limit() {
    // Hand friction μ 0.45/0.35 on the paper: pushing the sheet takes 0.35·(2·0.74 + 0.04) = 0.53 N
    // of the hands' 2·0.45·0.74 = 0.66 N static, and hands that broke loose (0.52 N kinetic) would
    // still carry the sliding sheet (0.3·1.52 = 0.46 N). Rigid point contacts in the implicit solver,
    // as above. At μ 0.4/0.3 (0.59 N static, 0.44 N kinetic: a hand that breaks loose stays loose) the
    // two part: the joint solver's hand 1 breaks loose at 0.25 s and the sheet stays put, while the
    // implicit solver's hands hold it and it follows the ideal one within 0.4 mm (README, *The other
    // solver*).
    let mut base = PhysicsParams::default();
    base.oring.spin_friction = false;
    base.oring.tangential = mobipulator::plant::physics::TangentialLaw::Rigid;
    base.ring_on_paper = FrictionPair::new(0.45, 0.35);
    let joints = PhysicsParams {
        solver: SolverKind::Joints,
        ..base.clone()
    };
    let (mut a, mut b) = (physics(&base), physics(&joints));
    let ra = replay(&mut a, &mut ideal(), 10.0, push_and_turn);
    let rb = replay(&mut b, &mut ideal(), 10.0, push_and_turn);
    let (pa, pb) = (a.state(), b.state());
    let apart = (pa.paper.position() - pb.paper.position()).norm();
    let turned = (pa.paper.theta - pb.paper.theta).abs();
    eprintln!(
        "μ 0.45 on the paper, implicit vs joints after 10 s: sheet {apart:.3e} m, {turned:.3e} rad"
    );
    // Both carried the sheet the whole way (5 cm, 0.6 rad), without a loss of drive.
    assert!(
        ra.paper_travel > 0.05 && rb.paper_travel > 0.05,
        "{ra:?} {rb:?}"
    );
    assert!(a.first_drive_loss().is_none() && b.first_drive_loss().is_none());
    // The tolerance of the default-friction comparison above.
    assert!(apart < 1e-4, "{apart}");
    assert!(turned < 1e-3, "{turned}");
}

#[test]
fn at_the_hands_friction_limit_the_joint_solver_agrees_on_the_push_once_converged() {
    // Hand friction μ 0.4/0.3 on the paper: the hands hold the sheet statically (2·0.4·0.74 = 0.59 N
    // against the 0.35·(2·0.74 + 0.04) = 0.53 N that breaks it loose) but not once loose (0.44 N
    // kinetic against the sliding sheet's 0.46 N). Rigid Coulomb friction then has two answers at
    // every change of the sheet between sticking and sliding on the desk: hands holding and the
    // sheet following, or a hand sliding and the sheet stopping; a hand that slips by more than the
    // stick speed for one step stays loose. The implicit solver's convex problem picks one answer;
    // the joint solver at its default settings leaves hand 1 slipping in the step where the sheet
    // breaks loose (t ≈ 0.24 s, `examples/hand_limit.rs`) and the sheet never moves. Solved closer to
    // convergence — rapier's constraint rigidity 1e9/s instead of 1e7/s, or 1000 PGS sweeps instead
    // of 100 — it carries the sheet through the push as the implicit solver does. When the sheet
    // comes to rest at the push's end and must break loose again for the turn, its hands slip even
    // then (README, *The other solver*), so the comparison covers the push (4.5 s, the sheet still
    // sliding at 5 mm/s). Rigid point contacts in the implicit solver, as in the tests above.
    let mut base = PhysicsParams::default();
    base.oring.spin_friction = false;
    base.oring.tangential = mobipulator::plant::physics::TangentialLaw::Rigid;
    base.ring_on_paper = FrictionPair::new(0.4, 0.3);
    let push = 4.5;
    let mut a = physics(&base);
    let ra = replay(&mut a, &mut ideal(), push, push_and_turn);
    assert_circle(&a);
    let mut rigid = base.clone();
    rigid.solver = SolverKind::Joints;
    rigid.joints.rigidity_per_s = 1e9;
    let mut sweeps = base.clone();
    sweeps.solver = SolverKind::Joints;
    sweeps.joints.pgs_iterations = 1000;
    for (name, joints) in [("rigidity 1e9/s", rigid), ("1000 PGS sweeps", sweeps)] {
        let mut b = physics(&joints);
        let rb = replay(&mut b, &mut ideal(), push, push_and_turn);
        let apart = (a.state().paper.position() - b.state().paper.position()).norm();
        eprintln!(
            "μ 0.4 on the paper, joints with {name}: sheet {apart:.3e} m from the implicit \
             solver after the {push} s push; {:?}",
            b.stats()
        );
        // Both carried the sheet (3.9 cm by 4.5 s), without a loss of drive.
        assert!(
            ra.paper_travel > 0.038 && rb.paper_travel > 0.038,
            "{name}: {ra:?} {rb:?}"
        );
        assert!(a.first_drive_loss().is_none() && b.first_drive_loss().is_none());
        let s = b.stats();
        assert!(s.max_limit_ratio <= 1.0 + 1e-6, "{s:?}");
        assert!(s.unsettled_steps <= s.steps / 1000, "{s:?}");
        // The tolerance of the default-friction comparison above.
        assert!(apart < 1e-4, "{name}: {apart}");
    }
}

#[test]
fn where_the_wheels_fight_the_implicit_solver_converges_as_its_stick_stiffness_grows() {
    // A bent axle makes the eight rolling constraints disagree, so which wheel slips how much is
    // decided by the forces. The result must not depend on the stick regularisation once it is stiff.
    // (The joint solver's answer here moves by a centimetre with its PGS sweeps, 100 → 400.)
    let run = |rigidity: f64| {
        let mut p = PhysicsParams::default();
        p.wheels[2].axle_yaw_rad = 1f64.to_radians();
        p.implicit.rigidity_per_s = rigidity;
        let mut phys = physics(&p);
        let r = replay(&mut phys, &mut ideal(), 10.0, push_and_turn);
        assert_circle(&phys);
        (phys.state(), r.slip_distance)
    };
    let (stiff, slip) = run(1e9);
    let (stiffer, slip_stiffer) = run(1e10);
    let apart = (stiff.paper.position() - stiffer.paper.position()).norm();
    let turned = (stiff.paper.theta - stiffer.paper.theta).abs();
    eprintln!(
        "bent axle, rigidity 1e9 vs 1e10: sheet {apart:.3e} m, {turned:.3e} rad apart; slip {slip:.3e} vs \
         {slip_stiffer:.3e} m"
    );
    // The wheels do fight: the slip is well above the perfect robot's creep (≈1.5e-5 m here).
    assert!(slip > 3e-4, "{slip}");
    assert!(apart < 2e-5, "{apart}");
    assert!(turned < 1e-4, "{turned}");
    assert!(
        (slip - slip_stiffer).abs() < 0.02 * slip,
        "{slip} {slip_stiffer}"
    );
}

#[test]
fn a_perfect_robot_on_point_contacts_with_high_friction_follows_the_ideal_model() {
    // Point contacts (no spin friction, no creep): with patches the turn loses heading
    // (`loop_physics`).
    let params = point_contacts(high_friction());
    let mut phys = physics(&params);
    let mut kin = ideal();
    let run = replay(&mut phys, &mut kin, 10.0, push_and_turn);
    eprintln!("perfect robot vs ideal: {run:?}, {:?}", phys.stats());
    // Requirement: 1 mm of paper position over a 5 cm push and a 0.6 rad turn.
    assert!(run.max_paper_err < 1e-3, "{run:?}");
    // The sheet really moved, so the comparison is not trivial.
    assert!(run.paper_travel > 0.05, "{run:?}");
    // Nothing slipped beyond the dual-differential threshold.
    assert!(
        phys.first_drive_loss().is_none(),
        "{:?}",
        phys.first_drive_loss()
    );
    assert_circle(&phys);
}

#[test]
fn hands_slip_when_their_friction_is_below_what_the_push_needs() {
    // Pushing the sheet takes μ_pd·(2·N_hand + m_p·g) ≈ 0.35·1.52 N ≈ 0.53 N from the two hands, which
    // can give at most 2·μ·N_hand = 1.47·μ N: below μ ≈ 0.36 they must slip.
    let low = PhysicsParams {
        ring_on_paper: FrictionPair::new(0.2, 0.15),
        ..PhysicsParams::default()
    };
    let push = |t: f64, _: &Pose2| Vector3::new(0.01, 0.0, 0.0) * envelope(t, 3.0, 0.5);
    let (mut grip, mut slide) = (physics(&PhysicsParams::default()), physics(&low));
    let good = replay(&mut grip, &mut ideal(), 3.0, push);
    let bad = replay(&mut slide, &mut ideal(), 3.0, push);
    eprintln!("hand slip: default friction {good:?}\n           low friction {bad:?}");
    let threshold = PhysicsParams::default().hand_slip_threshold_m_s;
    // With grip the hands only creep (their O-rings shear while the patches hold; up to ≈4 mm/s for
    // a moment as the push starts): no loss of drive.
    assert!(
        grip.first_drive_loss().is_none(),
        "{:?} {good:?}",
        grip.first_drive_loss()
    );
    assert!(bad.max_hand_slip > threshold, "{bad:?}");
    let loss = slide
        .first_drive_loss()
        .expect("a hand slip must be recorded");
    assert!(
        loss.wheel < 2 && matches!(loss.reason, DriveLossReason::HandSlip(v) if v > threshold),
        "{loss:?}"
    );
    // The sheet lags the ideal one: the hands roll over it instead of carrying it.
    assert!(
        bad.max_paper_err > 10.0 * good.max_paper_err,
        "{good:?} {bad:?}"
    );
    assert_circle(&slide);
}

#[test]
fn a_hand_slip_is_a_loss_of_mode_only_once_it_has_lasted() {
    // The low-friction push of the test above, with three loss rules: any single step over the
    // threshold, the default spell, and a spell longer than the run.
    let push = |t: f64, _: &Pose2| Vector3::new(0.01, 0.0, 0.0) * envelope(t, 3.0, 0.5);
    let low = |duration: f64| PhysicsParams {
        ring_on_paper: FrictionPair::new(0.2, 0.15),
        hand_slip_duration_s: duration,
        ..PhysicsParams::default()
    };
    let first_loss = |duration: f64| {
        let mut p = physics(&low(duration));
        replay(&mut p, &mut ideal(), 3.0, push);
        p.first_drive_loss()
    };
    let default = PhysicsParams::default().hand_slip_duration_s;
    let (instant, spell, never) = (first_loss(0.0), first_loss(default), first_loss(10.0));
    eprintln!(
        "first loss: any step {instant:?}\n  default spell {spell:?}\n  10 s spell {never:?}"
    );
    let (instant, spell) = (
        instant.expect("a slipping step"),
        spell.expect("a long spell"),
    );
    assert!(
        matches!(instant.reason, DriveLossReason::HandSlip(_)),
        "{instant:?}"
    );
    assert!(
        matches!(spell.reason, DriveLossReason::HandSlip(_)),
        "{spell:?}"
    );
    // The spell is dated from its start, which is no earlier than the first slipping step.
    assert!(spell.time >= instant.time - 1e-12, "{instant:?} {spell:?}");
    // No 10 s spell fits in a 3 s run.
    assert!(never.is_none(), "{never:?}");
}

#[test]
fn a_hand_driven_off_the_sheet_goes_from_paper_through_edge_to_desk() {
    // All wheels at one speed backwards: the robot reverses (n_B, MODEL.md §2) and its hands leave the
    // sheet over its left edge.
    let mut phys = physics(&PhysicsParams::default());
    let mut seen: Vec<Surface> = vec![phys.wheel_contacts().unwrap()[0].surface];
    let mut loss_time = None;
    for _ in 0..400 {
        phys.advance(&[-2.0; 4], PERIOD).unwrap();
        let s = phys.wheel_contacts().unwrap()[0].surface;
        if *seen.last().unwrap() != s {
            seen.push(s);
        }
        if loss_time.is_none() {
            loss_time = phys
                .drive_losses()
                .iter()
                .find(|l| l.wheel == 0 && l.reason == DriveLossReason::HandOffPaper)
                .map(|l| l.time);
        }
    }
    assert_eq!(seen, vec![Surface::Paper, Surface::Edge, Surface::Desk]);
    // The loss is recorded the moment the patch stops being wholly on the sheet: the hand's patch edge
    // (2 mm ahead of its centre) reaches the sheet edge after the robot has backed a − 2 mm = 28 mm at
    // c·ω = 24 mm/s (less the servo's start-up, well under 0.1 s).
    let t = loss_time.expect("HandOffPaper recorded");
    let expected =
        (RobotGeometry::default().a - RobotGeometry::default().patch_half_length) / (0.012 * 2.0);
    assert!(
        (t - expected).abs() < 0.1,
        "lost at {t} s, expected ≈{expected} s"
    );
    assert_circle(&phys);
}

/// All four wheels at `omega` (rad/s) in 1 ms advances from the start (robot centre on the sheet's
/// −x edge) until wheel `wheel` records `reason`: returns the wheel centre's x in the sheet frame at
/// that advance and the surfaces its patch stood on, in order.
fn drive_until_loss(omega: f64, wheel: usize, reason: DriveLossReason) -> (f64, Vec<Surface>) {
    let g = RobotGeometry::default();
    let mut phys = physics(&PhysicsParams::default());
    let mut seen: Vec<Surface> = vec![phys.wheel_contacts().unwrap()[wheel].surface];
    for _ in 0..3000 {
        phys.advance(&[omega; 4], 1e-3).unwrap();
        let s = phys.wheel_contacts().unwrap()[wheel].surface;
        if *seen.last().unwrap() != s {
            seen.push(s);
        }
        if phys
            .drive_losses()
            .iter()
            .any(|l| l.wheel == wheel && l.reason == reason)
        {
            let st = phys.state();
            let x_axle = if wheel < 2 { g.a } else { -g.a };
            let y_side = if wheel % 2 == 0 { g.b } else { -g.b };
            let w = st.robot.transform_point(Vector2::new(x_axle, y_side)) - st.paper.position();
            let (sin, cos) = (-st.paper.theta).sin_cos();
            assert_circle(&phys);
            return (cos * w.x - sin * w.y, seen);
        }
    }
    panic!("wheel {wheel} never recorded {reason:?}; its surfaces {seen:?}");
}

/// The half-length along the rolling direction of a wheel's Hertz patch at a quarter of the robot's
/// weight (m): the patch by which the plant judges a wheel's surface.
fn hertz_half_length() -> f64 {
    let p = PhysicsParams::default();
    mobipulator::plant::physics::oring::hertz_patch(
        p.oring.shore_a_hardness,
        p.oring.cross_section_m,
        RobotGeometry::default().c,
        p.robot_mass_kg * p.gravity_m_s2 / 4.0,
    )
    .half_length_m
}

#[test]
fn a_wheel_leaves_its_surface_when_its_hertz_patch_reaches_the_sheets_edge() {
    // Backwards, the hands leave the sheet over its −x edge: `hand_off_paper` the moment the back of
    // a hand's patch, its centre less the Hertz half-length, reaches the edge. Forwards, the feet
    // drive onto it: `foot_on_paper` the moment the front of a foot's patch reaches it. One 1 ms
    // advance moves a wheel 0.024 mm (measured: both within 0.012 mm); the model's 2 mm patch would
    // put the loss 0.65 mm earlier.
    let edge = -Sheet::default().width / 2.0;
    let l = hertz_half_length();
    assert!(l > 1e-3 && l < 1.8e-3, "{l}");
    for (omega, wheel, reason, sign, path) in [
        (
            -2.0,
            0,
            DriveLossReason::HandOffPaper,
            -1.0,
            vec![Surface::Paper, Surface::Edge],
        ),
        (
            2.0,
            2,
            DriveLossReason::FootOnPaper,
            1.0,
            vec![Surface::Desk, Surface::Edge],
        ),
    ] {
        let (x, seen) = drive_until_loss(omega, wheel, reason);
        let patch_end = x + sign * l;
        eprintln!(
            "wheel {} {reason:?}: centre {x:.6} m, patch end {patch_end:.6} m, edge {edge:.6} m",
            wheel + 1
        );
        assert_eq!(seen, path, "wheel {}", wheel + 1);
        assert!(
            (patch_end - edge).abs() < 5e-5,
            "wheel {}: the patch's end at {patch_end} m, the edge at {edge} m",
            wheel + 1
        );
    }
}

#[test]
fn the_hands_push_the_sheet_with_coulombs_force_on_the_desk() {
    // The hands push the sheet along its x at 1 cm/s (the ideal model's ω, its shape servo as in
    // `replay`). While the sheet slides, its friction on the desk is μ_k·(N_1 + N_2 + m_p·g) — the
    // hands press it onto the desk — and at these speeds its inertia (4.5 g) is nothing, so the
    // hands' traction on it is that force (the spin torques do not push it along). Before it slides
    // the traction never exceeds μ_s of the same load.
    let p = PhysicsParams::default();
    let (mu_s, mu_k) = (p.paper_on_desk.mu_static, p.paper_on_desk.mu_kinetic);
    let weight = p.paper_mass_kg * p.gravity_m_s2;
    let mut phys = physics(&p);
    let mut kin = ideal();
    let k = Kinematics::new(RobotGeometry::default());
    let region = Region::new(RobotGeometry::default(), Sheet::default());
    let mut last = phys.state().paper.position();
    let (mut compared, mut worst, mut static_ratio) = (0, 0.0f64, 0.0f64);
    for i in 0..400 {
        let t = i as f64 * PERIOD;
        let st = kin.state();
        let xdot = Vector3::new(0.01, 0.0, 0.0) * envelope(t + 0.5 * PERIOD, 4.0, 0.5);
        let omega = k.wheel_speeds(st.paper.theta, &st.shape(), &xdot, alpha(&region, &st));
        kin.advance(&omega, PERIOD).unwrap();
        phys.advance(&omega, PERIOD).unwrap();
        let c = phys.wheel_contacts().unwrap();
        let now = phys.state().paper.position();
        let speed = (now - last).norm() / PERIOD;
        last = now;
        let load = c[0].normal_force + c[1].normal_force + weight;
        let push = c[0].friction_force + c[1].friction_force;
        static_ratio = static_ratio.max(push / (mu_s * load));
        // Sliding steadily: past the envelope's ramp and before its fall.
        if (1.0..3.0).contains(&t) {
            assert!(speed > 5e-3, "t = {t}: the sheet moves at {speed} m/s");
            worst = worst.max((push / (mu_k * load) - 1.0).abs());
            compared += 1;
        }
    }
    eprintln!(
        "{compared} frames: hands' traction / μ_k·N within {worst:.2e}; at most {static_ratio:.5} μ_s·N"
    );
    // Measured: within 3.1e-6 while sliding. Before it slides the traction rises to μ_s·N and
    // reaches 1.0015 μ_s·N in the advance at which the sheet breaks loose (0.8 mN over, t = 0.19 s,
    // the sheet then at 0.24 mm/s; its inertia over the whole advance is 0.1 mN, not traced
    // further).
    assert!(compared > 150);
    assert!(worst < 1e-4, "{worst}");
    assert!(
        static_ratio > 0.99 && static_ratio < 1.005,
        "{static_ratio}"
    );
    assert_circle(&phys);
}

#[test]
fn halving_the_time_step_changes_a_push_and_turn_little() {
    let run = |dt: f64| {
        let mut params = PhysicsParams {
            dt_s: dt,
            ..high_friction()
        };
        // Fixed steps: the default adaptive steps do not read `dt_s`.
        params.implicit.step = StepKind::Fixed;
        let mut phys = physics(&params);
        replay(&mut phys, &mut ideal(), 10.0, push_and_turn);
        phys.state()
    };
    let (coarse, default, fine) = (run(2e-3), run(1e-3), run(5e-4));
    let d = |a: &PlantState, b: &PlantState| (a.paper.position() - b.paper.position()).norm();
    let (e_coarse, e_default) = (d(&coarse, &fine), d(&default, &fine));
    eprintln!(
        "dt convergence (final paper position vs dt = 0.5 ms): 2 ms → {e_coarse:.3e} m, 1 ms → {e_default:.3e} m; \
         heading {:.3e} / {:.3e} rad",
        (coarse.paper.theta - fine.paper.theta).abs(),
        (default.paper.theta - fine.paper.theta).abs()
    );
    // The default step is converged to a tenth of the 1 mm tracking requirement.
    assert!(e_default < 1e-4, "1 ms vs 0.5 ms: {e_default} m");
    // And the step is read: backward Euler's error is first order, so 2 ms is about three times
    // as far from 0.5 ms as 1 ms is (measured 4.7e-6 m against 1.6e-6 m).
    assert!(
        e_default > 0.2 * e_coarse && e_default < 0.5 * e_coarse,
        "2 ms: {e_coarse} m, 1 ms: {e_default} m"
    );
    assert!((default.paper.theta - fine.paper.theta).abs() < 1e-3);
}

/// Paper displacement (m) and total wheel slip distance (m) for paper velocity profile `v(t)` along
/// the sheet's x, replayed open loop for `t_end` seconds.
fn slip_for(v: impl Fn(f64) -> f64, t_end: f64) -> (f64, f64) {
    slip_for_with(v, t_end, &PhysicsParams::default())
}

fn slip_for_with(v: impl Fn(f64) -> f64, t_end: f64, params: &PhysicsParams) -> (f64, f64) {
    let mut phys = physics(params);
    let start = phys.state().paper.position();
    replay(&mut phys, &mut ideal(), t_end, |t, _| {
        Vector3::new(v(t), 0.0, 0.0)
    });
    assert_circle(&phys);
    // Slip integrated over every physics step: a reversal's slip lasts milliseconds.
    (
        (phys.state().paper.position() - start).norm(),
        phys.slip_distances().iter().sum(),
    )
}

/// The same mean path, 2 cm along the sheet's x in 4 s: smoothly at 5 mm/s, or as a bracket-like
/// square wave alternating +15 and −5 mm/s every 0.1 s.
fn smooth(t: f64) -> f64 {
    0.005 * envelope(t, 4.0, 0.5) / 0.875
}

fn square(t: f64) -> f64 {
    let phase = (t / 0.1).floor() as i64 % 2 == 0;
    (if phase { 0.015 } else { -0.005 }) * envelope(t, 4.0, 0.5) / 0.875
}

#[test]
// This failed (forces up to 7 % outside their circle) while a rewound re-solve reused rapier's joint
// assembly of the pass before: see `friction::solve_step`.
fn fast_reversals_with_the_default_solver_keep_the_friction_circle() {
    slip_for(square, 4.0);
}

#[test]
fn fast_reversals_slip_more_per_metre_than_smooth_driving() {
    // On the default (implicit) solver; the joint solver's reversal rule is not involved.
    let params = PhysicsParams::default();
    let (d_smooth, s_smooth) = slip_for_with(smooth, 4.0, &params);
    let (d_square, s_square) = slip_for_with(square, 4.0, &params);
    let (r_smooth, r_square) = (s_smooth / d_smooth, s_square / d_square);
    eprintln!("slip per metre of paper: smooth {r_smooth:.3e} (over {d_smooth:.4} m), square {r_square:.3e} (over {d_square:.4} m)");
    assert!(d_smooth > 0.015 && d_square > 0.01, "{d_smooth} {d_square}");
    // A clear margin, not a rounding difference.
    assert!(
        r_square > 3.0 * r_smooth,
        "smooth {r_smooth}, square {r_square}"
    );
}

#[test]
fn a_two_percent_large_wheel_makes_the_open_loop_replay_drift() {
    // The same replay on the perfect robot and on one whose hand 1 is 2 % larger (0.24 mm): the
    // larger hand carries its side of the sheet further, so the sheet ends elsewhere than the perfect
    // robot's, by what the tolerance does and not by what both share (the O-rings' creep).
    let mut bad = high_friction();
    bad.wheels[0].radius_offset_m = 0.02 * RobotGeometry::default().c;
    let mut perfect = physics(&high_friction());
    let mut tolerant = physics(&bad);
    let a = replay(&mut perfect, &mut ideal(), 10.0, push_and_turn);
    let b = replay(&mut tolerant, &mut ideal(), 10.0, push_and_turn);
    let (pa, pb) = (perfect.state().paper, tolerant.state().paper);
    let apart = (pa.position() - pb.position()).norm();
    let turned = (pa.theta - pb.theta).abs();
    eprintln!(
        "open-loop drift: perfect {:.3e} m / {:.3e} rad from the ideal, wheel 1 +2 % {:.3e} m / {:.3e} \
         rad; the two sheets end {apart:.3e} m, {turned:.3e} rad apart",
        a.max_paper_err, a.final_heading_err, b.max_paper_err, b.final_heading_err
    );
    // 2 % of hand 1's 8 cm of travel is 1.7 mm on one side of a 6 cm track: tens of mrad if nothing
    // slipped; a tenth of that is the floor.
    assert!(turned > 3e-3, "{turned} rad, {apart} m");
    assert_circle(&tolerant);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let (paper, shape) = start();
    let initial = PlantState {
        time: 0.0,
        paper,
        robot: paper.compose(&shape),
    };
    let g = RobotGeometry::default();
    let mut p = PhysicsParams::default();
    p.paper_on_desk.mu_static = -1.0;
    let e = PhysicsPlant::new(g, Sheet::default(), &p, initial).unwrap_err();
    assert!(e.to_string().contains("paper_on_desk.mu_static"), "{e}");
    let e = PhysicsPlant::new(
        RobotGeometry { c: 0.0, ..g },
        Sheet::default(),
        &PhysicsParams::default(),
        initial,
    )
    .unwrap_err();
    assert!(e.to_string().contains('c'), "{e}");
    let nan = PlantState {
        time: 0.0,
        paper: Pose2::new(f64::NAN, 0.0, 0.0),
        robot: initial.robot,
    };
    assert!(PhysicsPlant::new(g, Sheet::default(), &PhysicsParams::default(), nan).is_err());
    let mut phys = physics(&PhysicsParams::default());
    assert!(matches!(
        phys.advance(&[f64::NAN, 0.0, 0.0, 0.0], 0.1),
        Err(PlantError::BadCommand(_))
    ));
    assert!(matches!(
        phys.advance(&[0.0; 4], -1.0),
        Err(PlantError::BadCommand(_))
    ));
    assert!(matches!(
        phys.advance(&[0.0; 4], f64::INFINITY),
        Err(PlantError::BadCommand(_))
    ));
    // A zero-length advance is a no-op.
    let before = phys.state();
    phys.advance(&[1.0; 4], 0.0).unwrap();
    assert_eq!(phys.state(), before);
}

#[test]
fn a_misaligned_axle_makes_the_wheels_fight_and_slip() {
    // Driving straight over a still sheet, all wheels at 1 rad/s. With foot 3's axle turned by 1° the
    // eight rolling constraints no longer agree: that wheel would roll 0.0175·c·ω = 0.2 mm/s sideways
    // relative to the others, so something must slip.
    let run = |yaw: f64| {
        let mut params = point_contacts(PhysicsParams::default());
        params.wheels[2].axle_yaw_rad = yaw;
        let mut phys = physics(&params);
        for _ in 0..200 {
            phys.advance(&[1.0; 4], PERIOD).unwrap();
        }
        assert_circle(&phys);
        (
            phys.slip_distances().iter().sum::<f64>(),
            phys.state().robot.theta,
        )
    };
    let (slip_perfect, heading_perfect) = run(0.0);
    let (slip_bent, heading_bent) = run(1f64.to_radians());
    eprintln!("2 s straight: slip {slip_perfect:.3e} m, heading {heading_perfect:.3e} rad; with 1° foot axle: slip {slip_bent:.3e} m, heading {heading_bent:.3e} rad");
    // Sideways mismatch 0.2 mm/s over 2 s is 0.4 mm of slip to share out; perfect wheels leave only the
    // solver's creep (≈1e-6 m/s per wheel).
    assert!(
        slip_bent > 1e-4 && slip_bent > 20.0 * slip_perfect,
        "{slip_perfect} {slip_bent}"
    );
}

#[test]
fn a_radius_offset_shifts_load_through_the_o_ring_and_the_chassis_in_series() {
    // Hand 1 raised by δ: the warp δ/4 moves k·δ/4 from the diagonal 2–3 to 1–4, with k the O-ring's
    // Hertz slope at a quarter of the weight in series with the chassis's twist stiffness at the mount
    // (the sheet under both hands tilts the robot and shifts nothing).
    use mobipulator::plant::physics::oring;
    let delta = 5e-5;
    let loads = |p: &PhysicsParams| {
        let mut phys = physics(p);
        phys.advance(&[0.0; 4], 1e-3).unwrap();
        phys.wheel_contacts().unwrap().map(|c| c.normal_force)
    };
    let base = PhysicsParams::default();
    let mut raised = base.clone();
    raised.wheels[0].radius_offset_m = delta;
    let (n0, n) = (loads(&base), loads(&raised));
    let weight = base.robot_mass_kg * base.gravity_m_s2;
    let ring = oring::hertz_patch(
        base.oring.shore_a_hardness,
        base.oring.cross_section_m,
        RobotGeometry::default().c,
        weight / 4.0,
    )
    .vertical_stiffness_n_per_m();
    let k = 1.0 / (1.0 / ring + 1.0 / base.loads.chassis_twist_stiffness_n_per_m);
    eprintln!(
        "O-ring {ring:.4e} N/m, chassis {:.4e} N/m, in series {k:.4e} N/m; loads {n0:?} → {n:?}",
        base.loads.chassis_twist_stiffness_n_per_m
    );
    for (i, sign) in [1.0, -1.0, -1.0, 1.0].into_iter().enumerate() {
        // Rounding in the 3 × 3 solve: 1e-9 N of loads near 0.74 N.
        assert!(
            (n[i] - n0[i] - sign * k * delta / 4.0).abs() < 1e-9,
            "wheel {}: {} vs {}",
            i + 1,
            n[i] - n0[i],
            sign * k * delta / 4.0
        );
    }
}

#[test]
fn adaptive_steps_follow_fixed_fine_steps_at_a_fraction_of_their_number() {
    // Forward, a reversal (the patches go through their limit surfaces as the wheels turn round),
    // and a turn on the spot, each command held for a camera period: the default adaptive steps
    // against fixed 0.25 ms steps (the accuracy reference) from the same start.
    let commands: [([f64; 4], f64); 4] = [
        ([2.0; 4], 0.5),
        ([-2.0; 4], 0.5),
        ([1.5, -1.5, -1.5, 1.5], 0.6),
        ([0.3, 0.5, 0.3, 0.5], 0.4),
    ];
    let run = |params: &PhysicsParams| {
        let mut p = physics(params);
        let mut t = 0.0;
        for (omega, span) in commands {
            for _ in 0..(span / 0.1f64).round() as usize {
                p.advance(&omega, 0.1).unwrap();
                t += 0.1;
                // Every advance ends exactly where it was asked to (1e-12 s: rounding of the sum).
                assert!(
                    (p.state().time - t).abs() < 1e-12,
                    "{} vs {t}",
                    p.state().time
                );
            }
        }
        assert_circle(&p);
        p
    };
    let adaptive = run(&PhysicsParams::default());
    let mut fixed = PhysicsParams {
        dt_s: 2.5e-4,
        ..PhysicsParams::default()
    };
    fixed.implicit.step = mobipulator::plant::physics::StepKind::Fixed;
    let reference = run(&fixed);
    let (a, r) = (adaptive.state(), reference.state());
    let (sa, sr) = (adaptive.stats(), reference.stats());
    eprintln!("adaptive {a:?}, {sa:?}\nreference {r:?}, {:?}", sr.steps);
    // The accuracy target: 0.5 mm and 0.1° on every pose.
    for (x, y) in [(a.robot, r.robot), (a.paper, r.paper)] {
        assert!(
            (x.position() - y.position()).norm() < 0.5e-3,
            "{x:?} vs {y:?}"
        );
        assert!(
            (x.theta - y.theta).abs() < 0.1f64.to_radians(),
            "{x:?} vs {y:?}"
        );
    }
    // Each command change cut the steps short, and the steps grew between.
    let l = sa.step_lengths;
    assert!(l.command_cuts >= 3, "{l:?}");
    assert!(l.longest_s > 20.0 * l.shortest_s, "{l:?}");
    assert!(
        sa.steps * 4 < sr.steps,
        "{} vs {} steps",
        sa.steps,
        sr.steps
    );
    // The fixed run took every step at 0.25 ms.
    let f = sr.step_lengths;
    assert!((f.shortest_s - 2.5e-4).abs() < 1e-12 && (f.longest_s - 2.5e-4).abs() < 1e-12);
}

#[test]
fn the_adaptive_steps_converge_on_fixed_fine_steps_as_their_error_bound_shrinks() {
    // The 10 s push and turn at the adaptive steps' error bound 4e-7, 1e-7 and 2.5e-8 m against
    // fixed 0.125 ms steps. Backward Euler's local error goes as h², so a step at bound e is about
    // √e long and the end pose's error, the sum of about 1/√e steps' errors of e, goes as √e: a
    // quarter of the bound, half the error.
    let end = |params: &PhysicsParams| {
        let mut phys = physics(params);
        replay(&mut phys, &mut ideal(), 10.0, push_and_turn);
        (phys.state(), phys.stats().steps)
    };
    let mut fixed = high_friction();
    fixed.implicit.step = StepKind::Fixed;
    fixed.dt_s = 1.25e-4;
    let (reference, _) = end(&fixed);
    let errors: Vec<(f64, f64, u64)> = [4e-7, 1e-7, 2.5e-8]
        .into_iter()
        .map(|bound| {
            let mut p = high_friction();
            assert!(p.adaptive_steps());
            p.implicit.step_error_m = bound;
            let (state, steps) = end(&p);
            let e = (state.paper.position() - reference.paper.position()).norm()
                + (state.robot.position() - reference.robot.position()).norm();
            (bound, e, steps)
        })
        .collect();
    eprintln!("bound, end-pose error (paper + robot, m), steps: {errors:?}");
    for w in errors.windows(2) {
        let ((_, coarse, n_coarse), (_, fine, n_fine)) = (w[0], w[1]);
        // The bound is read (more steps) and the error falls as about its square root (measured:
        // 2.7e-5, 1.7e-5, 1.1e-5 m over 1548, 2554, 4455 steps, ratios 0.62 and 0.64; the steps
        // grow by 1.65× and 1.74× where √4 = 2, as a command's first steps are cut short alike).
        assert!(n_fine > n_coarse, "{errors:?}");
        assert!(fine < 0.75 * coarse && fine > 0.25 * coarse, "{errors:?}");
    }
}

/// Each wheel's ∫|slip| dt (m) over the 10 s push and turn, its ω from the ideal model held for a
/// camera period (0.1 s) as the closed loop holds it, at fixed steps of `dt` with the O-ring's
/// loss factor `loss`.
fn slip_integrals_at(dt: f64, loss: f64) -> [f64; 4] {
    let mut params = PhysicsParams {
        dt_s: dt,
        ..PhysicsParams::default()
    };
    params.implicit.step = mobipulator::plant::physics::StepKind::Fixed;
    params.oring.loss_factor = loss;
    let mut phys = physics(&params);
    let mut kin = ideal();
    let k = Kinematics::new(RobotGeometry::default());
    let region = Region::new(RobotGeometry::default(), Sheet::default());
    for i in 0..100 {
        let t = i as f64 * 0.1;
        let s = kin.state();
        let omega = k.wheel_speeds(
            s.paper.theta,
            &s.shape(),
            &push_and_turn(t + 0.05, &s.paper),
            alpha(&region, &s),
        );
        kin.advance(&omega, 0.1).unwrap();
        phys.advance(&omega, 0.1).unwrap();
    }
    assert_circle(&phys);
    phys.slip_distances()
}

#[test]
fn with_the_rubbers_damping_the_slip_integrals_converge_as_the_step_shrinks() {
    // After each 10 Hz command change the chassis rings on its O-ring patches (43.5 Hz across the
    // wheels, `oring`); backward Euler damps the ringing by ω²h/2 per second, so a lossless patch
    // keeps more of it at every halving of the step and ∫|slip| dt grows with it (it did: +9 % and
    // +10 % per halving on wheel 1 of realistic R closed-loop trial 0, README). With the rubber's
    // loss factor the ringing decays by its own damping and the integrals converge at the first
    // order of the step: each halving changes them by less than 5 %, and by less than the halving
    // before (a first-order error halves; a 1.2 allows the rounding of small differences).
    let loss = mobipulator::plant::physics::ORingParams::default().loss_factor;
    let runs = [5e-4, 2.5e-4, 1.25e-4].map(|dt| slip_integrals_at(dt, loss));
    eprintln!("slip integrals at 0.5, 0.25, 0.125 ms: {runs:?}");
    for (i, ((a, b), c)) in runs[0].iter().zip(&runs[1]).zip(&runs[2]).enumerate() {
        let (a, b, c) = (*a, *b, *c);
        assert!(c > 1e-4, "wheel {i}: {c} m: too little slip to judge");
        let (first, second) = ((b - a).abs() / c, (c - b).abs() / c);
        assert!(
            first < 0.05 && second < 0.05,
            "wheel {i}: {a} → {b} → {c} m"
        );
        assert!(
            second < 1.2 * 0.5 * first.max(1e-3),
            "wheel {i}: {a} → {b} → {c} m"
        );
    }
}

#[test]
fn without_the_rubbers_damping_the_slip_integrals_grow_as_the_step_shrinks() {
    // The same with a lossless patch: the finding that the damping answers, kept as a check that
    // the test above can fail.
    let runs = [5e-4, 2.5e-4, 1.25e-4].map(|dt| slip_integrals_at(dt, 0.0));
    eprintln!("lossless slip integrals at 0.5, 0.25, 0.125 ms: {runs:?}");
    let grew = (0..4).filter(|&i| runs[2][i] > 1.05 * runs[0][i]).count();
    assert!(grew >= 2, "{runs:?}");
}

/// Commands held for 0.1 s each (a camera frame's), a push with a turn that reverses every frame,
/// on `plant`, told that the loop tracks (or not): the steps taken and the end state.
fn framed_push(plant: &mut PhysicsPlant, tracking: bool) -> (u64, PlantState) {
    for k in 0..20 {
        let turn = if k % 2 == 0 { 1.0 } else { -1.0 };
        let omega = [0.5 + 0.2 * turn, 0.5 - 0.2 * turn, 0.5, 0.5];
        plant.set_feedback_tracking(tracking);
        plant.advance(&omega, 0.1).unwrap();
    }
    (plant.stats().steps, plant.state())
}

#[test]
fn the_closed_loops_tracking_bound_applies_only_while_the_loop_tracks() {
    let mut p = PhysicsParams::default();
    p.implicit.escape_step_error_m = 3e-7;
    p.implicit.closed_loop_step_error_m = 1e-5;
    let (tight_steps, tight) = framed_push(&mut physics(&p), false);
    let (loose_steps, loose) = framed_push(&mut physics(&p), true);
    // A bound 33 times looser allows steps about √33 ≈ 5.8 times longer where the error estimate
    // sets them; the command caps and the frames' ends keep some short, so at least twice fewer.
    assert!(
        2 * loose_steps <= tight_steps,
        "{loose_steps} steps tracking, {tight_steps} not"
    );
    // The same motion either way: 2 s of a push at ≈6 mm/s, ends within 0.5 mm (the accuracy
    // target of the step lengths) of each other.
    let d = (loose.paper.position() - tight.paper.position()).norm();
    let r = (loose.robot.position() - tight.robot.position()).norm();
    assert!(d < 0.5e-3 && r < 0.5e-3, "sheet {d} m, robot {r} m apart");
    // Without the loose bound the plant steps as before whatever the loop says.
    p.implicit.closed_loop_step_error_m = 3e-7;
    let (same_steps, _) = framed_push(&mut physics(&p), true);
    assert_eq!(same_steps, tight_steps);
    // The open loop's bound applies where no loop says anything: at 3e-7 m the same steps; at a
    // tighter one more.
    let untold = |p: &PhysicsParams| {
        let mut plant = physics(p);
        for k in 0..20 {
            let turn = if k % 2 == 0 { 1.0 } else { -1.0 };
            plant
                .advance(&[0.5 + 0.2 * turn, 0.5 - 0.2 * turn, 0.5, 0.5], 0.1)
                .unwrap();
        }
        plant.stats().steps
    };
    p.implicit.step_error_m = 3e-7;
    assert_eq!(untold(&p), tight_steps);
    p.implicit.step_error_m = 1e-7;
    assert!(untold(&p) > tight_steps);
}

/// The framed push of [`framed_push`] (told the loop does not track, so under
/// `escape_step_error_m`) under `p`: its solver figures and end state.
fn framed_push_stats(p: &PhysicsParams) -> (mobipulator::plant::physics::PhysicsStats, PlantState) {
    let mut plant = physics(p);
    framed_push(&mut plant, false);
    (plant.stats(), plant.state())
}

#[test]
fn the_near_slip_bound_applies_only_while_a_patch_is_near_its_limit() {
    let mut p = PhysicsParams::default();
    p.implicit.escape_step_error_m = 3e-7;
    // O-rings of μ 0.4 on the sheet: the push's turns take a hand's patch to 0.98 of its limit
    // surface at the most, and only for part of the motion.
    p.ring_on_paper = FrictionPair::new(0.4, 0.32);
    p.implicit.near_slip_step_error_m = None;
    let (plain, plain_end) = framed_push_stats(&p);
    let peak = plain.max_utilisation;
    assert!((0.9..0.99).contains(&peak), "highest utilisation {peak}");
    assert_eq!(plain.step_lengths.near_slip_steps, 0);
    // A threshold above the highest utilisation reached: the steps and the motion of the plain
    // run, to the bit.
    p.implicit.near_slip_step_error_m = Some(3e-8);
    p.implicit.near_slip_utilisation = 0.99;
    let (above, above_end) = framed_push_stats(&p);
    assert_eq!(
        (above.steps, above.step_lengths.near_slip_steps),
        (plain.steps, 0)
    );
    assert_eq!(above_end, plain_end);
    // A near-slip bound looser than the motion's changes nothing either: the tighter one applies.
    p.implicit.near_slip_step_error_m = Some(1e-6);
    p.implicit.near_slip_utilisation = 0.9;
    let (looser, looser_end) = framed_push_stats(&p);
    assert_eq!(
        (looser.steps, looser.step_lengths.near_slip_steps),
        (plain.steps, 0)
    );
    assert_eq!(looser_end, plain_end);
    // Under the threshold of 0.9: a bound ten times tighter than the motion's plans the steps
    // after each step that ends with a patch at 0.9 or more of its limit, and only those, so
    // more steps, some of them under it and most not.
    p.implicit.near_slip_step_error_m = Some(3e-8);
    let (near, near_end) = framed_push_stats(&p);
    let n = near.step_lengths.near_slip_steps;
    assert!(
        near.steps > plain.steps,
        "{} against {} steps",
        near.steps,
        plain.steps
    );
    assert!(
        n > 0 && 2 * n < near.steps,
        "{n} of {} steps near slip",
        near.steps
    );
    // Lower the threshold and more of the motion is near slip.
    p.implicit.near_slip_utilisation = 0.7;
    let (lower, _) = framed_push_stats(&p);
    assert!(
        lower.step_lengths.near_slip_steps > n && lower.steps > near.steps,
        "{lower:?}"
    );
    // The same motion: 2 s of a push, within the steps' accuracy target (0.5 mm) of the plain run.
    let d = (near_end.paper.position() - plain_end.paper.position()).norm();
    let r = (near_end.robot.position() - plain_end.robot.position()).norm();
    assert!(d < 0.5e-3 && r < 0.5e-3, "sheet {d} m, robot {r} m apart");
}
