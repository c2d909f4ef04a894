//! Simulation settings: every physical effect has a knob with a default from
//! the literature. Overridable from a TOML file (`simulate --config`).

use serde::{Deserialize, Serialize};
use tagtwin_rf::{ChannelPlan, LinkBudget};

/// Order in which the reader visits its channels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HopOrder {
    /// A fresh random permutation of the channels per cycle (FCC readers).
    Random,
    /// Channels in ascending order.
    Sequential,
}

/// Timing and anti-collision of EPC Gen2 inventory rounds.
///
/// Each round the reader opens up to `frames_per_round` slotted-ALOHA frames
/// of `2^Q` slots, with `Q = ceil(log2(tags still unread))` clamped to
/// `[q_min, q_max]` (the Q-algorithm's aim). A slot with one reply is a read
/// when the reverse link closes; colliding tags try again in the next frame,
/// and are lost for this round after the last. A round therefore lasts
/// longer the more tags are in the field. Slot times follow a Miller-4,
/// 250 kHz link (EPC Gen2 v2.0 timing; Dobkin, *The RF in RFID*, ch. 8).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gen2Config {
    /// Duration of an empty slot, s.
    pub empty_slot_s: f64,
    /// Duration of a slot with colliding replies, s.
    pub collision_slot_s: f64,
    /// Duration of a slot with a successful read, s.
    pub success_slot_s: f64,
    /// Query and settling overhead per frame, s.
    pub frame_overhead_s: f64,
    /// Frames per round.
    pub frames_per_round: u32,
    /// Smallest Q.
    pub q_min: u32,
    /// Largest Q.
    pub q_max: u32,
    /// Probability that a single reply with a closed link still fails to
    /// decode (CRC error, interference).
    pub decode_failure_prob: f64,
}

impl Default for Gen2Config {
    fn default() -> Self {
        Gen2Config {
            empty_slot_s: 0.25e-3,
            collision_slot_s: 0.6e-3,
            success_slot_s: 1.6e-3,
            frame_overhead_s: 1.0e-3,
            frames_per_round: 3,
            q_min: 0,
            q_max: 15,
            decode_failure_prob: 0.02,
        }
    }
}

/// How the *estimated* trajectory (what SLAM or a marker tracker reports)
/// departs from the truth: white noise plus a slowly drifting bias (a random
/// walk), in position and in rotation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryNoise {
    /// White position noise per pose, m (one sigma per axis).
    pub white_position_m: f64,
    /// White rotation noise per pose, degrees (one sigma per axis).
    pub white_rotation_deg: f64,
    /// Random-walk position bias, m per sqrt(s).
    pub drift_position_m_per_sqrt_s: f64,
    /// Random-walk rotation bias, degrees per sqrt(s).
    pub drift_rotation_deg_per_sqrt_s: f64,
}

impl Default for TrajectoryNoise {
    fn default() -> Self {
        TrajectoryNoise {
            white_position_m: 0.01,
            white_rotation_deg: 0.3,
            drift_position_m_per_sqrt_s: 0.004,
            drift_rotation_deg_per_sqrt_s: 0.05,
        }
    }
}

/// The per-frame marker observations a detector + planar PnP would report
/// (observations.csv), made from the true poses for every camera frame:
/// each marker whose four corners project inside the image, in front of the
/// camera, with the camera in front of its printed face, and at least
/// `min_side_px` across, gets an observed `T_CM` with PnP-like errors.
/// Written for scenarios with a camera and markers (`shelf-markers`).
///
/// The error model: a small rotation (`rotation_noise_deg` per axis of the
/// camera frame) about the marker's centre, a translation error
/// proportional to the range (`lateral_noise_fraction` across the optical
/// axis, `axial_noise_fraction` along it: depth is what a small marker
/// measures worst), and two gross errors: the planar-PnP flip (the second
/// IPPE solution: the marker's normal mirrored about the line of sight, so
/// the tilt is right in size and wrong in sign, harmless head-on and large
/// at oblique views) with `flip_prob`, and missed detections with
/// `miss_prob`. Every draw is keyed by (seed, frame, marker id).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MarkerObservationConfig {
    /// Write observations.csv at all. Default true.
    pub enabled: bool,
    /// Camera frame rate, Hz; frames at `k / camera_rate_hz` from 0 to the
    /// end of the scan. Default 30 (the pose rate of the presets, so that
    /// every frame has a true pose in trajectory_true.tum).
    pub camera_rate_hz: f64,
    /// Rotation error per axis, degrees, one sigma. Default 1.
    pub rotation_noise_deg: f64,
    /// Translation error across the optical axis (x, y of `C`) per axis, as
    /// a fraction of the range, one sigma. Default 0.005 (0.5 %).
    pub lateral_noise_fraction: f64,
    /// Translation error along the optical axis, fraction of the range, one
    /// sigma. Default 0.015 (1.5 %).
    pub axial_noise_fraction: f64,
    /// Probability that an observation is the flipped planar-PnP solution.
    /// Default 0.02.
    pub flip_prob: f64,
    /// Probability that a marker in view is not detected. Default 0.02.
    pub miss_prob: f64,
    /// Markers whose projected side (mean of the four edges) is shorter are
    /// not detected, pixels. Default 20.
    pub min_side_px: f64,
    /// The reported RMS reprojection error, pixels: `|N(0, 1)|` times this
    /// plus this (so about 1.8x on average); 0 writes no
    /// reprojection_error_px column. Default 0.25.
    pub reprojection_error_px: f64,
}

