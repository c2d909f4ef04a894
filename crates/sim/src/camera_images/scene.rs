//! What the marker camera sees: the fixtures as open-front carcasses,
//! boards, back panels, products with their prints, the floor, the walls
//! and the markers' labels, each a [`Surface`] with how it is printed, and
//! the lamp that lights them (see the module doc of
//! [`crate::camera_images`]).

use nalgebra::{Point3, Vector3};
use tagtwin_core::Marker;
use tagtwin_markers::Dictionary;

use super::{BOARD_M, ImageError, STREAM_LOOK, STREAM_PRODUCTS, WALL_HEIGHT_M};
use crate::noise;
use crate::raycast::{BoxShape, ClippedPlane, RectShape, Shape, box_bounds};
use crate::scene::{Scene, is_up};
use crate::textures::{Pattern, cell_noise, ifloor};

/// How a product's face across its board is printed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Design {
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
pub(super) struct Label {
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
pub(super) enum Print {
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
    pub(super) fn level(&self, p: &Point3<f64>, n: &Vector3<f64>) -> f32 {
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
pub(super) struct Surface {
    /// Its geometry.
    pub(super) shape: Shape,
    /// How it is printed.
    pub(super) print: Print,
    /// Axis-aligned bounds in `W`.
    pub(super) bounds: ([f64; 3], [f64; 3]),
    /// A point and the outward normal of a face of a closed box: only seen
    /// from its outer side.
    pub(super) facing: Option<(Point3<f64>, Vector3<f64>)>,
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
            shape: Shape::Rect(face),
            print: print.clone(),
        })
}

/// The lamp: above and in front of the fixtures' centre, to the left by
/// their half width (1 m in front, 1.2 m above); and its distance to that
/// centre (unit light there).
pub(super) fn lamp(scene: &Scene) -> (Point3<f64>, f64) {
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
pub(super) fn scene_surfaces(scene: &Scene, seed: u64) -> Vec<Surface> {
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
                    shape: Shape::Rect(rect),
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
                    shape: Shape::Plane(ClippedPlane::new(r.origin, r.normal, lo, hi)),
                    print: pattern(205.0, Pattern::Speckle),
                    bounds: clip_box(r.origin, r.normal, lo, hi),
                    facing: None,
                });
            }
        }
    }
    if x1 > x0 && y1 > y0 {
        out.push(Surface {
            shape: Shape::Rect(RectShape::new(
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
                shape: Shape::Plane(ClippedPlane::new(p, nrm, lo, hi)),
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
pub(super) fn label_surface(
    m: &Marker,
    dict: &Dictionary,
    seed: u64,
) -> Result<Surface, ImageError> {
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
        shape: Shape::Rect(rect),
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

/// `n` distractor markers (see `FrameRenderConfig::distractor_markers`):
/// the `k`-th beside scene marker `k mod len`, on its surface, with the
/// lowest ids of the dictionary's `dict_len` that no marker uses.
pub(super) fn distractors(markers: &[Marker], n: u32, dict_len: usize, seed: u64) -> Vec<Marker> {
    let mut out: Vec<Marker> = Vec::new();
    if markers.is_empty() {
        return out;
    }
    let mut next = 0u32;
    for k in 0..n as usize {
        let base = &markers[k % markers.len()];
        while markers.iter().chain(&out).any(|m| m.id == next) {
            next += 1;
        }
        if next as usize >= dict_len {
            break;
        }
        let t = base.world_from_marker;
        let ex = t.rotation * Vector3::x();
        let centre_side = if t.translation.vector.x > 0.0 {
            -1.0
        } else {
            1.0
        };
        let u = noise::uniform(noise::key(seed, &[STREAM_LOOK, 0xd15, k as u64]));
        let shift = (3.0 + 1.5 * (k / markers.len()) as f64) * base.size_m * centre_side;
        let mut world_from_marker = t;
        world_from_marker.translation.vector += ex * shift;
        out.push(Marker {
            id: next,
            world_from_marker,
            size_m: base.size_m * (0.8 + 0.4 * u),
        });
    }
    out
}

/// `n` occluding strips (see `FrameRenderConfig::occluders`) in front of
/// the fixtures (their -y side), spread across their x extent.
pub(super) fn occluders(scene: &Scene, n: u32, seed: u64) -> Vec<Surface> {
    let (mut x0, mut x1, mut y0) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY);
    for f in &scene.fixtures {
        let (a, b) = box_bounds(f.center, f.size, f.yaw_rad);
        x0 = x0.min(a[0]);
        x1 = x1.max(b[0]);
        y0 = y0.min(a[1]);
    }
    if !x0.is_finite() || n == 0 {
        return Vec::new();
    }
    (0..n)
        .map(|k| {
            let u = noise::uniform(noise::key(seed, &[STREAM_LOOK, 0x0cc, u64::from(k)]));
            let x = x0 + (x1 - x0) * (f64::from(k) + 0.15 + 0.15 * u) / f64::from(n);
            let rect = RectShape::new(
                [x, y0 - 0.25, 1.0],
                [0.0, -1.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.02, 0.8],
            );
            Surface {
                bounds: rect.bounds(),
                shape: Shape::Rect(rect),
                facing: None,
                print: pattern(55.0, Pattern::Speckle),
            }
        })
        .collect()
}
