//! Coulomb friction as a rapier constraint: one [`CoulombContact`] per contact point.
//!
//! A contact is an impulse joint between the body underneath ("surface", joint body 1) and the body on
//! top ("slider", body 2) with no locked axes and two velocity motors, along the joint frame's x and y,
//! each driving the relative velocity of the two bodies at the contact point towards its target with a
//! force limit. That is Coulomb friction: the solver finds the force that stops the slip if that force
//! is within the limit (stick), else the limit acts (slide). The limit is μ_s·N while the contact sticks
//! and μ_k·N while it slides (slip speed above `stick_speed_m_s` at the start of the step).
//!
//! Two kinds of contact ([`Aim`]):
//! * plain (sheet on desk): targets zero; the frame is turned every step so that its x axis lies along
//!   the slip (sliding) or along the last step's force (sticking);
//! * wheel: the frame is the wheel's (x = rolling direction, y = axle); x carries the drivetrain's row
//!   law (target rim speed and compliance, see `drivetrain`), y targets zero lateral slip.
//!
//! rapier clamps each motor axis on its own, so the reachable forces form a box in the joint frame
//! (√2·μN along a square's diagonals), not a circle. The box is kept inside the circle:
//! * a sliding contact gets a box that is a single point of the circle: μ_k·N opposite to the slip.
//!   Plain contacts: frame x along the slip, limits (μ_k·N, 0). Wheel contacts: limits whose corner lies
//!   on the circle opposite to the slip, which both axes reach while the wheel slides;
//! * a sticking contact gets the μ_s·N square (plain contacts: its x axis along the last step's force,
//!   where the square touches the circle);
//! * after a solve, a contact whose force left the circle, or a sliding contact whose slip at the end
//!   of the solve turned away from the direction its force was set against (by more than
//!   [`SLIP_ANGLE_TOLERANCE`], when that misdirects more than [`SLIP_FORCE_TOLERANCE_N`]), gets the box
//!   aimed at that force or against that slip, and the step is
//!   solved again from a snapshot of bodies and joints taken before the solve ([`solve_step`]). Coulomb's
//!   law (force against the slip at the end of the step, stick inside the circle) then holds in every
//!   accepted step unless the re-solve budget runs out, which [`StepReport`] counts;
//! * a sliding contact whose slip reversed within the solve sticks (static square) and the step is
//!   solved again: kinetic friction stopped it. Re-aiming against the reversed slip would flip it back
//!   and forth and keep the contact sliding for ever.
//!
//! Contacts are re-anchored at the contact point every step (frames rebuilt from the bodies' poses), so
//! they never pull bodies back to an old position: they act on velocities only.
//!
//! Not here: where contacts are or what loads them (`plant`, `contact`).

use nalgebra::Vector2;
use rapier2d_f64::prelude::{
    GenericJoint, ImpulseJointHandle, ImpulseJointSet, JointAxesMask, JointAxis, MotorModel,
    PhysicsWorld, RigidBodyHandle, RigidBodySet, Vector,
};

use super::convert::{pose_at, vec_from_glam, vec_to_glam};
use super::drivetrain::RowLaw;
use super::params::FrictionPair;

/// A contact whose force exceeds its limit by more than this fraction is re-solved (dimensionless).
pub(crate) const CIRCLE_TOLERANCE: f64 = 1e-6;

/// A sliding contact whose end-of-step slip turned by more than this from the direction its force was
/// set against is re-solved (rad). 1 mrad: the force's direction error costs at most 1e-3·μN sideways.
pub(crate) const SLIP_ANGLE_TOLERANCE: f64 = 1e-3;

/// ... unless that misdirects less force than this (N): μN·angle below 0.1 mN, 2 % of the 4.5 g sheet's
/// weight and ~0.02 % of the ≈0.5 N that move it. Without it the sheet's weight points (μN ≈ 3 mN),
/// whose slip turns by a milliradian per step whenever the sheet turns, asked for a re-solve in every
/// step of a hexagon.
pub(crate) const SLIP_FORCE_TOLERANCE_N: f64 = 1e-4;

/// How many of a step's solves may ask for a re-solve because a sliding contact's slip turned
/// (a force outside its circle, or a slip that reversed, may ask in every solve). The sheet slides
/// at ≈1 cm/s under light contacts whose end-of-solve slip turns by 0.05–0.9 rad per re-aim; chasing
/// that direction did not converge and spent the whole re-solve budget in most steps of a realistic
/// robot's hexagon. One re-aim puts each sliding force against the slip of the first solve.
pub(crate) const SLIP_TURN_PASSES: usize = 1;

