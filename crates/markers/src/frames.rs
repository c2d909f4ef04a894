//! A folder of camera frames, detection and pose in every image, in
//! parallel: the per-frame observations the tracker takes (`tagtwin track
//! --frames`, the demo's tracked row), with what went wrong per frame.
//!
//! No file IO here: the caller lists the frames (frames.csv) and passes a
//! loader that reads one image by its path.

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;
use tagtwin_core::{Camera, Frame, FrameObservations, GrayImage, Marker, MarkerObservation};

use crate::detect::DetectConfig;
use crate::dictionary::Dictionary;
use crate::frame::{PosedDetection, detect_poses};
use crate::joint::{FramePoseMode, MarkerView, UnmappedMarkers};
use crate::resolve::{FramePose, resolve_frames};
use crate::selfmap::{SelfMapped, map_unmapped, view_of};

/// What became of one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameReport {
    /// Image file, relative to the frames folder.
    pub file: String,
    /// Markers detected (any id of the dictionary).
    pub detected: usize,
    /// Detections without a pose (degenerate corners).
    pub pose_failed: usize,
    /// Why the image could not be used, when it could not.
    pub error: Option<String>,
    /// How the frame's pose was formed from its mapped markers, or why it
    /// has none (`None` in [`FramePoseMode::PerMarker`] and for unusable
    /// images).
    pub frame_pose: Option<FramePose>,
    /// Mapped markers rejected as disagreeing with the others.
    pub disagreeing: usize,
}

/// Every frame of a folder: the observations for the tracker (one entry per
/// frame listed, empty for unusable frames) and a report per frame, both in
/// the order of the list.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectedFrames {
    /// Per-frame marker observations (`T_CM`).
    pub observations: Vec<FrameObservations>,
    /// Per-frame detection report.
    pub reports: Vec<FrameReport>,
    /// Detections of ids absent from the marker map, `(id, count)` by id.
    pub unknown_ids: Vec<(usize, usize)>,
    /// Per frame, the one-sigma camera position of its pose per axis of
    /// `W`, m (from the joint pose's covariance; `None` without a pose or
    /// in [`FramePoseMode::PerMarker`]): the weights for
    /// `tagtwin_track::track_with_sigmas`.
    pub frame_position_sigma_m: Vec<Option<nalgebra::Vector3<f64>>>,
    /// Per frame, the covariance of the camera position of its pose in
    /// `W`, m² (`JointPose::position_covariance_m2`; `None` as above): the
    /// weights for `tagtwin_track::track_with_covariances`.
    pub frame_position_covariance_m2: Vec<Option<nalgebra::Matrix3<f64>>>,
    /// The markers not in the map that were mapped from the scan and used
    /// beside the map's ([`crate::selfmap`]; empty with
    /// [`UnmappedMarkers::Ignore`]).
    pub self_mapped: Vec<SelfMapped>,
}

impl DetectedFrames {
    /// Frames whose image could not be used.
    pub fn failed(&self) -> impl Iterator<Item = &FrameReport> {
        self.reports.iter().filter(|r| r.error.is_some())
    }

    /// Markers detected over all frames.
    pub fn markers_detected(&self) -> usize {
        self.reports.iter().map(|r| r.detected).sum()
    }
}

/// Why no frame of a folder gave observations.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FramesError {
    /// frames.csv lists nothing.
    #[error("{csv}: frames.csv lists no frames. Fix: one row per image, time_s,file")]
    NoFrames {
        /// The frames.csv, for the message.
        csv: String,
    },
    /// [`frames_from_detections`] was given detections or reports for
    /// another number of frames than listed.
    #[error(
        "{frames} frames listed but detections for {detections} and reports for {reports}. Fix: pass detect_all's output for the same frames"
    )]
    Mismatch {
        /// Frames listed.
        frames: usize,
        /// Frames with detections given.
        detections: usize,
        /// Reports given.
        reports: usize,
    },
    /// Every image failed; the first one's reason.
    #[error("{dir}: none of the {n} frames could be read: {first}")]
    NoneReadable {
        /// The folder.
        dir: String,
        /// Frames listed.
        n: usize,
        /// Why the first one failed.
        first: String,
    },
}

