//! The two real recordings of `$TAGTWIN_SHARED_DATA/ros` (evo's test data;
//! see its README): skipped when absent, failing with
//! `TAGTWIN_REQUIRE_DATA=1`.
//!
//! References, all independent of this crate's code:
//! - ROS 1 bag: `tools/rosbag/ros1_reference.py` (Python stdlib `struct`
//!   and `bz2`, written from the format 2.0 spec), whose output is pasted
//!   below (counts, first / middle / last pose of each topic, sums of x, y, z
//!   in bag order, which catch a wrong value in any message); the first
//!   ground-truth pose also matches what rosbags 0.11 reads (the data
//!   README).
//! - ROS 2 sqlite bag: `tools/rosbag/ros2_tf_reference.py` (Python sqlite3 +
//!   a hand-written CDR decoder and quaternion product) composes
//!   odom -> base_footprint (dynamic) with base_footprint -> base_link
//!   (static) at every dynamic stamp; its first pose matches the README's
//!   rosbags figure to its printed digits.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use std::path::PathBuf;

use tagtwin_rosbag::{Bag, Container, ImportOptions};

fn data(name: &str) -> Option<PathBuf> {
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Some(r) = std::env::var_os("TAGTWIN_SHARED_DATA") {
        roots.push(r.into());
    }
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    roots.push(manifest.join("../../../shared/data"));
    roots.push(PathBuf::from("/work/shared/data"));
    for r in roots {
        let p = r.join("ros").join(name);
        if p.exists() {
            return Some(p);
        }
    }
    if std::env::var_os("TAGTWIN_REQUIRE_DATA").is_some_and(|v| v == "1") {
        panic!("ros/{name} not found and TAGTWIN_REQUIRE_DATA=1");
    }
    eprintln!("skipping: ros/{name} not found (set TAGTWIN_SHARED_DATA)");
    None
}

/// (topic, count, [(index, stamp, pose)], sums of x y z) from ros1_reference.py.
type Expected = (
    &'static str,
    usize,
    [(usize, &'static str, [f64; 7]); 3],
    [f64; 3],
);

const ROS1: [Expected; 3] = [
    (
        "groundtruth",
        12765,
        [
            (
                0,
                "1502792570.283404827",
                [
                    -0.004899939787714927,
                    -0.01775981455685227,
                    -0.013755318406774505,
                    -0.0036862949370505883,
                    -7.802442831383871e-05,
                    0.0010617464008890892,
                    0.9999926388911098,
                ],
            ),
            (
                6382,
                "1502793013.682775974",
                [
                    -49.596216949714034,
                    -6.241822595934173,
                    39.37561750296844,
                    -0.01202632281556072,
                    -0.9894189215928832,
                    -0.1438733919190342,
                    0.014353126879670929,
                ],
            ),
            (
                12764,
                "1502793459.302349567",
                [
                    -3.3215975657197134,
                    -4.640516510388755,
                    32.783932900251884,
                    -0.003503691824402475,
                    -0.07604175738361918,
                    -0.006419318998770465,
                    0.9970778142257519,
                ],
            ),
        ],
        [-322765.1706041203, -51046.160238476026, 353784.9757517167],
    ),
    (
        "ORB-SLAM",
        8362,
        [
            (
                0,
                "1502792579.827646017",
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            ),
            (
                4181,
                "1502792954.627646923",
                [
                    -54.54712677,
                    -16.00892067,
                    63.166564941,
                    -0.064805835,
                    0.905938625,
                    0.14477098,
                    -0.392577082,
                ],
            ),
            (
                8361,
                "1502793310.627640008",
                [
                    -7.632036209,
                    1.917162418,
                    -15.225876808,
                    -0.004900733,
                    0.305609584,
                    0.072444767,
                    0.949384272,
                ],
            ),
        ],
        [-275312.2123699976, -59821.15311922293, 245343.53339654047],
    ),
    (
        "S-PTAM",
        5439,
        [
            (
                0,
                "1502792579.887224912",
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            ),
            (
                2719,
                "1502792914.016293287",
                [
                    -46.30586918567713,
                    -13.658947983358619,
                    60.11210531822686,
                    0.02631078476809764,
                    -0.7118707559991512,
                    -0.10657926381091935,
                    0.6936776123557732,
                ],
            ),
            (
                5438,
                "1502793310.833494186",
                [
                    -10.953236131345054,
                    -5.882762529297573,
                    -24.738699927961928,
                    0.0004636103662948213,
                    0.349293539176307,
                    0.04221061994240075,
                    0.9360620022836074,
                ],
            ),
        ],
        [-167762.15812860933, -42578.60045025606, 139734.45639561134],
    ),
];

fn read_tum_text(path: &std::path::Path) -> Vec<(String, [f64; 7])> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let v: Vec<&str> = l.split_whitespace().collect();
            let mut p = [0.0; 7];
            for (k, x) in p.iter_mut().enumerate() {
                *x = v[k + 1].parse().unwrap();
            }
            (v[0].to_string(), p)
        })
        .collect()
}

