//! Batch scale (issue 17 item 3): throughput, scaling over worker threads, peak memory and the cost per
//! trial as the batch grows, each measured on the `mobipulator` binary itself, one process per figure
//! (wall time, and peak resident memory from the kernel's accounting of that process).
//!
//! ```text
//! cargo bench --bench batch_scale                              # about 2 minutes on 2 cores
//! cargo bench --bench batch_scale -- --hexagon 10,100,1000     # adds 1000 trials (about 8 min)
//! cargo bench --bench batch_scale -- --scaling 0 --machinery 0 # only the hexagon throughput
//! # the issue's two batch figures in one run: 1000 trials on 2 jobs, and 1 job against 2 on 32
//! cargo bench --bench batch_scale -- --hexagon 1000 --jobs 2 --scaling 32 --machinery 0
//! ```
//!
//! * `--hexagon N,…` (default 10,100): closed-loop hexagon trials (`scenarios/hexagon_closed_loop.toml`)
//!   on `--jobs J` worker threads (default: all cores); trials per second and seconds per trial at
//!   each size.
//! * `--scaling N` (default 16): N of those trials with `--jobs 1` and with `--jobs 2`; the speed-up,
//!   and the peak memory of each process (the one-job process's peak is the memory of one worker, its
//!   share of the process included; the two-job minus the one-job peak is what each further worker adds).
//! * `--machinery N,…` (default 10,1000,10000,100000): a trial that costs almost nothing (the ideal
//!   model over a 2 mm path) at each size, so what is measured is the batch itself — drawing, journal,
//!   sorting, `trials.csv`, `summary.csv` — and then `merge` of the same batch run as 4 shards: µs per
//!   trial, µs per trial added since the previous size (the process's start-up cancels out), and peak
//!   memory at each size. Flat µs per added trial means nothing in the batch grows faster than its
//!   trial count.
//!
//! * `--ceiling N` (default 0: off): what two jobs can give on this machine at all. A compute loop
//!   (integer and float arithmetic in registers, no memory traffic) on one thread and then on two at
//!   once; and N closed-loop hexagon trials as one `--jobs 1` process and then as two such
//!   processes at once (no threads shared, nothing serial between them). Each ratio is the work of
//!   two over the wall time of two, against the work of one over its wall time (2.00× is two full
//!   cores), with the CPU time per unit of work of each.
//!
//! Targets (issue 17): 1000 hexagon trials ≤ 90 s on 2 cores, ≥ 1.9× from one to two jobs, ≤ 20 MiB per
//! worker, cost per trial flat from 10 to 10,000 trials.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

const MIB: f64 = 1024.0 * 1024.0;

/// What one run of the binary cost.
struct Run {
    wall_s: f64,
    /// CPU time of the process, user and system (s): what the work cost, however loaded the machine.
    cpu_s: f64,
    /// Peak resident set of the process (bytes).
    peak_rss: f64,
}

