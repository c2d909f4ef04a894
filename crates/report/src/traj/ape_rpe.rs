//! The APE and RPE, translation part, and their statistics
//! (evo/core/metrics.py, evo/core/filters.py).

use super::*;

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
