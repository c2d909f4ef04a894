//! Trajectory files of other tools, told apart by content, not extension:
//! TUM (`t x y z qx qy qz qw`, whitespace), EuRoC / ASL ground truth
//! (`#timestamp [ns], p_RS_R_x, p_RS_R_y, p_RS_R_z, q_RS_w, q_RS_x, q_RS_y,
//! q_RS_z, ...`, commas, nanoseconds, w first; the EuRoC MAV dataset's
//! `state_groundtruth_estimate0/data.csv`) and KITTI odometry poses (12
//! numbers a line: the 3x4 `[R | t]` row-major, times from a separate
//! times file, one second value a line, as `times.txt`).

use std::path::Path;

use nalgebra::{Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion};
use tagtwin_core::Trajectory;
use tagtwin_core::trajectory::Pose;

use crate::error::BagError;

/// The formats told apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrajFormat {
    /// TUM RGB-D.
    Tum,
    /// EuRoC / ASL CSV.
    Euroc,
    /// KITTI odometry poses.
    Kitti,
}

fn bad(file: &str, line: usize, m: impl Into<String>) -> BagError {
    BagError::Corrupt {
        file: file.into(),
        offset: 0,
        message: format!("line {line}: {}", m.into()),
    }
}

fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#') && !l.starts_with("//"))
}

/// Which format a text is in (from its first data line).
pub fn detect(text: &str) -> Option<TrajFormat> {
    let (_, first) = data_lines(text).next()?;
    if first.contains(',') {
        let n = first.split(',').count();
        return (n >= 8).then_some(TrajFormat::Euroc);
    }
    match first.split_whitespace().count() {
        8 => Some(TrajFormat::Tum),
        12 => Some(TrajFormat::Kitti),
        _ => None,
    }
}

fn numbers(file: &str, line: usize, parts: Vec<&str>) -> Result<Vec<f64>, BagError> {
    parts
        .into_iter()
        .enumerate()
        .map(|(k, p)| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    bad(
                        file,
                        line,
                        format!("column {}: '{}' is not a number", k + 1, p.trim()),
                    )
                })
        })
        .collect()
}

fn build(file: &str, times: Vec<f64>, poses: Vec<Pose>) -> Result<Trajectory, BagError> {
    Trajectory::new(times, poses).map_err(|e| bad(file, 0, e.to_string()))
}

/// Read an EuRoC / ASL ground-truth CSV.
pub fn parse_euroc(text: &str, file: &str) -> Result<Trajectory, BagError> {
    let (mut t, mut p) = (Vec::new(), Vec::new());
    for (ln, l) in data_lines(text) {
        let parts: Vec<&str> = l.split(',').collect();
        if parts.len() < 8 {
            return Err(bad(
                file,
                ln,
                format!(
                    "{} columns, EuRoC needs timestamp, p x y z, q w x y z",
                    parts.len()
                ),
            ));
        }
        let ns: i64 = parts[0].trim().parse().map_err(|_| {
            bad(
                file,
                ln,
                format!("timestamp '{}' is not integer nanoseconds", parts[0].trim()),
            )
        })?;
        let v = numbers(file, ln, parts[1..8].to_vec())?;
        let q = Quaternion::new(v[3], v[4], v[5], v[6]);
        if (q.norm() - 1.0).abs() > 1e-2 {
            return Err(bad(
                file,
                ln,
                format!("quaternion norm {} is not 1", q.norm()),
            ));
        }
        t.push(crate::known::stamp_s(ns));
        p.push(Pose::from_parts(
            Translation3::new(v[0], v[1], v[2]),
            UnitQuaternion::from_quaternion(q),
        ));
    }
    build(file, t, p)
}

