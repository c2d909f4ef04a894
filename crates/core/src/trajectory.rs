//! Device trajectories: timed poses `T_WD`, interpolated linearly in
//! translation and by slerp in rotation.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// A rigid pose. In a trajectory each pose is `T_WD` (world from device).
pub type Pose = Isometry3<f64>;

/// Why a trajectory cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// Times and poses differ in length.
    #[error("{0} timestamps but {1} poses")]
    LengthMismatch(usize, usize),
    /// A time that is NaN or infinite.
    #[error("pose {0} has a non-finite timestamp")]
    NonFiniteTime(usize),
    /// Times that do not strictly increase.
    #[error(
        "pose {index} at t = {time_s} s is not after the previous pose (t = {prev_s} s); timestamps must strictly increase"
    )]
    NotIncreasing {
        /// Index of the offending pose.
        index: usize,
        /// Its time.
        time_s: f64,
        /// The previous pose's time.
        prev_s: f64,
    },
}

/// Timed device poses, strictly increasing in time.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    times_s: Vec<f64>,
    poses: Vec<Pose>,
}

impl Trajectory {
    /// A trajectory from strictly increasing times and their poses.
    pub fn new(times_s: Vec<f64>, poses: Vec<Pose>) -> Result<Self, TrajectoryError> {
        if times_s.len() != poses.len() {
            return Err(TrajectoryError::LengthMismatch(times_s.len(), poses.len()));
        }
        for (i, t) in times_s.iter().enumerate() {
            if !t.is_finite() {
                return Err(TrajectoryError::NonFiniteTime(i));
            }
            if i > 0 && *t <= times_s[i - 1] {
                return Err(TrajectoryError::NotIncreasing {
                    index: i,
                    time_s: *t,
                    prev_s: times_s[i - 1],
                });
            }
        }
        Ok(Trajectory { times_s, poses })
    }

    /// Pose timestamps, seconds.
    pub fn times_s(&self) -> &[f64] {
        &self.times_s
    }

    /// The poses `T_WD`.
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// True when there are no poses.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// `(first, last)` timestamps, or `None` when empty.
    pub fn span_s(&self) -> Option<(f64, f64)> {
        Some((*self.times_s.first()?, *self.times_s.last()?))
    }

    /// Index `i` such that `times[i] <= t < times[i+1]`, or the last segment
    /// when `t` equals the last time. `None` outside the span.
    pub fn segment(&self, t: f64) -> Option<usize> {
        let (t0, t1) = self.span_s()?;
        if !(t >= t0 && t <= t1) || self.len() < 2 {
            return None;
        }
        let i = self.times_s.partition_point(|&x| x <= t);
        Some(i.saturating_sub(1).min(self.len() - 2))
    }

    /// The pose at `t`: linear in translation, slerp in rotation (the short
    /// way round). `None` outside the trajectory's span. A one-pose
    /// trajectory answers only at its own time.
    pub fn interpolate(&self, t: f64) -> Option<Pose> {
        if self.len() == 1 {
            return (t == self.times_s[0]).then(|| self.poses[0]);
        }
        let i = self.segment(t)?;
        Some(self.interpolate_in(i, t))
    }

    /// Interpolate within segment `i` (no bounds search).
    pub fn interpolate_in(&self, i: usize, t: f64) -> Pose {
        let (ta, tb) = (self.times_s[i], self.times_s[i + 1]);
        let s = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
        interpolate_pose(&self.poses[i], &self.poses[i + 1], s)
    }

    /// Gaps: consecutive poses further apart in time than `max_gap_s`, as
    /// `(start, end)` pairs.
    pub fn gaps(&self, max_gap_s: f64) -> Vec<(f64, f64)> {
        self.times_s
            .windows(2)
            .filter(|w| w[1] - w[0] > max_gap_s)
            .map(|w| (w[0], w[1]))
            .collect()
    }

    /// Total path length of the translation, metres.
    pub fn path_length_m(&self) -> f64 {
        self.poses
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum()
    }
}

