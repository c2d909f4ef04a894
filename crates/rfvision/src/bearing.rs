//! Bearing estimation (section V-A of Deyle et al.): per antenna, fit eq. 6
//! (`alpha · exp(-(x - mu)² / sigma) + beta`, [`crate::fit`]) to RSSI
//! against pan angle by Levenberg-Marquardt, turn each antenna's `mu` into
//! a bearing in `D`, and combine the antennas.
//!
//! - **Tilt.** A scan with several tilt rows (tilts equal within
//!   [`BearingOptions::tilt_tolerance_rad`]) is fitted at the row with the
//!   strongest response: the highest peak of the row's smoothed RSSI among
//!   rows with enough distinct pans. Scans without rows (tilt varying
//!   continuously) are fitted with all reads together (marginalised over
//!   tilt). The elevation comes from the same eq. 6 fitted to the row
//!   peaks against tilt when there are at least 5 rows, else from the best
//!   row's tilt; a scan with one tilt has no elevation.
//! - **To `D`.** The bearing is the boresight's azimuth (and elevation) at
//!   the fitted pan and tilt, `R_DA(pan, tilt) · z`: antennas with
//!   different rest poses give bearings in one frame; the standard errors
//!   go through the derivative of that map.
//! - **Trust.** An antenna's fit is trusted unless: no reads; fewer than
//!   [`BearingOptions::min_distinct_bearings`] distinct pans; flat (the
//!   curve does not explain significantly more than a constant, or rises
//!   less than the residual noise: [`BearingOptions::significance`]); the
//!   peak within the edge margin of, or beyond, the scanned
//!   pans (no edge on a full turn); the bearing's standard error above
//!   [`BearingOptions::max_sigma_rad`].
//! - **Combining.** Antennas at different places (e.g. on a robot's two
//!   shoulders) see a near tag at different bearings; their rays are
//!   intersected in the horizontal plane (weighted least squares) and the
//!   bearing of that point from `D`'s origin is the result, when the rays
//!   meet in front of every antenna within 30 m. Otherwise (one antenna,
//!   antennas at one place, far field) the trusted antennas' azimuths are
//!   averaged with inverse-variance weights; they must agree pairwise within
//!   `max(agree_tolerance_rad, agree_sigmas · sqrt(s_i² + s_j²))`, else no
//!   bearing ("antennas disagree"). The combined sigma is inflated by the
//!   Birge ratio `sqrt(chi² / (k - 1))` when that exceeds 1. Antennas that
//!   are not trusted add a caveat to the note.

use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::TAU;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tagtwin_core::{Antenna, Device, Epc, ReadLog};

use crate::VisionError;
use crate::angles::{
    bearing_of, boresight_in_device, distinct_sorted, largest_gap, median_spacing, unwrap_centre,
    wrap_near,
};
use crate::fit::{FitOptions, GaussianFit, chi2_quantile_wh, fit_gaussian_auto, merge_equal};
use crate::smooth::smooth_scattered;

/// How to estimate bearings.
#[derive(Clone, Debug, PartialEq)]
pub struct BearingOptions {
    /// Antenna ports to use; `None`: every port of the device that read a
    /// tag with pan/tilt.
    pub ports: Option<Vec<u32>>,
    /// Fewest distinct pan angles for a fit (eq. 6 has 4 parameters).
    pub min_distinct_bearings: usize,
    /// Tilts closer than this form one row, radians.
    pub tilt_tolerance_rad: f64,
    /// The least-squares fit.
    pub fit: FitOptions,
    /// Significance of the peak, in standard deviations: the fit must
    /// improve on a constant by the chi² (3 degrees of freedom) quantile at
    /// this one-sided normal tail (3: about 15.9 residual variances), and
    /// rise above the residual noise.
    pub significance: f64,
    /// A peak closer than this to either end of the scanned pans is at the
    /// edge, radians (at least the pan step is used).
    pub edge_margin_rad: f64,
    /// Largest trusted standard error of a bearing, radians.
    pub max_sigma_rad: f64,
    /// Antennas within this of each other always agree, radians.
    pub agree_tolerance_rad: f64,
    /// ... and within this many combined standard errors.
    pub agree_sigmas: f64,
}

