//! Bayesian fusion of RSSI, colour and depth (section IV-B/C of Deyle et
//! al., eqs. 1-5). Per pixel, with the features independent given the tag
//! and a uniform prior on its position,
//!
//! `L(x, y) = [p(rssi | tag) / p(rssi | no tag)] · [p(colour | object) /
//! p(colour | background)] · mask(depth)`,
//!
//! and the tag is at `argmax L`, back-projected to 3D with the depth.
//! The paper's eq. 4 writes the denominator as `p(F | tag) + p(F | no
//! tag)`; [`RatioForm::PaperEq4`] computes that form, the default is the
//! likelihood ratio.
//!
//! - RSSI: two histograms of the registered, normalized RSSI value, for
//!   pixels on and off the tagged object, learned from labelled examples
//!   ([`RssiModel::train`]; the paper used 60 hand-labelled observations,
//!   its Fig. 5). The ratio is interpolated linearly between bin centres,
//!   so it varies smoothly with the RSSI and ties between pixels are rare.
//!   Pixels whose bearing was not scanned (NaN) get ratio 1.
//! - Colour: [`crate::colour::ColourModel`].
//! - Depth: pixels without a valid depth get 0 (the paper's laser mask),
//!   so the selected pixel always has a 3D point.
//!
//! Ties of `L` go to the pixel with the stronger registered RSSI (when the
//! RSSI term is used), then to the first in row-major order.

use nalgebra::Point3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tagtwin_core::{Camera, DepthImage, Pose, RgbImage};

use crate::VisionError;
use crate::colour::ColourModel;
use crate::register::{check_size, point_in_camera};

/// Version of the RSSI model's JSON.
pub const RSSI_MODEL_VERSION: u32 = 1;

/// `p(rssi | tag)` and `p(rssi | no tag)` as histograms over the
/// normalized registered RSSI in `[0, 1]` (Fig. 5 of the paper).
/// Serialized as JSON by the CLI (`fuse train`).
///
/// Each labelled example counts once per class: its on-object pixels form
/// a histogram normalized to 1, and so do its off-object pixels, so a
/// large object or image does not outweigh the others and both classes
/// stand on the same footing. Laplace smoothing adds
/// `pseudo_examples` uniform examples to each class: `p(k) = (c_k + a/B) /
/// (sum c + a)`. (With raw pixel counts and a pseudo-count per bin, a bin
/// empty in both classes would get the ratio `N_off / N_on` instead of 1.)
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RssiModel {
    /// [`RSSI_MODEL_VERSION`].
    pub version: u32,
    /// Bins over `[0, 1]`.
    pub bins: usize,
    /// Uniform pseudo-examples added to each class.
    pub pseudo_examples: f64,
    /// Labelled examples trained on.
    pub examples: usize,
    /// On-object histogram summed over examples (each sums to 1).
    pub counts_on: Vec<f64>,
    /// Off-object histogram summed over examples.
    pub counts_off: Vec<f64>,
    /// On-object pixels used.
    pub pixels_on: u64,
    /// Off-object pixels used.
    pub pixels_off: u64,
    /// `p(rssi | tag)` per bin (smoothed, sums to 1).
    pub p_on: Vec<f64>,
    /// `p(rssi | no tag)` per bin.
    pub p_off: Vec<f64>,
}

/// Settings of [`RssiModel::train`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RssiTrainOptions {
    /// Bins over `[0, 1]` (default 16).
    pub bins: usize,
    /// Uniform pseudo-examples added to each class (default 1).
    pub pseudo_examples: f64,
}

impl Default for RssiTrainOptions {
    fn default() -> Self {
        RssiTrainOptions {
            bins: 16,
            pseudo_examples: 1.0,
        }
    }
}

/// One labelled example: a registered, normalized RSSI image and the mask
/// of the tagged object's pixels (same length, row-major).
pub type RssiExample<'a> = (&'a [f32], &'a [bool]);

