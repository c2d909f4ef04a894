//! `tagtwin localize`.

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use tagtwin_core::{AlignOptions, TagEstimate, TagId};
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::bayes::{BayesMethod, GridConfig, PfConfig, StepOrder};
use tagtwin_locate::model::ReadModel;
use tagtwin_locate::rounds::{RoundSource, round_table};
use tagtwin_locate::sar::{PhaseSar, SarConfig};
use tagtwin_locate::steps::Region;
use tagtwin_locate::turner::{
    BayesOptions, Prepared, estimate_efficiency, localize_bayes, localize_tag, prepare,
};
use tagtwin_locate::{Localizer, centroid::RssiCentroid, group_by_tag, localize_all};
use tagtwin_rf::Reflector;

use super::Loaded;
use crate::progress;

/// Flags of `localize`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// Reader log (reads.csv).
    #[arg(long)]
    pub reads: PathBuf,
    /// Device trajectory (TUM); not needed when reads carry antenna_x/y/z.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Device file (device.toml).
    #[arg(long)]
    pub device: PathBuf,
    /// Estimator.
    #[arg(long, value_enum, default_value_t = Method::Pf)]
    pub method: Method,
    /// Output tags.csv.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub bayes: BayesArgs,
    /// A pose gap longer than this (s) drops the reads inside it.
    #[arg(long, default_value_t = 1.0)]
    pub max_gap_s: f64,
    /// The trajectory's own position uncertainty, metres, one sigma per
    /// axis: the part that does not average out over a tag's reads (drift,
    /// a calibration offset; the sensitivity study in the README says how
    /// it moves the estimates). Added in quadrature to every tag's sigma
    /// columns; positions are unchanged. Default 0.
    #[arg(long, default_value_t = 0.0)]
    pub pose_sigma_m: f64,
}

/// Flags of the Bayesian methods (pf, grid, and the pf of auto).
#[derive(clap::Args, Debug, Clone)]
pub struct BayesArgs {
    /// Read-probability model from `tagtwin calibrate`; without it, the
    /// analytic link-budget model of the device file.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Search region limit xmin,ymin,zmin,xmax,ymax,zmax (m, world frame);
    /// an axis with zero extent is fixed (e.g. a known shelf height).
    #[arg(long, value_parser = super::parse_region, allow_hyphen_values = true)]
    pub region: Option<[f64; 6]>,
    /// Known planar reflectors (reflectors.json, or the scene.json that
    /// `simulate` writes): sar and auto model their specular paths (metal
    /// shelf boards, back panels, floor) instead of a lone point source.
    #[arg(long)]
    pub reflectors: Option<PathBuf>,
    /// The planes of `--reflectors`, once read.
    #[arg(skip)]
    pub reflector_list: Vec<Reflector>,
    /// The tags' antenna pattern in the `--reflectors` model: `dipole`
    /// (fit each tag's axis; most UHF inlays) or `isotropic` (loop and
    /// near-field tags, tags on metal; about 2x faster).
    #[arg(long, value_enum, default_value_t = TagPattern::Dipole)]
    pub tag_pattern: TagPattern,
    /// Half size of the box around the point-source estimate in which the
    /// `--reflectors` model is searched, m (0.01-1). Wider catches tags the
    /// point source put further off, at the square of the cost, and finds
    /// more false maxima when the trajectory drifts.
    #[arg(long, default_value_t = 0.2)]
    pub reflector_search_m: f64,
    /// Use RSSI as well as reads and non-reads.
    #[arg(long)]
    pub use_rssi: bool,
    /// Particles (pf).
    #[arg(long, default_value_t = 256)]
    pub particles: usize,
    /// Seed (pf); the same seed gives the same tags.csv.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Grid cell over the whole search region (grid), m.
    #[arg(long, default_value_t = 0.2)]
    pub grid_cell_m: f64,
    /// Refinement cell around a compact posterior (grid), m.
    #[arg(long, default_value_t = 0.1)]
    pub grid_fine_m: f64,
    /// Treat fixed time bins of this width (s) as inventory rounds, even
    /// when the reads carry a round column.
    #[arg(long)]
    pub round_s: Option<f64>,
    /// Round width used when the reads carry no round column, s.
    #[arg(long, default_value_t = 0.1)]
    pub fallback_round_s: f64,
    /// Share of powered tags read per round in this scan, relative to the
    /// model (collisions in a crowded field lose replies a one-tag
    /// calibration never loses): a number in (0, 1], or `auto` to estimate
    /// it from a first pass (reads seen / reads the model predicts at the
    /// first estimates).
    #[arg(long, default_value = "auto", value_parser = parse_efficiency)]
    pub efficiency: Efficiency,
    /// Power of the likelihood, (0, 1]: 1 treats every round as independent
    /// evidence; the default counts about fifty rounds as one observation
    /// (rounds share the tag's orientation and multipath).
    #[arg(long, default_value_t = 0.02)]
    pub temper: f64,
}

