//! Where two runs of one trial part: their true poses compared camera frame by camera frame, the
//! frame from which they stay apart by more than a tolerance, and how far apart they were over the
//! time before it, or before the first loss of dual-differential drive where that comes first
//! (after it nothing steers the robot, and the runs drift apart by themselves). The step-accuracy yardstick (`cargo bench --bench step_accuracy -- --cloud`)
//! sizes its probes of the reference's determinacy by that difference.
//!
//! Not here: running the trials, or judging their metrics.

use super::TrajectoryRow;
use crate::model::wrap_angle;

/// The true poses of one row: time (s), the sheet (x_P, y_P in m, θ_P in rad) and the robot on
/// the sheet (x_R, y_R in m, θ_R in rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePoses {
    /// Time of the row (s).
    pub t: f64,
    /// The sheet's pose in the world (m, m, rad).
    pub sheet: [f64; 3],
    /// The robot's pose on the sheet (m, m, rad).
    pub robot: [f64; 3],
    /// Whether dual-differential drive has been lost at or before this frame.
    pub lost: bool,
}

impl From<&TrajectoryRow> for FramePoses {
    fn from(r: &TrajectoryRow) -> Self {
        Self {
            t: r.t,
            sheet: [r.x_p, r.y_p, r.theta_p],
            robot: [r.x_r, r.y_r, r.theta_r],
            lost: r.loss_time.is_some(),
        }
    }
}

impl FramePoses {
    /// How far apart two frames' poses are: the larger of the sheet centres' distance and the
    /// robot positions' on the sheet (m), and the larger of the sheet's and the robot's heading
    /// differences (rad).
    pub fn difference(&self, other: &Self) -> (f64, f64) {
        let distance = |a: &[f64; 3], b: &[f64; 3]| (a[0] - b[0]).hypot(a[1] - b[1]);
        let heading = |a: &[f64; 3], b: &[f64; 3]| wrap_angle(a[2] - b[2]).abs();
        (
            distance(&self.sheet, &other.sheet).max(distance(&self.robot, &other.robot)),
            heading(&self.sheet, &other.sheet).max(heading(&self.robot, &other.robot)),
        )
    }
}

/// Where two runs part, and how far apart they were before it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parting {
    /// The frame from which the runs stay apart by more than the tolerance to their last common
    /// frame (s); else the first frame apart by more, if any (then `lasting` is false).
    pub onset_s: Option<f64>,
    /// Whether the runs stay apart from `onset_s` to their last common frame.
    pub lasting: bool,
    /// The first frame at which the runs are apart at all (s), lasting or not.
    pub first_apart_s: Option<f64>,
    /// The first frame at which either run has lost its drive, if that is before the onset or
    /// there is no onset (s).
    pub loss_s: Option<f64>,
    /// The median position difference over the window's frames (m): the frames within the
    /// tolerance in the window before the onset, or before `loss_s` when there is one; every
    /// common frame when there is neither. The lower median: of an even count, the smaller middle
    /// value.
    pub position_m: f64,
    /// The median heading difference over the same frames (rad).
    pub angle_rad: f64,
    /// The largest position difference over the same frames (m).
    pub position_max_m: f64,
    /// The largest heading difference over the same frames (rad).
    pub angle_max_rad: f64,
}

impl Parting {
    /// When the runs first depart from each other (s): the first frame apart, or the first loss
    /// of drive before the onset if that is earlier.
    pub fn departure_s(&self) -> Option<f64> {
        match (self.first_apart_s, self.loss_s) {
            (Some(a), Some(l)) => Some(a.min(l)),
            (a, l) => a.or(l),
        }
    }
}

