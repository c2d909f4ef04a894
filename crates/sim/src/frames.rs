//! The camera frames of a marker scan (`tagtwin simulate --frames`): the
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
//! renderer on the integer pixel grid ([`FrameRenderer::new`]) and
//! interpolated bilinearly for sub-pixel samples (an error below 1e-4 px
//! for the presets' lenses). Surfaces are culled per 16 x 16-pixel tile by
//! their bounding boxes projected in the undistorted plane (clipped at the
//! camera's near plane), where straight edges stay straight.
//!
//! Sampling: one sample at every pixel centre at the frame time; where a
//! pixel differs from a 4-neighbour by its surface or by more than 16
//! levels (edges, marker cells, prints), grown by half the motion blur, the
//! pixel is the mean of `supersampling^2` samples on a regular grid, each
//! at its own time within the exposure (centred on the frame time, a
//! per-pixel rotation of the time slots), so moving edges smear as in a
//! real exposure. Then: Gaussian defocus, the lamp (`light_gradient` of the
//! light from a lamp above and to the left of the fixtures, falling off
//! with distance squared and incidence), vignetting, the auto-exposure gain
//! (smooth in time), shot and read noise, rounding to 8 bits. Every draw is
//! keyed by (seed, stream, frame, pixel): the same seed gives the same
//! image, whatever the thread that renders it.
//!
//! ```
//! use tagtwin_sim::frames::{FrameRenderConfig, FrameRenderer, frame_times};
//! let sc = tagtwin_sim::preset("shelf-markers", 1).unwrap();
//! let cfg = FrameRenderConfig { supersampling: 1, ..FrameRenderConfig::default() };
//! let renderer = FrameRenderer::new(&sc, &cfg, 1).unwrap();
//! let img = renderer.render(0, 10.0, |t| Some(sc.motion.pose(t))).unwrap();
//! assert_eq!((img.width, img.height), (1280, 720));
//! ```

use nalgebra::{Matrix3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3, Vector4};
use tagtwin_core::{Camera, GrayImage, Marker, Pose, Trajectory};
use tagtwin_markers::{Dictionary, MarkerError};

pub use crate::config::FrameRenderConfig;
use crate::mapping::{BoxShape, ClippedPlane, RectShape, ShapeHit};
use crate::noise;
use crate::render::{
    Form, Pattern, box_bounds, cell_noise, ifloor, is_up, nearest_form, pixel_ray,
};
use crate::scene::{Scenario, Scene, SceneMarker};

/// Key stream of the products.
const STREAM_PRODUCTS: u64 = 0xf0d;
/// Key stream of the sensor noise.
const STREAM_NOISE: u64 = 0xf1e;
/// Key stream of the time slots of a pixel's samples.
const STREAM_SLOTS: u64 = 0xf5a;
/// Key stream of the auto-exposure drift and the paper of the markers.
const STREAM_LOOK: u64 = 0xf10;
/// The dictionary when the camera names none.
pub const DEFAULT_DICTIONARY: &str = "DICT_4X4_50";
/// Side of the culling tiles, pixels.
const TILE_PX: u32 = 8;
/// Depth of the near plane the culling clips at, m.
const NEAR_M: f64 = 1e-3;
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
const BOARD_M: f64 = 0.018;
/// Height of the walls, m.
const WALL_HEIGHT_M: f64 = 3.0;
/// Standard normals drawn once, indexed by a key per pixel.
const NORMALS: usize = 1 << 16;

/// Why frames cannot be rendered.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum FrameError {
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
    /// A bad `[frames]` setting.
    #[error("{0}")]
    Config(String),
    /// The dictionary is unknown or a marker's id is not in it.
    #[error(transparent)]
    Marker(#[from] MarkerError),
}

