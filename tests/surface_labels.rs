//! Both plants label what a wheel stands on alike: `paper`, `desk`, or `edge` for a patch across the
//! sheet's edge.

use mobipulator::model::{Pose2, RobotGeometry, Sheet};
use mobipulator::plant::kinematic::wheel_surfaces;
use mobipulator::plant::physics::PhysicsParams;
use mobipulator::plant::{PhysicsPlant, Plant, PlantState, Surface};

#[test]
fn the_ideal_plant_labels_wheels_as_the_physics_plant_does_across_the_edge() {
    let (g, sheet) = (RobotGeometry::default(), Sheet::default());
    let params = PhysicsParams::default();
    let paper = Pose2::new(0.0, 0.0, 0.0);
    // The robot straddling the sheet's −x edge, moved along x in 0.5 mm steps so that first the feet
    // and then the hands cross the edge, turned a little so that the patches cross it obliquely.
    let edge = -0.5 * sheet.width;
    let mut seen = std::collections::BTreeSet::new();
    for k in 0..=100 {
        let shape = Pose2::new(edge - 0.05 + 0.001 * k as f64, 0.01, 0.2);
        let ideal = wheel_surfaces(&g, &sheet, &shape);
        let state = PlantState {
            time: 0.0,
            paper,
            robot: paper.compose(&shape),
        };
        let mut plant = PhysicsPlant::new(g, sheet, &params, state).unwrap();
        // One 1 ms step at rest: the contacts are resolved, the bodies barely move (µm).
        plant.advance(&[0.0; 4], params.dt_s).unwrap();
        let physics = plant.wheel_contacts().unwrap().map(|c| c.surface);
        assert_eq!(ideal, physics, "x_R = {:.4}", shape.x);
        seen.extend(ideal.map(|s| s.label()));
    }
    // The sweep went through every label, edge included (so the comparison covered it).
    assert_eq!(seen.len(), 3, "{seen:?}");
    let straddling = wheel_surfaces(&g, &sheet, &Pose2::new(edge - g.a, 0.0, 0.0));
    assert_eq!(straddling[0], Surface::Edge, "a hand centred on the edge");
}
