//! Observation models: the probability that a tag is read in one inventory
//! round, and the RSSI of a read, as functions of the tag's position in the
//! antenna frame `A` (+z boresight) and the transmit power.
//!
//! The same trait drives the particle filter and the grid filter; the
//! empirical model (learned by `calibrate`) and the analytic link-budget
//! model both implement it.

use nalgebra::Point3;

/// A per-round read-probability model with an optional RSSI model.
pub trait ReadModel: Sync + Send {
    /// Probability that a tag at `p_a` (antenna frame, m) is read in one
    /// round at transmit power `tx_power_dbm`. In `[0, 1]`.
    fn p_read(&self, p_a: &Point3<f64>, tx_power_dbm: f64) -> f64;

    /// Mean and standard deviation (dBm) of the RSSI of a read of a tag at
    /// `p_a`, when the model has an RSSI part.
    fn rssi(&self, p_a: &Point3<f64>, tx_power_dbm: f64) -> Option<(f64, f64)>;

    /// A distance beyond which `p_read` is below 1e-3 in every direction,
    /// metres (used to bound search regions and skip far rounds).
    fn max_range_m(&self, tx_power_dbm: f64) -> f64;

    /// A short description for reports ("empirical (rack-calibration, 10 cm)").
    fn describe(&self) -> String;
}