/// What a re-solve changes on one contact.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fix {
    /// Aim the limits at this force (world, N): it left the circle.
    Force(Vector2<f64>),
    /// Aim the limits against this slip (world, m/s): it turned.
    Slip(Vector2<f64>),
    /// A sliding contact whose slip reversed within the step: kinetic friction stopped it, so it
    /// sticks (static limits).
    Stick,
}

/// Solver settings shared by all contacts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FrictionConfig {
    /// Slip speed (m/s) that separates sticking from sliding.
    pub(crate) stick_speed_m_s: f64,
    /// rapier velocity-motor damping factor (1/s): how rigid a no-slip constraint is.
    pub(crate) rigidity_per_s: f64,
    /// A sliding contact's slip may turn by more than [`SLIP_ANGLE_TOLERANCE`] without a re-solve if
    /// that misdirects less force than this (N); 0 re-solves every such turn.
    pub(crate) slip_force_tolerance_n: f64,
    /// Whether a sliding contact whose slip reversed within a solve sticks (`Fix::Stick`) rather
    /// than being re-aimed against the reversed slip.
    pub(crate) restick_on_reversal: bool,
}

impl FrictionConfig {
    #[cfg(test)]
    /// The given stick speed and rigidity with the default re-solve rules.
    pub(crate) fn new(stick_speed_m_s: f64, rigidity_per_s: f64) -> Self {
        Self {
            stick_speed_m_s,
            rigidity_per_s,
            slip_force_tolerance_n: SLIP_FORCE_TOLERANCE_N,
            restick_on_reversal: true,
        }
    }
}

/// How a contact's frame is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Aim {
    /// A plain contact: frame along the slip or the last force; both axes target zero.
    Plain,
    /// A wheel: frame x along the rolling direction `axis` (world, unit); `rolling_m_s` is the current
    /// rim speed r·ω (m/s), so that slip is measured beyond rolling; `law` is the row law of x.
    Wheel {
        /// Rolling direction, world (unit).
        axis: Vector2<f64>,
        /// Current rim speed r·ω (m/s).
        rolling_m_s: f64,
        /// The drivetrain's law for the x row.
        law: RowLaw,
    },
}

/// One point contact with Coulomb friction between two rapier bodies.
#[derive(Debug, Clone)]
pub(crate) struct CoulombContact {
    joint: ImpulseJointHandle,
    surface: RigidBodyHandle,
    slider: RigidBodyHandle,
    aim: Aim,
    /// World direction of the joint frame's x axis (unit).
    axis: Vector2<f64>,
    /// Contact point, world (m).
    anchor: Vector2<f64>,
    /// Normal load (N).
    normal: f64,
    /// Friction coefficient in use this step (dimensionless).
    mu: f64,
    /// Force limits along the frame's x and y this step (N).
    bounds: [f64; 2],
    sliding: bool,
    enabled: bool,
    /// Friction force on the slider over the last solve, world (N).
    force: Vector2<f64>,
    /// Slip (slider minus surface velocity at the contact, minus rolling) at the start of the step (m/s).
    slip_start: Vector2<f64>,
    /// For a sliding contact: the slip direction its force is set against (world, unit).
    against: Vector2<f64>,
    /// The fix the last check asked for.
    pending: Option<Fix>,
    /// Slip speed separating stick from slide (m/s), from the last prepare.
    stick_speed: f64,
    /// Static coefficient of the pair, from the last prepare (dimensionless).
    mu_static: f64,
    /// The re-solve rules of the last prepare (see [`FrictionConfig`]).
    slip_force_tolerance: f64,
    restick: bool,
}

fn angle_of(v: Vector2<f64>) -> f64 {
    v.y.atan2(v.x)
}

impl CoulombContact {
    /// Adds the joint to `joints`, unloaded and disabled until the first [`Self::prepare`].
    pub(crate) fn new(
        joints: &mut ImpulseJointSet,
        surface: RigidBodyHandle,
        slider: RigidBodyHandle,
    ) -> Self {
        let mut joint = GenericJoint::new(JointAxesMask::empty());
        joint.set_enabled(false);
        let joint = joints.insert(surface, slider, joint, true);
        Self {
            joint,
            surface,
            slider,
            aim: Aim::Plain,
            axis: Vector2::x(),
            anchor: Vector2::zeros(),
            normal: 0.0,
            mu: 0.0,
            bounds: [0.0; 2],
            sliding: false,
            enabled: false,
            force: Vector2::zeros(),
            slip_start: Vector2::zeros(),
            against: Vector2::x(),
            pending: None,
            stick_speed: 0.0,
            mu_static: 0.0,
            slip_force_tolerance: SLIP_FORCE_TOLERANCE_N,
            restick: true,
        }
    }

