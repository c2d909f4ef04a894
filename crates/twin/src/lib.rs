//! # tagtwin-twin
//!
//! The digital twin of Turner et al. (section II-B): the 3D map of the
//! space with every localized tag placed and labelled in it.
//!
//! [`Twin::build`] takes a point cloud, tags.csv rows, optionally the
//! trajectory, the ground truth and the zones (shelves, racks), and
//! - voxel-downsamples the cloud to a size a browser handles, keeping
//!   colour ([`TwinOptions::max_points`]);
//! - files every tag under the zone it most probably sits on, with that
//!   probability as its confidence ([`inventory`]);
//! - keeps what is valid and lists what it skipped, and why: unlocalized
//!   rows, tags far outside the map, repeated EPCs, non-finite map points.
//!
//! From a twin come the outputs ([`Twin::glb`], [`Twin::html`],
//! [`Twin::inventory`]): `twin.glb` (glTF 2.0, [`glb`]), a self-contained
//! offline `index.html` ([`html`]) and the inventory rows that tagtwin-io
//! writes as inventory.csv / inventory.json. Frame changes (eqs. 8-10) are
//! in [`tagtwin_core::frames`]. No file IO here: the outputs are bytes.

pub mod colour;
pub mod glb;
pub mod html;
pub mod inventory;
pub mod map_frame;
pub mod synthetic;

use std::collections::{HashMap, HashSet};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use tagtwin_core::{InventoryItem, PointCloud, TagEstimate, Trajectory, TruthTag, Zone};

pub use inventory::ZoneRule;

/// Why a twin cannot be built at all (everything else is skipped with a
/// reason instead).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TwinError {
    /// An option is out of its range.
    #[error("{0}")]
    BadOption(String),
}

/// What goes into a twin.
#[derive(Clone, Copy, Debug)]
pub struct TwinInput<'a> {
    /// Title of the page and the glTF scene.
    pub title: &'a str,
    /// The map, in `W`.
    pub cloud: Option<&'a PointCloud>,
    /// Localized tags (tags.csv rows, in `W`).
    pub tags: &'a [TagEstimate],
    /// The device trajectory, shown as a line.
    pub trajectory: Option<&'a Trajectory>,
    /// Ground truth, for error lines and per-tag errors.
    pub truth: &'a [TruthTag],
    /// Zones (shelves, racks) for the inventory.
    pub zones: &'a [Zone],
}

/// How a twin is built.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TwinOptions {
    /// Most map points kept; the cloud is voxel-downsampled to at most this.
    pub max_points: usize,
    /// A fixed voxel size, m, applied first (the cap still holds).
    pub voxel_m: Option<f64>,
    /// Tags further than this outside the map's bounding box are skipped, m.
    pub outside_margin_m: f64,
    /// How tags are filed under zones.
    pub zone_margin_m: f64,
    /// A tag further than this from every zone has none, m.
    pub zone_max_distance_m: f64,
    /// Most trajectory vertices kept (evenly decimated).
    pub trajectory_max_points: usize,
    /// Radius of a tag's marker sphere, m; `None`: 0.4 % of the scene's
    /// diagonal, within 1-5 cm.
    pub marker_radius_m: Option<f64>,
}

impl Default for TwinOptions {
    fn default() -> Self {
        let z = ZoneRule::default();
        TwinOptions {
            max_points: 300_000,
            voxel_m: None,
            outside_margin_m: 2.0,
            zone_margin_m: z.margin_m,
            zone_max_distance_m: z.max_distance_m,
            trajectory_max_points: 5_000,
            marker_radius_m: None,
        }
    }
}

/// A tag placed in the twin.
#[derive(Clone, Debug, PartialEq)]
pub struct PlacedTag {
    /// EPC, lower-case hex.
    pub epc: String,
    /// Estimate in `W`, m.
    pub position: Vector3<f64>,
    /// One-sigma per axis, m (zeros when tags.csv gives none).
    pub sigma: Vector3<f64>,
    /// Reads used.
    pub n_reads: usize,
    /// Estimator.
    pub method: String,
    /// Index into [`Twin::zones`].
    pub zone: Option<usize>,
    /// Probability of being in that zone.
    pub confidence: Option<f64>,
    /// True position, when the truth has the tag.
    pub truth: Option<Vector3<f64>>,
    /// The estimator's note.
    pub note: Option<String>,
}

/// Something left out of the twin's view, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Skipped {
    /// What ("tag 3034...", "map points").
    pub what: String,
    /// Why.
    pub reason: String,
}

