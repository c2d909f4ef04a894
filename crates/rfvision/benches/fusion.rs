//! Timing of the RF-vision chain on a 640x480 camera: RSSI image of one
//! tag from a 61 x 31 pan/tilt raster, its registration into the camera
//! (with depth), and the fusion (colour, RSSI, depth mask, argmax and
//! runner-up). `cargo bench -p tagtwin-rfvision --bench fusion`.
//!
//! Measured on the 2-core development machine (shared, load about 2.5),
//! median of 20 samples: rssi_image 2.2 ms, Registration::new 1.3 ms,
//! registered_rssi 23 ms, background histogram 5.0 ms, fuse 19 ms.

#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tagtwin_core::Epc;
use tagtwin_rfvision::colour::{
    ColourBins, ColourModel, ColourSmoothing, ObjectPixels, background_histogram, object_histogram,
};
use tagtwin_rfvision::fusion::{FusionInput, FusionModels, FusionOptions, RssiModel, fuse};
use tagtwin_rfvision::register::{RegisterOptions, Registration};
use tagtwin_rfvision::rssi_image::{RssiImageOptions, rssi_image};
use tagtwin_rfvision::synthetic::{
    Link, PixelRect, ScanPattern, SyntheticTag, scan_log, single_antenna_device, square_scene,
};

fn bench(c: &mut Criterion) {
    let antenna = [0.0, 0.0, 1.0];
    let rect = |x0, y0| PixelRect {
        x0,
        y0,
        x1: x0 + 60,
        y1: y0 + 60,
    };
    let scene = square_scene(640, 480, antenna, rect(150, 230), rect(430, 150));
    let device = single_antenna_device(antenna);
    let epc: Epc = "3034aa".parse().unwrap();
    let tags = [SyntheticTag {
        epc: epc.clone(),
        position_in_device: scene.tag_in_device,
    }];
    let pattern = ScanPattern::raster_deg((-60.0, 60.0, 2.0), (-30.0, 30.0, 2.0));
    let log = scan_log(&device, &tags, &pattern, &Link::default());
    let opts = RssiImageOptions::default();

    c.bench_function("rssi_image 61x31 poses -> 121x61 cells", |b| {
        b.iter(|| rssi_image(black_box(&log), &device, &epc, &opts).unwrap())
    });
    let img = rssi_image(&log, &device, &epc, &opts).unwrap();
    c.bench_function("registration 640x480 (precompute rays)", |b| {
        b.iter(|| {
            Registration::new(
                black_box(&scene.camera),
                img.origin_in_device,
                &RegisterOptions::default(),
            )
            .unwrap()
        })
    });
    let reg = Registration::new(
        &scene.camera,
        img.origin_in_device,
        &RegisterOptions::default(),
    )
    .unwrap();
    c.bench_function("registered_rssi 640x480 with depth", |b| {
        b.iter(|| {
            reg.registered_rssi(black_box(&img), Some(&scene.depth))
                .unwrap()
        })
    });
    let rssi = reg.registered_rssi(&img, Some(&scene.depth)).unwrap();
    let bins = ColourBins::default();
    let obj = object_histogram(&scene.object_image, ObjectPixels::default(), bins).unwrap();
    let bg = background_histogram(&[&scene.rgb], bins).unwrap();
    c.bench_function("background histogram 640x480", |b| {
        b.iter(|| background_histogram(&[black_box(&scene.rgb)], bins).unwrap())
    });
    let colour = ColourModel::new(&obj, &bg, &ColourSmoothing::default()).unwrap();
    let model = RssiModel::linear_prior(16);
    let input = FusionInput {
        rgb: &scene.rgb,
        depth: &scene.depth,
        registered_rssi: Some(&rssi),
        camera: &scene.camera,
        world_from_device: None,
    };
    let models = FusionModels {
        rssi: Some(&model),
        colour: Some(&colour),
    };
    c.bench_function("fuse 640x480", |b| {
        b.iter(|| fuse(black_box(&input), &models, &FusionOptions::default()).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
