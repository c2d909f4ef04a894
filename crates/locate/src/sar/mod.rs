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
//!    blocks of 64 points in a loop the compiler vectorizes,
//!    which gives `H` to about `1e-5` of the point-by-point evaluation
//!    ([`CoarseSearch::Exhaustive`], kept as the reference) at a twentieth
//!    of its time. No cheaper bound prunes these grids: `H` has fringes of
//!    `2π / k` (16 cm at 2π phase, 8 cm at π), and a box of side `a` lets
//!    each read's phase move by about `k a`, so a bound on a box tells
//!    nothing until `a` is a centimetre or two, far under the cell.
//!    [`CoarseSearch::Pyramid`] (opt-in) replaces the whole region's grid,
//!    when its cell had to grow past λ/8, by two stages: a smooth
//!    surrogate, the hologram of short looks (runs of a channel's reads
//!    within λ/2, each with its own offset: a look of span `b` resolves
//!    only the angle, about `λ/2b`, so its magnitude varies over tens of
//!    centimetres), on a grid [`SarConfig::pyramid_cell_factor`] times
//!    coarser; then the hologram at λ/8 only in boxes of
//!    [`SarConfig::pyramid_box_m`] around the surrogate's best
//!    [`SarConfig::pyramid_boxes`] maxima. It is a heuristic, not a bound:
//!    the true peak can lie outside every box.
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
//! [`SarConfig::default_margin_m`] (not behind the antennas along an axis
//! every boresight points along by at least [`SarConfig::min_frontness`]),
//! intersected with [`SarConfig::region`] when given; an axis of zero extent is fixed. A straight-line aperture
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
use tagtwin_core::{Flag, PhaseOffset, TagEstimate, wavelength_m};
use tagtwin_rf::{PatchPattern, Reflector};

use crate::steps::Region;
use crate::{Localizer, ScanEvidence, TagEvidence};

mod batch;
mod hologram;
mod offsets;
mod readset;
mod refine;
mod scene;
mod sigma;
mod significance;
mod start;
mod unwrap;

use hologram::{Grid, hologram_peaks};
pub use offsets::{OffsetConfig, OffsetEstimate, estimate_phase_offsets};
use readset::ReadSet;
pub use refine::PhaseLoss;
use refine::{Fit, refine};
use sigma::fit_sigma;
use significance::{ambiguity, chance_corrected, false_alarm, null_weight};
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
    /// With reflectors: per antenna position, visit only the planes that
    /// can reflect toward or stand between it and the search box
    /// (`tagtwin_rf::cull`); the estimate is the same bit for bit, at a
    /// cost that grows with the planes near the tag rather than with all
    /// of them. `false` is the reference computation (the tests and the
    /// `reflectors` bench compare the two).
    pub cull_reflectors: bool,
    /// The reader's phase offsets per channel (estimated over the scan, see
    /// [`estimate_phase_offsets`]); `None`: those of device.toml (usually
    /// none). Channels with a known offset share one unknown per tag.
    pub phase_offsets: Option<Vec<PhaseOffset>>,
    /// Refine the neighbouring lobes of the kept peak (half a wavelength
    /// along and across the direction from the aperture) and widen the
    /// sigma over those that explain the phase as well (costs six
    /// refinements per tag).
    pub probe_lobes: bool,
    /// Largest false-alarm probability of the hologram peak (the chance
    /// that phases carrying no information peak as high somewhere in the
    /// region) for the phase to count as localizing the tag; above it the
    /// row is flagged and its sigma mixes the peak's with the region's
    /// spread, by the least probability that noise made the peak.
    pub max_false_alarm: f64,
    /// [`CoarseSearch::Pyramid`]: the span of a look, m; `None`: half the
    /// shortest wavelength.
    pub pyramid_look_m: Option<f64>,
    /// [`CoarseSearch::Pyramid`]: the looks' grid cell over the whole
    /// region's grid cell (λ/8, grown to stay under
    /// [`SarConfig::max_coarse_points`]).
    pub pyramid_cell_factor: f64,
    /// [`CoarseSearch::Pyramid`]: boxes searched at λ/8
    /// ([`SarConfig::coarse_cell_m`]), around the best local maxima of the
    /// looks' grid.
    pub pyramid_boxes: usize,
    /// [`CoarseSearch::Pyramid`]: half size of each box, m.
    pub pyramid_box_m: f64,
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
            cull_reflectors: true,
            phase_offsets: None,
            max_false_alarm: 0.01,
            probe_lobes: true,
            pyramid_look_m: None,
            pyramid_cell_factor: 3.0,
            pyramid_boxes: 8,
            pyramid_box_m: 0.3,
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
    /// [`CoarseSearch::Batched`], and the grid over the whole region in
    /// two stages (step 4 of the module doc): the hologram of short looks
    /// on a grid [`SarConfig::pyramid_cell_factor`] times coarser, then
    /// the hologram at the fine cell only around its best
    /// [`SarConfig::pyramid_boxes`] maxima.
    Pyramid,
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
#[inline(always)]
pub(crate) fn wrap(a: f64) -> f64 {
    // The nearest whole turn by the 1.5·2^52 trick (plain adds, where
    // `rem_euclid` is a slow software `fmod` and `round` a libm call on
    // baseline x86-64); exact for |a| < 2^50 rad, then onto [−π, π).
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let turns = (a * (1.0 / TAU) + MAGIC) - MAGIC;
    let w = a - TAU * turns;
    if w >= PI {
        w - TAU
    } else if w < -PI {
        w + TAU
    } else {
        w
    }
}

