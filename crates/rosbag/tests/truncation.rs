//! Logs cut short, in every container: an MCAP cut inside a chunk (zstd,
//! lz4, none; with and without the summary), a ROS 2 sqlite `.db3` cut
//! between or inside pages (one written here with rusqlite as rosbag2 lays
//! it out, and the real `tf_example` when the shared data is there). What
//! came before the cut is kept (a prefix of the full log's messages, not
//! empty), the cut's byte offset is the file's length, and
//! [`OnCut::Fail`] (the CLI's `--strict`) turns it into an error that
//! writes nothing. A compression the build lacks is named with its offset.
//! (ROS 1 cuts: `ros1_containers.rs`.)
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use tagtwin_rosbag::cdr_write::pose_stamped;
use tagtwin_rosbag::mcap_write::{McapChannel, McapCompression, McapSummary, write_mcap};
use tagtwin_rosbag::{Bag, BagError, Container, Encoding, ImportOptions, OnCut};

const N: usize = 3000;

fn pose_of(i: usize) -> [f64; 7] {
    let a = i as f64 * 0.01;
    let (s, c) = (a / 2.0).sin_cos();
    [a.cos() * 3.0, a.sin() * 3.0, 0.1 * a, 0.0, 0.0, s, c]
}

fn stamp(i: usize) -> i64 {
    1_000_000_000 + i as i64 * 33_333_333
}

fn pose_opts(on_cut: OnCut) -> ImportOptions {
    ImportOptions {
        pose_topic: Some("/pose".into()),
        on_cut,
        ..Default::default()
    }
}

fn poses(path: &Path) -> (Vec<(i64, [f64; 7])>, Option<tagtwin_rosbag::Cut>) {
    let imp =
        tagtwin_rosbag::collect(&Bag::open(path).unwrap(), &pose_opts(OnCut::Keep), None).unwrap();
    (imp.poses.unwrap().rows, imp.cut)
}

/// Cut `full` at each fraction: the cut is reported at the new length,
/// the poses read are a non-empty proper prefix; `--strict` refuses it and
/// writes nothing.
fn check_cuts(full: &Path, fractions: &[f64], what: &str) {
    let (all, cut) = poses(full);
    assert!(cut.is_none(), "{what}: the full file is not cut");
    assert_eq!(all.len(), N, "{what}");
    for (i, row) in all.iter().enumerate() {
        assert_eq!(*row, (stamp(i), pose_of(i)), "{what}: pose {i}");
    }
    let bytes = std::fs::read(full).unwrap();
    let dir = full.parent().unwrap();
    for &frac in fractions {
        let n = (bytes.len() as f64 * frac) as usize;
        let cut_path = dir.join(format!(
            "cut-{}",
            full.file_name().unwrap().to_string_lossy()
        ));
        std::fs::write(&cut_path, &bytes[..n]).unwrap();
        let (rows, cut) = poses(&cut_path);
        let cut =
            cut.unwrap_or_else(|| panic!("{what} at {n} of {}: no cut reported", bytes.len()));
        assert_eq!(cut.offset, n as u64, "{what} at {frac}: {}", cut.what);
        assert!(
            !rows.is_empty() && rows.len() < all.len(),
            "{what} at {frac}: {} of {} poses",
            rows.len(),
            all.len()
        );
        assert_eq!(rows[..], all[..rows.len()], "{what} at {frac}");
        // --strict: an error naming the offset, and no output folder.
        let out = dir.join("strict-out");
        let e = tagtwin_rosbag::import(
            &Bag::open(&cut_path).unwrap(),
            &pose_opts(OnCut::Fail),
            &out,
        )
        .unwrap_err();
        assert!(
            matches!(e, BagError::Truncated { offset, .. } if offset == n as u64),
            "{what} at {frac}: {e}"
        );
        assert!(e.to_string().contains(&format!("byte {n}")), "{e}");
        assert!(!out.exists(), "{what}: --strict wrote {}", out.display());
    }
}

fn write_pose_mcap(path: &Path, c: McapCompression, s: McapSummary) {
    let chans = [McapChannel {
        topic: "/pose".into(),
        type_name: "geometry_msgs/msg/PoseStamped".into(),
        definition: String::new(),
    }];
    let msgs: Vec<(usize, u64, Vec<u8>)> = (0..N)
        .map(|i| {
            (
                0,
                stamp(i) as u64,
                pose_stamped(Encoding::Cdr, stamp(i), "map", pose_of(i)),
            )
        })
        .collect();
    write_mcap(
        std::fs::File::create(path).unwrap(),
        &chans,
        &msgs,
        c,
        s,
        16 * 1024,
    )
    .unwrap();
}