impl RssiModel {
    /// Learn the two histograms from labelled examples (see the type's
    /// doc). Pixels with NaN RSSI are skipped; an example without on- (or
    /// off-) object pixels adds to the other class only. Errors: no
    /// example, mismatched lengths, no pixel on (or off) an object in all
    /// examples, bad options.
    pub fn train(
        examples: &[RssiExample<'_>],
        opts: &RssiTrainOptions,
    ) -> Result<Self, VisionError> {
        let ok = opts.pseudo_examples >= 0.0 && opts.pseudo_examples.is_finite();
        if opts.bins < 2 || !ok {
            return Err(VisionError::BadOption(format!(
                "RSSI model: {} bins (need >= 2), {} pseudo-examples (need >= 0)",
                opts.bins, opts.pseudo_examples
            )));
        }
        if examples.is_empty() {
            return Err(VisionError::NoTrainingData("no labelled example".into()));
        }
        let b = opts.bins;
        let mut on = vec![0.0; b];
        let mut off = vec![0.0; b];
        let (mut pixels_on, mut pixels_off) = (0u64, 0u64);
        for (i, (rssi, mask)) in examples.iter().enumerate() {
            if rssi.len() != mask.len() {
                return Err(VisionError::BadOption(format!(
                    "example {i}: {} RSSI pixels but a mask of {}",
                    rssi.len(),
                    mask.len()
                )));
            }
            let mut h_on = vec![0u64; b];
            let mut h_off = vec![0u64; b];
            for (r, m) in rssi.iter().zip(mask.iter()) {
                if r.is_finite() {
                    let k = bin_of(*r, b);
                    if *m {
                        h_on[k] += 1;
                    } else {
                        h_off[k] += 1;
                    }
                }
            }
            for (h, acc, px) in [
                (&h_on, &mut on, &mut pixels_on),
                (&h_off, &mut off, &mut pixels_off),
            ] {
                let n: u64 = h.iter().sum();
                *px += n;
                if n > 0 {
                    acc.iter_mut()
                        .zip(h)
                        .for_each(|(a, c)| *a += *c as f64 / n as f64);
                }
            }
        }
        if pixels_on == 0 || pixels_off == 0 {
            return Err(VisionError::NoTrainingData(
                "the examples need pixels both on and off the tagged object with a registered RSSI"
                    .into(),
            ));
        }
        let mut m = Self::from_counts(on, off, opts.pseudo_examples, examples.len());
        m.pixels_on = pixels_on;
        m.pixels_off = pixels_off;
        Ok(m)
    }

    /// A model from per-bin counts of each class (e.g. to merge
    /// trainings), smoothed with `pseudo_examples` uniform examples.
    pub fn from_counts(on: Vec<f64>, off: Vec<f64>, pseudo_examples: f64, examples: usize) -> Self {
        let smooth = |c: &[f64]| {
            let a = pseudo_examples.max(0.0);
            let t: f64 = c.iter().sum::<f64>() + a;
            let b = c.len() as f64;
            c.iter()
                .map(|x| if t > 0.0 { (x + a / b) / t } else { 1.0 / b })
                .collect::<Vec<f64>>()
        };
        RssiModel {
            version: RSSI_MODEL_VERSION,
            bins: on.len(),
            pseudo_examples,
            examples,
            p_on: smooth(&on),
            p_off: smooth(&off),
            counts_on: on,
            counts_off: off,
            pixels_on: 0,
            pixels_off: 0,
        }
    }

    /// An untrained stand-in: `p(rssi | tag) = 2 rssi`, `p(rssi | no tag)`
    /// uniform, i.e. the ratio rises linearly from 0 to 2 over the image.
    /// Weak against colour; train a model for real use.
    pub fn linear_prior(bins: usize) -> Self {
        let bins = bins.max(2);
        let on: Vec<f64> = (0..bins)
            .map(|k| 2.0 * (k as f64 + 0.5) / bins as f64 / bins as f64)
            .collect();
        let off = vec![1.0 / bins as f64; bins];
        RssiModel {
            version: RSSI_MODEL_VERSION,
            bins,
            pseudo_examples: 0.0,
            examples: 0,
            counts_on: vec![0.0; bins],
            counts_off: vec![0.0; bins],
            pixels_on: 0,
            pixels_off: 0,
            p_on: on,
            p_off: off,
        }
    }

    /// `(p(rssi | tag), p(rssi | no tag))` at `rssi`, interpolated
    /// linearly between bin centres (clamped at the end bins); `None` for
    /// NaN.
    pub fn densities(&self, rssi: f32) -> Option<(f64, f64)> {
        if !rssi.is_finite() {
            return None;
        }
        let n = self.bins;
        let f = (f64::from(rssi).clamp(0.0, 1.0) * n as f64 - 0.5).clamp(0.0, (n - 1) as f64);
        let i = (f.floor() as usize).min(n - 1);
        let j = (i + 1).min(n - 1);
        let t = f - i as f64;
        let lerp = |v: &[f64]| v[i] + t * (v[j] - v[i]);
        Some((lerp(&self.p_on), lerp(&self.p_off)))
    }

    /// The likelihood ratio at `rssi` (1 for NaN: no information).
    pub fn ratio(&self, rssi: f32) -> f64 {
        self.densities(rssi).map_or(1.0, |(a, b)| a / b)
    }

    /// Check a deserialized model. Errors: wrong version, inconsistent
    /// lengths, densities that are not positive and finite.
    pub fn validate(&self) -> Result<(), VisionError> {
        let bad = |why: String| Err(VisionError::BadModel(why));
        if self.version != RSSI_MODEL_VERSION {
            return bad(format!(
                "version {} (this build reads {RSSI_MODEL_VERSION})",
                self.version
            ));
        }
        if self.bins < 2
            || [&self.p_on, &self.p_off, &self.counts_on, &self.counts_off]
                .iter()
                .any(|v| v.len() != self.bins)
        {
            return bad(format!(
                "bins = {} but p_on, p_off, counts_on, counts_off have {}, {}, {}, {} entries",
                self.bins,
                self.p_on.len(),
                self.p_off.len(),
                self.counts_on.len(),
                self.counts_off.len()
            ));
        }
        if self
            .p_on
            .iter()
            .chain(&self.p_off)
            .any(|p| !(p.is_finite() && *p > 0.0))
        {
            return bad(
                "densities must be positive and finite (train with a pseudo-count > 0)".into(),
            );
        }
        Ok(())
    }

    /// The model as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// A model from JSON, validated ([`Self::validate`]).
    /// A UTF-8 byte-order mark is skipped; an empty text says so.
    pub fn from_json(text: &str) -> Result<Self, VisionError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        if text.trim().is_empty() {
            return Err(VisionError::BadModel(
                "the file is empty (write it with `tagtwin fuse train`)".into(),
            ));
        }
        let m: RssiModel = serde_json::from_str(text).map_err(|e| {
            VisionError::BadModel(format!("line {} column {}: {e}", e.line(), e.column()))
        })?;
        m.validate()?;
        Ok(m)
    }
}

