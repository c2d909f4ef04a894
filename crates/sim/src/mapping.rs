//! The 3D map of a scenario (`cloud.ply`): what a depth camera carried
//! along the true trajectory would build, as RTAB-Map does with an RGB-D
//! camera in Turner et al. (section II-B).
//!
//! The scene becomes [`Geometry`]: every fixture a box with its yaw
//! ([`BoxShape`], closed or with open fronts, [`FixtureShape`]), every
//! bounded reflector (shelf boards, back panels) a thin rectangle
//! ([`RectShape`]), the floor the rectangle `Scene.floor` at the height of
//! the floor reflector, and every other unbounded reflector (walls) its
//! plane clipped to the room: the floor's extent, from the floor up to
//! `wall_height_m` ([`ClippedPlane`]). At key frames along the true
//! trajectory ([`keyframe_times`]) a [`DepthCamera`] casts a grid of
//! pinhole rays; the nearest hit of each gets the axial depth noise of
//! [`MapConfig::sigma_z`] and goes to the world by explicit transforms,
//! `p_W = T_WD (T_DC p_C)` ([`camera_to_world`]; eq. 10 of Turner et al.,
//! `P_g = R P_c + T`, with `R, T` the camera's pose in the map). Hits are
//! averaged per voxel (integer sums, so the result does not depend on the
//! thread count) and the cloud is capped with
//! [`PointCloud::downsample_to`]. Culling keeps it cheap: per frame, then
//! per 8 x 8-pixel tile, only the surfaces whose bounding spheres reach
//! into that part of the view frustum are tested, nearest first, and a ray
//! stops at the first sphere beyond its best hit.
//!
//! Each surface has a colour: the floor grey with a 0.5 m checker and a
//! fine per-2 cm variation (texture for the viewer), fixtures by kind
//! (racks blue metal, shelves light wood, gondolas white metal), boards
//! wood, back panels steel, walls off-white; shaded by the incidence angle.
//!
//! ```
//! use tagtwin_sim::mapping::{self, MapConfig};
//! let sc = tagtwin_sim::preset("shelf-markers", 1).unwrap();
//! let cfg = MapConfig { columns: 40, rows: 30, ..MapConfig::default() };
//! let (cloud, stats) =
//!     mapping::build_map(&sc.scene, &sc.motion, sc.camera.as_ref(), 10.0, &cfg, 1);
//! assert!(stats.frames > 5 && cloud.len() > 1000);
//! ```

use nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use rayon::prelude::*;
use tagtwin_core::{Camera, PointCloud, Pose, frames};

pub use crate::config::{FixtureShape, MapConfig};
use crate::noise;
use crate::scene::is_up;
use crate::scene::{Motion, Scene};

/// Key stream of the depth-noise draws.
const STREAM: u64 = 0xde97;

/// Depth noise is truncated (redrawn) beyond this many sigmas.
const NOISE_TRUNCATION: f64 = 4.0;

/// Key frames per parallel work item.
const FRAMES_PER_CHUNK: usize = 8;

/// Side of the image tiles whose rays share a culled surface list, pixels.
const TILE_PX: u32 = 8;

/// Positions are summed in whole micrometres from the grid's corner (at
/// least; coarser for scenes over 4 km): exact, order-free sums.
const POSITION_QUANTUM_M: f64 = 1e-6;

/// Bits per axis of a packed voxel key.
const KEY_BITS: u32 = 21;

/// Tolerance of the clipping and bounds tests, m.
const EPS: f64 = 1e-9;

/// A box: centre, half sizes along its own axes, and its yaw about world z.
/// Faces are numbered `-x, +x, -y, +y, -z, +z` of the box frame.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxShape {
    center: Point3<f64>,
    half: [f64; 3],
    cos_yaw: f64,
    sin_yaw: f64,
    open: [bool; 6],
}

impl BoxShape {
    /// A box of `size` (along its own x, y, z) centred at `center`, turned
    /// by `yaw_rad` about world z, with the faces marked in `open` left out.
    pub fn new(center: [f64; 3], size: [f64; 3], yaw_rad: f64, open: [bool; 6]) -> Self {
        BoxShape {
            center: Point3::from(center),
            half: size.map(|s| s.abs() / 2.0),
            cos_yaw: yaw_rad.cos(),
            sin_yaw: yaw_rad.sin(),
            open,
        }
    }

    /// A world vector in the box frame.
    fn to_box(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.cos_yaw * v.x + self.sin_yaw * v.y,
            -self.sin_yaw * v.x + self.cos_yaw * v.y,
            v.z,
        )
    }

    /// A box-frame vector in the world.
    fn to_world(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.cos_yaw * v.x - self.sin_yaw * v.y,
            self.sin_yaw * v.x + self.cos_yaw * v.y,
            v.z,
        )
    }

    /// The nearest crossing of the ray `origin + t dir` with a closed face,
    /// `t_min < t < t_max`, by the slab method in the box frame: a ray that
    /// starts inside meets the face it leaves through.
    pub fn intersect(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<ShapeHit> {
        let o = self.to_box(&(origin - self.center));
        let d = self.to_box(dir);
        self.intersect_local(&o, &d, t_min, t_max)
    }

    fn intersect_local(
        &self,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<ShapeHit> {
        let (mut t_near, mut f_near) = (f64::NEG_INFINITY, usize::MAX);
        let (mut t_far, mut f_far) = (f64::INFINITY, usize::MAX);
        for a in 0..3 {
            let h = self.half[a];
            if d[a].abs() < 1e-300 {
                if o[a] < -h || o[a] > h {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / d[a];
            let (t_lo, t_hi) = ((-h - o[a]) * inv, (h - o[a]) * inv);
            let (tn, fnear, tf, ffar) = if t_lo <= t_hi {
                (t_lo, 2 * a, t_hi, 2 * a + 1)
            } else {
                (t_hi, 2 * a + 1, t_lo, 2 * a)
            };
            if tn > t_near {
                (t_near, f_near) = (tn, fnear);
            }
            if tf < t_far {
                (t_far, f_far) = (tf, ffar);
            }
        }
        if t_near > t_far {
            return None;
        }
        [(t_near, f_near), (t_far, f_far)]
            .into_iter()
            .find(|&(t, f)| f != usize::MAX && t > t_min && t < t_max && !self.open[f])
            .map(|(t, f)| {
                let mut n = Vector3::zeros();
                n[f / 2] = if f % 2 == 0 { -1.0 } else { 1.0 };
                ShapeHit {
                    t,
                    normal: self.to_world(&n),
                }
            })
    }

    /// The closed faces as rectangles.
    pub(crate) fn faces(&self) -> Vec<RectShape> {
        (0..6)
            .filter(|f| !self.open[*f])
            .map(|f| {
                let a = f / 2;
                let s = if f % 2 == 0 { -1.0 } else { 1.0 };
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                let mut n = Vector3::zeros();
                n[a] = s;
                let mut u = Vector3::zeros();
                u[b] = 1.0;
                let center = self.center + self.to_world(&(n * self.half[a]));
                RectShape::new(
                    center.into(),
                    self.to_world(&n).into(),
                    self.to_world(&u).into(),
                    [self.half[b], self.half[c]],
                )
            })
            .collect()
    }
}

/// A rectangle: centre, unit normal, unit in-plane axis `u` (`v = n x u`)
/// and half extents along `u` and `v`; seen from both sides.
#[derive(Clone, Debug, PartialEq)]
pub struct RectShape {
    center: Point3<f64>,
    normal: Vector3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
    half: [f64; 2],
}

impl RectShape {
    /// A rectangle; `normal` and `u` are normalised, `u` made orthogonal to
    /// `normal`.
    pub fn new(center: [f64; 3], normal: [f64; 3], u: [f64; 3], half: [f64; 2]) -> Self {
        let n = Vector3::from(normal)
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::z);
        let u0 = Vector3::from(u);
        let u = (u0 - n * n.dot(&u0))
            .try_normalize(1e-12)
            .unwrap_or_else(|| n.cross(&Vector3::x()).normalize());
        RectShape {
            center: Point3::from(center),
            normal: n,
            u,
            v: n.cross(&u),
            half: half.map(f64::abs),
        }
    }

    /// Where the ray `origin + t dir`, `t_min < t < t_max`, crosses the
    /// rectangle.
    pub fn intersect(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<ShapeHit> {
        let dn = dir.dot(&self.normal);
        if dn.abs() < 1e-300 {
            return None;
        }
        let t = (self.center - origin).dot(&self.normal) / dn;
        if !(t > t_min && t < t_max) {
            return None;
        }
        let q = origin + dir * t - self.center;
        (q.dot(&self.u).abs() <= self.half[0] + EPS && q.dot(&self.v).abs() <= self.half[1] + EPS)
            .then_some(ShapeHit {
                t,
                normal: self.normal,
            })
    }

    /// Its centre and unit normal.
    pub(crate) fn plane(&self) -> (Point3<f64>, Vector3<f64>) {
        (self.center, self.normal)
    }

    /// Axis-aligned bounds in `W`.
    pub(crate) fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let ext = self.u.abs() * self.half[0] + self.v.abs() * self.half[1];
        ((self.center - ext).into(), (self.center + ext).into())
    }

    /// Distance from `p` to the rectangle, m.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        let d = p - self.center;
        let (a, b) = (d.dot(&self.u), d.dot(&self.v));
        let q = self.center
            + self.u * a.clamp(-self.half[0], self.half[0])
            + self.v * b.clamp(-self.half[1], self.half[1]);
        (p - q).norm()
    }
}

/// A plane through `point` with unit `normal`, clipped to the axis-aligned
/// box `[lo, hi]` (a wall within the room).
#[derive(Clone, Debug, PartialEq)]
pub struct ClippedPlane {
    point: Point3<f64>,
    normal: Vector3<f64>,
    lo: Point3<f64>,
    hi: Point3<f64>,
}

impl ClippedPlane {
    /// The plane through `point` with `normal` (normalised), within
    /// `[lo, hi]`.
    pub fn new(point: [f64; 3], normal: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> Self {
        ClippedPlane {
            point: Point3::from(point),
            normal: Vector3::from(normal)
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::z),
            lo: Point3::from(lo),
            hi: Point3::from(hi),
        }
    }

    fn contains(&self, q: &Point3<f64>) -> bool {
        (0..3).all(|a| q[a] >= self.lo[a] - 1e-6 && q[a] <= self.hi[a] + 1e-6)
    }

    /// Where the ray crosses the plane inside the clip box.
    pub fn intersect(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<ShapeHit> {
        let dn = dir.dot(&self.normal);
        if dn.abs() < 1e-300 {
            return None;
        }
        let t = (self.point - origin).dot(&self.normal) / dn;
        if !(t > t_min && t < t_max) {
            return None;
        }
        self.contains(&(origin + dir * t)).then_some(ShapeHit {
            t,
            normal: self.normal,
        })
    }

    /// Distance from `p` to the plane when its foot is inside the clip box,
    /// infinity otherwise.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        let s = (p - self.point).dot(&self.normal);
        if self.contains(&(p - self.normal * s)) {
            s.abs()
        } else {
            f64::INFINITY
        }
    }
}

/// One of the shapes a depth camera sees.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A fixture.
    Box(BoxShape),
    /// A bounded panel or the floor.
    Rect(RectShape),
    /// A wall.
    Plane(ClippedPlane),
}

