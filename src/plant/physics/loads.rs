//! The four wheels' normal loads from a chassis on four compliant O-rings.
//!
//! Each wheel is a vertical spring of stiffness k under its contact point (x_i, y_i) (robot frame):
//! its O-ring in series with the chassis's twist compliance at the wheel's mount (`plant`). For four
//! mounts on a rectangle that series spring is exact: the chassis's heave and tilt are free and leave
//! the loads to statics, and only the warp mode below meets the plate's twist stiffness.
//!
//! Wheel i stands at height s_i: its radius offset plus whatever lifts it (the sheet's thickness under
//! a wheel on the sheet, in proportion to the patch's share on it). The chassis settles at a heave z and tilts (p_x, p_y) so that the compressions
//! c_i = s_i − (z + p_x·x_i + p_y·y_i) carry the weight W at the centre of mass (x_c, y_c):
//! N_i = k·max(c_i, 0), ΣN_i = W, ΣN_i·x_i = W·x_c, ΣN_i·y_i = W·y_c. A wheel whose compression would
//! be negative is off the ground (N = 0): three wheels then carry the robot.
//!
//! With four wheels on a rectangle only the "warp" of the four heights, (s₁ − s₂ − s₃ + s₄)/4, is not
//! taken up by the chassis's tilt: it moves k·warp from one diagonal pair (wheels 2, 3) to the other
//! (1, 4). A sheet under both hands tilts the robot and shifts nothing; under one hand it shifts k·t/4.
//!
//! Not here: what the loads do (`plant`), the stiffness (`oring::HertzPatch::vertical_stiffness_n_per_m`, `params::LoadParams`).

use nalgebra::{Matrix3, Vector2, Vector3};

/// The loads could not be found: the centre of mass is outside every triangle of supporting wheels
/// (the robot would tip over).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Tipping;

