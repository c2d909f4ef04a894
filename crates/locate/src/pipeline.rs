//! The localize pipeline as one library call: what `tagtwin localize`
//! runs, so a user of the crate gets what the CLI gets.
//!
//! [`run`] takes one scan's evidence ([`ScanEvidence`]), a read-probability
//! model for the Bayesian methods and a [`PipelineConfig`], and returns a
//! row per tag of the log with the method that produced it, the timings of
//! its stages and the read efficiency it used ([`Localized`]):
//!
//! - `centroid`, `sar`: one [`Localizer`] over every tag.
//! - `pf`, `grid`: the model tabulated once ([`BayesLocalizer`]), a pass over
//!   every tag, and with [`Efficiency::Auto`] the scan's read efficiency
//!   estimated from the first pass's positions (every tag's) and a second
//!   pass when the scan loses clearly more replies than the model expects.
//! - `sar`, `auto`: first the reader's phase offset per channel, estimated
//!   jointly over the scan's tags unless given
//!   ([`PhaseOffsetSource`]).
//! - `auto`: sar over the tags with enough reads with phase; a sar row is
//!   kept when sar flags nothing against it (low coherence, a peak noise
//!   could give, too few reads for its offsets) and, when its hologram has
//!   comparable peaks, it lies inside the 95 % region of the RSSI
//!   centroid's row and its widened sigma is still the smaller; the other tags
//!   get the fallback ([`Fallback`]: the centroid by default, or pf, which
//!   then runs over those tags only, the other tags' positions joining its
//!   efficiency estimate).
//!
//! Last, the trajectory's own uncertainty ([`PipelineConfig::pose_sigma_m`])
//! is added in quadrature to every sigma.

use std::borrow::Cow;
use std::time::Instant;

use rayon::prelude::*;
use tagtwin_core::{Flag, PhaseOffset, TagEstimate};

use crate::bayes::{BayesMethod, GridConfig, PfConfig, StepOrder};
use crate::bayes_driver::{BayesLocalizer, BayesOptions, estimate_efficiency};
use crate::centroid::RssiCentroid;
use crate::evidence::ScanEvidence;
use crate::model::ReadModel;
use crate::sar::{OffsetConfig, OffsetEstimate, PhaseSar, SarConfig, estimate_phase_offsets};
use crate::steps::Region;
use crate::{Localizer, localize_all};

/// Localization methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Particle filter over reads and non-reads (Turner et al., Algorithm 1).
    Pf,
    /// Recursive grid Bayes filter (BFVP), the baseline of Turner's Table I.
    Grid,
    /// RSSI-ranging weighted centroid along the antenna boresight (baseline).
    Centroid,
    /// Phase: coherent hologram search, then Levenberg-Marquardt on the
    /// wrapped phase with per-channel offsets (needs a phase column).
    Sar,
    /// Per tag, from what its reads carry: `sar` where its fit is coherent
    /// and significant against the look-elsewhere of its search (with
    /// comparable peaks: inside the RSSI centroid's 95 % region and surer
    /// than it); the fallback
    /// ([`PipelineConfig::fallback`], the centroid by default) for the
    /// others, with sar's reason in the flags.
    Auto,
}

impl Method {
    /// Every method, in the order the CLI lists them.
    pub const ALL: [Method; 5] = [
        Method::Pf,
        Method::Grid,
        Method::Centroid,
        Method::Sar,
        Method::Auto,
    ];

    /// The method's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Pf => "pf",
            Method::Grid => "grid",
            Method::Centroid => "centroid",
            Method::Sar => "sar",
            Method::Auto => "auto",
        }
    }

    /// Whether the method reads a read-probability model.
    pub fn uses_model(self) -> bool {
        matches!(self, Method::Pf | Method::Grid | Method::Auto)
    }
}

/// The read efficiency of a scan relative to the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Efficiency {
    /// Estimated from a first pass.
    Auto,
    /// A fixed share in (0, 1].
    Fixed(f64),
}

