//! The pan-tilt scene (Deyle et al., RF Vision): the scan covers its raster
//! and is deterministic; the RSSI of a tag peaks at its bearing; the
//! rendered images show the objects where they are, with the depth of the
//! geometry; object-database images show their object.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use nalgebra::{Point3, Vector3};
use tagtwin_core::Camera;
use tagtwin_rf::ChannelPlan;
use tagtwin_sim::pantilt::{self, Spread};
use tagtwin_sim::raycast::pixel_ray;
use tagtwin_sim::render::{OBJECT_BACKGROUND, SceneGeometry};
use tagtwin_sim::*;

/// Mean RSSI per (port, tilt index, pan index) of one tag.
fn rssi_grid(ds: &Dataset, epc: &str) -> BTreeMap<(u32, i64, i64), f64> {
    let id = ds.reads.id_of(&epc.parse().unwrap()).unwrap();
    let mut acc: BTreeMap<(u32, i64, i64), (f64, f64)> = BTreeMap::new();
    for r in ds.reads.reads.iter().filter(|r| r.tag == id) {
        let pan = (r.pan_rad.unwrap().to_degrees() / 3.0).round() as i64;
        let tilt = (r.tilt_rad.unwrap().to_degrees() / 10.0).round() as i64;
        let e = acc.entry((r.antenna, tilt, pan)).or_default();
        e.0 += r.rssi_dbm.unwrap();
        e.1 += 1.0;
    }
    acc.into_iter().map(|(k, (s, n))| (k, s / n)).collect()
}

#[test]
fn scan_covers_the_raster_and_is_deterministic() {
    let sc = preset("pan-tilt-scene", 1).unwrap();
    let a = simulate(&sc, 5, &mut |_| {}).unwrap();
    let b = simulate(&sc, 5, &mut |_| {}).unwrap();
    assert_eq!(a.reads, b.reads);
    assert_eq!(a.images, b.images);
    let c = simulate(&sc, 6, &mut |_| {}).unwrap();
    assert_ne!(a.reads, c.reads);
    let pt = &sc.config.pan_tilt;
    let bearings = pt.bearings_rad();
    assert_eq!(bearings.len(), 61 * 7);
    assert_eq!(
        a.stats.rounds,
        2 * bearings.len() as u64 * u64::from(pt.rounds_per_bearing)
    );
    assert_eq!(a.device.antennas.len(), 2);
    // Every read carries a raster bearing and a port; reads come in scan
    // order: port 1's raster, then port 2's.
    let mut seen = std::collections::BTreeSet::new();
    let mut order: Vec<(u32, usize)> = Vec::new();
    for r in &a.reads.reads {
        let (p, t) = (r.pan_rad.unwrap(), r.tilt_rad.unwrap());
        let k = bearings
            .iter()
            .position(|b| (b[0] - p).abs() < 1e-12 && (b[1] - t).abs() < 1e-12)
            .unwrap_or_else(|| panic!("bearing {p} {t} is not in the raster"));
        assert!(r.antenna == 1 || r.antenna == 2);
        seen.insert((r.antenna, k));
        order.push((r.antenna, k));
    }
    assert!(
        order.windows(2).all(|w| w[0] <= w[1]),
        "reads out of scan order"
    );
    // Tags 1.5-2 m ahead at 30 dBm are heard at nearly every bearing.
    let covered = seen.len() as f64 / (2 * bearings.len()) as f64;
    assert!(covered > 0.9, "{covered}");
    // Times increase and the robot stays put.
    assert!(a.reads.reads.windows(2).all(|w| w[0].time_s <= w[1].time_s));
    let (t0, t1) = a.trajectory_true.span_s().unwrap();
    assert!(t1 - t0 > 30.0);
}

