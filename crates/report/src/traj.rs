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

mod stages;

pub use stages::{
    StageAte, rotation_rmse_deg, stage_ate_scattered, stage_ate_table, stage_ate_trajectory,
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

/// Poses of two trajectories matched by timestamp.
#[derive(Clone, Debug, PartialEq)]
pub struct Association {
    /// `(reference index, estimate index)` of every pair, in the order of
    /// the trajectory with fewer poses.
    pub pairs: Vec<(usize, usize)>,
    /// The reference timestamp of each pair, seconds.
    pub times_s: Vec<f64>,
    /// The largest time difference of a pair (after the offset), seconds.
    pub max_abs_dt_s: f64,
    /// The reference pose of each pair.
    pub reference: Vec<Pose>,
    /// The estimated pose of each pair.
    pub estimate: Vec<Pose>,
}

/// Index of the first element of `stamps + offset` nearest to `t`, and its
/// absolute difference (numpy's `argmin(abs(stamps + offset - t))`, which
/// returns the first of equal minima). `stamps` is sorted and not empty.
fn nearest(stamps: &[f64], offset: f64, t: f64) -> (usize, f64) {
    let at = |j: usize| stamps[j] + offset - t;
    let p = stamps.partition_point(|&s| s + offset - t < 0.0);
    let mut best = if p == stamps.len() || (p > 0 && at(p - 1).abs() <= at(p).abs()) {
        p - 1
    } else {
        p
    };
    // Equal shifted stamps (rounding): numpy takes the first.
    while best > 0 && stamps[best - 1] + offset == stamps[best] + offset {
        best -= 1;
    }
    (best, at(best).abs())
}

/// Match the poses of `reference` and `estimate` by timestamp, as evo's
/// `associate_trajectories` does by default (`SyncMethod.nearest_time`;
/// evo/core/sync.py):
///
/// - the trajectory with *fewer* poses is walked pose by pose (the
///   estimate when both have as many); the other one is searched;
/// - each of its poses is paired with the pose of the other trajectory
///   whose timestamp is nearest (the first on a tie), if the difference is
///   at most `max_diff_s`; otherwise it is dropped;
/// - `offset_s` is added to the estimate's timestamps (evo's `--t_offset`).
///
/// The pairing is not forced one-to-one: two poses of the sparser
/// trajectory may share their nearest partner, as in evo.
pub fn associate(
    reference: &Trajectory,
    estimate: &Trajectory,
    max_diff_s: f64,
    offset_s: f64,
) -> Result<Association, TrajEvalError> {
    if !max_diff_s.is_finite() || max_diff_s < 0.0 {
        return Err(TrajEvalError::InvalidConfig(format!(
            "the maximum time difference must be a finite number >= 0 s, not {max_diff_s}"
        )));
    }
    if !offset_s.is_finite() {
        return Err(TrajEvalError::InvalidConfig(format!(
            "the time offset must be finite, not {offset_s}"
        )));
    }
    let (Some((ref_t0, ref_t1)), Some((est_t0, est_t1))) = (reference.span_s(), estimate.span_s())
    else {
        return Err(TrajEvalError::Empty {
            which: if reference.is_empty() {
                "reference"
            } else {
                "estimate"
            },
        });
    };
    let (t_ref, t_est) = (reference.times_s(), estimate.times_s());
    // evo: `second_longer = traj_2.num_poses > traj_1.num_poses`.
    let est_longer = estimate.len() > reference.len();
    let mut pairs = Vec::new();
    let mut max_abs_dt_s: f64 = 0.0;
    if est_longer {
        // Walk the reference; search the estimate shifted by +offset.
        for (i, &t) in t_ref.iter().enumerate() {
            let (j, d) = nearest(t_est, offset_s, t);
            if d <= max_diff_s {
                pairs.push((i, j));
                max_abs_dt_s = max_abs_dt_s.max(d);
            }
        }
    } else {
        // Walk the estimate; search the reference shifted by -offset.
        for (j, &t) in t_est.iter().enumerate() {
            let (i, d) = nearest(t_ref, -offset_s, t);
            if d <= max_diff_s {
                pairs.push((i, j));
                max_abs_dt_s = max_abs_dt_s.max(d);
            }
        }
    }
    if pairs.is_empty() {
        return Err(TrajEvalError::NoMatches {
            max_diff_s,
            offset_s,
            n_ref: reference.len(),
            n_est: estimate.len(),
            ref_t0,
            ref_t1,
            est_t0,
            est_t1,
        });
    }
    Ok(Association {
        times_s: pairs.iter().map(|&(i, _)| t_ref[i]).collect(),
        reference: pairs.iter().map(|&(i, _)| reference.poses()[i]).collect(),
        estimate: pairs.iter().map(|&(_, j)| estimate.poses()[j]).collect(),
        max_abs_dt_s,
        pairs,
    })
}

/// A similarity transform `x -> scale · rotation · x + translation` that
/// maps the estimate onto the reference.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Alignment {
    /// SE(3) or Sim(3).
    pub mode: AlignMode,
    /// The rotation, row-major.
    #[serde(serialize_with = "ser_matrix3")]
    pub rotation: Matrix3<f64>,
    /// The translation, metres.
    #[serde(serialize_with = "ser_vector3")]
    pub translation_m: Vector3<f64>,
    /// The scale (1 for SE(3)).
    pub scale: f64,
    /// Pose pairs it was estimated from.
    pub n_pairs: usize,
}

