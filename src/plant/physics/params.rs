//! Parameters of the physics plant ([`PhysicsParams`]) and their validation.
//!
//! Every quantity carries its unit in its name or its doc line. Defaults describe the paper's robot as
//! far as the paper gives it (MODEL.md §6: a ≈7 cm robot, rubber O-rings, US-letter sheet) and otherwise
//! plausible figures for a small geared-motor robot; they are scenario parameters, not measurements.
//!
//! Not here: the robot's nominal geometry (`model::RobotGeometry`, the controller's model), or how the
//! parameters are used (`plant`).

use serde::Deserialize;
use thiserror::Error;

use crate::bounds::{self, ParamError};
use crate::model::RobotGeometry;

/// Smallest physics step (s): a hundredth of the default millisecond, ten times finer than the
/// finest step of the convergence study; below it a run of the 3-minute path is 1e7+ steps.
pub(crate) const DT_MIN_S: f64 = 1e-5;
/// Largest physics step (s): at 10 ms a wheel reversal (a few ms) falls inside one step.
pub(crate) const DT_MAX_S: f64 = 1e-2;

/// Errors from building or configuring the physics plant.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PhysicsError {
    /// A parameter is out of range; `field` is its path in [`PhysicsParams`].
    #[error("physics parameter `{field}` = {value} is invalid: {reason}")]
    Param {
        /// The parameter's path in [`PhysicsParams`].
        field: String,
        /// The value it was given, as text.
        value: String,
        /// The range or rule it breaks.
        reason: String,
    },
    /// The nominal robot geometry or sheet cannot be simulated.
    #[error("invalid geometry: {0}")]
    Geometry(String),
    /// The initial plant state is not usable.
    #[error("invalid initial state: {0}")]
    State(String),
}

/// Static and kinetic Coulomb coefficients of one pair of surfaces (both dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionPair {
    /// Static coefficient μ_s (dimensionless): a sticking contact holds up to μ_s·N. Range 0–5.
    pub mu_static: f64,
    /// Kinetic coefficient μ_k (dimensionless, ≤ μ_s): a sliding contact pulls with μ_k·N. Range 0–5.
    pub mu_kinetic: f64,
}

impl FrictionPair {
    /// The pair with static coefficient `mu_static` and kinetic `mu_kinetic` (dimensionless).
    pub const fn new(mu_static: f64, mu_kinetic: f64) -> Self {
        Self {
            mu_static,
            mu_kinetic,
        }
    }
}

/// One wheel's drivetrain: motor, gearbox and O-ring, seen at the wheel.
///
/// The defaults are a 6 V micro metal gear motor with a 100:1 gearbox (the datasheet class of
/// Pololu's "100:1 Micro Metal Gearmotor HP 6V": 320 rpm without load, 2.2 kg·cm ≈ 0.22 N·m and
/// 1.6 A at stall, at 6 V); rotor inertia and electrical time constant are not on such datasheets and
/// are estimates for a motor of that size, stated below.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DrivetrainParams {
    /// Spin inertia of the wheel, hub and output shaft about the axle (kg·m²), without the rotor.
    /// 2e-7: a 12 mm wheel of a few grams. Range 1e-10–0.01 kg·m².
    pub spin_inertia_kg_m2: f64,
    /// Inertia of the motor's rotor about its own axis (kg·m²); it reaches the wheel multiplied by
    /// `gear_ratio`². 1e-8 (0.1 g·cm²): a ≈1.5 g rotor of ≈4 mm radius in a 10 × 12 mm can
    /// (½mr² ≈ 1.2e-8). Reflected, 1e-4 kg·m², it dominates the wheel's inertia. Range 0–1e-4.
    pub rotor_inertia_kg_m2: f64,
    /// Gearbox ratio, motor turns per wheel turn (dimensionless). 100. Range 1–10 000.
    pub gear_ratio: f64,
    /// Stall torque at the wheel at `supply_voltage_v` (N·m), gearbox losses included. 0.216
    /// (2.2 kg·cm, datasheet). Range 1e-4–10 N·m.
    pub stall_torque_nm: f64,
    /// Wheel speed without load at `supply_voltage_v` (rad/s). 33.5 (320 rpm, datasheet). Range
    /// 0.1–10 000 rad/s.
    pub no_load_speed_rad_s: f64,
    /// Supply voltage, the largest the servo can apply (V). 6 (the motor's rating). Range 0.1–100 V.
    pub supply_voltage_v: f64,
    /// Electrical time constant L/R of the winding (s): the torque follows the torque–speed line
    /// with this lag. 5e-4: R = 6 V / 1.6 A = 3.75 Ω with an assumed ≈2 mH. Range 0–1 s.
    pub electrical_time_constant_s: f64,
    /// Proportional gain of the velocity servo (V per rad/s of speed error). 0.38 with the integral
    /// gain below puts the servo's two poles together at 1/(10 ms) for the default motor
    /// (critically damped: K_v·k_p + b = 2J/T, K_v·k_i = J/T², T = 10 ms). Range 1e-6–1000.
    pub servo_gain_v_s_per_rad: f64,
    /// Integral gain of the velocity servo (V per rad of accumulated speed error); clamped to
    /// ±`supply_voltage_v` (anti-windup). 28 (see `servo_gain_v_s_per_rad`). Range 0–1e5.
    pub servo_integral_gain_v_per_rad: f64,
    /// Coulomb (threshold) torque of the O-ring and gearbox (N·m): below it the wheel does not turn.
    /// Range 0–10 N·m.
    pub threshold_torque_nm: f64,
}

impl Default for DrivetrainParams {
    fn default() -> Self {
        Self {
            spin_inertia_kg_m2: 2.0e-7,
            rotor_inertia_kg_m2: 1.0e-8,
            gear_ratio: 100.0,
            stall_torque_nm: 0.216,
            no_load_speed_rad_s: 320.0 * std::f64::consts::TAU / 60.0,
            supply_voltage_v: 6.0,
            electrical_time_constant_s: 5.0e-4,
            servo_gain_v_s_per_rad: 0.38,
            servo_integral_gain_v_per_rad: 28.0,
            // §2.2: the O-rings make the wheels need a threshold torque before they turn.
            threshold_torque_nm: 2.0e-3,
        }
    }
}

/// The tangential law of the O-ring patches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TangentialLaw {
    /// The brush model: a tangential stiffness from the rubber's shear modulus and the patch, with
    /// the brush curve up to sliding and bristles renewed over the patch's half-length as it rolls.
    #[default]
    Brush,
    /// A stiff stick (the solver's `implicit.rigidity_per_s`), then Coulomb sliding: no creep.
    Rigid,
}

