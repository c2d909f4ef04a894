//! Marker detection in grayscale images.
//!
//! 1. Adaptive threshold: a pixel is dark when it is more than
//!    [`DetectConfig::threshold_offset`] below the mean of its
//!    `w x w` window (integral image), for each window size of
//!    [`DetectConfig::threshold_windows`].
//! 2. Dark 8-connected components (labelled by their runs of dark pixels,
//!    union-find); the outer boundary of each large enough one is traced
//!    (Moore neighbourhood) and approximated by a polygon
//!    (Douglas-Peucker, tolerance a fraction of the perimeter). Convex
//!    quadrilaterals with a long enough perimeter and sides are candidates,
//!    ordered clockwise as seen in the image.
//! 3. Sub-pixel corners: along each side the strongest dark-to-bright step
//!    on the outward normal is found at many stations (bilinear profile,
//!    parabolic peak), a line is fitted to those edge points (total least
//!    squares), and adjacent lines are intersected; twice.
//! 4. The cells are sampled through the homography from the marker's cell
//!    grid to the corners (mean of a few points in each cell's centre),
//!    split by Otsu's threshold on the cell means, the border cells checked
//!    to be black, and the inner grid decoded in four rotations.
//! 5. Corners are rotated to the marker's own order (top-left, top-right,
//!    bottom-right, bottom-left of the marker as drawn), and duplicates from
//!    several thresholds are merged (lowest Hamming distance kept).
//!
//! With a camera ([`detect_with_camera`]) steps 3 and 4 work in ideal
//! (undistorted) pixels and sample the image through the distortion model.

use tagtwin_core::Camera;

use crate::dictionary::Dictionary;
use crate::homography::Homography;
use crate::pose::undistort;
use tagtwin_core::GrayImage;

mod contours;
#[cfg(test)]
use contours::{DIRS, trace_where};
use contours::{RunScratch, outer_contours, outer_contours_with};

/// Where straight lines are straight: pixels with the lens distortion
/// removed ("ideal" pixels, same focal length and principal point), or the
/// image itself when no camera is given.
#[derive(Clone, Copy)]
struct Lens<'a>(Option<&'a Camera>);

impl Lens<'_> {
    fn ideal_of(self, px: [f64; 2]) -> [f64; 2] {
        match self.0 {
            None => px,
            Some(c) => {
                let [x, y] = undistort(c, px);
                [c.fx * x + c.cx, c.fy * y + c.cy]
            }
        }
    }

    fn image_of(self, ideal: [f64; 2]) -> [f64; 2] {
        match self.0 {
            None => ideal,
            Some(c) => {
                let (x, y) = c.distort((ideal[0] - c.cx) / c.fx, (ideal[1] - c.cy) / c.fy);
                [c.fx * x + c.cx, c.fy * y + c.cy]
            }
        }
    }

    /// The image sampled at an ideal-pixel position.
    fn sample(self, img: &GrayImage, ideal: [f64; 2]) -> f64 {
        let [x, y] = self.image_of(ideal);
        img.sample(x, y)
    }
}

