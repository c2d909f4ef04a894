//! Round trips and error cases of every format except reads.csv.
#![allow(clippy::unwrap_used)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{
    Antenna, Camera, Device, Epc, Frame, Marker, PhaseSign, PointCloud, ReaderConfig, TagEstimate,
    Trajectory, TruthTag,
};
use tagtwin_io::*;

fn epc(s: &str) -> Epc {
    s.parse().unwrap()
}

fn pose(t: [f64; 3], axis_angle: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::from(axis_angle)),
    )
}

fn close_rot(a: &Isometry3<f64>, b: &Isometry3<f64>) {
    assert_eq!(a.translation, b.translation);
    assert!(a.rotation.angle_to(&b.rotation) < 1e-15, "{a} vs {b}");
}

fn bad_pos(e: &IoError) -> (usize, usize, Option<String>) {
    match e {
        IoError::Bad {
            line, col, column, ..
        } => (*line, *col, column.clone()),
        other => panic!("expected Bad, got {other:?}"),
    }
}

// ---------------------------------------------------------------- TUM

#[test]
fn tum_round_trip() {
    let times = vec![0.1, 0.2 + 1e-12, 1305031102.175304];
    let poses = vec![
        pose([1.0, 2.0, 3.0], [0.1, 0.2, 0.3]),
        pose([-0.5, 1e-9, 7.25], [0.0, 0.0, 3.0]),
        pose([0.0; 3], [0.0; 3]),
    ];
    let traj = Trajectory::new(times.clone(), poses.clone()).unwrap();
    let mut out = Vec::new();
    write_tum(&mut out, &traj).unwrap();
    let back = read_tum(out.as_slice(), "t.txt").unwrap();
    assert_eq!(back.times_s(), times.as_slice());
    for (a, b) in back.poses().iter().zip(&poses) {
        close_rot(a, b);
    }
}

#[test]
fn tum_comments_blank_and_normalisation() {
    let text = "# header\n\n1.0 0 0 0 0 0 0 1   # trailing comment\n  \n2.0 1 2 3 0 0 0 1.005\n";
    let t = read_tum(text.as_bytes(), "t.txt").unwrap();
    assert_eq!(t.len(), 2);
    assert!((t.poses()[1].rotation.quaternion().norm() - 1.0).abs() < 1e-15);
}

#[test]
fn tum_unsorted_names_line_and_times() {
    let e = read_tum(
        "1.0 0 0 0 0 0 0 1\n# c\n2.0 0 0 0 0 0 0 1\n1.5 0 0 0 0 0 0 1\n".as_bytes(),
        "t.txt",
    )
    .unwrap_err();
    assert_eq!(bad_pos(&e), (4, 1, Some("timestamp".into())));
    let msg = e.to_string();
    assert!(
        msg.contains("unsorted times") && msg.contains("1.5") && msg.contains("2 on line 3"),
        "{msg}"
    );
}

#[test]
fn tum_repeated_timestamps_rejected_or_kept_first() {
    use tagtwin_io::{RepeatedStamps, TumReadOptions, parse_tum_with};
    let text = "1.0 0 0 0 0 0 0 1\r\n2.0 1 0 0 0 0 0 1\r\n2.0 9 9 9 0 0 0 1\r\n2.0 8 8 8 0 0 0 1\r\n3.0 2 0 0 0 0 0 1\r\n";
    // By default a repeat is an unsorted time, as before.
    let e = read_tum(text.as_bytes(), "t.txt").unwrap_err();
    assert_eq!(bad_pos(&e), (3, 1, Some("timestamp".into())));
    // Kept first: the repeats are skipped and listed.
    let opts = TumReadOptions {
        repeated: RepeatedStamps::KeepFirst,
    };
    let (t, q) = parse_tum_with(text.as_bytes(), "t.txt", &opts).unwrap();
    assert_eq!(t.times_s(), &[1.0, 2.0, 3.0]);
    assert_eq!(t.poses()[1].translation.vector.x, 1.0);
    assert_eq!(q.repeated.len(), 2);
    assert_eq!((q.repeated[0].line, q.repeated[0].kept_line), (3, 2));
    assert_eq!((q.repeated[1].line, q.repeated[1].kept_line), (4, 2));
    assert_eq!(q.repeated[1].time_s, 2.0);
    // A time that goes back is still an error.
    let back = "1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 0 1\n1.5 0 0 0 0 0 0 1\n";
    assert!(parse_tum_with(back.as_bytes(), "t.txt", &opts).is_err());
}

