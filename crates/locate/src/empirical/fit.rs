//! Fitting one power level of [`super`] from its accumulated trials: the
//! logistic backbone, the RSSI fit, kernel pooling and shrinkage.

use std::collections::BTreeMap;

use nalgebra::{Matrix4, Matrix5, Vector4, Vector5};

use super::calibrate::{CalibrationError, CalibrationOptions};
use super::model::{PowerLevelModel, logistic_features, polar, sigmoid};
use super::{LOGISTIC_RIDGE, MAX_CELLS};

/// Trials of one power level that fell in one grid cell.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct CellAcc {
    /// Trials.
    pub(super) n: u64,
    /// Successes.
    pub(super) k: u64,
    /// Sum of the trials' positions in `A`.
    pub(super) pos_sum: [f64; 3],
    /// Reads with an RSSI.
    pub(super) rssi_n: u64,
    /// Sum of their RSSI, dBm.
    pub(super) rssi_sum: f64,
    /// Sum of their positions in `A`.
    pub(super) rssi_pos_sum: [f64; 3],
}

/// Everything accumulated for one power level.
#[derive(Debug, Default)]
pub(super) struct LevelAcc {
    /// Σ tx over trials (for the level's mean power).
    pub(super) tx_sum: f64,
    /// Cells by integer index `floor(p_A / cell)`, in key order, so every
    /// sum over them is taken in one fixed order (the same model.json on
    /// every run).
    pub(super) cells: BTreeMap<[i64; 3], CellAcc>,
    /// RSSI normal equations `Σ f fᵀ`, `Σ f v`, `Σ v²`, count.
    pub(super) ata: Matrix4<f64>,
    pub(super) atb: Vector4<f64>,
    pub(super) btb: f64,
    pub(super) m: u64,
}

/// `ln(1 + e^x)` without overflow.
fn softplus(x: f64) -> f64 {
    if x > 30.0 { x } else { x.exp().ln_1p() }
}

/// Maximum-likelihood binomial logistic fit (`k` successes of `n` trials
/// at features `x`) with a ridge on the non-intercept terms: Newton steps
/// on the penalized log-likelihood, halved until it improves.
fn fit_logistic(data: &[(Vector5<f64>, f64, f64)]) -> [f64; 5] {
    let n: f64 = data.iter().map(|d| d.1).sum();
    let k: f64 = data.iter().map(|d| d.2).sum();
    let p0 = ((k + 0.5) / (n + 1.0)).clamp(1e-6, 1.0 - 1e-6);
    let mut beta = Vector5::new((p0 / (1.0 - p0)).ln(), 0.0, 0.0, 0.0, 0.0);
    let penalty = |b: &Vector5<f64>| 0.5 * LOGISTIC_RIDGE * b.rows(1, 4).norm_squared();
    let objective = |b: &Vector5<f64>| -> f64 {
        data.iter()
            .map(|(x, n, k)| {
                let eta = b.dot(x);
                k * eta - n * softplus(eta)
            })
            .sum::<f64>()
            - penalty(b)
    };
    let mut ll = objective(&beta);
    for _ in 0..100 {
        let mut grad = Vector5::zeros();
        let mut hess = Matrix5::zeros();
        for (x, n, k) in data {
            let mu = sigmoid(beta.dot(x));
            grad += x * (k - n * mu);
            let w = (n * mu * (1.0 - mu)).max(1e-12);
            hess += x * x.transpose() * w;
        }
        for j in 1..5 {
            grad[j] -= LOGISTIC_RIDGE * beta[j];
            hess[(j, j)] += LOGISTIC_RIDGE;
        }
        hess[(0, 0)] += 1e-9;
        let Some(step) = hess.cholesky().map(|c| c.solve(&grad)) else {
            break;
        };
        let mut t = 1.0;
        let mut improved = false;
        for _ in 0..30 {
            let cand = beta + step * t;
            let l = objective(&cand);
            if l.is_finite() && l >= ll {
                let gain = l - ll;
                beta = cand;
                ll = l;
                improved = gain > 1e-12 * (1.0 + ll.abs());
                break;
            }
            t *= 0.5;
        }
        if !improved {
            break;
        }
    }
    beta.into()
}

