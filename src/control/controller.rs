//! The controller's state machine: tracking with β = +1, switching-point detection by look-ahead on
//! the ideal model, and the bracket motion of §5.3.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::predict::{Predictor, ShapePolicy};
use super::AlphaPolicy;
use crate::model::{wrap_angle, Kinematics, Path, Pose2, Region, SwitchKind};

/// Tunable parameters of the controller (§5, §6.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// Where α servos while tracking (eq. 15 uses `mid`).
    pub alpha_policy: AlphaPolicy,
    /// k_p of eq. (15): α per metre of distance to the target on LL' (rad/s per m). Range 0.01–1e5:
    /// (c/4)·k_p is the servo's rate, 1e-4 /s at the bottom (no servo within any path) and 300 /s at the
    /// top for c = 12 mm, beyond what a held command of a few milliseconds keeps stable.
    pub alpha_gain: f64,
    /// Control period: how long each command is held (s). Range 1 ms–10 s: every step runs the
    /// look-ahead, so a shorter period only multiplies the work; a longer one is not feedback.
    pub control_period_s: f64,
    /// How far ahead the ideal model is run to see switching points coming (s). Range
    /// `lookahead_step_s`–600 s and at most 10 000 steps of `lookahead_step_s` (each control step runs it).
    pub lookahead_s: f64,
    /// Integration step of the look-ahead (s). Range 0.1 ms–1 s: the shape servo's 1 s time constant is
    /// resolved by far at the bottom, not at all beyond the top.
    pub lookahead_step_s: f64,
    /// A switching point is declared when LL' would become shorter than this within the look-ahead (m).
    /// Range 0–1 m (no region H is longer).
    pub switch_length_m: f64,
    /// Threshold w of §5.3: the bracket motion continues until the look-ahead keeps at least w of
    /// clearance along LL' at both ends, i.e. a segment of at least 2w (m). Range 1 µm–1 m.
    pub escape_clearance_m: f64,
    /// δt of §5.3: duration of each half of a bracket repetition (s). Range 1 ms–600 s and at most
    /// 10 000 look-ahead steps (each repetition is simulated on the model first).
    pub bracket_dt_s: f64,
    /// Distance kept from L_max or L_min when servoing to it (m). Range 0–1 m.
    pub end_margin_m: f64,
    /// The same as a fraction of LL'; the larger of the two is kept. Range 0–0.5 (0.5 is L_mid).
    pub end_margin_fraction: f64,
    /// Repetitions of the bracket motion before the controller gives up on a switching point.
    /// Range 1–10 000 (the paper needed 18); each adds 2·`bracket_dt_s` to the run's time budget.
    pub max_repetitions: u32,
    /// Repetitions simulated on the model with each pattern when choosing where α servos. Range
    /// 0–100; 0 counts as 1.
    pub probe_repetitions: u32,
    /// Camera feedback gain K of §6.2 on (x_P, y_P, θ_P) (1/s); zero is open loop. Range 0–100 /s
    /// each: with the 0.1 s frame period a delayed proportional loop is unstable long before 100 /s.
    #[serde(deserialize_with = "crate::bounds::exact")]
    pub feedback_gain: [f64; 3],
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            alpha_policy: AlphaPolicy::Mid,
            // (c/4)·k_p is the servo's rate: 0.003 m · 300 /m ≈ 1 /s, a one-second time constant.
            alpha_gain: 300.0,
            control_period_s: 0.05,
            lookahead_s: 3.0,
            lookahead_step_s: 0.05,
            switch_length_m: 0.002,
            escape_clearance_m: 0.003,
            bracket_dt_s: 3.0,
            end_margin_m: 0.0005,
            end_margin_fraction: 0.2,
            max_repetitions: 50,
            probe_repetitions: 2,
            feedback_gain: [0.0; 3],
        }
    }
}

impl ControllerParams {
    /// The shape policy that servos α to `target` with these gains and margins.
    pub fn shape_policy(&self, target: AlphaPolicy) -> ShapePolicy {
        ShapePolicy {
            target,
            gain: self.alpha_gain,
            end_margin: self.end_margin_m,
            end_margin_fraction: self.end_margin_fraction,
        }
    }

