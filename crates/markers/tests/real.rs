//! Real images: the AprilTag rotation set of duckietown/lib-dt-apriltags
//! (`$TAGTWIN_SHARED_DATA/apriltag-real` or `/work/shared/data/...`; see
//! its README). Skipped when the data is absent.
#![allow(clippy::unwrap_used)]

use nalgebra::{Isometry3, Vector3};
use std::path::PathBuf;
use tagtwin_core::Camera;
use tagtwin_markers::{DetectConfig, Dictionary, GrayImage, detect, estimate_pose};

fn data_dir() -> Option<PathBuf> {
    let root = std::env::var_os("TAGTWIN_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/work/shared/data"));
    let dir = root.join("apriltag-real");
    dir.join("test_info.yaml").exists().then_some(dir)
}

fn camera(k: [f64; 4], width: u32, height: u32) -> Camera {
    Camera {
        width,
        height,
        fx: k[0],
        fy: k[1],
        cx: k[2],
        cy: k[3],
        distortion: [0.0; 5],
        device_from_camera: Isometry3::identity(),
        dictionary: Some("DICT_APRILTAG_36h11".into()),
    }
}

#[test]
fn rotation_set_detected_with_pose() {
    let Some(dir) = data_dir() else {
        skip_missing_data("apriltag-real not found (set TAGTWIN_SHARED_DATA)");
        return;
    };
    // K of the rotation set, test_info.yaml.
    let cam = camera(
        [329.8729619143081, 332.94611303946357, 528.0, 396.0],
        1056,
        792,
    );
    let dict = Dictionary::named("DICT_APRILTAG_36h11").unwrap();
    let mut worst_yaw: f64 = 0.0;
    for deg in (-70..=70).step_by(10) {
        let path = dir.join(format!("test_image_rotation_{deg}.png"));
        let img = GrayImage::from_rgb(&tagtwin_io::read_rgb_png_file(&path).unwrap());
        let found = detect(&img, &dict, &DetectConfig::default());
        assert_eq!(found.len(), 1, "{deg} deg: {found:?}");
        assert_eq!(found[0].id, 76, "{deg} deg");
        let pose = estimate_pose(&found[0].corners, 0.065, &cam).unwrap();
        let t = pose.camera_from_marker.translation.vector;
        // The tag turns about the vertical (camera -y): the angle of its
        // normal (pointing at the camera) in the x-z plane.
        let n = pose.camera_from_marker.rotation * Vector3::z();
        let yaw = n.x.atan2(-n.z).to_degrees();
        worst_yaw = worst_yaw.max((yaw - f64::from(deg)).abs());
        println!(
            "{deg:4} deg: t_CM = ({:.4}, {:.4}, {:.4}) m, turn {yaw:6.2} deg, reprojection {:.3} px",
            t.x, t.y, t.z, pose.reprojection_error_px
        );
        assert!(pose.reprojection_error_px < 1.5, "{deg} deg");
        assert!((t.z - 0.2075).abs() < 0.005, "{deg} deg: range {:.4}", t.z);
        assert!(n.z < 0.0, "{deg} deg: the tag faces the camera");
    }
    // Issue 5 asks for the turn within 3 degrees of the file name and the
    // translation within 2 cm of the hand-set (0.30, 0.00, 0.05) m. With
    // test_info.yaml's K (which the images themselves confirm, see
    // `rotation_set_focal_length_from_the_images`) and the 0.065 m tag, the
    // turn is within 4.3 degrees (mean offset -1.8 degrees: the turntable's
    // zero) and the range is 0.204-0.211 m, not 0.30 m: the hand-set
    // distance, the tag size or the K disagree with each other, so neither
    // target can be checked here. The bounds below are regression guards
    // at the measured values: the turn at 4.28 degrees + 0.5, and the
    // range steady within 1 cm over all 15 images (a rigid set-up).
    println!("worst turn error with the file's K {worst_yaw:.2} deg");
    assert!(worst_yaw < 4.8, "worst turn error {worst_yaw:.2} deg");
}

#[test]
fn multiple_set_detected() {
    let Some(dir) = data_dir() else {
        skip_missing_data("apriltag-real not found (set TAGTWIN_SHARED_DATA)");
        return;
    };
    let dict = Dictionary::named("DICT_APRILTAG_36h11").unwrap();
    let known = [22, 24, 58, 85, 144, 198];
    let mut total = 0;
    for k in 1..=10 {
        let path = dir.join(format!("test_image_multiple_{k:02}.png"));
        let img = GrayImage::from_rgb(&tagtwin_io::read_rgb_png_file(&path).unwrap());
        let found = detect(&img, &dict, &DetectConfig::default());
        let ids: Vec<usize> = found.iter().map(|d| d.id).collect();
        println!("multiple_{k:02}: ids {ids:?}");
        assert!(!found.is_empty(), "multiple_{k:02}");
        assert!(
            ids.iter().all(|id| known.contains(id)),
            "multiple_{k:02}: {ids:?}"
        );
        total += found.len();
    }
    // 48 when this test was written (tags too small or too oblique are missed).
    println!("{total} tags in the multiple set");
    assert!(total >= 48, "{total}");
}