impl std::fmt::Display for Parting {
    /// `the runs part at 19.70 s (apart from there on); over the second before: median 38.0 µm,
    /// 0.0900° (largest 40.8 µm, 0.0947°)`, the window's length as given to [`parting`] left out.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.onset_s, self.lasting) {
            (Some(t), true) => write!(f, "the runs part at {t:.2} s (apart from there on)")?,
            (Some(t), false) => write!(
                f,
                "the runs are first apart at {t:.2} s (and come back within the tolerance)"
            )?,
            (None, _) => write!(
                f,
                "the runs stay within the tolerance at every common frame"
            )?,
        }
        match (self.loss_s, self.onset_s) {
            (Some(t), _) => write!(f, "; before the first loss of drive at {t:.2} s")?,
            (None, Some(_)) => write!(f, "; before it")?,
            (None, None) => write!(f, "; over them")?,
        }
        write!(
            f,
            ": median {:.1} µm, {:.4}° (largest {:.1} µm, {:.4}°)",
            self.position_m * 1e6,
            self.angle_rad.to_degrees(),
            self.position_max_m * 1e6,
            self.angle_max_rad.to_degrees()
        )
    }
}

/// How far apart in time two runs' frames may be and still be compared (s). An open-loop replay
/// logs a frame at the end of the piece of ω(t) in which it is delivered, and a fixed-step run
/// replays pieces as long as its step, which a command's length divides into equal parts, so its
/// frames lie up to one step (0.25 ms or less for a reference) off the default's 20 ms grid: at
/// the hexagon's 1.2 cm/s that moves a pose by 3 µm, against the target's 0.5 mm. A frame
/// interval (0.1 s) is far beyond it.
pub(crate) const ALIGNMENT_S: f64 = 1e-3;

/// The frames of `a` and `b` at the same time (within [`ALIGNMENT_S`]), in order; a frame that
/// has none in the other run is left out.
pub(crate) fn paired<'a>(
    a: &'a [FramePoses],
    b: &'a [FramePoses],
) -> Vec<(&'a FramePoses, &'a FramePoses)> {
    let mut out = Vec::with_capacity(a.len().min(b.len()));
    let mut j = 0;
    for fa in a {
        while j < b.len() && b[j].t < fa.t - ALIGNMENT_S {
            j += 1;
        }
        match b.get(j) {
            Some(fb) if (fb.t - fa.t).abs() <= ALIGNMENT_S => {
                out.push((fa, fb));
                j += 1;
            }
            Some(_) => {}
            None => break,
        }
    }
    out
}

