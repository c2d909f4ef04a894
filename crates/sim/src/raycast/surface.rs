//! What a hit returns: [`ShapeHit`] from one shape (the ray parameter and
//! the normal of the face met), [`Hit`] from a scene (the same and the
//! index of the surface, which the caller maps to its colour, print or
//! object label).

use nalgebra::Vector3;

/// Where a ray meets a shape: the ray parameter and the surface normal
/// (either side).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeHit {
    /// Ray parameter: the hit is at `origin + t dir`.
    pub t: f64,
    /// Unit normal of the face hit, `W`.
    pub normal: Vector3<f64>,
}

/// Where a ray meets a scene: its nearest hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the nearest hit.
    pub t: f64,
    /// Unit normal there, `W`.
    pub normal: Vector3<f64>,
    /// Index of the surface hit in the caller's list.
    pub surface: usize,
}
