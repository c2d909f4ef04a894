//! The read rate of an [`Inspection`] over time.

use super::*;

pub(super) struct ReadRatePlot<'a> {
    pub(super) insp: &'a Inspection,
}

impl Figure for ReadRatePlot<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let insp = self.insp;
        let Some(rate) = &insp.read_rate else {
            return Ok(());
        };
        let w = rate.bin_width_s;
        let x_max = (rate.rates_hz.len() as f64 * w).max(w);
        let peak = rate.rates_hz.iter().copied().fold(0.0, f64::max);
        let y_max = if peak > 0.0 { peak * 1.1 } else { 1.0 };
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Read rate ({} reads, {} tag{})",
                    insp.n_reads,
                    insp.n_tags,
                    if insp.n_tags == 1 { "" } else { "s" }
                ),
                (FONT, 28),
            )
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0..x_max, 0.0..y_max)?;
        chart
            .configure_mesh()
            .x_desc(format!(
                "time since first read (s; first read at {:.3} s)",
                rate.start_s
            ))
            .y_desc(format!("reads per second ({} s bins)", w))
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()?;

        // Trajectory gaps, moved onto the reader clock relative to the first read.
        if let Some(t) = &insp.trajectory {
            let shade = RGBColor(214, 39, 40).mix(0.18).filled();
            let rects: Vec<_> = t
                .gaps
                .iter()
                .map(|g| {
                    let a = (g.start_s - t.time_offset_s - rate.start_s).clamp(0.0, x_max);
                    let b = (g.end_s - t.time_offset_s - rate.start_s).clamp(0.0, x_max);
                    (a, b)
                })
                .filter(|(a, b)| b > a)
                .map(|(a, b)| Rectangle::new([(a, 0.0), (b, y_max)], shade))
                .collect();
            if !rects.is_empty() {
                chart
                    .draw_series(rects)?
                    .label("trajectory gap")
                    .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], shade));
            }
        }

        let mut pts = Vec::with_capacity(2 * rate.rates_hz.len());
        for (i, r) in rate.rates_hz.iter().enumerate() {
            pts.push((i as f64 * w, *r));
            pts.push(((i + 1) as f64 * w, *r));
        }
        let line = PALETTE[0].stroke_width(2);
        chart
            .draw_series(LineSeries::new(pts, line))?
            .label("reads per second")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], line));
        if let Some(mean) = insp.mean_read_rate_hz {
            let dash = PALETTE[1].stroke_width(2);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, mean), (x_max, mean)],
                    8,
                    5,
                    dash,
                ))?
                .label(format!("mean {mean:.1} reads/s"))
                .legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, dash)
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    }
}

/// Plot reads per second over time (with trajectory gaps shaded, when the
/// inspection had a trajectory) to `path_png` and its `.svg` twin. Returns
/// the files written.
///
/// Fails with [`PlotError::NoData`] when the log had no reads with a finite
/// time.
pub fn plot_read_rate(insp: &Inspection, path_png: &Path) -> Result<Vec<PathBuf>, PlotError> {
    if insp.read_rate.is_none() {
        return Err(PlotError::NoData {
            path: path_png.to_path_buf(),
            what: "the log has no reads with a finite time".into(),
        });
    }
    render(&ReadRatePlot { insp }, path_png)
}
