//! What sets the open-loop heading loss of the perfect robot (no tolerances), one element of the
//! contact changed at a time: the §6 hexagon (six 60° turns; loss per turn) and the §6.3 switching
//! point R (one −86° turn with its bracket repetitions; loss over the motion), each replayed open
//! loop on the physics plant. Each row also gives the hands' and the feet's slip (∫ slip speed dt,
//! creep included) and whether dual-differential drive was kept.
//!
//! `cargo run --release --example turn_elements` (about a minute on 2 cores).

use mobipulator::plant::physics::{FrictionPair, LoadModel, PhysicsParams, TangentialLaw};
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run_trial, LoopKind, PlantKind};
use rayon::prelude::*;

type Change = fn(&mut PhysicsParams);

fn scale(p: &mut FrictionPair, k: f64) {
    *p = FrictionPair::new(p.mu_static * k, p.mu_kinetic * k);
}

fn main() {
    let elements: Vec<(&str, Change)> = vec![
        (
            "the default (Hertz patch, Mindlin K, spin friction, chassis loads)",
            |_| {},
        ),
        ("rigid tangential law (no creep)", |p| {
            p.oring.tangential = TangentialLaw::Rigid
        }),
        ("no spin friction", |p| p.oring.spin_friction = false),
        ("fixed 25 % loads", |p| {
            p.loads.model = LoadModel::FixedShares
        }),
        ("Shore A 90 (K × 2.4)", |p| p.oring.shore_a_hardness = 90.0),
        ("Shore A 50 (K × 0.58)", |p| {
            p.oring.shore_a_hardness = 50.0
        }),
        (
            "Shore A 90, 2.62 mm cord (the stiffest standard O-ring)",
            |p| {
                p.oring.shore_a_hardness = 90.0;
                p.oring.cross_section_m = 2.62e-3;
            },
        ),
        ("sheet on desk μ × 0.5 (half the drag)", |p| {
            scale(&mut p.paper_on_desk, 0.5)
        }),
        ("sheet on desk μ × 1.4", |p| {
            scale(&mut p.paper_on_desk, 1.4)
        }),
        ("O-rings μ × 1.4 (paper and desk)", |p| {
            scale(&mut p.ring_on_paper, 1.4);
            scale(&mut p.ring_on_desk, 1.4);
        }),
        ("robot mass × 2 (0.6 kg)", |p| p.robot_mass_kg *= 2.0),
    ];
    let r = Scenario::load(std::path::Path::new("scenarios/switch_r.toml"))
        .expect("scenarios/switch_r.toml loads");
    let hexagon = Scenario::builtin_default();
    let paths = [(&hexagon, 6.0), (&r, 1.0)];
    let cells: Vec<(usize, usize)> = (0..elements.len())
        .flat_map(|e| (0..paths.len()).map(move |k| (e, k)))
        .collect();
    let out: Vec<String> = cells
        .par_iter()
        .map(|&(e, k)| {
            let (sc, turns) = paths[k];
            let mut t = sc.trial(PlantKind::Physics, LoopKind::Open);
            (elements[e].1)(&mut t.physics);
            let m = run_trial(&t, |_| {}).expect("a valid trial").metrics;
            let s = m.slip_distance_m;
            format!(
                "{:.2}° ({:.1} cm; hands {:.1}/{:.1} mm, feet {:.1}/{:.1} mm{})",
                m.goal_angle_error_rad.to_degrees() / turns,
                100.0 * m.goal_position_error_m,
                1e3 * s[0],
                1e3 * s[1],
                1e3 * s[2],
                1e3 * s[3],
                if m.first_loss.is_none() {
                    ""
                } else {
                    ", drive lost"
                }
            )
        })
        .collect();
    println!("| element changed | hexagon: heading lost per 60° turn | R: heading lost over the −86° turn |");
    println!("|---|---|---|");
    for (e, (name, _)) in elements.iter().enumerate() {
        println!(
            "| {name} | {} | {} |",
            out[e * paths.len()],
            out[e * paths.len() + 1]
        );
    }
}
