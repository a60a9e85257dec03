//! Step lengths of the physics plant: fixed, or adaptive between `physics.implicit.min_dt_s` and
//! `max_dt_s` under a local error bound (`step_error_m` in open loop; in closed loop
//! `escape_step_error_m`, or `closed_loop_step_error_m` while it tracks the path), and under
//! `near_slip_step_error_m` where that is tighter while a patch is near its stick/slip boundary
//! (a wheel's utilisation of its limit surface at least `near_slip_utilisation` after a step).
//!
//! The step is backward Euler: velocities at the step's end, positions advanced with them. Against the
//! trapezoidal rule (the mean of the start and end velocities) a step of length h displaces a point of
//! a body by h/2·|Δv| more or less, Δv the change of that point's velocity over the step; that is the
//! step's local error estimate, taken at the worst point of the robot (its wheels' lever), of the
//! sheet (its half-diagonal) and of each wheel's rim (r·Δω). The next step is chosen so that the
//! estimate stays at the bound: h·0.9·√(bound/estimate), at most twice and at least a fifth of the
//! step just taken.
//!
//! Events cut the step short instead of waiting for the estimate:
//! * a command change: the next step is at most √(2·bound/a), a the fastest a rim can change its
//!   speed under the new command (the servo's voltage jump k_p·|Δω_cmd| through the motor's torque
//!   constant, on the spin inertia), the length over which that acceleration makes the bound's
//!   error;
//! * a patch that changed between sticking and sliding, a patch that started or stopped touching
//!   the sheet or the desk (it reaches or leaves the sheet's edge; while it straddles the edge its
//!   share on the sheet changes smoothly, under the error estimate), or the sheet starting or
//!   stopping on the desk: the next step is the shortest, `min_dt_s`, and the length grows again
//!   from there;
//! * a patch straddling the sheet's edge: the next step is at most as long as moves a twentieth of
//!   the wheel's load between the sheet and the desk;
//! * the end of an `advance` (a camera frame, a new command): the step is cut to land on it, without
//!   shortening the steps after it.
//!
//! By default a step is never repeated: the step in which an unforeseen event happens (stick to
//! slip) is taken at the length chosen before it, and the steps after it at `min_dt_s`. With
//! `reject_event_steps`, a step longer than `min_dt_s` in which an event happens (a patch changes
//! between sticking and sliding, reaches or leaves the sheet's edge, the sheet starts or stops on
//! the desk) is rejected: the state goes back to the step's start, the step is taken again at
//! `min_dt_s` and the length grows from there, so every event is crossed by a step of `min_dt_s`,
//! as with fixed steps of `min_dt_s`; a step whose error estimate is over four times the bound is
//! rejected and taken again at the length the estimate allows.
//!
//! Not here: the step itself (the solvers), what the plant records per step (`plant`).

/// How many times longer than the step just taken the next may be.
const GROWTH: f64 = 2.0;
/// How many times shorter than the step just taken the next may be.
const SHRINK: f64 = 0.2;
/// Aim this far under the bound, so that the next estimate does not exceed it as the motion changes.
const SAFETY: f64 = 0.9;
/// A step whose error estimate is more than this many times the bound is rejected and taken again
/// shorter (under it, the next step is shortened instead).
const REJECT: f64 = 4.0;
/// The most of a wheel's load that may move between the sheet and the desk in one step while its
/// patch straddles the sheet's edge: the contact's stiffness and limit on each surface follow the
/// share, so a twentieth keeps each step's change of them small.
const SHARE_CHANGE: f64 = 0.05;

/// Why a step was cut to the shortest length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StepEvent {
    /// A patch changed between sticking and sliding, or the sheet started or stopped on the desk.
    StickSlip,
    /// A patch started or stopped touching the sheet or the desk: it reaches or leaves the sheet's
    /// edge.
    Edge,
}

/// What set a step's length, one count per step taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepCaps {
    /// Steps as long as the error estimate (or a straddling patch's change of share) of the step
    /// before allowed (or shorter, after an
    /// estimate above the bound).
    pub error: u64,
    /// Steps held to twice the step before while the estimate would have allowed more (the growth
    /// after a cut).
    pub growth: u64,
    /// Steps at the longest length, `max_dt_s`.
    pub longest: u64,
    /// Steps at the cap of a command change, √(2·bound/a) (a: the rims' fastest acceleration).
    pub command: u64,
    /// Steps at the shortest length after a stick/slip change or an edge crossing, and the first
    /// step.
    pub event: u64,
    /// Steps cut short to end on an advance's end (a camera frame or a new command).
    pub advance_end: u64,
}

