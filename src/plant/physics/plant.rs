//! [`PhysicsPlant`]: the Mobipulator on a sheet on a desk, in rapier2d, seen from above.
//!
//! Bodies: the desk (fixed), the sheet (dynamic, a uniform rectangle) and the robot chassis (dynamic).
//! There are no colliders: every interaction is friction, computed by one of two solvers
//! ([`SolverKind`]).
//!
//! Each wheel touches the sheet and/or the desk, loaded with the parts of its normal load that the
//! patch's area puts on each (`contact`). The four normal loads come from a chassis on four O-rings of
//! Hertz stiffness, each in series with the chassis's twist stiffness at its mount (`loads`, `oring`):
//! the wheels' radius offsets and the sheet's thickness
//! under a wheel on it shift load between the diagonal pairs, recomputed after every step; a wheel
//! may unload. Its contact slip is the chassis's velocity at the contact point minus the surface's,
//! minus the rim speed r·ω along the rolling direction, and (with spin friction) the patch's yaw rate
//! on the surface; the O-ring patch, the Hertz ellipse under the wheel's load of the moment
//! (`oring`), answers with the brush model's compliance up to its combined limit surface of sliding
//! and twisting (`implicit::ContactLaw`). Its spin ω has the drivetrain of
//! `drivetrain` (a gear motor with its torque–speed line and electrical lag, the rotor's reflected
//! inertia, a velocity servo on the voltage, a Coulomb threshold torque), and the ground force acts
//! back on it. The sheet rests on the desk through plain Coulomb contacts:
//! under every wheel standing on it (that wheel's load on the paper) and at the centres of an n × n grid
//! of cells (the sheet's own weight). Every friction force stays inside its limit.
//!
//! * Implicit solver (the default, `implicit`): each step's end velocities (robot, sheet, the four
//!   spins) minimise one convex function; the friction impulses found are applied to rapier's bodies
//!   and rapier integrates the poses (`PhysicsPlant::solve_implicit`).
//! * Joint solver (`friction`): each contact is a rapier joint whose rolling row carries the
//!   drivetrain's affine law in the mode guessed for the step; rapier's PGS solves them, and the step
//!   is re-solved until Coulomb's law and the modes hold. It shares the chassis loads but lacks the
//!   patch mechanics (no spin friction, no brush compliance: rigid point contacts) and the motor's
//!   electrical lag (its drivetrain is the closed-form torque-limited servo of `drivetrain`).
//!
//! With tolerances ([`super::WheelTolerance`]) the eight rolling constraints of the four wheels are
//! inconsistent on the six freedoms of robot and sheet: the wheels fight and something slips. No
//! velocity or pose is ever set and no noise is added.
//!
//! Not here: the camera, the controller, or deciding what to do when drive is lost (the caller reads
//! [`PhysicsPlant::drive_losses`]).

use nalgebra::Vector2;
use rapier2d_f64::prelude::{
    MassProperties, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle, Vector,
};

use super::contact::{surface_of, Clipper, Patch};
use super::convert::{pose_at, pose_from_glam, vec_from_glam, vec_to_glam};
use super::drivetrain::{Drivetrain, Mode, RowLaw};
use super::friction::{
    new_world, solve_step, Aim, CoulombContact, FrictionConfig, Phase, SolveSettings,
};
use super::implicit::{
    BodyVars, ContactLaw, ForceShape, Huber, NewtonSettings, Problem, SpinVar, MAX_DOFS,
};
use super::loads::{chassis_loads, Tipping};
use super::oring::{self, HertzPatch};
use super::params::{
    FrictionPair, LoadModel, PhysicsError, PhysicsParams, SolverKind, TangentialLaw,
};
use crate::model::{rot, Pose2, RobotGeometry, Sheet, WheelRole, WHEEL_ROLES};
use crate::plant::{
    DriveLoss, DriveLossReason, Plant, PlantError, PlantState, Surface, WheelContact,
};

/// Running figures of the solver.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhysicsStats {
    /// Physics steps taken.
    pub steps: u64,
    /// Steps that were solved more than once (friction circle or drivetrain mode).
    pub resolved_steps: u64,
    /// Steps whose re-solve budget ran out with a friction force outside its circle, a sliding force not
    /// against its slip, or a drivetrain mode that did not match the solved force.
    pub unsettled_steps: u64,
    /// Largest |friction force| / (μ·N) over all contacts and steps (dimensionless).
    pub max_limit_ratio: f64,
    /// Most PGS sweeps an accepted solve needed.
    pub max_pgs_iterations: usize,
    /// PGS sweeps run in all (an upper bound: a re-solve is counted at its final sweep count).
    pub pgs_sweeps: u64,
    /// Re-solves asked for by a friction contact's Coulomb check.
    pub friction_resolves: u64,
    /// Re-solves asked for by a drivetrain mode that did not match the solved force.
    pub drivetrain_resolves: u64,
    /// Re-solves with more PGS sweeps because a solve had not converged.
    pub convergence_resolves: u64,
    /// Implicit solver: Newton iterations in all.
    pub newton_iterations: u64,
    /// Implicit solver: most Newton iterations a step needed.
    pub max_newton_iterations: usize,
    /// Highest utilisation of any wheel's limit surface over all steps (0–1), the wheel (0..4) and
    /// the time (s, end of the step) where it was first reached.
    pub max_utilisation: f64,
    /// The wheel (0..4) where the highest utilisation was first reached.
    pub max_utilisation_wheel: usize,
    /// When the highest utilisation was first reached (s, end of the step).
    pub max_utilisation_time: f64,
}

