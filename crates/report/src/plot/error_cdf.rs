//! The error CDF of an [`Evaluation`], one curve per method.

use super::*;

/// Points of the empirical CDF of `errors` as a staircase from `(0, 0)`.
pub(super) fn ecdf_steps(errors: &[f64]) -> Vec<(f64, f64)> {
    let mut v: Vec<f64> = errors.iter().copied().filter(|e| e.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let mut pts = vec![(0.0, 0.0)];
    for (i, e) in v.iter().enumerate() {
        pts.push((*e, i as f64 / n));
        pts.push((*e, (i + 1) as f64 / n));
    }
    pts
}

pub(super) struct ErrorCdf<'a> {
    pub(super) eval: &'a Evaluation,
}

impl Figure for ErrorCdf<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let eval = self.eval;
        let max_err = eval
            .tags
            .iter()
            .map(|t| t.error_3d_m)
            .filter(|e| e.is_finite())
            .fold(0.0, f64::max);
        let x_max = if max_err > 0.0 { max_err * 1.05 } else { 1.0 };
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Localization error CDF ({} estimates compared)",
                    eval.tags.len()
                ),
                (FONT, 28),
            )
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0..x_max, 0.0..1.02)?;
        chart
            .configure_mesh()
            .x_desc("error (m)")
            .y_desc("fraction of tags")
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()?;
        for (i, method) in eval.methods().into_iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let rows = eval.tags.iter().filter(|t| t.method == method);
            let e3: Vec<f64> = rows.clone().map(|t| t.error_3d_m).collect();
            let e2: Vec<f64> = rows.map(|t| t.error_2d_m).collect();
            if e3.is_empty() {
                continue;
            }
            let mut p3 = ecdf_steps(&e3);
            p3.push((x_max, 1.0));
            let mut p2 = ecdf_steps(&e2);
            p2.push((x_max, 1.0));
            let solid = colour.stroke_width(2);
            chart
                .draw_series(LineSeries::new(p3, solid))?
                .label(format!("{method} 3D (n = {})", e3.len()))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], solid));
            chart
                .draw_series(DashedLineSeries::new(p2, 8, 5, solid))?
                .label(format!("{method} 2D (x-y)"))
                .legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, solid)
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    }
}

/// Plot the empirical CDF of the 3D error (solid) and the horizontal error
/// (dashed), one colour per method, to `path_png` and its `.svg` twin.
/// Returns the files written.
///
/// Fails with [`PlotError::NoData`] when no tag could be compared.
pub fn plot_error_cdf(eval: &Evaluation, path_png: &Path) -> Result<Vec<PathBuf>, PlotError> {
    if eval.tags.is_empty() {
        return Err(PlotError::NoData {
            path: path_png.to_path_buf(),
            what: "no estimate could be compared with the truth".into(),
        });
    }
    render(&ErrorCdf { eval }, path_png)
}