/// Settings of the Bayesian methods (`pf`, `grid`, and the pf of `auto`).
#[derive(Clone, Debug, PartialEq)]
pub struct BayesConfig {
    /// Use RSSI as well as reads and non-reads.
    pub use_rssi: bool,
    /// Particles (pf).
    pub particles: usize,
    /// Seed (pf): each tag draws from its own stream of it.
    pub seed: u64,
    /// Grid cell over the whole search region (grid), m.
    pub grid_cell_m: f64,
    /// Refinement cell around a compact posterior (grid), m.
    pub grid_fine_m: f64,
    /// Read efficiency of the scan relative to the model.
    pub efficiency: Efficiency,
    /// Power of the likelihood (see [`BayesOptions::temper`]).
    pub temper: f64,
    /// With [`Efficiency::Auto`], at most this many passes: each after the
    /// first runs at the efficiency estimated at the previous pass's
    /// positions (a fixed-point iteration, since positions fitted at one
    /// efficiency bias the next estimate towards it), stopping when the
    /// estimate moves less than 5 %. 2: one estimate (at the positions
    /// fitted assuming 1).
    pub efficiency_passes: usize,
    /// Where each tag's filter searches: inside the RSSI centroid's 95 %
    /// box ([`SarPrior::Centroid`]) or the region from its reads alone.
    pub prior: SarPrior,
}

impl Default for BayesConfig {
    fn default() -> Self {
        BayesConfig {
            use_rssi: false,
            particles: 256,
            seed: 1,
            grid_cell_m: 0.2,
            grid_fine_m: 0.1,
            efficiency: Efficiency::Auto,
            temper: 0.02,
            efficiency_passes: 2,
            prior: SarPrior::Centroid,
        }
    }
}

/// Where the phase methods (`sar`, `auto`) take the reader's per-channel
/// phase offsets from.
#[derive(Clone, Debug, PartialEq)]
pub enum PhaseOffsetSource {
    /// device.toml's `[[phase_offset]]` tables when it has them, else
    /// estimated jointly over the scan's tags ([`estimate_phase_offsets`]);
    /// when no table can be made, an offset per channel.
    Estimate(OffsetConfig),
    /// device.toml's tables when it has them, else an offset per channel.
    Device,
    /// An offset per channel per tag, whatever device.toml says.
    PerChannel,
    /// This table.
    Table(Vec<PhaseOffset>),
}

impl Default for PhaseOffsetSource {
    fn default() -> Self {
        PhaseOffsetSource::Estimate(OffsetConfig::default())
    }
}

/// The phase offsets a run used.
#[derive(Clone, Debug, PartialEq)]
pub enum UsedOffsets {
    /// No phase method ran.
    None,
    /// An offset per channel per tag (the reason when a table was wanted).
    PerChannel(Option<String>),
    /// device.toml's or the given table.
    Given(usize),
    /// Estimated over the scan.
    Estimated(OffsetEstimate),
}

/// What `auto` gives a tag whose phase does not localize it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fallback {
    /// The RSSI centroid (default: no model to get wrong; on every
    /// simulated scene and link-constant draw we have, it beats pf with
    /// the nominal analytic model).
    Centroid,
    /// The particle filter over the read-probability model (with a model
    /// calibrated for the reader).
    Pf,
}

/// Settings of one pipeline run.
#[derive(Clone, Debug)]
pub struct PipelineConfig {
    /// The method.
    pub method: Method,
    /// Search region limit for every method (world frame); an axis with
    /// zero extent is fixed.
    pub region: Option<Region>,
    /// The Bayesian methods.
    pub bayes: BayesConfig,
    /// The phase method (its `region` is replaced by [`Self::region`]).
    pub sar: SarConfig,
    /// The trajectory's own position uncertainty, m, one sigma per axis:
    /// the part that does not average out over a tag's reads. Added in
    /// quadrature to every sigma; positions are unchanged.
    pub pose_sigma_m: f64,
    /// The reader's per-channel phase offsets (sar, auto).
    pub phase_offsets: PhaseOffsetSource,
    /// What `auto` gives the tags sar does not localize.
    pub fallback: Fallback,
    /// Where `auto`'s sar searches each tag.
    pub sar_prior: SarPrior,
}