/// Detector settings (defaults after OpenCV's `DetectorParameters` where
/// there is an equivalent). Read from the `[detect]` table of `tagtwin
/// track --config`: every key optional, unknown keys are errors; the two
/// geometric tolerances (`polygon_accuracy_rate`, `edge_search_px`) are not
/// settable there.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectConfig {
    /// Window sizes of the adaptive threshold, pixels (odd).
    pub threshold_windows: Vec<u32>,
    /// A pixel is dark when below the window mean minus this (OpenCV's
    /// `adaptiveThreshConstant`, 7).
    pub threshold_offset: f64,
    /// Minimum perimeter as a fraction of the image's larger side
    /// (`minMarkerPerimeterRate`, 0.03).
    pub min_perimeter_rate: f64,
    /// Maximum perimeter as a fraction of the image's larger side
    /// (`maxMarkerPerimeterRate`, 4).
    pub max_perimeter_rate: f64,
    /// Polygon tolerance as a fraction of the contour perimeter
    /// (`polygonalApproxAccuracyRate`, 0.03).
    #[serde(skip)]
    pub polygon_accuracy_rate: f64,
    /// Minimum corner-to-corner distance, pixels.
    pub min_side_px: f64,
    /// Half-length of the edge search along the normal, pixels.
    #[serde(skip)]
    pub edge_search_px: f64,
    /// Border cells that may be white, as a fraction of all border cells
    /// (`maxErroneousBitsInBorderRate`, 0.35).
    pub max_border_error_rate: f64,
    /// Fraction of `maxCorrectionBits` accepted (`errorCorrectionRate`, 0.6).
    pub error_correction_rate: f64,
    /// Minimum difference between the brightest and darkest cell means, grey
    /// levels (uniform patches are not markers).
    pub min_contrast: f64,
    /// How each frame's pose is formed from its markers (`[detect.frame_pose]`):
    /// jointly from every mapped marker, the planar ambiguity resolved
    /// ([`crate::resolve`]).
    pub frame_pose: crate::joint::JointConfig,
}

impl Default for DetectConfig {
    fn default() -> Self {
        DetectConfig {
            threshold_windows: vec![7, 23],
            threshold_offset: 7.0,
            min_perimeter_rate: 0.03,
            max_perimeter_rate: 4.0,
            polygon_accuracy_rate: 0.03,
            min_side_px: 8.0,
            edge_search_px: 3.0,
            max_border_error_rate: 0.35,
            error_correction_rate: 0.6,
            min_contrast: 20.0,
            frame_pose: crate::joint::JointConfig::default(),
        }
    }
}

impl DetectConfig {
    /// Check the values (the `[detect]` table of `tagtwin track --config`
    /// names them `detect.<field>` in the message).
    pub fn validate(&self) -> Result<(), String> {
        self.frame_pose.validate()?;
        if self.threshold_windows.is_empty() || self.threshold_windows.iter().any(|w| *w < 3) {
            return Err("detect.threshold_windows must list window sizes of at least 3 px".into());
        }
        let checks = [
            ("threshold_offset", self.threshold_offset, 0.0, 255.0),
            ("min_perimeter_rate", self.min_perimeter_rate, 0.0, 4.0),
            ("max_perimeter_rate", self.max_perimeter_rate, 0.0, 16.0),
            ("min_side_px", self.min_side_px, 0.0, 1e6),
            (
                "max_border_error_rate",
                self.max_border_error_rate,
                0.0,
                1.0,
            ),
            (
                "error_correction_rate",
                self.error_correction_rate,
                0.0,
                1.0,
            ),
            ("min_contrast", self.min_contrast, 0.0, 255.0),
        ];
        for (key, v, lo, hi) in checks {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(format!("detect.{key} = {v} is outside [{lo}, {hi}]"));
            }
        }
        if self.max_perimeter_rate <= self.min_perimeter_rate {
            return Err("detect.max_perimeter_rate must exceed min_perimeter_rate".into());
        }
        Ok(())
    }
}

/// A detected marker.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// Marker id in the dictionary.
    pub id: usize,
    /// Image corners, pixels (pixel centres at integers), in OpenCV's order:
    /// the marker's top-left, top-right, bottom-right, bottom-left.
    pub corners: [[f64; 2]; 4],
    /// Inner bits that differed from the dictionary's marker.
    pub hamming: u32,
}

/// Detect the markers of `dict` in `img` (no lens distortion assumed: the
/// marker edges are fitted as straight lines in the image).
pub fn detect(img: &GrayImage, dict: &Dictionary, config: &DetectConfig) -> Vec<Detection> {
    detect_in(img, dict, config, Lens(None))
}

/// [`detect`] for an image taken through `camera`'s lens: the edges are
/// fitted as straight lines after removing OpenCV's distortion
/// (`k1 k2 p1 p2 k3`), the cells sampled through the same model, and the
/// corners reported in (distorted) image pixels, as OpenCV reports them.
pub fn detect_with_camera(
    img: &GrayImage,
    dict: &Dictionary,
    config: &DetectConfig,
    camera: &Camera,
) -> Vec<Detection> {
    detect_in(img, dict, config, Lens(Some(camera)))
}

