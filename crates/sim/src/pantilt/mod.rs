//! The `pan-tilt-scene` scenario and the trials of Deyle et al., "RF
//! Vision" (sections III-VI): a robot stands still and pans and tilts two
//! long-range patch antennas on its shoulders through a raster of bearings
//! ([`crate::config::PanTiltConfig`]); its head camera, with a registered
//! depth camera in place of the paper's tilting laser, looks at tables and
//! a cabinet 1-3 m ahead on which tagged objects of distinct colours stand
//! among untagged distractors of the same colours and clutter of others.
//!
//! The robot (EL-E-like; `D` is its base on the floor, x forward, y left,
//! z up): antenna port 1 on the left shoulder at `(0, 0.2, 1.05)` m, port 2
//! on the right at `(0, -0.2, 1.05)`, each at rest looking along +x
//! (circular patch, 6.5 dBi, 60 degree half-power beamwidth, 18 dB
//! front-to-back, 30 dBm); the camera at `(0.05, 0, 1.25)` m, pitched
//! 15 degrees down, 640 x 480 with a 64 degree horizontal field of view.
//!
//! - [`paper_scenario`]: the paper's evaluation, two cluttered scenes with
//!   three placement locations each; in placement `p` the red bottle, the
//!   blue box and the orange bottle stand at locations `p`, `p + 1`,
//!   `p + 2` (mod 3), so over the three placements each object visits each
//!   location: [`paper_trials`] gives the 6 scans, 18 object trials.
//! - [`random_scenario`]: a randomized scene from a seed: one or two
//!   supports (table, desk, cabinet) at random places, three tagged objects
//!   from [`CATALOGUE`], distractors and clutter, the tagged objects in
//!   view and not hidden ([`Spread::InView`], for fusion trials) or
//!   anywhere within 70 degrees of ahead ([`Spread::Wide`], for bearing
//!   trials).
//! - [`run_trial`]: simulate a scenario and gather the truth of every
//!   tagged object ([`ObjectTruth`]).
//!
//! Every tag sits on its object's surface facing the camera (tilted and
//! turned at random in random scenes). Objects do not block or reflect
//! radio; the floor, walls and the supports' tops and fronts do.
//!
//! ```
//! use tagtwin_sim::pantilt::{self, Spread};
//! let sc = pantilt::random_scenario(7, Spread::InView);
//! assert_eq!(sc.scene.tags.len(), 3);
//! assert_eq!(sc.pan_tilt.len(), 2);
//! assert!(sc.scene.objects.len() >= 6);
//! ```

mod layout;
mod paper;
mod random;
mod trial;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::Camera;
use tagtwin_rf::PatchPattern;

use crate::config::SimConfig;
use crate::mapping::forward_camera;
use crate::scene::{ObjectShape, PanTiltAntenna, forward_antenna};

pub use paper::{
    PAPER_PLACEMENTS, PAPER_SCENES, paper_scenario, paper_seed, paper_trials, preset_scenario,
};
pub use random::{random_scenario, random_trial, similar_hue};
pub use trial::{ObjectTruth, Trial, run_trial};

/// The EPC scene code of pan-tilt scenes: EPCs are `3034 0006` and the
/// catalogue index in 16 hex digits.
pub const SCENE_CODE: u16 = 0x0006;

/// Name of the preset.
pub const PRESET: &str = "pan-tilt-scene";

/// One-line summary of the preset.
pub const SUMMARY: &str = "Deyle et al. (RF Vision, RSSI images): a robot standing still pans (-90..90 deg, 3 deg steps) and tilts (-30..30 deg, 10 deg steps) two long-range patch antennas (60 deg beam, 30 dBm) on its shoulders; a red bottle, a blue box and an orange bottle, tagged, on a table among same-coloured distractors and clutter 1.5-2 m ahead; rendered RGB + registered depth from its head camera, an object-database image per tag.";

/// A tagged object everyone knows: its tag's EPC is
/// `3034 0006 <catalogue index>`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Template {
    /// Name, e.g. "red-bottle".
    pub name: &'static str,
    /// Shape and size.
    pub shape: ObjectShape,
    /// Colour.
    pub colour: [u8; 3],
}