/// Where a ray meets a shape: the ray parameter and the surface normal
/// (either side).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeHit {
    /// Ray parameter: the hit is at `origin + t dir`.
    pub t: f64,
    /// Unit normal of the face hit, `W`.
    pub normal: Vector3<f64>,
}

impl Shape {
    /// The nearest crossing with `t_min < t < t_max`.
    pub fn intersect(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<ShapeHit> {
        match self {
            Shape::Box(b) => b.intersect(origin, dir, t_min, t_max),
            Shape::Rect(r) => r.intersect(origin, dir, t_min, t_max),
            Shape::Plane(p) => p.intersect(origin, dir, t_min, t_max),
        }
    }

    /// Distance from `p` to the shape's surface (a box's closed faces), m.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        match self {
            Shape::Box(b) => b
                .faces()
                .iter()
                .map(|f| f.distance(p))
                .fold(f64::INFINITY, f64::min),
            Shape::Rect(r) => r.distance(p),
            Shape::Plane(c) => c.distance(p),
        }
    }

    /// A sphere holding the shape: centre and radius.
    fn bounding_sphere(&self) -> (Point3<f64>, f64) {
        match self {
            Shape::Box(b) => (b.center, Vector3::from(b.half).norm()),
            Shape::Rect(r) => (r.center, (r.half[0].hypot(r.half[1]))),
            Shape::Plane(c) => (
                Point3::from((c.lo.coords + c.hi.coords) / 2.0),
                (c.hi - c.lo).norm() / 2.0,
            ),
        }
    }
}

/// How a surface's colour varies over it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Texture {
    /// One colour (shaded).
    Plain,
    /// A floor: a checker of `tile_m` squares, a few levels apart, and a
    /// finer per-2 cm variation.
    Checker {
        /// Side of a tile, m.
        tile_m: f64,
    },
}

/// A shape with a name and a colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    /// The fixture or reflector it comes from.
    pub name: String,
    /// Its geometry.
    pub shape: Shape,
    /// Base colour, RGB.
    pub color: [u8; 3],
    /// Colour variation.
    pub texture: Texture,
}

/// Where a ray meets the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the nearest hit.
    pub t: f64,
    /// Unit normal there, `W`.
    pub normal: Vector3<f64>,
    /// Index of the surface in [`Geometry::surfaces`].
    pub surface: usize,
}

/// A surface to test, with its bounding sphere seen from a ray origin.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    surface: usize,
    /// Distance from the origin to the sphere (negative inside), m.
    near: f64,
    /// Sphere centre relative to the origin.
    center: Vector3<f64>,
    radius: f64,
    /// A box (worth a sphere test before the slabs).
    is_box: bool,
}

/// Everything a depth camera can see in a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    surfaces: Vec<Surface>,
    spheres: Vec<(Point3<f64>, f64)>,
}

/// Base colour of a fixture by its kind.
fn fixture_color(kind: &str) -> [u8; 3] {
    let k = kind.to_ascii_lowercase();
    if k.contains("rack") {
        [70, 94, 138]
    } else if k.contains("shelf") {
        [176, 134, 90]
    } else if k.contains("gondola") {
        [188, 190, 196]
    } else {
        [150, 150, 150]
    }
}

const BOARD_COLOR: [u8; 3] = [160, 118, 76];
const PANEL_COLOR: [u8; 3] = [128, 134, 142];
const WALL_COLOR: [u8; 3] = [226, 222, 212];
const FLOOR_COLOR: [u8; 3] = [128, 128, 126];

impl Geometry {
    /// Geometry from surfaces.
    pub fn new(surfaces: Vec<Surface>) -> Self {
        let spheres = surfaces.iter().map(|s| s.shape.bounding_sphere()).collect();
        Geometry { surfaces, spheres }
    }

    /// The surfaces.
    pub fn surfaces(&self) -> &[Surface] {
        &self.surfaces
    }

