//! One wheel's drivetrain: a micro gear motor with its torque–speed line and electrical lag, the
//! reflected inertia of its rotor, a velocity servo that sets the motor's voltage, and a Coulomb
//! threshold torque (§2.2, the O-ring and gearbox).
//!
//! At the wheel the motor gives τ* = K_v·V − b·ω: K_v = τ_stall/V_s (N·m per volt) and
//! b = τ_stall/ω_0 (the back-EMF slope), the datasheet's torque–speed line at supply V_s. Its torque
//! follows τ* with the electrical time constant τ_e = L/R. The servo sets V = sat(k_p(ω_cmd − ω) + I,
//! ±V_s), I its integral term. The spin inertia is the wheel's own plus the rotor's through the
//! gearbox, J = J_w + N²·J_rotor. Over a step of length h, implicit in ω' and τ':
//!
//! ```text
//! τ' = (1 − q)·τ + q·(K_v·V(ω') − b·ω'),   q = h/(h + τ_e)
//! J (ω' − ω) / h = τ' − τ_f − r F,          τ_f ∈ τ_c · Sgn(ω')
//! ```
//!
//! with F the ground's force on the wheel along its rolling direction (N) and Sgn the set-valued sign.
//! In the implicit solver each piece is a convex term of the spin ([`Drivetrain::motor_terms`]): the
//! servo a Huber function, the back-EMF a quadratic, the lagging torque a constant push. After the
//! step the integral advances explicitly, `I += k_i (ω_cmd − ω') h`, clamped to ±V_s.
//!
//! The joint solver (`friction`) uses the closed-form law below ([`Drivetrain::solve`]), which lacks
//! the electrical lag and sees the motor as a torque-limited servo: gain k = K_v·k_p + b towards
//! ω* = K_v(k_p·ω_cmd + I)/k, saturating at the stall torque:
//!
//! ```text
//! J (ω' − ω) / h = sat(k (ω* − ω'), τ_stall) − τ_f − r F
//! ```
//!
//! The right-hand side falls as ω' grows, so for any F there is exactly one ω'.
//!
//! Why implicit and folded in: a wheel's spin is fast next to the step, so an explicit update of ω
//! from the contact force is unstable, and a separate light
//! rim body in rapier converges far too slowly in projected Gauss–Seidel. Instead, in each piece of the
//! piecewise-linear law (a [`Mode`]) the rim speed is affine in F: `r ω' = A − F / D`. That is exactly a
//! rapier velocity motor on the contact's rolling axis with target A and force-based damping D, solved
//! together with everything else. The mode is guessed from the last step's force and checked against
//! the force the solve produced; a wrong guess makes the plant solve the step again (an active-set
//! iteration), so the spin and the contact force satisfy the law above at the end of every step.
//!
//! Not here: the friction limit (`friction`), the surface under the wheel (`contact`).

use super::implicit::Huber;
use super::params::DrivetrainParams;

/// Which piece of the drivetrain law holds over a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Mode {
    /// The servo is within its torque limit; the wheel turns with sign `spin` (±1).
    Servo {
        /// Sign of the wheel's turning (±1).
        spin: f64,
    },
    /// The servo is at its limit `torque_sign`·τ_max; the wheel turns with sign `spin` (±1).
    Saturated {
        /// Sign of the limiting torque (±1).
        torque_sign: f64,
        /// Sign of the wheel's turning (±1).
        spin: f64,
    },
    /// The threshold torque holds the wheel: ω' = 0.
    Stuck,
}

/// The contact row that stands for the drivetrain in a given mode: rim speed `target − F / damping`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RowLaw {
    /// Rim speed with no ground force, A (m/s).
    pub(crate) target_m_s: f64,
    /// D (N per m/s); `None`: the rim speed is fixed at `target_m_s` whatever the force (stuck wheel).
    pub(crate) damping: Option<f64>,
}

/// A wheel's drivetrain with its actual radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Drivetrain {
    /// Actual wheel radius (m).
    pub(crate) radius_m: f64,
    /// The motor, gearbox and servo parameters.
    pub(crate) params: DrivetrainParams,
}

