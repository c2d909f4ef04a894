//! Inspection of a reader log (and optionally its trajectory, device and
//! alignment): what the data holds and what looks wrong, before any
//! localization is attempted.

use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::{PI, TAU};

use serde::Serialize;
use tagtwin_core::{Alignment, Device, ReadLog, Trajectory};

use crate::eval::median;
use crate::text::{Table, num, pct, section};

/// Consecutive poses further apart than this (seconds) are reported as a
/// trajectory gap (the same default as `AlignOptions::max_gap_s`).
pub const GAP_THRESHOLD_S: f64 = 1.0;

/// The read-rate series has at most this many bins.
pub const MAX_RATE_BINS: usize = 200;

/// The largest phase (after shifting negative values) below which the
/// reader is taken to wrap phase to pi rather than 2·pi, radians.
pub const PI_PERIOD_MAX_PHASE_RAD: f64 = 3.2;

/// Minimum, median and maximum of a set of values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Spread {
    /// Number of values.
    pub count: usize,
    /// Smallest value.
    pub min: f64,
    /// Median (numpy's, see [`crate::median`]).
    pub median: f64,
    /// Largest value.
    pub max: f64,
}

impl Spread {
    /// The spread of `values`; `None` when empty or containing NaN.
    pub fn of(values: &[f64]) -> Option<Self> {
        Some(Spread {
            count: values.len(),
            median: median(values)?,
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}

/// Reads per second over time, in equal bins from the first read.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReadRate {
    /// Start of the first bin (the first read time, reader clock), seconds.
    pub start_s: f64,
    /// Bin width, seconds (1, 2 or 5 times a power of ten).
    pub bin_width_s: f64,
    /// Reads per second in each bin; the last bin may be partly empty
    /// time, so its rate reads low.
    pub rates_hz: Vec<f64>,
}

/// One antenna port's share of the reads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PortShare {
    /// Antenna port.
    pub port: u32,
    /// Reads on this port.
    pub n_reads: usize,
    /// Share of all reads.
    pub fraction: f64,
}

/// One carrier frequency's share of the reads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ChannelShare {
    /// Carrier frequency, Hz (reads within 0.5 Hz are one channel).
    pub frequency_hz: f64,
    /// Reads on this channel.
    pub n_reads: usize,
    /// Share of all reads (reads without a frequency included in the total).
    pub fraction: f64,
}

/// The phase period a reader wraps to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum PhasePeriod {
    /// Phase wrapped to `[0, pi)` (readers with pi ambiguity).
    Pi,
    /// Phase wrapped to `[0, 2·pi)`.
    TwoPi,
}

impl PhasePeriod {
    /// The period in radians.
    pub fn rad(self) -> f64 {
        match self {
            PhasePeriod::Pi => PI,
            PhasePeriod::TwoPi => TAU,
        }
    }
}

/// What the reported phases say about the reader's phase period.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PhaseSummary {
    /// Reads with a phase.
    pub n_reads: usize,
    /// Smallest phase seen, radians.
    pub min_rad: f64,
    /// Largest phase seen, radians.
    pub max_rad: f64,
    /// The period the phases suggest: pi when they all lie below
    /// [`PI_PERIOD_MAX_PHASE_RAD`] (measured from `min(0, min_rad)`), else
    /// 2·pi. Few reads can make a 2·pi reader look like a pi one.
    pub inferred: PhasePeriod,
    /// `phase_period_rad` of the device, when one was given.
    pub device_period_rad: Option<f64>,
    /// The device's period disagrees with the inferred one.
    pub mismatch: bool,
}

/// Inventory rounds in the log.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RoundsSummary {
    /// Reads carrying a round index.
    pub n_reads: usize,
    /// Distinct round indices.
    pub n_rounds: usize,
    /// Smallest round index.
    pub first: u64,
    /// Largest round index.
    pub last: u64,
}

/// A stretch of the trajectory without poses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Gap {
    /// Time of the pose before the gap (trajectory clock), seconds.
    pub start_s: f64,
    /// Time of the pose after the gap, seconds.
    pub end_s: f64,
}