fn detect_in(
    img: &GrayImage,
    dict: &Dictionary,
    config: &DetectConfig,
    lens: Lens,
) -> Vec<Detection> {
    let (w, h) = (img.width as usize, img.height as usize);
    if w < 3 || h < 3 {
        return Vec::new();
    }
    SCRATCH.with(|cell| {
        let mut scratch = cell.borrow_mut();
        let Scratch {
            integral,
            mask,
            runs,
        } = &mut *scratch;
        integral_image_into(img, integral);
        let max_side = w.max(h) as f64;
        let min_perimeter = config.min_perimeter_rate * max_side;
        let max_perimeter = config.max_perimeter_rate * max_side;
        let mut found: Vec<Detection> = Vec::new();
        for &win in &config.threshold_windows {
            threshold_into(img, integral, win.max(3) | 1, config.threshold_offset, mask);
            for contour in outer_contours_with(mask, w, h, min_perimeter / 4.0, runs) {
                let perimeter = contour.len() as f64;
                if perimeter < min_perimeter || perimeter > max_perimeter {
                    continue;
                }
                let Some(quad) = quad_from_contour(&contour, config) else {
                    continue;
                };
                // Skip quads already decoded from another threshold.
                if found.iter().any(|d| same_quad(&d.corners, &quad)) {
                    continue;
                }
                let ideal = quad.map(|p| lens.ideal_of(p));
                let Some(corners) =
                    refine_corners(img, lens, ideal, dict.marker_size() + 2, config)
                else {
                    continue;
                };
                if let Some(mut det) = decode_quad(img, lens, dict, corners, config) {
                    det.corners = det.corners.map(|p| lens.image_of(p));
                    found.push(det);
                }
            }
        }
        found
    })
}

/// Per-thread buffers of the detector, kept from one image to the next
/// (the integral image, a mask and the run labelling: about 3 MB at
/// 960x540, which a fresh allocation would page in and zero every time).
#[derive(Default)]
struct Scratch {
    integral: Vec<u32>,
    mask: Vec<u8>,
    runs: RunScratch,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::default();
}

