//! Issue 17's end-to-end test: a simulated marker scan (`simulate
//! shelf-markers --frames`, 25 frames at 0.5 Hz) written as robot logs the way a
//! ROS robot records it, imported with `tagtwin import ros`, and run
//! through `localize`, `track --frames` and `twin`.
//!
//! Two logs of the same scan:
//! - an MCAP (zstd chunks, ros2msg schemas, CDR): the trajectory as TF
//!   (`map -> odom` static identity, `odom -> base_link` dynamic at every
//!   pose, `base_link -> camera_optical` static = the camera's `T_DC`),
//!   the reads on a driver's own type `acme_rfid/msg/TagRead`, the frames
//!   as `sensor_msgs/Image` mono8 and a `CameraInfo`;
//! - a ROS 1 bag (lz4 chunks): the trajectory as `PoseStamped`, the reads
//!   as an array type `acme_rfid/TagReads` (`reads[].epc`), the frames as
//!   `CompressedImage` (the simulator's PNG bytes).
//!
//! The references are the simulator's own files, their stamps first put
//! on the nanosecond grid logs use (`quantize_stamps`): the imported
//! trajectory must equal trajectory.tum to 1e-9 m (stamps to 1e-9 s), the
//! reads equal reads.csv row for row (every value bit for bit, times to
//! 1e-9 s), the frames equal the PNGs pixel for pixel, camera.toml the
//! simulator's camera (with `T_DC` from TF) to 1e-12; and localize
//! (centroid: the phase methods take 15 s a run here), track --frames
//! and twin on the imported files give what they give on the simulator's
//! files (tag positions, mean error and tracked poses within 1e-9 m, the
//! same inventory.csv).

#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use common::*;
use tagtwin_core::{Camera, ReadLog, Trajectory};
use tagtwin_rosbag::Encoding;
use tagtwin_rosbag::cdr_write::{
    CdrWriter, ImageMsg, TF_MESSAGE_DEF, camera_info, compressed_image, image, pose_stamped,
    tf_message_in,
};
use tagtwin_rosbag::mcap_write::{McapChannel, McapCompression, McapSummary, write_mcap};
use tagtwin_rosbag::ros1_write::{Ros1Compression, Ros1Connection, write_ros1_bag};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ns(t_s: f64) -> i64 {
    (t_s * 1e9).round() as i64
}

/// The per-read message of the MCAP (ROS 2 definition).
const TAG_READ_DEF: &str = "std_msgs/Header header\nstring epc\nuint8 antenna_port\n\
float64 rssi\nfloat64 phase\nfloat64 carrier_hz\nfloat64 tx_power\nuint64 inventory_round\n";

/// The ROS 1 bag's message: every read of one instant in an array.
const TAG_READS_DEF: &str = "Header header\nacme_rfid/TagRead[] reads\n\
================================================================================\n\
MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n\
================================================================================\n\
MSG: acme_rfid/TagRead\nfloat64 stamp\nstring epc\nuint8 antenna_port\nfloat64 rssi\n\
float64 phase\nfloat64 carrier_hz\nfloat64 tx_power\nuint64 inventory_round\n";

const MCAP_MAP: &str = "epc=epc,antenna=antenna_port,rssi_dbm=rssi,phase_rad=phase,\
frequency_hz=carrier_hz,tx_power_dbm=tx_power,round=inventory_round";

const ROS1_MAP: &str = "time_s=reads[].stamp,epc=reads[].epc,antenna=reads[].antenna_port,\
rssi_dbm=reads[].rssi,phase_rad=reads[].phase,frequency_hz=reads[].carrier_hz,\
tx_power_dbm=reads[].tx_power,round=reads[].inventory_round";

/// What the simulator wrote, read back.
struct Scan {
    traj: Trajectory,
    reads: ReadLog,
    frames: Vec<tagtwin_core::Frame>,
    camera: Camera,
}