impl Default for MarkerObservationConfig {
    fn default() -> Self {
        MarkerObservationConfig {
            enabled: true,
            camera_rate_hz: 30.0,
            rotation_noise_deg: 1.0,
            lateral_noise_fraction: 0.005,
            axial_noise_fraction: 0.015,
            flip_prob: 0.02,
            miss_prob: 0.02,
            min_side_px: 20.0,
            reprojection_error_px: 0.25,
        }
    }
}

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

    fn validate(&self) -> Result<(), String> {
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

/// The raster and timing of a pan/tilt scan (Deyle et al., RF Vision,
/// section III): each of the scenario's pan/tilt antennas in turn visits
/// every bearing of the raster, tilt rows from the lowest up, the pans of a
/// row alternately left to right and back (so the unit never swings across
/// the whole range between rows), and dwells there for
/// `rounds_per_bearing` inventory rounds. Moving from one bearing to the
/// next takes `max(|d pan|, |d tilt|) / slew_deg_per_s + settle_s`.
/// Used only by scenarios with pan/tilt antennas (`pan-tilt-scene`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PanTiltConfig {
    /// First pan, degrees (positive turns the boresight left, towards +y of
    /// the device). Default -90.
    pub pan_min_deg: f64,
    /// Last pan, degrees (included when the steps reach it). Default 90.
    pub pan_max_deg: f64,
    /// Pan step, degrees. Default 3.
    pub pan_step_deg: f64,
    /// First tilt, degrees (positive up). Default -30.
    pub tilt_min_deg: f64,
    /// Last tilt, degrees. Default 30.
    pub tilt_max_deg: f64,
    /// Tilt step, degrees. Default 10.
    pub tilt_step_deg: f64,
    /// Inventory rounds at each bearing. Default 3.
    pub rounds_per_bearing: u32,
    /// Speed of the pan/tilt unit, degrees per second. Default 120.
    pub slew_deg_per_s: f64,
    /// Settling time after each move, s. Default 0.02.
    pub settle_s: f64,
}

impl Default for PanTiltConfig {
    fn default() -> Self {
        PanTiltConfig {
            pan_min_deg: -90.0,
            pan_max_deg: 90.0,
            pan_step_deg: 3.0,
            tilt_min_deg: -30.0,
            tilt_max_deg: 30.0,
            tilt_step_deg: 10.0,
            rounds_per_bearing: 3,
            slew_deg_per_s: 120.0,
            settle_s: 0.02,
        }
    }
}

/// `min, min + step, ...` up to `max` (within a millionth of a step), in
/// radians.
fn steps_rad(min_deg: f64, max_deg: f64, step_deg: f64) -> Vec<f64> {
    let n = ((max_deg - min_deg) / step_deg + 1e-6).floor().max(0.0) as usize;
    (0..=n)
        .map(|k| (min_deg + k as f64 * step_deg).to_radians())
        .collect()
}

impl PanTiltConfig {
    /// The pans of the raster, radians, ascending.
    pub fn pans_rad(&self) -> Vec<f64> {
        steps_rad(self.pan_min_deg, self.pan_max_deg, self.pan_step_deg)
    }

    /// The tilts of the raster, radians, ascending.
    pub fn tilts_rad(&self) -> Vec<f64> {
        steps_rad(self.tilt_min_deg, self.tilt_max_deg, self.tilt_step_deg)
    }