impl PhysicsStats {
    /// Solver iterations per step: Newton iterations (implicit solver) or PGS sweeps (joint solver).
    pub fn iterations_per_step(&self) -> f64 {
        (self.newton_iterations + self.pgs_sweeps) as f64 / self.steps.max(1) as f64
    }
}

#[derive(Debug, Clone)]
struct Wheel {
    /// Actual contact point, robot frame (m).
    local: Vector2<f64>,
    /// Actual axle yaw relative to the robot's x axis (rad).
    yaw: f64,
    /// The rolling direction in the robot frame, (cos yaw, sin yaw) (unit).
    axle: Vector2<f64>,
    /// Normal load (N).
    normal: f64,
    drive: Drivetrain,
    /// Fraction of the patch on the sheet (dimensionless).
    paper_fraction: f64,
    /// Spin speed at the end of the last step (rad/s).
    omega: f64,
    /// Command of the current step (rad/s).
    command: f64,
    /// The servo's integral term (V).
    integral: f64,
    /// The motor's torque at the wheel at the end of the last step (N·m; implicit solver).
    motor_torque: f64,
    /// The O-ring patch's deflection on the sheet [0] and on the desk [1] at the end of the last
    /// step (m; third entry e·twist), and whether it was sliding there.
    deflection: [[f64; 3]; 2],
    sliding: [bool; 2],
    /// Friction torque about the vertical on the wheel's patch, last solve (N·m).
    spin_torque: f64,
    /// Largest utilisation of the wheel's limit surfaces, last solve (0–1).
    utilisation: f64,
    /// The command the drivetrain law sees this step, integral folded in (rad/s).
    effective: f64,
    /// Drivetrain mode assumed by the current solve.
    mode: Mode,
    /// Ground force on the wheel along its rolling direction, last solve (N).
    rolling_force: f64,
    /// Friction force on the wheel from whatever is under it, last solve, world (N).
    force: Vector2<f64>,
}

/// Indices into the contact list.
const ON_PAPER: usize = 0;
const ON_DESK: usize = 4;
const UNDER_WHEEL: usize = 8;
const WEIGHT: usize = 12;

/// A loaded contact of the implicit solver's step.
#[derive(Debug, Clone, Copy)]
struct Placed {
    /// Index in the step's problem.
    k: usize,
    /// The wheel it belongs to, if any, and the side: 0 on the sheet, 1 on the desk.
    wheel: Option<(usize, usize)>,
    /// The body on top.
    slider: RigidBodyHandle,
    /// The body underneath (`None`: the desk).
    surface: Option<RigidBodyHandle>,
    /// Contact point, world (m).
    at: Vector2<f64>,
}

/// The implicit solver's unknowns: robot (vx, vy, ω_z), sheet (vx, vy, ω_z), the four wheel spins.
const MAX_VARS: usize = 10;

/// The physics plant. See the module doc.
pub struct PhysicsPlant {
    world: PhysicsWorld,
    nominal: RobotGeometry,
    sheet: Sheet,
    params: PhysicsParams,
    config: FrictionConfig,
    paper: RigidBodyHandle,
    chassis: RigidBodyHandle,
    wheels: [Wheel; 4],
    /// The joint solver's contacts (empty with the implicit solver).
    contacts: Vec<CoulombContact>,
    /// The implicit solver's problem (its buffers are reused from step to step).
    problem: Problem,
    /// The implicit solver's last change of velocities over a step (its next guess).
    last_change: [f64; MAX_DOFS],
    /// The implicit solver's loaded contacts of the current step (a reused buffer).
    placed: Vec<Placed>,
    /// Where the sheet's own weight presses it onto the desk, paper frame (m).
    weight_points: Vec<Vector2<f64>>,
    clipper: Clipper,
    /// Each wheel's vertical stiffness (N/m), for the chassis loads: the O-ring's Hertz law's slope at
    /// a quarter of the weight on the nominal wheel, in series with the chassis's twist stiffness at
    /// the mount.
    vertical_stiffness: f64,
    /// Each wheel's Hertz patch at the reference load (a quarter of the weight); the step scales it
    /// to the wheel's load of the moment.
    patches: [HertzPatch; 4],
    time: f64,
    last_contacts: [WheelContact; 4],
    stats: PhysicsStats,
    first_loss: Option<DriveLoss>,
    /// ∫ slip speed dt per wheel since the start (m).
    slip_distance: [f64; 4],
    /// Per wheel, the current spell of slip above the hand threshold: (end time of its first step (s),
    /// fastest slip so far (m/s)).
    slip_spell: [Option<(f64, f64)>; 4],
}

/// A patch whose utilisation of its limit surface is at least this slides (1 to rounding; the brush
/// curve is within 1e-6 of its limit over the last 1 % of its adhesion zone).
pub const SLIDING_UTILISATION: f64 = 1.0 - 1e-6;

