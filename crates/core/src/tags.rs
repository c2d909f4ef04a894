//! Tag positions: ground truth (truth.csv) and estimates (tags.csv).

use nalgebra::Vector3;

use crate::epc::Epc;

/// A tag's true position in `W` (truth.csv).
#[derive(Clone, Debug, PartialEq)]
pub struct TruthTag {
    /// Tag id.
    pub epc: Epc,
    /// Position in `W`, metres.
    pub position: Vector3<f64>,
    /// When the tag was in place, `[from, to]` seconds on the read clock,
    /// for calibration recordings that place one tag after another; `None`
    /// means present throughout.
    pub present_s: Option<[f64; 2]>,
}

impl TruthTag {
    /// A tag present throughout.
    pub fn new(epc: Epc, position: Vector3<f64>) -> Self {
        TruthTag {
            epc,
            position,
            present_s: None,
        }
    }
}

/// A localized tag (a row of tags.csv).
#[derive(Clone, Debug, PartialEq)]
pub struct TagEstimate {
    /// Tag id.
    pub epc: Epc,
    /// Estimated position in `W`, metres; `None` when the tag could not be
    /// localized (see `note`).
    pub position: Option<Vector3<f64>>,
    /// One-sigma uncertainty per axis, metres.
    pub sigma: Option<Vector3<f64>>,
    /// Reads used.
    pub n_reads: usize,
    /// The estimator that produced the row.
    pub method: String,
    /// Why the tag was not localized, or a caveat.
    pub note: Option<String>,
}

impl TagEstimate {
    /// A row for a tag that could not be localized.
    pub fn unlocalized(epc: Epc, n_reads: usize, method: &str, why: impl Into<String>) -> Self {
        TagEstimate {
            epc,
            position: None,
            sigma: None,
            n_reads,
            method: method.to_string(),
            note: Some(why.into()),
        }
    }
}
