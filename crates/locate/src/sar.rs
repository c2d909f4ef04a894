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
//! A channel is an (antenna port, carrier) pair: every port has its own
//! cable, so its own offsets. Within a channel, reads are taken in time
//! order, and consecutive reads from one antenna position (within
//! [`SarConfig::merge_m`]: stop-and-go scans) are merged into their circular
//! mean, weighing its resultant length.
//!
//! 0. **Hologram** (offsets cancel within a channel):
//!    `H(x) = Σ_f |Σ_{i∈f} w_i exp(j(phi'_i − s k_f d_i(x)))| / Σ w`, in
//!    `[0, 1]` (1: every read explained up to a per-channel offset). With
//!    von Mises phase noise, `H` is the likelihood with the offsets
//!    maximised out, so it is the score that compares candidates.
//! 1. **Unwrapping**: each channel is split into runs along which the
//!    antenna moves less than `π/2` of scaled phase between reads
//!    (`k_f |Δp| < π/2`); a run is usable with 3 reads and an antenna path
//!    of an eighth of a wavelength. Unwrapped, a run gives range changes
//!    `u_i = d_i − d_first` with the offset gone. When under
//!    [`SarConfig::min_unwrapped`] of the reads lie in usable runs (too few
//!    reads per wavelength of motion, gaps) the row says so and step 2 is
//!    skipped.
//! 2. **Closed-form start** from the runs: `|x − p_i|² = (r_run + u_i)²` is
//!    linear in the position within the aperture's span and two unknowns
//!    per run, which are eliminated (Schur complement), so the cost is
//!    linear in the reads; the offset out of the span (the depth in front
//!    of a planar sweep, the distance from a rail) comes from the run
//!    ranges, its direction from the hologram (mirror image, or a circle of
//!    16 candidates around a rail). The start is then refined by
//!    Gauss-Newton on the range differences within runs (`u_i` against
//!    `d_i(x) − d_first(x)`, Cauchy weights): no offsets and no 2π
//!    ambiguity, so a wide basin that leads into the right lobe.
//! 3. **Refinement**: Levenberg-Marquardt over the free axes of `x` and every
//!    `c_f`, minimising `Σ w ρ(wrap(phi'_i − s k_f d_i(x) − c_f))` with
//!    residuals wrapped into `[−π, π)` and a robust loss `ρ`
//!    ([`PhaseLoss`], von Mises by default: its optimum is the hologram's
//!    maximum), by iteratively reweighted least squares. Every read touches
//!    the position and one offset, so the offsets are eliminated by a Schur
//!    complement and an iteration is linear in the reads. `c_f` starts at
//!    the hologram's per-channel phase.
//! 4. **Other lobes**: unless the result of step 3 is coherent
//!    ([`SarConfig::verify_coherence`]; always with
//!    [`SarConfig::global_search`]), hologram peaks are looked for on a grid
//!    at [`SarConfig::coarse_cell_m`] (with at most
//!    [`SarConfig::coarse_reads_total`] reads, evenly spread) in a box of
//!    [`SarConfig::local_search_m`] around it and over the whole region
//!    (the only search when the phase does not unwrap); the best
//!    [`SarConfig::refine_candidates`] of each are refined as in step 3,
//!    and the refined candidate of the highest hologram among those in
//!    front of the antennas ([`SarConfig::min_frontness`]) wins.
//!
//! **Sigma**: per axis the largest of the position block of
//! `(JᵀWJ)⁻¹ σ̂²`, `σ̂² = Σ w r² / (N − p) · (1 + ρ₁)/(1 − ρ₁)` (`ρ₁` the
//! lag-1 autocorrelation of the residuals along each channel), the
//! cluster-robust sandwich over voxels of antenna positions
//! ([`SarConfig::cluster_m`]), and the persistent share `ρ₁` of the
//! residual variance counted as a single look (see `fit_sigma`):
//! residuals from multipath or a tracking error are correlated and carry
//! less information than their count, and a pattern that persists over
//! the aperture biases the fit like one observation.
//! 5. **Sign**: with `phase_sign = "auto"` both signs are solved and the
//!    one with the higher hologram is kept (said in the note).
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
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::ops::Range;

use nalgebra::{Matrix3, Vector3};
use tagtwin_core::{Flag, TagEstimate, wavelength_m};
use tagtwin_rf::{PatchPattern, Reflector};

use crate::steps::Region;
use crate::{Localizer, ScanEvidence, TagEvidence};

