//! Simulation settings: every physical effect has a knob with a default from
//! the literature. Overridable from a TOML file (`simulate --config`).
//! The RF physics knobs are in `physics`, the camera and map ones in
//! `render`; all are re-exported here.

use serde::{Deserialize, Serialize};
use tagtwin_rf::{ChannelPlan, LinkBudget};

mod overrides;
mod physics;
mod render;

pub use overrides::ConfigError;
pub use physics::{
    Diffuse, DiffuseModel, LinkConstants, LinkDraw, LinkRanges, LinkTruth, MultipathOrder,
    Reflection, ReflectionModel,
};
pub use render::{FixtureShape, FrameRenderConfig, ImageConfig, MapConfig};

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
    /// Turn off the physics the estimators do not model (link constants
    /// drawn per scan, Fresnel reflection, second-order bounces, diffuse
    /// scatter): the links are then computed with the configured constants
    /// and first-order, constant-coefficient multipath, as an estimator
    /// that shares the simulator's model assumes. For tests of one
    /// mechanism and for noise-free recovery; the presets keep it all on.
    pub fn with_modelled_physics_only(mut self) -> Self {
        self.link_constants.draw = LinkDraw::Nominal;
        self.reflection.model = ReflectionModel::Constant;
        self.multipath_order = MultipathOrder::First;
        self.diffuse.model = DiffuseModel::Off;
        self
    }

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