/// The spin terms of one wheel's motor and servo in the implicit step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MotorTerms {
    /// The servo's voltage through the lag: slope q·K_v·k_p, saturating at q·K_v·V_s (N·m).
    pub(crate) servo: Huber,
    /// The back-EMF through the lag: q·b·ω'²/2 (no limit).
    pub(crate) emf: Huber,
    /// The lagging part of the torque, (1 − q)·τ (N·m).
    pub(crate) push_nm: f64,
}

impl Drivetrain {
    /// Spin inertia about the axle (kg·m²): the wheel's own plus the rotor's reflected through the
    /// gearbox.
    pub(crate) fn inertia(&self) -> f64 {
        let p = &self.params;
        p.spin_inertia_kg_m2 + p.gear_ratio * p.gear_ratio * p.rotor_inertia_kg_m2
    }

    /// K_v: stall torque per volt at the wheel (N·m/V).
    pub(crate) fn torque_per_volt(&self) -> f64 {
        self.params.stall_torque_nm / self.params.supply_voltage_v
    }

    /// b: the torque–speed line's slope at the wheel (N·m·s/rad).
    pub(crate) fn emf_damping(&self) -> f64 {
        self.params.stall_torque_nm / self.params.no_load_speed_rad_s
    }

    /// The torque the motor settles at for voltage `v` at spin `omega` (N·m).
    pub(crate) fn line_torque(&self, v: f64, omega: f64) -> f64 {
        self.torque_per_volt() * v - self.emf_damping() * omega
    }

    /// The servo's voltage at spin `omega` under command `omega_cmd` and integral `integral_v` (V).
    pub(crate) fn servo_voltage(&self, omega_cmd: f64, integral_v: f64, omega: f64) -> f64 {
        let p = &self.params;
        (p.servo_gain_v_s_per_rad * (omega_cmd - omega) + integral_v)
            .clamp(-p.supply_voltage_v, p.supply_voltage_v)
    }

    /// q = h/(h + τ_e): how much of the way to the torque–speed line the torque gets in a step.
    fn lag(&self, h: f64) -> f64 {
        h / (h + self.params.electrical_time_constant_s)
    }

    /// The implicit step's spin terms from the torque `torque_nm` at the step's start.
    pub(crate) fn motor_terms(
        &self,
        omega_cmd: f64,
        integral_v: f64,
        torque_nm: f64,
        h: f64,
    ) -> MotorTerms {
        let p = &self.params;
        let (q, kv) = (self.lag(h), self.torque_per_volt());
        MotorTerms {
            servo: Huber {
                center: omega_cmd + integral_v / p.servo_gain_v_s_per_rad,
                stiffness: q * kv * p.servo_gain_v_s_per_rad,
                limit: q * kv * p.supply_voltage_v,
            },
            emf: Huber {
                center: 0.0,
                stiffness: q * self.emf_damping(),
                limit: f64::INFINITY,
            },
            push_nm: (1.0 - q) * torque_nm,
        }
    }

    /// The motor's torque at the end of a step that ended at spin `omega_next` (N·m).
    pub(crate) fn torque_after(
        &self,
        omega_cmd: f64,
        integral_v: f64,
        torque_nm: f64,
        omega_next: f64,
        h: f64,
    ) -> f64 {
        let q = self.lag(h);
        let v = self.servo_voltage(omega_cmd, integral_v, omega_next);
        (1.0 - q) * torque_nm + q * self.line_torque(v, omega_next)
    }

    /// The fastest a command change of `delta_cmd` (rad/s) can change the spin, free of the ground
    /// (rad/s²): the servo's voltage jumps by k_p·|Δω_cmd| (at most across the whole supply, ±V_s),
    /// the torque follows it through the electrical lag (no faster than the jump) and accelerates
    /// the spin inertia J. A loaded wheel also drags the chassis and the sheet, so it accelerates
    /// less.
    pub(crate) fn command_acceleration(&self, delta_cmd: f64) -> f64 {
        let p = &self.params;
        let volts = (p.servo_gain_v_s_per_rad * delta_cmd.abs()).min(2.0 * p.supply_voltage_v);
        self.torque_per_volt() * volts / self.inertia()
    }

    /// The closed-form law's servo gain k = K_v·k_p + b (N·m·s/rad).
    pub(crate) fn servo_gain(&self) -> f64 {
        self.torque_per_volt() * self.params.servo_gain_v_s_per_rad + self.emf_damping()
    }

