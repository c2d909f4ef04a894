//! End-to-end tests of the `tagtwin` binary: the happy path (simulate,
//! inspect, localize, eval) and `simulate`'s scenarios and `--config`.

#![allow(clippy::unwrap_used)]

mod common;

use std::ffi::OsStr;
use std::fs;
use std::path::Path;

use common::*;
use serde_json::Value;

// ---------------------------------------------------------------------------
// 1. happy path
// ---------------------------------------------------------------------------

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
    // The estimated trajectory drifts (4.9 cm APE RMSE). sar's sigma counts
    // the residuals as one look, which covers most of it: 95 % within 2
    // sigma on seed 1 (32.5 % when that term was their lag-1 share along
    // each channel), 97.5 % with 3 cm of pose sigma (about that APE per
    // axis). The pose sigma can only widen.
    let within_2 = |p: &Path| {
        let (_, ev) = eval_json(&d.join("truth.csv"), p);
        ev["summary"][0]["coverage"]["within_2"].as_f64().unwrap()
    };
    let (c0, c3) = (within_2(&plain), within_2(&widened));
    assert!(
        c0 >= 0.85 && c3 >= c0 && c3 > 0.9,
        "within 2 sigma: {c0} -> {c3}"
    );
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
fn simulate_list_names_the_eight_scenarios() {
    let r = ok(["simulate", "--list"]);
    for name in [
        "retail-rack",
        "rack-calibration",
        "shelf-markers",
        "store",
        "store-etsi",
        "store-dense",
        "pan-tilt-scene",
        "shelf-markers-hard",
    ] {
        assert!(
            r.stdout.lines().any(|l| l.starts_with(name)),
            "--list lacks a line for {name}\n{}",
            r.describe()
        );
    }
    assert_eq!(
        r.stdout.lines().filter(|l| !l.trim().is_empty()).count(),
        8,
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
