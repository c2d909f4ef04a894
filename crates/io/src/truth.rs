//! truth.csv: ground-truth tag positions `epc,x,y,z` in `W`, metres; extra
//! columns are ignored; an EPC listed twice is an error.

use std::collections::HashMap;
use std::io::{Read as IoRead, Write};
use std::path::Path;

use nalgebra::Vector3;
use tagtwin_core::{Epc, TruthTag};

use crate::atomic::write_atomic;
use crate::csvx::Table;
use crate::error::IoError;
use crate::input::{read_all, read_input, text};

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
        let position = Vector3::new(t.f64_req(c[1])?, t.f64_req(c[2])?, t.f64_req(c[3])?);
        out.push(TruthTag { epc, position });
    }
    Ok(out)
}

/// Write truth.csv.
pub fn write_truth(mut w: impl Write, tags: &[TruthTag]) -> std::io::Result<()> {
    writeln!(w, "epc,x,y,z")?;
    for t in tags {
        let p = t.position;
        writeln!(w, "{},{},{},{}", t.epc, p.x, p.y, p.z)?;
    }
    w.flush()
}

/// Write a truth.csv file atomically.
pub fn write_truth_file(path: impl AsRef<Path>, tags: &[TruthTag]) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_truth(w, tags))
}