    /// The closed-form law's command ω* = K_v(k_p·ω_cmd + I)/k once the integral term (V) is folded
    /// in (rad/s).
    pub(crate) fn effective_command(&self, omega_cmd: f64, integral_v: f64) -> f64 {
        self.torque_per_volt() * (self.params.servo_gain_v_s_per_rad * omega_cmd + integral_v)
            / self.servo_gain()
    }

    /// The integral term after a step that ended at spin `omega_next` (V).
    pub(crate) fn advance_integral(
        &self,
        integral_v: f64,
        omega_cmd: f64,
        omega_next: f64,
        h: f64,
    ) -> f64 {
        let p = &self.params;
        (integral_v + p.servo_integral_gain_v_per_rad * (omega_cmd - omega_next) * h)
            .clamp(-p.supply_voltage_v, p.supply_voltage_v)
    }

    fn servo_torque(&self, omega_cmd: f64, omega_next: f64) -> f64 {
        let l = self.params.stall_torque_nm;
        (self.servo_gain() * (omega_cmd - omega_next)).clamp(-l, l)
    }

    /// The spin ω' (rad/s) after a step of `h` seconds from spin `omega` under command `omega_cmd`
    /// (rad/s) and ground force `force_n` (N, on the wheel along its rolling direction), and the mode.
    pub(crate) fn solve(&self, omega: f64, omega_cmd: f64, force_n: f64, h: f64) -> (f64, Mode) {
        let p = &self.params;
        let (j, k, r) = (self.inertia() / h, self.servo_gain(), self.radius_m);
        // residual(w) = J(w − ω)/h − sat(k(ω_cmd − w)) + rF rises with w; the threshold friction must
        // balance it: residual(ω') = −τ_f.
        let residual = |w: f64| j * (w - omega) - self.servo_torque(omega_cmd, w) + r * force_n;
        let at_rest = residual(0.0);
        if at_rest.abs() <= p.threshold_torque_nm {
            return (0.0, Mode::Stuck);
        }
        let spin = if at_rest < 0.0 { 1.0 } else { -1.0 };
        let c = -spin * p.threshold_torque_nm;
        let w = (c + j * omega + k * omega_cmd - r * force_n) / (j + k);
        if (k * (omega_cmd - w)).abs() <= p.stall_torque_nm {
            return (w, Mode::Servo { spin });
        }
        let torque_sign = (omega_cmd - w).signum();
        let w = omega + (c + torque_sign * p.stall_torque_nm - r * force_n) / j;
        (w, Mode::Saturated { torque_sign, spin })
    }

    #[cfg(test)]
    /// ω' in a given mode (the affine law of that mode, whether or not the mode is consistent).
    pub(crate) fn spin_in_mode(
        &self,
        mode: Mode,
        omega: f64,
        omega_cmd: f64,
        force_n: f64,
        h: f64,
    ) -> f64 {
        let law = self.row_law(mode, omega, omega_cmd, h);
        match law.damping {
            Some(d) => (law.target_m_s - force_n / d) / self.radius_m,
            None => law.target_m_s / self.radius_m,
        }
    }