fn bin_of(r: f32, bins: usize) -> usize {
    ((f64::from(r).clamp(0.0, 1.0) * bins as f64) as usize).min(bins - 1)
}

/// Whether a term enters the product.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Term {
    /// Use it.
    #[default]
    Use,
    /// Leave it out (ratio 1), e.g. "without the RSSI image".
    Ignore,
}

/// The per-feature factor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RatioForm {
    /// `p(F | tag) / p(F | no tag)`.
    #[default]
    LikelihoodRatio,
    /// `p(F | tag) / (p(F | tag) + p(F | no tag))`, eqs. 4-5 as printed.
    PaperEq4,
}

impl RatioForm {
    fn apply(self, on: f64, off: f64) -> f64 {
        match self {
            RatioForm::LikelihoodRatio => on / off,
            RatioForm::PaperEq4 => on / (on + off),
        }
    }
}

/// Settings of [`fuse`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FusionOptions {
    /// The RSSI term.
    pub rssi: Term,
    /// The colour term.
    pub colour: Term,
    /// The form of each factor.
    pub ratio: RatioForm,
    /// The runner-up is the highest other peak of `L` whose peak pixel is
    /// farther than this from the selected one, pixels (for
    /// [`Selection::margin_ln`]).
    pub runner_up_radius_px: f64,
}