#[test]
fn tum_bad_quaternion_and_fields() {
    let e = read_tum("1.0 0 0 0 0 0 0 2\n".as_bytes(), "t.txt").unwrap_err();
    assert_eq!(bad_pos(&e), (1, 11, Some("qx".into())));
    assert!(e.to_string().contains("norm 2"));
    let e = read_tum("1.0 0 0 0 0 0 0 1\n2.0 0 x 0 0 0 0 1\n".as_bytes(), "t.txt").unwrap_err();
    assert_eq!(bad_pos(&e), (2, 7, Some("ty".into())));
    let e = read_tum("1.0 0 0 0 0 0 1\n".as_bytes(), "t.txt").unwrap_err();
    assert_eq!(bad_pos(&e).0, 1);
    assert!(matches!(
        read_tum("# only\n".as_bytes(), "t.txt"),
        Err(IoError::Empty { .. })
    ));
}

// ---------------------------------------------------------------- device.toml

#[test]
fn device_defaults() {
    let d = read_device("".as_bytes(), "device.toml").unwrap();
    assert_eq!(d.reader, ReaderConfig::default());
    assert_eq!(d.antennas, vec![Antenna::default()]);
    let d = read_device(
        "[reader]\nphase_sign = \"auto\"\n[[antenna]]\nport = 3\n".as_bytes(),
        "device.toml",
    )
    .unwrap();
    assert_eq!(d.reader.phase_sign, PhaseSign::Auto);
    assert_eq!(d.reader.frequency_hz, 915.0e6);
    assert_eq!(d.antennas.len(), 1);
    assert_eq!(d.antennas[0].port, 3);
    assert_eq!(d.antennas[0].gain_dbi, Antenna::default().gain_dbi);
}

#[test]
fn device_phase_sign_forms() {
    for (v, s) in [
        ("1", PhaseSign::Positive),
        ("-1", PhaseSign::Negative),
        ("+1.0", PhaseSign::Positive),
        ("-1.0", PhaseSign::Negative),
        ("\"auto\"", PhaseSign::Auto),
    ] {
        let d = read_device(format!("[reader]\nphase_sign = {v}\n").as_bytes(), "d.toml").unwrap();
        assert_eq!(d.reader.phase_sign, s, "{v}");
    }
    let e = read_device("[reader]\nphase_sign = 2\n".as_bytes(), "d.toml").unwrap_err();
    assert_eq!(e.position(), Some((2, 14)));
}

