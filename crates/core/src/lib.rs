//! # tagtwin-core
//!
//! The vocabulary every other tagtwin crate speaks: tag ids ([`Epc`]), reader
//! logs ([`ReadLog`]), device poses and [`Trajectory`] interpolation, the
//! reader and its antennas ([`Device`]), markers, cameras, point clouds, and
//! the alignment of reads to antenna poses ([`align::align_reads`]), and the
//! small helpers every picture or page shares ([`colourmap::viridis`],
//! [`text::escape_html`]).
//!
//! Frames follow the project's contract (docs/FORMATS.md): `W` world, `D`
//! device, `A<n>` antenna, `C` camera, `M<id>` marker; `T_AB` is the pose of
//! frame B in frame A, named `a_from_b` in code. There is no IO, randomness or
//! clock in this crate.
//!
//! ```
//! use tagtwin_core::{Epc, Trajectory, Pose};
//! use nalgebra::{Isometry3, Vector3};
//!
//! let epc: Epc = "3034ABCD".parse().unwrap();
//! assert_eq!(epc.to_string(), "3034abcd");
//!
//! let traj = Trajectory::new(
//!     vec![0.0, 1.0],
//!     vec![Isometry3::identity(), Isometry3::translation(2.0, 0.0, 0.0)],
//! ).unwrap();
//! let mid: Pose = traj.interpolate(0.5).unwrap();
//! assert!((mid.translation.vector - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
//! ```

pub mod align;
pub mod camera;
pub mod cloud;
pub mod colourmap;
pub mod device;
pub mod epc;
pub mod frames;
pub mod image;
pub mod marker;
pub mod read;
pub mod tags;
pub mod text;
pub mod trajectory;
pub mod zone;

pub use align::{AlignOptions, AlignedRead, Alignment, DropCounts, align_reads};
pub use camera::Camera;
pub use cloud::PointCloud;
pub use device::{Antenna, Device, PhaseOffset, PhaseSign, ReaderConfig};
pub use epc::{Epc, EpcError};
pub use image::{DepthImage, GrayImage, RgbImage};
pub use marker::{FrameObservations, Marker, MarkerObservation};
pub use read::{Frame, Read, ReadLog, TagId};
pub use tags::{Flag, TagEstimate, TruthTag};
pub use trajectory::{Pose, Trajectory, TrajectoryError};
pub use zone::{InventoryItem, Zone};

/// Speed of light in vacuum, m/s.
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// Wavelength in metres of a carrier at `freq_hz`.
pub fn wavelength_m(freq_hz: f64) -> f64 {
    SPEED_OF_LIGHT_M_S / freq_hz
}
