//! Inventory rounds: the trials that make reads *and non-reads* evidence.
//!
//! Every tag in the field is queried once per round, so a tag missing from
//! a round is a non-read. Rounds come from the reads' `round` column or,
//! when the log has none, from fixed time bins (`round_s`). With a `round`
//! column the ids are taken to be consecutive, as readers number them: a
//! round id between two seen ones in which nothing at all was read still
//! happened, and its time is interpolated from its neighbours' ids.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3};
use tagtwin_core::{AlignOptions, Device, ReadLog, Trajectory};

/// How rounds are found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RoundSource {
    /// The `round` column (falls back to time bins of this width, seconds,
    /// when the log has no round column).
    Column {
        /// Bin width for logs without a round column, seconds.
        fallback_round_s: f64,
    },
    /// Fixed time bins of this width, seconds, whatever the log carries.
    TimeBins(f64),
}

impl Default for RoundSource {
    fn default() -> Self {
        RoundSource::Column {
            fallback_round_s: 0.1,
        }
    }
}

/// One inventory round.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Round {
    /// Round time (mean time of its reads, or interpolated), read clock, s.
    pub time_s: f64,
    /// Transmit power, dBm.
    pub tx_power_dbm: f64,
    /// `T_WA` of the antenna that ran the round, when known.
    pub world_from_antenna: Option<Isometry3<f64>>,
    /// Whether any read of the log fell in this round (rounds interpolated
    /// between seen ids have none).
    pub seen: bool,
}

/// All rounds of a log and, per tag, the rounds in which it was read.
#[derive(Clone, Debug, Default)]
pub struct RoundTable {
    /// Rounds, in time order.
    pub rounds: Vec<Round>,
    /// Per tag (by `TagId`): `(round index, mean RSSI of its reads in that
    /// round)` for every round the tag was read in, ascending.
    pub reads_of_tag: Vec<Vec<(u32, Option<f64>)>>,
    /// Whether rounds came from time bins rather than the `round` column.
    pub from_time_bins: bool,
}

/// Largest gap of round ids that is filled by interpolation; a larger jump
/// means the reader was stopped (or the ids restarted), and the missing ids
/// are not taken to have happened.
pub const MAX_FILLED_ROUND_GAP: u64 = 100_000;

