//! The search: a seeded Latin-hypercube design over the parameters' ranges (every point on every
//! experiment), then Nelder–Mead (argmin) from the design's best points, on the unit cube of the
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

struct Objective<'e, 'a, 'c> {
    ev: RefCell<&'e mut Evaluator<'a>>,
    cal: &'c Calibration,
    experiments: Vec<bool>,
    figures: Vec<bool>,
    phase: String,
    error: RefCell<Option<CalibrateError>>,
    seen: RefCell<Vec<usize>>,
}

/// The cost of a point that could not be evaluated (an I/O error, reported after the search).
const FAILED_COST: f64 = 1e12;

impl CostFunction for &Objective<'_, '_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Self::Param) -> Result<f64, argmin::core::Error> {
        if self.error.borrow().is_some() {
            return Ok(FAILED_COST);
        }
        let x = self.cal.values(u);
        let mut ev = self.ev.borrow_mut();
        match ev.evaluate(&self.phase, &[(x, self.experiments.clone())]) {
            Ok(i) => {
                self.seen.borrow_mut().push(i[0]);
                Ok(-ev.rows()[i[0]].log_likelihood(&self.figures))
            }
            Err(e) => {
                *self.error.borrow_mut() = Some(e);
                Ok(FAILED_COST)
            }
        }
    }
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

/// Nelder–Mead on the figures of `experiments`, from the design's best points.
fn fit(
    ev: &mut Evaluator<'_>,
    cal: &Calibration,
    name: &str,
    experiments: Vec<bool>,
) -> Result<Fit, CalibrateError> {
    let figures: Vec<bool> = cal
        .figures
        .iter()
        .map(|f| experiments[f.experiment])
        .collect();
    let d = cal.parameters.len();
    let phase = format!("fit_{name}");
    let mut design: Vec<&Evaluation> = ev.rows().iter().filter(|r| r.phase == "design").collect();
    design.sort_by(|a, b| {
        b.log_likelihood(&figures)
            .total_cmp(&a.log_likelihood(&figures))
            .then(a.index.cmp(&b.index))
    });
    let mut simplex: Vec<Vec<f64>> = design.iter().take(d + 1).map(|r| unit(cal, &r.x)).collect();
    let first = simplex.first().cloned().unwrap_or_else(|| vec![0.5; d]);
    let mut j = 0;
    while simplex.len() < d + 1 {
        let mut v = first.clone();
        v[j % d] = if v[j % d] + 0.15 <= 1.0 {
            v[j % d] + 0.15
        } else {
            v[j % d] - 0.15
        };
        simplex.push(v);
        j += 1;
    }
    let objective = Objective {
        ev: RefCell::new(ev),
        cal,
        experiments: experiments.clone(),
        figures: figures.clone(),
        phase: phase.clone(),
        error: RefCell::new(None),
        seen: RefCell::new(Vec::new()),
    };
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-3)
        .map_err(|e| CalibrateError::Search(e.to_string()))?;
    let iterations = cal.design.fit_iterations;
    let result = Executor::new(&objective, solver)
        .configure(|s| s.max_iters(iterations))
        .run();
    if let Some(e) = objective.error.borrow_mut().take() {
        return Err(e);
    }
    result.map_err(|e| CalibrateError::Search(e.to_string()))?;
    let seen = objective.seen.into_inner();
    let ev = objective.ev.into_inner();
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
/// iterations (about 1.3 evaluations each), the predictions and the profile.
pub fn planned(cal: &Calibration) -> u64 {
    let groups = cal.groups().len() as u64;
    let fits = groups + 1;
    let d = cal.parameters.len() as u64;
    cal.design.points as u64
        + fits * (cal.design.fit_iterations * 13 / 10)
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
}
