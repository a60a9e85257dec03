//! Benchmark of the switching policies on the random-path family (`scenarios/bench/random_paths.toml`)
//! on the ideal model: completion rate, repetitions, escape time, failure classes, and the wall time
//! of the controller (look-ahead and escape planning, plus the ideal plant's integration) per minute of
//! path.
//!
//! cargo run --release --example escape_bench -- [search|search-plain|paper] [TRIALS] [SCENARIO]
//!
//! `search-plain` is the search policy with `bracket_shift`, `turn_anticipation` and `sequence_search` off;
//! `search-noseq` the search policy with `sequence_search` off; `search-rep` with `replacement_search`
//! on (the goal-directed re-placement where the sequence search finds nothing, `control::replace`).
//! `REP_EXPANSIONS=N` sets `controller.replacement_expansions`; `search-slide` runs with `leaf_slide`
//! on (sideways along a straight move's leaf where the sequence search finds nothing); `search-tube`
//! with `tube_tracking` on (α servoed on straight moves to stay in the straight's tube, `control::tube`),
//! `TUBE_EXIT=1` with `tube_exit_turn` as well, `SLIDE=1` with `leaf_slide` (which then slides
//! towards the tube); `VERBOSE=1` then prints every tube built.
//! `search-nopivot` runs with `pivot_planner` off; `PIVOT=N` runs, for each failed trial, the
//! pivot planner (`control::pivot`) with N expansions offline from where the run stopped and prints
//! what it found; `PIVOT_EXPANSIONS=N` sets `controller.pivot_expansions`; `PATIENCE=N` sets `controller.pivot_patience`; `REPEATS=N`
//! `controller.pivot_cycle_repeats` (repeated parking cycles in the planner); `NOFIRST=1`
//! `controller.escape_plans_first` off (sequence search and planner first at a pinch with no escape
//! direction, the default); `SETUP=1` turns
//! `controller.turn_setup` on (parking cycles at the start of a turn the look-ahead pinches in);
//! `AHEAD=1` `controller.plan_ahead = "no_direction"` (the planners at a segment's entry for a pinch
//! with no escape direction its run meets), `AHEAD=any` `"any"` (for any pinch); `SLIDE_RATE=r`
//! `controller.pivot_slide_rate_per_s` (a pivot plan's slides on a servo of rate r, 1/s),
//! `SLIDE_SPEED=v` `controller.pivot_slide_speed_m_s`.
//! `CELLS=m:deg:s` sets `controller.pivot_cell` (the planner's deduplication cells). `GOALS=n:step` sets `controller.pivot_goal_offsets` and `pivot_goal_step_deg` (the pivot
//! planner's goal grid). `REPLAY=k[:key=value…],…` runs, for each failed trial, its last pivot
//! search that found nothing again from its own start with k times its expansions and the
//! `PivotTuning` fields given (`cells`, `back`, `offsets`, `step`, `every`, `tests`, `weight`,
//! `c1`, `c2`, `f1`, `f2`, `far`, `places`, `extreme`), and prints what each found. These
//! offline searches (`PIVOT=N`, `REPLAY=`) run with the controller's `pivot_patience`, so one
//! still improving at its N (or k times the recorded) expansions goes on, up to four times as
//! many; `PATIENCE=0` holds them to N (a search's recorded expansions include its patience). `DUMP=file`
//! appends each failure's last search that found nothing to `file`; `FROM=file` with `REPLAY=`
//! runs only those searches, from each trial's path and the start its run took (no start search,
//! no run), and prints what bounds the parking cycles from each start. `FALLBACK=n:step` sets
//! `controller.pivot_fallback_goal_offsets` and `pivot_fallback_goal_step_deg` (the second goal
//! grid; `0:3.75` none), `DEEP=n:scale` `controller.pivot_deep_expansions` and
//! `pivot_deep_cell_scale` (the deep search where the searches before it find nothing; `0:2` none),
//! `DEEP_PATIENCE=n` `controller.pivot_deep_patience`, `SECOND=deep|each` `controller.pivot_second_grid`, `EXTREME=n` `controller.pivot_cycle_extreme_steps`. `AFTER=f` sets `controller.escape_plans_after` (the planners once an escape's repetitions have
//! spent that fraction of its budget). `PARTIAL=n` sets `controller.pivot_partial_plans` (partial pivot plans where an escape would be
//! given up). `BUDGET=k` multiplies the escape's time budget (`controller.max_repetitions`) and the run's time
//! limit (`simulation.max_duration_s`, from its default 3T + 4δt·max_repetitions) by k: which
//! failures are time-limited.
//! Every failure gets a line `give-up trial …` (stdout) and a table at the end: where the pinch was
//! (s, straight or turn), |θ_R − ψ| there (ψ: the sheet's direction of motion in its own frame on
//! the straight at or after the pinch), what was left of the escape's budget and of the run's time
//! limit when it gave up, and what the planners last gave (`Controller::give_up`).
//! `SHORTEN=n` sets `controller.pivot_shorten_joins` (plans found shortened by joins, `control::pivot::shorten`;
//! each search's line then gives the plan as found beside the plan run).
//! An option whose value does not parse (`TRIALS=abc`, `GOALS=5`, an unknown policy or `REPLAY=` key) is
//! refused with a message naming it and its value, exit code 2.
//! `EVENTS=1` with `VERBOSE=1` prints every event of each run. `ONLY=i` runs trial i alone, `TRIALS=i,j,…` those trials; `SEQ_EXPANSIONS=N` sets `controller.sequence_expansions`; `START_RUNS=N` sets `start.auto_controller_runs` (0: the start that tracking ranks best);
//! The trials of each class are listed at the end (`trials completed: 1,3,…`, `trials no_progress: …`).
//! `VERBOSE=1` prints each trial, and for a failed one where tracking last was (straight move or
//! turn, the sheet's direction of motion in its own frame) and the robot's pose x_R there.
//!
//! Completion is given among all paths and among those the feasibility oracle does not refuse
//! (`path_infeasible`). `DIAGNOSE=1` asks the feasibility oracle (`control::feasibility`) about each failed trial: the
//! straight it stopped on (or the next one, when it stopped in a turn), that straight's entry windows
//! of θ_R, the θ_R the run entered it with, and whether the rest of the straight may still be crossed
//! from the run's entry state and from where it stopped; a count of each case at the end.
//!
//! The trials are drawn as `batch` draws them (batch seed 1), one thread, so wall times are comparable.
//! The controller's line also gives the process's CPU time over the runs (every thread), which a
//! loaded machine does not inflate. The line after it gives the escape planners' searches alone
//! (the sequence searches, the pivot planner's stages with their goals, the re-placement searches),
//! by their wall time; not the turn setup's and the leaf slide's searches (off by default).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use mobipulator::batch::draw_trial;
use mobipulator::control::{Event, Oracle, PivotTuning, PlanAhead, SecondGrid, SwitchingPolicy};
use mobipulator::model::Pose2;
use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run, Outcome};

