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

/// A complex normal `z` with `E|z|^2 = 1` from a key: `|z|^2` exponential,
/// the phase uniform. Returns `(re, im)`.
pub fn complex_normal(k: u64) -> (f64, f64) {
    let u1 = uniform(mix(k ^ 0x5151)).max(1e-300);
    let u2 = uniform(mix(k ^ 0xA3A3));
    let r = (-u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    (r * c, r * s)
}

/// A smooth complex normal field over space with unit mean power: keyed
/// complex normals ([`complex_normal`]) on a grid of `cell_m` keyed by
/// (seed, `parts`, grid index), trilinearly blended at `p` and divided by
/// the root of the summed squared weights (a sum of independent complex
/// normals, so still `E|z|^2 = 1` everywhere). Returns `(re, im)`.
pub fn smooth_complex_normal(seed: u64, parts: [u64; 3], p: [f64; 3], cell_m: f64) -> (f64, f64) {
    let g = [p[0] / cell_m, p[1] / cell_m, p[2] / cell_m];
    let i0 = [g[0].floor(), g[1].floor(), g[2].floor()];
    let f = [g[0] - i0[0], g[1] - i0[1], g[2] - i0[2]];
    let base = key(seed, &parts);
    let (mut re, mut im, mut w2) = (0.0, 0.0, 0.0);
    for c in 0..8u32 {
        let mut w = 1.0;
        let mut k = base;
        for (d, fd) in f.iter().enumerate() {
            let bit = (c >> d) & 1;
            w *= if bit == 1 { *fd } else { 1.0 - fd };
            k = mix(k ^ mix((i0[d] as i64 + i64::from(bit)) as u64));
        }
        if w == 0.0 {
            continue;
        }
        let (zr, zi) = complex_normal(k);
        re += w * zr;
        im += w * zi;
        w2 += w * w;
    }
    let n = w2.sqrt().max(1e-300);
    (re / n, im / n)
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

    #[test]
    fn complex_normal_has_unit_power_and_no_mean() {
        let n = 40000;
        let (mut p, mut mr, mut mi) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let (r, im) = complex_normal(key(3, &[i]));
            p += r * r + im * im;
            mr += r;
            mi += im;
        }
        let n = n as f64;
        assert!((p / n - 1.0).abs() < 0.02, "power {}", p / n);
        assert!((mr / n).abs() < 0.01 && (mi / n).abs() < 0.01);
    }

    #[test]
    fn smooth_field_has_unit_power_is_continuous_and_keyed() {
        let mut p = 0.0;
        let n = 20000;
        for i in 0..n {
            // Off-grid points, spread over many cells.
            let x = [
                0.137 * i as f64,
                0.071 * (i % 97) as f64,
                0.29 * (i % 13) as f64,
            ];
            let (r, im) = smooth_complex_normal(5, [1, 2, 3], x, 0.16);
            p += r * r + im * im;
        }
        assert!((p / n as f64 - 1.0).abs() < 0.05, "power {}", p / n as f64);
        let a = smooth_complex_normal(5, [1, 2, 3], [0.5, 0.2, 1.0], 0.16);
        let b = smooth_complex_normal(5, [1, 2, 3], [0.5001, 0.2, 1.0], 0.16);
        assert!((a.0 - b.0).abs() + (a.1 - b.1).abs() < 0.01);
        assert_eq!(
            a,
            smooth_complex_normal(5, [1, 2, 3], [0.5, 0.2, 1.0], 0.16)
        );
        assert_ne!(
            a,
            smooth_complex_normal(6, [1, 2, 3], [0.5, 0.2, 1.0], 0.16)
        );
    }
}
