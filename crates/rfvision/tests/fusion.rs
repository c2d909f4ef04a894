//! The whole chain on the Fig. 6 situation: a tagged red square and a red
//! distractor on a grey wall. Colour alone is ambiguous (and picks the
//! distractor, which comes first); the RSSI image disambiguates.

#![allow(clippy::unwrap_used)]

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{DepthImage, Epc, RgbImage};
use tagtwin_rfvision::VisionError;
use tagtwin_rfvision::colour::{ColourBins, ColourModel, ColourSmoothing, ObjectPixels};
use tagtwin_rfvision::colour::{background_histogram, object_histogram};
use tagtwin_rfvision::fusion::{
    FusionInput, FusionModels, FusionOptions, RatioForm, RssiModel, RssiTrainOptions, Term, fuse,
};
use tagtwin_rfvision::register::{RegisterOptions, Registration, point_in_camera};
use tagtwin_rfvision::render::{MontageOptions, montage, montage_layout};
use tagtwin_rfvision::rssi_image::{RssiImageOptions, rssi_image};
use tagtwin_rfvision::synthetic::{
    Link, PixelRect, ScanPattern, SquareScene, SyntheticTag, rect_mask, scan_log,
    single_antenna_device, square_scene,
};

const ANTENNA: [f64; 3] = [0.0, 0.0, 1.0];

fn rect(x0: u32, y0: u32, w: u32, h: u32) -> PixelRect {
    PixelRect {
        x0,
        y0,
        x1: x0 + w,
        y1: y0 + h,
    }
}

/// The registered, normalized RSSI image of a tag at `tag` for `scene`.
fn registered(scene: &SquareScene, tag: [f64; 3]) -> Vec<f32> {
    let device = single_antenna_device(ANTENNA);
    let epc: Epc = "3034aa".parse().unwrap();
    let tags = [SyntheticTag {
        epc: epc.clone(),
        position_in_device: tag,
    }];
    let pattern = ScanPattern::raster_deg((-60.0, 60.0, 2.0), (-30.0, 30.0, 2.0));
    let log = scan_log(&device, &tags, &pattern, &Link::default());
    let img = rssi_image(&log, &device, &epc, &RssiImageOptions::default()).unwrap();
    Registration::new(
        &scene.camera,
        img.origin_in_device,
        &RegisterOptions::default(),
    )
    .unwrap()
    .registered_rssi(&img, Some(&scene.depth))
    .unwrap()
}

/// An RSSI model trained on small scenes with the object elsewhere.
fn trained_model() -> RssiModel {
    let places = [
        (rect(20, 30, 30, 30), rect(250, 150, 30, 30)),
        (rect(200, 40, 30, 30), rect(60, 160, 30, 30)),
        (rect(140, 150, 30, 30), rect(10, 10, 30, 30)),
        (rect(260, 100, 30, 30), rect(120, 60, 30, 30)),
        (rect(90, 100, 30, 30), rect(230, 20, 30, 30)),
        (rect(30, 180, 30, 30), rect(180, 180, 30, 30)),
    ];
    let data: Vec<(Vec<f32>, Vec<bool>)> = places
        .iter()
        .map(|(o, d)| {
            let s = square_scene(320, 240, ANTENNA, *o, *d);
            (registered(&s, s.tag_in_device), s.object_mask())
        })
        .collect();
    let examples: Vec<(&[f32], &[bool])> = data
        .iter()
        .map(|(r, m)| (r.as_slice(), m.as_slice()))
        .collect();
    RssiModel::train(&examples, &RssiTrainOptions::default()).unwrap()
}

fn colour_model(scene: &SquareScene) -> ColourModel {
    let bins = ColourBins::default();
    let obj = object_histogram(&scene.object_image, ObjectPixels::default(), bins).unwrap();
    let bg = background_histogram(&[&scene.rgb], bins).unwrap();
    ColourModel::new(&obj, &bg, &ColourSmoothing::default()).unwrap()
}