/// Where the O-ring's damper acts in the implicit step (`[physics.oring] damper`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DamperForm {
    /// The damper c = Kτ on the patch's slip at the step's end, beside the spring at the step's
    /// end: the force K(z' + τρu'), which carries backward Euler's own damper K·h on top of the
    /// rubber's (18 % of its ζ at 0.25 ms steps for the chassis's 43.5 Hz ringing).
    #[default]
    Slip,
    /// The damper at K(τ − h) on the bristles' shear rate over the step, (z' − z₀)/h with their
    /// renewal as the patch rolls (none for steps longer than τ): the force
    /// K(z' + (τ − h)(z' − z₀)/h). Backward Euler's K·h and it add up to the rubber's Kτ, so the
    /// ringing decays at the rubber's rate at every step up to τ, and a steadily rolling patch
    /// creeps as the lossless brush does at every step. Not the default: over the accuracy
    /// criterion (`cargo bench --bench step_accuracy -- 20 --perturb 5e-5 --check-dt 0.000125
    /// --cloud`) it leaves 70 of 81 cases inside against the default's 73 (README).
    ShearRate,
}

/// The O-ring contact patches (`[physics.oring]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ORingParams {
    /// Shore A hardness of the rubber (dimensionless, 30–90). 70: the standard nitrile O-ring
    /// compound (ISO 3601 general purpose, NBR 70); E ≈ 5.5 MPa by Gent's relation (`oring`).
    /// Range 30–90.
    pub shore_a_hardness: f64,
    /// Cord diameter (cross-section) of the O-ring (m). 1.78 mm: the smallest AS568 / ISO 3601
    /// cross-section (0.070 in), which fits a 12 mm wheel. Range 0.1–20 mm.
    pub cross_section_m: f64,
    /// Tangential law of the patches: `brush` (compliant, the default) or `rigid`.
    pub tangential: TangentialLaw,
    /// Whether a patch resists twisting (spin friction, the combined limit surface) or is a point.
    pub spin_friction: bool,
    /// Loss factor tan δ of the rubber in shear (dimensionless): the hysteresis of the patch's
    /// tangential compliance, a Kelvin–Voigt damper c = K·tan δ/(2π f) beside the brush stiffness
    /// K (matched at `loss_factor_frequency_hz`). 0.2: nitrile (NBR) compounds of Shore A 50–90
    /// have tan δ 0.10–0.30 at 10–100 Hz and room temperature (the table of
    /// <https://materialmap.github.io/rubber_damping_reference.html>, from dynamic mechanical
    /// measurements). 0: a lossless patch. Range 0–1.
    pub loss_factor: f64,
    /// Frequency at which the Kelvin–Voigt damper has the loss factor `loss_factor` (Hz); its loss
    /// factor grows in proportion to frequency about it. 45: the chassis's ringing on its four
    /// patches (√(4K/m) = 43.5 Hz across the wheels for K = 5.6 kN/m and 0.3 kg; 45 Hz measured
    /// along them, `oring`). Range 1–1000 Hz.
    pub loss_factor_frequency_hz: f64,
    /// Where the damper acts in the implicit step: `slip` (the default) or `shear_rate`
    /// ([`DamperForm`]).
    pub damper: DamperForm,
}

impl Default for ORingParams {
    fn default() -> Self {
        Self {
            shore_a_hardness: 70.0,
            cross_section_m: 1.78e-3,
            tangential: TangentialLaw::Brush,
            spin_friction: true,
            loss_factor: 0.2,
            loss_factor_frequency_hz: 45.0,
            damper: DamperForm::Slip,
        }
    }
}

impl ORingParams {
    /// τ = c/K = tan δ/(2π f): the patch's Kelvin–Voigt damping time (s).
    pub fn damping_time_s(&self) -> f64 {
        self.loss_factor / (std::f64::consts::TAU * self.loss_factor_frequency_hz)
    }
}

/// How the wheels' normal loads are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadModel {
    /// A rigid chassis on four O-rings of the Hertz stiffness (`loads`), recomputed every step.
    #[default]
    Chassis,
    /// Fixed shares of the weight (`weight_share`).
    FixedShares,
}

/// The wheels' normal loads (`[physics.loads]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadParams {
    /// `chassis` (the default) or `fixed_shares`.
    pub model: LoadModel,
    /// Thickness of the sheet (m): it lifts a wheel standing on it. 1e-4: 80 g/m² office paper.
    /// Range 0–5 mm.
    pub sheet_thickness_m: f64,
    /// Centre of mass relative to the robot's centre, robot frame (x forward, y left) (m). Range
    /// ±0.1 m each.
    pub centre_of_mass_offset_m: [f64; 2],
    /// Stiffness of the chassis at each wheel mount against its twist (N/m), in series with the
    /// O-ring's Hertz stiffness: a plate twisted by alternating corner forces ±F deflects each corner
    /// by F·ab/(2D(1 − ν)), D = Et³/12(1 − ν²) (Kirchhoff plate in pure twist; S. Timoshenko and
    /// S. Woinowsky-Krieger, *Theory of Plates and Shells*, 1959, ch. 2), so k = Et³/(6(1 + ν)ab)
    /// for mounts at (±a, ±b). 1.2e4: a 3 mm cast acrylic plate (E = 3.2 GPa, ν = 0.35), the usual
    /// laser-cut chassis of a prototype, with the default a = b = 3 cm. Range 10–1e12 N/m (1e12: a
    /// rigid chassis).
    pub chassis_twist_stiffness_n_per_m: f64,
}

/// Young's modulus of cast acrylic (PMMA) (Pa), a datasheet figure (3.1–3.3 GPa).
const ACRYLIC_E_PA: f64 = 3.2e9;
/// Poisson's ratio of acrylic (dimensionless).
const ACRYLIC_NU: f64 = 0.35;

impl Default for LoadParams {
    fn default() -> Self {
        Self {
            model: LoadModel::Chassis,
            sheet_thickness_m: 1.0e-4,
            centre_of_mass_offset_m: [0.0; 2],
            chassis_twist_stiffness_n_per_m: ACRYLIC_E_PA * 0.003f64.powi(3)
                / (6.0 * (1.0 + ACRYLIC_NU) * 0.03 * 0.03),
        }
    }
}

/// How one physical wheel differs from the nominal geometry (all zero: a perfect robot).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelTolerance {
    /// Actual radius minus the nominal radius c (m). Range ±1 cm, and the radius stays within
    /// 0.5–1.5 c (an O-ring half its radius off is a different wheel).
    pub radius_offset_m: f64,
    /// Yaw of the axle away from the nominal (rad, counter-clockwise): the wheel rolls along the
    /// robot's x axis turned by this angle. Range ±π/4 (beyond it the wheel drives sideways).
    pub axle_yaw_rad: f64,
    /// Offset of the contact point from its nominal position, robot frame (x forward, y left) (m).
    /// Range ±1 cm each (a third of the 3 cm half-axle).
    #[serde(deserialize_with = "crate::bounds::exact")]
    pub position_offset_m: [f64; 2],
}

