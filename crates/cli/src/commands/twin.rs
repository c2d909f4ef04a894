//! `tagtwin twin`: the digital twin of a space: map + localized tags as
//! twin.glb, a self-contained index.html viewer, and the zone inventory.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use tagtwin_io::TwinSources;
use tagtwin_twin::{Twin, TwinInput, TwinOptions};

/// Flags of `twin`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A folder written by `tagtwin simulate` (or laid out like one): its
    /// cloud.ply, tags.csv, trajectory.tum, truth.csv and scene.json are
    /// used unless the flags below name other files.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// The map: a PLY point cloud in the map frame (RTAB-Map, Open3D,
    /// CloudCompare export).
    #[arg(long)]
    pub cloud: Option<PathBuf>,
    /// Localized tags (tags.csv).
    #[arg(long)]
    pub tags: Option<PathBuf>,
    /// Device trajectory (TUM; RTAB-Map's "poses" export in TUM format
    /// works), shown as a line.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Ground truth (truth.csv): error lines and per-tag errors.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Zones for the inventory: zones.csv, or a scene.json's fixtures.
    #[arg(long)]
    pub zones: Option<PathBuf>,
    /// transform.toml placing the tags' world frame in the map's frame
    /// (T_map_world); applied to tags, trajectory and truth.
    #[arg(long)]
    pub map_from_world: Option<PathBuf>,
    /// Output folder: twin.glb, index.html, inventory.csv, inventory.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Page and scene title (default: the dataset or output folder name).
    #[arg(long)]
    pub title: Option<String>,
    /// Most map points kept (voxel-downsampled to fit).
    #[arg(long, default_value_t = TwinOptions::default().max_points)]
    pub max_points: usize,
    /// Fixed voxel size for the map, metres (the --max-points cap still holds).
    #[arg(long)]
    pub voxel: Option<f64>,
    /// Tags further outside the map's bounding box than this are skipped, m.
    #[arg(long, default_value_t = TwinOptions::default().outside_margin_m)]
    pub outside_margin: f64,
    /// Zone boxes grow by this on every side before a tag is filed, m.
    #[arg(long, default_value_t = TwinOptions::default().zone_margin_m)]
    pub zone_margin: f64,
    /// A tag further than this from every zone has none, m.
    #[arg(long, default_value_t = TwinOptions::default().zone_max_distance_m)]
    pub zone_max_distance: f64,
}

/// The files to read: the flags, else the dataset folder's.
fn sources(a: &Args) -> Result<TwinSources> {
    let ds = match a.dataset.as_deref() {
        Some(d) if !d.is_dir() => bail!(
            "{}: --dataset is not a folder. Fix: give the folder `tagtwin simulate --out` wrote",
            d.display()
        ),
        Some(d) => TwinSources::in_dataset(d),
        None => TwinSources::default(),
    };
    let pick = |flag: &Option<PathBuf>, found: Option<PathBuf>| flag.clone().or(found);
    let s = TwinSources {
        cloud: pick(&a.cloud, ds.cloud),
        tags: pick(&a.tags, ds.tags),
        trajectory: pick(&a.trajectory, ds.trajectory),
        truth: pick(&a.truth, ds.truth),
        zones: pick(&a.zones, ds.zones),
        map_from_world: a.map_from_world.clone(),
    };
    if s.tags.is_none() {
        bail!(
            "no tags: give --tags tags.csv (from `tagtwin localize`){}",
            a.dataset
                .as_deref()
                .map(|d| format!(
                    ", or run `tagtwin localize` into {}",
                    d.join("tags.csv").display()
                ))
                .unwrap_or_default()
        );
    }
    Ok(s)
}

/// Load the inputs and build the twin (notes about the inputs go to stderr).
fn make(a: &Args) -> Result<Twin> {
    super::check_out_dir(&a.out)?;
    let mut f = tagtwin_io::read_twin_sources(&sources(a)?)?;
    if let Some(g) = &f.map_from_world {
        f.trajectory =
            tagtwin_twin::map_frame::to_map(g, &mut f.tags, &mut f.truth, f.trajectory.take())?;
    }
    let title = a.title.clone().unwrap_or_else(|| {
        a.dataset
            .as_deref()
            .unwrap_or(&a.out)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "tagtwin".into())
    });
    let opts = TwinOptions {
        max_points: a.max_points,
        voxel_m: a.voxel,
        outside_margin_m: a.outside_margin,
        zone_margin_m: a.zone_margin,
        zone_max_distance_m: a.zone_max_distance,
        ..TwinOptions::default()
    };
    let input = TwinInput {
        title: &title,
        cloud: f.cloud.as_ref(),
        tags: &f.tags,
        trajectory: f.trajectory.as_ref(),
        truth: &f.truth,
        zones: &f.zones,
    };
    let twin = Twin::build(&input, &opts)
        .map_err(|e| anyhow::anyhow!("{e}. Fix: see `tagtwin twin --help`"))?;
    for r in &f.read {
        eprintln!("read {r}");
    }
    if f.tags.is_empty() {
        eprintln!("note: the tags file has no rows; the twin shows the map only");
    }
    for u in &f.cloud_unused {
        eprintln!("note: the map's {u} is not used");
    }
    Ok(twin)
}

/// Run `twin`.
pub fn run(a: Args) -> Result<()> {
    let t0 = Instant::now();
    let twin = make(&a)?;
    tagtwin_io::write_twin(&a.out, &twin.glb(), &twin.html(), &twin.inventory)
        .with_context(|| format!("writing the twin into {}", a.out.display()))?;
    super::print_block(&twin.summary(&a.out));
    eprintln!(
        "twin built and written in {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
