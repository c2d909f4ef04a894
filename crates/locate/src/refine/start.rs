//! The point-source start of the adjustment: every tag localized by sar
//! with the device's channel offsets, or estimated over the scan (module
//! doc of [`super`]).

use tagtwin_core::{
    AlignOptions, Device, PhaseOffset, ReadLog, TagEstimate, Trajectory, align_reads,
};

use super::{RefineConfig, RefineError, check_inputs};
use crate::sar::{PhaseSar, SarConfig, estimate_phase_offsets};
use crate::{ScanEvidence, localize_all};

/// The point-source start: sar's row per tag (tag-id order) and the
/// channel offsets it used.
#[derive(Clone, Debug)]
pub struct Start {
    /// One row per tag of the log, tag-id order.
    pub tags: Vec<TagEstimate>,
    /// The channel offsets (device.toml's, or estimated over the scan).
    pub offsets: Vec<PhaseOffset>,
}

/// Check the inputs (errors of [`RefineError`]) and localize every tag by
/// sar with the channel offsets of the device, or estimated jointly over
/// the scan when it has none.
pub fn sar_start(
    log: &ReadLog,
    trajectory: &Trajectory,
    device: &Device,
    cfg: &RefineConfig,
) -> Result<Start, RefineError> {
    check_inputs(log, trajectory, device)?;
    let alignment = align_reads(log, Some(trajectory), device, &AlignOptions::default());
    let scan = ScanEvidence::new(log, Some(trajectory), device, &alignment);
    let sar = SarConfig {
        region: cfg.region,
        phase_offsets: None,
        ..cfg.sar.clone()
    };
    let offsets = if !device.reader.phase_offsets.is_empty() {
        device.reader.phase_offsets.clone()
    } else if cfg.start_table {
        estimate_phase_offsets(&scan, &sar, &cfg.offsets)
            .map(|e| e.offsets)
            .unwrap_or_default()
    } else {
        // One offset per channel per tag (what the table's bootstrap
        // localizes with); the adjustment fits the table.
        Vec::new()
    };
    let loc = PhaseSar::new(SarConfig {
        phase_offsets: Some(offsets.clone()),
        ..sar
    });
    let tags = localize_all(&scan, &loc, &|| {});
    Ok(Start { tags, offsets })
}