fn check_geometry(g: &RobotGeometry, sheet: &Sheet) -> Result<(), PhysicsError> {
    let fields = [
        ("a", g.a),
        ("b", g.b),
        ("c", g.c),
        ("patch_half_length", g.patch_half_length),
        ("patch_half_width", g.patch_half_width),
        ("sheet.width", sheet.width),
        ("sheet.height", sheet.height),
    ];
    for (name, v) in fields {
        if !(v.is_finite() && v > 0.0) {
            return Err(PhysicsError::InvalidGeometry(format!(
                "{name} = {v} must be finite and > 0"
            )));
        }
    }
    Ok(())
}

/// Splits a wheel's row law over a contact that carries `fraction` of its load: in parallel, the
/// contacts share the rim, so each gets the compliance 1/(D·fraction) (exact when the forces split as
/// the loads do).
fn share(law: RowLaw, fraction: f64) -> RowLaw {
    RowLaw {
        target_m_s: law.target_m_s,
        damping: law.damping.map(|d| d * fraction),
    }
}

impl PhysicsPlant {
    /// Builds the scene at rest in `initial` (its time is the plant's start time).
    pub fn new(
        nominal: RobotGeometry,
        sheet: Sheet,
        params: &PhysicsParams,
        initial: PlantState,
    ) -> Result<Self, PhysicsError> {
        check_geometry(&nominal, &sheet)?;
        params.validate_for(&nominal)?;
        if !initial.is_finite() {
            return Err(PhysicsError::InvalidState(format!(
                "{initial:?} is not finite"
            )));
        }
        let p = params;
        // With the implicit solver rapier has no constraint to solve, only bodies to integrate.
        let mut world = match p.solver {
            SolverKind::Joints => new_world(p.dt_s, p.solver_iterations, p.pgs_iterations),
            SolverKind::Implicit => new_world(p.dt_s, 1, 1),
        };

        let desk = world.bodies.insert(RigidBodyBuilder::fixed());
        let sheet_inertia = p.paper_mass_kg * (sheet.width.powi(2) + sheet.height.powi(2)) / 12.0;
        let paper = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .pose(pose_at(initial.paper.position(), initial.paper.theta))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    p.paper_mass_kg,
                    sheet_inertia,
                )),
        );
        let chassis = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .pose(pose_at(initial.robot.position(), initial.robot.theta))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    p.robot_mass_kg,
                    p.robot_inertia_kg_m2,
                )),
        );

        // rapier brings a new body's mass properties up to date in its first step; the implicit
        // solver's impulses act before that, so bring them up to date now (else the first step's
        // impulses would meet an inverse mass of zero and be lost).
        for h in [paper, chassis] {
            world.bodies[h].recompute_mass_properties_from_colliders(&world.colliders);
        }
        let weight = p.robot_mass_kg * p.gravity_m_s2;
        // Without gravity no wheel is loaded; the patches' reference load is then nominal only.
        let reference_load = if weight > 0.0 { weight / 4.0 } else { 1.0 };
        let wheels: [Wheel; 4] = std::array::from_fn(|i| {
            let tol = &p.wheels[i];
            Wheel {
                local: nominal.wheel_position(i)
                    + Vector2::new(tol.position_offset_m[0], tol.position_offset_m[1]),
                yaw: tol.axle_yaw_rad,
                axle: rot(tol.axle_yaw_rad) * Vector2::x(),
                normal: p.weight_share[i] * weight,
                drive: Drivetrain {
                    radius_m: p.wheel_radius(&nominal, i),
                    params: p.drivetrain[i],
                },
                paper_fraction: 0.0,
                omega: 0.0,
                command: 0.0,
                integral: 0.0,
                motor_torque: 0.0,
                deflection: [[0.0; 3]; 2],
                sliding: [false; 2],
                spin_torque: 0.0,
                utilisation: 0.0,
                effective: 0.0,
                mode: Mode::Stuck,
                rolling_force: 0.0,
                force: Vector2::zeros(),
            }
        });

        let mut contacts = Vec::new();
        let joints = p.solver == SolverKind::Joints;
        for _ in 0..4 * joints as usize {
            contacts.push(CoulombContact::new(
                &mut world.impulse_joints,
                paper,
                chassis,
            ));
        }
        for _ in 0..4 * joints as usize {
            contacts.push(CoulombContact::new(
                &mut world.impulse_joints,
                desk,
                chassis,
            ));
        }
        for _ in 0..4 * joints as usize {
            contacts.push(CoulombContact::new(&mut world.impulse_joints, desk, paper));
        }
        let n = p.paper_weight_grid;
        let mut weight_points = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                let u = (i as f64 + 0.5) / n as f64 - 0.5;
                let v = (j as f64 + 0.5) / n as f64 - 0.5;
                weight_points.push(Vector2::new(u * sheet.width, v * sheet.height));
                if joints {
                    contacts.push(CoulombContact::new(&mut world.impulse_joints, desk, paper));
                }
            }
        }

        let blank = WheelContact {
            surface: Surface::Desk,
            slip_speed: 0.0,
            normal_force: 0.0,
            friction_force: 0.0,
            spin_torque: 0.0,
            utilisation: 0.0,
        };
        let mut plant = Self {
            world,
            nominal,
            sheet,
            params: p.clone(),
            config: FrictionConfig {
                stick_speed_m_s: p.stick_speed_m_s,
                rigidity_per_s: p.friction_rigidity_per_s,
                slip_force_tolerance_n: p.slip_force_tolerance_n,
                restick_on_reversal: p.restick_on_reversal,
            },
            paper,
            chassis,
            wheels,
            contacts,
            problem: Problem::new(MAX_VARS, p.dt_s, p.implicit_rigidity_per_s),
            last_change: [0.0; MAX_DOFS],
            placed: Vec::new(),
            weight_points,
            clipper: Clipper::default(),
            vertical_stiffness: 1.0
                / (1.0
                    / oring::hertz_patch(
                        p.oring.shore_a_hardness,
                        p.oring.cross_section_m,
                        nominal.c,
                        reference_load,
                    )
                    .vertical_stiffness_n_per_m()
                    + 1.0 / p.loads.chassis_twist_stiffness_n_per_m),
            patches: std::array::from_fn(|i| {
                oring::hertz_patch(
                    p.oring.shore_a_hardness,
                    p.oring.cross_section_m,
                    p.wheel_radius(&nominal, i),
                    reference_load,
                )
            }),
            time: initial.time,
            last_contacts: [blank; 4],
            stats: PhysicsStats::default(),
            first_loss: None,
            slip_distance: [0.0; 4],
            slip_spell: [None; 4],
        };
        plant.classify();
        plant.update_loads().map_err(|_| {
            PhysicsError::InvalidState(
                "the robot tips over: its centre of mass is outside every triangle of three wheels"
                    .into(),
            )
        })?;
        plant.last_contacts = plant.report_contacts();
        Ok(plant)
    }

    /// The nominal geometry the plant was built from (the controller's model).
    pub fn nominal(&self) -> &RobotGeometry {
        &self.nominal
    }

    /// The parameters in use.
    pub fn params(&self) -> &PhysicsParams {
        &self.params
    }

    /// Each wheel's actual spin speed (rad/s).
    pub fn wheel_speeds(&self) -> [f64; 4] {
        self.wheels.each_ref().map(|w| w.omega)
    }

    /// Each wheel's ground force along its rolling direction over the last step (N; positive pushes the
    /// robot forward and brakes a forward-turning wheel).
    pub fn rolling_forces(&self) -> [f64; 4] {
        self.wheels.each_ref().map(|w| w.rolling_force)
    }

    /// The joint solver's friction contacts: wheels on the sheet (0..4), wheels on the desk (4..8), the
    /// sheet on the desk under each wheel (8..12), the sheet's weight points (12..). Empty with the
    /// implicit solver.
    pub fn friction_contacts(&self) -> &[CoulombContact] {
        &self.contacts
    }

    /// rapier's bodies (read-only), for diagnostics.
    pub fn bodies(&self) -> &rapier2d_f64::prelude::RigidBodySet {
        &self.world.bodies
    }

    /// Each wheel's slip integrated over every step since the start, ∫ slip speed dt (m).
    pub fn slip_distances(&self) -> [f64; 4] {
        self.slip_distance
    }

    /// Solver figures so far.
    pub fn stats(&self) -> PhysicsStats {
        self.stats
    }

    /// The first loss of dual-differential drive seen since the start, if any.
    pub fn first_drive_loss(&self) -> Option<DriveLoss> {
        self.first_loss
    }

    /// Every wheel that breaks dual-differential drive in the state after the last step.
    pub fn drive_losses(&self) -> Vec<DriveLoss> {
        let mut out = Vec::new();
        for (i, c) in self.last_contacts.iter().enumerate() {
            let at = |reason| DriveLoss {
                time: self.time,
                wheel: i,
                reason,
            };
            let loss = match WHEEL_ROLES[i] {
                WheelRole::Hand if c.surface != Surface::Paper => {
                    Some(at(DriveLossReason::HandOffPaper))
                }
                // A spell of hand slip that has lasted long enough, dated from its start (1e-9 s
                // absorbs rounding in the sum of the steps).
                WheelRole::Hand => self.slip_spell[i]
                    .filter(|(onset, _)| {
                        self.time - onset >= self.params.hand_slip_duration_s - 1e-9
                    })
                    .map(|(onset, peak)| DriveLoss {
                        time: onset,
                        ..at(DriveLossReason::HandSlip(peak))
                    }),
                WheelRole::Foot if c.surface != Surface::Desk => {
                    Some(at(DriveLossReason::FootOnPaper))
                }
                WheelRole::Foot => None,
            };
            out.extend(loss);
        }
        out
    }

    /// Velocity of body `h` at a world point (m/s).
    fn velocity_at(&self, h: RigidBodyHandle, point: Vector2<f64>) -> Vector2<f64> {
        vec_from_glam(self.world.bodies[h].velocity_at_point(vec_to_glam(point)))
    }

    fn body_pose(&self, h: RigidBodyHandle) -> Pose2 {
        pose_from_glam(self.world.bodies[h].position())
    }

    /// Contact point of wheel `w`, world (m).
    fn contact_point(&self, w: &Wheel) -> Vector2<f64> {
        let pose = self.world.bodies[self.chassis].position();
        vec_from_glam(pose.transform_point(vec_to_glam(w.local)))
    }

    /// Rolling direction of wheel `w`, world (unit).
    fn roll_dir(&self, w: &Wheel) -> Vector2<f64> {
        let pose = self.world.bodies[self.chassis].position();
        vec_from_glam(pose.transform_vector(vec_to_glam(w.axle)))
    }

    /// Measures how much of each patch is on the sheet.
    fn classify(&mut self) {
        let robot = self.body_pose(self.chassis);
        let paper = self.body_pose(self.paper);
        for w in &mut self.wheels {
            let patch = Patch {
                center: paper.inverse_transform_point(robot.transform_point(w.local)),
                heading: robot.theta + w.yaw - paper.theta,
                half_length: self.nominal.patch_half_length,
                half_width: self.nominal.patch_half_width,
            };
            let f = self.clipper.paper_fraction(&self.sheet, &patch);
            // Snap slivers of area (rounding, or a corner grazing the edge) to whole surfaces.
            w.paper_fraction = match surface_of(f) {
                Surface::Paper => 1.0,
                Surface::Desk => 0.0,
                Surface::Edge => f,
            };
        }
    }

    /// The wheels' normal loads from the chassis on its O-rings (or the fixed shares), for the
    /// surfaces as they stand: a wheel stands higher by its radius offset and by the sheet's thickness
    /// times its patch's share on the sheet.
    fn update_loads(&mut self) -> Result<(), Tipping> {
        let p = &self.params;
        let weight = p.robot_mass_kg * p.gravity_m_s2;
        let loads = match p.loads.model {
            LoadModel::FixedShares => p.weight_share.map(|s| s * weight),
            LoadModel::Chassis => {
                let positions = self.wheels.each_ref().map(|w| w.local);
                let heights: [f64; 4] = std::array::from_fn(|i| {
                    p.wheels[i].radius_offset_m
                        + self.wheels[i].paper_fraction * p.loads.sheet_thickness_m
                });
                let [x, y] = p.loads.centre_of_mass_offset_m;
                chassis_loads(
                    &positions,
                    &heights,
                    self.vertical_stiffness,
                    weight,
                    Vector2::new(x, y),
                )?
            }
        };
        for (w, n) in self.wheels.iter_mut().zip(loads) {
            w.normal = n;
        }
        Ok(())
    }

    fn prepare_contacts(&mut self, h: f64) {
        let p = &self.params;
        let paper = self.body_pose(self.paper);
        for i in 0..4 {
            let w = &self.wheels[i];
            let at = self.contact_point(w);
            let axis = self.roll_dir(w);
            let law = w.drive.row_law(w.mode, w.omega, w.effective, h);
            let rolling_m_s = w.drive.radius_m * w.omega;
            let f = w.paper_fraction;
            let (normal, bodies, joints) =
                (w.normal, &self.world.bodies, &mut self.world.impulse_joints);
            let aim = |fraction| Aim::Wheel {
                axis,
                rolling_m_s,
                law: share(law, fraction),
            };
            self.contacts[ON_PAPER + i].prepare(
                bodies,
                joints,
                at,
                f * normal,
                p.ring_on_paper,
                aim(f),
                &self.config,
            );
            self.contacts[ON_DESK + i].prepare(
                bodies,
                joints,
                at,
                (1.0 - f) * normal,
                p.ring_on_desk,
                aim(1.0 - f),
                &self.config,
            );
            // The wheel's load on the sheet presses the sheet onto the desk right under the wheel.
            self.contacts[UNDER_WHEEL + i].prepare(
                bodies,
                joints,
                at,
                f * normal,
                p.paper_on_desk,
                Aim::Plain,
                &self.config,
            );
        }
        let share_n = p.paper_mass_kg * p.gravity_m_s2 / self.weight_points.len() as f64;
        let (bodies, joints) = (&self.world.bodies, &mut self.world.impulse_joints);
        for (k, q) in self.weight_points.iter().enumerate() {
            let at = paper.transform_point(*q);
            self.contacts[WEIGHT + k].prepare(
                bodies,
                joints,
                at,
                share_n,
                p.paper_on_desk,
                Aim::Plain,
                &self.config,
            );
        }
    }

    fn report_contacts(&self) -> [WheelContact; 4] {
        std::array::from_fn(|i| {
            let w = &self.wheels[i];
            let surface = surface_of(w.paper_fraction);
            let at = self.contact_point(w);
            let rolling = self.roll_dir(w) * (w.drive.radius_m * w.omega);
            // Slip against the surface that carries most of the load.
            let chassis = self.velocity_at(self.chassis, at);
            let under = if w.paper_fraction >= 0.5 {
                self.velocity_at(self.paper, at)
            } else {
                Vector2::zeros()
            };
            let slip = (chassis - under - rolling).norm();
            WheelContact {
                surface,
                slip_speed: slip,
                normal_force: w.normal,
                friction_force: w.force.norm(),
                spin_torque: w.spin_torque,
                utilisation: w.utilisation,
            }
        })
    }

    fn step_once(&mut self, omega_cmd: &[f64; 4], h: f64) {
        self.world.integration_parameters.dt = h;
        // The surfaces were measured at the end of the last step (or by `new`); nothing has moved since.
        match self.params.solver {
            SolverKind::Implicit => self.solve_implicit(omega_cmd, h),
            SolverKind::Joints => self.solve_joints(omega_cmd, h),
        }
        self.time += h;
        self.stats.steps += 1;
        // Surfaces as they stand after the step, and the loads they give (a robot that stood at the
        // start is not tipped by a sheet's thickness; if it were, it keeps its last loads).
        self.classify();
        let _ = self.update_loads();
        self.last_contacts = self.report_contacts();
        for (i, w) in self.wheels.iter().enumerate() {
            if w.utilisation > self.stats.max_utilisation {
                self.stats.max_utilisation = w.utilisation;
                self.stats.max_utilisation_wheel = i;
                self.stats.max_utilisation_time = self.time;
            }
        }
        for (d, c) in self.slip_distance.iter_mut().zip(&self.last_contacts) {
            *d += c.slip_speed * h;
        }
        let threshold = self.params.hand_slip_threshold_m_s;
        for (spell, c) in self.slip_spell.iter_mut().zip(&self.last_contacts) {
            // Only a patch on its limit surface slides; below it the O-ring's creep is the rubber
            // shearing while the patch holds (the brush model), and the hand still carries the sheet.
            let sliding = c.utilisation >= SLIDING_UTILISATION;
            *spell = (sliding && c.slip_speed > threshold).then(|| match *spell {
                Some((onset, peak)) => (onset, peak.max(c.slip_speed)),
                None => (self.time, c.slip_speed),
            });
        }
        if self.first_loss.is_none() {
            self.first_loss = self.drive_losses().first().copied();
        }
    }

    /// One step with the joint solver (`friction`): rapier's PGS, re-solved until Coulomb's law and
    /// the drivetrain modes hold.
    fn solve_joints(&mut self, omega_cmd: &[f64; 4], h: f64) {
        let axes: [Vector2<f64>; 4] = std::array::from_fn(|i| self.roll_dir(&self.wheels[i]));
        for (w, cmd) in self.wheels.iter_mut().zip(omega_cmd) {
            w.command = *cmd;
            w.effective = w.drive.effective_command(w.command, w.integral);
            // Guess the drivetrain's mode from the last step's ground force; the solve checks it.
            w.mode = w.drive.solve(w.omega, w.effective, w.rolling_force, h).1;
        }
        self.prepare_contacts(h);
        let wheels = &mut self.wheels;
        let rigidity = self.config.rigidity_per_s;
        let mut pending: [Option<Mode>; 4] = [None; 4];
        let settings = SolveSettings {
            passes: self.params.resolve_passes,
            rigidity_per_s: rigidity,
            residual_m_s: self.params.solver_residual_m_s,
            max_pgs_iterations: self.params.max_pgs_iterations,
        };
        let report = solve_step(
            &mut self.world,
            &mut self.contacts,
            &settings,
            |phase, world, contacts| match phase {
                Phase::Check => {
                    let mut any = false;
                    for (i, w) in wheels.iter().enumerate() {
                        let force = (contacts[ON_PAPER + i].force()
                            + contacts[ON_DESK + i].force())
                        .dot(&axes[i]);
                        let mode = w.drive.solve(w.omega, w.effective, force, h).1;
                        pending[i] = (mode != w.mode).then_some(mode);
                        any |= pending[i].is_some();
                    }
                    any
                }
                Phase::Adjust => {
                    for (i, w) in wheels.iter_mut().enumerate() {
                        if let Some(mode) = pending[i].take() {
                            w.mode = mode;
                            let law = w.drive.row_law(mode, w.omega, w.effective, h);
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
        for (i, w) in self.wheels.iter_mut().enumerate() {
            let force = (self.contacts[ON_PAPER + i].force() + self.contacts[ON_DESK + i].force())
                .dot(&axes[i]);
            w.omega = w.drive.solve(w.omega, w.effective, force, h).0;
            w.integral = w.drive.advance_integral(w.integral, w.command, w.omega, h);
            w.rolling_force = force;
            w.force = self.contacts[ON_PAPER + i].force() + self.contacts[ON_DESK + i].force();
            // Point contacts: the friction circle is the whole limit surface.
            w.utilisation = [ON_PAPER + i, ON_DESK + i]
                .iter()
                .filter(|&&k| self.contacts[k].limit() > 0.0)
                .map(|&k| self.contacts[k].limit_ratio())
                .fold(0.0, f64::max);
        }
        self.stats.resolved_steps += (report.solves > 1) as u64;
        self.stats.unsettled_steps += !report.settled as u64;
        self.stats.max_limit_ratio = self.stats.max_limit_ratio.max(report.max_limit_ratio);
        self.stats.max_pgs_iterations = self.stats.max_pgs_iterations.max(report.pgs_iterations);
        self.stats.pgs_sweeps += report.pgs_iterations as u64 * report.solves as u64;
        self.stats.friction_resolves += report.friction_resolves as u64;
        self.stats.drivetrain_resolves += report.hook_resolves as u64;
        self.stats.convergence_resolves += report.convergence_resolves as u64;
    }

    /// One step with the implicit solver (`implicit`): the velocities at the end of the step minimise
    /// one convex function; the friction impulses that produce them are applied to rapier's bodies,
    /// and rapier integrates the poses.
    fn solve_implicit(&mut self, omega_cmd: &[f64; 4], h: f64) {
        let p = &self.params;
        let robot = self.body_pose(self.chassis);
        let paper = self.body_pose(self.paper);
        let chassis = BodyVars {
            first: 0,
            centre: robot.position(),
        };
        let sheet = BodyVars {
            first: 3,
            centre: paper.position(),
        };
        let velocity = |h: RigidBodyHandle| {
            let b = &self.world.bodies[h];
            [b.linvel().x, b.linvel().y, b.angvel()]
        };
        let sheet_lever = 0.5 * self.sheet.width.hypot(self.sheet.height);
        let robot_lever = (0..4)
            .map(|i| self.wheels[i].local.norm())
            .fold(0.0, f64::max);
        let axes: [Vector2<f64>; 4] = std::array::from_fn(|i| self.roll_dir(&self.wheels[i]));
        let points: [Vector2<f64>; 4] =
            std::array::from_fn(|i| self.contact_point(&self.wheels[i]));
        let problem = &mut self.problem;
        problem.reset(MAX_VARS, h);
        problem.body(
            &chassis,
            p.robot_mass_kg,
            p.robot_inertia_kg_m2,
            velocity(self.chassis),
            robot_lever,
        );
        let sheet_inertia =
            p.paper_mass_kg * (self.sheet.width.powi(2) + self.sheet.height.powi(2)) / 12.0;
        problem.body(
            &sheet,
            p.paper_mass_kg,
            sheet_inertia,
            velocity(self.paper),
            sheet_lever,
        );
        let mut spins = [SpinVar {
            var: 0,
            axis: Vector2::x(),
            radius: 0.0,
        }; 4];
        for (i, (w, cmd)) in self.wheels.iter_mut().zip(omega_cmd).enumerate() {
            w.command = *cmd;
            w.effective = w.drive.effective_command(w.command, w.integral);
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
                .motor_terms(w.command, w.integral, w.motor_torque, h);
            problem.scalar(6 + i, m.servo);
            problem.scalar(6 + i, m.emf);
            problem.push(6 + i, m.push_nm);
            // The threshold torque: Coulomb friction on the spin.
            problem.scalar(
                6 + i,
                Huber {
                    center: 0.0,
                    stiffness: p.implicit_rigidity_per_s * inertia,
                    limit: w.drive.params.threshold_torque_nm,
                },
            );
        }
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
        for i in 0..4 {
            let w = &self.wheels[i];
            let at = points[i];
            let f = w.paper_fraction;
            // The Hertz patch under this wheel's load of the moment: its tangential stiffness, its
            // half-length (the bristles' relaxation length) and its spin lever.
            let patch = self.patches[i].at_load(w.normal.max(f64::MIN_POSITIVE));
            let patch_k = oring::tangential_stiffness(p.oring.shore_a_hardness, &patch);
            let half_length = patch.half_length_m;
            let lever = if p.oring.spin_friction {
                patch.spin_lever_m()
            } else {
                0.0
            };
            // The O-ring patch on the sheet [0] and on the desk [1], each with its share of the load
            // and of the patch.
            let rolling = (w.drive.radius_m * w.omega).abs();
            for (side, share, mu) in [(0, f, p.ring_on_paper), (1, 1.0 - f, p.ring_on_desk)] {
                let normal = share * w.normal;
                if normal <= 0.0 {
                    continue;
                }
                let surface = (side == 0).then_some(&sheet);
                let k = match p.oring.tangential {
                    TangentialLaw::Brush => {
                        let mu = if w.sliding[side] {
                            mu.mu_kinetic
                        } else {
                            mu.mu_static
                        };
                        problem.compliant_contact(
                            &chassis,
                            surface,
                            at,
                            Some(&spins[i]),
                            &ContactLaw {
                                stiffness_n_per_m: share * patch_k,
                                limit_n: mu * normal,
                                shape: ForceShape::Brush,
                                deflection: w.deflection[side],
                                renewal: ContactLaw::renewal(h, rolling, half_length),
                                spin_lever_m: lever,
                            },
                        )
                    }
                    TangentialLaw::Rigid => {
                        let c = problem.stick_stiffness(&chassis, surface, at, Some(&spins[i]));
                        let k = problem.compliant_contact(
                            &chassis,
                            surface,
                            at,
                            Some(&spins[i]),
                            &ContactLaw {
                                stiffness_n_per_m: c / h,
                                limit_n: mu.mu_static * normal,
                                shape: ForceShape::Huber,
                                deflection: [0.0; 3],
                                renewal: 1.0,
                                spin_lever_m: lever,
                            },
                        );
                        if problem.start_slip(k).norm() > stick {
                            problem.set_limit(k, mu.mu_kinetic * normal);
                        }
                        k
                    }
                };
                placed.push(Placed {
                    k,
                    wheel: Some((i, side)),
                    slider: self.chassis,
                    surface: (side == 0).then_some(self.paper),
                    at,
                });
            }
            // The wheel's load on the sheet presses the sheet onto the desk right under the wheel.
            if let Some(k) = add(problem, &sheet, None, at, f * w.normal, p.paper_on_desk) {
                placed.push(Placed {
                    k,
                    wheel: None,
                    slider: self.paper,
                    surface: None,
                    at,
                });
            }
        }
        let share_n = p.paper_mass_kg * p.gravity_m_s2 / self.weight_points.len() as f64;
        for q in &self.weight_points {
            let at = paper.transform_point(*q);
            if let Some(k) = add(problem, &sheet, None, at, share_n, p.paper_on_desk) {
                placed.push(Placed {
                    k,
                    wheel: None,
                    slider: self.paper,
                    surface: None,
                    at,
                });
            }
        }
        // Guess: the last step's change of velocity again (steady acceleration).
        let start = problem.start();
        let guess: [f64; MAX_DOFS] = std::array::from_fn(|i| start[i] + self.last_change[i]);
        let solution = problem.solve_from(
            &guess,
            &NewtonSettings {
                tolerance_m_s: p.newton_tolerance_m_s,
                max_iterations: p.newton_max_iterations,
            },
        );
        self.last_change = std::array::from_fn(|i| solution.x[i] - start[i]);
        let mut touched = [[false; 2]; 4];
        for w in &mut self.wheels {
            w.force = Vector2::zeros();
            w.spin_torque = 0.0;
            w.utilisation = 0.0;
        }
        let mut worst = 0.0f64;
        for &Placed {
            k,
            wheel,
            slider,
            surface,
            at,
        } in &placed
        {
            let force = problem.force(k, &solution.x);
            let torque = problem.torque(k, &solution.x);
            let used = problem.utilisation(k, &solution.x);
            worst = worst.max(used);
            if let Some((i, side)) = wheel {
                let w = &mut self.wheels[i];
                w.force += force;
                w.spin_torque += torque;
                w.utilisation = w.utilisation.max(used);
                let (z, sliding) = problem.deflection(k, &solution.x);
                w.deflection[side] = z;
                w.sliding[side] = sliding;
                touched[i][side] = true;
            }
            let impulse = vec_to_glam(force * h);
            let at = vec_to_glam(at);
            let b = &mut self.world.bodies[slider];
            b.apply_impulse_at_point(impulse, at, true);
            b.apply_torque_impulse(torque * h, true);
            if let Some(s) = surface {
                let b = &mut self.world.bodies[s];
                b.apply_impulse_at_point(-impulse, at, true);
                b.apply_torque_impulse(-torque * h, true);
            }
        }
        for (i, w) in self.wheels.iter_mut().enumerate() {
            // A patch that left a surface starts afresh there.
            for (side, touched) in touched[i].iter().enumerate() {
                if !touched {
                    w.deflection[side] = [0.0; 3];
                    w.sliding[side] = false;
                }
            }
            let next = solution.x[6 + i];
            w.motor_torque = w
                .drive
                .torque_after(w.command, w.integral, w.motor_torque, next, h);
            w.omega = next;
            w.integral = w.drive.advance_integral(w.integral, w.command, w.omega, h);
            w.rolling_force = w.force.dot(&spins[i].axis);
        }
        self.placed = placed;
        self.world.step();
        let s = &mut self.stats;
        s.unsettled_steps += !solution.converged as u64;
        s.max_limit_ratio = s.max_limit_ratio.max(worst);
        s.newton_iterations += solution.iterations as u64;
        s.max_newton_iterations = s.max_newton_iterations.max(solution.iterations);
    }
}

impl Plant for PhysicsPlant {
    fn state(&self) -> PlantState {
        PlantState {
            time: self.time,
            paper: self.body_pose(self.paper),
            robot: self.body_pose(self.chassis),
        }
    }

    fn advance(&mut self, omega_cmd: &[f64; 4], duration: f64) -> Result<(), PlantError> {
        if !(duration.is_finite() && duration >= 0.0) || omega_cmd.iter().any(|w| !w.is_finite()) {
            return Err(PlantError::BadCommand(format!(
                "ω = {omega_cmd:?} for {duration} s"
            )));
        }
        // Equal steps no longer than dt_s that end exactly at `duration` (1e-9 absorbs rounding in
        // durations that are whole multiples of dt_s).
        if duration == 0.0 {
            return Ok(());
        }
        let n = (duration / self.params.dt_s - 1e-9).ceil().max(1.0) as u64;
        let h = duration / n as f64;
        for _ in 0..n {
            self.step_once(omega_cmd, h);
            let s = self.state();
            if !s.is_finite() || self.wheels.iter().any(|w| !w.omega.is_finite()) {
                return Err(PlantError::Diverged { time: self.time });
            }
        }
        Ok(())
    }

    fn wheel_contacts(&self) -> Option<[WheelContact; 4]> {
        Some(self.last_contacts)
    }

    fn step_s(&self) -> f64 {
        self.params.dt_s
    }

    fn current_losses(&self) -> Vec<DriveLoss> {
        self.drive_losses()
    }

    fn first_loss(&self) -> Option<DriveLoss> {
        self.first_drive_loss()
    }

    fn slip_distances(&self) -> [f64; 4] {
        PhysicsPlant::slip_distances(self)
    }

    fn physics_stats(&self) -> Option<PhysicsStats> {
        Some(self.stats())
    }
}

impl std::fmt::Debug for PhysicsPlant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PhysicsPlant")
            .field("state", &self.state())
            .field("stats", &self.stats)
            .finish()
    }
}
