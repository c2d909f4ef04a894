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
//! ([`ImageConfig::color_noise`] per channel); the depth, the hit's `z` in
//! `C` (the ray is scaled to unit depth), with the axial noise
//! [`ImageConfig::sigma_z`] truncated at 4 sigma, 0 outside the depth range;
//! and the label, `i + 1` for `Scene.objects[i]`, 0 for the background.
//! Noise is drawn per row from a stream keyed by (seed, view, row), so the
//! images do not depend on the thread count. Surfaces are culled per row by
//! their projected bounding boxes.
//!
//! ```
//! use tagtwin_sim::render::CylinderShape;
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
use crate::mapping::{BoxShape, ClippedPlane, RectShape, ShapeHit, truncated_normal};
use crate::noise;
use crate::scene::{ObjectShape, Scene, SceneObject};

/// Key stream of the colour noise.
const STREAM_COLOR: u64 = 0xc01;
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
const VOID_COLOR: [u8; 3] = [24, 24, 28];
/// The neutral background of object-database images (before noise).
pub const OBJECT_BACKGROUND: [u8; 3] = [200, 200, 200];
/// Horizontal field of view of the object-database camera, degrees.
const OBJECT_FOV_DEG: f64 = 30.0;
/// Share of the half field of view the object's bounding sphere fills.
const OBJECT_FILL: f64 = 0.7;

const FLOOR_COLOR: [u8; 3] = [128, 128, 126];
const WALL_COLOR: [u8; 3] = [226, 222, 212];
const WOOD_COLOR: [u8; 3] = [168, 124, 82];
const LAMINATE_COLOR: [u8; 3] = [208, 206, 198];
const CABINET_COLOR: [u8; 3] = [132, 146, 160];
const LEG_COLOR: [u8; 3] = [60, 60, 64];

/// An upright cylinder (axis along world z), closed by two caps.
#[derive(Clone, Debug, PartialEq)]
pub struct CylinderShape {
    center: Point3<f64>,
    radius: f64,
    half_height: f64,
}

impl CylinderShape {
    /// A cylinder of `radius_m` and `height_m` centred at `center` (mid-height
    /// on its axis).
    pub fn new(center: [f64; 3], radius_m: f64, height_m: f64) -> Self {
        CylinderShape {
            center: Point3::from(center),
            radius: radius_m.abs(),
            half_height: height_m.abs() / 2.0,
        }
    }

    /// The nearest crossing of the ray `origin + t dir`, `t_min < t < t_max`,
    /// with the side or a cap.
    pub fn intersect(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<ShapeHit> {
        let o = origin - self.center;
        let mut best: Option<ShapeHit> = None;
        let mut t_hi = t_max;
        // Side: |o_xy + t d_xy|^2 = r^2.
        let a = dir.x * dir.x + dir.y * dir.y;
        if a > 1e-300 {
            let b = o.x * dir.x + o.y * dir.y;
            let c = o.x * o.x + o.y * o.y - self.radius * self.radius;
            let disc = b * b - a * c;
            if disc >= 0.0 {
                let sq = disc.sqrt();
                for t in [(-b - sq) / a, (-b + sq) / a] {
                    if t > t_min && t < t_hi && (o.z + t * dir.z).abs() <= self.half_height {
                        let p = o + dir * t;
                        best = Some(ShapeHit {
                            t,
                            normal: Vector3::new(p.x, p.y, 0.0) / self.radius.max(1e-12),
                        });
                        t_hi = t;
                        break;
                    }
                }
            }
        }
        // Caps.
        if dir.z.abs() > 1e-300 {
            for s in [-1.0, 1.0] {
                let t = (s * self.half_height - o.z) / dir.z;
                if t > t_min && t < t_hi {
                    let p = o + dir * t;
                    if p.x * p.x + p.y * p.y <= self.radius * self.radius {
                        best = Some(ShapeHit {
                            t,
                            normal: Vector3::new(0.0, 0.0, s),
                        });
                        t_hi = t;
                    }
                }
            }
        }
        best
    }
}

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
        .form
        .intersect(origin, dir, t_min, t_max)
}

/// The geometry of a drawn surface.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Form {
    Box(BoxShape),
    Cylinder(CylinderShape),
    Rect(RectShape),
    Plane(ClippedPlane),
}