/// Which solver computes each step's friction and drivetrain forces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// Inertia, friction circles and drivetrains as one convex problem per step, minimised by Newton's
    /// method (`implicit`); the bodies' poses then advance under the impulses found by rapier's
    /// free-body position update (`Scene::advance_bodies`).
    #[default]
    Implicit,
    /// rapier's projected Gauss–Seidel on joint motors, re-solved until Coulomb's law holds
    /// (`friction`). Slower; kept as an independent check of the implicit solver.
    Joints,
}

/// How the implicit solver's step lengths are chosen (`[physics.implicit] step`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepKind {
    /// Between `min_dt_s` and `max_dt_s`, each step as long as the local error bound
    /// `step_error_m` allows, short after a command change, a stick/slip change or an edge crossing
    /// (`stepping`).
    #[default]
    Adaptive,
    /// Every step `dt_s` long (cut into equal parts that end on each advance's end).
    Fixed,
}

/// The implicit solver's parameters (`[physics.implicit]`): what only its Newton solve and its step
/// lengths read.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImplicitParams {
    /// `adaptive` (the default) or `fixed` (every step `[physics] dt_s`; the reference runs of
    /// `cargo bench --bench step_accuracy` are fixed at 0.25 ms).
    pub step: StepKind,
    /// Adaptive steps: the shortest step (s), taken after a patch changes between sticking and
    /// sliding or crosses the sheet's edge, and where the error bound asks for no longer. 0.25 ms:
    /// the step of the accuracy reference; at 1 ms a foot of realistic R closed-loop trial 1 breaks
    /// loose at a stick/slip change that 0.25 ms, 0.5 ms and 2 ms steps all hold. Range 1e-5–0.01 s.
    pub min_dt_s: f64,
    /// Adaptive steps: the longest step (s), also the length of the loops' observation pieces (the
    /// closed loop's metrics sample the plant after each; the open loop records ω(t) in pieces of
    /// it). 20 ms: a hand patch moves 0.24 mm in it at the hexagon's 1.2 cm/s, a tenth of its length.
    /// Range `min_dt_s`–0.1 s.
    pub max_dt_s: f64,
    /// Adaptive steps, open loop: the local error bound (m), the most any point of the robot, of
    /// the sheet or of a wheel's rim may be displaced differently from the trapezoidal rule in one
    /// step (h/2·|Δv|). Nothing corrects an open-loop replay, so its steps' errors add up into its
    /// end pose: at 1e-7 m the first 20 realistic hexagon and R open-loop trials are within 0.5 mm
    /// and 0.1° of fixed 0.25 ms steps in every pose metric but two, whose references are not
    /// determinate at that size (hexagon trial 17 loses its drive at 4.4 s; R trial 6's reference
    /// moves 0.21° with its start moved by 5e-5 m; `switch_r_open_loop.toml`'s near-slip bound,
    /// `near_slip_step_error_m` 3e-8 m, brings it inside); at 3e-7 m R trial 10, whose reference
    /// does not move, ends 2.2 mm and 1.0° from it (`cargo bench --bench step_accuracy -- 20
    /// --only open`; README). Range 1e-12–1e-3 m.
    pub step_error_m: f64,
    /// Adaptive steps, closed loop outside tracking: the same local error bound (m) while a
    /// switching-point motion is under way (bracket repetitions, the approach to a pinch, a
    /// searched sequence) and before the first frame. The wheels reverse and the patches pass
    /// between sticking and sliding there, and the loop's correction does not keep the motion's
    /// error from mattering: 3e-7 m. Under 3e-6 m realistic R closed-loop trial 8 slides 54 mm
    /// off the path that the reference holds to 4.5 mm (at 1e-6 m it holds). Tighter here alone
    /// (3e-8 or 1e-8 m) leaves R trials 4 and 14 outside 0.5 mm and 0.1° of the fixed 0.25 ms
    /// reference at 1.9–3.6 times the R trials' CPU time; the near-slip bound that
    /// `switch_r_closed_loop.toml` sets (`near_slip_step_error_m`) brings both inside (README).
    /// Range 1e-12–1e-3 m.
    pub escape_step_error_m: f64,
    /// Adaptive steps, closed loop while it tracks the path: the same local error bound (m) while
    /// the camera's feedback servos the sheet along the path and no switching-point motion
    /// (bracket repetitions, the approach to a pinch) is under way; those keep
    /// `escape_step_error_m`. Tracking, the loop corrects the measured poses at every frame, so a step's
    /// error does not add up beyond a frame's interval: 1e-5 m over the 6–8 steps of a 10 Hz frame
    /// is at most 80 µm, a sixth of the camera's default noise (σ 0.5 mm). Measured (`cargo bench
    /// --bench step_accuracy -- 20 --only closed`): every pose metric of the first 20 realistic
    /// closed-loop hexagon trials that keep their drive within 0.5 mm and 0.1° of fixed 0.25 ms
    /// steps; the micrometres and hundredths of a degree it leaves between the two runs move a
    /// switching test on R trial 4, whose reference leaves the target too with its start moved by
    /// that size, and a patch sticking again on R trial 14, whose reference does not (README). At
    /// 1e-7 m R trial 14 is inside and the perfect-robot hexagon takes 2.4–3.0 times the CPU
    /// time; the R scenario's near-slip bound (`near_slip_step_error_m`) brings R trials 4 and 14
    /// inside and leaves the hexagon's steps as they are. Range 1e-12–1e-3 m.
    pub closed_loop_step_error_m: f64,
    /// Adaptive steps, either loop: the local error bound (m) while a patch is near its stick/slip
    /// boundary (a wheel's utilisation of its limit surface at least `near_slip_utilisation` at a
    /// step's end, sliding included), where it is tighter than the motion's bound (`step_error_m`,
    /// `escape_step_error_m`, `closed_loop_step_error_m`). Absent by default (no such bound): on
    /// the realistic hexagon's closed-loop trials, whose fighting wheels keep a patch near its
    /// limit much of the time, 1e-7 m from 0.9 takes 1.7–2.1 times the CPU time and brings no
    /// case inside. `switch_r_closed_loop.toml` sets 1e-7 m: there a foot near its limit decides
    /// whether it sticks again or slides on (realistic R closed-loop trial 14), and R trials 4
    /// and 14 come within 0.5 mm and 0.1° of the fixed 0.25 ms reference at about 1.15 times
    /// the R trials' CPU time (README). Range 1e-12–1e-3 m.
    pub near_slip_step_error_m: Option<f64>,
    /// Adaptive steps: the utilisation of a wheel's limit surface (0–1; 1 is sliding) from which
    /// its patch counts as near its stick/slip boundary and `near_slip_step_error_m` applies. 0.9:
    /// from 0.95 R trial 14's foot, at 0.99 of its limit before it sticks again, is not held to
    /// the bound early enough and the trial ends 3.2 mm and 1.2° from the reference (README).
    /// Range 0.5–1.
    pub near_slip_utilisation: f64,
    /// Adaptive steps: reject a step longer than `min_dt_s` in which a patch changed between
    /// sticking and sliding, reached or left the sheet's edge, or the sheet started or stopped on
    /// the desk, or whose error estimate is over four times the bound, and take it again shorter
    /// from the state before it (`stepping`). When on, every event is crossed by a step of
    /// `min_dt_s`, as at fixed steps, and every longer step's error estimate stays within four times
    /// the bound (steps of `min_dt_s` cannot be shortened and are never rejected). Off by default
    /// because it does not bring the closed loop nearer the fixed-step reference: without it the
    /// step in which an event happens keeps its length (on realistic R closed-loop trial 14 the
    /// 20 ms step in which the sheet starts to slide on the desk has an estimate of 1.5e-4 m, 15
    /// times the tracking bound), yet with it the same of the realistic robot's first 20 closed-loop
    /// trials of each scenario stay outside 0.5 mm and 0.1° of the fixed 0.25 ms reference, and one
    /// more (R trial 6, 0.13°) moves outside (`cargo bench --bench step_accuracy -- 20 --only closed
    /// --reject`; README).
    pub reject_event_steps: bool,
    /// A step has converged when its gradient proves the velocities within this of the step's
    /// solution (m/s; yaw rates and spins count at a lever of the body's size and the wheel's
    /// radius). 1e-8 m/s: over
    /// the longest step (20 ms) a position error of 2e-10 m, a thousandth of the tightest local
    /// error bound (`step_error_m`); on the perfect-robot hexagon 2.28 Newton iterations a step
    /// against 2.73 at 1e-10 m/s, the CI gate's trials succeeding as at 1e-10 m/s with path errors
    /// within 4.3 µm of those. Range 1e-15–1e-3 m/s (coarser is not converged). Below about 1e-9
    /// m/s some steps cannot prove it in f64 (the bound's rounding floor, about rigidity·h·ε·|u|
    /// over a mass: 1e-10 m/s at 1 ms steps, more at longer ones) and count as unsettled.
    pub newton_tolerance_m_s: f64,
    /// Stick stiffness of the rigid friction contacts (1/s): the sheet on the desk, the O-rings with
    /// `oring.tangential = "rigid"`, and the drivetrains' threshold torque. A sticking contact is a
    /// stiffness of this × its lightest effective mass on the slip, so a contact held by F creeps at
    /// F/(m·rigidity); the threshold torque holds a wheel with this × spin inertia. 1e9: the hands'
    /// creep under the ≈0.2 N that move the sheet is then ≈1e-7 m/s, and the perfect robot's hexagon
    /// (60 s) ends 0.036 mm from the ideal model (1e8: 0.14 mm; 1e10: 0.028 mm). Range 1e3–1e13.
    pub rigidity_per_s: f64,
    /// Newton iterations per step at most; a step that runs out counts as unsettled. Range
    /// 1–10 000.
    pub newton_max_iterations: usize,
}

