//! `tagtwin track`: the device trajectory from camera frames (markers
//! detected and posed in every image, [`tagtwin_markers::detect_frames`]) or from
//! per-frame marker detections (observations.csv), with per-frame
//! diagnostics and, against a reference, the ATE of every stage of the
//! pipeline.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::Deserialize;
use tagtwin_core::{Camera, Trajectory};
use tagtwin_markers::{DetectConfig, DetectedFrames, Dictionary, FrameReport};
use tagtwin_track::{FrameDiagnostics, MarkerMap, Rejection, Track, TrackConfig};

/// Flags of `track`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A frames folder (frames.csv + PNG or JPEG images): markers are
    /// detected and posed in every image, in parallel.
    #[arg(
        long,
        required_unless_present = "observations",
        conflicts_with = "observations"
    )]
    pub frames: Option<PathBuf>,
    /// Per-frame marker detections, `T_CM` per row (observations.csv, see
    /// docs/FORMATS.md), instead of --frames.
    #[arg(long)]
    pub observations: Option<PathBuf>,
    /// Marker dictionary of the frames (e.g. DICT_4X4_50,
    /// DICT_APRILTAG_36h11); default: camera.toml's `dictionary`.
    #[arg(long)]
    pub dictionary: Option<String>,
    /// With --frames: also write the detections as observations.csv (to
    /// re-run the tracker with other settings without detecting again).
    #[arg(long, requires = "frames")]
    pub write_observations: Option<PathBuf>,
    /// The camera (camera.toml); its translation/rotation are `T_DC`.
    #[arg(long)]
    pub camera: PathBuf,
    /// The marker map (markers.csv): `T_WM` of every marker.
    #[arg(long)]
    pub markers: PathBuf,
    /// Output device trajectory `T_WD` (TUM), over the spans with
    /// estimates only.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write a per-frame diagnostics CSV: time_s, seen, accepted, and
    /// rejected_<reason> per quality filter (written even when no
    /// trajectory can be estimated).
    #[arg(long)]
    pub diagnostics: Option<PathBuf>,
    /// TOML file with tracker settings (`[quality]`, `[windows]`,
    /// `[kalman]`, `max_gap_s`, `output`) and, for --frames, detector
    /// settings (`[detect]`); unknown keys are errors.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Longer stretches without estimates are gaps, not bridged (s);
    /// overrides the config file; default 1. Use the same value for
    /// `localize --max-gap-s`.
    #[arg(long)]
    pub max_gap_s: Option<f64>,
    /// Reference trajectory (TUM) to report the ATE of the raw,
    /// windowed, filtered and smoothed poses against.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Plot x, y, z over time for every stage (raw per-observation poses,
    /// window estimates, filtered, smoothed, and the truth when given; the
    /// paper's Fig. 3) to this PNG and its .svg twin.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// The dictionary: `--dictionary` first, else camera.toml's.
