//! Markers that are not in the map, mapped from the scan itself, so that
//! they can steady the frame poses where the map's own markers are few.
//!
//! A scene often holds printed markers whose ids the map lacks (other
//! labels, a neighbour's markers). Each one that stays put is as good a
//! landmark as a mapped one once its corners are known in `W`:
//!
//! 1. **Anchors**: the frames whose pose from the map's markers alone is
//!    certain to `anchor_sigma_m` (the covariance's largest position sigma).
//! 2. **Triangulation**: each corner `k` of an unmapped marker seen in at
//!    least `min_anchor_views` anchors is the point nearest to its rays,
//!    `X_k = (Σ Aᵢ)⁻¹ Σ Aᵢ cᵢ` with `Aᵢ = I − dᵢdᵢᵀ` (`cᵢ` the anchor's
//!    camera centre, `dᵢ` the corner's undistorted ray turned into `W`).
//! 3. **A square**: the marker's pose `T_WM` and side from the four points
//!    (centre, the edges' mean directions made orthonormal, the mean side).
//!    A marker whose points are not a square to 1 % of its side, or whose
//!    corners reproject in the anchors with a median RMS above
//!    `max_marker_rms_px` (it moved, or was misread), is not used. (A
//!    marker that moves along the camera's path can pass as a still one
//!    at another depth: the rays cannot tell.)
//! 4. **Weight**: its corners' position error in `W` is taken as the
//!    anchors' median position sigma (the anchors' pose errors do not
//!    average out), added to each view's corner sigma as
//!    `σ_map = f σ_W / z` pixels at the marker's depth `z`.
//!
//! The frames are then resolved again with these markers beside the map's
//! (a frame still needs one of the map's markers to get a pose: the
//! self-mapped ones only steady it). The tracker still counts their
//! observations as ids not in markers.csv.

use nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{Camera, Frame, Marker, Pose};

use crate::frame::PosedDetection;
use crate::joint::JointConfig;
use crate::pose::{estimate_pose, undistort};
use crate::resolve::ResolvedFrame;

/// A marker of the scene mapped from the scan.
#[derive(Clone, Debug, PartialEq)]
pub struct SelfMapped {
    /// Its id (not in the map).
    pub id: u32,
    /// `T_WM` from the triangulated corners.
    pub world_from_marker: Pose,
    /// Its side from the triangulated corners, m.
    pub size_m: f64,
    /// One-sigma position error of its corners in `W`, m.
    pub sigma_m: f64,
    /// Anchor frames it was triangulated from.
    pub views: usize,
}

/// The unmapped markers of a scan that can be mapped from its anchor frames
/// (module doc), by id. `resolved[i]` is frame `i`'s pose from the map's
/// markers alone.
pub fn map_unmapped(
    frames: &[Frame],
    found: &[Vec<PosedDetection>],
    markers: &[Marker],
    resolved: &[ResolvedFrame],
    camera: &Camera,
    cfg: &JointConfig,
) -> Vec<SelfMapped> {
    let mapped = |id: usize| markers.iter().any(|m| m.id as usize == id);
    // Anchors: (frame index, T_WC, position sigma).
    let anchors: Vec<(usize, Pose, f64)> = resolved
        .iter()
        .enumerate()
        .filter(|(i, _)| *i < frames.len() && *i < found.len())
        .filter_map(|(i, r)| {
            let p = r.pose.as_ref()?;
            let s = p.position_sigma_m().max();
            (s <= cfg.anchor_sigma_m).then(|| (i, p.world_from_camera(), s))
        })
        .collect();
    if anchors.is_empty() {
        return Vec::new();
    }
    let mut sigmas: Vec<f64> = anchors.iter().map(|a| a.2).collect();
    sigmas.sort_by(f64::total_cmp);
    let anchor_sigma = sigmas[sigmas.len() / 2];
    let mut ids: Vec<usize> = anchors
        .iter()
        .flat_map(|(i, _, _)| found[*i].iter().map(|d| d.detection.id))
        .filter(|&id| !mapped(id))
        .collect();
    ids.sort_unstable();
    ids.dedup();
    let mut out = Vec::new();
    for id in ids {
        // (T_WC, corners) of every anchor that saw it once.
        let seen: Vec<(Pose, [[f64; 2]; 4])> = anchors
            .iter()
            .filter_map(|(i, wc, _)| {
                let mut it = found[*i].iter().filter(|d| d.detection.id == id);
                let d = it.next()?;
                it.next().is_none().then_some((*wc, d.detection.corners))
            })
            .collect();
        if seen.len() < cfg.min_anchor_views {
            continue;
        }
        let Some(points) = triangulate(&seen, camera) else {
            continue;
        };
        let Some((wm, size)) = fit_square(&points) else {
            continue;
        };
        let mut rms: Vec<f64> = seen
            .iter()
            .filter_map(|(wc, c)| reprojection_rms(camera, &wc.inverse(), &wm, size, c))
            .collect();
        if rms.len() < seen.len() {
            continue;
        }
        rms.sort_by(f64::total_cmp);
        if rms[rms.len() / 2] > cfg.max_marker_rms_px {
            continue;
        }
        out.push(SelfMapped {
            id: id as u32,
            world_from_marker: wm,
            size_m: size,
            sigma_m: anchor_sigma,
            views: seen.len(),
        });
    }
    out
}

