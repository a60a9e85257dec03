//! Per-trial parameters: any number in a scenario may be written as a distribution, drawn anew for
//! every trial of a batch.
//!
//! ```toml
//! [robot]
//! c = { normal = [0.012, 0.0001] }                  # mean, standard deviation
//! [controller]
//! alpha_gain = { uniform = [200.0, 400.0] }          # low, high
//! feedback_gain = [{ truncated_normal = [1.0, 0.3, 0.2, 2.0] }, 1.0, 1.0]  # mean, std, low, high
//! ```
//!
//! A distribution stands where the number would. The nominal scenario (each distribution at its mean, or
//! the middle of its range) is validated before any trial runs; each trial's scenario is the same text
//! with the drawn numbers written in, validated again, so an error names the file, line and key and the
//! value that was drawn. Not here: running trials (`batch`).

use rand::Rng;
use rand_distr::{Distribution as _, Normal};
use serde::Serialize;
use thiserror::Error;
use toml::de::{DeTable, DeValue};

use super::{locate, Scenario, ScenarioError};

/// A distribution of one scenario number.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub(crate) enum Distribution {
    Normal {
        mean: f64,
        std: f64,
    },
    Uniform {
        low: f64,
        high: f64,
    },
    /// A normal distribution restricted to [low, high] (by rejection).
    TruncatedNormal {
        mean: f64,
        std: f64,
        low: f64,
        high: f64,
    },
    /// A waypoint list `[x (m), y (m), heading (deg)]` a user might draw, from the origin: `count`
    /// waypoints in all (uniform in [min_count, max_count]), each a straight move of a length uniform in
    /// [move_min_m, move_max_m] in a direction uniform over the circle relative to the sheet's heading
    /// there, then a heading change uniform in ±turn_max_deg. The number drawn (and written in
    /// `trials.csv`) is the path's seed; [`random_waypoints`] turns it into the list.
    RandomWaypoints {
        min_count: f64,
        max_count: f64,
        move_min_m: f64,
        move_max_m: f64,
        turn_max_deg: f64,
    },
}

/// The waypoints of a [`Distribution::RandomWaypoints`] for one path seed.
pub(crate) fn random_waypoints(d: &Distribution, seed: f64) -> Vec<[f64; 3]> {
    let Distribution::RandomWaypoints {
        min_count,
        max_count,
        move_min_m,
        move_max_m,
        turn_max_deg,
    } = *d
    else {
        return Vec::new();
    };
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed as u64);
    let (lo, hi) = (min_count as u64, max_count as u64);
    let count = if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    };
    // Rounded to 0.1 mm and 0.1° so the list reads back as written.
    let round = |v: f64, q: f64| (v / q).round() * q;
    let mut out = vec![[0.0, 0.0, 0.0]];
    let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 1..count {
        let d = if move_max_m > move_min_m {
            rng.random_range(move_min_m..move_max_m)
        } else {
            move_min_m
        };
        let dir = th.to_radians() + rng.random_range(0.0..std::f64::consts::TAU);
        let turn = if turn_max_deg > 0.0 {
            rng.random_range(-turn_max_deg..turn_max_deg)
        } else {
            0.0
        };
        x = round(x + d * dir.cos(), 1e-4);
        y = round(y + d * dir.sin(), 1e-4);
        th = round(th + turn, 0.1);
        out.push([x, y, th]);
    }
    out
}

impl Distribution {
    /// The value the nominal scenario uses.
    pub(crate) fn nominal(&self) -> f64 {
        match *self {
            Distribution::RandomWaypoints { .. } => 0.0,
            Distribution::Normal { mean, .. } => mean,
            Distribution::Uniform { low, high } => 0.5 * (low + high),
            Distribution::TruncatedNormal {
                mean, low, high, ..
            } => mean.clamp(low, high),
        }
    }

    /// One draw, or why there is none: a draw that is not finite (a normal whose σ is near f64's
    /// largest, a uniform whose width overflows), or a truncated normal whose rejection did not land
    /// in its range within [`MAX_REJECTIONS`] tries (the range is checked to hold at least ≈1e-6 of
    /// the probability when the scenario is read, so this does not happen by chance).
    pub(crate) fn sample(&self, rng: &mut impl Rng) -> Result<f64, DrawError> {
        let v = match *self {
            Distribution::RandomWaypoints { .. } => rng.random::<u32>() as f64,
            Distribution::Normal { mean, std } => {
                if std == 0.0 {
                    mean
                } else {
                    self.normal(mean, std)?.sample(rng)
                }
            }
            Distribution::Uniform { low, high } => {
                if low == high {
                    low
                } else if (high - low).is_finite() {
                    rng.random_range(low..high)
                } else {
                    return Err(DrawError::RangeOverflow {
                        distribution: *self,
                    });
                }
            }
            Distribution::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                if std == 0.0 {
                    return Ok(mean.clamp(low, high));
                }
                let n = self.normal(mean, std)?;
                let mut tries = 0;
                loop {
                    let v = n.sample(rng);
                    if (low..=high).contains(&v) {
                        break v;
                    }
                    tries += 1;
                    if tries >= MAX_REJECTIONS {
                        return Err(DrawError::Rejected {
                            tries,
                            distribution: *self,
                        });
                    }
                }
            }
        };
        if v.is_finite() {
            Ok(v)
        } else {
            Err(DrawError::NotFinite {
                value: v,
                distribution: *self,
            })
        }
    }

    fn normal(&self, mean: f64, std: f64) -> Result<Normal<f64>, DrawError> {
        Normal::new(mean, std).map_err(|_| DrawError::NotFinite {
            value: std,
            distribution: *self,
        })
    }
}