/// Read KITTI poses with their times (`None`: the line index, seconds).
pub fn parse_kitti(text: &str, times: Option<&str>, file: &str) -> Result<Trajectory, BagError> {
    let mut p = Vec::new();
    for (ln, l) in data_lines(text) {
        let v = numbers(file, ln, l.split_whitespace().collect())?;
        if v.len() != 12 {
            return Err(bad(
                file,
                ln,
                format!("{} numbers, KITTI needs 12", v.len()),
            ));
        }
        let m = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
        let r = Rotation3::from_matrix_unchecked(m);
        p.push(Pose::from_parts(
            Translation3::new(v[3], v[7], v[11]),
            UnitQuaternion::from_rotation_matrix(&r),
        ));
    }
    let t: Vec<f64> = match times {
        Some(txt) => {
            let mut t = Vec::new();
            for (ln, l) in data_lines(txt) {
                t.push(numbers("times file", ln, vec![l])?[0]);
            }
            if t.len() != p.len() {
                return Err(bad(
                    file,
                    0,
                    format!("{} poses but the times file has {} times", p.len(), t.len()),
                ));
            }
            t
        }
        None => (0..p.len()).map(|i| i as f64).collect(),
    };
    build(file, t, p)
}

/// Read a TUM, EuRoC or KITTI trajectory, told by content.
pub fn read_any(path: &Path, times: Option<&Path>) -> Result<(TrajFormat, Trajectory), BagError> {
    let file = path.display().to_string();
    if std::fs::metadata(path).map_or(true, |m| !m.is_file() || m.len() == 0) {
        // tagtwin-io's reader names a missing, empty or folder path best.
        return Ok((TrajFormat::Tum, tagtwin_io::read_tum_file(path)?));
    }
    let bytes = std::fs::read(path).map_err(|e| BagError::io(&file, "read", e))?;
    let text = String::from_utf8_lossy(&bytes);
    let Some(fmt) = detect(&text) else {
        return Err(bad(
            &file,
            1,
            "neither TUM (8 numbers a line), EuRoC (CSV: ns, p xyz, q wxyz) nor KITTI (12 numbers a line)",
        ));
    };
    let traj = match fmt {
        TrajFormat::Tum => tagtwin_io::tum::parse_tum(&bytes, &file)?,
        TrajFormat::Euroc => parse_euroc(&text, &file)?,
        TrajFormat::Kitti => {
            let t = times
                .map(|p| {
                    std::fs::read_to_string(p)
                        .map_err(|e| BagError::io(p.display().to_string(), "read", e))
                })
                .transpose()?;
            parse_kitti(&text, t.as_deref(), &file)?
        }
    };
    Ok((fmt, traj))
}

/// Read an EuRoC ground-truth CSV file.
pub fn read_euroc_file(path: &Path) -> Result<Trajectory, BagError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| BagError::io(&file, "read", e))?;
    parse_euroc(&text, &file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_by_content() {
        let euroc = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z [],v_RS_R_x\n\
1403636579758555392,4.688319,-1.786938,0.783338,0.534108,-0.153029,-0.827383,-0.082152,0.1\n\
1403636579763555584,4.688177,-1.786770,0.787350,0.534640,-0.152990,-0.826976,-0.082863,0.1\n";
        assert_eq!(detect(euroc), Some(TrajFormat::Euroc));
        let t = parse_euroc(euroc, "gt.csv").expect("reads");
        assert_eq!(t.len(), 2);
        assert!((t.times_s()[0] - 1_403_636_579.758_555_4).abs() < 1e-6);
        let q = t.poses()[0].rotation.quaternion();
        assert!((q.w - 0.534108).abs() < 1e-5 && (q.i + 0.153029).abs() < 1e-5);
        let kitti = "1 0 0 1.5 0 1 0 2 0 0 1 3\n0 -1 0 0 1 0 0 0 0 0 1 0\n";
        assert_eq!(detect(kitti), Some(TrajFormat::Kitti));
        let k = parse_kitti(kitti, Some("0.0\n0.1\n"), "k.txt").expect("reads");
        assert!((k.poses()[0].translation.vector.y - 2.0).abs() < 1e-12);
        let yaw = k.poses()[1].rotation.euler_angles().2;
        assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(detect("1.0 0 0 0 0 0 0 1\n"), Some(TrajFormat::Tum));
        assert_eq!(detect("1 2 3\n"), None);
    }
}