/// Why the planned next step has its length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cap {
    Error,
    Growth,
    Longest,
    Command,
    Event,
}

/// Running step-length figures, for the plant's statistics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepStats {
    /// Shortest step taken (s); 0 before the first.
    pub shortest_s: f64,
    /// Longest step taken (s).
    pub longest_s: f64,
    /// Simulated time covered by the steps (s).
    pub time_s: f64,
    /// Steps cut short by a command change.
    pub command_cuts: u64,
    /// Steps cut to the shortest by a change between sticking and sliding.
    pub stick_slip_cuts: u64,
    /// Steps cut to the shortest by a patch crossing the sheet's edge.
    pub edge_cuts: u64,
    /// Largest local error estimate of any step (m).
    pub max_error_m: f64,
    /// Steps rejected and taken again shorter (`reject_event_steps`): an event (stick/slip change,
    /// edge crossing) in a step longer than the shortest, or an error estimate over four times the
    /// bound.
    pub rejected: u64,
    /// Of those, the steps rejected for an event in them.
    pub rejected_for_event: u64,
    /// Steps planned under the near-slip bound (`near_slip_step_error_m`): a patch's utilisation of
    /// its limit surface was at least `near_slip_utilisation` at the end of the step before.
    pub near_slip_steps: u64,
    /// What set each step's length.
    pub caps: StepCaps,
}

/// The step-length controller of one plant.
#[derive(Debug, Clone)]
pub(crate) struct StepControl {
    shortest_s: f64,
    longest_s: f64,
    /// The bound of the motion under way (m): `step_error_m` in open loop, the closed loop's
    /// tracking or switching-point bound.
    bound_m: f64,
    /// The bound while a patch is near its stick/slip boundary (m); the tighter of the two applies.
    near_slip_bound_m: f64,
    /// Whether a patch is near its stick/slip boundary after the last step.
    near_slip: bool,
    /// Whether `next_s` was planned under the near-slip bound (tighter than the motion's).
    planned_near_slip: bool,
    /// Whether steps with an event or a large error are rejected (`reject_event_steps`).
    reject: bool,
    /// The length the next step would have with no event and no `advance` end in the way (s).
    next_s: f64,
    /// What set `next_s`.
    cap: Cap,
    pub(crate) stats: StepStats,
}

impl StepControl {
    /// Steps between `shortest_s` and `longest_s` (equal: fixed steps) under the local error bound
    /// `bound_m` (m).
    pub(crate) fn new(shortest_s: f64, longest_s: f64, bound_m: f64) -> Self {
        Self {
            shortest_s,
            longest_s: longest_s.max(shortest_s),
            bound_m,
            near_slip_bound_m: f64::INFINITY,
            near_slip: false,
            planned_near_slip: false,
            reject: false,
            next_s: shortest_s,
            cap: Cap::Event,
            stats: StepStats::default(),
        }
    }

    /// Rejects steps with an event in them or a large error estimate (`reject`), or never.
    pub(crate) fn with_rejection(mut self, reject: bool) -> Self {
        self.reject = reject;
        self
    }

    /// Holds the steps to `bound_m` (m) while a patch is near its stick/slip boundary
    /// ([`Self::set_near_slip`]), where it is tighter than the motion's bound.
    pub(crate) fn with_near_slip_bound(mut self, bound_m: f64) -> Self {
        self.near_slip_bound_m = bound_m;
        self
    }

    /// The local error bound of the motion under way from the next step on (m).
    pub(crate) fn set_bound(&mut self, bound_m: f64) {
        self.bound_m = bound_m;
    }

    /// Whether a patch is near its stick/slip boundary now: the next step is planned under the
    /// near-slip bound where that is tighter.
    pub(crate) fn set_near_slip(&mut self, near: bool) {
        self.near_slip = near;
    }

    /// The local error bound that plans the next step (m).
    fn bound(&self) -> f64 {
        if self.near_slip {
            self.bound_m.min(self.near_slip_bound_m)
        } else {
            self.bound_m
        }
    }

    /// Whether the steps adapt (else they are all `shortest_s`, cut into equal parts per advance).
    pub(crate) fn adaptive(&self) -> bool {
        self.longest_s > self.shortest_s
    }

