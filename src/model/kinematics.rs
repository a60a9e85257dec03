//! Wheel-level no-slip kinematics and the matrices of eq. (3)–(9).
//!
//! Everything is built from the rolling constraint of each wheel (MODEL.md §2), never typed in as a
//! matrix: a wheel's contact point moves relative to the surface under it at `c·ω_i` along the robot's
//! heading and not at all sideways. Feet roll on the desk, hands on the paper.
//!
//! Not here: where the wheels may stand (`region`), or what the robot should do (`control`).

use nalgebra::{
    Matrix2, Matrix3, Matrix3x4, Matrix4, Matrix4x3, Matrix6x4, Vector2, Vector3, Vector4, Vector6,
};

use super::geometry::{cross_z, rot, Heading, Pose2, RobotGeometry};

/// The null vector of B (MODEL.md §2): all wheels at one speed move the robot along its heading and leave
/// the paper still. α = n_B · ω (eq. 5).
pub(crate) const N_B: [f64; 4] = [1.0, 1.0, 1.0, 1.0];

/// Twist `(v_x, v_y, Ω)` in the robot frame that satisfies the rolling constraints of two wheels in the
/// least-squares sense (exactly, for the nominal layout, where the constraints are consistent).
fn twist_from_wheels(positions: [Vector2<f64>; 2], rim_speeds: [f64; 2]) -> Vector3<f64> {
    // Each wheel: chassis velocity at the contact point = (rim speed, 0) relative to the surface.
    let mut j = nalgebra::Matrix4x3::<f64>::zeros();
    let mut r = Vector4::<f64>::zeros();
    for (k, (p, v)) in positions.iter().zip(rim_speeds).enumerate() {
        j.set_row(2 * k, &nalgebra::RowVector3::new(1.0, 0.0, -p.y));
        j.set_row(2 * k + 1, &nalgebra::RowVector3::new(0.0, 1.0, p.x));
        r[2 * k] = v;
    }
    let jt = j.transpose();
    let normal = jt * j;
    // The two lateral rows are identical (both wheels on one axle), so J has rank 3 while the wheels
    // are apart (b > 0): the normal matrix is invertible.
    normal
        .try_inverse()
        .expect("wheels on one axle at distinct y give rank 3")
        * (jt * r)
}

/// The no-slip kinematic model of the nominal robot.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    geometry: RobotGeometry,
    /// Robot twist over the desk per unit wheel speed, robot frame (columns: wheels 1..4; only the
    /// feet's are non-zero), from the feet's rolling constraints (`twist_from_wheels`).
    foot_map: Matrix3x4<f64>,
    /// Robot twist relative to the paper under it per unit wheel speed, from the hands'.
    hand_map: Matrix3x4<f64>,
}

/// The rotations of one pose that [`Kinematics::rates`] needs, computed once.
struct Frames {
    robot: Matrix2<f64>,
    shape: Matrix2<f64>,
    /// The robot's centre relative to the paper's origin, world frame (m).
    lever: Vector2<f64>,
}

impl Frames {
    fn new(paper_heading: f64, shape: &Pose2) -> Self {
        Self {
            robot: rot(paper_heading + shape.theta),
            shape: rot(shape.theta),
            lever: rot(paper_heading) * shape.position(),
        }
    }
}

/// Time derivatives of the paper pose (world frame) and of the robot pose relative to the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    /// ẋ_P = (ẋ, ẏ, θ̇) of the paper, world frame (m/s, m/s, rad/s).
    pub paper: Vector3<f64>,
    /// ẋ_R = (ẋ, ẏ, θ̇) of the robot centre relative to the paper, paper frame (m/s, m/s, rad/s).
    pub shape: Vector3<f64>,
}

impl Kinematics {
    /// The model of a robot with this wheel layout (its rolling constraints solved once).
    pub fn new(geometry: RobotGeometry) -> Self {
        let g = &geometry;
        // Each pair's twist is linear in its rim speeds: solve the rolling constraints once per unit
        // wheel speed.
        let map = |pair: [usize; 2]| {
            let mut m = Matrix3x4::zeros();
            for (k, &i) in pair.iter().enumerate() {
                let mut rims = [0.0; 2];
                rims[k] = g.c;
                let positions = [g.wheel_position(pair[0]), g.wheel_position(pair[1])];
                m.set_column(i, &twist_from_wheels(positions, rims));
            }
            m
        };
        Self {
            geometry,
            foot_map: map([2, 3]),
            hand_map: map([0, 1]),
        }
    }

