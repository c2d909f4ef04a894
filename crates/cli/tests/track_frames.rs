//! `tagtwin track --frames` end to end on rendered `shelf-markers` frames:
//! markers detected and posed in every image, the trajectory tracked and
//! measured against the truth (issue 5's 1 cm), and the tags localized
//! with it; plus what bad frames, maps and cameras get.
//!
//! The `shelf-markers` frames are rendered once per run and shared
//! ([`shelf_scan`]): the rendering is most of this file's time.

#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The tests that use [`shelf_scan`]; the last one to finish removes it.
const SHELF_USERS: usize = 2;

/// The default `shelf-markers` scan with its frames (seed 1, 10 Hz,
/// 1280 x 720), rendered once per test process by the first test that
/// asks and shared read-only (a test that changes files works on a copy),
/// whatever order and threads the harness runs the tests in. It lives in
/// cargo's `target/tmp`; the guard removes it when the last of the
/// [`SHELF_USERS`] tests drops it (also when a test fails), so only a run
/// filtered to one of them leaves it there.
fn shelf_scan() -> ShelfGuard {
    static SCAN: OnceLock<PathBuf> = OnceLock::new();
    let d = SCAN.get_or_init(|| {
        let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("track-frames-shelf-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        let r = ok([
            "simulate",
            "shelf-markers",
            "--frames",
            "--out",
            s(&d),
            "--seed",
            "1",
        ]);
        println!("{}", r.stdout);
        d
    });
    ShelfGuard(d.clone())
}

/// A use of [`shelf_scan`]'s folder.
struct ShelfGuard(PathBuf);

impl Drop for ShelfGuard {
    fn drop(&mut self) {
        static DONE: AtomicUsize = AtomicUsize::new(0);
        if DONE.fetch_add(1, Ordering::SeqCst) + 1 == SHELF_USERS {
            let _ = fs::remove_dir_all(&self.0);
        }
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `track --frames` over `d/frames` with the dataset's camera and map.
fn track_frames(d: &Path, frames: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "track",
        "--frames",
        s(frames),
        "--camera",
        s(&d.join("camera.toml")),
        "--markers",
        s(&d.join("markers.csv")),
        "--out",
        s(out),
    ]
    .map(String::from)
    .to_vec();
    a.extend(extra.iter().map(|x| x.to_string()));
    a
}

#[test]
fn rendered_frames_are_tracked_to_a_centimetre_and_localize_the_tags() {
    let scan = shelf_scan();
    let d = scan.0.as_path();
    let tmp = tempfile::tempdir().unwrap();
    let o = tmp.path();
    let frames = d.join("frames");
    assert!(frames.join("frames.csv").is_file());
    assert!(frames.join("trajectory_true.tum").is_file());
    let listed = data_lines(&frames.join("frames.csv"));
    assert!(listed > 450, "{listed} frames");
    assert_no_tmp(d);

    let tracked = o.join("trajectory_tracked.tum");
    let diag = o.join("diag.csv");
    let obs = o.join("detected.csv");
    let plot = o.join("stages.png");
    let r = ok(track_frames(
        d,
        &frames,
        &tracked,
        &[
            "--diagnostics",
            s(&diag),
            "--write-observations",
            s(&obs),
            "--truth",
            s(&frames.join("trajectory_true.tum")),
            "--plot",
            s(&plot),
        ],
    ));
    println!("{}", r.stdout);
    r.stdout_has(&["(0 unreadable", "gaps longer than 1 s: none"]);
    // Issue 5: the smoothed trajectory within 1 cm RMSE of the truth
    // (measured 2.6 mm, seed 1; the raw per-marker poses are 1.9 mm: the
    // rendered markers are sharp, so smoothing mostly bridges the frames
    // without a marker). The smoother must beat the forward filter, and
    // every pose seen must be a detection of the true marker (raw max).
    let (raw, raw_max) = ate(&r.stdout, "raw");
    let (filtered, _) = ate(&r.stdout, "filtered");
    let (smoothed, smoothed_max) = ate(&r.stdout, "smoothed");
    assert!(smoothed <= 0.01, "smoothed ATE {smoothed}\n{}", r.stdout);
    assert!(smoothed_max < 0.05, "smoothed max {smoothed_max}");
    assert!(smoothed < filtered, "{smoothed} vs filtered {filtered}");
    assert!(raw <= 0.01 && raw_max < 0.03, "raw {raw} (max {raw_max})");
    // The diagnostics: one row per frame, with the image and the
    // detections; the detections as observations.csv.
    let text = fs::read_to_string(&diag).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.ends_with(
            ",rejected_view_angle,file,detected,pose_failed,frame_pose,disagreeing,error"
        )
    );
    assert_eq!(text.lines().count() - 1, listed);
    // One row per frame pose (the joint pose of the frame's markers).
    assert!(data_lines(&obs) >= listed * 9 / 10);
    let svg = fs::read_to_string(o.join("stages.svg")).unwrap();
    assert!(svg.contains("smoothed") && svg.contains("truth"));

