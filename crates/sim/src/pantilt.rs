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

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use tagtwin_core::{Camera, DepthImage, Device, Pose, ReadLog, RgbImage};
use tagtwin_rf::{PatchPattern, Reflector};

use crate::config::SimConfig;
use crate::engine::{Dataset, SimError, simulate};
use crate::mapping::forward_camera;
use crate::noise;
use crate::render::{CameraImages, SceneGeometry, object_hit};
use crate::scene::{
    Fixture, Motion, ObjectRole, ObjectShape, PanTiltAntenna, Scenario, Scene, SceneObject, SimTag,
    forward_antenna,
};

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
    pub color: [u8; 3],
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
        color: [196, 32, 38],
    },
    Template {
        name: "blue-box",
        shape: ObjectShape::Box {
            size: [0.05, 0.09, 0.14],
        },
        color: [34, 76, 178],
    },
    Template {
        name: "orange-bottle",
        shape: ObjectShape::Cylinder {
            radius_m: 0.032,
            height_m: 0.2,
        },
        color: [240, 118, 28],
    },
    Template {
        name: "green-can",
        shape: ObjectShape::Cylinder {
            radius_m: 0.033,
            height_m: 0.12,
        },
        color: [44, 150, 64],
    },
    Template {
        name: "yellow-box",
        shape: ObjectShape::Box {
            size: [0.06, 0.14, 0.19],
        },
        color: [214, 214, 36],
    },
    Template {
        name: "purple-bottle",
        shape: ObjectShape::Cylinder {
            radius_m: 0.03,
            height_m: 0.18,
        },
        color: [120, 52, 152],
    },
];

/// Colours of clutter (kept away from the tagged colours of a scene by
/// [`similar_hue`]).
const CLUTTER_COLORS: [(&str, [u8; 3]); 9] = [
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

/// A support for objects: a fixture with a flat top.
fn support(name: &str, kind: &str, xy: [f64; 2], size: [f64; 3], yaw_rad: f64) -> Fixture {
    Fixture {
        name: name.into(),
        kind: kind.into(),
        center: [xy[0], xy[1], size[2] / 2.0],
        size,
        yaw_rad,
    }
}

/// A point on the top of `f` at `local` (its own x, y from its centre),
/// raised by `up_m`.
fn on_top(f: &Fixture, local: [f64; 2], up_m: f64) -> [f64; 3] {
    let (s, c) = f.yaw_rad.sin_cos();
    [
        f.center[0] + c * local[0] - s * local[1],
        f.center[1] + s * local[0] + c * local[1],
        f.center[2] + f.size[2] / 2.0 + up_m,
    ]
}

/// An object of `shape` standing on `f` at `local`.
fn standing(
    name: String,
    shape: ObjectShape,
    f: &Fixture,
    local: [f64; 2],
    yaw_rad: f64,
    color: [u8; 3],
    role: ObjectRole,
    epc: Option<String>,
) -> SceneObject {
    let mut o = SceneObject {
        name,
        shape,
        center: [0.0; 3],
        yaw_rad,
        color,
        epc,
        role,
    };
    o.center = on_top(f, local, o.half_height_m());
    o
}

/// The radio side of the room and the supports: the floor, a back wall
/// and a left wall (plasterboard), and each support's top (wood, or steel
/// for a cabinet, whose front is a steel panel too).
fn reflectors(fixtures: &[Fixture], back_x: f64, left_y: f64) -> Vec<Reflector> {
    let mut out = vec![Reflector::floor(0.0, -0.4)];
    for (name, origin, normal) in [
        ("back-wall", [back_x, 0.0, 1.5], [-1.0, 0.0, 0.0]),
        ("left-wall", [0.0, left_y, 1.5], [0.0, -1.0, 0.0]),
    ] {
        out.push(Reflector {
            name: name.into(),
            origin,
            normal,
            u: [0.0, 0.0, 1.0],
            half_extent: None,
            coefficient: -0.3,
            transmission_loss_db: 0.0,
        });
    }
    for f in fixtures {
        let metal = f.kind.contains("cabinet");
        let (coef, loss) = if metal { (-0.6, 15.0) } else { (-0.25, 2.0) };
        let (s, c) = f.yaw_rad.sin_cos();
        let top = f.center[2] + f.size[2] / 2.0;
        let half = [f.size[0] / 2.0, f.size[1] / 2.0];
        for (suffix, nz, l) in [("top", 1.0, loss), ("underside", -1.0, 0.0)] {
            out.push(Reflector {
                name: format!("{}-{suffix}", f.name),
                origin: [f.center[0], f.center[1], top],
                normal: [0.0, 0.0, nz],
                u: [c, s, 0.0],
                half_extent: Some(half),
                coefficient: coef,
                transmission_loss_db: l,
            });
        }
        if metal {
            // The face towards -x of the cabinet's own frame.
            out.push(Reflector {
                name: format!("{}-front", f.name),
                origin: [
                    f.center[0] - c * half[0],
                    f.center[1] - s * half[0],
                    f.center[2],
                ],
                normal: [-c, -s, 0.0],
                u: [-s, c, 0.0],
                half_extent: Some([half[1], f.size[2] / 2.0]),
                coefficient: coef,
                transmission_loss_db: loss,
            });
        }
    }
    out
}

/// The tag of `object`: on its surface where the horizontal line from the
/// camera position, turned by `turn_rad` about the object's axis, meets it,
/// `raise` (a fraction of the half height) above mid-height, its dipole
/// along the surface, horizontal turned by `tilt_rad` about the normal.
fn tag_on(
    object: &SceneObject,
    camera_w: &Point3<f64>,
    turn_rad: f64,
    raise: f64,
    tilt_rad: f64,
) -> SimTag {
    let c = Point3::from(object.center);
    let mut toward = camera_w - c;
    toward.z = 0.0;
    let toward = toward.try_normalize(1e-9).unwrap_or_else(|| -Vector3::x());
    let toward = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn_rad) * toward;
    let height = raise.clamp(-0.9, 0.9) * object.half_height_m();
    let start = c + Vector3::new(0.0, 0.0, height) + toward * 2.0;
    let (position, normal) = match object_hit(object, &start, &-toward, 0.0, 4.0) {
        Some(h) => (start - toward * h.t, h.normal),
        None => (c + toward * object.footprint_radius_m(), toward),
    };
    let tangent = Vector3::z()
        .cross(&normal)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::y);
    let up = normal.cross(&tangent);
    let axis = tangent * tilt_rad.cos() + up * tilt_rad.sin();
    // A millimetre off the surface.
    let p = position + normal * 1e-3;
    SimTag {
        epc: object.epc.clone().unwrap_or_default(),
        position: p.into(),
        axis: axis.into(),
        fixture: object.name.clone(),
    }
}

