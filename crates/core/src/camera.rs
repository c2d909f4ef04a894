//! A pinhole camera with OpenCV's Brown-Conrady distortion (camera.toml).

use nalgebra::{Point2, Point3};

use crate::trajectory::Pose;

/// A calibrated camera and its mounting on the device.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length x, pixels.
    pub fx: f64,
    /// Focal length y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// OpenCV `k1 k2 p1 p2 k3`.
    pub distortion: [f64; 5],
    /// `T_DC`: the camera's optical frame in the device frame.
    pub device_from_camera: Pose,
    /// Marker dictionary name, e.g. `DICT_4X4_50`.
    pub dictionary: Option<String>,
}

impl Camera {
    /// Project a point in the camera frame to pixels with distortion;
    /// `None` behind the camera.
    pub fn project(&self, p_c: &Point3<f64>) -> Option<Point2<f64>> {
        if p_c.z <= 0.0 {
            return None;
        }
        let (x, y) = (p_c.x / p_c.z, p_c.y / p_c.z);
        let (xd, yd) = self.distort(x, y);
        Some(Point2::new(self.fx * xd + self.cx, self.fy * yd + self.cy))
    }

    /// Apply OpenCV's distortion to normalised coordinates.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        (xd, yd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Isometry3;

    #[test]
    fn projects_hand_computed() {
        let mut cam = Camera {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 500.0,
            cx: 320.0,
            cy: 240.0,
            distortion: [0.0; 5],
            device_from_camera: Isometry3::identity(),
            dictionary: None,
        };
        let p = cam.project(&Point3::new(0.2, -0.1, 2.0)).unwrap();
        assert!((p.x - 370.0).abs() < 1e-12 && (p.y - 215.0).abs() < 1e-12);
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
        // k1 = 0.1 at x = 0.1, y = 0: radial = 1 + 0.01*0.1 = 1.001.
        cam.distortion[0] = 0.1;
        let (xd, _) = cam.distort(0.1, 0.0);
        assert!((xd - 0.1001).abs() < 1e-15);
    }
}
