//! End-to-end tests of the `tagtwin` binary: every subcommand run as a user
//! would, checking exit status, messages and the files written.
//!
//! Bad-input tests use tiny hand-written files, so they run in milliseconds;
//! only the happy path and the `--config` test simulate `retail-rack`.

#![allow(clippy::unwrap_used)]

mod common;

use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;
use serde_json::Value;

// ---------------------------------------------------------------------------
// helpers
// ---------------------------------------------------------------------------

/// `tagtwin eval --truth truth --tags tags --json`, which must succeed,
/// and its parsed output.
fn eval_json(truth: &Path, tags: &Path) -> (Run, Value) {
    let r = ok([
        OsStr::new("eval"),
        OsStr::new("--truth"),
        truth.as_os_str(),
        OsStr::new("--tags"),
        tags.as_os_str(),
        OsStr::new("--json"),
    ]);
    let ev = parse_json(&r);
    (r, ev)
}

/// The pooled ("all") summary's mean 3D error of an `eval --json` output.
fn overall_mean_3d(ev: &Value) -> f64 {
    let summary = ev["summary"].as_array().expect("summary array");
    let all = summary
        .iter()
        .find(|s| s["method"] == "all")
        .unwrap_or_else(|| summary.last().expect("non-empty summary"));
    all["error_3d"]["mean_m"].as_f64().expect("error_3d.mean_m")
}

const DATASET_FILES: [&str; 7] = [
    "reads.csv",
    "trajectory.tum",
    "trajectory_true.tum",
    "truth.csv",
    "device.toml",
    "markers.csv",
    "scene.json",
];

/// A small hand-written dataset: a 4 s straight walk, a device with one
/// antenna, and readers' files written by each test.
struct Small {
    dir: tempfile::TempDir,
}

const TRAJ: &str = "# timestamp tx ty tz qx qy qz qw\n\
0 0 0 0 0 0 0 1\n\
1 0.1 0 0 0 0 0 1\n\
2 0.2 0 0 0 0 0 1\n\
3 0.3 0 0 0 0 0 1\n";

const DEVICE: &str = "[reader]\ntime_offset_s = 0.0\n\n[[antenna]]\nport = 1\n";

const GOOD_READS: &str = "time_s,epc,rssi_dbm\n\
0.5,3034aa01,-60\n\
1.5,3034aa01,-62\n\
2.5,3034aa02,-55\n";

impl Small {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "trajectory.tum", TRAJ);
        write(dir.path(), "device.toml", DEVICE);
        Small { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn write(&self, name: &str, content: impl AsRef<[u8]>) -> PathBuf {
        write(self.dir.path(), name, content)
    }

    /// `localize` with the given reads, trajectory and device file names
    /// (trajectory optional), into `out/tags.csv`, plus extra flags.
    fn localize(&self, reads: &str, traj: Option<&str>, device: &str, extra: &[&str]) -> Run {
        let mut args: Vec<PathBuf> = vec!["localize".into(), "--reads".into(), self.path(reads)];
        if let Some(t) = traj {
            args.push("--trajectory".into());
            args.push(self.path(t));
        }
        args.extend(["--device".into(), self.path(device)]);
        args.extend(["--out".into(), self.path("out").join("tags.csv")]);
        args.extend(extra.iter().map(PathBuf::from));
        tagtwin(&args)
    }

    /// `localize` that must fail cleanly and write nothing.
    fn localize_fails(&self, reads: &str, traj: Option<&str>, device: &str) -> Run {
        let r = self.localize(reads, traj, device, &[]);
        assert!(!r.ok, "expected failure\n{}", r.describe());
        assert_eq!(r.code, Some(1), "expected exit code 1\n{}", r.describe());
        assert!(
            r.stderr.starts_with("error: "),
            "no 'error: ' message\n{}",
            r.describe()
        );
        let out = self.path("out").join("tags.csv");
        assert!(
            !out.exists(),
            "{} was written by a failed run\n{}",
            out.display(),
            r.describe()
        );
        assert_no_tmp(self.dir.path());
        assert_no_tmp(&self.path("out"));
        r
    }

    /// Reads `content` as reads.csv must be rejected; returns the run.
    fn bad_reads(&self, content: impl AsRef<[u8]>) -> Run {
        self.write("reads.csv", content);
        self.localize_fails("reads.csv", Some("trajectory.tum"), "device.toml")
    }
}

// ---------------------------------------------------------------------------
// 1. happy path
// ---------------------------------------------------------------------------

