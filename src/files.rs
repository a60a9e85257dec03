//! Putting finished files on disk: `write_atomically` writes a temporary file beside the target and
//! renames it over the target, so that a reader (or an interrupted run) never sees half a file;
//! `csv_bytes` turns serde rows into CSV bytes.
//!
//! Not here: what the files hold (the row types live beside what produces them).

use std::io::Write;
use std::path::{Path, PathBuf};

use thiserror::Error;

/// A file that could not be written.
#[derive(Debug, Error)]
pub enum FileError {
    /// An I/O operation on a file failed.
    #[error("{action} '{path}': {source}")]
    Io {
        /// What was being done ("creating", "renaming", …).
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The target exists and is a folder, a device or a pipe, which a rename would replace.
    #[error("'{path}' exists and is not a regular file; refusing to replace it")]
    NotARegularFile {
        /// The target.
        path: PathBuf,
    },
    /// Rows that the `csv` crate could not serialise (the message is its error).
    #[error("serialising CSV rows: {0}")]
    Csv(String),
    /// An output would be written over (or inside) one of the command's own inputs; the message
    /// names both and what to do.
    #[error("{0}")]
    OverwritesInput(String),
}

impl FileError {
    /// An I/O error while doing `action` on `path`.
    pub(crate) fn io(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            action,
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Refuses a target that exists and is not a regular file (a device, a folder, a pipe): renaming a
/// finished file over it would replace it.
pub(crate) fn check_target(path: &Path) -> Result<(), FileError> {
    match std::fs::metadata(path) {
        Ok(m) if !m.is_file() => Err(FileError::NotARegularFile {
            path: path.to_path_buf(),
        }),
        _ => Ok(()),
    }
}

/// `path` made absolute with every existing part resolved (symbolic links, `.` and `..`), the part
/// that does not exist yet appended as written: two spellings of one place compare equal.
pub(crate) fn resolved(path: &Path) -> PathBuf {
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(path)
    };
    let mut existing = abs.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(mut p) = existing.canonicalize() {
            for part in rest.iter().rev() {
                p.push(part);
            }
            return p;
        }
        match (existing.parent(), existing.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                existing = parent;
            }
            _ => return abs,
        }
    }
}

/// Refuses an output (`what`, e.g. "--out") that is one of the command's inputs or lies inside an
/// input folder: writing it would replace or mix into what the command reads. `inputs` pairs each
/// input's description with its path. An output beside an input, or a folder holding one, is fine
/// (the command writes its own file names there).
pub(crate) fn refuse_overwriting_inputs(
    what: &str,
    output: &Path,
    inputs: &[(&str, &Path)],
) -> Result<(), FileError> {
    let out = resolved(output);
    for (input_what, input) in inputs {
        let inp = resolved(input);
        let relation = if out == inp {
            Some("the same place as")
        } else if inp.is_dir() && out.starts_with(&inp) {
            Some("inside")
        } else {
            None
        };
        if let Some(relation) = relation {
            return Err(FileError::OverwritesInput(format!(
                "{what} '{}' is {relation} {input_what} '{}'; writing it would destroy an input: \
                 give another {what}",
                output.display(),
                input.display()
            )));
        }
    }
    Ok(())
}

/// The temporary file `write_atomically` writes before renaming it to `path`.
pub(crate) fn partial_path(path: &Path) -> PathBuf {
    path.with_extension(format!(
        "{}.partial",
        path.extension().and_then(|e| e.to_str()).unwrap_or("out")
    ))
}

/// A file being written: bytes go to its `.partial` twin, `commit` renames it into place. Dropped
/// without `commit`, it removes the partial file and leaves the target as it was.
pub(crate) struct AtomicFile {
    target: PathBuf,
    tmp: PathBuf,
    file: Option<std::io::BufWriter<std::fs::File>>,
}