    /// The nominal geometry.
    pub(crate) fn geometry(&self) -> &RobotGeometry {
        &self.geometry
    }

    /// Robot twist over the desk from the feet, robot frame: `(v_fwd, v_lat, Ω)`.
    pub(crate) fn foot_twist(&self, omega: &[f64; 4]) -> Vector3<f64> {
        self.foot_map * Vector4::from(*omega)
    }

    /// Robot twist relative to the paper material under it, from the hands, robot frame.
    pub(crate) fn hand_twist(&self, omega: &[f64; 4]) -> Vector3<f64> {
        self.hand_map * Vector4::from(*omega)
    }

    /// `(ẋ_P; ẋ_R)` for wheel speeds ω at paper pose `paper` (world) and shape `shape` (robot in paper).
    pub fn rates(&self, paper_heading: f64, shape: &Pose2, omega: &[f64; 4]) -> Rates {
        self.rates_in(&Frames::new(paper_heading, shape), omega)
    }

    fn rates_in(&self, frames: &Frames, omega: &[f64; 4]) -> Rates {
        let t_w = self.foot_twist(omega);
        let t_rel = self.hand_twist(omega);
        let r_robot = frames.robot;
        // Shape dynamics: only the hands move the robot over the paper.
        let d_shape = frames.shape * Vector2::new(t_rel.x, t_rel.y);
        let theta_p_dot = t_w.z - t_rel.z;
        // Velocity of the paper material under the robot centre, then carried to the paper's origin.
        let v_robot = r_robot * Vector2::new(t_w.x, t_w.y);
        let v_material = v_robot - r_robot * Vector2::new(t_rel.x, t_rel.y);
        let v_origin = v_material - cross_z(theta_p_dot, frames.lever);
        Rates {
            paper: Vector3::new(v_origin.x, v_origin.y, theta_p_dot),
            shape: Vector3::new(d_shape.x, d_shape.y, t_rel.z),
        }
    }

    /// A(x_R, θ_P) of eq. (3), column by column from unit wheel speeds (the model is linear in ω).
    pub(crate) fn a_matrix(&self, paper_heading: f64, shape: &Pose2) -> Matrix6x4<f64> {
        let mut a = Matrix6x4::zeros();
        let frames = Frames::new(paper_heading, shape);
        for i in 0..4 {
            let mut e = [0.0; 4];
            e[i] = 1.0;
            let r = self.rates_in(&frames, &e);
            a.set_column(
                i,
                &Vector6::new(
                    r.paper.x, r.paper.y, r.paper.z, r.shape.x, r.shape.y, r.shape.z,
                ),
            );
        }
        a
    }

    /// B: the rows of A that give ẋ_P.
    pub(crate) fn b_matrix(&self, paper_heading: f64, shape: &Pose2) -> nalgebra::Matrix3x4<f64> {
        self.a_matrix(paper_heading, shape)
            .fixed_rows::<3>(0)
            .into_owned()
    }

    /// `[B; n_B]` of eq. (5).
    pub(crate) fn augmented(&self, paper_heading: f64, shape: &Pose2) -> Matrix4<f64> {
        Self::augment(&self.b_matrix(paper_heading, shape))
    }

    fn augment(b: &nalgebra::Matrix3x4<f64>) -> Matrix4<f64> {
        let mut m = Matrix4::zeros();
        m.fixed_rows_mut::<3>(0).copy_from(b);
        m.set_row(3, &nalgebra::RowVector4::from(N_B));
        m
    }

    /// `[B; n_B]⁻¹` of eq. (6). It exists for every pose when a, b, c > 0.
    pub(crate) fn augmented_inverse(&self, paper_heading: f64, shape: &Pose2) -> Matrix4<f64> {
        self.augmented(paper_heading, shape)
            .try_inverse()
            .expect("[B; n_B] is invertible for a, b, c > 0 (checked by tests)")
    }

    /// Eq. (6): the wheel speeds that give paper velocity `xdot_p` (world) with spare freedom α.
    pub fn wheel_speeds(
        &self,
        paper_heading: f64,
        shape: &Pose2,
        xdot_p: &Vector3<f64>,
        alpha: f64,
    ) -> [f64; 4] {
        let w = self.augmented_inverse(paper_heading, shape)
            * Vector4::new(xdot_p.x, xdot_p.y, xdot_p.z, alpha);
        [w[0], w[1], w[2], w[3]]
    }

