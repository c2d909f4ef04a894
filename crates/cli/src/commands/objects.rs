//! `tagtwin objects`: the tagged objects found in a scan, from a
//! tag-indexed object database (Deyle et al., Fig. 7): EPC, name, picture,
//! read count and bearing ([`tagtwin_lab::objects`]), as JSON and as a
//! small self-contained HTML page.

use std::path::PathBuf;

use anyhow::{Context, Result};
use tagtwin_lab::objects::objects_in_scan;
use tagtwin_rfvision::bearing::{BearingOptions, estimate_bearings};

/// Flags of `objects`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scan (reads.csv).
    #[arg(long)]
    pub scan: PathBuf,
    /// The object database: a folder with objects.csv (`epc,name,image`)
    /// and the images it names.
    #[arg(long)]
    pub objects: PathBuf,
    /// The robot's antennas (device.toml): adds each object's bearing.
    #[arg(long)]
    pub device: Option<PathBuf>,
    /// Output folder for objects.json and objects.html (default: print the
    /// JSON only).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Run `objects`.
pub fn run(a: Args) -> Result<()> {
    if let Some(o) = &a.out {
        super::prepare_out_dir(o)?;
    }
    let log = tagtwin_io::read_reads_file(&a.scan)?;
    let db = tagtwin_io::read_objects_dir(&a.objects)?;
    let bearings = match &a.device {
        Some(d) => {
            let device = tagtwin_io::read_device_file(d)?;
            estimate_bearings(&log, &device, &BearingOptions::default())
                .map_err(|e| anyhow::anyhow!("{}: {e}", a.scan.display()))?
        }
        None => Vec::new(),
    };
    let found = objects_in_scan(&log, &db, &bearings);
    let pngs = found
        .found
        .iter()
        .map(|f| {
            let image = a.objects.join(&f.entry.image);
            std::fs::read(&image).with_context(|| {
                format!(
                    "{}: the image that objects.csv names for {} cannot be read",
                    image.display(),
                    f.entry.epc
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let doc = found.json(&a.scan.display().to_string(), |e| {
        a.objects.join(&e.image).display().to_string()
    });
    match &a.out {
        None => outln!("{}", serde_json::to_string_pretty(&doc)?),
        Some(o) => {
            let js = serde_json::to_vec_pretty(&doc)?;
            let html = found.html(&pngs);
            tagtwin_io::write_files(
                o,
                &[("objects.json", &js), ("objects.html", html.as_bytes())],
            )?;
            outln!(
                "{} of {} database objects found in the scan; wrote {} and {}",
                found.found.len(),
                db.len(),
                o.join("objects.json").display(),
                o.join("objects.html").display()
            );
        }
    }
    Ok(())
}
