//! The joint step solver, an independent check of the implicit one: each contact of the scene is a
//! rapier joint ([`CoulombContact`]) whose rolling row carries the drivetrain's affine law in the mode
//! guessed for the step; rapier's PGS solves them, and the step is re-solved until Coulomb's law and
//! the modes hold (`friction::solve_step`).
//!
//! It has from the scene what the implicit solver has: the chassis loads (each contact's normal
//! force), the split of a wheel's load between sheet and desk by its Hertz ellipse (and so the
//! surface labels), and each contact's own friction pair (O-ring on paper, O-ring on desk, paper on
//! desk; static below `stick_speed_m_s`, kinetic above). It lacks, whatever `[physics.oring]` says:
//!
//! * spin friction: a patch is a point and nothing resists its yawing on the surface, so there is no
//!   combined limit surface either (the friction circle is the whole limit; rapier clamps each motor
//!   axis on its own and has no coupling between a force and a torque limit);
//! * the brush compliance: a contact sticks rigidly (up to rapier's softness,
//!   `joints.rigidity_per_s`), then slides, so there is no creep below the limit and no deflection
//!   carried from step to step;
//! * the motor's electrical lag: its drivetrain is the closed-form torque-limited servo of
//!   `drivetrain`, whose row law rapier's velocity motor on the rolling axis can carry.
//!
//! Compare it with the implicit solver with `oring.spin_friction = false` and
//! `oring.tangential = "rigid"`, the same point-contact law.
//!
//! State it owns: the joints and their friction frames, each drivetrain's mode and effective command.
//! Parameters: `[physics.joints]`.
//!
//! Not here: the scene and its contact list (`scene`), the implicit solver (`implicit_solver`).

use nalgebra::Vector2;

use super::drivetrain::{Mode, RowLaw};
use super::friction::{solve_step, Aim, CoulombContact, FrictionConfig, Phase, SolveSettings};
use super::params::{JointParams, PhysicsParams};
use super::plant::PhysicsStats;
use super::scene::{Scene, SceneContact, Site};
use super::solver::StepSolver;

/// Indices into the joint list: wheels on the sheet, wheels on the desk, the sheet under each wheel,
/// the sheet's weight points.
const ON_PAPER: usize = 0;
const ON_DESK: usize = 4;
const UNDER_WHEEL: usize = 8;
const WEIGHT: usize = 12;

/// Splits a wheel's row law over a contact that carries `fraction` of its load: in parallel, the
/// contacts share the rim, so each gets the compliance 1/(D·fraction) (exact when the forces split as
/// the loads do).
fn share(law: RowLaw, fraction: f64) -> RowLaw {
    RowLaw {
        target_m_s: law.target_m_s,
        damping: law.damping.map(|d| d * fraction),
    }
}

/// The place of a scene contact in the joint list.
fn index(site: Site) -> usize {
    match site {
        Site::Wheel { wheel, side: 0, .. } => ON_PAPER + wheel,
        Site::Wheel { wheel, .. } => ON_DESK + wheel,
        Site::UnderWheel(i) => UNDER_WHEEL + i,
        Site::Weight(k) => WEIGHT + k,
    }
}

/// The joint solver. See the module doc.
pub(crate) struct JointSolver {
    params: JointParams,
    config: FrictionConfig,
    /// One joint per scene contact, in the order of [`index`].
    contacts: Vec<CoulombContact>,
    /// The scene's contacts of the current step (a reused buffer).
    list: Vec<SceneContact>,
    /// Drivetrain mode assumed by the current solve, per wheel.
    modes: [Mode; 4],
    /// The command each drivetrain law sees this step, integral folded in (rad/s).
    effective: [f64; 4],
}

