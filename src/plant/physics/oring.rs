//! The O-ring's contact patch as a mechanical element: its size under load, how far it twists and
//! shears before it slides, and how stiff it is under load.
//!
//! * The patch ([`hertz_patch`]): the cord on a flat is a Hertz contact of two principal radii, the
//!   wheel's radius along the rolling direction and half the cord's cross-section across it. The patch
//!   is an ellipse of semi-axes a (along the rolling direction, the larger one for a wheel larger than
//!   its cord) and b, under the ellipsoidal pressure p₀√(1 − x²/a² − y²/b²). With the gap
//!   A x² + B y² (A = 1/2R_roll, B = 1/2R_cross), the eccentricity ε = √(1 − b²/a²) solves
//!   B/A = [E(ε)/(1 − ε²) − K(ε)] / [K(ε) − E(ε)], and then
//!   a³ = 3N(K − E)/(2π E* A ε²), approach δ = p₀ b K(ε)/E*, p₀ = 3N/(2πab), with K, E the complete
//!   elliptic integrals and E* = E/(1 − ν²) = 4E/3 (ν = ½, the flat rigid); K. L. Johnson, *Contact
//!   Mechanics* (Cambridge 1985), §3.7 (the ellipsoidal pressure) and §4.2. ε depends on the radii
//!   only, so a, b ∝ N^(1/3) and δ ∝ N^(2/3) (`HertzPatch::at_load`).
//! * Spin lever e: a patch twisted in place slides everywhere at once, so it resists with
//!   μ∫p·|r| dA = μN·e. For the Hertz pressure, in the coordinates x = aρ cos φ, y = bρ sin φ,
//!   ∫p|r| dA = p₀ab·∫₀¹ρ²√(1 − ρ²)dρ·∫₀^2π √(a²cos²φ + b²sin²φ) dφ = p₀ab·(π/16)·4aE(ε), so
//!   e = (3/8)·a·E(ε); 3π/16·a for a circle (`HertzPatch::spin_lever_m`). Translating it resists
//!   with μN. The implicit step's limit surface (|F|/μN)² + (|τ|/(μN·e))² ≤ 1 meets both exactly and
//!   is the ellipsoid between.
//! * Tangential stiffness K: the patch (b ≈ 0.25 mm at the default load) is small beside the cord's
//!   half-section (0.89 mm), so the rubber under it shears as an elastic half-space, not as a thin
//!   layer: Mindlin's stiffness of a stuck Hertz contact, K = 8G*a, G* = G/(2 − ν) (R. D. Mindlin,
//!   J. Appl. Mech. 16 (1949) 259; Johnson §7.2), with a = √(ab) for the ellipse (an approximation:
//!   the exact elliptical compliance carries factors of the ellipticity not modelled here)
//!   (`tangential_stiffness`). The brush model spreads K over the patch as bristles: the slip
//!   stiffness of a rolling patch is C = K·a, a its half-length, and the bristles are renewed over a
//!   as it rolls. (A bristle layer as deep as half the cord, K = G·πab/(d/2), would be 2.6 times
//!   softer.)
//! * Vertical stiffness: the slope of the Hertz load–approach law at the load, k = 3N/(2δ)
//!   ([`HertzPatch::vertical_stiffness_n_per_m`]).
//! * G from the hardness: Gent's relation between Shore A hardness and Young's modulus (A. N. Gent,
//!   Rubber Chem. Technol. 31 (1958) 896), E = 0.0981(56 + 7.62336 S) / (0.137505(254 − 2.54 S)) MPa,
//!   and G = E/3 for incompressible rubber (`shear_modulus_pa`).
//!
//! * Rubber damping: the chassis rings on the tangential compliance of its four patches after every
//!   command change. Across the wheels nothing else holds it, so its mode is the chassis mass on
//!   ΣK: ω_n = √(4K/m) = 273 rad/s, 43.5 Hz for K = 5.6 kN/m and m = 0.3 kg (along the wheels the
//!   patches are in series with the rims, whose reflected inertia J/r² = 0.7 kg and servo damp it;
//!   45 Hz is measured there, `examples/ringing.rs`). The vertical springs (5.4 kN/m) carry no
//!   dynamics here (the loads are recomputed from the geometry every step), and the servo's poles
//!   are at 1/(10 ms), critically damped. A lossless brush leaves that mode to the bristles'
//!   renewal (rolling at V over the half-length a: a decay rate of about V/2a = 4/s, ζ ≈ 0.016)
//!   and to backward Euler's ω²h/2, so the ringing lasted longer the shorter the step and ∫|slip| dt
//!   did not converge. Rubber is not lossless: nitrile's tan δ is 0.1–0.3 at 10–100 Hz
//!   (`ORingParams::loss_factor`). The patch carries it as a Kelvin–Voigt damper c = K·tan δ/ω₀
//!   beside K, matched at ω₀ = 2π·45 Hz (τ = c/K = 0.71 ms): ζ = τω_n/2 = 0.097, a logarithmic
//!   decrement of 0.61 per period (`patch_tests`). In the step the force law sees the deflection
//!   at the step's end plus τ times the patch's slip (`implicit::ContactLaw::damping_time_s`), so
//!   a sliding patch still pulls with exactly μN; backward Euler's spring at the step's end is the
//!   spring at its start plus a damper K·h, which comes on top (18 % of ζ at 0.25 ms). With
//!   `ORingParams::damper` = `shear_rate` the force law sees instead τ − h times the bristles'
//!   shear rate over the step (`implicit::ContactLaw::step_damping_time`): the step's damping is
//!   then the rubber's whatever h (up to τ), and a steadily rolling patch, whose shear rate is
//!   zero, creeps as the lossless brush does at any step.
//!
//! Not here: the force law in the step (`implicit::ContactLaw`), or the load sharing (`loads`).

