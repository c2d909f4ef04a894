//! Streaming text input: a file or reader, plain or gzip-compressed, handed
//! to the CSV splitter a few whole lines at a time ([`Feed`]), so a reader
//! holds about one chunk of text whatever the file's size.
//!
//! Gzip is recognised by its magic bytes (`1f 8b`), whatever the name; a
//! name ending in `.gz` without them is an error. Concatenated members
//! (`cat a.gz b.gz`, pigz, bgzip) are read as one stream. A stream that
//! ends early or fails its checksum is an error naming the file and the
//! line where the data stops ([`IoError::Compressed`]), never a short log.

use std::io::Read;
use std::path::Path;

use crate::error::IoError;
use crate::input::BOM;

/// How a stream's bytes are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    /// Plain text.
    None,
    /// Gzip (RFC 1952), one or more members.
    Gzip,
}

/// The gzip magic bytes.
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// Bytes read from the source per refill.
pub(crate) const CHUNK: usize = 256 * 1024;

/// The longest line a text reader takes, bytes: a reads.csv line is about
/// 100 bytes, so a longer one is not a line of a table (a binary file, a
/// file whose line breaks were lost); refusing it bounds memory.
pub const MAX_LINE_BYTES: usize = 4 * 1024 * 1024;

/// Whether `name` says the file is gzip-compressed (ends in `.gz`, any case).
pub fn is_gz_name(name: &str) -> bool {
    name.len() >= 3
        && name.is_char_boundary(name.len() - 3)
        && name[name.len() - 3..].eq_ignore_ascii_case(".gz")
}

/// `r` with its compression recognised: the first bytes are looked at
/// (and put back); gzip is decompressed on the fly. `name` (for messages
/// and the `.gz` check) is the file's name as shown.
pub(crate) fn open_stream<'a>(
    mut r: impl Read + 'a,
    name: &str,
) -> Result<(Box<dyn Read + 'a>, Compression), IoError> {
    let mut head = [0u8; 2];
    let mut got = 0;
    while got < head.len() {
        match r.read(&mut head[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(IoError::io(name, "read", e)),
        }
    }
    let head_reader = std::io::Cursor::new(head[..got].to_vec()).chain(r);
    if got == 2 && head == GZIP_MAGIC {
        let gz = flate2::read::MultiGzDecoder::new(std::io::BufReader::with_capacity(
            64 * 1024,
            head_reader,
        ));
        return Ok((Box::new(gz), Compression::Gzip));
    }
    if is_gz_name(name) && got > 0 {
        return Err(IoError::Bad {
            file: name.into(),
            line: 1,
            col: 1,
            column: None,
            message:
                "the name ends in .gz but the file does not start with the gzip magic bytes 1f 8b"
                    .into(),
            hint: Some(
                "compress it with gzip, or drop .gz from the name if it is plain text".into(),
            ),
        });
    }
    Ok((Box::new(head_reader), Compression::None))
}

/// Open `path` for reading, with the checks every reader makes: missing →
/// `NotFound`, a directory → `IsDirectory`. (For a caller that wraps the
/// file, e.g. to count its bytes, before passing it to a reader.)
pub fn open_checked(path: &Path) -> Result<std::fs::File, IoError> {
    let shown = path.display().to_string();
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => return Err(IoError::IsDirectory { file: shown }),
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(IoError::NotFound { file: shown });
        }
        Err(e) => return Err(IoError::io(shown, "open", e)),
    }
    std::fs::File::open(path).map_err(|e| IoError::io(shown, "open", e))
}

/// Open `path` for streaming ([`open_checked`]), compression recognised as
/// [`open_stream`] does.
pub(crate) fn open_file(path: &Path) -> Result<(Box<dyn Read>, Compression), IoError> {
    let f = open_checked(path)?;
    open_stream(f, &path.display().to_string())
}

/// Text from a byte stream, whole lines at a time, checked as UTF-8.
pub(crate) struct Feed<'a> {
    src: Box<dyn Read + 'a>,
    name: String,
    compression: Compression,
    /// Bytes read but not handed out yet (a partial line).
    pending: Vec<u8>,
    /// The source is exhausted.
    eof: bool,
    /// Everything has been handed out.
    done: bool,
    chunk: usize,
    /// The longest line handed out ([`MAX_LINE_BYTES`]).
    max_line: usize,
}

impl<'a> Feed<'a> {
    /// A feed over `src` (already decompressed), `name` for messages.
    pub(crate) fn new(src: Box<dyn Read + 'a>, name: &str, compression: Compression) -> Self {
        Feed {
            src,
            name: name.to_string(),
            compression,
            pending: Vec::new(),
            eof: false,
            done: false,
            chunk: CHUNK,
            max_line: MAX_LINE_BYTES,
        }
    }

    /// The same feed refusing lines longer than `max` bytes (tests).
    #[cfg(test)]
    pub(crate) fn with_max_line(mut self, max: usize) -> Self {
        self.max_line = max.max(1);
        self
    }

    /// The longest line this feed hands out, bytes.
    pub(crate) fn max_line(&self) -> usize {
        self.max_line
    }

    /// The same feed reading `chunk` bytes at a time (tests use tiny ones).
    #[cfg(test)]
    pub(crate) fn with_chunk(mut self, chunk: usize) -> Self {
        self.chunk = chunk.max(1);
        self
    }

