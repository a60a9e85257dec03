//! Summary statistics of a batch: per metric n, mean, std, min, median, p95, max, and success rates
//! with Wilson 95 % intervals; Fisher's exact test on two rates.
//!
//! Not here: which columns are summarised (`batch::summary`), reading or writing files.

use serde::{Deserialize, Serialize};

/// One row of `summary.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// The scenario the batch ran (so a summary alone can be checked against another).
    pub(crate) scenario: String,
    pub(crate) metric: String,
    pub(crate) n: usize,
    pub(crate) mean: Option<f64>,
    pub(crate) std: Option<f64>,
    pub(crate) min: Option<f64>,
    pub(crate) median: Option<f64>,
    /// The 95th percentile (linear interpolation between order statistics), for numeric metrics.
    pub p95: Option<f64>,
    pub(crate) max: Option<f64>,
    /// For yes/no metrics: how many were yes.
    pub(crate) successes: Option<usize>,
    pub(crate) rate: Option<f64>,
    pub(crate) wilson_low: Option<f64>,
    pub(crate) wilson_high: Option<f64>,
}

/// Quantile by linear interpolation between order statistics (type 7, the default of R and NumPy).
/// Infinite order statistics stand as they are: a quantile that falls on or next to ±inf is that
/// infinity, never the NaN that `0 × (inf − inf)` or `−inf + inf` would give.
pub(crate) fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    let (a, b) = (sorted[lo], sorted[hi]);
    let f = h - lo as f64;
    if f == 0.0 || a == b || a.is_infinite() {
        a
    } else if b.is_infinite() {
        b
    } else {
        a + f * (b - a)
    }
}

impl SummaryRow {
    /// A row of `metric` over `n` values with every statistic still empty.
    fn empty(metric: &str, n: usize) -> Self {
        Self {
            scenario: String::new(),
            metric: metric.to_string(),
            n,
            mean: None,
            std: None,
            min: None,
            median: None,
            p95: None,
            max: None,
            successes: None,
            rate: None,
            wilson_low: None,
            wilson_high: None,
        }
    }
}