#[test]
fn ros1_bag_every_pose_topic_matches_the_reference() {
    let Some(path) = data("ROS_example.bag") else {
        return;
    };
    let bag = Bag::open(&path).unwrap();
    assert_eq!(bag.container, Container::Ros1);
    let dir = tempfile::tempdir().unwrap();
    for (topic, count, samples, sums) in ROS1 {
        let out = dir.path().join(topic);
        let opts = ImportOptions {
            pose_topic: Some(topic.into()),
            ..Default::default()
        };
        let imp = tagtwin_rosbag::import(&bag, &opts, &out).unwrap();
        assert!(imp.cut.is_none());
        let rows = read_tum_text(&out.join("trajectory.tum"));
        assert_eq!(rows.len(), count, "{topic}");
        for (i, stamp, pose) in samples {
            assert_eq!(rows[i].0, stamp, "{topic}[{i}] stamp");
            for k in 0..7 {
                assert!((rows[i].1[k] - pose[k]).abs() <= 1e-9, "{topic}[{i}][{k}]");
            }
        }
        // The bag's messages are in stamp order, so the file's order is the
        // bag's and the sums are summed in the same order as the reference.
        for k in 0..3 {
            let s: f64 = rows.iter().map(|r| r.1[k]).sum();
            assert!(
                (s - sums[k]).abs() <= 1e-9 * count as f64,
                "{topic} sum {k}: {s} vs {}",
                sums[k]
            );
        }
        // The TUM file reads back with tagtwin's own reader.
        let traj = tagtwin_io::read_tum_file(out.join("trajectory.tum")).unwrap();
        assert_eq!(traj.len(), count);
    }
}

#[cfg(feature = "sqlite")]
#[test]
fn ros2_sqlite_tf_chain_matches_the_reference() {
    let Some(path) = data("tf_example") else {
        return;
    };
    let bag = Bag::open(&path).unwrap();
    assert_eq!(bag.container, Container::Ros2Sqlite);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tf");
    let opts = ImportOptions {
        tf: Some(("odom".into(), "base_link".into())),
        ..Default::default()
    };
    let imp = tagtwin_rosbag::import(&bag, &opts, &out).unwrap();
    let p = imp.poses.as_ref().unwrap();
    assert_eq!(p.outside_span, 0);
    let rows = read_tum_text(&out.join("trajectory.tum"));
    // ros2_tf_reference.py output:
    let expected: [(usize, &str, [f64; 7]); 3] = [
        (
            0,
            "1714741164.177519307",
            [
                1.1603796887148006,
                -2.942426888388735,
                0.0,
                0.0,
                0.0,
                0.6808039454578293,
                0.7324656905610344,
            ],
        ),
        (
            258,
            "1714741189.983496618",
            [
                0.4409837722411082,
                -0.13001547346592052,
                0.0,
                0.0,
                0.0,
                -0.0262016257043722,
                0.9996566784703876,
            ],
        ),
        (
            516,
            "1714741215.784817334",
            [
                0.4409785886185202,
                -0.1300152062732442,
                0.0,
                0.0,
                0.0,
                -0.026197894229220066,
                0.9996567762677121,
            ],
        ),
    ];
    assert_eq!(rows.len(), 517);
    for (i, stamp, pose) in expected {
        assert_eq!(rows[i].0, stamp);
        for k in 0..7 {
            assert!(
                (rows[i].1[k] - pose[k]).abs() <= 1e-6,
                "[{i}][{k}]: {} vs {}",
                rows[i].1[k],
                pose[k]
            );
        }
    }
    let sx: f64 = rows.iter().map(|r| r.1[0]).sum();
    let sy: f64 = rows.iter().map(|r| r.1[1]).sum();
    assert!((sx - 392.262409099746).abs() < 1e-6 && (sy + 197.09638473044438).abs() < 1e-6);
    // Either direction: base_link -> odom is the inverse.
    let inv = tagtwin_rosbag::collect(
        &bag,
        &ImportOptions {
            tf: Some(("base_link".into(), "odom".into())),
            ..Default::default()
        },
        None,
    )
    .unwrap();
    let a = tagtwin_rosbag::tf::iso(&p.rows[100].1);
    let b = tagtwin_rosbag::tf::iso(&inv.poses.unwrap().rows[100].1);
    assert!((a * b).translation.vector.norm() < 1e-9);
}
