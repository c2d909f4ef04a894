//! Golden hashes of the three ray-cast outputs for fixed seeds: the marker
//! camera images of `shelf-markers`, its depth map (cloud), and the RGB-D
//! images of `pan-tilt-scene`. Any change to the ray caster, the culling
//! or the shading that moves a single byte changes a hash; a change meant
//! to move them updates the table with the new values printed here.
#![allow(clippy::unwrap_used, missing_docs)]

use tagtwin_sim::camera_images::{FrameRenderConfig, ImageRenderer};
use tagtwin_sim::mapping::{self, MapConfig};
use tagtwin_sim::{preset, render};

/// FNV-1a, 64 bits.
fn fnv(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[test]
fn ray_cast_outputs_match_their_golden_hashes() {
    let mut got = Vec::new();
    let sc = preset("shelf-markers", 1).unwrap();
    let r = ImageRenderer::new(&sc, &FrameRenderConfig::default(), 3).unwrap();
    for (k, t) in [(0usize, 6.0), (7, 24.8)] {
        let img = r.render(k, t, |t| Some(sc.motion.pose(t))).unwrap();
        got.push(("shelf-markers image", fnv(img.data.iter().copied())));
    }
    let cfg = MapConfig {
        columns: 80,
        rows: 60,
        ..MapConfig::default()
    };
    let (cloud, stats) =
        mapping::build_map(&sc.scene, &sc.motion, sc.camera.as_ref(), 30.0, &cfg, 3);
    got.push(("shelf-markers map hits", stats.hits));
    got.push((
        "shelf-markers map cloud",
        fnv(cloud
            .points
            .iter()
            .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
            .chain(cloud.colours.iter().flatten().flatten().copied())),
    ));
    let sc = preset("pan-tilt-scene", 1).unwrap();
    let cam = sc.camera.as_ref().unwrap();
    let im = render::camera_images(
        &sc.scene,
        cam,
        &sc.motion.pose(1.0),
        1.0,
        &sc.config.images,
        3,
    );
    got.push(("pan-tilt rgb", fnv(im.rgb.data.iter().copied())));
    got.push((
        "pan-tilt depth",
        fnv(im.depth.data.iter().flat_map(|d| d.to_le_bytes())),
    ));
    got.push((
        "pan-tilt labels",
        fnv(im.labels.iter().flat_map(|d| d.to_le_bytes())),
    ));
    got.push((
        "pan-tilt object images",
        fnv(im
            .object_images
            .iter()
            .flat_map(|o| o.image.data.iter().copied())),
    ));
    for (name, h) in &got {
        println!("{name}: {h:#018x}");
    }
    assert_eq!(got.iter().map(|(_, h)| *h).collect::<Vec<_>>(), GOLDEN);
}

/// The hashes before the three ray casters became one (`raycast`), at the
/// commit before it.
const GOLDEN: [u64; 8] = [
    0x61d7_7698_51a0_7e58,
    0xa4e7_4b9d_be4b_4097,
    90_708,
    0x680f_6ee9_46a8_8357,
    0x2c79_5a5e_6fc1_d7dd,
    0x01b4_192f_d532_6625,
    0xea8b_5826_7f6d_5c6b,
    0xf6e4_7084_7151_3906,
];
