//! The reader's phase offset per channel, estimated jointly over every tag
//! of a scan (`localize --phase-offsets estimate`, the default of `sar` and
//! `auto`).
//!
//! # Why
//!
//! A read's phase is `phi = s · 4π d / λ_f + c_f + a_t` (module doc of
//! [`super`]): `c_f` belongs to the reader and its cable on channel `f`
//! (port, carrier) and is shared by every tag of the scan, `a_t` is the
//! tag's own constant. Localizing each tag with an unknown `c_f` per channel
//! throws away every channel the tag was read on once: a store scan with 50
//! hopping channels and 25-40 reads per tag leaves almost nothing, and the
//! hologram is flat (every channel explains itself). With the `c_f` known,
//! the tag has one unknown offset and every read counts.
//!
//! # How
//!
//! Given tag positions `x_t`, the residuals `r_i = phi'_i − s k_f |x_t − p_i|`
//! are `c_f + a_t` plus noise: a phase synchronisation problem, solved by
//! coordinate ascent on `Σ cos(r_i − c_f − a_t)` (each step a circular
//! mean in closed form, so the objective never decreases). The positions
//! come from the tags whose phase is coherent:
//!
//! 1. **Bootstrap**: the [`OffsetConfig::bootstrap_tags`] tags with the most
//!    channels read at least twice (the only ones whose offset-per-channel
//!    hologram carries information) are localized with an offset per
//!    channel; those whose chance-corrected coherence at the fit is at
//!    least [`OffsetConfig::min_coherence`], whose peak is significant
//!    (no `PhaseNotSignificant` flag) and whose hologram has a single peak
//!    give the first table. Too few of them (a sparse scan whose best
//!    tags are few), and the next [`OffsetConfig::bootstrap_tags`] in the
//!    same order are tried, up to [`OffsetConfig::bootstrap_batches`]
//!    batches.
//! 2. **Rounds**: the bootstrap tags are localized again with the table (one
//!    offset per tag), the coherent ones kept, the table refitted;
//!    [`OffsetConfig::rounds`] times.
//!
//! With reference tags (tags at surveyed positions, [`OffsetConfig::reference`])
//! the first table comes from their residuals at those positions instead,
//! and they join every later fit: the bootstrap of a store scan, where no
//! tag has a channel read twice. Their positions must be in the
//! trajectory's frame to a fraction of a wavelength (a trajectory that
//! drifts centimetres from the surveyed frame leaves the table incoherent,
//! and the median coherence of the estimate says so).
//!
//! Offsets are defined up to one constant (it moves into every `a_t`); the
//! table is reported with the circular mean of its offsets at zero. Sigma
//! per channel: the circular standard deviation of its residuals,
//! `sqrt(−2 ln R̄)`, over the square root of the tags it rests on (a tag's
//! reads on one channel share its position error). A channel resting on
//! fewer than [`OffsetConfig::min_tags_per_channel`] tags stays unknown
//! (its own offset per tag, as before).

use std::collections::BTreeMap;
use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;
use rayon::prelude::*;
use tagtwin_core::{Epc, Flag, PhaseOffset, TagEstimate, wavelength_m};

use super::{PhaseSar, SarConfig, wrap};
use crate::{Localizer, ScanEvidence, TagEvidence};

/// Settings of the joint offset estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct OffsetConfig {
    /// Tags localized to fit the table (those with the most channels read
    /// at least twice).
    pub bootstrap_tags: usize,
    /// Fewest chance-corrected phase coherence (0..1) at its fit for a tag
    /// to join the fit.
    pub min_coherence: f64,
    /// Rounds of re-localizing with the table and refitting it.
    pub rounds: usize,
    /// Fewest tags a channel's offset must rest on to be reported.
    pub min_tags_per_channel: usize,
    /// Fewest coherent tags for a table at all.
    pub min_tags: usize,
    /// When the first [`OffsetConfig::bootstrap_tags`] give fewer than
    /// [`OffsetConfig::min_tags`] coherent tags (and no table came from
    /// reference tags), the next ones in the same order (those with a
    /// channel read twice) are tried, a batch of `bootstrap_tags` at a
    /// time, up to this many batches in all (1: no widening).
    pub bootstrap_batches: usize,
    /// Tags at surveyed positions (world frame), `localize
    /// --reference-tags`: the first table is fitted to their residuals at
    /// those positions, and they join every later fit there. The only
    /// bootstrap when no tag's phase localizes it without the table (a
    /// store scan with 50 hopping channels and tens of reads per tag).
    pub reference: Vec<(Epc, Vector3<f64>)>,
}

