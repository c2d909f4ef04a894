//! Self-calibration from a scan (`tagtwin refine`): an RF bundle
//! adjustment over the phase of every coherent tag.
//!
//! # Model
//!
//! A read of tag `t` on channel `f` (port `j`, carrier) at reader time
//! `τ_i` reports (module doc of [`crate::sar`], scaled to a 2π period)
//!
//! ```text
//! phi'_i = s k_f |x_t − p_i| + c_f + a_t + noise,
//! p_i = T_WD(τ_i + τ_0 + Δτ) · (l_j + δ_j) + q(τ_i + τ_0 + Δτ)
//! ```
//!
//! with `x_t`, `a_t` the tag's position and phase constant, `c_f` the
//! channel's offset, `l_j` the port's lever arm from device.toml (`T_DA`
//! translation) and `δ_j` its correction (device frame), `τ_0` the device's
//! `time_offset_s` and `Δτ` its correction, and `q(t)` a smooth correction
//! of the trajectory: knots every [`RefineConfig::knot_spacing_s`] in world
//! position, linear in between, with a random-walk prior
//! ([`RefineConfig::drift_m_per_sqrt_s`] per √s between knots, the first
//! knot held at [`RefineConfig::start_sigma_m`]). Rotation corrections are
//! not modelled (for a point source they move the antenna only through the
//! lever arm).
//!
//! # Clock
//!
//! The clock correction moves a read along the trajectory smoothed over
//! [`RefineConfig::clock_smoothing_s`] (`T̃`, a centred boxcar), not along
//! the raw one: `T_WD(t₀ + Δτ)` above stands for
//! `T_WD(t₀) − T̃(t₀) + T̃(t₀ + Δτ)` applied to the lever arm, which is the
//! input trajectory at `Δτ = 0`. A tracker's white noise (1 cm per pose at
//! 30 Hz in the simulator) makes the raw trajectory's velocity between
//! poses mostly noise, so the raw model's clock derivative overstated the
//! curvature of the cost along the clock 2-5 times and
//! Levenberg-Marquardt crept along the clock/drift valley (shelf-markers
//! seed 1: 60 iterations, each lowering the cost 5 times what its model
//! predicted; 5 with the smoothed one, with the gain ratio 1.0-1.3) and
//! its sigma came out too small (0.5 ms, now 2.9 ms).
//!
//! # Solver
//!
//! Levenberg-Marquardt ([`solve`]: Marquardt damping, gain-ratio update,
//! relative-cost stopping rule) on the robust wrapped cost
//! `Σ (1 − cos r_i) / σ²` (von Mises: its optimum is the hologram's, as in
//! sar's refinement) plus the Gaussian priors, with the gradient `sin r`
//! and the Gauss-Newton curvature `max(cos r, 0)` per read. Each tag's 4 unknowns are
//! eliminated by the Schur complement, in parallel over the tags; the
//! reduced system over the rig, the channel offsets and the knots (a few
//! hundred to a few thousand unknowns) is dense and solved by Cholesky
//! (see ARCHITECTURE.md for why dense). `σ²` is the robust variance of the
//! start's residuals.
//!
//! # Start
//!
//! [`sar_start`] gives the point-source sar estimates: with device.toml's
//! channel offsets when it has them, else (the default,
//! [`RefineConfig::start_table`] off) with one offset per channel per tag,
//! the table then fitted to those positions by coordinate ascent. Each
//! candidate tag (unflagged row; with [`RefineConfig::enter_ambiguous`]
//! also rows flagged only for comparable peaks or low coherence) is
//! polished with the rig, trajectory and table held (`entry.rs`), and
//! enters the adjustment with [`RefineConfig::min_reads`] phase reads and
//! a coherence of at least [`RefineConfig::min_coherence`] there; the
//! others are localized again as `localize --method auto` does (sar in
//! each tag's RSSI-centroid box, the centroid where it fails) with the
//! refined rig, trajectory and
//! offsets.
//!
//! # What the scan cannot observe
//!
//! A rigid motion of the whole map and path is fixed by the first knot's
//! prior. For the rig (lever arms and clock), the information the data
//! gives, with the tags, offsets and knots marginalized out, is
//! eigen-decomposed (the clock scaled by the antenna's RMS speed, so every
//! direction is in metres); a direction whose data sigma exceeds
//! [`RefineConfig::unobservable_m`] is held at its start value and
//! reported ([`Unobserved`]): a lever arm along an axis the device never
//! rotated about moves every antenna position by the same vector, which
//! the tags absorb; a clock offset of a device that barely moved changes
//! nothing.
//!
//! ```
//! use tagtwin_locate::refine::{Block, parse_blocks};
//! let b = parse_blocks("lever,clock").unwrap();
//! assert!(b.contains(&Block::LeverArm) && !b.contains(&Block::Trajectory));
//! assert!(parse_blocks("levr").is_err());
//! ```

