//! MCAP files written here with the `mcap` crate as rosbag2 writes them
//! (ros2msg schemas, CDR payloads, chunked), zstd and lz4, with and without
//! the summary section and indexes. The references are independent of the
//! reader: poses built here, and the TF chain composed here in closed form
//! (every link turns about z only, so the chain's yaw is the sum of the
//! links' yaws and its position `p_mo + R(yaw_mo) (p_ob + R(yaw_ob) p_bl)`;
//! map -> odom moves linearly in time, so tf2's lerp/slerp between its
//! stamps is exact).
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::Path;

use mcap::records::MessageHeader;
use tagtwin_rosbag::cdr_write::{CdrWriter, TF_MESSAGE_DEF, odometry, tf_message};
use tagtwin_rosbag::{Bag, BagError, Container, ImportOptions, ReadsMap};

fn yaw_q(yaw: f64) -> [f64; 4] {
    [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()]
}

/// map -> odom at t seconds (10 Hz, from t = 1 s): drifting linearly.
fn map_odom(t: f64) -> ([f64; 2], f64) {
    ([0.5 + 0.01 * t, -0.2 + 0.02 * t], 0.1 + 0.005 * t)
}

/// odom -> base_link at t (50 Hz from t = 0): a circle.
fn odom_base(t: f64) -> ([f64; 2], f64) {
    (
        [2.0 * (0.3 * t).cos(), 2.0 * (0.3 * t).sin()],
        0.3 * t + 1.57,
    )
}

const BASE_LASER: ([f64; 3], f64) = ([0.2, 0.05, 0.3], 0.25);

fn pose7(p: [f64; 3], yaw: f64) -> [f64; 7] {
    let q = yaw_q(yaw);
    [p[0], p[1], p[2], q[0], q[1], q[2], q[3]]
}

const NS: i64 = 1_000_000_000;
const T0: i64 = 1_700_000_000 * NS;

fn rot(yaw: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// The expected map -> laser at t: (x, y, z, yaw).
fn expected(t: f64) -> [f64; 4] {
    let (pmo, ymo) = map_odom(t);
    let (pob, yob) = odom_base(t);
    let (pbl, ybl) = BASE_LASER;
    let inner = rot(yob, [pbl[0], pbl[1]]);
    let a = rot(ymo, [pob[0] + inner[0], pob[1] + inner[1]]);
    [pmo[0] + a[0], pmo[1] + a[1], pbl[2], ymo + yob + ybl]
}

const READS_DEF: &str = "std_msgs/Header header\nrfid_msgs/TagRead[] tags\n\
================================================================================\n\
MSG: rfid_msgs/TagRead\nstring epc\nint32 antenna_port\nfloat32 rssi\nfloat64 phase\n";

const ODOM_DEF: &str = "std_msgs/Header header\nstring child_frame_id\n\
geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n";

fn write_mcap(path: &Path, compression: Option<mcap::Compression>, summary: bool) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut opts = mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(Some(8 * 1024))
        .profile("ros2");
    if !summary {
        opts = opts
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_statistics(false)
            .emit_message_indexes(false)
            .emit_chunk_indexes(false);
    }
    let mut w = opts.create(f).unwrap();
    let none = BTreeMap::new();
    let tf_s = w
        .add_schema(
            "tf2_msgs/msg/TFMessage",
            "ros2msg",
            TF_MESSAGE_DEF.as_bytes(),
        )
        .unwrap();
    let tf = w.add_channel(tf_s, "/tf", "cdr", &none).unwrap();
    let tfs = w.add_channel(tf_s, "/tf_static", "cdr", &none).unwrap();
    let od_s = w
        .add_schema("nav_msgs/msg/Odometry", "ros2msg", ODOM_DEF.as_bytes())
        .unwrap();
    let od = w.add_channel(od_s, "/odom", "cdr", &none).unwrap();
    let rd_s = w
        .add_schema("rfid_msgs/msg/TagReads", "ros2msg", READS_DEF.as_bytes())
        .unwrap();
    let rd = w.add_channel(rd_s, "/rfid/reads", "cdr", &none).unwrap();
    let mut seq = 0;
    let mut put = |w: &mut mcap::Writer<_>, ch: u16, t: i64, data: &[u8]| {
        seq += 1;
        let h = MessageHeader {
            channel_id: ch,
            sequence: seq,
            log_time: t as u64 + 500,
            publish_time: t as u64,
        };
        w.write_to_known_channel(&h, data).unwrap();
    };
    let (pbl, ybl) = BASE_LASER;
    put(
        &mut w,
        tfs,
        T0,
        &tf_message(&[(T0, "base_link", "laser", pose7(pbl, ybl))]),
    );
    for k in 0..500 {
        // 10 s at 50 Hz
        let t = T0 + k * NS / 50;
        let ts = k as f64 / 50.0;
        let (p, y) = odom_base(ts);
        put(
            &mut w,
            tf,
            t,
            &tf_message(&[(t, "odom", "base_link", pose7([p[0], p[1], 0.0], y))]),
        );
        if k % 5 == 0 && k >= 50 {
            let (p, y) = map_odom(ts);
            put(
                &mut w,
                tf,
                t,
                &tf_message(&[(t, "/map", "odom", pose7([p[0], p[1], 0.0], y))]),
            );
        }
        if k % 2 == 0 {
            let mut cov = [0.0; 36];
            cov[0] = 0.01 + ts;
            cov[35] = 0.002;
            put(
                &mut w,
                od,
                t,
                &odometry(t, "odom", "base_link", pose7([p[0], p[1], 0.0], y), &cov),
            );
        }
        if k % 10 == 0 {
            let mut m = CdrWriter::new();
            m.header(t, "reader").u32(2);
            for j in 0..2u32 {
                m.string(&format!("3034000000000000000000{:02x}", j + 1))
                    .i32(j as i32 + 1)
                    .f32(-50.5 - j as f32)
                    .f64(0.25 * j as f64 + ts);
            }
            put(&mut w, rd, t, &m.finish());
        }
    }
    w.finish().unwrap();
}

