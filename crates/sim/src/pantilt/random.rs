//! Randomized pan/tilt scenes from a seed: supports at random places,
//! tagged objects in view or spread wide, distractors and clutter.

use nalgebra::{Isometry3, Point3, Vector3};
use rand::RngExt;

use super::layout::{assemble, camera_position, standing, support};
use super::paper::{cub, cyl};
use super::trial::{Trial, run_trial};
use super::{CATALOGUE, CLUTTER_COLOURS, SUMMARY, Spread, catalogue_epc, robot_camera};
use crate::noise;
use crate::render::SceneGeometry;
use crate::scene::{Fixture, ObjectRole, ObjectShape, Scenario, Scene, SceneObject};

/// Hue (degrees) and saturation of an RGB colour.
pub(super) fn hue_saturation(c: [u8; 3]) -> (f64, f64) {
    let [r, g, b] = c.map(|v| f64::from(v) / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    if d <= 1e-9 {
        return (0.0, 0.0);
    }
    let h = if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    (h, d / max)
}

/// Whether two colours look alike to a hue histogram: both saturated
/// (> 0.35) and less than 20 degrees of hue apart (the catalogue's
/// closest pair, red and orange, is 27 degrees apart).
pub fn similar_hue(a: [u8; 3], b: [u8; 3]) -> bool {
    let ((ha, sa), (hb, sb)) = (hue_saturation(a), hue_saturation(b));
    let dh = (ha - hb).abs();
    sa > 0.35 && sb > 0.35 && dh.min(360.0 - dh) < 20.0
}

pub(super) fn jitter_colour<R: RngExt>(rng: &mut R, c: [u8; 3], by: f64) -> [u8; 3] {
    c.map(|v| {
        (f64::from(v) + rng.random_range(-by..by))
            .round()
            .clamp(0.0, 255.0) as u8
    })
}

/// Whether two yawed rectangles (centre, half sizes, yaw) come closer than
/// `gap_m`: separating axes of both.
pub(super) fn rects_overlap(
    a: ([f64; 2], [f64; 2], f64),
    b: ([f64; 2], [f64; 2], f64),
    gap_m: f64,
) -> bool {
    let axes = |yaw: f64| {
        let (s, c) = yaw.sin_cos();
        [[c, s], [-s, c]]
    };
    let (aa, ab) = (axes(a.2), axes(b.2));
    let d = [b.0[0] - a.0[0], b.0[1] - a.0[1]];
    let dot = |u: [f64; 2], v: [f64; 2]| u[0] * v[0] + u[1] * v[1];
    for axis in aa.iter().chain(ab.iter()) {
        let ra = a.1[0] * dot(aa[0], *axis).abs() + a.1[1] * dot(aa[1], *axis).abs();
        let rb = b.1[0] * dot(ab[0], *axis).abs() + b.1[1] * dot(ab[1], *axis).abs();
        if dot(d, *axis).abs() > ra + rb + gap_m {
            return false;
        }
    }
    true
}

pub(super) fn footprint(f: &Fixture) -> ([f64; 2], [f64; 2], f64) {
    (
        [f.center[0], f.center[1]],
        [f.size[0] / 2.0, f.size[1] / 2.0],
        f.yaw_rad,
    )
}

/// Whether `object` is seen from the camera at `eye`: the rays to its
/// centre and to the middle of its top half first meet it.
pub(super) fn unhidden(
    geom: &SceneGeometry,
    objects: &[SceneObject],
    i: usize,
    eye: &Point3<f64>,
) -> bool {
    let o = &objects[i];
    let c = Point3::from(o.center);
    [0.0, 0.5].iter().all(|up| {
        let target = c + Vector3::new(0.0, 0.0, up * o.half_height_m());
        let d = target - eye;
        matches!(geom.cast(eye, &d, 1.0 + 1e-6), Some((Some(j), _)) if j == i)
    })
}

/// Whether the centre of `object` projects at least `margin_px` inside the
/// image of the robot's camera.
pub(super) fn in_view(object: &SceneObject, margin_px: f64) -> bool {
    let cam = robot_camera();
    let p_c = cam.device_from_camera.inverse() * Point3::from(object.center);
    cam.project(&p_c).is_some_and(|px| {
        px.x >= margin_px
            && px.y >= margin_px
            && px.x <= f64::from(cam.width) - 1.0 - margin_px
            && px.y <= f64::from(cam.height) - 1.0 - margin_px
    })
}

/// A random support: a table, a desk or a cabinet at `dist_m` and
/// `azimuth_rad` from the robot, facing it within 15 degrees.
pub(super) fn random_support<R: RngExt>(
    rng: &mut R,
    i: usize,
    dist_m: f64,
    azimuth_rad: f64,
) -> Fixture {
    let kind = ["table", "desk", "cabinet"][rng.random_range(0..3usize)];
    let size = match kind {
        "cabinet" => [
            rng.random_range(0.4..0.6),
            rng.random_range(0.7..1.1),
            rng.random_range(0.85..1.05),
        ],
        _ => [
            rng.random_range(0.6..0.8),
            rng.random_range(1.0..1.8),
            rng.random_range(0.68..0.78),
        ],
    };
    let yaw = azimuth_rad + rng.random_range(-15f64..15.0).to_radians();
    let xy = [dist_m * azimuth_rad.cos(), dist_m * azimuth_rad.sin()];
    support(&format!("{kind}-{}", i + 1), kind, xy, size, yaw)
}

/// A randomized pan-tilt scene from `seed` (see the module doc): the same
/// seed gives the same scene.
pub fn random_scenario(seed: u64, spread: Spread) -> Scenario {
    let mut rng = noise::rng(seed, &[0x9a7, 1]);
    let eye = camera_position(&Isometry3::identity());
    // Supports.
    let max_az = match spread {
        Spread::InView => 12f64,
        Spread::Wide => 70.0,
    }
    .to_radians();
    let (dist, az) = (
        rng.random_range(1.5..2.1),
        rng.random_range(-max_az..max_az),
    );
    let mut fixtures = vec![random_support(&mut rng, 0, dist, az)];
    if rng.random::<f64>() < 0.6 {
        for _ in 0..20 {
            let side: f64 = if rng.random::<bool>() { 1.0 } else { -1.0 };
            let az = match spread {
                Spread::InView => side * rng.random_range(18f64..30.0).to_radians(),
                Spread::Wide => rng.random_range(-max_az..max_az),
            };
            let dist = rng.random_range(1.3..2.6);
            let f = random_support(&mut rng, 1, dist, az);
            if !rects_overlap(footprint(&f), footprint(&fixtures[0]), 0.15) {
                fixtures.push(f);
                break;
            }
        }
    }
    // Which catalogue objects are tagged.
    let mut picks: Vec<usize> = (0..CATALOGUE.len()).collect();
    for i in 0..3 {
        let j = rng.random_range(i..picks.len());
        picks.swap(i, j);
    }
    picks.truncate(3);
    // What to place: tagged first, then distractors, then clutter.
    // Objects to place, their centres still to be set.
    let unplaced = |name: String, shape, colour, role, epc| SceneObject {
        name,
        shape,
        center: [0.0; 3],
        yaw_rad: 0.0,
        colour,
        epc,
        role,
    };
    let mut wanted: Vec<SceneObject> = Vec::new();
    for &k in &picks {
        let t = &CATALOGUE[k];
        let s = rng.random_range(0.9..1.1);
        let shape = match t.shape {
            ObjectShape::Box { size } => ObjectShape::Box {
                size: size.map(|v| v * s),
            },
            ObjectShape::Cylinder { radius_m, height_m } => cyl(radius_m * s, height_m * s),
        };
        let colour = jitter_colour(&mut rng, t.colour, 4.0);
        wanted.push(unplaced(
            t.name.into(),
            shape,
            colour,
            ObjectRole::Tagged,
            Some(catalogue_epc(k)),
        ));
    }
    let tagged_colours: Vec<[u8; 3]> = wanted.iter().map(|w| w.colour).collect();
    let random_shape = |rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
        if rng.random::<bool>() {
            cyl(rng.random_range(0.025..0.055), rng.random_range(0.06..0.26))
        } else {
            cub(
                rng.random_range(0.04..0.2),
                rng.random_range(0.04..0.2),
                rng.random_range(0.03..0.25),
            )
        }
    };
    for &k in &picks {
        let n = match rng.random::<f64>() {
            x if x < 0.2 => 2,
            x if x < 0.7 => 1,
            _ => 0,
        };
        for j in 0..n {
            let shape = random_shape(&mut rng);
            let colour = jitter_colour(&mut rng, CATALOGUE[k].colour, 14.0);
            let name = format!("{}-distractor-{}", CATALOGUE[k].name, j + 1);
            wanted.push(unplaced(name, shape, colour, ObjectRole::Distractor, None));
        }
    }
    let palette: Vec<(&str, [u8; 3])> = CLUTTER_COLOURS
        .iter()
        .copied()
        .filter(|(_, c)| !tagged_colours.iter().any(|t| similar_hue(*t, *c)))
        .collect();
    let n_clutter = rng.random_range(3..=7usize);
    for j in 0..n_clutter {
        let (cname, base) = palette[rng.random_range(0..palette.len())];
        let shape = random_shape(&mut rng);
        let jittered = jitter_colour(&mut rng, base, 8.0);
        let colour = if tagged_colours.iter().any(|t| similar_hue(*t, jittered)) {
            base
        } else {
            jittered
        };
        let name = format!("{cname}-clutter-{}", j + 1);
        wanted.push(unplaced(name, shape, colour, ObjectRole::Clutter, None));
    }
    // Place them.
    let areas: Vec<f64> = fixtures.iter().map(|f| f.size[0] * f.size[1]).collect();
    let total: f64 = areas.iter().sum();
    let mut objects: Vec<SceneObject> = Vec::new();
    let scene_of = |fixtures: &[Fixture], objects: &[SceneObject]| Scene {
        fixtures: fixtures.to_vec(),
        reflectors: vec![],
        tags: vec![],
        markers: vec![],
        floor: [0.0; 4],
        objects: objects.to_vec(),
        zones: vec![],
    };
    for w in wanted {
        let tagged = w.role == ObjectRole::Tagged;
        for _attempt in 0..60 {
            let mut pick = rng.random::<f64>() * total;
            let mut fi = 0;
            while fi + 1 < fixtures.len() && pick > areas[fi] {
                pick -= areas[fi];
                fi += 1;
            }
            let f = &fixtures[fi];
            let r = w.footprint_radius_m();
            let (hx, hy) = (f.size[0] / 2.0 - r - 0.03, f.size[1] / 2.0 - r - 0.03);
            if hx <= 0.0 || hy <= 0.0 {
                continue;
            }
            let local = [rng.random_range(-hx..hx), rng.random_range(-hy..hy)];
            let yaw = f.yaw_rad + rng.random_range(-0.6..0.6);
            let o = standing(
                w.name.clone(),
                w.shape,
                f,
                local,
                yaw,
                w.colour,
                w.role,
                w.epc.clone(),
            );
            let free = objects.iter().all(|p| {
                let d = (p.center[0] - o.center[0]).hypot(p.center[1] - o.center[1]);
                d > p.footprint_radius_m() + r + 0.03
            });
            if !free || (tagged && spread == Spread::InView && !in_view(&o, 40.0)) {
                continue;
            }
            let mut trial = objects.clone();
            trial.push(o);
            // No tagged object may be hidden (in view only).
            if spread == Spread::InView {
                let geom = SceneGeometry::new(&scene_of(&fixtures, &trial));
                let ok = trial
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| p.role == ObjectRole::Tagged)
                    .all(|(i, _)| unhidden(&geom, &trial, i, &eye));
                if !ok {
                    continue;
                }
            }
            objects = trial;
            break;
        }
    }
    let mut tag_rng = noise::rng(seed, &[0x9a7, 2]);
    let mut tag_pose = |_i: usize| {
        (
            tag_rng.random_range(-40f64..40.0).to_radians(),
            tag_rng.random_range(-0.4..0.4),
            tag_rng.random_range(-30f64..30.0).to_radians(),
        )
    };
    let spread_name = match spread {
        Spread::InView => "in view",
        Spread::Wide => "wide",
    };
    let description = format!(
        "{SUMMARY} A randomized scene (seed {seed}, {spread_name}): {} supports, {} objects.",
        fixtures.len(),
        objects.len()
    );
    // A tagged object that found no place (rare: 60 tries) is left out,
    // with its tag.
    assemble(
        &format!("random-{seed}"),
        &description,
        fixtures,
        objects,
        &mut tag_pose,
    )
}

/// A randomized trial: [`random_scenario`] simulated with the same seed.
pub fn random_trial(seed: u64, spread: Spread) -> Trial {
    run_trial(random_scenario(seed, spread), seed).expect("random scenes are valid scenarios")
}
