//! The bearing model of Deyle et al. eq. 6, `f(x) = alpha · exp(-(x - mu)² /
//! sigma) + beta` (`sigma` is a variance-like width, radians², not a
//! standard deviation), fitted by Levenberg-Marquardt with Marquardt's
//! diagonal scaling and box constraints `alpha >= 0`, `sigma_min <= sigma
//! <= sigma_max` enforced by projecting each trial step.
//!
//! Uncertainty: `cov = s² (JᵀJ)⁻¹` at the solution, `s² = SSR / (n - 4)`
//! the residual variance, over the parameters not held on a bound;
//! independent, equal-variance residuals are assumed.
//!
//! RSSI in dB of a patch antenna falls off *faster* than a Gaussian away
//! from boresight (`20 n log10 cos theta`), and the tag is not heard in
//! the tails, so the least-squares curve often is the widest one allowed:
//! `sigma` on its upper bound, where eq. 6 is a parabola and `alpha` and
//! `beta` trade off. `mu` is still well determined there; the peak's
//! significance is therefore judged by the improvement over a constant
//! ([`GaussianFit::delta_chi2`], [`GaussianFit::contrast_db`]), not by
//! `alpha`'s standard error.

use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

use crate::VisionError;
use crate::angles::distinct_sorted;
use crate::smooth::smooth_scattered;

/// Parameters of eq. 6 (also used for their standard errors).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gaussian {
    /// Peak height above the baseline, dB.
    pub alpha: f64,
    /// Peak location, radians.
    pub mu: f64,
    /// Width: `exp(-(x - mu)² / sigma)`, radians².
    pub sigma: f64,
    /// Baseline, dBm.
    pub beta: f64,
}

impl Gaussian {
    /// `alpha · exp(-(x - mu)² / sigma) + beta`.
    pub fn eval(&self, x: f64) -> f64 {
        let d = x - self.mu;
        self.alpha * (-d * d / self.sigma).exp() + self.beta
    }

    /// Half-width at which the curve falls halfway (in dB) from the peak
    /// to the baseline: `sqrt(sigma ln 2)`, radians.
    pub fn half_width_rad(&self) -> f64 {
        (self.sigma * std::f64::consts::LN_2).sqrt()
    }

    fn vector(&self) -> Vector4<f64> {
        Vector4::new(self.alpha, self.mu, self.sigma, self.beta)
    }

    fn from_vector(v: &Vector4<f64>) -> Self {
        Gaussian {
            alpha: v[0],
            mu: v[1],
            sigma: v[2],
            beta: v[3],
        }
    }
}

/// Settings of the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    /// Most Levenberg-Marquardt iterations (accepted steps).
    pub max_iterations: usize,
    /// Lower bound of `sigma`, radians².
    pub sigma_min: f64,
    /// Upper bound of `sigma`, radians²; `None`: `(10 · span of x)²`, past
    /// which the curve is a straight line over the data.
    pub sigma_max: Option<f64>,
    /// Standard deviation of the smoothing that finds the start, in units
    /// of `x` (radians).
    pub start_smoothing: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            max_iterations: 200,
            sigma_min: 1e-10,
            sigma_max: None,
            start_smoothing: 7f64.to_radians(),
        }
    }
}

/// A fitted eq. 6 curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaussianFit {
    /// The least-squares parameters.
    pub params: Gaussian,
    /// One-sigma standard errors, `sqrt(diag(cov))` (infinite where the
    /// information matrix is singular or `n <= 4`; NaN for a parameter held
    /// on its bound).
    pub std_err: Gaussian,
    /// `s² (JᵀJ)⁻¹` over the parameters not on a bound, order `alpha, mu,
    /// sigma, beta`.
    pub covariance: [[f64; 4]; 4],
    /// Residual standard deviation `sqrt(SSR / (n - 4))`, dB (infinite for
    /// `n <= 4`).
    pub residual_sd: f64,
    /// Root-mean-square residual `sqrt(SSR / n)`, dB.
    pub rmse: f64,
    /// Sum of squared residuals, dB².
    pub ssr: f64,
    /// How much better than a constant the curve explains the data, in
    /// residual variances: `(SSR_constant - SSR) / s²` (about chi² with 3
    /// degrees of freedom when there is no peak).
    pub delta_chi2: f64,
    /// Rise of the fitted curve over the data's abscissae, dB.
    pub contrast_db: f64,
    /// Data points.
    pub n: usize,
    /// Accepted steps.
    pub iterations: usize,
    /// Whether the iteration stopped on a converged step (not the limit).
    pub converged: bool,
    /// `alpha` ended on its bound 0.
    pub alpha_at_bound: bool,
    /// `sigma` ended on a bound.
    pub sigma_at_bound: bool,
}