fn load(d: &Path) -> Scan {
    Scan {
        traj: tagtwin_io::read_tum_file(d.join("trajectory.tum")).unwrap(),
        reads: tagtwin_io::read_reads_file(d.join("reads.csv")).unwrap(),
        frames: tagtwin_io::read_frames_dir(d.join("frames")).unwrap(),
        camera: tagtwin_io::read_camera_file(d.join("camera.toml")).unwrap(),
    }
}

fn pose7(p: &tagtwin_core::trajectory::Pose) -> [f64; 7] {
    let q = p.rotation.quaternion();
    let v = p.translation.vector;
    [v.x, v.y, v.z, q.i, q.j, q.k, q.w]
}

fn k_of(c: &Camera) -> [f64; 9] {
    [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0]
}

/// Logs stamp in integer nanoseconds: put the simulator's times on that
/// grid first (the f64 nearest to each stamp, what the import writes), so
/// the direct files and the imported ones are the same inputs.
fn quantize_stamps(d: &Path) {
    let q = |t: f64| tagtwin_rosbag::known::stamp_s(ns(t));
    let mut log = tagtwin_io::read_reads_file(d.join("reads.csv")).unwrap();
    for r in &mut log.reads {
        r.time_s = q(r.time_s);
    }
    tagtwin_io::write_reads_file(d.join("reads.csv"), &log).unwrap();
    let traj = tagtwin_io::read_tum_file(d.join("trajectory.tum")).unwrap();
    let times: Vec<f64> = traj.times_s().iter().map(|t| q(*t)).collect();
    let traj = Trajectory::new(times, traj.poses().to_vec()).unwrap();
    tagtwin_io::write_tum_file(d.join("trajectory.tum"), &traj).unwrap();
    let mut frames = tagtwin_io::read_frames_dir(d.join("frames")).unwrap();
    for f in &mut frames {
        f.time_s = q(f.time_s);
    }
    tagtwin_io::write_frames_dir(d.join("frames"), &frames).unwrap();
}

/// The scan as an MCAP: TF, the driver's reads, mono8 images, CameraInfo.
fn write_scan_mcap(d: &Path, sc: &Scan, out: &Path) {
    let enc = Encoding::Cdr;
    let ch = |topic: &str, ty: &str, def: &str| McapChannel {
        topic: topic.into(),
        type_name: ty.into(),
        definition: def.into(),
    };
    let channels = vec![
        ch("/tf", "tf2_msgs/msg/TFMessage", TF_MESSAGE_DEF),
        ch("/tf_static", "tf2_msgs/msg/TFMessage", TF_MESSAGE_DEF),
        ch("/rfid/reads", "acme_rfid/msg/TagRead", TAG_READ_DEF),
        ch("/camera/image_raw", "sensor_msgs/msg/Image", ""),
        ch("/camera/camera_info", "sensor_msgs/msg/CameraInfo", ""),
    ];
    let mut msgs: Vec<(usize, u64, Vec<u8>)> = Vec::new();
    let t0 = ns(sc.traj.times_s()[0]);
    let ident = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let t_dc = pose7(&sc.camera.device_from_camera);
    msgs.push((
        1,
        t0 as u64,
        tf_message_in(
            enc,
            &[
                (t0, "map", "odom", ident),
                (t0, "base_link", "camera_optical", t_dc),
            ],
        ),
    ));
    for (t, p) in sc.traj.times_s().iter().zip(sc.traj.poses()) {
        let t = ns(*t);
        msgs.push((
            0,
            t as u64,
            tf_message_in(enc, &[(t, "odom", "base_link", pose7(p))]),
        ));
    }
    for r in &sc.reads.reads {
        let t = ns(r.time_s);
        let mut m = CdrWriter::with_encoding(enc);
        m.header(t, "reader")
            .string(&sc.reads.epc(r.tag).to_string())
            .u8(r.antenna as u8)
            .f64(r.rssi_dbm.unwrap())
            .f64(r.phase_rad.unwrap())
            .f64(r.frequency_hz.unwrap())
            .f64(r.tx_power_dbm.unwrap())
            .u64(r.round.unwrap());
        msgs.push((2, t as u64, m.finish()));
    }
    let c = &sc.camera;
    let info = camera_info(
        enc,
        t0,
        "camera_optical",
        (c.width, c.height),
        "plumb_bob",
        &c.distortion,
        k_of(c),
    );
    msgs.push((4, t0 as u64, info));
    for f in &sc.frames {
        let img = tagtwin_io::read_gray_image_file(d.join("frames").join(&f.file)).unwrap();
        let t = ns(f.time_s);
        let m = image(
            enc,
            &ImageMsg {
                stamp_ns: t,
                frame: "camera_optical",
                height: img.height,
                width: img.width,
                image_encoding: "mono8",
                is_bigendian: false,
                step: img.width,
                pixels: &img.data,
            },
        );
        msgs.push((3, t as u64, m));
    }
    msgs.sort_by_key(|m| m.1);
    let f = std::fs::File::create(out).unwrap();
    write_mcap(
        std::io::BufWriter::new(f),
        &channels,
        &msgs,
        McapCompression::Zstd,
        McapSummary::Full,
        1 << 20,
    )
    .unwrap();
}

