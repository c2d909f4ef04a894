//! Marker observations, the device pose each one implies (II-A), and the
//! paper's quality filters (II-B) with a count of every rejection per frame.

use std::collections::BTreeMap;
use std::fmt;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use tagtwin_core::{Marker, Pose};

use crate::error::TrackError;

// The observation types are the vocabulary of observations.csv and live in
// tagtwin-core, so that tagtwin-io can read them; re-exported here.
pub use tagtwin_core::{FrameObservations, MarkerObservation};

/// `T_WD = T_WM · T_CM⁻¹ · T_DC⁻¹`: the device pose in the world implied by
/// one marker observation, from the marker's known pose `T_WM`, the observed
/// `T_CM` and the camera's mounting `T_DC` (`Camera::device_from_camera`).
pub fn world_from_device(
    world_from_marker: &Pose,
    camera_from_marker: &Pose,
    device_from_camera: &Pose,
) -> Pose {
    world_from_marker * camera_from_marker.inverse() * device_from_camera.inverse()
}

/// The known markers by id (markers.csv), validated.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerMap {
    markers: BTreeMap<u32, Marker>,
}

impl MarkerMap {
    /// A map from markers with distinct ids, finite unit-quaternion poses and
    /// positive finite sizes.
    pub fn new(markers: &[Marker]) -> Result<Self, TrackError> {
        let mut map = BTreeMap::new();
        for m in markers {
            if !pose_is_valid(&m.world_from_marker) {
                return Err(TrackError::InvalidMarker {
                    id: m.id,
                    reason: "its pose is not finite or its quaternion is not of unit norm",
                });
            }
            if !(m.size_m.is_finite() && m.size_m > 0.0) {
                return Err(TrackError::InvalidMarker {
                    id: m.id,
                    reason: "its size_m is not a positive number",
                });
            }
            if map.insert(m.id, m.clone()).is_some() {
                return Err(TrackError::DuplicateMarker { id: m.id });
            }
        }
        Ok(MarkerMap { markers: map })
    }

    /// The marker with this id.
    pub fn get(&self, id: u32) -> Option<&Marker> {
        self.markers.get(&id)
    }

    /// Number of markers.
    pub fn len(&self) -> usize {
        self.markers.len()
    }

    /// True when the map has no marker.
    pub fn is_empty(&self) -> bool {
        self.markers.is_empty()
    }

    /// The markers in id order.
    pub fn iter(&self) -> impl Iterator<Item = &Marker> {
        self.markers.values()
    }
}

/// Finite translation and a quaternion within 1e-6 of unit norm.
pub(crate) fn pose_is_valid(p: &Pose) -> bool {
    let q = p.rotation.coords;
    p.translation.vector.iter().all(|v| v.is_finite())
        && q.iter().all(|v| v.is_finite())
        && (q.norm() - 1.0).abs() < 1e-6
}

/// Which angle the viewing-angle filter bounds. The paper speaks of "the
/// angle between the camera's facing direction and the marker's z vector",
/// and justifies it by the marker's foreshortening, which the line of sight
/// decides.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ViewAngle {
    /// The angle between the marker's +z and the ray from the marker's
    /// centre to the camera: 0 when the camera looks at the face head-on,
    /// wherever the marker is in the image. Decides foreshortening.
    #[default]
    LineOfSight,
    /// The angle between the marker's +z and the reversed optical axis (the
    /// camera's facing direction): also grows when a marker seen head-on
    /// sits near the image border.
    OpticalAxis,
}

/// The quality conditions of II-B. The paper gives no values; the defaults
/// suit 10 cm markers and a 1280x720 camera with a focal length of about
/// 900 px (a marker 3 m away spans about 30 px).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QualityConfig {
    /// `R_min`: observations with the camera closer than this to the
    /// marker's centre are rejected, m. Default 0.15.
    pub min_range_m: f64,
    /// `R_max`: observations with the camera further than this from the
    /// marker's centre are rejected, m. Default 3.0.
    pub max_range_m: f64,
    /// `ang_max`: observations seen at a larger viewing angle are rejected,
    /// degrees. Default 60.
    pub max_view_angle_deg: f64,
    /// Which angle `max_view_angle_deg` bounds. Default line of sight.
    pub view_angle: ViewAngle,
    /// Not in the paper: observations whose reported reprojection error
    /// exceeds this are rejected, pixels; checked only for observations
    /// that carry one (`inf` turns it off). Default 4.
    pub max_reprojection_error_px: f64,
}

