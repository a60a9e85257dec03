//! §5.3's escape criterion on the ideal model: a switching point is left only when the look-ahead
//! keeps LL′ at least 2w long, so on the controller's own model (the kinematic plant, no noise) the
//! run that follows an escape keeps LL′ ≥ 2w for the look-ahead's horizon unless a new switching point
//! is declared in it — under both switching policies, at the committed P, Q and R.

use std::path::Path;

use mobipulator::control::SwitchingPolicy;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run, TrajectoryRow};

fn rows(name: &str, policy: SwitchingPolicy) -> (Scenario, Vec<TrajectoryRow>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml"));
    let mut sc = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    sc.file.controller.switching_policy = policy;
    let sc = Scenario::rebuild(sc).unwrap();
    let mut out = Vec::new();
    run(
        &mut sc.controller(),
        &mut sc.kinematic_plant(),
        &sc.region(),
        sc.max_duration(),
        |r| out.push(r),
    );
    (sc, out)
}

#[test]
fn after_an_escape_the_ideal_run_keeps_ll_at_least_2w_for_the_look_ahead() {
    for policy in [SwitchingPolicy::Search, SwitchingPolicy::Paper] {
        for name in ["switch_p", "switch_q", "switch_r"] {
            let (sc, rows) = rows(name, policy);
            let p = &sc.file.controller;
            let (two_w, horizon) = (2.0 * p.escape_clearance_m(), p.lookahead_s());
            let escapes: Vec<usize> = (0..rows.len())
                .filter(|&i| rows[i].event.contains("escaped_"))
                .collect();
            if policy == SwitchingPolicy::Search {
                assert!(!escapes.is_empty(), "{name}: no escape under {policy:?}");
            }
            for &i in &escapes {
                let t0 = rows[i].t;
                let mut shortest = f64::INFINITY;
                for r in rows[i..].iter().take_while(|r| r.t <= t0 + horizon) {
                    if r.t > t0 && r.event.contains("switch_") {
                        break;
                    }
                    shortest = shortest.min(r.segment_length);
                }
                eprintln!(
                    "{name} {policy:?}: escaped at {t0:.1} s ({}); LL' at least {:.1} mm over the next {horizon} s",
                    rows[i].event,
                    1e3 * shortest
                );
                assert!(
                    shortest >= two_w,
                    "{name} {policy:?}: escaped at {t0} s, then LL' = {shortest} m < 2w = {two_w} m"
                );
            }
        }
    }
}
