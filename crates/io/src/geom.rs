//! Small geometry helpers shared by the readers.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use tagtwin_core::Pose;

/// How far from 1 a quaternion's norm may be before it is rejected rather
/// than normalised.
pub const QUAT_NORM_TOLERANCE: f64 = 1e-2;

/// A unit quaternion from `qx qy qz qw`, normalised when its norm is within
/// [`QUAT_NORM_TOLERANCE`] of 1; otherwise a message saying so.
pub(crate) fn unit_quat(q: [f64; 4]) -> Result<UnitQuaternion<f64>, String> {
    let raw = Quaternion::new(q[3], q[0], q[1], q[2]);
    let norm = raw.norm();
    if !norm.is_finite() || (norm - 1.0).abs() > QUAT_NORM_TOLERANCE {
        return Err(format!(
            "quaternion ({}, {}, {}, {}) has norm {norm}, not 1 (tolerance {QUAT_NORM_TOLERANCE})",
            q[0], q[1], q[2], q[3]
        ));
    }
    Ok(UnitQuaternion::new_normalize(raw))
}

/// A pose from a translation and `qx qy qz qw`.
pub(crate) fn pose(t: [f64; 3], q: [f64; 4]) -> Result<Pose, String> {
    Ok(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        unit_quat(q)?,
    ))
}

/// `qx qy qz qw` of a rotation.
pub(crate) fn xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

/// `[x, y, z]` of a pose's translation.
pub(crate) fn txyz(p: &Pose) -> [f64; 3] {
    let v = p.translation.vector;
    [v.x, v.y, v.z]
}

/// The fix hint for a bad quaternion.
pub(crate) const QUAT_HINT: &str =
    "write a unit quaternion in the order qx qy qz qw (Hamilton), e.g. 0 0 0 1 for no rotation";
