//! One wheel's drivetrain: spin inertia, a torque-limited velocity servo and a Coulomb threshold torque,
//! integrated with implicit Euler and folded into the wheel's contact constraint.
//!
//! Over one step of length h the spin obeys
//!
//! ```text
//! J (ω' − ω) / h = sat(k (ω_cmd − ω') + I, τ_max) − τ_f − r F,      τ_f ∈ τ_c · Sgn(ω')
//! ```
//!
//! where I is the servo's integral term, held over the step and then advanced explicitly,
//! `I += k_i (ω_cmd − ω') h`, clamped to ±τ_max (its time constant k/k_i ≈ 0.1 s is far slower than a
//! step, so the explicit update is stable). The solver sees I as a shifted command
//! `ω_cmd + I/k` ([`Drivetrain::effective_command`]).
//!
//! with F the ground's force on the wheel along its rolling direction (N) and Sgn the set-valued sign
//! (any value in [−1, 1] at ω' = 0: the wheel does not turn until the net torque exceeds τ_c). The
//! right-hand side falls as ω' grows, so for any F there is exactly one ω' ([`Drivetrain::solve`]).
//!
//! Why implicit and folded in: the spin inertia seen at the rim, J/r², is tens of times smaller than
//! the robot's mass, so an explicit update of ω from the contact force is unstable, and a separate light
//! rim body in rapier converges far too slowly in projected Gauss–Seidel. Instead, in each piece of the
//! piecewise-linear law (a [`Mode`]) the rim speed is affine in F: `r ω' = A − F / D`. That is exactly a
//! rapier velocity motor on the contact's rolling axis with target A and force-based damping D, solved
//! together with everything else. The mode is guessed from the last step's force and checked against
//! the force the solve produced; a wrong guess makes the plant solve the step again (an active-set
//! iteration), so the spin and the contact force satisfy the law above at the end of every step.
//!
//! Not here: the friction limit (`friction`), the surface under the wheel (`contact`).

use super::params::DrivetrainParams;

/// Which piece of the drivetrain law holds over a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// The servo is within its torque limit; the wheel turns with sign `spin` (±1).
    Servo { spin: f64 },
    /// The servo is at its limit `torque_sign`·τ_max; the wheel turns with sign `spin` (±1).
    Saturated { torque_sign: f64, spin: f64 },
    /// The threshold torque holds the wheel: ω' = 0.
    Stuck,
}

/// The contact row that stands for the drivetrain in a given mode: rim speed `target − F / damping`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowLaw {
    /// Rim speed with no ground force, A (m/s).
    pub target_m_s: f64,
    /// D (N per m/s); `None`: the rim speed is fixed at `target_m_s` whatever the force (stuck wheel).
    pub damping: Option<f64>,
}

/// A wheel's drivetrain with its actual radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drivetrain {
    /// Actual wheel radius (m).
    pub radius_m: f64,
    pub params: DrivetrainParams,
}

impl Drivetrain {
    /// The command the proportional law sees once the integral term (N·m) is folded in (rad/s).
    pub fn effective_command(&self, omega_cmd: f64, integral_nm: f64) -> f64 {
        omega_cmd + integral_nm / self.params.servo_gain_nm_s_per_rad
    }

    /// The integral term after a step that ended at spin `omega_next` (N·m).
    pub fn advance_integral(
        &self,
        integral_nm: f64,
        omega_cmd: f64,
        omega_next: f64,
        h: f64,
    ) -> f64 {
        let p = &self.params;
        (integral_nm + p.servo_integral_gain_nm_per_rad * (omega_cmd - omega_next) * h)
            .clamp(-p.torque_limit_nm, p.torque_limit_nm)
    }

    fn servo_torque(&self, omega_cmd: f64, omega_next: f64) -> f64 {
        let p = &self.params;
        (p.servo_gain_nm_s_per_rad * (omega_cmd - omega_next))
            .clamp(-p.torque_limit_nm, p.torque_limit_nm)
    }

    /// The spin ω' (rad/s) after a step of `h` seconds from spin `omega` under command `omega_cmd`
    /// (rad/s) and ground force `force_n` (N, on the wheel along its rolling direction), and the mode.
    pub fn solve(&self, omega: f64, omega_cmd: f64, force_n: f64, h: f64) -> (f64, Mode) {
        let p = &self.params;
        let (j, k, r) = (
            p.spin_inertia_kg_m2 / h,
            p.servo_gain_nm_s_per_rad,
            self.radius_m,
        );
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
        if (k * (omega_cmd - w)).abs() <= p.torque_limit_nm {
            return (w, Mode::Servo { spin });
        }
        let torque_sign = (omega_cmd - w).signum();
        let w = omega + (c + torque_sign * p.torque_limit_nm - r * force_n) / j;
        (w, Mode::Saturated { torque_sign, spin })
    }

    /// ω' in a given mode (the affine law of that mode, whether or not the mode is consistent).
    pub fn spin_in_mode(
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
    pub fn row_law(&self, mode: Mode, omega: f64, omega_cmd: f64, h: f64) -> RowLaw {
        let p = &self.params;
        let (j, k, r) = (
            p.spin_inertia_kg_m2 / h,
            p.servo_gain_nm_s_per_rad,
            self.radius_m,
        );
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
                    target_m_s: r * (omega + (c + torque_sign * p.torque_limit_nm) / j),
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
            let tau_f = d.servo_torque(cmd, w) - d.radius_m * force - p.spin_inertia_kg_m2 * (w - omega) / h;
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
        let cmd = 0.9 * p.threshold_torque_nm / p.servo_gain_nm_s_per_rad;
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
        // A heavy wheel (100× the default spin inertia): spinning it up to 10 rad/s in one 1 ms step
        // would take J·Δω/h = 1 N·m, twenty times the torque limit.
        let mut d = drive();
        d.params.spin_inertia_kg_m2 = 1e-4;
        let p = d.params;
        let h = 1e-3;
        let (mut w, mut saturated) = (0.0, 0);
        for _ in 0..1000 {
            let (next, mode) = d.solve(w, 10.0, 0.0, h);
            saturated += matches!(mode, Mode::Saturated { .. }) as usize;
            w = next;
        }
        // Steady state of the proportional law against the threshold: ω = ω_cmd − τ_c/k.
        let expected = 10.0 - p.threshold_torque_nm / p.servo_gain_nm_s_per_rad;
        assert!((w - expected).abs() < 1e-9, "{w} vs {expected}");
        // Torque-limited spin-up: (τ_max − τ_c)/J = 480 rad/s² takes ≈20 steps to reach 10 rad/s.
        assert!(
            (15..=25).contains(&saturated),
            "{saturated} saturated steps"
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
        // And the integral carries the load and threshold torques: 0.2·r + τ_c.
        let load = 0.2 * d.radius_m + d.params.threshold_torque_nm;
        assert!((integral - load).abs() < 1e-9, "{integral} vs {load}");
    }
}
