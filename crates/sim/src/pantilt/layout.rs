//! Building blocks of the pan/tilt scenes: supports, objects standing on
//! them, the tags on the objects, the reflectors of the room, and the
//! scenario they make.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use tagtwin_core::Pose;
use tagtwin_rf::Reflector;

use super::{pan_tilt_config, robot_antennas, robot_camera};
use crate::render::object_hit;
use crate::scene::{
    Fixture, Motion, ObjectRole, ObjectShape, Scenario, Scene, SceneObject, SimTag,
};

/// A support for objects: a fixture with a flat top.
pub(super) fn support(
    name: &str,
    kind: &str,
    xy: [f64; 2],
    size: [f64; 3],
    yaw_rad: f64,
) -> Fixture {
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
pub(super) fn on_top(f: &Fixture, local: [f64; 2], up_m: f64) -> [f64; 3] {
    let (s, c) = f.yaw_rad.sin_cos();
    [
        f.center[0] + c * local[0] - s * local[1],
        f.center[1] + s * local[0] + c * local[1],
        f.center[2] + f.size[2] / 2.0 + up_m,
    ]
}

/// An object of `shape` standing on `f` at `local`.
pub(super) fn standing(
    name: String,
    shape: ObjectShape,
    f: &Fixture,
    local: [f64; 2],
    yaw_rad: f64,
    colour: [u8; 3],
    role: ObjectRole,
    epc: Option<String>,
) -> SceneObject {
    let mut o = SceneObject {
        name,
        shape,
        center: [0.0; 3],
        yaw_rad,
        colour,
        epc,
        role,
    };
    o.center = on_top(f, local, o.half_height_m());
    o
}

/// The radio side of the room and the supports: the floor, a back wall
/// and a left wall (plasterboard), and each support's top (wood, or steel
/// for a cabinet, whose front is a steel panel too).
pub(super) fn reflectors(fixtures: &[Fixture], back_x: f64, left_y: f64) -> Vec<Reflector> {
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
pub(super) fn tag_on(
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
pub(super) fn camera_position(world_from_device: &Pose) -> Point3<f64> {
    world_from_device * Point3::from(robot_camera().device_from_camera.translation.vector)
}

/// Put a scene together: supports, objects (tagged ones get their tags),
/// walls, robot.
pub(super) fn assemble(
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