/// The four corners nearest to their rays, `None` when the rays are too
/// close to parallel.
fn triangulate(seen: &[(Pose, [[f64; 2]; 4])], camera: &Camera) -> Option<[Point3<f64>; 4]> {
    let mut out = [Point3::origin(); 4];
    for (k, o) in out.iter_mut().enumerate() {
        let mut a = Matrix3::zeros();
        let mut b = Vector3::zeros();
        for (wc, corners) in seen {
            let [x, y] = undistort(camera, corners[k]);
            let d = (wc.rotation * Vector3::new(x, y, 1.0)).normalize();
            let ai = Matrix3::identity() - d * d.transpose();
            a += ai;
            b += ai * wc.translation.vector;
        }
        // A baseline that fixes depth: the smallest eigenvalue of Σ Aᵢ
        // away from 0 (parallel rays leave it near 0).
        let e = nalgebra::SymmetricEigen::new(a);
        if e.eigenvalues.min() < 1e-4 * seen.len() as f64 {
            return None;
        }
        *o = Point3::from(a.try_inverse()? * b);
    }
    Some(out)
}

/// `T_WM` and side of four corners in OpenCV's order (`(−h, h)`, `(h, h)`,
/// `(h, −h)`, `(−h, −h)` in the marker's plane), `None` unless they form a
/// square to 1 % of its side.
fn fit_square(p: &[Point3<f64>; 4]) -> Option<(Pose, f64)> {
    let centre = Point3::from((p[0].coords + p[1].coords + p[2].coords + p[3].coords) / 4.0);
    let x = ((p[1] - p[0]) + (p[2] - p[3])) / 2.0;
    let y = ((p[0] - p[3]) + (p[1] - p[2])) / 2.0;
    let size = (x.norm() + y.norm()) / 2.0;
    if size.is_nan() || size <= 1e-3 {
        return None;
    }
    let xa = x.normalize();
    let ya = (y - xa * xa.dot(&y)).normalize();
    let za = xa.cross(&ya);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[xa, ya, za]));
    let wm = Pose::from_parts(
        Translation3::from(centre.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    );
    let h = size / 2.0;
    let square = [[-h, h], [h, h], [h, -h], [-h, -h]];
    let worst = p
        .iter()
        .zip(square)
        .map(|(q, [a, b])| (wm * Point3::new(a, b, 0.0) - q).norm())
        .fold(0.0, f64::max);
    (worst <= 0.01 * size).then_some((wm, size))
}

fn reprojection_rms(
    camera: &Camera,
    cw: &Pose,
    wm: &Pose,
    size: f64,
    corners: &[[f64; 2]; 4],
) -> Option<f64> {
    let h = size / 2.0;
    let mut s = 0.0;
    for ([a, b], c) in [[-h, h], [h, h], [h, -h], [-h, -h]].iter().zip(corners) {
        let q = camera.project(&(cw * (wm * Point3::new(*a, *b, 0.0))))?;
        s += (q.x - c[0]).powi(2) + (q.y - c[1]).powi(2);
    }
    Some((s / 4.0).sqrt())
}

