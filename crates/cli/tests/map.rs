//! `tagtwin simulate` writes the scenario's 3D map, `cloud.ply`: binary
//! little-endian PLY with colour that `tagtwin-io` reads back, as many
//! points as the run reports, inside the scene, the same bytes for the same
//! seed, and none with `map.enabled = false`.

#![allow(clippy::unwrap_used)]

mod common;

use std::ffi::OsStr;
use std::fs;
use std::path::Path;

use common::*;
use serde_json::Value;

/// `simulate retail-rack` into `out`; the run's stdout.
fn simulate(out: &Path, seed: &str, config: Option<&Path>) -> String {
    let mut args: Vec<&OsStr> = vec![
        "simulate".as_ref(),
        "retail-rack".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        "--seed".as_ref(),
        seed.as_ref(),
    ];
    if let Some(c) = config {
        args.extend([OsStr::new("--config"), c.as_os_str()]);
    }
    ok(args).stdout
}

#[test]
fn simulate_writes_a_cloud_that_reads_back() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let (sa, _) = std::thread::scope(|s| {
        let ha = s.spawn(|| simulate(&a, "2", None));
        let hb = s.spawn(|| simulate(&b, "2", None));
        (ha.join().unwrap(), hb.join().unwrap())
    });
    let ply = a.join("cloud.ply");
    let bytes = fs::read(&ply).unwrap();
    assert!(
        bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n"),
        "not binary little-endian PLY"
    );
    let cloud = tagtwin_io::read_ply_file(&ply).unwrap();
    // The count the run printed and wrote into scene.json.
    let printed: usize = sa
        .split("map: ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no map line in\n{sa}"));
    let scene: Value =
        serde_json::from_str(&fs::read_to_string(a.join("scene.json")).unwrap()).unwrap();
    assert_eq!(cloud.len(), printed);
    assert_eq!(scene["stats"]["map_points"].as_u64(), Some(printed as u64));
    assert!(cloud.len() > 50_000, "{} points", cloud.len());
    assert_eq!(cloud.colours.as_ref().map(Vec::len), Some(cloud.len()));
    // Header (with the colour properties) plus 15 bytes a point.
    let header = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    assert_eq!(bytes.len(), header + 15 * cloud.len());
    // Inside the room (10.3 m square, 3 m walls) and above the floor, up to
    // the depth noise.
    for p in &cloud.points {
        assert!(p[0].abs() < 5.3 && p[1].abs() < 5.3, "{p:?}");
        assert!(p[2] > -0.15 && p[2] < 3.15, "{p:?}");
    }
    assert_eq!(
        bytes,
        fs::read(b.join("cloud.ply")).unwrap(),
        "cloud.ply differs between two runs with seed 2"
    );
    let left: Vec<String> = entries(&a)
        .into_iter()
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "staging or temporary files left: {left:?}");
}

#[test]
fn simulate_without_the_map_writes_no_cloud() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("nomap.toml");
    fs::write(&cfg, "[map]\nenabled = false\n").unwrap();
    let out = tmp.path().join("out");
    let stdout = simulate(&out, "1", Some(&cfg));
    assert!(!out.join("cloud.ply").exists());
    assert!(!stdout.contains("map:"), "{stdout}");
    assert!(out.join("reads.csv").is_file());
}