fn same_quad(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> bool {
    let ca = centroid(a);
    let cb = centroid(b);
    let size = dist(a[0], a[2]).max(dist(a[1], a[3]));
    dist(ca, cb) < 0.1 * size
}

fn centroid(q: &[[f64; 2]; 4]) -> [f64; 2] {
    let s = q.iter().fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
    [s[0] / 4.0, s[1] / 4.0]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn integral_image(img: &GrayImage) -> Vec<u32> {
    let mut s = Vec::new();
    integral_image_into(img, &mut s);
    s
}

/// The integral image (`(w + 1) x (h + 1)`, first row and column zero)
/// written into `s`.
fn integral_image_into(img: &GrayImage, s: &mut Vec<u32>) {
    let (w, h) = (img.width as usize, img.height as usize);
    s.clear();
    s.resize((w + 1) * (h + 1), 0);
    for y in 0..h {
        let src = &img.data[y * w..(y + 1) * w];
        let (above, below) = s.split_at_mut((y + 1) * (w + 1));
        let prev = &above[y * (w + 1)..];
        let cur = &mut below[..w + 1];
        let mut row = 0u32;
        for x in 0..w {
            row += u32::from(src[x]);
            cur[x + 1] = prev[x + 1] + row;
        }
    }
}

/// Dark pixels: below the local `win x win` mean (clipped at the borders)
/// minus `offset`.
///
/// One pass over rows with no allocation but the mask. For an integer
/// `offset` (the default 7) the test `p < sum / n - offset` is done
/// exactly in integers as `(p + offset) n < sum` (a window mean that is
/// not an integer is at least `1 / n` from one, far beyond the rounding
/// of the division, so both forms agree on every pixel); the window's
/// interior columns, where `n` is constant, run without clipping.
fn threshold(img: &GrayImage, integral: &[u32], win: u32, offset: f64) -> Vec<u8> {
    let mut out = Vec::new();
    threshold_into(img, integral, win, offset, &mut out);
    out
}

/// [`threshold`] written into `out` (every pixel set).
fn threshold_into(img: &GrayImage, integral: &[u32], win: u32, offset: f64, out: &mut Vec<u8>) {
    let (w, h) = (img.width as usize, img.height as usize);
    let r = (win / 2) as usize;
    let stride = w + 1;
    out.clear();
    out.resize(w * h, 0);
    let int_offset =
        (offset.fract() == 0.0 && (0.0..=255.0).contains(&offset)).then_some(offset as u32);
    for y in 0..h {
        let y0 = y.saturating_sub(r);
        let y1 = (y + r + 1).min(h);
        let top = &integral[y0 * stride..(y0 + 1) * stride];
        let bot = &integral[y1 * stride..(y1 + 1) * stride];
        let src = &img.data[y * w..(y + 1) * w];
        let dst = &mut out[y * w..(y + 1) * w];
        let rows = (y1 - y0) as u32;
        let sum_at = |x0: usize, x1: usize| bot[x1] + top[x0] - top[x1] - bot[x0];
        let mut clipped = |x: usize| {
            let x0 = x.saturating_sub(r);
            let x1 = (x + r + 1).min(w);
            let sum = sum_at(x0, x1);
            let n = rows * (x1 - x0) as u32;
            dst[x] = u8::from(match int_offset {
                Some(o) => (u32::from(src[x]) + o) * n < sum,
                None => f64::from(src[x]) < f64::from(sum) / f64::from(n) - offset,
            });
        };
        if w <= 2 * r + 1 {
            for x in 0..w {
                clipped(x);
            }
            continue;
        }
        for x in (0..r).chain(w - r..w) {
            clipped(x);
        }
        // Interior: x0 = x - r, x1 = x + r + 1, n = rows * win.
        let n = rows * (2 * r as u32 + 1);
        let span = 2 * r + 1;
        let inner = w - 2 * r;
        let (tl, tr) = (&top[..inner], &top[span..span + inner]);
        let (bl, br) = (&bot[..inner], &bot[span..span + inner]);
        let px = &src[r..r + inner];
        let d = &mut dst[r..r + inner];
        match int_offset {
            Some(o) => {
                for i in 0..inner {
                    let sum = br[i] + tl[i] - tr[i] - bl[i];
                    d[i] = u8::from((u32::from(px[i]) + o) * n < sum);
                }
            }
            None => {
                let nf = f64::from(n);
                for i in 0..inner {
                    let sum = br[i] + tl[i] - tr[i] - bl[i];
                    d[i] = u8::from(f64::from(px[i]) < f64::from(sum) / nf - offset);
                }
            }
        }
    }
}

/// A convex quadrilateral approximating a closed contour, clockwise in the
/// image.
fn quad_from_contour(contour: &[[i32; 2]], config: &DetectConfig) -> Option<[[f64; 2]; 4]> {
    let pts: Vec<[f64; 2]> = contour
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    let n = pts.len();
    if n < 8 {
        return None;
    }
    let eps = config.polygon_accuracy_rate * n as f64;
    // Split the closed contour at the first point and the point farthest
    // from it, then simplify both halves.
    // Squared distances of integer pixels are exact, and order the points
    // as their distances do.
    let d2 = |p: [f64; 2]| (p[0] - pts[0][0]).powi(2) + (p[1] - pts[0][1]).powi(2);
    let far = (0..n)
        .max_by(|&a, &b| d2(pts[a]).total_cmp(&d2(pts[b])))
        .unwrap_or(0);
    if far == 0 {
        return None;
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[far] = true;
    douglas_peucker(&pts, 0, far, eps, &mut keep);
    let second: Vec<usize> = (far..n).chain(std::iter::once(0)).collect();
    dp_indices(&pts, &second, eps, &mut keep);
    let mut poly: Vec<[f64; 2]> = (0..n).filter(|&i| keep[i]).map(|i| pts[i]).collect();
    // The start point may sit in the middle of a side: drop collinear vertices.
    poly = drop_collinear(&poly, eps);
    if poly.len() != 4 {
        return None;
    }
    let quad = [poly[0], poly[1], poly[2], poly[3]];
    let mut sign = 0.0;
    for i in 0..4 {
        let (a, b, c) = (quad[i], quad[(i + 1) % 4], quad[(i + 2) % 4]);
        let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
        if cross == 0.0 || (sign != 0.0 && cross.signum() != sign) {
            return None;
        }
        sign = cross.signum();
        if dist(a, b) < config.min_side_px {
            return None;
        }
    }
    // Clockwise as seen (y down) means positive cross products.
    Some(if sign > 0.0 {
        quad
    } else {
        [quad[0], quad[3], quad[2], quad[1]]
    })
}

fn douglas_peucker(pts: &[[f64; 2]], a: usize, b: usize, eps: f64, keep: &mut [bool]) {
    let idx: Vec<usize> = (a..=b).collect();
    dp_indices(pts, &idx, eps, keep);
}

fn dp_indices(pts: &[[f64; 2]], idx: &[usize], eps: f64, keep: &mut [bool]) {
    if idx.len() < 3 {
        return;
    }
    let (a, b) = (pts[idx[0]], pts[idx[idx.len() - 1]]);
    let (mut best, mut best_d) = (0, -1.0);
    let line = Segment::new(a, b);
    for (k, &i) in idx.iter().enumerate().take(idx.len() - 1).skip(1) {
        let d = line.distance(pts[i]);
        if d > best_d {
            best_d = d;
            best = k;
        }
    }
    if best_d > eps {
        keep[idx[best]] = true;
        dp_indices(pts, &idx[..=best], eps, keep);
        dp_indices(pts, &idx[best..], eps, keep);
    }
}

/// The line through `a` and `b`, its length computed once for the many
/// points measured against it ([`point_line_distance`]'s result exactly).
struct Segment {
    a: [f64; 2],
    dx: f64,
    dy: f64,
    len: f64,
}

impl Segment {
    fn new(a: [f64; 2], b: [f64; 2]) -> Self {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        Segment {
            a,
            dx,
            dy,
            len: dx.hypot(dy),
        }
    }

    fn distance(&self, p: [f64; 2]) -> f64 {
        if self.len == 0.0 {
            return dist(p, self.a);
        }
        ((p[0] - self.a[0]) * self.dy - (p[1] - self.a[1]) * self.dx).abs() / self.len
    }
}

fn point_line_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    if len == 0.0 {
        return dist(p, a);
    }
    ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / len
}

fn drop_collinear(poly: &[[f64; 2]], eps: f64) -> Vec<[f64; 2]> {
    let mut p = poly.to_vec();
    loop {
        let n = p.len();
        if n <= 3 {
            return p;
        }
        let drop =
            (0..n).find(|&i| point_line_distance(p[i], p[(i + n - 1) % n], p[(i + 1) % n]) <= eps);
        match drop {
            Some(i) => {
                p.remove(i);
            }
            None => return p,
        }
    }
}

/// Sub-pixel corners from line fits to the four edges (see the module doc).
fn refine_corners(
    img: &GrayImage,
    lens: Lens,
    quad: [[f64; 2]; 4],
    cells: usize,
    config: &DetectConfig,
) -> Option<[[f64; 2]; 4]> {
    let mut corners = quad;
    for pass in 0..3 {
        let search = if pass == 0 {
            config.edge_search_px
        } else {
            config.edge_search_px.min(2.0)
        };
        // The border cell across an edge is about the shortest side over
        // the number of cells.
        let min_side = (0..4)
            .map(|i| dist(corners[i], corners[(i + 1) % 4]))
            .fold(f64::INFINITY, f64::min);
        let cell_px = min_side / cells as f64;
        let mut lines = [[0.0; 3]; 4];
        for (i, line) in lines.iter_mut().enumerate() {
            *line = fit_edge(img, lens, corners[i], corners[(i + 1) % 4], search, cell_px)?;
        }
        let mut next = corners;
        for i in 0..4 {
            // Corner i is where edge i-1 (into it) meets edge i (out of it).
            next[i] = intersect(lines[(i + 3) % 4], lines[i])?;
        }
        let moved = (0..4)
            .map(|i| dist(next[i], corners[i]))
            .fold(0.0, f64::max);
        // Polygon corners of blurred contours can be several pixels off; a
        // corner that moves by a good part of a side is not a marker corner.
        let side = (0..4)
            .map(|i| dist(corners[i], corners[(i + 1) % 4]))
            .fold(f64::INFINITY, f64::min);
        if moved > (2.0 * config.edge_search_px + 1.0).max(0.15 * side) {
            return None;
        }
        corners = next;
    }
    Some(corners)
}

/// The line `a x + b y = c` (unit normal) through the dark-to-bright step
/// along the side from `p` to `q` (outward normal to the left of travel in a
/// clockwise quad, i.e. `(t_y, -t_x)`).
fn fit_edge(
    img: &GrayImage,
    lens: Lens,
    p: [f64; 2],
    q: [f64; 2],
    search: f64,
    cell_px: f64,
) -> Option<[f64; 3]> {
    let len = dist(p, q);
    if len < 2.0 {
        return None;
    }
    let t = [(q[0] - p[0]) / len, (q[1] - p[1]) / len];
    let nrm = [t[1], -t[0]];
    let stations = ((len / 2.5) as usize).clamp(6, 48);
    let step = 0.5;
    let m = (search / step).round() as i32;
    // How far to either side the dark and bright levels are read: 2.5 px,
    // or less on small markers so as to stay within the border cell and
    // the quiet zone.
    let reach_px = (0.4 * cell_px).clamp(1.0, 2.5);
    let reach = (reach_px / step).round() as i32;
    // Half-width of the difference that finds the step.
    let span = reach.min(2);
    let mut pts: Vec<([f64; 2], f64)> = Vec::with_capacity(stations);
    for s in 0..stations {
        let f = 0.12 + 0.76 * (s as f64 + 0.5) / stations as f64;
        let base = [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])];
        // Samples at offsets (k - pad - m) * step along the outward normal.
        let pad = (2.5 / step) as i32 + 2;
        let profile: Vec<f64> = (-m - pad..=m + pad)
            .map(|k| {
                let o = f64::from(k) * step;
                lens.sample(img, [base[0] + o * nrm[0], base[1] + o * nrm[1]])
            })
            .collect();
        let at = |k: i32| profile[(k + m + pad) as usize];
        // The strongest outward dark-to-bright step (central differences)...
        let (kbest, dbest) = (-m..=m)
            .map(|k| (k, at(k + span) - at(k - span)))
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        if dbest <= 0.0 {
            continue;
        }
        // ...located by the area under the normalised profile between the
        // dark side and the bright side `reach_px` away: for a step at `e`,
        // the integral of `1 - f` from `a` to `b` is `e - a`. Unlike a
        // gradient peak it has no pixel locking, and unlike a level
        // crossing noise does not pull it towards one side.
        let dark = at(kbest - reach);
        let bright = at(kbest + reach);
        if bright - dark < 0.5 * dbest {
            continue;
        }
        let f = |k: i32| (at(k) - dark) / (bright - dark);
        let area: f64 = (kbest - reach..kbest + reach)
            .map(|k| 1.0 - 0.5 * (f(k) + f(k + 1)))
            .sum();
        let off = f64::from(kbest - reach) + area;
        if !(f64::from(kbest - reach)..=f64::from(kbest + reach)).contains(&off) {
            continue;
        }
        let o = off * step;
        pts.push(([base[0] + o * nrm[0], base[1] + o * nrm[1]], dbest));
    }
    if pts.len() < 4 {
        return None;
    }
    // Robust-ish: drop points far from a first fit, refit.
    let mut line = fit_line(&pts)?;
    for _ in 0..2 {
        let res: Vec<f64> = pts
            .iter()
            .map(|(p, _)| (line[0] * p[0] + line[1] * p[1] - line[2]).abs())
            .collect();
        let mut sorted = res.clone();
        sorted.sort_by(f64::total_cmp);
        let med = sorted[sorted.len() / 2];
        let cut = (3.0 * med).max(0.3);
        let kept: Vec<([f64; 2], f64)> = pts
            .iter()
            .zip(&res)
            .filter(|(_, r)| **r <= cut)
            .map(|(p, _)| *p)
            .collect();
        if kept.len() < 4 {
            break;
        }
        line = fit_line(&kept)?;
        pts = kept;
    }
    Some(line)
}