    /// The tracking policy (`alpha_policy`).
    pub fn tracking_policy(&self) -> ShapePolicy {
        self.shape_policy(self.alpha_policy)
    }
}

/// What the controller is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// β = +1 with the tracking α policy.
    Tracking,
    /// β = −1, first half of a bracket repetition.
    BracketBack,
    /// β = +1, second half of a bracket repetition.
    BracketForward,
    /// The path is complete: the wheels stop.
    Done,
    /// The bracket motion did not clear a switching point within `max_repetitions`.
    Stuck,
}

impl Phase {
    pub fn label(&self) -> &'static str {
        match self {
            Phase::Tracking => "tracking",
            Phase::BracketBack => "bracket_back",
            Phase::BracketForward => "bracket_forward",
            Phase::Done => "done",
            Phase::Stuck => "stuck",
        }
    }
}

/// Things worth a line in the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Event {
    /// A switching point was seen ahead at path parameter `s`; the first repetition servos as `pattern`.
    SwitchingPoint {
        kind: SwitchKind,
        s: f64,
        pattern: Pattern,
    },
    /// A bracket repetition starts, servoing α as `pattern` says (`count` from 1).
    Repetition { count: u32, pattern: Pattern },
    /// The look-ahead is clear again after `repetitions` repetitions.
    Escaped { kind: SwitchKind, repetitions: u32 },
    /// `max_repetitions` were spent without clearing the switching point.
    EscapeFailed { kind: SwitchKind, repetitions: u32 },
    /// The measured shape is outside H.
    LeftRegion,
    /// s reached 1.
    Completed,
}

impl Event {
    pub fn label(&self) -> String {
        match self {
            Event::SwitchingPoint { kind, pattern, .. } => {
                format!("switch_{}_{}", kind.label(), pattern.label())
            }
            Event::Repetition { count, pattern } => {
                format!("repetition_{count}_{}", pattern.label())
            }
            Event::Escaped { kind, repetitions } => {
                format!("escaped_{}_after_{repetitions}", kind.label())
            }
            Event::EscapeFailed { kind, repetitions } => {
                format!("stuck_{}_after_{repetitions}", kind.label())
            }
            Event::LeftRegion => "left_region".into(),
            Event::Completed => "completed".into(),
        }
    }
}

fn target_label(p: AlphaPolicy) -> &'static str {
    match p {
        AlphaPolicy::Mid => "lmid",
        AlphaPolicy::Max => "lmax",
        AlphaPolicy::Min => "lmin",
    }
}

/// What the controller measured: the sheet's pose (world) and the robot's pose relative to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    pub paper: Pose2,
    pub shape: Pose2,
}

/// One control step's output, held for `control_period_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Path parameter at the start of the step.
    pub s: f64,
    /// β = ṡ·T (dimensionless; +1 is the nominal rate).
    pub beta: f64,
    /// α = Σω (rad/s).
    pub alpha: f64,
    /// Wheel speeds ω (rad/s), eq. (6), at the start of the step.
    pub omega: [f64; 4],
    /// Where α servos during this step.
    pub target: AlphaPolicy,
    /// How long the command is held (s): the control period, or less so that s lands exactly on the
    /// next corner of the path (x'_P jumps there).
    pub duration: f64,
    /// The path segment this step runs on.
    pub segment: usize,
    pub phase: Phase,
    pub event: Option<Event>,
}

impl Command {
    fn stopped(s: f64, phase: Phase, event: Option<Event>) -> Self {
        Self {
            s,
            beta: 0.0,
            alpha: 0.0,
            omega: [0.0; 4],
            target: AlphaPolicy::Mid,
            duration: 0.0,
            segment: 0,
            phase,
            event,
        }
    }
}

/// Where α servos in each half of a bracket repetition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Pattern {
    pub back: AlphaPolicy,
    pub forward: AlphaPolicy,
}

