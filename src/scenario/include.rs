//! `base = "other.toml"`: a scenario file may build on another, so common settings are written once.
//!
//! The two texts are joined: the file's own top-level keys, then the base (without its `name`), then
//! the file's tables. A table (`[controller]`) both write is one table: the base's keys stand under the
//! file's header, and a key both write is the file's (the base's line, with all the lines of its
//! value, is left out). An array of tables (`[[physics.wheels]]`) the file writes replaces the base's
//! whole. Top-level keys may stand in only one of the two (TOML refuses a duplicate, and the error says
//! where). Errors in the joined text are mapped back to the file and line they came from.

use std::path::Path;

use super::ScenarioError;

/// Which source file each line of a joined text came from.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct LineMap {
    /// (file, first line in that file, number of lines), in joined order.
    segments: Vec<(String, usize, usize)>,
}

impl LineMap {
    fn push(&mut self, file: &str, first: usize, count: usize) {
        if count > 0 {
            self.segments.push((file.to_string(), first, count));
        }
    }

    /// The files the joined text came from, each once, the scenario's own first.
    pub(crate) fn files(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for (f, _, _) in &self.segments {
            if !out.contains(&f.as_str()) {
                out.push(f);
            }
        }
        out
    }

    /// The source file and line of joined line `line` (1-based).
    pub(crate) fn source(&self, line: usize) -> Option<(&str, usize)> {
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
    pub(crate) fn remap(&self, e: ScenarioError) -> ScenarioError {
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

/// A scenario file's text; one that is not UTF-8 is an error saying where its first bad byte is.
fn read_text(path: &Path, file: &str) -> Result<String, ScenarioError> {
    let bytes = std::fs::read(path).map_err(|e| io(file, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let good = &e.as_bytes()[..at];
        let line = good.iter().filter(|b| **b == b'\n').count() + 1;
        let column = std::str::from_utf8(good).map_or(0, |g| {
            g.rsplit('\n').next().map_or(0, |l| l.chars().count())
        }) + 1;
        ScenarioError::Parse {
            file: file.to_string(),
            line,
            column,
            message: format!(
                "byte {at} (0x{:02x}) is not UTF-8: a scenario file is UTF-8 text",
                e.as_bytes()[at]
            ),
        }
    })
}

/// The start keys `[start] auto = true` does not use.
const SEARCHED_START_KEYS: [&str; 3] = ["x_r", "y_r", "theta_r_deg"];

/// Refuses a file that writes a start key the search replaces while `[start] auto = true` holds for
/// it — written in the file itself or in a base it builds on: the value written would not be used.
/// `joined` is the file joined with its bases (a key both write is the file's), `map` says where
/// its lines came from. A file may still turn the search on over a base that gives a start (it
/// cannot unset the base's keys), so only the file's own start keys are checked.
fn unused_start_keys(
    own: &str,
    joined: &str,
    map: &LineMap,
    file: &str,
) -> Result<(), ScenarioError> {
    if super::locate::value_text(joined, "start.auto").as_deref() != Some("true") {
        return Ok(());
    }
    let Some((auto_line, _)) = super::locate::key_position(joined, "start.auto") else {
        return Ok(());
    };
    let auto_at = match map.source(auto_line) {
        Some((f, l)) if f == file => format!("line {l}"),
        Some((f, l)) => format!("{f}, line {l}"),
        None => format!("line {auto_line}"),
    };
    for k in SEARCHED_START_KEYS {
        let key = format!("start.{k}");
        if let Some(location) = super::locate::key_position(own, &key) {
            return Err(ScenarioError::Invalid {
                file: file.to_string(),
                key: key.clone(),
                location: Some(location),
                value: super::locate::value_text(own, &key).unwrap_or_default(),
                message: format!(
                    "would not be used: `start.auto = true` ({auto_at}) searches the start \
                     pose; leave {key} out, or set auto = false to start there"
                ),
            });
        }
    }
    Ok(())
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

/// A scenario file read with its bases: what `Scenario::load` and `Template::load` parse.
#[derive(Debug, Clone)]
pub(crate) struct Source {
    /// The joined text.
    pub(crate) text: String,
    /// The file as errors name it.
    pub(crate) file: String,
    /// The scenario's name when it gives none ([`super::default_name`]).
    pub(crate) stem: String,
    /// Where each line of `text` came from.
    pub(crate) map: LineMap,
}

impl Source {
    pub(crate) fn read(path: &Path) -> Result<Self, ScenarioError> {
        let (text, map) = read(path)?;
        refuse_empty(&text, &path.display().to_string())?;
        Ok(Self {
            text,
            file: path.display().to_string(),
            stem: super::default_name(path),
            map,
        })
    }
}

/// Refuses a scenario that sets no key at all (an empty file, or one of comments only): every key
/// has a default, so it would run the built-in hexagon, and a truncated or wrong file is the likelier
/// cause. A scenario of defaults names itself, as `scenarios/hexagon.toml` does. Text that is not
/// TOML is left to the parser, which names its line.
fn refuse_empty(text: &str, file: &str) -> Result<(), ScenarioError> {
    match text.parse::<toml::Table>() {
        Ok(t) if t.is_empty() => Err(ScenarioError::Parse {
            file: file.to_string(),
            line: 1,
            column: 1,
            message: "the file sets no key (it is empty or holds only comments); a scenario of \
                      the built-in defaults sets at least its name, as scenarios/hexagon.toml does"
                .into(),
        }),
        _ => Ok(()),
    }
}

/// The files a scenario reads: itself and, recursively, its bases (the scenario alone when it cannot
/// be read; reading it again reports why). What a command that writes must not write over.
pub(crate) fn files_read(path: &Path) -> Vec<std::path::PathBuf> {
    match read(path) {
        Ok((_, map)) => std::iter::once(path.to_path_buf())
            .chain(map.files().into_iter().map(std::path::PathBuf::from))
            .fold(Vec::new(), |mut v, f| {
                if !v.contains(&f) {
                    v.push(f);
                }
                v
            }),
        Err(_) => vec![path.to_path_buf()],
    }
}

/// Reads a scenario file and, recursively, the base it names: the joined text and its line map.
pub(crate) fn read(path: &Path) -> Result<(String, LineMap), ScenarioError> {
    read_depth(path, &[], None)
}

/// [`read`] with `base` in place of the base the file names (or as its base when it names none): the
/// same experiment on another robot. The file's own `base` line becomes a blank line.
pub(crate) fn read_with_base(path: &Path, base: &Path) -> Result<(String, LineMap), ScenarioError> {
    read_depth(path, &[], Some(base))
}

/// How deep `base` files may nest.
pub(crate) const MAX_BASE_DEPTH: usize = 8;

fn read_depth(
    path: &Path,
    chain: &[std::path::PathBuf],
    base_override: Option<&Path>,
) -> Result<(String, LineMap), ScenarioError> {
    let file = path.display().to_string();
    let canonical = path.canonicalize().map_err(|e| io(&file, e))?;
    if chain.contains(&canonical) {
        let names: Vec<String> = chain
            .iter()
            .chain(std::iter::once(&canonical))
            .map(|p| p.display().to_string())
            .collect();
        return Err(io(
            &file,
            format!("`base` files form a cycle: {}", names.join(" → ")),
        ));
    }
    if chain.len() > MAX_BASE_DEPTH {
        return Err(io(
            &file,
            format!("`base` files nest more than {MAX_BASE_DEPTH} deep"),
        ));
    }
    let chain: Vec<std::path::PathBuf> = chain.iter().cloned().chain([canonical]).collect();
    let text = read_text(path, &file)?;
    let lines: Vec<&str> = text.lines().collect();
    let own_base = head_string(&lines, "base");
    let (base_line, base, base_path) = match (base_override, &own_base) {
        (Some(b), _) => (
            own_base.as_ref().map_or(0, |(l, _)| *l),
            b.display().to_string(),
            b.to_path_buf(),
        ),
        (None, Some((l, b))) => (
            *l,
            b.clone(),
            path.parent().unwrap_or(Path::new(".")).join(b),
        ),
        (None, None) => {
            let mut map = LineMap::default();
            map.push(&file, 1, lines.len());
            unused_start_keys(&text, &text, &map, &file)?;
            return Ok((text, map));
        }
    };
    // The file's own `base` line does not hold when another base stands in for it.
    let dropped = own_base
        .as_ref()
        .filter(|_| base_override.is_some())
        .map(|(l, _)| *l);
    // A base that cannot be read is this file's `base` key's error, at its line.
    let (base_text, base_map) = read_depth(&base_path, &chain, None).map_err(|e| match e {
        ScenarioError::Io { file: f, message } => ScenarioError::Invalid {
            file: file.clone(),
            key: "base".into(),
            location: Some((base_line + 1, 1)),
            value: format!("{base:?}"),
            message: format!("cannot read '{f}': {message}"),
        },
        other => other,
    })?;
    let head_len = lines
        .iter()
        .position(|l| l.trim_start().starts_with('['))
        .unwrap_or(lines.len());
    let mut out = String::new();
    let mut map = LineMap::default();
    for (i, l) in lines[..head_len].iter().enumerate() {
        out.push_str(if Some(i) == dropped { "" } else { l });
        out.push('\n');
    }
    map.push(&file, 1, head_len);
    // An array of tables this file writes replaces the base's whole: TOML would append them.
    let replaced: Vec<String> = headers(&text)
        .into_iter()
        .filter(|h| h.array)
        .map(|h| h.name)
        .collect();
    let base_text = drop_sections(&base_text, &replaced);
    let merge = merge_tables(&text, &base_text);
    // The base's own top-level `name` and `base` lines are the base's business, not this file's.
    let base_lines: Vec<&str> = base_text.lines().collect();
    let base_head = base_lines
        .iter()
        .position(|l| l.trim_start().starts_with('['))
        .unwrap_or(base_lines.len());
    let base_source = |i: usize| {
        base_map
            .source(i + 1)
            .map(|(f, l)| (f.to_string(), l))
            .unwrap_or((base.clone(), i + 1))
    };
    for (i, l) in base_lines.iter().enumerate() {
        let t = l.trim_start();
        let own =
            i < base_head && (t.starts_with("name") || t.starts_with("base")) && t.contains('=');
        let gone = own || merge.dropped.get(i).copied().unwrap_or(false);
        out.push_str(if gone { "" } else { l });
        out.push('\n');
        let (f, src) = base_source(i);
        map.push(&f, src, 1);
    }
    for (j, l) in lines.iter().enumerate().skip(head_len) {
        out.push_str(l);
        out.push('\n');
        map.push(&file, j + 1, 1);
        // A table both write: the base's remaining keys stand right under the file's header.
        if let Some(moved) = merge.moved.get(&j) {
            for &i in moved {
                out.push_str(base_lines[i]);
                out.push('\n');
                let (f, src) = base_source(i);
                map.push(&f, src, 1);
            }
        }
    }
    unused_start_keys(&text, &out, &map, &file)?;
    Ok((out, map))
}

/// How a base's text joins a file's where both write the same table.
#[derive(Debug, Default)]
struct Merge {
    /// Base lines (0-based) left out where they stand: a key the file also writes (all the lines of
    /// its value), and the header and body of a table the file also heads.
    dropped: Vec<bool>,
    /// For a file line (0-based) that heads a table the base heads too, the base's lines of that
    /// table that the file does not override, in order.
    moved: std::collections::BTreeMap<usize, Vec<usize>>,
}

/// The table at dotted `path` of a parsed document, if every step of the path is a table.
fn table_at<'a, 'i>(
    root: &'a toml::de::DeTable<'i>,
    path: &str,
) -> Option<&'a toml::de::DeTable<'i>> {
    let mut t = root;
    for part in path.split('.') {
        let v = t.iter().find(|(k, _)| k.get_ref() == part)?.1;
        match v.get_ref() {
            toml::de::DeValue::Table(next) => t = next,
            _ => return None,
        }
    }
    Some(t)
}

/// Where `file` and `base` write the same standard table (`[name]`, not an array of tables): the
/// base's keys that the file writes too are dropped, and when the file has the table's header too,
/// the rest of the base's section moves under the file's header (TOML refuses a table headed twice).
/// Texts that do not parse are left alone: the joined text's parse names the error.
fn merge_tables(file: &str, base: &str) -> Merge {
    let n = base.lines().count();
    let mut m = Merge {
        dropped: vec![false; n],
        ..Merge::default()
    };
    let (Ok(froot), Ok(broot)) = (
        toml::de::DeTable::parse(file),
        toml::de::DeTable::parse(base),
    ) else {
        return m;
    };
    let (fh, bh) = (headers(file), headers(base));
    let line_in = |text: &str, at: usize| text[..at.min(text.len())].matches('\n').count();
    for (i, h) in bh.iter().enumerate() {
        if h.array {
            continue;
        }
        let (Some(ft), Some(bt)) = (
            table_at(froot.get_ref(), &h.name),
            table_at(broot.get_ref(), &h.name),
        ) else {
            continue;
        };
        let end_at = bh.get(i + 1).map_or(base.len(), |next| next.at);
        let (first, end) = (
            line_in(base, h.at),
            line_in(base, end_at).max(line_in(base, h.at) + 1),
        );
        for (k, v) in bt.iter() {
            let ks = k.span();
            if ks.start < h.at || ks.start >= end_at {
                continue; // written under another header (a sub-table)
            }
            if !ft.iter().any(|(fk, _)| fk.get_ref() == k.get_ref()) {
                continue;
            }
            let last = line_in(base, v.span().end.saturating_sub(1).max(ks.start));
            for d in &mut m.dropped[line_in(base, ks.start)..=last.min(n.saturating_sub(1))] {
                *d = true;
            }
        }
        let Some(own) = fh.iter().find(|f| !f.array && f.name == h.name) else {
            continue;
        };
        m.dropped[first] = true;
        let body: Vec<usize> = (first + 1..end.min(n)).filter(|&l| !m.dropped[l]).collect();
        for &l in &body {
            m.dropped[l] = true;
        }
        m.moved
            .entry(line_in(file, own.at))
            .or_default()
            .extend(body);
    }
    m
}

/// A table header line: `[name]` or `[[name]]` (`array`), its byte offset and the name with the
/// spaces around its dots taken out.
#[derive(Debug, Clone, PartialEq)]
struct Header {
    at: usize,
    name: String,
    array: bool,
}

/// The table headers of a TOML text, in order. A line that starts with `[` inside a multi-line value
/// (an array of arrays) is not a header: the parser's value spans tell them apart.
fn headers(text: &str) -> Vec<Header> {
    let mut inside: Vec<std::ops::Range<usize>> = Vec::new();
    if let Ok(root) = toml::de::DeTable::parse(text) {
        collect_spans(root.get_ref(), &mut inside);
    }
    let mut out = Vec::new();
    let mut at = 0;
    for line in text.split_inclusive('\n') {
        let start = at;
        at += line.len();
        let t = line.trim_start();
        let offset = start + (line.len() - t.len());
        if !t.starts_with('[') || inside.iter().any(|s| s.start < offset && offset < s.end) {
            continue;
        }
        let array = t.starts_with("[[");
        let open = if array { 2 } else { 1 };
        let close = if array { "]]" } else { "]" };
        let Some(end) = t.find(close) else { continue };
        if end < open {
            continue;
        }
        let name: String = t[open..end]
            .split('.')
            .map(|p| p.trim())
            .collect::<Vec<_>>()
            .join(".");
        out.push(Header {
            at: offset,
            name,
            array,
        });
    }
    out
}

fn collect_spans(table: &toml::de::DeTable<'_>, out: &mut Vec<std::ops::Range<usize>>) {
    for (_, v) in table.iter() {
        collect_value_spans(v, out);
    }
}

fn collect_value_spans(
    v: &toml::Spanned<toml::de::DeValue<'_>>,
    out: &mut Vec<std::ops::Range<usize>>,
) {
    out.push(v.span());
    match v.get_ref() {
        toml::de::DeValue::Table(t) => collect_spans(t, out),
        toml::de::DeValue::Array(a) => a.iter().for_each(|x| collect_value_spans(x, out)),
        _ => {}
    }
}

/// `text` with every section of the arrays of tables `names` (`[[name]]` and its sub-tables
/// `[name.…]`) blanked: its characters become spaces, its lines stay, so line numbers hold.
fn drop_sections(text: &str, names: &[String]) -> String {
    if names.is_empty() {
        return text.to_string();
    }
    let hs = headers(text);
    let mut bytes = text.as_bytes().to_vec();
    for (i, h) in hs.iter().enumerate() {
        let owned = names
            .iter()
            .any(|n| (h.array && h.name == *n) || h.name.starts_with(&format!("{n}.")));
        if !owned {
            continue;
        }
        let end = hs.get(i + 1).map_or(text.len(), |n| {
            // Up to the start of the next header's line.
            text[..n.at].rfind('\n').map_or(0, |p| p + 1)
        });
        for b in &mut bytes[h.at..end] {
            if *b != b'\n' && *b != b'\r' {
                *b = b' ';
            }
        }
    }
    // Whole lines became ASCII spaces, so the bytes are still UTF-8 (lossy never replaces anything).
    String::from_utf8_lossy(&bytes).into_owned()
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

    #[test]
    fn a_scenario_that_sets_no_key_is_refused_and_one_that_names_itself_is_not() {
        let d = tempfile::tempdir().unwrap();
        for (name, text) in [("empty.toml", ""), ("comments.toml", "# a comment\n\n  \n")] {
            let p = d.path().join(name);
            std::fs::write(&p, text).unwrap();
            let e = Source::read(&p).unwrap_err().to_string();
            assert!(
                e.contains(&format!("{name}:1:1")) && e.contains("sets no key"),
                "{e}"
            );
        }
        // A file whose only key is its base's sets the base's keys.
        let named = d.path().join("named.toml");
        std::fs::write(&named, "name = \"defaults\"\n").unwrap();
        assert!(Source::read(&named).is_ok());
        let over = d.path().join("over.toml");
        std::fs::write(&over, "base = \"named.toml\"\n").unwrap();
        assert!(Source::read(&over).is_ok());
        // Not TOML: the parser's error, at its line, not this one.
        let bad = d.path().join("bad.toml");
        std::fs::write(&bad, "[path\n").unwrap();
        assert!(Source::read(&bad).is_ok());
    }

    #[test]
    fn an_array_of_tables_replaces_the_bases_whole() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(
            d.path().join("base.toml"),
            "[physics]\ndt_s = 0.001\n[[physics.wheels]]\nradius_offset_m = 0.001\n\
             [[physics.wheels]]\nradius_offset_m = 0.002\n[camera]\nperiod_s = 0.2\n\
             [path]\nwaypoints = [\n[0.5],\n  [0.0, 1.0, 2.0],\n]\n",
        )
        .unwrap();
        std::fs::write(
            d.path().join("exp.toml"),
            "base = \"base.toml\"\n[[physics.wheels]]\naxle_yaw_rad = 0.01\n",
        )
        .unwrap();
        let (text, map) = read(&d.path().join("exp.toml")).unwrap();
        let parsed: toml::Table = toml::from_str(&text).unwrap();
        let wheels = parsed["physics"]["wheels"].as_array().unwrap();
        assert_eq!(wheels.len(), 1, "{text}");
        assert_eq!(wheels[0]["axle_yaw_rad"].as_float(), Some(0.01));
        // The rest of the base stays, at its own lines, the multi-line array's `[0.5]` included.
        assert_eq!(parsed["physics"]["dt_s"].as_float(), Some(0.001));
        assert_eq!(parsed["camera"]["period_s"].as_float(), Some(0.2));
        assert_eq!(parsed["path"]["waypoints"].as_array().unwrap().len(), 2);
        let line = text.lines().position(|l| l.contains("period_s")).unwrap() + 1;
        let (f, l) = map.source(line).unwrap();
        assert!(f.ends_with("base.toml") && l == 8, "{f}:{l}");
        // A file that writes no wheels keeps the base's.
        std::fs::write(d.path().join("plain.toml"), "base = \"base.toml\"\n").unwrap();
        let (text, _) = read(&d.path().join("plain.toml")).unwrap();
        let parsed: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(parsed["physics"]["wheels"].as_array().unwrap().len(), 2);
    }

    #[test]
    fn a_table_both_write_is_one_table_and_the_files_keys_win() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(
            d.path().join("robot.toml"),
            "name = \"robot\"\n[controller]\n# the calibrated gain\nfeedback_gain = [\n  0.1,\n  0.1,\n  0.4,\n]\n\
             bracket_dt_s = 2.0\n[camera]\nperiod_s = 0.1\n[controller.extra]\nx = 1\n",
        )
        .unwrap();
        std::fs::write(
            d.path().join("exp.toml"),
            "name = \"exp\"\nbase = \"robot.toml\"\n[controller]\nfeedback_gain = [2.0, 2.0, 2.0]\n\
             switching_policy = \"paper\"\n",
        )
        .unwrap();
        let (text, map) = read(&d.path().join("exp.toml")).unwrap();
        let parsed: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        let c = &parsed["controller"];
        let gains: Vec<f64> = c["feedback_gain"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect();
        assert_eq!(
            gains,
            [2.0, 2.0, 2.0],
            "the file's key replaces the base's: {text}"
        );
        assert_eq!(
            c["bracket_dt_s"].as_float(),
            Some(2.0),
            "the base's other keys stay"
        );
        assert_eq!(c["switching_policy"].as_str(), Some("paper"));
        assert_eq!(
            c["extra"]["x"].as_integer(),
            Some(1),
            "a base sub-table stays"
        );
        assert_eq!(parsed["camera"]["period_s"].as_float(), Some(0.1));
        // None of the base's four lines of its gain survive, and every line maps back.
        assert!(!text.contains("0.4"), "{text}");
        let line_of = |needle: &str| text.lines().position(|l| l.contains(needle)).unwrap() + 1;
        let (f, l) = map.source(line_of("bracket_dt_s")).unwrap();
        assert!(f.ends_with("robot.toml") && l == 9, "{f}:{l}");
        let (f, l) = map.source(line_of("switching_policy")).unwrap();
        assert!(f.ends_with("exp.toml") && l == 5, "{f}:{l}");
        // A file that writes only a sub-table keeps the base's table, and the sub-tables merge.
        std::fs::write(
            d.path().join("sub.toml"),
            "base = \"robot.toml\"\n[controller.extra]\ny = 2\n",
        )
        .unwrap();
        let (text, _) = read(&d.path().join("sub.toml")).unwrap();
        let parsed: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(parsed["controller"]["bracket_dt_s"].as_float(), Some(2.0));
        assert_eq!(parsed["controller"]["extra"]["y"].as_integer(), Some(2));
        assert_eq!(
            parsed["controller"]["extra"]["x"].as_integer(),
            Some(1),
            "{text}"
        );
    }

    #[test]
    fn another_base_stands_in_for_the_named_one() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("prior.toml"), "[robot]\na = 0.031\n").unwrap();
        std::fs::write(d.path().join("other.toml"), "[robot]\na = 0.029\n").unwrap();
        std::fs::write(
            d.path().join("exp.toml"),
            "name = \"exp\"\nbase = \"prior.toml\"\n[sheet]\nwidth = 0.3\n",
        )
        .unwrap();
        std::fs::write(d.path().join("bare.toml"), "[sheet]\nwidth = 0.3\n").unwrap();
        for f in ["exp.toml", "bare.toml"] {
            let (text, map) =
                read_with_base(&d.path().join(f), &d.path().join("other.toml")).unwrap();
            let parsed: toml::Table = toml::from_str(&text).unwrap();
            assert_eq!(parsed["robot"]["a"].as_float(), Some(0.029), "{f}: {text}");
            assert_eq!(parsed["sheet"]["width"].as_float(), Some(0.3), "{f}");
            assert!(!parsed.contains_key("base"), "{f}: {text}");
            let line = text.lines().position(|l| l.contains("0.029")).unwrap() + 1;
            let (src, l) = map.source(line).unwrap();
            assert!(src.ends_with("other.toml") && l == 2, "{f}: {src}:{l}");
        }
        let e = read_with_base(&d.path().join("exp.toml"), &d.path().join("missing.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.toml"), "{e}");
    }

    #[test]
    fn a_base_cycle_is_named() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("a.toml"), "base = \"b.toml\"\n").unwrap();
        std::fs::write(d.path().join("b.toml"), "base = \"a.toml\"\n").unwrap();
        let e = read(&d.path().join("a.toml")).unwrap_err().to_string();
        assert!(
            e.contains("form a cycle") && e.contains("a.toml → ") && e.contains("b.toml"),
            "{e}"
        );
        std::fs::write(d.path().join("c.toml"), "base = \"c.toml\"\n").unwrap();
        assert!(read(&d.path().join("c.toml")).is_err());
    }
}
