//! Zones of the space: the shelves, racks and fixtures that items sit on,
//! as boxes yawed about the world z axis (zones.csv, or the fixtures of a
//! simulated scene). The digital twin files every tag under one of them.

use nalgebra::{Rotation3, Vector3};

/// A box-shaped zone in `W`.
#[derive(Clone, Debug, PartialEq)]
pub struct Zone {
    /// Unique name ("rack-1", "aisle-3-left").
    pub name: String,
    /// What it is ("rack", "shelf", "gondola"); may be empty.
    pub kind: String,
    /// Centre of the box in `W`, m.
    pub center: Vector3<f64>,
    /// Size along the box's own x, y, z, m (each >= 0).
    pub size: Vector3<f64>,
    /// Rotation of the box about world z, rad.
    pub yaw_rad: f64,
}

impl Zone {
    /// `R_WZ`: the box's axes in `W`.
    pub fn world_from_zone(&self) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw_rad)
    }

    /// A point of `W` in the box's frame (origin at its centre).
    pub fn to_local(&self, p_w: &Vector3<f64>) -> Vector3<f64> {
        self.world_from_zone().inverse() * (p_w - self.center)
    }

    /// True when `p_w` lies inside the box (faces included).
    pub fn contains(&self, p_w: &Vector3<f64>) -> bool {
        let l = self.to_local(p_w);
        (0..3).all(|i| l[i].abs() <= 0.5 * self.size[i])
    }

    /// Euclidean distance from `p_w` to the box, 0 inside.
    pub fn distance(&self, p_w: &Vector3<f64>) -> f64 {
        let l = self.to_local(p_w);
        let d = Vector3::from_fn(|i, _| (l[i].abs() - 0.5 * self.size[i]).max(0.0));
        d.norm()
    }

    /// The eight corners in `W`, bottom face first (counter-clockwise seen
    /// from above), then the top face in the same order.
    pub fn corners(&self) -> [Vector3<f64>; 8] {
        let r = self.world_from_zone();
        let h = 0.5 * self.size;
        let s = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
        std::array::from_fn(|k| {
            let (sx, sy) = s[k % 4];
            let sz = if k < 4 { -1.0 } else { 1.0 };
            self.center + r * Vector3::new(sx * h.x, sy * h.y, sz * h.z)
        })
    }
}

/// One row of the inventory (inventory.csv / inventory.json): a tag, the
/// zone it was filed under and how sure that is.
#[derive(Clone, Debug, PartialEq)]
pub struct InventoryItem {
    /// The tag.
    pub epc: crate::Epc,
    /// Zone name; `None` when the tag is not localized or near no zone.
    pub zone: Option<String>,
    /// The zone's kind ("" when unknown or no zone).
    pub zone_kind: String,
    /// Probability that the tag is in the zone (0..1), from its estimate's
    /// Gaussian; `None` without a zone.
    pub confidence: Option<f64>,
    /// Distance from the estimate to the zone's box, m (0 inside).
    pub distance_to_zone_m: Option<f64>,
    /// Estimated position in `W`, m.
    pub position: Option<Vector3<f64>>,
    /// One-sigma uncertainty per axis, m.
    pub sigma: Option<Vector3<f64>>,
    /// Reads used by the estimator.
    pub n_reads: usize,
    /// Estimator that produced the position.
    pub method: String,
    /// True when the tag is shown in the twin's 3D view.
    pub in_twin: bool,
    /// Why a tag is not in the view or has no zone, or the estimator's note.
    pub note: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn rack() -> Zone {
        Zone {
            name: "rack".into(),
            kind: "rack".into(),
            center: Vector3::new(1.0, 2.0, 0.5),
            size: Vector3::new(2.0, 0.4, 1.0),
            yaw_rad: std::f64::consts::FRAC_PI_2,
        }
    }

    #[test]
    fn yawed_box_contains_and_distance_hand_computed() {
        let z = rack();
        // Yawed 90 degrees: the 2 m side runs along world y.
        assert!(z.contains(&Vector3::new(1.0, 2.9, 0.5)));
        assert!(!z.contains(&Vector3::new(1.9, 2.0, 0.5)));
        // 0.3 m beyond the 0.2 m half-depth along world x.
        assert_relative_eq!(
            z.distance(&Vector3::new(1.5, 2.0, 0.5)),
            0.3,
            epsilon = 1e-12
        );
        // Beyond a corner: 0.3 along x, 0.5 along y, 0.5 above.
        assert_relative_eq!(
            z.distance(&Vector3::new(1.5, 3.5, 1.5)),
            (0.09f64 + 0.25 + 0.25).sqrt(),
            epsilon = 1e-12
        );
        assert_eq!(z.distance(&Vector3::new(1.0, 2.0, 0.5)), 0.0);
    }

    #[test]
    fn corners_span_the_box() {
        let z = rack();
        let c = z.corners();
        assert_relative_eq!(c[0], Vector3::new(1.2, 1.0, 0.0), epsilon = 1e-12);
        assert_relative_eq!(c[6], Vector3::new(0.8, 3.0, 1.0), epsilon = 1e-12);
        for p in c {
            assert!(z.distance(&p) < 1e-12);
        }
    }
}
