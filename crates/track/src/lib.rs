//! # tagtwin-track
//!
//! The device trajectory from fiducial markers, the method of sections II-A
//! to II-C of the handheld-reader + optical-markers paper, from the point
//! where markers have been detected and their poses `T_CM` estimated (image
//! detection and PnP are not in this crate):
//!
//! 1. **Device pose per observation** (II-A, [`observe::world_from_device`]):
//!    `T_WD = T_WM · T_CM⁻¹ · T_DC⁻¹`, from the marker's known pose
//!    (markers.csv), the observation and the camera's mounting.
//! 2. **Quality filters** (II-B, [`QualityConfig`]): the camera in front of
//!    the marker, its distance in `[R_min, R_max]`, the viewing angle under
//!    `ang_max`; also unknown marker ids, invalid poses and (optionally)
//!    large reprojection errors. Every rejection is counted per frame
//!    ([`FrameDiagnostics`], [`Rejection`]).
//! 3. **Windowed clustering** (II-B, [`window_estimates`]): overlapping
//!    time windows, k-means (k-means++ seeding from a seeded xoshiro256++,
//!    so deterministic per seed) on the accepted positions of each, the
//!    centre of the most populated cluster as the window's position and the
//!    mean orientation of the same members (principal eigenvector of
//!    `Σ q qᵀ`) as its orientation, at the members' mean time.
//! 4. **Kalman filter and RTS smoother** (II-C, [`smooth`]): the
//!    constant-velocity model of eqs. 1-7 with white-acceleration process
//!    noise and variable time steps (steps at frames without a window
//!    estimate are prediction-only), then eqs. 8-9. Orientation is smoothed
//!    by the same filter on the rotation vector relative to a running
//!    reference (the predicted orientation of each step; see
//!    [`kalman`]).
//! 5. **Output** ([`track`] → [`Track`]): the smoothed `T_WD` as a
//!    [`tagtwin_core::Trajectory`] over the spans with estimates only, the
//!    gaps it does not bridge, and for a report every stage: raw
//!    per-observation poses, window estimates, filtered and smoothed states
//!    (the paper's Fig. 3).
//!
//! Frames follow docs/FORMATS.md: `W` world, `D` device, `C` camera optical
//! frame, `M<id>` marker (+z out of the printed face). Nothing here reads
//! files.
//!
//! ```
//! use nalgebra::{Isometry3, Point3, Vector3};
//! use tagtwin_core::Marker;
//! use tagtwin_track::{
//!     FrameObservations, MarkerMap, MarkerObservation, TrackConfig, track,
//! };
//!
//! // One marker at the world origin facing +y; the device (camera at the
//! // device origin, T_DC = identity) moves along x, 1 m in front of it,
//! // looking at the marker.
//! let world_from_marker = Isometry3::face_towards(
//!     &Point3::origin(), &Point3::new(0.0, 1.0, 0.0), &Vector3::z());
//! let markers = MarkerMap::new(&[Marker { id: 3, world_from_marker, size_m: 0.1 }]).unwrap();
//! let frames: Vec<FrameObservations> = (0..60)
//!     .map(|i| {
//!         let t = i as f64 / 30.0;
//!         let eye = Point3::new(-0.2 + 0.2 * t, 1.0, 0.0);
//!         let world_from_camera = Isometry3::face_towards(&eye, &Point3::origin(), &-Vector3::z());
//!         let camera_from_marker = world_from_camera.inverse() * world_from_marker;
//!         FrameObservations {
//!             time_s: t,
//!             markers: vec![MarkerObservation {
//!                 marker_id: 3,
//!                 camera_from_marker,
//!                 reprojection_error_px: Some(0.3),
//!             }],
//!         }
//!     })
//!     .collect();
//!
//! let out = track(&frames, &markers, &Isometry3::identity(), &TrackConfig::default()).unwrap();
//! let (t0, t1) = out.trajectory.span_s().unwrap();
//! assert!(t0 < 0.3 && t1 > 1.6 && out.gaps.is_empty());
//! let p = out.trajectory.interpolate(1.0).unwrap().translation.vector;
//! assert!((p - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-4, "{p}");
//! assert_eq!(out.screened.diagnostics[0].accepted, 1);
//! ```

pub mod cluster;
pub mod error;
pub mod kalman;
pub mod observe;
pub mod pipeline;
pub mod window;

pub use cluster::{KMeans, kmeans, mean_rotation};
pub use error::TrackError;
pub use observe::{
    FrameDiagnostics, FrameObservations, MarkerMap, MarkerObservation, QualityConfig, RawEstimate,
    Rejection, RejectionCounts, Screened, ViewAngle, screen_frames, world_from_device,
};
pub use pipeline::{
    Estimates, Gap, KalmanConfig, OutputTimes, Smoothing, StateSample, Track, TrackConfig, smooth,
    track, track_with_covariances, track_with_sigmas,
};
pub use window::{WindowConfig, WindowEstimate, WindowTime, window_estimates};