/// Where `auto`'s sar searches a tag's hologram.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SarPrior {
    /// Inside the RSSI centroid's 95 % box (default): the reads' ranges
    /// and the antenna's boresight rule out the lobes of the far side of
    /// an aisle, of the floor and behind the reader, which a phase
    /// hologram of a few tens of reads cannot tell apart.
    #[default]
    Centroid,
    /// The whole search region (sar's own).
    None,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            method: Method::Auto,
            region: None,
            bayes: BayesConfig::default(),
            sar: SarConfig::default(),
            pose_sigma_m: 0.0,
            phase_offsets: PhaseOffsetSource::default(),
            fallback: Fallback::Centroid,
            sar_prior: SarPrior::Centroid,
        }
    }
}

impl PipelineConfig {
    /// The defaults with `method`.
    pub fn with_method(method: Method) -> Self {
        PipelineConfig {
            method,
            ..PipelineConfig::default()
        }
    }
}

/// Where the time of a run went, seconds of wall time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Model tables and rounds (the Bayesian methods), and the joint phase
    /// offsets.
    pub setup_s: f64,
    /// The per-tag work, every pass.
    pub tags_s: f64,
}

/// The result of [`run`].
#[derive(Clone, Debug)]
pub struct Localized {
    /// A row per tag of the log (per selected tag when the scan is limited,
    /// [`ScanEvidence::with_tags`]), in tag-id order.
    pub rows: Vec<TagEstimate>,
    /// Where the time went.
    pub timings: Timings,
    /// The read efficiency the Bayesian methods used (1 when none ran).
    pub efficiency: f64,
    /// Whether a Bayesian method localized any row.
    pub used_model: bool,
    /// The phase offsets the phase methods used.
    pub phase_offsets: UsedOffsets,
}

impl Localized {
    /// `(method, rows)` per value of the method column, in order of first
    /// appearance.
    pub fn method_counts(&self) -> Vec<(String, usize)> {
        let mut v: Vec<(String, usize)> = Vec::new();
        for r in &self.rows {
            match v.iter_mut().find(|(m, _)| *m == r.method) {
                Some((_, n)) => *n += 1,
                None => v.push((r.method.clone(), 1)),
            }
        }
        v
    }

    /// Rows with a position.
    pub fn localized(&self) -> usize {
        self.rows.iter().filter(|r| r.position.is_some()).count()
    }

    /// Rows `auto` gave to pf after sar failed on them.
    pub fn after_sar_failed(&self) -> usize {
        self.rows
            .iter()
            .filter(|r| r.flags.iter().any(|f| matches!(f, Flag::SarFailed(_))))
            .count()
    }
}

/// Progress of the per-tag passes (a bar on a terminal, nothing in a
/// library call).
pub trait Progress: Sync {
    /// A pass over `total` tags starts.
    fn start(&self, _stage: &str, _total: usize) {}
    /// One tag done.
    fn inc(&self) {}
    /// The pass is over.
    fn finish(&self) {}
}

/// No progress output.
pub struct NoProgress;

impl Progress for NoProgress {}

/// Localize every tag of `scan` with `cfg.method`; `model` is used by the
/// Bayesian methods (pf, grid, and the pf of auto).
pub fn run(
    scan: &ScanEvidence<'_>,
    model: &dyn ReadModel,
    cfg: &PipelineConfig,
    progress: &dyn Progress,
) -> Localized {
    let mut out = match cfg.method {
        Method::Centroid => single(scan, &RssiCentroid::default(), progress),
        Method::Sar => {
            let t0 = Instant::now();
            let (sar, used) = phase_sar(scan, cfg, progress);
            let setup_s = t0.elapsed().as_secs_f64();
            let mut out = single(scan, &sar, progress);
            out.timings.setup_s += setup_s;
            out.phase_offsets = used;
            out
        }
        Method::Pf | Method::Grid => bayes(scan, cfg.method, cfg, model, None, progress),
        Method::Auto => auto(scan, cfg, model, progress),
    };
    add_pose_sigma(&mut out.rows, cfg.pose_sigma_m);
    note_gap_drops(&mut out.rows, scan);
    count_placed_reads(scan, &mut out.rows);
    out
}

