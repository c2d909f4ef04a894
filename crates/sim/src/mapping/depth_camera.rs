//! The depth camera: a pinhole grid of rays on the device, cast per key
//! frame into the [`Geometry`] with culling per view and per 8 x 8-pixel
//! tile, each hit with axial depth noise and taken to the world by
//! explicit transforms.

use nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use tagtwin_core::{Pose, frames};

use super::{Geometry, MapConfig};
use crate::raycast::cull::{Frustum, SphereBound};

/// Depth noise is truncated (redrawn) beyond this many sigmas.
pub(crate) const NOISE_TRUNCATION: f64 = 4.0;

/// Side of the image tiles whose rays share a culled surface list, pixels.
const TILE_PX: u32 = 8;

/// Tolerance of the nearest hit's parameter, m.
const EPS: f64 = 1e-9;

/// `T_DC` of a camera looking along the device's +x (its optical frame
/// x right, y down, z forward, in a device frame x forward, y left, z up),
/// at the device origin.
pub fn forward_camera() -> Pose {
    let r = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ));
    Pose::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// A camera-frame point in the world: `p_D = T_DC p_C`, then
/// `p_W = T_WD p_D`, each step eq. 10 of Turner et al.
/// ([`tagtwin_core::frames::to_global`]).
pub fn camera_to_world(
    world_from_device: &Pose,
    device_from_camera: &Pose,
    p_c: &Point3<f64>,
) -> Point3<f64> {
    let p_d = frames::to_global(device_from_camera, &p_c.coords);
    Point3::from(frames::to_global(world_from_device, &p_d))
}

/// A depth camera: a pinhole grid of rays and its mounting on the device.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthCamera {
    /// Rays across.
    pub columns: u32,
    /// Rays down.
    pub rows: u32,
    /// Focal length x, in ray-grid pixels.
    pub fx: f64,
    /// Focal length y, in ray-grid pixels.
    pub fy: f64,
    /// Principal point x, ray-grid pixels.
    pub cx: f64,
    /// Principal point y, ray-grid pixels.
    pub cy: f64,
    /// Nearest depth measured, m.
    pub min_depth_m: f64,
    /// Farthest depth kept, m.
    pub max_depth_m: f64,
    /// `T_DC`.
    pub device_from_camera: Pose,
}

impl DepthCamera {
    /// The grid and range of `cfg`, centred (`cx = columns / 2`, `fx`
    /// from the horizontal field of view), mounted at `device_from_camera`.
    pub fn new(cfg: &MapConfig, device_from_camera: Pose) -> Self {
        let (w, h) = (f64::from(cfg.columns), f64::from(cfg.rows));
        DepthCamera {
            columns: cfg.columns,
            rows: cfg.rows,
            fx: w / 2.0 / (cfg.hfov_deg.to_radians() / 2.0).tan(),
            fy: h / 2.0 / (cfg.vfov_deg.to_radians() / 2.0).tan(),
            cx: w / 2.0,
            cy: h / 2.0,
            min_depth_m: cfg.min_depth_m,
            max_depth_m: cfg.max_depth_m,
            device_from_camera,
        }
    }

    /// The ray through the centre of grid pixel `(col, row)` in `C`, scaled
    /// to unit depth: `((u - cx) / fx, (v - cy) / fy, 1)` with
    /// `u = col + 0.5`, `v = row + 0.5`.
    pub fn ray(&self, col: u32, row: u32) -> Vector3<f64> {
        Vector3::new(
            (f64::from(col) + 0.5 - self.cx) / self.fx,
            (f64::from(row) + 0.5 - self.cy) / self.fy,
            1.0,
        )
    }

    /// The four corner directions of the grid (its outer pixel edges), `C`.
    pub(crate) fn corners(&self) -> [Vector3<f64>; 4] {
        let (w, h) = (f64::from(self.columns), f64::from(self.rows));
        let c =
            |u: f64, v: f64| Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0);
        [c(0.0, 0.0), c(w, 0.0), c(w, h), c(0.0, h)]
    }
}