#[test]
fn device_unknown_key_names_line_col() {
    let e = read_device(
        "[reader]\nphase_sign = 1\n\n[[antenna]]\nport = 1\n  gain_db = 6.0\n".as_bytes(),
        "device.toml",
    )
    .unwrap_err();
    match &e {
        IoError::Toml {
            file,
            line,
            col,
            message,
        } => {
            assert_eq!(file, "device.toml");
            assert_eq!((*line, *col), (6, 3));
            assert!(
                message.contains("gain_db") && message.contains("Fix:"),
                "{message}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().starts_with("device.toml:6:3: "));
}

#[test]
fn device_errors() {
    let e = read_device(
        "[[antenna]]\nport = 1\n[[antenna]]\nport = 1\n".as_bytes(),
        "d.toml",
    )
    .unwrap_err();
    assert_eq!(e.position(), Some((4, 8)));
    assert!(e.to_string().contains("listed twice (first on line 2)"));
    let e = read_device(
        "[[antenna]]\nrotation = [0, 0, 0, 0.5]\n".as_bytes(),
        "d.toml",
    )
    .unwrap_err();
    assert_eq!(e.position(), Some((2, 12)));
    let e = read_device("[reader\n".as_bytes(), "d.toml").unwrap_err();
    assert!(matches!(e, IoError::Toml { line: 1, .. }));
}

#[test]
fn device_round_trip() {
    let dev = Device {
        reader: ReaderConfig {
            phase_period_rad: std::f64::consts::PI,
            phase_sign: PhaseSign::Negative,
            frequency_hz: 866.9e6,
            tx_power_dbm: 27.5,
            time_offset_s: -0.125,
            phase_offsets: vec![
                tagtwin_core::PhaseOffset {
                    port: 1,
                    frequency_hz: 865.7e6,
                    offset_rad: 1.25,
                    sigma_rad: Some(0.03),
                },
                tagtwin_core::PhaseOffset {
                    port: 2,
                    frequency_hz: 866.9e6,
                    offset_rad: -0.5,
                    sigma_rad: None,
                },
            ],
        },
        antennas: vec![
            Antenna {
                port: 1,
                device_from_antenna: pose(
                    [0.0, 0.0, 0.05],
                    [0.0, std::f64::consts::FRAC_PI_2, 0.0],
                ),
                gain_dbi: 8.0,
                beamwidth_deg: 65.0,
            },
            Antenna {
                port: 4,
                device_from_antenna: pose([0.1, -0.2, 0.3], [0.3, 0.2, 0.1]),
                ..Antenna::default()
            },
        ],
    };
    let mut out = Vec::new();
    write_device(&mut out, &dev).unwrap();
    let back = read_device(out.as_slice(), "d.toml").unwrap();
    assert_eq!(back.reader, dev.reader);
    assert_eq!(back.antennas.len(), 2);
    for (a, b) in back.antennas.iter().zip(&dev.antennas) {
        assert_eq!(
            (a.port, a.gain_dbi, a.beamwidth_deg),
            (b.port, b.gain_dbi, b.beamwidth_deg)
        );
        close_rot(&a.device_from_antenna, &b.device_from_antenna);
    }
    let auto = Device {
        reader: ReaderConfig {
            phase_sign: PhaseSign::Auto,
            ..ReaderConfig::default()
        },
        antennas: vec![Antenna::default()],
    };
    let mut out = Vec::new();
    write_device(&mut out, &auto).unwrap();
    assert_eq!(read_device(out.as_slice(), "d.toml").unwrap(), auto);
}

// ---------------------------------------------------------------- truth, tags, bearings

#[test]
fn truth_round_trip_and_errors() {
    let tags = vec![
        TruthTag::new(epc("aa01"), Vector3::new(0.33, 0.68, -1e-3)),
        TruthTag {
            epc: epc("bb02"),
            position: Vector3::new(1.0 / 3.0, 0.0, 2.5),
            present_s: Some([1.5, 7.25]),
        },
    ];
    let mut out = Vec::new();
    write_truth(&mut out, &tags).unwrap();
    assert_eq!(read_truth(out.as_slice(), "truth.csv").unwrap(), tags);
    // Extra columns ignored.
    let t = read_truth(
        "epc,x,y,z,line,z_offset_m\naa,1,2,3,0,0.5\n".as_bytes(),
        "truth.csv",
    )
    .unwrap();
    assert_eq!(t[0].position, Vector3::new(1.0, 2.0, 3.0));
    let e = read_truth("epc,x,y,z\naa,1,2,3\nAA,1,2,3\n".as_bytes(), "truth.csv").unwrap_err();
    assert_eq!(bad_pos(&e), (3, 1, Some("epc".into())));
    assert!(e.to_string().contains("first on line 2"));
}

#[test]
fn tags_round_trip_with_quotes_and_unlocalized() {
    let tags = vec![
        TagEstimate {
            epc: epc("3034abcd"),
            position: Some(Vector3::new(1.5, -2.25, 0.1)),
            sigma: Some(Vector3::new(0.01, 0.02, 0.5)),
            n_reads: 412,
            method: "hologram".into(),
            flags: vec!["caveat: \"weak\", multipath".into()],
        },
        TagEstimate::unlocalized(epc("00ff"), 3, "hologram", "too few reads, need 10"),
        TagEstimate {
            epc: epc("11"),
            position: Some(Vector3::new(0.0, 0.0, 0.0)),
            sigma: None,
            n_reads: 0,
            method: String::new(),
            flags: Vec::new(),
        },
    ];
    let mut out = Vec::new();
    write_tags(&mut out, &tags).unwrap();
    let text = String::from_utf8(out.clone()).unwrap();
    assert!(text.contains("\"too few reads, need 10\""));
    assert_eq!(read_tags(out.as_slice(), "tags.csv").unwrap(), tags);
    let e = read_tags("epc,x,y,z\naa,1,,3\n".as_bytes(), "tags.csv").unwrap_err();
    assert_eq!(bad_pos(&e), (2, 6, Some("y".into())));
}

#[test]
fn bearings_round_trip() {
    let b = vec![
        Bearing {
            epc: epc("aa"),
            azimuth_rad: Some(0.25),
            elevation_rad: None,
            sigma_rad: Some(0.05),
            n_reads: 30,
            note: None,
        },
        Bearing {
            epc: epc("bb"),
            azimuth_rad: None,
            elevation_rad: None,
            sigma_rad: None,
            n_reads: 1,
            note: Some("no peak, flat, noisy".into()),
        },
        Bearing {
            epc: epc("cc"),
            azimuth_rad: Some(-3.0),
            elevation_rad: Some(0.5),
            sigma_rad: Some(0.1),
            n_reads: 9,
            note: None,
        },
    ];
    let mut out = Vec::new();
    write_bearings(&mut out, &b).unwrap();
    assert_eq!(read_bearings(out.as_slice(), "bearings.csv").unwrap(), b);
}

// ---------------------------------------------------------------- markers, camera, frames

#[test]
fn markers_round_trip_and_errors() {
    let m = vec![
        Marker {
            id: 0,
            world_from_marker: pose([1.0, 2.0, 0.5], [0.0, 0.0, 1.0]),
            size_m: 0.15,
        },
        Marker {
            id: 17,
            world_from_marker: pose([-1.0, 0.0, 1.5], [1.2, -0.3, 0.0]),
            size_m: 0.065,
        },
    ];
    let mut out = Vec::new();
    write_markers(&mut out, &m).unwrap();
    let back = read_markers(out.as_slice(), "markers.csv").unwrap();
    for (a, b) in back.iter().zip(&m) {
        assert_eq!((a.id, a.size_m), (b.id, b.size_m));
        close_rot(&a.world_from_marker, &b.world_from_marker);
    }
    let e = read_markers(
        "id,x,y,z,qx,qy,qz,qw,size_m\n1,0,0,0,0,0,0,3,0.1\n".as_bytes(),
        "markers.csv",
    )
    .unwrap_err();
    assert_eq!(bad_pos(&e), (2, 9, Some("qx".into())));
    let e = read_markers(
        "id,x,y,z,qx,qy,qz,qw,size_m\n1,0,0,0,0,0,0,1,0\n".as_bytes(),
        "markers.csv",
    )
    .unwrap_err();
    assert_eq!(bad_pos(&e), (2, 17, Some("size_m".into())));
}

#[test]
fn camera_round_trip_and_defaults() {
    let cam = Camera {
        width: 1280,
        height: 720,
        fx: 910.5,
        fy: 909.25,
        cx: 640.0,
        cy: 360.125,
        distortion: [0.1, -0.25, 1e-4, -2e-4, 0.01],
        device_from_camera: pose([0.05, 0.0, 0.02], [-1.2, 1.2, -1.2]),
        dictionary: Some("DICT_APRILTAG_36h11".into()),
    };
    let mut out = Vec::new();
    write_camera(&mut out, &cam).unwrap();
    let back = read_camera(out.as_slice(), "camera.toml").unwrap();
    assert_eq!(
        (back.width, back.height, back.fx, back.fy, back.cx, back.cy),
        (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy)
    );
    assert_eq!(back.distortion, cam.distortion);
    assert_eq!(back.dictionary, cam.dictionary);
    close_rot(&back.device_from_camera, &cam.device_from_camera);

    let c = read_camera(
        "width = 640\nheight = 480\nfx = 500.0\nfy = 500\ncx = 320.0\ncy = 240.0\n".as_bytes(),
        "camera.toml",
    )
    .unwrap();
    assert_eq!(c.distortion, [0.0; 5]);
    assert_eq!(c.dictionary, None);
    assert_eq!(c.device_from_camera, Isometry3::identity());
    let e = read_camera(
        "width = 640\nheight = 480\nfx = 500.0\nfy = 500\ncx = 320.0\ncy = 240.0\nk1 = 0.1\n"
            .as_bytes(),
        "camera.toml",
    )
    .unwrap_err();
    assert_eq!(e.position(), Some((7, 1)));
    let e = read_camera(
        "width = 640\nheight = 480\nfx = 500.0\n".as_bytes(),
        "camera.toml",
    )
    .unwrap_err();
    assert!(e.to_string().contains("fy"), "{e}");
}

#[test]
fn camera_with_impossible_intrinsics_is_refused_where_it_is_wrong() {
    let base = |fx: &str, fy: &str, cx: &str, extra: &str| {
        format!("width = 640\nheight = 480\nfx = {fx}\nfy = {fy}\ncx = {cx}\ncy = 240.0\n{extra}")
    };
    let err = |text: String| read_camera(text.as_bytes(), "camera.toml").unwrap_err();
    // 0.5 px focal length over 640 px: a 179.8-degree field of view.
    let e = err(base("0.5", "0.5", "320.0", ""));
    assert_eq!(e.position(), Some((3, 6)), "{e}");
    assert!(e.to_string().contains("field of view of 179.8"), "{e}");
    // 1e6 px over 640 px: 0.04 degrees.
    let e = err(base("1e6", "1e6", "320.0", ""));
    assert!(e.to_string().contains("fx = 1000000 px"), "{e}");
    // Non-square by a factor of 10.
    let e = err(base("500.0", "50.0", "320.0", ""));
    assert_eq!(e.position(), Some((4, 6)), "{e}");
    assert!(e.to_string().contains("fx / fy = 10.000"), "{e}");
    // The principal point two image widths away.
    let e = err(base("500.0", "500.0", "1600.0", ""));
    assert_eq!(e.position(), Some((5, 6)), "{e}");
    // Non-finite distortion (TOML has nan).
    let e = err(base(
        "500.0",
        "500.0",
        "320.0",
        "distortion = [nan, 0, 0, 0, 0]\n",
    ));
    assert_eq!(e.position(), Some((7, 14)), "{e}");
    // A 150-degree fisheye-like focal length is allowed.
    read_camera(base("86.0", "86.0", "320.0", "").as_bytes(), "camera.toml").unwrap();
}

#[test]
fn frames_dir_round_trip_and_checks() {
    let dir = tempfile::tempdir().unwrap();
    assert!(matches!(
        read_frames_dir(dir.path().join("missing")),
        Err(IoError::NotFound { .. })
    ));
    assert!(matches!(
        read_frames_dir(dir.path()),
        Err(IoError::NotFound { .. })
    ));
    let f = vec![
        Frame {
            time_s: 0.0333,
            file: "000001.png".into(),
            depth_file: Some("d/000001.png".into()),
        },
        Frame {
            time_s: 0.0666,
            file: "a, b.png".into(),
            depth_file: None,
        },
    ];
    write_frames_dir(dir.path(), &f).unwrap();
    assert_eq!(read_frames_dir(dir.path()).unwrap(), f);
    let file = dir.path().join("frames.csv");
    assert!(matches!(
        read_frames_dir(&file),
        Err(IoError::NotADirectory { .. })
    ));
    let plain = vec![Frame {
        time_s: 1.0,
        file: "x.jpg".into(),
        depth_file: None,
    }];
    let mut out = Vec::new();
    write_frames(&mut out, &plain).unwrap();
    assert_eq!(
        String::from_utf8(out.clone()).unwrap(),
        "time_s,file\n1,x.jpg\n"
    );
    assert_eq!(read_frames(out.as_slice(), "frames.csv").unwrap(), plain);
}

// ---------------------------------------------------------------- PLY

fn cloud(colour: bool) -> PointCloud {
    let points = vec![
        [0.0, 1.5, -2.25],
        // Extremes of what a map may hold: tiny, and 10 km (the coordinate range).
        [1e-7, 1.0e4, -0.1],
        [std::f32::consts::PI, 0.5, 7.0],
    ];
    let colours = colour.then(|| vec![[255, 0, 7], [1, 2, 3], [128, 64, 32]]);
    PointCloud { points, colours }
}

#[test]
fn ply_round_trip_all_encodings() {
    for enc in [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ] {
        for colour in [false, true] {
            let c = cloud(colour);
            let mut out = Vec::new();
            write_ply(&mut out, &c, enc).unwrap();
            assert_eq!(
                read_ply(out.as_slice(), "c.ply").unwrap(),
                c,
                "{enc:?} colour {colour}"
            );
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.ply");
    write_ply_file(&p, &cloud(true), PlyEncoding::BinaryLittleEndian).unwrap();
    assert_eq!(read_ply_file(&p).unwrap(), cloud(true));
}

#[test]
fn ply_skips_other_properties_and_faces() {
    let text = "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info x\r\nelement vertex 3\r\nproperty double x\r\nproperty float nx\r\nproperty float64 y\r\nproperty float32 z\r\nproperty uint8 red\r\nproperty uchar green\r\nproperty uchar blue\r\nproperty uchar alpha\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n\
                0 9 0 0 10 20 30 255\r\n1 9 0 0 40 50 60 255\r\n0 9 1 0.5 70 80 90 255\r\n3 0 1 2\r\n";
    let c = read_ply(text.as_bytes(), "m.ply").unwrap();
    assert_eq!(
        c.points,
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]]
    );
    // The report names what was not used.
    let (c2, unused) = parse_ply_report(text.as_bytes(), "m.ply").unwrap();
    assert_eq!(c2, c);
    assert_eq!(
        unused,
        [
            "vertex property 'nx'",
            "vertex property 'alpha'",
            "element 'face' (1 items)"
        ]
    );
    assert_eq!(
        c.colours,
        Some(vec![[10, 20, 30], [40, 50, 60], [70, 80, 90]])
    );

    // Binary with an element before the vertices and a face list after.
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement camera 1\nproperty int id\nelement vertex 2\nproperty short flag\nproperty double x\nproperty double y\nproperty double z\nelement face 2\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
    b.extend_from_slice(&7i32.to_le_bytes());
    for (k, p) in [[1.0f64, 2.0, 3.0], [4.0, 5.0, 6.0]].iter().enumerate() {
        b.extend_from_slice(&(k as i16).to_le_bytes());
        for v in p {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    for face in [[0u32, 1, 2], [2, 1, 0]] {
        b.push(3);
        for i in face {
            b.extend_from_slice(&i.to_le_bytes());
        }
    }
    let c = read_ply(b.as_slice(), "b.ply").unwrap();
    assert_eq!(c.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    assert_eq!(c.colours, None);
}

#[test]
fn ply_errors() {
    let e = read_ply("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nend_header\n0 0\n".as_bytes(), "c.ply").unwrap_err();
    assert_eq!(bad_pos(&e).0, 3);
    assert!(e.to_string().contains("'z'"));
    let e = read_ply("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 1\n".as_bytes(), "c.ply").unwrap_err();
    assert!(
        e.to_string().contains("vertex 1") && e.to_string().contains("ends early"),
        "{e}"
    );
    let e = read_ply("ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0".as_bytes(), "c.ply").unwrap_err();
    assert!(e.to_string().contains("vertex 0"), "{e}");
    let e = read_ply("PLY\n".as_bytes(), "c.ply").unwrap_err();
    assert_eq!(bad_pos(&e).0, 1);
    let e = read_ply("ply\nformat ascii 2.0\n".as_bytes(), "c.ply").unwrap_err();
    assert_eq!(bad_pos(&e).0, 2);
}

// ---------------------------------------------------------------- JSON, atomic writes

#[test]
fn json_pretty_atomic() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("out.json");
    write_json_file(&p, &serde_json::json!({"a": 1, "b": [1.5, 2.0]})).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains("\n  \"a\": 1"));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["b"][0], 1.5);
}

#[test]
fn failed_write_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("reads.csv");
    let e = write_atomic(&p, |w| {
        w.write_all(b"half a file")?;
        Err(std::io::Error::other("boom"))
    })
    .unwrap_err();
    assert!(e.to_string().contains("boom"));
    assert!(!p.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "temp file left behind"
    );

    // An existing target survives a failed overwrite unchanged.
    std::fs::write(&p, "old").unwrap();
    let _ = write_atomic(&p, |_| Err(std::io::Error::other("boom")));
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);

    // And a successful write replaces it.
    write_atomic(&p, |w| w.write_all(b"new")).unwrap();
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);

    let sub = dir.path().join("a/b");
    create_dir_all(&sub).unwrap();
    assert!(sub.is_dir());
    assert!(matches!(
        create_dir_all(&p),
        Err(IoError::NotADirectory { .. })
    ));
}