    /// The scene as a depth camera sees it (see the module doc); panels
    /// that coincide (a board's upper and lower reflecting faces) become
    /// one surface.
    pub fn from_scene(scene: &Scene, cfg: &MapConfig) -> Self {
        let mut surfaces = Vec::new();
        for f in &scene.fixtures {
            let mut open = [false; 6];
            if cfg.fixtures == FixtureShape::OpenFront {
                // The faces across the shorter horizontal side.
                let a = if f.size[0].abs() < f.size[1].abs() {
                    0
                } else {
                    1
                };
                open[2 * a] = true;
                open[2 * a + 1] = true;
            }
            surfaces.push(Surface {
                name: f.name.clone(),
                shape: Shape::Box(BoxShape::new(f.center, f.size, f.yaw_rad, open)),
                color: fixture_color(&f.kind),
                texture: Texture::Plain,
            });
        }
        let floor_z = scene.floor_height();
        let [x0, y0, x1, y1] = scene.floor;
        let mut rects: Vec<RectShape> = Vec::new();
        for r in &scene.reflectors {
            match r.half_extent {
                Some(half) => {
                    let rect = RectShape::new(r.origin, r.normal, r.u, half);
                    let same = |o: &RectShape| {
                        (o.center - rect.center).norm() < 1e-9
                            && o.normal.dot(&rect.normal).abs() > 1.0 - 1e-12
                            && o.u.dot(&rect.u).abs() > 1.0 - 1e-12
                            && (o.half[0] - rect.half[0]).abs() < 1e-9
                            && (o.half[1] - rect.half[1]).abs() < 1e-9
                    };
                    if rects.iter().any(same) {
                        continue;
                    }
                    rects.push(rect.clone());
                    let color = if rect.normal.z.abs() > 0.9 {
                        BOARD_COLOR
                    } else {
                        PANEL_COLOR
                    };
                    surfaces.push(Surface {
                        name: r.name.clone(),
                        shape: Shape::Rect(rect),
                        color,
                        texture: Texture::Plain,
                    });
                }
                None if is_up(&r.normal) && (r.origin[2] - floor_z).abs() < 1e-9 => {}
                None => surfaces.push(Surface {
                    name: r.name.clone(),
                    shape: Shape::Plane(ClippedPlane::new(
                        r.origin,
                        r.normal,
                        [x0, y0, floor_z],
                        [x1, y1, floor_z + cfg.wall_height_m],
                    )),
                    color: WALL_COLOR,
                    texture: Texture::Plain,
                }),
            }
        }
        if x1 > x0 && y1 > y0 {
            surfaces.push(Surface {
                name: "floor".into(),
                shape: Shape::Rect(RectShape::new(
                    [(x0 + x1) / 2.0, (y0 + y1) / 2.0, floor_z],
                    [0.0, 0.0, 1.0],
                    [1.0, 0.0, 0.0],
                    [(x1 - x0) / 2.0, (y1 - y0) / 2.0],
                )),
                color: FLOOR_COLOR,
                texture: Texture::Checker { tile_m: 0.5 },
            });
        }
        Geometry::new(surfaces)
    }

    /// The nearest hit of the ray `origin + t dir`, `t_min < t < t_max`.
    pub fn cast(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<Hit> {
        let all = self.by_distance(origin, 0..self.surfaces.len());
        self.cast_among(&all, origin, dir, t_min, t_max)
    }

    /// Surfaces with the distance from `origin` to their bounding sphere
    /// (negative inside), nearest first.
    fn by_distance(
        &self,
        origin: &Point3<f64>,
        surfaces: impl Iterator<Item = usize>,
    ) -> Vec<Candidate> {
        let mut v: Vec<Candidate> = surfaces
            .map(|i| {
                let (c, r) = self.spheres[i];
                Candidate {
                    surface: i,
                    near: (c - origin).norm() - r,
                    center: c - origin,
                    radius: r,
                    is_box: matches!(self.surfaces[i].shape, Shape::Box(_)),
                }
            })
            .collect();
        v.sort_by(|a, b| a.near.total_cmp(&b.near).then(a.surface.cmp(&b.surface)));
        v
    }

    /// The nearest hit among candidates sorted by [`Self::by_distance`]
    /// from `origin`: a surface whose sphere is farther than the best hit
    /// so far ends the search, one whose sphere the ray misses is skipped.
    fn cast_among(
        &self,
        candidates: &[Candidate],
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut t_hi = t_max;
        // No square roots: with `d` the ray direction, `|c|` its sphere's
        // centre and `r` its radius, the sphere is beyond the best hit when
        // `near > t |d|`, and missed when its centre is farther than `r`
        // from the line, `|c|^2 |d|^2 - (c . d)^2 > r^2 |d|^2`.
        let len2 = dir.norm_squared();
        for c in candidates {
            if c.near > 0.0 && c.near * c.near > t_hi * t_hi * len2 {
                break;
            }
            if c.is_box && c.near > 0.0 {
                let along = c.center.dot(dir);
                if along < 0.0
                    || c.center.norm_squared() * len2 - along * along > c.radius * c.radius * len2
                {
                    continue;
                }
            }
            if let Some(h) = self.surfaces[c.surface]
                .shape
                .intersect(origin, dir, t_min, t_hi)
            {
                t_hi = h.t;
                best = Some(Hit {
                    t: h.t,
                    normal: h.normal,
                    surface: c.surface,
                });
            }
        }
        best
    }

    /// Distance from `p` to the nearest surface, m.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        self.surfaces
            .iter()
            .map(|s| s.shape.distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// An axis-aligned box holding every surface.
    fn bounds(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let mut lo = Point3::from([f64::INFINITY; 3]);
        let mut hi = Point3::from([f64::NEG_INFINITY; 3]);
        for (c, r) in &self.spheres {
            for a in 0..3 {
                lo[a] = lo[a].min(c[a] - r);
                hi[a] = hi[a].max(c[a] + r);
            }
        }
        lo.coords.iter().all(|v| v.is_finite()).then_some((lo, hi))
    }

    /// The colour of a hit at `p` seen along `dir`: the surface's colour,
    /// its texture, shaded by the incidence angle (`0.6 + 0.4 |cos|`).
    fn color(&self, hit: &Hit, p: &Point3<f64>, dir: &Vector3<f64>) -> [u8; 3] {
        let s = &self.surfaces[hit.surface];
        let cos = (dir.dot(&hit.normal) / dir.norm()).abs();
        let mut delta = 0.0;
        if let Texture::Checker { tile_m } = s.texture {
            let inv = 1.0 / tile_m;
            let tile = ifloor(p.x * inv) + ifloor(p.y * inv);
            delta += if tile.rem_euclid(2) == 0 { 9.0 } else { -9.0 };
            let cell = noise::key(
                0x7e47,
                &[ifloor(p.x * 50.0) as u64, ifloor(p.y * 50.0) as u64],
            );
            delta += 12.0 * (noise::uniform(cell) - 0.5);
        }
        let shade = 0.6 + 0.4 * cos;
        // The cast saturates at 0 and 255.
        s.color
            .map(|c| ((f64::from(c) + delta) * shade + 0.5) as u8)
    }
}

/// `floor(x)` as an integer without a libm call (saturating far out).
fn ifloor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x { i - 1 } else { i }
}

/// `T_DC` of a camera looking along the device's +x (its optical frame
/// x right, y down, z forward, in a device frame x forward, y left, z up),
/// at the device origin.
pub fn forward_camera() -> Pose {
    let r = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ));
    Pose::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// A camera-frame point in the world: `p_D = T_DC p_C`, then
/// `p_W = T_WD p_D`, each step eq. 10 of Turner et al.
/// ([`tagtwin_core::frames::to_global`]).
pub fn camera_to_world(
    world_from_device: &Pose,
    device_from_camera: &Pose,
    p_c: &Point3<f64>,
) -> Point3<f64> {
    let p_d = frames::to_global(device_from_camera, &p_c.coords);
    Point3::from(frames::to_global(world_from_device, &p_d))
}

/// A depth camera: a pinhole grid of rays and its mounting on the device.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthCamera {
    /// Rays across.
    pub columns: u32,
    /// Rays down.
    pub rows: u32,
    /// Focal length x, in ray-grid pixels.
    pub fx: f64,
    /// Focal length y, in ray-grid pixels.
    pub fy: f64,
    /// Principal point x, ray-grid pixels.
    pub cx: f64,
    /// Principal point y, ray-grid pixels.
    pub cy: f64,
    /// Nearest depth measured, m.
    pub min_depth_m: f64,
    /// Farthest depth kept, m.
    pub max_depth_m: f64,
    /// `T_DC`.
    pub device_from_camera: Pose,
}

impl DepthCamera {
    /// The grid and range of `cfg`, centred (`cx = columns / 2`, `fx`
    /// from the horizontal field of view), mounted at `device_from_camera`.
    pub fn new(cfg: &MapConfig, device_from_camera: Pose) -> Self {
        let (w, h) = (f64::from(cfg.columns), f64::from(cfg.rows));
        DepthCamera {
            columns: cfg.columns,
            rows: cfg.rows,
            fx: w / 2.0 / (cfg.hfov_deg.to_radians() / 2.0).tan(),
            fy: h / 2.0 / (cfg.vfov_deg.to_radians() / 2.0).tan(),
            cx: w / 2.0,
            cy: h / 2.0,
            min_depth_m: cfg.min_depth_m,
            max_depth_m: cfg.max_depth_m,
            device_from_camera,
        }
    }