/// Flag the rows of the tags that lost reads in a trajectory gap.
fn note_gap_drops(rows: &mut [TagEstimate], scan: &ScanEvidence<'_>) {
    if scan.alignment.in_gap.is_empty() {
        return;
    }
    let mut per_tag = vec![0usize; scan.log.epcs.len()];
    for &i in &scan.alignment.in_gap {
        if let Some(r) = scan.log.reads.get(i) {
            per_tag[r.tag.0 as usize] += 1;
        }
    }
    for row in rows {
        if let Some(id) = scan.log.id_of(&row.epc)
            && per_tag[id.0 as usize] > 0
        {
            row.flags.push(Flag::ReadsInGap {
                reads: per_tag[id.0 as usize],
            });
        }
    }
}

/// Set every row's `n_reads` to the tag's reads placed in the world (rows
/// of the log inside the trajectory, duplicates included), the same count
/// whatever the method: sar uses those with phase, pf merges a tag's
/// reads per round, but `n_reads` means one thing in tags.csv.
pub fn count_placed_reads(scan: &ScanEvidence<'_>, rows: &mut [TagEstimate]) {
    let index = scan.index();
    for r in rows {
        if let Some(id) = scan.log.id_of(&r.epc) {
            r.n_reads = index.of(id.0 as usize).len();
        }
    }
}

/// One localizer over every tag.
fn single(scan: &ScanEvidence<'_>, m: &dyn Localizer, progress: &dyn Progress) -> Localized {
    let t0 = Instant::now();
    progress.start(m.name(), scan.n_selected());
    let rows = localize_all(scan, m, &|| progress.inc());
    progress.finish();
    Localized {
        rows,
        timings: Timings {
            setup_s: 0.0,
            tags_s: t0.elapsed().as_secs_f64(),
        },
        efficiency: 1.0,
        used_model: false,
        phase_offsets: UsedOffsets::None,
    }
}

/// The phase localizer of `cfg`, with the pipeline's region and the phase
/// offsets of [`PipelineConfig::phase_offsets`] (estimated here when so).
fn phase_sar(
    scan: &ScanEvidence<'_>,
    cfg: &PipelineConfig,
    progress: &dyn Progress,
) -> (PhaseSar, UsedOffsets) {
    let base = SarConfig {
        region: cfg.region,
        ..cfg.sar.clone()
    };
    let device_has = !scan.device.reader.phase_offsets.is_empty();
    let (table, used) = match &cfg.phase_offsets {
        PhaseOffsetSource::PerChannel => (Some(Vec::new()), UsedOffsets::PerChannel(None)),
        PhaseOffsetSource::Table(t) => (Some(t.clone()), UsedOffsets::Given(t.len())),
        PhaseOffsetSource::Device if device_has => (
            None,
            UsedOffsets::Given(scan.device.reader.phase_offsets.len()),
        ),
        PhaseOffsetSource::Estimate(oc) if device_has && oc.reference.is_empty() => (
            None,
            UsedOffsets::Given(scan.device.reader.phase_offsets.len()),
        ),
        PhaseOffsetSource::Device => (None, UsedOffsets::PerChannel(None)),
        PhaseOffsetSource::Estimate(oc) => {
            progress.start("phase offsets", 0);
            let est = estimate_phase_offsets(scan, &base, oc);
            progress.finish();
            match est {
                Ok(e) => (Some(e.offsets.clone()), UsedOffsets::Estimated(e)),
                Err(why) => (Some(Vec::new()), UsedOffsets::PerChannel(Some(why))),
            }
        }
    };
    let sar = PhaseSar::new(SarConfig {
        phase_offsets: table.or(base.phase_offsets.clone()),
        ..base
    });
    (sar, used)
}

/// Tags of a Bayesian pass restricted to some of the scan's tags.
struct Subset<'a> {
    /// Tag ids to localize, ascending.
    ids: &'a [usize],
    /// A row per tag of the log (index = tag id); the rows of the other tags
    /// (those with a position) join the read-efficiency estimate.
    others: &'a [TagEstimate],
}

/// The filter settings of a Bayesian method.
fn bayes_options(method: Method, cfg: &PipelineConfig) -> BayesOptions {
    let b = &cfg.bayes;
    let mut opts = BayesOptions::new(match method {
        Method::Grid => BayesMethod::Grid(GridConfig {
            coarse_m: b.grid_cell_m,
            fine_m: b.grid_fine_m.min(b.grid_cell_m),
        }),
        _ => BayesMethod::Pf(PfConfig {
            particles: b.particles,
            order: StepOrder::Interleaved,
            ..PfConfig::default()
        }),
    });
    opts.use_rssi = b.use_rssi;
    opts.seed = b.seed;
    opts.region = cfg.region;
    opts.temper = b.temper;
    opts.lut.efficiency = match b.efficiency {
        Efficiency::Fixed(e) => e,
        Efficiency::Auto => 1.0,
    };
    opts
}

