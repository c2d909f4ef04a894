//! The Bayes driver: runs the particle filter and the grid filter
//! ([`crate::bayes`]) over every tag of a scan: lookup tables per transmit
//! power, per-tag steps (reads and non-reads of the round table) and search
//! regions, parallel and deterministic per seed. [`BayesLocalizer`] is the
//! [`Localizer`] the pipeline runs.

use rayon::prelude::*;
use tagtwin_core::{Epc, Flag, ReadLog, TagEstimate, TagId};

use crate::Localizer;
use crate::bayes::{BayesMethod, Posterior, grid_filter, particle_filter};
use crate::evidence::{ScanEvidence, TagEvidence};
use crate::lut::{Lut, LutOptions};
use crate::model::ReadModel;
use crate::rounds::RoundTable;
use crate::steps::{
    PoseBins, Region, StepOptions, TagSteps, default_region, pose_bins, shrink_region, tag_steps,
};

/// Settings of a Bayesian localization run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BayesOptions {
    /// Estimator.
    pub method: BayesMethod,
    /// Use the RSSI of reads too.
    pub use_rssi: bool,
    /// Search region limit; `None`: from each tag's reads and the range.
    pub region: Option<Region>,
    /// Margin added to each tag's default region, m.
    pub region_margin_m: f64,
    /// Step merging.
    pub steps: StepOptions,
    /// Lookup tables.
    pub lut: LutOptions,
    /// Seed (each tag draws from its own stream of it).
    pub seed: u64,
    /// Tags with fewer reads are still localized, with a note.
    pub min_reads: u32,
    /// Power of the likelihood (a tempered, "safe Bayes" posterior, Grünwald
    /// 2012, for a misspecified model): 1 treats every round as independent
    /// evidence. Rounds are not independent: a tag's orientation, its
    /// neighbours and the multipath at a pose stay the same for many rounds,
    /// so plain Bayes is far too sure of itself (posterior sigmas of 2 cm
    /// against errors of 30 cm on the simulated rack). The default 0.02
    /// counts about fifty rounds as one independent observation; `demo` and
    /// `eval` report how often the truth falls inside the sigmas, so a rig
    /// with other statistics can set its own.
    pub temper: f64,
}

impl BayesOptions {
    /// Defaults for `method`.
    pub fn new(method: BayesMethod) -> Self {
        BayesOptions {
            method,
            use_rssi: false,
            region: None,
            region_margin_m: 0.1,
            steps: StepOptions::default(),
            lut: LutOptions::default(),
            seed: 1,
            min_reads: 3,
            temper: 0.02,
        }
    }
}

/// Lookup tables for every transmit-power level of a round table.
pub struct Prepared {
    /// Power levels, dBm (rounded to 0.5 dB).
    pub levels: Vec<f64>,
    /// One table per level.
    pub luts: Vec<Lut>,
    /// Largest model range over the levels, m.
    pub range_m: f64,
    /// Largest boresight distance where the model's probability is 0.1, m.
    pub strong_range_m: f64,
    /// The rounds grouped by antenna pose.
    pub bins: PoseBins,
}

/// Round a power to its level (0.5 dB).
pub fn power_level(tx_dbm: f64) -> f64 {
    (tx_dbm * 2.0).round() / 2.0
}

/// Build the lookup tables of `model` for the powers in `table`.
pub fn prepare(model: &dyn ReadModel, table: &RoundTable, bayes: &BayesOptions) -> Prepared {
    let opts = &bayes.lut;
    let mut levels: Vec<f64> = table
        .rounds
        .iter()
        .map(|r| power_level(r.tx_power_dbm))
        .collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let luts = levels.iter().map(|&p| Lut::build(model, p, opts)).collect();
    let range_m = levels
        .iter()
        .map(|&p| model.max_range_m(p))
        .fold(0.0, f64::max)
        .min(opts.max_half_size_m);
    let strong_range_m = levels
        .iter()
        .map(|&tx| boresight_range(model, tx, 0.1 / opts.efficiency.max(1e-3), range_m))
        .fold(0.0, f64::max);
    let level_of = |tx: f64| {
        let l = power_level(tx);
        levels.iter().position(|&x| x == l).map(|i| i as u16)
    };
    let bins = pose_bins(table, &bayes.steps, &level_of);
    Prepared {
        levels,
        luts,
        range_m,
        strong_range_m,
        bins,
    }
}

