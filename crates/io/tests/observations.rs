//! observations.csv: round trips, frames without detections, and bad input.
#![allow(clippy::unwrap_used)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{FrameObservations, MarkerObservation};
use tagtwin_io::*;

fn pose(t: [f64; 3], axis_angle: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::from(axis_angle)),
    )
}

fn obs(id: u32, p: Isometry3<f64>, e: Option<f64>) -> MarkerObservation {
    MarkerObservation {
        marker_id: id,
        camera_from_marker: p,
        reprojection_error_px: e,
    }
}

fn frames() -> Vec<FrameObservations> {
    vec![
        FrameObservations {
            time_s: 0.0,
            markers: vec![
                obs(3, pose([0.1, -0.2, 1.3], [3.0, 0.1, 0.0]), Some(0.25)),
                obs(77, pose([-0.4, 0.0, 0.9], [0.0, 2.9, 0.3]), None),
            ],
        },
        FrameObservations {
            time_s: 1.0 / 30.0,
            markers: vec![],
        },
        FrameObservations {
            time_s: 0.1,
            markers: vec![obs(0, pose([0.0, 0.0, 2.0], [0.0, 0.0, 0.0]), Some(1.5))],
        },
    ]
}

fn same(a: &[FrameObservations], b: &[FrameObservations]) {
    assert_eq!(a.len(), b.len());
    for (fa, fb) in a.iter().zip(b) {
        assert_eq!(fa.time_s, fb.time_s);
        assert_eq!(fa.markers.len(), fb.markers.len());
        for (x, y) in fa.markers.iter().zip(&fb.markers) {
            assert_eq!(x.marker_id, y.marker_id);
            assert_eq!(x.reprojection_error_px, y.reprojection_error_px);
            assert_eq!(
                x.camera_from_marker.translation,
                y.camera_from_marker.translation
            );
            let d = x
                .camera_from_marker
                .rotation
                .angle_to(&y.camera_from_marker.rotation);
            assert!(d < 1e-15, "{d}");
        }
    }
}

fn bad_pos(e: &IoError) -> (usize, usize, Option<String>) {
    match e {
        IoError::Bad {
            line, col, column, ..
        } => (*line, *col, column.clone()),
        other => panic!("expected Bad, got {other:?}"),
    }
}

const HEADER: &str = "time_s,marker_id,tx,ty,tz,qx,qy,qz,qw\n";

fn parse(body: &str) -> Result<Vec<FrameObservations>, IoError> {
    read_observations(format!("{HEADER}{body}").as_bytes(), "observations.csv")
}

#[test]
fn observations_round_trip_with_empty_frames() {
    let f = frames();
    let mut out = Vec::new();
    write_observations(&mut out, &f).unwrap();
    let text = String::from_utf8(out.clone()).unwrap();
    assert!(text.starts_with("time_s,marker_id,tx,ty,tz,qx,qy,qz,qw,reprojection_error_px\n"));
    // The empty frame is one row with empty cells; the missing error too.
    assert!(text.contains("\n0.03333333333333333,,,,,,,,,\n"), "{text}");
    assert_eq!(text.lines().count(), 5);
    let back = read_observations(out.as_slice(), "observations.csv").unwrap();
    same(&back, &f);

    // Without any reprojection error the column is left out.
    let mut f2 = frames();
    for fr in &mut f2 {
        for o in &mut fr.markers {
            o.reprojection_error_px = None;
        }
    }
    let mut out = Vec::new();
    write_observations(&mut out, &f2).unwrap();
    assert!(out.starts_with(HEADER.as_bytes()));
    same(&read_observations(out.as_slice(), "o.csv").unwrap(), &f2);
}

#[test]
fn observations_file_round_trip_is_atomic() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("observations.csv");
    write_observations_file(&p, &frames()).unwrap();
    same(&read_observations_file(&p).unwrap(), &frames());
    let names: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn observations_group_unsorted_rows_into_frames() {
    // Columns in another order, rows unsorted, a frame split over two
    // rows, CRLF, a blank line, an unknown id (not a reader error).
    let text = "marker_id,time_s,qw,qx,qy,qz,tx,ty,tz,note\r\n\
                5,0.2,1,0,0,0,0,0,1,x\r\n\
                ,0.1,,,,,,,,\r\n\
                \r\n\
                9999,0.2,1,0,0,0,0,0,2,\r\n\
                1,0.0,0.9999,0,0,0,0,0,3,\r\n";
    let f = read_observations(text.as_bytes(), "o.csv").unwrap();
    let times: Vec<f64> = f.iter().map(|x| x.time_s).collect();
    assert_eq!(times, vec![0.0, 0.1, 0.2]);
    assert!(f[1].markers.is_empty());
    let ids: Vec<u32> = f[2].markers.iter().map(|o| o.marker_id).collect();
    assert_eq!(ids, vec![5, 9999]);
    // Near-unit quaternions are normalised.
    let q = f[0].markers[0].camera_from_marker.rotation;
    assert!((q.coords.norm() - 1.0).abs() < 1e-15);
}

#[test]
fn observations_bad_input_names_line_column_and_cell() {
    // NaN translation.
    let e = parse("0,1,nan,0,1,0,0,0,1\n").unwrap_err();
    assert_eq!(bad_pos(&e), (2, 5, Some("tx".into())));
    assert!(e.to_string().contains("not a finite number"), "{e}");
    // A quaternion far from unit norm is rejected at qx.
    let e = parse("0,1,0,0,1,0,0,0,2\n").unwrap_err();
    assert_eq!(bad_pos(&e), (2, 11, Some("qx".into())));
    assert!(e.to_string().contains("norm 2"), "{e}");
    // A negative id, a missing pose cell, a non-number time.
    let e = parse("0,-1,0,0,1,0,0,0,1\n").unwrap_err();
    assert_eq!(bad_pos(&e), (2, 3, Some("marker_id".into())));
    let e = parse("0,1,0,,1,0,0,0,1\n").unwrap_err();
    assert_eq!(bad_pos(&e), (2, 7, Some("ty".into())));
    let e = parse("abc,1,0,0,1,0,0,0,1\n").unwrap_err();
    assert_eq!(bad_pos(&e), (2, 1, Some("time_s".into())));
    // A frame-without-detection row with a pose cell filled.
    let e = parse("0,,0,0,1,,,,\n").unwrap_err();
    assert_eq!(bad_pos(&e), (2, 4, Some("tx".into())));
    assert!(e.to_string().contains("no detection"), "{e}");
    // A negative reprojection error.
    let e = read_observations(
        "time_s,marker_id,tx,ty,tz,qx,qy,qz,qw,reprojection_error_px\n0,1,0,0,1,0,0,0,1,-0.5\n"
            .as_bytes(),
        "o.csv",
    )
    .unwrap_err();
    assert_eq!(bad_pos(&e), (2, 19, Some("reprojection_error_px".into())));
    // A missing column, a header only, an empty file, a missing file.
    let e =
        read_observations("time_s,marker_id,tx,ty,tz,qx,qy,qz\n".as_bytes(), "o.csv").unwrap_err();
    assert!(matches!(e, IoError::MissingColumn { ref column, .. } if column == "qw"));
    assert!(matches!(
        read_observations(HEADER.as_bytes(), "o.csv"),
        Err(IoError::Empty { .. })
    ));
    assert!(matches!(
        read_observations("".as_bytes(), "o.csv"),
        Err(IoError::Empty { .. })
    ));
    let d = tempfile::tempdir().unwrap();
    assert!(matches!(
        read_observations_file(d.path().join("nope.csv")),
        Err(IoError::NotFound { .. })
    ));
}
