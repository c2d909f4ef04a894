//! Simulated marker observations: what a fiducial detector and planar PnP
//! would report for each camera frame of a scan (observations.csv), made
//! from the true poses with the error model of
//! [`MarkerObservationConfig`].

use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{Camera, FrameObservations, Marker, MarkerObservation, Pose};

use crate::config::MarkerObservationConfig;
use crate::noise;
use crate::scene::Motion;

/// Key stream of the observation draws.
const STREAM: u64 = 0x0b5e;

/// Draw indices within one (frame, marker).
const MISS: u64 = 0;
const FLIP: u64 = 1;
const ROT: u64 = 2; // 2, 3, 4
const TRANS: u64 = 5; // 5, 6, 7
const REPROJ: u64 = 8;

/// How far outside the image the undistorted (pinhole) projection of a
/// corner may fall and still count, as a fraction of the image size: with
/// strong polynomial distortion, points far outside the field of view can
/// be mapped back into the image; this excludes them.
const PINHOLE_MARGIN: f64 = 0.25;

/// The pixel position of a camera-frame point when it is inside the image,
/// in front of the camera and inside the pinhole image plus a margin.
fn pixel_in_image(cam: &Camera, p: &Point3<f64>) -> Option<[f64; 2]> {
    if p.z <= 1e-3 {
        return None;
    }
    let (w, h) = (f64::from(cam.width), f64::from(cam.height));
    let (u0, v0) = (cam.fx * p.x / p.z + cam.cx, cam.fy * p.y / p.z + cam.cy);
    let (mw, mh) = (PINHOLE_MARGIN * w, PINHOLE_MARGIN * h);
    if !(u0 > -mw && u0 < w + mw && v0 > -mh && v0 < h + mh) {
        return None;
    }
    let px = cam.project(p)?;
    ((0.0..w).contains(&px.x) && (0.0..h).contains(&px.y)).then_some([px.x, px.y])
}

/// Whether `marker` is detectable from the camera pose `camera_from_marker`
/// (`T_CM`): all four corners inside the image and in front of the camera,
/// the camera in front of the printed face, the projected side at least
/// `min_side_px`.
pub fn in_view(cam: &Camera, marker: &Marker, camera_from_marker: &Pose, min_side_px: f64) -> bool {
    if camera_from_marker.inverse().translation.vector.z <= 0.0 {
        return false;
    }
    let mut px = [[0.0; 2]; 4];
    for (k, c) in marker.corners_in_marker().iter().enumerate() {
        let p = camera_from_marker * Point3::new(c[0], c[1], c[2]);
        match pixel_in_image(cam, &p) {
            Some(q) => px[k] = q,
            None => return false,
        }
    }
    let side: f64 = (0..4)
        .map(|k| {
            let (a, b) = (px[k], px[(k + 1) % 4]);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
        })
        .sum::<f64>()
        / 4.0;
    side >= min_side_px
}

/// The other planar-PnP solution of a marker seen at `camera_from_marker`:
/// its normal mirrored about the line of sight to its centre, the centre
/// kept. Head-on the two coincide.
pub fn flipped(camera_from_marker: &Pose) -> Pose {
    let t = camera_from_marker.translation.vector;
    let Some(v) = t.try_normalize(1e-12) else {
        return *camera_from_marker;
    };
    let n = camera_from_marker.rotation * Vector3::z();
    let n_flip = 2.0 * n.dot(&v) * v - n;
    let turn = UnitQuaternion::rotation_between(&n, &n_flip).unwrap_or_else(|| {
        // n and n_flip opposite: n is perpendicular to the line of sight;
        // turn about the line of sight.
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(v), std::f64::consts::PI)
    });
    Pose::from_parts(Translation3::from(t), turn * camera_from_marker.rotation)
}

