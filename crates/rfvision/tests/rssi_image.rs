//! RSSI images from synthetic pan/tilt scans.

#![allow(clippy::unwrap_used)]

use nalgebra::Point3;
use tagtwin_core::{Antenna, Device, Epc, Read, ReadLog, TagId};
use tagtwin_rfvision::angles::{bearing_of, direction_of};
use tagtwin_rfvision::rssi_image::{Coverage, NoRead, RssiImageOptions, rssi_image, rssi_images};
use tagtwin_rfvision::synthetic::{Link, ScanPattern, SyntheticTag, pan_tilt_antenna, scan_log};
use tagtwin_rfvision::{VisionError, render_rssi_image};

fn epc(s: &str) -> Epc {
    s.parse().unwrap()
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// A tag 3 m away at (25, -8) degrees from an antenna: the smoothed
/// image peaks at that bearing within one grid step.
#[test]
fn peak_lands_on_the_tag_bearing() {
    let origin = [0.0, 0.0, 1.0];
    let device = Device {
        antennas: vec![pan_tilt_antenna(1, origin, 0.0)],
        ..Device::default()
    };
    let (az, el) = (deg(25.0), deg(-8.0));
    let p = Point3::from(origin) + direction_of(az, el) * 3.0;
    let tags = [
        SyntheticTag {
            epc: epc("aa01"),
            position_in_device: [p.x, p.y, p.z],
        },
        // A second tag far to the right, so the scan covers more than one tag.
        SyntheticTag {
            epc: epc("aa02"),
            position_in_device: [2.0, -2.0, 0.8],
        },
    ];
    let pattern = ScanPattern::raster_deg((-70.0, 70.0, 2.0), (-30.0, 30.0, 2.0));
    let log = scan_log(&device, &tags, &pattern, &Link::default());
    let set = rssi_images(&log, &device, &RssiImageOptions::default()).unwrap();
    assert_eq!(set.images.len(), 2);
    // Grid: the scanned range at 1 degree.
    assert_eq!((set.grid.n_az, set.grid.n_el), (141, 61));
    let img = set.get(&epc("aa01")).unwrap();
    let (paz, pel, _) = img.peak().unwrap();
    assert!((paz - az).abs() <= deg(1.0), "peak az {}", paz.to_degrees());
    assert!((pel - el).abs() <= deg(1.0), "peak el {}", pel.to_degrees());
    // Normalized to [0, 1] with the peak at 1; sampling at the tag is near 1.
    let max = img.normalized.iter().copied().fold(f64::MIN, f64::max);
    assert!((max - 1.0).abs() < 1e-12);
    assert!(img.sample(az, el).unwrap() > 0.99);
    assert!(!img.flat);
    // Cells on the 1-degree grid between the 2-degree poses are not
    // scanned: they have no count but a smoothed value.
    let k = img.grid.cell(deg(1.0), deg(1.0)).unwrap();
    assert_eq!(img.counts[k], 0);
    assert!(!set.scanned[k] && img.input_dbm[k].is_nan() && img.smoothed_dbm[k].is_finite());
    // The heatmap: 4 px per cell.
    let pic = render_rssi_image(img, 4);
    assert_eq!((pic.width, pic.height), (141 * 4, 61 * 4));
}

/// Two antennas with different rest poses (+x and +y) and origins: each
/// image peaks at the tag's bearing as seen from its own antenna, in the
/// common frame `D` (the second antenna's pan is 90 degrees off).
#[test]
fn antennas_with_different_rest_poses_share_the_bearing_frame() {
    let (o1, o2) = ([0.0, -0.15, 1.0], [0.0, 0.15, 1.0]);
    let device = Device {
        antennas: vec![
            pan_tilt_antenna(1, o1, 0.0),
            pan_tilt_antenna(2, o2, deg(90.0)),
        ],
        ..Device::default()
    };
    let tag = Point3::new(2.0, 1.7, 1.2);
    let tags = [SyntheticTag {
        epc: epc("bb01"),
        position_in_device: [tag.x, tag.y, tag.z],
    }];
    let pattern = ScanPattern::raster_deg((-80.0, 80.0, 2.0), (-20.0, 20.0, 2.0));
    let log = scan_log(&device, &tags, &pattern, &Link::default());
    for (port, origin) in [(1, o1), (2, o2)] {
        let opts = RssiImageOptions {
            ports: Some(vec![port]),
            ..RssiImageOptions::default()
        };
        let img = rssi_image(&log, &device, &epc("bb01"), &opts).unwrap();
        let (eaz, eel) = bearing_of(&(tag - Point3::from(origin))).unwrap();
        let (paz, pel, _) = img.peak().unwrap();
        assert!(
            (paz - eaz).abs() <= deg(1.0),
            "port {port}: {} vs {}",
            paz.to_degrees(),
            eaz.to_degrees()
        );
        // With `R_DA = Rz(pan) Ry(-tilt) R0` the tilt axis is y of `D`: it
        // tilts the +x antenna but rolls the +y one about its boresight, so
        // port 2's image has a single elevation row.
        if port == 1 {
            assert!(
                (pel - eel).abs() <= deg(1.0),
                "el {} vs {}",
                pel.to_degrees(),
                eel.to_degrees()
            );
        } else {
            assert_eq!(img.grid.n_el, 1);
        }
        for (a, b) in img.origin_in_device.iter().zip(origin) {
            assert!((a - b).abs() < 1e-12);
        }
    }
    // The grid is the scanned range of the reads: port 2's pans -80..80
    // cover azimuths 10..170; both ports together span the union.
    let grid_of = |ports: Option<Vec<u32>>| {
        let opts = RssiImageOptions {
            ports,
            ..RssiImageOptions::default()
        };
        rssi_image(&log, &device, &epc("bb01"), &opts).unwrap().grid
    };
    let (g1, g2, both) = (
        grid_of(Some(vec![1])),
        grid_of(Some(vec![2])),
        grid_of(None),
    );
    let end = |g: &tagtwin_rfvision::BearingGrid| g.az_rad(g.n_az - 1);
    assert!(g2.az_min_rad >= deg(10.0) - 1e-9 && end(&g2) <= deg(170.0) + 1e-9);
    assert!(g1.az_min_rad >= deg(-80.0) - 1e-9 && end(&g1) <= deg(80.0) + 1e-9);
    assert!((both.az_min_rad - g1.az_min_rad.min(g2.az_min_rad)).abs() < 1e-9);
    assert!((end(&both) - end(&g1).max(end(&g2))).abs() < 1e-9);
}

/// A tag read at the same RSSI at every scanned pose, with a block of the
/// scan not scanned: the smoothed image stays exactly flat (normalized
/// convolution), is flagged flat and normalizes to 0.
#[test]
fn missing_cells_keep_a_flat_image_flat() {
    let device = Device {
        antennas: vec![pan_tilt_antenna(1, [0.0; 3], 0.0)],
        ..Device::default()
    };
    let mut log = ReadLog::new();
    let e = epc("cc01");
    for pan in -40..=40 {
        for tilt in -10..=10 {
            if (-20..=5).contains(&pan) && (-3..=6).contains(&tilt) {
                continue; // not scanned
            }
            let mut r = Read::new(0.0, TagId(0));
            r.pan_rad = Some(deg(pan as f64));
            r.tilt_rad = Some(deg(tilt as f64));
            r.rssi_dbm = Some(-61.5);
            log.push(&e, r);
        }
    }
    // The hole is not scanned (coverage from the reads' cells).
    let opts = RssiImageOptions {
        coverage: Coverage::FromReads,
        ..RssiImageOptions::default()
    };
    let img = rssi_image(&log, &device, &e, &opts).unwrap();
    assert!(img.flat);
    for (s, n) in img.smoothed_dbm.iter().zip(&img.normalized) {
        assert!((s + 61.5).abs() < 1e-9, "{s}");
        assert_eq!(*n, 0.0);
    }
    let hole = img.grid.cell(deg(-10.0), 0.0).unwrap();
    assert!(img.input_dbm[hole].is_nan() && img.counts[hole] == 0);
    // As a raster (the default) the hole's poses were visited and the tag
    // not heard there: the floor, and the image is no longer flat.
    let img = rssi_image(&log, &device, &e, &RssiImageOptions::default()).unwrap();
    assert_eq!(img.input_dbm[hole], -61.5 - 3.0);
    assert!(!img.flat);
}

/// Scanned cells where the tag was not heard: the floor by default (3 dB
/// below the weakest read of the scan), unknown on request; and the floor
/// makes the image fall off away from the tag.
#[test]
fn not_heard_cells_take_the_floor_or_stay_unknown() {
    let device = Device {
        antennas: vec![pan_tilt_antenna(1, [0.0; 3], 0.0)],
        ..Device::default()
    };
    let mut log = ReadLog::new();
    let (a, b) = (epc("dd01"), epc("dd02"));
    for pan in -30i32..=30 {
        let p = deg(pan as f64);
        let mut r = Read::new(0.0, TagId(0));
        r.pan_rad = Some(p);
        r.rssi_dbm = Some(-70.0);
        log.push(&b, r.clone()); // heard everywhere
        if pan.abs() <= 5 {
            r.rssi_dbm = Some(-50.0 - pan.abs() as f64);
            log.push(&a, r);
        }
    }
    let set = rssi_images(&log, &device, &RssiImageOptions::default()).unwrap();
    assert_eq!(set.floor_dbm, Some(-73.0));
    let img = set.get(&a).unwrap();
    assert_eq!(img.grid.n_el, 1);
    let far = img.grid.cell(deg(20.0), 0.0).unwrap();
    assert_eq!(img.input_dbm[far], -73.0);
    // The floor pulls the image down away from the tag: 0 at the scan's
    // end, rising towards the tag.
    let edge = img.grid.cell(deg(30.0), 0.0).unwrap();
    let near = img.grid.cell(deg(10.0), 0.0).unwrap();
    assert_eq!(img.normalized[edge], 0.0);
    assert!(img.normalized[far] < 0.2, "{}", img.normalized[far]);
    assert!(img.normalized[far] < img.normalized[near]);
    let (paz, _, _) = img.peak().unwrap();
    assert!(paz.abs() < 1e-9);
    // A one-row image ignores elevation when sampled.
    assert!(img.sample(0.0, deg(12.0)).unwrap() > 0.99);

    let opts = RssiImageOptions {
        no_read: NoRead::Unknown,
        ..RssiImageOptions::default()
    };
    let img = rssi_image(&log, &device, &a, &opts).unwrap();
    assert!(img.input_dbm[far].is_nan());
    let opts = RssiImageOptions {
        no_read: NoRead::FloorDbm(-84.0),
        coverage: Coverage::AllCells,
        ..RssiImageOptions::default()
    };
    let img = rssi_image(&log, &device, &a, &opts).unwrap();
    assert_eq!(img.input_dbm[far], -84.0);
}

#[test]
fn bad_scans_are_clear_errors() {
    let device = Device {
        antennas: vec![pan_tilt_antenna(1, [0.0; 3], 0.0)],
        ..Device::default()
    };
    let mut log = ReadLog::new();
    let mut r = Read::new(0.0, TagId(0));
    r.rssi_dbm = Some(-60.0);
    log.push(&epc("ee01"), r);
    let opts = RssiImageOptions::default();
    assert_eq!(
        rssi_images(&log, &device, &opts).unwrap_err(),
        VisionError::NoPanTilt
    );
    assert!(matches!(
        rssi_image(&log, &device, &epc("ffff"), &opts),
        Err(VisionError::EpcNotInScan(_))
    ));
    let opts = RssiImageOptions {
        ports: Some(vec![3]),
        ..RssiImageOptions::default()
    };
    assert_eq!(
        rssi_images(&log, &device, &opts).unwrap_err(),
        VisionError::UnknownPort(3)
    );
    let opts = RssiImageOptions {
        step_rad: 0.0,
        ..RssiImageOptions::default()
    };
    assert!(matches!(
        rssi_images(&log, &device, &opts),
        Err(VisionError::BadOption(_))
    ));
    // An antenna whose boresight is the pan axis: every read skipped.
    let up = Device {
        antennas: vec![Antenna::default()],
        ..Device::default()
    };
    let mut log = ReadLog::new();
    let mut r = Read::new(0.0, TagId(0));
    r.pan_rad = Some(0.1);
    r.rssi_dbm = Some(-60.0);
    log.push(&epc("ee01"), r);
    let err = rssi_images(&log, &up, &RssiImageOptions::default()).unwrap_err();
    assert!(matches!(err, VisionError::NoUsableReads(_)), "{err}");
}
