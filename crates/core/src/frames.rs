//! Frame transforms of the twin (Turner et al., section II-B, eqs. 8-10).
//!
//! A pose `P = [T, R]` (eq. 8) places a local frame `c` (a camera, the
//! device, or the frame the tags were localized in) in the global frame `g`
//! of the map. The rotation is the matrix of direction cosines between the
//! axes (the paper's `R_c^g`, entry `r_ij = axis_j(c) · axis_i(g)`), the
//! translation is the origin of `c` expressed in `g`, and a point maps as
//! `P_g = R_c^g · P_c + T_c^g` (eq. 10).
//!
//! Eq. 9 as printed writes the translation as `o^g - o^c`; for eq. 10 to map
//! the local origin onto itself the translation must be the local origin
//! seen from `g`, `o^c - o^g` (both in `g` coordinates), which is what is
//! used here (the tests check that the local origin lands on `T`).
//!
//! Chains compose right to left, `T_WC = T_WD · T_DC`: a camera point goes
//! to the device frame, then to the world (FORMATS.md's frame names).

use crate::trajectory::Pose;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Why a set of axes is not a rotation.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// An axis is not of unit length.
    #[error("the {axis} axis has length {norm:.6}, not 1")]
    NotUnit {
        /// "x", "y" or "z".
        axis: &'static str,
        /// Its length.
        norm: f64,
    },
    /// Two axes are not perpendicular.
    #[error("the {a} and {b} axes are not perpendicular (dot product {dot:.6})")]
    NotOrthogonal {
        /// First axis.
        a: &'static str,
        /// Second axis.
        b: &'static str,
        /// Their dot product.
        dot: f64,
    },
    /// The axes form a left-handed frame (a mirror, not a rotation).
    #[error("the axes are left-handed (x × y = -z): a mirror image, not a rotation")]
    LeftHanded,
}

/// Tolerance on unit length and orthogonality of axes given by a user.
pub const AXES_TOLERANCE: f64 = 1e-6;

/// `R_c^g` of the paper: the direction-cosine matrix whose entry `(i, j)` is
/// the cosine between axis `j` of the local frame and axis `i` of the global
/// frame. `x_c`, `y_c`, `z_c` are the local axes expressed in `g`.
pub fn rotation_from_axes(
    x_c: Vector3<f64>,
    y_c: Vector3<f64>,
    z_c: Vector3<f64>,
) -> Result<Rotation3<f64>, FrameError> {
    let axes = [("x", x_c), ("y", y_c), ("z", z_c)];
    for (axis, v) in axes {
        let norm = v.norm();
        if (norm - 1.0).abs() > AXES_TOLERANCE || !norm.is_finite() {
            return Err(FrameError::NotUnit { axis, norm });
        }
    }
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let dot = axes[i].1.dot(&axes[j].1);
        if dot.abs() > AXES_TOLERANCE {
            return Err(FrameError::NotOrthogonal {
                a: axes[i].0,
                b: axes[j].0,
                dot,
            });
        }
    }
    let g = [Vector3::x(), Vector3::y(), Vector3::z()];
    let m = Matrix3::from_fn(|i, j| axes[j].1.dot(&g[i]));
    if m.determinant() < 0.0 {
        return Err(FrameError::LeftHanded);
    }
    // Re-orthonormalise the (already orthonormal within tolerance) matrix.
    Ok(Rotation3::from_matrix(&m))
}

