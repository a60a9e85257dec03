//! The camera: samples the TRUE sheet and robot poses every `period_s`, adds Gaussian noise to each
//! coordinate, and delivers each frame `latency_s` after it was taken.
//!
//! The noise comes from a seeded ChaCha8 stream, so a run is reproducible from its seed; a trial's
//! seed derives from the scenario's seed and the trial index ([`trial_seed`]), independent of thread
//! count. Not here: when the caller advances the world (it must stop at [`Camera::next_event_time`]).

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Deserialize;
use thiserror::Error;

use crate::bounds::{self, ParamError};
use crate::control::Measurement;
use crate::model::Pose2;
use crate::plant::PlantState;

/// Two event times closer than this count as the same instant (s): far below the 1e-4 s physics steps,
/// far above the rounding of sums of a few thousand steps (1e-12 s).
const TIME_EPS_S: f64 = 1e-9;

/// `[camera]`: the overhead camera of §6. The paper gives 10 Hz and nothing else; latency and noise
/// are plausible figures for fiducial tracking over a 56 cm field (≈1 mm per pixel).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    /// Time between frames (s); §6: 10 Hz. Range 1 ms–10 s: from a 1 kHz tracker to a frame so rare
    /// it is not feedback (the controller steps once per frame in closed loop).
    pub period_s: f64,
    /// Delay from taking a frame to delivering it (s): exposure, transfer and fiducial tracking.
    /// Range 0–10 s.
    pub latency_s: f64,
    /// Standard deviation of the noise on each position coordinate of each pose (m). Range 0–0.1 m
    /// (beyond it the camera cannot tell where the sheet is on a desk).
    pub position_noise_std_m: f64,
    /// Standard deviation of the noise on each heading (rad). Range 0–1 rad.
    pub angle_noise_std_rad: f64,
    /// Seed of the noise stream (one trial).
    pub seed: u64,
    /// Whether each frame reaches the controller predicted forward to its delivery: the measured
    /// poses carried over the latency by the controller's own model under the wheel speeds it
    /// commanded meanwhile (a Smith predictor; `sim::closed_loop`). Off (the default, and §6's loop
    /// as the paper describes it): the frame as it was taken, `latency_s` old.
    pub predict_latency: bool,
}

impl Default for CameraParams {
    fn default() -> Self {
        Self {
            period_s: 0.1,
            latency_s: 0.05,
            // Sub-pixel centroid of a fiducial at ≈1 mm per pixel.
            position_noise_std_m: 5e-4,
            // Two fiducials ≈20 cm apart (sheet corners; the robot's spread over its top), each to
            // half a millimetre: ≈0.003 rad.
            angle_noise_std_rad: 0.003,
            seed: 0,
            predict_latency: false,
        }
    }
}

/// Camera parameters that cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CameraError {
    /// A parameter is out of range; its field is its name in [`CameraParams`].
    #[error("camera parameter {0}")]
    InvalidParam(#[from] ParamError),
}

impl CameraParams {
    /// Each field within its range (see the fields' doc lines).
    pub(crate) fn validate(&self) -> Result<(), CameraError> {
        bounds::range("period_s", self.period_s, 1e-3, 10.0, "s")?;
        bounds::range("latency_s", self.latency_s, 0.0, 10.0, "s")?;
        bounds::range(
            "position_noise_std_m",
            self.position_noise_std_m,
            0.0,
            0.1,
            "m",
        )?;
        bounds::range(
            "angle_noise_std_rad",
            self.angle_noise_std_rad,
            0.0,
            1.0,
            "rad",
        )?;
        Ok(())
    }
}

/// One camera frame: noisy poses of the sheet (centre, heading) and of the robot, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    /// When the frame was taken (s).
    pub(crate) taken_at: f64,
    /// When it reaches the controller (s): `taken_at + latency_s`.
    pub(crate) delivered_at: f64,
    pub(crate) paper: Pose2,
    pub(crate) robot: Pose2,
}

impl Frame {
    /// The measured x_R: the measured robot pose relative to the measured sheet pose.
    pub(crate) fn shape(&self) -> Pose2 {
        self.paper.relative(&self.robot)
    }

    /// What the controller sees.
    pub(crate) fn measurement(&self) -> Measurement {
        Measurement {
            paper: self.paper,
            shape: self.shape(),
        }
    }
}

/// The camera. See the module doc.
#[derive(Debug, Clone)]
pub struct Camera {
    params: CameraParams,
    rng: ChaCha8Rng,
    /// Time of frame 0 (s); frame k is taken at `first_s + k·period_s`.
    first_s: f64,
    /// Index of the next frame to take.
    next: u64,
    in_flight: VecDeque<Frame>,
}

impl Camera {
    /// A camera whose first frame is taken at `first_s` (s; may be negative: the world is at rest
    /// before t = 0, so such a frame shows the initial state).
    pub(crate) fn new(params: &CameraParams, first_s: f64) -> Result<Self, CameraError> {
        params.validate()?;
        Ok(Self {
            params: *params,
            rng: ChaCha8Rng::seed_from_u64(params.seed),
            first_s,
            next: 0,
            in_flight: VecDeque::new(),
        })
    }

    pub(crate) fn params(&self) -> &CameraParams {
        &self.params
    }

    /// When the next frame is taken (s).
    pub(crate) fn next_sample_time(&self) -> f64 {
        self.first_s + self.next as f64 * self.params.period_s
    }

