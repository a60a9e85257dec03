//! Dev tool: the chassis's ringing on its O-ring patches after a command step, stepped finely.
//! Prints, every `every` steps, t, the robot's velocity in its own frame (forward, lateral, yaw rate)
//! and each wheel's slip speed. `cargo run --release --example ringing -- DT_S KIND [loss=η]`, KIND
//! `forward` (all wheels 0 → 1 rad/s) or `turn` (feet ±1 rad/s).
use mobipulator::model::{Pose2, RobotGeometry, Sheet};
use mobipulator::plant::physics::{PhysicsParams, PhysicsPlant, StepKind};
use mobipulator::plant::{Plant, PlantState};

#[path = "common/args.rs"]
mod args;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dt: f64 = args::positional(&args, 1, "DT_S", 5e-5)?;
    let kind = args.get(2).map(String::as_str).unwrap_or("forward");
    let mut params = PhysicsParams {
        dt_s: dt,
        ..PhysicsParams::default()
    };
    params.implicit.step = StepKind::Fixed;
    if let Some(v) = args.iter().find_map(|a| a.strip_prefix("loss=")) {
        params.oring.loss_factor = args::parse("loss=", v)?;
    }
    let paper = Pose2::new(0.0, 0.0, 0.0);
    let shape = Pose2::new(-Sheet::default().width / 2.0, 0.0, 0.0);
    let initial = PlantState {
        time: 0.0,
        paper,
        robot: paper.compose(&shape),
    };
    let mut plant =
        PhysicsPlant::new(RobotGeometry::default(), Sheet::default(), &params, initial)?;
    let cmd = match kind {
        "turn" => [0.0, 0.0, -1.0, 1.0],
        "hands" => [1.0, -1.0, 0.0, 0.0],
        _ => [1.0; 4],
    };
    // Settle at rest, then the step.
    plant.advance(&[0.0; 4], 0.05).unwrap();
    let n = (0.1 / dt).round() as usize;
    let every = ((2e-4 / dt).round() as usize).max(1);
    let mut last = plant.state();
    let mut slip = [0.0; 4];
    for k in 0..n {
        plant.advance(&cmd, dt).unwrap();
        let s = plant.state();
        let c = plant.wheel_contacts().unwrap();
        for i in 0..4 {
            slip[i] += c[i].slip_speed * dt;
        }
        if k % every == 0 {
            let th = s.robot.theta;
            let (dx, dy) = (s.robot.x - last.robot.x, s.robot.y - last.robot.y);
            let fwd = (dx * th.cos() + dy * th.sin()) / dt;
            let lat = (-dx * th.sin() + dy * th.cos()) / dt;
            let yaw = (s.robot.theta - last.robot.theta) / dt;
            println!(
                "{:.5} {:+.4e} {:+.4e} {:+.4e} {:.3e} {:.3e} {:.3e} {:.3e}",
                s.time - 0.05,
                fwd,
                lat,
                yaw,
                c[0].slip_speed,
                c[1].slip_speed,
                c[2].slip_speed,
                c[3].slip_speed
            );
        }
        last = s;
    }
    eprintln!("slip integrals {:?} m", slip);
    Ok(())
}
