//! Culling: the bounding volumes that keep a ray from testing every
//! surface. A candidate is a surface with a [`Bound`] the traversal
//! ([`super::trace::nearest`]) asks before testing it: a lower bound on
//! the ray parameter of any hit on it (candidates come in ascending order
//! of it, so the first one beyond the best hit ends the search), and
//! whether the ray surely misses it.
//!
//! Three kinds: a bare surface index (no bound: every one is tested), a
//! [`DepthBound`] (the least depth of the surface's bounds in a camera
//! whose rays have unit depth) and a [`SphereBound`] (a bounding sphere
//! seen from the ray origin, also skipped when the ray passes beside it).
//! With them, the per-view and per-tile culling: a view [`Frustum`] for
//! spheres, and the rectangle an axis-aligned box covers in the image
//! ([`plane_rect`] in the undistorted image plane, [`pixel_rect`] in
//! pixels).

use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};
use tagtwin_core::{Camera, Pose};

/// Depth of the near plane [`plane_rect`] clips at, m.
pub const NEAR_M: f64 = 1e-3;

/// A candidate surface as the traversal sees it.
pub trait Bound {
    /// Index of the surface.
    fn surface(&self) -> usize;
    /// Whether no hit on it (nor on any later candidate) can be nearer
    /// than `t_hi`, for a ray direction of squared length `len2`.
    fn beyond(&self, t_hi: f64, len2: f64) -> bool;
    /// Whether the ray along `dir` (squared length `len2`) surely misses it.
    fn missed(&self, _dir: &Vector3<f64>, _len2: f64) -> bool {
        false
    }
}

/// A bare index: no bound, the surface is always tested.
impl Bound for usize {
    fn surface(&self) -> usize {
        *self
    }
    fn beyond(&self, _t_hi: f64, _len2: f64) -> bool {
        false
    }
}

impl<B: Bound> Bound for &B {
    fn surface(&self) -> usize {
        (*self).surface()
    }
    fn beyond(&self, t_hi: f64, len2: f64) -> bool {
        (*self).beyond(t_hi, len2)
    }
    fn missed(&self, dir: &Vector3<f64>, len2: f64) -> bool {
        (*self).missed(dir, len2)
    }
}

/// A surface with the least depth of its bounds from the camera (0 when
/// they reach behind it); for rays scaled to unit depth, whose parameter
/// is the depth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthBound {
    /// Index of the surface.
    pub surface: usize,
    /// Least depth, m.
    pub z_min: f64,
}

impl Bound for DepthBound {
    fn surface(&self) -> usize {
        self.surface
    }
    fn beyond(&self, t_hi: f64, _len2: f64) -> bool {
        self.z_min >= t_hi
    }
}

/// A surface with its bounding sphere seen from a ray origin.
#[derive(Clone, Copy, Debug)]
pub struct SphereBound {
    /// Index of the surface.
    pub surface: usize,
    /// Distance from the origin to the sphere (negative inside), m.
    pub near: f64,
    /// Sphere centre relative to the origin.
    pub center: Vector3<f64>,
    /// Sphere radius, m.
    pub radius: f64,
    /// Worth a sphere test before the shape's own (a box).
    pub test_sphere: bool,
}

impl Bound for SphereBound {
    fn surface(&self) -> usize {
        self.surface
    }
    // No square roots: with `d` the ray direction, `|c|` its sphere's
    // centre and `r` its radius, the sphere is beyond the best hit when
    // `near > t |d|`, and missed when its centre is farther than `r` from
    // the line, `|c|^2 |d|^2 - (c . d)^2 > r^2 |d|^2`.
    fn beyond(&self, t_hi: f64, len2: f64) -> bool {
        self.near > 0.0 && self.near * self.near > t_hi * t_hi * len2
    }
    fn missed(&self, dir: &Vector3<f64>, len2: f64) -> bool {
        if !(self.test_sphere && self.near > 0.0) {
            return false;
        }
        let along = self.center.dot(dir);
        along < 0.0
            || self.center.norm_squared() * len2 - along * along > self.radius * self.radius * len2
    }
}

/// The surfaces `among` with their bounding `spheres` seen from `origin`,
/// nearest sphere first (ties by index); `test_sphere(i)`: whether surface
/// `i` is worth a sphere test.
pub fn by_distance(
    spheres: &[(Point3<f64>, f64)],
    origin: &Point3<f64>,
    among: impl Iterator<Item = usize>,
    test_sphere: impl Fn(usize) -> bool,
) -> Vec<SphereBound> {
    let mut v: Vec<SphereBound> = among
        .map(|i| {
            let (c, r) = spheres[i];
            SphereBound {
                surface: i,
                near: (c - origin).norm() - r,
                center: c - origin,
                radius: r,
                test_sphere: test_sphere(i),
            }
        })
        .collect();
    v.sort_by(|a, b| a.near.total_cmp(&b.near).then(a.surface.cmp(&b.surface)));
    v
}