impl JointSolver {
    /// The solver with one joint per contact of `scene`, inserted into its world.
    pub(crate) fn new(scene: &mut Scene, params: &PhysicsParams) -> Self {
        let (desk, paper, chassis) = (scene.desk, scene.paper, scene.chassis);
        let joints = &mut scene.world.impulse_joints;
        let mut contacts = Vec::new();
        for _ in 0..4 {
            contacts.push(CoulombContact::new(joints, paper, chassis));
        }
        for _ in 0..4 {
            contacts.push(CoulombContact::new(joints, desk, chassis));
        }
        for _ in 0..4 + scene.weight_points.len() {
            contacts.push(CoulombContact::new(joints, desk, paper));
        }
        let j = &params.joints;
        Self {
            params: *j,
            config: FrictionConfig {
                stick_speed_m_s: params.stick_speed_m_s,
                rigidity_per_s: j.rigidity_per_s,
                slip_force_tolerance_n: j.slip_force_tolerance_n,
                restick_on_reversal: j.restick_on_reversal,
            },
            contacts,
            list: Vec::new(),
            modes: [Mode::Stuck; 4],
            effective: [0.0; 4],
        }
    }

    /// Sets every joint for this step from the scene's contact list.
    fn prepare_contacts(&mut self, scene: &mut Scene, h: f64) {
        scene.contacts(&mut self.list);
        let axes: [Vector2<f64>; 4] = std::array::from_fn(|i| scene.roll_dir(&scene.wheels[i]));
        let laws: [RowLaw; 4] = std::array::from_fn(|i| {
            let w = &scene.wheels[i];
            w.drive
                .row_law(self.modes[i], w.omega, self.effective[i], h)
        });
        let (bodies, joints) = (&scene.world.bodies, &mut scene.world.impulse_joints);
        for c in &self.list {
            let aim = match c.site {
                Site::Wheel {
                    wheel: i, fraction, ..
                } => Aim::Wheel {
                    axis: axes[i],
                    rolling_m_s: scene.wheels[i].drive.radius_m * scene.wheels[i].omega,
                    law: share(laws[i], fraction),
                },
                Site::UnderWheel(_) | Site::Weight(_) => Aim::Plain,
            };
            self.contacts[index(c.site)].prepare(
                bodies,
                joints,
                c.at,
                c.normal,
                c.mu,
                aim,
                &self.config,
            );
        }
    }
}

impl StepSolver for JointSolver {
    fn step(&mut self, scene: &mut Scene, omega_cmd: &[f64; 4], h: f64, stats: &mut PhysicsStats) {
        let axes: [Vector2<f64>; 4] = std::array::from_fn(|i| scene.roll_dir(&scene.wheels[i]));
        for (i, (w, cmd)) in scene.wheels.iter_mut().zip(omega_cmd).enumerate() {
            w.command = *cmd;
            self.effective[i] = w.drive.effective_command(w.command, w.integral);
            // Guess the drivetrain's mode from the last step's ground force; the solve checks it.
            self.modes[i] = w
                .drive
                .solve(w.omega, self.effective[i], w.rolling_force, h)
                .1;
        }
        self.prepare_contacts(scene, h);
        let wheels = &scene.wheels;
        let modes = &mut self.modes;
        let effective = &self.effective;
        let rigidity = self.config.rigidity_per_s;
        let mut pending: [Option<Mode>; 4] = [None; 4];
        let settings = SolveSettings {
            passes: self.params.resolve_passes,
            rigidity_per_s: rigidity,
            residual_m_s: self.params.solver_residual_m_s,
            max_pgs_iterations: self.params.max_pgs_iterations,
        };
        let report = solve_step(
            &mut scene.world,
            &mut self.contacts,
            &settings,
            |phase, world, contacts| match phase {
                Phase::Check => {
                    let mut any = false;
                    for (i, w) in wheels.iter().enumerate() {
                        let force = (contacts[ON_PAPER + i].force()
                            + contacts[ON_DESK + i].force())
                        .dot(&axes[i]);
                        let mode = w.drive.solve(w.omega, effective[i], force, h).1;
                        pending[i] = (mode != modes[i]).then_some(mode);
                        any |= pending[i].is_some();
                    }
                    any
                }
                Phase::Adjust => {
                    for (i, w) in wheels.iter().enumerate() {
                        if let Some(mode) = pending[i].take() {
                            modes[i] = mode;
                            let law = w.drive.row_law(mode, w.omega, effective[i], h);
                            let f = w.paper_fraction;
                            contacts[ON_PAPER + i].set_law(
                                &world.bodies,
                                &mut world.impulse_joints,
                                share(law, f),
                                rigidity,
                            );
                            contacts[ON_DESK + i].set_law(
                                &world.bodies,
                                &mut world.impulse_joints,
                                share(law, 1.0 - f),
                                rigidity,
                            );
                        }
                    }
                    false
                }
            },
        );
        // The spin after the step from the force that acted (the mode's own law when the guess held).
        for (i, w) in scene.wheels.iter_mut().enumerate() {
            let force = self.contacts[ON_PAPER + i].force() + self.contacts[ON_DESK + i].force();
            let rolling = force.dot(&axes[i]);
            w.omega = w.drive.solve(w.omega, self.effective[i], rolling, h).0;
            w.integral = w.drive.advance_integral(w.integral, w.command, w.omega, h);
            w.rolling_force = rolling;
            w.force = force;
            // Point contacts: the friction circle is the whole limit surface.
            w.utilisation = [ON_PAPER + i, ON_DESK + i]
                .iter()
                .filter(|&&k| self.contacts[k].limit() > 0.0)
                .map(|&k| self.contacts[k].limit_ratio())
                .fold(0.0, f64::max);
            w.spin_torque = 0.0;
        }
        stats.resolved_steps += (report.solves > 1) as u64;
        stats.unsettled_steps += !report.settled as u64;
        stats.max_limit_ratio = stats.max_limit_ratio.max(report.max_limit_ratio);
        stats.max_pgs_iterations = stats.max_pgs_iterations.max(report.pgs_iterations);
        stats.pgs_sweeps += report.pgs_iterations as u64 * report.solves as u64;
        stats.friction_resolves += report.friction_resolves as u64;
        stats.drivetrain_resolves += report.hook_resolves as u64;
        stats.convergence_resolves += report.convergence_resolves as u64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Pose2, RobotGeometry, Sheet};
    use crate::plant::physics::params::SolverKind;
    use crate::plant::physics::solver::world_for;
    use crate::plant::PlantState;

