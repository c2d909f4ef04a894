//! AdaRF experiment folders (the public linear-rail dataset of Wang et al.,
//! IMWUT 2019): `N.csv.gz` for aperture points N = 0, 1, ... plus a
//! `ground_truth.csv` (`epc,x,y,z,...`).
//!
//! Each gzip file holds the reads taken with the antenna at rail position
//! `x`; columns `epc`, `antennaIndex`, `frequency` (Hz), `RSSI` (dBm),
//! `phase` (rad, 0..2π) and `x` (m) are used, the rest (`time`, `y`,
//! `velocity`, `angle`, ...) are invalid in the dataset and ignored. Only
//! EPCs listed in ground_truth.csv are kept (the files hold stray tags).
//! The dataset has no timestamps: row `k` of file `N` gets time
//! `N + k·1e-4` s, and every read carries `antenna_in_world = [x, 0, 0]`, so
//! no trajectory is needed. Phases are wrapped into [0, 2π) (the files
//! print 2π rounded up as 6.28318530717959).

use std::collections::HashSet;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use flate2::read::GzDecoder;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use tagtwin_core::{Antenna, Device, Epc, PhaseSign, Read, ReadLog, ReaderConfig, TagId, TruthTag};

use crate::csvx::Table;
use crate::error::IoError;
use crate::input::{read_input, text};
use crate::ranges;
use crate::truth::read_truth_file;

/// Seconds between consecutive rows of one aperture file.
pub const ROW_DT_S: f64 = 1e-4;

/// What an AdaRF import produced.
#[derive(Clone, Debug, PartialEq)]
pub struct AdarfImport {
    /// Reads of the ground-truth tags, files in aperture order.
    pub log: ReadLog,
    /// The tags of ground_truth.csv.
    pub truth: Vec<TruthTag>,
    /// Phase period 2π, sign +1, 922 MHz default carrier, one antenna at
    /// port 1 whose boresight (+z of `A`) points along world +y.
    pub device: Device,
    /// Each aperture file and its number of kept reads.
    pub files: Vec<(PathBuf, usize)>,
}

/// The device of the AdaRF rail: one antenna, boresight along +y of `D`
/// (a −90° rotation about x: quaternion `(−sin 45°, 0, 0, cos 45°)`).
pub fn adarf_device() -> Device {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let rot = UnitQuaternion::new_normalize(Quaternion::new(h, -h, 0.0, 0.0));
    Device {
        reader: ReaderConfig {
            phase_period_rad: std::f64::consts::TAU,
            phase_sign: PhaseSign::Positive,
            frequency_hz: 922.0e6,
            ..ReaderConfig::default()
        },
        antennas: vec![Antenna {
            port: 1,
            device_from_antenna: Isometry3::from_parts(Translation3::identity(), rot),
            ..Antenna::default()
        }],
    }
}

/// Import an AdaRF experiment folder.
pub fn import_adarf_dir(dir: impl AsRef<Path>) -> Result<AdarfImport, IoError> {
    let dir = dir.as_ref();
    let shown = dir.display().to_string();
    let entries = crate::input::list_dir(dir)?;
    let truth = read_truth_file(dir.join("ground_truth.csv"))?;
    let keep: HashSet<Epc> = truth.iter().map(|t| t.epc.clone()).collect();
    let mut numbered: Vec<(u32, PathBuf)> = entries
        .into_iter()
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            let n = name.strip_suffix(".csv.gz")?.parse::<u32>().ok()?;
            Some((n, p))
        })
        .collect();
    numbered.sort();
    if numbered.is_empty() {
        return Err(IoError::Bad {
            file: shown,
            line: 1,
            col: 1,
            column: None,
            message: "the folder holds no N.csv.gz aperture files".into(),
            hint: Some("point at an AdaRF experiment folder with 0.csv.gz .. 49.csv.gz and ground_truth.csv".into()),
        });
    }
    let mut log = ReadLog::new();
    // Intern the truth tags first so tag ids follow ground_truth.csv.
    for t in &truth {
        log.intern(&t.epc);
    }
    let mut files = Vec::with_capacity(numbered.len());
    for (n, path) in numbered {
        let name = path.display().to_string();
        let gz = read_input(&path)?;
        let mut raw = Vec::with_capacity(gz.len() * 4);
        GzDecoder::new(gz.as_slice())
            .read_to_end(&mut raw)
            .map_err(|e| IoError::io(name.clone(), "decompress (gzip)", e))?;
        let k = parse_aperture(&raw, &name, f64::from(n), &keep, &mut log)?;
        files.push((path, k));
    }
    Ok(AdarfImport {
        log,
        truth,
        device: adarf_device(),
        files,
    })
}

fn parse_aperture(
    raw: &[u8],
    name: &str,
    t0: f64,
    keep: &HashSet<Epc>,
    log: &mut ReadLog,
) -> Result<usize, IoError> {
    let text = text(raw, name)?;
    let mut t = Table::new(name, text)?;
    let c_epc = t.require("epc")?;
    let c_ant = t.find("antennaIndex");
    let c_freq = t.require("frequency")?;
    let c_rssi = t.find("RSSI");
    let c_phase = t.require("phase")?;
    let c_x = t.require("x")?;
    let mut row = 0usize;
    let mut kept = 0usize;
    while t.next_row()? {
        let time_s = t0 + row as f64 * ROW_DT_S;
        row += 1;
        let epc = t.epc(c_epc)?;
        if !keep.contains(&epc) {
            continue;
        }
        let mut read = Read::new(time_s, TagId(0));
        read.antenna = t.u32_pos_opt(c_ant)?.unwrap_or(1);
        read.frequency_hz = Some(t.f64_req_in(c_freq, &ranges::FREQUENCY_HZ)?);
        read.rssi_dbm = t.f64_opt_in(c_rssi, &ranges::RSSI_DBM)?;
        // The files print 2π rounded up (6.28318530717959): wrap into [0, 2π).
        let phase = t.f64_req_in(c_phase, &ranges::PHASE_RAD)?;
        read.phase_rad = Some(phase.rem_euclid(std::f64::consts::TAU));
        read.antenna_in_world = Some([t.f64_req_in(c_x, &ranges::COORD_M)?, 0.0, 0.0]);
        log.push(&epc, read);
        kept += 1;
    }
    Ok(kept)
}
