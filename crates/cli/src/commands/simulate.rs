//! `tagtwin simulate`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use tagtwin_sim::{ConfigError, Dataset, PRESETS, Scenario, SimConfig};

use super::localize::Bars;
use crate::progress;

/// Flags of `simulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario preset (see --list): retail-rack, rack-calibration,
    /// shelf-markers, store, pan-tilt-scene.
    #[arg(required_unless_present = "list")]
    pub scenario: Option<String>,
    /// Output folder (created if missing).
    #[arg(long, required_unless_present_any = ["list", "print_config"])]
    pub out: Option<PathBuf>,
    /// Random seed: the same seed gives the same files, byte for byte.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// TOML file overriding simulation settings (any field of the
    /// scenario's config, e.g. `multipath = false` or `[link]
    /// tx_power_dbm = 20`). Unknown keys are errors.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// List the scenarios and what paper each reproduces.
    #[arg(long)]
    pub list: bool,
    /// Print the scenario's settings as TOML (a starting point for
    /// --config) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Also render the camera frames of a marker scan (shelf-markers):
    /// `frames/` with frames.csv, one grayscale PNG per frame and the true
    /// device poses at the frame times (`frames/trajectory_true.tum`);
    /// settings in the `[frames]` section of --config.
    #[arg(long)]
    pub frames: bool,
    /// With --frames: the most frames of the scan (refused before any is
    /// rendered when `[frames] rate_hz` times the scan's length gives more).
    #[arg(long, default_value_t = tagtwin_sim::camera_images::DEFAULT_MAX_FRAMES)]
    pub max_frames: usize,
}

/// Run `simulate`.
pub fn run(a: Args) -> Result<()> {
    if a.list {
        for p in PRESETS {
            outln!("{:<18} {}", p.name, p.summary);
        }
        return Ok(());
    }
    if a.print_config {
        let name = a.scenario.as_deref().unwrap_or("retail-rack");
        let sc = scenario(name, a.seed)?;
        out!(
            "{}",
            toml::to_string(&sc.config).context("serialising the settings")?
        );
        return Ok(());
    }
    let (Some(name), Some(out)) = (a.scenario.as_deref(), a.out.as_deref()) else {
        bail!("give a scenario and --out (see tagtwin simulate --list)");
    };
    let mut sc = scenario(name, a.seed)?;
    if let Some(cfg) = &a.config {
        sc.config = override_config(&sc.config, cfg)?;
    }
    let renderer = if a.frames {
        Some(frame_renderer(&sc, a.seed)?.with_max_frames(a.max_frames))
    } else {
        None
    };
    super::check_out_dir(out)?;
    let t0 = Instant::now();
    let ds = run_scenario(&sc, a.seed)?;
    let secs = t0.elapsed().as_secs_f64();
    let t_frames = Instant::now();
    let bars = Bars::default();
    let frames = tagtwin_lab::dataset::write(
        &ds,
        &sc,
        a.seed,
        out,
        renderer
            .as_ref()
            .map(|r| (r, &bars as &dyn tagtwin_locate::pipeline::Progress)),
    )?;
    let s = ds.stats;
    outln!(
        "simulated {name} (seed {}): {} tags, {} reads in {} rounds over {:.1} s of scan, in {:.2} s",
        a.seed,
        s.tags,
        s.reads,
        s.rounds,
        s.duration_s,
        secs
    );
    outln!(
        "  powered tag-rounds {}, lost to collisions {}, reverse-link misses {}, decode errors {}",
        s.powered,
        s.lost_to_collisions,
        s.reverse_link_failures,
        s.decode_failures
    );
    if let Some(im) = &ds.images {
        outln!(
            "  camera: {} x {} colour + depth (rgb.png, depth.png), {} object image{} (objects/)",
            im.rgb.width,
            im.rgb.height,
            im.object_images.len(),
            if im.object_images.len() == 1 { "" } else { "s" }
        );
    }
    if s.map_points > 0 {
        outln!(
            "  map: {} points from {} depth frame{} (cloud.ply)",
            s.map_points,
            s.map_frames,
            if s.map_frames == 1 { "" } else { "s" }
        );
    }
    if let (Some(n), Some(r)) = (frames, &renderer) {
        let cam = r.camera();
        outln!(
            "  frames: {n} grayscale {} x {} at {} Hz, {} markers ({}), in {:.2} s (frames/)",
            cam.width,
            cam.height,
            r.config().rate_hz,
            r.markers().len(),
            cam.dictionary.as_deref().unwrap_or("DICT_4X4_50"),
            t_frames.elapsed().as_secs_f64()
        );
    }
    outln!("  wrote {}", out.display());
    Ok(())
}

/// The frame renderer of a scenario, or why it has none.
fn frame_renderer(sc: &Scenario, seed: u64) -> Result<tagtwin_sim::ImageRenderer> {
    if sc.scene.markers.is_empty() {
        bail!(
            "--frames: scenario '{}' has no markers to render. Fix: use shelf-markers (or drop --frames)",
            sc.name
        );
    }
    tagtwin_sim::ImageRenderer::new(sc, &sc.config.frames, seed)
        .with_context(|| format!("--frames: scenario '{}'", sc.name))
}

/// A preset by name, or an error listing the names.
fn scenario(name: &str, seed: u64) -> Result<Scenario> {
    tagtwin_sim::preset(name, seed).with_context(|| {
        let names: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
        format!(
            "unknown scenario '{name}'. Fix: use one of {}",
            names.join(", ")
        )
    })
}

/// Simulate with a progress bar.
fn run_scenario(sc: &Scenario, seed: u64) -> Result<Dataset> {
    let pb = progress::bar(1000, "simulating");
    let ds = tagtwin_sim::simulate(sc, seed, &mut |f| pb.set_position((f * 1000.0) as u64))?;
    pb.finish_and_clear();
    Ok(ds)
}

/// Merge a TOML file over a config ([`SimConfig::with_toml`]); errors
/// name the file.
fn override_config(base: &SimConfig, path: &Path) -> Result<SimConfig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the config file", path.display()))?;
    base.with_toml(&text).map_err(|e| match e {
        ConfigError::Setting(e) => anyhow::anyhow!(
            "{}: {e}Fix: use the setting names listed in docs/SIMULATOR.md",
            path.display()
        ),
        e => anyhow::anyhow!("{}: {e}", path.display()),
    })
}