#[path = "common/cpu.rs"]
mod cpu;
use cpu::process_cpu_s;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let policy = match args.get(1).map(String::as_str) {
        Some("paper") => SwitchingPolicy::Paper,
        None
        | Some(
            "search" | "search-plain" | "search-noseq" | "search-rep" | "search-slide"
            | "search-nopivot" | "search-tube",
        ) => SwitchingPolicy::Search,
        Some(other) => refuse(
            "the policy (first argument)",
            other,
            "search, search-plain, search-noseq, search-rep, search-slide, search-nopivot, search-tube or paper",
        ),
    };
    let plain = args.get(1).map(String::as_str) == Some("search-plain");
    // `search-noseq`: the default policy without the sequence search.
    let noseq = args.get(1).map(String::as_str) == Some("search-noseq");
    let rep = args.get(1).map(String::as_str) == Some("search-rep");
    // `search-slide`: with the leaf slide on (`controller.leaf_slide`).
    let slide = args.get(1).map(String::as_str) == Some("search-slide");
    // `search-nopivot`: with the pivot planner off (`controller.pivot_planner`).
    let nopivot = args.get(1).map(String::as_str) == Some("search-nopivot");
    // PIVOT_EXPANSIONS=N overrides `controller.pivot_expansions`.
    let pivot_expansions: Option<u32> = env_parsed("PIVOT_EXPANSIONS");
    // PATIENCE=N overrides `controller.pivot_patience`.
    let pivot_patience: Option<u32> = env_parsed("PATIENCE");
    // REPEATS=N overrides `controller.pivot_cycle_repeats` (repeated parking cycles in the planner).
    let cycle_repeats: Option<u32> = env_parsed("REPEATS");
    // NOFIRST=1: with `controller.escape_plans_first` off (on by default).
    let no_plans_first = std::env::var("NOFIRST").is_ok();
    // SETUP=1: with `controller.turn_setup` on.
    let setup = std::env::var("SETUP").is_ok();
    // SLIDE_RATE=r: `controller.pivot_slide_rate_per_s` (SLIDE_SPEED=v its speed cap, m/s).
    let slide_rate: Option<f64> = env_parsed("SLIDE_RATE");
    let slide_speed: Option<f64> = env_parsed("SLIDE_SPEED");
    // AHEAD=1: `controller.plan_ahead = "no_direction"`; AHEAD=any: `"any"`.
    let ahead = std::env::var("AHEAD").ok().map(|v| match v.as_str() {
        "any" => PlanAhead::Any,
        "1" => PlanAhead::NoDirection,
        _ => refuse("AHEAD", &v, "1 or any"),
    });
    // `search-tube`: with tube following on straight moves (`controller.tube_tracking`).
    let tube = args.get(1).map(String::as_str) == Some("search-tube");
    // REP_EXPANSIONS=N overrides `controller.replacement_expansions`.
    let rep_expansions: Option<u32> = env_parsed("REP_EXPANSIONS");
    // AFTER=f: `controller.escape_plans_after`.
    let after: Option<f64> = env_parsed("AFTER");
    // PARTIAL=n: `controller.pivot_partial_plans`.
    let partial: Option<u32> = env_parsed("PARTIAL");
    // GOALS=n:step: `controller.pivot_goal_offsets` and `pivot_goal_step_deg`.
    let goal_grid: Option<(u32, f64)> = env_pair("GOALS");
    // FALLBACK=n:step: `controller.pivot_fallback_goal_offsets` and `pivot_fallback_goal_step_deg`.
    let fallback: Option<(u32, f64)> = env_pair("FALLBACK");
    // DEEP=n:scale: `controller.pivot_deep_expansions` and `pivot_deep_cell_scale`.
    let deep: Option<(u32, f64)> = env_pair("DEEP");
    // DEEP_PATIENCE=n: `controller.pivot_deep_patience`.
    let deep_patience: Option<u32> = env_parsed("DEEP_PATIENCE");
    // SECOND=deep|each: `controller.pivot_second_grid`.
    let second_grid = std::env::var("SECOND").ok().map(|v| match v.as_str() {
        "deep" => SecondGrid::Deep,
        "each" => SecondGrid::Each,
        _ => refuse("SECOND", &v, "deep or each"),
    });
    // SHORTEN=n: `controller.pivot_shorten_joins`.
    let shorten: Option<u32> = env_parsed("SHORTEN");
    // EXTREME=n: `controller.pivot_cycle_extreme_steps`.
    let extreme: Option<u32> = env_parsed("EXTREME");
    // CELLS=m:deg:s: `controller.pivot_cell`.
    let cells: Option<[f64; 3]> = env_list::<f64>("CELLS", ':').map(|f| {
        if f.len() != 3 {
            refuse(
                "CELLS",
                &std::env::var("CELLS").unwrap_or_default(),
                "m:deg:s",
            );
        }
        [f[0], f[1], f[2]]
    });
    // BUDGET=k: the escape's time budget and the run's time limit times k.
    let budget: Option<f64> = env_parsed("BUDGET");
    let mut give_ups: Vec<String> = Vec::new();
    let trials: usize = args.get(2).map_or(100, |a| {
        a.parse()
            .unwrap_or_else(|_| refuse("the trial count (second argument)", a, "a whole number"))
    });
    let file = args.get(3).map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/bench/random_paths.toml")
    });
    let template = Template::load(&file).unwrap_or_else(|e| {
        eprintln!("escape_bench: {e}");
        std::process::exit(2)
    });
    let verbose = std::env::var("VERBOSE").is_ok();
    // START_RUNS=N overrides `start.auto_controller_runs` (0: the start tracking ranks best).
    let controller_runs: Option<u32> = env_parsed("START_RUNS");
    // SEQ_EXPANSIONS=N overrides `controller.sequence_expansions`.
    let expansions: Option<u32> = env_parsed("SEQ_EXPANSIONS");
    let (mut completed, mut met, mut refused, mut escaped) = (0usize, 0usize, 0usize, 0usize);
    let mut classes: BTreeMap<String, usize> = BTreeMap::new();
    // Trial → class, printed at the end by class (which trials completed, which ended how).
    let mut by_class: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    let (mut reps, mut escape_time, mut path_min, mut wall) = (0u64, 0.0, 0.0, 0.0);
    let mut start_wall = 0.0;
    // CPU time of the process (every thread) over the controller runs: what the wall time is on
    // an unloaded machine.
    let mut cpu = 0.0;
    let (mut seq_runs, mut seq_found) = (0usize, 0usize);
    // Wall time of the escape planners' searches (sequence, pivot and re-placement).
    let mut planners_wall = 0.0;
    let (mut rep_runs, mut rep_found, mut rep_wall) = (0usize, 0usize, (0.0, 0.0));
    let (mut pv_runs, mut pv_found) = (0usize, 0usize);
    // Pivot searches not run again (`PivotReport::repeated`) and plans shortened.
    let (mut pv_repeated, mut pv_shortened) = (0usize, 0usize);
    // Wall time of the pivot searches by stage (`PivotReport::stage_wall_s`), and of the
    // searches that found no plan.
    let (mut pv_stage_wall, mut pv_failed_wall) = ([0.0f64; 4], 0.0f64);
    let diagnose = std::env::var("DIAGNOSE").is_ok();
    // PIVOT=N: for each failed run, the pivot planner (`control::pivot`) from where it stopped, with N
    // expansions, offline: whether it finds a plan, at what cost.
    let pivot_offline: Option<usize> = env_parsed("PIVOT");
    let (mut pivot_runs, mut pivot_found, mut pivot_wall) = (0usize, 0usize, 0.0f64);
    let mut pivot_motion: Vec<f64> = Vec::new();
    // Offline: the nearest goal from each search's start (h apart, θ_R apart, s apart) and the
    // parking cycles' rate across x̂ there.
    let mut offline_goals: Vec<(f64, f64, f64)> = Vec::new();
    let mut offline_rates: Vec<f64> = Vec::new();
    let mut diagnoses: BTreeMap<&'static str, usize> = BTreeMap::new();
    // |θ_R − ψ| (°) where each run that stopped on a straight stopped.
    let mut offsets: Vec<f64> = Vec::new();
    // ONLY=i runs trial i alone.
    let only: Option<usize> = env_parsed("ONLY");
    // TRIALS=i,j,…: those trials alone (a subset, e.g. the failures `VERBOSE=1` lists).
    let subset: Option<Vec<usize>> = env_list("TRIALS", ',');
    // REPLAY=spec,…: each spec `k` (times the expansions) then `key=value` pairs joined by ':' —
    // cells, back, offsets, step, every, tests, weight (`PivotTuning`'s fields).
    let replay: Option<Vec<(f64, PivotTuning)>> = std::env::var("REPLAY").ok().map(|v| {
        v.split(',')
            .map(|e| {
                let bad = || -> ! {
                    refuse(
                        "REPLAY",
                        &v,
                        "k[:key=value…],… (keys cells, back, offsets, step, every, tests, weight, c1, c2, f1, f2, far, places, extreme)",
                    )
                };
                let mut parts = e.split(':');
                let k: f64 = parts
                    .next()
                    .and_then(|k| k.parse().ok())
                    .unwrap_or_else(|| bad());
                let mut t = PivotTuning::default();
                for kv in parts {
                    let (key, val) = kv.split_once('=').unwrap_or_else(|| bad());
                    let x: f64 = val.parse().unwrap_or_else(|_| bad());
                    match key {
                        "cells" => t.cell_scale = x,
                        "back" => t.back_dt = x,
                        "offsets" => t.goal_offsets = x as usize,
                        "step" => t.goal_step_deg = x,
                        "every" => t.mark_every_dt = x,
                        "tests" => t.max_tests = x as usize,
                        "weight" => t.time_weight_m_per_s = x,
                        "c1" => t.cycle_dt[0] = x,
                        "c2" => t.cycle_dt[1] = x,
                        "f1" => t.far_cycle_dt[0] = x,
                        "f2" => t.far_cycle_dt[1] = x,
                        "far" => t.far_m = x,
                        "places" => t.cycle_places = x as usize,
                        "extreme" => t.cycle_extreme_steps = x as usize,
                        _ => bad(),
                    }
                }
                (k, t)
            })
            .collect()
    });
    // FROM=file (lines of DUMP=file) with REPLAY=…: only those searches again, each from its
    // trial's path with the start the run took (no start search, no run).
    if let (Ok(from), Some(list)) = (std::env::var("FROM"), &replay) {
        replay_from(&from, &file, list, subset.as_deref());
        return;
    }
    let mut ran_trials = 0usize;
    for i in 0..trials {
        if only.is_some_and(|o| o != i) || subset.as_ref().is_some_and(|l| !l.contains(&i)) {
            continue;
        }
        ran_trials += 1;
        let drawn = Instant::now();
        let (_, sc, _) = draw_trial(&template, 1, i);
        let draw_s = drawn.elapsed().as_secs_f64();
        let mut sc = match sc {
            Ok(sc) => sc,
            Err(e) => {
                refused += 1;
                *classes.entry("refused".into()).or_default() += 1;
                by_class.entry("refused".into()).or_default().push(i);
                if verbose {
                    eprintln!("trial {i}: refused: {e}");
                }
                continue;
            }
        };
        if policy != SwitchingPolicy::Search
            || plain
            || noseq
            || rep
            || slide
            || tube
            || nopivot
            || setup
            || ahead.is_some()
            || slide_rate.is_some()
            || slide_speed.is_some()
            || pivot_expansions.is_some()
            || pivot_patience.is_some()
            || cycle_repeats.is_some()
            || no_plans_first
            || controller_runs.is_some()
            || expansions.is_some()
            || rep_expansions.is_some()
            || budget.is_some()
            || partial.is_some()
            || after.is_some()
            || goal_grid.is_some()
            || fallback.is_some()
            || deep.is_some()
            || deep_patience.is_some()
            || second_grid.is_some()
            || extreme.is_some()
            || shorten.is_some()
            || cells.is_some()
        {
            // The start search runs the controller being measured.
            sc.file.controller.switching_policy = policy;
            if plain {
                sc.file.controller.bracket_shift = false;
                sc.file.controller.turn_anticipation = false;
                sc.file.controller.sequence_search = false;
            }
            if noseq {
                sc.file.controller.sequence_search = false;
            }
            if rep {
                sc.file.controller.replacement_search = true;
            }
            if slide {
                sc.file.controller.leaf_slide = true;
            }
            if nopivot {
                sc.file.controller.pivot_planner = false;
            }
            if let Some(n) = pivot_expansions {
                sc.file.controller.pivot_expansions = n;
            }
            if let Some(n) = pivot_patience {
                sc.file.controller.pivot_patience = n;
            }
            if no_plans_first {
                sc.file.controller.escape_plans_first = false;
            }
            if let Some(n) = cycle_repeats {
                sc.file.controller.pivot_cycle_repeats = n;
            }
            sc.file.controller.turn_setup |= setup;
            if let Some(r) = slide_rate {
                sc.file.controller.pivot_slide_rate_per_s = r;
            }
            if let Some(v) = slide_speed {
                sc.file.controller.pivot_slide_speed_m_s = v;
            }
            if let Some(a) = ahead {
                sc.file.controller.plan_ahead = a;
            }
            if tube {
                sc.file.controller.tube_tracking = true;
                // TUBE_EXIT=1: the tube's exit must let tracking through the turn after it
                // (`controller.tube_exit_turn`).
                sc.file.controller.tube_exit_turn = std::env::var("TUBE_EXIT").is_ok();
                // SLIDE=1: the leaf slide as well, towards the tube (`controller.leaf_slide`).
                sc.file.controller.leaf_slide |= std::env::var("SLIDE").is_ok();
            }
            if let Some(n) = expansions {
                sc.file.controller.sequence_expansions = n;
            }
            if let Some(n) = rep_expansions {
                sc.file.controller.replacement_expansions = n;
            }
            if let Some(n) = controller_runs {
                sc.file.start.auto_controller_runs = n;
            }
            if let Some(f) = after {
                sc.file.controller.escape_plans_after = f;
            }
            if let Some(c) = cells {
                sc.file.controller.pivot_cell = c;
            }
            if let Some(n) = extreme {
                sc.file.controller.pivot_cycle_extreme_steps = n;
            }
            if let Some(n) = shorten {
                sc.file.controller.pivot_shorten_joins = n;
            }
            if let Some((n, scale)) = deep {
                sc.file.controller.pivot_deep_expansions = n;
                sc.file.controller.pivot_deep_cell_scale = scale;
            }
            if let Some(n) = deep_patience {
                sc.file.controller.pivot_deep_patience = n;
            }
            if let Some(g) = second_grid {
                sc.file.controller.pivot_second_grid = g;
            }
            if let Some((n, step)) = fallback {
                sc.file.controller.pivot_fallback_goal_offsets = n;
                sc.file.controller.pivot_fallback_goal_step_deg = step;
            }
            if let Some((n, step)) = goal_grid {
                sc.file.controller.pivot_goal_offsets = n;
                sc.file.controller.pivot_goal_step_deg = step;
            }
            if let Some(n) = partial {
                sc.file.controller.pivot_partial_plans = n;
            }
            if let Some(k) = budget {
                let limit = sc.max_duration();
                let c = &mut sc.file.controller;
                c.max_repetitions = (k * c.max_repetitions as f64).round().max(1.0) as u32;
                sc.file.simulation.max_duration_s = k * limit;
            }
            let again = Instant::now();
            sc = Scenario::rebuild(sc).unwrap_or_else(|e| panic!("{e}"));
            start_wall += again.elapsed().as_secs_f64();
        } else {
            start_wall += draw_s;
        }
        let started = Instant::now();
        let cpu_started = process_cpu_s();
        // The last two tracking rows: where the controller was when it met its last switching point.
        let mut last: Vec<mobipulator::sim::TrajectoryRow> = Vec::new();
        let mut controller = sc.controller();
        let mut rows: Vec<(f64, Pose2)> = Vec::new();
        let s = run(
            &mut controller,
            &mut sc.kinematic_plant(),
            &sc.region(),
            sc.max_duration(),
            |r| {
                if diagnose || pivot_offline.is_some() {
                    rows.push((r.s, Pose2::new(r.x_r, r.y_r, r.theta_r)));
                }
                if verbose {
                    if r.phase == "tracking" || last.is_empty() {
                        if last.len() >= 2 {
                            last.remove(0);
                        }
                        last.push(r);
                    } else if let Some(l) = last.last_mut() {
                        l.phase = r.phase.clone();
                    }
                }
            },
        );
        wall += started.elapsed().as_secs_f64();
        let trial_cpu = process_cpu_s() - cpu_started;
        cpu += trial_cpu;
        let searches = controller.sequence_searches();
        seq_runs += searches.len();
        seq_found += searches.iter().filter(|r| r.found).count();
        planners_wall += searches.iter().map(|r| r.wall_s).sum::<f64>();
        let pivots = controller.pivot_searches();
        pv_runs += pivots.len();
        pv_found += pivots.iter().filter(|r| r.found).count();
        pv_repeated += pivots.iter().filter(|r| r.repeated).count();
        for r in pivots.iter().filter(|r| !r.repeated) {
            for (t, w) in pv_stage_wall.iter_mut().zip(r.stage_wall_s) {
                *t += w;
            }
            if !r.found {
                pv_failed_wall += r.stage_wall_s.iter().sum::<f64>();
            }
        }
        pv_shortened += pivots
            .iter()
            .filter(|r| r.found && r.moves < r.found_moves)
            .count();
        let replacements = controller.replacement_searches();
        rep_runs += replacements.len();
        rep_found += replacements.iter().filter(|r| r.found).count();
        for r in replacements {
            rep_wall.0 += r.wall_s.0;
            rep_wall.1 += r.wall_s.1;
        }
        path_min += sc.path.duration() / 60.0;
        reps += s.repetitions as u64;
        let mut t_switch = None;
        for (t, e) in &s.events {
            match e {
                Event::SwitchingPoint { .. } => t_switch = Some(*t),
                Event::Escaped { .. } | Event::EscapeFailed { .. } => {
                    if let Some(t0) = t_switch.take() {
                        escape_time += t - t0;
                    }
                }
                _ => {}
            }
        }
        if s.switching_points > 0 {
            met += 1;
        }
        let class = match &s.outcome {
            Outcome::Completed => {
                completed += 1;
                if s.switching_points > 0 {
                    escaped += 1;
                }
                "completed".to_string()
            }
            other => other.failure_class().to_string(),
        };
        if verbose {
            eprintln!(
                "trial {i}: {class} ({:?}), {} switching point(s), {} repetitions, {:.0} s, path {:.0} s, {trial_cpu:.2} s CPU; last event {:?}",
                s.outcome,
                s.switching_points,
                s.repetitions,
                s.duration,
                sc.path.duration(),
                s.events.last()
            );
            for r in searches {
                eprintln!(
                    "    sequence search at s = {:.3}: {}, depth {}, {} expanded, {} states; tracking from the best gets to s = {:.3} (from {:.3}), LL' {:.4} m; spans s {:.3}..{:.3}",
                    r.s_start,
                    if r.found { "found" } else { "none" },
                    r.depth,
                    r.expanded,
                    r.states,
                    r.best_s_reached,
                    r.start_s_reached,
                    r.best_min_length_m,
                    r.s_span.0,
                    r.s_span.1
                );
            }
            // EVENTS=1: every event of the run, with its time.
            if std::env::var("EVENTS").is_ok() {
                for (t, e) in &s.events {
                    eprintln!("    t = {t:.1} s: {e:?}");
                }
            }
            for r in pivots {
                eprintln!(
                    "    pivot planner at s = {:.3}: {}{}, {} moves, {:.0} s of motion (found {}, {:.0} s), s {:.3}..{:.3}; {} goals, {} expanded, {} states, {} tested; nearest {:.1} cm (from {:.1} cm, last improved at expansion {}, longest stall {}); children {}, {} dropped by the cells, {} over the time left, {} moves refused by H; stages {:.2}/{:.2}/{:.2}/{:.2} s wall; pinch at s = {:.4}, from x_R = ({:.4} m, {:.4} m, {:.2}°)",
                    r.s_start,
                    if r.found { "found" } else { "none" },
                    if r.repeated {
                        " (not run again)"
                    } else if r.deep && r.fallback {
                        " in the deep search, on the second grid"
                    } else if r.deep {
                        " in the deep search"
                    } else if r.fallback {
                        " on the second grid"
                    } else {
                        ""
                    },
                    r.moves,
                    r.motion_s,
                    r.found_moves,
                    r.found_motion_s,
                    r.s_span.0,
                    r.s_span.1,
                    r.goals,
                    r.expanded,
                    r.states,
                    r.tests,
                    100.0 * r.best_distance_m,
                    100.0 * r.start_distance_m,
                    r.best_at_expansion,
                    r.longest_stall,
                    r.children,
                    r.dedup_dropped,
                    r.over_time,
                    r.h_refused,
                    r.stage_wall_s[0],
                    r.stage_wall_s[1],
                    r.stage_wall_s[2],
                    r.stage_wall_s[3],
                    r.s_ref,
                    r.start_shape.x,
                    r.start_shape.y,
                    r.start_shape.theta.to_degrees()
                );
            }
            for t in controller.tubes() {
                eprintln!(
                    "    tube at s = {:.3} (exit {:.3}), θ_R {:.1}°: value {:.1} mm, {:.0} mm wide there, {:.0} mm at the exit; alpha_policy crosses: {}",
                    t.s,
                    t.s_exit,
                    t.theta_r.to_degrees(),
                    1e3 * t.value_m,
                    1e3 * t.entry_width_m,
                    1e3 * t.exit_width_m,
                    t.alpha_policy_crosses
                );
            }
            for r in replacements {
                let goals: usize = r.goal_marks.iter().map(|g| g.1).sum();
                eprintln!(
                    "    re-placement search at s = {:.3}: {}, {goals} goals at {} marks {:?}; depth {}, {} expanded, {} states, {} tested; nearest goal from the start {:.1} cm, {:.1}°, Δs {:.3}; nearest reached {:.1} cm, {:.1}°, Δs {:.3} (goal at s = {:.3}), at a goal's s {:.1} cm, {:.1}°; {:.2} s goals, {:.2} s search",
                    r.s_start,
                    if r.found { "found" } else { "none" },
                    r.goal_marks.len(),
                    r.goal_marks
                        .iter()
                        .map(|(s, n)| format!("{s:.3}:{n}"))
                        .collect::<Vec<_>>(),
                    r.depth,
                    r.expanded,
                    r.states,
                    r.tests,
                    100.0 * r.start_distance.0,
                    r.start_distance.1,
                    r.start_distance.2,
                    100.0 * r.best_distance.0,
                    r.best_distance.1,
                    r.best_distance.2,
                    r.best_goal_s,
                    100.0 * r.best_at_goal_s.0,
                    r.best_at_goal_s.1,
                    r.wall_s.0,
                    r.wall_s.1
                );
            }
            if last.len() == 2 && !matches!(s.outcome, Outcome::Completed) {
                let (a, b) = (&last[0], &last[1]);
                let turning = (b.theta_p_target - a.theta_p_target).abs() > 1e-9;
                let (dx, dy) = (b.x_p_target - a.x_p_target, b.y_p_target - a.y_p_target);
                let phi = (dy.atan2(dx) - b.theta_p).to_degrees();
                let phi = (phi + 540.0).rem_euclid(360.0) - 180.0;
                let what = if turning {
                    "in a turn".to_string()
                } else {
                    format!("on a straight move towards {phi:.0}° in the sheet's frame")
                };
                eprintln!(
                    "    last tracked at s = {:.3}, {what}; x_R = ({:.4} m, {:.4} m, {:.1}°)",
                    b.s,
                    b.x_r,
                    b.y_r,
                    b.theta_r.to_degrees()
                );
            }
        }
        if let (Some(n), false, Some(&(s_end, end))) = (
            pivot_offline,
            matches!(s.outcome, Outcome::Completed),
            rows.last(),
        ) {
            let t0 = Instant::now();
            let s_ref = s_end + sc.file.controller.lookahead_s() / sc.path.duration();
            let (plan, r) = controller.pivot_search(end, s_end, s_ref, n);
            let w = t0.elapsed().as_secs_f64();
            pivot_runs += 1;
            pivot_wall += w;
            if plan.is_some() {
                pivot_found += 1;
                pivot_motion.push(r.motion_s);
            }
            eprintln!(
                "trial {i}: pivot planner from s = {s_end:.3}: {}, {} moves, {:.0} s of motion, s {:.3}..{:.3}; {} goals, {} expanded, {} states, {} tested; nearest {:.1} cm (from {:.1} cm); {w:.2} s wall",
                if r.found { "found" } else { "none" },
                r.moves,
                r.motion_s,
                r.s_span.0,
                r.s_span.1,
                r.goals,
                r.expanded,
                r.states,
                r.tests,
                100.0 * r.best_distance_m,
                100.0 * r.start_distance_m,
            );
            // The nearest goal from the start: h's distance, θ_R and s apart; the parking cycles'
            // rate across x̂ there, and the motion that distance takes at that rate.
            eprintln!(
                "trial {i}: nearest goal from the start: h {:.1} cm away, θ_R {:.0}°, {:.1} s of path; parking cycles {:.2} mm/s across x̂, {:.0} s of motion at that rate",
                100.0 * r.start_goal.0,
                r.start_goal.1.to_degrees(),
                r.start_goal.2,
                1e3 * r.cycle_rate_m_per_s,
                r.start_goal.0 / r.cycle_rate_m_per_s.max(1e-12)
            );
            offline_goals.push(r.start_goal);
            offline_rates.push(r.cycle_rate_m_per_s);
        }
        // REPLAY=k:c:b,…: the run's last pivot search that found no plan, again from its own start
        // with k times its expansions, cells c times as large and goals b·δt behind (the
        // controller's: 1:1:20).
        if let (Some(list), false) = (&replay, matches!(s.outcome, Outcome::Completed)) {
            if let Some(r0) = pivots.iter().rev().find(|r| !r.found && r.goals > 0) {
                for (k, tune) in list {
                    let t0 = Instant::now();
                    let n = ((r0.expanded.max(1) as f64) * k).round() as usize;
                    let (_, r) =
                        controller.pivot_search_with(r0.start_shape, r0.s_start, r0.s_ref, n, tune);
                    eprintln!(
                        "trial {i}: replay ×{k} expansions, {tune:?}, from s = {:.3} (pinch {:.3}): {}, {} moves, {:.0} s of motion; {} goals, {} expanded, {} states, {} tested; nearest {:.1} cm (from {:.1} cm, last improved at expansion {}); {} dropped by the cells, {} refused by H; {:.1} s",
                        r.s_start,
                        r.s_ref,
                        if r.found { "found" } else { "none" },
                        r.moves,
                        r.motion_s,
                        r.goals,
                        r.expanded,
                        r.states,
                        r.tests,
                        100.0 * r.best_distance_m,
                        100.0 * r.start_distance_m,
                        r.best_at_expansion,
                        r.dedup_dropped,
                        r.h_refused,
                        t0.elapsed().as_secs_f64()
                    );
                }
            }
        }
        // DUMP=file: each failed run's last pivot search that found nothing, a line appended
        // (trial, the run's start pose, the search's start shape, s and pinch, its expansions),
        // for `FROM=file`.
        if let (Ok(dump), false) = (
            std::env::var("DUMP"),
            matches!(s.outcome, Outcome::Completed),
        ) {
            if let Some(r0) = pivots.iter().rev().find(|r| !r.found && r.goals > 0) {
                use std::io::Write;
                let st = sc.start_shape;
                let (x, s0) = (r0.start_shape, r0.s_start);
                let line = format!(
                    "{i} {:?} {:?} {:?} {:?} {:?} {:?} {s0:?} {:?} {}\n",
                    st.x, st.y, st.theta, x.x, x.y, x.theta, r0.s_ref, r0.expanded
                );
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(&dump)
                    .and_then(|mut f| f.write_all(line.as_bytes()))
                    .unwrap_or_else(|e| panic!("{dump}: {e}"));
            }
        }
        if let (false, Some(g)) = (
            matches!(s.outcome, Outcome::Completed),
            controller.give_up(),
        ) {
            let line = give_up_line(&sc, i, &class, g);
            println!("give-up {line}");
            give_ups.push(line);
        }
        if diagnose && !matches!(s.outcome, Outcome::Completed) {
            let what = diagnose_failure(&sc, &rows, i, &mut offsets);
            *diagnoses.entry(what).or_default() += 1;
        }
        by_class.entry(class.clone()).or_default().push(i);
        *classes.entry(class).or_default() += 1;
    }
    if diagnose {
        println!("  oracle's diagnosis of the failures: {diagnoses:?}");
        offsets.sort_by(f64::total_cmp);
        if !offsets.is_empty() {
            println!(
                "  |θ_R − ψ| where the {} runs that stopped on a straight stopped: median {:.1}°, {} within 5°, range {:.1}–{:.1}°",
                offsets.len(),
                offsets[offsets.len() / 2],
                offsets.iter().filter(|&&o| o <= 5.0).count(),
                offsets[0],
                offsets[offsets.len() - 1]
            );
        }
    }
    if pivot_offline.is_some() {
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let need: Vec<f64> = offline_goals
            .iter()
            .zip(&offline_rates)
            .map(|(g, r)| g.0 / r.max(1e-12))
            .collect();
        println!(
            "  nearest goal from the start, medians: h {:.1} cm away, θ_R {:.0}° apart, {:.1} s of path apart; parking cycles {:.2} mm/s across x̂; {:.0} s of motion at that rate",
            100.0 * median(offline_goals.iter().map(|g| g.0).collect()),
            median(offline_goals.iter().map(|g| g.1).collect()).to_degrees(),
            median(offline_goals.iter().map(|g| g.2).collect()),
            1e3 * median(offline_rates.clone()),
            median(need)
        );
        pivot_motion.sort_by(f64::total_cmp);
        println!(
            "  pivot planner offline: {pivot_found} of {pivot_runs} failures found a plan; motion median {:.0} s; {:.1} s wall over all ({:.2} s each)",
            pivot_motion.get(pivot_motion.len() / 2).copied().unwrap_or(f64::NAN),
            pivot_wall,
            pivot_wall / pivot_runs.max(1) as f64
        );
    }
    if !give_ups.is_empty() {
        println!("  where the failures gave up (s stop; pinch s, segment; |θ_R − ψ| at the pinch; escape budget left of total; run time left after the rest of the path at β = 1; repetitions; planners' last result):");
        for l in &give_ups {
            println!("  | {l} |");
        }
    }
    let ran = ran_trials - refused;
    println!(
        "{}{}{} policy, {ran_trials} paths: {completed} completed ({:.0} %); {met} met a switching point, {escaped} of them completed; {refused} refused before running",
        policy.label(),
        if plain { " (plain)" } else { "" },
        if noseq { " (no sequence search)" } else if rep { " (with the re-placement search)" } else if slide { " (with the leaf slide)" } else if tube { " (with tube following)" } else if nopivot { " (without the pivot planner)" } else { "" },
        100.0 * completed as f64 / ran_trials.max(1) as f64
    );
    // Completion among the paths the feasibility oracle does not refuse (`path_infeasible`).
    let proved = classes.get("path_infeasible").copied().unwrap_or(0);
    println!(
        "  {proved} proved infeasible (path_infeasible); {completed}/{} of the others completed ({:.0} %)",
        ran - proved,
        100.0 * completed as f64 / (ran - proved).max(1) as f64
    );
    println!(
        "  repetitions {:.1} per path, escape time {:.1} s per path; classes {classes:?}",
        reps as f64 / ran.max(1) as f64,
        escape_time / ran.max(1) as f64
    );
    for (class, list) in &by_class {
        let list: Vec<String> = list.iter().map(|i| i.to_string()).collect();
        println!("  trials {class}: {}", list.join(","));
    }
    println!("  sequence searches: {seq_runs} run, {seq_found} found a sequence");
    println!(
        "  pivot planner searches: {pv_runs} run, {pv_found} found a plan ({pv_shortened} shortened); {pv_repeated} not run again (a search for a pinch and from a start within a cell of them found no plan before)"
    );
    println!(
        "  pivot planner wall by stage: {:.1} s first grid, {:.1} s second grid, {:.1} s deep on the first, {:.1} s deep on the second; {pv_failed_wall:.1} s in searches that found no plan",
        pv_stage_wall[0], pv_stage_wall[1], pv_stage_wall[2], pv_stage_wall[3]
    );
    println!(
        "  re-placement searches: {rep_runs} run, {rep_found} found a sequence; {:.1} s wall on goals, {:.1} s on the searches",
        rep_wall.0, rep_wall.1
    );
    println!(
        "  controller and ideal plant: {:.3} s wall per minute of path ({wall:.1} s over {path_min:.1} min); {:.3} s CPU ({cpu:.1} s)",
        wall / path_min.max(1e-9),
        cpu / path_min.max(1e-9)
    );
    // The searches alone: the sequence searches, the pivot planner's stages (goals included) and
    // the re-placement searches; not the repetitions' pattern choice, the tracking look-ahead or
    // the plant.
    let planners_wall = planners_wall + pv_stage_wall.iter().sum::<f64>() + rep_wall.0 + rep_wall.1;
    println!(
        "  of that, the escape planners' searches (sequence, pivot planner, re-placement): {:.3} s wall per minute of path ({planners_wall:.1} s)",
        planners_wall / path_min.max(1e-9)
    );
    println!(
        "  drawing the path and searching its start (start.auto, the controller runs from distinct starts included): {:.3} s wall per minute of path ({start_wall:.1} s)",
        start_wall / path_min.max(1e-9)
    );
}

