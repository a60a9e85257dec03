//! The search: a seeded Latin-hypercube design over the parameters' ranges (every point on every
//! experiment; its size a multiple of the parameter count), then Nelder–Mead (argmin) from each of
//! the design's best few points, each with a small simplex around it, on the unit cube of the
//! ranges (a step outside is clamped onto the range's end, so every value evaluated lies in its
//! range). Hold-out: a fit on each group of experiments alone, whose best point then predicts the
//! other groups; then a fit on everything (the calibrated robot), and the likelihood along each
//! parameter around its best point (the profile).
//!
//! Not here: running a point (`evaluate`), writing the outputs (`output`).

use std::cell::RefCell;

use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::evaluate::{Evaluation, Evaluator};
use super::spec::Calibration;
use super::CalibrateError;

/// `n` points of a Latin hypercube in [0, 1]^d: each axis cut into n strata, each stratum used
/// once, a uniform point inside it.
pub fn latin_hypercube(n: usize, d: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4c48_5344_4553_4947);
    let axes: Vec<Vec<f64>> = (0..d)
        .map(|_| {
            let mut strata: Vec<usize> = (0..n).collect();
            strata.shuffle(&mut rng);
            strata
                .iter()
                .map(|s| (*s as f64 + rng.random::<f64>()) / n as f64)
                .collect()
        })
        .collect();
    (0..n)
        .map(|i| axes.iter().map(|a| a[i]).collect())
        .collect()
}

/// One fit's outcome.
#[derive(Debug, Clone)]
pub struct Fit {
    /// `all`, or the group it was fitted on.
    pub name: String,
    /// Which experiments it used.
    pub experiments: Vec<bool>,
    /// The figures of those experiments.
    pub figures: Vec<bool>,
    /// The row of its best point.
    pub best: usize,
    /// The best point's log-likelihood on the fit's figures.
    pub log_likelihood: f64,
    /// Rows it evaluated or reused (the design's included).
    pub evaluations: usize,
}

/// A held-out prediction: the best point of the fit on `fitted_on`, evaluated on the others.
#[derive(Debug, Clone)]
pub struct Prediction {
    /// The group the fit used.
    pub fitted_on: String,
    /// The row with the held-out experiments.
    pub row: usize,
    /// The held-out experiments.
    pub experiments: Vec<bool>,
}

/// What the search found.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The hold-out fits (one per group), then the fit on everything.
    pub fits: Vec<Fit>,
    /// The held-out predictions, one per group.
    pub predictions: Vec<Prediction>,
    /// Rows of the profile around the best point of the fit on everything, per parameter.
    pub profile: Vec<Vec<usize>>,
}

/// The cost of a point that could not be evaluated (an I/O error, reported after the search).
const FAILED_COST: f64 = 1e12;

/// A cost function on the unit cube for argmin: `f` sees each point clamped onto the cube, so a
/// Nelder–Mead step outside it is evaluated at the nearest face.
struct Clamped<F> {
    f: RefCell<F>,
}

impl<F: FnMut(&[f64]) -> f64> CostFunction for &Clamped<F> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Self::Param) -> Result<f64, argmin::core::Error> {
        let u: Vec<f64> = u.iter().map(|v| v.clamp(0.0, 1.0)).collect();
        Ok((self.f.borrow_mut())(&u))
    }
}

/// The starting simplex around `start` on the unit cube: `start` and one vertex per axis, `step`
/// along it (backwards where forwards would leave the cube).
pub fn local_simplex(start: &[f64], step: f64) -> Vec<Vec<f64>> {
    let mut simplex = vec![start.to_vec()];
    for j in 0..start.len() {
        let mut v = start.to_vec();
        v[j] = if v[j] + step <= 1.0 {
            v[j] + step
        } else {
            v[j] - step
        };
        simplex.push(v);
    }
    simplex
}

/// Nelder–Mead (argmin) minimising `f` on the unit cube, from each of `starts` in turn (each with
/// its [`local_simplex`] of `step`, at most `iterations` iterations); `f` is called with points on
/// the cube. Returns the best point any start found (ties: the first) and its cost.
pub fn minimise(
    f: impl FnMut(&[f64]) -> f64,
    starts: &[Vec<f64>],
    step: f64,
    iterations: u64,
) -> Result<(Vec<f64>, f64), String> {
    let seen: RefCell<Option<(Vec<f64>, f64)>> = RefCell::new(None);
    let mut f = f;
    {
        let objective = Clamped {
            f: RefCell::new(|u: &[f64]| {
                let c = f(u);
                let mut s = seen.borrow_mut();
                if s.as_ref().is_none_or(|(_, b)| c < *b) {
                    *s = Some((u.to_vec(), c));
                }
                c
            }),
        };
        for start in starts {
            let solver = NelderMead::new(local_simplex(start, step))
                .with_sd_tolerance(1e-4)
                .map_err(|e| e.to_string())?;
            Executor::new(&objective, solver)
                .configure(|s| s.max_iters(iterations))
                .run()
                .map_err(|e| e.to_string())?;
        }
    }
    seen.into_inner()
        .ok_or_else(|| "no point was evaluated".to_string())
}

