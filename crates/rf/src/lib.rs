//! # tagtwin-rf
//!
//! The physics of a monostatic UHF RFID link, shared by the simulator and
//! the estimators: antenna and tag gain patterns ([`pattern`]), the
//! backscatter link budget ([`link`]), image-source multipath summed
//! coherently ([`multipath`]), the reader's phase model with wrapping and
//! quantization ([`phase`]) and frequency-hopping channel plans
//! ([`channels`]); [`cull`] finds the few reflectors of a large scene that
//! can matter to one antenna position. [`scatter`] has what only the simulator uses: Fresnel
//! reflection coefficients, second-order images and paths with complex
//! coefficients (the estimators' first-order model stays in [`multipath`]).
//!
//! All quantities are SI with powers in dBm and gains in dBi.
//!
//! ```
//! use tagtwin_rf::link::{LinkBudget, fspl_db};
//! let lb = LinkBudget::default();
//! let lambda = tagtwin_core::wavelength_m(915e6);
//! // Free-space path loss at 1 m, 915 MHz: 20 log10(4 pi / lambda), about 31.7 dB.
//! assert!((fspl_db(1.0, lambda) - 31.67).abs() < 0.01);
//! // Tags are powered out to the forward-link range and no further.
//! let r = lb.forward_range_m(lambda, 0.0, 0.0);
//! assert!(lb.forward_power_dbm_free_space(r * 0.99, lambda, 0.0, 0.0) > lb.chip_sensitivity_dbm);
//! ```

pub mod channels;
pub mod cull;
pub mod link;
pub mod multipath;
pub mod pattern;
pub mod phase;
pub mod scatter;

pub use channels::ChannelPlan;
pub use cull::{Aabb, cull_into};
pub use link::LinkBudget;
pub use multipath::{Ray, Reflector, propagation, rays, rays_into, rays_into_culled};
pub use pattern::{DipolePattern, PatchPattern};

/// Decibels of a power ratio.
pub fn db(ratio: f64) -> f64 {
    10.0 * ratio.log10()
}

/// Power ratio of decibels.
pub fn undb(db: f64) -> f64 {
    10f64.powf(db / 10.0)
}