#[test]
fn rssi_peaks_at_the_tag_bearing_without_multipath() {
    let mut sc = preset("pan-tilt-scene", 1).unwrap();
    sc.config.multipath = false;
    sc.config.fading_sigma_db = 0.0;
    sc.config.rssi_noise_db = 0.0;
    sc.config.rssi_step_db = 0.0;
    sc.config.gen2.decode_failure_prob = 0.0;
    // One carrier: hopping moves the free-space loss by up to 0.5 dB, more
    // than the beam falls within a pan step of its peak.
    sc.config.channel_plan = ChannelPlan::Custom(vec![915e6]);
    let trial = pantilt::run_trial(sc.clone(), 1).unwrap();
    for o in &trial.objects {
        let grid = rssi_grid(&trial.dataset, &o.epc);
        for &(port, az, el) in &o.bearings {
            let row = (el.to_degrees() / 10.0).round() as i64;
            let best = grid
                .iter()
                .filter(|((p, t, _), _)| *p == port && *t == row)
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|((_, _, pan), _)| *pan as f64 * 3.0)
                .unwrap();
            let err = best - az.to_degrees();
            println!(
                "{} port {port}: peak {best} deg, true {:.2} deg",
                o.name,
                az.to_degrees()
            );
            assert!(err.abs() <= 1.5 + 1e-9, "{} port {port}: {err} deg", o.name);
        }
    }
    // With the default noise, fading and hopping (still no multipath), a
    // parabola through the smoothed peak is within a few degrees.
    let defaults = pantilt::pan_tilt_config();
    sc.config = SimConfig {
        multipath: false,
        ..defaults
    };
    let trial = pantilt::run_trial(sc, 2).unwrap();
    for o in &trial.objects {
        let grid = rssi_grid(&trial.dataset, &o.epc);
        for &(port, az, el) in &o.bearings {
            let row = (el.to_degrees() / 10.0).round() as i64;
            let curve: Vec<(f64, f64)> = grid
                .iter()
                .filter(|((p, t, _), _)| *p == port && *t == row)
                .map(|((_, _, pan), v)| (*pan as f64 * 3.0, *v))
                .collect();
            let est = parabola_peak(&curve);
            let err = est - az.to_degrees();
            println!(
                "noisy {} port {port}: peak {est:.2} deg, true {:.2} deg",
                o.name,
                az.to_degrees()
            );
            assert!(err.abs() <= 4.0, "{} port {port}: {err} deg", o.name);
        }
    }
}

/// The vertex of a least-squares parabola through the points within 30
/// degrees of the maximum of a 5-point moving average.
fn parabola_peak(curve: &[(f64, f64)]) -> f64 {
    let smooth: Vec<f64> = (0..curve.len())
        .map(|i| {
            let lo = i.saturating_sub(2);
            let hi = (i + 3).min(curve.len());
            curve[lo..hi].iter().map(|c| c.1).sum::<f64>() / (hi - lo) as f64
        })
        .collect();
    let imax = (0..smooth.len())
        .max_by(|&a, &b| smooth[a].total_cmp(&smooth[b]))
        .unwrap();
    let x0 = curve[imax].0;
    let pts: Vec<(f64, f64)> = curve
        .iter()
        .filter(|(x, _)| (x - x0).abs() <= 30.0)
        .map(|(x, y)| (x - x0, *y))
        .collect();
    // Normal equations of y = a + b x + c x^2.
    let mut m = nalgebra::Matrix3::zeros();
    let mut v = nalgebra::Vector3::zeros();
    for (x, y) in &pts {
        let f = nalgebra::Vector3::new(1.0, *x, x * x);
        m += f * f.transpose();
        v += f * *y;
    }
    let c = m.lu().solve(&v).unwrap();
    x0 - c[1] / (2.0 * c[2])
}

/// The ray of pixel `(x, y)` in `W`, scaled to unit depth, and its origin.
fn pixel_ray_world(
    cam: &Camera,
    images: &CameraImages,
    x: u32,
    y: u32,
) -> (Point3<f64>, Vector3<f64>) {
    let t = images.world_from_camera;
    (
        Point3::from(t.translation.vector),
        t.rotation * pixel_ray(cam, f64::from(x), f64::from(y)),
    )
}

