//! Scenario presets, each reproducing the setup of a paper.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use tagtwin_core::{Camera, Trajectory};
use tagtwin_rf::{ChannelPlan, PatchPattern, Reflector};

use crate::config::{DiffuseModel, LinkDraw, MultipathOrder, ReflectionModel, SimConfig};
use crate::noise;
use crate::scene::{
    Fixture, Motion, Scenario, Scene, SceneMarker, Segment, SegmentEnd, SimTag, TagSet,
    forward_antenna, look_at,
};

/// A preset's name and one-line summary.
pub struct PresetInfo {
    /// Name on the command line.
    pub name: &'static str,
    /// What it is and which paper it reproduces.
    pub summary: &'static str,
}

/// Every preset (the paper each reproduces is in its summary).
pub const PRESETS: &[PresetInfo] = &[
    PresetInfo {
        name: "retail-rack",
        summary: "Turner et al. (digital twin, particle filter): a 1.0 x 0.45 x 1.82 m shoe rack with 5 shelves and 40 tags in a 106 m2 room; a handheld reader at low power (12 dBm) walked twice around it about 1 m away, sweeping up and down, for 2 minutes.",
    },
    PresetInfo {
        name: "rack-calibration",
        summary: "Turner et al. / BFVP observation-model experiment: the same handheld reader fixed, one tag at a time at the centre of every 10 cm cell of its surroundings (4 x 3 x 2 m, front and back), random orientation, 20 inventory rounds per cell.",
    },
    PresetInfo {
        name: "shelf-markers",
        summary: "Handheld reader + optical markers (phase SAR): shelves 1.4 m x 1.2 m with 36 tags and 6 ArUco markers on their faces; the handheld swept in front in horizontal passes; ETSI channels; phase reported modulo pi.",
    },
    PresetInfo {
        name: "store",
        summary: "A store section for scale: 4 runs of 10 double-sided gondolas (40 gondolas, 5 shelves a side, 10,400 tags) with metal back panels; an 11-minute handheld walk through the 5 aisles, scanning each side.",
    },
    PresetInfo {
        name: "store-etsi",
        summary: "A store variant with other physics: 2 runs of 8 gondolas (16 gondolas, 18 tags per shelf side, 2,880 tags), ETSI 4 channels with phase modulo pi, a brisk 1.0 m/s walk, stronger diffuse scatter (Rician K 6 dB) and link constants drawn from wider ranges.",
    },
    PresetInfo {
        name: "store-dense",
        summary: "A store variant with other physics: 2 runs of 6 gondolas (12 gondolas, 40 tags per shelf side, 4,800 tags), FCC 50 channels, a slow 0.25 m/s walk at 27 dBm, first-order constant-coefficient multipath only and weaker diffuse scatter (Rician K 14 dB).",
    },
    PresetInfo {
        name: crate::pantilt::PRESET,
        summary: crate::pantilt::SUMMARY,
    },
    PresetInfo {
        name: "shelf-markers-hard",
        summary: "shelf-markers under harder conditions for marker tracking: a 960x540 camera with strong barrel distortion swept 1.1-2.3 m from the shelves at 0.45 m/s, looking at the shelf's centre (views up to 60 degrees oblique), 12 ms exposure (motion blur), defocus, sensor noise 4, four printed distractor markers whose ids are not in markers.csv, and three dark vertical strips in front of the shelves that partly occlude markers.",
    },
];

/// Build a preset by name; `seed` fixes tag orientations and placements.
pub fn preset(name: &str, seed: u64) -> Option<Scenario> {
    Some(match name {
        "retail-rack" => retail_rack(seed),
        "rack-calibration" => rack_calibration(seed),
        "shelf-markers" => shelf_markers(seed, &Sweep::default()),
        "shelf-markers-hard" => shelf_markers(seed, &Sweep::hard()),
        "store" => store(seed, &StoreLayout::default()),
        "store-etsi" => store_etsi(seed),
        "store-dense" => store_dense(seed),
        crate::pantilt::PRESET => crate::pantilt::preset_scenario(),
        _ => return None,
    })
}

