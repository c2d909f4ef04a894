//! Camera images of a scene with objects, by ray casting: the colour image
//! and the registered depth image a robot's RGB-D camera takes (the RF
//! Vision scenes of Deyle et al., with a depth camera for their tilting
//! laser), the per-pixel object labels that are their truth, and the
//! tag-indexed object-database image of every tagged object.
//!
//! What is drawn: the floor (`Scene.floor` at the height of the floor
//! reflector, a 0.5 m grey checker with a fine 2 cm variation), the walls
//! (the other unbounded reflectors, clipped to the floor's extent and 3 m
//! high, off-white with a faint speckle), the fixtures by kind (a `table`
//! or `desk` is a 3 cm top over four legs, wood with a grain or white
//! laminate; anything else a solid box, a `cabinet` painted grey-blue, a
//! `shelf` wood) and the objects ([`SceneObject`]: boxes and upright
//! cylinders in their own colour). Bounded reflectors are RF-only (a
//! table's top is both) and are not drawn again.
//!
//! Each pixel `(i, j)` casts the ray through `(u, v) = (i, j)` (OpenCV's
//! convention: integer coordinates at pixel centres), undistorted through
//! the camera's model, from the camera at `T_WC = T_WD T_DC`. The nearest
//! hit gives the colour, shaded as `albedo (ambient + (1 - ambient)
//! max(0, n . l))` with the normal turned towards the camera, plus noise
//! ([`ImageConfig::colour_noise`] per channel); the depth, the hit's `z` in
//! `C` (the ray is scaled to unit depth), with the axial noise
//! [`ImageConfig::sigma_z`] truncated at 4 sigma, 0 outside the depth range;
//! and the label, `i + 1` for `Scene.objects[i]`, 0 for the background.
//! Noise is drawn per row from a stream keyed by (seed, view, row), so the
//! images do not depend on the thread count. Surfaces are culled per row by
//! their projected bounding boxes.
//!
//! ```
//! use tagtwin_sim::raycast::CylinderShape;
//! use nalgebra::{Point3, Vector3};
//! let c = CylinderShape::new([2.0, 0.0, 1.0], 0.1, 0.2);
//! let hit = c.intersect(&Point3::origin(), &Vector3::new(1.0, 0.0, 0.5), 0.0, 10.0).unwrap();
//! assert!((hit.t - 1.9).abs() < 1e-12 && (hit.normal + Vector3::x()).norm() < 1e-9);
//! ```

use nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use rayon::prelude::*;
use tagtwin_core::{Camera, DepthImage, Pose, RgbImage};

use crate::config::ImageConfig;
use crate::mapping::truncated_normal;
use crate::noise;
use crate::raycast::cull::pixel_rect;
use crate::raycast::{
    BoxShape, ClippedPlane, CylinderShape, RectShape, Shape, ShapeHit, box_bounds, pixel_ray, trace,
};
use crate::scene::{ObjectShape, Scene, SceneObject, is_up};
use crate::textures::Pattern;

/// Key stream of the colour noise.
const STREAM_COLOUR: u64 = 0xc01;
/// Key stream of the depth noise.
const STREAM_DEPTH: u64 = 0xde9;
/// The view id of the camera image (object images use 1 + object index).
const VIEW_CAMERA: u64 = 0;
/// Height of the walls drawn, m.
const WALL_HEIGHT_M: f64 = 3.0;
/// Thickness of a table's top, m.
const TABLE_TOP_M: f64 = 0.03;
/// Side of a table's square legs, m.
const TABLE_LEG_M: f64 = 0.04;
/// Colour of pixels that see nothing.
const VOID_COLOUR: [u8; 3] = [24, 24, 28];
/// The neutral background of object-database images (before noise).
pub const OBJECT_BACKGROUND: [u8; 3] = [200, 200, 200];
/// Horizontal field of view of the object-database camera, degrees.
const OBJECT_FOV_DEG: f64 = 30.0;
/// Share of the half field of view the object's bounding sphere fills.
const OBJECT_FILL: f64 = 0.7;

const FLOOR_COLOUR: [u8; 3] = [128, 128, 126];
const WALL_COLOUR: [u8; 3] = [226, 222, 212];
const WOOD_COLOUR: [u8; 3] = [168, 124, 82];
const LAMINATE_COLOUR: [u8; 3] = [208, 206, 198];
const CABINET_COLOUR: [u8; 3] = [132, 146, 160];
const LEG_COLOUR: [u8; 3] = [60, 60, 64];

