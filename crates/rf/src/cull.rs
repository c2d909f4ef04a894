//! Plane culling for [`crate::multipath`]: which reflectors can matter to
//! the rays from one antenna position to a tag anywhere inside a box.
//!
//! [`crate::rays_into`] tests every reflector for a specular point and,
//! for the direct ray and each specular ray, every panel with a
//! transmission loss for a crossing: `O(P + S·P)` per read for `P` planes
//! and `S` specular rays. A store scene has thousands of planes, of which
//! a handful can reflect toward or stand between one antenna position and
//! one tag. [`cull_into`] finds a superset of those once per (antenna
//! position, tag box) with interval bounds, and [`crate::rays_into_culled`]
//! then visits only them, in the original order, so its rays are the same
//! bits as those of [`crate::rays_into`] for every tag inside the box.
//!
//! The bounds, for a tag `x` in the box and a plane with origin `o`,
//! normal `n` and in-plane axes `u`, `v`:
//! - a specular point needs the antenna in front (`side(a) > 0`, tested
//!   exactly as [`crate::Reflector::specular_point`] does) and some of the
//!   box in front (the largest `side(x)` over the box positive);
//! - the specular point is `img + t (x − img)` with `img` the antenna's
//!   image and `t = side(a) / (side(a) + side(x))`; with `t` and `x` taken
//!   independently over their ranges it lies in a box `S` (the expression
//!   is bilinear in `t` and each coordinate, so its extremes are at the
//!   corners), which must reach the panel's rectangle;
//! - every segment a ray is made of (antenna to tag, antenna to specular
//!   point, specular point to tag) lies in the box `R` spanned by the
//!   antenna, the tag box and every kept `S`; a panel with a loss can
//!   block only when `R` lies on both sides of its plane and reaches its
//!   rectangle.
//!
//! Every comparison keeps the plane within [`MARGIN_M`] of the bound, and
//! a non-finite bound keeps it, so rounding never drops a plane that
//! matters.

use nalgebra::{Point3, Vector3};

use crate::multipath::Reflector;

/// Slack of every culling comparison, m: far above the rounding of
/// coordinates within the 10 km the readers accept.
pub const MARGIN_M: f64 = 1e-6;

/// An axis-aligned box, world frame, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// The smallest corner.
    pub lo: Point3<f64>,
    /// The largest corner.
    pub hi: Point3<f64>,
}

impl Aabb {
    /// The box of half size `half_m` around `centre` (0: the point).
    pub fn around(centre: &Point3<f64>, half_m: f64) -> Aabb {
        let h = Vector3::repeat(half_m.abs());
        Aabb {
            lo: centre - h,
            hi: centre + h,
        }
    }

    /// True when `p` lies inside the box (its faces included).
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        (0..3).all(|k| self.lo[k] <= p[k] && p[k] <= self.hi[k])
    }

    /// This box grown to contain `p`.
    fn with_point(mut self, p: &Point3<f64>) -> Aabb {
        for k in 0..3 {
            self.lo[k] = self.lo[k].min(p[k]);
            self.hi[k] = self.hi[k].max(p[k]);
        }
        self
    }

    /// This box grown to contain `b`.
    fn with_box(self, b: &Aabb) -> Aabb {
        self.with_point(&b.lo).with_point(&b.hi)
    }

    /// The range of `(x − o) · axis` over the box.
    fn range_along(&self, o: &Point3<f64>, axis: &Vector3<f64>) -> (f64, f64) {
        let c = Point3::from((self.lo.coords + self.hi.coords) / 2.0);
        let h = (self.hi - self.lo) / 2.0;
        let mid = (c - o).dot(axis);
        let spread = h.x * axis.x.abs() + h.y * axis.y.abs() + h.z * axis.z.abs();
        (mid - spread, mid + spread)
    }
}

/// True unless `[lo, hi]` is certainly outside `[-half, half]` (NaN keeps).
fn overlaps(lo: f64, hi: f64, half: f64) -> bool {
    !(lo > half + MARGIN_M || hi < -half - MARGIN_M)
}

/// True unless the points of `b` on the plane of `r` certainly miss its
/// rectangle (an unbounded plane: never).
fn may_reach_rectangle(r: &Reflector, b: &Aabb) -> bool {
    let Some([hu, hv]) = r.half_extent else {
        return true;
    };
    let n = Vector3::from(r.normal);
    let u = Vector3::from(r.u);
    let v = n.cross(&u);
    let o = Point3::from(r.origin);
    let (ulo, uhi) = b.range_along(&o, &u);
    let (vlo, vhi) = b.range_along(&o, &v);
    overlaps(ulo, uhi, hu) && overlaps(vlo, vhi, hv)
}