/// The camera's position in `W` for a robot at `world_from_device`.
fn camera_position(world_from_device: &Pose) -> Point3<f64> {
    world_from_device * Point3::from(robot_camera().device_from_camera.translation.vector)
}

/// Put a scene together: supports, objects (tagged ones get their tags),
/// walls, robot.
fn assemble(
    name: &str,
    description: &str,
    fixtures: Vec<Fixture>,
    objects: Vec<SceneObject>,
    tag_pose: &mut dyn FnMut(usize) -> (f64, f64, f64),
) -> Scenario {
    let robot = Isometry3::identity();
    let eye = camera_position(&robot);
    let tags = objects
        .iter()
        .enumerate()
        .filter(|(_, o)| o.epc.is_some())
        .map(|(i, o)| {
            let (turn, raise, tilt) = tag_pose(i);
            tag_on(o, &eye, turn, raise, tilt)
        })
        .collect();
    let (back_x, left_y) = (3.4, 2.5);
    let antennas = robot_antennas();
    Scenario {
        name: name.into(),
        description: description.into(),
        scene: Scene {
            reflectors: reflectors(&fixtures, back_x, left_y),
            fixtures,
            tags,
            markers: vec![],
            floor: [-1.5, -left_y, back_x, left_y],
            objects,
            zones: vec![],
        },
        device_from_antenna: antennas[0].device_from_antenna,
        camera: Some(robot_camera()),
        motion: Motion::Static(robot),
        segments: vec![],
        pan_tilt: antennas,
        config: pan_tilt_config(),
    }
}

/// Scenes of the paper's evaluation.
pub const PAPER_SCENES: usize = 2;
/// Placements per scene.
pub const PAPER_PLACEMENTS: usize = 3;

/// A tagged catalogue object standing on `f` at `local`.
fn tagged(index: usize, f: &Fixture, local: [f64; 2], yaw_rad: f64) -> SceneObject {
    let t = &CATALOGUE[index];
    standing(
        t.name.into(),
        t.shape,
        f,
        local,
        yaw_rad,
        t.color,
        ObjectRole::Tagged,
        Some(catalogue_epc(index)),
    )
}