impl Gap {
    /// Length of the gap, seconds.
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }
}

/// The trajectory and how the reads fall on it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrajectorySummary {
    /// Number of poses.
    pub n_poses: usize,
    /// First and last pose time, seconds; `None` for an empty trajectory.
    pub span_s: Option<(f64, f64)>,
    /// Poses per second over the span; `None` with fewer than two poses.
    pub pose_rate_hz: Option<f64>,
    /// Length of the translation path, metres.
    pub path_length_m: f64,
    /// Gaps longer than [`GAP_THRESHOLD_S`].
    pub gaps: Vec<Gap>,
    /// The offset added to read times to reach the trajectory clock
    /// (the device's `time_offset_s`, 0 without a device), seconds.
    pub time_offset_s: f64,
    /// Reads (with a finite time) outside the trajectory's span.
    pub reads_outside: usize,
    /// `reads_outside` as a share of the reads with a finite time.
    pub reads_outside_fraction: f64,
}

/// One reason reads were dropped by the alignment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DropReason {
    /// Why (e.g. "in a trajectory gap").
    pub reason: String,
    /// How many reads.
    pub count: usize,
}

/// The outcome of aligning reads to poses.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AlignmentSummary {
    /// Reads placed in the world.
    pub placed: usize,
    /// Reads dropped, all reasons.
    pub dropped_total: usize,
    /// Dropped reads by reason (non-zero reasons only).
    pub dropped: Vec<DropReason>,
}

/// The result of [`inspect`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Inspection {
    /// Number of reads.
    pub n_reads: usize,
    /// Number of distinct tags.
    pub n_tags: usize,
    /// Reads per tag; `None` without tags.
    pub reads_per_tag: Option<Spread>,
    /// Reads whose time is NaN or infinite (left out of all time figures).
    pub n_non_finite_times: usize,
    /// First and last read time (reader clock), seconds.
    pub time_span_s: Option<(f64, f64)>,
    /// Reads per second over the span; `None` when the span is zero.
    pub mean_read_rate_hz: Option<f64>,
    /// Read rate over time, for plotting.
    pub read_rate: Option<ReadRate>,
    /// Reads per antenna port, by port.
    pub antennas: Vec<PortShare>,
    /// Reads per carrier frequency, by frequency.
    pub channels: Vec<ChannelShare>,
    /// Reads without a frequency.
    pub n_reads_without_frequency: usize,
    /// Phase range and period; `None` when no read has a phase.
    pub phase: Option<PhaseSummary>,
    /// RSSI, dBm; `None` when no read has one.
    pub rssi_dbm: Option<Spread>,
    /// Distinct transmit powers, dBm, ascending.
    pub tx_powers_dbm: Vec<f64>,
    /// Inventory rounds; `None` when no read has a round index.
    pub rounds: Option<RoundsSummary>,
    /// The trajectory, when one was given.
    pub trajectory: Option<TrajectorySummary>,
    /// The alignment, when one was given.
    pub alignment: Option<AlignmentSummary>,
    /// Problems worth a look, one sentence each.
    pub warnings: Vec<String>,
}

/// A bin width of 1, 2 or 5 times a power of ten, so that `duration_s` fits
/// in at most `max_bins` bins. One second for a zero duration.
fn nice_bin_width(duration_s: f64, max_bins: usize) -> f64 {
    if duration_s.is_nan() || duration_s <= 0.0 {
        return 1.0;
    }
    let raw = duration_s / max_bins as f64;
    let base = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0, 20.0]
        .into_iter()
        .map(|m| m * base)
        .find(|w| *w >= raw)
        .unwrap_or(20.0 * base)
}

fn read_rate(times: &[f64], t0: f64, t1: f64) -> ReadRate {
    let width = nice_bin_width(t1 - t0, MAX_RATE_BINS);
    let n_bins = (((t1 - t0) / width).ceil() as usize).clamp(1, MAX_RATE_BINS);
    let mut counts = vec![0usize; n_bins];
    for t in times {
        let i = (((t - t0) / width).floor() as usize).min(n_bins - 1);
        counts[i] += 1;
    }
    ReadRate {
        start_s: t0,
        bin_width_s: width,
        rates_hz: counts.into_iter().map(|c| c as f64 / width).collect(),
    }
}

