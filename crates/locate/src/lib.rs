//! # tagtwin-locate
//!
//! Tag localization estimators behind one trait, [`Localizer`], run per tag
//! in parallel by [`localize_all`]. Estimators take reads already placed in
//! the world ([`tagtwin_core::Alignment`]) and never touch files.
//!
//! Methods so far:
//! - [`centroid::RssiCentroid`] (`centroid`): the RSSI-ranging weighted
//!   centroid baseline: each read votes for the point along the antenna's
//!   boresight at the range its RSSI implies under the free-space link
//!   budget, weighted by received power. Fast, model-light, and the floor
//!   every other method must beat.
//!
//! ```
//! use tagtwin_locate::{centroid::RssiCentroid, Localizer};
//! let m = RssiCentroid::default();
//! assert_eq!(m.name(), "centroid");
//! ```

pub mod analytic;
pub mod bayes;
pub mod centroid;
pub mod empirical;
pub mod lut;
pub mod model;
pub mod rounds;
pub mod sar;
pub mod steps;
pub mod turner;

use nalgebra::Isometry3;
use rayon::prelude::*;
use tagtwin_core::{Alignment, Device, Epc, Read, ReadLog, TagEstimate, TagId};

/// The reads of one tag, each with the antenna pose `T_WA` at the read.
pub struct TagObservations<'a> {
    /// The tag.
    pub epc: &'a Epc,
    /// Its reads, in log order.
    pub reads: Vec<(&'a Read, Isometry3<f64>)>,
}

/// A tag localization method.
pub trait Localizer: Sync {
    /// The name written in tags.csv's `method` column.
    fn name(&self) -> &str;
    /// Localize one tag. Must not panic; a tag that cannot be localized is
    /// returned with `position: None` and a note.
    fn localize(&self, obs: &TagObservations<'_>, device: &Device) -> TagEstimate;
}

/// Group aligned reads by tag, in tag-id order (tags with no placed read
/// get an empty list).
pub fn group_by_tag<'a>(log: &'a ReadLog, alignment: &Alignment) -> Vec<TagObservations<'a>> {
    let mut groups: Vec<TagObservations<'a>> = log
        .epcs
        .iter()
        .map(|epc| TagObservations {
            epc,
            reads: Vec::new(),
        })
        .collect();
    for a in &alignment.reads {
        let r = &log.reads[a.read];
        let TagId(id) = r.tag;
        groups[id as usize].reads.push((r, a.world_from_antenna));
    }
    groups
}

/// Localize every tag of the log with `method`, in parallel; rows come back
/// in tag-id order whatever the thread count.
pub fn localize_all(
    log: &ReadLog,
    alignment: &Alignment,
    device: &Device,
    method: &dyn Localizer,
    progress: &(dyn Fn() + Sync),
) -> Vec<TagEstimate> {
    let groups = group_by_tag(log, alignment);
    groups
        .par_iter()
        .map(|g| {
            let est = if g.reads.is_empty() {
                TagEstimate::unlocalized(
                    g.epc.clone(),
                    0,
                    method.name(),
                    "no reads inside the trajectory",
                )
            } else {
                method.localize(g, device)
            };
            progress();
            est
        })
        .collect()
}
