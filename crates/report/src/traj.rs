//! Trajectory evaluation as the `evo` tool (MichaelGrupp/evo) computes it:
//! timestamp association, Umeyama alignment (SE(3), or Sim(3) with scale),
//! the absolute pose error (APE/ATE) and the relative pose error (RPE),
//! translation part, with evo's statistics.
//!
//! Each step carries over evo's algorithm, so that the figures agree with
//! `evo_ape` / `evo_rpe` to rounding (the tests hold them to 1e-4 m on the
//! TUM fr1/xyz files of evo's own test data):
//!
//! - [`associate`]: evo/core/sync.py, `associate_trajectories` with the
//!   default `SyncMethod.nearest_time` and `matching_time_indices`;
//! - [`umeyama`] and [`Alignment::apply`]: evo/core/geometry.py
//!   `umeyama_alignment` and evo/core/trajectory.py `PosePath3D.align`;
//! - [`ape_translation`]: evo/core/metrics.py `APE` with
//!   `PoseRelation.translation_part`;
//! - [`rpe_pairs`]: evo/core/filters.py `filter_pairs_by_index` and
//!   `filter_pairs_by_path`, through metrics.py `id_pairs_from_delta`;
//! - [`rpe_translation`]: metrics.py `RPE.rpe_base`;
//! - [`PoseErrorStats`]: metrics.py `PE.get_statistic` (numpy mean, median,
//!   population std).
//!
//! [`evaluate_trajectories`] runs all of it; [`stage_ate_table`] and its
//! helpers give the ATE of every stage of a tracking pipeline; [`TrajEvaluation::table`]
//! renders the result as text and it serializes to JSON with serde. Pure
//! functions: nothing here reads files.

use nalgebra::{DMatrix, Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;
use tagtwin_core::{Pose, Trajectory};

use crate::eval::median;
use crate::text::{Table, section};

mod ape_rpe;
mod assoc;
mod evaluate;
mod stages;
mod umeyama;

pub use ape_rpe::{PoseErrorStats, ape_translation, rpe_pairs, rpe_translation};
pub use assoc::{Association, associate};
pub use evaluate::{AssociationSummary, RpeResult, TrajEvaluation, evaluate_trajectories};
pub use umeyama::{Alignment, umeyama};

pub use stages::{
    StageAte, rotation_rmse_deg, stage_ate_scattered, stage_ate_table, stage_ate_trajectory,
    track_stage_ates, track_summary,
};

/// evo's default maximum time difference for associating poses, seconds.
pub const DEFAULT_MAX_DIFF_S: f64 = 0.01;

/// evo's default relative tolerance of a delta in all-pairs mode
/// (`evo_rpe --delta_tol`).
pub const DEFAULT_REL_DELTA_TOL: f64 = 0.1;

/// Umeyama alignment needs at least this many associated poses (with two,
/// the rotation about the line through them is undetermined).
pub const MIN_POSES_FOR_ALIGNMENT: usize = 3;

/// Why a trajectory evaluation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajEvalError {
    /// A trajectory without poses.
    #[error("the {which} trajectory has no poses")]
    Empty {
        /// "reference" or "estimate".
        which: &'static str,
    },
    /// A setting outside its domain.
    #[error("{0}")]
    InvalidConfig(String),
    /// No pose of one trajectory has a timestamp of the other within the
    /// allowed difference.
    #[error(
        "no timestamps within max-diff: no pose of the estimate ({est_t0:.6}..{est_t1:.6} s, {n_est} poses) has a reference pose ({ref_t0:.6}..{ref_t1:.6} s, {n_ref} poses) within {max_diff_s} s (time offset of the estimate {offset_s} s). Fix: check that both files use the same clock, give the offset between the clocks (--t-offset-s), or allow a larger difference (--max-diff-s)"
    )]
    NoMatches {
        /// The allowed difference, seconds.
        max_diff_s: f64,
        /// The offset added to the estimate's timestamps, seconds.
        offset_s: f64,
        /// Reference poses.
        n_ref: usize,
        /// Estimated poses.
        n_est: usize,
        /// First reference timestamp.
        ref_t0: f64,
        /// Last reference timestamp.
        ref_t1: f64,
        /// First estimate timestamp.
        est_t0: f64,
        /// Last estimate timestamp.
        est_t1: f64,
    },
    /// Too few associated poses for Umeyama alignment.
    #[error(
        "{mode} alignment needs at least {MIN_POSES_FOR_ALIGNMENT} associated poses, but only {n} could be associated. Fix: use --align none, or give trajectories that overlap in time"
    )]
    TooFewForAlignment {
        /// The alignment asked for.
        mode: AlignMode,
        /// Associated poses.
        n: usize,
    },
    /// The associated positions do not span a plane (all on one line or
    /// one point): the rotation is undetermined.
    #[error(
        "{mode} alignment is not possible: the {n} associated positions lie on a line or at one point (degenerate covariance rank, as evo reports it). Fix: use --align none"
    )]
    Degenerate {
        /// The alignment asked for.
        mode: AlignMode,
        /// Associated poses.
        n: usize,
    },
    /// A stage's states do not form a trajectory (e.g. times out of order).
    #[error("the {stage} states are not a trajectory: {source}")]
    NotATrajectory {
        /// The stage.
        stage: &'static str,
        /// Why.
        source: tagtwin_core::TrajectoryError,
    },
    /// The RPE delta selects no pair of poses.
    #[error("RPE delta {delta} gives no pose pair: {reason}. Fix: use a smaller --rpe-delta")]
    NoRpePairs {
        /// The delta asked for.
        delta: RpeDelta,
        /// Why, with the trajectory's length.
        reason: String,
    },
}

