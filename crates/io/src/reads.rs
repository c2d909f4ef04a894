//! reads.csv: one row per tag report (docs/FORMATS.md, "reads.csv").
//!
//! `time_s` and `epc` are required; `antenna` (default 1), `rssi_dbm`,
//! `phase_rad`, `frequency_hz`, `tx_power_dbm`, `round`, `pan_rad`,
//! `tilt_rad` and `antenna_x`/`antenna_y`/`antenna_z` are optional, an empty
//! cell meaning "not reported". Rows are kept in file order (they need not be
//! sorted; [`ReadLog::sort_by_time`] sorts them).
//!
//! The file streams in: it is split a chunk of lines at a time straight
//! into the log (EPCs interned, one [`Read`] per row), so a 1 M-read file
//! never sits in memory as text. `reads.csv.gz` is read directly (gzip is
//! recognised by its magic bytes); a gz file cut short is an error naming
//! the file and the line where its data stops, never a shorter log.

use std::collections::HashMap;
use std::io::{Read as IoRead, Write};
use std::path::Path;

use tagtwin_core::{Epc, Read, ReadLog, TagId};

use crate::atomic::write_atomic;
use crate::csvx::{Table, opt_num};
use crate::error::IoError;
use crate::feed::{Feed, is_gz_name, open_file, open_stream};
use crate::ranges;

/// Read reads.csv from `r`, plain or gzip-compressed (recognised by its
/// magic bytes); `name` is used in error messages.
pub fn read_reads(r: impl IoRead, name: &str) -> Result<ReadLog, IoError> {
    let (src, compression) = open_stream(r, name)?;
    parse_table(Table::stream(name, Feed::new(src, name, compression))?)
}

/// Read a reads.csv (or reads.csv.gz) file.
pub fn read_reads_file(path: impl AsRef<Path>) -> Result<ReadLog, IoError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let (src, compression) = open_file(path)?;
    parse_table(Table::stream(&name, Feed::new(src, &name, compression))?)
}

/// Parse reads.csv from bytes (plain or gzip); `name` is used in error
/// messages.
pub fn parse_reads(bytes: &[u8], name: &str) -> Result<ReadLog, IoError> {
    read_reads(bytes, name)
}

/// What a reader does with a row holding a bad value (a cell that is not
/// a number, or outside its physical range, `crate::ranges`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BadRows {
    /// The file is refused with the row's line and column (the default).
    #[default]
    Refuse,
    /// The row is left out, as if it were not in the file, and counted
    /// ([`SkippedRows`]). Errors in the file's structure (the header, a
    /// row with the wrong number of cells, an unclosed quote, bytes that
    /// are not UTF-8, a gzip stream cut short) still refuse it.
    Skip,
}

/// The rows a [`BadRows::Skip`] read left out.
#[derive(Debug, Default)]
pub struct SkippedRows {
    /// Rows left out.
    pub n: usize,
    /// Rows left out per tag, for the rows whose EPC cell is good, in the
    /// order the tags first appear among them.
    pub per_epc: Vec<(Epc, usize)>,
    /// The first [`SkippedRows::KEPT`] errors, in file order (each with
    /// its line and column).
    pub first: Vec<IoError>,
}

impl SkippedRows {
    /// How many errors [`SkippedRows::first`] keeps.
    pub const KEPT: usize = 20;

    /// Rows left out of tag `epc`.
    pub fn of(&self, epc: &Epc) -> usize {
        self.per_epc
            .iter()
            .find(|(e, _)| e == epc)
            .map_or(0, |(_, n)| *n)
    }

    fn add(&mut self, epc: Option<Epc>, e: IoError, index: &mut HashMap<Epc, usize>) {
        self.n += 1;
        if self.first.len() < Self::KEPT {
            self.first.push(e);
        }
        if let Some(epc) = epc {
            let k = *index.entry(epc.clone()).or_insert_with(|| {
                self.per_epc.push((epc, 0));
                self.per_epc.len() - 1
            });
            self.per_epc[k].1 += 1;
        }
    }
}

/// Read reads.csv from `r` as [`read_reads`] does, a row with a bad value
/// refused or left out as `bad_rows` says. With [`BadRows::Skip`] the log
/// is the one of the file without those rows (the same tag ids).
pub fn read_reads_with(
    r: impl IoRead,
    name: &str,
    bad_rows: BadRows,
) -> Result<(ReadLog, SkippedRows), IoError> {
    let (src, compression) = open_stream(r, name)?;
    parse_rows(
        Table::stream(name, Feed::new(src, name, compression))?,
        bad_rows,
    )
}