impl Default for ImplicitParams {
    fn default() -> Self {
        Self {
            step: StepKind::Adaptive,
            min_dt_s: 2.5e-4,
            max_dt_s: 0.02,
            step_error_m: 1.0e-7,
            escape_step_error_m: 3.0e-7,
            closed_loop_step_error_m: 1.0e-5,
            near_slip_step_error_m: None,
            near_slip_utilisation: 0.9,
            reject_event_steps: false,
            newton_tolerance_m_s: 1.0e-8,
            rigidity_per_s: 1.0e9,
            newton_max_iterations: 50,
        }
    }
}

impl ImplicitParams {
    /// Each field within the range of its doc line.
    pub fn validate(&self) -> Result<(), ParamError> {
        bounds::range("min_dt_s", self.min_dt_s, DT_MIN_S, DT_MAX_S, "s")?;
        bounds::range("max_dt_s", self.max_dt_s, self.min_dt_s, 0.1, "s")?;
        bounds::range("step_error_m", self.step_error_m, 1e-12, 1e-3, "m")?;
        bounds::range(
            "escape_step_error_m",
            self.escape_step_error_m,
            1e-12,
            1e-3,
            "m",
        )?;
        bounds::range(
            "closed_loop_step_error_m",
            self.closed_loop_step_error_m,
            1e-12,
            1e-3,
            "m",
        )?;
        if let Some(b) = self.near_slip_step_error_m {
            bounds::range("near_slip_step_error_m", b, 1e-12, 1e-3, "m")?;
        }
        bounds::range(
            "near_slip_utilisation",
            self.near_slip_utilisation,
            0.5,
            1.0,
            "",
        )?;
        bounds::range(
            "newton_tolerance_m_s",
            self.newton_tolerance_m_s,
            1e-15,
            1e-3,
            "m/s",
        )?;
        bounds::range("rigidity_per_s", self.rigidity_per_s, 1e3, 1e13, "1/s")?;
        bounds::count(
            "newton_max_iterations",
            self.newton_max_iterations as u64,
            1,
            10_000,
        )
    }
}

/// The joint solver's parameters (`[physics.joints]`): what only rapier's PGS and its re-solve
/// loop read.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointParams {
    /// rapier solver iterations per step, which rapier runs as substeps of `dt_s / solver_iterations`.
    /// 1: the drivetrain's row law is the implicit step over the whole `dt_s` (more substeps reuse
    /// it). Range 1–1000.
    pub solver_iterations: usize,
    /// Projected Gauss–Seidel sweeps inside each solver iteration, to start with. 100: the 4.5 g
    /// sheet between the 0.3 kg robot and the desk converges slowly; at 50 nearly every step of the
    /// hexagon needed a second solve at 200, and the run took twice as long. Range 1–1000.
    pub pgs_iterations: usize,
    /// A step whose solve leaves more than `solver_residual_m_s` of slip on a contact row that is
    /// inside its friction limit is solved again with four times the sweeps, up to this many. Range
    /// `pgs_iterations`–100 000.
    pub max_pgs_iterations: usize,
    /// Slip (m/s) a converged solve may leave on a row inside its friction limit. Below the stick
    /// speed. 5e-5: a rigid row gives way by force/(mass·rigidity), ≈3e-5 m/s on a realistic robot's
    /// hands, which more sweeps do not remove (`friction::solve_step` stops adding sweeps that do not
    /// pay). Range 1e-12–0.01 m/s.
    pub solver_residual_m_s: f64,
    /// How many times a step may be solved again: to keep friction forces in their circles and
    /// against their slip, to settle the drivetrain modes, and to converge (see `friction`). 0
    /// disables it. Range 0–100.
    pub resolve_passes: usize,
    /// Rigidity of the friction constraints (1/s), rapier's velocity-motor damping factor. The motor
    /// softens by 1/(rigidity·substep) of the slip, so it must be ≫ solver_iterations/dt_s for the
    /// Coulomb limit, not a viscous law, to set the force. 1e7. Range 100–1e12.
    pub rigidity_per_s: f64,
    /// A sliding contact whose slip turned by more than 1 mrad is re-solved only if that misdirects
    /// more force than this (N); 0 re-solves every such turn (see `friction`). Range 0–10 N.
    pub slip_force_tolerance_n: f64,
    /// A sliding contact whose slip reversed within a solve sticks and the step is re-solved (true),
    /// or is re-aimed against the reversed slip (false; it can keep a contact flipping and sliding
    /// at ≈1 mm/s for ever).
    pub restick_on_reversal: bool,
}