/// Separable Gaussian smoothing of a grid (x fastest), kernel normalized
/// over its full support; cells outside the grid count as zero.
fn smooth(values: &[f64], dims: [usize; 3], kernel: &[f64]) -> Vec<f64> {
    let r = kernel.len() / 2;
    if r == 0 {
        return values.to_vec();
    }
    let mut cur = values.to_vec();
    let stride = [1, dims[0], dims[0] * dims[1]];
    for axis in 0..3 {
        let mut next = vec![0.0; cur.len()];
        let len = dims[axis];
        for (idx, out) in next.iter_mut().enumerate() {
            let i = (idx / stride[axis]) % len;
            let mut s = 0.0;
            for (j, w) in kernel.iter().enumerate() {
                let Some(ii) = (i + j).checked_sub(r).filter(|&ii| ii < len) else {
                    continue;
                };
                s += w * cur[idx - i * stride[axis] + ii * stride[axis]];
            }
            *out = s;
        }
        cur = next;
    }
    cur
}

fn gaussian_kernel(sigma_cells: f64) -> Vec<f64> {
    if sigma_cells <= 0.0 {
        return vec![1.0];
    }
    let r = (2.0 * sigma_cells).ceil() as i64;
    let w: Vec<f64> = (-r..=r)
        .map(|i| (-0.5 * (i as f64 / sigma_cells).powi(2)).exp())
        .collect();
    let s: f64 = w.iter().sum();
    w.into_iter().map(|v| v / s).collect()
}