fn epc(scene_code: u16, i: usize) -> String {
    format!("3034{scene_code:04x}{:016x}", i as u64)
}

fn random_axis(rng: &mut impl RngExt) -> [f64; 3] {
    let z: f64 = rng.random_range(-1.0..1.0);
    let a: f64 = rng.random_range(0.0..TAU);
    let r = (1.0 - z * z).sqrt();
    [r * a.cos(), r * a.sin(), z]
}

fn quat(r: &UnitQuaternion<f64>) -> [f64; 4] {
    [r.i, r.j, r.k, r.w]
}

/// A marker facing along `normal` (horizontal), +y of the marker up.
fn marker(id: u32, position: [f64; 3], normal: Vector3<f64>, size_m: f64) -> SceneMarker {
    let z = normal.normalize();
    let y = Vector3::z();
    let x = y.cross(&z);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    SceneMarker {
        id,
        position,
        rotation: quat(&UnitQuaternion::from_rotation_matrix(&r)),
        size_m,
    }
}

/// A vertical panel reflector (normal horizontal).
fn panel(
    name: String,
    origin: [f64; 3],
    normal: [f64; 3],
    half: [f64; 2],
    coef: f64,
    loss_db: f64,
) -> Reflector {
    let n = Vector3::from(normal);
    let u = Vector3::z().cross(&n).normalize();
    Reflector {
        name,
        origin,
        normal,
        u: [u.x, u.y, u.z],
        half_extent: Some(half),
        coefficient: coef,
        transmission_loss_db: loss_db,
    }
}

/// A horizontal board reflecting on both faces; only the upper face carries
/// the transmission loss so a ray through it is attenuated once.
fn board(name: &str, c: [f64; 3], half: [f64; 2], coef: f64, loss_db: f64) -> [Reflector; 2] {
    let mk = |suffix: &str, nz: f64, loss: f64| Reflector {
        name: format!("{name}-{suffix}"),
        origin: c,
        normal: [0.0, 0.0, nz],
        u: [1.0, 0.0, 0.0],
        half_extent: Some(half),
        coefficient: coef,
        transmission_loss_db: loss,
    };
    [mk("top", 1.0, loss_db), mk("bottom", -1.0, 0.0)]
}

fn room_walls(half_x: f64, half_y: f64, coef: f64) -> Vec<Reflector> {
    [
        ([-half_x, 0.0], [1.0, 0.0]),
        ([half_x, 0.0], [-1.0, 0.0]),
        ([0.0, -half_y], [0.0, 1.0]),
        ([0.0, half_y], [0.0, -1.0]),
    ]
    .iter()
    .enumerate()
    .map(|(i, (o, n))| Reflector {
        name: format!("wall-{i}"),
        origin: [o[0], o[1], 1.5],
        normal: [n[0], n[1], 0.0],
        u: [0.0, 0.0, 1.0],
        half_extent: None,
        coefficient: coef,
        transmission_loss_db: 0.0,
    })
    .collect()
}

/// Dense path from a pose function, 100 Hz over `[0, duration]`.
fn path(duration_s: f64, f: impl Fn(f64) -> Isometry3<f64>) -> Motion {
    let n = (duration_s * 100.0).ceil() as usize + 1;
    let times: Vec<f64> = (0..n)
        .map(|i| i as f64 * duration_s / (n - 1) as f64)
        .collect();
    let poses = times.iter().map(|&t| f(t)).collect();
    Motion::Path(Trajectory::new(times, poses).expect("sample times strictly increase"))
}

/// The physics the estimators do not model, on in every preset of this
/// file: link constants drawn per scan, Fresnel reflection, second-order
/// bounces and a Rician diffuse component (see [`SimConfig`]). Tests that
/// need exact recovery turn them back to nominal / constant / first / off.
fn unmodelled_physics(c: &mut SimConfig) {
    c.link_constants.draw = LinkDraw::Drawn;
    c.reflection.model = ReflectionModel::Fresnel;
    c.multipath_order = MultipathOrder::Second;
    c.diffuse.model = DiffuseModel::Rician;
}