/// Describe `log`, and how it fits `trajectory`, `device` and `alignment`
/// when given.
///
/// Read times are shifted by the device's `time_offset_s` before they are
/// compared with the trajectory. The phase period is inferred from the
/// phases and compared with the device's `phase_period_rad`.
pub fn inspect(
    log: &ReadLog,
    trajectory: Option<&Trajectory>,
    device: Option<&Device>,
    alignment: Option<&Alignment>,
) -> Inspection {
    let mut warnings = Vec::new();
    let n_reads = log.reads.len();
    let share = |n: usize| {
        if n_reads > 0 {
            n as f64 / n_reads as f64
        } else {
            0.0
        }
    };
    if n_reads == 0 {
        warnings.push("the log has no reads".to_string());
    }

    let per_tag: Vec<f64> = log.reads_per_tag().into_iter().map(|n| n as f64).collect();

    let times: Vec<f64> = log
        .reads
        .iter()
        .map(|r| r.time_s)
        .filter(|t| t.is_finite())
        .collect();
    let n_non_finite_times = n_reads - times.len();
    if n_non_finite_times > 0 {
        warnings.push(format!("{n_non_finite_times} reads have a non-finite time"));
    }
    let time_span_s = (!times.is_empty()).then(|| {
        let lo = times.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = times.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    });
    let mean_read_rate_hz =
        time_span_s.and_then(|(a, b)| (b > a).then(|| times.len() as f64 / (b - a)));
    let read_rate = time_span_s.map(|(a, b)| read_rate(&times, a, b));

    // Antenna ports.
    let mut ports: BTreeMap<u32, usize> = BTreeMap::new();
    for r in &log.reads {
        *ports.entry(r.antenna).or_default() += 1;
    }
    let antennas: Vec<PortShare> = ports
        .iter()
        .map(|(&port, &n)| PortShare {
            port,
            n_reads: n,
            fraction: share(n),
        })
        .collect();
    if let Some(d) = device {
        for a in &antennas {
            if d.antenna(a.port).is_none() {
                warnings.push(format!(
                    "antenna port {} ({} reads) is not in the device file; its reads cannot be placed",
                    a.port, a.n_reads
                ));
            }
        }
    }

    // Channels, keyed by the frequency rounded to 1 Hz.
    let mut chans: BTreeMap<i64, (f64, usize)> = BTreeMap::new();
    let mut n_reads_without_frequency = 0;
    for r in &log.reads {
        match r.frequency_hz {
            Some(f) if f.is_finite() => {
                let e = chans.entry(f.round() as i64).or_insert((f, 0));
                e.1 += 1;
            }
            _ => n_reads_without_frequency += 1,
        }
    }
    let channels = chans
        .values()
        .map(|&(f, n)| ChannelShare {
            frequency_hz: f,
            n_reads: n,
            fraction: share(n),
        })
        .collect();

    // Phase.
    let phases: Vec<f64> = log
        .reads
        .iter()
        .filter_map(|r| r.phase_rad)
        .filter(|p| p.is_finite())
        .collect();
    let phase = (!phases.is_empty()).then(|| {
        let min_rad = phases.iter().copied().fold(f64::INFINITY, f64::min);
        let max_rad = phases.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let extent = max_rad - min_rad.min(0.0);
        let inferred = if extent < PI_PERIOD_MAX_PHASE_RAD {
            PhasePeriod::Pi
        } else {
            PhasePeriod::TwoPi
        };
        let device_period_rad = device.map(|d| d.reader.phase_period_rad);
        let mismatch = device_period_rad.is_some_and(|p| (p - inferred.rad()).abs() > 0.1);
        PhaseSummary {
            n_reads: phases.len(),
            min_rad,
            max_rad,
            inferred,
            device_period_rad,
            mismatch,
        }
    });
    if let Some(p) = &phase {
        if let (true, Some(dp)) = (p.mismatch, p.device_period_rad) {
            let (said, other) = match p.inferred {
                PhasePeriod::Pi => ("a pi period (pi ambiguity)", "3.14159"),
                PhasePeriod::TwoPi => ("a 2*pi period", "6.283185307"),
            };
            warnings.push(format!(
                "phases lie in [{:.3}, {:.3}] rad, which suggests {said}, but the device file says \
                 phase_period_rad = {dp:.6}; check the reader's phase setting (phase_period_rad = {other}?)",
                p.min_rad, p.max_rad
            ));
        }
        if p.min_rad < -1e-6 {
            warnings.push(format!(
                "some phases are negative (min {:.3} rad); phases are expected wrapped to [0, period)",
                p.min_rad
            ));
        }
        if let Some(dp) = p.device_period_rad
            && p.max_rad > dp + 1e-6
        {
            warnings.push(format!(
                "phases reach {:.3} rad, beyond the device's phase_period_rad = {dp:.6}",
                p.max_rad
            ));
        }
    }

    let rssi: Vec<f64> = log
        .reads
        .iter()
        .filter_map(|r| r.rssi_dbm)
        .filter(|v| v.is_finite())
        .collect();
    let rssi_dbm = Spread::of(&rssi);

    let mut tx_powers_dbm: Vec<f64> = log
        .reads
        .iter()
        .filter_map(|r| r.tx_power_dbm)
        .filter(|v| v.is_finite())
        .collect();
    tx_powers_dbm.sort_by(f64::total_cmp);
    tx_powers_dbm.dedup_by(|a, b| (*a - *b).abs() < 1e-9);

    let round_ids: Vec<u64> = log.reads.iter().filter_map(|r| r.round).collect();
    let rounds = (!round_ids.is_empty()).then(|| {
        let distinct: BTreeSet<u64> = round_ids.iter().copied().collect();
        RoundsSummary {
            n_reads: round_ids.len(),
            n_rounds: distinct.len(),
            first: distinct.first().copied().unwrap_or(0),
            last: distinct.last().copied().unwrap_or(0),
        }
    });
    if rounds.is_some_and(|r| r.n_reads < n_reads) {
        warnings.push("only some reads carry a round index".to_string());
    }

    let time_offset_s = device.map_or(0.0, |d| d.reader.time_offset_s);
    let trajectory = trajectory.map(|traj| {
        let span_s = traj.span_s();
        let pose_rate_hz = span_s.and_then(|(a, b)| {
            (traj.len() >= 2 && b > a).then(|| (traj.len() - 1) as f64 / (b - a))
        });
        let gaps: Vec<Gap> = traj
            .gaps(GAP_THRESHOLD_S)
            .into_iter()
            .map(|(start_s, end_s)| Gap { start_s, end_s })
            .collect();
        let reads_outside = match span_s {
            Some((a, b)) => times
                .iter()
                .filter(|t| {
                    let t = *t + time_offset_s;
                    t < a || t > b
                })
                .count(),
            None => times.len(),
        };
        let reads_outside_fraction = if times.is_empty() {
            0.0
        } else {
            reads_outside as f64 / times.len() as f64
        };
        TrajectorySummary {
            n_poses: traj.len(),
            span_s,
            pose_rate_hz,
            path_length_m: traj.path_length_m(),
            gaps,
            time_offset_s,
            reads_outside,
            reads_outside_fraction,
        }
    });
    if let Some(t) = &trajectory {
        if t.n_poses == 0 {
            warnings.push("the trajectory is empty".to_string());
        }
        if t.reads_outside > 0 {
            let span = t
                .span_s
                .map_or(String::new(), |(a, b)| format!(" [{a:.3}, {b:.3}] s"));
            warnings.push(format!(
                "{} reads ({}) fall outside the trajectory span{span} and will not be used; \
                 check time_offset_s and that both logs cover the same session",
                t.reads_outside,
                pct(t.reads_outside_fraction)
            ));
        }
        if let Some(longest) = t
            .gaps
            .iter()
            .max_by(|a, b| a.duration_s().total_cmp(&b.duration_s()))
        {
            warnings.push(format!(
                "the trajectory has {} gap(s) longer than {GAP_THRESHOLD_S} s (longest {:.2} s from \
                 t = {:.3} s); reads inside gaps are dropped",
                t.gaps.len(),
                longest.duration_s(),
                longest.start_s
            ));
        }
    }

    let alignment = alignment.map(|a| AlignmentSummary {
        placed: a.reads.len(),
        dropped_total: a.dropped.total(),
        dropped: a
            .dropped
            .nonzero()
            .into_iter()
            .map(|(reason, count)| DropReason {
                reason: reason.to_string(),
                count,
            })
            .collect(),
    });
    if let Some(a) = &alignment
        && a.dropped_total > 0
    {
        let total = a.placed + a.dropped_total;
        warnings.push(format!(
            "{} of {total} reads could not be placed ({})",
            a.dropped_total,
            a.dropped
                .iter()
                .map(|d| format!("{}: {}", d.reason, d.count))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }

    Inspection {
        n_reads,
        n_tags: log.epcs.len(),
        reads_per_tag: Spread::of(&per_tag),
        n_non_finite_times,
        time_span_s,
        mean_read_rate_hz,
        read_rate,
        antennas,
        channels,
        n_reads_without_frequency,
        phase,
        rssi_dbm,
        tx_powers_dbm,
        rounds,
        trajectory,
        alignment,
        warnings,
    }
}

impl Inspection {
    /// A readable report: one section per aspect, then the warnings.
    pub fn table(&self) -> String {
        let kv = |k: &str, v: String| (k.to_string(), v);
        let mut out = String::new();

        let mut items = vec![
            kv("reads", self.n_reads.to_string()),
            kv("tags", self.n_tags.to_string()),
        ];
        if let Some(s) = &self.reads_per_tag {
            items.push(kv(
                "reads per tag",
                format!(
                    "min {:.0}, median {}, max {:.0}",
                    s.min,
                    num(Some(s.median), 1),
                    s.max
                ),
            ));
        }
        if let Some((a, b)) = self.time_span_s {
            items.push(kv(
                "time span",
                format!("{a:.3} .. {b:.3} s ({:.3} s)", b - a),
            ));
        }
        items.push(kv(
            "mean read rate",
            format!("{} reads/s", num(self.mean_read_rate_hz, 1)),
        ));
        if let Some(r) = &self.read_rate {
            let peak = r.rates_hz.iter().copied().fold(0.0, f64::max);
            items.push(kv(
                "read rate bins",
                format!(
                    "{} x {} s, peak {peak:.1} reads/s",
                    r.rates_hz.len(),
                    r.bin_width_s
                ),
            ));
        }
        if self.n_non_finite_times > 0 {
            items.push(kv("non-finite times", self.n_non_finite_times.to_string()));
        }
        out.push_str(&section("Reads", &items));

        out.push_str("\nAntenna ports\n");
        let mut t = Table::new(&["port", "reads", "share"]);
        for a in &self.antennas {
            t.row(vec![
                a.port.to_string(),
                a.n_reads.to_string(),
                pct(a.fraction),
            ]);
        }
        out.push_str(&t.render(2));

        out.push_str(&format!("\nChannels ({} distinct)\n", self.channels.len()));
        if self.channels.is_empty() {
            out.push_str("  no read carries a frequency\n");
        } else {
            let mut t = Table::new(&["frequency_MHz", "reads", "share"]);
            for c in &self.channels {
                t.row(vec![
                    format!("{:.3}", c.frequency_hz / 1e6),
                    c.n_reads.to_string(),
                    pct(c.fraction),
                ]);
            }
            out.push_str(&t.render(2));
            if self.n_reads_without_frequency > 0 {
                out.push_str(&format!(
                    "  {} reads without frequency\n",
                    self.n_reads_without_frequency
                ));
            }
        }

        let mut items = Vec::new();
        match &self.phase {
            Some(p) => {
                items.push(kv("reads with phase", p.n_reads.to_string()));
                items.push(kv(
                    "range",
                    format!("{:.4} .. {:.4} rad", p.min_rad, p.max_rad),
                ));
                let name = match p.inferred {
                    PhasePeriod::Pi => "pi",
                    PhasePeriod::TwoPi => "2*pi",
                };
                items.push(kv(
                    "inferred period",
                    format!("{name} ({:.6} rad)", p.inferred.rad()),
                ));
                items.push(kv(
                    "device period",
                    p.device_period_rad
                        .map_or("- (no device)".to_string(), |d| {
                            format!("{d:.6} rad{}", if p.mismatch { "  MISMATCH" } else { "" })
                        }),
                ));
            }
            None => items.push(kv("reads with phase", "0".to_string())),
        }
        out.push('\n');
        out.push_str(&section("Phase", &items));

        let mut items = Vec::new();
        match &self.rssi_dbm {
            Some(s) => items.push(kv(
                "RSSI",
                format!(
                    "min {:.1}, median {:.1}, max {:.1} dBm ({} reads)",
                    s.min, s.median, s.max, s.count
                ),
            )),
            None => items.push(kv("RSSI", "not reported".to_string())),
        }
        items.push(kv(
            "tx power",
            if self.tx_powers_dbm.is_empty() {
                "not reported".to_string()
            } else {
                self.tx_powers_dbm
                    .iter()
                    .map(|p| format!("{p:.1}"))
                    .collect::<Vec<_>>()
                    .join(", ")
                    + " dBm"
            },
        ));
        items.push(kv(
            "rounds",
            match &self.rounds {
                Some(r) => format!(
                    "{} rounds ({} .. {}), {} reads with a round index",
                    r.n_rounds, r.first, r.last, r.n_reads
                ),
                None => "not present".to_string(),
            },
        ));
        out.push('\n');
        out.push_str(&section("Signal", &items));

        if let Some(t) = &self.trajectory {
            let mut items = vec![kv("poses", t.n_poses.to_string())];
            if let Some((a, b)) = t.span_s {
                items.push(kv("span", format!("{a:.3} .. {b:.3} s ({:.3} s)", b - a)));
            }
            items.push(kv("pose rate", format!("{} Hz", num(t.pose_rate_hz, 1))));
            items.push(kv("path length", format!("{:.3} m", t.path_length_m)));
            items.push(kv("read time offset", format!("{:.3} s", t.time_offset_s)));
            items.push(kv(
                "reads outside span",
                format!("{} ({})", t.reads_outside, pct(t.reads_outside_fraction)),
            ));
            items.push(kv(
                &format!("gaps > {GAP_THRESHOLD_S} s"),
                t.gaps.len().to_string(),
            ));
            out.push('\n');
            out.push_str(&section("Trajectory", &items));
            if !t.gaps.is_empty() {
                let mut g = Table::new(&["gap_start_s", "gap_end_s", "length_s"])
                    .align(0, crate::text::Align::Right);
                for gap in &t.gaps {
                    g.row(vec![
                        format!("{:.3}", gap.start_s),
                        format!("{:.3}", gap.end_s),
                        format!("{:.3}", gap.duration_s()),
                    ]);
                }
                out.push_str(&g.render(4));
            }
        }

        if let Some(a) = &self.alignment {
            let mut items = vec![
                kv("placed", a.placed.to_string()),
                kv("dropped", a.dropped_total.to_string()),
            ];
            for d in &a.dropped {
                items.push(kv(&format!("  {}", d.reason), d.count.to_string()));
            }
            out.push('\n');
            out.push_str(&section("Alignment", &items));
        }

        out.push_str(&format!("\nWarnings ({})\n", self.warnings.len()));
        if self.warnings.is_empty() {
            out.push_str("  none\n");
        }
        for w in &self.warnings {
            out.push_str(&format!("  - {w}\n"));
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Isometry3;
    use tagtwin_core::{AlignOptions, Antenna, Epc, Read, TagId, align_reads};

    /// Times 0, 0.7, 2, 10 s. Tag aa: 3 reads, tag bb: 1 read; 3 reads at 915 MHz, 1 at 902.75 MHz;
    /// ports 1 (3 reads) and 2 (1 read); phases up to 3.0 rad (a pi reader).
    fn small_log() -> ReadLog {
        let a: Epc = "aa".parse().unwrap();
        let b: Epc = "bb".parse().unwrap();
        let mut log = ReadLog::new();
        let mk = |t: f64, ant: u32, f: f64, ph: f64, rssi: f64| {
            let mut r = Read::new(t, TagId(0));
            r.antenna = ant;
            r.frequency_hz = Some(f);
            r.phase_rad = Some(ph);
            r.rssi_dbm = Some(rssi);
            r.tx_power_dbm = Some(30.0);
            r
        };
        log.push(&a, mk(0.0, 1, 915e6, 0.1, -60.0));
        log.push(&a, mk(0.7, 1, 915e6, 1.5, -55.0));
        log.push(&b, mk(2.0, 2, 902.75e6, 3.0, -70.0));
        log.push(&a, mk(10.0, 1, 915e6, 2.0, -50.0));
        log
    }

    #[test]
    fn counts_shares_and_spans() {
        let insp = inspect(&small_log(), None, None, None);
        assert_eq!((insp.n_reads, insp.n_tags), (4, 2));
        let rpt = insp.reads_per_tag.unwrap();
        assert_eq!((rpt.min, rpt.median, rpt.max), (1.0, 2.0, 3.0));
        assert_eq!(insp.time_span_s, Some((0.0, 10.0)));
        assert_eq!(insp.mean_read_rate_hz, Some(0.4));
        assert_eq!(insp.antennas.len(), 2);
        assert_eq!((insp.antennas[0].port, insp.antennas[0].n_reads), (1, 3));
        assert_eq!(insp.antennas[1].fraction, 0.25);
        // Channels sorted by frequency with their shares.
        assert_eq!(insp.channels.len(), 2);
        assert_eq!(insp.channels[0].frequency_hz, 902.75e6);
        assert_eq!(insp.channels[0].fraction, 0.25);
        assert_eq!(insp.channels[1].frequency_hz, 915e6);
        assert_eq!(insp.channels[1].fraction, 0.75);
        let rssi = insp.rssi_dbm.unwrap();
        assert_eq!((rssi.min, rssi.median, rssi.max), (-70.0, -57.5, -50.0));
        assert_eq!(insp.tx_powers_dbm, vec![30.0]);
        assert!(insp.rounds.is_none());
        // No device: the period is inferred but nothing to disagree with.
        let p = insp.phase.unwrap();
        assert_eq!(p.inferred, PhasePeriod::Pi);
        assert!(!p.mismatch);
        assert!(insp.warnings.is_empty(), "{:?}", insp.warnings);
    }

    #[test]
    fn read_rate_bins() {
        let insp = inspect(&small_log(), None, None, None);
        let r = insp.read_rate.unwrap();
        // 10 s / 200 = 0.05 s bins.
        assert_eq!(r.bin_width_s, 0.05);
        assert_eq!(r.rates_hz.len(), 200);
        let total: f64 = r.rates_hz.iter().map(|x| x * r.bin_width_s).sum();
        assert!((total - 4.0).abs() < 1e-9);
        assert_eq!(nice_bin_width(1000.0, 200), 5.0);
        assert_eq!(nice_bin_width(1001.0, 200), 10.0);
        assert_eq!(nice_bin_width(30.0, 200), 0.2);
        assert_eq!(nice_bin_width(0.0, 200), 1.0);
        for d in [0.37, 3.0, 77.7, 12345.0] {
            let w = nice_bin_width(d, 200);
            assert!(d / w <= 200.0 + 1e-9, "{d} {w}");
        }
    }

    #[test]
    fn phase_period_warning() {
        let mut device = Device::default(); // 2*pi
        device.antennas.push(Antenna::default());
        let insp = inspect(&small_log(), None, Some(&device), None);
        assert!(insp.phase.unwrap().mismatch);
        assert!(
            insp.warnings.iter().any(|w| w.contains("pi period")),
            "{:?}",
            insp.warnings
        );
        // Port 2 is not in the device.
        assert!(insp.warnings.iter().any(|w| w.contains("antenna port 2")));
        assert!(insp.table().contains("MISMATCH"));
        // A pi device agrees.
        device.reader.phase_period_rad = PI;
        let insp = inspect(&small_log(), None, Some(&device), None);
        assert!(!insp.phase.unwrap().mismatch);
        // A 2*pi reader's phases with a pi device disagree the other way.
        let mut log = small_log();
        log.reads[0].phase_rad = Some(6.0);
        let insp = inspect(&log, None, Some(&device), None);
        let p = insp.phase.unwrap();
        assert_eq!(p.inferred, PhasePeriod::TwoPi);
        assert!(p.mismatch);
        assert!(
            insp.warnings
                .iter()
                .any(|w| w.contains("beyond the device's"))
        );
    }

    #[test]
    fn trajectory_gap_and_outside_fraction() {
        // Poses at 0, 0.5, 1, 4 (a 3 s gap), 5 s along x: path length 5 m.
        let ts = vec![0.0, 0.5, 1.0, 4.0, 5.0];
        let poses = ts
            .iter()
            .map(|t| Isometry3::translation(*t, 0.0, 0.0))
            .collect();
        let traj = Trajectory::new(ts, poses).unwrap();
        let mut device = Device::default();
        device.reader.phase_period_rad = PI;
        device.antennas.push(Antenna::default());
        device.antennas.push(Antenna {
            port: 2,
            ..Antenna::default()
        });
        // Read times 0, 0.7, 2, 10: 10 s is outside [0, 5]; 2 s is in the gap.
        let log = small_log();
        let al = align_reads(&log, Some(&traj), &device, &AlignOptions::default());
        let insp = inspect(&log, Some(&traj), Some(&device), Some(&al));
        let t = insp.trajectory.as_ref().unwrap();
        assert_eq!(t.n_poses, 5);
        assert_eq!(t.span_s, Some((0.0, 5.0)));
        assert_eq!(t.pose_rate_hz, Some(0.8));
        assert!((t.path_length_m - 5.0).abs() < 1e-12);
        assert_eq!(
            t.gaps,
            vec![Gap {
                start_s: 1.0,
                end_s: 4.0
            }]
        );
        assert_eq!(t.reads_outside, 1);
        assert_eq!(t.reads_outside_fraction, 0.25);
        let a = insp.alignment.as_ref().unwrap();
        assert_eq!((a.placed, a.dropped_total), (2, 2));
        let reasons: Vec<(&str, usize)> = a
            .dropped
            .iter()
            .map(|d| (d.reason.as_str(), d.count))
            .collect();
        assert_eq!(
            reasons,
            vec![("after the trajectory", 1), ("in a trajectory gap", 1)]
        );
        assert!(
            insp.warnings
                .iter()
                .any(|w| w.contains("outside the trajectory span"))
        );
        assert!(insp.warnings.iter().any(|w| w.contains("1 gap(s)")));
        let text = insp.table();
        for needle in [
            "Trajectory",
            "reads outside span",
            "25.0%",
            "in a trajectory gap",
            "Warnings (3)",
        ] {
            assert!(text.contains(needle), "{needle} in\n{text}");
        }
        // The time offset shifts reads onto the trajectory clock: -5 s puts
        // 0 and 0.7 s before the span and 10 s inside it.
        device.reader.time_offset_s = -5.0;
        let insp = inspect(&log, Some(&traj), Some(&device), None);
        assert_eq!(insp.trajectory.unwrap().reads_outside, 3);
    }

    #[test]
    fn empty_log() {
        let insp = inspect(&ReadLog::new(), None, None, None);
        assert_eq!(insp.n_reads, 0);
        assert!(insp.read_rate.is_none() && insp.phase.is_none() && insp.reads_per_tag.is_none());
        assert!(insp.warnings.iter().any(|w| w.contains("no reads")));
        assert!(insp.table().contains("Warnings (1)"));
        let json = serde_json::to_value(&insp).unwrap();
        assert_eq!(json["n_reads"], 0);
    }
}
