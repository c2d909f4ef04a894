//! The position sigma of [`super`] ("Sigma" in its doc): model covariance,
//! cluster-robust sandwich and the persistent share of the residuals.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};

use super::refine::{Fit, Normal, axis_mask};
use super::{ReadSet, SarConfig, wrap};

/// Position sigma of a refined fit (module doc, "Sigma"): per axis the
/// largest of
/// - the AR(1)-inflated model covariance, `(M⁻¹)_aa σ̂² (1 + ρ₁)/(1 − ρ₁)`;
/// - the cluster-robust sandwich `M⁻¹ (Σ_c g_c g_cᵀ) M⁻¹ · C/(C − 1)`, `g_c`
///   the score of the reads whose antenna lies in cluster `c` (voxels of
///   `cluster_m`): multipath and tracking errors are alike for reads taken
///   at nearly the same place, whatever the channel;
/// - the persistent part of the residuals as a single look,
///   `(M⁻¹)_aa Σ w r² · ρ₁`: a share `ρ₁` of the residual variance carries
///   over from read to read (multipath, tracking drift), and a pattern
///   that persists along the whole aperture biases the fit as one
///   observation would. Zero for white residuals; measured per axis, it
///   brings the share of errors within 2 sigma to 0.79-0.94 on the
///   simulated retail-rack and shelf-markers scans and on the AdaRF rails
///   (0.14-0.72 without it).
///
/// `M` is the position block of the Schur complement.
pub(super) fn fit_sigma(
    set: &ReadSet,
    s: f64,
    fit: &Fit,
    free: [bool; 3],
    cfg: &SarConfig,
    cluster_m: f64,
) -> Option<Vector3<f64>> {
    let mask = axis_mask(free);
    let (x, c) = (fit.position, &fit.offsets);
    let n = Normal::build(set, s, &x, c, &mask, cfg.loss);
    let np = free.iter().filter(|f| **f).count() + c.len();
    let dof = set.len().saturating_sub(np).max(1) as f64;
    let rho = residual_correlation(set, s, &x, c);
    // Correlated residuals carry less information than their count says:
    // the AR(1) variance inflation (1 + rho) / (1 - rho).
    let s2 = n.wr2 / dof * (1.0 + rho) / (1.0 - rho);
    let (m, _, _) = n.reduced(0.0, &mask);
    let inv = m.try_inverse()?;
    // Scores per cluster, with the offsets profiled out: the position
    // Jacobian minus its weighted mean over the offset group.
    let mut clusters: BTreeMap<[i64; 3], Vector3<f64>> = BTreeMap::new();
    for (f, r) in set.ranges.iter().enumerate() {
        let sk = s * set.k[f];
        let g = set.group[f];
        let mean_j = if n.acc[g] > 0.0 {
            -n.axc[g] / n.acc[g]
        } else {
            Vector3::zeros()
        };
        for i in r.clone() {
            let v = x - set.pos[i];
            let d = v.norm().max(1e-9);
            let res = wrap(set.phase[i] - sk * d - c[g]);
            let w = cfg.loss.eval(res).0 * set.w[i];
            let j = (v * (-sk / d)).component_mul(&mask) - mean_j;
            let key = set.pos[i].map(|e| (e / cluster_m).floor() as i64);
            *clusters
                .entry([key.x, key.y, key.z])
                .or_insert_with(Vector3::zeros) += (w * res) * j;
        }
    }
    let nclu = clusters.len() as f64;
    let mut meat = Matrix3::zeros();
    for g in clusters.values() {
        meat += g * g.transpose();
    }
    let robust = (nclu > 1.0).then(|| inv * meat * inv.transpose() * (nclu / (nclu - 1.0)));
    let mut sig = Vector3::zeros();
    for a in (0..3).filter(|a| free[*a]) {
        let model = inv[(a, a)] * s2;
        // The persistent share of the residual variance as one look.
        let persistent = inv[(a, a)] * n.wr2 * rho;
        let v = robust
            .map_or(model, |r| model.max(r[(a, a)]))
            .max(persistent);
        if !(v.is_finite() && v >= 0.0) {
            return None;
        }
        sig[a] = v.sqrt();
    }
    Some(sig)
}

/// Pooled lag-1 autocorrelation of the wrapped residuals along each
/// channel (reads in time order), clamped to `[0, 0.98]`.
fn residual_correlation(set: &ReadSet, s: f64, x: &Vector3<f64>, c: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (f, r) in set.ranges.iter().enumerate() {
        let sk = s * set.k[f];
        let mut prev: Option<f64> = None;
        for i in r.clone() {
            let res = wrap(set.phase[i] - sk * (x - set.pos[i]).norm() - c[set.group[f]]);
            den += res * res;
            if let Some(p) = prev {
                num += p * res;
            }
            prev = Some(res);
        }
    }
    if den > 0.0 {
        (num / den).clamp(0.0, 0.98)
    } else {
        0.0
    }
}