/// Where the ray `origin + t dir`, `t_min < t < t_max`, first meets
/// `object`'s surface.
pub fn object_hit(
    object: &SceneObject,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    t_min: f64,
    t_max: f64,
) -> Option<ShapeHit> {
    object_item(object, 1)
        .shape
        .intersect(origin, dir, t_min, t_max)
}

/// A surface to draw.
#[derive(Clone, Debug, PartialEq)]
struct Item {
    shape: Shape,
    colour: [u8; 3],
    pattern: Pattern,
    /// `1 + index` of the scene object it belongs to, 0 for the background.
    label: u16,
    /// Axis-aligned bounds in `W`, for culling (`None`: unbounded).
    bounds: Option<([f64; 3], [f64; 3])>,
}

fn box_item(center: [f64; 3], size: [f64; 3], yaw: f64, colour: [u8; 3], pattern: Pattern) -> Item {
    Item {
        shape: Shape::Box(BoxShape::new(center, size, yaw, [false; 6])),
        colour,
        pattern,
        label: 0,
        bounds: Some(box_bounds(center, size, yaw)),
    }
}

/// The surfaces of an object.
fn object_item(o: &SceneObject, label: u16) -> Item {
    match o.shape {
        ObjectShape::Box { size } => Item {
            label,
            ..box_item(o.center, size, o.yaw_rad, o.colour, Pattern::Plain)
        },
        ObjectShape::Cylinder { radius_m, height_m } => {
            let (r, hh) = (radius_m.abs(), height_m.abs() / 2.0);
            let c = o.center;
            Item {
                shape: Shape::Cylinder(CylinderShape::new(c, radius_m, height_m)),
                colour: o.colour,
                pattern: Pattern::Plain,
                label,
                bounds: Some((
                    [c[0] - r, c[1] - r, c[2] - hh],
                    [c[0] + r, c[1] + r, c[2] + hh],
                )),
            }
        }
    }
}

/// Everything drawn of a scene (see the module doc).
fn scene_items(scene: &Scene) -> Vec<Item> {
    let mut items = Vec::new();
    let floor_z = scene.floor_height();
    let [x0, y0, x1, y1] = scene.floor;
    if x1 > x0 && y1 > y0 {
        items.push(Item {
            shape: Shape::Rect(RectShape::new(
                [(x0 + x1) / 2.0, (y0 + y1) / 2.0, floor_z],
                [0.0, 0.0, 1.0],
                [1.0, 0.0, 0.0],
                [(x1 - x0) / 2.0, (y1 - y0) / 2.0],
            )),
            colour: FLOOR_COLOUR,
            pattern: Pattern::Checker { tile_m: 0.5 },
            label: 0,
            bounds: None,
        });
    }
    for r in &scene.reflectors {
        if r.half_extent.is_some() || (is_up(&r.normal) && (r.origin[2] - floor_z).abs() < 1e-9) {
            continue;
        }
        items.push(Item {
            shape: Shape::Plane(ClippedPlane::new(
                r.origin,
                r.normal,
                [x0, y0, floor_z],
                [x1, y1, floor_z + WALL_HEIGHT_M],
            )),
            colour: WALL_COLOUR,
            pattern: Pattern::Speckle,
            label: 0,
            bounds: None,
        });
    }
    for f in &scene.fixtures {
        let kind = f.kind.to_ascii_lowercase();
        let (s, c) = f.yaw_rad.sin_cos();
        // The grain runs along the longer side.
        let across = if f.size[0].abs() >= f.size[1].abs() {
            [-s, c]
        } else {
            [c, s]
        };
        let wood = Pattern::Grain { across };
        if kind.contains("table") || kind.contains("desk") {
            let (colour, pattern) = if kind.contains("desk") {
                (LAMINATE_COLOUR, Pattern::Speckle)
            } else {
                (WOOD_COLOUR, wood)
            };
            let top_z = f.center[2] + f.size[2].abs() / 2.0;
            let bottom_z = f.center[2] - f.size[2].abs() / 2.0;
            items.push(box_item(
                [f.center[0], f.center[1], top_z - TABLE_TOP_M / 2.0],
                [f.size[0], f.size[1], TABLE_TOP_M],
                f.yaw_rad,
                colour,
                pattern,
            ));
            let leg_h = (top_z - TABLE_TOP_M - bottom_z).max(0.0);
            let (ix, iy) = (
                f.size[0].abs() / 2.0 - TABLE_LEG_M,
                f.size[1].abs() / 2.0 - TABLE_LEG_M,
            );
            for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
                let (lx, ly) = (sx * ix, sy * iy);
                items.push(box_item(
                    [
                        f.center[0] + c * lx - s * ly,
                        f.center[1] + s * lx + c * ly,
                        bottom_z + leg_h / 2.0,
                    ],
                    [TABLE_LEG_M, TABLE_LEG_M, leg_h],
                    f.yaw_rad,
                    LEG_COLOUR,
                    Pattern::Plain,
                ));
            }
        } else {
            let (colour, pattern) = if kind.contains("cabinet") {
                (CABINET_COLOUR, Pattern::Speckle)
            } else if kind.contains("shelf") {
                (WOOD_COLOUR, wood)
            } else {
                ([150, 150, 150], Pattern::Plain)
            };
            items.push(box_item(f.center, f.size, f.yaw_rad, colour, pattern));
        }
    }
    for (i, o) in scene.objects.iter().enumerate() {
        items.push(object_item(o, (i + 1).min(usize::from(u16::MAX)) as u16));
    }
    items
}