impl Default for QualityConfig {
    fn default() -> Self {
        QualityConfig {
            min_range_m: 0.15,
            max_range_m: 3.0,
            max_view_angle_deg: 60.0,
            view_angle: ViewAngle::LineOfSight,
            max_reprojection_error_px: 4.0,
        }
    }
}

impl QualityConfig {
    /// Check the settings, naming the field that is wrong.
    pub fn validate(&self) -> Result<(), TrackError> {
        let bad = |field, value, expected| {
            Err(TrackError::InvalidConfig {
                field,
                value,
                expected,
            })
        };
        if !(self.min_range_m.is_finite() && self.min_range_m >= 0.0) {
            return bad(
                "quality.min_range_m",
                self.min_range_m,
                "a finite number >= 0",
            );
        }
        if self.max_range_m.is_nan() || self.max_range_m <= self.min_range_m {
            return bad(
                "quality.max_range_m",
                self.max_range_m,
                "a number greater than min_range_m",
            );
        }
        if !(self.max_view_angle_deg > 0.0 && self.max_view_angle_deg <= 180.0) {
            return bad(
                "quality.max_view_angle_deg",
                self.max_view_angle_deg,
                "in (0, 180]",
            );
        }
        if self.max_reprojection_error_px.is_nan() || self.max_reprojection_error_px <= 0.0 {
            return bad(
                "quality.max_reprojection_error_px",
                self.max_reprojection_error_px,
                "a number > 0 (inf turns the check off)",
            );
        }
        Ok(())
    }
}

/// Why an observation was not used. Conditions are checked in this order and
/// the first that fails is the reason.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Rejection {
    /// The marker id is not in markers.csv.
    UnknownMarker,
    /// `T_CM` is not finite or its quaternion is not of unit norm.
    InvalidPose,
    /// The reported reprojection error exceeds the limit (or is not finite).
    ReprojectionError,
    /// The camera is behind the marker's printed face (II-B, first
    /// condition).
    BehindMarker,
    /// The camera is closer to the marker than `R_min`.
    TooClose,
    /// The camera is further from the marker than `R_max`.
    TooFar,
    /// The viewing angle exceeds `ang_max`.
    ViewAngle,
}

impl Rejection {
    /// Every reason, in checking order.
    pub const ALL: [Rejection; 7] = [
        Rejection::UnknownMarker,
        Rejection::InvalidPose,
        Rejection::ReprojectionError,
        Rejection::BehindMarker,
        Rejection::TooClose,
        Rejection::TooFar,
        Rejection::ViewAngle,
    ];

    /// A snake_case name, fit for a CSV column (`rejected_<name>`).
    pub fn name(self) -> &'static str {
        match self {
            Rejection::UnknownMarker => "unknown_marker",
            Rejection::InvalidPose => "invalid_pose",
            Rejection::ReprojectionError => "reprojection_error",
            Rejection::BehindMarker => "behind_marker",
            Rejection::TooClose => "too_close",
            Rejection::TooFar => "too_far",
            Rejection::ViewAngle => "view_angle",
        }
    }

    /// A phrase for messages.
    pub fn describe(self) -> &'static str {
        match self {
            Rejection::UnknownMarker => "marker id not in markers.csv",
            Rejection::InvalidPose => "non-finite or non-unit pose",
            Rejection::ReprojectionError => "reprojection error over the limit",
            Rejection::BehindMarker => "camera behind the marker",
            Rejection::TooClose => "closer than min_range_m",
            Rejection::TooFar => "further than max_range_m",
            Rejection::ViewAngle => "viewing angle over max_view_angle_deg",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.describe())
    }
}

/// Rejections counted by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RejectionCounts([usize; 7]);

impl RejectionCounts {
    /// Observations rejected for `reason`.
    pub fn get(&self, reason: Rejection) -> usize {
        self.0[reason.index()]
    }