impl Default for BearingOptions {
    fn default() -> Self {
        BearingOptions {
            ports: None,
            min_distinct_bearings: 5,
            tilt_tolerance_rad: 0.25f64.to_radians(),
            fit: FitOptions::default(),
            significance: 3.0,
            edge_margin_rad: 2f64.to_radians(),
            max_sigma_rad: 10f64.to_radians(),
            agree_tolerance_rad: 5f64.to_radians(),
            agree_sigmas: 3.0,
        }
    }
}

/// Whether a bearing is trustworthy, and why not.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum BearingStatus {
    /// A trustworthy bearing.
    Trusted,
    /// No read with pan/tilt and RSSI.
    NoReads,
    /// Too few distinct pan angles for the 4-parameter fit.
    TooFewBearings {
        /// Distinct pans read.
        distinct: usize,
        /// Needed.
        needed: usize,
    },
    /// The peak is not significant against the noise.
    Flat {
        /// Rise of the fitted curve over the scanned pans, dB.
        contrast_db: f64,
        /// Residual standard deviation, dB.
        noise_db: f64,
        /// Improvement over a constant, in residual variances.
        delta_chi2: f64,
        /// The improvement needed.
        needed_chi2: f64,
    },
    /// The peak lies at (or beyond) an end of the scanned pans.
    PeakAtEdge {
        /// Fitted peak, pan radians.
        mu_rad: f64,
        /// Scanned pans, radians.
        scan_min_rad: f64,
        /// Scanned pans, radians.
        scan_max_rad: f64,
    },
    /// The bearing's standard error is too large.
    TooUncertain {
        /// Standard error, radians.
        sigma_rad: f64,
        /// Limit, radians.
        max_rad: f64,
    },
    /// Trusted antennas give different bearings.
    AntennasDisagree {
        /// `(port, azimuth_rad, sigma_rad)` of each trusted antenna.
        bearings: Vec<(u32, f64, f64)>,
    },
    /// The least-squares fit failed.
    FitFailed(String),
}

impl BearingStatus {
    /// Whether this is [`BearingStatus::Trusted`].
    pub fn is_trusted(&self) -> bool {
        matches!(self, BearingStatus::Trusted)
    }

    /// A sentence for bearings.csv's `note` (`None` when trusted).
    pub fn note(&self) -> Option<String> {
        let deg = f64::to_degrees;
        Some(match self {
            BearingStatus::Trusted => return None,
            BearingStatus::NoReads => "no reads with pan/tilt and RSSI".into(),
            BearingStatus::TooFewBearings { distinct, needed } => format!(
                "too few distinct bearings: {distinct} (need {needed}); scan a wider pan range or finer steps"
            ),
            BearingStatus::Flat {
                contrast_db,
                noise_db,
                delta_chi2,
                needed_chi2,
            } => format!(
                "flat response: the fitted peak rises {contrast_db:.2} dB over the scan (noise {noise_db:.2} dB) and explains {delta_chi2:.1} noise variances over a constant (need {needed_chi2:.1} and a rise above the noise)"
            ),
            BearingStatus::PeakAtEdge {
                mu_rad,
                scan_min_rad,
                scan_max_rad,
            } => format!(
                "peak at the scan edge: {:.1} deg (scanned {:.1}..{:.1} deg); the tag may be outside the scan",
                deg(*mu_rad),
                deg(*scan_min_rad),
                deg(*scan_max_rad)
            ),
            BearingStatus::TooUncertain { sigma_rad, max_rad } => format!(
                "bearing too uncertain: sigma {:.1} deg > {:.1} deg",
                deg(*sigma_rad),
                deg(*max_rad)
            ),
            BearingStatus::AntennasDisagree { bearings } => {
                let list: Vec<String> = bearings
                    .iter()
                    .map(|(p, a, s)| format!("port {p} at {:.1} +- {:.1} deg", deg(*a), deg(*s)))
                    .collect();
                format!("antennas disagree: {}", list.join(", "))
            }
            BearingStatus::FitFailed(why) => format!("fit failed: {why}"),
        })
    }
}