/// Where runs `a` and `b` part, their frames compared where both have one at the same time
/// (`paired`): apart is a position difference over `tolerance_m` or a heading difference over
/// `tolerance_rad` ([`FramePoses::difference`]); the difference before the onset (or before an
/// earlier loss of drive) is taken over the frames within `window_s` before it that are within the
/// tolerance (an earlier excursion that came back is not the default's size there), as the median
/// (what the runs typically differ by, not a moment in a fast motion) and the largest.
pub fn parting(
    a: &[FramePoses],
    b: &[FramePoses],
    tolerance_m: f64,
    tolerance_rad: f64,
    window_s: f64,
) -> Parting {
    let compared = paired(a, b);
    let frames: Vec<(f64, (f64, f64))> = compared
        .iter()
        .map(|(fa, fb)| (fa.t, fa.difference(fb)))
        .collect();
    let apart = |(p, q): (f64, f64)| p > tolerance_m || q > tolerance_rad;
    let (onset, lasting) = match frames.iter().rposition(|(_, d)| !apart(*d)) {
        Some(k) if k + 1 < frames.len() => (Some(k + 1), true),
        None if !frames.is_empty() => (Some(0), true),
        _ => (frames.iter().position(|(_, d)| apart(*d)), false),
    };
    let lost = compared
        .iter()
        .position(|(fa, fb)| fa.lost || fb.lost)
        .filter(|&l| onset.is_none_or(|k| l < k));
    let before = match lost.or(onset) {
        // 1e-9 s: a frame exactly `window_s` before the onset is in the window.
        Some(k) => {
            let from = frames[k].0 - window_s - 1e-9;
            let first = frames[..k].partition_point(|(t, _)| *t < from);
            &frames[first..k]
        }
        None => &frames[..],
    };
    let inside: Vec<(f64, f64)> = before
        .iter()
        .map(|(_, d)| *d)
        .filter(|d| !apart(*d))
        .collect();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len().saturating_sub(1) / 2).copied().unwrap_or(0.0)
    };
    let largest = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let (positions, angles): (Vec<f64>, Vec<f64>) = inside.into_iter().unzip();
    Parting {
        onset_s: onset.map(|k| frames[k].0),
        lasting,
        first_apart_s: frames.iter().find(|(_, d)| apart(*d)).map(|(t, _)| *t),
        loss_s: lost.map(|l| frames[l].0),
        position_max_m: largest(&positions),
        angle_max_rad: largest(&angles),
        position_m: median(positions),
        angle_rad: median(angles),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames every 0.1 s for 3 s: the sheet's x and the robot's heading as `f(t)` gives them.
    fn run(f: impl Fn(f64) -> (f64, f64)) -> Vec<FramePoses> {
        (0..=30)
            .map(|i| {
                let t = 0.1 * i as f64;
                let (x, th) = f(t);
                FramePoses {
                    t,
                    sheet: [x, 0.0, 0.0],
                    robot: [0.0, 0.0, th],
                    lost: false,
                }
            })
            .collect()
    }

    const TOL_M: f64 = 5e-4;
    const TOL_RAD: f64 = 1e-3;

    /// `t` is the frame at `at` (s), to rounding.
    fn at(t: f64, at: f64) -> bool {
        (t - at).abs() < 1e-9
    }

    #[test]
    fn the_onset_is_where_the_runs_stay_apart_and_the_size_is_the_second_before() {
        let reference = run(|_| (0.0, 0.0));
        // 10 µm apart until 1.0 s and 30 µm from there, with a 0.4 mm moment at 1.5 s and an
        // excursion of 1 mm at 1.2 s that comes back; 20 µm from 1.65 s; apart for good from
        // 2.0 s.
        let default = run(|t| {
            let x = if t >= 1.95 {
                2e-3
            } else if at(t, 1.2) {
                1e-3
            } else if at(t, 1.5) {
                4e-4
            } else if t >= 1.65 {
                2e-5
            } else if t >= 0.95 {
                3e-5
            } else {
                1e-5
            };
            (x, 0.0)
        });
        let p = parting(&default, &reference, TOL_M, TOL_RAD, 1.0);
        assert!(p.lasting);
        assert!(at(p.onset_s.unwrap(), 2.0), "{p:?}");
        assert!(at(p.first_apart_s.unwrap(), 1.2), "{p:?}");
        // The window is 1.0–1.9 s without the excursion: 30 µm ×5, 20 µm ×3, 0.4 mm once; the
        // median 30 µm, the largest 0.4 mm.
        assert_eq!((p.position_m, p.position_max_m), (3e-5, 4e-4), "{p:?}");
        assert_eq!((p.angle_rad, p.angle_max_rad), (0.0, 0.0));
        // A shorter window (1.6–1.9 s): 30 µm once, 20 µm three times.
        let p = parting(&default, &reference, TOL_M, TOL_RAD, 0.4);
        assert_eq!(p.position_m, 2e-5, "{p:?}");
        assert_eq!(p.loss_s, None);
    }

    #[test]
    fn a_loss_of_drive_before_the_onset_ends_the_window() {
        let mut reference = run(|_| (0.0, 0.0));
        // 10 µm apart until the reference loses its drive at 1.2 s, then drifting apart by 0.3 mm
        // a frame: apart for good from 1.4 s.
        let mut default = run(|t| (1e-5 + 3e-3 * (t - 1.15).max(0.0), 0.0));
        for f in reference.iter_mut().filter(|f| f.t > 1.15) {
            f.lost = true;
        }
        let p = parting(&default, &reference, TOL_M, TOL_RAD, 1.0);
        assert!(
            p.lasting && (p.onset_s.unwrap() - 1.4).abs() < 1e-9,
            "{p:?}"
        );
        assert!((p.loss_s.unwrap() - 1.2).abs() < 1e-9, "{p:?}");
        // The runs depart at the loss, before they are apart (1.4 s).
        assert!((p.first_apart_s.unwrap() - 1.4).abs() < 1e-9, "{p:?}");
        assert!((p.departure_s().unwrap() - 1.2).abs() < 1e-9, "{p:?}");
        // The window is 0.2–1.1 s, before the loss: the drift after it does not count.
        assert_eq!(p.position_m, 1e-5, "{p:?}");
        // A loss after the onset changes nothing.
        for f in reference.iter_mut() {
            f.lost = f.t > 2.05;
        }
        for f in default.iter_mut().filter(|f| f.t > 2.05) {
            f.lost = true;
        }
        let p = parting(&default, &reference, TOL_M, TOL_RAD, 1.0);
        // The window is 0.4–1.3 s: the drift's 0.46 mm at 1.3 s is its largest.
        assert_eq!(p.loss_s, None);
        assert!((p.position_max_m - 4.6e-4).abs() < 1e-12, "{p:?}");
    }

    #[test]
    fn a_heading_apart_counts_and_a_transient_is_the_onset_when_nothing_lasts() {
        let reference = run(|_| (0.0, 0.0));
        // The robot's heading 2 mrad off at 1.2 s only, 0.5 mrad before.
        let default = run(|t| (0.0, if (t - 1.2).abs() < 1e-9 { 2e-3 } else { 5e-4 }));
        let p = parting(&default, &reference, TOL_M, TOL_RAD, 1.0);
        assert!(!p.lasting);
        assert!((p.onset_s.unwrap() - 1.2).abs() < 1e-9, "{p:?}");
        assert_eq!(p.angle_rad, 5e-4);
        // Never apart: no onset, the differences over every frame (0–3 µm, 1.5 µm at 1.5 s).
        let close = run(|t| (1e-6 * t, 0.0));
        let p = parting(&close, &reference, TOL_M, TOL_RAD, 1.0);
        assert_eq!(p.onset_s, None);
        assert!((p.position_max_m - 3e-6).abs() < 1e-12, "{p:?}");
        assert!((p.position_m - 1.5e-6).abs() < 1e-12, "{p:?}");
    }

    #[test]
    fn frames_a_step_off_each_other_are_compared() {
        let reference = run(|_| (0.0, 0.0));
        // A fine fixed-step run's frames up to a step (here 0.2 ms) off the default's from 1.0 s
        // on, and apart for good from 2.5 s: still the same frames.
        let mut default = run(|t| (if t > 2.45 { 1e-2 } else { 1e-5 }, 0.0));
        for f in default.iter_mut().filter(|f| f.t > 0.95) {
            f.t += 2e-4;
        }
        let p = parting(&default, &reference, TOL_M, TOL_RAD, 1.0);
        assert!(
            p.lasting && (p.onset_s.unwrap() - 2.5002).abs() < 1e-9,
            "{p:?}"
        );
        assert_eq!(paired(&default, &reference).len(), reference.len());
        // A frame missing in one run leaves the others paired.
        let mut gappy = reference.clone();
        gappy.remove(12);
        assert_eq!(paired(&default, &gappy).len(), reference.len() - 1);
    }

    #[test]
    fn frames_are_compared_only_while_both_runs_have_them_at_the_same_time() {
        let reference = run(|_| (0.0, 0.0));
        let mut default = run(|t| (if t > 2.5 { 1e-2 } else { 1e-5 }, 0.0));
        // The default's frames shift after 2.0 s (a run that stopped at a loss, say): those
        // frames, apart as they are, are not compared.
        for f in default.iter_mut().filter(|f| f.t > 2.05) {
            f.t += 0.05;
        }
        let p = parting(&default, &reference, TOL_M, TOL_RAD, 1.0);
        assert_eq!(p.onset_s, None, "{p:?}");
        assert_eq!(p.position_m, 1e-5);
        // Apart from the start: the onset is the first frame and nothing comes before it.
        let far = run(|_| (1e-2, 0.0));
        let p = parting(&far, &reference, TOL_M, TOL_RAD, 1.0);
        assert_eq!((p.onset_s, p.lasting, p.position_m), (Some(0.0), true, 0.0));
    }
}