impl Default for JointParams {
    fn default() -> Self {
        Self {
            solver_iterations: 1,
            pgs_iterations: 100,
            max_pgs_iterations: 3200,
            solver_residual_m_s: 5.0e-5,
            resolve_passes: 6,
            rigidity_per_s: 1.0e7,
            slip_force_tolerance_n: super::friction::SLIP_FORCE_TOLERANCE_N,
            restick_on_reversal: true,
        }
    }
}

impl JointParams {
    /// Each field within the range of its doc line.
    pub fn validate(&self) -> Result<(), ParamError> {
        bounds::count("solver_iterations", self.solver_iterations as u64, 1, 1000)?;
        bounds::count("pgs_iterations", self.pgs_iterations as u64, 1, 1000)?;
        bounds::count(
            "max_pgs_iterations",
            self.max_pgs_iterations as u64,
            self.pgs_iterations as u64,
            100_000,
        )?;
        bounds::range(
            "solver_residual_m_s",
            self.solver_residual_m_s,
            1e-12,
            1e-2,
            "m/s",
        )?;
        bounds::count("resolve_passes", self.resolve_passes as u64, 0, 100)?;
        bounds::range("rigidity_per_s", self.rigidity_per_s, 1e2, 1e12, "1/s")?;
        bounds::range(
            "slip_force_tolerance_n",
            self.slip_force_tolerance_n,
            0.0,
            10.0,
            "N",
        )
    }
}

/// Everything the physics plant needs beyond the nominal geometry and the sheet.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsParams {
    /// Fixed physics time step (s). 1 ms: a 10 s push-and-turn ends 1.7e-6 m from the 0.5 ms run
    /// (2 ms: 5.1e-6 m; `tests/physics_plant.rs`), and the 3-minute hexagon 0.04 mm / 0.05 mrad from it
    /// (`tests/loop_physics.rs`), far inside the 1 mm tracking requirement; a millisecond still
    /// resolves the slip of a wheel reversal, which lasts a few steps. Range 1e-5–1e-2 s
    /// (`DT_MIN_S`–`DT_MAX_S`).
    pub dt_s: f64,
    /// Which solver computes the contact forces (`implicit`, the default, or `joints`).
    pub solver: SolverKind,
    /// The implicit solver's own parameters (`[physics.implicit]`).
    pub implicit: ImplicitParams,
    /// The joint solver's own parameters (`[physics.joints]`).
    pub joints: JointParams,
    /// Mass of the sheet (kg); ≈4.5 g for a letter sheet (MODEL.md §5). Its yaw inertia follows from the
    /// sheet's size, as for a uniform rectangle. Range 0.1 g–1 kg (a 1 kg "sheet" is a board).
    pub paper_mass_kg: f64,
    /// Mass of the whole robot, wheels included (kg). Range 10 g–100 kg.
    pub robot_mass_kg: f64,
    /// Yaw inertia of the whole robot about its centre (kg·m²). Default: 0.3 kg spread over an
    /// 8 × 8 cm square, m(w² + h²)/12. Range 1e-8–10 kg·m².
    pub robot_inertia_kg_m2: f64,
    /// Gravity (m/s²). It only sets normal loads: the scene is top-down, with no in-plane gravity.
    /// Range 0–100 m/s² (0: no normal load, no friction; 100 is ten Earths).
    pub gravity_m_s2: f64,
    /// Share of the robot's weight on each wheel (dimensionless, wheels 1..4, summing to 1), used with
    /// `loads.model = "fixed_shares"` only.
    #[serde(deserialize_with = "crate::bounds::exact")]
    pub weight_share: [f64; 4],
    /// Sheet weight is pressed onto the desk at `n × n` points, one at the centre of each cell of an
    /// n × n grid over the sheet (dimensionless count, 1–16).
    pub paper_weight_grid: usize,
    /// Rubber O-ring on paper (any wheel standing on the sheet; normally the hands).
    pub ring_on_paper: FrictionPair,
    /// Rubber O-ring on the desk (any wheel on the desk; normally the feet).
    pub ring_on_desk: FrictionPair,
    /// Paper on the desk (under loaded wheels and under the sheet's own weight).
    pub paper_on_desk: FrictionPair,
    /// Relative speed (m/s) below which a contact counts as sticking (static coefficient applies) and
    /// above which it slides (kinetic coefficient). Must exceed the solver's creep. Range 1e-9–0.1 m/s.
    pub stick_speed_m_s: f64,
    /// Drivetrain of each wheel (wheels 1..4): exactly four.
    #[serde(deserialize_with = "crate::bounds::exact")]
    pub drivetrain: [DrivetrainParams; 4],
    /// The O-ring contact patches.
    pub oring: ORingParams,
    /// How the normal loads are found.
    pub loads: LoadParams,
    /// How each physical wheel differs from the nominal geometry (wheels 1..4): exactly four.
    #[serde(deserialize_with = "crate::bounds::exact")]
    pub wheels: [WheelTolerance; 4],
    /// Hand slip speed (m/s) beyond which dual-differential drive counts as lost, once it has lasted
    /// `hand_slip_duration_s`. Only a hand whose patch slides (on its limit surface) counts: the
    /// creep of a compliant O-ring below its limit is the rubber shearing under traction, with the
    /// patch still holding the sheet. Range 1e-6–1 m/s.
    pub hand_slip_threshold_m_s: f64,
    /// How long (s) a hand must slip faster than `hand_slip_threshold_m_s` without a break before
    /// dual-differential drive counts as lost; 0 counts a single step. Default 0.1 s, two camera frames:
    /// a wheel that starts or reverses slips for a few milliseconds while its servo catches up (3 mm/s
    /// for ≈2 ms at the hexagon's first corner), which moves the sheet by microns and is not a hand
    /// that has stopped carrying the sheet. Range 0–100 s.
    pub hand_slip_duration_s: f64,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        Self {
            dt_s: 1.0e-3,
            solver: SolverKind::Implicit,
            implicit: ImplicitParams::default(),
            joints: JointParams::default(),
            paper_mass_kg: 4.5e-3,
            robot_mass_kg: 0.3,
            robot_inertia_kg_m2: 0.3 * (0.08 * 0.08 + 0.08 * 0.08) / 12.0,
            gravity_m_s2: 9.81,
            weight_share: [0.25; 4],
            paper_weight_grid: 2,
            // Rubber on paper grips well; rubber on a laminate desk a little less; paper slides on a desk.
            ring_on_paper: FrictionPair::new(1.0, 0.8),
            ring_on_desk: FrictionPair::new(0.9, 0.7),
            paper_on_desk: FrictionPair::new(0.35, 0.3),
            stick_speed_m_s: 1.0e-4,
            drivetrain: [DrivetrainParams::default(); 4],
            oring: ORingParams::default(),
            loads: LoadParams::default(),
            wheels: [WheelTolerance::default(); 4],
            hand_slip_threshold_m_s: 1.0e-3,
            hand_slip_duration_s: 0.1,
        }
    }
}