#[test]
fn rssi_disambiguates_the_red_distractor() {
    // The distractor is higher in the image, so it comes first in row-major
    // order: colour alone picks it.
    let object = rect(150, 230, 60, 60);
    let distractor = rect(430, 150, 60, 60);
    let scene = square_scene(640, 480, ANTENNA, object, distractor);
    let rssi = registered(&scene, scene.tag_in_device);
    let model = trained_model();
    // Learned: on-object pixels are bright in the RSSI image.
    assert!(model.ratio(0.97) > 2.0, "{}", model.ratio(0.97));
    assert!(model.ratio(0.6) < 0.5, "{}", model.ratio(0.6));
    let colour = colour_model(&scene);
    let world_from_device = Isometry3::from_parts(
        Translation3::new(10.0, 5.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5),
    );
    let input = FusionInput {
        rgb: &scene.rgb,
        depth: &scene.depth,
        registered_rssi: Some(&rssi),
        camera: &scene.camera,
        world_from_device: Some(&world_from_device),
    };
    let models = FusionModels {
        rssi: Some(&model),
        colour: Some(&colour),
    };

    // Colour alone: the two squares are indistinguishable.
    let c_only = FusionOptions {
        rssi: Term::Ignore,
        ..FusionOptions::default()
    };
    let f = fuse(&input, &models, &c_only).unwrap();
    let at = |r: &PixelRect| (r.y0 as usize + 10) * 640 + r.x0 as usize + 10;
    assert_eq!(f.colour[at(&object)], f.colour[at(&distractor)]);
    // About 1 / (share of red in the background image, 2.3 %).
    assert!(f.colour[at(&object)] > 20.0, "{}", f.colour[at(&object)]);
    assert!(f.colour[100 * 640 + 320] < 0.05); // the wall
    let [x, y] = f.selected.pixel;
    assert!(distractor.contains(x, y), "colour only picked {x},{y}");
    assert!(
        f.selected.margin_ln.unwrap().abs() < 1e-6,
        "ambiguous: {:?}",
        f.selected.margin_ln
    );

    // With the RSSI image: the tagged object.
    let f = fuse(&input, &models, &FusionOptions::default()).unwrap();
    let [x, y] = f.selected.pixel;
    assert!(object.contains(x, y), "fused picked {x},{y}");
    assert!(
        f.selected.margin_ln.unwrap() > 0.5,
        "{:?}",
        f.selected.margin_ln
    );
    assert!(f.rssi[at(&object)] > f.rssi[at(&distractor)]);
    // Back-projection: depth 2 m, the point in C, D and W agree.
    let s = &f.selected;
    assert_eq!(s.depth_m, 2.0);
    let p_c = point_in_camera(&scene.camera, f64::from(x), f64::from(y), 2.0);
    assert_eq!(s.point_in_camera, p_c);
    let p_d = scene.camera.device_from_camera * Point3::from(p_c);
    assert!((Point3::from(s.point_in_device) - p_d).norm() < 1e-12);
    let p_w = world_from_device * p_d;
    assert!((Point3::from(s.point_in_world.unwrap()) - p_w).norm() < 1e-12);
    // On the object's face: within its half-diagonal of the tag.
    let half_diag = 30.0 * 2f64.sqrt() / scene.camera.fx * 2.0;
    assert!((p_d - Point3::from(scene.tag_in_device)).norm() <= half_diag + 1e-9);
    // Depth mask: the fused image is 0 where depth is missing.
    assert!(f.depth_valid.iter().all(|v| *v));

    // The paper's eq. 4 form picks the object too.
    let paper = FusionOptions {
        ratio: RatioForm::PaperEq4,
        ..FusionOptions::default()
    };
    let f2 = fuse(&input, &models, &paper).unwrap();
    let [x, y] = f2.selected.pixel;
    assert!(object.contains(x, y));

    // The montage: 3 x 2 panels, or 4 x 2 with the object's image.
    let opts = MontageOptions::default();
    let m = montage(&scene.rgb, &f, None, &opts);
    assert_eq!(montage_layout(false), (3, 2));
    assert_eq!((m.width, m.height), (3 * 640 + 4 * 6, 2 * 480 + 3 * 6));
    let m = montage(&scene.rgb, &f, Some(&scene.object_image), &opts);
    assert_eq!((m.width, m.height), (4 * 640 + 5 * 6, 2 * 480 + 3 * 6));
    // The first panel starts after the gap; the gap keeps the background.
    assert_eq!(m.get(0, 0), Some(opts.background));
}