#[test]
fn file_variants_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let traj = Trajectory::new(
        vec![0.0, 1.0],
        vec![
            Isometry3::identity(),
            pose([1.0, 0.0, 0.0], [0.0, 0.0, 0.5]),
        ],
    )
    .unwrap();
    write_tum_file(d.join("t.txt"), &traj).unwrap();
    assert_eq!(read_tum_file(d.join("t.txt")).unwrap().len(), 2);
    let dev = Device::default();
    write_device_file(d.join("device.toml"), &dev).unwrap();
    assert_eq!(
        read_device_file(d.join("device.toml")).unwrap().reader,
        dev.reader
    );
    let truth = vec![TruthTag::new(epc("aa"), Vector3::new(1.0, 2.0, 3.0))];
    write_truth_file(d.join("truth.csv"), &truth).unwrap();
    assert_eq!(read_truth_file(d.join("truth.csv")).unwrap(), truth);
    let tags = vec![TagEstimate::unlocalized(epc("aa"), 0, "m", "none")];
    write_tags_file(d.join("tags.csv"), &tags).unwrap();
    assert_eq!(read_tags_file(d.join("tags.csv")).unwrap(), tags);
    let b = vec![Bearing {
        epc: epc("aa"),
        azimuth_rad: Some(1.0),
        elevation_rad: None,
        sigma_rad: None,
        n_reads: 2,
        note: None,
    }];
    write_bearings_file(d.join("b.csv"), &b).unwrap();
    assert_eq!(read_bearings_file(d.join("b.csv")).unwrap(), b);
    let m = vec![Marker {
        id: 3,
        world_from_marker: Isometry3::identity(),
        size_m: 0.1,
    }];
    write_markers_file(d.join("m.csv"), &m).unwrap();
    assert_eq!(read_markers_file(d.join("m.csv")).unwrap(), m);
    let cam = Camera {
        width: 2,
        height: 2,
        fx: 1.0,
        fy: 1.0,
        cx: 1.0,
        cy: 1.0,
        distortion: [0.0; 5],
        device_from_camera: Isometry3::identity(),
        dictionary: None,
    };
    write_camera_file(d.join("c.toml"), &cam).unwrap();
    assert_eq!(read_camera_file(d.join("c.toml")).unwrap(), cam);
    let f = vec![Frame {
        time_s: 1.0,
        file: "a.png".into(),
        depth_file: None,
    }];
    write_frames_file(d.join("frames.csv"), &f).unwrap();
    assert_eq!(read_frames_dir(d).unwrap(), f);
}
