//! The shapes a ray can meet: boxes turned about world z (with faces
//! left open), rectangles, planes clipped to a box, upright cylinders, and
//! [`Shape`], the one of them a surface has. Each answers the nearest
//! crossing of a ray `origin + t dir` with `t_min < t < t_max` as a
//! [`ShapeHit`] (the direction need not be unit: `t` scales with it), its
//! distance to a point, and the bounding volumes culling uses.

use nalgebra::{Point3, Vector3};

use super::surface::ShapeHit;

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
    pub(crate) center: Point3<f64>,
    pub(crate) normal: Vector3<f64>,
    pub(crate) u: Vector3<f64>,
    pub(crate) v: Vector3<f64>,
    pub(crate) half: [f64; 2],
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

    /// Distance from `p` to the cylinder's surface (side or caps), m.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        let d = p - self.center;
        let (r, z) = (d.x.hypot(d.y), d.z.abs());
        let (out_r, out_z) = (r - self.radius, z - self.half_height);
        if out_r <= 0.0 && out_z <= 0.0 {
            // Inside: the nearer of the side and the caps.
            (-out_r).min(-out_z)
        } else {
            out_r.max(0.0).hypot(out_z.max(0.0))
        }
    }
}

/// Axis-aligned bounds in `W` of a box of `size` centred at `center`,
/// turned by `yaw` about world z.
pub fn box_bounds(center: [f64; 3], size: [f64; 3], yaw: f64) -> ([f64; 3], [f64; 3]) {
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

/// One of the shapes a surface can have.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A box (a fixture, a table's top or leg, a product, a box object).
    Box(BoxShape),
    /// An upright cylinder (a bottle).
    Cylinder(CylinderShape),
    /// A bounded panel, a box's face, a label or the floor.
    Rect(RectShape),
    /// A wall.
    Plane(ClippedPlane),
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
            Shape::Cylinder(c) => c.intersect(origin, dir, t_min, t_max),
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
            Shape::Cylinder(c) => c.distance(p),
            Shape::Rect(r) => r.distance(p),
            Shape::Plane(c) => c.distance(p),
        }
    }

    /// A sphere holding the shape: centre and radius.
    pub fn bounding_sphere(&self) -> (Point3<f64>, f64) {
        match self {
            Shape::Box(b) => (b.center, Vector3::from(b.half).norm()),
            Shape::Cylinder(c) => (c.center, c.radius.hypot(c.half_height)),
            Shape::Rect(r) => (r.center, (r.half[0].hypot(r.half[1]))),
            Shape::Plane(c) => (
                Point3::from((c.lo.coords + c.hi.coords) / 2.0),
                (c.hi - c.lo).norm() / 2.0,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, SQRT_2};

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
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
}