/// One failure's give-up as a table row: trial, class, where it stopped, the pinch (s, straight or
/// turn, |θ_R − ψ| with ψ of the straight at or after it), the budgets left, the planners' last result.
fn give_up_line(
    sc: &Scenario,
    trial: usize,
    class: &str,
    g: &mobipulator::control::GiveUpReport,
) -> String {
    use mobipulator::control::PlannerOutcome;
    let region = sc.region();
    let all = Oracle::new(&region, 0.0).windows(&sc.path);
    let psi = all
        .iter()
        .find(|w| w.s_range.1 > g.pinch_s - 1e-9)
        .map(|w| w.psi);
    let off = psi.map_or("-".to_string(), |p| {
        format!(
            "{:.1}°",
            mobipulator::model::wrap_angle(g.pinch_shape.theta - p)
                .abs()
                .to_degrees()
        )
    });
    let rest = (1.0 - g.s).max(0.0) * sc.path.duration();
    let planner = match g.planner {
        PlannerOutcome::NotTried => "none tried".to_string(),
        PlannerOutcome::SearchesSpent => "4 searches spent".to_string(),
        PlannerOutcome::SequenceRan => "sequence ran".to_string(),
        PlannerOutcome::PlanRan => "plan ran".to_string(),
        PlannerOutcome::PartialRan => "partial plan ran".to_string(),
        PlannerOutcome::NoPlan { expanded, goals } => {
            format!("no plan ({expanded} expanded, {goals} goals)")
        }
        PlannerOutcome::TooLong {
            motion_s,
            budget_left_s,
            run_slack_s,
        } => format!(
            "plan too long ({motion_s:.0} s; budget left {budget_left_s:.0} s, run slack {run_slack_s:.0} s)"
        ),
    };
    format!(
        "{trial} | {class} | {:.3} | {:.3} {} | {off} | {:.0}/{:.0} s | {:.0}/{:.0} s | {} | {planner}",
        g.s,
        g.pinch_s,
        if g.pinch_on_turn { "turn" } else { "straight" },
        g.escape_budget_s - g.escape_elapsed_s,
        g.escape_budget_s,
        g.run_limit_s - g.run_time_s - rest,
        g.run_limit_s,
        g.repetitions,
    )
}

