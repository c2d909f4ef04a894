//! ROS 1 bags written with every chunk compression, cut short, and damaged.
//! The reference is the real bag's own content (read by the uncompressed
//! path, which `real_bags.rs` checks against an independent decoder), or
//! messages made here with known values.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use tagtwin_rosbag::ros1_write::{Ros1Compression, Ros1Connection, write_ros1_bag};
use tagtwin_rosbag::{Bag, BagError, ImportOptions};

const POSE_STAMPED: &str = "Header header\ngeometry_msgs/Pose pose\n\
================================================================================\n\
MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n\
================================================================================\n\
MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n\
================================================================================\n\
MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n\
================================================================================\n\
MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";

/// A ROS 1 PoseStamped, serialized by hand.
fn pose_stamped(seq: u32, t_ns: u64, p: [f64; 7]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&seq.to_le_bytes());
    b.extend_from_slice(&((t_ns / 1_000_000_000) as u32).to_le_bytes());
    b.extend_from_slice(&((t_ns % 1_000_000_000) as u32).to_le_bytes());
    b.extend_from_slice(&3u32.to_le_bytes());
    b.extend_from_slice(b"map");
    for v in p {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

fn pose_of(i: usize) -> [f64; 7] {
    let a = i as f64 * 0.01;
    [
        a.cos(),
        a.sin(),
        0.1 * a,
        0.0,
        0.0,
        (a / 2.0).sin(),
        (a / 2.0).cos(),
    ]
}

fn write_bag(path: &std::path::Path, n: usize, c: Ros1Compression) {
    let conns = vec![Ros1Connection {
        topic: "/pose".into(),
        type_name: "geometry_msgs/PoseStamped".into(),
        definition: POSE_STAMPED.into(),
    }];
    let msgs: Vec<(usize, u64, Vec<u8>)> = (0..n)
        .map(|i| {
            let t = 1_000_000_000 + i as u64 * 10_000_000;
            (0, t + 1000, pose_stamped(i as u32, t, pose_of(i)))
        })
        .collect();
    let mut f = std::fs::File::create(path).unwrap();
    write_ros1_bag(&mut f, &conns, &msgs, c, 16 * 1024).unwrap();
}

fn poses(bag: &std::path::Path) -> (Vec<(i64, [f64; 7])>, Option<tagtwin_rosbag::Cut>) {
    let imp = tagtwin_rosbag::collect(
        &Bag::open(bag).unwrap(),
        &ImportOptions {
            pose_topic: Some("/pose".into()),
            ..Default::default()
        },
        None,
    )
    .unwrap();
    (imp.poses.unwrap().rows, imp.cut)
}

fn tmp() -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().to_path_buf();
    (d, p)
}

#[test]
fn every_compression_gives_every_pose_exactly() {
    let (_d, dir) = tmp();
    for c in [
        Ros1Compression::None,
        Ros1Compression::Bz2,
        Ros1Compression::Lz4,
    ] {
        let p = dir.join(format!("{c:?}.bag"));
        write_bag(&p, 2000, c);
        let (rows, cut) = poses(&p);
        assert!(cut.is_none(), "{c:?}");
        assert_eq!(rows.len(), 2000);
        for (i, (t, v)) in rows.iter().enumerate() {
            assert_eq!(*t, 1_000_000_000 + i as i64 * 10_000_000);
            assert_eq!(*v, pose_of(i), "{c:?} pose {i}");
        }
    }
}

#[test]
fn the_real_bag_recompressed_reads_the_same() {
    // Every message of the real bag, rewritten with bz2 and lz4 chunks.
    let root = std::env::var_os("TAGTWIN_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/work/shared/data"));
    let src = root.join("ros/ROS_example.bag");
    if !src.exists() {
        eprintln!("skipping: {} not found", src.display());
        return;
    }
    let bag = Bag::open(&src).unwrap();
    let mut conns: Vec<Ros1Connection> = Vec::new();
    let mut msgs = Vec::new();
    let end = bag
        .scan(&mut |ci, c, t, data| {
            if conns.len() <= ci {
                conns.push(Ros1Connection {
                    topic: c.topic.clone(),
                    type_name: c.type_name.clone(),
                    definition: c.definition.clone().unwrap_or_default(),
                });
            }
            msgs.push((ci, t, data.to_vec()));
            Ok(())
        })
        .unwrap();
    assert_eq!(end.connections.len(), 3);
    let (_d, dir) = tmp();
    let opts = ImportOptions {
        pose_topic: Some("groundtruth".into()),
        ..Default::default()
    };
    let want = tagtwin_rosbag::collect(&bag, &opts, None)
        .unwrap()
        .poses
        .unwrap()
        .rows;
    for c in [Ros1Compression::Bz2, Ros1Compression::Lz4] {
        let p = dir.join("re.bag");
        let mut f = std::fs::File::create(&p).unwrap();
        write_ros1_bag(&mut f, &conns, &msgs, c, 256 * 1024).unwrap();
        let got = tagtwin_rosbag::collect(&Bag::open(&p).unwrap(), &opts, None)
            .unwrap()
            .poses
            .unwrap()
            .rows;
        assert_eq!(got, want, "{c:?}");
    }
}

#[test]
fn a_cut_bag_keeps_what_came_before_and_says_where() {
    let (_d, dir) = tmp();
    for c in [
        Ros1Compression::None,
        Ros1Compression::Bz2,
        Ros1Compression::Lz4,
    ] {
        let full = dir.join("full.bag");
        write_bag(&full, 2000, c);
        let bytes = std::fs::read(&full).unwrap();
        let (all, _) = poses(&full);
        for frac in [0.3, 0.55, 0.8] {
            let n = (bytes.len() as f64 * frac) as usize;
            let cut_path = dir.join("cut.bag");
            std::fs::write(&cut_path, &bytes[..n]).unwrap();
            let (rows, cut) = poses(&cut_path);
            let cut = cut.unwrap_or_else(|| panic!("{c:?} at {n}: no cut reported"));
            assert_eq!(cut.offset, n as u64, "{c:?}: {}", cut.what);
            // What was read is a prefix of the full bag, and not empty.
            assert!(
                !rows.is_empty() && rows.len() < all.len(),
                "{c:?} {frac}: {}",
                rows.len()
            );
            assert_eq!(rows[..], all[..rows.len()]);
        }
    }
}

#[test]
fn a_compression_the_build_lacks_is_named() {
    let (_d, dir) = tmp();
    let p = dir.join("z.bag");
    write_bag(&p, 10, Ros1Compression::None);
    let mut b = std::fs::read(&p).unwrap();
    // Rename the chunk's compression "none" to "zstd" (same header length).
    let i = b
        .windows(16)
        .position(|w| w == b"compression=none")
        .unwrap();
    b[i + 12..i + 16].copy_from_slice(b"zstd");
    std::fs::write(&p, &b).unwrap();
    let err = tagtwin_rosbag::collect(
        &Bag::open(&p).unwrap(),
        &ImportOptions {
            pose_topic: Some("/pose".into()),
            ..Default::default()
        },
        None,
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, BagError::Compression { .. }), "{msg}");
    assert!(
        msg.contains("'zstd'") && msg.contains("none, bz2, lz4") && msg.contains("byte 4109"),
        "{msg}"
    );
}