fn ser_matrix3<S: serde::Serializer>(m: &Matrix3<f64>, s: S) -> Result<S::Ok, S::Error> {
    let rows: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
    serde::Serialize::serialize(&rows, s)
}

fn ser_vector3<S: serde::Serializer>(v: &Vector3<f64>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&[v.x, v.y, v.z], s)
}

impl Alignment {
    /// Apply to a pose as evo's `PosePath3D.align` does: scale the
    /// position, then left-multiply by `(rotation, translation)`, so the
    /// position becomes `R·(s·t) + t_a` and the orientation `R·R_p`.
    pub fn apply(&self, pose: &Pose) -> Pose {
        let r =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rotation));
        let t = self.rotation * (self.scale * pose.translation.vector) + self.translation_m;
        Pose::from_parts(t.into(), r * pose.rotation)
    }

    /// The rotation as an axis (unit) and angle in degrees; `None` for the
    /// identity.
    pub fn axis_angle_deg(&self) -> Option<([f64; 3], f64)> {
        let r = Rotation3::from_matrix_unchecked(self.rotation);
        r.axis_angle()
            .map(|(a, ang)| ([a.x, a.y, a.z], ang.to_degrees()))
    }
}

/// The least-squares similarity that maps the points `from` onto `to`
/// (Umeyama, IEEE PAMI 1991), as evo's `umeyama_alignment` computes it
/// (evo/core/geometry.py): centroids (eq. 34-35), the variance of `from`
/// (eq. 36), the covariance `1/n Σ (y-ȳ)(x-x̄)ᵀ` (eq. 38), its SVD
/// `U D Vᵀ`, `S = diag(1, 1, ±1)` for a proper rotation (eq. 43),
/// `R = U S Vᵀ` (eq. 40), `c = tr(D S) / σ²ₓ` with scale (eq. 42), else 1,
/// and `t = ȳ - c R x̄` (eq. 41).
///
/// Fails with fewer than [`MIN_POSES_FOR_ALIGNMENT`] points, or when fewer
/// than two singular values exceed machine epsilon (evo's rank test).
pub fn umeyama(
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
    mode: AlignMode,
) -> Result<Alignment, TrajEvalError> {
    let n = from.len().min(to.len());
    if from.len() != to.len() {
        return Err(TrajEvalError::InvalidConfig(format!(
            "Umeyama alignment needs as many points in both sets, not {} and {}",
            from.len(),
            to.len()
        )));
    }
    if mode == AlignMode::None {
        return Ok(Alignment {
            mode,
            rotation: Matrix3::identity(),
            translation_m: Vector3::zeros(),
            scale: 1.0,
            n_pairs: n,
        });
    }
    if n < MIN_POSES_FOR_ALIGNMENT {
        return Err(TrajEvalError::TooFewForAlignment { mode, n });
    }
    let nf = n as f64;
    let mean_x = from.iter().sum::<Vector3<f64>>() / nf;
    let mean_y = to.iter().sum::<Vector3<f64>>() / nf;
    let sigma_x = from
        .iter()
        .map(|x| (x - mean_x).norm_squared())
        .sum::<f64>()
        / nf;
    let mut outer = Matrix3::<f64>::zeros();
    for (x, y) in from.iter().zip(to) {
        outer += (y - mean_y) * (x - mean_x).transpose();
    }
    let cov = outer / nf;
    // The general (Golub-Kahan) SVD, as LAPACK's; nalgebra's fixed-size
    // 3x3 SVD goes through the eigenvectors of CᵀC, which loses precision.
    let svd = DMatrix::from_column_slice(3, 3, cov.as_slice()).svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(TrajEvalError::Degenerate { mode, n });
    };
    let d = svd.singular_values;
    if d.iter().filter(|s| **s > f64::EPSILON).count() < 2 {
        return Err(TrajEvalError::Degenerate { mode, n });
    }
    let u = Matrix3::from_fn(|r, c| u[(r, c)]);
    let v_t = Matrix3::from_fn(|r, c| v_t[(r, c)]);
    // Singular values come sorted in descending order: flip the last.
    let mut s = Vector3::new(1.0, 1.0, 1.0);
    if u.determinant() * v_t.determinant() < 0.0 {
        s.z = -1.0;
    }
    let rotation = u * Matrix3::from_diagonal(&s) * v_t;
    let scale = if mode == AlignMode::Sim3 {
        (d[0] * s.x + d[1] * s.y + d[2] * s.z) / sigma_x
    } else {
        1.0
    };
    let translation_m = mean_y - scale * (rotation * mean_x);
    Ok(Alignment {
        mode,
        rotation,
        translation_m,
        scale,
        n_pairs: n,
    })
}

/// The APE, translation part, of associated poses: `|t_est - t_ref|` per
/// pair (the norm of the translation of `P_ref⁻¹ · P_est`), as evo's `APE`
/// with `PoseRelation.translation_part`.
pub fn ape_translation(reference: &[Pose], estimate: &[Pose]) -> Vec<f64> {
    reference
        .iter()
        .zip(estimate)
        .map(|(q, p)| (p.translation.vector - q.translation.vector).norm())
        .collect()
}