struct Problem<'a> {
    x: &'a [f64],
    y: &'a [f64],
    sigma_min: f64,
    sigma_max: f64,
}

impl Problem<'_> {
    fn project(&self, mut p: Vector4<f64>) -> Vector4<f64> {
        p[0] = p[0].max(0.0);
        p[2] = p[2].clamp(self.sigma_min, self.sigma_max);
        p
    }

    fn cost(&self, p: &Vector4<f64>) -> f64 {
        let g = Gaussian::from_vector(p);
        self.x
            .iter()
            .zip(self.y)
            .map(|(x, y)| {
                let r = g.eval(*x) - y;
                r * r
            })
            .sum()
    }

    /// `JᵀJ`, `Jᵀr` and the sum of squared residuals at `p`.
    fn normal(&self, p: &Vector4<f64>) -> (Matrix4<f64>, Vector4<f64>, f64) {
        let (a, mu, s, b) = (p[0], p[1], p[2], p[3]);
        let mut jtj = Matrix4::zeros();
        let mut jtr = Vector4::zeros();
        let mut ssr = 0.0;
        for (x, y) in self.x.iter().zip(self.y) {
            let d = x - mu;
            let e = (-d * d / s).exp();
            let r = a * e + b - y;
            let j = Vector4::new(e, a * e * 2.0 * d / s, a * e * d * d / (s * s), 1.0);
            jtj += j * j.transpose();
            jtr += j * r;
            ssr += r * r;
        }
        (jtj, jtr, ssr)
    }
}

