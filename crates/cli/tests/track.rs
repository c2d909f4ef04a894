//! `tagtwin track` end to end: simulate shelf-markers, track its marker
//! observations, measure the trajectory against the truth, and localize the
//! tags with the tracked trajectory; plus the bad-input messages.

#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use std::fs;
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn write(dir: &Path, name: &str, content: &str) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, content).unwrap();
    p
}

fn sar(dir: &Path, trajectory: &str, out: &str) -> PathBuf {
    let tags = dir.join(out);
    ok([
        "localize",
        "--reads",
        s(&dir.join("reads.csv")),
        "--trajectory",
        s(&dir.join(trajectory)),
        "--device",
        s(&dir.join("device.toml")),
        "--method",
        "sar",
        "--out",
        s(&tags),
    ]);
    tags
}

#[test]
fn track_shelf_markers_observations_then_localize_with_sar() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("shelf");
    // Under the physics sar models (the presets' unmodelled physics off):
    // this test is about the mechanism, the bench measures the rest.
    let physics = modelled_physics(tmp.path());
    ok([
        "simulate",
        "shelf-markers",
        "--out",
        s(&d),
        "--seed",
        "1",
        "--config",
        s(&physics),
    ]);
    for f in ["observations.csv", "camera.toml", "markers.csv"] {
        assert!(d.join(f).is_file(), "simulate wrote no {f}");
    }
    let tracked = d.join("trajectory_tracked.tum");
    let diag = d.join("diag.csv");
    let r = ok([
        "track",
        "--observations",
        s(&d.join("observations.csv")),
        "--camera",
        s(&d.join("camera.toml")),
        "--markers",
        s(&d.join("markers.csv")),
        "--out",
        s(&tracked),
        "--diagnostics",
        s(&diag),
        "--truth",
        s(&d.join("trajectory_true.tum")),
        "--plot",
        s(&d.join("stages.png")),
    ]);
    println!("{}", r.stdout);
    assert!(r.stdout.contains("1490 frames"), "{}", r.describe());
    // The stages plot (Fig. 3): a PNG and its SVG twin naming every stage.
    let png = fs::read(d.join("stages.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = fs::read_to_string(d.join("stages.svg")).unwrap();
    for stage in ["raw", "windows", "filtered", "smoothed", "truth"] {
        assert!(svg.contains(stage), "stages.svg lacks {stage}");
    }
    assert!(
        r.stdout.contains("gaps longer than 1 s: none"),
        "{}",
        r.describe()
    );
    // Issue 5's target for the smoothed trajectory: ATE RMSE <= 1 cm
    // (measured 0.81 cm, seed 1). The stages must improve in order.
    let (raw, _) = ate(&r.stdout, "raw");
    let (windows, _) = ate(&r.stdout, "windows");
    let (filtered, _) = ate(&r.stdout, "filtered");
    let (smoothed, smoothed_max) = ate(&r.stdout, "smoothed");
    assert!(smoothed <= 0.01, "smoothed ATE {smoothed}\n{}", r.stdout);
    assert!(smoothed_max < 0.05, "smoothed max {smoothed_max}");
    assert!(smoothed < filtered && smoothed < windows && windows < raw);
    // Diagnostics: a header and one row per frame.
    let text = fs::read_to_string(&diag).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("time_s,seen,accepted,rejected_unknown_marker,"));
    assert!(header.ends_with(",rejected_view_angle"));
    assert_eq!(lines.count(), 1490);
    // The TUM output reads back.
    assert!(fs::read_to_string(&tracked).unwrap().lines().count() > 1400);

    // End to end: sar with the tracked trajectory against sar with the
    // simulator's estimated one (truth + 1 cm white noise + drift). The
    // tracked trajectory is more accurate, so sar must do at least as well
    // within 2 cm (measured: 0.135 m tracked, 0.149 m estimated, 0.139 m
    // true poses; the paper reports 0.38 m on its real shelves).
    let with_tracked = mean_3d(&d, &sar(&d, "trajectory_tracked.tum", "tags_tracked.csv"));
    let with_est = mean_3d(&d, &sar(&d, "trajectory.tum", "tags_est.csv"));
    println!(
        "sar mean 3D error: tracked trajectory {with_tracked:.3} m, simulator's estimated trajectory {with_est:.3} m (paper: 0.38 m)"
    );
    assert!(
        with_tracked <= with_est + 0.02,
        "{with_tracked} vs {with_est}"
    );
    assert!(with_tracked < 0.25, "{with_tracked}");
}

