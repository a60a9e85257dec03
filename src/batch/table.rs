//! The trial table (`trials.csv`): one [`TrialRow`] per trial, its one writer ([`TrialWriter`]) and
//! its one reader ([`TrialReader`], a stream of rows). Everything that reads a batch's trials — the
//! summary, merge, the gate, `compare`, the paper table, the plots — reads them through these types.
//!
//! The columns are `scenario, trial, seed, ok, failure`, then the drawn inputs (one per sampled
//! scenario key, named by the key), then the metrics. A metric's type is declared once, in its
//! [`MetricSpec`]; the reader never guesses it from the text. Numbers are written as Rust's shortest
//! round-trip decimal (`{:?}`), so reading a file and writing it again gives the same bytes. A trial
//! that did not run (`ok = false`) has empty metric cells.
//!
//! Not here: what a trial measures (`trials`), the statistics (`summary`).

use std::io::Read;
use std::path::Path;

use thiserror::Error;

/// What a metric column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MetricKind {
    /// `true` / `false`: summarised and compared as a rate.
    Flag,
    /// A number (`NaN` when the trial could not measure it).
    Number,
    /// Free text (a reason, a label): neither summarised as statistics nor compared.
    Label,
}

/// A metric column: its name and type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetricSpec {
    /// The column's name in `trials.csv`.
    pub name: String,
    pub(crate) kind: MetricKind,
    /// A [`MetricKind::Number`] that counts (a whole number, 0 or more, or not measured): the
    /// reader refuses any other value.
    pub(crate) count: bool,
}

impl MetricSpec {
    /// A metric column named `name` holding values of `kind`.
    pub fn new(name: &str, kind: MetricKind) -> Self {
        Self {
            name: name.to_string(),
            kind,
            count: false,
        }
    }

    /// A number column that counts (switching points, repetitions, a wheel's number).
    pub fn count(name: &str) -> Self {
        Self {
            count: true,
            ..Self::new(name, MetricKind::Number)
        }
    }
}

/// One metric value of a trial.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// The value of a [`MetricKind::Flag`] column.
    Flag(bool),
    /// The value of a [`MetricKind::Number`] column (`NaN` when not measured).
    Number(f64),
    /// The value of a [`MetricKind::Label`] column.
    Label(String),
}

impl Value {
    /// The CSV field: shortest round-trip decimal for numbers, so parsing it gives the same f64 back.
    pub fn field(&self) -> String {
        match self {
            Value::Number(v) => format!("{v:?}"),
            Value::Flag(b) => b.to_string(),
            Value::Label(t) => t.clone(),
        }
    }

    /// The kind of column this value belongs in.
    pub(crate) fn kind(&self) -> MetricKind {
        match self {
            Value::Flag(_) => MetricKind::Flag,
            Value::Number(_) => MetricKind::Number,
            Value::Label(_) => MetricKind::Label,
        }
    }

    /// The value of a flag, else `None`.
    pub(crate) fn flag(&self) -> Option<bool> {
        match self {
            Value::Flag(b) => Some(*b),
            _ => None,
        }
    }

    /// The value of a number, else `None`.
    pub(crate) fn number(&self) -> Option<f64> {
        match self {
            Value::Number(v) => Some(*v),
            _ => None,
        }
    }
}

/// A trial-table file that cannot be read as one.
#[derive(Debug, Error)]
pub enum TableError {
    #[error("cannot read '{file}': {message}")]
    Read { file: String, message: String },
    #[error("'{file}': the header must start with {expected}, found '{found}'")]
    Header {
        file: String,
        expected: &'static str,
        found: String,
    },
    #[error("'{file}': column '{column}' is not a metric of this table (metrics: {known})")]
    UnknownColumn {
        file: String,
        column: String,
        known: String,
    },
    #[error("'{file}' line {line}, column '{column}': '{value}' is not {expected}")]
    Cell {
        file: String,
        line: usize,
        column: String,
        value: String,
        expected: &'static str,
    },
    #[error("'{file}' line {line}: {found} fields, the header has {expected}")]
    Width {
        file: String,
        line: usize,
        found: usize,
        expected: usize,
    },
    #[error("'{file}': column '{column}' appears twice in the header")]
    DuplicateColumn { file: String, column: String },
    #[error("'{file}' line {line}: {message}")]
    Rows {
        file: String,
        line: usize,
        message: String,
    },
}

