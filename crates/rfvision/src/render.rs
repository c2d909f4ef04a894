//! Pictures: heatmaps with the viridis colour map (perceptually uniform,
//! readable in grey and by colour-blind readers), an RSSI image laid out
//! as seen from the device (and its numbers as CSV), and the montage of the fusion's intermediate
//! images as in the paper's Fig. 6.

use tagtwin_core::RgbImage;

use crate::fusion::Fusion;
use crate::rssi_image::RssiImage;

/// Colour of unknown (NaN) cells.
pub const UNKNOWN_RGB: [u8; 3] = [96, 96, 96];

/// Viridis at `t` in `[0, 1]` (clamped): the workspace's one colour map.
pub use tagtwin_core::colourmap::viridis;

/// How values map to `[0, 1]` in a heatmap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HeatScale {
    /// `(v - min) / (max - min)` over the finite values (0 when flat).
    MinMax,
    /// `v / max` (for non-negative values such as likelihoods).
    Max,
    /// `v / (1 + v)`: a likelihood ratio as the probability with equal
    /// priors (1 maps to 0.5).
    Odds,
    /// `(v - lo) / (hi - lo)`.
    Fixed(f64, f64),
}

/// A `width x height` heatmap of row-major `values` (NaN drawn
/// [`UNKNOWN_RGB`]). Missing values (short slice) are unknown.
pub fn heatmap(values: &[f32], width: u32, height: u32, scale: HeatScale) -> RgbImage {
    let finite = values
        .iter()
        .filter(|v| v.is_finite())
        .map(|v| f64::from(*v));
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
        (l.min(v), h.max(v))
    });
    let map = |v: f64| -> f64 {
        match scale {
            HeatScale::MinMax if hi > lo => (v - lo) / (hi - lo),
            HeatScale::MinMax => 0.0,
            HeatScale::Max if hi > 0.0 => v / hi,
            HeatScale::Max => 0.0,
            HeatScale::Odds => v / (1.0 + v),
            HeatScale::Fixed(a, b) if b > a => (v - a) / (b - a),
            HeatScale::Fixed(..) => 0.0,
        }
    };
    let mut img = RgbImage::new(width, height, UNKNOWN_RGB);
    let n = width as usize * height as usize;
    for (k, v) in values.iter().take(n).enumerate() {
        if v.is_finite() {
            let c = viridis(map(f64::from(*v)));
            img.data[3 * k..3 * k + 3].copy_from_slice(&c);
        }
    }
    img
}

/// The normalized RSSI image as a heatmap, `cell_px` pixels per cell, laid
/// out as the device sees it: azimuth decreasing to the right (+y of `D`,
/// the left, is on the left) and elevation increasing upward. Unknown
/// cells are [`UNKNOWN_RGB`].
pub fn render_rssi_image(image: &RssiImage, cell_px: u32) -> RgbImage {
    let s = cell_px.max(1);
    let g = &image.grid;
    let (w, h) = (g.n_az as u32 * s, g.n_el as u32 * s);
    let mut img = RgbImage::new(w, h, UNKNOWN_RGB);
    for j in 0..g.n_el {
        for i in 0..g.n_az {
            let v = image.normalized[j * g.n_az + i];
            if !v.is_finite() {
                continue;
            }
            let c = viridis(v);
            let (x0, y0) = ((g.n_az - 1 - i) as u32 * s, (g.n_el - 1 - j) as u32 * s);
            for y in y0..y0 + s {
                for x in x0..x0 + s {
                    img.set(x, y, c);
                }
            }
        }
    }
    img
}