/// The side length to pose a marker id with: its own from the map, or for
/// an id the map lacks (the tracker rejects it and counts it) the most
/// common side of the map.
pub fn marker_side_lookup(markers: &[Marker]) -> impl Fn(usize) -> Option<f64> + Sync + '_ {
    let mut sides: Vec<f64> = markers.iter().map(|m| m.size_m).collect();
    sides.sort_by(f64::total_cmp);
    let mut common = None;
    let mut best = 0;
    for s in &sides {
        let n = sides.iter().filter(|x| (*x - s).abs() < 1e-9).count();
        if n > best {
            best = n;
            common = Some(*s);
        }
    }
    move |id| {
        markers
            .iter()
            .find(|m| m.id as usize == id)
            .map(|m| m.size_m)
            .or(common)
    }
}

/// Per frame, its time and the mapped markers it saw with a pose, as
/// [`crate::resolve_frames`] takes them (`found` from [`detect_all`], one
/// entry per frame of `frames`).
pub fn mapped_views(
    frames: &[Frame],
    found: &[Vec<PosedDetection>],
    markers: &[Marker],
) -> Vec<(f64, Vec<MarkerView>)> {
    frames
        .iter()
        .zip(found)
        .map(|(f, ds)| {
            let v = ds
                .iter()
                .filter_map(|d| {
                    let m = markers.iter().find(|m| m.id as usize == d.detection.id)?;
                    let p = d.pose.as_ref()?;
                    let mut solutions = vec![(p.camera_from_marker, p.reprojection_error_px)];
                    solutions.extend(p.alternative);
                    Some(MarkerView {
                        id: m.id,
                        corners: d.detection.corners,
                        size_m: m.size_m,
                        world_from_marker: m.world_from_marker,
                        solutions,
                        map_sigma_px: 0.0,
                    })
                })
                .collect();
            (f.time_s, v)
        })
        .collect()
}

/// Detect and pose the markers of `dict` in every frame of `dir` (listed
/// in `frames`, file names relative to `dir`), in parallel. `load(path)`
/// reads one image as grayscale (an error is the frame's reason); `tick` is
/// called once per frame done (a progress bar). An image of another size
/// than `camera` is refused, with the fix. Errors when the list is empty
/// or no image could be used. [`detect_all`] then [`frames_from_detections`].
pub fn detect_frames<L>(
    dir: &Path,
    frames: &[Frame],
    load: L,
    camera: &Camera,
    dict: &Dictionary,
    markers: &[Marker],
    config: &DetectConfig,
    tick: &(dyn Fn() + Sync),
) -> Result<DetectedFrames, FramesError>
where
    L: Fn(&Path) -> Result<GrayImage, String> + Sync,
{
    if frames.is_empty() {
        return Err(FramesError::NoFrames {
            csv: dir.join("frames.csv").display().to_string(),
        });
    }
    let (found, reports) = detect_all(dir, frames, load, camera, dict, markers, config, tick);
    frames_from_detections(dir, frames, found, reports, camera, markers, config)
}

/// The per-image step of [`detect_frames`] for every frame, in parallel:
/// each frame's posed detections and its report (detection counts or why
/// the image could not be used), in the order of `frames`.
pub fn detect_all<L>(
    dir: &Path,
    frames: &[Frame],
    load: L,
    camera: &Camera,
    dict: &Dictionary,
    markers: &[Marker],
    config: &DetectConfig,
    tick: &(dyn Fn() + Sync),
) -> (Vec<Vec<PosedDetection>>, Vec<FrameReport>)
where
    L: Fn(&Path) -> Result<GrayImage, String> + Sync,
{
    let size_of = marker_side_lookup(markers);
    let results: Vec<(Vec<PosedDetection>, FrameReport)> = frames
        .par_iter()
        .map(|f| {
            let path = dir.join(&f.file);
            let mut report = FrameReport {
                file: f.file.clone(),
                ..FrameReport::default()
            };
            let mut found = Vec::new();
            match load(&path) {
                Err(e) => report.error = Some(e),
                Ok(img) if (img.width, img.height) != (camera.width, camera.height) => {
                    report.error = Some(format!(
                        "{}: the image is {} x {} pixels, camera.toml says {} x {}. Fix: use the camera.toml of the camera that took these frames (or scale its intrinsics)",
                        path.display(),
                        img.width,
                        img.height,
                        camera.width,
                        camera.height
                    ));
                }
                Ok(img) => {
                    found = detect_poses(&img, dict, config, camera, &size_of);
                    report.detected = found.len();
                    report.pose_failed = found.iter().filter(|d| d.pose.is_none()).count();
                }
            }
            tick();
            (found, report)
        })
        .collect();
    results.into_iter().unzip()
}

