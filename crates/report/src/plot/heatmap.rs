//! A heatmap with a colour bar.

use super::*;

/// The rectangle a heatmap covers, in its axis units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extent {
    /// Left edge of the first column.
    pub x_min: f64,
    /// Right edge of the last column.
    pub x_max: f64,
    /// Bottom edge of the first row.
    pub y_min: f64,
    /// Top edge of the last row.
    pub y_max: f64,
}

/// Axis and colour-bar labels of a heatmap (include the units).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct HeatmapLabels<'a> {
    /// Horizontal axis, e.g. "x (m)".
    pub x: &'a str,
    /// Vertical axis, e.g. "y (m)".
    pub y: &'a str,
    /// The colour bar, e.g. "read probability".
    pub value: &'a str,
}

/// [`tagtwin_core::colourmap::viridis`] as a plotters colour.
pub(super) fn viridis(t: f64) -> RGBColor {
    let [r, g, b] = tagtwin_core::colourmap::viridis(t);
    RGBColor(r, g, b)
}

pub(super) struct Heatmap<'a> {
    pub(super) values: &'a [f64],
    pub(super) nx: usize,
    pub(super) ny: usize,
    pub(super) extent: Extent,
    pub(super) title: &'a str,
    pub(super) labels: HeatmapLabels<'a>,
    pub(super) v_min: f64,
    pub(super) v_max: f64,
}

impl Figure for Heatmap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let title_h = 50;
        let (title_area, body) = root.split_vertically(title_h);
        title_area.titled(self.title, (FONT, 28))?;
        let (main, bar) = body.split_horizontally(SIZE.0 - 150);
        let Extent {
            x_min,
            x_max,
            y_min,
            y_max,
        } = self.extent;
        let mut chart = ChartBuilder::on(&main)
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(72)
            .build_cartesian_2d(x_min..x_max, y_min..y_max)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(self.labels.x)
            .y_desc(self.labels.y)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()?;
        let dx = (x_max - x_min) / self.nx as f64;
        let dy = (y_max - y_min) / self.ny as f64;
        let span = self.v_max - self.v_min;
        let no_data = RGBColor(200, 200, 200);
        chart.draw_series((0..self.ny).flat_map(|iy| {
            (0..self.nx).map(move |ix| {
                let v = self.values[iy * self.nx + ix];
                let colour = if v.is_finite() {
                    viridis((v - self.v_min) / span)
                } else {
                    no_data
                };
                let (x0, y0) = (x_min + ix as f64 * dx, y_min + iy as f64 * dy);
                Rectangle::new([(x0, y0), (x0 + dx, y0 + dy)], colour.filled())
            })
        }))?;

        // Colour bar: a one-column chart of the value range.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(16)
            .margin_bottom(16 + 56)
            .margin_right(8)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..1.0, self.v_min..self.v_max)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(self.labels.value)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()?;
        let steps = 128;
        cb.draw_series((0..steps).map(|i| {
            let a = self.v_min + span * i as f64 / steps as f64;
            let b = self.v_min + span * (i + 1) as f64 / steps as f64;
            let colour = viridis((i as f64 + 0.5) / steps as f64);
            Rectangle::new([(0.0, a), (1.0, b)], colour.filled())
        }))?;
        cb.draw_series(std::iter::once(Rectangle::new(
            [(0.0, self.v_min), (1.0, self.v_max)],
            BLACK.stroke_width(1),
        )))?;
        Ok(())
    }
}

/// Plot a grid of values as a heatmap with a colour bar, to `path_png` and
/// its `.svg` twin. Returns the files written.
///
/// `values` is row-major with `nx` columns and `ny` rows:
/// `values[iy * nx + ix]` is the cell whose lower-left corner is
/// `(x_min + ix·dx, y_min + iy·dy)`, row 0 at the bottom. Non-finite values
/// are drawn grey (no data). Colours follow viridis from the smallest to the
/// largest finite value.
pub fn plot_heatmap(
    values: &[f64],
    nx: usize,
    ny: usize,
    extent: Extent,
    title: &str,
    labels: HeatmapLabels<'_>,
    path_png: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    let invalid = |message: String| PlotError::InvalidInput {
        path: path_png.to_path_buf(),
        message,
    };
    if nx == 0 || ny == 0 || nx.checked_mul(ny) != Some(values.len()) {
        return Err(invalid(format!(
            "{} values do not fill a {nx} x {ny} grid",
            values.len()
        )));
    }
    let Extent {
        x_min,
        x_max,
        y_min,
        y_max,
    } = extent;
    if ![x_min, x_max, y_min, y_max].iter().all(|v| v.is_finite())
        || x_max <= x_min
        || y_max <= y_min
    {
        return Err(invalid(format!(
            "the extent x {x_min} .. {x_max}, y {y_min} .. {y_max} is not a finite, non-empty rectangle"
        )));
    }
    let finite = values.iter().copied().filter(|v| v.is_finite());
    let v_min = finite.clone().fold(f64::INFINITY, f64::min);
    let v_max = finite.fold(f64::NEG_INFINITY, f64::max);
    if !v_min.is_finite() {
        return Err(PlotError::NoData {
            path: path_png.to_path_buf(),
            what: "no value is finite".into(),
        });
    }
    let v_max = if v_max > v_min { v_max } else { v_min + 1.0 };
    render(
        &Heatmap {
            values,
            nx,
            ny,
            extent,
            title,
            labels,
            v_min,
            v_max,
        },
        path_png,
    )
}
