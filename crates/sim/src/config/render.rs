//! What the cameras see: the 3D map (`cloud.ply`), the camera images of a
//! scene with objects and the camera frames of a marker scan.

use serde::{Deserialize, Serialize};

/// How the fixture boxes appear to the depth camera of the map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FixtureShape {
    /// Shelving with open fronts: the two vertical faces across the box's
    /// shorter horizontal side (where goods go in) are left open, so the
    /// boards, back panels and the tags on them are seen through them;
    /// the end panels, top and bottom are surfaces.
    OpenFront,
    /// Closed boxes: every face is a surface.
    Solid,
}

/// The 3D map (`cloud.ply`): what a depth camera carried along the *true*
/// trajectory would build. At key frames (a new one each time the device
/// has moved `keyframe_distance_m` or turned `keyframe_angle_deg` since the
/// last, checked `sample_rate_hz` times a second), a `columns` x `rows` grid
/// of pinhole rays over a `hfov_deg` x `vfov_deg` field of view is cast
/// into the scene's fixtures, bounded panels, walls and floor; hits with a
/// depth in `[min_depth_m, max_depth_m]` get axial noise
/// `sigma_z(z) = noise_base_m + noise_quadratic_per_m (z - noise_reference_m)^2`
/// (Nguyen, Izadi & Lovell 2012, for the Kinect; truncated at 4 sigma) and
/// go to the world through `p_W = T_WD T_DC p_C`. The camera is the
/// scenario's own when it has one (its mounting `T_DC`; the field of view
/// here), otherwise one at the device origin looking along the device's
/// +x (the antenna's boresight). Hits are averaged per voxel of `voxel_m`,
/// and the cloud is voxel-downsampled further to at most `max_points`.
/// The defaults are a RealSense D435's depth stream (87 x 58 degrees,
/// 0.3 m minimum depth), binned to 160 x 120.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapConfig {
    /// Build the map (and write cloud.ply) at all. Default true.
    pub enabled: bool,
    /// Rays across, per frame. Default 160.
    pub columns: u32,
    /// Rays down, per frame. Default 120.
    pub rows: u32,
    /// Horizontal field of view, degrees. Default 87.
    pub hfov_deg: f64,
    /// Vertical field of view, degrees. Default 58.
    pub vfov_deg: f64,
    /// Nearest depth measured (along the optical axis), m. Default 0.3.
    pub min_depth_m: f64,
    /// Farthest depth kept, m. Default 4.
    pub max_depth_m: f64,
    /// Depth noise at `noise_reference_m`, m, one sigma. Default 0.0012.
    pub noise_base_m: f64,
    /// Growth of the depth noise with the squared distance from
    /// `noise_reference_m`, 1/m. Default 0.0019.
    pub noise_quadratic_per_m: f64,
    /// Depth of least noise, m. Default 0.4.
    pub noise_reference_m: f64,
    /// Rate at which the true trajectory is checked for a new key frame,
    /// Hz. Default 10.
    pub sample_rate_hz: f64,
    /// Distance moved that makes a new key frame, m. Default 0.3.
    pub keyframe_distance_m: f64,
    /// Rotation that makes a new key frame, degrees. Default 15.
    pub keyframe_angle_deg: f64,
    /// Side of the averaging voxels, m; 0 keeps every hit. Default 0.02.
    pub voxel_m: f64,
    /// Most points in the cloud (downsampled with a coarser voxel beyond);
    /// 0 = no limit. Default 300000.
    pub max_points: usize,
    /// Height of the walls (unbounded vertical reflectors, clipped to the
    /// floor's extent), m. Default 3.
    pub wall_height_m: f64,
    /// How fixtures look. Default `"open-front"`.
    pub fixtures: FixtureShape,
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            enabled: true,
            columns: 160,
            rows: 120,
            hfov_deg: 87.0,
            vfov_deg: 58.0,
            min_depth_m: 0.3,
            max_depth_m: 4.0,
            noise_base_m: 0.0012,
            noise_quadratic_per_m: 0.0019,
            noise_reference_m: 0.4,
            sample_rate_hz: 10.0,
            keyframe_distance_m: 0.3,
            keyframe_angle_deg: 15.0,
            voxel_m: 0.02,
            max_points: 300_000,
            wall_height_m: 3.0,
            fixtures: FixtureShape::OpenFront,
        }
    }
}

