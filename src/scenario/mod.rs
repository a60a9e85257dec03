//! Scenario files: the TOML schema, its defaults, and validation with errors that name the file, the
//! key, its line and column, and the value.
//!
//! Every table and key is optional; what is left out takes the built-in default (the paper's hexagon
//! with the switching-free start found by `mobipulator search-start`). Not here: running anything.

pub(crate) mod include;
pub(crate) mod locate;
pub mod sampling;

use std::path::{Path as FsPath, PathBuf};

use nalgebra::Vector2;
use serde::Deserialize;
use thiserror::Error;

use crate::bounds::{self, ParamError};
use crate::control::{Controller, ControllerParams, Oracle, StartGrid, StartSearch};
use crate::model::{Kinematics, Path, Pose2, Region, RobotGeometry, Sheet, SHEET_SIDE_MIN_M};
use crate::plant::physics::{PhysicsError, PhysicsParams};
use crate::plant::KinematicPlant;
use crate::sensing::{CameraError, CameraParams};
use crate::sim::{LoopKind, PlantKind, TrialSetup};

/// K of §6.2 (1/s on x_P, y_P, θ_P) when a scenario does not set `controller.feedback_gain`: an error
/// decays with a 1 s time constant, slow beside the 0.1 s frame period plus latency (K·delay ≈ 0.15,
/// well inside the stable range of a delayed proportional loop) and fast beside the 180 s path. The
/// camera noise it feeds through (≈0.5 mm · 1 /s) is small beside the 1.2 cm/s path speed.
pub(crate) const DEFAULT_FEEDBACK_GAIN_PER_S: [f64; 3] = [1.0; 3];

/// Slowest straight move (m/s): at 0.1 mm/s the 1.68 m hexagon takes 4.7 h of simulated time.
pub(crate) const LINEAR_SPEED_MIN_M_S: f64 = 1e-4;
/// Fastest straight move (m/s): a 12 mm wheel on a micro gear motor tops out near 0.6 m/s.
pub(crate) const LINEAR_SPEED_MAX_M_S: f64 = 1.0;
/// Slowest in-place rotation (deg/s): 360° in an hour.
pub(crate) const ANGULAR_SPEED_MIN_DEG_S: f64 = 0.1;
/// Fastest in-place rotation (deg/s): one turn a second, far beyond what rubber wheels give a sheet.
pub(crate) const ANGULAR_SPEED_MAX_DEG_S: f64 = 360.0;
/// Positions on the desk (path starts, waypoints, start poses) stay within ±10 m of its origin.
pub(crate) const DESK_M: f64 = 10.0;
/// Headings of the path's start and the robot's start within ±720° (two turns either way).
pub(crate) const HEADING_MAX_DEG: f64 = 720.0;
/// Waypoint headings within ±3600°: a path may turn the sheet ten times over.
pub(crate) const WAYPOINT_HEADING_MAX_DEG: f64 = 3600.0;
/// Longest scenario name (characters).
pub(crate) const MAX_NAME_CHARS: usize = 100;
/// Waypoints in a path at most.
pub(crate) const MAX_WAYPOINTS: usize = 10_000;
/// The kinematic plant's RK4 step (s): from 10 µs (finer changes nothing the controller sees) to 1 s.
pub(crate) const KINEMATIC_STEP_MIN_S: f64 = 1e-5;
/// Largest RK4 step of the kinematic plant (s).
pub(crate) const KINEMATIC_STEP_MAX_S: f64 = 1.0;
/// Longest run, simulated (s): 28 hours, 150 × the paper's 3-minute hexagon.
pub(crate) const MAX_RUN_S: f64 = 1e5;
/// Physics (or kinematic-plant) steps one run may need at most: 12 × the default hexagon's budget
/// of 840 000, ≈100 s of wall time at the measured 10 µs a step, and the open loop's recording of ω
/// at every step stays under 1 GB.
pub(crate) const MAX_PLANT_STEPS: f64 = 1e7;
/// Steps of the controller's model one run may need at most (control steps × look-ahead steps):
/// 100 × the default closed loop's 5e5, ≈3 min at ≈1.5 µs a model step.
pub(crate) const MAX_MODEL_STEPS: f64 = 1e8;

/// A point fixed on the sheet whose pose the path prescribes: named, or `[x, y]` in the sheet frame (m),
/// on the sheet (within its half-extents).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ReferencePoint {
    /// A named point of the sheet (`"edge_minus_x"`).
    Named(NamedPoint),
    /// `[x, y]` in the sheet frame (m).
    Coordinates([f64; 2]),
}

