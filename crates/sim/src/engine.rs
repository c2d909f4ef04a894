//! The simulation loop: inventory rounds along the timeline, each tag's link
//! evaluated with the scene's multipath, reads written with RSSI and phase.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use rand::seq::SliceRandom;
use rayon::prelude::*;
use serde::Serialize;
use tagtwin_core::{
    Antenna, Camera, Device, Epc, FrameObservations, Marker, PhaseSign, PointCloud, Pose, Read,
    ReadLog, ReaderConfig, TagId, Trajectory, TruthTag,
};
use tagtwin_rf::scatter::{self, Path};
use tagtwin_rf::{Reflector, multipath, phase, propagation, rays_into};

use crate::config::{
    DiffuseModel, HopOrder, LinkTruth, MultipathOrder, ReflectionModel, SimConfig,
};
use crate::noise;
use crate::scene::{Motion, Scenario, Scene, SegmentEnd, TagSet};

mod physics;

pub use physics::diffuse_component;
use physics::{Surface, paths_into, second_order_pairs};

/// Why a simulation cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A setting out of range.
    #[error("invalid simulation setting: {0}")]
    Config(String),
    /// A scenario with nothing to simulate.
    #[error("scenario '{0}' has no tags or an empty timeline")]
    Empty(String),
    /// A tag's EPC is not hex.
    #[error("scenario tag EPC '{0}' is not valid hex")]
    BadEpc(String),
}

/// Counters of what happened, for the report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SimStats {
    /// Inventory rounds run.
    pub rounds: u64,
    /// Reads written.
    pub reads: u64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Tags in the scene.
    pub tags: u64,
    /// Tag-rounds in which the tag was powered.
    pub powered: u64,
    /// Powered tag-rounds lost to collisions after the last frame.
    pub lost_to_collisions: u64,
    /// Singleton replies the reader could not hear (reverse link).
    pub reverse_link_failures: u64,
    /// Singleton replies lost to decode errors.
    pub decode_failures: u64,
    /// Key frames the map's depth camera cast (0 with the map off).
    pub map_frames: u64,
    /// Points in the map (`Dataset::cloud`).
    pub map_points: u64,
}

/// A complete simulated dataset, in the project's canonical types.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// The reader log.
    pub reads: ReadLog,
    /// True tag positions.
    pub truth: Vec<TruthTag>,
    /// The true device trajectory `T_WD`.
    pub trajectory_true: Trajectory,
    /// What a tracker would report: truth plus white noise and drift.
    pub trajectory_est: Trajectory,
    /// The reader and antenna, as device.toml describes them.
    pub device: Device,
    /// Marker map.
    pub markers: Vec<Marker>,
    /// The camera, when the scenario has one.
    pub camera: Option<Camera>,
    /// Per-frame marker observations (`T_CM`, with PnP-like errors) from the
    /// true poses, when the scenario has a camera and markers and
    /// `marker_observations.enabled`; empty otherwise.
    pub observations: Vec<FrameObservations>,
    /// The world.
    pub scene: Scene,
    /// The link constants the scan was simulated with (drawn or nominal):
    /// ground truth for scene.json's `link`.
    pub link: LinkTruth,
    /// The reader's true phase offset per channel (scene.json `phase_offsets`):
    /// what a joint estimate of the offsets should recover, up to one
    /// constant. Not in device.toml: a user does not know them.
    pub phase_offsets: Vec<tagtwin_core::PhaseOffset>,
    /// The 3D map a depth camera along the true trajectory builds
    /// ([`crate::mapping`]), with colour; empty when `map.enabled` is off.
    pub cloud: PointCloud,
    /// The camera's colour and registered depth images of the scene's
    /// objects at the end of the scan, with per-pixel object labels and an
    /// object-database image per tagged object ([`crate::render`]), when
    /// the scenario has a camera and objects and `images.enabled`.
    pub images: Option<crate::render::CameraImages>,
    /// Counters.
    pub stats: SimStats,
}

