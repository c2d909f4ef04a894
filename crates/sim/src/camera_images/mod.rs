//! The camera images of a marker scan (`tagtwin simulate --frames`): the
//! grayscale images the scenario's camera takes along the true trajectory,
//! for a marker detector to turn back into a trajectory.
//!
//! What is drawn: the fixtures as open-front carcasses (side panels and a
//! top, wood with a grain for a shelf), their boards 18 mm thick below each
//! bounded horizontal reflector's plane, the other bounded reflectors (back
//! panels) as speckled panels, products on every board (deterministic
//! random boxes of varied grey levels; their faces across the board carry
//! stripes, dark logos, frames, bar codes or checkers, clutter a detector
//! has to reject), the floor (`Scene.floor`, a checker), the walls (the
//! unbounded vertical reflectors, and the floor's edges without one, 3 m
//! high) and the markers: each one printed as OpenCV prints it (black
//! border and the bits of the camera's dictionary, `DICT_4X4_50` when the
//! camera names none) on a white label with a quiet zone of one cell,
//! exactly at `T_WM` and drawn over any surface less than 1 mm behind it
//! (stuck on the board's front edge). Paper black is level 20-35, white
//! 200-235, per marker.
//!
//! Geometry: sample `(u, v)` (pixel centres at integers, as OpenCV) casts
//! the ray of the undistorted normalised coordinates of `(u, v)` from the
//! camera at `T_WC = T_WD(t) T_DC`, so a point `P` of the scene appears at
//! `camera.project(T_CW P)`. The undistortion is tabulated once per
//! renderer on the integer pixel grid ([`ImageRenderer::new`]) and
//! interpolated bilinearly for sub-pixel samples (an error below 1e-4 px
//! for the presets' lenses). Surfaces are culled per 8 x 8-pixel tile by
//! their bounding boxes projected in the undistorted plane (clipped at the
//! camera's near plane), where straight edges stay straight.
//!
//! Sampling: one sample at every pixel centre at the image time; where a
//! pixel differs from a 4-neighbour by its surface or by more than 16
//! levels (edges, marker cells, prints), grown by half the motion blur, the
//! pixel is the mean of `supersampling^2` samples on a regular grid, each
//! at its own time within the exposure (centred on the image time, a
//! per-pixel rotation of the time slots), so moving edges smear as in a
//! real exposure. Then: Gaussian defocus, the lamp (`light_gradient` of the
//! light from a lamp above and to the left of the fixtures, falling off
//! with distance squared and incidence), vignetting, the auto-exposure gain
//! (smooth in time), shot and read noise, rounding to 8 bits. Every draw is
//! keyed by (seed, stream, image, pixel): the same seed gives the same
//! image, whatever the thread that renders it.
//!
//! ```
//! use tagtwin_sim::camera_images::{FrameRenderConfig, ImageRenderer, image_times};
//! let sc = tagtwin_sim::preset("shelf-markers", 1).unwrap();
//! let cfg = FrameRenderConfig { supersampling: 1, ..FrameRenderConfig::default() };
//! let renderer = ImageRenderer::new(&sc, &cfg, 1).unwrap();
//! let img = renderer.render(0, 10.0, |t| Some(sc.motion.pose(t))).unwrap();
//! assert_eq!((img.width, img.height), (1280, 720));
//! ```

mod degrade;
mod optics;
mod scene;

use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion, Vector3, Vector4};
use tagtwin_core::{Camera, GrayImage, Marker, Pose, Trajectory};
use tagtwin_markers::{Dictionary, MarkerError};

pub use crate::config::FrameRenderConfig;
use crate::noise;
use crate::raycast::cull::DepthBound;
use crate::raycast::{Hit, pixel_ray, trace};
use crate::scene::{Scenario, SceneMarker};
use degrade::{dilate, edges, gaussian_blur};
use optics::Eye;
use scene::{Print, Surface, distractors, label_surface, lamp, occluders, scene_surfaces};