impl Pattern {
    /// The four ways of servoing to L_max or L_min in each half. The same end in both halves is the
    /// paper's eq. (16)–(18) (net motion along g); opposite ends enclose area in (position along g, s)
    /// and turn θ_R through the bracket [f_β, f_α].
    pub const ALL: [Pattern; 4] = [
        Pattern {
            back: AlphaPolicy::Max,
            forward: AlphaPolicy::Max,
        },
        Pattern {
            back: AlphaPolicy::Min,
            forward: AlphaPolicy::Min,
        },
        Pattern {
            back: AlphaPolicy::Max,
            forward: AlphaPolicy::Min,
        },
        Pattern {
            back: AlphaPolicy::Min,
            forward: AlphaPolicy::Max,
        },
    ];

    pub fn label(&self) -> String {
        format!("{}_{}", target_label(self.back), target_label(self.forward))
    }
}

#[derive(Debug, Clone, Copy)]
struct Bracket {
    kind: SwitchKind,
    pattern: Pattern,
    repetitions: u32,
    phase_left: f64,
    /// s where the current repetition started: the forward half returns the paper exactly there, so
    /// each repetition's net motion of the paper is zero (eq. 18) even when the back half was cut short
    /// at s = 0.
    s_start: f64,
}

/// The controller of §5 and §6.2.
pub struct Controller {
    kinematics: Kinematics,
    region: Region,
    path: Path,
    params: ControllerParams,
    s: f64,
    phase: Phase,
    bracket: Option<Bracket>,
    outside: bool,
}

