//! Image-source multipath: the direct path plus one specular reflection off
//! each planar reflector (floor, walls, shelf backs), summed coherently.
//!
//! The one-way channel is `h = sum_p Gamma_p sqrt(g_r(dep_p) g_t(arr_p))
//! lambda / (4 pi d_p) exp(-j 2 pi d_p / lambda)`, `Gamma = 1` for the direct
//! path. The backscatter link sees `h` twice (reciprocity), so the received
//! power goes with `|h|^4` and the reported phase is `-arg(h^2)`, which is
//! `4 pi d / lambda` for a lone direct path. Only first-order images are
//! modelled; reflection coefficients do not vary with angle.

use nalgebra::{Complex, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::pattern::{DipolePattern, PatchPattern};

/// A planar reflector, one-sided: it reflects for points on the side its
/// normal points to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reflector {
    /// Name for scene descriptions ("floor", "wall-n", "shelf-3-back").
    pub name: String,
    /// A point on the plane (the centre of its bounded patch), `W`.
    pub origin: [f64; 3],
    /// Unit normal, pointing to the reflecting side.
    pub normal: [f64; 3],
    /// First in-plane axis (unit), for the bounds.
    pub u: [f64; 3],
    /// Half extents along `u` and along `normal x u`; `None` = unbounded.
    pub half_extent: Option<[f64; 2]>,
    /// Amplitude reflection coefficient, -1..1 (metal about -0.9, concrete
    /// floor about -0.4 at the grazing angles that matter).
    pub coefficient: f64,
    /// Loss of a ray that passes through the (bounded) panel, dB; 0 for a
    /// surface that only reflects (a floor, a wall nobody is behind).
    #[serde(default)]
    pub transmission_loss_db: f64,
}

impl Reflector {
    /// An unbounded horizontal floor at height `z`.
    pub fn floor(z: f64, coefficient: f64) -> Self {
        Reflector {
            name: "floor".into(),
            origin: [0.0, 0.0, z],
            normal: [0.0, 0.0, 1.0],
            u: [1.0, 0.0, 0.0],
            half_extent: None,
            coefficient,
            transmission_loss_db: 0.0,
        }
    }

    /// True when the segment from `a` to `b` passes through the bounded
    /// panel (strictly between its ends).
    pub fn crosses(&self, a: &Point3<f64>, b: &Point3<f64>) -> bool {
        let (sa, sb) = (self.side(a), self.side(b));
        if sa * sb >= 0.0 {
            return false;
        }
        let p = a + (b - a) * (sa / (sa - sb));
        self.within_bounds(&p)
    }

    fn within_bounds(&self, p: &Point3<f64>) -> bool {
        let Some([hu, hv]) = self.half_extent else {
            return true;
        };
        let n = Vector3::from(self.normal);
        let u = Vector3::from(self.u);
        let v = n.cross(&u);
        let d = p - Point3::from(self.origin);
        d.dot(&u).abs() <= hu && d.dot(&v).abs() <= hv
    }

    /// The mirror image of `p` in the plane.
    pub fn mirror(&self, p: &Point3<f64>) -> Point3<f64> {
        let n = Vector3::from(self.normal);
        let o = Point3::from(self.origin);
        p - n * (2.0 * (p - o).dot(&n))
    }

    /// Signed distance of `p` from the plane (positive on the reflecting side).
    pub fn side(&self, p: &Point3<f64>) -> f64 {
        (p - Point3::from(self.origin)).dot(&Vector3::from(self.normal))
    }

    /// The specular point of the path from `a` to `b` via this plane, if both
    /// are on the reflecting side and the point lies within the bounds.
    pub fn specular_point(&self, a: &Point3<f64>, b: &Point3<f64>) -> Option<Point3<f64>> {
        let (sa, sb) = (self.side(a), self.side(b));
        if sa <= 0.0 || sb <= 0.0 {
            return None;
        }
        // The segment from a's image to b crosses the plane at s = sa / (sa + sb).
        let img = self.mirror(a);
        let p = img + (b - img) * (sa / (sa + sb));
        self.within_bounds(&p).then_some(p)
    }
}

/// One propagation path from the reader antenna to the tag.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Unfolded path length, metres.
    pub length_m: f64,
    /// Unit direction leaving the reader antenna.
    pub departure: Vector3<f64>,
    /// Unit direction arriving at the tag.
    pub arrival: Vector3<f64>,
    /// Amplitude reflection coefficient (1 for the direct path).
    pub coefficient: f64,
}

/// The direct ray and one specular ray per reflector that has one. A ray
/// that passes through a panel with a transmission loss is attenuated by it
/// (the amplitude factor is folded into the ray's coefficient).
pub fn rays(antenna: &Point3<f64>, tag: &Point3<f64>, reflectors: &[Reflector]) -> Vec<Ray> {
    let mut out = Vec::with_capacity(1 + reflectors.len());
    rays_into(antenna, tag, reflectors, &mut out);
    out
}

/// [`rays`] into a reused buffer (cleared first).
pub fn rays_into(
    antenna: &Point3<f64>,
    tag: &Point3<f64>,
    reflectors: &[Reflector],
    out: &mut Vec<Ray>,
) {
    let n = reflectors.len() as u32;
    rays_over(antenna, tag, reflectors, 0..n, 0..n, out);
}

