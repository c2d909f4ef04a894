//! One camera frame, detection and pose together: what `tagtwin track
//! --frames` does per image, and what the speed benchmark times.

use tagtwin_core::{Camera, GrayImage};

use crate::detect::{DetectConfig, Detection, detect_with_camera};
use crate::dictionary::Dictionary;
use crate::pose::{MarkerPose, estimate_pose};

/// A detected marker and, when its side is known and the corners allow it,
/// its pose.
#[derive(Clone, Debug, PartialEq)]
pub struct PosedDetection {
    /// The detection (id, corners, Hamming distance).
    pub detection: Detection,
    /// `T_CM` and its reprojection error; `None` when `size_of` gave no
    /// side for the id or the corners are degenerate.
    pub pose: Option<MarkerPose>,
}

/// Detect the markers of `dict` in `img` through `camera`'s lens
/// ([`detect_with_camera`]) and estimate each one's pose
/// ([`estimate_pose`]) with the printed side `size_of(id)` (metres).
pub fn detect_poses(
    img: &GrayImage,
    dict: &Dictionary,
    config: &DetectConfig,
    camera: &Camera,
    size_of: impl Fn(usize) -> Option<f64>,
) -> Vec<PosedDetection> {
    detect_with_camera(img, dict, config, camera)
        .into_iter()
        .map(|detection| {
            let pose = size_of(detection.id)
                .filter(|s| s.is_finite() && *s > 0.0)
                .and_then(|s| estimate_pose(&detection.corners, s, camera));
            PosedDetection { detection, pose }
        })
        .collect()
}
