//! Fiducial markers at known poses (markers.csv).

use crate::trajectory::Pose;

/// A square fiducial marker: `T_WM` and its printed side length.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// Marker id in its dictionary.
    pub id: u32,
    /// `T_WM`: origin at the marker centre, +z out of the printed face, +x
    /// to the right of the pattern, +y up.
    pub world_from_marker: Pose,
    /// Printed side length including the black border, metres.
    pub size_m: f64,
}

impl Marker {
    /// The four outer corners in `M`, in OpenCV ArUco order: top-left,
    /// top-right, bottom-right, bottom-left.
    pub fn corners_in_marker(&self) -> [[f64; 3]; 4] {
        let h = self.size_m / 2.0;
        [[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]]
    }
}

/// One detected marker in one camera frame: what marker detection and
/// planar PnP give (a row of observations.csv).
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerObservation {
    /// Marker id in its dictionary (the `id` of markers.csv).
    pub marker_id: u32,
    /// `T_CM`: the marker's pose in the camera's optical frame.
    pub camera_from_marker: Pose,
    /// RMS reprojection error of the marker's corners under that pose,
    /// pixels, when the detector reports it.
    pub reprojection_error_px: Option<f64>,
}

/// Everything seen in one camera frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameObservations {
    /// Capture time, seconds, on the trajectory's clock.
    pub time_s: f64,
    /// The markers detected in the frame (possibly none).
    pub markers: Vec<MarkerObservation>,
}
