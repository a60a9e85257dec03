//! Output rows and their writers. Writers turn rows into bytes; `write_atomically` is the one place
//! that puts a finished file on disk (write to a temporary file, then rename).
//!
//! Not here: running anything.

pub mod compare;
pub mod junit;
pub mod locus;
pub mod stats;
pub mod trajectory;

use std::io::Write;
use std::path::Path;

use anyhow::Context;

pub use trajectory::TrajectoryRow;

/// Writes `bytes` to `path` so that a reader never sees a half-written file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating directory '{}'", dir.display()))?;
    }
    let tmp = path.with_extension(format!(
        "{}.partial",
        path.extension().and_then(|e| e.to_str()).unwrap_or("out")
    ));
    {
        let mut f =
            std::fs::File::create(&tmp).with_context(|| format!("creating '{}'", tmp.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("writing '{}'", tmp.display()))?;
        f.sync_all().ok();
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming '{}' to '{}'", tmp.display(), path.display()))
}

/// Serialises rows as CSV with a header, columns in the struct's field order.
pub fn csv_bytes<R: serde::Serialize>(rows: &[R]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    w.into_inner()
        .map_err(|e| anyhow::anyhow!("flushing CSV: {e}"))
}