/// Fit one power level from its accumulated cells.
pub(super) fn fit_level(
    acc: LevelAcc,
    opts: &CalibrationOptions,
) -> Result<PowerLevelModel, CalibrationError> {
    let trials: u64 = acc.cells.values().map(|c| c.n).sum();
    let n_reads: u64 = acc.cells.values().map(|c| c.k).sum();
    let tx = acc.tx_sum / trials.max(1) as f64;
    let tx_shown = (tx * 10.0).round() / 10.0;
    if n_reads == 0 {
        return Err(CalibrationError::NoReads {
            tx_power_dbm: tx_shown,
            trials: trials as usize,
        });
    }
    let cell = opts.cell_m;
    let kappa = opts.prior_strength;
    let mean_pos = |sum: &[f64; 3], n: u64| sum.map(|s| s / n.max(1) as f64);

    // (a) Backbone, on the cells at their trials' mean position.
    let data: Vec<(Vector5<f64>, f64, f64)> = acc
        .cells
        .values()
        .filter(|c| c.n > 0)
        .map(|c| {
            let (d, cs) = polar(&mean_pos(&c.pos_sum, c.n));
            (logistic_features(d, cs), c.n as f64, c.k as f64)
        })
        .collect();
    let logistic = fit_logistic(&data);

    // RSSI fit: least squares with a tiny ridge.
    let (rssi_fit, rssi_sd) = if acc.m >= 8 {
        let mut ata = acc.ata;
        for j in 0..4 {
            ata[(j, j)] += 1e-9 * (1.0 + ata[(j, j)]);
        }
        match ata.cholesky().map(|c| c.solve(&acc.atb)) {
            Some(c) if c.iter().all(|v| v.is_finite()) => {
                // RSS = Σv² − 2 cᵀ Aᵀb + cᵀ AᵀA c.
                let rss = (acc.btb - 2.0 * c.dot(&acc.atb) + c.dot(&(acc.ata * c))).max(0.0);
                let sd = (rss / (acc.m - 4) as f64).sqrt().max(1.0);
                (Some([c[0], c[1], c[2], c[3]]), sd)
            }
            _ => (None, 0.0),
        }
    } else {
        (None, 0.0)
    };

    // Grid over the cells with trials.
    let mut lo = [i64::MAX; 3];
    let mut hi = [i64::MIN; 3];
    for key in acc.cells.keys() {
        for a in 0..3 {
            lo[a] = lo[a].min(key[a]);
            hi[a] = hi[a].max(key[a]);
        }
    }
    let dims = [0, 1, 2].map(|a| usize::try_from(hi[a] - lo[a] + 1).unwrap_or(usize::MAX));
    let cells = dims
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .filter(|&c| c <= MAX_CELLS)
        .ok_or(CalibrationError::GridTooLarge {
            tx_power_dbm: tx_shown,
            dims,
            cell_m: cell,
            max: MAX_CELLS,
        })?;
    let mut level = PowerLevelModel {
        tx_power_dbm: tx,
        origin: [0, 1, 2].map(|a| lo[a] as f64 * cell),
        dims,
        p: vec![0.0; cells],
        n: vec![0; cells],
        k: vec![0; cells],
        rssi_mean: vec![f32::NAN; cells],
        logistic,
        rssi_fit,
        rssi_sd,
        trials,
        reads: n_reads,
    };
    let mut resid_sum = vec![0.0; cells];
    let mut resid_n = vec![0.0; cells];
    for (key, c) in &acc.cells {
        let i = [0, 1, 2].map(|a| (key[a] - lo[a]) as usize);
        let j = level.index(i);
        level.n[j] = u32::try_from(c.n).unwrap_or(u32::MAX);
        level.k[j] = u32::try_from(c.k).unwrap_or(u32::MAX).min(level.n[j]);
        if c.rssi_n > 0
            && let Some(fit) = level.rssi_backbone(&mean_pos(&c.rssi_pos_sum, c.rssi_n))
        {
            resid_sum[j] = c.rssi_sum - c.rssi_n as f64 * fit;
            resid_n[j] = c.rssi_n as f64;
        }
    }

    // (b) Pooling, (c) shrinkage.
    let kernel = gaussian_kernel(opts.smoothing_sigma_cells);
    let n_f: Vec<f64> = level.n.iter().map(|&v| f64::from(v)).collect();
    let k_f: Vec<f64> = level.k.iter().map(|&v| f64::from(v)).collect();
    let n_s = smooth(&n_f, dims, &kernel);
    let k_s = smooth(&k_f, dims, &kernel);
    let r_s = smooth(&resid_sum, dims, &kernel);
    let m_s = smooth(&resid_n, dims, &kernel);
    for iz in 0..dims[2] {
        for iy in 0..dims[1] {
            for ix in 0..dims[0] {
                let i = [ix, iy, iz];
                let j = level.index(i);
                let c = level.cell_centre(cell, i);
                let p_fit = level.p_backbone(&c);
                let p = (k_s[j] + kappa * p_fit) / (n_s[j] + kappa);
                level.p[j] = p.clamp(0.0, 1.0) as f32;
                if m_s[j] > 1e-9
                    && let Some(fit) = level.rssi_backbone(&c)
                {
                    level.rssi_mean[j] = (fit + r_s[j] / (m_s[j] + kappa)) as f32;
                }
            }
        }
    }
    Ok(level)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_preserves_mass_inside() {
        let dims = [7, 7, 7];
        let mut v = vec![0.0; 343];
        v[3 + 7 * (3 + 7 * 3)] = 1.0;
        let s = smooth(&v, dims, &gaussian_kernel(1.0));
        let total: f64 = s.iter().sum();
        assert!((total - 1.0).abs() < 1e-12, "{total}");
        assert!(s[3 + 7 * (3 + 7 * 3)] > s[4 + 7 * (3 + 7 * 3)]);
    }

    #[test]
    fn logistic_recovers_coefficients() {
        // p = σ(1 - 2 d) on a deterministic design with exact frequencies.
        let data: Vec<_> = (0..40)
            .map(|i| {
                let d = 0.1 + 0.05 * i as f64;
                let n = 1000.0;
                let k = (sigmoid(1.0 - 2.0 * d) * n).round();
                (logistic_features(d, 1.0), n, k)
            })
            .collect();
        let b = fit_logistic(&data);
        let pred = |d: f64| sigmoid(Vector5::from(b).dot(&logistic_features(d, 1.0)));
        for d in [0.2, 0.7, 1.5] {
            assert!((pred(d) - sigmoid(1.0 - 2.0 * d)).abs() < 0.01, "{d}");
        }
    }
}