/// The box holding every specular point of `r` for the antenna at `a`
/// and a tag in `tags`, or `None` when `r` certainly has none there.
fn specular_box(r: &Reflector, a: &Point3<f64>, tags: &Aabb) -> Option<Aabb> {
    let sa = r.side(a);
    // Exactly the test of `specular_point`: the same expression of `a`.
    if sa <= 0.0 {
        return None;
    }
    let n = Vector3::from(r.normal);
    let (sb_lo, sb_hi) = tags.range_along(&Point3::from(r.origin), &n);
    if sb_hi < -MARGIN_M {
        return None;
    }
    let img = r.mirror(a);
    let t_lo = sa / (sa + sb_hi.max(0.0));
    let t_hi = sa / (sa + sb_lo.max(0.0));
    let mut s = Aabb {
        lo: Point3::origin(),
        hi: Point3::origin(),
    };
    for k in 0..3 {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for t in [t_lo, t_hi] {
            for x in [tags.lo[k], tags.hi[k]] {
                let v = img[k] + t * (x - img[k]);
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        s.lo[k] = lo - MARGIN_M;
        s.hi[k] = hi + MARGIN_M;
    }
    may_reach_rectangle(r, &s).then_some(s)
}

/// The indices of the panels with a transmission loss.
fn lossy(reflectors: &[Reflector]) -> impl Iterator<Item = u32> + '_ {
    reflectors
        .iter()
        .enumerate()
        .filter(|(_, r)| r.transmission_loss_db > 0.0)
        .map(|(i, _)| i as u32)
}

/// The reflectors that can matter to a ray from the antenna at `a` to a
/// tag anywhere in `tags`: `specular` gets the indices (ascending) of those
/// that may give a specular ray, `blocking` those with a transmission loss
/// that a ray may pass through. Both are cleared first. For every tag
/// inside `tags`, [`crate::rays_into_culled`] with these lists gives the
/// rays of [`crate::rays_into`] over all of `reflectors`, bit for bit.
pub fn cull_into(
    a: &Point3<f64>,
    tags: &Aabb,
    reflectors: &[Reflector],
    specular: &mut Vec<u32>,
    blocking: &mut Vec<u32>,
) {
    specular.clear();
    blocking.clear();
    let finite = |p: &Point3<f64>| p.iter().all(|v| v.is_finite());
    if !(finite(a) && finite(&tags.lo) && finite(&tags.hi)) {
        // Nothing can be bounded: keep every plane (the rays test them).
        specular.extend(0..reflectors.len() as u32);
        blocking.extend(lossy(reflectors));
        return;
    }
    let mut reach = tags.with_point(a);
    for (i, r) in reflectors.iter().enumerate() {
        if let Some(s) = specular_box(r, a, tags) {
            specular.push(i as u32);
            reach = reach.with_box(&s);
        }
    }
    if !(0..3).all(|k| reach.lo[k].is_finite() && reach.hi[k].is_finite()) {
        // Nothing can be bounded: keep every panel with a loss.
        blocking.extend(lossy(reflectors));
        return;
    }
    for (i, r) in reflectors.iter().enumerate() {
        if r.transmission_loss_db <= 0.0 {
            continue;
        }
        let (lo, hi) = reach.range_along(&Point3::from(r.origin), &Vector3::from(r.normal));
        // `crosses` needs the two ends strictly on opposite sides.
        let both_sides = !(lo > MARGIN_M || hi < -MARGIN_M);
        if both_sides && may_reach_rectangle(r, &reach) {
            blocking.push(i as u32);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multipath::{rays_into, rays_into_culled};

    /// A deterministic stream of numbers in 0..1 (no rand in this crate).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    /// A store-like scene: `n` panels, boards and backs of shelves over a
    /// 20 x 20 m floor, half with a transmission loss, plus a floor and a
    /// few unbounded walls.
    fn scene(n: usize, rng: &mut Lcg) -> Vec<Reflector> {
        let mut out = vec![Reflector::floor(0.0, -0.4)];
        for (k, (o, nn)) in [
            ([10.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            ([-10.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ]
        .into_iter()
        .enumerate()
        {
            out.push(Reflector {
                name: format!("wall-{k}"),
                origin: o,
                normal: nn,
                u: [0.0, 1.0, 0.0],
                half_extent: None,
                coefficient: -0.5,
                transmission_loss_db: 0.0,
            });
        }
        for i in 0..n {
            let o = [
                rng.range(-10.0, 10.0),
                rng.range(-10.0, 10.0),
                rng.range(0.0, 2.5),
            ];
            let (normal, u) = match i % 3 {
                0 => ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
                1 => ([0.0, 0.0, -1.0], [1.0, 0.0, 0.0]),
                _ => {
                    let s = if rng.next() < 0.5 { 1.0 } else { -1.0 };
                    ([s, 0.0, 0.0], [0.0, 1.0, 0.0])
                }
            };
            out.push(Reflector {
                name: format!("panel-{i}"),
                origin: o,
                normal,
                u,
                half_extent: Some([rng.range(0.2, 1.0), rng.range(0.1, 0.6)]),
                coefficient: -0.9,
                transmission_loss_db: if i % 2 == 0 { 15.0 } else { 0.0 },
            });
        }
        out
    }

    #[test]
    fn culled_rays_are_the_same_bits_inside_the_box() {
        let mut rng = Lcg(7);
        let refl = scene(400, &mut rng);
        let (mut spec, mut block) = (Vec::new(), Vec::new());
        let (mut full, mut culled) = (Vec::new(), Vec::new());
        let (mut kept, mut total, mut rays) = (0usize, 0usize, 0usize);
        for _ in 0..300 {
            let centre = Point3::new(
                rng.range(-8.0, 8.0),
                rng.range(-8.0, 8.0),
                rng.range(0.2, 2.2),
            );
            let half = [0.0, 0.05, 0.2, 0.6][(rng.next() * 4.0) as usize];
            let tags = Aabb::around(&centre, half);
            let a = centre
                + Vector3::new(
                    rng.range(-3.0, 3.0),
                    rng.range(-3.0, 3.0),
                    rng.range(-1.0, 1.0),
                );
            cull_into(&a, &tags, &refl, &mut spec, &mut block);
            kept += spec.len() + block.len();
            total += refl.len();
            for _ in 0..20 {
                let x = Point3::new(
                    rng.range(tags.lo.x, tags.hi.x),
                    rng.range(tags.lo.y, tags.hi.y),
                    rng.range(tags.lo.z, tags.hi.z),
                );
                rays_into(&a, &x, &refl, &mut full);
                rays_into_culled(&a, &x, &refl, &spec, &block, &mut culled);
                assert_eq!(full, culled, "antenna {a:?} tag {x:?}");
                rays += full.len();
            }
        }
        // The culling has to cull: a few percent of the planes are kept.
        assert!(kept * 10 < total, "kept {kept} of {total}");
        assert!(
            rays > 6000 * 2,
            "only {rays} rays: the scene reflects too little"
        );
    }

    #[test]
    fn a_panel_between_antenna_and_tag_is_kept_for_blocking() {
        let panel = Reflector {
            name: "panel".into(),
            origin: [1.0, 0.0, 1.0],
            normal: [-1.0, 0.0, 0.0],
            u: [0.0, 1.0, 0.0],
            half_extent: Some([0.5, 0.5]),
            coefficient: -0.9,
            transmission_loss_db: 20.0,
        };
        let far = Reflector {
            origin: [1.0, 50.0, 1.0],
            ..panel.clone()
        };
        let a = Point3::new(0.0, 0.0, 1.0);
        let tags = Aabb::around(&Point3::new(2.0, 0.0, 1.0), 0.1);
        let (mut spec, mut block) = (Vec::new(), Vec::new());
        cull_into(&a, &tags, &[panel, far], &mut spec, &mut block);
        assert_eq!(block, vec![0]);
        // The antenna is in front of both, the tags behind: no specular ray.
        assert!(spec.is_empty());
    }

    #[test]
    fn non_finite_boxes_keep_every_plane() {
        let refl = scene(10, &mut Lcg(3));
        let a = Point3::new(0.0, 0.0, 1.0);
        let tags = Aabb::around(&Point3::new(f64::NAN, 0.0, 1.0), 0.1);
        let (mut spec, mut block) = (Vec::new(), Vec::new());
        cull_into(&a, &tags, &refl, &mut spec, &mut block);
        let lossy = refl.iter().filter(|r| r.transmission_loss_db > 0.0).count();
        assert_eq!(block.len(), lossy);
        assert_eq!(spec.len(), refl.len());
    }
}
