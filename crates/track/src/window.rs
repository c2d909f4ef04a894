//! Windowed clustering (II-B): overlapping time windows over the accepted
//! device poses, k-means on their positions, and the most populated
//! cluster's centre as the window's estimate `Pw_j`.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use tagtwin_core::Pose;

use crate::cluster::{kmeans, mean_rotation};
use crate::error::TrackError;
use crate::observe::RawEstimate;

/// Which time a window's estimate is given.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WindowTime {
    /// The mean time of the winning cluster's members. The cluster's centre
    /// is where the device was at that time when it moved at a constant
    /// velocity, so a cluster holding the window's first or second half
    /// (which is what k-means finds in a window without outliers) gives no
    /// bias. The default.
    #[default]
    ClusterMean,
    /// The window's centre, as the paper's `Pw_j`: biased by up to a
    /// quarter of the distance moved in a window when the winning cluster
    /// is one end of it.
    Centre,
}

/// The time windows and the k-means in each.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindowConfig {
    /// Window length, s. Default 0.5 (15 frames at 30 Hz).
    pub length_s: f64,
    /// Time between window starts, s (at least 1 ms); windows overlap when
    /// it is below `length_s`. Default 0.1.
    pub step_s: f64,
    /// Clusters per window. Default 3: one for the estimates of the moment,
    /// room for two groups of outliers (e.g. a marker's pose flipped by the
    /// planar ambiguity).
    pub k: usize,
    /// Lloyd iterations at most. Default 100.
    pub max_iterations: usize,
    /// Windows with fewer accepted observations give no estimate. Default 3.
    pub min_observations: usize,
    /// Clusters whose centre lies within this distance of the most
    /// populated cluster's centre join it, m. Not in the paper: k-means
    /// splits even an outlier-free window into `k` parts, and the largest
    /// part of a noisy cloud is off the cloud's centre; merging the near
    /// parts keeps the outlier rejection and lessens that bias. On the sweep
    /// of `tests/synthetic.rs` (2.3 cm raw noise, outliers 20 cm and more
    /// off) 0.08 lowers the smoothed RMSE from 0.84 to 0.78 cm. Default 0:
    /// the paper's rule, the largest cluster alone.
    pub merge_radius_m: f64,
    /// Time of each window's estimate. Default [`WindowTime::ClusterMean`].
    pub time: WindowTime,
    /// Seed of the k-means++ draws; each window's generator is keyed by the
    /// seed and the window's members, so results do not depend on the
    /// order windows are processed in. Default 0.
    pub seed: u64,
}

impl Default for WindowConfig {
    fn default() -> Self {
        WindowConfig {
            length_s: 0.5,
            step_s: 0.1,
            k: 3,
            max_iterations: 100,
            min_observations: 3,
            merge_radius_m: 0.0,
            time: WindowTime::ClusterMean,
            seed: 0,
        }
    }
}

impl WindowConfig {
    /// Check the settings, naming the field that is wrong.
    pub fn validate(&self) -> Result<(), TrackError> {
        let bad = |field, value, expected| {
            Err(TrackError::InvalidConfig {
                field,
                value,
                expected,
            })
        };
        if !(self.length_s.is_finite() && self.length_s > 0.0) {
            return bad(
                "windows.length_s",
                self.length_s,
                "a positive number of seconds",
            );
        }
        if !(self.step_s.is_finite() && self.step_s >= 1e-3) {
            return bad("windows.step_s", self.step_s, "at least 0.001 s");
        }
        if self.k == 0 {
            return bad("windows.k", 0.0, "at least 1 cluster");
        }
        if !(self.merge_radius_m.is_finite() && self.merge_radius_m >= 0.0) {
            return bad(
                "windows.merge_radius_m",
                self.merge_radius_m,
                "a finite number >= 0",
            );
        }
        if self.min_observations == 0 {
            return bad("windows.min_observations", 0.0, "at least 1");
        }
        Ok(())
    }
}

