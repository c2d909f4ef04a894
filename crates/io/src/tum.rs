//! TUM trajectories: `timestamp tx ty tz qx qy qz qw` per line, whitespace
//! separated, `#` starting a comment; each line is `T_WD` at that time.
//!
//! Quaternions whose norm is within 1e-2 of 1 are normalised, others are an
//! error; timestamps must strictly increase, except that
//! [`RepeatedStamps::KeepFirst`] ([`read_tum_file_with`]) lets a line repeat
//! the previous line's timestamp (the public TUM RGB-D fr2/desk ground truth
//! does): the first pose of the timestamp is kept and every repeat is listed
//! in the [`TumQuirks`] returned, for the caller to warn about.

use std::io::{Read as IoRead, Write};
use std::path::Path;

use tagtwin_core::{Pose, Trajectory};

use crate::atomic::write_atomic;
use crate::error::IoError;
use crate::geom::{QUAT_HINT, pose, txyz, xyzw};
use crate::input::{char_col, read_all, read_input, text};
use crate::ranges;

const FIELDS: [&str; 8] = ["timestamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw"];

/// What a TUM reader does with a line whose timestamp equals the previous
/// line's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RepeatedStamps {
    /// An error, as for any timestamp that does not increase (the default).
    #[default]
    Reject,
    /// Keep the first pose of the timestamp, skip the repeats and list them
    /// in [`TumQuirks::repeated`]. evo pairs a pose with the first of equal
    /// nearest stamps (numpy's `argmin`), so when the repeats are in the
    /// trajectory searched (the one with more poses) this is its result.
    KeepFirst,
}

/// How a TUM file is read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TumReadOptions {
    /// Lines that repeat the previous line's timestamp.
    pub repeated: RepeatedStamps,
}

/// A line skipped because it repeats the previous line's timestamp.
#[derive(Clone, Debug, PartialEq)]
pub struct RepeatedStamp {
    /// Its line number (1-based).
    pub line: usize,
    /// The line whose pose was kept.
    pub kept_line: usize,
    /// The timestamp, seconds.
    pub time_s: f64,
}

/// What a lenient read let through ([`TumReadOptions`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TumQuirks {
    /// Lines skipped because they repeat the previous timestamp.
    pub repeated: Vec<RepeatedStamp>,
}

/// Read a TUM trajectory from `r`; `name` is used in error messages.
pub fn read_tum(r: impl IoRead, name: &str) -> Result<Trajectory, IoError> {
    parse_tum(&read_all(r, name)?, name)
}

/// Read a TUM trajectory file.
pub fn read_tum_file(path: impl AsRef<Path>) -> Result<Trajectory, IoError> {
    let path = path.as_ref();
    parse_tum(&read_input(path)?, &path.display().to_string())
}

/// Read a TUM trajectory file with `opts`; also returns what was let
/// through.
pub fn read_tum_file_with(
    path: impl AsRef<Path>,
    opts: &TumReadOptions,
) -> Result<(Trajectory, TumQuirks), IoError> {
    let path = path.as_ref();
    parse_tum_with(&read_input(path)?, &path.display().to_string(), opts)
}

/// Parse a TUM trajectory from bytes.
pub fn parse_tum(bytes: &[u8], name: &str) -> Result<Trajectory, IoError> {
    parse_tum_with(bytes, name, &TumReadOptions::default()).map(|(t, _)| t)
}

