//! `tagtwin localize`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use tagtwin_core::{Flag, ReadLog};
use tagtwin_io::{BadRows, SkippedRows};
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::model::ReadModel;
use tagtwin_locate::pipeline::{
    self, BayesConfig, Localized, PhaseOffsetSource, PipelineConfig, UsedOffsets,
};
use tagtwin_locate::rounds::RoundSource;
use tagtwin_locate::sar::{CoarseSearch, OffsetConfig, SarConfig};
use tagtwin_locate::steps::Region;
use tagtwin_locate::{EpcShard, Method, ScanEvidence};
use tagtwin_rf::Reflector;

use super::Loaded;
use crate::progress;
pub use crate::progress::Bars;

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
    #[arg(long, value_enum, default_value_t = MethodArg::Pf)]
    pub method: MethodArg,
    /// Output tags.csv.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub bayes: BayesArgs,
    /// A pose gap longer than this (s) drops the reads inside it.
    #[arg(long, default_value_t = 1.0)]
    pub max_gap_s: f64,
    /// Refine the rig and the trajectory from the scan first (`tagtwin
    /// refine` with its defaults), then localize with the refined device
    /// and trajectory. Needs --trajectory and reads with phase.
    #[arg(long)]
    pub refine: bool,
    /// The trajectory's own position uncertainty, metres, one sigma per
    /// axis: the part that does not average out over a tag's reads (drift,
    /// a calibration offset; the sensitivity study in the README says how
    /// it moves the estimates). Added in quadrature to every tag's sigma
    /// columns; positions are unchanged. Default 0.
    #[arg(long, default_value_t = 0.0)]
    pub pose_sigma_m: f64,
    /// Localize only shard K of N of the tags (numbered 1..N, e.g. 1/4 ..
    /// 4/4): the tags whose FNV-1a 64 hash of the lower-case EPC hex, mod
    /// N, is K - 1 (docs/FORMATS.md, "EPC shards"). Every shard reads the
    /// whole scan (the rounds come from every tag's reads); the N outputs,
    /// concatenated with one header, hold the rows of the unsharded run.
    /// Scan-level quantities must then come from outside: pass
    /// `--efficiency X` (from an unsharded run) with pf, grid and auto.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub epc_shard: Option<EpcShard>,
    /// Leave out a row of reads.csv whose value is bad (not a number, or
    /// outside its physical range: docs/FORMATS.md, "Physical ranges")
    /// instead of refusing the file: each such row is counted per tag,
    /// noted in the tag's row (`note`) and listed in the summary. Without
    /// it, the first bad row stops the run with its line and column.
    #[arg(long)]
    pub skip_bad_rows: bool,
}

fn parse_shard(s: &str) -> Result<EpcShard, String> {
    s.parse::<EpcShard>().map_err(|e| e.to_string())
}

