//! Propagation effects beyond [`crate::multipath`]'s first-order,
//! constant-coefficient image sources: angle-dependent (Fresnel) reflection
//! coefficients of lossy half-spaces, second-order images (a bounce off
//! one plane, then off another) and paths with complex coefficients.
//!
//! The simulator uses these to make reads the estimators do not model
//! exactly; the estimators keep [`crate::rays_into`] and
//! [`crate::propagation`], whose physics is unchanged.
//!
//! Conventions as in [`crate::multipath`]: the one-way channel is
//! `h = sum_p Gamma_p sqrt(g_r g_t) lambda / (4 pi d_p) exp(-j k d_p)` with
//! an `exp(+j omega t)` time dependence, so a lossy permittivity is
//! `eps = eps' - j sigma / (omega eps_0)`.

use nalgebra::{Complex, Point3, Vector3};

use crate::multipath::Reflector;
use crate::pattern::{DipolePattern, PatchPattern};

/// Vacuum permittivity, F/m.
pub const EPSILON_0: f64 = 8.854_187_812_8e-12;

/// The complex relative permittivity `eps' - j sigma / (omega eps_0)` of a
/// material with real relative permittivity `eps_r` and conductivity
/// `conductivity_s_per_m` at `freq_hz` (ITU-R P.2040-1, eq. 9b).
pub fn complex_permittivity(eps_r: f64, conductivity_s_per_m: f64, freq_hz: f64) -> Complex<f64> {
    Complex::new(
        eps_r,
        -conductivity_s_per_m / (std::f64::consts::TAU * freq_hz * EPSILON_0),
    )
}

/// Fresnel amplitude reflection coefficient of a smooth half-space of
/// relative permittivity `eps` (non-magnetic) for the electric field
/// perpendicular to the plane of incidence (TE, "s"):
/// `Gamma = (cos t - sqrt(eps - sin^2 t)) / (cos t + sqrt(eps - sin^2 t))`,
/// `t` the angle from the normal, `cos_incidence = |cos t|` (Balanis,
/// *Advanced Engineering Electromagnetics*, eq. 5-24). At normal incidence
/// it is `(1 - sqrt eps) / (1 + sqrt eps)`; at grazing incidence it tends
/// to -1 for every `eps`; a good conductor gives about -1 at every angle.
/// The parallel (TM) polarization, with its Brewster dip, is not modelled.
pub fn fresnel_te(eps: Complex<f64>, cos_incidence: f64) -> Complex<f64> {
    let c = cos_incidence.abs().min(1.0);
    let s2 = 1.0 - c * c;
    let root = (eps - s2).sqrt();
    (c - root) / (c + root)
}

/// The relative permittivity of a lossless half-space whose TE reflection
/// coefficient at normal incidence has magnitude `magnitude` (< 1):
/// `eps = ((1 + |Gamma|) / (1 - |Gamma|))^2`, the inverse of
/// [`fresnel_te`] at `cos t = 1`.
pub fn permittivity_for_normal_coefficient(magnitude: f64) -> f64 {
    let m = magnitude.abs().min(0.999);
    ((1.0 + m) / (1.0 - m)).powi(2)
}

/// The two specular points of the second-order path from `a` to `b` that
/// reflects off `first`, then off `second`: the image of `a` in `first`
/// mirrored again in `second` (the image of an image), with both specular
/// points on the reflecting sides and within the panels' bounds, as
/// [`Reflector::specular_point`] checks for a single bounce. The unfolded
/// length `|a - p1| + |p1 - p2| + |p2 - b|` equals the distance from `b` to
/// the double image.
pub fn double_specular(
    a: &Point3<f64>,
    b: &Point3<f64>,
    first: &Reflector,
    second: &Reflector,
) -> Option<(Point3<f64>, Point3<f64>)> {
    if first.side(a) <= 0.0 {
        return None;
    }
    let a1 = first.mirror(a);
    let p2 = second.specular_point(&a1, b)?;
    let p1 = first.specular_point(a, &p2)?;
    Some((p1, p2))
}

