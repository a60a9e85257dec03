//! The controllability results of §4.4–4.5: Corollaries 1–3.
//!
//! The time-scaled shape system (14) on `z = (x_R, y_R, θ_R, s)` has fields
//! `f_β = (F·x'_P(s); 1)` and `f_α = (g; 0)`. Its Lie brackets are taken by central differences of the
//! fields (the fields are smooth inside a path segment), nested for `[f_β, [f_β, f_α]]`.
//!
//! Not here: the control law that uses these facts (`control`).

use nalgebra::{Matrix4, Vector3, Vector4};

use super::geometry::Pose2;
use super::kinematics::Kinematics;
use super::path::Path;

/// The two fields of eq. (14) for one robot and a path given as `s ↦ (x_P(s), x'_P(s))`.
pub(crate) struct ShapeSystem<'a> {
    pub(crate) kinematics: &'a Kinematics,
    pub(crate) paper_at: Box<dyn Fn(f64) -> (Pose2, Vector3<f64>) + 'a>,
}

fn shape_of(z: &Vector4<f64>) -> Pose2 {
    Pose2::new(z[0], z[1], z[2])
}

impl<'a> ShapeSystem<'a> {
    /// The system along a scenario path.
    pub(crate) fn along(kinematics: &'a Kinematics, path: &'a Path) -> Self {
        Self {
            kinematics,
            paper_at: Box::new(move |s| path.paper_pose_and_tangent(s)),
        }
    }

    /// The system along a path with a constant tangent `x'_P` (world frame) from heading `theta0`:
    /// the sheet translates and turns at once, as in the generic case of Corollary 3.
    #[cfg(test)]
    pub(crate) fn with_constant_tangent(
        kinematics: &'a Kinematics,
        theta0: f64,
        tangent: Vector3<f64>,
    ) -> Self {
        Self {
            kinematics,
            paper_at: Box::new(move |s| {
                (
                    Pose2::new(tangent.x * s, tangent.y * s, theta0 + tangent.z * s),
                    tangent,
                )
            }),
        }
    }

    /// `f_β(z) = (F·x'_P(s); 1)`.
    pub(crate) fn f_beta(&self, z: &Vector4<f64>) -> Vector4<f64> {
        let (paper, tangent) = (self.paper_at)(z[3]);
        let (f, _) = self.kinematics.shape_fields(paper.theta, &shape_of(z));
        let d = f * tangent;
        Vector4::new(d.x, d.y, d.z, 1.0)
    }

    /// `f_α(z) = (g; 0)`.
    pub(crate) fn f_alpha(&self, z: &Vector4<f64>) -> Vector4<f64> {
        let (paper, _) = (self.paper_at)(z[3]);
        let (_, g) = self.kinematics.shape_fields(paper.theta, &shape_of(z));
        Vector4::new(g.x, g.y, g.z, 0.0)
    }

    /// The matrix whose columns are `f_β, f_α, [f_β, f_α], [f_β, [f_β, f_α]]` at z.
    pub(crate) fn bracket_matrix(&self, z: &Vector4<f64>) -> Matrix4<f64> {
        self.bracket_matrix_with_steps(z, 1e-4, 1e-3)
    }

    /// The smallest singular value of `bracket_matrix` with unit columns, and a bound on its
    /// finite-difference error (the change when both steps double). Rank 4 is shown when the first
    /// stands well above the second.
    pub(crate) fn rank_margin(&self, z: &Vector4<f64>) -> (f64, f64) {
        // Columns scaled to unit length (scaling does not change the rank); by Weyl's inequality σ_min moves
        // by at most the spectral norm, hence at most the Frobenius norm, of the perturbation.
        let mut m = self.bracket_matrix(z);
        let mut m2 = self.bracket_matrix_with_steps(z, 2e-4, 2e-3);
        for j in 0..4 {
            let n = m.column(j).norm();
            if n > 0.0 {
                m.column_mut(j).scale_mut(1.0 / n);
                m2.column_mut(j).scale_mut(1.0 / n);
            }
        }
        (m.svd(false, false).singular_values.min(), (m - m2).norm())
    }

    fn bracket_matrix_with_steps(&self, z: &Vector4<f64>, inner: f64, outer: f64) -> Matrix4<f64> {
        let fb = |z: &Vector4<f64>| self.f_beta(z);
        let fa = |z: &Vector4<f64>| self.f_alpha(z);
        // Steps are lengths along the field's direction (see `lie_bracket`). Measured on random states:
        // inner steps of 1e-4 and outer of 1e-3 agree with smaller ones to ~1e-9 in σ_min; an inner step
        // of 1e-6 loses three digits to rounding once differenced again.
        let b1 = |z: &Vector4<f64>| lie_bracket(&fb, &fa, z, inner);
        let b2 = lie_bracket(&fb, &b1, z, outer);
        Matrix4::from_columns(&[fb(z), fa(z), b1(z), b2])
    }

