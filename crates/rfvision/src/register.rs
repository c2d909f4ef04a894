//! Registration of bearings with a camera (section IV-A of Deyle et al.,
//! done geometrically instead of with hand-measured correspondences).
//!
//! Pixel to bearing: the pixel `(u, v)` (OpenCV convention: pixel centres
//! at integer coordinates) is undistorted (Newton on [`Camera::distort`]),
//! giving the ray `(x, y, 1)` in `C`; the 3D point on it is `z · (x, y, 1)`
//! with the registered depth `z` where there is one, else the point at
//! [`RegisterOptions::default_range_m`] from the camera along the ray;
//! `p_D = T_DC p_C`; the bearing is that of `p_D - o`, `o` the antenna's
//! pan/tilt centre in `D`. Using the 3D point removes the parallax between
//! camera and antenna; without depth it is exact only at the default range.
//!
//! Bearing to pixel: `p_D = o + r · dir(az, el)`, `p_C = T_DC⁻¹ p_D`,
//! projected with distortion ([`Camera::project`]).

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tagtwin_core::{Camera, DepthImage};

use crate::VisionError;
use crate::angles::{bearing_of, direction_of};
use crate::rssi_image::{BearingGrid, RssiImage};

/// Settings of the registration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegisterOptions {
    /// Range along the ray from the camera for pixels without depth, m.
    pub default_range_m: f64,
}

impl Default for RegisterOptions {
    fn default() -> Self {
        RegisterOptions {
            default_range_m: 2.0,
        }
    }
}

/// The bearing seen from the antenna centre of a pixel's 3D point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PixelBearing {
    /// Azimuth in `D`, radians.
    pub azimuth_rad: f64,
    /// Elevation in `D`, radians.
    pub elevation_rad: f64,
    /// Distance from the antenna centre, m.
    pub range_m: f64,
    /// The 3D point in `D`, m.
    pub point_in_device: [f64; 3],
}

/// Undistort normalized image coordinates: solve `distort(x, y) = (xd,
/// yd)` by Newton's method (numerical 2x2 Jacobian) from `(xd, yd)`.
pub fn undistort(camera: &Camera, xd: f64, yd: f64) -> (f64, f64) {
    if camera.distortion.iter().all(|k| *k == 0.0) {
        return (xd, yd);
    }
    let (mut x, mut y) = (xd, yd);
    for _ in 0..30 {
        let (fx, fy) = camera.distort(x, y);
        let (ex, ey) = (fx - xd, fy - yd);
        if ex.abs().max(ey.abs()) < 1e-15 {
            break;
        }
        let h = 1e-7;
        let (ax, ay) = camera.distort(x + h, y);
        let (bx, by) = camera.distort(x - h, y);
        let (cx, cy) = camera.distort(x, y + h);
        let (dx, dy) = camera.distort(x, y - h);
        let (j11, j21) = ((ax - bx) / (2.0 * h), (ay - by) / (2.0 * h));
        let (j12, j22) = ((cx - dx) / (2.0 * h), (cy - dy) / (2.0 * h));
        let det = j11 * j22 - j12 * j21;
        if det.is_nan() || det.abs() <= 1e-12 {
            x -= ex;
            y -= ey;
            continue;
        }
        x -= (j22 * ex - j12 * ey) / det;
        y -= (-j21 * ex + j11 * ey) / det;
    }
    (x, y)
}

/// The point in `C` (m) of pixel `(u, v)` at depth `z_m` along the optical
/// axis (the registered depth image's convention).
pub fn point_in_camera(camera: &Camera, u: f64, v: f64, z_m: f64) -> [f64; 3] {
    let (x, y) = undistort(
        camera,
        (u - camera.cx) / camera.fx,
        (v - camera.cy) / camera.fy,
    );
    [x * z_m, y * z_m, z_m]
}

