//! Fixtures shared by several test crates (each includes this with `mod common;`).

/// A short path that meets switching point R: the robot straddles the +y edge and the sheet turns
/// −86° about that edge's midpoint, on the kinematic plant (fast). θ_R is drawn per trial from
/// N(−82°, `theta_std_deg`); `extra` is appended after `[simulation] plant = "kinematic"`, so it may add
/// simulation keys or start new tables.
pub fn r_turn_scenario(name: &str, theta_std_deg: f64, extra: &str) -> String {
    format!(
        r#"
name = "{name}"
[path]
kind = "waypoints"
reference_point = "edge_plus_y"
waypoints = [[0.0, 0.0, 0.0], [0.0, 0.0, -86.0]]
[start]
x_r = -0.00338
y_r = 0.1397
theta_r_deg = {{ normal = [-82.0, {theta_std_deg:?}] }}
[simulation]
plant = "kinematic"
{extra}"#
    )
}

/// Sorted names and bytes of the files in `dir` (none when it does not exist).
#[allow(dead_code)] // not every test crate that includes `common` lists folders
pub fn folder_files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<(String, Vec<u8>)> = entries
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}
