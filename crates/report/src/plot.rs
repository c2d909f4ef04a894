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
    #[error(
        "{}: could not write the plot: {error}. Fix: check that its folder exists and is writable",
        path.display()
    )]
    Io {
        /// The file being written.
        path: PathBuf,
        /// The underlying error (in the message, so not repeated as a
        /// source).
        error: std::io::Error,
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

/// A temporary path next to `target`, ending in `.tmp.{ext}`.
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

fn io_err(path: &Path, error: std::io::Error) -> PlotError {
    PlotError::Io {
        path: path.to_path_buf(),
        error,
    }
}

/// Encode the 8-bit RGB pixels `rgb` of a `size` image as a PNG at `path`.
fn write_png(path: &Path, size: (u32, u32), rgb: &[u8]) -> Result<(), png::EncodingError> {
    let f = std::fs::File::create(path)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(&f), size.0, size.1);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    // Plots are mostly flat colour: per-row filter choice keeps files small.
    enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut w = enc.write_header()?;
    w.write_image_data(rgb)?;
    w.finish()?;
    f.sync_all()?;
    Ok(())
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
        let mut rgb = vec![0u8; SIZE.0 as usize * SIZE.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
            fig.draw(&root).map_err(|e| draw_err(path_png, e))?;
            root.present().map_err(|e| draw_err(path_png, e))?;
        }
        write_png(&tmp_png, SIZE, &rgb).map_err(|e| match e {
            png::EncodingError::IoError(e) => io_err(path_png, e),
            e => draw_err(path_png, e),
        })?;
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

mod error_cdf;
mod heatmap;
mod position_stages;
mod read_rate;
mod trajectories;

pub use error_cdf::plot_error_cdf;
pub use heatmap::{Extent, HeatmapLabels, plot_heatmap};
pub use position_stages::{PositionSeries, plot_position_stages, plot_track_stages};
pub use read_rate::plot_read_rate;
pub use trajectories::plot_trajectories;

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