    /// Every bearing `[pan, tilt]` in scan order: tilt rows from the
    /// lowest, pans ascending in even rows and descending in odd ones.
    pub fn bearings_rad(&self) -> Vec<[f64; 2]> {
        let pans = self.pans_rad();
        let mut out = Vec::with_capacity(pans.len() * self.tilts_rad().len());
        for (row, tilt) in self.tilts_rad().into_iter().enumerate() {
            if row % 2 == 0 {
                out.extend(pans.iter().map(|&p| [p, tilt]));
            } else {
                out.extend(pans.iter().rev().map(|&p| [p, tilt]));
            }
        }
        out
    }

    fn validate(&self) -> Result<(), String> {
        for (name, lo, hi, step, limit) in [
            (
                "pan",
                self.pan_min_deg,
                self.pan_max_deg,
                self.pan_step_deg,
                180.0,
            ),
            (
                "tilt",
                self.tilt_min_deg,
                self.tilt_max_deg,
                self.tilt_step_deg,
                90.0,
            ),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= -limit && hi <= limit) {
                return Err(format!(
                    "pan_tilt.{name}_min_deg ({lo}) and {name}_max_deg ({hi}) must be within -{limit}..{limit} degrees with min <= max"
                ));
            }
            if !(step.is_finite() && step > 0.0) || (hi - lo) / step > 100_000.0 {
                return Err(format!(
                    "pan_tilt.{name}_step_deg must be a positive number of degrees (at most 100000 steps), got {step}"
                ));
            }
        }
        if self.rounds_per_bearing == 0 {
            return Err("pan_tilt.rounds_per_bearing must be at least 1".into());
        }
        if !(self.slew_deg_per_s.is_finite() && self.slew_deg_per_s > 0.0) {
            return Err(format!(
                "pan_tilt.slew_deg_per_s must be a positive number, got {}",
                self.slew_deg_per_s
            ));
        }
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            return Err(format!(
                "pan_tilt.settle_s must be zero or positive, got {}",
                self.settle_s
            ));
        }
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
    pub color_noise: f64,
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
            color_noise: 2.0,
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

    fn validate(&self) -> Result<(), String> {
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
            ("color_noise", self.color_noise),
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

/// Whether the link constants of a scan are the configured ones or drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkDraw {
    /// The configured [`LinkBudget`] and `fading_sigma_db`, exactly (the
    /// values the estimators assume): for tests of exact recovery.
    Nominal,
    /// Drawn once per scan, uniformly within [`LinkRanges`], keyed by the
    /// seed: real tags, readers and operators are not the datasheet's.
    Drawn,
}

/// The physical ranges the link constants of a scan are drawn from, each
/// `[low, high]` (uniform). Absolute values unless named as an offset to
/// the configured one. The same seed gives the same draws in every
/// scenario (the same reader and tags).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkRanges {
    /// Tag read sensitivity, dBm. Chip datasheets: NXP UCODE 8 -23 dBm,
    /// Impinj Monza R6 -22.1 dBm, Monza 4 -17.4 dBm, Alien Higgs-3 -18 dBm;
    /// the upper end allows for an inlay detuned by the item it is on.
    /// Default `[-23, -15]`.
    pub chip_sensitivity_dbm: [f64; 2],
    /// Reader receive sensitivity, dBm: Impinj R420 -84 dBm at best
    /// (datasheet); handheld and self-jammer-limited readers -70 dBm
    /// (Nikitin & Rao 2006; Dobkin, *The RF in RFID*, ch. 3). Default
    /// `[-84, -70]`.
    pub reader_sensitivity_dbm: [f64; 2],
    /// Circular-to-linear polarization loss, dB each way: 3 dB for an
    /// ideal circular antenna; an axial ratio of up to 3 dB (patch
    /// datasheets, e.g. Laird S9028PCL: < 2 dB) gives 1.8 to 4.8 dB
    /// depending on the tag's roll. Default `[1.8, 4.8]`.
    pub polarization_loss_db: [f64; 2],
    /// Backscatter (differential RCS) loss, dB: 5-10 dB (Nikitin & Rao,
    /// IEEE APM 2006). Default `[5, 10]`.
    pub backscatter_loss_db: [f64; 2],
    /// Extra loss each way added to the configured cable loss, dB: a worn
    /// cable or connector, the operator's hand and body, the goods around
    /// the tags. Default `[0, 4]`.
    pub extra_loss_db: [f64; 2],
    /// Offset of the true conducted power from the set one, dB (readers
    /// specify +-1 dB, e.g. Impinj R420). The reads still report the set
    /// power. Default `[-1, 1]`.
    pub tx_power_offset_db: [f64; 2],
    /// Factor on the configured slow-fading sigma (people and clutter
    /// moving: the presets' 2 dB becomes 1 dB, a quiet lab, to 4 dB, a busy
    /// store; a configured 0, no fading, stays 0). Default `[0.5, 2]`.
    pub fading_sigma_scale: [f64; 2],
}