    /// Relative velocity (slider minus surface) at a world point (m/s).
    pub(crate) fn relative_velocity(
        &self,
        bodies: &RigidBodySet,
        point: Vector2<f64>,
    ) -> Vector2<f64> {
        let v = |h: RigidBodyHandle| {
            bodies
                .get(h)
                .map(|b| vec_from_glam(b.velocity_at_point(vec_to_glam(point))))
                .unwrap_or_default()
        };
        v(self.slider) - v(self.surface)
    }

    /// Sets this step's contact point (world, m), normal load (N), coefficients and aim, decides stick
    /// or slide from the current slip, and sets the frame and limits (see the module doc).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn prepare(
        &mut self,
        bodies: &RigidBodySet,
        joints: &mut ImpulseJointSet,
        anchor: Vector2<f64>,
        normal_n: f64,
        mu: FrictionPair,
        aim: Aim,
        config: &FrictionConfig,
    ) {
        self.anchor = anchor;
        self.aim = aim;
        self.normal = normal_n.max(0.0);
        let rolling = match aim {
            Aim::Plain => Vector2::zeros(),
            Aim::Wheel {
                axis, rolling_m_s, ..
            } => axis * rolling_m_s,
        };
        self.slip_start = self.relative_velocity(bodies, anchor) - rolling;
        let speed = self.slip_start.norm();
        self.stick_speed = config.stick_speed_m_s;
        self.mu_static = mu.mu_static;
        self.slip_force_tolerance = config.slip_force_tolerance_n;
        self.restick = config.restick_on_reversal;
        self.sliding = speed > config.stick_speed_m_s;
        self.mu = if self.sliding {
            mu.mu_kinetic
        } else {
            mu.mu_static
        };
        self.pending = None;
        if let Aim::Wheel { axis, .. } = aim {
            self.axis = axis;
        }
        if self.sliding {
            self.aim_against(self.slip_start);
        } else {
            if let (Aim::Plain, true) = (aim, self.force.norm() > 0.0) {
                // Sticking: the needed force changes little from step to step; aim along the last.
                self.axis = self.force.normalize();
            }
            self.bounds = [self.limit(); 2];
        }
        let enable = self.limit() > 0.0;
        if !enable {
            self.force = Vector2::zeros();
        }
        if enable || self.enabled {
            self.enabled = enable;
            self.write_joint(bodies, joints, config.rigidity_per_s);
        }
    }

    /// Limits that let only μ·N against `slip` (world): see the module doc.
    fn aim_against(&mut self, slip: Vector2<f64>) {
        let n = slip.norm();
        if n == 0.0 {
            return;
        }
        self.against = slip / n;
        match self.aim {
            Aim::Plain => {
                self.axis = self.against;
                self.bounds = [self.limit(), 0.0];
            }
            Aim::Wheel { .. } => self.bounds = self.corner_box(-self.against),
        }
    }

    /// Slip at the end of the last solve (m/s): relative velocity minus the rim speed the row law gives
    /// for the solved force (wheels), or the relative velocity (plain).
    pub(crate) fn end_slip(&self, bodies: &RigidBodySet) -> Vector2<f64> {
        let v = self.relative_velocity(bodies, self.anchor);
        match self.aim {
            Aim::Plain => v,
            Aim::Wheel { axis, law, .. } => {
                let rim = match law.damping {
                    Some(d) if d > 0.0 => law.target_m_s - self.force.dot(&axis) / d,
                    Some(_) => law.target_m_s,
                    None => law.target_m_s,
                };
                v - axis * rim
            }
        }
    }

    /// How far the last solve is from satisfying this contact's free rows: the largest end-of-solve
    /// slip along a frame axis whose force is inside its limit (m/s). A converged solve leaves only the
    /// motors' softening there (≈ force/(mass·rigidity), 1e-6 m/s here).
    pub(crate) fn residual(&self, bodies: &RigidBodySet) -> f64 {
        if !self.enabled {
            return 0.0;
        }
        let slip = self.end_slip(bodies);
        let normal_axis = Vector2::new(-self.axis.y, self.axis.x);
        let parts = [(self.axis, self.bounds[0]), (normal_axis, self.bounds[1])];
        parts
            .iter()
            .filter(|(axis, bound)| {
                *bound > 0.0 && self.force.dot(axis).abs() < bound * (1.0 - 1e-6)
            })
            .map(|(axis, _)| slip.dot(axis).abs())
            .fold(0.0, f64::max)
    }

    /// After a solve: whether this contact needs a re-solve (force outside the circle, a sliding contact
    /// whose slip reversed, or — when `re_aim` — one whose slip turned), remembering what to change.
    pub(crate) fn check(&mut self, bodies: &RigidBodySet, re_aim: bool) -> bool {
        self.pending = None;
        if !self.enabled {
            return false;
        }
        let slip = self.end_slip(bodies);
        let n = slip.norm();
        if self.outside_circle() {
            // Outside the circle: a contact that ended up slipping gets its force against the slip (it
            // broke away); one that held gets its box aimed at the force it needed.
            // "Slipping" here is any slip clearly above rounding (1e-9 m/s): a contact held at its limit
            // creeps, slower than the stick speed, and must then pull against that creep.
            self.pending = Some(if n > 1e-9 {
                Fix::Slip(slip)
            } else {
                Fix::Force(self.force)
            });
        } else if self.sliding && n > self.stick_speed {
            let cross = self.against.x * slip.y - self.against.y * slip.x;
            let angle = cross.atan2(self.against.dot(&slip));
            if self.restick && angle.abs() > std::f64::consts::FRAC_PI_2 {
                // The slip reversed: the kinetic force would have stopped it inside the step, and
                // re-aiming against the reversed slip only flips it back (a limit cycle that kept
                // feet sliding at ~1 mm/s). It sticks.
                self.pending = Some(Fix::Stick);
                return true;
            }
            // A turn that misdirects only a negligible force (light sheet contacts) is accepted.
            let misdirected = self.limit() * angle.abs().min(1.0);
            if re_aim
                && angle.abs() > SLIP_ANGLE_TOLERANCE
                && misdirected > self.slip_force_tolerance
            {
                self.pending = Some(Fix::Slip(slip));
            }
        }
        self.pending.is_some()
    }

    /// After the rewind: applies the fix the last [`Self::check`] asked for, and writes the contact's
    /// frame, law and limits back into its joint either way. The rewind restored the joints as they
    /// were before the step's first solve, so without the write-back the fixes of earlier passes
    /// (this contact's, or a drivetrain law set by [`Self::set_law`]) would be undone, and two
    /// contacts that each needed a fix took turns needing it until the budget ran out.
    pub(crate) fn apply_fix(
        &mut self,
        bodies: &RigidBodySet,
        joints: &mut ImpulseJointSet,
        rigidity: f64,
    ) {
        match self.pending.take() {
            None if !self.enabled => return,
            None => {}
            Some(Fix::Force(f)) => match self.aim {
                Aim::Plain => {
                    self.axis = f.normalize();
                    self.bounds = [self.limit(); 2];
                }
                Aim::Wheel { .. } => self.bounds = self.corner_box(f),
            },
            Some(Fix::Slip(slip)) => self.aim_against(slip),
            Some(Fix::Stick) => {
                self.sliding = false;
                self.mu = self.mu_static;
                if let (Aim::Plain, true) = (self.aim, self.force.norm() > 0.0) {
                    self.axis = self.force.normalize();
                }
                self.bounds = [self.limit(); 2];
            }
        }
        self.write_joint(bodies, joints, rigidity);
    }

    /// The box in the frame whose corner lies on the friction circle in direction `dir` (world).
    fn corner_box(&self, dir: Vector2<f64>) -> [f64; 2] {
        let limit = self.mu * self.normal;
        let n = dir.norm();
        if n == 0.0 {
            return [limit; 2];
        }
        let (c, s) = (
            dir.dot(&self.axis) / n,
            (self.axis.x * dir.y - self.axis.y * dir.x) / n,
        );
        [limit * c.abs(), limit * s.abs()]
    }

    /// Replaces the row law of a wheel contact (after a change of drivetrain mode).
    pub(crate) fn set_law(
        &mut self,
        bodies: &RigidBodySet,
        joints: &mut ImpulseJointSet,
        law: RowLaw,
        rigidity: f64,
    ) {
        if let Aim::Wheel { law: l, .. } = &mut self.aim {
            *l = law;
            if self.enabled {
                self.write_joint(bodies, joints, rigidity);
            }
        }
    }

    /// Whether the last solve's force left the friction circle.
    pub(crate) fn outside_circle(&self) -> bool {
        self.enabled && self.force.norm() > self.mu * self.normal * (1.0 + CIRCLE_TOLERANCE)
    }

    fn write_joint(&self, bodies: &RigidBodySet, joints: &mut ImpulseJointSet, rigidity: f64) {
        let (Some(b1), Some(b2)) = (bodies.get(self.surface), bodies.get(self.slider)) else {
            return;
        };
        let frame = pose_at(self.anchor, angle_of(self.axis));
        let frame1 = b1.position().inverse() * frame;
        let frame2 = b2.position().inverse() * frame;
        let Some(j) = joints.get_mut(self.joint, false) else {
            return;
        };
        j.data.set_enabled(self.enabled);
        j.data.set_local_frame1(frame1).set_local_frame2(frame2);
        let law = match self.aim {
            Aim::Plain => RowLaw {
                target_m_s: 0.0,
                damping: None,
            },
            Aim::Wheel { law, .. } => law,
        };
        // x: the drivetrain's law (a compliant velocity target) or a rigid no-slip target; y: rigid.
        match law.damping {
            Some(d) => {
                j.data
                    .set_motor(JointAxis::LinX, 0.0, law.target_m_s, 0.0, d);
                j.data
                    .set_motor_model(JointAxis::LinX, MotorModel::ForceBased);
            }
            None => {
                j.data
                    .set_motor(JointAxis::LinX, 0.0, law.target_m_s, 0.0, rigidity);
                j.data
                    .set_motor_model(JointAxis::LinX, MotorModel::AccelerationBased);
            }
        }
        j.data.set_motor(JointAxis::LinY, 0.0, 0.0, 0.0, rigidity);
        j.data
            .set_motor_model(JointAxis::LinY, MotorModel::AccelerationBased);
        j.data.set_motor_max_force(JointAxis::LinX, self.bounds[0]);
        j.data.set_motor_max_force(JointAxis::LinY, self.bounds[1]);
    }

    /// Reads the solved force. `substep_dt` is rapier's substep (s): the motor impulses it reports are
    /// those of the last substep.
    pub(crate) fn read(&mut self, joints: &ImpulseJointSet, substep_dt: f64) {
        if !self.enabled {
            self.force = Vector2::zeros();
            return;
        }
        let Some(j) = joints.get(self.joint) else {
            return;
        };
        // A motor whose limit is zero emits no solver row, so rapier leaves its last impulse in place.
        let impulse = |k: usize| {
            if self.bounds[k] > 0.0 {
                j.data.motors[k].impulse
            } else {
                0.0
            }
        };
        let (ix, iy) = (impulse(0), impulse(1));
        // rapier applies +impulse along the frame axis to body 1 and −impulse to body 2.
        let normal_axis = Vector2::new(-self.axis.y, self.axis.x);
        self.force = -(self.axis * ix + normal_axis * iy) / substep_dt;
    }

    /// Friction force on the slider over the last solve, world (N).
    pub(crate) fn force(&self) -> Vector2<f64> {
        self.force
    }

    /// The friction limit μ·N of the last step (N).
    pub(crate) fn limit(&self) -> f64 {
        self.mu * self.normal
    }

    #[cfg(test)]
    /// Whether the contact slid at the start of the last step.
    pub(crate) fn sliding(&self) -> bool {
        self.sliding
    }

    #[cfg(test)]
    /// Slip velocity (slider minus surface, minus rolling) at the start of the last step (m/s).
    pub(crate) fn slip_start(&self) -> Vector2<f64> {
        self.slip_start
    }

    /// |force| / (μ·N) of the last solve, 0 for an unloaded contact (dimensionless).
    pub(crate) fn limit_ratio(&self) -> f64 {
        let limit = self.limit();
        if self.enabled && limit > 0.0 {
            self.force.norm() / limit
        } else {
            0.0
        }
    }
}