/// The index pairs of the RPE, chosen on `poses`, as evo's
/// `id_pairs_from_delta` (evo/core/filters.py):
///
/// - frames, consecutive: `(0, d), (d, 2d), ...`; all: `(i, i + d)` for
///   every `i`;
/// - metres, consecutive (`filter_pairs_by_path`): a pair starts at the
///   first pose; walk the path adding each step's length, and where the
///   sum first reaches `delta` the pair ends, the next one starts and the
///   sum restarts from zero. The pairs do not overlap and the path left
///   after the last pair is unused. (The evo sources of before 2024 did not
///   start a pair at the first pose, so their first pair began where the
///   path first reached `delta`; evo 1.38, which produced the figures this
///   is tested against, starts at the first pose: on TUM fr1/xyz with
///   1 m the older rule gives an rmse of 0.022612 m instead of evo's
///   0.022563 m.)
/// - metres, all: for each pose `i`, the later pose `j` whose path
///   distance from `i` is nearest to `delta` (the first on a tie), kept
///   when it is within `rel_delta_tol · delta`.
///
/// Fails when no pair is found, saying how long the path is.
pub fn rpe_pairs(
    poses: &[Pose],
    delta: RpeDelta,
    pairs: RpePairs,
    rel_delta_tol: f64,
) -> Result<Vec<(usize, usize)>, TrajEvalError> {
    let n = poses.len();
    let path_m = || {
        poses
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum::<f64>()
    };
    let out: Vec<(usize, usize)> = match (delta, pairs) {
        (RpeDelta::Frames(0), _) => {
            return Err(TrajEvalError::InvalidConfig(
                "a delta in frames must be at least 1".into(),
            ));
        }
        (RpeDelta::Frames(d), RpePairs::Consecutive) => {
            let ids: Vec<usize> = (0..n).step_by(d).collect();
            ids.windows(2).map(|w| (w[0], w[1])).collect()
        }
        (RpeDelta::Frames(d), RpePairs::All) => {
            (0..n).filter(|i| i + d < n).map(|i| (i, i + d)).collect()
        }
        (RpeDelta::Metres(m), _) if !(m.is_finite() && m > 0.0) => {
            return Err(TrajEvalError::InvalidConfig(format!(
                "a delta in metres must be positive, not {m}"
            )));
        }
        (RpeDelta::Metres(m), RpePairs::Consecutive) => {
            let mut out = Vec::new();
            let mut start = 0;
            let mut current = 0.0;
            for (end, w) in poses.windows(2).enumerate().map(|(k, w)| (k + 1, w)) {
                current += (w[1].translation.vector - w[0].translation.vector).norm();
                if current >= m {
                    out.push((start, end));
                    start = end;
                    current = 0.0;
                }
            }
            out
        }
        (RpeDelta::Metres(m), RpePairs::All) => {
            let tol = m * rel_delta_tol;
            let mut dist = Vec::with_capacity(n);
            let mut acc = 0.0;
            for (k, p) in poses.iter().enumerate() {
                if k > 0 {
                    acc += (p.translation.vector - poses[k - 1].translation.vector).norm();
                }
                dist.push(acc);
            }
            let mut out = Vec::new();
            for i in 0..n.saturating_sub(1) {
                // numpy: argmin(|dist[i+1:] - dist[i] - delta|); the
                // differences are sorted, so look around the crossing.
                let from_here = |j: usize| dist[j] - dist[i] - m;
                let tail = &dist[i + 1..];
                let p = i + 1 + tail.partition_point(|&d| d - dist[i] - m < 0.0);
                let mut best =
                    if p == n || (p > i + 1 && from_here(p - 1).abs() <= from_here(p).abs()) {
                        p - 1
                    } else {
                        p
                    };
                while best > i + 1 && from_here(best - 1).abs() == from_here(best).abs() {
                    best -= 1;
                }
                if from_here(best).abs() <= tol {
                    out.push((i, best));
                }
            }
            out
        }
    };
    if out.is_empty() {
        let reason = match (delta, pairs) {
            (RpeDelta::Frames(d), _) => format!(
                "{n} associated poses, but a pair needs {} (the delta plus one)",
                d + 1
            ),
            (RpeDelta::Metres(m), RpePairs::Consecutive) => format!(
                "the path of the {n} associated poses is {:.4} m long, shorter than the delta ({m} m)",
                path_m()
            ),
            (RpeDelta::Metres(_), RpePairs::All) => format!(
                "the path of the {n} associated poses is {:.4} m long, and no two poses are the delta apart along it (tolerance {:.0} %)",
                path_m(),
                rel_delta_tol * 100.0
            ),
        };
        return Err(TrajEvalError::NoRpePairs { delta, reason });
    }
    Ok(out)
}

/// The RPE, translation part, of each pair `(i, j)`: the norm of the
/// translation of `E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)`, with `Q` the reference
/// and `P` the estimate (evo's `RPE.rpe_base`, after the TUM RGB-D
/// benchmark).
pub fn rpe_translation(
    reference: &[Pose],
    estimate: &[Pose],
    pairs: &[(usize, usize)],
) -> Vec<f64> {
    pairs
        .iter()
        .map(|&(i, j)| {
            let q = reference[i].inverse() * reference[j];
            let p = estimate[i].inverse() * estimate[j];
            (q.inverse() * p).translation.vector.norm()
        })
        .collect()
}