/// The frame times of a scan: `k / rate_hz` for every `k >= 0` at which
/// `trajectory` has a pose.
pub fn frame_times(trajectory: &Trajectory, cfg: &FrameRenderConfig) -> Vec<f64> {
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

/// How a product's face across its board is printed.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Design {
    Plain,
    /// Horizontal bands of `period_m`, `duty` of them ink.
    Stripes {
        period_m: f64,
        duty: f64,
    },
    /// A dark rectangle `[x0, z0, x1, z1]` (face coordinates, m).
    Logo {
        rect: [f64; 4],
    },
    /// A dark frame of `width_m` around the rectangle, light inside.
    Frame {
        rect: [f64; 4],
        width_m: f64,
    },
    /// Vertical bars of random widths in the rectangle.
    Barcode {
        rect: [f64; 4],
        key: u64,
    },
    /// A checker of `cell_m` in the rectangle.
    Checker {
        rect: [f64; 4],
        cell_m: f64,
    },
}

fn inside(r: &[f64; 4], x: f64, z: f64) -> bool {
    x >= r[0] && x <= r[2] && z >= r[1] && z <= r[3]
}

impl Design {
    /// Whether the face point `(x, z)` (from the face's centre, m) is ink.
    fn ink(&self, x: f64, z: f64) -> bool {
        match *self {
            Design::Plain => false,
            Design::Stripes { period_m, duty } => (z / period_m).rem_euclid(1.0) < duty,
            Design::Logo { rect } => inside(&rect, x, z),
            Design::Frame { rect, width_m } => {
                inside(&rect, x, z)
                    && !inside(
                        &[
                            rect[0] + width_m,
                            rect[1] + width_m,
                            rect[2] - width_m,
                            rect[3] - width_m,
                        ],
                        x,
                        z,
                    )
            }
            Design::Barcode { rect, key } => {
                inside(&rect, x, z) && cell_noise(key, &[ifloor(x / 0.0012)]) > 0.1
            }
            Design::Checker { rect, cell_m } => {
                inside(&rect, x, z) && (ifloor(x / cell_m) + ifloor(z / cell_m)).rem_euclid(2) == 0
            }
        }
    }
}

/// A marker as printed: its frame in `W`, the cells and the paper.
#[derive(Clone, Debug, PartialEq)]
struct Label {
    center: Point3<f64>,
    /// Marker x and y in `W`.
    ex: Vector3<f64>,
    ey: Vector3<f64>,
    half_m: f64,
    cell_m: f64,
    /// Bits per side (`n`); the marker is `n + 2` cells with its border.
    n: usize,
    /// Row-major from the top left, `true` white.
    bits: Vec<bool>,
    black: f32,
    white: f32,
}

impl Label {
    fn level(&self, p: &Point3<f64>) -> f32 {
        let d = p - self.center;
        let cx = ifloor((d.dot(&self.ex) + self.half_m) / self.cell_m);
        let cy = ifloor((self.half_m - d.dot(&self.ey)) / self.cell_m);
        let m = self.n as i64 + 2;
        if cx < 0 || cy < 0 || cx >= m || cy >= m {
            return self.white;
        }
        if cx == 0 || cy == 0 || cx == m - 1 || cy == m - 1 {
            return self.black;
        }
        if self.bits[(cy as usize - 1) * self.n + (cx as usize - 1)] {
            self.white
        } else {
            self.black
        }
    }
}

/// How a surface is printed.
#[derive(Clone, Debug, PartialEq)]
enum Print {
    /// A grey level varied by a pattern.
    Pattern { level: f32, pattern: Pattern },
    /// A product: `level`, its faces across `across` (unit, horizontal)
    /// printed with `design` in `ink` around `center`.
    Product {
        level: f32,
        ink: f32,
        center: Point3<f64>,
        along: Vector3<f64>,
        across: Vector3<f64>,
        design: Design,
    },
    /// A marker's label.
    Label(Box<Label>),
}

impl Print {
    /// The albedo at `p` (normal `n`), 8-bit levels.
    fn level(&self, p: &Point3<f64>, n: &Vector3<f64>) -> f32 {
        match self {
            Print::Pattern { level, pattern } => level + pattern.delta(p) as f32,
            Print::Product {
                level,
                ink,
                center,
                along,
                across,
                design,
            } => {
                if n.dot(across).abs() < 0.9 {
                    // Sides and top: the carton, a little darker.
                    return level * 0.85;
                }
                let d = p - center;
                if design.ink(d.dot(along), d.z) {
                    *ink
                } else {
                    *level
                }
            }
            Print::Label(l) => l.level(p),
        }
    }
}

