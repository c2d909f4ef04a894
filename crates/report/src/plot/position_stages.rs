//! Positions over time of every stage of a tracking pipeline (Fig. 3).

use super::*;

/// One series of [`plot_position_stages`]: a name, positions over time,
/// and whether to draw it as dots (raw per-observation estimates) or a
/// line.
#[derive(Clone, Debug)]
pub struct PositionSeries {
    /// Legend label.
    pub name: String,
    /// `(time_s, position)` in time order.
    pub points: Vec<(f64, nalgebra::Vector3<f64>)>,
    /// Dots instead of a line.
    pub dots: bool,
}

pub(super) struct PositionStages<'a> {
    pub(super) title: &'a str,
    pub(super) series: &'a [PositionSeries],
}

impl Figure for PositionStages<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let (title_area, body) = root.split_vertically(44);
        title_area.titled(self.title, (FONT, 24))?;
        let panels = body.split_evenly((3, 1));
        let all = || self.series.iter().flat_map(|s| s.points.iter());
        let t0 = all().map(|p| p.0).fold(f64::INFINITY, f64::min);
        let t1 = all().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
        let (t0, t1) = if t1 > t0 {
            (t0, t1)
        } else {
            (t0 - 1.0, t0 + 1.0)
        };
        for (axis, panel) in panels.iter().enumerate() {
            // The range of the line series (the raw dots may hold outliers
            // far off; they are clipped, not allowed to squash the rest).
            let vals = || {
                self.series
                    .iter()
                    .filter(|s| !s.dots)
                    .flat_map(|s| s.points.iter().map(move |p| p.1[axis]))
            };
            let lo = vals().fold(f64::INFINITY, f64::min);
            let hi = vals().fold(f64::NEG_INFINITY, f64::max);
            let (lo, hi) = if lo.is_finite() && hi > lo {
                let pad = 0.08 * (hi - lo);
                (lo - pad, hi + pad)
            } else {
                (-1.0, 1.0)
            };
            let mut chart = ChartBuilder::on(panel)
                .margin(10)
                .x_label_area_size(if axis == 2 { 44 } else { 24 })
                .y_label_area_size(72)
                .build_cartesian_2d(t0..t1, lo..hi)?;
            chart
                .configure_mesh()
                .x_desc(if axis == 2 { "time (s)" } else { "" })
                .y_desc(format!("{} (m)", ["x", "y", "z"][axis]))
                .label_style((FONT, 14))
                .axis_desc_style((FONT, 16))
                .light_line_style(RGBColor(238, 238, 238))
                .draw()?;
            for (i, s) in self.series.iter().enumerate() {
                let colour = PALETTE[i % PALETTE.len()];
                let pts = s
                    .points
                    .iter()
                    .map(|p| (p.0, p.1[axis]))
                    .filter(|p| p.1 >= lo && p.1 <= hi);
                if s.dots {
                    let series = chart
                        .draw_series(pts.map(|p| Circle::new(p, 2, colour.mix(0.5).filled())))?;
                    if axis == 0 {
                        series
                            .label(s.name.clone())
                            .legend(move |(x, y)| Circle::new((x + 12, y), 3, colour.filled()));
                    }
                } else {
                    let style = colour.stroke_width(2);
                    let series = chart.draw_series(LineSeries::new(pts, style))?;
                    if axis == 0 {
                        series.label(s.name.clone()).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], style)
                        });
                    }
                }
            }
            if axis == 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .label_font((FONT, 14))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .draw()?;
            }
        }
        Ok(())
    }
}

/// Plot positions over time, one panel per axis, one colour per series (the
/// tracking stages: raw per-observation estimates as dots, window
/// estimates, filtered and smoothed trajectories and the truth as lines;
/// the handheld-reader paper's Fig. 3), to `path_png` and its `.svg` twin.
/// Returns the files written.
///
/// # Errors
/// No series with points, a path that is not writable, or a drawing error.
pub fn plot_position_stages(
    title: &str,
    series: &[PositionSeries],
    path_png: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    if series.iter().all(|s| s.points.is_empty()) {
        return Err(PlotError::NoData {
            path: path_png.to_path_buf(),
            what: "no positions to plot".into(),
        });
    }
    render(&PositionStages { title, series }, path_png)
}

/// [`plot_position_stages`] of every stage of a marker track (the paper's
/// Fig. 3): the accepted per-observation poses as dots, the window
/// estimates, the filtered and smoothed trajectories, and `truth` over the
/// track's span when given.
pub fn plot_track_stages(
    track: &tagtwin_track::Track,
    truth: Option<&tagtwin_core::Trajectory>,
    path_png: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    let series =
        |name: &str, dots: bool, points: Vec<(f64, nalgebra::Vector3<f64>)>| PositionSeries {
            name: name.to_string(),
            points,
            dots,
        };
    let states = |s: &[tagtwin_track::StateSample]| {
        s.iter()
            .map(|s| (s.time_s, s.world_from_device.translation.vector))
            .collect()
    };
    let mut all = vec![
        series(
            "raw (accepted observations)",
            true,
            track
                .accepted()
                .map(|r| (r.time_s, r.world_from_device.translation.vector))
                .collect(),
        ),
        series(
            "windows (k-means)",
            false,
            track
                .windows
                .iter()
                .map(|w| (w.time_s, w.world_from_device.translation.vector))
                .collect(),
        ),
        series("filtered (Kalman)", false, states(&track.filtered)),
        series("smoothed (RTS)", false, states(&track.smoothed)),
    ];
    if let (Some(t), Some((t0, t1))) = (truth, track.trajectory.span_s()) {
        all.push(series(
            "truth",
            false,
            t.times_s()
                .iter()
                .zip(t.poses())
                .filter(|(ts, _)| **ts >= t0 && **ts <= t1)
                .map(|(ts, p)| (*ts, p.translation.vector))
                .collect(),
        ));
    }
    let title = format!(
        "Tracking stages: {} observations, {} windows, {} smoothed poses",
        track.accepted().count(),
        track.windows.len(),
        track.smoothed.len()
    );
    plot_position_stages(&title, &all, path_png)
}
