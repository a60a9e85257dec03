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

impl<F: FnMut(&[f64]) -> Result<f64, Spent>> CostFunction for &Clamped<F> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Self::Param) -> Result<f64, argmin::core::Error> {
        let u: Vec<f64> = u.iter().map(|v| v.clamp(0.0, 1.0)).collect();
        Ok((self.f.borrow_mut())(&u)?)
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

/// How much one fit may spend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Iterations of one Nelder–Mead run at most.
    pub iterations: u64,
    /// Distinct points one fit may ask for (its starts included), across its runs; `None`: each
    /// start runs once, with no restarts.
    pub evaluations: Option<u64>,
}

/// Why a run stopped short: the fit's evaluations are spent.
#[derive(Debug)]
struct Spent;

impl std::fmt::Display for Spent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the fit's evaluations are spent")
    }
}

impl std::error::Error for Spent {}

/// Nelder–Mead (argmin) minimising `f` on the unit cube, from each of `starts` in turn (each with
/// its [`local_simplex`] of `step`, at most `budget.iterations` iterations); `f` is called with
/// points on the cube. With an evaluation budget, the fit then restarts from the best point found
/// with a fresh simplex (Nelder–Mead's simplex degenerates in many dimensions; a restart rebuilds
/// it), the step halved whenever a restart found nothing better than its start, until
/// `budget.evaluations` distinct points have been asked for (a point asked for again is served by
/// `f`'s cache and costs nothing). The coefficients are the standard ones (on the 11-parameter bowl
/// of the tests, Gao and Han's for high dimensions end three to six times further from the optimum
/// at 65 evaluations). Returns the best point any run found (ties: the first) and its cost.
pub fn minimise(
    f: impl FnMut(&[f64]) -> f64,
    starts: &[Vec<f64>],
    step: f64,
    budget: Budget,
) -> Result<(Vec<f64>, f64), String> {
    let seen: RefCell<Option<(Vec<f64>, f64)>> = RefCell::new(None);
    let asked: RefCell<Vec<Vec<u64>>> = RefCell::new(Vec::new());
    let limit = budget.evaluations.unwrap_or(u64::MAX);
    let mut f = f;
    {
        let objective = Clamped {
            f: RefCell::new(|u: &[f64]| -> Result<f64, Spent> {
                let key: Vec<u64> = u.iter().map(|v| v.to_bits()).collect();
                let mut a = asked.borrow_mut();
                if !a.contains(&key) {
                    if a.len() as u64 >= limit {
                        return Err(Spent);
                    }
                    a.push(key);
                }
                drop(a);
                let c = f(u);
                let mut s = seen.borrow_mut();
                if s.as_ref().is_none_or(|(_, b)| c < *b) {
                    *s = Some((u.to_vec(), c));
                }
                Ok(c)
            }),
        };
        let run = |start: &[f64], step: f64| -> Result<bool, String> {
            let simplex = local_simplex(start, step);
            // argmin cannot stop while it builds the simplex: a run starts only if the budget
            // holds the simplex's new points.
            let new = {
                let a = asked.borrow();
                let mut keys: Vec<Vec<u64>> = simplex
                    .iter()
                    .map(|v| v.iter().map(|x| x.clamp(0.0, 1.0).to_bits()).collect())
                    .filter(|k| !a.contains(k))
                    .collect();
                keys.dedup();
                keys.len() as u64
            };
            if asked.borrow().len() as u64 + new > limit {
                return Ok(false);
            }
            let solver = NelderMead::new(simplex)
                .with_sd_tolerance(1e-4)
                .map_err(|e| e.to_string())?;
            match Executor::new(&objective, solver)
                .configure(|s| s.max_iters(budget.iterations))
                .run()
            {
                Ok(_) => Ok(true),
                Err(e) if e.downcast_ref::<Spent>().is_some() => Ok(false),
                Err(e) => Err(e.to_string()),
            }
        };
        let mut going = true;
        for start in starts {
            if !going {
                break;
            }
            going = run(start, step)?;
        }
        let mut step = step;
        // Restarts need a budget to end them; a step of 1e-3 of the range is below any figure's
        // resolution.
        while going && budget.evaluations.is_some() && step > 1e-3 {
            let Some((from, before)) = seen.borrow().clone() else {
                break;
            };
            going = run(&from, step)?;
            let after = seen.borrow().as_ref().map_or(before, |(_, c)| *c);
            if after >= before {
                step /= 2.0;
            }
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

/// Nelder–Mead on the figures of `experiments`, from the best `fit_starts` of the candidates: the
/// design's points and `extra` (points other fits found, evaluated here on these experiments; the
/// hold-out fits get none).
fn fit(
    ev: &mut Evaluator<'_>,
    cal: &Calibration,
    name: &str,
    experiments: Vec<bool>,
    extra: &[Vec<f64>],
) -> Result<Fit, CalibrateError> {
    let figures = cal.fitted_figures(&experiments);
    let phase = format!("fit_{name}");
    let extra_points: Vec<(Vec<f64>, Vec<bool>)> = extra
        .iter()
        .map(|x| (x.clone(), experiments.clone()))
        .collect();
    let extra_rows = ev.evaluate(&phase, &extra_points)?;
    let mut candidates: Vec<&Evaluation> = ev
        .rows()
        .iter()
        .filter(|r| r.phase == "design" || extra_rows.contains(&r.index))
        .collect();
    candidates.sort_by(|a, b| {
        b.log_likelihood(&figures)
            .total_cmp(&a.log_likelihood(&figures))
            .then(a.index.cmp(&b.index))
    });
    let mut starts: Vec<Vec<f64>> = candidates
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
        Budget {
            iterations: cal.design.fit_iterations,
            evaluations: cal.design.fit_evaluations,
        },
    );
    if let Some(e) = error {
        return Err(e);
    }
    result.map_err(CalibrateError::Search)?;
    // The best point this fit saw: its own evaluations, its extra starts and the design's (a
    // hold-out fit has no extra starts, so it sees none of the held-out data).
    seen.extend(&extra_rows);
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
/// budget (without one: its starts, a simplex of d + 1 points each, then about 1.3 evaluations an
/// iteration), the predictions and the hold-out fits' points the fit on everything starts from
/// (one each per group), and the profile.
pub fn planned(cal: &Calibration) -> u64 {
    let groups = cal.groups().len() as u64;
    let (fits, held_out) = if groups > 1 {
        (groups + 1, 2 * groups)
    } else {
        (1, 0)
    };
    let d = cal.parameters.len() as u64;
    let per_fit = cal
        .design
        .fit_evaluations
        .unwrap_or(cal.design.fit_starts as u64 * (d + cal.design.fit_iterations * 13 / 10));
    cal.design.points as u64 + fits * per_fit + held_out + d * cal.design.profile_steps.len() as u64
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
            let f = fit(ev, cal, g, mine.clone(), &[])?;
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
    // The fit on everything may start from what the hold-out fits found.
    let found: Vec<Vec<f64>> = fits.iter().map(|f| ev.rows()[f.best].x.clone()).collect();
    let whole = fit(ev, cal, "all", all.clone(), &found)?;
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

    /// A synthetic negative log-likelihood on 11 parameters (as many as the committed
    /// calibration): a quadratic bowl of unequal curvatures, its minimum inside the cube except
    /// along the last axis, where it lies beyond the range's end (the constrained optimum is on the
    /// face u = 1).
    fn bowl() -> (Vec<f64>, impl Fn(&[f64]) -> f64) {
        let centre: Vec<f64> = vec![
            0.31, 0.72, 0.55, 0.18, 0.86, 0.43, 0.64, 0.27, 0.58, 0.77, 1.2,
        ];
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

    /// The bowl's constrained optimum and its cost.
    fn optimum() -> (Vec<f64>, f64) {
        let (centre, f) = bowl();
        let mut optimum = centre.clone();
        optimum[centre.len() - 1] = 1.0;
        let floor = f(&optimum);
        (optimum, floor)
    }

    #[test]
    fn nelder_mead_from_the_best_design_points_finds_a_known_optimum() {
        let (centre, f) = bowl();
        let d = centre.len();
        let design = ranked_design(&f, d);
        // Run to convergence: each run stops on its tolerance, the restarts refine (3000 points
        // are never reached).
        let budget = Budget {
            iterations: 1000,
            evaluations: Some(3000),
        };
        let (u, cost) = minimise(&f, &design[..3], 0.1, budget).unwrap();
        let (optimum, floor) = optimum();
        // 0.01 of the range on every axis: far finer than the design's strata (1/33).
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

    /// The cost a budget reaches from the best design point, and the distinct points it asked for.
    fn reached(f: &impl Fn(&[f64]) -> f64, budget: Budget) -> (f64, usize) {
        let d = bowl().0.len();
        let design = ranked_design(f, d);
        let mut asked: Vec<Vec<u64>> = Vec::new();
        let (_, cost) = minimise(
            |u: &[f64]| {
                let k: Vec<u64> = u.iter().map(|v| v.to_bits()).collect();
                if !asked.contains(&k) {
                    asked.push(k);
                }
                f(u)
            },
            &design[..1],
            0.1,
            budget,
        )
        .unwrap();
        (cost, asked.len())
    }

    /// The committed file's budget per fit (`scenarios/calibration.toml`'s `[design]`).
    const COMMITTED: Budget = Budget {
        iterations: 200,
        evaluations: Some(65),
    };

    #[test]
    fn the_committed_fit_budget_converges_further_than_one_short_run() {
        let (_, smooth) = bowl();
        let (_, floor) = optimum();
        // The likelihood of success counts is a staircase: the bowl also rounded to steps of 0.05.
        let stairs = |u: &[f64]| (bowl().1(u) / 0.05).floor() * 0.05;
        let d = bowl().0.len();
        for (name, f) in [
            ("bowl", &smooth as &dyn Fn(&[f64]) -> f64),
            ("staircase", &stairs),
        ] {
            let best_design = f(&ranked_design(&f, d)[0]);
            // One run of 12 iterations, no restarts (the budget before evaluations were counted).
            let short = Budget {
                iterations: 12,
                evaluations: None,
            };
            let (short_cost, _) = reached(&f, short);
            let (cost, asked) = reached(&f, COMMITTED);
            // The budget is kept: distinct points asked for, the start included.
            assert!(asked as u64 <= 65, "{name}: {asked} points");
            // Above the optimum by less than a fifth of what the short run leaves, and by less
            // than a tenth of what the design's best does (measured: 0.10 and 0.05 on the bowl).
            assert!(
                cost - floor < 0.2 * (short_cost - floor),
                "{name}: {cost} against the short run's {short_cost} (optimum {floor})"
            );
            assert!(
                cost - floor < 0.1 * (best_design - floor),
                "{name}: {cost} against the design's best {best_design} (optimum {floor})"
            );
        }
    }

    #[test]
    fn restarts_spend_what_a_converged_run_leaves_and_lose_nothing() {
        let (_, f) = bowl();
        let one_run = Budget {
            iterations: 100_000,
            evaluations: None,
        };
        let (single, single_asked) = reached(&f, one_run);
        let budget = single_asked as u64 + 40;
        let (restarted, asked) = reached(
            &f,
            Budget {
                iterations: 100_000,
                evaluations: Some(budget),
            },
        );
        // The run converged on its tolerance before the budget; the restarts used the rest.
        assert!(asked as u64 > single_asked as u64 && asked as u64 <= budget);
        assert!(restarted <= single, "{restarted} against {single}");
    }

    #[test]
    fn a_spent_budget_ends_the_fit_at_its_best_point_so_far() {
        let (_, f) = bowl();
        let mut calls = 0;
        let budget = Budget {
            iterations: 1000,
            evaluations: Some(20),
        };
        let (u, cost) = minimise(
            |u: &[f64]| {
                calls += 1;
                f(u)
            },
            &[vec![0.5; 11]],
            0.1,
            budget,
        )
        .unwrap();
        // 20 distinct points (argmin may ask for one twice: a repeat is served, not counted).
        assert!((20..=24).contains(&calls), "{calls} calls");
        assert_eq!(cost, f(&u));
        assert!(cost < f(&[0.5; 11]));
    }
}
