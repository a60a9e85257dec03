//! The one place where the crate's nalgebra types meet rapier/parry's glam types.
//!
//! Everything else in the physics plant does its own arithmetic in nalgebra (`model` types) and calls
//! these at the boundary. Not here: any physics.

use nalgebra::Vector2;
use rapier2d_f64::math::{Pose, Rotation, Vector};

use crate::model::Pose2;

/// nalgebra → glam vector.
pub(crate) fn vec_to_glam(v: Vector2<f64>) -> Vector {
    Vector::new(v.x, v.y)
}

/// glam → nalgebra vector.
pub(crate) fn vec_from_glam(v: Vector) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

/// A rapier/parry pose as a crate pose; the heading is in (−π, π].
pub(crate) fn pose_from_glam(p: &Pose) -> Pose2 {
    Pose2::new(p.translation.x, p.translation.y, p.rotation.angle())
}

/// A rapier/parry pose from a position and a heading (rad).
pub(crate) fn pose_at(position: Vector2<f64>, theta: f64) -> Pose {
    Pose::from_parts(vec_to_glam(position), Rotation::new(theta))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let p = Pose2::new(0.25, -0.125, 2.5);
        let q = pose_from_glam(&pose_at(p.position(), p.theta));
        // One sin/cos and atan2 round trip: a few ulps.
        assert!(
            (q.x - p.x).abs() < 1e-15
                && (q.y - p.y).abs() < 1e-15
                && (q.theta - p.theta).abs() < 1e-14
        );
        let v = Vector2::new(1.5, -2.0);
        assert_eq!(vec_from_glam(vec_to_glam(v)), v);
        // Transforming a point agrees with the crate's own transform.
        let local = Vector2::new(0.03, -0.02);
        let a = vec_from_glam(pose_at(p.position(), p.theta).transform_point(vec_to_glam(local)));
        assert!((a - p.transform_point(local)).norm() < 1e-15);
    }
}