#[test]
fn a_cut_mcap_keeps_every_chunk_before_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    for (c, s) in [
        (McapCompression::Zstd, McapSummary::Full),
        (McapCompression::Lz4, McapSummary::None),
        (McapCompression::None, McapSummary::Full),
    ] {
        let p = dir.path().join(format!("{c:?}-{s:?}.mcap"));
        write_pose_mcap(&p, c, s);
        // Inside the data section: every fraction falls inside some chunk
        // (16 KiB chunks; the summary is the last few hundred bytes).
        check_cuts(&p, &[0.13, 0.5, 0.77, 0.9], &format!("mcap {c:?} {s:?}"));
    }
}

/// A rosbag2 sqlite file: the tables rosbag2 (Humble) creates, one topic.
fn write_db3(path: &Path) {
    let db = rusqlite::Connection::open(path).unwrap();
    db.execute_batch(
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
         CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
             serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
         CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
             timestamp INTEGER NOT NULL, data BLOB NOT NULL);
         CREATE INDEX timestamp_idx ON messages (timestamp ASC);
         INSERT INTO schema VALUES (3, 'humble');
         INSERT INTO topics VALUES (1, '/pose', 'geometry_msgs/msg/PoseStamped', 'cdr', '');",
    )
    .unwrap();
    db.execute_batch("BEGIN").unwrap();
    for i in 0..N {
        db.execute(
            "INSERT INTO messages (topic_id, timestamp, data) VALUES (1, ?1, ?2)",
            rusqlite::params![
                stamp(i),
                pose_stamped(Encoding::Cdr, stamp(i), "map", pose_of(i))
            ],
        )
        .unwrap();
    }
    db.execute_batch("COMMIT").unwrap();
}

#[test]
fn a_cut_sqlite_bag_keeps_the_rows_before_the_missing_pages() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("bag");
    std::fs::create_dir(&folder).unwrap();
    let p = folder.join("bag_0.db3");
    write_db3(&p);
    assert_eq!(Bag::open(&p).unwrap().container, Container::Ros2Sqlite);
    // 4096-byte pages: 0.5 cuts between pages or inside one, 0.3 and 0.8 inside.
    check_cuts(&p, &[0.3, 0.5, 0.8], "db3");
}

fn shared(name: &str) -> Option<PathBuf> {
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Some(r) = std::env::var_os("TAGTWIN_SHARED_DATA") {
        roots.push(r.into());
    }
    roots.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    roots
        .into_iter()
        .map(|r| r.join("ros").join(name))
        .find(|p| p.exists())
}

#[test]
fn the_real_sqlite_bag_cut_short_keeps_a_prefix() {
    let Some(src) = shared("tf_example/tf_example.db3") else {
        if std::env::var_os("TAGTWIN_REQUIRE_DATA").is_some_and(|v| v == "1") {
            panic!("ros/tf_example not found and TAGTWIN_REQUIRE_DATA=1");
        }
        eprintln!("skipping: ros/tf_example not found (set TAGTWIN_SHARED_DATA)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(&src).unwrap();
    let opts = ImportOptions {
        tf: Some(("odom".into(), "base_link".into())),
        ..Default::default()
    };
    let full = dir.path().join("full.db3");
    std::fs::write(&full, &bytes).unwrap();
    let all = tagtwin_rosbag::collect(&Bag::open(&full).unwrap(), &opts, None).unwrap();
    assert!(all.cut.is_none());
    let all = all.poses.unwrap().rows;
    assert_eq!(all.len(), 517);
    let n = bytes.len() * 3 / 4 + 100;
    let cut = dir.path().join("cut.db3");
    std::fs::write(&cut, &bytes[..n]).unwrap();
    let imp = tagtwin_rosbag::collect(&Bag::open(&cut).unwrap(), &opts, None).unwrap();
    let c = imp.cut.expect("cut reported");
    assert_eq!(c.offset, n as u64, "{}", c.what);
    let rows = imp.poses.unwrap().rows;
    assert!(
        !rows.is_empty() && rows.len() < all.len(),
        "{} rows",
        rows.len()
    );
    assert_eq!(rows[..], all[..rows.len()]);
}

#[test]
fn an_mcap_chunk_compression_the_build_lacks_is_named_with_its_offset() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("z.mcap");
    write_pose_mcap(&p, McapCompression::Lz4, McapSummary::None);
    let mut b = std::fs::read(&p).unwrap();
    // A chunk record's compression string: u32 length 3, "lz4" -> "bz2".
    let i = b.windows(7).position(|w| w == b"\x03\0\0\0lz4").unwrap();
    b[i + 4..i + 7].copy_from_slice(b"bz2");
    std::fs::write(&p, &b).unwrap();
    let e = tagtwin_rosbag::collect(&Bag::open(&p).unwrap(), &pose_opts(OnCut::Keep), None)
        .unwrap_err();
    let m = e.to_string();
    assert!(
        matches!(e, BagError::Compression { .. })
            && m.contains("'bz2'")
            && m.contains("none, zstd, lz4"),
        "{m}"
    );
    assert!(m.contains("byte "), "{m}");
}

#[test]
fn a_compressed_sqlite_bag_is_named_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("bag");
    std::fs::create_dir(&folder).unwrap();
    write_db3(&folder.join("bag_0.db3"));
    std::fs::write(
        folder.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n  compression_format: zstd\n  compression_mode: FILE\n",
    )
    .unwrap();
    let e = tagtwin_rosbag::collect(&Bag::open(&folder).unwrap(), &pose_opts(OnCut::Keep), None)
        .unwrap_err();
    let m = e.to_string();
    assert!(
        matches!(e, BagError::Compression { .. })
            && m.contains("'zstd'")
            && m.contains("metadata.yaml"),
        "{m}"
    );
}

