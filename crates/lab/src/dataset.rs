//! A simulated dataset as a folder of files (`tagtwin simulate`, the
//! demo's `data/`): the simulator's [`tagtwin_sim::Dataset`] laid out as
//! tagtwin-io's [`tagtwin_io::Dataset`] with scene.json (scenario, seed,
//! settings, statistics, the world, the drawn link constants), written all
//! or nothing, optionally with the rendered camera frames of a marker scan.

use std::path::Path;

use rayon::prelude::*;
use tagtwin_core::{EpcError, Frame, Trajectory, TrajectoryError};
use tagtwin_io::IoError;
use tagtwin_locate::pipeline::Progress;
use tagtwin_sim::{Dataset, ImageRenderer, Scenario};

/// The folder of rendered frames inside a dataset.
pub const FRAMES_DIR: &str = "frames";

/// Why a dataset cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// Writing a file.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A simulated object's tag is not hex.
    #[error("object {name}: EPC '{epc}' is not hex")]
    BadEpc {
        /// The object.
        name: String,
        /// Its tag.
        epc: String,
        /// Why.
        source: EpcError,
    },
    /// No frame time falls in the trajectory.
    #[error("the scan has no frame times (empty trajectory or frames.rate_hz)")]
    NoFrameTimes,
    /// The scan would have more frames than the cap.
    #[error(
        "frames.rate_hz {rate_hz} Hz over the {span_s:.1} s scan gives {count:.1e} frames (cap {cap}); lower [frames] rate_hz in --config or raise --max-frames"
    )]
    TooManyFrames {
        /// The frame rate, Hz.
        rate_hz: f64,
        /// The scan's length, s.
        span_s: f64,
        /// The frames it gives.
        count: f64,
        /// The cap.
        cap: usize,
    },
    /// A frame time without a true pose.
    #[error("frame {index} at {time_s} s has no true pose")]
    NoPose {
        /// Frame index.
        index: usize,
        /// Its time, s.
        time_s: f64,
    },
    /// The poses at the frame times are not a trajectory.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
}

/// The content of scene.json.
pub fn scene_json(ds: &Dataset, sc: &Scenario, seed: u64) -> serde_json::Value {
    serde_json::json!({
        "scenario": sc.name,
        "description": sc.description,
        "seed": seed,
        "config": sc.config,
        "stats": ds.stats,
        "scene": ds.scene,
        "link": ds.link,
        "phase_offsets": ds
            .phase_offsets
            .iter()
            .map(|o| serde_json::json!({"port": o.port, "frequency_hz": o.frequency_hz, "offset_rad": o.offset_rad}))
            .collect::<Vec<_>>(),
    })
}

/// Write every file of `ds` into `out`, all or nothing
/// ([`tagtwin_io::write_dataset_with`]), with the rendered frames in
/// [`FRAMES_DIR`] when a renderer is given (their number is returned; an
/// older `frames/` is replaced only once the new one is complete).
pub fn write(
    ds: &Dataset,
    sc: &Scenario,
    seed: u64,
    out: &Path,
    frames: Option<(&ImageRenderer, &dyn Progress)>,
) -> Result<Option<usize>, DatasetError> {
    let scene = scene_json(ds, sc, seed);
    let objects = match &ds.images {
        Some(im) => im
            .object_images
            .iter()
            .map(|o| {
                Ok(tagtwin_io::DatasetObject {
                    epc: o.epc.parse().map_err(|source| DatasetError::BadEpc {
                        name: o.name.clone(),
                        epc: o.epc.clone(),
                        source,
                    })?,
                    name: &o.name,
                    image: &o.image,
                })
            })
            .collect::<Result<Vec<_>, DatasetError>>()?,
        None => Vec::new(),
    };
    let files = tagtwin_io::Dataset {
        reads: &ds.reads,
        trajectory_est: &ds.trajectory_est,
        trajectory_true: &ds.trajectory_true,
        truth: &ds.truth,
        device: &ds.device,
        markers: &ds.markers,
        camera: ds.camera.as_ref(),
        observations: &ds.observations,
        cloud: &ds.cloud,
        images: ds.images.as_ref().map(|im| tagtwin_io::DatasetImages {
            time_s: im.time_s,
            rgb: &im.rgb,
            depth: &im.depth,
            labels: &im.labels,
            objects: &objects,
        }),
        scene: &scene,
    };
    let frames = frames.map(|(r, p)| (FRAMES_DIR, move |dir: &Path| write_frames(ds, r, dir, p)));
    tagtwin_io::write_dataset_with(out, &files, frames)
}

/// Render every frame of the scan into `dir` (created): frames.csv,
/// `NNNNNN.png` and trajectory_true.tum at the frame times, in parallel
/// (`progress` sees one stage, "rendering"). Returns the number of frames.
pub fn write_frames(
    ds: &Dataset,
    r: &ImageRenderer,
    dir: &Path,
    progress: &dyn Progress,
) -> Result<usize, DatasetError> {
    let truth = &ds.trajectory_true;
    let count = tagtwin_sim::image_count(truth, r.config());
    if count > r.max_frames() as f64 {
        return Err(DatasetError::TooManyFrames {
            rate_hz: r.config().rate_hz,
            span_s: truth.span_s().map_or(0.0, |(a, b)| b - a),
            count,
            cap: r.max_frames(),
        });
    }
    tagtwin_io::create_dir_all(dir)?;
    let times = tagtwin_sim::image_times(truth, r.config());
    if times.is_empty() {
        return Err(DatasetError::NoFrameTimes);
    }
    progress.start("rendering", times.len());
    let files: Vec<Result<Frame, DatasetError>> = times
        .par_iter()
        .enumerate()
        .map(|(index, &time_s)| {
            let img = r
                .render(index, time_s, |s| truth.interpolate(s))
                .ok_or(DatasetError::NoPose { index, time_s })?;
            let file = format!("{index:06}.png");
            tagtwin_io::write_gray_png_file(dir.join(&file), &img)?;
            progress.inc();
            Ok(Frame {
                time_s,
                file,
                depth_file: None,
            })
        })
        .collect();
    progress.finish();
    let frames = files.into_iter().collect::<Result<Vec<_>, _>>()?;
    tagtwin_io::write_frames_dir(dir, &frames)?;
    let poses = times
        .iter()
        .enumerate()
        .map(|(index, &time_s)| {
            truth
                .interpolate(time_s)
                .ok_or(DatasetError::NoPose { index, time_s })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let at_frames = Trajectory::new(times, poses)?;
    tagtwin_io::write_tum_file(dir.join("trajectory_true.tum"), &at_frames)?;
    Ok(frames.len())
}