/// Everything the camera of a scene can see, for casting single rays
/// (visibility checks): the surfaces of [`camera_images`].
#[derive(Clone, Debug, PartialEq)]
pub struct SceneGeometry {
    items: Vec<Item>,
}

impl SceneGeometry {
    /// The drawn surfaces of `scene`.
    pub fn new(scene: &Scene) -> Self {
        SceneGeometry {
            items: scene_items(scene),
        }
    }

    /// The nearest hit of the ray `origin + t dir`, `0 < t < t_max`: the
    /// index of the scene object hit (`None` for the background) and `t`.
    pub fn cast(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_max: f64,
    ) -> Option<(Option<usize>, f64)> {
        trace::nearest(
            0..self.items.len(),
            |i| &self.items[i].shape,
            origin,
            dir,
            1e-9,
            t_max,
        )
        .map(|h| {
            let label = self.items[h.surface].label;
            ((label > 0).then(|| usize::from(label) - 1), h.t)
        })
    }
}

/// What one render gives.
struct View {
    rgb: RgbImage,
    depth: DepthImage,
    labels: Vec<u16>,
}

/// Render `items` with `cam` at `world_from_camera`; `background` where no
/// surface is hit.
fn render(
    items: &[Item],
    cam: &Camera,
    world_from_camera: &Pose,
    cfg: &ImageConfig,
    background: [u8; 3],
    seed: u64,
    view: u64,
) -> View {
    let (w, h) = (cam.width, cam.height);
    let camera_from_world = world_from_camera.inverse();
    let bounds: Vec<[f64; 4]> = items
        .iter()
        .map(|it| pixel_rect(it.bounds.as_ref(), cam, &camera_from_world))
        .collect();
    let origin = Point3::from(world_from_camera.translation.vector);
    let r_wc = *world_from_camera.rotation.to_rotation_matrix().matrix();
    let light = Vector3::from(cfg.light_direction)
        .try_normalize(1e-12)
        .unwrap_or_else(Vector3::z);
    let rows: Vec<(Vec<u8>, Vec<u16>, Vec<u16>)> = (0..h)
        .into_par_iter()
        .map(|row| {
            let v = f64::from(row);
            let here: Vec<usize> = (0..items.len())
                .filter(|&i| bounds[i][1] <= v && v <= bounds[i][3])
                .collect();
            let mut crng = noise::rng(seed, &[STREAM_COLOUR, view, u64::from(row)]);
            let mut drng = noise::rng(seed, &[STREAM_DEPTH, view, u64::from(row)]);
            let mut rgb = Vec::with_capacity(3 * w as usize);
            let mut depth = Vec::with_capacity(w as usize);
            let mut labels = Vec::with_capacity(w as usize);
            for col in 0..w {
                let u = f64::from(col);
                let ray_c = pixel_ray(cam, u, v);
                let dir = r_wc * ray_c;
                let candidates = here
                    .iter()
                    .copied()
                    .filter(|&i| u >= bounds[i][0] && u <= bounds[i][2]);
                let best = trace::nearest(
                    candidates,
                    |i| &items[i].shape,
                    &origin,
                    &dir,
                    1e-6,
                    f64::INFINITY,
                );
                let (base, d_mm, label) = match best {
                    None => (background.map(f64::from), 0u16, 0u16),
                    Some(hit) => {
                        let it = &items[hit.surface];
                        let p = origin + dir * hit.t;
                        let n = if hit.normal.dot(&dir) > 0.0 {
                            -hit.normal
                        } else {
                            hit.normal
                        };
                        let shade = cfg.ambient + (1.0 - cfg.ambient) * n.dot(&light).max(0.0);
                        let delta = it.pattern.delta(&p);
                        let c = it.colour.map(|c| (f64::from(c) + delta) * shade);
                        let z = hit.t;
                        let d = if z < cfg.min_depth_m || z > cfg.max_depth_m {
                            0
                        } else {
                            let sigma = cfg.sigma_z(z);
                            let zn = if sigma > 0.0 {
                                z + sigma * truncated_normal(&mut drng)
                            } else {
                                z
                            };
                            (zn * 1000.0).round().clamp(1.0, 65535.0) as u16
                        };
                        (c, d, it.label)
                    }
                };
                for ch in base {
                    let nz = if cfg.colour_noise > 0.0 {
                        let z: f64 = crng.sample(rand_distr::StandardNormal);
                        cfg.colour_noise * z
                    } else {
                        0.0
                    };
                    rgb.push((ch + nz).round().clamp(0.0, 255.0) as u8);
                }
                depth.push(d_mm);
                labels.push(label);
            }
            (rgb, depth, labels)
        })
        .collect();
    let mut rgb = RgbImage {
        width: w,
        height: h,
        data: Vec::with_capacity(3 * w as usize * h as usize),
    };
    let mut depth = DepthImage::empty(w, h);
    depth.data.clear();
    let mut labels = Vec::with_capacity(w as usize * h as usize);
    for (c, d, l) in rows {
        rgb.data.extend(c);
        depth.data.extend(d);
        labels.extend(l);
    }
    View { rgb, depth, labels }
}