fn simulate_into(dir: &Path, seed: u64) -> Run {
    let r = tagtwin([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        dir.as_os_str(),
        OsStr::new("--seed"),
        OsStr::new(&seed.to_string()),
    ]);
    assert!(r.ok, "simulate failed\n{}", r.describe());
    r
}

/// The number of distinct EPCs in a reads.csv.
fn distinct_epcs(reads: &Path) -> usize {
    let text = fs::read_to_string(reads).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "epc").unwrap();
    let epcs: std::collections::HashSet<&str> =
        lines.filter_map(|l| l.split(',').nth(col)).collect();
    epcs.len()
}

#[test]
fn simulate_inspect_localize_eval_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    // The three simulations are independent: run them side by side.
    let (ra, rb, rc) = std::thread::scope(|s| {
        let ha = s.spawn(|| simulate_into(&a, 3));
        let hb = s.spawn(|| simulate_into(&b, 3));
        let hc = s.spawn(|| simulate_into(&c, 4));
        (ha.join().unwrap(), hb.join().unwrap(), hc.join().unwrap())
    });
    ra.stdout_has(&["retail-rack", "seed 3", "40 tags"]);
    rb.stdout_has(&["seed 3"]);
    rc.stdout_has(&["seed 4"]);

    for f in DATASET_FILES {
        let pa = a.join(f);
        assert!(pa.is_file(), "simulate did not write {f}");
        assert!(fs::metadata(&pa).unwrap().len() > 0, "{f} is empty");
        assert_eq!(
            fs::read(&pa).unwrap(),
            fs::read(b.join(f)).unwrap(),
            "{f} differs between two runs with seed 3"
        );
    }
    assert_no_tmp(&a);
    assert_ne!(
        fs::read(a.join("reads.csv")).unwrap(),
        fs::read(c.join("reads.csv")).unwrap(),
        "seeds 3 and 4 gave the same reads.csv"
    );
    let scene: Value =
        serde_json::from_str(&fs::read_to_string(a.join("scene.json")).unwrap()).unwrap();
    assert_eq!(scene["scenario"], "retail-rack");
    assert_eq!(scene["seed"], 3);
    assert_eq!(data_lines(&a.join("truth.csv")), 40);

    // inspect --json
    let n_lines = data_lines(&a.join("reads.csv"));
    assert!(n_lines > 100, "only {n_lines} reads simulated");
    let r = ok([
        OsStr::new("inspect"),
        OsStr::new("--reads"),
        a.join("reads.csv").as_os_str(),
        OsStr::new("--trajectory"),
        a.join("trajectory.tum").as_os_str(),
        OsStr::new("--device"),
        a.join("device.toml").as_os_str(),
        OsStr::new("--json"),
    ]);
    let insp = parse_json(&r);
    assert_eq!(
        insp["n_reads"].as_u64(),
        Some(n_lines as u64),
        "inspect n_reads vs reads.csv lines"
    );
    // Every tag of the truth that the reader heard: the presets draw the
    // reader's and tags' link constants per scan, so a weak draw can leave
    // a tag unread (seed 3 hears 35 of the 40).
    let heard = distinct_epcs(&a.join("reads.csv"));
    assert!((30..=40).contains(&heard), "{heard} of 40 tags heard");
    assert_eq!(insp["n_tags"].as_u64(), Some(heard as u64));

    // localize
    let tags = a.join("tags.csv");
    let r = ok([
        OsStr::new("localize"),
        OsStr::new("--reads"),
        a.join("reads.csv").as_os_str(),
        OsStr::new("--trajectory"),
        a.join("trajectory.tum").as_os_str(),
        OsStr::new("--device"),
        a.join("device.toml").as_os_str(),
        OsStr::new("--out"),
        tags.as_os_str(),
    ]);
    let localized = format!("localized {heard} of {heard} tags");
    r.stdout_has(&[localized.as_str(), "wrote"]);
    let text = fs::read_to_string(&tags).unwrap();
    assert!(
        text.starts_with("epc,x,y,z"),
        "tags.csv header: {:?}",
        text.lines().next()
    );
    assert_eq!(
        text.lines().count(),
        heard + 1,
        "tags.csv should have a header and a row per tag heard"
    );
    assert_no_tmp(&a);

    // eval --json
    let (_, ev) = eval_json(&a.join("truth.csv"), &tags);
    assert_eq!(ev["tags"].as_array().map(Vec::len), Some(heard));
    assert_eq!(ev["missing"].as_array().map(Vec::len), Some(40 - heard));
    let mean = overall_mean_3d(&ev);
    assert!(
        mean.is_finite() && mean < 1.0,
        "overall mean 3D error {mean} m is not below 1 m"
    );

    // eval --plot
    let png = a.join("e.png");
    let r = ok([
        OsStr::new("eval"),
        OsStr::new("--truth"),
        a.join("truth.csv").as_os_str(),
        OsStr::new("--tags"),
        tags.as_os_str(),
        OsStr::new("--plot"),
        png.as_os_str(),
    ]);
    r.stdout_has(&["Summary"]).stderr_has(&["e.png", "e.svg"]);
    let bytes = fs::read(&png).unwrap();
    assert!(
        bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
        "e.png has no PNG signature"
    );
    let svg = fs::read_to_string(a.join("e.svg")).unwrap();
    assert!(svg.contains("<svg"), "e.svg is not an SVG");
    assert_no_tmp(&a);
}