/// Runs `mobipulator ARGS…` to its end and measures it; panics with its stderr when it fails.
// The child is reaped by `wait4` (which also gives its usage), not by `Child::wait`.
#[allow(clippy::zombie_processes)]
fn run(args: &[&str]) -> Run {
    let start = Instant::now();
    let child = Command::new(env!("CARGO_BIN_EXE_mobipulator"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting mobipulator");
    let (status, cpu_s, peak_rss) = wait_with_usage(child.id());
    let wall_s = start.elapsed().as_secs_f64();
    if status != 0 {
        let mut err = String::new();
        if let Some(mut e) = child.stderr {
            std::io::Read::read_to_string(&mut e, &mut err).ok();
        }
        panic!("mobipulator {} exited with {status}: {err}", args.join(" "));
    }
    Run {
        wall_s,
        cpu_s,
        peak_rss,
    }
}

/// Waits for process `pid` and returns its exit status, its CPU time (s) and its peak resident set
/// in bytes (`ru_maxrss` of that child alone, from `wait4`).
#[cfg(unix)]
fn wait_with_usage(pid: u32) -> (i32, f64, f64) {
    let mut status = 0;
    // SAFETY: rusage is plain data, filled in by wait4 for the child we started and have not reaped.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(r, pid as libc::pid_t, "wait4 failed");
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -1
    };
    let secs = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
    // Linux reports ru_maxrss in KiB.
    (
        code,
        secs(usage.ru_utime) + secs(usage.ru_stime),
        usage.ru_maxrss as f64 * 1024.0,
    )
}

#[cfg(not(unix))]
fn wait_with_usage(_pid: u32) -> (i32, f64, f64) {
    unimplemented!("peak memory is measured with wait4 (unix only)")
}

fn sizes(args: &[String], flag: &str, default: &[usize]) -> Vec<usize> {
    match args.iter().position(|a| a == flag) {
        None => default.to_vec(),
        Some(i) => args
            .get(i + 1)
            .unwrap_or_else(|| panic!("{flag} needs a value"))
            .split(',')
            .map(|s| {
                s.trim()
                    .parse()
                    .unwrap_or_else(|_| panic!("{flag}: '{s}' is not a number"))
            })
            .filter(|&n| n > 0)
            .collect(),
    }
}

fn batch(scenario: &Path, trials: usize, jobs: usize, out: &Path, shard: Option<&str>) -> Run {
    let trials = trials.to_string();
    let jobs = jobs.to_string();
    let mut args = vec![
        "batch",
        scenario.to_str().expect("utf-8 path"),
        "--trials",
        &trials,
        "--seed",
        "1",
        "--jobs",
        &jobs,
        "--out",
        out.to_str().expect("utf-8 path"),
    ];
    if let Some(s) = shard {
        args.extend(["--shard", s]);
    }
    run(&args)
}

/// A trial that costs almost nothing: the ideal model over a 2 mm path, one number drawn per trial.
const TINY: &str = "name = \"tiny_kinematic\"\n\
    [path]\nkind = \"waypoints\"\nwaypoints = [[0.0, 0.0, 0.0], [0.002, 0.0, 0.0]]\n\
    [simulation]\nplant = \"kinematic\"\nloop = \"closed\"\n\
    [controller]\nalpha_gain = { uniform = [200.0, 400.0] }\n";

/// A compute loop that touches no memory (an LCG and a float recurrence in registers); returns the
/// result so that the optimiser keeps it.
fn spin(iterations: u64) -> f64 {
    let (mut x, mut y) = (0x9e37_79b9_7f4a_7c15_u64, 1.0f64);
    for _ in 0..iterations {
        x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        y = y * 0.999_999_9 + (x >> 40) as f64 * 1e-12;
    }
    y + x as f64
}

/// Wall time (s) of `threads` threads each running `spin(iterations)` at once.
fn spin_wall(threads: usize, iterations: u64) -> f64 {
    let start = Instant::now();
    let handles: Vec<_> = (0..threads)
        .map(|_| std::thread::spawn(move || spin(iterations)))
        .collect();
    for h in handles {
        std::hint::black_box(h.join().expect("spin thread"));
    }
    start.elapsed().as_secs_f64()
}

/// Starts `mobipulator ARGS…` and returns the child (to be measured with [`wait_with_usage`]).
fn start(args: &[String]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_mobipulator"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starting mobipulator")
}

