//! `tagtwin rssi-image`: RSSI images of the tags of a pan/tilt scan (Deyle
//! et al., section III): per tag, RSSI over (azimuth, elevation), smoothed
//! and scaled to [0, 1], as a PNG heatmap and as numbers (CSV).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use tagtwin_core::Epc;
use tagtwin_rfvision::rssi_image::{Aggregate, RssiImage, RssiImageOptions, rssi_images};

/// Flags of `rssi-image`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scan (reads.csv with pan_rad / tilt_rad).
    #[arg(long)]
    pub reads: PathBuf,
    /// The robot's antennas (device.toml).
    #[arg(long)]
    pub device: PathBuf,
    /// One tag: `--out` is then a PNG path (the numbers go beside it as
    /// .csv). Without it every tag of the scan gets `<epc>.png` and
    /// `<epc>.csv` in the `--out` folder.
    #[arg(long)]
    pub epc: Option<String>,
    /// Output PNG (with --epc) or folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Grid step, degrees.
    #[arg(long, default_value_t = 1.0)]
    pub step_deg: f64,
    /// Gaussian smoothing sigma, degrees (the paper: about 7).
    #[arg(long, default_value_t = 7.0)]
    pub smooth_deg: f64,
    /// Use only these antenna ports (comma-separated); default all.
    #[arg(long, value_delimiter = ',')]
    pub ports: Option<Vec<u32>>,
    /// Cell value: the mean RSSI of its reads, or the max.
    #[arg(long, value_enum, default_value = "mean")]
    pub aggregate: AggregateArg,
    /// Pixels per grid cell in the PNG.
    #[arg(long, default_value_t = 4)]
    pub cell_px: u32,
}

/// `--aggregate` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum AggregateArg {
    /// Mean of the reads in the cell.
    Mean,
    /// Strongest read in the cell.
    Max,
}

fn png_bytes(img: &tagtwin_core::RgbImage) -> Result<Vec<u8>> {
    let mut v = Vec::new();
    tagtwin_io::write_rgb_png(&mut v, img)?;
    Ok(v)
}

/// Refuse a `--cell-px` whose PNG would have more pixels than the image
/// readers take (`tagtwin_io::image::MAX_IMAGE_PIXELS`), before rendering.
fn check_png_size(images: &[RssiImage], cell_px: u32) -> Result<()> {
    let cap = tagtwin_io::image::MAX_IMAGE_PIXELS;
    let s = f64::from(cell_px.max(1));
    let largest = images
        .iter()
        .map(|im| (im.grid.n_az as f64 * s, im.grid.n_el as f64 * s))
        .max_by(|a, b| (a.0 * a.1).total_cmp(&(b.0 * b.1)));
    if let Some((w, h)) = largest
        && w * h > cap as f64
    {
        bail!(
            "--cell-px {cell_px} gives a {w} x {h} PNG ({:.1e} pixels, cap {:.1e}); lower --cell-px or raise --step-deg",
            w * h,
            cap as f64
        );
    }
    Ok(())
}