    /// The longest step (s).
    pub(crate) fn longest_s(&self) -> f64 {
        self.longest_s
    }

    /// Whether a step of `h_s` may be rejected after it is taken: with rejection on, adaptive steps
    /// longer than the shortest.
    pub(crate) fn may_reject(&self, h_s: f64) -> bool {
        self.reject && self.adaptive() && h_s > self.shortest_s * (1.0 + 1e-9)
    }

    /// Whether a step (one that [`Self::may_reject`]) with error estimate `error_m`, and an event
    /// in it or not, is rejected.
    pub(crate) fn rejects(&self, error_m: f64, event: bool) -> bool {
        event || error_m > REJECT * self.bound()
    }

    /// A step of `h_s` rejected, for an event in it (or a state that is not finite), or for its
    /// error estimate `error_m`: it is taken again at the shortest length after an event, else at
    /// the length its estimate allows.
    pub(crate) fn rejected(&mut self, h_s: f64, error_m: f64, event: bool) {
        self.stats.rejected += 1;
        if event {
            self.stats.rejected_for_event += 1;
            self.next_s = self.shortest_s;
            self.cap = Cap::Event;
        } else {
            let factor = (SAFETY * (self.bound() / error_m).sqrt()).clamp(SHRINK, 1.0);
            self.next_s = (h_s * factor).max(self.shortest_s);
            self.cap = Cap::Error;
        }
    }

    /// A new command: `rim_acceleration_m_s2` is the fastest any wheel's rim speed can change under
    /// it (m/s², [`super::drivetrain::Drivetrain::command_acceleration`]). The next step is at most
    /// √(2·bound/a), the length over which a rim changing its speed at a makes the bound's error
    /// h/2·a·h.
    pub(crate) fn command_changed(&mut self, rim_acceleration_m_s2: f64) {
        if rim_acceleration_m_s2 <= 0.0 {
            return;
        }
        let cap = (2.0 * self.bound() / rim_acceleration_m_s2)
            .sqrt()
            .max(self.shortest_s);
        if cap < self.next_s {
            self.next_s = cap;
            self.cap = Cap::Command;
            self.stats.command_cuts += 1;
        }
    }

    /// The next step's length with `remaining_s` left of the current advance: the planned length,
    /// or what remains when it is about as long, or half of what remains when one planned step
    /// would leave a sliver.
    pub(crate) fn length(&self, remaining_s: f64) -> f64 {
        let h = self.next_s.clamp(self.shortest_s, self.longest_s);
        // 1e-9 relative absorbs rounding in a remainder that is a whole step.
        if remaining_s <= h * (1.0 + 1e-9) {
            remaining_s
        } else if remaining_s < 2.0 * h {
            0.5 * remaining_s
        } else {
            h
        }
    }

    /// After a step of `h_s` with local error estimate `error_m`, the largest change of a wheel's
    /// share of load on the sheet `share_change` (0–1; a patch straddling the sheet's edge) and, if
    /// one happened, an event.
    pub(crate) fn step_taken(
        &mut self,
        h_s: f64,
        error_m: f64,
        share_change: f64,
        event: Option<StepEvent>,
    ) {
        let near_slip = self.near_slip && self.near_slip_bound_m < self.bound_m;
        let planned_near_slip = std::mem::replace(&mut self.planned_near_slip, near_slip);
        let s = &mut self.stats;
        if planned_near_slip {
            s.near_slip_steps += 1;
        }
        s.shortest_s = if s.time_s == 0.0 {
            h_s
        } else {
            s.shortest_s.min(h_s)
        };
        s.longest_s = s.longest_s.max(h_s);
        s.time_s += h_s;
        s.max_error_m = s.max_error_m.max(error_m);
        let planned = self.next_s.clamp(self.shortest_s, self.longest_s);
        let caps = &mut s.caps;
        // 1e-9 relative: a step that is the planned length to rounding was not cut.
        if h_s < planned * (1.0 - 1e-9) {
            caps.advance_end += 1;
        } else if planned >= self.longest_s {
            caps.longest += 1;
        } else {
            *match self.cap {
                Cap::Error => &mut caps.error,
                Cap::Growth => &mut caps.growth,
                Cap::Longest => &mut caps.longest,
                Cap::Command => &mut caps.command,
                Cap::Event => &mut caps.event,
            } += 1;
        }
        if let Some(e) = event {
            match e {
                StepEvent::StickSlip => s.stick_slip_cuts += 1,
                StepEvent::Edge => s.edge_cuts += 1,
            }
            self.next_s = self.shortest_s;
            self.cap = Cap::Event;
            return;
        }
        let bound = self.bound();
        let mut allowed = if error_m > 0.0 {
            SAFETY * (bound / error_m).sqrt()
        } else {
            f64::INFINITY
        };
        if share_change > 0.0 {
            // The share moves in proportion to the step.
            allowed = allowed.min(SAFETY * SHARE_CHANGE / share_change);
        }
        let factor = allowed.clamp(SHRINK, GROWTH);
        // A step cut to land on an advance's end says nothing against the longer planned length
        // unless its own error is too large.
        let (next, cap) = if factor >= 1.0 && planned >= h_s * factor {
            (planned, self.cap)
        } else if allowed > GROWTH {
            (h_s * factor, Cap::Growth)
        } else {
            (h_s * factor, Cap::Error)
        };
        self.next_s = next.clamp(self.shortest_s, self.longest_s);
        self.cap = if self.next_s >= self.longest_s {
            Cap::Longest
        } else {
            cap
        };
    }
}