impl Default for OffsetConfig {
    fn default() -> Self {
        OffsetConfig {
            bootstrap_tags: 400,
            min_coherence: 0.5,
            // A second round changed no tag's error in the first three
            // decimals on retail-rack and shelf-markers (seeds 1 and 2,
            // both trajectories) or on the 1 M-read store (0.283 m, 80 %
            // inside 95 %), and costs a third of the bootstrap (6 s of 61).
            rounds: 1,
            min_tags_per_channel: 3,
            min_tags: 8,
            // The 1 M-read store: the best 200 tags give 7 coherent ones,
            // the best 400 give 15 (and a table from 133 after a round).
            bootstrap_batches: 4,
            reference: Vec::new(),
        }
    }
}

/// The outcome of [`estimate_phase_offsets`].
#[derive(Clone, Debug, PartialEq)]
pub struct OffsetEstimate {
    /// The table (channels resting on enough tags), sorted by port and
    /// carrier.
    pub offsets: Vec<PhaseOffset>,
    /// Channels with phase in the scan.
    pub channels: usize,
    /// Tags the last fit rests on.
    pub tags_used: usize,
    /// Tags localized to get there (every round).
    pub tags_tried: usize,
    /// Median chance-corrected coherence of the tags used, with the table.
    pub median_coherence: f64,
}

/// One channel's fit: `(offset, circular sd of its residuals, tags)`, scaled
/// phase; `None` for a channel no fitted tag was read on.
type ChannelFit = Option<(f64, f64, usize)>;

/// One read with phase of a tag, as the fit uses it.
#[derive(Clone)]
struct PhaseRead {
    /// Index into the scan's channel list.
    ch: usize,
    /// Phase scaled to a 2π period, rad.
    phase: f64,
    /// Antenna phase centre, world frame.
    pos: Vector3<f64>,
}

/// A scan's channels with phase: `(port, kHz)` and the scaled wavenumber.
struct Channels {
    keys: Vec<(u32, i64)>,
    k: Vec<f64>,
    index: BTreeMap<(u32, i64), usize>,
}

impl Channels {
    fn of(scan: &ScanEvidence<'_>, scale: f64) -> Channels {
        let mut index = BTreeMap::new();
        for i in 0..scan.n_tags() {
            for r in scan.reads_of(i) {
                if r.phase_rad.is_some() {
                    let f = r.frequency_hz.unwrap_or(scan.device.reader.frequency_hz);
                    if f.is_finite() && f > 0.0 {
                        index.insert((r.antenna, (f / 1e3).round() as i64), 0);
                    }
                }
            }
        }
        let keys: Vec<(u32, i64)> = index.keys().copied().collect();
        for (i, v) in index.values_mut().enumerate() {
            *v = i;
        }
        let k = keys
            .iter()
            .map(|(_, khz)| scale * 4.0 * PI / wavelength_m(*khz as f64 * 1e3))
            .collect();
        Channels { keys, k, index }
    }

    fn reads(&self, tag: &TagEvidence<'_>, scan: &ScanEvidence<'_>, scale: f64) -> Vec<PhaseRead> {
        tag.reads
            .iter()
            .filter_map(|(r, wa)| {
                let ph = r.phase_rad?;
                let f = r.frequency_hz.unwrap_or(scan.device.reader.frequency_hz);
                let ch = *self.index.get(&(r.antenna, (f / 1e3).round() as i64))?;
                ph.is_finite().then(|| PhaseRead {
                    ch,
                    phase: (ph * scale).rem_euclid(TAU),
                    pos: wa.translation.vector,
                })
            })
            .collect()
    }
}

/// Residuals `phi' − s k |x − p|` of a tag's reads at `x`.
fn residuals(reads: &[PhaseRead], ch: &Channels, s: f64, x: &Vector3<f64>) -> Vec<f64> {
    reads
        .iter()
        .map(|r| r.phase - s * ch.k[r.ch] * (x - r.pos).norm())
        .collect()
}

