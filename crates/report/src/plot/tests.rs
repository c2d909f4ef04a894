//! Tests of the plots: files written, validation, the embedded font.

use super::error_cdf::ErrorCdf;
use super::heatmap::{Heatmap, viridis};
use super::position_stages::PositionStages;
use super::read_rate::ReadRatePlot;
use super::trajectories::{TrajectoryPlot, equal_aspect};
use super::*;
use crate::eval::evaluate;
use crate::inspect::inspect;
use nalgebra::{Isometry3, Vector3};
use tagtwin_core::{Epc, Read, ReadLog, TagEstimate, TagId, Trajectory, TruthTag};

fn sample_eval() -> Evaluation {
    let mut truth = Vec::new();
    let mut ests = Vec::new();
    for i in 0..20u8 {
        let epc = Epc::from_bytes(&[i]);
        truth.push(TruthTag::new(epc.clone(), Vector3::zeros()));
        for (m, scale) in [("phase", 0.05), ("rssi", 0.4)] {
            let e = scale * (1.0 + i as f64);
            ests.push(TagEstimate {
                epc: epc.clone(),
                position: Some(Vector3::new(e * 0.6, 0.0, e * 0.8)),
                sigma: None,
                n_reads: 5,
                method: m.into(),
                flags: Vec::new(),
            });
        }
    }
    evaluate(&truth, &ests)
}

fn sample_inspection() -> Inspection {
    let mut log = ReadLog::new();
    let e: Epc = "ab".parse().unwrap();
    for i in 0..500 {
        let t = (i as f64 * 0.037).powf(1.2);
        log.push(&e, Read::new(t, TagId(0)));
    }
    // Poses every 0.5 s with a gap from 12 to 18 s.
    let ts: Vec<f64> = (0..80)
        .map(|i| i as f64 * 0.5)
        .filter(|t| *t <= 12.0 || *t >= 18.0)
        .collect();
    let poses = ts.iter().map(|_| Isometry3::identity()).collect();
    let traj = Trajectory::new(ts, poses).unwrap();
    inspect(&log, Some(&traj), None, None)
}

/// Render `fig` into an RGB buffer; returns (non-white, dark) pixel counts.
fn pixel_counts(fig: &impl Figure) -> (usize, usize) {
    ensure_font().unwrap();
    let mut buf = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
        fig.draw(&root).unwrap();
        root.present().unwrap();
    }
    let px = buf.chunks_exact(3);
    let non_white = px.clone().filter(|p| p.iter().any(|c| *c < 250)).count();
    let dark = px.filter(|p| p.iter().all(|c| *c < 80)).count();
    (non_white, dark)
}

fn check_files(files: &[PathBuf], title: &str) {
    assert_eq!(files.len(), 2);
    let png = std::fs::read(&files[0]).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(png.len() > 10_000, "PNG only {} bytes", png.len());
    assert_eq!(files[1].extension().unwrap(), "svg");
    let svg = std::fs::read_to_string(&files[1]).unwrap();
    assert!(svg.contains("<svg"));
    assert!(svg.contains(title), "title '{title}' not in the SVG");
    // No temporary files are left behind.
    let dir = files[0].parent().unwrap();
    let left: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp."))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn text_renders_with_the_embedded_font() {
    ensure_font().unwrap();
    let (w, h) = (200u32, 60u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.draw_text("Hello 123", &(FONT, 30).into_font().color(&BLACK), (10, 10))
            .unwrap();
        root.present().unwrap();
    }
    let dark = buf
        .chunks_exact(3)
        .filter(|p| p.iter().all(|c| *c < 80))
        .count();
    // Nine glyphs at 30 px cover a few hundred pixels; nothing else is drawn.
    assert!(dark > 200, "only {dark} dark pixels: text did not render");
}

#[test]
fn error_cdf_files() {
    let dir = tempfile::tempdir().unwrap();
    let ev = sample_eval();
    let files = plot_error_cdf(&ev, &dir.path().join("cdf.png")).unwrap();
    check_files(&files, "Localization error CDF");
    let svg = std::fs::read_to_string(&files[1]).unwrap();
    assert!(svg.contains("phase 3D") && svg.contains("rssi 2D") && svg.contains("error (m)"));
    let (non_white, dark) = pixel_counts(&ErrorCdf { eval: &ev });
    assert!(non_white > 20_000, "{non_white} non-white pixels");
    assert!(dark > 2_000, "{dark} dark pixels");
}

#[test]
fn error_cdf_needs_data() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cdf.png");
    let err = plot_error_cdf(&evaluate(&[], &[]), &path).unwrap_err();
    assert!(matches!(err, PlotError::NoData { .. }));
    assert!(err.to_string().contains("cdf.png"));
    assert!(!path.exists());
}

#[test]
fn read_rate_files() {
    let dir = tempfile::tempdir().unwrap();
    let insp = sample_inspection();
    let files = plot_read_rate(&insp, &dir.path().join("rate.png")).unwrap();
    check_files(&files, "Read rate");
    let svg = std::fs::read_to_string(&files[1]).unwrap();
    assert!(svg.contains("trajectory gap"));
    let (non_white, dark) = pixel_counts(&ReadRatePlot { insp: &insp });
    assert!(non_white > 20_000, "{non_white} non-white pixels");
    assert!(dark > 2_000, "{dark} dark pixels");
}

