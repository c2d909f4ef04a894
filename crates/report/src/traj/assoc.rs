//! Timestamp association of two trajectories (evo/core/sync.py).

use super::*;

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
