//! Phase-based localization (`--method sar`): a coherent hologram search for
//! a global start, then Levenberg-Marquardt on the wrapped phase residuals.
//!
//! # Model
//!
//! Section II-D of the handheld-reader paper (eqs. 10-11), made to work with
//! frequency hopping, pi ambiguity and either sign convention. A read `i` on
//! channel `f` (its carrier rounded to 1 kHz; reads without a frequency use
//! the device's `reader.frequency_hz`), taken with the antenna phase centre
//! at `p_i`, reports
//!
//! ```text
//! phi_i = s · 4π d_i / λ_f + c_f   (mod P),   d_i = |x − p_i|
//! ```
//!
//! with `x` the tag, `P` the reader's phase period (`reader.phase_period_rad`,
//! 2π or π), `s = ±1` the sign (`reader.phase_sign`) and `c_f` an unknown
//! offset per channel (reader, cable and tag together). Phases are scaled to
//! a 2π period first: `phi' = (2π/P) · phi mod 2π`, with wavenumber
//! `k_f = (2π/P) · 4π / λ_f` (for `P = π` this is doubling the phase,
//! `s · 8π d / λ + 2 c_f`); everything below works on the scaled phase.
//!
//! 1. **Hologram** (offsets cancel within a channel):
//!    `H(x) = Σ_f |Σ_{i∈f} exp(j(phi'_i − s k_f d_i(x)))| / N`, in `[0, 1]`
//!    (1: every read explained up to a per-channel offset). It is searched
//!    coarse to fine over the region: a grid at [`SarConfig::coarse_cell_m`]
//!    with at most [`SarConfig::coarse_reads_per_channel`] reads per channel
//!    (evenly spread in log order), its best local maxima refined on grids a
//!    quarter of the cell with the same reads, and the best of those on grids
//!    a sixteenth of the cell with all reads. Among candidates of nearly the
//!    best score (at least 80 %) the one in front of the antennas (mean
//!    cosine to the boresight positive) wins: a planar aperture cannot tell a
//!    tag from its mirror image.
//! 2. **Refinement**: Levenberg-Marquardt over the free axes of `x` and every
//!    `c_f`, minimising `Σ ρ(wrap(phi'_i − s k_f d_i(x) − c_f))` with residuals
//!    wrapped into `[−π, π)` (no explicit unwrapping: the hologram start is
//!    well inside the basin) and a Huber loss `ρ` with threshold
//!    [`SarConfig::huber_rad`], solved by iteratively reweighted least
//!    squares. `c_f` starts at the hologram's per-channel phase at the start.
//!    The position sigma is the position block of `(JᵀWJ)⁻¹ σ̂²`,
//!    `σ̂² = Σ w r² / (N − p)`.
//! 3. **Sign**: with `phase_sign = "auto"` both signs are searched and the
//!    one with the larger hologram peak is kept (said in the note).
//!
//! The region is the box of antenna positions grown by
//! [`SarConfig::default_margin_m`], intersected with [`SarConfig::region`]
//! when given; an axis of zero extent is fixed. A straight-line aperture
//! (second singular value of the centred antenna positions under 1 cm)
//! leaves the position ambiguous by rotation about the line; unless the
//! region fixes an axis the row says so.
//!
//! ```
//! use tagtwin_locate::{sar::PhaseSar, Localizer};
//! assert_eq!(PhaseSar::default().name(), "sar");
//! ```

use std::collections::BTreeMap;
use std::f64::consts::{PI, TAU};
use std::ops::Range;

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use tagtwin_core::{Device, TagEstimate, wavelength_m};

use crate::steps::Region;
use crate::{Localizer, TagObservations};

/// Settings of the phase localizer.
#[derive(Clone, Debug, PartialEq)]
pub struct SarConfig {
    /// Cell of the coarse hologram grid, m; `None`: an eighth of the
    /// shortest wavelength.
    pub coarse_cell_m: Option<f64>,
    /// The coarse grid never has more points than this; a larger region
    /// grows the cell.
    pub max_coarse_points: usize,
    /// Reads per channel used by the coarse stages (evenly spread).
    pub coarse_reads_per_channel: usize,
    /// Local maxima of the coarse grid refined further.
    pub coarse_candidates: usize,
    /// Huber threshold on the wrapped residual, rad (of the scaled phase).
    pub huber_rad: f64,
    /// User search region (`--region`), world frame; zero extent fixes an
    /// axis.
    pub region: Option<Region>,
    /// Growth of the antenna-position box for the default region, m.
    pub default_margin_m: f64,
    /// Fewest reads with phase needed to localize.
    pub min_reads: usize,
    /// Maximum Levenberg-Marquardt iterations.
    pub max_iterations: usize,
}