/// The observations of [`detect_frames`] from [`detect_all`]'s detections
/// and reports (one entry per frame of `frames`): the frame poses of
/// `config.frame_pose` (resolved in time order), unmapped ids kept for the
/// tracker to count. `dir` names the folder in errors.
pub fn frames_from_detections(
    dir: &Path,
    frames: &[Frame],
    found: Vec<Vec<PosedDetection>>,
    mut reports: Vec<FrameReport>,
    camera: &Camera,
    markers: &[Marker],
    config: &DetectConfig,
) -> Result<DetectedFrames, FramesError> {
    if frames.is_empty() {
        return Err(FramesError::NoFrames {
            csv: dir.join("frames.csv").display().to_string(),
        });
    }
    if found.len() != frames.len() || reports.len() != frames.len() {
        return Err(FramesError::Mismatch {
            frames: frames.len(),
            detections: found.len(),
            reports: reports.len(),
        });
    }
    let observation = |d: &PosedDetection| {
        d.pose.as_ref().map(|p| MarkerObservation {
            marker_id: d.detection.id as u32,
            camera_from_marker: p.camera_from_marker,
            reprojection_error_px: Some(p.reprojection_error_px),
        })
    };
    let map = |id: usize| markers.iter().find(|m| m.id as usize == id);
    let mut unknown: BTreeMap<usize, usize> = BTreeMap::new();
    for d in found.iter().flatten() {
        if d.pose.is_some() && map(d.detection.id).is_none() {
            *unknown.entry(d.detection.id).or_default() += 1;
        }
    }
    let mut self_mapped = Vec::new();
    let mut sigmas = vec![None; frames.len()];
    let mut covariances = vec![None; frames.len()];
    let observations: Vec<FrameObservations> = match config.frame_pose.mode {
        FramePoseMode::PerMarker => frames
            .iter()
            .zip(&found)
            .map(|(f, ds)| FrameObservations {
                time_s: f.time_s,
                markers: ds.iter().filter_map(observation).collect(),
            })
            .collect(),
        FramePoseMode::Joint => {
            let mut views = mapped_views(frames, &found, markers);
            let mut resolved = resolve_frames(&views, camera, &config.frame_pose);
            if config.frame_pose.unmapped == UnmappedMarkers::Map {
                self_mapped = map_unmapped(
                    frames,
                    &found,
                    markers,
                    &resolved,
                    camera,
                    &config.frame_pose,
                );
                if !self_mapped.is_empty() {
                    for ((_, vs), ds) in views.iter_mut().zip(&found) {
                        vs.extend(ds.iter().filter_map(|d| {
                            let m = self_mapped
                                .iter()
                                .find(|m| m.id as usize == d.detection.id)?;
                            view_of(m, d.detection.corners, camera)
                        }));
                    }
                    resolved = resolve_frames(&views, camera, &config.frame_pose);
                }
            }
            frames
                .iter()
                .zip(&found)
                .zip(resolved.iter().zip(&views))
                .zip(
                    reports
                        .iter_mut()
                        .zip(sigmas.iter_mut().zip(covariances.iter_mut())),
                )
                .map(|(((f, ds), (r, (_, vs))), (report, (sigma, cov)))| {
                    if report.error.is_none() {
                        report.frame_pose = Some(r.outcome);
                    }
                    // Unmapped ids stay, for the tracker to count.
                    let mut obs: Vec<MarkerObservation> = ds
                        .iter()
                        .filter(|d| map(d.detection.id).is_none())
                        .filter_map(observation)
                        .collect();
                    if let Some(p) = &r.pose {
                        report.disagreeing = p.rejected.len();
                        *sigma = Some(p.position_sigma_m());
                        *cov = Some(p.position_covariance_m2());
                        // The frame's pose, as an observation of its
                        // largest marker used: T_CM = T_CW T_WM.
                        // (A frame steadied by self-mapped markers alone
                        // has none: it gets no pose.)
                        let anchor = vs
                            .iter()
                            .filter(|v| p.used.contains(&v.id) && map(v.id as usize).is_some())
                            .max_by(|a, b| a.shortest_side_px().total_cmp(&b.shortest_side_px()));
                        if let Some(v) = anchor {
                            obs.push(MarkerObservation {
                                marker_id: v.id,
                                camera_from_marker: p.camera_from_world * v.world_from_marker,
                                reprojection_error_px: Some(p.rms_px),
                            });
                        }
                    }
                    FrameObservations {
                        time_s: f.time_s,
                        markers: obs,
                    }
                })
                .collect()
        }
    };
    let out = DetectedFrames {
        observations,
        reports,
        unknown_ids: unknown.into_iter().collect(),
        frame_position_sigma_m: sigmas,
        frame_position_covariance_m2: covariances,
        self_mapped,
    };
    if out.failed().count() == out.reports.len() {
        return Err(FramesError::NoneReadable {
            dir: dir.display().to_string(),
            n: out.reports.len(),
            first: out.reports[0].error.clone().unwrap_or_default(),
        });
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Isometry3;

    fn marker(id: u32, size_m: f64) -> Marker {
        Marker {
            id,
            world_from_marker: Isometry3::identity(),
            size_m,
        }
    }

    fn frame(i: usize) -> Frame {
        Frame {
            time_s: i as f64 * 0.1,
            file: format!("{i:06}.png"),
            depth_file: None,
        }
    }

    fn camera(width: u32, height: u32) -> Camera {
        Camera {
            width,
            height,
            fx: 120.0,
            fy: 120.0,
            cx: f64::from(width - 1) / 2.0,
            cy: f64::from(height - 1) / 2.0,
            distortion: [0.0; 5],
            device_from_camera: Isometry3::identity(),
            dictionary: None,
        }
    }

    #[test]
    fn unknown_ids_get_the_most_common_side() {
        let m = [marker(1, 0.05), marker(2, 0.08), marker(3, 0.08)];
        let side = marker_side_lookup(&m);
        assert_eq!(side(1), Some(0.05));
        assert_eq!(side(9), Some(0.08));
        assert_eq!(marker_side_lookup(&[])(1), None);
    }

    #[test]
    fn a_marker_is_found_and_posed_and_bad_frames_are_reported() {
        let dict = Dictionary::named("DICT_4X4_50").unwrap();
        let cam = camera(120, 120);
        let mut img = GrayImage::new(120, 120, 255);
        let m = dict.render_marker(7, 10, 1).unwrap();
        for y in 0..60 {
            for x in 0..60 {
                img.set(x + 30, y + 30, m.get(x, y).unwrap());
            }
        }
        let frames = [frame(0), frame(1), frame(2)];
        let load = |p: &Path| match p.file_name().and_then(|n| n.to_str()) {
            Some("000000.png") => Ok(img.clone()),
            Some("000001.png") => Ok(GrayImage::new(64, 64, 255)),
            _ => Err("unreadable".to_string()),
        };
        let n = std::sync::atomic::AtomicUsize::new(0);
        let tick = || {
            n.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        };
        let d = detect_frames(
            Path::new("f"),
            &frames,
            load,
            &cam,
            &dict,
            &[marker(3, 0.05)],
            &DetectConfig::default(),
            &tick,
        )
        .unwrap();
        assert_eq!(n.into_inner(), 3);
        assert_eq!(d.reports[0].detected, 1);
        assert_eq!(
            d.observations[0].markers.len() + d.reports[0].pose_failed,
            1
        );
        assert_eq!(d.markers_detected(), 1);
        // Id 7 is not in the map of id 3: counted when it was posed.
        assert_eq!(d.unknown_ids, vec![(7, d.observations[0].markers.len())]);
        let e = d.reports[1].error.as_deref().unwrap();
        assert!(
            e.contains("64 x 64 pixels, camera.toml says 120 x 120"),
            "{e}"
        );
        assert_eq!(d.reports[2].error.as_deref(), Some("unreadable"));
        assert_eq!(d.failed().count(), 2);
    }

    #[test]
    fn no_frames_or_no_usable_frame_is_an_error() {
        let dict = Dictionary::named("DICT_4X4_50").unwrap();
        let cam = camera(120, 120);
        let run = |frames: &[Frame]| {
            detect_frames(
                Path::new("f"),
                frames,
                |_: &Path| Err("gone".to_string()),
                &cam,
                &dict,
                &[],
                &DetectConfig::default(),
                &|| {},
            )
        };
        assert!(matches!(run(&[]), Err(FramesError::NoFrames { .. })));
        let e = run(&[frame(0), frame(1)]).unwrap_err();
        assert_eq!(e.to_string(), "f: none of the 2 frames could be read: gone");
    }
}
