//! reads.csv: layout tolerance, exact error positions, round trip.
#![allow(clippy::unwrap_used)]

use tagtwin_core::{Epc, Read, ReadLog, TagId};
use tagtwin_io::{IoError, read_reads, write_reads};

fn parse(s: &str) -> Result<ReadLog, IoError> {
    read_reads(s.as_bytes(), "reads.csv")
}

/// (line, col, column) of a `Bad` error.
fn pos(e: &IoError) -> (usize, usize, Option<String>) {
    match e {
        IoError::Bad {
            line, col, column, ..
        } => (*line, *col, column.clone()),
        other => panic!("expected Bad, got {other:?}"),
    }
}

#[test]
fn any_order_unknown_columns_empty_cells() {
    let log =
        parse("note,rssi_dbm,epc,time_s,antenna\nhello,-60.5,AABB,1.5,2\n,,aabb,0.5,\n").unwrap();
    assert_eq!(log.epcs.len(), 1);
    assert_eq!(log.reads.len(), 2);
    assert_eq!(log.reads[0].time_s, 1.5);
    assert_eq!(log.reads[0].antenna, 2);
    assert_eq!(log.reads[0].rssi_dbm, Some(-60.5));
    assert_eq!(log.reads[1].antenna, 1);
    assert_eq!(log.reads[1].rssi_dbm, None);
    // File order is kept (not sorted).
    assert_eq!(log.reads[1].time_s, 0.5);
}

#[test]
fn bom_crlf_quotes_blank_lines() {
    let text =
        "\u{feff}time_s,epc,phase_rad\r\n\r\n\"1.0\",\"aa\",\" 2.5\"\r\n  2.0 , bb ,  \r\n\r\n";
    let log = parse(text).unwrap();
    assert_eq!(log.reads.len(), 2);
    assert_eq!(log.reads[0].phase_rad, Some(2.5));
    assert_eq!(log.reads[1].phase_rad, None);
    assert_eq!(log.epcs[1], "bb".parse::<Epc>().unwrap());
    // Blank lines keep line numbers: the bad cell is on line 6.
    let e = parse("time_s,epc\n\n1,aa\n\r\n\n2,zz\n").unwrap_err();
    assert_eq!(pos(&e), (6, 3, Some("epc".into())));
}

#[test]
fn all_optional_columns() {
    let text = "time_s,epc,antenna,rssi_dbm,phase_rad,frequency_hz,tx_power_dbm,round,pan_rad,tilt_rad,antenna_x,antenna_y,antenna_z\n\
                1,aa,3,-50,1.25,915e6,30,7,0.1,-0.2,1,2,3\n";
    let r = &parse(text).unwrap().reads[0];
    assert_eq!(r.antenna, 3);
    assert_eq!(r.frequency_hz, Some(915e6));
    assert_eq!(r.tx_power_dbm, Some(30.0));
    assert_eq!(r.round, Some(7));
    assert_eq!(r.pan_rad, Some(0.1));
    assert_eq!(r.tilt_rad, Some(-0.2));
    assert_eq!(r.antenna_in_world, Some([1.0, 2.0, 3.0]));
}

#[test]
fn bad_number_position_and_message() {
    let e = parse("time_s,epc,rssi_dbm\n1,aa,-50\n2,aa,abc\n").unwrap_err();
    assert_eq!(pos(&e), (3, 6, Some("rssi_dbm".into())));
    let msg = e.to_string();
    assert!(
        msg.starts_with("reads.csv:3:6 (column 'rssi_dbm'): 'abc' is not a number. Fix:"),
        "{msg}"
    );
}

#[test]
fn nan_and_inf_rejected() {
    let e = parse("epc,time_s\naa,NaN\n").unwrap_err();
    assert_eq!(pos(&e), (2, 4, Some("time_s".into())));
    assert!(e.to_string().contains("not a finite number"));
    let e = parse("epc,time_s,phase_rad\naa,1,inf\n").unwrap_err();
    assert_eq!(pos(&e), (2, 6, Some("phase_rad".into())));
}

