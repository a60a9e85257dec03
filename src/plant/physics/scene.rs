//! The physics plant's scene: rapier's bodies (desk, sheet, chassis), the four wheels as they stand
//! (contact points, axles, loads, drivetrains, spins, what each patch stands on), and the one list of
//! the step's friction contacts ([`Scene::contacts`]) that every step solver works through.
//!
//! Each wheel touches the sheet and/or the desk, loaded with the parts of its normal load that its
//! O-ring's Hertz pressure puts on each (`contact`); its surface label follows the same ellipse. The four normal loads come from a chassis on four O-rings of
//! Hertz stiffness, each in series with the chassis's twist stiffness at its mount (`loads`, `oring`):
//! the wheels' radius offsets and the sheet's thickness under a wheel on it shift load between the
//! diagonal pairs, recomputed after every step; a wheel may unload. The sheet rests on the desk under
//! every wheel standing on it (that wheel's load on the paper) and at the centres of an n × n grid of
//! cells (the sheet's own weight).
//!
//! Not here: how a step's forces are found (the step solvers, `step`), drive-loss judgement
//! (`plant`).

use std::cell::Cell;

use nalgebra::Vector2;
use rapier2d_f64::math::Rotation;
use rapier2d_f64::prelude::{
    MassProperties, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle, Vector,
};

use super::contact::{paper_load_fraction, surface_of, Ellipse};
use super::convert::{pose_at, pose_from_glam, vec_from_glam, vec_to_glam};
use super::drivetrain::Drivetrain;
use super::loads::{chassis_loads, Tipping};
use super::oring::{self, HertzPatch};
use super::params::{FrictionPair, LoadModel, PhysicsError, PhysicsParams};
use crate::model::{rot, Pose2, RobotGeometry, Sheet};
use crate::plant::{PlantState, Surface, WheelContact};

/// One wheel as the scene holds it: geometry, load, drivetrain and the step's shared results.
#[derive(Debug, Clone)]
pub(crate) struct Wheel {
    /// Actual contact point, robot frame (m).
    pub(crate) local: Vector2<f64>,
    /// Actual axle yaw relative to the robot's x axis (rad).
    pub(crate) yaw: f64,
    /// The rolling direction in the robot frame, (cos yaw, sin yaw) (unit).
    pub(crate) axle: Vector2<f64>,
    /// Normal load (N).
    pub(crate) normal: f64,
    pub(crate) drive: Drivetrain,
    /// Fraction of the patch on the sheet (dimensionless).
    pub(crate) paper_fraction: f64,
    /// Spin speed at the end of the last step (rad/s).
    pub(crate) omega: f64,
    /// Command of the current step (rad/s).
    pub(crate) command: f64,
    /// The servo's integral term (V).
    pub(crate) integral: f64,
    /// Friction torque about the vertical on the wheel's patch, last solve (N·m).
    pub(crate) spin_torque: f64,
    /// Largest utilisation of the wheel's limit surfaces, last solve (0–1).
    pub(crate) utilisation: f64,
    /// Ground force on the wheel along its rolling direction, last solve (N).
    pub(crate) rolling_force: f64,
    /// Friction force on the wheel from whatever is under it, last solve, world (N).
    pub(crate) force: Vector2<f64>,
}

/// Where a friction contact of the scene sits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Site {
    /// Wheel `wheel`'s O-ring patch on the sheet (`side` 0) or on the desk (`side` 1), carrying
    /// `fraction` of the wheel's load and of its patch.
    Wheel {
        wheel: usize,
        side: usize,
        fraction: f64,
    },
    /// The sheet on the desk right under wheel `i`, pressed by that wheel's load on the paper.
    UnderWheel(usize),
    /// The sheet on the desk at its own weight point `k`.
    Weight(usize),
}

/// One friction contact of the step: a body sliding on a surface at a point under a normal load.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SceneContact {
    pub(crate) site: Site,
    /// The body on top.
    pub(crate) slider: RigidBodyHandle,
    /// The body underneath; `None` is the desk (fixed).
    pub(crate) surface: Option<RigidBodyHandle>,
    /// Contact point, world (m).
    pub(crate) at: Vector2<f64>,
    /// Normal load (N); zero for a contact that carries nothing this step.
    pub(crate) normal: f64,
    /// The pair's Coulomb coefficients.
    pub(crate) mu: FrictionPair,
}

/// A body's pose as the crate's type, with the bits of the rapier pose it came from.
type PoseMemo = ([u64; 4], Pose2);

