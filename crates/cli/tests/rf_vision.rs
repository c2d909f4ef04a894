//! RF Vision end to end (issue 6): `simulate pan-tilt-scene`, then
//! `bearing`, `rssi-image`, `objects`, `fuse` and `fuse eval` as a user
//! runs them, and the bad inputs the issue lists.

#![allow(clippy::unwrap_used)]

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use common::*;
use serde_json::Value;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn scene(dir: &Path) -> PathBuf {
    let d = dir.join("scan");
    ok(["simulate", "pan-tilt-scene", "--out", s(&d), "--seed", "2"]);
    d
}

/// `(epc, x, y, z)` of truth.csv.
fn truth(d: &Path) -> Vec<(String, [f64; 3])> {
    fs::read_to_string(d.join("truth.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let v = |i: usize| c[i].parse::<f64>().unwrap();
            (c[0].to_string(), [v(1), v(2), v(3)])
        })
        .collect()
}

#[test]
fn bearings_point_at_the_tags() {
    let dir = tempfile::tempdir().unwrap();
    let d = scene(dir.path());
    let out = d.join("bearings.csv");
    ok([
        "bearing",
        "--reads",
        s(&d.join("reads.csv")),
        "--device",
        s(&d.join("device.toml")),
        "--out",
        s(&out),
    ]);
    let rows = tagtwin_io::read_bearings_file(&out).unwrap();
    let t = truth(&d);
    assert_eq!(rows.len(), t.len());
    // The robot stands at the world origin (within 2 cm), so the true
    // bearing is atan2(y, x) of the tag. Measured: within 1.5 degrees.
    for (epc, p) in &t {
        let b = rows.iter().find(|b| b.epc.to_string() == *epc).unwrap();
        let az = b
            .azimuth_rad
            .unwrap_or_else(|| panic!("{epc}: {:?}", b.note));
        let err = (az - p[1].atan2(p[0])).to_degrees().abs();
        assert!(err < 3.0, "{epc}: bearing off by {err:.2} deg");
        assert!(b.sigma_rad.unwrap() > 0.0);
    }
}

#[test]
fn rssi_images_objects_menu_and_fusion_on_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let d = scene(dir.path());
    let (reads, device) = (d.join("reads.csv"), d.join("device.toml"));
    let imgs = d.join("rssi");
    ok([
        "rssi-image",
        "--reads",
        s(&reads),
        "--device",
        s(&device),
        "--out",
        s(&imgs),
    ]);
    let t = truth(&d);
    for (epc, _) in &t {
        assert!(imgs.join(format!("{epc}.png")).is_file());
        let csv = fs::read_to_string(imgs.join(format!("{epc}.csv"))).unwrap();
        // Normalized values lie in [0, 1] and reach both ends.
        let v: Vec<f64> = csv
            .lines()
            .skip(1)
            .filter_map(|l| l.rsplit(',').next().unwrap().parse().ok())
            .collect();
        assert!(v.iter().all(|x| (0.0..=1.0).contains(x)));
        assert!(v.iter().any(|x| *x > 0.999) && v.iter().any(|x| *x < 0.001));
    }
    let menu = d.join("menu");
    ok([
        "objects",
        "--scan",
        s(&reads),
        "--objects",
        s(&d.join("objects")),
        "--device",
        s(&device),
        "--out",
        s(&menu),
    ]);
    let m: Value = serde_json::from_slice(&fs::read(menu.join("objects.json")).unwrap()).unwrap();
    assert_eq!(m["objects"].as_array().unwrap().len(), 3);
    assert!(m["objects"][0]["bearing_rad"].is_f64(), "{m}");
    assert!(
        fs::read_to_string(menu.join("objects.html"))
            .unwrap()
            .contains("data:image/png;base64,")
    );

    // Fuse for each tagged object: the 3D point (in D; the robot stands at
    // the world origin) lies within 15 cm of the tag on the object.
    for (epc, p) in &t {
        let out = d.join(format!("fused-{epc}"));
        ok([
            "fuse",
            "--scan",
            s(&reads),
            "--device",
            s(&device),
            "--rgb",
            s(&d.join("rgb.png")),
            "--depth",
            s(&d.join("depth.png")),
            "--camera",
            s(&d.join("camera.toml")),
            "--objects",
            s(&d.join("objects")),
            "--epc",
            epc,
            "--trajectory",
            s(&d.join("trajectory_true.tum")),
            "--out",
            s(&out),
        ]);
        let f: Value = serde_json::from_slice(&fs::read(out.join("fusion.json")).unwrap()).unwrap();
        // Within 15 cm of the tag, in D and (through the robot's pose) in W:
        // the tag is on the object's surface and the point anywhere on it
        // (bottles are 25 cm tall).
        for frame in ["point_in_device", "point_in_world"] {
            let q: Vec<f64> = f["selected"][frame]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let e = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
            assert!(
                e < 0.15,
                "{epc}: fused {frame} {q:?} is {e:.3} m from the tag {p:?}"
            );
        }
        assert!(out.join("montage.png").is_file());
    }
}