/// Named points of the sheet. The robot works at the −x edge when θ_R = 0 (heading along the sheet's x).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NamedPoint {
    /// The sheet's centre, (0, 0).
    Centre,
    /// The middle of the −x edge, (−width/2, 0): where the robot works at θ_R = 0.
    EdgeMinusX,
    /// The middle of the +x edge, (width/2, 0).
    EdgePlusX,
    /// The middle of the −y edge, (0, −height/2).
    EdgeMinusY,
    /// The middle of the +y edge, (0, height/2).
    EdgePlusY,
}

impl ReferencePoint {
    pub(crate) fn resolve(&self, sheet: &Sheet) -> Vector2<f64> {
        let (w, h) = (0.5 * sheet.width, 0.5 * sheet.height);
        match self {
            ReferencePoint::Coordinates([x, y]) => Vector2::new(*x, *y),
            ReferencePoint::Named(n) => match n {
                NamedPoint::Centre => Vector2::zeros(),
                NamedPoint::EdgeMinusX => Vector2::new(-w, 0.0),
                NamedPoint::EdgePlusX => Vector2::new(w, 0.0),
                NamedPoint::EdgeMinusY => Vector2::new(0.0, -h),
                NamedPoint::EdgePlusY => Vector2::new(0.0, h),
            },
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub(crate) enum PathKind {
    /// The §6 hexagon.
    #[default]
    Hexagon,
    /// Reference-point waypoints `[x (m), y (m), heading (deg)]`.
    Waypoints,
}

/// `[path]`: the sheet's path.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathSpec {
    pub(crate) kind: PathKind,
    /// The sheet point whose pose the path prescribes; in-place rotations turn about it.
    pub reference_point: ReferencePoint,
    /// Nominal speed of straight moves at β = 1 (m/s). Range [`LINEAR_SPEED_MIN_M_S`]–
    /// [`LINEAR_SPEED_MAX_M_S`].
    pub(crate) linear_speed_m_s: f64,
    /// Nominal rate of in-place rotations at β = 1 (deg/s). Range [`ANGULAR_SPEED_MIN_DEG_S`]–
    /// [`ANGULAR_SPEED_MAX_DEG_S`].
    pub(crate) angular_speed_deg_s: f64,
    /// Hexagon: the reference point's start pose `[x (m), y (m), heading (deg)]`: within ±[`DESK_M`]
    /// and ±[`HEADING_MAX_DEG`]. Refused on a waypoints path, like the other hexagon keys.
    #[serde(deserialize_with = "crate::bounds::exact")]
    pub(crate) start: [f64; 3],
    /// Hexagon: vertex-to-vertex width (m); §6 uses 8 robot widths, 56 cm. Range 1 cm–[`DESK_M`].
    pub(crate) width_m: f64,
    /// Hexagon: the sheet's turn at each vertex (deg). Range ±360°.
    pub(crate) turn_deg: f64,
    /// Hexagon: direction of travel relative to the sheet's heading (deg). Range ±360°.
    pub(crate) travel_offset_deg: f64,
    /// Waypoints: `[x (m), y (m), heading (deg)]` of the reference point, 2 to [`MAX_WAYPOINTS`] of
    /// them, within ±[`DESK_M`] and ±[`WAYPOINT_HEADING_MAX_DEG`]. Refused on a hexagon path.
    #[serde(deserialize_with = "crate::bounds::exact_each")]
    pub(crate) waypoints: Vec<[f64; 3]>,
}

impl Default for PathSpec {
    fn default() -> Self {
        Self {
            kind: PathKind::Hexagon,
            reference_point: ReferencePoint::Named(NamedPoint::EdgeMinusX),
            // 1.68 m at 1.2 cm/s plus 360° at 9°/s: 180 s, the paper's "about 3 minutes".
            linear_speed_m_s: 0.012,
            angular_speed_deg_s: 9.0,
            start: [0.0, 0.0, 0.0],
            width_m: 0.56,
            turn_deg: 60.0,
            travel_offset_deg: 0.0,
            waypoints: Vec::new(),
        }
    }
}

/// `[start]`: the robot's initial pose relative to the sheet, x_R (the sheet starts on its path).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StartSpec {
    /// x_R (m), sheet frame; within ±10 m, the desk (and inside H).
    pub x_r: f64,
    /// y_R (m), sheet frame; within ±10 m, the desk (and inside H).
    pub y_r: f64,
    /// θ_R (deg); within ±720° (`HEADING_MAX_DEG`).
    pub theta_r_deg: f64,
    /// Search the start pose instead (`control::start`): every sheet edge, offsets along it and
    /// headings; the one with the most clearance over the path under the tracking policy. `x_r`,
    /// `y_r` and `theta_r_deg` are then not used. When no candidate completes under tracking alone,
    /// the full controller is run on the ideal model from the best `auto_controller_runs` distinct
    /// candidates and the first whose run completes (escapes included) is taken.
    pub auto: bool,
    /// How many distinct candidates `auto` runs the full controller from when tracking alone completes
    /// from none (0: none, the best candidate is taken). Range 0–64: each costs one ideal-model run.
    pub auto_controller_runs: u32,
}

impl StartSpec {
    /// Each field within its range; whether the pose is inside H is the scenario's check.
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        bounds::range("x_r", self.x_r, -DESK_M, DESK_M, "m")?;
        bounds::range("y_r", self.y_r, -DESK_M, DESK_M, "m")?;
        bounds::range(
            "theta_r_deg",
            self.theta_r_deg,
            -HEADING_MAX_DEG,
            HEADING_MAX_DEG,
            "deg",
        )?;
        bounds::count(
            "auto_controller_runs",
            self.auto_controller_runs.into(),
            0,
            64,
        )
    }
}

