//! [`PhysicsPlant`]: the Mobipulator on a sheet on a desk, in rapier2d, seen from above.
//!
//! The plant is a scene (`scene`: the desk, the sheet and the chassis as rapier bodies, the four
//! wheels with their chassis loads, the list of friction contacts) stepped by one of two step solvers
//! (`solver`, chosen by [`SolverKind`]). There are no colliders: every interaction is friction.
//!
//! A wheel's contact slip is the chassis's velocity at the contact point minus the surface's, minus
//! the rim speed r·ω along the rolling direction, and (with spin friction) the patch's yaw rate on
//! the surface. Its spin ω has the drivetrain of `drivetrain`, and the ground force acts back on it.
//! Every friction force stays inside its limit.
//!
//! * Implicit solver (the default, `implicit_solver`): one convex problem per step, with the O-ring
//!   patch mechanics (brush compliance, the combined limit surface of sliding and twisting) and the
//!   motor's electrical lag.
//! * Joint solver (`joint_solver`): rapier joints and PGS, re-solved until Coulomb's law and the
//!   drivetrain modes hold; rigid point contacts (its module doc lists what it lacks).
//!
//! Here: the step loop, and what both solvers share after a step: the surfaces and loads measured
//! again, the wheels' contacts as reported, the slip integrals, and the judgement of
//! dual-differential drive.
//!
//! With tolerances ([`super::WheelTolerance`]) the eight rolling constraints of the four wheels are
//! inconsistent on the six freedoms of robot and sheet: the wheels fight and something slips. No
//! velocity or pose is ever set and no noise is added.
//!
//! Not here: the camera, the controller, or deciding what to do when drive is lost (the caller reads
//! [`PhysicsPlant::drive_losses`]).

use super::params::{PhysicsError, PhysicsParams};
use super::scene::Scene;
use super::solver::{solver_for, world_for, StepSolver};
use super::stepping::{local_error, Motion, StepControl, StepEvent, StepStats};
use crate::model::{RobotGeometry, Sheet, WheelRole, WHEEL_ROLES};
use crate::plant::{
    DriveLoss, DriveLossReason, Observation, Plant, PlantError, PlantState, Surface, WheelContact,
};

/// Running figures of the solver, over the steps accepted: a step rejected (`reject_event_steps`)
/// is undone with the figures it added, its Newton iterations and PGS sweeps included, and only
/// `step_lengths` counts it (`rejected`).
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
    /// The step lengths taken and why steps were cut short.
    pub step_lengths: StepStats,
}

impl PhysicsStats {
    /// Solver iterations per step: Newton iterations (implicit solver) or PGS sweeps (joint solver).
    pub fn iterations_per_step(&self) -> f64 {
        (self.newton_iterations + self.pgs_sweeps) as f64 / self.steps.max(1) as f64
    }
}

/// The physics plant. See the module doc.
pub struct PhysicsPlant {
    scene: Scene,
    solver: Box<dyn StepSolver>,
    time: f64,
    last_contacts: [WheelContact; 4],
    stats: PhysicsStats,
    first_loss: Option<DriveLoss>,
    /// ∫ slip speed dt per wheel since the start (m).
    slip_distance: [f64; 4],
    /// Per wheel, the current spell of slip above the hand threshold: (end time of its first step (s),
    /// fastest slip so far (m/s)).
    slip_spell: [Option<(f64, f64)>; 4],
    /// The step lengths.
    steps: StepControl,
    /// The robot's farthest wheel from its centre and the sheet's half-diagonal (m): the levers at
    /// which a yaw rate's change counts in a step's error estimate.
    levers: [f64; 2],
    /// Per sheet-on-desk contact (the weight points, then under each wheel), whether the sheet slides
    /// there (faster than `stick_speed_m_s`) after the last step.
    sheet_kinetic: Vec<bool>,
    /// The closed loop's local error bounds (m, [`Plant::set_feedback_tracking`]):
    /// `escape_step_error_m`, and `closed_loop_step_error_m` while it tracks the path; the open
    /// loop keeps `step_error_m` throughout.
    bounds: [f64; 2],
    /// A wheel whose utilisation of its limit surface is at least this after a step is near its
    /// stick/slip boundary: the next step is planned under `near_slip_step_error_m`.
    near_slip_utilisation: f64,
    /// The state before the step under way, to take it again shorter if it is rejected.
    saved: Option<Box<Saved>>,
}