fn variants() -> Vec<(&'static str, Option<mcap::Compression>, bool)> {
    vec![
        ("zstd+summary", Some(mcap::Compression::Zstd), true),
        ("lz4+summary", Some(mcap::Compression::Lz4), true),
        ("zstd", Some(mcap::Compression::Zstd), false),
        ("lz4", Some(mcap::Compression::Lz4), false),
        ("none", None, true),
    ]
}

#[test]
fn tf_chain_odometry_and_reads_from_every_variant() {
    let dir = tempfile::tempdir().unwrap();
    for (name, c, summary) in variants() {
        let p = dir.path().join(format!("{name}.mcap"));
        write_mcap(&p, c, summary);
        let bag = Bag::open(&p).unwrap();
        assert_eq!(bag.container, Container::Mcap);
        // The TF chain map -> laser: three links, two dynamic.
        let imp = tagtwin_rosbag::collect(
            &bag,
            &ImportOptions {
                tf: Some(("map".into(), "laser".into())),
                ..Default::default()
            },
            None,
        )
        .unwrap();
        assert!(imp.cut.is_none(), "{name}");
        let poses = imp.poses.unwrap();
        // odom -> base_link drives (500 stamps); map -> odom spans 1.0 .. 9.9 s,
        // so the stamps before 1 s (50) and after 9.9 s (4) are skipped.
        assert_eq!(poses.outside_span, 54, "{name}");
        assert_eq!(poses.rows.len(), 446, "{name}");
        for (t, v) in &poses.rows {
            let ts = (t - T0) as f64 / 1e9;
            let e = expected(ts);
            let yaw = 2.0 * v[5].atan2(v[6]);
            let dyaw = (yaw - e[3] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            assert!(
                (v[0] - e[0]).abs() < 1e-6
                    && (v[1] - e[1]).abs() < 1e-6
                    && (v[2] - e[2]).abs() < 1e-6,
                "{name} t={ts}: {v:?} vs {e:?}"
            );
            assert!(dyaw.abs() < 1e-6, "{name} t={ts}: yaw {yaw} vs {}", e[3]);
        }
        // Odometry with its covariance.
        let od = tagtwin_rosbag::collect(
            &bag,
            &ImportOptions {
                pose_topic: Some("/odom".into()),
                ..Default::default()
            },
            None,
        )
        .unwrap()
        .poses
        .unwrap();
        assert_eq!(od.rows.len(), 250);
        let cov = od.covariance.unwrap();
        assert_eq!(cov.len(), 250);
        assert!((cov[10][0] - (0.01 + 20.0 / 50.0)).abs() < 1e-12 && cov[10][35] == 0.002);
        let (p, y) = odom_base(0.4);
        assert!(
            (od.rows[10].1[0] - p[0]).abs() < 1e-12
                && (od.rows[10].1[6] - yaw_q(y)[3]).abs() < 1e-12
        );
        // Reads decoded from the schema.
        let map: ReadsMap = "epc=tags[].epc,antenna=tags[].antenna_port,rssi_dbm=tags[].rssi,phase_rad=tags[].phase"
            .parse()
            .unwrap();
        let r = tagtwin_rosbag::collect(
            &bag,
            &ImportOptions {
                reads_topic: Some("/rfid/reads".into()),
                reads_map: Some(map),
                ..Default::default()
            },
            None,
        )
        .unwrap()
        .reads
        .unwrap();
        assert_eq!(r.reads.len(), 100);
        assert_eq!(r.epcs.len(), 2);
        let second = &r.reads[3];
        assert_eq!(second.antenna, 2);
        assert!((second.rssi_dbm.unwrap() + 51.5).abs() < 1e-6);
        assert!((second.time_s - (T0 as f64 / 1e9 + 0.2)).abs() < 1e-6);
        assert!((second.phase_rad.unwrap() - 0.45).abs() < 1e-12);
    }
}

#[test]
fn a_cut_mcap_keeps_what_came_before() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("full.mcap");
    write_mcap(&p, Some(mcap::Compression::Zstd), true);
    let opts = ImportOptions {
        pose_topic: Some("/odom".into()),
        ..Default::default()
    };
    let all = tagtwin_rosbag::collect(&Bag::open(&p).unwrap(), &opts, None).unwrap();
    let all = all.poses.unwrap().rows;
    let bytes = std::fs::read(&p).unwrap();
    let n = bytes.len() / 2;
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..n]).unwrap();
    let imp = tagtwin_rosbag::collect(&Bag::open(&cut).unwrap(), &opts, None).unwrap();
    let c = imp.cut.expect("cut reported");
    assert_eq!(c.offset, n as u64);
    let rows = imp.poses.unwrap().rows;
    assert!(!rows.is_empty() && rows.len() < all.len());
    assert_eq!(rows[..], all[..rows.len()]);
}

