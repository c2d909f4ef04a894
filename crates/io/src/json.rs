//! JSON output (reports, summaries): pretty-printed, written atomically.

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use crate::atomic::write_atomic;
use crate::error::IoError;

/// Write `value` as pretty JSON followed by a newline.
pub fn write_json(mut w: impl Write, value: &impl Serialize) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut w, value)?;
    w.write_all(b"\n")?;
    w.flush()
}

/// Write `value` as pretty JSON to `path`, atomically.
pub fn write_json_file(path: impl AsRef<Path>, value: &impl Serialize) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_json(w, value))
}