/// The fixed columns every trial table starts with.
pub(crate) const FIXED: [&str; 5] = ["scenario", "trial", "seed", "ok", "failure"];

/// The columns of a table: the drawn inputs and the metrics, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// Sampled scenario keys, in template order.
    pub(crate) inputs: Vec<String>,
    pub(crate) metrics: Vec<MetricSpec>,
}

impl Columns {
    /// Columns of a table: the drawn inputs (by key) and the metrics.
    pub(crate) fn new(inputs: Vec<String>, metrics: Vec<MetricSpec>) -> Self {
        Self { inputs, metrics }
    }

    /// The header row.
    pub(crate) fn header(&self) -> Vec<String> {
        FIXED
            .iter()
            .map(|s| s.to_string())
            .chain(self.inputs.iter().cloned())
            .chain(self.metrics.iter().map(|m| m.name.clone()))
            .collect()
    }

    /// The position of metric `name` in a row's `metrics`.
    pub(crate) fn metric(&self, name: &str) -> Option<usize> {
        self.metrics.iter().position(|m| m.name == name)
    }

    /// The columns of a file's header, typed by `schema`: the fixed five, then inputs (columns the
    /// schema does not name), then metrics (columns it names). A column the schema does not name
    /// after the first metric is refused, as is a header that does not start with the fixed five.
    pub(crate) fn from_header(
        header: &[&str],
        schema: &[MetricSpec],
        file: &str,
    ) -> Result<Self, TableError> {
        if header.len() < FIXED.len() || header[..FIXED.len()] != FIXED {
            return Err(TableError::Header {
                file: file.to_string(),
                expected: "scenario,trial,seed,ok,failure",
                found: header.join(","),
            });
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(twice) = header.iter().find(|h| !seen.insert(**h)) {
            return Err(TableError::DuplicateColumn {
                file: file.to_string(),
                column: twice.to_string(),
            });
        }
        let mut inputs = Vec::new();
        let mut metrics = Vec::new();
        for name in &header[FIXED.len()..] {
            match schema.iter().find(|m| m.name == *name) {
                Some(m) => metrics.push(m.clone()),
                None if metrics.is_empty() => inputs.push(name.to_string()),
                None => {
                    return Err(TableError::UnknownColumn {
                        file: file.to_string(),
                        column: name.to_string(),
                        known: schema
                            .iter()
                            .map(|m| m.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", "),
                    })
                }
            }
        }
        Ok(Self { inputs, metrics })
    }
}

/// One trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRow {
    /// The scenario's name.
    pub(crate) scenario: String,
    /// Index of the trial in its batch.
    pub(crate) trial: usize,
    /// The trial's own seed (derived from the batch seed and the index).
    pub(crate) seed: u64,
    /// Why the trial could not produce its metrics; `None` when it ran (`ok = true`).
    pub failure: Option<String>,
    /// The drawn value of each input, in the table's input order.
    pub(crate) inputs: Vec<f64>,
    /// Each metric, in the table's metric order; empty when the trial did not run.
    pub(crate) metrics: Vec<Value>,
}

impl TrialRow {
    /// The trial ran and produced its metrics.
    pub(crate) fn ok(&self) -> bool {
        self.failure.is_none()
    }

    /// Metric `index` (see [`Columns::metric`]), when the trial ran.
    pub(crate) fn metric(&self, index: usize) -> Option<&Value> {
        self.metrics.get(index)
    }

    /// The row's CSV fields, in header order.
    pub(crate) fn fields(&self, columns: &Columns) -> Vec<String> {
        let mut f = vec![
            self.scenario.clone(),
            self.trial.to_string(),
            self.seed.to_string(),
            self.ok().to_string(),
            self.failure.clone().unwrap_or_default(),
        ];
        f.extend(self.inputs.iter().map(|v| format!("{v:?}")));
        if self.ok() {
            f.extend(self.metrics.iter().map(Value::field));
        } else {
            f.extend(std::iter::repeat_n(String::new(), columns.metrics.len()));
        }
        f
    }

