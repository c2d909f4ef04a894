//! Deterministic synthetic inputs for tests, benchmarks and examples: a
//! pan/tilt scan of tags seen through a patch antenna pattern, and a
//! camera scene with a tagged red square, a red distractor and untagged
//! clutter on a grey wall (the situation of the paper's Fig. 6, where
//! colour alone is ambiguous). No randomness: add noise in the caller.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{Antenna, Camera, DepthImage, Device, Epc, Read, ReadLog, RgbImage, TagId};

use crate::angles::boresight_in_device;
use crate::register::point_in_camera;

/// A pan/tilt antenna at `origin_in_device` whose boresight at rest (pan =
/// tilt = 0) points along azimuth `rest_azimuth_rad` in the horizontal
/// plane of `D`: `R0 = Rz(rest_azimuth) · Ry(90 deg)`.
pub fn pan_tilt_antenna(port: u32, origin_in_device: [f64; 3], rest_azimuth_rad: f64) -> Antenna {
    let r0 = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rest_azimuth_rad)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2);
    let [x, y, z] = origin_in_device;
    Antenna {
        port,
        device_from_antenna: Isometry3::from_parts(Translation3::new(x, y, z), r0),
        gain_dbi: 6.5,
        beamwidth_deg: 60.0,
    }
}

/// Gain relative to boresight, dB, of a circular patch: `cos^n(theta)`
/// with `n` such that the pattern is 3 dB down at half the half-power
/// beamwidth, floored at -25 dB (back lobe).
pub fn patch_gain_db(off_boresight_rad: f64, half_power_beamwidth_rad: f64) -> f64 {
    let n = 0.5f64.ln() / (half_power_beamwidth_rad / 2.0).cos().ln();
    let c = off_boresight_rad.cos();
    if c <= 0.0 {
        return -25.0;
    }
    (10.0 * n * c.log10()).max(-25.0)
}

/// Pan and tilt angles of a raster scan, radians.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanPattern {
    /// Pan angles.
    pub pans_rad: Vec<f64>,
    /// Tilt angles.
    pub tilts_rad: Vec<f64>,
}

impl ScanPattern {
    /// A raster from `(first, last, step)` in degrees for pan and tilt.
    pub fn raster_deg(pan: (f64, f64, f64), tilt: (f64, f64, f64)) -> Self {
        let range = |(a, b, s): (f64, f64, f64)| -> Vec<f64> {
            let n = ((b - a) / s).round().max(0.0) as usize;
            (0..=n).map(|i| (a + i as f64 * s).to_radians()).collect()
        };
        ScanPattern {
            pans_rad: range(pan),
            tilts_rad: range(tilt),
        }
    }
}

/// The monostatic link of the synthetic scan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    /// RSSI on boresight at 1 m, dBm.
    pub rssi_at_1m_dbm: f64,
    /// Reads weaker than this are not reported, dBm.
    pub sensitivity_dbm: f64,
    /// Half-power beamwidth of the patch, radians.
    pub beamwidth_rad: f64,
}

impl Default for Link {
    fn default() -> Self {
        Link {
            rssi_at_1m_dbm: -30.0,
            sensitivity_dbm: -80.0,
            beamwidth_rad: 60f64.to_radians(),
        }
    }
}

impl Link {
    /// RSSI of a tag at `tag_in_device` with the antenna at `(pan, tilt)`:
    /// `P1 + 2 G(theta) - 40 log10(d)` (the gain on the way out and back,
    /// backscatter falling as `d⁴`).
    pub fn rssi_dbm(
        &self,
        antenna: &Antenna,
        pan: f64,
        tilt: f64,
        tag_in_device: &Point3<f64>,
    ) -> f64 {
        let b = boresight_in_device(antenna, pan, tilt);
        let v = tag_in_device.coords - antenna.device_from_antenna.translation.vector;
        let d = v.norm().max(0.05);
        let theta = (b.dot(&v) / d).clamp(-1.0, 1.0).acos();
        self.rssi_at_1m_dbm + 2.0 * patch_gain_db(theta, self.beamwidth_rad) - 40.0 * d.log10()
    }
}