/// A built twin.
#[derive(Clone, Debug)]
pub struct Twin {
    /// Title.
    pub title: String,
    /// The downsampled map.
    pub cloud: PointCloud,
    /// Voxel size used, m; `None` when the map was kept whole.
    pub voxel_m: Option<f64>,
    /// Points in the map before downsampling.
    pub source_points: usize,
    /// Trajectory vertices (decimated), `W`.
    pub trajectory: Vec<Vector3<f64>>,
    /// Tags shown.
    pub tags: Vec<PlacedTag>,
    /// Zones.
    pub zones: Vec<Zone>,
    /// What was left out.
    pub skipped: Vec<Skipped>,
    /// Every input tag row, filed under its zone.
    pub inventory: Vec<InventoryItem>,
    /// Bounding box of everything shown, `W`.
    pub bounds: [Vector3<f64>; 2],
    /// Marker radius, m.
    pub marker_radius_m: f64,
    /// Sigma magnitude at the loose end of the colour scale, m.
    pub sigma_scale_m: f64,
}

fn bbox<'a>(pts: impl Iterator<Item = &'a Vector3<f64>>) -> Option<[Vector3<f64>; 2]> {
    pts.fold(None, |b, p| match b {
        None => Some([*p, *p]),
        Some([lo, hi]) => Some([lo.inf(p), hi.sup(p)]),
    })
}

fn union(a: Option<[Vector3<f64>; 2]>, b: Option<[Vector3<f64>; 2]>) -> Option<[Vector3<f64>; 2]> {
    match (a, b) {
        (Some([l1, h1]), Some([l2, h2])) => Some([l1.inf(&l2), h1.sup(&h2)]),
        (a, None) => a,
        (None, b) => b,
    }
}

fn cloud_bbox(c: &PointCloud) -> Option<[Vector3<f64>; 2]> {
    c.points.iter().fold(None, |b, p| {
        let p = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        union(b, Some([p, p]))
    })
}

/// Distance from `p` to the box `b` (0 inside).
fn outside_by(b: &[Vector3<f64>; 2], p: &Vector3<f64>) -> f64 {
    Vector3::from_fn(|i, _| (b[0][i] - p[i]).max(p[i] - b[1][i]).max(0.0)).norm()
}

impl Twin {
    /// Build the twin. Only options out of range are errors; bad rows are
    /// skipped and listed in [`Twin::skipped`].
    pub fn build(input: &TwinInput<'_>, opts: &TwinOptions) -> Result<Twin, TwinError> {
        let bad = |m: String| Err(TwinError::BadOption(m));
        if opts.max_points == 0 {
            return bad("max_points must be at least 1".into());
        }
        if let Some(v) = opts.voxel_m.filter(|v| !(v.is_finite() && *v > 0.0)) {
            return bad(format!("voxel size {v} m must be a positive number"));
        }
        for (name, v) in [
            ("outside_margin_m", opts.outside_margin_m),
            ("zone_margin_m", opts.zone_margin_m),
            ("zone_max_distance_m", opts.zone_max_distance_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} = {v} must be a non-negative number"));
            }
        }
        if let Some(r) = opts
            .marker_radius_m
            .filter(|r| !(r.is_finite() && *r > 0.0))
        {
            return bad(format!("marker radius {r} m must be a positive number"));
        }
        let mut skipped = Vec::new();

        // The map.
        let (cloud, voxel_m, source_points) = match input.cloud {
            None => (PointCloud::default(), None, 0),
            Some(c) => {
                let finite: Vec<usize> = (0..c.len())
                    .filter(|&i| c.points[i].iter().all(|v| v.is_finite()))
                    .collect();
                let dropped = c.len() - finite.len();
                let c = if dropped > 0 {
                    skipped.push(Skipped {
                        what: format!("{dropped} map points"),
                        reason: "non-finite coordinates".into(),
                    });
                    PointCloud {
                        points: finite.iter().map(|&i| c.points[i]).collect(),
                        colours: c
                            .colours
                            .as_ref()
                            .map(|col| finite.iter().map(|&i| col[i]).collect()),
                    }
                } else {
                    c.clone()
                };
                let (c, v0) = match opts.voxel_m {
                    Some(v) => (c.voxel_downsample(v), Some(v)),
                    None => (c, None),
                };
                let (c, v1) = c.downsample_to(opts.max_points);
                (c, v1.or(v0), finite.len())
            }
        };
        let map_box = cloud_bbox(&cloud);

        // The trajectory, decimated.
        let trajectory: Vec<Vector3<f64>> = input
            .trajectory
            .map(|t| {
                let n = t.len();
                let step = n.div_ceil(opts.trajectory_max_points.max(2)).max(1);
                let mut v: Vec<Vector3<f64>> = t
                    .poses()
                    .iter()
                    .step_by(step)
                    .map(|p| p.translation.vector)
                    .collect();
                if let Some(last) = t.poses().last()
                    && (n - 1) % step != 0
                {
                    v.push(last.translation.vector);
                }
                v
            })
            .unwrap_or_default();