/// `FROM=file`: the searches `DUMP=file` saved, again with each tuning of `list` (times their
/// expansions), from their trial's path (batch seed 1) started at the pose the run took.
fn replay_from(
    from: &str,
    template_file: &std::path::Path,
    list: &[(f64, PivotTuning)],
    subset: Option<&[usize]>,
) {
    let text = std::fs::read_to_string(from).unwrap_or_else(|e| panic!("{from}: {e}"));
    let base = std::fs::read_to_string(template_file).unwrap_or_else(|e| panic!("{e}"));
    let (mut found, mut total) = (vec![0usize; list.len()], 0usize);
    let mut motions: Vec<Vec<f64>> = vec![Vec::new(); list.len()];
    for line in text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 10 {
            continue;
        }
        let n = |k: usize| -> f64 {
            f[k].parse()
                .unwrap_or_else(|e| panic!("{from}: {line}: {e}"))
        };
        let i: usize = f[0]
            .parse()
            .unwrap_or_else(|e| panic!("{from}: {line}: {e}"));
        if subset.is_some_and(|l| !l.contains(&i)) {
            continue;
        }
        total += 1;
        let start = format!(
            "auto = false\nx_r = {:?}\ny_r = {:?}\ntheta_r_deg = {:?}",
            n(1),
            n(2),
            n(3).to_degrees()
        );
        let dir = std::env::temp_dir().join(format!("escape_bench_from_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        let tf = dir.join("t.toml");
        std::fs::write(&tf, base.replacen("auto = true", &start, 1))
            .unwrap_or_else(|e| panic!("{e}"));
        let template = Template::load(&tf).unwrap_or_else(|e| panic!("{e}"));
        let (_, sc, _) = draw_trial(&template, 1, i);
        let sc = sc.unwrap_or_else(|e| panic!("trial {i}: {e}"));
        let controller = sc.controller();
        let shape = Pose2::new(n(4), n(5), n(6));
        let (s0, s_ref, expanded) = (n(7), n(8), n(9));
        for (j, (k, tune)) in list.iter().enumerate() {
            let t0 = Instant::now();
            let c0 = process_cpu_s();
            let m = ((expanded.max(1.0)) * k).round() as usize;
            let (_, r) = controller.pivot_search_with(shape, s0, s_ref, m, tune);
            if r.found {
                found[j] += 1;
                motions[j].push(r.motion_s);
            }
            if j == 0 {
                // What bounds the parking cycles from the start.
                let cy = &r.start_cycles;
                let best = cy.iter().filter(|c| c.time_s > 0.0).max_by(|p, q| {
                    (p.across_m.abs() / p.time_s).total_cmp(&(q.across_m.abs() / q.time_s))
                });
                let max_turn = cy.iter().map(|c| c.out_turn_rad.abs()).fold(0.0, f64::max);
                let max_t2 = cy
                    .iter()
                    .map(|c| c.second_slide_m.abs())
                    .fold(0.0, f64::max);
                let slide_share = cy.iter().map(|c| c.slide_s).sum::<f64>()
                    / cy.iter().map(|c| c.time_s).sum::<f64>().max(1e-12);
                println!(
                    "trial {i}: start: θ_R turns {:.2}°/s of path with h held; LL' piece {:.1} cm; {} cycles in H; largest pivot-out turn {:.1}°, largest second slide {:.1} cm; slides {:.0} % of the cycles' time",
                    r.start_turn_rate.to_degrees(),
                    100.0 * r.start_piece_m,
                    cy.len(),
                    max_turn.to_degrees(),
                    100.0 * max_t2,
                    100.0 * slide_share
                );
                if let Some(c) = best {
                    println!(
                        "trial {i}: fastest across: slide {:.1} cm, pivot {:+.1} s turning {:+.1}°, slide {:.1} cm (of a {:.1} cm piece): {:+.1} mm across, {:+.1}° net, {:.1} s ({:.1} s slides): {:.2} mm/s",
                        100.0 * c.first_slide_m,
                        c.out_s,
                        c.out_turn_rad.to_degrees(),
                        100.0 * c.second_slide_m,
                        100.0 * c.second_piece_m,
                        1e3 * c.across_m,
                        c.turn_rad.to_degrees(),
                        c.time_s,
                        c.slide_s,
                        1e3 * c.across_m.abs() / c.time_s
                    );
                }
            }
            println!(
                "trial {i}: replay {j} ×{k} from s = {s0:.3} (pinch {s_ref:.3}): {}, {} moves, {:.0} s of motion; {} goals, {} expanded, {} states, {} tested; nearest {:.1} cm (from {:.1} cm, last improved at {}); cycles {:.2} mm/s; {} dropped, {} refused; {:.1} s wall, {:.1} s CPU",
                if r.found { "found" } else { "none" },
                r.moves,
                r.motion_s,
                r.goals,
                r.expanded,
                r.states,
                r.tests,
                100.0 * r.best_distance_m,
                100.0 * r.start_distance_m,
                r.best_at_expansion,
                1e3 * r.cycle_rate_m_per_s,
                r.dedup_dropped,
                r.h_refused,
                t0.elapsed().as_secs_f64(),
                process_cpu_s() - c0
            );
        }
    }
    for (j, (k, tune)) in list.iter().enumerate() {
        println!(
            "replay {j} ×{k} {tune:?}: {} of {total} found; motion {:?}",
            found[j],
            motions[j].iter().map(|m| m.round()).collect::<Vec<_>>()
        );
    }
}

/// The oracle's view of a failed run: which case it is (module doc), with a line on stderr.
fn diagnose_failure(
    sc: &Scenario,
    rows: &[(f64, Pose2)],
    trial: usize,
    offsets: &mut Vec<f64>,
) -> &'static str {
    let region = sc.region();
    let oracle = Oracle::new(&region, 0.0);
    if let Err(proof) = oracle.check(&sc.path) {
        eprintln!("trial {trial}: infeasible: {proof}");
        return "infeasible";
    }
    let Some(&(s_end, end)) = rows.last() else {
        return "no rows";
    };
    let all = oracle.windows(&sc.path);
    let Some(st) = all.iter().find(|w| w.s_range.1 > s_end - 1e-9) else {
        eprintln!("trial {trial}: stopped at s = {s_end:.3}, after the last straight");
        return "after the last straight";
    };
    let on = st.s_range.0 <= s_end + 1e-9;
    // θ_R where the run last entered this straight going forwards (or now, before it).
    let entry = if on {
        rows.windows(2)
            .rev()
            .find(|w| w[0].0 < st.s_range.0 && w[1].0 >= st.s_range.0)
            .map(|w| w[1])
    } else {
        None
    };
    let deg = |x: f64| x.to_degrees();
    let inside = |theta: f64| {
        st.windows.iter().any(|&(u1, u2)| {
            let t = st.psi + mobipulator::model::wrap_angle(theta - st.psi);
            let t = if t < u1 { t + std::f64::consts::TAU } else { t };
            t >= u1 && t <= u2
        })
    };
    let windows: Vec<String> = st
        .windows
        .iter()
        .map(|&(a, b)| format!("[{:.0}°, {:.0}°]", deg(a), deg(b)))
        .collect();
    let theta_in = entry.map_or(end.theta, |e| e.1.theta);
    let in_window = inside(theta_in);
    let from_entry = entry.and_then(|e| oracle.crossable_from(&sc.path, e.0, &e.1));
    let from_here = if on {
        oracle.crossable_from(&sc.path, s_end, &end)
    } else {
        None
    };
    // The sideways authority on the straight's leaf where the run stopped: the bracket [f_β, f_α]
    // moves the robot across g by sin(ψ − θ_R)/2a per unit area in (position along g, travel).
    let off = mobipulator::model::wrap_angle(end.theta - st.psi);
    if on {
        offsets.push(off.abs().to_degrees());
    }
    eprintln!(
        "trial {trial}: |θ_R − ψ| where it stopped {:.1}°",
        off.abs().to_degrees()
    );
    eprintln!(
        "trial {trial}: stopped at s = {s_end:.3} {} the straight from waypoint {} to {} (ψ = {:.0}°, {:.3} m, s {:.3}..{:.3}); entry windows {}; θ_R {} {:.0}° ({}); crossable from the entry state: {:?}, from where it stopped: {:?}",
        if on { "on" } else { "before" },
        st.from_waypoint,
        st.to_waypoint,
        deg(st.psi),
        st.length_m,
        st.s_range.0,
        st.s_range.1,
        windows.join(" "),
        if on { "entering it" } else { "now" },
        deg(theta_in),
        if in_window { "inside" } else { "outside" },
        from_entry,
        from_here,
    );
    // The tube (`control::tube`) of the straight from the state the run entered it with, and from
    // where it stopped: value (mm of LL' slack over 2w; negative outside), tube width, best value.
    let kin = sc.kinematics();
    let two_w = 2.0 * sc.file.controller.escape_clearance_m();
    let tube = |st: Option<(f64, Pose2)>| {
        st.and_then(|(s, x)| mobipulator::control::tube_at(&kin, &region, &sc.path, s, &x, two_w))
            .map_or("-".to_string(), |(v, w, top)| {
                format!(
                    "{:.1} mm (tube {:.0} mm wide, best {:.1} mm)",
                    1e3 * v,
                    1e3 * w,
                    1e3 * top
                )
            })
    };
    eprintln!(
        "trial {trial}: tube value from the entry state {}, from where it stopped {}",
        tube(entry),
        tube(on.then_some((s_end, end)))
    );
    match (on, in_window, from_entry, from_here) {
        (false, true, _, _) => "in the turn before, θ_R inside the window",
        (false, false, _, _) => "in the turn before, θ_R outside the window",
        (true, false, _, _) => "on the straight, entered outside the window",
        (true, true, Some(false), _) => {
            "on the straight, entered in the window at a place that cannot cross"
        }
        (true, true, _, Some(true)) => "on the straight, still crossable from where it stopped",
        (true, true, _, _) => "on the straight, entered crossable, stopped where it cannot cross",
    }
}

