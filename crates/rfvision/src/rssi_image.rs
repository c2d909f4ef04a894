//! RSSI images (section III of Deyle et al.): the RSSI of one tag over an
//! (azimuth, elevation) grid of antenna bearings in the device frame `D`,
//! smoothed with a Gaussian (about 7 degrees in the paper) and scaled to
//! `[0, 1]`.
//!
//! A read's bearing is the boresight of its antenna at the read's pan and
//! tilt, `R_DA(pan, tilt) · z` ([`tagtwin_core::Antenna::device_from_antenna_at`]), so
//! antennas with different rest poses land in one bearing frame. With the
//! usual rest pose (boresight along +x of `D`) azimuth = pan and elevation
//! = tilt.
//!
//! **Missing bearings.** A cell of the grid is in one of three states:
//! - *read*: the tag has reads there; the cell holds their mean (or max,
//!   [`Aggregate`]) RSSI in dBm;
//! - *not heard*: the scan looked there ([`Coverage`]: by default every
//!   combination of the pans and tilts read, a raster) but this tag did
//!   not answer: its RSSI was below the reader's sensitivity, so by
//!   default the cell is filled with a floor ([`NoRead`]);
//! - *not scanned*: unknown, and excluded.
//!
//! Smoothing is normalized convolution ([`crate::smooth`]): unknown cells
//! carry no weight, so they neither darken nor brighten the image, and a
//! flat image stays flat. The scaling to `[0, 1]` is min-max over the
//! smoothed cells; a flat image (no contrast) scales to 0 everywhere and
//! says so ([`RssiImage::flat`]).

use std::collections::{BTreeMap, HashSet};

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tagtwin_core::{Device, Epc, ReadLog};

use crate::VisionError;
use crate::angles::{bearing_of, boresight_in_device, distinct_sorted, unwrap_centre, wrap_near};
use crate::smooth::normalized_convolution;

/// Most cells an image may have (a 1-degree grid over the full sphere is
/// 65 k cells).
pub const MAX_CELLS: usize = 4_000_000;

/// How the reads in one cell become its value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Aggregate {
    /// Mean of the reads' RSSI, dBm.
    #[default]
    Mean,
    /// Strongest read, dBm.
    Max,
}

/// What a scanned cell in which the tag was not heard holds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum NoRead {
    /// The reader's sensitivity floor, dBm (e.g. -84 for an Impinj R420).
    FloorDbm(f64),
    /// `margin_db` below the weakest read of any tag in the scan: an
    /// estimate of the sensitivity floor from the data.
    BelowWeakest {
        /// dB below the weakest read.
        margin_db: f64,
    },
    /// Unknown, like a bearing that was not scanned.
    Unknown,
}

impl Default for NoRead {
    fn default() -> Self {
        NoRead::BelowWeakest { margin_db: 3.0 }
    }
}

/// Which bearings count as scanned.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum Coverage {
    /// A raster: per port, every combination of the distinct pans and the
    /// distinct tilts of its reads (values closer than a quarter grid step
    /// merge), plus the cells of the reads. Right for raster and sweep
    /// scans, also of a single tag; too generous for spiral or random
    /// patterns (their bounding box counts as scanned).
    #[default]
    Raster,
    /// Cells in which some tag was read by a selected port.
    FromReads,
    /// Every cell of the grid.
    AllCells,
    /// Those poses `(port, pan_rad, tilt_rad)`, plus the cells of the reads.
    Poses(Vec<(u32, f64, f64)>),
}

/// The bearing extent of a grid, radians, cell centres at the ends.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Extent {
    /// Smallest azimuth.
    pub az_min_rad: f64,
    /// Largest azimuth (may exceed pi: the grid does not wrap).
    pub az_max_rad: f64,
    /// Smallest elevation.
    pub el_min_rad: f64,
    /// Largest elevation.
    pub el_max_rad: f64,
}

/// How to build RSSI images.
#[derive(Clone, Debug, PartialEq)]
pub struct RssiImageOptions {
    /// Grid step in azimuth and elevation, radians (default 1 degree).
    pub step_rad: f64,
    /// Grid extent; `None`: the scanned range (all selected reads).
    pub extent: Option<Extent>,
    /// Antenna ports to use; `None`: all ports of the device.
    pub ports: Option<Vec<u32>>,
    /// Mean or max per cell.
    pub aggregate: Aggregate,
    /// Scanned cells without a read of the tag.
    pub no_read: NoRead,
    /// Which cells were scanned.
    pub coverage: Coverage,
    /// Standard deviation of the Gaussian smoothing, radians (the paper:
    /// about 7 degrees); 0 disables smoothing.
    pub smoothing_sigma_rad: f64,
}

