//! Step 3 of [`super`]: Levenberg-Marquardt over the position and the
//! offsets (one per offset group: per channel, or one for the channels
//! whose reader offsets are known) on the wrapped phase residuals, with a
//! robust loss.

use nalgebra::{Matrix3, Vector3};

use super::{ReadSet, SarConfig, wrap};
use crate::steps::Region;

/// The loss on a wrapped phase residual `r` (scaled phase, rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PhaseLoss {
    /// `2 (1 − cos r)`: the negative log-likelihood of von Mises phase
    /// noise, so the optimum is the hologram's maximum; bounded (a read
    /// half a cycle off costs 4, like a 2 rad Gaussian residual) and smooth
    /// across the wrap. IRLS weight `sin r / r`.
    VonMises,
    /// Huber with this threshold, rad: quadratic, then linear.
    Huber(f64),
}

impl PhaseLoss {
    /// The IRLS weight at `r`.
    pub(super) fn weight(self, r: f64) -> f64 {
        match self {
            PhaseLoss::VonMises => {
                if r.abs() < 1e-6 {
                    1.0
                } else {
                    (r.sin() / r).max(0.0)
                }
            }
            PhaseLoss::Huber(delta) => huber(r, delta).0,
        }
    }

    /// The loss at `r`.
    pub(super) fn value(self, r: f64) -> f64 {
        match self {
            PhaseLoss::VonMises => 2.0 * (1.0 - r.cos()),
            PhaseLoss::Huber(delta) => huber(r, delta).1,
        }
    }
}

/// Huber weight (IRLS) and loss.
fn huber(r: f64, delta: f64) -> (f64, f64) {
    let a = r.abs();
    if a <= delta {
        (1.0, 0.5 * r * r)
    } else {
        (delta / a, delta * (a - 0.5 * delta))
    }
}

/// Outcome of the refinement.
pub(super) struct Fit {
    pub(super) position: Vector3<f64>,
    /// Offsets `c_g` per offset group, rad.
    pub(super) offsets: Vec<f64>,
    pub(super) sigma: Option<Vector3<f64>>,
}

/// Normal equations of the refinement at `(x, c)`, with the per-group
/// offsets kept apart for a Schur complement: every read touches the free
/// position axes and one offset.
pub(super) struct Normal {
    axx: Matrix3<f64>,
    gx: Vector3<f64>,
    pub(super) axc: Vec<Vector3<f64>>,
    pub(super) acc: Vec<f64>,
    gc: Vec<f64>,
    pub(super) wr2: f64,
}

impl Normal {
    pub(super) fn build(
        set: &ReadSet,
        s: f64,
        x: &Vector3<f64>,
        c: &[f64],
        mask: &Vector3<f64>,
        loss: PhaseLoss,
    ) -> Normal {
        let nc = set.n_groups;
        let mut n = Normal {
            axx: Matrix3::zeros(),
            gx: Vector3::zeros(),
            axc: vec![Vector3::zeros(); nc],
            acc: vec![0.0; nc],
            gc: vec![0.0; nc],
            wr2: 0.0,
        };
        for (f, r) in set.ranges.iter().enumerate() {
            let sk = s * set.k[f];
            let g = set.group[f];
            let (mut axc, mut acc, mut gc) = (Vector3::zeros(), 0.0, 0.0);
            for i in r.clone() {
                let v = x - set.pos[i];
                let d = v.norm().max(1e-9);
                let res = wrap(set.phase[i] - sk * d - c[g]);
                let w = loss.weight(res) * set.w[i];
                let jx = (v * (-sk / d)).component_mul(mask);
                n.axx += (w * jx) * jx.transpose();
                n.gx += (w * res) * jx;
                axc -= w * jx;
                acc += w;
                gc -= w * res;
                n.wr2 += w * res * res;
            }
            n.axc[g] += axc;
            n.acc[g] += acc;
            n.gc[g] += gc;
        }
        n
    }

    /// Position block of the Schur complement, damped by `mu`; fixed axes
    /// get an identity row so their step is zero.
    pub(super) fn reduced(
        &self,
        mu: f64,
        mask: &Vector3<f64>,
    ) -> (Matrix3<f64>, Vector3<f64>, Vec<f64>) {
        let mut m = self.axx;
        for a in 0..3 {
            m[(a, a)] += mu * self.axx[(a, a)] + 1e-12;
        }
        let acc: Vec<f64> = self.acc.iter().map(|v| v * (1.0 + mu) + 1e-12).collect();
        let mut rhs = -self.gx;
        for ((axc, gc), a) in self.axc.iter().zip(&self.gc).zip(&acc) {
            m -= axc * axc.transpose() / *a;
            rhs += axc * (gc / a);
        }
        for a in 0..3 {
            if mask[a] == 0.0 {
                for b in 0..3 {
                    m[(a, b)] = 0.0;
                    m[(b, a)] = 0.0;
                }
                m[(a, a)] = 1.0;
                rhs[a] = 0.0;
            }
        }
        (m, rhs, acc)
    }
}

/// 1 on the free axes, 0 on the fixed ones (a Jacobian mask).
pub(super) fn axis_mask(free: [bool; 3]) -> Vector3<f64> {
    Vector3::from_fn(|a, _| if free[a] { 1.0 } else { 0.0 })
}

/// Levenberg-Marquardt with IRLS on the robust loss (module doc, step 3).
pub(super) fn refine(
    set: &ReadSet,
    s: f64,
    start: Vector3<f64>,
    free: [bool; 3],
    region: &Region,
    cfg: &SarConfig,
) -> Fit {
    let mask = axis_mask(free);
    let nc = set.n_groups;
    let mut x = start;
    let mut c = set.offsets(s, &x);
    let loss = cfg.loss;
    let cost = |x: &Vector3<f64>, c: &[f64]| -> f64 {
        let mut sum = 0.0;
        for (f, r) in set.ranges.iter().enumerate() {
            let sk = s * set.k[f];
            let cg = c[set.group[f]];
            for i in r.clone() {
                let d = (x - set.pos[i]).norm();
                sum += set.w[i] * loss.value(wrap(set.phase[i] - sk * d - cg));
            }
        }
        sum
    };

    let mut mu = 1e-3;
    let mut current = cost(&x, &c);
    for _ in 0..cfg.max_iterations {
        let n = Normal::build(set, s, &x, &c, &mask, loss);
        let mut improved = false;
        for _ in 0..12 {
            let (m, rhs, acc) = n.reduced(mu, &mask);
            let Some(dx) = m.lu().solve(&rhs) else {
                mu *= 10.0;
                continue;
            };
            let xn = region.clamp(&(x + dx));
            let cn: Vec<f64> = (0..nc)
                .map(|f| wrap(c[f] + (-n.gc[f] - n.axc[f].dot(&dx)) / acc[f]))
                .collect();
            let new = cost(&xn, &cn);
            if new.is_finite() && new <= current {
                let moved = (xn - x).norm();
                let gain = current - new;
                x = xn;
                c = cn;
                current = new;
                mu = (mu / 3.0).max(1e-12);
                improved = moved > 1e-10 || gain > 1e-12 * current.max(1e-300);
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    Fit {
        position: x,
        offsets: c,
        sigma: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huber_is_quadratic_then_linear() {
        let (w, l) = huber(0.2, 0.5);
        assert!((w - 1.0).abs() < 1e-15 && (l - 0.02).abs() < 1e-15);
        let (w, l) = huber(2.0, 0.5);
        assert!((w - 0.25).abs() < 1e-12 && (l - 0.875).abs() < 1e-12);
    }
}
