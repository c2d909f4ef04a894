//! markers.csv: fiducial marker map, `id,x,y,z,qx,qy,qz,qw,size_m` giving
//! `T_WM` and the printed side length of each marker.

use std::collections::HashMap;
use std::io::{Read as IoRead, Write};
use std::path::Path;

use tagtwin_core::Marker;

use crate::atomic::write_atomic;
use crate::csvx::Table;
use crate::error::IoError;
use crate::geom::{QUAT_HINT, pose, txyz, xyzw};
use crate::input::{read_all, read_input, text};
use crate::ranges;

/// Read markers.csv from `r`. Quaternions are normalised when within 1e-2 of
/// unit norm; a repeated id or a non-positive size is an error.
pub fn read_markers(r: impl IoRead, name: &str) -> Result<Vec<Marker>, IoError> {
    parse_markers(&read_all(r, name)?, name)
}

/// Read a markers.csv file.
pub fn read_markers_file(path: impl AsRef<Path>) -> Result<Vec<Marker>, IoError> {
    let path = path.as_ref();
    parse_markers(&read_input(path)?, &path.display().to_string())
}

/// Parse markers.csv from bytes.
pub fn parse_markers(bytes: &[u8], name: &str) -> Result<Vec<Marker>, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let mut c = [0usize; 9];
    for (k, n) in ["id", "x", "y", "z", "qx", "qy", "qz", "qw", "size_m"]
        .iter()
        .enumerate()
    {
        c[k] = t.require(n)?;
    }
    let mut out = Vec::new();
    let mut first: HashMap<u32, usize> = HashMap::new();
    while t.next_row()? {
        let id = t.u32_req(c[0])?;
        if let Some(l) = first.get(&id) {
            return Err(t.bad(
                c[0],
                format!("marker id {id} is listed twice (first on line {l})"),
                "keep one row per marker id",
            ));
        }
        first.insert(id, t.row_line());
        let mut v = [0.0; 8];
        for k in 0..8 {
            v[k] = match k {
                0..=2 => t.f64_req_in(c[k + 1], &ranges::COORD_M)?,
                7 => t.f64_req_in(c[k + 1], &ranges::LENGTH_M)?,
                _ => t.f64_req(c[k + 1])?,
            };
        }
        let world_from_marker = pose([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
            .map_err(|m| t.bad(c[4], m, QUAT_HINT))?;
        let size_m = v[7];
        if size_m <= 0.0 {
            return Err(t.bad(
                c[8],
                format!("size {size_m} m is not positive"),
                "write the printed side length in metres, black border included, e.g. 0.15",
            ));
        }
        out.push(Marker {
            id,
            world_from_marker,
            size_m,
        });
    }
    Ok(out)
}

/// Write markers.csv.
pub fn write_markers(mut w: impl Write, markers: &[Marker]) -> std::io::Result<()> {
    writeln!(w, "id,x,y,z,qx,qy,qz,qw,size_m")?;
    for m in markers {
        let [x, y, z] = txyz(&m.world_from_marker);
        let [qx, qy, qz, qw] = xyzw(&m.world_from_marker.rotation);
        writeln!(w, "{},{x},{y},{z},{qx},{qy},{qz},{qw},{}", m.id, m.size_m)?;
    }
    w.flush()
}

/// Write a markers.csv file atomically.
pub fn write_markers_file(path: impl AsRef<Path>, markers: &[Marker]) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_markers(w, markers))
}