    /// `ẋ_R = F·ẋ_P + g·α` (eq. 8) evaluated in closed form, without building A or inverting
    /// `[B; n_B]`: the paper velocity carried to the material under the robot centre, in the robot
    /// frame, is `(v_fwd − u_fwd, a·(Ω + Ω_rel))` (§2 of MODEL.md), `θ̇_P = Ω − Ω_rel` and
    /// `c·α/2 = v_fwd + u_fwd`; solving for the hands' `u_fwd` and `Ω_rel` gives the shape rate. The
    /// look-ahead integrates this at every step; `shape_fields` is the same map as matrices (the two
    /// agree to rounding, tested).
    pub(crate) fn shape_rate(
        &self,
        paper_heading: f64,
        shape: &Pose2,
        xdot_p: &Vector3<f64>,
        alpha: f64,
    ) -> Vector3<f64> {
        self.shape_rate_in(
            &Heading::new(paper_heading),
            shape,
            &Heading::new(shape.theta),
            xdot_p,
            alpha,
        )
    }

    /// [`Self::shape_rate`] with the paper's heading and the shape's heading `shape.theta` given
    /// with their sines and cosines (the look-ahead has taken them already). The robot's heading
    /// over the desk, their sum, is taken here.
    pub(crate) fn shape_rate_in(
        &self,
        paper_heading: &Heading,
        shape: &Pose2,
        shape_heading: &Heading,
        xdot_p: &Vector3<f64>,
        alpha: f64,
    ) -> Vector3<f64> {
        debug_assert_eq!(shape_heading.angle.to_bits(), shape.theta.to_bits());
        let g = &self.geometry;
        let (sp, cp) = (paper_heading.sin, paper_heading.cos);
        let lever = (cp * shape.x - sp * shape.y, sp * shape.x + cp * shape.y);
        let w = xdot_p.z;
        let material = (xdot_p.x - w * lever.1, xdot_p.y + w * lever.0);
        let (sr, cr) = (paper_heading.angle + shape.theta).sin_cos();
        let along = cr * material.0 + sr * material.1;
        let across = -sr * material.0 + cr * material.1;
        let u_fwd = 0.5 * (0.5 * g.c * alpha - along);
        let omega_rel = 0.5 * (across / g.a - w);
        let lateral = -g.a * omega_rel;
        let (st, ct) = (shape_heading.sin, shape_heading.cos);
        Vector3::new(
            ct * u_fwd - st * lateral,
            st * u_fwd + ct * lateral,
            omega_rel,
        )
    }