impl Default for SarConfig {
    fn default() -> Self {
        SarConfig {
            coarse_cell_m: None,
            max_coarse_points: 400_000,
            coarse_reads_per_channel: 64,
            coarse_candidates: 8,
            huber_rad: 0.5,
            region: None,
            default_margin_m: 1.5,
            min_reads: 8,
            max_iterations: 100,
        }
    }
}

/// The phase localizer (`sar`), see the module doc.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PhaseSar {
    /// Settings.
    pub config: SarConfig,
}

impl PhaseSar {
    /// A localizer with these settings.
    pub fn new(config: SarConfig) -> Self {
        PhaseSar { config }
    }
}

/// Reads of one tag grouped by channel, in contiguous arrays.
#[derive(Clone, Debug, Default)]
struct ReadSet {
    /// Antenna phase centre per read, world frame, m.
    pos: Vec<Vector3<f64>>,
    /// Antenna boresight per read (unit, world frame).
    bore: Vec<Vector3<f64>>,
    /// Phase scaled to a 2π period, rad.
    phase: Vec<f64>,
    /// Per channel: its reads.
    ranges: Vec<Range<usize>>,
    /// Per channel: wavenumber of the scaled phase, rad/m.
    k: Vec<f64>,
}

impl ReadSet {
    fn len(&self) -> usize {
        self.phase.len()
    }

    /// At most `per_channel` reads of each channel, evenly spread.
    fn subsample(&self, per_channel: usize) -> ReadSet {
        let mut out = ReadSet {
            k: self.k.clone(),
            ..ReadSet::default()
        };
        for r in &self.ranges {
            let n = r.len();
            let m = n.min(per_channel.max(1));
            let start = out.len();
            for j in 0..m {
                let i = r.start + j * n / m;
                out.pos.push(self.pos[i]);
                out.bore.push(self.bore[i]);
                out.phase.push(self.phase[i]);
            }
            out.ranges.push(start..out.len());
        }
        out
    }

    /// `H(x)` of the module doc with sign `s`.
    fn hologram(&self, s: f64, x: &Vector3<f64>) -> f64 {
        let mut total = 0.0;
        for (r, k) in self.ranges.iter().zip(&self.k) {
            let sk = s * k;
            let (mut re, mut im) = (0.0, 0.0);
            for i in r.clone() {
                let d = (x - self.pos[i]).norm();
                let (sn, cs) = (self.phase[i] - sk * d).sin_cos();
                re += cs;
                im += sn;
            }
            total += re.hypot(im);
        }
        total / self.len().max(1) as f64
    }

    /// [`ReadSet::hologram`] with a polynomial `sin_cos` (error ~5e-5), for
    /// the coarse stages.
    fn hologram_fast(&self, s: f64, x: &Vector3<f64>) -> f64 {
        let mut total = 0.0;
        for (r, k) in self.ranges.iter().zip(&self.k) {
            let sk = s * k;
            let (mut re, mut im) = (0.0, 0.0);
            for i in r.clone() {
                let d = (x - self.pos[i]).norm();
                let (sn, cs) = fast_sin_cos(self.phase[i] - sk * d);
                re += cs;
                im += sn;
            }
            total += re.hypot(im);
        }
        total / self.len().max(1) as f64
    }

    /// Per-channel phase of the coherent sum at `x` (the offsets `c_f`).
    fn offsets(&self, s: f64, x: &Vector3<f64>) -> Vec<f64> {
        self.ranges
            .iter()
            .zip(&self.k)
            .map(|(r, k)| {
                let (mut re, mut im) = (0.0, 0.0);
                for i in r.clone() {
                    let d = (x - self.pos[i]).norm();
                    let (sn, cs) = (self.phase[i] - s * k * d).sin_cos();
                    re += cs;
                    im += sn;
                }
                im.atan2(re)
            })
            .collect()
    }

    /// Mean cosine between the boresight and the direction to `x`.
    fn frontness(&self, x: &Vector3<f64>) -> f64 {
        let mut sum = 0.0;
        for (p, b) in self.pos.iter().zip(&self.bore) {
            let v = x - p;
            let n = v.norm();
            if n > 0.0 {
                sum += b.dot(&v) / n;
            }
        }
        sum / self.len().max(1) as f64
    }
}