#[test]
fn bad_requests_say_what_is_there() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.mcap");
    write_mcap(&p, Some(mcap::Compression::Lz4), false);
    let bag = Bag::open(&p).unwrap();
    let run = |o: ImportOptions| tagtwin_rosbag::collect(&bag, &o, None).unwrap_err();
    // A field the message lacks: its fields are listed.
    let e = run(ImportOptions {
        reads_topic: Some("/rfid/reads".into()),
        reads_map: Some("epc=tags[].epc,rssi_dbm=tags[].power".parse().unwrap()),
        ..Default::default()
    });
    let m = e.to_string();
    assert!(
        matches!(e, BagError::Field { .. })
            && m.contains("no field 'tags[].power'")
            && m.contains("tags[].rssi (float32)"),
        "{m}"
    );
    // A TF chain with no path: the tree and its connected groups.
    let e = run(ImportOptions {
        tf: Some(("map".into(), "camera".into())),
        ..Default::default()
    });
    let m = e.to_string();
    assert!(
        m.contains("no TF path from 'map' to 'camera'")
            && m.contains("base_link -> laser: static")
            && m.contains("connected group 1: base_link, laser, map, odom"),
        "{m}"
    );
    // An unsupported type for poses.
    let e = run(ImportOptions {
        pose_topic: Some("/rfid/reads".into()),
        ..Default::default()
    });
    assert!(
        e.to_string().contains("rfid_msgs/msg/TagReads")
            && e.to_string().contains("nav_msgs/Odometry"),
        "{e}"
    );
    // A topic that is not there: every topic with its type.
    let e = run(ImportOptions {
        pose_topic: Some("/gps".into()),
        ..Default::default()
    });
    assert!(
        e.to_string().contains("/odom (nav_msgs/msg/Odometry)"),
        "{e}"
    );
    // And nothing is written when an import fails.
    let out = dir.path().join("out");
    let r = tagtwin_rosbag::import(
        &bag,
        &ImportOptions {
            pose_topic: Some("/odom".into()),
            tf: None,
            reads_topic: Some("/rfid/reads".into()),
            reads_map: Some("epc=tags[].nope".parse().unwrap()),
            ..Default::default()
        },
        &out,
    );
    assert!(r.is_err() && !out.exists());
}