/// A Bayesian filter (`pf` or `grid`) over every tag, or over `subset`
/// (rows then in the order of its ids).
fn bayes(
    scan: &ScanEvidence<'_>,
    method: Method,
    cfg: &PipelineConfig,
    model: &dyn ReadModel,
    subset: Option<&Subset<'_>>,
    progress: &dyn Progress,
) -> Localized {
    let t0 = Instant::now();
    let mut opts = bayes_options(method, cfg);
    let pass = |m: &BayesLocalizer| -> Vec<TagEstimate> {
        let n = subset.map_or(scan.n_selected(), |s| s.ids.len());
        progress.start(m.name(), n);
        let rows = match subset {
            None => localize_all(scan, m, &|| progress.inc()),
            // Each tag draws from its own stream of the seed, so a tag's row
            // is the same as in a pass over every tag.
            Some(s) => s
                .ids
                .par_iter()
                .map(|&i| {
                    let e = m.localize(&scan.tag(i), scan);
                    progress.inc();
                    e
                })
                .collect(),
        };
        progress.finish();
        rows
    };
    // The RSSI centroid's 95 % box of every tag, the filters' prior region.
    let priors: Vec<Option<Region>> = match cfg.bayes.prior {
        SarPrior::Centroid => {
            let centroid = RssiCentroid::default();
            (0..scan.n_tags())
                .into_par_iter()
                .map(|i| centroid_box_k(&centroid.localize(&scan.tag(i), scan), BAYES_PRIOR_K))
                .collect()
        }
        SarPrior::None => Vec::new(),
    };
    let mut m = BayesLocalizer::new(model, scan, opts);
    m.priors.clone_from(&priors);
    let setup_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let mut rows = pass(&m);
    let mut passes = 1;
    while cfg.bayes.efficiency == Efficiency::Auto && passes < cfg.bayes.efficiency_passes.max(1) {
        // The efficiency is a property of the scan: estimate it at every
        // position known, this pass's and the other tags'.
        let all: Cow<'_, [TagEstimate]> = match subset {
            None if scan.is_partial() => Cow::Owned(scan.rows_by_id(&rows)),
            None => Cow::Borrowed(&rows),
            Some(s) => {
                let mut all = s.others.to_vec();
                for (&i, r) in s.ids.iter().zip(&rows) {
                    if let Some(slot) = all.get_mut(i) {
                        *slot = r.clone();
                    }
                }
                Cow::Owned(all)
            }
        };
        // Another pass only when the estimate moved clearly (within 5 %
        // of the efficiency the pass ran at, that pass stands).
        let current = opts.lut.efficiency;
        let Some(eta) =
            estimate_efficiency(scan.log, scan.rounds(), &m.prepared, &m.opts, model, &all)
                .filter(|eta| (eta - current).abs() > 0.05 * current)
        else {
            break;
        };
        log::debug!("efficiency pass {}: {current} -> {eta}", passes + 1);
        opts.lut.efficiency = eta;
        m = BayesLocalizer::new(model, scan, opts);
        m.priors.clone_from(&priors);
        rows = pass(&m);
        passes += 1;
    }
    Localized {
        rows,
        timings: Timings {
            setup_s,
            tags_s: t1.elapsed().as_secs_f64(),
        },
        efficiency: opts.lut.efficiency,
        used_model: true,
        phase_offsets: UsedOffsets::None,
    }
}

/// Whether `auto` keeps a sar row on sar's own evidence: it has a position
/// and sar flags nothing that says the phase did not localize the tag.
fn sar_row_is_good(r: &TagEstimate) -> bool {
    r.position.is_some()
        && !r.flags.iter().any(|f| {
            matches!(
                f,
                Flag::LowCoherence { .. } | Flag::UnderdeterminedPhase { .. }
            )
        })
}

