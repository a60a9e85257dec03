//! The O-ring patch and the gear motor in the implicit step, against their closed forms: spin
//! friction and the combined limit surface, the brush model's creep curve, the motor's step response.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

use super::drivetrain::Drivetrain;
use super::implicit::{BodyVars, ContactLaw, ForceShape, NewtonSettings, Problem, SpinVar};
use super::params::DrivetrainParams;

const G: f64 = 9.81;
const MASS: f64 = 0.3;
const INERTIA: f64 = 1e-4;
const MU: f64 = 0.8;
const E: f64 = 1.5e-3;
/// A stiff patch (N/m): its stick deflection under μN is 2.4e-5 m.
const K: f64 = 1e5;

fn limit() -> f64 {
    MU * MASS * G
}

/// A block on the desk on one patch at its centre, pushed by `force` (N) and twisted by `torque`
/// (N·m), both raised linearly over `ramp` steps, for `steps` steps of `h` from rest; returns
/// (distance moved, heading, speed, yaw rate) and the largest utilisation seen.
fn block(force: Vector2<f64>, torque: f64, ramp: usize, steps: usize, h: f64) -> ([f64; 4], f64) {
    let b = BodyVars {
        first: 0,
        centre: Vector2::zeros(),
    };
    let mut p = Problem::new(3, h, 1e9);
    let (mut x, mut v) = ([0.0; 2], [0.0; 3]);
    let mut theta = 0.0;
    let mut z = [0.0; 3];
    let mut worst = 0.0f64;
    for step in 0..steps {
        let f = ((step + 1) as f64 / ramp.max(1) as f64).min(1.0);
        p.reset(3, h);
        p.body(&b, MASS, INERTIA, v, 0.05);
        p.push(0, f * force.x);
        p.push(1, f * force.y);
        p.push(2, f * torque);
        let k = p.compliant_contact(
            &b,
            None,
            Vector2::zeros(),
            None,
            &ContactLaw {
                stiffness_n_per_m: K,
                limit_n: limit(),
                shape: ForceShape::Huber,
                deflection: z,
                renewal: 1.0,
                spin_lever_m: E,
                damping_time_s: 0.0,
                shear_rate_damper: false,
            },
        );
        let s = p.solve(&NewtonSettings::default());
        assert!(s.converged, "{s:?}");
        worst = worst.max(p.utilisation(k, &s.x));
        z = p.deflection(k, &s.x).0;
        v = [s.x[0], s.x[1], s.x[2]];
        x[0] += h * v[0];
        x[1] += h * v[1];
        theta += h * v[2];
    }
    ([x[0].hypot(x[1]), theta, v[0].hypot(v[1]), v[2]], worst)
}

#[test]
fn a_patch_twisted_in_place_needs_mu_n_e() {
    let h = 1e-3;
    // 95 % of μN·e, raised over 2 s (slowly next to the twist's 0.13 s period, so it overshoots by
    // about 1 %): the patch never reaches its limit surface and the block turns by the stick
    // deflection only, τ/(K·e²).
    let ([_, theta, _, _], worst) = block(Vector2::zeros(), 0.95 * limit() * E, 2000, 4000, h);
    let stick = 0.95 * limit() / (K * E);
    assert!(worst < 1.0, "{worst}");
    assert!((theta - stick).abs() < 0.05 * stick, "{theta} vs {stick}");
    // 120 %, at once: it turns, resisted by exactly μN·e once it slides: ω̇ = 0.2·μN·e/I.
    let torque = 1.2 * limit() * E;
    let ([_, _, _, early], _) = block(Vector2::zeros(), torque, 0, 500, h);
    let ([_, _, _, late], worst) = block(Vector2::zeros(), torque, 0, 1000, h);
    let rate = (late - early) / (500.0 * h);
    let expected = 0.2 * limit() * E / INERTIA;
    assert!(
        (rate - expected).abs() < 1e-6 * expected,
        "{rate} vs {expected}"
    );
    assert!(worst <= 1.0 + 1e-12, "{worst}");
}