impl Default for FusionOptions {
    fn default() -> Self {
        FusionOptions {
            rssi: Term::Use,
            colour: Term::Use,
            ratio: RatioForm::LikelihoodRatio,
            runner_up_radius_px: 20.0,
        }
    }
}

/// What [`fuse`] looks at. All images share the camera's size.
#[derive(Clone, Copy, Debug)]
pub struct FusionInput<'a> {
    /// The colour image.
    pub rgb: &'a RgbImage,
    /// The registered depth image (z in `C`, mm; 0 = none).
    pub depth: &'a DepthImage,
    /// The registered, normalized RSSI image of the tag
    /// ([`crate::register::Registration::registered_rssi`]); needed when
    /// the RSSI term is used.
    pub registered_rssi: Option<&'a [f32]>,
    /// The camera (intrinsics and `T_DC`).
    pub camera: &'a Camera,
    /// `T_WD`, the device in the world, for the world point.
    pub world_from_device: Option<&'a Pose>,
}

/// The models of the terms; a term that is used needs its model.
#[derive(Clone, Copy, Debug, Default)]
pub struct FusionModels<'a> {
    /// The RSSI model.
    pub rssi: Option<&'a RssiModel>,
    /// The object's colour model.
    pub colour: Option<&'a ColourModel>,
}

/// The selected pixel and its 3D point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// Column and row.
    pub pixel: [u32; 2],
    /// Depth there, m (z in `C`).
    pub depth_m: f64,
    /// The point in `C`, m.
    pub point_in_camera: [f64; 3],
    /// The point in `D`, m.
    pub point_in_device: [f64; 3],
    /// The point in `W`, m, when `T_WD` was given.
    pub point_in_world: Option<[f64; 3]>,
    /// `ln L` at the pixel.
    pub score_ln: f64,
    /// `ln L` of the selected pixel minus that of the runner-up peak (the
    /// highest other peak of `L`, a different 8-connected hill, beyond the
    /// runner-up radius; `None` when there is none): near 0 means
    /// ambiguous, as colour alone is with two objects of the same colour.
    pub margin_ln: Option<f64>,
    /// The runner-up peak's pixel.
    pub runner_up: Option<[u32; 2]>,
}

/// The fused images (row-major, the camera's size) and the selection.
#[derive(Clone, Debug, PartialEq)]
pub struct Fusion {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// The colour factor per pixel ("camera probability image"); 1 when
    /// the term is ignored.
    pub colour: Vec<f32>,
    /// The RSSI factor per pixel ("RSSI probability image"); 1 when
    /// ignored or not scanned.
    pub rssi: Vec<f32>,
    /// Valid depth per pixel (the mask).
    pub depth_valid: Vec<bool>,
    /// `colour · rssi · mask`.
    pub fused: Vec<f32>,
    /// The maximum-likelihood pixel.
    pub selected: Selection,
    /// The options used.
    pub options: FusionOptions,
}

