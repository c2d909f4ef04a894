//! The scene as a depth camera sees it: every fixture a box, bounded
//! reflectors rectangles, walls clipped planes, the floor a rectangle,
//! each with a colour ([`Geometry`]; see the module doc of
//! [`crate::mapping`]), cast through [`crate::raycast`].

use nalgebra::{Point3, Vector3};

use super::FixtureShape;
use super::MapConfig;
use crate::noise;
use crate::raycast::cull::{SphereBound, by_distance};
use crate::raycast::{BoxShape, ClippedPlane, Hit, RectShape, Shape, trace};
use crate::scene::{Scene, is_up};

/// How a surface's colour varies over it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Texture {
    /// One colour (shaded).
    Plain,
    /// A floor: a checker of `tile_m` squares, a few levels apart, and a
    /// finer per-2 cm variation.
    Checker {
        /// Side of a tile, m.
        tile_m: f64,
    },
}

/// A shape with a name and a colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    /// The fixture or reflector it comes from.
    pub name: String,
    /// Its geometry.
    pub shape: Shape,
    /// Base colour, RGB.
    pub colour: [u8; 3],
    /// Colour variation.
    pub texture: Texture,
}

/// Everything a depth camera can see in a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    surfaces: Vec<Surface>,
    spheres: Vec<(Point3<f64>, f64)>,
}

/// Base colour of a fixture by its kind.
fn fixture_colour(kind: &str) -> [u8; 3] {
    let k = kind.to_ascii_lowercase();
    if k.contains("rack") {
        [70, 94, 138]
    } else if k.contains("shelf") {
        [176, 134, 90]
    } else if k.contains("gondola") {
        [188, 190, 196]
    } else {
        [150, 150, 150]
    }
}

const BOARD_COLOUR: [u8; 3] = [160, 118, 76];
const PANEL_COLOUR: [u8; 3] = [128, 134, 142];
pub(super) const WALL_COLOUR: [u8; 3] = [226, 222, 212];
const FLOOR_COLOUR: [u8; 3] = [128, 128, 126];

impl Geometry {
    /// Geometry from surfaces.
    pub fn new(surfaces: Vec<Surface>) -> Self {
        let spheres = surfaces.iter().map(|s| s.shape.bounding_sphere()).collect();
        Geometry { surfaces, spheres }
    }

    /// The surfaces.
    pub fn surfaces(&self) -> &[Surface] {
        &self.surfaces
    }

    /// The scene as a depth camera sees it (see the module doc); panels
    /// that coincide (a board's upper and lower reflecting faces) become
    /// one surface.
    pub fn from_scene(scene: &Scene, cfg: &MapConfig) -> Self {
        let mut surfaces = Vec::new();
        for f in &scene.fixtures {
            let mut open = [false; 6];
            if cfg.fixtures == FixtureShape::OpenFront {
                // The faces across the shorter horizontal side.
                let a = if f.size[0].abs() < f.size[1].abs() {
                    0
                } else {
                    1
                };
                open[2 * a] = true;
                open[2 * a + 1] = true;
            }
            surfaces.push(Surface {
                name: f.name.clone(),
                shape: Shape::Box(BoxShape::new(f.center, f.size, f.yaw_rad, open)),
                colour: fixture_colour(&f.kind),
                texture: Texture::Plain,
            });
        }
        let floor_z = scene.floor_height();
        let [x0, y0, x1, y1] = scene.floor;
        let mut rects: Vec<RectShape> = Vec::new();
        for r in &scene.reflectors {
            match r.half_extent {
                Some(half) => {
                    let rect = RectShape::new(r.origin, r.normal, r.u, half);
                    let same = |o: &RectShape| {
                        (o.center - rect.center).norm() < 1e-9
                            && o.normal.dot(&rect.normal).abs() > 1.0 - 1e-12
                            && o.u.dot(&rect.u).abs() > 1.0 - 1e-12
                            && (o.half[0] - rect.half[0]).abs() < 1e-9
                            && (o.half[1] - rect.half[1]).abs() < 1e-9
                    };
                    if rects.iter().any(same) {
                        continue;
                    }
                    rects.push(rect.clone());
                    let colour = if rect.normal.z.abs() > 0.9 {
                        BOARD_COLOUR
                    } else {
                        PANEL_COLOUR
                    };
                    surfaces.push(Surface {
                        name: r.name.clone(),
                        shape: Shape::Rect(rect),
                        colour,
                        texture: Texture::Plain,
                    });
                }
                None if is_up(&r.normal) && (r.origin[2] - floor_z).abs() < 1e-9 => {}
                None => surfaces.push(Surface {
                    name: r.name.clone(),
                    shape: Shape::Plane(ClippedPlane::new(
                        r.origin,
                        r.normal,
                        [x0, y0, floor_z],
                        [x1, y1, floor_z + cfg.wall_height_m],
                    )),
                    colour: WALL_COLOUR,
                    texture: Texture::Plain,
                }),
            }
        }
        if x1 > x0 && y1 > y0 {
            surfaces.push(Surface {
                name: "floor".into(),
                shape: Shape::Rect(RectShape::new(
                    [(x0 + x1) / 2.0, (y0 + y1) / 2.0, floor_z],
                    [0.0, 0.0, 1.0],
                    [1.0, 0.0, 0.0],
                    [(x1 - x0) / 2.0, (y1 - y0) / 2.0],
                )),
                colour: FLOOR_COLOUR,
                texture: Texture::Checker { tile_m: 0.5 },
            });
        }
        Geometry::new(surfaces)
    }