mod scene;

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
    /// Reads used by the coarse stages over all channels (at least 4 per
    /// channel).
    pub coarse_reads_total: usize,
    /// Local maxima of the coarse grid refined further.
    pub coarse_candidates: usize,
    /// Robust loss on the wrapped residual of the refinement.
    pub loss: PhaseLoss,
    /// User search region (`--region`), world frame; zero extent fixes an
    /// axis.
    pub region: Option<Region>,
    /// Growth of the antenna-position box for the default region, m.
    pub default_margin_m: f64,
    /// Fewest reads with phase needed to localize.
    pub min_reads: usize,
    /// Maximum Levenberg-Marquardt iterations.
    pub max_iterations: usize,
    /// Spread (RMS) of the antenna positions along an axis for that axis
    /// to count as spanned by the aperture, m. A rail spans one axis, a
    /// sweep over a shelf face two.
    pub min_aperture_m: f64,
    /// Fewest reads, as a fraction, inside runs that unwrap for the closed
    /// form start to be tried; below it, the global hologram search.
    pub min_unwrapped: f64,
    /// Hologram coherence (0..1) of the closed-form result from which it is
    /// trusted as is; under it, other lobes are searched near it and over
    /// the whole region (step 4 of the module doc).
    pub verify_coherence: f64,
    /// Coherence under which the row gets a "low phase coherence" note.
    pub low_coherence: f64,
    /// Half size of the box searched around the closed-form result for a
    /// better hologram lobe, m.
    pub local_search_m: f64,
    /// Hologram peaks refined by Levenberg-Marquardt, best first, per
    /// search (local and global).
    pub refine_candidates: usize,
    /// Fewest mean cosine between the antenna boresight and the direction
    /// to a candidate for it to count as in front (read in the beam).
    pub min_frontness: f64,
    /// Consecutive reads on a channel whose antenna positions lie within
    /// this distance of the first are merged into one entry, m.
    pub merge_m: f64,
    /// Cluster size of the robust sigma, m; `None`: the larger of half the
    /// shortest wavelength and half the aperture's RMS spread.
    pub cluster_m: Option<f64>,
    /// Search for other lobes (near the closed-form result and over the
    /// whole region) even when the closed-form result is coherent (safer,
    /// slower).
    pub global_search: bool,
    /// Known planar reflectors (shelf boards, back panels, floor, walls),
    /// world frame: when not empty, step 6 of the module doc models their
    /// specular paths (`localize --reflectors`).
    pub reflectors: Vec<Reflector>,
    /// Half size of the box around the point-source estimate in which the
    /// multipath model's hologram is maximised, m.
    pub reflector_search_m: f64,
    /// With reflectors: fit the tag's dipole axis, which weighs each path by
    /// the tag's gain in its direction of arrival (a half-wave dipole
    /// pattern, 48 axes over a hemisphere, two rounds of position and axis);
    /// `false` models an isotropic tag (loop or near-field tags, tags on
    /// metal) and costs less than half.
    pub fit_tag_axis: bool,
    /// Panels (bounded reflectors) farther than this from the point-source
    /// estimate are left out of the model, m; unbounded planes (floor,
    /// walls) always count.
    pub reflector_reach_m: f64,
}

impl Default for SarConfig {
    fn default() -> Self {
        SarConfig {
            coarse_cell_m: None,
            max_coarse_points: 60_000,
            coarse_reads_per_channel: 64,
            coarse_candidates: 8,
            loss: PhaseLoss::VonMises,
            region: None,
            default_margin_m: 1.5,
            min_reads: 8,
            max_iterations: 100,
            coarse_reads_total: 512,
            min_aperture_m: 0.01,
            min_unwrapped: 0.5,
            verify_coherence: 0.9,
            low_coherence: 0.3,
            local_search_m: 0.25,
            refine_candidates: 3,
            global_search: false,
            min_frontness: 0.25,
            merge_m: 1e-3,
            cluster_m: None,
            reflectors: Vec::new(),
            reflector_search_m: 0.2,
            fit_tag_axis: true,
            reflector_reach_m: 2.0,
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
    /// Weight: consecutive reads from the same antenna position are merged
    /// into one entry (their circular mean) weighing their resultant length.
    w: Vec<f64>,
    /// Total weight.
    total_w: f64,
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
                out.w.push(self.w[i]);
                out.total_w += self.w[i];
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
                re += self.w[i] * cs;
                im += self.w[i] * sn;
            }
            total += re.hypot(im);
        }
        total / self.total_w.max(1e-300)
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
                re += self.w[i] * cs;
                im += self.w[i] * sn;
            }
            total += re.hypot(im);
        }
        total / self.total_w.max(1e-300)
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
                    re += self.w[i] * cs;
                    im += self.w[i] * sn;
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
    // Round to nearest by the 1.5·2^52 trick (plain adds, which vectorize
    // on baseline x86-64, where `f64::round` is a libm call); exact for
    // |a| < 2^50 rad.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let turns = (a * (1.0 / TAU) + MAGIC) - MAGIC;
    let t = a - TAU * turns;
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

/// The loss on a wrapped phase residual `r` (scaled phase, rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PhaseLoss {
    /// `2 (1 − cos r)`: the negative log-likelihood of von Mises phase
    /// noise, so the optimum is the hologram's maximum; bounded (a read
    /// half a cycle off costs 4, like a 2 rad Gaussian residual) and smooth
    /// across the wrap. IRLS weight `sin r / r`.
    VonMises,
    /// Huber with this threshold, rad: quadratic, then linear.
    Huber(f64),
}

impl PhaseLoss {
    /// IRLS weight and loss at `r`.
    fn eval(self, r: f64) -> (f64, f64) {
        match self {
            PhaseLoss::VonMises => {
                let w = if r.abs() < 1e-6 { 1.0 } else { r.sin() / r };
                (w.max(0.0), 2.0 * (1.0 - r.cos()))
            }
            PhaseLoss::Huber(delta) => huber(r, delta),
        }
    }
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
) -> (f64, Vector3<f64>) {
    let size = region.size();
    let free = [size.x > 1e-9, size.y > 1e-9, size.z > 1e-9];
    let r = |a: usize| if free[a] { -half..=half } else { 0..=0 };
    let mut best = (f64::NEG_INFINITY, *c);
    for dz in r(2) {
        for dy in r(1) {
            for dx in r(0) {
                let p = region.clamp(&(c + Vector3::new(dx as f64, dy as f64, dz as f64) * step));
                let v = set.hologram_fast(s, &p);
                if v > best.0 {
                    best = (v, p);
                }
            }
        }
    }
    best
}