/// One window's estimate (Fig. 3's orange dots).
#[derive(Clone, Debug, PartialEq)]
pub struct WindowEstimate {
    /// Window start, s.
    pub start_s: f64,
    /// Window end, s (inclusive).
    pub end_s: f64,
    /// Time of the estimate ([`WindowConfig::time`]), s.
    pub time_s: f64,
    /// `Pw_j` (the mean of the members) and their mean orientation.
    pub world_from_device: Pose,
    /// Accepted observations in the window.
    pub observations: usize,
    /// Indices (into the `raw` slice given) of the winning cluster's members
    /// (with the clusters merged into it).
    pub members: Vec<usize>,
    /// Sizes of all clusters, winning one included.
    pub cluster_sizes: Vec<usize>,
    /// RMS distance of the members from the centre, m.
    pub spread_m: f64,
    /// Covariance of the centre (the mean of the members) in `W`, m²,
    /// `Σ Σᵢ / n²`, when every member has one.
    pub position_covariance_m2: Option<nalgebra::Matrix3<f64>>,
}

fn window_rng(seed: u64, first: usize, last: usize) -> Xoshiro256PlusPlus {
    let mut z = seed
        ^ (first as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (last as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    Xoshiro256PlusPlus::seed_from_u64(z ^ (z >> 31))
}

/// The window estimates of the accepted observations in `raw` (rejected
/// ones are skipped), sorted by time; estimates within 1 µs of an
/// earlier one are dropped. Windows never straddle a stretch longer than
/// `max_gap_s` without accepted observations: they are laid out afresh
/// from the first observation after it.
pub fn window_estimates(
    raw: &[RawEstimate],
    cfg: &WindowConfig,
    max_gap_s: f64,
) -> Result<Vec<WindowEstimate>, TrackError> {
    cfg.validate()?;
    let mut accepted: Vec<usize> = (0..raw.len())
        .filter(|&i| raw[i].accepted() && raw[i].time_s.is_finite())
        .collect();
    accepted.sort_by(|&a, &b| raw[a].time_s.total_cmp(&raw[b].time_s).then(a.cmp(&b)));
    let times: Vec<f64> = accepted.iter().map(|&i| raw[i].time_s).collect();
    let mut out = Vec::new();
    let mut seg_start = 0;
    while seg_start < times.len() {
        let mut seg_end = seg_start + 1;
        while seg_end < times.len() && times[seg_end] - times[seg_end - 1] <= max_gap_s {
            seg_end += 1;
        }
        let (a, b) = (times[seg_start], times[seg_end - 1]);
        let n_windows = if b - a > cfg.length_s {
            ((b - a - cfg.length_s) / cfg.step_s).ceil() as usize + 1
        } else {
            1
        };
        let mut last_range = None;
        for j in 0..n_windows {
            let start = a + j as f64 * cfg.step_s;
            let end = start + cfg.length_s;
            let i0 = seg_start + times[seg_start..seg_end].partition_point(|&t| t < start);
            let i1 = seg_start + times[seg_start..seg_end].partition_point(|&t| t <= end);
            if i1 - i0 < cfg.min_observations || last_range == Some((i0, i1)) {
                continue;
            }
            last_range = Some((i0, i1));
            let ids = &accepted[i0..i1];
            if let Some(w) = estimate_window(raw, ids, start, end, cfg) {
                out.push(w);
            }
        }
        seg_start = seg_end;
    }
    out.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    out.dedup_by(|later, earlier| later.time_s - earlier.time_s < crate::pipeline::STEP_MERGE_S);
    Ok(out)
}

fn estimate_window(
    raw: &[RawEstimate],
    ids: &[usize],
    start: f64,
    end: f64,
    cfg: &WindowConfig,
) -> Option<WindowEstimate> {
    let points: Vec<Vector3<f64>> = ids
        .iter()
        .map(|&i| raw[i].world_from_device.translation.vector)
        .collect();
    let mut rng = window_rng(cfg.seed, *ids.first()?, *ids.last()?);
    let km = kmeans(&points, cfg.k, cfg.max_iterations, &mut rng);
    let c = km.largest()?;
    let joined: Vec<bool> = (0..km.centres.len())
        .map(|j| j == c || (km.centres[j] - km.centres[c]).norm() <= cfg.merge_radius_m)
        .collect();
    let mut members = Vec::new();
    let mut centre = Vector3::zeros();
    for (&i, &l) in ids.iter().zip(&km.labels) {
        if joined[l] {
            members.push(i);
            centre += raw[i].world_from_device.translation.vector;
        }
    }
    let n = members.len() as f64;
    centre /= n;
    let spread_m = (members
        .iter()
        .map(|&i| (raw[i].world_from_device.translation.vector - centre).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    let rotations: Vec<UnitQuaternion<f64>> = members
        .iter()
        .map(|&i| raw[i].world_from_device.rotation)
        .collect();
    let rotation = mean_rotation(&rotations)?;
    let time_s = match cfg.time {
        WindowTime::ClusterMean => members.iter().map(|&i| raw[i].time_s).sum::<f64>() / n,
        WindowTime::Centre => 0.5 * (start + end),
    };
    let position_covariance_m2 = members
        .iter()
        .map(|&i| raw[i].position_covariance_m2)
        .sum::<Option<nalgebra::Matrix3<f64>>>()
        .map(|v| v / (members.len() as f64).powi(2));
    Some(WindowEstimate {
        start_s: start,
        end_s: end,
        time_s,
        world_from_device: Isometry3::from_parts(Translation3::from(centre), rotation),
        observations: ids.len(),
        members,
        cluster_sizes: km.sizes.clone(),
        spread_m,
        position_covariance_m2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw_at(t: f64, x: f64) -> RawEstimate {
        RawEstimate {
            frame_index: 0,
            time_s: t,
            marker_id: 0,
            world_from_device: Isometry3::translation(x, 0.0, 0.0),
            range_m: 1.0,
            view_angle_deg: 0.0,
            rejection: None,
            position_covariance_m2: None,
        }
    }

    #[test]
    fn windows_follow_a_linear_motion_without_bias() {
        // 30 Hz, x = t, for 2 s, with one wild outlier per 10 frames.
        let raw: Vec<RawEstimate> = (0..60)
            .map(|i| {
                let t = i as f64 / 30.0;
                raw_at(t, if i % 10 == 5 { t + 2.0 } else { t })
            })
            .collect();
        let w = window_estimates(&raw, &WindowConfig::default(), 1.0).unwrap();
        assert!(w.len() >= 15, "{}", w.len());
        for e in &w {
            let x = e.world_from_device.translation.vector.x;
            assert!((x - e.time_s).abs() < 1e-9, "window at {}: x {x}", e.time_s);
        }
        // The paper's window-centre time is biased on the same data.
        let cfg = WindowConfig {
            time: WindowTime::Centre,
            ..WindowConfig::default()
        };
        let w = window_estimates(&raw, &cfg, 1.0).unwrap();
        let worst = w
            .iter()
            .map(|e| (e.world_from_device.translation.vector.x - e.time_s).abs())
            .fold(0.0, f64::max);
        assert!(worst > 0.05, "{worst}");
        // Merging the near clusters keeps every inlier and drops the outliers.
        let cfg = WindowConfig {
            merge_radius_m: 1.0,
            ..WindowConfig::default()
        };
        let w = window_estimates(&raw, &cfg, 1.0).unwrap();
        for e in &w {
            assert!(e.members.iter().all(|&i| i % 10 != 5), "{:?}", e.members);
            assert!(e.members.len() + 2 >= e.observations, "{e:?}");
            let x = e.world_from_device.translation.vector.x;
            assert!((x - e.time_s).abs() < 1e-9);
        }
    }

    #[test]
    fn windows_do_not_straddle_gaps_and_skip_sparse_ones() {
        let mut raw: Vec<RawEstimate> = (0..15).map(|i| raw_at(i as f64 / 30.0, 0.0)).collect();
        raw.extend((0..15).map(|i| raw_at(5.0 + i as f64 / 30.0, 1.0)));
        raw.push(raw_at(9.0, 3.0)); // alone: too few for a window
        let mut rejected = raw_at(5.2, 50.0);
        rejected.rejection = Some(crate::observe::Rejection::TooFar);
        raw.push(rejected);
        let w = window_estimates(&raw, &WindowConfig::default(), 1.0).unwrap();
        assert_eq!(w.len(), 2, "{w:?}");
        assert_eq!(w[0].world_from_device.translation.vector.x, 0.0);
        assert_eq!(w[1].world_from_device.translation.vector.x, 1.0);
        assert!(w[1].members.iter().all(|&i| (15..30).contains(&i)));
    }
}
