//! End-to-end tests of `tagtwin traj-eval`: evo's figures on the real TUM
//! fr1/xyz files, the plot, and clear errors on bad input.

#![allow(clippy::unwrap_used)]

mod common;

use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};

use serde_json::Value;

/// One run of the binary (the shared runner: a panic on either stream
/// fails the test): (success, stdout, stderr).
fn tagtwin<S: AsRef<OsStr>>(args: &[S]) -> (bool, String, String) {
    let r = common::tagtwin(args);
    (r.ok, r.stdout, r.stderr)
}

/// Run and require success; returns stdout.
fn ok<S: AsRef<OsStr>>(args: &[S]) -> String {
    common::ok(args).stdout
}

/// Run and require a clean failure (`error: ...` on stderr; exit code 1,
/// or 2 for a flag clap rejects); returns stderr.
fn fails<S: AsRef<OsStr>>(args: &[S]) -> String {
    let r = common::tagtwin(args);
    assert!(!r.ok && r.stderr.starts_with("error: "), "{}", r.describe());
    r.stderr
}

fn has(text: &str, parts: &[&str]) {
    for p in parts {
        assert!(text.contains(p), "lacks {p:?}:\n{text}");
    }
}

/// The fr1/xyz folder, or `None` (with "skipping: ...") when absent.
fn tum_fr1_xyz() -> Option<PathBuf> {
    let root = std::env::var_os("TAGTWIN_SHARED_DATA")
        .map_or_else(|| PathBuf::from("/work/shared/data"), PathBuf::from);
    let d = root.join("tum-fr1-xyz");
    if d.join("freiburg1_xyz-groundtruth.txt").is_file()
        && d.join("freiburg1_xyz-rgbdslam.txt").is_file()
    {
        Some(d)
    } else {
        common::skip_missing_data(&format!("TUM fr1/xyz not found at {}", d.display()));
        None
    }
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// `traj-eval --json` on the fr1/xyz files with `extra` flags.
fn eval_json(d: &Path, extra: &[&str]) -> Value {
    let mut args = vec![
        "traj-eval".to_string(),
        "--truth".into(),
        s(&d.join("freiburg1_xyz-groundtruth.txt")),
        "--est".into(),
        s(&d.join("freiburg1_xyz-rgbdslam.txt")),
        "--json".into(),
    ];
    args.extend(extra.iter().map(|a| a.to_string()));
    serde_json::from_str(&ok(&args)).unwrap()
}

/// Compare `stats` (rmse, mean, median, max) with evo's printed figures.
/// evo prints six decimals, so the tolerance is 1e-6 m (the target
/// is 1e-4 m; a wrong RPE pairing rule misses even that on the median).
fn assert_evo(what: &str, stats: &Value, evo: [f64; 4]) {
    for (k, want) in ["rmse", "mean", "median", "max"].iter().zip(evo) {
        let got = stats[k].as_f64().unwrap();
        assert!(
            (got - want).abs() <= 1e-6,
            "{what} {k}: ours {got:.9}, evo {want:.6}"
        );
    }
}

#[test]
fn traj_eval_reproduces_evo_on_tum_fr1_xyz() {
    let Some(d) = tum_fr1_xyz() else { return };
    // The figures of ../shared/data/tum-fr1-xyz/README.md (evo 1.38).
    let readme = fs::read_to_string(d.join("README.md")).unwrap();
    has(
        &readme,
        &[
            "| 0.020079 | 0.018063 | 0.016518 | 0.043289 |",
            "| 0.013470 | 0.012024 | 0.011183 | 0.034760 |",
            "| 0.022563 | 0.021965 | 0.021462 | 0.032010 |",
        ],
    );

    // evo_ape tum GT EST
    let none = eval_json(&d, &[]);
    assert!(none["alignment"].is_null());
    assert_evo(
        "APE, no alignment",
        &none["ape_translation_m"],
        [0.020079, 0.018063, 0.016518, 0.043289],
    );

    // evo_ape tum GT EST -a
    let se3 = eval_json(&d, &["--align", "se3"]);
    assert_eq!(se3["alignment"]["mode"], "se3");
    assert_eq!(se3["alignment"]["scale"], 1.0);
    assert_evo(
        "APE, SE(3) aligned",
        &se3["ape_translation_m"],
        [0.013470, 0.012024, 0.011183, 0.034760],
    );

    // evo_rpe tum GT EST --delta 1 --delta_unit m
    let rpe = eval_json(&d, &["--rpe-delta", "1m"]);
    assert_eq!(rpe["rpe"]["delta"]["unit"], "metres");
    assert_evo(
        "RPE, delta 1 m",
        &rpe["rpe"]["translation_m"],
        [0.022563, 0.021965, 0.021462, 0.032010],
    );
    // An SE(3) alignment does not change the RPE.
    let rpe_se3 = eval_json(&d, &["--rpe-delta", "1m", "--align", "se3"]);
    assert_evo(
        "RPE, delta 1 m, SE(3) aligned",
        &rpe_se3["rpe"]["translation_m"],
        [0.022563, 0.021965, 0.021462, 0.032010],
    );
    // Both APE runs associate the same pairs.
    assert_eq!(
        none["association"]["n_pairs"],
        se3["association"]["n_pairs"]
    );
}

#[test]
fn traj_eval_prints_a_table_and_writes_the_plot() {
    let Some(d) = tum_fr1_xyz() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let png = tmp.path().join("traj.png");
    let out = ok(&[
        "traj-eval".to_string(),
        "--truth".into(),
        s(&d.join("freiburg1_xyz-groundtruth.txt")),
        "--est".into(),
        s(&d.join("freiburg1_xyz-rgbdslam.txt")),
        "--align".into(),
        "sim3".into(),
        "--rpe-delta".into(),
        "10f".into(),
        "--plot".into(),
        s(&png),
    ]);
    has(
        &out,
        &[
            "Sim(3) Umeyama",
            "rmse",
            "median",
            "std",
            "APE",
            "RPE (delta 10 frames",
        ],
    );
    let bytes = fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let svg = fs::read_to_string(png.with_extension("svg")).unwrap();
    has(
        &svg,
        &["Trajectories", "Sim(3) aligned", "reference", "estimate"],
    );
    let mut names: Vec<String> = fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, vec!["traj.png", "traj.svg"]);
}

