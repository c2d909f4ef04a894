//! `tagtwin localize`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use tagtwin_core::TagEstimate;
use tagtwin_locate::{Localizer, centroid::RssiCentroid, localize_all};

use super::Loaded;
use crate::progress;

/// Flags of `localize`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Reader log (reads.csv).
    #[arg(long)]
    pub reads: PathBuf,
    /// Device trajectory (TUM); not needed when reads carry antenna_x/y/z.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Device file (device.toml).
    #[arg(long)]
    pub device: PathBuf,
    /// Estimator.
    #[arg(long, value_enum, default_value_t = Method::Centroid)]
    pub method: Method,
    /// Output tags.csv.
    #[arg(long)]
    pub out: PathBuf,
    /// A pose gap longer than this (s) drops the reads inside it.
    #[arg(long, default_value_t = 1.0)]
    pub max_gap_s: f64,
}

/// Localization methods.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// RSSI-ranging weighted centroid along the antenna boresight (baseline).
    Centroid,
}

impl Method {
    /// Every method, for the demo.
    pub const ALL: &[Method] = &[Method::Centroid];

    /// The estimator.
    pub fn localizer(self) -> Box<dyn Localizer> {
        match self {
            Method::Centroid => Box::new(RssiCentroid::default()),
        }
    }
}

/// Localize with a progress bar; returns the rows and the wall time.
pub fn localize(l: &Loaded, method: Method) -> (Vec<TagEstimate>, f64) {
    let m = method.localizer();
    let pb = progress::bar(l.log.epcs.len() as u64, m.name());
    let t0 = Instant::now();
    let rows = localize_all(&l.log, &l.alignment, &l.device, m.as_ref(), &|| pb.inc(1));
    let secs = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    (rows, secs)
}

/// Run `localize`.
pub fn run(a: Args) -> Result<()> {
    super::prepare_out_file(&a.out)?;
    let l = super::load_and_align(
        &a.reads,
        a.trajectory.as_deref(),
        Some(&a.device),
        a.max_gap_s,
    )?;
    let (rows, secs) = localize(&l, a.method);
    tagtwin_io::write_tags_file(&a.out, &rows)?;
    let ok = rows.iter().filter(|r| r.position.is_some()).count();
    outln!(
        "localized {ok} of {} tags with {:?} in {:.3} s ({:.3} ms per tag); {} reads placed, {} dropped",
        rows.len(),
        a.method,
        secs,
        1e3 * secs / rows.len().max(1) as f64,
        l.alignment.reads.len(),
        l.alignment.dropped.total()
    );
    for (why, n) in l.alignment.dropped.nonzero() {
        outln!("  dropped {n} reads: {why}");
    }
    outln!("wrote {}", a.out.display());
    Ok(())
}