fn bad(field: impl Into<String>, value: impl std::fmt::Debug, reason: &str) -> PhysicsError {
    ParamError::new(field, value, reason).into()
}

impl From<ParamError> for PhysicsError {
    fn from(e: ParamError) -> Self {
        PhysicsError::Param {
            field: e.field,
            value: e.value,
            reason: e.reason,
        }
    }
}

impl FrictionPair {
    /// μ_s and μ_k in 0–5 (rubber on paper is ≈1; nothing in this scene grips five times its load),
    /// μ_k ≤ μ_s.
    pub fn validate(&self) -> Result<(), ParamError> {
        bounds::range("mu_static", self.mu_static, 0.0, 5.0, "")?;
        bounds::range("mu_kinetic", self.mu_kinetic, 0.0, 5.0, "")?;
        if self.mu_kinetic > self.mu_static {
            return Err(ParamError::new(
                "mu_kinetic",
                self.mu_kinetic,
                "must not exceed mu_static",
            ));
        }
        Ok(())
    }
}

impl DrivetrainParams {
    /// Each field within the range of a small geared motor (see the fields' doc lines).
    pub fn validate(&self) -> Result<(), ParamError> {
        bounds::range(
            "spin_inertia_kg_m2",
            self.spin_inertia_kg_m2,
            1e-10,
            1e-2,
            "kg·m²",
        )?;
        bounds::range(
            "rotor_inertia_kg_m2",
            self.rotor_inertia_kg_m2,
            0.0,
            1e-4,
            "kg·m²",
        )?;
        bounds::range("gear_ratio", self.gear_ratio, 1.0, 1e4, "")?;
        bounds::range("stall_torque_nm", self.stall_torque_nm, 1e-4, 10.0, "N·m")?;
        bounds::range(
            "no_load_speed_rad_s",
            self.no_load_speed_rad_s,
            0.1,
            1e4,
            "rad/s",
        )?;
        bounds::range("supply_voltage_v", self.supply_voltage_v, 0.1, 100.0, "V")?;
        bounds::range(
            "electrical_time_constant_s",
            self.electrical_time_constant_s,
            0.0,
            1.0,
            "s",
        )?;
        bounds::range(
            "servo_gain_v_s_per_rad",
            self.servo_gain_v_s_per_rad,
            1e-6,
            1e3,
            "V·s/rad",
        )?;
        bounds::range(
            "servo_integral_gain_v_per_rad",
            self.servo_integral_gain_v_per_rad,
            0.0,
            1e5,
            "V/rad",
        )?;
        bounds::range(
            "threshold_torque_nm",
            self.threshold_torque_nm,
            0.0,
            10.0,
            "N·m",
        )
    }
}

impl ORingParams {
    /// Hardness where Gent's relation holds, a cross-section of an O-ring that fits a small wheel.
    pub fn validate(&self) -> Result<(), ParamError> {
        bounds::range("shore_a_hardness", self.shore_a_hardness, 30.0, 90.0, "")?;
        bounds::range("cross_section_m", self.cross_section_m, 1e-4, 0.02, "m")?;
        bounds::range("loss_factor", self.loss_factor, 0.0, 1.0, "")?;
        bounds::range(
            "loss_factor_frequency_hz",
            self.loss_factor_frequency_hz,
            1.0,
            1000.0,
            "Hz",
        )
    }
}

impl LoadParams {
    /// A sheet up to card stock, a centre of mass within 10 cm of the robot's centre, a chassis from
    /// foam board to rigid.
    pub fn validate(&self) -> Result<(), ParamError> {
        bounds::range("sheet_thickness_m", self.sheet_thickness_m, 0.0, 5e-3, "m")?;
        for (k, o) in self.centre_of_mass_offset_m.iter().enumerate() {
            bounds::range(&format!("centre_of_mass_offset_m[{k}]"), *o, -0.1, 0.1, "m")?;
        }
        bounds::range(
            "chassis_twist_stiffness_n_per_m",
            self.chassis_twist_stiffness_n_per_m,
            10.0,
            1e12,
            "N/m",
        )
    }
}

impl WheelTolerance {
    /// Offsets within 1 cm and the axle within ±π/4 (the ranges of the fields' doc lines).
    pub fn validate(&self) -> Result<(), ParamError> {
        bounds::range("radius_offset_m", self.radius_offset_m, -0.01, 0.01, "m")?;
        let yaw = std::f64::consts::FRAC_PI_4;
        if !(self.axle_yaw_rad.is_finite() && self.axle_yaw_rad.abs() < yaw) {
            return Err(ParamError::new(
                "axle_yaw_rad",
                self.axle_yaw_rad,
                "must be within ±π/4",
            ));
        }
        for (k, o) in self.position_offset_m.iter().enumerate() {
            bounds::range(&format!("position_offset_m[{k}]"), *o, -0.01, 0.01, "m")?;
        }
        Ok(())
    }
}