/// One depth measurement of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthPoint {
    /// Grid column.
    pub col: u32,
    /// Grid row.
    pub row: u32,
    /// Measured depth (with noise), m.
    pub depth_m: f64,
    /// The point in `W`: `T_WD T_DC (depth_m ray)`.
    pub in_world: Point3<f64>,
    /// Its colour.
    pub colour: [u8; 3],
    /// The surface hit.
    pub surface: usize,
}

/// Cast one frame: every grid ray from the camera at
/// `world_from_device T_DC`, its nearest hit within the depth range, the
/// depth with noise `cfg.sigma_z` drawn from `rng` (none when it is 0),
/// appended to `out` tile by tile (8 x 8 pixels, row-major within a
/// tile, tiles row-major).
pub fn cast_depth_image<R: rand::Rng>(
    geom: &Geometry,
    cam: &DepthCamera,
    world_from_device: &Pose,
    cfg: &MapConfig,
    rng: &mut R,
    out: &mut Vec<DepthPoint>,
) {
    cast_depth_image_with(geom, cam, world_from_device, cfg, rng, |p| out.push(p));
}

/// [`cast_depth_image`] handing each point to `sink`.
pub(crate) fn cast_depth_image_with<R: rand::Rng>(
    geom: &Geometry,
    cam: &DepthCamera,
    world_from_device: &Pose,
    cfg: &MapConfig,
    rng: &mut R,
    mut sink: impl FnMut(DepthPoint),
) {
    let world_from_camera = world_from_device * cam.device_from_camera;
    let origin = Point3::from(world_from_camera.translation.vector);
    let (w, h) = (f64::from(cam.columns), f64::from(cam.rows));
    let view = visible(geom, cam, &world_from_camera, [0.0, 0.0, w, h], None);
    if view.is_empty() {
        return;
    }
    // The transforms as matrices for the per-ray loop: the same chain as
    // `camera_to_world`, p_D = R_DC p_C + t_DC, p_W = R_WD p_D + t_WD.
    let matrix = |p: &Pose| {
        (
            *p.rotation.to_rotation_matrix().matrix(),
            p.translation.vector,
        )
    };
    let (r_dc, t_dc) = matrix(&cam.device_from_camera);
    let (r_wd, t_wd) = matrix(world_from_device);
    let r_wc = *world_from_camera.rotation.to_rotation_matrix().matrix();
    let mut tile = Vec::with_capacity(view.len());
    for ty in (0..cam.rows).step_by(TILE_PX as usize) {
        for tx in (0..cam.columns).step_by(TILE_PX as usize) {
            let (tx1, ty1) = (
                (tx + TILE_PX).min(cam.columns),
                (ty + TILE_PX).min(cam.rows),
            );
            let bounds = [f64::from(tx), f64::from(ty), f64::from(tx1), f64::from(ty1)];
            tile.clear();
            tile.extend(visible(geom, cam, &world_from_camera, bounds, Some(&view)));
            if tile.is_empty() {
                continue;
            }
            for row in ty..ty1 {
                for col in tx..tx1 {
                    let ray_c = cam.ray(col, row);
                    let dir = r_wc * ray_c;
                    // The ray is scaled to unit depth: its parameter is the
                    // depth.
                    let Some(hit) = geom.cast_among(&tile, &origin, &dir, EPS, cam.max_depth_m)
                    else {
                        continue;
                    };
                    if hit.t < cam.min_depth_m {
                        continue;
                    }
                    let sigma = cfg.sigma_z(hit.t);
                    let depth = if sigma > 0.0 {
                        hit.t + sigma * truncated_normal(rng)
                    } else {
                        hit.t
                    };
                    let p_c = ray_c * depth;
                    let p_d = r_dc * p_c + t_dc;
                    let in_world = Point3::from(r_wd * p_d + t_wd);
                    let on_surface = origin + dir * hit.t;
                    sink(DepthPoint {
                        col,
                        row,
                        depth_m: depth,
                        in_world,
                        colour: geom.colour(&hit, &on_surface, &dir),
                        surface: hit.surface,
                    });
                }
            }
        }
    }
}

/// A standard normal draw truncated at [`NOISE_TRUNCATION`] sigma (shared
/// with the camera renderer).
pub(crate) fn truncated_normal<R: rand::Rng>(rng: &mut R) -> f64 {
    loop {
        let z: f64 = rng.sample(rand_distr::StandardNormal);
        if z.abs() <= NOISE_TRUNCATION {
            return z;
        }
    }
}