        // Tags.
        let truth: HashMap<String, Vector3<f64>> = input
            .truth
            .iter()
            .map(|t| (t.epc.to_string(), t.position))
            .collect();
        let rule = ZoneRule {
            margin_m: opts.zone_margin_m,
            max_distance_m: opts.zone_max_distance_m,
        };
        let mut seen = HashSet::new();
        let mut tags = Vec::new();
        let mut inventory = Vec::with_capacity(input.tags.len());
        for t in input.tags {
            let epc = t.epc.to_string();
            let mut item = InventoryItem {
                epc: t.epc.clone(),
                zone: None,
                zone_kind: String::new(),
                confidence: None,
                distance_to_zone_m: None,
                position: t.position,
                sigma: t.sigma,
                n_reads: t.n_reads,
                method: t.method.clone(),
                in_twin: false,
                note: t.note(),
            };
            if !seen.insert(epc.clone()) {
                skipped.push(Skipped {
                    what: format!("tag {epc}"),
                    reason: "listed again in tags.csv; the first row is used".into(),
                });
                continue;
            }
            let Some(p) = t.position else {
                let why = t.note().unwrap_or_else(|| "no position".into());
                skipped.push(Skipped {
                    what: format!("tag {epc}"),
                    reason: format!("not localized: {why}"),
                });
                inventory.push(item);
                continue;
            };
            if let Some(b) = &map_box {
                let d = outside_by(b, &p);
                if d > opts.outside_margin_m {
                    let why = format!(
                        "outside the map: {d:.2} m beyond its bounds (more than the {} m margin)",
                        opts.outside_margin_m
                    );
                    skipped.push(Skipped {
                        what: format!("tag {epc}"),
                        reason: why.clone(),
                    });
                    item.note = Some(match &t.note() {
                        Some(n) => format!("{why}; {n}"),
                        None => why,
                    });
                    inventory.push(item);
                    continue;
                }
            }
            let a = inventory::assign(input.zones, &p, t.sigma.as_ref(), &rule);
            if let Some(a) = &a {
                let z = &input.zones[a.zone];
                item.zone = Some(z.name.clone());
                item.zone_kind = z.kind.clone();
                item.confidence = Some(a.confidence);
                item.distance_to_zone_m = Some(a.distance_m);
            }
            item.in_twin = true;
            inventory.push(item);
            tags.push(PlacedTag {
                truth: truth.get(&epc).copied(),
                epc,
                position: p,
                sigma: t.sigma.unwrap_or_else(Vector3::zeros),
                n_reads: t.n_reads,
                method: t.method.clone(),
                zone: a.as_ref().map(|a| a.zone),
                confidence: a.map(|a| a.confidence),
                note: t.note(),
            });
        }

        let bounds = union(
            union(map_box, bbox(tags.iter().map(|t| &t.position))),
            bbox(trajectory.iter()),
        )
        .unwrap_or([Vector3::new(-1.0, -1.0, 0.0), Vector3::new(1.0, 1.0, 1.0)]);
        let diag = (bounds[1] - bounds[0]).norm();
        let marker_radius_m = opts
            .marker_radius_m
            .unwrap_or_else(|| (0.004 * diag).clamp(0.01, 0.05));
        let mut s: Vec<f64> = tags.iter().map(|t| t.sigma.norm()).collect();
        s.sort_by(f64::total_cmp);
        let p95 = s
            .get((s.len() * 95 / 100).min(s.len().saturating_sub(1)))
            .copied();
        let sigma_scale_m = p95.unwrap_or(0.0).max(0.01);
        Ok(Twin {
            title: input.title.to_string(),
            cloud,
            voxel_m,
            source_points,
            trajectory,
            tags,
            zones: input.zones.to_vec(),
            skipped,
            inventory,
            bounds,
            marker_radius_m,
            sigma_scale_m,
        })
    }

    /// `twin.glb`.
    pub fn glb(&self) -> Vec<u8> {
        glb::write_glb(self)
    }

    /// `index.html`: the viewer with the twin inlined.
    pub fn html(&self) -> String {
        html::write_html(self)
    }

    /// One paragraph on what the twin holds and what it left out (the first
    /// ten skipped items), ending with where its `index.html` is in the
    /// folder `out`; no newline at the end.
    pub fn summary(&self, out: &std::path::Path) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let kept = match self.voxel_m {
            Some(v) => format!(
                "{} of {} map points (voxel {:.1} cm)",
                self.cloud.len(),
                self.source_points,
                100.0 * v
            ),
            None => format!("{} map points", self.cloud.len()),
        };
        let zoned = self.inventory.iter().filter(|i| i.zone.is_some()).count();
        let _ = writeln!(
            s,
            "twin: {kept}, {} tags shown, {} skipped items, {} zones ({zoned} of {} tags filed under one)",
            self.tags.len(),
            self.skipped.len(),
            self.zones.len(),
            self.inventory.len(),
        );
        for k in &self.skipped[..self.skipped.len().min(10)] {
            let _ = writeln!(s, "  skipped {}: {}", k.what, k.reason);
        }
        if self.skipped.len() > 10 {
            let _ = writeln!(
                s,
                "  ... and {} more (all listed in index.html and inventory.csv)",
                self.skipped.len() - 10
            );
        }
        let _ = write!(
            s,
            "open {} in a browser (works offline)",
            out.join("index.html").display()
        );
        s
    }
}

#[cfg(test)]
mod tests;
