//! K of §6.2 on the ideal model: the sheet started off its path by e₀ is servoed back as
//! e₀·exp(−K·t) — the commanded ẋ_P* = x'_P·β + K·(x_P(s) − x̂_P) applied by the exact plant, with the
//! controller's wheel speeds taken at every instant from the plant's own state (`sim::run`).

use mobipulator::model::{Kinematics, Pose2};
use mobipulator::plant::{KinematicPlant, Plant};
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run, TrajectoryRow};

/// The default hexagon's first 4 s with the sheet started `offset` (m, m, rad) off its path's start
/// and gain `k` (1/s) on every axis.
fn offset_run(offset: Pose2, k: f64) -> Vec<TrajectoryRow> {
    let step = 0.005;
    let text =
        format!("[controller]\nfeedback_gain = [{k:?}, {k:?}, {k:?}]\n[simulation]\nkinematic_step_s = {step}\n");
    let sc = Scenario::from_toml(&text, "k.toml", "k").unwrap();
    let start = sc.kinematic_plant().state();
    let paper = Pose2::new(
        start.paper.x + offset.x,
        start.paper.y + offset.y,
        start.paper.theta + offset.theta,
    );
    let mut plant = KinematicPlant::new(Kinematics::new(sc.file.robot), paper, start.shape(), step);
    let mut rows = Vec::new();
    run(&mut sc.controller(), &mut plant, &sc.region(), 4.0, |r| {
        rows.push(r)
    });
    rows
}

#[test]
fn the_sheet_returns_to_its_path_at_the_rate_k() {
    // 3 mm across the first straight and 0.5° of heading: small against H, so the shape servo and
    // the region do not come into it.
    let offset = Pose2::new(0.0, 0.003, 0.5f64.to_radians());
    for k in [1.0, 2.0] {
        let rows = offset_run(offset, k);
        assert!(rows.len() > 60, "{}", rows.len());
        let mut worst = 0.0f64;
        for r in rows.iter().filter(|r| r.t > 0.0) {
            let decay = (-k * r.t).exp();
            let (ey, eth) = (r.y_p - r.y_p_target, r.theta_p - r.theta_p_target);
            // The error against the closed form, relative to the starting error.
            worst = worst
                .max((ey - offset.y * decay).abs() / offset.y)
                .max((eth - offset.theta * decay).abs() / offset.theta);
            assert!(
                (r.x_p - r.x_p_target).abs() < 1e-3 * offset.y + 1e-9,
                "t = {}: along-path error {} m",
                r.t,
                r.x_p - r.x_p_target
            );
        }
        eprintln!("K = {k}/s: the errors follow e0·exp(−Kt) to {worst:.2e} of e0");
        // Measured 1.5e-12 and 2.5e-11: the exact plant realises ẋ_P*, and RK4 at 5 ms integrates
        // ė = −K·e to far below this.
        assert!(worst < 1e-9, "K = {k}: {worst}");
    }
}