    /// Parses one record of a table with `columns`; `line` and `file` name it in errors.
    pub(crate) fn parse(
        record: &csv::StringRecord,
        columns: &Columns,
        file: &str,
        line: usize,
    ) -> Result<Self, TableError> {
        let expected = FIXED.len() + columns.inputs.len() + columns.metrics.len();
        if record.len() != expected {
            return Err(TableError::Width {
                file: file.to_string(),
                line,
                found: record.len(),
                expected,
            });
        }
        let cell_error = |column: &str, value: &str, expected: &'static str| TableError::Cell {
            file: file.to_string(),
            line,
            column: column.to_string(),
            value: value.to_string(),
            expected,
        };
        let number = |column: &str, v: &str| -> Result<f64, TableError> {
            v.parse::<f64>()
                .map_err(|_| cell_error(column, v, "a number"))
        };
        let trial = record[1]
            .parse::<usize>()
            .map_err(|_| cell_error("trial", &record[1], "a trial index"))?;
        let seed = record[2]
            .parse::<u64>()
            .map_err(|_| cell_error("seed", &record[2], "a seed"))?;
        let ok =
            parse_flag(&record[3]).ok_or_else(|| cell_error("ok", &record[3], "true or false"))?;
        let n_in = columns.inputs.len();
        let inputs = columns
            .inputs
            .iter()
            .enumerate()
            .map(|(k, key)| number(key, &record[FIXED.len() + k]))
            .collect::<Result<Vec<f64>, _>>()?;
        let mut metrics = Vec::new();
        if ok {
            for (k, m) in columns.metrics.iter().enumerate() {
                let v = &record[FIXED.len() + n_in + k];
                metrics.push(match m.kind {
                    MetricKind::Flag => Value::Flag(
                        parse_flag(v).ok_or_else(|| cell_error(&m.name, v, "true or false"))?,
                    ),
                    // An empty cell is a value the trial could not measure.
                    MetricKind::Number if v.is_empty() => Value::Number(f64::NAN),
                    MetricKind::Number if m.count => {
                        let x = number(&m.name, v)?;
                        if !(x.is_nan() || x >= 0.0 && x.fract() == 0.0) {
                            return Err(cell_error(
                                &m.name,
                                v,
                                "a count (a whole number, 0 or more)",
                            ));
                        }
                        Value::Number(x)
                    }
                    MetricKind::Number => Value::Number(number(&m.name, v)?),
                    MetricKind::Label => Value::Label(v.to_string()),
                });
            }
        }
        Ok(Self {
            scenario: record[0].to_string(),
            trial,
            seed,
            failure: (!ok).then(|| record[4].to_string()),
            inputs,
            metrics,
        })
    }
}

fn parse_flag(v: &str) -> Option<bool> {
    match v {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    }
}

/// One CSV record as bytes, with its line end.
pub(crate) fn csv_line(fields: &[String]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing to memory cannot fail.
    w.write_record(fields).expect("writing to memory");
    w.into_inner().expect("flushing to memory")
}

/// The one writer of a trial table: the header, then rows as bytes.
#[derive(Debug, Clone)]
pub struct TrialWriter {
    columns: Columns,
}

impl TrialWriter {
    /// A writer of a table with `columns`.
    pub fn new(columns: Columns) -> Self {
        Self { columns }
    }

    /// The header line.
    pub fn header(&self) -> Vec<u8> {
        csv_line(&self.columns.header())
    }

    /// One row's line.
    pub fn row(&self, row: &TrialRow) -> Vec<u8> {
        csv_line(&row.fields(&self.columns))
    }
}

/// The one reader of a trial table: its columns, then its rows one at a time.
pub struct TrialReader<R: Read> {
    records: csv::StringRecordsIntoIter<R>,
    columns: Columns,
    file: String,
    line: usize,
    /// The scenario and trial of the last row read: rows are in trial order, each trial once, all of
    /// one scenario.
    last: Option<(String, usize)>,
}

impl TrialReader<std::fs::File> {
    /// Opens `path`, typing its metric columns by `schema`.
    pub(crate) fn open(path: &Path, schema: &[MetricSpec]) -> Result<Self, TableError> {
        let file = path.display().to_string();
        let f = std::fs::File::open(path).map_err(|e| TableError::Read {
            file: file.clone(),
            message: e.to_string(),
        })?;
        Self::new(f, schema, &file)
    }
}