/// Everything a step changes, as it stood before the step (an adaptive step that is rejected is
/// taken again from here).
struct Saved {
    time: f64,
    bodies: [rapier2d_f64::prelude::RigidBody; 2],
    wheels: [super::scene::Wheel; 4],
    last_contacts: [WheelContact; 4],
    stats: PhysicsStats,
    first_loss: Option<DriveLoss>,
    slip_distance: [f64; 4],
    slip_spell: [Option<(f64, f64)>; 4],
    sheet_kinetic: Vec<bool>,
}

/// A patch whose utilisation of its limit surface is at least this slides (1 to rounding; the brush
/// curve is within 1e-6 of its limit over the last 1 % of its adhesion zone).
pub(crate) const SLIDING_UTILISATION: f64 = 1.0 - 1e-6;

impl PhysicsPlant {
    /// Builds the scene at rest in `initial` (its time is the plant's start time).
    pub fn new(
        nominal: RobotGeometry,
        sheet: Sheet,
        params: &PhysicsParams,
        initial: PlantState,
    ) -> Result<Self, PhysicsError> {
        // Validation first: the world's settings come from the parameters.
        Scene::check(&nominal, &sheet, params, &initial)?;
        let mut scene = Scene::new(world_for(params), nominal, sheet, params, &initial)?;
        let solver = solver_for(&mut scene, params);
        let last_contacts = scene.report_contacts();
        let implicit = &params.implicit;
        let steps = if params.adaptive_steps() {
            StepControl::new(implicit.min_dt_s, implicit.max_dt_s, implicit.step_error_m)
                .with_rejection(implicit.reject_event_steps)
                .with_near_slip_bound(implicit.near_slip_step_error_m.unwrap_or(f64::INFINITY))
        } else {
            StepControl::new(params.dt_s, params.dt_s, f64::INFINITY)
        };
        let levers = [
            scene
                .wheels
                .iter()
                .map(|w| w.local.norm())
                .fold(0.0, f64::max),
            0.5 * scene.sheet.width.hypot(scene.sheet.height),
        ];
        let mut plant = Self {
            scene,
            solver,
            time: initial.time,
            last_contacts,
            stats: PhysicsStats::default(),
            first_loss: None,
            slip_distance: [0.0; 4],
            slip_spell: [None; 4],
            steps,
            levers,
            sheet_kinetic: Vec::new(),
            bounds: [
                implicit.escape_step_error_m,
                implicit.closed_loop_step_error_m,
            ],
            near_slip_utilisation: implicit.near_slip_utilisation,
            saved: None,
        };
        plant.update_sheet_kinetic();
        Ok(plant)
    }

    /// The bodies' velocities and the rims' speeds now, for a step's error estimate.
    fn motion(&self) -> Motion {
        let velocity = |h: rapier2d_f64::prelude::RigidBodyHandle| {
            let b = &self.scene.world.bodies[h];
            [b.linvel().x, b.linvel().y, b.angvel()]
        };
        Motion {
            bodies: [velocity(self.scene.chassis), velocity(self.scene.paper)],
            rims: self
                .scene
                .wheels
                .each_ref()
                .map(|w| w.drive.radius_m * w.omega),
        }
    }

    /// Which wheels' patches slide (on their limit surface) after the last step.
    fn sliding(&self) -> [bool; 4] {
        self.scene
            .wheels
            .each_ref()
            .map(|w| w.utilisation >= SLIDING_UTILISATION)
    }

