//! The trajectories of a [`TrajEvaluation`]: top view and APE over time.

use super::*;

/// Ranges around `xs` x `ys` with the same metres per pixel on both axes
/// for a plotting area of `px` x `py` pixels, with a 5 % margin.
pub(super) fn equal_aspect(xs: &[f64], ys: &[f64], px: u32, py: u32) -> ((f64, f64), (f64, f64)) {
    let span = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let ((x0, x1), (y0, y1)) = (span(xs), span(ys));
    let (px, py) = (f64::from(px.max(1)), f64::from(py.max(1)));
    let per_px = ((x1 - x0) / px).max((y1 - y0) / py).max(1e-6) * 1.1;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    (
        (cx - 0.5 * per_px * px, cx + 0.5 * per_px * px),
        (cy - 0.5 * per_px * py, cy + 0.5 * per_px * py),
    )
}

pub(super) struct TrajectoryPlot<'a> {
    pub(super) ev: &'a TrajEvaluation,
}

impl Figure for TrajectoryPlot<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let ev = self.ev;
        let aligned = match ev.alignment.as_ref().map(|a| a.mode) {
            None | Some(AlignMode::None) => "not aligned".to_string(),
            Some(m) => format!("{m} aligned"),
        };
        let (title_area, body) = root.split_vertically(50);
        title_area.titled(
            &format!(
                "Trajectories ({} pairs, estimate {aligned}): APE rmse {:.4} m",
                ev.association.n_pairs, ev.ape_translation_m.rmse
            ),
            (FONT, 26),
        )?;
        let (left, right) = body.split_horizontally(560);
        let (margin, x_lab, y_lab) = (16u32, 56u32, 72u32);

        // Top view, x-y of the world, equal scale on both axes.
        let xs: Vec<f64> = ev
            .reference
            .iter()
            .chain(&ev.estimate)
            .map(|p| p.translation.x)
            .collect();
        let ys: Vec<f64> = ev
            .reference
            .iter()
            .chain(&ev.estimate)
            .map(|p| p.translation.y)
            .collect();
        let (w, h) = left.dim_in_pixel();
        let ((x0, x1), (y0, y1)) = equal_aspect(
            &xs,
            &ys,
            w.saturating_sub(y_lab + 2 * margin),
            h.saturating_sub(x_lab + 2 * margin),
        );
        let mut top = ChartBuilder::on(&left)
            .margin(margin)
            .x_label_area_size(x_lab)
            .y_label_area_size(y_lab)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        top.configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()?;
        let xy = |poses: &[tagtwin_core::Pose]| -> Vec<(f64, f64)> {
            poses
                .iter()
                .map(|p| (p.translation.x, p.translation.y))
                .collect()
        };
        let reference = RGBColor(60, 60, 60).stroke_width(2);
        let estimate = PALETTE[1].stroke_width(2);
        top.draw_series(LineSeries::new(xy(&ev.reference), reference))?
            .label("reference")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], reference));
        top.draw_series(LineSeries::new(xy(&ev.estimate), estimate))?
            .label("estimate")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], estimate));
        if let Some(p) = ev.reference.first() {
            let start = PALETTE[2].filled();
            top.draw_series(std::iter::once(Circle::new(
                (p.translation.x, p.translation.y),
                5,
                start,
            )))?
            .label("start")
            .legend(move |(x, y)| Circle::new((x + 12, y), 5, start));
        }
        top.configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;

        // APE over time since the first pair.
        let t0 = ev.times_s.first().copied().unwrap_or(0.0);
        let pts: Vec<(f64, f64)> = ev
            .times_s
            .iter()
            .zip(&ev.ape_errors_m)
            .map(|(t, e)| (t - t0, *e))
            .collect();
        let t_max = pts.last().map_or(1.0, |p| p.0).max(1e-3);
        let e_max = ev.ape_translation_m.max.max(1e-6) * 1.1;
        let mut err = ChartBuilder::on(&right)
            .margin(margin)
            .x_label_area_size(x_lab)
            .y_label_area_size(y_lab)
            .build_cartesian_2d(0.0..t_max, 0.0..e_max)?;
        err.configure_mesh()
            .x_desc(format!("time (s) since t = {t0:.3} s"))
            .y_desc("APE, translation (m)")
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()?;
        // One pixel wide: plotters draws steep wide lines with spikes.
        let line = PALETTE[0].stroke_width(1);
        err.draw_series(LineSeries::new(pts, line))?
            .label("APE")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], line));
        let rmse = ev.ape_translation_m.rmse;
        let dash = PALETTE[3].stroke_width(2);
        err.draw_series(DashedLineSeries::new(
            vec![(0.0, rmse), (t_max, rmse)],
            8,
            5,
            dash,
        ))?
        .label(format!("rmse {rmse:.4} m"))
        .legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, dash));
        err.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    }
}

/// Plot both trajectories of `ev` from above (x-y of the world; the
/// estimate after the alignment, as compared) beside the APE over time, to
/// `path_png` and its `.svg` twin. Returns the files written.
///
/// Fails with [`PlotError::NoData`] when the evaluation has no pose pairs.
pub fn plot_trajectories(ev: &TrajEvaluation, path_png: &Path) -> Result<Vec<PathBuf>, PlotError> {
    if ev.reference.is_empty() || ev.estimate.is_empty() {
        return Err(PlotError::NoData {
            path: path_png.to_path_buf(),
            what: "the evaluation has no associated poses".into(),
        });
    }
    render(&TrajectoryPlot { ev }, path_png)
}