#[test]
fn a_held_twist_lowers_the_force_limit_as_the_limit_surface_says() {
    // Under a twist of 60 % of μN·e the patch holds a push up to μN·√(1 − 0.36) = 0.8·μN.
    let h = 1e-3;
    let torque = 0.6 * limit() * E;
    let dir = Vector2::new(3.0, -4.0) / 5.0;
    let ([moved, _, _, _], worst) = block(dir * 0.75 * limit(), torque, 2000, 4000, h);
    // Held (raised slowly, as above): never on the limit surface; moved by the stick deflection.
    assert!(worst < 1.0, "{worst}");
    let stick = 0.75 * limit() / K;
    assert!((moved - stick).abs() < 0.05 * stick, "{moved} vs {stick}");
    // Slides: on the limit surface, moving hundreds of stick deflections away and still going.
    let ([moved, _, speed, _], worst) = block(dir * 0.82 * limit(), torque, 2000, 4000, h);
    assert!(
        speed > 1e-3 && moved > 100.0 * stick,
        "slides: moved {moved} m, at {speed} m/s"
    );
    assert!((worst - 1.0).abs() < 1e-12, "{worst}");
}

/// The steady creep of a wheel rolling at `rim` (m/s) on the desk while a drag `drag` (N) holds its
/// body back; the brush patch of stiffness K and half-length ℓ, load N = MASS·G.
fn steady_creep(rim: f64, drag: f64, length: f64) -> (f64, f64) {
    steady_creep_at(rim, drag, length, 1e-3, 0.0, false)
}

/// [`steady_creep`] at steps of `h` (s) with the rubber's damping time `tau` (s), on the slip or
/// (`shear`) on the bristles' shear rate, over 20 s.
fn steady_creep_at(rim: f64, drag: f64, length: f64, h: f64, tau: f64, shear: bool) -> (f64, f64) {
    let b = BodyVars {
        first: 0,
        centre: Vector2::zeros(),
    };
    // A spin so heavy that the ground force cannot change it: the rim runs at `rim`.
    let s = SpinVar {
        var: 3,
        axis: Vector2::x(),
        radius: 0.012,
    };
    let omega = rim / s.radius;
    let mut p = Problem::new(4, h, 1e9);
    let (mut v, mut z) = ([rim, 0.0, 0.0], [0.0; 3]);
    let mut force = 0.0;
    for _ in 0..(20.0 / h).round() as usize {
        p.reset(4, h);
        p.body(&b, MASS, INERTIA, v, 0.05);
        p.spin(&s, 1e9, omega);
        p.push(0, -drag);
        let k = p.compliant_contact(
            &b,
            None,
            Vector2::zeros(),
            Some(&s),
            &ContactLaw {
                stiffness_n_per_m: K,
                limit_n: limit(),
                shape: ForceShape::Brush,
                deflection: z,
                renewal: ContactLaw::renewal(h, rim, length),
                spin_lever_m: 0.0,
                damping_time_s: tau,
                shear_rate_damper: shear,
            },
        );
        let sol = p.solve(&NewtonSettings::default());
        assert!(sol.converged, "{sol:?}");
        z = p.deflection(k, &sol.x).0;
        force = p.force(k, &sol.x).x;
        v = [sol.x[0], sol.x[1], sol.x[2]];
    }
    // Creep (slip ratio) and the friction force on the body.
    ((rim - v[0]) / rim, force)
}

#[test]
fn creep_follows_the_brush_curve_up_to_sliding_at_mu_n() {
    let (rim, length) = (0.02, 0.002);
    let c = K * length; // the slip stiffness C = K·ℓ (N per unit slip ratio)
    for ratio in [0.05, 0.2, 0.5, 0.8, 0.95] {
        let drag = ratio * limit();
        let (creep, force) = steady_creep(rim, drag, length);
        // The brush curve F = μN(3θ − 3θ² + θ³), θ = Cσ/3μN, solved for σ: θ = 1 − (1 − F/μN)^⅓.
        let theta = 1.0 - (1.0 - ratio).cbrt();
        let sigma = 3.0 * limit() * theta / c;
        assert!((force - drag).abs() < 1e-9, "{force} vs {drag}");
        assert!(
            (creep - sigma).abs() < 1e-6 * sigma,
            "F/μN = {ratio}: creep {creep:e} vs {sigma:e}"
        );
        // Small forces: σ ≈ F/C.
        if ratio < 0.1 {
            assert!(
                (creep - drag / c).abs() < 0.06 * creep,
                "{creep} vs {}",
                drag / c
            );
        }
    }
    // Beyond μN there is no steady creep: the body is dragged back, the patch slides with μN.
    let (creep, force) = steady_creep(rim, 1.2 * limit(), length);
    assert!(creep > 1.0, "{creep}");
    assert!((force - limit()).abs() < 1e-9, "{force}");
}

