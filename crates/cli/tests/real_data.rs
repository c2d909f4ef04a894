//! End-to-end tests of the `tagtwin` binary on real data from the shared
//! folder (`$TAGTWIN_SHARED_DATA`); skipped when it is absent.

#![allow(clippy::unwrap_used)]

mod common;

use std::ffi::OsStr;
use std::fs;
use std::path::PathBuf;

use common::*;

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
