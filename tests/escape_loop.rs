//! The two escape variants of the closed loop at switching point R (README, *What the 1.4 cm is*):
//!
//! - `escape_feedback = false` holds §6.2's correction while a switching point is escaped: the
//!   sheet's error against x_P(s) then grows over the repetitions (the creep's drift, uncorrected),
//!   and the loop takes it back once tracking resumes;
//! - `escape_from_model = true` places a repetition from the model's prediction when the noisy
//!   measured shape admits none, so camera noise no longer gives switching points up.

use mobipulator::scenario::Scenario;
use mobipulator::sim::{run_trial, LoopKind, Outcome, PlantKind, TrialResult};

/// `switch_r.toml` (the perfect robot) in closed loop under the paper's §5.3 motion, K = 1 /s, with
/// `extra` added to its `[controller]` and `camera` as its `[camera]`.
fn switch_r(extra: &str, camera: &str) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/switch_r.toml");
    let text = std::fs::read_to_string(&path).expect("scenarios/switch_r.toml");
    let text = format!(
        "{text}\n[controller]\nswitching_policy = \"paper\"\nfeedback_gain = [1.0, 1.0, 1.0]\n{extra}\n\
         [camera]\n{camera}\n"
    );
    Scenario::from_toml(&text, &path.display().to_string(), "switch_r").expect("a valid scenario")
}

fn run(sc: &Scenario, plant: PlantKind, seed: u64) -> TrialResult {
    let mut t = sc.trial(plant, LoopKind::Closed);
    t.camera.seed = seed;
    run_trial(&t, |_| {}).expect("a valid trial")
}

const NO_NOISE: &str = "position_noise_std_m = 0.0\nangle_noise_std_rad = 0.0";

#[test]
fn holding_the_correction_during_escapes_leaves_the_motions_error_for_tracking_to_take_back() {
    let on = run(&switch_r("", NO_NOISE), PlantKind::Physics, 0).metrics;
    let held = run(
        &switch_r("escape_feedback = false", NO_NOISE),
        PlantKind::Physics,
        0,
    )
    .metrics;
    for m in [&on, &held] {
        assert!(m.success, "{:?}", m.outcome);
        assert!(m.bracket_repetitions > 0);
    }
    let (e_on, e_held) = (
        on.escape_position_error_m.unwrap(),
        held.escape_position_error_m.unwrap(),
    );
    // Measured: 1.5 mm with the correction on, 7.4 mm held (9 repetitions of ≈ +0.7 mm), 1.9 mm at
    // the end. Three times and 4 mm leave room for plant changes; a correction that still acts
    // during the escape gives the first figure.
    assert!(
        e_held > 3.0 * e_on && e_held > 0.004,
        "escape error {e_held} m held, {e_on} m with the correction on"
    );
    // Tracking after the last escape takes the error back (§6.3: "can be easily corrected for").
    assert!(
        held.goal_position_error_m < 0.5 * e_held,
        "{} m at the end, {e_held} m where the escape completed",
        held.goal_position_error_m
    );
}

#[test]
fn placing_from_the_model_keeps_camera_noise_from_giving_switching_points_up() {
    let noisy = "position_noise_std_m = 0.003\nangle_noise_std_rad = 0.003";
    let (plain, placed) = (
        switch_r("", noisy),
        switch_r("escape_from_model = true", noisy),
    );
    let stuck = |sc: &Scenario| {
        (0..8)
            .filter(|&seed| {
                matches!(
                    run(sc, PlantKind::Kinematic, seed).metrics.outcome,
                    Outcome::Stuck(_)
                )
            })
            .count()
    };
    let (a, b) = (stuck(&plain), stuck(&placed));
    // Measured: 8 of 8 given up from the measured shape, none placed from the model (σ 3 mm on the
    // controller's own model, so nothing but the noise stops an escape).
    assert!(
        a >= 6 && b <= 1,
        "given up: {a} of 8 from the measured shape, {b} of 8 placed from the model"
    );
}