/// A camera registered to the bearing frame of an antenna centre, with the
/// undistorted ray of every pixel precomputed.
#[derive(Clone, Debug)]
pub struct Registration {
    camera: Camera,
    origin: Vector3<f64>,
    default_range_m: f64,
    /// Undistorted normalized `(x, y)` per pixel, row-major.
    rays: Vec<[f64; 2]>,
}

impl Registration {
    /// Register `camera` (with its `T_DC`) to bearings from
    /// `origin_in_device` (the antenna's pan/tilt centre, e.g.
    /// [`RssiImage::origin_in_device`]). Errors: a camera without a
    /// positive size and focal lengths, a range that is not positive.
    pub fn new(
        camera: &Camera,
        origin_in_device: [f64; 3],
        opts: &RegisterOptions,
    ) -> Result<Self, VisionError> {
        if camera.width == 0 || camera.height == 0 || !(camera.fx > 0.0 && camera.fy > 0.0) {
            return Err(VisionError::BadCamera(format!(
                "{}x{} pixels, fx {}, fy {}: size and focal lengths must be positive",
                camera.width, camera.height, camera.fx, camera.fy
            )));
        }
        if !(opts.default_range_m > 0.0 && opts.default_range_m.is_finite()) {
            return Err(VisionError::BadOption(format!(
                "default range {} m must be positive",
                opts.default_range_m
            )));
        }
        let (w, h) = (camera.width as usize, camera.height as usize);
        let rays: Vec<[f64; 2]> = (0..w * h)
            .into_par_iter()
            .map(|k| {
                let (u, v) = ((k % w) as f64, (k / w) as f64);
                let (x, y) = undistort(
                    camera,
                    (u - camera.cx) / camera.fx,
                    (v - camera.cy) / camera.fy,
                );
                [x, y]
            })
            .collect();
        Ok(Registration {
            camera: camera.clone(),
            origin: Vector3::from(origin_in_device),
            default_range_m: opts.default_range_m,
            rays,
        })
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    fn point_from_ray(&self, x: f64, y: f64, depth_m: Option<f64>) -> Point3<f64> {
        let p_c = match depth_m.filter(|d| *d > 0.0 && d.is_finite()) {
            Some(z) => Point3::new(x * z, y * z, z),
            None => {
                let r = Vector3::new(x, y, 1.0).normalize() * self.default_range_m;
                Point3::from(r)
            }
        };
        self.camera.device_from_camera * p_c
    }

    fn bearing_of_point(&self, p_d: &Point3<f64>) -> Option<PixelBearing> {
        let v = p_d.coords - self.origin;
        let (az, el) = bearing_of(&v)?;
        Some(PixelBearing {
            azimuth_rad: az,
            elevation_rad: el,
            range_m: v.norm(),
            point_in_device: [p_d.x, p_d.y, p_d.z],
        })
    }

    /// The bearing of pixel `(u, v)` (sub-pixel), its point at `depth_m`
    /// (z in `C`) or at the default range. `None` when the point lies on
    /// the antenna's vertical (azimuth undefined).
    pub fn pixel_to_bearing(&self, u: f64, v: f64, depth_m: Option<f64>) -> Option<PixelBearing> {
        let c = &self.camera;
        let (x, y) = undistort(c, (u - c.cx) / c.fx, (v - c.cy) / c.fy);
        self.bearing_of_point(&self.point_from_ray(x, y, depth_m))
    }

    /// The pixel (sub-pixel, possibly outside the image) where the point
    /// at `range_m` from the antenna centre along bearing `(az, el)`
    /// appears; `None` behind the camera.
    pub fn bearing_to_pixel(&self, az_rad: f64, el_rad: f64, range_m: f64) -> Option<[f64; 2]> {
        let p_d = Point3::from(self.origin + direction_of(az_rad, el_rad) * range_m);
        let p_c = self.camera.device_from_camera.inverse() * p_d;
        self.camera.project(&p_c).map(|p| [p.x, p.y])
    }

    /// Values on a bearing grid (one per cell, NaN unknown) resampled at
    /// every pixel (bilinear), row-major `width x height`; NaN where the
    /// pixel's bearing is outside the grid or unknown. `depth`, when given,
    /// must have the camera's size.
    pub fn register_values(
        &self,
        grid: &BearingGrid,
        values: &[f64],
        depth: Option<&DepthImage>,
    ) -> Result<Vec<f32>, VisionError> {
        let (w, h) = (self.camera.width, self.camera.height);
        if let Some(d) = depth {
            check_size("depth image", (w, h), (d.width, d.height))?;
        }
        if values.len() != grid.len() {
            return Err(VisionError::BadOption(format!(
                "{} values for a grid of {} cells",
                values.len(),
                grid.len()
            )));
        }
        // The hot loop of `point_from_ray` and `bearing_of_point`, with the
        // rotation as a matrix.
        let rot = self.camera.device_from_camera.rotation.to_rotation_matrix();
        let t = self.camera.device_from_camera.translation.vector - self.origin;
        let r = self.default_range_m;
        Ok((0..self.rays.len())
            .into_par_iter()
            .map(|k| {
                let [x, y] = self.rays[k];
                let mm = depth.map_or(0, |d| d.data[k]);
                let p_c = if mm > 0 {
                    let z = f64::from(mm) * 1e-3;
                    Vector3::new(x * z, y * z, z)
                } else {
                    Vector3::new(x, y, 1.0) * (r / (x * x + y * y + 1.0).sqrt())
                };
                let v = rot * p_c + t;
                let h2 = v.x * v.x + v.y * v.y;
                if h2 <= 1e-18 * (h2 + v.z * v.z) || h2 == 0.0 {
                    return f32::NAN;
                }
                let (az, el) = (v.y.atan2(v.x), v.z.atan2(h2.sqrt()));
                grid.sample(values, az, el).map_or(f32::NAN, |s| s as f32)
            })
            .collect())
    }

    /// The normalized RSSI image registered to the camera ([`Self::register_values`]).
    pub fn registered_rssi(
        &self,
        image: &RssiImage,
        depth: Option<&DepthImage>,
    ) -> Result<Vec<f32>, VisionError> {
        self.register_values(&image.grid, &image.normalized, depth)
    }
}

/// The normalized RSSI image registered to `camera`, bearings from the
/// image's own antenna centre ([`Registration::registered_rssi`]).
pub fn registered_rssi(
    image: &RssiImage,
    camera: &Camera,
    depth: Option<&DepthImage>,
    opts: &RegisterOptions,
) -> Result<Vec<f32>, VisionError> {
    Registration::new(camera, image.origin_in_device, opts)?.registered_rssi(image, depth)
}

pub(crate) fn check_size(
    what: &'static str,
    expected: (u32, u32),
    got: (u32, u32),
) -> Result<(), VisionError> {
    if expected == got {
        Ok(())
    } else {
        Err(VisionError::SizeMismatch {
            what,
            expected,
            got,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use std::f64::consts::FRAC_PI_2;

    /// A camera looking along +x of `D` (optical z = D x, optical x = -D y,
    /// optical y = -D z), 0.1 m above the antenna centre.
    fn forward_camera(distortion: [f64; 5]) -> Camera {
        // Columns of R_DC: C's x, y, z axes in D.
        let r = nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
        let rot = UnitQuaternion::from_matrix(&r);
        Camera {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 500.0,
            cx: 320.0,
            cy: 240.0,
            distortion,
            device_from_camera: Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.1), rot),
            dictionary: None,
        }
    }

    #[test]
    fn known_bearing_maps_to_the_hand_computed_pixel() {
        let cam = forward_camera([0.0; 5]);
        let reg = Registration::new(&cam, [0.0, 0.0, 0.0], &RegisterOptions::default()).unwrap();
        // Straight ahead at 2 m from the antenna: p_D = (2, 0, 0); in C
        // (x = -y_D, y = -(z_D - 0.1), z = x_D) = (0, 0.1, 2):
        // u = 320, v = 240 + 500 * 0.05 = 265.
        let p = reg.bearing_to_pixel(0.0, 0.0, 2.0).unwrap();
        assert!(
            (p[0] - 320.0).abs() < 1e-9 && (p[1] - 265.0).abs() < 1e-9,
            "{p:?}"
        );
        // 10 degrees to the left (+y of D) at 2 m: p_D = (2 cos, 2 sin, 0),
        // u = 320 - 500 * tan(10 deg), v = 240 + 500 * 0.1 / (2 cos 10 deg).
        let a = 10f64.to_radians();
        let p = reg.bearing_to_pixel(a, 0.0, 2.0).unwrap();
        assert!((p[0] - (320.0 - 500.0 * a.tan())).abs() < 1e-9);
        assert!((p[1] - (240.0 + 25.0 / a.cos())).abs() < 1e-9);
        // Behind the camera.
        assert!(
            reg.bearing_to_pixel(std::f64::consts::PI, 0.0, 2.0)
                .is_none()
        );
        // And back: the pixel at that depth has that bearing.
        let z = 2.0 * a.cos();
        let b = reg.pixel_to_bearing(p[0], p[1], Some(z)).unwrap();
        assert!((b.azimuth_rad - a).abs() < 1e-12 && b.elevation_rad.abs() < 1e-12);
        assert!((b.range_m - 2.0).abs() < 1e-12);
    }

    #[test]
    fn round_trip_pixel_bearing_pixel_with_distortion() {
        let cam = forward_camera([-0.28, 0.07, 0.001, -0.0005, 0.0]);
        let reg = Registration::new(&cam, [0.05, -0.1, -0.2], &RegisterOptions::default()).unwrap();
        let mut worst: f64 = 0.0;
        for v in (0..480).step_by(40) {
            for u in (0..640).step_by(40) {
                for depth in [None, Some(0.7), Some(3.5)] {
                    let b = reg.pixel_to_bearing(u as f64, v as f64, depth).unwrap();
                    let p = reg
                        .bearing_to_pixel(b.azimuth_rad, b.elevation_rad, b.range_m)
                        .unwrap();
                    worst = worst.max((p[0] - u as f64).hypot(p[1] - v as f64));
                }
            }
        }
        assert!(worst < 0.5, "worst round trip {worst} px");
        assert!(
            worst < 1e-6,
            "Newton undistortion should be exact: {worst} px"
        );
    }

    #[test]
    fn undistort_inverts_distort() {
        let cam = forward_camera([-0.3, 0.1, 0.002, 0.001, -0.02]);
        for (x, y) in [(0.0, 0.0), (0.3, -0.2), (-0.5, 0.4)] {
            let (xd, yd) = cam.distort(x, y);
            let (x2, y2) = undistort(&cam, xd, yd);
            assert!((x2 - x).abs() < 1e-12 && (y2 - y).abs() < 1e-12);
        }
    }

    #[test]
    fn depth_of_the_wrong_size_is_an_error() {
        let cam = forward_camera([0.0; 5]);
        let reg = Registration::new(&cam, [0.0; 3], &RegisterOptions::default()).unwrap();
        let grid = BearingGrid {
            az_min_rad: -FRAC_PI_2,
            el_min_rad: -0.5,
            step_rad: 0.1,
            n_az: 32,
            n_el: 11,
            az_wrap_centre_rad: 0.0,
        };
        let vals = vec![0.5; grid.len()];
        let d = DepthImage::empty(320, 240);
        assert!(matches!(
            reg.register_values(&grid, &vals, Some(&d)),
            Err(VisionError::SizeMismatch { .. })
        ));
        let r = reg.register_values(&grid, &vals, None).unwrap();
        assert_eq!(r.len(), 640 * 480);
        assert!(r.iter().all(|v| (*v - 0.5).abs() < 1e-6));
    }
}