/// With `--epc-shard`, every scan-level quantity must come from a file or
/// a flag, the same for every shard: refuse the options that would estimate
/// one from the shard's tags alone. `device_has_offsets`: device.toml has
/// `[[phase_offset]]` tables (which `--phase-offsets estimate` then uses).
pub fn check_shard(
    shard: EpcShard,
    method: Method,
    b: &BayesArgs,
    device_has_offsets: bool,
) -> Result<()> {
    let bayes = match method {
        Method::Pf | Method::Grid => true,
        Method::Auto => b.auto_fallback == FallbackArg::Pf,
        Method::Centroid | Method::Sar => false,
    };
    if bayes && b.efficiency == Efficiency::Auto {
        bail!(
            "--epc-shard {shard}: --efficiency auto (the default) would estimate the scan's read efficiency from this shard's tags alone, so every shard would use another value and the shards would not add up to the unsharded result. Fix: compute it once on the whole scan (`tagtwin localize` without --epc-shard prints `read efficiency X`) and pass --efficiency X to every shard"
        );
    }
    let phase = matches!(method, Method::Sar | Method::Auto);
    if phase
        && matches!(b.phase_offset_source, PhaseOffsetSource::Estimate(_))
        && !device_has_offsets
    {
        bail!(
            "--epc-shard {shard}: --phase-offsets estimate (the default) would estimate the reader's per-channel phase offsets from this shard's tags alone, so the shards would not add up to the unsharded result. Fix: run once on the whole scan without --epc-shard (it writes <stem>.phase_offsets.toml beside --out) and pass --phase-offsets that file to every shard, or --phase-offsets per-channel"
        );
    }
    Ok(())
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
    /// With `--efficiency auto`, at most this many filter passes: each
    /// after the first at the efficiency estimated at the previous pass's
    /// positions, until the estimate moves less than 5 % (2: one estimate,
    /// at positions fitted assuming 1).
    #[arg(long, default_value_t = BayesConfig::default().efficiency_passes as u32, value_parser = clap::value_parser!(u32).range(1..=10))]
    pub efficiency_passes: u32,
    /// Power of the likelihood, (0, 1]: 1 treats every round as independent
    /// evidence; the default counts about fifty rounds as one observation
    /// (rounds share the tag's orientation and multipath).
    #[arg(long, default_value_t = 0.02)]
    pub temper: f64,
    /// The reader's phase offset per channel, for sar and auto: `estimate`
    /// (device.toml's `[[phase_offset]]` tables when it has them, else
    /// estimated jointly over the scan's tags and written next to --out as
    /// `<stem>.phase_offsets.toml`), `device` (device.toml's, else one
    /// unknown offset per channel per tag), `per-channel` (always one per
    /// channel per tag), or a file of `[[phase_offset]]` tables (device.toml
    /// syntax, e.g. an earlier run's `<stem>.phase_offsets.toml`).
    #[arg(long, default_value = "estimate")]
    pub phase_offsets: String,
    /// What `--method auto` gives the tags sar does not localize: `centroid`
    /// (default) or `pf` (the read-probability model; worth it with a model
    /// calibrated for this reader).
    #[arg(long, value_enum, default_value_t = FallbackArg::Centroid)]
    pub auto_fallback: FallbackArg,
    /// Where pf, grid and `--method auto`'s sar search each tag:
    /// `centroid` (default: inside the RSSI centroid's 95 % box, which
    /// rules out the far side of an aisle and behind the reader) or `none`
    /// (the region from the tag's reads, and --region).
    #[arg(long, value_enum, default_value_t = SarPriorArg::Centroid)]
    pub prior: SarPriorArg,
    /// Tags at surveyed positions (truth.csv format: `epc,x,y,z`) from
    /// which `--phase-offsets estimate` fits the reader's per-channel phase
    /// offsets first (a store scan with tens of reads per tag over 50
    /// hopping channels has no other bootstrap). They are localized as
    /// usual; leave them out when you score.
    #[arg(long, value_name = "FILE")]
    pub reference_tags: Option<std::path::PathBuf>,
    /// `--phase-offsets estimate`: how many tags (those with the most
    /// channels read at least twice) are localized to fit the table. More
    /// costs time (each is localized once per round) and helps a scan
    /// whose best tags are few or noisy.
    #[arg(long, default_value_t = OffsetConfig::default().bootstrap_tags as u32, value_parser = clap::value_parser!(u32).range(1..))]
    pub offset_tags: u32,
    /// `--phase-offsets estimate`: rounds of relocalizing those tags with
    /// the table and refitting it (0: the first table, from an offset per
    /// channel per tag, is the answer).
    #[arg(long, default_value_t = OffsetConfig::default().rounds as u32, value_parser = clap::value_parser!(u32).range(0..=20))]
    pub offset_rounds: u32,
    /// How sar searches a tag's whole region for hologram peaks when its
    /// grid at lambda/8 would have more than 60,000 points: `grid`
    /// (default: every point of a grid whose cell grows until it fits),
    /// `pyramid` (a smooth surrogate from short looks on a coarse grid,
    /// then lambda/8 only in 8 boxes around its best maxima: about 5x
    /// faster; a heuristic that can miss the peak) or `exhaustive` (the
    /// grid point by point in f64: the slow reference).
    #[arg(long, value_enum, default_value_t = PhaseSearchArg::Grid)]
    pub phase_search: PhaseSearchArg,
    /// `--phase-offsets`, once read.
    #[arg(skip)]
    pub phase_offset_source: PhaseOffsetSource,
}