/// A truncated normal gives up after this many draws outside its range.
pub(crate) const MAX_REJECTIONS: u32 = 1_000_000;

/// Why a distribution gave no number.
#[derive(Debug, Error, Clone, PartialEq)]
pub(crate) enum DrawError {
    #[error("drew {value}, which is not a finite number, from {distribution:?}")]
    NotFinite {
        value: f64,
        distribution: Distribution,
    },
    #[error(
        "the width of the range of {distribution:?} overflows f64: no number can be drawn from it"
    )]
    RangeOverflow { distribution: Distribution },
    #[error("{tries} draws of {distribution:?} all fell outside its range")]
    Rejected {
        tries: u32,
        distribution: Distribution,
    },
}

/// One number drawn per trial: its dotted key (`robot.c`, `controller.feedback_gain[0]`), where its
/// text stands in the file, and its distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    pub(crate) key: String,
    span: std::ops::Range<usize>,
    pub(crate) distribution: Distribution,
}

impl Draw {
    /// The dotted key the number is drawn for.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// Whether it draws a whole path (`random_waypoints`), not one number of it.
    pub fn draws_path(&self) -> bool {
        matches!(self.distribution, Distribution::RandomWaypoints { .. })
    }
}

/// A scenario file with its distributions: the nominal scenario and the recipe for each trial's.
#[derive(Debug, Clone)]
pub struct Template {
    file: String,
    default_name: String,
    text: String,
    /// The numbers drawn per trial, in file order (the input columns of `trials.csv`).
    pub draws: Vec<Draw>,
    /// Every distribution at its nominal value (mean, or middle of its range), validated.
    pub nominal: Scenario,
    /// Where the lines of `text` came from (with `base`).
    line_map: super::include::LineMap,
}

impl Template {
    /// The scenario text this template was parsed from, `base` files joined in: a batch's identity.
    pub fn resolved_text(&self) -> &str {
        &self.text
    }

    /// Reads a scenario file that may hold distributions.
    pub fn load(path: &std::path::Path) -> Result<Self, ScenarioError> {
        let src = super::include::Source::read(path)?;
        let mut t = Self::parse(&src.text, &src.file, &src.stem).map_err(|e| src.map.remap(e))?;
        t.nominal.source = Some(path.to_path_buf());
        t.line_map = src.map;
        Ok(t)
    }

    /// [`Self::parse`] of text joined from files, its errors and its trials' errors named at the
    /// lines of those files (`map`, from [`super::include::read`]).
    pub(crate) fn parse_mapped(
        text: &str,
        file: &str,
        default_name: &str,
        map: super::include::LineMap,
    ) -> Result<Self, ScenarioError> {
        let mut t = Self::parse(text, file, default_name).map_err(|e| map.remap(e))?;
        t.line_map = map;
        Ok(t)
    }

    /// Parses scenario text; `file` names it in errors.
    pub fn parse(text: &str, file: &str, default_name: &str) -> Result<Self, ScenarioError> {
        let root = DeTable::parse(text).map_err(|e| locate::parse_error(text, file, &e))?;
        let mut draws = Vec::new();
        collect(root.get_ref(), "", text, file, &mut draws)?;
        draws.sort_by_key(|d| d.span.start);
        let values: Vec<f64> = draws.iter().map(|d| d.distribution.nominal()).collect();
        let nominal = Scenario::from_toml(&substitute(text, &draws, &values), file, default_name)
            .map_err(|e| unknown_distribution(root.get_ref(), text, file, &e).unwrap_or(e))
            .map_err(|e| at_a_draw(e, &draws, text, file))?;
        Ok(Self {
            file: file.to_string(),
            default_name: default_name.to_string(),
            text: text.to_string(),
            draws,
            nominal,
            line_map: super::include::LineMap::default(),
        })
    }

