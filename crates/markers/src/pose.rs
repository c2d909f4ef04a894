//! Planar pose of a square marker from its four corners.
//!
//! The corners are undistorted to normalised image coordinates (OpenCV's
//! model inverted by fixed-point iteration), the plane-to-image homography
//! of the marker is decomposed into `R = [r1 r2 r1×r2]` (projected onto
//! SO(3) by SVD) and `t` with the marker in front (`t_z > 0`), and the
//! mirror solution of the planar ambiguity (the marker normal reflected
//! about the line of sight to its centre, as in IPPE's second solution) is
//! formed too. Both are refined by Levenberg-Marquardt on the pixel
//! reprojection error of the four corners through the full camera model
//! (distortion included); the one with the lower error comes first.

use nalgebra::{
    Matrix3, Matrix6, Point3, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};
use tagtwin_core::{Camera, Pose};

use crate::homography::Homography;

/// A marker's pose in the camera frame and how well it explains the corners.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerPose {
    /// `T_CM` (marker frame: centre, +x right, +y up, +z out of the face).
    pub camera_from_marker: Pose,
    /// RMS reprojection error of the four corners, pixels.
    pub reprojection_error_px: f64,
    /// The other solution of the planar ambiguity and its RMS error, when
    /// it has the marker in front of the camera.
    pub alternative: Option<(Pose, f64)>,
}

/// `T_CM` of a square marker of side `size_m` (outer black border) from its
/// image corners in OpenCV's order (top-left, top-right, bottom-right,
/// bottom-left); `None` for degenerate corners.
pub fn estimate_pose(corners: &[[f64; 2]; 4], size_m: f64, camera: &Camera) -> Option<MarkerPose> {
    let h = size_m / 2.0;
    let object = [[-h, h], [h, h], [h, -h], [-h, -h]];
    let normalised = corners.map(|c| undistort(camera, c));
    let hom = Homography::from_4(&object, &normalised)?;
    let m = hom.0;
    let (h1, h2, h3) = (
        m.column(0).into_owned(),
        m.column(1).into_owned(),
        m.column(2).into_owned(),
    );
    let mut lambda = 2.0 / (h1.norm() + h2.norm());
    if h3.z * lambda < 0.0 {
        lambda = -lambda;
    }
    let (r1, r2) = (h1 * lambda, h2 * lambda);
    let r = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let svd = r.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut rot = u * v_t;
    if rot.determinant() < 0.0 {
        rot = -rot;
    }
    let rot = Rotation3::from_matrix_unchecked(rot);
    let t = h3 * lambda;
    let first = Pose::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&rot),
    );

    // The mirror solution: the normal reflected about the viewing ray.
    let view = t.normalize();
    let normal = rot * Vector3::z();
    let mirrored = 2.0 * normal.dot(&view) * view - normal;
    let second = Rotation3::rotation_between(&normal, &mirrored).map(|turn| {
        Pose::from_parts(
            Translation3::from(t),
            UnitQuaternion::from_rotation_matrix(&(turn * rot)),
        )
    });

    let obj3 = object.map(|[x, y]| Point3::new(x, y, 0.0));
    let mut solutions: Vec<(Pose, f64)> = std::iter::once(first)
        .chain(second)
        .filter_map(|p| refine(p, &obj3, corners, camera))
        .collect();
    solutions.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut it = solutions.into_iter();
    let (best, err) = it.next()?;
    Some(MarkerPose {
        camera_from_marker: best,
        reprojection_error_px: err,
        alternative: it.next(),
    })
}

/// Normalised coordinates of a pixel (distortion removed).
pub(crate) fn undistort(camera: &Camera, px: [f64; 2]) -> [f64; 2] {
    let x0 = (px[0] - camera.cx) / camera.fx;
    let y0 = (px[1] - camera.cy) / camera.fy;
    let (mut x, mut y) = (x0, y0);
    for _ in 0..30 {
        let (xd, yd) = camera.distort(x, y);
        x += x0 - xd;
        y += y0 - yd;
    }
    [x, y]
}

fn residuals(
    pose: &Pose,
    obj: &[Point3<f64>; 4],
    corners: &[[f64; 2]; 4],
    camera: &Camera,
) -> Option<[f64; 8]> {
    let mut r = [0.0; 8];
    for i in 0..4 {
        let p = camera.project(&(pose * obj[i]))?;
        r[2 * i] = p.x - corners[i][0];
        r[2 * i + 1] = p.y - corners[i][1];
    }
    Some(r)
}