/// A surface to draw.
#[derive(Clone, Debug, PartialEq)]
struct Surface {
    form: Form,
    print: Print,
    /// Axis-aligned bounds in `W`.
    bounds: ([f64; 3], [f64; 3]),
    /// A point and the outward normal of a face of a closed box: only seen
    /// from its outer side.
    facing: Option<(Point3<f64>, Vector3<f64>)>,
}

/// The faces of a box as surfaces (a ray's nearest hit on a box is on one
/// of them; each is culled on its own): one-sided for a closed box, seen
/// from both sides when faces are `open`.
fn box_faces(
    center: [f64; 3],
    size: [f64; 3],
    yaw: f64,
    open: [bool; 6],
    print: Print,
) -> impl Iterator<Item = Surface> {
    let closed = !open.iter().any(|o| *o);
    BoxShape::new(center, size, yaw, open)
        .faces()
        .into_iter()
        .map(move |face| Surface {
            bounds: face.bounds(),
            facing: closed.then(|| face.plane()),
            form: Form::Rect(face),
            print: print.clone(),
        })
}

/// A camera pose as the casting loop uses it.
#[derive(Clone, Copy, Debug)]
struct Eye {
    origin: Point3<f64>,
    /// `R_WC`.
    r_wc: Matrix3<f64>,
}

impl Eye {
    fn new(world_from_camera: &Pose) -> Self {
        Eye {
            origin: Point3::from(world_from_camera.translation.vector),
            r_wc: *world_from_camera.rotation.to_rotation_matrix().matrix(),
        }
    }

    /// The bounding box `[x0, y0, x1, y1]` in the undistorted image plane
    /// of the part of the box `[lo, hi]` in front of the near plane, and
    /// the least depth of the box (0 when it reaches behind the camera);
    /// `None` when it is all behind.
    fn plane_bounds(&self, (lo, hi): &([f64; 3], [f64; 3])) -> Option<([f64; 4], f64)> {
        let r_cw = self.r_wc.transpose();
        let corner = |k: usize| {
            let p = Point3::new(
                if k & 1 == 0 { lo[0] } else { hi[0] },
                if k & 2 == 0 { lo[1] } else { hi[1] },
                if k & 4 == 0 { lo[2] } else { hi[2] },
            );
            r_cw * (p - self.origin)
        };
        let c: Vec<Vector3<f64>> = (0..8).map(corner).collect();
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut add = |p: &Vector3<f64>| {
            let (x, y) = (p.x / p.z, p.y / p.z);
            b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
        };
        for p in c.iter().filter(|p| p.z >= NEAR_M) {
            add(p);
        }
        // Where the box's edges cross the near plane.
        for k in 0..8 {
            for bit in [1, 2, 4] {
                if k & bit == 0 {
                    let (a, e) = (c[k], c[k | bit]);
                    if (a.z - NEAR_M) * (e.z - NEAR_M) < 0.0 {
                        let s = (NEAR_M - a.z) / (e.z - a.z);
                        add(&(a + (e - a) * s));
                    }
                }
            }
        }
        let z_min = c.iter().map(|p| p.z).fold(f64::INFINITY, f64::min).max(0.0);
        b[0].is_finite().then_some((b, z_min))
    }
}