/// Normal loads (N) of four wheels at `positions` (robot frame, m) standing at `heights` (m), each on
/// a spring of `stiffness_n_per_m`, carrying `weight_n` at `centre_of_mass` (robot frame, m).
pub(crate) fn chassis_loads(
    positions: &[Vector2<f64>; 4],
    heights: &[f64; 4],
    stiffness_n_per_m: f64,
    weight_n: f64,
    centre_of_mass: Vector2<f64>,
) -> Result<[f64; 4], Tipping> {
    let target = Vector3::new(
        weight_n,
        weight_n * centre_of_mass.x,
        weight_n * centre_of_mass.y,
    );
    // Every support set, all four first, then each set of three: the answer is the one whose loads
    // are all ≥ 0 and whose lifted wheel is clear of the ground.
    let sets: [[bool; 4]; 5] = [
        [true; 4],
        [false, true, true, true],
        [true, false, true, true],
        [true, true, false, true],
        [true, true, true, false],
    ];
    for set in sets {
        // Σ_active k(s_i − z − p·r_i)(1, x_i, y_i) = target: a 3 × 3 linear system in (z, p_x, p_y).
        let mut a = Matrix3::zeros();
        let mut rhs = -target / stiffness_n_per_m;
        for i in (0..4).filter(|&i| set[i]) {
            let row = Vector3::new(1.0, positions[i].x, positions[i].y);
            a += row * row.transpose();
            rhs += row * heights[i];
        }
        let Some(q) = a.lu().solve(&rhs) else {
            continue;
        };
        let compression =
            |i: usize| heights[i] - (q.x + q.y * positions[i].x + q.z * positions[i].y);
        // Rounding in the solve: 1e-12 of the compressions involved counts as zero.
        let eps = 1e-12
            * (weight_n / stiffness_n_per_m
                + heights.iter().fold(0.0, |m, h| f64::max(m, h.abs())));
        let consistent = (0..4).all(|i| {
            if set[i] {
                compression(i) >= -eps
            } else {
                compression(i) <= eps
            }
        });
        if consistent {
            return Ok(std::array::from_fn(|i| {
                if set[i] {
                    stiffness_n_per_m * compression(i).max(0.0)
                } else {
                    0.0
                }
            }));
        }
    }
    Err(Tipping)
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: f64 = 9.0e3;
    const W: f64 = 0.3 * 9.81;

    fn wheels(a: f64, b: f64) -> [Vector2<f64>; 4] {
        [
            Vector2::new(a, b),
            Vector2::new(a, -b),
            Vector2::new(-a, b),
            Vector2::new(-a, -b),
        ]
    }

    fn check_balance(n: &[f64; 4], p: &[Vector2<f64>; 4], com: Vector2<f64>) {
        let total: f64 = n.iter().sum();
        let mx: f64 = (0..4).map(|i| n[i] * p[i].x).sum();
        let my: f64 = (0..4).map(|i| n[i] * p[i].y).sum();
        assert!((total - W).abs() < 1e-12, "{total}");
        assert!((mx - W * com.x).abs() < 1e-12 && (my - W * com.y).abs() < 1e-12);
    }

    #[test]
    fn a_symmetric_robot_carries_a_quarter_on_each_wheel() {
        let p = wheels(0.03, 0.03);
        let n = chassis_loads(&p, &[0.0; 4], K, W, Vector2::zeros()).unwrap();
        for l in n {
            assert!((l - W / 4.0).abs() < 1e-12, "{n:?}");
        }
        // A sheet under both hands tilts the chassis and shifts nothing.
        let n = chassis_loads(&p, &[1e-4, 1e-4, 0.0, 0.0], K, W, Vector2::zeros()).unwrap();
        for l in n {
            assert!((l - W / 4.0).abs() < 1e-12, "{n:?}");
        }
    }

    #[test]
    fn a_radius_offset_shifts_the_diagonal_pairs_by_k_delta_over_4() {
        // A rectangle, not a square, and an off-centre centre of mass: the shift is still k·δ/4 on top
        // of the rigid-plane loads, since the warp vector (1, −1, −1, 1) is orthogonal to 1, x and y.
        let p = wheels(0.03, 0.02);
        let com = Vector2::new(0.004, -0.002);
        let base = chassis_loads(&p, &[0.0; 4], K, W, com).unwrap();
        check_balance(&base, &p, com);
        let delta = 2e-5;
        let n = chassis_loads(&p, &[delta, 0.0, 0.0, 0.0], K, W, com).unwrap();
        check_balance(&n, &p, com);
        let shift = K * delta / 4.0;
        for (i, sign) in [1.0, -1.0, -1.0, 1.0].iter().enumerate() {
            assert!(
                (n[i] - base[i] - sign * shift).abs() < 1e-12,
                "wheel {}: {} vs {}",
                i + 1,
                n[i] - base[i],
                sign * shift
            );
        }
    }

    #[test]
    fn a_large_offset_lifts_a_wheel() {
        // Lift-off of wheel 2 (and 3) when k·δ/4 exceeds W/4: δ > W/k.
        let p = wheels(0.03, 0.03);
        let lift = W / K;
        let n = chassis_loads(&p, &[0.99 * lift, 0.0, 0.0, 0.0], K, W, Vector2::zeros()).unwrap();
        assert!(n.iter().all(|l| *l > 0.0), "{n:?}");
        let n = chassis_loads(&p, &[2.0 * lift, 0.0, 0.0, 0.0], K, W, Vector2::zeros()).unwrap();
        check_balance(&n, &p, Vector2::zeros());
        // The chassis rocks on the diagonal 1–4, which passes through the centre of mass: wheels 1
        // and 4 carry W/2 each, 2 is off the ground and 3 touches without load.
        let expected = [W / 2.0, 0.0, 0.0, W / 2.0];
        for i in 0..4 {
            assert!((n[i] - expected[i]).abs() < 1e-9, "{n:?}");
        }
        assert_eq!(n[1], 0.0);
    }
}