    /// Measures where the sheet slides on the desk: at each weight point, and under each wheel that
    /// stands on it.
    fn update_sheet_kinetic(&mut self) {
        let scene = &self.scene;
        let stick = scene.params.stick_speed_m_s;
        let paper = scene.body_pose(scene.paper);
        let slides = |at| scene.velocity_at(scene.paper, at).norm() > stick;
        self.sheet_kinetic.clear();
        for q in &scene.weight_points {
            self.sheet_kinetic.push(slides(paper.transform_point(*q)));
        }
        for w in &scene.wheels {
            self.sheet_kinetic
                .push(w.paper_fraction > 0.0 && slides(scene.contact_point(w)));
        }
    }

    fn check_finite(&self) -> Result<(), PlantError> {
        let s = self.state();
        if !s.is_finite() || self.scene.wheels.iter().any(|w| !w.omega.is_finite()) {
            return Err(PlantError::Diverged { time: self.time });
        }
        Ok(())
    }

    /// One step of `h` seconds, then what it tells the step lengths: its error estimate and any
    /// event (an edge crossing, a stick/slip change). An adaptive step longer than the shortest in
    /// which an event happened, whose error estimate is over the rejection limit, or whose state is
    /// not finite is rejected: the state goes back to the step's start and `Ok(false)` asks for the
    /// step again at the length the step control chose after it (`stepping`).
    fn controlled_step(&mut self, omega_cmd: &[f64; 4], h: f64) -> Result<bool, PlantError> {
        let may_reject = self.steps.may_reject(h);
        if may_reject {
            self.save();
        }
        let before = self.motion();
        let sliding = self.sliding();
        let fractions = self.scene.wheels.each_ref().map(|w| w.paper_fraction);
        let kinetic = std::mem::take(&mut self.sheet_kinetic);
        self.step_once(omega_cmd, h);
        if let Err(e) = self.check_finite() {
            if !may_reject {
                return Err(e);
            }
            self.restore();
            self.steps.rejected(h, f64::INFINITY, true);
            self.stats.step_lengths = self.steps.stats;
            return Ok(false);
        }
        let error = local_error(h, &before, &self.motion(), self.levers);
        let before_kinetic = kinetic.clone();
        self.sheet_kinetic = kinetic;
        self.update_sheet_kinetic();
        // A patch that starts or stops touching the sheet or the desk: a contact appears or goes.
        // While it straddles the edge its share moves with it, smoothly, under the error estimate.
        let touches = |f: f64| (f > 0.0, f < 1.0);
        let edge = self
            .scene
            .wheels
            .iter()
            .zip(fractions)
            .any(|(w, f)| touches(w.paper_fraction) != touches(f));
        let event = if edge {
            Some(StepEvent::Edge)
        } else if self.sliding() != sliding || self.sheet_kinetic != before_kinetic {
            Some(StepEvent::StickSlip)
        } else {
            None
        };
        if may_reject && self.steps.rejects(error, event.is_some()) {
            self.restore();
            self.steps.rejected(h, error, event.is_some());
            self.stats.step_lengths = self.steps.stats;
            return Ok(false);
        }
        let share_change = self
            .scene
            .wheels
            .iter()
            .zip(fractions)
            .map(|(w, f)| (w.paper_fraction - f).abs())
            .fold(0.0, f64::max);
        let near_slip = self
            .scene
            .wheels
            .iter()
            .any(|w| w.utilisation >= self.near_slip_utilisation);
        self.steps.set_near_slip(near_slip);
        self.steps.step_taken(h, error, share_change, event);
        self.stats.step_lengths = self.steps.stats;
        Ok(true)
    }

    /// Tells the step lengths of a new command: the fastest any rim can change its speed under it.
    fn command_changed(&mut self, omega_cmd: &[f64; 4]) {
        let rim_acceleration = self
            .scene
            .wheels
            .iter()
            .zip(omega_cmd)
            .map(|(w, cmd)| w.drive.radius_m * w.drive.command_acceleration(cmd - w.command))
            .fold(0.0, f64::max);
        self.steps.command_changed(rim_acceleration);
    }