impl Default for LinkRanges {
    fn default() -> Self {
        LinkRanges {
            chip_sensitivity_dbm: [-23.0, -15.0],
            reader_sensitivity_dbm: [-84.0, -70.0],
            polarization_loss_db: [1.8, 4.8],
            backscatter_loss_db: [5.0, 10.0],
            extra_loss_db: [0.0, 4.0],
            tx_power_offset_db: [-1.0, 1.0],
            fading_sigma_scale: [0.5, 2.0],
        }
    }
}

impl LinkRanges {
    fn named(&self) -> [(&'static str, [f64; 2]); 7] {
        [
            ("chip_sensitivity_dbm", self.chip_sensitivity_dbm),
            ("reader_sensitivity_dbm", self.reader_sensitivity_dbm),
            ("polarization_loss_db", self.polarization_loss_db),
            ("backscatter_loss_db", self.backscatter_loss_db),
            ("extra_loss_db", self.extra_loss_db),
            ("tx_power_offset_db", self.tx_power_offset_db),
            ("fading_sigma_scale", self.fading_sigma_scale),
        ]
    }

    fn validate(&self) -> Result<(), String> {
        for (name, [lo, hi]) in self.named() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(format!(
                    "link_constants.ranges.{name} must be [low, high] with low <= high, got [{lo}, {hi}]"
                ));
            }
        }
        let [lo, _] = self.fading_sigma_scale;
        if lo < 0.0 {
            return Err("link_constants.ranges.fading_sigma_scale must not be negative".into());
        }
        Ok(())
    }
}

/// The link constants of a scan: nominal, or drawn per scan.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConstants {
    /// Nominal or drawn. Default nominal; the presets draw.
    pub draw: LinkDraw,
    /// The ranges drawn from.
    pub ranges: LinkRanges,
}

impl Default for LinkConstants {
    fn default() -> Self {
        LinkConstants {
            draw: LinkDraw::Nominal,
            ranges: LinkRanges::default(),
        }
    }
}

/// The link constants a scan was simulated with: ground truth, written
/// into the dataset's scene.json as `link`. Reading them is an oracle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkTruth {
    /// Nominal or drawn.
    pub draw: LinkDraw,
    /// The link budget in effect: the true conducted power, the cable loss
    /// with the extra loss in it, the drawn sensitivities and losses.
    pub link: LinkBudget,
    /// The extra loss each way included in `link.cable_loss_db`, dB.
    pub extra_loss_db: f64,
    /// The true conducted power minus the set (reported) one, dB.
    pub tx_power_offset_db: f64,
    /// The slow-fading sigma in effect, dB.
    pub fading_sigma_db: f64,
}

impl LinkConstants {
    /// The link constants of a scan with `seed`: the configured `link` and
    /// `fading_sigma_db` when nominal; otherwise each constant drawn
    /// uniformly within its range, keyed by (seed, stream, constant).
    pub fn resolve(&self, link: &LinkBudget, fading_sigma_db: f64, seed: u64) -> LinkTruth {
        match self.draw {
            LinkDraw::Nominal => LinkTruth {
                draw: LinkDraw::Nominal,
                link: *link,
                extra_loss_db: 0.0,
                tx_power_offset_db: 0.0,
                fading_sigma_db,
            },
            LinkDraw::Drawn => {
                let r = &self.ranges;
                let draw = |i: u64, [lo, hi]: [f64; 2]| {
                    lo + (hi - lo) * crate::noise::uniform(crate::noise::key(seed, &[0x11c0, i]))
                };
                let extra = draw(4, r.extra_loss_db);
                let dtx = draw(5, r.tx_power_offset_db);
                LinkTruth {
                    draw: LinkDraw::Drawn,
                    link: LinkBudget {
                        tx_power_dbm: link.tx_power_dbm + dtx,
                        cable_loss_db: link.cable_loss_db + extra,
                        chip_sensitivity_dbm: draw(0, r.chip_sensitivity_dbm),
                        reader_sensitivity_dbm: draw(1, r.reader_sensitivity_dbm),
                        polarization_loss_db: draw(2, r.polarization_loss_db),
                        backscatter_loss_db: draw(3, r.backscatter_loss_db),
                        ..*link
                    },
                    extra_loss_db: extra,
                    tx_power_offset_db: dtx,
                    fading_sigma_db: fading_sigma_db * draw(6, r.fading_sigma_scale),
                }
            }
        }
    }
}