/// `--tag-pattern`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TagPattern {
    /// A half-wave dipole whose axis is fitted per tag.
    Dipole,
    /// The same gain in every direction.
    Isotropic,
}

/// `--efficiency`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Efficiency {
    /// Estimate from a first pass.
    Auto,
    /// A fixed share.
    Fixed(f64),
}

fn parse_efficiency(s: &str) -> Result<Efficiency, String> {
    if s.eq_ignore_ascii_case("auto") {
        return Ok(Efficiency::Auto);
    }
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(Efficiency::Fixed(v)),
        _ => Err(format!("'{s}' is not `auto` or a number in (0, 1]")),
    }
}

/// Localization methods.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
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
    /// Per tag, from what its reads carry: `sar` for tags with enough reads
    /// with phase (as many as sar needs, 8), `pf` (with the same model and
    /// flags as `--method pf`) for the others and for tags sar could not
    /// localize or explains poorly (low phase coherence; the row's note
    /// keeps sar's reason). The `method` column says which one each row used.
    Auto,
}

impl BayesArgs {
    /// Check values before any work.
    pub fn validate(&self) -> Result<()> {
        if self.particles == 0 || self.particles > 1_000_000 {
            bail!("--particles must be within 1..1000000");
        }
        let pos = |name: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                bail!("{name} must be a positive number, got {v}")
            }
        };
        pos("--grid-cell-m", self.grid_cell_m)?;
        pos("--grid-fine-m", self.grid_fine_m)?;
        pos("--fallback-round-s", self.fallback_round_s)?;
        if !(self.reflector_search_m.is_finite() && (0.01..=1.0).contains(&self.reflector_search_m))
        {
            bail!(
                "--reflector-search-m must be within 0.01..1 m, got {}",
                self.reflector_search_m
            );
        }
        if let Some(r) = self.round_s {
            pos("--round-s", r)?;
        }
        if !(self.temper > 0.0 && self.temper <= 1.0) {
            bail!("--temper must be within (0, 1], got {}", self.temper);
        }
        if let Some(m) = &self.model
            && !m.is_file()
        {
            {
                bail!(
                    "{}: no such model file. Fix: run `tagtwin calibrate` first, or leave --model out for the analytic model",
                    m.display()
                );
            }
        }
        Ok(())
    }
}

/// The model named by `--model`, or the analytic one.
pub fn load_model(path: Option<&Path>, l: &Loaded) -> Result<Box<dyn ReadModel>> {
    match path {
        None => Ok(Box::new(AnalyticModel::from_device(&l.device))),
        Some(p) => {
            let bytes = std::fs::read(p)
                .with_context(|| format!("{}: cannot read the model", p.display()))?;
            let m = tagtwin_locate::empirical::EmpiricalModel::from_json(
                &bytes,
                &p.display().to_string(),
            )
            .map_err(|e| anyhow::anyhow!("{e}"))?;
            for tx in tx_levels(l) {
                m.check_power(tx).map_err(|e| {
                    anyhow::anyhow!("{}: {e}. Fix: calibrate at the power of this scan, or leave --model out for the analytic model", p.display())
                })?;
            }
            Ok(Box::new(m))
        }
    }
}

