//! TOML helpers: turn `toml` errors and spans into `IoError::Toml` with
//! 1-based line and column.

use std::ops::Range;

use crate::error::IoError;
use crate::input::line_col;

/// An `IoError::Toml` at byte span `span` of `text`.
pub(crate) fn at(
    name: &str,
    text: &str,
    span: Option<Range<usize>>,
    message: impl Into<String>,
) -> IoError {
    let (line, col) = span.map_or((1, 1), |s| line_col(text, s.start));
    IoError::Toml {
        file: name.into(),
        line,
        col,
        message: message.into(),
    }
}

/// Convert a deserialisation error, adding a fix hint.
pub(crate) fn de_error(name: &str, text: &str, e: &toml::de::Error, hint: &str) -> IoError {
    let msg = e.message().trim().trim_end_matches('.').to_string();
    at(name, text, e.span(), format!("{msg}. Fix: {hint}"))
}

/// Format an f64 so that TOML reads it back as the same float.
pub(crate) fn float(v: f64) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else if v.is_nan() {
        "nan".into()
    } else if v > 0.0 {
        "inf".into()
    } else {
        "-inf".into()
    }
}

/// `[a, b, c]` of floats.
pub(crate) fn array(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| float(*x)).collect();
    format!("[{}]", parts.join(", "))
}