fn perturb(pose: &Pose, d: &Vector6<f64>) -> Pose {
    let turn = UnitQuaternion::from_scaled_axis(Vector3::new(d[0], d[1], d[2]));
    Pose::from_parts(
        Translation3::from(pose.translation.vector + Vector3::new(d[3], d[4], d[5])),
        turn * pose.rotation,
    )
}

/// Levenberg-Marquardt on the corner reprojection error (numerical
/// Jacobian; rotation increments on the left); returns the pose and the RMS
/// error, `None` if the marker ends up behind the camera.
fn refine(
    start: Pose,
    obj: &[Point3<f64>; 4],
    corners: &[[f64; 2]; 4],
    camera: &Camera,
) -> Option<(Pose, f64)> {
    let cost = |r: &[f64; 8]| r.iter().map(|v| v * v).sum::<f64>();
    let mut pose = start;
    let mut r = residuals(&pose, obj, corners, camera)?;
    let mut c = cost(&r);
    let mut mu = 1e-3;
    for _ in 0..50 {
        let mut jac = [[0.0; 6]; 8];
        for k in 0..6 {
            let eps = if k < 3 {
                1e-6
            } else {
                1e-6 * pose.translation.vector.norm().max(1e-3)
            };
            let mut d = Vector6::zeros();
            d[k] = eps;
            let rp = residuals(&perturb(&pose, &d), obj, corners, camera)?;
            for i in 0..8 {
                jac[i][k] = (rp[i] - r[i]) / eps;
            }
        }
        let mut jtj = Matrix6::zeros();
        let mut jtr = Vector6::zeros();
        for i in 0..8 {
            for a in 0..6 {
                jtr[a] += jac[i][a] * r[i];
                for b in 0..6 {
                    jtj[(a, b)] += jac[i][a] * jac[i][b];
                }
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut damped = jtj;
            for a in 0..6 {
                damped[(a, a)] *= 1.0 + mu;
            }
            let Some(step) = damped.lu().solve(&(-jtr)) else {
                mu *= 10.0;
                continue;
            };
            let cand = perturb(&pose, &step);
            if let Some(rc) = residuals(&cand, obj, corners, camera) {
                let cc = cost(&rc);
                if cc < c {
                    let done = c - cc < 1e-12 * c.max(1e-30);
                    pose = cand;
                    r = rc;
                    c = cc;
                    mu = (mu * 0.3).max(1e-9);
                    improved = !done;
                    break;
                }
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (pose.translation.vector.z > 0.0).then(|| (pose, (c / 4.0).sqrt()))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn camera() -> Camera {
        Camera {
            width: 960,
            height: 540,
            fx: 700.0,
            fy: 705.0,
            cx: 481.0,
            cy: 268.0,
            distortion: [-0.12, 0.05, 0.001, -0.0005, 0.0],
            device_from_camera: Pose::identity(),
            dictionary: None,
        }
    }

    #[test]
    fn noise_free_corners_give_the_pose_exactly() {
        let cam = camera();
        let size = 0.12;
        let h = size / 2.0;
        let object = [[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]];
        for (k, (axis, angle, t)) in [
            (
                Vector3::x(),
                std::f64::consts::PI,
                Vector3::new(0.05, -0.02, 0.8),
            ),
            (
                Vector3::new(1.0, 0.3, 0.0),
                2.6,
                Vector3::new(-0.2, 0.1, 1.5),
            ),
            (
                Vector3::new(0.2, 1.0, 0.1),
                3.6,
                Vector3::new(0.3, 0.05, 2.2),
            ),
        ]
        .into_iter()
        .enumerate()
        {
            let truth = Pose::from_parts(
                Translation3::from(t),
                UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle),
            );
            let corners = object.map(|[x, y, z]| {
                let p = cam.project(&(truth * Point3::new(x, y, z))).unwrap();
                [p.x, p.y]
            });
            let got = estimate_pose(&corners, size, &cam).unwrap();
            let dt = (got.camera_from_marker.translation.vector - t).norm();
            let dr = got.camera_from_marker.rotation.angle_to(&truth.rotation);
            assert!(got.reprojection_error_px < 1e-6, "case {k}: {got:?}");
            assert!(dt < 1e-6 && dr < 1e-6, "case {k}: dt {dt} dr {dr}");
        }
    }
}
