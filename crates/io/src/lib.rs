//! # tagtwin-io
//!
//! Every tagtwin file format, read and written (docs/FORMATS.md is the
//! contract), plus importers for real reader exports. This is the only
//! tagtwin library crate that touches files.
//!
//! | format | read | write |
//! |---|---|---|
//! | reads.csv | [`read_reads`], [`read_reads_file`] | [`write_reads`], [`write_reads_file`] |
//! | TUM trajectory | [`read_tum`], [`read_tum_file`] | [`write_tum`], [`write_tum_file`] |
//! | device.toml | [`read_device`], [`read_device_file`] | [`write_device`], [`write_device_file`] |
//! | truth.csv | [`read_truth`], [`read_truth_file`] | [`write_truth`], [`write_truth_file`] |
//! | tags.csv | [`read_tags`], [`read_tags_file`] | [`write_tags`], [`write_tags_file`] |
//! | bearings.csv | [`read_bearings`], [`read_bearings_file`] | [`write_bearings`], [`write_bearings_file`] |
//! | markers.csv | [`read_markers`], [`read_markers_file`] | [`write_markers`], [`write_markers_file`] |
//! | observations.csv | [`read_observations`], [`read_observations_file`] | [`write_observations`], [`write_observations_file`] |
//! | camera.toml | [`read_camera`], [`read_camera_file`] | [`write_camera`], [`write_camera_file`] |
//! | frames folder | [`read_frames_dir`], [`read_frames`] | [`write_frames`], [`write_frames_dir`] |
//! | PNG images (RGB, 16-bit depth) | [`read_rgb_png`], [`read_rgb_png_file`], [`read_depth_png`], [`read_depth_png_file`] | [`write_rgb_png`], [`write_rgb_png_file`], [`write_depth_png`], [`write_depth_png_file`] |
//! | camera frames as grayscale (PNG or JPEG) | [`read_gray_image`], [`read_gray_image_file`], [`parse_gray_image`] | [`write_gray_png`], [`write_gray_png_file`] |
//! | objects folder (objects.csv) | [`read_objects_dir`], [`read_objects`] | [`write_objects`], [`write_objects_file`] |
//! | PLY | [`read_ply`], [`read_ply_file`] | [`write_ply`], [`write_ply_file`] |
//! | zones.csv / scene.json fixtures | [`read_zones_file`], [`parse_zones`], [`parse_scene_zones`] | [`write_zones`], [`write_zones_file`] |
//! | inventory.csv / .json | [`parse_inventory`] | [`write_inventory`], [`write_inventory_file`], [`inventory_bytes`] |
//! | reflectors.json / scene.json reflectors | [`read_reflectors_file`], [`parse_reflectors`] | [`write_reflectors`], [`write_reflectors_file`] |
//! | transform.toml | [`read_transform_file`], [`parse_transform`] | |
//! | JSON | | [`write_json`], [`write_json_file`] |
//!
//! Importers: [`adapters::impinj`] (sllurp CSV logs of Impinj readers) and
//! [`adapters::adarf`] (the AdaRF rail dataset).
//!
//! Conventions shared by every reader and writer:
//! - Parsers take `impl Read` plus a display name for messages; `*_file`
//!   variants open a path and report a missing file, a directory or an
//!   empty file as such.
//! - Every [`IoError`] names the file and, where it has one, the 1-based line
//!   and character column and the column name, says what is wrong, and how
//!   to fix it.
//! - `*_file` writers are atomic ([`write_atomic`]): a temporary file in the
//!   same folder is synced and renamed over the target, and removed on error
//!   (`-` is standard output; links are followed, FIFOs and devices written
//!   through). Multi-file outputs are published whole ([`write_dir`]: a
//!   staged sibling folder swapped in with one rename, under a lock).
//! - Numbers are written with Rust's shortest round-trip form, so a file
//!   written and read back gives the same values.
//!
//! ```
//! use tagtwin_io::{read_reads, write_reads, IoError};
//!
//! let csv = "epc,time_s,rssi_dbm\n3034abcd,0.5,-61.5\n3034ABCD,0.25,\n";
//! let log = read_reads(csv.as_bytes(), "reads.csv").unwrap();
//! assert_eq!(log.epcs.len(), 1);
//! assert_eq!(log.reads[1].rssi_dbm, None);
//!
//! let mut out = Vec::new();
//! write_reads(&mut out, &log).unwrap();
//! assert_eq!(read_reads(out.as_slice(), "out.csv").unwrap(), log);
//!
//! let err = read_reads("time_s,epc,rssi_dbm\n1.0,aa,abc\n".as_bytes(), "reads.csv").unwrap_err();
//! assert!(matches!(err, IoError::Bad { line: 2, col: 8, .. }));
//! assert_eq!(
//!     err.to_string(),
//!     "reads.csv:2:8 (column 'rssi_dbm'): 'abc' is not a number. Fix: write a decimal number such as -61.5, or leave the cell empty"
//! );
//! ```

