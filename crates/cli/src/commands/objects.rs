//! `tagtwin objects`: the tagged objects found in a scan, from a
//! tag-indexed object database (Deyle et al., Fig. 7): EPC, name, picture,
//! read count and bearing, as JSON and as a small self-contained HTML page.

use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::{Context, Result};
use serde_json::{Value, json};
use tagtwin_core::text::escape_html;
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
    let mut counts: HashMap<String, usize> = HashMap::new();
    for r in &log.reads {
        *counts
            .entry(log.epcs[r.tag.0 as usize].to_string())
            .or_default() += 1;
    }
    let bearings: HashMap<String, tagtwin_rfvision::bearing::BearingEstimate> = match &a.device {
        Some(d) => {
            let device = tagtwin_io::read_device_file(d)?;
            estimate_bearings(&log, &device, &BearingOptions::default())
                .map_err(|e| anyhow::anyhow!("{}: {e}", a.scan.display()))?
                .into_iter()
                .map(|b| (b.epc.to_string(), b))
                .collect()
        }
        None => HashMap::new(),
    };
    let mut found = Vec::new();
    let mut html_rows = String::new();
    for o in &db {
        let epc = o.epc.to_string();
        let Some(&n) = counts.get(&epc) else { continue };
        let image = a.objects.join(&o.image);
        let b = bearings.get(&epc);
        let az = b.and_then(|b| b.azimuth_rad);
        found.push(json!({
            "epc": epc,
            "name": o.name,
            "thumbnail": image.display().to_string(),
            "reads": n,
            "bearing_rad": az,
            "bearing_sigma_rad": b.and_then(|b| b.sigma_rad),
            "bearing_note": b.and_then(|b| b.note.clone()),
        }));
        let bytes = std::fs::read(&image).with_context(|| {
            format!(
                "{}: the image that objects.csv names for {epc} cannot be read",
                image.display()
            )
        })?;
        let bearing = match (az, b) {
            (Some(az), _) => format!("{:.1}&deg;", az.to_degrees()),
            (None, Some(b)) => escape_html(b.note.as_deref().unwrap_or("no bearing")),
            (None, None) => "-".into(),
        };
        html_rows.push_str(&format!(
            "<figure><img alt=\"{name}\" src=\"data:image/png;base64,{img}\"><figcaption><b>{name}</b><br><code>{epc}</code><br>{n} reads &middot; bearing {bearing}</figcaption></figure>\n",
            name = escape_html(&o.name),
            img = tagtwin_twin::html::base64(&bytes),
        ));
    }
    let in_db: std::collections::HashSet<String> = db.iter().map(|o| o.epc.to_string()).collect();
    let unknown: Vec<&String> = counts.keys().filter(|e| !in_db.contains(*e)).collect();
    let doc: Value = json!({"scan": a.scan.display().to_string(), "objects": found, "tags_not_in_database": unknown.len()});
    match &a.out {
        None => outln!("{}", serde_json::to_string_pretty(&doc)?),
        Some(o) => {
            let html = format!(
                "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>tagged objects</title>\
<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; style-src 'unsafe-inline'\">\
<style>body{{font-family:sans-serif;margin:1.5em;background:#f6f6f6}}figure{{display:inline-block;margin:.6em;padding:.6em;background:#fff;border-radius:6px;box-shadow:0 1px 3px #0003;text-align:center;width:210px}}img{{width:200px;height:200px;object-fit:contain}}code{{font-size:.75em}}</style></head>\
<body><h1>Tagged objects in the scan</h1><p>{} of {} database objects were read; {} other tags.</p>\n{html_rows}</body></html>\n",
                found.len(),
                db.len(),
                unknown.len()
            );
            let js = serde_json::to_vec_pretty(&doc)?;
            tagtwin_io::write_files(
                o,
                &[("objects.json", &js), ("objects.html", html.as_bytes())],
            )?;
            outln!(
                "{} of {} database objects found in the scan; wrote {} and {}",
                found.len(),
                db.len(),
                o.join("objects.json").display(),
                o.join("objects.html").display()
            );
        }
    }
    Ok(())
}