/// Key stream of the products.
pub(crate) const STREAM_PRODUCTS: u64 = 0xf0d;
/// Key stream of the sensor noise.
const STREAM_NOISE: u64 = 0xf1e;
/// Key stream of the time slots of a pixel's samples.
const STREAM_SLOTS: u64 = 0xf5a;
/// Key stream of the auto-exposure drift and the paper of the markers.
pub(crate) const STREAM_LOOK: u64 = 0xf10;
/// The dictionary when the camera names none.
pub const DEFAULT_DICTIONARY: &str = "DICT_4X4_50";
/// Side of the culling tiles, pixels.
const TILE_PX: u32 = 8;
/// A label wins over surfaces up to this far behind it (depth), m.
const LABEL_PROUD_M: f64 = 1e-3;
/// Neighbouring pixel samples this many levels apart mark an edge.
const EDGE_LEVELS: f32 = 16.0;
/// Edges this strong (or between surfaces) are grown by the motion blur.
const STRONG_EDGE_LEVELS: f32 = 24.0;
/// Level of a pixel that sees nothing.
const VOID_LEVEL: f32 = 40.0;
/// Overall exposure: the level of an albedo under the mean light.
const EXPOSURE: f32 = 0.92;
/// Thickness of a board, m.
pub(crate) const BOARD_M: f64 = 0.018;
/// Height of the walls, m.
pub(crate) const WALL_HEIGHT_M: f64 = 3.0;
/// Standard normals drawn once, indexed by a key per pixel.
const NORMALS: usize = 1 << 16;

/// Why camera images cannot be rendered.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum ImageError {
    /// The scenario has no camera.
    #[error("scenario {0:?} has no camera; frames need one (e.g. `shelf-markers`)")]
    NoCamera(String),
    /// The camera is too small or its intrinsics are not finite.
    #[error(
        "camera of {width} x {height} px with fx {fx}, fy {fy} cannot be rendered (needs at least 16 x 16 px and positive focal lengths)"
    )]
    BadCamera {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// Focal length x.
        fx: f64,
        /// Focal length y.
        fy: f64,
    },
    /// The camera has more pixels than a frame may have.
    #[error(
        "camera of {width} x {height} px gives {pixels:.1e} pixels per frame (cap {cap:.1e}, what the image readers take); give the camera fewer pixels (width, height in camera.toml or the scenario)"
    )]
    TooManyPixels {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// Their product.
        pixels: f64,
        /// The cap.
        cap: f64,
    },
    /// A bad `[frames]` setting.
    #[error("{0}")]
    Config(String),
    /// The dictionary is unknown or a marker's id is not in it.
    #[error(transparent)]
    Marker(#[from] MarkerError),
}

/// The most pixels of one frame: what `tagtwin_io`'s image readers take
/// (`MAX_IMAGE_PIXELS`), so every frame written can be read back.
pub const MAX_FRAME_PIXELS: u64 = 1 << 27;

/// The most frames of one scan by default (`simulate --max-frames`).
pub const DEFAULT_MAX_FRAMES: usize = 100_000;

/// An upper bound on the number of [`image_times`] of `trajectory`
/// (`span · rate_hz + 1`), without allocating them.
pub fn image_count(trajectory: &Trajectory, cfg: &FrameRenderConfig) -> f64 {
    match trajectory.span_s() {
        Some((t0, t1)) if cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0 => {
            ((t1 - t0).max(0.0) * cfg.rate_hz).floor() + 1.0
        }
        _ => 0.0,
    }
}

/// The image times of a scan: `k / rate_hz` for every `k >= 0` at which
/// `trajectory` has a pose.
pub fn image_times(trajectory: &Trajectory, cfg: &FrameRenderConfig) -> Vec<f64> {
    let Some((t0, t1)) = trajectory.span_s() else {
        return Vec::new();
    };
    if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0) {
        return Vec::new();
    }
    let k0 = (t0 * cfg.rate_hz - 1e-9).ceil().max(0.0) as u64;
    let k1 = (t1 * cfg.rate_hz + 1e-9).floor();
    if k1 < k0 as f64 {
        return Vec::new();
    }
    (k0..=k1 as u64)
        .map(|k| k as f64 / cfg.rate_hz)
        .filter(|t| trajectory.interpolate(*t).is_some())
        .collect()
}

/// `T_WM` of a scene marker (its rotation is stored `qx qy qz qw`).
pub fn world_from_marker(m: &SceneMarker) -> Pose {
    Pose::from_parts(
        Translation3::from(Vector3::from(m.position)),
        UnitQuaternion::from_quaternion(Quaternion::from(Vector4::from(m.rotation))),
    )
}

