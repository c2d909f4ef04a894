//! Counter-based randomness: a value per (seed, stream, index...) that does
//! not depend on evaluation order, so parallel loops stay deterministic.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// SplitMix64 finaliser (Steele, Lea & Flood 2014).
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A hash of the seed and a tuple of keys.
pub fn key(seed: u64, parts: &[u64]) -> u64 {
    parts.iter().fold(mix(seed), |h, p| mix(h ^ mix(*p)))
}

/// A uniform in `[0, 1)` from a key.
pub fn uniform(k: u64) -> f64 {
    (k >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal from a key (Box-Muller).
pub fn normal(k: u64) -> f64 {
    let u1 = uniform(mix(k ^ 0x5151)).max(1e-300);
    let u2 = uniform(mix(k ^ 0xA3A3));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A standard normal truncated to `[-3, 3]` (redrawn, not clamped).
pub fn normal_trunc3(k: u64) -> f64 {
    let mut k = k;
    loop {
        let z = normal(k);
        if z.abs() <= 3.0 {
            return z;
        }
        k = mix(k);
    }
}

/// A seeded generator for a stream.
pub fn rng(seed: u64, parts: &[u64]) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(key(seed, parts))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_moments() {
        let n = 20000;
        let xs: Vec<f64> = (0..n).map(|i| normal(key(7, &[i]))).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
        assert!((0..1000).all(|i| normal_trunc3(key(1, &[i])).abs() <= 3.0));
    }
}