/// The amplitude factor of the segment from `a` to `b` through the panels
/// with a transmission loss that it crosses, skipping those in `skip` (the
/// planes the path reflects off at its ends).
pub fn transmission(
    reflectors: &[Reflector],
    a: &Point3<f64>,
    b: &Point3<f64>,
    skip: &[usize],
) -> f64 {
    let mut loss_db = 0.0;
    for (i, r) in reflectors.iter().enumerate() {
        if r.transmission_loss_db > 0.0 && !skip.contains(&i) && r.crosses(a, b) {
            loss_db += r.transmission_loss_db;
        }
    }
    if loss_db > 0.0 {
        10f64.powf(-loss_db / 20.0)
    } else {
        1.0
    }
}

/// One propagation path with a complex coefficient (the product of its
/// reflection coefficients and transmission factors).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Path {
    /// Unfolded path length, metres.
    pub length_m: f64,
    /// Unit direction leaving the reader antenna.
    pub departure: Vector3<f64>,
    /// Unit direction arriving at the tag.
    pub arrival: Vector3<f64>,
    /// Complex amplitude coefficient (1 for an unobstructed direct path).
    pub coefficient: Complex<f64>,
}

impl Path {
    /// The path from `a` to `b` through the given points (none for the
    /// direct path), with `coefficient`.
    pub fn through(
        a: &Point3<f64>,
        via: &[Point3<f64>],
        b: &Point3<f64>,
        coefficient: Complex<f64>,
    ) -> Path {
        let first = via.first().unwrap_or(b);
        let last = via.last().unwrap_or(a);
        let dep = first - a;
        let arr = b - last;
        let mut length_m = 0.0;
        let mut prev = *a;
        for p in via.iter().chain(std::iter::once(b)) {
            length_m += (p - prev).norm();
            prev = *p;
        }
        Path {
            length_m: length_m.max(1e-6),
            departure: dep / dep.norm().max(1e-9),
            arrival: arr / arr.norm().max(1e-9),
            coefficient,
        }
    }
}