impl AtomicFile {
    /// Starts writing `path` (creating its folder).
    pub(crate) fn create(path: &Path) -> Result<Self, FileError> {
        check_target(path)?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| FileError::io("creating folder", dir, e))?;
        }
        let tmp = partial_path(path);
        let file = std::fs::File::create(&tmp).map_err(|e| FileError::io("creating", &tmp, e))?;
        Ok(Self {
            target: path.to_path_buf(),
            tmp,
            file: Some(std::io::BufWriter::new(file)),
        })
    }

    /// Writes bytes to the partial file.
    pub(crate) fn write_all(&mut self, bytes: &[u8]) -> Result<(), FileError> {
        let tmp = &self.tmp;
        self.file
            .as_mut()
            .expect("an AtomicFile is open until committed")
            .write_all(bytes)
            .map_err(|e| FileError::io("writing", tmp, e))
    }

    /// Flushes the partial file to disk and renames it over the target.
    pub(crate) fn commit(mut self) -> Result<(), FileError> {
        let w = self.file.take().expect("committed once");
        let f = w
            .into_inner()
            .map_err(|e| FileError::io("writing", &self.tmp, e.into_error()))?;
        f.sync_all().ok();
        drop(f);
        std::fs::rename(&self.tmp, &self.target)
            .map_err(|e| FileError::io("renaming into place", &self.target, e))
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            std::fs::remove_file(&self.tmp).ok();
        }
    }
}

/// Writes `bytes` to `path` so that a reader never sees a half-written file.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}

/// Serialises rows as CSV with a header, columns in the struct's field order: the bytes of the
/// `csv` crate's default writer. Rows of plain fields (structs of at least two fields, each a
/// number, a boolean, a string, an option of one or a unit variant, every row with the same
/// fields) are written by the private `plain` writer, which formats each value as that writer
/// does (floats by `ryu`, as it does) without its general machinery; any other rows go through
/// the `csv` crate itself.
pub fn csv_bytes<R: serde::Serialize>(rows: &[R]) -> Result<Vec<u8>, FileError> {
    match plain::rows(rows) {
        Some(bytes) => Ok(bytes),
        None => csv_crate_bytes(rows),
    }
}

/// [`csv_bytes`] through the `csv` crate's writer, whatever the rows.
fn csv_crate_bytes<R: serde::Serialize>(rows: &[R]) -> Result<Vec<u8>, FileError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| FileError::Csv(e.to_string()))?;
    }
    w.into_inner().map_err(|e| FileError::Csv(e.to_string()))
}

/// The CSV of rows of plain fields, byte for byte as the `csv` crate writes them (default
/// settings: `,` between fields, `\n` after each record, a field quoted only where it holds `,`,
/// `"`, `\r` or `\n`, its quotes doubled). `None` for rows it does not write: a field that is not
/// a plain value (a sequence, a map, a nested struct, …), a row that is not a struct, a row of
/// fewer than two fields (the crate writes an empty lone field as `""`), rows of unequal lengths
/// (the crate's error). The trajectory CSV of a 3-minute trial holds about 100,000 floats.
mod plain {
    use serde::ser::{self, Impossible, Serialize, Serializer};

    /// Why a row is left to the `csv` crate.
    #[derive(Debug)]
    pub(super) struct Unsupported;