/// Ends the program with exit code 2: option `name` has `value`, which is not `want`.
fn refuse(name: &str, value: &str, want: &str) -> ! {
    eprintln!("escape_bench: {name} = {value:?} is not {want}");
    std::process::exit(2)
}

/// Environment option `name` parsed, when it is set; a value that does not parse is refused
/// ([`refuse`]).
fn env_parsed<T: std::str::FromStr>(name: &str) -> Option<T> {
    let v = std::env::var(name).ok()?;
    Some(
        v.trim()
            .parse()
            .unwrap_or_else(|_| refuse(name, &v, &format!("a {}", kind::<T>()))),
    )
}

/// Environment option `name` as `n:x` (a count and a number), when it is set.
fn env_pair(name: &str) -> Option<(u32, f64)> {
    let v = std::env::var(name).ok()?;
    let pair = v
        .split_once(':')
        .and_then(|(n, x)| Some((n.trim().parse().ok()?, x.trim().parse().ok()?)));
    Some(pair.unwrap_or_else(|| refuse(name, &v, "n:step (a whole number, a number)")))
}

/// Environment option `name` as a list split at `sep`, every item parsed, when it is set.
fn env_list<T: std::str::FromStr>(name: &str, sep: char) -> Option<Vec<T>> {
    let v = std::env::var(name).ok()?;
    let items: Option<Vec<T>> = v.split(sep).map(|t| t.trim().parse().ok()).collect();
    Some(items.unwrap_or_else(|| {
        refuse(
            name,
            &v,
            &format!("a list of {}s separated by '{sep}'", kind::<T>()),
        )
    }))
}

/// What a value of type T is, in words.
fn kind<T>() -> &'static str {
    match std::any::type_name::<T>() {
        "u32" | "u64" | "usize" => "whole number",
        "f64" | "f32" => "number",
        _ => "value",
    }
}