impl Controller {
    pub fn new(
        kinematics: Kinematics,
        region: Region,
        path: Path,
        params: ControllerParams,
    ) -> Self {
        Self {
            kinematics,
            region,
            path,
            params,
            s: 0.0,
            phase: Phase::Tracking,
            bracket: None,
            outside: false,
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    pub fn s(&self) -> f64 {
        self.s
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    fn predictor(&self) -> Predictor<'_> {
        Predictor {
            kinematics: &self.kinematics,
            region: &self.region,
            path: &self.path,
        }
    }

    fn policy(&self, target: AlphaPolicy) -> ShapePolicy {
        self.params.shape_policy(target)
    }

    /// Runs one bracket repetition on the model from (shape, s): `(shape, s, stayed in H)`.
    fn model_repetition(&self, shape: Pose2, s: f64, pattern: Pattern) -> (Pose2, f64, bool) {
        let p = self.predictor();
        let (dt, h) = (self.params.bracket_dt_s, self.params.lookahead_step_s);
        let back = p.rollout(shape, s, -1.0, &self.policy(pattern.back), dt, h);
        if !back.stayed_in_h {
            return (back.end_shape, back.end_s, false);
        }
        // Forward until the paper is back where it started (the back half may have been cut at s = 0).
        let forward_time = (s - back.end_s) * self.path.duration();
        if forward_time <= 0.0 {
            return (back.end_shape, back.end_s, true);
        }
        let fwd = p.rollout(
            back.end_shape,
            back.end_s,
            1.0,
            &self.policy(pattern.forward),
            forward_time,
            h,
        );
        (fwd.end_shape, fwd.end_s, fwd.stayed_in_h)
    }

    /// The look-ahead with β = +1 under a policy.
    fn lookahead(&self, shape: Pose2, s: f64, target: AlphaPolicy) -> super::Rollout {
        let pol = self.policy(target);
        self.predictor().rollout(
            shape,
            s,
            1.0,
            &pol,
            self.params.lookahead_s,
            self.params.lookahead_step_s,
        )
    }

    /// Whether a look-ahead keeps the clearance w of §5.3 at both ends of LL'.
    fn clear(&self, look: &super::Rollout) -> bool {
        look.stayed_in_h && look.min_length >= 2.0 * self.params.escape_clearance_m
    }

    /// Picks where α servos in the next repetition: the pattern whose repetitions, simulated on the
    /// model, leave the longest LL' in the look-ahead that follows ("choose it so the clearance grows").
    /// Ties go to the paper's own patterns (same end in both halves), listed first.
    fn choose_pattern(&self, shape: Pose2, s: f64) -> Pattern {
        let score = |pattern: Pattern| {
            let (mut x, mut ss) = (shape, s);
            for _ in 0..self.params.probe_repetitions.max(1) {
                let (nx, ns, ok) = self.model_repetition(x, ss, pattern);
                if !ok {
                    return f64::NEG_INFINITY;
                }
                (x, ss) = (nx, ns);
            }
            let look = self.lookahead(x, ss, self.params.alpha_policy);
            if look.stayed_in_h {
                look.min_length
            } else {
                // Left H in the look-ahead: rank by how far along the path it got.
                look.end_s - 1.0
            }
        };
        let mut best = (Pattern::ALL[0], f64::NEG_INFINITY);
        for p in Pattern::ALL {
            let v = score(p);
            if v > best.1 {
                best = (p, v);
            }
        }
        best.0
    }

    /// The commanded paper velocity ẋ_P* = x'_P(s)·β/T + K·(x_P(s) − x̂_P) (world frame).
    fn paper_velocity(
        &self,
        segment: usize,
        s: f64,
        beta: f64,
        measured_paper: &Pose2,
    ) -> Vector3<f64> {
        let (target, tangent) = self.path.paper_pose_and_tangent_on(segment, s);
        let k = self.params.feedback_gain;
        let err = Vector3::new(
            target.x - measured_paper.x,
            target.y - measured_paper.y,
            wrap_angle(target.theta - measured_paper.theta),
        );
        tangent * (beta / self.path.duration())
            + Vector3::new(k[0] * err.x, k[1] * err.y, k[2] * err.z)
    }

    /// One control step from a measurement: the command to hold for `control_period_s`.
    pub fn step(&mut self, m: &Measurement) -> Command {
        let dt = self.params.control_period_s;
        let s_now = self.s;
        let seg = self.region.segment(&m.shape);
        let mut event = None;
        if seg.is_none() && !self.outside {
            event = Some(Event::LeftRegion);
        }
        self.outside = seg.is_none();

        let (beta, target) = match self.phase {
            Phase::Done | Phase::Stuck => {
                return Command::stopped(s_now, self.phase, event);
            }
            Phase::Tracking => {
                if self.s >= 1.0 {
                    self.phase = Phase::Done;
                    return Command::stopped(s_now, self.phase, Some(Event::Completed));
                }
                let policy = self.params.alpha_policy;
                let look = if seg.is_some() {
                    Some(self.lookahead(m.shape, self.s, policy))
                } else {
                    None
                };
                match look {
                    Some(look)
                        if look.min_length < self.params.switch_length_m || !look.stayed_in_h =>
                    {
                        let kind = match look.pinch_state {
                            Some((shape, pinch)) => {
                                self.region
                                    .classify(&shape, &pinch, self.params.escape_clearance_m)
                            }
                            None => seg.map_or(SwitchKind::Q, |p| p.switch_kind()),
                        };
                        let pattern = self.choose_pattern(m.shape, self.s);
                        event = Some(Event::SwitchingPoint {
                            kind,
                            s: self.s,
                            pattern,
                        });
                        self.bracket = Some(Bracket {
                            kind,
                            pattern,
                            repetitions: 0,
                            phase_left: self.params.bracket_dt_s,
                            s_start: self.s,
                        });
                        self.phase = Phase::BracketBack;
                        (-1.0, pattern.back)
                    }
                    _ => (1.0, policy),
                }
            }
            Phase::BracketBack | Phase::BracketForward => {
                let b = self
                    .bracket
                    .as_mut()
                    .expect("a bracket phase has its bracket");
                let returned = self.phase == Phase::BracketForward && self.s >= b.s_start - 1e-12;
                if b.phase_left <= 1e-9 || returned {
                    if self.phase == Phase::BracketBack {
                        self.phase = Phase::BracketForward;
                        b.phase_left = self.params.bracket_dt_s;
                    } else {
                        b.repetitions += 1;
                        let (kind, reps) = (b.kind, b.repetitions);
                        // Escaped when the look-ahead under the tracking policy keeps w at both ends.
                        let escaped = seg.is_some()
                            && self.clear(&self.lookahead(
                                m.shape,
                                self.s,
                                self.params.alpha_policy,
                            ));
                        if escaped {
                            event = Some(Event::Escaped {
                                kind,
                                repetitions: reps,
                            });
                            self.phase = Phase::Tracking;
                            self.bracket = None;
                        } else if reps >= self.params.max_repetitions {
                            event = Some(Event::EscapeFailed {
                                kind,
                                repetitions: reps,
                            });
                            self.phase = Phase::Stuck;
                            return Command::stopped(s_now, self.phase, event);
                        } else {
                            let pattern = self.choose_pattern(m.shape, self.s);
                            event = Some(Event::Repetition {
                                count: reps + 1,
                                pattern,
                            });
                            let b = self.bracket.as_mut().expect("still in the bracket");
                            b.pattern = pattern;
                            b.s_start = self.s;
                            self.phase = Phase::BracketBack;
                            b.phase_left = self.params.bracket_dt_s;
                        }
                    }
                }
                match self.phase {
                    Phase::BracketBack => (-1.0, self.bracket.expect("bracket").pattern.back),
                    Phase::BracketForward => (1.0, self.bracket.expect("bracket").pattern.forward),
                    _ => (1.0, self.params.alpha_policy),
                }
            }
        };
        let t_path = self.path.duration();
        let mut s_next = (s_now + beta * dt / t_path).clamp(0.0, 1.0);
        // Stop at a corner of the path rather than step across it.
        // The forward half of a repetition ends where the repetition began.
        if let (Phase::BracketForward, Some(b)) = (self.phase, self.bracket.as_ref()) {
            s_next = s_next.min(b.s_start);
        }
        let corner = if beta > 0.0 {
            self.path
                .s_breaks()
                .iter()
                .copied()
                .find(|&b| b > s_now + 1e-12 && b < s_next)
        } else {
            self.path
                .s_breaks()
                .iter()
                .rev()
                .copied()
                .find(|&b| b < s_now - 1e-12 && b > s_next)
        };
        if let Some(b) = corner {
            s_next = b;
        }
        // At an end of the path s cannot move further: the paper holds still for the step.
        let beta = if s_next == s_now { 0.0 } else { beta };
        let duration = if beta != 0.0 {
            ((s_next - s_now) * t_path / beta).abs()
        } else {
            dt
        };
        let segment = self.path.locate(0.5 * (s_now + s_next)).0;
        let (alpha, omega) = self.law(segment, s_now, beta, target, m);
        self.s = s_next;
        if let Some(b) = self.bracket.as_mut() {
            b.phase_left -= duration;
        }
        Command {
            s: s_now,
            beta,
            alpha,
            omega,
            target,
            duration,
            segment,
            phase: self.phase,
            event,
        }
    }

    /// The control law of one step evaluated at a state: α from the policy (eq. 15), the paper velocity
    /// ẋ_P* (eq. 11, plus §6.2's feedback), and ω from eq. (6).
    fn law(
        &self,
        segment: usize,
        s: f64,
        beta: f64,
        target: AlphaPolicy,
        m: &Measurement,
    ) -> (f64, [f64; 4]) {
        let pol = self.policy(target);
        let alpha = match self.region.segment(&m.shape) {
            Some(sg) => pol.alpha(&sg),
            None => pol.recovery_alpha(&self.region, &m.shape),
        };
        let xdot = self.paper_velocity(segment, s, beta, &m.paper);
        (
            alpha,
            self.kinematics
                .wheel_speeds(m.paper.theta, &m.shape, &xdot, alpha),
        )
    }

    /// The wheel speeds a command asks for `elapsed` seconds into its step, at state `m`: the same law,
    /// with s advanced at the step's rate. An ideal simulator evaluates this continuously; a real robot
    /// holds `cmd.omega` for the whole step.
    pub fn wheel_speeds_during(&self, cmd: &Command, elapsed: f64, m: &Measurement) -> [f64; 4] {
        if matches!(cmd.phase, Phase::Done | Phase::Stuck) {
            return [0.0; 4];
        }
        let s = (cmd.s + cmd.beta * elapsed / self.path.duration()).clamp(0.0, 1.0);
        self.law(cmd.segment, s, cmd.beta, cmd.target, m).1
    }
}