/// The shade `s` that best explains `pixel` as `s * albedo`, and the
/// largest channel residual.
fn shade_fit(pixel: [u8; 3], albedo: [u8; 3]) -> (f64, f64) {
    let p = pixel.map(f64::from);
    let a = albedo.map(f64::from);
    let s = (p[0] * a[0] + p[1] * a[1] + p[2] * a[2]) / (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    let res = (0..3).map(|i| (p[i] - s * a[i]).abs()).fold(0.0, f64::max);
    (s, res)
}

#[test]
fn objects_are_drawn_where_they_are_with_their_colour_and_depth() {
    let trial = pantilt::run_trial(pantilt::paper_scenario(0, 0).unwrap(), 1).unwrap();
    let images = trial.images();
    let cam = trial.camera();
    let cfg = &trial.scenario.config.images;
    let geom = SceneGeometry::new(&trial.scenario.scene);
    assert_eq!(trial.objects.len(), 3);
    for o in &trial.objects {
        let obj = &trial.scenario.scene.objects[o.object];
        let c = o.center_pixel.unwrap();
        let (x, y) = (c.x.round() as u32, c.y.round() as u32);
        assert_eq!(images.object_at(x, y), Some(o.object), "{}", o.name);
        let (s, res) = shade_fit(images.rgb.get(x, y).unwrap(), obj.colour);
        assert!(
            (cfg.ambient - 0.02..=1.02).contains(&s) && res <= 4.0 * cfg.colour_noise + 1.0,
            "{}: shade {s}, residual {res}",
            o.name
        );
        // The depth is the distance along the optical axis to the object's
        // front, within the depth noise.
        let (eye, dir) = pixel_ray_world(cam, images, x, y);
        let (hit, t) = geom.cast(&eye, &dir, 100.0).unwrap();
        assert_eq!(hit, Some(o.object));
        let r = obj.footprint_radius_m();
        assert!(
            t <= o.center_camera.z + 1e-9 && t >= o.center_camera.z - r - 1e-9,
            "{}: hit at {t}, centre at {}",
            o.name,
            o.center_camera.z
        );
        let d = images.depth.depth_m(x, y).unwrap();
        assert!(
            (d - t).abs() <= 4.0 * cfg.sigma_z(t) + 5e-4,
            "{}: depth {d} vs {t}",
            o.name
        );
        // The bounding box holds the centre; the object covers it.
        let [x0, y0, x1, y1] = o.bounding_box.unwrap();
        assert!(x0 <= x && x <= x1 && y0 <= y && y <= y1);
        assert!(o.pixels > 500, "{}: {} px", o.name, o.pixels);
        assert!(trial.on_object(&o.epc, &o.center_world, 0.0));
        let above = o.center_world + Vector3::new(0.0, 0.0, obj.half_height_m() + 0.05);
        assert!(!trial.on_object(&o.epc, &above, 0.01));
    }
}

#[test]
fn background_depth_is_the_distance_to_wall_and_floor() {
    let trial = pantilt::run_trial(pantilt::paper_scenario(0, 0).unwrap(), 1).unwrap();
    let images = trial.images();
    let cam = trial.camera();
    let cfg = &trial.scenario.config.images;
    // The top rows see the back wall, the plane x = 3.4 m.
    let mut errs = Vec::new();
    let mut sigma = 0.0;
    for y in 0..20 {
        for x in (0..640).step_by(4) {
            assert_eq!(images.object_at(x, y), None);
            let (eye, dir) = pixel_ray_world(cam, images, x, y);
            let t = (3.4 - eye.x) / dir.x;
            let d = images.depth.depth_m(x, y).unwrap();
            assert!(
                (d - t).abs() <= 4.0 * cfg.sigma_z(t) + 5e-4,
                "({x}, {y}): {d} vs {t}"
            );
            errs.push(d - t);
            sigma += cfg.sigma_z(t).powi(2);
        }
    }
    let n = errs.len() as f64;
    let mean = errs.iter().sum::<f64>() / n;
    let sd = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n).sqrt();
    let want = (sigma / n).sqrt();
    assert!(mean.abs() < 0.1 * want, "mean {mean}");
    assert!((sd / want - 1.0).abs() < 0.1, "sd {sd} vs model {want}");
    // The bottom centre sees the floor between the table's legs.
    for x in [300, 320, 340] {
        let y = 475;
        assert_eq!(images.object_at(x, y), None);
        let (eye, dir) = pixel_ray_world(cam, images, x, y);
        let t = -eye.z / dir.z;
        let d = images.depth.depth_m(x, y).unwrap();
        assert!(
            (d - t).abs() <= 4.0 * cfg.sigma_z(t) + 5e-4,
            "floor {d} vs {t}"
        );
    }
}

