//! How much a hologram peak of [`super`] says: its false-alarm
//! probability against phases that carry no information, the least
//! probability that noise made it, the coherence beyond chance, and the
//! comparable peaks that make a tag ambiguous.

use nalgebra::Vector3;

use super::{ReadSet, Solution};
use crate::steps::Region;

/// The least probability that a peak of false-alarm probability (p-value)
/// `p` was made by noise, with even prior odds: the lower bound
/// `B = −e p ln p` (for `p < 1/e`) on the Bayes factor of the null
/// (Sellke, Bayarri and Berger 2001, "Calibration of p values for testing
/// precise null hypotheses"), as `B / (1 + B)`; 1 from `p = 1/e` on, where
/// the peak carries no evidence. A p-value is not that probability: under
/// noise alone it is uniform, so `p = 0.05` still leaves at least 29 %.
pub(super) fn null_weight(p: f64) -> f64 {
    if p.is_nan() || p <= 0.0 {
        return 0.0;
    }
    if p >= (-1.0f64).exp() {
        return 1.0;
    }
    let b = -std::f64::consts::E * p * p.ln();
    b / (1.0 + b)
}

/// The hologram coherence `h` with what chance gives (`h0`, see
/// [`ReadSet::chance_coherence`]) taken out: `(h − h0) / (1 − h0)`, 0 when
/// chance explains everything (every channel read once and its own offset).
pub(super) fn chance_corrected(h: f64, h0: f64) -> f64 {
    if h0 < 1.0 - 1e-9 {
        ((h - h0) / (1.0 - h0)).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// The probability that phases carrying no information give a hologram
/// peak as high as the one at `x` somewhere in `region`.
///
/// Per offset group `g` of `n_g ≥ 2` entries, `T_g = |Σ w e^{jθ}|² / Σ w²`
/// at `x` is exponential with mean 1 when the phases are uniform
/// (Rayleigh), so `T = Σ T_g` is Gamma(`G`, 1) over the `G` groups; the
/// search looked at about `M = Π (extent / (λ/4))` independent cells of the
/// free axes (the hologram decorrelates over a quarter wavelength), so the
/// false-alarm probability is `min(1, M · P(Gamma(G, 1) > T))` (a union
/// bound: the look-elsewhere effect of a global search).
pub(super) fn false_alarm(
    set: &ReadSet,
    s: f64,
    x: &Vector3<f64>,
    region: &Region,
    free: [bool; 3],
    lambda_min: f64,
) -> f64 {
    let mut t = 0.0;
    let mut groups = 0usize;
    for (_, chans) in set.groups() {
        let (mut re, mut im, mut w2, mut n) = (0.0f64, 0.0f64, 0.0, 0usize);
        for f in chans {
            let sk = s * set.k[f];
            for i in set.ranges[f].clone() {
                let (sn, cs) = (set.phase[i] - sk * (x - set.pos[i]).norm()).sin_cos();
                re += set.w[i] * cs;
                im += set.w[i] * sn;
                w2 += set.w[i] * set.w[i];
                n += 1;
            }
        }
        if n >= 2 && w2 > 0.0 {
            t += (re * re + im * im) / w2;
            groups += 1;
        }
    }
    if groups == 0 {
        return 1.0;
    }
    let size = region.size();
    let cell = lambda_min / 4.0;
    let ln_m: f64 = (0..3)
        .filter(|a| free[*a])
        .map(|a| (size[a] / cell).max(1.0).ln())
        .sum();
    (ln_m + ln_gamma_sf(groups, t)).min(0.0).exp()
}

/// `ln P(X > t)` for `X` ~ Gamma(`k`, 1), `k` a positive integer:
/// `P = e^{−t} Σ_{i<k} t^i / i!` (log-sum-exp over the terms).
fn ln_gamma_sf(k: usize, t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    let lt = t.ln();
    let mut terms = Vec::with_capacity(k);
    let mut ln_fact = 0.0;
    for i in 0..k {
        if i > 0 {
            ln_fact += (i as f64).ln();
        }
        terms.push(i as f64 * lt - ln_fact);
    }
    let m = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = terms.iter().map(|v| (v - m).exp()).sum();
    (-t + m + sum.ln()).min(0.0)
}

/// Comparable peaks of one solution.
pub(super) struct Ambiguity {
    /// The comparable peaks `(H, position)`, the kept one first.
    pub(super) at: Vec<(f64, Vector3<f64>)>,
    /// The standard error of a peak's `H`, `sqrt((1 − H²) / 2n)`.
    pub(super) se: f64,
}

impl Ambiguity {
    /// Largest distance from `x` to a comparable peak, m.
    pub(super) fn spread_from(&self, x: &Vector3<f64>) -> f64 {
        self.at
            .iter()
            .map(|(_, p)| (p - x).norm())
            .fold(0.0, f64::max)
    }

    /// Per axis, half the largest offset from `x` to a comparable peak: the
    /// sigma that puts them inside the 95 % ellipsoid.
    pub(super) fn half_spread_from(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.at
            .iter()
            .fold(Vector3::zeros(), |h, (_, p)| h.sup(&((p - x).abs() / 2.0)))
    }

    /// The most probable peak under an independent Gaussian estimate
    /// `(g, gs)` (mean, per-axis sigma): each peak's log weight is its
    /// hologram's deficit to the highest, `−ΔH² / (2 · 2 se²)` (the
    /// difference of two estimates of standard error `se`), plus the
    /// Gaussian's `−m² / 2` (`m` the per-axis Mahalanobis distance). Where
    /// the phase tells the peaks apart the hologram decides; where it does
    /// not, the estimate does.
    pub(super) fn most_probable(&self, g: &Vector3<f64>, gs: &Vector3<f64>) -> Vector3<f64> {
        let top = self
            .at
            .iter()
            .map(|(h, _)| *h)
            .fold(f64::NEG_INFINITY, f64::max);
        let var = 2.0 * self.se.max(1e-6).powi(2);
        let score = |(h, p): &(f64, Vector3<f64>)| {
            let m2 = (p - g)
                .component_div(&gs.map(|v| v.max(1e-6)))
                .norm_squared();
            -(top - h).powi(2) / (2.0 * var) - m2 / 2.0
        };
        self.at
            .iter()
            .max_by(|a, b| score(a).total_cmp(&score(b)))
            .map_or(*g, |(_, p)| *p)
    }
}

/// The refined candidates whose hologram is within the noise of the kept
/// one's (three standard errors of a mean resultant of `n` reads,
/// `sqrt((1 − H²) / 2n)`, `n` the reads beyond the offsets; at least 0.02)
/// and farther than 2 cm from every other peak: `None` when the kept peak
/// stands alone. Candidates behind the antennas do not count when the kept
/// one is in front.
pub(super) fn ambiguity(sol: &Solution, set: &ReadSet, min_front: f64) -> Option<Ambiguity> {
    let best = sol.fit.position;
    let h = sol.coherence;
    let n = set.len().saturating_sub(set.n_groups).max(1) as f64;
    let se = ((1.0 - h * h).max(0.0) / (2.0 * n)).sqrt();
    let margin = (3.0 * se).max(0.02);
    let front = set.frontness(&best) >= min_front;
    let mut at = vec![(h, best)];
    for (hc, p) in &sol.candidates {
        if *hc < h - margin || at.iter().any(|(_, q)| (p - q).norm() < 0.02) {
            continue;
        }
        if front && set.frontness(p) < min_front {
            continue;
        }
        at.push((*hc, *p));
    }
    (at.len() > 1).then_some(Ambiguity { at, se })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_survival_matches_closed_forms() {
        for t in [0.1, 1.0, 5.0, 40.0] {
            assert!((ln_gamma_sf(1, t) + t).abs() < 1e-12);
            assert!((ln_gamma_sf(2, t) - (-t + (1.0 + t).ln())).abs() < 1e-12);
            assert!((ln_gamma_sf(3, t) - (-t + (1.0 + t + t * t / 2.0).ln())).abs() < 1e-12);
        }
        assert_eq!(ln_gamma_sf(4, 0.0), 0.0);
        // Many groups: the mean of Gamma(k, 1) is k, survival about half.
        let p = ln_gamma_sf(200, 200.0).exp();
        assert!((p - 0.5).abs() < 0.03, "{p}");
    }

    #[test]
    fn chance_correction_is_zero_when_chance_explains_all() {
        assert_eq!(chance_corrected(1.0, 1.0), 0.0);
        assert!((chance_corrected(0.6, 0.2) - 0.5).abs() < 1e-12);
        assert_eq!(chance_corrected(0.1, 0.2), 0.0);
    }

    #[test]
    fn null_weight_follows_the_p_value_calibration() {
        // -e p ln p at p = 0.05: 0.4072, so 0.2894.
        assert!((null_weight(0.05) - 0.2894).abs() < 1e-3);
        assert!((null_weight(0.01) - 0.1113).abs() < 1e-3);
        assert_eq!(null_weight(0.5), 1.0);
        assert_eq!(null_weight(0.0), 0.0);
        // Increasing in p up to 1/e, where it meets 1/2 ... and then 1.
        let mut last = 0.0;
        for i in 1..36 {
            let w = null_weight(f64::from(i) * 0.01);
            assert!(w > last, "{i}");
            last = w;
        }
        assert!(last <= 0.5 + 1e-9);
    }
}
