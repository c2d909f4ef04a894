//! Each tag's weight in the adjustment: its reads counted as the
//! independent looks they are ([`super::RefineConfig::correlated_reads`]).

/// The variance inflation of the mean of a series with autocorrelated
/// terms, `1 + 2 Σ_k ρ_k` (its number of terms over its number of
/// independent ones), with the sum over lags cut where a pair of
/// consecutive autocorrelations first stops being positive, each pair
/// held at most the one before (Geyer's initial monotone sequence, as MCMC
/// effective sample sizes are estimated); within `[1, n]`.
pub(crate) fn variance_inflation(r: &[f64]) -> f64 {
    let n = r.len();
    if n < 4 {
        return 1.0;
    }
    let mean = r.iter().sum::<f64>() / n as f64;
    let x: Vec<f64> = r.iter().map(|v| v - mean).collect();
    let var = x.iter().map(|v| v * v).sum::<f64>();
    // A constant series (up to the rounding of its mean) has no
    // correlation to speak of.
    let scale = r.iter().map(|v| v * v).sum::<f64>();
    if !var.is_finite() || var <= (1e-12 * scale).max(0.0) {
        return 1.0;
    }
    let rho = |k: usize| x.iter().zip(&x[k..]).map(|(a, b)| a * b).sum::<f64>() / var;
    let mut sum = 0.0;
    let mut last = f64::INFINITY;
    let mut k = 1;
    while k + 1 < n / 2 {
        // Monotone as well as positive (Geyer's initial monotone
        // sequence): the noisy tail of the empirical autocorrelation
        // adds nothing then.
        let pair = (rho(k) + rho(k + 1)).min(last);
        if pair <= 0.0 {
            break;
        }
        sum += pair;
        last = pair;
        k += 2;
    }
    (1.0 + 2.0 * sum).clamp(1.0, n as f64)
}

#[cfg(test)]
mod tests {
    use super::variance_inflation;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// An AR(1) series `x_i = φ x_{i−1} + e_i`: the variance of its mean
    /// is `(1 + φ) / (1 − φ)` times that of independent terms.
    fn ar1(phi: f64, n: usize, seed: u64) -> Vec<f64> {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut x = 0.0;
        (0..n)
            .map(|_| {
                let e: f64 = StandardNormal.sample(&mut rng);
                x = phi * x + e;
                x
            })
            .collect()
    }

    #[test]
    fn variance_inflation_of_white_and_correlated_series() {
        for seed in 1..9 {
            let white = variance_inflation(&ar1(0.0, 4000, seed));
            assert!((1.0..1.3).contains(&white), "white noise: {white}");
            // φ = 0.9: 19; φ = 0.5: 3 (within 30 %; seeds 1-8 gave 16.6-22.8
            // and 2.62-3.62 from 4,000 terms).
            for (phi, want) in [(0.9, 19.0), (0.5, 3.0)] {
                let got = variance_inflation(&ar1(phi, 4000, seed));
                assert!(
                    (got / want - 1.0).abs() < 0.3,
                    "phi {phi}: {got}, want {want}"
                );
            }
        }
        // Degenerate series: no inflation, and never above the length.
        assert_eq!(variance_inflation(&[0.3; 50]), 1.0);
        assert_eq!(variance_inflation(&[1.0, -1.0]), 1.0);
        let ramp: Vec<f64> = (0..20).map(f64::from).collect();
        assert!(variance_inflation(&ramp) <= 20.0);
    }
}
