//! Importers on the real samples in shared/data, when present.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;
use std::path::PathBuf;

use tagtwin_io::adapters::adarf::import_adarf_dir;
use tagtwin_io::adapters::impinj::{ImpinjOptions, import_impinj_dir, import_impinj_file};

fn shared_data() -> Option<PathBuf> {
    let dir = std::env::var_os("TAGTWIN_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    if dir.is_dir() {
        Some(dir)
    } else {
        skip_missing_data(&format!("shared data not found at {}", dir.display()));
        None
    }
}

#[test]
fn adarf_181219() {
    let Some(data) = shared_data() else { return };
    let dir = data.join("adarf/181219-05-50-8");
    if !dir.is_dir() {
        skip_missing_data(&format!("shared data not found at {}", dir.display()));
        return;
    }
    let imp = import_adarf_dir(&dir).unwrap();
    assert_eq!(imp.truth.len(), 3);
    assert_eq!(imp.files.len(), 50);
    let truth: BTreeSet<String> = imp.truth.iter().map(|t| t.epc.to_string()).collect();
    let seen: BTreeSet<String> = imp
        .log
        .reads
        .iter()
        .map(|r| imp.log.epc(r.tag).to_string())
        .collect();
    assert_eq!(seen, truth, "only truth EPCs, all of them read");
    assert!(imp.log.reads.len() > 10_000);
    let xs: BTreeSet<u64> = imp
        .log
        .reads
        .iter()
        .map(|r| r.antenna_in_world.unwrap()[0].to_bits())
        .collect();
    assert_eq!(xs.len(), 50);
    let (lo, hi) = (
        f64::from_bits(*xs.first().unwrap()),
        f64::from_bits(*xs.last().unwrap()),
    );
    assert!(
        (lo - 0.02).abs() < 1e-3 && (hi - 1.00).abs() < 1e-3,
        "{lo} {hi}"
    );
    let freqs: BTreeSet<u64> = imp
        .log
        .reads
        .iter()
        .map(|r| r.frequency_hz.unwrap().to_bits())
        .collect();
    assert_eq!(freqs.len(), 8);
    for f in freqs.iter().map(|b| f64::from_bits(*b)) {
        assert!((920.6e6..=924.2e6).contains(&f), "{f}");
    }
    for r in &imp.log.reads {
        let p = r.phase_rad.unwrap();
        assert!((0.0..std::f64::consts::TAU).contains(&p));
        assert!(r.time_s >= 0.0 && r.time_s < 50.0);
        assert_eq!(r.antenna_in_world.unwrap()[1..], [0.0, 0.0]);
    }
    // Boresight along world +y.
    let a = &imp.device.antennas[0];
    let bore = a.device_from_antenna.rotation * nalgebra::Vector3::z();
    assert!((bore - nalgebra::Vector3::y()).norm() < 1e-12);
    assert_eq!(imp.device.reader.frequency_hz, 922.0e6);
}

#[test]
fn impinj_test6_and_test8() {
    let Some(data) = shared_data() else { return };
    let dir = data.join("impinj-r420/Test6");
    if !dir.is_dir() {
        skip_missing_data(&format!("shared data not found at {}", dir.display()));
        return;
    }
    let opts = ImpinjOptions::default();
    let imp = import_impinj_file(dir.join("(1,1).csv"), &opts).unwrap();
    assert_eq!(imp.log.epcs.len(), 1);
    assert_eq!(imp.log.epcs[0].to_string(), "303435fc8803d056d15b963f");
    assert!(!imp.log.reads.is_empty());
    let mut ports = BTreeSet::new();
    for r in &imp.log.reads {
        let p = r.phase_rad.unwrap();
        assert!((0.0..std::f64::consts::TAU).contains(&p));
        let f = r.frequency_hz.unwrap();
        let k = (f - 902.75e6) / 0.5e6;
        assert!(
            (k - k.round()).abs() < 1e-9 && (0.0..50.0).contains(&k),
            "{f}"
        );
        assert!((1..=4).contains(&r.antenna));
        ports.insert(r.antenna);
        // ISO times of 2025.
        assert!(r.time_s > 1.7e9 && r.time_s < 1.8e9);
    }
    assert_eq!(ports.into_iter().collect::<Vec<_>>(), vec![1, 2, 3, 4]);
    assert_eq!(imp.device.antennas.len(), 4);

    let all = import_impinj_dir(&dir, &opts).unwrap();
    assert_eq!(all.files.len(), 36);
    assert_eq!(
        all.files.iter().map(|f| f.1).sum::<usize>(),
        all.log.reads.len()
    );

    let t8 = data.join("impinj-r420/Test8");
    if t8.is_dir() {
        let imp = import_impinj_dir(&t8, &opts).unwrap();
        assert!(imp.log.reads.iter().all(|r| r.time_s > 1.7e9));
        assert_eq!(imp.log.epcs[0].to_string(), "303435fc8803d056d15b963f");
    }
}

/// Say that a test's shared data is absent and skip it, or fail when
/// `TAGTWIN_REQUIRE_DATA=1` (CI sets it: there the data must be present).
fn skip_missing_data(why: &str) {
    if std::env::var_os("TAGTWIN_REQUIRE_DATA").is_some_and(|v| v == "1") {
        panic!("{why}: TAGTWIN_REQUIRE_DATA=1 requires the shared data (set TAGTWIN_SHARED_DATA)");
    }
    println!("skipping: {why}");
}