use std::f64::consts::PI;

/// Young's modulus of rubber of Shore A hardness `shore_a` (Pa), Gent (1958); valid for about 20–90.
pub(crate) fn youngs_modulus_pa(shore_a: f64) -> f64 {
    1e6 * 0.0981 * (56.0 + 7.62336 * shore_a) / (0.137505 * (254.0 - 2.54 * shore_a))
}

/// Shear modulus (Pa): E/3 for incompressible rubber.
pub(crate) fn shear_modulus_pa(shore_a: f64) -> f64 {
    youngs_modulus_pa(shore_a) / 3.0
}

/// Complete elliptic integrals (K(ε), E(ε)) of the first and second kind for modulus `e` (0 ≤ ε < 1),
/// by the arithmetic–geometric mean (Abramowitz & Stegun 17.6): exact to rounding.
pub(crate) fn elliptic_k_e(e: f64) -> (f64, f64) {
    let (mut a, mut b, mut c) = (1.0f64, (1.0 - e * e).sqrt(), e);
    let mut sum = 0.5 * c * c;
    let mut weight = 0.5;
    for _ in 0..40 {
        if c.abs() <= f64::EPSILON * a {
            break;
        }
        let (an, bn) = (0.5 * (a + b), (a * b).sqrt());
        c = 0.5 * (a - b);
        a = an;
        b = bn;
        weight *= 2.0;
        sum += weight * c * c;
    }
    let k = PI / (2.0 * a);
    (k, k * (1.0 - sum))
}

/// The Hertz contact patch of an O-ring on a rigid flat under one load (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HertzPatch {
    /// Normal load (N).
    pub load_n: f64,
    /// Semi-axis along the rolling direction (m).
    pub half_length_m: f64,
    /// Semi-axis across the rolling direction, along the axle (m).
    pub half_width_m: f64,
    /// Eccentricity ε = √(1 − (minor/major)²) (dimensionless).
    pub eccentricity: f64,
    /// Approach of the wheel's centre towards the flat (m).
    pub approach_m: f64,
    /// E(ε), the complete elliptic integral of the second kind at the eccentricity (kept for the
    /// spin lever, which every step reads; the same under every load).
    pub elliptic_e: f64,
}

