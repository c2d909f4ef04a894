//! The camera's optics as the casting loop uses them: its pose
//! ([`Eye`]) and the rectangle a surface's bounds cover in its undistorted
//! image plane.

use nalgebra::{Matrix3, Point3};
use tagtwin_core::Pose;

use crate::raycast::cull::plane_rect;

/// A camera pose as the casting loop uses it.
#[derive(Clone, Copy, Debug)]
pub(super) struct Eye {
    /// Camera centre, `W`.
    pub(super) origin: Point3<f64>,
    /// `R_WC`.
    pub(super) r_wc: Matrix3<f64>,
}

impl Eye {
    pub(super) fn new(world_from_camera: &Pose) -> Self {
        Eye {
            origin: Point3::from(world_from_camera.translation.vector),
            r_wc: *world_from_camera.rotation.to_rotation_matrix().matrix(),
        }
    }

    /// The bounding box `[x0, y0, x1, y1]` in the undistorted image plane
    /// of the part of the box `[lo, hi]` in front of the near plane, and
    /// the least depth of the box (0 when it reaches behind the camera);
    /// `None` when it is all behind.
    pub(super) fn plane_bounds(&self, bounds: &([f64; 3], [f64; 3])) -> Option<([f64; 4], f64)> {
        plane_rect(&self.origin, &self.r_wc, bounds)
    }
}