/// One antenna's fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AntennaBearing {
    /// Antenna port.
    pub port: u32,
    /// Reads of the tag on this port (pan/tilt and RSSI).
    pub n_reads: usize,
    /// Distinct pans in the fitted data.
    pub distinct_bearings: usize,
    /// The tilt row fitted, radians; `None` when all tilts were fitted
    /// together (no rows) or there was nothing to fit.
    pub tilt_rad: Option<f64>,
    /// Scanned pans of this port (all tags), unwrapped, radians.
    pub scan_pan_rad: Option<(f64, f64)>,
    /// The eq. 6 fit against pan (`mu` in the unwrapped pan).
    pub fit: Option<GaussianFit>,
    /// Bearing in `D`, radians, in `[-pi, pi)`.
    pub azimuth_rad: Option<f64>,
    /// Its standard error, radians.
    pub azimuth_sigma_rad: Option<f64>,
    /// Elevation in `D`, radians (`None` without tilt rows).
    pub elevation_rad: Option<f64>,
    /// Its standard error, radians.
    pub elevation_sigma_rad: Option<f64>,
    /// Trust of this antenna's fit.
    pub status: BearingStatus,
}

/// The bearing to one tag: a bearings.csv row and how it came about.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BearingEstimate {
    /// Tag id.
    pub epc: Epc,
    /// Azimuth in `D`, radians, `[-pi, pi)`; `None` unless trusted.
    pub azimuth_rad: Option<f64>,
    /// Elevation in `D`, radians; `None` when the scan has no tilt rows or
    /// the bearing is not trusted.
    pub elevation_rad: Option<f64>,
    /// One-sigma uncertainty of the azimuth, radians.
    pub sigma_rad: Option<f64>,
    /// One-sigma uncertainty of the elevation, radians.
    pub elevation_sigma_rad: Option<f64>,
    /// Reads used (all antennas).
    pub n_reads: usize,
    /// Why there is no bearing, or a caveat (untrusted antennas).
    pub note: Option<String>,
    /// Trust of the combined bearing.
    pub status: BearingStatus,
    /// Per-antenna fits.
    pub antennas: Vec<AntennaBearing>,
}

/// What the scan (all tags) covered on one port.
struct PortScan {
    port: u32,
    antenna: Antenna,
    centre: f64,
    full_turn: bool,
    /// Distinct unwrapped pans per tilt row key.
    rows: BTreeMap<i64, Vec<f64>>,
    all_pans: Vec<f64>,
}

/// One tilt row of a tag's reads on a port.
struct Row {
    key: i64,
    /// Mean tilt of the row's reads, radians.
    tilt: f64,
    /// Peak of the row's smoothed RSSI against pan, dBm.
    peak_dbm: f64,
    /// Distinct pans.
    distinct: usize,
}

/// One read of a tag on a port.
#[derive(Clone, Copy)]
struct Obs {
    pan: f64,
    tilt: f64,
    rssi: f64,
}

/// Bearings of every tag in `log`, in the log's EPC order (in parallel).
///
/// Errors: no read with pan/tilt, a selected port the device lacks, an
/// antenna whose boresight points along the pan axis.
pub fn estimate_bearings(
    log: &ReadLog,
    device: &Device,
    opts: &BearingOptions,
) -> Result<Vec<BearingEstimate>, VisionError> {
    let (scans, per_tag) = prepare(log, device, opts)?;
    Ok(per_tag
        .par_iter()
        .enumerate()
        .map(|(tag, obs)| estimate_tag(log.epcs[tag].clone(), &scans, obs, opts))
        .collect())
}

/// The bearing of one tag ([`estimate_bearings`] for `epc` only). Errors
/// as there, and [`VisionError::EpcNotInScan`].
pub fn estimate_bearing(
    log: &ReadLog,
    device: &Device,
    epc: &Epc,
    opts: &BearingOptions,
) -> Result<BearingEstimate, VisionError> {
    let id = log
        .id_of(epc)
        .ok_or_else(|| VisionError::EpcNotInScan(epc.clone()))?;
    let (scans, per_tag) = prepare(log, device, opts)?;
    Ok(estimate_tag(
        epc.clone(),
        &scans,
        &per_tag[id.0 as usize],
        opts,
    ))
}

