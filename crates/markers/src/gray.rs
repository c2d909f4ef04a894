//! 8-bit grayscale images.

use tagtwin_core::RgbImage;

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
            .map(|p| {
                let y = 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]);
                y.round().clamp(0.0, 255.0) as u8
            })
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