/// A camera, a one-marker map, and observations in `dir`.
fn small(dir: &Path, observations: &str) -> [PathBuf; 3] {
    let cam = write(
        dir,
        "camera.toml",
        "width = 1280\nheight = 720\nfx = 910.0\nfy = 910.0\ncx = 640.0\ncy = 360.0\n",
    );
    let markers = write(
        dir,
        "markers.csv",
        "id,x,y,z,qx,qy,qz,qw,size_m\n3,0,0,0,0,0,0,1,0.1\n",
    );
    let obs = write(dir, "observations.csv", observations);
    [obs, cam, markers]
}

fn track_args<'a>(f: &'a [PathBuf; 3], out: &'a Path) -> Vec<&'a str> {
    vec![
        "track",
        "--observations",
        s(&f[0]),
        "--camera",
        s(&f[1]),
        "--markers",
        s(&f[2]),
        "--out",
        s(out),
    ]
}

const HEADER: &str = "time_s,marker_id,tx,ty,tz,qx,qy,qz,qw\n";

#[test]
fn track_bad_input_names_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let out = dir.join("out.tum");

    // A missing observations file.
    let f = small(dir, HEADER);
    let mut a = track_args(&f, &out);
    let missing = dir.join("nope.csv");
    a[2] = s(&missing);
    fails(&a).stderr_has(&["nope.csv: no such file"]);

    // A bad cell: file, line, column and column name.
    let f = small(dir, &format!("{HEADER}0,3,0,0,nan,0,0,0,1\n"));
    fails(track_args(&f, &out)).stderr_has(&["observations.csv:2:9 (column 'tz')"]);

    // Frames, but no marker in any of them.
    let f = small(dir, &format!("{HEADER}0,,,,,,,,\n0.1,,,,,,,,\n"));
    fails(track_args(&f, &out))
        .stderr_has(&["observations.csv", "none of the 2 frames saw a marker"]);

    // Every observation rejected (an id not in markers.csv, the camera
    // behind the marker), with the count per reason; the diagnostics are
    // still written.
    let f = small(
        dir,
        &format!("{HEADER}0,8,0,0,1,1,0,0,0\n0.1,3,0,0,1,0,0,0,1\n"),
    );
    let diag = dir.join("diag.csv");
    let mut a = track_args(&f, &out);
    a.extend(["--diagnostics", s(&diag)]);
    fails(&a).stderr_has(&[
        "observations.csv",
        "all 2 marker observations were rejected",
        "1 marker id not in markers.csv",
        "1 camera behind the marker",
    ]);
    assert!(!out.exists());
    let d = fs::read_to_string(&diag).unwrap();
    assert!(
        d.contains("\n0,1,0,1,0,0,0,0,0,0\n0.1,1,0,0,0,0,1,0,0,0\n"),
        "{d}"
    );

    // A config file with an unknown key, and a bad setting.
    let f = small(dir, &format!("{HEADER}0,3,0,0,1,1,0,0,0\n"));
    let cfg = write(dir, "track.toml", "[windows]\nlenght_s = 1.0\n");
    let mut a = track_args(&f, &out);
    a.extend(["--config", s(&cfg)]);
    fails(&a).stderr_has(&["track.toml", "lenght_s"]);
    let mut a = track_args(&f, &out);
    a.extend(["--max-gap-s", "0.01"]);
    fails(&a).stderr_has(&["max_gap_s", "greater than windows.step_s"]);
}