impl MapConfig {
    /// The axial depth noise at depth `z_m`, m, one sigma: the model of
    /// Nguyen, Izadi & Lovell, "Modeling Kinect Sensor Noise for Improved
    /// 3D Reconstruction and Tracking", 3DIMPVT 2012, for incidence angles
    /// of 10 to 60 degrees (`0.0012 + 0.0019 (z - 0.4)^2` with the
    /// defaults).
    pub fn sigma_z(&self, z_m: f64) -> f64 {
        let d = z_m - self.noise_reference_m;
        self.noise_base_m + self.noise_quadratic_per_m * d * d
    }

    pub(super) fn validate(&self) -> Result<(), String> {
        let finite_pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("map.{name} must be a positive number, got {v}"))
            }
        };
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("map.{name} must be zero or positive, got {v}"))
            }
        };
        if !(1..=4096).contains(&self.columns) || !(1..=4096).contains(&self.rows) {
            return Err(format!(
                "map.columns and map.rows must be within 1..4096, got {} x {}",
                self.columns, self.rows
            ));
        }
        for (name, v) in [("hfov_deg", self.hfov_deg), ("vfov_deg", self.vfov_deg)] {
            if !(v.is_finite() && v > 0.0 && v < 180.0) {
                return Err(format!("map.{name} must be within 0..180 degrees, got {v}"));
            }
        }
        nonneg("min_depth_m", self.min_depth_m)?;
        finite_pos("max_depth_m", self.max_depth_m)?;
        if self.min_depth_m >= self.max_depth_m {
            return Err(format!(
                "map.min_depth_m ({}) must be below map.max_depth_m ({})",
                self.min_depth_m, self.max_depth_m
            ));
        }
        nonneg("noise_base_m", self.noise_base_m)?;
        nonneg("noise_quadratic_per_m", self.noise_quadratic_per_m)?;
        nonneg("noise_reference_m", self.noise_reference_m)?;
        finite_pos("sample_rate_hz", self.sample_rate_hz)?;
        nonneg("keyframe_distance_m", self.keyframe_distance_m)?;
        nonneg("keyframe_angle_deg", self.keyframe_angle_deg)?;
        nonneg("voxel_m", self.voxel_m)?;
        finite_pos("wall_height_m", self.wall_height_m)?;
        Ok(())
    }
}

/// The camera images of a scene with objects (`pan-tilt-scene`): the
/// colour image and the registered depth image the robot's camera takes
/// at the end of the scan, rendered by ray casting ([`crate::render`]).
/// Shading is Lambert with an ambient term, `albedo (ambient + (1 -
/// ambient) max(0, n . l))`, plus Gaussian noise per channel; depth is the
/// optical-axis distance of the nearest surface with the axial noise of
/// Nguyen et al. 2012 (as the map, [`MapConfig::sigma_z`]), 0 outside
/// `[min_depth_m, max_depth_m]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImageConfig {
    /// Render the images at all. Default true.
    pub enabled: bool,
    /// Share of the light that reaches every surface. Default 0.35.
    pub ambient: f64,
    /// Direction towards the (distant) light in `W`; normalised. Default
    /// `[-0.5, 0.3, 1.0]`: above, behind the robot's left shoulder.
    pub light_direction: [f64; 3],
    /// Colour noise, 8-bit levels, one sigma per channel. Default 2.
    /// (TOML key `color_noise`; `colour_noise` is read too.)
    #[serde(rename = "color_noise", alias = "colour_noise")]
    pub colour_noise: f64,
    /// Nearest depth measured, m. Default 0.3.
    pub min_depth_m: f64,
    /// Farthest depth measured, m. Default 6.
    pub max_depth_m: f64,
    /// Depth noise at `noise_reference_m`, m. Default 0.0012.
    pub noise_base_m: f64,
    /// Growth of the depth noise with the squared distance from
    /// `noise_reference_m`, 1/m. Default 0.0019.
    pub noise_quadratic_per_m: f64,
    /// Depth of least noise, m. Default 0.4.
    pub noise_reference_m: f64,
    /// Side of the square object-database images, pixels. Default 200.
    pub object_image_px: u32,
}