struct TagState {
    pos: Point3<f64>,
    axis: Vector3<f64>,
    reflectors: Vec<Reflector>,
    /// What each of `reflectors` is made of (the extended physics only).
    surfaces: Vec<Surface>,
    /// Ordered pairs of `reflectors` that can make a second-order path to
    /// this tag (the extended physics with second order only).
    pairs: Vec<(u16, u16)>,
    offset_rad: f64,
    amp_margin: f64,
}

#[derive(Default)]
struct Buffers {
    rays: Vec<multipath::Ray>,
    paths: Vec<Path>,
}

struct HopSchedule {
    freqs: Vec<f64>,
    dwell_s: f64,
    order: HopOrder,
    seed: u64,
    cache: Option<(u64, Vec<usize>)>,
}

impl HopSchedule {
    fn channel(&mut self, t: f64) -> usize {
        let n = self.freqs.len() as u64;
        let idx = (t.max(0.0) / self.dwell_s).floor() as u64;
        let (cycle, pos) = (idx / n, (idx % n) as usize);
        match self.order {
            HopOrder::Sequential => pos,
            HopOrder::Random => {
                if self.cache.as_ref().map(|c| c.0) != Some(cycle) {
                    let mut perm: Vec<usize> = (0..self.freqs.len()).collect();
                    perm.shuffle(&mut noise::rng(self.seed, &[0x409, cycle]));
                    self.cache = Some((cycle, perm));
                }
                self.cache.as_ref().map_or(pos, |c| c.1[pos])
            }
        }
    }
}

/// Uniform grid over tag positions for range queries.
struct TagGrid {
    cell: f64,
    cells: HashMap<(i64, i64, i64), Vec<u32>>,
}

impl TagGrid {
    fn new(tags: &[TagState], cell: f64) -> Self {
        let mut cells: HashMap<(i64, i64, i64), Vec<u32>> = HashMap::new();
        for (i, t) in tags.iter().enumerate() {
            cells
                .entry(Self::key(&t.pos, cell))
                .or_default()
                .push(i as u32);
        }
        TagGrid { cell, cells }
    }

    fn key(p: &Point3<f64>, cell: f64) -> (i64, i64, i64) {
        (
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        )
    }

    fn within(&self, tags: &[TagState], c: &Point3<f64>, r: f64, out: &mut Vec<u32>) {
        out.clear();
        let (kx, ky, kz) = Self::key(c, self.cell);
        let reach = (r / self.cell).ceil() as i64;
        for dx in -reach..=reach {
            for dy in -reach..=reach {
                for dz in -reach..=reach {
                    if let Some(v) = self.cells.get(&(kx + dx, ky + dy, kz + dz)) {
                        out.extend(
                            v.iter()
                                .filter(|&&i| (tags[i as usize].pos - c).norm() <= r),
                        );
                    }
                }
            }
        }
        out.sort_unstable();
    }
}

/// Reflectors that matter for a tag: the unbounded ones, and bounded
/// panels within `near_m` of it.
fn nearby_reflectors(all: &[Reflector], p: &Point3<f64>, near_m: f64) -> Vec<Reflector> {
    all.iter()
        .filter(|r| match r.half_extent {
            None => true,
            Some([hu, hv]) => {
                let reach = (hu * hu + hv * hv).sqrt() + near_m;
                (p - Point3::from(r.origin)).norm() <= reach
            }
        })
        .cloned()
        .collect()
}