/// The handheld reader of the Turner et al. experiments: a Zebra RFD8500
/// class device, integrated circular patch, at the low fixed power the paper
/// uses ("reader level of 12 dB").
fn handheld_config() -> SimConfig {
    let mut c = SimConfig::default();
    c.link.tx_power_dbm = 12.0;
    c.link.cable_loss_db = 0.0;
    c.link.reader_antenna = PatchPattern {
        gain_dbi: 4.0,
        beamwidth_deg: 80.0,
        front_to_back_db: 15.0,
    };
    unmodelled_physics(&mut c);
    c
}

/// Antenna of the handheld: boresight along the device's +x, 8 cm below
/// the tracking camera that defines the device frame.
fn handheld_antenna() -> Isometry3<f64> {
    forward_antenna([0.02, 0.0, -0.08])
}

/// Turner et al., Fig. 4: the shoe rack.
fn retail_rack(seed: u64) -> Scenario {
    let mut rng = noise::rng(seed, &[0x5ce, 1]);
    let (hx, hy, h) = (0.5, 0.225, 1.82);
    let shelves = [0.05, 0.45, 0.85, 1.25, 1.65];
    let mut tags = Vec::new();
    let mut reflectors = vec![Reflector::floor(0.0, -0.4)];
    reflectors.extend(room_walls(5.15, 5.15, -0.3));
    for (s, &z) in shelves.iter().enumerate() {
        reflectors.extend(board(
            &format!("shelf-{}", s + 1),
            [0.0, 0.0, z],
            [hx, hy],
            -0.5,
            3.0,
        ));
        for k in 0..8 {
            let x = -0.4 + 0.8 * (k % 4) as f64 / 3.0 + rng.random_range(-0.04..0.04);
            let y = if k < 4 { -0.1 } else { 0.1 } + rng.random_range(-0.03..0.03);
            let zt = z + 0.06 + rng.random_range(0.0..0.08);
            tags.push(SimTag {
                epc: epc(0x0001, tags.len()),
                position: [x, y, zt],
                axis: random_axis(&mut rng),
                fixture: format!("rack/shelf-{}", s + 1),
            });
        }
    }
    let fixtures = vec![Fixture {
        name: "rack".into(),
        kind: "rack".into(),
        center: [0.0, 0.0, h / 2.0],
        size: [2.0 * hx, 2.0 * hy, h],
        yaw_rad: 0.0,
    }];
    // The inventory's zones: each shelf level, from its board up to the
    // next (the top one to the rack's top), named as its tags' fixture.
    let zones: Vec<Fixture> = shelves
        .iter()
        .enumerate()
        .map(|(s, &z)| {
            let top = shelves.get(s + 1).copied().unwrap_or(h);
            Fixture {
                name: format!("rack/shelf-{}", s + 1),
                kind: "shelf".into(),
                center: [0.0, 0.0, 0.5 * (z + top)],
                size: [2.0 * hx, 2.0 * hy, top - z],
                yaw_rad: 0.0,
            }
        })
        .collect();
    let markers = vec![
        marker(0, [hx, 0.0, 1.0], Vector3::x(), 0.15),
        marker(1, [0.0, hy, 1.0], Vector3::y(), 0.15),
        marker(2, [-hx, 0.0, 1.0], -Vector3::x(), 0.15),
        marker(3, [0.0, -hy, 1.0], -Vector3::y(), 0.15),
    ];
    // Two laps of the rack's footprint offset by 1 m (straight sides,
    // quarter-circle corners), sweeping the reader up and down.
    let d = 1.0;
    let duration = 120.0;
    let sides = [2.0 * hx, 2.0 * hy, 2.0 * hx, 2.0 * hy];
    let perimeter: f64 = sides.iter().sum::<f64>() + TAU * d;
    let laps = 2.0;
    let around = move |s: f64| -> Point3<f64> {
        let mut s = s.rem_euclid(perimeter);
        // Start at the middle of the -y side, walking +x.
        let corners = [[hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]];
        let starts = [[-hx, -hy - d], [hx + d, -hy], [hx, hy + d], [-hx - d, hy]];
        let dirs = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
        for i in 0..4 {
            let len = sides[i];
            if s <= len {
                return Point3::new(
                    starts[i][0] + dirs[i][0] * s,
                    starts[i][1] + dirs[i][1] * s,
                    0.0,
                );
            }
            s -= len;
            let arc = FRAC_PI_2 * d;
            if s <= arc {
                let a0 = -FRAC_PI_2 + FRAC_PI_2 * i as f64;
                let a = a0 + s / d;
                return Point3::new(
                    corners[i][0] + d * a.cos(),
                    corners[i][1] + d * a.sin(),
                    0.0,
                );
            }
            s -= arc;
        }
        Point3::new(starts[0][0], starts[0][1], 0.0)
    };
    let start_offset = hx; // begin mid-side
    let motion = path(duration, move |t| {
        let s = start_offset + perimeter * laps * t / duration;
        let mut p = around(s);
        p.z = 0.95 + 0.65 * (TAU * t / 9.0).sin();
        let aim_z = p.z.clamp(0.2, 1.7);
        let sway = 0.1 * (TAU * t / 3.7).sin();
        let mut pose = look_at(p, Point3::new(sway, -sway, aim_z));
        let wobble = UnitQuaternion::from_euler_angles(0.05 * (TAU * t / 2.3).sin(), 0.0, 0.0);
        pose.rotation *= wobble;
        pose
    });
    Scenario {
        name: "retail-rack".into(),
        description: PRESETS[0].summary.into(),
        scene: Scene {
            fixtures,
            reflectors,
            tags,
            markers,
            floor: [-5.15, -5.15, 5.15, 5.15],
            objects: vec![],
            zones,
        },
        device_from_antenna: handheld_antenna(),
        camera: None,
        motion,
        segments: vec![Segment {
            tags: TagSet::All,
            end: SegmentEnd::Duration(duration),
        }],
        pan_tilt: vec![],
        config: handheld_config(),
    }
}

