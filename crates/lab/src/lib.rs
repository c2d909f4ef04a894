//! # tagtwin-lab
//!
//! The evaluation lab: what measures the estimators (the bench, the demo,
//! the RF Vision evaluation), and the few steps that join several crates
//! for one command (a simulated dataset on disk, RF Vision fusion, the
//! object menu). It may call every crate below it; nothing calls it but
//! the CLI.
//!
//! - [`bench`]: every method on every scenario over several seeds, mean ±
//!   sd of the error, the honesty of the sigmas (share inside the 95 %
//!   ellipsoid, overconfident share) and the time per tag; oracle rows
//!   (simulator truth beyond the reads) are named so and never judged.
//! - [`demo`]: `tagtwin demo`, the whole pipeline on the built-in scenes
//!   (every method on retail-rack, sar against issue 4's targets with its
//!   oracle rows labelled, the digital twin, a two-seed bench, RF Vision),
//!   written into a folder and reported section by section.
//! - [`dataset`]: a simulated dataset as a folder of files, with the
//!   rendered camera frames of a marker scan (`tagtwin simulate`, the
//!   demo's datasets).
//! - [`objects`]: the tagged objects a scan found in a tag-indexed object
//!   database (Deyle et al., Fig. 7), as JSON and an HTML page.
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
pub mod dataset;
pub mod demo;
pub mod objects;
pub mod rf_vision;
