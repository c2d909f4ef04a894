//! # tagtwin-lab
//!
//! The evaluation lab: what measures the estimators rather than what a user
//! runs on a scan. It may call every crate below it; nothing calls it but
//! the CLI.
//!
//! - [`bench`]: every method on every scenario over several seeds, mean ±
//!   sd of the error, the honesty of the sigmas (share inside the 95 %
//!   ellipsoid, overconfident share) and the time per tag; oracle rows
//!   (simulator truth beyond the reads) are named so and never judged.
//! - [`rf_vision`]: RF Vision (Deyle et al.): fuse a tag's RSSI image with
//!   colour and depth to pick the object in 3D, learn the RSSI feature
//!   model, and the paper's evaluation in simulation (its 18 trials with
//!   and without the RSSI image, randomized trials, bearings) with the
//!   Fig. 6 montage.
//!
//! ```
//! use tagtwin_lab::bench::BenchMethod;
//! let m = BenchMethod::parse("sar@true-poses").unwrap();
//! assert!(m.is_oracle());
//! assert_eq!(m.name(), "sar@true-poses (oracle)");
//! ```

pub mod bench;
pub mod rf_vision;