    /// The ray through the centre of grid pixel `(col, row)` in `C`, scaled
    /// to unit depth: `((u - cx) / fx, (v - cy) / fy, 1)` with
    /// `u = col + 0.5`, `v = row + 0.5`.
    pub fn ray(&self, col: u32, row: u32) -> Vector3<f64> {
        Vector3::new(
            (f64::from(col) + 0.5 - self.cx) / self.fx,
            (f64::from(row) + 0.5 - self.cy) / self.fy,
            1.0,
        )
    }

    /// The four corner directions of the grid (its outer pixel edges), `C`.
    fn corners(&self) -> [Vector3<f64>; 4] {
        let (w, h) = (f64::from(self.columns), f64::from(self.rows));
        let c =
            |u: f64, v: f64| Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0);
        [c(0.0, 0.0), c(w, 0.0), c(w, h), c(0.0, h)]
    }
}

/// One depth measurement of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FramePoint {
    /// Grid column.
    pub col: u32,
    /// Grid row.
    pub row: u32,
    /// Measured depth (with noise), m.
    pub depth_m: f64,
    /// The point in `W`: `T_WD T_DC (depth_m ray)`.
    pub in_world: Point3<f64>,
    /// Its colour.
    pub color: [u8; 3],
    /// The surface hit.
    pub surface: usize,
}

/// Cast one frame: every grid ray from the camera at
/// `world_from_device T_DC`, its nearest hit within the depth range, the
/// depth with noise `cfg.sigma_z` drawn from `rng` (none when it is 0),
/// appended to `out` tile by tile (8 x 8 pixels, row-major within a
/// tile, tiles row-major).
pub fn cast_frame<R: rand::Rng>(
    geom: &Geometry,
    cam: &DepthCamera,
    world_from_device: &Pose,
    cfg: &MapConfig,
    rng: &mut R,
    out: &mut Vec<FramePoint>,
) {
    cast_frame_with(geom, cam, world_from_device, cfg, rng, |p| out.push(p));
}

/// [`cast_frame`] handing each point to `sink`.
fn cast_frame_with<R: rand::Rng>(
    geom: &Geometry,
    cam: &DepthCamera,
    world_from_device: &Pose,
    cfg: &MapConfig,
    rng: &mut R,
    mut sink: impl FnMut(FramePoint),
) {
    let world_from_camera = world_from_device * cam.device_from_camera;
    let origin = Point3::from(world_from_camera.translation.vector);
    let (w, h) = (f64::from(cam.columns), f64::from(cam.rows));
    let frame = visible(geom, cam, &world_from_camera, [0.0, 0.0, w, h], None);
    if frame.is_empty() {
        return;
    }
    // The transforms as matrices for the per-ray loop: the same chain as
    // `camera_to_world`, p_D = R_DC p_C + t_DC, p_W = R_WD p_D + t_WD.
    let matrix = |p: &Pose| {
        (
            *p.rotation.to_rotation_matrix().matrix(),
            p.translation.vector,
        )
    };
    let (r_dc, t_dc) = matrix(&cam.device_from_camera);
    let (r_wd, t_wd) = matrix(world_from_device);
    let r_wc = *world_from_camera.rotation.to_rotation_matrix().matrix();
    let mut tile = Vec::with_capacity(frame.len());
    for ty in (0..cam.rows).step_by(TILE_PX as usize) {
        for tx in (0..cam.columns).step_by(TILE_PX as usize) {
            let (tx1, ty1) = (
                (tx + TILE_PX).min(cam.columns),
                (ty + TILE_PX).min(cam.rows),
            );
            let bounds = [f64::from(tx), f64::from(ty), f64::from(tx1), f64::from(ty1)];
            tile.clear();
            tile.extend(visible(geom, cam, &world_from_camera, bounds, Some(&frame)));
            if tile.is_empty() {
                continue;
            }
            for row in ty..ty1 {
                for col in tx..tx1 {
                    let ray_c = cam.ray(col, row);
                    let dir = r_wc * ray_c;
                    // The ray is scaled to unit depth: its parameter is the
                    // depth.
                    let Some(hit) = geom.cast_among(&tile, &origin, &dir, EPS, cam.max_depth_m)
                    else {
                        continue;
                    };
                    if hit.t < cam.min_depth_m {
                        continue;
                    }
                    let sigma = cfg.sigma_z(hit.t);
                    let depth = if sigma > 0.0 {
                        hit.t + sigma * truncated_normal(rng)
                    } else {
                        hit.t
                    };
                    let p_c = ray_c * depth;
                    let p_d = r_dc * p_c + t_dc;
                    let in_world = Point3::from(r_wd * p_d + t_wd);
                    let on_surface = origin + dir * hit.t;
                    sink(FramePoint {
                        col,
                        row,
                        depth_m: depth,
                        in_world,
                        color: geom.color(&hit, &on_surface, &dir),
                        surface: hit.surface,
                    });
                }
            }
        }
    }
}

/// A standard normal draw truncated at [`NOISE_TRUNCATION`] sigma (shared
/// with the camera renderer).
pub(crate) fn truncated_normal<R: rand::Rng>(rng: &mut R) -> f64 {
    loop {
        let z: f64 = rng.sample(rand_distr::StandardNormal);
        if z.abs() <= NOISE_TRUNCATION {
            return z;
        }
    }
}

/// The surfaces that may be seen through the part `[u0, v0, u1, v1]`
/// (grid pixels) of the image of the camera at `world_from_camera`: their
/// bounding spheres reach within the farthest range and are not wholly
/// outside one of the side planes of that part's frustum or behind the
/// camera; nearest first. `among`: a superset already found (kept in
/// order), or every surface.
fn visible(
    geom: &Geometry,
    cam: &DepthCamera,
    world_from_camera: &Pose,
    [u0, v0, u1, v1]: [f64; 4],
    among: Option<&[Candidate]>,
) -> Vec<Candidate> {
    let corner = |u: f64, v: f64| Vector3::new((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
    let corners = [
        corner(u0, v0),
        corner(u1, v0),
        corner(u1, v1),
        corner(u0, v1),
    ];
    let reach = cam.max_depth_m * corners.iter().map(|c| c.norm()).fold(0.0, f64::max);
    let c = Point3::from(world_from_camera.translation.vector);
    let rot = world_from_camera.rotation;
    let fwd = rot * Vector3::z();
    // Inward normals of the side planes through the camera centre: on the
    // side of the part's central ray.
    let mid = rot * corner((u0 + u1) / 2.0, (v0 + v1) / 2.0);
    let planes: Vec<Vector3<f64>> = (0..4)
        .map(|i| {
            let (a, b) = (rot * corners[i], rot * corners[(i + 1) % 4]);
            let n = a.cross(&b);
            if n.dot(&mid) < 0.0 { -n } else { n }.normalize()
        })
        .collect();
    let keep = |d: &Vector3<f64>, r: f64| {
        d.norm() - r <= reach && d.dot(&fwd) >= -r && planes.iter().all(|n| n.dot(d) >= -r)
    };
    match among {
        Some(list) => list
            .iter()
            .filter(|k| keep(&k.center, k.radius))
            .copied()
            .collect(),
        None => {
            let seen = (0..geom.surfaces.len()).filter(|&i| {
                let (s, r) = geom.spheres[i];
                keep(&(s - c), r)
            });
            geom.by_distance(&c, seen)
        }
    }
}

/// The key frames along `motion` over `[0, end_s]`: the pose is checked
/// every `1 / sample_rate_hz`, and a frame is taken at the first check and
/// whenever the device has moved `keyframe_distance_m` or turned
/// `keyframe_angle_deg` since the last frame (a device that does not move
/// gives one frame).
pub fn keyframe_times(motion: &Motion, end_s: f64, cfg: &MapConfig) -> Vec<f64> {
    let end = if end_s.is_finite() {
        end_s.max(0.0)
    } else {
        0.0
    };
    let n = (end * cfg.sample_rate_hz).floor() as u64;
    let mut out = vec![0.0];
    let mut last = motion.pose(0.0);
    for k in 1..=n {
        let t = k as f64 / cfg.sample_rate_hz;
        let p = motion.pose(t);
        let moved = (p.translation.vector - last.translation.vector).norm();
        let turned = (last.rotation.inverse() * p.rotation).angle().to_degrees();
        if moved >= cfg.keyframe_distance_m || turned >= cfg.keyframe_angle_deg {
            out.push(t);
            last = p;
        }
    }
    out
}

/// What building the map did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MapStats {
    /// Key frames cast.
    pub frames: u64,
    /// Depth measurements (rays that hit within range).
    pub hits: u64,
    /// The voxel side of the final cap, when the cloud was above
    /// `max_points`.
    pub cap_voxel_m: Option<f64>,
}

/// One voxel's sums: position in grid quanta from the grid's corner,
/// colour, count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Acc {
    key: u64,
    sum: [u64; 3],
    rgb: [u32; 3],
    n: u32,
}

