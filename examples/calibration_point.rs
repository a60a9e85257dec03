//! The paper's figures at the calibrated point and at that point with some parameters changed:
//! each point evaluated as the calibration evaluates a candidate (`scenarios/calibration.toml`'s
//! experiments, trials and seed, so trial i draws the same robot at both points), with each figure's
//! 90 % predictive interval and log-probability as `table.md` gives them.
//!
//! The calibrated point is the best row of the design or the fit on every experiment in
//! `results/calibration/samples.csv`. Without arguments the change is the one the README's
//! calibration section asks about: the sheet's friction on the desk at the hexagon fit's × 0.63
//! (`paper_on_desk_friction_scale = 0.63`), every other value the fit on every experiment's.
//!
//! `--row N` takes row N of `samples.csv` in place of the calibrated point.
//!
//! `cargo run --release --example calibration_point -- [--row N] [NAME=VALUE ...]` (about 2 × 12 s
//! of wall time on 2 cores; the points are evaluated into a temporary folder).

use std::path::Path;

use mobipulator::calibrate::evaluate::{calibrated_point, sample_point};
use mobipulator::calibrate::output::{figure_name, interval, paper_text};
use mobipulator::calibrate::{Calibration, Evaluator};

#[path = "common/args.rs"]
mod args;

fn main() -> anyhow::Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let cal = Calibration::load(Path::new("scenarios/calibration.toml"), false)?;
    let samples = Path::new("results/calibration/samples.csv");
    // `--row N`: that row of samples.csv in place of the calibrated point.
    let (row, x) = match args::flag_value::<usize>(&args, "--row")? {
        Some(n) => {
            let i = args.iter().position(|a| a == "--row").unwrap_or(0);
            args.drain(i..i + 2);
            (n, sample_point(&cal, samples, n)?)
        }
        None => calibrated_point(&cal, samples)?,
    };
    let changes: Vec<(String, f64)> = if args.is_empty() {
        vec![("paper_on_desk_friction_scale".into(), 0.63)]
    } else {
        args.iter()
            .map(|a| {
                let (n, v) = a
                    .split_once('=')
                    .ok_or_else(|| anyhow::anyhow!("argument `{a}`: give NAME=VALUE"))?;
                Ok((n.to_string(), args::parse(a, v)?))
            })
            .collect::<anyhow::Result<_>>()?
    };
    let mut changed = x.clone();
    for (name, v) in &changes {
        let j = cal
            .parameters
            .iter()
            .position(|p| p.name == *name)
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "argument `{name}=…`: scenarios/calibration.toml has no parameter {name}"
                )
            })?;
        let p = &cal.parameters[j];
        anyhow::ensure!(
            (p.low..=p.high).contains(v),
            "argument `{name}={v}`: outside its range {}–{}",
            p.low,
            p.high
        );
        changed[j] = *v;
    }
    let dir = tempfile::tempdir()?;
    let mut ev = Evaluator::open(&cal, dir.path(), 2, false, indicatif::ProgressBar::hidden())?;
    let all = vec![true; cal.experiments.len()];
    let rows = ev.evaluate("point", &[(x.clone(), all.clone()), (changed, all.clone())])?;
    let fitted = cal.fitted_figures(&all);
    let (a, b) = (&ev.rows()[rows[0]], &ev.rows()[rows[1]]);
    let what = changes
        .iter()
        .map(|(n, v)| format!("{n} = {v}"))
        .collect::<Vec<_>>()
        .join(", ");
    println!(
        "the point of row {row} of results/calibration/samples.csv and it with {what}; \
         trials {}, seed {}",
        cal.experiments
            .iter()
            .map(|e| format!("{} {}", e.name, e.trials))
            .collect::<Vec<_>>()
            .join(", "),
        cal.seed
    );
    println!();
    println!(
        "| experiment | figure | paper | calibrated: 90 % interval | inside | log P | {what}: 90 % interval | inside | log P |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (k, f) in cal.figures.iter().enumerate() {
        let (ta, ia, la, _) = interval(&cal, k, a);
        let (tb, ib, lb, _) = interval(&cal, k, b);
        println!(
            "| {} | {} | {} | {ta} | {ia} | {la} | {tb} | {ib} | {lb} |",
            cal.experiments[f.experiment].name,
            figure_name(&cal, f),
            paper_text(f)
        );
    }
    println!();
    println!(
        "log-likelihood on the fitted figures: calibrated {:.2}, with {what} {:.2}",
        a.log_likelihood(&fitted),
        b.log_likelihood(&fitted)
    );
    Ok(())
}