/// Chance-corrected coherence of residuals with offsets `c` (per channel;
/// `None`: one unknown offset per channel) and one tag constant maximised
/// out: `(R − R0)/(1 − R0)`, `R0` what random phases give.
fn coherence(reads: &[PhaseRead], res: &[f64], c: Option<&[Option<f64>]>) -> f64 {
    // Groups: the known channels together, each unknown one alone.
    let mut groups: BTreeMap<usize, (f64, f64, usize)> = BTreeMap::new();
    for (r, v) in reads.iter().zip(res) {
        let (key, v) = match c.and_then(|c| c[r.ch]) {
            Some(off) => (usize::MAX, v - off),
            None => (r.ch, *v),
        };
        let g = groups.entry(key).or_insert((0.0, 0.0, 0));
        g.0 += v.cos();
        g.1 += v.sin();
        g.2 += 1;
    }
    let n = reads.len().max(1) as f64;
    let (mut h, mut h0) = (0.0, 0.0);
    for (re, im, m) in groups.values() {
        h += re.hypot(*im);
        h0 += if *m <= 1 {
            1.0
        } else {
            (std::f64::consts::FRAC_PI_4 * *m as f64).sqrt()
        };
    }
    super::chance_corrected(h / n, (h0 / n).min(1.0))
}

/// Coordinate ascent for the offsets `c_f` and the tag constants (module
/// doc): returns per channel `(offset, circular sd, tags)`, scaled phase.
fn fit(sets: &[(Vec<PhaseRead>, Vec<f64>)], n_ch: usize) -> Vec<ChannelFit> {
    let mut c = vec![0.0f64; n_ch];
    // Start from the tag with the most reads: its per-channel means.
    if let Some((reads, res)) = sets.iter().max_by_key(|(r, _)| r.len()) {
        let mut acc = vec![(0.0f64, 0.0f64); n_ch];
        for (r, v) in reads.iter().zip(res) {
            acc[r.ch].0 += v.cos();
            acc[r.ch].1 += v.sin();
        }
        for (f, (re, im)) in acc.iter().enumerate() {
            if re.hypot(*im) > 0.0 {
                c[f] = im.atan2(*re);
            }
        }
    }
    let mut a = vec![0.0f64; sets.len()];
    for _ in 0..200 {
        for (t, (reads, res)) in sets.iter().enumerate() {
            let (mut re, mut im) = (0.0, 0.0);
            for (r, v) in reads.iter().zip(res) {
                re += (v - c[r.ch]).cos();
                im += (v - c[r.ch]).sin();
            }
            a[t] = im.atan2(re);
        }
        let mut acc = vec![(0.0f64, 0.0f64); n_ch];
        for (t, (reads, res)) in sets.iter().enumerate() {
            for (r, v) in reads.iter().zip(res) {
                acc[r.ch].0 += (v - a[t]).cos();
                acc[r.ch].1 += (v - a[t]).sin();
            }
        }
        let mut moved: f64 = 0.0;
        for (f, (re, im)) in acc.iter().enumerate() {
            if re.hypot(*im) > 0.0 {
                let new = im.atan2(*re);
                moved = moved.max(wrap(new - c[f]).abs());
                c[f] = new;
            }
        }
        if moved < 1e-10 {
            break;
        }
    }
    // Per channel: resultant of the residuals and the tags behind it.
    let mut acc = vec![(0.0f64, 0.0f64, 0usize, 0usize); n_ch];
    for (t, (reads, res)) in sets.iter().enumerate() {
        let mut seen = vec![false; n_ch];
        for (r, v) in reads.iter().zip(res) {
            let e = wrap(v - a[t] - c[r.ch]);
            acc[r.ch].0 += e.cos();
            acc[r.ch].1 += e.sin();
            acc[r.ch].2 += 1;
            if !seen[r.ch] {
                seen[r.ch] = true;
                acc[r.ch].3 += 1;
            }
        }
    }
    acc.iter()
        .zip(&c)
        .map(|((re, im, n, tags), c)| {
            (*n > 0).then(|| {
                let rbar = (re.hypot(*im) / *n as f64).clamp(1e-12, 1.0);
                (*c, (-2.0 * rbar.ln()).sqrt(), *tags)
            })
        })
        .collect()
}