fn cyl(radius_m: f64, height_m: f64) -> ObjectShape {
    ObjectShape::Cylinder { radius_m, height_m }
}

fn cub(x: f64, y: f64, z: f64) -> ObjectShape {
    ObjectShape::Box { size: [x, y, z] }
}

/// An untagged object of a fixed scene: name, shape, support index, place
/// on its top (its own x, y from its centre), yaw, colour, role.
type Untagged = (
    &'static str,
    ObjectShape,
    usize,
    [f64; 2],
    f64,
    [u8; 3],
    ObjectRole,
);

/// A fixed scene of the paper's evaluation.
struct Layout {
    fixtures: Vec<Fixture>,
    /// The three placement locations: support index and place on its top.
    locations: [(usize, [f64; 2]); 3],
    untagged: Vec<Untagged>,
}

/// The colour of clutter named `name`.
fn clutter_color(name: &str) -> [u8; 3] {
    CLUTTER_COLORS
        .iter()
        .find(|c| c.0 == name)
        .map_or([128, 128, 128], |c| c.1)
}

/// Scene 1: a kitchen table 1.75 m ahead; locations left, centre, right.
#[rustfmt::skip]
fn kitchen_table() -> Layout {
    let (d, c, col) = (ObjectRole::Distractor, ObjectRole::Clutter, clutter_color);
    Layout {
        fixtures: vec![support("table-1", "table", [1.75, 0.0], [0.8, 1.8, 0.74], 0.0)],
        locations: [(0, [-0.15, 0.55]), (0, [0.05, 0.0]), (0, [-0.1, -0.55])],
        untagged: vec![
            ("red-can", cyl(0.033, 0.12), 0, [0.2, 0.72], 0.0, [186, 30, 42], d),
            ("blue-cup", cyl(0.04, 0.09), 0, [0.22, -0.72], 0.0, [40, 82, 172], d),
            ("orange-box", cub(0.08, 0.12, 0.05), 0, [0.28, -0.2], 0.4, [236, 118, 36], d),
            ("white-mug", cyl(0.04, 0.1), 0, [0.25, 0.32], 0.0, col("white"), c),
            ("green-box", cub(0.1, 0.16, 0.06), 0, [0.22, 0.12], 0.3, col("dark-green"), c),
            ("grey-box", cub(0.2, 0.12, 0.1), 0, [0.28, -0.5], -0.2, col("grey"), c),
            ("black-case", cub(0.12, 0.2, 0.05), 0, [-0.25, 0.2], 0.1, col("black"), c),
            ("beige-jar", cyl(0.05, 0.15), 0, [-0.2, -0.3], 0.0, col("beige"), c),
        ],
    }
}

/// Scene 2: a desk ahead-left and a cabinet ahead-right; locations on the
/// desk's left and right, and on the cabinet beside an orange box.
#[rustfmt::skip]
fn desk_and_cabinet() -> Layout {
    let (d, c, col) = (ObjectRole::Distractor, ObjectRole::Clutter, clutter_color);
    Layout {
        fixtures: vec![
            support("desk-1", "desk", [1.5, 0.42], [0.7, 1.2, 0.72], 0.17),
            support("cabinet-1", "cabinet", [2.2, -0.65], [0.5, 0.9, 1.0], -0.17),
        ],
        locations: [(0, [-0.1, 0.25]), (0, [0.0, -0.3]), (1, [0.0, -0.18])],
        untagged: vec![
            ("orange-box", cub(0.07, 0.07, 0.12), 1, [0.02, 0.1], 0.3, [236, 122, 34], d),
            ("red-box", cub(0.12, 0.08, 0.05), 0, [0.2, 0.0], 0.2, [200, 40, 46], d),
            ("blue-folder", cub(0.22, 0.03, 0.28), 0, [0.25, -0.45], 0.0, [30, 70, 160], d),
            ("white-bottle", cyl(0.04, 0.25), 0, [0.2, 0.45], 0.0, col("white"), c),
            ("black-box", cub(0.2, 0.15, 0.08), 0, [0.22, -0.15], 0.1, col("black"), c),
            ("cyan-mug", cyl(0.04, 0.1), 1, [0.12, -0.36], 0.0, col("cyan"), c),
            ("beige-box", cub(0.12, 0.1, 0.07), 0, [-0.2, -0.05], 0.0, col("beige"), c),
            ("navy-can", cyl(0.035, 0.13), 1, [0.15, 0.32], 0.0, col("navy"), c),
        ],
    }
}

