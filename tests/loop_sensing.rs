//! The camera in the loops: noise only on measurements, seeds that reproduce, and the closed loop on
//! the ideal plant.

use mobipulator::scenario::Scenario;
use mobipulator::sim::TrajectoryRow;
use mobipulator::sim::{run_trial, LoopKind, PlantKind, TrialSetup};

fn rows(setup: &TrialSetup) -> Vec<TrajectoryRow> {
    let mut out = Vec::new();
    run_trial(setup, |r| out.push(r)).unwrap();
    out
}

fn short_hexagon(seconds: f64) -> Scenario {
    let mut sc = Scenario::builtin_default();
    sc.file.simulation.max_duration_s = seconds;
    Scenario::rebuild(sc).unwrap()
}

#[test]
fn camera_noise_never_reaches_the_plant_in_open_loop() {
    let sc = short_hexagon(3.0);
    let mut quiet = sc.trial(PlantKind::Physics, LoopKind::Open);
    quiet.camera.position_noise_std_m = 0.0;
    quiet.camera.angle_noise_std_rad = 0.0;
    let mut noisy = quiet.clone();
    noisy.camera.position_noise_std_m = 0.01;
    noisy.camera.angle_noise_std_rad = 0.1;
    let (a, b) = (rows(&quiet), rows(&noisy));
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 20);
    for (x, y) in a.iter().zip(&b) {
        // The true poses are bit-identical: the camera only logs.
        assert_eq!(
            (x.t, x.x_p, x.y_p, x.theta_p, x.x_r),
            (y.t, y.x_p, y.y_p, y.theta_p, y.x_r)
        );
        // Without noise the camera reports the truth of 50 ms ago: at 1.2 cm/s, 0.6 mm behind.
        assert!((x.x_p_meas - x.x_p).abs() < 1e-3, "{x:?}");
    }
    // With noise the measurements differ from the truth by about the noise.
    let spread = b
        .iter()
        .map(|r| (r.x_p_meas - r.x_p).abs())
        .fold(0.0, f64::max);
    assert!(spread > 0.005, "{spread}");
}

#[test]
fn a_seed_reproduces_a_closed_loop_run_and_another_seed_does_not() {
    let sc = short_hexagon(3.0);
    let setup = sc.trial(PlantKind::Kinematic, LoopKind::Closed);
    let (a, b) = (rows(&setup), rows(&setup));
    assert_eq!(a, b);
    let mut other = setup.clone();
    other.camera.seed += 1;
    let c = rows(&other);
    assert_ne!(a.last().unwrap().x_p, c.last().unwrap().x_p);
}

#[test]
fn closed_loop_on_the_ideal_plant_follows_the_hexagon() {
    let sc = Scenario::builtin_default();
    let mut setup = sc.trial(PlantKind::Kinematic, LoopKind::Closed);
    setup.camera.position_noise_std_m = 0.0;
    setup.camera.angle_noise_std_rad = 0.0;
    let r = run_trial(&setup, |_| {}).unwrap();
    let m = &r.metrics;
    eprintln!("ideal plant, closed loop without noise: {m:#?}");
    assert!(m.success, "{:?}", m.outcome);
    // Holding ω for a 0.1 s frame (plus 0.05 s latency) on a 1.2 cm/s path, and running on past a
    // corner until the next frame, costs about a frame of path: 1.2 mm. Allow 3 mm and 1°.
    assert!(
        m.max_position_deviation_m < 3e-3,
        "{}",
        m.max_position_deviation_m
    );
    assert!(
        m.max_angle_deviation_rad < 1f64.to_radians(),
        "{}",
        m.max_angle_deviation_rad
    );
    // One controller step per frame: 180 s at 10 Hz (plus the steps at the path's corners).
    assert!(
        (m.controller_steps as f64 - 1800.0).abs() < 20.0,
        "{}",
        m.controller_steps
    );
    assert!(m.first_loss.is_none(), "{:?}", m.first_loss);
}

#[test]
fn open_loop_on_the_ideal_plant_reproduces_the_simulator() {
    let sc = Scenario::builtin_default();
    let r = run_trial(&sc.trial(PlantKind::Kinematic, LoopKind::Open), |_| {}).unwrap();
    let m = &r.metrics;
    // The replay holds the mean of the law over each 5 ms piece: the wheels turn through the
    // simulator's angles to second order, 1e-6 m over the path.
    assert!(m.max_ideal_deviation_m.unwrap() < 1e-5, "{m:?}");
    assert!(m.goal_position_error_m < 1e-5, "{m:?}");
}

/// A 10 cm move that meets a switching point, on the ideal plant with an exact camera (no noise) of
/// latency `latency_s`, its frames predicted over the latency or not.
fn exact_camera_move(latency_s: f64, predict: bool) -> Vec<TrajectoryRow> {
    let text = format!(
        "name = \"lat\"\n[path]\nkind = \"waypoints\"\nwaypoints = [[0, 0, 0], [0, 0.1, 0]]\n\
         [camera]\nposition_noise_std_m = 0\nangle_noise_std_rad = 0\nlatency_s = {latency_s}\n\
         predict_latency = {predict}\n"
    );
    let sc = Scenario::from_toml(&text, "lat.toml", "lat").unwrap();
    rows(&sc.trial(PlantKind::Kinematic, LoopKind::Closed))
}

#[test]
fn frames_predicted_over_the_latency_give_the_loop_without_latency_on_the_ideal_plant() {
    // With the controller's model exact (the ideal plant) and no noise, a frame carried over its
    // 50 ms by the commanded wheel speeds is the state at its delivery: the loop runs as with no
    // latency at all, to RK4's rounding (measured 1.6e-14 m), switching point and escape included.
    let none = exact_camera_move(0.0, false);
    let predicted = exact_camera_move(0.05, true);
    assert_eq!(none.len(), predicted.len());
    let mut worst = 0.0f64;
    for (a, b) in none.iter().zip(&predicted) {
        assert!((a.t - b.t).abs() < 1e-9, "{} vs {}", a.t, b.t);
        for (x, y) in [
            (a.x_p, b.x_p),
            (a.y_p, b.y_p),
            (a.theta_p, b.theta_p),
            (a.x_r, b.x_r),
            (a.y_r, b.y_r),
            (a.theta_r, b.theta_r),
        ] {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(worst < 1e-9, "the two loops part by {worst}");
    // Without the prediction the 50 ms old frames make another run (measured: the escape takes
    // a hand off the sheet at 4.9 s).
    let late = exact_camera_move(0.05, false);
    let parted = late
        .iter()
        .zip(&none)
        .map(|(a, b)| (a.x_r - b.x_r).abs().max((a.y_r - b.y_r).abs()))
        .fold(0.0f64, f64::max);
    assert!(parted > 1e-4, "{parted}");
}