#[test]
fn object_images_show_their_object() {
    let trial = pantilt::run_trial(pantilt::paper_scenario(1, 2).unwrap(), 3).unwrap();
    let images = trial.images();
    assert_eq!(images.object_images.len(), 3);
    for oi in &images.object_images {
        let obj = &trial.scenario.scene.objects[oi.object];
        assert_eq!(obj.epc.as_deref(), Some(oi.epc.as_str()));
        let im = &oi.image;
        let side = trial.scenario.config.images.object_image_px;
        assert_eq!((im.width, im.height), (side, side));
        let centre = im.get(side / 2, side / 2).unwrap();
        assert!(
            pantilt::similar_hue(centre, obj.colour),
            "{}: {centre:?}",
            oi.name
        );
        let mut object_px = 0usize;
        let mut same = 0usize;
        for px in im.data.chunks_exact(3) {
            let p = [px[0], px[1], px[2]];
            let off =
                (0..3).any(|i| (i32::from(p[i]) - i32::from(OBJECT_BACKGROUND[i])).abs() > 25);
            if off {
                object_px += 1;
                same += usize::from(pantilt::similar_hue(p, obj.colour));
            }
        }
        let cover = object_px as f64 / (side * side) as f64;
        let share = same as f64 / object_px as f64;
        assert!(cover > 0.08, "{}: covers {cover}", oi.name);
        assert!(
            share > 0.97,
            "{}: {share} of its pixels in its hue",
            oi.name
        );
        assert_eq!(trial.object_image(&oi.epc), Some(im));
    }
}

#[test]
fn random_scenes_are_deterministic_with_tags_on_visible_objects() {
    for seed in 0..12 {
        let a = pantilt::random_scenario(seed, Spread::InView);
        let b = pantilt::random_scenario(seed, Spread::InView);
        assert_eq!(a.scene, b.scene);
        let tagged: Vec<&SceneObject> = a
            .scene
            .objects
            .iter()
            .filter(|o| o.role == ObjectRole::Tagged)
            .collect();
        assert_eq!(tagged.len(), 3, "seed {seed}");
        assert_eq!(a.scene.tags.len(), 3);
        // Distinct colours, one tag each, on the surface (a millimetre off).
        for t in &a.scene.tags {
            let o = tagged
                .iter()
                .find(|o| o.epc.as_deref() == Some(&t.epc))
                .unwrap();
            let p = Point3::from(t.position);
            assert!(
                o.contains(&p, 2e-3) && !o.contains(&p, 0.0),
                "seed {seed}: {}",
                o.name
            );
            assert!((Vector3::from(t.axis).norm() - 1.0).abs() < 1e-9);
        }
        for (i, x) in tagged.iter().enumerate() {
            for y in &tagged[i + 1..] {
                assert!(
                    !pantilt::similar_hue(x.colour, y.colour),
                    "seed {seed}: {} {:?} vs {} {:?}",
                    x.name,
                    x.colour,
                    y.name,
                    y.colour
                );
            }
        }
        // Clutter is of other colours than the tagged objects.
        for c in a
            .scene
            .objects
            .iter()
            .filter(|o| o.role == ObjectRole::Clutter)
        {
            assert!(
                tagged
                    .iter()
                    .all(|t| !pantilt::similar_hue(t.colour, c.colour))
            );
        }
    }
    for seed in 0..4 {
        let trial = pantilt::random_trial(seed, Spread::InView);
        for o in &trial.objects {
            assert!(
                o.pixels > 100,
                "seed {seed}: {} has {} px",
                o.name,
                o.pixels
            );
        }
    }
    // Wide scenes put some tagged objects outside the camera's view.
    let outside = (0..30)
        .flat_map(|seed| {
            let sc = pantilt::random_scenario(seed, Spread::Wide);
            sc.scene
                .tags
                .iter()
                .map(|t| t.position[1].atan2(t.position[0]).to_degrees().abs())
                .collect::<Vec<_>>()
        })
        .filter(|az| *az > 32.0)
        .count();
    assert!(outside > 5, "{outside}");
}

#[test]
fn scene_json_keeps_the_objects() {
    let sc = preset("pan-tilt-scene", 1).unwrap();
    let json = serde_json::to_value(&sc.scene).unwrap();
    let first = &json["objects"][0];
    assert_eq!(first["shape"], "cylinder");
    assert_eq!(first["role"], "tagged");
    assert_eq!(first["epc"], pantilt::catalogue_epc(0));
    assert!(first["radius_m"].as_f64().unwrap() > 0.0);
    // The albedo keeps its JSON key `color` (docs/FORMATS.md).
    assert_eq!(first["color"].as_array().map(Vec::len), Some(3), "{first}");
    assert!(first.get("colour").is_none());
    let back: Scene = serde_json::from_value(json).unwrap();
    assert_eq!(back, sc.scene);
    // Scenes of other presets (no objects) read back from files without
    // the key.
    let mut old = serde_json::to_value(&preset("retail-rack", 1).unwrap().scene).unwrap();
    old.as_object_mut().unwrap().remove("objects");
    let back: Scene = serde_json::from_value(old).unwrap();
    assert!(back.objects.is_empty());
}
