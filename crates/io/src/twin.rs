//! The files a digital twin is built from (the map, tags.csv, the
//! trajectory, the truth, the zones and `T_map_world`), read together, and
//! the files it is written as (twin.glb, index.html, inventory.csv,
//! inventory.json), written together.

use std::path::{Path, PathBuf};

use tagtwin_core::{InventoryItem, PointCloud, Pose, TagEstimate, Trajectory, TruthTag, Zone};

use crate::error::IoError;

/// Which files a twin is built from; every one optional.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TwinSources {
    /// The map (PLY).
    pub cloud: Option<PathBuf>,
    /// Localized tags (tags.csv).
    pub tags: Option<PathBuf>,
    /// The device trajectory (TUM).
    pub trajectory: Option<PathBuf>,
    /// Ground truth (truth.csv).
    pub truth: Option<PathBuf>,
    /// Zones: zones.csv, or a scene.json's fixtures.
    pub zones: Option<PathBuf>,
    /// transform.toml with `T_map_world`.
    pub map_from_world: Option<PathBuf>,
}

impl TwinSources {
    /// The files of a dataset folder (as `tagtwin simulate` writes it) that
    /// exist: cloud.ply, tags.csv, trajectory.tum, truth.csv and scene.json
    /// (its fixtures as zones).
    pub fn in_dataset(dir: &Path) -> Self {
        let found = |name: &str| Some(dir.join(name)).filter(|p| p.is_file());
        TwinSources {
            cloud: found("cloud.ply"),
            tags: found("tags.csv"),
            trajectory: found("trajectory.tum"),
            truth: found("truth.csv"),
            zones: found("scene.json"),
            map_from_world: None,
        }
    }
}

/// The files of [`TwinSources`], read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TwinFiles {
    /// The map.
    pub cloud: Option<PointCloud>,
    /// The map's PLY properties that are not used.
    pub cloud_unused: Vec<String>,
    /// The tags (empty without a tags file).
    pub tags: Vec<TagEstimate>,
    /// The trajectory.
    pub trajectory: Option<Trajectory>,
    /// The truth (empty without one).
    pub truth: Vec<TruthTag>,
    /// The zones (empty without them).
    pub zones: Vec<Zone>,
    /// `T_map_world`.
    pub map_from_world: Option<Pose>,
    /// One line per file read: what, where, how much.
    pub read: Vec<String>,
}

/// Read every file `sources` names (tags first); errors name the file,
/// line and column.
pub fn read_twin_sources(sources: &TwinSources) -> Result<TwinFiles, IoError> {
    let mut out = TwinFiles::default();
    if let Some(p) = &sources.tags {
        out.tags = crate::read_tags_file(p)?;
        out.read
            .push(format!("tags {} ({} rows)", p.display(), out.tags.len()));
    }
    if let Some(p) = &sources.cloud {
        let (c, unused) = crate::read_ply_file_report(p)?;
        out.read
            .push(format!("map {} ({} points)", p.display(), c.len()));
        out.cloud = Some(c);
        out.cloud_unused = unused;
    }
    if let Some(p) = &sources.trajectory {
        out.read.push(format!("trajectory {}", p.display()));
        out.trajectory = Some(crate::read_tum_file(p)?);
    }
    if let Some(p) = &sources.truth {
        out.read.push(format!("truth {}", p.display()));
        out.truth = crate::read_truth_file(p)?;
    }
    if let Some(p) = &sources.zones {
        out.zones = crate::read_zones_file(p)?;
        out.read
            .push(format!("zones {} ({})", p.display(), out.zones.len()));
    }
    if let Some(p) = &sources.map_from_world {
        out.map_from_world = Some(crate::read_transform_file(p)?);
        out.read.push(format!("map_from_world {}", p.display()));
    }
    Ok(out)
}

/// Write a twin's files into the folder `out`, all or nothing: `glb` as
/// twin.glb, `html` as index.html, and the inventory as inventory.csv and
/// inventory.json.
pub fn write_twin(
    out: &Path,
    glb: &[u8],
    html: &str,
    inventory: &[InventoryItem],
) -> Result<(), IoError> {
    let (csv, json) = crate::inventory_bytes(inventory);
    crate::write_files(
        out,
        &[
            ("twin.glb", glb),
            ("index.html", html.as_bytes()),
            ("inventory.csv", &csv),
            ("inventory.json", &json),
        ],
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_dataset_folder_gives_the_files_it_has() {
        let dir = std::env::temp_dir().join(format!("tagtwin-io-twin-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("tags.csv"), "epc,x,y,z\n3034aa01,1,2,0.5\n").unwrap();
        std::fs::write(dir.join("truth.csv"), "epc,x,y,z\n3034aa01,1,2,0.4\n").unwrap();
        let s = TwinSources::in_dataset(&dir);
        assert_eq!(s.tags, Some(dir.join("tags.csv")));
        assert_eq!((s.cloud.is_none(), s.zones.is_none()), (true, true));
        let f = read_twin_sources(&s).unwrap();
        assert_eq!((f.tags.len(), f.truth.len()), (1, 1));
        assert!(f.cloud.is_none() && f.trajectory.is_none());
        assert_eq!(f.read.len(), 2);
        assert!(f.read[0].starts_with("tags ") && f.read[0].ends_with("(1 rows)"));
        // A bad file is an error naming it.
        std::fs::write(dir.join("tags.csv"), "epc,x,y,z\n3034aa01,one,2,0.5\n").unwrap();
        let e = read_twin_sources(&s).unwrap_err().to_string();
        assert!(e.contains("tags.csv:2"), "{e}");
        write_twin(&dir.join("twin"), b"glb", "<html>", &[]).unwrap();
        for f in ["twin.glb", "index.html", "inventory.csv", "inventory.json"] {
            assert!(dir.join("twin").join(f).is_file(), "{f}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
