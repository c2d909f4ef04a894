//! What is simulated: fixtures, reflectors, tags, markers, the device's
//! antenna mount and its motion. Serialised as `scene.json` beside the data.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use tagtwin_core::{Camera, Pose, Trajectory};
use tagtwin_rf::Reflector;

use crate::config::SimConfig;

/// A box-shaped fixture (rack, shelf unit, gondola), for the scene
/// description and the digital twin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fixture {
    /// Unique name, also used as the zone of the tags on it.
    pub name: String,
    /// What it is: "rack", "shelf", "gondola".
    pub kind: String,
    /// Centre of the box in `W`, m.
    pub center: [f64; 3],
    /// Size along its own x, y, z, m.
    pub size: [f64; 3],
    /// Rotation about world z, rad.
    pub yaw_rad: f64,
}

/// A simulated tag.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimTag {
    /// EPC, lower-case hex.
    pub epc: String,
    /// Position in `W`, m.
    pub position: [f64; 3],
    /// Unit dipole axis in `W`.
    pub axis: [f64; 3],
    /// Fixture (zone) it sits on.
    pub fixture: String,
}

/// A fiducial marker in the scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneMarker {
    /// Marker id.
    pub id: u32,
    /// Centre in `W`, m.
    pub position: [f64; 3],
    /// `T_WM` rotation, `qx qy qz qw`.
    pub rotation: [f64; 4],
    /// Printed side length, m.
    pub size_m: f64,
}

/// The shape of a [`SceneObject`], in its own frame: centred on the
/// object's centre, turned by its yaw about world z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "kebab-case")]
pub enum ObjectShape {
    /// A box (a medication box, a cereal box).
    Box {
        /// Full extent along the object's own x, y, z, m.
        size: [f64; 3],
    },
    /// An upright cylinder (a bottle, a can, a mug).
    Cylinder {
        /// Radius, m.
        radius_m: f64,
        /// Height, m.
        height_m: f64,
    },
}

/// What an object is there for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObjectRole {
    /// Carries a tag (its `epc`): an object a user may ask for.
    Tagged,
    /// Untagged, coloured like one of the tagged objects: confuses a
    /// colour histogram.
    Distractor,
    /// Untagged, of other colours.
    Clutter,
}

/// A graspable object on a table or shelf: what the camera sees and, when
/// tagged, what the tag is stuck on (Deyle et al., RF Vision).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneObject {
    /// Unique name, e.g. "red-bottle"; also the `fixture` of its tag.
    pub name: String,
    /// Box or cylinder, with its size (`shape` in JSON).
    #[serde(flatten)]
    pub shape: ObjectShape,
    /// Centre of the shape in `W`, m (a cylinder's mid-height on its axis).
    pub center: [f64; 3],
    /// Rotation about world z, rad.
    pub yaw_rad: f64,
    /// Surface colour (albedo), 8-bit RGB (`color` in JSON).
    #[serde(rename = "color", alias = "colour")]
    pub colour: [u8; 3],
    /// The EPC of its tag (lower-case hex), `null` when untagged.
    pub epc: Option<String>,
    /// Tagged, distractor or clutter.
    pub role: ObjectRole,
}

impl SceneObject {
    /// Half the height, m.
    pub fn half_height_m(&self) -> f64 {
        match self.shape {
            ObjectShape::Box { size } => size[2].abs() / 2.0,
            ObjectShape::Cylinder { height_m, .. } => height_m.abs() / 2.0,
        }
    }

    /// The radius of a vertical cylinder holding the object, m.
    pub fn footprint_radius_m(&self) -> f64 {
        match self.shape {
            ObjectShape::Box { size } => size[0].hypot(size[1]) / 2.0,
            ObjectShape::Cylinder { radius_m, .. } => radius_m.abs(),
        }
    }

    /// A point in `W` in the object's own frame (origin at its centre, x
    /// and y turned by the yaw, z up).
    pub fn to_local(&self, p_w: &Point3<f64>) -> Vector3<f64> {
        let d = p_w - Point3::from(self.center);
        let (s, c) = self.yaw_rad.sin_cos();
        Vector3::new(c * d.x + s * d.y, -s * d.x + c * d.y, d.z)
    }

    /// Whether `p_w` lies inside the object grown by `margin_m` on every
    /// side (a point "on the object" for the RF Vision evaluation).
    pub fn contains(&self, p_w: &Point3<f64>, margin_m: f64) -> bool {
        let q = self.to_local(p_w);
        if q.z.abs() > self.half_height_m() + margin_m {
            return false;
        }
        match self.shape {
            ObjectShape::Box { size } => {
                q.x.abs() <= size[0].abs() / 2.0 + margin_m
                    && q.y.abs() <= size[1].abs() / 2.0 + margin_m
            }
            ObjectShape::Cylinder { radius_m, .. } => q.x.hypot(q.y) <= radius_m.abs() + margin_m,
        }
    }
}