/// The tag-indexed database image of one object.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectImage {
    /// EPC of the object's tag.
    pub epc: String,
    /// The object's name.
    pub name: String,
    /// Index into `Scene.objects`.
    pub object: usize,
    /// The object alone, centred, on [`OBJECT_BACKGROUND`].
    pub image: RgbImage,
}

/// The camera's images of a scene (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraImages {
    /// Capture time, s (the end of the scan).
    pub time_s: f64,
    /// `T_WC` at the capture.
    pub world_from_camera: Pose,
    /// Colour image.
    pub rgb: RgbImage,
    /// Registered depth image, mm along the optical axis, 0 = no return.
    pub depth: DepthImage,
    /// Per pixel (row-major, as the images): `i + 1` where the nearest
    /// surface is `Scene.objects[i]`, 0 where it is the background.
    pub labels: Vec<u16>,
    /// One database image per tagged object, in the order of
    /// `Scene.objects`.
    pub object_images: Vec<ObjectImage>,
}

impl CameraImages {
    /// The object seen at pixel `(x, y)` (an index into `Scene.objects`).
    pub fn object_at(&self, x: u32, y: u32) -> Option<usize> {
        if x >= self.rgb.width || y >= self.rgb.height {
            return None;
        }
        let l = self.labels[y as usize * self.rgb.width as usize + x as usize];
        (l > 0).then(|| usize::from(l) - 1)
    }

    /// Pixels on which object `object` is the nearest surface.
    pub fn pixel_count(&self, object: usize) -> usize {
        let want = object + 1;
        self.labels
            .iter()
            .filter(|l| usize::from(**l) == want)
            .count()
    }

    /// The bounding box `[x0, y0, x1, y1]` (inclusive) of the pixels of
    /// object `object`, `None` when it is not seen.
    pub fn bounding_box(&self, object: usize) -> Option<[u32; 4]> {
        let want = object + 1;
        let w = self.rgb.width as usize;
        let mut b: Option<[u32; 4]> = None;
        for (i, l) in self.labels.iter().enumerate() {
            if usize::from(*l) == want {
                let (x, y) = ((i % w) as u32, (i / w) as u32);
                b = Some(match b {
                    None => [x, y, x, y],
                    Some([x0, y0, x1, y1]) => [x0.min(x), y0.min(y), x1.max(x), y1.max(y)],
                });
            }
        }
        b
    }

