//! The journal of a running batch (`trials.journal.csv`): the batch's identity, the table header,
//! then one line per finished trial in the order trials finished, each flushed as it is written.
//!
//! Every line is framed as `<length> <checksum> <payload>`: the payload's length in bytes and its
//! FNV-1a 64 fingerprint (16 hex digits). A reader keeps the lines up to the first one that does not
//! verify — a line torn by a kill, or anything after it — and a resumed batch cuts the file back to
//! that point before it appends, so a torn tail never joins a later line.
//!
//! Not here: the rows' columns (`table`), deciding which trials to run (`run_batch`).

use std::io::{Seek, Write};
use std::path::Path;

use super::fingerprint;

/// One framed line: `<length> <checksum> <payload>\n`.
pub fn frame(payload: &[u8]) -> Vec<u8> {
    let mut line = format!("{} {:016x} ", payload.len(), fingerprint(payload)).into_bytes();
    line.extend_from_slice(payload);
    line.push(b'\n');
    line
}

/// The payloads of the lines that verify, from the start, and the byte length they span.
pub(crate) fn verified_lines(bytes: &[u8]) -> (Vec<&[u8]>, usize) {
    let mut lines = Vec::new();
    let mut at = 0;
    while let Some((payload, next)) = next_frame(bytes, at) {
        lines.push(payload);
        at = next;
    }
    (lines, at)
}

/// The frame starting at `at`: its payload and where the next frame starts.
fn next_frame(bytes: &[u8], at: usize) -> Option<(&[u8], usize)> {
    let rest = bytes.get(at..)?;
    let sp1 = rest.iter().take(21).position(|b| *b == b' ')?;
    let len: usize = std::str::from_utf8(&rest[..sp1]).ok()?.parse().ok()?;
    let sum_text = rest.get(sp1 + 1..sp1 + 17)?;
    let sum = u64::from_str_radix(std::str::from_utf8(sum_text).ok()?, 16).ok()?;
    if rest.get(sp1 + 17) != Some(&b' ') {
        return None;
    }
    let start = sp1 + 18;
    let payload = rest.get(start..start.checked_add(len)?)?;
    if rest.get(start + len) != Some(&b'\n') || fingerprint(payload) != sum {
        return None;
    }
    Some((payload, at + start + len + 1))
}

/// An open journal, appended to as trials finish.
pub(crate) struct Journal {
    file: std::fs::File,
}

impl Journal {
    /// Starts a new journal at `path` with its first lines (identity and header).
    pub(crate) fn create(path: &Path, head: &[Vec<u8>]) -> std::io::Result<Self> {
        let mut file = std::fs::File::create(path)?;
        for p in head {
            file.write_all(&frame(p))?;
        }
        file.flush()?;
        Ok(Self { file })
    }

    /// Opens an existing journal for appending after its first `keep` bytes (its verified lines),
    /// cutting off whatever follows them.
    pub(crate) fn reopen(path: &Path, keep: usize) -> std::io::Result<Self> {
        let mut file = std::fs::OpenOptions::new().write(true).open(path)?;
        file.set_len(keep as u64)?;
        file.seek(std::io::SeekFrom::End(0))?;
        Ok(Self { file })
    }

    /// Appends one line and flushes it to the file.
    pub(crate) fn append(&mut self, payload: &[u8]) -> std::io::Result<()> {
        self.file.write_all(&frame(payload))?;
        self.file.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_torn_or_altered_line_ends_what_is_kept() {
        let mut bytes = Vec::new();
        for p in [&b"batch x"[..], b"a,b,c", b"1,\"two\nlines\",3"] {
            bytes.extend(frame(p));
        }
        let whole = bytes.len();
        let (lines, len) = verified_lines(&bytes);
        assert_eq!(lines.len(), 3);
        assert_eq!(len, whole);
        assert_eq!(lines[2], b"1,\"two\nlines\",3");
        // Torn anywhere in the last line: the first two lines are kept.
        let second_end = frame(b"batch x").len() + frame(b"a,b,c").len();
        for cut in second_end..whole {
            let (lines, len) = verified_lines(&bytes[..cut]);
            assert_eq!((lines.len(), len), (2, second_end), "cut at {cut}");
        }
        // One byte changed in the middle line: only the first line verifies.
        let mut altered = bytes.clone();
        altered[frame(b"batch x").len() + 22] ^= 0x20;
        assert_eq!(verified_lines(&altered).0.len(), 1);
    }

    #[test]
    fn reopening_cuts_the_torn_tail_before_appending() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("j");
        let mut j = Journal::create(&p, &[b"head".to_vec()]).unwrap();
        j.append(b"row 1").unwrap();
        drop(j);
        let mut bytes = std::fs::read(&p).unwrap();
        let good = bytes.len();
        bytes.extend_from_slice(&frame(b"row 2")[..7]);
        std::fs::write(&p, &bytes).unwrap();
        let (_, keep) = verified_lines(&bytes);
        assert_eq!(keep, good);
        let mut j = Journal::reopen(&p, keep).unwrap();
        j.append(b"row 3").unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let (lines, _) = verified_lines(&bytes);
        assert_eq!(lines, vec![&b"head"[..], b"row 1", b"row 3"]);
    }
}
