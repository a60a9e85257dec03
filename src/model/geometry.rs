//! Frames, poses and the robot's wheel layout (MODEL.md §1).
//!
//! Not here: how the wheels move the robot (see `kinematics`) or where they may stand (see `region`).

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::bounds::{self, ParamError};

/// Smallest robot dimension (a, b, c) (m); see [`RobotGeometry`].
pub(crate) const ROBOT_LENGTH_MIN_M: f64 = 1e-4;
/// Largest robot dimension (m).
pub(crate) const ROBOT_LENGTH_MAX_M: f64 = 10.0;
/// Smallest side of a sheet (m); see [`Sheet`].
pub(crate) const SHEET_SIDE_MIN_M: f64 = 0.01;
/// Largest side of a sheet (m).
pub(crate) const SHEET_SIDE_MAX_M: f64 = 2.0;

/// A planar pose: position (m) and heading (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// x position (m).
    pub x: f64,
    /// y position (m).
    pub y: f64,
    /// heading (rad), counter-clockwise from the x axis.
    pub theta: f64,
}

impl Pose2 {
    /// The pose at position (x, y) (m) with heading `theta` (rad).
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// The position (x, y) (m), in the parent frame.
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.x, self.y)
    }

    /// Maps a point given in this pose's frame into the parent frame.
    pub fn transform_point(&self, p: Vector2<f64>) -> Vector2<f64> {
        self.position() + rot(self.theta) * p
    }

    /// Maps a point of the parent frame into this pose's frame.
    pub(crate) fn inverse_transform_point(&self, p: Vector2<f64>) -> Vector2<f64> {
        rot(-self.theta) * (p - self.position())
    }

    /// `self ∘ other`: `other` is expressed in this pose's frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let p = self.transform_point(other.position());
        Pose2::new(p.x, p.y, self.theta + other.theta)
    }

    /// The pose `r` with `self ∘ r = other`.
    pub(crate) fn relative(&self, other: &Pose2) -> Pose2 {
        let p = self.inverse_transform_point(other.position());
        Pose2::new(p.x, p.y, other.theta - self.theta)
    }

    pub(crate) fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
}

/// An angle with its sine and cosine, taken once for every computation that needs them (the
/// look-ahead's models share a heading between them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Heading {
    /// The angle (rad).
    pub(crate) angle: f64,
    /// sin of the angle.
    pub(crate) sin: f64,
    /// cos of the angle.
    pub(crate) cos: f64,
}

impl Heading {
    /// The angle `angle` (rad) with its sine and cosine (`f64::sin_cos`, as [`rot`] takes them).
    pub(crate) fn new(angle: f64) -> Self {
        let (sin, cos) = angle.sin_cos();
        Self { angle, sin, cos }
    }

    /// R(θ) of this angle.
    pub(crate) fn rot(&self) -> Matrix2<f64> {
        rot_of(self.sin, self.cos)
    }
}

/// Rotation matrix R(θ).
pub(crate) fn rot(theta: f64) -> Matrix2<f64> {
    let (s, c) = theta.sin_cos();
    rot_of(s, c)
}

/// R(θ) from sin θ and cos θ.
pub(crate) fn rot_of(s: f64, c: f64) -> Matrix2<f64> {
    Matrix2::new(c, -s, s, c)
}

/// `θ × r` for a planar angular velocity θ (rad/s) and lever arm r.
pub(crate) fn cross_z(theta_dot: f64, r: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-theta_dot * r.y, theta_dot * r.x)
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = a.rem_euclid(std::f64::consts::TAU);
    if r > std::f64::consts::PI {
        r -= std::f64::consts::TAU;
    }
    r
}

/// Whether wheel `i` is a hand (manipulating wheel, on the paper) or a foot (on the desk).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) enum WheelRole {
    Hand,
    Foot,
}

/// Wheel index 0..4 stands for the paper's wheels 1..4.
pub(crate) const WHEEL_ROLES: [WheelRole; 4] = [
    WheelRole::Hand,
    WheelRole::Hand,
    WheelRole::Foot,
    WheelRole::Foot,
];

