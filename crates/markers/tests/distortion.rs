//! Markers seen through a distorting lens: a scene rendered by casting one
//! ray per sub-pixel through OpenCV's distortion model onto marker planes at
//! known `T_CM`; `detect_with_camera` must find the corners where the camera
//! projects them, and `estimate_pose` must recover `T_CM`.
#![allow(clippy::unwrap_used)]

use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{Camera, Pose};
use tagtwin_markers::{
    DetectConfig, Dictionary, GrayImage, detect, detect_with_camera, estimate_pose,
};

fn camera() -> Camera {
    Camera {
        width: 960,
        height: 540,
        fx: 600.0,
        fy: 600.0,
        cx: 478.0,
        cy: 272.0,
        distortion: [-0.28, 0.09, 0.001, -0.0008, -0.01],
        device_from_camera: Pose::identity(),
        dictionary: None,
    }
}

fn undistort(cam: &Camera, u: f64, v: f64) -> (f64, f64) {
    let (x0, y0) = ((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy);
    let (mut x, mut y) = (x0, y0);
    for _ in 0..50 {
        let (xd, yd) = cam.distort(x, y);
        x += x0 - xd;
        y += y0 - yd;
    }
    (x, y)
}

#[test]
fn corners_and_pose_through_a_distorting_lens() {
    let cam = camera();
    let dict = Dictionary::named("DICT_5X5_50").unwrap();
    let n = dict.marker_size() as f64;
    let size = 0.16;
    let cell = size / (n + 2.0);
    let poses: Vec<(usize, Pose)> = [
        (-0.75, -0.30, 1.3, 0.3, -0.2),
        (0.0, 0.0, 1.0, 0.0, 0.4),
        (0.75, 0.32, 1.4, -0.35, 0.1),
        (0.7, -0.3, 1.2, 0.2, 0.5),
        (-0.7, 0.3, 1.1, -0.2, -0.4),
    ]
    .iter()
    .enumerate()
    .map(|(k, &(x, y, z, tilt, turn))| {
        // Facing the camera (+z of M towards it), tilted and turned.
        let face = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let r = UnitQuaternion::from_euler_angles(tilt, 0.0, turn) * face;
        (k * 3 + 1, Pose::from_parts(Translation3::new(x, y, z), r))
    })
    .collect();
    let markers: Vec<GrayImage> = poses
        .iter()
        .map(|(id, _)| dict.render_marker(*id, 1, 1).unwrap())
        .collect();
    let mut img = GrayImage::new(cam.width, cam.height, 0);
    let sub = 3;
    for py in 0..cam.height {
        for px in 0..cam.width {
            let mut acc = 0.0;
            for j in 0..sub {
                for i in 0..sub {
                    let u = f64::from(px) - 0.5 + (f64::from(i) + 0.5) / f64::from(sub);
                    let v = f64::from(py) - 0.5 + (f64::from(j) + 0.5) / f64::from(sub);
                    let (x, y) = undistort(&cam, u, v);
                    let ray = Vector3::new(x, y, 1.0);
                    let mut value = 120.0 + 50.0 * (u * 0.05).sin() * (v * 0.04).cos();
                    for ((_, pose), marker) in poses.iter().zip(&markers) {
                        let normal = pose.rotation * Vector3::z();
                        let t = pose.translation.vector;
                        let lambda = normal.dot(&t) / normal.dot(&ray);
                        let m = pose.inverse() * Point3::from(ray * lambda);
                        // Canvas cells: quiet zone 0, marker 1..=n+2, quiet zone n+3.
                        let cu = (m.x + size / 2.0) / cell + 1.0;
                        let cv = (size / 2.0 - m.y) / cell + 1.0;
                        if (0.0..n + 4.0).contains(&cu) && (0.0..n + 4.0).contains(&cv) {
                            let (a, b) = (cu as u32, cv as u32);
                            value = if (1..=n as u32 + 2).contains(&a)
                                && (1..=n as u32 + 2).contains(&b)
                            {
                                f64::from(marker.get(a - 1, b - 1).unwrap()) * 0.8 + 20.0
                            } else {
                                225.0
                            };
                        }
                    }
                    acc += value;
                }
            }
            img.set(px, py, (acc / f64::from(sub * sub)).round() as u8);
        }
    }
    let config = DetectConfig::default();
    let found = detect_with_camera(&img, &dict, &config, &cam);
    let plain = detect(&img, &dict, &config);
    let h = size / 2.0;
    let object = [[-h, h], [h, h], [h, -h], [-h, -h]];
    let (mut worst_px, mut worst_plain, mut worst_t, mut worst_r): (f64, f64, f64, f64) =
        (0.0, 0.0, 0.0, 0.0);
    for (id, pose) in &poses {
        let truth = object.map(|[x, y]| {
            let p = cam.project(&(pose * Point3::new(x, y, 0.0))).unwrap();
            [p.x, p.y]
        });
        let d = found
            .iter()
            .find(|d| d.id == *id)
            .unwrap_or_else(|| panic!("id {id}: {found:?}"));
        let err = |c: &[[f64; 2]; 4]| {
            (0..4)
                .map(|k| (c[k][0] - truth[k][0]).hypot(c[k][1] - truth[k][1]))
                .fold(0.0, f64::max)
        };
        worst_px = worst_px.max(err(&d.corners));
        if let Some(p) = plain.iter().find(|p| p.id == *id) {
            worst_plain = worst_plain.max(err(&p.corners));
        }
        let est = estimate_pose(&d.corners, size, &cam).unwrap();
        worst_t = worst_t
            .max((est.camera_from_marker.translation.vector - pose.translation.vector).norm());
        worst_r = worst_r.max(
            est.camera_from_marker
                .rotation
                .angle_to(&pose.rotation)
                .to_degrees(),
        );
    }
    println!(
        "{} markers: corners {worst_px:.3} px with the lens model ({worst_plain:.3} px without), pose {:.2} mm / {worst_r:.3} deg",
        poses.len(),
        worst_t * 1e3
    );
    assert_eq!(found.len(), poses.len(), "{found:?}");
    assert!(worst_px < 0.3, "{worst_px}");
    assert!(
        worst_t < 0.01 && worst_r < 1.0,
        "{worst_t} m, {worst_r} deg"
    );
}