    // End to end: sar with the trajectory tracked from the images (not the
    // simulator's trajectory file); the paper reports 0.38 m.
    let tags = o.join("tags_tracked.csv");
    ok([
        "localize",
        "--reads",
        s(&d.join("reads.csv")),
        "--trajectory",
        s(&tracked),
        "--device",
        s(&d.join("device.toml")),
        "--method",
        "sar",
        "--out",
        s(&tags),
    ]);
    let err = mean_3d(d, &tags);
    println!(
        "sar with the trajectory tracked from rendered frames: mean 3D error {err:.3} m (paper: 0.38 m)"
    );
    assert!(err < 0.25, "{err}");
}

/// Issue 18: `shelf-markers-hard` (960x540, strong distortion, 1.1-2.3 m
/// away, up to 60 degrees oblique, 12 ms motion blur, noise, distractor
/// markers not in markers.csv, occluding strips), rendered at 5 Hz to keep
/// the test short (219 frames, about 80 s in the test profile). The
/// distractors are mapped from the scan and steady the frames where only
/// one column of the map's markers is in view. Measured over seeds 1-5
/// (`frames_study`, docs/TRACKING.md): smoothed ATE RMSE 0.51 ± 0.20 cm
/// (worst 0.80 cm), max 3.5 ± 2.1 cm (worst 6.7 cm), 100 % of the time
/// covered; seed 1 here: 0.52 cm, max 4.0 cm, frame poses at most 2.5 cm
/// off. Before (one pose per frame, windows, no
/// mapping): 1.42 ± 0.12 cm, max 7.6 cm. Asserted: the targets,
/// smoothed RMSE at most 1 cm and max at most 8 cm (the worst seed's
/// with room), at least 95 % of the frames' time covered, and no
/// mirrored pose passed on (raw max under 15 cm).
#[test]
fn hard_preset_frames_are_tracked_without_mirrored_poses() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("hard");
    let cfg = write(tmp.path(), "frames.toml", "[frames]\nrate_hz = 5.0\n");
    ok([
        "simulate",
        "shelf-markers-hard",
        "--frames",
        "--config",
        s(&cfg),
        "--out",
        s(&d),
        "--seed",
        "1",
    ]);
    let frames = d.join("frames");
    let tracked = d.join("tracked.tum");
    let r = ok(track_frames(
        &d,
        &frames,
        &tracked,
        &["--truth", s(&frames.join("trajectory_true.tum"))],
    ));
    println!("{}", r.stdout);
    r.stdout_has(&[
        "markers not in markers.csv",
        "frame poses:",
        "mapped from the scan and used beside the map's markers: id 6",
    ]);
    let (raw, raw_max) = ate(&r.stdout, "raw");
    let (smoothed, smoothed_max) = ate(&r.stdout, "smoothed");
    assert!(smoothed <= 0.01, "smoothed ATE {smoothed}\n{}", r.stdout);
    assert!(smoothed_max <= 0.08, "smoothed max {smoothed_max}");
    assert!(
        raw_max < 0.15,
        "raw {raw} (max {raw_max}): a mirrored pose got through"
    );
    // Coverage: the tracked trajectory spans at least 90 % of the frames'
    // time, counting only steps shorter than the 1 s gap limit.
    let times = |p: &Path| -> Vec<f64> {
        fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .map(|l| l.split_whitespace().next().unwrap().parse().unwrap())
            .collect()
    };
    let truth_t = times(&frames.join("trajectory_true.tum"));
    let span = truth_t.last().unwrap() - truth_t[0];
    let t = times(&tracked);
    let covered: f64 = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|dt| *dt <= 1.0)
        .sum();
    assert!(
        covered >= 0.95 * span,
        "covered {covered:.2} s of {span:.2} s"
    );
}