/// Run `rssi-image`.
pub fn run(a: Args) -> Result<()> {
    if !(a.step_deg > 0.0 && a.smooth_deg >= 0.0) {
        bail!(
            "--step-deg must be positive and --smooth-deg non-negative (got {} and {})",
            a.step_deg,
            a.smooth_deg
        );
    }
    let log = tagtwin_io::read_reads_file(&a.reads)?;
    let device = tagtwin_io::read_device_file(&a.device)?;
    let opts = RssiImageOptions {
        step_rad: a.step_deg.to_radians(),
        smoothing_sigma_rad: a.smooth_deg.to_radians(),
        ports: a.ports.clone(),
        aggregate: match a.aggregate {
            AggregateArg::Mean => Aggregate::Mean,
            AggregateArg::Max => Aggregate::Max,
        },
        ..RssiImageOptions::default()
    };
    let set = rssi_images(&log, &device, &opts)
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.reads.display()))?;
    check_png_size(&set.images, a.cell_px)?;
    let show = |im: &RssiImage| {
        let peak = im
            .peak()
            .map(|(az, el, v)| {
                format!(
                    "peak at azimuth {:.1} deg, elevation {:.1} deg ({v:.1} dBm)",
                    az.to_degrees(),
                    el.to_degrees()
                )
            })
            .unwrap_or_else(|| "no peak".into());
        let flat = if im.flat {
            ", flat: no bearing in it"
        } else {
            ""
        };
        format!("{}: {} reads, {peak}{flat}", im.epc, im.n_reads)
    };
    match &a.epc {
        Some(e) => {
            let epc: Epc = e
                .parse()
                .map_err(|err| anyhow::anyhow!("--epc {e}: {err}"))?;
            let Some(im) = set.get(&epc) else {
                let some: Vec<String> = set
                    .images
                    .iter()
                    .take(5)
                    .map(|i| i.epc.to_string())
                    .collect();
                bail!(
                    "--epc {epc}: the tag has no pan/tilt read with RSSI in {} (tags in the scan: {}{}). Fix: check the EPC, or list the tags with `tagtwin inspect`",
                    a.reads.display(),
                    some.join(", "),
                    if set.images.len() > 5 { ", ..." } else { "" }
                );
            };
            super::prepare_out_file(&a.out)?;
            let png = png_bytes(&tagtwin_rfvision::render::render_rssi_image(im, a.cell_px))?;
            let csv_path = a.out.with_extension("csv");
            let dir = a
                .out
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            let (pn, cn) = (file_name(&a.out)?, file_name(&csv_path)?);
            tagtwin_io::write_files(
                dir,
                &[
                    (&pn, &png),
                    (&cn, tagtwin_rfvision::render::rssi_image_csv(im).as_bytes()),
                ],
            )
            .with_context(|| format!("writing {}", a.out.display()))?;
            outln!("{}", show(im));
            eprintln!("wrote {} and {}", a.out.display(), csv_path.display());
        }
        None => {
            if set.images.is_empty() {
                bail!(
                    "{}: no tag has a pan/tilt read with RSSI",
                    a.reads.display()
                );
            }
            let files: Vec<(String, Vec<u8>)> = set
                .images
                .iter()
                .flat_map(|im| {
                    let png =
                        png_bytes(&tagtwin_rfvision::render::render_rssi_image(im, a.cell_px));
                    [
                        png.map(|b| (format!("{}.png", im.epc), b)),
                        Ok((
                            format!("{}.csv", im.epc),
                            tagtwin_rfvision::render::rssi_image_csv(im).into_bytes(),
                        )),
                    ]
                })
                .collect::<Result<_>>()?;
            let refs: Vec<(&str, &[u8])> = files
                .iter()
                .map(|(n, b)| (n.as_str(), b.as_slice()))
                .collect();
            tagtwin_io::write_files(&a.out, &refs)?;
            for im in &set.images {
                outln!("{}", show(im));
            }
            eprintln!(
                "wrote {} images (PNG + CSV) into {}",
                set.images.len(),
                a.out.display()
            );
        }
    }
    let s = &set.skipped;
    let dropped = s.no_pan_tilt
        + s.other_port
        + s.unknown_port
        + s.undefined_azimuth
        + s.outside_extent
        + s.no_rssi;
    if dropped > 0 {
        eprintln!(
            "note: {dropped} reads not used ({} without pan/tilt, {} of other ports, {} of ports not in the device file, {} without RSSI, {} outside the grid)",
            s.no_pan_tilt,
            s.other_port,
            s.unknown_port,
            s.no_rssi,
            s.outside_extent + s.undefined_azimuth
        );
    }
    Ok(())
}

fn file_name(p: &Path) -> Result<String> {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .with_context(|| format!("{}: the output path has no file name", p.display()))
}