    /// Whether every byte has been handed out.
    pub(crate) fn at_end(&self) -> bool {
        self.done
    }

    /// Read one chunk into `pending`; sets `eof` at the end. `lines_before`:
    /// the line breaks before `pending` (for the error's line).
    fn read_chunk(&mut self, lines_before: usize) -> Result<(), IoError> {
        let old = self.pending.len();
        self.pending.resize(old + self.chunk, 0);
        loop {
            match self.src.read(&mut self.pending[old..]) {
                Ok(k) => {
                    self.pending.truncate(old + k);
                    if k == 0 {
                        self.eof = true;
                    }
                    return Ok(());
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.pending.truncate(old);
                    return Err(self.read_error(e, lines_before));
                }
            }
        }
    }

    /// The error for a failed read, at the line where the data stops.
    fn read_error(&self, e: std::io::Error, lines_before: usize) -> IoError {
        let complete = lines_before + newlines(&self.pending);
        match self.compression {
            Compression::Gzip => IoError::Compressed {
                file: self.name.clone(),
                line: complete + 1,
                message: format!(
                    "the gzip data is cut short or corrupt here, after {complete} complete line(s) ({e})"
                ),
                hint: format!(
                    "the file is incomplete or damaged (an interrupted copy, download or export?): copy or export it again; `gzip -t {}` tests a gz file",
                    self.name
                ),
            },
            Compression::None => IoError::io(self.name.clone(), "read", e),
        }
    }

    /// Start: strip a byte-order mark and check the input is not blank
    /// (`Empty`), then hand out the first lines into `text`.
    pub(crate) fn start(&mut self, text: &mut String) -> Result<(), IoError> {
        loop {
            if self.pending.len() >= BOM.len() || self.eof {
                break;
            }
            self.read_chunk(0)?;
        }
        if self.pending.starts_with(BOM) {
            self.pending.drain(..BOM.len());
        }
        // Blank (whitespace only, as text) → Empty; read until a character
        // that is not whitespace, an invalid byte, or the end.
        loop {
            let blank_so_far = match std::str::from_utf8(&self.pending) {
                Ok(s) => s.trim_start().is_empty(),
                Err(e) => {
                    e.error_len().is_none()
                        && std::str::from_utf8(&self.pending[..e.valid_up_to()])
                            .is_ok_and(|s| s.trim_start().is_empty())
                }
            };
            if !blank_so_far {
                break;
            }
            if self.eof {
                if std::str::from_utf8(&self.pending).is_ok() {
                    return Err(IoError::Empty {
                        file: self.name.clone(),
                    });
                }
                break;
            }
            self.read_chunk(0)?;
        }
        self.fill(text, 1)?;
        if text.starts_with('\u{feff}') {
            text.drain(..'\u{feff}'.len_utf8());
        }
        Ok(())
    }

    /// Append the next whole lines to `text` (at least one, or the rest of
    /// the input at its end); nothing once everything is handed out.
    /// `text_line`: the 1-based line `text` starts on (for errors; line
    /// breaks are only counted when there is one).
    pub(crate) fn fill(&mut self, text: &mut String, text_line: usize) -> Result<(), IoError> {
        if self.done {
            return Ok(());
        }
        let lines_before = || text_line - 1 + newlines(text.as_bytes());
        let mut searched = 0;
        loop {
            if let Some(i) = self.pending[searched..]
                .iter()
                .rposition(|&c| c == b'\n')
                .map(|i| i + searched)
            {
                let before = lines_before();
                return self.hand_out(i + 1, text, before);
            }
            if self.eof {
                let n = self.pending.len();
                self.done = true;
                let before = lines_before();
                return self.hand_out(n, text, before);
            }
            searched = self.pending.len();
            let before = lines_before();
            if searched > self.max_line {
                return Err(self.long_line(before + 1));
            }
            self.read_chunk(before)?;
        }
    }

    /// The error for a line longer than [`Feed::max_line`] (line `line`).
    fn long_line(&self, line: usize) -> IoError {
        long_line(&self.name, line, self.max_line)
    }

    /// Move `pending[..n]` to `text`, checked as UTF-8; `lines_before`:
    /// the line breaks before `pending`.
    fn hand_out(
        &mut self,
        n: usize,
        text: &mut String,
        lines_before: usize,
    ) -> Result<(), IoError> {
        let bytes = &self.pending[..n];
        match std::str::from_utf8(bytes) {
            Ok(s) => {
                text.push_str(s);
                self.pending.drain(..n);
                Ok(())
            }
            Err(e) => Err(IoError::NotUtf8 {
                file: self.name.clone(),
                line: lines_before + newlines(&bytes[..e.valid_up_to()]) + 1,
            }),
        }
    }
}

/// The error for a line (or a quoted field) of more than `max` bytes
/// starting on line `line` of `name`.
pub(crate) fn long_line(name: &str, line: usize, max: usize) -> IoError {
    IoError::Bad {
        file: name.into(),
        line,
        col: 1,
        column: None,
        message: format!(
            "this line is longer than {} MiB without a line break (a table line is about 100 bytes)",
            max / (1024 * 1024)
        ),
        hint: Some(
            "check that the file is the text table it should be (not a binary file, and its line breaks not lost), and that every quoted field is closed"
                .into(),
        ),
    }
}

/// Line breaks in `b`.
fn newlines(b: &[u8]) -> usize {
    b.iter().filter(|&&c| c == b'\n').count()
}