const POSE_DEF: &str = "Header header\ngeometry_msgs/Pose pose\n";

/// The scan as a ROS 1 bag: PoseStamped, reads in arrays, PNG CompressedImage.
fn write_scan_bag(d: &Path, sc: &Scan, out: &Path) {
    let enc = Encoding::Ros1;
    let conn = |topic: &str, ty: &str, def: &str| Ros1Connection {
        topic: topic.into(),
        type_name: ty.into(),
        definition: def.into(),
    };
    let conns = vec![
        conn("/slam/pose", "geometry_msgs/PoseStamped", POSE_DEF),
        conn("/rfid/reads", "acme_rfid/TagReads", TAG_READS_DEF),
        conn(
            "/camera/image/compressed",
            "sensor_msgs/CompressedImage",
            "",
        ),
    ];
    let mut msgs: Vec<(usize, u64, Vec<u8>)> = Vec::new();
    for (t, p) in sc.traj.times_s().iter().zip(sc.traj.poses()) {
        let t = ns(*t);
        msgs.push((0, t as u64, pose_stamped(enc, t, "map", pose7(p))));
    }
    // Reads of one instant share a message (their own stamps in the array).
    let mut i = 0;
    let reads = &sc.reads.reads;
    while i < reads.len() {
        let mut j = i;
        while j < reads.len() && reads[j].time_s == reads[i].time_s {
            j += 1;
        }
        let t = ns(reads[i].time_s);
        let mut m = CdrWriter::with_encoding(enc);
        m.header(t, "reader").u32((j - i) as u32);
        for r in &reads[i..j] {
            m.f64(r.time_s)
                .string(&sc.reads.epc(r.tag).to_string())
                .u8(r.antenna as u8)
                .f64(r.rssi_dbm.unwrap())
                .f64(r.phase_rad.unwrap())
                .f64(r.frequency_hz.unwrap())
                .f64(r.tx_power_dbm.unwrap())
                .u64(r.round.unwrap());
        }
        msgs.push((1, t as u64, m.finish()));
        i = j;
    }
    for f in &sc.frames {
        let png = std::fs::read(d.join("frames").join(&f.file)).unwrap();
        let t = ns(f.time_s);
        msgs.push((
            2,
            t as u64,
            compressed_image(enc, t, "camera_optical", "png", &png),
        ));
    }
    msgs.sort_by_key(|m| m.1);
    let mut f = std::io::BufWriter::new(std::fs::File::create(out).unwrap());
    write_ros1_bag(&mut f, &conns, &msgs, Ros1Compression::Lz4, 1 << 20).unwrap();
}

