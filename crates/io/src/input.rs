//! Opening input files and decoding text, with the checks every reader shares.

use std::io::Read;
use std::path::Path;

use crate::error::IoError;

/// The UTF-8 byte-order mark.
pub(crate) const BOM: &[u8] = b"\xEF\xBB\xBF";

/// Read a whole file: missing → `NotFound`, a directory → `IsDirectory`,
/// nothing but whitespace / BOM → `Empty`.
pub(crate) fn read_input(path: &Path) -> Result<Vec<u8>, IoError> {
    let shown = path.display().to_string();
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(IoError::NotFound { file: shown });
        }
        Err(e) => return Err(IoError::io(shown, "open", e)),
    };
    if meta.is_dir() {
        return Err(IoError::IsDirectory { file: shown });
    }
    let bytes = std::fs::read(path).map_err(|e| IoError::io(shown.clone(), "read", e))?;
    if is_blank(&bytes) {
        return Err(IoError::Empty { file: shown });
    }
    Ok(bytes)
}

/// Read everything from `r`.
pub(crate) fn read_all(mut r: impl Read, name: &str) -> Result<Vec<u8>, IoError> {
    let mut buf = Vec::new();
    r.read_to_end(&mut buf)
        .map_err(|e| IoError::io(name, "read", e))?;
    Ok(buf)
}

/// True when `bytes` holds nothing but an optional BOM and whitespace.
pub(crate) fn is_blank(bytes: &[u8]) -> bool {
    strip_bom(bytes).iter().all(|b| b.is_ascii_whitespace())
}

pub(crate) fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(BOM).unwrap_or(bytes)
}

/// Decode UTF-8 text after an optional BOM; blank input → `Empty`.
pub(crate) fn text<'a>(bytes: &'a [u8], name: &str) -> Result<&'a str, IoError> {
    let b = strip_bom(bytes);
    match std::str::from_utf8(b) {
        Ok(s) => {
            if s.trim().is_empty() {
                Err(IoError::Empty { file: name.into() })
            } else {
                Ok(s)
            }
        }
        Err(e) => {
            let line = b[..e.valid_up_to()].iter().filter(|&&c| c == b'\n').count() + 1;
            Err(IoError::NotUtf8 {
                file: name.into(),
                line,
            })
        }
    }
}

/// 1-based character column of byte `pos` on the line starting at byte `line_start`.
pub(crate) fn char_col(text: &str, line_start: usize, pos: usize) -> usize {
    text.get(line_start..pos)
        .map_or(1, |s| s.chars().count() + 1)
}

/// `(line, col)`, both 1-based, of byte offset `pos` in `text`.
pub(crate) fn line_col(text: &str, pos: usize) -> (usize, usize) {
    let pos = pos.min(text.len());
    let before = &text.as_bytes()[..pos];
    let line = before.iter().filter(|&&c| c == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&c| c == b'\n')
        .map_or(0, |i| i + 1);
    let mut p = pos;
    while p > line_start && !text.is_char_boundary(p) {
        p -= 1;
    }
    (line, char_col(text, line_start, p))
}

/// The entries of folder `dir` (paths), after checking that it exists and
/// is a folder.
pub(crate) fn list_dir(dir: &Path) -> Result<Vec<std::path::PathBuf>, IoError> {
    let shown = dir.display().to_string();
    check_dir(dir)?;
    Ok(std::fs::read_dir(dir)
        .map_err(|e| IoError::io(shown, "list", e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect())
}

/// Check that `dir` exists and is a folder.
pub(crate) fn check_dir(dir: &Path) -> Result<(), IoError> {
    let shown = dir.display().to_string();
    if !dir.exists() {
        return Err(IoError::NotFound { file: shown });
    }
    if !dir.is_dir() {
        return Err(IoError::NotADirectory { file: shown });
    }
    Ok(())
}