/// A small dataset to break (2 frames per second, 100 frames: every fifth
/// frame of [`shelf_scan`], copied, as 000000.png ...), and tracker
/// settings for frames that sparse (in `d/track.toml`).
fn small(dir: &Path, scan: &Path) -> PathBuf {
    let d = dir.join("small");
    let frames = d.join("frames");
    fs::create_dir_all(&frames).unwrap();
    for name in ["camera.toml", "markers.csv"] {
        fs::copy(scan.join(name), d.join(name)).unwrap();
    }
    let listed = fs::read_to_string(scan.join("frames").join("frames.csv")).unwrap();
    let mut csv = String::from("time_s,file\n");
    for (k, row) in listed.lines().skip(1).step_by(5).take(100).enumerate() {
        let mut cells = row.split(',');
        let (time, file) = (cells.next().unwrap(), cells.next().unwrap());
        let name = format!("{k:06}.png");
        fs::copy(scan.join("frames").join(file), frames.join(&name)).unwrap();
        csv.push_str(&format!("{time},{name}\n"));
    }
    write(&frames, "frames.csv", csv);
    write(
        &d,
        "track.toml",
        "max_gap_s = 3.0\n[windows]\nlength_s = 2.0\nstep_s = 0.5\nmin_observations = 2\n[detect]\nmin_side_px = 10.0\n",
    );
    d
}

#[test]
fn bad_frames_maps_and_cameras_get_clear_errors_or_diagnostics() {
    let scan = shelf_scan();
    let tmp = tempfile::tempdir().unwrap();
    let d = small(tmp.path(), &scan.0);
    let frames = d.join("frames");
    let out = d.join("out.tum");
    let diag = d.join("diag.csv");
    let cfg = d.join("track.toml");
    let track_frames = |d: &Path, frames: &Path, out: &Path, extra: &[&str]| {
        let mut a = track_frames(d, frames, out, extra);
        a.extend(["--config".to_string(), s(&cfg).to_string()]);
        a
    };

    // --frames for a scenario without a camera: refused before anything
    // is simulated or written.
    let none = tmp.path().join("rack");
    fails(["simulate", "retail-rack", "--frames", "--out", s(&none)]).stderr_has(&[
        "--frames",
        "has no camera",
        "shelf-markers",
    ]);
    assert!(!none.exists());

    // A frames.csv naming a missing file, and an unreadable image: the
    // frame is reported (summary and diagnostics), the others tracked.
    let csv = fs::read_to_string(frames.join("frames.csv")).unwrap();
    fs::remove_file(frames.join("000010.png")).unwrap();
    fs::write(frames.join("000011.png"), b"not a png").unwrap();
    let r = ok(track_frames(
        &d,
        &frames,
        &out,
        &["--diagnostics", s(&diag)],
    ));
    r.stdout_has(&[
        "(2 unreadable",
        "000010.png: no such file",
        "000011.png: neither a PNG nor a JPEG file",
    ]);
    let text = fs::read_to_string(&diag).unwrap();
    let row10 = text.lines().find(|l| l.contains(",000010.png,")).unwrap();
    assert!(row10.contains("no such file"), "{row10}");
    assert!(out.is_file());

    // A marker id absent from markers.csv (2, on the middle board; the
    // sweep never sees the bottom board's 0 and 1): rejected, counted and
    // named.
    let markers = fs::read_to_string(d.join("markers.csv")).unwrap();
    let no_two: String = markers
        .lines()
        .filter(|l| !l.starts_with("2,"))
        .map(|l| format!("{l}\n"))
        .collect();
    let m2 = write(&d, "markers_no2.csv", no_two);
    let mut a = track_frames(&d, &frames, &out, &["--diagnostics", s(&diag)]);
    a[6] = s(&m2).to_string();
    let r = ok(&a);
    r.stdout_has(&["markers not in markers.csv (rejected): id 2 ("]);
    let text = fs::read_to_string(&diag).unwrap();
    let unknown: usize = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap().parse::<usize>().unwrap())
        .sum();
    assert!(unknown > 0, "no rejected_unknown_marker in\n{text}");

    // A camera.toml with an impossible focal length: file, line, column.
    let cam = fs::read_to_string(d.join("camera.toml")).unwrap();
    let bad = cam.replace("fx = 910.0", "fx = 0.5");
    assert_ne!(bad, cam);
    let c2 = write(&d, "camera_bad.toml", bad);
    let mut a = track_frames(&d, &frames, &out, &[]);
    a[4] = s(&c2).to_string();
    fails(&a).stderr_has(&["camera_bad.toml:3:", "field of view"]);

    // A camera of another size than the images: every frame unusable.
    let c3 = write(
        &d,
        "camera_small.toml",
        cam.replace("width = 1280", "width = 640"),
    );
    let mut a = track_frames(&d, &frames, &out, &[]);
    a[4] = s(&c3).to_string();
    fails(&a).stderr_has(&[
        "none of the 100 frames could be read",
        "the image is 1280 x 720 pixels, camera.toml says 640 x 720",
    ]);

    // An unknown dictionary, and frames without any marker (the wrong
    // dictionary finds none): the diagnostics are still written.
    let a = track_frames(&d, &frames, &out, &["--dictionary", "DICT_9X9_50"]);
    fails(&a).stderr_has(&["--dictionary", "DICT_9X9_50", "DICT_4X4_50"]);
    let a = track_frames(
        &d,
        &frames,
        &out,
        &[
            "--dictionary",
            "DICT_APRILTAG_36h11",
            "--diagnostics",
            s(&diag),
        ],
    );
    fs::remove_file(&out).unwrap();
    fails(&a).stderr_has(&["no trajectory", "saw a marker"]);
    assert!(!out.exists());
    assert_eq!(data_lines(&diag), 100);

    // Detector settings: an unknown key at its line and column, a value
    // out of range by name.
    let bad = write(
        &d,
        "track_bad.toml",
        "max_gap_s = 3.0\n[detect]\nmin_sid_px = 10.0\n",
    );
    let mut a = track_frames(&d, &frames, &out, &[]);
    let n = a.len();
    a[n - 1] = s(&bad).to_string();
    fails(&a).stderr_has(&["track_bad.toml", "line 3, column 1", "min_sid_px"]);
    write(
        &d,
        "track_bad.toml",
        "max_gap_s = 3.0\n[detect]\nmin_side_px = -1.0\n",
    );
    fails(&a).stderr_has(&["track_bad.toml", "detect.min_side_px = -1 is outside"]);

    // A frames folder without frames.csv, and a frames.csv with a bad cell.
    let empty = d.join("empty");
    fs::create_dir_all(&empty).unwrap();
    fails(track_frames(&d, &empty, &out, &[])).stderr_has(&["frames.csv"]);
    fs::write(frames.join("frames.csv"), csv.replacen("\n0,", "\nabc,", 1)).unwrap();
    fails(track_frames(&d, &frames, &out, &[])).stderr_has(&["frames.csv:2:1 (column 'time_s')"]);
}