impl Default for StartSpec {
    fn default() -> Self {
        // Found by `mobipulator search-start scenarios/hexagon.toml` (README): the robot straddles the
        // −x edge, heading along the sheet, centred on L_mid.
        Self {
            x_r: -0.10795,
            y_r: -0.055,
            theta_r_deg: -5.0,
            auto: false,
            auto_controller_runs: AUTO_START_CONTROLLER_RUNS,
        }
    }
}

/// `[simulation]`: integration, limits, and the plant and loop a run uses unless the command line
/// says otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// `physics` (default) or `kinematic`.
    pub plant: PlantKind,
    /// `closed` (default: §6.2, camera feedback) or `open` (§6.1: the simulator's ω replayed).
    #[serde(rename = "loop")]
    pub loop_kind: LoopKind,
    /// Largest RK4 step of the kinematic plant (s). Range [`KINEMATIC_STEP_MIN_S`]–
    /// [`KINEMATIC_STEP_MAX_S`].
    pub(crate) kinematic_step_s: f64,
    /// A run stops here whatever the controller is doing (s). Zero means 3 × the path's nominal
    /// duration plus two escapes' budgets (`ControllerParams::default_run_limit_s`). At most 1e5 s, and the
    /// run's steps within 1e7 plant steps and 1e8 look-ahead model steps (the step budget).
    pub max_duration_s: f64,
    /// A batch trial's `goal_reached` asks that the sheet end within this distance of the path's
    /// goal (m). 2 cm: beyond the paper's 1.4 cm location error after R in closed loop, well inside
    /// its 16 cm of open-loop drift. The replayed open loop always "completes" its path; this asks
    /// where it got to. Range 1 µm–[`DESK_M`].
    pub(crate) goal_tolerance_m: f64,
    /// ... and within this heading of the goal's (degrees). Range 1e-6–180°.
    pub(crate) goal_tolerance_deg: f64,
}

impl SimulationSpec {
    /// Each field within its range (see the fields' doc lines); the step budget is the scenario's.
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        let s = self.kinematic_step_s;
        bounds::range(
            "kinematic_step_s",
            s,
            KINEMATIC_STEP_MIN_S,
            KINEMATIC_STEP_MAX_S,
            "s",
        )?;
        bounds::range("max_duration_s", self.max_duration_s, 0.0, MAX_RUN_S, "s")?;
        bounds::range("goal_tolerance_m", self.goal_tolerance_m, 1e-6, DESK_M, "m")?;
        bounds::range(
            "goal_tolerance_deg",
            self.goal_tolerance_deg,
            1e-6,
            180.0,
            "deg",
        )
    }
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            plant: PlantKind::Physics,
            loop_kind: LoopKind::Closed,
            kinematic_step_s: 0.005,
            max_duration_s: 0.0,
            goal_tolerance_m: 0.02,
            goal_tolerance_deg: 5.0,
        }
    }
}

/// A scenario file as written.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioFile {
    /// A name for reports; defaults to the file stem.
    pub name: Option<String>,
    /// Another scenario file (relative to this one) whose tables this file adds to; common settings
    /// are written once there. A table both write is one table, a key both write this file's; an
    /// array of tables (`[[physics.wheels]]`) in this file replaces the base's whole.
    pub base: Option<String>,
    /// `[robot]`: the robot's geometry (axle and track half-distances, wheel radius, contact patch).
    pub robot: RobotGeometry,
    /// `[sheet]`: the sheet's size.
    pub sheet: Sheet,
    /// `[path]`: the sheet's path.
    pub path: PathSpec,
    /// `[start]`: the robot's start pose relative to the sheet.
    pub start: StartSpec,
    /// `controller.feedback_gain` left out means 1/s on each of x_P, y_P, θ_P (closed loop uses it;
    /// open loop never feeds back).
    pub controller: ControllerParams,
    /// `[simulation]`: the plant, the loop, the time budget and the goal tolerances.
    pub simulation: SimulationSpec,
    /// The rapier2d plant's parameters (all optional; defaults in `PhysicsParams`).
    pub physics: PhysicsParams,
    /// The overhead camera.
    pub camera: CameraParams,
}