/// Run a scenario with a seed. `progress` is called with the fraction of the
/// timeline done (0..1), often enough for a progress bar.
pub fn simulate(
    sc: &Scenario,
    seed: u64,
    progress: &mut dyn FnMut(f64),
) -> Result<Dataset, SimError> {
    let cfg = &sc.config;
    cfg.validate().map_err(SimError::Config)?;
    if sc.scene.tags.is_empty() || (sc.segments.is_empty() && sc.pan_tilt.is_empty()) {
        return Err(SimError::Empty(sc.name.clone()));
    }
    let (stretches, antennas) = timeline(sc)?;
    let mut epcs = Vec::with_capacity(sc.scene.tags.len());
    for t in &sc.scene.tags {
        epcs.push(
            t.epc
                .parse::<Epc>()
                .map_err(|_| SimError::BadEpc(t.epc.clone()))?,
        );
    }
    // The physics beyond the estimators' first-order constant-coefficient
    // model; off, the links are computed exactly as they always were.
    let extended = cfg.multipath
        && (cfg.reflection.model != ReflectionModel::Constant
            || cfg.multipath_order != MultipathOrder::First
            || cfg.diffuse.model != DiffuseModel::Off);
    let link_truth = cfg
        .link_constants
        .resolve(&cfg.link, cfg.fading_sigma_db, seed);
    let tags: Vec<TagState> = sc
        .scene
        .tags
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let pos = Point3::from(t.position);
            let reflectors = if cfg.multipath {
                nearby_reflectors(&sc.scene.reflectors, &pos, 2.0)
            } else {
                vec![]
            };
            let (surfaces, pairs) = if extended {
                let surfaces: Vec<Surface> = reflectors
                    .iter()
                    .map(|r| Surface::of(r, &cfg.reflection))
                    .collect();
                let pairs = if cfg.multipath_order == MultipathOrder::Second {
                    second_order_pairs(&reflectors, &pos)
                } else {
                    vec![]
                };
                (surfaces, pairs)
            } else {
                (vec![], vec![])
            };
            // Culling bound: the direct path plus the two strongest
            // reflections in phase, the strongest double bounce and a
            // 3-sigma diffuse component (more aligning at once does not
            // happen in practice; the bound only prunes the search).
            let mut mags: Vec<f64> = if extended {
                surfaces.iter().map(Surface::magnitude_bound).collect()
            } else {
                reflectors.iter().map(|r| r.coefficient.abs()).collect()
            };
            mags.sort_by(|a, b| b.total_cmp(a));
            let mut amp_margin = 1.0 + mags.iter().take(2).sum::<f64>();
            if !pairs.is_empty() {
                amp_margin += mags[0] * mags.get(1).copied().unwrap_or(0.0);
            }
            if extended && cfg.diffuse.model == DiffuseModel::Rician {
                amp_margin += 3.0 * 10f64.powf(-cfg.diffuse.k_factor_db / 20.0);
            }
            TagState {
                pos,
                axis: Vector3::from(t.axis)
                    .try_normalize(1e-9)
                    .unwrap_or_else(Vector3::z),
                reflectors,
                surfaces,
                pairs,
                offset_rad: noise::uniform(noise::key(seed, &[0x7a6, i as u64]))
                    * std::f64::consts::TAU,
                amp_margin,
            }
        })
        .collect();

    let freqs = cfg.channel_plan.frequencies_hz();
    let channel_offsets: Vec<f64> = (0..freqs.len())
        .map(|i| noise::uniform(noise::key(seed, &[0xc4a, i as u64])) * std::f64::consts::TAU)
        .collect();
    let mut hops = HopSchedule {
        freqs: freqs.clone(),
        dwell_s: cfg.dwell_s,
        order: cfg.hop_order,
        seed,
        cache: None,
    };
    let lb = &link_truth.link;
    let fade_sigma = link_truth.fading_sigma_db;
    // Largest range at which any tag can be powered: free-space peak-gain
    // range at the longest wavelength, times the multipath amplitude bound
    // and the 3-sigma fade.
    let lambda_max = tagtwin_core::wavelength_m(freqs[0]);
    let max_margin = tags.iter().map(|t| t.amp_margin).fold(1.0, f64::max);
    let cull_r =
        lb.forward_range_m(lambda_max, 0.0, 0.0) * max_margin * 10f64.powf(3.0 * fade_sigma / 20.0);
    let grid = TagGrid::new(&tags, cull_r.clamp(0.5, 50.0));

    let mut log = ReadLog::new();
    for e in &epcs {
        log.intern(e);
    }
    let mut stats = SimStats {
        tags: tags.len() as u64,
        ..SimStats::default()
    };
    let g2 = cfg.gen2;
    let mut t = 0.0f64;
    let mut round: u64 = 0;
    let mut cand: Vec<u32> = Vec::new();
    let total_time: f64 = sc
        .segments
        .iter()
        .map(|s| match s.end {
            SegmentEnd::Duration(d) => d,
            SegmentEnd::Rounds(_) => 0.0,
        })
        .sum();
    let mut last_progress = -1.0;

    // The one-way channel gain (dB) and channel of a tag at a pose and
    // channel.
    let link = |ti: usize, wa: &Isometry3<f64>, ch: usize, buf: &mut Buffers| {
        let tag = &tags[ti];
        let freq = freqs[ch];
        let lambda = tagtwin_core::wavelength_m(freq);
        let a = Point3::from(wa.translation.vector);
        let bore = wa.rotation * Vector3::z();
        let (ra, ta) = (&lb.reader_antenna, &lb.tag_antenna);
        let h = if extended {
            paths_into(&a, tag, freq, cfg.multipath_order, &mut buf.paths);
            let mut h = scatter::propagation_paths(&buf.paths, &bore, &tag.axis, ra, ta, lambda);
            if cfg.diffuse.model != DiffuseModel::Off {
                let direct =
                    scatter::propagation_paths(&buf.paths[..1], &bore, &tag.axis, ra, ta, lambda);
                h += diffuse_component(&cfg.diffuse, seed, ti as u32, freq, &a) * direct.norm();
            }
            h
        } else {
            rays_into(&a, &tag.pos, &tag.reflectors, &mut buf.rays);
            propagation(&buf.rays, &bore, &tag.axis, ra, ta, lambda)
        };
        (20.0 * h.norm().max(1e-30).log10(), h)
    };

    // Tags placed for one segment only (calibration) get that window.
    let mut presence: Vec<Option<[f64; 2]>> = vec![None; tags.len()];
    let total_stretches = stretches.len();
    for (si, st) in stretches.iter().enumerate() {
        t += st.pause_s;
        let seg_start = t;
        let mut seg_rounds = 0u32;
        loop {
            let done = match st.end {
                SegmentEnd::Duration(d) => t >= seg_start + d,
                SegmentEnd::Rounds(n) => seg_rounds >= n,
            };
            if done {
                break;
            }
            let frac = if total_time > 0.0 {
                t / total_time
            } else {
                si as f64 / total_stretches as f64
            };
            if frac - last_progress >= 0.005 {
                last_progress = frac;
                progress(frac.min(1.0));
            }
            let wa0 = sc.motion.pose(t) * st.device_from_antenna;
            let ch0 = hops.channel(t);
            match &st.tags {
                TagSet::All => grid.within(
                    &tags,
                    &Point3::from(wa0.translation.vector),
                    cull_r,
                    &mut cand,
                ),
                TagSet::One(i) => {
                    cand.clear();
                    cand.push(*i as u32);
                }
            }
            let fade = |ti: u32| {
                fade_sigma * noise::normal_trunc3(noise::key(seed, &[0xfade, round, u64::from(ti)]))
            };
            let a0 = Point3::from(wa0.translation.vector);
            let bore0 = wa0.rotation * Vector3::z();
            let check = |ti: &u32| {
                // Cheap pre-check: out of range for its direction even at the
                // culling bound.
                let d = tags[*ti as usize].pos - a0;
                let dn = d.norm();
                let rel = lb.reader_antenna.relative(bore0.dot(&d) / dn.max(1e-9));
                if dn > cull_r * rel.sqrt() {
                    return false;
                }
                let mut buf = Buffers::default();
                let (g, _) = link(*ti as usize, &wa0, ch0, &mut buf);
                lb.forward_power_from_gain_dbm(g) + fade(*ti) >= lb.chip_sensitivity_dbm
            };
            let mut powered: Vec<u32> = if cand.len() > 512 {
                cand.par_iter().copied().filter(check).collect()
            } else {
                cand.iter().copied().filter(check).collect()
            };
            stats.powered += powered.len() as u64;
            let mut rng = noise::rng(seed, &[0x2d, round]);
            let mut buf = Buffers::default();
            let mut tr = t;
            for _frame in 0..g2.frames_per_round {
                if powered.is_empty() {
                    break;
                }
                tr += g2.frame_overhead_s;
                let q = ((powered.len() as f64).log2().ceil().max(0.0) as u32)
                    .clamp(g2.q_min, g2.q_max);
                let slots = 1usize << q;
                let mut picks: Vec<(usize, u32)> = powered
                    .iter()
                    .map(|&ti| (rng.random_range(0..slots), ti))
                    .collect();
                picks.sort_unstable();
                let mut still: Vec<u32> = Vec::new();
                let mut k = 0;
                let mut slot = 0usize;
                while slot < slots {
                    // Skip runs of empty slots in one step.
                    let next = if k < picks.len() { picks[k].0 } else { slots };
                    if next > slot {
                        tr += (next - slot) as f64 * g2.empty_slot_s;
                        slot = next;
                        continue;
                    }
                    let mut m = k;
                    while m < picks.len() && picks[m].0 == slot {
                        m += 1;
                    }
                    if m - k > 1 {
                        tr += g2.collision_slot_s;
                        still.extend(picks[k..m].iter().map(|p| p.1));
                    } else {
                        let ti = picks[k].1;
                        tr += g2.success_slot_s;
                        let wa = sc.motion.pose(tr) * st.device_from_antenna;
                        let ch = hops.channel(tr);
                        let (g, h) = link(ti as usize, &wa, ch, &mut buf);
                        let prx = lb.received_power_from_gain_dbm(g) + 2.0 * fade(ti);
                        if prx < lb.reader_sensitivity_dbm {
                            stats.reverse_link_failures += 1;
                            still.push(ti);
                        } else if rng.random::<f64>() < g2.decode_failure_prob {
                            stats.decode_failures += 1;
                            still.push(ti);
                        } else {
                            let z1: f64 = rng.sample(rand_distr::StandardNormal);
                            let z2: f64 = rng.sample(rand_distr::StandardNormal);
                            let mut rssi = prx + cfg.rssi_noise_db * z1;
                            if cfg.rssi_step_db > 0.0 {
                                rssi = (rssi / cfg.rssi_step_db).round() * cfg.rssi_step_db;
                            }
                            let prop = -(h * h).arg();
                            let raw = f64::from(cfg.phase_sign) * prop
                                + channel_offsets[ch]
                                + tags[ti as usize].offset_rad
                                + cfg.phase_noise_rad * z2;
                            let period = cfg.phase_period_rad;
                            let ph =
                                phase::quantize(phase::wrap(raw, period), period, cfg.phase_bits);
                            // Readers time-stamp in microseconds.
                            let mut r = Read::new((tr * 1e6).round() / 1e6, TagId(ti));
                            r.antenna = st.port;
                            r.rssi_dbm = Some(rssi);
                            r.phase_rad = Some(ph);
                            r.frequency_hz = Some(freqs[ch]);
                            // The reader reports the set power, not the true one.
                            r.tx_power_dbm = Some(cfg.link.tx_power_dbm);
                            r.round = Some(round);
                            if let Some([pan, tilt]) = st.pan_tilt_rad {
                                r.pan_rad = Some(pan);
                                r.tilt_rad = Some(tilt);
                            }
                            log.reads.push(r);
                        }
                    }
                    k = m;
                    slot += 1;
                }
                powered = still;
            }
            stats.lost_to_collisions += powered.len() as u64;
            // A round with no tag at all still takes a query's time.
            t = if tr > t {
                tr
            } else {
                t + g2.frame_overhead_s + g2.empty_slot_s
            };
            round += 1;
            seg_rounds += 1;
        }
        if let TagSet::One(i) = st.tags {
            presence[i] = Some([seg_start, t]);
        }
    }
    progress(1.0);
    stats.rounds = round;
    stats.reads = log.reads.len() as u64;
    stats.duration_s = t;

    let (trajectory_true, trajectory_est) = trajectories(&sc.motion, t, cfg, seed);
    // Every port sees the same carrier offsets (one synthesizer): the
    // simulated cables add nothing per port.
    let mut ports: Vec<u32> = antennas.iter().map(|a| a.port).collect();
    ports.sort_unstable();
    ports.dedup();
    let phase_offsets = ports
        .iter()
        .flat_map(|&port| {
            freqs
                .iter()
                .zip(&channel_offsets)
                .map(move |(&f, &c)| tagtwin_core::PhaseOffset {
                    port,
                    frequency_hz: f,
                    offset_rad: c.rem_euclid(cfg.phase_period_rad),
                    sigma_rad: None,
                })
        })
        .collect();
    let device = Device {
        reader: ReaderConfig {
            phase_period_rad: cfg.phase_period_rad,
            phase_sign: if cfg.phase_sign > 0 {
                PhaseSign::Positive
            } else {
                PhaseSign::Negative
            },
            frequency_hz: freqs.iter().sum::<f64>() / freqs.len() as f64,
            tx_power_dbm: cfg.link.tx_power_dbm,
            time_offset_s: 0.0,
            // What a user knows: not the offsets (scene.json has them).
            phase_offsets: Vec::new(),
        },
        antennas,
    };
    let truth = sc
        .scene
        .tags
        .iter()
        .zip(&epcs)
        .zip(&presence)
        .map(|((t, e), w)| TruthTag {
            epc: e.clone(),
            position: Vector3::from(t.position),
            present_s: *w,
        })
        .collect();
    let markers = sc
        .scene
        .markers
        .iter()
        .map(|m| Marker {
            id: m.id,
            world_from_marker: Isometry3::from_parts(
                Translation3::from(Vector3::from(m.position)),
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    m.rotation[3],
                    m.rotation[0],
                    m.rotation[1],
                    m.rotation[2],
                )),
            ),
            size_m: m.size_m,
        })
        .collect::<Vec<Marker>>();
    let observations = match &sc.camera {
        Some(cam) if cfg.marker_observations.enabled && !markers.is_empty() => {
            crate::observe::observe_markers(
                &sc.motion,
                cam,
                &markers,
                t,
                &cfg.marker_observations,
                seed,
            )
        }
        _ => Vec::new(),
    };
    let cloud = if cfg.map.enabled {
        let (cloud, map) =
            crate::mapping::build_map(&sc.scene, &sc.motion, sc.camera.as_ref(), t, &cfg.map, seed);
        stats.map_frames = map.frames;
        cloud
    } else {
        PointCloud::default()
    };
    stats.map_points = cloud.len() as u64;
    // The camera takes its picture when the scan ends, time-stamped in
    // microseconds as the reads.
    let t_image = (t * 1e6).round() / 1e6;
    let images = match &sc.camera {
        Some(cam) if cfg.images.enabled && !sc.scene.objects.is_empty() => {
            Some(crate::render::camera_images(
                &sc.scene,
                cam,
                &sc.motion.pose(t_image),
                t_image,
                &cfg.images,
                seed,
            ))
        }
        _ => None,
    };
    Ok(Dataset {
        reads: log,
        truth,
        trajectory_true,
        trajectory_est,
        device,
        markers,
        camera: sc.camera.clone(),
        observations,
        scene: sc.scene.clone(),
        link: link_truth,
        phase_offsets,
        cloud,
        images,
        stats,
    })
}

