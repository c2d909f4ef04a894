//! The two Bayesian estimators of Turner et al. over the same likelihood:
//! the particle filter of Algorithm 1 and the recursive grid filter (BFVP)
//! it is compared against in Table I.
//!
//! The state is the tag position (static). Each step (rounds at one
//! antenna pose) contributes `k ln p + (n - k) ln(1 - p)`, plus, with RSSI,
//! `sum over reads of ln N(rssi; mu, sd)` from the model.

use nalgebra::{Matrix3, Vector3};
use rand::RngExt;
use rand_distr::StandardNormal;

use crate::lut::Lut;
use crate::steps::{Region, Step};

/// Log-likelihood of one step at world position `p`.
#[inline]
pub fn step_ll(step: &Step, luts: &[Lut], p: [f32; 3], use_rssi: bool) -> f32 {
    let lut = &luts[step.level as usize];
    let i = lut.index(step.to_antenna(p));
    let c = lut.bin_at(i);
    let k = step.k as f32;
    let mut ll = k * c[0] + (step.n as f32 - k) * c[1];
    if use_rssi && step.n_rssi > 0 {
        // The reads of one step share the tag's orientation and the
        // multipath of that pose, so their RSSI errors are one error, not
        // n independent ones: the step's mean RSSI is one observation.
        let r = lut.rssi_at(i);
        let d = (step.s1 / f64::from(step.n_rssi)) as f32 - r[0];
        ll += -0.5 * d * d * r[1] - r[2];
    }
    ll * step.weight
}

/// Add the log-likelihood of `step` at every point to `acc` (the hot loop
/// of both filters; per-step constants hoisted).
#[inline]
pub fn accumulate_step(
    step: &Step,
    luts: &[Lut],
    points: &[[f32; 3]],
    acc: &mut [f32],
    use_rssi: bool,
) {
    if use_rssi && step.n_rssi > 0 {
        for (p, a) in points.iter().zip(acc.iter_mut()) {
            *a += step_ll(step, luts, *p, true);
        }
        return;
    }
    let lut = &luts[step.level as usize];
    let (k, m, w) = (step.k as f32, (step.n - step.k) as f32, step.weight);
    for (p, a) in points.iter().zip(acc.iter_mut()) {
        let c = lut.bin_at(lut.index(step.to_antenna(*p)));
        *a += (k * c[0] + m * c[1]) * w;
    }
}

/// A posterior summary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Posterior {
    /// Mean position, m.
    pub mean: Vector3<f64>,
    /// Covariance, m^2.
    pub cov: Matrix3<f64>,
    /// The grid filter only: `(asked, used)` cell size of a pass, m, when
    /// the cap on cells ([`crate::caps::Caps::grid_cells`]) made it
    /// coarser than asked.
    pub coarsened_m: Option<(f64, f64)>,
}

fn summarize(points: &[[f32; 3]], w: &[f64]) -> Posterior {
    let sw: f64 = w.iter().sum();
    let mut mean = Vector3::zeros();
    for (p, wi) in points.iter().zip(w) {
        mean += Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) * *wi;
    }
    mean /= sw;
    let mut cov = Matrix3::zeros();
    for (p, wi) in points.iter().zip(w) {
        let d = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) - mean;
        cov += d * d.transpose() * *wi;
    }
    cov /= sw;
    Posterior {
        mean,
        cov,
        coarsened_m: None,
    }
}

/// Normalised weights `exp(lw - max)` (not summing to one).
fn weights(lw: &[f64]) -> Vec<f64> {
    let m = lw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    lw.iter().map(|l| (l - m).exp()).collect()
}

/// Order in which the particle filter takes its steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepOrder {
    /// As recorded (the paper's sequential processing).
    Time,
    /// A low-discrepancy interleaving (golden-ratio stride), so early
    /// resampling sees evidence from every side of the tag rather than only
    /// from the first stretch of the walk.
    Interleaved,
}

/// Particle filter settings (Algorithm 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PfConfig {
    /// Number of particles N.
    pub particles: usize,
    /// Resample when `N_eff < resample_fraction · N` (the paper: 1/2).
    pub resample_fraction: f64,
    /// Regularization after resampling (Liu & West 2001 kernel shrinkage):
    /// `x' = a x + (1 - a) mean + h N(0, cov)`, `a = sqrt(1 - h^2)`, so the
    /// cloud keeps its mean and covariance while duplicates spread out.
    pub jitter_h: f64,
    /// Step order.
    pub order: StepOrder,
}

impl Default for PfConfig {
    fn default() -> Self {
        PfConfig {
            particles: 256,
            resample_fraction: 0.5,
            jitter_h: 0.6,
            order: StepOrder::Interleaved,
        }
    }
}