impl<R: Read> TrialReader<R> {
    /// Reads a table from `reader`; `file` names it in errors.
    pub fn new(reader: R, schema: &[MetricSpec], file: &str) -> Result<Self, TableError> {
        let mut rd = csv::ReaderBuilder::new().flexible(true).from_reader(reader);
        let header = rd.headers().map_err(|e| TableError::Read {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let names: Vec<&str> = header.iter().collect();
        let columns = Columns::from_header(&names, schema, file)?;
        Ok(Self {
            records: rd.into_records(),
            columns,
            file: file.to_string(),
            line: 1,
            last: None,
        })
    }

    /// The columns of the table being read.
    pub fn columns(&self) -> &Columns {
        &self.columns
    }
}

impl<R: Read> Iterator for TrialReader<R> {
    type Item = Result<TrialRow, TableError>;

    fn next(&mut self) -> Option<Self::Item> {
        let record = self.records.next()?;
        self.line += 1;
        Some(
            record
                .map_err(|e| TableError::Read {
                    file: self.file.clone(),
                    message: e.to_string(),
                })
                .and_then(|r| {
                    let line = r.position().map_or(self.line, |p| p.line() as usize);
                    let row = TrialRow::parse(&r, &self.columns, &self.file, line)?;
                    let rows_error = |message: String| TableError::Rows {
                        file: self.file.clone(),
                        line,
                        message,
                    };
                    if let Some((scenario, trial)) = &self.last {
                        if row.scenario != *scenario {
                            return Err(rows_error(format!(
                                "scenario '{}' in a table of scenario '{scenario}'",
                                row.scenario
                            )));
                        }
                        if row.trial <= *trial {
                            return Err(rows_error(format!(
                                "trial {} after trial {trial}: a trial appears twice or the rows \
                                 are out of trial order",
                                row.trial
                            )));
                        }
                    }
                    self.last = Some((row.scenario.clone(), row.trial));
                    Ok(row)
                }),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema() -> Vec<MetricSpec> {
        vec![
            MetricSpec::new("success", MetricKind::Flag),
            MetricSpec::new("err_m", MetricKind::Number),
            MetricSpec::new("reason", MetricKind::Label),
        ]
    }

    #[test]
    fn rows_round_trip_to_the_same_bytes() {
        let text = "scenario,trial,seed,ok,failure,start.x_r,success,err_m,reason\n\
                    s,0,17,true,,0.0001,true,0.012,\n\
                    s,1,18,false,\"diverged, at t = 3 s\",-2.5e-7,,,\n\
                    s,2,19,true,,3.0,false,NaN,slip\n";
        let rd = TrialReader::new(text.as_bytes(), &schema(), "t.csv").unwrap();
        let w = TrialWriter::new(rd.columns().clone());
        let mut out = w.header();
        let rows: Vec<TrialRow> = rd.map(Result::unwrap).collect();
        for r in &rows {
            out.extend(w.row(r));
        }
        assert_eq!(String::from_utf8(out).unwrap(), text);
        assert_eq!(rows[1].failure.as_deref(), Some("diverged, at t = 3 s"));
        assert!(rows[1].metrics.is_empty());
        assert_eq!(rows[2].metrics[0], Value::Flag(false));
        assert!(rows[2].metrics[1].number().unwrap().is_nan());
        assert_eq!(rows[2].metrics[2], Value::Label("slip".into()));
    }

    #[test]
    fn cells_of_the_wrong_type_name_line_column_and_value() {
        let text = "scenario,trial,seed,ok,failure,success,err_m,reason\n\
                    s,0,17,true,,yes,0.1,\n";
        let e = TrialReader::new(text.as_bytes(), &schema(), "t.csv")
            .unwrap()
            .next()
            .unwrap()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 2") && e.contains("'success'") && e.contains("'yes'"),
            "{e}"
        );
        let text = "scenario,trial,seed,ok,failure,success,err_m,extra\n";
        let e = TrialReader::new(text.as_bytes(), &schema(), "t.csv")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("'extra'"), "{e}");
    }
}
