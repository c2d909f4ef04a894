//! The colour feature of Deyle et al. (section IV-C): a colour histogram
//! of the tagged object (from its database image) against a background
//! histogram accumulated over images of the environment; per pixel the
//! ratio `p(colour | object) / p(colour | background)`.
//!
//! **Colour space.** Hue-saturation bins plus achromatic bins by value
//! ([`ColourBins`]). Hue and saturation of HSV do not change when a
//! surface's brightness is scaled (shading, exposure), so the lit and the
//! shaded side of a red bottle fall into the same bins; value is dropped
//! for chromatic pixels. Where hue is meaningless (low saturation) or
//! unstable (dark pixels) the pixel goes to one of a few grey bins by
//! value instead, so white, grey and black objects remain distinguishable
//! from each other and do not scatter over random hues. Normalized rg
//! chromaticity would also remove brightness, but it is unstable for dark
//! pixels and treats greys as one colour.
//!
//! **Smoothing.** Counts are spread over neighbouring hues (kernel
//! `1/4, 1/2, 1/4`, circular; hue shifts a little with the illuminant and
//! the camera), then Laplace smoothing adds a pseudo-count to every bin, so
//! a colour never seen in the background gives a large but finite ratio.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tagtwin_core::RgbImage;

use crate::VisionError;

/// The binning of colours.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColourBins {
    /// Hue bins over 360 degrees, centred on 0 (red), 360/n, ...
    pub hue_bins: usize,
    /// Saturation bins over `[saturation_min, 1]`.
    pub saturation_bins: usize,
    /// Achromatic bins over value `[0, 1]`.
    pub grey_bins: usize,
    /// Below this saturation a pixel is achromatic.
    pub saturation_min: f64,
    /// Below this value (brightness) a pixel is achromatic.
    pub value_min: f64,
}

impl Default for ColourBins {
    /// 18 hues (20 degrees) x 3 saturations + 4 greys = 58 bins;
    /// achromatic below saturation 0.2 or value 0.15.
    fn default() -> Self {
        ColourBins {
            hue_bins: 18,
            saturation_bins: 3,
            grey_bins: 4,
            saturation_min: 0.2,
            value_min: 0.15,
        }
    }
}

impl ColourBins {
    /// Number of bins.
    pub fn len(&self) -> usize {
        self.hue_bins * self.saturation_bins + self.grey_bins
    }

    /// Whether there are no bins.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn validate(&self) -> Result<(), VisionError> {
        let ok = self.hue_bins > 0
            && self.saturation_bins > 0
            && self.grey_bins > 0
            && (0.0..1.0).contains(&self.saturation_min)
            && (0.0..1.0).contains(&self.value_min);
        if ok {
            Ok(())
        } else {
            Err(VisionError::BadOption(format!(
                "colour bins {self:?}: counts must be positive, thresholds in [0, 1)"
            )))
        }
    }

    /// The bin of an 8-bit RGB colour: `hue · saturation_bins + sat` for
    /// chromatic colours, `hue_bins · saturation_bins + grey` otherwise.
    pub fn bin(&self, rgb: [u8; 3]) -> usize {
        let [r, g, b] = rgb.map(f64::from);
        let max = r.max(g).max(b);
        let min = r.min(g).min(b);
        let v = max / 255.0;
        let s = if max > 0.0 { (max - min) / max } else { 0.0 };
        let chromatic = self.hue_bins * self.saturation_bins;
        if s < self.saturation_min || v < self.value_min {
            let k = ((v * self.grey_bins as f64) as usize).min(self.grey_bins - 1);
            return chromatic + k;
        }
        let d = max - min;
        let h = if max == r {
            ((g - b) / d).rem_euclid(6.0)
        } else if max == g {
            (b - r) / d + 2.0
        } else {
            (r - g) / d + 4.0
        } / 6.0; // [0, 1)
        // Bins centred on 0, 360/n, ... degrees: pure red, green and blue sit
        // in the middle of a bin.
        let hb = ((h * self.hue_bins as f64 + 0.5) as usize) % self.hue_bins;
        let sf = (s - self.saturation_min) / (1.0 - self.saturation_min);
        let sb = ((sf * self.saturation_bins as f64) as usize).min(self.saturation_bins - 1);
        hb * self.saturation_bins + sb
    }
}

/// Raw colour counts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColourHistogram {
    /// The binning.
    pub bins: ColourBins,
    /// Pixels per bin.
    pub counts: Vec<f64>,
}

impl ColourHistogram {
    /// An empty histogram. Errors: bad binning.
    pub fn new(bins: ColourBins) -> Result<Self, VisionError> {
        bins.validate()?;
        Ok(ColourHistogram {
            bins,
            counts: vec![0.0; bins.len()],
        })
    }

    /// Pixels counted.
    pub fn total(&self) -> f64 {
        self.counts.iter().sum()
    }

