//! Step 2 of [`super`]: the closed-form start from the unwrapped runs and
//! its Gauss-Newton refinement on the range differences within runs.

use std::f64::consts::{PI, TAU};

use nalgebra::{Matrix3, Vector3};

use super::ReadSet;
use super::refine::axis_mask;
use super::unwrap::Segment;
use crate::steps::Region;

/// Gauss-Newton on the unwrapped runs (module doc, step 2): minimise
/// `Σ ρ(u_i − (d_i(x) − d_first(x)))` over the free axes of `x`, with a
/// Cauchy weight at a tenth of a wavelength (an unwrapping slip costs
/// little). Range differences within a run carry no offset and no 2π
/// ambiguity, so the basin is wide: this takes a rough closed-form start
/// into the right lobe of the wrapped problem.
pub(super) fn refine_runs(
    set: &ReadSet,
    runs: &[Segment],
    start: Vector3<f64>,
    free: [bool; 3],
    region: &Region,
) -> Vector3<f64> {
    let mask = axis_mask(free);
    let mut x = start;
    let mut mu = 1e-3;
    let cost = |x: &Vector3<f64>, delta: f64| -> f64 {
        let mut sum = 0.0;
        for run in runs {
            let d0 = (x - set.pos[run.range.start]).norm();
            for (j, i) in run.range.clone().enumerate().skip(1) {
                let r = run.du[j] - ((x - set.pos[i]).norm() - d0);
                sum += set.w[i] * (r / delta).powi(2).ln_1p();
            }
        }
        sum
    };
    // A tenth of the longest wavelength of the range (k is of the scaled
    // phase, 4π/λ · 2π/P ≥ 4π/λ).
    let delta = set
        .k
        .iter()
        .map(|k| 0.1 * 4.0 * PI / k)
        .fold(0.0, f64::max)
        .max(1e-4);
    let mut current = cost(&x, delta);
    for _ in 0..50 {
        let mut a = Matrix3::zeros();
        let mut g = Vector3::zeros();
        for run in runs {
            let v0 = x - set.pos[run.range.start];
            let d0 = v0.norm().max(1e-9);
            let u0 = v0 / d0;
            for (j, i) in run.range.clone().enumerate().skip(1) {
                let v = x - set.pos[i];
                let d = v.norm().max(1e-9);
                let r = run.du[j] - (d - d0);
                let w = set.w[i] / (1.0 + (r / delta).powi(2));
                let jac = (-(v / d - u0)).component_mul(&mask);
                a += (w * jac) * jac.transpose();
                g += (w * r) * jac;
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut m = a;
            for q in 0..3 {
                m[(q, q)] += mu * a[(q, q)] + 1e-12;
                if mask[q] == 0.0 {
                    m[(q, q)] = 1.0;
                }
            }
            let Some(dx) = m.lu().solve(&(-g)) else {
                mu *= 10.0;
                continue;
            };
            let xn = region.clamp(&(x + dx.component_mul(&mask)));
            let new = cost(&xn, delta);
            if new.is_finite() && new <= current {
                improved = (xn - x).norm() > 1e-7;
                x = xn;
                current = new;
                mu = (mu / 3.0).max(1e-12);
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    x
}

/// Principal frame of the antenna positions.
pub(super) struct Aperture {
    pub(super) centre: Vector3<f64>,
    /// Columns: principal axes, largest spread first.
    axes: Matrix3<f64>,
    /// Spread along each axis (RMS), m.
    pub(super) spread: [f64; 3],
}

impl Aperture {
    pub(super) fn of(pos: &[Vector3<f64>]) -> Aperture {
        let n = pos.len().max(1) as f64;
        let centre = pos.iter().fold(Vector3::zeros(), |a, p| a + p) / n;
        let mut cov = Matrix3::zeros();
        for p in pos {
            let v = p - centre;
            cov += v * v.transpose();
        }
        cov /= n;
        let eig = cov.symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|a, b| eig.eigenvalues[*b].total_cmp(&eig.eigenvalues[*a]));
        let mut axes = Matrix3::zeros();
        let mut spread = [0.0; 3];
        for (j, &o) in order.iter().enumerate() {
            axes.set_column(j, &eig.eigenvectors.column(o));
            spread[j] = eig.eigenvalues[o].max(0.0).sqrt();
        }
        Aperture {
            centre,
            axes,
            spread,
        }
    }

    /// Axes with a spread of at least `min_m`.
    pub(super) fn rank(&self, min_m: f64) -> usize {
        self.spread.iter().filter(|s| **s >= min_m).count()
    }
}

/// Closed-form start from the unwrapped runs (module doc, step 2).
///
/// Within run `s`, `d_i = r_s + u_i` with `u_i` known, so
/// `|x − p_i|² = (r_s + u_i)²`, which is linear in the aperture
/// coordinates `a` of `x`, `r_s` and `q_s = r_s² − |x − c|²`:
/// `−2 a·p̂_i − 2 r_s u_i − q_s = u_i² − |p̂_i|²` (`p̂` the antenna position in
/// the aperture frame). The per-run unknowns are eliminated (Schur
/// complement), so the cost is linear in the reads. The offset from the
/// aperture's span, `|x_⊥|² = r_s² − q_s − |a|²`, is the median over runs;
/// its direction is not observed (mirror image, or a circle around a
/// rail), so candidates are returned for the hologram to choose from.
pub(super) fn linear_candidates(
    set: &ReadSet,
    runs: &[Segment],
    ap: &Aperture,
    rank: usize,
) -> Vec<Vector3<f64>> {
    let mask = Vector3::from_fn(|j, _| if j < rank { 1.0 } else { 0.0 });
    let local = |p: &Vector3<f64>| (ap.axes.transpose() * (p - ap.centre)).component_mul(&mask);
    let mut m = Matrix3::zeros();
    let mut v = Vector3::zeros();
    struct RunSums {
        b: nalgebra::Matrix2<f64>,
        c: nalgebra::Matrix3x2<f64>,
        yb: nalgebra::Vector2<f64>,
    }
    let mut sums = Vec::with_capacity(runs.len());
    for run in runs {
        let mut s = RunSums {
            b: nalgebra::Matrix2::zeros(),
            c: nalgebra::Matrix3x2::zeros(),
            yb: nalgebra::Vector2::zeros(),
        };
        let mut a_sum = Matrix3::zeros();
        let mut ya = Vector3::zeros();
        for (j, i) in run.range.clone().enumerate() {
            let p = local(&set.pos[i]);
            let u = run.du[j];
            let ai = -2.0 * p;
            let bi = nalgebra::Vector2::new(-2.0 * u, -1.0);
            let y = u * u - p.norm_squared();
            let w = set.w[i];
            a_sum += w * ai * ai.transpose();
            ya += w * y * ai;
            s.b += w * bi * bi.transpose();
            s.c += w * ai * bi.transpose();
            s.yb += w * y * bi;
        }
        let Some(binv) = s.b.try_inverse() else {
            continue;
        };
        if !binv.iter().all(|e| e.is_finite()) {
            continue;
        }
        m += a_sum - s.c * binv * s.c.transpose();
        v += ya - s.c * binv * s.yb;
        s.b = binv;
        sums.push(s);
    }
    if sums.is_empty() {
        return Vec::new();
    }
    for j in rank..3 {
        for i in 0..3 {
            m[(i, j)] = 0.0;
            m[(j, i)] = 0.0;
        }
        m[(j, j)] = 1.0;
        v[j] = 0.0;
    }
    let Some(a) = m.lu().solve(&v) else {
        return Vec::new();
    };
    if !a.iter().all(|e| e.is_finite()) {
        return Vec::new();
    }
    let mut perp2: Vec<f64> = sums
        .iter()
        .map(|s| {
            let z = s.b * (s.yb - s.c.transpose() * a);
            z[0] * z[0] - z[1] - a.norm_squared()
        })
        .filter(|v| v.is_finite())
        .collect();
    perp2.sort_by(f64::total_cmp);
    let rho = perp2
        .get(perp2.len() / 2)
        .map_or(0.0, |v| v.max(0.0).sqrt());
    let base = ap.centre + ap.axes * a;
    let e = |j: usize| ap.axes.column(j).into_owned();
    match rank {
        3 => vec![base],
        2 => vec![base + e(2) * rho, base - e(2) * rho],
        _ => (0..16)
            .map(|q| {
                let t = f64::from(q) * TAU / 16.0;
                base + (e(1) * t.cos() + e(2) * t.sin()) * rho
            })
            .collect(),
    }
}