/// Turner et al. section II-A / BFVP: the observation-model grid.
fn rack_calibration(seed: u64) -> Scenario {
    let mut rng = noise::rng(seed, &[0x5ce, 2]);
    let cell = 0.1;
    let (nx, ny, nz) = (40usize, 30usize, 20usize);
    let (x0, y0, z0) = (-0.95, -1.45, 0.05);
    let mut tags = Vec::with_capacity(nx * ny * nz);
    for ix in 0..nx {
        for iy in 0..ny {
            for iz in 0..nz {
                let p = [
                    x0 + cell * ix as f64,
                    y0 + cell * iy as f64,
                    z0 + cell * iz as f64,
                ];
                tags.push(SimTag {
                    epc: epc(0x0002, tags.len()),
                    position: p,
                    axis: random_axis(&mut rng),
                    fixture: "calibration-grid".into(),
                });
            }
        }
    }
    let segments = (0..tags.len())
        .map(|i| Segment {
            tags: TagSet::One(i),
            end: SegmentEnd::Rounds(20),
        })
        .collect();
    // Place the device so that the antenna itself sits at (0, 0, 1) with its
    // boresight along +x: T_WD = T_WA * T_DA^-1.
    let world_from_antenna = look_at(Point3::new(0.0, 0.0, 1.0), Point3::new(1.0, 0.0, 1.0))
        * Isometry3::from_parts(Translation3::identity(), handheld_antenna().rotation);
    let device = world_from_antenna * handheld_antenna().inverse();
    let mut config = handheld_config();
    // One pose a second is plenty for a reader that does not move; 2 Hz
    // keeps every pair of poses inside the default 1 s gap limit.
    config.pose_rate_hz = 2.0;
    Scenario {
        name: "rack-calibration".into(),
        description: PRESETS[1].summary.into(),
        scene: Scene {
            fixtures: vec![],
            reflectors: vec![Reflector::floor(0.0, -0.4)],
            tags,
            markers: vec![],
            floor: [-2.0, -2.0, 4.0, 2.0],
            objects: vec![],
            zones: vec![],
        },
        device_from_antenna: handheld_antenna(),
        camera: None,
        motion: Motion::Static(device),
        segments,
        pan_tilt: vec![],
        config,
    }
}