#[test]
fn with_the_shear_rate_damper_the_steady_creep_is_the_brush_curve_s_at_any_step() {
    // The shear-rate damper acts on ż = (z' − z₀)/h, the bristles' relaxation included, which
    // vanishes while a patch rolls steadily: the creep is the lossless brush curve's at every step,
    // whether the step carries a damper (τ − h > 0 at 0.125–0.5 ms) or none (1 and 2 ms, longer
    // than τ = 0.71 ms). The default damper on the patch's slip (K·τ·ρu') stiffens the creep by
    // about τρ|V|/ℓ, 0.7 % here (and would move with the step at τ − h).
    let (rim, length) = (0.02, 0.002);
    let tau = super::params::ORingParams::default().damping_time_s();
    for ratio in [0.2, 0.8] {
        let drag = ratio * limit();
        let theta = 1.0 - (1.0 - ratio).cbrt();
        let sigma = 3.0 * limit() * theta / (K * length);
        for h in [1.25e-4, 2.5e-4, 5e-4, 1e-3, 2e-3] {
            let (creep, force) = steady_creep_at(rim, drag, length, h, tau, true);
            assert!((force - drag).abs() < 1e-9, "{force} vs {drag}");
            assert!(
                (creep - sigma).abs() < 1e-6 * sigma,
                "h = {h}, F/μN = {ratio}: creep {creep:e} vs {sigma:e}"
            );
            let (slip, _) = steady_creep_at(rim, drag, length, h, tau, false);
            assert!(
                (sigma - slip) > 3e-3 * sigma,
                "h = {h}, F/μN = {ratio}: on the slip {slip:e} vs {sigma:e}"
            );
        }
    }
}

fn motor() -> Drivetrain {
    Drivetrain {
        radius_m: 0.012,
        params: DrivetrainParams {
            threshold_torque_nm: 0.0,
            ..DrivetrainParams::default()
        },
    }
}

/// A free wheel under `omega_cmd` from rest: its spin at each step of `h` for `steps` steps.
fn free_wheel(d: &Drivetrain, omega_cmd: f64, h: f64, steps: usize) -> Vec<f64> {
    let s = SpinVar {
        var: 0,
        axis: Vector2::x(),
        radius: d.radius_m,
    };
    let mut p = Problem::new(1, h, 1e9);
    let (mut omega, mut torque, mut integral) = (0.0, 0.0, 0.0);
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        p.reset(1, h);
        p.spin(&s, d.inertia(), omega);
        let m = d.motor_terms(omega_cmd, integral, torque, h);
        p.scalar(0, m.servo);
        p.scalar(0, m.emf);
        p.push(0, m.push_nm);
        let sol = p.solve(&NewtonSettings::default());
        assert!(sol.converged, "{sol:?}");
        let next = sol.x[0];
        torque = d.torque_after(omega_cmd, integral, torque, next, h);
        integral = d.advance_integral(integral, omega_cmd, next, h);
        omega = next;
        out.push(omega);
    }
    out
}

#[test]
fn at_full_voltage_the_motor_rises_with_its_two_time_constants_to_its_line() {
    // Commanded far beyond the no-load speed the servo sits at V_s: J ω̇ = τ,
    // τ_e τ̇ = K_v V_s − b ω − τ. Final speed ω₀ (the datasheet's no-load speed); the slow time
    // constant is ≈ J/b, about 16 ms.
    let d = motor();
    let p = d.params;
    let (j, b, te) = (d.inertia(), d.emf_damping(), p.electrical_time_constant_s);
    let a = Matrix2::new(0.0, 1.0 / j, -b / te, -1.0 / te);
    let c = Vector2::new(0.0, d.torque_per_volt() * p.supply_voltage_v / te);
    let rest = a.lu().solve(&c).unwrap(); // A x* = c, x(t) = e^{At}(x₀ + x*) − x*
    let h = 1e-5;
    let speeds = free_wheel(&d, 1e4, h, 20_000);
    let mut worst = 0.0f64;
    for (k, w) in speeds.iter().enumerate().step_by(100) {
        let t = (k + 1) as f64 * h;
        let exact = ((a * t).exp() * rest - rest).x;
        worst = worst.max((w - exact).abs());
    }
    // Implicit Euler at h = 10 µs against time constants of 0.5 and 16 ms: ≈ h/τ_e of the fast
    // mode's part, well under 0.5 % of the no-load speed.
    assert!(worst < 5e-3 * p.no_load_speed_rad_s, "{worst} rad/s");
    let last = *speeds.last().unwrap();
    assert!(
        (last - p.no_load_speed_rad_s).abs() < 1e-4 * p.no_load_speed_rad_s,
        "{last}"
    );
}

