//! `base = "other.toml"`: a scenario file may build on another, so common settings are written once.
//!
//! The two texts are joined: the file's own top-level keys, then the base (without its `name`), then
//! the file's tables. A table or key may stand in only one of them (TOML refuses a duplicate, and the
//! error says where). Errors in the joined text are mapped back to the file and line they came from.

use std::path::Path;

use super::ScenarioError;

/// Which source file each line of a joined text came from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LineMap {
    /// (file, first line in that file, number of lines), in joined order.
    segments: Vec<(String, usize, usize)>,
}

impl LineMap {
    fn push(&mut self, file: &str, first: usize, count: usize) {
        if count > 0 {
            self.segments.push((file.to_string(), first, count));
        }
    }

    /// The source file and line of joined line `line` (1-based).
    pub fn source(&self, line: usize) -> Option<(&str, usize)> {
        let mut at = 1;
        for (f, first, n) in &self.segments {
            if line < at + n {
                return Some((f, first + (line - at)));
            }
            at += n;
        }
        None
    }

    /// Rewrites an error's file and line to where the offending text really is.
    pub fn remap(&self, e: ScenarioError) -> ScenarioError {
        match e {
            ScenarioError::Parse {
                line,
                column,
                message,
                file,
            } => match self.source(line) {
                Some((f, l)) => ScenarioError::Parse {
                    file: f.to_string(),
                    line: l,
                    column,
                    message,
                },
                None => ScenarioError::Parse {
                    file,
                    line,
                    column,
                    message,
                },
            },
            ScenarioError::Invalid {
                file,
                key,
                location: Some((line, col)),
                value,
                message,
            } => match self.source(line) {
                Some((f, l)) => ScenarioError::Invalid {
                    file: f.to_string(),
                    key,
                    location: Some((l, col)),
                    value,
                    message,
                },
                None => ScenarioError::Invalid {
                    file,
                    key,
                    location: Some((line, col)),
                    value,
                    message,
                },
            },
            other => other,
        }
    }
}

fn io(file: &str, e: impl std::fmt::Display) -> ScenarioError {
    ScenarioError::Io {
        file: file.to_string(),
        message: e.to_string(),
    }
}

/// The value of a top-level `key = "…"` line in the head of a text, with its line index.
fn head_string(lines: &[&str], key: &str) -> Option<(usize, String)> {
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim_start();
        if t.starts_with('[') {
            return None;
        }
        if let Some(rest) = t.strip_prefix(key) {
            let rest = rest.trim_start();
            if let Some(v) = rest.strip_prefix('=') {
                let v = v.trim();
                let v = v.split('#').next().unwrap_or("").trim();
                return Some((i, v.trim_matches('"').to_string()));
            }
        }
    }
    None
}

/// Reads a scenario file and, recursively, the base it names: the joined text and its line map.
pub fn read(path: &Path) -> Result<(String, LineMap), ScenarioError> {
    read_depth(path, 0)
}

fn read_depth(path: &Path, depth: usize) -> Result<(String, LineMap), ScenarioError> {
    let file = path.display().to_string();
    if depth > 8 {
        return Err(io(&file, "`base` files nest more than 8 deep (a cycle?)"));
    }
    let text = std::fs::read_to_string(path).map_err(|e| io(&file, e))?;
    let lines: Vec<&str> = text.lines().collect();
    let Some((_, base)) = head_string(&lines, "base") else {
        let mut map = LineMap::default();
        map.push(&file, 1, lines.len());
        return Ok((text, map));
    };
    let base_path = path.parent().unwrap_or(Path::new(".")).join(&base);
    let (base_text, base_map) = read_depth(&base_path, depth + 1).map_err(|e| match e {
        ScenarioError::Io { file: f, message } => {
            io(&f, format!("{message} (the base of '{file}')"))
        }
        other => other,
    })?;
    let head_len = lines
        .iter()
        .position(|l| l.trim_start().starts_with('['))
        .unwrap_or(lines.len());
    let mut out = String::new();
    let mut map = LineMap::default();
    for l in &lines[..head_len] {
        out.push_str(l);
        out.push('\n');
    }
    map.push(&file, 1, head_len);
    // The base's own top-level `name` and `base` lines are the base's business, not this file's.
    let base_lines: Vec<&str> = base_text.lines().collect();
    let base_head = base_lines
        .iter()
        .position(|l| l.trim_start().starts_with('['))
        .unwrap_or(base_lines.len());
    for (i, l) in base_lines.iter().enumerate() {
        let t = l.trim_start();
        let own =
            i < base_head && (t.starts_with("name") || t.starts_with("base")) && t.contains('=');
        out.push_str(if own { "" } else { l });
        out.push('\n');
        let (f, src) = base_map
            .source(i + 1)
            .map(|(f, l)| (f.to_string(), l))
            .unwrap_or((base.clone(), i + 1));
        map.push(&f, src, 1);
    }
    for l in &lines[head_len..] {
        out.push_str(l);
        out.push('\n');
    }
    map.push(&file, head_len + 1, lines.len() - head_len);
    Ok((out, map))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joins_and_maps_lines_back() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(
            d.path().join("robot.toml"),
            "name = \"robot\"\n[robot]\na = 0.031\n",
        )
        .unwrap();
        std::fs::write(
            d.path().join("exp.toml"),
            "name = \"exp\"\nbase = \"robot.toml\"\n\n[sheet]\nwidth = 0.3\n",
        )
        .unwrap();
        let (text, map) = read(&d.path().join("exp.toml")).unwrap();
        let parsed: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(parsed["name"].as_str(), Some("exp"));
        assert_eq!(parsed["robot"]["a"].as_float(), Some(0.031));
        assert_eq!(parsed["sheet"]["width"].as_float(), Some(0.3));
        let line_of = |needle: &str| text.lines().position(|l| l.contains(needle)).unwrap() + 1;
        let (f, l) = map.source(line_of("a = 0.031")).unwrap();
        assert!(f.ends_with("robot.toml") && l == 3, "{f}:{l}");
        let (f, l) = map.source(line_of("width = 0.3")).unwrap();
        assert!(f.ends_with("exp.toml") && l == 5, "{f}:{l}");
    }
}