/// Build the rounds of `log` and place each in the world (trajectory, or
/// the mean per-read antenna position).
///
/// Linear in the reads, with two passes over the log and no per-read
/// allocation: each read's round id is found once, consecutive reads of
/// the same round share one lookup, and each tag's rounds are gathered by
/// a counting sort over tags (a tag's reads in a round are summed in log
/// order).
pub fn round_table(
    log: &ReadLog,
    trajectory: Option<&Trajectory>,
    device: &Device,
    source: RoundSource,
    align: &AlignOptions,
) -> RoundTable {
    let has_round = log.reads.iter().any(|r| r.round.is_some());
    let bins = match source {
        RoundSource::TimeBins(w) => Some(w),
        RoundSource::Column { fallback_round_s } if !has_round => Some(fallback_round_s),
        RoundSource::Column { .. } => None,
    };
    // Key each read to a round id.
    let t0 = log.time_span().map_or(0.0, |s| s.0);
    let key = |r: &tagtwin_core::Read| -> Option<u64> {
        match bins {
            Some(w) if w > 0.0 && r.time_s.is_finite() => {
                Some(((r.time_s - t0) / w).floor() as u64)
            }
            Some(_) => None,
            None => r.round,
        }
    };
    let keys: Vec<Option<u64>> = log.reads.iter().map(key).collect();
    struct Acc {
        t_sum: f64,
        n: usize,
        tx_sum: f64,
        /// `(port, reads)`: a round uses one or two ports.
        ports: Vec<(u32, usize)>,
        pos_sum: [f64; 3],
        n_pos: usize,
    }
    let mut slot_of: HashMap<u64, usize> = HashMap::new();
    let mut accs: Vec<(u64, Acc)> = Vec::new();
    let mut last: Option<(u64, usize)> = None;
    for (r, k) in log.reads.iter().zip(&keys) {
        let Some(id) = *k else { continue };
        if !r.time_s.is_finite() {
            continue;
        }
        let slot = match last {
            Some((l, slot)) if l == id => slot,
            _ => {
                let slot = *slot_of.entry(id).or_insert_with(|| {
                    accs.push((
                        id,
                        Acc {
                            t_sum: 0.0,
                            n: 0,
                            tx_sum: 0.0,
                            ports: Vec::new(),
                            pos_sum: [0.0; 3],
                            n_pos: 0,
                        },
                    ));
                    accs.len() - 1
                });
                last = Some((id, slot));
                slot
            }
        };
        let a = &mut accs[slot].1;
        a.t_sum += r.time_s;
        a.n += 1;
        a.tx_sum += r.tx_power_dbm.unwrap_or(device.reader.tx_power_dbm);
        match a.ports.iter_mut().find(|(p, _)| *p == r.antenna) {
            Some((_, n)) => *n += 1,
            None => a.ports.push((r.antenna, 1)),
        }
        if let Some(p) = r.antenna_in_world {
            for (sum, v) in a.pos_sum.iter_mut().zip(p) {
                *sum += v;
            }
            a.n_pos += 1;
        }
    }
    accs.sort_unstable_by_key(|(id, _)| *id);
    // Seen rounds with their summaries.
    struct Seen {
        id: u64,
        time_s: f64,
        tx: f64,
        port: u32,
        pos: Option<[f64; 3]>,
    }
    let seen: Vec<Seen> = accs
        .iter()
        .map(|(id, a)| {
            let port = a
                .ports
                .iter()
                .max_by_key(|(p, n)| (*n, std::cmp::Reverse(*p)))
                .map_or(1, |(p, _)| *p);
            let pos = (a.n_pos > 0).then(|| a.pos_sum.map(|s| s / a.n_pos as f64));
            let time_s = match bins {
                Some(w) => t0 + (*id as f64 + 0.5) * w,
                None => a.t_sum / a.n as f64,
            };
            Seen {
                id: *id,
                time_s,
                tx: a.tx_sum / a.n as f64,
                port,
                pos,
            }
        })
        .collect();
    drop(accs);
    drop(slot_of);
    // All rounds: seen ones plus the ids between them.
    let mut rounds = Vec::new();
    let mut index_of: HashMap<u64, u32> = HashMap::with_capacity(seen.len());
    let place = |time_s: f64, port: u32, pos: Option<[f64; 3]>| -> Option<Isometry3<f64>> {
        let ant = device.antenna(port)?;
        if let Some(p) = pos {
            return Some(Isometry3::from_parts(
                Translation3::new(p[0], p[1], p[2]),
                ant.device_from_antenna.rotation,
            ));
        }
        let traj = trajectory?;
        let t = time_s + device.reader.time_offset_s;
        let seg = traj.segment(t)?;
        // A gap across which the device moved places nothing; one whose
        // ends agree (the device stood still) is bridged, as align_reads does.
        if align.segment_kind(traj, seg) == tagtwin_core::align::SegmentKind::Gap {
            return None;
        }
        Some(traj.interpolate_in(seg, t) * ant.device_from_antenna)
    };
    for (i, s) in seen.iter().enumerate() {
        index_of.insert(s.id, rounds.len() as u32);
        rounds.push(Round {
            time_s: s.time_s,
            tx_power_dbm: s.tx,
            world_from_antenna: place(s.time_s, s.port, s.pos),
            seen: true,
        });
        if let Some(next) = seen.get(i + 1) {
            let gap = next.id - s.id;
            if gap > 1 && gap <= MAX_FILLED_ROUND_GAP && (bins.is_some() || s.pos.is_none()) {
                for k in 1..gap {
                    let f = k as f64 / gap as f64;
                    let t = s.time_s + f * (next.time_s - s.time_s);
                    rounds.push(Round {
                        time_s: t,
                        tx_power_dbm: s.tx,
                        world_from_antenna: place(t, s.port, None),
                        seen: false,
                    });
                }
            }
        }
    }
    // Each read's round index, then the reads grouped per tag (counting
    // sort), in log order within a tag.
    let n_tags = log.epcs.len();
    let mut last: Option<(u64, Option<u32>)> = None;
    let round_of: Vec<Option<u32>> = keys
        .iter()
        .map(|k| {
            let id = (*k)?;
            match last {
                Some((l, ri)) if l == id => ri,
                _ => {
                    let ri = index_of.get(&id).copied();
                    last = Some((id, ri));
                    ri
                }
            }
        })
        .collect();
    drop(keys);
    let mut start = vec![0usize; n_tags + 1];
    for (r, ri) in log.reads.iter().zip(&round_of) {
        if ri.is_some() && (r.tag.0 as usize) < n_tags {
            start[r.tag.0 as usize + 1] += 1;
        }
    }
    for t in 0..n_tags {
        start[t + 1] += start[t];
    }
    let mut next = start.clone();
    let mut flat: Vec<(u32, Option<f64>)> = vec![(0, None); start[n_tags]];
    for (r, ri) in log.reads.iter().zip(&round_of) {
        let (Some(ri), t) = (*ri, r.tag.0 as usize) else {
            continue;
        };
        if t < n_tags {
            flat[next[t]] = (ri, r.rssi_dbm);
            next[t] += 1;
        }
    }
    drop(round_of);
    let reads_of_tag: Vec<Vec<(u32, Option<f64>)>> = (0..n_tags)
        .map(|t| {
            let reads = &mut flat[start[t]..start[t + 1]];
            // Stable: a round's reads keep their log order (the order the
            // RSSI is summed in).
            reads.sort_by_key(|x| x.0);
            let mut out: Vec<(u32, Option<f64>)> = Vec::new();
            let mut i = 0;
            while i < reads.len() {
                let ri = reads[i].0;
                let (mut sum, mut n) = (0.0, 0usize);
                while i < reads.len() && reads[i].0 == ri {
                    if let Some(rssi) = reads[i].1 {
                        sum += rssi;
                        n += 1;
                    }
                    i += 1;
                }
                out.push((ri, (n > 0).then(|| sum / n as f64)));
            }
            out.shrink_to_fit();
            out
        })
        .collect();
    RoundTable {
        rounds,
        reads_of_tag,
        from_time_bins: bins.is_some(),
    }
}

