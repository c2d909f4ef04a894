//! Robot logs end to end: a simulated scan written as a ROS 1 bag (the
//! trajectory as PoseStamped, the reads as a driver's own message type with
//! its definition), imported with `tagtwin import ros`, and localized; the
//! result must be what the original files give. Plus `inspect BAG` and the
//! errors of `import ros`.

#![allow(clippy::unwrap_used)]

mod common;

use std::ffi::OsStr;
use std::path::Path;

use common::*;
use tagtwin_rosbag::ros1_write::{Ros1Compression, Ros1Connection, write_ros1_bag};

const POSE_DEF: &str = "Header header\ngeometry_msgs/Pose pose\n\
================================================================================\n\
MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n\
================================================================================\n\
MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n\
================================================================================\n\
MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n\
================================================================================\n\
MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";

const READ_DEF: &str = "Header header\nstring epc\nuint16 antenna\nfloat64 rssi\nfloat64 phase\nfloat64 carrier_hz\n\
================================================================================\n\
MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n";

fn header(b: &mut Vec<u8>, seq: u32, t_s: f64, frame: &str) -> u64 {
    let ns = (t_s * 1e9).round() as u64;
    b.extend_from_slice(&seq.to_le_bytes());
    b.extend_from_slice(&((ns / 1_000_000_000) as u32).to_le_bytes());
    b.extend_from_slice(&((ns % 1_000_000_000) as u32).to_le_bytes());
    b.extend_from_slice(&(frame.len() as u32).to_le_bytes());
    b.extend_from_slice(frame.as_bytes());
    ns
}

/// The scan in `dir` as a bag: /slam/pose and /rfid/reads.
fn write_scan_bag(dir: &Path, bag: &Path) {
    let traj = tagtwin_io::read_tum_file(dir.join("trajectory.tum")).unwrap();
    let log = tagtwin_io::read_reads_file(dir.join("reads.csv")).unwrap();
    let conns = vec![
        Ros1Connection {
            topic: "/slam/pose".into(),
            type_name: "geometry_msgs/PoseStamped".into(),
            definition: POSE_DEF.into(),
        },
        Ros1Connection {
            topic: "/rfid/reads".into(),
            type_name: "acme_rfid/TagRead".into(),
            definition: READ_DEF.into(),
        },
    ];
    let mut msgs = Vec::new();
    for (i, (t, p)) in traj.times_s().iter().zip(traj.poses()).enumerate() {
        let mut b = Vec::new();
        let ns = header(&mut b, i as u32, *t, "map");
        let q = p.rotation.quaternion();
        let v = p.translation.vector;
        for x in [v.x, v.y, v.z, q.i, q.j, q.k, q.w] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        msgs.push((0, ns, b));
    }
    for (i, r) in log.reads.iter().enumerate() {
        let mut b = Vec::new();
        let ns = header(&mut b, i as u32, r.time_s, "reader");
        let epc = log.epc(r.tag).to_string();
        b.extend_from_slice(&(epc.len() as u32).to_le_bytes());
        b.extend_from_slice(epc.as_bytes());
        b.extend_from_slice(&(r.antenna as u16).to_le_bytes());
        for x in [r.rssi_dbm, r.phase_rad, r.frequency_hz] {
            b.extend_from_slice(&x.unwrap().to_le_bytes());
        }
        msgs.push((1, ns, b));
    }
    msgs.sort_by_key(|m| m.1);
    let mut f = std::fs::File::create(bag).unwrap();
    write_ros1_bag(&mut f, &conns, &msgs, Ros1Compression::Lz4, 512 * 1024).unwrap();
}