/// The static world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Fixtures.
    pub fixtures: Vec<Fixture>,
    /// Reflecting (and possibly blocking) surfaces.
    pub reflectors: Vec<Reflector>,
    /// Tags.
    pub tags: Vec<SimTag>,
    /// Fiducial markers.
    pub markers: Vec<SceneMarker>,
    /// Floor extent `[xmin, ymin, xmax, ymax]`, m.
    pub floor: [f64; 4],
    /// Objects on the fixtures, seen by the camera (pan-tilt scenes; empty
    /// elsewhere). Tags on them are also in `tags`.
    #[serde(default)]
    pub objects: Vec<SceneObject>,
    /// Inventory zones finer than the fixtures (e.g. the levels of a
    /// shelf unit), named as the tags' `fixture`; for the digital twin's
    /// inventory only (the radio and the map see fixtures and reflectors).
    /// Empty: the fixtures are the zones.
    #[serde(default)]
    pub zones: Vec<Fixture>,
}

impl Scene {
    /// The height of the floor: the lowest unbounded upward-facing
    /// reflector, 0 without one.
    pub fn floor_height(&self) -> f64 {
        let z = self
            .reflectors
            .iter()
            .filter(|r| r.half_extent.is_none() && is_up(&r.normal))
            .map(|r| r.origin[2])
            .fold(f64::INFINITY, f64::min);
        if z.is_finite() { z } else { 0.0 }
    }
}

/// Whether `n` points straight up.
pub(crate) fn is_up(n: &[f64; 3]) -> bool {
    let v = nalgebra::Vector3::from(*n);
    v.norm() > 0.0 && v.z / v.norm() > 1.0 - 1e-9
}

/// Which tags are in the field during a segment of the timeline.
#[derive(Clone, Debug, PartialEq)]
pub enum TagSet {
    /// Every tag of the scene.
    All,
    /// Only this one (calibration: one tag per grid cell at a time).
    One(usize),
}

/// When a segment ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SegmentEnd {
    /// After this much time, s.
    Duration(f64),
    /// After this many inventory rounds.
    Rounds(u32),
}

/// A stretch of the timeline with a fixed set of tags.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Tags present.
    pub tags: TagSet,
    /// When it ends.
    pub end: SegmentEnd,
}

/// How the device moves.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// Dense true poses `T_WD` (held at the ends outside their span).
    Path(Trajectory),
    /// A device that does not move.
    Static(Pose),
}

impl Motion {
    /// The true device pose at `t`.
    pub fn pose(&self, t: f64) -> Pose {
        match self {
            Motion::Static(p) => *p,
            Motion::Path(tr) => {
                let (t0, t1) = tr.span_s().unwrap_or((0.0, 0.0));
                let tc = t.clamp(t0, t1);
                tr.interpolate(tc).unwrap_or_else(|| tr.poses()[0])
            }
        }
    }
}

/// An antenna on a pan/tilt unit: scanned through the raster of
/// `config.pan_tilt`, its pose at a bearing `T_DA(pan, tilt)` with
/// `R_DA = Rz(pan) Ry(-tilt) R0` about its origin (docs/FORMATS.md).
#[derive(Clone, Debug, PartialEq)]
pub struct PanTiltAntenna {
    /// Reader port.
    pub port: u32,
    /// `T_DA` at pan = tilt = 0.
    pub device_from_antenna: Pose,
}

/// A complete scenario: world, device, motion, timeline and settings.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Preset name.
    pub name: String,
    /// One paragraph: what it is and which paper it reproduces.
    pub description: String,
    /// The world.
    pub scene: Scene,
    /// `T_DA` of the reader antenna (port 1) of the segments; unused by a
    /// scenario with pan/tilt antennas only.
    pub device_from_antenna: Pose,
    /// The camera, when the scenario has one (tracking, or the robot's head
    /// camera that takes the images of a scene with objects).
    pub camera: Option<Camera>,
    /// Device motion.
    pub motion: Motion,
    /// Timeline, with the port-1 antenna at `device_from_antenna`.
    pub segments: Vec<Segment>,
    /// Pan/tilt antennas, each scanned through `config.pan_tilt`'s raster
    /// after the segments, one after the other (empty: none).
    pub pan_tilt: Vec<PanTiltAntenna>,
    /// Physics and reader settings.
    pub config: SimConfig,
}

/// The pose of a device at `position` looking at `target`, with the device
/// frame x forward, y left, z up (REP 103), and no roll.
pub fn look_at(position: Point3<f64>, target: Point3<f64>) -> Pose {
    let fwd = (target - position)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    let up = Vector3::z();
    let left = up
        .cross(&fwd)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::y);
    let z = fwd.cross(&left);
    let rot = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[fwd, left, z]));
    Isometry3::from_parts(
        Translation3::from(position.coords),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// `T_DA` for an antenna whose boresight (+z of A) is the device's +x (and
/// whose x is the device's -z): the rotation `Ry(+90 deg)`, at `offset_m`.
pub fn forward_antenna(offset_m: [f64; 3]) -> Pose {
    Isometry3::from_parts(
        Translation3::new(offset_m[0], offset_m[1], offset_m[2]),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
    )
}