/// The distinct transmit powers of the reads (device default for reads
/// without one), rounded to 0.5 dB.
fn tx_levels(l: &Loaded) -> Vec<f64> {
    let mut v: Vec<f64> = l
        .log
        .reads
        .iter()
        .map(|r| {
            tagtwin_locate::turner::power_level(
                r.tx_power_dbm.unwrap_or(l.device.reader.tx_power_dbm),
            )
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Localize with a progress bar; returns the rows, the wall time of the
/// per-tag work, that of the setup (model tables, rounds), and the read
/// efficiency used (estimated with `auto`).
pub fn localize(
    l: &Loaded,
    method: Method,
    b: &BayesArgs,
    model: &dyn ReadModel,
) -> Result<(Vec<TagEstimate>, f64, f64, f64)> {
    let t0 = Instant::now();
    match method {
        Method::Centroid => {
            let m = RssiCentroid::default();
            let pb = progress::bar(l.log.epcs.len() as u64, m.name());
            let rows = localize_all(&l.log, &l.alignment, &l.device, &m, &|| pb.inc(1));
            pb.finish_and_clear();
            Ok((rows, t0.elapsed().as_secs_f64(), 0.0, 1.0))
        }
        Method::Sar => {
            let m = phase_sar(b);
            let pb = progress::bar(l.log.epcs.len() as u64, m.name());
            let rows = localize_all(&l.log, &l.alignment, &l.device, &m, &|| pb.inc(1));
            pb.finish_and_clear();
            Ok((rows, t0.elapsed().as_secs_f64(), 0.0, 1.0))
        }
        Method::Auto => localize_auto(l, b, model),
        Method::Pf | Method::Grid => bayes(l, method, b, model, None),
    }
}

/// The phase localizer with `--region` and `--reflectors`.
fn phase_sar(b: &BayesArgs) -> PhaseSar {
    PhaseSar::new(SarConfig {
        region: b.region.map(Region::from_array),
        reflectors: b.reflector_list.clone(),
        fit_tag_axis: b.tag_pattern == TagPattern::Dipole,
        reflector_search_m: b.reflector_search_m,
        ..SarConfig::default()
    })
}

/// Tags of a Bayesian pass restricted to some of the log's tags.
struct Subset<'a> {
    /// Tag ids to localize, ascending.
    ids: &'a [usize],
    /// A row per tag of the log (index = tag id); the rows of the other tags
    /// (those with a position) join the read-efficiency estimate.
    others: &'a [TagEstimate],
}

/// A Bayesian filter (`pf` or `grid`) over every tag, or over `subset`
/// (rows then in the order of its ids); the tuple of [`localize`].
fn bayes(
    l: &Loaded,
    method: Method,
    b: &BayesArgs,
    model: &dyn ReadModel,
    subset: Option<&Subset<'_>>,
) -> Result<(Vec<TagEstimate>, f64, f64, f64)> {
    let t0 = Instant::now();
    let source = match b.round_s {
        Some(w) => RoundSource::TimeBins(w),
        None => RoundSource::Column {
            fallback_round_s: b.fallback_round_s,
        },
    };
    let table = round_table(
        &l.log,
        l.trajectory.as_ref(),
        &l.device,
        source,
        &AlignOptions::default(),
    );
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
    opts.region = b.region.map(Region::from_array);
    opts.temper = b.temper;
    opts.lut.efficiency = match b.efficiency {
        Efficiency::Fixed(e) => e,
        Efficiency::Auto => 1.0,
    };
    let n_tags = subset.map_or(l.log.epcs.len(), |s| s.ids.len());
    let pass = |prep: &Prepared, opts: &BayesOptions| -> Vec<TagEstimate> {
        let pb = progress::bar(n_tags as u64, opts.method.name(b.use_rssi));
        let rows = match subset {
            None => localize_bayes(&l.log, &table, prep, opts, &|| pb.inc(1)),
            // Each tag draws from its own stream of the seed, so a tag's row
            // is the same as in a pass over every tag.
            Some(s) => s
                .ids
                .par_iter()
                .map(|&i| {
                    let e = localize_tag(&l.log.epcs[i], TagId(i as u32), &table, prep, opts);
                    pb.inc(1);
                    e
                })
                .collect(),
        };
        pb.finish_and_clear();
        rows
    };
    let mut prep = prepare(model, &table, &opts);
    let setup = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let mut rows = pass(&prep, &opts);
    if b.efficiency == Efficiency::Auto {
        // The efficiency is a property of the scan: estimate it at every
        // position known, this pass's and the other tags'.
        let all: Cow<'_, [TagEstimate]> = match subset {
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
        // A second pass only when the scan loses clearly more replies than
        // the model expects (within 5 % the first pass stands).
        if let Some(eta) =
            estimate_efficiency(&l.log, &table, &prep, &opts, model, &all).filter(|eta| *eta < 0.95)
        {
            opts.lut.efficiency = eta;
            prep = prepare(model, &table, &opts);
            rows = pass(&prep, &opts);
        }
    }
    Ok((rows, t1.elapsed().as_secs_f64(), setup, opts.lut.efficiency))
}

/// The prefix of the note of a row that `auto` gave to pf after sar.
const AUTO_SAR_FAILED: &str = "auto: sar failed: ";

/// Whether `auto` keeps a sar row: it has a position and sar does not call
/// its phase incoherent.
fn sar_row_is_good(r: &TagEstimate) -> bool {
    r.position.is_some()
        && !r
            .note
            .as_deref()
            .is_some_and(|n| n.contains("low phase coherence"))
}

/// Append `more` to a row's note.
fn add_note(r: &mut TagEstimate, more: &str) {
    r.note = Some(match r.note.take() {
        Some(n) if !n.is_empty() => format!("{more}; {n}"),
        _ => more.to_string(),
    });
}

/// `--method auto` (see [`Method::Auto`]): sar over the tags with enough
/// reads with phase, then pf over the rest and over the tags sar failed on;
/// pf runs only when some tag needs it, and only over those tags.
fn localize_auto(
    l: &Loaded,
    b: &BayesArgs,
    model: &dyn ReadModel,
) -> Result<(Vec<TagEstimate>, f64, f64, f64)> {
    let t0 = Instant::now();
    let sar = phase_sar(b);
    let min_phase = sar.config.min_reads;
    let groups = group_by_tag(&l.log, &l.alignment);
    let n_phase: Vec<usize> = groups
        .iter()
        .map(|g| {
            g.reads
                .iter()
                .filter(|(r, _)| r.phase_rad.is_some())
                .count()
        })
        .collect();
    let sar_ids: Vec<usize> = (0..groups.len())
        .filter(|&i| n_phase[i] >= min_phase)
        .collect();
    let pb = progress::bar(sar_ids.len() as u64, sar.name());
    let sar_rows: Vec<TagEstimate> = sar_ids
        .par_iter()
        .map(|&i| {
            let e = sar.localize(&groups[i], &l.device);
            pb.inc(1);
            e
        })
        .collect();
    pb.finish_and_clear();
    let sar_secs = t0.elapsed().as_secs_f64();

    // One slot per tag; `None` until a method has given the row.
    let mut rows: Vec<Option<TagEstimate>> = vec![None; groups.len()];
    let mut failed: Vec<Option<TagEstimate>> = vec![None; groups.len()];
    for (&i, r) in sar_ids.iter().zip(sar_rows) {
        if sar_row_is_good(&r) {
            rows[i] = Some(r);
        } else {
            failed[i] = Some(r);
        }
    }
    let pf_ids: Vec<usize> = (0..groups.len()).filter(|&i| rows[i].is_none()).collect();
    if pf_ids.is_empty() {
        let rows = rows.into_iter().flatten().collect();
        return Ok((rows, sar_secs, 0.0, 1.0));
    }
    let others: Vec<TagEstimate> = rows
        .iter()
        .zip(&groups)
        .map(|(r, g)| {
            r.clone().unwrap_or_else(|| {
                TagEstimate::unlocalized(g.epc.clone(), 0, "auto", "localized by pf")
            })
        })
        .collect();
    let subset = Subset {
        ids: &pf_ids,
        others: &others,
    };
    let (pf_rows, pf_secs, setup, eta) = bayes(l, Method::Pf, b, model, Some(&subset))?;
    for (&i, mut r) in pf_ids.iter().zip(pf_rows) {
        if let Some(s) = failed[i].take() {
            let why = s.note.clone().unwrap_or_else(|| "no position".into());
            if r.position.is_none() && s.position.is_some() {
                // pf could not do better: keep sar's row, with its warning.
                let mut s = s;
                add_note(
                    &mut s,
                    &format!(
                        "auto: pf failed too ({})",
                        r.note.as_deref().unwrap_or("no position")
                    ),
                );
                rows[i] = Some(s);
                continue;
            }
            add_note(&mut r, &format!("{AUTO_SAR_FAILED}{why}"));
        } else if n_phase[i] > 0 {
            add_note(
                &mut r,
                &format!(
                    "auto: only {} read(s) with phase (sar needs {min_phase})",
                    n_phase[i]
                ),
            );
        }
        rows[i] = Some(r);
    }
    let rows = rows.into_iter().flatten().collect();
    Ok((rows, sar_secs + pf_secs, setup, eta))
}

/// `name: count` per value of the method column, in order of first
/// appearance.
fn method_counts(rows: &[TagEstimate]) -> Vec<(String, usize)> {
    let mut v: Vec<(String, usize)> = Vec::new();
    for r in rows {
        match v.iter_mut().find(|(m, _)| *m == r.method) {
            Some((_, n)) => *n += 1,
            None => v.push((r.method.clone(), 1)),
        }
    }
    v
}

/// Every localized tag's sigma with the trajectory's `pose_sigma_m` added
/// in quadrature per axis (a rigid shift of the trajectory shifts the tag
/// by as much).
fn add_pose_sigma(rows: &mut [TagEstimate], pose_sigma_m: f64) {
    if pose_sigma_m == 0.0 {
        return;
    }
    for s in rows.iter_mut().filter_map(|r| r.sigma.as_mut()) {
        *s = s.map(|v| v.hypot(pose_sigma_m));
    }
}

/// Run `localize`.
pub fn run(mut a: Args) -> Result<()> {
    a.bayes.validate()?;
    if let Some(path) = &a.bayes.reflectors {
        if !matches!(a.method, Method::Sar | Method::Auto) {
            use clap::ValueEnum;
            let name = a
                .method
                .to_possible_value()
                .map_or_else(String::new, |v| v.get_name().to_string());
            bail!("--reflectors is used by --method sar and auto only (got --method {name})");
        }
        a.bayes.reflector_list = tagtwin_io::read_reflectors_file(path)?;
    }
    if !(a.pose_sigma_m.is_finite() && (0.0..=10.0).contains(&a.pose_sigma_m)) {
        bail!(
            "--pose-sigma-m must be within 0..10 m, got {}",
            a.pose_sigma_m
        );
    }
    super::prepare_out_file(&a.out)?;
    let l = super::load_and_align(
        &a.reads,
        a.trajectory.as_deref(),
        Some(&a.device),
        a.max_gap_s,
    )?;
    let model = load_model(a.bayes.model.as_deref(), &l)?;
    let (mut rows, secs, setup, eta) = localize(&l, a.method, &a.bayes, model.as_ref())?;
    add_pose_sigma(&mut rows, a.pose_sigma_m);
    tagtwin_io::write_tags_file(&a.out, &rows)?;
    let ok = rows.iter().filter(|r| r.position.is_some()).count();
    let counts = method_counts(&rows);
    outln!(
        "localized {ok} of {} tags with {} in {:.3} s ({:.3} ms per tag; setup {:.3} s); {} reads placed, {} dropped",
        rows.len(),
        if a.method == Method::Auto {
            "auto"
        } else {
            rows.first().map_or("-", |r| r.method.as_str())
        },
        secs,
        1e3 * secs / rows.len().max(1) as f64,
        setup,
        l.alignment.reads.len(),
        l.alignment.dropped.total()
    );
    if a.method == Method::Auto {
        let after_sar = rows
            .iter()
            .filter(|r| {
                r.note
                    .as_deref()
                    .is_some_and(|n| n.starts_with(AUTO_SAR_FAILED))
            })
            .count();
        outln!(
            "  auto: {} ({after_sar} of them after sar failed)",
            counts
                .iter()
                .map(|(m, n)| format!("{n} tag(s) by {m}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let used_bayes = counts
        .iter()
        .any(|(m, _)| m.starts_with("pf") || m.starts_with("grid"));
    if used_bayes {
        outln!("  model: {}; read efficiency {eta:.2}", model.describe());
    }
    for (why, n) in l.alignment.dropped.nonzero() {
        outln!("  dropped {n} reads: {why}");
    }
    let notes = rows.iter().filter(|r| r.note.is_some()).count();
    if notes > 0 {
        outln!("  {notes} tag(s) carry a note (see the note column)");
    }
    outln!("wrote {}", a.out.display());
    Ok(())
}