/// Hologram peaks over `region` (module doc, step 4): local maxima of a
/// grid at `cell`, each refined on a local grid a quarter of the cell, best
/// first, at most `keep`.
fn hologram_peaks(
    coarse: &ReadSet,
    s: f64,
    region: &Region,
    cell: f64,
    keep: usize,
) -> Vec<(f64, Vector3<f64>)> {
    let grid = Grid::new(region, cell);
    let peaks = grid_peaks(coarse, s, &grid, keep.max(1));
    let mut mid: Vec<(f64, Vector3<f64>)> = peaks
        .iter()
        .map(|(_, p)| local_best(coarse, s, p, cell / 4.0, 2, region))
        .collect();
    mid.sort_by(|a, b| b.0.total_cmp(&a.0));
    mid
}

/// Outcome of the refinement.
struct Fit {
    position: Vector3<f64>,
    /// Per-channel offsets `c_f`, rad.
    offsets: Vec<f64>,
    sigma: Option<Vector3<f64>>,
}

/// Normal equations of the refinement at `(x, c)`, with the per-channel
/// offsets kept apart for a Schur complement: every read touches the free
/// position axes and one offset.
struct Normal {
    axx: Matrix3<f64>,
    gx: Vector3<f64>,
    axc: Vec<Vector3<f64>>,
    acc: Vec<f64>,
    gc: Vec<f64>,
    wr2: f64,
}

impl Normal {
    fn build(
        set: &ReadSet,
        s: f64,
        x: &Vector3<f64>,
        c: &[f64],
        mask: &Vector3<f64>,
        loss: PhaseLoss,
    ) -> Normal {
        let nc = set.ranges.len();
        let mut n = Normal {
            axx: Matrix3::zeros(),
            gx: Vector3::zeros(),
            axc: vec![Vector3::zeros(); nc],
            acc: vec![0.0; nc],
            gc: vec![0.0; nc],
            wr2: 0.0,
        };
        for (f, r) in set.ranges.iter().enumerate() {
            let sk = s * set.k[f];
            let (mut axc, mut acc, mut gc) = (Vector3::zeros(), 0.0, 0.0);
            for i in r.clone() {
                let v = x - set.pos[i];
                let d = v.norm().max(1e-9);
                let res = wrap(set.phase[i] - sk * d - c[f]);
                let (w, _) = loss.eval(res);
                let w = w * set.w[i];
                let jx = (v * (-sk / d)).component_mul(mask);
                n.axx += (w * jx) * jx.transpose();
                n.gx += (w * res) * jx;
                axc -= w * jx;
                acc += w;
                gc -= w * res;
                n.wr2 += w * res * res;
            }
            n.axc[f] = axc;
            n.acc[f] = acc;
            n.gc[f] = gc;
        }
        n
    }

    /// Position block of the Schur complement, damped by `mu`; fixed axes
    /// get an identity row so their step is zero.
    fn reduced(&self, mu: f64, mask: &Vector3<f64>) -> (Matrix3<f64>, Vector3<f64>, Vec<f64>) {
        let mut m = self.axx;
        for a in 0..3 {
            m[(a, a)] += mu * self.axx[(a, a)] + 1e-12;
        }
        let acc: Vec<f64> = self.acc.iter().map(|v| v * (1.0 + mu) + 1e-12).collect();
        let mut rhs = -self.gx;
        for ((axc, gc), a) in self.axc.iter().zip(&self.gc).zip(&acc) {
            m -= axc * axc.transpose() / *a;
            rhs += axc * (gc / a);
        }
        for a in 0..3 {
            if mask[a] == 0.0 {
                for b in 0..3 {
                    m[(a, b)] = 0.0;
                    m[(b, a)] = 0.0;
                }
                m[(a, a)] = 1.0;
                rhs[a] = 0.0;
            }
        }
        (m, rhs, acc)
    }
}

/// 1 on the free axes, 0 on the fixed ones (a Jacobian mask).
fn axis_mask(free: [bool; 3]) -> Vector3<f64> {
    Vector3::from_fn(|a, _| if free[a] { 1.0 } else { 0.0 })
}