/// The bodies, the wheels and the sheet's weight points.
pub(crate) struct Scene {
    pub(crate) world: PhysicsWorld,
    pub(crate) sheet: Sheet,
    pub(crate) params: PhysicsParams,
    pub(crate) desk: RigidBodyHandle,
    pub(crate) paper: RigidBodyHandle,
    pub(crate) chassis: RigidBodyHandle,
    pub(crate) wheels: [Wheel; 4],
    /// Where the sheet's own weight presses it onto the desk, paper frame (m).
    pub(crate) weight_points: Vec<Vector2<f64>>,
    /// Each wheel's vertical stiffness (N/m), for the chassis loads: the O-ring's Hertz law's slope at
    /// a quarter of the weight on the nominal wheel, in series with the chassis's twist stiffness at
    /// the mount.
    vertical_stiffness: f64,
    /// Each wheel's Hertz patch at the reference load (a quarter of the weight); a step scales it to
    /// the wheel's load of the moment.
    pub(crate) patches: [HertzPatch; 4],
    /// The sheet's and the chassis's poses as last converted from rapier's, by the bits of rapier's
    /// pose: a step reads each several times between two moves.
    pose_memo: [Cell<Option<PoseMemo>>; 2],
    /// Each wheel's patch at its load of the moment, by the bits of the load: the step solver and
    /// the surface labels read it at the same load.
    patch_memo: [Cell<Option<(u64, HertzPatch)>>; 4],
}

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
            return Err(PhysicsError::Geometry(format!(
                "{name} = {v} must be finite and > 0"
            )));
        }
    }
    Ok(())
}

impl Scene {
    /// Whether a scene can be built from these: a positive geometry and sheet, valid parameters, a
    /// finite initial state.
    pub(crate) fn check(
        nominal: &RobotGeometry,
        sheet: &Sheet,
        params: &PhysicsParams,
        initial: &PlantState,
    ) -> Result<(), PhysicsError> {
        check_geometry(nominal, sheet)?;
        params.validate_for(nominal)?;
        if !initial.is_finite() {
            return Err(PhysicsError::State(format!("{initial:?} is not finite")));
        }
        Ok(())
    }

