//! `tagtwin fuse`: pick the tagged object in 3D by fusing the RSSI image
//! of its tag with a camera image and a registered depth image (Deyle et
//! al., eqs. 1-5); `fuse train` learns the RSSI feature model from labelled
//! scans; `fuse eval` reproduces the paper's evaluation in simulation.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use tagtwin_core::{Epc, RgbImage};
use tagtwin_lab::rf_vision::{self, Case, Montage, RfVisionEval, RssiUse};
use tagtwin_rfvision::fusion::RssiModel;

use super::localize::Bars;

/// Flags of `fuse`.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    /// `train` or `eval`; without one, fuse the files given by the flags.
    #[command(subcommand)]
    pub cmd: Option<Cmd>,
    #[command(flatten)]
    pub run: RunArgs,
}

/// The subcommands of `fuse`.
#[derive(clap::Subcommand, Debug)]
pub enum Cmd {
    /// Learn the RSSI feature model p(rssi | tag) / p(rssi | not tag) from
    /// labelled scans: folders as `tagtwin simulate pan-tilt-scene` writes
    /// them (reads.csv, device.toml, camera.toml, depth.png, labels.png and
    /// scene.json naming which label is which tagged object).
    Train(TrainArgs),
    /// The paper's evaluation in simulation: its 18 trials with and without
    /// the RSSI image, a larger randomized set with 95 % intervals, and
    /// bearing estimation over randomized scenes.
    Eval(EvalArgs),
}

/// Flags of a single fusion.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// The pan/tilt scan (reads.csv).
    #[arg(long)]
    pub scan: Option<PathBuf>,
    /// The robot's antennas (device.toml).
    #[arg(long)]
    pub device: Option<PathBuf>,
    /// The camera image (PNG, RGB).
    #[arg(long)]
    pub rgb: Option<PathBuf>,
    /// The registered depth image (16-bit PNG, mm, 0 = none).
    #[arg(long)]
    pub depth: Option<PathBuf>,
    /// The camera (camera.toml, with T_DC).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// The object database (objects.csv + an image per EPC).
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// The requested object's tag.
    #[arg(long)]
    pub epc: Option<String>,
    /// RSSI feature model from `fuse train` (default: a linear prior).
    #[arg(long)]
    pub rssi_model: Option<PathBuf>,
    /// Environment images for the background colour histogram (default:
    /// the camera image itself).
    #[arg(long, num_args = 1..)]
    pub background: Vec<PathBuf>,
    /// The robot's trajectory (TUM): the point is also given in the world
    /// frame, with the robot's last pose (it stands still for a scan).
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Leave the RSSI image out (colour and depth only).
    #[arg(long)]
    pub no_rssi: bool,
    /// Output folder: fusion.json and montage.png (the paper's Fig. 6).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Flags of `fuse train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Labelled scan folders.
    #[arg(long, required = true, num_args = 1..)]
    pub scan: Vec<PathBuf>,
    /// Output model (JSON).
    #[arg(long)]
    pub out: PathBuf,
}

/// Flags of `fuse eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Randomized fusion trials (scenes; each has several tagged objects).
    #[arg(long, default_value_t = 70)]
    pub scenes: usize,
    /// Randomized bearing scenes.
    #[arg(long, default_value_t = 40)]
    pub bearing_scenes: usize,
    /// Scenes for learning the RSSI model (the paper: 60 labelled
    /// observations; disjoint seeds from the test scenes).
    #[arg(long, default_value_t = 20)]
    pub train_scenes: usize,
    /// First seed of the randomized scenes.
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// A 3D point within this of the object's surface counts as on it, m.
    #[arg(long, default_value_t = 0.02)]
    pub margin: f64,
    /// Write the montage of the first paper trial here (PNG).
    #[arg(long)]
    pub montage: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn need<'a>(v: &'a Option<PathBuf>, flag: &str) -> Result<&'a Path> {
    v.as_deref()
        .with_context(|| format!("fuse needs --{flag} (see `tagtwin fuse --help`)"))
}