impl Default for RssiImageOptions {
    fn default() -> Self {
        RssiImageOptions {
            step_rad: 1f64.to_radians(),
            extent: None,
            ports: None,
            aggregate: Aggregate::Mean,
            no_read: NoRead::default(),
            coverage: Coverage::Raster,
            smoothing_sigma_rad: 7f64.to_radians(),
        }
    }
}

impl RssiImageOptions {
    fn validate(&self) -> Result<(), VisionError> {
        if !(self.step_rad > 0.0 && self.step_rad.is_finite()) {
            return Err(VisionError::BadOption(format!(
                "grid step {} rad must be positive (e.g. 1 degree = 0.01745 rad)",
                self.step_rad
            )));
        }
        if !(self.smoothing_sigma_rad >= 0.0 && self.smoothing_sigma_rad.is_finite()) {
            return Err(VisionError::BadOption(format!(
                "smoothing sigma {} rad must be >= 0",
                self.smoothing_sigma_rad
            )));
        }
        if let Some(e) = &self.extent {
            let ok = [e.az_min_rad, e.az_max_rad, e.el_min_rad, e.el_max_rad]
                .iter()
                .all(|v| v.is_finite())
                && e.az_max_rad >= e.az_min_rad
                && e.el_max_rad >= e.el_min_rad;
            if !ok {
                return Err(VisionError::BadOption(format!(
                    "grid extent {e:?} is not an interval (min <= max, finite)"
                )));
            }
        }
        match self.no_read {
            NoRead::FloorDbm(v) if !v.is_finite() => Err(VisionError::BadOption(
                "the no-read floor must be a finite dBm value".into(),
            )),
            NoRead::BelowWeakest { margin_db } if !margin_db.is_finite() => Err(
                VisionError::BadOption("the no-read margin must be finite".into()),
            ),
            _ => Ok(()),
        }
    }
}

/// A regular (azimuth, elevation) grid of bearings in `D`. Cell `(i, j)`
/// is centred on `(az_min_rad + i·step, el_min_rad + j·step)` and stored at
/// `j · n_az + i`: azimuth fastest, both increasing with the index.
/// Azimuths are compared after moving them by whole turns into
/// `[az_wrap_centre_rad - pi, az_wrap_centre_rad + pi)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BearingGrid {
    /// Azimuth of the first column's centre, radians.
    pub az_min_rad: f64,
    /// Elevation of the first row's centre, radians.
    pub el_min_rad: f64,
    /// Cell size in both angles, radians.
    pub step_rad: f64,
    /// Columns (azimuths).
    pub n_az: usize,
    /// Rows (elevations).
    pub n_el: usize,
    /// Centre of the azimuth unwrapping, radians.
    pub az_wrap_centre_rad: f64,
}