/// A tag of a synthetic scan.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticTag {
    /// Its id.
    pub epc: Epc,
    /// Where it is, in `D`, m.
    pub position_in_device: [f64; 3],
}

/// The reads of a raster scan by every antenna of `device`: at each pose
/// one read per tag whose RSSI reaches the sensitivity (EPCs interned in
/// the order of `tags`; time 10 ms per pose).
pub fn scan_log(
    device: &Device,
    tags: &[SyntheticTag],
    pattern: &ScanPattern,
    link: &Link,
) -> ReadLog {
    let mut log = ReadLog::new();
    for t in tags {
        log.intern(&t.epc);
    }
    let mut time = 0.0;
    for ant in &device.antennas {
        for tilt in &pattern.tilts_rad {
            for pan in &pattern.pans_rad {
                for t in tags {
                    let rssi = link.rssi_dbm(ant, *pan, *tilt, &Point3::from(t.position_in_device));
                    if rssi >= link.sensitivity_dbm {
                        let mut r = Read::new(time, TagId(0));
                        r.antenna = ant.port;
                        r.pan_rad = Some(*pan);
                        r.tilt_rad = Some(*tilt);
                        r.rssi_dbm = Some(rssi);
                        log.push(&t.epc, r);
                    }
                }
                time += 0.01;
            }
        }
    }
    log
}

/// A camera of `width x height` pixels (focal length `0.82 · width`) at
/// `position_in_device`, looking along +x of `D` (image right = -y, down =
/// -z of `D`).
pub fn forward_camera(width: u32, height: u32, position_in_device: [f64; 3]) -> Camera {
    // Columns: the camera's x, y, z axes in D.
    let r = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    let [x, y, z] = position_in_device;
    let f = 0.82 * f64::from(width);
    Camera {
        width,
        height,
        fx: f,
        fy: f,
        cx: f64::from(width) / 2.0 - 0.5,
        cy: f64::from(height) / 2.0 - 0.5,
        distortion: [0.0; 5],
        device_from_camera: Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_matrix(&r),
        ),
        dictionary: None,
    }
}

/// An axis-aligned rectangle of pixels `[x0, x1) x [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// One past the last column.
    pub x1: u32,
    /// One past the last row.
    pub y1: u32,
}

impl PixelRect {
    /// Whether `(x, y)` is inside.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }

    /// The centre, sub-pixel.
    pub fn centre(&self) -> [f64; 2] {
        [
            f64::from(self.x0 + self.x1 - 1) / 2.0,
            f64::from(self.y0 + self.y1 - 1) / 2.0,
        ]
    }
}

/// The camera scene of [`square_scene`].
#[derive(Clone, Debug)]
pub struct SquareScene {
    /// The camera.
    pub camera: Camera,
    /// The colour image.
    pub rgb: RgbImage,
    /// The registered depth (wall at 3 m, boxes at 2 m).
    pub depth: DepthImage,
    /// Pixels of the tagged object.
    pub object: PixelRect,
    /// Pixels of the same-coloured distractor.
    pub distractor: PixelRect,
    /// The tag: the centre of the object's face, in `D`, m.
    pub tag_in_device: [f64; 3],
    /// The object's database image (on a white backdrop).
    pub object_image: RgbImage,
}

impl SquareScene {
    /// The object's pixels as a mask.
    pub fn object_mask(&self) -> Vec<bool> {
        rect_mask(&self.object, self.rgb.width, self.rgb.height)
    }
}

/// The mask of a rectangle in a `width x height` image.
pub fn rect_mask(r: &PixelRect, width: u32, height: u32) -> Vec<bool> {
    (0..width as usize * height as usize)
        .map(|k| r.contains((k % width as usize) as u32, (k / width as usize) as u32))
        .collect()
}