/// The machine's own ceiling for two jobs (see `--ceiling` in the module doc).
// The children are reaped by `wait4` (which also gives their usage), not by `Child::wait`.
#[allow(clippy::zombie_processes)]
fn ceiling(hexagon: &Path, trials: usize, dir: &dyn Fn(&str) -> PathBuf) {
    println!("the machine's ceiling for two jobs:");
    let iterations = 400_000_000;
    let one = spin_wall(1, iterations);
    let two = spin_wall(2, iterations);
    println!(
        "  compute loop: one thread {one:.2} s, two threads at once {two:.2} s: {:.2}× the work rate",
        2.0 * one / two
    );
    let args = |name: &str| -> Vec<String> {
        [
            "batch",
            hexagon.to_str().expect("utf-8 path"),
            "--trials",
            &trials.to_string(),
            "--seed",
            "1",
            "--jobs",
            "1",
            "--out",
            dir(name).to_str().expect("utf-8 path"),
        ]
        .map(String::from)
        .to_vec()
    };
    let t = Instant::now();
    let alone = start(&args("ceiling_alone"));
    let (code, cpu_alone, _) = wait_with_usage(alone.id());
    assert_eq!(code, 0, "the lone ceiling batch failed (exit code {code})");
    let wall_alone = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let pair = [start(&args("ceiling_a")), start(&args("ceiling_b"))];
    let cpu_pair: f64 = pair
        .iter()
        .map(|c| {
            let (code, cpu, _) = wait_with_usage(c.id());
            assert_eq!(code, 0, "a paired ceiling batch failed (exit code {code})");
            cpu
        })
        .sum();
    let wall_pair = t.elapsed().as_secs_f64();
    println!(
        "  {trials} hexagon trials as one --jobs 1 process {wall_alone:.1} s ({cpu_alone:.1} CPU-s); as two \
         such processes at once {wall_pair:.1} s ({:.1} CPU-s each): {:.2}× the trial rate, CPU time \
         per trial {:.2}× the lone process's",
        cpu_pair / 2.0,
        2.0 * wall_alone / wall_pair,
        cpu_pair / 2.0 / cpu_alone
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let hexagon = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/hexagon_closed_loop.toml");
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = |name: &str| -> PathBuf { tmp.path().join(name) };
    // Wall-clock figures are only as good as the machine is idle; the load says how idle it was.
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "{cores} cores; load average at the start: {}",
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );

    let jobs = sizes(&args, "--jobs", &[cores])
        .first()
        .copied()
        .unwrap_or(cores);
    let hex_sizes = sizes(&args, "--hexagon", &[10, 100]);
    if !hex_sizes.is_empty() {
        println!("closed-loop hexagon batch on {jobs} jobs (scenarios/hexagon_closed_loop.toml):");
    }
    for &n in &hex_sizes {
        let r = batch(&hexagon, n, jobs, &dir(&format!("hex{n}")), None);
        println!(
            "  {n:>6} trials: {:>7.1} s = {:>5.2} trials/s, {:.3} s per trial ({:.3} CPU-s per trial), \
             peak memory {:.1} MiB{}",
            r.wall_s,
            n as f64 / r.wall_s,
            r.wall_s / n as f64,
            r.cpu_s / n as f64,
            r.peak_rss / MIB,
            if n == 1000 {
                format!(
                    " (target ≤ 90 s: {})",
                    if r.wall_s <= 90.0 { "met" } else { "not met" }
                )
            } else {
                format!(" (1000 trials at this rate: {:.0} s)", 1000.0 * r.wall_s / n as f64)
            }
        );
        // What the same work would take on `jobs` otherwise idle cores, from its CPU time.
        println!(
            "           1000 such trials on {jobs} idle cores: about {:.0} s of wall time",
            1000.0 * r.cpu_s / n as f64 / jobs.min(cores) as f64
        );
    }

    if let Some(&n) = sizes(&args, "--scaling", &[16]).first() {
        println!("{n} closed-loop hexagon trials, one job against two:");
        let one = batch(&hexagon, n, 1, &dir("jobs1"), None);
        let two = batch(&hexagon, n, 2, &dir("jobs2"), None);
        let speedup = one.wall_s / two.wall_s;
        println!(
            "  --jobs 1: {:.1} s ({:.1} CPU-s), peak memory {:.1} MiB (target ≤ 20 MiB per worker: {})",
            one.wall_s,
            one.cpu_s,
            one.peak_rss / MIB,
            if one.peak_rss <= 20.0 * MIB { "met" } else { "not met" }
        );
        println!(
            "  --jobs 2: {:.1} s ({:.1} CPU-s), peak memory {:.1} MiB (+{:.1} MiB for the second worker)",
            two.wall_s,
            two.cpu_s,
            two.peak_rss / MIB,
            (two.peak_rss - one.peak_rss) / MIB
        );
        println!(
            "  speed-up {speedup:.2}× (target ≥ 1.9×: {}); CPU time per trial {:.2}× the one-job run's{}",
            if speedup >= 1.9 { "met" } else { "not met" },
            two.cpu_s / one.cpu_s,
            if cores < 2 { "; this machine has one core" } else { "" }
        );
    }

    if let Some(&n) = sizes(&args, "--ceiling", &[]).first() {
        ceiling(&hexagon, n, &dir);
    }

    let machinery = sizes(&args, "--machinery", &[10, 1000, 10_000, 100_000]);
    if !machinery.is_empty() {
        let tiny = dir("tiny.toml");
        std::fs::write(&tiny, TINY).expect("writing the tiny scenario");
        println!(
            "the batch machinery alone (a near-free trial: ideal model, 2 mm path), on {cores} threads:"
        );
        let mut previous: Option<(usize, f64)> = None;
        for &n in &machinery {
            let whole = batch(&tiny, n, cores, &dir(&format!("tiny{n}")), None);
            // What each trial added since the previous size: the process's start-up cancels out.
            let marginal = previous
                .filter(|&(p, _)| p < n)
                .map(|(p, t)| format!("{:>7.1}", 1e6 * (whole.wall_s - t) / (n - p) as f64))
                .unwrap_or_else(|| "      —".into());
            previous = Some((n, whole.wall_s));
            let shards: Vec<String> = (1..=4)
                .map(|k| {
                    let d = dir(&format!("tiny{n}_shard{k}"));
                    batch(&tiny, n, cores, &d, Some(&format!("{k}/4")));
                    d.to_str().expect("utf-8 path").to_string()
                })
                .collect();
            let merged = dir(&format!("tiny{n}_merged"));
            let mut margs = vec!["merge"];
            margs.extend(shards.iter().map(String::as_str));
            margs.extend(["--out", merged.to_str().expect("utf-8 path")]);
            let m = run(&margs);
            let same = std::fs::read(dir(&format!("tiny{n}")).join("trials.csv")).ok()
                == std::fs::read(merged.join("trials.csv")).ok();
            println!(
                "  {n:>6} trials: batch {:>8.1} µs/trial, {marginal} µs per added trial (peak {:>6.1} MiB); \
                 merge of 4 shards {:>6.1} µs/trial (peak {:>6.1} MiB){}",
                1e6 * whole.wall_s / n as f64,
                whole.peak_rss / MIB,
                1e6 * m.wall_s / n as f64,
                m.peak_rss / MIB,
                if same { "" } else { "; MERGED BYTES DIFFER" }
            );
        }
    }
}