#[test]
fn a_type_that_cannot_serve_is_named_with_the_supported_ones() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("p.mcap");
    write_pose_mcap(&p, McapCompression::Zstd, McapSummary::Full);
    let bag = Bag::open(&p).unwrap();
    let run = |o: ImportOptions| tagtwin_rosbag::collect(&bag, &o, None).unwrap_err();
    let e = run(ImportOptions {
        image_topic: Some("/pose".into()),
        ..Default::default()
    });
    let m = e.to_string();
    assert!(
        matches!(e, BagError::UnsupportedType { .. })
            && m.contains("geometry_msgs/msg/PoseStamped")
            && m.contains("--image-topic")
            && m.contains("sensor_msgs/Image, sensor_msgs/CompressedImage"),
        "{m}"
    );
    let e = run(ImportOptions {
        camera_info_topic: Some("/pose".into()),
        ..Default::default()
    });
    let m = e.to_string();
    assert!(
        m.contains("--camera-info-topic") && m.contains("sensor_msgs/CameraInfo"),
        "{m}"
    );
    // Reads from a topic whose log carries no definition: say so.
    let e = run(ImportOptions {
        reads_topic: Some("/pose".into()),
        reads_map: Some("epc=frame".parse().unwrap()),
        ..Default::default()
    });
    let m = e.to_string();
    assert!(
        matches!(e, BagError::Definition { .. }) && m.contains("carries no definition"),
        "{m}"
    );
}

/// Damage anywhere gives a result or an error, never a panic: 150 copies
/// of an MCAP (zstd and none), a ROS 1 bag (lz4 and none) and a `.db3`,
/// each with 1-8 bytes overwritten at positions from a fixed xorshift,
/// imported for poses and for reads.
#[test]
fn damaged_logs_never_panic() {
    use tagtwin_rosbag::ros1_write::{Ros1Compression, Ros1Connection, write_ros1_bag};
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for (name, c) in [
        ("z.mcap", McapCompression::Zstd),
        ("n.mcap", McapCompression::None),
    ] {
        let p = dir.path().join(name);
        write_pose_mcap(&p, c, McapSummary::Full);
        files.push(p);
    }
    for (name, c) in [
        ("l.bag", Ros1Compression::Lz4),
        ("n.bag", Ros1Compression::None),
    ] {
        let p = dir.path().join(name);
        let conns = [Ros1Connection {
            topic: "/pose".into(),
            type_name: "geometry_msgs/PoseStamped".into(),
            definition: "Header header\ngeometry_msgs/Pose pose\n".into(),
        }];
        let msgs: Vec<(usize, u64, Vec<u8>)> = (0..N)
            .map(|i| {
                (
                    0,
                    stamp(i) as u64,
                    pose_stamped(Encoding::Ros1, stamp(i), "map", pose_of(i)),
                )
            })
            .collect();
        let mut f = std::fs::File::create(&p).unwrap();
        write_ros1_bag(&mut f, &conns, &msgs, c, 8 * 1024).unwrap();
        files.push(p);
    }
    let db = dir.path().join("d.db3");
    write_db3(&db);
    files.push(db);
    // Poses (the hand decoder), and reads through the bag's definition
    // (the ROS 1 bag's; the MCAP and db3 carry none and fail early).
    let opts = [
        pose_opts(OnCut::Keep),
        ImportOptions {
            reads_topic: Some("/pose".into()),
            reads_map: Some(
                "epc=header.frame_id,rssi_dbm=pose.position.x"
                    .parse()
                    .unwrap(),
            ),
            ..Default::default()
        },
    ];
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let (mut ok, mut err) = (0, 0);
    for src in &files {
        let bytes = std::fs::read(src).unwrap();
        let p = dir.path().join(format!(
            "bad-{}",
            src.file_name().unwrap().to_string_lossy()
        ));
        for _ in 0..30 {
            let mut b = bytes.clone();
            for _ in 0..1 + next() % 8 {
                let i = (next() % b.len() as u64) as usize;
                b[i] = next() as u8;
            }
            std::fs::write(&p, &b).unwrap();
            for o in &opts {
                let r = Bag::open(&p).and_then(|bag| tagtwin_rosbag::collect(&bag, o, None));
                if r.is_ok() { ok += 1 } else { err += 1 }
            }
        }
    }
    assert_eq!(ok + err, 300);
    eprintln!("{ok} imported, {err} refused");
}