/// Red of the squares at brightness `s` in `(0, 1]` (shading).
fn red(s: f64) -> [u8; 3] {
    [(210.0 * s) as u8, (28.0 * s) as u8, (34.0 * s) as u8]
}

/// A `width x height` scene from a camera 5 cm above `antenna_in_device`
/// looking along +x: a grey wall at 3 m with a faint texture, a blue and a
/// green untagged box, the tagged red square `object` and a red
/// `distractor` of the same colours and shading (top lit, bottom 40 %
/// darker), both 2 m away. The tag sits at the centre of the object's face.
pub fn square_scene(
    width: u32,
    height: u32,
    antenna_in_device: [f64; 3],
    object: PixelRect,
    distractor: PixelRect,
) -> SquareScene {
    let [ax, ay, az] = antenna_in_device;
    let camera = forward_camera(width, height, [ax, ay, az + 0.05]);
    let mut rgb = RgbImage::new(width, height, [128, 128, 128]);
    let mut depth = DepthImage::empty(width, height);
    let clutter = [
        (
            PixelRect {
                x0: width / 20,
                y0: height * 6 / 10,
                x1: width / 20 + width / 8,
                y1: height * 6 / 10 + height / 6,
            },
            [30u8, 60, 190],
        ),
        (
            PixelRect {
                x0: width * 3 / 4,
                y0: height * 7 / 10,
                x1: width * 3 / 4 + width / 7,
                y1: height * 7 / 10 + height / 7,
            },
            [40u8, 160, 60],
        ),
    ];
    for y in 0..height {
        for x in 0..width {
            let k = (y * width + x) as usize;
            // Wall: grey with a faint deterministic texture.
            let t = ((x * 7 + y * 13) % 9) as u8;
            let mut c = [124 + t, 124 + t, 126 + t];
            let mut mm = 3000u16;
            for (r, col) in &clutter {
                if r.contains(x, y) {
                    c = *col;
                    mm = 2500;
                }
            }
            for r in [&object, &distractor] {
                if r.contains(x, y) {
                    let s = 1.0 - 0.4 * f64::from(y - r.y0) / f64::from((r.y1 - r.y0).max(1));
                    c = red(s);
                    mm = 2000;
                }
            }
            rgb.data[3 * k..3 * k + 3].copy_from_slice(&c);
            depth.data[k] = mm;
        }
    }
    let [u, v] = object.centre();
    let p_c = point_in_camera(&camera, u, v, 2.0);
    let p_d = camera.device_from_camera * Point3::from(p_c);
    let mut object_image = RgbImage::new(120, 120, [240, 240, 240]);
    for y in 30..90 {
        for x in 30..90 {
            object_image.set(x, y, red(1.0 - 0.4 * f64::from(y - 30) / 60.0));
        }
    }
    SquareScene {
        camera,
        rgb,
        depth,
        object,
        distractor,
        tag_in_device: [p_d.x, p_d.y, p_d.z],
        object_image,
    }
}

/// A device with one pan/tilt antenna (port 1) at `origin`, boresight
/// along +x at rest.
pub fn single_antenna_device(origin_in_device: [f64; 3]) -> Device {
    Device {
        antennas: vec![pan_tilt_antenna(1, origin_in_device, 0.0)],
        ..Device::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patch_is_3db_down_at_half_the_beamwidth() {
        let bw = 60f64.to_radians();
        assert!((patch_gain_db(bw / 2.0, bw) + 3.0103).abs() < 1e-3);
        assert_eq!(patch_gain_db(0.0, bw), 0.0);
        assert_eq!(patch_gain_db(2.0, bw), -25.0);
    }

    #[test]
    fn rest_azimuth_turns_the_boresight() {
        let a = pan_tilt_antenna(2, [0.0; 3], FRAC_PI_2);
        let b = boresight_in_device(&a, 0.0, 0.0);
        assert!((b - Vector3::y()).norm() < 1e-12);
        let b = boresight_in_device(&a, -FRAC_PI_2, 0.0);
        assert!((b - Vector3::x()).norm() < 1e-12);
    }
}
