//! [`calibrate`]: a calibration recording (reads, trajectory, truth) into
//! trials per grid cell and power level, then one fitted level each.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point3};
use tagtwin_core::align::bridge_static_gaps;
use tagtwin_core::{AlignOptions, Device, ReadLog, Trajectory, TruthTag};

use super::fit::{LevelAcc, fit_level};
use super::model::{EmpiricalModel, level_key, polar, rssi_features};
use super::{FORMAT_VERSION, WINDOW_SLACK_S};
use crate::rounds::{RoundSource, round_table};

/// Settings of [`calibrate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationOptions {
    /// Grid cell edge, metres (the paper's 10 cm).
    pub cell_m: f64,
    /// κ: weight of the parametric prior in pseudo-trials.
    pub prior_strength: f64,
    /// Standard deviation of the pooling kernel, in cells (0 = none).
    pub smoothing_sigma_cells: f64,
    /// How inventory rounds are found.
    pub round_source: RoundSource,
    /// Rounds in a trajectory gap longer than this (s) have no pose, unless
    /// the reader stood still across it (see
    /// [`CalibrationStats::bridged_static_gaps`]).
    pub max_gap_s: f64,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            cell_m: 0.1,
            prior_strength: 4.0,
            smoothing_sigma_cells: 1.0,
            round_source: RoundSource::default(),
            max_gap_s: 1.0,
        }
    }
}

impl CalibrationOptions {
    /// Check every field; the message names the field and its valid range.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.cell_m.is_finite() && self.cell_m > 0.0) {
            return Err(format!("cell_m must be > 0 m, got {}", self.cell_m));
        }
        if !(self.prior_strength.is_finite() && self.prior_strength > 0.0) {
            return Err(format!(
                "prior_strength must be > 0 pseudo-trials, got {}",
                self.prior_strength
            ));
        }
        if !(self.smoothing_sigma_cells.is_finite() && self.smoothing_sigma_cells >= 0.0) {
            return Err(format!(
                "smoothing_sigma_cells must be >= 0, got {}",
                self.smoothing_sigma_cells
            ));
        }
        if !(self.max_gap_s.is_finite() && self.max_gap_s > 0.0) {
            return Err(format!("max_gap_s must be > 0 s, got {}", self.max_gap_s));
        }
        let w = match self.round_source {
            RoundSource::Column { fallback_round_s } => fallback_round_s,
            RoundSource::TimeBins(w) => w,
        };
        if !(w.is_finite() && w > 0.0) {
            return Err(format!("the round time-bin width must be > 0 s, got {w}"));
        }
        Ok(())
    }
}

/// Why a calibration could not be computed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CalibrationError {
    /// An option is out of range.
    #[error("invalid calibration option: {0}")]
    BadOptions(String),
    /// The truth lists no tag.
    #[error(
        "the truth file lists no tag; a calibration needs the position of every calibration tag"
    )]
    NoTruth,
    /// The log has no inventory round (no read).
    #[error("the log has no inventory round (no reads with a finite time)")]
    NoRounds,
    /// No round could be placed in the world.
    #[error(
        "none of the {rounds} rounds has a known antenna pose: pass a trajectory when the reads carry no antenna_x/y/z, check that it covers the log (same clock, [reader] time_offset_s) and that the device file lists the antenna ports the log uses"
    )]
    NoPlacedRounds {
        /// Rounds found.
        rounds: usize,
    },
    /// No placed round falls inside any truth tag's presence window.
    #[error(
        "no placed round falls inside the presence window of any of the {truth_tags} truth tags: check that present_from/present_to in the truth file use the read clock"
    )]
    NoTrials {
        /// Tags in the truth.
        truth_tags: usize,
    },
    /// Trials but not one success at a power level.
    #[error(
        "at {tx_power_dbm} dBm there are {trials} trials but no truth tag was ever read: check that the truth EPCs are the ones in the log"
    )]
    NoReads {
        /// The level.
        tx_power_dbm: f64,
        /// Its trials.
        trials: usize,
    },
    /// The trials span too many cells.
    #[error(
        "at {tx_power_dbm} dBm the trials span {dims:?} cells of {cell_m} m (more than {max}): check the truth positions against the trajectory, or use a larger cell"
    )]
    GridTooLarge {
        /// The level.
        tx_power_dbm: f64,
        /// Grid size.
        dims: [usize; 3],
        /// Cell edge.
        cell_m: f64,
        /// The limit.
        max: usize,
    },
}

