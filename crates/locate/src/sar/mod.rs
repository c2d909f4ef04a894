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
//!    [`SarConfig::local_search_m`] around it, and over the whole region
//!    (the only search when the phase does not unwrap) on a grid whose cell
//!    grows by 1.25 until it has at most [`SarConfig::max_coarse_points`]
//!    points. Of each grid, the best [`SarConfig::coarse_candidates`] local
//!    maxima (over the face neighbours) are moved to the best point of a
//!    grid a quarter cell fine around them; the best
//!    [`SarConfig::refine_candidates`] of each search are refined as in
//!    step 3, and the refined candidate of the highest hologram among those
//!    in front of the antennas ([`SarConfig::min_frontness`]) wins. Every
//!    grid point is evaluated ([`SarConfig::coarse_search`]): by default
//!    the coarse reads are laid out once in `f32` arrays and applied to
//!    blocks of points (a grid row) in a loop the compiler vectorizes,
//!    which gives `H` to about `1e-5` of the point-by-point evaluation
//!    ([`CoarseSearch::Exhaustive`], kept as the reference) at a sixth of
//!    its time. No cheaper bound prunes these grids: `H` has fringes of
//!    `2π / k` (16 cm at 2π phase, 8 cm at π), and a box of side `a` lets
//!    each read's phase move by about `k a`, so a bound on a box tells
//!    nothing until `a` is a centimetre or two, far under the cell.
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
use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;
use tagtwin_core::{Flag, TagEstimate, wavelength_m};
use tagtwin_rf::{PatchPattern, Reflector};

use crate::steps::Region;
use crate::{Localizer, ScanEvidence, TagEvidence};

mod batch;
mod hologram;
mod readset;
mod refine;
mod scene;
mod sigma;
mod start;
mod unwrap;

use hologram::{Grid, hologram_peaks};
use readset::ReadSet;
pub use refine::PhaseLoss;
use refine::{Fit, refine};
use sigma::fit_sigma;
use start::{Aperture, linear_candidates, refine_runs};
use unwrap::unwrap_runs;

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
    /// How the coarse grids of step 4 are evaluated.
    pub coarse_search: CoarseSearch,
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
            coarse_search: CoarseSearch::Batched,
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

/// How step 4 of the module doc evaluates the coarse hologram on its grids.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CoarseSearch {
    /// Point by point in `f64`: the reference the others are tested
    /// against.
    Exhaustive,
    /// The same grids, with the reads applied to blocks of points at once
    /// in `f32` (vectorized); `H` agrees with `Exhaustive` to about `1e-5`.
    #[default]
    Batched,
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

/// Wrap into `[−π, π)`.
fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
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
                hologram_peaks(
                    coarse,
                    s,
                    &area,
                    cell,
                    cfg.coarse_candidates,
                    cfg.coarse_search,
                )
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
                hologram_peaks(
                    coarse,
                    s,
                    region,
                    gcell,
                    cfg.coarse_candidates,
                    cfg.coarse_search,
                )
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
    use std::f64::consts::{PI, TAU};

    use super::*;

    #[test]
    fn wrap_lands_in_half_open_interval() {
        for a in [-7.0, -PI, 0.0, PI, 3.0 * PI, 10.0] {
            let w = wrap(a);
            assert!((-PI..PI).contains(&w), "{a} -> {w}");
            assert!(((a - w) / TAU - ((a - w) / TAU).round()).abs() < 1e-12);
        }
    }
}
