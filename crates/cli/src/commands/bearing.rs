//! `tagtwin bearing`: the bearing from the robot to every tag of a pan/tilt
//! scan, by fitting eq. 6 of Deyle et al. (`alpha exp(-(x - mu)^2 / sigma)
//! + beta`) to RSSI against pan per antenna and combining the antennas.

use std::path::PathBuf;

use anyhow::Result;
use tagtwin_rfvision::bearing::{BearingOptions, estimate_bearings};

/// Flags of `bearing`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scan (reads.csv with pan_rad / tilt_rad).
    #[arg(long)]
    pub reads: PathBuf,
    /// The robot's antennas (device.toml).
    #[arg(long)]
    pub device: PathBuf,
    /// Output bearings.csv.
    #[arg(long)]
    pub out: PathBuf,
    /// Use only these antenna ports (comma-separated); default all.
    #[arg(long, value_delimiter = ',')]
    pub ports: Option<Vec<u32>>,
    /// Also write every antenna's fit (parameters, standard errors, status)
    /// as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Run `bearing`.
pub fn run(a: Args) -> Result<()> {
    let inputs = [
        ("--reads", Some(a.reads.as_path())),
        ("--device", Some(a.device.as_path())),
    ];
    super::refuse_out_over_inputs(&a.out, &inputs)?;
    if let Some(j) = &a.json {
        super::refuse_out_over_inputs(j, &inputs)?;
    }
    super::prepare_out_file(&a.out)?;
    if let Some(j) = &a.json {
        super::prepare_out_file(j)?;
    }
    let log = tagtwin_io::read_reads_file(&a.reads)?;
    let device = tagtwin_io::read_device_file(&a.device)?;
    let opts = BearingOptions {
        ports: a.ports.clone(),
        ..BearingOptions::default()
    };
    let est = estimate_bearings(&log, &device, &opts)
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.reads.display()))?;
    let rows: Vec<tagtwin_io::Bearing> = est
        .iter()
        .map(|b| tagtwin_io::Bearing {
            epc: b.epc.clone(),
            azimuth_rad: b.azimuth_rad,
            elevation_rad: b.elevation_rad,
            sigma_rad: b.sigma_rad,
            n_reads: b.n_reads,
            note: b.note.clone(),
        })
        .collect();
    tagtwin_io::write_bearings_file(&a.out, &rows)?;
    if let Some(j) = &a.json {
        tagtwin_io::write_json_file(j, &est)?;
    }
    outln!(
        "{:<26} {:>9} {:>9} {:>8} {:>6}  note",
        "epc",
        "az_deg",
        "el_deg",
        "sig_deg",
        "reads"
    );
    let deg =
        |v: Option<f64>| v.map_or_else(|| "-".to_string(), |x| format!("{:.1}", x.to_degrees()));
    for b in &est {
        outln!(
            "{:<26} {:>9} {:>9} {:>8} {:>6}  {}",
            b.epc.to_string(),
            deg(b.azimuth_rad),
            deg(b.elevation_rad),
            deg(b.sigma_rad),
            b.n_reads,
            b.note.as_deref().unwrap_or("")
        );
    }
    let trusted = est.iter().filter(|b| b.status.is_trusted()).count();
    eprintln!(
        "{trusted} of {} tags have a trustworthy bearing; wrote {}",
        est.len(),
        a.out.display()
    );
    Ok(())
}
