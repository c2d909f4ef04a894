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
//!    `max_marker_rms_px` (it moved, or was misread), is not used.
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
    if !(size > 1e-3) {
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
