//! reads.csv: one row per tag report (docs/FORMATS.md, "reads.csv").
//!
//! `time_s` and `epc` are required; `antenna` (default 1), `rssi_dbm`,
//! `phase_rad`, `frequency_hz`, `tx_power_dbm`, `round`, `pan_rad`,
//! `tilt_rad` and `antenna_x`/`antenna_y`/`antenna_z` are optional, an empty
//! cell meaning "not reported". Rows are kept in file order (they need not be
//! sorted; [`ReadLog::sort_by_time`] sorts them).

use std::collections::HashMap;
use std::io::{Read as IoRead, Write};
use std::path::Path;

use tagtwin_core::{Read, ReadLog, TagId};

use crate::atomic::write_atomic;
use crate::csvx::{Table, opt_num};
use crate::error::IoError;
use crate::input::{read_all, read_input, text};

/// Read reads.csv from `r`; `name` is used in error messages.
pub fn read_reads(r: impl IoRead, name: &str) -> Result<ReadLog, IoError> {
    parse_reads(&read_all(r, name)?, name)
}

/// Read a reads.csv file.
pub fn read_reads_file(path: impl AsRef<Path>) -> Result<ReadLog, IoError> {
    let path = path.as_ref();
    parse_reads(&read_input(path)?, &path.display().to_string())
}

/// Parse reads.csv from bytes; `name` is used in error messages.
pub fn parse_reads(bytes: &[u8], name: &str) -> Result<ReadLog, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c_time = t.require("time_s")?;
    let c_epc = t.require("epc")?;
    let c_ant = t.find("antenna");
    let c_rssi = t.find("rssi_dbm");
    let c_phase = t.find("phase_rad");
    let c_freq = t.find("frequency_hz");
    let c_tx = t.find("tx_power_dbm");
    let c_round = t.find("round");
    let c_pan = t.find("pan_rad");
    let c_tilt = t.find("tilt_rad");
    let c_xyz = [
        t.find("antenna_x"),
        t.find("antenna_y"),
        t.find("antenna_z"),
    ];
    let has_xyz = c_xyz.iter().any(Option::is_some);

    let mut log = ReadLog::new();
    // EPC cells as written -> tag id, so a known tag costs one hash lookup.
    let mut seen: HashMap<Box<str>, TagId> = HashMap::new();
    while t.next_row()? {
        let time_s = t.f64_req(c_time)?;
        let mut read = Read::new(time_s, TagId(0));
        read.antenna = t.u32_pos_opt(c_ant)?.unwrap_or(1);
        read.rssi_dbm = t.f64_opt(c_rssi)?;
        read.phase_rad = t.f64_opt(c_phase)?;
        read.frequency_hz = t.f64_opt(c_freq)?;
        read.tx_power_dbm = t.f64_opt(c_tx)?;
        read.round = t.u64_opt(c_round)?;
        read.pan_rad = t.f64_opt(c_pan)?;
        read.tilt_rad = t.f64_opt(c_tilt)?;
        if has_xyz {
            read.antenna_in_world = antenna_xyz(&t, c_xyz)?;
        }
        let cell = t.cell(c_epc);
        if let Some(&id) = seen.get(cell) {
            read.tag = id;
            log.reads.push(read);
        } else {
            let epc = t.epc(c_epc)?;
            log.push(&epc, read);
            if let Some(id) = log.id_of(&epc) {
                seen.insert(cell.into(), id);
            }
        }
    }
    Ok(log)
}