/// Which alignment to apply to the estimate before computing errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AlignMode {
    /// Compare the poses as they are.
    None,
    /// Rotation and translation (Umeyama without scale; `evo_ape -a`).
    Se3,
    /// Rotation, translation and scale (Umeyama with scale; `evo_ape -as`).
    Sim3,
}

impl std::fmt::Display for AlignMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AlignMode::None => "no",
            AlignMode::Se3 => "SE(3)",
            AlignMode::Sim3 => "Sim(3)",
        })
    }
}

/// The spacing of the pose pairs of the RPE.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "unit", content = "value", rename_all = "lowercase")]
pub enum RpeDelta {
    /// Metres of travelled path (`--delta_unit m`).
    Metres(f64),
    /// A number of poses (`--delta_unit f`).
    Frames(usize),
}

impl std::fmt::Display for RpeDelta {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RpeDelta::Metres(m) => write!(f, "{m} m"),
            RpeDelta::Frames(n) => write!(f, "{n} frame{}", if *n == 1 { "" } else { "s" }),
        }
    }
}

impl std::str::FromStr for RpeDelta {
    type Err = String;

    /// `1m`, `0.5m` (metres of path) or `10f` (frames).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        let hint = "write a number followed by m (metres of path) or f (frames), e.g. 1m or 10f";
        if let Some(v) = s.strip_suffix('m') {
            let m: f64 = v
                .trim()
                .parse()
                .map_err(|_| format!("'{s}' is not a delta: {hint}"))?;
            if !(m.is_finite() && m > 0.0) {
                return Err(format!("'{s}': a delta in metres must be positive"));
            }
            Ok(RpeDelta::Metres(m))
        } else if let Some(v) = s.strip_suffix('f') {
            let n: usize = v
                .trim()
                .parse()
                .map_err(|_| format!("'{s}' is not a delta: {hint} (frames are whole numbers)"))?;
            if n == 0 {
                return Err(format!("'{s}': a delta in frames must be at least 1"));
            }
            Ok(RpeDelta::Frames(n))
        } else {
            Err(format!("'{s}' has no unit: {hint}"))
        }
    }
}

/// Consecutive or all pose pairs for the RPE (`evo_rpe --all_pairs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum RpePairs {
    /// Non-overlapping pairs, each starting where the previous one ended
    /// (evo's default).
    #[default]
    Consecutive,
    /// Every pose that has a partner at the delta (within the tolerance
    /// for metres) starts a pair.
    All,
}

/// Which trajectory's poses choose the RPE pairs
/// (`evo_rpe --pairs_from_reference`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PairsFrom {
    /// The (aligned) estimate, evo's default.
    #[default]
    Estimate,
    /// The reference.
    Reference,
}

/// Settings of the RPE.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RpeConfig {
    /// Pair spacing.
    pub delta: RpeDelta,
    /// Consecutive or all pairs.
    pub pairs: RpePairs,
    /// Relative tolerance of a delta in metres in [`RpePairs::All`] mode.
    pub rel_delta_tol: f64,
    /// The trajectory whose path chooses the pairs.
    pub pairs_from: PairsFrom,
}

impl Default for RpeConfig {
    /// evo_rpe's defaults: one frame, consecutive pairs, from the estimate.
    fn default() -> Self {
        RpeConfig {
            delta: RpeDelta::Frames(1),
            pairs: RpePairs::Consecutive,
            rel_delta_tol: DEFAULT_REL_DELTA_TOL,
            pairs_from: PairsFrom::Estimate,
        }
    }
}

/// Settings of [`evaluate_trajectories`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajEvalConfig {
    /// Largest time difference of associated poses, seconds.
    pub max_diff_s: f64,
    /// Added to the estimate's timestamps before associating, seconds.
    pub offset_s: f64,
    /// Alignment of the estimate onto the reference.
    pub align: AlignMode,
    /// The RPE, or `None` for the APE only.
    pub rpe: Option<RpeConfig>,
}

impl Default for TrajEvalConfig {
    /// evo's defaults: 0.01 s, no offset, no alignment, RPE over one frame.
    fn default() -> Self {
        TrajEvalConfig {
            max_diff_s: DEFAULT_MAX_DIFF_S,
            offset_s: 0.0,
            align: AlignMode::None,
            rpe: Some(RpeConfig::default()),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
