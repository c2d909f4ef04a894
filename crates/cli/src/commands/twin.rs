//! `tagtwin twin`: the digital twin of a space: map + localized tags as
//! twin.glb, a self-contained index.html viewer, and the zone inventory.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use nalgebra::{Isometry3, Vector3};
use tagtwin_core::{Pose, TagEstimate, Trajectory, TruthTag, Zone};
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

/// `dir/name` when it exists.
fn found(dir: Option<&Path>, name: &str) -> Option<PathBuf> {
    dir.map(|d| d.join(name)).filter(|p| p.is_file())
}

/// Apply `T_GW` to an estimate: position moved, per-axis sigma rotated
/// (the diagonal of `R diag(s²) Rᵀ`).
fn move_tag(t: &mut TagEstimate, g: &Pose) {
    if let Some(p) = t.position.as_mut() {
        *p = g.transform_point(&(*p).into()).coords;
    }
    if let Some(s) = t.sigma.as_mut() {
        let r = g.rotation.to_rotation_matrix();
        let m = r.matrix();
        *s = Vector3::from_fn(|i, _| {
            (0..3)
                .map(|k| m[(i, k)] * m[(i, k)] * s[k] * s[k])
                .sum::<f64>()
                .sqrt()
        });
    }
}

/// Everything the twin reads, loaded (and moved into the map frame).
struct Inputs {
    cloud: Option<tagtwin_core::PointCloud>,
    cloud_unused: Vec<String>,
    tags: Vec<TagEstimate>,
    trajectory: Option<Trajectory>,
    truth: Vec<TruthTag>,
    zones: Vec<Zone>,
    files: Vec<String>,
}

fn load(a: &Args) -> Result<Inputs> {
    let ds = a.dataset.as_deref();
    if let Some(d) = ds
        && !d.is_dir()
    {
        bail!(
            "{}: --dataset is not a folder. Fix: give the folder `tagtwin simulate --out` wrote",
            d.display()
        );
    }
    let pick = |flag: &Option<PathBuf>, name: &str| flag.clone().or_else(|| found(ds, name));
    let mut files = Vec::new();
    let Some(tags_path) = pick(&a.tags, "tags.csv") else {
        bail!(
            "no tags: give --tags tags.csv (from `tagtwin localize`){}",
            ds.map(|d| format!(
                ", or run `tagtwin localize` into {}",
                d.join("tags.csv").display()
            ))
            .unwrap_or_default()
        );
    };
    let mut tags = tagtwin_io::read_tags_file(&tags_path)?;
    files.push(format!(
        "tags {} ({} rows)",
        tags_path.display(),
        tags.len()
    ));
    let (cloud, cloud_unused) = match pick(&a.cloud, "cloud.ply") {
        Some(p) => {
            let (c, unused) = tagtwin_io::read_ply_file_report(&p)?;
            files.push(format!("map {} ({} points)", p.display(), c.len()));
            (Some(c), unused)
        }
        None => (None, Vec::new()),
    };
    let mut trajectory = pick(&a.trajectory, "trajectory.tum")
        .map(|p| {
            files.push(format!("trajectory {}", p.display()));
            tagtwin_io::read_tum_file(&p)
        })
        .transpose()?;
    let mut truth = match pick(&a.truth, "truth.csv") {
        Some(p) => {
            files.push(format!("truth {}", p.display()));
            tagtwin_io::read_truth_file(&p)?
        }
        None => Vec::new(),
    };
    let zones = match pick(&a.zones, "scene.json") {
        Some(p) => {
            let z = tagtwin_io::read_zones_file(&p)?;
            files.push(format!("zones {} ({})", p.display(), z.len()));
            z
        }
        None => Vec::new(),
    };
    if let Some(p) = &a.map_from_world {
        let g = tagtwin_io::read_transform_file(p)?;
        files.push(format!("map_from_world {}", p.display()));
        for t in &mut tags {
            move_tag(t, &g);
        }
        for t in &mut truth {
            t.position = g.transform_point(&t.position.into()).coords;
        }
        if let Some(tr) = trajectory.take() {
            let poses: Vec<Isometry3<f64>> = tr.poses().iter().map(|p| g * p).collect();
            trajectory = Some(Trajectory::new(tr.times_s().to_vec(), poses)?);
        }
    }
    Ok(Inputs {
        cloud,
        cloud_unused,
        tags,
        trajectory,
        truth,
        zones,
        files,
    })
}