/// `--phase-search`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhaseSearchArg {
    /// Every point of the grid, in vectorized blocks.
    Grid,
    /// Surrogate of short looks, then boxes at lambda/8.
    Pyramid,
    /// Every point, one by one in f64 (the reference).
    Exhaustive,
}

/// `--auto-fallback`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FallbackArg {
    /// The RSSI centroid.
    Centroid,
    /// The particle filter.
    Pf,
}

/// `--prior`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SarPriorArg {
    /// The RSSI centroid's 95 % box.
    Centroid,
    /// sar's whole region.
    None,
}

/// `--tag-pattern`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TagPattern {
    /// A half-wave dipole whose axis is fitted per tag.
    Dipole,
    /// The same gain in every direction.
    Isotropic,
}

pub use tagtwin_locate::pipeline::Efficiency;

fn parse_efficiency(s: &str) -> Result<Efficiency, String> {
    if s.eq_ignore_ascii_case("auto") {
        return Ok(Efficiency::Auto);
    }
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(Efficiency::Fixed(v)),
        _ => Err(format!("'{s}' is not `auto` or a number in (0, 1]")),
    }
}

/// `--method`: the library's [`Method`], as a flag.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodArg {
    /// Particle filter over reads and non-reads (Turner et al., Algorithm 1).
    Pf,
    /// Recursive grid Bayes filter (BFVP), the baseline of Turner's Table I.
    Grid,
    /// RSSI-ranging weighted centroid along the antenna boresight (baseline).
    Centroid,
    /// Phase: coherent hologram search, then Levenberg-Marquardt on the
    /// wrapped phase with per-channel offsets (needs a phase column).
    Sar,
    /// Per tag, from what its reads carry: `sar` (with the scan's phase
    /// offsets, inside the RSSI centroid's 95 % box) for tags with enough
    /// reads with phase (as many as sar needs, 8), and the fallback
    /// (`--auto-fallback`: the RSSI centroid, or `pf` with the same model
    /// and flags as `--method pf`) for the others and for tags sar could
    /// not localize or explains poorly (low phase coherence; the row's note
    /// keeps sar's reason). The `method` column says which one each row used.
    Auto,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Pf => Method::Pf,
            MethodArg::Grid => Method::Grid,
            MethodArg::Centroid => Method::Centroid,
            MethodArg::Sar => Method::Sar,
            MethodArg::Auto => Method::Auto,
        }
    }
}