fn dictionary(flag: Option<&str>, camera: &Camera, camera_path: &Path) -> Result<Dictionary> {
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

impl Args {
    /// The input named on the command line (frames folder or
    /// observations.csv).
    fn input(&self) -> &Path {
        self.frames
            .as_deref()
            .or(self.observations.as_deref())
            .unwrap_or(Path::new("-"))
    }
}

/// Read the tracker settings (and the optional `[detect]` table), naming the
/// file, line and column in every error.
///
/// The file is parsed once, keeping spans; the `detect` table is taken out
/// and read as [`DetectConfig`], the rest as [`TrackConfig`] (strict:
/// unknown keys are errors in both).
fn load_config(path: &Path) -> Result<(TrackConfig, DetectConfig)> {
    use toml::de::{DeTable, Deserializer, ValueDeserializer};

    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the config file", path.display()))?;
    let fix = "Fix: use the settings of TrackConfig (quality, windows, kalman, max_gap_s, output) and [detect] (see `tagtwin track --help` and docs/FORMATS.md)";
    let bad = |mut e: toml::de::Error| {
        e.set_input(Some(&text));
        anyhow!("{}: {e}{fix}", path.display())
    };
    let mut root = DeTable::parse(&text).map_err(bad)?;
    let detect = root.get_mut().remove("detect");
    let detect = detect
        .map(|v| DetectConfig::deserialize(ValueDeserializer::from(v)))
        .transpose()
        .map_err(bad)?
        .unwrap_or_default();
    let track = TrackConfig::deserialize(Deserializer::from(root)).map_err(bad)?;
    Ok((track, detect))
}

/// Run `track`.
pub fn run(a: Args) -> Result<()> {
    let inputs = [
        ("--observations", a.observations.as_deref()),
        ("--camera", Some(a.camera.as_path())),
        ("--markers", Some(a.markers.as_path())),
        ("--config", a.config.as_deref()),
        ("--truth", a.truth.as_deref()),
    ];
    for out in [
        Some(&a.out),
        a.diagnostics.as_ref(),
        a.write_observations.as_ref(),
        a.plot.as_ref(),
    ]
    .into_iter()
    .flatten()
    {
        super::refuse_out_over_inputs(out, &inputs)?;
    }
    super::prepare_out_file(&a.out)?;
    if let Some(d) = &a.diagnostics {
        super::prepare_out_file(d)?;
    }
    if let Some(p) = &a.write_observations {
        super::prepare_out_file(p)?;
    }
    let camera = tagtwin_io::read_camera_file(&a.camera)?;
    let markers = tagtwin_io::read_markers_file(&a.markers)?;
    let truth = a
        .truth
        .as_deref()
        .map(tagtwin_io::read_tum_file)
        .transpose()?;
    let (mut cfg, detect) = match &a.config {
        Some(p) => load_config(p)?,
        None => (TrackConfig::default(), DetectConfig::default()),
    };
    if let Some(g) = a.max_gap_s {
        cfg.max_gap_s = g;
    }
    let input = a.input().to_path_buf();
    let what = |p: &Path| match &a.config {
        Some(c) => format!("{} (settings {})", p.display(), c.display()),
        None => p.display().to_string(),
    };
    cfg.validate()
        .with_context(|| format!("{}: bad tracker settings", what(&input)))?;
    let mut detected = None;
    let frames = match (&a.frames, &a.observations) {
        (Some(dir), _) => {
            detect.validate().map_err(|e| {
                anyhow!(
                    "{}: {e}",
                    a.config
                        .as_deref()
                        .unwrap_or(Path::new("--config"))
                        .display()
                )
            })?;
            let dict = dictionary(a.dictionary.as_deref(), &camera, &a.camera)?;
            let list = tagtwin_io::read_frames_dir(dir)?;
            let pb = crate::progress::bar(list.len() as u64, "frames");
            let d = tagtwin_markers::detect_frames(
                dir,
                &list,
                |p: &Path| tagtwin_io::read_gray_image_file(p).map_err(|e| e.to_string()),
                &camera,
                &dict,
                &markers,
                &detect,
                &|| pb.inc(1),
            );
            pb.finish_and_clear();
            let mut d = d?;
            if let Some(p) = &a.write_observations {
                tagtwin_io::write_observations_file(p, &d.observations)?;
            }
            let obs = std::mem::take(&mut d.observations);
            detected = Some(d);
            obs
        }
        (None, Some(p)) => tagtwin_io::read_observations_file(p)?,
        (None, None) => bail!("give --frames DIR or --observations observations.csv"),
    };
    let map = MarkerMap::new(&markers).with_context(|| a.markers.display().to_string())?;
    let t_dc = camera.device_from_camera;
    let screened = tagtwin_track::screen_frames(&frames, &map, &t_dc, &cfg.quality)
        .with_context(|| input.display().to_string())?;
    if let Some(d) = &a.diagnostics {
        let reports = detected.as_ref().map(|d| d.reports.as_slice());
        tagtwin_io::write_atomic(d, |w| write_diagnostics(w, &screened.diagnostics, reports))?;
    }
    let covariances = detected
        .as_ref()
        .map_or(&[][..], |d| d.frame_position_covariance_m2.as_slice());
    let out = tagtwin_track::track_with_covariances(&frames, covariances, &map, &t_dc, &cfg)
        .with_context(|| {
            format!(
                "{}: no trajectory (markers {}, camera {})",
                what(&input),
                a.markers.display(),
                a.camera.display()
            )
        })?;
    // Never a pose of NaN (inputs are range-checked; this guards the rest).
    let finite = |p: &tagtwin_core::Pose| {
        p.translation.vector.iter().all(|v| v.is_finite())
            && p.rotation.coords.iter().all(|v| v.is_finite())
    };
    if let Some(i) = out.trajectory.poses().iter().position(|p| !finite(p)) {
        anyhow::bail!(
            "{}: the tracker produced a non-finite pose at {} s (pose {} of {}); nothing written. Fix: check markers.csv and the observations for extreme values",
            what(&input),
            out.trajectory.times_s()[i],
            i + 1,
            out.trajectory.poses().len()
        );
    }
    tagtwin_io::write_tum_file(&a.out, &out.trajectory)?;
    if let Some(d) = &detected {
        print_detection_summary(d, &markers);
    }
    super::print_block(&tagtwin_report::track_summary(
        &out,
        &a.input().display().to_string(),
        cfg.max_gap_s,
    ));
    if let (Some(t), Some(path)) = (&truth, &a.truth) {
        super::print_block(&ate_table(&out, t, path)?);
    }
    outln!("  wrote {}", a.out.display());
    if let Some(d) = &a.diagnostics {
        outln!("  wrote {}", d.display());
    }
    if let Some(p) = &a.write_observations {
        outln!("  wrote {}", p.display());
    }
    if let Some(p) = &a.plot {
        for f in tagtwin_report::plot_track_stages(&out, truth.as_ref(), p)? {
            outln!("  wrote {}", f.display());
        }
    }
    Ok(())
}

/// A CSV cell, quoted when it must be.
fn csv_cell(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The diagnostics CSV: one row per frame in time order; with frames, also
/// the image, the markers detected, the detections without a pose and why
/// an image could not be used.
fn write_diagnostics(
    w: &mut dyn std::io::Write,
    rows: &[FrameDiagnostics],
    reports: Option<&[FrameReport]>,
) -> std::io::Result<()> {
    let mut header = String::from("time_s,seen,accepted");
    for r in Rejection::ALL {
        header.push_str(",rejected_");
        header.push_str(r.name());
    }
    if reports.is_some() {
        header.push_str(",file,detected,pose_failed,frame_pose,disagreeing,error");
    }
    writeln!(w, "{header}")?;
    for d in rows {
        write!(w, "{},{},{}", d.time_s, d.seen, d.accepted)?;
        for (_, n) in d.rejected.iter() {
            write!(w, ",{n}")?;
        }
        if let Some(r) = reports.and_then(|r| r.get(d.frame_index)) {
            write!(
                w,
                ",{},{},{},{},{},{}",
                csv_cell(&r.file),
                r.detected,
                r.pose_failed,
                r.frame_pose.map_or("", |p| p.name()),
                r.disagreeing,
                csv_cell(r.error.as_deref().unwrap_or(""))
            )?;
        }
        writeln!(w)?;
    }
    w.flush()
}

/// What detection found, and what went wrong, before the tracker's summary.
fn print_detection_summary(d: &DetectedFrames, markers: &[tagtwin_core::Marker]) {
    let detected: usize = d.reports.iter().map(|r| r.detected).sum();
    let pose_failed: usize = d.reports.iter().map(|r| r.pose_failed).sum();
    let failed: Vec<&FrameReport> = d.failed().collect();
    outln!(
        "detected {detected} markers in {} frames ({} unreadable, {pose_failed} detections without a pose)",
        d.reports.len(),
        failed.len()
    );
    let mut kinds: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    for p in d.reports.iter().filter_map(|r| r.frame_pose) {
        *kinds.entry(p.name()).or_default() += 1;
    }
    if !kinds.is_empty() {
        let list: Vec<String> = kinds.iter().map(|(k, n)| format!("{n} {k}")).collect();
        let disagreeing: usize = d.reports.iter().map(|r| r.disagreeing).sum();
        outln!(
            "frame poses: {}; {disagreeing} markers rejected as disagreeing with the others",
            list.join(", ")
        );
    }
    for r in failed.iter().take(5) {
        outln!("  frame {}: {}", r.file, r.error.as_deref().unwrap_or(""));
    }
    if failed.len() > 5 {
        outln!("  ... and {} more (see --diagnostics)", failed.len() - 5);
    }
    if !d.unknown_ids.is_empty() {
        let list: Vec<String> = d
            .unknown_ids
            .iter()
            .map(|(id, n)| format!("id {id} ({n}x)"))
            .collect();
        let known: Vec<String> = markers.iter().map(|m| m.id.to_string()).collect();
        outln!(
            "  markers not in markers.csv (rejected): {}; the map has ids {}",
            list.join(", "),
            known.join(", ")
        );
    }
    if !d.self_mapped.is_empty() {
        let list: Vec<String> = d
            .self_mapped
            .iter()
            .map(|m| format!("id {} ({} views, {:.0} mm)", m.id, m.views, m.size_m * 1e3))
            .collect();
        outln!(
            "  mapped from the scan and used beside the map's markers: {}",
            list.join(", ")
        );
    }
}

/// The ATE (translation part, no alignment) of every stage against the
/// reference, as a table.
fn ate_table(out: &Track, truth: &Trajectory, truth_path: &Path) -> Result<String> {
    let rows = tagtwin_report::track_stage_ates(out, truth)
        .with_context(|| format!("evaluating the stages against {}", truth_path.display()))?;
    let heading = format!(
        "ATE against {} (translation, no alignment; raw = accepted per-observation poses):",
        truth_path.display()
    );
    Ok(tagtwin_report::stage_ate_table(&heading, &rows))
}
