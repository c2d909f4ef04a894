//! A simulated (or recorded) dataset as a folder of files, written all or
//! nothing through [`crate::write_dir`]: reads.csv, trajectory.tum,
//! trajectory_true.tum, truth.csv, device.toml, markers.csv, scene.json
//! and, when present, camera.toml, observations.csv, cloud.ply, the camera
//! images (rgb.png, depth.png, labels.png, frames.csv) and the object
//! database (objects/).
//!
//! [`Dataset`] borrows plain values, so the simulator's types stay out of
//! this crate: the caller fills it.

use std::path::Path;

use tagtwin_core::{
    Camera, DepthImage, Epc, Frame, FrameObservations, Marker, PointCloud, ReadLog, RgbImage,
    Trajectory, TruthTag,
};

use crate::error::IoError;
use crate::{ObjectEntry, PlyEncoding};

/// The folder of the object database inside a dataset.
pub const OBJECTS_DIR: &str = "objects";

/// Everything a dataset folder holds.
#[derive(Clone, Copy, Debug)]
pub struct Dataset<'a> {
    /// The reader log (reads.csv).
    pub reads: &'a ReadLog,
    /// The device trajectory a tracker would report (trajectory.tum).
    pub trajectory_est: &'a Trajectory,
    /// The true device trajectory (trajectory_true.tum).
    pub trajectory_true: &'a Trajectory,
    /// True tag positions (truth.csv).
    pub truth: &'a [TruthTag],
    /// The reader and antennas (device.toml).
    pub device: &'a tagtwin_core::Device,
    /// The marker map (markers.csv).
    pub markers: &'a [Marker],
    /// The camera (camera.toml), when there is one.
    pub camera: Option<&'a Camera>,
    /// Per-frame marker observations (observations.csv, when not empty).
    pub observations: &'a [FrameObservations],
    /// The 3D map (cloud.ply, binary, when not empty).
    pub cloud: &'a PointCloud,
    /// Camera images and the object database, when there are any.
    pub images: Option<DatasetImages<'a>>,
    /// The content of scene.json (scenario, seed, settings, the world).
    pub scene: &'a serde_json::Value,
}

/// One capture of a colour and depth camera with per-pixel object labels,
/// and the object database.
#[derive(Clone, Copy, Debug)]
pub struct DatasetImages<'a> {
    /// Capture time, s.
    pub time_s: f64,
    /// Colour image (rgb.png).
    pub rgb: &'a RgbImage,
    /// Registered depth image, mm (depth.png, 16-bit).
    pub depth: &'a DepthImage,
    /// Per pixel, row-major with the size of `rgb`: `i + 1` for the
    /// scene's `objects[i]`, 0 for the background (labels.png, 16-bit).
    pub labels: &'a [u16],
    /// One database image per tagged object (objects/).
    pub objects: &'a [DatasetObject<'a>],
}

/// An object of the database: its tag, name and image.
#[derive(Clone, Debug)]
pub struct DatasetObject<'a> {
    /// The object's tag.
    pub epc: Epc,
    /// Its name.
    pub name: &'a str,
    /// Its database image.
    pub image: &'a RgbImage,
}

/// The file of an object's database image inside [`OBJECTS_DIR`]: its EPC.
pub fn object_image_name(epc: &Epc) -> String {
    format!("{epc}.png")
}

/// Write `ds` into the folder `out`, all or nothing ([`crate::write_dir`]);
/// other files already in `out` are kept.
pub fn write_dataset(out: &Path, ds: &Dataset) -> Result<(), IoError> {
    write_dataset_with(out, ds, None::<(&str, fn(&Path) -> Result<(), IoError>)>).map(|_| ())
}

/// [`write_dataset`], plus one folder `extra.0` that `extra.1` fills
/// (e.g. rendered camera frames) inside the same all-or-nothing write; an
/// older folder of that name is replaced whole. Returns what `extra.1`
/// returned.
pub fn write_dataset_with<T, E, F>(
    out: &Path,
    ds: &Dataset,
    extra: Option<(&str, F)>,
) -> Result<Option<T>, E>
where
    E: From<IoError>,
    F: FnOnce(&Path) -> Result<T, E>,
{
    let replace: Vec<&str> = extra.iter().map(|(name, _)| *name).collect();
    crate::write_dir(out, &replace, |stage| {
        write_files_into(stage, ds)?;
        match extra {
            Some((name, fill)) => {
                let dir = stage.join(name);
                crate::create_dir_all(&dir)?;
                fill(&dir).map(Some)
            }
            None => Ok(None),
        }
    })
}

fn write_files_into(dir: &Path, ds: &Dataset) -> Result<(), IoError> {
    crate::write_reads_file(dir.join("reads.csv"), ds.reads)?;
    crate::write_tum_file(dir.join("trajectory.tum"), ds.trajectory_est)?;
    crate::write_tum_file(dir.join("trajectory_true.tum"), ds.trajectory_true)?;
    crate::write_truth_file(dir.join("truth.csv"), ds.truth)?;
    crate::write_device_file(dir.join("device.toml"), ds.device)?;
    crate::write_markers_file(dir.join("markers.csv"), ds.markers)?;
    if let Some(cam) = ds.camera {
        crate::write_camera_file(dir.join("camera.toml"), cam)?;
    }
    if !ds.observations.is_empty() {
        crate::write_observations_file(dir.join("observations.csv"), ds.observations)?;
    }
    if !ds.cloud.is_empty() {
        crate::write_ply_file(
            dir.join("cloud.ply"),
            ds.cloud,
            PlyEncoding::BinaryLittleEndian,
        )?;
    }
    if let Some(im) = &ds.images {
        write_images(im, dir)?;
    }
    crate::write_json_file(dir.join("scene.json"), ds.scene)
}

/// rgb.png, depth.png, labels.png, frames.csv listing the colour and depth
/// images, and objects/ (objects.csv and one PNG per object).
fn write_images(im: &DatasetImages, dir: &Path) -> Result<(), IoError> {
    crate::write_rgb_png_file(dir.join("rgb.png"), im.rgb)?;
    crate::write_depth_png_file(dir.join("depth.png"), im.depth)?;
    let labels = DepthImage {
        width: im.rgb.width,
        height: im.rgb.height,
        data: im.labels.to_vec(),
    };
    crate::write_depth_png_file(dir.join("labels.png"), &labels)?;
    crate::write_frames_file(
        dir.join("frames.csv"),
        &[Frame {
            time_s: im.time_s,
            file: "rgb.png".into(),
            depth_file: Some("depth.png".into()),
        }],
    )?;
    let objects = dir.join(OBJECTS_DIR);
    crate::create_dir_all(&objects)?;
    let mut rows = Vec::with_capacity(im.objects.len());
    for o in im.objects {
        let file = object_image_name(&o.epc);
        crate::write_rgb_png_file(objects.join(&file), o.image)?;
        rows.push(ObjectEntry {
            epc: o.epc.clone(),
            name: o.name.to_string(),
            image: file,
        });
    }
    crate::write_objects_file(objects.join(crate::OBJECTS_CSV), &rows)
}