/// Statistics of a set of errors, as evo reports them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PoseErrorStats {
    /// Number of errors (pose pairs).
    pub n: usize,
    /// Root mean square.
    pub rmse: f64,
    /// Mean.
    pub mean: f64,
    /// Median (numpy's: the mean of the two middle values for an even n).
    pub median: f64,
    /// Population standard deviation (numpy's `std`, ddof = 0).
    pub std: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// Sum of squares.
    pub sse: f64,
}

impl PoseErrorStats {
    /// The statistics of `errors`; `None` when empty or containing NaN.
    pub fn of(errors: &[f64]) -> Option<Self> {
        let median = median(errors)?;
        let n = errors.len();
        let nf = n as f64;
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / nf;
        let var = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / nf;
        Some(PoseErrorStats {
            n,
            rmse: (sse / nf).sqrt(),
            mean,
            median,
            std: var.sqrt(),
            min: errors.iter().copied().fold(f64::INFINITY, f64::min),
            max: errors.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            sse,
        })
    }
}

/// The association of a [`TrajEvaluation`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AssociationSummary {
    /// Pose pairs found.
    pub n_pairs: usize,
    /// The allowed time difference, seconds.
    pub max_diff_s: f64,
    /// The offset added to the estimate's timestamps, seconds.
    pub offset_s: f64,
    /// The largest time difference of a pair, seconds.
    pub max_abs_dt_s: f64,
}

/// The RPE of a [`TrajEvaluation`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RpeResult {
    /// Pair spacing.
    pub delta: RpeDelta,
    /// Consecutive or all pairs.
    pub pairs: RpePairs,
    /// The trajectory whose path chose the pairs.
    pub pairs_from: PairsFrom,
    /// Translation part, metres.
    pub translation_m: PoseErrorStats,
    /// The pairs, as indices into the associated poses.
    #[serde(skip)]
    pub index_pairs: Vec<(usize, usize)>,
    /// The error of each pair, metres.
    #[serde(skip)]
    pub errors_m: Vec<f64>,
}

/// Everything [`evaluate_trajectories`] finds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrajEvaluation {
    /// Poses of the reference trajectory.
    pub n_reference: usize,
    /// Poses of the estimated trajectory.
    pub n_estimate: usize,
    /// How the poses were matched.
    pub association: AssociationSummary,
    /// The transform applied to the estimate (`None` without alignment).
    pub alignment: Option<Alignment>,
    /// APE, translation part, metres.
    pub ape_translation_m: PoseErrorStats,
    /// RPE, translation part (`None` when not asked for).
    pub rpe: Option<RpeResult>,
    /// Reference timestamp of each associated pair, seconds.
    #[serde(skip)]
    pub times_s: Vec<f64>,
    /// Associated reference poses.
    #[serde(skip)]
    pub reference: Vec<Pose>,
    /// Associated estimated poses, after the alignment.
    #[serde(skip)]
    pub estimate: Vec<Pose>,
    /// APE of each pair, metres.
    #[serde(skip)]
    pub ape_errors_m: Vec<f64>,
}

/// Associate, align, and compute the APE and RPE (translation parts) of
/// `estimate` against `reference`, as `evo_ape` and `evo_rpe` do with the
/// same settings (the RPE on the aligned estimate, as `evo_rpe -a`).
pub fn evaluate_trajectories(
    reference: &Trajectory,
    estimate: &Trajectory,
    cfg: &TrajEvalConfig,
) -> Result<TrajEvaluation, TrajEvalError> {
    let assoc = associate(reference, estimate, cfg.max_diff_s, cfg.offset_s)?;
    let n = assoc.pairs.len();
    let alignment = match cfg.align {
        AlignMode::None => None,
        mode => {
            let from: Vec<Vector3<f64>> = assoc
                .estimate
                .iter()
                .map(|p| p.translation.vector)
                .collect();
            let to: Vec<Vector3<f64>> = assoc
                .reference
                .iter()
                .map(|p| p.translation.vector)
                .collect();
            Some(umeyama(&from, &to, mode)?)
        }
    };
    let est: Vec<Pose> = match &alignment {
        Some(a) => assoc.estimate.iter().map(|p| a.apply(p)).collect(),
        None => assoc.estimate.clone(),
    };
    let ape = ape_translation(&assoc.reference, &est);
    let ape_stats = PoseErrorStats::of(&ape).ok_or_else(|| {
        TrajEvalError::InvalidConfig("the APE is not finite (NaN in a pose)".into())
    })?;
    let rpe = match cfg.rpe {
        None => None,
        Some(rc) => {
            let on = match rc.pairs_from {
                PairsFrom::Estimate => &est,
                PairsFrom::Reference => &assoc.reference,
            };
            let index_pairs = rpe_pairs(on, rc.delta, rc.pairs, rc.rel_delta_tol)?;
            let errors_m = rpe_translation(&assoc.reference, &est, &index_pairs);
            let stats = PoseErrorStats::of(&errors_m).ok_or_else(|| {
                TrajEvalError::InvalidConfig("the RPE is not finite (NaN in a pose)".into())
            })?;
            Some(RpeResult {
                delta: rc.delta,
                pairs: rc.pairs,
                pairs_from: rc.pairs_from,
                translation_m: stats,
                index_pairs,
                errors_m,
            })
        }
    };
    Ok(TrajEvaluation {
        n_reference: reference.len(),
        n_estimate: estimate.len(),
        association: AssociationSummary {
            n_pairs: n,
            max_diff_s: cfg.max_diff_s,
            offset_s: cfg.offset_s,
            max_abs_dt_s: assoc.max_abs_dt_s,
        },
        alignment,
        ape_translation_m: ape_stats,
        rpe,
        times_s: assoc.times_s,
        reference: assoc.reference,
        estimate: est,
        ape_errors_m: ape,
    })
}

