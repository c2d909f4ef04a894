//! The one error type of this crate: every variant names the file, and where
//! it makes sense the 1-based line and column, says what is wrong and how to
//! fix it.

use std::fmt::Write as _;

/// Everything that can go wrong reading or writing a tagtwin file.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The operating system refused an operation on the file.
    #[error(
        "{file}: could not {op}: {source}. Fix: check the path and its permissions, and that the disk is not full"
    )]
    Io {
        /// File name or path, as given.
        file: String,
        /// What was attempted, e.g. "read", "write", "rename".
        op: &'static str,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file does not exist.
    #[error(
        "{file}: no such file. Fix: check the path (a relative path starts at the current directory)"
    )]
    NotFound {
        /// File name or path.
        file: String,
    },
    /// A directory was given where a file is expected.
    #[error("{file}: is a directory, not a file. Fix: give the path of the file inside it")]
    IsDirectory {
        /// The path.
        file: String,
    },
    /// A file was given where a directory (folder) is expected.
    #[error("{file}: is not a directory. Fix: give the path of the folder that holds the files")]
    NotADirectory {
        /// The path.
        file: String,
    },
    /// The file has no content (zero bytes, or only whitespace / a byte-order mark).
    #[error(
        "{file}: the file is empty. Fix: write the header line and at least the data the format needs (see docs/FORMATS.md)"
    )]
    Empty {
        /// File name or path.
        file: String,
    },
    /// The bytes are not valid UTF-8 text.
    #[error(
        "{file}:{line}: the text is not valid UTF-8. Fix: save the file as UTF-8 (plain ASCII is fine)"
    )]
    NotUtf8 {
        /// File name or path.
        file: String,
        /// 1-based line of the first invalid byte.
        line: usize,
    },
    /// A bad value or malformed line.
    #[error("{}", fmt_bad(file, *line, *col, column.as_deref(), message, hint.as_deref()))]
    Bad {
        /// File name or path.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based character column where the offending cell starts.
        col: usize,
        /// Name of the column (or field) of that cell, when it has one.
        column: Option<String>,
        /// What is wrong.
        message: String,
        /// How to fix it.
        hint: Option<String>,
    },
    /// A required column is missing from the header (line 1).
    #[error(
        "{file}:1: missing required column '{column}' (the header has: {}). Fix: add a '{column}' column to the header line; names are case-sensitive",
        found_list(found)
    )]
    MissingColumn {
        /// File name or path.
        file: String,
        /// The missing column.
        column: String,
        /// The columns the header does have.
        found: Vec<String>,
    },
    /// A column name appears twice in the header.
    #[error(
        "{file}:{line}:{col}: column '{column}' appears twice in the header. Fix: rename or remove one of them"
    )]
    DuplicateColumn {
        /// File name or path.
        file: String,
        /// The repeated name.
        column: String,
        /// 1-based line of the header (1 unless blank lines precede it).
        line: usize,
        /// 1-based character column of the second occurrence.
        col: usize,
    },
    /// A compressed file whose data ends early or fails its checksum
    /// (a gz file cut short): nothing read from it is used.
    #[error("{file}:{line}: {message}. Fix: {hint}")]
    Compressed {
        /// File name or path.
        file: String,
        /// 1-based line where the data stops (the first line not read whole).
        line: usize,
        /// What is wrong, with the decompressor's reason.
        message: String,
        /// How to fix it.
        hint: String,
    },
    /// An image file that is not what is expected (not a PNG, a broken
    /// PNG, the wrong channel count or bit depth).
    #[error("{file}: {message}. Fix: {hint}")]
    Image {
        /// File name or path.
        file: String,
        /// What the file holds and what was expected.
        message: String,
        /// How to fix it.
        hint: String,
    },
    /// A TOML file that does not parse or does not fit the schema.
    #[error("{file}:{line}:{col}: {message}")]
    Toml {
        /// File name or path.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based character column.
        col: usize,
        /// What is wrong and how to fix it.
        message: String,
    },
}

fn found_list(found: &[String]) -> String {
    if found.is_empty() {
        "no columns".to_string()
    } else {
        found
            .iter()
            .map(|c| format!("'{c}'"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn fmt_bad(
    file: &str,
    line: usize,
    col: usize,
    column: Option<&str>,
    message: &str,
    hint: Option<&str>,
) -> String {
    let mut s = format!("{file}:{line}:{col}");
    if let Some(c) = column {
        let _ = write!(s, " (column '{c}')");
    }
    let _ = write!(s, ": {message}");
    if let Some(h) = hint {
        let _ = write!(s, ". Fix: {h}");
    }
    s
}

impl IoError {
    /// The 1-based `(line, col)` of the error, when it has a position.
    pub fn position(&self) -> Option<(usize, usize)> {
        match self {
            IoError::Bad { line, col, .. }
            | IoError::Toml { line, col, .. }
            | IoError::DuplicateColumn { line, col, .. } => Some((*line, *col)),
            IoError::MissingColumn { .. } => Some((1, 1)),
            IoError::NotUtf8 { line, .. } | IoError::Compressed { line, .. } => Some((*line, 1)),
            _ => None,
        }
    }

    pub(crate) fn io(file: impl Into<String>, op: &'static str, source: std::io::Error) -> Self {
        IoError::Io {
            file: file.into(),
            op,
            source,
        }
    }
}

/// Short for `Result<T, IoError>`.
pub type Result<T, E = IoError> = std::result::Result<T, E>;