/// Weighted total-least-squares line `a x + b y = c`, `a² + b² = 1`.
fn fit_line(pts: &[([f64; 2], f64)]) -> Option<[f64; 3]> {
    let wsum: f64 = pts.iter().map(|p| p.1).sum();
    if wsum <= 0.0 {
        return None;
    }
    let mx = pts.iter().map(|(p, w)| w * p[0]).sum::<f64>() / wsum;
    let my = pts.iter().map(|(p, w)| w * p[1]).sum::<f64>() / wsum;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (p, w) in pts {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += w * dx * dx;
        sxy += w * dx * dy;
        syy += w * dy * dy;
    }
    // Direction = principal eigenvector; the normal is perpendicular.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (a, b) = (-theta.sin(), theta.cos());
    Some([a, b, a * mx + b * my])
}

fn intersect(l1: [f64; 3], l2: [f64; 3]) -> Option<[f64; 2]> {
    let det = l1[0] * l2[1] - l1[1] * l2[0];
    if det.abs() < 1e-9 {
        return None;
    }
    Some([
        (l1[2] * l2[1] - l1[1] * l2[2]) / det,
        (l1[0] * l2[2] - l1[2] * l2[0]) / det,
    ])
}

/// Sample the cells, threshold, check the border, decode; corners rotated
/// to the marker's order.
fn decode_quad(
    img: &GrayImage,
    lens: Lens,
    dict: &Dictionary,
    corners: [[f64; 2]; 4],
    config: &DetectConfig,
) -> Option<Detection> {
    let n = dict.marker_size();
    let cells = n + 2;
    let s = cells as f64;
    let h = Homography::from_4(&[[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]], &corners)?;
    let sub = 3;
    let mut means = vec![0.0; cells * cells];
    for cy in 0..cells {
        for cx in 0..cells {
            let mut acc = 0.0;
            for j in 0..sub {
                for i in 0..sub {
                    let u = cx as f64 + 0.25 + 0.5 * (i as f64 + 0.5) / sub as f64;
                    let v = cy as f64 + 0.25 + 0.5 * (j as f64 + 0.5) / sub as f64;
                    let [x, y] = h.apply([u, v]);
                    acc += lens.sample(img, [x, y]);
                }
            }
            means[cy * cells + cx] = acc / (sub * sub) as f64;
        }
    }
    let lo = means.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = means.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi - lo < config.min_contrast {
        return None;
    }
    let thr = otsu(&means);
    let white: Vec<bool> = means.iter().map(|&m| m > thr).collect();
    let border_white = (0..cells * cells)
        .filter(|&k| {
            let (x, y) = (k % cells, k / cells);
            x == 0 || y == 0 || x == cells - 1 || y == cells - 1
        })
        .filter(|&k| white[k])
        .count();
    let border_cells = 4 * (cells - 1);
    if border_white as f64 > config.max_border_error_rate * border_cells as f64 {
        return None;
    }
    let inner: Vec<bool> = (0..n * n)
        .map(|k| white[(k / n + 1) * cells + k % n + 1])
        .collect();
    let max_h = (dict.max_correction_bits() as f64 * config.error_correction_rate) as u32;
    let dec = dict.decode_within(&inner, max_h).ok()??;
    // Quarter turns clockwise of the observed grid give the marker: the
    // marker's corner i is the observed corner (i + 4 - rotation) % 4.
    let r = dec.rotation;
    let ordered = std::array::from_fn(|i| corners[(i + 4 - r) % 4]);
    Some(Detection {
        id: dec.id,
        corners: ordered,
        hamming: dec.hamming,
    })
}

