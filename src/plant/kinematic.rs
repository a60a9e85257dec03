//! The ideal (no-slip) kinematic plant: integrates eq. (3) with classical RK4.
//!
//! This is the paper's §6.1 simulator and the controller's own model; it cannot slip.

use nalgebra::Vector3;

use super::physics::contact::{surface_of, Clipper, Patch};
use super::{Plant, PlantError, PlantState, Surface};
use crate::model::{Kinematics, Pose2, RobotGeometry, Sheet};

/// What each wheel's contact patch stands on at shape `x_R`, decided as the physics plant decides it
/// (the patch rectangle clipped against the sheet, `physics::contact`), for the nominal robot: the
/// ideal plant's trajectory rows label wheels `paper`, `desk` or `edge` as the physics plant's do.
pub fn wheel_surfaces(geometry: &RobotGeometry, sheet: &Sheet, shape: &Pose2) -> [Surface; 4] {
    let mut clipper = Clipper::default();
    let (s, c) = shape.theta.sin_cos();
    std::array::from_fn(|i| {
        let p = geometry.wheel_position(i);
        let patch = Patch {
            center: shape.position() + nalgebra::Vector2::new(c * p.x - s * p.y, s * p.x + c * p.y),
            heading: shape.theta,
            half_length: geometry.patch_half_length,
            half_width: geometry.patch_half_width,
        };
        surface_of(clipper.paper_fraction(sheet, &patch))
    })
}

/// The ideal no-slip plant: the controller's own kinematic model integrated with RK4.
#[derive(Debug, Clone)]
pub struct KinematicPlant {
    kinematics: Kinematics,
    time: f64,
    paper: Pose2,
    shape: Pose2,
    /// Largest RK4 step (s).
    max_step: f64,
}

impl KinematicPlant {
    /// The plant at t = 0 with the sheet at `paper` (world), the robot at `shape` on it, and RK4 steps
    /// of at most `max_step` (s).
    pub fn new(kinematics: Kinematics, paper: Pose2, shape: Pose2, max_step: f64) -> Self {
        Self {
            kinematics,
            time: 0.0,
            paper,
            shape,
            max_step,
        }
    }

    fn deriv(
        &self,
        paper: &Pose2,
        shape: &Pose2,
        omega: &[f64; 4],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let r = self.kinematics.rates(paper.theta, shape, omega);
        (r.paper, r.shape)
    }

    /// One RK4 step; ω is evaluated at each stage from `(stage time offset, paper, shape)`.
    fn rk4(&mut self, omega: &dyn Fn(f64, &Pose2, &Pose2) -> [f64; 4], h: f64) {
        let add = |p: &Pose2, d: &Vector3<f64>, k: f64| {
            Pose2::new(p.x + k * d.x, p.y + k * d.y, p.theta + k * d.z)
        };
        let stage = |dt: f64, p: &Pose2, s: &Pose2| self.deriv(p, s, &omega(dt, p, s));
        let (p0, s0) = (self.paper, self.shape);
        let (a1, b1) = stage(0.0, &p0, &s0);
        let (p1, s1) = (add(&p0, &a1, h / 2.0), add(&s0, &b1, h / 2.0));
        let (a2, b2) = stage(h / 2.0, &p1, &s1);
        let (p2, s2) = (add(&p0, &a2, h / 2.0), add(&s0, &b2, h / 2.0));
        let (a3, b3) = stage(h / 2.0, &p2, &s2);
        let (p3, s3) = (add(&p0, &a3, h), add(&s0, &b3, h));
        let (a4, b4) = stage(h, &p3, &s3);
        self.paper = add(&p0, &(a1 + 2.0 * a2 + 2.0 * a3 + a4), h / 6.0);
        self.shape = add(&s0, &(b1 + 2.0 * b2 + 2.0 * b3 + b4), h / 6.0);
        self.time += h;
    }
}