/// A scenario that parsed and validated: everything a run needs.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file's `name`, else its stem.
    pub name: String,
    /// The file it was read from (`None` for text parsed in code).
    pub source: Option<PathBuf>,
    /// The parsed file, with `base` files joined in.
    pub file: ScenarioFile,
    /// The sheet's path, built from `file.path`.
    pub path: Path,
    /// The robot's start pose relative to the sheet, x_R (sheet frame; m, m, rad): `[start]` or
    /// the pose `start.auto` found.
    pub start_shape: Pose2,
}

/// A bad scenario: where, which key, what value, and why.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario '{file}': {message}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        message: String,
    },
    /// The file is not TOML, or a key or value has the wrong type or name.
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        /// The file where the error stands (the scenario or one of its `base` files).
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// A value out of its range or inconsistent with the others.
    #[error("{file}:{}: key '{key}' = {value}: {message}", location_text(*.location))]
    Invalid {
        /// The file where the key stands (the scenario or one of its `base` files).
        file: String,
        /// The dotted key (`physics.ring_on_paper.mu_static`).
        key: String,
        /// Line and column of the key, when the file sets it (else the default was bad).
        location: Option<(usize, usize)>,
        /// The value as written (or the default's).
        value: String,
        /// Why it is refused.
        message: String,
    },
}

fn location_text(location: Option<(usize, usize)>) -> String {
    match location {
        Some((l, c)) => format!("{l}:{c}"),
        None => "(default)".to_string(),
    }
}

impl ScenarioError {
    /// The dotted key of an [`ScenarioError::Invalid`] value, else `None`.
    pub fn key(&self) -> Option<&str> {
        match self {
            ScenarioError::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &FsPath) -> Result<Self, ScenarioError> {
        let src = include::Source::read(path)?;
        let mut sc =
            Self::from_toml(&src.text, &src.file, &src.stem).map_err(|e| src.map.remap(e))?;
        sc.source = Some(path.to_path_buf());
        Ok(sc)
    }

    /// The built-in default scenario (the §6 hexagon).
    pub fn builtin_default() -> Self {
        Self::from_toml("", "<built-in>", "hexagon")
            .expect("the built-in defaults are valid (tested)")
    }

    /// Parses and validates TOML text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str, default_name: &str) -> Result<Self, ScenarioError> {
        let mut parsed: ScenarioFile =
            toml::from_str(text).map_err(|e| locate::parse_error(text, file, &e))?;
        if locate::key_position(text, "controller.feedback_gain").is_none() {
            parsed.controller.feedback_gain = DEFAULT_FEEDBACK_GAIN_PER_S;
        }
        Self::validate(parsed, text, file, default_name)
    }