mod dense;
mod entry;
mod input;
#[cfg(test)]
mod jacobian_tests;
mod observability;
mod problem;
mod report;
mod solve;
mod start;
mod weights;

use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;
use serde::Serialize;
use tagtwin_core::{
    AlignOptions, Device, Flag, PhaseOffset, ReadLog, TagEstimate, Trajectory, align_reads,
    wavelength_m,
};

use crate::analytic::AnalyticModel;
use crate::pipeline::{self, Fallback, NoProgress, PhaseOffsetSource};
use crate::sar::{OffsetConfig, SarConfig};
use crate::steps::Region;
use crate::{Method, PipelineConfig, ScanEvidence};
pub use input::RefineError;
use input::check_inputs;
use problem::{Obs, Priors, Problem, Smooth, State, linearize, smooth_trajectory, wrap};
use report::merge;
pub use report::{
    ChannelOffset, Correction, Estimate, LeverArm, Note, RefineReport, Refined, Round, Stop,
    TagReport, Unobserved, UnobservedKind,
};
pub use start::{Start, sar_start};
pub(crate) use weights::variance_inflation;

/// A group of unknowns the adjustment can solve for (`--solve`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Block {
    /// Each port's lever arm (translation of `T_DA`), `lever`.
    LeverArm,
    /// The reader-to-trajectory clock offset, `clock`.
    Clock,
    /// The per-channel reader phase offsets, `offsets`.
    Offsets,
    /// The smooth trajectory correction, `trajectory`.
    Trajectory,
    /// The tag positions (their phase constants are always free), `tags`.
    Tags,
}

impl Block {
    /// Every block.
    pub const ALL: [Block; 5] = [
        Block::LeverArm,
        Block::Clock,
        Block::Offsets,
        Block::Trajectory,
        Block::Tags,
    ];

    /// The name `--solve` takes.
    pub fn name(self) -> &'static str {
        match self {
            Block::LeverArm => "lever",
            Block::Clock => "clock",
            Block::Offsets => "offsets",
            Block::Trajectory => "trajectory",
            Block::Tags => "tags",
        }
    }
}

/// Parse a `--solve` list (comma separated names of [`Block::name`], or
/// `all`).
pub fn parse_blocks(list: &str) -> Result<BTreeSet<Block>, RefineError> {
    let mut out = BTreeSet::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if name == "all" {
            out.extend(Block::ALL);
            continue;
        }
        match Block::ALL.iter().find(|b| b.name() == name) {
            Some(b) => {
                out.insert(*b);
            }
            None => {
                return Err(RefineError::UnknownBlock {
                    name: name.to_string(),
                });
            }
        }
    }
    if out.is_empty() {
        return Err(RefineError::UnknownBlock {
            name: list.to_string(),
        });
    }
    Ok(out)
}