/// Fuse the features of one tag (eq. 5) and pick its pixel and 3D point.
///
/// Errors: images of different sizes than the camera, no valid depth, a
/// used term without its model or input, a registered RSSI image of the
/// wrong length.
pub fn fuse(
    input: &FusionInput<'_>,
    models: &FusionModels<'_>,
    opts: &FusionOptions,
) -> Result<Fusion, VisionError> {
    let cam = input.camera;
    let (w, h) = (cam.width, cam.height);
    check_size("colour image", (w, h), (input.rgb.width, input.rgb.height))?;
    check_size(
        "depth image",
        (w, h),
        (input.depth.width, input.depth.height),
    )?;
    let n = w as usize * h as usize;
    let rssi_in = match opts.rssi {
        Term::Ignore => None,
        Term::Use => {
            let r = input.registered_rssi.ok_or(VisionError::MissingTerm(
                "the RSSI term needs a registered RSSI image",
            ))?;
            if r.len() != n {
                return Err(VisionError::BadOption(format!(
                    "registered RSSI image of {} pixels for a {w}x{h} camera",
                    r.len()
                )));
            }
            let m = models.rssi.ok_or(VisionError::MissingTerm(
                "the RSSI term needs an RSSI model",
            ))?;
            m.validate()?;
            Some((r, m))
        }
    };
    let colour_model = match opts.colour {
        Term::Ignore => None,
        Term::Use => Some(models.colour.ok_or(VisionError::MissingTerm(
            "the colour term needs a colour model",
        ))?),
    };
    if input.depth.valid_pixels() == 0 {
        return Err(VisionError::NoValidDepth);
    }

    // Per-bin colour factors, looked up per pixel.
    let colour_lut: Option<Vec<f64>> = colour_model.map(|m| {
        m.object
            .iter()
            .zip(&m.background)
            .map(|(a, b)| opts.ratio.apply(*a, *b))
            .collect()
    });
    let mut colour = vec![1.0f32; n];
    let mut rssi = vec![1.0f32; n];
    let mut fused = vec![0.0f32; n];
    let depth_valid: Vec<bool> = input.depth.data.iter().map(|d| *d > 0).collect();
    let wu = w as usize;
    colour
        .par_chunks_mut(wu)
        .zip(rssi.par_chunks_mut(wu))
        .zip(fused.par_chunks_mut(wu))
        .enumerate()
        .for_each(|(row, ((c_row, r_row), f_row))| {
            for x in 0..wu {
                let k = row * wu + x;
                let c = match (&colour_lut, colour_model) {
                    (Some(lut), Some(m)) => {
                        let p = &input.rgb.data[3 * k..3 * k + 3];
                        lut[m.bins.bin([p[0], p[1], p[2]])]
                    }
                    _ => 1.0,
                };
                let r = match rssi_in {
                    Some((img, m)) => m
                        .densities(img[k])
                        .map_or(1.0, |(a, b)| opts.ratio.apply(a, b)),
                    None => 1.0,
                };
                c_row[x] = c as f32;
                r_row[x] = r as f32;
                f_row[x] = if depth_valid[k] { (c * r) as f32 } else { 0.0 };
            }
        });

    // Ties of L go to the stronger registered RSSI (the pixel nearest the
    // RSSI peak on a plateau of L), then to the first pixel.
    let tie_break = rssi_in.map(|(img, _)| img);
    let best = argmax(&fused, &depth_valid, tie_break).ok_or(VisionError::NoValidDepth)?;
    let (bx, by) = ((best % wu) as u32, (best / wu) as u32);
    let runner = runner_up(&fused, &depth_valid, wu, best, opts.runner_up_radius_px);
    let z = f64::from(input.depth.data[best]) * 1e-3;
    let p_c = point_in_camera(cam, f64::from(bx), f64::from(by), z);
    let p_d = cam.device_from_camera * Point3::from(p_c);
    let p_w = input.world_from_device.map(|t| t * p_d);
    let score = f64::from(fused[best]).ln();
    let selected = Selection {
        pixel: [bx, by],
        depth_m: z,
        point_in_camera: p_c,
        point_in_device: [p_d.x, p_d.y, p_d.z],
        point_in_world: p_w.map(|p| [p.x, p.y, p.z]),
        score_ln: score,
        margin_ln: runner.map(|k| score - f64::from(fused[k]).ln()),
        runner_up: runner.map(|k| [(k % wu) as u32, (k / wu) as u32]),
    };
    Ok(Fusion {
        width: w,
        height: h,
        colour,
        rssi,
        depth_valid,
        fused,
        selected,
        options: *opts,
    })
}