    impl std::fmt::Display for Unsupported {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("not a row of plain fields")
        }
    }

    impl std::error::Error for Unsupported {}

    impl ser::Error for Unsupported {
        fn custom<T: std::fmt::Display>(_msg: T) -> Self {
            Unsupported
        }
    }

    /// The CSV of `rows`, or `None` (see the module doc).
    pub(super) fn rows<R: Serialize>(rows: &[R]) -> Option<Vec<u8>> {
        let mut out = Vec::new();
        let Some(first) = rows.first() else {
            return Some(out);
        };
        let mut line = Vec::new();
        let mut names = Vec::new();
        let fields = record(first, &mut line, Some(&mut names))?;
        if fields < 2 {
            return None;
        }
        for (i, name) in names.iter().enumerate() {
            if i > 0 {
                out.push(b',');
            }
            field(name.as_bytes(), &mut out);
        }
        out.push(b'\n');
        out.extend_from_slice(&line);
        for r in &rows[1..] {
            if record(r, &mut out, None)? != fields {
                return None;
            }
        }
        Some(out)
    }

    /// Writes one row's record (with its terminator) to `out`, its field names to `names`;
    /// returns its field count.
    fn record<R: Serialize>(
        row: &R,
        out: &mut Vec<u8>,
        names: Option<&mut Vec<&'static str>>,
    ) -> Option<usize> {
        let mut rec = Record {
            out,
            fields: 0,
            names,
        };
        row.serialize(&mut rec).ok()?;
        let fields = rec.fields;
        out.push(b'\n');
        Some(fields)
    }

    /// A field's bytes as the crate writes them: quoted where they hold a byte that needs it.
    fn field(bytes: &[u8], out: &mut Vec<u8>) {
        if bytes
            .iter()
            .any(|b| matches!(b, b',' | b'"' | b'\r' | b'\n'))
        {
            out.push(b'"');
            for &b in bytes {
                if b == b'"' {
                    out.push(b'"');
                }
                out.push(b);
            }
            out.push(b'"');
        } else {
            out.extend_from_slice(bytes);
        }
    }

    /// The serializer of one row: a struct whose fields are [`Value`]s.
    struct Record<'a> {
        out: &'a mut Vec<u8>,
        fields: usize,
        names: Option<&'a mut Vec<&'static str>>,
    }

    impl ser::SerializeStruct for &mut Record<'_> {
        type Ok = ();
        type Error = Unsupported;

        fn serialize_field<T: ?Sized + Serialize>(
            &mut self,
            key: &'static str,
            value: &T,
        ) -> Result<(), Unsupported> {
            if self.fields > 0 {
                self.out.push(b',');
            }
            value.serialize(Value { out: self.out })?;
            self.fields += 1;
            if let Some(names) = self.names.as_deref_mut() {
                names.push(key);
            }
            Ok(())
        }

        fn end(self) -> Result<(), Unsupported> {
            Ok(())
        }
    }

    /// Everything but a struct is not a row of plain fields.
    macro_rules! unsupported {
        ($($f:ident($($t:ty),*)),* $(,)?) => {
            $(fn $f(self, $(_: $t),*) -> Result<Self::Ok, Unsupported> {
                Err(Unsupported)
            })*
        };
    }

    impl Serializer for &mut Record<'_> {
        type Ok = ();
        type Error = Unsupported;
        type SerializeSeq = Impossible<(), Unsupported>;
        type SerializeTuple = Impossible<(), Unsupported>;
        type SerializeTupleStruct = Impossible<(), Unsupported>;
        type SerializeTupleVariant = Impossible<(), Unsupported>;
        type SerializeMap = Impossible<(), Unsupported>;
        type SerializeStruct = Self;
        type SerializeStructVariant = Impossible<(), Unsupported>;

        unsupported!(
            serialize_bool(bool),
            serialize_i8(i8),
            serialize_i16(i16),
            serialize_i32(i32),
            serialize_i64(i64),
            serialize_u8(u8),
            serialize_u16(u16),
            serialize_u32(u32),
            serialize_u64(u64),
            serialize_f32(f32),
            serialize_f64(f64),
            serialize_char(char),
            serialize_str(&str),
            serialize_bytes(&[u8]),
            serialize_none(),
            serialize_unit(),
            serialize_unit_struct(&'static str),
            serialize_unit_variant(&'static str, u32, &'static str),
        );

        fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<(), Unsupported> {
            Err(Unsupported)
        }
        fn serialize_newtype_struct<T: ?Sized + Serialize>(
            self,
            _: &'static str,
            _: &T,
        ) -> Result<(), Unsupported> {
            Err(Unsupported)
        }
        fn serialize_newtype_variant<T: ?Sized + Serialize>(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: &T,
        ) -> Result<(), Unsupported> {
            Err(Unsupported)
        }
        fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_tuple_struct(
            self,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleStruct, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_tuple_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleVariant, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_struct(
            self,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeStruct, Unsupported> {
            Ok(self)
        }
        fn serialize_struct_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeStructVariant, Unsupported> {
            Err(Unsupported)
        }
    }

    /// The serializer of one field's value, written as the `csv` crate writes it (its
    /// `SeRecord`): booleans as `true`/`false`, integers in decimal, floats by `ryu`, `None` and
    /// `()` empty, a unit struct or variant by its name, newtypes and `Some` as their value.
    struct Value<'a> {
        out: &'a mut Vec<u8>,
    }

    impl Value<'_> {
        fn int(self, v: impl std::fmt::Display) -> Result<(), Unsupported> {
            use std::io::Write;
            write!(self.out, "{v}").map_err(|_| Unsupported)
        }
    }

    impl Serializer for Value<'_> {
        type Ok = ();
        type Error = Unsupported;
        type SerializeSeq = Impossible<(), Unsupported>;
        type SerializeTuple = Impossible<(), Unsupported>;
        type SerializeTupleStruct = Impossible<(), Unsupported>;
        type SerializeTupleVariant = Impossible<(), Unsupported>;
        type SerializeMap = Impossible<(), Unsupported>;
        type SerializeStruct = Impossible<(), Unsupported>;
        type SerializeStructVariant = Impossible<(), Unsupported>;

        fn serialize_bool(self, v: bool) -> Result<(), Unsupported> {
            self.out
                .extend_from_slice(if v { b"true".as_slice() } else { b"false" });
            Ok(())
        }
        fn serialize_i8(self, v: i8) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_i16(self, v: i16) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_i32(self, v: i32) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_i64(self, v: i64) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_i128(self, v: i128) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_u8(self, v: u8) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_u16(self, v: u16) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_u32(self, v: u32) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_u64(self, v: u64) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_u128(self, v: u128) -> Result<(), Unsupported> {
            self.int(v)
        }
        fn serialize_f32(self, v: f32) -> Result<(), Unsupported> {
            self.out
                .extend_from_slice(ryu::Buffer::new().format(v).as_bytes());
            Ok(())
        }
        fn serialize_f64(self, v: f64) -> Result<(), Unsupported> {
            self.out
                .extend_from_slice(ryu::Buffer::new().format(v).as_bytes());
            Ok(())
        }
        fn serialize_char(self, v: char) -> Result<(), Unsupported> {
            field(v.encode_utf8(&mut [0; 4]).as_bytes(), self.out);
            Ok(())
        }
        fn serialize_str(self, v: &str) -> Result<(), Unsupported> {
            field(v.as_bytes(), self.out);
            Ok(())
        }
        fn serialize_bytes(self, v: &[u8]) -> Result<(), Unsupported> {
            field(v, self.out);
            Ok(())
        }
        fn serialize_none(self) -> Result<(), Unsupported> {
            Ok(())
        }
        fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> Result<(), Unsupported> {
            v.serialize(self)
        }
        fn serialize_unit(self) -> Result<(), Unsupported> {
            Ok(())
        }
        fn serialize_unit_struct(self, name: &'static str) -> Result<(), Unsupported> {
            field(name.as_bytes(), self.out);
            Ok(())
        }
        fn serialize_unit_variant(
            self,
            _: &'static str,
            _: u32,
            variant: &'static str,
        ) -> Result<(), Unsupported> {
            field(variant.as_bytes(), self.out);
            Ok(())
        }
        fn serialize_newtype_struct<T: ?Sized + Serialize>(
            self,
            _: &'static str,
            v: &T,
        ) -> Result<(), Unsupported> {
            v.serialize(self)
        }
        fn serialize_newtype_variant<T: ?Sized + Serialize>(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            v: &T,
        ) -> Result<(), Unsupported> {
            v.serialize(self)
        }
        fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_tuple_struct(
            self,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleStruct, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_tuple_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleVariant, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_struct(
            self,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeStruct, Unsupported> {
            Err(Unsupported)
        }
        fn serialize_struct_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeStructVariant, Unsupported> {
            Err(Unsupported)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use serde::Serialize;

    #[derive(Debug, Clone, Copy, Serialize)]
    enum Kind {
        Paper,
        #[serde(rename = "desk,edge")]
        Desk,
    }

    /// Every kind of plain field a row can hold.
    #[derive(Debug, Clone, Serialize)]
    struct Plain {
        t: f64,
        small: f32,
        maybe: Option<f64>,
        text: String,
        flag: bool,
        count: u64,
        offset: i64,
        letter: char,
        kind: Kind,
        none: Option<String>,
        unit: (),
    }

    /// Floats of every class: any bit pattern (NaNs, infinities, subnormals, ±0, both ends of
    /// the exponent range) and the magnitudes a trajectory holds.
    fn any_f64() -> impl Strategy<Value = f64> {
        prop_oneof![
            any::<u64>().prop_map(f64::from_bits),
            -1e3..1e3f64,
            (-1.0..1.0f64, -330..310i32).prop_map(|(m, e)| m * 10f64.powi(e)),
            prop::sample::select(vec![
                0.0,
                -0.0,
                f64::MIN_POSITIVE,
                f64::MIN_POSITIVE / 3.0,
                5e-324,
                -5e-324,
                f64::MAX,
                f64::MIN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NAN,
                1e-5,
                1e-6,
                1e16,
                1e17,
                9_007_199_254_740_993.0,
                0.1,
                1.0 / 3.0,
            ]),
        ]
    }

    fn plain() -> impl Strategy<Value = Plain> {
        (
            (any_f64(), any::<u32>(), prop::option::of(any_f64())),
            "[a-z ,\"\r\n\u{e9}]{0,6}",
            (any::<bool>(), any::<u64>(), any::<i64>(), any::<char>()),
            any::<bool>(),
        )
            .prop_map(
                |((t, small, maybe), text, (flag, count, offset, letter), paper)| Plain {
                    t,
                    small: f32::from_bits(small),
                    maybe,
                    text,
                    flag,
                    count,
                    offset,
                    letter,
                    kind: if paper { Kind::Paper } else { Kind::Desk },
                    none: None,
                    unit: (),
                },
            )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// The plain-row writer writes rows of plain fields (and does not leave them to the
        /// crate), byte for byte as the `csv` crate does.
        #[test]
        fn plain_rows_are_the_csv_crates_bytes(rows in prop::collection::vec(plain(), 0..6)) {
            let fast = plain::rows(&rows);
            prop_assert!(fast.is_some());
            prop_assert_eq!(fast.unwrap(), csv_crate_bytes(&rows).unwrap());
        }

        /// Every f64 bit pattern comes out as the `csv` crate's text for it.
        #[test]
        fn every_float_is_the_csv_crates_text(bits in any::<u64>(), other in any_f64()) {
            #[derive(Serialize)]
            struct Two {
                a: f64,
                b: f64,
            }
            let rows = [Two { a: f64::from_bits(bits), b: other }];
            prop_assert_eq!(csv_bytes(&rows).unwrap(), csv_crate_bytes(&rows).unwrap());
        }
    }

    #[test]
    fn rows_the_plain_writer_does_not_write_are_the_crates_bytes_or_its_error() {
        // A nested field, a lone field (an empty one is written `""`), a row that is not a
        // struct, rows of unequal lengths, no rows.
        #[derive(Serialize)]
        struct Nested {
            a: f64,
            b: (f64, f64),
        }
        #[derive(Serialize)]
        struct Lone {
            a: String,
        }
        #[derive(Serialize)]
        struct Ragged {
            a: f64,
            #[serde(skip_serializing_if = "Option::is_none")]
            b: Option<f64>,
            c: f64,
        }
        fn same<R: Serialize>(rows: &[R]) -> Result<Vec<u8>, String> {
            let fast = csv_bytes(rows).map_err(|e| e.to_string());
            assert_eq!(fast, csv_crate_bytes(rows).map_err(|e| e.to_string()));
            fast
        }
        let nested = [Nested {
            a: 1.0,
            b: (2.0, 3.0),
        }];
        assert!(plain::rows(&nested).is_none());
        same(&nested).unwrap_err();
        let lone = [Lone { a: String::new() }, Lone { a: "x".into() }];
        assert!(plain::rows(&lone).is_none());
        assert!(same(&lone).unwrap().starts_with(b"a\n\"\"\n"));
        let tuples = [(1.0, 2.0), (3.0, 4.5)];
        assert!(plain::rows(&tuples).is_none());
        same(&tuples).unwrap();
        let ragged = [
            Ragged {
                a: 1.0,
                b: Some(2.0),
                c: 3.0,
            },
            Ragged {
                a: 1.0,
                b: None,
                c: 3.0,
            },
        ];
        assert!(plain::rows(&ragged).is_none());
        let e = same(&ragged).unwrap_err();
        assert!(e.contains("serialising CSV rows"), "{e}");
        assert_eq!(csv_bytes::<Plain>(&[]).unwrap(), b"");
    }

    #[test]
    fn a_target_that_is_not_a_regular_file_is_refused_and_left_alone() {
        let d = tempfile::tempdir().unwrap();
        let folder = d.path().join("a_folder.csv");
        std::fs::create_dir(&folder).unwrap();
        let e = write_atomically(&folder, b"x").unwrap_err();
        assert!(matches!(e, FileError::NotARegularFile { .. }), "{e}");
        assert!(folder.is_dir());
        assert!(!partial_path(&folder).exists());
        #[cfg(unix)]
        {
            let e = write_atomically(Path::new("/dev/null"), b"x").unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        // A regular file is replaced whole.
        let f = d.path().join("f.csv");
        write_atomically(&f, b"old").unwrap();
        write_atomically(&f, b"new").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"new");
    }

    #[test]
    fn an_output_on_or_around_an_input_is_refused_and_one_beside_it_is_not() {
        let d = tempfile::tempdir().unwrap();
        let input = d.path().join("scenario.toml");
        std::fs::write(&input, "x").unwrap();
        let folder = d.path().join("baseline");
        std::fs::create_dir_all(folder.join("level_a")).unwrap();
        // The same file, spelled two ways.
        let other_spelling = d.path().join("sub/../scenario.toml");
        std::fs::create_dir_all(d.path().join("sub")).unwrap();
        let e = refuse_overwriting_inputs("--out", &other_spelling, &[("the scenario", &input)])
            .unwrap_err();
        assert!(
            e.to_string().contains("the same place as the scenario"),
            "{e}"
        );
        // Inside an input folder, even where nothing exists yet.
        let e = refuse_overwriting_inputs(
            "--out",
            &folder.join("level_a/new"),
            &[("the baseline folder", &folder)],
        )
        .unwrap_err();
        assert!(e.to_string().contains("inside the baseline folder"), "{e}");
        // Beside it, or a folder holding it: fine.
        refuse_overwriting_inputs("--out", d.path(), &[("the baseline folder", &folder)]).unwrap();
        refuse_overwriting_inputs(
            "--out",
            &d.path().join("out.csv"),
            &[("the scenario", &input), ("the baseline folder", &folder)],
        )
        .unwrap();
        refuse_overwriting_inputs(
            "--out",
            &d.path().join("check"),
            &[("the baseline folder", &folder)],
        )
        .unwrap();
    }

    #[test]
    fn an_uncommitted_file_leaves_the_target_as_it_was() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("t.csv");
        write_atomically(&f, b"kept").unwrap();
        {
            let mut a = AtomicFile::create(&f).unwrap();
            a.write_all(b"half").unwrap();
        }
        assert_eq!(std::fs::read(&f).unwrap(), b"kept");
        assert!(!partial_path(&f).exists());
    }
}