/// The real AprilTag rotation set (`$TAGTWIN_SHARED_DATA/apriltag-real`,
/// RGB PNGs of 1056 x 792) as a frames folder, one image per second: every
/// image is read, the tag (id 76, DICT_APRILTAG_36h11) found and posed in
/// each, and the camera's range to it is the 0.204-0.211 m the markers
/// crate measures (`crates/markers/tests/real.rs`).
#[test]
fn real_apriltag_images_through_track_frames() {
    let root = std::env::var_os("TAGTWIN_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/work/shared/data"));
    let src = root.join("apriltag-real");
    if !src.join("test_info.yaml").exists() {
        skip_missing_data("apriltag-real not found (set TAGTWIN_SHARED_DATA)");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let frames = d.join("frames");
    fs::create_dir_all(&frames).unwrap();
    let mut csv = String::from("time_s,file\n");
    for (k, deg) in (-70..=70).step_by(10).enumerate() {
        let name = format!("test_image_rotation_{deg}.png");
        fs::copy(src.join(&name), frames.join(&name)).unwrap();
        csv.push_str(&format!("{k},{name}\n"));
    }
    write(&frames, "frames.csv", csv);
    // test_info.yaml's K; the tag at the world origin.
    write(
        d,
        "camera.toml",
        "width = 1056\nheight = 792\nfx = 329.8729619143081\nfy = 332.94611303946357\ncx = 528.0\ncy = 396.0\ndictionary = \"DICT_APRILTAG_36h11\"\n",
    );
    write(
        d,
        "markers.csv",
        "id,x,y,z,qx,qy,qz,qw,size_m\n76,0,0,0,0,0,0,1,0.065\n",
    );
    write(
        d,
        "track.toml",
        "max_gap_s = 3.0\n[windows]\nlength_s = 1.5\nstep_s = 1.0\nmin_observations = 1\n",
    );
    let obs = d.join("obs.csv");
    let diag = d.join("diag.csv");
    let r = ok(track_frames(
        d,
        &frames,
        &d.join("out.tum"),
        &[
            "--config",
            s(&d.join("track.toml")),
            "--write-observations",
            s(&obs),
            "--diagnostics",
            s(&diag),
        ],
    ));
    r.stdout_has(&["detected 15 markers in 15 frames (0 unreadable, 0 detections without a pose)"]);
    let text = fs::read_to_string(&obs).unwrap();
    let mut rows = 0;
    for line in text.lines().skip(1) {
        let cells: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        assert_eq!(cells[1], 76.0, "{line}");
        let range = cells[4];
        assert!((range - 0.2075).abs() < 0.005, "range {range} in {line}");
        rows += 1;
    }
    assert_eq!(rows, 15);
    assert_eq!(data_lines(&diag), 15);
}