/// Run `fuse`.
pub fn run(a: Args) -> Result<()> {
    match a.cmd {
        Some(Cmd::Train(t)) => train(t),
        Some(Cmd::Eval(e)) => eval(e),
        None => run_files(a.run),
    }
}

fn run_files(a: RunArgs) -> Result<()> {
    let scan = need(&a.scan, "scan")?;
    let reads = tagtwin_io::read_reads_file(scan)?;
    let device = tagtwin_io::read_device_file(need(&a.device, "device")?)?;
    let camera = tagtwin_io::read_camera_file(need(&a.camera, "camera")?)?;
    let rgb_path = need(&a.rgb, "rgb")?;
    let rgb = tagtwin_io::read_rgb_png_file(rgb_path)?;
    let depth_path = need(&a.depth, "depth")?;
    let depth = tagtwin_io::read_depth_png_file(depth_path)?;
    for (what, p, w, h) in [
        ("--rgb", rgb_path, rgb.width, rgb.height),
        ("--depth", depth_path, depth.width, depth.height),
    ] {
        if (w, h) != (camera.width, camera.height) {
            bail!(
                "{what} {}: {w}x{h} pixels, but the camera is {}x{}. Fix: give the images of this camera, registered to each other",
                p.display(),
                camera.width,
                camera.height
            );
        }
    }
    if depth.valid_pixels() == 0 {
        bail!(
            "--depth {}: no pixel has a valid depth (all 0). Fix: give the depth image registered to --rgb; fusion needs depth for the 3D point",
            depth_path.display()
        );
    }
    let e = a
        .epc
        .as_deref()
        .context("fuse needs --epc, the requested object's tag")?;
    let epc: Epc = e
        .parse()
        .map_err(|err| anyhow::anyhow!("--epc {e}: {err}"))?;
    if reads.id_of(&epc).is_none() {
        bail!(
            "--epc {epc} is not in the scan {} ({} tags in it). Fix: list them with `tagtwin objects --scan ...` or `tagtwin inspect`",
            scan.display(),
            reads.epcs.len()
        );
    }
    let db_dir = need(&a.objects, "objects")?;
    let db = tagtwin_io::read_objects_dir(db_dir)?;
    let Some(entry) = db.iter().find(|o| o.epc == epc) else {
        bail!(
            "{}: the object database has no entry for {epc} ({} entries). Fix: add a row `{epc},<name>,<image.png>` to objects.csv with the object's picture",
            db_dir.join("objects.csv").display(),
            db.len()
        );
    };
    let object_image = tagtwin_io::read_rgb_png_file(db_dir.join(&entry.image))?;
    let bgs: Vec<RgbImage> = a
        .background
        .iter()
        .map(tagtwin_io::read_rgb_png_file)
        .collect::<Result<_, _>>()?;
    let bg_refs: Vec<&RgbImage> = if bgs.is_empty() {
        vec![&rgb]
    } else {
        bgs.iter().collect()
    };
    let model = match &a.rssi_model {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            RssiModel::from_json(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
        }
        None => RssiModel::linear_prior(16),
    };
    let world_from_device = match &a.trajectory {
        Some(p) => {
            let t = tagtwin_io::read_tum_file(p)?;
            Some(
                *t.poses()
                    .last()
                    .with_context(|| format!("{}: the trajectory has no pose", p.display()))?,
            )
        }
        None => None,
    };
    let case = Case {
        reads: &reads,
        device: &device,
        camera: &camera,
        rgb: &rgb,
        depth: &depth,
        epc: &epc,
        object_image: &object_image,
        background: &bg_refs,
        world_from_device: world_from_device.as_ref(),
    };
    let rssi = if a.no_rssi {
        RssiUse::Without
    } else {
        RssiUse::With
    };
    let f = rf_vision::fuse_case(&case, &model, rssi)
        .map_err(|e| anyhow::Error::new(e).context(scan.display().to_string()))?;
    let s = &f.selected;
    outln!(
        "{} ({}): pixel ({}, {}), depth {:.3} m, point in C ({:.3}, {:.3}, {:.3}) m, in D ({:.3}, {:.3}, {:.3}) m",
        entry.name,
        epc,
        s.pixel[0],
        s.pixel[1],
        s.depth_m,
        s.point_in_camera[0],
        s.point_in_camera[1],
        s.point_in_camera[2],
        s.point_in_device[0],
        s.point_in_device[1],
        s.point_in_device[2]
    );
    if let Some(w) = s.point_in_world {
        outln!("  in W ({:.3}, {:.3}, {:.3}) m", w[0], w[1], w[2]);
    }
    if let Some(out) = &a.out {
        let m =
            tagtwin_rfvision::render::montage(&rgb, &f, Some(&object_image), &Default::default());
        let mut png = Vec::new();
        tagtwin_io::write_rgb_png(&mut png, &m)?;
        let js = serde_json::to_vec_pretty(&serde_json::json!({
            "epc": epc.to_string(), "name": entry.name, "selected": s, "rssi_used": !a.no_rssi,
        }))?;
        tagtwin_io::write_files(out, &[("fusion.json", &js), ("montage.png", &png)])?;
        eprintln!(
            "wrote {} and {}",
            out.join("fusion.json").display(),
            out.join("montage.png").display()
        );
    }
    Ok(())
}