/// `(sin a, cos a)` to about 5e-5: reduce to `[−π, π]`, Taylor series at
/// `a / 2`, double angle.
fn fast_sin_cos(a: f64) -> (f64, f64) {
    let t = a - TAU * (a * (1.0 / TAU)).round();
    let h = 0.5 * t;
    let h2 = h * h;
    let sh = h * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0 * (1.0 - h2 / 72.0))));
    let ch = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0 * (1.0 - h2 / 56.0)));
    (2.0 * sh * ch, 1.0 - 2.0 * sh * sh)
}

/// Wrap into `[−π, π)`.
fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

/// Huber weight (IRLS) and loss.
fn huber(r: f64, delta: f64) -> (f64, f64) {
    let a = r.abs();
    if a <= delta {
        (1.0, 0.5 * r * r)
    } else {
        (delta / a, delta * (a - 0.5 * delta))
    }
}

/// A regular grid over a box: points per axis and spacing.
struct Grid {
    min: Vector3<f64>,
    step: Vector3<f64>,
    n: [usize; 3],
}

impl Grid {
    fn new(region: &Region, cell: f64) -> Grid {
        let size = region.size();
        let mut n = [1usize; 3];
        let mut step = Vector3::zeros();
        for a in 0..3 {
            if size[a] > 1e-9 {
                n[a] = (size[a] / cell).ceil() as usize + 1;
                step[a] = size[a] / (n[a] - 1) as f64;
            }
        }
        Grid {
            min: region.min,
            step,
            n,
        }
    }