/// Fit eq. 6 to `(x, y)` by Levenberg-Marquardt from `start`.
///
/// Errors: different lengths, non-finite data, fewer than 4 points.
pub fn fit_gaussian(
    x: &[f64],
    y: &[f64],
    start: &Gaussian,
    opts: &FitOptions,
) -> Result<GaussianFit, VisionError> {
    check_data(x, y)?;
    let span = span_of(x);
    let sigma_max = opts
        .sigma_max
        .unwrap_or_else(|| (10.0 * span).powi(2).max(1e-6));
    let prob = Problem {
        x,
        y,
        sigma_min: opts.sigma_min.max(f64::MIN_POSITIVE),
        sigma_max: sigma_max.max(opts.sigma_min),
    };
    let mut p = prob.project(start.vector());
    let (mut jtj, mut jtr, mut cost) = prob.normal(&p);
    let scale_y: f64 = y.iter().map(|v| v * v).sum::<f64>().max(1e-300);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut converged = false;
    'outer: while iterations < opts.max_iterations {
        if cost <= 1e-30 * scale_y {
            converged = true;
            break;
        }
        let dmax = (0..4).map(|i| jtj[(i, i)]).fold(0.0f64, f64::max);
        loop {
            let mut m = jtj;
            for i in 0..4 {
                m[(i, i)] += lambda * jtj[(i, i)].max(1e-12 * dmax).max(1e-300);
            }
            let step = m.lu().solve(&(-jtr));
            let Some(dp) = step.filter(|d| d.iter().all(|v| v.is_finite())) else {
                lambda *= 10.0;
                if lambda > 1e16 {
                    converged = true;
                    break 'outer;
                }
                continue;
            };
            let pn = prob.project(p + dp);
            let cn = prob.cost(&pn);
            if cn.is_finite() && cn <= cost {
                let moved = (pn - p)
                    .iter()
                    .zip(p.iter())
                    .map(|(d, v)| d.abs() / (v.abs() + 1e-9))
                    .fold(0.0f64, f64::max);
                let gain = cost - cn;
                p = pn;
                (jtj, jtr, cost) = prob.normal(&p);
                iterations += 1;
                lambda = (lambda / 10.0).max(1e-15);
                if moved < 1e-13 || gain <= 1e-18 * cost.max(1e-300) {
                    converged = true;
                    break 'outer;
                }
                break;
            }
            lambda *= 10.0;
            if lambda > 1e16 {
                // No step decreases the cost: a (constrained) minimum.
                converged = true;
                break 'outer;
            }
        }
    }

    let n = x.len();
    let dof = n.saturating_sub(4);
    let s2 = if dof > 0 {
        cost / dof as f64
    } else {
        f64::INFINITY
    };
    let params = Gaussian::from_vector(&p);
    let alpha_at_bound = params.alpha <= 0.0;
    let sigma_at_bound = params.sigma <= prob.sigma_min || params.sigma >= prob.sigma_max;
    // Covariance of the free parameters; those on a bound are held fixed
    // (NaN standard error, zero covariance).
    let free: Vec<usize> = (0..4)
        .filter(|i| !(*i == 0 && alpha_at_bound || *i == 2 && sigma_at_bound))
        .collect();
    let k = free.len();
    let reduced = nalgebra::DMatrix::from_fn(k, k, |i, j| jtj[(free[i], free[j])]);
    let inv = reduced
        .try_inverse()
        .filter(|c| c.iter().all(|v| v.is_finite()) && (0..k).all(|i| c[(i, i)] >= 0.0));
    let mut cov = Matrix4::zeros();
    for i in 0..4 {
        if !free.contains(&i) {
            cov[(i, i)] = f64::NAN;
        }
    }
    for (a, fa) in free.iter().enumerate() {
        for (b, fb) in free.iter().enumerate() {
            cov[(*fa, *fb)] = inv.as_ref().map_or(f64::INFINITY, |c| c[(a, b)] * s2);
        }
    }
    let sd = |i: usize| {
        let v = cov[(i, i)];
        if v.is_nan() {
            f64::NAN
        } else if v.is_finite() && v >= 0.0 {
            v.sqrt()
        } else {
            f64::INFINITY
        }
    };
    let mean = y.iter().sum::<f64>() / n as f64;
    let ssr_constant: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    let (fmin, fmax) = x
        .iter()
        .map(|x| params.eval(*x))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
    let improvement = ssr_constant - cost;
    Ok(GaussianFit {
        params,
        std_err: Gaussian {
            alpha: sd(0),
            mu: sd(1),
            sigma: sd(2),
            beta: sd(3),
        },
        covariance: std::array::from_fn(|i| std::array::from_fn(|j| cov[(i, j)])),
        residual_sd: s2.sqrt(),
        rmse: (cost / n as f64).sqrt(),
        ssr: cost,
        delta_chi2: if improvement <= 0.0 {
            0.0
        } else if s2 > 0.0 {
            improvement / s2
        } else {
            f64::INFINITY
        },
        contrast_db: (fmax - fmin).max(0.0),
        n,
        iterations,
        converged,
        alpha_at_bound,
        sigma_at_bound,
    })
}

/// Approximate upper quantile of the chi-squared distribution with `k`
/// degrees of freedom at the one-sided normal tail of `z` standard
/// deviations (Wilson and Hilferty 1931): `k (1 - 2/(9k) + z sqrt(2/(9k)))³`.
/// For `k = 3`, `z = 3`: 15.9.
pub fn chi2_quantile_wh(k: f64, z: f64) -> f64 {
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).max(0.0).powi(3)
}