    /// The scenario of one trial and the values drawn for it (in `draws` order). A draw that gives no
    /// number (NaN in its column) or a drawn value the scenario refuses is the trial's error, naming
    /// the file, the key, its line and the value; every draw is made either way, so the random
    /// stream, and the trials after, do not depend on it.
    pub fn sample(&self, rng: &mut impl Rng) -> (Result<Scenario, ScenarioError>, Vec<f64>) {
        let drawn: Vec<Result<f64, DrawError>> = self
            .draws
            .iter()
            .map(|d| d.distribution.sample(rng))
            .collect();
        let values: Vec<f64> = drawn
            .iter()
            .map(|v| *v.as_ref().unwrap_or(&f64::NAN))
            .collect();
        if let Some((d, e)) = self
            .draws
            .iter()
            .zip(&drawn)
            .find_map(|(d, v)| v.as_ref().err().map(|e| (d, e)))
        {
            let e = ScenarioError::Invalid {
                file: self.file.clone(),
                key: d.key.clone(),
                location: Some(locate::line_col(&self.text, d.span.start)),
                value: self.text[d.span.clone()].to_string(),
                message: e.to_string(),
            };
            return (Err(self.line_map.remap(e)), values);
        }
        let sc = Scenario::from_toml(
            &substitute(&self.text, &self.draws, &values),
            &self.file,
            &self.default_name,
        )
        .map_err(|e| self.line_map.remap(e))
        .map(|mut s| {
            s.name = self.nominal.name.clone();
            s.source = self.nominal.source.clone();
            s
        });
        (sc, values)
    }
}

/// The text with the values of some keys (dotted, as in `physics.ring_on_paper.mu_static`) replaced
/// by numbers, whatever stood there (a number or a distribution). Every key must be written in the
/// text already, so a typo cannot silently add a key that means nothing.
pub(crate) fn override_values(
    text: &str,
    file: &str,
    values: &[(String, f64)],
) -> Result<String, ScenarioError> {
    let root = DeTable::parse(text).map_err(|e| locate::parse_error(text, file, &e))?;
    let mut draws = Vec::new();
    for (key, v) in values {
        let span = find_value_span(root.get_ref(), key).ok_or_else(|| ScenarioError::Invalid {
            file: file.to_string(),
            key: key.clone(),
            location: None,
            value: format!("{v}"),
            message: "an override names a key the scenario does not set".into(),
        })?;
        draws.push(Draw {
            key: key.clone(),
            span,
            distribution: Distribution::Normal { mean: *v, std: 0.0 },
        });
    }
    draws.sort_by_key(|d| d.span.start);
    let vals: Vec<f64> = draws.iter().map(|d| d.distribution.nominal()).collect();
    Ok(substitute(text, &draws, &vals))
}

/// How a calibration sets one scenario number ([`set_values`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Setting {
    /// The number itself; a distribution written there becomes this fixed number.
    Value(f64),
    /// The centre: a number becomes it; a normal's or truncated normal's mean moves to it (a
    /// truncated normal's range moves along, keeping its offsets from the mean); a uniform's range
    /// moves to be centred on it.
    Centre(f64),
    /// The spread, as a standard deviation: a normal's σ; a truncated normal's σ, its range scaled
    /// about its mean by the same factor (kept as it is when σ was 0); a uniform's half-width √3·σ
    /// (the same standard deviation); a number becomes a normal of this σ about it.
    Spread(f64),
    /// A factor (> 0) on the number, or on every figure of the distribution (mean, σ, range):
    /// ratios between keys scaled together, and any order between a distribution's draws and
    /// another key's, are kept.
    Scale(f64),
}

impl Setting {
    fn apply(&self, old: Option<Distribution>, number: f64) -> Result<String, String> {
        let f = |v: f64| format!("{v:?}");
        let d = match (*self, old) {
            (Setting::Value(v), _) => return Ok(f(v)),
            (Setting::Centre(v), None) => return Ok(f(v)),
            (Setting::Scale(k), None) => return Ok(f(k * number)),
            (Setting::Scale(k), Some(Distribution::Normal { mean, std })) => Distribution::Normal {
                mean: k * mean,
                std: k * std,
            },
            (
                Setting::Scale(k),
                Some(Distribution::TruncatedNormal {
                    mean,
                    std,
                    low,
                    high,
                }),
            ) => Distribution::TruncatedNormal {
                mean: k * mean,
                std: k * std,
                low: k * low,
                high: k * high,
            },
            (Setting::Scale(k), Some(Distribution::Uniform { low, high })) => {
                Distribution::Uniform {
                    low: k * low,
                    high: k * high,
                }
            }
            (Setting::Spread(s), None) => Distribution::Normal {
                mean: number,
                std: s,
            },
            (_, Some(Distribution::RandomWaypoints { .. })) => {
                return Err("a random_waypoints path has no centre or spread".into())
            }
            (Setting::Centre(v), Some(Distribution::Normal { std, .. })) => {
                Distribution::Normal { mean: v, std }
            }
            (Setting::Spread(s), Some(Distribution::Normal { mean, .. })) => {
                Distribution::Normal { mean, std: s }
            }
            (
                Setting::Centre(v),
                Some(Distribution::TruncatedNormal {
                    mean,
                    std,
                    low,
                    high,
                }),
            ) => Distribution::TruncatedNormal {
                mean: v,
                std,
                low: low + (v - mean),
                high: high + (v - mean),
            },
            (
                Setting::Spread(s),
                Some(Distribution::TruncatedNormal {
                    mean,
                    std,
                    low,
                    high,
                }),
            ) => {
                let k = if std > 0.0 { s / std } else { 1.0 };
                Distribution::TruncatedNormal {
                    mean,
                    std: s,
                    low: mean - k * (mean - low),
                    high: mean + k * (high - mean),
                }
            }
            (Setting::Centre(v), Some(Distribution::Uniform { low, high })) => {
                let h = 0.5 * (high - low);
                Distribution::Uniform {
                    low: v - h,
                    high: v + h,
                }
            }
            (Setting::Spread(s), Some(Distribution::Uniform { low, high })) => {
                let (c, h) = (0.5 * (low + high), 3f64.sqrt() * s);
                Distribution::Uniform {
                    low: c - h,
                    high: c + h,
                }
            }
        };
        Ok(match d {
            Distribution::Normal { mean, std } => {
                format!("{{ normal = [{}, {}] }}", f(mean), f(std))
            }
            Distribution::Uniform { low, high } => {
                format!("{{ uniform = [{}, {}] }}", f(low), f(high))
            }
            Distribution::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => format!(
                "{{ truncated_normal = [{}, {}, {}, {}] }}",
                f(mean),
                f(std),
                f(low),
                f(high)
            ),
            Distribution::RandomWaypoints { .. } => unreachable!("refused above"),
        })
    }
}