    /// The database image of the object tagged `epc`.
    pub fn object_image(&self, epc: &str) -> Option<&ObjectImage> {
        self.object_images
            .iter()
            .find(|o| o.epc.eq_ignore_ascii_case(epc))
    }
}

/// `T_WC` of a camera at `eye` looking at `target` with no roll (optical
/// x right, y down, z forward; world +z up).
pub fn camera_looking_at(eye: Point3<f64>, target: Point3<f64>) -> Pose {
    let z = (target - eye)
        .try_normalize(1e-12)
        .unwrap_or_else(Vector3::x);
    let x = z
        .cross(&Vector3::z())
        .try_normalize(1e-12)
        .unwrap_or_else(Vector3::y);
    let y = z.cross(&x);
    Pose::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[x, y, z]),
        )),
    )
}

/// The database image of `object`: the object alone, centred, seen along
/// world +x from 20 degrees above, filling about 70 % of the frame, on the
/// neutral [`OBJECT_BACKGROUND`], lit and noised as the camera image.
pub fn object_image(object: &SceneObject, cfg: &ImageConfig, seed: u64, view: u64) -> RgbImage {
    let side = cfg.object_image_px;
    let half = side as f64 / 2.0;
    let f = half / (OBJECT_FOV_DEG.to_radians() / 2.0).tan();
    let cam = Camera {
        width: side,
        height: side,
        fx: f,
        fy: f,
        cx: half - 0.5,
        cy: half - 0.5,
        distortion: [0.0; 5],
        device_from_camera: Pose::identity(),
        dictionary: None,
    };
    let radius = object.footprint_radius_m().hypot(object.half_height_m());
    let dist = radius / (OBJECT_FILL * OBJECT_FOV_DEG.to_radians() / 2.0).tan();
    let el = 20f64.to_radians();
    let c = Point3::from(object.center);
    let eye = c + Vector3::new(-el.cos(), 0.0, el.sin()) * dist;
    let cfg = ImageConfig {
        min_depth_m: 0.0,
        max_depth_m: dist * 4.0,
        ..*cfg
    };
    let items = [object_item(object, 1)];
    render(
        &items,
        &cam,
        &camera_looking_at(eye, c),
        &cfg,
        OBJECT_BACKGROUND,
        seed,
        view,
    )
    .rgb
}

/// The camera images of `scene` from `camera` on a device at
/// `world_from_device`, taken at `time_s`, and the database image of every
/// tagged object.
pub fn camera_images(
    scene: &Scene,
    camera: &Camera,
    world_from_device: &Pose,
    time_s: f64,
    cfg: &ImageConfig,
    seed: u64,
) -> CameraImages {
    let world_from_camera = world_from_device * camera.device_from_camera;
    let items = scene_items(scene);
    let view = render(
        &items,
        camera,
        &world_from_camera,
        cfg,
        VOID_COLOUR,
        seed,
        VIEW_CAMERA,
    );
    let object_images = scene
        .objects
        .iter()
        .enumerate()
        .filter_map(|(i, o)| {
            o.epc.as_ref().map(|epc| ObjectImage {
                epc: epc.to_ascii_lowercase(),
                name: o.name.clone(),
                object: i,
                image: object_image(o, cfg, seed, 1 + i as u64),
            })
        })
        .collect();
    CameraImages {
        time_s,
        world_from_camera,
        rgb: view.rgb,
        depth: view.depth,
        labels: view.labels,
        object_images,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn camera_looking_at_is_opencv() {
        let t = camera_looking_at(Point3::origin(), Point3::new(1.0, 0.0, 0.0));
        // Optical z forward (+x), x right (-y), y down (-z).
        assert!((t.rotation * Vector3::z() - Vector3::x()).norm() < 1e-12);
        assert!((t.rotation * Vector3::x() + Vector3::y()).norm() < 1e-12);
        assert!((t.rotation * Vector3::y() + Vector3::z()).norm() < 1e-12);
    }
}