/// The observations of every camera frame from 0 to `end_s`: the true
/// `T_CM = (T_WD(t) · T_DC)⁻¹ · T_WM` of each marker in view, with the
/// errors of `cfg`. Deterministic per seed; frames without a detection are
/// kept (empty), so that a tracker sees the gaps.
pub fn observe_markers(
    motion: &Motion,
    cam: &Camera,
    markers: &[Marker],
    end_s: f64,
    cfg: &MarkerObservationConfig,
    seed: u64,
) -> Vec<FrameObservations> {
    let n = (end_s.max(0.0) * cfg.camera_rate_hz + 1e-9).floor() as u64 + 1;
    let rot_sigma = cfg.rotation_noise_deg.to_radians();
    (0..n)
        .map(|i| {
            let time_s = i as f64 / cfg.camera_rate_hz;
            let camera_from_world = (motion.pose(time_s) * cam.device_from_camera).inverse();
            let mut seen = Vec::new();
            for m in markers {
                let t_cm = camera_from_world * m.world_from_marker;
                if !in_view(cam, m, &t_cm, cfg.min_side_px) {
                    continue;
                }
                let k = |part: u64| noise::key(seed, &[STREAM, i, u64::from(m.id), part]);
                if noise::uniform(k(MISS)) < cfg.miss_prob {
                    continue;
                }
                let base = if noise::uniform(k(FLIP)) < cfg.flip_prob {
                    flipped(&t_cm)
                } else {
                    t_cm
                };
                let range = t_cm.translation.vector.norm();
                let d_rot = Vector3::from_fn(|r, _| noise::normal(k(ROT + r as u64)) * rot_sigma);
                let sig = [
                    cfg.lateral_noise_fraction,
                    cfg.lateral_noise_fraction,
                    cfg.axial_noise_fraction,
                ];
                let d_t =
                    Vector3::from_fn(|r, _| noise::normal(k(TRANS + r as u64)) * sig[r] * range);
                let camera_from_marker = Pose::from_parts(
                    Translation3::from(base.translation.vector + d_t),
                    UnitQuaternion::from_scaled_axis(d_rot) * base.rotation,
                );
                let e = cfg.reprojection_error_px;
                seen.push(MarkerObservation {
                    marker_id: m.id,
                    camera_from_marker,
                    reprojection_error_px: (e > 0.0)
                        .then(|| e * (1.0 + noise::normal(k(REPROJ)).abs())),
                });
            }
            FrameObservations {
                time_s,
                markers: seen,
            }
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::preset;
    use nalgebra::Isometry3;

    fn camera() -> Camera {
        Camera {
            width: 1280,
            height: 720,
            fx: 910.0,
            fy: 910.0,
            cx: 640.0,
            cy: 360.0,
            distortion: [0.08, -0.15, 0.0, 0.0, 0.05],
            device_from_camera: Isometry3::identity(),
            dictionary: None,
        }
    }

    /// A marker at the origin seen head-on from `d` m: its face toward the
    /// camera (the camera's +z is the marker's -z).
    fn head_on(d: f64) -> Pose {
        Pose::from_parts(
            Translation3::new(0.0, 0.0, d),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        )
    }

    #[test]
    fn view_checks_corners_facing_and_size() {
        let cam = camera();
        let m = Marker {
            id: 0,
            world_from_marker: Pose::identity(),
            size_m: 0.1,
        };
        assert!(in_view(&cam, &m, &head_on(1.0), 20.0));
        // 0.1 m at 5 m is 18 px: too small.
        assert!(!in_view(&cam, &m, &head_on(5.0), 20.0));
        // Seen from behind (the camera's +z along the marker's +z).
        let behind = Pose::from_parts(Translation3::new(0.0, 0.0, 1.0), UnitQuaternion::identity());
        assert!(!in_view(&cam, &m, &behind, 20.0));
        // Shifted so one corner leaves the image on the right: at 1 m the
        // image spans x in about +-0.70 m.
        let mut off = head_on(1.0);
        off.translation.vector.x = 0.67;
        assert!(!in_view(&cam, &m, &off, 20.0));
        off.translation.vector.x = 0.5;
        assert!(in_view(&cam, &m, &off, 20.0));
        // Far outside the field of view, where the distortion polynomial
        // folds points back into the image: not seen.
        off.translation.vector.x = 3.0;
        assert!(!in_view(&cam, &m, &off, 20.0));
    }

    #[test]
    fn flip_mirrors_the_normal_about_the_line_of_sight() {
        // Seen head-on: the flip changes nothing.
        let p = head_on(1.0);
        assert!(flipped(&p).rotation.angle_to(&p.rotation) < 1e-9);
        // Turned 20 deg about its vertical axis: the flip turns it to -20.
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 20f64.to_radians());
        let p = Pose::from_parts(p.translation, p.rotation * tilt);
        let f = flipped(&p);
        assert_eq!(f.translation, p.translation);
        let n = |q: &Pose| q.rotation * Vector3::z();
        let los = -Vector3::z();
        let ang = |q: &Pose| n(q).angle(&los).to_degrees();
        assert!((ang(&f) - 20.0).abs() < 1e-9, "{}", ang(&f));
        assert!((n(&f).x + n(&p).x).abs() < 1e-12);
        assert!((f.rotation.angle_to(&p.rotation).to_degrees() - 40.0).abs() < 1e-9);
    }

    #[test]
    fn shelf_markers_frames_see_markers_with_the_configured_noise() {
        let sc = preset("shelf-markers", 1).unwrap();
        let cam = sc.camera.clone().unwrap();
        let ds = crate::simulate(&sc, 1, &mut |_| {}).unwrap();
        let frames = &ds.observations;
        let end = ds.stats.duration_s;
        assert_eq!(frames.len() as u64, (end * 30.0).floor() as u64 + 1);
        let seen: usize = frames.iter().map(|f| f.markers.len()).sum();
        let empty = frames.iter().filter(|f| f.markers.is_empty()).count();
        // Seed 1: 1490 frames, 2011 observations, 38 frames see none (the
        // device between marker rows at the ends of a pass).
        assert!(seen as f64 > 1.2 * frames.len() as f64, "{seen}");
        assert!(empty < frames.len() / 20, "{empty}");
        // Deterministic.
        let again = observe_markers(
            &sc.motion,
            &cam,
            &ds.markers,
            end,
            &sc.config.marker_observations,
            1,
        );
        assert_eq!(&again, frames);
        // Errors against the truth: depth about 1.5 % of the range, rotation
        // about 1 deg per axis, a few flips.
        let mut depth = Vec::new();
        let mut flips = 0usize;
        for f in frames {
            let c_w = (sc.motion.pose(f.time_s) * cam.device_from_camera).inverse();
            for o in &f.markers {
                let m = ds.markers.iter().find(|m| m.id == o.marker_id).unwrap();
                let t = c_w * m.world_from_marker;
                let r = t.translation.vector.norm();
                depth.push((o.camera_from_marker.translation.z - t.translation.z) / r);
                if o.camera_from_marker
                    .rotation
                    .angle_to(&t.rotation)
                    .to_degrees()
                    > 8.0
                {
                    flips += 1;
                }
            }
        }
        let sd = (depth.iter().map(|d| d * d).sum::<f64>() / depth.len() as f64).sqrt();
        assert!((sd - 0.015).abs() < 0.002, "{sd}");
        let rate = flips as f64 / seen as f64;
        assert!(rate > 0.003 && rate < 0.025, "{rate}");
    }
}