    /// When the oldest frame in flight is delivered (s), if any is.
    pub(crate) fn next_delivery_time(&self) -> Option<f64> {
        self.in_flight.front().map(|f| f.delivered_at)
    }

    /// The next time something happens: a frame taken or delivered (s).
    pub(crate) fn next_event_time(&self) -> f64 {
        let s = self.next_sample_time();
        self.next_delivery_time().map_or(s, |d| d.min(s))
    }

    /// Whether a frame is due to be taken at `now` (s).
    pub(crate) fn sample_due(&self, now: f64) -> bool {
        self.next_sample_time() <= now + TIME_EPS_S
    }

    /// Takes the next frame from the true state `truth` and puts it in flight; returns it. The frame
    /// is taken at `truth.time` when that is past its scheduled time (a caller that cannot stop the
    /// world exactly there takes it at the first instant after; the schedule stays on its grid), and
    /// at its scheduled time when that is before t = 0 (the world is at rest before the start).
    pub(crate) fn sample(&mut self, truth: &PlantState) -> Frame {
        let scheduled = self.next_sample_time();
        let taken_at = if scheduled <= 0.0 {
            scheduled
        } else {
            scheduled.max(truth.time)
        };
        self.next += 1;
        let frame = Frame {
            taken_at,
            delivered_at: taken_at + self.params.latency_s,
            paper: self.noisy(&truth.paper),
            robot: self.noisy(&truth.robot),
        };
        self.in_flight.push_back(frame);
        frame
    }

    /// Takes every frame due by `now` from `truth` (for catching up at the start, when several frames
    /// before t = 0 show the same resting state).
    pub(crate) fn sample_due_frames(&mut self, now: f64, truth: &PlantState) {
        while self.sample_due(now) {
            self.sample(truth);
        }
    }

    /// The newest frame delivered by `now`, if any arrived since the last call (older ones that
    /// arrived at the same time are dropped: the controller only wants the newest).
    pub(crate) fn deliver(&mut self, now: f64) -> Option<Frame> {
        let mut newest = None;
        while let Some(f) = self.in_flight.front() {
            if f.delivered_at <= now + TIME_EPS_S {
                newest = self.in_flight.pop_front();
            } else {
                break;
            }
        }
        newest
    }

    fn noisy(&mut self, p: &Pose2) -> Pose2 {
        let mut n = || -> f64 { StandardNormal.sample(&mut self.rng) };
        let (sp, sa) = (
            self.params.position_noise_std_m,
            self.params.angle_noise_std_rad,
        );
        let (dx, dy, da) = (n(), n(), n());
        Pose2::new(p.x + sp * dx, p.y + sp * dy, p.theta + sa * da)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(t: f64) -> PlantState {
        PlantState {
            time: t,
            paper: Pose2::new(0.1, 0.2, 0.3),
            robot: Pose2::new(-0.05, 0.1, 0.5),
        }
    }

    #[test]
    fn frames_arrive_after_the_latency_in_order() {
        let p = CameraParams {
            latency_s: 0.25,
            ..CameraParams::default()
        };
        let mut c = Camera::new(&p, 0.0).unwrap();
        let mut got = Vec::new();
        for k in 0..100 {
            let now = k as f64 * 0.05;
            c.sample_due_frames(now, &truth(now));
            if let Some(f) = c.deliver(now) {
                got.push((now, f.taken_at));
            }
        }
        // Every frame is seen once, 0.25 s after it was taken (rounding of k·0.05: 1e-12 s).
        assert!(got.len() > 40);
        for (now, taken) in &got {
            assert!((now - taken - 0.25).abs() < 1e-9, "{now} {taken}");
        }
        assert!(got.windows(2).all(|w| w[1].1 > w[0].1));
    }

    #[test]
    fn noise_has_the_requested_spread_and_the_seed_reproduces_it() {
        let p = CameraParams {
            latency_s: 0.0,
            ..CameraParams::default()
        };
        let run = |seed: u64| {
            let mut c = Camera::new(&CameraParams { seed, ..p }, 0.0).unwrap();
            (0..20_000)
                .map(|_| c.sample(&truth(0.0)))
                .collect::<Vec<_>>()
        };
        let (a, b, other) = (run(7), run(7), run(8));
        assert_eq!(a, b);
        assert_ne!(a, other);
        let n = a.len() as f64;
        let std = |f: &dyn Fn(&Frame) -> f64, mean: f64| {
            (a.iter().map(|x| (f(x) - mean).powi(2)).sum::<f64>() / n).sqrt()
        };
        let sx = std(&|f| f.paper.x, 0.1);
        let sa = std(&|f| f.robot.theta, 0.5);
        // 20 000 samples: the sample std errs by ≈1/√(2n) = 0.5 %; allow 3 %.
        assert!((sx / p.position_noise_std_m - 1.0).abs() < 0.03, "{sx}");
        assert!((sa / p.angle_noise_std_rad - 1.0).abs() < 0.03, "{sa}");
    }

    #[test]
    fn bad_parameters_are_named() {
        let p = CameraParams {
            period_s: 0.0,
            ..CameraParams::default()
        };
        let e = Camera::new(&p, 0.0).unwrap_err().to_string();
        assert!(e.contains("period_s"), "{e}");
        let p = CameraParams {
            angle_noise_std_rad: f64::NAN,
            ..CameraParams::default()
        };
        assert!(p.validate().is_err());
    }
}