    /// The nearest hit of the ray `origin + t dir`, `t_min < t < t_max`.
    pub fn cast(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<Hit> {
        let all = self.by_distance(origin, 0..self.surfaces.len());
        self.cast_among(&all, origin, dir, t_min, t_max)
    }

    /// Surfaces with the distance from `origin` to their bounding sphere
    /// (negative inside), nearest first.
    pub(crate) fn by_distance(
        &self,
        origin: &Point3<f64>,
        surfaces: impl Iterator<Item = usize>,
    ) -> Vec<SphereBound> {
        by_distance(&self.spheres, origin, surfaces, |i| {
            matches!(self.surfaces[i].shape, Shape::Box(_))
        })
    }

    /// The nearest hit among candidates sorted by [`Self::by_distance`]
    /// from `origin`: a surface whose sphere is farther than the best hit
    /// so far ends the search, one whose sphere the ray misses is skipped.
    pub(crate) fn cast_among(
        &self,
        candidates: &[SphereBound],
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<Hit> {
        trace::nearest(
            candidates,
            |i| &self.surfaces[i].shape,
            origin,
            dir,
            t_min,
            t_max,
        )
    }

    /// The bounding spheres of the surfaces, in their order.
    pub(crate) fn spheres(&self) -> &[(Point3<f64>, f64)] {
        &self.spheres
    }

    /// Distance from `p` to the nearest surface, m.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        self.surfaces
            .iter()
            .map(|s| s.shape.distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// An axis-aligned box holding every surface.
    pub(crate) fn bounds(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let mut lo = Point3::from([f64::INFINITY; 3]);
        let mut hi = Point3::from([f64::NEG_INFINITY; 3]);
        for (c, r) in &self.spheres {
            for a in 0..3 {
                lo[a] = lo[a].min(c[a] - r);
                hi[a] = hi[a].max(c[a] + r);
            }
        }
        lo.coords.iter().all(|v| v.is_finite()).then_some((lo, hi))
    }

    /// The colour of a hit at `p` seen along `dir`: the surface's colour,
    /// its texture, shaded by the incidence angle (`0.6 + 0.4 |cos|`).
    pub(crate) fn colour(&self, hit: &Hit, p: &Point3<f64>, dir: &Vector3<f64>) -> [u8; 3] {
        let s = &self.surfaces[hit.surface];
        let cos = (dir.dot(&hit.normal) / dir.norm()).abs();
        let mut delta = 0.0;
        if let Texture::Checker { tile_m } = s.texture {
            let inv = 1.0 / tile_m;
            let tile = ifloor(p.x * inv) + ifloor(p.y * inv);
            delta += if tile.rem_euclid(2) == 0 { 9.0 } else { -9.0 };
            let cell = noise::key(
                0x7e47,
                &[ifloor(p.x * 50.0) as u64, ifloor(p.y * 50.0) as u64],
            );
            delta += 12.0 * (noise::uniform(cell) - 0.5);
        }
        let shade = 0.6 + 0.4 * cos;
        // The cast saturates at 0 and 255.
        s.colour
            .map(|c| ((f64::from(c) + delta) * shade + 0.5) as u8)
    }
}

/// `floor(x)` as an integer without a libm call (saturating far out).
fn ifloor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x { i - 1 } else { i }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn retail_rack_geometry() {
        let sc = crate::preset("retail-rack", 1).unwrap();
        let g = Geometry::from_scene(&sc.scene, &MapConfig::default());
        // One rack, five boards (each board's two reflecting faces are one
        // surface), four walls, the floor.
        let names: Vec<&str> = g.surfaces().iter().map(|s| s.name.as_str()).collect();
        assert_eq!(g.surfaces().len(), 11, "{names:?}");
        assert_eq!(names.iter().filter(|n| n.starts_with("wall")).count(), 4);
        assert_eq!(names.iter().filter(|n| n.starts_with("shelf")).count(), 5);
        let floor = g.surfaces().iter().find(|s| s.name == "floor").unwrap();
        // The floor's corners are the scene's floor extent, at z = 0.
        assert!(close(
            floor.shape.distance(&Point3::new(5.15, -5.15, 0.0)),
            0.0,
            1e-12
        ));
        assert!(close(
            floor.shape.distance(&Point3::new(5.25, 0.0, 0.0)),
            0.1,
            1e-12
        ));
        // Open fronts: the rack's long faces (y = +-0.225) are not surfaces,
        // its ends (x = +-0.5) are.
        let rack = &g.surfaces()[0].shape;
        assert!(close(
            rack.distance(&Point3::new(0.5, 0.0, 1.0)),
            0.0,
            1e-12
        ));
        assert!(rack.distance(&Point3::new(0.0, -0.225, 1.0)) > 0.2);
        let solid = MapConfig {
            fixtures: FixtureShape::Solid,
            ..MapConfig::default()
        };
        let g = Geometry::from_scene(&sc.scene, &solid);
        assert!(close(
            g.surfaces()[0]
                .shape
                .distance(&Point3::new(0.0, -0.225, 1.0)),
            0.0,
            1e-12
        ));
    }
}