/// The paper's scene `scene` (0 or 1) with placement `placement` (0..3):
/// 0 is a kitchen table 1.75 m ahead with locations left, centre and
/// right; 1 is a desk ahead-left and a cabinet ahead-right, locations on
/// the desk's left and right and on the cabinet (upper right, beside an
/// orange distractor: the paper's one failure). `None` outside the range.
pub fn paper_scenario(scene: usize, placement: usize) -> Option<Scenario> {
    if scene >= PAPER_SCENES || placement >= PAPER_PLACEMENTS {
        return None;
    }
    let layout = if scene == 0 {
        kitchen_table()
    } else {
        desk_and_cabinet()
    };
    let fixtures = layout.fixtures;
    let locations = layout.locations;
    let mut objects: Vec<SceneObject> = layout
        .untagged
        .iter()
        .map(|&(name, shape, f, local, yaw, color, role)| {
            standing(
                name.into(),
                shape,
                &fixtures[f],
                local,
                yaw,
                color,
                role,
                None,
            )
        })
        .collect();
    let mut tagged_objects: Vec<SceneObject> = (0..3)
        .map(|k| {
            let (f, local) = locations[(k + placement) % 3];
            tagged(k, &fixtures[f], local, 0.0)
        })
        .collect();
    tagged_objects.append(&mut objects);
    let name = format!("paper-scene-{}-placement-{}", scene + 1, placement + 1);
    let description = format!(
        "{SUMMARY} The paper's scene {} with placement {} (of {PAPER_SCENES} x {PAPER_PLACEMENTS}).",
        scene + 1,
        placement + 1
    );
    Some(assemble(
        &name,
        &description,
        fixtures,
        tagged_objects,
        &mut |_| (0.0, 0.0, 0.0),
    ))
}

/// The preset `pan-tilt-scene`: the paper's scene 1, placement 1.
pub fn preset_scenario() -> Scenario {
    let mut sc = paper_scenario(0, 0).expect("scene 0, placement 0 exists");
    sc.name = PRESET.into();
    sc.description = SUMMARY.into();
    sc
}