/// Summary of a numeric metric; NaN values (a trial that could not measure it) are left out of n.
pub(crate) fn numeric(metric: &str, values: &[f64]) -> SummaryRow {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let mut row = SummaryRow::empty(metric, n);
    if n == 0 {
        return row;
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    row.mean = Some(mean);
    row.std = (n > 1)
        .then(|| (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
    row.min = v.first().copied();
    row.max = v.last().copied();
    row.median = Some(quantile(&v, 0.5));
    row.p95 = Some(quantile(&v, 0.95));
    row
}

/// Fisher's exact test on a 2×2 table: base k1 of n1 successes, candidate k2 of n2. Returns the
/// one-sided p-value that the candidate's success rate is lower (P of a table at least as extreme in
/// that direction, given the margins), or `None` when a count of successes exceeds its trials.
///
/// In log space and linear in n1 + n2: ln k! is tabulated once (by summing logs, exact to rounding),
/// and the hypergeometric terms are summed by log-sum-exp, so no term underflows before it is added.
pub(crate) fn fisher_lower(k1: usize, n1: usize, k2: usize, n2: usize) -> Option<f64> {
    if k1 > n1 || k2 > n2 {
        return None;
    }
    if n1 == 0 || n2 == 0 {
        return Some(1.0);
    }
    let (n, k) = (n1 + n2, k1 + k2);
    let mut ln_fact = Vec::with_capacity(n + 1);
    ln_fact.push(0.0f64);
    for i in 1..=n {
        ln_fact.push(ln_fact[i - 1] + (i as f64).ln());
    }
    let ln_choose = |a: usize, b: usize| ln_fact[a] - ln_fact[b] - ln_fact[a - b];
    let denom = ln_choose(n, k);
    // X = candidate successes, hypergeometric with k − X ≤ n1; sum P(X = x) for x ≤ k2.
    let lo = k.saturating_sub(n1);
    let terms: Vec<f64> = (lo..=k2)
        .map(|x| ln_choose(n2, x) + ln_choose(n1, k - x) - denom)
        .collect();
    let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if top == f64::NEG_INFINITY {
        return Some(0.0);
    }
    let sum: f64 = terms.iter().map(|t| (t - top).exp()).sum();
    Some((top + sum.ln()).exp().min(1.0))
}

/// Wilson score interval for k successes in n at 95 % (z = 1.959964).
pub(crate) fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054_f64;
    let (nf, p) = (n as f64, k as f64 / n as f64);
    let denom = 1.0 + z * z / nf;
    let centre = (p + z * z / (2.0 * nf)) / denom;
    let half = z * ((p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt()) / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Summary of a yes/no metric.
pub(crate) fn rate(metric: &str, values: &[bool]) -> SummaryRow {
    let n = values.len();
    let k = values.iter().filter(|v| **v).count();
    let (lo, hi) = wilson(k, n);
    SummaryRow {
        successes: Some(k),
        rate: (n > 0).then(|| k as f64 / n as f64),
        wilson_low: Some(lo),
        wilson_high: Some(hi),
        ..SummaryRow::empty(metric, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_the_closed_form_on_known_cases() {
        // 10 of 15 (the paper's closed-loop R): p̂ = 0.667; the Wilson interval is about [0.417, 0.848].
        let (lo, hi) = wilson(10, 15);
        assert!(
            (lo - 0.4171).abs() < 5e-4 && (hi - 0.8482).abs() < 5e-4,
            "{lo} {hi}"
        );
        // 0 of 15 still has an upper bound above zero.
        let (lo, hi) = wilson(0, 15);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.2039).abs() < 5e-4, "{hi}");
    }

    #[test]
    fn fisher_matches_a_hand_computed_table() {
        // Base 10/15, candidate 0/15: P(X ≤ 0) = C(15,0)·C(15,10)/C(30,10) = 3003/30045015.
        let p = fisher_lower(10, 15, 0, 15).unwrap();
        assert!((p - 3003.0 / 30_045_015.0).abs() < 1e-12, "{p}");
        // Equal tables are not evidence of anything.
        assert!(fisher_lower(5, 10, 5, 10).unwrap() > 0.5);
        // A better candidate gives p near 1.
        assert!(fisher_lower(2, 10, 9, 10).unwrap() > 0.99);
        // More successes than trials is no table.
        assert_eq!(fisher_lower(11, 10, 0, 10), None);
        assert_eq!(fisher_lower(1, 10, 11, 10), None);
    }

    #[test]
    fn fisher_on_fifty_thousand_trials_is_finite_and_symmetric_in_its_tails() {
        // 50 000 a side: equal rates are no evidence; a drop of one point (50 % to 49 %) is
        // z ≈ 3.2 standard errors, p ≈ 7e-4 by the normal approximation; the two one-sided tails of
        // one table add to 1 + P(X = k2).
        let n = 50_000;
        let same = fisher_lower(25_000, n, 25_000, n).unwrap();
        assert!(same > 0.5 && same < 0.51, "{same}");
        let drop = fisher_lower(25_000, n, 24_500, n).unwrap();
        assert!(drop > 1e-4 && drop < 3e-3, "{drop}");
        let other = fisher_lower(24_500, n, 25_000, n).unwrap();
        assert!(other > 0.999, "{other}");
        // A table whose extreme tail underflows f64 term by term still sums to a number.
        let tiny = fisher_lower(n, n, 0, n).unwrap();
        assert!((0.0..1e-300).contains(&tiny), "{tiny}");
    }

    #[test]
    fn quantiles_and_moments() {
        let r = numeric("x", &[4.0, 1.0, 3.0, 2.0, f64::NAN]);
        assert_eq!(r.n, 4);
        assert_eq!(r.median, Some(2.5));
        assert_eq!(r.min, Some(1.0));
        assert_eq!(r.max, Some(4.0));
        assert!((r.p95.unwrap() - 3.85).abs() < 1e-12);
        assert!((r.std.unwrap() - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn quantiles_next_to_an_infinity_are_that_infinity_not_nan() {
        let inf = f64::INFINITY;
        assert_eq!(quantile(&[1.0, 2.0, inf], 1.0), inf);
        assert_eq!(quantile(&[1.0, 2.0, inf], 0.5), 2.0);
        assert_eq!(quantile(&[1.0, 2.0, inf, inf], 0.5), inf);
        assert_eq!(quantile(&[-inf, 1.0, 2.0], 0.25), -inf);
        assert_eq!(quantile(&[-inf, inf], 0.5), -inf);
        assert_eq!(quantile(&[1.0, 3.0], 0.5), 2.0);
    }
}