    /// Keeps the state before a step that may be rejected (its buffers are reused).
    fn save(&mut self) {
        let world = &self.scene.world;
        let (paper, chassis) = (self.scene.paper, self.scene.chassis);
        // The first save allocates the buffers (the bodies and wheels have no empty value), every
        // save fills them.
        let s = self.saved.get_or_insert_with(|| {
            Box::new(Saved {
                time: 0.0,
                bodies: [world.bodies[paper].clone(), world.bodies[chassis].clone()],
                wheels: self.scene.wheels.clone(),
                last_contacts: self.last_contacts,
                stats: self.stats,
                first_loss: None,
                slip_distance: [0.0; 4],
                slip_spell: [None; 4],
                sheet_kinetic: Vec::new(),
            })
        });
        s.time = self.time;
        s.bodies[0].clone_from(&world.bodies[paper]);
        s.bodies[1].clone_from(&world.bodies[chassis]);
        s.wheels.clone_from(&self.scene.wheels);
        s.last_contacts = self.last_contacts;
        s.stats = self.stats;
        s.first_loss = self.first_loss;
        s.slip_distance = self.slip_distance;
        s.slip_spell = self.slip_spell;
        s.sheet_kinetic.clone_from(&self.sheet_kinetic);
        self.solver.save();
    }