/// One depth point, compact for sorting: its voxel key, its position in
/// grid quanta from the grid's corner, its colour.
#[derive(Clone, Copy, Debug)]
struct Rec {
    key: u64,
    pos: [u32; 3],
    rgb: [u8; 3],
}

/// The packed voxel grid over the geometry's bounds: cubes of `1 / inv`
/// from the corner `lo` (below every point that can be cast), positions
/// kept in whole quanta of `quantum_m` from `lo` (exact integer sums, so
/// their order does not matter).
struct VoxelGrid {
    inv: f64,
    lo: [f64; 3],
    quantum_m: f64,
}

impl VoxelGrid {
    fn record(&self, p: &FramePoint) -> Rec {
        let mask = (1u64 << KEY_BITS) - 1;
        let rel = [0, 1, 2].map(|a| (p.in_world[a] - self.lo[a]).max(0.0));
        // Non-negative, so truncation is the floor (and the casts saturate).
        let k = rel.map(|r| ((r * self.inv) as u64).min(mask));
        Rec {
            key: (k[0] << (2 * KEY_BITS)) | (k[1] << KEY_BITS) | k[2],
            pos: rel.map(|r| (r / self.quantum_m + 0.5) as u32),
            rgb: p.color,
        }
    }

    /// Voxel sums of the records, sorted by key.
    fn collapse(recs: &mut [Rec]) -> Vec<Acc> {
        recs.sort_unstable_by_key(|r| r.key);
        let mut out: Vec<Acc> = Vec::with_capacity(recs.len() / 2);
        for r in recs.iter() {
            let a = Acc {
                key: r.key,
                sum: r.pos.map(u64::from),
                rgb: r.rgb.map(u32::from),
                n: 1,
            };
            match out.last_mut() {
                Some(last) if last.key == r.key => add(last, &a),
                _ => out.push(a),
            }
        }
        out
    }

    /// The mean position of a voxel, `W`.
    fn mean(&self, a: &Acc) -> [f32; 3] {
        let n = f64::from(a.n);
        [0, 1, 2].map(|k| (self.lo[k] + a.sum[k] as f64 / n * self.quantum_m) as f32)
    }
}

/// Sorted voxel lists merged like a binary counter: a new list is merged
/// with the top of the stack while that is no longer than it, so the sizes
/// down the stack at least double and every voxel is copied about
/// `log2(lists)` times. Emptied lists are kept as spare buffers.
#[derive(Default)]
struct VoxelStack {
    levels: Vec<Vec<Acc>>,
    spare: Vec<Vec<Acc>>,
}

impl VoxelStack {
    fn push(&mut self, mut v: Vec<Acc>) {
        while let Some(top) = self.levels.last() {
            if top.len() > v.len() {
                break;
            }
            let top = self.levels.pop().unwrap_or_default();
            v = self.merged(top, v);
        }
        self.levels.push(v);
    }

    fn finish(mut self) -> Vec<Acc> {
        let mut out = self.levels.pop().unwrap_or_default();
        while let Some(v) = self.levels.pop() {
            out = self.merged(v, out);
        }
        out
    }

    /// `a` and `b` merged into the roomiest spare buffer, summing equal
    /// keys; both become spares.
    fn merged(&mut self, a: Vec<Acc>, b: Vec<Acc>) -> Vec<Acc> {
        let roomiest = (0..self.spare.len()).max_by_key(|&i| self.spare[i].capacity());
        let mut out = roomiest.map_or_else(Vec::new, |i| self.spare.swap_remove(i));
        merge_into(&a, &b, &mut out);
        self.spare.extend([a, b]);
        if self.spare.len() > 3
            && let Some(k) = (0..self.spare.len()).min_by_key(|&k| self.spare[k].capacity())
        {
            self.spare.swap_remove(k);
        }
        out
    }
}