/// A start for [`fit_gaussian`]: smooth `y` over `x` (normalized Gaussian of
/// `smoothing` radians over the distinct abscissae, values at one abscissa
/// averaged); the peak of the smoothed curve gives `mu` and `alpha + beta`,
/// its minimum `beta`, and the width where it falls halfway gives `sigma`
/// (`h² / ln 2`). `None` without finite data.
pub fn initial_guess(x: &[f64], y: &[f64], smoothing: f64) -> Option<Gaussian> {
    let (xs, ys) = merge_equal(x, y);
    if xs.is_empty() {
        return None;
    }
    let sm = smooth_scattered(&xs, &ys, smoothing);
    let (k, top) =
        sm.iter().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |b, (i, v)| if *v > b.1 { (i, *v) } else { b },
        );
    let bottom = sm.iter().copied().fold(f64::INFINITY, f64::min);
    let alpha = (top - bottom).max(1e-3);
    let half = bottom + alpha / 2.0;
    let mut widths = Vec::new();
    if let Some(i) = (0..k).rev().find(|i| sm[*i] < half) {
        widths.push(xs[k] - xs[i]);
    }
    if let Some(i) = (k + 1..xs.len()).find(|i| sm[*i] < half) {
        widths.push(xs[i] - xs[k]);
    }
    let span = span_of(&xs).max(1e-3);
    let h = if widths.is_empty() {
        span / 2.0
    } else {
        widths.iter().sum::<f64>() / widths.len() as f64
    };
    Some(Gaussian {
        alpha,
        mu: xs[k],
        sigma: (h * h / std::f64::consts::LN_2).max(1e-8),
        beta: bottom,
    })
}

/// [`initial_guess`] then [`fit_gaussian`] from it and from starts 4x
/// narrower and wider; the lowest residual wins.
pub fn fit_gaussian_auto(
    x: &[f64],
    y: &[f64],
    opts: &FitOptions,
) -> Result<GaussianFit, VisionError> {
    check_data(x, y)?;
    let g = initial_guess(x, y, opts.start_smoothing).ok_or(VisionError::NonFiniteData)?;
    let mut best: Option<GaussianFit> = None;
    for f in [1.0, 0.25, 4.0] {
        let start = Gaussian {
            sigma: g.sigma * f,
            ..g
        };
        let fit = fit_gaussian(x, y, &start, opts)?;
        if best.as_ref().is_none_or(|b| fit.rmse < b.rmse) {
            best = Some(fit);
        }
    }
    best.ok_or(VisionError::NonFiniteData)
}

fn check_data(x: &[f64], y: &[f64]) -> Result<(), VisionError> {
    if x.len() != y.len() {
        return Err(VisionError::BadOption(format!(
            "{} abscissae but {} values",
            x.len(),
            y.len()
        )));
    }
    if x.iter().chain(y).any(|v| !v.is_finite()) {
        return Err(VisionError::NonFiniteData);
    }
    if x.len() < 4 {
        return Err(VisionError::TooFewPoints {
            n: x.len(),
            needed: 4,
        });
    }
    Ok(())
}

fn span_of(x: &[f64]) -> f64 {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(*v), h.max(*v))
        });
    (hi - lo).max(0.0)
}