/// Whether sar's row says its hologram has comparable peaks, or a peak
/// noise could have made (its sigma covers them, or mixes the peak with
/// the region).
fn is_ambiguous(r: &TagEstimate) -> bool {
    r.flags.iter().any(|f| {
        matches!(
            f,
            Flag::AmbiguousPeaks { .. } | Flag::PhaseNotSignificant { .. }
        )
    })
}

/// The root of the summed per-axis variances (`∞` without a sigma).
fn sigma_norm(r: &TagEstimate) -> f64 {
    r.sigma.map_or(f64::INFINITY, |s| s.norm())
}

/// Squared Mahalanobis distance between two estimates under the sum of
/// their per-axis variances (`None` without both positions and sigmas).
fn disagreement(a: &TagEstimate, b: &TagEstimate) -> Option<(f64, f64)> {
    let (pa, pb) = (a.position?, b.position?);
    let (sa, sb) = (a.sigma?, b.sigma?);
    let mut d2 = 0.0;
    for k in 0..3 {
        let v = sa[k] * sa[k] + sb[k] * sb[k];
        if v > 0.0 {
            d2 += (pa[k] - pb[k]).powi(2) / v;
        }
    }
    Some((d2, (pa - pb).norm()))
}

/// The box around the RSSI centroid's 95 % ellipsoid (per axis, the
/// centre ± `sqrt(χ²₃(0.95))` sigma), `None` without a position and sigma.
fn centroid_box(r: &TagEstimate) -> Option<Region> {
    centroid_box_k(r, crate::CHI2_3_95.sqrt())
}

/// Half size of the Bayesian filters' centroid box, in the centroid's
/// sigmas: the 99.9 % ellipsoid's (`sqrt(χ²₃(0.999))`). Wider than sar's
/// 95 % box: the filters' posterior is a spread, not a peak, and a
/// tighter box cuts it (the demo's calibrated grid on retail-rack lost
/// 0.12 m and its 2-sigma coverage with the 95 % box).
const BAYES_PRIOR_K: f64 = 4.033;

/// The box of ± `k` sigma around the RSSI centroid.
fn centroid_box_k(r: &TagEstimate, k: f64) -> Option<Region> {
    let (p, s) = (r.position?, r.sigma?);
    s.iter().all(|v| v.is_finite() && *v > 0.0).then(|| Region {
        min: p - s * k,
        max: p + s * k,
    })
}