/// The RSSI image's numbers as CSV (docs/FORMATS.md, "RSSI image CSV"),
/// one row per cell, azimuth fastest:
/// `azimuth_rad,elevation_rad,reads,raw_dbm,smoothed_dbm,normalized`,
/// unknown values as empty cells.
pub fn rssi_image_csv(image: &RssiImage) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("azimuth_rad,elevation_rad,reads,raw_dbm,smoothed_dbm,normalized\n");
    let g = &image.grid;
    let cell = |v: f64| {
        if v.is_finite() {
            v.to_string()
        } else {
            String::new()
        }
    };
    for j in 0..g.n_el {
        for i in 0..g.n_az {
            let k = j * g.n_az + i;
            let _ = writeln!(
                s,
                "{},{},{},{},{},{}",
                g.az_rad(i),
                g.el_rad(j),
                image.counts[k],
                cell(image.raw_dbm[k]),
                cell(image.smoothed_dbm[k]),
                cell(image.normalized[k])
            );
        }
    }
    s
}

/// Draw a ring with a cross (red on a white outline) centred on `(x, y)`.
pub fn mark_pixel(img: &mut RgbImage, x: u32, y: u32, radius: u32) {
    let r = radius.max(3) as i64;
    let (cx, cy) = (i64::from(x), i64::from(y));
    let mut put = |px: i64, py: i64, c: [u8; 3]| {
        if px >= 0 && py >= 0 {
            img.set(px as u32, py as u32, c);
        }
    };
    let arm_len = r as f64 * 0.6;
    let passes: [([u8; 3], f64, i64); 2] = [([255, 255, 255], 1.6, 1), ([230, 20, 20], 0.6, 0)];
    for (c, ring_w, arm_w) in passes {
        for dy in -r - 2..=r + 2 {
            for dx in -r - 2..=r + 2 {
                let d = ((dx * dx + dy * dy) as f64).sqrt();
                let ring = (d - r as f64).abs() <= ring_w;
                let arm = (dx.abs() <= arm_w && (dy.abs() as f64) <= arm_len)
                    || (dy.abs() <= arm_w && (dx.abs() as f64) <= arm_len);
                if ring || arm {
                    put(cx + dx, cy + dy, c);
                }
            }
        }
    }
}

/// Settings of [`montage`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MontageOptions {
    /// Gap between and around panels, pixels.
    pub gap_px: u32,
    /// Colour of the gaps.
    pub background: [u8; 3],
}

impl Default for MontageOptions {
    fn default() -> Self {
        MontageOptions {
            gap_px: 6,
            background: [255, 255, 255],
        }
    }
}

/// The number of panel columns and rows of a montage.
pub fn montage_layout(with_object: bool) -> (u32, u32) {
    if with_object { (4, 2) } else { (3, 2) }
}

/// The montage of Fig. 6: panels of the camera's size in a grid with a
/// gap. Without the object's database image, 3 x 2: input RGB, camera
/// (colour) probability, RSSI probability / depth mask, fused, selected
/// pixel on the RGB. With it, 4 x 2: the object (letterboxed) first and a
/// colour bar last. Colour and RSSI factors are drawn as `L / (1 + L)`
/// (the probability with equal priors), the fused image as `L / max L`.
pub fn montage(
    rgb: &RgbImage,
    fusion: &Fusion,
    object: Option<&RgbImage>,
    opts: &MontageOptions,
) -> RgbImage {
    let (w, h) = (fusion.width, fusion.height);
    let mut panels: Vec<RgbImage> = Vec::new();
    if let Some(o) = object {
        panels.push(letterbox(o, w, h, opts.background));
    }
    panels.push(fit_to(rgb, w, h, opts.background));
    panels.push(heatmap(&fusion.colour, w, h, HeatScale::Odds));
    panels.push(heatmap(&fusion.rssi, w, h, HeatScale::Odds));
    let mut mask = RgbImage::new(w, h, [0, 0, 0]);
    for (k, v) in fusion.depth_valid.iter().enumerate() {
        if *v {
            mask.data[3 * k..3 * k + 3].copy_from_slice(&[255, 255, 255]);
        }
    }
    panels.push(mask);
    let mut fused = heatmap(&fusion.fused, w, h, HeatScale::Max);
    let radius = (w.min(h) / 40).max(4);
    let [sx, sy] = fusion.selected.pixel;
    mark_pixel(&mut fused, sx, sy, radius);
    panels.push(fused);
    let mut sel = fit_to(rgb, w, h, opts.background);
    mark_pixel(&mut sel, sx, sy, radius);
    panels.push(sel);
    if object.is_some() {
        panels.push(colour_bar(w, h, opts.background));
    }
    let (cols, rows) = montage_layout(object.is_some());
    let g = opts.gap_px;
    let (mw, mh) = (cols * w + (cols + 1) * g, rows * h + (rows + 1) * g);
    let mut out = RgbImage::new(mw, mh, opts.background);
    for (i, p) in panels.iter().enumerate() {
        let (c, r) = (i as u32 % cols, i as u32 / cols);
        blit(&mut out, p, g + c * (w + g), g + r * (h + g));
    }
    out
}

