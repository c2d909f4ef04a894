//! Tag positions: ground truth (truth.csv) and estimates (tags.csv).

use nalgebra::Vector3;

use crate::epc::Epc;

/// A tag's true position in `W` (truth.csv).
#[derive(Clone, Debug, PartialEq)]
pub struct TruthTag {
    /// Tag id.
    pub epc: Epc,
    /// Position in `W`, metres.
    pub position: Vector3<f64>,
    /// When the tag was in place, `[from, to]` seconds on the read clock,
    /// for calibration recordings that place one tag after another; `None`
    /// means present throughout.
    pub present_s: Option<[f64; 2]>,
}

impl TruthTag {
    /// A tag present throughout.
    pub fn new(epc: Epc, position: Vector3<f64>) -> Self {
        TruthTag {
            epc,
            position,
            present_s: None,
        }
    }
}

/// A typed outcome or caveat of one tag's estimate. Estimators decide with
/// these, never with text; the tags.csv writer renders them (their
/// `Display`) into the `note` column, joined by `; `, so the column reads as
/// it always has. A note read back from a file is [`Flag::Note`].
#[derive(Clone, Debug, PartialEq)]
pub enum Flag {
    /// No read of the tag could be placed in the world.
    NoReads,
    /// The tag was never read in an inventory round with a known antenna
    /// pose (the Bayesian methods' evidence).
    NoRoundPose,
    /// None of the tag's rounds has a known antenna pose.
    NoPlacedRead,
    /// The user's search region excludes every position the tag could
    /// have been read from.
    RegionExcludesReads,
    /// No read was taken from where the search region can be seen.
    OutsideRegion,
    /// The posterior has non-finite moments.
    Degenerate,
    /// Localized from fewer reads than the method trusts.
    WeakEvidence {
        /// Reads used.
        reads: usize,
    },
    /// Too few reads for the method.
    TooFewReads {
        /// Reads the tag has (with phase, for sar).
        n: usize,
        /// Reads the method needs.
        need: usize,
    },
    /// No read has a usable RSSI or weight.
    NoUsableReads,
    /// No read carries phase.
    NoPhase,
    /// Sar's best fit explains the phase poorly: multipath, a wrong
    /// trajectory or a wrong phase sign.
    LowCoherence {
        /// The fit's phase coherence, 0..1.
        coherence: f64,
    },
    /// A straight-line aperture: the position is ambiguous about the line.
    AmbiguousAperture,
    /// The phase leaves too few reads once its unknown offsets are taken
    /// out (a channel read once explains itself with its own offset):
    /// sparse hopping without known reader offsets.
    UnderdeterminedPhase {
        /// Phase entries (reads, merged per antenna position).
        reads: usize,
        /// Unknown phase offsets they carry.
        offsets: usize,
    },
    /// The hologram's best peak is no higher than noise would give somewhere
    /// in the search region (its false-alarm probability): the phase does
    /// not localize the tag; the sigma mixes the peak with the region.
    PhaseNotSignificant {
        /// Probability that phases carrying no information give as high a
        /// peak somewhere in the region.
        false_alarm: f64,
    },
    /// `auto` did not keep sar's position: it lies outside the 95 % region
    /// of the RSSI centroid's (sar on a wrong lobe, or a reflection).
    SarDisagrees {
        /// Distance between sar's and the centroid's positions, m.
        distance_m: f64,
    },
    /// Several hologram peaks explain the phase almost as well as the one
    /// kept: the sigma covers them.
    AmbiguousPeaks {
        /// Comparable peaks, the one kept included.
        peaks: usize,
        /// Largest distance from the kept peak to another, m.
        spread_m: f64,
    },
    /// The hologram's comparable peaks could not be told apart by the
    /// phase; `auto` kept the one its RSSI centroid makes most probable
    /// instead of the highest.
    PeakByPrior {
        /// Distance from the highest peak to the one kept, m.
        moved_m: f64,
    },
    /// `auto` gave the tag to pf because sar failed (sar's own flags).
    SarFailed(Vec<Flag>),
    /// `auto` kept sar's row because pf failed too (pf's own flags).
    PfFailedToo(Vec<Flag>),
    /// `auto` gave the tag to pf: too few reads with phase for sar.
    FewPhaseReads {
        /// Reads with phase.
        n: usize,
        /// Reads sar needs.
        need: usize,
    },
    /// A placeholder row while `auto` hands the tag to pf.
    LeftToPf,
    /// Reads of the tag fell in a trajectory gap (longer than the gap
    /// limit, the device moving) and were dropped.
    ReadsInGap {
        /// Reads dropped.
        reads: usize,
    },
    /// Rows of the tag's reads were left out of reads.csv for a bad value
    /// (`localize --skip-bad-rows`): the estimate is from the others.
    SkippedBadRows {
        /// Rows left out.
        n: usize,
    },
    /// The grid filter's cells would have been more than its cap (the
    /// tag's search region is large for the cell size), so a pass ran on
    /// coarser cells than asked: the estimate is coarser, not wrong.
    GridCoarsened {
        /// Cell size asked for, m.
        asked_m: f64,
        /// Cell size used, m.
        used_m: f64,
    },
    /// Free text: a diagnostic, or a note read back from a file.
    Note(String),
}