/// Index of the largest value among valid pixels (ties: the larger
/// `tie_break`, then the first index), in parallel over chunks.
fn argmax(values: &[f32], valid: &[bool], tie_break: Option<&[f32]>) -> Option<usize> {
    const CHUNK: usize = 16384;
    let key = |k: usize| {
        let t = tie_break.map_or(0.0, |t| t[k]);
        (values[k], if t.is_finite() { t } else { f32::NEG_INFINITY })
    };
    // Is `a` better than `b`?
    let better = |a: usize, b: usize| {
        let (ka, kb) = (key(a), key(b));
        ka.0 > kb.0 || ka.0 == kb.0 && (ka.1 > kb.1 || ka.1 == kb.1 && a < b)
    };
    values
        .par_chunks(CHUNK)
        .enumerate()
        .filter_map(|(c, chunk)| {
            let mut best: Option<usize> = None;
            for (i, v) in chunk.iter().enumerate() {
                let k = c * CHUNK + i;
                if valid[k] && v.is_finite() && best.is_none_or(|b| better(k, b)) {
                    best = Some(k);
                }
            }
            best
        })
        .reduce_with(|a, b| if better(b, a) { b } else { a })
}

/// The runner-up of `best`: the highest peak of `values` (over valid
/// pixels, 8-connected) other than the one holding `best`, whose peak pixel
/// is farther than `radius_px` from it. Peaks are found by flooding the
/// image from the top down, level by level (equal values together, so a
/// plateau is one peak); a peak is where a new component is born.
fn runner_up(
    values: &[f32],
    valid: &[bool],
    width: usize,
    best: usize,
    radius_px: f64,
) -> Option<usize> {
    let n = values.len();
    // Sort keys: descending value (order-preserving bits, inverted) in the
    // high half, ascending index in the low half.
    let mut keys: Vec<u64> = (0..n)
        .filter(|k| valid[*k] && values[*k].is_finite())
        .map(|k| {
            let b = values[k].to_bits();
            let ordered = if b >> 31 == 1 { !b } else { b | 1 << 31 };
            (u64::from(!ordered) << 32) | k as u64
        })
        .collect();
    // Only the top of the order is usually needed: sort a prefix, and grow
    // it (4x) when the flood reaches its end without an answer.
    let len = keys.len();
    let mut parent = vec![NONE; n];
    let mut peak = vec![NONE; n];
    let mut prefix = (len / 64).max(4096).min(len);
    loop {
        if prefix < len {
            keys.select_nth_unstable(prefix);
        }
        keys[..prefix].par_sort_unstable();
        let order: Vec<u32> = keys[..prefix].iter().map(|k| *k as u32).collect();
        let complete = prefix == len;
        match flood(
            values,
            width,
            &order,
            complete,
            best,
            radius_px,
            &mut parent,
            &mut peak,
        ) {
            Flood::Found(p) => return Some(p),
            Flood::NotFound => return None,
            Flood::NeedMore => {
                for k in &order {
                    parent[*k as usize] = NONE;
                    peak[*k as usize] = NONE;
                }
                prefix = (prefix * 4).min(len);
            }
        }
    }
}

const NONE: u32 = u32::MAX;

enum Flood {
    Found(usize),
    NotFound,
    NeedMore,
}

fn find(parent: &mut [u32], mut k: u32) -> u32 {
    while parent[k as usize] != k {
        let p = parent[k as usize];
        parent[k as usize] = parent[p as usize];
        k = p;
    }
    k
}