#[test]
fn fuse_eval_reproduces_the_papers_gain_from_the_rssi_image() {
    let r = ok([
        "fuse",
        "eval",
        "--scenes",
        "8",
        "--bearing-scenes",
        "4",
        "--train-scenes",
        "6",
        "--json",
    ]);
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    let rate = |k: &str| v[k]["rate"].as_f64().unwrap();
    let n = |k: &str| v[k]["trials"].as_u64().unwrap();
    // The paper: 17/18 with the RSSI image, 15/18 without; measured here
    // 18/18 and 12/18 (and 92.9 % vs 71.0 % over 210 randomized trials).
    assert_eq!(n("paper_with"), 18);
    assert!(rate("paper_with") >= 16.0 / 18.0, "{v}");
    assert!(rate("paper_with") > rate("paper_without"), "{v}");
    assert!(
        rate("random_with") >= 0.8 && rate("random_with") > rate("random_without"),
        "{v}"
    );
    assert!(n("bearing") >= 8 && rate("bearing") >= 0.85, "{v}");
}

#[test]
fn bad_inputs_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = scene(dir.path());
    let (reads, device) = (d.join("reads.csv"), d.join("device.toml"));
    // No pan/tilt columns.
    let plain = write(
        dir.path(),
        "plain.csv",
        "epc,time_s,rssi_dbm\n3034aa,0.1,-60\n3034aa,0.2,-61\n",
    );
    fails([
        "bearing",
        "--reads",
        s(&plain),
        "--device",
        s(&device),
        "--out",
        s(&dir.path().join("b.csv")),
    ])
    .stderr_has(&["plain.csv", "no read with pan_rad/tilt_rad"]);
    fails([
        "rssi-image",
        "--reads",
        s(&plain),
        "--device",
        s(&device),
        "--out",
        s(&dir.path().join("i")),
    ])
    .stderr_has(&["no read with pan_rad/tilt_rad"]);
    // A PNG past the pixel cap is refused before it is rendered.
    let big = dir.path().join("big");
    fails([
        "rssi-image",
        "--reads",
        s(&reads),
        "--device",
        s(&device),
        "--out",
        s(&big),
        "--cell-px",
        "100000",
    ])
    .stderr_has(&["--cell-px 100000 gives a", "cap 1.3e8); lower --cell-px"]);
    assert!(!big.exists());
    // One bearing only: a row without a bearing, and why.
    let one = write(
        dir.path(),
        "one.csv",
        "epc,time_s,antenna,rssi_dbm,pan_rad,tilt_rad\n3034aa,0.1,1,-60,0.2,0\n3034aa,0.2,1,-61,0.2,0\n",
    );
    let b = dir.path().join("one_b.csv");
    ok([
        "bearing",
        "--reads",
        s(&one),
        "--device",
        s(&device),
        "--out",
        s(&b),
    ]);
    let rows = tagtwin_io::read_bearings_file(&b).unwrap();
    assert!(
        rows[0].azimuth_rad.is_none() && rows[0].note.is_some(),
        "{rows:?}"
    );
    // An EPC not in the scan.
    fails([
        "rssi-image",
        "--reads",
        s(&reads),
        "--device",
        s(&device),
        "--epc",
        "3034ffff",
        "--out",
        s(&dir.path().join("x.png")),
    ])
    .stderr_has(&["--epc 3034ffff", "tags in the scan"]);
    let base = |epc: &str, rgb: &Path, depth: &Path, objects: &Path| -> Vec<String> {
        [
            "fuse",
            "--scan",
            s(&reads),
            "--device",
            s(&device),
            "--rgb",
            s(rgb),
            "--depth",
            s(depth),
            "--camera",
            s(&d.join("camera.toml")),
            "--objects",
            s(objects),
            "--epc",
            epc,
        ]
        .iter()
        .map(|x| x.to_string())
        .collect()
    };
    let (rgb, depth, objects) = (d.join("rgb.png"), d.join("depth.png"), d.join("objects"));
    let epc = truth(&d)[0].0.clone();
    fails(base("3034ffff", &rgb, &depth, &objects))
        .stderr_has(&["--epc 3034ffff is not in the scan"]);
    // Images of different sizes.
    let mut small = tagtwin_core::RgbImage::new(10, 10, [9, 9, 9]);
    small.set(0, 0, [1, 2, 3]);
    let small_p = dir.path().join("small.png");
    tagtwin_io::write_rgb_png_file(&small_p, &small).unwrap();
    fails(base(&epc, &small_p, &depth, &objects))
        .stderr_has(&["small.png: 10x10 pixels, but the camera is 640x480"]);
    // Depth with no valid pixel.
    let zero = dir.path().join("zero.png");
    tagtwin_io::write_depth_png_file(&zero, &tagtwin_core::DepthImage::empty(640, 480)).unwrap();
    fails(base(&epc, &rgb, &zero, &objects)).stderr_has(&["zero.png: no pixel has a valid depth"]);
    // An object database without the EPC.
    let db = dir.path().join("db");
    fs::create_dir(&db).unwrap();
    write(&db, "objects.csv", "epc,name,image\n3034bb,other,x.png\n");
    fails(base(&epc, &rgb, &depth, &db)).stderr_has(&["has no entry for"]);
}
