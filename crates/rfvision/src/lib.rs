//! # tagtwin-rfvision
//!
//! RF vision after Deyle, Nguyen, Reynolds and Kemp, "RF Vision: RFID
//! Receive Signal Strength Indicator (RSSI) Images for Sensor Fusion and
//! Mobile Manipulation" (IROS 2009), sections III-V: a robot pans and tilts
//! an antenna, the RSSI of one tag over bearings forms an image, which is
//! fused with a camera image and a range sensor (here a registered depth
//! image) to pick the tagged object in 3D.
//!
//! - [`mod@rssi_image`]: RSSI images over an (azimuth, elevation) grid in the
//!   device frame `D`, missing bearings handled, Gaussian smoothing by
//!   normalized convolution, scaled to `[0, 1]`; all tags at once.
//! - [`fit`] and [`bearing`]: eq. 6 fitted by Levenberg-Marquardt to RSSI
//!   against pan per antenna, with standard errors, trust checks and the
//!   antennas combined: a bearings.csv row per tag.
//! - [`register`]: camera pixels to bearings and back (intrinsics,
//!   distortion, `T_DC`, parallax removed with depth); an RSSI image
//!   resampled into the camera image.
//! - [`colour`] and [`fusion`]: the likelihood ratios of eqs. 1-5 (RSSI
//!   histograms learned from labelled examples, object against background
//!   colour histograms, the depth mask), the maximum-likelihood pixel and
//!   its 3D point in `C`, `D` and `W`.
//! - [`render`]: heatmaps and the montage of the paper's Fig. 6.
//! - [`synthetic`]: deterministic scans and camera scenes for tests,
//!   benchmarks and examples.
//!
//! Pure: no file IO, clock or randomness (tagtwin-io reads and writes the
//! files, the CLI glues). Angles are radians, RSSI dBm, distances metres.
//!
//! ```
//! use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
//! use tagtwin_core::{Antenna, Device, Epc, Read, ReadLog, TagId};
//! use tagtwin_rfvision::bearing::{estimate_bearings, BearingOptions};
//! use tagtwin_rfvision::rssi_image::{rssi_images, RssiImageOptions};
//!
//! // One pan/tilt antenna, boresight along +x of D at rest.
//! let antenna = Antenna {
//!     device_from_antenna: Isometry3::from_parts(
//!         Translation3::new(0.0, 0.0, 1.0),
//!         UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
//!     ),
//!     ..Antenna::default()
//! };
//! let device = Device { antennas: vec![antenna], ..Device::default() };
//!
//! // A tag 20 degrees to the left: RSSI falls off with the angle off boresight.
//! let epc: Epc = "e200aa01".parse().unwrap();
//! let mut log = ReadLog::new();
//! for pan_deg in (-60..=60).step_by(3) {
//!     for tilt_deg in [-10, 0, 10] {
//!         let (p, t) = ((pan_deg as f64).to_radians(), (tilt_deg as f64).to_radians());
//!         let off = ((p - 0.35).powi(2) + t * t).sqrt();
//!         let mut r = Read::new(0.0, TagId(0));
//!         r.pan_rad = Some(p);
//!         r.tilt_rad = Some(t);
//!         r.rssi_dbm = Some(-50.0 - 20.0 * off * off);
//!         log.push(&epc, r);
//!     }
//! }
//!
//! let images = rssi_images(&log, &device, &RssiImageOptions::default()).unwrap();
//! let (az, _el, _dbm) = images.images[0].peak().unwrap();
//! assert!((az - 0.35).abs() < 2f64.to_radians());
//!
//! let bearings = estimate_bearings(&log, &device, &BearingOptions::default()).unwrap();
//! let az = bearings[0].azimuth_rad.unwrap();
//! assert!((az - 0.35).abs() < 1e-3, "{:?}", bearings[0].note);
//! ```