impl BayesArgs {
    /// Check values before any work.
    pub fn validate(&self) -> Result<()> {
        if self.particles == 0 {
            bail!("--particles must be at least 1");
        }
        let caps = tagtwin_locate::caps::Caps::default();
        caps.check_particles("--particles", self.particles as f64)?;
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
        // The refinement pass spans at most a fixed box; the coarse pass the
        // --region when one is given (else each tag's, capped per tag).
        let fine = self.grid_fine_m.min(self.grid_cell_m);
        let edge = tagtwin_locate::caps::fine_box_m(self.grid_cell_m);
        let fine_cells = tagtwin_locate::caps::grid_cells([edge; 3], fine);
        caps.check_grid("--grid-fine-m", self.grid_fine_m, fine_cells)?;
        if let Some(r) = self.region {
            let size = [r[3] - r[0], r[4] - r[1], r[5] - r[2]];
            let cells = tagtwin_locate::caps::grid_cells(size, self.grid_cell_m);
            caps.check_grid("--grid-cell-m", self.grid_cell_m, cells)?;
        }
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
            tagtwin_locate::bayes_driver::power_level(
                r.tx_power_dbm.unwrap_or(l.device.reader.tx_power_dbm),
            )
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

impl BayesArgs {
    /// The pipeline's settings for `method` from these flags.
    pub fn config(&self, method: Method, pose_sigma_m: f64) -> PipelineConfig {
        PipelineConfig {
            method,
            region: self.region.map(Region::from_array),
            bayes: BayesConfig {
                use_rssi: self.use_rssi,
                particles: self.particles,
                seed: self.seed,
                grid_cell_m: self.grid_cell_m,
                grid_fine_m: self.grid_fine_m,
                efficiency: self.efficiency,
                temper: self.temper,
                efficiency_passes: self.efficiency_passes as usize,
                prior: self.prior(),
            },
            sar: SarConfig {
                reflectors: self.reflector_list.clone(),
                fit_tag_axis: self.tag_pattern == TagPattern::Dipole,
                reflector_search_m: self.reflector_search_m,
                coarse_search: match self.phase_search {
                    PhaseSearchArg::Grid => CoarseSearch::Batched,
                    PhaseSearchArg::Pyramid => CoarseSearch::Pyramid,
                    PhaseSearchArg::Exhaustive => CoarseSearch::Exhaustive,
                },
                ..SarConfig::default()
            },
            pose_sigma_m,
            phase_offsets: self.phase_offset_source.clone(),
            fallback: match self.auto_fallback {
                FallbackArg::Centroid => pipeline::Fallback::Centroid,
                FallbackArg::Pf => pipeline::Fallback::Pf,
            },
            sar_prior: self.prior(),
        }
    }

    /// `--prior`.
    fn prior(&self) -> pipeline::SarPrior {
        match self.prior {
            SarPriorArg::Centroid => pipeline::SarPrior::Centroid,
            SarPriorArg::None => pipeline::SarPrior::None,
        }
    }

    /// Read `--phase-offsets` into [`BayesArgs::phase_offset_source`].
    pub fn read_phase_offsets(&mut self) -> Result<()> {
        self.phase_offset_source = match self.phase_offsets.as_str() {
            "estimate" => PhaseOffsetSource::default(),
            "device" => PhaseOffsetSource::Device,
            "per-channel" => PhaseOffsetSource::PerChannel,
            path => {
                let d = tagtwin_io::read_device_file(path).with_context(|| {
                    format!("--phase-offsets {path}: not estimate, device, per-channel or a readable file")
                })?;
                if d.reader.phase_offsets.is_empty() {
                    bail!("--phase-offsets {path}: the file has no [[phase_offset]] table");
                }
                PhaseOffsetSource::Table(d.reader.phase_offsets)
            }
        };
        if let PhaseOffsetSource::Estimate(oc) = &mut self.phase_offset_source {
            oc.bootstrap_tags = self.offset_tags as usize;
            oc.rounds = self.offset_rounds as usize;
        }
        if let Some(path) = &self.reference_tags {
            let PhaseOffsetSource::Estimate(oc) = &mut self.phase_offset_source else {
                bail!(
                    "--reference-tags {}: reference tags estimate the phase offsets; they need --phase-offsets estimate (the default)",
                    path.display()
                );
            };
            let tags = tagtwin_io::read_truth_file(path)
                .with_context(|| format!("--reference-tags {}", path.display()))?;
            if tags.is_empty() {
                bail!("--reference-tags {}: the file lists no tag", path.display());
            }
            oc.reference = tags.into_iter().map(|t| (t.epc, t.position)).collect();
        }
        Ok(())
    }

    /// Where the rounds come from.
    pub fn round_source(&self) -> RoundSource {
        match self.round_s {
            Some(w) => RoundSource::TimeBins(w),
            None => RoundSource::Column {
                fallback_round_s: self.fallback_round_s,
            },
        }
    }
}

/// Where `localize` writes the phase offsets it estimated: next to
/// `out`, `<stem>.phase_offsets.toml`.
pub fn offsets_path(out: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .map_or_else(|| "tags".into(), |s| s.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}.phase_offsets.toml"))
}

/// The evidence of a loaded scan, limited to `shard`'s tags when given.
fn scan_of<'a>(l: &'a Loaded, b: &BayesArgs, shard: Option<EpcShard>) -> ScanEvidence<'a> {
    let scan = ScanEvidence::new(&l.log, l.trajectory.as_ref(), &l.device, &l.alignment)
        .with_round_source(b.round_source())
        .with_align_options(l.align);
    match shard {
        Some(s) => scan.with_tags(|e| s.contains(e)),
        None => scan,
    }
}