fn order(n: usize, how: StepOrder) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    if how == StepOrder::Interleaved {
        let phi = 0.618_033_988_749_894_9;
        idx.sort_by(|a, b| ((*a as f64 * phi).fract()).total_cmp(&(*b as f64 * phi).fract()));
    }
    idx
}

fn sample_in(region: &Region, rng: &mut impl RngExt) -> [f32; 3] {
    let s = region.size();
    let mut p = [0f32; 3];
    for k in 0..3 {
        p[k] = (region.min[k]
            + if s[k] > 0.0 {
                rng.random::<f64>() * s[k]
            } else {
                0.0
            }) as f32;
    }
    p
}

/// Systematic resampling (the paper's eq. 5): one uniform offset, N evenly
/// spaced pointers through the cumulative weights; linear time.
pub fn systematic_resample(w: &[f64], u0: f64) -> Vec<usize> {
    let n = w.len();
    let total: f64 = w.iter().sum();
    let step = total / n as f64;
    let mut out = Vec::with_capacity(n);
    let mut c = w[0];
    let mut i = 0;
    for j in 0..n {
        let u = (u0 + j as f64) * step;
        while u > c && i + 1 < n {
            i += 1;
            c += w[i];
        }
        out.push(i);
    }
    out
}

/// `e^x` for `x <= 0`, to about 1e-6 relative (Cody-Waite split into
/// `2^i · 2^f`, a degree-5 polynomial for `2^f`); underflows to 0 below -87.
#[inline]
pub fn fast_exp(x: f32) -> f32 {
    if x < -87.0 {
        return 0.0;
    }
    let y = x * std::f32::consts::LOG2_E;
    // floor without libm (baseline x86-64 has no SSE4.1 round).
    let t = y as i32;
    let i = if (t as f32) > y { t - 1 } else { t };
    let f = y - i as f32;
    // 2^f on [0, 1): minimax-style Taylor in f·ln2, degree 5.
    let t = f * std::f32::consts::LN_2;
    let p = 1.0 + t * (1.0 + t * (0.5 + t * (1.0 / 6.0 + t * (1.0 / 24.0 + t * (1.0 / 120.0)))));
    f32::from_bits(((i + 127) as u32) << 23) * p
}

/// `e^x` to within about 6 % for `-87 < x <= 0` (Schraudolph 1999: the
/// exponent bits of an IEEE float, with a linear mantissa); enough to test
/// `N_eff < N/2`, far cheaper than [`fast_exp`].
#[inline]
fn rough_exp(x: f32) -> f32 {
    let x = x.max(-87.0);
    f32::from_bits((12_102_203.0 * x + 1_065_353_216.0) as u32)
}

/// Run the particle filter over `steps` in `region`: Algorithm 1 of Turner
/// et al. Particles start uniform in the region with equal weights; each
/// step multiplies the weights by its likelihood (in logs); after every
/// step `N_eff = (sum w)^2 / sum w^2` is checked and the cloud is
/// systematically resampled when it falls below `resample_fraction · N`,
/// then regularized ([`PfConfig::jitter_h`]); the estimate is the weighted
/// mean (eq. 6) with its weighted covariance.
pub fn particle_filter(
    steps: &[Step],
    luts: &[Lut],
    region: &Region,
    cfg: &PfConfig,
    use_rssi: bool,
    rng: &mut impl RngExt,
) -> Posterior {
    let n = cfg.particles.max(1);
    let mut x: Vec<[f32; 3]> = (0..n).map(|_| sample_in(region, rng)).collect();
    let mut lw = vec![0f32; n];
    let mut w = vec![0f64; n];
    let a = (1.0 - cfg.jitter_h * cfg.jitter_h).max(0.0).sqrt();
    let mut resamples = 0usize;
    for &si in &order(steps.len(), cfg.order) {
        let s = &steps[si];
        accumulate_step(s, luts, &x, &mut lw, use_rssi);
        let mx = lw.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let (mut sw, mut sw2) = (0f32, 0f32);
        for l in &lw {
            let e = rough_exp(*l - mx);
            sw += e;
            sw2 += e * e;
        }
        if sw * sw < (cfg.resample_fraction * n as f64) as f32 * sw2 {
            for (wi, l) in w.iter_mut().zip(&lw) {
                *wi = f64::from(fast_exp(*l - mx));
            }
            let post = summarize(&x, &w);
            let idx = systematic_resample(&w, rng.random::<f64>());
            let chol =
                (post.cov * (cfg.jitter_h * cfg.jitter_h) + Matrix3::identity() * 1e-10).cholesky();
            let mut nx = Vec::with_capacity(n);
            for i in idx {
                let p = Vector3::new(x[i][0] as f64, x[i][1] as f64, x[i][2] as f64);
                let mut q = p * a + post.mean * (1.0 - a);
                if let Some(c) = &chol {
                    let z = Vector3::new(
                        rng.sample(StandardNormal),
                        rng.sample(StandardNormal),
                        rng.sample(StandardNormal),
                    );
                    q += c.l() * z;
                }
                let q = region.clamp(&q);
                nx.push([q.x as f32, q.y as f32, q.z as f32]);
            }
            x = nx;
            lw.iter_mut().for_each(|l| *l = 0.0);
            resamples += 1;
        }
    }
    log::debug!("pf: {} steps, {resamples} resamples", steps.len());
    let lw64: Vec<f64> = lw.iter().map(|l| f64::from(*l)).collect();
    summarize(&x, &weights(&lw64))
}