fn unit(cal: &Calibration, x: &[f64]) -> Vec<f64> {
    cal.parameters
        .iter()
        .zip(x)
        .map(|(p, v)| (v - p.low) / (p.high - p.low))
        .collect()
}

/// The best of `rows` for these figures (ties: the earlier row).
fn best_of<'r>(rows: impl Iterator<Item = &'r Evaluation>, figures: &[bool]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for r in rows {
        let ll = r.log_likelihood(figures);
        if best.is_none_or(|(_, b)| ll > b) {
            best = Some((r.index, ll));
        }
    }
    best.map(|(i, _)| i)
}

/// Nelder–Mead on the figures of `experiments`, from the design's best `fit_starts` points.
fn fit(
    ev: &mut Evaluator<'_>,
    cal: &Calibration,
    name: &str,
    experiments: Vec<bool>,
) -> Result<Fit, CalibrateError> {
    let figures = cal.fitted_figures(&experiments);
    let phase = format!("fit_{name}");
    let mut design: Vec<&Evaluation> = ev.rows().iter().filter(|r| r.phase == "design").collect();
    design.sort_by(|a, b| {
        b.log_likelihood(&figures)
            .total_cmp(&a.log_likelihood(&figures))
            .then(a.index.cmp(&b.index))
    });
    let mut starts: Vec<Vec<f64>> = design
        .iter()
        .take(cal.design.fit_starts)
        .map(|r| unit(cal, &r.x))
        .collect();
    if starts.is_empty() {
        starts.push(vec![0.5; cal.parameters.len()]);
    }
    let mut error: Option<CalibrateError> = None;
    let mut seen: Vec<usize> = Vec::new();
    let cost = |u: &[f64]| {
        if error.is_some() {
            return FAILED_COST;
        }
        match ev.evaluate(&phase, &[(cal.values(u), experiments.clone())]) {
            Ok(i) => {
                seen.push(i[0]);
                -ev.rows()[i[0]].log_likelihood(&figures)
            }
            Err(e) => {
                error = Some(e);
                FAILED_COST
            }
        }
    };
    let result = minimise(
        cost,
        &starts,
        cal.design.simplex_step,
        cal.design.fit_iterations,
    );
    if let Some(e) = error {
        return Err(e);
    }
    result.map_err(CalibrateError::Search)?;
    // The best point this fit saw: its own evaluations and the design's (never a point another
    // fit found, so a held-out fit sees none of the held-out data).
    let best = best_of(
        ev.rows()
            .iter()
            .filter(|r| r.phase == "design" || seen.contains(&r.index)),
        &figures,
    )
    .ok_or_else(|| CalibrateError::Search("no point was evaluated".into()))?;
    let mut used = seen;
    used.extend(
        ev.rows()
            .iter()
            .filter(|r| r.phase == "design")
            .map(|r| r.index),
    );
    used.sort_unstable();
    used.dedup();
    Ok(Fit {
        name: name.to_string(),
        log_likelihood: ev.rows()[best].log_likelihood(&figures),
        experiments,
        figures,
        best,
        evaluations: used.len(),
    })
}

/// The number of evaluations the search plans (for the progress bar): the design, each fit's
/// starts (a simplex of d + 1 points, then about 1.3 evaluations an iteration), the predictions and
/// the profile.
pub fn planned(cal: &Calibration) -> u64 {
    let groups = cal.groups().len() as u64;
    let fits = groups + 1;
    let d = cal.parameters.len() as u64;
    let per_start = d + cal.design.fit_iterations * 13 / 10;
    cal.design.points as u64
        + fits * cal.design.fit_starts as u64 * per_start
        + groups
        + d * cal.design.profile_steps.len() as u64
}

