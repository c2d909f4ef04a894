//! The 3D map of a scenario (`cloud.ply`): what a depth camera carried
//! along the true trajectory would build, as RTAB-Map does with an RGB-D
//! camera in Turner et al. (section II-B).
//!
//! The scene becomes [`Geometry`] (`geometry`): every fixture a box with
//! its yaw ([`BoxShape`], closed or with open fronts, [`FixtureShape`]),
//! every bounded reflector (shelf boards, back panels) a thin rectangle
//! ([`RectShape`]), the floor the rectangle `Scene.floor` at the height of
//! the floor reflector, and every other unbounded reflector (walls) its
//! plane clipped to the room: the floor's extent, from the floor up to
//! `wall_height_m` ([`ClippedPlane`]); the shapes and the casting are
//! [`crate::raycast`]'s. At key frames along the true trajectory
//! ([`keyframe_times`], `keyframes`) a [`DepthCamera`] (`depth_camera`)
//! casts a grid of pinhole rays; the nearest hit of each gets the axial
//! depth noise of [`MapConfig::sigma_z`] and goes to the world by explicit
//! transforms, `p_W = T_WD (T_DC p_C)` ([`camera_to_world`]; eq. 10 of
//! Turner et al., `P_g = R P_c + T`, with `R, T` the camera's pose in the
//! map). Hits are averaged per voxel (`voxels`: integer sums, so the
//! result does not depend on the thread count) and the cloud is capped
//! with [`PointCloud::downsample_to`]. Culling keeps it cheap: per key
//! frame, then per 8 x 8-pixel tile, only the surfaces whose bounding
//! spheres reach into that part of the view frustum are tested, nearest
//! first, and a ray stops at the first sphere beyond its best hit.
//!
//! [`BoxShape`]: crate::raycast::BoxShape
//! [`RectShape`]: crate::raycast::RectShape
//! [`ClippedPlane`]: crate::raycast::ClippedPlane
//!
//! Each surface has a colour: the floor grey with a 0.5 m checker and a
//! fine per-2 cm variation (texture for the viewer), fixtures by kind
//! (racks blue metal, shelves light wood, gondolas white metal), boards
//! wood, back panels steel, walls off-white; shaded by the incidence angle.
//!
//! ```
//! use tagtwin_sim::mapping::{self, MapConfig};
//! let sc = tagtwin_sim::preset("shelf-markers", 1).unwrap();
//! let cfg = MapConfig { columns: 40, rows: 30, ..MapConfig::default() };
//! let (cloud, stats) =
//!     mapping::build_map(&sc.scene, &sc.motion, sc.camera.as_ref(), 10.0, &cfg, 1);
//! assert!(stats.frames > 5 && cloud.len() > 1000);
//! ```

mod depth_camera;
mod geometry;
mod keyframes;
mod voxels;

use rayon::prelude::*;
use tagtwin_core::{Camera, PointCloud, Pose};

pub use crate::config::{FixtureShape, MapConfig};
pub(crate) use depth_camera::truncated_normal;
pub use depth_camera::{
    DepthCamera, DepthPoint, camera_to_world, cast_depth_image, forward_camera,
};
pub use geometry::{Geometry, Surface, Texture};
pub use keyframes::keyframe_times;

use crate::noise;
use crate::scene::{Motion, Scene};
use depth_camera::{NOISE_TRUNCATION, cast_depth_image_with};
use voxels::{KEY_BITS, VoxelGrid, VoxelStack, merge_into};

/// Key stream of the depth-noise draws.
const STREAM: u64 = 0xde97;

/// Key frames per parallel work item.
const FRAMES_PER_CHUNK: usize = 8;

/// Positions are summed in whole micrometres from the grid's corner (at
/// least; coarser for scenes over 4 km): exact, order-free sums.
const POSITION_QUANTUM_M: f64 = 1e-6;

/// What building the map did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MapStats {
    /// Key frames cast.
    pub frames: u64,
    /// Depth measurements (rays that hit within range).
    pub hits: u64,
    /// The voxel side of the final cap, when the cloud was above
    /// `max_points`.
    pub cap_voxel_m: Option<f64>,
}

