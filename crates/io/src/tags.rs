//! tags.csv: localized tags (docs/FORMATS.md, "tags.csv"):
//! `epc,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,note`. A tag that could
//! not be localized has empty position cells and the reason in `note`.

use std::io::{Read as IoRead, Write};
use std::path::Path;

use nalgebra::Vector3;
use tagtwin_core::TagEstimate;

use crate::atomic::write_atomic;
use crate::csvx::{Table, opt_num, push_cell};
use crate::error::IoError;
use crate::input::{read_all, read_input, text};
use crate::ranges::{self, Range};

/// Read tags.csv from `r`. Only `epc` is required; `x,y,z` and
/// `sigma_x,sigma_y,sigma_z` are all-or-none per row; `n_reads` defaults to
/// 0, `method` to "".
pub fn read_tags(r: impl IoRead, name: &str) -> Result<Vec<TagEstimate>, IoError> {
    parse_tags(&read_all(r, name)?, name)
}

/// Read a tags.csv file.
pub fn read_tags_file(path: impl AsRef<Path>) -> Result<Vec<TagEstimate>, IoError> {
    let path = path.as_ref();
    parse_tags(&read_input(path)?, &path.display().to_string())
}

/// Three optional numbers that must be all given or all empty.
pub(crate) fn triple(
    t: &Table<'_>,
    c: [Option<usize>; 3],
    what: &str,
    range: &Range,
) -> Result<Option<Vector3<f64>>, IoError> {
    let v = [
        t.f64_opt_in(c[0], range)?,
        t.f64_opt_in(c[1], range)?,
        t.f64_opt_in(c[2], range)?,
    ];
    match v {
        [Some(x), Some(y), Some(z)] => Ok(Some(Vector3::new(x, y, z))),
        [None, None, None] => Ok(None),
        _ => {
            let k = v.iter().position(Option::is_none).unwrap_or(0);
            let i = c[k]
                .or_else(|| c.iter().flatten().next().copied())
                .unwrap_or(0);
            Err(t.bad(
                i,
                format!("{what} is only partly given"),
                format!("fill all three {what} cells, or leave all three empty"),
            ))
        }
    }
}

/// Parse tags.csv from bytes.
pub fn parse_tags(bytes: &[u8], name: &str) -> Result<Vec<TagEstimate>, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c_epc = t.require("epc")?;
    let c_pos = [t.find("x"), t.find("y"), t.find("z")];
    let c_sig = [t.find("sigma_x"), t.find("sigma_y"), t.find("sigma_z")];
    let c_n = t.find("n_reads");
    let c_m = t.find("method");
    let c_note = t.find("note");
    let mut out = Vec::new();
    while t.next_row()? {
        let epc = t.epc(c_epc)?;
        let position = triple(&t, c_pos, "the position x, y, z", &ranges::COORD_M)?;
        let sigma = triple(
            &t,
            c_sig,
            "the uncertainty sigma_x, sigma_y, sigma_z",
            &ranges::SIGMA_M,
        )?;
        let n_reads = t.u64_opt(c_n)?.unwrap_or(0) as usize;
        let method = c_m.map(|i| t.cell(i).to_string()).unwrap_or_default();
        // A note read back is free text: the writer's rendering of the
        // estimator's flags, or whatever another tool wrote.
        let flags = c_note
            .map(|i| t.cell(i))
            .filter(|s| !s.is_empty())
            .map(|s| vec![tagtwin_core::Flag::Note(s.to_string())])
            .unwrap_or_default();
        out.push(TagEstimate {
            epc,
            position,
            sigma,
            n_reads,
            method,
            flags,
        });
    }
    Ok(out)
}

/// Write tags.csv; `method` and `note` are quoted when they hold commas,
/// quotes or line breaks.
pub fn write_tags(mut w: impl Write, tags: &[TagEstimate]) -> std::io::Result<()> {
    writeln!(w, "epc,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,note")?;
    let mut line = String::new();
    for t in tags {
        line.clear();
        line.push_str(&t.epc.to_string());
        for v in [t.position, t.sigma] {
            for k in 0..3 {
                line.push(',');
                line.push_str(&opt_num(v.map(|v| v[k])));
            }
        }
        line.push(',');
        line.push_str(&t.n_reads.to_string());
        line.push(',');
        push_cell(&mut line, &t.method);
        line.push(',');
        push_cell(&mut line, t.note().as_deref().unwrap_or(""));
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    w.flush()
}

/// Write a tags.csv file atomically.
pub fn write_tags_file(path: impl AsRef<Path>, tags: &[TagEstimate]) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_tags(w, tags))
}