/// Hertz's solution for an O-ring of `cross_section_m` (cord diameter) on a wheel of outer radius
/// `wheel_radius_m`, rubber of `shore_a` hardness, on a rigid flat under `load_n` > 0.
pub fn hertz_patch(
    shore_a: f64,
    cross_section_m: f64,
    wheel_radius_m: f64,
    load_n: f64,
) -> HertzPatch {
    let e_star = 4.0 * youngs_modulus_pa(shore_a) / 3.0;
    let (a_roll, b_cross) = (0.5 / wheel_radius_m, 1.0 / cross_section_m);
    // The major axis lies along the smaller curvature.
    let (small, large) = if a_roll <= b_cross {
        (a_roll, b_cross)
    } else {
        (b_cross, a_roll)
    };
    let ratio = large / small;
    let (ecc, major, minor, approach);
    if ratio <= 1.0 + 1e-12 {
        // A circle of radius a = (3NR/4E*)^(1/3), R = 1/2A (Johnson §4.2).
        let radius = 0.5 / small;
        let a = (3.0 * load_n * radius / (4.0 * e_star)).cbrt();
        (ecc, major, minor, approach) = (0.0, a, a, a * a / radius);
    } else {
        // The curvature ratio grows monotonically with ε² from 1 at 0: bisect on ε².
        let curvature_ratio = |m: f64| {
            let (k, e) = elliptic_k_e(m.sqrt());
            (e / (1.0 - m) - k) / (k - e)
        };
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid == lo || mid == hi {
                break;
            }
            if curvature_ratio(mid) < ratio {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let m = 0.5 * (lo + hi);
        let (k, e) = elliptic_k_e(m.sqrt());
        let a = (3.0 * load_n * (k - e) / (2.0 * PI * e_star * small * m)).cbrt();
        let b = a * (1.0 - m).sqrt();
        let p0 = 3.0 * load_n / (2.0 * PI * a * b);
        (ecc, major, minor, approach) = (m.sqrt(), a, b, p0 * b * k / e_star);
    }
    let (half_length_m, half_width_m) = if a_roll <= b_cross {
        (major, minor)
    } else {
        (minor, major)
    };
    HertzPatch {
        load_n,
        half_length_m,
        half_width_m,
        eccentricity: ecc,
        approach_m: approach,
        elliptic_e: elliptic_k_e(ecc).1,
    }
}

impl HertzPatch {
    /// The same contact under `load_n` (N): the semi-axes scale as N^(1/3), the approach as N^(2/3).
    pub(crate) fn at_load(&self, load_n: f64) -> HertzPatch {
        let s = (load_n / self.load_n).cbrt();
        HertzPatch {
            load_n,
            half_length_m: s * self.half_length_m,
            half_width_m: s * self.half_width_m,
            eccentricity: self.eccentricity,
            approach_m: s * s * self.approach_m,
            elliptic_e: self.elliptic_e,
        }
    }

    /// Semi-major axis (m).
    pub(crate) fn semi_major_m(&self) -> f64 {
        self.half_length_m.max(self.half_width_m)
    }

    /// Spin lever e = (3/8)·a·E(ε) (m): the twisting moment of the fully sliding patch per unit of μN.
    pub(crate) fn spin_lever_m(&self) -> f64 {
        0.375 * self.semi_major_m() * self.elliptic_e
    }

    /// Vertical stiffness k = dN/dδ = 3N/(2δ) (N/m) at this load.
    pub fn vertical_stiffness_n_per_m(&self) -> f64 {
        1.5 * self.load_n / self.approach_m
    }
}

/// Tangential stiffness of the Hertz `patch` (N/m) in rubber of `shore_a` hardness on a rigid flat:
/// Mindlin's initial stiffness of a stuck circular contact, K = 8G*a with G* = G/(2 − ν) = 2G/3
/// (ν = ½), taken at the ellipse's equivalent radius √(ab).
pub(crate) fn tangential_stiffness(shore_a: f64, patch: &HertzPatch) -> f64 {
    8.0 * (2.0 / 3.0)
        * shear_modulus_pa(shore_a)
        * (patch.half_length_m * patch.half_width_m).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHORE: f64 = 70.0;
    const CORD: f64 = 1.78e-3;
    const WHEEL: f64 = 0.012;
    const LOAD: f64 = 0.3 * 9.81 / 4.0;

    #[test]
    fn the_elliptic_integrals_match_their_tabulated_values() {
        // Abramowitz & Stegun table 17.1, modulus sin 60° (m = 0.75): K = 2.156515648,
        // E = 1.211056028; and K = E = π/2 at 0.
        let (k, e) = elliptic_k_e(0.75f64.sqrt());
        assert!((k - 2.156_515_648).abs() < 1e-9 && (e - 1.211_056_028).abs() < 1e-9);
        let (k, e) = elliptic_k_e(0.0);
        assert!((k - PI / 2.0).abs() < 1e-15 && (e - PI / 2.0).abs() < 1e-15);
    }

    #[test]
    fn a_round_cord_on_a_round_wheel_gives_the_circle_of_hertz() {
        // A cord of radius r on a wheel of radius r meets the flat as a ball of radius r:
        // a = (3Nr/4E*)^(1/3), δ = a²/r.
        let r = 0.004;
        let p = hertz_patch(SHORE, 2.0 * r, r, LOAD);
        let e_star = 4.0 * youngs_modulus_pa(SHORE) / 3.0;
        let a = (3.0 * LOAD * r / (4.0 * e_star)).cbrt();
        assert_eq!(p.half_length_m, p.half_width_m);
        assert!((p.half_length_m - a).abs() < 1e-12 * a, "{p:?} vs {a}");
        assert!((p.approach_m - a * a / r).abs() < 1e-12 * p.approach_m);
        assert!((p.spin_lever_m() - 3.0 * PI / 16.0 * a).abs() < 1e-12 * a);
        // A nearly round pair joins the circle continuously (ε small, K − E ≈ πε²/4).
        let q = hertz_patch(SHORE, 2.0 * r, 1.0001 * r, LOAD);
        assert!((q.semi_major_m() - a).abs() < 1e-3 * a, "{q:?}");
    }

    #[test]
    fn the_o_ring_patch_meets_hamrock_and_brewe() {
        // Hamrock & Brewe's fits (J. Lubr. Technol. 105 (1983) 171), quoted good to 3 %: with
        // α = R_roll/R_cross, a/b = α^(2/π), ℰ = 1 + (π/2 − 1)/α, ℱ = π/2 + (π/2 − 1) ln α,
        // 1/R' = 1/R_roll + 1/R_cross, E' = 2E* and D_y = 2(6 (a/b)² ℰ N R'/(π E'))^(1/3).
        let p = hertz_patch(SHORE, CORD, WHEEL, LOAD);
        let (r_roll, r_cross) = (WHEEL, CORD / 2.0);
        let alpha = r_roll / r_cross;
        let k = alpha.powf(2.0 / PI);
        let ell = 1.0 + (PI / 2.0 - 1.0) / alpha;
        let first = PI / 2.0 + (PI / 2.0 - 1.0) * alpha.ln();
        let r_eq = 1.0 / (1.0 / r_roll + 1.0 / r_cross);
        let e_prime = 2.0 * 4.0 * youngs_modulus_pa(SHORE) / 3.0;
        let a = (6.0 * k * k * ell * LOAD * r_eq / (PI * e_prime)).cbrt();
        let b = (6.0 * ell * LOAD * r_eq / (PI * k * e_prime)).cbrt();
        let delta = first * (4.5 / (ell * r_eq) * (LOAD / (PI * k * e_prime)).powi(2)).cbrt();
        for (got, fit) in [
            (p.half_length_m, a),
            (p.half_width_m, b),
            (p.approach_m, delta),
        ] {
            assert!((got - fit).abs() < 0.03 * fit, "{got} vs {fit} ({p:?})");
        }
    }

    #[test]
    fn the_spin_lever_is_the_pressure_weighted_mean_distance() {
        // Against a midpoint count of ∫p|r| dA / ∫p dA over a grid on the ellipse, for the O-ring's
        // patch and for a rounder one; the grid's error is ≈(cell/a)^(3/2) at the rim.
        for (cord, wheel) in [(CORD, WHEEL), (4e-3, 5e-3)] {
            let p = hertz_patch(SHORE, cord, wheel, LOAD);
            let (a, b) = (p.half_length_m, p.half_width_m);
            let n = 1200;
            let (mut moment, mut load) = (0.0, 0.0);
            for i in 0..n {
                for j in 0..n {
                    let x = -a + (i as f64 + 0.5) * 2.0 * a / n as f64;
                    let y = -b + (j as f64 + 0.5) * 2.0 * b / n as f64;
                    let q = 1.0 - (x / a).powi(2) - (y / b).powi(2);
                    if q > 0.0 {
                        moment += q.sqrt() * x.hypot(y);
                        load += q.sqrt();
                    }
                }
            }
            let counted = moment / load;
            let e = p.spin_lever_m();
            assert!((e - counted).abs() < 1e-4 * e, "{e} vs {counted}");
        }
    }

    #[test]
    fn the_patch_grows_as_the_cube_root_of_the_load() {
        let p = hertz_patch(SHORE, CORD, WHEEL, LOAD);
        let q = hertz_patch(SHORE, CORD, WHEEL, 2.0 * LOAD);
        let scaled = p.at_load(2.0 * LOAD);
        for (x, y) in [
            (q.half_length_m, scaled.half_length_m),
            (q.half_width_m, scaled.half_width_m),
            (q.approach_m, scaled.approach_m),
        ] {
            assert!((x - y).abs() < 1e-9 * x, "{q:?} vs {scaled:?}");
        }
        // The kept E(ε) is the one of the eccentricity, under any load and for the circle.
        let circle = hertz_patch(SHORE, CORD, 0.5 * CORD, LOAD);
        for patch in [p, q, scaled, circle.at_load(0.3 * LOAD)] {
            assert_eq!(
                patch.elliptic_e.to_bits(),
                elliptic_k_e(patch.eccentricity).1.to_bits()
            );
        }
        assert_eq!(circle.eccentricity, 0.0);
    }

    #[test]
    fn the_tangential_stiffness_is_mindlins_for_a_circle() {
        // A round patch: K = 8aG/(2 − ν) with ν = ½; and K ∝ √(ab) ∝ N^(1/3) on the ellipse.
        let r = 0.004;
        let p = hertz_patch(SHORE, 2.0 * r, r, LOAD);
        let k = tangential_stiffness(SHORE, &p);
        let mindlin = 8.0 * p.half_length_m * shear_modulus_pa(SHORE) / 1.5;
        assert!((k - mindlin).abs() < 1e-12 * k, "{k} vs {mindlin}");
        let q = hertz_patch(SHORE, CORD, WHEEL, LOAD);
        let ratio =
            tangential_stiffness(SHORE, &q.at_load(8.0 * LOAD)) / tangential_stiffness(SHORE, &q);
        assert!((ratio - 2.0).abs() < 1e-12, "{ratio}");
    }

    #[test]
    fn gent_gives_the_modulus_quoted_for_o_ring_rubber() {
        // Shore A 70 nitrile, the standard O-ring compound, is quoted at E ≈ 5.5 MPa; Gent's fit
        // rises steeply towards its pole at 100.
        let e = youngs_modulus_pa(70.0);
        assert!((e - 5.5e6).abs() < 0.05 * 5.5e6, "{e} Pa");
        assert!(youngs_modulus_pa(60.0) < e && e < youngs_modulus_pa(80.0));
    }

    #[test]
    fn the_vertical_stiffness_is_the_slope_of_hertz() {
        // N ∝ δ^(3/2): the secant slope over ±1 % of the load matches the linearisation to 1e-4.
        let p = hertz_patch(SHORE, CORD, WHEEL, LOAD);
        let k = p.vertical_stiffness_n_per_m();
        let approach = |load: f64| hertz_patch(SHORE, CORD, WHEEL, load).approach_m;
        let secant = 0.02 * LOAD / (approach(1.01 * LOAD) - approach(0.99 * LOAD));
        assert!((secant - k).abs() < 1e-4 * k, "{secant} vs {k}");
    }
}