    #[test]
    fn every_contact_of_the_scene_has_its_own_joint() {
        let params = PhysicsParams {
            solver: SolverKind::Joints,
            ..PhysicsParams::default()
        };
        let sheet = Sheet::default();
        let paper = Pose2::new(0.0, 0.0, 0.0);
        // Hands across the sheet's edge, so that a wheel has load on both surfaces.
        let shape = Pose2::new(-sheet.width / 2.0 - RobotGeometry::default().a, 0.0, 0.0);
        let initial = PlantState {
            time: 0.0,
            paper,
            robot: paper.compose(&shape),
        };
        let mut scene = Scene::new(
            world_for(&params),
            RobotGeometry::default(),
            sheet,
            &params,
            &initial,
        )
        .unwrap();
        let solver = JointSolver::new(&mut scene, &params);
        let mut list = Vec::new();
        scene.contacts(&mut list);
        assert_eq!(list.len(), solver.contacts.len());
        let mut places: Vec<usize> = list.iter().map(|c| index(c.site)).collect();
        places.sort_unstable();
        places.dedup();
        assert_eq!(places, (0..solver.contacts.len()).collect::<Vec<_>>());
        // Each wheel's load is split between its two patches, and the sheet under it carries what
        // the patch on the sheet does.
        for (i, w) in scene.wheels.iter().enumerate() {
            let on = |site: Site| list.iter().find(|c| c.site == site).unwrap().normal;
            let f = w.paper_fraction;
            let paper = on(Site::Wheel {
                wheel: i,
                side: 0,
                fraction: f,
            });
            let desk = on(Site::Wheel {
                wheel: i,
                side: 1,
                fraction: 1.0 - f,
            });
            // One rounding of f·N and (1 − f)·N each.
            assert!(
                (paper + desk - w.normal).abs() <= 1e-15 * w.normal,
                "{paper} {desk}"
            );
            assert_eq!(on(Site::UnderWheel(i)), paper);
        }
        assert!(
            scene.wheels[..2]
                .iter()
                .all(|w| w.paper_fraction > 0.0 && w.paper_fraction < 1.0),
            "the hands stand across the edge"
        );
    }
}
