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