    /// Corollary 1: the residual of the best α in `0 = F·ẋ_P + g·α` (eq. 10) for a given ẋ_P.
    /// Positive for every ẋ_P ≠ 0 means no α cancels the drift, so M_sa is not STLC.
    #[cfg(test)]
    pub(crate) fn drift_residual(&self, z: &Vector4<f64>, xdot_p: &Vector3<f64>) -> f64 {
        let (paper, _) = (self.paper_at)(z[3]);
        let (f, g) = self.kinematics.shape_fields(paper.theta, &shape_of(z));
        let drift = f * xdot_p;
        let alpha = -drift.dot(&g) / g.dot(&g);
        (drift + g * alpha).norm()
    }
}

/// `[f, g](z) = Dg(z)·f(z) − Df(z)·g(z)` by central differences. `h` is the length of the step
/// taken along each direction, so fields of very different magnitude are differenced alike.
pub(crate) fn lie_bracket<F, G>(f: &F, g: &G, z: &Vector4<f64>, h: f64) -> Vector4<f64>
where
    F: Fn(&Vector4<f64>) -> Vector4<f64>,
    G: Fn(&Vector4<f64>) -> Vector4<f64>,
{
    directional(g, z, &f(z), h) - directional(f, z, &g(z), h)
}

/// `Df(z)·v` by a central difference along v with a step of length h.
fn directional<F: Fn(&Vector4<f64>) -> Vector4<f64>>(
    f: &F,
    z: &Vector4<f64>,
    v: &Vector4<f64>,
    h: f64,
) -> Vector4<f64> {
    let n = v.norm();
    if n == 0.0 {
        return Vector4::zeros();
    }
    let e = h / n;
    (f(&(z + v * e)) - f(&(z - v * e))) / (2.0 * e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::geometry::RobotGeometry;
    use crate::model::path::PathSegment;
    use nalgebra::Vector2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn kin() -> Kinematics {
        Kinematics::new(RobotGeometry {
            a: 0.03,
            b: 0.03,
            c: 0.012,
            ..RobotGeometry::default()
        })
    }

    fn hexagon() -> Path {
        Path::hexagon(
            Pose2::new(0.0, 0.0, 0.0),
            0.56,
            60f64.to_radians(),
            0.0,
            Vector2::new(-0.1, 0.0),
            0.01,
            0.1,
        )
        .unwrap()
    }

    fn random_shape(rng: &mut ChaCha8Rng, s: f64) -> Vector4<f64> {
        Vector4::new(
            rng.random_range(-0.15..0.15),
            rng.random_range(-0.15..0.15),
            rng.random_range(-3.1..3.1),
            s,
        )
    }

    /// A random s strictly inside a segment of the given kind, so the fields are smooth around it.
    fn interior_s(p: &Path, rng: &mut ChaCha8Rng, turn: bool) -> f64 {
        let idx: Vec<usize> = (0..p.segments().len())
            .filter(|&i| matches!(p.segments()[i], PathSegment::Turn { .. }) == turn)
            .collect();
        let i = idx[rng.random_range(0..idx.len())];
        let (s0, s1) = (p.s_breaks()[i], p.s_breaks()[i + 1]);
        s0 + (s1 - s0) * rng.random_range(0.2..0.8)
    }

    fn singular_values(m: &Matrix4<f64>) -> Vector4<f64> {
        m.svd(false, false).singular_values
    }

    #[test]
    fn corollary_3_generic_tangent_gives_rank_4() {
        // MODEL.md §2: random states, a generic x'_P (translating and turning at once), a=b=0.03, c=0.012.
        let k = kin();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut dets = Vec::new();
        for _ in 0..200 {
            // The sheet must turn (see `pure_translation_leaves_rank_3`): |θ'| ≥ 0.2 keeps the draws away
            // from the rank-3 set of pure translations.
            let turn = rng.random_range(0.2..1.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let t = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                turn,
            );
            let sys = ShapeSystem::with_constant_tangent(&k, rng.random_range(-3.0..3.0), t);
            let s = rng.random_range(-1.0..1.0);
            let z = random_shape(&mut rng, s);
            let m = sys.bracket_matrix(&z);
            let (sv_min, noise) = sys.rank_margin(&z);
            assert!(
                sv_min > 10.0 * noise,
                "rank < 4 at {z} with x'_P = {t}: σ_min {sv_min:e}, noise {noise:e}"
            );
            dets.push(m.determinant().abs());
        }
        dets.sort_by(f64::total_cmp);
        let (min, median, max) = (dets[0], dets[100], dets[199]);
        eprintln!(
            "Corollary 3: |det| over 200 random states in [{min:.2e}, {max:.2e}], median {median:.2e}"
        );
        // MODEL.md §2: "determinant of order 1e-6–1e-4" for a = b = 0.03, c = 0.012; that is where
        // the bulk lies, the draws nearest a pure translation going lower.
        assert!((1e-6..1e-4).contains(&median), "median |det| {median:e}");
        assert!(max < 1e-3, "largest |det| {max:e}");
    }

    #[test]
    fn the_bracket_of_linear_fields_is_their_matrices_commutator() {
        // f = A·z, g = B·z: Dg·f − Df·g = (B·A − A·B)·z, which central differences give to rounding;
        // and f = (sin z₂, 0, 0, 0), g = e₂: [f, g] = −Df·e₂ = (−cos z₂, 0, 0, 0), to O(h²).
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..50 {
            let a = Matrix4::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let b = Matrix4::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let z = Vector4::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let got = lie_bracket(
                &|z: &Vector4<f64>| a * z,
                &|z: &Vector4<f64>| b * z,
                &z,
                1e-4,
            );
            let want = (b * a - a * b) * z;
            assert!(
                (got - want).norm() < 1e-9 * (1.0 + want.norm()),
                "{got} vs {want}"
            );
        }
        let f = |z: &Vector4<f64>| Vector4::new(z[1].sin(), 0.0, 0.0, 0.0);
        let g = |_: &Vector4<f64>| Vector4::new(0.0, 1.0, 0.0, 0.0);
        let z = Vector4::new(0.3, 0.7, -0.2, 0.1);
        let got = lie_bracket(&f, &g, &z, 1e-4);
        assert!(
            (got - Vector4::new(-(0.7f64).cos(), 0.0, 0.0, 0.0)).norm() < 1e-8,
            "{got}"
        );
    }

    #[test]
    fn corollary_3_holds_on_the_hexagon_turns() {
        let k = kin();
        let p = hexagon();
        let sys = ShapeSystem::along(&k, &p);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..200 {
            let s = interior_s(&p, &mut rng, true);
            let z = random_shape(&mut rng, s);
            let (sv_min, noise) = sys.rank_margin(&z);
            assert!(
                sv_min > 10.0 * noise,
                "rank < 4 at {z}: σ_min {sv_min:e}, noise {noise:e}"
            );
        }
    }

    #[test]
    fn pure_translation_leaves_rank_3() {
        // While the sheet only translates, F·x'_P depends on θ_R alone (the sheet's motion does not care
        // where the robot stands on it), so every bracket lies in the (x_R, y_R) plane beside f_β: rank 3.
        // Corollary 3's "for all x'_P ≠ 0" therefore needs x'_P to turn the sheet; found by this harness.
        let k = kin();
        let p = hexagon();
        let sys = ShapeSystem::along(&k, &p);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..100 {
            let s = interior_s(&p, &mut rng, false);
            let z = random_shape(&mut rng, s);
            let (sv_min, noise) = sys.rank_margin(&z);
            let sv = singular_values(&sys.bracket_matrix(&z));
            assert!(sv[2] > 1e-6 * sv[0], "rank < 3 at {z}: {sv}");
            assert!(
                sv_min < 10.0 * noise + 1e-12,
                "rank 4 on a translation at {z}: σ_min {sv_min:e}, noise {noise:e}"
            );
        }
    }

    #[test]
    fn bracket_is_stable_under_the_step_size() {
        let k = kin();
        let sys = ShapeSystem::with_constant_tangent(&k, 0.2, Vector3::new(0.3, -0.2, 0.5));
        let z = Vector4::new(-0.1, 0.02, 0.4, 0.3);
        let fb = |z: &Vector4<f64>| sys.f_beta(z);
        let fa = |z: &Vector4<f64>| sys.f_alpha(z);
        let a = lie_bracket(&fb, &fa, &z, 1e-5);
        let b = lie_bracket(&fb, &fa, &z, 1e-6);
        // Truncation falls as h²: 1e-10 relative at h = 1e-5.
        assert!((a - b).norm() < 1e-7 * (1.0 + a.norm()), "{a} vs {b}");
    }

    #[test]
    fn corollary_1_no_alpha_cancels_the_drift() {
        let k = kin();
        let p = hexagon();
        let sys = ShapeSystem::along(&k, &p);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..500 {
            let s = rng.random_range(0.0..1.0);
            let z = random_shape(&mut rng, s);
            let v = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let v = v / v.norm();
            assert!(
                sys.drift_residual(&z, &v) > 1e-6,
                "a unit ẋ_P was cancelled at {z}"
            );
        }
    }

    #[test]
    fn corollary_2_only_zero_beta_stops_the_time_scaled_system() {
        // 0 = f_β β⁰ + f_α α⁰ (eq. 13): [f_β f_α] has rank 2, so only β⁰ = α⁰ = 0 solves it.
        let k = kin();
        let p = hexagon();
        let sys = ShapeSystem::along(&k, &p);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..200 {
            let s = rng.random_range(0.0..1.0);
            let z = random_shape(&mut rng, s);
            let m = nalgebra::Matrix4x2::from_columns(&[sys.f_beta(&z), sys.f_alpha(&z)]);
            let sv = m.svd(false, false).singular_values;
            assert!(sv.min() > 1e-4, "rank < 2 at {z}: {sv}");
        }
    }
}
