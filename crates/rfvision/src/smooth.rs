//! Gaussian smoothing as normalized convolution (Knutsson and Westin 1993):
//! `S = G * (w v) / G * w`, with certainty `w` (1 where a value is known,
//! 0 where not). Unknown cells neither darken nor brighten their
//! neighbours, and a constant image stays constant whatever is missing.

/// Half-width of the kernel in standard deviations.
const TRUNCATE_SIGMAS: f64 = 3.0;

/// Below this normalized certainty (relative to a kernel full of known
/// cells) a smoothed cell is unknown: it is farther than the kernel's reach
/// from any known cell.
const MIN_CERTAINTY: f64 = 1e-9;

/// Unnormalized 1D Gaussian kernel `exp(-k² / 2 sigma²)`, `k = -r..=r`.
fn kernel(sigma_cells: f64) -> Vec<f64> {
    if sigma_cells.is_nan() || sigma_cells <= 0.0 {
        return vec![1.0];
    }
    let r = (TRUNCATE_SIGMAS * sigma_cells).ceil() as i64;
    (-r..=r)
        .map(|k| (-(k * k) as f64 / (2.0 * sigma_cells * sigma_cells)).exp())
        .collect()
}

/// Convolve each row (`axis_x`) or column of a `nx x ny` row-major array
/// with `k` (centred), truncating at the border (no padding).
fn convolve_axis(src: &[f64], nx: usize, ny: usize, k: &[f64], axis_x: bool) -> Vec<f64> {
    let r = (k.len() / 2) as isize;
    let mut out = vec![0.0; src.len()];
    let (n_along, n_across) = if axis_x { (nx, ny) } else { (ny, nx) };
    for a in 0..n_across {
        for i in 0..n_along as isize {
            let mut s = 0.0;
            let lo = (i - r).max(0);
            let hi = (i + r).min(n_along as isize - 1);
            for j in lo..=hi {
                let idx = if axis_x {
                    a * nx + j as usize
                } else {
                    j as usize * nx + a
                };
                s += k[(j - i + r) as usize] * src[idx];
            }
            let idx = if axis_x {
                a * nx + i as usize
            } else {
                i as usize * nx + a
            };
            out[idx] = s;
        }
    }
    out
}

/// Normalized convolution of a `nx x ny` row-major grid (`index = y ·
/// nx + x`) with a separable Gaussian of `sigma_x_cells`, `sigma_y_cells`
/// (0: no smoothing along that axis). `values` where `weights == 0` are
/// ignored (they may be NaN). Returns the smoothed values, NaN where no
/// known cell is within reach.
pub fn normalized_convolution(
    values: &[f64],
    weights: &[f64],
    nx: usize,
    ny: usize,
    sigma_x_cells: f64,
    sigma_y_cells: f64,
) -> Vec<f64> {
    debug_assert_eq!(values.len(), nx * ny);
    debug_assert_eq!(weights.len(), nx * ny);
    let wv: Vec<f64> = values
        .iter()
        .zip(weights)
        .map(|(v, w)| if *w > 0.0 { v * w } else { 0.0 })
        .collect();
    let w: Vec<f64> = weights.iter().map(|w| w.max(0.0)).collect();
    let (kx, ky) = (kernel(sigma_x_cells), kernel(sigma_y_cells));
    let peak: f64 = kx.iter().sum::<f64>() * ky.iter().sum::<f64>();
    let num = convolve_axis(&convolve_axis(&wv, nx, ny, &kx, true), nx, ny, &ky, false);
    let den = convolve_axis(&convolve_axis(&w, nx, ny, &kx, true), nx, ny, &ky, false);
    num.iter()
        .zip(&den)
        .map(|(n, d)| {
            if *d > MIN_CERTAINTY * peak {
                n / d
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// Normalized Gaussian smoothing of scattered 1D samples `(x, y)` at their
/// own abscissae (irregular spacing), `sigma` in the units of `x`. O(n²):
/// meant for a scan line of at most a few thousand distinct bearings.
pub fn smooth_scattered(x: &[f64], y: &[f64], sigma: f64) -> Vec<f64> {
    if sigma.is_nan() || sigma <= 0.0 {
        return y.to_vec();
    }
    let reach = TRUNCATE_SIGMAS * sigma;
    x.iter()
        .map(|xi| {
            let (mut n, mut d) = (0.0, 0.0);
            for (xj, yj) in x.iter().zip(y) {
                let dx = xj - xi;
                if dx.abs() <= reach {
                    let w = (-dx * dx / (2.0 * sigma * sigma)).exp();
                    n += w * yj;
                    d += w;
                }
            }
            n / d
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_stays_flat_with_holes() {
        let (nx, ny) = (40, 25);
        let mut v = vec![-55.0; nx * ny];
        let mut w = vec![1.0; nx * ny];
        // Holes: a block and a scatter, values there are garbage.
        for y in 5..12 {
            for x in 10..30 {
                w[y * nx + x] = 0.0;
                v[y * nx + x] = f64::NAN;
            }
        }
        for i in (0..nx * ny).step_by(7) {
            w[i] = 0.0;
            v[i] = 1e6;
        }
        let s = normalized_convolution(&v, &w, nx, ny, 7.0, 7.0);
        for x in &s {
            assert!((x + 55.0).abs() < 1e-9, "{x}");
        }
    }

    #[test]
    fn far_from_data_is_unknown_and_impulse_spreads_as_a_gaussian() {
        let (nx, ny) = (60, 1);
        let mut v = vec![0.0; nx];
        let mut w = vec![0.0; nx];
        w[0] = 1.0;
        v[0] = 3.0;
        let s = normalized_convolution(&v, &w, nx, ny, 2.0, 0.0);
        assert_eq!(s[0], 3.0);
        assert_eq!(s[6], 3.0); // within 3 sigma: extrapolated
        assert!(s[7].is_nan());
        // Plain Gaussian blur where every cell is known.
        let mut v = vec![0.0; nx];
        v[30] = 1.0;
        let w = vec![1.0; nx];
        let s = normalized_convolution(&v, &w, nx, ny, 2.0, 0.0);
        let k = kernel(2.0);
        let sum: f64 = k.iter().sum();
        assert!((s[30] - 1.0 / sum).abs() < 1e-12);
        assert!((s[32] - (-0.5f64).exp() / sum).abs() < 1e-12);
    }

    #[test]
    fn scattered_smoothing_of_a_constant_is_constant() {
        let x = [0.0, 0.1, 0.35, 0.4, 1.0];
        let y = [2.0; 5];
        for v in smooth_scattered(&x, &y, 0.2) {
            assert!((v - 2.0).abs() < 1e-12);
        }
    }
}