    /// Count one more rejection for `reason`.
    pub fn add(&mut self, reason: Rejection) {
        self.0[reason.index()] += 1;
    }

    /// Add all counts of `other`.
    pub fn merge(&mut self, other: &RejectionCounts) {
        for (a, b) in self.0.iter_mut().zip(other.0) {
            *a += b;
        }
    }

    /// All rejections.
    pub fn total(&self) -> usize {
        self.0.iter().sum()
    }

    /// `(reason, count)` for every reason, in checking order, zeros included.
    pub fn iter(&self) -> impl Iterator<Item = (Rejection, usize)> + '_ {
        Rejection::ALL.iter().map(|&r| (r, self.get(r)))
    }
}

impl fmt::Display for RejectionCounts {
    /// The non-zero counts, e.g. `3 further than max_range_m, 1 camera
    /// behind the marker`, or `none`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let parts: Vec<String> = self
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(r, n)| format!("{n} {r}"))
            .collect();
        if parts.is_empty() {
            f.write_str("none")
        } else {
            f.write_str(&parts.join(", "))
        }
    }
}

/// One row of the per-frame diagnostics table.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameDiagnostics {
    /// Index of the frame in the input slice.
    pub frame_index: usize,
    /// Frame time, s.
    pub time_s: f64,
    /// Marker observations in the frame.
    pub seen: usize,
    /// Observations that passed every filter.
    pub accepted: usize,
    /// The others, by reason.
    pub rejected: RejectionCounts,
}

/// The device pose implied by one observation of a known marker with a valid
/// pose (Fig. 3's blue dots), and what the filters said about it.
#[derive(Clone, Debug, PartialEq)]
pub struct RawEstimate {
    /// Index of the frame in the input slice.
    pub frame_index: usize,
    /// Frame time, s.
    pub time_s: f64,
    /// The observed marker.
    pub marker_id: u32,
    /// `T_WD` from this observation alone.
    pub world_from_device: Pose,
    /// Distance from the marker's centre to the camera, m.
    pub range_m: f64,
    /// The viewing angle of [`QualityConfig::view_angle`], degrees.
    pub view_angle_deg: f64,
    /// `None` when accepted, else why not.
    pub rejection: Option<Rejection>,
    /// Covariance of the device position in `W`, m², when the detector
    /// gave one ([`crate::track_with_covariances`]); the Kalman filter
    /// then weighs the observation by it.
    pub position_covariance_m2: Option<nalgebra::Matrix3<f64>>,
}

impl RawEstimate {
    /// True when the observation passed every filter.
    pub fn accepted(&self) -> bool {
        self.rejection.is_none()
    }
}

/// What the filters made of the frames: every device pose computed, and the
/// diagnostics table. Both in time order (ties in input order).
#[derive(Clone, Debug, PartialEq)]
pub struct Screened {
    /// Device poses of every observation of a known marker with a valid
    /// pose, accepted or not.
    pub raw: Vec<RawEstimate>,
    /// One row per input frame.
    pub diagnostics: Vec<FrameDiagnostics>,
}

impl Screened {
    /// Totals over all frames: `(seen, accepted, rejected by reason)`.
    pub fn totals(&self) -> (usize, usize, RejectionCounts) {
        let mut rejected = RejectionCounts::default();
        let (mut seen, mut accepted) = (0, 0);
        for d in &self.diagnostics {
            seen += d.seen;
            accepted += d.accepted;
            rejected.merge(&d.rejected);
        }
        (seen, accepted, rejected)
    }
}

/// Geometry of one observation in the marker's frame.
struct Geometry {
    range_m: f64,
    view_angle_deg: f64,
    in_front: bool,
}