/// A reference with a repeated timestamp (as TUM fr2/desk's ground truth
/// has) is read, not refused: the first pose of the timestamp is kept, a
/// warning names the line, and every figure stays evo's (numpy's `argmin`
/// pairs with the first of equal stamps). fr1/xyz's ground truth with one
/// line repeated (its copy moved 5 m, CRLF line ends) must give evo's
/// figures for the original files.
#[test]
fn traj_eval_keeps_the_first_of_repeated_timestamps_as_evo() {
    let Some(d) = tum_fr1_xyz() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let text = fs::read_to_string(d.join("freiburg1_xyz-groundtruth.txt")).unwrap();
    let mut out = String::new();
    let mut repeated_line = 0;
    let mut data_lines = 0;
    for (k, line) in text.lines().enumerate() {
        out.push_str(line);
        out.push_str("\r\n");
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        data_lines += 1;
        if data_lines == 400 {
            let f: Vec<&str> = line.split_whitespace().collect();
            let x: f64 = f[1].parse().unwrap();
            out.push_str(&format!("{} {} {}\r\n", f[0], x + 5.0, f[2..].join(" ")));
            repeated_line = k + 2;
        }
    }
    let gt = tmp.path().join("gt.txt");
    fs::write(&gt, out).unwrap();
    let est = d.join("freiburg1_xyz-rgbdslam.txt");
    let (good, stdout, stderr) = run_small(&gt, &est, &["--json"]);
    assert!(good, "{stderr}");
    has(
        &stderr,
        &[
            "warning:",
            "gt.txt",
            "1 line repeats the previous timestamp",
            &format!("line {repeated_line} repeats line {}", repeated_line - 1),
        ],
    );
    let v: Value = serde_json::from_str(&stdout).unwrap();
    assert_evo(
        "APE, repeated stamp",
        &v["ape_translation_m"],
        [0.020079, 0.018063, 0.016518, 0.043289],
    );
    let (good, stdout, stderr) = run_small(&gt, &est, &["--json", "--rpe-delta", "1m"]);
    assert!(good, "{stderr}");
    let v: Value = serde_json::from_str(&stdout).unwrap();
    assert_evo(
        "RPE 1 m, repeated stamp",
        &v["rpe"]["translation_m"],
        [0.022563, 0.021965, 0.021462, 0.032010],
    );
}

/// A small TUM file: poses at `times` on a planar curve.
fn tum(dir: &Path, name: &str, times: &[f64]) -> PathBuf {
    let mut text = String::from("# timestamp tx ty tz qx qy qz qw\n");
    for t in times {
        text.push_str(&format!(
            "{t} {} {} 0.1 0 0 0 1\n",
            t.cos(),
            (2.0 * t).sin()
        ));
    }
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

fn run_small(gt: &Path, est: &Path, extra: &[&str]) -> (bool, String, String) {
    let mut args = vec![
        "traj-eval".to_string(),
        "--truth".into(),
        s(gt),
        "--est".into(),
        s(est),
    ];
    args.extend(extra.iter().map(|a| a.to_string()));
    tagtwin(&args)
}

fn fails_small(gt: &Path, est: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "traj-eval".to_string(),
        "--truth".into(),
        s(gt),
        "--est".into(),
        s(est),
    ];
    args.extend(extra.iter().map(|a| a.to_string()));
    fails(&args)
}

