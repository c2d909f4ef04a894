//! # tagtwin-markers
//!
//! Square fiducial markers as OpenCV generates and prints them (black border,
//! white quiet zone), with OpenCV's predefined dictionaries reproduced bit for
//! bit ([`Dictionary::named`]: `DICT_4X4_50` ... `DICT_7X7_1000`,
//! `DICT_ARUCO_ORIGINAL`, `DICT_APRILTAG_16h5/25h9/36h10/36h11`; provenance in
//! `data/README.md`). Pure Rust, no OpenCV:
//!
//! - [`Dictionary::marker_bits`] and [`Dictionary::render_marker`] (the same
//!   pixels as `cv2.aruco.generateImageMarker`);
//! - [`Dictionary::decode`]: id, rotation and Hamming distance of a sampled
//!   bit grid, in all four rotations, with error correction up to the
//!   dictionary's `maxCorrectionBits`;
//! - [`detect`]: markers in a grayscale image (adaptive threshold, outer
//!   contours, quadrilaterals, perspective sampling of the cells, Otsu,
//!   border check, decoding, sub-pixel corners from edge-line fits), corners
//!   in OpenCV's order; [`detect_with_camera`] fits the edges with the lens
//!   distortion removed;
//! - [`estimate_pose`]: `T_CM` from the four corners, the camera model and
//!   the marker's side (homography decomposition, both solutions of the
//!   planar ambiguity refined by Levenberg-Marquardt on the reprojection
//!   error);
//! - [`detect_poses`]: both for one frame, the per-image step of `tagtwin
//!   track --frames`; [`detect_frames`]: every frame of a folder in
//!   parallel (the caller reads the images), the observations the tracker
//!   takes and a report per frame: by default one pose per frame from
//!   every mapped marker's corners ([`solve_joint`], robust
//!   Levenberg–Marquardt with the pose covariance), the planar ambiguity
//!   of a lone marker resolved by the prediction or dropped
//!   ([`resolve_frames`]), never a mirrored pose.
//!
//! ```
//! use tagtwin_markers::{detect, DetectConfig, Dictionary, GrayImage};
//!
//! let dict = Dictionary::named("DICT_4X4_50").unwrap();
//! let marker = dict.render_marker(7, 10, 1).unwrap(); // 60 x 60 px
//! // Paste it with a white quiet zone into a larger image.
//! let mut img = GrayImage::new(120, 120, 255);
//! for y in 0..60 {
//!     for x in 0..60 {
//!         img.set(x + 30, y + 30, marker.get(x, y).unwrap());
//!     }
//! }
//! let found = detect(&img, &dict, &DetectConfig::default());
//! assert_eq!(found.len(), 1);
//! assert_eq!(found[0].id, 7);
//! ```

mod detect;
#[path = "../data/dictionaries.rs"]
#[rustfmt::skip]
mod dictionaries;
mod dictionary;
mod frame;
mod frames;

mod homography;
pub mod joint;
mod pose;
pub mod resolve;
pub mod selfmap;

pub use detect::{DetectConfig, Detection, detect, detect_with_camera, stages};
pub use dictionary::{Decoded, Dictionary, MarkerError};
pub use frame::{PosedDetection, detect_poses};
pub use frames::{
    DetectedFrames, FrameReport, FramesError, detect_all, detect_frames, frames_from_detections,
    mapped_views, marker_side_lookup,
};
pub use homography::Homography;
pub use joint::{
    FramePoseMode, JointConfig, JointPose, MarkerView, UnmappedMarkers, refine_joint, solve_joint,
};
pub use pose::{MarkerPose, estimate_pose};
pub use resolve::{Choice, Dropped, FramePose, ResolvedFrame, resolve_frame, resolve_frames};
pub use selfmap::{SelfMapped, map_unmapped};
pub use tagtwin_core::GrayImage;