type PerTag = Vec<BTreeMap<u32, Vec<Obs>>>;

fn prepare(
    log: &ReadLog,
    device: &Device,
    opts: &BearingOptions,
) -> Result<(Vec<PortScan>, PerTag), VisionError> {
    let tol_ok = opts.tilt_tolerance_rad > 0.0;
    if !tol_ok || opts.min_distinct_bearings < 4 {
        return Err(VisionError::BadOption(
            "tilt tolerance must be > 0 and min_distinct_bearings >= 4 (eq. 6 has 4 parameters)"
                .into(),
        ));
    }
    if let Some(ports) = &opts.ports {
        for p in ports {
            if device.antenna(*p).is_none() {
                return Err(VisionError::UnknownPort(*p));
            }
        }
    }
    let mut pans: BTreeMap<u32, Vec<(f64, f64)>> = BTreeMap::new();
    let mut per_tag: PerTag = vec![BTreeMap::new(); log.epcs.len()];
    let mut any_pan_tilt = false;
    for r in &log.reads {
        if r.pan_rad.is_none() && r.tilt_rad.is_none() {
            continue;
        }
        any_pan_tilt = true;
        if opts.ports.as_ref().is_some_and(|p| !p.contains(&r.antenna))
            || device.antenna(r.antenna).is_none()
        {
            continue;
        }
        let (pan, tilt) = (r.pan_rad.unwrap_or(0.0), r.tilt_rad.unwrap_or(0.0));
        if !(pan.is_finite() && tilt.is_finite()) {
            continue;
        }
        pans.entry(r.antenna).or_default().push((pan, tilt));
        if let Some(rssi) = r.rssi_dbm.filter(|v| v.is_finite()) {
            per_tag[r.tag.0 as usize]
                .entry(r.antenna)
                .or_default()
                .push(Obs { pan, tilt, rssi });
        }
    }
    if !any_pan_tilt {
        return Err(VisionError::NoPanTilt);
    }
    let mut ports: BTreeSet<u32> = pans.keys().copied().collect();
    if let Some(p) = &opts.ports {
        ports.extend(p.iter().copied());
    }
    let mut scans = Vec::new();
    for port in ports {
        let antenna = device
            .antenna(port)
            .ok_or(VisionError::UnknownPort(port))?
            .clone();
        if bearing_of(&boresight_in_device(&antenna, 0.0, 0.0)).is_none() {
            return Err(VisionError::DegenerateAntenna(port));
        }
        let pt = pans.remove(&port).unwrap_or_default();
        let raw: Vec<f64> = pt.iter().map(|p| p.0).collect();
        let centre = unwrap_centre(&raw);
        let all_pans = distinct_sorted(
            &raw.iter()
                .map(|p| wrap_near(*p, centre))
                .collect::<Vec<_>>(),
            1e-9,
        );
        let step = median_spacing(&all_pans).unwrap_or(TAU);
        let full_turn = largest_gap(&raw) <= 1.5 * step + 1e-9;
        let mut rows: BTreeMap<i64, Vec<f64>> = BTreeMap::new();
        for (p, t) in &pt {
            rows.entry(row_key(*t, opts.tilt_tolerance_rad))
                .or_default()
                .push(wrap_near(*p, centre));
        }
        for v in rows.values_mut() {
            *v = distinct_sorted(v, 1e-9);
        }
        scans.push(PortScan {
            port,
            antenna,
            centre,
            full_turn,
            rows,
            all_pans,
        });
    }
    Ok((scans, per_tag))
}

fn row_key(tilt: f64, tol: f64) -> i64 {
    (tilt / tol).round() as i64
}