/// Hue (degrees) and saturation of an RGB colour.
fn hue_saturation(c: [u8; 3]) -> (f64, f64) {
    let [r, g, b] = c.map(|v| f64::from(v) / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    if d <= 1e-9 {
        return (0.0, 0.0);
    }
    let h = if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    (h, d / max)
}

/// Whether two colours look alike to a hue histogram: both saturated
/// (> 0.35) and less than 20 degrees of hue apart (the catalogue's
/// closest pair, red and orange, is 27 degrees apart).
pub fn similar_hue(a: [u8; 3], b: [u8; 3]) -> bool {
    let ((ha, sa), (hb, sb)) = (hue_saturation(a), hue_saturation(b));
    let dh = (ha - hb).abs();
    sa > 0.35 && sb > 0.35 && dh.min(360.0 - dh) < 20.0
}

fn jitter_color<R: RngExt>(rng: &mut R, c: [u8; 3], by: f64) -> [u8; 3] {
    c.map(|v| {
        (f64::from(v) + rng.random_range(-by..by))
            .round()
            .clamp(0.0, 255.0) as u8
    })
}

/// Whether two yawed rectangles (centre, half sizes, yaw) come closer than
/// `gap_m`: separating axes of both.
fn rects_overlap(a: ([f64; 2], [f64; 2], f64), b: ([f64; 2], [f64; 2], f64), gap_m: f64) -> bool {
    let axes = |yaw: f64| {
        let (s, c) = yaw.sin_cos();
        [[c, s], [-s, c]]
    };
    let (aa, ab) = (axes(a.2), axes(b.2));
    let d = [b.0[0] - a.0[0], b.0[1] - a.0[1]];
    let dot = |u: [f64; 2], v: [f64; 2]| u[0] * v[0] + u[1] * v[1];
    for axis in aa.iter().chain(ab.iter()) {
        let ra = a.1[0] * dot(aa[0], *axis).abs() + a.1[1] * dot(aa[1], *axis).abs();
        let rb = b.1[0] * dot(ab[0], *axis).abs() + b.1[1] * dot(ab[1], *axis).abs();
        if dot(d, *axis).abs() > ra + rb + gap_m {
            return false;
        }
    }
    true
}

fn footprint(f: &Fixture) -> ([f64; 2], [f64; 2], f64) {
    (
        [f.center[0], f.center[1]],
        [f.size[0] / 2.0, f.size[1] / 2.0],
        f.yaw_rad,
    )
}

/// Whether `object` is seen from the camera at `eye`: the rays to its
/// centre and to the middle of its top half first meet it.
fn unhidden(geom: &SceneGeometry, objects: &[SceneObject], i: usize, eye: &Point3<f64>) -> bool {
    let o = &objects[i];
    let c = Point3::from(o.center);
    [0.0, 0.5].iter().all(|up| {
        let target = c + Vector3::new(0.0, 0.0, up * o.half_height_m());
        let d = target - eye;
        matches!(geom.cast(eye, &d, 1.0 + 1e-6), Some((Some(j), _)) if j == i)
    })
}

/// Whether the centre of `object` projects at least `margin_px` inside the
/// image of the robot's camera.
fn in_view(object: &SceneObject, margin_px: f64) -> bool {
    let cam = robot_camera();
    let p_c = cam.device_from_camera.inverse() * Point3::from(object.center);
    cam.project(&p_c).is_some_and(|px| {
        px.x >= margin_px
            && px.y >= margin_px
            && px.x <= f64::from(cam.width) - 1.0 - margin_px
            && px.y <= f64::from(cam.height) - 1.0 - margin_px
    })
}

/// A random support: a table, a desk or a cabinet at `dist_m` and
/// `azimuth_rad` from the robot, facing it within 15 degrees.
fn random_support<R: RngExt>(rng: &mut R, i: usize, dist_m: f64, azimuth_rad: f64) -> Fixture {
    let kind = ["table", "desk", "cabinet"][rng.random_range(0..3usize)];
    let size = match kind {
        "cabinet" => [
            rng.random_range(0.4..0.6),
            rng.random_range(0.7..1.1),
            rng.random_range(0.85..1.05),
        ],
        _ => [
            rng.random_range(0.6..0.8),
            rng.random_range(1.0..1.8),
            rng.random_range(0.68..0.78),
        ],
    };
    let yaw = azimuth_rad + rng.random_range(-15f64..15.0).to_radians();
    let xy = [dist_m * azimuth_rad.cos(), dist_m * azimuth_rad.sin()];
    support(&format!("{kind}-{}", i + 1), kind, xy, size, yaw)
}

/// A randomized pan-tilt scene from `seed` (see the module doc): the same
/// seed gives the same scene.
pub fn random_scenario(seed: u64, spread: Spread) -> Scenario {
    let mut rng = noise::rng(seed, &[0x9a7, 1]);
    let eye = camera_position(&Isometry3::identity());
    // Supports.
    let max_az = match spread {
        Spread::InView => 12f64,
        Spread::Wide => 70.0,
    }
    .to_radians();
    let (dist, az) = (
        rng.random_range(1.5..2.1),
        rng.random_range(-max_az..max_az),
    );
    let mut fixtures = vec![random_support(&mut rng, 0, dist, az)];
    if rng.random::<f64>() < 0.6 {
        for _ in 0..20 {
            let side: f64 = if rng.random::<bool>() { 1.0 } else { -1.0 };
            let az = match spread {
                Spread::InView => side * rng.random_range(18f64..30.0).to_radians(),
                Spread::Wide => rng.random_range(-max_az..max_az),
            };
            let dist = rng.random_range(1.3..2.6);
            let f = random_support(&mut rng, 1, dist, az);
            if !rects_overlap(footprint(&f), footprint(&fixtures[0]), 0.15) {
                fixtures.push(f);
                break;
            }
        }
    }
    // Which catalogue objects are tagged.
    let mut picks: Vec<usize> = (0..CATALOGUE.len()).collect();
    for i in 0..3 {
        let j = rng.random_range(i..picks.len());
        picks.swap(i, j);
    }
    picks.truncate(3);
    // What to place: tagged first, then distractors, then clutter.
    // Objects to place, their centres still to be set.
    let unplaced = |name: String, shape, color, role, epc| SceneObject {
        name,
        shape,
        center: [0.0; 3],
        yaw_rad: 0.0,
        color,
        epc,
        role,
    };
    let mut wanted: Vec<SceneObject> = Vec::new();
    for &k in &picks {
        let t = &CATALOGUE[k];
        let s = rng.random_range(0.9..1.1);
        let shape = match t.shape {
            ObjectShape::Box { size } => ObjectShape::Box {
                size: size.map(|v| v * s),
            },
            ObjectShape::Cylinder { radius_m, height_m } => cyl(radius_m * s, height_m * s),
        };
        let color = jitter_color(&mut rng, t.color, 4.0);
        wanted.push(unplaced(
            t.name.into(),
            shape,
            color,
            ObjectRole::Tagged,
            Some(catalogue_epc(k)),
        ));
    }
    let tagged_colors: Vec<[u8; 3]> = wanted.iter().map(|w| w.color).collect();
    let random_shape = |rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
        if rng.random::<bool>() {
            cyl(rng.random_range(0.025..0.055), rng.random_range(0.06..0.26))
        } else {
            cub(
                rng.random_range(0.04..0.2),
                rng.random_range(0.04..0.2),
                rng.random_range(0.03..0.25),
            )
        }
    };
    for &k in &picks {
        let n = match rng.random::<f64>() {
            x if x < 0.2 => 2,
            x if x < 0.7 => 1,
            _ => 0,
        };
        for j in 0..n {
            let shape = random_shape(&mut rng);
            let color = jitter_color(&mut rng, CATALOGUE[k].color, 14.0);
            let name = format!("{}-distractor-{}", CATALOGUE[k].name, j + 1);
            wanted.push(unplaced(name, shape, color, ObjectRole::Distractor, None));
        }
    }
    let palette: Vec<(&str, [u8; 3])> = CLUTTER_COLORS
        .iter()
        .copied()
        .filter(|(_, c)| !tagged_colors.iter().any(|t| similar_hue(*t, *c)))
        .collect();
    let n_clutter = rng.random_range(3..=7usize);
    for j in 0..n_clutter {
        let (cname, base) = palette[rng.random_range(0..palette.len())];
        let shape = random_shape(&mut rng);
        let jittered = jitter_color(&mut rng, base, 8.0);
        let color = if tagged_colors.iter().any(|t| similar_hue(*t, jittered)) {
            base
        } else {
            jittered
        };
        let name = format!("{cname}-clutter-{}", j + 1);
        wanted.push(unplaced(name, shape, color, ObjectRole::Clutter, None));
    }
    // Place them.
    let areas: Vec<f64> = fixtures.iter().map(|f| f.size[0] * f.size[1]).collect();
    let total: f64 = areas.iter().sum();
    let mut objects: Vec<SceneObject> = Vec::new();
    let scene_of = |fixtures: &[Fixture], objects: &[SceneObject]| Scene {
        fixtures: fixtures.to_vec(),
        reflectors: vec![],
        tags: vec![],
        markers: vec![],
        floor: [0.0; 4],
        objects: objects.to_vec(),
        zones: vec![],
    };
    for w in wanted {
        let tagged = w.role == ObjectRole::Tagged;
        for _attempt in 0..60 {
            let mut pick = rng.random::<f64>() * total;
            let mut fi = 0;
            while fi + 1 < fixtures.len() && pick > areas[fi] {
                pick -= areas[fi];
                fi += 1;
            }
            let f = &fixtures[fi];
            let r = w.footprint_radius_m();
            let (hx, hy) = (f.size[0] / 2.0 - r - 0.03, f.size[1] / 2.0 - r - 0.03);
            if hx <= 0.0 || hy <= 0.0 {
                continue;
            }
            let local = [rng.random_range(-hx..hx), rng.random_range(-hy..hy)];
            let yaw = f.yaw_rad + rng.random_range(-0.6..0.6);
            let o = standing(
                w.name.clone(),
                w.shape,
                f,
                local,
                yaw,
                w.color,
                w.role,
                w.epc.clone(),
            );
            let free = objects.iter().all(|p| {
                let d = (p.center[0] - o.center[0]).hypot(p.center[1] - o.center[1]);
                d > p.footprint_radius_m() + r + 0.03
            });
            if !free || (tagged && spread == Spread::InView && !in_view(&o, 40.0)) {
                continue;
            }
            let mut trial = objects.clone();
            trial.push(o);
            // No tagged object may be hidden (in view only).
            if spread == Spread::InView {
                let geom = SceneGeometry::new(&scene_of(&fixtures, &trial));
                let ok = trial
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| p.role == ObjectRole::Tagged)
                    .all(|(i, _)| unhidden(&geom, &trial, i, &eye));
                if !ok {
                    continue;
                }
            }
            objects = trial;
            break;
        }
    }
    let mut tag_rng = noise::rng(seed, &[0x9a7, 2]);
    let mut tag_pose = |_i: usize| {
        (
            tag_rng.random_range(-40f64..40.0).to_radians(),
            tag_rng.random_range(-0.4..0.4),
            tag_rng.random_range(-30f64..30.0).to_radians(),
        )
    };
    let spread_name = match spread {
        Spread::InView => "in view",
        Spread::Wide => "wide",
    };
    let description = format!(
        "{SUMMARY} A randomized scene (seed {seed}, {spread_name}): {} supports, {} objects.",
        fixtures.len(),
        objects.len()
    );
    // A tagged object that found no place (rare: 60 tries) is left out,
    // with its tag.
    assemble(
        &format!("random-{seed}"),
        &description,
        fixtures,
        objects,
        &mut tag_pose,
    )
}