/// How the handheld sweeps the shelves of `shelf-markers`, and the camera
/// it carries: the knobs of distance and obliquity (the frames' blur,
/// noise, distractors and occluders are `[frames]` settings).
struct Sweep {
    /// Preset name and index of its summary in [`PRESETS`].
    name: &'static str,
    summary: usize,
    /// Mean distance in front of the shelf face, m.
    distance_m: f64,
    /// Amplitude of the slow in-and-out sway of that distance, m, and its
    /// period, s.
    sway_m: f64,
    sway_period_s: f64,
    /// The passes run from `-half_span_m` to `+half_span_m` in x, m.
    half_span_m: f64,
    /// Walking speed, m/s.
    speed_m_s: f64,
    /// The look target's x is `follow * x` (1: straight at the shelf,
    /// 0: always at its centre, oblique at the ends).
    follow: f64,
    /// Camera: width, height, focal length (px), distortion.
    camera: (u32, u32, f64, [f64; 5]),
    /// `[frames]` settings of the preset.
    frames: crate::config::FrameRenderConfig,
}

impl Default for Sweep {
    fn default() -> Self {
        Sweep {
            name: "shelf-markers",
            summary: 2,
            distance_m: 0.75,
            sway_m: 0.08,
            sway_period_s: 5.0,
            half_span_m: 0.9,
            speed_m_s: 0.25,
            follow: 0.6,
            camera: (1280, 720, 910.0, [0.08, -0.15, 0.0, 0.0, 0.05]),
            frames: crate::config::FrameRenderConfig::default(),
        }
    }
}

impl Sweep {
    /// `shelf-markers-hard`.
    fn hard() -> Self {
        Sweep {
            name: "shelf-markers-hard",
            summary: 7,
            distance_m: 1.7,
            sway_m: 0.6,
            sway_period_s: 11.0,
            half_span_m: 1.5,
            speed_m_s: 0.45,
            follow: 0.0,
            camera: (960, 540, 640.0, [-0.28, 0.09, 0.0008, -0.0006, -0.012]),
            frames: crate::config::FrameRenderConfig {
                exposure_s: 0.012,
                defocus_sigma_px: 0.9,
                noise_sigma: 4.0,
                exposure_variation: 0.3,
                distractor_markers: 4,
                occluders: 3,
                ..crate::config::FrameRenderConfig::default()
            },
        }
    }
}