/// What [`calibrate_with_stats`] saw, for the user to check the inputs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CalibrationStats {
    /// Inventory rounds found.
    pub rounds: usize,
    /// Rounds with a known antenna pose.
    pub rounds_placed: usize,
    /// Rounds came from time bins (the log has no round column, or bins
    /// were forced).
    pub from_time_bins: bool,
    /// Tags in the truth.
    pub truth_tags: usize,
    /// Truth tags with a presence window.
    pub truth_tags_with_window: usize,
    /// Truth tags whose EPC never appears in the log.
    pub truth_tags_not_in_log: usize,
    /// Truth tags with at least one trial.
    pub truth_tags_with_trials: usize,
    /// Reads of truth tags in placed rounds outside their presence window
    /// (should be 0: a larger number means the windows are wrong).
    pub reads_outside_windows: usize,
    /// Non-read trials synthesized for presence windows reaching before the
    /// first or after the last round of the log (see [`calibrate_with_stats`]).
    pub synthesized_trials: u64,
    /// Median over read truth tags of (last read − first read) / log span:
    /// near 1 when every tag was present throughout, small when tags were
    /// placed one after another.
    pub median_read_span_fraction: Option<f64>,
    /// Trajectory gaps longer than `max_gap_s` whose end poses agree (the
    /// reader stood still, [`AlignOptions::static_position_m`] and
    /// `static_rotation_deg`), bridged with that pose so that the rounds
    /// inside them are placed.
    pub bridged_static_gaps: usize,
}

/// Consecutive placed rounds (time order) with the same antenna pose and
/// power: a static reader gives one run, so a tag present for a window
/// costs one step whatever its number of rounds.
struct Run {
    /// First and one-past-last position in time order.
    start: usize,
    end: usize,
    pose: Isometry3<f64>,
    tx: f64,
}

/// `acc += w · q`.
fn add_scaled(acc: &mut [f64; 3], q: &[f64; 3], w: f64) {
    for (a, v) in acc.iter_mut().zip(q) {
        *a += w * v;
    }
}

fn same_pose(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
    (a.translation.vector - b.translation.vector).norm() < 1e-9
        && a.rotation.angle_to(&b.rotation) < 1e-9
}

/// Learn the read-probability model from a calibration recording; see
/// [`calibrate_with_stats`].
pub fn calibrate(
    log: &ReadLog,
    trajectory: Option<&Trajectory>,
    device: &Device,
    truth: &[TruthTag],
    opts: &CalibrationOptions,
) -> Result<EmpiricalModel, CalibrationError> {
    calibrate_with_stats(log, trajectory, device, truth, opts).map(|x| x.0)
}