/// Otsu's threshold on a few values (between-class variance maximised over
/// the sorted split points).
fn otsu(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let total: f64 = v.iter().sum();
    let (mut best, mut best_var) = (0.5 * (v[0] + v[n - 1]), -1.0);
    let mut left = 0.0;
    for k in 1..n {
        left += v[k - 1];
        let (w0, w1) = (k as f64, (n - k) as f64);
        let (m0, m1) = (left / w0, (total - left) / w1);
        let var = w0 * w1 * (m0 - m1) * (m0 - m1);
        if var > best_var {
            best_var = var;
            best = 0.5 * (v[k - 1] + v[k]);
        }
    }
    best
}

/// The detector's stages one at a time, as [`detect_with_camera`] runs
/// them, for the per-stage benchmark (`benches/detect.rs`). Run in this
/// order on one image they do the detector's work, except that
/// [`detect_with_camera`] skips a quad of the second threshold window that
/// the first one already decoded (so the stages' sum is an upper bound).
pub mod stages {
    use super::{
        DetectConfig, Detection, Dictionary, GrayImage, Lens, decode_quad, integral_image,
        outer_contours, quad_from_contour, refine_corners, threshold,
    };
    use tagtwin_core::Camera;

    /// Integral image and adaptive threshold, one dark mask per window of
    /// `config.threshold_windows`.
    pub fn threshold_masks(img: &GrayImage, config: &DetectConfig) -> Vec<Vec<u8>> {
        let integral = integral_image(img);
        config
            .threshold_windows
            .iter()
            .map(|&win| threshold(img, &integral, win.max(3) | 1, config.threshold_offset))
            .collect()
    }