#[test]
fn the_servo_step_response_is_its_closed_form() {
    // A 5 rad/s step through the PI servo (unsaturated: k_p·5 = 1.9 V): state (ω, τ, I),
    // J ω̇ = τ, τ_e τ̇ = K_v(k_p(ω_c − ω) + I) − bω − τ, İ = k_i(ω_c − ω). It settles at ω_c with no
    // error (the integral) with the servo's two poles near 1/(10 ms).
    let d = motor();
    let p = d.params;
    let (j, b, te, kv) = (
        d.inertia(),
        d.emf_damping(),
        p.electrical_time_constant_s,
        d.torque_per_volt(),
    );
    let (kp, ki, wc) = (
        p.servo_gain_v_s_per_rad,
        p.servo_integral_gain_v_per_rad,
        5.0,
    );
    let a = Matrix3::new(
        0.0,
        1.0 / j,
        0.0,
        -(kv * kp + b) / te,
        -1.0 / te,
        kv / te,
        -ki,
        0.0,
        0.0,
    );
    let c = Vector3::new(0.0, kv * kp * wc / te, ki * wc);
    let rest = a.lu().solve(&c).unwrap();
    let h = 1e-5;
    let speeds = free_wheel(&d, wc, h, 30_000);
    let mut worst = 0.0f64;
    let mut crossed = None;
    for (k, w) in speeds.iter().enumerate() {
        let t = (k + 1) as f64 * h;
        if k % 100 == 0 {
            let exact = ((a * t).exp() * rest - rest).x;
            worst = worst.max((w - exact).abs());
        }
        if crossed.is_none() && *w >= (1.0 - (-1.0f64).exp()) * wc {
            crossed = Some(t);
        }
    }
    assert!(worst < 5e-3 * wc, "{worst} rad/s");
    // The final speed is the command.
    let last = *speeds.last().unwrap();
    assert!((last - wc).abs() < 1e-6 * wc, "{last}");
    eprintln!("servo step: 63 % after {:.2} ms", 1e3 * crossed.unwrap());
}

/// A mass m on one patch of stiffness `k` and Kelvin–Voigt damping time `tau` (on the slip, or
/// with `shear` at τ − h on the bristles' shear rate), released at 1 cm/s from rest at zero
/// deflection, at steps of `h`: the deflection along x at every step.
fn damped_ring(
    k: f64,
    tau: f64,
    shear: bool,
    shape: ForceShape,
    limit_n: f64,
    h: f64,
    steps: usize,
) -> Vec<f64> {
    let b = BodyVars {
        first: 0,
        centre: Vector2::zeros(),
    };
    let mut p = Problem::new(3, h, 1e9);
    let (mut v, mut z) = ([0.01, 0.0, 0.0], [0.0; 3]);
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        p.reset(3, h);
        p.body(&b, MASS, INERTIA, v, 0.05);
        let c = p.compliant_contact(
            &b,
            None,
            Vector2::zeros(),
            None,
            &ContactLaw {
                stiffness_n_per_m: k,
                limit_n,
                shape,
                deflection: z,
                renewal: 1.0,
                spin_lever_m: 0.0,
                damping_time_s: tau,
                shear_rate_damper: shear,
            },
        );
        let s = p.solve(&NewtonSettings::default());
        assert!(s.converged, "{s:?}");
        z = p.deflection(c, &s.x).0;
        v = [s.x[0], s.x[1], s.x[2]];
        out.push(z[0]);
    }
    out
}

/// The maxima of a sampled signal: (time of each, by a parabola through the three samples about
/// it; value).
fn peaks(x: &[f64], h: f64) -> Vec<(f64, f64)> {
    (1..x.len() - 1)
        .filter(|&i| x[i] > x[i - 1] && x[i] >= x[i + 1] && x[i] > 0.0)
        .map(|i| {
            let (a, b, c) = (x[i - 1], x[i], x[i + 1]);
            let offset = 0.5 * (a - c) / (a - 2.0 * b + c);
            ((i as f64 + offset) * h, b - 0.25 * (a - c) * offset)
        })
        .collect()
}