    fn count(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    fn point(&self, i: [usize; 3]) -> Vector3<f64> {
        Vector3::new(
            self.min.x + self.step.x * i[0] as f64,
            self.min.y + self.step.y * i[1] as f64,
            self.min.z + self.step.z * i[2] as f64,
        )
    }

    fn index(&self, i: [usize; 3]) -> usize {
        (i[2] * self.n[1] + i[1]) * self.n[0] + i[0]
    }
}

/// Evaluate the hologram on a grid; local maxima (face neighbours), best
/// first, at most `keep`.
fn grid_peaks(set: &ReadSet, s: f64, grid: &Grid, keep: usize) -> Vec<(f64, Vector3<f64>)> {
    let mut h = vec![0.0; grid.count()];
    for iz in 0..grid.n[2] {
        for iy in 0..grid.n[1] {
            for ix in 0..grid.n[0] {
                let i = [ix, iy, iz];
                h[grid.index(i)] = set.hologram_fast(s, &grid.point(i));
            }
        }
    }
    let mut peaks = Vec::new();
    for iz in 0..grid.n[2] {
        for iy in 0..grid.n[1] {
            for ix in 0..grid.n[0] {
                let i = [ix, iy, iz];
                let v = h[grid.index(i)];
                let mut is_max = true;
                for a in 0..3 {
                    for delta in [-1i64, 1] {
                        let j = i[a] as i64 + delta;
                        if j < 0 || j >= grid.n[a] as i64 {
                            continue;
                        }
                        let mut nb = i;
                        nb[a] = j as usize;
                        if h[grid.index(nb)] > v {
                            is_max = false;
                        }
                    }
                }
                if is_max {
                    peaks.push((v, grid.point(i)));
                }
            }
        }
    }
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    peaks.truncate(keep);
    peaks
}

/// Best point of a local grid of `2 half + 1` points per free axis around
/// `c`, kept inside `region`.
fn local_best(
    set: &ReadSet,
    s: f64,
    c: &Vector3<f64>,
    step: f64,
    half: i64,
    region: &Region,
    fast: bool,
) -> (f64, Vector3<f64>) {
    let size = region.size();
    let free = [size.x > 1e-9, size.y > 1e-9, size.z > 1e-9];
    let r = |a: usize| if free[a] { -half..=half } else { 0..=0 };
    let mut best = (f64::NEG_INFINITY, *c);
    for dz in r(2) {
        for dy in r(1) {
            for dx in r(0) {
                let p = region.clamp(&(c + Vector3::new(dx as f64, dy as f64, dz as f64) * step));
                let v = if fast {
                    set.hologram_fast(s, &p)
                } else {
                    set.hologram(s, &p)
                };
                if v > best.0 {
                    best = (v, p);
                }
            }
        }
    }
    best
}

/// Result of the hologram search for one sign.
struct Search {
    score: f64,
    start: Vector3<f64>,
}

/// Coarse-to-fine hologram search (module doc, step 1).
fn search(
    full: &ReadSet,
    coarse: &ReadSet,
    s: f64,
    region: &Region,
    cell: f64,
    keep: usize,
) -> Search {
    let grid = Grid::new(region, cell);
    let peaks = grid_peaks(coarse, s, &grid, keep.max(1));
    // Quarter-cell refinement with the coarse reads.
    let mut mid: Vec<(f64, Vector3<f64>)> = peaks
        .iter()
        .map(|(_, p)| local_best(coarse, s, p, cell / 4.0, 4, region, true))
        .collect();
    mid.sort_by(|a, b| b.0.total_cmp(&a.0));
    mid.truncate(3);
    // Sixteenth-cell refinement with every read.
    let fine: Vec<(f64, Vector3<f64>)> = mid
        .iter()
        .map(|(_, p)| local_best(full, s, p, cell / 16.0, 3, region, false))
        .collect();
    let best = fine.iter().map(|c| c.0).fold(f64::NEG_INFINITY, f64::max);
    // Mirror images of a planar aperture score alike: prefer the front.
    let pick = fine
        .iter()
        .filter(|c| c.0 >= 0.8 * best && full.frontness(&c.1) > 0.0)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .or_else(|| fine.iter().max_by(|a, b| a.0.total_cmp(&b.0)));
    match pick {
        Some(&(score, start)) => Search { score, start },
        None => Search {
            score: 0.0,
            start: region.clamp(&((region.min + region.max) / 2.0)),
        },
    }
}

/// Outcome of the refinement.
struct Fit {
    position: Vector3<f64>,
    sigma: Option<Vector3<f64>>,
}

/// Levenberg-Marquardt with Huber IRLS (module doc, step 2).
fn refine(
    set: &ReadSet,
    s: f64,
    start: Vector3<f64>,
    free: [bool; 3],
    region: &Region,
    cfg: &SarConfig,
) -> Fit {
    let axes: Vec<usize> = (0..3).filter(|a| free[*a]).collect();
    let na = axes.len();
    let nc = set.ranges.len();
    let np = na + nc;
    let mut x = start;
    let mut c = set.offsets(s, &x);
    let delta = cfg.huber_rad;

    let cost = |x: &Vector3<f64>, c: &[f64]| -> f64 {
        let mut sum = 0.0;
        for (f, r) in set.ranges.iter().enumerate() {
            for i in r.clone() {
                let d = (x - set.pos[i]).norm();
                sum += huber(wrap(set.phase[i] - s * set.k[f] * d - c[f]), delta).1;
            }
        }
        sum
    };
    // Normal equations at (x, c): JᵀWJ, JᵀWr, Σ w r².
    let normal = |x: &Vector3<f64>, c: &[f64]| -> (DMatrix<f64>, DVector<f64>, f64) {
        let mut a = DMatrix::zeros(np, np);
        let mut g = DVector::zeros(np);
        let mut wr2 = 0.0;
        let mut j = vec![0.0; np];
        for (f, r) in set.ranges.iter().enumerate() {
            for i in r.clone() {
                let v = x - set.pos[i];
                let d = v.norm().max(1e-9);
                let res = wrap(set.phase[i] - s * set.k[f] * d - c[f]);
                let (w, _) = huber(res, delta);
                j.iter_mut().for_each(|e| *e = 0.0);
                for (q, &ax) in axes.iter().enumerate() {
                    j[q] = -s * set.k[f] * v[ax] / d;
                }
                j[na + f] = -1.0;
                let nz: Vec<usize> = (0..na).chain(std::iter::once(na + f)).collect();
                for &p in &nz {
                    g[p] += w * j[p] * res;
                    for &q in &nz {
                        a[(p, q)] += w * j[p] * j[q];
                    }
                }
                wr2 += w * res * res;
            }
        }
        (a, g, wr2)
    };

    let mut mu = 1e-3;
    let mut current = cost(&x, &c);
    for _ in 0..cfg.max_iterations {
        let (a, g, _) = normal(&x, &c);
        let mut improved = false;
        for _ in 0..12 {
            let mut damped = a.clone();
            for p in 0..np {
                damped[(p, p)] += mu * (a[(p, p)] + 1e-9);
            }
            let Some(step) = damped.lu().solve(&(-&g)) else {
                mu *= 10.0;
                continue;
            };
            let mut xn = x;
            for (q, &ax) in axes.iter().enumerate() {
                xn[ax] += step[q];
            }
            let xn = region.clamp(&xn);
            let cn: Vec<f64> = c
                .iter()
                .enumerate()
                .map(|(f, cf)| wrap(cf + step[na + f]))
                .collect();
            let new = cost(&xn, &cn);
            if new.is_finite() && new <= current {
                let moved = (xn - x).norm();
                x = xn;
                c = cn;
                let gain = current - new;
                current = new;
                mu = (mu / 3.0).max(1e-12);
                improved = moved > 1e-10 || gain > 1e-15 * current.max(1e-300);
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    let (a, _, wr2) = normal(&x, &c);
    let dof = set.len().saturating_sub(np).max(1) as f64;
    let s2 = wr2 / dof;
    let sigma = a.try_inverse().and_then(|inv| {
        let mut sig = Vector3::zeros();
        for (q, &ax) in axes.iter().enumerate() {
            let v = inv[(q, q)] * s2;
            if !(v.is_finite() && v >= 0.0) {
                return None;
            }
            sig[ax] = v.sqrt();
        }
        Some(sig)
    });
    Fit { position: x, sigma }
}

/// Square roots of the eigenvalues of the covariance of the antenna
/// positions, largest first (singular values / sqrt(N)), m.
fn aperture_spread(pos: &[Vector3<f64>]) -> [f64; 3] {
    let n = pos.len().max(1) as f64;
    let mean = pos.iter().fold(Vector3::zeros(), |a, p| a + p) / n;
    let mut cov = Matrix3::zeros();
    for p in pos {
        let v = p - mean;
        cov += v * v.transpose();
    }
    cov /= n;
    let mut ev: Vec<f64> = cov
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .map(|v| v.max(0.0).sqrt())
        .collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    [ev[0], ev[1], ev[2]]
}

impl Localizer for PhaseSar {
    fn name(&self) -> &str {
        "sar"
    }

    fn localize(&self, obs: &TagObservations<'_>, device: &Device) -> TagEstimate {
        let cfg = &self.config;
        let fail =
            |n: usize, why: String| TagEstimate::unlocalized(obs.epc.clone(), n, self.name(), why);
        let period = device.reader.phase_period_rad;
        if !(period.is_finite() && period > 0.0) {
            return fail(
                obs.reads.len(),
                format!("phase period {period} rad in device.toml is not positive"),
            );
        }
        let scale = TAU / period;
        // Channels by carrier rounded to 1 kHz.
        let mut channels: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
        let mut n_phase = 0;
        for (i, (r, _)) in obs.reads.iter().enumerate() {
            let Some(ph) = r.phase_rad else { continue };
            n_phase += 1;
            if !(ph.is_finite() && ph >= 0.0 && ph < period + 1e-6) {
                return fail(
                    n_phase,
                    format!(
                        "phase {ph} rad outside the declared period [0, {period:.4}) rad; check phase_period_rad in device.toml"
                    ),
                );
            }
            let f = r.frequency_hz.unwrap_or(device.reader.frequency_hz);
            if !(f.is_finite() && f > 0.0) {
                return fail(n_phase, format!("carrier frequency {f} Hz is not positive"));
            }
            channels
                .entry((f / 1e3).round() as i64)
                .or_default()
                .push(i);
        }
        if n_phase == 0 {
            return fail(obs.reads.len(), "no phase".into());
        }
        if n_phase < cfg.min_reads {
            return fail(
                n_phase,
                format!(
                    "only {n_phase} reads with phase (need at least {})",
                    cfg.min_reads
                ),
            );
        }
        let mut set = ReadSet::default();
        let mut lambda_min = f64::INFINITY;
        let mut lambda_max: f64 = 0.0;
        for (khz, idx) in &channels {
            let lambda = wavelength_m(*khz as f64 * 1e3);
            lambda_min = lambda_min.min(lambda);
            lambda_max = lambda_max.max(lambda);
            let start = set.len();
            for &i in idx {
                let (r, wa) = &obs.reads[i];
                let ph = r.phase_rad.unwrap_or(0.0);
                set.pos.push(wa.translation.vector);
                set.bore.push(wa.rotation * Vector3::z());
                set.phase.push((ph * scale).rem_euclid(TAU));
            }
            set.ranges.push(start..set.len());
            set.k.push(scale * 4.0 * PI / lambda);
        }
        if set.pos.iter().any(|p| !p.iter().all(|v| v.is_finite())) {
            return fail(n_phase, "non-finite antenna position".into());
        }

        // Aperture.
        let lo = set
            .pos
            .iter()
            .fold(Vector3::repeat(f64::INFINITY), |a, p| a.inf(p));
        let hi = set
            .pos
            .iter()
            .fold(Vector3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
        let extent = (hi - lo).norm();
        if extent < lambda_max / 4.0 {
            return fail(
                n_phase,
                format!(
                    "all reads from one spot (aperture {extent:.3} m < lambda/4 = {:.3} m): phase cannot localize",
                    lambda_max / 4.0
                ),
            );
        }
        let spread = aperture_spread(&set.pos);

        // Region.
        let grown = Region {
            min: lo.map(|v| v - cfg.default_margin_m),
            max: hi.map(|v| v + cfg.default_margin_m),
        };
        let region = match &cfg.region {
            Some(user) => user.intersect(&grown).unwrap_or(*user),
            None => grown,
        };
        let size = region.size();
        let free = [size.x > 1e-9, size.y > 1e-9, size.z > 1e-9];
        let mut notes = Vec::new();
        if spread[1] < 0.01 && free.iter().all(|f| *f) {
            notes.push(
                "straight-line aperture: position is ambiguous about the rail; give --region with zero extent"
                    .to_string(),
            );
        }

        // Coarse cell, grown until the grid fits the point budget.
        let mut cell = cfg
            .coarse_cell_m
            .filter(|c| c.is_finite() && *c > 0.0)
            .unwrap_or(lambda_min / 8.0);
        while Grid::new(&region, cell).count() > cfg.max_coarse_points.max(1) {
            cell *= 1.25;
        }
        let coarse = set.subsample(cfg.coarse_reads_per_channel);
        let run = |s: f64| search(&set, &coarse, s, &region, cell, cfg.coarse_candidates);
        let (s, found) = match device.reader.phase_sign.factor() {
            Some(s) => (s, run(s)),
            None => {
                let pos = run(1.0);
                let neg = run(-1.0);
                let (s, best, other) = if neg.score > pos.score {
                    (-1.0, neg, pos.score)
                } else {
                    (1.0, pos, neg.score)
                };
                notes.push(format!(
                    "phase_sign auto: chose {} (hologram {:.2} vs {:.2})",
                    if s > 0.0 { "positive" } else { "negative" },
                    best.score,
                    other
                ));
                (s, best)
            }
        };
        let fit = refine(&set, s, found.start, free, &region, cfg);
        let position = fit.position;
        if !position.iter().all(|v| v.is_finite()) {
            return fail(n_phase, "refinement diverged".into());
        }
        let coherence = set.hologram(s, &position);
        if coherence < 0.3 {
            notes.push(format!(
                "low phase coherence {coherence:.2}: multipath, a wrong trajectory or a wrong phase_sign"
            ));
        }
        TagEstimate {
            epc: obs.epc.clone(),
            position: Some(position),
            sigma: fit.sigma,
            n_reads: n_phase,
            method: self.name().to_string(),
            note: (!notes.is_empty()).then(|| notes.join("; ")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_lands_in_half_open_interval() {
        for a in [-7.0, -PI, 0.0, PI, 3.0 * PI, 10.0] {
            let w = wrap(a);
            assert!((-PI..PI).contains(&w), "{a} -> {w}");
            assert!(((a - w) / TAU - ((a - w) / TAU).round()).abs() < 1e-12);
        }
    }

    #[test]
    fn fast_sin_cos_is_close() {
        for i in -2000..2000 {
            let a = f64::from(i) * 0.01;
            let (s, c) = fast_sin_cos(a);
            assert!(
                (s - a.sin()).abs() < 1e-4 && (c - a.cos()).abs() < 1e-4,
                "{a}"
            );
        }
    }

    #[test]
    fn huber_is_quadratic_then_linear() {
        let (w, l) = huber(0.2, 0.5);
        assert!((w - 1.0).abs() < 1e-15 && (l - 0.02).abs() < 1e-15);
        let (w, l) = huber(2.0, 0.5);
        assert!((w - 0.25).abs() < 1e-12 && (l - 0.875).abs() < 1e-12);
    }
}