/// How a reflector's amplitude reflection coefficient depends on the angle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReflectionModel {
    /// Each reflector's `coefficient` at every angle (what the estimators
    /// assume).
    Constant,
    /// Fresnel (TE) coefficients of a smooth lossy half-space
    /// ([`tagtwin_rf::scatter::fresnel_te`]): see [`Reflection`].
    Fresnel,
}

/// Angle-dependent reflection. With [`ReflectionModel::Fresnel`], a
/// reflector whose stated `|coefficient|` is at least `metal_above` is
/// metal (conductivity `metal_conductivity_s_per_m`, its coefficient
/// scaled by the stated magnitude: a painted, perforated panel reflects
/// less than a perfect plate, about equally at every angle); any other is
/// a dielectric whose real permittivity gives the stated coefficient at
/// normal incidence, `eps' = ((1 + |c|) / (1 - |c|))^2`, with conductivity
/// `dielectric_conductivity_s_per_m`. The presets' -0.4 floor becomes
/// eps' = 5.4 (ITU-R P.2040-1 concrete: 5.24), their -0.3 walls 3.4
/// (plasterboard 2.73, brick 3.75), -0.5 and -0.6 shelf boards with goods
/// 9 and 16. Such a reflector reflects more weakly than stated at
/// normal incidence once lossy, and approaches -1 at grazing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Reflection {
    /// Constant or Fresnel. Default constant; the presets use Fresnel.
    pub model: ReflectionModel,
    /// Stated magnitudes from this up are metal. Default 0.7.
    pub metal_above: f64,
    /// Conductivity of metal, S/m (ITU-R P.2040-1, Table 3: 1e7).
    pub metal_conductivity_s_per_m: f64,
    /// Conductivity of the dielectrics, S/m (ITU-R P.2040-1, Table 3:
    /// concrete 0.0462 f_GHz^0.7822, about 0.043 at 915 MHz). Default 0.04.
    pub dielectric_conductivity_s_per_m: f64,
}

impl Default for Reflection {
    fn default() -> Self {
        Reflection {
            model: ReflectionModel::Constant,
            metal_above: 0.7,
            metal_conductivity_s_per_m: 1e7,
            dielectric_conductivity_s_per_m: 0.04,
        }
    }
}

/// Which image sources the multipath has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MultipathOrder {
    /// The direct path and one bounce off each reflector (what the
    /// estimators model).
    First,
    /// Also two bounces, off one reflector and then another (the image
    /// of an image), each specular point checked on its panel.
    Second,
}

/// Diffuse scatter not in the scene's planes (goods, people, clutter).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DiffuseModel {
    /// None.
    Off,
    /// A Rician diffuse component: see [`Diffuse`].
    Rician,
}

/// A diffuse component added to the one-way channel: `h = h_specular +
/// |h_direct| / sqrt(K) z`, `z` complex normal with `E|z|^2 = 1` (clamped
/// at `|z| <= 3`), so the diffuse power is `1/K` of the direct path's.
/// `z` is keyed by (seed, tag, band of `coherence_bandwidth_hz`) and a grid
/// of `coherence_m` over the antenna's position, trilinearly blended
/// (renormalised to unit power), so it changes smoothly as the reader moves
/// and is the same whenever it comes back. Indoor line-of-sight K factors
/// at UHF are mostly 6-12 dB; rms delay spreads of 20-50 ns give
/// coherence bandwidths of a few MHz; the field decorrelates over about
/// half a wavelength (Jakes: J0 first zero at 0.38 lambda).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Diffuse {
    /// Off or Rician. Default off; the presets use Rician.
    pub model: DiffuseModel,
    /// Rician K factor, dB (direct over diffuse power). Default 10.
    pub k_factor_db: f64,
    /// Grid spacing of the diffuse field over the antenna position, m.
    /// Default 0.16 (half a wavelength at 915 MHz).
    pub coherence_m: f64,
    /// Frequencies within one band of this width share the diffuse field,
    /// Hz. Default 5e6.
    pub coherence_bandwidth_hz: f64,
}