#[test]
fn a_mass_on_the_damped_patch_rings_at_the_damped_frequency_with_its_logarithmic_decrement() {
    // The chassis (0.3 kg) across its four patches (4 × 5.6 kN/m): ω_n = √(K/m) = 273 rad/s
    // (43.5 Hz). The default rubber (tan δ 0.2 at 45 Hz) is a damper c = Kτ, τ = 0.2/(2π·45 Hz), so
    // ζ = τω_n/2 = 0.097, ω_d = ω_n√(1 − ζ²), and each peak is e^(−δ) of the one before,
    // δ = 2πζ/√(1 − ζ²) = 0.61. The patch's linear law and the brush curve far below its limit
    // (deflection ≤ 1e-4 of its zone, where its stiffness is K to 2e-4) must both give them.
    let (k, h) = (4.0 * 5.6e3, 1e-6);
    let tau = super::params::ORingParams::default().damping_time_s();
    let wn = (k / MASS).sqrt();
    let zeta = 0.5 * tau * wn;
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let decrement = std::f64::consts::TAU * zeta / (1.0 - zeta * zeta).sqrt();
    assert!((zeta - 0.097).abs() < 0.001, "ζ = {zeta}");
    // Amplitude ≈ v₀/ω_n = 3.7e-5 m; the brush's zone 3L/K at L = 1e4·K·amplitude/3.
    for (shape, limit) in [
        (ForceShape::Huber, 1e3),
        (ForceShape::Brush, 1e4 * 3.7e-5 * k / 3.0),
    ] {
        let x = damped_ring(k, tau, false, shape, limit, h, 100_000);
        let p = peaks(&x, h);
        assert!(p.len() >= 4, "{p:?}");
        for w in p.windows(2).take(3) {
            let (period, ratio) = (w[1].0 - w[0].0, w[0].1 / w[1].1);
            // Backward Euler adds ω²h/2 = 0.04/s to the decay rate ζω_n = 26/s (a 0.15 % error
            // in δ) and shifts the frequency by O((ωh)²): 0.5 % and 1e-4 are their bounds with
            // room for the peak's interpolation.
            assert!(
                (ratio.ln() - decrement).abs() < 5e-3 * decrement,
                "{shape:?}: δ = {} vs {decrement}",
                ratio.ln()
            );
            assert!(
                (std::f64::consts::TAU / period - wd).abs() < 1e-4 * wd,
                "{shape:?}: ω_d = {} vs {wd}",
                std::f64::consts::TAU / period
            );
        }
    }
    // Lossless, it hardly decays (the step's own damping alone: δ = πω_n h = 8.6e-4).
    let x = damped_ring(k, 0.0, false, ForceShape::Huber, 1e3, h, 100_000);
    let p = peaks(&x, h);
    assert!((p[0].1 / p[1].1).ln() < 1e-3, "{p:?}");
}

#[test]
fn with_the_shear_rate_damper_the_ringing_decays_at_the_rubber_s_rate_whatever_the_step() {
    // The chassis on its four patches (ω_n = 273 rad/s, ζ = τω_n/2 = 0.097, δ = 0.61 per period)
    // stepped at 0.05–0.5 ms, ω_n·h = 0.014–0.14. The shear-rate damper is at τ − h
    // (`ContactLaw::step_damping_time`), so backward Euler's own K·h and it add up to the rubber's
    // Kτ and the decrement is the closed form's to O((ω_n·h)²). The default damper at τ on the
    // slip, on top of K·h, adds ω_n·h/2 to ζ: δ 5–70 % too large.
    let k = 4.0 * 5.6e3;
    let tau = super::params::ORingParams::default().damping_time_s();
    let wn = (k / MASS).sqrt();
    let zeta = 0.5 * tau * wn;
    let decrement = std::f64::consts::TAU * zeta / (1.0 - zeta * zeta).sqrt();
    let first_decrement = |shear: bool, h: f64| {
        let n = (0.1 / h) as usize;
        let x = damped_ring(k, tau, shear, ForceShape::Huber, 1e3, h, n);
        let p = peaks(&x, h);
        assert!(p.len() >= 3, "{p:?}");
        (p[0].1 / p[1].1).ln()
    };
    for h in [5e-5, 2.5e-4, 5e-4] {
        let compensated = first_decrement(true, h);
        let euler = first_decrement(false, h);
        let (error, euler_error) = ((compensated - decrement).abs(), (euler - decrement).abs());
        println!(
            "h = {:.2} ms: δ {compensated:.4} (damper at τ − h), {euler:.4} (at τ); closed form \
             {decrement:.4}",
            h * 1e3
        );
        assert!(
            euler_error > 0.5 * std::f64::consts::PI * wn * h,
            "h = {h}: δ {euler} vs {decrement}"
        );
        assert!(
            error < 0.1 * euler_error && error < 0.02 * decrement,
            "h = {h}: δ {compensated} vs {decrement}"
        );
    }
}