impl TrajEvaluation {
    /// The result as text: the association, the alignment found, and the
    /// statistics of the APE and RPE (metres, six decimals like evo).
    pub fn table(&self) -> String {
        let a = &self.association;
        let mut items = vec![
            (
                "poses".to_string(),
                format!(
                    "reference {}, estimate {}",
                    self.n_reference, self.n_estimate
                ),
            ),
            (
                "associated".to_string(),
                format!(
                    "{} pairs (max diff {} s, offset {} s; largest |dt| {:.6} s)",
                    a.n_pairs, a.max_diff_s, a.offset_s, a.max_abs_dt_s
                ),
            ),
        ];
        match &self.alignment {
            None => items.push(("alignment".into(), "none".into())),
            Some(al) => {
                items.push((
                    "alignment".into(),
                    format!(
                        "{} Umeyama on {} pairs, estimate -> reference: x' = s R x + t",
                        al.mode, al.n_pairs
                    ),
                ));
                let m = &al.rotation;
                items.push((
                    "R".into(),
                    format!(
                        "[{:.6} {:.6} {:.6}; {:.6} {:.6} {:.6}; {:.6} {:.6} {:.6}]",
                        m[(0, 0)],
                        m[(0, 1)],
                        m[(0, 2)],
                        m[(1, 0)],
                        m[(1, 1)],
                        m[(1, 2)],
                        m[(2, 0)],
                        m[(2, 1)],
                        m[(2, 2)]
                    ),
                ));
                if let Some((axis, deg)) = al.axis_angle_deg() {
                    items.push((
                        "rotation".into(),
                        format!(
                            "{deg:.4} deg about [{:.6} {:.6} {:.6}]",
                            axis[0], axis[1], axis[2]
                        ),
                    ));
                }
                let t = al.translation_m;
                items.push(("t".into(), format!("[{:.6} {:.6} {:.6}] m", t.x, t.y, t.z)));
                items.push(("s".into(), format!("{:.6}", al.scale)));
            }
        }
        let mut out = section(
            "Trajectory evaluation (translation part, metres, as evo computes it)",
            &items,
        );
        out.push('\n');
        let mut t = Table::new(&[
            "metric", "pairs", "rmse", "mean", "median", "std", "min", "max",
        ]);
        let row = |name: String, s: &PoseErrorStats| {
            let f = |v: f64| format!("{v:.6}");
            vec![
                name,
                s.n.to_string(),
                f(s.rmse),
                f(s.mean),
                f(s.median),
                f(s.std),
                f(s.min),
                f(s.max),
            ]
        };
        t.row(row("APE".into(), &self.ape_translation_m));
        if let Some(r) = &self.rpe {
            let from = match r.pairs_from {
                PairsFrom::Estimate => "estimate",
                PairsFrom::Reference => "reference",
            };
            let mode = match r.pairs {
                RpePairs::Consecutive => "consecutive",
                RpePairs::All => "all pairs",
            };
            t.row(row(
                format!("RPE (delta {}, {mode}, from the {from})", r.delta),
                &r.translation_m,
            ));
        }
        out.push_str(&t.render(2));
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, Unit};

    fn traj(times: &[f64], poses: Vec<Pose>) -> Trajectory {
        Trajectory::new(times.to_vec(), poses).unwrap()
    }

    fn at(x: f64, y: f64, z: f64) -> Pose {
        Pose::translation(x, y, z)
    }

    /// A wiggly 3D curve with changing orientation (not planar).
    fn curve(n: usize) -> Vec<Pose> {
        (0..n)
            .map(|k| {
                let s = k as f64 * 0.1;
                let t = Translation3::new(
                    s.cos() * 2.0,
                    (1.3 * s).sin(),
                    0.3 * s + 0.2 * (3.0 * s).sin(),
                );
                let r = UnitQuaternion::from_euler_angles(0.1 * s, -0.2 * s, 0.3 * s.sin());
                Pose::from_parts(t, r)
            })
            .collect()
    }