/// The surfaces that may be seen through the part `[u0, v0, u1, v1]`
/// (grid pixels) of the image of the camera at `world_from_camera`: their
/// bounding spheres reach within the farthest range and are not wholly
/// outside one of the side planes of that part's frustum or behind the
/// camera; nearest first. `among`: a superset already found (kept in
/// order), or every surface.
fn visible(
    geom: &Geometry,
    cam: &DepthCamera,
    world_from_camera: &Pose,
    [u0, v0, u1, v1]: [f64; 4],
    among: Option<&[SphereBound]>,
) -> Vec<SphereBound> {
    let corner = |u: f64, v: f64| Vector3::new((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
    let corners = [
        corner(u0, v0),
        corner(u1, v0),
        corner(u1, v1),
        corner(u0, v1),
    ];
    let mid = corner((u0 + u1) / 2.0, (v0 + v1) / 2.0);
    let frustum = Frustum::new(&world_from_camera.rotation, corners, mid, cam.max_depth_m);
    match among {
        Some(list) => list
            .iter()
            .filter(|k| frustum.keeps(&k.center, k.radius))
            .copied()
            .collect(),
        None => {
            let c = Point3::from(world_from_camera.translation.vector);
            let spheres = geom.spheres();
            let seen = (0..spheres.len()).filter(|&i| {
                let (s, r) = spheres[i];
                frustum.keeps(&(s - c), r)
            });
            geom.by_distance(&c, seen)
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::super::geometry::WALL_COLOUR;
    use super::super::{STREAM, Surface, Texture};
    use super::*;
    use crate::noise;
    use crate::raycast::{RectShape, Shape};
    use std::f64::consts::FRAC_PI_2;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn noise_free() -> MapConfig {
        MapConfig {
            noise_base_m: 0.0,
            noise_quadratic_per_m: 0.0,
            ..MapConfig::default()
        }
    }

    fn pose(t: [f64; 3], yaw: f64, pitch: f64) -> Pose {
        Pose::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(0.0, pitch, yaw),
        )
    }

    #[test]
    fn transform_chain_hand_computed() {
        // T_WD: at (1, 2, 3), turned 90 degrees about z. T_DC: the optical
        // frame looking along the device's x, 0.1 forward and 0.2 up.
        let world_from_device = pose([1.0, 2.0, 3.0], FRAC_PI_2, 0.0);
        let mut device_from_camera = forward_camera();
        device_from_camera.translation = Translation3::new(0.1, 0.0, 0.2);
        // p_C = (0.5, -0.2, 2): p_D = (z, -x, -y) + t_DC = (2.1, -0.5, 0.4);
        // p_W = Rz(90) p_D + t_WD = (0.5, 2.1, 0.4) + (1, 2, 3).
        let p = camera_to_world(
            &world_from_device,
            &device_from_camera,
            &Point3::new(0.5, -0.2, 2.0),
        );
        assert!((p - Point3::new(1.5, 4.1, 3.4)).norm() < 1e-12, "{p}");
    }

    /// A wall facing -x at x = `x_m`, 40 m wide and high.
    fn wall(x_m: f64) -> Geometry {
        Geometry::new(vec![Surface {
            name: "wall".into(),
            shape: Shape::Rect(RectShape::new(
                [x_m, 0.0, 1.0],
                [-1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [20.0, 20.0],
            )),
            colour: WALL_COLOUR,
            texture: Texture::Plain,
        }])
    }

    #[test]
    fn camera_facing_a_wall_noise_free() {
        let cfg = noise_free();
        let cam = DepthCamera::new(&cfg, forward_camera());
        let device = pose([0.0, 0.0, 1.0], 0.0, 0.0);
        let mut pts = Vec::new();
        let mut rng = noise::rng(1, &[1]);
        cast_depth_image(&wall(3.0), &cam, &device, &cfg, &mut rng, &mut pts);
        // Every ray of the 87 x 58 degree field reaches the wall at depth 3.
        assert_eq!(pts.len(), (cfg.columns * cfg.rows) as usize);
        let fx = 80.0 / (87f64.to_radians() / 2.0).tan();
        let fy = 60.0 / (58f64.to_radians() / 2.0).tan();
        for p in &pts {
            assert!(close(p.depth_m, 3.0, 1e-9) && close(p.in_world.x, 3.0, 1e-9));
            // Pixel (c, r) looks at (3, -3 (c + 0.5 - 80) / fx, 1 - 3 (r + 0.5 - 60) / fy):
            // image right is the device's -y, image down its -z.
            let xc = (f64::from(p.col) + 0.5 - 80.0) / fx;
            let yc = (f64::from(p.row) + 0.5 - 60.0) / fy;
            assert!(close(p.in_world.y, -3.0 * xc, 1e-9), "{p:?}");
            assert!(close(p.in_world.z, 1.0 - 3.0 * yc, 1e-9), "{p:?}");
        }
        // The corner pixel is 43.5 degrees less half a pixel to the left.
        let corner = pts.iter().find(|p| p.col == 0 && p.row == 0).unwrap();
        let half_px = 79.5 / 80.0 * (87f64.to_radians() / 2.0).tan();
        assert!(close(corner.in_world.y, 3.0 * half_px, 1e-9));
    }

    #[test]
    fn turned_and_offset_camera_points_are_on_the_wall_along_their_pixels() {
        // Turned by 20 degrees, the far corner of the field is at 7 m.
        let cfg = MapConfig {
            max_depth_m: 10.0,
            ..noise_free()
        };
        let mut device_from_camera = forward_camera();
        device_from_camera.translation = Translation3::new(0.05, 0.02, -0.03);
        let cam = DepthCamera::new(&cfg, device_from_camera);
        let device = pose([0.5, -0.3, 1.2], 0.35, -0.2);
        let mut pts = Vec::new();
        let mut rng = noise::rng(1, &[2]);
        cast_depth_image(&wall(3.5), &cam, &device, &cfg, &mut rng, &mut pts);
        assert_eq!(pts.len(), (cfg.columns * cfg.rows) as usize);
        let camera_from_world = (device * device_from_camera).inverse();
        for p in &pts {
            assert!(close(p.in_world.x, 3.5, 1e-9), "{p:?}");
            // The explicit chain, and back: p_C along the pixel's ray.
            let ray = cam.ray(p.col, p.row);
            let chain =
                camera_to_world(&device, &device_from_camera, &Point3::from(ray * p.depth_m));
            assert!((chain - p.in_world).norm() < 1e-9);
            let p_c = camera_from_world * p.in_world;
            assert!((p_c.coords / p_c.z - ray).norm() < 1e-9 && close(p_c.z, p.depth_m, 1e-9));
        }
    }

    #[test]
    fn depth_noise_matches_sigma_z() {
        let cfg = MapConfig::default();
        let cam = DepthCamera::new(&cfg, forward_camera());
        let device = pose([0.0, 0.0, 1.0], 0.0, 0.0);
        let z = 2.5;
        let mut res = Vec::new();
        for frame in 0..3 {
            let mut pts = Vec::new();
            let mut rng = noise::rng(7, &[STREAM, frame]);
            cast_depth_image(&wall(z), &cam, &device, &cfg, &mut rng, &mut pts);
            res.extend(pts.iter().map(|p| p.depth_m - z));
            // The noise is along the ray: the point stays on its pixel's ray.
            for p in &pts {
                let ray = cam.ray(p.col, p.row);
                let want =
                    camera_to_world(&device, &forward_camera(), &Point3::from(ray * p.depth_m));
                assert!((want - p.in_world).norm() < 1e-9);
            }
        }
        let n = res.len() as f64;
        let mean = res.iter().sum::<f64>() / n;
        let sd = (res.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        // 0.0012 + 0.0019 (2.5 - 0.4)^2 = 0.009579 m.
        let sigma = cfg.sigma_z(z);
        assert!(close(sigma, 0.009579, 1e-9));
        // 57 600 draws: the sd is within 1 % of sigma one time in three;
        // 5 % is a failure of the model, not bad luck.
        assert!(close(sd, sigma, 0.05 * sigma), "sd {sd} vs sigma {sigma}");
        assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "mean {mean}");
        assert!(res.iter().all(|r| r.abs() <= 4.0 * sigma + 1e-12));
    }
}