/// How one step went.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct StepReport {
    /// Solves of this step (1 + re-solves).
    pub(crate) solves: usize,
    /// Whether the accepted solve passed every check (false: the re-solve budget ran out).
    pub(crate) settled: bool,
    /// Largest |force| / (μ·N) over the contacts in the accepted solve (dimensionless).
    pub(crate) max_limit_ratio: f64,
    /// PGS sweeps of the accepted solve.
    pub(crate) pgs_iterations: usize,
    /// Re-solves asked for by a contact's Coulomb check (force outside its circle, slip turned).
    pub(crate) friction_resolves: usize,
    /// Re-solves asked for by the caller's hook (drivetrain modes).
    pub(crate) hook_resolves: usize,
    /// Re-solves with more sweeps because the solve had not converged.
    pub(crate) convergence_resolves: usize,
}

/// How [`solve_step`] decides that a solve is good enough.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SolveSettings {
    /// Re-solves allowed per step.
    pub(crate) passes: usize,
    /// rapier velocity-motor damping factor of the rigid rows (1/s).
    pub(crate) rigidity_per_s: f64,
    /// Largest slip left on a row inside its friction limit (m/s); more means PGS has not converged
    /// and the step is solved again with four times the sweeps.
    pub(crate) residual_m_s: f64,
    /// The sweeps never exceed this.
    pub(crate) max_pgs_iterations: usize,
}