impl PhysicsParams {
    /// Checks every field on its own (ranges that do not depend on the robot's geometry); each
    /// field's doc line gives its range and the reason.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        bounds::range("dt_s", self.dt_s, DT_MIN_S, DT_MAX_S, "s")?;
        self.implicit.validate().map_err(|e| e.within("implicit"))?;
        self.joints.validate().map_err(|e| e.within("joints"))?;
        bounds::range("paper_mass_kg", self.paper_mass_kg, 1e-4, 1.0, "kg")?;
        bounds::range("robot_mass_kg", self.robot_mass_kg, 1e-2, 100.0, "kg")?;
        bounds::range(
            "robot_inertia_kg_m2",
            self.robot_inertia_kg_m2,
            1e-8,
            10.0,
            "kg·m²",
        )?;
        bounds::range("gravity_m_s2", self.gravity_m_s2, 0.0, 100.0, "m/s²")?;
        for (i, s) in self.weight_share.iter().enumerate() {
            bounds::range(&format!("weight_share[{i}]"), *s, 0.0, 1.0, "")?;
        }
        let total: f64 = self.weight_share.iter().sum();
        if (total - 1.0).abs() > 1e-9 {
            return Err(bad("weight_share", self.weight_share, "must sum to 1"));
        }
        bounds::count("paper_weight_grid", self.paper_weight_grid as u64, 1, 16)?;
        for (name, pair) in [
            ("ring_on_paper", self.ring_on_paper),
            ("ring_on_desk", self.ring_on_desk),
            ("paper_on_desk", self.paper_on_desk),
        ] {
            pair.validate().map_err(|e| e.within(name))?;
        }
        bounds::range("stick_speed_m_s", self.stick_speed_m_s, 1e-9, 0.1, "m/s")?;
        for (i, d) in self.drivetrain.iter().enumerate() {
            d.validate()
                .map_err(|e| e.within(&format!("drivetrain[{i}]")))?;
        }
        self.oring.validate().map_err(|e| e.within("oring"))?;
        if self.solver == SolverKind::Joints {
            // The joint solver has rigid point contacts: a damper on a compliance it does not
            // have would be ignored without a word. (`tangential` and `spin_friction` are ignored
            // by it too; their defaults cannot be told from a value set on purpose.)
            let d = ORingParams::default();
            for (key, value, default) in [
                ("loss_factor", self.oring.loss_factor, d.loss_factor),
                (
                    "loss_factor_frequency_hz",
                    self.oring.loss_factor_frequency_hz,
                    d.loss_factor_frequency_hz,
                ),
            ] {
                if value != default {
                    return Err(bad(
                        format!("oring.{key}"),
                        value,
                        "the joint solver (solver = \"joints\") has rigid point contacts without the \
                         brush compliance this damps; leave it at its default or use the implicit solver",
                    ));
                }
            }
            if self.oring.damper != d.damper {
                return Err(bad(
                    "oring.damper",
                    "shear_rate",
                    "the joint solver (solver = \"joints\") has rigid point contacts without the \
                     brush compliance this damps; leave it at its default or use the implicit solver",
                ));
            }
        }
        self.loads.validate().map_err(|e| e.within("loads"))?;
        self.refuse_unread()?;
        for (i, w) in self.wheels.iter().enumerate() {
            w.validate()
                .map_err(|e| e.within(&format!("wheels[{i}]")))?;
        }
        bounds::range(
            "hand_slip_threshold_m_s",
            self.hand_slip_threshold_m_s,
            1e-6,
            1.0,
            "m/s",
        )?;
        bounds::range(
            "hand_slip_duration_s",
            self.hand_slip_duration_s,
            0.0,
            100.0,
            "s",
        )?;
        Ok(())
    }

    /// Refuses a setting the chosen solver or load model never reads (a value other than its
    /// default), naming it: set on purpose, it would be ignored without a word. A default value
    /// cannot be told from an unset one and passes.
    fn refuse_unread(&self) -> Result<(), PhysicsError> {
        // The first field of `$a` that differs from `$d`, refused as `$table.field`.
        macro_rules! refuse_set {
            ($a:expr, $d:expr, $table:literal, $why:expr; $($f:ident),+) => {
                $(
                    if $a.$f != $d.$f {
                        return Err(bad(concat!($table, ".", stringify!($f)), $a.$f, $why));
                    }
                )+
            };
        }
        match self.solver {
            SolverKind::Implicit => {
                let (j, d) = (&self.joints, JointParams::default());
                refuse_set!(j, d, "joints",
                    "is read only by the joint solver (solver = \"joints\"); this scenario runs the \
                     implicit solver (the default), whose keys are in [physics.implicit]";
                    solver_iterations, pgs_iterations, max_pgs_iterations, solver_residual_m_s,
                    resolve_passes, rigidity_per_s, slip_force_tolerance_n, restick_on_reversal);
            }
            SolverKind::Joints => {
                let (i, d) = (&self.implicit, ImplicitParams::default());
                let why =
                    "is read only by the implicit solver (the default); this scenario runs the \
                           joint solver (solver = \"joints\"), whose keys are in [physics.joints]";
                if i.step != d.step {
                    return Err(bad("implicit.step", "fixed", why));
                }
                refuse_set!(i, d, "implicit", why;
                    min_dt_s, max_dt_s, step_error_m, escape_step_error_m, closed_loop_step_error_m,
                    near_slip_step_error_m, near_slip_utilisation, reject_event_steps,
                    newton_tolerance_m_s, rigidity_per_s, newton_max_iterations);
            }
        }
        match self.loads.model {
            LoadModel::Chassis => {
                if self.weight_share != Self::default().weight_share {
                    return Err(bad(
                        "weight_share",
                        self.weight_share,
                        "is read only with loads.model = \"fixed_shares\"; the default load model \
                         (chassis) finds each wheel's load from the chassis on its O-rings",
                    ));
                }
            }
            LoadModel::FixedShares => {
                let (l, d) = (&self.loads, LoadParams::default());
                refuse_set!(l, d, "loads",
                    "is read only by the chassis load model (the default); with loads.model = \
                     \"fixed_shares\" each wheel carries its weight_share";
                    sheet_thickness_m, centre_of_mass_offset_m, chassis_twist_stiffness_n_per_m);
            }
        }
        Ok(())
    }

    /// Actual radius of wheel `i` (m).
    pub fn wheel_radius(&self, nominal: &RobotGeometry, i: usize) -> f64 {
        nominal.c + self.wheels[i].radius_offset_m
    }

    /// Whether the steps adapt: the implicit solver with `step = "adaptive"` and the O-ring's brush
    /// law. The joint solver's motors are tuned to its step (its rigidity against
    /// iterations/`dt_s`), and the rigid tangential law's stick stiffness goes as 1/h, under which
    /// Newton's method leaves some long steps unconverged (11 of 1239 in the perfect point-contact
    /// robot of `tests/physics_plant.rs`): both step at `dt_s`.
    pub fn adaptive_steps(&self) -> bool {
        self.solver == SolverKind::Implicit
            && self.implicit.step == StepKind::Adaptive
            && self.oring.tangential == TangentialLaw::Brush
    }

    /// How this plant steps, in words: `adaptive 0.250 ms–20.000 ms, local error bound 1.0e-7 m` (in
    /// closed loop, `closed_loop`: the switching-point motions' bound and the bound while it
    /// tracks; then the near-slip bound where it is tighter than one of them), or `fixed 1.000
    /// ms`.
    pub fn step_mode(&self, closed_loop: bool) -> String {
        let ms = |t: f64| format!("{:.3} ms", 1e3 * t);
        if !self.adaptive_steps() {
            return format!("fixed {}", ms(self.dt_s));
        }
        let i = &self.implicit;
        let (mut bounds, loosest) = if closed_loop {
            (
                format!(
                    "{:.1e} m, {:.1e} m while tracking",
                    i.escape_step_error_m, i.closed_loop_step_error_m
                ),
                i.escape_step_error_m.max(i.closed_loop_step_error_m),
            )
        } else {
            (format!("{:.1e} m", i.step_error_m), i.step_error_m)
        };
        if let Some(b) = i.near_slip_step_error_m.filter(|b| *b < loosest) {
            bounds += &format!(
                ", at most {b:.1e} m near slip (utilisation ≥ {:.2})",
                i.near_slip_utilisation
            );
        }
        format!(
            "adaptive {}–{}, local error bound {bounds}",
            ms(self.implicit.min_dt_s),
            ms(self.implicit.max_dt_s),
        )
    }

    /// Checks [`Self::validate`] and the fields that depend on the nominal geometry (actual radii).
    pub fn validate_for(&self, nominal: &RobotGeometry) -> Result<(), PhysicsError> {
        self.validate()?;
        for i in 0..4 {
            let r = self.wheel_radius(nominal, i);
            if !(r.is_finite() && (0.5 * nominal.c..=1.5 * nominal.c).contains(&r)) {
                return Err(bad(
                    format!("wheels[{i}].radius_offset_m"),
                    self.wheels[i].radius_offset_m,
                    &format!(
                        "leaves a radius of {r} m, outside 0.5–1.5 × c = {} m",
                        nominal.c
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_step_mode_names_the_bounds_that_apply() {
        let mut p = PhysicsParams::default();
        // No near-slip bound (the default): none named.
        assert_eq!(p.implicit.near_slip_step_error_m, None);
        assert!(p.adaptive_steps());
        let open = p.step_mode(false);
        let closed = p.step_mode(true);
        let bound = format!("local error bound {:.1e} m", p.implicit.step_error_m);
        assert!(
            open.starts_with("adaptive ") && open.ends_with(&bound),
            "{open}"
        );
        assert!(!open.contains("while tracking"), "{open}");
        let bounds = format!(
            "local error bound {:.1e} m, {:.1e} m while tracking",
            p.implicit.escape_step_error_m, p.implicit.closed_loop_step_error_m
        );
        assert_ne!(p.implicit.step_error_m, p.implicit.escape_step_error_m);
        assert!(closed.ends_with(&bounds), "{closed}");
        // One tighter than the closed loop's but not the open loop's: named in closed loop only.
        p.implicit.step_error_m = 1e-7;
        p.implicit.escape_step_error_m = 3e-7;
        p.implicit.near_slip_step_error_m = Some(1e-7);
        p.implicit.near_slip_utilisation = 0.9;
        assert!(
            p.step_mode(true)
                .ends_with("while tracking, at most 1.0e-7 m near slip (utilisation ≥ 0.90)"),
            "{}",
            p.step_mode(true)
        );
        assert!(p.step_mode(false).ends_with("bound 1.0e-7 m"));
        p.implicit.step = StepKind::Fixed;
        assert_eq!(p.step_mode(true), format!("fixed {:.3} ms", 1e3 * p.dt_s));
    }

    #[test]
    fn the_joint_solver_refuses_a_damper_it_does_not_have() {
        let mut p = PhysicsParams {
            solver: SolverKind::Joints,
            ..PhysicsParams::default()
        };
        p.validate().unwrap();
        p.oring.loss_factor = 0.1;
        match p.validate() {
            Err(PhysicsError::Param { field, value, .. }) => {
                assert_eq!(
                    (field.as_str(), value.as_str()),
                    ("oring.loss_factor", "0.1")
                );
            }
            other => panic!("{other:?}"),
        }
        p.solver = SolverKind::Implicit;
        p.validate().unwrap();
        p.oring.loss_factor = ORingParams::default().loss_factor;
        p.oring.damper = DamperForm::ShearRate;
        p.validate().unwrap();
        p.solver = SolverKind::Joints;
        match p.validate() {
            Err(PhysicsError::Param { field, value, .. }) => {
                assert_eq!(
                    (field.as_str(), value.as_str()),
                    ("oring.damper", "\"shear_rate\"")
                );
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn defaults_are_valid() {
        PhysicsParams::default()
            .validate_for(&RobotGeometry::default())
            .unwrap();
    }

    #[test]
    fn errors_name_the_field_and_value() {
        let mut p = PhysicsParams::default();
        p.ring_on_paper.mu_kinetic = 1.5;
        let e = p.validate().unwrap_err().to_string();
        assert!(
            e.contains("ring_on_paper.mu_kinetic") && e.contains("1.5"),
            "{e}"
        );

        let mut p = PhysicsParams::default();
        p.drivetrain[2].spin_inertia_kg_m2 = f64::NAN;
        let e = p.validate().unwrap_err().to_string();
        assert!(
            e.contains("drivetrain[2].spin_inertia_kg_m2") && e.contains("NaN"),
            "{e}"
        );

        let p = PhysicsParams {
            weight_share: [0.3, 0.3, 0.3, 0.3],
            ..PhysicsParams::default()
        };
        assert!(p
            .validate()
            .unwrap_err()
            .to_string()
            .contains("weight_share"));

        let mut p = PhysicsParams::default();
        p.wheels[1].radius_offset_m = -0.02;
        let e = p
            .validate_for(&RobotGeometry::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("wheels[1].radius_offset_m"), "{e}");
    }

    #[test]
    fn deserialize_rejects_unknown_fields_and_fills_defaults() {
        let p: PhysicsParams =
            toml::from_str("dt_s = 0.0005\n[ring_on_paper]\nmu_static = 0.5\nmu_kinetic = 0.4\n")
                .unwrap();
        assert_eq!(p.dt_s, 0.0005);
        assert_eq!(p.ring_on_paper, FrictionPair::new(0.5, 0.4));
        assert_eq!(p.ring_on_desk, PhysicsParams::default().ring_on_desk);
        assert!(toml::from_str::<PhysicsParams>("dt = 0.001").is_err());
    }
}
