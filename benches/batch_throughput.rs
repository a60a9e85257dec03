//! Trials per second of the closed-loop hexagon batch on all cores (issue 4's speed figure).
//!
//! `cargo bench --bench batch_throughput [-- TRIALS]` (default 4 trials; the target is 100 trials in
//! under 2 minutes on this 2-core machine, i.e. ≥ 0.83 trials/s).

use std::path::Path;
use std::time::Instant;

use mobipulator::batch::{load_template, run_batch, trials::LoopTrial, BatchSpec};

fn main() {
    let trials: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(4);
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/hexagon_closed_loop.toml");
    let template = load_template(&path).expect("scenario");
    let out = tempfile::tempdir().expect("temp dir");
    let spec = BatchSpec {
        trials,
        seed: 1,
        jobs,
        out: out.path().to_path_buf(),
        resume: false,
        shard: None,
        progress: false,
    };
    let t0 = Instant::now();
    let t = run_batch(&template, &LoopTrial, &spec).expect("batch");
    let secs = t0.elapsed().as_secs_f64();
    let rate = t.trials as f64 / secs;
    println!(
        "closed-loop hexagon batch: {} trials on {jobs} threads in {secs:.1} s = {rate:.3} trials/s \
         (100 trials would take {:.1} min; target < 2 min)",
        t.trials,
        100.0 / rate / 60.0
    );
}