/// The one-way complex channel of `paths` ([`crate::propagation`] with
/// complex coefficients), antenna gains included.
pub fn propagation_paths(
    paths: &[Path],
    boresight: &Vector3<f64>,
    tag_axis: &Vector3<f64>,
    reader: &PatchPattern,
    tag: &DipolePattern,
    wavelength_m: f64,
) -> Complex<f64> {
    let g0 = 10f64.powf((reader.gain_dbi + tag.gain_dbi) / 10.0);
    let k = std::f64::consts::TAU / wavelength_m;
    let mut h = Complex::new(0.0, 0.0);
    for p in paths {
        let gr = reader.relative(boresight.dot(&p.departure));
        let gt = tag.relative(tag_axis.dot(&p.arrival));
        let amp = (g0 * gr * gt).sqrt() * wavelength_m / (4.0 * std::f64::consts::PI * p.length_m);
        h += p.coefficient * Complex::from_polar(amp, -k * p.length_m);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresnel_normal_incidence_is_the_closed_form() {
        for eps in [2.0, 5.24, 9.0, 81.0] {
            let g = fresnel_te(Complex::new(eps, 0.0), 1.0);
            let expect = (1.0 - f64::sqrt(eps)) / (1.0 + f64::sqrt(eps));
            assert!((g.re - expect).abs() < 1e-12, "eps {eps}: {g}");
            assert!(g.im.abs() < 1e-12);
            let back = permittivity_for_normal_coefficient(expect);
            assert!((back - eps).abs() < 1e-9 * eps);
        }
    }

    #[test]
    fn fresnel_tends_to_minus_one_at_grazing() {
        let eps = complex_permittivity(5.24, 0.04, 915e6);
        let mut prev = fresnel_te(eps, 1.0).norm();
        for cos in [0.8, 0.5, 0.2, 0.05, 0.01, 1e-4] {
            let g = fresnel_te(eps, cos);
            // TE magnitude grows monotonically towards grazing.
            assert!(g.norm() > prev, "cos {cos}: {g}");
            prev = g.norm();
        }
        let g = fresnel_te(eps, 1e-6);
        assert!((g - Complex::new(-1.0, 0.0)).norm() < 1e-5, "{g}");
    }

    #[test]
    fn metal_is_about_minus_one_but_not_exactly() {
        let eps = complex_permittivity(1.0, 1e7, 915e6);
        for cos in [1.0, 0.5, 0.1] {
            let g = fresnel_te(eps, cos);
            assert!((g + 1.0).norm() < 0.01, "{g}");
            assert!((g + 1.0).norm() > 1e-6, "{g}");
        }
    }

    #[test]
    fn second_order_length_is_the_distance_to_the_double_image() {
        // Floor z = 0 and a wall x = 3 facing -x: antenna and tag in front.
        let floor = Reflector::floor(0.0, -0.4);
        let wall = Reflector {
            name: "wall".into(),
            origin: [3.0, 0.0, 1.5],
            normal: [-1.0, 0.0, 0.0],
            u: [0.0, 1.0, 0.0],
            half_extent: None,
            coefficient: -0.3,
            transmission_loss_db: 0.0,
        };
        let a = Point3::new(0.0, 0.2, 1.2);
        let b = Point3::new(0.5, -0.4, 0.7);
        let facing = Reflector {
            name: "wall-w".into(),
            origin: [-2.0, 0.0, 1.5],
            normal: [1.0, 0.0, 0.0],
            ..wall.clone()
        };
        let check = |first: &Reflector, second: &Reflector| -> bool {
            let Some((p1, p2)) = double_specular(&a, &b, first, second) else {
                return false;
            };
            let len = (p1 - a).norm() + (p2 - p1).norm() + (b - p2).norm();
            let image = second.mirror(&first.mirror(&a));
            assert!((len - (b - image).norm()).abs() < 1e-12);
            // The specular points are on their planes.
            assert!(first.side(&p1).abs() < 1e-12 && second.side(&p2).abs() < 1e-12);
            let path = Path::through(&a, &[p1, p2], &b, Complex::new(1.0, 0.0));
            assert!((path.length_m - len).abs() < 1e-12);
            true
        };
        // Two facing walls: both orders exist.
        assert!(check(&wall, &facing) && check(&facing, &wall));
        // A corner: both orders share one double image (the antenna turned
        // half a turn about the corner's edge) and exactly one is a path.
        let i1 = wall.mirror(&floor.mirror(&a));
        let i2 = floor.mirror(&wall.mirror(&a));
        assert!((i1 - i2).norm() < 1e-12);
        assert!(check(&floor, &wall) != check(&wall, &floor));
        // A bounded second panel the path misses gives no path.
        let small = Reflector {
            half_extent: Some([0.01, 0.01]),
            ..wall.clone()
        };
        assert!(double_specular(&a, &b, &floor, &small).is_none());
        // Two planes facing the same way cannot make a double bounce.
        let floor2 = Reflector::floor(-1.0, -0.4);
        assert!(double_specular(&a, &b, &floor, &floor2).is_none());
    }

    #[test]
    fn direct_path_matches_first_order_propagation() {
        let a = Point3::new(0.0, 0.0, 1.0);
        let t = Point3::new(2.0, 0.5, 1.3);
        let floor = Reflector::floor(0.0, -0.5);
        let rays = crate::rays(&a, &t, std::slice::from_ref(&floor));
        let p = floor.specular_point(&a, &t).unwrap();
        let paths = [
            Path::through(&a, &[], &t, Complex::new(1.0, 0.0)),
            Path::through(&a, &[p], &t, Complex::new(-0.5, 0.0)),
        ];
        let (bore, axis) = (Vector3::x(), Vector3::z());
        let (rp, tp) = (PatchPattern::default(), DipolePattern::default());
        let h1 = crate::propagation(&rays, &bore, &axis, &rp, &tp, 0.33);
        let h2 = propagation_paths(&paths, &bore, &axis, &rp, &tp, 0.33);
        assert!((h1 - h2).norm() < 1e-12 * h1.norm());
    }
}