/// [`rays_into`] visiting only the reflectors `specular` (for a specular
/// ray) and `blocking` (for a transmission loss), indices into
/// `reflectors` in ascending order, as [`crate::cull::cull_into`] gives
/// them. With lists that hold every reflector that matters for this
/// antenna and tag, the rays are those of [`rays_into`], bit for bit (the
/// same reflectors are visited in the same order).
pub fn rays_into_culled(
    antenna: &Point3<f64>,
    tag: &Point3<f64>,
    reflectors: &[Reflector],
    specular: &[u32],
    blocking: &[u32],
    out: &mut Vec<Ray>,
) {
    rays_over(
        antenna,
        tag,
        reflectors,
        specular.iter().copied(),
        blocking.iter().copied(),
        out,
    );
}

/// The rays over the reflectors of `specular`, attenuated by those of
/// `blocking` they pass through.
fn rays_over<S, B>(
    antenna: &Point3<f64>,
    tag: &Point3<f64>,
    reflectors: &[Reflector],
    specular: S,
    blocking: B,
    out: &mut Vec<Ray>,
) where
    S: Iterator<Item = u32>,
    B: Iterator<Item = u32> + Clone,
{
    out.clear();
    let blocked = |a: &Point3<f64>, b: &Point3<f64>, skip: Option<u32>| -> f64 {
        let mut loss_db = 0.0;
        for i in blocking.clone() {
            let r = &reflectors[i as usize];
            if r.transmission_loss_db > 0.0 && Some(i) != skip && r.crosses(a, b) {
                loss_db += r.transmission_loss_db;
            }
        }
        10f64.powf(-loss_db / 20.0)
    };
    let d = tag - antenna;
    let len = d.norm().max(1e-6);
    let c = blocked(antenna, tag, None);
    out.push(Ray {
        length_m: len,
        departure: d / len,
        arrival: d / len,
        coefficient: c,
    });
    for i in specular {
        let r = &reflectors[i as usize];
        if let Some(p) = r.specular_point(antenna, tag) {
            let a = p - antenna;
            let b = tag - p;
            let (la, lb) = (a.norm().max(1e-9), b.norm().max(1e-9));
            let c = r.coefficient * blocked(antenna, &p, Some(i)) * blocked(&p, tag, Some(i));
            out.push(Ray {
                length_m: la + lb,
                departure: a / la,
                arrival: b / lb,
                coefficient: c,
            });
        }
    }
}

/// The one-way complex channel from a reader antenna (boresight `boresight`)
/// to a tag (dipole axis `tag_axis`), antenna gains included.
pub fn propagation(
    rays: &[Ray],
    boresight: &Vector3<f64>,
    tag_axis: &Vector3<f64>,
    reader: &PatchPattern,
    tag: &DipolePattern,
    wavelength_m: f64,
) -> Complex<f64> {
    let g0 = 10f64.powf((reader.gain_dbi + tag.gain_dbi) / 10.0);
    let k = std::f64::consts::TAU / wavelength_m;
    let mut h = Complex::new(0.0, 0.0);
    for r in rays {
        let gr = reader.relative(boresight.dot(&r.departure));
        let gt = tag.relative(tag_axis.dot(&r.arrival));
        let amp = r.coefficient * (g0 * gr * gt).sqrt() * wavelength_m
            / (4.0 * std::f64::consts::PI * r.length_m);
        h += Complex::from_polar(amp, -k * r.length_m);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::fspl_db;

    #[test]
    fn direct_path_is_friis() {
        let a = Point3::new(0.0, 0.0, 1.0);
        let t = Point3::new(2.0, 0.0, 1.0);
        let rs = rays(&a, &t, &[]);
        let lambda = 0.33;
        let h = propagation(
            &rs,
            &Vector3::x(),
            &Vector3::z(),
            &PatchPattern::default(),
            &DipolePattern::default(),
            lambda,
        );
        let gain_db = 20.0 * h.norm().log10();
        assert!((gain_db - (6.0 + 2.0 - fspl_db(2.0, lambda))).abs() < 1e-9);
        // Round-trip phase -arg(h^2) = 4 pi d / lambda (mod 2 pi).
        let ph = (-(h * h).arg()).rem_euclid(std::f64::consts::TAU);
        let expect = (4.0 * std::f64::consts::PI * 2.0 / lambda).rem_euclid(std::f64::consts::TAU);
        assert!((ph - expect).abs() < 1e-9);
    }

    #[test]
    fn floor_image_geometry() {
        let f = Reflector::floor(0.0, -0.5);
        let a = Point3::new(0.0, 0.0, 1.0);
        let t = Point3::new(2.0, 0.0, 1.0);
        let p = f.specular_point(&a, &t).unwrap();
        assert!((p - Point3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        let rs = rays(&a, &t, &[f]);
        assert_eq!(rs.len(), 2);
        assert!((rs[1].length_m - 2.0 * 2f64.sqrt()).abs() < 1e-12);
        // A point below the floor sees no reflection.
        let below = Reflector::floor(2.0, -0.5);
        assert!(below.specular_point(&a, &t).is_none());
    }

    #[test]
    fn panels_attenuate_rays_through_them() {
        let panel = Reflector {
            name: "panel".into(),
            origin: [1.0, 0.0, 1.0],
            normal: [-1.0, 0.0, 0.0],
            u: [0.0, 1.0, 0.0],
            half_extent: Some([0.5, 0.5]),
            coefficient: -0.9,
            transmission_loss_db: 20.0,
        };
        let a = Point3::new(0.0, 0.0, 1.0);
        let behind = Point3::new(2.0, 0.0, 1.0);
        let rs = rays(&a, &behind, std::slice::from_ref(&panel));
        assert_eq!(rs.len(), 1);
        assert!((rs[0].coefficient - 0.1).abs() < 1e-12);
        // Passing beside the panel is not blocked.
        let beside = Point3::new(2.0, 2.0, 1.0);
        assert_eq!(rays(&a, &beside, &[panel])[0].coefficient, 1.0);
    }
}
