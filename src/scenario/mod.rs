//! Scenario files: the TOML schema, its defaults, and validation with errors that name the file, the
//! key, its line and column, and the value.
//!
//! Every table and key is optional; what is left out takes the built-in default (the paper's hexagon
//! with the switching-free start found by `mobipulator search-start`). Not here: running anything.

pub mod include;
mod locate;
pub mod sampling;

use std::path::{Path as FsPath, PathBuf};

use nalgebra::Vector2;
use serde::Deserialize;
use thiserror::Error;

use crate::control::{Controller, ControllerParams, StartGrid, StartSearch};
use crate::model::{Kinematics, Path, Pose2, Region, RobotGeometry, Sheet};
use crate::plant::physics::{PhysicsError, PhysicsParams};
use crate::plant::{KinematicPlant, PhysicsPlant};
use crate::sensing::{CameraError, CameraParams};
use crate::sim::{LoopKind, PlantKind, TrialSetup};

/// K of §6.2 (1/s on x_P, y_P, θ_P) when a scenario does not set `controller.feedback_gain`: an error
/// decays with a 1 s time constant, slow beside the 0.1 s frame period plus latency (K·delay ≈ 0.15,
/// well inside the stable range of a delayed proportional loop) and fast beside the 180 s path. The
/// camera noise it feeds through (≈0.5 mm · 1 /s) is small beside the 1.2 cm/s path speed.
pub const DEFAULT_FEEDBACK_GAIN_PER_S: [f64; 3] = [1.0; 3];

/// Smallest robot dimension (a, b, c) a scenario may give (m).
pub const ROBOT_LENGTH_MIN_M: f64 = 1e-4;
/// Largest robot dimension a scenario may give (m).
pub const ROBOT_LENGTH_MAX_M: f64 = 10.0;

/// A point fixed on the sheet whose pose the path prescribes: named, or `[x, y]` in the sheet frame (m).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ReferencePoint {
    Named(NamedPoint),
    Coordinates([f64; 2]),
}

/// Named points of the sheet. The robot works at the −x edge when θ_R = 0 (heading along the sheet's x).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NamedPoint {
    Centre,
    EdgeMinusX,
    EdgePlusX,
    EdgeMinusY,
    EdgePlusY,
}

