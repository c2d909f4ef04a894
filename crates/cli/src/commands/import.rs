//! `tagtwin import`.

use std::path::PathBuf;

use anyhow::Result;
use tagtwin_io::adapters::{adarf, impinj};

/// Flags of `import`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Export kind: `impinj` (sllurp/Impinj CSV: raw 0..4095 phase, FCC
    /// channel index, EPC as b'...'; a file or a folder of them) or `adarf`
    /// (an AdaRF experiment folder of N.csv.gz with ground_truth.csv).
    #[arg(value_enum)]
    pub kind: Kind,
    /// The file or folder to import.
    pub input: PathBuf,
    /// Output folder: reads.csv, device.toml (and truth.csv for adarf).
    #[arg(long)]
    pub out: PathBuf,
    /// First carrier of the Impinj channel table, Hz.
    #[arg(long, default_value_t = 902.75e6)]
    pub first_channel_hz: f64,
    /// Step between Impinj channels, Hz.
    #[arg(long, default_value_t = 0.5e6)]
    pub channel_step_hz: f64,
    /// Channels in the Impinj hop table (FCC: 50); a larger
    /// channel_index is an error.
    #[arg(long, default_value_t = 50)]
    pub channels: u32,
}

/// What is being imported.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Kind {
    /// sllurp / Impinj R420 CSV export.
    Impinj,
    /// AdaRF rail-scan experiment folder.
    Adarf,
}

/// Run `import`.
pub fn run(a: Args) -> Result<()> {
    super::prepare_out_dir(&a.out)?;
    let j = |n: &str| a.out.join(n);
    match a.kind {
        Kind::Impinj => {
            let opts = impinj::ImpinjOptions {
                first_channel_hz: a.first_channel_hz,
                channel_step_hz: a.channel_step_hz,
                channels: a.channels,
            };
            let imp = if a.input.is_dir() {
                impinj::import_impinj_dir(&a.input, &opts)?
            } else {
                impinj::import_impinj_file(&a.input, &opts)?
            };
            tagtwin_io::write_reads_file(j("reads.csv"), &imp.log)?;
            tagtwin_io::write_device_file(j("device.toml"), &imp.device)?;
            outln!(
                "imported {} reads of {} tags from {} file(s) into {}",
                imp.log.reads.len(),
                imp.log.epcs.len(),
                imp.files.len(),
                a.out.display()
            );
            outln!(
                "  note: the device file lists the antenna ports seen at the origin; set their poses before localizing"
            );
        }
        Kind::Adarf => {
            let imp = adarf::import_adarf_dir(&a.input)?;
            tagtwin_io::write_reads_file(j("reads.csv"), &imp.log)?;
            tagtwin_io::write_device_file(j("device.toml"), &imp.device)?;
            tagtwin_io::write_truth_file(j("truth.csv"), &imp.truth)?;
            outln!(
                "imported {} reads of {} tags ({} in the truth) from {} aperture files into {}",
                imp.log.reads.len(),
                imp.log.epcs.len(),
                imp.truth.len(),
                imp.files.len(),
                a.out.display()
            );
        }
    }
    Ok(())
}
