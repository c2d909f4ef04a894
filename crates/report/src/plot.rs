//! Plots as PNG with an SVG twin: the error CDF of an [`Evaluation`], the
//! read rate of an [`Inspection`], a generic heatmap with a colour bar, and
//! the trajectories of a [`TrajEvaluation`] (top view and APE over time).
//!
//! Text is set in DejaVu Sans, embedded in the binary (no system fonts).
//! Each plot is drawn to temporary files next to the target and renamed into
//! place, so a failed run leaves no half-written file.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::eval::Evaluation;
use crate::inspect::Inspection;
use crate::traj::{AlignMode, TrajEvaluation};

/// DejaVu Sans (see assets/fonts/LICENSE-DejaVu.txt).
static FONT_TTF: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// The font family every plot uses; registered once from [`FONT_TTF`].
const FONT: &str = "sans-serif";

/// Pixel size of every plot.
const SIZE: (u32, u32) = (1000, 640);

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded font could not be parsed (a broken build).
    #[error("the embedded plot font could not be loaded")]
    Font,
    /// There is nothing to draw.
    #[error("cannot plot {path}: {what}")]
    NoData {
        /// The plot's target file.
        path: PathBuf,
        /// What is missing.
        what: String,
    },
    /// The arguments do not describe a plot.
    #[error("cannot plot {path}: {message}")]
    InvalidInput {
        /// The plot's target file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Drawing failed.
    #[error("drawing {path} failed: {message}")]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
    /// Writing or renaming a file failed.
    #[error("writing {path} failed: {source}")]
    Io {
        /// The file being written.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// Register the embedded font with plotters (once per process).
fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_TTF).is_ok());
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

/// The result of drawing on a backend.
type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure that can be drawn on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// The tab10 palette.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// A temporary path next to `target`, keeping its extension `ext` (the PNG
/// encoder picks the format from the extension).
fn temp_path(target: &Path, ext: &str) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    target.with_file_name(format!(".{name}.{}.tmp.{ext}", std::process::id()))
}

fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn io_err(path: &Path, source: std::io::Error) -> PlotError {
    PlotError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Draw `fig` to `path_png` and its `.svg` twin, through temporary files.
fn render(fig: &impl Figure, path_png: &Path) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font()?;
    let path_svg = path_png.with_extension("svg");
    if path_svg == path_png {
        return Err(PlotError::InvalidInput {
            path: path_png.to_path_buf(),
            message: "the PNG path must not end in .svg (the SVG twin is written beside it)".into(),
        });
    }
    if let Some(dir) = path_png.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.is_dir()
    {
        return Err(io_err(
            path_png,
            std::io::Error::new(std::io::ErrorKind::NotFound, "the folder does not exist"),
        ));
    }

    let tmp_png = temp_path(path_png, "png");
    let tmp_svg = temp_path(&path_svg, "svg");
    let result = (|| {
        {
            let root = BitMapBackend::new(&tmp_png, SIZE).into_drawing_area();
            fig.draw(&root).map_err(|e| draw_err(path_png, e))?;
            root.present().map_err(|e| draw_err(path_png, e))?;
        }
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
            fig.draw(&root).map_err(|e| draw_err(&path_svg, e))?;
            root.present().map_err(|e| draw_err(&path_svg, e))?;
        }
        let mut f = std::fs::File::create(&tmp_svg).map_err(|e| io_err(&path_svg, e))?;
        f.write_all(svg.as_bytes())
            .map_err(|e| io_err(&path_svg, e))?;
        f.sync_all().map_err(|e| io_err(&path_svg, e))?;
        std::fs::rename(&tmp_png, path_png).map_err(|e| io_err(path_png, e))?;
        std::fs::rename(&tmp_svg, &path_svg).map_err(|e| io_err(&path_svg, e))?;
        Ok(vec![path_png.to_path_buf(), path_svg.clone()])
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp_png);
        let _ = std::fs::remove_file(&tmp_svg);
    }
    result
}

/// Points of the empirical CDF of `errors` as a staircase from `(0, 0)`.
fn ecdf_steps(errors: &[f64]) -> Vec<(f64, f64)> {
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

struct ErrorCdf<'a> {
    eval: &'a Evaluation,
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
            let color = PALETTE[i % PALETTE.len()];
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
            let solid = color.stroke_width(2);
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

struct ReadRatePlot<'a> {
    insp: &'a Inspection,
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

/// Viridis, sampled at nine points and interpolated linearly.
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = t * (STOPS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(STOPS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

struct Heatmap<'a> {
    values: &'a [f64],
    nx: usize,
    ny: usize,
    extent: Extent,
    title: &'a str,
    labels: HeatmapLabels<'a>,
    v_min: f64,
    v_max: f64,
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
                let color = if v.is_finite() {
                    viridis((v - self.v_min) / span)
                } else {
                    no_data
                };
                let (x0, y0) = (x_min + ix as f64 * dx, y_min + iy as f64 * dy);
                Rectangle::new([(x0, y0), (x0 + dx, y0 + dy)], color.filled())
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
            let color = viridis((i as f64 + 0.5) / steps as f64);
            Rectangle::new([(0.0, a), (1.0, b)], color.filled())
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

/// Ranges around `xs` x `ys` with the same metres per pixel on both axes
/// for a plotting area of `px` x `py` pixels, with a 5 % margin.
fn equal_aspect(xs: &[f64], ys: &[f64], px: u32, py: u32) -> ((f64, f64), (f64, f64)) {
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

struct TrajectoryPlot<'a> {
    ev: &'a TrajEvaluation,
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

struct PositionStages<'a> {
    title: &'a str,
    series: &'a [PositionSeries],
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
                let color = PALETTE[i % PALETTE.len()];
                let pts = s
                    .points
                    .iter()
                    .map(|p| (p.0, p.1[axis]))
                    .filter(|p| p.1 >= lo && p.1 <= hi);
                if s.dots {
                    let series = chart
                        .draw_series(pts.map(|p| Circle::new(p, 2, color.mix(0.5).filled())))?;
                    if axis == 0 {
                        series
                            .label(s.name.clone())
                            .legend(move |(x, y)| Circle::new((x + 12, y), 3, color.filled()));
                    }
                } else {
                    let style = color.stroke_width(2);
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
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
        assert!(
            matches!(err, PlotError::InvalidInput { .. }) && err.to_string().contains("bad.png")
        );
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
            plot_position_stages("Tracking stages", &series, &dir.path().join("stages.png"))
                .unwrap();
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
}