    /// The contact row for a mode: rim speed r·ω' = A − F/D.
    pub(crate) fn row_law(&self, mode: Mode, omega: f64, omega_cmd: f64, h: f64) -> RowLaw {
        let p = &self.params;
        let (j, k, r) = (self.inertia() / h, self.servo_gain(), self.radius_m);
        match mode {
            Mode::Servo { spin } => {
                let c = -spin * p.threshold_torque_nm;
                RowLaw {
                    target_m_s: r * (c + j * omega + k * omega_cmd) / (j + k),
                    damping: Some((j + k) / (r * r)),
                }
            }
            Mode::Saturated { torque_sign, spin } => {
                let c = -spin * p.threshold_torque_nm;
                RowLaw {
                    target_m_s: r * (omega + (c + torque_sign * p.stall_torque_nm) / j),
                    damping: Some(j / (r * r)),
                }
            }
            Mode::Stuck => RowLaw {
                target_m_s: 0.0,
                damping: None,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn drive() -> Drivetrain {
        Drivetrain {
            radius_m: 0.012,
            params: DrivetrainParams::default(),
        }
    }

    proptest! {
        #[test]
        fn the_solution_satisfies_the_law_and_its_mode(omega in -20.0..20.0f64, cmd in -20.0..20.0f64,
                                                       force in -2.0..2.0f64, h in 1e-4..1e-2f64) {
            let d = drive();
            let p = d.params;
            let (w, mode) = d.solve(omega, cmd, force, h);
            // Torque balance with the threshold friction inside its range: J(w − ω)/h = τ_s − τ_f − rF.
            let tau_f = d.servo_torque(cmd, w) - d.radius_m * force - d.inertia() * (w - omega) / h;
            // Rounding on torques of order 1e-2 N·m built from terms up to J·40/h ≈ 0.4 N·m: 1e-12.
            prop_assert!(tau_f.abs() <= p.threshold_torque_nm + 1e-12, "τ_f = {tau_f}");
            if w != 0.0 {
                prop_assert!((tau_f - w.signum() * p.threshold_torque_nm).abs() < 1e-12, "τ_f = {tau_f}, w = {w}");
            }
            // The mode's affine row law reproduces the same spin for the same force.
            let again = d.spin_in_mode(mode, omega, cmd, force, h);
            prop_assert!((again - w).abs() < 1e-9 * (1.0 + w.abs()), "{again} vs {w} in {mode:?}");
        }
    }

    #[test]
    fn below_the_threshold_the_wheel_does_not_turn() {
        let d = drive();
        let p = d.params;
        // A command whose servo torque k·ω_cmd is 90 % of τ_c, from rest, no ground force.
        let cmd = 0.9 * p.threshold_torque_nm / d.servo_gain();
        assert_eq!(d.solve(0.0, cmd, 0.0, 1e-3), (0.0, Mode::Stuck));
        // At 110 % it turns.
        let (w, mode) = d.solve(0.0, cmd / 0.9 * 1.1, 0.0, 1e-3);
        assert!(
            w > 0.0 && matches!(mode, Mode::Servo { .. }),
            "{w} {mode:?}"
        );
    }

    #[test]
    fn a_free_wheel_reaches_its_command_and_saturates_on_big_errors() {
        // A heavy wheel (10× the default rotor inertia) commanded to 40 rad/s: the servo asks for
        // k·40 ≈ 0.8 N·m, beyond the stall torque, until the error is below τ_stall/k.
        let mut d = drive();
        d.params.rotor_inertia_kg_m2 *= 10.0;
        let p = d.params;
        let (h, cmd) = (1e-3, 40.0);
        let (mut w, mut saturated) = (0.0, 0);
        for _ in 0..3000 {
            let (next, mode) = d.solve(w, cmd, 0.0, h);
            saturated += matches!(mode, Mode::Saturated { .. }) as usize;
            w = next;
        }
        // Steady state of the proportional law against the threshold: ω = ω* − τ_c/k.
        let k = d.servo_gain();
        let expected = cmd - p.threshold_torque_nm / k;
        assert!((w - expected).abs() < 1e-9, "{w} vs {expected}");
        // Torque-limited spin-up at (τ_stall − τ_c)/J until the error falls to τ_stall/k.
        let steps = (cmd - p.stall_torque_nm / k)
            / ((p.stall_torque_nm - p.threshold_torque_nm) / d.inertia())
            / h;
        assert!(
            (saturated as f64 - steps).abs() <= 2.0,
            "{saturated} saturated steps, {steps:.1} expected"
        );
    }

    #[test]
    fn integral_action_removes_the_steady_error() {
        let d = drive();
        let h = 1e-3;
        let (mut w, mut integral) = (0.0, 0.0);
        for _ in 0..5000 {
            // A constant braking ground force of 0.2 N at the rim (2.4e-3 N·m).
            w = d.solve(w, d.effective_command(1.0, integral), 0.2, h).0;
            integral = d.advance_integral(integral, 1.0, w, h);
        }
        // After 5 s (50 integral time constants) the error is gone to rounding.
        assert!((w - 1.0).abs() < 1e-9, "{w}");
        // And the integral's voltage carries the load and threshold torques and the back-EMF at
        // 1 rad/s: K_v·I = 0.2·r + τ_c + b·ω.
        let load = 0.2 * d.radius_m + d.params.threshold_torque_nm + d.emf_damping();
        assert!(
            (integral * d.torque_per_volt() - load).abs() < 1e-9,
            "{integral} vs {load}"
        );
    }
}
