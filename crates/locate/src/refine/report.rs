//! The outputs of [`super::run`]: the typed report `refine.json` holds
//! (every estimate before and after with its sigma, the notes, how the
//! iterations stopped) and the refined rig, trajectory and tags.

use serde::Serialize;
use tagtwin_core::{Device, TagEstimate, Trajectory};

use super::Block;

/// An estimate before and after, with its sigma (`None`: not determined).
#[derive(Clone, Debug, Serialize)]
pub struct Estimate<T: Serialize> {
    /// The start value.
    pub before: T,
    /// Its sigma at the start (the prior).
    pub sigma_before: Option<T>,
    /// The refined value.
    pub after: T,
    /// Its sigma after (posterior, one sigma).
    pub sigma_after: Option<T>,
}

/// One port's lever arm (translation of `T_DA`, device frame, m).
#[derive(Clone, Debug, Serialize)]
pub struct LeverArm {
    /// Antenna port.
    pub port: u32,
    /// The translation.
    pub translation_m: Estimate<[f64; 3]>,
}

/// One channel's offset, reader units.
#[derive(Clone, Debug, Serialize)]
pub struct ChannelOffset {
    /// Antenna port.
    pub port: u32,
    /// Carrier, Hz.
    pub frequency_hz: f64,
    /// The offset, rad (reader units, circular mean of the table at zero).
    pub offset_rad: Estimate<f64>,
}

/// One tag of the adjustment.
#[derive(Clone, Debug, Serialize)]
pub struct TagReport {
    /// EPC.
    pub epc: String,
    /// Phase reads used.
    pub n_reads: usize,
    /// Position, world frame, m.
    pub position_m: Estimate<[f64; 3]>,
    /// Phase coherence (0..1, 1: every read explained), before and after.
    pub coherence: [f64; 2],
    /// RMS wrapped residual, scaled rad, before and after.
    pub residual_rms_rad: [f64; 2],
}

/// What an unobservable rig direction mostly is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum UnobservedKind {
    /// Mostly one port's lever arm.
    LeverArm,
    /// Mostly the clock offset.
    Clock,
}

/// A rig direction the scan did not determine, held at its start value.
#[derive(Clone, Debug, Serialize)]
pub struct Unobserved {
    /// What it mostly is.
    pub kind: UnobservedKind,
    /// The direction's lever-arm part per port (device frame, unit vector
    /// over all parts with the clock in metres).
    pub lever: Vec<(u32, [f64; 3])>,
    /// The direction's clock part, s per metre of the direction.
    pub clock_s_per_m: f64,
    /// The sigma the data alone gives along it, m.
    pub data_sigma_m: f64,
}

/// Typed notes of a refinement; the writer renders them.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Note {
    /// A block not asked for (`--solve`): held at the input.
    NotSolved {
        /// The block.
        block: Block,
    },
    /// A rig direction the scan does not determine.
    Unobservable(Unobserved),
    /// Tags left out of the adjustment (their start was not coherent, or
    /// flagged); localized as `auto` with the refined rig.
    TagsLeftOut {
        /// How many.
        count: usize,
    },
    /// The iterations of a round stopped before converging.
    NotConverged {
        /// Iterations run in that round.
        iterations: usize,
    },
}

/// Why the Levenberg-Marquardt iterations of a round stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// An accepted step lowered the cost by less than
    /// [`super::RefineConfig::relative_tolerance`] of it: converged.
    RelativeCost,
    /// No damping found a step that lowers the cost (the damping passed
    /// its ceiling): at a minimum to numerical precision, converged.
    NoDecrease,
    /// [`super::RefineConfig::max_iterations`] ran out first: not converged.
    MaxIterations,
}

impl Stop {
    /// Whether the round converged.
    pub fn converged(self) -> bool {
        !matches!(self, Stop::MaxIterations)
    }
}

/// One round's adjustment: how its iterations went.
#[derive(Clone, Debug, Serialize)]
pub struct Round {
    /// Tags in the adjustment.
    pub tags: usize,
    /// Phase reads in the adjustment.
    pub reads: usize,
    /// Iterations (linearizations and trial steps, accepted or not).
    pub iterations: usize,
    /// Steps accepted.
    pub accepted: usize,
    /// Why the iterations stopped.
    pub stop: Stop,
    /// Cost before and after (the robust cost with its priors).
    pub cost: [f64; 2],
}

/// The trajectory correction, sampled at the knots.
#[derive(Clone, Debug, Serialize)]
pub struct Correction {
    /// Knot times, trajectory clock, s.
    pub time_s: Vec<f64>,
    /// Correction added to the device position at each knot, world, m.
    pub offset_m: Vec<[f64; 3]>,
    /// One-sigma of the last round's correction at each knot, per world
    /// axis, m (the joint covariance, reads taken as independent, so a
    /// lower bound; near the random walk's spread where the tags do not
    /// determine the path).
    pub sigma_m: Vec<[f64; 3]>,
    /// RMS of the correction's magnitude, m.
    pub rms_m: f64,
    /// Largest magnitude, m.
    pub max_m: f64,
}

impl Correction {
    /// Median over the knots of the correction's 3D one-sigma
    /// (`sqrt(σx² + σy² + σz²)`), m; `None` without knots.
    pub fn median_sigma_m(&self) -> Option<f64> {
        let mut v: Vec<f64> = self
            .sigma_m
            .iter()
            .map(|s| (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt())
            .collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    }
}

/// Everything `refine.json` holds.
#[derive(Clone, Debug, Serialize)]
pub struct RefineReport {
    /// Blocks solved.
    pub solved: Vec<Block>,
    /// Lever arm per port.
    pub lever_arms: Vec<LeverArm>,
    /// The clock offset `time_offset_s`, s.
    pub time_offset_s: Estimate<f64>,
    /// Per-channel offsets.
    pub phase_offsets: Vec<ChannelOffset>,
    /// The trajectory correction (empty when not solved).
    pub trajectory_correction: Correction,
    /// Tags in the adjustment.
    pub tags: Vec<TagReport>,
    /// Median coherence of the adjusted tags, before and after.
    pub median_coherence: [f64; 2],
    /// Robust phase noise sigma of the start's residuals, scaled rad.
    pub phase_sigma_rad: f64,
    /// Cost of the last round's adjustment before and after (rounds have
    /// their own tags, so costs of different rounds do not compare).
    pub cost: [f64; 2],
    /// Iterations run, over every round.
    pub iterations: usize,
    /// Per round: iterations, why they stopped, the costs.
    pub rounds: Vec<Round>,
    /// Phase reads in the adjustment.
    pub n_reads: usize,
    /// Unknowns of the reduced system.
    pub n_globals: usize,
    /// Notes (unobservable directions, blocks not solved).
    pub notes: Vec<Note>,
}

/// The outcome of [`refine`].
#[derive(Clone, Debug)]
pub struct Refined {
    /// The refined device (lever arms, clock, channel offsets).
    pub device: Device,
    /// The corrected trajectory (same stamps).
    pub trajectory: Trajectory,
    /// One row per tag, tag-id order: adjusted tags (method `refine`) and
    /// the others localized as `auto` with the refined inputs.
    pub tags: Vec<TagEstimate>,
    /// The report.
    pub report: RefineReport,
}