/// The text with some numbers (dotted keys, `physics.wheels[2].axle_yaw_rad`) set as `settings`
/// say, whether a number or a distribution stood there; the rest of the text, its comments and its
/// line numbers, are kept. A key the text does not write is added (after its table's `[header]`
/// line, or in a new table at the end) unless it sits in an array; what it names is then checked by
/// the scenario's own validation, which refuses a key that does not exist. A key that holds
/// something other than a number or a distribution is an error naming it.
pub(crate) fn set_values(
    text: &str,
    file: &str,
    settings: &[(String, Setting)],
) -> Result<String, ScenarioError> {
    let root = DeTable::parse(text).map_err(|e| locate::parse_error(text, file, &e))?;
    let mut edits: Vec<(std::ops::Range<usize>, String)> = Vec::new();
    let mut added: Vec<(String, String)> = Vec::new();
    for (key, setting) in settings {
        let bad = |location: Option<(usize, usize)>, value: String, message: String| {
            ScenarioError::Invalid {
                file: file.to_string(),
                key: key.clone(),
                location,
                value,
                message,
            }
        };
        let Some(v) = leaf(root.get_ref(), key) else {
            let value = setting
                .apply(None, 0.0)
                .map_err(|m| bad(None, String::new(), m))?;
            if key.contains('[') || matches!(setting, Setting::Spread(_) | Setting::Scale(_)) {
                return Err(bad(
                    None,
                    value,
                    "the scenario does not write this key; write it in the scenario first".into(),
                ));
            }
            added.push((key.clone(), value));
            continue;
        };
        let span = v.span();
        let at = Some(locate::line_col(text, span.start));
        let here = text[span.clone()].to_string();
        let (old, number) = match v.get_ref() {
            DeValue::Float(f) => (None, f.as_str().replace('_', "").parse::<f64>().ok()),
            DeValue::Integer(i) if i.radix() == 10 => {
                (None, i.as_str().replace('_', "").parse::<f64>().ok())
            }
            DeValue::Table(t)
                if t.len() == 1 && t.iter().all(|(k, _)| NAMES.contains(&k.get_ref().as_ref())) =>
            {
                (
                    Some(parse_distribution(t, key, span.clone(), text, file)?),
                    Some(0.0),
                )
            }
            _ => (None, None),
        };
        let Some(number) = number else {
            return Err(bad(at, here, "is not a number or a distribution".into()));
        };
        let value = setting
            .apply(old, number)
            .map_err(|m| bad(at, here.clone(), m))?;
        edits.push((span, value));
    }
    edits.sort_by_key(|(span, _)| span.start);
    if edits.windows(2).any(|w| w[0].0.end > w[1].0.start) {
        return Err(ScenarioError::Invalid {
            file: file.to_string(),
            key: settings
                .iter()
                .map(|(k, _)| k.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            location: None,
            value: String::new(),
            message: "two settings name the same number".into(),
        });
    }
    let mut out = String::with_capacity(text.len());
    let mut at = 0;
    for (span, value) in &edits {
        out.push_str(&text[at..span.start]);
        out.push_str(value);
        at = span.end;
    }
    out.push_str(&text[at..]);
    for (key, value) in added {
        out = add_key(&out, &key, &value);
    }
    Ok(out)
}

/// A key's value: `a.b[2].c`, arrays by index.
fn leaf<'a>(table: &'a DeTable<'a>, dotted: &str) -> Option<&'a toml::Spanned<DeValue<'a>>> {
    let mut parts = dotted.split('.');
    let mut v = step_into(table, parts.next()?)?;
    for part in parts {
        match v.get_ref() {
            DeValue::Table(t) => v = step_into(t, part)?,
            _ => return None,
        }
    }
    Some(v)
}

fn step_into<'a>(table: &'a DeTable<'a>, part: &str) -> Option<&'a toml::Spanned<DeValue<'a>>> {
    let (name, index) = match part.split_once('[') {
        Some((n, rest)) => (n, Some(rest.strip_suffix(']')?.parse::<usize>().ok()?)),
        None => (part, None),
    };
    let (_, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
    match (index, v.get_ref()) {
        (None, _) => Some(v),
        (Some(i), DeValue::Array(a)) => a.get(i),
        _ => None,
    }
}

