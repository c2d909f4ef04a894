//! truth.csv: ground-truth tag positions `epc,x,y,z` in `W`, metres; extra
//! columns are ignored; an EPC listed twice is an error. Optional
//! `present_from_s,present_to_s` give the time window in which a tag was in
//! place (calibration recordings that place one tag after another).

use std::collections::HashMap;
use std::io::{Read as IoRead, Write};
use std::path::Path;

use nalgebra::Vector3;
use tagtwin_core::{Epc, TruthTag};

use crate::atomic::write_atomic;
use crate::csvx::Table;
use crate::error::IoError;
use crate::input::{read_all, read_input, text};
use crate::ranges;

/// Read truth.csv from `r`; `name` is used in error messages.
pub fn read_truth(r: impl IoRead, name: &str) -> Result<Vec<TruthTag>, IoError> {
    parse_truth(&read_all(r, name)?, name)
}

/// Read a truth.csv file.
pub fn read_truth_file(path: impl AsRef<Path>) -> Result<Vec<TruthTag>, IoError> {
    let path = path.as_ref();
    parse_truth(&read_input(path)?, &path.display().to_string())
}

/// Parse truth.csv from bytes.
pub fn parse_truth(bytes: &[u8], name: &str) -> Result<Vec<TruthTag>, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c = [
        t.require("epc")?,
        t.require("x")?,
        t.require("y")?,
        t.require("z")?,
    ];
    let (from, to) = (t.find("present_from_s"), t.find("present_to_s"));
    let mut out = Vec::new();
    let mut first_line: HashMap<Epc, usize> = HashMap::new();
    while t.next_row()? {
        let epc = t.epc(c[0])?;
        if let Some(l) = first_line.get(&epc) {
            return Err(t.bad(
                c[0],
                format!("EPC {epc} is listed twice (first on line {l})"),
                "keep one row per tag",
            ));
        }
        first_line.insert(epc.clone(), t.row_line());
        let position = Vector3::new(
            t.f64_req_in(c[1], &ranges::COORD_M)?,
            t.f64_req_in(c[2], &ranges::COORD_M)?,
            t.f64_req_in(c[3], &ranges::COORD_M)?,
        );
        let present_s = match (
            t.f64_opt_in(from, &ranges::TIME_S)?,
            t.f64_opt_in(to, &ranges::TIME_S)?,
        ) {
            (None, None) => None,
            (Some(a), Some(b)) if a <= b => Some([a, b]),
            (Some(_), Some(_)) => {
                return Err(t.bad(
                    from.unwrap_or(c[0]),
                    "present_from_s is after present_to_s".to_string(),
                    "give the window as from <= to, in seconds on the read clock",
                ));
            }
            _ => {
                return Err(t.bad(
                    from.or(to).unwrap_or(c[0]),
                    "only one of present_from_s / present_to_s is given".to_string(),
                    "give both, or leave both empty for a tag present throughout",
                ));
            }
        };
        out.push(TruthTag {
            epc,
            position,
            present_s,
        });
    }
    Ok(out)
}

/// Write truth.csv.
pub fn write_truth(mut w: impl Write, tags: &[TruthTag]) -> std::io::Result<()> {
    let windows = tags.iter().any(|t| t.present_s.is_some());
    if windows {
        writeln!(w, "epc,x,y,z,present_from_s,present_to_s")?;
    } else {
        writeln!(w, "epc,x,y,z")?;
    }
    for t in tags {
        let p = t.position;
        match (windows, t.present_s) {
            (false, _) => writeln!(w, "{},{},{},{}", t.epc, p.x, p.y, p.z)?,
            (true, Some([a, b])) => writeln!(w, "{},{},{},{},{a},{b}", t.epc, p.x, p.y, p.z)?,
            (true, None) => writeln!(w, "{},{},{},{},,", t.epc, p.x, p.y, p.z)?,
        }
    }
    w.flush()
}

/// Write a truth.csv file atomically.
pub fn write_truth_file(path: impl AsRef<Path>, tags: &[TruthTag]) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_truth(w, tags))
}