/// Renders the camera images of one scenario (see the module doc). Built
/// once; [`ImageRenderer::render`] takes `&self`, so images can be
/// rendered in parallel.
#[derive(Clone, Debug)]
pub struct ImageRenderer {
    camera: Camera,
    cfg: FrameRenderConfig,
    seed: u64,
    /// The most frames [`ImageRenderer::max_frames`] lets a scan have.
    max_frames: usize,
    markers: Vec<Marker>,
    surfaces: Vec<Surface>,
    /// Undistorted normalised coordinates of the integer pixel grid from
    /// `(-1, -1)` to `(width, height)`, row-major.
    rays: Vec<[f64; 2]>,
    /// Per tile (row-major), the bounds of its samples' undistorted
    /// coordinates.
    tiles: Vec<[f64; 4]>,
    /// Per pixel, the vignetting factor (empty when off).
    vignette: Vec<f32>,
    /// The lamp, `W`, and the distance at which it gives unit light.
    lamp: Point3<f64>,
    lamp_ref_m: f64,
    /// Standard normal draws.
    normals: Vec<f32>,
    /// Phases of the exposure drift.
    drift_phase: [f64; 2],
}

/// Periods of the two sines of the auto-exposure drift, s.
const DRIFT_PERIODS_S: [f64; 2] = [7.3, 2.9];