/// Distinct abscissae (sorted) with the mean of their values.
pub(crate) fn merge_equal(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let xs = distinct_sorted(x, 1e-9);
    let mut sum = vec![0.0; xs.len()];
    let mut cnt = vec![0usize; xs.len()];
    for (xi, yi) in x.iter().zip(y) {
        if !(xi.is_finite() && yi.is_finite()) {
            continue;
        }
        // The first distinct value within the merge tolerance.
        let k = xs.partition_point(|v| *v < xi - 1e-9).min(xs.len() - 1);
        sum[k] += yi;
        cnt[k] += 1;
    }
    let ys = sum
        .iter()
        .zip(&cnt)
        .map(|(s, c)| s / (*c).max(1) as f64)
        .collect();
    (xs, ys)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn truth() -> Gaussian {
        Gaussian {
            alpha: 18.0,
            mu: 0.31,
            sigma: 0.2,
            beta: -72.0,
        }
    }

    fn scan() -> Vec<f64> {
        (-90..=90)
            .step_by(2)
            .map(|d| (d as f64).to_radians())
            .collect()
    }

    #[test]
    fn recovers_noise_free_parameters() {
        let g = truth();
        let x = scan();
        let y: Vec<f64> = x.iter().map(|x| g.eval(*x)).collect();
        let fit = fit_gaussian_auto(&x, &y, &FitOptions::default()).unwrap();
        let p = fit.params;
        assert!(fit.converged);
        assert!((p.mu - g.mu).abs() < 1e-6, "mu {}", p.mu);
        for (a, b) in [(p.alpha, g.alpha), (p.sigma, g.sigma), (p.beta, g.beta)] {
            assert!(((a - b) / b).abs() < 1e-6, "{a} vs {b}");
        }
        assert!(fit.rmse < 1e-8);
    }

    #[test]
    fn recovers_from_a_far_start() {
        let g = truth();
        let x = scan();
        let y: Vec<f64> = x.iter().map(|x| g.eval(*x)).collect();
        let start = Gaussian {
            alpha: 5.0,
            mu: -0.2,
            sigma: 0.05,
            beta: -60.0,
        };
        let fit = fit_gaussian(&x, &y, &start, &FitOptions::default()).unwrap();
        assert!((fit.params.mu - g.mu).abs() < 1e-6, "{:?}", fit.params);
    }

    /// Under 1.5 dB Gaussian noise the estimate is unbiased within its
    /// spread and the reported standard error matches the spread of the
    /// estimates over repeated trials (within 25 %).
    #[test]
    fn noisy_fits_are_calibrated() {
        let g = truth();
        let x = scan();
        let noise = Normal::new(0.0, 1.5).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let trials = 300;
        let (mut mus, mut sds) = (Vec::new(), Vec::new());
        for _ in 0..trials {
            let y: Vec<f64> = x
                .iter()
                .map(|x| g.eval(*x) + noise.sample(&mut rng))
                .collect();
            let fit = fit_gaussian_auto(&x, &y, &FitOptions::default()).unwrap();
            mus.push(fit.params.mu);
            sds.push(fit.std_err.mu);
            assert!((fit.params.mu - g.mu).abs() < 2f64.to_radians());
            assert!((fit.residual_sd - 1.5).abs() < 0.5);
        }
        let mean = mus.iter().sum::<f64>() / trials as f64;
        let spread =
            (mus.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (trials - 1) as f64).sqrt();
        let reported = sds.iter().sum::<f64>() / trials as f64;
        assert!((mean - g.mu).abs() < 3.0 * spread / (trials as f64).sqrt() + 1e-4);
        assert!(
            (reported / spread - 1.0).abs() < 0.25,
            "reported {reported} vs spread {spread}"
        );
    }

    /// Pure noise: the improvement over a constant rarely passes the
    /// 3-sigma threshold (false alarms); a 4 dB peak in 1 dB noise always
    /// does.
    #[test]
    fn peak_significance_separates_noise_from_a_peak() {
        let x = scan();
        let noise = Normal::new(0.0, 1.0).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let need = chi2_quantile_wh(3.0, 3.0);
        assert!((need - 15.87).abs() < 0.01, "{need}");
        let (mut alarms, mut worst) = (0, 0.0f64);
        let bump = Gaussian {
            alpha: 4.0,
            ..truth()
        };
        let mut weakest = f64::INFINITY;
        for _ in 0..200 {
            let y: Vec<f64> = x.iter().map(|_| -65.0 + noise.sample(&mut rng)).collect();
            let fit = fit_gaussian_auto(&x, &y, &FitOptions::default()).unwrap();
            worst = worst.max(fit.delta_chi2);
            if fit.delta_chi2 > need {
                alarms += 1;
            }
            let y: Vec<f64> = x
                .iter()
                .map(|x| bump.eval(*x) + noise.sample(&mut rng))
                .collect();
            let fit = fit_gaussian_auto(&x, &y, &FitOptions::default()).unwrap();
            weakest = weakest.min(fit.delta_chi2);
        }
        assert!(alarms <= 6, "{alarms} false alarms in 200 (worst {worst})");
        assert!(weakest > need, "weakest 4 dB peak: {weakest}");
    }

    #[test]
    fn rejects_too_few_and_non_finite() {
        let g = truth();
        assert!(matches!(
            fit_gaussian(&[0.0, 1.0], &[1.0, 2.0], &g, &FitOptions::default()),
            Err(VisionError::TooFewPoints { n: 2, .. })
        ));
        assert!(matches!(
            fit_gaussian(
                &[0.0, 1.0, 2.0, f64::NAN],
                &[1.0; 4],
                &g,
                &FitOptions::default()
            ),
            Err(VisionError::NonFiniteData)
        ));
    }
}