fn geometry(camera_from_marker: &Pose, which: ViewAngle) -> Geometry {
    let marker_from_camera = camera_from_marker.inverse();
    let camera_in_marker: Vector3<f64> = marker_from_camera.translation.vector;
    let range_m = camera_in_marker.norm();
    let cos = match which {
        ViewAngle::LineOfSight => {
            if range_m > 0.0 {
                camera_in_marker.z / range_m
            } else {
                1.0
            }
        }
        // The optical axis (+z of C) in M, reversed, against +z of M.
        ViewAngle::OpticalAxis => -(marker_from_camera.rotation * Vector3::z()).z,
    };
    Geometry {
        range_m,
        view_angle_deg: cos.clamp(-1.0, 1.0).acos().to_degrees(),
        in_front: camera_in_marker.z > 0.0,
    }
}

/// Apply the quality filters to every observation of every frame and
/// compute the device pose of each observation of a known marker.
///
/// Frames may come in any order; the outputs are sorted by time. Errors: a
/// non-finite frame time, an invalid `device_from_camera`, invalid settings.
pub fn screen_frames(
    frames: &[FrameObservations],
    markers: &MarkerMap,
    device_from_camera: &Pose,
    cfg: &QualityConfig,
) -> Result<Screened, TrackError> {
    cfg.validate()?;
    if !pose_is_valid(device_from_camera) {
        return Err(TrackError::InvalidDeviceFromCamera);
    }
    if let Some((i, f)) = frames
        .iter()
        .enumerate()
        .find(|(_, f)| !f.time_s.is_finite())
    {
        return Err(TrackError::NonFiniteTime {
            frame: i,
            time_s: f.time_s,
        });
    }
    let mut order: Vec<usize> = (0..frames.len()).collect();
    order.sort_by(|&a, &b| frames[a].time_s.total_cmp(&frames[b].time_s));
    let mut raw = Vec::new();
    let mut diagnostics = Vec::with_capacity(frames.len());
    for i in order {
        let frame = &frames[i];
        let mut row = FrameDiagnostics {
            frame_index: i,
            time_s: frame.time_s,
            seen: frame.markers.len(),
            accepted: 0,
            rejected: RejectionCounts::default(),
        };
        for obs in &frame.markers {
            let Some(marker) = markers.get(obs.marker_id) else {
                row.rejected.add(Rejection::UnknownMarker);
                continue;
            };
            if !pose_is_valid(&obs.camera_from_marker) {
                row.rejected.add(Rejection::InvalidPose);
                continue;
            }
            let g = geometry(&obs.camera_from_marker, cfg.view_angle);
            let rejection = if obs
                .reprojection_error_px
                .is_some_and(|e| e.is_nan() || e > cfg.max_reprojection_error_px)
            {
                Some(Rejection::ReprojectionError)
            } else if !g.in_front {
                Some(Rejection::BehindMarker)
            } else if g.range_m < cfg.min_range_m {
                Some(Rejection::TooClose)
            } else if g.range_m > cfg.max_range_m {
                Some(Rejection::TooFar)
            } else if g.view_angle_deg > cfg.max_view_angle_deg {
                Some(Rejection::ViewAngle)
            } else {
                None
            };
            match rejection {
                Some(r) => row.rejected.add(r),
                None => row.accepted += 1,
            }
            raw.push(RawEstimate {
                frame_index: i,
                time_s: frame.time_s,
                marker_id: obs.marker_id,
                world_from_device: world_from_device(
                    &marker.world_from_marker,
                    &obs.camera_from_marker,
                    device_from_camera,
                ),
                range_m: g.range_m,
                view_angle_deg: g.view_angle_deg,
                rejection,
                position_covariance_m2: None,
            });
        }
        diagnostics.push(row);
    }
    Ok(Screened { raw, diagnostics })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion};
    use std::f64::consts::FRAC_PI_2;

    fn close(a: &Pose, b: &Pose, tol: f64) -> bool {
        (a.translation.vector - b.translation.vector).norm() < tol
            && a.rotation.angle_to(&b.rotation) < tol
    }

    /// The optical frame (x right, y down, z forward) in a device frame
    /// (x forward, y left, z up).
    fn r_dc() -> UnitQuaternion<f64> {
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::new(
            0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        )))
    }

    #[test]
    fn identity_extrinsic_camera_facing_marker() {
        // Marker at the world origin, face +z. Camera 2 m up the marker's
        // normal looking down at it: the camera's z is -z_W, x is x_W, so y is
        // -y_W (a 180 deg turn about x). Then the marker is 2 m ahead:
        // T_CM = (Rx(pi), [0, 0, 2]).
        let t_wm = Pose::identity();
        let r_cm = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let t_cm = Isometry3::from_parts(Translation3::new(0.0, 0.0, 2.0), r_cm);
        let t_wd = world_from_device(&t_wm, &t_cm, &Pose::identity());
        assert!((t_wd.translation.vector - Vector3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
        assert!((t_wd.rotation * Vector3::z() - (-Vector3::z())).norm() < 1e-12);
        let g = geometry(&t_cm, ViewAngle::LineOfSight);
        assert!(g.in_front && (g.range_m - 2.0).abs() < 1e-12 && g.view_angle_deg.abs() < 1e-6);
    }

    #[test]
    fn hand_computed_with_extrinsic_and_rotated_marker() {
        // Marker 1 m along +y_W on a wall, its face toward -y_W (like the
        // shelf-markers scene): x_M = +x_W, y_M = +z_W, z_M = -y_W.
        let r_wm = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            Vector3::x(),
            Vector3::z(),
            -Vector3::y(),
        ]));
        let t_wm = Isometry3::from_parts(
            Translation3::new(0.0, 1.0, 0.5),
            UnitQuaternion::from_rotation_matrix(&r_wm),
        );
        // The device stands at (0.2, -0.5, 0.5), x forward along +y_W (it
        // faces the wall), z up; the camera is 5 cm ahead of the device
        // origin (T_DC translation (0.05, 0, 0)), optical frame as usual.
        let r_wd = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2);
        let t_wd_true = Isometry3::from_parts(Translation3::new(0.2, -0.5, 0.5), r_wd);
        let t_dc = Isometry3::from_parts(Translation3::new(0.05, 0.0, 0.0), r_dc());
        // Camera at (0.2, -0.45, 0.5) in W, looking along +y_W. The marker
        // centre relative to the camera in W: (-0.2, 1.45, 0). In C: x_C is
        // right = +x_W... the device's -y is right; device y = -x_W, so
        // x_C = -y_D = +x_W; y_C = -z_D = -z_W; z_C = x_D = +y_W. Marker in
        // C: (-0.2, 0, 1.45). Its axes in C: x_M = x_W -> (1, 0, 0),
        // y_M = z_W -> (0, -1, 0), z_M = -y_W -> (0, 0, -1).
        let r_cm = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[Vector3::x(), -Vector3::y(), -Vector3::z()]),
        ));
        let t_cm = Isometry3::from_parts(Translation3::new(-0.2, 0.0, 1.45), r_cm);
        let t_wd = world_from_device(&t_wm, &t_cm, &t_dc);
        assert!(close(&t_wd, &t_wd_true, 1e-12), "{t_wd} vs {t_wd_true}");
        // The same composition written out point by point: the device origin.
        let p = t_wm * (t_cm.inverse() * (t_dc.inverse() * Point3::origin()));
        assert!((p.coords - Vector3::new(0.2, -0.5, 0.5)).norm() < 1e-12);
        // Seen from 1.4637 m at atan(0.2 / 1.45) = 7.853 deg off the normal.
        let g = geometry(&t_cm, ViewAngle::LineOfSight);
        assert!((g.range_m - (0.2f64.powi(2) + 1.45f64.powi(2)).sqrt()).abs() < 1e-12);
        assert!((g.view_angle_deg - (0.2f64 / 1.45).atan().to_degrees()).abs() < 1e-9);
        // The optical axis is exactly anti-parallel to z_M: 0 deg.
        assert!(geometry(&t_cm, ViewAngle::OpticalAxis).view_angle_deg < 1e-6);
    }

    fn obs(id: u32, t_cm: Pose) -> MarkerObservation {
        MarkerObservation {
            marker_id: id,
            camera_from_marker: t_cm,
            reprojection_error_px: None,
        }
    }

    /// `T_CM` of a marker at the origin seen from `camera_in_marker`, the
    /// camera looking at the marker centre.
    fn looking_at(camera_in_marker: Vector3<f64>) -> Pose {
        let eye = Point3::from(camera_in_marker);
        // face_towards: the camera's +z toward the target, y down-ish.
        let t_mc = Isometry3::face_towards(&eye, &Point3::origin(), &(-Vector3::y()));
        t_mc.inverse()
    }

    #[test]
    fn each_filter_rejects_its_case() {
        let map = MarkerMap::new(&[Marker {
            id: 7,
            world_from_marker: Pose::identity(),
            size_m: 0.1,
        }])
        .unwrap();
        let cfg = QualityConfig::default();
        let mut nan = looking_at(Vector3::new(0.0, 0.0, 1.0));
        nan.translation.vector.x = f64::NAN;
        let tilted = 70f64.to_radians();
        let frames = vec![FrameObservations {
            time_s: 1.0,
            markers: vec![
                obs(7, looking_at(Vector3::new(0.0, 0.0, 1.0))),
                obs(8, looking_at(Vector3::new(0.0, 0.0, 1.0))),
                obs(7, nan),
                MarkerObservation {
                    reprojection_error_px: Some(9.0),
                    ..obs(7, looking_at(Vector3::new(0.0, 0.0, 1.0)))
                },
                obs(7, looking_at(Vector3::new(0.0, 0.0, -1.0))),
                obs(7, looking_at(Vector3::new(0.0, 0.0, 0.1))),
                obs(7, looking_at(Vector3::new(0.0, 0.0, 3.5))),
                obs(7, looking_at(Vector3::new(tilted.sin(), 0.0, tilted.cos()))),
                MarkerObservation {
                    reprojection_error_px: Some(1.0),
                    ..obs(7, looking_at(Vector3::new(0.5, 0.0, 1.0)))
                },
            ],
        }];
        let s = screen_frames(&frames, &map, &Pose::identity(), &cfg).unwrap();
        let d = &s.diagnostics[0];
        assert_eq!((d.seen, d.accepted), (9, 2));
        for r in Rejection::ALL {
            assert_eq!(d.rejected.get(r), 1, "{r:?}");
        }
        // Unknown and invalid observations have no raw pose.
        assert_eq!(s.raw.len(), 7);
        let reasons: Vec<_> = s.raw.iter().map(|r| r.rejection).collect();
        assert_eq!(
            reasons,
            vec![
                None,
                Some(Rejection::ReprojectionError),
                Some(Rejection::BehindMarker),
                Some(Rejection::TooClose),
                Some(Rejection::TooFar),
                Some(Rejection::ViewAngle),
                None
            ]
        );
        assert!((s.raw[5].view_angle_deg - 70.0).abs() < 1e-9);
        // The accepted device position is the camera's (identity T_DC).
        assert!((s.raw[0].world_from_device.translation.vector - Vector3::z()).norm() < 1e-12);
        assert!(
            d.rejected
                .to_string()
                .contains("1 camera behind the marker")
        );
    }

    #[test]
    fn rejects_bad_maps_and_inputs() {
        let m = Marker {
            id: 1,
            world_from_marker: Pose::identity(),
            size_m: 0.1,
        };
        assert!(matches!(
            MarkerMap::new(&[m.clone(), m.clone()]),
            Err(TrackError::DuplicateMarker { id: 1 })
        ));
        let mut bad = m.clone();
        bad.size_m = 0.0;
        assert!(MarkerMap::new(&[bad]).is_err());
        let mut bad = m.clone();
        bad.world_from_marker.translation.vector.y = f64::INFINITY;
        assert!(MarkerMap::new(&[bad]).is_err());
        let map = MarkerMap::new(&[m]).unwrap();
        let frames = vec![FrameObservations {
            time_s: f64::NAN,
            markers: vec![],
        }];
        let err = screen_frames(&frames, &map, &Pose::identity(), &QualityConfig::default());
        assert!(matches!(
            err,
            Err(TrackError::NonFiniteTime { frame: 0, .. })
        ));
        let cfg = QualityConfig {
            max_range_m: 0.1,
            ..QualityConfig::default()
        };
        let err = screen_frames(&[], &map, &Pose::identity(), &cfg).unwrap_err();
        assert!(err.to_string().contains("quality.max_range_m"), "{err}");
    }
}
