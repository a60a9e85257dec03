//! The feasibility oracle (`control::feasibility`) on the random-path benchmark
//! (`scenarios/bench/random_paths.toml`, batch seed 1): which paths no controller can complete under
//! the no-slip model, and why, without running any controller.
//!
//! cargo run --release --example feasibility_bench -- [TRIALS] [SCENARIO] [MARGIN_M]
//!
//! Prints one line per trial (`maybe feasible`, or the proof's uncrossable straight) and the count.
//! The start search is left out (`start.auto = false` in the template): the oracle allows any start.

use std::path::PathBuf;
use std::time::Instant;

use mobipulator::batch::draw_trial;
use mobipulator::control::Oracle;
use mobipulator::scenario::sampling::Template;

#[path = "common/args.rs"]
mod args;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let trials: usize = args::positional(&args, 1, "TRIALS", 100)?;
    let file = args.get(2).map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/bench/random_paths.toml")
    });
    let margin_m: f64 = args::positional(&args, 3, "MARGIN_M", 0.0)?;
    let text =
        std::fs::read_to_string(&file).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    // The oracle allows any start: the start search is not needed to draw the path.
    let text = text.replace("auto = true", "auto = false");
    let template = Template::parse(&text, &file.display().to_string(), "bench")
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let region = template.nominal.region();
    let built = Instant::now();
    let oracle = Oracle::new(&region, margin_m);
    println!(
        "H in (x_R, y_R, θ_R): {} connected component(s) at 1° ({:.3} s)",
        oracle.component_count(),
        built.elapsed().as_secs_f64()
    );
    let (mut infeasible, mut wall) = (0usize, 0.0);
    for i in 0..trials {
        let (_, sc, _) = draw_trial(&template, 1, i);
        let sc = match sc {
            Ok(sc) => sc,
            Err(e) => {
                println!("trial {i}: refused: {e}");
                continue;
            }
        };
        let t = Instant::now();
        let verdict = oracle.check(&sc.path);
        wall += t.elapsed().as_secs_f64();
        match verdict {
            Ok(()) => println!(
                "trial {i}: maybe feasible ({:.3} s)",
                t.elapsed().as_secs_f64()
            ),
            Err(proof) => {
                infeasible += 1;
                println!(
                    "trial {i}: infeasible: {proof} ({:.3} s)",
                    t.elapsed().as_secs_f64()
                );
            }
        }
    }
    println!(
        "{infeasible}/{trials} paths proved infeasible (margin {margin_m} m); oracle {:.3} s wall in all",
        wall
    );
    Ok(())
}
