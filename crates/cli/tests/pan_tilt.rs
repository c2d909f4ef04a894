//! `tagtwin simulate pan-tilt-scene` (Deyle et al., RF Vision) writes a
//! pan/tilt scan with two antennas, the camera's colour, depth and label
//! images, a frames listing and the object database, all readable by
//! `tagtwin-io`, the same bytes for the same seed; the raster and the
//! images follow `--config`.

#![allow(clippy::unwrap_used)]

mod common;

use std::fs;
use std::path::Path;

use common::*;
use serde_json::Value;

fn simulate(out: &Path, extra: &[&str]) -> Run {
    let mut args = vec![
        "simulate",
        "pan-tilt-scene",
        "--out",
        out.to_str().unwrap(),
        "--seed",
        "2",
    ];
    args.extend(extra);
    ok(args)
}

#[test]
fn simulate_pan_tilt_scene_writes_every_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("scan");
    let run = simulate(&out, &[]);
    run.stdout_has(&[
        "simulated pan-tilt-scene (seed 2): 3 tags",
        "in 2562 rounds",
        "camera: 640 x 480 colour + depth (rgb.png, depth.png), 3 object images (objects/)",
    ]);
    assert_eq!(
        entries(&out),
        [
            "camera.toml",
            "depth.png",
            "device.toml",
            "frames.csv",
            "labels.png",
            "markers.csv",
            "objects",
            "reads.csv",
            "rgb.png",
            "scene.json",
            "trajectory.tum",
            "trajectory_true.tum",
            "truth.csv",
        ]
    );
    assert_no_tmp(&out);

    let reads = tagtwin_io::read_reads_file(out.join("reads.csv")).unwrap();
    assert_eq!(reads.epcs.len(), 3);
    assert!(reads.reads.len() > 3000, "{}", reads.reads.len());
    assert!(
        reads
            .reads
            .iter()
            .all(|r| r.pan_rad.is_some() && r.tilt_rad.is_some())
    );
    let ports: std::collections::BTreeSet<u32> = reads.reads.iter().map(|r| r.antenna).collect();
    assert_eq!(ports.into_iter().collect::<Vec<_>>(), [1, 2]);
    let device = tagtwin_io::read_device_file(out.join("device.toml")).unwrap();
    assert_eq!(device.antennas.len(), 2);
    assert!((device.antennas[0].beamwidth_deg - 60.0).abs() < 1e-12);
    let cam = tagtwin_io::read_camera_file(out.join("camera.toml")).unwrap();
    assert_eq!((cam.width, cam.height), (640, 480));
    assert_eq!(data_lines(&out.join("truth.csv")), 3);

    let rgb = tagtwin_io::read_rgb_png_file(out.join("rgb.png")).unwrap();
    let depth = tagtwin_io::read_depth_png_file(out.join("depth.png")).unwrap();
    let labels = tagtwin_io::read_depth_png_file(out.join("labels.png")).unwrap();
    assert_eq!((rgb.width, rgb.height), (640, 480));
    assert_eq!((depth.width, depth.height), (640, 480));
    assert!(depth.valid_pixels() as f64 > 0.95 * 640.0 * 480.0);
    let frames = tagtwin_io::read_frames_dir(&out).unwrap();
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].file, "rgb.png");
    assert_eq!(frames[0].depth_file.as_deref(), Some("depth.png"));

    let scene: Value =
        serde_json::from_str(&fs::read_to_string(out.join("scene.json")).unwrap()).unwrap();
    let objects = scene["scene"]["objects"].as_array().unwrap();
    assert!(objects.len() >= 8);
    assert!(labels.data.iter().all(|l| usize::from(*l) <= objects.len()));
    for o in objects {
        assert!(o["shape"] == "box" || o["shape"] == "cylinder", "{o}");
        assert!(o["color"].as_array().unwrap().len() == 3);
    }
    let tagged: Vec<&Value> = objects.iter().filter(|o| !o["epc"].is_null()).collect();
    assert_eq!(tagged.len(), 3);
    // Each tagged object is seen in the labels.
    for (i, o) in objects.iter().enumerate() {
        if !o["epc"].is_null() {
            let n = labels
                .data
                .iter()
                .filter(|l| usize::from(**l) == i + 1)
                .count();
            assert!(n > 500, "{}: {n} px", o["name"]);
        }
    }

    let db = tagtwin_io::read_objects_dir(out.join("objects")).unwrap();
    assert_eq!(db.len(), 3);
    for (row, o) in db.iter().zip(&tagged) {
        assert_eq!(row.epc.to_string(), o["epc"].as_str().unwrap());
        assert_eq!(row.name, o["name"].as_str().unwrap());
        let im = tagtwin_io::read_rgb_png_file(out.join("objects").join(&row.image)).unwrap();
        assert_eq!((im.width, im.height), (200, 200));
    }

    // The same seed again, into the same folder: the same bytes.
    let before: Vec<(String, Vec<u8>)> =
        ["reads.csv", "rgb.png", "depth.png", "objects/objects.csv"]
            .iter()
            .map(|n| (n.to_string(), fs::read(out.join(n)).unwrap()))
            .collect();
    simulate(&out, &[]);
    for (n, bytes) in before {
        assert!(fs::read(out.join(&n)).unwrap() == bytes, "{n} changed");
    }
    assert_eq!(entries(&out).len(), 13);
}

#[test]
fn the_raster_and_the_images_follow_the_config() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = write(
        tmp.path(),
        "coarse.toml",
        "[pan_tilt]\npan_step_deg = 10\ntilt_step_deg = 30\n\n[images]\nenabled = false\n",
    );
    let out = tmp.path().join("coarse");
    // 19 pans x 3 tilts x 3 rounds x 2 antennas.
    simulate(&out, &["--config", cfg.to_str().unwrap()]).stdout_has(&["in 342 rounds"]);
    let names = entries(&out);
    assert!(
        !names.iter().any(|n| n.ends_with(".png") || n == "objects"),
        "{names:?}"
    );
    ok(["simulate", "--list"]).stdout_has(&["pan-tilt-scene", "RF Vision"]);
    ok(["simulate", "pan-tilt-scene", "--print-config"]).stdout_has(&[
        "[pan_tilt]",
        "pan_step_deg = 3.0",
        "[images]",
        "beamwidth_deg = 60.0",
    ]);
    let bad = write(tmp.path(), "bad.toml", "[pan_tilt]\npan_step_deg = 0\n");
    fails([
        "simulate",
        "pan-tilt-scene",
        "--out",
        out.to_str().unwrap(),
        "--config",
        bad.to_str().unwrap(),
    ])
    .stderr_has(&[
        "bad.toml",
        "pan_tilt.pan_step_deg must be a positive number",
    ]);
}