/// The truth of one tagged object in a trial.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectTruth {
    /// Its tag's EPC, lower-case hex.
    pub epc: String,
    /// The object's name.
    pub name: String,
    /// Index into `Scene.objects` (and label `object + 1` in the images).
    pub object: usize,
    /// The object's centre in `W`, m.
    pub center_world: Point3<f64>,
    /// The object's centre in the camera frame `C` at the capture, m.
    pub center_camera: Point3<f64>,
    /// Where the centre projects in the image (`None` behind the camera;
    /// it may fall outside the image).
    pub center_pixel: Option<Point2<f64>>,
    /// Bounding box `[x0, y0, x1, y1]` (inclusive) of the pixels on which
    /// the object is the nearest surface; `None` when it is not seen.
    pub bounding_box: Option<[u32; 4]>,
    /// Number of those pixels.
    pub pixels: usize,
    /// The tag's position in `W`, m.
    pub tag_world: Point3<f64>,
    /// Direction from each antenna's origin to the tag in `D`, as
    /// `(port, azimuth_rad, elevation_rad)` with the pan/tilt convention
    /// (`(cos e cos a, cos e sin a, sin e)`): the bearing a perfect scan
    /// finds.
    pub bearings: Vec<(u32, f64, f64)>,
    /// Azimuth of the object's centre about the device's z axis (from the
    /// device origin), rad: what the robot turns to.
    pub azimuth_rad: f64,
}