/// The imported trajectory is the simulated one: stamps to 1e-9 s, positions
/// to 1e-9 m, rotations to 1e-9 (quaternion, either sign).
fn assert_same_trajectory(what: &str, got: &Trajectory, want: &Trajectory) {
    assert_eq!(got.len(), want.len(), "{what}: pose count");
    for (i, ((tg, pg), (tw, pw))) in got
        .times_s()
        .iter()
        .zip(got.poses())
        .zip(want.times_s().iter().zip(want.poses()))
        .enumerate()
    {
        assert!((tg - tw).abs() <= 1e-9, "{what} pose {i}: t {tg} vs {tw}");
        let (a, b) = (pose7(pg), pose7(pw));
        for k in 0..3 {
            assert!(
                (a[k] - b[k]).abs() <= 1e-9,
                "{what} pose {i}: {a:?} vs {b:?}"
            );
        }
        let dot: f64 = (3..7).map(|k| a[k] * b[k]).sum();
        assert!(
            (dot.abs() - 1.0).abs() <= 1e-9,
            "{what} pose {i}: rotation {a:?} vs {b:?}"
        );
    }
}

/// Same rows as the simulator's reads.csv: every value bit for bit, the
/// time to 1e-9 s (it passes through integer nanoseconds in the MCAP).
fn assert_same_reads(what: &str, got: &ReadLog, want: &ReadLog) {
    assert_eq!(got.reads.len(), want.reads.len(), "{what}: read count");
    for (i, (g, w)) in got.reads.iter().zip(&want.reads).enumerate() {
        assert_eq!(got.epc(g.tag), want.epc(w.tag), "{what} read {i}");
        assert!(
            (g.time_s - w.time_s).abs() <= 1e-9,
            "{what} read {i}: t {} vs {}",
            g.time_s,
            w.time_s
        );
        assert_eq!(
            (
                g.antenna,
                g.rssi_dbm,
                g.phase_rad,
                g.frequency_hz,
                g.tx_power_dbm,
                g.round
            ),
            (
                w.antenna,
                w.rssi_dbm,
                w.phase_rad,
                w.frequency_hz,
                w.tx_power_dbm,
                w.round
            ),
            "{what} read {i}"
        );
    }
}

/// Frames at the same times with the same pixels.
fn assert_same_frames(what: &str, dir: &Path, sim: &Path) {
    let got = tagtwin_io::read_frames_dir(dir).unwrap();
    let want = tagtwin_io::read_frames_dir(sim).unwrap();
    assert_eq!(got.len(), want.len(), "{what}: frame count");
    for (g, w) in got.iter().zip(&want) {
        assert!(
            (g.time_s - w.time_s).abs() <= 1e-9,
            "{what}: {g:?} vs {w:?}"
        );
        let a = tagtwin_io::read_gray_image_file(dir.join(&g.file)).unwrap();
        let b = tagtwin_io::read_gray_image_file(sim.join(&w.file)).unwrap();
        assert_eq!(
            (a.width, a.height),
            (b.width, b.height),
            "{what}: {}",
            g.file
        );
        assert!(a.data == b.data, "{what}: pixels of {} differ", g.file);
    }
}

/// `(epc, x, y, z)` rows of a tags.csv.
fn tag_rows(path: &Path) -> Vec<(String, [f64; 3])> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (e, x, y, z) = (col("epc"), col("x"), col("y"), col("z"));
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let f = |i: usize| c[i].parse::<f64>().unwrap_or(f64::NAN);
            (c[e].to_string(), [f(x), f(y), f(z)])
        })
        .collect()
}

fn assert_same_tags(what: &str, got: &Path, want: &Path) {
    let (g, w) = (tag_rows(got), tag_rows(want));
    assert_eq!(g.len(), w.len(), "{what}: tag count");
    assert!(g.len() >= 30, "{what}: {} tags", g.len());
    for ((ge, gp), (we, wp)) in g.iter().zip(&w) {
        assert_eq!(ge, we, "{what}");
        for k in 0..3 {
            assert!(
                (gp[k] - wp[k]).abs() <= 1e-9 || (gp[k].is_nan() && wp[k].is_nan()),
                "{what} {ge}: {gp:?} vs {wp:?}"
            );
        }
    }
}

fn localize(d: &Path, reads: &Path, traj: &Path, out: &Path) {
    ok([
        "localize",
        "--reads",
        s(reads),
        "--trajectory",
        s(traj),
        "--device",
        s(&d.join("device.toml")),
        "--method",
        "centroid",
        "--out",
        s(out),
    ]);
}