/// Renders the camera frames of one scenario (see the module doc). Built
/// once; [`FrameRenderer::render`] takes `&self`, so frames can be
/// rendered in parallel.
#[derive(Clone, Debug)]
pub struct FrameRenderer {
    camera: Camera,
    cfg: FrameRenderConfig,
    seed: u64,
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

impl FrameRenderer {
    /// A renderer of `scenario`'s camera frames with `cfg`; `seed` keys the
    /// products, the paper, the exposure drift and the noise.
    pub fn new(
        scenario: &Scenario,
        cfg: &FrameRenderConfig,
        seed: u64,
    ) -> Result<Self, FrameError> {
        cfg.validate().map_err(FrameError::Config)?;
        let camera = scenario
            .camera
            .clone()
            .ok_or_else(|| FrameError::NoCamera(scenario.name.clone()))?;
        let good = |v: f64| v.is_finite() && v > 0.0;
        if camera.width < TILE_PX
            || camera.height < TILE_PX
            || !good(camera.fx)
            || !good(camera.fy)
            || !camera.cx.is_finite()
            || !camera.cy.is_finite()
        {
            return Err(FrameError::BadCamera {
                width: camera.width,
                height: camera.height,
                fx: camera.fx,
                fy: camera.fy,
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
        Ok(FrameRenderer {
            camera,
            cfg: *cfg,
            seed,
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

    /// The camera the frames are taken with.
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

    /// Frame `frame_index` at `time_s` (the middle of its exposure), with
    /// the device at `pose_at(t)` (`T_WD`; the renderer applies the
    /// camera's `T_DC`). `None` when `pose_at(time_s)` is `None`; a sample
    /// time within the exposure without a pose uses the frame time's.
    pub fn render(
        &self,
        frame_index: usize,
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
        // Pass 1: pixel centres at the frame time.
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
            let slot_key = noise::key(self.seed, &[STREAM_SLOTS, frame_index as u64]);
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
        Some(self.expose(value, frame_index, time_s))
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
                        list.labels.push((i, z));
                    } else {
                        list.solid.push((i, z));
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

    /// The nearest hit of the ray `(rx, ry, 1)` (camera frame) from `eye`
    /// among `list`: labels win over surfaces up to [`LABEL_PROUD_M`]
    /// behind them.
    fn cast<'a>(
        &'a self,
        eye: &Eye,
        list: &'a TileList,
        dir: &Vector3<f64>,
    ) -> Option<(ShapeHit, usize)> {
        let forms = |l: &'a [(usize, f64)]| l.iter().map(|&(i, z)| (i, &self.surfaces[i].form, z));
        let solid = nearest_form(forms(&list.solid), &eye.origin, dir, 1e-6, f64::INFINITY);
        if list.labels.is_empty() {
            return solid;
        }
        let t_max = solid.map_or(f64::INFINITY, |(h, _)| h.t + LABEL_PROUD_M);
        nearest_form(forms(&list.labels), &eye.origin, dir, 1e-6, t_max).or(solid)
    }

    /// One sample: its level (albedo under the light) and `1 +` the
    /// surface index (0: nothing).
    fn sample(&self, eye: &Eye, list: &TileList, rx: f64, ry: f64) -> (f32, u32) {
        let dir = eye.r_wc * Vector3::new(rx, ry, 1.0);
        let Some((hit, i)) = self.cast(eye, list, &dir) else {
            return (VOID_LEVEL, 0);
        };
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
                let Some((hit, _)) = self.cast(&eyes[0], list, &dir) else {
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
    fn expose(&self, value: Vec<f32>, frame_index: usize, time_s: f64) -> GrayImage {
        let gain = EXPOSURE * self.gain(time_s) as f32;
        let sigma = self.cfg.noise_sigma as f32;
        let key = noise::key(self.seed, &[STREAM_NOISE, frame_index as u64]);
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
    solid: Vec<(usize, f64)>,
    labels: Vec<(usize, f64)>,
}

/// Pixels that differ from a 4-neighbour by surface or by more than
/// `levels`.
fn edges(value: &[f32], id: &[u32], w: usize, h: usize, levels: f32) -> Vec<bool> {
    let mut edge = vec![false; w * h];
    let differ = |a: usize, b: usize| id[a] != id[b] || (value[a] - value[b]).abs() > levels;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if x + 1 < w && differ(i, i + 1) {
                edge[i] = true;
                edge[i + 1] = true;
            }
            if y + 1 < h && differ(i, i + w) {
                edge[i] = true;
                edge[i + w] = true;
            }
        }
    }
    edge
}

/// `mask` grown by `r` pixels (a square), rows then columns.
fn dilate(mask: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    let mut rows = vec![false; w * h];
    for y in 0..h {
        let (line, out) = (&mask[y * w..(y + 1) * w], &mut rows[y * w..(y + 1) * w]);
        for x in (0..w).filter(|&x| line[x]) {
            out[x.saturating_sub(r)..(x + r + 1).min(w)].fill(true);
        }
    }
    let mut out = vec![false; w * h];
    for y in 0..h {
        let dst = &mut out[y * w..(y + 1) * w];
        for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
            for (o, m) in dst.iter_mut().zip(&rows[yy * w..(yy + 1) * w]) {
                *o |= *m;
            }
        }
    }
    out
}

/// A separable Gaussian blur of `sigma` pixels (radius 3 sigma), borders
/// clamped.
fn gaussian_blur(img: &mut [f32], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as usize;
    let mut k: Vec<f32> = (0..=2 * r)
        .map(|i| {
            let d = i as f64 - r as f64;
            (-d * d / (2.0 * sigma * sigma)).exp() as f32
        })
        .collect();
    let sum: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= sum);
    // Rows: through a copy padded with the edge values.
    let mut padded = vec![0f32; w + 2 * r];
    let mut tmp = vec![0f32; w * h];
    for y in 0..h {
        let row = &img[y * w..(y + 1) * w];
        padded[..r].fill(row[0]);
        padded[r..r + w].copy_from_slice(row);
        padded[r + w..].fill(row[w - 1]);
        for (x, out) in tmp[y * w..(y + 1) * w].iter_mut().enumerate() {
            *out = k.iter().zip(&padded[x..]).map(|(a, b)| a * b).sum();
        }
    }
    // Columns: whole rows at a time.
    for y in 0..h {
        let out = &mut img[y * w..(y + 1) * w];
        out.fill(0.0);
        for (j, kv) in k.iter().enumerate() {
            let yy = (y + j).saturating_sub(r).min(h - 1);
            for (o, t) in out.iter_mut().zip(&tmp[yy * w..(yy + 1) * w]) {
                *o += kv * t;
            }
        }
    }
}

/// The lamp: above and in front of the fixtures' centre, to the left by
/// their half width (1 m in front, 1.2 m above); and its distance to that
/// centre (unit light there).
fn lamp(scene: &Scene) -> (Point3<f64>, f64) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for f in &scene.fixtures {
        let (a, b) = box_bounds(f.center, f.size, f.yaw_rad);
        lo = lo.inf(&Vector3::from(a));
        hi = hi.sup(&Vector3::from(b));
    }
    if !lo.x.is_finite() {
        let [x0, y0, x1, y1] = scene.floor;
        (lo, hi) = (Vector3::new(x0, y0, 0.0), Vector3::new(x1, y1, 1.5));
    }
    let c = Point3::from((lo + hi) / 2.0);
    let lamp = c + Vector3::new(-(hi.x - lo.x) / 2.0, -1.0, 1.2);
    (lamp, (lamp - c).norm())
}

fn pattern(level: f32, pattern: Pattern) -> Print {
    Print::Pattern { level, pattern }
}

/// Everything but the markers (see the module doc).
fn scene_surfaces(scene: &Scene, seed: u64) -> Vec<Surface> {
    let mut out = Vec::new();
    for f in &scene.fixtures {
        let kind = f.kind.to_ascii_lowercase();
        // Open across the shorter horizontal side, and at the bottom.
        let a = usize::from(f.size[0].abs() >= f.size[1].abs());
        let mut open = [false; 6];
        open[2 * a] = true;
        open[2 * a + 1] = true;
        open[4] = true;
        let (s, c) = f.yaw_rad.sin_cos();
        let print = if kind.contains("shelf") {
            pattern(150.0, Pattern::Grain { across: [-s, c] })
        } else {
            pattern(165.0, Pattern::Speckle)
        };
        out.extend(box_faces(f.center, f.size, f.yaw_rad, open, print));
    }
    let floor_z = scene.floor_height();
    let [x0, y0, x1, y1] = scene.floor;
    let top = floor_z + WALL_HEIGHT_M;
    let mut boards = 0u64;
    let mut walls: Vec<([f64; 3], [f64; 3])> = Vec::new();
    for r in &scene.reflectors {
        let n = Vector3::from(r.normal);
        match r.half_extent {
            // A board: its upper face (the lower one is the same board).
            Some(half) if n.z > 0.9 => {
                let u = Vector3::from(r.u);
                let yaw = u.y.atan2(u.x);
                let center = [r.origin[0], r.origin[1], r.origin[2] - BOARD_M / 2.0];
                let size = [2.0 * half[0], 2.0 * half[1], BOARD_M];
                let wood = pattern(
                    140.0,
                    Pattern::Grain {
                        across: [-u.y, u.x],
                    },
                );
                out.extend(box_faces(center, size, yaw, [false; 6], wood));
                products(scene, r.origin, u, half, seed, boards, &mut out);
                boards += 1;
            }
            Some(_) if n.z < -0.9 => {}
            Some(half) => {
                let rect = RectShape::new(r.origin, r.normal, r.u, half);
                out.push(Surface {
                    bounds: rect.bounds(),
                    form: Form::Rect(rect),
                    facing: None,
                    print: pattern(120.0, Pattern::Speckle),
                });
            }
            None if is_up(&r.normal) && (r.origin[2] - floor_z).abs() < 1e-9 => {}
            None => {
                let lo = [x0, y0, floor_z];
                let hi = [x1, y1, top];
                walls.push((r.origin, r.normal));
                out.push(Surface {
                    form: Form::Plane(ClippedPlane::new(r.origin, r.normal, lo, hi)),
                    print: pattern(205.0, Pattern::Speckle),
                    bounds: clip_box(r.origin, r.normal, lo, hi),
                    facing: None,
                });
            }
        }
    }
    if x1 > x0 && y1 > y0 {
        out.push(Surface {
            form: Form::Rect(RectShape::new(
                [(x0 + x1) / 2.0, (y0 + y1) / 2.0, floor_z],
                [0.0, 0.0, 1.0],
                [1.0, 0.0, 0.0],
                [(x1 - x0) / 2.0, (y1 - y0) / 2.0],
            )),
            print: pattern(110.0, Pattern::Checker { tile_m: 0.5 }),
            facing: None,
            bounds: ([x0, y0, floor_z], [x1, y1, floor_z]),
        });
        // The room's other walls: the floor's edges without a wall.
        let mid_z = floor_z + WALL_HEIGHT_M / 2.0;
        for (p, nrm) in [
            ([x0, (y0 + y1) / 2.0, mid_z], [1.0, 0.0, 0.0]),
            ([x1, (y0 + y1) / 2.0, mid_z], [-1.0, 0.0, 0.0]),
            ([(x0 + x1) / 2.0, y0, mid_z], [0.0, 1.0, 0.0]),
            ([(x0 + x1) / 2.0, y1, mid_z], [0.0, -1.0, 0.0]),
        ] {
            let taken = walls.iter().any(|(o, n)| {
                let n = Vector3::from(*n).normalize();
                n.dot(&Vector3::from(nrm)).abs() > 0.99
                    && (Vector3::from(p) - Vector3::from(*o)).dot(&n).abs() < 0.01
            });
            if taken {
                continue;
            }
            let (lo, hi) = clip_box(p, nrm, [x0, y0, floor_z], [x1, y1, top]);
            out.push(Surface {
                form: Form::Plane(ClippedPlane::new(p, nrm, lo, hi)),
                print: pattern(205.0, Pattern::Speckle),
                bounds: (lo, hi),
                facing: None,
            });
        }
    }
    out
}

/// The box `[lo, hi]` flattened onto an axis-aligned plane through `p`
/// (a wall's bounds); other planes keep the whole box.
fn clip_box(p: [f64; 3], n: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = (lo, hi);
    let nn = Vector3::from(n).normalize();
    for a in 0..3 {
        if nn[a].abs() > 1.0 - 1e-9 {
            lo[a] = p[a];
            hi[a] = p[a];
        }
    }
    (lo, hi)
}

/// Products on the board whose upper face is the rectangle at `origin`
/// with axis `u` and half extents `half`: boxes side by side along `u`,
/// set back from the front, as high as the space above allows.
fn products(
    scene: &Scene,
    origin: [f64; 3],
    u: Vector3<f64>,
    half: [f64; 2],
    seed: u64,
    board: u64,
    out: &mut Vec<Surface>,
) {
    let u = Vector3::new(u.x, u.y, 0.0).normalize();
    let v = Vector3::z().cross(&u);
    let o = Point3::from(origin);
    // Headroom: the nearest board above that overlaps this one.
    let above = scene
        .reflectors
        .iter()
        .filter(|r| r.half_extent.is_some() && r.normal[2] > 0.9)
        .map(|r| r.origin[2] - origin[2])
        .filter(|dz| *dz > 0.05)
        .fold(0.45_f64, f64::min);
    let max_h = (above - BOARD_M - 0.03).clamp(0.04, 0.35);
    let mut x = -half[0] + 0.02;
    let mut k = 0u64;
    while x < half[0] - 0.05 {
        let r = |i: u64| noise::uniform(noise::key(seed, &[STREAM_PRODUCTS, board, k, i]));
        let width = 0.05 + 0.13 * r(0);
        let gap = 0.005 + 0.04 * r(1);
        if x + width > half[0] - 0.01 {
            break;
        }
        let depth = (0.1 + 0.22 * r(2)).min(2.0 * half[1] - 0.06);
        let height = 0.04 + (max_h - 0.04) * (0.35 + 0.65 * r(3));
        let setback = 0.02 + 0.04 * r(4);
        let along = x + width / 2.0;
        let across = -half[1] + setback + depth / 2.0;
        let c = o + u * along + v * across + Vector3::z() * (height / 2.0);
        let size = [width, depth, height];
        let yaw = u.y.atan2(u.x);
        let level = (40.0 + 185.0 * r(5)) as f32;
        let ink = if level > 120.0 {
            (15.0 + 50.0 * r(6)) as f32
        } else {
            (170.0 + 60.0 * r(6)) as f32
        };
        let (hw, hh) = (width / 2.0, height / 2.0);
        let rect = [
            -hw * (0.3 + 0.6 * r(7)),
            -hh * (0.3 + 0.6 * r(8)),
            hw * (0.3 + 0.6 * r(9)),
            hh * (0.3 + 0.6 * r(10)),
        ];
        let design = match (r(11) * 6.0) as u32 {
            0 => Design::Plain,
            1 => Design::Stripes {
                period_m: 0.01 + 0.04 * r(12),
                duty: 0.2 + 0.5 * r(13),
            },
            2 => Design::Logo { rect },
            3 => Design::Frame {
                rect,
                width_m: 0.004 + 0.01 * r(12),
            },
            4 => Design::Barcode {
                rect: [rect[0], -hh * 0.8, rect[2], -hh * 0.4],
                key: noise::key(seed, &[STREAM_PRODUCTS, board, k, 99]),
            },
            _ => Design::Checker {
                rect,
                cell_m: 0.008 + 0.015 * r(12),
            },
        };
        let print = Print::Product {
            level,
            ink,
            center: c,
            along: u,
            across: v,
            design,
        };
        out.extend(box_faces(c.into(), size, yaw, [false; 6], print));
        x += width + gap;
        k += 1;
    }
}

/// The label of marker `m`: its printed pattern from `dict` with a quiet
/// zone of one cell, at `T_WM`.
fn label_surface(m: &Marker, dict: &Dictionary, seed: u64) -> Result<Surface, FrameError> {
    let bits = dict.marker_bits(m.id as usize)?;
    let n = dict.marker_size();
    let cell_m = m.size_m / (n as f64 + 2.0);
    let half_label = m.size_m / 2.0 + cell_m;
    let t = m.world_from_marker;
    let r = t.rotation;
    let (ex, ey, ez) = (r * Vector3::x(), r * Vector3::y(), r * Vector3::z());
    let center = Point3::from(t.translation.vector);
    let paper = |i: u64| noise::uniform(noise::key(seed, &[STREAM_LOOK, 10 + u64::from(m.id), i]));
    let rect = RectShape::new(center.into(), ez.into(), ex.into(), [half_label; 2]);
    Ok(Surface {
        bounds: rect.bounds(),
        form: Form::Rect(rect),
        facing: None,
        print: Print::Label(Box::new(Label {
            center,
            ex,
            ey,
            half_m: m.size_m / 2.0,
            cell_m,
            n,
            bits,
            black: (20.0 + 15.0 * paper(0)) as f32,
            white: (200.0 + 35.0 * paper(1)) as f32,
        })),
    })
}