impl Default for ImageConfig {
    fn default() -> Self {
        ImageConfig {
            enabled: true,
            ambient: 0.35,
            light_direction: [-0.5, 0.3, 1.0],
            colour_noise: 2.0,
            min_depth_m: 0.3,
            max_depth_m: 6.0,
            noise_base_m: 0.0012,
            noise_quadratic_per_m: 0.0019,
            noise_reference_m: 0.4,
            object_image_px: 200,
        }
    }
}

impl ImageConfig {
    /// Axial depth noise at `z_m`, m, one sigma (the formula of
    /// [`MapConfig::sigma_z`]).
    pub fn sigma_z(&self, z_m: f64) -> f64 {
        let d = z_m - self.noise_reference_m;
        self.noise_base_m + self.noise_quadratic_per_m * d * d
    }

    pub(super) fn validate(&self) -> Result<(), String> {
        if !(self.ambient.is_finite() && (0.0..=1.0).contains(&self.ambient)) {
            return Err(format!(
                "images.ambient must be within 0..1, got {}",
                self.ambient
            ));
        }
        let l = self.light_direction;
        if !(l.iter().all(|v| v.is_finite()) && l.iter().any(|v| *v != 0.0)) {
            return Err("images.light_direction must be a non-zero vector".into());
        }
        for (name, v) in [
            ("color_noise", self.colour_noise),
            ("min_depth_m", self.min_depth_m),
            ("noise_base_m", self.noise_base_m),
            ("noise_quadratic_per_m", self.noise_quadratic_per_m),
            ("noise_reference_m", self.noise_reference_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("images.{name} must be zero or positive, got {v}"));
            }
        }
        if !(self.max_depth_m.is_finite() && self.max_depth_m > self.min_depth_m) {
            return Err(format!(
                "images.max_depth_m ({}) must be above images.min_depth_m ({})",
                self.max_depth_m, self.min_depth_m
            ));
        }
        if self.max_depth_m > 65.535 {
            return Err(format!(
                "images.max_depth_m must be at most 65.535 m (16-bit millimetres), got {}",
                self.max_depth_m
            ));
        }
        if !(8..=4096).contains(&self.object_image_px) {
            return Err(format!(
                "images.object_image_px must be within 8..4096, got {}",
                self.object_image_px
            ));
        }
        Ok(())
    }
}