    /// Puts back the state [`Self::save`] kept.
    fn restore(&mut self) {
        let Some(s) = &self.saved else {
            return;
        };
        let (paper, chassis) = (self.scene.paper, self.scene.chassis);
        self.time = s.time;
        self.scene.world.bodies[paper].clone_from(&s.bodies[0]);
        self.scene.world.bodies[chassis].clone_from(&s.bodies[1]);
        self.scene.wheels.clone_from(&s.wheels);
        self.last_contacts = s.last_contacts;
        self.stats = s.stats;
        self.first_loss = s.first_loss;
        self.slip_distance = s.slip_distance;
        self.slip_spell = s.slip_spell;
        self.sheet_kinetic.clone_from(&s.sheet_kinetic);
        self.solver.restore();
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
                        self.time - onset >= self.scene.params.hand_slip_duration_s - 1e-9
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

    fn step_once(&mut self, omega_cmd: &[f64; 4], h: f64) {
        self.scene.world.integration_parameters.dt = h;
        // The surfaces were measured at the end of the last step (or by `new`); nothing has moved since.
        self.solver
            .step(&mut self.scene, omega_cmd, h, &mut self.stats);
        self.time += h;
        self.stats.steps += 1;
        // Surfaces as they stand after the step, and the loads they give (a robot that stood at the
        // start is not tipped by a sheet's thickness; if it were, it keeps its last loads).
        self.scene.classify();
        let _ = self.scene.update_loads();
        self.last_contacts = self.scene.report_contacts();
        for (i, w) in self.scene.wheels.iter().enumerate() {
            if w.utilisation > self.stats.max_utilisation {
                self.stats.max_utilisation = w.utilisation;
                self.stats.max_utilisation_wheel = i;
                self.stats.max_utilisation_time = self.time;
            }
        }
        for (d, c) in self.slip_distance.iter_mut().zip(&self.last_contacts) {
            *d += c.slip_speed * h;
        }
        let threshold = self.scene.params.hand_slip_threshold_m_s;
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
}

impl Plant for PhysicsPlant {
    fn state(&self) -> PlantState {
        PlantState {
            time: self.time,
            paper: self.scene.body_pose(self.scene.paper),
            robot: self.scene.body_pose(self.scene.chassis),
        }
    }

    fn advance(&mut self, omega_cmd: &[f64; 4], duration: f64) -> Result<(), PlantError> {
        self.advance_observed(omega_cmd, duration, f64::INFINITY, &mut |_| false)
            .map(|_| ())
    }

    fn advance_observed(
        &mut self,
        omega_cmd: &[f64; 4],
        duration: f64,
        every: f64,
        observe: &mut dyn FnMut(&Observation) -> bool,
    ) -> Result<bool, PlantError> {
        if !(duration.is_finite() && duration >= 0.0) || omega_cmd.iter().any(|w| !w.is_finite()) {
            return Err(PlantError::BadCommand(format!(
                "ω = {omega_cmd:?} for {duration} s"
            )));
        }
        if duration == 0.0 {
            return Ok(false);
        }
        let end = self.time + duration;
        let mut observed = self.time;
        // After a step: observe when `every` has passed since the last observation, or at the end
        // (1e-12 s absorbs rounding in the sum of the steps).
        let mut after_step = |plant: &mut Self| {
            let last = end - plant.time <= 1e-12;
            if last || plant.time - observed >= every - 1e-12 {
                observed = plant.time;
                observe(&Observation::of(plant))
            } else {
                false
            }
        };
        if !self.steps.adaptive() {
            // Equal steps no longer than dt_s that end exactly at `duration` (1e-9 absorbs rounding
            // in durations that are whole multiples of dt_s).
            let n = (duration / self.scene.params.dt_s - 1e-9).ceil().max(1.0) as u64;
            let h = duration / n as f64;
            for _ in 0..n {
                // Fixed steps are never rejected.
                self.controlled_step(omega_cmd, h)?;
                if after_step(self) {
                    return Ok(true);
                }
            }
            return Ok(false);
        }
        self.command_changed(omega_cmd);
        while end - self.time > 1e-12 {
            let h = self.steps.length(end - self.time);
            if !self.controlled_step(omega_cmd, h)? {
                continue;
            }
            if after_step(self) {
                return Ok(true);
            }
        }
        Ok(false)
    }

    fn wheel_contacts(&self) -> Option<[WheelContact; 4]> {
        Some(self.last_contacts)
    }

    fn step_s(&self) -> f64 {
        self.steps.longest_s()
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

    fn set_feedback_tracking(&mut self, tracking: bool) {
        if self.steps.adaptive() {
            let bound = self.bounds[tracking as usize];
            self.steps.set_bound(bound);
        }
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

#[cfg(test)]
mod tests {
    use super::super::stepping::{local_error, StepStats};
    use crate::plant::{Plant, PlantState};
    use crate::scenario::Scenario;
    use crate::sim::{LoopKind, PlantKind};

    use super::PhysicsPlant;

    fn plant() -> PhysicsPlant {
        Scenario::builtin_default()
            .trial(PlantKind::Physics, LoopKind::Open)
            .physics_plant()
            .expect("default plant")
    }

    /// The bits of everything the next steps read: poses, velocities, spins, the slip integrals.
    fn bits(p: &PhysicsPlant) -> Vec<u64> {
        let s = p.state();
        let mut out: Vec<f64> = vec![s.time];
        for pose in [s.paper, s.robot] {
            out.extend([pose.x, pose.y, pose.theta]);
        }
        let m = p.motion();
        out.extend(m.bodies.iter().flatten());
        out.extend(m.rims);
        out.extend(p.slip_distance);
        out.extend(p.scene.wheels.iter().map(|w| w.integral));
        out.into_iter().map(f64::to_bits).collect()
    }

    /// Trial 14 of the realistic R closed-loop scenario (batch seed 1), its plant at the start.
    fn realistic_plant() -> PhysicsPlant {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join("switch_r_closed_loop.toml");
        let template = crate::scenario::sampling::Template::load(&path).expect("scenario");
        let (seed, sc, _) = crate::batch::draw_trial(&template, 1, 14);
        crate::batch::trials::trial_setup(&sc.expect("valid draw"), seed)
            .physics_plant()
            .expect("plant")
    }

    /// The largest displacement between two states of the bodies, at the levers of the error
    /// estimate (m).
    fn apart(a: &PlantState, b: &PlantState, levers: [f64; 2]) -> f64 {
        [(a.robot, b.robot, levers[0]), (a.paper, b.paper, levers[1])]
            .iter()
            .map(|(p, q, lever)| {
                (p.x - q.x).hypot(p.y - q.y)
                    + crate::model::wrap_angle(p.theta - q.theta).abs() * lever
            })
            .fold(0.0, f64::max)
    }

    /// The wheel speeds of a drive like R's bracket repetitions at 0.1 s frame `frame`: reversed
    /// every 15 frames (1.5 s), changed a little at every frame.
    fn bracket_drive(frame: usize) -> [f64; 4] {
        let sign = if (frame / 15) % 2 == 0 { 1.0 } else { -1.0 };
        let wobble = 1.0 + 0.2 * ((frame as f64) * 0.7).sin();
        [-0.45, -0.02, -0.07, -0.43].map(|w| sign * wobble * w)
    }

    /// The adaptive step's estimate h/2·|Δv| against the step's actual local error: a step of h
    /// taken from a state, and two steps of h/2 from the same state; backward Euler's local error
    /// goes as h², so the step's own error is twice the difference of the two ends (Richardson).
    /// Driven as R's bracket repetitions drive (wheel speeds reversed every 1.5 s, changed at every
    /// 0.1 s frame), on the realistic robot whose feet slide there. Returns the ratios actual /
    /// estimate of the steps whose estimate is at least a tenth of the bound, without and with an
    /// event (stick/slip change) in the step. Steps under the local error bound `bound` (m).
    fn estimate_against_half_steps(bound: f64) -> (Vec<f64>, Vec<f64>) {
        let mut p = realistic_plant();
        p.steps.set_bound(bound);
        let (mut smooth, mut eventful) = (Vec::new(), Vec::new());
        for frame in 0..60 {
            let cmd = bracket_drive(frame);
            p.command_changed(&cmd);
            let end = p.time + 0.1;
            while end - p.time > 1e-12 {
                let h = p.steps.length(end - p.time);
                let before = p.motion();
                let sliding = p.sliding();
                p.save();
                p.step_once(&cmd, h);
                let whole = p.state();
                let estimate = local_error(h, &before, &p.motion(), p.levers);
                let event = p.sliding() != sliding;
                p.restore();
                p.step_once(&cmd, 0.5 * h);
                p.step_once(&cmd, 0.5 * h);
                let halves = p.state();
                p.restore();
                let actual = 2.0 * apart(&whole, &halves, p.levers);
                if estimate >= 0.1 * bound {
                    if event { &mut eventful } else { &mut smooth }.push(actual / estimate);
                }
                assert!(p.controlled_step(&cmd, h).expect("finite"));
            }
        }
        (smooth, eventful)
    }

    fn quantile(v: &mut [f64], q: f64) -> f64 {
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q).round() as usize]
    }

    #[test]
    fn the_error_estimate_is_the_step_s_error_against_two_half_steps() {
        let implicit = super::super::params::ImplicitParams::default();
        // The open loop's bound and the closed loop's in switching-point motions.
        for bound in [implicit.step_error_m, implicit.escape_step_error_m] {
            let (mut smooth, mut eventful) = estimate_against_half_steps(bound);
            let n = smooth.len();
            let (lo, mid, hi) = (
                quantile(&mut smooth, 0.1),
                quantile(&mut smooth, 0.5),
                quantile(&mut smooth, 0.9),
            );
            println!(
                "bound {bound:.0e} m: {n} steps without an event: actual / estimate 10 % {lo:.3}, \
                 median {mid:.3}, 90 % {hi:.3}; {} with one: median {:.3}, largest {:.3}",
                eventful.len(),
                if eventful.is_empty() {
                    f64::NAN
                } else {
                    quantile(&mut eventful, 0.5)
                },
                eventful.iter().copied().fold(f64::NAN, f64::max)
            );
            assert!(n > 100, "{n} steps judged");
            // To leading order backward Euler's position error is h/2·|Δv|: the ratio is about
            // one wherever the velocities change smoothly over the step.
            assert!((0.5..2.0).contains(&mid), "median {mid}");
        }
    }

    #[test]
    fn a_rejected_step_leaves_no_trace() {
        // Two plants driven alike; one takes each step twice, restoring the state between.
        let cmd = [3.0, 2.5, 3.2, 2.0];
        let (mut once, mut twice) = (plant(), plant());
        for k in 0..40 {
            let h = if k % 3 == 0 { 4e-3 } else { 1.5e-3 };
            once.step_once(&cmd, h);
            twice.save();
            twice.step_once(&[-cmd[0], 0.0, 1.0, 5.0], 2.0 * h);
            assert_ne!(
                bits(&once),
                bits(&twice),
                "step {k}: the other step moved nothing"
            );
            twice.restore();
            twice.step_once(&cmd, h);
            assert_eq!(bits(&once), bits(&twice), "step {k}");
            // And what the plant reports and its next events are judged against.
            assert_eq!(once.stats(), twice.stats(), "step {k}");
            assert_eq!(
                once.first_drive_loss(),
                twice.first_drive_loss(),
                "step {k}"
            );
            assert_eq!(once.slip_spell, twice.slip_spell, "step {k}");
            assert_eq!(once.last_contacts, twice.last_contacts, "step {k}");
            assert_eq!(once.sheet_kinetic, twice.sheet_kinetic, "step {k}");
        }
    }

    /// Trial 14's realistic plant driven as in [`estimate_against_half_steps`] through the plant's
    /// own step control, `reject_event_steps` on or off: the steps accepted with a change between
    /// sticking and sliding in them (a patch, or the sheet on the desk), how many of those were
    /// longer than `min_dt_s`, and the step-length figures.
    fn event_steps(reject: bool) -> (usize, usize, StepStats) {
        let mut p = realistic_plant();
        p.steps = p.steps.clone().with_rejection(reject);
        // 1e-9 relative: a step cut to land on an advance's end may be a rounding under min_dt_s.
        let shortest = p.scene.params.implicit.min_dt_s * (1.0 + 1e-9);
        let (mut events, mut longer) = (0, 0);
        for frame in 0..60 {
            let cmd = bracket_drive(frame);
            p.command_changed(&cmd);
            let end = p.time + 0.1;
            while end - p.time > 1e-12 {
                let h = p.steps.length(end - p.time);
                let (sliding, kinetic) = (p.sliding(), p.sheet_kinetic.clone());
                if !p.controlled_step(&cmd, h).expect("finite") {
                    continue;
                }
                if p.sliding() != sliding || p.sheet_kinetic != kinetic {
                    events += 1;
                    longer += usize::from(h > shortest);
                }
            }
        }
        (events, longer, p.stats().step_lengths)
    }

    #[test]
    fn with_rejection_every_stick_slip_change_is_crossed_by_a_shortest_step() {
        // Off, the step in which a patch starts or stops sliding keeps the length chosen before it;
        // on, such a step longer than `min_dt_s` is rejected and taken again from its start.
        let (events, longer, stats) = event_steps(false);
        println!("off: {events} stick/slip changes, {longer} in steps over min_dt_s");
        assert!(
            events > 0 && longer > 0,
            "off: {events} events, {longer} in longer steps"
        );
        assert_eq!(stats.rejected, 0);
        let (events, longer, stats) = event_steps(true);
        println!(
            "on: {events} stick/slip changes, {longer} in steps over min_dt_s; {} steps rejected, \
             {} for an event",
            stats.rejected, stats.rejected_for_event
        );
        assert!(events > 0, "on: no stick/slip change");
        assert_eq!(
            longer, 0,
            "on: {longer} of {events} events in a step over min_dt_s"
        );
        assert!(stats.rejected_for_event > 0, "{stats:?}");
        assert!(stats.rejected >= stats.rejected_for_event);
    }

    /// Realistic hexagon open-loop trial 17 (batch seed 1) replayed with the default steps to
    /// `switch_s`, then to `end_s` at fixed steps of `dt` (or the default's, `None`): the sheet's
    /// pose at the end and the steps after the switch.
    fn trial_17_from(
        switch_s: f64,
        end_s: f64,
        dt: Option<f64>,
        damper: super::super::params::DamperForm,
    ) -> (PlantState, u64) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join("hexagon_open_loop.toml");
        let template = crate::scenario::sampling::Template::load(&path).expect("scenario");
        let (seed, sc, _) = crate::batch::draw_trial(&template, 1, 17);
        let mut sc = sc.expect("valid draw");
        sc.file.physics.oring.damper = damper;
        let sc = Scenario::rebuild(sc).expect("valid scenario");
        let setup = crate::batch::trials::trial_setup(&sc, seed);
        let mut plant = setup.physics_plant().expect("plant");
        let mut sim = setup.kinematic_plant();
        let recording = crate::sim::open_loop::record(
            &mut setup.controller(),
            &mut sim,
            &setup.region(),
            end_s + 1.0,
            plant.step_s(),
        );
        let mut at_switch = None;
        for piece in recording.pieces.iter().take_while(|p| p.t < end_s - 1e-9) {
            match dt {
                Some(dt) if piece.t >= switch_s - 1e-9 => {
                    at_switch.get_or_insert(plant.stats.steps);
                    let n = (piece.duration / dt - 1e-9).ceil().max(1.0);
                    for _ in 0..n as usize {
                        assert!(plant
                            .controlled_step(&piece.omega, piece.duration / n)
                            .expect("finite"));
                    }
                }
                _ => {
                    if piece.t >= switch_s - 1e-9 {
                        at_switch.get_or_insert(plant.stats.steps);
                    }
                    plant.advance(&piece.omega, piece.duration).expect("finite");
                }
            }
        }
        (plant.state(), plant.stats.steps - at_switch.unwrap_or(0))
    }

    #[test]
    fn with_the_shear_rate_damper_the_sheet_s_drift_in_a_stick_slip_judder_converges_with_the_step()
    {
        // Trial 17's robot stands on two diagonal wheels (1.50 and 1.44 N; wheel 2 lifted, foot 3
        // at 10 mN) with all four on the sheet from 11.5 s: the two fight, foot 4's patch sticks
        // and slips at the chassis's ringing (O-rings μ_s 1.05, μ_k 0.57 on the paper), and each
        // judder kicks the sheet over the desk. With the default damper (τ on the slip) backward
        // Euler's own damping K·h comes beside the rubber's Kτ, the judder is weaker the longer
        // the step, and so is the sheet's drift: from the same state at 11.9 s to 27.9 s fixed
        // 0.5 ms steps end the sheet 2.3 mm from 1/32 ms steps. With the damper at τ − h on the
        // bristles' shear rate (`[physics.oring] damper = "shear_rate"`,
        // `implicit::ContactLaw::step_damping_time`) the judder's damping is the rubber's at any
        // step up to τ: 0.25 ms, 0.5 ms and the default steps 0.17, 0.21 and 0.21 mm off.
        use super::super::params::DamperForm::{ShearRate, Slip};
        let (switch, end) = (11.9, 27.9);
        let (fine, _) = trial_17_from(switch, end, Some(1.0 / 32_000.0), ShearRate);
        // The default damper on the slip, at 0.5 ms: outside.
        let (fine_slip, _) = trial_17_from(switch, end, Some(1.0 / 32_000.0), Slip);
        let (s, _) = trial_17_from(switch, end, Some(5e-4), Slip);
        let apart = (s.paper.position() - fine_slip.paper.position()).norm();
        println!(
            "on the slip, 0.5 ms: the sheet {:.3} mm from 1/32 ms",
            apart * 1e3
        );
        assert!(apart > 1e-3, "{apart} m");
        for dt in [Some(2.5e-4), Some(5e-4), None] {
            let (s, steps) = trial_17_from(switch, end, dt, ShearRate);
            let apart = (s.paper.position() - fine.paper.position()).norm();
            let turned = crate::model::wrap_angle(s.paper.theta - fine.paper.theta).abs();
            println!(
                "{dt:?}: {steps} steps, the sheet {:.3} mm and {:.4}° from 1/32 ms steps",
                apart * 1e3,
                turned.to_degrees()
            );
            assert!(
                apart < 0.5e-3 && turned < 0.1f64.to_radians(),
                "{dt:?}: {apart} m, {turned} rad"
            );
        }
    }
}