/// Settings of the adjustment.
#[derive(Clone, Debug)]
pub struct RefineConfig {
    /// Blocks to solve; `None`: every block the scan makes observable.
    pub solve: Option<BTreeSet<Block>>,
    /// Spacing of the trajectory correction's knots, s.
    pub knot_spacing_s: f64,
    /// Random-walk prior of the trajectory correction, m per √s.
    pub drift_m_per_sqrt_s: f64,
    /// Prior sigma of the first knot (the correction at the scan's start),
    /// m: fixes the rigid motion of map and path together.
    pub start_sigma_m: f64,
    /// Prior sigma of each lever-arm component around device.toml's, m.
    pub lever_sigma_m: f64,
    /// Prior sigma of the clock offset around device.toml's, s.
    pub clock_sigma_s: f64,
    /// Prior sigma of the channel offsets around the start table (reader
    /// units, rad).
    pub offset_sigma_rad: f64,
    /// A rig direction (lever arm, or clock times the antenna's RMS speed)
    /// whose data sigma is larger than this is held at its start value, m.
    pub unobservable_m: f64,
    /// Fewest start coherence (0..1) for a tag to enter the adjustment.
    pub min_coherence: f64,
    /// Damped Gauss-Newton steps polishing each tag's start position and
    /// constant with the rig, trajectory and offsets held, before its
    /// coherence decides its entry (0: the start as given).
    pub polish_iterations: usize,
    /// Let a tag whose sar row is flagged only for comparable hologram
    /// peaks or a low coherence enter when its reads are coherent at its
    /// polished position with the table (the same test as the others).
    pub enter_ambiguous: bool,
    /// A flagged tag ([`RefineConfig::enter_ambiguous`]) enters with at
    /// least this fraction of the median coherence of the unflagged
    /// candidates.
    pub flagged_coherence_ratio: f64,
    /// Fewest phase reads for a tag to enter.
    pub min_reads: usize,
    /// Fewest tags for an adjustment at all.
    pub min_tags: usize,
    /// Levenberg-Marquardt iterations (trial steps) per round at most.
    pub max_iterations: usize,
    /// Converged when an accepted step lowers the cost by less than this
    /// fraction of it (the cost is about half the χ² of the reads, so
    /// 1e-6 is far under what the data can tell apart).
    pub relative_tolerance: f64,
    /// Prior sigma of each tag coordinate around its sar start, m (keeps a
    /// tag seen from a straight line solvable).
    pub tag_sigma_m: f64,
    /// Rounds of [`run`]: each later one adjusts again from the rows of
    /// the round before (its left-out tags localized again, as `auto`, with
    /// that round's rig, offsets and trajectory).
    pub rounds: usize,
    /// Window of the trajectory smoothing the clock correction moves the
    /// reads along, s (module doc, "Clock"): long enough to average a
    /// tracker's white noise out of the velocity, short against the
    /// motion's own changes.
    pub clock_smoothing_s: f64,
    /// Search region of the sar start (`--region`).
    pub region: Option<Region>,
    /// The sar localizer's settings (start and the tags left out).
    pub sar: SarConfig,
    /// Estimate the channel-offset table before the start when device.toml
    /// has none ([`estimate_phase_offsets`] with [`RefineConfig::offsets`],
    /// then sar on every tag with it: two sar passes over the scan).
    /// `false` (the default): one sar pass with an offset per channel per
    /// tag, and the table fitted from those positions and then jointly by
    /// the adjustment (rack seed 1: 7.61 cm instead of 7.48 cm mean tag
    /// error, in 7.3 s of CPU instead of 9.9 s, see the README).
    pub start_table: bool,
    /// The joint offset estimate of the start ([`RefineConfig::start_table`]).
    pub offsets: OffsetConfig,
    /// Weigh each tag's reads by its number of independent looks
    /// ([`variance_inflation`] of its start residuals in time order)
    /// instead of counting every read as independent.
    pub correlated_reads: bool,
}

impl Default for RefineConfig {
    fn default() -> Self {
        RefineConfig {
            solve: None,
            knot_spacing_s: 0.5,
            drift_m_per_sqrt_s: 0.004,
            start_sigma_m: 0.01,
            lever_sigma_m: 0.1,
            clock_sigma_s: 0.2,
            offset_sigma_rad: 3.0,
            unobservable_m: 0.01,
            min_coherence: 0.3,
            polish_iterations: 20,
            enter_ambiguous: false,
            flagged_coherence_ratio: 0.75,
            min_reads: 10,
            min_tags: 3,
            max_iterations: 60,
            relative_tolerance: 1e-5,
            tag_sigma_m: 1.0,
            rounds: 2,
            clock_smoothing_s: 0.3,
            region: None,
            sar: SarConfig::default(),
            start_table: false,
            offsets: OffsetConfig {
                rounds: 0,
                ..OffsetConfig::default()
            },
            correlated_reads: true,
        }
    }
}

impl RefineConfig {
    fn solves(&self, b: Block) -> bool {
        self.solve.as_ref().is_none_or(|s| s.contains(&b))
    }
}

/// The whole refinement: [`sar_start`] and [`refine`], then
/// [`RefineConfig::rounds`] − 1 more rounds, each adjusting again from
/// the previous round's rows (the tags it left out were localized again by
/// sar with its rig, offsets and trajectory, so more tags start coherent).
/// The report's "before" values are the inputs' and the first start's.
pub fn run(
    log: &ReadLog,
    trajectory: &Trajectory,
    device: &Device,
    cfg: &RefineConfig,
) -> Result<Refined, RefineError> {
    let start = sar_start(log, trajectory, device, cfg)?;
    run_from(log, trajectory, device, &start, cfg)
}