/// Read reads.csv (or .gz), with a bar over the file's bytes on a terminal.
fn read_reads_with_bar(path: &Path, bad_rows: BadRows) -> Result<(ReadLog, SkippedRows)> {
    let name = path.display().to_string();
    let file = tagtwin_io::feed::open_checked(path)?;
    let len = file.metadata().map_or(0, |m| m.len());
    let bar = progress::bytes_bar(len, "reading");
    let log = tagtwin_io::read_reads_with(
        progress::CountingReader::new(file, bar.clone()),
        &name,
        bad_rows,
    );
    bar.finish_and_clear();
    Ok(log?)
}

/// `--skip-bad-rows` as the reader's choice.
pub fn bad_rows(skip: bool) -> BadRows {
    if skip { BadRows::Skip } else { BadRows::Refuse }
}

/// What `--skip-bad-rows` left out, as lines to print: the count, the
/// rows without a good EPC, and the first errors with their lines.
pub fn skipped_lines(skipped: &SkippedRows, file: &Path) -> Vec<String> {
    if skipped.n == 0 {
        return Vec::new();
    }
    let tagged: usize = skipped.per_epc.iter().map(|(_, n)| n).sum();
    let mut out = vec![format!(
        "  skipped {} bad row(s) of {} (--skip-bad-rows): {} of {} tag(s), {} without a readable EPC",
        skipped.n,
        file.display(),
        tagged,
        skipped.per_epc.len(),
        skipped.n - tagged
    )];
    out.extend(skipped.first.iter().map(|e| format!("    {e}")));
    if skipped.n > skipped.first.len() {
        out.push(format!(
            "    ... and {} more",
            skipped.n - skipped.first.len()
        ));
    }
    out
}

/// Add [`Flag::SkippedBadRows`] to the rows of tags that lost rows.
fn note_skipped(rows: &mut [tagtwin_core::TagEstimate], skipped: &SkippedRows) {
    if skipped.per_epc.is_empty() {
        return;
    }
    let per: std::collections::HashMap<&tagtwin_core::Epc, usize> =
        skipped.per_epc.iter().map(|(e, n)| (e, *n)).collect();
    for r in rows {
        if let Some(&n) = per.get(&r.epc) {
            r.flags.push(Flag::SkippedBadRows { n });
        }
    }
}