/// The camera frames of a marker scan (`simulate --frames`): what the
/// scenario's camera sees along the true trajectory, rendered in grayscale
/// at the camera's own resolution with its lens distortion, then blurred,
/// lit unevenly, exposed and noised as a handheld camera would
/// ([`crate::frames`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrameRenderConfig {
    /// Frames per second: frame `k` at `k / rate_hz`, where the true
    /// trajectory has a pose. Default 10.
    pub rate_hz: f64,
    /// Samples per pixel side where the image has detail (edges): `n x n`
    /// samples on a regular grid; 1 is one sample at the pixel centre.
    /// Default 2.
    pub supersampling: u32,
    /// Exposure time, s: the samples of a pixel are spread over it (motion
    /// blur), centred on the frame time. Default 0.004.
    pub exposure_s: f64,
    /// Defocus: Gaussian blur, pixels, one sigma (0: none). Default 0.7.
    pub defocus_sigma_px: f64,
    /// Sensor noise, 8-bit levels, one sigma at black; shot noise makes it
    /// `noise_sigma sqrt(1 + level / 255)`. Default 2.
    pub noise_sigma: f64,
    /// Auto-exposure drift: the gain is `1 + exposure_variation s(t)` with
    /// `s` smooth in time within `[-1, 1]`. Default 0.25.
    pub exposure_variation: f64,
    /// Vignetting: relative brightness lost at the image corner,
    /// `1 - vignetting r^2` with `r` 1 at the corner. Default 0.3.
    pub vignetting: f64,
    /// Uneven light: the share of the light that comes from a lamp above
    /// and to the left of the fixtures (falling off with distance and
    /// incidence), the rest uniform. Default 0.4.
    pub light_gradient: f64,
    /// Distractors: this many extra markers of the dictionary printed on
    /// the same surfaces as the scene's (shifted along each marker's x by
    /// 3-4.5 sides towards the fixtures' centre, 80-120 % of its size),
    /// with ids the scene does not use, so absent from markers.csv.
    /// Default 0.
    pub distractor_markers: u32,
    /// Partial occlusion: this many dark vertical strips (4 cm wide, 0.2 to
    /// 1.8 m high) 0.25 m in front of the fixtures, the `k`-th of `n` at
    /// `(k + 0.15 + 0.15 u) / n` of their width (`u` uniform from the
    /// seed), that hide parts of the markers behind them from some
    /// viewpoints. Default 0.
    pub occluders: u32,
}

impl Default for FrameRenderConfig {
    fn default() -> Self {
        FrameRenderConfig {
            rate_hz: 10.0,
            supersampling: 2,
            exposure_s: 0.004,
            defocus_sigma_px: 0.7,
            noise_sigma: 2.0,
            exposure_variation: 0.25,
            vignetting: 0.3,
            light_gradient: 0.4,
            distractor_markers: 0,
            occluders: 0,
        }
    }
}

impl FrameRenderConfig {
    /// The ideal frames: no blur, noise, vignetting, uneven light or
    /// exposure changes, `supersampling` samples per pixel side (for
    /// tests of the geometry).
    pub fn ideal(supersampling: u32) -> Self {
        FrameRenderConfig {
            supersampling,
            exposure_s: 0.0,
            defocus_sigma_px: 0.0,
            noise_sigma: 0.0,
            exposure_variation: 0.0,
            vignetting: 0.0,
            light_gradient: 0.0,
            ..FrameRenderConfig::default()
        }
    }

    /// Check the values: finite, within their ranges.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(format!(
                "frames.rate_hz must be within (0, 1000], got {}",
                self.rate_hz
            ));
        }
        if self.distractor_markers > 32 || self.occluders > 32 {
            return Err(format!(
                "frames.distractor_markers and frames.occluders must be within 0..32, got {} and {}",
                self.distractor_markers, self.occluders
            ));
        }
        if !(1..=8).contains(&self.supersampling) {
            return Err(format!(
                "frames.supersampling must be within 1..8, got {}",
                self.supersampling
            ));
        }
        for (name, v, hi) in [
            ("exposure_s", self.exposure_s, 1.0),
            ("defocus_sigma_px", self.defocus_sigma_px, 10.0),
            ("noise_sigma", self.noise_sigma, 64.0),
            ("exposure_variation", self.exposure_variation, 0.9),
            ("vignetting", self.vignetting, 0.9),
            ("light_gradient", self.light_gradient, 1.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(format!("frames.{name} must be within 0..{hi}, got {v}"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_noise_keeps_its_key_and_reads_both_spellings() {
        let v = serde_json::to_value(ImageConfig::default()).unwrap();
        assert_eq!(v["color_noise"], 2.0, "{v}");
        assert!(v.get("colour_noise").is_none(), "{v}");
        for key in ["color_noise", "colour_noise"] {
            let c: ImageConfig = serde_json::from_str(&format!("{{\"{key}\": 5.0}}")).unwrap();
            assert_eq!(c.colour_noise, 5.0, "{key}");
        }
    }
}
