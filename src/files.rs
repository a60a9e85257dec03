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

/// Serialises rows as CSV with a header, columns in the struct's field order.
pub fn csv_bytes<R: serde::Serialize>(rows: &[R]) -> Result<Vec<u8>, FileError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| FileError::Csv(e.to_string()))?;
    }
    w.into_inner().map_err(|e| FileError::Csv(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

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