    /// F and g of eq. (8): `ẋ_R = F·ẋ_P + g·α`.
    pub(crate) fn shape_fields(
        &self,
        paper_heading: f64,
        shape: &Pose2,
    ) -> (Matrix3<f64>, Vector3<f64>) {
        let a = self.a_matrix(paper_heading, shape);
        let c: nalgebra::Matrix3x4<f64> = a.fixed_rows::<3>(3).into_owned();
        let m_inv = Self::augment(&a.fixed_rows::<3>(0).into_owned())
            .try_inverse()
            .expect("[B; n_B] is invertible for a, b, c > 0 (checked by tests)");
        let cm: Matrix4x3<f64> = m_inv.fixed_columns::<3>(0).into_owned();
        let f = c * cm;
        let g = c * m_inv.column(3);
        (f, g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn kin() -> Kinematics {
        Kinematics::new(RobotGeometry::default())
    }

    fn pose_strategy() -> impl Strategy<Value = (f64, Pose2)> {
        (-3.2..3.2f64, -0.2..0.2f64, -0.2..0.2f64, -3.2..3.2f64)
            .prop_map(|(tp, x, y, t)| (tp, Pose2::new(x, y, t)))
    }

    proptest! {
        /// The closed-form shape rate is F·ẋ_P + g·α of the matrices: to 1e-12 of the rate's size
        /// (the inverse of `[B; n_B]` loses a few digits at c/b ≈ 0.4).
        #[test]
        fn closed_form_shape_rate_is_f_and_g((tp, shape) in pose_strategy(),
                                             vx in -0.05..0.05f64, vy in -0.05..0.05f64,
                                             w in -0.5..0.5f64, alpha in -20.0..20.0f64) {
            let k = kin();
            let xdot = Vector3::new(vx, vy, w);
            let (f, g) = k.shape_fields(tp, &shape);
            let want = f * xdot + g * alpha;
            let got = k.shape_rate(tp, &shape, &xdot, alpha);
            prop_assert!((got - want).norm() <= 1e-12 * (1.0 + want.norm()), "{got} vs {want}");
        }
    }

    #[test]
    fn foot_twist_matches_differential_drive_formulas() {
        let k = kin();
        let g = *k.geometry();
        let w = [0.3, -1.2, 2.0, 0.7];
        let t = k.foot_twist(&w);
        let omega = g.c * (w[3] - w[2]) / (2.0 * g.b);
        assert!((t.x - g.c * (w[2] + w[3]) / 2.0).abs() < 1e-15);
        assert!((t.z - omega).abs() < 1e-14);
        assert!((t.y - g.a * omega).abs() < 1e-15);
        let h = k.hand_twist(&w);
        let omega_rel = g.c * (w[1] - w[0]) / (2.0 * g.b);
        assert!((h.z - omega_rel).abs() < 1e-14);
        assert!((h.y + g.a * omega_rel).abs() < 1e-15);
    }

    proptest! {
        #[test]
        fn b_has_rank_three_and_null_vector_ones((tp, shape) in pose_strategy()) {
            let k = kin();
            let b = k.b_matrix(tp, &shape);
            let bn = b * Vector4::from(N_B);
            // Entries of B are O(c) = 1e-2; cancellation leaves rounding of order 1e-17.
            prop_assert!(bn.norm() < 1e-14, "B n_B = {bn}");
            let sv = b.svd(false, false).singular_values;
            let (max, min) = (sv.max(), sv.min());
            prop_assert!(min / max > 1e-3, "rank B < 3: singular values {sv}");
        }

        #[test]
        fn g_is_the_closed_form((tp, shape) in pose_strategy()) {
            let k = kin();
            let (_, g) = k.shape_fields(tp, &shape);
            let c = k.geometry().c;
            let expected = Vector3::new(c / 4.0 * shape.theta.cos(), c / 4.0 * shape.theta.sin(), 0.0);
            prop_assert!((g - expected).norm() < 1e-14, "g = {g}, expected {expected}");
        }

        #[test]
        fn eq6_round_trips((tp, shape) in pose_strategy(),
                           vx in -0.05..0.05f64, vy in -0.05..0.05f64, w in -0.5..0.5f64, alpha in -10.0..10.0f64) {
            let k = kin();
            let xdot = Vector3::new(vx, vy, w);
            let omega = k.wheel_speeds(tp, &shape, &xdot, alpha);
            let r = k.rates(tp, &shape, &omega);
            prop_assert!((r.paper - xdot).norm() < 1e-12);
            let alpha_back: f64 = omega.iter().sum();
            prop_assert!((alpha_back - alpha).abs() < 1e-9);
            // And the shape moves as eq. (8) says.
            let (f, g) = k.shape_fields(tp, &shape);
            prop_assert!((r.shape - (f * xdot + g * alpha)).norm() < 1e-12);
        }

        #[test]
        fn frame_independence((tp, shape) in pose_strategy(), w in prop::array::uniform4(-5.0..5.0f64)) {
            // Turning the world turns ẋ_P's translation and leaves ẋ_R alone.
            let k = kin();
            let r0 = k.rates(0.0, &shape, &w);
            let r1 = k.rates(tp, &shape, &w);
            prop_assert!((r0.shape - r1.shape).norm() < 1e-14);
            let v0 = rot(tp) * Vector2::new(r0.paper.x, r0.paper.y);
            prop_assert!((v0 - Vector2::new(r1.paper.x, r1.paper.y)).norm() < 1e-14);
        }
    }

    #[test]
    fn equal_wheel_speeds_leave_the_paper_still() {
        let k = kin();
        let shape = Pose2::new(-0.1, 0.02, 0.3);
        let r = k.rates(0.4, &shape, &[2.0; 4]);
        assert!(r.paper.norm() < 1e-15);
        let c = k.geometry().c;
        assert!((r.shape.x - 2.0 * c * 0.3f64.cos()).abs() < 1e-15);
    }
}