#[test]
fn the_depth_mask_excludes_pixels_without_depth() {
    let object = rect(150, 230, 60, 60);
    let distractor = rect(430, 150, 60, 60);
    let mut scene = square_scene(640, 480, ANTENNA, object, distractor);
    // Remove the depth of the distractor: colour alone must now pick the object.
    let mask = rect_mask(&distractor, 640, 480);
    for (d, m) in scene.depth.data.iter_mut().zip(&mask) {
        if *m {
            *d = 0;
        }
    }
    let colour = colour_model(&scene);
    let input = FusionInput {
        rgb: &scene.rgb,
        depth: &scene.depth,
        registered_rssi: None,
        camera: &scene.camera,
        world_from_device: None,
    };
    let models = FusionModels {
        rssi: None,
        colour: Some(&colour),
    };
    let opts = FusionOptions {
        rssi: Term::Ignore,
        ..FusionOptions::default()
    };
    let f = fuse(&input, &models, &opts).unwrap();
    let [x, y] = f.selected.pixel;
    assert!(object.contains(x, y));
    assert!(f.selected.point_in_world.is_none());
    let k = (distractor.y0 as usize + 5) * 640 + distractor.x0 as usize + 5;
    assert_eq!(f.fused[k], 0.0);
    assert!(!f.depth_valid[k]);
}

#[test]
fn bad_inputs_are_clear_errors() {
    let scene = square_scene(64, 48, ANTENNA, rect(5, 5, 8, 8), rect(40, 20, 8, 8));
    let colour = colour_model(&scene);
    let models = FusionModels {
        rssi: None,
        colour: Some(&colour),
    };
    let no_rssi = FusionOptions {
        rssi: Term::Ignore,
        ..FusionOptions::default()
    };
    let base = FusionInput {
        rgb: &scene.rgb,
        depth: &scene.depth,
        registered_rssi: None,
        camera: &scene.camera,
        world_from_device: None,
    };
    // The RSSI term without a registered image.
    assert!(matches!(
        fuse(&base, &models, &FusionOptions::default()),
        Err(VisionError::MissingTerm(_))
    ));
    // Images of different sizes.
    let small = RgbImage::new(32, 24, [0, 0, 0]);
    let err = fuse(
        &FusionInput {
            rgb: &small,
            ..base
        },
        &models,
        &no_rssi,
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            VisionError::SizeMismatch {
                what: "colour image",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("32x24"));
    // No valid depth.
    let empty = DepthImage::empty(64, 48);
    assert_eq!(
        fuse(
            &FusionInput {
                depth: &empty,
                ..base
            },
            &models,
            &no_rssi
        )
        .unwrap_err(),
        VisionError::NoValidDepth
    );
    // A registered RSSI image of the wrong length.
    let short = vec![0.5f32; 10];
    let lin = RssiModel::linear_prior(10);
    let m2 = FusionModels {
        rssi: Some(&lin),
        colour: Some(&colour),
    };
    assert!(matches!(
        fuse(
            &FusionInput {
                registered_rssi: Some(&short),
                ..base
            },
            &m2,
            &FusionOptions::default()
        ),
        Err(VisionError::BadOption(_))
    ));
}