// ---------------------------------------------------------------------------
// 2. simulate: scenarios and --config
// ---------------------------------------------------------------------------

/// The `x,y,z,sx,sy,sz` cells of a tags.csv, by EPC.
fn tag_cells(path: &Path) -> Vec<(String, [f64; 6])> {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let cols = ["x", "y", "z", "sigma_x", "sigma_y", "sigma_z"].map(col);
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            (
                cells[col("epc")].to_string(),
                cols.map(|i| cells[i].parse::<f64>().unwrap()),
            )
        })
        .collect()
}

#[test]
fn pose_sigma_widens_every_sigma_and_keeps_the_positions() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // Under the physics sar models: the coverage figures below are about
    // the trajectory's drift, which the unmodelled physics would swamp.
    let physics = modelled_physics(d);
    let r = tagtwin([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        d.as_os_str(),
        OsStr::new("--seed"),
        OsStr::new("1"),
        OsStr::new("--config"),
        physics.as_os_str(),
    ]);
    assert!(r.ok, "simulate failed\n{}", r.describe());
    let run = |sigma: &str| {
        let out = d.join(format!("tags_{sigma}.csv"));
        ok([
            OsStr::new("localize"),
            OsStr::new("--reads"),
            d.join("reads.csv").as_os_str(),
            OsStr::new("--trajectory"),
            d.join("trajectory.tum").as_os_str(),
            OsStr::new("--device"),
            d.join("device.toml").as_os_str(),
            OsStr::new("--method"),
            OsStr::new("sar"),
            OsStr::new("--pose-sigma-m"),
            OsStr::new(sigma),
            OsStr::new("--out"),
            out.as_os_str(),
        ]);
        out
    };
    let (plain, widened) = (run("0"), run("0.03"));
    let (a, b) = (tag_cells(&plain), tag_cells(&widened));
    assert_eq!(a.len(), 40);
    for ((ea, va), (eb, vb)) in a.iter().zip(&b) {
        assert_eq!(ea, eb);
        for k in 0..3 {
            assert_eq!(va[k], vb[k], "{ea}: position changed");
            let want = va[3 + k].hypot(0.03);
            assert!(
                (vb[3 + k] - want).abs() < 1e-6,
                "{ea}: sigma {} vs {want}",
                vb[3 + k]
            );
        }
    }
    // The estimated trajectory drifts (4.9 cm APE RMSE): the plain sigmas
    // undercover (32.5 % within 2 sigma, seed 1), 3 cm of pose sigma
    // (about that APE per axis) brings them to 97.5 %.
    let within_2 = |p: &Path| {
        let (_, ev) = eval_json(&d.join("truth.csv"), p);
        ev["summary"][0]["coverage"]["within_2"].as_f64().unwrap()
    };
    let (c0, c3) = (within_2(&plain), within_2(&widened));
    assert!(c0 < 0.5 && c3 > 0.85, "within 2 sigma: {c0} -> {c3}");
    fails([
        "localize",
        "--reads",
        "r.csv",
        "--device",
        "d.toml",
        "--out",
        "o.csv",
        "--pose-sigma-m=-1",
    ])
    .stderr_has(&["--pose-sigma-m must be within 0..10 m"]);
}

#[test]
fn simulate_list_names_the_five_scenarios() {
    let r = ok(["simulate", "--list"]);
    for name in [
        "retail-rack",
        "rack-calibration",
        "shelf-markers",
        "store",
        "pan-tilt-scene",
    ] {
        assert!(
            r.stdout.lines().any(|l| l.starts_with(name)),
            "--list lacks a line for {name}\n{}",
            r.describe()
        );
    }
    assert_eq!(
        r.stdout.lines().filter(|l| !l.trim().is_empty()).count(),
        5,
        "{}",
        r.describe()
    );
}