/// The part of a camera's view through four corner rays, up to a range:
/// what a sphere must reach into to be seen.
#[derive(Clone, Copy, Debug)]
pub struct Frustum {
    /// `R_WC` z.
    forward: Vector3<f64>,
    /// Inward normals of the side planes through the camera centre, `W`.
    planes: [Vector3<f64>; 4],
    /// The farthest distance seen, m.
    reach: f64,
}

impl Frustum {
    /// The view of the camera turned by `rotation` (`R_WC`) through the
    /// `corners` (in order around it) and `mid` rays (in `C`, unit depth),
    /// up to `max_depth_m`.
    pub fn new(
        rotation: &UnitQuaternion<f64>,
        corners: [Vector3<f64>; 4],
        mid: Vector3<f64>,
        max_depth_m: f64,
    ) -> Self {
        let reach = max_depth_m * corners.iter().map(|c| c.norm()).fold(0.0, f64::max);
        // Inward normals: on the side of the central ray.
        let mid = rotation * mid;
        let planes = [0, 1, 2, 3].map(|i| {
            let (a, b) = (rotation * corners[i], rotation * corners[(i + 1) % 4]);
            let n = a.cross(&b);
            if n.dot(&mid) < 0.0 { -n } else { n }.normalize()
        });
        Frustum {
            forward: rotation * Vector3::z(),
            planes,
            reach,
        }
    }

    /// Whether a sphere of `radius` at `center` (relative to the camera)
    /// reaches within the range and is not wholly behind the camera or
    /// outside a side plane.
    pub fn keeps(&self, center: &Vector3<f64>, radius: f64) -> bool {
        center.norm() - radius <= self.reach
            && center.dot(&self.forward) >= -radius
            && self.planes.iter().all(|n| n.dot(center) >= -radius)
    }
}

/// The corners of the axis-aligned box `[lo, hi]`, bit `k & 1` choosing x,
/// `k & 2` y and `k & 4` z.
fn corner((lo, hi): &([f64; 3], [f64; 3]), k: usize) -> Point3<f64> {
    Point3::new(
        if k & 1 == 0 { lo[0] } else { hi[0] },
        if k & 2 == 0 { lo[1] } else { hi[1] },
        if k & 4 == 0 { lo[2] } else { hi[2] },
    )
}

/// The bounding rectangle `[x0, y0, x1, y1]` in the undistorted image
/// plane of the camera at `origin` turned by `r_wc` of the part of the box
/// `bounds` in front of the near plane ([`NEAR_M`]), and the least depth of
/// the box (0 when it reaches behind the camera); `None` when it is all
/// behind.
pub fn plane_rect(
    origin: &Point3<f64>,
    r_wc: &Matrix3<f64>,
    bounds: &([f64; 3], [f64; 3]),
) -> Option<([f64; 4], f64)> {
    let r_cw = r_wc.transpose();
    let c: Vec<Vector3<f64>> = (0..8)
        .map(|k| r_cw * (corner(bounds, k) - origin))
        .collect();
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut add = |p: &Vector3<f64>| {
        let (x, y) = (p.x / p.z, p.y / p.z);
        b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
    };
    for p in c.iter().filter(|p| p.z >= NEAR_M) {
        add(p);
    }
    // Where the box's edges cross the near plane.
    for k in 0..8 {
        for bit in [1, 2, 4] {
            if k & bit == 0 {
                let (a, e) = (c[k], c[k | bit]);
                if (a.z - NEAR_M) * (e.z - NEAR_M) < 0.0 {
                    let s = (NEAR_M - a.z) / (e.z - a.z);
                    add(&(a + (e - a) * s));
                }
            }
        }
    }
    let z_min = c.iter().map(|p| p.z).fold(f64::INFINITY, f64::min).max(0.0);
    b[0].is_finite().then_some((b, z_min))
}

/// The pixel columns and rows `[u0, v0, u1, v1]` the box `bounds`
/// projects to through `cam` at `camera_from_world`, with a margin of 2 px
/// for distortion and rounding (the whole image when unbounded or reaching
/// behind the camera).
pub fn pixel_rect(
    bounds: Option<&([f64; 3], [f64; 3])>,
    cam: &Camera,
    camera_from_world: &Pose,
) -> [f64; 4] {
    let all = [
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::INFINITY,
    ];
    let Some(bounds) = bounds else {
        return all;
    };
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for k in 0..8 {
        let pc = camera_from_world * corner(bounds, k);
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
    [b[0] - 2.0, b[1] - 2.0, b[2] + 2.0, b[3] + 2.0]
}
