//! One module per subcommand, plus the loading helpers they share.

pub mod bearing;
pub mod bench;
pub mod calibrate;
pub mod demo;
pub mod eval;
pub mod fuse;
pub mod import;
pub mod inspect;
pub mod localize;
pub mod objects;
pub mod refine;
pub mod rssi_image;
pub mod simulate;
pub mod track;
pub mod traj_eval;
pub mod twin;

use std::path::Path;

use anyhow::{Context, Result, bail};
use tagtwin_core::{AlignOptions, Alignment, Device, ReadLog, Trajectory, align_reads};

/// Reads, optional trajectory and device, loaded and aligned.
pub struct Loaded {
    /// The log.
    pub log: ReadLog,
    /// The trajectory, when given.
    pub trajectory: Option<Trajectory>,
    /// The device.
    pub device: Device,
    /// Reads placed in the world.
    pub alignment: Alignment,
    /// The options they were placed with.
    pub align: AlignOptions,
}

/// The trajectory (when given) and the device file (a default antenna
/// without one).
pub fn load_scan_files(
    trajectory: Option<&Path>,
    device: Option<&Path>,
) -> Result<(Option<Trajectory>, Device)> {
    let trajectory = trajectory.map(tagtwin_io::read_tum_file).transpose()?;
    let device = match device {
        Some(p) => tagtwin_io::read_device_file(p)?,
        None => Device {
            antennas: vec![tagtwin_core::Antenna::default()],
            ..Device::default()
        },
    };
    Ok((trajectory, device))
}

/// Align a log read from `reads` (named in errors); a log that needs a
/// trajectory but has none, or whose times miss the trajectory entirely,
/// is an error with a fix.
pub fn align_log(
    log: ReadLog,
    reads: &Path,
    trajectory: Option<Trajectory>,
    device: Device,
    max_gap_s: f64,
) -> Result<Loaded> {
    let align = AlignOptions {
        max_gap_s,
        ..AlignOptions::default()
    };
    let alignment = align_reads(&log, trajectory.as_ref(), &device, &align);
    if alignment.reads.is_empty() && !log.reads.is_empty() {
        let d = alignment.dropped;
        if d.no_pose_source == log.reads.len() {
            bail!(
                "{}: the reads carry no antenna_x/y/z and no --trajectory was given, so no read can be placed. Fix: pass --trajectory with the device's TUM trajectory",
                reads.display()
            );
        }
        if d.unknown_antenna == log.reads.len() {
            bail!(
                "{}: no read's antenna port is in the device file. Fix: add an [[antenna]] with the port numbers the log uses",
                reads.display()
            );
        }
        let (r0, r1) = log.time_span().unwrap_or((0.0, 0.0));
        let span = trajectory
            .as_ref()
            .and_then(|t| t.span_s())
            .unwrap_or((0.0, 0.0));
        bail!(
            "{}: none of the {} reads falls inside the trajectory (reads {:.3}..{:.3} s + time_offset_s {} s, trajectory {:.3}..{:.3} s; {} in gaps > {} s). Fix: check that both use the same clock, or set [reader] time_offset_s in the device file",
            reads.display(),
            log.reads.len(),
            r0,
            r1,
            device.reader.time_offset_s,
            span.0,
            span.1,
            d.in_gap,
            max_gap_s
        );
    }
    Ok(Loaded {
        log,
        trajectory,
        device,
        alignment,
        align,
    })
}

/// Check that `--out` can be a directory we write into (created if needed).
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!(
            "{}: exists and is not a directory. Fix: give a folder path for --out",
            dir.display()
        );
    }
    tagtwin_io::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(())
}

/// Check that `--out` can be a folder published whole (`tagtwin_io::write_dir`
/// creates it, so a failed run leaves no empty folder).
pub fn check_out_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!(
            "{}: exists and is not a directory. Fix: give a folder path for --out",
            dir.display()
        );
    }
    Ok(())
}

/// Refuse an output that is one of the inputs (the same file, by path or
/// through a link), which writing would destroy.
pub fn refuse_out_over_inputs(out: &Path, inputs: &[(&str, Option<&Path>)]) -> Result<()> {
    if out.as_os_str() == "-" {
        return Ok(());
    }
    let Ok(o) = std::fs::canonicalize(out) else {
        return Ok(());
    };
    for (flag, input) in inputs {
        if let Some(i) = input
            && std::fs::canonicalize(i).is_ok_and(|i| i == o)
        {
            bail!(
                "--out {}: is the {flag} input; writing it would destroy the input. Fix: give another --out path",
                out.display()
            );
        }
    }
    Ok(())
}

/// Check that an output file's folder exists (or can be created) and that
/// the path is not a directory.
pub fn prepare_out_file(path: &Path) -> Result<()> {
    if path.as_os_str() == "-" {
        crate::STDOUT_IS_OUTPUT.store(true, std::sync::atomic::Ordering::Relaxed);
        return Ok(());
    }
    if path.is_dir() || path.as_os_str().to_string_lossy().ends_with('/') {
        bail!(
            "{}: is a directory (or ends in '/'). Fix: give a file path for the output, e.g. {}",
            path.display(),
            path.join("out.csv").display()
        );
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        prepare_out_dir(parent)?;
    }
    Ok(())
}

/// Print a text block, ending it with a newline.
pub fn print_block(text: &str) {
    if text.ends_with('\n') {
        out!("{text}");
    } else {
        outln!("{text}");
    }
}

/// Parse a `--region xmin,ymin,zmin,xmax,ymax,zmax` value.
pub fn parse_region(s: &str) -> Result<[f64; 6], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{}' is not a number", x.trim()))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != 6 || v.iter().any(|x| !x.is_finite()) {
        return Err("expected six finite numbers: xmin,ymin,zmin,xmax,ymax,zmax".into());
    }
    if v[0] > v[3] || v[1] > v[4] || v[2] > v[5] {
        return Err("each min must be <= its max (a zero extent fixes that axis)".into());
    }
    Ok([v[0], v[1], v[2], v[3], v[4], v[5]])
}