/// One stretch of the timeline: a segment of the scenario, or one bearing
/// of a pan/tilt scan.
struct Stretch {
    tags: TagSet,
    end: SegmentEnd,
    /// `T_DA` during the stretch (turned by the pan/tilt unit).
    device_from_antenna: Pose,
    port: u32,
    /// `[pan, tilt]` written with the reads, for pan/tilt antennas.
    pan_tilt_rad: Option<[f64; 2]>,
    /// Time spent before the stretch (slewing the pan/tilt unit), s.
    pause_s: f64,
}

/// The scenario's timeline: its segments with the port-1 antenna at
/// `device_from_antenna`, then, for each pan/tilt antenna in turn, one
/// stretch of `rounds_per_bearing` rounds per bearing of the raster
/// ([`crate::config::PanTiltConfig::bearings_rad`]), each after the time
/// the unit needs to slew there from the previous bearing (from rest,
/// pan = tilt = 0, for an antenna's first). And the device's antennas.
fn timeline(sc: &Scenario) -> Result<(Vec<Stretch>, Vec<Antenna>), SimError> {
    let pattern = &sc.config.link.reader_antenna;
    let antenna = |port: u32, device_from_antenna: Pose| Antenna {
        port,
        device_from_antenna,
        gain_dbi: pattern.gain_dbi,
        beamwidth_deg: pattern.beamwidth_deg,
    };
    let mut antennas = Vec::new();
    let mut out: Vec<Stretch> = Vec::new();
    if !sc.segments.is_empty() {
        antennas.push(antenna(1, sc.device_from_antenna));
        out.extend(sc.segments.iter().map(|seg| Stretch {
            tags: seg.tags.clone(),
            end: seg.end,
            device_from_antenna: sc.device_from_antenna,
            port: 1,
            pan_tilt_rad: None,
            pause_s: 0.0,
        }));
    }
    let pt = &sc.config.pan_tilt;
    let bearings = pt.bearings_rad();
    for a in &sc.pan_tilt {
        if a.port == 0 || antennas.iter().any(|b: &Antenna| b.port == a.port) {
            return Err(SimError::Config(format!(
                "pan/tilt antenna port {} is 0 or used twice (port 1 is the antenna of the segments when there are any)",
                a.port
            )));
        }
        let unit = antenna(a.port, a.device_from_antenna);
        let mut prev = [0.0f64, 0.0];
        for &[pan, tilt] in &bearings {
            let turn = (pan - prev[0]).abs().max((tilt - prev[1]).abs());
            out.push(Stretch {
                tags: TagSet::All,
                end: SegmentEnd::Rounds(pt.rounds_per_bearing),
                device_from_antenna: unit.device_from_antenna_at(pan, tilt),
                port: a.port,
                pan_tilt_rad: Some([pan, tilt]),
                pause_s: turn.to_degrees() / pt.slew_deg_per_s + pt.settle_s,
            });
            prev = [pan, tilt];
        }
        antennas.push(unit);
    }
    Ok((out, antennas))
}