/// Estimate the reader's phase offset per channel from the scan's tags
/// (module doc). `sar` gives the localizer's settings (its own
/// `phase_offsets` are ignored). Errors say why no table could be made:
/// an `auto` phase sign, no phase, too few coherent tags.
pub fn estimate_phase_offsets(
    scan: &ScanEvidence<'_>,
    sar: &SarConfig,
    cfg: &OffsetConfig,
) -> Result<OffsetEstimate, String> {
    let device = scan.device;
    let Some(s) = device.reader.phase_sign.factor() else {
        return Err(
            "phase_sign is \"auto\": give the sign in device.toml to estimate the channel offsets"
                .into(),
        );
    };
    let period = device.reader.phase_period_rad;
    if !(period.is_finite() && period > 0.0) {
        return Err(format!("phase period {period} rad is not positive"));
    }
    let scale = TAU / period;
    let ch = Channels::of(scan, scale);
    if ch.keys.is_empty() {
        return Err("no read carries phase".into());
    }
    // Bootstrap tags: the most channels read at least twice (counted on
    // the reads alone; every tag of the scan, whatever its selection, so
    // every EPC shard gets the same table).
    let mut order: Vec<(usize, usize)> = (0..scan.n_tags())
        .into_par_iter()
        .filter_map(|i| {
            let mut n = vec![0u32; ch.keys.len()];
            let mut total = 0;
            for r in scan.reads_of(i).filter(|r| r.phase_rad.is_some()) {
                let f = r.frequency_hz.unwrap_or(scan.device.reader.frequency_hz);
                if let Some(&c) = ch.index.get(&(r.antenna, (f / 1e3).round() as i64)) {
                    n[c] += 1;
                    total += 1;
                }
            }
            (total >= sar.min_reads).then(|| (n.iter().filter(|v| **v >= 2).count(), i))
        })
        .collect();
    order.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let batch = cfg.bootstrap_tags.max(1);
    // The first batch, then (widening) only tags with a channel read
    // twice: the others' offset-per-channel hologram is flat.
    let boot: Vec<usize> = order
        .iter()
        .enumerate()
        .take_while(|(k, (twice, _))| *k < batch || *twice > 0)
        .take(batch.saturating_mul(cfg.bootstrap_batches.max(1)))
        .map(|(_, (_, i))| *i)
        .collect();
    // Reference tags: their reads and residuals at the surveyed positions.
    let ids: BTreeMap<&Epc, usize> = scan.log.epcs.iter().zip(0..).collect();
    let mut refs: Vec<(Vec<PhaseRead>, Vec<f64>)> = Vec::new();
    for (epc, x) in &cfg.reference {
        let Some(&i) = ids.get(epc) else { continue };
        let r = ch.reads(&scan.tag(i), scan, scale);
        if !r.is_empty() {
            let res = residuals(&r, &ch, s, x);
            refs.push((r, res));
        }
    }
    if !cfg.reference.is_empty() && refs.is_empty() {
        return Err(format!(
            "none of the {} reference tags was read with phase",
            cfg.reference.len()
        ));
    }
    let boot: Vec<usize> = boot
        .into_iter()
        .filter(|i| !cfg.reference.iter().any(|(e, _)| *e == scan.log.epcs[*i]))
        .collect();
    let mut tags: Vec<TagEvidence<'_>> = Vec::new();
    let mut reads: Vec<Vec<PhaseRead>> = Vec::new();
    let widen = |tags: &mut Vec<_>, reads: &mut Vec<_>| {
        let (from, to) = (tags.len(), (tags.len() + batch).min(boot.len()));
        let new: Vec<TagEvidence<'_>> = boot[from..to].iter().map(|&i| scan.tag(i)).collect();
        reads.extend(
            new.par_iter()
                .map(|t| ch.reads(t, scan, scale))
                .collect::<Vec<_>>(),
        );
        tags.extend(new);
        to > from
    };
    widen(&mut tags, &mut reads);
    let mut table: Option<Vec<Option<f64>>> = None;
    let mut tried = 0;
    let mut last: Option<(Vec<ChannelFit>, usize, f64)> = None;
    if !refs.is_empty() {
        let fitted = fit(&refs, ch.keys.len());
        table = Some(
            fitted
                .iter()
                .map(|e| {
                    e.filter(|(_, _, tags)| *tags >= cfg.min_tags_per_channel)
                        .map(|(c, _, _)| c)
                })
                .collect(),
        );
        let kappa: Vec<f64> = refs
            .iter()
            .map(|(r, res)| coherence(r, res, table.as_deref()))
            .collect();
        let mut sorted = kappa.clone();
        sorted.sort_by(f64::total_cmp);
        last = Some((fitted, refs.len(), sorted[sorted.len() / 2]));
    }
    for _round in 0..=cfg.rounds {
        let offsets = table.as_ref().map(|t| to_offsets(t, &ch, scale, None));
        let loc = PhaseSar::new(SarConfig {
            phase_offsets: Some(offsets.unwrap_or_default()),
            ..sar.clone()
        });
        let mut used: Vec<(Vec<PhaseRead>, Vec<f64>)> = refs.clone();
        let mut kappas: Vec<f64> = refs
            .iter()
            .map(|(r, res)| coherence(r, res, table.as_deref()))
            .collect();
        let mut done = 0;
        loop {
            let rows: Vec<TagEstimate> = tags[done..]
                .par_iter()
                .map(|t| loc.localize(t, scan))
                .collect();
            tried += rows.len();
            for (row, i) in rows.iter().zip(done..) {
                let Some(x) = row.position else { continue };
                if row.flags.iter().any(|f| {
                    matches!(
                        f,
                        Flag::AmbiguousPeaks { .. }
                            | Flag::AmbiguousAperture
                            | Flag::PhaseNotSignificant { .. }
                            | Flag::LowCoherence { .. }
                    )
                }) {
                    continue;
                }
                let res = residuals(&reads[i], &ch, s, &x);
                let kappa = coherence(&reads[i], &res, table.as_deref());
                if kappa >= cfg.min_coherence {
                    kappas.push(kappa);
                    used.push((reads[i].clone(), res));
                }
            }
            done = tags.len();
            // Widen only the first table's search (no table yet).
            if table.is_some() || used.len() >= cfg.min_tags || !widen(&mut tags, &mut reads) {
                break;
            }
        }
        if used.len() < cfg.min_tags {
            if last.is_some() {
                break;
            }
            return Err(format!(
                "only {} of {} tags tried have coherent phase (need {}): too few to fit the channel offsets",
                used.len(),
                tags.len(),
                cfg.min_tags
            ));
        }
        let fitted = fit(&used, ch.keys.len());
        kappas.sort_by(f64::total_cmp);
        let median = kappas[kappas.len() / 2];
        table = Some(
            fitted
                .iter()
                .map(|e| {
                    e.filter(|(_, _, tags)| *tags >= cfg.min_tags_per_channel)
                        .map(|(c, _, _)| c)
                })
                .collect(),
        );
        last = Some((fitted, used.len(), median));
    }
    let Some((fitted, tags_used, median_coherence)) = last else {
        return Err("no round ran".into());
    };
    let known: Vec<Option<f64>> = fitted
        .iter()
        .map(|e| {
            e.filter(|(_, _, tags)| *tags >= cfg.min_tags_per_channel)
                .map(|(c, _, _)| c)
        })
        .collect();
    if known.iter().all(Option::is_none) {
        return Err(format!(
            "no channel rests on {} coherent tags",
            cfg.min_tags_per_channel
        ));
    }
    Ok(OffsetEstimate {
        offsets: to_offsets(&known, &ch, scale, Some(&fitted)),
        channels: ch.keys.len(),
        tags_used,
        tags_tried: tried,
        median_coherence,
    })
}