pub mod angles;
pub mod bearing;
pub mod colour;
pub mod fit;
pub mod fusion;
pub mod register;
pub mod render;
pub mod rssi_image;
pub mod smooth;
pub mod synthetic;

use tagtwin_core::Epc;

pub use bearing::{
    BearingEstimate, BearingOptions, BearingStatus, estimate_bearing, estimate_bearings,
};
pub use colour::{ColourBins, ColourHistogram, ColourModel, ColourSmoothing, ObjectPixels};
pub use fit::{FitOptions, Gaussian, GaussianFit, fit_gaussian, fit_gaussian_auto};
pub use fusion::{
    Fusion, FusionInput, FusionModels, FusionOptions, RatioForm, RssiModel, RssiTrainOptions,
    Selection, Term, fuse,
};
pub use register::{RegisterOptions, Registration, registered_rssi};
pub use render::{MontageOptions, heatmap, montage, render_rssi_image};
pub use rssi_image::{
    Aggregate, BearingGrid, Coverage, NoRead, RssiImage, RssiImageOptions, RssiImageSet,
    rssi_image, rssi_images,
};

/// Why an RF-vision step cannot run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum VisionError {
    /// No read carries `pan_rad` or `tilt_rad`.
    #[error(
        "the scan has no read with pan_rad/tilt_rad: RSSI images and bearings need a pan/tilt scan (reads.csv columns pan_rad, tilt_rad)"
    )]
    NoPanTilt,
    /// Reads have pan/tilt but none is usable.
    #[error("no usable pan/tilt read: {0}")]
    NoUsableReads(String),
    /// The EPC is not in the log.
    #[error("EPC {0} is not in the scan; list the scan's tags with `tagtwin inspect`")]
    EpcNotInScan(Epc),
    /// The EPC has no read with pan/tilt and RSSI.
    #[error("EPC {0} has no read with pan/tilt and RSSI in the scan")]
    NoScanReads(Epc),
    /// A selected antenna port is not in the device file.
    #[error("antenna port {0} is not in the device file; add an [[antenna]] with port = {0}")]
    UnknownPort(u32),
    /// The antenna's boresight lies along the pan axis.
    #[error(
        "antenna port {0}: at pan = tilt = 0 the boresight points along z of the device (the pan axis), so pan does not change the bearing; set its rest rotation in device.toml (boresight along +x: rotation = [0, 0.7071068, 0, 0.7071068])"
    )]
    DegenerateAntenna(u32),
    /// Two images that must have the same size do not.
    #[error("{what} is {}x{} pixels but the camera is {}x{}", got.0, got.1, expected.0, expected.1)]
    SizeMismatch {
        /// Which image.
        what: &'static str,
        /// The camera's size.
        expected: (u32, u32),
        /// The image's size.
        got: (u32, u32),
    },
    /// The depth image has no valid pixel.
    #[error("the depth image has no valid pixel (all 0): fusion needs depth for the 3D point")]
    NoValidDepth,
    /// A camera without a usable model.
    #[error("camera: {0}")]
    BadCamera(String),
    /// A fusion term is switched on without what it needs.
    #[error("{0}")]
    MissingTerm(&'static str),
    /// Training data that cannot train.
    #[error("RSSI model training: {0}")]
    NoTrainingData(String),
    /// A model that does not validate.
    #[error("RSSI model: {0}")]
    BadModel(String),
    /// A database image without object pixels.
    #[error(
        "the object image has {found} object pixels (need {needed}): photograph the object on a plain backdrop or give a mask"
    )]
    NoObjectPixels {
        /// Found.
        found: usize,
        /// Needed.
        needed: usize,
    },
    /// Too few data points for a fit.
    #[error("{n} data points; the fit needs at least {needed}")]
    TooFewPoints {
        /// Points given.
        n: usize,
        /// Needed.
        needed: usize,
    },
    /// NaN or infinite data.
    #[error("data contain NaN or infinite values")]
    NonFiniteData,
    /// An option out of range.
    #[error("{0}")]
    BadOption(String),
}