/// Grid filter settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridConfig {
    /// Cell size of the pass over the whole region, m.
    pub coarse_m: f64,
    /// Cell size of the refinement pass around the coarse maximum, m
    /// (equal to `coarse_m` for a single pass).
    pub fine_m: f64,
}

impl Default for GridConfig {
    fn default() -> Self {
        GridConfig {
            coarse_m: 0.2,
            fine_m: 0.1,
        }
    }
}

/// The cells of `region` at `asked` m, or coarser when that gives more
/// than the cap on cells, and the cell size used.
fn grid_cells(region: &Region, asked: f64) -> (Vec<[f32; 3]>, f64) {
    let s = region.size();
    // Never allocate past the cap (the CLI refuses such knobs up front;
    // a tag's own region can still be large): the row is flagged.
    let cell = crate::caps::Caps::default().grid_cell_within([s[0], s[1], s[2]], asked);
    let n: Vec<usize> = (0..3)
        .map(|k| ((s[k] / cell).round() as usize).max(1))
        .collect();
    let mut out = Vec::with_capacity(n[0] * n[1] * n[2]);
    for iz in 0..n[2] {
        for iy in 0..n[1] {
            for ix in 0..n[0] {
                let c = |k: usize, i: usize| {
                    if s[k] > 0.0 {
                        region.min[k] + (i as f64 + 0.5) * s[k] / n[k] as f64
                    } else {
                        region.min[k]
                    }
                };
                out.push([c(0, ix) as f32, c(1, iy) as f32, c(2, iz) as f32]);
            }
        }
    }
    (out, cell)
}

fn grid_pass(steps: &[Step], luts: &[Lut], cells: &[[f32; 3]], use_rssi: bool) -> Vec<f64> {
    let mut lw = vec![0f32; cells.len()];
    // Recursive Bayes with a static state: the posterior after step k is
    // the prior times the product of the first k likelihoods.
    for s in steps {
        accumulate_step(s, luts, cells, &mut lw, use_rssi);
    }
    lw.iter().map(|l| f64::from(*l)).collect()
}

/// Run the grid filter: recursive Bayes over the cells of the region at
/// `coarse_m`, whose posterior mean and covariance are the estimate; when
/// that posterior is compact (three sigmas under 0.5 m on every axis) it is
/// recomputed at `fine_m` over the box of three sigmas around its mean,
/// which holds practically all of its mass.
pub fn grid_filter(
    steps: &[Step],
    luts: &[Lut],
    region: &Region,
    cfg: &GridConfig,
    use_rssi: bool,
) -> Posterior {
    let coarsened = |asked: f64, used: f64| (used > asked).then_some((asked, used));
    let (cells, used) = grid_cells(region, cfg.coarse_m);
    let lw = grid_pass(steps, luts, &cells, use_rssi);
    let mut coarse = summarize(&cells, &weights(&lw));
    coarse.coarsened_m = coarsened(cfg.coarse_m, used);
    let three_sigma = coarse.cov.diagonal().map(|v| 3.0 * v.max(0.0).sqrt());
    if cfg.fine_m >= cfg.coarse_m || three_sigma.max() >= 0.5 {
        return coarse;
    }
    let half = three_sigma.map(|v| v.max(cfg.coarse_m));
    let fine_region = Region {
        min: coarse.mean - half,
        max: coarse.mean + half,
    }
    .intersect(region)
    .unwrap_or(*region);
    let (cells, used) = grid_cells(&fine_region, cfg.fine_m);
    let lw = grid_pass(steps, luts, &cells, use_rssi);
    let mut fine = summarize(&cells, &weights(&lw));
    fine.coarsened_m = coarsened(cfg.fine_m, used).or(coarse.coarsened_m);
    fine
}

/// Which Bayesian estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BayesMethod {
    /// Particle filter (Algorithm 1).
    Pf(PfConfig),
    /// Grid filter (BFVP).
    Grid(GridConfig),
}

impl BayesMethod {
    /// The `method` column value.
    pub fn name(&self, use_rssi: bool) -> &'static str {
        match (self, use_rssi) {
            (BayesMethod::Pf(_), false) => "pf",
            (BayesMethod::Pf(_), true) => "pf+rssi",
            (BayesMethod::Grid(_), false) => "grid",
            (BayesMethod::Grid(_), true) => "grid+rssi",
        }
    }
}