/// Sample the true trajectory at the pose rate over `[0, end]` and make the
/// estimated one: truth plus white noise plus a random-walk bias, applied in
/// the world frame (position) and on the left (rotation).
fn trajectories(motion: &Motion, end: f64, cfg: &SimConfig, seed: u64) -> (Trajectory, Trajectory) {
    let dt = 1.0 / cfg.pose_rate_hz;
    let n = ((end / dt).ceil() as usize + 1).max(2);
    let times: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let truth: Vec<_> = times.iter().map(|&t| motion.pose(t)).collect();
    let nz = cfg.trajectory_noise;
    let mut rng = noise::rng(seed, &[0x7ad]);
    let mut gauss = || -> f64 { rng.sample(rand_distr::StandardNormal) };
    let mut bias_p = Vector3::zeros();
    let mut bias_r = Vector3::zeros();
    let sp = nz.drift_position_m_per_sqrt_s * dt.sqrt();
    let sr = nz.drift_rotation_deg_per_sqrt_s.to_radians() * dt.sqrt();
    let wr = nz.white_rotation_deg.to_radians();
    let est: Vec<_> = truth
        .iter()
        .map(|p| {
            bias_p += Vector3::new(gauss(), gauss(), gauss()) * sp;
            bias_r += Vector3::new(gauss(), gauss(), gauss()) * sr;
            let wp = Vector3::new(gauss(), gauss(), gauss()) * nz.white_position_m;
            let wrv = Vector3::new(gauss(), gauss(), gauss()) * wr;
            let rot = UnitQuaternion::from_scaled_axis(bias_r + wrv) * p.rotation;
            Isometry3::from_parts(Translation3::from(p.translation.vector + bias_p + wp), rot)
        })
        .collect();
    let tt =
        Trajectory::new(times.clone(), truth).expect("pose times are a strictly increasing grid");
    let te = Trajectory::new(times, est).expect("pose times are a strictly increasing grid");
    (tt, te)
}
