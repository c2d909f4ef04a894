//! # tagtwin-locate
//!
//! Tag localization: every estimator behind one trait, [`Localizer`], over
//! the same evidence ([`ScanEvidence`]: a scan's reads placed in the world
//! and its inventory rounds, so non-reads count too; [`TagEvidence`]: one
//! tag's reads), and the localize pipeline as one call,
//! [`pipeline::run`], which is what `tagtwin localize` runs. Estimators
//! never touch files, the environment or the clock (the pipeline times its
//! own stages).
//!
//! Methods:
//! - [`centroid::RssiCentroid`] (`centroid`): the RSSI-ranging weighted
//!   centroid baseline.
//! - [`bayes_driver::BayesLocalizer`] (`pf`, `grid`): Turner et al.'s
//!   particle filter and the BFVP grid filter over a read-probability
//!   model ([`model::ReadModel`]: [`empirical`] from a calibration, or
//!   [`analytic`] from the link budget).
//! - [`sar::PhaseSar`] (`sar`): phase synthetic aperture (hologram search,
//!   Levenberg-Marquardt on the wrapped phase; known reflectors optional).
//! - `auto` ([`pipeline::Method::Auto`]): per tag, sar where the reads
//!   carry phase and sar's fit is coherent, significant, unambiguous and
//!   agrees with the RSSI centroid; the centroid (or pf) for the rest.
//!
//! Self-calibration: [`refine::run`] (`tagtwin refine`) is an RF bundle
//! adjustment over every coherent tag's phase: the lever arms, the clock
//! offset, the channel offsets, a smooth trajectory correction and the
//! tags, started from sar.
//!
//! ```
//! use tagtwin_locate::{centroid::RssiCentroid, Localizer};
//! let m = RssiCentroid::default();
//! assert_eq!(m.name(), "centroid");
//! ```

pub mod analytic;
pub mod bayes;
pub mod bayes_driver;
pub mod caps;
pub mod centroid;
pub mod empirical;
pub mod evidence;
pub mod lut;
pub mod model;
pub mod pipeline;
pub mod refine;
pub mod rounds;
pub mod sar;
pub mod shard;
pub mod steps;

pub use evidence::{EvidenceTimes, ScanEvidence, TagEvidence, TagIndex, group_by_tag};
pub use pipeline::{Localized, Method, PipelineConfig};
pub use shard::EpcShard;

use rayon::prelude::*;
use tagtwin_core::TagEstimate;

/// A tag localization method: every estimator (centroid, sar, the Bayesian
/// filters) sees the same evidence, one tag's reads plus the scan they
/// belong to (device, trajectory, inventory rounds with the non-reads).
pub trait Localizer: Sync {
    /// The name written in tags.csv's `method` column.
    fn name(&self) -> &str;
    /// Localize one tag (also a tag with no placed read). Must not panic; a
    /// tag that cannot be localized is returned with `position: None` and a
    /// flag saying why.
    fn localize(&self, tag: &TagEvidence<'_>, scan: &ScanEvidence<'_>) -> TagEstimate;
}

/// The 95 % quantile of the chi-square distribution with 3 degrees of
/// freedom: a 3D Gaussian error lies inside the ellipsoid of this squared
/// Mahalanobis radius 95 % of the time.
pub const CHI2_3_95: f64 = 7.814_727_903_251_178;

/// The row of a tag with no placed read.
pub(crate) fn no_reads_row(tag: &TagEvidence<'_>, method: &str) -> TagEstimate {
    TagEstimate::unlocalized(tag.epc.clone(), 0, method, "no reads inside the trajectory")
}

/// Localize every selected tag of the scan ([`ScanEvidence::selected`]:
/// every tag unless the scan was limited) with `method`, in parallel; rows
/// come back in tag-id order whatever the thread count. Each tag's evidence
/// is assembled when its turn comes and dropped after.
pub fn localize_all(
    scan: &ScanEvidence<'_>,
    method: &dyn Localizer,
    progress: &(dyn Fn() + Sync),
) -> Vec<TagEstimate> {
    scan.selected()
        .par_iter()
        .map(|&i| {
            let est = method.localize(&scan.tag(i), scan);
            progress();
            est
        })
        .collect()
}