/// What [`solve_step`] asks its caller's hook.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    /// After a solve: return whether the caller's own conditions need a re-solve.
    Check,
    /// After the rewind: adjust the caller's constraints for the re-solve.
    Adjust,
}

/// Steps `world` once with its own `dt`, re-solving from a snapshot (at most `settings.passes` more
/// times) while a contact asks for it ([`CoulombContact::check`]), `hook(Phase::Check, ..)` does, or
/// the solve has not converged ([`CoulombContact::residual`]; then with more PGS sweeps). Contacts must
/// have been prepared for this step.
pub(crate) fn solve_step(
    world: &mut PhysicsWorld,
    contacts: &mut [CoulombContact],
    settings: &SolveSettings,
    mut hook: impl FnMut(Phase, &mut PhysicsWorld, &mut [CoulombContact]) -> bool,
) -> StepReport {
    let (passes, rigidity) = (settings.passes, settings.rigidity_per_s);
    let base_pgs = world.integration_parameters.num_internal_pgs_iterations;
    let substep_dt =
        world.integration_parameters.dt / world.integration_parameters.num_solver_iterations as f64;
    let snapshot = (passes > 0).then(|| {
        (
            world.bodies.clone(),
            world.impulse_joints.clone(),
            world.islands.clone(),
        )
    });
    let mut solves = 0;
    let mut settled = true;
    let (mut friction_resolves, mut hook_resolves, mut convergence_resolves) = (0, 0, 0);
    // The residual of the solve before the last escalation of sweeps (m/s).
    let mut escalated_from: Option<f64> = None;
    loop {
        world.step();
        solves += 1;
        for c in contacts.iter_mut() {
            c.read(&world.impulse_joints, substep_dt);
        }
        let mut friction_wrong = false;
        for c in contacts.iter_mut() {
            friction_wrong |= c.check(&world.bodies, solves <= SLIP_TURN_PASSES);
        }
        let hook_wrong = hook(Phase::Check, world, contacts);
        let wrong = friction_wrong || hook_wrong;
        let residual = contacts
            .iter()
            .map(|c| c.residual(&world.bodies))
            .fold(0.0, f64::max);
        let unconverged = residual > settings.residual_m_s;
        let pgs = &mut world.integration_parameters.num_internal_pgs_iterations;
        // More sweeps only while they pay: a residual that four times the sweeps did not halve is the
        // rows' own softening (a rigid row gives way by force/(mass·rigidity), which grows with the
        // force when the wheels fight), not an unconverged solve.
        let stalled = escalated_from.is_some_and(|before| residual >= 0.5 * before);
        let can_escalate = *pgs < settings.max_pgs_iterations && !stalled;
        if !(wrong || unconverged && can_escalate) {
            settled &= !unconverged || stalled;
            break;
        }
        friction_resolves += friction_wrong as usize;
        hook_resolves += hook_wrong as usize;
        convergence_resolves += (unconverged && can_escalate) as usize;
        if unconverged && can_escalate {
            // Projected Gauss–Seidel converges slowly when the light sheet is squeezed between rigid
            // rows (stuck to the desk, gripped by the hands): solve this step again with more sweeps.
            *pgs = (*pgs * 4).min(settings.max_pgs_iterations);
            escalated_from = Some(residual);
        }
        let Some((bodies, joints, islands)) = snapshot.as_ref().filter(|_| solves <= passes) else {
            settled = false;
            break;
        };
        // Rewind to the state before this step's solve, then fix what was wrong.
        world.bodies = bodies.clone();
        world.impulse_joints = joints.clone();
        world.islands = islands.clone();
        // rapier reuses its joint assembly (with the motor limits copied into it) while the joint
        // set's assembly epoch equals the one of its last solve. The rewind took the epoch back to
        // the snapshot's, and every pass's writes below bump it by the same count, so from the third
        // solve on rapier saw "nothing changed" and solved with the second solve's limits. A stride
        // per pass larger than the writes a pass can make (each contact's fix and its drivetrain law)
        // makes every pass's epoch larger than the last one's.
        bump_joint_epoch(&mut world.impulse_joints, solves * (2 * contacts.len() + 1));
        for c in contacts.iter_mut() {
            c.apply_fix(&world.bodies, &mut world.impulse_joints, rigidity);
        }
        hook(Phase::Adjust, world, contacts);
    }
    let pgs_iterations = world.integration_parameters.num_internal_pgs_iterations;
    world.integration_parameters.num_internal_pgs_iterations = base_pgs;
    let max_limit_ratio = contacts.iter().map(|c| c.limit_ratio()).fold(0.0, f64::max);
    StepReport {
        solves,
        settled,
        max_limit_ratio,
        pgs_iterations,
        friction_resolves,
        hook_resolves,
        convergence_resolves,
    }
}