/// Handheld reader + optical markers: Fig. 4's shelves, swept as `sweep`
/// says.
fn shelf_markers(seed: u64, sweep: &Sweep) -> Scenario {
    let mut rng = noise::rng(seed, &[0x5ce, 3]);
    let (w, depth) = (1.4, 0.4);
    let boards = [0.3, 0.7, 1.1, 1.5];
    let mut reflectors = vec![Reflector::floor(0.0, -0.4)];
    reflectors.push(panel(
        "shelf-back".into(),
        [0.0, depth, 0.9],
        [0.0, -1.0, 0.0],
        [w / 2.0, 0.9],
        -0.7,
        20.0,
    ));
    reflectors.push(Reflector {
        name: "lab-wall".into(),
        origin: [0.0, -3.0, 1.5],
        normal: [0.0, 1.0, 0.0],
        u: [1.0, 0.0, 0.0],
        half_extent: None,
        coefficient: -0.3,
        transmission_loss_db: 0.0,
    });
    let mut tags = Vec::new();
    for (b, &z) in boards.iter().take(3).enumerate() {
        reflectors.extend(board(
            &format!("board-{}", b + 1),
            [0.0, depth / 2.0, z],
            [w / 2.0, depth / 2.0],
            -0.6,
            6.0,
        ));
        for k in 0..12 {
            let x = -0.6 + 1.2 * (k as f64 + 0.5) / 12.0 + rng.random_range(-0.03..0.03);
            tags.push(SimTag {
                epc: epc(0x0003, tags.len()),
                position: [
                    x,
                    rng.random_range(0.08..0.32),
                    z + rng.random_range(0.05..0.2),
                ],
                axis: random_axis(&mut rng),
                fixture: format!("shelf/level-{}", b + 1),
            });
        }
    }
    let mut markers = Vec::new();
    for (b, &z) in boards.iter().take(3).enumerate() {
        for (j, x) in [-0.45, 0.45].iter().enumerate() {
            markers.push(marker((2 * b + j) as u32, [*x, 0.0, z], -Vector3::y(), 0.1));
        }
    }
    // Horizontal passes at three heights, there and back, in front.
    let heights = [0.5, 0.9, 1.3];
    let (xa, xb, speed) = (-sweep.half_span_m, sweep.half_span_m, sweep.speed_m_s);
    let (distance, sway, sway_period, follow) = (
        sweep.distance_m,
        sweep.sway_m,
        sweep.sway_period_s,
        sweep.follow,
    );
    let pass_t = (xb - xa) / speed;
    let climb_t = 0.4 / speed;
    let one_way = 3.0 * pass_t + 2.0 * climb_t;
    let duration = 2.0 * one_way;
    let motion = path(duration, move |t| {
        let (tt, back) = if t <= one_way {
            (t, false)
        } else {
            (t - one_way, true)
        };
        let tt = if back { one_way - tt } else { tt };
        // Position along the zig-zag: pass, climb, pass, climb, pass.
        let mut rem = tt;
        let mut x = xa;
        let mut z = heights[0];
        for (i, &hz) in heights.iter().enumerate() {
            let dir = if i % 2 == 0 { 1.0 } else { -1.0 };
            let start = if dir > 0.0 { xa } else { xb };
            z = hz;
            if rem <= pass_t {
                x = start + dir * speed * rem;
                break;
            }
            rem -= pass_t;
            x = start + dir * (xb - xa);
            if i + 1 < heights.len() {
                if rem <= climb_t {
                    z = hz + speed * rem;
                    break;
                }
                rem -= climb_t;
            }
        }
        let y = -distance + sway * (TAU * t / sway_period).sin();
        let p = Point3::new(x, y, z);
        look_at(p, Point3::new(follow * x, 0.3, 0.9 + 0.5 * (z - 0.9)))
    });
    let mut config = SimConfig::default();
    unmodelled_physics(&mut config);
    config.link.tx_power_dbm = 27.0;
    config.channel_plan = ChannelPlan::Etsi;
    config.phase_period_rad = PI;
    config.pose_rate_hz = 30.0;
    config.frames = sweep.frames;
    // T_DC: optical frame (x right, y down, z forward) in the device frame
    // (x forward, y left, z up).
    let r_dc = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ));
    let (width, height, f, distortion) = sweep.camera;
    let camera = Camera {
        width,
        height,
        fx: f,
        fy: f,
        cx: f64::from(width) / 2.0,
        cy: f64::from(height) / 2.0,
        distortion,
        device_from_camera: Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_rotation_matrix(&r_dc),
        ),
        dictionary: Some("DICT_4X4_50".into()),
    };
    Scenario {
        name: sweep.name.into(),
        description: PRESETS[sweep.summary].summary.into(),
        scene: Scene {
            fixtures: vec![Fixture {
                name: "shelf".into(),
                kind: "shelf".into(),
                center: [0.0, depth / 2.0, 0.9],
                size: [w, depth, 1.2],
                yaw_rad: 0.0,
            }],
            reflectors,
            tags,
            markers,
            floor: [-2.0, -3.0, 2.0, 1.0],
            objects: vec![],
            zones: vec![],
        },
        device_from_antenna: forward_antenna([0.0, 0.0, -0.06]),
        camera: Some(camera),
        motion,
        segments: vec![Segment {
            tags: TagSet::All,
            end: SegmentEnd::Duration(duration),
        }],
        pan_tilt: vec![],
        config,
    }
}

