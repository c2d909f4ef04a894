//! End-to-end tests of the `tagtwin` binary on bad input: tiny hand-written
//! files (they run in milliseconds), checking exit status, messages and that
//! nothing is written.

#![allow(clippy::unwrap_used)]

mod common;

use std::ffi::OsStr;
use std::fs;

use common::*;

// ---------------------------------------------------------------------------
// 3. bad input
// ---------------------------------------------------------------------------

#[test]
fn small_valid_dataset_localizes() {
    // The baseline the bad-input tests perturb: it must work.
    let s = Small::new();
    s.write("reads.csv", GOOD_READS);
    let r = s.localize("reads.csv", Some("trajectory.tum"), "device.toml", &[]);
    assert!(r.ok, "{}", r.describe());
    r.stdout_has(&["localized 2 of 2 tags", "3 reads placed, 0 dropped"]);
    assert_eq!(data_lines(&s.path("out/tags.csv")), 2);
    assert_no_tmp(&s.path("out"));
}

#[test]
fn reads_file_missing() {
    let s = Small::new();
    let r = s.localize_fails("nope.csv", Some("trajectory.tum"), "device.toml");
    r.stderr_has(&["nope.csv", "no such file"]);
}

#[test]
fn reads_path_is_a_directory() {
    let s = Small::new();
    fs::create_dir(s.path("readsdir")).unwrap();
    let r = s.localize_fails("readsdir", Some("trajectory.tum"), "device.toml");
    r.stderr_has(&["readsdir", "is a directory"]);
}

#[test]
fn reads_file_empty() {
    let s = Small::new();
    let r = s.bad_reads("");
    r.stderr_has(&["reads.csv", "empty"]);
}

#[test]
fn reads_bad_number_gives_line_col_and_column() {
    let s = Small::new();
    // 'abc' starts at character 14 of line 3.
    let r = s.bad_reads("time_s,epc,rssi_dbm\n0.5,3034aa01,-60\n1.5,3034aa01,abc\n");
    r.stderr_has(&[
        "reads.csv:3:14",
        "rssi_dbm",
        "'abc' is not a number",
        "Fix:",
    ]);
}

#[test]
fn reads_nan_is_rejected() {
    let s = Small::new();
    let r = s.bad_reads("time_s,epc,rssi_dbm\n0.5,3034aa01,-60\n1.5,3034aa01,NaN\n");
    r.stderr_has(&["reads.csv:3:14", "rssi_dbm", "'NaN' is not a finite number"]);
    // A NaN time too.
    let r = s.bad_reads("time_s,epc,rssi_dbm\nnan,3034aa01,-60\n");
    r.stderr_has(&["reads.csv:2:1", "time_s", "not a finite number"]);
}

#[test]
fn reads_missing_epc_column() {
    let s = Small::new();
    let r = s.bad_reads("time_s,tag,rssi_dbm\n0.5,3034aa01,-60\n");
    r.stderr_has(&[
        "reads.csv:1",
        "missing required column 'epc'",
        "'time_s', 'tag', 'rssi_dbm'",
    ]);
}

#[test]
fn reads_duplicate_header_column() {
    let s = Small::new();
    let r = s.bad_reads("time_s,epc,rssi_dbm,epc\n0.5,3034aa01,-60,3034aa01\n");
    r.stderr_has(&["reads.csv:1:21", "column 'epc' appears twice"]);
}

#[test]
fn reads_odd_length_epc() {
    let s = Small::new();
    let r = s.bad_reads("time_s,epc,rssi_dbm\n0.5,3034aa01,-60\n0.7,3034aa0,-60\n");
    r.stderr_has(&[
        "reads.csv:3:5",
        "epc",
        "3034aa0",
        "odd number of hex digits",
    ]);
}

#[test]
fn reads_crlf_and_bom_are_accepted() {
    let s = Small::new();
    let crlf = format!("\u{feff}{}", GOOD_READS.replace('\n', "\r\n"));
    assert!(crlf.as_bytes().starts_with(b"\xEF\xBB\xBF"));
    let reads = s.write("reads.csv", &crlf);
    let r = s.localize("reads.csv", Some("trajectory.tum"), "device.toml", &[]);
    assert!(r.ok, "{}", r.describe());
    r.stdout_has(&["localized 2 of 2 tags", "3 reads placed, 0 dropped"]);
    let tags = fs::read_to_string(s.path("out/tags.csv")).unwrap();
    assert!(
        tags.contains("3034aa01,") && tags.contains("3034aa02,"),
        "{tags}"
    );
    let r = ok([
        OsStr::new("inspect"),
        OsStr::new("--reads"),
        reads.as_os_str(),
        OsStr::new("--json"),
    ]);
    let insp = parse_json(&r);
    assert_eq!(insp["n_reads"].as_u64(), Some(3));
    assert_eq!(insp["n_tags"].as_u64(), Some(2));
}

