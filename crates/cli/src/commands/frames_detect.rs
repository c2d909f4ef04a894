//! `track --frames`: marker detection and pose in every image of a frames
//! folder, in parallel, into the per-frame observations the tracker takes,
//! with what went wrong per frame.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use rayon::prelude::*;
use serde::Deserialize;
use tagtwin_core::{Camera, FrameObservations, Marker, MarkerObservation};
use tagtwin_markers::{DetectConfig, Dictionary, detect_poses};

/// Detector settings, the `[detect]` table of `track --config`; every key
/// optional (defaults of [`DetectConfig`]).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectToml {
    /// Window sizes of the adaptive threshold, pixels (odd), e.g. `[7, 23]`.
    pub threshold_windows: Option<Vec<u32>>,
    /// A pixel is dark when below its window's mean minus this (grey levels).
    pub threshold_offset: Option<f64>,
    /// Minimum marker perimeter, fraction of the image's larger side.
    pub min_perimeter_rate: Option<f64>,
    /// Maximum marker perimeter, fraction of the image's larger side.
    pub max_perimeter_rate: Option<f64>,
    /// Shortest quadrilateral side, pixels.
    pub min_side_px: Option<f64>,
    /// Fraction of the border cells allowed to be wrong.
    pub max_border_error_rate: Option<f64>,
    /// Fraction of the dictionary's correctable bits to correct.
    pub error_correction_rate: Option<f64>,
    /// Minimum contrast between the brightest and darkest cell, grey levels.
    pub min_contrast: Option<f64>,
}

impl DetectToml {
    /// The detector settings, checked.
    pub fn config(&self) -> Result<DetectConfig, String> {
        let d = DetectConfig::default();
        let c = DetectConfig {
            threshold_windows: self
                .threshold_windows
                .clone()
                .unwrap_or(d.threshold_windows),
            threshold_offset: self.threshold_offset.unwrap_or(d.threshold_offset),
            min_perimeter_rate: self.min_perimeter_rate.unwrap_or(d.min_perimeter_rate),
            max_perimeter_rate: self.max_perimeter_rate.unwrap_or(d.max_perimeter_rate),
            min_side_px: self.min_side_px.unwrap_or(d.min_side_px),
            max_border_error_rate: self
                .max_border_error_rate
                .unwrap_or(d.max_border_error_rate),
            error_correction_rate: self
                .error_correction_rate
                .unwrap_or(d.error_correction_rate),
            min_contrast: self.min_contrast.unwrap_or(d.min_contrast),
            ..d
        };
        if c.threshold_windows.is_empty() || c.threshold_windows.iter().any(|w| *w < 3) {
            return Err("detect.threshold_windows must list window sizes of at least 3 px".into());
        }
        let checks = [
            ("threshold_offset", c.threshold_offset, 0.0, 255.0),
            ("min_perimeter_rate", c.min_perimeter_rate, 0.0, 4.0),
            ("max_perimeter_rate", c.max_perimeter_rate, 0.0, 16.0),
            ("min_side_px", c.min_side_px, 0.0, 1e6),
            ("max_border_error_rate", c.max_border_error_rate, 0.0, 1.0),
            ("error_correction_rate", c.error_correction_rate, 0.0, 1.0),
            ("min_contrast", c.min_contrast, 0.0, 255.0),
        ];
        for (key, v, lo, hi) in checks {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(format!("detect.{key} = {v} is outside [{lo}, {hi}]"));
            }
        }
        if c.max_perimeter_rate <= c.min_perimeter_rate {
            return Err("detect.max_perimeter_rate must exceed min_perimeter_rate".into());
        }
        Ok(c)
    }
}

/// What became of one frame.
#[derive(Clone, Debug, Default)]
pub struct FrameReport {
    /// Image file, relative to the frames folder.
    pub file: String,
    /// Markers detected (any id of the dictionary).
    pub detected: usize,
    /// Detections without a pose (degenerate corners).
    pub pose_failed: usize,
    /// Why the image could not be used, when it could not.
    pub error: Option<String>,
}