/// `a` and `b` (sorted by key) merged into `out`, summing equal keys.
fn merge_into(a: &[Acc], b: &[Acc], out: &mut Vec<Acc>) {
    out.clear();
    out.reserve(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        match a[i].key.cmp(&b[j].key) {
            std::cmp::Ordering::Less => {
                out.push(a[i]);
                i += 1;
            }
            std::cmp::Ordering::Greater => {
                out.push(b[j]);
                j += 1;
            }
            std::cmp::Ordering::Equal => {
                let mut s = a[i];
                add(&mut s, &b[j]);
                out.push(s);
                i += 1;
                j += 1;
            }
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
}

fn add(into: &mut Acc, a: &Acc) {
    for k in 0..3 {
        into.sum[k] += a.sum[k];
        into.rgb[k] += a.rgb[k];
    }
    into.n += a.n;
}

/// Build the map of a scenario: key frames along the true `motion` over
/// `[0, end_s]`, cast with the scenario's camera mounting (or
/// [`forward_camera`]), the depth noise drawn per frame from the stream
/// keyed by (seed, frame), averaged per voxel and capped at
/// `cfg.max_points`. The same seed gives the same cloud whatever the
/// number of threads.
pub fn build_map(
    scene: &Scene,
    motion: &Motion,
    camera: Option<&Camera>,
    end_s: f64,
    cfg: &MapConfig,
    seed: u64,
) -> (PointCloud, MapStats) {
    let geom = Geometry::from_scene(scene, cfg);
    let device_from_camera = camera.map_or_else(forward_camera, |c| c.device_from_camera);
    let cam = DepthCamera::new(cfg, device_from_camera);
    let times = keyframe_times(motion, end_s, cfg);
    let poses: Vec<(usize, Pose)> = times
        .iter()
        .enumerate()
        .map(|(i, &t)| (i, motion.pose(t)))
        .collect();
    let mut stats = MapStats {
        frames: poses.len() as u64,
        ..MapStats::default()
    };
    let Some((lo, hi)) = geom.bounds() else {
        return (PointCloud::default(), stats);
    };
    let cloud = if cfg.voxel_m > 0.0 {
        // Noise moves a point along its ray by at most the truncation
        // times sigma at the farthest depth, times the longest ray.
        let slant = cam.corners().iter().map(|c| c.norm()).fold(0.0, f64::max);
        let margin =
            NOISE_TRUNCATION * cfg.sigma_z(cfg.max_depth_m).max(cfg.sigma_z(0.0)) * slant + 0.01;
        let extent = (0..3)
            .map(|a| hi[a] - lo[a] + 2.0 * margin)
            .fold(0.0, f64::max);
        // Raised, if need be, so that the scene spans the packed key, and
        // the positions 32-bit quanta.
        let voxel = cfg.voxel_m.max(extent / ((1u64 << KEY_BITS) - 2) as f64);
        let grid = VoxelGrid {
            inv: 1.0 / voxel,
            lo: [0, 1, 2].map(|a| lo[a] - margin),
            quantum_m: POSITION_QUANTUM_M.max(extent / 4.0e9),
        };
        // Chunks of frames cast and summed per voxel in parallel; each
        // worker's run of chunks merged on a binary-counter stack, the runs
        // merged pairwise. Integer sums: the result does not depend on how
        // the work was split.
        let (voxels, hits) = poses
            .par_chunks(FRAMES_PER_CHUNK)
            .map_init(Vec::new, |recs, chunk| {
                recs.clear();
                for (i, pose) in chunk {
                    let mut rng = noise::rng(seed, &[STREAM, *i as u64]);
                    cast_frame_with(&geom, &cam, pose, cfg, &mut rng, |p| {
                        recs.push(grid.record(&p));
                    });
                }
                (VoxelGrid::collapse(recs), recs.len() as u64)
            })
            .fold(
                || (VoxelStack::default(), 0u64),
                |(mut stack, h), (part, n)| {
                    stack.push(part);
                    (stack, h + n)
                },
            )
            .map(|(stack, h)| (stack.finish(), h))
            .reduce(
                || (Vec::new(), 0),
                |(a, ha), (b, hb)| {
                    let mut out = Vec::new();
                    merge_into(&a, &b, &mut out);
                    (out, ha + hb)
                },
            );
        stats.hits = hits;
        PointCloud {
            points: voxels.iter().map(|v| grid.mean(v)).collect(),
            colors: Some(
                voxels
                    .iter()
                    .map(|v| v.rgb.map(|s| ((s + v.n / 2) / v.n) as u8))
                    .collect(),
            ),
        }
    } else {
        let frames: Vec<Vec<FramePoint>> = poses
            .par_iter()
            .map(|(i, pose)| {
                let mut buf = Vec::new();
                let mut rng = noise::rng(seed, &[STREAM, *i as u64]);
                cast_frame(&geom, &cam, pose, cfg, &mut rng, &mut buf);
                buf
            })
            .collect();
        stats.hits = frames.iter().map(|f| f.len() as u64).sum();
        let points = frames
            .iter()
            .flatten()
            .map(|p| {
                [
                    p.in_world.x as f32,
                    p.in_world.y as f32,
                    p.in_world.z as f32,
                ]
            })
            .collect();
        let colors = frames.iter().flatten().map(|p| p.color).collect();
        PointCloud {
            points,
            colors: Some(colors),
        }
    };
    if cfg.max_points > 0 && cloud.len() > cfg.max_points {
        let (capped, v) = cloud.downsample_to(cfg.max_points);
        stats.cap_voxel_m = v;
        return (capped, stats);
    }
    (cloud, stats)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::scene::Motion;
    use rayon::ThreadPoolBuilder;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, SQRT_2};

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn noise_free() -> MapConfig {
        MapConfig {
            noise_base_m: 0.0,
            noise_quadratic_per_m: 0.0,
            ..MapConfig::default()
        }
    }

    fn pose(t: [f64; 3], yaw: f64, pitch: f64) -> Pose {
        Pose::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(0.0, pitch, yaw),
        )
    }

    #[test]
    fn ray_box_hand_computed() {
        let x = Vector3::x();
        // x in [0, 2], y and z in [-1, 1].
        let b = BoxShape::new([1.0, 0.0, 0.0], [2.0, 2.0, 2.0], 0.0, [false; 6]);
        let h = b
            .intersect(&Point3::new(-1.0, 0.5, 0.0), &x, 0.0, 10.0)
            .unwrap();
        assert!(
            close(h.t, 1.0, 1e-12) && (h.normal + x).norm() < 1e-12,
            "{h:?}"
        );
        // The direction need not be unit: t scales.
        let h = b
            .intersect(&Point3::new(-1.0, 0.5, 0.0), &(2.0 * x), 0.0, 10.0)
            .unwrap();
        assert!(close(h.t, 0.5, 1e-12));
        // A miss beside it, a ray pointing away, and a hit beyond t_max.
        assert!(
            b.intersect(&Point3::new(-1.0, 1.5, 0.0), &x, 0.0, 10.0)
                .is_none()
        );
        assert!(
            b.intersect(&Point3::new(-1.0, 0.0, 0.0), &-x, 0.0, 10.0)
                .is_none()
        );
        assert!(
            b.intersect(&Point3::new(-1.0, 0.5, 0.0), &x, 0.0, 0.9)
                .is_none()
        );
        // Starting inside: the face it leaves through, y = 1 at t = 1.
        let h = b
            .intersect(&Point3::new(1.0, 0.0, 0.0), &Vector3::y(), 0.0, 10.0)
            .unwrap();
        assert!(close(h.t, 1.0, 1e-12) && (h.normal - Vector3::y()).norm() < 1e-12);
        // Oblique: from (-1, -1, 0.5) along (1, 0.5, 0): x = 0 at t = 1,
        // y = -0.5 there, inside.
        let h = b
            .intersect(
                &Point3::new(-1.0, -1.0, 0.5),
                &Vector3::new(1.0, 0.5, 0.0),
                0.0,
                10.0,
            )
            .unwrap();
        assert!(close(h.t, 1.0, 1e-12));
    }

    #[test]
    fn ray_yawed_box_hand_computed() {
        // 2 x 1 x 1 turned by 90 degrees: world x in [-0.5, 0.5], y in [-1, 1].
        let b = BoxShape::new([0.0, 0.0, 0.0], [2.0, 1.0, 1.0], FRAC_PI_2, [false; 6]);
        let h = b
            .intersect(&Point3::new(-3.0, 0.8, 0.0), &Vector3::x(), 0.0, 10.0)
            .unwrap();
        assert!(close(h.t, 2.5, 1e-12), "{h:?}");
        assert!((h.normal + Vector3::x()).norm() < 1e-12, "{h:?}");
        // Not turned, y = 0.8 is outside its half width 0.5.
        let b0 = BoxShape::new([0.0, 0.0, 0.0], [2.0, 1.0, 1.0], 0.0, [false; 6]);
        assert!(
            b0.intersect(&Point3::new(-3.0, 0.8, 0.0), &Vector3::x(), 0.0, 10.0)
                .is_none()
        );
        // A 2 m cube turned by 45 degrees is the diamond |x| + |y| <= sqrt 2;
        // the ray y = 0.2 along +x from x = -5 meets it at x = -(sqrt 2 - 0.2)
        // on the face with outward normal (-1, 1) / sqrt 2.
        let d = BoxShape::new([0.0, 0.0, 0.0], [2.0; 3], FRAC_PI_4, [false; 6]);
        let h = d
            .intersect(&Point3::new(-5.0, 0.2, 0.0), &Vector3::x(), 0.0, 10.0)
            .unwrap();
        assert!(close(h.t, 5.0 - SQRT_2 + 0.2, 1e-12), "{h:?}");
        assert!((h.normal - Vector3::new(-1.0, 1.0, 0.0) / SQRT_2).norm() < 1e-12);
        assert!(close(
            Shape::Box(d).distance(&Point3::new(-SQRT_2 + 0.2, 0.2, 0.0)),
            0.0,
            1e-12
        ));
    }

    #[test]
    fn open_fronts_are_seen_through() {
        // x in [0, 2]; the -y and +y faces open.
        let open = [false, false, true, true, false, false];
        let b = BoxShape::new([1.0, 0.0, 0.0], [2.0, 2.0, 2.0], 0.0, open);
        // Straight through both open faces: nothing.
        assert!(
            b.intersect(&Point3::new(1.0, -3.0, 0.0), &Vector3::y(), 0.0, 10.0)
                .is_none()
        );
        // In through the open front (y = -1 at t = 2, z = 0.6), out through
        // the top: z = 1 at t = 1 / 0.3.
        let h = b
            .intersect(
                &Point3::new(1.0, -3.0, 0.0),
                &Vector3::new(0.0, 1.0, 0.3),
                0.0,
                10.0,
            )
            .unwrap();
        assert!(close(h.t, 1.0 / 0.3, 1e-12) && (h.normal - Vector3::z()).norm() < 1e-12);
        // The closed end panel x = 0 still stops a ray.
        let h = b
            .intersect(&Point3::new(-1.0, 0.0, 0.0), &Vector3::x(), 0.0, 10.0)
            .unwrap();
        assert!(close(h.t, 1.0, 1e-12));
    }

    #[test]
    fn ray_rectangle_and_clipped_plane_hand_computed() {
        let r = RectShape::new(
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
            [0.5, 0.25],
        );
        let down = -Vector3::z();
        let h = r
            .intersect(&Point3::new(0.2, 0.1, 3.0), &down, 0.0, 10.0)
            .unwrap();
        assert!(close(h.t, 2.0, 1e-12));
        assert!(
            r.intersect(&Point3::new(0.6, 0.0, 3.0), &down, 0.0, 10.0)
                .is_none()
        );
        assert!(
            r.intersect(&Point3::new(0.0, 0.3, 3.0), &down, 0.0, 10.0)
                .is_none()
        );
        // Oblique from (-1, 0, 2) along (1, 0, -1): z = 1 at t = 1, x = 0.
        let h = r
            .intersect(
                &Point3::new(-1.0, 0.0, 2.0),
                &Vector3::new(1.0, 0.0, -1.0),
                0.0,
                10.0,
            )
            .unwrap();
        assert!(close(h.t, 1.0, 1e-12));
        // From below (both sides are seen), parallel, and behind.
        assert!(
            r.intersect(&Point3::new(0.0, 0.0, 0.0), &Vector3::z(), 0.0, 10.0)
                .is_some()
        );
        assert!(
            r.intersect(&Point3::new(0.0, 0.0, 2.0), &Vector3::x(), 0.0, 10.0)
                .is_none()
        );
        assert!(
            r.intersect(&Point3::new(0.0, 0.0, 0.0), &down, 0.0, 10.0)
                .is_none()
        );
        assert!(close(r.distance(&Point3::new(1.5, 0.0, 1.0)), 1.0, 1e-12));
        // A vertical panel: y = 2, x in [-1, 1], z in [0, 2].
        let w = RectShape::new(
            [0.0, 2.0, 1.0],
            [0.0, -1.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0],
        );
        let h = w
            .intersect(
                &Point3::new(0.0, 0.0, 0.0),
                &Vector3::new(0.0, 1.0, 0.25),
                0.0,
                10.0,
            )
            .unwrap();
        assert!(close(h.t, 2.0, 1e-12));
        // A wall x = 5 within a room 3 m high.
        let c = ClippedPlane::new(
            [5.0, 0.0, 1.5],
            [-1.0, 0.0, 0.0],
            [-5.0, -5.0, 0.0],
            [5.0, 5.0, 3.0],
        );
        let o = Point3::new(0.0, 0.0, 1.0);
        assert!(close(
            c.intersect(&o, &Vector3::x(), 0.0, 10.0).unwrap().t,
            5.0,
            1e-12
        ));
        // z = 3.5 at x = 5: above the wall.
        assert!(
            c.intersect(&o, &Vector3::new(1.0, 0.0, 0.5), 0.0, 10.0)
                .is_none()
        );
    }

    #[test]
    fn transform_chain_hand_computed() {
        // T_WD: at (1, 2, 3), turned 90 degrees about z. T_DC: the optical
        // frame looking along the device's x, 0.1 forward and 0.2 up.
        let world_from_device = pose([1.0, 2.0, 3.0], FRAC_PI_2, 0.0);
        let mut device_from_camera = forward_camera();
        device_from_camera.translation = Translation3::new(0.1, 0.0, 0.2);
        // p_C = (0.5, -0.2, 2): p_D = (z, -x, -y) + t_DC = (2.1, -0.5, 0.4);
        // p_W = Rz(90) p_D + t_WD = (0.5, 2.1, 0.4) + (1, 2, 3).
        let p = camera_to_world(
            &world_from_device,
            &device_from_camera,
            &Point3::new(0.5, -0.2, 2.0),
        );
        assert!((p - Point3::new(1.5, 4.1, 3.4)).norm() < 1e-12, "{p}");
    }

    /// A wall facing -x at x = `x_m`, 40 m wide and high.
    fn wall(x_m: f64) -> Geometry {
        Geometry::new(vec![Surface {
            name: "wall".into(),
            shape: Shape::Rect(RectShape::new(
                [x_m, 0.0, 1.0],
                [-1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [20.0, 20.0],
            )),
            color: WALL_COLOR,
            texture: Texture::Plain,
        }])
    }

    #[test]
    fn camera_facing_a_wall_noise_free() {
        let cfg = noise_free();
        let cam = DepthCamera::new(&cfg, forward_camera());
        let device = pose([0.0, 0.0, 1.0], 0.0, 0.0);
        let mut pts = Vec::new();
        let mut rng = noise::rng(1, &[1]);
        cast_frame(&wall(3.0), &cam, &device, &cfg, &mut rng, &mut pts);
        // Every ray of the 87 x 58 degree field reaches the wall at depth 3.
        assert_eq!(pts.len(), (cfg.columns * cfg.rows) as usize);
        let fx = 80.0 / (87f64.to_radians() / 2.0).tan();
        let fy = 60.0 / (58f64.to_radians() / 2.0).tan();
        for p in &pts {
            assert!(close(p.depth_m, 3.0, 1e-9) && close(p.in_world.x, 3.0, 1e-9));
            // Pixel (c, r) looks at (3, -3 (c + 0.5 - 80) / fx, 1 - 3 (r + 0.5 - 60) / fy):
            // image right is the device's -y, image down its -z.
            let xc = (f64::from(p.col) + 0.5 - 80.0) / fx;
            let yc = (f64::from(p.row) + 0.5 - 60.0) / fy;
            assert!(close(p.in_world.y, -3.0 * xc, 1e-9), "{p:?}");
            assert!(close(p.in_world.z, 1.0 - 3.0 * yc, 1e-9), "{p:?}");
        }
        // The corner pixel is 43.5 degrees less half a pixel to the left.
        let corner = pts.iter().find(|p| p.col == 0 && p.row == 0).unwrap();
        let half_px = 79.5 / 80.0 * (87f64.to_radians() / 2.0).tan();
        assert!(close(corner.in_world.y, 3.0 * half_px, 1e-9));
    }

    #[test]
    fn turned_and_offset_camera_points_are_on_the_wall_along_their_pixels() {
        // Turned by 20 degrees, the far corner of the field is at 7 m.
        let cfg = MapConfig {
            max_depth_m: 10.0,
            ..noise_free()
        };
        let mut device_from_camera = forward_camera();
        device_from_camera.translation = Translation3::new(0.05, 0.02, -0.03);
        let cam = DepthCamera::new(&cfg, device_from_camera);
        let device = pose([0.5, -0.3, 1.2], 0.35, -0.2);
        let mut pts = Vec::new();
        let mut rng = noise::rng(1, &[2]);
        cast_frame(&wall(3.5), &cam, &device, &cfg, &mut rng, &mut pts);
        assert_eq!(pts.len(), (cfg.columns * cfg.rows) as usize);
        let camera_from_world = (device * device_from_camera).inverse();
        for p in &pts {
            assert!(close(p.in_world.x, 3.5, 1e-9), "{p:?}");
            // The explicit chain, and back: p_C along the pixel's ray.
            let ray = cam.ray(p.col, p.row);
            let chain =
                camera_to_world(&device, &device_from_camera, &Point3::from(ray * p.depth_m));
            assert!((chain - p.in_world).norm() < 1e-9);
            let p_c = camera_from_world * p.in_world;
            assert!((p_c.coords / p_c.z - ray).norm() < 1e-9 && close(p_c.z, p.depth_m, 1e-9));
        }
    }

    #[test]
    fn depth_noise_matches_sigma_z() {
        let cfg = MapConfig::default();
        let cam = DepthCamera::new(&cfg, forward_camera());
        let device = pose([0.0, 0.0, 1.0], 0.0, 0.0);
        let z = 2.5;
        let mut res = Vec::new();
        for frame in 0..3 {
            let mut pts = Vec::new();
            let mut rng = noise::rng(7, &[STREAM, frame]);
            cast_frame(&wall(z), &cam, &device, &cfg, &mut rng, &mut pts);
            res.extend(pts.iter().map(|p| p.depth_m - z));
            // The noise is along the ray: the point stays on its pixel's ray.
            for p in &pts {
                let ray = cam.ray(p.col, p.row);
                let want =
                    camera_to_world(&device, &forward_camera(), &Point3::from(ray * p.depth_m));
                assert!((want - p.in_world).norm() < 1e-9);
            }
        }
        let n = res.len() as f64;
        let mean = res.iter().sum::<f64>() / n;
        let sd = (res.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        // 0.0012 + 0.0019 (2.5 - 0.4)^2 = 0.009579 m.
        let sigma = cfg.sigma_z(z);
        assert!(close(sigma, 0.009579, 1e-9));
        // 57 600 draws: the sd is within 1 % of sigma one time in three;
        // 5 % is a failure of the model, not bad luck.
        assert!(close(sd, sigma, 0.05 * sigma), "sd {sd} vs sigma {sigma}");
        assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "mean {mean}");
        assert!(res.iter().all(|r| r.abs() <= 4.0 * sigma + 1e-12));
    }

    #[test]
    fn bad_map_settings_are_rejected() {
        let bad = |f: &dyn Fn(&mut MapConfig)| {
            let mut c = crate::SimConfig::default();
            f(&mut c.map);
            c.validate().err().unwrap_or_default()
        };
        assert!(crate::SimConfig::default().validate().is_ok());
        assert!(bad(&|m| m.columns = 0).contains("map.columns"));
        assert!(bad(&|m| m.hfov_deg = 180.0).contains("map.hfov_deg"));
        assert!(bad(&|m| m.min_depth_m = 5.0).contains("map.min_depth_m"));
        assert!(bad(&|m| m.noise_base_m = -1.0).contains("map.noise_base_m"));
        assert!(bad(&|m| m.voxel_m = f64::NAN).contains("map.voxel_m"));
        assert!(bad(&|m| m.sample_rate_hz = 0.0).contains("map.sample_rate_hz"));
    }

    #[test]
    fn sigma_z_hand_computed() {
        let cfg = MapConfig::default();
        assert!(close(cfg.sigma_z(0.4), 0.0012, 1e-15));
        assert!(close(cfg.sigma_z(2.4), 0.0012 + 0.0019 * 4.0, 1e-15));
    }

    #[test]
    fn retail_rack_geometry() {
        let sc = crate::preset("retail-rack", 1).unwrap();
        let g = Geometry::from_scene(&sc.scene, &MapConfig::default());
        // One rack, five boards (each board's two reflecting faces are one
        // surface), four walls, the floor.
        let names: Vec<&str> = g.surfaces().iter().map(|s| s.name.as_str()).collect();
        assert_eq!(g.surfaces().len(), 11, "{names:?}");
        assert_eq!(names.iter().filter(|n| n.starts_with("wall")).count(), 4);
        assert_eq!(names.iter().filter(|n| n.starts_with("shelf")).count(), 5);
        let floor = g.surfaces().iter().find(|s| s.name == "floor").unwrap();
        // The floor's corners are the scene's floor extent, at z = 0.
        assert!(close(
            floor.shape.distance(&Point3::new(5.15, -5.15, 0.0)),
            0.0,
            1e-12
        ));
        assert!(close(
            floor.shape.distance(&Point3::new(5.25, 0.0, 0.0)),
            0.1,
            1e-12
        ));
        // Open fronts: the rack's long faces (y = +-0.225) are not surfaces,
        // its ends (x = +-0.5) are.
        let rack = &g.surfaces()[0].shape;
        assert!(close(
            rack.distance(&Point3::new(0.5, 0.0, 1.0)),
            0.0,
            1e-12
        ));
        assert!(rack.distance(&Point3::new(0.0, -0.225, 1.0)) > 0.2);
        let solid = MapConfig {
            fixtures: FixtureShape::Solid,
            ..MapConfig::default()
        };
        let g = Geometry::from_scene(&sc.scene, &solid);
        assert!(close(
            g.surfaces()[0]
                .shape
                .distance(&Point3::new(0.0, -0.225, 1.0)),
            0.0,
            1e-12
        ));
    }

    #[test]
    fn keyframes_follow_motion() {
        let cfg = MapConfig {
            keyframe_distance_m: 0.25,
            keyframe_angle_deg: 90.0,
            ..MapConfig::default()
        };
        // Still: one frame whatever the length.
        let still = Motion::Static(pose([0.0, 0.0, 1.0], 0.0, 0.0));
        assert_eq!(keyframe_times(&still, 600.0, &cfg), vec![0.0]);
        // 1 m/s checked every 0.1 s: a frame every 0.3 s (0.3 m >= 0.25 m).
        let times: Vec<f64> = (0..=100).map(|i| f64::from(i) * 0.1).collect();
        let poses = times
            .iter()
            .map(|&t| pose([t, 0.0, 1.0], 0.0, 0.0))
            .collect();
        let walk = Motion::Path(tagtwin_core::Trajectory::new(times, poses).unwrap());
        let kf = keyframe_times(&walk, 10.0, &cfg);
        assert_eq!(kf.len(), 34, "{kf:?}");
        assert!(kf.windows(2).all(|w| close(w[1] - w[0], 0.3, 1e-9)));
    }

    /// The end of a preset's timeline (its timed segments).
    fn end_s(sc: &crate::Scenario) -> f64 {
        sc.segments
            .iter()
            .map(|s| match s.end {
                crate::SegmentEnd::Duration(d) => d,
                crate::SegmentEnd::Rounds(_) => 0.0,
            })
            .sum()
    }

    #[test]
    fn retail_rack_noise_free_hits_lie_on_the_scene() {
        let sc = crate::preset("retail-rack", 1).unwrap();
        let cfg = MapConfig {
            columns: 64,
            rows: 48,
            voxel_m: 0.0,
            max_points: 0,
            ..noise_free()
        };
        let (cloud, stats) = build_map(&sc.scene, &sc.motion, None, end_s(&sc), &cfg, 1);
        assert_eq!(cloud.len() as u64, stats.hits);
        assert!(cloud.len() > 100_000, "{} points", cloud.len());
        let g = Geometry::from_scene(&sc.scene, &cfg);
        let mut worst = 0.0f64;
        for p in &cloud.points {
            let q = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            worst = worst.max(g.distance(&q));
        }
        // f32 storage rounds by about 0.5 um at 5 m.
        assert!(worst < 1e-3, "a point {worst} m from every surface");
        // Every kind of surface is seen: the rack's ends and top, the
        // boards, the floor.
        let near = |f: &dyn Fn(&[f32; 3]) -> bool| cloud.points.iter().filter(|p| f(p)).count();
        assert!(near(&|p| (p[0].abs() - 0.5).abs() < 1e-3 && p[2] > 0.1) > 500);
        assert!(near(&|p| (p[2] - 0.85).abs() < 1e-3 && p[0].abs() < 0.49) > 500);
        assert!(near(&|p| p[2].abs() < 1e-3 && p[0].abs() > 0.6) > 5000);
    }

    /// Points within a fixture's box grown by `grow_m`.
    fn inside(cloud: &PointCloud, f: &crate::Fixture, grow_m: f64) -> usize {
        let (c, s) = (f.yaw_rad.cos(), f.yaw_rad.sin());
        cloud
            .points
            .iter()
            .filter(|p| {
                let d = [f64::from(p[0]) - f.center[0], f64::from(p[1]) - f.center[1]];
                let local = [
                    c * d[0] + s * d[1],
                    -s * d[0] + c * d[1],
                    f64::from(p[2]) - f.center[2],
                ];
                (0..3).all(|a| local[a].abs() <= f.size[a] / 2.0 + grow_m)
            })
            .count()
    }

    #[test]
    fn retail_rack_map_covers_the_rack_and_is_deterministic() {
        let sc = crate::preset("retail-rack", 1).unwrap();
        let cfg = MapConfig::default();
        let end = end_s(&sc);
        let one = ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let (a, sa) = one.install(|| build_map(&sc.scene, &sc.motion, None, end, &cfg, 3));
        let (b, _) = build_map(&sc.scene, &sc.motion, None, end, &cfg, 3);
        assert_eq!(a, b, "the same seed gave another cloud");
        let (c, _) = build_map(&sc.scene, &sc.motion, None, end, &cfg, 4);
        assert_ne!(a, c, "seeds 3 and 4 gave the same cloud");
        assert!(sa.frames > 50 && a.len() > 50_000 && a.len() <= cfg.max_points);
        assert_eq!(a.colors.as_ref().map(Vec::len), Some(a.len()));
        for f in &sc.scene.fixtures {
            let n = inside(&a, f, 0.02);
            assert!(n > 5000, "{}: {n} points", f.name);
        }
        // Noise on and voxel means: still near the surfaces (4 sigma at
        // 4 m is 10 cm; most points are much nearer).
        let g = Geometry::from_scene(&sc.scene, &cfg);
        let near = a
            .points
            .iter()
            .filter(|p| {
                let q = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                g.distance(&q) < 0.02
            })
            .count();
        assert!(near as f64 > 0.9 * a.len() as f64, "{near} of {}", a.len());
    }

    #[test]
    fn store_map_covers_every_gondola() {
        let sc = crate::preset("store", 1).unwrap();
        let cfg = MapConfig {
            columns: 40,
            rows: 30,
            ..MapConfig::default()
        };
        let (cloud, _) = build_map(&sc.scene, &sc.motion, None, end_s(&sc), &cfg, 1);
        for f in &sc.scene.fixtures {
            let n = inside(&cloud, f, 0.02);
            assert!(n > 200, "{}: {n} points", f.name);
        }
    }
}
