use mobipulator::model::{Pose2, RobotGeometry, Sheet};
use mobipulator::plant::physics::{PhysicsParams, PhysicsPlant};
use mobipulator::plant::{Plant, PlantState};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let joints = args.iter().any(|a| a == "joints");
    let mut params = PhysicsParams::default();
    if joints {
        params.solver = mobipulator::plant::physics::SolverKind::Joints;
    }
    for a in &args {
        if let Some(v) = a.strip_prefix("rig=") {
            params.friction_rigidity_per_s = v.parse().unwrap();
        }
    }
    let paper = Pose2::new(0.0, 0.0, 0.0);
    let shape = Pose2::new(-Sheet::default().width / 2.0, 0.0, 0.0);
    let initial = PlantState {
        time: 0.0,
        paper,
        robot: paper.compose(&shape),
    };
    let mut phys =
        PhysicsPlant::new(RobotGeometry::default(), Sheet::default(), &params, initial).unwrap();
    for k in 0..200 {
        phys.advance(&[1.0; 4], if k < 30 { 0.001 } else { 0.01 })
            .unwrap();
        if k < 30 {
            let c = phys.wheel_contacts().unwrap();
            println!(
                "{k} slip {:?} F {:?} omega {:?} stats it {}",
                c.map(|c| c.slip_speed),
                c.map(|c| c.friction_force),
                phys.wheel_speeds(),
                phys.stats().iterations_per_step()
            );
        }
    }
    println!("{:?}", phys.slip_distances());
}