impl KinematicPlant {
    fn integrate(
        &mut self,
        omega: &dyn Fn(f64, &Pose2, &Pose2) -> [f64; 4],
        duration: f64,
    ) -> Result<(), PlantError> {
        let t0 = self.time;
        self.integrate_from(t0, omega, duration)
    }

    /// RK4 over `duration` in equal steps no longer than `max_step`; `omega` takes the time since `t0`.
    fn integrate_from(
        &mut self,
        t0: f64,
        omega: &dyn Fn(f64, &Pose2, &Pose2) -> [f64; 4],
        duration: f64,
    ) -> Result<(), PlantError> {
        if duration.is_nan() || duration < 0.0 {
            return Err(PlantError::BadCommand(format!("duration {duration} s")));
        }
        let n = (duration / self.max_step).ceil().max(1.0) as usize;
        let h = duration / n as f64;
        for k in 0..n {
            let offset = k as f64 * h;
            self.rk4(&|dt, p, s| omega(offset + dt, p, s), h);
        }
        self.time = t0 + duration;
        if !self.state().is_finite() {
            return Err(PlantError::Diverged { time: self.time });
        }
        Ok(())
    }
}

impl Plant for KinematicPlant {
    fn step_s(&self) -> f64 {
        self.max_step
    }

    fn state(&self) -> PlantState {
        PlantState {
            time: self.time,
            paper: self.paper,
            robot: self.paper.compose(&self.shape),
        }
    }

    fn advance(&mut self, omega_cmd: &[f64; 4], duration: f64) -> Result<(), PlantError> {
        if omega_cmd.iter().any(|w| !w.is_finite()) {
            return Err(PlantError::BadCommand(format!(
                "ω = {omega_cmd:?} for {duration} s"
            )));
        }
        let w = *omega_cmd;
        self.integrate(&move |_, _, _| w, duration)
    }

    fn advance_law(
        &mut self,
        law: &dyn Fn(f64, &PlantState) -> [f64; 4],
        duration: f64,
    ) -> Result<(), PlantError> {
        let t0 = self.time;
        let f = |dt: f64, paper: &Pose2, shape: &Pose2| {
            let st = PlantState {
                time: t0 + dt,
                paper: *paper,
                robot: paper.compose(shape),
            };
            law(st.time - t0, &st)
        };
        self.integrate_from(t0, &f, duration)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RobotGeometry;

    #[test]
    fn equal_wheels_drive_straight_over_a_still_sheet() {
        let k = Kinematics::new(RobotGeometry::default());
        let mut p = KinematicPlant::new(
            k,
            Pose2::new(0.1, 0.0, 0.3),
            Pose2::new(-0.1, 0.0, 0.2),
            0.01,
        );
        p.advance(&[1.0; 4], 2.0).unwrap();
        let s = p.state();
        assert!((s.paper.x - 0.1).abs() < 1e-15 && s.paper.y.abs() < 1e-15);
        let shape = s.shape();
        let c = k.geometry().c;
        assert!((shape.x - (-0.1 + 2.0 * c * 0.2f64.cos())).abs() < 1e-12);
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        // Constant wheel speeds give constant-curvature motion: compare step sizes against a fine run.
        let k = Kinematics::new(RobotGeometry::default());
        let omega = [2.0, -1.0, 0.5, 3.0];
        let run = |h: f64| {
            let mut p =
                KinematicPlant::new(k, Pose2::new(0.0, 0.0, 0.0), Pose2::new(-0.1, 0.02, 0.1), h);
            p.advance(&omega, 4.0).unwrap();
            p.state()
        };
        let fine = run(1e-4);
        let err = |s: PlantState| (s.paper.position() - fine.paper.position()).norm();
        let (e1, e2) = (err(run(0.2)), err(run(0.1)));
        // Halving h divides a fourth-order error by 16; allow 12–20 for the higher-order terms.
        assert!(e1 / e2 > 12.0 && e1 / e2 < 20.0, "ratio {}", e1 / e2);
    }
}