    /// Count the pixels of `image` (those where `mask` is true, when
    /// given). Errors: a mask of the wrong length.
    pub fn add_image(
        &mut self,
        image: &RgbImage,
        mask: Option<&[bool]>,
    ) -> Result<(), VisionError> {
        let n = image.width as usize * image.height as usize;
        if let Some(m) = mask
            && m.len() != n
        {
            return Err(VisionError::BadOption(format!(
                "mask of {} pixels for a {}x{} image",
                m.len(),
                image.width,
                image.height
            )));
        }
        let bins = self.bins;
        let k = bins.len();
        let counts = image
            .data
            .par_chunks(3 * 4096)
            .enumerate()
            .fold(
                || vec![0.0; k],
                |mut acc, (chunk, px)| {
                    for (i, p) in px.chunks_exact(3).enumerate() {
                        let idx = chunk * 4096 + i;
                        if mask.is_none_or(|m| m[idx]) {
                            acc[bins.bin([p[0], p[1], p[2]])] += 1.0;
                        }
                    }
                    acc
                },
            )
            .reduce(
                || vec![0.0; k],
                |mut a, b| {
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                    a
                },
            );
        self.counts
            .iter_mut()
            .zip(counts)
            .for_each(|(c, x)| *c += x);
        Ok(())
    }

    /// Smoothed probabilities ([`ColourSmoothing`]), summing to 1.
    pub fn probabilities(&self, smoothing: &ColourSmoothing) -> Vec<f64> {
        let b = self.bins;
        let mut c = self.counts.clone();
        if smoothing.hue_neighbours {
            let mut s = c.clone();
            for sat in 0..b.saturation_bins {
                for h in 0..b.hue_bins {
                    let at = |h: usize| self.counts[h * b.saturation_bins + sat];
                    let prev = at((h + b.hue_bins - 1) % b.hue_bins);
                    let next = at((h + 1) % b.hue_bins);
                    s[h * b.saturation_bins + sat] = if b.hue_bins > 2 {
                        0.25 * prev + 0.5 * at(h) + 0.25 * next
                    } else {
                        at(h)
                    };
                }
            }
            c = s;
        }
        let alpha = smoothing.pseudo_count.max(0.0);
        let total: f64 = c.iter().sum::<f64>() + alpha * c.len() as f64;
        if total.is_nan() || total <= 0.0 {
            return vec![1.0 / c.len() as f64; c.len()];
        }
        c.iter().map(|x| (x + alpha) / total).collect()
    }
}

/// How histograms are smoothed into probabilities.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColourSmoothing {
    /// Spread each chromatic bin over its two hue neighbours (1/4 each).
    pub hue_neighbours: bool,
    /// Laplace pseudo-count added to every bin.
    pub pseudo_count: f64,
}

impl Default for ColourSmoothing {
    fn default() -> Self {
        ColourSmoothing {
            hue_neighbours: true,
            pseudo_count: 1.0,
        }
    }
}

/// Which pixels of a database image show the object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObjectPixels<'a> {
    /// Pixels farther than this (RGB Euclidean distance, 0..441) from the
    /// image's border colour (per-channel median of the outermost pixels):
    /// a database photo on a neutral backdrop.
    AwayFromBorder(f64),
    /// Pixels where the mask is true.
    Mask(&'a [bool]),
    /// Every pixel.
    All,
}

impl Default for ObjectPixels<'_> {
    fn default() -> Self {
        ObjectPixels::AwayFromBorder(48.0)
    }
}

/// Fewest object pixels a database image must give.
pub const MIN_OBJECT_PIXELS: usize = 16;

/// The object's colour histogram from its database image. Errors: fewer
/// than [`MIN_OBJECT_PIXELS`] object pixels, a mask of the wrong size.
pub fn object_histogram(
    image: &RgbImage,
    pixels: ObjectPixels<'_>,
    bins: ColourBins,
) -> Result<ColourHistogram, VisionError> {
    let mask: Option<Vec<bool>> = match pixels {
        ObjectPixels::All => None,
        ObjectPixels::Mask(m) => Some(m.to_vec()),
        ObjectPixels::AwayFromBorder(d) => {
            let border = border_colour(image);
            Some(
                image
                    .data
                    .chunks_exact(3)
                    .map(|p| {
                        let e: f64 = (0..3)
                            .map(|c| (f64::from(p[c]) - f64::from(border[c])).powi(2))
                            .sum();
                        e.sqrt() > d
                    })
                    .collect(),
            )
        }
    };
    let mut h = ColourHistogram::new(bins)?;
    h.add_image(image, mask.as_deref())?;
    if (h.total() as usize) < MIN_OBJECT_PIXELS {
        return Err(VisionError::NoObjectPixels {
            found: h.total() as usize,
            needed: MIN_OBJECT_PIXELS,
        });
    }
    Ok(h)
}