/// `key = value` added to the text: after the `[table]` header line of its table when there is
/// one, else at the top (a top-level key) or in a new table at the end.
fn add_key(text: &str, dotted: &str, value: &str) -> String {
    let (table, name) = match dotted.rsplit_once('.') {
        Some((t, n)) => (Some(t), n),
        None => (None, dotted),
    };
    let line = format!("{name} = {value}\n");
    let Some(table) = table else {
        return format!("{line}{text}");
    };
    let header = format!("[{table}]");
    let mut out = String::with_capacity(text.len() + line.len());
    let mut done = false;
    for l in text.split_inclusive('\n') {
        out.push_str(l);
        if !done && l.split('#').next().unwrap_or("").trim() == header {
            if !l.ends_with('\n') {
                out.push('\n');
            }
            out.push_str(&line);
            done = true;
        }
    }
    if !done {
        if !out.is_empty() && !out.ends_with('\n') {
            out.push('\n');
        }
        out.push_str(&format!("{header}\n{line}"));
    }
    out
}

fn find_value_span(table: &DeTable<'_>, dotted: &str) -> Option<std::ops::Range<usize>> {
    let (head, rest) = match dotted.split_once('.') {
        Some((h, r)) => (h, Some(r)),
        None => (dotted, None),
    };
    let (_, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == head)?;
    match (rest, v.get_ref()) {
        (None, _) => Some(v.span()),
        (Some(r), DeValue::Table(t)) => find_value_span(t, r),
        _ => None,
    }
}

/// The text with each draw's distribution replaced by a number. Inline tables sit on one line, so
/// line numbers of everything else are kept.
fn substitute(text: &str, draws: &[Draw], values: &[f64]) -> String {
    let mut out = String::with_capacity(text.len());
    let mut at = 0;
    for (d, v) in draws.iter().zip(values) {
        out.push_str(&text[at..d.span.start]);
        if let Distribution::RandomWaypoints { .. } = d.distribution {
            out.push_str(&format!("{:?}", random_waypoints(&d.distribution, *v)));
            at = d.span.end;
            continue;
        }
        // `{:?}` always writes a decimal point or exponent, so TOML reads a float.
        out.push_str(&format!("{v:?}"));
        at = d.span.end;
    }
    out.push_str(&text[at..]);
    out
}

const NAMES: [&str; 4] = ["normal", "uniform", "truncated_normal", "random_waypoints"];

/// The forms a drawn value may take, for the error of one that is none of them.
const FORMS: &str = "a number is drawn from { normal = [mean, std] }, { uniform = [low, high] } or \
     { truncated_normal = [mean, std, low, high] }, and a path's waypoints from { random_waypoints = \
     [min_count, max_count, move_min_m, move_max_m, turn_max_deg] }";

/// When a scenario's type error (a table where a number belongs) is at a one-entry table of
/// numbers whose name is no distribution (`{ gamma = [1, 2] }`), the error that says so and names
/// the forms there are; else `None`.
/// An error of the nominal scenario (each distribution at its nominal value) at a drawn key, said
/// as such: a value the scenario refuses is the distribution's nominal value, not a number the user
/// wrote; a key of whole numbers or true/false cannot take a distribution, which draws reals.
fn at_a_draw(e: ScenarioError, draws: &[Draw], text: &str, file: &str) -> ScenarioError {
    match e {
        ScenarioError::Invalid {
            file,
            key,
            location,
            value,
            message,
        } if draws.iter().any(|d| d.key == key) => {
            let d = draws.iter().find(|d| d.key == key).expect("found above");
            ScenarioError::Invalid {
                file,
                message: format!(
                    "{message} ({value} is the nominal value of `{}`, at which the scenario is \
                     checked before any trial is drawn)",
                    text[d.span.clone()].trim()
                ),
                key,
                location,
                value,
            }
        }
        ScenarioError::Parse { line, message, .. }
            if message.contains("invalid type: floating point")
                && draws
                    .iter()
                    .any(|d| locate::line_col(text, d.span.start).0 == line) =>
        {
            let d = draws
                .iter()
                .find(|d| locate::line_col(text, d.span.start).0 == line)
                .expect("found above");
            ScenarioError::Invalid {
                file: file.to_string(),
                key: d.key.clone(),
                location: Some(locate::line_col(text, d.span.start)),
                value: text[d.span.clone()].trim().to_string(),
                message: "takes a whole number or true/false, which a distribution cannot draw \
                          (it draws real numbers); give it one value"
                    .into(),
            }
        }
        e => e,
    }
}