#[test]
fn heatmap_files_and_validation() {
    let dir = tempfile::tempdir().unwrap();
    let (nx, ny) = (40, 25);
    let mut values: Vec<f64> = (0..nx * ny)
        .map(|k| {
            let (x, y) = ((k % nx) as f64 / nx as f64, (k / nx) as f64 / ny as f64);
            (-((x - 0.5).powi(2) + (y - 0.4).powi(2)) * 8.0).exp()
        })
        .collect();
    values[0] = f64::NAN;
    let extent = Extent {
        x_min: -2.0,
        x_max: 2.0,
        y_min: 0.0,
        y_max: 2.5,
    };
    let labels = HeatmapLabels {
        x: "x (m)",
        y: "y (m)",
        value: "read probability",
    };
    let path = dir.path().join("heat.png");
    let files = plot_heatmap(
        &values,
        nx,
        ny,
        extent,
        "Read probability at z = 1 m",
        labels,
        &path,
    )
    .unwrap();
    check_files(&files, "Read probability at z = 1 m");
    let fig = Heatmap {
        values: &values,
        nx,
        ny,
        extent,
        title: "t",
        labels,
        v_min: 0.0,
        v_max: 1.0,
    };
    let (non_white, dark) = pixel_counts(&fig);
    assert!(non_white > 300_000, "{non_white} non-white pixels");
    assert!(dark > 1_000, "{dark} dark pixels");
    assert!(viridis(0.0) == RGBColor(68, 1, 84) && viridis(1.0) == RGBColor(253, 231, 37));

    let bad = dir.path().join("bad.png");
    let err = plot_heatmap(&values[1..], nx, ny, extent, "t", labels, &bad).unwrap_err();
    assert!(matches!(err, PlotError::InvalidInput { .. }) && err.to_string().contains("bad.png"));
    let flat = Extent {
        x_max: -2.0,
        ..extent
    };
    assert!(plot_heatmap(&values, nx, ny, flat, "t", labels, &bad).is_err());
    let err = plot_heatmap(&[f64::NAN; 4], 2, 2, extent, "t", labels, &bad).unwrap_err();
    assert!(matches!(err, PlotError::NoData { .. }));
    assert!(!bad.exists());
}

#[test]
fn failed_write_names_the_file_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no_such_dir").join("cdf.png");
    let err = plot_error_cdf(&sample_eval(), &path).unwrap_err();
    assert!(matches!(err, PlotError::Io { .. }));
    assert!(err.to_string().contains("cdf.png"), "{err}");
    let err = plot_error_cdf(&sample_eval(), &dir.path().join("x.svg")).unwrap_err();
    assert!(matches!(err, PlotError::InvalidInput { .. }));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn trajectory_plot_files() {
    use crate::traj::{TrajEvalConfig, evaluate_trajectories};
    use nalgebra::UnitQuaternion;
    let times: Vec<f64> = (0..200).map(|k| 10.0 + k as f64 * 0.05).collect();
    let pose = |k: usize, wobble: f64| {
        let s = k as f64 * 0.03;
        Isometry3::from_parts(
            Vector3::new(s.cos(), 0.5 * s.sin() + wobble * (7.0 * s).sin(), 0.1 * s).into(),
            UnitQuaternion::from_euler_angles(0.0, 0.0, s),
        )
    };
    let gt = Trajectory::new(times.clone(), (0..200).map(|k| pose(k, 0.0)).collect()).unwrap();
    let est = Trajectory::new(times, (0..200).map(|k| pose(k, 0.02)).collect()).unwrap();
    let cfg = TrajEvalConfig {
        align: crate::traj::AlignMode::Se3,
        ..TrajEvalConfig::default()
    };
    let ev = evaluate_trajectories(&gt, &est, &cfg).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let files = plot_trajectories(&ev, &dir.path().join("traj.png")).unwrap();
    check_files(&files, "Trajectories");
    let svg = std::fs::read_to_string(&files[1]).unwrap();
    assert!(svg.contains("reference") && svg.contains("APE, translation (m)"));
    assert!(svg.contains("SE(3) aligned"));
    let (non_white, dark) = pixel_counts(&TrajectoryPlot { ev: &ev });
    assert!(non_white > 20_000, "{non_white} non-white pixels");
    assert!(dark > 2_000, "{dark} dark pixels");
    let ((x0, x1), (y0, y1)) = equal_aspect(&[0.0, 2.0], &[0.0, 1.0], 400, 400);
    assert!(((x1 - x0) - (y1 - y0)).abs() < 1e-12 && x0 < 0.0 && x1 > 2.0);
}

#[test]
fn position_stages_plot_files() {
    let dir = tempfile::tempdir().unwrap();
    let line = |name: &str, off: f64, dots: bool| PositionSeries {
        name: name.into(),
        points: (0..200)
            .map(|i| {
                let t = f64::from(i) * 0.05;
                (t, Vector3::new(t.sin() + off, t.cos(), 0.1 * t))
            })
            .collect(),
        dots,
    };
    let series = [line("raw", 0.05, true), line("smoothed", 0.0, false)];
    let files =
        plot_position_stages("Tracking stages", &series, &dir.path().join("stages.png")).unwrap();
    check_files(&files, "Tracking stages");
    let svg = std::fs::read_to_string(&files[1]).unwrap();
    assert!(svg.contains("smoothed") && svg.contains("time (s)"));
    let (non_white, dark) = pixel_counts(&PositionStages {
        title: "Tracking stages",
        series: &series,
    });
    assert!(non_white > 20_000, "{non_white} non-white pixels");
    assert!(dark > 1_000, "{dark} dark pixels");
    let empty = [PositionSeries {
        name: "none".into(),
        points: Vec::new(),
        dots: false,
    }];
    assert!(plot_position_stages("x", &empty, &dir.path().join("e.png")).is_err());
}
