//! Summary statistics of a batch: per metric n, mean, std, min, median, p95, max, and success rates
//! with Wilson 95 % intervals.

use serde::Serialize;

/// One row of `summary.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryRow {
    /// The scenario the batch ran (so a summary alone can be checked against another).
    pub scenario: String,
    pub metric: String,
    pub n: usize,
    pub mean: Option<f64>,
    pub std: Option<f64>,
    pub min: Option<f64>,
    pub median: Option<f64>,
    pub p95: Option<f64>,
    pub max: Option<f64>,
    /// For yes/no metrics: how many were yes.
    pub successes: Option<usize>,
    pub rate: Option<f64>,
    pub wilson_low: Option<f64>,
    pub wilson_high: Option<f64>,
}

/// Quantile by linear interpolation between order statistics (type 7, the default of R and NumPy).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Summary of a numeric metric; NaN values (a trial that could not measure it) are left out of n.
pub fn numeric(metric: &str, values: &[f64]) -> SummaryRow {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let mut row = SummaryRow {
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
    };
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

/// ln(n!) by summing logs (exact to rounding for the trial counts of a batch).
fn ln_factorial(n: usize) -> f64 {
    (2..=n).map(|k| (k as f64).ln()).sum()
}

/// Fisher's exact test on a 2×2 table: base k1 of n1 successes, candidate k2 of n2. Returns the
/// one-sided p-value that the candidate's success rate is lower (P of a table at least as extreme in
/// that direction, given the margins).
pub fn fisher_lower(k1: usize, n1: usize, k2: usize, n2: usize) -> f64 {
    let (n, k) = (n1 + n2, k1 + k2);
    if n1 == 0 || n2 == 0 {
        return 1.0;
    }
    let ln_choose = |a: usize, b: usize| ln_factorial(a) - ln_factorial(b) - ln_factorial(a - b);
    let denom = ln_choose(n, k);
    // X = candidate successes, hypergeometric; sum P(X = x) for x ≤ k2.
    let lo = k.saturating_sub(n1);
    let mut p = 0.0;
    for x in lo..=k2.min(k) {
        if k - x > n1 {
            continue;
        }
        p += (ln_choose(n2, x) + ln_choose(n1, k - x) - denom).exp();
    }
    p.min(1.0)
}

/// Wilson score interval for k successes in n at 95 % (z = 1.959964).
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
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
pub fn rate(metric: &str, values: &[bool]) -> SummaryRow {
    let n = values.len();
    let k = values.iter().filter(|v| **v).count();
    let (lo, hi) = wilson(k, n);
    SummaryRow {
        scenario: String::new(),
        metric: metric.to_string(),
        n,
        mean: None,
        std: None,
        min: None,
        median: None,
        p95: None,
        max: None,
        successes: Some(k),
        rate: (n > 0).then(|| k as f64 / n as f64),
        wilson_low: Some(lo),
        wilson_high: Some(hi),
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
        let p = fisher_lower(10, 15, 0, 15);
        assert!((p - 3003.0 / 30_045_015.0).abs() < 1e-12, "{p}");
        // Equal tables are not evidence of anything.
        assert!(fisher_lower(5, 10, 5, 10) > 0.5);
        // A better candidate gives p near 1.
        assert!(fisher_lower(2, 10, 9, 10) > 0.99);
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
}