/// One simulated trial: a scenario, what the robot recorded, and truth.
#[derive(Clone, Debug)]
pub struct Trial {
    /// Name, e.g. "paper-scene-2-placement-3" or "random-17".
    pub name: String,
    /// The simulation seed.
    pub seed: u64,
    /// What was simulated.
    pub scenario: Scenario,
    /// What was recorded: reads (with `pan_rad`, `tilt_rad`, port), device
    /// (both antennas), camera, images, tag truth, scene.
    pub dataset: Dataset,
    /// Truth of each tagged object, in the order of `Scene.objects`.
    pub objects: Vec<ObjectTruth>,
}

impl Trial {
    /// The reads of the scan.
    pub fn reads(&self) -> &ReadLog {
        &self.dataset.reads
    }

    /// The reader and its two antennas.
    pub fn device(&self) -> &Device {
        &self.dataset.device
    }

    /// The camera (intrinsics and `T_DC`).
    pub fn camera(&self) -> &Camera {
        self.scenario
            .camera
            .as_ref()
            .expect("pan-tilt trials have a camera")
    }

    /// The camera images, labels and object-database images.
    pub fn images(&self) -> &CameraImages {
        self.dataset
            .images
            .as_ref()
            .expect("pan-tilt trials render their images")
    }

    /// The colour image.
    pub fn rgb(&self) -> &RgbImage {
        &self.images().rgb
    }

    /// The registered depth image.
    pub fn depth(&self) -> &DepthImage {
        &self.images().depth
    }

    /// The robot's pose `T_WD` (it does not move).
    pub fn world_from_device(&self) -> Pose {
        self.scenario.motion.pose(0.0)
    }

    /// The database image of the object tagged `epc`.
    pub fn object_image(&self, epc: &str) -> Option<&RgbImage> {
        self.images().object_image(epc).map(|o| &o.image)
    }

    /// The truth of the object tagged `epc`.
    pub fn truth(&self, epc: &str) -> Option<&ObjectTruth> {
        self.objects
            .iter()
            .find(|o| o.epc.eq_ignore_ascii_case(epc))
    }