/// The table in the reader's units, with the circular mean of the offsets
/// at zero; sigmas from `fitted` (`(offset, circular sd, tags)`).
fn to_offsets(
    known: &[Option<f64>],
    ch: &Channels,
    scale: f64,
    fitted: Option<&[ChannelFit]>,
) -> Vec<PhaseOffset> {
    let (mut re, mut im) = (0.0, 0.0);
    for c in known.iter().flatten() {
        re += c.cos();
        im += c.sin();
    }
    let gauge = if re.hypot(im) > 0.0 {
        im.atan2(re)
    } else {
        0.0
    };
    let period = TAU / scale;
    known
        .iter()
        .enumerate()
        .filter_map(|(f, c)| {
            let c = (*c)?;
            let (port, khz) = ch.keys[f];
            let sigma_rad = fitted
                .and_then(|v| v[f])
                .map(|(_, sd, tags)| sd / (tags.max(1) as f64).sqrt() / scale);
            Some(PhaseOffset {
                port,
                frequency_hz: khz as f64 * 1e3,
                offset_rad: (wrap(c - gauge) / scale).rem_euclid(period),
                sigma_rad,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_offsets_from_known_positions() {
        // Three tags, five channels, residuals = c_f + a_t exactly.
        let c = [0.3, -1.2, 2.5, 0.0, 1.7];
        let a = [0.9, -2.0, 0.4];
        let sets: Vec<(Vec<PhaseRead>, Vec<f64>)> = a
            .iter()
            .map(|at| {
                let reads: Vec<PhaseRead> = (0..10)
                    .map(|i| PhaseRead {
                        ch: i % 5,
                        phase: 0.0,
                        pos: Vector3::zeros(),
                    })
                    .collect();
                let res = reads.iter().map(|r| c[r.ch] + at).collect();
                (reads, res)
            })
            .collect();
        let got = fit(&sets, 5);
        // Equal up to one constant.
        let shift = wrap(got[0].unwrap().0 - c[0]);
        for (g, want) in got.iter().zip(c) {
            let (v, sd, tags) = g.unwrap();
            assert!(wrap(v - want - shift).abs() < 1e-9, "{v} vs {want}");
            assert!(sd < 1e-5 && tags == 3);
        }
    }
}
