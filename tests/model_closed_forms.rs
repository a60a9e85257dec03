//! The no-slip model against MODEL.md §2's wheel-level formulas, written out here independently of
//! `model::kinematics` (which builds its maps from the rolling constraints): the shape and paper rates
//! for any wheel speeds, all wheels at one speed leaving the paper still, the inverse of eq. (6)
//! (`wheel_speeds`) and g = (c/4)(cos θ_R, sin θ_R, 0), and det[B; n_B] = 2ac³/b².

use mobipulator::model::{Kinematics, Pose2, RobotGeometry};
use nalgebra::{Matrix4, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rot(t: f64) -> nalgebra::Matrix2<f64> {
    nalgebra::Matrix2::new(t.cos(), -t.sin(), t.sin(), t.cos())
}

/// MODEL.md §2: (paper rates, world frame; shape rates, paper frame).
fn closed_form(
    g: &RobotGeometry,
    theta_p: f64,
    shape: &Pose2,
    w: &[f64; 4],
) -> (Vector3<f64>, Vector3<f64>) {
    let (a, b, c) = (g.a, g.b, g.c);
    // Feet on the desk: the robot's twist in W, robot frame.
    let v_fwd = c * (w[2] + w[3]) / 2.0;
    let omega = c * (w[3] - w[2]) / (2.0 * b);
    let v_robot_frame = Vector2::new(v_fwd, a * omega);
    // Hands on the paper: the robot's twist relative to the paper under it, robot frame.
    let u_fwd = c * (w[0] + w[1]) / 2.0;
    let omega_rel = c * (w[1] - w[0]) / (2.0 * b);
    let u = Vector2::new(u_fwd, -a * omega_rel);
    let d_xy = rot(shape.theta) * u;
    let theta_p_dot = omega - omega_rel;
    let r_robot = rot(theta_p + shape.theta);
    // Robot centre's velocity in W, less the hands' motion over the paper, less the paper's turn
    // about its origin carried to the robot centre.
    let lever = rot(theta_p) * shape.position();
    let v = r_robot * v_robot_frame
        - r_robot * u
        - Vector2::new(-theta_p_dot * lever.y, theta_p_dot * lever.x);
    (
        Vector3::new(v.x, v.y, theta_p_dot),
        Vector3::new(d_xy.x, d_xy.y, omega_rel),
    )
}

fn random_state(rng: &mut ChaCha8Rng) -> (f64, Pose2, [f64; 4]) {
    let theta_p = rng.random_range(-3.0..3.0);
    let shape = Pose2::new(
        rng.random_range(-0.15..0.15),
        rng.random_range(-0.15..0.15),
        rng.random_range(-3.0..3.0),
    );
    let w = [(); 4].map(|_| rng.random_range(-5.0..5.0));
    (theta_p, shape, w)
}

#[test]
fn the_models_rates_are_the_wheel_level_formulas() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for geometry in [
        RobotGeometry::default(),
        RobotGeometry {
            a: 0.05,
            b: 0.02,
            c: 0.02,
            ..RobotGeometry::default()
        },
    ] {
        let k = Kinematics::new(geometry);
        for _ in 0..500 {
            let (theta_p, shape, w) = random_state(&mut rng);
            let r = k.rates(theta_p, &shape, &w);
            let (paper, shape_rate) = closed_form(&geometry, theta_p, &shape, &w);
            // Wheel speeds of 5 rad/s on 12–20 mm wheels: rates of order 0.1 m/s and 1 rad/s.
            assert!((r.paper - paper).norm() < 1e-14, "{r:?} vs {paper}");
            assert!(
                (r.shape - shape_rate).norm() < 1e-14,
                "{r:?} vs {shape_rate}"
            );
        }
        // All wheels at one speed (n_B): the paper stays still, the robot moves along its heading
        // over it at c·ω.
        let (theta_p, shape, _) = random_state(&mut rng);
        let r = k.rates(theta_p, &shape, &[1.5; 4]);
        assert!(r.paper.norm() < 1e-15, "{r:?}");
        let along = rot(shape.theta) * Vector2::new(geometry.c * 1.5, 0.0);
        assert!((r.shape.xy() - along).norm() < 1e-15 && r.shape.z.abs() < 1e-15);
    }
}

#[test]
fn wheel_speeds_inverts_eq_6_and_alpha_moves_the_shape_along_g() {
    let geometry = RobotGeometry::default();
    let k = Kinematics::new(geometry);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..500 {
        let (theta_p, shape, _) = random_state(&mut rng);
        let xdot = Vector3::new(
            rng.random_range(-0.02..0.02),
            rng.random_range(-0.02..0.02),
            rng.random_range(-0.3..0.3),
        );
        let alpha = rng.random_range(-10.0..10.0);
        let w = k.wheel_speeds(theta_p, &shape, &xdot, alpha);
        // The wheel speeds give the asked paper velocity (by the closed form above) and Σω = α.
        let (paper, _) = closed_form(&geometry, theta_p, &shape, &w);
        assert!((paper - xdot).norm() < 1e-13, "{paper} vs {xdot}");
        assert!((w.iter().sum::<f64>() - alpha).abs() < 1e-12);
        // α alone, the paper still: ẋ_R = g·α with g = (c/4)(cos θ_R, sin θ_R, 0).
        let w = k.wheel_speeds(theta_p, &shape, &Vector3::zeros(), alpha);
        let (paper, shape_rate) = closed_form(&geometry, theta_p, &shape, &w);
        let g = geometry.c / 4.0 * Vector3::new(shape.theta.cos(), shape.theta.sin(), 0.0);
        assert!(paper.norm() < 1e-14, "{paper}");
        assert!(
            (shape_rate - g * alpha).norm() < 1e-14,
            "{shape_rate} vs {}",
            g * alpha
        );
    }
}

#[test]
fn the_augmented_matrix_has_the_closed_form_determinant() {
    // wheel_speeds is [B; n_B]⁻¹ applied to (ẋ_P, α): its columns on unit vectors are the inverse,
    // whose determinant is 1/det[B; n_B] = b²/(2ac³) whatever the pose (B's rows are the paper's
    // rates, which turn with θ_P and shift with the lever, neither of which changes the volume).
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (a, b, c) in [(0.03, 0.03, 0.012), (0.05, 0.02, 0.02), (0.02, 0.04, 0.01)] {
        let geometry = RobotGeometry {
            a,
            b,
            c,
            ..RobotGeometry::default()
        };
        let k = Kinematics::new(geometry);
        for _ in 0..50 {
            let (theta_p, shape, _) = random_state(&mut rng);
            let mut inv = Matrix4::zeros();
            for j in 0..4 {
                let mut e = [0.0; 4];
                e[j] = 1.0;
                let w = k.wheel_speeds(theta_p, &shape, &Vector3::new(e[0], e[1], e[2]), e[3]);
                for (i, wi) in w.iter().enumerate() {
                    inv[(i, j)] = *wi;
                }
            }
            let det = 1.0 / inv.determinant();
            let expected = 2.0 * a * c.powi(3) / (b * b);
            assert!(
                (det - expected).abs() < 1e-9 * expected,
                "a {a} b {b} c {c}: det {det} vs {expected}"
            );
        }
    }
}