    /// Whether the point `p_world` lies on the object tagged `epc`: inside
    /// its shape grown by `margin_m` (the paper's success criterion, "the
    /// 3D point belongs to the desired object"; a depth-noise margin of a
    /// centimetre or two suits points from the depth image).
    pub fn on_object(&self, epc: &str, p_world: &Point3<f64>, margin_m: f64) -> bool {
        self.truth(epc)
            .is_some_and(|t| self.scenario.scene.objects[t.object].contains(p_world, margin_m))
    }

    /// The object (index into `Scene.objects`) whose shape grown by
    /// `margin_m` holds `p_world`, the nearest centre first when several
    /// do.
    pub fn object_at(&self, p_world: &Point3<f64>, margin_m: f64) -> Option<usize> {
        let objects = &self.scenario.scene.objects;
        (0..objects.len())
            .filter(|&i| objects[i].contains(p_world, margin_m))
            .min_by(|&a, &b| {
                let d = |i: usize| (Point3::from(objects[i].center) - p_world).norm();
                d(a).total_cmp(&d(b))
            })
    }
}

/// Simulate `scenario` with `seed` and gather the truth of its tagged
/// objects.
pub fn run_trial(scenario: Scenario, seed: u64) -> Result<Trial, SimError> {
    let dataset = simulate(&scenario, seed, &mut |_| {})?;
    let Some(images) = dataset.images.as_ref() else {
        return Err(SimError::Config(format!(
            "scenario '{}' renders no images: it needs a camera, objects and images.enabled",
            scenario.name
        )));
    };
    let Some(cam) = scenario.camera.as_ref() else {
        return Err(SimError::Config("a pan-tilt trial needs a camera".into()));
    };
    let world_from_device = scenario.motion.pose(images.time_s);
    let device_from_world = world_from_device.inverse();
    let camera_from_world = images.world_from_camera.inverse();
    let objects = scenario
        .scene
        .objects
        .iter()
        .enumerate()
        .filter_map(|(i, o)| {
            let epc = o.epc.as_ref()?.to_ascii_lowercase();
            let tag = scenario.scene.tags.iter().find(|t| t.epc == epc)?;
            let center_world = Point3::from(o.center);
            let center_camera = camera_from_world * center_world;
            let tag_world = Point3::from(tag.position);
            let tag_d = device_from_world * tag_world;
            let bearings = dataset
                .device
                .antennas
                .iter()
                .map(|a| {
                    let d = tag_d - Point3::from(a.device_from_antenna.translation.vector);
                    (a.port, d.y.atan2(d.x), d.z.atan2(d.x.hypot(d.y)))
                })
                .collect();
            let c_d = device_from_world * center_world;
            Some(ObjectTruth {
                epc,
                name: o.name.clone(),
                object: i,
                center_world,
                center_camera,
                center_pixel: cam.project(&center_camera),
                bounding_box: images.bounding_box(i),
                pixels: images.pixel_count(i),
                tag_world,
                bearings,
                azimuth_rad: c_d.y.atan2(c_d.x),
            })
        })
        .collect();
    Ok(Trial {
        name: scenario.name.clone(),
        seed,
        scenario,
        dataset,
        objects,
    })
}

/// The seed of the paper trial `(scene, placement)`.
pub fn paper_seed(scene: usize, placement: usize) -> u64 {
    1 + (PAPER_PLACEMENTS * scene + placement) as u64
}

/// The paper's evaluation: 2 scenes x 3 placements, 6 scans with 3 tagged
/// objects each, 18 object trials; deterministic (seed
/// [`paper_seed`]).
pub fn paper_trials() -> Vec<Trial> {
    let mut out = Vec::with_capacity(PAPER_SCENES * PAPER_PLACEMENTS);
    for scene in 0..PAPER_SCENES {
        for placement in 0..PAPER_PLACEMENTS {
            let sc = paper_scenario(scene, placement).expect("in range");
            out.push(
                run_trial(sc, paper_seed(scene, placement))
                    .expect("the paper scenes are valid scenarios"),
            );
        }
    }
    out
}

/// A randomized trial: [`random_scenario`] simulated with the same seed.
pub fn random_trial(seed: u64, spread: Spread) -> Trial {
    run_trial(random_scenario(seed, spread), seed).expect("random scenes are valid scenarios")
}