fn train(a: TrainArgs) -> Result<()> {
    super::prepare_out_file(&a.out)?;
    let mut ex = Vec::new();
    for d in &a.scan {
        let reads = tagtwin_io::read_reads_file(d.join("reads.csv"))?;
        let device = tagtwin_io::read_device_file(d.join("device.toml"))?;
        let camera = tagtwin_io::read_camera_file(d.join("camera.toml"))?;
        let depth = tagtwin_io::read_depth_png_file(d.join("depth.png"))?;
        let labels = tagtwin_io::read_depth_png_file(d.join("labels.png"))?;
        let scene_bytes = std::fs::read(d.join("scene.json"))
            .with_context(|| format!("reading {}", d.join("scene.json").display()))?;
        let scene: serde_json::Value = serde_json::from_slice(
            scene_bytes
                .strip_prefix(b"\xEF\xBB\xBF")
                .unwrap_or(&scene_bytes),
        )
        .with_context(|| format!("{}: not JSON", d.join("scene.json").display()))?;
        let objects = scene["scene"]["objects"]
            .as_array()
            .cloned()
            .unwrap_or_default();
        let tags: Vec<Option<Epc>> = objects
            .iter()
            .map(|o| o["epc"].as_str().and_then(|e| e.parse().ok()))
            .collect();
        let found = rf_vision::labelled_examples(&reads, &device, &camera, &depth, &labels, &tags)?;
        eprintln!("{}: {} labelled tagged objects", d.display(), found.len());
        ex.extend(found);
    }
    let model = rf_vision::train_model(&ex)?;
    tagtwin_io::write_atomic(&a.out, |w| w.write_all(model.to_json().as_bytes()))?;
    outln!(
        "learned the RSSI model from {} examples; wrote {}",
        ex.len(),
        a.out.display()
    );
    Ok(())
}

fn eval(a: EvalArgs) -> Result<()> {
    if let Some(m) = &a.montage {
        super::prepare_out_file(m)?;
    }
    let cfg = RfVisionEval {
        scenes: a.scenes,
        bearing_scenes: a.bearing_scenes,
        train_scenes: a.train_scenes,
        seed: a.seed,
        margin_m: a.margin,
        // Always rendered; `--montage` only says where it goes.
        montage: Montage::Render,
    };
    let (report, montage) = rf_vision::evaluate(&cfg, &Bars::default())?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        outln!("{}", report.table());
    }
    if let (Some(p), Some(m)) = (&a.montage, montage) {
        tagtwin_io::write_rgb_png_file(p, &m)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