/// A store section: runs of double-sided gondolas and an aisle walk.
/// The layout and walk of a store scene.
struct StoreLayout {
    runs: usize,
    per_run: usize,
    tags_per_shelf_side: usize,
    /// Walking speed, m/s; `None`: the whole walk in 660 s (about 0.5 m/s).
    speed_m_s: Option<f64>,
    name: &'static str,
    summary: usize,
}

impl Default for StoreLayout {
    fn default() -> Self {
        StoreLayout {
            runs: 4,
            per_run: 10,
            tags_per_shelf_side: 26,
            speed_m_s: None,
            name: "store",
            summary: 3,
        }
    }
}

/// `store-etsi` (see [`PRESETS`]).
fn store_etsi(seed: u64) -> Scenario {
    let mut sc = store(
        seed,
        &StoreLayout {
            runs: 2,
            per_run: 8,
            tags_per_shelf_side: 18,
            speed_m_s: Some(1.0),
            name: "store-etsi",
            summary: 4,
        },
    );
    let c = &mut sc.config;
    c.channel_plan = ChannelPlan::Etsi;
    c.phase_period_rad = PI;
    c.diffuse.k_factor_db = 6.0;
    let r = &mut c.link_constants.ranges;
    r.chip_sensitivity_dbm = [-24.0, -13.0];
    r.reader_sensitivity_dbm = [-86.0, -68.0];
    r.extra_loss_db = [0.0, 6.0];
    sc
}

/// `store-dense` (see [`PRESETS`]).
fn store_dense(seed: u64) -> Scenario {
    let mut sc = store(
        seed,
        &StoreLayout {
            runs: 2,
            per_run: 6,
            tags_per_shelf_side: 40,
            speed_m_s: Some(0.25),
            name: "store-dense",
            summary: 5,
        },
    );
    let c = &mut sc.config;
    c.link.tx_power_dbm = 27.0;
    c.reflection.model = ReflectionModel::Constant;
    c.multipath_order = MultipathOrder::First;
    c.diffuse.k_factor_db = 14.0;
    sc
}