impl Default for Diffuse {
    fn default() -> Self {
        Diffuse {
            model: DiffuseModel::Off,
            k_factor_db: 10.0,
            coherence_m: 0.16,
            coherence_bandwidth_hz: 5e6,
        }
    }
}

/// Every knob of the simulator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// The link budget (power, patterns, polarization, sensitivities).
    pub link: LinkBudget,
    /// Carriers hopped over.
    pub channel_plan: ChannelPlan,
    /// Time on one channel before hopping, s (FCC allows up to 0.4 s).
    pub dwell_s: f64,
    /// Channel visiting order.
    pub hop_order: HopOrder,
    /// Model multipath from the scene's reflectors (off: direct path
    /// only, whatever `reflection`, `multipath_order` and `diffuse` say).
    pub multipath: bool,
    /// Drawn or nominal link constants (`link`, `fading_sigma_db`).
    pub link_constants: LinkConstants,
    /// Angle-dependent reflection coefficients.
    pub reflection: Reflection,
    /// First- or second-order image sources.
    pub multipath_order: MultipathOrder,
    /// Diffuse scatter.
    pub diffuse: Diffuse,
    /// Slow fading not captured by the geometry (people, clutter), dB, one
    /// sigma, drawn per tag per round and truncated at 3 sigma (so a tag
    /// beyond the link-budget range plus 3 sigma is never read).
    pub fading_sigma_db: f64,
    /// RSSI measurement noise, dB, one sigma.
    pub rssi_noise_db: f64,
    /// RSSI reporting step, dB (0 = unquantized).
    pub rssi_step_db: f64,
    /// Phase measurement noise, rad, one sigma.
    pub phase_noise_rad: f64,
    /// Phase quantization bits (Impinj: 12).
    pub phase_bits: u32,
    /// Period the reader wraps phase to: 2 pi, or pi for readers with pi
    /// ambiguity.
    pub phase_period_rad: f64,
    /// +1: reported phase grows with distance; -1: it shrinks.
    pub phase_sign: i8,
    /// Gen2 inventory rounds.
    pub gen2: Gen2Config,
    /// Estimated-trajectory noise.
    pub trajectory_noise: TrajectoryNoise,
    /// Pose rate of the written trajectories, Hz.
    pub pose_rate_hz: f64,
    /// Simulated marker observations (observations.csv).
    pub marker_observations: MarkerObservationConfig,
    /// The 3D map a depth camera along the trajectory builds (cloud.ply).
    pub map: MapConfig,
    /// The raster of pan/tilt scans (scenarios with pan/tilt antennas).
    pub pan_tilt: PanTiltConfig,
    /// The camera images of scenes with objects (rgb.png, depth.png).
    pub images: ImageConfig,
    /// The camera frames of marker scans (`simulate --frames`).
    pub frames: FrameRenderConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            link: LinkBudget::default(),
            channel_plan: ChannelPlan::Fcc,
            dwell_s: 0.2,
            hop_order: HopOrder::Random,
            multipath: true,
            link_constants: LinkConstants::default(),
            reflection: Reflection::default(),
            multipath_order: MultipathOrder::First,
            diffuse: Diffuse::default(),
            fading_sigma_db: 2.0,
            rssi_noise_db: 1.0,
            rssi_step_db: 0.5,
            phase_noise_rad: 0.1,
            phase_bits: 12,
            phase_period_rad: std::f64::consts::TAU,
            phase_sign: 1,
            gen2: Gen2Config::default(),
            trajectory_noise: TrajectoryNoise::default(),
            pose_rate_hz: 30.0,
            marker_observations: MarkerObservationConfig::default(),
            map: MapConfig::default(),
            pan_tilt: PanTiltConfig::default(),
            images: ImageConfig::default(),
            frames: FrameRenderConfig::default(),
        }
    }
}

