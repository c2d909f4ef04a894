//! Point clouds in `W` (PLY).

/// Points with optional per-point colour.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// Positions in `W`, metres.
    pub points: Vec<[f32; 3]>,
    /// RGB per point, when the source has colour (same length as `points`).
    pub colors: Option<Vec<[u8; 3]>>,
}

impl PointCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}