impl ReferencePoint {
    pub fn resolve(&self, sheet: &Sheet) -> Vector2<f64> {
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
pub enum PathKind {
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
    pub kind: PathKind,
    /// The sheet point whose pose the path prescribes; in-place rotations turn about it.
    pub reference_point: ReferencePoint,
    /// Nominal speed of straight moves at β = 1 (m/s).
    pub linear_speed_m_s: f64,
    /// Nominal rate of in-place rotations at β = 1 (deg/s).
    pub angular_speed_deg_s: f64,
    /// Hexagon: the reference point's start pose `[x (m), y (m), heading (deg)]`.
    pub start: [f64; 3],
    /// Hexagon: vertex-to-vertex width (m); §6 uses 8 robot widths, 56 cm.
    pub width_m: f64,
    /// Hexagon: the sheet's turn at each vertex (deg).
    pub turn_deg: f64,
    /// Hexagon: direction of travel relative to the sheet's heading (deg).
    pub travel_offset_deg: f64,
    /// Waypoints: `[x (m), y (m), heading (deg)]` of the reference point.
    pub waypoints: Vec<[f64; 3]>,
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
    /// x_R (m), sheet frame.
    pub x_r: f64,
    /// y_R (m), sheet frame.
    pub y_r: f64,
    /// θ_R (deg).
    pub theta_r_deg: f64,
    /// Search the start pose instead (`control::start`): every sheet edge, offsets along it and
    /// headings; the one with the most clearance over the path under the tracking policy. `x_r`,
    /// `y_r` and `theta_r_deg` are then not used.
    pub auto: bool,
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
    /// Largest RK4 step of the kinematic plant (s).
    pub kinematic_step_s: f64,
    /// A run stops here whatever the controller is doing (s). Zero means 3 × the path's nominal
    /// duration plus the time of `max_repetitions` bracket repetitions.
    pub max_duration_s: f64,
    /// A batch trial's `goal_reached` asks that the sheet end within this distance of the path's
    /// goal (m). 2 cm: beyond the paper's 1.4 cm location error after R in closed loop, well inside
    /// its 16 cm of open-loop drift. The replayed open loop always "completes" its path; this asks
    /// where it got to.
    pub goal_tolerance_m: f64,
    /// ... and within this heading of the goal's (degrees).
    pub goal_tolerance_deg: f64,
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
    /// are written once there. A table may stand in only one of the two.
    pub base: Option<String>,
    pub robot: RobotGeometry,
    pub sheet: Sheet,
    pub path: PathSpec,
    pub start: StartSpec,
    /// `controller.feedback_gain` left out means [`DEFAULT_FEEDBACK_GAIN_PER_S`] (closed loop uses it;
    /// open loop never feeds back).
    pub controller: ControllerParams,
    pub simulation: SimulationSpec,
    /// The rapier2d plant's parameters (all optional; defaults in `PhysicsParams`).
    pub physics: PhysicsParams,
    /// The overhead camera.
    pub camera: CameraParams,
}

/// A scenario that parsed and validated: everything a run needs.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub source: Option<PathBuf>,
    pub file: ScenarioFile,
    pub path: Path,
    pub start_shape: Pose2,
}

/// A bad scenario: where, which key, what value, and why.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    #[error("cannot read scenario '{file}': {message}")]
    Io { file: String, message: String },
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{file}:{}: key '{key}' = {value}: {message}", location_text(*.location))]
    Invalid {
        file: String,
        key: String,
        /// Line and column of the key, when the file sets it (else the default was bad).
        location: Option<(usize, usize)>,
        value: String,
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
        let file = path.display().to_string();
        let (text, map) = include::read(path)?;
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scenario")
            .to_string();
        let mut sc = Self::from_toml(&text, &file, &stem).map_err(|e| map.remap(e))?;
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
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    key,
                    format!("{v}"),
                    "must be a positive number".into(),
                ))
            }
        };
        let non_negative = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    key,
                    format!("{v}"),
                    "must be zero or positive".into(),
                ))
            }
        };
        let finite = |key: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(invalid(
                    key,
                    format!("{v}"),
                    "must be a finite number".into(),
                ))
            }
        };
        // A robot's dimensions between 0.1 mm and 10 m: outside that the model's matrices lose their
        // rank in f64 (b = 1e-300 put both wheels of an axle at one y) and no desk holds the robot.
        let length = |key: &str, v: f64| {
            positive(key, v)?;
            if (ROBOT_LENGTH_MIN_M..=ROBOT_LENGTH_MAX_M).contains(&v) {
                Ok(())
            } else {
                Err(invalid(
                    key,
                    format!("{v:?}"),
                    format!("must be between {ROBOT_LENGTH_MIN_M} and {ROBOT_LENGTH_MAX_M} m"),
                ))
            }
        };
        let r = &f.robot;
        length("robot.a", r.a)?;
        length("robot.b", r.b)?;
        length("robot.c", r.c)?;
        non_negative("robot.patch_half_length", r.patch_half_length)?;
        non_negative("robot.patch_half_width", r.patch_half_width)?;
        positive("sheet.width", f.sheet.width)?;
        positive("sheet.height", f.sheet.height)?;
        let p = &f.path;
        positive("path.linear_speed_m_s", p.linear_speed_m_s)?;
        positive("path.angular_speed_deg_s", p.angular_speed_deg_s)?;
        for (k, v) in p.start.iter().enumerate() {
            finite(&format!("path.start[{k}]"), *v)?;
        }
        let c = &f.controller;
        positive("controller.alpha_gain", c.alpha_gain)?;
        positive("controller.control_period_s", c.control_period_s)?;
        positive("controller.lookahead_s", c.lookahead_s)?;
        positive("controller.lookahead_step_s", c.lookahead_step_s)?;
        non_negative("controller.switch_length_m", c.switch_length_m)?;
        positive("controller.escape_clearance_m", c.escape_clearance_m)?;
        positive("controller.bracket_dt_s", c.bracket_dt_s)?;
        non_negative("controller.end_margin_m", c.end_margin_m)?;
        for (k, v) in c.feedback_gain.iter().enumerate() {
            non_negative(&format!("controller.feedback_gain[{k}]"), *v)?;
        }
        if c.no_progress_repetitions == 0 {
            return Err(invalid(
                "controller.no_progress_repetitions",
                "0".into(),
                "must be at least 1".into(),
            ));
        }
        if c.max_repetitions == 0 {
            return Err(invalid(
                "controller.max_repetitions",
                "0".into(),
                "must be at least 1".into(),
            ));
        }
        positive("simulation.kinematic_step_s", f.simulation.kinematic_step_s)?;
        non_negative("simulation.max_duration_s", f.simulation.max_duration_s)?;
        positive("simulation.goal_tolerance_m", f.simulation.goal_tolerance_m)?;
        positive(
            "simulation.goal_tolerance_deg",
            f.simulation.goal_tolerance_deg,
        )?;
        f.camera.validate().map_err(|e| match e {
            CameraError::InvalidParam {
                field,
                value,
                reason,
            } => invalid(
                &format!("camera.{field}"),
                format!("{value}"),
                reason.to_string(),
            ),
        })?;
        f.physics.validate_for(&f.robot).map_err(|e| match e {
            PhysicsError::InvalidParam {
                field,
                value,
                reason,
            } => invalid(&format!("physics.{field}"), value, reason),
            other => invalid("physics", String::new(), other.to_string()),
        })?;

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
        finite("start.x_r", start.x)?;
        finite("start.y_r", start.y)?;
        finite("start.theta_r_deg", start.theta)?;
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
            PathKind::Hexagon => {
                positive("path.width_m", p.width_m)?;
                finite("path.turn_deg", p.turn_deg)?;
                Path::hexagon(
                    Pose2::new(p.start[0], p.start[1], p.start[2].to_radians()),
                    p.width_m,
                    p.turn_deg.to_radians(),
                    p.travel_offset_deg.to_radians(),
                    reference,
                    p.linear_speed_m_s,
                    p.angular_speed_deg_s.to_radians(),
                )
            }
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
        let start = if f.start.auto {
            let kin = Kinematics::new(f.robot);
            StartSearch {
                kinematics: &kin,
                region: &region,
                path: &path,
                params: &f.controller,
            }
            .best(&StartGrid::default())
            .map_err(|e| invalid("start.auto", "true".into(), e.to_string()))?
            .start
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

    pub fn kinematics(&self) -> Kinematics {
        Kinematics::new(self.file.robot)
    }

    pub fn region(&self) -> Region {
        Region::new(self.file.robot, self.file.sheet)
    }

    pub fn controller(&self) -> Controller {
        Controller::new(
            self.kinematics(),
            self.region(),
            self.path.clone(),
            self.file.controller,
        )
    }

    /// The sheet's start pose: on its path at s = 0.
    pub fn start_paper(&self) -> Pose2 {
        self.path.paper_pose(0.0)
    }

    pub fn kinematic_plant(&self) -> KinematicPlant {
        KinematicPlant::new(
            self.kinematics(),
            self.start_paper(),
            self.start_shape,
            self.file.simulation.kinematic_step_s,
        )
    }

    /// The physics plant at the start pose.
    pub fn physics_plant(&self) -> Result<PhysicsPlant, PhysicsError> {
        self.trial(PlantKind::Physics, LoopKind::Open)
            .physics_plant()
    }

    /// Everything one trial needs, on `plant` in `loop_kind` (the scenario's own choices are
    /// `file.simulation.plant` and `.loop_kind`).
    pub fn trial(&self, plant: PlantKind, loop_kind: LoopKind) -> TrialSetup {
        TrialSetup {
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

    /// The time budget of one run (s).
    pub fn max_duration(&self) -> f64 {
        let s = &self.file.simulation;
        if s.max_duration_s > 0.0 {
            s.max_duration_s
        } else {
            let c = &self.file.controller;
            3.0 * self.path.duration() + 2.0 * c.bracket_dt_s * c.max_repetitions as f64
        }
    }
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
            "x.toml:2:1: key 'controller.alpha_gain' = -3: must be a positive number"
        );
    }
}