/// The tagged objects: the paper's three first (a red water bottle, a blue
/// medication box, an orange disposable bottle), then three more of other
/// colours for random scenes.
pub const CATALOGUE: [Template; 6] = [
    Template {
        name: "red-bottle",
        shape: ObjectShape::Cylinder {
            radius_m: 0.035,
            height_m: 0.24,
        },
        colour: [196, 32, 38],
    },
    Template {
        name: "blue-box",
        shape: ObjectShape::Box {
            size: [0.05, 0.09, 0.14],
        },
        colour: [34, 76, 178],
    },
    Template {
        name: "orange-bottle",
        shape: ObjectShape::Cylinder {
            radius_m: 0.032,
            height_m: 0.2,
        },
        colour: [240, 118, 28],
    },
    Template {
        name: "green-can",
        shape: ObjectShape::Cylinder {
            radius_m: 0.033,
            height_m: 0.12,
        },
        colour: [44, 150, 64],
    },
    Template {
        name: "yellow-box",
        shape: ObjectShape::Box {
            size: [0.06, 0.14, 0.19],
        },
        colour: [214, 214, 36],
    },
    Template {
        name: "purple-bottle",
        shape: ObjectShape::Cylinder {
            radius_m: 0.03,
            height_m: 0.18,
        },
        colour: [120, 52, 152],
    },
];

/// Colours of clutter (kept away from the tagged colours of a scene by
/// [`similar_hue`]).
pub(super) const CLUTTER_COLOURS: [(&str, [u8; 3]); 9] = [
    ("white", [234, 234, 228]),
    ("black", [36, 36, 40]),
    ("grey", [128, 130, 136]),
    ("brown", [112, 78, 50]),
    ("cyan", [40, 170, 190]),
    ("pink", [228, 140, 172]),
    ("beige", [214, 196, 160]),
    ("dark-green", [30, 82, 52]),
    ("navy", [30, 36, 80]),
];

/// The EPC of catalogue entry `index`.
pub fn catalogue_epc(index: usize) -> String {
    format!("3034{SCENE_CODE:04x}{:016x}", index as u64)
}

/// Where the tagged objects of a random scene may be.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Spread {
    /// In the camera's view (projected centres 40 px inside the image) and
    /// not hidden behind other things: the fusion trials.
    InView,
    /// Anywhere on supports within 70 degrees of ahead, in view or not:
    /// the bearing trials (turn to the bearing, then look).
    Wide,
}

/// The robot's head camera: 640 x 480, 64 degrees across, at
/// `(0.05, 0, 1.25)` m in `D`, pitched 15 degrees down, no distortion.
pub fn robot_camera() -> Camera {
    let f = 320.0 / 32f64.to_radians().tan();
    let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 15f64.to_radians());
    let fwd = forward_camera();
    Camera {
        width: 640,
        height: 480,
        fx: f,
        fy: f,
        cx: 319.5,
        cy: 239.5,
        distortion: [0.0; 5],
        device_from_camera: Isometry3::from_parts(
            Translation3::new(0.05, 0.0, 1.25),
            pitch * fwd.rotation,
        ),
        dictionary: None,
    }
}

/// The two shoulder antennas: port 1 left, port 2 right, at rest looking
/// along the device's +x.
pub fn robot_antennas() -> Vec<PanTiltAntenna> {
    vec![
        PanTiltAntenna {
            port: 1,
            device_from_antenna: forward_antenna([0.0, 0.2, 1.05]),
        },
        PanTiltAntenna {
            port: 2,
            device_from_antenna: forward_antenna([0.0, -0.2, 1.05]),
        },
    ]
}

/// The settings of pan-tilt scenes: a long-range reader at 30 dBm with a
/// Cushcraft S9028PC-like patch (6.5 dBi, 60 degrees, 18 dB front-to-back),
/// 1 dB fading (a static scene: the variation is the multipath over the
/// hopped channels), 10 poses a second, no map (the depth image is the
/// range data).
pub fn pan_tilt_config() -> SimConfig {
    let mut c = SimConfig::default();
    c.link.tx_power_dbm = 30.0;
    c.link.cable_loss_db = 1.0;
    c.link.reader_antenna = PatchPattern {
        gain_dbi: 6.5,
        beamwidth_deg: 60.0,
        front_to_back_db: 18.0,
    };
    c.fading_sigma_db = 1.0;
    c.pose_rate_hz = 10.0;
    c.map.enabled = false;
    c
}