/// Interpolate between two poses at fraction `s` in `[0, 1]`: linear in
/// translation, slerp (shortest arc) in rotation.
pub fn interpolate_pose(a: &Pose, b: &Pose, s: f64) -> Pose {
    let ta = a.translation.vector;
    let tb = b.translation.vector;
    let t = ta + (tb - ta) * s;
    let qa = a.rotation;
    let mut qb = b.rotation;
    if qa.coords.dot(&qb.coords) < 0.0 {
        qb = UnitQuaternion::new_unchecked(-qb.into_inner());
    }
    let q = qa.try_slerp(&qb, s, 1e-12).unwrap_or_else(|| {
        // Antipodal within tolerance cannot happen after the sign flip; this
        // branch is the nearly-identical case, where nlerp is exact enough.
        UnitQuaternion::new_normalize(qa.into_inner().lerp(&qb.into_inner(), s))
    });
    Isometry3::from_parts(Translation3::from(t), q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Vector3;
    use std::f64::consts::PI;

    fn traj() -> Trajectory {
        Trajectory::new(
            vec![0.0, 1.0, 3.0],
            vec![
                Isometry3::identity(),
                Isometry3::new(Vector3::new(1.0, 0.0, 0.0), Vector3::z() * (PI / 2.0)),
                Isometry3::new(Vector3::new(1.0, 2.0, 0.0), Vector3::z() * PI),
            ],
        )
        .unwrap()
    }

    #[test]
    fn interpolates_hand_computed() {
        let t = traj();
        let p = t.interpolate(0.5).unwrap();
        assert_relative_eq!(
            p.translation.vector,
            Vector3::new(0.5, 0.0, 0.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(p.rotation.angle(), PI / 4.0, epsilon = 1e-12);
        let p = t.interpolate(2.0).unwrap();
        assert_relative_eq!(
            p.translation.vector,
            Vector3::new(1.0, 1.0, 0.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(p.rotation.angle(), 3.0 * PI / 4.0, epsilon = 1e-12);
        assert_relative_eq!(t.interpolate(3.0).unwrap().translation.vector.y, 2.0);
        assert!(t.interpolate(-0.1).is_none());
        assert!(t.interpolate(3.1).is_none());
        assert!(t.interpolate(f64::NAN).is_none());
    }

    #[test]
    fn slerp_takes_short_way() {
        // 170 deg and -170 deg about z are 20 deg apart; the midpoint is 180 deg.
        let a = Isometry3::new(Vector3::zeros(), Vector3::z() * (170f64.to_radians()));
        let b = Isometry3::new(Vector3::zeros(), Vector3::z() * (-170f64.to_radians()));
        let m = interpolate_pose(&a, &b, 0.5);
        assert_relative_eq!(m.rotation.angle(), PI, epsilon = 1e-9);
        // Same rotation with opposite quaternion signs.
        let q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let qn = UnitQuaternion::new_unchecked(-q.into_inner());
        let m = interpolate_pose(
            &Isometry3::from_parts(Translation3::identity(), q),
            &Isometry3::from_parts(Translation3::identity(), qn),
            0.5,
        );
        assert_relative_eq!(m.rotation.angle_to(&q), 0.0, epsilon = 1e-9);
    }

    #[test]
    fn rejects_bad_times_and_finds_gaps() {
        let p = Isometry3::identity();
        assert!(matches!(
            Trajectory::new(vec![0.0, 0.0], vec![p, p]),
            Err(TrajectoryError::NotIncreasing { index: 1, .. })
        ));
        assert!(Trajectory::new(vec![f64::NAN], vec![p]).is_err());
        assert!(Trajectory::new(vec![0.0], vec![]).is_err());
        let t = traj();
        assert_eq!(t.gaps(1.5), vec![(1.0, 3.0)]);
        assert_relative_eq!(t.path_length_m(), 3.0, epsilon = 1e-12);
    }
}