fn estimate_tag(
    epc: Epc,
    scans: &[PortScan],
    obs: &BTreeMap<u32, Vec<Obs>>,
    opts: &BearingOptions,
) -> BearingEstimate {
    let antennas: Vec<AntennaBearing> = scans
        .iter()
        .map(|s| fit_port(s, obs.get(&s.port).map(Vec::as_slice).unwrap_or(&[]), opts))
        .collect();
    let n_reads = antennas.iter().map(|a| a.n_reads).sum();
    let trusted: Vec<&AntennaBearing> = antennas.iter().filter(|a| a.status.is_trusted()).collect();
    let caveats: Vec<String> = antennas
        .iter()
        .filter(|a| !a.status.is_trusted())
        .filter_map(|a| a.status.note().map(|n| format!("port {}: {n}", a.port)))
        .collect();

    let mut est = BearingEstimate {
        epc,
        azimuth_rad: None,
        elevation_rad: None,
        sigma_rad: None,
        elevation_sigma_rad: None,
        n_reads,
        note: None,
        status: BearingStatus::NoReads,
        antennas: Vec::new(),
    };
    if trusted.is_empty() {
        // The reason of the antenna with the most reads (the first on ties).
        let worst = antennas
            .iter()
            .fold(None::<&AntennaBearing>, |b, a| match b {
                Some(b) if b.n_reads >= a.n_reads => Some(b),
                _ => Some(a),
            });
        est.status = worst.map_or(BearingStatus::NoReads, |a| a.status.clone());
        est.note = match (antennas.len(), est.status.note()) {
            (0 | 1, n) => n,
            (_, _) => Some(caveats.join("; ")),
        };
        est.antennas = antennas;
        return est;
    }

    // Antennas at different places see a near tag at different bearings
    // (parallax: 0.4 m apart at 1.6 m range is 14 degrees). With two or
    // more, intersect their rays in the horizontal plane and take the
    // bearing of that point from the device origin, when every antenna's
    // bearing agrees with its ray to that point.
    let triangulated = triangulate(scans, &trusted).filter(|t| t.2 <= opts.agree_tolerance_rad);
    let (az_mean, sigma) = match triangulated {
        Some((az, sigma, _)) => (az, sigma),
        None => {
            // One antenna, antennas at one place, or rays that do not meet
            // in front: combine azimuths (unwrapped about the first) by
            // inverse variance, the far-field reading.
            let a0 = trusted[0].azimuth_rad.unwrap_or(0.0);
            let az: Vec<(f64, f64)> = trusted
                .iter()
                .map(|a| {
                    (
                        wrap_near(a.azimuth_rad.unwrap_or(0.0), a0),
                        a.azimuth_sigma_rad.unwrap_or(f64::INFINITY).max(1e-12),
                    )
                })
                .collect();
            for i in 0..az.len() {
                for j in i + 1..az.len() {
                    let d = (az[i].0 - az[j].0).abs();
                    let tol = opts
                        .agree_tolerance_rad
                        .max(opts.agree_sigmas * az[i].1.hypot(az[j].1));
                    if d > tol {
                        est.status = BearingStatus::AntennasDisagree {
                            bearings: trusted
                                .iter()
                                .zip(&az)
                                .map(|(a, (m, s))| (a.port, wrap_near(*m, 0.0), *s))
                                .collect(),
                        };
                        est.note = est.status.note();
                        est.antennas = antennas;
                        return est;
                    }
                }
            }
            inverse_variance(&az)
        }
    };
    est.azimuth_rad = Some(wrap_near(az_mean, 0.0));
    est.sigma_rad = Some(sigma);
    let el: Vec<(f64, f64)> = trusted
        .iter()
        .filter_map(|a| Some((a.elevation_rad?, a.elevation_sigma_rad?.max(1e-12))))
        .collect();
    if !el.is_empty() {
        let (m, s) = inverse_variance(&el);
        est.elevation_rad = Some(m);
        est.elevation_sigma_rad = Some(s);
    }
    est.status = BearingStatus::Trusted;
    est.note = (!caveats.is_empty()).then(|| caveats.join("; "));
    est.antennas = antennas;
    est
}