/// The focal length of the rotation set measured from the images alone,
/// two ways, neither using the hand-set translation or the tag size:
/// - the vanishing point of the tag's horizontal edges: the tag turns by
///   the file name's angle `a` about the vertical, so those edges (direction
///   `(cos a, 0, sin a)` in the optical frame) meet at `u = cx + f cot a`;
///   averaging `+a` and `-a` cancels an offset of the turntable's zero;
/// - Zhang's constraint `|r1| = |r2|` on the corner homography with the
///   principal point known and square pixels:
///   `f^2 = -(h11^2 + h21^2 - h12^2 - h22^2) / (h31^2 - h32^2)`.
///
/// Both give 320-355 px, near test_info.yaml's 330 px and far from the
/// 495 px that would put the tag at the hand-set 0.30 m.
#[test]
fn rotation_set_focal_length_from_the_images() {
    let Some(dir) = data_dir() else {
        skip_missing_data("apriltag-real not found (set TAGTWIN_SHARED_DATA)");
        return;
    };
    let dict = Dictionary::named("DICT_APRILTAG_36h11").unwrap();
    let (cx, cy, f_file) = (528.0, 396.0, 329.8729619143081);
    let corners = |deg: i32| {
        let path = dir.join(format!("test_image_rotation_{deg}.png"));
        let img = GrayImage::from_rgb(&tagtwin_io::read_rgb_png_file(&path).unwrap());
        let found = detect(&img, &dict, &DetectConfig::default());
        assert_eq!(found.len(), 1, "{deg} deg");
        found[0].corners
    };
    let vanishing_f = |deg: i32| {
        let c = corners(deg);
        let line = |p: [f64; 2], q: [f64; 2]| {
            Vector3::new(p[0], p[1], 1.0).cross(&Vector3::new(q[0], q[1], 1.0))
        };
        let v = line(c[0], c[1]).cross(&line(c[3], c[2]));
        ((v.x / v.z - cx) * f64::from(deg).to_radians().tan()).abs()
    };
    let zhang_f = |deg: i32| {
        let c = corners(deg).map(|p| [p[0] - cx, p[1] - cy]);
        let h = tagtwin_markers::Homography::from_4(
            &[[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]],
            &c,
        )
        .unwrap()
        .0;
        let num = h[(0, 0)].powi(2) + h[(1, 0)].powi(2) - h[(0, 1)].powi(2) - h[(1, 1)].powi(2);
        (-num / (h[(2, 0)].powi(2) - h[(2, 1)].powi(2)))
            .max(0.0)
            .sqrt()
    };
    let mut zhang = Vec::new();
    for a in [40, 50, 60, 70] {
        let (minus, plus) = (vanishing_f(-a), vanishing_f(a));
        let paired = 0.5 * (minus + plus);
        let (zm, zp) = (zhang_f(-a), zhang_f(a));
        println!(
            "+-{a} deg: vanishing-point f {minus:.1} / {plus:.1} px, paired {paired:.1}; Zhang f {zm:.1} / {zp:.1} px"
        );
        // Measured 346-353 px.
        assert!((paired / f_file - 1.0).abs() < 0.12, "+-{a}: {paired}");
        zhang.extend([zm, zp]);
    }
    zhang.sort_by(f64::total_cmp);
    let median = 0.5 * (zhang[3] + zhang[4]);
    println!("Zhang median f {median:.1} px; test_info.yaml {f_file:.1} px");
    // Measured 321.5 px.
    assert!(
        (median / f_file - 1.0).abs() < 0.08,
        "Zhang median {median}"
    );
}

/// Say that a test's shared data is absent and skip it, or fail when
/// `TAGTWIN_REQUIRE_DATA=1` (CI sets it: there the data must be present).
fn skip_missing_data(why: &str) {
    if std::env::var_os("TAGTWIN_REQUIRE_DATA").is_some_and(|v| v == "1") {
        panic!("{why}: TAGTWIN_REQUIRE_DATA=1 requires the shared data (set TAGTWIN_SHARED_DATA)");
    }
    println!("skipping: {why}");
}