/// Flood `order` (pixels by descending value) level by level; see
/// [`runner_up`]. `complete`: `order` holds every valid pixel.
fn flood(
    values: &[f32],
    width: usize,
    order: &[u32],
    complete: bool,
    best: usize,
    radius_px: f64,
    parent: &mut [u32],
    peak: &mut [u32],
) -> Flood {
    let height = values.len() / width.max(1);
    let (bx, by) = ((best % width) as f64, (best / width) as f64);
    let r2 = radius_px.max(0.0).powi(2);
    let mut i = 0;
    while i < order.len() {
        let v = values[order[i] as usize];
        let mut j = i;
        while j < order.len() && values[order[j] as usize] == v {
            let k = order[j];
            parent[k as usize] = k;
            peak[k as usize] = k;
            j += 1;
        }
        if j == order.len() && !complete {
            // This level may go on past the prefix.
            return Flood::NeedMore;
        }
        for &k in &order[i..j] {
            let (x, y) = ((k as usize % width) as i64, (k as usize / width) as i64);
            for dy in -1..=1i64 {
                for dx in -1..=1i64 {
                    let (nx, ny) = (x + dx, y + dy);
                    if (dx, dy) == (0, 0)
                        || nx < 0
                        || ny < 0
                        || nx >= width as i64
                        || ny >= height as i64
                    {
                        continue;
                    }
                    let q = (ny as usize * width + nx as usize) as u32;
                    if parent[q as usize] == NONE {
                        continue;
                    }
                    let (ra, rb) = (find(parent, k), find(parent, q));
                    if ra != rb {
                        // Keep the higher (earlier in order) peak.
                        let (pa, pb) = (peak[ra as usize], peak[rb as usize]);
                        let keep_a = values[pa as usize] > values[pb as usize]
                            || values[pa as usize] == values[pb as usize] && pa < pb;
                        parent[rb as usize] = ra;
                        peak[ra as usize] = if keep_a { pa } else { pb };
                    }
                }
            }
        }
        // Components born at this level: their peak has this value.
        let best_root = (parent[best] != NONE).then(|| find(parent, best as u32));
        let mut born: Option<u32> = None;
        for &k in &order[i..j] {
            let r = find(parent, k);
            let p = peak[r as usize];
            if Some(r) == best_root || values[p as usize] != v {
                continue;
            }
            let (px, py) = ((p as usize % width) as f64, (p as usize / width) as f64);
            if (px - bx).powi(2) + (py - by).powi(2) > r2 && born.is_none_or(|b| p < b) {
                born = Some(p);
            }
        }
        if let Some(p) = born {
            return Flood::Found(p as usize);
        }
        i = j;
    }
    if complete {
        Flood::NotFound
    } else {
        Flood::NeedMore
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_counts_and_serde_round_trip() {
        // Two 4-pixel examples: on-object pixels bright, off dark.
        let r1 = [0.92f32, 0.95, 0.1, f32::NAN];
        let m1 = [true, true, false, true];
        let r2 = [0.2f32, 0.85, 0.05, 0.3];
        let m2 = [false, true, false, false];
        let model = RssiModel::train(
            &[(&r1, &m1), (&r2, &m2)],
            &RssiTrainOptions {
                bins: 10,
                pseudo_examples: 1.0,
            },
        )
        .unwrap();
        assert_eq!((model.pixels_on, model.pixels_off), (3, 4));
        // Per example: example 1 has both on pixels in bin 9 (1.0), example
        // 2 its one in bin 8 (1.0); off: example 1 bin 1 (1.0), example 2
        // bins 2, 0, 3 (1/3 each).
        assert_eq!(model.counts_on[9], 1.0);
        assert_eq!(model.counts_on[8], 1.0);
        assert_eq!(model.counts_off[1], 1.0);
        assert!((model.counts_off[0] - 1.0 / 3.0).abs() < 1e-12);
        // Smoothed: (1 + 0.1) / (2 + 1) on, (0 + 0.1) / (2 + 1) off at bin 9.
        assert!((model.p_on[9] - 1.1 / 3.0).abs() < 1e-12);
        assert!((model.p_off[9] - 0.1 / 3.0).abs() < 1e-12);
        assert!((model.ratio(0.97) - 11.0).abs() < 1e-9);
        assert!(model.ratio(0.05) < 1.0);
        // A bin empty in both classes is neutral.
        assert!((model.ratio(0.55) - 1.0).abs() < 1e-12);
        assert_eq!(model.ratio(f32::NAN), 1.0);
        let back = RssiModel::from_json(&model.to_json()).unwrap();
        assert_eq!(back, model);
        let mut broken = model.clone();
        broken.p_on.pop();
        assert!(matches!(
            RssiModel::from_json(&broken.to_json()),
            Err(VisionError::BadModel(_))
        ));
        assert!(matches!(
            RssiModel::train(&[], &RssiTrainOptions::default()),
            Err(VisionError::NoTrainingData(_))
        ));
    }
}