/// [`run`] from a start already made ([`sar_start`] with the same inputs
/// and config): every round of adjustment.
pub fn run_from(
    log: &ReadLog,
    trajectory: &Trajectory,
    device: &Device,
    start: &Start,
    cfg: &RefineConfig,
) -> Result<Refined, RefineError> {
    let mut out = refine(log, trajectory, device, start, cfg)?;
    for _ in 1..cfg.rounds.max(1) {
        // The previous round's rows are this round's start: the adjusted
        // tags as adjusted, the others already localized by sar with that
        // round's rig, offsets and trajectory (what a new sar start would
        // give them), so no tag is localized twice on the same inputs.
        let st = Start {
            tags: out.tags.clone(),
            offsets: out.device.reader.phase_offsets.clone(),
        };
        let next = refine(log, &out.trajectory, &out.device, &st, cfg)?;
        out = merge(out, next, trajectory);
    }
    Ok(out)
}

/// Run one adjustment from a start ([`sar_start`]); module doc.
pub fn refine(
    log: &ReadLog,
    trajectory: &Trajectory,
    device: &Device,
    start: &Start,
    cfg: &RefineConfig,
) -> Result<Refined, RefineError> {
    check_inputs(log, trajectory, device)?;
    let sign = device
        .reader
        .phase_sign
        .factor()
        .ok_or(RefineError::PhaseSignAuto)?;
    let period = device.reader.phase_period_rad;
    if !(period.is_finite() && period > 0.0) {
        return Err(RefineError::Setup(format!(
            "phase period {period} rad is not positive"
        )));
    }
    let scale = TAU / period;
    let (span0, span1) = trajectory
        .span_s()
        .ok_or_else(|| RefineError::Setup("the trajectory is empty".into()))?;
    let margin = 0.15;
    let port_index: BTreeMap<u32, usize> = device
        .antennas
        .iter()
        .enumerate()
        .map(|(i, a)| (a.port, i))
        .collect();
    // Reads with phase of the candidate tags, inside the trajectory.
    let candidates: Vec<usize> = start
        .tags
        .iter()
        .enumerate()
        .filter(|(_, r)| {
            r.position.is_some()
                && (!r.is_flagged()
                    || (cfg.enter_ambiguous
                        && r.flags.iter().all(|f| {
                            matches!(
                                f,
                                Flag::Note(_)
                                    | Flag::AmbiguousPeaks { .. }
                                    | Flag::LowCoherence { .. }
                            )
                        })))
        })
        .map(|(i, _)| i)
        .collect();
    let cand_of: BTreeMap<usize, usize> = candidates
        .iter()
        .enumerate()
        .map(|(k, &t)| (t, k))
        .collect();
    let mut raw: Vec<(usize, (u32, i64), Obs)> = Vec::new();
    for r in &log.reads {
        let Some(&t) = cand_of.get(&(r.tag.0 as usize)) else {
            continue;
        };
        let (Some(ph), None) = (r.phase_rad, r.antenna_in_world) else {
            continue;
        };
        let Some(&port) = port_index.get(&r.antenna) else {
            continue;
        };
        let tt = r.time_s + device.reader.time_offset_s;
        if !(ph.is_finite() && tt >= span0 + margin && tt <= span1 - margin) {
            continue;
        }
        let f = r.frequency_hz.unwrap_or(device.reader.frequency_hz);
        if !(f.is_finite() && f > 0.0) {
            continue;
        }
        let ant = &device.antennas[port];
        let device_from_antenna = match (r.pan_rad, r.tilt_rad) {
            (None, None) => ant.device_from_antenna,
            (p, q) => ant.device_from_antenna_at(p.unwrap_or(0.0), q.unwrap_or(0.0)),
        };
        raw.push((
            t,
            (r.antenna, (f / 1e3).round() as i64),
            Obs::new(
                t,
                0,
                port,
                r.time_s,
                (ph * scale).rem_euclid(TAU),
                device_from_antenna,
            ),
        ));
    }
    let mut ch_index: BTreeMap<(u32, i64), usize> = raw.iter().map(|(_, c, _)| (*c, 0)).collect();
    for (i, v) in ch_index.values_mut().enumerate() {
        *v = i;
    }
    let ch_keys: Vec<(u32, i64)> = ch_index.keys().copied().collect();
    let k: Vec<f64> = ch_keys
        .iter()
        .map(|(_, khz)| scale * 4.0 * PI / wavelength_m(*khz as f64 * 1e3))
        .collect();
    let obs_all: Vec<Obs> = raw
        .into_iter()
        .map(|(_, c, mut o)| {
            o.ch = ch_index[&c];
            o
        })
        .collect();
    // Start offsets: the table where it has the channel, else fitted below.
    let mut c0: Vec<Option<f64>> = ch_keys
        .iter()
        .map(|(port, khz)| {
            start
                .offsets
                .iter()
                .find(|o| o.port == *port && o.khz() == *khz)
                .map(|o| o.offset_rad * scale)
        })
        .collect();
    let n_ports = device.antennas.len();
    let tag_pos0: Vec<Vector3<f64>> = candidates
        .iter()
        .map(|&t| start.tags[t].position.unwrap_or_else(Vector3::zeros))
        .collect();
    let mut p = Problem {
        obs: obs_all,
        by_tag: Vec::new(),
        trajectory,
        smooth: Smooth::new(&smooth_trajectory(trajectory, cfg.clock_smoothing_s)),
        time_offset_s: device.reader.time_offset_s,
        sign,
        k: k.clone(),
        n_ports,
        knot_t0: 0.0,
        knot_dt: 1.0,
        n_knots: 0,
        sigma2: 1.0,
        tag_scale: Vec::new(),
    };
    p.place_reads();
    let state0 = State {
        lever: vec![Vector3::zeros(); n_ports],
        clock_s: 0.0,
        offsets: vec![0.0; k.len()],
        knots: Vec::new(),
        tags: tag_pos0.clone(),
        consts: vec![0.0; candidates.len()],
    };
    // The tag constants and the channel offsets the table lacks, fitted
    // to the start positions; then each tag polished with them held
    // (entry.rs), and the constants and offsets fitted again.
    let ant: Vec<Vector3<f64>> = p
        .obs
        .iter()
        .map(|o| p.antenna_position(&state0, o))
        .collect();
    let mut tag_x = tag_pos0.clone();
    let mut left = entry::left_phase(&p, &ant, &tag_x);
    let n_cand = candidates.len();
    let mut consts = vec![0.0; n_cand];
    let no_table = c0.iter().all(Option::is_none);
    let free: Vec<bool> = c0.iter().map(|c| c.is_none() || no_table).collect();
    if no_table {
        // Start from the per-channel means of the tag with the most reads
        // (its constant at zero).
        let mut n = vec![0usize; n_cand];
        for o in &p.obs {
            n[o.tag] += 1;
        }
        if let Some(best) = (0..n_cand).max_by_key(|&t| (n[t], std::cmp::Reverse(t))) {
            let mut acc = vec![(0.0f64, 0.0f64); k.len()];
            for (o, l) in p.obs.iter().zip(&left) {
                if o.tag == best {
                    acc[o.ch].0 += l.cos();
                    acc[o.ch].1 += l.sin();
                }
            }
            for (c, (re, im)) in c0.iter_mut().zip(&acc) {
                if re.hypot(*im) > 0.0 {
                    *c = Some(im.atan2(*re));
                }
            }
        }
    }
    entry::fit_constants(&p, &left, &mut c0, &free, &mut consts, 200);
    if cfg.polish_iterations > 0 {
        let mut reads_of = vec![Vec::new(); n_cand];
        for (i, o) in p.obs.iter().enumerate() {
            reads_of[o.tag].push(i);
        }
        let c: Vec<f64> = c0.iter().map(|c| c.unwrap_or(0.0)).collect();
        entry::polish_tags(
            &p,
            &reads_of,
            &ant,
            &c,
            &mut tag_x,
            &mut consts,
            cfg.polish_iterations,
        );
        left = entry::left_phase(&p, &ant, &tag_x);
        entry::fit_constants(&p, &left, &mut c0, &free, &mut consts, 200);
    }
    let c0: Vec<f64> = c0.iter().map(|c| c.unwrap_or(0.0)).collect();
    // Coherence per tag at the start; keep the coherent ones.
    let coherence_of = |res: &[(usize, f64)], n: usize| -> Vec<(f64, f64, usize)> {
        let mut acc = vec![(0.0f64, 0.0f64, 0.0f64, 0usize); n];
        for &(t, r) in res {
            acc[t].0 += r.cos();
            acc[t].1 += r.sin();
            acc[t].2 += r * r;
            acc[t].3 += 1;
        }
        acc.iter()
            .map(|(re, im, ss, m)| {
                let m1 = (*m).max(1) as f64;
                (re.hypot(*im) / m1, (ss / m1).sqrt(), *m)
            })
            .collect()
    };
    let res0: Vec<(usize, f64)> = p
        .obs
        .iter()
        .zip(&left)
        .map(|(o, l)| (o.tag, wrap(l - c0[o.ch] - consts[o.tag])))
        .collect();
    let coh0 = coherence_of(&res0, n_cand);
    // Tags sar flagged (comparable peaks, low coherence) enter only as
    // coherent as the unflagged ones are typically.
    let soft: Vec<bool> = candidates
        .iter()
        .map(|&t| start.tags[t].is_flagged())
        .collect();
    let typical = {
        let mut v: Vec<f64> = coh0
            .iter()
            .zip(&soft)
            .filter(|(_, s)| !**s)
            .map(|(c, _)| c.0)
            .collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(1.0)
    };
    let keep: Vec<bool> = coh0
        .iter()
        .zip(&soft)
        .map(|((c, _, m), s)| {
            let need = if *s {
                cfg.min_coherence.max(cfg.flagged_coherence_ratio * typical)
            } else {
                cfg.min_coherence
            };
            *c >= need && *m >= cfg.min_reads
        })
        .collect();
    let kept: Vec<usize> = (0..n_cand).filter(|&t| keep[t]).collect();
    if kept.len() < cfg.min_tags.max(1) {
        return Err(RefineError::TooFewTags {
            usable: kept.len(),
            needed: cfg.min_tags.max(1),
        });
    }
    let new_index: BTreeMap<usize, usize> = kept.iter().enumerate().map(|(i, &t)| (t, i)).collect();
    // Each kept tag's residuals at the start in time order: their
    // autocorrelation says how many independent looks its reads are.
    let mut seq: Vec<Vec<(f64, f64)>> = vec![Vec::new(); kept.len()];
    for (o, (t, r)) in p.obs.iter().zip(&res0) {
        if let Some(&i) = new_index.get(t) {
            seq[i].push((o.time_s, *r));
        }
    }
    let tag_scale: Vec<f64> = seq
        .iter_mut()
        .map(|v| {
            if cfg.correlated_reads {
                v.sort_by(|a, b| a.0.total_cmp(&b.0));
                let r: Vec<f64> = v.iter().map(|x| x.1).collect();
                1.0 / variance_inflation(&r)
            } else {
                1.0
            }
        })
        .collect();
    let mut res_kept = Vec::new();
    p.obs.retain_mut(|o| match new_index.get(&o.tag) {
        Some(&i) => {
            o.tag = i;
            true
        }
        None => false,
    });
    for (t, r) in &res0 {
        if keep[*t] {
            res_kept.push(r * r);
        }
    }
    res_kept.sort_by(f64::total_cmp);
    // Robust variance: the median of r² over its value for a Gaussian.
    let sigma2 = (res_kept[res_kept.len() / 2] / 0.4549).clamp(1e-2, 4.0);
    let n_tags = kept.len();
    let mut by_tag = vec![Vec::new(); n_tags];
    for (i, o) in p.obs.iter().enumerate() {
        by_tag[o.tag].push(i);
    }
    // Knots over the reads' span (trajectory clock).
    let solve_traj = cfg.solves(Block::Trajectory);
    let (rt0, rt1) = p
        .obs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), o| {
            let t = o.time_s + device.reader.time_offset_s;
            (a.min(t), b.max(t))
        });
    let dt_knot = cfg.knot_spacing_s.max(1e-3);
    let knot_t0 = rt0 - margin;
    let n_knots = if solve_traj {
        ((rt1 + margin - knot_t0) / dt_knot).ceil() as usize + 1
    } else {
        0
    };
    p.by_tag = by_tag;
    p.knot_t0 = knot_t0;
    p.knot_dt = dt_knot;
    p.n_knots = n_knots;
    p.sigma2 = sigma2;
    p.tag_scale = tag_scale;
    let p = p;
    let s = State {
        lever: vec![Vector3::zeros(); n_ports],
        clock_s: 0.0,
        offsets: c0.clone(),
        knots: vec![Vector3::zeros(); n_knots],
        tags: kept.iter().map(|&t| tag_x[t]).collect(),
        consts: kept.iter().map(|&t| consts[t]).collect(),
    };
    // Priors.
    let ng = p.n_globals();
    let pin = 1e12;
    let mut diag = vec![0.0; ng];
    let mut mean = vec![0.0; ng];
    let (w_lever, w_clock) = (
        if cfg.solves(Block::LeverArm) {
            cfg.lever_sigma_m.powi(-2)
        } else {
            pin
        },
        if cfg.solves(Block::Clock) {
            cfg.clock_sigma_s.powi(-2)
        } else {
            pin
        },
    );
    for j in 0..n_ports {
        for a in 0..3 {
            diag[p.i_lever(j) + a] = w_lever;
        }
    }
    diag[p.i_clock()] = w_clock;
    for f in 0..p.k.len() {
        diag[p.i_offset(f)] = if cfg.solves(Block::Offsets) {
            (cfg.offset_sigma_rad * scale).powi(-2)
        } else {
            pin
        };
        mean[p.i_offset(f)] = c0[f];
    }
    if n_knots > 0 {
        for a in 0..3 {
            diag[p.i_knot(0) + a] = cfg.start_sigma_m.max(1e-6).powi(-2);
        }
    }
    let random_walk = if n_knots > 1 {
        (cfg.drift_m_per_sqrt_s.max(1e-9).powi(2) * dt_knot).recip()
    } else {
        0.0
    };
    let tag_mean = s.tags.clone();
    let tag_weight = if cfg.solves(Block::Tags) {
        cfg.tag_sigma_m.max(1e-6).powi(-2)
    } else {
        pin
    };
    let mut pri = Priors {
        diag,
        mean,
        random_walk,
        pins: Vec::new(),
        tag_weight,
        tag_mean,
    };
    // Observability of the rig: data information with the other globals
    // marginalized (their priors kept), clock in metres.
    let mut notes: Vec<Note> = Block::ALL
        .into_iter()
        .filter(|b| !cfg.solves(*b))
        .map(|block| Note::NotSolved { block })
        .collect();
    let (pins, unobserved) = observability::unobservable(&p, &s, &pri, cfg, device)?;
    pri.pins = pins;
    notes.extend(unobserved);
    // Levenberg-Marquardt.
    let (s, round) = solve::minimize(&p, s, &pri, cfg);
    if !round.stop.converged() {
        notes.push(Note::NotConverged {
            iterations: round.iterations,
        });
    }
    let (cost0, cost, iterations) = (round.cost[0], round.cost[1], round.iterations);
    let round_report = round;
    let lin = linearize(&p, &s, &pri);
    let red = lin.reduce(0.0);
    let (cov, tag_sigma) = red
        .covariances()
        .ok_or(RefineError::Singular("covariance"))?;
    let sd = |i: usize| cov[(i, i)].max(0.0).sqrt();
    // Outputs: the device.
    let mut dev = device.clone();
    let mut lever_arms = Vec::new();
    for (j, ant) in dev.antennas.iter_mut().enumerate() {
        let before = ant.device_from_antenna.translation.vector;
        let after = before + s.lever[j];
        ant.device_from_antenna.translation.vector = after;
        let i = p.i_lever(j);
        let solved = cfg.solves(Block::LeverArm);
        lever_arms.push(LeverArm {
            port: ant.port,
            translation_m: Estimate {
                before: before.into(),
                sigma_before: solved.then_some([cfg.lever_sigma_m; 3]),
                after: after.into(),
                sigma_after: solved.then(|| [sd(i), sd(i + 1), sd(i + 2)]),
            },
        });
    }
    dev.reader.time_offset_s = device.reader.time_offset_s + s.clock_s;
    let clock_solved = cfg.solves(Block::Clock);
    let time_offset_s = Estimate {
        before: device.reader.time_offset_s,
        sigma_before: clock_solved.then_some(cfg.clock_sigma_s),
        after: dev.reader.time_offset_s,
        sigma_after: clock_solved.then(|| sd(p.i_clock())),
    };
    // Offsets in reader units, circular mean at zero.
    let gauge = |c: &[f64]| {
        let (re, im) = c
            .iter()
            .fold((0.0, 0.0), |(a, b), v| (a + v.cos(), b + v.sin()));
        if re.hypot(im) > 0.0 {
            im.atan2(re)
        } else {
            0.0
        }
    };
    let (g0, g1) = (gauge(&c0), gauge(&s.offsets));
    let mut table = Vec::new();
    let mut phase_offsets = Vec::new();
    for (f, (port, khz)) in ch_keys.iter().enumerate() {
        let before = (wrap(c0[f] - g0) / scale).rem_euclid(period);
        let after = (wrap(s.offsets[f] - g1) / scale).rem_euclid(period);
        let sigma_before = start
            .offsets
            .iter()
            .find(|o| o.port == *port && o.khz() == *khz)
            .and_then(|o| o.sigma_rad);
        let sigma_after = cfg
            .solves(Block::Offsets)
            .then(|| sd(p.i_offset(f)) / scale);
        table.push(PhaseOffset {
            port: *port,
            frequency_hz: *khz as f64 * 1e3,
            offset_rad: after,
            sigma_rad: sigma_after.or(sigma_before),
        });
        phase_offsets.push(ChannelOffset {
            port: *port,
            frequency_hz: *khz as f64 * 1e3,
            offset_rad: Estimate {
                before,
                sigma_before,
                after,
                sigma_after,
            },
        });
    }
    dev.reader.phase_offsets = table;
    // The trajectory.
    let poses: Vec<_> = trajectory
        .times_s()
        .iter()
        .zip(trajectory.poses())
        .map(|(&t, pose)| {
            let mut q = *pose;
            q.translation.vector += p.correction(&s, t);
            q
        })
        .collect();
    let traj = Trajectory::new(trajectory.times_s().to_vec(), poses)
        .map_err(|e| RefineError::Setup(e.to_string()))?;
    let knot_times: Vec<f64> = (0..n_knots).map(|k| knot_t0 + k as f64 * dt_knot).collect();
    let mags: Vec<f64> = s.knots.iter().map(|q| q.norm()).collect();
    let trajectory_correction = Correction {
        time_s: knot_times,
        offset_m: s.knots.iter().map(|q| (*q).into()).collect(),
        sigma_m: (0..n_knots)
            .map(|k| {
                let i = p.i_knot(k);
                [sd(i), sd(i + 1), sd(i + 2)]
            })
            .collect(),
        rms_m: (mags.iter().map(|m| m * m).sum::<f64>() / mags.len().max(1) as f64).sqrt(),
        max_m: mags.iter().copied().fold(0.0, f64::max),
    };
    // Tags: residuals after, rows.
    let res1: Vec<(usize, f64)> = p.obs.iter().map(|o| (o.tag, p.residual(&s, o))).collect();
    let coh1 = coherence_of(&res1, n_tags);
    let mut tag_reports = Vec::new();
    let mut rows = start.tags.clone();
    let mut in_ba = vec![false; rows.len()];
    for (i, &c) in kept.iter().enumerate() {
        let id = candidates[c];
        in_ba[id] = true;
        let row0 = &start.tags[id];
        let sig = tag_sigma[i];
        tag_reports.push(TagReport {
            epc: row0.epc.to_string(),
            n_reads: coh1[i].2,
            position_m: Estimate {
                before: tag_pos0[c].into(),
                sigma_before: row0.sigma.map(Into::into),
                after: s.tags[i].into(),
                sigma_after: Some(sig.into()),
            },
            coherence: [coh0[c].0, coh1[i].0],
            residual_rms_rad: [coh0[c].1, coh1[i].1],
        });
        rows[id] = TagEstimate {
            epc: row0.epc.clone(),
            position: Some(s.tags[i]),
            sigma: Some(sig),
            n_reads: coh1[i].2,
            method: "refine".into(),
            flags: Vec::new(),
        };
    }
    let left_out = in_ba.iter().filter(|b| !**b).count();
    if left_out > 0 {
        notes.push(Note::TagsLeftOut { count: left_out });
        let alignment = align_reads(log, Some(&traj), &dev, &AlignOptions::default());
        let out: std::collections::HashSet<&tagtwin_core::Epc> = log
            .epcs
            .iter()
            .zip(&in_ba)
            .filter(|(_, b)| !**b)
            .map(|(e, _)| e)
            .collect();
        let scan =
            ScanEvidence::new(log, Some(&traj), &dev, &alignment).with_tags(|e| out.contains(e));
        // As `localize --method auto` with the refined rig, trajectory and
        // table: sar searched inside each tag's RSSI-centroid box (these
        // are the tags whose hologram was not coherent enough to enter, so
        // mostly the ambiguous ones), the centroid where sar fails.
        let pc = PipelineConfig {
            method: Method::Auto,
            region: cfg.region,
            sar: cfg.sar.clone(),
            phase_offsets: PhaseOffsetSource::Table(dev.reader.phase_offsets.clone()),
            fallback: Fallback::Centroid,
            ..PipelineConfig::default()
        };
        let model = AnalyticModel::from_device(&dev);
        let redo = pipeline::run(&scan, &model, &pc, &NoProgress);
        for row in redo.rows {
            if let Some(r) = log
                .id_of(&row.epc)
                .and_then(|id| rows.get_mut(id.0 as usize))
            {
                *r = row;
            }
        }
    }
    let median = |v: Vec<f64>| {
        let mut v = v;
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let report = RefineReport {
        solved: Block::ALL.into_iter().filter(|b| cfg.solves(*b)).collect(),
        lever_arms,
        time_offset_s,
        phase_offsets,
        trajectory_correction,
        median_coherence: [
            median(kept.iter().map(|&c| coh0[c].0).collect()),
            median(coh1.iter().map(|c| c.0).collect()),
        ],
        tags: tag_reports,
        phase_sigma_rad: sigma2.sqrt(),
        cost: [cost0, cost],
        iterations,
        rounds: vec![round_report],
        n_reads: p.obs.len(),
        n_globals: ng,
        notes,
    };
    Ok(Refined {
        device: dev,
        trajectory: traj,
        tags: rows,
        report,
    })
}