impl Flag {
    /// Whether the flag says the position is not to be trusted (as opposed
    /// to a diagnostic).
    pub fn is_warning(&self) -> bool {
        !matches!(self, Flag::Note(_))
    }

    /// A short name for the flag's kind, to count rows by (values left
    /// out, so every low-coherence row counts as one kind): the summary
    /// lines of `localize` and the lab's tables.
    pub fn kind(&self) -> String {
        let nested = |why: &[Flag]| -> String {
            if why.is_empty() {
                "no position".to_string()
            } else {
                why.iter().map(Flag::kind).collect::<Vec<_>>().join(", ")
            }
        };
        match self {
            Flag::NoReads => "no reads inside the trajectory".into(),
            Flag::NoRoundPose => "never read in a round with a known pose".into(),
            Flag::NoPlacedRead => "no read with a known pose".into(),
            Flag::RegionExcludesReads => "--region excludes its reads".into(),
            Flag::OutsideRegion => "no read inside the search region".into(),
            Flag::Degenerate => "degenerate posterior".into(),
            Flag::WeakEvidence { .. } => "few reads (weak estimate)".into(),
            Flag::TooFewReads { .. } => "too few reads with phase".into(),
            Flag::NoUsableReads => "no usable reads".into(),
            Flag::NoPhase => "no phase".into(),
            Flag::LowCoherence { .. } => "low phase coherence".into(),
            Flag::AmbiguousAperture => "straight-line aperture".into(),
            Flag::UnderdeterminedPhase { .. } => {
                "too few phase reads for the unknown channel offsets".into()
            }
            Flag::AmbiguousPeaks { .. } => "comparable hologram peaks (sigma covers them)".into(),
            Flag::PhaseNotSignificant { .. } => "phase not significant".into(),
            Flag::SarDisagrees { .. } => "sar outside the centroid's 95 % region".into(),
            Flag::PeakByPrior { .. } => "comparable peak chosen by the RSSI centroid".into(),
            Flag::SarFailed(why) => format!("sar failed ({})", nested(why)),
            Flag::PfFailedToo(why) => format!("pf failed too ({})", nested(why)),
            Flag::FewPhaseReads { .. } => "too few reads with phase for sar".into(),
            Flag::LeftToPf => "left to pf".into(),
            Flag::ReadsInGap { .. } => "reads dropped in a trajectory gap".into(),
            Flag::SkippedBadRows { .. } => "bad rows skipped".into(),
            Flag::GridCoarsened { .. } => "grid coarsened at its cell cap".into(),
            Flag::Note(_) => "note".into(),
            // A kind added later is shown as it renders.
            #[allow(unreachable_patterns)]
            other => other.to_string(),
        }
    }
}

