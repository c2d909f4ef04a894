//! The outputs of [`super::run`]: the typed report `refine.json` holds
//! (every estimate before and after with its sigma, the notes, how the
//! iterations stopped) and the refined rig, trajectory and tags.

use nalgebra::Vector3;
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

/// The report of a later round with the first round's "before" values and
/// the correction measured from the input trajectory.
pub(super) fn merge(first: Refined, mut next: Refined, input: &Trajectory) -> Refined {
    let (a, b) = (&first.report, &mut next.report);
    for (l, l0) in b.lever_arms.iter_mut().zip(&a.lever_arms) {
        l.translation_m.before = l0.translation_m.before;
        l.translation_m.sigma_before = l0.translation_m.sigma_before;
    }
    b.time_offset_s.before = a.time_offset_s.before;
    b.time_offset_s.sigma_before = a.time_offset_s.sigma_before;
    for c in &mut b.phase_offsets {
        if let Some(c0) = a
            .phase_offsets
            .iter()
            .find(|c0| c0.port == c.port && c0.frequency_hz == c.frequency_hz)
        {
            c.offset_rad.before = c0.offset_rad.before;
            c.offset_rad.sigma_before = c0.offset_rad.sigma_before;
        }
    }
    for t in &mut b.tags {
        if let Some(t0) = a.tags.iter().find(|t0| t0.epc == t.epc) {
            t.position_m.before = t0.position_m.before;
            t.position_m.sigma_before = t0.position_m.sigma_before;
            t.coherence[0] = t0.coherence[0];
            t.residual_rms_rad[0] = t0.residual_rms_rad[0];
        }
    }
    b.median_coherence[0] = a.median_coherence[0];
    b.iterations += a.iterations;
    let mut rounds = a.rounds.clone();
    rounds.append(&mut b.rounds);
    b.rounds = rounds;
    // The correction from the input trajectory, at the last round's knots.
    let c = &mut b.trajectory_correction;
    c.offset_m = c
        .time_s
        .iter()
        .map(
            |&t| match (input.interpolate(t), next.trajectory.interpolate(t)) {
                (Some(p0), Some(p1)) => (p1.translation.vector - p0.translation.vector).into(),
                _ => [0.0; 3],
            },
        )
        .collect();
    let mags: Vec<f64> = c
        .offset_m
        .iter()
        .map(|q| Vector3::from(*q).norm())
        .collect();
    c.rms_m = (mags.iter().map(|m| m * m).sum::<f64>() / mags.len().max(1) as f64).sqrt();
    c.max_m = mags.iter().copied().fold(0.0, f64::max);
    // Notes: the first round's unobservable directions still hold.
    for n in &a.notes {
        if matches!(n, Note::Unobservable(_))
            && !b.notes.iter().any(|m| matches!(m, Note::Unobservable(_)))
        {
            b.notes.push(n.clone());
        }
    }
    next
}