/// The weighted least-squares intersection, in the horizontal plane of
/// `D`, of the trusted antennas' bearing rays from their pan/tilt centres:
/// `(azimuth of the point from D's origin, its sigma, the largest angle
/// between an antenna's bearing and its ray to the point)`. `None` with
/// fewer than two antennas, centres less than 5 cm apart, nearly parallel
/// rays (the point beyond 30 m: far field) or a point behind an antenna or
/// closer than 0.2 m.
fn triangulate(scans: &[PortScan], trusted: &[&AntennaBearing]) -> Option<(f64, f64, f64)> {
    if trusted.len() < 2 {
        return None;
    }
    let mut rays = Vec::with_capacity(trusted.len());
    for a in trusted {
        let s = scans.iter().find(|s| s.port == a.port)?;
        let o = s.antenna.device_from_antenna.translation.vector;
        let az = a.azimuth_rad?;
        let sig = a.azimuth_sigma_rad?.max(1e-6);
        rays.push(([o.x, o.y], az, sig));
    }
    let spread = rays
        .iter()
        .flat_map(|a| {
            rays.iter()
                .map(move |b| (a.0[0] - b.0[0]).hypot(a.0[1] - b.0[1]))
        })
        .fold(0.0, f64::max);
    if spread < 0.05 {
        return None;
    }
    // sum_i w_i (I - d d^T) p = sum_i w_i (I - d d^T) o_i, w_i = 1 / sigma_i^2.
    let (mut m, mut b) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
    for (o, az, sig) in &rays {
        let d = [az.cos(), az.sin()];
        let w = 1.0 / (sig * sig);
        let p = [
            [1.0 - d[0] * d[0], -d[0] * d[1]],
            [-d[0] * d[1], 1.0 - d[1] * d[1]],
        ];
        for i in 0..2 {
            for j in 0..2 {
                m[i][j] += w * p[i][j];
            }
            b[i] += w * (p[i][0] * o[0] + p[i][1] * o[1]);
        }
    }
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    if det.abs() < 1e-12 {
        return None;
    }
    let x = [
        (b[0] * m[1][1] - b[1] * m[0][1]) / det,
        (m[0][0] * b[1] - m[1][0] * b[0]) / det,
    ];
    if x[0].hypot(x[1]) > 30.0 {
        return None;
    }
    let mut worst = 0.0f64;
    for (o, az, _) in &rays {
        let v = [x[0] - o[0], x[1] - o[1]];
        let t = v[0] * az.cos() + v[1] * az.sin();
        if t < 0.2 {
            return None;
        }
        worst = worst.max(wrap_near(v[1].atan2(v[0]) - az, 0.0).abs());
    }
    // The azimuth's uncertainty: the inverse-variance combination of the
    // antennas' (a conservative reading: the range error moves the point
    // mostly along the rays).
    let w: f64 = rays.iter().map(|r| 1.0 / (r.2 * r.2)).sum();
    Some((x[1].atan2(x[0]), (1.0 / w).sqrt(), worst))
}

/// Inverse-variance mean and its sigma, inflated by the Birge ratio.
fn inverse_variance(v: &[(f64, f64)]) -> (f64, f64) {
    let w: Vec<f64> = v.iter().map(|(_, s)| 1.0 / (s * s)).collect();
    let sw: f64 = w.iter().sum();
    let mean = v.iter().zip(&w).map(|((m, _), w)| m * w).sum::<f64>() / sw;
    let mut sigma = (1.0 / sw).sqrt();
    if v.len() > 1 {
        let chi2: f64 = v.iter().map(|(m, s)| ((m - mean) / s).powi(2)).sum::<f64>();
        sigma *= (chi2 / (v.len() - 1) as f64).sqrt().max(1.0);
    }
    (mean, sigma)
}

/// The data of one tilt row (or all rows) as `(unwrapped pan, rssi)`.
fn row_data(obs: &[Obs], centre: f64, key: Option<i64>, tol: f64) -> (Vec<f64>, Vec<f64>) {
    obs.iter()
        .filter(|o| key.is_none_or(|k| row_key(o.tilt, tol) == k))
        .map(|o| (wrap_near(o.pan, centre), o.rssi))
        .unzip()
}