impl SimConfig {
    /// Check the values for ones that make no physical sense.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} must be a positive number, got {v}"))
            }
        };
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("{name} must be zero or positive, got {v}"))
            }
        };
        pos("dwell_s", self.dwell_s)?;
        pos("pose_rate_hz", self.pose_rate_hz)?;
        pos("phase_period_rad", self.phase_period_rad)?;
        pos(
            "link.reader_antenna.beamwidth_deg",
            self.link.reader_antenna.beamwidth_deg,
        )?;
        nonneg("fading_sigma_db", self.fading_sigma_db)?;
        self.link_constants.ranges.validate()?;
        let r = &self.reflection;
        if !(r.metal_above.is_finite() && (0.0..=1.0).contains(&r.metal_above)) {
            return Err(format!(
                "reflection.metal_above must be within 0..1, got {}",
                r.metal_above
            ));
        }
        nonneg(
            "reflection.metal_conductivity_s_per_m",
            r.metal_conductivity_s_per_m,
        )?;
        nonneg(
            "reflection.dielectric_conductivity_s_per_m",
            r.dielectric_conductivity_s_per_m,
        )?;
        if !self.diffuse.k_factor_db.is_finite() {
            return Err("diffuse.k_factor_db must be a number".into());
        }
        pos("diffuse.coherence_m", self.diffuse.coherence_m)?;
        pos(
            "diffuse.coherence_bandwidth_hz",
            self.diffuse.coherence_bandwidth_hz,
        )?;
        nonneg("rssi_noise_db", self.rssi_noise_db)?;
        nonneg("rssi_step_db", self.rssi_step_db)?;
        nonneg("phase_noise_rad", self.phase_noise_rad)?;
        pos("gen2.success_slot_s", self.gen2.success_slot_s)?;
        nonneg("gen2.empty_slot_s", self.gen2.empty_slot_s)?;
        nonneg("gen2.collision_slot_s", self.gen2.collision_slot_s)?;
        nonneg("gen2.frame_overhead_s", self.gen2.frame_overhead_s)?;
        if self.gen2.frames_per_round == 0 {
            return Err("gen2.frames_per_round must be at least 1".into());
        }
        if self.gen2.q_min > self.gen2.q_max || self.gen2.q_max > 15 {
            return Err("gen2 needs q_min <= q_max <= 15".into());
        }
        if !(0.0..=1.0).contains(&self.gen2.decode_failure_prob) {
            return Err("gen2.decode_failure_prob must be within 0..1".into());
        }
        if self.phase_sign != 1 && self.phase_sign != -1 {
            return Err(format!(
                "phase_sign must be 1 or -1, got {}",
                self.phase_sign
            ));
        }
        if self.phase_bits == 0 || self.phase_bits > 24 {
            return Err("phase_bits must be within 1..24".into());
        }
        if self.channel_plan.frequencies_hz().is_empty() {
            return Err("channel_plan has no channels".into());
        }
        if self
            .channel_plan
            .frequencies_hz()
            .iter()
            .any(|f| !(f.is_finite() && *f > 1e6))
        {
            return Err("channel_plan frequencies must be in Hz (e.g. 915e6)".into());
        }
        let n = &self.trajectory_noise;
        nonneg("trajectory_noise.white_position_m", n.white_position_m)?;
        nonneg("trajectory_noise.white_rotation_deg", n.white_rotation_deg)?;
        nonneg(
            "trajectory_noise.drift_position_m_per_sqrt_s",
            n.drift_position_m_per_sqrt_s,
        )?;
        nonneg(
            "trajectory_noise.drift_rotation_deg_per_sqrt_s",
            n.drift_rotation_deg_per_sqrt_s,
        )?;
        let m = &self.marker_observations;
        pos("marker_observations.camera_rate_hz", m.camera_rate_hz)?;
        nonneg(
            "marker_observations.rotation_noise_deg",
            m.rotation_noise_deg,
        )?;
        nonneg(
            "marker_observations.lateral_noise_fraction",
            m.lateral_noise_fraction,
        )?;
        nonneg(
            "marker_observations.axial_noise_fraction",
            m.axial_noise_fraction,
        )?;
        nonneg("marker_observations.min_side_px", m.min_side_px)?;
        nonneg(
            "marker_observations.reprojection_error_px",
            m.reprojection_error_px,
        )?;
        for (name, p) in [
            ("marker_observations.flip_prob", m.flip_prob),
            ("marker_observations.miss_prob", m.miss_prob),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{name} must be within 0..1, got {p}"));
            }
        }
        self.map.validate()?;
        self.pan_tilt.validate()?;
        self.images.validate()?;
        self.frames.validate()
    }
}