/// The flags joined as the `note` column writes them.
fn join(flags: &[Flag]) -> String {
    flags
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

impl std::fmt::Display for Flag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Flag::NoReads => f.write_str("no reads inside the trajectory"),
            Flag::NoRoundPose => f.write_str("never read in a round with a known antenna pose"),
            Flag::NoPlacedRead => f.write_str("no read has a known antenna pose"),
            Flag::RegionExcludesReads => f.write_str(
                "the --region excludes every position it could have been read from",
            ),
            Flag::OutsideRegion => f.write_str("no read inside the search region"),
            Flag::Degenerate => f.write_str("the posterior is degenerate (non-finite)"),
            Flag::WeakEvidence { reads } => write!(f, "only {reads} read(s): weak estimate"),
            Flag::TooFewReads { n, need } => {
                write!(f, "only {n} reads with phase (need at least {need})")
            }
            Flag::NoUsableReads => f.write_str("no usable reads"),
            Flag::NoPhase => f.write_str("no phase"),
            Flag::LowCoherence { coherence } => write!(
                f,
                "low phase coherence {coherence:.2}: multipath, a wrong trajectory or a wrong phase_sign"
            ),
            Flag::AmbiguousAperture => f.write_str(
                "straight-line aperture: position is ambiguous about the rail; give --region with zero extent",
            ),
            Flag::UnderdeterminedPhase { reads, offsets } => write!(
                f,
                "{reads} phase reads for {offsets} unknown channel offsets: too few per channel to localize by phase; give the reader's offsets ([[phase_offset]] in device.toml) or let localize estimate them"
            ),
            Flag::PhaseNotSignificant { false_alarm } => write!(
                f,
                "phase not significant (false-alarm probability {false_alarm:.2}): noise would give as high a hologram peak somewhere in the region; sigma mixes the peak with the region"
            ),
            Flag::SarDisagrees { distance_m } => write!(
                f,
                "auto: sar's position is {distance_m:.2} m from the RSSI centroid's, outside its 95 % region"
            ),
            Flag::AmbiguousPeaks { peaks, spread_m } => write!(
                f,
                "{peaks} comparable hologram peaks up to {spread_m:.2} m apart: ambiguous, sigma covers them"
            ),
            Flag::PeakByPrior { moved_m } => write!(
                f,
                "auto: of the comparable hologram peaks, kept the one the RSSI centroid makes most probable ({moved_m:.2} m from the highest)"
            ),
            Flag::SarFailed(why) if why.is_empty() => f.write_str("auto: sar failed: no position"),
            Flag::SarFailed(why) => write!(f, "auto: sar failed: {}", join(why)),
            Flag::PfFailedToo(why) if why.is_empty() => {
                f.write_str("auto: pf failed too (no position)")
            }
            Flag::PfFailedToo(why) => write!(f, "auto: pf failed too ({})", join(why)),
            Flag::FewPhaseReads { n, need } => {
                write!(f, "auto: only {n} read(s) with phase (sar needs {need})")
            }
            Flag::LeftToPf => f.write_str("localized by pf"),
            Flag::ReadsInGap { reads } => write!(
                f,
                "{reads} read(s) dropped in a trajectory gap (raise --max-gap-s to keep them)"
            ),
            Flag::SkippedBadRows { n } => write!(
                f,
                "{n} row(s) of reads.csv skipped for a bad value (--skip-bad-rows)"
            ),
            Flag::GridCoarsened { asked_m, used_m } => write!(
                f,
                "grid cells of {used_m:.3} m instead of {asked_m} m: the search region gives more cells than the grid's cap; give a smaller --region or a larger --grid-cell-m"
            ),
            Flag::Note(s) => f.write_str(s),
        }
    }
}

impl From<String> for Flag {
    fn from(s: String) -> Self {
        Flag::Note(s)
    }
}

impl From<&str> for Flag {
    fn from(s: &str) -> Self {
        Flag::Note(s.to_string())
    }
}

/// A localized tag (a row of tags.csv).
/// A localized tag (a row of tags.csv).
#[derive(Clone, Debug, PartialEq)]
pub struct TagEstimate {
    /// Tag id.
    pub epc: Epc,
    /// Estimated position in `W`, metres; `None` when the tag could not be
    /// localized (see `note`).
    pub position: Option<Vector3<f64>>,
    /// One-sigma uncertainty per axis, metres.
    pub sigma: Option<Vector3<f64>>,
    /// Reads used.
    pub n_reads: usize,
    /// The estimator that produced the row.
    pub method: String,
    /// Why the tag was not localized, caveats and diagnostics, typed; the
    /// `note` column renders them ([`TagEstimate::note`]).
    pub flags: Vec<Flag>,
}

impl TagEstimate {
    /// A row for a tag that could not be localized.
    pub fn unlocalized(epc: Epc, n_reads: usize, method: &str, why: impl Into<Flag>) -> Self {
        TagEstimate {
            epc,
            position: None,
            sigma: None,
            n_reads,
            method: method.to_string(),
            flags: vec![why.into()],
        }
    }

    /// The `note` column: the flags joined by `; `, `None` without flags.
    pub fn note(&self) -> Option<String> {
        (!self.flags.is_empty()).then(|| join(&self.flags))
    }

    /// Whether a flag says the position is not to be trusted.
    pub fn is_flagged(&self) -> bool {
        self.flags.iter().any(Flag::is_warning)
    }
}

#[cfg(test)]
mod kind_tests {
    use super::Flag;

    #[test]
    fn a_kind_leaves_the_values_out_and_names_nested_reasons() {
        let a = Flag::LowCoherence { coherence: 0.2 };
        let b = Flag::LowCoherence { coherence: 0.7 };
        assert_eq!(a.kind(), b.kind());
        assert_ne!(a.to_string(), b.to_string());
        let f = Flag::SarFailed(vec![Flag::NoPhase, a]);
        assert_eq!(f.kind(), "sar failed (no phase, low phase coherence)");
        assert_eq!(Flag::SarFailed(vec![]).kind(), "sar failed (no position)");
    }
}