impl Form {
    /// The nearest crossing of the ray `origin + t dir`, `t_min < t < t_max`.
    pub(crate) fn intersect(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<ShapeHit> {
        match self {
            Form::Box(b) => b.intersect(origin, dir, t_min, t_max),
            Form::Cylinder(c) => c.intersect(origin, dir, t_min, t_max),
            Form::Rect(r) => r.intersect(origin, dir, t_min, t_max),
            Form::Plane(p) => p.intersect(origin, dir, t_min, t_max),
        }
    }
}

/// How a surface's colour varies over it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Pattern {
    Plain,
    /// A floor: tiles a few levels apart and a fine 2 cm variation.
    Checker {
        tile_m: f64,
    },
    /// Wood: stripes across `across` (a horizontal unit vector), wavy.
    Grain {
        across: [f64; 2],
    },
    /// A faint per-5 cm variation (paint, plaster).
    Speckle,
}

/// A surface to draw.
#[derive(Clone, Debug, PartialEq)]
struct Item {
    form: Form,
    color: [u8; 3],
    pattern: Pattern,
    /// `1 + index` of the scene object it belongs to, 0 for the background.
    label: u16,
    /// Axis-aligned bounds in `W`, for culling (`None`: unbounded).
    bounds: Option<([f64; 3], [f64; 3])>,
}

/// Axis-aligned bounds in `W` of a box turned by `yaw` about world z.
pub(crate) fn box_bounds(center: [f64; 3], size: [f64; 3], yaw: f64) -> ([f64; 3], [f64; 3]) {
    let (s, c) = yaw.sin_cos();
    let (hx, hy, hz) = (
        size[0].abs() / 2.0,
        size[1].abs() / 2.0,
        size[2].abs() / 2.0,
    );
    let ex = c.abs() * hx + s.abs() * hy;
    let ey = s.abs() * hx + c.abs() * hy;
    (
        [center[0] - ex, center[1] - ey, center[2] - hz],
        [center[0] + ex, center[1] + ey, center[2] + hz],
    )
}

