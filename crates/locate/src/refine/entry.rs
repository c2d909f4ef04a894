//! Which tags enter the adjustment, and where they start (module doc of
//! [`super`], "Start"): the tag constants and the channel offsets fitted
//! to the start positions by coordinate ascent, each tag's position and
//! constant then polished with the rig, trajectory and offsets held (a
//! damped Gauss-Newton on its own von Mises cost), and the coherence of
//! its reads at the polished position deciding its entry.

use nalgebra::{Matrix4, Vector3, Vector4};
use rayon::prelude::*;

use super::problem::{Problem, wrap};

/// Per read the phase left after the range to its tag at `x`,
/// `φ' − s k |x − p|`, with the antenna positions `ant` (per read).
pub(crate) fn left_phase(p: &Problem<'_>, ant: &[Vector3<f64>], x: &[Vector3<f64>]) -> Vec<f64> {
    p.obs
        .iter()
        .zip(ant)
        .map(|(o, a)| o.phase - p.sign * p.k[o.ch] * (x[o.tag] - a).norm())
        .collect()
}

/// Coordinate ascent on `Σ cos(left − c_f − a_t)` over the tag constants
/// `a` and the channel offsets `c` whose entry in `free` is true (each step
/// a circular mean in closed form, so the objective never decreases).
/// Channels still `None` in `c` are fitted whatever `free` says.
pub(crate) fn fit_constants(
    p: &Problem<'_>,
    left: &[f64],
    c: &mut [Option<f64>],
    free: &[bool],
    a: &mut [f64],
    iterations: usize,
) {
    let n_ch = c.len();
    for _ in 0..iterations {
        let mut acc = vec![(0.0f64, 0.0f64); a.len()];
        for (o, l) in p.obs.iter().zip(left) {
            if let Some(cf) = c[o.ch] {
                acc[o.tag].0 += (l - cf).cos();
                acc[o.tag].1 += (l - cf).sin();
            }
        }
        for (at, (re, im)) in a.iter_mut().zip(&acc) {
            if re.hypot(*im) > 0.0 {
                *at = im.atan2(*re);
            }
        }
        let mut acc = vec![(0.0f64, 0.0f64); n_ch];
        for (o, l) in p.obs.iter().zip(left) {
            acc[o.ch].0 += (l - a[o.tag]).cos();
            acc[o.ch].1 += (l - a[o.tag]).sin();
        }
        let mut moved: f64 = 0.0;
        for (f, (re, im)) in acc.iter().enumerate() {
            if (free[f] || c[f].is_none()) && re.hypot(*im) > 0.0 {
                let new = im.atan2(*re);
                moved = moved.max(c[f].map_or(f64::INFINITY, |old| wrap(new - old).abs()));
                c[f] = Some(new);
            }
        }
        if moved < 1e-9 {
            break;
        }
    }
}

/// Polish each tag's position and constant (`x`, `a`) with everything else
/// held: per tag in parallel, at most `iterations` damped Gauss-Newton
/// steps on `Σ (1 − cos r)` (curvature `max(cos r, 0)`, as the
/// adjustment), a step kept only when it lowers the cost. `by_tag`: the
/// reads of each tag; `ant`: per read the antenna position; `c`: per
/// channel the offset.
pub(crate) fn polish_tags(
    p: &Problem<'_>,
    by_tag: &[Vec<usize>],
    ant: &[Vector3<f64>],
    c: &[f64],
    x: &mut [Vector3<f64>],
    a: &mut [f64],
    iterations: usize,
) {
    let out: Vec<(Vector3<f64>, f64)> = by_tag
        .par_iter()
        .enumerate()
        .map(|(t, reads)| polish_one(p, reads, ant, c, x[t], a[t], iterations))
        .collect();
    for (t, (xt, at)) in out.into_iter().enumerate() {
        x[t] = xt;
        a[t] = at;
    }
}

fn polish_one(
    p: &Problem<'_>,
    reads: &[usize],
    ant: &[Vector3<f64>],
    c: &[f64],
    mut x: Vector3<f64>,
    mut a: f64,
    iterations: usize,
) -> (Vector3<f64>, f64) {
    if reads.len() < 4 {
        return (x, a);
    }
    let cost_at = |x: &Vector3<f64>, a: f64| -> f64 {
        reads
            .iter()
            .map(|&i| {
                let o = &p.obs[i];
                let r = o.phase - p.sign * p.k[o.ch] * (x - ant[i]).norm() - c[o.ch] - a;
                1.0 - r.cos()
            })
            .sum()
    };
    let mut cost = cost_at(&x, a);
    let mut mu = 1e-3;
    for _ in 0..iterations {
        let mut h = Matrix4::zeros();
        let mut g = Vector4::zeros();
        for &i in reads {
            let o = &p.obs[i];
            let diff = x - ant[i];
            let d = diff.norm().max(1e-9);
            let sk = p.sign * p.k[o.ch];
            let r = wrap(o.phase - sk * d - c[o.ch] - a);
            let u = diff / d;
            let j = Vector4::new(-sk * u.x, -sk * u.y, -sk * u.z, -1.0);
            h += r.cos().max(0.0) * j * j.transpose();
            g += r.sin() * j;
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut hd = h;
            for q in 0..4 {
                hd[(q, q)] += mu * h[(q, q)] + 1e-9;
            }
            let Some(step) = hd.try_inverse().map(|m| -(m * g)) else {
                break;
            };
            let xn = x + step.fixed_rows::<3>(0);
            let an = a + step[3];
            let cn = cost_at(&xn, an);
            if cn.is_finite() && cn < cost {
                let rel = (cost - cn) / cost.max(1e-300);
                x = xn;
                a = an;
                cost = cn;
                mu = (mu / 3.0).max(1e-9);
                improved = rel > 1e-7;
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    (x, wrap(a))
}
