//! The files of an import, written into the (staging) output folder.

use std::io::Write;
use std::path::Path;

use crate::error::BagError;
use crate::import::{Imported, Poses};
use crate::known::stamp_text;

/// `trajectory.tum` with exact stamps (`sec.nnnnnnnnn`) and every number
/// in its shortest exact form.
pub fn write_tum(w: &mut dyn Write, p: &Poses) -> std::io::Result<()> {
    writeln!(w, "# timestamp tx ty tz qx qy qz qw")?;
    for (t, v) in &p.rows {
        writeln!(
            w,
            "{} {} {} {} {} {} {} {}",
            stamp_text(*t),
            v[0],
            v[1],
            v[2],
            v[3],
            v[4],
            v[5],
            v[6]
        )?;
    }
    Ok(())
}

/// `trajectory_covariance.csv`: `time_s` and the 36 row-major entries.
pub fn write_covariance(w: &mut dyn Write, p: &Poses, cov: &[[f64; 36]]) -> std::io::Result<()> {
    write!(w, "time_s")?;
    for i in 0..6 {
        for j in 0..6 {
            write!(w, ",c{i}{j}")?;
        }
    }
    writeln!(w)?;
    for ((t, _), c) in p.rows.iter().zip(cov) {
        write!(w, "{}", stamp_text(*t))?;
        for v in c {
            write!(w, ",{v}")?;
        }
        writeln!(w)?;
    }
    Ok(())
}

/// Write every output of `imp` into `dir`, recording the names in `imp.files`.
pub fn write_outputs(dir: &Path, imp: &mut Imported) -> Result<(), BagError> {
    let mut files = Vec::new();
    if let Some(p) = &imp.poses {
        tagtwin_io::write_atomic(&dir.join("trajectory.tum"), |w| write_tum(w, p))?;
        files.push("trajectory.tum".to_string());
        if let Some(cov) = &p.covariance {
            tagtwin_io::write_atomic(&dir.join("trajectory_covariance.csv"), |w| {
                write_covariance(w, p, cov)
            })?;
            files.push("trajectory_covariance.csv".to_string());
        }
    }
    if let Some(r) = &imp.reads {
        tagtwin_io::write_reads_file(dir.join("reads.csv"), r)?;
        files.push("reads.csv".into());
    }
    if let Some(f) = &imp.frames {
        tagtwin_io::write_frames_dir(dir.join("frames"), f)?;
        files.push(format!("frames/ ({} images + frames.csv)", f.len()));
    }
    if let Some(c) = &imp.camera {
        tagtwin_io::write_camera_file(dir.join("camera.toml"), c)?;
        files.push("camera.toml".into());
    }
    imp.files = files;
    Ok(())
}