impl Localizer for PhaseSar {
    fn name(&self) -> &str {
        "sar"
    }

    fn localize(&self, obs: &TagEvidence<'_>, scan: &ScanEvidence<'_>) -> TagEstimate {
        self.localize_within(obs, scan, None)
    }
}

impl PhaseSar {
    /// [`Localizer::localize`] with a per-tag prior region (for example the
    /// RSSI centroid's 95 % box, which `auto` passes): the search region is
    /// intersected with it (kept whole when they do not meet), so the
    /// hologram's look-elsewhere, its peaks and the sigma of a tag whose
    /// phase is not significant are those of the prior's box.
    pub fn localize_within(
        &self,
        obs: &TagEvidence<'_>,
        scan: &ScanEvidence<'_>,
        prior: Option<&Region>,
    ) -> TagEstimate {
        self.localize_guided(obs, scan, prior, None)
    }

    /// [`PhaseSar::localize_within`] with an independent estimate of the
    /// tag, `guide = (position, per-axis sigma)` (`auto` passes the RSSI
    /// centroid's): when the hologram has comparable peaks (within the
    /// noise of the best one, so the phase cannot tell them apart), the
    /// peak most probable under the guide's Gaussian is kept instead of
    /// the highest, and the row says so ([`Flag::PeakByPrior`]). The sigma
    /// still covers every comparable peak.
    pub fn localize_guided(
        &self,
        obs: &TagEvidence<'_>,
        scan: &ScanEvidence<'_>,
        prior: Option<&Region>,
        guide: Option<(Vector3<f64>, Vector3<f64>)>,
    ) -> TagEstimate {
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
        // The reader's known offsets (the config's estimate, else
        // device.toml's): their channels come first and share one group.
        let known = cfg
            .phase_offsets
            .as_deref()
            .unwrap_or(&device.reader.phase_offsets);
        let lookup = |port: u32, khz: i64| {
            known
                .iter()
                .find(|o| o.port == port && o.khz() == khz)
                .map(|o| o.offset_rad)
        };
        let mut channels: Vec<KnownChannel> = channels
            .into_iter()
            .map(|(key, idx)| (key, idx, lookup(key.0, key.1)))
            .collect();
        channels.sort_by_key(|c| c.2.is_none());
        let n_known = channels.iter().filter(|c| c.2.is_some()).count();
        // The reader antenna's pattern per channel (step 6).
        let mut patterns = Vec::with_capacity(channels.len());
        for ((port, khz), idx, offset) in &mut channels {
            let offset = offset.unwrap_or(0.0);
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
                    let (sn, cs) = ((r.phase_rad.unwrap_or(0.0) - offset) * scale).sin_cos();
                    re += cs;
                    im += sn;
                    m += 1;
                }
                let weight = re.hypot(im);
                set.pos.push(p0);
                set.bore.push(wa.rotation * Vector3::z());
                set.phase.push(im.atan2(re).rem_euclid(TAU));
                set.t.push(obs.reads[idx[j]].0.time_s);
                set.w.push(weight.max(1e-9));
                set.total_w += weight.max(1e-9);
                j = m;
            }
            set.ranges.push(start..set.len());
            set.k.push(scale * 4.0 * PI / lambda);
        }
        // Offset groups: one for the known channels, one per other channel.
        let base = usize::from(n_known > 0);
        set.group = (0..channels.len())
            .map(|f| if f < n_known { 0 } else { base + f - n_known })
            .collect();
        set.n_groups = base + channels.len() - n_known;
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

        // Region: the antenna positions grown by the margin, except behind
        // the antennas along an axis every boresight points along (a shelf
        // sweep, an aisle walk facing one side): tags are read in the beam.
        let mut grown = Region {
            min: lo.map(|v| v - cfg.default_margin_m),
            max: hi.map(|v| v + cfg.default_margin_m),
        };
        for a in 0..3 {
            let (bmin, bmax) = set
                .bore
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(m, x), b| {
                    (m.min(b[a]), x.max(b[a]))
                });
            if bmin >= cfg.min_frontness {
                grown.min[a] = lo[a];
            } else if bmax <= -cfg.min_frontness {
                grown.max[a] = hi[a];
            }
        }
        let region = match &cfg.region {
            Some(user) => user.intersect(&grown).unwrap_or(*user),
            None => grown,
        };
        let region = prior.and_then(|p| p.intersect(&region)).unwrap_or(region);
        let size = region.size();
        let free = [size.x > 1e-9, size.y > 1e-9, size.z > 1e-9];
        let mut notes: Vec<Flag> = Vec::new();
        if rank == 1 && free.iter().all(|f| *f) {
            notes.push(Flag::AmbiguousAperture);
        }
        // Every offset group costs one read: what is left must over-determine
        // the position.
        let n_free = free.iter().filter(|f| **f).count();
        if set.len() < set.n_groups + n_free + 3 {
            return fail(
                n_phase,
                Flag::UnderdeterminedPhase {
                    reads: set.len(),
                    offsets: set.n_groups,
                },
            );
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
        let mut sol = tried.swap_remove(best);
        notes.extend(std::mem::take(&mut sol.notes).into_iter().map(Flag::Note));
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
                    cull_planes: cfg.cull_reflectors,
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
        let kappa = chance_corrected(sol.coherence, set.chance_coherence());
        if kappa < cfg.low_coherence {
            notes.push(Flag::LowCoherence { coherence: kappa });
        }
        // Neighbouring lobes: half a wavelength along the direction from the
        // aperture and across it, refined; a lobe the search did not refine
        // may explain the phase as well (the integer-lobe error of phase
        // ranging), and `ambiguity` then widens the sigma over it.
        if cfg.probe_lobes && !sol.candidates.is_empty() {
            let x = sol.fit.position;
            let u = (x - ap.centre)
                .try_normalize(1e-9)
                .unwrap_or_else(Vector3::x);
            let v = u
                .cross(&Vector3::z())
                .try_normalize(1e-9)
                .unwrap_or_else(Vector3::y);
            let w = u.cross(&v);
            for dir in [u, v, w] {
                for k in [-1.0, 1.0] {
                    let start = region.clamp(&(x + dir * (k * lambda_max / 2.0)));
                    let fit = refine(&set, s, start, free, &region, cfg);
                    let h = set.hologram(s, &fit.position);
                    sol.candidates.push((h, fit.position));
                }
            }
        }
        let mut sigma = sol.fit.sigma;
        // Whether the phase says anything: the highest peak against noise.
        let false_alarm = false_alarm(&set, s, &position, &region, free, lambda_min);
        let amb = ambiguity(&sol, &set, cfg.min_frontness);
        // Comparable peaks and an independent estimate: keep the peak it
        // makes most probable (the phase cannot tell them apart).
        if let (Some(amb), Some((g, gs))) = (&amb, guide) {
            let pick = amb.most_probable(&g, &gs);
            if (pick - position).norm() > 1e-9 {
                let mut fit = refine(&set, s, pick, free, &region, cfg);
                if !fit.offsets.is_empty() {
                    fit.sigma =
                        fit_sigma(&set, s, &fit, free, cfg, cluster_m(cfg, lambda_min, &ap));
                }
                if fit.position.iter().all(|v| v.is_finite()) && fit.sigma.is_some() {
                    notes.push(Flag::PeakByPrior {
                        moved_m: (fit.position - position).norm(),
                    });
                    position = fit.position;
                    sigma = fit.sigma;
                }
            }
        }
        if false_alarm > cfg.max_false_alarm {
            // A mixture: the peak with its own sigma, or (the chance that
            // noise made it) anywhere in the region, uniform.
            let spread = region.size() / 12f64.sqrt();
            let centre = (region.min + region.max) / 2.0;
            let w0 = null_weight(false_alarm);
            let peak = sigma.unwrap_or(spread);
            sigma = Some(Vector3::from_fn(|a, _| {
                ((1.0 - w0) * peak[a].powi(2)
                    + w0 * (spread[a].powi(2) + (centre[a] - position[a]).powi(2)))
                .sqrt()
            }));
            notes.push(Flag::PhaseNotSignificant { false_alarm });
        }
        if let Some(amb) = amb {
            if let Some(sg) = sigma.as_mut() {
                *sg = sg.sup(&amb.half_spread_from(&position));
            }
            notes.push(Flag::AmbiguousPeaks {
                peaks: amb.at.len(),
                spread_m: amb.spread_from(&position),
            });
        }
        TagEstimate {
            epc: obs.epc.clone(),
            position: Some(position),
            sigma,
            n_reads: n_phase,
            method: self.name().to_string(),
            flags: notes,
        }
    }
}