impl BearingGrid {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.n_az * self.n_el
    }

    /// Whether the grid has no cell.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Azimuth of column `i`'s centre, radians.
    pub fn az_rad(&self, i: usize) -> f64 {
        self.az_min_rad + i as f64 * self.step_rad
    }

    /// Elevation of row `j`'s centre, radians.
    pub fn el_rad(&self, j: usize) -> f64 {
        self.el_min_rad + j as f64 * self.step_rad
    }

    /// The fractional cell coordinates `(column, row)` of a bearing, or
    /// `None` outside the grid (more than half a cell beyond the end
    /// centres). A grid with one row ignores the elevation (a pan-only
    /// scan is constant in elevation), one column the azimuth.
    pub fn locate(&self, az_rad: f64, el_rad: f64) -> Option<(f64, f64)> {
        if self.is_empty() || !az_rad.is_finite() || !el_rad.is_finite() {
            return None;
        }
        let fx = if self.n_az == 1 {
            0.0
        } else {
            (wrap_near(az_rad, self.az_wrap_centre_rad) - self.az_min_rad) / self.step_rad
        };
        let fy = if self.n_el == 1 {
            0.0
        } else {
            (el_rad - self.el_min_rad) / self.step_rad
        };
        let inside = |f: f64, n: usize| f >= -0.5 && f <= n as f64 - 0.5;
        (inside(fx, self.n_az) && inside(fy, self.n_el)).then_some((fx, fy))
    }

    /// The cell index holding a bearing, or `None` outside.
    pub fn cell(&self, az_rad: f64, el_rad: f64) -> Option<usize> {
        let (fx, fy) = self.locate(az_rad, el_rad)?;
        let i = (fx.round().max(0.0) as usize).min(self.n_az - 1);
        let j = (fy.round().max(0.0) as usize).min(self.n_el - 1);
        Some(j * self.n_az + i)
    }

    /// Bilinear interpolation of `values` (one per cell) at a bearing;
    /// unknown (NaN) corners are left out and the rest reweighted. `None`
    /// outside the grid or where all four corners are unknown.
    pub fn sample(&self, values: &[f64], az_rad: f64, el_rad: f64) -> Option<f64> {
        if values.len() != self.len() {
            return None;
        }
        let (fx, fy) = self.locate(az_rad, el_rad)?;
        let clampf = |f: f64, n: usize| f.clamp(0.0, (n - 1) as f64);
        let (fx, fy) = (clampf(fx, self.n_az), clampf(fy, self.n_el));
        let (i0, j0) = (fx.floor() as usize, fy.floor() as usize);
        let (i1, j1) = ((i0 + 1).min(self.n_az - 1), (j0 + 1).min(self.n_el - 1));
        let (tx, ty) = (fx - i0 as f64, fy - j0 as f64);
        let corners = [
            (i0, j0, (1.0 - tx) * (1.0 - ty)),
            (i1, j0, tx * (1.0 - ty)),
            (i0, j1, (1.0 - tx) * ty),
            (i1, j1, tx * ty),
        ];
        let (mut s, mut w) = (0.0, 0.0);
        for (i, j, wt) in corners {
            let v = values[j * self.n_az + i];
            if v.is_finite() && wt > 0.0 {
                s += wt * v;
                w += wt;
            }
        }
        (w > 0.0).then(|| s / w)
    }

    fn covering(extent: &Extent, step: f64, wrap_centre: f64) -> Result<BearingGrid, VisionError> {
        let count = |lo: f64, hi: f64| ((hi - lo) / step).round() as usize + 1;
        let n_az = count(extent.az_min_rad, extent.az_max_rad);
        let n_el = count(extent.el_min_rad, extent.el_max_rad);
        if n_az.saturating_mul(n_el) > MAX_CELLS {
            return Err(VisionError::BadOption(format!(
                "the grid would have {n_az} x {n_el} cells (more than {MAX_CELLS}); use a larger step or a smaller extent"
            )));
        }
        Ok(BearingGrid {
            az_min_rad: extent.az_min_rad,
            el_min_rad: extent.el_min_rad,
            step_rad: step,
            n_az,
            n_el,
            az_wrap_centre_rad: wrap_centre,
        })
    }
}

/// Reads left out of the images, by reason.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkipCounts {
    /// Neither `pan_rad` nor `tilt_rad`.
    pub no_pan_tilt: usize,
    /// From a port not selected.
    pub other_port: usize,
    /// From a port the device does not list.
    pub unknown_port: usize,
    /// Boresight along the pan axis: azimuth undefined.
    pub undefined_azimuth: usize,
    /// Outside a given extent.
    pub outside_extent: usize,
    /// No `rssi_dbm` (they still mark their cell as scanned).
    pub no_rssi: usize,
}

/// The RSSI image of one tag.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RssiImage {
    /// The tag.
    pub epc: Epc,
    /// The bearing grid (shared by all images of a scan).
    pub grid: BearingGrid,
    /// Where the bearings start in `D`: the mean phase centre of the
    /// antennas whose reads made the image, metres (the pan/tilt centre,
    /// for registration with a camera).
    pub origin_in_device: [f64; 3],
    /// Reads of the tag with RSSI in the image.
    pub n_reads: usize,
    /// Reads with RSSI per cell.
    pub counts: Vec<u32>,
    /// Mean (or max) RSSI of the reads per cell, dBm; NaN without reads.
    pub raw_dbm: Vec<f64>,
    /// What was smoothed: `raw_dbm`, the no-read floor in scanned cells
    /// without reads, NaN where unknown.
    pub input_dbm: Vec<f64>,
    /// After the Gaussian normalized convolution, dBm; NaN far from any
    /// known cell.
    pub smoothed_dbm: Vec<f64>,
    /// `smoothed_dbm` scaled to `[0, 1]` (min-max); 0 everywhere when the
    /// image is flat; NaN where unknown.
    pub normalized: Vec<f64>,
    /// Smallest smoothed value, dBm (maps to 0).
    pub min_dbm: f64,
    /// Largest smoothed value, dBm (maps to 1).
    pub max_dbm: f64,
    /// No contrast (max - min below 1e-9 dB): the normalized image is all 0.
    pub flat: bool,
}