/// A self-mapped marker's view in one frame: its planar solutions with its
/// own side, and the map's error as extra corner sigma at its depth.
pub(crate) fn view_of(
    m: &SelfMapped,
    corners: [[f64; 2]; 4],
    camera: &Camera,
) -> Option<crate::joint::MarkerView> {
    let p = estimate_pose(&corners, m.size_m, camera)?;
    let z = p.camera_from_marker.translation.vector.z.max(1e-3);
    let mut solutions = vec![(p.camera_from_marker, p.reprojection_error_px)];
    solutions.extend(p.alternative);
    Some(crate::joint::MarkerView {
        id: m.id,
        corners,
        size_m: m.size_m,
        world_from_marker: m.world_from_marker,
        solutions,
        map_sigma_px: camera.fx.max(camera.fy) * m.sigma_m / z,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::detect::Detection;
    use crate::frames::mapped_views;
    use crate::resolve::resolve_frames;

    fn camera() -> Camera {
        Camera {
            width: 960,
            height: 540,
            fx: 700.0,
            fy: 700.0,
            cx: 480.0,
            cy: 270.0,
            distortion: [0.05, -0.1, 0.0, 0.0, 0.0],
            device_from_camera: Pose::identity(),
            dictionary: None,
        }
    }

    fn on_wall(x: f64, z: f64) -> Pose {
        let face = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        Pose::from_parts(Translation3::new(x, 0.0, z), face)
    }

    /// Twenty frames along x, 1.5 m from the wall y = 0: four mapped
    /// markers and the unmapped id 9 (at `unmapped(frame)`), all in view.
    fn scan(
        unmapped: impl Fn(usize) -> Pose,
    ) -> (Vec<Frame>, Vec<Vec<PosedDetection>>, Vec<Marker>) {
        let cam = camera();
        let markers: Vec<Marker> = [(0, -0.4, 0.0), (1, 0.4, 0.0), (2, 0.0, 0.3), (3, 0.3, -0.3)]
            .map(|(id, x, z)| Marker {
                id,
                world_from_marker: on_wall(x, z),
                size_m: 0.1,
            })
            .to_vec();
        let mut frames = Vec::new();
        let mut found = Vec::new();
        for k in 0..20 {
            let x = -0.5 + 0.05 * k as f64;
            let wc = Pose::face_towards(
                &Point3::new(x, -1.5, 0.1),
                &Point3::new(0.0, 0.0, 0.0),
                &-Vector3::z(),
            );
            let cw = wc.inverse();
            let mut ds = Vec::new();
            let all = markers
                .iter()
                .map(|m| (m.id as usize, m.world_from_marker, m.size_m))
                .chain(std::iter::once((9, unmapped(k), 0.08)));
            for (id, wm, size) in all {
                let h = size / 2.0;
                let mut corners = [[0.0; 2]; 4];
                for (c, [a, b]) in corners.iter_mut().zip([[-h, h], [h, h], [h, -h], [-h, -h]]) {
                    let p = cam.project(&(cw * (wm * Point3::new(a, b, 0.0)))).unwrap();
                    *c = [p.x, p.y];
                }
                ds.push(PosedDetection {
                    detection: Detection {
                        id,
                        corners,
                        hamming: 0,
                    },
                    pose: estimate_pose(&corners, 0.1, &cam),
                });
            }
            frames.push(Frame {
                time_s: 0.1 * k as f64,
                file: format!("{k}.png"),
                depth_file: None,
            });
            found.push(ds);
        }
        (frames, found, markers)
    }

    #[test]
    fn a_still_unmapped_marker_is_recovered_exactly_and_a_moving_one_is_not_used() {
        let cam = camera();
        let cfg = JointConfig {
            corner_sigma_px: 0.1,
            ..JointConfig::default()
        };
        let truth = on_wall(-0.1, -0.25);
        let (frames, found, markers) = scan(|_| truth);
        let views = mapped_views(&frames, &found, &markers);
        let resolved = resolve_frames(&views, &cam, &cfg);
        let m = map_unmapped(&frames, &found, &markers, &resolved, &cam, &cfg);
        assert_eq!(m.len(), 1, "{m:?}");
        assert_eq!((m[0].id, m[0].views), (9, 20));
        let dt = (m[0].world_from_marker.translation.vector - truth.translation.vector).norm();
        let dr = m[0].world_from_marker.rotation.angle_to(&truth.rotation);
        assert!(dt < 1e-6 && dr < 1e-6, "{dt} m, {dr} rad");
        assert!((m[0].size_m - 0.08).abs() < 1e-6, "{}", m[0].size_m);
        // Its view adds the map's error as corner sigma.
        let v = view_of(&m[0], found[3][4].detection.corners, &cam).unwrap();
        assert!(
            v.map_sigma_px > 0.0 && v.map_sigma_px < 1.0,
            "{}",
            v.map_sigma_px
        );
        // Too few anchors: not mapped.
        let few = JointConfig {
            min_anchor_views: 21,
            ..cfg
        };
        assert!(map_unmapped(&frames, &found, &markers, &resolved, &cam, &few).is_empty());
        // A marker that slides up 1 cm per frame is not a landmark. (One
        // that slides along the camera's path can look like a still one
        // at another depth, with another side: not detectable from the
        // rays.)
        let (frames, found, markers) = scan(|k| on_wall(-0.1, -0.25 + 0.01 * k as f64));
        let views = mapped_views(&frames, &found, &markers);
        let resolved = resolve_frames(&views, &cam, &cfg);
        assert!(map_unmapped(&frames, &found, &markers, &resolved, &cam, &cfg).is_empty());
    }
}