/// `antenna_x/y/z`: all three or none in a row.
fn antenna_xyz(t: &Table<'_>, cols: [Option<usize>; 3]) -> Result<Option<[f64; 3]>, IoError> {
    let v = [
        t.f64_opt(cols[0])?,
        t.f64_opt(cols[1])?,
        t.f64_opt(cols[2])?,
    ];
    match v {
        [Some(x), Some(y), Some(z)] => Ok(Some([x, y, z])),
        [None, None, None] => Ok(None),
        _ => {
            let names = ["antenna_x", "antenna_y", "antenna_z"];
            let k = v.iter().position(Option::is_none).unwrap_or(0);
            let given: Vec<&str> = (0..3)
                .filter(|&j| v[j].is_some())
                .map(|j| names[j])
                .collect();
            let msg = format!(
                "'{}' is empty but {} is given; the antenna position needs all three coordinates",
                names[k],
                given.join(" and ")
            );
            let hint = "fill antenna_x, antenna_y and antenna_z, or leave all three empty";
            Err(match cols[k] {
                Some(i) => t.bad(i, msg, hint),
                None => {
                    // The column itself is missing: point at the first given one.
                    let j = (0..3).find(|&j| v[j].is_some()).unwrap_or(0);
                    let i = cols[j].unwrap_or(0);
                    t.bad(
                        i,
                        format!(
                            "the header has no '{}' column but this row gives {}",
                            names[k],
                            given.join(" and ")
                        ),
                        "add the missing antenna_x/antenna_y/antenna_z column",
                    )
                }
            })
        }
    }
}

/// Write reads.csv: `time_s,epc`, then each optional column that at least
/// one read has (`antenna` when any port is not 1). Numbers use Rust's
/// shortest round-trip form, so reading the output gives the same log.
pub fn write_reads(mut w: impl Write, log: &ReadLog) -> std::io::Result<()> {
    let any = |f: &dyn Fn(&Read) -> bool| log.reads.iter().any(f);
    let ant = any(&|r| r.antenna != 1);
    let rssi = any(&|r| r.rssi_dbm.is_some());
    let phase = any(&|r| r.phase_rad.is_some());
    let freq = any(&|r| r.frequency_hz.is_some());
    let tx = any(&|r| r.tx_power_dbm.is_some());
    let round = any(&|r| r.round.is_some());
    let pan = any(&|r| r.pan_rad.is_some());
    let tilt = any(&|r| r.tilt_rad.is_some());
    let xyz = any(&|r| r.antenna_in_world.is_some());
    let mut head = String::from("time_s,epc");
    for (on, name) in [
        (ant, "antenna"),
        (rssi, "rssi_dbm"),
        (phase, "phase_rad"),
        (freq, "frequency_hz"),
        (tx, "tx_power_dbm"),
        (round, "round"),
        (pan, "pan_rad"),
        (tilt, "tilt_rad"),
        (xyz, "antenna_x,antenna_y,antenna_z"),
    ] {
        if on {
            head.push(',');
            head.push_str(name);
        }
    }
    writeln!(w, "{head}")?;
    let epcs: Vec<String> = log.epcs.iter().map(|e| e.to_string()).collect();
    let mut line = String::with_capacity(128);
    for r in &log.reads {
        use std::fmt::Write as _;
        line.clear();
        let epc = epcs.get(r.tag.0 as usize).map_or("", String::as_str);
        let _ = write!(line, "{},{}", r.time_s, epc);
        if ant {
            let _ = write!(line, ",{}", r.antenna);
        }
        for (on, v) in [
            (rssi, r.rssi_dbm),
            (phase, r.phase_rad),
            (freq, r.frequency_hz),
            (tx, r.tx_power_dbm),
        ] {
            if on {
                line.push(',');
                line.push_str(&opt_num(v));
            }
        }
        if round {
            line.push(',');
            if let Some(k) = r.round {
                let _ = write!(line, "{k}");
            }
        }
        for (on, v) in [(pan, r.pan_rad), (tilt, r.tilt_rad)] {
            if on {
                line.push(',');
                line.push_str(&opt_num(v));
            }
        }
        if xyz {
            match r.antenna_in_world {
                Some([x, y, z]) => {
                    let _ = write!(line, ",{x},{y},{z}");
                }
                None => line.push_str(",,,"),
            }
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    w.flush()
}

/// Write a reads.csv file atomically.
pub fn write_reads_file(path: impl AsRef<Path>, log: &ReadLog) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_reads(w, log))
}