impl RssiImage {
    /// The normalized image at a bearing, bilinear ([`BearingGrid::sample`]).
    pub fn sample(&self, az_rad: f64, el_rad: f64) -> Option<f64> {
        self.grid.sample(&self.normalized, az_rad, el_rad)
    }

    /// The brightest cell of the smoothed image: `(az_rad, el_rad, dBm)`
    /// (the first in storage order on ties); `None` when all unknown.
    pub fn peak(&self) -> Option<(f64, f64, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (k, v) in self.smoothed_dbm.iter().enumerate() {
            if v.is_finite() && best.is_none_or(|(_, b)| *v > b) {
                best = Some((k, *v));
            }
        }
        best.map(|(k, v)| {
            (
                self.grid.az_rad(k % self.grid.n_az),
                self.grid.el_rad(k / self.grid.n_az),
                v,
            )
        })
    }
}

/// RSSI images of every tag in a scan.
#[derive(Clone, Debug, PartialEq)]
pub struct RssiImageSet {
    /// The grid all images share.
    pub grid: BearingGrid,
    /// Cells the scan looked at ([`Coverage`]).
    pub scanned: Vec<bool>,
    /// The no-read floor used, dBm (`None` with [`NoRead::Unknown`]).
    pub floor_dbm: Option<f64>,
    /// One image per tag with at least one read with RSSI in the grid, in
    /// the log's EPC order.
    pub images: Vec<RssiImage>,
    /// Reads left out, by reason.
    pub skipped: SkipCounts,
}

impl RssiImageSet {
    /// The image of `epc`, if the scan has one.
    pub fn get(&self, epc: &Epc) -> Option<&RssiImage> {
        self.images.iter().find(|i| &i.epc == epc)
    }
}

/// A read of a tag in a cell: `(cell, rssi_dbm, antenna origin in D)`.
type CellRead = (usize, Option<f64>, Vector3<f64>);

/// A read placed on the bearing sphere.
struct Sample {
    tag: usize,
    az: f64,
    el: f64,
    rssi: Option<f64>,
    origin: Vector3<f64>,
}

/// The RSSI images of all tags in `log` (in parallel over tags).
///
/// Reads need `pan_rad` or `tilt_rad` (a missing one is 0) and an antenna
/// port the device lists; the others are counted in
/// [`RssiImageSet::skipped`]. Errors: no read with pan/tilt
/// ([`VisionError::NoPanTilt`]), none usable, a selected port the device
/// does not have, bad options.
pub fn rssi_images(
    log: &ReadLog,
    device: &Device,
    opts: &RssiImageOptions,
) -> Result<RssiImageSet, VisionError> {
    build(log, device, opts, None)
}

/// The RSSI image of one tag ([`rssi_images`] restricted to `epc`; the
/// grid and the floor still come from the whole scan).
pub fn rssi_image(
    log: &ReadLog,
    device: &Device,
    epc: &Epc,
    opts: &RssiImageOptions,
) -> Result<RssiImage, VisionError> {
    let id = log
        .id_of(epc)
        .ok_or_else(|| VisionError::EpcNotInScan(epc.clone()))?;
    let mut set = build(log, device, opts, Some(id.0 as usize))?;
    set.images
        .pop()
        .ok_or_else(|| VisionError::NoScanReads(epc.clone()))
}

