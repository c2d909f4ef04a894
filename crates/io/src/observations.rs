//! observations.csv: per-frame fiducial-marker detections,
//! `time_s,marker_id,tx,ty,tz,qx,qy,qz,qw[,reprojection_error_px]`, each
//! row one marker seen in one frame as `T_CM` (the marker in the camera's
//! optical frame). A row with an empty `marker_id` and empty pose cells is
//! a frame in which no marker was seen. Rows with the same `time_s` are one
//! frame.
//!
//! Rows need not be sorted: frames are returned in time order, the
//! observations of a frame in file order. Quaternions within 1e-2 of unit
//! norm are normalised, others are errors; marker ids are not checked
//! against markers.csv here (an unknown id is the tracker's per-frame
//! rejection, not a file error).

use std::collections::HashMap;
use std::io::{Read as IoRead, Write};
use std::path::Path;

use tagtwin_core::{FrameObservations, MarkerObservation};

use crate::atomic::write_atomic;
use crate::csvx::{Table, opt_num};
use crate::error::IoError;
use crate::geom::{QUAT_HINT, pose, txyz, xyzw};
use crate::input::{read_all, read_input, text};
use crate::ranges;

const POSE_COLUMNS: [&str; 7] = ["tx", "ty", "tz", "qx", "qy", "qz", "qw"];

/// Read observations.csv from `r`; `name` is used in error messages.
pub fn read_observations(r: impl IoRead, name: &str) -> Result<Vec<FrameObservations>, IoError> {
    parse_observations(&read_all(r, name)?, name)
}

/// Read an observations.csv file.
pub fn read_observations_file(path: impl AsRef<Path>) -> Result<Vec<FrameObservations>, IoError> {
    let path = path.as_ref();
    parse_observations(&read_input(path)?, &path.display().to_string())
}

/// Parse observations.csv from bytes.
pub fn parse_observations(bytes: &[u8], name: &str) -> Result<Vec<FrameObservations>, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c_t = t.require("time_s")?;
    let c_id = t.require("marker_id")?;
    let mut c = [0usize; 7];
    for (k, n) in POSE_COLUMNS.iter().enumerate() {
        c[k] = t.require(n)?;
    }
    let c_e = t.find("reprojection_error_px");
    let mut frames: Vec<FrameObservations> = Vec::new();
    // Frame index by the bits of its time (times compare exactly).
    let mut by_time: HashMap<u64, usize> = HashMap::new();
    while t.next_row()? {
        let time_s = t.f64_req_in(c_t, &ranges::TIME_S)?;
        let k = *by_time.entry(time_s.to_bits()).or_insert_with(|| {
            frames.push(FrameObservations {
                time_s,
                markers: Vec::new(),
            });
            frames.len() - 1
        });
        if t.cell(c_id).trim().is_empty() {
            let filled = c
                .iter()
                .copied()
                .chain(c_e)
                .find(|&i| !t.cell(i).trim().is_empty());
            if let Some(i) = filled {
                return Err(t.bad(
                    i,
                    "a row without marker_id is a frame with no detection, but this cell is not empty",
                    "write the marker's id in marker_id, or leave every pose cell of the row empty",
                ));
            }
            continue;
        }
        let marker_id = t.u32_req(c_id)?;
        let mut v = [0.0; 7];
        for k in 0..7 {
            v[k] = if k < 3 {
                t.f64_req_in(c[k], &ranges::COORD_M)?
            } else {
                t.f64_req(c[k])?
            };
        }
        let camera_from_marker = pose([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
            .map_err(|m| t.bad(c[3], m, QUAT_HINT))?;
        let reprojection_error_px = t.f64_opt(c_e)?;
        if let (Some(e), Some(i)) = (reprojection_error_px, c_e)
            && e < 0.0
        {
            return Err(t.bad(
                i,
                format!("reprojection error {e} px is negative"),
                "write the RMS reprojection error in pixels (>= 0), or leave the cell empty",
            ));
        }
        frames[k].markers.push(MarkerObservation {
            marker_id,
            camera_from_marker,
            reprojection_error_px,
        });
    }
    if frames.is_empty() {
        return Err(IoError::Empty { file: name.into() });
    }
    frames.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    Ok(frames)
}

/// Write observations.csv: one row per observation, one row with an empty
/// `marker_id` per frame without any, frames in the order given. The
/// `reprojection_error_px` column is written when some observation has one.
pub fn write_observations(mut w: impl Write, frames: &[FrameObservations]) -> std::io::Result<()> {
    let with_error = frames
        .iter()
        .flat_map(|f| &f.markers)
        .any(|o| o.reprojection_error_px.is_some());
    let mut header = String::from("time_s,marker_id,tx,ty,tz,qx,qy,qz,qw");
    if with_error {
        header.push_str(",reprojection_error_px");
    }
    writeln!(w, "{header}")?;
    let empty_tail = if with_error { ",,,,,,,," } else { ",,,,,,," };
    for f in frames {
        if f.markers.is_empty() {
            writeln!(w, "{},{empty_tail}", f.time_s)?;
        }
        for o in &f.markers {
            let [x, y, z] = txyz(&o.camera_from_marker);
            let [qx, qy, qz, qw] = xyzw(&o.camera_from_marker.rotation);
            write!(
                w,
                "{},{},{x},{y},{z},{qx},{qy},{qz},{qw}",
                f.time_s, o.marker_id
            )?;
            if with_error {
                write!(w, ",{}", opt_num(o.reprojection_error_px))?;
            }
            writeln!(w)?;
        }
    }
    w.flush()
}

/// Write an observations.csv file atomically.
pub fn write_observations_file(
    path: impl AsRef<Path>,
    frames: &[FrameObservations],
) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_observations(w, frames))
}
