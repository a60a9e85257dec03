//! The journal of a running batch (`trials.journal.csv`): the batch's identity, the table header,
//! then one line per finished trial in the order trials finished, each flushed as it is written.
//!
//! Every line is framed as `<length> <checksum> <payload>`: the payload's length in bytes and its
//! FNV-1a 64 fingerprint (16 hex digits). A reader keeps the lines up to the first one that does not
//! verify — a line torn by a kill, or anything after it — and a resumed batch cuts the file back to
//! that point before it appends, so a torn tail never joins a later line.
//!
//! Not here: the rows' columns (`table`), deciding which trials to run (`run_batch`).

use std::io::{Read, Seek, Write};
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
    let (spans, keep) = verified_spans(bytes);
    (
        spans
            .into_iter()
            .map(|(at, len)| &bytes[at..at + len])
            .collect(),
        keep,
    )
}

/// Where the payloads of the lines that verify are (byte offset and length), from the start, and
/// the byte length they span.
pub(crate) fn verified_spans(bytes: &[u8]) -> (Vec<(usize, usize)>, usize) {
    let mut spans = Vec::new();
    let mut at = 0;
    while let Some((payload, next)) = next_frame(bytes, at) {
        // The payload ends the frame, before its newline.
        spans.push((next - 1 - payload.len(), payload.len()));
        at = next;
    }
    (spans, at)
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
    /// The file's length (bytes): where the next line starts.
    len: u64,
}

impl Journal {
    /// Starts a new journal at `path` with its first lines (identity and header).
    pub(crate) fn create(path: &Path, head: &[Vec<u8>]) -> std::io::Result<Self> {
        let mut file = std::fs::File::create(path)?;
        let mut len = 0;
        for p in head {
            let line = frame(p);
            file.write_all(&line)?;
            len += line.len() as u64;
        }
        file.flush()?;
        Ok(Self { file, len })
    }

    /// Opens an existing journal for appending after its first `keep` bytes (its verified lines),
    /// cutting off whatever follows them.
    pub(crate) fn reopen(path: &Path, keep: usize) -> std::io::Result<Self> {
        let mut file = std::fs::OpenOptions::new().write(true).open(path)?;
        file.set_len(keep as u64)?;
        let len = file.seek(std::io::SeekFrom::End(0))?;
        Ok(Self { file, len })
    }

    /// Appends one line and flushes it to the file; returns the byte offset of its payload.
    pub(crate) fn append(&mut self, payload: &[u8]) -> std::io::Result<u64> {
        let line = frame(payload);
        self.file.write_all(&line)?;
        self.file.flush()?;
        let start = self.len + (line.len() - payload.len() - 1) as u64;
        self.len += line.len() as u64;
        Ok(start)
    }
}

/// Reads payloads back from a journal by where they are (a reused buffer, one payload at a time).
pub(crate) struct Reader {
    file: std::fs::File,
    buffer: Vec<u8>,
}

impl Reader {
    /// Opens the journal at `path` for reading.
    pub(crate) fn open(path: &Path) -> std::io::Result<Self> {
        Ok(Self {
            file: std::fs::File::open(path)?,
            buffer: Vec::new(),
        })
    }

    /// The `len` bytes at `offset`.
    pub(crate) fn payload(&mut self, offset: u64, len: usize) -> std::io::Result<&[u8]> {
        self.file.seek(std::io::SeekFrom::Start(offset))?;
        self.buffer.resize(len, 0);
        self.file.read_exact(&mut self.buffer)?;
        Ok(&self.buffer)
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
    fn appended_payloads_are_read_back_where_append_and_the_spans_say() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("j");
        let mut j = Journal::create(&p, &[b"head".to_vec(), b"a,b".to_vec()]).unwrap();
        let rows: [&[u8]; 3] = [b"1,x\n", b"22,\"y\nz\"\n", b""];
        let at: Vec<u64> = rows.iter().map(|r| j.append(r).unwrap()).collect();
        drop(j);
        // Reopened after its verified lines, the next payload's offset continues the file.
        let bytes = std::fs::read(&p).unwrap();
        let (spans, keep) = verified_spans(&bytes);
        let mut j = Journal::reopen(&p, keep).unwrap();
        let last = j.append(b"3,w\n").unwrap();
        drop(j);
        let mut r = Reader::open(&p).unwrap();
        for (row, (offset, span)) in rows.iter().zip(at.iter().zip(&spans[2..])) {
            assert_eq!(*offset as usize, span.0);
            assert_eq!(r.payload(*offset, row.len()).unwrap(), *row);
        }
        assert_eq!(r.payload(last, 4).unwrap(), b"3,w\n");
        assert_eq!(r.payload(spans[0].0 as u64, spans[0].1).unwrap(), b"head");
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