#[test]
fn missing_required_column() {
    let e = parse("time_s,rssi_dbm\n1,2\n").unwrap_err();
    match &e {
        IoError::MissingColumn { column, found, .. } => {
            assert_eq!(column, "epc");
            assert_eq!(found, &vec!["time_s".to_string(), "rssi_dbm".to_string()]);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(e.position(), Some((1, 1)));
    assert!(e.to_string().contains("'time_s', 'rssi_dbm'"));
}

#[test]
fn duplicate_header() {
    let e = parse("time_s,epc, time_s\n1,aa,2\n").unwrap_err();
    match e {
        IoError::DuplicateColumn {
            column, line, col, ..
        } => {
            assert_eq!((column.as_str(), line, col), ("time_s", 1, 13));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn odd_length_epc() {
    let e = parse("time_s,epc\n1,aa\n2,abc\n").unwrap_err();
    assert_eq!(pos(&e), (3, 3, Some("epc".into())));
    assert!(e.to_string().contains("odd number of hex digits"));
    let e = parse("time_s,epc\n1,a g\n").unwrap_err();
    assert_eq!(pos(&e), (2, 3, Some("epc".into())));
}

#[test]
fn wrong_field_count() {
    let e = parse("time_s,epc,rssi_dbm\n1,aa,-5\n2,bb,-6,7\n").unwrap_err();
    assert_eq!(pos(&e), (3, 9, None));
    assert!(e.to_string().contains("4 fields but the header has 3"));
    let e = parse("time_s,epc,rssi_dbm\n1,aa\n").unwrap_err();
    assert_eq!(pos(&e), (2, 5, Some("rssi_dbm".into())));
}

#[test]
fn integers_and_partial_antenna_position() {
    let e = parse("time_s,epc,antenna\n1,aa,0\n").unwrap_err();
    assert_eq!(pos(&e), (2, 6, Some("antenna".into())));
    let e = parse("time_s,epc,round\n1,aa,-1\n").unwrap_err();
    assert_eq!(pos(&e), (2, 6, Some("round".into())));
    let e = parse("time_s,epc,antenna_x,antenna_y,antenna_z\n1,aa,1,,3\n").unwrap_err();
    assert_eq!(pos(&e), (2, 8, Some("antenna_y".into())));
}

#[test]
fn empty_inputs() {
    assert!(matches!(parse(""), Err(IoError::Empty { .. })));
    assert!(matches!(parse("\u{feff}\n \n"), Err(IoError::Empty { .. })));
    assert_eq!(parse("time_s,epc\n").unwrap().reads.len(), 0);
    assert!(matches!(
        read_reads(&b"time_s,epc\n1,\xff\n"[..], "r.csv"),
        Err(IoError::NotUtf8 { line: 2, .. })
    ));
}

#[test]
fn round_trip_exact() {
    let mut log = ReadLog::new();
    let a: Epc = "3034ABCD00000001".parse().unwrap();
    let b: Epc = "e280".parse().unwrap();
    let mut r = Read::new(0.1 + 0.2, TagId(0));
    r.rssi_dbm = Some(-61.123456789012345);
    r.phase_rad = Some(std::f64::consts::PI);
    r.round = Some(12);
    // Exact at the ends of the coordinate range too (1e300 is refused).
    r.antenna_in_world = Some([1e-9, -0.0, -9999.123456789012]);
    log.push(&a, r);
    let mut r = Read::new(-5.0, TagId(0));
    r.antenna = 4;
    r.frequency_hz = Some(902.75e6);
    r.tx_power_dbm = Some(31.5);
    r.pan_rad = Some(0.3);
    r.tilt_rad = Some(f64::MIN_POSITIVE);
    log.push(&b, r);
    log.push(&a, Read::new(7.0, TagId(0)));
    let mut out = Vec::new();
    write_reads(&mut out, &log).unwrap();
    let back = read_reads(out.as_slice(), "out.csv").unwrap();
    assert_eq!(back, log);
    // Only present optional columns are written.
    let mut minimal = ReadLog::new();
    minimal.push(&a, Read::new(1.0, TagId(0)));
    let mut out = Vec::new();
    write_reads(&mut out, &minimal).unwrap();
    assert_eq!(
        String::from_utf8(out).unwrap(),
        "time_s,epc\n1,3034abcd00000001\n"
    );
}

#[test]
fn file_checks() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.csv");
    assert!(matches!(
        tagtwin_io::read_reads_file(&missing),
        Err(IoError::NotFound { .. })
    ));
    assert!(matches!(
        tagtwin_io::read_reads_file(dir.path()),
        Err(IoError::IsDirectory { .. })
    ));
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "\u{feff}  \n").unwrap();
    assert!(matches!(
        tagtwin_io::read_reads_file(&empty),
        Err(IoError::Empty { .. })
    ));
    let p = dir.path().join("r.csv");
    let mut log = ReadLog::new();
    log.push(&"aa".parse().unwrap(), Read::new(1.0, TagId(0)));
    tagtwin_io::write_reads_file(&p, &log).unwrap();
    assert_eq!(tagtwin_io::read_reads_file(&p).unwrap(), log);
    let e = tagtwin_io::read_reads_file(&p).map(|_| ()).and_then(|_| {
        std::fs::write(&p, "time_s,epc\nx,aa\n").unwrap();
        tagtwin_io::read_reads_file(&p).map(|_| ())
    });
    let msg = e.unwrap_err().to_string();
    assert!(
        msg.starts_with(&format!("{}:2:1 (column 'time_s')", p.display())),
        "{msg}"
    );
}