    fn validate(
        f: ScenarioFile,
        text: &str,
        file: &str,
        default_name: &str,
    ) -> Result<Self, ScenarioError> {
        let invalid = |key: &str, value: String, message: String| ScenarioError::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            location: locate::key_position(text, key),
            value,
            message,
        };
        // A parameter type's own error, its field put under the scenario table it stands in; the
        // value as the file writes it when it does (`1e6`, not `1000000.0`).
        let param = |table: &str, e: ParamError| {
            let key = format!("{table}.{}", e.field);
            let value = locate::value_text(text, &key).unwrap_or(e.value);
            invalid(&key, value, e.reason)
        };
        let check = |key: &str, v: f64, min: f64, max: f64, unit: &str| {
            bounds::range(key, v, min, max, unit).map_err(|e| {
                let value = locate::value_text(text, &e.field).unwrap_or(e.value);
                invalid(&e.field, value, e.reason)
            })
        };
        // A key written for another kind of path would be silently ignored: refuse it.
        let unused = |key: &str, used_by: &str| match locate::key_position(text, key) {
            Some(_) => Err(invalid(
                key,
                value_text(text, key),
                format!(
                    "is used only by {used_by}; this path is kind = \"{}\"",
                    kind_name(f.path.kind)
                ),
            )),
            None => Ok(()),
        };
        if let Some(name) = &f.name {
            if name.is_empty()
                || name.chars().count() > MAX_NAME_CHARS
                || name
                    .chars()
                    .any(|c| c.is_control() || c == '/' || c == '\\')
            {
                return Err(invalid(
                    "name",
                    format!("{name:?}"),
                    format!(
                        "must be 1 to {MAX_NAME_CHARS} characters without control characters \
                         or path separators (/ and \\; it labels result rows and names figure files)"
                    ),
                ));
            }
        }
        let r = &f.robot;
        r.validate().map_err(|e| param("robot", e))?;
        f.sheet.validate().map_err(|e| param("sheet", e))?;
        let p = &f.path;
        check(
            "path.linear_speed_m_s",
            p.linear_speed_m_s,
            LINEAR_SPEED_MIN_M_S,
            LINEAR_SPEED_MAX_M_S,
            "m/s",
        )?;
        check(
            "path.angular_speed_deg_s",
            p.angular_speed_deg_s,
            ANGULAR_SPEED_MIN_DEG_S,
            ANGULAR_SPEED_MAX_DEG_S,
            "deg/s",
        )?;
        if let ReferencePoint::Coordinates([x, y]) = p.reference_point {
            let h = f.sheet.half_extents();
            check("path.reference_point[0]", x, -h.x, h.x, "m (on the sheet)")?;
            check("path.reference_point[1]", y, -h.y, h.y, "m (on the sheet)")?;
        }
        match p.kind {
            PathKind::Hexagon => {
                check("path.start[0]", p.start[0], -DESK_M, DESK_M, "m")?;
                check("path.start[1]", p.start[1], -DESK_M, DESK_M, "m")?;
                check(
                    "path.start[2]",
                    p.start[2],
                    -HEADING_MAX_DEG,
                    HEADING_MAX_DEG,
                    "deg",
                )?;
                check("path.width_m", p.width_m, SHEET_SIDE_MIN_M, DESK_M, "m")?;
                check("path.turn_deg", p.turn_deg, -360.0, 360.0, "deg")?;
                check(
                    "path.travel_offset_deg",
                    p.travel_offset_deg,
                    -360.0,
                    360.0,
                    "deg",
                )?;
                unused("path.waypoints", "kind = \"waypoints\"")?;
            }
            PathKind::Waypoints => {
                for key in [
                    "path.start",
                    "path.width_m",
                    "path.turn_deg",
                    "path.travel_offset_deg",
                ] {
                    unused(key, "kind = \"hexagon\"")?;
                }
                if p.waypoints.len() > MAX_WAYPOINTS {
                    return Err(invalid(
                        "path.waypoints",
                        format!("{} waypoints", p.waypoints.len()),
                        format!("at most {MAX_WAYPOINTS} waypoints"),
                    ));
                }
                for (i, w) in p.waypoints.iter().enumerate() {
                    check(
                        &format!("path.waypoints[{i}]"),
                        w[0],
                        -DESK_M,
                        DESK_M,
                        "m (x)",
                    )?;
                    check(
                        &format!("path.waypoints[{i}]"),
                        w[1],
                        -DESK_M,
                        DESK_M,
                        "m (y)",
                    )?;
                    check(
                        &format!("path.waypoints[{i}]"),
                        w[2],
                        -WAYPOINT_HEADING_MAX_DEG,
                        WAYPOINT_HEADING_MAX_DEG,
                        "deg (heading)",
                    )?;
                }
            }
        }
        let c = &f.controller;
        c.validate().map_err(|e| param("controller", e))?;
        let sim = &f.simulation;
        sim.validate().map_err(|e| param("simulation", e))?;
        f.camera
            .validate()
            .map_err(|CameraError::InvalidParam(e)| param("camera", e))?;
        f.physics.validate_for(&f.robot).map_err(|e| match e {
            PhysicsError::Param {
                field,
                value,
                reason,
            } => invalid(&format!("physics.{field}"), value, reason),
            other => invalid("physics", String::new(), other.to_string()),
        })?;
        f.start.validate().map_err(|e| param("start", e))?;

