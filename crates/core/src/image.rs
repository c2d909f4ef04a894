//! Camera images in memory: 8-bit RGB colour, 8-bit grayscale (what marker
//! detection works on) and registered depth (16-bit millimetres, 0 = no
//! return), as FORMATS.md's frames folder stores them.

/// An 8-bit RGB image, row-major, `data.len() == 3 * width * height`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `r g b` per pixel, rows top to bottom.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// A `width x height` image filled with `rgb`.
    pub fn new(width: u32, height: u32, rgb: [u8; 3]) -> Self {
        let n = width as usize * height as usize;
        RgbImage {
            width,
            height,
            data: rgb.iter().copied().cycle().take(3 * n).collect(),
        }
    }

    /// The pixel at column `x`, row `y` (`None` outside).
    pub fn get(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        (x < self.width && y < self.height).then(|| {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            [self.data[i], self.data[i + 1], self.data[i + 2]]
        })
    }

    /// Set the pixel at column `x`, row `y`; outside is ignored.
    pub fn set(&mut self, x: u32, y: u32, rgb: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            self.data[i..i + 3].copy_from_slice(&rgb);
        }
    }
}

/// An 8-bit grayscale image, row-major, `data.len() == width * height`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GrayImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// One value per pixel, rows top to bottom.
    pub data: Vec<u8>,
}

/// The luma of one RGB pixel (ITU-R BT.601 weights, as OpenCV's
/// `COLOR_RGB2GRAY`, rounded).
pub fn luma(rgb: [u8; 3]) -> u8 {
    let y = 0.299 * f64::from(rgb[0]) + 0.587 * f64::from(rgb[1]) + 0.114 * f64::from(rgb[2]);
    y.round().clamp(0.0, 255.0) as u8
}

impl GrayImage {
    /// A `width x height` image filled with `value`.
    pub fn new(width: u32, height: u32, value: u8) -> Self {
        GrayImage {
            width,
            height,
            data: vec![value; width as usize * height as usize],
        }
    }

    /// Luma of an RGB image (ITU-R BT.601 weights, as OpenCV's
    /// `COLOR_RGB2GRAY`, rounded).
    pub fn from_rgb(rgb: &RgbImage) -> Self {
        let data = rgb
            .data
            .chunks_exact(3)
            .map(|p| luma([p[0], p[1], p[2]]))
            .collect();
        GrayImage {
            width: rgb.width,
            height: rgb.height,
            data,
        }
    }

    /// The pixel at column `x`, row `y` (`None` outside).
    pub fn get(&self, x: u32, y: u32) -> Option<u8> {
        (x < self.width && y < self.height)
            .then(|| self.data[y as usize * self.width as usize + x as usize])
    }

    /// Set the pixel at column `x`, row `y`; outside is ignored.
    pub fn set(&mut self, x: u32, y: u32, value: u8) {
        if x < self.width && y < self.height {
            self.data[y as usize * self.width as usize + x as usize] = value;
        }
    }

    /// Bilinear interpolation at `(x, y)` (pixel centres at integers),
    /// clamped at the borders.
    pub fn sample(&self, x: f64, y: f64) -> f64 {
        let w = self.width as usize;
        let h = self.height as usize;
        if w == 0 || h == 0 {
            return 0.0;
        }
        let xc = x.clamp(0.0, (w - 1) as f64);
        let yc = y.clamp(0.0, (h - 1) as f64);
        // Non-negative after the clamp: truncation is the floor.
        let x0 = (xc as usize).min(w.saturating_sub(2));
        let y0 = (yc as usize).min(h.saturating_sub(2));
        let x1 = (x0 + 1).min(w - 1);
        let y1 = (y0 + 1).min(h - 1);
        let fx = xc - x0 as f64;
        let fy = yc - y0 as f64;
        let p = |xx: usize, yy: usize| f64::from(self.data[yy * w + xx]);
        let top = p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx;
        let bot = p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx;
        top * (1.0 - fy) + bot * fy
    }
}

/// A depth image registered to a colour image: millimetres along the
/// optical axis (z in `C`), 0 where there is no valid depth.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DepthImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Depth per pixel, mm, rows top to bottom.
    pub data: Vec<u16>,
}

impl DepthImage {
    /// A `width x height` image with no valid depth.
    pub fn empty(width: u32, height: u32) -> Self {
        DepthImage {
            width,
            height,
            data: vec![0; width as usize * height as usize],
        }
    }

    /// Depth in metres at column `x`, row `y`; `None` outside or invalid.
    pub fn depth_m(&self, x: u32, y: u32) -> Option<f64> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let d = self.data[y as usize * self.width as usize + x as usize];
        (d > 0).then(|| f64::from(d) * 1e-3)
    }

    /// Number of pixels with a valid depth.
    pub fn valid_pixels(&self) -> usize {
        self.data.iter().filter(|d| **d > 0).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn get_set_and_depth() {
        let mut im = RgbImage::new(4, 3, [1, 2, 3]);
        assert_eq!(im.get(3, 2), Some([1, 2, 3]));
        im.set(1, 2, [9, 8, 7]);
        assert_eq!(im.get(1, 2), Some([9, 8, 7]));
        assert_eq!(im.get(4, 0), None);
        let mut d = DepthImage::empty(2, 2);
        d.data[3] = 1500;
        assert_eq!(d.depth_m(1, 1), Some(1.5));
        assert_eq!(d.depth_m(0, 0), None);
        assert_eq!(d.valid_pixels(), 1);
    }
}