fn fit_port(scan: &PortScan, obs: &[Obs], opts: &BearingOptions) -> AntennaBearing {
    let tol = opts.tilt_tolerance_rad;
    let mut out = AntennaBearing {
        port: scan.port,
        n_reads: obs.len(),
        distinct_bearings: 0,
        tilt_rad: None,
        scan_pan_rad: None,
        fit: None,
        azimuth_rad: None,
        azimuth_sigma_rad: None,
        elevation_rad: None,
        elevation_sigma_rad: None,
        status: BearingStatus::NoReads,
    };
    if obs.is_empty() {
        return out;
    }
    // On a full turn there is no edge: unwrap about the tag's strongest
    // bearing, so the peak is in the middle of the data.
    let centre = if scan.full_turn {
        circular_peak(obs, opts.fit.start_smoothing)
    } else {
        scan.centre
    };

    // The tag's tilt rows.
    let keys: BTreeSet<i64> = obs.iter().map(|o| row_key(o.tilt, tol)).collect();
    let rows: Vec<Row> = keys
        .iter()
        .map(|k| {
            let (x, y) = row_data(obs, centre, Some(*k), tol);
            let (xs, ys) = merge_equal(&x, &y);
            let sm = smooth_scattered(&xs, &ys, opts.fit.start_smoothing);
            let tilts: Vec<f64> = obs
                .iter()
                .filter(|o| row_key(o.tilt, tol) == *k)
                .map(|o| o.tilt)
                .collect();
            Row {
                key: *k,
                tilt: tilts.iter().sum::<f64>() / tilts.len() as f64,
                peak_dbm: sm.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                distinct: xs.len(),
            }
        })
        .collect();
    let best = rows
        .iter()
        .filter(|r| r.distinct >= opts.min_distinct_bearings)
        .fold(None::<&Row>, |b, r| match b {
            Some(b) if b.peak_dbm >= r.peak_dbm => Some(b),
            _ => Some(r),
        });
    let key = match best {
        Some(r) => Some(r.key),
        None => {
            let (x, _) = row_data(obs, centre, None, tol);
            let all = distinct_sorted(&x, 1e-9).len();
            if keys.len() > 1 && all >= opts.min_distinct_bearings {
                None // no rows: marginalise over tilt
            } else {
                out.distinct_bearings = all;
                out.status = BearingStatus::TooFewBearings {
                    distinct: out.distinct_bearings,
                    needed: opts.min_distinct_bearings,
                };
                return out;
            }
        }
    };
    let (x, y) = row_data(obs, centre, key, tol);
    out.distinct_bearings = distinct_sorted(&x, 1e-9).len();
    let tilt_row = best.map(|r| r.tilt);
    out.tilt_rad = tilt_row;

    // Scanned pans of the port (all tags) at that row, in this unwrapping.
    let scanned: Vec<f64> = match key.and_then(|k| scan.rows.get(&k)) {
        Some(r) => r.clone(),
        None => scan.all_pans.clone(),
    };
    let scanned: Vec<f64> = distinct_sorted(
        &scanned
            .iter()
            .map(|p| wrap_near(*p, centre))
            .collect::<Vec<_>>(),
        1e-9,
    );
    let (lo, hi) = (
        scanned.first().copied().unwrap_or(f64::NAN),
        scanned.last().copied().unwrap_or(f64::NAN),
    );
    out.scan_pan_rad = Some((lo, hi));

    let fit = match fit_gaussian_auto(&x, &y, &opts.fit) {
        Ok(f) => f,
        Err(e) => {
            out.status = BearingStatus::FitFailed(e.to_string());
            return out;
        }
    };
    let g = fit.params;
    out.fit = Some(fit.clone());
    let needed = chi2_quantile_wh(3.0, opts.significance);
    let significant = fit.delta_chi2 > needed && fit.contrast_db > fit.residual_sd;
    if fit.alpha_at_bound || !significant {
        out.status = BearingStatus::Flat {
            contrast_db: fit.contrast_db,
            noise_db: fit.residual_sd,
            delta_chi2: fit.delta_chi2,
            needed_chi2: needed,
        };
        return out;
    }
    if !scan.full_turn {
        let step = median_spacing(&scanned).unwrap_or(0.0);
        let margin = opts.edge_margin_rad.max(step);
        if !(g.mu >= lo + margin && g.mu <= hi - margin) {
            out.status = BearingStatus::PeakAtEdge {
                mu_rad: g.mu,
                scan_min_rad: lo,
                scan_max_rad: hi,
            };
            return out;
        }
    }

    // Elevation: eq. 6 over the row peaks, or the best row's tilt.
    let (tilt, tilt_sd) = elevation_tilt(&rows, tilt_row, tol, opts);
    let t = tilt.unwrap_or_else(|| obs.iter().map(|o| o.tilt).sum::<f64>() / obs.len() as f64);
    let dir = |p: f64, t: f64| bearing_of(&boresight_in_device(&scan.antenna, p, t));
    let Some((az, el)) = dir(g.mu, t) else {
        out.status = BearingStatus::FitFailed("boresight along the pan axis at the peak".into());
        return out;
    };
    let h = 1e-6;
    let daz = match (dir(g.mu + h, t), dir(g.mu - h, t)) {
        (Some(a), Some(b)) => wrap_near(a.0 - b.0, 0.0) / (2.0 * h),
        _ => 1.0,
    };
    let az_sd = (daz * fit.std_err.mu).abs();
    out.azimuth_rad = Some(wrap_near(az, 0.0));
    out.azimuth_sigma_rad = Some(az_sd);
    if let Some(tsd) = tilt_sd {
        let del = match (dir(g.mu, t + h), dir(g.mu, t - h)) {
            (Some(a), Some(b)) => (a.1 - b.1) / (2.0 * h),
            _ => 1.0,
        };
        // A tilt that does not change the elevation (it rolls the antenna
        // about its boresight) says nothing about it.
        if del.abs() > 0.1 {
            out.elevation_rad = Some(el);
            out.elevation_sigma_rad = Some((del * tsd).abs());
        }
    }
    let certain = az_sd <= opts.max_sigma_rad;
    if !certain {
        out.status = BearingStatus::TooUncertain {
            sigma_rad: az_sd,
            max_rad: opts.max_sigma_rad,
        };
        return out;
    }
    out.status = BearingStatus::Trusted;
    out
}