/// The files of a built twin, ready to be written.
pub fn twin_files(twin: &Twin) -> Vec<(&'static str, Vec<u8>)> {
    let (csv, json) = tagtwin_io::inventory_bytes(&twin.inventory);
    vec![
        ("twin.glb", twin.glb()),
        ("index.html", twin.html().into_bytes()),
        ("inventory.csv", csv),
        ("inventory.json", json),
    ]
}

/// Write the twin's files into `out`, all or nothing.
pub fn write_twin(twin: &Twin, out: &Path) -> Result<()> {
    let files = twin_files(twin);
    let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, b.as_slice())).collect();
    tagtwin_io::write_files(out, &refs)
        .with_context(|| format!("writing the twin into {}", out.display()))
}

/// One paragraph on what the twin holds and what it left out.
pub fn summary(twin: &Twin, out: &Path) -> String {
    let mut s = String::new();
    let kept = match twin.voxel_m {
        Some(v) => format!(
            "{} of {} map points (voxel {:.1} cm)",
            twin.cloud.len(),
            twin.source_points,
            100.0 * v
        ),
        None => format!("{} map points", twin.cloud.len()),
    };
    let zoned = twin.inventory.iter().filter(|i| i.zone.is_some()).count();
    s.push_str(&format!(
        "twin: {kept}, {} tags shown, {} skipped items, {} zones ({zoned} of {} tags filed under one)\n",
        twin.tags.len(),
        twin.skipped.len(),
        twin.zones.len(),
        twin.inventory.len(),
    ));
    for k in &twin.skipped[..twin.skipped.len().min(10)] {
        s.push_str(&format!("  skipped {}: {}\n", k.what, k.reason));
    }
    if twin.skipped.len() > 10 {
        s.push_str(&format!(
            "  ... and {} more (all listed in index.html and inventory.csv)\n",
            twin.skipped.len() - 10
        ));
    }
    s.push_str(&format!(
        "open {} in a browser (works offline)",
        out.join("index.html").display()
    ));
    s
}

/// Load the inputs and build the twin (notes about the inputs go to stderr).
pub fn make(a: &Args) -> Result<Twin> {
    super::prepare_out_dir(&a.out)?;
    let inputs = load(a)?;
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
        cloud: inputs.cloud.as_ref(),
        tags: &inputs.tags,
        trajectory: inputs.trajectory.as_ref(),
        truth: &inputs.truth,
        zones: &inputs.zones,
    };
    let twin = Twin::build(&input, &opts)
        .map_err(|e| anyhow::anyhow!("{e}. Fix: see `tagtwin twin --help`"))?;
    for f in &inputs.files {
        eprintln!("read {f}");
    }
    if inputs.tags.is_empty() {
        eprintln!("note: the tags file has no rows; the twin shows the map only");
    }
    for u in &inputs.cloud_unused {
        eprintln!("note: the map's {u} is not used");
    }
    Ok(twin)
}

impl Args {
    /// The flags of `tagtwin twin --dataset dir --out out`, defaults for
    /// the rest.
    pub fn for_dataset(dataset: &Path, out: &Path) -> Args {
        let d = TwinOptions::default();
        Args {
            dataset: Some(dataset.to_path_buf()),
            cloud: None,
            tags: None,
            trajectory: None,
            truth: None,
            zones: None,
            map_from_world: None,
            out: out.to_path_buf(),
            title: None,
            max_points: d.max_points,
            voxel: d.voxel_m,
            outside_margin: d.outside_margin_m,
            zone_margin: d.zone_margin_m,
            zone_max_distance: d.zone_max_distance_m,
        }
    }
}

/// Run `twin`.
pub fn run(a: Args) -> Result<()> {
    let t0 = Instant::now();
    let twin = make(&a)?;
    write_twin(&twin, &a.out)?;
    super::print_block(&summary(&twin, &a.out));
    eprintln!(
        "twin built and written in {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
