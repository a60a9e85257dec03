//! Every committed scenario file loads, as a single run and as a batch template.

use std::path::Path;

use mobipulator::scenario::sampling::Template;
use mobipulator::scenario::Scenario;

fn scenario_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            scenario_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "toml")
            // The gate's and the calibration's files are not scenarios: tests/gate.rs and
            // tests/calibrate.rs load them with their own loaders.
            && p.file_name()
                .is_some_and(|n| n != "gate.toml" && n != "calibration.toml")
        {
            out.push(p);
        }
    }
}

#[test]
fn every_scenario_file_loads() {
    let mut files = Vec::new();
    scenario_files(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios"),
        &mut files,
    );
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    for f in &files {
        let t = Template::load(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        if t.draws.is_empty() {
            Scenario::load(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        }
    }
}

#[test]
fn an_error_in_a_base_file_names_the_base_file_and_its_line() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("base.toml"), "# common\n[robot]\na = -0.03\n").unwrap();
    std::fs::write(
        d.path().join("exp.toml"),
        "base = \"base.toml\"\n[sheet]\nwidth = 0.25\n",
    )
    .unwrap();
    let e = Scenario::load(&d.path().join("exp.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("base.toml:3:1") && e.contains("robot.a") && e.contains("-0.03"),
        "{e}"
    );
    let e = Template::load(&d.path().join("exp.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("base.toml:3:1"), "{e}");
    // A table in both files is one table: the base's keys under the file's header, and an error in
    // one of them still names the base's file and line.
    std::fs::write(
        d.path().join("base.toml"),
        "[robot]\na = 0.03\nc = -0.012\n[sheet]\nwidth = 0.25\n",
    )
    .unwrap();
    std::fs::write(
        d.path().join("exp2.toml"),
        "base = \"base.toml\"\n[robot]\nb = 0.03\n",
    )
    .unwrap();
    let e = Scenario::load(&d.path().join("exp2.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("base.toml:3:1") && e.contains("robot.c") && e.contains("-0.012"),
        "{e}"
    );
    // The file's key wins over the base's: the bad radius is overridden, and the scenario loads.
    std::fs::write(
        d.path().join("exp3.toml"),
        "base = \"base.toml\"\n[robot]\nb = 0.028\nc = 0.011\n",
    )
    .unwrap();
    let s = Scenario::load(&d.path().join("exp3.toml")).unwrap();
    let r = &s.file.robot;
    assert_eq!((r.a, r.b, r.c), (0.03, 0.028, 0.011));
}

#[test]
fn a_bad_draw_from_a_base_file_names_the_base_file() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("base.toml"),
        "# common\n[robot]\nc = { uniform = [-0.01, 0.02] }\n",
    )
    .unwrap();
    std::fs::write(
        d.path().join("exp.toml"),
        "base = \"base.toml\"\n[sheet]\nwidth = 0.25\n",
    )
    .unwrap();
    let t = Template::load(&d.path().join("exp.toml")).unwrap();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
    let e = (0..100)
        .find_map(|_| t.sample(&mut rng).0.err())
        .expect("some draw is negative");
    assert!(
        e.to_string().contains("base.toml:3:1") && e.to_string().contains("robot.c"),
        "{e}"
    );
}

#[test]
fn the_realistic_robot_never_draws_an_invalid_robot() {
    let t = Template::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/hexagon_closed_loop.toml"),
    )
    .unwrap();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(2);
    for _ in 0..500 {
        if let Err(e) = t.sample(&mut rng).0 {
            panic!("{e}");
        }
    }
}

/// `scenarios/hexagon.toml` with every commented-out `key = value` line and `[table]` header made
/// live: its comments claim to show each key at its default.
fn hexagon_with_its_defaults_written() -> (String, usize) {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/hexagon.toml"),
    )
    .unwrap();
    let mut live = 0;
    let lines: Vec<String> = text
        .lines()
        .map(|l| {
            let Some(rest) = l.strip_prefix("# ") else {
                return l.to_string();
            };
            let key = rest.split('=').next().unwrap_or("").trim_end();
            let is_key = rest.contains('=')
                && !key.is_empty()
                && key
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
            if rest.starts_with('[') || is_key {
                live += usize::from(is_key);
                rest.to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    (lines.join("\n"), live)
}

#[test]
fn the_hexagon_files_commented_defaults_are_the_built_in_defaults() {
    let (written, keys) = hexagon_with_its_defaults_written();
    assert!(keys > 60, "{keys} keys made live:\n{written}");
    let live = Scenario::from_toml(&written, "hexagon_defaults.toml", "hexagon")
        .unwrap_or_else(|e| panic!("{e}\n{written}"));
    let built_in = Scenario::from_toml("name = \"hexagon\"\n", "built_in.toml", "hexagon").unwrap();
    // Field by field, so a failure names the table that differs.
    let (a, b) = (&live.file, &built_in.file);
    assert_eq!(a.robot, b.robot);
    assert_eq!(a.sheet, b.sheet);
    assert_eq!(a.path, b.path);
    assert_eq!(a.start, b.start);
    assert_eq!(a.controller, b.controller);
    assert_eq!(a.simulation, b.simulation);
    assert_eq!(a.physics, b.physics);
    assert_eq!(a.camera, b.camera);
    assert_eq!(live.start_shape, built_in.start_shape);
}