        let region = Region::new(f.robot, f.sheet);
        // Can the robot straddle the sheet at all: is H non-empty for some θ_R?
        let straddles = (0..360).any(|d| !region.cells((d as f64).to_radians()).is_empty());
        if !straddles {
            return Err(invalid(
                "robot.a",
                format!("{}", r.a),
                format!(
                    "this robot cannot straddle a {} × {} m sheet at any heading: with hands at +a and feet at −a \
                     (b = {} m, patches {} × {} m half-size) no pose puts both hands on the sheet and both feet off it",
                    f.sheet.width, f.sheet.height, r.b, r.patch_half_length, r.patch_half_width
                ),
            ));
        }
        let start = Pose2::new(f.start.x_r, f.start.y_r, f.start.theta_r_deg.to_radians());
        if !f.start.auto && region.cells(start.theta).is_empty() {
            return Err(invalid(
                "start.theta_r_deg",
                format!("{}", f.start.theta_r_deg),
                "at this θ_R the robot cannot straddle the sheet: the region H is empty".into(),
            ));
        }
        if !f.start.auto && !region.contains(&start) {
            let cl = region.clearances(&start);
            let (wheel, worst) =
                cl.iter().enumerate().fold(
                    (0, f64::INFINITY),
                    |m, (i, &v)| if v < m.1 { (i, v) } else { m },
                );
            let what = if wheel < 2 {
                "off the sheet"
            } else {
                "on the sheet"
            };
            return Err(invalid(
                "start.x_r",
                format!("[{}, {}, {}°]", f.start.x_r, f.start.y_r, f.start.theta_r_deg),
                format!(
                    "the start pose is outside H: wheel {} is {what} by {:.4} m (clearances {:?} m)",
                    wheel + 1,
                    -worst,
                    cl.map(|v| (v * 1e4).round() / 1e4)
                ),
            ));
        }

