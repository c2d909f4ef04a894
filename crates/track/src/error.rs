//! What can go wrong, one variant per failure, each saying what to do.

use crate::observe::RejectionCounts;

/// Why no trajectory could be estimated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// The frame list is empty.
    #[error("no frames were given; Fix: pass the frames of the recording (frames.csv)")]
    NoFrames,
    /// No frame saw any marker.
    #[error(
        "none of the {frames} frames saw a marker; Fix: check the marker dictionary, the camera calibration and that the markers are in view"
    )]
    NoObservations {
        /// Number of frames.
        frames: usize,
    },
    /// Every observation failed a quality filter.
    #[error(
        "all {observations} marker observations were rejected ({counts}); Fix: check markers.csv (ids, poses), the camera's T_DC, or relax the quality settings"
    )]
    AllRejected {
        /// Observations seen.
        observations: usize,
        /// Why they were rejected.
        counts: RejectionCounts,
    },
    /// No time window had enough accepted observations.
    #[error(
        "no time window holds {min_observations} accepted observations (there are {accepted} in all); Fix: lower windows.min_observations or lengthen windows.length_s"
    )]
    NoWindowEstimates {
        /// Accepted observations in all.
        accepted: usize,
        /// The configured minimum per window.
        min_observations: usize,
    },
    /// A frame time is NaN or infinite.
    #[error("frame {frame} has a non-finite time ({time_s}); Fix: give every frame a finite time")]
    NonFiniteTime {
        /// Index of the frame in the input.
        frame: usize,
        /// Its time.
        time_s: f64,
    },
    /// Two markers share an id.
    #[error("marker id {id} appears twice in the marker map; Fix: give every marker its own id")]
    DuplicateMarker {
        /// The id.
        id: u32,
    },
    /// A marker of the map cannot be used.
    #[error("marker {id} cannot be used: {reason}; Fix: correct its row in markers.csv")]
    InvalidMarker {
        /// The id.
        id: u32,
        /// What is wrong.
        reason: &'static str,
    },
    /// The camera's mounting `T_DC` is not a valid pose.
    #[error(
        "the camera's device_from_camera (T_DC) is not finite or not a unit quaternion; Fix: correct translation/rotation in camera.toml"
    )]
    InvalidDeviceFromCamera,
    /// A setting is out of range.
    #[error("setting {field} = {value} is invalid; Fix: use {expected}")]
    InvalidConfig {
        /// The setting, e.g. `windows.length_s`.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// The smoothed poses did not form a trajectory (a bug: please report).
    #[error("the smoothed poses do not form a trajectory: {0}")]
    Trajectory(#[from] tagtwin_core::TrajectoryError),
}