/// Build the map of a scenario: key frames along the true `motion` over
/// `[0, end_s]`, cast with the scenario's camera mounting (or
/// [`forward_camera`]), the depth noise drawn per frame from the stream
/// keyed by (seed, frame), averaged per voxel and capped at
/// `cfg.max_points`. The same seed gives the same cloud whatever the
/// number of threads.
pub fn build_map(
    scene: &Scene,
    motion: &Motion,
    camera: Option<&Camera>,
    end_s: f64,
    cfg: &MapConfig,
    seed: u64,
) -> (PointCloud, MapStats) {
    let geom = Geometry::from_scene(scene, cfg);
    let device_from_camera = camera.map_or_else(forward_camera, |c| c.device_from_camera);
    let cam = DepthCamera::new(cfg, device_from_camera);
    let times = keyframe_times(motion, end_s, cfg);
    let poses: Vec<(usize, Pose)> = times
        .iter()
        .enumerate()
        .map(|(i, &t)| (i, motion.pose(t)))
        .collect();
    let mut stats = MapStats {
        frames: poses.len() as u64,
        ..MapStats::default()
    };
    let Some((lo, hi)) = geom.bounds() else {
        return (PointCloud::default(), stats);
    };
    let cloud = if cfg.voxel_m > 0.0 {
        // Noise moves a point along its ray by at most the truncation
        // times sigma at the farthest depth, times the longest ray.
        let slant = cam.corners().iter().map(|c| c.norm()).fold(0.0, f64::max);
        let margin =
            NOISE_TRUNCATION * cfg.sigma_z(cfg.max_depth_m).max(cfg.sigma_z(0.0)) * slant + 0.01;
        let extent = (0..3)
            .map(|a| hi[a] - lo[a] + 2.0 * margin)
            .fold(0.0, f64::max);
        // Raised, if need be, so that the scene spans the packed key, and
        // the positions 32-bit quanta.
        let voxel = cfg.voxel_m.max(extent / ((1u64 << KEY_BITS) - 2) as f64);
        let grid = VoxelGrid {
            inv: 1.0 / voxel,
            lo: [0, 1, 2].map(|a| lo[a] - margin),
            quantum_m: POSITION_QUANTUM_M.max(extent / 4.0e9),
        };
        // Chunks of frames cast and summed per voxel in parallel; each
        // worker's run of chunks merged on a binary-counter stack, the runs
        // merged pairwise. Integer sums: the result does not depend on how
        // the work was split.
        let (voxels, hits) = poses
            .par_chunks(FRAMES_PER_CHUNK)
            .map_init(Vec::new, |recs, chunk| {
                recs.clear();
                for (i, pose) in chunk {
                    let mut rng = noise::rng(seed, &[STREAM, *i as u64]);
                    cast_depth_image_with(&geom, &cam, pose, cfg, &mut rng, |p| {
                        recs.push(grid.record(&p));
                    });
                }
                (VoxelGrid::collapse(recs), recs.len() as u64)
            })
            .fold(
                || (VoxelStack::default(), 0u64),
                |(mut stack, h), (part, n)| {
                    stack.push(part);
                    (stack, h + n)
                },
            )
            .map(|(stack, h)| (stack.finish(), h))
            .reduce(
                || (Vec::new(), 0),
                |(a, ha), (b, hb)| {
                    let mut out = Vec::new();
                    merge_into(&a, &b, &mut out);
                    (out, ha + hb)
                },
            );
        stats.hits = hits;
        PointCloud {
            points: voxels.iter().map(|v| grid.mean(v)).collect(),
            colours: Some(voxels.iter().map(|v| v.colour()).collect()),
        }
    } else {
        let images: Vec<Vec<DepthPoint>> = poses
            .par_iter()
            .map(|(i, pose)| {
                let mut buf = Vec::new();
                let mut rng = noise::rng(seed, &[STREAM, *i as u64]);
                cast_depth_image(&geom, &cam, pose, cfg, &mut rng, &mut buf);
                buf
            })
            .collect();
        stats.hits = images.iter().map(|f| f.len() as u64).sum();
        let points = images
            .iter()
            .flatten()
            .map(|p| {
                [
                    p.in_world.x as f32,
                    p.in_world.y as f32,
                    p.in_world.z as f32,
                ]
            })
            .collect();
        let colours = images.iter().flatten().map(|p| p.colour).collect();
        PointCloud {
            points,
            colours: Some(colours),
        }
    };
    if cfg.max_points > 0 && cloud.len() > cfg.max_points {
        let (capped, v) = cloud.downsample_to(cfg.max_points);
        stats.cap_voxel_m = v;
        return (capped, stats);
    }
    (cloud, stats)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use nalgebra::Point3;
    use rayon::ThreadPoolBuilder;

    fn noise_free() -> MapConfig {
        MapConfig {
            noise_base_m: 0.0,
            noise_quadratic_per_m: 0.0,
            ..MapConfig::default()
        }
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn bad_map_settings_are_rejected() {
        let bad = |f: &dyn Fn(&mut MapConfig)| {
            let mut c = crate::SimConfig::default();
            f(&mut c.map);
            c.validate().err().unwrap_or_default()
        };
        assert!(crate::SimConfig::default().validate().is_ok());
        assert!(bad(&|m| m.columns = 0).contains("map.columns"));
        assert!(bad(&|m| m.hfov_deg = 180.0).contains("map.hfov_deg"));
        assert!(bad(&|m| m.min_depth_m = 5.0).contains("map.min_depth_m"));
        assert!(bad(&|m| m.noise_base_m = -1.0).contains("map.noise_base_m"));
        assert!(bad(&|m| m.voxel_m = f64::NAN).contains("map.voxel_m"));
        assert!(bad(&|m| m.sample_rate_hz = 0.0).contains("map.sample_rate_hz"));
    }

    #[test]
    fn sigma_z_hand_computed() {
        let cfg = MapConfig::default();
        assert!(close(cfg.sigma_z(0.4), 0.0012, 1e-15));
        assert!(close(cfg.sigma_z(2.4), 0.0012 + 0.0019 * 4.0, 1e-15));
    }

    /// The end of a preset's timeline (its timed segments).
    fn end_s(sc: &crate::Scenario) -> f64 {
        sc.segments
            .iter()
            .map(|s| match s.end {
                crate::SegmentEnd::Duration(d) => d,
                crate::SegmentEnd::Rounds(_) => 0.0,
            })
            .sum()
    }

    #[test]
    fn retail_rack_noise_free_hits_lie_on_the_scene() {
        let sc = crate::preset("retail-rack", 1).unwrap();
        let cfg = MapConfig {
            columns: 64,
            rows: 48,
            voxel_m: 0.0,
            max_points: 0,
            ..noise_free()
        };
        let (cloud, stats) = build_map(&sc.scene, &sc.motion, None, end_s(&sc), &cfg, 1);
        assert_eq!(cloud.len() as u64, stats.hits);
        assert!(cloud.len() > 100_000, "{} points", cloud.len());
        let g = Geometry::from_scene(&sc.scene, &cfg);
        let mut worst = 0.0f64;
        for p in &cloud.points {
            let q = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            worst = worst.max(g.distance(&q));
        }
        // f32 storage rounds by about 0.5 um at 5 m.
        assert!(worst < 1e-3, "a point {worst} m from every surface");
        // Every kind of surface is seen: the rack's ends and top, the
        // boards, the floor.
        let near = |f: &dyn Fn(&[f32; 3]) -> bool| cloud.points.iter().filter(|p| f(p)).count();
        assert!(near(&|p| (p[0].abs() - 0.5).abs() < 1e-3 && p[2] > 0.1) > 500);
        assert!(near(&|p| (p[2] - 0.85).abs() < 1e-3 && p[0].abs() < 0.49) > 500);
        assert!(near(&|p| p[2].abs() < 1e-3 && p[0].abs() > 0.6) > 5000);
    }

    /// Points within a fixture's box grown by `grow_m`.
    fn inside(cloud: &PointCloud, f: &crate::Fixture, grow_m: f64) -> usize {
        let (c, s) = (f.yaw_rad.cos(), f.yaw_rad.sin());
        cloud
            .points
            .iter()
            .filter(|p| {
                let d = [f64::from(p[0]) - f.center[0], f64::from(p[1]) - f.center[1]];
                let local = [
                    c * d[0] + s * d[1],
                    -s * d[0] + c * d[1],
                    f64::from(p[2]) - f.center[2],
                ];
                (0..3).all(|a| local[a].abs() <= f.size[a] / 2.0 + grow_m)
            })
            .count()
    }

    #[test]
    fn retail_rack_map_covers_the_rack_and_is_deterministic() {
        let sc = crate::preset("retail-rack", 1).unwrap();
        let cfg = MapConfig::default();
        let end = end_s(&sc);
        let one = ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let (a, sa) = one.install(|| build_map(&sc.scene, &sc.motion, None, end, &cfg, 3));
        let (b, _) = build_map(&sc.scene, &sc.motion, None, end, &cfg, 3);
        assert_eq!(a, b, "the same seed gave another cloud");
        let (c, _) = build_map(&sc.scene, &sc.motion, None, end, &cfg, 4);
        assert_ne!(a, c, "seeds 3 and 4 gave the same cloud");
        assert!(sa.frames > 50 && a.len() > 50_000 && a.len() <= cfg.max_points);
        assert_eq!(a.colours.as_ref().map(Vec::len), Some(a.len()));
        for f in &sc.scene.fixtures {
            let n = inside(&a, f, 0.02);
            assert!(n > 5000, "{}: {n} points", f.name);
        }
        // Noise on and voxel means: still near the surfaces (4 sigma at
        // 4 m is 10 cm; most points are much nearer).
        let g = Geometry::from_scene(&sc.scene, &cfg);
        let near = a
            .points
            .iter()
            .filter(|p| {
                let q = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                g.distance(&q) < 0.02
            })
            .count();
        assert!(near as f64 > 0.9 * a.len() as f64, "{near} of {}", a.len());
    }

    #[test]
    fn store_map_covers_every_gondola() {
        let sc = crate::preset("store", 1).unwrap();
        let cfg = MapConfig {
            columns: 40,
            rows: 30,
            ..MapConfig::default()
        };
        let (cloud, _) = build_map(&sc.scene, &sc.motion, None, end_s(&sc), &cfg, 1);
        for f in &sc.scene.fixtures {
            let n = inside(&cloud, f, 0.02);
            assert!(n > 200, "{}: {n} points", f.name);
        }
    }
}