/// `auto` (see [`Method::Auto`]).
fn auto(
    scan: &ScanEvidence<'_>,
    cfg: &PipelineConfig,
    model: &dyn ReadModel,
    progress: &dyn Progress,
) -> Localized {
    let t0 = Instant::now();
    let (sar, used_offsets) = phase_sar(scan, cfg, progress);
    let setup_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let min_phase = sar.config.min_reads;
    let n_tags = scan.n_tags();
    let n_phase: Vec<usize> = (0..n_tags)
        .map(|i| scan.reads_of(i).filter(|r| r.phase_rad.is_some()).count())
        .collect();
    let sar_ids: Vec<usize> = (0..n_tags)
        .filter(|&i| n_phase[i] >= min_phase && scan.is_selected(i))
        .collect();
    // The RSSI centroid of every tag: sar's prior region, the check on its
    // lobe, and the fallback by default.
    let centroid = RssiCentroid::default();
    let cen: Vec<TagEstimate> = (0..n_tags)
        .into_par_iter()
        .map(|i| centroid.localize(&scan.tag(i), scan))
        .collect();
    progress.start(sar.name(), sar_ids.len());
    let sar_rows: Vec<TagEstimate> = sar_ids
        .par_iter()
        .map(|&i| {
            let prior = match cfg.sar_prior {
                SarPrior::Centroid => centroid_box(&cen[i]),
                SarPrior::None => None,
            };
            // Among comparable hologram peaks, the centroid's estimate
            // decides.
            let guide = match (cfg.sar_prior, cen[i].position, cen[i].sigma) {
                (SarPrior::Centroid, Some(p), Some(s)) => Some((p, s)),
                _ => None,
            };
            let e = sar.localize_guided(&scan.tag(i), scan, prior.as_ref(), guide);
            progress.inc();
            e
        })
        .collect();
    progress.finish();

    // One slot per tag; `None` until a method has given the row.
    let mut rows: Vec<Option<TagEstimate>> = vec![None; n_tags];
    let mut failed: Vec<Option<TagEstimate>> = vec![None; n_tags];
    for (&i, r) in sar_ids.iter().zip(sar_rows) {
        if !sar_row_is_good(&r) {
            failed[i] = Some(r);
            continue;
        }
        if !is_ambiguous(&r) {
            // A single significant peak: the phase outweighs an RSSI guess.
            rows[i] = Some(r);
            continue;
        }
        // Comparable peaks: kept only inside the centroid's 95 % region
        // and surer than it.
        match disagreement(&r, &cen[i]) {
            Some((d2, distance_m)) if d2 > crate::CHI2_3_95 => {
                let mut r = r;
                r.flags.insert(0, Flag::SarDisagrees { distance_m });
                failed[i] = Some(r);
            }
            _ if sigma_norm(&r) >= sigma_norm(&cen[i]) => failed[i] = Some(r),
            _ => rows[i] = Some(r),
        }
    }
    let rest: Vec<usize> = (0..n_tags)
        .filter(|&i| rows[i].is_none() && scan.is_selected(i))
        .collect();
    let sar_s = t1.elapsed().as_secs_f64();
    if rest.is_empty() {
        return Localized {
            rows: rows.into_iter().flatten().collect(),
            timings: Timings {
                setup_s,
                tags_s: sar_s,
            },
            efficiency: 1.0,
            used_model: false,
            phase_offsets: used_offsets,
        };
    }
    let (fallback, timings, efficiency, fell_to_model) = match cfg.fallback {
        Fallback::Centroid => {
            let rows: Vec<TagEstimate> = rest.iter().map(|&i| cen[i].clone()).collect();
            (rows, Timings::default(), 1.0, false)
        }
        Fallback::Pf => {
            let others: Vec<TagEstimate> = rows
                .iter()
                .zip(&scan.log.epcs)
                .map(|(r, epc)| {
                    r.clone().unwrap_or_else(|| {
                        TagEstimate::unlocalized(epc.clone(), 0, "auto", Flag::LeftToPf)
                    })
                })
                .collect();
            let subset = Subset {
                ids: &rest,
                others: &others,
            };
            let pf = bayes(scan, Method::Pf, cfg, model, Some(&subset), progress);
            (pf.rows, pf.timings, pf.efficiency, true)
        }
    };
    // Whether any row kept is the model's.
    let mut used_model = false;
    for (&i, mut r) in rest.iter().zip(fallback) {
        if let Some(mut s) = failed[i].take() {
            if r.position.is_none() && s.position.is_some() {
                // The fallback could not do better: keep sar's row, with
                // its warning.
                s.flags.insert(0, Flag::PfFailedToo(r.flags));
                rows[i] = Some(s);
                continue;
            }
            match s.flags.first() {
                Some(Flag::SarDisagrees { .. }) => r.flags.insert(0, s.flags.swap_remove(0)),
                _ => r.flags.insert(0, Flag::SarFailed(s.flags)),
            }
        } else if n_phase[i] > 0 {
            r.flags.insert(
                0,
                Flag::FewPhaseReads {
                    n: n_phase[i],
                    need: min_phase,
                },
            );
        }
        used_model |= fell_to_model && r.position.is_some();
        rows[i] = Some(r);
    }
    let rows: Vec<TagEstimate> = rows.into_iter().flatten().collect();
    Localized {
        rows,
        timings: Timings {
            setup_s: setup_s + timings.setup_s,
            tags_s: sar_s + timings.tags_s,
        },
        efficiency,
        used_model,
        phase_offsets: used_offsets,
    }
}

/// Every localized tag's sigma with the trajectory's `pose_sigma_m` added
/// in quadrature per axis (a rigid shift of the trajectory shifts the tag
/// by as much).
pub fn add_pose_sigma(rows: &mut [TagEstimate], pose_sigma_m: f64) {
    if pose_sigma_m == 0.0 {
        return;
    }
    for s in rows.iter_mut().filter_map(|r| r.sigma.as_mut()) {
        *s = s.map(|v| v.hypot(pose_sigma_m));
    }
}