/// Read a reads.csv (or reads.csv.gz) file as [`read_reads_with`] does.
pub fn read_reads_file_with(
    path: impl AsRef<Path>,
    bad_rows: BadRows,
) -> Result<(ReadLog, SkippedRows), IoError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let (src, compression) = open_file(path)?;
    parse_rows(
        Table::stream(&name, Feed::new(src, &name, compression))?,
        bad_rows,
    )
}

/// The rows of a reads.csv table, into a log.
pub(crate) fn parse_table(t: Table<'_>) -> Result<ReadLog, IoError> {
    parse_rows(t, BadRows::Refuse).map(|(log, _)| log)
}

/// The columns of a reads.csv table.
struct Columns {
    time: usize,
    epc: usize,
    ant: Option<usize>,
    rssi: Option<usize>,
    phase: Option<usize>,
    freq: Option<usize>,
    tx: Option<usize>,
    round: Option<usize>,
    pan: Option<usize>,
    tilt: Option<usize>,
    xyz: Option<[Option<usize>; 3]>,
}

impl Columns {
    fn of(t: &Table<'_>) -> Result<Self, IoError> {
        let xyz = [
            t.find("antenna_x"),
            t.find("antenna_y"),
            t.find("antenna_z"),
        ];
        Ok(Columns {
            time: t.require("time_s")?,
            epc: t.require("epc")?,
            ant: t.find("antenna"),
            rssi: t.find("rssi_dbm"),
            phase: t.find("phase_rad"),
            freq: t.find("frequency_hz"),
            tx: t.find("tx_power_dbm"),
            round: t.find("round"),
            pan: t.find("pan_rad"),
            tilt: t.find("tilt_rad"),
            xyz: xyz.iter().any(Option::is_some).then_some(xyz),
        })
    }

    /// The current row's read (its tag id still 0), every value checked.
    fn read(&self, t: &Table<'_>) -> Result<Read, IoError> {
        let time_s = t.f64_req_in(self.time, &ranges::TIME_S)?;
        let mut read = Read::new(time_s, TagId(0));
        read.antenna = t.u32_pos_opt(self.ant)?.unwrap_or(1);
        read.rssi_dbm = t.f64_opt_in(self.rssi, &ranges::RSSI_DBM)?;
        read.phase_rad = t.f64_opt_in(self.phase, &ranges::PHASE_RAD)?;
        read.frequency_hz = t.f64_opt_in(self.freq, &ranges::FREQUENCY_HZ)?;
        read.tx_power_dbm = t.f64_opt_in(self.tx, &ranges::TX_POWER_DBM)?;
        read.round = t.u64_opt(self.round)?;
        read.pan_rad = t.f64_opt_in(self.pan, &ranges::ANGLE_RAD)?;
        read.tilt_rad = t.f64_opt_in(self.tilt, &ranges::ANGLE_RAD)?;
        if let Some(xyz) = self.xyz {
            read.antenna_in_world = antenna_xyz(t, xyz)?;
        }
        Ok(read)
    }
}

/// The rows of a reads.csv table, into a log; bad rows as `bad_rows` says.
fn parse_rows(mut t: Table<'_>, bad_rows: BadRows) -> Result<(ReadLog, SkippedRows), IoError> {
    let c = Columns::of(&t)?;
    let mut log = ReadLog::new();
    let mut skipped = SkippedRows::default();
    let mut skipped_index: HashMap<Epc, usize> = HashMap::new();
    // EPC cells as written -> tag id, so a known tag costs one hash lookup.
    let mut seen: HashMap<Box<str>, TagId> = HashMap::new();
    while t.next_row()? {
        let cell = t.cell(c.epc);
        let known = seen.get(cell).copied();
        let row = c.read(&t).and_then(|read| match known {
            Some(_) => Ok((read, None)),
            None => t.epc(c.epc).map(|epc| (read, Some(epc))),
        });
        match (row, bad_rows) {
            (Ok((mut read, None)), _) => {
                read.tag = known.unwrap_or(TagId(0));
                log.reads.push(read);
            }
            (Ok((read, Some(epc))), _) => {
                log.push(&epc, read);
                if let Some(id) = log.id_of(&epc) {
                    seen.insert(cell.into(), id);
                }
            }
            (Err(e), BadRows::Refuse) => return Err(e),
            (Err(e), BadRows::Skip) => {
                let epc = match known {
                    Some(id) => log.epcs.get(id.0 as usize).cloned(),
                    None => t.epc(c.epc).ok(),
                };
                skipped.add(epc, e, &mut skipped_index);
            }
        }
    }
    Ok((log, skipped))
}