/// Parse a TUM trajectory from bytes with `opts`; also returns what was
/// let through.
pub fn parse_tum_with(
    bytes: &[u8],
    name: &str,
    opts: &TumReadOptions,
) -> Result<(Trajectory, TumQuirks), IoError> {
    let text = text(bytes, name)?;
    let mut quirks = TumQuirks::default();
    let mut times = Vec::new();
    let mut poses: Vec<Pose> = Vec::new();
    let mut prev: Option<(f64, usize)> = None;
    let mut line_start = 0usize;
    for (k, raw) in text.split('\n').enumerate() {
        let line_no = k + 1;
        let this_start = line_start;
        line_start += raw.len() + 1;
        let content = raw.split('#').next().unwrap_or("");
        let bad = |pos: usize, field: Option<usize>, message: String, hint: &str| IoError::Bad {
            file: name.into(),
            line: line_no,
            col: char_col(text, this_start, this_start + pos),
            column: field.map(|f| FIELDS[f].to_string()),
            message,
            hint: Some(hint.into()),
        };
        let mut tokens: Vec<(usize, &str)> = Vec::with_capacity(8);
        let cb = content.as_bytes();
        let mut i = 0;
        while i < cb.len() {
            if cb[i].is_ascii_whitespace() {
                i += 1;
                continue;
            }
            let s = i;
            while i < cb.len() && !cb[i].is_ascii_whitespace() {
                i += 1;
            }
            tokens.push((s, &content[s..i]));
        }
        if tokens.is_empty() {
            continue;
        }
        if tokens.len() != 8 {
            let pos = tokens.get(8).map_or(0, |t| t.0);
            return Err(bad(
                pos,
                None,
                format!(
                    "{} fields, but a TUM pose line has 8: timestamp tx ty tz qx qy qz qw",
                    tokens.len()
                ),
                "write one pose per line as 'timestamp tx ty tz qx qy qz qw', separated by spaces; start comments with #",
            ));
        }
        let mut v = [0.0f64; 8];
        for (f, (pos, tok)) in tokens.iter().enumerate() {
            let range = match f {
                0 => Some(&ranges::TIME_S),
                1..=3 => Some(&ranges::COORD_M),
                _ => None,
            };
            v[f] = match tok.parse::<f64>() {
                Ok(x) if x.is_finite() => match range.map(|r| (r, r.check(x))) {
                    Some((r, Err(m))) => return Err(bad(*pos, Some(f), m, r.hint)),
                    _ => x,
                },
                Ok(_) => {
                    return Err(bad(
                        *pos,
                        Some(f),
                        format!("'{tok}' is not a finite number"),
                        "write a decimal number such as 1305031102.175304",
                    ));
                }
                Err(_) => {
                    return Err(bad(
                        *pos,
                        Some(f),
                        format!("'{tok}' is not a number"),
                        "write a decimal number such as 1305031102.175304",
                    ));
                }
            };
        }
        if let Some((pt, pl)) = prev
            && v[0] == pt
            && opts.repeated == RepeatedStamps::KeepFirst
        {
            quirks.repeated.push(RepeatedStamp {
                line: line_no,
                kept_line: pl,
                time_s: v[0],
            });
            continue;
        }
        if let Some((pt, pl)) = prev
            && v[0] <= pt
        {
            return Err(bad(
                tokens[0].0,
                Some(0),
                format!(
                    "unsorted times: {} on this line is not after {pt} on line {pl}; timestamps must strictly increase",
                    v[0]
                ),
                "sort the poses by timestamp and remove duplicate timestamps",
            ));
        }
        let p = pose([v[1], v[2], v[3]], [v[4], v[5], v[6], v[7]])
            .map_err(|m| bad(tokens[4].0, Some(4), m, QUAT_HINT))?;
        prev = Some((v[0], line_no));
        times.push(v[0]);
        poses.push(p);
    }
    if times.is_empty() {
        return Err(IoError::Empty { file: name.into() });
    }
    let traj = Trajectory::new(times, poses).map_err(|e| IoError::Bad {
        file: name.into(),
        line: 1,
        col: 1,
        column: None,
        message: e.to_string(),
        hint: Some("sort the poses by timestamp".into()),
    })?;
    Ok((traj, quirks))
}

/// Write a trajectory in TUM format with full precision (`{}` on f64).
pub fn write_tum(mut w: impl Write, traj: &Trajectory) -> std::io::Result<()> {
    writeln!(w, "# timestamp tx ty tz qx qy qz qw")?;
    for (t, p) in traj.times_s().iter().zip(traj.poses()) {
        let [x, y, z] = txyz(p);
        let [qx, qy, qz, qw] = xyzw(&p.rotation);
        writeln!(w, "{t} {x} {y} {z} {qx} {qy} {qz} {qw}")?;
    }
    w.flush()
}

/// Write a TUM trajectory file atomically.
pub fn write_tum_file(path: impl AsRef<Path>, traj: &Trajectory) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_tum(w, traj))
}