fn store(seed: u64, layout: &StoreLayout) -> Scenario {
    let mut rng = noise::rng(seed, &[0x5ce, 4]);
    let (runs, per_run) = (layout.runs, layout.per_run);
    let (glen, gdepth, gh) = (1.2, 0.9, 1.8);
    let aisle = 1.8;
    let pitch = gdepth + aisle;
    let shelves = [0.1, 0.45, 0.8, 1.15, 1.5];
    let tags_per_shelf_side = layout.tags_per_shelf_side;
    let mut tags = Vec::new();
    let mut fixtures = Vec::new();
    let mut reflectors = vec![Reflector::floor(0.0, -0.4)];
    let mut markers = Vec::new();
    for r in 0..runs {
        let yc = r as f64 * pitch;
        for g in 0..per_run {
            let xc = glen / 2.0 + glen * g as f64;
            let name = format!("gondola-{}-{:02}", r + 1, g + 1);
            fixtures.push(Fixture {
                name: name.clone(),
                kind: "gondola".into(),
                center: [xc, yc, gh / 2.0],
                size: [glen, gdepth, gh],
                yaw_rad: 0.0,
            });
            // The metal back panel: reflects on both faces, blocks through.
            for (side, ny) in [(0, -1.0), (1, 1.0)] {
                reflectors.push(panel(
                    format!("{name}-back-{side}"),
                    [xc, yc, gh / 2.0],
                    [0.0, ny, 0.0],
                    [glen / 2.0, gh / 2.0],
                    -0.8,
                    if side == 0 { 15.0 } else { 0.0 },
                ));
                for (s, &z) in shelves.iter().enumerate() {
                    for _ in 0..tags_per_shelf_side {
                        let y = yc + ny * rng.random_range(0.08..0.42);
                        tags.push(SimTag {
                            epc: epc(0x0004, tags.len()),
                            position: [
                                xc + rng.random_range(-0.55..0.55),
                                y,
                                z + rng.random_range(0.04..0.3),
                            ],
                            axis: random_axis(&mut rng),
                            fixture: format!(
                                "{name}/{}-shelf-{}",
                                if ny < 0.0 { "south" } else { "north" },
                                s + 1
                            ),
                        });
                    }
                }
            }
            if g % 3 == 0 {
                for ny in [-1.0, 1.0] {
                    markers.push(marker(
                        markers.len() as u32,
                        [xc, yc + ny * gdepth / 2.0, gh + 0.1],
                        Vector3::y() * ny,
                        0.15,
                    ));
                }
            }
        }
    }
    // Aisle a lies south of run a; passes face north (run a) or south (run a-1).
    let x_lo = -0.6;
    let x_hi = glen * per_run as f64 + 0.6;
    let mut passes: Vec<(f64, bool)> = Vec::new(); // (aisle y, facing north)
    for a in 0..=runs {
        let ya = a as f64 * pitch - pitch / 2.0;
        if a > 0 {
            passes.push((ya, false));
        }
        if a < runs {
            passes.push((ya, true));
        }
    }
    // Build the walk as a polyline of (point, facing) and time it at constant speed.
    let mut pts: Vec<(Point3<f64>, f64)> = Vec::new();
    for (i, (ya, north)) in passes.iter().enumerate() {
        let (xs, xe) = if i % 2 == 0 {
            (x_lo, x_hi)
        } else {
            (x_hi, x_lo)
        };
        let yaw = if *north { FRAC_PI_2 } else { -FRAC_PI_2 };
        pts.push((Point3::new(xs, *ya, 0.0), yaw));
        pts.push((Point3::new(xe, *ya, 0.0), yaw));
    }
    let mut cum = vec![0.0];
    for w in pts.windows(2) {
        let l = cum.last().copied().unwrap_or(0.0) + (w[1].0 - w[0].0).norm().max(1e-6);
        cum.push(l);
    }
    let total = cum.last().copied().unwrap_or(1.0);
    let duration = layout.speed_m_s.map_or(660.0, |v| total / v);
    let motion = path(duration, move |t| {
        let s = total * t / duration;
        let i = cum.partition_point(|&c| c <= s).clamp(1, cum.len() - 1) - 1;
        let f = ((s - cum[i]) / (cum[i + 1] - cum[i])).clamp(0.0, 1.0);
        let mut p = pts[i].0 + (pts[i + 1].0 - pts[i].0) * f;
        // Turn smoothly between facings during aisle changes.
        let (ya, yb) = (pts[i].1, pts[i + 1].1);
        let mut dyaw = (yb - ya).rem_euclid(TAU);
        if dyaw > PI {
            dyaw -= TAU;
        }
        let yaw = ya + dyaw * f + 0.15 * (TAU * t / 7.0).sin();
        p.z = 1.0 + 0.6 * (TAU * t / 6.0).sin();
        let aim =
            p + Vector3::new(yaw.cos(), yaw.sin(), 0.0) + Vector3::new(0.0, 0.0, 0.3 * (0.9 - p.z));
        look_at(p, aim)
    });
    let mut config = handheld_config();
    config.link.tx_power_dbm = 24.0;
    Scenario {
        name: layout.name.into(),
        description: PRESETS[layout.summary].summary.into(),
        scene: Scene {
            fixtures,
            reflectors,
            tags,
            markers,
            floor: [x_lo - 1.0, -pitch, x_hi + 1.0, runs as f64 * pitch],
            objects: vec![],
            zones: vec![],
        },
        device_from_antenna: handheld_antenna(),
        camera: None,
        motion,
        segments: vec![Segment {
            tags: TagSet::All,
            end: SegmentEnd::Duration(duration),
        }],
        pan_tilt: vec![],
        config,
    }
}