/// Levenberg-Marquardt with IRLS on the robust loss (module doc, step 3).
fn refine(
    set: &ReadSet,
    s: f64,
    start: Vector3<f64>,
    free: [bool; 3],
    region: &Region,
    cfg: &SarConfig,
) -> Fit {
    let mask = axis_mask(free);
    let nc = set.ranges.len();
    let mut x = start;
    let mut c = set.offsets(s, &x);
    let loss = cfg.loss;
    let cost = |x: &Vector3<f64>, c: &[f64]| -> f64 {
        let mut sum = 0.0;
        for (f, r) in set.ranges.iter().enumerate() {
            let sk = s * set.k[f];
            for i in r.clone() {
                let d = (x - set.pos[i]).norm();
                sum += set.w[i] * loss.eval(wrap(set.phase[i] - sk * d - c[f])).1;
            }
        }
        sum
    };

    let mut mu = 1e-3;
    let mut current = cost(&x, &c);
    for _ in 0..cfg.max_iterations {
        let n = Normal::build(set, s, &x, &c, &mask, loss);
        let mut improved = false;
        for _ in 0..12 {
            let (m, rhs, acc) = n.reduced(mu, &mask);
            let Some(dx) = m.lu().solve(&rhs) else {
                mu *= 10.0;
                continue;
            };
            let xn = region.clamp(&(x + dx));
            let cn: Vec<f64> = (0..nc)
                .map(|f| wrap(c[f] + (-n.gc[f] - n.axc[f].dot(&dx)) / acc[f]))
                .collect();
            let new = cost(&xn, &cn);
            if new.is_finite() && new <= current {
                let moved = (xn - x).norm();
                let gain = current - new;
                x = xn;
                c = cn;
                current = new;
                mu = (mu / 3.0).max(1e-12);
                improved = moved > 1e-10 || gain > 1e-12 * current.max(1e-300);
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    Fit {
        position: x,
        offsets: c,
        sigma: None,
    }
}

/// Position sigma of a refined fit (module doc, "Sigma"): per axis the
/// largest of
/// - the AR(1)-inflated model covariance, `(M⁻¹)_aa σ̂² (1 + ρ₁)/(1 − ρ₁)`;
/// - the cluster-robust sandwich `M⁻¹ (Σ_c g_c g_cᵀ) M⁻¹ · C/(C − 1)`, `g_c`
///   the score of the reads whose antenna lies in cluster `c` (voxels of
///   `cluster_m`): multipath and tracking errors are alike for reads taken
///   at nearly the same place, whatever the channel;
/// - the persistent part of the residuals as a single look,
///   `(M⁻¹)_aa Σ w r² · ρ₁`: a share `ρ₁` of the residual variance carries
///   over from read to read (multipath, tracking drift), and a pattern
///   that persists along the whole aperture biases the fit as one
///   observation would. Zero for white residuals; measured per axis, it
///   brings the share of errors within 2 sigma to 0.79-0.94 on the
///   simulated retail-rack and shelf-markers scans and on the AdaRF rails
///   (0.14-0.72 without it).
///
/// `M` is the position block of the Schur complement.
fn fit_sigma(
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
    // Jacobian minus its weighted mean over the channel.
    let mut clusters: BTreeMap<[i64; 3], Vector3<f64>> = BTreeMap::new();
    for (f, r) in set.ranges.iter().enumerate() {
        let sk = s * set.k[f];
        let mean_j = if n.acc[f] > 0.0 {
            -n.axc[f] / n.acc[f]
        } else {
            Vector3::zeros()
        };
        for i in r.clone() {
            let v = x - set.pos[i];
            let d = v.norm().max(1e-9);
            let res = wrap(set.phase[i] - sk * d - c[f]);
            let w = cfg.loss.eval(res).0 * set.w[i];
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
        // The persistent share of the residual variance as one look.
        let persistent = inv[(a, a)] * n.wr2 * rho;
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

/// Pooled lag-1 autocorrelation of the wrapped residuals along each
/// channel (reads in time order), clamped to `[0, 0.98]`.
fn residual_correlation(set: &ReadSet, s: f64, x: &Vector3<f64>, c: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (f, r) in set.ranges.iter().enumerate() {
        let sk = s * set.k[f];
        let mut prev: Option<f64> = None;
        for i in r.clone() {
            let res = wrap(set.phase[i] - sk * (x - set.pos[i]).norm() - c[f]);
            den += res * res;
            if let Some(p) = prev {
                num += p * res;
            }
            prev = Some(res);
        }
    }
    if den > 0.0 {
        (num / den).clamp(0.0, 0.98)
    } else {
        0.0
    }
}

/// A run of reads on one channel along which the phase unwraps safely:
/// between consecutive reads the antenna moves less than a quarter of a
/// phase cycle's worth of range (`k |Δp| < π/2`).
struct Segment {
    /// Reads of the run (indices into the read set).
    range: Range<usize>,
    /// Range change since the run's first read, m, from the unwrapped phase.
    du: Vec<f64>,
}

/// How much of a tag's phase unwraps.
#[derive(Clone, Copy, Debug, Default)]
struct UnwrapStats {
    /// Reads inside usable runs.
    unwrapped: usize,
    /// Usable runs.
    runs: usize,
}

/// Split every channel into unwrappable runs (module doc, step 1). A run is
/// usable with at least 3 reads and an antenna path of at least an eighth
/// of a wavelength.
fn unwrap_runs(set: &ReadSet, s: f64) -> (Vec<Segment>, UnwrapStats) {
    let mut out = Vec::new();
    let mut stats = UnwrapStats::default();
    for (f, r) in set.ranges.iter().enumerate() {
        let k = set.k[f];
        // Wavenumber of the range (not the scaled phase) for the length test.
        let min_path = PI / (4.0 * k);
        let mut flush = |run: Range<usize>, psi: &[f64], out: &mut Vec<Segment>| {
            if run.len() < 3 {
                return;
            }
            let p0 = set.pos[run.start];
            let path = run
                .clone()
                .map(|i| (set.pos[i] - p0).norm())
                .fold(0.0, f64::max);
            if path < min_path {
                return;
            }
            stats.unwrapped += run.len();
            stats.runs += 1;
            out.push(Segment {
                range: run,
                du: psi.iter().map(|v| (v - psi[0]) / (s * k)).collect(),
            });
        };
        let mut run_start = r.start;
        let mut psi: Vec<f64> = Vec::new();
        for i in r.clone() {
            if i > run_start {
                let step = k * (set.pos[i] - set.pos[i - 1]).norm();
                if step >= FRAC_PI_2 {
                    flush(run_start..i, &psi, &mut out);
                    run_start = i;
                    psi.clear();
                }
            }
            match psi.last() {
                None => psi.push(set.phase[i]),
                Some(&prev) => {
                    let last = set.phase[i - 1];
                    psi.push(prev + wrap(set.phase[i] - last));
                }
            }
        }
        flush(run_start..r.end, &psi, &mut out);
    }
    (out, stats)
}

/// Gauss-Newton on the unwrapped runs (module doc, step 2): minimise
/// `Σ ρ(u_i − (d_i(x) − d_first(x)))` over the free axes of `x`, with a
/// Cauchy weight at a tenth of a wavelength (an unwrapping slip costs
/// little). Range differences within a run carry no offset and no 2π
/// ambiguity, so the basin is wide: this takes a rough closed-form start
/// into the right lobe of the wrapped problem.
fn refine_runs(
    set: &ReadSet,
    runs: &[Segment],
    start: Vector3<f64>,
    free: [bool; 3],
    region: &Region,
) -> Vector3<f64> {
    let mask = axis_mask(free);
    let mut x = start;
    let mut mu = 1e-3;
    let cost = |x: &Vector3<f64>, delta: f64| -> f64 {
        let mut sum = 0.0;
        for run in runs {
            let d0 = (x - set.pos[run.range.start]).norm();
            for (j, i) in run.range.clone().enumerate().skip(1) {
                let r = run.du[j] - ((x - set.pos[i]).norm() - d0);
                sum += set.w[i] * (r / delta).powi(2).ln_1p();
            }
        }
        sum
    };
    // A tenth of the longest wavelength of the range (k is of the scaled
    // phase, 4π/λ · 2π/P ≥ 4π/λ).
    let delta = set
        .k
        .iter()
        .map(|k| 0.1 * 4.0 * PI / k)
        .fold(0.0, f64::max)
        .max(1e-4);
    let mut current = cost(&x, delta);
    for _ in 0..50 {
        let mut a = Matrix3::zeros();
        let mut g = Vector3::zeros();
        for run in runs {
            let v0 = x - set.pos[run.range.start];
            let d0 = v0.norm().max(1e-9);
            let u0 = v0 / d0;
            for (j, i) in run.range.clone().enumerate().skip(1) {
                let v = x - set.pos[i];
                let d = v.norm().max(1e-9);
                let r = run.du[j] - (d - d0);
                let w = set.w[i] / (1.0 + (r / delta).powi(2));
                let jac = (-(v / d - u0)).component_mul(&mask);
                a += (w * jac) * jac.transpose();
                g += (w * r) * jac;
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut m = a;
            for q in 0..3 {
                m[(q, q)] += mu * a[(q, q)] + 1e-12;
                if mask[q] == 0.0 {
                    m[(q, q)] = 1.0;
                }
            }
            let Some(dx) = m.lu().solve(&(-g)) else {
                mu *= 10.0;
                continue;
            };
            let xn = region.clamp(&(x + dx.component_mul(&mask)));
            let new = cost(&xn, delta);
            if new.is_finite() && new <= current {
                improved = (xn - x).norm() > 1e-7;
                x = xn;
                current = new;
                mu = (mu / 3.0).max(1e-12);
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    x
}

/// Principal frame of the antenna positions.
struct Aperture {
    centre: Vector3<f64>,
    /// Columns: principal axes, largest spread first.
    axes: Matrix3<f64>,
    /// Spread along each axis (RMS), m.
    spread: [f64; 3],
}

impl Aperture {
    fn of(pos: &[Vector3<f64>]) -> Aperture {
        let n = pos.len().max(1) as f64;
        let centre = pos.iter().fold(Vector3::zeros(), |a, p| a + p) / n;
        let mut cov = Matrix3::zeros();
        for p in pos {
            let v = p - centre;
            cov += v * v.transpose();
        }
        cov /= n;
        let eig = cov.symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|a, b| eig.eigenvalues[*b].total_cmp(&eig.eigenvalues[*a]));
        let mut axes = Matrix3::zeros();
        let mut spread = [0.0; 3];
        for (j, &o) in order.iter().enumerate() {
            axes.set_column(j, &eig.eigenvectors.column(o));
            spread[j] = eig.eigenvalues[o].max(0.0).sqrt();
        }
        Aperture {
            centre,
            axes,
            spread,
        }
    }

    /// Axes with a spread of at least `min_m`.
    fn rank(&self, min_m: f64) -> usize {
        self.spread.iter().filter(|s| **s >= min_m).count()
    }
}

/// Closed-form start from the unwrapped runs (module doc, step 2).
///
/// Within run `s`, `d_i = r_s + u_i` with `u_i` known, so
/// `|x − p_i|² = (r_s + u_i)²`, which is linear in the aperture
/// coordinates `a` of `x`, `r_s` and `q_s = r_s² − |x − c|²`:
/// `−2 a·p̂_i − 2 r_s u_i − q_s = u_i² − |p̂_i|²` (`p̂` the antenna position in
/// the aperture frame). The per-run unknowns are eliminated (Schur
/// complement), so the cost is linear in the reads. The offset from the
/// aperture's span, `|x_⊥|² = r_s² − q_s − |a|²`, is the median over runs;
/// its direction is not observed (mirror image, or a circle around a
/// rail), so candidates are returned for the hologram to choose from.
fn linear_candidates(
    set: &ReadSet,
    runs: &[Segment],
    ap: &Aperture,
    rank: usize,
) -> Vec<Vector3<f64>> {
    let mask = Vector3::from_fn(|j, _| if j < rank { 1.0 } else { 0.0 });
    let local = |p: &Vector3<f64>| (ap.axes.transpose() * (p - ap.centre)).component_mul(&mask);
    let mut m = Matrix3::zeros();
    let mut v = Vector3::zeros();
    struct RunSums {
        b: nalgebra::Matrix2<f64>,
        c: nalgebra::Matrix3x2<f64>,
        yb: nalgebra::Vector2<f64>,
    }
    let mut sums = Vec::with_capacity(runs.len());
    for run in runs {
        let mut s = RunSums {
            b: nalgebra::Matrix2::zeros(),
            c: nalgebra::Matrix3x2::zeros(),
            yb: nalgebra::Vector2::zeros(),
        };
        let mut a_sum = Matrix3::zeros();
        let mut ya = Vector3::zeros();
        for (j, i) in run.range.clone().enumerate() {
            let p = local(&set.pos[i]);
            let u = run.du[j];
            let ai = -2.0 * p;
            let bi = nalgebra::Vector2::new(-2.0 * u, -1.0);
            let y = u * u - p.norm_squared();
            let w = set.w[i];
            a_sum += w * ai * ai.transpose();
            ya += w * y * ai;
            s.b += w * bi * bi.transpose();
            s.c += w * ai * bi.transpose();
            s.yb += w * y * bi;
        }
        let Some(binv) = s.b.try_inverse() else {
            continue;
        };
        if !binv.iter().all(|e| e.is_finite()) {
            continue;
        }
        m += a_sum - s.c * binv * s.c.transpose();
        v += ya - s.c * binv * s.yb;
        s.b = binv;
        sums.push(s);
    }
    if sums.is_empty() {
        return Vec::new();
    }
    for j in rank..3 {
        for i in 0..3 {
            m[(i, j)] = 0.0;
            m[(j, i)] = 0.0;
        }
        m[(j, j)] = 1.0;
        v[j] = 0.0;
    }
    let Some(a) = m.lu().solve(&v) else {
        return Vec::new();
    };
    if !a.iter().all(|e| e.is_finite()) {
        return Vec::new();
    }
    let mut perp2: Vec<f64> = sums
        .iter()
        .map(|s| {
            let z = s.b * (s.yb - s.c.transpose() * a);
            z[0] * z[0] - z[1] - a.norm_squared()
        })
        .filter(|v| v.is_finite())
        .collect();
    perp2.sort_by(f64::total_cmp);
    let rho = perp2
        .get(perp2.len() / 2)
        .map_or(0.0, |v| v.max(0.0).sqrt());
    let base = ap.centre + ap.axes * a;
    let e = |j: usize| ap.axes.column(j).into_owned();
    match rank {
        3 => vec![base],
        2 => vec![base + e(2) * rho, base - e(2) * rho],
        _ => (0..16)
            .map(|q| {
                let t = f64::from(q) * TAU / 16.0;
                base + (e(1) * t.cos() + e(2) * t.sin()) * rho
            })
            .collect(),
    }
}

impl Localizer for PhaseSar {
    fn name(&self) -> &str {
        "sar"
    }

    fn localize(&self, obs: &TagEvidence<'_>, scan: &ScanEvidence<'_>) -> TagEstimate {
        if obs.reads.is_empty() {
            return crate::no_reads_row(obs, self.name());
        }
        let device = scan.device;
        let cfg = &self.config;
        let fail =
            |n: usize, why: Flag| TagEstimate::unlocalized(obs.epc.clone(), n, self.name(), why);
        let period = device.reader.phase_period_rad;
        if !(period.is_finite() && period > 0.0) {
            return fail(
                obs.reads.len(),
                Flag::Note(format!(
                    "phase period {period} rad in device.toml is not positive"
                )),
            );
        }
        let scale = TAU / period;
        // Channels: antenna port and carrier rounded to 1 kHz (every port
        // has its own cable, so its own offsets).
        let mut channels: BTreeMap<(u32, i64), Vec<usize>> = BTreeMap::new();
        let mut n_phase = 0;
        for (i, (r, _)) in obs.reads.iter().enumerate() {
            let Some(ph) = r.phase_rad else { continue };
            n_phase += 1;
            if !(ph.is_finite() && ph >= 0.0 && ph < period + 1e-6) {
                return fail(
                    n_phase,
                    Flag::Note(format!(
                        "phase {ph} rad outside the declared period [0, {period:.4}) rad; check phase_period_rad in device.toml"
                    )),
                );
            }
            let f = r.frequency_hz.unwrap_or(device.reader.frequency_hz);
            if !(f.is_finite() && f > 0.0) {
                return fail(
                    n_phase,
                    Flag::Note(format!("carrier frequency {f} Hz is not positive")),
                );
            }
            channels
                .entry((r.antenna, (f / 1e3).round() as i64))
                .or_default()
                .push(i);
        }
        if n_phase == 0 {
            return fail(obs.reads.len(), Flag::NoPhase);
        }
        if n_phase < cfg.min_reads {
            return fail(
                n_phase,
                Flag::TooFewReads {
                    n: n_phase,
                    need: cfg.min_reads,
                },
            );
        }
        let mut set = ReadSet::default();
        let mut lambda_min = f64::INFINITY;
        let mut lambda_max: f64 = 0.0;
        // The reader antenna's pattern per channel (step 6).
        let mut patterns = Vec::with_capacity(channels.len());
        for ((port, khz), idx) in &mut channels {
            patterns.push(match device.antenna(*port) {
                Some(a) => PatchPattern {
                    gain_dbi: a.gain_dbi,
                    beamwidth_deg: a.beamwidth_deg,
                    ..PatchPattern::default()
                },
                None => PatchPattern::default(),
            });
            idx.sort_by(|a, b| obs.reads[*a].0.time_s.total_cmp(&obs.reads[*b].0.time_s));
            let lambda = wavelength_m(*khz as f64 * 1e3);
            lambda_min = lambda_min.min(lambda);
            lambda_max = lambda_max.max(lambda);
            let start = set.len();
            // Merge runs of reads from one antenna position (stop-and-go
            // scans): their circular mean, weighing its resultant length.
            let mut j = 0;
            while j < idx.len() {
                let wa = &obs.reads[idx[j]].1;
                let p0 = wa.translation.vector;
                let (mut re, mut im) = (0.0, 0.0);
                let mut m = j;
                while m < idx.len() {
                    let (r, wm) = &obs.reads[idx[m]];
                    if m > j && (wm.translation.vector - p0).norm() > cfg.merge_m {
                        break;
                    }
                    let (sn, cs) = (r.phase_rad.unwrap_or(0.0) * scale).sin_cos();
                    re += cs;
                    im += sn;
                    m += 1;
                }
                let weight = re.hypot(im);
                set.pos.push(p0);
                set.bore.push(wa.rotation * Vector3::z());
                set.phase.push(im.atan2(re).rem_euclid(TAU));
                set.w.push(weight.max(1e-9));
                set.total_w += weight.max(1e-9);
                j = m;
            }
            set.ranges.push(start..set.len());
            set.k.push(scale * 4.0 * PI / lambda);
        }
        if set.pos.iter().any(|p| !p.iter().all(|v| v.is_finite())) {
            return fail(n_phase, Flag::Note("non-finite antenna position".into()));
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
                Flag::Note(format!(
                    "all reads from one spot (aperture {extent:.3} m < lambda/4 = {:.3} m): phase cannot localize",
                    lambda_max / 4.0
                )),
            );
        }
        let ap = Aperture::of(&set.pos);
        let rank = ap.rank(cfg.min_aperture_m).max(1);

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
        let mut notes: Vec<Flag> = Vec::new();
        if rank == 1 && free.iter().all(|f| *f) {
            notes.push(Flag::AmbiguousAperture);
        }
        let coarse = set.subsample(
            cfg.coarse_reads_per_channel
                .min((cfg.coarse_reads_total / set.ranges.len().max(1)).max(4)),
        );

        let signs: Vec<f64> = match device.reader.phase_sign.factor() {
            Some(s) => vec![s],
            None => vec![1.0, -1.0],
        };
        let mut tried = Vec::new();
        for &s in &signs {
            tried.push(self.solve(&set, &coarse, s, &region, free, rank, &ap, lambda_min));
        }
        let best = tried
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.coherence.total_cmp(&b.1.coherence))
            .map(|(i, _)| i)
            .unwrap_or(0);
        let s = signs[best];
        if signs.len() == 2 {
            notes.push(Flag::Note(format!(
                "phase_sign auto: chose {} (coherence {:.2} vs {:.2})",
                if s > 0.0 { "positive" } else { "negative" },
                tried[best].coherence,
                tried[1 - best].coherence
            )));
        }
        let sol = tried.swap_remove(best);
        notes.extend(sol.notes.into_iter().map(Flag::Note));
        let mut position = sol.fit.position;
        if !position.iter().all(|v| v.is_finite()) {
            return fail(n_phase, Flag::Note("refinement diverged".into()));
        }
        if !cfg.reflectors.is_empty() {
            let near = scene::nearby(&cfg.reflectors, &position, cfg.reflector_reach_m);
            if near.is_empty() {
                notes.push(Flag::Note(format!(
                    "no reflector within {} m and no unbounded plane: point-source model only",
                    cfg.reflector_reach_m
                )));
            } else {
                let model = scene::SceneModel {
                    reflectors: near,
                    patterns: &patterns,
                    scale,
                    tag_axis: None,
                };
                let (x, h) = model.search(
                    &set,
                    s,
                    &position,
                    free,
                    &region,
                    cfg.reflector_search_m,
                    cfg.fit_tag_axis,
                );
                notes.push(Flag::Note(format!(
                    "multipath of {} reflectors modelled: moved {:.3} m, coherence {:.2} (point source {:.2})",
                    model.reflectors.len(),
                    (x - position).norm(),
                    h,
                    sol.coherence
                )));
                position = x;
            }
        }
        if sol.coherence < cfg.low_coherence {
            notes.push(Flag::LowCoherence {
                coherence: sol.coherence,
            });
        }
        TagEstimate {
            epc: obs.epc.clone(),
            position: Some(position),
            sigma: sol.fit.sigma,
            n_reads: n_phase,
            method: self.name().to_string(),
            flags: notes,
        }
    }
}

/// One sign's solution.
struct Solution {
    fit: Fit,
    coherence: f64,
    notes: Vec<String>,
}

impl PhaseSar {
    /// Unwrap, closed-form start, refine; the global hologram search when
    /// the phase does not unwrap or the result is not coherent.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &self,
        set: &ReadSet,
        coarse: &ReadSet,
        s: f64,
        region: &Region,
        free: [bool; 3],
        rank: usize,
        ap: &Aperture,
        lambda_min: f64,
    ) -> Solution {
        let cfg = &self.config;
        let mut notes = Vec::new();
        let (runs, stats) = unwrap_runs(set, s);
        let unwrapped = stats.unwrapped as f64 / set.len().max(1) as f64;
        let mut direct: Option<(Fit, f64)> = None;
        if unwrapped >= cfg.min_unwrapped {
            let cands = linear_candidates(set, &runs, ap, rank);
            let start = cands
                .iter()
                .map(|p| {
                    let p = region.clamp(p);
                    (coarse.hologram_fast(s, &p), p)
                })
                .filter(|(h, _)| h.is_finite())
                .collect::<Vec<_>>();
            if let Some(start) = pick_front(&start, set, cfg.min_frontness) {
                let start = refine_runs(set, &runs, start, free, region);
                let fit = refine(set, s, start, free, region, cfg);
                let h = set.hologram(s, &fit.position);
                direct = Some((fit, h));
            }
        } else {
            notes.push(format!(
                "unwrapping unreliable: {:.0}% of reads in runs that unwrap (the antenna moves more than lambda/8 between reads on a channel); used the global hologram search",
                100.0 * unwrapped
            ));
        }
        let cell = cfg
            .coarse_cell_m
            .filter(|c| c.is_finite() && *c > 0.0)
            .unwrap_or(lambda_min / 8.0);
        // Hologram peaks close to the closed-form result (a better lobe),
        // and over the whole region unless the closed-form result is
        // coherent and `global_search` is off.
        let mut peaks = Vec::new();
        let trusted = !cfg.global_search
            && direct
                .as_ref()
                .is_some_and(|(_, h)| *h >= cfg.verify_coherence);
        if let Some((fit, _)) = direct.as_ref().filter(|_| !trusted) {
            let r = Vector3::repeat(cfg.local_search_m);
            let area = Region {
                min: fit.position - r,
                max: fit.position + r,
            }
            .intersect(region)
            .unwrap_or(*region);
            peaks.extend(
                hologram_peaks(coarse, s, &area, cell, cfg.coarse_candidates)
                    .into_iter()
                    .take(cfg.refine_candidates),
            );
        }
        let need_global = !trusted;
        if need_global {
            let mut gcell = cell;
            while Grid::new(region, gcell).count() > cfg.max_coarse_points.max(1) {
                gcell *= 1.25;
            }
            peaks.extend(
                hologram_peaks(coarse, s, region, gcell, cfg.coarse_candidates)
                    .into_iter()
                    .take(cfg.refine_candidates),
            );
        }
        let mut refined: Vec<(f64, Fit)> = Vec::new();
        if let Some((fit, h)) = direct.take() {
            refined.push((h, fit));
        }
        for (_, p) in &peaks {
            if refined
                .iter()
                .any(|(_, f)| (f.position - p).norm() < cell / 2.0)
            {
                continue;
            }
            let fit = refine(set, s, *p, free, region, cfg);
            refined.push((set.hologram(s, &fit.position), fit));
        }
        let scored: Vec<(f64, Vector3<f64>)> =
            refined.iter().map(|(h, f)| (*h, f.position)).collect();
        if let Some(best) = pick_front(&scored, set, cfg.min_frontness)
            && let Some(i) = refined.iter().position(|(_, f)| f.position == best)
        {
            let (h, fit) = refined.swap_remove(i);
            direct = Some((fit, h));
        }
        let (fit, coherence) = direct.unwrap_or_else(|| {
            (
                Fit {
                    position: region.clamp(&ap.centre),
                    offsets: Vec::new(),
                    sigma: None,
                },
                0.0,
            )
        });
        let mut fit = fit;
        if !fit.offsets.is_empty() {
            let cluster_m = cfg
                .cluster_m
                .filter(|c| c.is_finite() && *c > 0.0)
                .unwrap_or((lambda_min / 2.0).max(ap.spread[0] / 2.0));
            fit.sigma = fit_sigma(set, s, &fit, free, cfg, cluster_m);
        }
        Solution {
            fit,
            coherence,
            notes,
        }
    }
}

/// Among candidates `(score, point)`, the best of those in front of the
/// antennas (mean cosine between the boresight and the direction to the
/// point at least `min_front`): tags are read in the beam, and a planar
/// aperture cannot tell a tag from its mirror image behind it. The best
/// overall when none is in front.
fn pick_front(
    cands: &[(f64, Vector3<f64>)],
    set: &ReadSet,
    min_front: f64,
) -> Option<Vector3<f64>> {
    cands
        .iter()
        .filter(|c| set.frontness(&c.1) >= min_front)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .or_else(|| cands.iter().max_by(|a, b| a.0.total_cmp(&b.0)))
        .map(|c| c.1)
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