#[test]
fn the_force_is_the_spring_at_the_step_s_end_plus_the_damper_on_the_shear_rate() {
    // F = −K(z' + d(z' − z₀)/h), d = τ − h, z' = ρ(z₀ + h·u') the deflection carried. Without
    // rolling (ρ = 1) the shear rate over the step is the slip u', so this is a damper on the slip
    // as well; rolling (ρ = 0.9) the shear rate takes the bristles' renewal off it, d(1 − ρ)z₀/h.
    let (k, h) = (4.0 * 5.6e3, 2.5e-4);
    let tau = super::params::ORingParams::default().damping_time_s();
    let d = tau - h;
    let b = BodyVars {
        first: 0,
        centre: Vector2::zeros(),
    };
    for rho in [1.0, 0.9] {
        let z0 = [2e-5, -1e-5, 0.0];
        let mut p = Problem::new(3, h, 1e9);
        p.body(&b, MASS, INERTIA, [0.01, 0.003, 0.0], 0.05);
        let c = p.compliant_contact(
            &b,
            None,
            Vector2::zeros(),
            None,
            &ContactLaw {
                stiffness_n_per_m: k,
                limit_n: 1e3,
                shape: ForceShape::Huber,
                deflection: z0,
                renewal: rho,
                spin_lever_m: 0.0,
                damping_time_s: tau,
                shear_rate_damper: true,
            },
        );
        let s = p.solve(&NewtonSettings::default());
        let (u, f, z) = (p.slip(c, &s.x), p.force(c, &s.x), p.deflection(c, &s.x).0);
        for i in 0..2 {
            let carried = rho * (z0[i] + h * u[i]);
            assert!((z[i] - carried).abs() < 1e-15, "ρ = {rho}: {z:?}");
            let shear = -k * (carried + d * (carried - z0[i]) / h);
            assert!((f[i] - shear).abs() < 1e-12, "ρ = {rho}: {f} vs {shear}");
        }
    }
}

#[test]
fn the_damped_patch_still_slides_at_exactly_its_limit() {
    // A damper beside the spring must not add to the force once the patch slides: the force law
    // sees the deflection plus τ times its rate and saturates at μN, so a block released at 5 cm/s
    // on a patch of limit L decelerates at exactly L/m after its stick zone is crossed.
    let (k, h, limit) = (5.6e3, 1e-5, 0.05);
    let tau = super::params::ORingParams::default().damping_time_s();
    let b = BodyVars {
        first: 0,
        centre: Vector2::zeros(),
    };
    let mut p = Problem::new(3, h, 1e9);
    let (mut v, mut z) = ([0.05, 0.0, 0.0], [0.0; 3]);
    for step in 0..200 {
        p.reset(3, h);
        p.body(&b, MASS, INERTIA, v, 0.05);
        let c = p.compliant_contact(
            &b,
            None,
            Vector2::zeros(),
            None,
            &ContactLaw {
                stiffness_n_per_m: k,
                limit_n: limit,
                shape: ForceShape::Brush,
                deflection: z,
                renewal: 1.0,
                spin_lever_m: 0.0,
                damping_time_s: tau,
                shear_rate_damper: false,
            },
        );
        let s = p.solve(&NewtonSettings::default());
        assert!(s.converged, "{s:?}");
        let f = p.force(c, &s.x).norm();
        assert!(f <= limit * (1.0 + 1e-12), "step {step}: {f} N");
        if step > 20 {
            // τ·v = 0.71 ms × 5 cm/s = 3.5e-5 m against the zone 3L/K = 2.7e-5 m: sliding from the
            // first steps; then the force is L to rounding and the block slows at L/m.
            assert!((f - limit).abs() < 1e-9 * limit, "step {step}: {f} N");
            assert!(((v[0] - s.x[0]) * MASS / h - limit).abs() < 1e-6 * limit);
        }
        z = p.deflection(c, &s.x).0;
        v = [s.x[0], s.x[1], s.x[2]];
    }
}