#[cfg(test)]
mod reference {
    use std::collections::HashMap;

    use nalgebra::{Isometry3, Translation3};
    use tagtwin_core::{AlignOptions, Device, ReadLog, Trajectory};

    use super::*;

    /// The round table as it was built before the counting sort (hash maps
    /// per read): the reference the fast one must equal.
    pub(super) fn round_table_reference(
        log: &ReadLog,
        trajectory: Option<&Trajectory>,
        device: &Device,
        source: RoundSource,
        align: &AlignOptions,
    ) -> RoundTable {
        let has_round = log.reads.iter().any(|r| r.round.is_some());
        let bins = match source {
            RoundSource::TimeBins(w) => Some(w),
            RoundSource::Column { fallback_round_s } if !has_round => Some(fallback_round_s),
            RoundSource::Column { .. } => None,
        };
        // Key each read to a round id.
        let t0 = log.time_span().map_or(0.0, |s| s.0);
        let key = |r: &tagtwin_core::Read| -> Option<u64> {
            match bins {
                Some(w) if w > 0.0 && r.time_s.is_finite() => {
                    Some(((r.time_s - t0) / w).floor() as u64)
                }
                Some(_) => None,
                None => r.round,
            }
        };
        struct Acc {
            t_sum: f64,
            n: usize,
            tx_sum: f64,
            port_counts: HashMap<u32, usize>,
            pos_sum: [f64; 3],
            n_pos: usize,
        }
        let mut by_id: HashMap<u64, Acc> = HashMap::new();
        for r in &log.reads {
            let Some(id) = key(r) else { continue };
            if !r.time_s.is_finite() {
                continue;
            }
            let a = by_id.entry(id).or_insert(Acc {
                t_sum: 0.0,
                n: 0,
                tx_sum: 0.0,
                port_counts: HashMap::new(),
                pos_sum: [0.0; 3],
                n_pos: 0,
            });
            a.t_sum += r.time_s;
            a.n += 1;
            a.tx_sum += r.tx_power_dbm.unwrap_or(device.reader.tx_power_dbm);
            *a.port_counts.entry(r.antenna).or_default() += 1;
            if let Some(p) = r.antenna_in_world {
                for (sum, v) in a.pos_sum.iter_mut().zip(p) {
                    *sum += v;
                }
                a.n_pos += 1;
            }
        }
        let mut ids: Vec<u64> = by_id.keys().copied().collect();
        ids.sort_unstable();
        // Seen rounds with their summaries.
        struct Seen {
            id: u64,
            time_s: f64,
            tx: f64,
            port: u32,
            pos: Option<[f64; 3]>,
        }
        let seen: Vec<Seen> = ids
            .iter()
            .map(|id| {
                let a = &by_id[id];
                let port = a
                    .port_counts
                    .iter()
                    .max_by_key(|(p, n)| (**n, std::cmp::Reverse(**p)))
                    .map_or(1, |(p, _)| *p);
                let pos = (a.n_pos > 0).then(|| a.pos_sum.map(|s| s / a.n_pos as f64));
                let time_s = match bins {
                    Some(w) => t0 + (*id as f64 + 0.5) * w,
                    None => a.t_sum / a.n as f64,
                };
                Seen {
                    id: *id,
                    time_s,
                    tx: a.tx_sum / a.n as f64,
                    port,
                    pos,
                }
            })
            .collect();
        // All rounds: seen ones plus the ids between them.
        let mut rounds = Vec::new();
        let mut index_of: HashMap<u64, u32> = HashMap::new();
        let place = |time_s: f64, port: u32, pos: Option<[f64; 3]>| -> Option<Isometry3<f64>> {
            let ant = device.antenna(port)?;
            if let Some(p) = pos {
                return Some(Isometry3::from_parts(
                    Translation3::new(p[0], p[1], p[2]),
                    ant.device_from_antenna.rotation,
                ));
            }
            let traj = trajectory?;
            let t = time_s + device.reader.time_offset_s;
            let seg = traj.segment(t)?;
            // A gap across which the device moved places nothing; one whose
            // ends agree (the device stood still) is bridged, as align_reads does.
            if align.segment_kind(traj, seg) == tagtwin_core::align::SegmentKind::Gap {
                return None;
            }
            Some(traj.interpolate_in(seg, t) * ant.device_from_antenna)
        };
        for (i, s) in seen.iter().enumerate() {
            index_of.insert(s.id, rounds.len() as u32);
            rounds.push(Round {
                time_s: s.time_s,
                tx_power_dbm: s.tx,
                world_from_antenna: place(s.time_s, s.port, s.pos),
                seen: true,
            });
            if let Some(next) = seen.get(i + 1) {
                let gap = next.id - s.id;
                if gap > 1 && gap <= MAX_FILLED_ROUND_GAP && (bins.is_some() || s.pos.is_none()) {
                    for k in 1..gap {
                        let f = k as f64 / gap as f64;
                        let t = s.time_s + f * (next.time_s - s.time_s);
                        rounds.push(Round {
                            time_s: t,
                            tx_power_dbm: s.tx,
                            world_from_antenna: place(t, s.port, None),
                            seen: false,
                        });
                    }
                }
            }
        }
        let mut reads_of_tag: Vec<Vec<(u32, Option<f64>)>> = vec![Vec::new(); log.epcs.len()];
        let mut acc: HashMap<(u32, u32), (f64, usize)> = HashMap::new();
        for r in &log.reads {
            let Some(id) = key(r) else { continue };
            let Some(&ri) = index_of.get(&id) else {
                continue;
            };
            let e = acc.entry((r.tag.0, ri)).or_insert((0.0, 0));
            if let Some(rssi) = r.rssi_dbm {
                e.0 += rssi;
                e.1 += 1;
            }
        }
        for ((tag, ri), (sum, n)) in acc {
            reads_of_tag[tag as usize].push((ri, (n > 0).then(|| sum / n as f64)));
        }
        for v in &mut reads_of_tag {
            v.sort_unstable_by_key(|x| x.0);
        }
        RoundTable {
            rounds,
            reads_of_tag,
            from_time_bins: bins.is_some(),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use tagtwin_core::{Antenna, Device, Epc, Read, ReadLog, TagId, Trajectory};

    use super::*;

    /// A scrambled log: `n` reads over 40 tags, rounds with gaps, two ports
    /// (and an unknown one), some without RSSI or power, some with
    /// per-read antenna positions when `xyz`.
    fn log(n: usize, with_round: bool, xyz: bool) -> ReadLog {
        let mut log = ReadLog::new();
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        for i in 0..n {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let epc: Epc = format!("30{:04x}", x % 40).parse().unwrap();
            let mut r = Read::new(0.003 * i as f64 + 0.001 * (x % 7) as f64, TagId(0));
            r.antenna = [1, 2, 1, 3][(x >> 8) as usize % 4];
            r.rssi_dbm = (!x.is_multiple_of(5)).then(|| -60.0 + (x % 13) as f64 * 0.5);
            r.tx_power_dbm = (!x.is_multiple_of(3)).then_some(27.0 + (x % 2) as f64);
            if with_round {
                // Ids jump now and then: the rounds between are filled.
                r.round = Some(i as u64 / 17 + 3 * (i as u64 / 500));
            }
            if xyz && !x.is_multiple_of(4) {
                r.antenna_in_world = Some([i as f64 * 1e-3, 0.5, (x % 3) as f64]);
            }
            log.push(&epc, r);
        }
        log
    }

    fn device() -> Device {
        Device {
            antennas: [1, 2]
                .map(|port| Antenna {
                    port,
                    ..Antenna::default()
                })
                .to_vec(),
            ..Device::default()
        }
    }

    fn trajectory() -> Trajectory {
        let times: Vec<f64> = (0..200)
            .map(|i| i as f64 * 0.05)
            .filter(|t| !(3.0..3.6).contains(t))
            .collect();
        let poses = times
            .iter()
            .map(|t| {
                Isometry3::from_parts(
                    Translation3::new(t.cos(), t.sin(), 0.1),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), *t),
                )
            })
            .collect();
        Trajectory::new(times, poses).unwrap()
    }