/// Advances `joints`' assembly epoch by `n` without changing a joint: `get_mut` is rapier's only
/// public way to say "a joint changed".
fn bump_joint_epoch(joints: &mut ImpulseJointSet, n: usize) {
    let Some(handle) = joints.iter().next().map(|(h, _)| h) else {
        return;
    };
    for _ in 0..n {
        joints.get_mut(handle, false);
    }
}

/// A rapier world with the plant's settings: no gravity in the plane, the given step and iterations.
pub(crate) fn new_world(
    dt_s: f64,
    solver_iterations: usize,
    pgs_iterations: usize,
) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::ZERO;
    let ip = &mut world.integration_parameters;
    ip.dt = dt_s;
    ip.num_solver_iterations = solver_iterations;
    ip.num_internal_pgs_iterations = pgs_iterations;
    // Friction and drive constraints change slowly from step to step: warm-starting them converges faster.
    ip.warmstart_joints = true;
    world
}

#[cfg(test)]
mod tests {
    //! One body on a desk, held by one contact at its centre of mass: the textbook cases of Coulomb
    //! friction, with the invariants checked at every step.
    use super::*;
    use rapier2d_f64::prelude::{MassProperties, RigidBodyBuilder};

    const G: f64 = 9.81;
    const MASS: f64 = 0.3;
    const MU: FrictionPair = FrictionPair::new(0.6, 0.5);