/// `[T, R]` of eq. 8 as a rigid pose `T_gc`, from the local frame's origin
/// and axes expressed in `g` (eqs. 9 and the direction cosines).
pub fn global_from_local(
    origin_c: Vector3<f64>,
    x_c: Vector3<f64>,
    y_c: Vector3<f64>,
    z_c: Vector3<f64>,
) -> Result<Pose, FrameError> {
    let r = rotation_from_axes(x_c, y_c, z_c)?;
    Ok(Isometry3::from_parts(
        Translation3::from(origin_c),
        UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// Eq. 10: `P_g = R_c^g · P_c + T_c^g`.
pub fn to_global(global_from_local: &Pose, p_c: &Vector3<f64>) -> Vector3<f64> {
    (global_from_local * Point3::from(*p_c)).coords
}

/// `T_WC = T_WD · T_DC`: the camera in the world from the device pose and
/// the camera's mounting on the device.
pub fn world_from_camera(world_from_device: &Pose, device_from_camera: &Pose) -> Pose {
    world_from_device * device_from_camera
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn direction_cosines_of_a_quarter_turn_about_z() {
        // The local x axis points along global y, local y along global -x.
        let r = rotation_from_axes(Vector3::y(), -Vector3::x(), Vector3::z()).unwrap();
        let expected = Rotation3::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2);
        assert_relative_eq!(r.matrix(), expected.matrix(), epsilon = 1e-12);
        // r_12 = Y_c · X_g = -1, r_21 = X_c · Y_g = 1.
        assert_relative_eq!(r.matrix()[(0, 1)], -1.0, epsilon = 1e-12);
        assert_relative_eq!(r.matrix()[(1, 0)], 1.0, epsilon = 1e-12);
    }

    #[test]
    fn eq10_hand_computed() {
        // A camera 1 m up at (2, 3, 1), looking along global +x (optical z),
        // image x to global -y, image y to global -z.
        let t = global_from_local(
            Vector3::new(2.0, 3.0, 1.0),
            -Vector3::y(),
            -Vector3::z(),
            Vector3::x(),
        )
        .unwrap();
        // The local origin lands on T.
        assert_relative_eq!(
            to_global(&t, &Vector3::zeros()),
            Vector3::new(2.0, 3.0, 1.0),
            epsilon = 1e-12
        );
        // A tag 2 m ahead, 0.5 m right (image +x) and 0.2 m down (image +y):
        // (2 + 2, 3 - 0.5, 1 - 0.2).
        assert_relative_eq!(
            to_global(&t, &Vector3::new(0.5, 0.2, 2.0)),
            Vector3::new(4.0, 2.5, 0.8),
            epsilon = 1e-12
        );
    }

    #[test]
    fn camera_device_world_chain_hand_computed() {
        // Device at (1, 0, 0) yawed 90 degrees; camera 0.1 m ahead of the
        // device (device +x) looking forward (optical z along device x).
        let t_wd = Isometry3::from_parts(
            Translation3::new(1.0, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2),
        );
        let t_dc = global_from_local(
            Vector3::new(0.1, 0.0, 0.0),
            -Vector3::y(),
            -Vector3::z(),
            Vector3::x(),
        )
        .unwrap();
        let t_wc = world_from_camera(&t_wd, &t_dc);
        // 1 m along the optical axis: device (1.1, 0, 0), world: yaw maps
        // device x to world y, so (1, 1.1, 0).
        assert_relative_eq!(
            to_global(&t_wc, &Vector3::new(0.0, 0.0, 1.0)),
            Vector3::new(1.0, 1.1, 0.0),
            epsilon = 1e-12
        );
        // 0.5 m to image right: device -y, world +x.
        assert_relative_eq!(
            to_global(&t_wc, &Vector3::new(0.5, 0.0, 0.0)),
            Vector3::new(1.5, 0.1, 0.0),
            epsilon = 1e-12
        );
    }

    #[test]
    fn bad_axes_are_refused() {
        assert!(matches!(
            rotation_from_axes(2.0 * Vector3::x(), Vector3::y(), Vector3::z()),
            Err(FrameError::NotUnit { axis: "x", .. })
        ));
        let tilted = Vector3::new(0.1, 1.0, 0.0).normalize();
        assert!(matches!(
            rotation_from_axes(Vector3::x(), tilted, Vector3::z()),
            Err(FrameError::NotOrthogonal { a: "x", b: "y", .. })
        ));
        assert_eq!(
            rotation_from_axes(Vector3::x(), Vector3::y(), -Vector3::z()),
            Err(FrameError::LeftHanded)
        );
    }
}