/// Runs the whole search.
pub fn run(ev: &mut Evaluator<'_>, cal: &Calibration) -> Result<Outcome, CalibrateError> {
    let d = cal.parameters.len();
    let all = vec![true; cal.experiments.len()];
    let design: Vec<(Vec<f64>, Vec<bool>)> = latin_hypercube(cal.design.points, d, cal.seed)
        .iter()
        .map(|u| (cal.values(u), all.clone()))
        .collect();
    ev.evaluate("design", &design)?;

    let groups = cal.groups();
    let mut fits = Vec::new();
    let mut predictions = Vec::new();
    if groups.len() > 1 {
        for g in &groups {
            let mine: Vec<bool> = cal.experiments.iter().map(|e| &e.group == g).collect();
            let f = fit(ev, cal, g, mine.clone())?;
            let others: Vec<bool> = mine.iter().map(|m| !m).collect();
            let x = ev.rows()[f.best].x.clone();
            let row = ev.evaluate(&format!("predict_from_{g}"), &[(x, others.clone())])?[0];
            predictions.push(Prediction {
                fitted_on: g.clone(),
                row,
                experiments: others,
            });
            fits.push(f);
        }
    }
    let whole = fit(ev, cal, "all", all.clone())?;
    let best_u = unit(cal, &ev.rows()[whole.best].x);
    fits.push(whole);

    let mut points = Vec::new();
    for j in 0..d {
        for s in &cal.design.profile_steps {
            let mut u = best_u.clone();
            u[j] = (u[j] + s).clamp(0.0, 1.0);
            points.push((cal.values(&u), all.clone()));
        }
    }
    let rows = ev.evaluate("profile", &points)?;
    let per = cal.design.profile_steps.len();
    let profile = (0..d)
        .map(|j| rows[j * per..(j + 1) * per].to_vec())
        .collect();
    Ok(Outcome {
        fits,
        predictions,
        profile,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_latin_hypercube_uses_each_stratum_of_each_axis_once() {
        let pts = latin_hypercube(7, 3, 5);
        for j in 0..3 {
            let mut s: Vec<usize> = pts.iter().map(|p| (p[j] * 7.0).floor() as usize).collect();
            s.sort_unstable();
            assert_eq!(s, (0..7).collect::<Vec<_>>());
        }
        assert_eq!(pts, latin_hypercube(7, 3, 5));
        assert_ne!(pts, latin_hypercube(7, 3, 6));
    }

    /// A synthetic negative log-likelihood on 8 parameters (as many as the committed calibration):
    /// a quadratic bowl of unequal curvatures, its minimum inside the cube except along the last
    /// axis, where it lies beyond the range's end (the constrained optimum is on the face u = 1).
    fn bowl() -> (Vec<f64>, impl Fn(&[f64]) -> f64) {
        let centre: Vec<f64> = vec![0.31, 0.72, 0.55, 0.18, 0.86, 0.43, 0.64, 1.2];
        let c = centre.clone();
        let f = move |u: &[f64]| {
            u.iter()
                .zip(&c)
                .enumerate()
                .map(|(j, (a, b))| (1.0 + j as f64 / 2.0) * (a - b).powi(2))
                .sum::<f64>()
        };
        (centre, f)
    }

    fn ranked_design(f: &impl Fn(&[f64]) -> f64, d: usize) -> Vec<Vec<f64>> {
        let mut design = latin_hypercube(3 * d, d, 1);
        design.sort_by(|a, b| f(a).total_cmp(&f(b)));
        design
    }

    #[test]
    fn nelder_mead_from_the_best_design_points_finds_a_known_optimum() {
        let (centre, f) = bowl();
        let d = centre.len();
        let design = ranked_design(&f, d);
        let (u, cost) = minimise(&f, &design[..3], 0.1, 400).unwrap();
        // The constrained optimum: the centre, with the last axis on its face.
        let mut optimum = centre.clone();
        optimum[d - 1] = 1.0;
        let floor = f(&optimum);
        // 0.01 of the range on every axis: far finer than the design's strata (1/24).
        for (j, (a, b)) in u.iter().zip(&optimum).enumerate() {
            assert!((a - b).abs() < 0.01, "axis {j}: {a} against {b}");
        }
        // What 0.01 on every axis allows at most: Σ curvature × 0.01².
        let allowed: f64 = (0..d).map(|j| (1.0 + j as f64 / 2.0) * 1e-4).sum();
        assert!(
            cost - floor < allowed,
            "{cost} against the optimum's {floor}"
        );
        assert!(u.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn the_committed_fit_budget_improves_on_the_design() {
        // The full calibration's budget: 3 design points per parameter, one start of 12
        // iterations. It must end well below the design's best, not at a design point.
        let (centre, f) = bowl();
        let d = centre.len();
        let design = ranked_design(&f, d);
        let best_design = f(&design[0]);
        let mut calls = 0;
        let (_, cost) = minimise(
            |u: &[f64]| {
                calls += 1;
                f(u)
            },
            &design[..1],
            0.1,
            12,
        )
        .unwrap();
        assert!(
            cost < 0.5 * best_design,
            "{cost} against the design's best {best_design}"
        );
        // The simplex (d + 1 points) and one to d + 2 evaluations an iteration.
        assert!(calls <= d + 1 + 12 * (d + 2), "{calls} evaluations");
    }
}