/// The controller's nominal robot: four unsteered wheels rolling along the robot's x axis.
///
/// Every length lies in [`ROBOT_LENGTH_MIN_M`, `ROBOT_LENGTH_MAX_M`]: below 0.1 mm the model's
/// matrices lose their rank in f64 (b = 1e-300 puts both wheels of an axle at one y), above 10 m no
/// desk holds the robot. A patch may be a point (0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotGeometry {
    /// Half the distance between the hand axle and the foot axle (m): hands at x = +a, feet at x = −a.
    pub a: f64,
    /// Half the track: wheels 1 and 3 at y = +b, wheels 2 and 4 at y = −b (m).
    pub b: f64,
    /// Wheel radius c (m).
    pub c: f64,
    /// Half-length of a wheel's contact patch along its rolling direction (m).
    pub patch_half_length: f64,
    /// Half-width of a wheel's contact patch across its rolling direction (m).
    pub patch_half_width: f64,
}

impl Default for RobotGeometry {
    fn default() -> Self {
        // a = b = 3 cm, c = 12 mm (MODEL.md §2); 2b plus the O-ring width gives the ≈7 cm robot width of §6.
        Self {
            a: 0.03,
            b: 0.03,
            c: 0.012,
            patch_half_length: 0.002,
            patch_half_width: 0.002,
        }
    }
}

impl RobotGeometry {
    /// Wheel i's contact point in the robot frame (m).
    pub(crate) fn wheel_position(&self, i: usize) -> Vector2<f64> {
        let x = if i < 2 { self.a } else { -self.a };
        let y = if i % 2 == 0 { self.b } else { -self.b };
        Vector2::new(x, y)
    }
}

/// The sheet of paper: a rectangle centred on the paper frame's origin, its sides along the frame's axes.
///
/// Each side lies in [`SHEET_SIDE_MIN_M`, `SHEET_SIDE_MAX_M`]: from a 1 cm scrap to 2 m (beyond
/// A0's 0.84 × 1.19 m, more than a 0.3 kg robot on rubber wheels turns; a 1e299 m "sheet" would
/// hold the robot on it whatever it did).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sheet {
    /// Extent along the paper frame's x axis (m).
    pub width: f64,
    /// Extent along the paper frame's y axis (m).
    pub height: f64,
}

impl Default for Sheet {
    fn default() -> Self {
        // US letter, portrait.
        Self {
            width: 0.2159,
            height: 0.2794,
        }
    }
}

impl RobotGeometry {
    /// Each length within its range (see the type's doc).
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        for (field, v) in [("a", self.a), ("b", self.b), ("c", self.c)] {
            bounds::range(field, v, ROBOT_LENGTH_MIN_M, ROBOT_LENGTH_MAX_M, "m")?;
        }
        bounds::range(
            "patch_half_length",
            self.patch_half_length,
            0.0,
            ROBOT_LENGTH_MAX_M,
            "m",
        )?;
        bounds::range(
            "patch_half_width",
            self.patch_half_width,
            0.0,
            ROBOT_LENGTH_MAX_M,
            "m",
        )
    }
}

impl Sheet {
    /// Each side within its range (see the type's doc).
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        bounds::range("width", self.width, SHEET_SIDE_MIN_M, SHEET_SIDE_MAX_M, "m")?;
        bounds::range(
            "height",
            self.height,
            SHEET_SIDE_MIN_M,
            SHEET_SIDE_MAX_M,
            "m",
        )
    }

    pub(crate) fn half_extents(&self) -> Vector2<f64> {
        Vector2::new(0.5 * self.width, 0.5 * self.height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_and_relative_round_trip() {
        let a = Pose2::new(0.3, -0.2, 0.7);
        let b = Pose2::new(-0.1, 0.05, -2.1);
        let c = a.compose(&b);
        let back = a.relative(&c);
        // Pure arithmetic on O(1) numbers: a few ulps.
        assert!((back.x - b.x).abs() < 1e-12 && (back.y - b.y).abs() < 1e-12);
        assert!((back.theta - b.theta).abs() < 1e-12);
    }

    #[test]
    fn wrap_angle_range() {
        for k in -20..20 {
            let a = 0.37 * k as f64;
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            assert!(
                ((a - w) / std::f64::consts::TAU).fract().abs() < 1e-9
                    || ((a - w) / std::f64::consts::TAU).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
