//! The physics the estimators do not model, as the engine evaluates it:
//! what each reflector is made of (angle-dependent Fresnel reflection),
//! the second-order bounces worth tracing, the paths from an antenna to a
//! tag, and the Rician diffuse component.

use nalgebra::{Complex, Point3, Vector3};
use tagtwin_rf::Reflector;
use tagtwin_rf::scatter::{self, Path};

use super::TagState;
use crate::config::{Diffuse, DiffuseModel, MultipathOrder, Reflection, ReflectionModel};
use crate::noise;

/// A reflector's material, for its reflection coefficient at an angle.
#[derive(Clone, Copy, Debug)]
pub(super) enum Surface {
    /// The stated coefficient at every angle.
    Constant(f64),
    /// A lossy dielectric half-space.
    Dielectric { eps_r: f64, sigma: f64 },
    /// Metal, its Fresnel coefficient scaled by the stated magnitude.
    Metal { scale: f64, sigma: f64 },
}

impl Surface {
    pub(super) fn of(r: &Reflector, cfg: &Reflection) -> Surface {
        let c = r.coefficient.abs();
        match cfg.model {
            ReflectionModel::Constant => Surface::Constant(r.coefficient),
            ReflectionModel::Fresnel if c >= cfg.metal_above => Surface::Metal {
                scale: c,
                sigma: cfg.metal_conductivity_s_per_m,
            },
            ReflectionModel::Fresnel => Surface::Dielectric {
                eps_r: scatter::permittivity_for_normal_coefficient(c),
                sigma: cfg.dielectric_conductivity_s_per_m,
            },
        }
    }

    /// The amplitude reflection coefficient at `cos_incidence`, `freq_hz`.
    fn coefficient(&self, cos_incidence: f64, freq_hz: f64) -> Complex<f64> {
        match *self {
            Surface::Constant(c) => Complex::new(c, 0.0),
            Surface::Dielectric { eps_r, sigma } => scatter::fresnel_te(
                scatter::complex_permittivity(eps_r, sigma, freq_hz),
                cos_incidence,
            ),
            Surface::Metal { scale, sigma } => {
                scatter::fresnel_te(
                    scatter::complex_permittivity(1.0, sigma, freq_hz),
                    cos_incidence,
                ) * scale
            }
        }
    }

    /// An upper bound of the magnitude at the angles that matter for the
    /// culling radius (incidence up to about 73 degrees, `cos >= 0.3`).
    pub(super) fn magnitude_bound(&self) -> f64 {
        match self {
            Surface::Constant(c) => c.abs(),
            s => s.coefficient(0.3, 915e6).norm(),
        }
    }
}

/// Second-order paths are only traced when the last plane is within this
/// distance of the tag (the first may be anywhere among its reflectors)
/// and the product of the two stated magnitudes is at least
/// [`SECOND_ORDER_MIN_PRODUCT`]: weaker double bounces are below the
/// diffuse floor, and the pruning keeps a 10,000-tag store fast.
const SECOND_ORDER_NEAR_M: f64 = 1.0;
/// See [`SECOND_ORDER_NEAR_M`].
const SECOND_ORDER_MIN_PRODUCT: f64 = 0.1;

/// The ordered pairs of `rs` that can make a double bounce to a tag at `p`:
/// different planes not facing the same way, the tag in front of the
/// second, which is near it.
pub(super) fn second_order_pairs(rs: &[Reflector], p: &Point3<f64>) -> Vec<(u16, u16)> {
    let mut out = Vec::new();
    for (j, rj) in rs.iter().enumerate() {
        let near = match rj.half_extent {
            None => rj.side(p) <= SECOND_ORDER_NEAR_M,
            Some([hu, hv]) => {
                (p - Point3::from(rj.origin)).norm()
                    <= (hu * hu + hv * hv).sqrt() + SECOND_ORDER_NEAR_M
            }
        };
        if rj.side(p) <= 0.0 || !near {
            continue;
        }
        for (i, ri) in rs.iter().enumerate() {
            let same_way = Vector3::from(ri.normal).dot(&Vector3::from(rj.normal)) > 1.0 - 1e-9;
            if i == j
                || same_way
                || (ri.coefficient * rj.coefficient).abs() < SECOND_ORDER_MIN_PRODUCT
            {
                continue;
            }
            out.push((i as u16, j as u16));
        }
    }
    out
}

/// The paths of the extended physics from antenna `a` to `tag`: direct,
/// first order with angle-dependent coefficients, and (with
/// [`MultipathOrder::Second`]) the tag's second-order pairs, each ray
/// attenuated by the panels it passes through.
pub(super) fn paths_into(
    a: &Point3<f64>,
    tag: &TagState,
    freq_hz: f64,
    order: MultipathOrder,
    out: &mut Vec<Path>,
) {
    out.clear();
    let rs = &tag.reflectors;
    let b = &tag.pos;
    let cos_at = |from: &Point3<f64>, to: &Point3<f64>, r: &Reflector| {
        (to - from)
            .try_normalize(1e-12)
            .map_or(1.0, |d| d.dot(&Vector3::from(r.normal)).abs())
    };
    out.push(Path::through(
        a,
        &[],
        b,
        Complex::new(scatter::transmission(rs, a, b, &[]), 0.0),
    ));
    for (i, r) in rs.iter().enumerate() {
        if let Some(p) = r.specular_point(a, b) {
            let t = scatter::transmission(rs, a, &p, &[i]) * scatter::transmission(rs, &p, b, &[i]);
            let g = tag.surfaces[i].coefficient(cos_at(a, &p, r), freq_hz);
            out.push(Path::through(a, &[p], b, g * t));
        }
    }
    if order == MultipathOrder::Second {
        for &(i, j) in &tag.pairs {
            let (i, j) = (usize::from(i), usize::from(j));
            let (ri, rj) = (&rs[i], &rs[j]);
            if let Some((p1, p2)) = scatter::double_specular(a, b, ri, rj) {
                let t = scatter::transmission(rs, a, &p1, &[i])
                    * scatter::transmission(rs, &p1, &p2, &[i, j])
                    * scatter::transmission(rs, &p2, b, &[j]);
                let g = tag.surfaces[i].coefficient(cos_at(a, &p1, ri), freq_hz)
                    * tag.surfaces[j].coefficient(cos_at(&p1, &p2, rj), freq_hz);
                out.push(Path::through(a, &[p1, p2], b, g * t));
            }
        }
    }
}

/// The diffuse component of [`Diffuse`] for tag `tag` at `freq_hz` with the
/// antenna at `antenna`, relative to the direct path's amplitude:
/// `z / sqrt(K)`, `E|z|^2 = 1`, `|z| <= 3`. Zero with the model off.
pub fn diffuse_component(
    cfg: &Diffuse,
    seed: u64,
    tag: u32,
    freq_hz: f64,
    antenna: &Point3<f64>,
) -> Complex<f64> {
    if cfg.model == DiffuseModel::Off {
        return Complex::new(0.0, 0.0);
    }
    let band = (freq_hz / cfg.coherence_bandwidth_hz).floor() as u64;
    let (re, im) = noise::smooth_complex_normal(
        seed,
        [0xd1f, u64::from(tag), band],
        [antenna.x, antenna.y, antenna.z],
        cfg.coherence_m,
    );
    let z = Complex::new(re, im);
    let m = z.norm();
    let z = if m > 3.0 { z * (3.0 / m) } else { z };
    z * 10f64.powf(-cfg.k_factor_db / 20.0)
}