pub mod adapters;
pub mod atomic;
pub mod bearings;
pub mod camera;
mod csvx;
pub mod dataset;
pub mod device;
pub mod error;
pub mod feed;
pub mod frames;
mod geom;
pub mod image;
mod input;
pub mod inventory;
pub mod json;
pub mod markers;
pub mod objects;
pub mod observations;
pub mod ply;
pub mod publish;
pub mod ranges;
pub mod reads;
pub mod reflectors;
pub mod tags;
mod tomlx;
pub mod transform;
pub mod truth;
pub mod tum;
pub mod twin;
pub mod zones;

pub use atomic::{create_dir_all, interrupt, write_atomic};
pub use bearings::{
    Bearing, read_bearings, read_bearings_file, write_bearings, write_bearings_file,
};
pub use camera::{read_camera, read_camera_file, write_camera, write_camera_file};
pub use dataset::{Dataset, DatasetImages, DatasetObject, write_dataset, write_dataset_with};
pub use device::{
    read_device, read_device_file, write_device, write_device_file, write_phase_offsets,
    write_phase_offsets_file,
};
pub use error::IoError;
pub use frames::{read_frames, read_frames_dir, write_frames, write_frames_dir, write_frames_file};
pub use geom::QUAT_NORM_TOLERANCE;
pub use image::{
    parse_depth_png, parse_gray_image, parse_rgb_png, read_depth_png, read_depth_png_file,
    read_gray_image, read_gray_image_file, read_rgb_png, read_rgb_png_file, write_depth_png,
    write_depth_png_file, write_gray_png, write_gray_png_file, write_rgb_png, write_rgb_png_file,
};
pub use inventory::{
    INVENTORY_HEADER, inventory_bytes, inventory_json, parse_inventory, write_inventory,
    write_inventory_file,
};
pub use json::{write_json, write_json_file};
pub use markers::{read_markers, read_markers_file, write_markers, write_markers_file};
pub use objects::{
    OBJECTS_CSV, ObjectEntry, parse_objects, read_objects, read_objects_dir, write_objects,
    write_objects_file,
};
pub use observations::{
    read_observations, read_observations_file, write_observations, write_observations_file,
};
pub use ply::{
    PlyEncoding, parse_ply_report, read_ply, read_ply_file, read_ply_file_report, write_ply,
    write_ply_file,
};
pub use publish::{write_dir, write_files};
pub use reads::{
    BadRows, SkippedRows, read_reads, read_reads_file, read_reads_file_with, read_reads_with,
    write_reads, write_reads_file,
};
pub use reflectors::{
    parse_reflectors, read_reflectors, read_reflectors_file, write_reflectors,
    write_reflectors_file,
};
pub use tags::{read_tags, read_tags_file, write_tags, write_tags_file};
pub use transform::{parse_transform, read_transform_file};
pub use truth::{read_truth, read_truth_file, write_truth, write_truth_file};
pub use tum::{
    RepeatedStamp, RepeatedStamps, TumQuirks, TumReadOptions, parse_tum_with, read_tum,
    read_tum_file, read_tum_file_with, write_tum, write_tum_file,
};
pub use twin::{TwinFiles, TwinSources, read_twin_sources, write_twin};
pub use zones::{parse_scene_zones, parse_zones, read_zones_file, write_zones, write_zones_file};
