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
/// - the residuals as a single look, `(M⁻¹)_aa Σ w r²`: the largest bias
///   that an error pattern with the residuals' energy can cause (by
///   Cauchy-Schwarz, `|δ_a| ≤ sqrt((M⁻¹)_aa · eᵀWe)` for the bias
///   `δ = M⁻¹ JᵀW e` of a systematic phase error `e`). Multipath, tag
///   coupling and tracking drift make such patterns, and a share of the
///   residuals that persists over the aperture biases the fit as one
///   observation would; how large a share cannot be told from one pass
///   (the lag-1 correlation sees only what persists from hop to hop), so
///   the whole is counted. It was `ρ₁ Σ w r²` with `ρ₁` along each
///   channel: zero on a store walk, whose channels are read once or twice
///   per tag, which left 8 % of a store's unflagged sar rows inside their
///   95 % ellipsoids (75 % with this term).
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
            let w = cfg.loss.weight(res) * set.w[i];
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
        // The residuals as one look: the largest bias an error pattern
        // of their energy can cause.
        let persistent = inv[(a, a)] * n.wr2;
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

/// Pooled lag-1 autocorrelation of the wrapped residuals, clamped to
/// `[0, 0.98]`: along each offset group's reads in time order (the reads
/// of every channel that shares the group's offset, interleaved as the
/// reader hopped), or along each channel when the set has no read times.
/// A channel with its own offset and one or two reads has no neighbour in
/// time to correlate with; with the reader's offsets known, every channel
/// shares the tag's one group and the residual pattern that persists from
/// hop to hop (multipath, drift) shows across channels.
fn residual_correlation(set: &ReadSet, s: f64, x: &Vector3<f64>, c: &[f64]) -> f64 {
    let res = |f: usize, i: usize| {
        wrap(set.phase[i] - s * set.k[f] * (x - set.pos[i]).norm() - c[set.group[f]])
    };
    let (mut num, mut den) = (0.0, 0.0);
    let mut lag = |seq: &mut dyn Iterator<Item = f64>| {
        let mut prev: Option<f64> = None;
        for r in seq {
            den += r * r;
            if let Some(p) = prev {
                num += p * r;
            }
            prev = Some(r);
        }
    };
    if set.t.len() == set.len() {
        let mut seq: Vec<(f64, f64)> = Vec::new();
        for (_, chans) in set.groups() {
            seq.clear();
            for f in chans {
                seq.extend(set.ranges[f].clone().map(|i| (set.t[i], res(f, i))));
            }
            seq.sort_by(|a, b| a.0.total_cmp(&b.0));
            lag(&mut seq.iter().map(|e| e.1));
        }
    } else {
        for (f, r) in set.ranges.iter().enumerate() {
            lag(&mut r.clone().map(|i| res(f, i)));
        }
    }
    if den > 0.0 {
        (num / den).clamp(0.0, 0.98)
    } else {
        0.0
    }
}