fn unknown_distribution(
    root: &DeTable<'_>,
    text: &str,
    file: &str,
    e: &ScenarioError,
) -> Option<ScenarioError> {
    let ScenarioError::Parse { line, message, .. } = e else {
        return None;
    };
    if !message.contains("invalid type: map") {
        return None;
    }
    let mut found = Vec::new();
    unknown_tables(root, "", &mut found);
    // The error names the key (`key 'camera.position_noise_std_m': …`) or, failing that, its line.
    let (key, span, name) = found
        .iter()
        .find(|(k, _, _)| message.contains(&format!("'{k}'")))
        .or_else(|| {
            found
                .iter()
                .find(|(_, span, _)| locate::line_col(text, span.start).0 == *line)
        })?;
    Some(ScenarioError::Invalid {
        file: file.to_string(),
        key: key.clone(),
        location: Some(locate::line_col(text, span.start)),
        value: text[span.clone()].to_string(),
        message: format!("`{name}` is not a distribution: {FORMS}"),
    })
}

/// Every one-entry table whose entry is an array and whose name is no distribution: its dotted
/// key, where it stands, and its name.
fn unknown_tables(
    table: &DeTable<'_>,
    prefix: &str,
    out: &mut Vec<(String, std::ops::Range<usize>, String)>,
) {
    fn value(
        v: &toml::Spanned<DeValue<'_>>,
        key: String,
        out: &mut Vec<(String, std::ops::Range<usize>, String)>,
    ) {
        match v.get_ref() {
            DeValue::Table(t) => {
                let mut entries = t.iter();
                if let (Some((name, args)), None) = (entries.next(), entries.next()) {
                    let name = name.get_ref().to_string();
                    if !NAMES.contains(&name.as_str())
                        && matches!(args.get_ref(), DeValue::Array(_))
                    {
                        out.push((key.clone(), v.span(), name));
                    }
                }
                unknown_tables(t, &key, out);
            }
            DeValue::Array(a) => {
                for (i, item) in a.iter().enumerate() {
                    value(item, format!("{key}[{i}]"), out);
                }
            }
            _ => {}
        }
    }
    for (k, v) in table.iter() {
        let key = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        value(v, key, out);
    }
}

fn collect(
    table: &DeTable<'_>,
    prefix: &str,
    text: &str,
    file: &str,
    out: &mut Vec<Draw>,
) -> Result<(), ScenarioError> {
    for (k, v) in table.iter() {
        let key = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        visit(v, key, text, file, out)?;
    }
    Ok(())
}

