//! Camera images in memory: 8-bit RGB colour and registered depth (16-bit
//! millimetres, 0 = no return), as FORMATS.md's frames folder stores them.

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
