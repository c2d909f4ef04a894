//! End-to-end tests of the `tagtwin` binary: help, printed settings, outputs
//! left untouched by failed runs, closed pipes.

#![allow(clippy::unwrap_used)]

mod common;

use std::ffi::OsStr;
use std::fs;
use std::process::Command;

use common::*;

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