fn box_item(center: [f64; 3], size: [f64; 3], yaw: f64, color: [u8; 3], pattern: Pattern) -> Item {
    Item {
        form: Form::Box(BoxShape::new(center, size, yaw, [false; 6])),
        color,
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
            ..box_item(o.center, size, o.yaw_rad, o.color, Pattern::Plain)
        },
        ObjectShape::Cylinder { radius_m, height_m } => {
            let (r, hh) = (radius_m.abs(), height_m.abs() / 2.0);
            let c = o.center;
            Item {
                form: Form::Cylinder(CylinderShape::new(c, radius_m, height_m)),
                color: o.color,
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

pub(crate) use crate::scene::is_up;

/// Everything drawn of a scene (see the module doc).
fn scene_items(scene: &Scene) -> Vec<Item> {
    let mut items = Vec::new();
    let floor_z = scene.floor_height();
    let [x0, y0, x1, y1] = scene.floor;
    if x1 > x0 && y1 > y0 {
        items.push(Item {
            form: Form::Rect(RectShape::new(
                [(x0 + x1) / 2.0, (y0 + y1) / 2.0, floor_z],
                [0.0, 0.0, 1.0],
                [1.0, 0.0, 0.0],
                [(x1 - x0) / 2.0, (y1 - y0) / 2.0],
            )),
            color: FLOOR_COLOR,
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
            form: Form::Plane(ClippedPlane::new(
                r.origin,
                r.normal,
                [x0, y0, floor_z],
                [x1, y1, floor_z + WALL_HEIGHT_M],
            )),
            color: WALL_COLOR,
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
            let (color, pattern) = if kind.contains("desk") {
                (LAMINATE_COLOR, Pattern::Speckle)
            } else {
                (WOOD_COLOR, wood)
            };
            let top_z = f.center[2] + f.size[2].abs() / 2.0;
            let bottom_z = f.center[2] - f.size[2].abs() / 2.0;
            items.push(box_item(
                [f.center[0], f.center[1], top_z - TABLE_TOP_M / 2.0],
                [f.size[0], f.size[1], TABLE_TOP_M],
                f.yaw_rad,
                color,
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
                    LEG_COLOR,
                    Pattern::Plain,
                ));
            }
        } else {
            let (color, pattern) = if kind.contains("cabinet") {
                (CABINET_COLOR, Pattern::Speckle)
            } else if kind.contains("shelf") {
                (WOOD_COLOR, wood)
            } else {
                ([150, 150, 150], Pattern::Plain)
            };
            items.push(box_item(f.center, f.size, f.yaw_rad, color, pattern));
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
        let forms = self
            .items
            .iter()
            .enumerate()
            .map(|(i, it)| (i, &it.form, 0.0));
        nearest_form(forms, origin, dir, 1e-9, t_max).map(|(h, i)| {
            let label = self.items[i].label;
            ((label > 0).then(|| usize::from(label) - 1), h.t)
        })
    }
}

/// `floor(x)` as an integer (saturating far out).
pub(crate) fn ifloor(x: f64) -> i64 {
    x.floor() as i64
}

/// A uniform in `[-0.5, 0.5)` per integer cell (up to three cell indices;
/// no allocation, it runs per pixel).
pub(crate) fn cell_noise(stream: u64, cells: &[i64]) -> f64 {
    let mut parts = [0u64; 3];
    let n = cells.len().min(parts.len());
    for (p, c) in parts.iter_mut().zip(cells) {
        *p = *c as u64;
    }
    noise::uniform(noise::key(stream, &parts[..n])) - 0.5
}

/// The nearest hit among `forms` of the ray `origin + t dir`,
/// `t_min < t < t_max`: the shared inner loop of the ray casters. Each form
/// comes with an index (handed back) and a lower bound on the `t` of any
/// hit on it; forms come in ascending order of that bound, and the search
/// ends at the first one whose bound is beyond the best hit so far (a bound
/// of 0 for all: every form is tried).
pub(crate) fn nearest_form<'a>(
    forms: impl IntoIterator<Item = (usize, &'a Form, f64)>,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    t_min: f64,
    t_max: f64,
) -> Option<(ShapeHit, usize)> {
    let mut best = None;
    let mut t_hi = t_max;
    for (i, form, t_lo) in forms {
        if t_lo >= t_hi {
            break;
        }
        if let Some(hit) = form.intersect(origin, dir, t_min, t_hi) {
            t_hi = hit.t;
            best = Some((hit, i));
        }
    }
    best
}

impl Pattern {
    /// The change of the base colour at `p`, 8-bit levels.
    pub(crate) fn delta(&self, p: &Point3<f64>) -> f64 {
        match *self {
            Pattern::Plain => 0.0,
            Pattern::Checker { tile_m } => {
                let tile = ifloor(p.x / tile_m) + ifloor(p.y / tile_m);
                let sign = if tile.rem_euclid(2) == 0 { 9.0 } else { -9.0 };
                sign + 12.0 * cell_noise(0x7e47, &[ifloor(p.x * 50.0), ifloor(p.y * 50.0)])
            }
            Pattern::Grain { across } => {
                let a = across[0] * p.x + across[1] * p.y;
                let along = -across[1] * p.x + across[0] * p.y;
                let phase = std::f64::consts::TAU * a / 0.011 + 2.5 * (7.0 * along).sin();
                9.0 * phase.sin() + 4.0 * cell_noise(0x600d, &[ifloor(a * 400.0)])
            }
            Pattern::Speckle => {
                6.0 * cell_noise(
                    0x5bec,
                    &[ifloor(p.x * 20.0), ifloor(p.y * 20.0), ifloor(p.z * 20.0)],
                )
            }
        }
    }
}

/// The ray through pixel coordinates `(u, v)` in `C`, scaled to unit depth:
/// the normalised coordinates, undistorted (fixed-point iteration, as
/// OpenCV's `undistortPoints`) when the camera has distortion.
pub fn pixel_ray(cam: &Camera, u: f64, v: f64) -> Vector3<f64> {
    let (xd, yd) = ((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy);
    if cam.distortion.iter().all(|k| *k == 0.0) {
        return Vector3::new(xd, yd, 1.0);
    }
    let (mut x, mut y) = (xd, yd);
    for _ in 0..20 {
        let (dx, dy) = cam.distort(x, y);
        x += xd - dx;
        y += yd - dy;
    }
    Vector3::new(x, y, 1.0)
}

/// What one render gives.
struct View {
    rgb: RgbImage,
    depth: DepthImage,
    labels: Vec<u16>,
}

/// Per-surface pixel rows and columns `[u0, v0, u1, v1]` its bounds project
/// to (the whole image when unbounded or reaching behind the camera).
fn screen_bounds(item: &Item, cam: &Camera, camera_from_world: &Pose) -> [f64; 4] {
    let all = [
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::INFINITY,
    ];
    let Some((lo, hi)) = item.bounds else {
        return all;
    };
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for k in 0..8 {
        let p = Point3::new(
            if k & 1 == 0 { lo[0] } else { hi[0] },
            if k & 2 == 0 { lo[1] } else { hi[1] },
            if k & 4 == 0 { lo[2] } else { hi[2] },
        );
        let pc = camera_from_world * p;
        if pc.z < 1e-3 {
            return all;
        }
        let Some(px) = cam.project(&pc) else {
            return all;
        };
        b = [
            b[0].min(px.x),
            b[1].min(px.y),
            b[2].max(px.x),
            b[3].max(px.y),
        ];
    }
    // A margin for distortion and rounding.
    [b[0] - 2.0, b[1] - 2.0, b[2] + 2.0, b[3] + 2.0]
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
        .map(|it| screen_bounds(it, cam, &camera_from_world))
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
            let mut crng = noise::rng(seed, &[STREAM_COLOR, view, u64::from(row)]);
            let mut drng = noise::rng(seed, &[STREAM_DEPTH, view, u64::from(row)]);
            let mut rgb = Vec::with_capacity(3 * w as usize);
            let mut depth = Vec::with_capacity(w as usize);
            let mut labels = Vec::with_capacity(w as usize);
            for col in 0..w {
                let u = f64::from(col);
                let ray_c = pixel_ray(cam, u, v);
                let dir = r_wc * ray_c;
                let forms = here
                    .iter()
                    .filter(|&&i| u >= bounds[i][0] && u <= bounds[i][2])
                    .map(|&i| (i, &items[i].form, 0.0));
                let best = nearest_form(forms, &origin, &dir, 1e-6, f64::INFINITY);
                let (base, d_mm, label) = match best {
                    None => (background.map(f64::from), 0u16, 0u16),
                    Some((hit, i)) => {
                        let it = &items[i];
                        let p = origin + dir * hit.t;
                        let n = if hit.normal.dot(&dir) > 0.0 {
                            -hit.normal
                        } else {
                            hit.normal
                        };
                        let shade = cfg.ambient + (1.0 - cfg.ambient) * n.dot(&light).max(0.0);
                        let delta = it.pattern.delta(&p);
                        let c = it.color.map(|c| (f64::from(c) + delta) * shade);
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
                    let nz = if cfg.color_noise > 0.0 {
                        let z: f64 = crng.sample(rand_distr::StandardNormal);
                        cfg.color_noise * z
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
        VOID_COLOR,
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
    fn cylinder_side_caps_and_misses() {
        let c = CylinderShape::new([0.0, 0.0, 0.0], 0.5, 2.0);
        // Through the side from -x.
        let h = c
            .intersect(&Point3::new(-3.0, 0.0, 0.2), &Vector3::x(), 0.0, 10.0)
            .unwrap();
        assert!((h.t - 2.5).abs() < 1e-12);
        assert!((h.normal - -Vector3::x()).norm() < 1e-12);
        // Down onto the top cap.
        let h = c
            .intersect(&Point3::new(0.1, 0.2, 5.0), &-Vector3::z(), 0.0, 10.0)
            .unwrap();
        assert!((h.t - 4.0).abs() < 1e-12 && h.normal == Vector3::z());
        // Above the top, passing by.
        assert!(
            c.intersect(&Point3::new(-3.0, 0.0, 1.2), &Vector3::x(), 0.0, 10.0)
                .is_none()
        );
        // From inside: the far wall.
        let h = c
            .intersect(&Point3::origin(), &Vector3::y(), 0.0, 10.0)
            .unwrap();
        assert!((h.t - 0.5).abs() < 1e-12);
        // t_max cuts it off.
        assert!(
            c.intersect(&Point3::new(-3.0, 0.0, 0.0), &Vector3::x(), 0.0, 2.0)
                .is_none()
        );
    }

    #[test]
    fn pixel_ray_inverts_projection_with_distortion() {
        let cam = Camera {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 510.0,
            cx: 319.5,
            cy: 239.5,
            distortion: [-0.2, 0.05, 0.001, -0.002, 0.0],
            device_from_camera: Pose::identity(),
            dictionary: None,
        };
        for (u, v) in [(10.0, 20.0), (319.5, 239.5), (600.0, 400.0)] {
            let r = pixel_ray(&cam, u, v);
            let p = cam.project(&Point3::from(r * 2.0)).unwrap();
            assert!(
                (p.x - u).abs() < 1e-6 && (p.y - v).abs() < 1e-6,
                "{p} vs {u} {v}"
            );
        }
    }

    #[test]
    fn camera_looking_at_is_opencv() {
        let t = camera_looking_at(Point3::origin(), Point3::new(1.0, 0.0, 0.0));
        // Optical z forward (+x), x right (-y), y down (-z).
        assert!((t.rotation * Vector3::z() - Vector3::x()).norm() < 1e-12);
        assert!((t.rotation * Vector3::x() + Vector3::y()).norm() < 1e-12);
        assert!((t.rotation * Vector3::y() + Vector3::z()).norm() < 1e-12);
    }
}