/// A body's or a rim's velocity state for the error estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Motion {
    /// The robot's and the sheet's velocities (vx, vy in m/s, ω in rad/s).
    pub(crate) bodies: [[f64; 3]; 2],
    /// Each wheel's rim speed r·ω (m/s).
    pub(crate) rims: [f64; 4],
}

/// The step's local error estimate h/2·|Δv| (m) at the worst point: of each body within `levers`
/// (m) of its centre (|Δv| + |Δω|·lever), and of each rim.
pub(crate) fn local_error(h_s: f64, before: &Motion, after: &Motion, levers: [f64; 2]) -> f64 {
    let mut dv = 0.0f64;
    for ((a, b), lever) in before.bodies.iter().zip(&after.bodies).zip(levers) {
        let linear = (b[0] - a[0]).hypot(b[1] - a[1]);
        dv = dv.max(linear + (b[2] - a[2]).abs() * lever);
    }
    for (a, b) in before.rims.iter().zip(&after.rims) {
        dv = dv.max((b - a).abs());
    }
    0.5 * h_s * dv
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Backward Euler on ẋ = v, v̇ = −c (v − u): a body dragged towards a target speed u that steps
    /// from 0 to 0.01 m/s at t = 0 and to −0.005 m/s at t = 0.5 s, with the controller's steps.
    /// Returns the largest position error at a step's end against the closed form, and the number of
    /// steps.
    fn drag(bound_m: f64, longest_s: f64) -> (f64, usize) {
        let rate = 50.0;
        let mut ctl = StepControl::new(1e-4, longest_s, bound_m);
        let (mut x, mut v, mut t) = (0.0f64, 0.0f64, 0.0f64);
        let (mut x0, mut v0, mut t0) = (0.0f64, 0.0f64, 0.0f64);
        let (mut steps, mut worst) = (0, 0.0f64);
        let mut last = 0.0f64;
        for (end, u) in [(0.5, 0.01), (1.0, -0.005)] {
            ctl.command_changed(rate * (u - last).abs());
            last = u;
            while end - t > 1e-12 {
                let h = ctl.length(end - t);
                let v1 = (v + h * rate * u) / (1.0 + h * rate);
                let e = 0.5 * h * (v1 - v).abs();
                x += h * v1;
                v = v1;
                t += h;
                steps += 1;
                ctl.step_taken(h, e, 0.0, None);
                // Closed form on this piece: v relaxes to u at `rate`.
                let decay = (-rate * (t - t0)).exp();
                let exact = x0 + u * (t - t0) + (v0 - u) * (1.0 - decay) / rate;
                worst = worst.max((x - exact).abs());
            }
            // The next piece's closed form starts from the integrated state: each piece's error is
            // its own.
            (x0, v0, t0) = (x, v, t);
        }
        (worst, steps)
    }

    #[test]
    fn a_tighter_bound_takes_more_steps_and_stays_closer_to_the_closed_form() {
        let (loose, n_loose) = drag(1e-6, 0.05);
        let (tight, n_tight) = drag(1e-8, 0.05);
        let (fixed, n_fixed) = drag(f64::INFINITY, 0.05);
        assert!(
            n_tight > n_loose && n_loose > n_fixed,
            "{n_tight}, {n_loose}, {n_fixed} steps"
        );
        // A first-order step's local error goes as h² and its global error as h, so a bound 100
        // times tighter is about √100 = 10 times closer (5–20 allows for the step rounding).
        let ratio = loose / tight;
        assert!((5.0..20.0).contains(&ratio), "{loose} / {tight} = {ratio}");
        // Both are far under the error of the longest step taken throughout.
        assert!(fixed > 10.0 * loose, "{fixed} vs {loose} m");
    }

    #[test]
    fn steps_land_on_the_advance_end_without_slivers() {
        let mut ctl = StepControl::new(1e-3, 0.02, 1e-6);
        ctl.next_s = 0.02;
        assert_eq!(ctl.length(0.05), 0.02);
        // 0.03 left: one planned step would leave 0.01, so two halves.
        assert_eq!(ctl.length(0.03), 0.015);
        assert_eq!(ctl.length(0.02), 0.02);
        assert_eq!(ctl.length(0.004), 0.004);
        // A cut step with a small error keeps the longer plan.
        ctl.step_taken(0.004, 1e-9, 0.0, None);
        assert_eq!(ctl.next_s, 0.02);
    }

    #[test]
    fn events_restart_from_the_shortest_step_and_commands_cap_it() {
        let mut ctl = StepControl::new(2.5e-4, 0.02, 1e-7);
        ctl.next_s = 0.02;
        ctl.step_taken(0.02, 1e-9, 0.0, Some(StepEvent::StickSlip));
        assert_eq!(ctl.next_s, 2.5e-4);
        assert_eq!(ctl.stats.stick_slip_cuts, 1);
        // It grows at most twofold per step.
        ctl.step_taken(2.5e-4, 0.0, 0.0, None);
        assert_eq!(ctl.next_s, 5e-4);
        // A rim acceleration of 0.05 m/s² caps the next step at √(2·1e-7/0.05) = 2 ms; a smaller
        // one not.
        ctl.next_s = 0.02;
        ctl.command_changed(0.05);
        assert!((ctl.next_s - 2e-3).abs() < 1e-15);
        ctl.command_changed(1e-3);
        assert!((ctl.next_s - 2e-3).abs() < 1e-15);
        assert_eq!(ctl.stats.command_cuts, 1);
    }

    #[test]
    fn a_step_with_an_event_or_four_times_the_bound_is_taken_again_shorter() {
        assert!(
            !StepControl::new(2.5e-4, 0.02, 1e-6).may_reject(1e-3),
            "off by default"
        );
        let mut ctl = StepControl::new(2.5e-4, 0.02, 1e-6).with_rejection(true);
        // Only adaptive steps longer than the shortest may be rejected.
        assert!(!ctl.may_reject(2.5e-4) && ctl.may_reject(1e-3));
        assert!(!StepControl::new(1e-3, 1e-3, f64::INFINITY)
            .with_rejection(true)
            .may_reject(1e-3));
        assert!(
            ctl.rejects(0.0, true) && ctl.rejects(4.1e-6, false) && !ctl.rejects(3.9e-6, false)
        );
        // An event: again from the shortest step.
        ctl.next_s = 0.02;
        ctl.rejected(0.02, 1e-9, true);
        assert_eq!(ctl.next_s, 2.5e-4);
        // An estimate of 16 × the bound in 10 ms: 0.9·√(1/16) of it, 2.25 ms.
        ctl.rejected(0.01, 1.6e-5, false);
        assert!((ctl.next_s - 2.25e-3).abs() < 1e-15, "{}", ctl.next_s);
        // Never below a fifth of the rejected step, nor below the shortest.
        ctl.rejected(0.01, 1.0, false);
        assert!((ctl.next_s - 2e-3).abs() < 1e-15, "{}", ctl.next_s);
        ctl.rejected(5e-4, 1.0, false);
        assert_eq!(ctl.next_s, 2.5e-4);
        assert_eq!((ctl.stats.rejected, ctl.stats.rejected_for_event), (4, 1));
    }

    #[test]
    fn near_slip_the_tighter_bound_plans_the_next_step() {
        let mut ctl = StepControl::new(2.5e-4, 0.02, 1e-5).with_near_slip_bound(1e-7);
        // Away from the limit: 10 ms with an estimate of 1e-6 m allows 0.9·√10 ≈ 2.85 times, held
        // to twice.
        ctl.step_taken(1e-2, 1e-6, 0.0, None);
        assert!((ctl.next_s - 2e-2).abs() < 1e-15, "{}", ctl.next_s);
        // Near it, the same step and estimate: 0.9·√(1e-7/1e-6) ≈ 0.285 of it.
        ctl.set_near_slip(true);
        ctl.step_taken(1e-2, 1e-6, 0.0, None);
        let want = 1e-2 * 0.9 * 0.1f64.sqrt();
        assert!(
            (ctl.next_s - want).abs() < 1e-15,
            "{} against {want}",
            ctl.next_s
        );
        // The command cap follows it too: √(2·1e-7/0.05) = 2 ms.
        ctl.command_changed(0.05);
        assert!((ctl.next_s - 2e-3).abs() < 1e-15, "{}", ctl.next_s);
        // A near-slip bound looser than the motion's is not used.
        ctl.set_bound(1e-8);
        assert_eq!(ctl.bound(), 1e-8);
        ctl.set_bound(1e-5);
        // Counted: the steps planned under it (the one planned above), not the one before.
        ctl.set_near_slip(false);
        ctl.step_taken(2e-3, 0.0, 0.0, None);
        assert_eq!(ctl.stats.near_slip_steps, 1);
        ctl.step_taken(4e-3, 0.0, 0.0, None);
        assert_eq!(ctl.stats.near_slip_steps, 1);
        assert_eq!(ctl.bound(), 1e-5);
    }

    #[test]
    fn a_straddling_patch_moves_at_most_a_twentieth_of_its_load_per_step() {
        let mut ctl = StepControl::new(2.5e-4, 0.02, 1e-5);
        // 10 % of a wheel's load moved in a 1 ms step with no error: the next moves 0.9 × 5 %.
        ctl.step_taken(1e-3, 0.0, 0.1, None);
        assert!((ctl.next_s - 0.45e-3).abs() < 1e-15, "{}", ctl.next_s);
        // 1 % in 1 ms: twice the step (the growth limit), not 4.5 times.
        ctl.step_taken(1e-3, 0.0, 0.01, None);
        assert!((ctl.next_s - 2e-3).abs() < 1e-15, "{}", ctl.next_s);
    }

    #[test]
    fn every_step_is_counted_once_under_what_set_its_length() {
        let mut ctl = StepControl::new(2.5e-4, 0.02, 1e-7);
        // The first step (the shortest), then growth with no error, …
        ctl.step_taken(2.5e-4, 0.0, 0.0, None);
        ctl.step_taken(5e-4, 0.0, 0.0, None);
        // … an estimate that allows 1.5× (the error sets the next), …
        ctl.step_taken(1e-3, 1e-7 * (0.9f64 / 1.5).powi(2), 0.0, None);
        assert!((ctl.next_s - 1.5e-3).abs() < 1e-12, "{}", ctl.next_s);
        ctl.step_taken(1.5e-3, 0.0, 0.0, None);
        // … a command cap, a step cut to land on an advance's end, and an event.
        ctl.command_changed(1.0);
        ctl.step_taken(ctl.length(1.0), 0.0, 0.0, None);
        let h = ctl.length(1e-4);
        assert_eq!(h, 1e-4);
        ctl.step_taken(h, 0.0, 0.0, Some(StepEvent::Edge));
        ctl.next_s = 0.02;
        ctl.step_taken(0.02, 0.0, 0.0, None);
        let c = ctl.stats.caps;
        assert_eq!(
            c,
            StepCaps {
                error: 1,
                growth: 2,
                longest: 1,
                command: 1,
                event: 1,
                advance_end: 1,
            },
            "{c:?}"
        );
    }

    #[test]
    fn the_estimate_is_half_the_step_times_the_largest_point_velocity_change() {
        let before = Motion {
            bodies: [[0.0, 0.0, 0.0], [0.0; 3]],
            rims: [0.0; 4],
        };
        let after = Motion {
            bodies: [[3e-3, 4e-3, 0.1], [0.0, 0.0, 0.0]],
            rims: [0.0, 0.0, -6e-3, 0.0],
        };
        // Robot: |Δv| = 5e-3, plus 0.1 rad/s at a 0.05 m lever = 1e-2 m/s; the rim 6e-3 m/s.
        let e = local_error(0.01, &before, &after, [0.05, 0.2]);
        assert!((e - 0.5 * 0.01 * 1e-2).abs() < 1e-15, "{e}");
    }
}
