//! frames: a folder of images with a `frames.csv` inside,
//! `time_s,file[,depth_file]`, file names relative to the folder.

use std::io::{Read as IoRead, Write};
use std::path::Path;

use tagtwin_core::Frame;

use crate::atomic::write_atomic;
use crate::csvx::{Table, push_cell};
use crate::error::IoError;
use crate::input::{read_all, read_input, text};

/// The name of the index file inside a frames folder.
pub const FRAMES_CSV: &str = "frames.csv";

/// Read the `frames.csv` of folder `dir`: the folder must exist and hold a
/// frames.csv. File names are returned as written (relative to `dir`).
pub fn read_frames_dir(dir: impl AsRef<Path>) -> Result<Vec<Frame>, IoError> {
    let dir = dir.as_ref();
    crate::input::check_dir(dir)?;
    let csv = dir.join(FRAMES_CSV);
    let name = csv.display().to_string();
    parse_frames(&read_input(&csv)?, &name)
}

/// Read frames.csv from `r`; `name` is used in error messages.
pub fn read_frames(r: impl IoRead, name: &str) -> Result<Vec<Frame>, IoError> {
    parse_frames(&read_all(r, name)?, name)
}

/// Parse frames.csv from bytes.
pub fn parse_frames(bytes: &[u8], name: &str) -> Result<Vec<Frame>, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c_t = t.require("time_s")?;
    let c_f = t.require("file")?;
    let c_d = t.find("depth_file");
    let mut out = Vec::new();
    while t.next_row()? {
        let time_s = t.f64_req_in(c_t, &crate::ranges::TIME_S)?;
        let file = t.cell(c_f);
        if file.is_empty() {
            return Err(t.bad(
                c_f,
                "empty image file name",
                "write the image's file name relative to the frames folder, e.g. 000123.png",
            ));
        }
        let depth_file = c_d
            .map(|i| t.cell(i))
            .filter(|s| !s.is_empty())
            .map(str::to_string);
        out.push(Frame {
            time_s,
            file: file.to_string(),
            depth_file,
        });
    }
    Ok(out)
}

/// Write frames.csv (with a `depth_file` column when any frame has one).
pub fn write_frames(mut w: impl Write, frames: &[Frame]) -> std::io::Result<()> {
    let depth = frames.iter().any(|f| f.depth_file.is_some());
    writeln!(
        w,
        "{}",
        if depth {
            "time_s,file,depth_file"
        } else {
            "time_s,file"
        }
    )?;
    for f in frames {
        let mut line = format!("{},", f.time_s);
        push_cell(&mut line, &f.file);
        if depth {
            line.push(',');
            push_cell(&mut line, f.depth_file.as_deref().unwrap_or(""));
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    w.flush()
}

/// Write `dir/frames.csv` atomically (the folder must exist).
pub fn write_frames_dir(dir: impl AsRef<Path>, frames: &[Frame]) -> Result<(), IoError> {
    write_atomic(&dir.as_ref().join(FRAMES_CSV), |w| write_frames(w, frames))
}

/// Write a frames.csv file atomically at `path`.
pub fn write_frames_file(path: impl AsRef<Path>, frames: &[Frame]) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_frames(w, frames))
}
