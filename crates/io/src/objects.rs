//! The tag-indexed object database (Deyle et al., RF Vision): a folder with
//! an `objects.csv` inside, `epc,name,image`, one row per tagged object,
//! `image` a picture of the object (PNG) relative to that folder. Extra
//! columns are ignored; an EPC listed twice is an error.
//!
//! ```
//! use tagtwin_io::{ObjectEntry, read_objects, write_objects};
//!
//! let rows = vec![ObjectEntry {
//!     epc: "30340006aa".parse().unwrap(),
//!     name: "red bottle, 0.5 l".into(),
//!     image: "30340006aa.png".into(),
//! }];
//! let mut out = Vec::new();
//! write_objects(&mut out, &rows).unwrap();
//! assert_eq!(String::from_utf8_lossy(&out), "epc,name,image\n30340006aa,\"red bottle, 0.5 l\",30340006aa.png\n");
//! assert_eq!(read_objects(out.as_slice(), "objects.csv").unwrap(), rows);
//! ```

use std::collections::HashMap;
use std::io::{Read as IoRead, Write};
use std::path::Path;

use tagtwin_core::Epc;

use crate::atomic::write_atomic;
use crate::csvx::{Table, push_cell};
use crate::error::IoError;
use crate::input::{read_all, read_input, text};

/// The name of the index file inside an object-database folder.
pub const OBJECTS_CSV: &str = "objects.csv";

/// One tagged object of the database.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ObjectEntry {
    /// Its tag.
    pub epc: Epc,
    /// What it is, for people.
    pub name: String,
    /// Its picture, relative to the database folder.
    pub image: String,
}

/// Read the `objects.csv` of folder `dir` (names of images as written,
/// relative to `dir`).
pub fn read_objects_dir(dir: impl AsRef<Path>) -> Result<Vec<ObjectEntry>, IoError> {
    let dir = dir.as_ref();
    crate::input::check_dir(dir)?;
    let csv = dir.join(OBJECTS_CSV);
    let name = csv.display().to_string();
    parse_objects(&read_input(&csv)?, &name)
}

/// Read objects.csv from `r`; `name` is used in error messages.
pub fn read_objects(r: impl IoRead, name: &str) -> Result<Vec<ObjectEntry>, IoError> {
    parse_objects(&read_all(r, name)?, name)
}

/// Parse objects.csv from bytes.
pub fn parse_objects(bytes: &[u8], name: &str) -> Result<Vec<ObjectEntry>, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c_e = t.require("epc")?;
    let c_n = t.require("name")?;
    let c_i = t.require("image")?;
    let mut out = Vec::new();
    let mut first_line: HashMap<Epc, usize> = HashMap::new();
    while t.next_row()? {
        let epc = t.epc(c_e)?;
        if let Some(l) = first_line.get(&epc) {
            return Err(t.bad(
                c_e,
                format!("EPC {epc} is listed twice (first on line {l})"),
                "keep one row per tagged object",
            ));
        }
        first_line.insert(epc.clone(), t.row_line());
        let image = t.cell(c_i);
        if image.is_empty() {
            return Err(t.bad(
                c_i,
                "empty image file name",
                "write the object's picture file relative to the objects folder, e.g. red-bottle.png",
            ));
        }
        out.push(ObjectEntry {
            epc,
            name: t.cell(c_n).to_string(),
            image: image.to_string(),
        });
    }
    Ok(out)
}

/// Write objects.csv.
pub fn write_objects(mut w: impl Write, rows: &[ObjectEntry]) -> std::io::Result<()> {
    writeln!(w, "epc,name,image")?;
    for r in rows {
        let mut line = format!("{},", r.epc);
        push_cell(&mut line, &r.name);
        line.push(',');
        push_cell(&mut line, &r.image);
        writeln!(w, "{line}")?;
    }
    w.flush()
}

/// Write an objects.csv file atomically.
pub fn write_objects_file(path: impl AsRef<Path>, rows: &[ObjectEntry]) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_objects(w, rows))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn bad_rows_name_line_and_column() {
        let e = parse_objects(b"epc,name,image\naa,x,a.png\nAA,y,b.png\n", "objects.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(
                "objects.csv:3:1 (column 'epc'): EPC aa is listed twice (first on line 2)"
            ),
            "{e}"
        );
        let e = parse_objects(b"epc,name,image\naa,x,\n", "objects.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("objects.csv:2:6 (column 'image'): empty image file name"),
            "{e}"
        );
        let e = parse_objects(b"epc,image\naa,a.png\n", "objects.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing required column 'name'"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let e = read_objects_dir(dir.path()).unwrap_err();
        assert!(matches!(e, IoError::NotFound { .. }), "{e}");
    }
}
