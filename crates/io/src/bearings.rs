//! bearings.csv: the direction to each tag in `D` from a pan/tilt scan,
//! `epc,azimuth_rad,elevation_rad,sigma_rad,n_reads,note`.

use std::io::{Read as IoRead, Write};
use std::path::Path;

use tagtwin_core::Epc;

use crate::atomic::write_atomic;
use crate::csvx::{Table, opt_num, push_cell};
use crate::error::IoError;
use crate::input::{read_all, read_input, text};

/// A bearing to a tag (a row of bearings.csv), with the angle convention of
/// `pan_rad`/`tilt_rad`: direction `(cos e cos a, cos e sin a, sin e)` in `D`.
#[derive(Clone, Debug, PartialEq)]
pub struct Bearing {
    /// Tag id.
    pub epc: Epc,
    /// Azimuth, radians; `None` when no trustworthy bearing exists.
    pub azimuth_rad: Option<f64>,
    /// Elevation, radians; `None` when the scan has no tilt.
    pub elevation_rad: Option<f64>,
    /// One-sigma angular uncertainty, radians.
    pub sigma_rad: Option<f64>,
    /// Reads used.
    pub n_reads: usize,
    /// Why there is no bearing, or a caveat.
    pub note: Option<String>,
}

/// Read bearings.csv from `r`. Only `epc` is required.
pub fn read_bearings(r: impl IoRead, name: &str) -> Result<Vec<Bearing>, IoError> {
    parse_bearings(&read_all(r, name)?, name)
}

/// Read a bearings.csv file.
pub fn read_bearings_file(path: impl AsRef<Path>) -> Result<Vec<Bearing>, IoError> {
    let path = path.as_ref();
    parse_bearings(&read_input(path)?, &path.display().to_string())
}

/// Parse bearings.csv from bytes.
pub fn parse_bearings(bytes: &[u8], name: &str) -> Result<Vec<Bearing>, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c_epc = t.require("epc")?;
    let (c_az, c_el, c_sig) = (
        t.find("azimuth_rad"),
        t.find("elevation_rad"),
        t.find("sigma_rad"),
    );
    let (c_n, c_note) = (t.find("n_reads"), t.find("note"));
    let mut out = Vec::new();
    while t.next_row()? {
        out.push(Bearing {
            epc: t.epc(c_epc)?,
            azimuth_rad: t.f64_opt_in(c_az, &crate::ranges::ANGLE_RAD)?,
            elevation_rad: t.f64_opt_in(c_el, &crate::ranges::ANGLE_RAD)?,
            sigma_rad: t.f64_opt_in(c_sig, &crate::ranges::SIGMA_RAD)?,
            n_reads: t.u64_opt(c_n)?.unwrap_or(0) as usize,
            note: c_note
                .map(|i| t.cell(i))
                .filter(|s| !s.is_empty())
                .map(str::to_string),
        });
    }
    Ok(out)
}

/// Write bearings.csv.
pub fn write_bearings(mut w: impl Write, bearings: &[Bearing]) -> std::io::Result<()> {
    writeln!(w, "epc,azimuth_rad,elevation_rad,sigma_rad,n_reads,note")?;
    for b in bearings {
        let mut note = String::new();
        push_cell(&mut note, b.note.as_deref().unwrap_or(""));
        writeln!(
            w,
            "{},{},{},{},{},{note}",
            b.epc,
            opt_num(b.azimuth_rad),
            opt_num(b.elevation_rad),
            opt_num(b.sigma_rad),
            b.n_reads
        )?;
    }
    w.flush()
}

/// Write a bearings.csv file atomically.
pub fn write_bearings_file(path: impl AsRef<Path>, bearings: &[Bearing]) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_bearings(w, bearings))
}
