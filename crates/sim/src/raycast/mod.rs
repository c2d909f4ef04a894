//! The one ray caster of the simulator, which the depth map
//! ([`crate::mapping`]), the RGB-D camera images ([`crate::render`]) and
//! the marker camera images ([`crate::camera_images`]) all cast through:
//!
//! - [`rays`]: the ray of a pixel through a camera's lens model
//!   ([`pixel_ray`]);
//! - [`shapes`]: what a ray can meet ([`BoxShape`], [`RectShape`],
//!   [`ClippedPlane`], [`CylinderShape`], one of them a [`Shape`]);
//! - [`surface`]: what a hit returns ([`ShapeHit`] from a shape, [`Hit`]
//!   from a scene: distance, normal, surface index);
//! - [`cull`]: bounding volumes that spare a ray most surfaces (spheres,
//!   depths, frustums, image rectangles);
//! - [`trace`]: the nearest hit over a scene's candidates ([`nearest`]).
//!
//! Each caller keeps its own surfaces (what a hit is coloured, printed or
//! labelled with) and its own culling order; they share the geometry and
//! the loop.
//!
//! ```
//! use nalgebra::{Point3, Vector3};
//! use tagtwin_sim::raycast::{CylinderShape, RectShape, Shape, nearest};
//! let shapes = [
//!     Shape::Rect(RectShape::new([3.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 2.0])),
//!     Shape::Cylinder(CylinderShape::new([2.0, 0.0, 1.0], 0.1, 0.2)),
//! ];
//! let o = Point3::new(0.0, 0.0, 1.0);
//! let hit = nearest(0..shapes.len(), |i| &shapes[i], &o, &Vector3::x(), 0.0, 10.0).unwrap();
//! assert_eq!(hit.surface, 1);
//! assert!((hit.t - 1.9).abs() < 1e-12 && (hit.normal + Vector3::x()).norm() < 1e-9);
//! ```

pub mod cull;
pub mod rays;
pub mod shapes;
pub mod surface;
pub mod trace;

pub use rays::pixel_ray;
pub use shapes::{BoxShape, ClippedPlane, CylinderShape, RectShape, Shape, box_bounds};
pub use surface::{Hit, ShapeHit};
pub use trace::nearest;
