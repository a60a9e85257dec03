//! What a wheel stands on: `paper`, `desk`, or `edge` for a patch across the sheet's edge. The ideal
//! plant labels by the model's patch (the 4 × 4 mm rectangle the controller's region H keeps on or
//! off the sheet); the physics plant by the O-ring's Hertz ellipse under the wheel's load.

use mobipulator::model::{Pose2, RobotGeometry, Sheet};
use mobipulator::plant::kinematic::wheel_surfaces;
use mobipulator::plant::physics::{oring, PhysicsParams};
use mobipulator::plant::{PhysicsPlant, Plant, PlantState, Surface};

/// The label of a patch whose support half-width across the sheet's −x edge is `rho` (m), its
/// centre `d` (m) inside that edge; `None` within 2 % of `rho` of a change of label (the physics
/// plant measures its patch at the load of the step before, which differs by a fraction of a
/// percent).
fn across_the_edge(d: f64, rho: f64) -> Option<Surface> {
    if (d.abs() - rho).abs() < 0.02 * rho {
        None
    } else if d >= rho {
        Some(Surface::Paper)
    } else if d <= -rho {
        Some(Surface::Desk)
    } else {
        Some(Surface::Edge)
    }
}

#[test]
fn each_plant_labels_wheels_by_its_own_patch_across_the_edge() {
    let (g, sheet) = (RobotGeometry::default(), Sheet::default());
    let params = PhysicsParams::default();
    let paper = Pose2::new(0.0, 0.0, 0.0);
    // The robot straddling the sheet's −x edge, moved along x in 0.25 mm steps so that first the
    // feet and then the hands cross the edge, turned a little so that the patches cross it obliquely.
    let edge = -0.5 * sheet.width;
    let heading: f64 = 0.2;
    let wheels = [(g.a, g.b), (g.a, -g.b), (-g.a, g.b), (-g.a, -g.b)];
    let (mut seen_ideal, mut seen_physics) = (Vec::new(), Vec::new());
    let (mut compared, mut edges) = (0, 0);
    for k in 0..=400 {
        let shape = Pose2::new(edge - 0.05 + 0.00025 * k as f64, 0.01, heading);
        let ideal = wheel_surfaces(&g, &sheet, &shape);
        let state = PlantState {
            time: 0.0,
            paper,
            robot: paper.compose(&shape),
        };
        let mut plant = PhysicsPlant::new(g, sheet, &params, state).unwrap();
        // One 1 ms step at rest: the contacts are resolved, the bodies barely move (µm).
        plant.advance(&[0.0; 4], params.dt_s).unwrap();
        let contacts = plant.wheel_contacts().unwrap();
        for (i, &(x, y)) in wheels.iter().enumerate() {
            // The wheel's centre in the paper frame (the sheet's pose is the identity) and its
            // distance inside the −x edge.
            let d = shape.x + heading.cos() * x - heading.sin() * y - edge;
            // The model's square patch across the edge: its support half-width along x.
            let square = g.patch_half_length * heading.cos().abs()
                + g.patch_half_width * heading.sin().abs();
            if let Some(expected) = across_the_edge(d, square) {
                assert_eq!(
                    ideal[i],
                    expected,
                    "ideal, wheel {}, x_R = {:.5}",
                    i + 1,
                    shape.x
                );
            }
            // The Hertz ellipse under the wheel's load, rolling along the robot's heading.
            let hertz = oring::hertz_patch(
                params.oring.shore_a_hardness,
                params.oring.cross_section_m,
                g.c,
                contacts[i].normal_force,
            );
            let rho =
                (hertz.half_length_m * heading.cos()).hypot(hertz.half_width_m * heading.sin());
            if let Some(expected) = across_the_edge(d, rho) {
                assert_eq!(
                    contacts[i].surface,
                    expected,
                    "physics, wheel {}, x_R = {:.5}, {d:.5} m inside the edge, ρ = {rho:.3e} m",
                    i + 1,
                    shape.x
                );
                compared += 1;
                edges += (expected == Surface::Edge) as usize;
            }
        }
        seen_ideal.extend(ideal.map(|s| s.label()));
        seen_physics.extend(contacts.map(|c| c.surface.label()));
    }
    // The sweep went through every label, edge included, on both plants (so the comparison covered
    // them), and the Hertz ellipse is on the edge over a shorter stretch than the 4 × 4 mm square.
    for seen in [&mut seen_ideal, &mut seen_physics] {
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 3, "{seen:?}");
    }
    assert!(compared > 1500 && edges > 0, "{compared} {edges}");
    let straddling = wheel_surfaces(&g, &sheet, &Pose2::new(edge - g.a, 0.0, 0.0));
    assert_eq!(straddling[0], Surface::Edge, "a hand centred on the edge");
}
