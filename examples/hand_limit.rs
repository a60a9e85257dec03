//! Where the implicit and the joint solver part near the hands' friction limit: the push-and-turn
//! replay of `tests/physics_plant.rs` (its first second) with rigid point contacts, printing each
//! hand's normal load, traction and utilisation, and the sheet's travel, on both solvers.
//!
//! `cargo run --release --example hand_limit [MU_STATIC MU_KINETIC]` (default 0.4 0.3).

use mobipulator::model::{Kinematics, Pose2, Region, RobotGeometry, Sheet};
use mobipulator::plant::physics::{
    FrictionPair, PhysicsParams, PhysicsPlant, SolverKind, TangentialLaw,
};
use mobipulator::plant::{KinematicPlant, Plant, PlantState};
use nalgebra::Vector3;

const PERIOD: f64 = 0.01;

fn envelope(t: f64, t_end: f64, ramp: f64) -> f64 {
    let s = |x: f64| 0.5 - 0.5 * (std::f64::consts::PI * x.clamp(0.0, 1.0)).cos();
    s(t / ramp) * s((t_end - t) / ramp)
}

#[path = "common/args.rs"]
mod args;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mu_s, mu_k) = match &args[..] {
        [s, k] => (args::parse("MU_STATIC", s)?, args::parse("MU_KINETIC", k)?),
        [] => (0.4, 0.3),
        _ => anyhow::bail!("give both MU_STATIC and MU_KINETIC, or neither (got {args:?})"),
    };
    let geometry = RobotGeometry::default();
    let sheet = Sheet::default();
    let paper = Pose2::new(0.0, 0.0, 0.0);
    let shape = Pose2::new(-sheet.width / 2.0, 0.0, 0.0);
    let mut base = PhysicsParams::default();
    base.oring.spin_friction = false;
    base.oring.tangential = TangentialLaw::Rigid;
    base.ring_on_paper = FrictionPair::new(mu_s, mu_k);
    let mut joints = PhysicsParams {
        solver: SolverKind::Joints,
        ..base.clone()
    };
    let env = |k: &str| -> anyhow::Result<Option<f64>> {
        std::env::var(k)
            .ok()
            .map(|v| args::parse::<f64>(k, &v))
            .transpose()
    };
    if let Some(v) = env("PGS")? {
        joints.joints.pgs_iterations = v as usize;
        joints.joints.max_pgs_iterations = joints.joints.max_pgs_iterations.max(v as usize);
    }
    if let Some(v) = env("RESIDUAL")? {
        joints.joints.solver_residual_m_s = v;
    }
    if let Some(v) = env("PASSES")? {
        joints.joints.resolve_passes = v as usize;
    }
    if let Some(v) = env("RIGIDITY")? {
        joints.joints.rigidity_per_s = v;
    }
    let initial = PlantState {
        time: 0.0,
        paper,
        robot: paper.compose(&shape),
    };
    let mut plants = [&base, &joints]
        .map(|p| PhysicsPlant::new(geometry, sheet, p, initial).expect("a valid plant"));
    let mut kin = KinematicPlant::new(Kinematics::new(geometry), paper, shape, 1e-3);
    let k = Kinematics::new(geometry);
    let region = Region::new(geometry, sheet);
    println!("t_s solver hand N1 F1 u1 N2 F2 u2 sheet_x_mm");
    let fine_from = env("FINE")?.unwrap_or(0.18);
    let window = env("WINDOW")?.unwrap_or(0.08);
    for i in 0..1000 {
        let t = i as f64 * PERIOD;
        let s = kin.state();
        let tm = t + 0.5 * PERIOD;
        let xdot = if tm < 5.0 {
            Vector3::new(0.01, 0.0, 0.0) * envelope(tm, 5.0, 1.0)
        } else {
            // Turning about the sheet's material point under the hands' start.
            let q = nalgebra::Vector2::new(-sheet.width / 2.0 + geometry.a, 0.0);
            let rate = 0.15 * envelope(tm - 5.0, 5.0, 1.0);
            let lever = s.paper.position() - s.paper.transform_point(q);
            Vector3::new(-rate * lever.y, rate * lever.x, rate)
        };
        let seg = region.segment(&s.shape()).expect("inside H");
        let omega = k.wheel_speeds(s.paper.theta, &s.shape(), &xdot, 4.0 / geometry.c * seg.d());
        kin.advance(&omega, PERIOD).unwrap();
        for (name, p) in ["implicit", "joints"].iter().zip(plants.iter_mut()) {
            let fine = (0.0..window).contains(&(t - fine_from));
            for j in 0..if fine { 10 } else { 1 } {
                p.advance(&omega, if fine { PERIOD / 10.0 } else { PERIOD })
                    .unwrap();
                if fine || (i % 50 == 49 && j == 0) {
                    let c = p.wheel_contacts().unwrap();
                    println!(
                        "{:.3} {name} {:.4} {:.4} {:.4} {:.4} {:.4} {:.4} {:.4}",
                        p.state().time,
                        c[0].normal_force,
                        c[0].friction_force,
                        c[0].utilisation,
                        c[1].normal_force,
                        c[1].friction_force,
                        c[1].utilisation,
                        p.state().paper.x * 1e3
                    );
                }
            }
        }
    }
    Ok(())
}