    /// The scene at rest in `initial`, its bodies inserted into `world` (a world whose integration
    /// parameters the step solver chose).
    pub(crate) fn new(
        mut world: PhysicsWorld,
        nominal: RobotGeometry,
        sheet: Sheet,
        params: &PhysicsParams,
        initial: &PlantState,
    ) -> Result<Self, PhysicsError> {
        Self::check(&nominal, &sheet, params, initial)?;
        let p = params;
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
                spin_torque: 0.0,
                utilisation: 0.0,
                rolling_force: 0.0,
                force: Vector2::zeros(),
            }
        });
        let n = p.paper_weight_grid;
        let mut weight_points = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                let u = (i as f64 + 0.5) / n as f64 - 0.5;
                let v = (j as f64 + 0.5) / n as f64 - 0.5;
                weight_points.push(Vector2::new(u * sheet.width, v * sheet.height));
            }
        }
        let vertical_stiffness = 1.0
            / (1.0
                / oring::hertz_patch(
                    p.oring.shore_a_hardness,
                    p.oring.cross_section_m,
                    nominal.c,
                    reference_load,
                )
                .vertical_stiffness_n_per_m()
                + 1.0 / p.loads.chassis_twist_stiffness_n_per_m);
        let patches = std::array::from_fn(|i| {
            oring::hertz_patch(
                p.oring.shore_a_hardness,
                p.oring.cross_section_m,
                p.wheel_radius(&nominal, i),
                reference_load,
            )
        });
        let mut scene = Self {
            world,
            sheet,
            params: p.clone(),
            desk,
            paper,
            chassis,
            wheels,
            weight_points,
            vertical_stiffness,
            patches,
            pose_memo: Default::default(),
            patch_memo: Default::default(),
        };
        scene.classify();
        scene.update_loads().map_err(|_| {
            PhysicsError::State(
                "the robot tips over: its centre of mass is outside every triangle of three wheels"
                    .into(),
            )
        })?;
        Ok(scene)
    }

    /// The step's friction contacts, each once, in a fixed order: per wheel its patch on the sheet,
    /// its patch on the desk and the sheet on the desk under it; then the sheet's weight points.
    /// Contacts without load are listed too (with a zero normal), so a contact's place in the list
    /// never changes.
    pub(crate) fn contacts(&self, out: &mut Vec<SceneContact>) {
        out.clear();
        let p = &self.params;
        for (i, w) in self.wheels.iter().enumerate() {
            let at = self.contact_point(w);
            let f = w.paper_fraction;
            for (side, fraction, mu) in [(0, f, p.ring_on_paper), (1, 1.0 - f, p.ring_on_desk)] {
                out.push(SceneContact {
                    site: Site::Wheel {
                        wheel: i,
                        side,
                        fraction,
                    },
                    slider: self.chassis,
                    surface: (side == 0).then_some(self.paper),
                    at,
                    normal: fraction * w.normal,
                    mu,
                });
            }
            out.push(SceneContact {
                site: Site::UnderWheel(i),
                slider: self.paper,
                surface: None,
                at,
                normal: f * w.normal,
                mu: p.paper_on_desk,
            });
        }
        let paper = self.body_pose(self.paper);
        let share_n = p.paper_mass_kg * p.gravity_m_s2 / self.weight_points.len() as f64;
        for (k, q) in self.weight_points.iter().enumerate() {
            out.push(SceneContact {
                site: Site::Weight(k),
                slider: self.paper,
                surface: None,
                at: paper.transform_point(*q),
                normal: share_n,
                mu: p.paper_on_desk,
            });
        }
    }

    /// The sheet's yaw inertia about its centre (kg·m²), a uniform rectangle.
    pub(crate) fn sheet_inertia(&self) -> f64 {
        self.params.paper_mass_kg * (self.sheet.width.powi(2) + self.sheet.height.powi(2)) / 12.0
    }

    /// Velocity of body `h` at a world point (m/s).
    pub(crate) fn velocity_at(&self, h: RigidBodyHandle, point: Vector2<f64>) -> Vector2<f64> {
        vec_from_glam(self.world.bodies[h].velocity_at_point(vec_to_glam(point)))
    }

    /// Moves the sheet and the chassis through a step of `h` seconds at their velocities as they
    /// stand (the step's impulses applied): rapier's own position update for a free body (its
    /// solver's linearised rotation, normalised, and the translation by v·h; neither body has a
    /// centre-of-mass offset), without the rest of its pipeline. The implicit step gives rapier no
    /// collider, joint or force, so the pipeline's stages would integrate these two poses and
    /// nothing else, at 15,000 instructions a step. Rapier's speed caps (400 m/s, a quarter turn a
    /// step) are far from the quasi-static motion and are not applied.
    pub(crate) fn advance_bodies(&mut self, h: f64) {
        for handle in [self.paper, self.chassis] {
            let b = &mut self.world.bodies[handle];
            let (v, w) = (b.linvel(), b.angvel());
            let mut pose = *b.position();
            let dang = w * h;
            let (re, im) = (pose.rotation.re, pose.rotation.im);
            let mut rotation = Rotation::from_cos_sin_unchecked(re - dang * im, im + dang * re);
            rotation.normalize_mut();
            pose.rotation = rotation;
            pose.translation += v * h;
            b.set_position(pose, true);
        }
    }

    pub(crate) fn body_pose(&self, h: RigidBodyHandle) -> Pose2 {
        let p = self.world.bodies[h].position();
        let memo = if h == self.paper {
            &self.pose_memo[0]
        } else if h == self.chassis {
            &self.pose_memo[1]
        } else {
            return pose_from_glam(p);
        };
        let key = [
            p.translation.x,
            p.translation.y,
            p.rotation.re,
            p.rotation.im,
        ]
        .map(f64::to_bits);
        match memo.get() {
            Some((k, pose)) if k == key => pose,
            _ => {
                let pose = pose_from_glam(p);
                memo.set(Some((key, pose)));
                pose
            }
        }
    }

    /// Wheel `i`'s Hertz patch under its load of the moment (a lifted wheel keeps a vanishing
    /// patch).
    pub(crate) fn loaded_patch(&self, i: usize) -> HertzPatch {
        let load = self.wheels[i].normal.max(f64::MIN_POSITIVE);
        match self.patch_memo[i].get() {
            Some((k, patch)) if k == load.to_bits() => patch,
            _ => {
                let patch = self.patches[i].at_load(load);
                self.patch_memo[i].set(Some((load.to_bits(), patch)));
                patch
            }
        }
    }

    /// Contact point of wheel `w`, world (m).
    pub(crate) fn contact_point(&self, w: &Wheel) -> Vector2<f64> {
        let pose = self.world.bodies[self.chassis].position();
        vec_from_glam(pose.transform_point(vec_to_glam(w.local)))
    }

    /// Rolling direction of wheel `w`, world (unit).
    pub(crate) fn roll_dir(&self, w: &Wheel) -> Vector2<f64> {
        let pose = self.world.bodies[self.chassis].position();
        vec_from_glam(pose.transform_vector(vec_to_glam(w.axle)))
    }

    /// Measures how much of each wheel's load the sheet carries: the share of the Hertz pressure of
    /// its O-ring patch, at the wheel's load of the last step, that lies on the sheet.
    pub(crate) fn classify(&mut self) {
        let robot = self.body_pose(self.chassis);
        let paper = self.body_pose(self.paper);
        let loaded: [HertzPatch; 4] = std::array::from_fn(|i| self.loaded_patch(i));
        for (w, hertz) in self.wheels.iter_mut().zip(loaded) {
            let patch = Ellipse {
                center: paper.inverse_transform_point(robot.transform_point(w.local)),
                heading: robot.theta + w.yaw - paper.theta,
                half_length: hertz.half_length_m,
                half_width: hertz.half_width_m,
            };
            let f = paper_load_fraction(&self.sheet, &patch);
            // Snap slivers of load (rounding, or a rim grazing the edge) to whole surfaces.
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
    pub(crate) fn update_loads(&mut self) -> Result<(), Tipping> {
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

    /// Each wheel's contact as it stands after the last step.
    pub(crate) fn report_contacts(&self) -> [WheelContact; 4] {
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
}