#[test]
fn a_simulated_scan_as_mcap_and_ros1_bag_imports_localizes_tracks_and_twins_like_the_files() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("sim");
    // 25 frames (0.5 Hz), rendered without supersampling or motion blur,
    // and no depth map or object images: the scan takes a few seconds.
    let cfg = write(
        tmp.path(),
        "small.toml",
        "[frames]\nrate_hz = 0.5\nsupersampling = 1\nexposure_s = 0.0\n\
         [map]\nenabled = false\n[images]\nenabled = false\n",
    );
    ok([
        "simulate",
        "shelf-markers",
        "--frames",
        "--config",
        s(&cfg),
        "--seed",
        "3",
        "--out",
        s(&d),
    ]);
    quantize_stamps(&d);
    let sc = load(&d);
    assert!(sc.frames.len() >= 24, "{} frames", sc.frames.len());
    assert!(
        sc.reads.reads.len() > 1000,
        "{} reads",
        sc.reads.reads.len()
    );

    // --- MCAP: TF, reads, Image, CameraInfo ---
    let mcap = tmp.path().join("scan.mcap");
    write_scan_mcap(&d, &sc, &mcap);
    let r = ok(["inspect", s(&mcap)]);
    r.stdout_has(&[
        "acme_rfid/msg/TagRead",
        "sensor_msgs/msg/Image",
        "odom -> base_link",
    ]);
    let im = tmp.path().join("imported_mcap");
    let r = ok([
        "import",
        "ros",
        s(&mcap),
        "--tf",
        "map:base_link",
        "--reads-topic",
        "/rfid/reads",
        "--reads-map",
        MCAP_MAP,
        "--image-topic",
        "/camera/image_raw",
        "--camera-info-topic",
        "/camera/camera_info",
        "--out",
        s(&im),
    ]);
    r.stdout_has(&["T_DC from TF base_link -> camera_optical (static)"]);
    assert!(!r.stderr.contains("warning"), "{}", r.describe());
    assert_no_tmp(tmp.path());
    let got = tagtwin_io::read_tum_file(im.join("trajectory.tum")).unwrap();
    assert_same_trajectory("mcap", &got, &sc.traj);
    let got = tagtwin_io::read_reads_file(im.join("reads.csv")).unwrap();
    assert_same_reads("mcap", &got, &sc.reads);
    assert_same_frames("mcap", &im.join("frames"), &d.join("frames"));
    let cam = tagtwin_io::read_camera_file(im.join("camera.toml")).unwrap();
    let c = &sc.camera;
    assert_eq!((cam.width, cam.height), (c.width, c.height));
    for (a, b) in [
        (cam.fx, c.fx),
        (cam.fy, c.fy),
        (cam.cx, c.cx),
        (cam.cy, c.cy),
    ]
    .into_iter()
    .chain(cam.distortion.into_iter().zip(c.distortion))
    {
        assert!((a - b).abs() <= 1e-12, "camera {a} vs {b}");
    }
    let (a, b) = (pose7(&cam.device_from_camera), pose7(&c.device_from_camera));
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() <= 1e-12, "T_DC {a:?} vs {b:?}");
    }
    assert!(
        (a[3..]
            .iter()
            .zip(&b[3..])
            .map(|(x, y)| x * y)
            .sum::<f64>()
            .abs()
            - 1.0)
            .abs()
            < 1e-12
    );

    // --- ROS 1: PoseStamped, reads in arrays, CompressedImage (PNG) ---
    let bag = tmp.path().join("scan.bag");
    write_scan_bag(&d, &sc, &bag);
    let ib = tmp.path().join("imported_bag");
    ok([
        "import",
        "ros",
        s(&bag),
        "--pose-topic",
        "/slam/pose",
        "--reads-topic",
        "/rfid/reads",
        "--reads-map",
        ROS1_MAP,
        "--image-topic",
        "/camera/image/compressed",
        "--out",
        s(&ib),
    ]);
    let got = tagtwin_io::read_tum_file(ib.join("trajectory.tum")).unwrap();
    assert_same_trajectory("ros1", &got, &sc.traj);
    let got = tagtwin_io::read_reads_file(ib.join("reads.csv")).unwrap();
    assert_same_reads("ros1", &got, &sc.reads);
    assert_same_frames("ros1", &ib.join("frames"), &d.join("frames"));

    // --- localize: the same tags, the same errors ---
    let want_tags = tmp.path().join("tags_sim.csv");
    localize(
        &d,
        &d.join("reads.csv"),
        &d.join("trajectory.tum"),
        &want_tags,
    );
    let (_, want_ev) = eval_json(&d.join("truth.csv"), &want_tags);
    for (name, dir) in [("mcap", &im), ("ros1", &ib)] {
        let tags = tmp.path().join(format!("tags_{name}.csv"));
        localize(
            &d,
            &dir.join("reads.csv"),
            &dir.join("trajectory.tum"),
            &tags,
        );
        assert_same_tags(name, &tags, &want_tags);
        let (_, ev) = eval_json(&d.join("truth.csv"), &tags);
        let (e, w) = (overall_mean_3d(&ev), overall_mean_3d(&want_ev));
        assert!((e - w).abs() <= 1e-9, "{name}: mean 3D error {e} vs {w}");
    }

    // --- track --frames on the imported frames and camera ---
    // (A CameraInfo names no marker dictionary: the flag gives it.)
    let track = |frames: &Path, camera: &Path, out: &Path| {
        ok([
            "track",
            "--frames",
            s(frames),
            "--camera",
            s(camera),
            "--dictionary",
            sc.camera.dictionary.as_deref().unwrap(),
            "--markers",
            s(&d.join("markers.csv")),
            "--out",
            s(out),
        ])
    };
    let want_tr = tmp.path().join("tracked_sim.tum");
    track(&d.join("frames"), &d.join("camera.toml"), &want_tr);
    let got_tr = tmp.path().join("tracked_mcap.tum");
    track(&im.join("frames"), &im.join("camera.toml"), &got_tr);
    let (g, w) = (
        tagtwin_io::read_tum_file(&got_tr).unwrap(),
        tagtwin_io::read_tum_file(&want_tr).unwrap(),
    );
    assert!(w.len() >= 20, "{} tracked poses", w.len());
    assert_same_trajectory("track --frames", &g, &w);

    // --- twin from the imported trajectory and the tags localized from it ---
    let twin = |tags: &Path, traj: &Path, out: &Path| {
        ok([
            "twin",
            "--dataset",
            s(&d),
            "--tags",
            s(tags),
            "--trajectory",
            s(traj),
            "--out",
            s(out),
        ]);
        std::fs::read_to_string(out.join("inventory.csv")).unwrap()
    };
    let want_inv = twin(
        &want_tags,
        &d.join("trajectory.tum"),
        &tmp.path().join("twin_sim"),
    );
    let got_inv = twin(
        &tmp.path().join("tags_mcap.csv"),
        &im.join("trajectory.tum"),
        &tmp.path().join("twin_mcap"),
    );
    assert!(want_inv.lines().count() > 30);
    assert_same_csv("inventory.csv", &got_inv, &want_inv);
}

/// The same rows and columns; numbers within 1e-9, other cells equal.
fn assert_same_csv(what: &str, got: &str, want: &str) {
    assert_eq!(got.lines().count(), want.lines().count(), "{what}: rows");
    for (i, (g, w)) in got.lines().zip(want.lines()).enumerate() {
        let (g, w): (Vec<&str>, Vec<&str>) = (g.split(',').collect(), w.split(',').collect());
        assert_eq!(g.len(), w.len(), "{what} line {i}");
        for (a, b) in g.iter().zip(&w) {
            match (a.parse::<f64>(), b.parse::<f64>()) {
                (Ok(x), Ok(y)) => assert!((x - y).abs() <= 1e-9, "{what} line {i}: {x} vs {y}"),
                _ => assert_eq!(a, b, "{what} line {i}"),
            }
        }
    }
}