fn blit(dst: &mut RgbImage, src: &RgbImage, x0: u32, y0: u32) {
    for y in 0..src.height {
        let (dy, sw) = (y0 + y, src.width as usize);
        if dy >= dst.height {
            break;
        }
        let n = sw.min(dst.width.saturating_sub(x0) as usize);
        let s = 3 * y as usize * sw;
        let d = 3 * (dy as usize * dst.width as usize + x0 as usize);
        dst.data[d..d + 3 * n].copy_from_slice(&src.data[s..s + 3 * n]);
    }
}

/// `src` cropped or padded to `w x h` (same size: a copy).
fn fit_to(src: &RgbImage, w: u32, h: u32, bg: [u8; 3]) -> RgbImage {
    if src.width == w && src.height == h {
        return src.clone();
    }
    let mut out = RgbImage::new(w, h, bg);
    blit(&mut out, src, 0, 0);
    out
}

/// `src` scaled (nearest neighbour, aspect kept) into `w x h`, centred.
fn letterbox(src: &RgbImage, w: u32, h: u32, bg: [u8; 3]) -> RgbImage {
    let mut out = RgbImage::new(w, h, bg);
    if src.width == 0 || src.height == 0 {
        return out;
    }
    let s = (f64::from(w) / f64::from(src.width)).min(f64::from(h) / f64::from(src.height));
    let (tw, th) = (
        ((f64::from(src.width) * s) as u32).max(1),
        ((f64::from(src.height) * s) as u32).max(1),
    );
    let (ox, oy) = ((w - tw.min(w)) / 2, (h - th.min(h)) / 2);
    for y in 0..th.min(h) {
        for x in 0..tw.min(w) {
            let sx = ((f64::from(x) + 0.5) / s) as u32;
            let sy = ((f64::from(y) + 0.5) / s) as u32;
            if let Some(c) = src.get(sx.min(src.width - 1), sy.min(src.height - 1)) {
                out.set(ox + x, oy + y, c);
            }
        }
    }
    out
}

/// A horizontal viridis bar (0 left, 1 right) across the middle of a panel.
fn colour_bar(w: u32, h: u32, bg: [u8; 3]) -> RgbImage {
    let mut out = RgbImage::new(w, h, bg);
    let (x0, x1) = (w / 10, w - w / 10);
    let (y0, y1) = (h * 2 / 5, h * 3 / 5);
    for x in x0..x1 {
        let c = viridis(f64::from(x - x0) / f64::from((x1 - x0).max(2) - 1));
        for y in y0..y1 {
            out.set(x, y, c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_heatmap_scales() {
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(f64::NAN), [68, 1, 84]);
        let v = [0.0f32, 1.0, f32::NAN, 3.0];
        let img = heatmap(&v, 2, 2, HeatScale::Max);
        assert_eq!(img.get(0, 0), Some(viridis(0.0)));
        assert_eq!(img.get(1, 1), Some(viridis(1.0)));
        assert_eq!(img.get(0, 1), Some(UNKNOWN_RGB));
        let img = heatmap(&v, 2, 2, HeatScale::Odds);
        assert_eq!(img.get(1, 0), Some(viridis(0.5)));
    }
}