    #[test]
    fn equals_the_hash_map_reference() {
        let traj = trajectory();
        let dev = device();
        let align = AlignOptions::default();
        for (with_round, xyz, source) in [
            (true, false, RoundSource::default()),
            (false, false, RoundSource::default()),
            (true, false, RoundSource::TimeBins(0.05)),
            (true, true, RoundSource::default()),
            (false, true, RoundSource::TimeBins(0.2)),
        ] {
            let log = log(3000, with_round, xyz);
            let a = round_table(&log, Some(&traj), &dev, source, &align);
            let b = reference::round_table_reference(&log, Some(&traj), &dev, source, &align);
            assert_eq!(a.rounds, b.rounds, "{with_round} {xyz} {source:?}");
            assert_eq!(
                a.reads_of_tag, b.reads_of_tag,
                "{with_round} {xyz} {source:?}"
            );
            assert_eq!(a.from_time_bins, b.from_time_bins);
            if with_round && !xyz && source == RoundSource::default() {
                assert!(a.rounds.iter().any(|r| !r.seen), "the jumps are filled");
            }
        }
        let empty = round_table(&ReadLog::new(), None, &dev, RoundSource::default(), &align);
        assert!(empty.rounds.is_empty() && empty.reads_of_tag.is_empty());
    }
}