/// The largest distance along the boresight at which the model's
/// probability is still at least `p` (scanning out to `limit_m`).
fn boresight_range(model: &dyn ReadModel, tx: f64, p: f64, limit_m: f64) -> f64 {
    let n = 200;
    let mut best = 0.0;
    for i in 1..=n {
        let d = limit_m * i as f64 / n as f64;
        if model.p_read(&nalgebra::Point3::new(0.0, 0.0, d), tx) >= p {
            best = d;
        }
    }
    best.max(limit_m / n as f64)
}

fn seeded(seed: u64, tag: u32) -> rand_xoshiro::Xoshiro256PlusPlus {
    use rand::SeedableRng;
    let mut z = seed ^ (u64::from(tag).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(z ^ (z >> 27))
}

/// The evidence of one tag: its steps and search region, or why there is
/// none.
pub fn tag_evidence(
    tag: TagId,
    table: &RoundTable,
    prep: &Prepared,
    opts: &BayesOptions,
) -> Result<(TagSteps, Region), Flag> {
    let n_reads = table.reads_of_tag.get(tag.0 as usize).map_or(0, Vec::len);
    if n_reads == 0 {
        return Err(Flag::NoRoundPose);
    }
    let region = default_region(
        table,
        tag,
        prep.range_m,
        opts.region_margin_m,
        opts.region.as_ref(),
    )
    .ok_or(if opts.region.is_some() {
        Flag::RegionExcludesReads
    } else {
        Flag::NoPlacedRead
    })?;
    let mut ts = tag_steps(&prep.bins, table, tag, &region, prep.range_m);
    let region = shrink_region(
        &ts.steps,
        &region,
        prep.strong_range_m,
        opts.region_margin_m,
    );
    // Keep the steps that can tell positions of the region apart: those
    // whose lookup table (the support of p above the floor) reaches the
    // region's bounding sphere; elsewhere every position scores the same.
    let centre = (region.min + region.max) * 0.5;
    let radius = (region.size() * 0.5).norm() as f32;
    let c32 = [centre.x as f32, centre.y as f32, centre.z as f32];
    ts.steps.retain(|s| {
        let (lo, hi) = prep.luts[s.level as usize].extent();
        let pa = s.to_antenna(c32);
        (0..3).all(|k| pa[k] + radius >= lo[k] as f32 && pa[k] - radius <= hi[k] as f32)
    });
    ts.reads = ts.steps.iter().map(|s| s.k).sum();
    ts.rounds = ts.steps.iter().map(|s| s.n).sum();
    for s in &mut ts.steps {
        s.weight = opts.temper as f32;
    }
    if ts.reads == 0 {
        return Err(Flag::OutsideRegion);
    }
    Ok((ts, region))
}

/// Localize one tag.
pub fn localize_tag(
    epc: &Epc,
    tag: TagId,
    table: &RoundTable,
    prep: &Prepared,
    opts: &BayesOptions,
) -> TagEstimate {
    let name = opts.method.name(opts.use_rssi);
    let n_reads = table.reads_of_tag.get(tag.0 as usize).map_or(0, Vec::len);
    let (ts, region) = match tag_evidence(tag, table, prep, opts) {
        Ok(e) => e,
        Err(why) => return TagEstimate::unlocalized(epc.clone(), n_reads, name, why),
    };
    let mut rng = seeded(opts.seed, tag.0);
    let post: Posterior = match &opts.method {
        BayesMethod::Pf(c) => {
            particle_filter(&ts.steps, &prep.luts, &region, c, opts.use_rssi, &mut rng)
        }
        BayesMethod::Grid(c) => grid_filter(&ts.steps, &prep.luts, &region, c, opts.use_rssi),
    };
    let sigma = post.cov.diagonal().map(|v| v.max(0.0).sqrt());
    if !(post.mean.iter().all(|v| v.is_finite()) && sigma.iter().all(|v| v.is_finite())) {
        return TagEstimate::unlocalized(epc.clone(), n_reads, name, Flag::Degenerate);
    }
    let mut flags = if ts.reads < opts.min_reads {
        vec![Flag::WeakEvidence {
            reads: ts.reads as usize,
        }]
    } else {
        Vec::new()
    };
    if let Some((asked_m, used_m)) = post.coarsened_m {
        flags.push(Flag::GridCoarsened { asked_m, used_m });
    }
    TagEstimate {
        epc: epc.clone(),
        position: Some(post.mean),
        sigma: Some(sigma),
        n_reads: ts.reads as usize,
        method: name.to_string(),
        flags,
    }
}

/// A Bayesian filter over a read-probability model, as a [`Localizer`]:
/// the lookup tables are built once for the scan's power levels, each tag
/// is filtered over the steps of the scan's round table.
pub struct BayesLocalizer {
    /// The filter's settings.
    pub opts: BayesOptions,
    /// The model tabulated for the scan.
    pub prepared: Prepared,
    /// A prior box per tag id (empty, or `None` for a tag: none): the
    /// tag's search region is intersected with it (kept whole when they do
    /// not meet), for example the RSSI centroid's 95 % box.
    pub priors: Vec<Option<Region>>,
    name: &'static str,
}

impl BayesLocalizer {
    /// Tabulate `model` for the power levels of `scan`'s rounds.
    pub fn new(model: &dyn ReadModel, scan: &ScanEvidence<'_>, opts: BayesOptions) -> Self {
        let prepared = prepare(model, scan.rounds(), &opts);
        BayesLocalizer {
            name: opts.method.name(opts.use_rssi),
            opts,
            prepared,
            priors: Vec::new(),
        }
    }
}

impl Localizer for BayesLocalizer {
    fn name(&self) -> &str {
        self.name
    }

    fn localize(&self, tag: &TagEvidence<'_>, scan: &ScanEvidence<'_>) -> TagEstimate {
        // The round table places reads by itself (a tag without placed
        // reads gets the filter's own reason).
        let whole = || localize_tag(tag.epc, tag.id, scan.rounds(), &self.prepared, &self.opts);
        let Some(Some(prior)) = self.priors.get(tag.id.0 as usize) else {
            return whole();
        };
        let limit = match &self.opts.region {
            Some(r) => prior.intersect(r),
            None => Some(*prior),
        };
        if limit.is_none() {
            return whole();
        }
        let opts = BayesOptions {
            region: limit,
            ..self.opts
        };
        let r = localize_tag(tag.epc, tag.id, scan.rounds(), &self.prepared, &opts);
        // The prior misses every position the reads allow: without it.
        if r.flags
            .iter()
            .any(|f| matches!(f, Flag::RegionExcludesReads))
        {
            return whole();
        }
        r
    }
}

/// Localize every tag of `log`, in parallel; rows in tag order, the same
/// for a seed whatever the thread count.
pub fn localize_bayes(
    log: &ReadLog,
    table: &RoundTable,
    prep: &Prepared,
    opts: &BayesOptions,
    progress: &(dyn Fn() + Sync),
) -> Vec<TagEstimate> {
    (0..log.epcs.len())
        .into_par_iter()
        .map(|i| {
            let e = localize_tag(&log.epcs[i], TagId(i as u32), table, prep, opts);
            progress();
            e
        })
        .collect()
}

/// Estimate the read efficiency of a scan relative to `model`: the reads
/// seen over the reads the model predicts at the estimated positions,
/// counting only steps where the model is confident (p >= 0.3), so the
/// estimate is about missed replies (Gen2 collisions in a crowded field,
/// which a one-tag calibration never sees), not about the model's tails.
/// `None` when there is too little evidence (fewer than 100 predicted reads).
pub fn estimate_efficiency(
    log: &ReadLog,
    table: &RoundTable,
    prep: &Prepared,
    opts: &BayesOptions,
    model: &dyn ReadModel,
    estimates: &[TagEstimate],
) -> Option<f64> {
    let (mut seen, mut predicted) = (0.0f64, 0.0f64);
    for (i, est) in estimates.iter().enumerate().take(log.epcs.len()) {
        let Some(x) = est.position else { continue };
        let Ok((ts, _)) = tag_evidence(TagId(i as u32), table, prep, opts) else {
            continue;
        };
        let p32 = [x.x as f32, x.y as f32, x.z as f32];
        for s in &ts.steps {
            let pa = s.to_antenna(p32);
            let tx = prep.levels[s.level as usize];
            let p = model.p_read(
                &nalgebra::Point3::new(f64::from(pa[0]), f64::from(pa[1]), f64::from(pa[2])),
                tx,
            );
            if p >= 0.3 {
                seen += f64::from(s.k);
                predicted += p * f64::from(s.n);
            }
        }
    }
    (predicted >= 100.0).then(|| (seen / predicted).clamp(0.05, 1.0))
}
