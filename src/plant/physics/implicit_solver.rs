//! The implicit step solver (the default): each step's end velocities (robot, sheet, the four spins)
//! minimise one convex function (`implicit::Problem`); the friction impulses found are applied to
//! rapier's bodies, whose poses then advance by rapier's own position update (`Scene::advance_bodies`).
//!
//! Each wheel's patch on the sheet and on the desk is the Hertz ellipse under the wheel's load of the
//! moment (`oring`): the brush model's compliance up to its combined limit surface of sliding and
//! twisting (`implicit::ContactLaw`), or a stiff stick with `oring.tangential = "rigid"`. The spin has
//! the gear motor with its electrical lag, the servo and the threshold torque (`drivetrain`). The
//! sheet on the desk is a rigid Coulomb contact, static or kinetic from its slip at the step's start.
//!
//! State it owns: the problem's buffers, its guess (the last change of velocities), each patch's
//! deflection and sliding flag, each motor's torque. Parameters: `[physics.implicit]`.
//!
//! Not here: the scene and its contact list (`scene`), the joint solver (`joint_solver`).

use nalgebra::Vector2;
use rapier2d_f64::prelude::RigidBodyHandle;

use super::convert::vec_to_glam;
use super::implicit::{
    BodyVars, ContactLaw, ForceShape, Huber, NewtonSettings, Problem, SpinVar, MAX_DOFS,
};
use super::oring;
use super::params::{DamperForm, FrictionPair, ImplicitParams, PhysicsParams, TangentialLaw};
use super::plant::PhysicsStats;
use super::scene::{Scene, SceneContact, Site};
use super::solver::StepSolver;

/// The implicit solver's unknowns: robot (vx, vy, ω_z), sheet (vx, vy, ω_z), the four wheel spins.
const MAX_VARS: usize = 10;

/// What the implicit solver carries over from step to step for one wheel.
#[derive(Debug, Clone, Copy, Default)]
struct WheelState {
    /// The motor's torque at the wheel at the end of the last step (N·m).
    motor_torque: f64,
    /// The O-ring patch's deflection on the sheet [0] and on the desk [1] at the end of the last
    /// step (m; third entry e·twist), and whether it was sliding there.
    deflection: [[f64; 3]; 2],
    sliding: [bool; 2],
}

/// A loaded contact of the step: its index in the problem and the scene's contact.
#[derive(Debug, Clone, Copy)]
struct Placed {
    k: usize,
    contact: SceneContact,
}

/// The implicit solver. See the module doc.
pub(crate) struct ImplicitSolver {
    params: ImplicitParams,
    /// The problem (its buffers are reused from step to step).
    problem: Problem,
    /// The last change of velocities over a step (the next step's guess).
    last_change: [f64; MAX_DOFS],
    /// The scene's contacts of the current step (a reused buffer).
    contacts: Vec<SceneContact>,
    /// The loaded contacts of the current step (a reused buffer).
    placed: Vec<Placed>,
    wheels: [WheelState; 4],
    /// `last_change` and `wheels` before the step under way ([`StepSolver::save`]).
    saved: ([f64; MAX_DOFS], [WheelState; 4]),
}

impl ImplicitSolver {
    pub(crate) fn new(params: &PhysicsParams) -> Self {
        Self {
            params: params.implicit,
            problem: Problem::new(MAX_VARS, params.dt_s, params.implicit.rigidity_per_s),
            last_change: [0.0; MAX_DOFS],
            contacts: Vec::new(),
            placed: Vec::new(),
            wheels: [WheelState::default(); 4],
            saved: ([0.0; MAX_DOFS], [WheelState::default(); 4]),
        }
    }
}

impl StepSolver for ImplicitSolver {
    fn save(&mut self) {
        self.saved = (self.last_change, self.wheels);
    }

    fn restore(&mut self) {
        (self.last_change, self.wheels) = self.saved;
    }