#[test]
fn traj_eval_small_files_work() {
    let tmp = tempfile::tempdir().unwrap();
    let times: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
    let gt = tum(tmp.path(), "gt.tum", &times);
    // The same trajectory: every error is zero, with any alignment.
    for align in ["none", "se3", "sim3"] {
        let (good, stdout, stderr) = run_small(&gt, &gt, &["--align", align, "--json"]);
        assert!(good, "{stderr}");
        let v: Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(v["association"]["n_pairs"], 50);
        assert!(
            v["ape_translation_m"]["max"].as_f64().unwrap() < 1e-9,
            "{stdout}"
        );
        assert!(v["rpe"]["translation_m"]["max"].as_f64().unwrap() < 1e-9);
    }
}

#[test]
fn traj_eval_bad_input_gives_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let times: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
    let gt = tum(dir, "gt.tum", &times);

    // Missing file.
    let missing = dir.join("nope.tum");
    let e = fails_small(&gt, &missing, &[]);
    has(&e, &["nope.tum"]);

    // An unreadable line: the reader's file:line:col.
    let bad = dir.join("bad.tum");
    fs::write(&bad, "# header\n0.0 1 2 3 0 0 0 1\n0.1 1 2 x3 0 0 0 1\n").unwrap();
    let e = fails_small(&gt, &bad, &[]);
    has(&e, &["bad.tum:3:9", "x3", "not a number"]);

    // No timestamps within max-diff.
    let later: Vec<f64> = times.iter().map(|t| t + 100.0).collect();
    let far = tum(dir, "far.tum", &later);
    let e = fails_small(&gt, &far, &[]);
    has(
        &e,
        &[
            "no timestamps within max-diff",
            "0.01 s",
            "--max-diff-s",
            "--t-offset-s",
        ],
    );
    // ... which the offset between the clocks fixes.
    let (good, _, stderr) = run_small(&gt, &far, &["--t-offset-s", "-100"]);
    assert!(good, "{stderr}");

    // Fewer than 3 associated poses for an alignment.
    let two = tum(dir, "two.tum", &[1.0, 1.1]);
    let e = fails_small(&gt, &two, &["--align", "se3"]);
    has(
        &e,
        &[
            "SE(3) alignment needs at least 3 associated poses",
            "only 2",
        ],
    );
    let e = fails_small(&gt, &two, &["--align", "sim3"]);
    has(&e, &["Sim(3) alignment needs at least 3"]);
    // Without alignment two poses are enough.
    let (good, _, stderr) = run_small(&gt, &two, &[]);
    assert!(good, "{stderr}");

    // A delta longer than the path.
    let e = fails_small(&gt, &gt, &["--rpe-delta", "100m"]);
    has(
        &e,
        &[
            "RPE delta 100 m gives no pose pair",
            "m long",
            "--rpe-delta",
        ],
    );
    let e = fails_small(&gt, &gt, &["--rpe-delta", "50f"]);
    has(&e, &["50 frames", "needs 51"]);

    // A delta without a unit, or a negative max diff.
    let e = fails_small(&gt, &gt, &["--rpe-delta", "1"]);
    has(&e, &["no unit", "1m or 10f"]);
    let e = fails_small(&gt, &gt, &["--max-diff-s", "-1"]);
    has(&e, &["maximum time difference"]);

    // The plot's folder does not exist: refused before any work, nothing written.
    let png = dir.join("no_such_dir").join("sub").join("t.png");
    let (good, _, stderr) = run_small(&gt, &gt, &["--plot", &s(&png)]);
    // prepare_out_file creates missing folders, as the other commands do.
    assert!(good, "{stderr}");
    assert!(png.is_file() && png.with_extension("svg").is_file());
    let e = fails_small(&gt, &gt, &["--plot", &s(dir)]);
    has(&e, &["is a directory"]);
}

#[test]
fn traj_eval_has_help() {
    let out = ok(&["traj-eval", "--help"]);
    has(
        &out,
        &[
            "--truth",
            "--est",
            "--align",
            "--rpe-delta",
            "--max-diff-s",
            "--plot",
            "--json",
        ],
    );
}
