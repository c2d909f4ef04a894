//! Primary rays: the ray of a pixel of a camera with a lens model.

use nalgebra::Vector3;
use tagtwin_core::Camera;

/// The ray through pixel coordinates `(u, v)` in `C`, scaled to unit depth:
/// the normalised coordinates, undistorted (fixed-point iteration, as
/// OpenCV's `undistortPoints`) when the camera has distortion.
pub fn pixel_ray(cam: &Camera, u: f64, v: f64) -> Vector3<f64> {
    let (xd, yd) = ((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy);
    if cam.distortion.iter().all(|k| *k == 0.0) {
        return Vector3::new(xd, yd, 1.0);
    }
    let (mut x, mut y) = (xd, yd);
    for _ in 0..20 {
        let (dx, dy) = cam.distort(x, y);
        x += xd - dx;
        y += yd - dy;
    }
    Vector3::new(x, y, 1.0)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use tagtwin_core::Pose;

    #[test]
    fn pixel_ray_inverts_projection_with_distortion() {
        let cam = Camera {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 510.0,
            cx: 319.5,
            cy: 239.5,
            distortion: [-0.2, 0.05, 0.001, -0.002, 0.0],
            device_from_camera: Pose::identity(),
            dictionary: None,
        };
        for (u, v) in [(10.0, 20.0), (319.5, 239.5), (600.0, 400.0)] {
            let r = pixel_ray(&cam, u, v);
            let p = cam.project(&Point3::from(r * 2.0)).unwrap();
            assert!(
                (p.x - u).abs() < 1e-6 && (p.y - v).abs() < 1e-6,
                "{p} vs {u} {v}"
            );
        }
    }
}