/// Learn the read-probability model from a calibration recording, and say
/// what was seen. For each truth tag and each round with a known antenna
/// pose inside its presence window: a trial at `p_A = T_WA⁻¹ · p_W`, a
/// success when the tag was read in that round. One level per transmit
/// power (0.5 dB bins). Rounds the log cannot show — before its first and
/// after its last read — are synthesized as non-reads where a presence
/// window reaches into them, at the log's mean round period with the pose
/// of the nearest placed round (right for the paper's fixed reader; an
/// approximation for a moving one). Trials are accumulated per grid cell as they are
/// counted, so memory grows with the cells, not the trials (a log whose
/// truth lacks presence windows has rounds × tags of them). The model's
/// `source` is empty: the caller names it.
pub fn calibrate_with_stats(
    log: &ReadLog,
    trajectory: Option<&Trajectory>,
    device: &Device,
    truth: &[TruthTag],
    opts: &CalibrationOptions,
) -> Result<(EmpiricalModel, CalibrationStats), CalibrationError> {
    opts.validate().map_err(CalibrationError::BadOptions)?;
    if truth.is_empty() {
        return Err(CalibrationError::NoTruth);
    }
    let align = AlignOptions {
        max_gap_s: opts.max_gap_s,
        ..AlignOptions::default()
    };
    // A reader standing still has poses far apart in time: those gaps are
    // filled with its pose (the round table tests only the time gap).
    let bridged = trajectory.and_then(|t| bridge_static_gaps(t, &align));
    let table = round_table(
        log,
        bridged.as_ref().map(|b| &b.0).or(trajectory),
        device,
        opts.round_source,
        &align,
    );
    let rounds = &table.rounds;
    if rounds.is_empty() {
        return Err(CalibrationError::NoRounds);
    }
    let mut stats = CalibrationStats {
        rounds: rounds.len(),
        rounds_placed: rounds
            .iter()
            .filter(|r| r.world_from_antenna.is_some())
            .count(),
        from_time_bins: table.from_time_bins,
        truth_tags: truth.len(),
        truth_tags_with_window: truth.iter().filter(|t| t.present_s.is_some()).count(),
        bridged_static_gaps: bridged.as_ref().map_or(0, |b| b.1),
        ..CalibrationStats::default()
    };
    if stats.rounds_placed == 0 {
        return Err(CalibrationError::NoPlacedRounds {
            rounds: rounds.len(),
        });
    }
    stats.median_read_span_fraction = read_span_fraction(log, truth);

    // Rounds in time order (for the presence windows), then runs.
    let mut by_time: Vec<usize> = (0..rounds.len()).collect();
    by_time.sort_by(|&a, &b| rounds[a].time_s.total_cmp(&rounds[b].time_s));
    let times: Vec<f64> = by_time.iter().map(|&i| rounds[i].time_s).collect();
    let mut time_pos = vec![0usize; rounds.len()];
    for (pos, &ri) in by_time.iter().enumerate() {
        time_pos[ri] = pos;
    }
    let mut runs: Vec<Run> = Vec::new();
    for (pos, &ri) in by_time.iter().enumerate() {
        let r = &rounds[ri];
        let Some(pose) = r.world_from_antenna.filter(|_| r.tx_power_dbm.is_finite()) else {
            continue;
        };
        if let Some(last) = runs.last_mut()
            && last.end == pos
            && same_pose(&last.pose, &pose)
            && (last.tx - r.tx_power_dbm).abs() < 1e-6
        {
            last.end = pos + 1;
            continue;
        }
        runs.push(Run {
            start: pos,
            end: pos + 1,
            pose,
            tx: r.tx_power_dbm,
        });
    }

    // Rounds before the first and after the last read of the log are not
    // in the table (nothing marks them). In a recording that places one tag
    // after another, the tags at its ends may never be read: their windows
    // reach past the known rounds, and those rounds are synthesized (at the
    // log's mean round period, with the pose and power of the nearest run)
    // so that they count as the non-reads they are.
    let period = if times.len() > 1 {
        (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64
    } else {
        0.0
    };
    // Only when some window overlaps the known rounds: windows that all
    // miss the log mean another clock, not a recording's unread ends.
    let known = runs
        .first()
        .zip(runs.last())
        .map(|(f, l)| (times[f.start], times[l.end - 1]));
    let synthesize = period > 0.0
        && known.is_some_and(|(t0, t1)| {
            truth
                .iter()
                .filter_map(|t| t.present_s)
                .any(|[a, b]| b >= t0 && a <= t1)
        });
    let cell = opts.cell_m;
    let mut levels: BTreeMap<i64, LevelAcc> = BTreeMap::new();
    let add_non_reads = |levels: &mut BTreeMap<i64, LevelAcc>, run: &Run, q: [f64; 3], n: u64| {
        let lv = levels.entry(level_key(run.tx)).or_default();
        lv.tx_sum += run.tx * n as f64;
        let c = lv
            .cells
            .entry(q.map(|v| (v / cell).floor() as i64))
            .or_default();
        c.n += n;
        add_scaled(&mut c.pos_sum, &q, n as f64);
    };
    for t in truth {
        // The tag's reads as (position in time order, RSSI), placed only.
        let mut reads: Vec<(usize, Option<f64>)> = match log.id_of(&t.epc) {
            Some(id) => table.reads_of_tag[id.0 as usize]
                .iter()
                .filter(|(ri, _)| {
                    let r = &rounds[*ri as usize];
                    r.world_from_antenna.is_some() && r.tx_power_dbm.is_finite()
                })
                .map(|(ri, v)| (time_pos[*ri as usize], *v))
                .collect(),
            None => {
                stats.truth_tags_not_in_log += 1;
                Vec::new()
            }
        };
        reads.sort_unstable_by_key(|x| x.0);
        // Windows are widened by 1 µs: readers time-stamp in microseconds.
        let window = t
            .present_s
            .map(|[a, b]| [a - WINDOW_SLACK_S, b + WINDOW_SLACK_S]);
        let (lo, hi) = match window {
            Some([a, b]) => (
                times.partition_point(|&x| x < a),
                times.partition_point(|&x| x <= b),
            ),
            None => (0, times.len()),
        };
        let p_w = Point3::from(t.position);
        let mut k_total = 0usize;
        let mut any = false;
        if let (Some([a, b]), Some(first_run), Some(last_run)) = (window, runs.first(), runs.last())
            && synthesize
        {
            let (t_first, t_last) = (times[first_run.start], times[last_run.end - 1]);
            let head = ((b.min(t_first) - a) / period - 0.5).round().max(0.0) as u64;
            let tail = ((b - a.max(t_last)) / period - 0.5).round().max(0.0) as u64;
            for (run, n) in [(first_run, head), (last_run, tail)] {
                if n > 0 {
                    let q = run.pose.inverse_transform_point(&p_w);
                    add_non_reads(&mut levels, run, [q.x, q.y, q.z], n);
                    stats.synthesized_trials += n;
                    any = true;
                }
            }
        }
        let first = runs.partition_point(|r| r.end <= lo);
        for run in runs[first..].iter().take_while(|r| r.start < hi) {
            let (a, b) = (run.start.max(lo), run.end.min(hi));
            if a >= b {
                continue;
            }
            let i0 = reads.partition_point(|x| x.0 < a);
            let i1 = reads.partition_point(|x| x.0 < b);
            let hits = &reads[i0..i1];
            let n = (b - a) as u64;
            let k = hits.len() as u64;
            k_total += hits.len();
            any = true;
            let q = run.pose.inverse_transform_point(&p_w);
            let q = [q.x, q.y, q.z];
            let lv = levels.entry(level_key(run.tx)).or_default();
            lv.tx_sum += run.tx * n as f64;
            let key = q.map(|v| (v / cell).floor() as i64);
            let c = lv.cells.entry(key).or_default();
            c.n += n;
            c.k += k;
            add_scaled(&mut c.pos_sum, &q, n as f64);
            let (d, cs) = polar(&q);
            let f = rssi_features(d, cs);
            for v in hits.iter().filter_map(|h| h.1).filter(|v| v.is_finite()) {
                c.rssi_n += 1;
                c.rssi_sum += v;
                add_scaled(&mut c.rssi_pos_sum, &q, 1.0);
                lv.ata += f * f.transpose();
                lv.atb += f * v;
                lv.btb += v * v;
                lv.m += 1;
            }
        }
        stats.truth_tags_with_trials += usize::from(any);
        stats.reads_outside_windows += reads.len().saturating_sub(k_total);
    }
    if levels.is_empty() {
        return Err(CalibrationError::NoTrials {
            truth_tags: truth.len(),
        });
    }
    let levels = levels
        .into_values()
        .map(|acc| fit_level(acc, opts))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((
        EmpiricalModel {
            version: FORMAT_VERSION,
            cell_m: opts.cell_m,
            source: String::new(),
            levels,
        },
        stats,
    ))
}

/// Median over read truth tags of their read time span over the log's.
fn read_span_fraction(log: &ReadLog, truth: &[TruthTag]) -> Option<f64> {
    let (t0, t1) = log.time_span()?;
    if t1 <= t0 {
        return None;
    }
    let mut span: Vec<Option<(f64, f64)>> = vec![None; log.epcs.len()];
    for r in &log.reads {
        let s = &mut span[r.tag.0 as usize];
        *s = Some(s.map_or((r.time_s, r.time_s), |(a, b)| {
            (a.min(r.time_s), b.max(r.time_s))
        }));
    }
    let mut f: Vec<f64> = truth
        .iter()
        .filter_map(|t| log.id_of(&t.epc))
        .filter_map(|id| span[id.0 as usize])
        .map(|(a, b)| (b - a) / (t1 - t0))
        .collect();
    if f.is_empty() {
        return None;
    }
    f.sort_by(f64::total_cmp);
    Some(f[f.len() / 2])
}