        let reference = p.reference_point.resolve(&f.sheet);
        let path = match p.kind {
            PathKind::Hexagon => Path::hexagon(
                Pose2::new(p.start[0], p.start[1], p.start[2].to_radians()),
                p.width_m,
                p.turn_deg.to_radians(),
                p.travel_offset_deg.to_radians(),
                reference,
                p.linear_speed_m_s,
                p.angular_speed_deg_s.to_radians(),
            ),
            PathKind::Waypoints => {
                let w: Vec<Pose2> = p
                    .waypoints
                    .iter()
                    .map(|w| Pose2::new(w[0], w[1], w[2].to_radians()))
                    .collect();
                Path::from_waypoints(
                    &w,
                    reference,
                    p.linear_speed_m_s,
                    p.angular_speed_deg_s.to_radians(),
                )
            }
        }
        .map_err(|e| {
            let key = if p.kind == PathKind::Hexagon {
                "path.width_m"
            } else {
                "path.waypoints"
            };
            invalid(key, format!("{:?}", p.waypoints), e.to_string())
        })?;
        // The step budget: a run of up to `t` seconds, at its steps, must stay a bounded computation.
        let t = run_time(&f.simulation, c, path.duration());
        let written = |keys: &[&'static str]| {
            keys.iter()
                .copied()
                .find(|k| locate::key_position(text, k).is_some())
                .unwrap_or(keys[keys.len() - 1])
        };
        let length_keys = [
            "simulation.max_duration_s",
            "path.linear_speed_m_s",
            "path.angular_speed_deg_s",
            "path.width_m",
            "path.waypoints",
            "controller.bracket_dt_s",
            "controller.max_repetitions",
            "simulation.max_duration_s",
        ];
        let over = |key: &str, what: String| {
            invalid(
                key,
                value_text(text, key),
                format!(
                    "{what}; a run may last {t:.0} s (simulation.max_duration_s, or 3 × the path's {:.0} s \
                     plus two escapes' budgets)",
                    path.duration()
                ),
            )
        };
        if t > MAX_RUN_S {
            return Err(over(
                written(&length_keys),
                format!("beyond the {MAX_RUN_S:e} s a run may take"),
            ));
        }
        for (steps, step_key, what) in [
            (t / f.physics.dt_s, "physics.dt_s", "physics"),
            (
                t / sim.kinematic_step_s,
                "simulation.kinematic_step_s",
                "kinematic-plant",
            ),
        ] {
            if steps > MAX_PLANT_STEPS {
                let mut keys = vec![step_key];
                keys.extend_from_slice(&length_keys);
                keys.push(step_key);
                let key = written(&keys);
                return Err(over(key, format!("that is {steps:.2e} {what} steps, beyond the budget of {MAX_PLANT_STEPS:e}")));
            }
        }
        let period = c.control_period_s.min(f.camera.period_s);
        let model_steps = t / period * (c.lookahead_s / c.lookahead_step_s + 1.0);
        if model_steps > MAX_MODEL_STEPS {
            let key = written(&[
                "controller.lookahead_step_s",
                "controller.lookahead_s",
                "camera.period_s",
                "controller.control_period_s",
                "simulation.max_duration_s",
                "path.linear_speed_m_s",
                "controller.lookahead_step_s",
            ]);
            return Err(over(
                key,
                format!(
                    "that is {:.2e} control steps of {period} s, each looking {} s ahead in steps of {} s: \
                     {model_steps:.2e} model steps, beyond the budget of {MAX_MODEL_STEPS:e}",
                    t / period,
                    c.lookahead_s,
                    c.lookahead_step_s
                ),
            ));
        }
        let start = if f.start.auto {
            let kin = Kinematics::new(f.robot);
            let search = StartSearch {
                kinematics: &kin,
                region: &region,
                path: &path,
                params: &f.controller,
            };
            let all = search.candidates(&StartGrid::default());
            // A path no controller completes from any start is refused by the controller when it
            // runs (`path_infeasible`): any start in H will do, and none is searched for.
            let refused = Oracle::new(&region, 0.0).check(&path).is_err();
            let best = match search.best_of(&all) {
                Err(_) if refused && !all.is_empty() => all[0],
                other => other.map_err(|e| invalid("start.auto", "true".into(), e.to_string()))?,
            };
            if best.completes || refused {
                best.start
            } else {
                escaping_start(&f, &path, &all, f.start.auto_controller_runs as usize)
                    .map_or(best.start, |(c, _)| c.start)
            }
        } else {
            start
        };
        let name = f.name.clone().unwrap_or_else(|| default_name.to_string());
        Ok(Scenario {
            name,
            source: None,
            file: f,
            path,
            start_shape: start,
        })
    }

    /// Validates a scenario again after its `file` was edited in code.
    pub fn rebuild(sc: Scenario) -> Result<Scenario, ScenarioError> {
        let mut out = Self::validate(sc.file, "", "<edited>", &sc.name)?;
        out.name = sc.name;
        out.source = sc.source;
        Ok(out)
    }

    /// The paper's kinematics (eq. (3), (6)) of the scenario's robot.
    pub fn kinematics(&self) -> Kinematics {
        Kinematics::new(self.file.robot)
    }

    /// The region H of robot poses relative to the sheet where every wheel stays on it (§4).
    pub fn region(&self) -> Region {
        Region::new(self.file.robot, self.file.sheet)
    }

    /// The controller with the file's parameters as they are (for ideal-model runs; a trial's loop
    /// adapts them: `TrialSetup::controller`).
    pub fn controller(&self) -> Controller {
        self.default_trial().controller_with(self.file.controller)
    }

    /// The ideal kinematic plant at the start pose.
    pub fn kinematic_plant(&self) -> KinematicPlant {
        self.default_trial().kinematic_plant()
    }

    /// Everything one trial needs, on `plant` in `loop_kind` (the scenario's own choices are
    /// `file.simulation.plant` and `.loop_kind`).
    pub fn trial(&self, plant: PlantKind, loop_kind: LoopKind) -> TrialSetup {
        TrialSetup {
            stop_on_loss: false,
            robot: self.file.robot,
            sheet: self.file.sheet,
            path: self.path.clone(),
            controller: self.file.controller,
            start_shape: self.start_shape,
            physics: self.file.physics.clone(),
            camera: self.file.camera,
            plant,
            loop_kind,
            kinematic_step_s: self.file.simulation.kinematic_step_s,
            max_duration_s: self.max_duration(),
        }
    }

    /// The trial the scenario file asks for.
    pub fn default_trial(&self) -> TrialSetup {
        self.trial(self.file.simulation.plant, self.file.simulation.loop_kind)
    }

    /// Trial of a batch with trial seed `seed`: the scenario's own plant and loop, the camera's
    /// noise seeded from the trial seed.
    pub(crate) fn batch_trial(&self, seed: u64) -> TrialSetup {
        TrialSetup {
            camera: CameraParams {
                seed,
                ..self.file.camera
            },
            ..self.default_trial()
        }
    }

    /// The time budget of one run (s).
    pub fn max_duration(&self) -> f64 {
        run_time(
            &self.file.simulation,
            &self.file.controller,
            self.path.duration(),
        )
    }
}

/// The default of `start.auto_controller_runs`. Measured on `scenarios/bench/random_paths.toml`
/// (README): 8 took the first 100 paths from 37 to 41 completed under the default policy (before
/// the pivot planner); on the present controller 24 take them from 71 to 76 (trials 4, 12, 18, 58
/// and 94), at three times the start search's cost on a path from which none of the first eight
/// completes.
pub(crate) const AUTO_START_CONTROLLER_RUNS: u32 = 24;