/// Run `localize`.
pub fn run(mut a: Args) -> Result<()> {
    let t_start = Instant::now();
    a.bayes.validate()?;
    let method = Method::from(a.method);
    if let Some(path) = &a.bayes.reflectors {
        if !matches!(a.method, MethodArg::Sar | MethodArg::Auto) {
            use clap::ValueEnum;
            let name = a
                .method
                .to_possible_value()
                .map_or_else(String::new, |v| v.get_name().to_string());
            bail!("--reflectors is used by --method sar and auto only (got --method {name})");
        }
        a.bayes.reflector_list = tagtwin_io::read_reflectors_file(path)?;
        tagtwin_locate::caps::Caps::default()
            .check_planes("--reflectors", a.bayes.reflector_list.len() as f64)?;
    }
    a.bayes.read_phase_offsets()?;
    if !(a.pose_sigma_m.is_finite() && (0.0..=10.0).contains(&a.pose_sigma_m)) {
        bail!(
            "--pose-sigma-m must be within 0..10 m, got {}",
            a.pose_sigma_m
        );
    }
    super::refuse_out_over_inputs(
        &a.out,
        &[
            ("--reads", Some(&a.reads)),
            ("--trajectory", a.trajectory.as_deref()),
            ("--device", Some(&a.device)),
            ("--model", a.bayes.model.as_deref()),
            ("--reflectors", a.bayes.reflectors.as_deref()),
        ],
    )?;
    super::prepare_out_file(&a.out)?;
    // The small files first: a mistake in them fails before the long read.
    let (trajectory, device) = super::load_scan_files(a.trajectory.as_deref(), Some(&a.device))?;
    if let Some(shard) = a.epc_shard {
        check_shard(
            shard,
            method,
            &a.bayes,
            !device.reader.phase_offsets.is_empty(),
        )?;
    }
    let mut stages = Stages::new(t_start);
    stages.mark("device + trajectory files");
    let (mut log, skipped) = read_reads_with_bar(&a.reads, bad_rows(a.skip_bad_rows))?;
    // The rows' order carries no meaning: the output is a function of the
    // set of reads (pf's random streams follow the tag ids).
    log.canonicalize();
    stages.mark("read reads");
    let (trajectory, device) = if a.refine {
        super::refine::refined_inputs(&log, trajectory, device)?
    } else {
        (trajectory, device)
    };
    let n_reads = log.reads.len();
    let l = super::align_log(log, &a.reads, trajectory, device, a.max_gap_s)?;
    stages.mark("align");
    let model = load_model(a.bayes.model.as_deref(), &l)?;
    stages.mark("model");
    let scan = scan_of(&l, &a.bayes, a.epc_shard);
    scan.index();
    let bars = Bars::default();
    let mut out = pipeline::run(
        &scan,
        model.as_ref(),
        &a.bayes.config(method, a.pose_sigma_m),
        &bars,
    );
    note_skipped(&mut out.rows, &skipped);
    stages.mark("localize");
    tagtwin_io::write_tags_file(&a.out, &out.rows)?;
    stages.mark("write");
    let rows = &out.rows;
    let secs = out.timings.tags_s;
    outln!(
        "localized {} of {} tags with {} in {:.3} s ({:.3} ms per tag; setup {:.3} s); {} reads placed, {} dropped",
        out.localized(),
        rows.len(),
        if method == Method::Auto {
            "auto"
        } else {
            rows.first().map_or("-", |r| r.method.as_str())
        },
        secs,
        1e3 * secs / rows.len().max(1) as f64,
        out.timings.setup_s,
        l.alignment.reads.len(),
        l.alignment.dropped.total()
    );
    if method == Method::Auto {
        outln!(
            "  auto: {} ({} of them after sar failed)",
            out.method_counts()
                .iter()
                .map(|(m, n)| format!("{n} tag(s) by {m}"))
                .collect::<Vec<_>>()
                .join(", "),
            out.after_sar_failed()
        );
    }
    match &out.phase_offsets {
        UsedOffsets::None => {}
        UsedOffsets::PerChannel(None) => {
            outln!("  phase offsets: one unknown per channel per tag")
        }
        UsedOffsets::PerChannel(Some(why)) => {
            outln!("  phase offsets: not estimated ({why}); one unknown per channel per tag")
        }
        UsedOffsets::Given(n) => outln!("  phase offsets: {n} channel(s) given"),
        UsedOffsets::Estimated(e) => {
            let path = offsets_path(&a.out);
            tagtwin_io::write_phase_offsets_file(&path, &e.offsets)?;
            let mut sd: Vec<f64> = e.offsets.iter().filter_map(|o| o.sigma_rad).collect();
            sd.sort_by(f64::total_cmp);
            outln!(
                "  phase offsets: estimated for {} of {} channels from {} coherent tags ({} localized; median coherence {:.2}, median sigma {:.3} rad); wrote {}",
                e.offsets.len(),
                e.channels,
                e.tags_used,
                e.tags_tried,
                e.median_coherence,
                sd.get(sd.len() / 2).copied().unwrap_or(f64::NAN),
                path.display()
            );
        }
    }
    if out.used_model {
        outln!(
            "  model: {}; read efficiency {:.2}",
            model.describe(),
            out.efficiency
        );
    }
    for (why, n) in l.alignment.dropped.nonzero() {
        outln!("  dropped {n} reads: {why}");
    }
    for line in skipped_lines(&skipped, &a.reads) {
        outln!("{line}");
    }
    let notes = rows.iter().filter(|r| !r.flags.is_empty()).count();
    if notes > 0 {
        outln!("  {notes} tag(s) carry a note (see the note column)");
    }
    let ev = scan.stage_times();
    print_summary(&Summary {
        out: &out,
        n_reads,
        n_tags: scan.n_tags(),
        shard: a.epc_shard,
        stages: &stages,
        group_s: ev.group_s,
        rounds_s: ev.rounds_s,
        passes: &bars.passes(),
    });
    outln!("wrote {}", a.out.display());
    Ok(())
}

/// Wall time of each stage of a run, in order.
struct Stages {
    start: Instant,
    last: Instant,
    done: Vec<(&'static str, f64)>,
}

impl Stages {
    fn new(start: Instant) -> Self {
        Stages {
            start,
            last: start,
            done: Vec::new(),
        }
    }

