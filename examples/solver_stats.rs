//! Dev tool: solver figures of one physics trial (default hexagon, or `file=SCENARIO`, trial 0 of
//! seed 1), with overrides: `closed`, `joints`, `ntol=`, `hifric`, `pgs=`, `maxpgs=`, `sub=`, `res=`, `dt=`, `rig=`, `passes=`,
//! `thr=`, `ag=`, `desk=μs,μk`, `thr0`, `nonoise`, `noang`, `nopos`, `nolat`, `period=`, `testrobot`,
//! `nospin`, `rigid`, `shares`, `cord=` (O-ring cross-section, m), `chassis=` (twist stiffness, N/m),
//! `shore=`, `rotor=` (kg·m²), `te=` (s), `fixed` (fixed `dt=` steps), `loss=` (O-ring tan δ),
//! `kp=`, `ki=`, `sheet=` (thickness, m). First
//! argument: simulated seconds (0: the scenario's own). `cargo run --release --example solver_stats 20`.
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run_trial, LoopKind, PlantKind};

#[path = "common/args.rs"]
mod args;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let secs: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let closed = args.iter().any(|a| a == "closed");
    let mut sc = Scenario::builtin_default();
    sc.file.simulation.max_duration_s = secs;
    let sc = Scenario::rebuild(sc)?;
    let mut t = sc.trial(
        PlantKind::Physics,
        if closed {
            LoopKind::Closed
        } else {
            LoopKind::Open
        },
    );
    if let Some(f) = args.iter().find_map(|a| a.strip_prefix("file=")) {
        let tpl = mobipulator::scenario::sampling::Template::load(std::path::Path::new(f))?;
        let (tseed, sc, _) = mobipulator::batch::draw_trial(&tpl, 1, 0);
        let mut sc = sc?;
        if secs > 0.0 {
            sc.file.simulation.max_duration_s = secs;
            sc = Scenario::rebuild(sc)?;
        }
        t = mobipulator::batch::trials::trial_setup(&sc, tseed);
    }
    if args.iter().any(|a| a == "testrobot") {
        let c = mobipulator::model::RobotGeometry::default().c;
        for (i, (radius, yaw_deg)) in [(0.015, -0.5), (-0.01, 0.0), (0.02, 1.0), (-0.015, 0.3)]
            .into_iter()
            .enumerate()
        {
            t.physics.wheels[i].radius_offset_m = radius * c;
            t.physics.wheels[i].axle_yaw_rad = f64::to_radians(yaw_deg);
        }
    }
    for a in &args[1..] {
        if let Some(v) = a.strip_prefix("pgs=") {
            t.physics.joints.pgs_iterations = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("maxpgs=") {
            t.physics.joints.max_pgs_iterations = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("sub=") {
            t.physics.joints.solver_iterations = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("res=") {
            t.physics.joints.solver_residual_m_s = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("dt=") {
            t.physics.dt_s = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("rig=") {
            t.physics.joints.rigidity_per_s = args::parse(a, v)?;
            t.physics.implicit.rigidity_per_s = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("thr=") {
            t.physics.hand_slip_threshold_m_s = args::parse(a, v)?;
        }
        if a == "joints" {
            t.physics.solver = mobipulator::plant::physics::SolverKind::Joints;
        }
        if let Some(v) = a.strip_prefix("ntol=") {
            t.physics.implicit.newton_tolerance_m_s = args::parse(a, v)?;
        }
        if a == "hifric" {
            t.physics.ring_on_paper = mobipulator::plant::physics::FrictionPair::new(1.5, 1.4);
            t.physics.ring_on_desk = mobipulator::plant::physics::FrictionPair::new(1.5, 1.4);
        }
        if a == "nonoise" {
            t.camera.position_noise_std_m = 0.0;
            t.camera.angle_noise_std_rad = 0.0;
        }
        if a == "noang" {
            t.camera.angle_noise_std_rad = 0.0;
        }
        if a == "nopos" {
            t.camera.position_noise_std_m = 0.0;
        }
        if let Some(v) = a.strip_prefix("ag=") {
            t.controller.alpha_gain = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("desk=") {
            let Some((mu_s, mu_k)) = v.split_once(',') else {
                anyhow::bail!("argument `{a}`: give desk=μs,μk");
            };
            t.physics.ring_on_desk = mobipulator::plant::physics::FrictionPair::new(
                args::parse(a, mu_s)?,
                args::parse(a, mu_k)?,
            );
        }
        if a == "thr0" {
            for d in t.physics.drivetrain.iter_mut() {
                d.threshold_torque_nm = 0.0;
            }
        }
        if a == "nolat" {
            t.camera.latency_s = 0.0;
        }
        if let Some(v) = a.strip_prefix("period=") {
            t.camera.period_s = args::parse(a, v)?;
        }
        if a == "fixed" {
            t.physics.implicit.step = mobipulator::plant::physics::StepKind::Fixed;
        }
        if let Some(v) = a.strip_prefix("loss=") {
            t.physics.oring.loss_factor = args::parse(a, v)?;
        }
        if a == "nospin" {
            t.physics.oring.spin_friction = false;
        }
        if a == "rigid" {
            t.physics.oring.tangential = mobipulator::plant::physics::TangentialLaw::Rigid;
        }
        if a == "shares" {
            t.physics.loads.model = mobipulator::plant::physics::LoadModel::FixedShares;
        }
        if let Some(v) = a.strip_prefix("cord=") {
            t.physics.oring.cross_section_m = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("chassis=") {
            t.physics.loads.chassis_twist_stiffness_n_per_m = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("shore=") {
            t.physics.oring.shore_a_hardness = args::parse(a, v)?;
        }
        if let Some(v) = a.strip_prefix("sheet=") {
            t.physics.loads.sheet_thickness_m = args::parse(a, v)?;
        }
        for d in t.physics.drivetrain.iter_mut() {
            if let Some(v) = a.strip_prefix("rotor=") {
                d.rotor_inertia_kg_m2 = args::parse(a, v)?;
            }
            if let Some(v) = a.strip_prefix("te=") {
                d.electrical_time_constant_s = args::parse(a, v)?;
            }
            if let Some(v) = a.strip_prefix("kp=") {
                d.servo_gain_v_s_per_rad = args::parse(a, v)?;
            }
            if let Some(v) = a.strip_prefix("ki=") {
                d.servo_integral_gain_v_per_rad = args::parse(a, v)?;
            }
        }
        if let Some(v) = a.strip_prefix("passes=") {
            t.physics.joints.resolve_passes = args::parse(a, v)?;
        }
    }
    let start = std::time::Instant::now();
    let mut rows = Vec::new();
    let r = run_trial(&t, |row| rows.push(row))?;
    if let Some(f) = args.iter().find_map(|a| a.strip_prefix("csv=")) {
        std::fs::write(f, mobipulator::files::csv_bytes(&rows)?)?;
    }
    let wall = start.elapsed().as_secs_f64();
    let s = r.physics_stats.unwrap_or_default();
    println!(
        "wall {wall:.2} s for {secs} s; {:.1} us/step",
        1e6 * wall / s.steps.max(1) as f64
    );
    println!("{s:#?}");
    let m = &r.metrics;
    println!("slip {:?}", m.slip_distance_m);
    println!(
        "dev {:.5} m {:.3} deg; ideal dev {:?}; loss {:?}",
        m.max_position_deviation_m,
        m.max_angle_deviation_rad.to_degrees(),
        m.max_ideal_deviation_m,
        m.first_loss
    );
    println!(
        "goal {:.5} m {:.3} deg; outcome {:?}",
        m.goal_position_error_m,
        m.goal_angle_error_rad.to_degrees(),
        m.outcome
    );
    Ok(())
}