#[test]
fn simulate_unknown_scenario_lists_valid_names() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let r = fails([
        OsStr::new("simulate"),
        OsStr::new("no-such-scene"),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    r.stderr_has(&[
        "no-such-scene",
        "retail-rack",
        "rack-calibration",
        "shelf-markers",
        "store",
    ]);
    assert!(!out.exists(), "a failed simulate created {}", out.display());
}

#[test]
fn simulate_config_unknown_key_names_file_and_key() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = write(tmp.path(), "sim-typo.toml", "multipth = false\n");
    let out = tmp.path().join("d");
    let r = fails([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        out.as_os_str(),
        OsStr::new("--config"),
        cfg.as_os_str(),
    ]);
    r.stderr_has(&["sim-typo.toml", "multipth", "multipath"]);
    assert!(!out.exists(), "a failed simulate created {}", out.display());

    // A misspelt key inside a table is named too.
    let cfg2 = write(tmp.path(), "sim-typo2.toml", "[link]\ntx_powr_dbm = 20\n");
    let r = fails([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        out.as_os_str(),
        OsStr::new("--config"),
        cfg2.as_os_str(),
    ]);
    r.stderr_has(&["sim-typo2.toml", "tx_powr_dbm"]);
    assert!(!out.exists());
}

#[test]
fn simulate_config_multipath_false_works() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = write(tmp.path(), "sim.toml", "multipath = false\n");
    let out = tmp.path().join("d");
    let r = tagtwin([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        out.as_os_str(),
        OsStr::new("--config"),
        cfg.as_os_str(),
    ]);
    assert!(r.ok, "{}", r.describe());
    r.stdout_has(&["retail-rack", "40 tags"]);
    for f in DATASET_FILES {
        assert!(out.join(f).is_file(), "simulate --config did not write {f}");
    }
    let scene: Value =
        serde_json::from_str(&fs::read_to_string(out.join("scene.json")).unwrap()).unwrap();
    assert_eq!(
        scene["config"]["multipath"],
        Value::Bool(false),
        "scene.json does not record the override"
    );
    assert!(data_lines(&out.join("reads.csv")) > 0);
}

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

// ---------------------------------------------------------------------------
// 4. real data (shared folder)
// ---------------------------------------------------------------------------

fn shared_root() -> Option<PathBuf> {
    let root = std::env::var_os("TAGTWIN_SHARED_DATA")
        .map_or_else(|| PathBuf::from("/work/shared/data"), PathBuf::from);
    if root.join("adarf").is_dir() {
        Some(root)
    } else {
        skip_missing_data(&format!(
            "shared data not found at {}",
            root.join("adarf").display()
        ));
        None
    }
}