    /// The stage `name` ends now.
    fn mark(&mut self, name: &'static str) {
        let now = Instant::now();
        self.done
            .push((name, now.duration_since(self.last).as_secs_f64()));
        self.last = now;
    }

    fn get(&self, name: &str) -> f64 {
        self.done
            .iter()
            .filter(|(n, _)| *n == name)
            .map(|(_, s)| s)
            .sum()
    }

    fn total(&self) -> f64 {
        self.last.duration_since(self.start).as_secs_f64()
    }
}

/// What the end-of-run summary reports.
struct Summary<'a> {
    out: &'a Localized,
    n_reads: usize,
    n_tags: usize,
    shard: Option<EpcShard>,
    stages: &'a Stages,
    group_s: f64,
    rounds_s: f64,
    passes: &'a [progress::Pass],
}

/// `(kind, count)`, most frequent first (then by name).
fn tally(kinds: impl Iterator<Item = String>) -> Vec<(String, usize)> {
    let mut m: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
    for k in kinds {
        *m.entry(k).or_default() += 1;
    }
    let mut v: Vec<(String, usize)> = m.into_iter().collect();
    v.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    v
}

fn list(v: &[(String, usize)]) -> String {
    v.iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The end-of-run summary: tags localized and skipped (and why, by flag
/// kind), per-method counts, time per stage.
fn print_summary(s: &Summary<'_>) {
    let rows = &s.out.rows;
    let localized = s.out.localized();
    let scope = match s.shard {
        Some(k) => format!("shard {k}: {} of the scan's {} tags", rows.len(), s.n_tags),
        None => format!("{} tags", rows.len()),
    };
    outln!(
        "summary: {scope}; {localized} localized, {} skipped",
        rows.len() - localized
    );
    let skipped = tally(
        rows.iter()
            .filter(|r| r.position.is_none())
            .map(|r| r.flags.first().map_or("no reason given".into(), Flag::kind)),
    );
    if !skipped.is_empty() {
        outln!("  skipped: {}", list(&skipped));
    }
    let caveats = tally(
        rows.iter()
            .filter(|r| r.position.is_some())
            .flat_map(|r| r.flags.iter().filter(|f| f.is_warning()).map(Flag::kind)),
    );
    if !caveats.is_empty() {
        outln!("  localized with a caveat: {}", list(&caveats));
    }
    let methods = tally(rows.iter().map(|r| r.method.clone()));
    outln!("  methods: {}", list(&methods));
    if s.out.used_model {
        outln!(
            "  read efficiency {:.4}{}",
            s.out.efficiency,
            if s.shard.is_none() {
                " (pass --efficiency with this value to every --epc-shard run)"
            } else {
                ""
            }
        );
    }
    let st = s.stages;
    let read_s = st.get("read reads");
    let mut parts = vec![
        format!("files {:.2} s", st.get("device + trajectory files")),
        format!(
            "read {:.2} s ({} reads, {:.0} k reads/s)",
            read_s,
            s.n_reads,
            s.n_reads as f64 / read_s.max(1e-9) / 1e3
        ),
        format!("align {:.2} s", st.get("align")),
        format!("model {:.2} s", st.get("model")),
        format!("group {:.3} s", s.group_s),
    ];
    if s.rounds_s > 0.0 {
        parts.push(format!("rounds {:.2} s", s.rounds_s));
    }
    let mut in_passes = 0.0;
    for p in s.passes {
        in_passes += p.secs;
        if p.tags == 0 {
            // A scan-level stage (the phase offsets): no per-tag rate.
            parts.push(format!("{} {:.2} s", p.stage, p.secs));
            continue;
        }
        parts.push(format!(
            "{} {:.2} s ({} tags, {:.2} ms/tag)",
            p.stage,
            p.secs,
            p.tags,
            1e3 * p.secs / p.tags.max(1) as f64
        ));
    }
    let other = (st.get("localize") - in_passes - s.rounds_s - s.group_s).max(0.0);
    parts.push(format!("model tables and efficiency {other:.2} s"));
    parts.push(format!("write {:.2} s", st.get("write")));
    outln!("  time: {}; total {:.2} s", parts.join(", "), st.total());
}