/// Every frame of a folder: the observations for the tracker (one entry per
/// frame listed in frames.csv, empty for unusable frames) and a report per
/// frame, both in frames.csv order.
pub struct DetectedFrames {
    /// Per-frame marker observations (`T_CM`).
    pub observations: Vec<FrameObservations>,
    /// Per-frame detection report.
    pub reports: Vec<FrameReport>,
    /// Detections of ids absent from markers.csv, by id.
    pub unknown_ids: Vec<(usize, usize)>,
}

impl DetectedFrames {
    /// Frames whose image could not be used.
    pub fn failed(&self) -> impl Iterator<Item = &FrameReport> {
        self.reports.iter().filter(|r| r.error.is_some())
    }
}

/// The side length to pose a marker id with: its own from markers.csv, or
/// for an id the map lacks (the tracker rejects it and counts it) the most
/// common side of the map.
fn side_lookup(markers: &[Marker]) -> impl Fn(usize) -> Option<f64> + Sync + '_ {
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

/// The dictionary: `--dictionary` first, else camera.toml's.
pub fn dictionary(flag: Option<&str>, camera: &Camera, camera_path: &Path) -> Result<Dictionary> {
    let name = flag.or(camera.dictionary.as_deref()).ok_or_else(|| {
        anyhow!(
            "{}: no marker dictionary. Fix: add e.g. dictionary = \"DICT_4X4_50\" to camera.toml or pass --dictionary",
            camera_path.display()
        )
    })?;
    Dictionary::named(name).map_err(|e| {
        let from = if flag.is_some() {
            "--dictionary".to_string()
        } else {
            camera_path.display().to_string()
        };
        anyhow!("{from}: {e}")
    })
}

/// Read, detect and pose every frame of `dir` (frames.csv inside), in
/// parallel, with a progress bar on a terminal.
pub fn detect_frames(
    dir: &Path,
    camera: &Camera,
    dict: &Dictionary,
    markers: &[Marker],
    config: &DetectConfig,
) -> Result<DetectedFrames> {
    let frames = tagtwin_io::read_frames_dir(dir)?;
    if frames.is_empty() {
        bail!(
            "{}: frames.csv lists no frames. Fix: one row per image, time_s,file",
            dir.join("frames.csv").display()
        );
    }
    let size_of = side_lookup(markers);
    let pb = crate::progress::bar(frames.len() as u64, "frames");
    let results: Vec<(FrameObservations, FrameReport)> = frames
        .par_iter()
        .map(|f| {
            let path: PathBuf = dir.join(&f.file);
            let mut report = FrameReport {
                file: f.file.clone(),
                ..FrameReport::default()
            };
            let mut obs = FrameObservations {
                time_s: f.time_s,
                markers: Vec::new(),
            };
            match tagtwin_io::read_gray_image_file(&path) {
                Err(e) => report.error = Some(e.to_string()),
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
                    let found = detect_poses(&img, dict, config, camera, &size_of);
                    report.detected = found.len();
                    for d in found {
                        match d.pose {
                            Some(p) => obs.markers.push(MarkerObservation {
                                marker_id: d.detection.id as u32,
                                camera_from_marker: p.camera_from_marker,
                                reprojection_error_px: Some(p.reprojection_error_px),
                            }),
                            None => report.pose_failed += 1,
                        }
                    }
                }
            }
            pb.inc(1);
            (obs, report)
        })
        .collect();
    pb.finish_and_clear();
    let (observations, reports): (Vec<_>, Vec<_>) = results.into_iter().unzip();
    let mut unknown: std::collections::BTreeMap<usize, usize> = Default::default();
    for o in &observations {
        for m in &o.markers {
            if !markers.iter().any(|k| k.id == m.marker_id) {
                *unknown.entry(m.marker_id as usize).or_default() += 1;
            }
        }
    }
    let out = DetectedFrames {
        observations,
        reports,
        unknown_ids: unknown.into_iter().collect(),
    };
    if out.failed().count() == out.reports.len() {
        let first = out.reports[0].error.clone().unwrap_or_default();
        return Err(anyhow!("{first}")).with_context(|| {
            format!(
                "{}: none of the {} frames could be read",
                dir.display(),
                out.reports.len()
            )
        });
    }
    Ok(out)
}
