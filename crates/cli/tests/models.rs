//! End-to-end tests of the `tagtwin` binary with read models (calibrate /
//! localize --model).

#![allow(clippy::unwrap_used)]

mod common;

use std::fs;

use common::*;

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
