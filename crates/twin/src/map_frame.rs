//! The scan's world frame `W` moved into the map's frame `G` (`tagtwin twin
//! --map-from-world`, `T_GW` from transform.toml): tags, truth and the
//! trajectory, before [`crate::Twin::build`].

use nalgebra::Vector3;
use tagtwin_core::{Pose, TagEstimate, Trajectory, TrajectoryError, TruthTag};

/// Apply `T_GW` to an estimate: the position moved, the per-axis sigma
/// rotated (the square root of the diagonal of `R diag(s²) Rᵀ`).
pub fn tag_to_map(t: &mut TagEstimate, map_from_world: &Pose) {
    if let Some(p) = t.position.as_mut() {
        *p = map_from_world.transform_point(&(*p).into()).coords;
    }
    if let Some(s) = t.sigma.as_mut() {
        let r = map_from_world.rotation.to_rotation_matrix();
        let m = r.matrix();
        *s = Vector3::from_fn(|i, _| {
            (0..3)
                .map(|k| m[(i, k)] * m[(i, k)] * s[k] * s[k])
                .sum::<f64>()
                .sqrt()
        });
    }
}

/// Move tags, truth and trajectory from `W` into the map's frame.
pub fn to_map(
    map_from_world: &Pose,
    tags: &mut [TagEstimate],
    truth: &mut [TruthTag],
    trajectory: Option<Trajectory>,
) -> Result<Option<Trajectory>, TrajectoryError> {
    for t in tags.iter_mut() {
        tag_to_map(t, map_from_world);
    }
    for t in truth.iter_mut() {
        t.position = map_from_world.transform_point(&t.position.into()).coords;
    }
    trajectory
        .map(|tr| {
            let poses: Vec<Pose> = tr.poses().iter().map(|p| map_from_world * p).collect();
            Trajectory::new(tr.times_s().to_vec(), poses)
        })
        .transpose()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn a_quarter_turn_moves_the_position_and_swaps_the_sigmas() {
        let g = Pose::from_parts(
            Translation3::new(1.0, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let mut t = TagEstimate {
            position: Some(Vector3::new(1.0, 0.0, 0.5)),
            sigma: Some(Vector3::new(0.1, 0.3, 0.2)),
            epc: "3034aa01".parse().unwrap(),
            n_reads: 1,
            method: "pf".into(),
            flags: Vec::new(),
        };
        tag_to_map(&mut t, &g);
        let p = t.position.unwrap();
        assert!((p - Vector3::new(1.0, 1.0, 0.5)).norm() < 1e-12, "{p}");
        let s = t.sigma.unwrap();
        assert!((s - Vector3::new(0.3, 0.1, 0.2)).norm() < 1e-12, "{s}");
        let tr = Trajectory::new(vec![0.0, 1.0], vec![Pose::identity(); 2]).unwrap();
        let moved = to_map(&g, &mut [], &mut [], Some(tr)).unwrap().unwrap();
        assert_eq!(moved.poses()[1], g);
    }
}
