//! Driving the Bayesian filters over every tag of a log: lookup tables per
//! transmit power, per-tag steps and search regions, parallel and
//! deterministic per seed.

use rayon::prelude::*;
use tagtwin_core::{Epc, ReadLog, TagEstimate, TagId};

use crate::bayes::{BayesMethod, Posterior, grid_filter, particle_filter};
use crate::lut::{Lut, LutOptions};
use crate::model::ReadModel;
use crate::rounds::RoundTable;
use crate::steps::{Region, StepOptions, default_region, tag_steps};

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
}

/// Round a power to its level (0.5 dB).
pub fn power_level(tx_dbm: f64) -> f64 {
    (tx_dbm * 2.0).round() / 2.0
}

/// Build the lookup tables of `model` for the powers in `table`.
pub fn prepare(model: &dyn ReadModel, table: &RoundTable, opts: &LutOptions) -> Prepared {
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
    Prepared {
        levels,
        luts,
        range_m,
    }
}

fn seeded(seed: u64, tag: u32) -> rand_xoshiro::Xoshiro256PlusPlus {
    use rand::SeedableRng;
    let mut z = seed ^ (u64::from(tag).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(z ^ (z >> 27))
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
    if n_reads == 0 {
        return TagEstimate::unlocalized(
            epc.clone(),
            0,
            name,
            "never read in a round with a known antenna pose",
        );
    }
    let Some(region) = default_region(
        table,
        tag,
        prep.range_m,
        opts.region_margin_m,
        opts.region.as_ref(),
    ) else {
        let why = if opts.region.is_some() {
            "the --region excludes every position it could have been read from"
        } else {
            "no read has a known antenna pose"
        };
        return TagEstimate::unlocalized(epc.clone(), n_reads, name, why);
    };
    let level_of = |tx: f64| {
        let l = power_level(tx);
        prep.levels.iter().position(|&x| x == l).map(|i| i as u16)
    };
    let ts = tag_steps(table, tag, &region, prep.range_m, &opts.steps, &level_of);
    if ts.reads == 0 {
        return TagEstimate::unlocalized(
            epc.clone(),
            n_reads,
            name,
            "no read inside the search region",
        );
    }
    let mut rng = seeded(opts.seed, tag.0);
    let post: Posterior = match &opts.method {
        BayesMethod::Pf(c) => {
            particle_filter(&ts.steps, &prep.luts, &region, c, opts.use_rssi, &mut rng)
        }
        BayesMethod::Grid(c) => grid_filter(&ts.steps, &prep.luts, &region, c, opts.use_rssi),
    };
    let sigma = post.cov.diagonal().map(|v| v.max(0.0).sqrt());
    if !(post.mean.iter().all(|v| v.is_finite()) && sigma.iter().all(|v| v.is_finite())) {
        return TagEstimate::unlocalized(
            epc.clone(),
            n_reads,
            name,
            "the posterior is degenerate (non-finite)",
        );
    }
    let note =
        (ts.reads < opts.min_reads).then(|| format!("only {} read(s): weak estimate", ts.reads));
    TagEstimate {
        epc: epc.clone(),
        position: Some(post.mean),
        sigma: Some(sigma),
        n_reads: ts.reads as usize,
        method: name.to_string(),
        note,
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
