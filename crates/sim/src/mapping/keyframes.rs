//! When the depth camera takes a key frame along a motion.

use super::MapConfig;
use crate::scene::Motion;

/// The key frames along `motion` over `[0, end_s]`: the pose is checked
/// every `1 / sample_rate_hz`, and a frame is taken at the first check and
/// whenever the device has moved `keyframe_distance_m` or turned
/// `keyframe_angle_deg` since the last frame (a device that does not move
/// gives one frame).
pub fn keyframe_times(motion: &Motion, end_s: f64, cfg: &MapConfig) -> Vec<f64> {
    let end = if end_s.is_finite() {
        end_s.max(0.0)
    } else {
        0.0
    };
    let n = (end * cfg.sample_rate_hz).floor() as u64;
    let mut out = vec![0.0];
    let mut last = motion.pose(0.0);
    for k in 1..=n {
        let t = k as f64 / cfg.sample_rate_hz;
        let p = motion.pose(t);
        let moved = (p.translation.vector - last.translation.vector).norm();
        let turned = (last.rotation.inverse() * p.rotation).angle().to_degrees();
        if moved >= cfg.keyframe_distance_m || turned >= cfg.keyframe_angle_deg {
            out.push(t);
            last = p;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use tagtwin_core::Pose;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn pose(t: [f64; 3], yaw: f64, pitch: f64) -> Pose {
        Pose::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(0.0, pitch, yaw),
        )
    }

    #[test]
    fn keyframes_follow_motion() {
        let cfg = MapConfig {
            keyframe_distance_m: 0.25,
            keyframe_angle_deg: 90.0,
            ..MapConfig::default()
        };
        // Still: one frame whatever the length.
        let still = Motion::Static(pose([0.0, 0.0, 1.0], 0.0, 0.0));
        assert_eq!(keyframe_times(&still, 600.0, &cfg), vec![0.0]);
        // 1 m/s checked every 0.1 s: a frame every 0.3 s (0.3 m >= 0.25 m).
        let times: Vec<f64> = (0..=100).map(|i| f64::from(i) * 0.1).collect();
        let poses = times
            .iter()
            .map(|&t| pose([t, 0.0, 1.0], 0.0, 0.0))
            .collect();
        let walk = Motion::Path(tagtwin_core::Trajectory::new(times, poses).unwrap());
        let kf = keyframe_times(&walk, 10.0, &cfg);
        assert_eq!(kf.len(), 34, "{kf:?}");
        assert!(kf.windows(2).all(|w| close(w[1] - w[0], 0.3, 1e-9)));
    }
}