fn visit(
    v: &toml::Spanned<DeValue<'_>>,
    key: String,
    text: &str,
    file: &str,
    out: &mut Vec<Draw>,
) -> Result<(), ScenarioError> {
    match v.get_ref() {
        DeValue::Table(t) => {
            let is_dist =
                t.len() == 1 && t.iter().all(|(k, _)| NAMES.contains(&k.get_ref().as_ref()));
            if is_dist {
                let distribution = parse_distribution(t, &key, v.span(), text, file)?;
                out.push(Draw {
                    key,
                    span: v.span(),
                    distribution,
                });
                Ok(())
            } else {
                collect(t, &key, text, file, out)
            }
        }
        DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                visit(item, format!("{key}[{i}]"), text, file, out)?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

fn parse_distribution(
    t: &DeTable<'_>,
    key: &str,
    span: std::ops::Range<usize>,
    text: &str,
    file: &str,
) -> Result<Distribution, ScenarioError> {
    let (name, args) = t.iter().next().expect("one entry");
    let name = name.get_ref().to_string();
    let bad = |message: String| ScenarioError::Invalid {
        file: file.to_string(),
        key: key.to_string(),
        location: Some(locate::line_col(text, span.start)),
        value: text[span.clone()].to_string(),
        message,
    };
    let numbers: Vec<f64> = match args.get_ref() {
        DeValue::Array(a) => a
            .iter()
            .map(|x| match x.get_ref() {
                DeValue::Float(f) => f.as_str().replace('_', "").parse::<f64>().ok(),
                DeValue::Integer(i) if i.radix() == 10 => {
                    i.as_str().replace('_', "").parse::<f64>().ok()
                }
                _ => None,
            })
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| bad(format!("`{name}` takes an array of numbers")))?,
        _ => return Err(bad(format!("`{name}` takes an array of numbers"))),
    };
    let want = match name.as_str() {
        "normal" | "uniform" => 2,
        "random_waypoints" => 5,
        _ => 4,
    };
    if numbers.len() != want {
        return Err(bad(format!(
            "`{name}` takes {want} finite numbers, got {}",
            numbers.len()
        )));
    }
    if let Some((i, x)) = numbers.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(bad(format!(
            "`{name}` takes {want} finite numbers; number {} is {x}",
            i + 1
        )));
    }
    let d = match name.as_str() {
        "normal" => Distribution::Normal {
            mean: numbers[0],
            std: numbers[1],
        },
        "uniform" => Distribution::Uniform {
            low: numbers[0],
            high: numbers[1],
        },
        "random_waypoints" => Distribution::RandomWaypoints {
            min_count: numbers[0],
            max_count: numbers[1],
            move_min_m: numbers[2],
            move_max_m: numbers[3],
            turn_max_deg: numbers[4],
        },
        _ => Distribution::TruncatedNormal {
            mean: numbers[0],
            std: numbers[1],
            low: numbers[2],
            high: numbers[3],
        },
    };
    match d {
        Distribution::Normal { std, .. } if std < 0.0 => {
            Err(bad("the standard deviation must not be negative".into()))
        }
        Distribution::Uniform { low, high } if low > high => {
            Err(bad("low must not exceed high".into()))
        }
        Distribution::RandomWaypoints {
            min_count,
            max_count,
            move_min_m,
            move_max_m,
            turn_max_deg,
        } => {
            let whole = |v: f64| v.fract() == 0.0 && (2.0..=1000.0).contains(&v);
            if !(whole(min_count) && whole(max_count) && min_count <= max_count) {
                return Err(bad(
                    "`random_waypoints` = [min_count, max_count, move_min_m, move_max_m, turn_max_deg]: \
                     the counts must be whole numbers from 2 to 1000, min_count ≤ max_count"
                        .into(),
                ));
            }
            if !(move_min_m > 0.0 && move_min_m <= move_max_m && turn_max_deg >= 0.0) {
                return Err(bad(
                    "`random_waypoints` needs 0 < move_min_m ≤ move_max_m and turn_max_deg ≥ 0"
                        .into(),
                ));
            }
            Ok(d)
        }
        Distribution::TruncatedNormal {
            std,
            low,
            high,
            mean,
        } => {
            if std < 0.0 || low > high {
                return Err(bad("needs std ≥ 0 and low ≤ high".into()));
            }
            // Probability mass inside [low, high], bounded below by the mass of the part of the range
            // nearest the mean: refuse ranges where rejection would take ~forever.
            if std > 0.0 {
                let z = |x: f64| (x - mean) / std;
                let (a, b) = (z(low), z(high));
                let far = a.abs().min(b.abs());
                if (a > 0.0 || b < 0.0) && far > 4.5 {
                    return Err(bad(
                        "the range lies more than 4.5 standard deviations from the mean".into(),
                    ));
                }
                if b - a < 1e-3 {
                    return Err(bad(
                        "the range is too narrow for its standard deviation".into()
                    ));
                }
            }
            Ok(d)
        }
        _ => Ok(d),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn set_values_rewrites_numbers_and_distributions_in_place() {
        let text = "# head\n[physics]\nring_on_paper = { mu_static = { truncated_normal = [1.0, 0.1, 0.8, 1.3] }, mu_kinetic = 0.7 }\n[[physics.wheels]]\naxle_yaw_rad = { normal = [0.0, 0.009] }\nposition_offset_m = [{ uniform = [-0.001, 0.001] }, 0.0]\n[camera]\nlatency_s = 0.05\n";
        let out = set_values(
            text,
            "t.toml",
            &[
                (
                    "physics.ring_on_paper.mu_static".into(),
                    Setting::Centre(1.2),
                ),
                (
                    "physics.ring_on_paper.mu_kinetic".into(),
                    Setting::Scale(0.5),
                ),
                (
                    "physics.wheels[0].axle_yaw_rad".into(),
                    Setting::Spread(0.02),
                ),
                (
                    "physics.wheels[0].position_offset_m[0]".into(),
                    Setting::Spread(1.0 / 3f64.sqrt()),
                ),
                ("camera.latency_s".into(), Setting::Value(0.1)),
                ("camera.period_s".into(), Setting::Value(0.2)),
            ],
        )
        .unwrap();
        assert!(
            out.contains("mu_static = { truncated_normal = [1.2, 0.1, 1.0, 1.5] }"),
            "{out}"
        );
        assert!(out.contains("mu_kinetic = 0.35"), "{out}");
        assert!(
            out.contains("axle_yaw_rad = { normal = [0.0, 0.02] }"),
            "{out}"
        );
        assert!(out.contains("[{ uniform = [-1.0, 1.0] }, 0.0]"), "{out}");
        assert!(out.contains("latency_s = 0.1\n"), "{out}");
        assert!(out.contains("[camera]\nperiod_s = 0.2\nlatency_s"), "{out}");
        assert!(out.starts_with("# head\n[physics]\n"));
        // A key in an array that is not written, a non-number, two settings of one number.
        let e = set_values(
            text,
            "t.toml",
            &[("physics.wheels[1].axle_yaw_rad".into(), Setting::Value(0.0))],
        );
        assert!(
            matches!(e, Err(ScenarioError::Invalid { ref key, .. }) if key == "physics.wheels[1].axle_yaw_rad"),
            "{e:?}"
        );
        let e = set_values(
            text,
            "t.toml",
            &[("physics.ring_on_paper".into(), Setting::Value(0.0))],
        );
        assert!(e.unwrap_err().to_string().contains("not a number"));
        let twice = [
            ("camera.latency_s".to_string(), Setting::Value(0.1)),
            ("camera.latency_s".to_string(), Setting::Value(0.2)),
        ];
        assert!(set_values(text, "t.toml", &twice).is_err());
    }

    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const TEXT: &str = "[robot]\nc = { normal = [0.012, 0.0002] }\n[controller]\nalpha_gain = { uniform = [200.0, 400] }\nfeedback_gain = [{ truncated_normal = [1.0, 0.5, 0.5, 1.5] }, 0.0, 0.0]\n";

    #[test]
    fn nominal_takes_means_and_midpoints() {
        let t = Template::parse(TEXT, "d.toml", "d").unwrap();
        let keys: Vec<&str> = t.draws.iter().map(|d| d.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "robot.c",
                "controller.alpha_gain",
                "controller.feedback_gain[0]"
            ]
        );
        assert_eq!(t.nominal.file.robot.c, 0.012);
        assert_eq!(t.nominal.file.controller.alpha_gain, 300.0);
        assert_eq!(t.nominal.file.controller.feedback_gain[0], 1.0);
    }

    #[test]
    fn draws_land_in_the_trial_scenario_and_respect_their_ranges() {
        let t = Template::parse(TEXT, "d.toml", "d").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut cs = Vec::new();
        for _ in 0..500 {
            let (sc, v) = t.sample(&mut rng);
            let sc = sc.unwrap();
            assert_eq!(sc.file.robot.c, v[0]);
            assert_eq!(sc.file.controller.alpha_gain, v[1]);
            assert!((200.0..400.0).contains(&v[1]));
            assert!((0.5..=1.5).contains(&v[2]));
            cs.push(v[0]);
        }
        // The sample standard deviation of 500 normal draws lies within ±15 % of σ with near certainty
        // (its relative standard error is 1/√(2·499) ≈ 3 %).
        let mean = cs.iter().sum::<f64>() / cs.len() as f64;
        let sd =
            (cs.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / (cs.len() - 1) as f64).sqrt();
        assert!((sd / 0.0002 - 1.0).abs() < 0.15, "sd {sd}");
        assert!((mean - 0.012).abs() < 4.0 * 0.0002 / (500f64).sqrt() * 3.0);
    }

    #[test]
    fn same_seed_same_draws() {
        let t = Template::parse(TEXT, "d.toml", "d").unwrap();
        let a = t.sample(&mut ChaCha8Rng::seed_from_u64(3)).1;
        let b = t.sample(&mut ChaCha8Rng::seed_from_u64(3)).1;
        assert_eq!(a, b);
    }

    #[test]
    fn bad_distributions_name_line_and_key() {
        let e = Template::parse("[robot]\n\nc = { normal = [0.012, -1.0] }\n", "d.toml", "d")
            .unwrap_err();
        assert!(
            e.to_string().starts_with("d.toml:3:5: key 'robot.c'"),
            "{e}"
        );
        let e = Template::parse("[robot]\nc = { uniform = [1.0] }\n", "d.toml", "d").unwrap_err();
        assert!(e.to_string().contains("takes 2 finite numbers"), "{e}");
        let e =
            Template::parse("[robot]\nc = { normal = [\"a\", 1.0] }\n", "d.toml", "d").unwrap_err();
        assert!(e.to_string().contains("array of numbers"), "{e}");
    }

    #[test]
    fn a_drawn_value_that_breaks_the_scenario_is_reported_with_it() {
        // A wheel radius drawn negative: the trial's scenario is refused, naming key, line and value.
        let t = Template::parse(
            "[robot]\nc = { uniform = [-0.01, -0.005] }\n",
            "d.toml",
            "d",
        );
        // The nominal itself is already invalid here, so the template is refused before any trial.
        let e = t.unwrap_err();
        assert_eq!(e.key(), Some("robot.c"));
        assert!(
            e.to_string().contains("d.toml:2:1") && e.to_string().contains("-0.0075"),
            "{e}"
        );
        // A valid nominal whose draws are sometimes invalid: those trials fail alone.
        let t =
            Template::parse("[robot]\nc = { normal = [0.0001, 0.001] }\n", "d.toml", "d").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let failures = (0..50).filter(|_| t.sample(&mut rng).0.is_err()).count();
        assert!(failures > 0 && failures < 50, "{failures}");
    }

    #[test]
    fn a_draw_that_is_not_a_number_is_the_trial_error_not_a_panic() {
        // The width of this range overflows f64: no uniform number can be drawn from it. The nominal
        // (its midpoint, 0) is a valid gain, so the template loads and each trial fails alone.
        let text = "[controller]\nfeedback_gain = [{ uniform = [-1.7e308, 1.7e308] }, 1.0, 1.0]\n";
        let t = Template::parse(text, "d.toml", "d").unwrap();
        let (sc, v) = t.sample(&mut ChaCha8Rng::seed_from_u64(1));
        let e = sc.unwrap_err();
        assert_eq!(e.key(), Some("controller.feedback_gain[0]"));
        let msg = e.to_string();
        assert!(
            msg.starts_with("d.toml:2:18:") && msg.contains("overflows f64"),
            "{msg}"
        );
        assert!(v[0].is_nan());
        // A normal whose σ is near f64's largest draws ±inf: refused, naming the key.
        let t = Template::parse(
            "[robot]\nc = { normal = [0.012, 1.7e308] }\n",
            "d.toml",
            "d",
        )
        .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let errors: Vec<String> = (0..20)
            .filter_map(|_| t.sample(&mut rng).0.err().map(|e| e.to_string()))
            .collect();
        assert_eq!(errors.len(), 20);
        assert!(errors.iter().all(|e| e.contains("robot.c")), "{errors:?}");
    }
}