const GAP_TRAJ: &str = "0 0 0 0 0 0 0 1\n\
1 0.1 0 0 0 0 0 1\n\
2 0.2 0 0 0 0 0 1\n\
10 0.3 0 0 0 0 0 1\n\
11 0.4 0 0 0 0 0 1\n";

/// Three of the six reads (t = 5, 6, 7) fall in the 2..10 s pose gap.
const GAP_READS: &str = "time_s,epc,rssi_dbm\n\
0.5,3034aa01,-60\n\
1.5,3034aa01,-62\n\
5,3034aa02,-55\n\
6,3034aa02,-57\n\
7,3034aa01,-57\n\
10.5,3034aa02,-50\n";

#[test]
fn reads_in_a_pose_gap_are_dropped_and_counted() {
    let s = Small::new();
    s.write("gap.tum", GAP_TRAJ);
    s.write("reads.csv", GAP_READS);
    let r = s.localize("reads.csv", Some("gap.tum"), "device.toml", &[]);
    assert!(r.ok, "{}", r.describe());
    r.stdout_has(&[
        "3 reads placed, 3 dropped",
        "dropped 3 reads: in a trajectory gap",
    ]);
    assert_eq!(data_lines(&s.path("out/tags.csv")), 2);

    let r = s.localize(
        "reads.csv",
        Some("gap.tum"),
        "device.toml",
        &["--max-gap-s", "100"],
    );
    assert!(r.ok, "{}", r.describe());
    r.stdout_has(&["6 reads placed, 0 dropped"]);
    assert!(
        !r.stdout.contains("in a trajectory gap"),
        "{}",
        r.describe()
    );
}

#[test]
fn reads_outside_the_trajectory_fail_with_both_spans() {
    let s = Small::new();
    s.write(
        "reads.csv",
        "time_s,epc,rssi_dbm\n100,3034aa01,-60\n101.5,3034aa01,-62\n102,3034aa02,-55\n",
    );
    let r = s.localize_fails("reads.csv", Some("trajectory.tum"), "device.toml");
    r.stderr_has(&[
        "reads.csv",
        "none of the 3 reads falls inside the trajectory",
        "100.000..102.000",
        "0.000..3.000",
        "time_offset_s",
    ]);
}

#[test]
fn tum_unsorted_timestamps_name_file_and_line() {
    let s = Small::new();
    s.write("reads.csv", GOOD_READS);
    s.write(
        "unsorted.tum",
        "# t x y z qx qy qz qw\n0 0 0 0 0 0 0 1\n2 0.1 0 0 0 0 0 1\n1 0.2 0 0 0 0 0 1\n",
    );
    let r = s.localize_fails("reads.csv", Some("unsorted.tum"), "device.toml");
    r.stderr_has(&["unsorted.tum:4:1", "timestamp", "unsorted", "line 3"]);
}

#[test]
fn device_typo_key_names_file_line_col() {
    let s = Small::new();
    s.write("reads.csv", GOOD_READS);
    s.write(
        "typo.toml",
        "[reader]\ntime_offset_s = 0.0\nphase_perod_rad = 6.28\n",
    );
    let r = s.localize_fails("reads.csv", Some("trajectory.tum"), "typo.toml");
    r.stderr_has(&["typo.toml:3:1", "phase_perod_rad", "phase_period_rad"]);
}

#[test]
fn localize_out_is_a_directory() {
    let s = Small::new();
    s.write("reads.csv", GOOD_READS);
    let outdir = s.path("outdir");
    fs::create_dir(&outdir).unwrap();
    let r = fails([
        OsStr::new("localize"),
        OsStr::new("--reads"),
        s.path("reads.csv").as_os_str(),
        OsStr::new("--trajectory"),
        s.path("trajectory.tum").as_os_str(),
        OsStr::new("--device"),
        s.path("device.toml").as_os_str(),
        OsStr::new("--out"),
        outdir.as_os_str(),
    ]);
    r.stderr_has(&["outdir", "is a directory"]);
    assert!(
        entries(&outdir).is_empty(),
        "localize wrote into the --out directory"
    );
    assert_no_tmp(s.dir.path());
}

#[test]
fn simulate_out_is_a_regular_file() {
    let tmp = tempfile::tempdir().unwrap();
    let f = write(tmp.path(), "afile", "keep me\n");
    let r = fails([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        f.as_os_str(),
    ]);
    r.stderr_has(&["afile", "not a directory"]);
    assert_eq!(
        fs::read_to_string(&f).unwrap(),
        "keep me\n",
        "the file given as --out was changed"
    );
    assert_eq!(entries(tmp.path()), vec!["afile".to_string()]);
}

#[test]
fn localize_without_trajectory_suggests_it() {
    let s = Small::new();
    s.write("reads.csv", GOOD_READS);
    let r = s.localize_fails("reads.csv", None, "device.toml");
    r.stderr_has(&["reads.csv", "antenna_x", "--trajectory"]);
}