/// The background histogram over images of the environment.
pub fn background_histogram(
    images: &[&RgbImage],
    bins: ColourBins,
) -> Result<ColourHistogram, VisionError> {
    let mut h = ColourHistogram::new(bins)?;
    for im in images {
        h.add_image(im, None)?;
    }
    Ok(h)
}

/// Per-channel median of the outermost rows and columns.
pub fn border_colour(image: &RgbImage) -> [u8; 3] {
    let (w, h) = (image.width, image.height);
    let mut ch: [Vec<u8>; 3] = Default::default();
    let mut push = |x: u32, y: u32| {
        if let Some(p) = image.get(x, y) {
            for c in 0..3 {
                ch[c].push(p[c]);
            }
        }
    };
    for x in 0..w {
        push(x, 0);
        push(x, h.saturating_sub(1));
    }
    for y in 0..h {
        push(0, y);
        push(w.saturating_sub(1), y);
    }
    ch.map(|mut v| {
        v.sort_unstable();
        v.get(v.len() / 2).copied().unwrap_or(0)
    })
}

/// `p(colour | object) / p(colour | background)` per bin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColourModel {
    /// The binning.
    pub bins: ColourBins,
    /// `p(colour | object)` per bin.
    pub object: Vec<f64>,
    /// `p(colour | background)` per bin.
    pub background: Vec<f64>,
}

impl ColourModel {
    /// From an object and a background histogram of the same binning.
    pub fn new(
        object: &ColourHistogram,
        background: &ColourHistogram,
        smoothing: &ColourSmoothing,
    ) -> Result<Self, VisionError> {
        if object.bins != background.bins {
            return Err(VisionError::BadOption(
                "object and background histograms have different binnings".into(),
            ));
        }
        if background.total() <= 0.0 {
            return Err(VisionError::BadOption(
                "the background histogram is empty: give at least one environment image".into(),
            ));
        }
        Ok(ColourModel {
            bins: object.bins,
            object: object.probabilities(smoothing),
            background: background.probabilities(smoothing),
        })
    }

    /// The likelihood ratio of a colour.
    pub fn ratio(&self, rgb: [u8; 3]) -> f64 {
        let k = self.bins.bin(rgb);
        self.object[k] / self.background[k]
    }

    /// `(p(colour | object), p(colour | background))` of a colour.
    pub fn probabilities(&self, rgb: [u8; 3]) -> (f64, f64) {
        let k = self.bins.bin(rgb);
        (self.object[k], self.background[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shading_keeps_the_bin() {
        let b = ColourBins::default();
        // A red surface, lit and in shade (brightness scaled by 0.35).
        assert_eq!(b.bin([200, 30, 40]), b.bin([70, 10, 14]));
        // Greys: by value, not hue.
        let grey = b.hue_bins * b.saturation_bins;
        assert_eq!(b.bin([128, 128, 130]), grey + 2);
        assert_eq!(b.bin([250, 250, 250]), grey + 3);
        assert_eq!(b.bin([10, 2, 2]), grey); // too dark for a hue
        // Red, green, blue land in different hues.
        let (r, g, bl) = (b.bin([220, 0, 0]), b.bin([0, 220, 0]), b.bin([0, 0, 220]));
        assert!(r != g && g != bl && r != bl);
        assert_eq!(r / b.saturation_bins, 0);
        assert_eq!(g / b.saturation_bins, 6); // 120 deg / 20
        assert_eq!(bl / b.saturation_bins, 12);
    }

    #[test]
    fn object_pixels_exclude_the_backdrop_and_ratios_are_finite() {
        let mut db = RgbImage::new(40, 30, [235, 235, 235]);
        for y in 10..20 {
            for x in 12..28 {
                db.set(x, y, [200, 20, 30]);
            }
        }
        let bins = ColourBins::default();
        let obj = object_histogram(&db, ObjectPixels::default(), bins).unwrap();
        assert_eq!(obj.total(), 160.0);
        assert_eq!(obj.counts[bins.bin([200, 20, 30])], 160.0);
        let env = RgbImage::new(64, 48, [120, 120, 120]);
        let bg = background_histogram(&[&env], bins).unwrap();
        let m = ColourModel::new(&obj, &bg, &ColourSmoothing::default()).unwrap();
        let red = m.ratio([190, 25, 25]);
        let grey = m.ratio([120, 120, 120]);
        assert!(red.is_finite() && red > 100.0, "{red}");
        assert!(grey < 0.01, "{grey}");
        // A plain backdrop with nothing on it: no object pixels.
        assert!(matches!(
            object_histogram(
                &RgbImage::new(8, 8, [9, 9, 9]),
                ObjectPixels::default(),
                bins
            ),
            Err(VisionError::NoObjectPixels { .. })
        ));
    }
}