/// `T_DC` without `--tf`: the device frame is the pose topic's child frame
/// (Odometry's `child_frame_id`), and a static TF link from it to the
/// CameraInfo's frame is camera.toml's `T_DC` (the link written here is the
/// reference). PoseStamped names no child frame: `T_DC` stays identity.
#[test]
fn camera_pose_on_the_device_from_tf_without_the_tf_flag() {
    use tagtwin_rosbag::Encoding;
    use tagtwin_rosbag::cdr_write::{camera_info, pose_stamped, tf_message};
    use tagtwin_rosbag::mcap_write::{McapChannel, McapCompression, McapSummary};
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cam.mcap");
    let ch = |topic: &str, ty: &str| McapChannel {
        topic: topic.into(),
        type_name: ty.into(),
        definition: String::new(),
    };
    let chans = [
        ch("/odom", "nav_msgs/msg/Odometry"),
        ch("/pose", "geometry_msgs/msg/PoseStamped"),
        ch("/tf_static", "tf2_msgs/msg/TFMessage"),
        ch("/camera/camera_info", "sensor_msgs/msg/CameraInfo"),
        ch("/camera2/camera_info", "sensor_msgs/msg/CameraInfo"),
    ];
    let q = yaw_q(0.7);
    // base_link -> camera_optical: the optical frame (z forward) turned
    // about x by -90 degrees and about the vertical by 0.7 rad.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let qx = [-h, 0.0, 0.0, h];
    let qc = [
        q[3] * qx[0] + q[0] * qx[3] + q[1] * qx[2] - q[2] * qx[1],
        q[3] * qx[1] - q[0] * qx[2] + q[1] * qx[3] + q[2] * qx[0],
        q[3] * qx[2] + q[0] * qx[1] - q[1] * qx[0] + q[2] * qx[3],
        q[3] * qx[3] - q[0] * qx[0] - q[1] * qx[1] - q[2] * qx[2],
    ];
    let link = [0.12, -0.04, 0.35, qc[0], qc[1], qc[2], qc[3]];
    let k = [500.0, 0.0, 320.0, 0.0, 501.0, 240.0, 0.0, 0.0, 1.0];
    let mut msgs: Vec<(usize, u64, Vec<u8>)> = vec![(
        2,
        T0 as u64,
        tf_message(&[(T0, "base_link", "camera_optical", link)]),
    )];
    msgs.push((
        3,
        T0 as u64,
        camera_info(
            Encoding::Cdr,
            T0,
            "camera_optical",
            (640, 480),
            "plumb_bob",
            &[0.0; 5],
            k,
        ),
    ));
    msgs.push((
        4,
        T0 as u64,
        camera_info(
            Encoding::Cdr,
            T0,
            "elsewhere",
            (640, 480),
            "plumb_bob",
            &[0.0; 5],
            k,
        ),
    ));
    for i in 0..20i64 {
        let t = T0 + i * NS / 10;
        let pose = pose7([0.1 * i as f64, 0.0, 0.0], 0.0);
        msgs.push((
            0,
            t as u64,
            odometry(t, "odom", "base_link", pose, &[0.0; 36]),
        ));
        msgs.push((1, t as u64, pose_stamped(Encoding::Cdr, t, "odom", pose)));
    }
    tagtwin_rosbag::mcap_write::write_mcap(
        std::fs::File::create(&p).unwrap(),
        &chans,
        &msgs,
        McapCompression::Zstd,
        McapSummary::Full,
        4096,
    )
    .unwrap();
    let bag = Bag::open(&p).unwrap();
    let run = |pose: &str, info: &str| {
        tagtwin_rosbag::collect(
            &bag,
            &ImportOptions {
                pose_topic: Some(pose.into()),
                camera_info_topic: Some(info.into()),
                ..Default::default()
            },
            None,
        )
        .unwrap()
    };
    let imp = run("/odom", "/camera/camera_info");
    assert_eq!(imp.camera_device.as_deref(), Some("base_link"));
    let cp = imp.camera_pose.as_ref().expect("T_DC from TF");
    assert_eq!(cp.chain, "base_link -> camera_optical (static)");
    let cam = imp.camera.unwrap();
    let t = cam.device_from_camera.translation.vector;
    let r = cam.device_from_camera.rotation.quaternion();
    for (a, b) in [t.x, t.y, t.z].iter().zip(&link[..3]) {
        assert!((a - b).abs() <= 1e-12, "{t:?} vs {link:?}");
    }
    // The same rotation (q or -q).
    let dot = r.i * link[3] + r.j * link[4] + r.k * link[5] + r.w * link[6];
    assert!((dot.abs() - 1.0).abs() <= 1e-12, "{r:?} vs {link:?}");
    // A camera frame no static link reaches from base_link: identity.
    let imp = run("/odom", "/camera2/camera_info");
    assert_eq!(imp.camera_device.as_deref(), Some("base_link"));
    assert!(imp.camera_pose.is_none());
    assert_eq!(imp.camera_frame.as_deref(), Some("elsewhere"));
    let cam = imp.camera.unwrap();
    assert_eq!(
        cam.device_from_camera,
        tagtwin_core::trajectory::Pose::identity()
    );
    // PoseStamped names no device frame: identity, and no device.
    let imp = run("/pose", "/camera/camera_info");
    assert!(imp.camera_device.is_none() && imp.camera_pose.is_none());
    let cam = imp.camera.unwrap();
    assert_eq!(
        cam.device_from_camera,
        tagtwin_core::trajectory::Pose::identity()
    );
}
