//! Dev tool: searches short random paths for ones that drive the robot into a switching point of a
//! given kind (P, Q or R) and prints them as scenario TOML. How `scenarios/switch_*.toml` were found.
//!
//! cargo run --release --example find_switching -- P 500

use mobipulator::control::Event;
use mobipulator::model::SwitchKind;
use mobipulator::scenario::Scenario;
use mobipulator::sim::{run, Outcome};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let want = match args.get(1).map(String::as_str) {
        Some("P") => SwitchKind::P,
        Some("Q") => SwitchKind::Q,
        _ => SwitchKind::R,
    };
    let tries: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(300);
    let refs = ["edge_minus_x", "centre", "edge_plus_y", "edge_minus_y"];
    let (mut met, mut completed) = (0, 0);
    for seed in 0..tries {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let reference = refs[rng.random_range(0..refs.len())];
        // Straddle one of the four edges, heading into the sheet, anywhere along it.
        let edge = rng.random_range(0..4);
        let along: f64 = rng.random_range(-0.9..0.9f64);
        let (hw, hh) = (0.2159 / 2.0, 0.2794 / 2.0);
        let (ex, ey, heading) = match edge {
            0 => (-hw, along * (hh - 0.035), 0.0),
            1 => (hw, along * (hh - 0.035), 180.0),
            2 => (along * (hw - 0.035), -hh, 90.0),
            _ => (along * (hw - 0.035), hh, -90.0),
        };
        let x_r0 = (ex * 1e5f64).round() / 1e5;
        let y_r: f64 = (ey * 1000.0f64).round() / 1000.0;
        let theta_r: f64 = heading + rng.random_range(-30.0..30.0f64).round();
        let mut waypoints = vec![[0.0, 0.0, 0.0]];
        let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..rng.random_range(1..4) {
            if rng.random_bool(0.5) {
                let d: f64 = rng.random_range(0.03..0.15);
                let dir = th.to_radians() + rng.random_range(-1.5..1.5f64);
                x = ((x + d * dir.cos()) * 1000.0).round() / 1000.0;
                y = ((y + d * dir.sin()) * 1000.0).round() / 1000.0;
            } else {
                th += rng.random_range(-90.0..90.0f64).round();
            }
            waypoints.push([x, y, th]);
        }
        let text = format!(
            "[path]\nkind = \"waypoints\"\nreference_point = \"{reference}\"\nwaypoints = {:?}\n\n[start]\nx_r = {x_r0}\ny_r = {y_r}\ntheta_r_deg = {theta_r}\n",
            waypoints
        );
        // EXTRA: more TOML appended to every candidate, e.g. "[controller]\nbracket_dt_s = 2.0".
        let text = match std::env::var("EXTRA") {
            Ok(extra) => format!("{text}\n{}\n", extra.replace("\\n", "\n")),
            Err(_) => text,
        };
        // Centre the start on L_mid of its line.
        let Ok(mut sc) = Scenario::from_toml(&text, "candidate", "candidate") else {
            continue;
        };
        let region = sc.region();
        let Some(p) = region.segment(&sc.start_shape) else {
            continue;
        };
        sc.file.start.x_r += p.t_mid() * sc.start_shape.theta.cos();
        sc.file.start.y_r += p.t_mid() * sc.start_shape.theta.sin();
        let Ok(sc) = Scenario::rebuild(sc) else {
            continue;
        };
        let dump = std::env::var("DUMP")
            .ok()
            .and_then(|d| d.parse::<u64>().ok())
            == Some(seed);
        let mut rows = Vec::new();
        let s = run(
            &mut sc.controller(),
            &mut sc.kinematic_plant(),
            &sc.region(),
            sc.max_duration().min(600.0),
            |r| {
                if dump {
                    rows.push(r)
                }
            },
        );
        if dump {
            std::fs::write(
                "/tmp/dump.csv",
                mobipulator::files::csv_bytes(&rows).unwrap(),
            )
            .unwrap();
        }
        let kinds: Vec<SwitchKind> = s
            .events
            .iter()
            .filter_map(|(_, e)| {
                if let Event::SwitchingPoint { kind, .. } = e {
                    Some(*kind)
                } else {
                    None
                }
            })
            .collect();
        if std::env::var("DUMP")
            .ok()
            .and_then(|d| d.parse::<u64>().ok())
            == Some(seed)
        {
            std::fs::write("/tmp/dump.toml", &text).unwrap();
            eprintln!("{text}\nstart {:?}", sc.start_shape);
        }
        if std::env::var("VERBOSE").is_ok() && !kinds.is_empty() {
            eprintln!(
                "seed {seed}: {:?} {kinds:?} reps {}",
                s.outcome, s.repetitions
            );
        }
        if !kinds.is_empty() {
            met += 1;
            if s.outcome == Outcome::Completed {
                completed += 1;
            }
        }
        // Tracking alone must really fail: the whole path rolled out under the tracking policy pinches.
        let c = sc.file.controller;
        let policy = c.tracking_policy();
        let (k, reg) = (sc.kinematics(), sc.region());
        let pred = mobipulator::control::Predictor {
            kinematics: &k,
            region: &reg,
            path: &sc.path,
        };
        let alone = pred.rollout(
            sc.start_shape,
            0.0,
            1.0,
            &policy,
            1.05 * sc.path.duration(),
            c.lookahead_step_s,
        );
        let pinches = !alone.stayed_in_h || alone.min_length < c.switch_length_m;
        if pinches
            && s.outcome == Outcome::Completed
            && kinds.contains(&want)
            && s.steps_outside_h == 0
        {
            println!(
                "# seed {seed}: {} switching point(s) {:?}, {} repetitions\n[path]\nkind = \"waypoints\"\nreference_point = \"{reference}\"\nwaypoints = {:?}\n\n[start]\nx_r = {:.5}\ny_r = {:.5}\ntheta_r_deg = {}\n",
                kinds.len(),
                kinds,
                s.repetitions,
                waypoints,
                sc.file.start.x_r,
                sc.file.start.y_r,
                theta_r
            );
        }
    }
    eprintln!("{completed} of {met} paths that met a switching point completed");
}