    /// Outer contours of every mask with a perimeter in the configured
    /// range.
    pub fn contours(
        img: &GrayImage,
        masks: &[Vec<u8>],
        config: &DetectConfig,
    ) -> Vec<Vec<[i32; 2]>> {
        let (w, h) = (img.width as usize, img.height as usize);
        let max_side = w.max(h) as f64;
        let (lo, hi) = (
            config.min_perimeter_rate * max_side,
            config.max_perimeter_rate * max_side,
        );
        masks
            .iter()
            .flat_map(|m| outer_contours(m, w, h, lo / 4.0))
            .filter(|c| (lo..=hi).contains(&(c.len() as f64)))
            .collect()
    }

    /// The convex quadrilaterals among `contours` (polygon fit).
    pub fn quads(contours: &[Vec<[i32; 2]>], config: &DetectConfig) -> Vec<[[f64; 2]; 4]> {
        contours
            .iter()
            .filter_map(|c| quad_from_contour(c, config))
            .collect()
    }

    /// Sub-pixel corners of each quad (edge-line fits, through `camera`'s
    /// lens when given), in ideal pixels.
    pub fn refine(
        img: &GrayImage,
        dict: &Dictionary,
        config: &DetectConfig,
        camera: Option<&Camera>,
        quads: &[[[f64; 2]; 4]],
    ) -> Vec<[[f64; 2]; 4]> {
        let lens = Lens(camera);
        quads
            .iter()
            .filter_map(|q| {
                let ideal = q.map(|p| lens.ideal_of(p));
                refine_corners(img, lens, ideal, dict.marker_size() + 2, config)
            })
            .collect()
    }

    /// Cell sampling, Otsu, border check and decoding of refined corners
    /// (ideal pixels), corners back in image pixels.
    pub fn decode(
        img: &GrayImage,
        dict: &Dictionary,
        config: &DetectConfig,
        camera: Option<&Camera>,
        refined: &[[[f64; 2]; 4]],
    ) -> Vec<Detection> {
        let lens = Lens(camera);
        refined
            .iter()
            .filter_map(|c| {
                let mut d = decode_quad(img, lens, dict, *c, config)?;
                d.corners = d.corners.map(|p| lens.image_of(p));
                Some(d)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests;
