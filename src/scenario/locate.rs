//! Finds where a dotted key (`robot.a`, `path.start[2]`) stands in TOML text, for error messages.

use toml::de::{DeTable, DeValue};

/// A TOML syntax or type error as a scenario error with its file, line and column, and the key whose
/// value (or name) it points at when there is one.
pub(crate) fn parse_error(text: &str, file: &str, e: &toml::de::Error) -> super::ScenarioError {
    let span = e.span();
    let (line, column) = span
        .clone()
        .map(|s| line_col(text, s.start))
        .unwrap_or((1, 1));
    let message = e.message().trim().to_string();
    let key = span.and_then(|s| key_at(text, s.start));
    let message = match key {
        Some(k) if !message.contains(&format!("'{k}'")) => format!("key '{k}': {message}"),
        _ => message,
    };
    super::ScenarioError::Parse {
        file: file.to_string(),
        line,
        column,
        message,
    }
}

/// The dotted key whose name or value stands at byte `at` (innermost first), when the text parses;
/// else the bare key written at `at` (a duplicate key, say).
fn key_at(text: &str, at: usize) -> Option<String> {
    fn walk(table: &DeTable<'_>, prefix: &str, at: usize) -> Option<String> {
        for (k, v) in table.iter() {
            let key = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            if let Some(inner) = walk_value(v, &key, at) {
                return Some(inner);
            }
            if k.span().contains(&at) || v.span().contains(&at) {
                return Some(key);
            }
        }
        None
    }
    fn walk_value(v: &toml::Spanned<DeValue<'_>>, key: &str, at: usize) -> Option<String> {
        match v.get_ref() {
            DeValue::Table(t) => walk(t, key, at),
            DeValue::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, x)| walk_value(x, &format!("{key}[{i}]"), at)),
            _ => None,
        }
    }
    match DeTable::parse(text) {
        Ok(root) => walk(root.get_ref(), "", at),
        Err(_) => {
            let rest = text.get(at..)?;
            let word: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
                .collect();
            (!word.is_empty()).then_some(word)
        }
    }
}

/// 1-based line and column of byte offset `at`.
pub(crate) fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Where the key `dotted` is written, if it is. Array elements are written `key[i]` and point at the
/// element.
pub(crate) fn key_position(text: &str, dotted: &str) -> Option<(usize, usize)> {
    let root = DeTable::parse(text).ok()?;
    let mut table = root.get_ref();
    let parts: Vec<&str> = dotted.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let (name, index) = match part.split_once('[') {
            Some((n, rest)) => (n, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (*part, None),
        };
        let (key, value) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
        let last = i + 1 == parts.len();
        if last {
            let span = match (index, value.get_ref()) {
                (Some(k), DeValue::Array(a)) => {
                    a.get(k).map(|v| v.span()).unwrap_or_else(|| key.span())
                }
                _ => key.span(),
            };
            return Some(line_col(text, span.start));
        }
        match (index, value.get_ref()) {
            (None, DeValue::Table(t)) => table = t,
            // `wheels[1].radius_offset_m`: into an element of an array of tables.
            (Some(k), DeValue::Array(a)) => match a.get(k).map(|v| v.get_ref()) {
                Some(DeValue::Table(t)) => table = t,
                _ => return None,
            },
            _ => return None,
        }
    }
    None
}

/// The text of the value of `dotted` as written (`1e-300`, `[0.0, 1.0]`), if it is written.
pub(crate) fn value_text(text: &str, dotted: &str) -> Option<String> {
    let root = DeTable::parse(text).ok()?;
    let mut table = root.get_ref();
    let parts: Vec<&str> = dotted.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let (_, value) = table.iter().find(|(k, _)| k.get_ref().as_ref() == *part)?;
        if i + 1 == parts.len() {
            let span = value.span();
            let v = text.get(span)?.trim();
            // A long value (a multi-line array, a table) by its first line.
            return Some(match v.split_once('\n') {
                Some((first, _)) => format!("{} …", first.trim_end()),
                None => v.to_string(),
            });
        }
        match value.get_ref() {
            DeValue::Table(t) => table = t,
            _ => return None,
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_keys_in_tables_and_arrays() {
        let text = "name = \"x\"\n[robot]\n  a = 1\n[path]\nstart = [0.0, 1.0, 2.0]\n";
        assert_eq!(key_position(text, "robot.a"), Some((3, 3)));
        assert_eq!(key_position(text, "path.start[1]"), Some((5, 15)));
        assert_eq!(key_position(text, "robot.b"), None);
        let text = "[physics]\nwheels = [{}, { radius_offset_m = 1.0 }, {}, {}]\n";
        assert_eq!(
            key_position(text, "physics.wheels[1].radius_offset_m"),
            Some((2, 17))
        );
        let text = "[[physics.drivetrain]]\n[[physics.drivetrain]]\ntorque_limit_nm = 2\n";
        assert_eq!(
            key_position(text, "physics.drivetrain[1].torque_limit_nm"),
            Some((3, 1))
        );
    }
}