fn localize(reads: &Path, traj: &Path, device: &Path, out: &Path) -> String {
    ok([
        OsStr::new("localize"),
        OsStr::new("--reads"),
        reads.as_os_str(),
        OsStr::new("--trajectory"),
        traj.as_os_str(),
        OsStr::new("--device"),
        device.as_os_str(),
        OsStr::new("--method"),
        OsStr::new("centroid"),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    std::fs::read_to_string(out).unwrap()
}

#[test]
fn a_simulated_scan_as_a_bag_imports_and_localizes_like_the_files() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("scan");
    ok([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        d.as_os_str(),
        OsStr::new("--seed"),
        OsStr::new("5"),
    ]);
    let bag = tmp.path().join("scan.bag");
    write_scan_bag(&d, &bag);
    let r = ok([OsStr::new("inspect"), bag.as_os_str()]);
    r.stdout_has(&[
        "/slam/pose",
        "geometry_msgs/PoseStamped",
        "acme_rfid/TagRead",
    ]);
    let imp = tmp.path().join("imported");
    let r = ok([
        OsStr::new("import"),
        OsStr::new("ros"),
        bag.as_os_str(),
        OsStr::new("--pose-topic"),
        OsStr::new("/slam/pose"),
        OsStr::new("--reads-topic"),
        OsStr::new("/rfid/reads"),
        OsStr::new("--reads-map"),
        OsStr::new("epc=epc,antenna=antenna,rssi_dbm=rssi,phase_rad=phase,frequency_hz=carrier_hz"),
        OsStr::new("--out"),
        imp.as_os_str(),
    ]);
    r.stdout_has(&["trajectory.tum:", "reads.csv:"]);
    let want = localize(
        &d.join("reads.csv"),
        &d.join("trajectory.tum"),
        &d.join("device.toml"),
        &tmp.path().join("want.csv"),
    );
    let got = localize(
        &imp.join("reads.csv"),
        &imp.join("trajectory.tum"),
        &d.join("device.toml"),
        &tmp.path().join("got.csv"),
    );
    // Same tags, positions within 1 um (stamps pass through nanoseconds).
    let rows = |t: &str| -> Vec<Vec<String>> {
        t.lines()
            .skip(1)
            .map(|l| l.split(',').map(String::from).collect())
            .collect()
    };
    let (w, g) = (rows(&want), rows(&got));
    assert_eq!(w.len(), g.len());
    assert!(w.len() > 10);
    for (a, b) in w.iter().zip(&g) {
        assert_eq!(a[0], b[0]);
        for k in 1..4 {
            let (x, y): (f64, f64) = (a[k].parse().unwrap(), b[k].parse().unwrap());
            assert!((x - y).abs() < 1e-6, "{} col {k}: {x} vs {y}", a[0]);
        }
    }
}

#[test]
fn import_ros_errors_name_what_is_there() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("b.bag");
    let mut f = std::fs::File::create(&bag).unwrap();
    let mut b = Vec::new();
    header(&mut b, 0, 1.0, "map");
    b.extend_from_slice(&[0u8; 56]);
    let conns = vec![Ros1Connection {
        topic: "/slam/pose".into(),
        type_name: "geometry_msgs/PoseStamped".into(),
        definition: POSE_DEF.into(),
    }];
    write_ros1_bag(
        &mut f,
        &conns,
        &[(0, 1_000_000_000, b)],
        Ros1Compression::None,
        1024,
    )
    .unwrap();
    let out = tmp.path().join("out");
    let r = fails([
        OsStr::new("import"),
        OsStr::new("ros"),
        bag.as_os_str(),
        OsStr::new("--pose-topic"),
        OsStr::new("/odom"),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    r.stderr_has(&["no topic '/odom'", "/slam/pose (geometry_msgs/PoseStamped)"]);
    assert!(!out.exists());
    let r = fails([
        OsStr::new("import"),
        OsStr::new("ros"),
        bag.as_os_str(),
        OsStr::new("--reads-topic"),
        OsStr::new("/slam/pose"),
        OsStr::new("--reads-map"),
        OsStr::new("epc=pose.tag"),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    r.stderr_has(&["no field 'pose.tag'", "pose.position.x (float64)"]);
    let r = fails([
        OsStr::new("import"),
        OsStr::new("ros"),
        bag.as_os_str(),
        OsStr::new("--tf"),
        OsStr::new("map:base"),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    r.stderr_has(&["no TF path from 'map' to 'base'", "no TF links"]);
    assert!(!out.exists());
}

#[test]
fn a_cut_bag_warns_with_its_offset_and_strict_refuses_it() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full.bag");
    let conns = vec![Ros1Connection {
        topic: "/slam/pose".into(),
        type_name: "geometry_msgs/PoseStamped".into(),
        definition: POSE_DEF.into(),
    }];
    let msgs: Vec<(usize, u64, Vec<u8>)> = (0..400)
        .map(|i| {
            let mut b = Vec::new();
            let ns = header(&mut b, i, 1.0 + i as f64 * 0.1, "map");
            for x in [i as f64, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
                b.extend_from_slice(&x.to_le_bytes());
            }
            (0, ns, b)
        })
        .collect();
    let mut f = std::fs::File::create(&full).unwrap();
    write_ros1_bag(&mut f, &conns, &msgs, Ros1Compression::Lz4, 4096).unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let n = bytes.len() * 6 / 10;
    let bag = tmp.path().join("cut.bag");
    std::fs::write(&bag, &bytes[..n]).unwrap();
    fn import<'a>(bag: &'a Path, out: &'a Path, strict: bool) -> Vec<&'a OsStr> {
        let mut a = vec![
            OsStr::new("import"),
            OsStr::new("ros"),
            bag.as_os_str(),
            OsStr::new("--pose-topic"),
            OsStr::new("/slam/pose"),
            OsStr::new("--out"),
            out.as_os_str(),
        ];
        if strict {
            a.push(OsStr::new("--strict"));
        }
        a
    }
    let at = format!("byte {n}");
    let out = tmp.path().join("kept");
    let r = ok(import(&bag, &out, false));
    r.stderr_has(&["warning:", "cut short", &at]);
    let kept = tagtwin_io::read_tum_file(out.join("trajectory.tum")).unwrap();
    assert!(kept.len() > 100 && kept.len() < 400, "{} poses", kept.len());
    for (i, p) in kept.poses().iter().enumerate() {
        assert_eq!(p.translation.vector.x, i as f64);
    }
    let out = tmp.path().join("strict");
    let r = fails(import(&bag, &out, true));
    r.stderr_has(&["cut short at", &at, "Nothing was written (--strict)"]);
    assert!(!out.exists());
}
