//! `tagtwin localize`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use tagtwin_core::{AlignOptions, TagEstimate};
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::bayes::{BayesMethod, GridConfig, PfConfig, StepOrder};
use tagtwin_locate::model::ReadModel;
use tagtwin_locate::rounds::{RoundSource, round_table};
use tagtwin_locate::sar::{PhaseSar, SarConfig};
use tagtwin_locate::steps::Region;
use tagtwin_locate::turner::{BayesOptions, estimate_efficiency, localize_bayes, prepare};
use tagtwin_locate::{Localizer, centroid::RssiCentroid, localize_all};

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
}

/// Flags of the Bayesian methods (pf, grid).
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
    if method == Method::Centroid {
        let m = RssiCentroid::default();
        let pb = progress::bar(l.log.epcs.len() as u64, m.name());
        let rows = localize_all(&l.log, &l.alignment, &l.device, &m, &|| pb.inc(1));
        pb.finish_and_clear();
        return Ok((rows, t0.elapsed().as_secs_f64(), 0.0, 1.0));
    }
    if method == Method::Sar {
        let m = PhaseSar::new(SarConfig {
            region: b.region.map(Region::from_array),
            ..SarConfig::default()
        });
        let pb = progress::bar(l.log.epcs.len() as u64, m.name());
        let rows = localize_all(&l.log, &l.alignment, &l.device, &m, &|| pb.inc(1));
        pb.finish_and_clear();
        return Ok((rows, t0.elapsed().as_secs_f64(), 0.0, 1.0));
    }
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
        Method::Pf => BayesMethod::Pf(PfConfig {
            particles: b.particles,
            order: StepOrder::Interleaved,
            ..PfConfig::default()
        }),
        _ => BayesMethod::Grid(GridConfig {
            coarse_m: b.grid_cell_m,
            fine_m: b.grid_fine_m.min(b.grid_cell_m),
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
    let mut prep = prepare(model, &table, &opts);
    let setup = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let pb = progress::bar(l.log.epcs.len() as u64, opts.method.name(b.use_rssi));
    let mut rows = localize_bayes(&l.log, &table, &prep, &opts, &|| pb.inc(1));
    pb.finish_and_clear();
    if b.efficiency == Efficiency::Auto {
        // A second pass only when the scan loses clearly more replies than
        // the model expects (within 5 % the first pass stands).
        if let Some(eta) = estimate_efficiency(&l.log, &table, &prep, &opts, model, &rows)
            .filter(|eta| *eta < 0.95)
        {
            opts.lut.efficiency = eta;
            prep = prepare(model, &table, &opts);
            let pb = progress::bar(l.log.epcs.len() as u64, opts.method.name(b.use_rssi));
            rows = localize_bayes(&l.log, &table, &prep, &opts, &|| pb.inc(1));
            pb.finish_and_clear();
        }
    }
    Ok((rows, t1.elapsed().as_secs_f64(), setup, opts.lut.efficiency))
}

/// Run `localize`.
pub fn run(a: Args) -> Result<()> {
    a.bayes.validate()?;
    super::prepare_out_file(&a.out)?;
    let l = super::load_and_align(
        &a.reads,
        a.trajectory.as_deref(),
        Some(&a.device),
        a.max_gap_s,
    )?;
    let model = load_model(a.bayes.model.as_deref(), &l)?;
    let (rows, secs, setup, eta) = localize(&l, a.method, &a.bayes, model.as_ref())?;
    tagtwin_io::write_tags_file(&a.out, &rows)?;
    let ok = rows.iter().filter(|r| r.position.is_some()).count();
    outln!(
        "localized {ok} of {} tags with {} in {:.3} s ({:.3} ms per tag; setup {:.3} s); {} reads placed, {} dropped",
        rows.len(),
        rows.first().map_or("-", |r| r.method.as_str()),
        secs,
        1e3 * secs / rows.len().max(1) as f64,
        setup,
        l.alignment.reads.len(),
        l.alignment.dropped.total()
    );
    if !matches!(a.method, Method::Centroid | Method::Sar) {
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