fn build(
    log: &ReadLog,
    device: &Device,
    opts: &RssiImageOptions,
    only: Option<usize>,
) -> Result<RssiImageSet, VisionError> {
    opts.validate()?;
    if let Some(ports) = &opts.ports {
        for p in ports {
            if device.antenna(*p).is_none() {
                return Err(VisionError::UnknownPort(*p));
            }
        }
    }
    let selected = |port: u32| opts.ports.as_ref().is_none_or(|p| p.contains(&port));

    let mut skipped = SkipCounts::default();
    let mut samples = Vec::new();
    // Pans and tilts read per port (for Coverage::Raster).
    let mut joint: BTreeMap<u32, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for r in &log.reads {
        if r.pan_rad.is_none() && r.tilt_rad.is_none() {
            skipped.no_pan_tilt += 1;
            continue;
        }
        if !selected(r.antenna) {
            skipped.other_port += 1;
            continue;
        }
        let Some(ant) = device.antenna(r.antenna) else {
            skipped.unknown_port += 1;
            continue;
        };
        let (pan, tilt) = (r.pan_rad.unwrap_or(0.0), r.tilt_rad.unwrap_or(0.0));
        let Some((az, el)) = bearing_of(&boresight_in_device(ant, pan, tilt)) else {
            skipped.undefined_azimuth += 1;
            continue;
        };
        let j = joint.entry(r.antenna).or_default();
        j.0.push(pan);
        j.1.push(tilt);
        samples.push(Sample {
            tag: r.tag.0 as usize,
            az,
            el,
            rssi: r.rssi_dbm.filter(|v| v.is_finite()),
            origin: ant.device_from_antenna.translation.vector,
        });
    }
    if samples.is_empty() {
        if skipped.no_pan_tilt == log.reads.len() {
            return Err(VisionError::NoPanTilt);
        }
        return Err(VisionError::NoUsableReads(format!("{skipped:?}")));
    }

    // Extra scanned poses (Coverage::Poses, Coverage::Raster) on the sphere.
    let mut extra = Vec::new();
    match &opts.coverage {
        Coverage::Poses(poses) => {
            for (port, pan, tilt) in poses {
                let ant = device
                    .antenna(*port)
                    .ok_or(VisionError::UnknownPort(*port))?;
                if let Some(b) = bearing_of(&boresight_in_device(ant, *pan, *tilt)) {
                    extra.push(b);
                }
            }
        }
        Coverage::Raster => {
            let tol = opts.step_rad / 4.0;
            for (port, (pans, tilts)) in &joint {
                let (pans, tilts) = (distinct_sorted(pans, tol), distinct_sorted(tilts, tol));
                if pans.len().saturating_mul(tilts.len()) > 4 * MAX_CELLS {
                    return Err(VisionError::BadOption(format!(
                        "port {port}: {} pans x {} tilts is not a raster; use Coverage::FromReads",
                        pans.len(),
                        tilts.len()
                    )));
                }
                let Some(ant) = device.antenna(*port) else {
                    continue;
                };
                for t in &tilts {
                    for p in &pans {
                        if let Some(b) = bearing_of(&boresight_in_device(ant, *p, *t)) {
                            extra.push(b);
                        }
                    }
                }
            }
        }
        Coverage::FromReads | Coverage::AllCells => {}
    }

    let grid = match &opts.extent {
        Some(e) => {
            let centre = (e.az_min_rad + e.az_max_rad) / 2.0;
            BearingGrid::covering(e, opts.step_rad, centre)?
        }
        None => {
            let azs: Vec<f64> = samples.iter().map(|s| s.az).collect();
            let centre = unwrap_centre(&azs);
            let mut e = Extent {
                az_min_rad: f64::INFINITY,
                az_max_rad: f64::NEG_INFINITY,
                el_min_rad: f64::INFINITY,
                el_max_rad: f64::NEG_INFINITY,
            };
            for s in &samples {
                let a = wrap_near(s.az, centre);
                e.az_min_rad = e.az_min_rad.min(a);
                e.az_max_rad = e.az_max_rad.max(a);
                e.el_min_rad = e.el_min_rad.min(s.el);
                e.el_max_rad = e.el_max_rad.max(s.el);
            }
            BearingGrid::covering(&e, opts.step_rad, centre)?
        }
    };

    // Place every sample in a cell; drop those outside a given extent.
    let mut cells: Vec<(usize, usize, Option<f64>, Vector3<f64>)> =
        Vec::with_capacity(samples.len());
    for s in &samples {
        match grid.cell(s.az, s.el) {
            Some(c) => {
                if s.rssi.is_none() {
                    skipped.no_rssi += 1;
                }
                cells.push((s.tag, c, s.rssi, s.origin));
            }
            None => skipped.outside_extent += 1,
        }
    }
    if cells.is_empty() {
        return Err(VisionError::NoUsableReads(format!(
            "no read falls inside the grid extent ({skipped:?})"
        )));
    }

    let mut scanned = vec![matches!(opts.coverage, Coverage::AllCells); grid.len()];
    for (_, c, _, _) in &cells {
        scanned[*c] = true;
    }
    for (az, el) in extra {
        if let Some(c) = grid.cell(az, el) {
            scanned[c] = true;
        }
    }

    let weakest = cells
        .iter()
        .filter_map(|c| c.2)
        .fold(f64::INFINITY, f64::min);
    let floor_dbm = match opts.no_read {
        NoRead::FloorDbm(v) => Some(v),
        NoRead::BelowWeakest { margin_db } => weakest.is_finite().then_some(weakest - margin_db),
        NoRead::Unknown => None,
    };

    // Group cells by tag (in the log's EPC order).
    let mut by_tag: Vec<Vec<CellRead>> = vec![Vec::new(); log.epcs.len()];
    for (tag, c, rssi, origin) in cells {
        if only.is_none_or(|o| o == tag) && tag < by_tag.len() {
            by_tag[tag].push((c, rssi, origin));
        }
    }
    let sigma_cells = opts.smoothing_sigma_rad / opts.step_rad;
    let images: Vec<RssiImage> = by_tag
        .par_iter()
        .enumerate()
        .filter(|(_, v)| v.iter().any(|(_, r, _)| r.is_some()))
        .map(|(tag, v)| {
            tag_image(
                log.epcs[tag].clone(),
                &grid,
                &scanned,
                v,
                opts.aggregate,
                floor_dbm,
                sigma_cells,
            )
        })
        .collect();
    Ok(RssiImageSet {
        grid,
        scanned,
        floor_dbm,
        images,
        skipped,
    })
}