    fn known_transform() -> (Matrix3<f64>, Vector3<f64>) {
        let axis = Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8));
        let r = Rotation3::from_axis_angle(&axis, 1.1);
        (*r.matrix(), Vector3::new(4.0, -2.5, 0.75))
    }

    #[test]
    fn umeyama_recovers_a_known_se3_exactly() {
        let truth = curve(200);
        let (r, t) = known_transform();
        // est = T⁻¹ · truth, so the alignment est -> truth is T.
        let a_true = Alignment {
            mode: AlignMode::Se3,
            rotation: r,
            translation_m: t,
            scale: 1.0,
            n_pairs: 0,
        };
        let from: Vec<Vector3<f64>> = truth
            .iter()
            .map(|p| r.transpose() * (p.translation.vector - t))
            .collect();
        let to: Vec<Vector3<f64>> = truth.iter().map(|p| p.translation.vector).collect();
        let a = umeyama(&from, &to, AlignMode::Se3).unwrap();
        assert!((a.rotation - r).abs().max() < 1e-9, "{}", a.rotation - r);
        assert!((a.translation_m - t).abs().max() < 1e-9);
        assert_eq!(a.scale, 1.0);
        // Applying it maps the points back.
        for (x, y) in from.iter().zip(&to) {
            let p = a.apply(&Pose::from_parts((*x).into(), UnitQuaternion::identity()));
            assert!((p.translation.vector - y).norm() < 1e-9);
            let q = a_true.apply(&Pose::from_parts((*x).into(), UnitQuaternion::identity()));
            assert!((q.translation.vector - y).norm() < 1e-9);
        }
    }

    #[test]
    fn umeyama_recovers_a_known_sim3_exactly() {
        let truth = curve(150);
        let (r, t) = known_transform();
        let s = 0.37;
        let from: Vec<Vector3<f64>> = truth
            .iter()
            .map(|p| r.transpose() * (p.translation.vector - t) / s)
            .collect();
        let to: Vec<Vector3<f64>> = truth.iter().map(|p| p.translation.vector).collect();
        let a = umeyama(&from, &to, AlignMode::Sim3).unwrap();
        assert!((a.rotation - r).abs().max() < 1e-9);
        assert!((a.translation_m - t).abs().max() < 1e-9);
        assert!((a.scale - s).abs() < 1e-9, "scale {}", a.scale);
        // SE(3) on the same points gets the scale wrong, so it cannot be exact.
        let b = umeyama(&from, &to, AlignMode::Se3).unwrap();
        assert!((b.translation_m - t).norm() > 1e-3);
    }

    #[test]
    fn umeyama_handles_a_reflection_and_planar_points() {
        // Planar points (z = 0) and a rotation of 180 degrees about z: the
        // covariance has rank 2, the determinant test picks a rotation.
        let from: Vec<Vector3<f64>> = (0..20)
            .map(|k| Vector3::new(k as f64 * 0.1, (k as f64 * 0.7).sin(), 0.0))
            .collect();
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        let to: Vec<Vector3<f64>> = from.iter().map(|x| rz * x).collect();
        let a = umeyama(&from, &to, AlignMode::Se3).unwrap();
        assert!((a.rotation.determinant() - 1.0).abs() < 1e-12);
        assert!((a.rotation - rz.matrix()).abs().max() < 1e-9);
    }

    #[test]
    fn umeyama_needs_three_points_and_a_plane() {
        let p = |x: f64| Vector3::new(x, 2.0 * x, 0.0);
        let e = umeyama(&[p(0.0), p(1.0)], &[p(0.0), p(1.0)], AlignMode::Se3).unwrap_err();
        assert_eq!(
            e,
            TrajEvalError::TooFewForAlignment {
                mode: AlignMode::Se3,
                n: 2
            }
        );
        assert!(e.to_string().contains("at least 3"), "{e}");
        let line = [p(0.0), p(1.0), p(2.0), p(3.0)];
        let e = umeyama(&line, &line, AlignMode::Sim3).unwrap_err();
        assert!(matches!(e, TrajEvalError::Degenerate { n: 4, .. }), "{e}");
    }

    #[test]
    fn ate_of_a_trajectory_against_itself_is_zero() {
        let times: Vec<f64> = (0..120).map(|k| 100.0 + k as f64 * 0.033).collect();
        let t = traj(&times, curve(120));
        for align in [AlignMode::None, AlignMode::Se3, AlignMode::Sim3] {
            let cfg = TrajEvalConfig {
                align,
                rpe: Some(RpeConfig {
                    delta: RpeDelta::Metres(0.5),
                    ..RpeConfig::default()
                }),
                ..TrajEvalConfig::default()
            };
            let ev = evaluate_trajectories(&t, &t, &cfg).unwrap();
            assert_eq!(ev.association.n_pairs, 120);
            assert!(
                ev.ape_translation_m.max < 1e-9,
                "{align:?}: {:?}",
                ev.ape_translation_m
            );
            let rpe = ev.rpe.unwrap();
            assert!(rpe.translation_m.n > 0);
            assert!(rpe.translation_m.max < 1e-9);
            if let Some(a) = ev.alignment {
                assert!((a.rotation - Matrix3::identity()).abs().max() < 1e-9);
                assert!(a.translation_m.norm() < 1e-9 && (a.scale - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn se3_alignment_removes_a_rigid_offset_of_the_estimate() {
        let times: Vec<f64> = (0..100).map(|k| k as f64 * 0.1).collect();
        let truth = curve(100);
        let (r, t) = known_transform();
        let iso = Pose::from_parts(t.into(), UnitQuaternion::from_matrix(&r));
        let est: Vec<Pose> = truth.iter().map(|p| iso * p).collect();
        let (gt, est) = (traj(&times, truth), traj(&times, est));
        let none = evaluate_trajectories(&gt, &est, &TrajEvalConfig::default()).unwrap();
        assert!(none.ape_translation_m.rmse > 1.0);
        // RPE is invariant under a rigid transform of the whole estimate.
        assert!(none.rpe.as_ref().unwrap().translation_m.max < 1e-9);
        let cfg = TrajEvalConfig {
            align: AlignMode::Se3,
            ..TrajEvalConfig::default()
        };
        let se3 = evaluate_trajectories(&gt, &est, &cfg).unwrap();
        assert!(se3.ape_translation_m.max < 1e-9);
    }

    #[test]
    fn association_is_nearest_within_max_diff_from_the_sparser_side() {
        // Reference at 100 Hz, estimate at irregular times.
        let rt: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
        let gt = traj(&rt, rt.iter().map(|&t| at(t, 0.0, 0.0)).collect());
        let et = [0.0031, 0.0049, 0.2, 0.5051, 0.90, 5.0];
        let est = traj(&et, et.iter().map(|&t| at(t, 1.0, 0.0)).collect());
        let a = associate(&gt, &est, 0.01, 0.0).unwrap();
        // 0.0031 -> 0.00, 0.0049 -> 0.00 (shared, as in evo), 0.2 -> 0.20,
        // 0.5051 -> 0.51, 0.9 -> 0.90; 5.0 has nothing within 0.01 s.
        assert_eq!(a.pairs, vec![(0, 0), (0, 1), (20, 2), (51, 3), (90, 4)]);
        assert!((a.max_abs_dt_s - 0.0049).abs() < 1e-12);
        // A tighter max diff drops the far ones.
        let b = associate(&gt, &est, 0.004, 0.0).unwrap();
        assert_eq!(b.pairs, vec![(0, 0), (20, 2), (90, 4)]);
        // The offset moves the estimate's clock.
        let c = associate(&gt, &est, 0.001, 0.1).unwrap();
        assert_eq!(c.pairs, vec![(30, 2)]);
        // When the reference is the sparser, it is the one walked.
        let d = associate(&est, &gt, 0.004, 0.0).unwrap();
        assert_eq!(d.pairs, vec![(0, 0), (2, 20), (4, 90)]);
        // Exactly halfway: numpy's argmin takes the first.
        let e = traj(&[0.015], vec![at(0.0, 0.0, 0.0)]);
        let f = associate(&gt, &e, 0.01, 0.0).unwrap();
        let tie = (rt[1] - 0.015f64).abs() <= (rt[2] - 0.015f64).abs();
        assert_eq!(f.pairs, vec![(if tie { 1 } else { 2 }, 0)]);
    }

    #[test]
    fn no_timestamps_within_max_diff_is_a_clear_error() {
        let gt = traj(&[0.0, 1.0, 2.0], vec![at(0.0, 0.0, 0.0); 3]);
        let est = traj(&[10.0, 11.0], vec![at(0.0, 0.0, 0.0); 2]);
        let e = associate(&gt, &est, 0.01, 0.0).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("no timestamps within max-diff"), "{msg}");
        assert!(
            msg.contains("0.01 s") && msg.contains("--max-diff-s"),
            "{msg}"
        );
        assert!(associate(&gt, &est, -1.0, 0.0).is_err());
        assert!(associate(&gt, &est, f64::NAN, 0.0).is_err());
    }

    #[test]
    fn path_pairs_follow_evo() {
        // Poses every 0.25 m along x (exact in binary); 3.25 m of path.
        let poses: Vec<Pose> = (0..14).map(|k| at(k as f64 * 0.25, 0.0, 0.0)).collect();
        let p = rpe_pairs(&poses, RpeDelta::Metres(1.0), RpePairs::Consecutive, 0.1).unwrap();
        assert_eq!(p, vec![(0, 4), (4, 8), (8, 12)]);
        // A pair ends where the path first reaches the delta.
        let p = rpe_pairs(&poses, RpeDelta::Metres(1.1), RpePairs::Consecutive, 0.1).unwrap();
        assert_eq!(p, vec![(0, 5), (5, 10)]);
        let p = rpe_pairs(&poses, RpeDelta::Metres(3.25), RpePairs::Consecutive, 0.1).unwrap();
        assert_eq!(p, vec![(0, 13)]);
        let f = rpe_pairs(&poses, RpeDelta::Frames(5), RpePairs::Consecutive, 0.1).unwrap();
        assert_eq!(f, vec![(0, 5), (5, 10)]);
        let fa = rpe_pairs(&poses, RpeDelta::Frames(12), RpePairs::All, 0.1).unwrap();
        assert_eq!(fa, vec![(0, 12), (1, 13)]);
        let pa = rpe_pairs(&poses, RpeDelta::Metres(3.0), RpePairs::All, 0.1).unwrap();
        // Within the 10 % tolerance: 2.75 m from pose 2 to the last pose.
        assert_eq!(pa, vec![(0, 12), (1, 13), (2, 13)]);
        // A delta longer than the path gives no pair.
        let e = rpe_pairs(&poses, RpeDelta::Metres(3.5), RpePairs::Consecutive, 0.1).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("3.2500 m long") && msg.contains("3.5 m"),
            "{msg}"
        );
        let e = rpe_pairs(&poses, RpeDelta::Metres(10.0), RpePairs::All, 0.1).unwrap_err();
        assert!(matches!(e, TrajEvalError::NoRpePairs { .. }));
        let e = rpe_pairs(&poses, RpeDelta::Frames(14), RpePairs::Consecutive, 0.1).unwrap_err();
        assert!(e.to_string().contains("needs 15"), "{e}");
    }

    #[test]
    fn rpe_of_a_stretched_line_is_the_stretch() {
        // Identity orientations, the estimate 10 % too long along x.
        let times: Vec<f64> = (0..41).map(|k| k as f64).collect();
        let gt = traj(
            &times,
            (0..41).map(|k| at(k as f64 * 0.25, 0.0, 0.0)).collect(),
        );
        let est = traj(
            &times,
            (0..41).map(|k| at(k as f64 * 0.275, 0.0, 0.0)).collect(),
        );
        let cfg = TrajEvalConfig {
            rpe: Some(RpeConfig {
                delta: RpeDelta::Frames(4),
                ..RpeConfig::default()
            }),
            ..TrajEvalConfig::default()
        };
        let ev = evaluate_trajectories(&gt, &est, &cfg).unwrap();
        let r = ev.rpe.unwrap();
        assert_eq!(r.translation_m.n, 10);
        assert!((r.translation_m.mean - 0.1).abs() < 1e-12);
        assert!(r.translation_m.std < 1e-12);
        // Collinear positions leave the rotation undetermined.
        let cfg = TrajEvalConfig {
            align: AlignMode::Sim3,
            ..cfg
        };
        assert!(matches!(
            evaluate_trajectories(&gt, &est, &cfg),
            Err(TrajEvalError::Degenerate { .. })
        ));
    }

    #[test]
    fn sim3_alignment_removes_a_scale_error_and_se3_does_not() {
        // The estimate is the truth with all positions 10 % larger: the
        // RPE of a pair is 0.1 times its chord.
        let times: Vec<f64> = (0..80).map(|k| k as f64 * 0.1).collect();
        let truth = curve(80);
        let est: Vec<Pose> = truth
            .iter()
            .map(|p| Pose::from_parts((1.1 * p.translation.vector).into(), p.rotation))
            .collect();
        let chords: Vec<f64> = truth
            .windows(2)
            .map(|w| 0.1 * (w[1].translation.vector - w[0].translation.vector).norm())
            .collect();
        let (gt, est) = (traj(&times, truth), traj(&times, est));
        let ev = evaluate_trajectories(&gt, &est, &TrajEvalConfig::default()).unwrap();
        let r = ev.rpe.unwrap();
        assert_eq!(r.errors_m.len(), 79);
        for (e, c) in r.errors_m.iter().zip(&chords) {
            assert!((e - c).abs() < 1e-12, "{e} vs {c}");
        }
        let sim3 = TrajEvalConfig {
            align: AlignMode::Sim3,
            ..TrajEvalConfig::default()
        };
        let ev = evaluate_trajectories(&gt, &est, &sim3).unwrap();
        assert!(ev.ape_translation_m.max < 1e-9);
        assert!(ev.rpe.unwrap().translation_m.max < 1e-9);
        assert!((ev.alignment.unwrap().scale - 1.0 / 1.1).abs() < 1e-9);
        let se3 = TrajEvalConfig {
            align: AlignMode::Se3,
            ..TrajEvalConfig::default()
        };
        let ev = evaluate_trajectories(&gt, &est, &se3).unwrap();
        assert!(ev.ape_translation_m.rmse > 1e-3);
        assert!(ev.rpe.unwrap().translation_m.mean > 1e-3);
    }

    #[test]
    fn statistics_are_numpy_style() {
        let s = PoseErrorStats::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(s.n, 4);
        assert!((s.mean - 2.5).abs() < 1e-15);
        assert!((s.median - 2.5).abs() < 1e-15);
        assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-15);
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
        assert_eq!((s.min, s.max, s.sse), (1.0, 4.0, 30.0));
        assert!(PoseErrorStats::of(&[]).is_none());
    }

    #[test]
    fn delta_parses_metres_and_frames() {
        assert_eq!("1m".parse::<RpeDelta>(), Ok(RpeDelta::Metres(1.0)));
        assert_eq!("0.5 m".parse::<RpeDelta>(), Ok(RpeDelta::Metres(0.5)));
        assert_eq!("10f".parse::<RpeDelta>(), Ok(RpeDelta::Frames(10)));
        for bad in ["1", "m", "-1m", "0m", "0f", "1.5f", "1 s", "nanm"] {
            let e = bad.parse::<RpeDelta>().unwrap_err();
            assert!(!e.is_empty(), "{bad}");
        }
    }

    #[test]
    fn table_and_json_show_the_figures() {
        let times: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
        let gt = traj(&times, curve(50));
        let est = traj(
            &times,
            curve(50)
                .iter()
                .map(|p| Pose::translation(0.01, 0.0, 0.0) * p)
                .collect(),
        );
        let cfg = TrajEvalConfig {
            align: AlignMode::Sim3,
            ..TrajEvalConfig::default()
        };
        let ev = evaluate_trajectories(&gt, &est, &cfg).unwrap();
        let t = ev.table();
        assert!(t.contains("APE") && t.contains("RPE (delta 1 frame") && t.contains("Sim(3)"));
        assert!(
            t.contains("rmse") && t.contains("median") && t.contains("Sim(3) Umeyama"),
            "{t}"
        );
        let j: serde_json::Value = serde_json::to_value(&ev).unwrap();
        assert_eq!(j["alignment"]["mode"], "sim3");
        assert_eq!(j["rpe"]["delta"]["unit"], "frames");
        assert_eq!(j["ape_translation_m"]["n"], 50);
        assert!(j["alignment"]["rotation"][2][2].as_f64().unwrap() > 0.99);
    }
}