/// The first of up to `tries` [`distinct`](crate::control::distinct) candidates (ranked, best
/// first) from which the full controller, escapes included, completes the path on the ideal model,
/// with that run's switching points; `None` when no run completes.
pub(crate) fn escaping_start(
    file: &ScenarioFile,
    path: &Path,
    candidates: &[crate::control::StartCandidate],
    tries: usize,
) -> Option<(crate::control::StartCandidate, u32)> {
    use rayon::prelude::*;
    // In parallel, the first in rank order that completes: the same start for any thread count.
    crate::control::distinct(candidates, tries)
        .into_par_iter()
        .find_map_first(|c| {
            let sc = Scenario {
                name: String::new(),
                source: None,
                file: file.clone(),
                path: path.clone(),
                start_shape: c.start,
            };
            let summary = crate::sim::run(
                &mut sc.controller(),
                &mut sc.kinematic_plant(),
                &sc.region(),
                sc.max_duration(),
                |_| {},
            );
            (summary.outcome == crate::sim::Outcome::Completed)
                .then_some((c, summary.switching_points))
        })
}

/// The time budget of one run (s): `max_duration_s`, or when it is 0, 3 × the path's nominal
/// duration plus two escapes' budgets (`ControllerParams::default_run_limit_s`).
fn run_time(sim: &SimulationSpec, c: &ControllerParams, path_duration: f64) -> f64 {
    if sim.max_duration_s > 0.0 {
        sim.max_duration_s
    } else {
        c.default_run_limit_s(path_duration)
    }
}

/// The text of `key`'s value as written, or "(not set)".
fn value_text(text: &str, key: &str) -> String {
    locate::value_text(text, key).unwrap_or_else(|| "(not set)".to_string())
}

fn kind_name(kind: PathKind) -> &'static str {
    match kind {
        PathKind::Hexagon => "hexagon",
        PathKind::Waypoints => "waypoints",
    }
}

/// A scenario file's name when it gives none: its file stem.
pub(crate) fn default_name(path: &FsPath) -> String {
    path.file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scenario")
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_default_is_valid() {
        let s = Scenario::builtin_default();
        assert_eq!(s.name, "hexagon");
        assert!(s.region().contains(&s.start_shape));
    }

    #[test]
    fn unknown_key_names_line_and_key() {
        let text = "[robot]\na = 0.03\nwheel_radius = 0.01\n";
        let e = Scenario::from_toml(text, "x.toml", "x").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("x.toml:3:"), "{msg}");
        assert!(msg.contains("wheel_radius"), "{msg}");
    }

    #[test]
    fn wrong_type_names_line() {
        let e = Scenario::from_toml("[sheet]\nwidth = \"wide\"\n", "x.toml", "x").unwrap_err();
        assert!(e.to_string().starts_with("x.toml:2:"), "{e}");
    }

    #[test]
    fn start_outside_h_names_key_value_and_wheel() {
        let text = "[start]\nx_r = 0.0\ny_r = 0.0\n";
        let e = Scenario::from_toml(text, "x.toml", "x").unwrap_err();
        assert_eq!(e.key(), Some("start.x_r"));
        let msg = e.to_string();
        assert!(msg.contains("x.toml:2:1"), "{msg}");
        assert!(
            msg.contains("outside H") && msg.contains("wheel 3"),
            "{msg}"
        );
    }

    #[test]
    fn robot_that_cannot_straddle_is_rejected() {
        // Patches longer than the hand–foot distance: hands and feet cannot be on and off at once.
        let text = "[robot]\na = 0.002\npatch_half_length = 0.003\n";
        let e = Scenario::from_toml(text, "x.toml", "x").unwrap_err();
        assert_eq!(e.key(), Some("robot.a"));
        assert!(
            e.to_string().contains("x.toml:2:1") && e.to_string().contains("0.002"),
            "{e}"
        );
        // A robot wider than the sheet.
        let text = "[robot]\nb = 0.2\n";
        let e = Scenario::from_toml(text, "x.toml", "x").unwrap_err();
        assert_eq!(e.key(), Some("robot.a"), "{e}");
    }

    #[test]
    fn a_robot_too_small_for_the_model_is_rejected_not_a_panic() {
        // b = 1e-300 puts both wheels of an axle at one y in f64: the twist's normal matrix is singular.
        let e = Scenario::from_toml("[robot]\nb = 1e-300\n", "x.toml", "x").unwrap_err();
        assert_eq!(e.key(), Some("robot.b"), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("x.toml:2:1") && msg.contains("1e-300"),
            "{msg}"
        );
        assert!(Scenario::from_toml("[robot]\nc = 20.0\n", "x.toml", "x").is_err());
    }

    #[test]
    fn out_of_range_value_is_named() {
        let e =
            Scenario::from_toml("[controller]\nalpha_gain = -3.0\n", "x.toml", "x").unwrap_err();
        assert_eq!(
            e.to_string(),
            "x.toml:2:1: key 'controller.alpha_gain' = -3.0: must be a finite number between 0.01 and 1e5 rad/s per m"
        );
    }
}