impl ImageRenderer {
    /// A renderer of `scenario`'s camera images with `cfg`; `seed` keys the
    /// products, the paper, the exposure drift and the noise.
    pub fn new(
        scenario: &Scenario,
        cfg: &FrameRenderConfig,
        seed: u64,
    ) -> Result<Self, ImageError> {
        cfg.validate().map_err(ImageError::Config)?;
        let camera = scenario
            .camera
            .clone()
            .ok_or_else(|| ImageError::NoCamera(scenario.name.clone()))?;
        let good = |v: f64| v.is_finite() && v > 0.0;
        if camera.width < TILE_PX
            || camera.height < TILE_PX
            || !good(camera.fx)
            || !good(camera.fy)
            || !camera.cx.is_finite()
            || !camera.cy.is_finite()
        {
            return Err(ImageError::BadCamera {
                width: camera.width,
                height: camera.height,
                fx: camera.fx,
                fy: camera.fy,
            });
        }
        let pixels = u64::from(camera.width) * u64::from(camera.height);
        if pixels > MAX_FRAME_PIXELS {
            return Err(ImageError::TooManyPixels {
                width: camera.width,
                height: camera.height,
                pixels: pixels as f64,
                cap: MAX_FRAME_PIXELS as f64,
            });
        }
        let dict = Dictionary::named(camera.dictionary.as_deref().unwrap_or(DEFAULT_DICTIONARY))?;
        let markers: Vec<Marker> = scenario
            .scene
            .markers
            .iter()
            .map(|m| Marker {
                id: m.id,
                world_from_marker: world_from_marker(m),
                size_m: m.size_m,
            })
            .collect();
        let mut surfaces = scene_surfaces(&scenario.scene, seed);
        for m in &markers {
            surfaces.push(label_surface(m, &dict, seed)?);
        }
        for m in distractors(&markers, cfg.distractor_markers, dict.len(), seed) {
            surfaces.push(label_surface(&m, &dict, seed)?);
        }
        surfaces.extend(occluders(&scenario.scene, cfg.occluders, seed));
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut rays = Vec::with_capacity((w + 2) * (h + 2));
        for y in -1..=h as i64 {
            for x in -1..=w as i64 {
                let r = pixel_ray(&camera, x as f64, y as f64);
                rays.push([r.x, r.y]);
            }
        }
        let (tw, th) = (w.div_ceil(TILE_PX as usize), h.div_ceil(TILE_PX as usize));
        let mut tiles = Vec::with_capacity(tw * th);
        for ty in 0..th {
            for tx in 0..tw {
                let (x0, y0) = (tx * TILE_PX as usize, ty * TILE_PX as usize);
                let (x1, y1) = (
                    (x0 + TILE_PX as usize).min(w),
                    (y0 + TILE_PX as usize).min(h),
                );
                // Samples of pixels x0..x1 lie within grid points x0 - 1
                // ..= x1 (table columns x0 ..= x1 + 1).
                let mut b = [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ];
                for gy in y0..=y1 + 1 {
                    for gx in x0..=x1 + 1 {
                        let [rx, ry] = rays[gy * (w + 2) + gx];
                        b = [b[0].min(rx), b[1].min(ry), b[2].max(rx), b[3].max(ry)];
                    }
                }
                tiles.push(b);
            }
        }
        let vignette = if cfg.vignetting > 0.0 {
            let (hx, hy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
            let r2max = hx * hx + hy * hy;
            (0..h)
                .flat_map(|y| {
                    (0..w).map(move |x| {
                        let (dx, dy) = (x as f64 - hx, y as f64 - hy);
                        (1.0 - cfg.vignetting * (dx * dx + dy * dy) / r2max) as f32
                    })
                })
                .collect()
        } else {
            Vec::new()
        };
        let (lamp, lamp_ref_m) = lamp(&scenario.scene);
        let normals = (0..NORMALS as u64)
            .map(|i| noise::normal(noise::key(0x6a55, &[i])) as f32)
            .collect();
        let phase =
            |i: u64| std::f64::consts::TAU * noise::uniform(noise::key(seed, &[STREAM_LOOK, i]));
        Ok(ImageRenderer {
            camera,
            cfg: *cfg,
            seed,
            max_frames: DEFAULT_MAX_FRAMES,
            markers,
            surfaces,
            rays,
            tiles,
            vignette,
            lamp,
            lamp_ref_m,
            normals,
            drift_phase: [phase(0), phase(1)],
        })
    }

    /// The camera the images are taken with.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The markers drawn, with their true `T_WM`.
    pub fn markers(&self) -> &[Marker] {
        &self.markers
    }

    /// The settings.
    pub fn config(&self) -> &FrameRenderConfig {
        &self.cfg
    }

    /// This renderer with a cap of `n` frames per scan (default
    /// [`DEFAULT_MAX_FRAMES`]).
    pub fn with_max_frames(mut self, n: usize) -> Self {
        self.max_frames = n;
        self
    }

    /// The most frames of one scan: a scan whose [`image_count`] is larger
    /// is refused before anything is rendered.
    pub fn max_frames(&self) -> usize {
        self.max_frames
    }

    /// The auto-exposure gain at `time_s`: `1 + exposure_variation s(t)`,
    /// `s` the mean of two sines (periods 7.3 s and 2.9 s, phases from the
    /// seed).
    pub fn gain(&self, time_s: f64) -> f64 {
        let s: f64 = DRIFT_PERIODS_S
            .iter()
            .zip(&self.drift_phase)
            .map(|(p, ph)| (std::f64::consts::TAU * time_s / p + ph).sin())
            .sum::<f64>()
            / 2.0;
        1.0 + self.cfg.exposure_variation * s
    }

    /// Image `image_index` at `time_s` (the middle of its exposure), with
    /// the device at `pose_at(t)` (`T_WD`; the renderer applies the
    /// camera's `T_DC`). `None` when `pose_at(time_s)` is `None`; a sample
    /// time within the exposure without a pose uses the image time's.
    pub fn render(
        &self,
        image_index: usize,
        time_s: f64,
        pose_at: impl Fn(f64) -> Option<Pose>,
    ) -> Option<GrayImage> {
        let t_dc = self.camera.device_from_camera;
        let mid = pose_at(time_s)?;
        let n = self.cfg.supersampling.max(1) as usize;
        let slots = n * n;
        let mut eyes = vec![Eye::new(&(mid * t_dc))];
        for j in 0..slots {
            let dt = ((j as f64 + 0.5) / slots as f64 - 0.5) * self.cfg.exposure_s;
            let pose = pose_at(time_s + dt).unwrap_or(mid);
            eyes.push(Eye::new(&(pose * t_dc)));
        }
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let lists = self.tile_lists(&eyes);
        let tw = w.div_ceil(TILE_PX as usize);
        let tile_of = |x: usize, y: usize| (y / TILE_PX as usize) * tw + x / TILE_PX as usize;
        // Pass 1: pixel centres at the image time.
        let mut value = vec![0f32; w * h];
        let mut id = vec![0u32; w * h];
        for y in 0..h {
            for x in 0..w {
                let [rx, ry] = self.rays[(y + 1) * (w + 2) + x + 1];
                let (v, s) = self.sample(&eyes[0], &lists[tile_of(x, y)], rx, ry);
                value[y * w + x] = v;
                id[y * w + x] = s;
            }
        }
        // Pass 2: the pixels with detail, grown by half the motion blur.
        if slots > 1 || self.cfg.exposure_s > 0.0 {
            let mut edge = edges(&value, &id, w, h, EDGE_LEVELS);
            let grow = (self.blur_px(&eyes, &lists, tw) / 2.0).ceil() as usize;
            if grow > 0 {
                let strong = edges(&value, &id, w, h, STRONG_EDGE_LEVELS);
                let grown = dilate(&strong, w, h, grow.min(8));
                edge.iter_mut().zip(grown).for_each(|(e, g)| *e |= g);
            }
            let offsets: Vec<f64> = (0..n).map(|a| (a as f64 + 0.5) / n as f64 - 0.5).collect();
            let slot_key = noise::key(self.seed, &[STREAM_SLOTS, image_index as u64]);
            for y in 0..h {
                for x in 0..w {
                    let i = y * w + x;
                    if !edge[i] {
                        continue;
                    }
                    let list = &lists[tile_of(x, y)];
                    let turn = (noise::mix(slot_key ^ i as u64) % slots as u64) as usize;
                    let mut sum = 0f32;
                    for b in 0..n {
                        for a in 0..n {
                            let [rx, ry] =
                                self.ray_at(x as f64 + offsets[a], y as f64 + offsets[b]);
                            let eye = &eyes[1 + (b * n + a + turn) % slots];
                            sum += self.sample(eye, list, rx, ry).0;
                        }
                    }
                    value[i] = sum / slots as f32;
                }
            }
        }
        if self.cfg.defocus_sigma_px > 0.0 {
            gaussian_blur(&mut value, w, h, self.cfg.defocus_sigma_px);
        }
        Some(self.expose(value, image_index, time_s))
    }

    /// The candidate surfaces of every tile for any of `eyes`, nearest
    /// first by their least depth: ordinary surfaces, then labels.
    fn tile_lists(&self, eyes: &[Eye]) -> Vec<TileList> {
        let mut boxes: Vec<(usize, [f64; 4], f64)> = self
            .surfaces
            .iter()
            .enumerate()
            .filter(|(_, s)| {
                // A box face turned away from every eye is never the
                // nearest hit.
                s.facing
                    .is_none_or(|(c, n)| eyes.iter().any(|e| (e.origin - c).dot(&n) > 0.0))
            })
            .filter_map(|(i, s)| {
                eyes.iter()
                    .filter_map(|e| e.plane_bounds(&s.bounds))
                    .reduce(|(a, za), (b, zb)| {
                        (
                            [
                                a[0].min(b[0]),
                                a[1].min(b[1]),
                                a[2].max(b[2]),
                                a[3].max(b[3]),
                            ],
                            za.min(zb),
                        )
                    })
                    .map(|(b, z)| (i, b, z))
            })
            .collect();
        boxes.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
        self.tiles
            .iter()
            .map(|t| {
                let mut list = TileList::default();
                for &(i, b, z) in &boxes {
                    if b[0] > t[2] || b[2] < t[0] || b[1] > t[3] || b[3] < t[1] {
                        continue;
                    }
                    if matches!(self.surfaces[i].print, Print::Label(_)) {
                        list.labels.push(DepthBound {
                            surface: i,
                            z_min: z,
                        });
                    } else {
                        list.solid.push(DepthBound {
                            surface: i,
                            z_min: z,
                        });
                    }
                }
                list
            })
            .collect()
    }

    /// The undistorted normalised coordinates of pixel position `(u, v)`,
    /// bilinear in the table.
    fn ray_at(&self, u: f64, v: f64) -> [f64; 2] {
        let w = self.camera.width as usize + 2;
        let (gu, gv) = (u + 1.0, v + 1.0);
        let (i0, j0) = (gu.floor(), gv.floor());
        let (fx, fy) = (gu - i0, gv - j0);
        let (i0, j0) = (i0 as usize, j0 as usize);
        let at = |i: usize, j: usize| self.rays[j * w + i];
        let (a, b, c, d) = (
            at(i0, j0),
            at(i0 + 1, j0),
            at(i0, j0 + 1),
            at(i0 + 1, j0 + 1),
        );
        let lerp = |k: usize| {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bot = c[k] + (d[k] - c[k]) * fx;
            top + (bot - top) * fy
        };
        [lerp(0), lerp(1)]
    }

    /// The nearest hit of the ray `(rx, ry, 1)` (in `C`) from `eye`
    /// among `list`: labels win over surfaces up to [`LABEL_PROUD_M`]
    /// behind them.
    fn cast(&self, eye: &Eye, list: &TileList, dir: &Vector3<f64>) -> Option<Hit> {
        let shape = |i: usize| &self.surfaces[i].shape;
        let solid = trace::nearest(&list.solid, shape, &eye.origin, dir, 1e-6, f64::INFINITY);
        if list.labels.is_empty() {
            return solid;
        }
        let t_max = solid.map_or(f64::INFINITY, |h| h.t + LABEL_PROUD_M);
        trace::nearest(&list.labels, shape, &eye.origin, dir, 1e-6, t_max).or(solid)
    }

    /// One sample: its level (albedo under the light) and `1 +` the
    /// surface index (0: nothing).
    fn sample(&self, eye: &Eye, list: &TileList, rx: f64, ry: f64) -> (f32, u32) {
        let dir = eye.r_wc * Vector3::new(rx, ry, 1.0);
        let Some(hit) = self.cast(eye, list, &dir) else {
            return (VOID_LEVEL, 0);
        };
        let i = hit.surface;
        let p = eye.origin + dir * hit.t;
        let level = self.surfaces[i].print.level(&p, &hit.normal);
        (level * self.light(&p, &hit.normal), i as u32 + 1)
    }

    /// The light at `p` on a surface of normal `n`: `1 - g + g lamp`, the
    /// lamp's share `g = light_gradient` falling off with the squared
    /// distance (1 at the reference distance) and as `0.25 + 0.75 |cos|`.
    fn light(&self, p: &Point3<f64>, n: &Vector3<f64>) -> f32 {
        let g = self.cfg.light_gradient;
        if g == 0.0 {
            return 1.0;
        }
        let d = self.lamp - p;
        let d2 = d.norm_squared().max(1e-6);
        let cos = (n.dot(&d) / d2.sqrt()).abs();
        let lamp = (self.lamp_ref_m * self.lamp_ref_m / d2) * (0.25 + 0.75 * cos);
        (1.0 - g + g * lamp.min(2.0)) as f32
    }

    /// The largest motion of a scene point in the image over the exposure,
    /// pixels, from a coarse grid of pixel centres.
    fn blur_px(&self, eyes: &[Eye], lists: &[TileList], tw: usize) -> f64 {
        if eyes.len() < 3 {
            return 0.0;
        }
        let (first, last) = (&eyes[1], &eyes[eyes.len() - 1]);
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let mut most: f64 = 0.0;
        for y in (0..h).step_by(40) {
            for x in (0..w).step_by(40) {
                let [rx, ry] = self.rays[(y + 1) * (w + 2) + x + 1];
                let list = &lists[(y / TILE_PX as usize) * tw + x / TILE_PX as usize];
                let dir = eyes[0].r_wc * Vector3::new(rx, ry, 1.0);
                let Some(hit) = self.cast(&eyes[0], list, &dir) else {
                    continue;
                };
                let p = eyes[0].origin + dir * hit.t;
                let px = |e: &Eye| {
                    self.camera
                        .project(&Point3::from(e.r_wc.transpose() * (p - e.origin)))
                };
                if let (Some(a), Some(b)) = (px(first), px(last)) {
                    most = most.max((a - b).norm());
                }
            }
        }
        most * slots_span(eyes.len() - 1)
    }

    /// Vignetting, exposure, noise and 8 bits.
    fn expose(&self, value: Vec<f32>, image_index: usize, time_s: f64) -> GrayImage {
        let gain = EXPOSURE * self.gain(time_s) as f32;
        let sigma = self.cfg.noise_sigma as f32;
        let key = noise::key(self.seed, &[STREAM_NOISE, image_index as u64]);
        let data = value
            .into_iter()
            .enumerate()
            .map(|(i, v)| {
                let vig = self.vignette.get(i).copied().unwrap_or(1.0);
                let mut v = v * gain * vig;
                if sigma > 0.0 {
                    let z = self.normals[(noise::mix(key ^ i as u64) as usize) & (NORMALS - 1)];
                    v += sigma * (1.0 + v.max(0.0) / 255.0).sqrt() * z;
                }
                v.round().clamp(0.0, 255.0) as u8
            })
            .collect();
        GrayImage {
            width: self.camera.width,
            height: self.camera.height,
            data,
        }
    }
}

/// The exposure's share spanned from the first to the last of `slots`
/// time slots (the blur is measured between them).
fn slots_span(slots: usize) -> f64 {
    if slots < 2 {
        1.0
    } else {
        slots as f64 / (slots as f64 - 1.0)
    }
}

/// Candidate surfaces of a tile with their least depths, nearest first.
#[derive(Clone, Debug, Default)]
struct TileList {
    solid: Vec<DepthBound>,
    labels: Vec<DepthBound>,
}