    fn step(&mut self, scene: &mut Scene, omega_cmd: &[f64; 4], h: f64, stats: &mut PhysicsStats) {
        let robot = scene.body_pose(scene.chassis);
        let paper = scene.body_pose(scene.paper);
        let chassis = BodyVars {
            first: 0,
            centre: robot.position(),
        };
        let sheet = BodyVars {
            first: 3,
            centre: paper.position(),
        };
        let velocity = |h: RigidBodyHandle| {
            let b = &scene.world.bodies[h];
            [b.linvel().x, b.linvel().y, b.angvel()]
        };
        let sheet_lever = 0.5 * scene.sheet.width.hypot(scene.sheet.height);
        let robot_lever = (0..4)
            .map(|i| scene.wheels[i].local.norm())
            .fold(0.0, f64::max);
        let axes: [Vector2<f64>; 4] = std::array::from_fn(|i| scene.roll_dir(&scene.wheels[i]));
        scene.contacts(&mut self.contacts);
        let problem = &mut self.problem;
        problem.reset(MAX_VARS, h);
        let p = &scene.params;
        problem.body(
            &chassis,
            p.robot_mass_kg,
            p.robot_inertia_kg_m2,
            velocity(scene.chassis),
            robot_lever,
        );
        problem.body(
            &sheet,
            p.paper_mass_kg,
            scene.sheet_inertia(),
            velocity(scene.paper),
            sheet_lever,
        );
        let mut spins = [SpinVar {
            var: 0,
            axis: Vector2::x(),
            radius: 0.0,
        }; 4];
        for (i, (w, cmd)) in scene.wheels.iter_mut().zip(omega_cmd).enumerate() {
            w.command = *cmd;
            spins[i] = SpinVar {
                var: 6 + i,
                axis: axes[i],
                radius: w.drive.radius_m,
            };
            let inertia = w.drive.inertia();
            problem.spin(&spins[i], inertia, w.omega);
            // The motor: servo voltage and back-EMF through the winding's lag, and the torque the lag
            // carries over from the last step.
            let m = w
                .drive
                .motor_terms(w.command, w.integral, self.wheels[i].motor_torque, h);
            problem.scalar(6 + i, m.servo);
            problem.scalar(6 + i, m.emf);
            problem.push(6 + i, m.push_nm);
            // The threshold torque: Coulomb friction on the spin.
            problem.scalar(
                6 + i,
                Huber {
                    center: 0.0,
                    stiffness: self.params.rigidity_per_s * inertia,
                    limit: w.drive.params.threshold_torque_nm,
                },
            );
        }
        let p = &scene.params;
        let stick = p.stick_speed_m_s;
        // The step's loaded contacts, in a buffer kept from step to step (no allocation per step).
        let mut placed = std::mem::take(&mut self.placed);
        placed.clear();
        // A rigid contact (the sheet on the desk): static or kinetic from the slip at the step's start.
        let add = |problem: &mut Problem,
                   slider: &BodyVars,
                   surface: Option<&BodyVars>,
                   at: Vector2<f64>,
                   normal: f64,
                   mu: FrictionPair| {
            if normal <= 0.0 {
                return None;
            }
            let k = problem.contact(slider, surface, at, None, mu.mu_static * normal);
            if problem.start_slip(k).norm() > stick {
                problem.set_limit(k, mu.mu_kinetic * normal);
            }
            Some(k)
        };
        for c in &self.contacts {
            let (i, side, fraction) = match c.site {
                Site::Wheel {
                    wheel,
                    side,
                    fraction,
                } => (wheel, side, fraction),
                // The sheet on the desk, under a wheel or at a weight point.
                Site::UnderWheel(_) | Site::Weight(_) => {
                    if let Some(k) = add(problem, &sheet, None, c.at, c.normal, c.mu) {
                        placed.push(Placed { k, contact: *c });
                    }
                    continue;
                }
            };
            let normal = c.normal;
            if normal <= 0.0 {
                continue;
            }
            let w = &scene.wheels[i];
            let state = &self.wheels[i];
            // The Hertz patch under this wheel's load of the moment: its tangential stiffness, its
            // half-length (the bristles' relaxation length) and its spin lever.
            let patch = scene.loaded_patch(i);
            let patch_k = oring::tangential_stiffness(p.oring.shore_a_hardness, &patch);
            let half_length = patch.half_length_m;
            let lever = if p.oring.spin_friction {
                patch.spin_lever_m()
            } else {
                0.0
            };
            // The O-ring patch on the sheet (side 0) or on the desk (side 1), with its share of the
            // load and of the patch.
            let rolling = (w.drive.radius_m * w.omega).abs();
            let surface = (side == 0).then_some(&sheet);
            let mu = c.mu;
            let k = match p.oring.tangential {
                TangentialLaw::Brush => {
                    let mu = if state.sliding[side] {
                        mu.mu_kinetic
                    } else {
                        mu.mu_static
                    };
                    problem.compliant_contact(
                        &chassis,
                        surface,
                        c.at,
                        Some(&spins[i]),
                        &ContactLaw {
                            stiffness_n_per_m: fraction * patch_k,
                            limit_n: mu * normal,
                            shape: ForceShape::Brush,
                            deflection: state.deflection[side],
                            renewal: ContactLaw::renewal(h, rolling, half_length),
                            spin_lever_m: lever,
                            damping_time_s: p.oring.damping_time_s(),
                            shear_rate_damper: p.oring.damper == DamperForm::ShearRate,
                        },
                    )
                }
                TangentialLaw::Rigid => {
                    let stiffness =
                        problem.stick_stiffness(&chassis, surface, c.at, Some(&spins[i]));
                    let k = problem.compliant_contact(
                        &chassis,
                        surface,
                        c.at,
                        Some(&spins[i]),
                        &ContactLaw {
                            stiffness_n_per_m: stiffness / h,
                            limit_n: mu.mu_static * normal,
                            shape: ForceShape::Huber,
                            deflection: [0.0; 3],
                            renewal: 1.0,
                            spin_lever_m: lever,
                            damping_time_s: 0.0,
                            shear_rate_damper: false,
                        },
                    );
                    if problem.start_slip(k).norm() > stick {
                        problem.set_limit(k, mu.mu_kinetic * normal);
                    }
                    k
                }
            };
            placed.push(Placed { k, contact: *c });
        }
        // Guess: the last step's change of velocity again (steady acceleration).
        let start = problem.start();
        let guess: [f64; MAX_DOFS] = std::array::from_fn(|i| start[i] + self.last_change[i]);
        let solution = problem.solve_from(
            &guess,
            &NewtonSettings {
                tolerance_m_s: self.params.newton_tolerance_m_s,
                max_iterations: self.params.newton_max_iterations,
            },
        );
        self.last_change = std::array::from_fn(|i| solution.x[i] - start[i]);
        let mut touched = [[false; 2]; 4];
        for w in &mut scene.wheels {
            w.force = Vector2::zeros();
            w.spin_torque = 0.0;
            w.utilisation = 0.0;
        }
        let mut worst = 0.0f64;
        let cached = problem.is_evaluated_at(&solution.x);
        for &Placed { k, contact: c } in &placed {
            let outcome = problem.outcome_with(k, &solution.x, cached);
            let (force, torque, used) = (outcome.force, outcome.torque, outcome.utilisation);
            worst = worst.max(used);
            if let Site::Wheel { wheel: i, side, .. } = c.site {
                let w = &mut scene.wheels[i];
                w.force += force;
                w.spin_torque += torque;
                w.utilisation = w.utilisation.max(used);
                let (z, sliding) = outcome.deflection;
                self.wheels[i].deflection[side] = z;
                self.wheels[i].sliding[side] = sliding;
                touched[i][side] = true;
            }
            let impulse = vec_to_glam(force * h);
            let at = vec_to_glam(c.at);
            let b = &mut scene.world.bodies[c.slider];
            b.apply_impulse_at_point(impulse, at, true);
            b.apply_torque_impulse(torque * h, true);
            if let Some(s) = c.surface {
                let b = &mut scene.world.bodies[s];
                b.apply_impulse_at_point(-impulse, at, true);
                b.apply_torque_impulse(-torque * h, true);
            }
        }
        for (i, (w, state)) in scene.wheels.iter_mut().zip(&mut self.wheels).enumerate() {
            // A patch that left a surface starts afresh there.
            for (side, touched) in touched[i].iter().enumerate() {
                if !touched {
                    state.deflection[side] = [0.0; 3];
                    state.sliding[side] = false;
                }
            }
            let next = solution.x[6 + i];
            state.motor_torque =
                w.drive
                    .torque_after(w.command, w.integral, state.motor_torque, next, h);
            w.omega = next;
            w.integral = w.drive.advance_integral(w.integral, w.command, w.omega, h);
            w.rolling_force = w.force.dot(&spins[i].axis);
        }
        self.placed = placed;
        scene.advance_bodies(h);
        stats.unsettled_steps += !solution.converged as u64;
        stats.max_limit_ratio = stats.max_limit_ratio.max(worst);
        stats.newton_iterations += solution.iterations as u64;
        stats.max_newton_iterations = stats.max_newton_iterations.max(solution.iterations);
    }
}