#[test]
fn import_adarf_then_localize_and_eval_without_trajectory() {
    let Some(root) = shared_root() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("adarf");
    let r = ok([
        OsStr::new("import"),
        OsStr::new("adarf"),
        root.join("adarf/181219-05-50-8").as_os_str(),
        OsStr::new("--out"),
        d.as_os_str(),
    ]);
    r.stdout_has(&["imported", "(3 in the truth)"]);
    for f in ["reads.csv", "device.toml", "truth.csv"] {
        assert!(d.join(f).is_file(), "import adarf did not write {f}");
    }
    assert_eq!(
        data_lines(&d.join("truth.csv")),
        3,
        "truth.csv should list 3 tags"
    );
    let header = fs::read_to_string(d.join("reads.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert!(
        header.contains("antenna_x"),
        "AdaRF reads should carry antenna_x: {header}"
    );
    assert_no_tmp(&d);

    let tags = d.join("tags.csv");
    let r = ok([
        OsStr::new("localize"),
        OsStr::new("--reads"),
        d.join("reads.csv").as_os_str(),
        OsStr::new("--device"),
        d.join("device.toml").as_os_str(),
        OsStr::new("--out"),
        tags.as_os_str(),
    ]);
    r.stdout_has(&["localized", "wrote"]);
    assert!(data_lines(&tags) >= 3, "tags.csv should have a row per tag");

    let (r, ev) = eval_json(&d.join("truth.csv"), &tags);
    assert!(
        ev["summary"].as_array().is_some_and(|s| !s.is_empty()),
        "{}",
        r.describe()
    );
    let compared = ev["tags"].as_array().map_or(0, Vec::len);
    assert!(compared >= 1, "eval compared no tag\n{}", r.describe());
    assert!(overall_mean_3d(&ev).is_finite());
}

/// Phase SAR on the four AdaRF rail experiments, localized in the rail's
/// plane (z fixed, range y >= 0). Measured mean 2-D errors (2026-12-15):
/// 0.166, 0.110, 0.150, 0.327 m; x alone is within a few cm. The issue's
/// target is 5 cm: multipath and tag coupling bias the range (see
/// README). The bounds are the measured values plus 25 %, a regression
/// guard, not the goal.
#[test]
fn adarf_sar_errors_stay_at_the_measured_level() {
    let Some(root) = shared_root() else { return };
    let tmp = tempfile::tempdir().unwrap();
    for (exp, bound) in [
        ("181219-05-50-8", 0.21),
        ("190110-09-50-8", 0.14),
        ("190115-25-50-8", 0.19),
        ("190118-03-50-8", 0.41),
    ] {
        let d = tmp.path().join(exp);
        ok([
            OsStr::new("import"),
            OsStr::new("adarf"),
            root.join("adarf").join(exp).as_os_str(),
            OsStr::new("--out"),
            d.as_os_str(),
        ]);
        let tags = d.join("tags.csv");
        ok([
            OsStr::new("localize"),
            OsStr::new("--reads"),
            d.join("reads.csv").as_os_str(),
            OsStr::new("--device"),
            d.join("device.toml").as_os_str(),
            OsStr::new("--method"),
            OsStr::new("sar"),
            OsStr::new("--region"),
            OsStr::new("-2,0,0,3,3,0"),
            OsStr::new("--out"),
            tags.as_os_str(),
        ]);
        let (r, ev) = eval_json(&d.join("truth.csv"), &tags);
        let rows = ev["tags"].as_array().unwrap();
        let truth_n = data_lines(&d.join("truth.csv"));
        assert_eq!(rows.len(), truth_n, "{exp}: every truth tag compared");
        let summary = ev["summary"].as_array().unwrap();
        let all = summary
            .iter()
            .find(|s| s["method"] == "sar")
            .unwrap_or_else(|| panic!("{exp}: no sar summary\n{}", r.describe()));
        let mean2d = all["error_2d"]["mean_m"].as_f64().unwrap();
        eprintln!("{exp}: mean 2-D error {mean2d:.3} m");
        assert!(
            mean2d < bound,
            "{exp}: mean 2-D error {mean2d:.3} m >= {bound} m"
        );
    }
}

#[test]
fn import_impinj_folder_has_four_ports() {
    let Some(root) = shared_root() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("impinj");
    let r = ok([
        OsStr::new("import"),
        OsStr::new("impinj"),
        root.join("impinj-r420/Test6").as_os_str(),
        OsStr::new("--out"),
        d.as_os_str(),
    ]);
    r.stdout_has(&["imported"]);
    assert!(d.join("device.toml").is_file());
    let text = fs::read_to_string(d.join("reads.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "antenna")
        .expect("reads.csv has an antenna column");
    let mut ports: Vec<&str> = lines.filter_map(|l| l.split(',').nth(col)).collect();
    ports.sort_unstable();
    ports.dedup();
    assert_eq!(ports.len(), 4, "antenna ports seen: {ports:?}");
    assert_no_tmp(&d);
}

// ---------------------------------------------------------------------------
// extras
// ---------------------------------------------------------------------------

#[test]
fn every_subcommand_has_help() {
    let r = ok(["--help"]);
    for sub in ["simulate", "import", "inspect", "localize", "eval", "demo"] {
        assert!(
            r.stdout.contains(sub),
            "top-level --help lacks {sub}\n{}",
            r.describe()
        );
        let h = ok([sub, "--help"]);
        h.stdout_has(&["Usage: tagtwin", sub]);
    }
}

#[test]
fn simulate_print_config_round_trips_as_config() {
    let tmp = tempfile::tempdir().unwrap();
    let r = ok(["simulate", "retail-rack", "--print-config"]);
    r.stdout_has(&["multipath = true", "[link]"]);
    let cfg = write(tmp.path(), "printed.toml", &r.stdout);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    ok([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        a.as_os_str(),
        OsStr::new("--config"),
        cfg.as_os_str(),
    ]);
    simulate_into(&b, 1);
    assert_eq!(
        fs::read(a.join("reads.csv")).unwrap(),
        fs::read(b.join("reads.csv")).unwrap(),
        "the printed default settings do not reproduce the default simulation"
    );
}

#[test]
fn failed_localize_leaves_an_existing_output_untouched() {
    let s = Small::new();
    fs::create_dir(s.path("out")).unwrap();
    let old = s.write("out/tags.csv", "previous result\n");
    s.write("reads.csv", "time_s,epc,rssi_dbm\n0.5,3034aa01,oops\n");
    let r = s.localize("reads.csv", Some("trajectory.tum"), "device.toml", &[]);
    assert!(!r.ok, "{}", r.describe());
    r.stderr_has(&["reads.csv:2:14", "'oops' is not a number"]);
    assert_eq!(fs::read_to_string(&old).unwrap(), "previous result\n");
    assert_no_tmp(&s.path("out"));
}

#[test]
fn eval_plot_with_nothing_to_compare_fails_without_files() {
    let tmp = tempfile::tempdir().unwrap();
    let truth = write(tmp.path(), "truth.csv", "epc,x,y,z\n3034aa01,0,0,0\n");
    let tags = write(
        tmp.path(),
        "tags.csv",
        "epc,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,note\n3034aa01,,,,,,,0,centroid,no reads\n",
    );
    let png = tmp.path().join("plots").join("e.png");
    let r = fails([
        OsStr::new("eval"),
        OsStr::new("--truth"),
        truth.as_os_str(),
        OsStr::new("--tags"),
        tags.as_os_str(),
        OsStr::new("--plot"),
        png.as_os_str(),
    ]);
    r.stderr_has(&["e.png", "no estimate could be compared"]);
    assert!(
        !png.exists() && !png.with_extension("svg").exists(),
        "a failed plot left files"
    );
    assert_no_tmp(&tmp.path().join("plots"));
}

#[test]
fn closed_stdout_pipe_is_not_a_panic() {
    let s = Small::new();
    let reads = s.write("reads.csv", GOOD_READS);
    let mut child = Command::new(env!("CARGO_BIN_EXE_tagtwin"))
        .args([
            OsStr::new("inspect"),
            OsStr::new("--reads"),
            reads.as_os_str(),
            OsStr::new("--json"),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away, as with `| head -0`
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("panicked"),
        "panic on a closed pipe: {stderr}"
    );
    assert!(
        out.status.success(),
        "exit {:?}, stderr: {stderr}",
        out.status.code()
    );
}

#[test]
fn simulate_failure_writes_no_partial_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    // truth.csv cannot be written: it is a directory.
    fs::create_dir_all(out.join("truth.csv")).unwrap();
    let r = fails([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    r.stderr_has(&["truth.csv", "is a directory"]);
    assert_no_tmp(&out);
    assert_eq!(
        entries(&out),
        vec!["truth.csv".to_string()],
        "a failed simulate left part of a dataset behind"
    );
}

// ---------------------------------------------------------------------------
// read models (calibrate / localize --model)
// ---------------------------------------------------------------------------

/// A valid one-cell model at `tx` dBm.
fn tiny_model(tx: f64) -> String {
    format!(
        r#"{{"version":1,"cell_m":0.1,"source":"test","levels":[{{"tx_power_dbm":{tx},"origin":[-0.05,-0.05,0.0],"dims":[1,1,1],"p":[0.5],"n":[10],"k":[5],"rssi_mean":[-60.0],"logistic":[0.0,-1.0,1.0,0.0,-1.0],"rssi_fit":null,"rssi_sd":3.0,"trials":10,"reads":5}}]}}"#
    )
}

#[test]
fn corrupt_model_is_a_clear_error() {
    let s = Small::new();
    s.write("reads.csv", GOOD_READS);
    s.write(
        "model.json",
        "{\"version\": 1, \"cell_m\": 0.1, \"levels\": [",
    );
    let r = s.localize(
        "reads.csv",
        Some("trajectory.tum"),
        "device.toml",
        &["--model", s.path("model.json").to_str().unwrap()],
    );
    assert!(!r.ok, "{}", r.describe());
    assert!(r.stderr.contains("model.json:1:"), "{}", r.describe());
    assert!(!r.stderr.contains("panicked"), "{}", r.describe());
    assert!(!s.path("out").join("tags.csv").exists());
}

#[test]
fn model_from_another_power_level_is_refused() {
    let s = Small::new();
    s.write("reads.csv", GOOD_READS);
    s.write("model.json", tiny_model(20.0));
    let r = s.localize(
        "reads.csv",
        Some("trajectory.tum"),
        "device.toml",
        &["--model", s.path("model.json").to_str().unwrap()],
    );
    assert!(!r.ok, "{}", r.describe());
    assert!(
        r.stderr.contains("20"),
        "the message should list the model's levels\n{}",
        r.describe()
    );
    assert!(!s.path("out").join("tags.csv").exists());
    // The same model at the scan's power (the device default, 30 dBm) is taken.
    s.write("model.json", tiny_model(30.0));
    let r = s.localize(
        "reads.csv",
        Some("trajectory.tum"),
        "device.toml",
        &["--model", s.path("model.json").to_str().unwrap()],
    );
    assert!(r.ok, "{}", r.describe());
    let tags = fs::read_to_string(s.path("out").join("tags.csv")).unwrap();
    assert!(!tags.contains("NaN") && !tags.contains("nan"), "{tags}");
}

#[test]
fn every_bayes_method_and_flag_runs_on_a_small_log() {
    let s = Small::new();
    s.write("reads.csv", GOOD_READS);
    for extra in [
        &["--method", "grid"][..],
        &[
            "--method",
            "pf",
            "--use-rssi",
            "--particles",
            "64",
            "--seed",
            "9",
        ][..],
        &["--method", "pf", "--region", "-2,-2,0.5,3,2,0.5"][..],
        &[
            "--method",
            "grid",
            "--round-s",
            "0.5",
            "--efficiency",
            "0.8",
            "--temper",
            "1",
        ][..],
    ] {
        let r = s.localize("reads.csv", Some("trajectory.tum"), "device.toml", extra);
        assert!(r.ok, "{extra:?}\n{}", r.describe());
        let tags = fs::read_to_string(s.path("out").join("tags.csv")).unwrap();
        assert_eq!(tags.lines().count(), 3, "{tags}");
        assert!(!tags.to_lowercase().contains("nan"), "{tags}");
    }
    // Bad flag values are refused before any work.
    for bad in [
        &["--particles", "0"][..],
        &["--efficiency", "1.5"][..],
        &["--temper", "0"][..],
        &["--region", "1,2,3"][..],
    ] {
        let r = s.localize("reads.csv", Some("trajectory.tum"), "device.toml", bad);
        assert!(!r.ok, "{bad:?} accepted\n{}", r.describe());
    }
}

// ---------------------------------------------------------------------------
// phase: --method auto
// ---------------------------------------------------------------------------

/// A 4 s walk around a 0.3 m square in the z = 0 plane, antenna boresight
/// +z (the default antenna): a planar aperture for phase.
const SQUARE_TRAJ: &str = "# timestamp tx ty tz qx qy qz qw\n\
0 0 0 0 0 0 0 1\n\
1 0.3 0 0 0 0 0 1\n\
2 0.3 0.3 0 0 0 0 1\n\
3 0 0.3 0 0 0 0 1\n\
4 0 0 0 0 0 0 1\n";

/// The antenna position of [`SQUARE_TRAJ`] at `t` (its linear interpolation).
fn square_at(t: f64) -> [f64; 3] {
    let corners = [[0.0, 0.0], [0.3, 0.0], [0.3, 0.3], [0.0, 0.3], [0.0, 0.0]];
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (corners[i], corners[i + 1]);
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), 0.0]
}

const PHASE_HEADER: &str = "time_s,epc,rssi_dbm,phase_rad,frequency_hz\n";

/// reads.csv rows of one tag at `pos`, read at `times` along
/// [`SQUARE_TRAJ`]: with the exact phase of a 2 pi, positive-sign reader at
/// 915 MHz, or with an empty phase cell.
fn tag_rows(epc: &str, pos: [f64; 3], times: &[f64], phase: bool) -> String {
    let lambda = 299_792_458.0 / 915e6;
    let mut s = String::new();
    for &t in times {
        let p = square_at(t);
        let d =
            ((pos[0] - p[0]).powi(2) + (pos[1] - p[1]).powi(2) + (pos[2] - p[2]).powi(2)).sqrt();
        let ph = if phase {
            format!(
                "{:.6}",
                (4.0 * std::f64::consts::PI * d / lambda).rem_euclid(std::f64::consts::TAU)
            )
        } else {
            String::new()
        };
        s.push_str(&format!("{t:.3},{epc},-60,{ph},915000000\n"));
    }
    s
}

/// `n` read times evenly over `[t0, t1]`.
fn times(t0: f64, t1: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| t0 + (t1 - t0) * i as f64 / (n - 1).max(1) as f64)
        .collect()
}

/// `localize --method auto` on `reads` (with [`SQUARE_TRAJ`]); the rows.
fn auto_on(s: &Small, reads: &str) -> (Run, Vec<tagtwin_core::TagEstimate>) {
    s.write("square.tum", SQUARE_TRAJ);
    s.write("reads.csv", reads);
    let r = s.localize(
        "reads.csv",
        Some("square.tum"),
        "device.toml",
        &["--method", "auto"],
    );
    assert!(r.ok, "{}", r.describe());
    let text = fs::read_to_string(s.path("out").join("tags.csv")).unwrap();
    assert!(!text.to_lowercase().contains("nan"), "{text}");
    let rows = tagtwin_io::read_tags_file(s.path("out").join("tags.csv")).unwrap();
    (r, rows)
}

const TAG_A: [f64; 3] = [0.15, 0.15, 0.8];
const TAG_B: [f64; 3] = [0.0, 0.3, 0.6];

#[test]
fn auto_with_phase_uses_sar() {
    let s = Small::new();
    let all = times(0.02, 3.98, 80);
    let reads = format!(
        "{PHASE_HEADER}{}{}",
        tag_rows("3034aa0a", TAG_A, &all, true),
        tag_rows("3034aa0b", TAG_B, &all, true)
    );
    let (r, rows) = auto_on(&s, &reads);
    r.stdout_has(&[
        "localized 2 of 2 tags with auto",
        "auto: 2 tag(s) by sar (0 of them after sar failed)",
    ]);
    assert!(
        !r.stdout.contains("model:"),
        "pf did not run\n{}",
        r.describe()
    );
    assert_eq!(rows.len(), 2);
    for (row, (epc, truth)) in rows.iter().zip([("3034aa0a", TAG_A), ("3034aa0b", TAG_B)]) {
        assert_eq!(row.epc.to_string(), epc, "rows in tag order");
        assert_eq!(row.method, "sar", "{row:?}");
        let p = row.position.expect("sar position");
        let err =
            ((p.x - truth[0]).powi(2) + (p.y - truth[1]).powi(2) + (p.z - truth[2]).powi(2)).sqrt();
        assert!(err < 0.1, "{epc}: {err:.3} m from the truth: {row:?}");
    }
}

#[test]
fn auto_without_phase_uses_pf() {
    let s = Small::new();
    let (r, rows) = auto_on(&s, GOOD_READS);
    r.stdout_has(&[
        "localized 2 of 2 tags with auto",
        "auto: 2 tag(s) by pf (0 of them after sar failed)",
        "model:",
    ]);
    assert_eq!(rows.len(), 2);
    for row in &rows {
        assert_eq!(row.method, "pf", "{row:?}");
        assert!(row.position.is_some(), "{row:?}");
        assert!(
            !row.note().as_deref().unwrap_or("").contains("auto:"),
            "no phase at all needs no auto note: {row:?}"
        );
    }
}

#[test]
fn auto_on_a_mixed_log_uses_both_in_tag_order() {
    let s = Small::new();
    let all = times(0.02, 3.98, 80);
    // Tag order (first appearance): a sar, c no phase, e phase from one
    // spot (sar must fail), d too few phase reads, b sar.
    let reads = format!(
        "{PHASE_HEADER}{}{}{}{}{}",
        tag_rows("3034aa0a", TAG_A, &all, true),
        tag_rows("3034aa0c", [0.2, 0.1, 0.7], &times(0.5, 3.5, 12), false),
        tag_rows("3034aa0e", [0.1, 0.2, 0.9], &times(0.5, 0.59, 10), true),
        tag_rows("3034aa0d", [0.1, 0.0, 0.5], &times(1.0, 3.0, 3), true),
        tag_rows("3034aa0b", TAG_B, &all, true),
    );
    let (r, rows) = auto_on(&s, &reads);
    r.stdout_has(&[
        "localized 5 of 5 tags with auto",
        "2 tag(s) by sar",
        "3 tag(s) by pf",
        "(1 of them after sar failed)",
        "model:",
    ]);
    let got: Vec<(String, String)> = rows
        .iter()
        .map(|r| (r.epc.to_string(), r.method.clone()))
        .collect();
    let want: Vec<(String, String)> = [
        ("3034aa0a", "sar"),
        ("3034aa0c", "pf"),
        ("3034aa0e", "pf"),
        ("3034aa0d", "pf"),
        ("3034aa0b", "sar"),
    ]
    .iter()
    .map(|(e, m)| ((*e).to_string(), (*m).to_string()))
    .collect();
    assert_eq!(got, want, "{}", r.describe());
    let note = |i: usize| rows[i].note().clone().unwrap_or_default();
    assert!(!note(1).contains("auto:"), "{:?}", rows[1]);
    assert!(
        note(2).starts_with("auto: sar failed: "),
        "sar's reason is kept: {:?}",
        rows[2]
    );
    assert!(
        note(3).starts_with("auto: only 3 read(s) with phase"),
        "{:?}",
        rows[3]
    );
    assert!(rows.iter().all(|r| r.position.is_some()), "{rows:?}");
}
