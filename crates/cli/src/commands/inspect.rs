//! `tagtwin inspect`.

use std::path::PathBuf;

use anyhow::Result;
use tagtwin_core::{AlignOptions, align_reads};

/// Flags of `inspect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A robot log (ROS 1 .bag, ROS 2 bag folder, .mcap): its topics,
    /// types, counts, time spans and TF tree.
    pub bag: Option<PathBuf>,
    /// Reader log (reads.csv).
    #[arg(long, required_unless_present = "bag")]
    pub reads: Option<PathBuf>,
    /// Device trajectory (TUM), to check coverage and gaps.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Device file, to check the phase period and antenna ports.
    #[arg(long)]
    pub device: Option<PathBuf>,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Write a read-rate-over-time plot (PNG, plus an SVG beside it).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// A pose gap longer than this (s) drops the reads inside it.
    #[arg(long, default_value_t = 1.0)]
    pub max_gap_s: f64,
    /// Leave out (and list) the rows of reads.csv with a bad value instead
    /// of refusing the file, as `localize --skip-bad-rows` does.
    #[arg(long)]
    pub skip_bad_rows: bool,
}

/// Run `inspect`.
pub fn run(a: Args) -> Result<()> {
    if let Some(bag) = &a.bag {
        if a.reads.is_some() {
            anyhow::bail!("give a bag or --reads, not both");
        }
        let insp = tagtwin_rosbag::inspect(&tagtwin_rosbag::Bag::open(bag)?)?;
        super::print_block(&insp.table());
        return Ok(());
    }
    let Some(reads) = &a.reads else {
        anyhow::bail!("give a bag or --reads reads.csv");
    };
    if let Some(p) = &a.plot {
        super::prepare_out_file(p)?;
    }
    let (log, skipped) =
        tagtwin_io::read_reads_file_with(reads, super::localize::bad_rows(a.skip_bad_rows))?;
    let traj = a
        .trajectory
        .as_ref()
        .map(tagtwin_io::read_tum_file)
        .transpose()?;
    let device = a
        .device
        .as_ref()
        .map(tagtwin_io::read_device_file)
        .transpose()?;
    let alignment = match (&traj, &device) {
        (Some(_), Some(d)) => Some(align_reads(
            &log,
            traj.as_ref(),
            d,
            &AlignOptions {
                max_gap_s: a.max_gap_s,
                ..AlignOptions::default()
            },
        )),
        (Some(_), None) => {
            let d = tagtwin_core::Device {
                antennas: vec![tagtwin_core::Antenna::default()],
                ..Default::default()
            };
            Some(align_reads(
                &log,
                traj.as_ref(),
                &d,
                &AlignOptions {
                    max_gap_s: a.max_gap_s,
                    ..AlignOptions::default()
                },
            ))
        }
        _ => None,
    };
    let insp = tagtwin_report::inspect(&log, traj.as_ref(), device.as_ref(), alignment.as_ref());
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&insp)?);
    } else {
        super::print_block(&insp.table());
    }
    for line in super::localize::skipped_lines(&skipped, reads) {
        eprintln!("warning:{line}");
    }
    if let Some(p) = &a.plot {
        let files = tagtwin_report::plot_read_rate(&insp, p)?;
        for f in files {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}
