//! # tagtwin-sim
//!
//! A seeded, deterministic simulator of handheld and fixed RFID scans, with
//! ground truth. A [`Scenario`] (scene, device, motion, timeline and a
//! [`SimConfig`] with a knob per physical effect) goes in; a [`Dataset`] in
//! the project's canonical types comes out: reads with RSSI, phase, channel
//! and inventory round, the true and the estimated trajectory, tag truth,
//! device description, markers, the per-frame marker observations a
//! detector would give ([`observe_markers`]), the scene, and its 3D map: the
//! point cloud a depth camera carried along the true trajectory would build
//! ([`mapping`]: rays cast into fixtures, panels, walls and floor, with
//! depth noise), and, for scenes with objects, the camera's rendered colour
//! and registered depth images ([`render`]). [`pantilt`] has the pan/tilt
//! RSSI-image scenes of Deyle et al. (RF Vision): a robot scanning two
//! shoulder antennas through a raster of bearings, objects on tables, and
//! the trials of the paper's evaluation with truth.
//!
//! Physics: the monostatic backscatter link budget with patch and dipole
//! patterns and polarization loss (`tagtwin-rf`), first-order image-source
//! multipath summed coherently, panels that attenuate rays through them,
//! and, on in the presets, what the estimators do not model: link
//! constants drawn per scan ([`LinkConstants`], the draws returned as
//! [`Dataset::link`]), Fresnel reflection ([`Reflection`]), second-order
//! bounces ([`MultipathOrder`]) and Rician diffuse scatter ([`Diffuse`]),
//! slow fading, RSSI noise and quantization, phase with per-channel and
//! per-tag offsets wrapped to 2 pi or pi and quantized to 12 bits, FCC/ETSI
//! hopping with a dwell time and random order, and Gen2 slotted-ALOHA rounds
//! whose length grows with the tags in the field.
//!
//! The same seed gives the same dataset, whatever the number of threads:
//! every random draw is keyed by (seed, stream, round, tag).
//!
//! ```
//! let sc = tagtwin_sim::preset("retail-rack", 1).unwrap();
//! assert_eq!(sc.scene.tags.len(), 40);
//! ```

pub mod camera_images;
pub mod config;
pub mod engine;
pub mod mapping;
pub mod noise;
pub mod observe;
pub mod pantilt;
pub mod presets;
pub mod raycast;
pub mod render;
pub mod scene;
mod textures;

pub use camera_images::{ImageError, ImageRenderer, image_count, image_times};
pub use config::{
    ConfigError, Diffuse, DiffuseModel, FixtureShape, FrameRenderConfig, Gen2Config, HopOrder,
    ImageConfig, LinkConstants, LinkDraw, LinkRanges, LinkTruth, MapConfig,
    MarkerObservationConfig, MultipathOrder, PanTiltConfig, Reflection, ReflectionModel, SimConfig,
    TrajectoryNoise,
};
pub use engine::{Dataset, SimError, SimStats, simulate};
pub use observe::observe_markers;
pub use pantilt::{ObjectTruth, Spread, Trial, paper_trials, random_trial, run_trial};
pub use presets::{PRESETS, PresetInfo, preset};
pub use render::{CameraImages, ObjectImage};
pub use scene::{
    Fixture, Motion, ObjectRole, ObjectShape, PanTiltAntenna, Scenario, Scene, SceneMarker,
    SceneObject, Segment, SegmentEnd, SimTag, TagSet, look_at,
};