    struct Block {
        world: PhysicsWorld,
        body: RigidBodyHandle,
        contact: Vec<CoulombContact>,
        config: FrictionConfig,
        passes: usize,
        max_ratio: f64,
    }

    impl Block {
        fn new(v0: Vector2<f64>, passes: usize) -> Self {
            let mut world = new_world(1e-3, 4, 2);
            let desk = world.bodies.insert(RigidBodyBuilder::fixed());
            let body = world.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .linvel(vec_to_glam(v0))
                    .additional_mass_properties(MassProperties::new(Vector::ZERO, MASS, 1e-4)),
            );
            let contact = vec![CoulombContact::new(&mut world.impulse_joints, desk, body)];
            let config = FrictionConfig::new(1e-4, 1e7);
            Self {
                world,
                body,
                contact,
                config,
                passes,
                max_ratio: 0.0,
            }
        }

        fn position(&self) -> Vector2<f64> {
            vec_from_glam(self.world.bodies[self.body].translation())
        }

        fn velocity(&self) -> Vector2<f64> {
            vec_from_glam(self.world.bodies[self.body].linvel())
        }

        /// One step under a constant push (N), with the invariants of every step checked.
        fn step(&mut self, push: Vector2<f64>) {
            let b = &mut self.world.bodies[self.body];
            b.reset_forces(false);
            b.add_force(vec_to_glam(push), false);
            let anchor = self.position();
            let (v0, x0) = (self.velocity(), self.position());
            self.contact[0].prepare(
                &self.world.bodies,
                &mut self.world.impulse_joints,
                anchor,
                MASS * G,
                MU,
                Aim::Plain,
                &self.config,
            );
            let settings = SolveSettings {
                passes: self.passes,
                rigidity_per_s: self.config.rigidity_per_s,
                residual_m_s: 1e-5,
                max_pgs_iterations: 2,
            };
            let report = solve_step(&mut self.world, &mut self.contact, &settings, |_, _, _| {
                false
            });
            let (v1, x1) = (self.velocity(), self.position());
            assert!(
                v1.iter().chain(x1.iter()).all(|x| x.is_finite()),
                "state not finite"
            );
            let c = &self.contact[0];
            self.max_ratio = self.max_ratio.max(report.max_limit_ratio);
            // Friction never does positive work on the block: it opposes the slip at the start of the
            // step when sliding. Rounding on 0.5 N × 1 m/s products: 1e-12.
            if c.sliding() {
                assert!(
                    c.force().dot(&c.slip_start()) <= 1e-12,
                    "friction pushed along the slip"
                );
            }
            // No energy from nowhere: the kinetic energy grows at most by the push's work.
            let de = 0.5 * MASS * (v1.norm_squared() - v0.norm_squared());
            let work = push.dot(&(x1 - x0));
            assert!(
                de <= work.max(0.0) + 1e-12,
                "energy rose by {de} J with push work {work} J"
            );
        }
    }

    #[test]
    fn a_push_below_the_static_limit_does_not_move_the_block() {
        // 95 % of μ_s·N along a direction between the frame's axes, and a slowly turning push.
        let limit = MU.mu_static * MASS * G;
        let mut b = Block::new(Vector2::zeros(), 3);
        for k in 0..1000 {
            let a = 0.4 + 1.5 * k as f64 / 1000.0;
            b.step(0.95 * limit * Vector2::new(a.cos(), a.sin()));
        }
        let drift = b.position().norm();
        // Requirement: below 1e-5 m per simulated second (this run is 1 s).
        assert!(drift < 1e-5, "drift {drift} m in 1 s");
        assert!(
            b.max_ratio <= 1.0 + CIRCLE_TOLERANCE,
            "ratio {}",
            b.max_ratio
        );
        eprintln!(
            "stuck block: drift {drift:.3e} m in 1 s, max |F|/μN = {:.6}",
            b.max_ratio
        );
    }

    #[test]
    fn a_released_block_stops_after_v2_over_2_mu_g() {
        for (v, dir) in [
            (0.5, Vector2::x()),
            (0.8, Vector2::new(1.0, 1.0).normalize()),
            (0.3, Vector2::new(-0.3, 1.0).normalize()),
        ] {
            let mut b = Block::new(v * dir, 3);
            let mut steps = 0;
            while b.velocity().norm() > 0.0 && steps < 10_000 {
                b.step(Vector2::zeros());
                steps += 1;
            }
            let d = b.position().norm();
            let expected = v * v / (2.0 * MU.mu_kinetic * G);
            let err = (d - expected).abs() / expected;
            // Requirement: 2 %. The time discretisation alone errs by about v·(dt/4)/2 / d ≈ 0.3 %.
            assert!(
                err < 0.02,
                "v = {v}: stopped after {d} m, expected {expected} m ({:.2} %)",
                100.0 * err
            );
            // It slides straight: friction opposes the velocity.
            assert!(b.position().normalize().dot(&dir) > 1.0 - 1e-9);
            assert!(
                b.max_ratio <= 1.0 + CIRCLE_TOLERANCE,
                "ratio {}",
                b.max_ratio
            );
            eprintln!("v = {v} m/s: stopping distance error {:.3} %", 100.0 * err);
        }
    }

    #[test]
    fn a_diagonal_push_above_the_limit_slides_with_mu_k_n() {
        // 1.2·μ_s·N along the frame's initial diagonal: a per-axis square limit would hold it (each axis
        // needs only 0.85·μ_s·N); a friction circle must not.
        let n = MASS * G;
        let push = 1.2 * MU.mu_static * n * Vector2::new(1.0, 1.0).normalize();
        let mut b = Block::new(Vector2::zeros(), 3);
        for _ in 0..500 {
            b.step(push);
            assert!(
                b.contact[0].limit_ratio() <= 1.0 + CIRCLE_TOLERANCE,
                "ratio {}",
                b.contact[0].limit_ratio()
            );
        }
        // After break-away the block accelerates at (|push| − μ_k·N)/m along the push.
        let a = (push.norm() - MU.mu_kinetic * n) / MASS;
        let v = b.velocity();
        let expected = a * 0.5;
        // The first step sticks at the static limit before sliding: one step of 1 ms out of 500 (0.2 %).
        assert!(
            (v.norm() - expected).abs() / expected < 0.005,
            "speed {} vs {expected}",
            v.norm()
        );
        assert!(v.normalize().dot(&push.normalize()) > 1.0 - 1e-9);
        eprintln!("diagonal push: max |F|/μN = {:.6}", b.max_ratio);
    }

    #[test]
    fn without_the_circle_pass_the_per_axis_clamp_breaks_the_circle() {
        // The check above can fail: with the re-solve disabled, rapier's square limit holds the same
        // diagonal push in the first step with |F| ≈ 1.2·μ_s·N.
        let push = 1.2 * MU.mu_static * MASS * G * Vector2::new(1.0, 1.0).normalize();
        let mut b = Block::new(Vector2::zeros(), 0);
        b.step(push);
        assert!(b.max_ratio > 1.1, "ratio {}", b.max_ratio);
    }
}
