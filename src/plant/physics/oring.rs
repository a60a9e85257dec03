//! The O-ring's contact patch as a mechanical element: how far it twists and shears before it slides,
//! and how stiff it is under load.
//!
//! * Spin lever e: a patch of uniform pressure twisted in place slides everywhere at once, so it
//!   resists with μN times the mean distance of its area from its centre; e is that mean distance
//!   ([`spin_lever`], exact for the rectangle). Translating it resists with μN. The implicit step's
//!   limit surface (|F|/μN)² + (|τ|/(μN·e))² ≤ 1 meets both exactly and is the ellipsoid between.
//! * Tangential stiffness K (brush model): the rubber between the wheel's groove and the ground shears
//!   like a layer of bristles of stiffness G/t per unit area, G the shear modulus, t the layer's depth
//!   (half the cord's cross-section); K = G·A/t for the patch area A ([`tangential_stiffness`]). The
//!   slip stiffness of a rolling patch is then C = K·ℓ, ℓ its half-length, as in a tyre's brush model.
//! * Vertical stiffness: the cord on the flat is a Hertz contact of radii d/2 (cross-section) and the
//!   wheel's radius; linearised at the static load N₀, k = 3N₀/2δ₀ with δ₀ the Hertz approach
//!   ([`vertical_stiffness`]).
//! * G from the hardness: Gent's relation between Shore A hardness and Young's modulus (A. N. Gent,
//!   Rubber Chem. Technol. 31 (1958) 896), E = 0.0981(56 + 7.62336 S) / (0.137505(254 − 2.54 S)) MPa,
//!   and G = E/3 for incompressible rubber ([`shear_modulus_pa`]).
//!
//! Not here: the force law in the step (`implicit::ContactLaw`), or the load sharing (`loads`).

/// Young's modulus of rubber of Shore A hardness `shore_a` (Pa), Gent (1958); valid for about 20–90.
pub fn youngs_modulus_pa(shore_a: f64) -> f64 {
    1e6 * 0.0981 * (56.0 + 7.62336 * shore_a) / (0.137505 * (254.0 - 2.54 * shore_a))
}

/// Shear modulus (Pa): E/3 for incompressible rubber.
pub fn shear_modulus_pa(shore_a: f64) -> f64 {
    youngs_modulus_pa(shore_a) / 3.0
}

/// Mean distance from the centre of a rectangle of half-sides `a`, `b` (m): the spin lever of a
/// uniform-pressure patch. (1/A)∫|r| dA = [2abd + a³ ln((b + d)/a) + b³ ln((a + d)/b)] / (6ab),
/// d = √(a² + b²).
pub fn spin_lever(a: f64, b: f64) -> f64 {
    let d = a.hypot(b);
    (2.0 * a * b * d + a.powi(3) * ((b + d) / a).ln() + b.powi(3) * ((a + d) / b).ln())
        / (6.0 * a * b)
}

/// Tangential stiffness of a patch of `area_m2` (N/m) on a cord of cross-section `cross_section_m`
/// and hardness `shore_a`: K = G·A/t, t = half the cross-section.
pub fn tangential_stiffness(shore_a: f64, cross_section_m: f64, area_m2: f64) -> f64 {
    shear_modulus_pa(shore_a) * area_m2 / (0.5 * cross_section_m)
}

/// Vertical stiffness of the cord under `load_n` (N/m): Hertz's contact of a torus (cross-section
/// radius d/2, wheel radius `wheel_radius_m`) on a rigid flat, with the equivalent radius √(R₁R₂) and
/// E* = 4E/3 (ν = ½), linearised at the load: k = 3N/(2δ), δ = (9N²/(16·R·E*²))^(1/3).
pub fn vertical_stiffness(
    shore_a: f64,
    cross_section_m: f64,
    wheel_radius_m: f64,
    load_n: f64,
) -> f64 {
    let r = (0.5 * cross_section_m * wheel_radius_m).sqrt();
    let e_star = 4.0 * youngs_modulus_pa(shore_a) / 3.0;
    let approach = (9.0 * load_n * load_n / (16.0 * r * e_star * e_star)).cbrt();
    1.5 * load_n / approach
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spin_lever_is_the_mean_distance_over_the_patch() {
        // Against an independent midpoint count over a 600 × 600 grid: error ≈ (cell)² terms.
        for (a, b) in [(0.002, 0.002), (0.002, 0.0005), (0.0013, 0.0035)] {
            let n = 600;
            let mut sum = 0.0;
            for i in 0..n {
                for j in 0..n {
                    let x = -a + (i as f64 + 0.5) * 2.0 * a / n as f64;
                    let y = -b + (j as f64 + 0.5) * 2.0 * b / n as f64;
                    sum += x.hypot(y);
                }
            }
            let counted = sum / (n * n) as f64;
            let e = spin_lever(a, b);
            assert!(
                (e - counted).abs() < 1e-5 * e,
                "{a} × {b}: {e} vs {counted}"
            );
        }
        // The unit square's 0.3826 (a classical figure), scaled to half-sides of 1.
        assert!((spin_lever(1.0, 1.0) - 0.765_196).abs() < 1e-6);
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
        let (s, d, r, n) = (70.0, 1.78e-3, 0.012, 0.74);
        let k = vertical_stiffness(s, d, r, n);
        let approach = |load: f64| 1.5 * load / vertical_stiffness(s, d, r, load);
        let secant = 0.02 * n / (approach(1.01 * n) - approach(0.99 * n));
        assert!((secant - k).abs() < 1e-4 * k, "{secant} vs {k}");
    }
}