/// `antenna_x/y/z`: all three or none in a row.
fn antenna_xyz(t: &Table<'_>, cols: [Option<usize>; 3]) -> Result<Option<[f64; 3]>, IoError> {
    let v = [
        t.f64_opt_in(cols[0], &ranges::COORD_M)?,
        t.f64_opt_in(cols[1], &ranges::COORD_M)?,
        t.f64_opt_in(cols[2], &ranges::COORD_M)?,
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

/// Write a reads.csv file atomically; a name ending in `.gz` is written
/// gzip-compressed.
pub fn write_reads_file(path: impl AsRef<Path>, log: &ReadLog) -> Result<(), IoError> {
    let path = path.as_ref();
    if is_gz_name(&path.display().to_string()) {
        write_atomic(path, |w| {
            let mut gz = flate2::write::GzEncoder::new(w, flate2::Compression::default());
            write_reads(&mut gz, log)?;
            gz.finish()?.flush()
        })
    } else {
        write_atomic(path, |w| write_reads(w, log))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use std::io::Write as _;

    use proptest::prelude::*;

    use super::*;

    /// The whole-text path: the text in memory, split in one go.
    fn whole(text: &str) -> Result<ReadLog, IoError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        if text.trim().is_empty() {
            return Err(IoError::Empty {
                file: "r.csv".into(),
            });
        }
        parse_table(Table::new("r.csv", text)?)
    }

    /// The streaming path, `chunk` bytes per read.
    fn streamed(bytes: &[u8], chunk: usize) -> Result<ReadLog, IoError> {
        let (src, c) = open_stream(bytes, "r.csv")?;
        parse_table(Table::stream(
            "r.csv",
            Feed::new(src, "r.csv", c).with_chunk(chunk),
        )?)
    }

    fn same(a: &Result<ReadLog, IoError>, b: &Result<ReadLog, IoError>) -> bool {
        match (a, b) {
            (Ok(x), Ok(y)) => x == y,
            (Err(x), Err(y)) => x.to_string() == y.to_string(),
            _ => false,
        }
    }

    const TRICKY: &str = "\u{feff}note,time_s,epc,rssi_dbm\r\n\r\n\"caf\u{e9}, \"\"x\"\"\nsecond line\",1.5,AABB,-60\r\n\n  ,2, bb ,\n\"\u{263a}\u{263a}\",3,aabb,-61.5\n\"\",4,cc,\"-1\"";

    #[test]
    fn streaming_equals_the_whole_text_for_every_chunk_size() {
        let want = whole(TRICKY);
        assert_eq!(want.as_ref().unwrap().reads.len(), 4);
        for chunk in 1..=64 {
            let got = streamed(TRICKY.as_bytes(), chunk);
            assert!(same(&want, &got), "chunk {chunk}: {got:?} vs {want:?}");
        }
        // Errors too: a bad cell after multi-byte characters and a quoted
        // field with a line break.
        let bad = "note,time_s,epc\n\"\u{e9}\u{e9}\n\u{e9}\",1,aa\n\u{263a},x,aa\n";
        let want = whole(bad);
        assert!(want.is_err());
        for chunk in 1..=32 {
            assert!(
                same(&want, &streamed(bad.as_bytes(), chunk)),
                "chunk {chunk}"
            );
        }
    }

    #[test]
    fn streaming_reports_utf8_and_unclosed_quotes_on_their_line() {
        for chunk in [1, 3, 7, 1000] {
            let e = streamed(b"time_s,epc\n1,aa\n2,\xff\n", chunk).unwrap_err();
            assert!(matches!(e, IoError::NotUtf8 { line: 3, .. }), "{e:?}");
            let e = streamed(b"time_s,epc\n1,\"aa\n\n", chunk).unwrap_err();
            assert_eq!(e.position(), Some((2, 3)), "{e}");
            assert!(matches!(
                streamed(b"\xEF\xBB\xBF \n\t\n", chunk),
                Err(IoError::Empty { .. })
            ));
        }
    }

    #[test]
    fn a_line_longer_than_the_cap_is_an_error_naming_file_and_line() {
        let mut text = b"time_s,epc\n1,aa\n".to_vec();
        text.extend(std::iter::repeat_n(b'7', 50_000));
        text.extend(b"\n2,aa\n");
        let gz = gzip(&text);
        for (bytes, name) in [(&text[..], "r.csv"), (&gz[..], "r.csv.gz")] {
            let (src, c) = open_stream(bytes, name).unwrap();
            let feed = Feed::new(src, name, c)
                .with_chunk(4096)
                .with_max_line(16 * 1024);
            let e = parse_table(Table::stream(name, feed).unwrap()).unwrap_err();
            assert_eq!(e.position(), Some((3, 1)), "{e}");
            let want = format!("{name}:3:1: this line is longer than");
            assert!(e.to_string().starts_with(&want), "{e}");
        }
        // An unclosed quote over many short lines stops at the cap too.
        let mut text = b"time_s,epc\n1,\"aa\n".to_vec();
        for _ in 0..10_000 {
            text.extend(b"3,bb\n");
        }
        let (src, c) = open_stream(&text[..], "r.csv").unwrap();
        let feed = Feed::new(src, "r.csv", c)
            .with_chunk(1024)
            .with_max_line(8 * 1024);
        let e = parse_table(Table::stream("r.csv", feed).unwrap()).unwrap_err();
        assert_eq!(e.position(), Some((2, 1)), "{e}");
    }

    #[test]
    fn skip_bad_rows_equals_the_file_without_them_and_counts_per_tag() {
        let bad = "time_s,epc,rssi_dbm,frequency_hz\n\
                   0.1,aa,-60,915e6\n\
                   0.2,bb,-61,0\n\
                   0.3,aa,1e308,915e6\n\
                   0.4,cc,nan,915e6\n\
                   0.5,zz,-60,915e6\n\
                   0.6,bb,-62,915e6\n";
        let e = read_reads(bad.as_bytes(), "r.csv").unwrap_err();
        assert_eq!(e.position(), Some((3, 12)), "{e}");
        assert_eq!(
            e.to_string(),
            "r.csv:3:12 (column 'frequency_hz'): 0 Hz is outside the range of a carrier frequency, 1e8..1e10 Hz. Fix: write the carrier in hertz, e.g. 915e6 (not MHz or kHz), or leave the cell empty"
        );
        let (log, skipped) = read_reads_with(bad.as_bytes(), "r.csv", BadRows::Skip).unwrap();
        let good = "time_s,epc,rssi_dbm,frequency_hz\n0.1,aa,-60,915e6\n0.6,bb,-62,915e6\n";
        assert_eq!(log, read_reads(good.as_bytes(), "r.csv").unwrap());
        assert_eq!(skipped.n, 4);
        let aa: Epc = "aa".parse().unwrap();
        let bb: Epc = "bb".parse().unwrap();
        let cc: Epc = "cc".parse().unwrap();
        assert_eq!(
            (skipped.of(&aa), skipped.of(&bb), skipped.of(&cc)),
            (1, 1, 1)
        );
        // 'zz' is not hex: the row counts, but under no tag.
        assert_eq!(skipped.per_epc.len(), 3);
        let lines: Vec<usize> = skipped
            .first
            .iter()
            .map(|e| e.position().unwrap().0)
            .collect();
        assert_eq!(lines, [3, 4, 5, 6]);
        // Structure errors still refuse the file.
        let e =
            read_reads_with("time_s,epc\n1,aa,3\n".as_bytes(), "r.csv", BadRows::Skip).unwrap_err();
        assert_eq!(e.position().map(|p| p.0), Some(2));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Streaming in chunks of any size gives what the whole text gives.
        #[test]
        fn streaming_equals_whole_text(
            head in prop::sample::select(vec![
                "time_s,epc\n", "epc,time_s,rssi_dbm,note\n", "\u{feff}time_s, epc ,phase_rad\r\n", "",
            ]),
            body in "[0-9a-f.,\"\r\n \u{e9}\u{263a}eE+\\-]{0,160}",
            chunk in 1usize..24,
        ) {
            let text = format!("{head}{body}");
            let want = whole(&text);
            let got = streamed(text.as_bytes(), chunk);
            prop_assert!(same(&want, &got), "{:?}\nwhole: {:?}\nstream: {:?}", text, want, got);
        }
    }

    fn sample_log(n: usize) -> ReadLog {
        let mut log = ReadLog::new();
        for i in 0..n {
            let epc: tagtwin_core::Epc = format!("3034{:08x}", i % 37).parse().unwrap();
            let mut r = Read::new(i as f64 * 0.01, TagId(0));
            r.rssi_dbm = Some(-50.0 - (i % 20) as f64 * 0.5);
            r.phase_rad = Some((i as f64 * 0.37).rem_euclid(std::f64::consts::TAU));
            r.round = Some(i as u64 / 10);
            log.push(&epc, r);
        }
        log
    }

    fn gzip(bytes: &[u8]) -> Vec<u8> {
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        gz.write_all(bytes).unwrap();
        gz.finish().unwrap()
    }

    #[test]
    fn gz_round_trip_equals_plain() {
        let dir = tempfile::tempdir().unwrap();
        let log = sample_log(5000);
        let plain = dir.path().join("reads.csv");
        let gz = dir.path().join("reads.csv.gz");
        write_reads_file(&plain, &log).unwrap();
        write_reads_file(&gz, &log).unwrap();
        let gz_bytes = std::fs::read(&gz).unwrap();
        assert_eq!(gz_bytes[..2], [0x1f, 0x8b], "written compressed");
        assert!(gz_bytes.len() < std::fs::metadata(&plain).unwrap().len() as usize / 2);
        let from_plain = read_reads_file(&plain).unwrap();
        assert_eq!(from_plain, log);
        assert_eq!(read_reads_file(&gz).unwrap(), from_plain);
        // Recognised by its magic bytes whatever the name, from a reader too.
        let renamed = dir.path().join("reads.bin");
        std::fs::copy(&gz, &renamed).unwrap();
        assert_eq!(read_reads_file(&renamed).unwrap(), from_plain);
        assert_eq!(read_reads(gz_bytes.as_slice(), "x").unwrap(), from_plain);
        // Concatenated members (cat a.gz b.gz) are one stream.
        let text = std::fs::read(&plain).unwrap();
        let cut = text.iter().position(|&c| c == b'\n').unwrap() + 1 + 4000;
        let cut = cut + text[cut..].iter().position(|&c| c == b'\n').unwrap() + 1;
        let mut two = gzip(&text[..cut]);
        two.extend(gzip(&text[cut..]));
        assert_eq!(read_reads(two.as_slice(), "two.gz").unwrap(), from_plain);
    }

    #[test]
    fn gz_cut_short_is_an_error_naming_file_and_line_at_every_cut() {
        let mut text = Vec::new();
        write_reads(&mut text, &sample_log(300)).unwrap();
        let lines = text.iter().filter(|&&c| c == b'\n').count();
        let gz = gzip(&text);
        for cut in 0..gz.len() {
            let r = read_reads(&gz[..cut], "reads.csv.gz");
            let e = match r {
                Ok(log) => panic!(
                    "cut at {cut} of {} gave {} reads",
                    gz.len(),
                    log.reads.len()
                ),
                Err(e) => e,
            };
            let msg = e.to_string();
            assert!(msg.starts_with("reads.csv.gz"), "{msg}");
            match cut {
                0 => assert!(matches!(e, IoError::Empty { .. }), "{e:?}"),
                1 => assert!(msg.contains("gzip magic"), "{msg}"),
                _ => {
                    let IoError::Compressed { line, .. } = e else {
                        panic!("cut at {cut}: {e:?}")
                    };
                    assert!((1..=lines + 1).contains(&line), "{line}");
                    assert!(msg.contains("cut short"), "{msg}");
                }
            }
        }
        // Cut near the end: the line is where the data stops.
        let e = read_reads(&gz[..gz.len() - 8], "reads.csv.gz").unwrap_err();
        assert!(e.position().unwrap().0 > lines / 2, "{e}");
        // A flipped byte inside the data: never a silent log.
        let mut bad = gz.clone();
        let mid = bad.len() / 2;
        bad[mid] ^= 0x55;
        assert!(read_reads(bad.as_slice(), "reads.csv.gz").is_err());
        // Named .gz but plain text.
        let e = read_reads(&text[..], "reads.csv.gz").unwrap_err();
        assert!(
            e.to_string().contains("does not start with the gzip magic"),
            "{e}"
        );
    }
}