/// The pan of the highest RSSI smoothed over circular pan distance
/// (Gaussian of `sigma` radians); O(n²) in the reads.
fn circular_peak(obs: &[Obs], sigma: f64) -> f64 {
    let s2 = 2.0 * sigma.max(1e-3).powi(2);
    let mut best = (f64::NEG_INFINITY, 0.0);
    for o in obs {
        let (mut n, mut d) = (0.0, 0.0);
        for q in obs {
            let dp = wrap_near(q.pan - o.pan, 0.0);
            let w = (-dp * dp / s2).exp();
            n += w * q.rssi;
            d += w;
        }
        if n / d > best.0 {
            best = (n / d, o.pan);
        }
    }
    best.1
}

/// The tilt to take the bearing at and its standard error; `(None, None)`
/// without tilt rows, `(Some(t), None)` for a single row (no elevation).
fn elevation_tilt(
    rows: &[Row],
    best_row: Option<f64>,
    tol: f64,
    opts: &BearingOptions,
) -> (Option<f64>, Option<f64>) {
    let Some(best) = best_row else {
        return (None, None);
    };
    let r: Vec<&Row> = rows.iter().filter(|r| r.peak_dbm.is_finite()).collect();
    if r.len() < 2 {
        return (Some(best), None);
    }
    let t: Vec<f64> = r.iter().map(|r| r.tilt).collect();
    let p: Vec<f64> = r.iter().map(|r| r.peak_dbm).collect();
    let spacing = median_spacing(&distinct_sorted(&t, tol / 2.0)).unwrap_or(tol);
    let quantized = (Some(best), Some(spacing / 12f64.sqrt()));
    if r.len() < 5 {
        return quantized;
    }
    let fit_opts = FitOptions {
        start_smoothing: spacing,
        ..opts.fit
    };
    let Ok(fit) = fit_gaussian_auto(&t, &p, &fit_opts) else {
        return quantized;
    };
    let mu = fit.params.mu;
    let (lo, hi) = (t[0].min(t[t.len() - 1]), t[0].max(t[t.len() - 1]));
    let significant = !fit.alpha_at_bound
        && fit.delta_chi2 > chi2_quantile_wh(3.0, opts.significance)
        && fit.contrast_db > fit.residual_sd;
    if significant && mu > lo && mu < hi && fit.std_err.mu.is_finite() {
        (Some(mu), Some(fit.std_err.mu.max(1e-9)))
    } else {
        quantized
    }
}