/// A channel `(port, kHz)`, its reads and its known reader offset.
type KnownChannel = ((u32, i64), Vec<usize>, Option<f64>);

/// One sign's solution.
struct Solution {
    fit: Fit,
    coherence: f64,
    notes: Vec<String>,
    /// Every refined candidate, `(H, position)`, the kept one included.
    candidates: Vec<(f64, Vector3<f64>)>,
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
            // The pyramid only where the grid at the fine cell would not
            // fit (the whole region's cell had to grow): where it fits,
            // that grid is the exhaustive search.
            let pyramid = (cfg.coarse_search == CoarseSearch::Pyramid && gcell > cell)
                .then(|| {
                    let p = hologram::Pyramid {
                        look_m: cfg
                            .pyramid_look_m
                            .filter(|v| v.is_finite() && *v > 0.0)
                            .unwrap_or(lambda_min / 2.0),
                        per_look: 4,
                        max_entries: cfg.coarse_reads_total,
                        cell_m: gcell * cfg.pyramid_cell_factor.max(1.0),
                        boxes: cfg.pyramid_boxes.max(1),
                        box_m: cfg.pyramid_box_m.max(cell),
                    };
                    hologram::pyramid_peaks(set, coarse, s, region, cell, cfg.coarse_candidates, &p)
                })
                .flatten();
            let global = pyramid.unwrap_or_else(|| {
                hologram_peaks(
                    coarse,
                    s,
                    region,
                    gcell,
                    cfg.coarse_candidates,
                    cfg.coarse_search,
                )
            });
            peaks.extend(global.into_iter().take(cfg.refine_candidates));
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
        let candidates = scored.clone();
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
            fit.sigma = fit_sigma(set, s, &fit, free, cfg, cluster_m(cfg, lambda_min, ap));
        }
        Solution {
            fit,
            coherence,
            notes,
            candidates,
        }
    }
}

/// The voxel of the cluster-robust sandwich: [`SarConfig::cluster_m`], or
/// half the shortest wavelength or of the aperture's largest spread.
fn cluster_m(cfg: &SarConfig, lambda_min: f64, ap: &Aperture) -> f64 {
    cfg.cluster_m
        .filter(|c| c.is_finite() && *c > 0.0)
        .unwrap_or((lambda_min / 2.0).max(ap.spread[0] / 2.0))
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