fn tag_image(
    epc: Epc,
    grid: &BearingGrid,
    scanned: &[bool],
    reads: &[CellRead],
    aggregate: Aggregate,
    floor_dbm: Option<f64>,
    sigma_cells: f64,
) -> RssiImage {
    let n = grid.len();
    let mut counts = vec![0u32; n];
    let mut acc = vec![0.0f64; n];
    let mut heard_without_rssi: HashSet<usize> = HashSet::new();
    let mut origin = Vector3::zeros();
    let mut n_reads = 0usize;
    for (c, rssi, o) in reads {
        match rssi {
            Some(v) => {
                acc[*c] = match (aggregate, counts[*c]) {
                    (_, 0) => *v,
                    (Aggregate::Mean, _) => acc[*c] + v,
                    (Aggregate::Max, _) => acc[*c].max(*v),
                };
                counts[*c] += 1;
                origin += o;
                n_reads += 1;
            }
            None => {
                heard_without_rssi.insert(*c);
            }
        }
    }
    origin /= n_reads.max(1) as f64;
    let raw_dbm: Vec<f64> = (0..n)
        .map(|c| match (counts[c], aggregate) {
            (0, _) => f64::NAN,
            (k, Aggregate::Mean) => acc[c] / f64::from(k),
            (_, Aggregate::Max) => acc[c],
        })
        .collect();
    let input_dbm: Vec<f64> = (0..n)
        .map(|c| {
            if counts[c] > 0 {
                raw_dbm[c]
            } else if scanned[c] && !heard_without_rssi.contains(&c) {
                floor_dbm.unwrap_or(f64::NAN)
            } else {
                f64::NAN
            }
        })
        .collect();
    let weights: Vec<f64> = input_dbm
        .iter()
        .map(|v| if v.is_finite() { 1.0 } else { 0.0 })
        .collect();
    let smoothed_dbm = normalized_convolution(
        &input_dbm,
        &weights,
        grid.n_az,
        grid.n_el,
        sigma_cells,
        sigma_cells,
    );
    let (min_dbm, max_dbm) = smoothed_dbm
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    let span = max_dbm - min_dbm;
    let flat = span.is_nan() || span <= 1e-9;
    let normalized = smoothed_dbm
        .iter()
        .map(|v| {
            if !v.is_finite() {
                f64::NAN
            } else if flat {
                0.0
            } else {
                ((v - min_dbm) / span).clamp(0.0, 1.0)
            }
        })
        .collect();
    RssiImage {
        epc,
        grid: grid.clone(),
        origin_in_device: [origin.x, origin.y, origin.z],
        n_reads,
        counts,
        raw_dbm,
        input_dbm,
        smoothed_dbm,
        normalized,
        min_dbm,
        max_dbm,
        flat,
    }
}
